//! Closed-loop checks of `kestrel demo` on the real simulator (frames rendered and tracked).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use kestrel_control::metrics::{TrackSample, hover_metrics};
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig, Gains,
    VehicleParams, VisionOnlyConfig, VisionOnlyController,
};
use kestrel_sim::scenario::Scenario;
use kestrel_types::FlightController;

fn hover_rms_xy(ctl: &mut dyn FlightController, seconds: f64) -> f64 {
    let mut s = Scenario::builtin("hover").unwrap();
    s.duration_s = seconds;
    s.recording.every_ticks = 10;
    let rec = kestrel_sim::runner::run(&s, ctl, &mut |_| {}).unwrap();
    let samples: Vec<TrackSample> = rec
        .state
        .iter()
        .map(|t| TrackSample {
            t_s: t.t_ns as f64 * 1e-9,
            position_m: t.position_m,
            setpoint_m: [0.0; 3],
            yaw_rad: t.yaw_pitch_roll_rad[0],
            yaw_setpoint_rad: 0.0,
        })
        .collect();
    hover_metrics(&samples, 5.0, seconds).unwrap().rms_xy_m
}

/// Upper bounds on the hover RMS from outside the code under test: the design notes'
/// one-axis model with the paper's delays (`design.md`, "Simulator realism") and the
/// paper. The hover scenario's disturbances (gusts 0.08 N, the drifting 0.7° attitude
/// bias, Table I delays) lie inside that model's range.
mod hover_bounds {
    /// EKF on [p, v, accel bias], each frame fused at its capture time: 0.5 cm indoors,
    /// 1.4 cm with strong (0.15 N) gusts — the strong-gust figure bounds our lighter gusts.
    pub const EKF_RMS_XY_M: f64 = 0.014;
    /// A well-tuned complementary filter + PID (the paper's §V-B): 1–5 cm.
    pub const COMPLEMENTARY_RMS_XY_M: f64 = 0.05;
    /// Vision-only PID with the paper's small gains: the paper's Fig. 9 wobble of
    /// ≈ ±15 cm. An oscillation of amplitude A has an RMS ≤ A over any window, so 15 cm
    /// bounds it as it is (the design notes' tuned vision-only figure, 2–8 cm, would be a
    /// bound for the tuned gains only).
    pub const VISION_ONLY_RMS_XY_M: f64 = 0.15;

    /// The RMS figures above are long-run values; a window of `window_s` seconds of a
    /// wobble driven by the drifting attitude bias (Gauss–Markov, τ = 10 s) holds about
    /// `window_s / 2τ` independent stretches, so its mean square scatters by a relative
    /// √(2τ / window_s). A long-run figure, one such σ up, bounds the window's RMS:
    /// factor √(1 + √(2τ / window_s)) (1.47 for 15 s, 1.38 for 25 s).
    pub fn window_factor(window_s: f64) -> f64 {
        let tau_s = 10.0;
        (1.0 + (2.0 * tau_s / window_s).sqrt()).sqrt()
    }
}

#[test]
fn hover_rms_orders_ekf_below_complementary_below_vision_only() {
    // Given the seeded hover scenario (paper delays, gusts, drifting attitude bias), when
    // each estimator flies it for 20 s with the demo's gains (the paper's for vision-only,
    // tuned for the IMU-fused ones), then hover RMS orders EKF < complementary < vision-only,
    // and each stays below its bound from the design notes' model and the paper
    // ([`hover_bounds`]), so the three cannot all get worse together.
    let s = Scenario::builtin("hover").unwrap();
    let vehicle = VehicleParams::for_mass(s.vehicle.total_mass_kg());
    let mut vo = VisionOnlyController::new(VisionOnlyConfig {
        vehicle,
        ..Default::default()
    })
    .unwrap();
    let mut co = ComplementaryController::new(ComplementaryConfig {
        vehicle,
        gains: Gains::tuned(),
        ..Default::default()
    })
    .unwrap();
    let mut ek = EkfController::new(EkfControllerConfig {
        vehicle,
        ..Default::default()
    })
    .unwrap();
    let r_vo = hover_rms_xy(&mut vo, 20.0);
    let r_co = hover_rms_xy(&mut co, 20.0);
    let r_ek = hover_rms_xy(&mut ek, 20.0);
    eprintln!("hover rms xy: vision-only {r_vo:.4}, complementary {r_co:.4}, ekf {r_ek:.4}");
    assert!(r_ek < r_co, "ekf {r_ek} !< complementary {r_co}");
    assert!(r_co < r_vo, "complementary {r_co} !< vision-only {r_vo}");
    // The window is [5, 20] s: 15 s.
    let k = hover_bounds::window_factor(15.0);
    assert!(r_ek < k * hover_bounds::EKF_RMS_XY_M, "ekf {r_ek}");
    assert!(
        r_co < k * hover_bounds::COMPLEMENTARY_RMS_XY_M,
        "complementary {r_co}"
    );
    assert!(
        r_vo < hover_bounds::VISION_ONLY_RMS_XY_M,
        "vision-only {r_vo}"
    );
}

