#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The tracker on images Kestrel did not render: POV-Ray frames of the paper's rig in
//! `../shared/data/povray-dev/` (see its README). Measured here, never tuned on.
//!
//! Skips with a notice when `../shared` is absent, unless `KESTREL_REQUIRE_SHARED=1`
//! (CI), then fails.
//!
//! Asserted: never a wrong pose (off by > 5 cm or 5°, the tracking issue's bound); a
//! pose for every frame whose truth has at least three markers half visible in both
//! cameras (the figure, met since the pixel fit and the outline suspects); and
//! tracking in sequence gives exactly the poses of a fresh tracker per frame on the
//! independent poses of `static` (a vehicle that jumps is found in the same frame).
//! Printed (`--nocapture`): per set, frames that should give a pose, poses given, median
//! and largest position / rotation error.

use kestrel_track::{Tracker, TrackerConfig};
#[path = "support/cli.rs"]
mod cli;

use kestrel_types::{Frame, ImageView};
use nalgebra::{Matrix3, Vector3};
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    cli::shared_data("povray-dev")
}

struct Truth {
    position_m: Vector3<f64>,
    rotation: Matrix3<f64>,
    well_visible: u64,
}

fn read_truth(path: &Path) -> Vec<Truth> {
    let text = std::fs::read_to_string(path).expect("truth.jsonl readable");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("truth line is JSON");
            let p: Vec<f64> = v["position_m"]
                .as_array()
                .expect("position_m")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect();
            let mut r = Matrix3::zeros();
            for i in 0..3 {
                for j in 0..3 {
                    r[(i, j)] = v["rotation"][i][j].as_f64().expect("rotation entry");
                }
            }
            Truth {
                position_m: Vector3::new(p[0], p[1], p[2]),
                rotation: r,
                well_visible: v["markers_well_visible"].as_u64().expect("well visible"),
            }
        })
        .collect()
}

struct SetRun {
    /// Per frame: position error (m) and rotation error (rad), or None (no pose).
    errors: Vec<Option<(f64, f64)>>,
    poses: Vec<Option<nalgebra::Isometry3<f64>>>,
}

fn run_set(dir: &Path, fresh_per_frame: bool) -> (SetRun, Vec<Truth>) {
    let rig = kestrel_io::read_rig(&dir.join("rig.toml")).expect("rig");
    let body = kestrel_io::read_body(&dir.join("body.toml")).expect("body");
    let truth = read_truth(&dir.join("truth.jsonl"));
    let folder =
        kestrel_io::FrameFolder::open(&dir.join("frames"), &rig, 30.0).expect("frame folder");
    assert_eq!(folder.frame_count, truth.len(), "{}", dir.display());
    let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).expect("tracker");
    let mut run = SetRun {
        errors: Vec::new(),
        poses: Vec::new(),
    };
    for (i, t) in truth.iter().enumerate() {
        if fresh_per_frame {
            tracker = Tracker::new(&rig, &body, TrackerConfig::default()).expect("tracker");
        }
        let frames: Vec<Frame> = rig
            .cameras
            .iter()
            .enumerate()
            .map(|(c, cam)| {
                folder
                    .load(c, i, cam.intrinsics.width, cam.intrinsics.height)
                    .expect("frame")
            })
            .collect();
        let views: Vec<Option<ImageView<'_>>> = frames.iter().map(|f| Some(f.view())).collect();
        let out = tracker.process(folder.t_ns[i], &views).expect("process");
        match out.pose {
            Ok(p) => {
                let e_pos = (p.ref_from_body.translation.vector - t.position_m).norm();
                let r = p.ref_from_body.rotation.to_rotation_matrix().into_inner()
                    * t.rotation.transpose();
                let e_rot = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
                run.errors.push(Some((e_pos, e_rot)));
                run.poses.push(Some(p.ref_from_body));
            }
            Err(_) => {
                run.errors.push(None);
                run.poses.push(None);
            }
        }
    }
    (run, truth)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn povray_sets_give_every_pose_and_never_a_wrong_one() {
    let Some(root) = data_dir() else { return };
    eprintln!("set      should  posed  extra  median_mm  max_mm  median_deg  max_deg");
    let mut missed = Vec::new();
    for set in ["static", "webcam", "bright", "path"] {
        let (run, truth) = run_set(&root.join(set), false);
        let (mut pos, mut rot) = (Vec::new(), Vec::new());
        let (mut should, mut posed, mut extra) = (0, 0, 0);
        for (e, t) in run.errors.iter().zip(&truth) {
            should += usize::from(t.well_visible >= 3);
            if let Some((ep, er)) = *e {
                assert!(
                    ep <= 0.05 && er <= 5f64.to_radians(),
                    "{set}: wrong pose, {:.1} mm / {:.2}° off",
                    ep * 1e3,
                    er.to_degrees()
                );
                pos.push(ep * 1e3);
                rot.push(er.to_degrees());
                if t.well_visible >= 3 {
                    posed += 1;
                } else {
                    extra += 1;
                }
            }
        }
        let max_p = pos.iter().copied().fold(0.0, f64::max);
        let max_r = rot.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{set:<8} {should:>6} {posed:>6} {extra:>6} {:>10.2} {max_p:>7.2} {:>11.2} {max_r:>8.2}",
            median(&mut pos),
            median(&mut rot)
        );
        missed.push((set, should - posed));
    }
    assert!(
        missed.iter().all(|(_, n)| *n == 0),
        "frames with >= 3 well visible markers but no pose, per set: {missed:?}"
    );
}

/// Independent poses (a vehicle that jumps every frame): tracked in sequence, exactly
/// the poses of a fresh tracker per frame.
#[test]
fn povray_static_in_sequence_equals_fresh_tracker() {
    let Some(root) = data_dir() else { return };
    let dir = root.join("static");
    let (seq, _) = run_set(&dir, false);
    let (fresh, _) = run_set(&dir, true);
    for (i, (a, b)) in seq.poses.iter().zip(&fresh.poses).enumerate() {
        match (a, b) {
            (Some(a), Some(b)) => {
                let d = (a.translation.vector - b.translation.vector).norm();
                assert!(d < 1e-9, "frame {i}: sequence and fresh differ by {d} m");
            }
            (None, None) => {}
            _ => panic!(
                "frame {i}: sequence {} a pose, fresh {}",
                if a.is_some() { "gives" } else { "gives no" },
                if b.is_some() { "does" } else { "does not" }
            ),
        }
    }
}
