#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Stage tests on exact synthetic detections (image-level tests live in the `kestrel`
//! crate's integration tests, where the renderer is available).

use super::*;
use kestrel_geometry::rigs::paper_rig;
use kestrel_types::{MarkerSpec, YuvBox};
use nalgebra::{Point2, Translation3, UnitQuaternion, Vector3};

fn quad() -> Body {
    let m = |name: &str, x: f64, y: f64| MarkerSpec {
        name: name.into(),
        position_in_body_m: Vector3::new(x, y, 0.0),
        diameter_m: 0.04,
        yuv: YuvBox {
            min: [0, 0, 0],
            max: [255, 255, 255],
        },
        grow_yuv: None,
        rgb: [255, 255, 255],
    };
    Body {
        name: "quad".into(),
        markers: vec![
            m("front", 0.17, 0.0),
            m("right", 0.0, 0.17),
            m("back", -0.17, 0.0),
            m("left", 0.0, -0.17),
        ],
    }
}

/// A vehicle 3 m in front of the rig, yawed and tilted a little, seen from camera 0.
fn true_pose() -> Isometry3<f64> {
    // Body z is down; in camera frame y is down, so a level vehicle has body z ≈ cam y.
    let level = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
    let tilt = UnitQuaternion::from_euler_angles(0.05, -0.03, 0.4);
    Isometry3::from_parts(Translation3::new(0.5, 0.2, 3.0), level * tilt)
}

/// What an exact detector measures of one of [`quad`]'s balls (diameter 0.04 m)
/// centred at `p` (reference frame): the centre of its perspective image, a conic that
/// along the radial direction spans the tangent rays at `θ ± α` (`θ` the centre's angle
/// off the axis, `α = asin(R / d)`), and the radius of the disc of its area
/// `π sin²α cos α / (cos²θ − sin²α)^{3/2}` (normalized), in distorted pixels.
fn ball_image(cam: &Camera, p: &Point3<f64>) -> Option<(Point2<f64>, f64)> {
    let pc = cam.cam_from_ref * p;
    if pc.z <= 0.0 {
        return None;
    }
    let alpha = (0.02 / pc.coords.norm()).asin();
    let rho = pc.x.hypot(pc.y);
    let theta = rho.atan2(pc.z);
    let c = 0.5 * ((theta + alpha).tan() + (theta - alpha).tan());
    let (ux, uy) = if rho > 0.0 {
        (pc.x / rho, pc.y / rho)
    } else {
        (1.0, 0.0)
    };
    let area_n =
        alpha.sin().powi(2) * alpha.cos() / (theta.cos().powi(2) - alpha.sin().powi(2)).powf(1.5);
    let i = &cam.intrinsics;
    let r_px = area_n.sqrt() * (i.fx * i.fy).sqrt();
    let px = cam.pixel_from_normalized(cam.distort(Point2::new(c * ux, c * uy)));
    Some((px, r_px))
}

fn exact_detections(
    rig: &Rig,
    body: &Body,
    pose: &Isometry3<f64>,
) -> Vec<Result<Detections, CameraMiss>> {
    rig.cameras
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let cam = Camera::new(spec);
            let blobs = body
                .markers
                .iter()
                .enumerate()
                .filter_map(|(k, m)| {
                    let p = pose * Point3::from(m.position_in_body_m);
                    ball_image(&cam, &p).map(|(px, r)| Blob2 {
                        marker: k,
                        center_px: px,
                        radius_px: r,
                        pixel_count: 78,
                        roundness: 1.0,
                        recovered: false,
                        center_sigma_px: None,
                    })
                })
                .collect();
            Ok(Detections {
                camera: i,
                t_ns: 0,
                blobs,
            })
        })
        .collect()
}

/// `got` is `pose` exactly, from the markers `used`, and `tri` reports marker `m` as not
/// used with a reason containing `needle`.
fn assert_exact_and_reported(
    got: &BodyPose,
    pose: &Isometry3<f64>,
    used: &[usize],
    tri: &Triangulation,
    m: usize,
    needle: &str,
) {
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
    assert_eq!(got.markers_used, used);
    assert!(
        tri.rejected
            .iter()
            .any(|r| r.marker == m && r.reason.contains(needle)),
        "{:?}",
        tri.rejected
    );
}

