//! The figure: a 60 s flight with two VGA cameras at 30 FPS, frames rendered and
//! tracked, against the same flight without cameras (dynamics, IMU, black box, delays,
//! controller, recording only) and single-frame render / track costs, to show what
//! dominates.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_sim::render::{MarkerRenderer, RenderConfig};
use kestrel_sim::runner::{
    LinkPdController, NoisyTruthVision, RenderTrackVision, Vision, render_track_vision,
    run_with_vision,
};
use kestrel_sim::scenario::Scenario;
use kestrel_track::{Tracker, TrackerConfig};
use kestrel_types::rng::Rng;
use std::time::Duration;

fn flight_60s_30fps() -> Scenario {
    let mut s = Scenario::builtin("hover").unwrap();
    s.duration_s = 60.0;
    s.rig.fps = 30.0;
    s
}

/// On-CPU time of this thread (Linux `/proc/thread-self/schedstat`, first field, ns), so
/// the figure is the one-core cost even on a machine shared with other builds; `None`
/// where unavailable (then wall time is reported).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// [`kestrel_sim::runner::run`] with the cameras rendered one after the other on this
/// thread, so that this thread's CPU time is the run's cost on one core — all of it but
/// the other cameras' renderer construction, which still runs on threads of their own
/// (one camera's static background through the webcam model: ≈ 3 % of a 60-s run).
fn run_one_core(s: &Scenario) -> kestrel_sim::recording::Recording {
    let mut ctl = LinkPdController::new(s.vehicle.mass_kg);
    let mut v = render_track_vision(s).unwrap();
    v.set_parallel_render(false);
    run_with_vision(s, &mut ctl, &mut v, &mut |_| {}).unwrap()
}

/// Times `f` by thread CPU time when available, else wall time.
fn cpu_timed<R>(iters: u64, mut f: impl FnMut() -> R) -> Duration {
    let (c0, w0) = (thread_cpu_ns(), std::time::Instant::now());
    for _ in 0..iters {
        std::hint::black_box(f());
    }
    match (c0, thread_cpu_ns()) {
        (Some(a), Some(b)) => Duration::from_nanos(b - a),
        _ => w0.elapsed(),
    }
}

fn bench(c: &mut Criterion) {
    let s = flight_60s_30fps();
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    g.bench_function("flight_60s_2xVGA_30fps_render_track_cpu", |b| {
        b.iter_custom(|n| cpu_timed(n, || run_one_core(&s)))
    });
    let mut always_blur = s.clone();
    always_blur.camera.blur_min_px = 0.0;
    g.bench_function("flight_60s_2xVGA_30fps_always_3_subexposures_cpu", |b| {
        b.iter_custom(|n| cpu_timed(n, || run_one_core(&always_blur)))
    });
    g.bench_function("flight_60s_no_cameras_baseline_cpu", |b| {
        b.iter_custom(|n| {
            cpu_timed(n, || {
                let mut ctl = LinkPdController::new(s.vehicle.mass_kg);
                let mut v = NoisyTruthVision {
                    sigma_m: 0.001,
                    sigma_rad: 0.001,
                    rng: Rng::new(1),
                };
                run_with_vision(&s, &mut ctl, &mut v, &mut |_| {}).unwrap()
            })
        })
    });
    g.finish();

    // One frame set (2 cameras) rendered + tracked at the start pose.
    let rig = s.rig();
    let body = s.body();
    let mut v = RenderTrackVision::new(
        &rig,
        &rig,
        &body,
        &RenderTrackVision::render_config(&s),
        Rng::new(2),
    )
    .unwrap();
    v.set_parallel_render(false);
    let pose = s.true_ref_from_world();
    let poses = vec![pose; s.camera.exposure_samples];
    let mut seq = 0;
    c.bench_function("frame_set_render_track", |b| {
        b.iter(|| {
            seq += 1;
            v.capture(seq * 33_333_333, seq, &poses).unwrap()
        })
    });

    // The split: rendering one VGA frame (with 3 and 1 sub-exposures) and tracking one
    // frame set.
    let cfg = RenderTrackVision::render_config(&s);
    for n in [3usize, 1] {
        let mut r = MarkerRenderer::new(
            &rig.cameras[0],
            &body,
            RenderConfig {
                motion_blur_samples: n as u32,
                ..cfg.clone()
            },
        )
        .unwrap();
        let mut rng = Rng::new(3);
        let ps = vec![pose; n];
        c.bench_function(&format!("render_vga_frame_{n}_subexposures"), |b| {
            b.iter(|| r.render(&ps, &mut rng, 0, 0).unwrap())
        });
    }
    let frames: Vec<_> = rig
        .cameras
        .iter()
        .enumerate()
        .map(|(i, cam)| {
            let mut r = MarkerRenderer::new(
                cam,
                &body,
                RenderConfig {
                    camera_index: i,
                    ..cfg.clone()
                },
            )
            .unwrap();
            r.render(&poses, &mut Rng::new(4), 0, 0).unwrap().0
        })
        .collect();
    let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
    let mut t = 0;
    c.bench_function("track_frame_set", |b| {
        b.iter(|| {
            t += 33_333_333;
            let views: Vec<_> = frames.iter().map(|f| Some(f.view())).collect();
            tracker.process(t, &views).unwrap()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
