//! Synthetic checks with known ground truth (issue 5, item 7, and analytic cases).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_calib::{
    BoardSize, CalibError, DetectParams, GrayImage, LmParams, calibrate_camera, calibrate_rig,
    find_chessboard, reproject,
};
use kestrel_sim::chessboard::{Chessboard, ChessboardRenderer, ViewSettings};
use kestrel_types::Intrinsics;
use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

fn true_camera() -> Intrinsics {
    Intrinsics {
        width: 640,
        height: 480,
        fx: 610.0,
        fy: 605.0,
        cx: 322.5,
        cy: 236.0,
        distortion: [-0.28, 0.11, 0.0012, -0.0008, -0.02],
    }
}

fn board() -> Chessboard {
    Chessboard {
        inner_cols: 9,
        inner_rows: 6,
        square_m: 0.025,
        margin_squares: 0.8,
        dark: 30,
        bright: 220,
    }
}

fn params(i: &Intrinsics) -> [f64; 9] {
    let d = i.distortion;
    [i.fx, i.fy, i.cx, i.cy, d[0], d[1], d[2], d[3], d[4]]
}

const NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];

/// Rendered views → detection → calibration recovers K and distortion within 4σ of the
/// LM's own standard deviations (σ̂ from the residual scatter). 4σ: a correct estimator
/// with Gaussian errors exceeds it with probability 6e-5 per parameter, so 9 parameters
/// fail by chance < 0.1 % of the time; a bias from the renderer or detector larger than
/// the noise fails it. Measured margins: all parameters within 1.3σ for a camera
/// without distortion; with this strong distortion (k1 = −0.28, like OpenCV's sample
/// camera) cx lands at 3.5σ. That is a systematic error of gradient corner refinement
/// on curved edges (OpenCV's cornerSubPix gives bit-for-bit the same corners on these
/// renders), which does not average down like noise, so σ̂ understates it.
///
/// The detected corners are also compared with the true projections. This bound is a
/// measured regression guard, not a derivation: the noise part of the error is ≈0.01 px
/// (σ_n = 2 grey levels on a 190-level edge), but gradient refinement (OpenCV's
/// cornerSubPix maths) has a deterministic, pose-dependent error that on noise-free
/// renders of these poses measured RMS 0.039 px, max 0.19 px. We require RMS ≤ 0.06 px
/// and max ≤ 0.25 px. That error varies from corner to corner like noise, so it enters
/// the LM's σ̂ and the 4σ check above stays valid.
#[test]
fn rendered_views_recover_intrinsics_within_4_sigma() {
    let cam = true_camera();
    let b = board();
    let r = ChessboardRenderer::new(&cam);
    let mut rng = Rng::new(20261213);
    let poses = r.random_poses(&b, 12, (0.35, 0.6), 12.0, &mut rng);
    assert_eq!(poses.len(), 12);
    let size = BoardSize { cols: 9, rows: 6 };
    // A webcam-like lens blur (σ = 1.5 px) and 2 grey levels of sensor noise.
    let settings = ViewSettings {
        background: 120,
        supersample: 4,
        blur_px: 1.5,
        noise_std: 2.0,
    };
    let mut views = Vec::new();
    let mut max_err: f64 = 0.0;
    let mut sum_sq = 0.0;
    let mut count = 0usize;
    for (v, pose) in poses.iter().enumerate() {
        let img = r.render(&b, pose, &settings, &mut rng);
        let g = GrayImage::from_gray8(640, 480, &img).unwrap();
        let c = find_chessboard(&g, size, &DetectParams::default())
            .unwrap_or_else(|e| panic!("view {v}: {e}"));
        let truth = r.corner_pixels(&b, pose);
        for (k, (p, t)) in c.iter().zip(&truth).enumerate() {
            let e = (p - t.unwrap()).norm();
            max_err = max_err.max(e);
            sum_sq += e * e;
            count += 1;
            assert!(e < 0.25, "view {v} corner {k}: {p} vs true {}", t.unwrap());
        }
        views.push(c);
    }
    let rms = (sum_sq / count as f64).sqrt();
    eprintln!("corner error vs truth: rms {rms:.4} px, max {max_err:.4} px");
    assert!(rms <= 0.06, "corner RMS error {rms}");
    let obj = size.object_points(b.square_m);
    let cal = calibrate_camera(&obj, &views, 640, 480, &LmParams::default()).unwrap();
    let (est, tru) = (params(&cal.intrinsics), params(&cam));
    for i in 0..9 {
        let err = est[i] - tru[i];
        eprintln!(
            "{}: {:.5} true {:.5} err {:+.5} σ {:.5}",
            NAMES[i], est[i], tru[i], err, cal.intrinsics_std[i]
        );
        assert!(
            err.abs() <= 4.0 * cal.intrinsics_std[i],
            "{}: error {err} > 4σ = {}",
            NAMES[i],
            4.0 * cal.intrinsics_std[i]
        );
    }
    assert!(cal.rms_px < 0.1, "rms {}", cal.rms_px);
}