fn tracker() -> Tracker {
    Tracker::new(&paper_rig(), &quad(), TrackerConfig::default()).unwrap()
}

#[test]
fn exact_detections_give_the_exact_pose() {
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let dets = exact_detections(&rig, &body, &pose);
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 4);
    assert!(tri.rejected.is_empty(), "{:?}", tri.rejected);
    let got = t.solve_pose(7, &mut tri).unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    // Exact images (conic centres, taken back to the sphere centres by the tracker):
    // only floating-point error remains (≈1e-12 m at 3 m; the conic centres alone lie
    // ≈ 0.01 px outwards: 3.3e-5 m, 1.4e-5 rad).
    assert!(dt < 1e-9 && dr < 1e-9, "dt {dt} dr {dr}");
    assert_eq!(got.t_ns, 7);
    assert_eq!(got.markers_used, vec![0, 1, 2, 3]);
}

/// Given exact images, every view reporting a centre σ of 0.02 px except one that is
/// 0.4 px off and reports 0.2 px (a ball beside a boom: its fit's residuals say so),
/// when the pose is solved, then the pose is within a tenth of the error the same views
/// give without σ (equal weights). That view weighs (0.02 / 0.2)² = 1 % of the others:
/// to first order its pull on the pose shrinks by ≈ its weight against the seven
/// others' combined (≈ 1/100 : 7), far below the tenth asserted (measured: 1.07 mm →
/// 0.021 mm).
#[test]
fn a_view_with_a_large_sigma_weighs_less_in_the_pose() {
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let solve = |sigmas: bool| {
        let mut t = tracker();
        let mut dets = exact_detections(&rig, &body, &pose);
        for d in dets.iter_mut() {
            let d = d.as_mut().unwrap();
            for b in d.blobs.iter_mut() {
                b.center_sigma_px = sigmas.then_some(0.02);
                if d.camera == 0 && b.marker == 1 {
                    b.center_px.x += 0.4;
                    b.center_sigma_px = sigmas.then_some(0.2);
                }
            }
        }
        let mut tri = t.triangulate(&dets);
        let got = t.solve_pose(0, &mut tri).unwrap();
        assert_eq!(got.markers_used, vec![0, 1, 2, 3]);
        kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose).0
    };
    let (equal, weighted) = (solve(false), solve(true));
    assert!(
        equal > 1e-4,
        "the biased view should move the pose: {equal} m"
    );
    assert!(
        weighted < 0.1 * equal,
        "{weighted} m weighted, {equal} m equal"
    );
}

#[test]
fn a_swapped_marker_is_dropped_with_its_reason() {
    // Given camera 1 reporting the "front" blob at the "back" marker's pixel (a wrong
    // correspondence), when tracking, then "front" is rejected and the pose comes from 3.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    let back_px = dets[1].as_ref().unwrap().blobs[2].center_px;
    dets[1].as_mut().unwrap().blobs[0].center_px = back_px;
    let mut tri = t.triangulate(&dets);
    assert!(
        tri.markers.iter().all(|m| m.marker != 0),
        "front must not be triangulated"
    );
    assert!(
        tri.rejected.iter().any(|r| r.marker == 0),
        "{:?}",
        tri.rejected
    );
    assert_eq!(tri.inconsistent, vec![0]);
    let got = t.solve_pose(0, &mut tri).unwrap();
    let (dt, _) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-9);
    assert_eq!(got.markers_used, vec![1, 2, 3]);
}

#[test]
fn two_markers_are_not_a_pose() {
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    for d in dets.iter_mut() {
        d.as_mut().unwrap().blobs.retain(|b| b.marker < 2);
    }
    let mut tri = t.triangulate(&dets);
    let e = t.solve_pose(0, &mut tri).unwrap_err();
    assert_eq!(
        e.to_string(),
        "only 2 marker(s) triangulated (front, right); a pose needs 3"
    );
}

