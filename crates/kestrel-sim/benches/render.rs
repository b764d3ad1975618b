//! The synthetic camera's cost per VGA frame (4 markers of the default body, 2.6 m away,
//! paper rig camera 0) against two simple baselines measured in the same run:
//! - `baseline_fill`: writing a constant frame (`memset` of 640×480×3 bytes), the floor
//!   for any renderer that returns a fresh frame;
//! - `baseline_naive_noise`: a plain Gaussian per pixel and channel from the project's
//!   `Rng` over the whole frame, what a straightforward noisy renderer would pay.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_geometry::rigs::paper_rig;
use kestrel_sim::render::{JpegCodec, MarkerRenderer, RenderConfig, VehicleModel, WebcamModel};
use kestrel_sim::{default_body, paper_ref_from_world};
use kestrel_types::rng::Rng;
use kestrel_types::{PixelFormat, rotation_from_yaw_pitch_roll};
use nalgebra::{Isometry3, Rotation3, UnitQuaternion};
use std::hint::black_box;
use std::time::Duration;

fn pose() -> Isometry3<f64> {
    // A little roll, pitch and yaw so that the booms cross the view obliquely.
    let r = rotation_from_yaw_pitch_roll(0.4, 0.1, -0.15);
    let tilt = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    paper_ref_from_world() * Isometry3::from_parts(Default::default(), tilt)
}

fn bench(c: &mut Criterion) {
    let rig = paper_rig();
    let cam = &rig.cameras[0];
    let body = default_body();
    let mut g = c.benchmark_group("render_vga_4_markers");
    g.sample_size(30);
    g.measurement_time(Duration::from_secs(3));
    g.warm_up_time(Duration::from_millis(500));

    let mut data = vec![0u8; 640 * 480 * 3];
    g.bench_function("baseline_fill", |b| {
        let mut i = 0u8;
        b.iter(|| {
            i = i.wrapping_add(1);
            data.fill(black_box(i));
            black_box(&data);
        })
    });
    let mut rng = Rng::new(1);
    g.bench_function("baseline_naive_noise", |b| {
        b.iter(|| {
            for x in data.iter_mut() {
                *x = (50.0 + 1.5 * rng.normal()).round().clamp(0.0, 255.0) as u8;
            }
            black_box(&data);
        })
    });

    let cases: Vec<(&str, RenderConfig)> = vec![
        ("ideal_no_noise_no_vehicle", RenderConfig::ideal()),
        (
            "noise_no_vehicle",
            RenderConfig {
                vehicle: VehicleModel::None,
                ..RenderConfig::default()
            },
        ),
        ("default_noise_and_vehicle", RenderConfig::default()),
        (
            "default_yuyv",
            RenderConfig {
                format: PixelFormat::Yuyv,
                ..RenderConfig::default()
            },
        ),
        (
            "motion_blur_4_defocus_1px",
            RenderConfig {
                motion_blur_samples: 4,
                blur_sigma_px: 1.0,
                ..RenderConfig::default()
            },
        ),
        ("webcam_preset", RenderConfig::webcam()),
        (
            "webcam_every_block_every_frame",
            RenderConfig {
                webcam: Some(WebcamModel {
                    background_bank: 0,
                    ..WebcamModel::webcam()
                }),
                ..RenderConfig::webcam()
            },
        ),
    ];
    let p = pose();
    for (name, cfg) in cases {
        let n = cfg.motion_blur_samples as usize;
        let poses = vec![p; n];
        let mut r = MarkerRenderer::new(cam, &body, cfg).unwrap();
        let mut rng = Rng::new(7);
        let (mut frame, _) = r.render(&poses, &mut rng, 0, 0).unwrap();
        let mut seq = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                seq += 1;
                let t = r.render_into(&poses, &mut rng, 0, seq, &mut frame).unwrap();
                black_box(&t);
            })
        });
    }
    // The MJPEG stage alone over a whole VGA frame (4:2:0, DCT, quantisation, IDCT,
    // up-sampling, colour conversion), on a noisy grey image.
    let mut jpeg = JpegCodec::new(640, 480, 80).unwrap();
    let mut rng = Rng::new(3);
    let src: Vec<u8> = (0..640 * 480 * 3)
        .map(|_| (60.0 + 2.0 * rng.normal()).round() as u8)
        .collect();
    let mut img = src.clone();
    g.bench_function("jpeg_stage_q80_full_frame", |b| {
        b.iter(|| {
            img.copy_from_slice(&src);
            jpeg.roundtrip_rgb8(&mut img).unwrap();
            black_box(&img);
        })
    });
    g.finish();

    let mut g = c.benchmark_group("render_setup");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(3));
    g.bench_function("new_vga_paper_camera", |b| {
        b.iter(|| MarkerRenderer::new(cam, &body, RenderConfig::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
