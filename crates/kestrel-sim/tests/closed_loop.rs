//! The whole loop: scenarios, render + track, delays, recordings.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_sim::SimError;
use kestrel_sim::recording::Recording;
use kestrel_sim::runner::{
    LinkPdController, NoisyTruthVision, ScriptedController, run, run_with_vision,
};
use kestrel_sim::scenario::{BUILTIN_SCENARIOS, Scenario, table_waypoints};
use kestrel_types::rng::Rng;

fn short(name: &str, seconds: f64) -> Scenario {
    let mut s = Scenario::builtin(name).unwrap();
    s.duration_s = seconds;
    s
}

#[test]
fn shipped_scenarios_parse() {
    for (name, _) in BUILTIN_SCENARIOS {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(s.name, name);
    }
    assert!(Scenario::builtin("table").unwrap().is_table());
    let d = Scenario::builtin("disturbance").unwrap();
    assert_eq!(d.push_force_at(10.1).x, 2.0);
    assert_eq!(d.push_force_at(10.3).x, 0.0);
    let t = Scenario::builtin("trajectory").unwrap();
    // Ramp 0 → 0.8 m over [5, 10] s: halfway at 7.5 s.
    assert!((t.setpoint_at(7.5).position_m.x - 0.4).abs() < 1e-12);
    assert!((t.setpoint_at(12.0).position_m.x - 0.8).abs() < 1e-12);
    assert!((t.setpoint_at(30.0).yaw_rad.to_degrees() - 90.0).abs() < 1e-9);
}

#[test]
fn bad_scenarios_name_the_problem() {
    let e = Scenario::from_toml_str("x.toml", "name = \"a\"\nduration_s = 1.0\n[rig]\nfsp = 3\n")
        .unwrap_err();
    assert!(
        matches!(e, SimError::ScenarioParse { .. }) && e.to_string().contains("fsp"),
        "{e}"
    );
    let e = Scenario::from_toml_str("x.toml", "name = \"a\"\nduration_s = -1.0\n").unwrap_err();
    assert!(e.to_string().contains("duration_s"), "{e}");
    let e = Scenario::from_toml_str(
        "x.toml",
        "name = \"a\"\nduration_s = 1.0\n[delays]\nlink_loss = 2.0\n",
    )
    .unwrap_err();
    assert!(e.to_string().contains("link_loss"), "{e}");
    assert!(
        Scenario::builtin("nope")
            .unwrap_err()
            .to_string()
            .contains("hover")
    );
}

#[test]
fn same_seed_gives_bit_identical_recordings() {
    // Real renderer + tracker, gusts, IMU noise, delays: everything random is seeded.
    let s = short("disturbance", 1.5);
    let go = |s: &Scenario| {
        let mut c = LinkPdController::new(s.vehicle.mass_kg);
        run(s, &mut c, &mut |_| {}).unwrap().to_files().unwrap()
    };
    let a = go(&s);
    let b = go(&s);
    assert_eq!(a, b);
    let mut s2 = s.clone();
    s2.seed += 1;
    let c = go(&s2);
    assert_ne!(a[1], c[1], "another seed must change the truth");
}

fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-14 * x.abs().max(y.abs()).max(1e-300)
        }
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| close(a, b))
        }
        (V::Object(x), V::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn recording_round_trips_through_its_files() {
    let s = short("hover", 1.0);
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let rec = run(&s, &mut c, &mut |_| {}).unwrap();
    let files = rec.to_files().unwrap();
    let back = Recording::from_files(std::path::Path::new("rec"), &mut |name| {
        files
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| t.clone())
    })
    .unwrap();
    // serde_json's default float parser may be 1 ulp off (no `float_roundtrip`
    // feature), so compare the re-serialised files value by value to 1e-14 relative.
    let again = back.to_files().unwrap();
    assert_eq!(files.len(), again.len());
    for ((na, a), (nb, b)) in files.iter().zip(again.iter()) {
        assert_eq!(na, nb);
        if na.ends_with(".json") {
            let va: serde_json::Value = serde_json::from_str(a).unwrap();
            let vb: serde_json::Value = serde_json::from_str(b).unwrap();
            assert!(close(&va, &vb), "{na}");
            continue;
        }
        assert_eq!(a.lines().count(), b.lines().count(), "{na}");
        for (la, lb) in a.lines().zip(b.lines()) {
            let va: serde_json::Value = serde_json::from_str(la).unwrap();
            let vb: serde_json::Value = serde_json::from_str(lb).unwrap();
            assert!(close(&va, &vb), "{na}: {la} vs {lb}");
        }
    }
    // The same files on disk read back through the folder reader equal the in-memory read.
    let dir = std::env::temp_dir().join(format!("kestrel-sim-roundtrip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in &files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    assert_eq!(Recording::read(&dir).unwrap(), back);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(back.state.len(), rec.state.len());
    assert_eq!(back.poses.len(), rec.poses.len());
    assert_eq!(back.truth.len(), rec.truth.len());
    let err = Recording::from_files(std::path::Path::new("rec"), &mut |_| None).unwrap_err();
    assert!(err.to_string().contains("rec/meta.json"), "{err}");
}

#[test]
fn hover_with_rendered_and_tracked_frames_stays_near_the_setpoint() {
    // The link-pose PD test double on the real vision pipeline with the paper's delays:
    // a stable loop stays within a few decimetres (the paper's own wobble is ±15 cm);
    // an unstable or mis-signed one leaves by metres within 10 s.
    let s = short("hover", 12.0);
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let rec = run(&s, &mut c, &mut |_| {}).unwrap();
    let sm = rec.meta.summary;
    // 15 FPS over 12 s: capture at 1/15 s, 2/15 s, ... < 12 s → 179 sets of 2 frames.
    assert_eq!(sm.frame_sets, 179);
    assert_eq!(sm.frames_rendered, 358);
    assert!(
        sm.poses_valid as f64 > 0.95 * sm.frame_sets as f64,
        "{sm:?}"
    );
    for t in &rec.state {
        let p = t.position_m;
        assert!(
            (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() < 0.5,
            "left the setpoint: {t:?}"
        );
    }
    // Tracked world poses agree with truth at capture time to tracker accuracy (≈ mm;
    // the world origin comes from the first tracked pose, so a few mm of offset).
    // One link message, one truth line and one pose line per frame set, in order.
    assert_eq!(rec.link.len(), rec.truth.len());
    assert_eq!(rec.poses.len(), rec.truth.len());
    for ((l, t), p) in rec.link.iter().zip(&rec.truth).zip(&rec.poses) {
        assert_eq!((l.t_capture_ns, p.t_ns), (t.t_ns, t.t_ns));
        assert_eq!(l.world_from_body.is_some(), p.valid);
        let Some(sent) = l.world_from_body else {
            continue;
        };
        let d = (sent.to_iso().translation.vector - rec.true_world_from_body(t).translation.vector)
            .norm();
        assert!(d < 0.02, "tracking error {d} m at {}", t.t_ns);
    }
}

#[test]
fn delays_follow_the_configured_distributions() {
    // Given the hover scenario's Table I delays (camera N(53.9, 7.8) ms clamped to
    // [35, 75] per camera, processing N(1.5, 0.5) clamped to [0.5, 5], link N(27.55, 9.4)
    // clamped to [5, 48]), when 30 s are flown (449 frame sets), then every delay lies
    // inside its configured range and their means (and the link's spread) match the
    // configuration, each bounded on both sides.
    let mut s = short("hover", 30.0);
    // Synchronised cameras: the derivation below is for two delays from one capture (with
    // a skew, the later camera's delay starts `capture_skew_ms` later).
    s.camera.capture_skew_ms = Some(0.0);
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let mut v = NoisyTruthVision {
        sigma_m: 0.001,
        sigma_rad: 0.001,
        rng: Rng::new(9),
    };
    let rec = run_with_vision(&s, &mut c, &mut v, &mut |_| {}).unwrap();
    let (cam, proc) = (s.delays.camera, s.delays.processing);
    // Capture → sent = the later camera's delay + processing. The FIFO orderings (per
    // camera and for sending) never bind at 15 FPS: a frame's delivery can exceed the
    // next one's only if the delays differ by more than the 66.7 ms frame interval, and
    // their range is 75 − 35 = 40 ms. So the range is exactly [35 + 0.5, 75 + 5] ms.
    let mut sent_ms = Vec::new();
    for p in &rec.link {
        let d = (p.t_sent_ns - p.t_capture_ns) as f64 * 1e-6;
        assert!(d >= cam.min_ms + proc.min_ms - 1e-6, "{d}");
        assert!(d <= cam.max_ms + proc.max_ms + 1e-6, "{d}");
        sent_ms.push(d);
    }
    // Mean of the later of two cameras: μ + σ/√π = 53.9 + 4.40 = 58.30 ms (the clamps sit
    // at −2.4σ and +2.7σ and move it by < 0.1 ms), plus processing 1.5 ms: 59.80 ms. Its
    // spread: σ·√(1 − 1/π) = 6.44 ms (with processing's 0.5: 6.46), so the mean of 449 is
    // good to 0.30 ms; 5σ = 1.5 ms, + 0.1 ms for the clamps: within 1.6 ms.
    let n = sent_ms.len() as f64;
    assert_eq!(n, 449.0);
    let mean_sent = sent_ms.iter().sum::<f64>() / n;
    let expect_sent = cam.mean_ms + cam.std_ms / std::f64::consts::PI.sqrt() + proc.mean_ms;
    assert!(
        (mean_sent - expect_sent).abs() < 1.6,
        "capture → sent mean {mean_sent} ms vs {expect_sent} ms"
    );
    let mut link_ms = Vec::new();
    for l in &rec.link {
        let a = l.t_arrival_ns.unwrap();
        link_ms.push((a - l.t_sent_ns) as f64 * 1e-6);
    }
    // One-way link: N(27.55, 9.4) clamped to [5, 48]; FIFO raises a delay only when the
    // previous one was ≥ 66 ms − ... larger, which the 48 ms clamp rules out at 15 FPS.
    // n = 449: standard error of the mean 0.44 ms; the clamp shifts the mean < 0.5 ms;
    // the sample std's standard error is σ/√(2n) = 0.31 ms (5σ = 1.6 ms) and the clamps
    // (at −2.4σ and +2.2σ) shrink it by ≈ 0.4 ms: within 2 ms of 9.4.
    let mean = link_ms.iter().sum::<f64>() / n;
    assert!((mean - 27.55).abs() < 2.5, "{mean}");
    let std = (link_ms.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(
        (std - s.delays.link.std_ms).abs() < 2.0,
        "link std {std} ms"
    );
    assert!(link_ms.iter().all(|d| (5.0..=48.0).contains(d)));
}

#[test]
fn scripted_controller_free_falls_with_zero_thrust() {
    // Open loop, thrust 0, level, ideal IMU and no estimate bias (else the PD loops
    // spin some rotors up to correct the tilt they believe in). Vertical drag c/m =
    // 0.2 s⁻¹: z(1 s) = (g/0.2)(1 − (1 − e^{−0.2})/0.2) = 4.593 m without lag. The rotors
    // spin down with τ = 20 ms, thrust ∝ ω² decays as e^{−2t/τ}: lost velocity g τ/2 =
    // 0.098 m/s, lost distance ≈ 0.098 · (1 − e^{−0.2})/0.2 = 0.089 m → z ≈ 4.504 m.
    // Tolerance 0.02 m (second-order terms of the lag estimate).
    // The floor 10 m down instead of 1 m (the default room would stop the fall).
    let mut s = short("hover", 1.0);
    s.wind.gust_std_n = 0.0;
    s.lowlevel.bias_std_deg = 0.0;
    s.imu = kestrel_sim::imu::ImuConfig::ideal();
    s.flight_volume.floor_m = 10.0;
    let mut c = ScriptedController::new(vec![(
        0,
        kestrel_types::AttitudeCommand {
            t_ns: 0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust_n: 0.0,
        },
    )]);
    let mut v = NoisyTruthVision {
        sigma_m: 0.0,
        sigma_rad: 0.0,
        rng: Rng::new(1),
    };
    let rec = run_with_vision(&s, &mut c, &mut v, &mut |_| {}).unwrap();
    let z = rec.state.last().unwrap().position_m[2];
    assert!((z - 4.504).abs() < 0.02, "{z}");
}

#[test]
fn table_rectangle_is_tracked_to_millimetres() {
    // Positioning-table mode, converging rig at D = 2 m, first 12 s of the rectangle
    // (the first 0.6 m leg along x and a stretch of the y leg). The stored origin is the
    // true start pose and the calibration is perfect here, so tracked − true is the
    // tracker's own error: with ~0.1 px centre noise at ~550 px focal length and 2 m
    // range the depth error is ≲ 5 mm.
    let mut s = Scenario::builtin("table").unwrap();
    s.duration_s = 12.0;
    s.rig.exact_calibration();
    let mut c = LinkPdController::new(0.5);
    let rec = run(&s, &mut c, &mut |_| {}).unwrap();
    assert!(rec.imu.is_empty() && rec.link.is_empty());
    let wps = table_waypoints(&s.table.unwrap());
    assert!((wps[2].1 - 0.6).abs() < 1e-12 && wps[2].0 > 6.9 && wps[2].0 < 7.1);
    assert_eq!(rec.poses.len(), rec.truth.len());
    let valid: Vec<_> = rec
        .poses
        .iter()
        .zip(&rec.truth)
        .filter_map(|(p, t)| p.ref_from_body().map(|r| (r, t)))
        .collect();
    assert!(valid.len() as f64 > 0.95 * rec.poses.len() as f64);
    let mut sum = 0.0;
    for (tracked, truth) in &valid {
        sum += (tracked.translation.vector - truth.ref_from_body().translation.vector).norm();
    }
    let mean = sum / valid.len() as f64;
    assert!(mean < 0.01, "mean tracking error {mean} m");
}

#[test]
fn table_steps_are_resolved_like_table_three() {
    // Steps of 50 mm along x (depth) at D = 2 m, converging rig (paper Table III:
    // δx = 4.2 mm there). Here: the mean tracked pose during each dwell (last 0.6 s of
    // it, ≈ 9 frames) differenced between neighbours, compared to 50 mm. The tracker's
    // depth noise at 2 m is ≈ 1–2 mm a frame, so the mean of 9 frames is good to
    // ≲ 1 mm and a step to ≲ 1.5 mm; a bias-free tracker has mean |δ| well under 5 mm.
    let mut s = Scenario::builtin("table").unwrap();
    let mut t = s.table.unwrap();
    t.path = kestrel_sim::scenario::TablePath::StepsX;
    t.travel_x_m = 0.3;
    s.table = Some(t);
    let wps = table_waypoints(&t);
    s.duration_s = wps.last().unwrap().0 + 0.1;
    let mut c = LinkPdController::new(0.5);
    let rec = run(&s, &mut c, &mut |_| {}).unwrap();
    // Dwell windows: waypoints come in (arrive, leave) pairs.
    let mut means = Vec::new();
    for pair in wps.chunks(2) {
        let (t0, t1) = ((pair[1].0 - 0.6) * 1e9, pair[1].0 * 1e9);
        // The stored origin is the true start pose: world = that origin's inverse × ref.
        let world_from_ref = rec.meta.true_ref_from_world.to_iso().inverse();
        let xs: Vec<f64> = rec
            .poses
            .iter()
            .filter(|p| (p.t_ns as f64) > t0 && (p.t_ns as f64) < t1)
            .filter_map(|p| p.ref_from_body())
            .map(|r| (world_from_ref * r).translation.vector.x)
            .collect();
        assert!(xs.len() >= 5);
        means.push(xs.iter().sum::<f64>() / xs.len() as f64);
    }
    assert_eq!(means.len(), 7);
    let dev: Vec<f64> = means
        .windows(2)
        .map(|w| ((w[1] - w[0]) - 0.05).abs())
        .collect();
    let mean_dev = dev.iter().sum::<f64>() / dev.len() as f64;
    assert!(mean_dev < 0.005, "mean |δ − 50 mm| = {} mm", mean_dev * 1e3);
}

#[test]
fn calibration_error_reaches_the_tracker_not_the_renderer() {
    let s = Scenario::builtin("table").unwrap();
    let (truth, calib) = (s.rig(), s.calibrated_rig());
    // Camera 0 keeps the identity extrinsics (it defines the reference frame).
    assert_eq!(calib.cameras[0].cam_from_ref, truth.cameras[0].cam_from_ref);
    assert_ne!(calib.cameras[1].cam_from_ref, truth.cameras[1].cam_from_ref);
    let k = calib.cameras[0].intrinsics.fx / truth.cameras[0].intrinsics.fx;
    // 0.3 % std: a draw beyond 5σ = 1.5 % would be a bug, one of exactly 0 too.
    assert!(k != 1.0 && (k - 1.0).abs() < 0.015, "{k}");
    let mut clean = s.clone();
    clean.rig.exact_calibration();
    assert_eq!(clean.calibrated_rig(), clean.rig());
}

#[test]
fn blur_measure_matches_pinhole_geometry() {
    // A sideways move of 1 mm (along the reference x, camera 0's image u axis) at the
    // start pose: camera 0 sees every marker move by fx · Δ / Z (Z ≈ 2.6–2.8 m →
    // ≈ 0.20 px); camera 1, turned 30° and farther, less. The measure is the max over
    // cameras and markers: fx · 1 mm / Z_min with Z_min the nearest marker's depth.
    let s = Scenario::builtin("hover").unwrap();
    let (rig, body) = (s.rig(), s.body());
    let a = s.true_ref_from_world();
    let mut b = a;
    b.translation.vector.x += 0.001;
    let z_min = body
        .markers
        .iter()
        .map(|m| (a * nalgebra::Point3::from(m.position_in_body_m)).z)
        .fold(f64::INFINITY, f64::min);
    let expect = rig.cameras[0].intrinsics.fx * 0.001 / z_min;
    let got = kestrel_sim::runner::blur_px(&rig, &body, &[a, b]);
    assert!((got - expect).abs() < 1e-9, "{got} vs {expect}");
    assert_eq!(kestrel_sim::runner::blur_px(&rig, &body, &[a, a, a]), 0.0);
}

#[test]
fn link_loss_drops_the_configured_fraction() {
    // p = 0.3 over 449 messages: binomial std √(n p (1 − p)) ≈ 9.7 → ±5σ ≈ ±49.
    let mut s = short("hover", 30.0);
    s.delays.link_loss = 0.3;
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let mut v = NoisyTruthVision {
        sigma_m: 0.001,
        sigma_rad: 0.001,
        rng: Rng::new(9),
    };
    let rec = run_with_vision(&s, &mut c, &mut v, &mut |_| {}).unwrap();
    let sm = rec.meta.summary;
    assert_eq!(sm.link_sent, 449);
    let expect = 0.3 * sm.link_sent as f64;
    assert!((sm.link_lost as f64 - expect).abs() < 49.0, "{sm:?}");
    let lost = rec.link.iter().filter(|l| l.t_arrival_ns.is_none()).count() as u64;
    assert_eq!(lost, sm.link_lost);
}