fn random_pose(rng: &mut Rng) -> Isometry3<f64> {
    let axis = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0).normalize();
    let rot = UnitQuaternion::from_scaled_axis(axis * rng.range(0.2, 0.7))
        * UnitQuaternion::from_scaled_axis(Vector3::z() * rng.range(-0.4, 0.4));
    let centre = Vector3::new(0.1, 0.0625, 0.0);
    let t = Vector3::new(
        rng.range(-0.08, 0.08),
        rng.range(-0.05, 0.05),
        rng.range(0.45, 0.7),
    ) - rot * centre;
    Isometry3::from_parts(Translation3::from(t), rot)
}

fn noisy(px: Vec<Point2<f64>>, sigma: f64, rng: &mut Rng) -> Vec<Point2<f64>> {
    px.into_iter()
        .map(|p| Point2::new(p.x + rng.gauss(0.0, sigma), p.y + rng.gauss(0.0, sigma)))
        .collect()
}

/// Exact projections: the estimate is the truth up to the solver's tolerance.
#[test]
fn exact_projections_are_recovered_exactly() {
    let cam = true_camera();
    let obj = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    let mut rng = Rng::new(7);
    let views: Vec<Vec<Point2<f64>>> = (0..8)
        .map(|_| reproject(&cam, &random_pose(&mut rng), &obj))
        .collect();
    let cal = calibrate_camera(&obj, &views, 640, 480, &LmParams::default()).unwrap();
    let (est, tru) = (params(&cal.intrinsics), params(&cam));
    for i in 0..9 {
        // 1e-6 relative (1e-7 absolute for the small coefficients): far above the
        // double-precision floor of a converged Gauss–Newton solution.
        assert!(
            (est[i] - tru[i]).abs() <= 1e-6 * tru[i].abs().max(0.1),
            "{}: {} vs {}",
            NAMES[i],
            est[i],
            tru[i]
        );
    }
    assert!(cal.rms_px < 1e-6);
}

/// Gaussian pixel noise (σ = 0.3 px) over five seeds: every parameter within 4σ̂, and
/// σ̂ (the residual scale) within 10 % of the true σ (m − n ≈ 800 degrees of freedom
/// give σ̂ a relative spread of 1/√(2·800) ≈ 2.5 %).
#[test]
fn noisy_projections_within_4_sigma() {
    let cam = true_camera();
    let obj = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    for seed in 0..5u64 {
        let mut rng = Rng::new(100 + seed);
        let views: Vec<Vec<Point2<f64>>> = (0..10)
            .map(|_| noisy(reproject(&cam, &random_pose(&mut rng), &obj), 0.3, &mut rng))
            .collect();
        let cal = calibrate_camera(&obj, &views, 640, 480, &LmParams::default()).unwrap();
        let (est, tru) = (params(&cal.intrinsics), params(&cam));
        for i in 0..9 {
            let err = est[i] - tru[i];
            assert!(
                err.abs() <= 4.0 * cal.intrinsics_std[i],
                "seed {seed} {}: err {err} σ {}",
                NAMES[i],
                cal.intrinsics_std[i]
            );
        }
        let m = (2 * obj.len() * views.len()) as f64;
        let n = (9 + 6 * views.len()) as f64;
        let sigma_hat =
            (cal.rms_px.powi(2) * obj.len() as f64 * views.len() as f64 / (m - n)).sqrt();
        assert!(
            (sigma_hat / 0.3 - 1.0).abs() < 0.1,
            "seed {seed}: σ̂ {sigma_hat}"
        );
    }
}

