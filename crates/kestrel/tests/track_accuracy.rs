#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Issue 2's accuracy figures, end to end: frames rendered by the simulator's camera (the
//! renderer behind `kestrel render`, with sensor noise and the vehicle's own booms), run
//! through the real detector, triangulation and pose solver, compared to the poses that
//! were rendered.

use kestrel_geometry::rigs::paper_rig;
use kestrel_geometry::se3::pose_error;
use kestrel_sim::render::{Distractor, MarkerRenderer, RenderConfig, RenderTruth, SensorNoise};
use kestrel_sim::{default_body, ref_from_world_in_front};
use kestrel_track::{Tracker, TrackerConfig, blob_of};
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Centre error ≤ 0.1 px median for unoccluded markers ≥ 5 px across; pose error ≤ 1 mm
/// and ≤ 0.3° median at 2–4 m; no frame with ≥ 3 clearly visible markers lost.
#[test]
fn rendered_frames_track_to_sub_millimetre() {
    let config = RenderConfig {
        vehicle: kestrel_sim::render::VehicleModel::None,
        ..RenderConfig::default()
    };
    // No vehicle: only other markers and the image border hide a marker, so most of
    // the 8 marker images per pose are whole; ask for more than 3 per pose.
    let (c, p, a) = accuracy(&config, 60, 180);
    assert!(c <= 0.1, "median centre error {c} px > 0.1 px");
    assert!(p <= 1e-3, "median position error {p} m > 1 mm");
    assert!(a <= 0.3, "median rotation error {a}° > 0.3°");
}

/// The same figures with the vehicle's own booms, motors and hub in the picture. A boom
/// runs into every ball's centre, so from the hub's side of a ball it lies in front of
/// it, and seen from above a motor covers the ball's top: only about a third of the
/// marker images are whole (visible fraction 1 in the renderer's truth; 149 of 480 here).
/// The centre-error figure is over those; the partly hidden ones must not spoil the
/// pose, which is what the detector's limb check (edge-based circle fit when part of
/// the limb is missing, blob flagged `recovered`) is for.
#[test]
fn self_occlusion_by_the_vehicle() {
    // More than one whole marker image per pose on average.
    let (c, p, a) = accuracy(&RenderConfig::default(), 60, 60);
    assert!(c <= 0.1, "median centre error {c} px > 0.1 px");
    assert!(p <= 1e-3, "median position error {p} m > 1 mm");
    assert!(a <= 0.3, "median rotation error {a}° > 0.3°");
}

