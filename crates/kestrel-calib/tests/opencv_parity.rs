//! Parity with OpenCV on OpenCV's own stereo samples (issue 5's figures).
//!
//! `parity_with_golden` compares with the committed output of `tests/opencv/reference.py`
//! (`tests/golden/opencv_stereo.json`, which records the OpenCV version and the script's
//! SHA-256), so it always runs. `parity_with_live_opencv` re-runs the script when
//! `python3 -c "import cv2"` works; it is skipped with a message otherwise, and fails
//! instead when `KESTREL_REQUIRE_OPENCV=1`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::PathBuf;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn parity_with_golden() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let golden = common::read_json(&manifest().join("tests/golden/opencv_stereo.json"));
    // The golden file must come from the committed script.
    let script = std::fs::read(manifest().join("tests/opencv/reference.py")).unwrap();
    assert_eq!(
        golden["script_sha256"].as_str().unwrap(),
        sha256_hex(&script),
        "tests/golden/opencv_stereo.json was not produced by the committed reference.py: re-run it"
    );
    common::check_parity(&dir, &golden, "golden");
}

#[test]
fn parity_with_live_opencv() {
    let Some(dir) = common::data_dir() else {
        return;
    };
    let has_cv = std::process::Command::new("python3")
        .args(["-c", "import cv2, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !has_cv {
        assert!(
            std::env::var("KESTREL_REQUIRE_OPENCV").as_deref() != Ok("1"),
            "KESTREL_REQUIRE_OPENCV=1 but `python3 -c 'import cv2, numpy'` fails \
             (pip install opencv-python-headless numpy)"
        );
        {
            // Straight to stderr: the harness hides `eprintln!` of passing tests.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: python3 with cv2 and numpy not available"
            );
        }
        return;
    }
    let out = std::env::temp_dir().join(format!("kestrel_opencv_live_{}.json", std::process::id()));
    let st = std::process::Command::new("python3")
        .arg(manifest().join("tests/opencv/reference.py"))
        .arg(&dir)
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success(), "reference.py failed");
    let live = common::read_json(&out);
    let _ = std::fs::remove_file(&out);
    eprintln!("live OpenCV {}", live["opencv_version"]);
    common::check_parity(&dir, &live, "live OpenCV");
}

/// SHA-256 of `data` as lower-case hex (the golden file's provenance), by the `sha2`
/// crate: an outside implementation, not one written for this test.
fn sha256_hex(data: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(data)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