#[test]
fn two_markers_and_a_single_view_are_a_pose() {
    // Given front and right seen by both cameras and back by camera 0 only (left
    // nowhere), when solving, then the pixel fit turns the pair about their line until
    // back lands on its pixel: the exact pose, from three markers.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[0].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    dets[1].as_mut().unwrap().blobs.retain(|b| b.marker < 2);
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 2);
    assert_eq!(tri.single_views.len(), 1);
    let got = t.solve_pose(0, &mut tri).unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
    assert_eq!(got.markers_used, vec![0, 1, 2]);
    assert!(
        tri.rejected.iter().all(|r| r.marker != 2),
        "the single view the pose used is not reported as rejected: {:?}",
        tri.rejected
    );
}

#[test]
fn a_single_view_off_the_pose_is_dropped_with_its_reason() {
    // Given front, right and back in both cameras and "left" in camera 1 only, 8 px
    // from the truth (a lookalike), when solving, then that view is dropped with its
    // distance and the pose is the exact one of the other three.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[0].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    let b = dets[1]
        .as_mut()
        .unwrap()
        .blobs
        .iter_mut()
        .find(|b| b.marker == 3)
        .unwrap();
    b.center_px.x += 8.0;
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.single_views.len(), 1);
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_exact_and_reported(
        &got,
        &pose,
        &[0, 1, 2],
        &tri,
        3,
        "8.0 px from where the pose puts it",
    );
}

#[test]
fn three_markers_one_from_a_wrong_blob_give_the_pose_from_the_other_two() {
    // Given front, right and back in both cameras and left in camera 0 only, with
    // camera 1's "back" blob a lookalike on back's epipolar line (so back triangulates
    // cleanly, 20 cm deeper than it is): three triangulated markers that do not fit the
    // body, none of which the point fit can spare. When solving, then the pose comes
    // from the other two pairs' views and the single views — exact, all four markers
    // used — and back's camera-1 view is reported as not fitting.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[1].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    let cam0 = Camera::new(&rig.cameras[0]);
    let cam1 = Camera::new(&rig.cameras[1]);
    let back = pose * Point3::from(body.markers[2].position_in_body_m);
    // Camera 0 is the reference frame: its centre is the origin.
    let deeper = Point3::from(back.coords * (1.0 + 0.2 / back.coords.norm()));
    assert!((cam0.project(&deeper).unwrap() - cam0.project(&back).unwrap()).norm() < 1e-9);
    dets[1].as_mut().unwrap().blobs[2].center_px = ball_image(&cam1, &deeper).unwrap().0;
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 3, "{:?}", tri.rejected);
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_exact_and_reported(
        &got,
        &pose,
        &[0, 1, 2, 3],
        &tri,
        2,
        "[\"right\"] did not fit",
    );
}

#[test]
fn two_markers_and_a_wrong_single_view_give_the_pose_from_the_other_single_view() {
    // Given front and back in both cameras, right in camera 0 only but 100 px off (the
    // ball in front of something of its own colour: the blob found is another), beyond
    // where any turn about the front-back axis can put it (≈ f·0.17 m / depth ≈ 40 px
    // from the axis), and left in camera 1 only, exact: two triangulated markers whose
    // single views fit no turn together. When solving, then right's view is left out
    // and the pose comes from front, back and left — exact — and right's view is
    // reported as dropped. (Before, the frame had no pose: "only 2 marker(s)
    // triangulated".)
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[1].as_mut().unwrap().blobs.retain(|b| b.marker != 1);
    dets[0].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    for b in &mut dets[0].as_mut().unwrap().blobs {
        if b.marker == 1 {
            b.center_px.y += 100.0;
        }
    }
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 2, "{:?}", tri.rejected);
    assert_eq!(tri.single_views.len(), 2);
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_exact_and_reported(&got, &pose, &[0, 2, 3], &tri, 1, "single view in camera");
}

