//! Issue 13, a newcomer's first hour: options that accept what they say, output folders
//! that are not silently mixed, validation before work. One regression test per finding.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;
use cli::{kestrel, root, s};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn negative_and_non_finite_numbers_reach_the_real_check() {
    // Given a numeric option with a negative, zero or non-finite value, when parsed, then
    // the message says what the option expects (it said "unexpected argument '-5'", and
    // `nan` switched checks off) and the exit code is the parser's 2.
    let rig = root().join("configs/paper_rig.toml");
    let body = root().join("configs/quad.toml");
    let poses = root().join("configs/example_poses.json");
    let dir = cli::tmp_dir("first-hour", "numbers");
    let track = |flag: &str, value: &str| {
        kestrel(&[
            "track",
            "--rig",
            s(&rig),
            "--body",
            s(&body),
            "--frames",
            s(&dir),
            "--out",
            s(&dir.join("p.jsonl")),
            flag,
            value,
        ])
    };
    for (flag, value, expect) in [
        ("--fps", "-5", "expected a positive number, got -5"),
        ("--fps", "0", "expected a positive number, got 0"),
        ("--fps", "nan", "not a finite number"),
        ("--max-residual-px", "-1", "expected a positive number"),
        ("--max-residual-px", "inf", "not a finite number"),
    ] {
        let o = track(flag, value);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(expect),
            "{flag} {value}: {}",
            stderr(&o)
        );
        assert!(stderr(&o).contains(flag), "{}", stderr(&o));
    }
    let out = dir.join("never");
    for (flag, value) in [
        ("--noise-dn", "nan"),
        ("--noise-dn", "-1"),
        ("--glow", "-0.5"),
        ("--exposure-gain", "0"),
        ("--jpeg-quality", "101"),
        ("--motion-blur-samples", "0"),
        ("--seed", "-1"),
        ("--clutter", "-3"),
    ] {
        let o = kestrel(&[
            "render",
            "--rig",
            s(&rig),
            "--body",
            s(&body),
            "--poses",
            s(&poses),
            "--out",
            s(&out),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{}", stderr(&o));
        // Validation comes first: no empty output folder is left behind.
        assert!(!out.exists(), "{flag} {value} created {}", out.display());
    }
}

#[test]
fn demo_validates_its_arguments_before_flying() {
    // Given `demo --seconds 0|nan|-1`, then it fails at once with the real message and
    // flies nothing (it reported all 9 runs as done before the error).
    for value in ["0", "nan", "-1"] {
        let dir = cli::tmp_dir("first-hour", &format!("demo{value}"));
        let o = kestrel(&["demo", "--seconds", value, "--out", s(&dir)]);
        assert_eq!(o.status.code(), Some(2), "{value}: {}", stderr(&o));
        assert!(stderr(&o).contains("--seconds"), "{}", stderr(&o));
        assert!(!stderr(&o).contains("hover/"), "it flew: {}", stderr(&o));
    }
}

#[test]
fn render_refuses_a_non_empty_folder_unless_forced() {
    // Given a folder holding an earlier render of 3 frames, when 2 frames are rendered
    // into it, then it is refused; with --force the old frames are replaced, and `track`
    // sees exactly the new 2 (the old frames stayed and `track` failed with "no time for
    // frame 2").
    let rig = root().join("configs/paper_rig.toml");
    let body = root().join("configs/quad.toml");
    let dir = cli::tmp_dir("first-hour", "render-force");
    let frames = dir.join("frames");
    let render = |n: usize, extra: &[&str]| {
        let mut args = vec!["--camera-model", "ideal"];
        args.extend_from_slice(extra);
        cli::render_example(&dir, &frames, n, &args)
    };
    assert!(render(3, &[]).status.success());
    let o = render(2, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not empty") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    let o = render(2, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_dir(frames.join("left")).unwrap().count(), 2);
    let o = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(&frames),
        "--out",
        s(&dir.join("p.jsonl")),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["frames"], 2);
    // --force never deletes what a render did not write.
    std::fs::write(frames.join("notes.txt"), "mine").unwrap();
    let o = render(2, &["--force"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("notes.txt"), "{}", stderr(&o));
    assert!(frames.join("notes.txt").exists());
}

#[test]
fn the_origin_check_takes_only_positive_limits_and_names_both_causes() {
    // Given `calibrate origin --max-spread-mm nan|0|-1`, then the parser refuses it (nan
    // switched the check off; 0 and -1 were reported as "the vehicle moved").
    let rig = root().join("configs/paper_rig.toml");
    let body = root().join("configs/quad.toml");
    let dir = cli::tmp_dir("first-hour", "origin");
    for value in ["nan", "0", "-1"] {
        let o = kestrel(&[
            "calibrate",
            "origin",
            "--rig",
            s(&rig),
            "--body",
            s(&body),
            "--frames",
            s(&dir),
            "--max-spread-mm",
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "{value}: {}", stderr(&o));
        assert!(stderr(&o).contains("--max-spread-mm"), "{}", stderr(&o));
    }
    // Given frames of a moving vehicle, the refusal names both causes (the vehicle moved,
    // or the rig does not fit the frames), not visibility.
    let frames = dir.join("frames");
    let o = cli::render_example(&dir, &frames, 4, &["--camera-model", "ideal"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = kestrel(&[
        "calibrate",
        "origin",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(&frames),
        "--out",
        s(&dir.join("rig.toml")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("the vehicle moved") && e.contains("rig's calibration"),
        "{e}"
    );
    assert!(!e.contains("must be visible"), "{e}");
    assert!(
        !dir.join("rig.toml").exists(),
        "nothing written on a refusal"
    );
}
