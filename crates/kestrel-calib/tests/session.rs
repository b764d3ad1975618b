//! The calibration session (`kestrel_calib::session`): views of a known rig and board,
//! projected through the truth, go in; the rig that comes out is the truth within the
//! 4σ of `synthetic.rs`, views are matched by key, and every refusal names the camera
//! and file in the words `kestrel calibrate` prints.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_calib::StereoPair;
use kestrel_calib::session::match_views;
use kestrel_calib::{
    BoardSize, CalibError, CameraViews, KnownIntrinsics, LmParams, SessionOptions,
    calibrate_session, calibrate_views, pair_rms_px, reproject,
};
use kestrel_geometry::rigs::two_camera_rig;
use kestrel_types::rng::Rng;
use kestrel_types::{Intrinsics, Rig};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

/// Pixel noise of the synthetic detections, per coordinate.
const SIGMA_PX: f64 = 0.2;

/// The true rig: kestrel-geometry's two-camera VGA rig (12 cm baseline, each camera
/// turned in by 3°, 56° horizontal field of view), given lens distortion, and camera 1
/// a principal point and fy of its own.
fn truth() -> Rig {
    let mut rig = two_camera_rig(0.12, 3.0, 56.0);
    rig.cameras[0].intrinsics.distortion = [-0.28, 0.11, 0.0012, -0.0008, -0.02];
    let r = &mut rig.cameras[1].intrinsics;
    r.distortion = [-0.2, 0.05, 0.0, 0.001, 0.0];
    (r.cx, r.cy, r.fy) = (r.cx - 4.0, r.cy + 3.5, r.fy + 2.0);
    rig
}

fn left() -> Intrinsics {
    truth().cameras[0].intrinsics
}

fn right() -> Intrinsics {
    truth().cameras[1].intrinsics
}

/// `right_from_left` (camera 0 is the reference).
fn right_from_left() -> Isometry3<f64> {
    truth().cameras[1].cam_from_ref
}

/// The pair's extrinsics are the truth within 4σ of its own σ, per rotation-perturbation
/// (left perturbation: est = exp(δ)·true) and translation component.
fn assert_within_4_sigma(p: &StereoPair) {
    let truth = right_from_left();
    let d_rot = (p.cam_from_ref.rotation * truth.rotation.inverse()).scaled_axis();
    let d_t = p.cam_from_ref.translation.vector - truth.translation.vector;
    for k in 0..3 {
        assert!(
            d_rot[k].abs() <= 4.0 * p.std_rotation_rad[k],
            "rotation {k}: {} σ {}",
            d_rot[k],
            p.std_rotation_rad[k]
        );
        assert!(
            d_t[k].abs() <= 4.0 * p.std_translation_m[k],
            "translation {k}: {} σ {}",
            d_t[k],
            p.std_translation_m[k]
        );
    }
}

fn obj() -> Vec<Point3<f64>> {
    BoardSize { cols: 9, rows: 6 }.object_points(0.025)
}

/// Board pose `k` in the left camera: tilted 0.25–0.6 rad about an axis that turns by
/// the golden angle from view to view (so no two views are parallel), its centre
/// 0.5–0.62 m away and within ±6 cm of the optical axis.
fn board_pose(k: usize) -> Isometry3<f64> {
    let a = k as f64 * 2.399_963;
    let tilt = 0.25 + 0.35 * (k % 4) as f64 / 3.0;
    let rot = UnitQuaternion::from_scaled_axis(Vector3::new(a.cos(), a.sin(), 0.0) * tilt)
        * UnitQuaternion::from_scaled_axis(Vector3::z() * 0.3 * (0.7 * a).sin());
    let centre = Vector3::new(0.1, 0.0625, 0.0);
    let t = Vector3::new(
        0.06 * (1.3 * a).sin(),
        0.04 * (0.9 * a).cos(),
        0.5 + 0.03 * (k % 5) as f64,
    ) - rot * centre;
    Isometry3::from_parts(Translation3::from(t), rot)
}

