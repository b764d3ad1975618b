//! Speed of the hot stages: chessboard detection on a 640×480 view and a 13-view
//! intrinsic calibration, each beside a simple baseline measured in the same run
//! (sub-pixel refinement of the 54 true corners; the 13 homographies alone); detection
//! on soft 1920×1080 and 3840×2160 views (multi-scale). The ratio to OpenCV on the
//! same files is measured by `examples/speed_vs_opencv.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_calib::{
    BoardSize, DetectParams, GrayImage, LmParams, SubPixParams, calibrate_camera, corner_subpix,
    find_chessboard, homography, reproject,
};
use kestrel_sim::chessboard::{CaptureSettings, Chessboard, ChessboardRenderer, ViewSettings};
use kestrel_types::Intrinsics;
use kestrel_types::rng::Rng;
use nalgebra::Point2;
use std::hint::black_box;

fn setup() -> (Intrinsics, Chessboard, ChessboardRenderer) {
    let cam = Intrinsics {
        width: 640,
        height: 480,
        fx: 610.0,
        fy: 605.0,
        cx: 322.5,
        cy: 236.0,
        distortion: [-0.28, 0.11, 0.0012, -0.0008, -0.02],
    };
    let board = Chessboard {
        inner_cols: 9,
        inner_rows: 6,
        square_m: 0.025,
        margin_squares: 0.8,
        dark: 30,
        bright: 220,
    };
    let r = ChessboardRenderer::new(&cam);
    (cam, board, r)
}

fn bench(c: &mut Criterion) {
    let (cam, board, r) = setup();
    let mut rng = Rng::new(3);
    let poses = r.random_poses(&board, 13, (0.35, 0.6), 12.0, &mut rng);
    let img = GrayImage::from_gray8(
        640,
        480,
        &r.render(&board, &poses[0], &ViewSettings::default(), &mut rng),
    )
    .unwrap();
    let size = BoardSize { cols: 9, rows: 6 };
    c.bench_function("find_chessboard 640x480 9x6", |b| {
        b.iter(|| find_chessboard(black_box(&img), size, &DetectParams::default()).unwrap())
    });
    let truth: Vec<Point2<f64>> = r
        .corner_pixels(&board, &poses[0])
        .into_iter()
        .map(|p| p.unwrap())
        .collect();
    c.bench_function("baseline: corner_subpix of 54 true corners", |b| {
        b.iter(|| {
            let mut t = truth.clone();
            corner_subpix(black_box(&img), &mut t, &SubPixParams::default());
            t
        })
    });
    let obj = size.object_points(board.square_m);
    let views: Vec<Vec<Point2<f64>>> = poses
        .iter()
        .map(|p| {
            reproject(&cam, p, &obj)
                .into_iter()
                .map(|q| Point2::new(q.x + rng.gauss(0.0, 0.2), q.y + rng.gauss(0.0, 0.2)))
                .collect()
        })
        .collect();
    c.bench_function("calibrate_camera 13 views", |b| {
        b.iter(|| {
            calibrate_camera(black_box(&obj), &views, 640, 480, &LmParams::default()).unwrap()
        })
    });
    let src: Vec<Point2<f64>> = obj.iter().map(|p| Point2::new(p.x, p.y)).collect();
    c.bench_function("baseline: 13 homographies", |b| {
        b.iter(|| {
            views
                .iter()
                .map(|v| homography(black_box(&src), v).unwrap())
                .collect::<Vec<_>>()
        })
    });
}

fn bench_large(c: &mut Criterion) {
    let board = Chessboard {
        inner_cols: 7,
        inner_rows: 6,
        square_m: 0.04,
        margin_squares: 0.8,
        dark: 30,
        bright: 220,
    };
    for (w, h, f, blur, dist) in [
        (1920u32, 1080u32, 1450.0, 1.2, (0.7, 1.2)),
        (3840, 2160, 2900.0, 3.0, (0.9, 1.6)),
    ] {
        let cam = Intrinsics {
            width: w,
            height: h,
            fx: f,
            fy: f,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            distortion: [-0.2, 0.05, 0.0, 0.0, 0.0],
        };
        let r = ChessboardRenderer::new(&cam);
        let mut rng = Rng::new(5);
        let pose = r.random_poses(&board, 1, dist, 0.02 * w as f64, &mut rng)[0];
        let settings = CaptureSettings {
            supersample: 1,
            blur_px: blur,
            ..CaptureSettings::default()
        };
        let px = r.render_capture(&[(board, pose)], &settings, &mut rng);
        let img = GrayImage::from_gray8(w as usize, h as usize, &px).unwrap();
        let size = BoardSize { cols: 7, rows: 6 };
        c.bench_function(
            &format!("find_chessboard {w}x{h} 7x6 (σ {blur} px)"),
            |b| {
                b.iter(|| find_chessboard(black_box(&img), size, &DetectParams::default()).unwrap())
            },
        );
    }
}

criterion_group!(benches, bench, bench_large);
criterion_main!(benches);