#[test]
fn two_markers_and_two_single_views_that_each_fit_alone_but_apart_are_ambiguous() {
    // Given front and back in both cameras and right and left each in one camera, both
    // moved so that neither fits with the other: when each alone gives a pose and the
    // two poses lie farther apart than a wrong pose, then the frame is an error, never
    // a guess.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[1].as_mut().unwrap().blobs.retain(|b| b.marker != 1);
    dets[0].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    // Each single view where a pose turned by ±8° about the front-back axis puts it.
    let axis = nalgebra::Unit::new_normalize(
        body.markers[0].position_in_body_m - body.markers[2].position_in_body_m,
    );
    let turned =
        |deg: f64| pose * nalgebra::UnitQuaternion::from_axis_angle(&axis, deg.to_radians());
    let put = |p: Isometry3<f64>, cam: usize, m: usize| {
        let cam = Camera::new(&rig.cameras[cam]);
        ball_image(
            &cam,
            &(p * Point3::from(body.markers[m].position_in_body_m)),
        )
        .unwrap()
        .0
    };
    for b in &mut dets[0].as_mut().unwrap().blobs {
        if b.marker == 1 {
            b.center_px = put(turned(8.0), 0, 1);
        }
    }
    for b in &mut dets[1].as_mut().unwrap().blobs {
        if b.marker == 3 {
            b.center_px = put(turned(-8.0), 1, 3);
        }
    }
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 2, "{:?}", tri.rejected);
    let err = t.solve_pose(0, &mut tri).unwrap_err();
    assert!(err.to_string().contains("apart"), "{err}");
}

#[test]
fn a_view_dropped_as_partly_hidden_leaves_the_other_view_as_a_single_view() {
    // Given right seen nowhere and camera 1's blob of left far smaller than the pose
    // predicts (a partly hidden ball, its centre biased), when solving, then that view
    // is dropped and left's camera-0 view still serves as a single view: the exact pose
    // from three markers (without it, front and back alone are no pose).
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    for d in &mut dets {
        d.as_mut().unwrap().blobs.retain(|b| b.marker != 1);
    }
    for b in &mut dets[1].as_mut().unwrap().blobs {
        if b.marker == 3 {
            b.radius_px = 1.5;
        }
    }
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 3);
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_exact_and_reported(&got, &pose, &[0, 2, 3], &tri, 3, "partly hidden");
}

#[test]
fn a_recovered_circle_smaller_than_the_ball_is_dropped_too() {
    // Given camera 1's view of left recovered by a circle fit that found a circle half
    // the ball's size, its centre 0.8 px off (fitted to part of an outline), when
    // solving, then that view is dropped like a whole-looking small blob: the exact pose
    // from the other views, and the reason given.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    for b in &mut dets[1].as_mut().unwrap().blobs {
        if b.marker == 3 {
            b.radius_px = 1.8;
            b.recovered = true;
            b.center_px.x += 0.8;
        }
    }
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 4);
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_exact_and_reported(&got, &pose, &[0, 1, 2, 3], &tri, 3, "partly hidden");
}

#[test]
fn a_marker_seen_by_one_camera_is_reported() {
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let t = tracker();
    let mut dets = exact_detections(&rig, &body, &pose);
    dets[1].as_mut().unwrap().blobs.retain(|b| b.marker != 3);
    dets[0] = Err(CameraMiss::NoImage);
    let tri = t.triangulate(&dets);
    assert!(tri.markers.is_empty());
    assert_eq!(tri.rejected.len(), 3);
    assert!(
        tri.rejected[0]
            .reason
            .contains("seen only by camera \"right\"")
    );
}

#[test]
fn a_marker_off_the_body_geometry_is_dropped() {
    // Given a 3-D marker displaced by 5 cm (a reflection mistaken for it), the fit
    // residual with it is ≈ 2 cm, above the 15 mm limit; without it, exact.
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut t = tracker();
    let dets = exact_detections(&rig, &body, &pose);
    let mut tri = t.triangulate(&dets);
    tri.markers[2].point_in_ref_m.x += 0.05;
    let got = t.solve_pose(0, &mut tri).unwrap();
    assert_eq!(got.markers_used, vec![0, 1, 3]);
    assert!(
        tri.rejected
            .iter()
            .any(|r| r.marker == 2 && r.reason.contains("does not fit"))
    );
    assert_eq!(
        tri.markers.len(),
        3,
        "the dropped marker is no longer reported as used"
    );
}