/// The board's corners as `cam` sees board pose `cam_from_board`, with Gaussian noise.
fn detect(cam: &Intrinsics, cam_from_board: &Isometry3<f64>, rng: &mut Rng) -> Vec<Point2<f64>> {
    reproject(cam, cam_from_board, &obj())
        .into_iter()
        .map(|p| {
            Point2::new(
                p.x + rng.gauss(0.0, SIGMA_PX),
                p.y + rng.gauss(0.0, SIGMA_PX),
            )
        })
        .collect()
}

fn opts() -> SessionOptions {
    SessionOptions {
        board: "9x6".into(),
        refine_jointly: false,
        lm: LmParams::default(),
    }
}

/// `n` views of both cameras keyed `01`, `02`, …; the right camera's views are added in
/// reverse order (matching is by key, not position).
fn stereo_views(n: usize, seed: u64) -> (CameraViews, CameraViews) {
    let mut rng = Rng::new(seed);
    let mut l = CameraViews::new("left");
    let mut r_views = Vec::new();
    for k in 0..n {
        let p = board_pose(k);
        let key = format!("{:02}", k + 1);
        l.push_image(
            key.clone(),
            format!("imgs/left{key}.png"),
            640,
            480,
            Ok(detect(&left(), &p, &mut rng)),
        )
        .unwrap();
        let c = detect(&right(), &(right_from_left() * p), &mut rng);
        r_views.push((key, c));
    }
    let mut r = CameraViews::new("right");
    for (key, c) in r_views.into_iter().rev() {
        r.push_image(key.clone(), format!("imgs/right{key}.png"), 640, 480, Ok(c))
            .unwrap();
    }
    (l, r)
}

/// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`, the order of `intrinsics_std`.
fn params(i: &Intrinsics) -> [f64; 9] {
    let d = i.distortion;
    [i.fx, i.fy, i.cx, i.cy, d[0], d[1], d[2], d[3], d[4]]
}