/// Renders `n` random poses with `config`, tracks each with a fresh tracker, and returns
/// the median centre error (px, fully visible markers ≥ 5 px across), the median position
/// error (m) and the median rotation error (degrees). Fails if a frame with ≥ 3 clearly
/// visible markers has no pose, or if no more than `min_unoccluded` whole marker images
/// were measured (too few for a meaningful median).
fn accuracy(config: &RenderConfig, n: usize, min_unoccluded: usize) -> (f64, f64, f64) {
    let rig = paper_rig();
    let body = default_body();
    let mut rng = Rng::new(20261213);
    let mut centre_err = Vec::new();
    let mut pos_err_m = Vec::new();
    let mut rot_err_deg = Vec::new();
    let mut lost = Vec::new();
    // Partly hidden markers (visible fraction 0.5–0.999): reported, not a target.
    let mut partial_err = Vec::new();
    let mut partial_recovered = 0usize;
    let mut whole_recovered = 0usize;
    for k in 0..n {
        let pose = random_pose(&mut rng);
        let r = render_all(&rig, &body, &pose, config, &mut rng);
        // A fresh tracker: every frame is a full-frame search (the hardest case).
        let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
        let views: Vec<Option<ImageView<'_>>> = r.frames.iter().map(|f| Some(f.view())).collect();
        let out = tracker.process(0, &views).unwrap();
        let mut clearly_visible = 0;
        for m in 0..body.markers.len() {
            let all_clear = r.truth.iter().all(|t| {
                let mt = &t.markers[m];
                mt.center_px.is_some() && mt.visible_fraction > 0.999 && mt.radius_px >= 2.5
            });
            if all_clear {
                clearly_visible += 1;
            }
            for (cam, t) in r.truth.iter().enumerate() {
                let mt = &t.markers[m];
                if let (Some(px), true) = (
                    mt.center_px,
                    mt.visible_fraction > 0.999 && mt.radius_px >= 2.5,
                ) && let Ok(d) = &out.detections[cam]
                    && let Some(b) = blob_of(d, m)
                {
                    centre_err.push((b.center_px - px).norm());
                    whole_recovered += usize::from(b.recovered);
                } else if let (Some(px), true) = (
                    mt.center_px,
                    mt.visible_fraction > 0.5 && mt.radius_px >= 2.5,
                ) && let Ok(d) = &out.detections[cam]
                    && let Some(b) = blob_of(d, m)
                {
                    partial_err.push((b.center_px - px).norm());
                    partial_recovered += usize::from(b.recovered);
                }
            }
        }
        match &out.pose {
            Ok(p) => {
                let (dt, dr) = pose_error(&p.ref_from_body, &pose);
                pos_err_m.push(dt);
                rot_err_deg.push(dr.to_degrees());
            }
            Err(why) if clearly_visible >= 3 => lost.push(format!(
                "frame {k}: {why}; rejected {:?}; blobs {:?}; truth {:?}",
                out.rejected,
                out.detections,
                r.truth
                    .iter()
                    .map(|t| t
                        .markers
                        .iter()
                        .map(|m| (m.center_px, m.radius_px, m.visible_fraction))
                        .collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            )),
            Err(_) => {}
        }
    }
    let c = median(centre_err.clone());
    let p = median(pos_err_m.clone());
    let a = median(rot_err_deg.clone());
    eprintln!(
        "centre error median {c:.4} px over {} blobs ({whole_recovered} flagged recovered); pose median {:.3} mm, {a:.3}° over {} poses",
        centre_err.len(),
        p * 1e3,
        pos_err_m.len()
    );
    if !partial_err.is_empty() {
        eprintln!(
            "partly hidden markers: centre error median {:.4} px over {} blobs ({} recovered)",
            median(partial_err.clone()),
            partial_err.len(),
            partial_recovered
        );
    }
    assert!(
        lost.is_empty(),
        "frames lost with ≥ 3 clearly visible markers: {lost:?}"
    );
    assert!(
        centre_err.len() > min_unoccluded,
        "too few unoccluded blobs measured: {}",
        centre_err.len()
    );
    (c, p, a)
}

/// With 40 % of a marker hidden by an edge, circle-fit recovery keeps the centre within
/// 0.5 px, where the plain centroid of the visible hits is off by more than 1 px.
#[test]
fn circle_fit_recovers_a_marker_hidden_by_an_edge() {
    let rig = paper_rig();
    let body = default_body();
    let mut rng = Rng::new(7);
    let mut checked = 0;
    for k in 0..12 {
        // About 2 m away: marker radius ≈ 5.5 px.
        let pose = ref_from_world_in_front(
            1.4,
            15.0,
            2.0,
            0.2,
            0.0,
            rng.range(0.0, std::f64::consts::TAU),
        );
        let cam = &rig.cameras[0];
        // Find the front marker's image and hide 40 % of its diameter behind a half-plane
        // coming from a random direction.
        let mut probe = MarkerRenderer::new(cam, &body, RenderConfig::ideal()).unwrap();
        let (_, t) = probe.render(&[pose], &mut rng, 0, 0).unwrap();
        let mt = &t.markers[0];
        let Some(c) = mt.center_px else { continue };
        if mt.visible_fraction < 0.999 {
            continue; // a boom already hides it; pick another heading
        }
        let r = mt.radius_px;
        let ang = rng.range(0.0, std::f64::consts::TAU);
        let (s, co) = ang.sin_cos();
        // Edge at distance 0.2 r from the centre: the chord hides 40 % of the diameter.
        let edge = [c.x + 0.2 * r * co, c.y + 0.2 * r * s];
        let config = RenderConfig {
            noise: SensorNoise::default(),
            distractors: vec![Distractor::half_plane(edge, ang, [10, 10, 10])],
            vehicle: kestrel_sim::render::VehicleModel::None,
            ..RenderConfig::default()
        };
        let mut ren = MarkerRenderer::new(cam, &body, config).unwrap();
        let (frame, _) = ren.render(&[pose], &mut rng, 0, 0).unwrap();
        // Plain centroid of the visible hits (independent of the detector).
        let yuv = body.markers[0].yuv;
        let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
        for v in 0..frame.height as usize {
            for u in 0..frame.width as usize {
                let i = 3 * (v * frame.width as usize + u);
                let p = kestrel_types::yuv_from_rgb(
                    frame.data[i],
                    frame.data[i + 1],
                    frame.data[i + 2],
                );
                if yuv.contains(p[0], p[1], p[2])
                    && ((u as f64 - c.x).powi(2) + (v as f64 - c.y).powi(2)) < (2.0 * r).powi(2)
                {
                    su += u as f64;
                    sv += v as f64;
                    n += 1.0;
                }
            }
        }
        let centroid_err = ((su / n - c.x).powi(2) + (sv / n - c.y).powi(2)).sqrt();
        let mut det = kestrel_vision::MarkerDetector::new(
            kestrel_vision::DetectorConfig::default(),
            body.markers
                .iter()
                .map(|m| {
                    kestrel_vision::MarkerClass::from_marker(m, cam.intrinsics.fx, 0.4, 6.0)
                        .unwrap()
                })
                .collect(),
            cam.intrinsics.width,
            cam.intrinsics.height,
        )
        .unwrap();
        let d = det.process(&frame.view(), 0).unwrap();
        let b = blob_of(&d, 0).unwrap_or_else(|| panic!("case {k}: hidden marker not found"));
        let err = (b.center_px - c).norm();
        eprintln!(
            "case {k}: r {r:.2} px, centroid off {centroid_err:.2} px, recovered {err:.3} px"
        );
        assert!(
            centroid_err > 1.0,
            "case {k}: the occlusion should shift the centroid by > 1 px"
        );
        assert!(b.recovered, "case {k}: recovery not used");
        assert!(err <= 0.5, "case {k}: recovered centre off by {err} px");
        checked += 1;
    }
    assert!(checked >= 8, "only {checked} cases were usable");
}

/// A distractor must never become a marker: clutter of the markers' own colours
/// everywhere, and the tracked markers still sit where they were rendered.
#[test]
fn clutter_never_becomes_a_marker() {
    clutter_run(PixelFormat::Rgb8);
}

/// The same with the renderer writing YUYV 4:2:2, as a UVC webcam delivers (the detector
/// thresholds YUYV in its own space, chroma shared by pixel pairs).
#[test]
fn yuyv_clutter_never_becomes_a_marker() {
    clutter_run(PixelFormat::Yuyv);
}

fn clutter_run(format: PixelFormat) {
    let rig = paper_rig();
    let body = default_body();
    let mut rng = Rng::new(99);
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    for k in 0..10 {
        let pose = random_pose(&mut rng);
        let config = RenderConfig {
            distractors: Distractor::random_clutter(&mut rng, 640, 480, &colours, 25),
            format,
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
