//! A rig calibration obtained the way a user gets one: chessboard views rendered by the
//! simulator's chessboard renderer through each true camera (with the webcam's blur and
//! noise), corners found by `kestrel_calib::find_chessboard`, each camera calibrated by
//! `calibrate_camera` from all its views, the extrinsics by `calibrate_rig` from the views
//! both cameras saw, intrinsics fixed — the steps `kestrel calibrate` runs on a folder.
//!
//! The views a user would take: per camera, close views of the board filling much of the
//! image (for the intrinsics), then views of the board held 1.8–3.6 m in front of the rig
//! where both cameras see it whole (for the extrinsics; they count for the intrinsics
//! too).

use crate::EvalError;
use kestrel_calib::{
    BoardSize, DetectParams, GrayImage, LmParams, calibrate_camera, calibrate_rig,
};
use kestrel_sim::chessboard::{Chessboard, ChessboardRenderer, ViewSettings};
use kestrel_types::rng::Rng;
use kestrel_types::{CameraSpec, Rig};
use nalgebra::{Isometry3, Point2, Point3, UnitQuaternion, Vector3};
use serde::Serialize;

/// How the simulated calibration is done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibSettings {
    /// The printed board.
    pub board: Chessboard,
    /// Close views per camera (intrinsics).
    pub intrinsic_views: usize,
    /// Views seen by both cameras (extrinsics).
    pub stereo_views: usize,
    /// Distance range of the close views, metres.
    pub intrinsic_distance_m: (f64, f64),
    /// Distance range of the shared views in front of the rig, metres.
    pub stereo_distance_m: (f64, f64),
    /// Rendering: the webcam preset's blur and noise (see [`CalibSettings::webcam`]).
    pub view: ViewSettings,
    /// Seed of the view poses and the noise.
    pub seed: u64,
}

impl CalibSettings {
    /// A 9 × 6 inner-corner board of 100 mm squares (10 × 7 squares, 1.0 × 0.7 m: an A0
    /// print on a board, big enough to be seen by both cameras 1.6–3.4 m away), 15 close
    /// views per camera (1.2–2 m) and 12 shared views, rendered with the
    /// `webcam` preset's figures: blur σ 0.7 px (its defocus σ 0.5 px combined with the
    /// bilinear demosaicing's ≈ 0.5 px: √(0.5² + 0.5²)) and noise σ 2 DN (the preset's
    /// ≈ 2 DN in the 8-bit output, `RenderConfig::webcam`).
    pub fn webcam(seed: u64) -> Self {
        CalibSettings {
            board: Chessboard {
                inner_cols: 9,
                inner_rows: 6,
                square_m: 0.1,
                margin_squares: 0.5,
                dark: 30,
                bright: 220,
            },
            intrinsic_views: 15,
            stereo_views: 12,
            intrinsic_distance_m: (1.2, 2.0),
            stereo_distance_m: (1.6, 3.4),
            view: ViewSettings {
                background: 120,
                supersample: 3,
                blur_px: 0.7,
                noise_std: 2.0,
            },
            seed,
        }
    }

    /// Fewer views (8 close, 6 shared) for quick runs and tests.
    pub fn quick(seed: u64) -> Self {
        CalibSettings {
            intrinsic_views: 8,
            stereo_views: 6,
            ..Self::webcam(seed)
        }
    }
}

/// A calibrated rig and its errors against the true one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Rig name (`parallel`, `converging`).
    pub alignment: String,
    /// Reprojection RMS of the extrinsic (rig) calibration, pixels.
    pub rms_px: f64,
    /// Reprojection RMS of each camera's intrinsic calibration, pixels.
    pub camera_rms_px: Vec<f64>,
    /// Views each camera's calibration used (found, and not dropped as outliers).
    pub views: Vec<usize>,
    /// Views in which each camera found the board.
    pub views_found: Vec<usize>,
    /// Views rendered per camera.
    pub views_rendered: usize,
    /// Views both cameras found (used for the extrinsics).
    pub stereo_views: usize,
    /// Per camera: relative error of fx, percent.
    pub focal_err_pct: Vec<f64>,
    /// Per camera: distance of the principal point from the true one, pixels.
    pub center_err_px: Vec<f64>,
    /// Per camera: largest |k1|, |k2|, |k3| found (the true lenses have none).
    pub distortion_max: Vec<f64>,
    /// Camera 1's rotation relative to camera 0: error angle, degrees.
    pub rotation_err_deg: f64,
    /// Camera 1's translation: error, millimetres.
    pub translation_err_mm: f64,
    /// Baseline length error (calibrated − true), millimetres.
    pub baseline_err_mm: f64,
}

