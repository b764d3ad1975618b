//! Issue 14: the quality report (coverage, warnings), the rig's consistency check, the
//! board chosen and the words of a rejection.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_calib::{
    BoardSize, CalibError, Coverage, DetectParams, GrayImage, LmParams, assess, calibrate_camera,
    calibrate_rig, find_chessboard, reproject,
};
use kestrel_sim::chessboard::{Chessboard, ChessboardRenderer, ViewSettings};
use kestrel_types::Intrinsics;
use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion, Vector3};

fn camera() -> Intrinsics {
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

/// 160×120 px: 16 × 12 cells of 10 px. A corner at (5, 5) falls in cell (0, 0), one at
/// (155, 115) in cell (15, 11): 2 of 192 cells, and the top-right and bottom-left image
/// corners stay empty.
#[test]
fn coverage_counts_cells_and_names_the_empty_image_corners() {
    let views = vec![vec![Point2::new(5.0, 5.0), Point2::new(155.0, 115.0)]];
    let c = Coverage::new(160, 120, &views);
    assert_eq!((c.cols, c.rows), (16, 12));
    assert_eq!(c.counts[0], 1);
    assert_eq!(c.counts[11 * 16 + 15], 1);
    assert!((c.percent() - 100.0 * 2.0 / 192.0).abs() < 1e-12);
    assert_eq!(c.empty_image_corners(), vec!["top-right", "bottom-left"]);
    // Corners outside the image are not counted.
    let c = Coverage::new(160, 120, &[vec![Point2::new(-3.0, 5.0)]]);
    assert_eq!(c.percent(), 0.0);
}

/// The warnings of issue 14: fewer than half the images usable, poor coverage, a board
/// never tilted; each with advice in words.
#[test]
fn assess_warns_and_advises() {
    let cam = camera();
    let obj = BoardSize { cols: 9, rows: 6 }.object_points(0.025);
    let mut rng = Rng::new(3);
    let views: Vec<Vec<Point2<f64>>> = (0..8)
        .map(|_| noisy(reproject(&cam, &random_pose(&mut rng), &obj), 0.1, &mut rng))
        .collect();
    let cal = calibrate_camera(&obj, &views, 640, 480, &LmParams::default()).unwrap();
    // 8 of 20 images usable.
    let (_, q) = assess(&cal, &views, 20);
    assert!(
        q.warnings
            .iter()
            .any(|w| w.contains("only 8 of 20 images were usable")),
        "{q:?}"
    );
    assert!(q.advice.iter().any(|a| a.contains("take more views")));
    // The boards of these poses stay near the image centre (±0.08 m at 0.45–0.7 m):
    // the image corners are never covered.
    assert!(q.coverage_pct < 100.0);
    assert!(
        q.advice
            .iter()
            .any(|a| a.starts_with("cover the corners of the image")),
        "{q:?}"
    );
    assert!(q.max_tilt_deg > 20.0);
    // The same calibration with every board facing the camera: no tilt.
    let mut flat = cal.clone();
    for p in flat.cam_from_board.iter_mut() {
        p.rotation = UnitQuaternion::identity();
    }
    let (_, q) = assess(&flat, &views, 8);
    assert!(q.max_tilt_deg < 1e-6);
    assert!(
        q.warnings.iter().any(|w| w.contains("never tilted")),
        "{q:?}"
    );
    assert!(q.advice.iter().any(|a| a.contains("tilt the board more")));
    assert!(!q.warnings.iter().any(|w| w.contains("fewer than half")));
}

/// A stereo set where camera 1's corners of view 3 are those of another board pose: the
/// view is reported and left out, and the extrinsics still come back within 4σ.
#[test]
fn rig_rejects_a_view_of_another_board() {
    let cam0 = camera();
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
    let mut obs: Vec<Vec<Option<Vec<Point2<f64>>>>> = (0..10)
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
    let other = random_pose(&mut rng);
    obs[3][1] = Some(noisy(
        reproject(&cam1, &(cam1_from_cam0 * other), &obj),
        0.2,
        &mut rng,
    ));
    let rig = calibrate_rig(&obj, &[cam0, cam1], &obs, false, &LmParams::default()).unwrap();
    assert_eq!(rig.rejected.len(), 1, "{:?}", rig.rejected);
    assert_eq!((rig.rejected[0].view, rig.rejected[0].camera), (3, 1));
    assert!(rig.rejected[0].transfer_rms_px > 10.0);
    let est = rig.cam_from_ref[1];
    let d_t = est.translation.vector - cam1_from_cam0.translation.vector;
    let s = rig.extrinsics_std[1];
    for k in 0..3 {
        assert!(
            d_t[k].abs() <= 4.0 * s[3 + k],
            "translation {k}: {}",
            d_t[k]
        );
    }
    // Without the bad view nothing is rejected.
    obs.remove(3);
    let rig = calibrate_rig(&obj, &[cam0, cam1], &obs, false, &LmParams::default()).unwrap();
    assert!(rig.rejected.is_empty());
}

fn board(cols: usize, rows: usize, square_m: f64) -> Chessboard {
    Chessboard {
        inner_cols: cols,
        inner_rows: rows,
        square_m,
        margin_squares: 0.8,
        dark: 30,
        bright: 220,
    }
}

/// A board whose outer squares are cut by the image edge (every inner corner inside):
/// found, at the true corners (the 0.25 px bound of `synthetic.rs`).
#[test]
fn an_edge_cut_board_is_found() {
    let cam = camera();
    let b = board(9, 6, 0.025);
    let r = ChessboardRenderer::new(&cam);
    // The leftmost corner 16 px from the left edge: its outer square (≈ 30 px) is cut.
    let z = 0.5;
    let rot = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.25, 0.05));
    let mut x = (16.0 - cam.cx) / cam.fx * z;
    let mut truth = Vec::new();
    let mut pose = Isometry3::identity();
    for _ in 0..10 {
        pose = Isometry3::from_parts(Translation3::new(x, -0.06, z), rot);
        truth = r
            .corner_pixels(&b, &pose)
            .into_iter()
            .map(|p| p.unwrap())
            .collect::<Vec<Point2<f64>>>();
        let min_u = truth.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
        x += (16.0 - min_u) / cam.fx * z;
    }
    let min_u = truth.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
    assert!((min_u - 16.0).abs() < 1.0, "leftmost corner at u = {min_u}");
    let img = r.render(&b, &pose, &ViewSettings::default(), &mut Rng::new(8));
    let g = GrayImage::from_gray8(640, 480, &img).unwrap();
    let c = find_chessboard(&g, BoardSize { cols: 9, rows: 6 }, &DetectParams::default()).unwrap();
    for (p, t) in c.iter().zip(&truth) {
        assert!((p - t).norm() < 0.25, "{p} vs {t}");
    }
}