#[test]
fn demo_json_has_the_documented_keys() {
    // Given a short run of one scenario and estimator, when `kestrel demo --json` runs, then
    // stdout is one JSON document with the keys, null where they do not apply, and
    // the plot and recording are written.
    let out = std::env::temp_dir().join(format!("kestrel_demo_test_{}", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args([
            "demo",
            "--scenario",
            "hover",
            "--estimator",
            "ekf",
            "--seconds",
            "8",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let runs = doc["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 1);
    let r = &runs[0];
    for key in [
        "scenario",
        "estimator",
        "hover_rms_xy_m",
        "hover_rms_z_m",
        "hover_p2p_xy_m",
        "disturbance_max_m",
        "disturbance_recovery_s",
        "trajectory_rms_m",
        "yaw_rms_deg",
        "vision_delay_est_ms",
    ] {
        assert!(r.get(key).is_some(), "missing {key}");
    }
    assert_eq!(r["scenario"], "hover");
    assert!(r["hover_rms_xy_m"].as_f64().unwrap() > 0.0);
    assert!(r["disturbance_max_m"].is_null() && r["trajectory_rms_m"].is_null());
    assert!(out.join("hover.png").is_file());
    assert!(out.join("hover_ekf").join("meta.json").is_file());
    assert!(out.join("hover_ekf").join("truth.jsonl").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn demo_runs_recorded_in_mcap_replay_to_the_same_poses() {
    // Given a 3 s EKF hover flown by `kestrel demo --record DIR`, when `kestrel replay`
    // runs the pipeline on DIR/hover_ekf.mcap with the rig and body stored in it, then its
    // poses.jsonl is the demo's own recording's byte for byte: the demo records in the
    // format of `track --record`, tracked on the same numbers.
    let dir = std::env::temp_dir().join(format!("kestrel_demo_record_{}", std::process::id()));
    let bin = env!("CARGO_BIN_EXE_kestrel");
    let (out, mcap) = (dir.join("out"), dir.join("mcap"));
    let o = std::process::Command::new(bin)
        .args([
            "demo",
            "--scenario",
            "hover",
            "--estimator",
            "ekf",
            "--seconds",
            "3",
        ])
        .arg("--out")
        .arg(&out)
        .arg("--record")
        .arg(&mcap)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = mcap.join("hover_ekf.mcap");
    let replayed = dir.join("replayed.jsonl");
    let r = std::process::Command::new(bin)
        .arg("replay")
        .arg(&file)
        .arg("--out")
        .arg(&replayed)
        .arg("--json")
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let demo_poses = std::fs::read_to_string(out.join("hover_ekf").join("poses.jsonl")).unwrap();
    let sets = demo_poses.lines().count() as u64;
    assert!(sets >= 40, "{sets} frame sets in 3 s at 15 FPS");
    assert_eq!(doc["poses_identical"].as_u64(), Some(sets), "{doc}");
    assert_eq!(std::fs::read_to_string(&replayed).unwrap(), demo_poses);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_rejects_an_unknown_estimator() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["demo", "--estimator", "magic"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("vision-only, complementary, ekf"));
}