/// Rounds of dropping outlying views and calibrating again.
pub const MAX_ROUNDS: usize = 4;

/// The per-view RMS above which a view is dropped: 3 × the median, and at least
/// 0.25 px. A correctly found view of this board with the noise and blur of
/// [`CalibSettings::webcam`] fits to ≈ 0.03–0.07 px RMS (the corner noise); a view with
/// one misplaced row of corners fits to several pixels; the floor keeps a clean set from
/// losing views to the spread of the noise.
pub fn outlier_limit_px(per_view_rms_px: &[f64]) -> f64 {
    let mut v = per_view_rms_px.to_vec();
    v.sort_by(f64::total_cmp);
    let median = v.get(v.len() / 2).copied().unwrap_or(0.0);
    (3.0 * median).max(0.25)
}

/// The pose in the reference frame of a virtual camera midway between cameras 0 and 1,
/// looking along the mean optical axis.
fn ref_from_mid(rig: &Rig) -> Isometry3<f64> {
    let a = rig.cameras[0].cam_from_ref.inverse();
    let b = rig.cameras[1].cam_from_ref.inverse();
    a.lerp_slerp(&b, 0.5)
}

fn outline(board: &Chessboard) -> [Point3<f64>; 4] {
    let s = board.square_m;
    let m = (1.0 + board.margin_squares) * s;
    let (x1, y1) = (
        board.inner_cols as f64 * s - s + m,
        board.inner_rows as f64 * s - s + m,
    );
    [
        Point3::new(-m, -m, 0.0),
        Point3::new(x1, -m, 0.0),
        Point3::new(-m, y1, 0.0),
        Point3::new(x1, y1, 0.0),
    ]
}

fn inside(
    cam: &CameraSpec,
    ref_from_board: &Isometry3<f64>,
    pts: &[Point3<f64>],
    border: f64,
) -> bool {
    let k = &cam.intrinsics;
    pts.iter().all(|p| {
        kestrel_geometry::project_point(k, &(cam.cam_from_ref * (ref_from_board * p))).is_some_and(
            |q| {
                q.x >= border
                    && q.y >= border
                    && q.x <= k.width as f64 - 1.0 - border
                    && q.y <= k.height as f64 - 1.0 - border
            },
        )
    })
}

/// Board poses (reference frame) in front of the rig that every camera sees whole, the
/// board facing the rig, tilted 10°–35° about a random in-plane axis and turned ±20°.
pub fn stereo_poses(rig: &Rig, settings: &CalibSettings, rng: &mut Rng) -> Vec<Isometry3<f64>> {
    let board = &settings.board;
    let s = board.square_m;
    let centre = Vector3::new(
        (board.inner_cols as f64 - 1.0) * s / 2.0,
        (board.inner_rows as f64 - 1.0) * s / 2.0,
        0.0,
    );
    let pts = outline(board);
    let mid = ref_from_mid(rig);
    let mut out = Vec::new();
    for _ in 0..settings.stereo_views {
        for _attempt in 0..200 {
            let tilt = rng.range(10f64.to_radians(), 35f64.to_radians());
            let axis_angle = rng.range(0.0, std::f64::consts::TAU);
            let axis = Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0);
            let spin = rng.range(-20f64.to_radians(), 20f64.to_radians());
            let rot = UnitQuaternion::from_scaled_axis(axis * tilt)
                * UnitQuaternion::from_scaled_axis(Vector3::z() * spin);
            let z = rng.range(settings.stereo_distance_m.0, settings.stereo_distance_m.1);
            let x = rng.range(-0.15, 0.15) * z;
            let y = rng.range(-0.12, 0.12) * z;
            let mid_from_board =
                Isometry3::from_parts((Vector3::new(x, y, z) - rot * centre).into(), rot);
            let pose = mid * mid_from_board;
            if rig.cameras.iter().all(|c| inside(c, &pose, &pts, 8.0)) {
                out.push(pose);
                break;
            }
        }
    }
    out
}