/// Given 12 stereo views (plus one view only the left camera has and one where the right
/// camera missed the board), when the session runs, then the rig is the truth's: its
/// cameras in order with their names, each camera's intrinsics the truth within 4σ of
/// its calibration's σ (the bound of `synthetic.rs`), carried into the rig as they are,
/// and the extrinsics from the views both cameras saw. (The extrinsics' σ with fixed
/// intrinsics leaves out the intrinsics' own error, so the extrinsics are checked
/// against the truth where that bound holds: known true intrinsics, joint refinement.)
#[test]
fn a_stereo_session_recovers_the_rig() {
    let (mut l, mut r) = stereo_views(12, 5);
    let mut rng = Rng::new(9);
    for k in [13, 14] {
        l.push_image(
            format!("{k}"),
            format!("imgs/left{k}.png"),
            640,
            480,
            Ok(detect(&left(), &board_pose(k), &mut rng)),
        )
        .unwrap();
    }
    r.push_image("14", "imgs/right14.png", 640, 480, Err("no board".into()))
        .unwrap();
    let s = calibrate_session(vec![(l, None), (r, None)], &obj(), &opts()).unwrap();

    let truth = truth();
    assert_eq!(s.rig.cameras.len(), 2);
    assert_eq!(s.rig.ref_from_world, None);
    for ((c, spec), t) in s.cameras.iter().zip(&s.rig.cameras).zip(&truth.cameras) {
        assert_eq!((&spec.name, &c.name), (&t.name, &t.name));
        let k = c.calibration.as_ref().unwrap();
        assert_eq!(c.source, "calibrated");
        assert_eq!((c.width, c.height), (640, 480));
        // Fixed intrinsics: the rig carries the camera calibration's own.
        assert_eq!(spec.intrinsics, k.intrinsics);
        let (est, tru) = (params(&k.intrinsics), params(&t.intrinsics));
        for i in 0..9 {
            assert!(
                (est[i] - tru[i]).abs() <= 4.0 * k.intrinsics_std[i],
                "{} parameter {i}: {} vs {} (σ {})",
                c.name,
                est[i],
                tru[i],
                k.intrinsics_std[i]
            );
        }
        // Per-view RMS: set exactly for the views with the board, in their order.
        let found: Vec<f64> = c.views.iter().filter_map(|v| v.rms_px).collect();
        assert_eq!(found, k.per_view_rms_px);
        assert_eq!(c.views_used(), c.views_found());
        assert!(
            c.views
                .iter()
                .all(|v| v.corners.is_ok() == v.rms_px.is_some())
        );
        assert!(c.quality.is_some());
    }
    assert_eq!(s.cameras[0].views_found(), 14);
    assert_eq!(s.cameras[1].views_found(), 12);

    let st = s.stereo.as_ref().unwrap();
    let keys: Vec<String> = (1..=12).map(|k| format!("{k:02}")).collect();
    assert_eq!(st.view_keys, keys, "views seen by both cameras, sorted");
    assert_eq!(st.views, 12);
    assert!(st.rejected.is_empty(), "{:?}", st.rejected);
    let p = &st.pairs[0];
    assert_eq!(
        (p.camera, p.name.as_str(), p.reference.as_str()),
        (1, "right", "left")
    );
    assert_eq!(p.views_used, 12);
    assert_eq!(s.rig.cameras[0].cam_from_ref, Isometry3::identity());
    assert_eq!(s.rig.cameras[1].cam_from_ref, p.cam_from_ref);
    assert!((p.baseline_m - p.cam_from_ref.translation.vector.norm()).abs() < 1e-15);
    // Two cameras that saw the same views: the pair's observations are all the rig's,
    // so the pair RMS is the rig fit's own RMS (over all corners).
    assert!(
        (p.rms_px - st.rms_px).abs() < 1e-12,
        "{} vs {}",
        p.rms_px,
        st.rms_px
    );
    assert_eq!(p.rig_rms_px, st.rms_px);
    // And that RMS is the noise: σ·√2 per 2-D error, less the fitted degrees of freedom
    // (√((m − n)/m) ≈ 0.97); the 8 % band of `synthetic.rs`.
    let expected = SIGMA_PX * std::f64::consts::SQRT_2;
    assert!(
        (st.rms_px / expected - 1.0).abs() < 0.08,
        "rms {}",
        st.rms_px
    );
}

/// The pair RMS of OpenCV's stereoCalibrate, by hand: camera 0 at 0.3 px over 4 views,
/// camera i at 0.5 px over 2: √((0.09·4 + 0.25·2) / 6) = √(0.86 / 6).
#[test]
fn pair_rms_is_the_rms_over_both_cameras_observations() {
    let hand = (0.86f64 / 6.0).sqrt();
    assert!((pair_rms_px(0.3, 4, 0.5, 2) - hand).abs() < 1e-15);
    // Equal figures give the figure; no observations give 0, not NaN.
    assert!((pair_rms_px(0.42, 7, 0.42, 3) - 0.42).abs() < 1e-15);
    assert_eq!(pair_rms_px(0.0, 0, 0.0, 0), 0.0);
}

/// A camera given one corner at `(tag, 0)` per view key; `None` keys have no board.
fn tagged(name: &str, views: &[(&str, Option<f64>)]) -> kestrel_calib::CameraResult {
    let mut v = CameraViews::new(name);
    for (key, tag) in views {
        let corners = tag
            .map(|t| vec![Point2::new(t, 0.0)])
            .ok_or_else(|| "no board".to_string());
        v.push_image(*key, format!("{name}/{key}.png"), 640, 480, corners)
            .unwrap();
    }
    let known = KnownIntrinsics {
        intrinsics: left(),
        source: "known.yaml".into(),
    };
    calibrate_views(v, Some(&known), &obj(), &opts()).unwrap()
}

