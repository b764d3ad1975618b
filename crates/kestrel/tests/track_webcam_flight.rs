#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Regression tests on the 2-camera webcam flight of `examples/four_cameras.rs` (the
//! paper rig, the default quad, one 200-frame lap of the test circle at 30 FPS, the
//! webcam preset with 20 clutter items per camera, seed 8), its first 48 frames through
//! `kestrel render` and `kestrel track`:
//!
//! - frames 24–31: the left camera sees one marker (the others behind the hub, or on a
//!   clutter poster of their own colour), the right camera all four. One triangulated
//!   marker and three single views are a pose while tracking (they were lost before).
//! - frames 42–45: the predicted search misses a marker, and the full search of the
//!   same frame then leaves two turns that fit alike; the poses of the frames before
//!   tell them apart (the retry had forgotten them).
//!
//! Every pose must be within the line for a wrong pose (5 cm, 5°) of the truth.

#[path = "support/circle_flight.rs"]
mod circle_flight;
#[path = "support/cli.rs"]
mod cli;

use circle_flight::circle_pose_list;
use cli::{kestrel, s};
use kestrel_geometry::se3::pose_error;
use kestrel_io::{PoseLine, TruthLine, read_jsonl};

/// Frames of the example's lap, its frame rate, and the frames rendered here.
const LAP_FRAMES: usize = 200;
const FPS: f64 = 30.0;
const FRAMES: usize = 48;

#[test]
fn a_camera_that_sees_one_marker_and_a_retry_with_two_turns_keep_the_pose() {
    let dir = cli::tmp_dir("kestrel-webcam-flight", "lap");
    let (rig, body, poses) = (
        dir.join("rig.toml"),
        dir.join("quad.toml"),
        dir.join("poses.json"),
    );
    std::fs::write(
        &rig,
        kestrel_config::rig_to_toml(&kestrel_geometry::rigs::paper_rig()),
    )
    .unwrap();
    std::fs::write(
        &body,
        kestrel_config::body_to_toml(&kestrel_sim::default_body()),
    )
    .unwrap();
    let list = circle_pose_list(FRAMES, FPS, LAP_FRAMES);
    std::fs::write(&poses, serde_json::to_string(&list).unwrap()).unwrap();
    let frames = dir.join("frames");
    let out = kestrel(&[
        "render",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--poses",
        s(&poses),
        "--out",
        s(&frames),
        "--fps",
        "30",
        "--seed",
        "8",
        "--clutter",
        "20",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tracked = dir.join("poses.jsonl");
    let out = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(&frames),
        "--out",
        s(&tracked),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Vec<PoseLine> = read_jsonl(&tracked).unwrap();
    let truth: Vec<TruthLine> = read_jsonl(&frames.join("truth.jsonl")).unwrap();
    assert_eq!(got.len(), FRAMES);
    let lost: Vec<(usize, Option<&String>)> = got
        .iter()
        .filter(|p| !p.valid)
        .map(|p| (p.frame, p.reason.as_ref()))
        .collect();
    assert!(lost.is_empty(), "frames without a pose: {lost:?}");
    for (p, t) in got.iter().zip(&truth) {
        let (d_m, angle) = pose_error(&p.ref_from_body().unwrap(), &t.ref_from_body());
        assert!(
            d_m <= 0.05 && angle.to_degrees() <= 5.0,
            "frame {}: {:.1} mm, {:.2}° off the truth",
            p.frame,
            d_m * 1e3,
            angle.to_degrees()
        );
    }
}
