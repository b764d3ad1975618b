#![allow(clippy::unwrap_used, clippy::expect_used)]
//! A lookalike that no single image can reject — a disc of a marker's own colour and
//! size, seen by one camera — must never become that marker: the stereo correspondence
//! check drops it (the marker is then lost in that frame, or found correctly), and the
//! pose is never corrupted.

use kestrel_geometry::rigs::paper_rig;
use kestrel_geometry::se3::pose_error;
use kestrel_sim::render::{Distractor, MarkerRenderer, RenderConfig, VehicleModel};
use kestrel_sim::{default_body, ref_from_world_in_front};
use kestrel_track::{Tracker, TrackerConfig};
use kestrel_types::{ImageView, PixelFormat, rng::Rng};

#[test]
fn a_same_colour_same_size_lookalike_in_one_camera_never_becomes_the_marker() {
    lookalike_run(PixelFormat::Rgb8, 0.005);
}

/// The same with the renderer writing YUYV 4:2:2, as a UVC webcam delivers. A lookalike
/// sits 40–120 px from the marker in camera 0; at 2–3.5 m with fx ≈ 554 px that is
/// ≥ 40 · 2 / 554 ≈ 0.14 m, so a marker or pose within 2 cm of the truth is the real one.
/// (The RGB bound of 5 mm is a precision bound; YUYV's shared chroma makes centres less
/// precise: up to ≈ 6 mm in these cases.)
#[test]
fn yuyv_a_same_colour_same_size_lookalike_in_one_camera_never_becomes_the_marker() {
    lookalike_run(PixelFormat::Yuyv, 0.02);
}

/// `bound_m`: how close to the truth a used marker and a reported pose must be.
fn lookalike_run(format: PixelFormat, bound_m: f64) {
    let rig = paper_rig();
    let body = default_body();
    let mut rng = Rng::new(4242);
    let mut dropped = 0;
    let mut invalid = 0;
    for k in 0..20 {
        let pose = ref_from_world_in_front(
            1.4,
            15.0,
            rng.range(2.0, 3.5),
            0.2,
            rng.range(-0.3, 0.3),
            rng.range(-3.0, 3.0),
        );
        let marker = (k % 4) as usize;
        let mut frames = Vec::new();
        let mut truth_m = None;
        for (i, cam) in rig.cameras.iter().enumerate() {
            // Probe where the marker is, then put a lookalike 40–120 px away in camera 0.
            let mut probe = MarkerRenderer::new(cam, &body, RenderConfig::ideal()).unwrap();
            let (_, t) = probe.render(&[pose], &mut rng, 0, 0).unwrap();
            let mt = &t.markers[marker];
            truth_m = Some(mt.center_in_ref_m);
            let mut distractors = Vec::new();
            if i == 0
                && let Some(c) = mt.center_px
            {
                let a = rng.range(0.0, std::f64::consts::TAU);
                let d = rng.range(40.0, 120.0);
                distractors.push(Distractor::Disc {
                    center_px: [c.x + d * a.cos(), c.y + d * a.sin()],
                    radius_px: mt.radius_px,
                    rgb: body.markers[marker].rgb,
                });
            }
            let config = RenderConfig {
                distractors,
                vehicle: VehicleModel::None,
                camera_index: i,
                format,
                ..RenderConfig::default()
            };
            let mut r = MarkerRenderer::new(cam, &body, config).unwrap();
            frames.push(r.render(&[pose], &mut rng, 0, 0).unwrap().0);
        }
        let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
        let views: Vec<Option<ImageView<'_>>> = frames.iter().map(|f| Some(f.view())).collect();
        let out = tracker.process(0, &views).unwrap();
        // A lookalike on the epipolar line triangulates consistently (no residual can
        // tell), so the body fit must reject it: a marker used for the pose is the real one.
        let used = out
            .pose
            .as_ref()
            .map(|p| p.markers_used.contains(&marker))
            .unwrap_or(false);
        if used {
            // Triangulated, its point is the real one; used as a single-camera view only,
            // the pose check below judges it.
            if let Some(m) = out.markers.iter().find(|m| m.marker == marker) {
                let d = (m.point_in_ref_m - truth_m.unwrap()).norm();
                assert!(
                    d < bound_m,
                    "case {k}: marker {marker} used {d} m from the truth"
                );
            }
        } else {
            dropped += 1;
        }
        // The frame may lose its pose (the detector keeps one candidate per marker and the
        // lookalike can displace the real one), but a pose it reports is right.
        match &out.pose {
            Ok(p) => {
                let (dt, _) = pose_error(&p.ref_from_body, &pose);
                assert!(dt < bound_m, "case {k}: pose off by {dt} m");
            }
            Err(_) => invalid += 1,
        }
    }
    eprintln!(
        "{format:?} lookalike cases: marker not used {dropped}/20, frame without pose {invalid}/20"
    );
}
