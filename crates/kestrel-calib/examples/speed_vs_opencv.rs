//! Kestrel against OpenCV on the seeded synthetic captures of issue 14, in one run:
//! views found, wrong boards, intrinsics error against the truth, RMS, and time per
//! image of the detection (find + sub-pixel refinement, decode excluded; best of 3) for
//! both.
//!
//! ```sh
//! cargo run --release -p kestrel-calib --example speed_vs_opencv -- [DIR] [NAME...]
//! ```
//! `DIR` (a path with a `/`; default: a temporary folder) receives the images; `NAME`s pick difficulties
//! (`clean gaussian_blur motion_blur heavy_motion_blur low_contrast_gradient jpeg
//! second_board soft_4k hd_1080`; default all). Needs `python3` with `cv2` for the OpenCV columns.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../tests/captures/mod.rs"]
mod captures;

use captures::Difficulty;
use kestrel_calib::{DetectParams, GrayImage, LmParams, calibrate_camera, find_chessboard};
use std::time::Instant;

/// Timing repeats per image (the minimum is kept).
const REPEATS: usize = 3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (dir, names) = match args.first() {
        Some(d) if d.contains('/') => (std::path::PathBuf::from(d), args[1..].to_vec()),
        _ => (
            std::env::temp_dir().join(format!("kestrel_speed_{}", std::process::id())),
            args.clone(),
        ),
    };
    let all = [
        Difficulty::Clean,
        Difficulty::GaussianBlur,
        Difficulty::MotionBlur,
        Difficulty::HeavyMotionBlur,
        Difficulty::LowContrastGradient,
        Difficulty::Jpeg,
        Difficulty::SecondBoard,
        Difficulty::Hd1080,
        Difficulty::Soft4k,
    ];
    println!(
        "{:<22} {:>9} {:>6} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>9} {:>9} {:>6}",
        "difficulty",
        "found k/cv",
        "wrong",
        "fx %",
        "fy %",
        "cx %w",
        "cy %w",
        "rms k",
        "rms cv",
        "ms/img k",
        "ms/img cv",
        "ratio"
    );
    for d in all {
        if !names.is_empty() && !names.iter().any(|n| n == d.name()) {
            continue;
        }
        let sub = dir.join(d.name());
        let _ = std::fs::remove_dir_all(&sub);
        let set = captures::render_set(d, &sub, 14);
        let size = d.board_size();
        let mut found = Vec::new();
        let mut wrong = 0;
        let mut secs = 0.0;
        let mut reasons = Vec::new();
        for (f, truth) in set.files.iter().zip(&set.truth) {
            let g = image::open(f).unwrap().to_luma8();
            let img =
                GrayImage::from_gray8(g.width() as usize, g.height() as usize, g.as_raw()).unwrap();
            // Best of REPEATS runs (both here and in OpenCV's script): the machine's
            // load only ever adds time.
            let mut best = f64::INFINITY;
            let mut r = None;
            for _ in 0..REPEATS {
                let t0 = Instant::now();
                r = Some(find_chessboard(&img, size, &DetectParams::default()));
                best = best.min(t0.elapsed().as_secs_f64());
            }
            secs += best;
            let r = r.unwrap();
            match r {
                Ok(c) => {
                    let max = c
                        .iter()
                        .zip(truth)
                        .map(|(p, t)| (p - t).norm())
                        .fold(0.0, f64::max);
                    if max > 1.0 {
                        wrong += 1;
                        reasons.push(format!("{}: wrong board (max {max:.1} px)", f.display()));
                    } else {
                        found.push(c);
                    }
                }
                Err(e) => reasons.push(format!("{}: {e}", f.display())),
            }
        }
        let cam = set.camera;
        let (w, h) = (cam.width, cam.height);
        let cal = (found.len() >= 3).then(|| {
            calibrate_camera(&size.object_points(1.0), &found, w, h, &LmParams::default()).unwrap()
        });
        let cv = captures::opencv_on_folder(&sub, size, REPEATS);
        let n = set.files.len() as f64;
        let cv_found = cv.as_ref().map(|v| v["found"].as_u64().unwrap());
        let cv_ms = cv
            .as_ref()
            .map(|v| v["detect_time_s"].as_f64().unwrap() * 1e3 / n);
        let k_ms = secs * 1e3 / n;
        let pct = |v: f64, t: f64, s: f64| 100.0 * (v - t) / s;
        let (efx, efy, ecx, ecy, rms) = cal
            .as_ref()
            .map(|c| {
                let i = &c.intrinsics;
                (
                    pct(i.fx, cam.fx, cam.fx),
                    pct(i.fy, cam.fy, cam.fy),
                    pct(i.cx, cam.cx, w as f64),
                    pct(i.cy, cam.cy, w as f64),
                    c.rms_px,
                )
            })
            .unwrap_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN));
        let cv_rms = cv
            .as_ref()
            .and_then(|v| v["calibration"]["rms_px"].as_f64())
            .unwrap_or(f64::NAN);
        println!(
            "{:<22} {:>4}/{:<4} {:>6} {:>+7.3} {:>+7.3} {:>+7.3} {:>+7.3} {:>8.4} {:>8.4} {:>9.2} {:>9.2} {:>6.2}",
            d.name(),
            found.len(),
            cv_found.map(|v| v.to_string()).unwrap_or("-".into()),
            wrong,
            efx,
            efy,
            ecx,
            ecy,
            rms,
            cv_rms,
            k_ms,
            cv_ms.unwrap_or(f64::NAN),
            cv_ms.map(|c| k_ms / c).unwrap_or(f64::NAN),
        );
        for r in reasons {
            println!("    {r}");
        }
    }
    println!(
        "(images in {}; ratio = Kestrel's time / OpenCV's)",
        dir.display()
    );
}