#[test]
fn world_frame_starts_at_the_first_pose() {
    let pose = true_pose();
    let mut w = WorldFrame::new(FrameOfReference::World, None);
    let first = w.convert(&pose);
    assert!(
        (first.to_homogeneous() - Isometry3::<f64>::identity().to_homogeneous())
            .abs()
            .max()
            < 1e-12
    );
    // Move 10 cm forward along the body x axis: the world pose says exactly that.
    let moved = pose * Isometry3::translation(0.1, 0.0, 0.0);
    let w2 = w.convert(&moved);
    assert!((w2.translation.vector - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12);
    // Camera mode is the identity map.
    let mut c = WorldFrame::new(FrameOfReference::Camera, None);
    assert_eq!(c.convert(&moved), moved);
}

#[test]
fn a_stored_origin_is_used() {
    let pose = true_pose();
    let mut w = WorldFrame::new(
        FrameOfReference::World,
        Some(pose * Isometry3::translation(0.0, 0.0, -1.0)),
    );
    let got = w.convert(&pose);
    // The stored start was 1 m above (z down): the vehicle is 1 m below it.
    assert!((got.translation.vector - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
}

#[test]
fn one_camera_rig_is_refused() {
    let mut rig = paper_rig();
    rig.cameras.truncate(1);
    let e = Tracker::new(&rig, &quad(), TrackerConfig::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("needs at least 2"));
}

/// The vehicle 3 m out, level, at `yaw` rad.
fn flip_pose(yaw: f64) -> Isometry3<f64> {
    let level = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2);
    Isometry3::from_parts(
        Translation3::new(0.5, 0.2, 3.0),
        level * UnitQuaternion::from_euler_angles(0.0, -0.03, yaw),
    )
}

/// `pose` seen whole by camera 0 and only at front and back by camera 1, solved by `t`
/// at `t_ns`: front and back triangulate, right and left are single views of camera 0,
/// and the turn about the front–back line has two local minima.
fn flip_case_with(
    t: &mut Tracker,
    t_ns: TimeNs,
    pose: &Isometry3<f64>,
) -> Result<BodyPose, InvalidPose> {
    let (_, dets) = flip_detections(pose);
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 2);
    t.solve_pose(t_ns, &mut tri)
}

/// One camera's detections, as [`Tracker::detect`] gives them.
type CameraDetections = Result<Detections, CameraMiss>;

/// Every marker's exact image in both cameras at `pose`, and the same with camera 1's
/// right and left left out (the flip case's detections).
fn flip_detections(pose: &Isometry3<f64>) -> (Vec<CameraDetections>, Vec<CameraDetections>) {
    let full = exact_detections(&paper_rig(), &quad(), pose);
    let mut dets = full.clone();
    dets[1]
        .as_mut()
        .unwrap()
        .blobs
        .retain(|b| b.marker == 0 || b.marker == 2);
    (full, dets)
}

fn flip_case(yaw: f64) -> (Isometry3<f64>, Result<BodyPose, InvalidPose>) {
    let pose = flip_pose(yaw);
    (pose, flip_case_with(&mut tracker(), 0, &pose))
}

/// A tracker that posed the vehicle at `yaw0` (every marker in both cameras) at t = 0.
fn tracker_posed_at(yaw0: f64) -> Tracker {
    let mut t = tracker();
    let dets = exact_detections(&paper_rig(), &quad(), &flip_pose(yaw0));
    let mut tri = t.triangulate(&dets);
    t.solve_pose(0, &mut tri).unwrap();
    t
}

#[test]
fn ambiguous_turns_are_told_apart_by_a_recent_pose() {
    // Given a tracker that posed the vehicle 1.7° of yaw earlier, one frame (33 ms)
    // ago, when the views allow two turns that fit alike, then the turn it had is
    // given: the exact pose.
    let mut t = tracker_posed_at(0.127);
    let pose = flip_pose(0.157);
    let got = flip_case_with(&mut t, 33_333_333, &pose).unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
}

#[test]
fn a_stale_pose_does_not_tell_ambiguous_turns_apart() {
    // Given the same pose, but from a second ago, when solving, then no pose.
    let mut t = tracker_posed_at(0.127);
    let e = flip_case_with(&mut t, 1_000_000_000, &flip_pose(0.157))
        .unwrap_err()
        .to_string();
    assert!(e.contains("allow two turns"), "{e}");
}

#[test]
fn a_second_turn_that_fits_far_worse_is_no_ambiguity() {
    // Given the case at yaw 0.0942 rad, whose second minimum (173° away) reprojects at
    // RMS 1.2 px — inside the 2 px view limit, but far beyond the centre noise — when
    // solving, then the exact pose is given.
    let (pose, got) = flip_case(0.0942);
    let got = got.unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
}

#[test]
fn a_second_turn_that_fits_about_as_well_is_ambiguous() {
    // Given the case at yaw 0.157 rad, whose second minimum reprojects at RMS 0.20 px
    // (within the centre noise of the best's 0.00), when solving, then no pose: the
    // views cannot tell the two turns apart.
    let (_, got) = flip_case(0.157);
    let e = got.unwrap_err().to_string();
    assert!(e.contains("allow two turns"), "{e}");
}

/// The flip case at yaw 0.157 (two turns that fit alike) as a fresh tracker solves it,
/// with what a search where a turn puts the markers would find: camera 1's images of
/// right and left, which its first detection missed, found when a search's prediction
/// lies within its region of interest (2 r + 24 px) of them (`hidden_found`), or nothing.
fn flip_resolved(hidden_found: bool) -> (Isometry3<f64>, Result<BodyPose, InvalidPose>, usize) {
    let pose = flip_pose(0.157);
    let mut t = tracker();
    let (full, mut dets) = flip_detections(&pose);
    let mut tri = t.triangulate(&dets);
    let mut got = t.solve_pose(0, &mut tri);
    assert!(
        got.as_ref()
            .is_err_and(|e| e.to_string().contains("allow two turns")),
        "{got:?}"
    );
    let mut searches = 0;
    let mut search = |_: &mut MarkerDetector, cam: usize, plan: &[Search]| {
        searches += 1;
        let seen = full[cam].as_ref().ok()?;
        let blobs = plan
            .iter()
            .enumerate()
            .filter_map(|(m, p)| match p {
                Search::Known {
                    center_px,
                    radius_px,
                } if hidden_found => seen
                    .blobs
                    .iter()
                    .find(|b| {
                        b.marker == m && (b.center_px - center_px).norm() <= 2.0 * radius_px + 24.0
                    })
                    .cloned(),
                _ => None,
            })
            .collect();
        Some(Detections {
            camera: cam,
            t_ns: 0,
            blobs,
        })
    };
    t.resolve_with(0, &mut dets, &mut tri, &mut got, &mut search);
    (pose, got, searches)
}

#[test]
fn two_turns_that_fit_alike_are_told_apart_by_looking_where_each_puts_the_markers() {
    // Given two triangulated markers and single views that allow two turns alike, and a
    // camera whose first search missed the other two markers, when each turn's
    // predicted places are searched again, then only the true turn finds them there:
    // the exact pose, from all four markers.
    let (pose, got, searches) = flip_resolved(true);
    let got = got.unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
    assert_eq!(got.markers_used, [0, 1, 2, 3]);
    assert!(searches >= 2, "each turn searched: {searches}");
}

#[test]
fn two_turns_stay_ambiguous_when_looking_again_finds_nothing() {
    // Given the same, when the searches where each turn puts the markers find nothing,
    // then no pose: the ambiguity stands, no turn is guessed.
    let (_, got, _) = flip_resolved(false);
    let e = got.unwrap_err().to_string();
    assert!(e.contains("allow two turns"), "{e}");
}

/// The vehicle at `yaw0` posed at t = 0 with every marker in both cameras; then, one
/// frame later, the vehicle at `pose` seen whole by camera 1 and only at front by
/// camera 0 (the others hidden from it, or lost on a background of their colour):
/// one triangulated marker and three single views.
fn one_triangulated_case(t: &mut Tracker, pose: &Isometry3<f64>) -> Result<BodyPose, InvalidPose> {
    let mut dets = exact_detections(&paper_rig(), &quad(), pose);
    dets[0].as_mut().unwrap().blobs.retain(|b| b.marker == 0);
    let mut tri = t.triangulate(&dets);
    assert_eq!(tri.markers.len(), 1);
    assert_eq!(tri.single_views.len(), 3);
    t.solve_pose(33_333_333, &mut tri)
}

#[test]
fn one_marker_in_both_cameras_and_three_in_one_give_the_pose_while_tracking() {
    // Given a tracker that posed the vehicle one frame ago, 1.7° of yaw and 1 cm away,
    // when camera 0 sees only front and camera 1 sees all four, then the pixel fit from
    // the predicted pose gives the exact pose from all four markers.
    let mut t = tracker_posed_at(0.127);
    let mut pose = flip_pose(0.157);
    pose.translation.vector.x += 0.01;
    let got = one_triangulated_case(&mut t, &pose).unwrap();
    let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose);
    assert!(dt < 1e-7 && dr < 1e-7, "dt {dt} dr {dr}");
    assert_eq!(got.markers_used, vec![0, 1, 2, 3]);
}