fn find(
    renderer: &ChessboardRenderer,
    settings: &CalibSettings,
    cam_from_board: &Isometry3<f64>,
    rng: &mut Rng,
) -> Option<Vec<Point2<f64>>> {
    let b = &settings.board;
    let k = renderer.intrinsics();
    let pixels = renderer.render(b, cam_from_board, &settings.view, rng);
    let img = GrayImage::from_gray8(k.width as usize, k.height as usize, &pixels).ok()?;
    let size = BoardSize {
        cols: b.inner_cols,
        rows: b.inner_rows,
    };
    kestrel_calib::find_chessboard(&img, size, &DetectParams::default()).ok()
}

/// Calibrates a two-camera rig from simulated chessboard views of `true_rig` (whose
/// cameras render them) and returns the calibrated rig (no stored world origin) and its
/// errors against the truth.
pub fn calibrate_simulated(
    true_rig: &Rig,
    settings: &CalibSettings,
    alignment: &str,
) -> Result<(Rig, CalibrationReport), EvalError> {
    let err = |message: String| EvalError::Calibration {
        alignment: alignment.to_string(),
        message,
    };
    if true_rig.cameras.len() != 2 {
        return Err(err(format!(
            "expected a two-camera rig, got {} cameras",
            true_rig.cameras.len()
        )));
    }
    let board = &settings.board;
    let size = BoardSize {
        cols: board.inner_cols,
        rows: board.inner_rows,
    };
    let obj = size.object_points(board.square_m);
    let mut rng = Rng::derive(settings.seed, 0xCA1B);
    let renderers: Vec<ChessboardRenderer> = true_rig
        .cameras
        .iter()
        .map(|c| ChessboardRenderer::new(&c.intrinsics))
        .collect();
    // Close views, one camera at a time; views are numbered across cameras so that a
    // shared view has one number.
    let mut per_camera: Vec<Vec<(usize, Vec<Point2<f64>>)>> = vec![Vec::new(); 2];
    let mut next_view = 0usize;
    for (c, r) in renderers.iter().enumerate() {
        let poses = r.random_poses(
            board,
            settings.intrinsic_views,
            settings.intrinsic_distance_m,
            8.0,
            &mut rng,
        );
        for p in &poses {
            if let Some(px) = find(r, settings, p, &mut rng) {
                per_camera[c].push((next_view, px));
            }
            next_view += 1;
        }
    }
    // Shared views.
    let shared = stereo_poses(true_rig, settings, &mut rng);
    let mut shared_ids = Vec::new();
    for ref_from_board in &shared {
        for (c, (r, cam)) in renderers.iter().zip(&true_rig.cameras).enumerate() {
            if let Some(px) = find(r, settings, &(cam.cam_from_ref * ref_from_board), &mut rng) {
                per_camera[c].push((next_view, px));
            }
        }
        shared_ids.push(next_view);
        next_view += 1;
    }
    let views_rendered = settings.intrinsic_views + shared.len();
    let views_found: Vec<usize> = per_camera.iter().map(|v| v.len()).collect();
    // Intrinsics per camera; views whose own reprojection RMS stands out are dropped and
    // the camera calibrated again, as a user does from the per-view table that
    // `kestrel calibrate` prints (OpenCV's tutorials advise the same).
    let mut intrinsics = Vec::new();
    let mut camera_rms_px = Vec::new();
    for (c, views) in per_camera.iter_mut().enumerate() {
        let k = &true_rig.cameras[c].intrinsics;
        let name = &true_rig.cameras[c].name;
        let mut round = 0;
        let cal = loop {
            let corners: Vec<Vec<Point2<f64>>> = views.iter().map(|(_, v)| v.clone()).collect();
            let cal = calibrate_camera(&obj, &corners, k.width, k.height, &LmParams::default())
                .map_err(|e| err(format!("camera {name}: {e}")))?;
            let limit = outlier_limit_px(&cal.per_view_rms_px);
            let keep: Vec<bool> = cal.per_view_rms_px.iter().map(|r| *r <= limit).collect();
            round += 1;
            if keep.iter().all(|k| *k)
                || round == MAX_ROUNDS
                || keep.iter().filter(|k| **k).count() < 3
            {
                break cal;
            }
            let mut it = keep.iter();
            views.retain(|_| it.next().copied().unwrap_or(true));
        };
        intrinsics.push(cal.intrinsics);
        camera_rms_px.push(cal.rms_px);
    }
    let obs: Vec<Vec<Option<Vec<Point2<f64>>>>> = shared_ids
        .iter()
        .filter_map(|id| {
            let row: Vec<Option<Vec<Point2<f64>>>> = per_camera
                .iter()
                .map(|v| v.iter().find(|(i, _)| i == id).map(|(_, px)| px.clone()))
                .collect();
            row.iter().all(|o| o.is_some()).then_some(row)
        })
        .collect();
    if obs.is_empty() {
        return Err(err("no view was found by both cameras".to_string()));
    }
    let rc = calibrate_rig(&obj, &intrinsics, &obs, false, &LmParams::default())
        .map_err(|e| err(format!("extrinsics: {e}")))?;
    let rig = Rig {
        cameras: true_rig
            .cameras
            .iter()
            .enumerate()
            .map(|(c, cam)| CameraSpec {
                name: cam.name.clone(),
                intrinsics: rc.intrinsics[c],
                cam_from_ref: rc.cam_from_ref[c],
                device: None,
            })
            .collect(),
        ref_from_world: None,
    };
    let used: Vec<usize> = per_camera.iter().map(|v| v.len()).collect();
    let mut report = compare(
        true_rig,
        &rig,
        alignment,
        &rc.rms_px,
        camera_rms_px,
        used,
        views_rendered,
        obs.len() - rc.rejected.len(),
    );
    report.views_found = views_found;
    Ok((rig, report))
}

