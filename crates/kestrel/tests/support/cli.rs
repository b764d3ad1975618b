//! Helpers shared by the CLI tests (included by path from each test crate that uses
//! them; not every test crate uses every helper).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the `kestrel` binary built for this test run.
pub fn kestrel(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(args)
        .output()
        .unwrap()
}

/// A fresh, empty temporary folder `<prefix>-<pid>-<name>`.
pub fn tmp_dir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A path as `&str` (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `../shared/data/<name>` beside the workspace, or `None` with a visible notice when it
/// is absent — unless `KESTREL_REQUIRE_SHARED=1` (CI), where its absence fails the test.
pub fn shared_data(name: &str) -> Option<PathBuf> {
    let d = root().join("../shared/data").join(name);
    if d.is_dir() {
        return Some(d);
    }
    assert!(
        std::env::var("KESTREL_REQUIRE_SHARED").as_deref() != Ok("1"),
        "KESTREL_REQUIRE_SHARED=1 but {} is missing",
        d.display()
    );
    // Straight to the stderr handle: the test harness captures `eprintln!` of passing
    // tests, which would hide the notice.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: {} is missing (set KESTREL_REQUIRE_SHARED=1 to fail)",
        d.display()
    );
    None
}

/// Renders the first `n` poses of the example circle (`configs/example_poses.json`) with
/// the paper rig and the quad body into the frame folder `frames` (`kestrel render`, plus
/// `extra` flags); the pose list is written as `dir/poses<n>.json`. Returns the run's
/// output (callers assert on it).
pub fn render_example(dir: &Path, frames: &Path, n: usize, extra: &[&str]) -> Output {
    let text = std::fs::read_to_string(root().join("configs/example_poses.json")).unwrap();
    let list: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    let poses = dir.join(format!("poses{n}.json"));
    std::fs::write(&poses, serde_json::to_string(&list[..n]).unwrap()).unwrap();
    let (rig, body) = (
        root().join("configs/paper_rig.toml"),
        root().join("configs/quad.toml"),
    );
    let mut args = vec![
        "render",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--poses",
        s(&poses),
        "--out",
        s(frames),
    ];
    args.extend_from_slice(extra);
    kestrel(&args)
}