/// Views are matched by key across cameras, whatever their order; a key enters the rig
/// fit when at least two cameras found the board in it.
#[test]
fn views_are_matched_by_key() {
    let a = tagged(
        "a",
        &[("03", Some(13.0)), ("01", Some(11.0)), ("02", Some(12.0))],
    );
    let b = tagged("b", &[("04", Some(24.0)), ("03", None), ("02", Some(22.0))]);
    let c = tagged("c", &[("05", Some(35.0)), ("03", Some(33.0))]);
    let (obs, keys) = match_views(&[a, b, c]);
    assert_eq!(keys, ["02", "03"]);
    let tags: Vec<Vec<Option<f64>>> = obs
        .iter()
        .map(|row| row.iter().map(|o| o.as_ref().map(|v| v[0].x)).collect())
        .collect();
    assert_eq!(
        tags,
        [
            vec![Some(12.0), Some(22.0), None],
            vec![Some(13.0), None, Some(33.0)]
        ]
    );
}

/// Known intrinsics are used as given (no calibration, no quality), and the extrinsics
/// from the true intrinsics are the truth within 4σ (the setting of `synthetic.rs`'s
/// stereo test).
#[test]
fn known_intrinsics_are_used_and_their_source_named() {
    let (l, r) = stereo_views(10, 6);
    let known = |i: Intrinsics, source: &str| {
        Some(KnownIntrinsics {
            intrinsics: i,
            source: source.into(),
        })
    };
    let s = calibrate_session(
        vec![
            (l, known(left(), "cal/left.yaml")),
            (r, known(right(), "cal/right.yaml")),
        ],
        &obj(),
        &opts(),
    )
    .unwrap();
    for (c, source) in s.cameras.iter().zip(["cal/left.yaml", "cal/right.yaml"]) {
        assert_eq!(c.source, source);
        assert!(c.calibration.is_none() && c.quality.is_none());
        assert_eq!(c.views_used(), 0);
        assert_eq!(c.views_found(), 10);
        assert!(c.views.iter().all(|v| v.rms_px.is_none()));
    }
    assert_eq!(s.rig.cameras[0].intrinsics, left());
    assert_eq!(s.rig.cameras[1].intrinsics, right());
    let p = &s.stereo.as_ref().unwrap().pairs[0];
    assert_eq!(s.rig.cameras[1].cam_from_ref, p.cam_from_ref);
    assert_within_4_sigma(p);
}

/// Joint refinement: the rig carries the refined intrinsics (not the per-camera ones),
/// fits at least as well as the fixed rig (it contains that problem), and its
/// extrinsics are the truth within 4σ of their own σ (`synthetic.rs`'s joint bound).
#[test]
fn joint_refinement_refines_the_rig_intrinsics() {
    let (l, r) = stereo_views(12, 5);
    let fixed =
        calibrate_session(vec![(l.clone(), None), (r.clone(), None)], &obj(), &opts()).unwrap();
    let o = SessionOptions {
        refine_jointly: true,
        ..opts()
    };
    let s = calibrate_session(vec![(l, None), (r, None)], &obj(), &o).unwrap();
    for (spec, c) in s.rig.cameras.iter().zip(&s.cameras) {
        assert_ne!(spec.intrinsics, c.intrinsics, "{}", c.name);
        assert_eq!(
            Some(c.intrinsics),
            c.calibration.as_ref().map(|k| k.intrinsics)
        );
    }
    let (st, st0) = (s.stereo.unwrap(), fixed.stereo.unwrap());
    assert!(
        st.rms_px <= st0.rms_px + 1e-9,
        "{} vs {}",
        st.rms_px,
        st0.rms_px
    );
    assert_within_4_sigma(&st.pairs[0]);
}

/// One camera: a rig of its intrinsics alone at the identity, no extrinsics.
#[test]
fn one_camera_gives_a_rig_of_its_intrinsics() {
    let (l, _) = stereo_views(8, 7);
    let s = calibrate_session(vec![(l, None)], &obj(), &opts()).unwrap();
    assert!(s.stereo.is_none());
    assert_eq!(s.rig.cameras.len(), 1);
    assert_eq!(s.rig.cameras[0].cam_from_ref, Isometry3::identity());
    assert_eq!(
        Some(s.rig.cameras[0].intrinsics),
        s.cameras[0].calibration.as_ref().map(|k| k.intrinsics)
    );
}

