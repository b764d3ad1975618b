#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The distractor tests of `track_distractors.rs` and `track_accuracy.rs` again with the
//! renderer writing YUYV 4:2:2 (`RenderConfig.format`), as a UVC webcam delivers: the
//! detector thresholds YUYV in its own space (chroma shared by pixel pairs), and a
//! lookalike or clutter of the markers' colours must still never become a marker.

use kestrel_geometry::se3::pose_error;
use kestrel_sim::render::{Distractor, MarkerRenderer, RenderConfig, RenderTruth, VehicleModel};
use kestrel_sim::{default_body, paper_rig, ref_from_world_in_front};
use kestrel_track::{Tracker, TrackerConfig};
use kestrel_types::{Body, Frame, ImageView, PixelFormat, Rig, rng::Rng};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// A random plausible pose: 2–4 m in front of the paper rig, within ±0.5 m laterally and
/// vertically, any heading, tilted up to 15°.
fn random_pose(rng: &mut Rng) -> Isometry3<f64> {
    let d = rng.range(2.0, 4.0);
    let start =
        ref_from_world_in_front(1.4, 15.0, d, rng.range(0.0, 0.5), rng.range(-0.5, 0.5), 0.0);
    let tilt = UnitQuaternion::from_euler_angles(
        rng.range(-15f64, 15.0).to_radians(),
        rng.range(-15f64, 15.0).to_radians(),
        rng.range(-180f64, 180.0).to_radians(),
    );
    start * Isometry3::from_parts(Translation3::identity(), tilt)
}

struct Rendered {
    frames: Vec<Frame>,
    truth: Vec<RenderTruth>,
}

fn render_all(
    rig: &Rig,
    body: &Body,
    pose: &Isometry3<f64>,
    config: &RenderConfig,
    rng: &mut Rng,
) -> Rendered {
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    for (i, cam) in rig.cameras.iter().enumerate() {
        let mut r = MarkerRenderer::new(
            cam,
            body,
            RenderConfig {
                camera_index: i,
                ..config.clone()
            },
        )
        .unwrap();
        let (f, t) = r.render(&[*pose], rng, 0, 0).unwrap();
        frames.push(f);
        truth.push(t);
    }
    Rendered { frames, truth }
}

/// A lookalike sits 40–120 px from the marker in camera 0; at 2–3.5 m with fx ≈ 554 px
/// that is ≥ 40 · 2 / 554 ≈ 0.14 m, so a marker or pose within 2 cm of the truth is the
/// real one. (The RGB test's 5 mm bound is a precision bound; YUYV's shared chroma makes
/// centres less precise: up to ≈ 6 mm in these cases.)
const LOOKALIKE_BOUND_M: f64 = 0.02;

#[test]
fn yuyv_a_same_colour_same_size_lookalike_in_one_camera_never_becomes_the_marker() {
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
                format: PixelFormat::Yuyv,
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
            let m = out.markers.iter().find(|m| m.marker == marker).unwrap();
            let d = (m.point_in_ref_m - truth_m.unwrap()).norm();
            assert!(
                d < LOOKALIKE_BOUND_M,
                "case {k}: marker {marker} used {d} m from the truth"
            );
        } else {
            dropped += 1;
        }
        // The frame may lose its pose (the detector keeps one candidate per marker and the
        // lookalike can displace the real one), but a pose it reports is right.
        match &out.pose {
            Ok(p) => {
                let (dt, _) = pose_error(&p.ref_from_body, &pose);
                assert!(dt < LOOKALIKE_BOUND_M, "case {k}: pose off by {dt} m");
            }
            Err(_) => invalid += 1,
        }
    }
    eprintln!("lookalike cases: marker not used {dropped}/20, frame without pose {invalid}/20");
}

/// A distractor must never become a marker: clutter of the markers' own colours
/// everywhere, and the tracked markers still sit where they were rendered.
#[test]
fn yuyv_clutter_never_becomes_a_marker() {
    let rig = paper_rig();
    let body = default_body();
    let mut rng = Rng::new(99);
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    for k in 0..10 {
        let pose = random_pose(&mut rng);
        let config = RenderConfig {
            distractors: Distractor::random_clutter(&mut rng, 640, 480, &colours, 25),
            format: PixelFormat::Yuyv,
            ..RenderConfig::default()
        };
        let r = render_all(&rig, &body, &pose, &config, &mut rng);
        let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
        let views: Vec<Option<ImageView<'_>>> = r.frames.iter().map(|f| Some(f.view())).collect();
        let out = tracker.process(0, &views).unwrap();
        for (cam, d) in out.detections.iter().enumerate() {
            for b in &d.as_ref().unwrap().blobs {
                let t = &r.truth[cam].markers[b.marker];
                let px = t.center_px.unwrap_or_else(|| {
                    panic!(
                        "frame {k}: marker {} is not in view of camera {cam} but was detected",
                        b.marker
                    )
                });
                // Every reported blob is the marker: within its radius of the truth.
                assert!(
                    (b.center_px - px).norm() < t.radius_px.max(1.0),
                    "frame {k}, camera {cam}, marker {}: blob at {:?}, marker at {:?}",
                    b.marker,
                    b.center_px,
                    px
                );
            }
        }
        if let Ok(p) = &out.pose {
            let (dt, _) = pose_error(&p.ref_from_body, &pose);
            assert!(dt < 0.01, "frame {k}: pose off by {dt} m");
        }
    }
}