#[allow(clippy::too_many_arguments)]
fn compare(
    truth: &Rig,
    cal: &Rig,
    alignment: &str,
    rms_px: &f64,
    camera_rms_px: Vec<f64>,
    views: Vec<usize>,
    views_rendered: usize,
    stereo_views: usize,
) -> CalibrationReport {
    let mut focal_err_pct = Vec::new();
    let mut center_err_px = Vec::new();
    let mut distortion_max = Vec::new();
    for (t, c) in truth.cameras.iter().zip(&cal.cameras) {
        let (ti, ci) = (&t.intrinsics, &c.intrinsics);
        focal_err_pct.push((ci.fx - ti.fx) / ti.fx * 100.0);
        center_err_px.push((ci.cx - ti.cx).hypot(ci.cy - ti.cy));
        let d = ci.distortion;
        distortion_max.push(d[0].abs().max(d[1].abs()).max(d[4].abs()));
    }
    let (t1, c1) = (&truth.cameras[1].cam_from_ref, &cal.cameras[1].cam_from_ref);
    let rot = (c1.rotation * t1.rotation.inverse()).angle().to_degrees();
    let tr = (c1.translation.vector - t1.translation.vector).norm() * 1e3;
    let base = (c1.translation.vector.norm() - t1.translation.vector.norm()) * 1e3;
    CalibrationReport {
        alignment: alignment.to_string(),
        rms_px: *rms_px,
        camera_rms_px,
        views_found: views.clone(),
        views,
        views_rendered,
        stereo_views,
        focal_err_pct,
        center_err_px,
        distortion_max,
        rotation_err_deg: rot,
        translation_err_mm: tr,
        baseline_err_mm: base,
    }
}