/// Right's view 03 holds the corners of another board pose: it is left out of the
/// extrinsics with a record naming both files, and the pair counts one view less.
#[test]
fn a_view_of_another_board_is_rejected_with_both_files_named() {
    let (l, r) = stereo_views(10, 8);
    let mut rng = Rng::new(11);
    let mut r2 = CameraViews::new("right");
    for v in r.views {
        let corners = if v.key == "03" {
            Ok(detect(
                &right(),
                &(right_from_left() * board_pose(20)),
                &mut rng,
            ))
        } else {
            v.corners
        };
        r2.push_image(v.key, v.file, 640, 480, corners).unwrap();
    }
    let s = calibrate_session(vec![(l, None), (r2, None)], &obj(), &opts()).unwrap();
    let st = s.stereo.unwrap();
    assert_eq!(st.rejected.len(), 1, "{:?}", st.rejected);
    let rej = &st.rejected[0];
    assert_eq!(
        (rej.view.as_str(), rej.camera, rej.camera_name.as_str()),
        ("03", 1, "right")
    );
    assert_eq!(
        (rej.file.as_str(), rej.reference_file.as_str()),
        ("right03.png", "left03.png")
    );
    assert!(rej.transfer_rms_px > 10.0, "{}", rej.transfer_rms_px);
    assert_eq!(
        rej.message(),
        format!(
            "view 03: left03.png and right03.png disagree on where the board is (transfer RMS {:.1} px through the other views' extrinsics): not the same board, or its corners numbered from the other end; right03.png left out of the extrinsics",
            rej.transfer_rms_px
        )
    );
    assert_eq!(st.pairs[0].views_used, 9);
    assert_eq!(st.views, 10);
    // The fit drops view 03 whole (only left is left in it), so both cameras' RMS are
    // over 9 views, and for two cameras the pair RMS is the rig RMS. (Regression: the
    // pair RMS counted left's view 03 too, n0 = 10, and printed 0.27361 px for a rig
    // RMS of 0.27357 px.)
    assert!(
        (st.pairs[0].rms_px - st.rms_px).abs() < 1e-12,
        "{} vs {}",
        st.pairs[0].rms_px,
        st.rms_px
    );
}

