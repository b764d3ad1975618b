#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `kestrel render` + `kestrel track` end to end through the binary, and the bad inputs
//! of issue 2: corrupt and truncated PNGs, wrong image size, missing camera folder,
//! unequal frame counts, too few markers — clear errors or invalid frames with a reason,
//! never a panic, and the other frames still processed.

use std::path::{Path, PathBuf};
use std::process::Output;

#[path = "support/cli.rs"]
mod cli;
use cli::{kestrel, root, s};

fn tmp(name: &str) -> PathBuf {
    cli::tmp_dir("kestrel-track-cli", name)
}

/// Renders the first `n` poses of the example circle into `dir/frames`.
fn render(dir: &Path, n: usize) -> PathBuf {
    let frames = dir.join("frames");
    // The CLI contract on clean images (the bounds below are issue 2's sub-mm tracking);
    // the webcam preset's accuracy is measured by track_accuracy.
    let out = cli::render_example(dir, &frames, n, &["--seed", "3", "--camera-model", "ideal"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    frames
}

/// Renders a pose list (JSON text) into `dir/frames` with `kestrel render`.
fn render_poses(dir: &Path, poses_json: &str) -> PathBuf {
    let poses = dir.join("poses.json");
    std::fs::write(&poses, poses_json).unwrap();
    let frames = dir.join("frames");
    let out = kestrel(&[
        "render",
        "--rig",
        s(&root().join("configs/paper_rig.toml")),
        "--body",
        s(&root().join("configs/quad.toml")),
        "--poses",
        s(&poses),
        "--out",
        s(&frames),
        "--seed",
        "3",
        // The CLI contract on clean images (the bounds below are issue 2's sub-mm
        // tracking); the webcam preset's accuracy is measured by track_accuracy.
        "--camera-model",
        "ideal",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    frames
}

fn track(frames: &Path, out: &Path, extra: &[&str]) -> Output {
    let rig = root().join("configs/paper_rig.toml");
    let body = root().join("configs/quad.toml");
    let mut args = vec![
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(frames),
        "--out",
        s(out),
        "--json",
    ];
    args.extend_from_slice(extra);
    kestrel(&args)
}

#[test]
fn render_then_track_recovers_the_rendered_poses() {
    let dir = tmp("ok");
    let frames = render(&dir, 12);
    let out = dir.join("poses.jsonl");
    let o = track(&frames, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["frames"], 12);
    for key in [
        "valid_poses",
        "markers_found",
        "stage_ms",
        "invalid_reasons",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    let poses = cli::jsonl(&out);
    assert_eq!(poses.len(), 12);
    let truth: Vec<serde_json::Value> = cli::jsonl(&frames.join("truth.jsonl"));
    let mut valid = 0;
    for (p, t) in poses.iter().zip(&truth) {
        assert_eq!(p["frame_of_reference"], "camera");
        if p["valid"] == true {
            valid += 1;
            for k in 0..3 {
                let d = p["position_m"][k].as_f64().unwrap() - t["position_m"][k].as_f64().unwrap();
                // Sub-millimetre tracking (issue 2); 5 mm leaves room for a marker
                // half-hidden by a boom in an odd frame.
                assert!(
                    d.abs() < 5e-3,
                    "frame {}: axis {k} off by {d} m",
                    p["frame"]
                );
            }
            assert!(p["yaw_pitch_roll_deg"].is_array());
            assert!(p["residual_m"].as_f64().unwrap() < 0.01);
        } else {
            assert!(p["reason"].is_string());
        }
    }
    assert!(valid >= 10, "only {valid}/12 valid");
    // World frame: the first valid pose is the origin.
    let out_w = dir.join("world.jsonl");
    let o = track(&frames, &out_w, &["--frame-of-reference", "world"]);
    assert!(o.status.success());
    let w = cli::jsonl(&out_w);
    let first = w.iter().find(|p| p["valid"] == true).unwrap();
    assert_eq!(first["frame_of_reference"], "world");
    for k in 0..3 {
        assert!(first["position_m"][k].as_f64().unwrap().abs() < 1e-9);
    }
}

#[test]
fn corrupt_truncated_and_wrongly_sized_frames_are_invalid_with_a_reason() {
    let dir = tmp("bad");
    let frames = render(&dir, 6);
    // Frame 1: garbage; frame 2: truncated; frame 3: a valid PNG of the wrong size.
    std::fs::write(frames.join("left/000001.png"), b"this is not a png").unwrap();
    let good = std::fs::read(frames.join("right/000002.png")).unwrap();
    std::fs::write(frames.join("right/000002.png"), &good[..good.len() / 3]).unwrap();
    let small = image::RgbImage::new(320, 240);
    small.save(frames.join("left/000003.png")).unwrap();
    let out = dir.join("poses.jsonl");
    let o = track(&frames, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The summary counts the image errors as their own causes (issue 13: they were
    // all "only 0 marker(s) triangulated (none)").
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let reasons = summary["invalid_reasons"].as_object().unwrap();
    let keys: Vec<&String> = reasons.keys().collect();
    assert!(
        keys.iter()
            .any(|k| k.contains("camera \"left\"") && k.contains("not a readable PNG")),
        "{keys:?}"
    );
    assert!(keys.iter().any(|k| k.contains("320x240")), "{keys:?}");
    assert!(
        !keys.iter().any(|k| k.contains("marker(s) triangulated")),
        "{keys:?}"
    );
    let p = cli::jsonl(&out);
    assert_eq!(p.len(), 6, "every frame still has a line");
    let reason = |i: usize| p[i]["reason"].as_str().unwrap_or("").to_string();
    assert_eq!(p[1]["valid"], false);
    assert!(
        reason(1).contains("left/000001.png") && reason(1).contains("not a readable PNG"),
        "{}",
        reason(1)
    );
    assert_eq!(p[2]["valid"], false);
    assert!(reason(2).contains("right/000002.png"), "{}", reason(2));
    assert_eq!(p[3]["valid"], false);
    assert!(
        reason(3).contains("320x240") && reason(3).contains("640x480"),
        "{}",
        reason(3)
    );
    // The frames around them are still tracked.
    assert_eq!(p[0]["valid"], true, "{}", reason(0));
    assert_eq!(p[4]["valid"], true, "{}", reason(4));
}

#[test]
fn folder_problems_are_clear_errors() {
    let dir = tmp("folders");
    let frames = render(&dir, 3);
    // Unequal frame counts.
    std::fs::remove_file(frames.join("right/000002.png")).unwrap();
    let o = track(&frames, &dir.join("p.jsonl"), &[]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("unequal frame counts") && e.contains("left has 3") && e.contains("right has 2"),
        "{e}"
    );
    // A missing camera folder.
    std::fs::remove_dir_all(frames.join("right")).unwrap();
    let o = track(&frames, &dir.join("p.jsonl"), &[]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("right") && e.contains("missing folder for camera"),
        "{e}"
    );
    // A bad rig file names the file and the field.
    let rig = dir.join("rig.toml");
    let text = std::fs::read_to_string(root().join("configs/paper_rig.toml")).unwrap();
    std::fs::write(
        &rig,
        text.replacen("fx = 554.2562584220408", "fx = -1.0", 1),
    )
    .unwrap();
    let o = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&root().join("configs/quad.toml")),
        "--frames",
        s(&frames),
        "--out",
        s(&dir.join("p.jsonl")),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("rig.toml") && e.contains("fx") && e.contains("positive focal length"),
        "{e}"
    );
}

#[test]
fn too_few_markers_is_invalid_with_the_reason() {
    let dir = tmp("few");
    // Poses far outside both cameras' view: no marker visible at all.
    let frames = render_poses(
        &dir,
        r#"[{"position_m": [0.0, 0.0, -3.0], "rotation": [[1,0,0],[0,1,0],[0,0,1]]},
            {"position_m": [30.0, 0.0, 3.0], "rotation": [[1,0,0],[0,1,0],[0,0,1]]}]"#,
    );
    let out = dir.join("p.jsonl");
    let o = track(&frames, &out, &[]);
    assert!(o.status.success());
    for p in cli::jsonl(&out) {
        assert_eq!(p["valid"], false);
        assert!(
            p["reason"].as_str().unwrap().contains("a pose needs 3"),
            "{p}"
        );
    }
}

#[test]
fn no_readable_frame_exits_with_code_3() {
    // Given a folder where every image is unreadable, when tracked, then every frame has
    // a line with the reason and the run exits with the documented code 3 (it exited 0).
    let dir = tmp("unreadable");
    let frames = render(&dir, 2);
    for cam in ["left", "right"] {
        for i in 0..2 {
            std::fs::write(frames.join(format!("{cam}/{i:06}.png")), b"").unwrap();
        }
    }
    let out = dir.join("p.jsonl");
    let o = track(&frames, &out, &[]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("none of the 2 frame(s)") && e.contains("000000.png"),
        "{e}"
    );
    assert_eq!(cli::jsonl(&out).len(), 2);
}

#[test]
fn a_rig_of_another_image_size_is_an_error_up_front() {
    // Given frames rendered at 640x480 and a rig that says 320x240, when tracked, then
    // it fails before tracking, naming both sizes (it was a reason on every frame).
    let dir = tmp("rigsize");
    let frames = render(&dir, 1);
    let text = std::fs::read_to_string(root().join("configs/paper_rig.toml")).unwrap();
    let rig = dir.join("rig.toml");
    std::fs::write(
        &rig,
        text.replace("width = 640", "width = 320")
            .replace("height = 480", "height = 240"),
    )
    .unwrap();
    let o = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&root().join("configs/quad.toml")),
        "--frames",
        s(&frames),
        "--out",
        s(&dir.join("p.jsonl")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("640x480") && e.contains("320x240") && e.contains("wrong rig"),
        "{e}"
    );
}

#[test]
fn a_white_balance_or_focus_that_is_neither_lock_nor_a_number_is_refused_up_front() {
    // Checked while the arguments are read, before any camera is opened (so also in a
    // build without V4L2).
    let dir = tmp("fixed-settings");
    for flag in ["--white-balance", "--focus"] {
        for bad in ["warm", "-4600", "4600K", "1.5"] {
            let o = kestrel(&[
                "capture",
                "--rig",
                s(&root().join("configs/paper_rig.toml")),
                "--out",
                s(&dir.join("frames")),
                flag,
                bad,
            ]);
            assert!(!o.status.success(), "{flag} {bad}");
            let e = String::from_utf8_lossy(&o.stderr);
            assert!(
                e.contains(flag) && e.contains("expected `lock` or a whole number"),
                "{flag} {bad}: {e}"
            );
            assert!(
                !dir.join("frames").exists(),
                "{flag} {bad}: nothing written"
            );
        }
    }
}
