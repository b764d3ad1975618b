//! The README's examples run as written, in order, on a fresh checkout (issue 13: its
//! `calibrate origin` example always failed). Each `cargo run --release -- ARGS` line of
//! the "Other things to do with it" block runs the kestrel binary with ARGS in a scratch
//! folder laid out like a clone beside `../shared` (`configs/`, `scenarios/` linked,
//! `out/` fresh), so nothing from an earlier run can help.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;

use std::process::Command;

/// The commands of the README's "Other things to do with it" section (every ```sh block
/// up to the next `## ` heading), continuation lines joined, comments dropped,
/// `cargo run --release --` removed. Lines for live cameras (`--features v4l2`) need
/// hardware and are left out.
fn readme_commands() -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(cli::root().join("README.md")).unwrap();
    let section = text
        .split("## Other things to do with it")
        .nth(1)
        .expect("README has an \"Other things to do with it\" section");
    let section = section.split("\n## ").next().unwrap_or(section);
    let mut commands = Vec::new();
    for block in section.split("```sh").skip(1) {
        let block = block.split("```").next().expect("a closed ```sh block");
        let joined = block.replace("\\\n", " ");
        for l in joined.lines().map(str::trim) {
            if l.is_empty() || l.starts_with('#') || l.contains("--features v4l2") {
                continue;
            }
            let rest = l
                .strip_prefix("cargo run --release -- ")
                .unwrap_or_else(|| panic!("README command is not `cargo run --release -- …`: {l}"));
            commands.push(rest.split_whitespace().map(str::to_string).collect());
        }
    }
    commands
}

#[test]
fn readme_examples_run_as_written_in_order() {
    let Some(shared) = cli::shared_data("opencv-stereo") else {
        return;
    };
    let commands = readme_commands();
    assert!(
        commands.len() >= 8,
        "found only {} commands",
        commands.len()
    );
    // A clone's layout: <base>/repo/{configs,scenarios}, <base>/shared/data/… .
    let base = cli::tmp_dir("kestrel-readme", "clone");
    let repo = base.join("repo");
    std::fs::create_dir_all(&repo).unwrap();
    for d in ["configs", "scenarios"] {
        std::os::unix::fs::symlink(cli::root().join(d).canonicalize().unwrap(), repo.join(d))
            .unwrap();
    }
    let shared_root = shared.parent().and_then(|p| p.parent()).unwrap();
    std::os::unix::fs::symlink(shared_root.canonicalize().unwrap(), base.join("shared")).unwrap();
    for args in &commands {
        let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
            .args(args)
            .current_dir(&repo)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "README command failed: kestrel {}\n{}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // What the examples promise to leave behind.
    for f in [
        "out/poses.jsonl",
        "out/rig.toml",
        "out/paper_rig_origin.toml",
        "out/detect.png",
        "out/quad_learned.toml",
        "out/hover/meta.json",
        "out/run.mcap",
        "out/replayed.jsonl",
    ] {
        assert!(repo.join(f).is_file(), "{f} missing");
    }
    let rig = std::fs::read_to_string(repo.join("out/paper_rig_origin.toml")).unwrap();
    assert!(rig.contains("[world]"), "no origin stored:\n{rig}");
}