/// Two usable views of three: refused, every view listed with what was found.
#[test]
fn fewer_than_three_usable_views_is_refused() {
    let (l, _) = stereo_views(2, 1);
    let mut cam = CameraViews::new("left");
    for v in l.views {
        cam.push_image(v.key, v.file, 640, 480, v.corners).unwrap();
    }
    cam.push_image("03", "imgs/left03.png", 640, 480, Err("blurred".into()))
        .unwrap();
    let e = calibrate_views(cam, None, &obj(), &opts()).unwrap_err();
    assert!(
        matches!(
            e,
            CalibError::TooFewUsableViews {
                got: 2,
                need: 3,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "camera `left`: 2 usable views, need at least 3: imgs/left01.png (found), imgs/left02.png (found), imgs/left03.png (not found)"
    );
}

/// The board in none of the images: refused with the board as written and the first
/// image's reason.
#[test]
fn a_board_never_found_is_refused_with_the_first_reason() {
    let mut cam = CameraViews::new("left");
    cam.push_image(
        "01",
        "imgs/left01.png",
        640,
        480,
        Err("no 8×5 board".into()),
    )
    .unwrap();
    cam.push_image("02", "imgs/left02.png", 640, 480, Err("too dark".into()))
        .unwrap();
    let o = SessionOptions {
        board: "8x5".into(),
        ..opts()
    };
    let e = calibrate_views(cam, None, &obj(), &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "camera `left`: the 8x5 board was never found in its 2 images (e.g. imgs/left01.png: no 8×5 board); check --board (inner corners, COLSxROWS)"
    );
}

/// No image of the camera could be read.
#[test]
fn a_camera_without_a_readable_image_is_refused() {
    let mut cam = CameraViews::new("left");
    cam.push_unreadable("1", "imgs/1.jpg", "cannot read the image: truncated");
    cam.push_unreadable("2", "imgs/2.jpg", "cannot read the image: empty");
    assert_eq!(cam.size(), None);
    let e = calibrate_views(cam, None, &obj(), &opts()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "camera `left`: none of its 2 images could be read (e.g. imgs/1.jpg: cannot read the image: truncated)"
    );
}

/// An image of another size than the camera's first is refused when added, naming both.
#[test]
fn images_of_two_sizes_are_refused() {
    let mut cam = CameraViews::new("left");
    cam.push_unreadable("00", "imgs/00.png", "cannot read the image: empty");
    cam.push_image("01", "imgs/01.png", 640, 480, Err("no board".into()))
        .unwrap();
    let e = cam
        .push_image("02", "imgs/02.png", 320, 240, Err("no board".into()))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "camera `left`: imgs/02.png is 320×240 but imgs/01.png is 640×480; all images of a camera must have one size"
    );
    assert_eq!(cam.views.len(), 2, "the misfit is not added");
    assert_eq!(cam.size(), Some((640, 480)));
}

/// Known intrinsics for 320×480 images on a camera of 640×480 images.
#[test]
fn intrinsics_of_another_image_size_are_refused() {
    let (_, r) = stereo_views(3, 2);
    let known = KnownIntrinsics {
        intrinsics: Intrinsics {
            width: 320,
            ..right()
        },
        source: "cal/right.yaml".into(),
    };
    let e = calibrate_views(r, Some(&known), &obj(), &opts()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "cal/right.yaml: intrinsics for 320×480 images, but camera `right`'s images are 640×480"
    );
}

/// Two cameras whose boards were never seen in the same view: refused, naming both.
#[test]
fn cameras_sharing_no_view_are_refused() {
    let (l, r) = stereo_views(8, 3);
    let mut l2 = CameraViews::new("left");
    let mut r2 = CameraViews::new("right");
    for v in l.views.into_iter().filter(|v| v.key.as_str() <= "04") {
        l2.push_image(v.key, v.file, 640, 480, v.corners).unwrap();
    }
    for v in r.views.into_iter().filter(|v| v.key.as_str() > "04") {
        r2.push_image(v.key, v.file, 640, 480, v.corners).unwrap();
    }
    let e = calibrate_session(vec![(l2, None), (r2, None)], &obj(), &opts()).unwrap_err();
    assert_eq!(
        e,
        CalibError::NoSharedView {
            camera: "right".into(),
            reference: "left".into()
        }
    );
    assert_eq!(
        e.to_string(),
        "camera `right` shares no view in which both it and `left` found the board (views are matched by file number/stem)"
    );
}

/// A calibration that fails (one view with a corner missing) names the camera, with the
/// solver's reason as the source.
#[test]
fn a_failed_calibration_names_the_camera() {
    let (l, _) = stereo_views(3, 4);
    let mut cam = CameraViews::new("left");
    for mut v in l.views {
        if v.key == "02" {
            v.corners.as_mut().unwrap().pop();
        }
        cam.push_image(v.key, v.file, 640, 480, v.corners).unwrap();
    }
    let e = calibrate_views(cam, None, &obj(), &opts()).unwrap_err();
    let CalibError::CameraFailed { camera, source } = &e else {
        panic!("{e:?}")
    };
    assert_eq!(camera, "left");
    assert!(matches!(**source, CalibError::BadInput(_)), "{source:?}");
    assert_eq!(e.to_string(), "camera `left`: calibration failed");
    let inner = std::error::Error::source(&e).map(|s| s.to_string());
    assert_eq!(inner, Some(source.to_string()));
}
