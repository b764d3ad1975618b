//! Issue 14: seeded synthetic captures with a known camera, one difficulty each
//! (Gaussian blur, motion blur, low contrast under a light gradient, JPEG, a second
//! board in view, 4K softness; `tests/captures`), detected and calibrated, against the
//! truth and against OpenCV on the same files.
//!
//! Figures (the issue's): at least 90 % of the views OpenCV finds and never a wrong
//! board; fx, fy within 0.5 % of the truth; cx, cy within 0.5 % of the width; RMS at
//! most 0.05 px above OpenCV's. The OpenCV comparison needs `python3` with `cv2`; it is
//! skipped with a notice otherwise, and fails when `KESTREL_REQUIRE_OPENCV=1`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod captures;

use captures::Difficulty;
use kestrel_calib::{DetectParams, GrayImage, LmParams, calibrate_camera, find_chessboard};
use std::path::PathBuf;

/// Largest distance of a detected corner from its true projection for the board to
/// count as the right board, correctly numbered, pixels. A wrong board, or the right
/// one numbered from another corner, puts corners at least one square away (≥ 12 px
/// in every set here), while refinement errors on these renders stay below 0.3 px
/// (blur and JPEG included; measured by `examples/speed_vs_opencv`), so 2 px separates
/// the two without being a tuned figure.
const WRONG_BOARD_PX: f64 = 2.0;

/// Detects every view of a rendered set; panics on a wrong board. Returns the set, the
/// corners found and the folder.
fn detect(
    d: Difficulty,
) -> (
    captures::CaptureSet,
    Vec<Vec<nalgebra::Point2<f64>>>,
    PathBuf,
) {
    let dir = std::env::temp_dir().join(format!(
        "kestrel_difficult_{}_{}",
        d.name(),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let set = captures::render_set(d, &dir, 14);
    let size = d.board_size();
    let mut found = Vec::new();
    for (f, truth) in set.files.iter().zip(&set.truth) {
        let g = image::open(f).unwrap().to_luma8();
        let img =
            GrayImage::from_gray8(g.width() as usize, g.height() as usize, g.as_raw()).unwrap();
        match find_chessboard(&img, size, &DetectParams::default()) {
            Ok(c) => {
                let max = c
                    .iter()
                    .zip(truth)
                    .map(|(p, t)| (p - t).norm())
                    .fold(0.0, f64::max);
                eprintln!(
                    "{}: {}: found, max error {max:.3} px",
                    d.name(),
                    f.display()
                );
                assert!(
                    max <= WRONG_BOARD_PX,
                    "{}: {}: a wrong board (a corner {max:.1} px from the truth)",
                    d.name(),
                    f.display()
                );
                found.push(c);
            }
            Err(e) => eprintln!("{}: {}: {e}", d.name(), f.display()),
        }
    }
    (set, found, dir)
}

fn run(d: Difficulty) {
    let (set, found, dir) = detect(d);
    let size = d.board_size();
    let cam = set.camera;
    let cal = calibrate_camera(
        &size.object_points(1.0),
        &found,
        cam.width,
        cam.height,
        &LmParams::default(),
    )
    .unwrap();
    let i = &cal.intrinsics;
    let w = cam.width as f64;
    eprintln!(
        "{}: {} of {} views; fx {:+.3} % fy {:+.3} % cx {:+.3} %w cy {:+.3} %w; rms {:.4} px",
        d.name(),
        found.len(),
        set.files.len(),
        100.0 * (i.fx / cam.fx - 1.0),
        100.0 * (i.fy / cam.fy - 1.0),
        100.0 * (i.cx - cam.cx) / w,
        100.0 * (i.cy - cam.cy) / w,
        cal.rms_px
    );
    assert!(
        (i.fx / cam.fx - 1.0).abs() <= 0.005,
        "{}: fx {}",
        d.name(),
        i.fx
    );
    assert!(
        (i.fy / cam.fy - 1.0).abs() <= 0.005,
        "{}: fy {}",
        d.name(),
        i.fy
    );
    assert!(
        (i.cx - cam.cx).abs() <= 0.005 * w,
        "{}: cx {}",
        d.name(),
        i.cx
    );
    assert!(
        (i.cy - cam.cy).abs() <= 0.005 * w,
        "{}: cy {}",
        d.name(),
        i.cy
    );
    if let Some(cv) = captures::opencv_on_folder(&dir, size, 1) {
        let cv_found = cv["found"].as_u64().unwrap() as usize;
        eprintln!(
            "{}: OpenCV {} found {cv_found} views, rms {}",
            d.name(),
            cv["opencv_version"],
            cv["calibration"]["rms_px"]
        );
        assert!(
            found.len() * 10 >= cv_found * 9,
            "{}: {} views found, OpenCV {cv_found}",
            d.name(),
            found.len()
        );
        if let Some(cv_rms) = cv["calibration"]["rms_px"].as_f64() {
            assert!(
                cal.rms_px <= cv_rms + 0.05,
                "{}: rms {} vs OpenCV {cv_rms}",
                d.name(),
                cal.rms_px
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn clean() {
    run(Difficulty::Clean);
}

#[test]
fn gaussian_blur() {
    run(Difficulty::GaussianBlur);
}

#[test]
fn motion_blur() {
    run(Difficulty::MotionBlur);
}

#[test]
fn low_contrast_gradient() {
    run(Difficulty::LowContrastGradient);
}

#[test]
fn jpeg() {
    run(Difficulty::Jpeg);
}

/// A second board with the same inner corners in view: the larger one (the one asked
/// for, nearer) is taken in every view.
#[test]
fn second_board() {
    run(Difficulty::SecondBoard);
}

#[test]
fn soft_4k() {
    run(Difficulty::Soft4k);
}

/// 16 px of motion blur: on the coarse levels a row of inner corners vanishes and the
/// grid found there takes the row of border junctions instead; the full-resolution
/// X-corner check turns such grids down (never a wrong board) and the last attempt at
/// three times the smoothing scale finds the board.
#[test]
fn heavy_motion_blur() {
    run(Difficulty::HeavyMotionBlur);
}
