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

/// A fresh, empty temporary folder `<prefix>-<pid>-<name>`. It is left in place after
/// the test (what a failing test wrote can be looked at); the folders of this prefix
/// that earlier test runs left, more than [`STALE_TMP_S`] old, are removed first, so
/// runs do not pile up (a README run leaves ≈ 220 MB; hundreds of runs filled a
/// machine's disk).
pub fn tmp_dir(prefix: &str, name: &str) -> PathBuf {
    let tmp = std::env::temp_dir();
    remove_stale(&tmp, prefix);
    let d = tmp.join(format!("{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Age after which another process's folder from [`tmp_dir`] is stale, s: longer than any
/// test run, so a test binary running beside this one keeps its folders.
pub const STALE_TMP_S: u64 = 3600;

/// Removes the folders `<prefix>-<pid>-*` in `tmp` of other processes, last modified more
/// than [`STALE_TMP_S`] ago.
fn remove_stale(tmp: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return;
    };
    let own = std::process::id().to_string();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(prefix)) else {
            continue;
        };
        let Some((pid, _)) = rest.strip_prefix('-').and_then(|r| r.split_once('-')) else {
            continue;
        };
        if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) || pid == own {
            continue;
        }
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age.as_secs() > STALE_TMP_S);
        if old {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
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

/// The JSON values of a JSON-lines file (`poses.jsonl`, `truth.jsonl`).
pub fn jsonl(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