/// Two boards with the same inner corners: the larger in the image is taken, whichever
/// has the stronger corners; and a rejection speaks of the board asked for.
#[test]
fn the_largest_board_is_taken_and_rejections_name_the_board_asked_for() {
    let cam = camera();
    let r = ChessboardRenderer::new(&cam);
    let big = board(9, 6, 0.025);
    // Small and sharp (high contrast), upper left; big and softer, lower right.
    let small = board(9, 6, 0.018);
    let small_pose = Isometry3::from_parts(
        Translation3::new(-0.27, -0.16, 0.6),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, 0.0)),
    );
    let big_pose = Isometry3::from_parts(
        Translation3::new(-0.04, -0.01, 0.5),
        UnitQuaternion::from_scaled_axis(Vector3::new(-0.2, 0.3, 0.1)),
    );
    let settings = kestrel_sim::chessboard::CaptureSettings {
        light_gain: [1.0, 0.6],
        light_angle_rad: std::f64::consts::FRAC_PI_4,
        ..Default::default()
    };
    let img = r.render_capture(
        &[(small, small_pose), (big, big_pose)],
        &settings,
        &mut Rng::new(2),
    );
    let g = GrayImage::from_gray8(640, 480, &img).unwrap();
    let size = BoardSize { cols: 9, rows: 6 };
    let c = find_chessboard(&g, size, &DetectParams::default()).unwrap();
    let truth = r.corner_pixels(&big, &big_pose);
    for (p, t) in c.iter().zip(&truth) {
        assert!((p - t.unwrap()).norm() < 0.5, "{p} vs {}", t.unwrap());
    }
    // Asked for 10×6 and 8×6, the message is about that board.
    for (cols, rows) in [(10, 6), (8, 6)] {
        let e =
            find_chessboard(&g, BoardSize { cols, rows }, &DetectParams::default()).unwrap_err();
        let CalibError::BoardNotFound { reason } = e else {
            panic!("{e}")
        };
        assert!(reason.contains(&format!("{cols}×{rows}")), "{reason}");
        assert!(
            reason.starts_with(&format!("no complete {cols}×{rows}"))
                || reason.starts_with(&format!("no {cols}×{rows} board")),
            "{reason}"
        );
    }
}
