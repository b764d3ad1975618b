//! The OpenCV JPEGs of `../shared/data/real-leds/desk.png` that the MJPEG tests and the
//! bench decode. They are not committed (data from `shared/data` is read from there): once
//! per test binary, `encode_desk.py` (python3 with opencv-python-headless) writes them
//! into a temporary folder and they are read back into memory.
//!
//! When `desk.png` or python3 with cv2 is missing, [`desk_jpegs`] prints a `SKIPPED:`
//! notice and returns `None`, or fails when `KESTREL_REQUIRE_SHARED=1` or
//! `KESTREL_REQUIRE_OPENCV=1` (CI sets both).
// Shared by tests/mjpeg.rs and benches/mjpeg.rs; each uses part of it.
#![allow(dead_code)]

use std::io::Write;
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// `desk.png` encoded by OpenCV `imencode` at quality 80 with 4:2:2 chroma (the UVC
/// layout) and the standard Huffman tables.
pub struct DeskJpegs {
    /// The photo as it is, 640×480.
    pub vga: Vec<u8>,
    /// The photo resized to 1280×720 (bicubic).
    pub hd: Vec<u8>,
}

/// Why the JPEGs are not there.
enum Missing {
    /// `shared/data` is not beside the workspace.
    Shared(String),
    /// python3, or cv2 in it, is not available.
    OpenCv(String),
    /// Anything else: always a failure.
    Broken(String),
}

/// The desk JPEGs, made on the first call; `None` (with a notice) when they cannot be.
pub fn desk_jpegs() -> Option<&'static DeskJpegs> {
    static JPEGS: OnceLock<Result<DeskJpegs, Missing>> = OnceLock::new();
    match JPEGS.get_or_init(encode) {
        Ok(jpegs) => Some(jpegs),
        Err(Missing::Shared(why)) => skip_or_fail("KESTREL_REQUIRE_SHARED", why),
        Err(Missing::OpenCv(why)) => skip_or_fail("KESTREL_REQUIRE_OPENCV", why),
        Err(Missing::Broken(why)) => panic!("the OpenCV desk JPEGs could not be made: {why}"),
    }
}

fn skip_or_fail(var: &str, why: &str) -> Option<&'static DeskJpegs> {
    assert!(
        std::env::var(var).as_deref() != Ok("1"),
        "{var}=1 but {why}"
    );
    let who = match std::thread::current().name() {
        Some(name) if name != "main" => format!(" {name}"),
        _ => String::new(),
    };
    // Straight to the stderr handle rather than `eprintln!`, which the test harness
    // captures (and hides) for a test that passes: a skip must be seen.
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED{who} (the OpenCV desk JPEG cases): {why} (set {var}=1 to make this a failure)"
    );
    None
}

fn encode() -> Result<DeskJpegs, Missing> {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let desk = manifest.join("../../../shared/data/real-leds/desk.png");
    if !desk.is_file() {
        return Err(Missing::Shared(format!("{} is missing", desk.display())));
    }
    let script = manifest.join("tests/support/encode_desk.py");
    let dir = option_env!("CARGO_TARGET_TMPDIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir)
        .join(format!("kestrel-capture-desk-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)
        .map_err(|e| Missing::Broken(format!("cannot create {}: {e}", dir.display())))?;
    let result = run_script(&script, &desk, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn run_script(
    script: &std::path::Path,
    desk: &std::path::Path,
    dir: &std::path::Path,
) -> Result<DeskJpegs, Missing> {
    let output = match Command::new("python3")
        .arg(script)
        .arg(desk)
        .arg(dir)
        .output()
    {
        Ok(output) => output,
        Err(e) => {
            return Err(Missing::OpenCv(format!(
                "python3 cannot be run ({e}; needs python3 with opencv-python-headless)"
            )));
        }
    };
    let stderr = String::from_utf8_lossy(&output.stderr).trim().to_owned();
    match output.status.code() {
        Some(0) => {}
        Some(3) => {
            return Err(Missing::OpenCv(format!(
                "{stderr} (pip install opencv-python-headless numpy)"
            )));
        }
        _ => {
            return Err(Missing::Broken(format!(
                "`python3 {} {} {}` failed ({}): {stderr}",
                script.display(),
                desk.display(),
                dir.display(),
                output.status
            )));
        }
    }
    let read = |name: &str| {
        let path = dir.join(name);
        std::fs::read(&path)
            .map_err(|e| Missing::Broken(format!("cannot read {}: {e}", path.display())))
    };
    Ok(DeskJpegs {
        vga: read("desk_vga_422.jpg")?,
        hd: read("desk_720p_422.jpg")?,
    })
}