#[test]
fn one_triangulated_marker_is_no_pose_without_a_prediction() {
    // Given a fresh tracker (nothing to start the fit from, nothing to check it
    // against), when solving the same views, then no pose.
    let e = one_triangulated_case(&mut tracker(), &flip_pose(0.157)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "only 1 marker(s) triangulated (front); a pose needs 3"
    );
}

#[test]
fn one_triangulated_marker_is_no_pose_after_a_jump() {
    // Given a tracker that posed the vehicle one frame ago 0.3 m from where it is now
    // (beyond PREDICTED_POSITION_M: it jumped, or the last pose was wrong), when solving,
    // then no pose: the prediction is no witness for the fit.
    let mut t = tracker_posed_at(0.157);
    let mut pose = flip_pose(0.157);
    pose.translation.vector.x += 0.3;
    assert!(one_triangulated_case(&mut t, &pose).is_err());
}

/// The true pose seen exactly by both cameras, camera 1 only at `cam1_markers`, with
/// camera 1's view of front 1 px off: how far the tracker's pose lies from the
/// least-squares and from the Huber fit of those views (both started at the truth),
/// metres.
fn distances_to_both_fits(cam1_markers: &[usize]) -> (f64, f64) {
    let (rig, body, pose) = (paper_rig(), quad(), true_pose());
    let mut dets = exact_detections(&rig, &body, &pose);
    let d1 = dets[1].as_mut().unwrap();
    d1.blobs.retain(|b| cam1_markers.contains(&b.marker));
    for b in &mut d1.blobs {
        if b.marker == 0 {
            b.center_px.x += 1.0;
        }
    }
    let cams: Vec<Camera> = rig.cameras.iter().map(Camera::new).collect();
    let obs: Vec<PixelObservation<'_>> = dets
        .iter()
        .zip(&cams)
        .flat_map(|(d, camera)| {
            // The tracker fits the sphere centres' projections, not the images' centres.
            d.as_ref().unwrap().blobs.iter().map(|b| PixelObservation {
                camera,
                point_in_body_m: Point3::from(body.markers[b.marker].position_in_body_m),
                center_px: camera.sphere_centre_px(b.center_px, b.radius_px).unwrap(),
                weight: 1.0,
            })
        })
        .collect();
    let ls = kestrel_geometry::refine_body_pose(&obs, &pose, 50).unwrap();
    let huber = kestrel_geometry::refine_body_pose_robust(&obs, &pose, 50, HUBER_PX).unwrap();
    let mut t = tracker();
    let mut tri = t.triangulate(&dets);
    let got = t.solve_pose(0, &mut tri).unwrap().ref_from_body;
    let (to_ls, _) = kestrel_geometry::se3::pose_error(&got, &ls.ref_from_body);
    let (to_huber, _) = kestrel_geometry::se3::pose_error(&got, &huber.ref_from_body);
    (to_ls, to_huber)
}