/// A two-camera rig from noisy projections: the extrinsics come back within 4σ (per
/// rotation-perturbation and translation component), intrinsics fixed at the truth.
#[test]
fn stereo_extrinsics_within_4_sigma() {
    let cam0 = true_camera();
    let cam1 = Intrinsics {
        fx: 598.0,
        fy: 600.0,
        cx: 318.0,
        cy: 243.0,
        distortion: [-0.2, 0.05, 0.0, 0.001, 0.0],
        ..cam0
    };
    let cam1_from_cam0 = Isometry3::from_parts(
        Translation3::new(-0.12, 0.002, 0.004),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.06, 0.004)),
    );
    let obj = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    let mut rng = Rng::new(42);
    let obs: Vec<Vec<Option<Vec<Point2<f64>>>>> = (0..10)
        .map(|_| {
            let p = random_pose(&mut rng);
            vec![
                Some(noisy(reproject(&cam0, &p, &obj), 0.2, &mut rng)),
                Some(noisy(
                    reproject(&cam1, &(cam1_from_cam0 * p), &obj),
                    0.2,
                    &mut rng,
                )),
            ]
        })
        .collect();
    let rig = calibrate_rig(&obj, &[cam0, cam1], &obs, false, &LmParams::default()).unwrap();
    let est = rig.cam_from_ref[1];
    // Left perturbation: est.rotation = exp(δ)·true.rotation.
    let d_rot = (est.rotation * cam1_from_cam0.rotation.inverse()).scaled_axis();
    let d_t = est.translation.vector - cam1_from_cam0.translation.vector;
    let s = rig.extrinsics_std[1];
    for k in 0..3 {
        assert!(
            d_rot[k].abs() <= 4.0 * s[k],
            "rotation {k}: {} σ {}",
            d_rot[k],
            s[k]
        );
        assert!(
            d_t[k].abs() <= 4.0 * s[3 + k],
            "translation {k}: {} σ {}",
            d_t[k],
            s[3 + k]
        );
    }
    assert_eq!(rig.extrinsics_std[0], [0.0; 6]);
    // RMS of 2-D errors with σ = 0.2 px per coordinate: σ·√2 ≈ 0.283, reduced by the
    // fitted degrees of freedom (√((m − n)/m) ≈ 0.97 here); 5 % spread allowed.
    let expected = 0.2 * std::f64::consts::SQRT_2;
    assert!(
        (rig.rms_px / expected - 1.0).abs() < 0.08,
        "rms {}",
        rig.rms_px
    );
    // Joint refinement from slightly wrong intrinsics still finds the extrinsics.
    let mut off = cam1;
    off.fx += 3.0;
    let joint = calibrate_rig(&obj, &[cam0, off], &obs, true, &LmParams::default()).unwrap();
    // The joint problem contains the fixed one (same residuals, more unknowns), so its
    // optimum fits at least as well; and its extrinsics agree with the truth within
    // 4σ of its own (larger) standard deviations.
    let je = joint.cam_from_ref[1];
    let jt = je.translation.vector - cam1_from_cam0.translation.vector;
    for k in 0..3 {
        let s = joint.extrinsics_std[1][3 + k];
        assert!(
            jt[k].abs() <= 4.0 * s,
            "joint translation {k}: {} σ {s}",
            jt[k]
        );
    }
    assert!(
        joint.rms_px <= rig.rms_px + 1e-9,
        "{} vs {}",
        joint.rms_px,
        rig.rms_px
    );
}

#[test]
fn too_few_views_is_an_error() {
    let cam = true_camera();
    let obj = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    let mut rng = Rng::new(1);
    let views: Vec<Vec<Point2<f64>>> = (0..2)
        .map(|_| reproject(&cam, &random_pose(&mut rng), &obj))
        .collect();
    let e = calibrate_camera(&obj, &views, 640, 480, &LmParams::default()).unwrap_err();
    assert_eq!(e, CalibError::TooFewViews { got: 2, need: 3 });
    let mut bad = views.clone();
    bad.push(views[0][..10].to_vec());
    let e = calibrate_camera(&obj, &bad, 640, 480, &LmParams::default()).unwrap_err();
    assert!(e.to_string().contains("view 2 has 10 corners"), "{e}");
}

#[test]
fn blank_image_and_wrong_board_are_not_found_with_a_reason() {
    let blank = GrayImage::from_gray8(320, 240, &vec![128u8; 320 * 240]).unwrap();
    let e = find_chessboard(
        &blank,
        BoardSize { cols: 9, rows: 6 },
        &DetectParams::default(),
    )
    .unwrap_err();
    assert!(matches!(e, CalibError::BoardNotFound { .. }), "{e}");
    // A rendered 9×6 board asked for as 8×6 or 10×6.
    let cam = true_camera();
    let b = board();
    let r = ChessboardRenderer::new(&cam);
    let mut rng = Rng::new(5);
    let pose = r.random_poses(&b, 1, (0.4, 0.5), 12.0, &mut rng)[0];
    let img = GrayImage::from_gray8(
        640,
        480,
        &r.render(&b, &pose, &ViewSettings::default(), &mut rng),
    )
    .unwrap();
    assert!(
        find_chessboard(
            &img,
            BoardSize { cols: 9, rows: 6 },
            &DetectParams::default()
        )
        .is_ok()
    );
    for (c, rr) in [(8, 6), (10, 6), (9, 7)] {
        let e = find_chessboard(
            &img,
            BoardSize { cols: c, rows: rr },
            &DetectParams::default(),
        )
        .unwrap_err();
        eprintln!("{c}x{rr}: {e}");
        assert!(
            matches!(e, CalibError::BoardNotFound { .. }),
            "{c}x{rr}: {e}"
        );
    }
}

#[test]
fn board_size_parsing() {
    assert_eq!(
        BoardSize::parse("9x6").unwrap(),
        BoardSize { cols: 9, rows: 6 }
    );
    assert_eq!(
        BoardSize::parse(" 7X5 ").unwrap(),
        BoardSize { cols: 7, rows: 5 }
    );
    for bad in ["9", "9x", "x6", "1x6", "9x6x2", "nine x six", ""] {
        assert!(BoardSize::parse(bad).is_err(), "{bad:?}");
    }
    let p = BoardSize { cols: 3, rows: 2 }.object_points(0.5);
    assert_eq!(p[4], Point3::new(0.5, 0.5, 0.0));
}