#[test]
fn the_pixel_fit_is_robust_when_every_camera_can_spare_a_view() {
    // Given all four markers in both cameras and camera 1's front 1 px off, when
    // solving, then the pose is the Huber fit's (1 µm, its stopping step, against a
    // least-squares answer that differs by far more).
    let (to_ls, to_huber) = distances_to_both_fits(&[0, 1, 2, 3]);
    assert!(
        to_huber < 1e-5 && to_ls > 1e-4,
        "Huber {to_huber} m, LS {to_ls} m"
    );
}

#[test]
fn the_pixel_fit_keeps_least_squares_when_a_camera_has_two_views() {
    // Given camera 1 seeing only front and back, front 1 px off, when solving, then the
    // pose is the least-squares fit's: down-weighting one of camera 1's two views would
    // leave the depth to camera 0.
    let (to_ls, to_huber) = distances_to_both_fits(&[0, 2]);
    assert!(
        to_ls < 1e-7 && to_huber > 1e-5,
        "LS {to_ls} m, Huber {to_huber} m"
    );
}

/// Given a vehicle moving at a constant 0.8 m/s and turning at 1.5 rad/s (tracked at 0
/// and 66.7 ms, so the tracker knows both velocities) and a frame set at 133.3 ms whose
/// camera 1 captured 25 ms after camera 0 (free-running webcams), with exact images of
/// the vehicle where it was at each capture: when the set is solved at camera 0's time
/// with the capture times, the pose is exact (constant velocities, which the shift
/// models exactly: the slopes of the poses are exact); without them it is off by
/// millimetres (the 20 mm and 2.1° camera 1 saw the vehicle move, spread over the pose),
/// and with the compensation switched off likewise.
#[test]
fn views_captured_at_different_times_are_fitted_at_their_own_times() {
    let (rig, body) = (paper_rig(), quad());
    let v = Vector3::new(0.6, 0.1, -0.5).normalize() * 0.8;
    let w = Vector3::new(0.2, -1.0, 0.3).normalize() * 1.5;
    let pose_at = |t_ns: TimeNs| {
        let mut p = true_pose();
        let t = t_ns as f64 * 1e-9;
        p.translation.vector += v * t;
        p.rotation = kestrel_geometry::se3::so3_exp(&(w * t)) * p.rotation;
        p
    };
    let frame_ns: TimeNs = 66_666_667;
    let skew_ns: TimeNs = 25_000_000;
    let solve = |config: TrackerConfig, with_times: bool| {
        let mut t = Tracker::new(&rig, &body, config).unwrap();
        for k in 0..2 {
            let mut tri = t.triangulate(&exact_detections(&rig, &body, &pose_at(k * frame_ns)));
            t.solve_pose(k * frame_ns, &mut tri).unwrap();
        }
        let t2 = 2 * frame_ns;
        let mut dets = exact_detections(&rig, &body, &pose_at(t2));
        dets[1] = exact_detections(&rig, &body, &pose_at(t2 + skew_ns)).remove(1);
        let times = if with_times {
            vec![Some(t2), Some(t2 + skew_ns)]
        } else {
            vec![Some(t2), Some(t2)]
        };
        let got = t.with_capture_times(t2, &times, |t| {
            let mut tri = t.triangulate(&dets);
            t.solve_pose(t2, &mut tri)
        });
        let got = got.unwrap();
        let (dt, dr) = kestrel_geometry::se3::pose_error(&got.ref_from_body, &pose_at(t2));
        dt + 0.17 * dr
    };
    let with = solve(TrackerConfig::default(), true);
    let without = solve(TrackerConfig::default(), false);
    let off = solve(
        TrackerConfig {
            compensate_skew: false,
            ..TrackerConfig::default()
        },
        true,
    );
    eprintln!(
        "pose error (translation + 0.17 m × rotation): with the capture times {with:.2e} m, \
         without {without:.2e} m"
    );
    assert!(with < 1e-6, "with the capture times: {with} m");
    assert!(without > 2e-3, "without: {without} m");
    assert!(
        (off - without).abs() < 1e-9,
        "switched off: {off} m, without: {without} m"
    );
}
