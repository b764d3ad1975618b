//! A long hover on the simulator with one of the flight controllers (not a test): hover
//! figures per window and over the whole hover, and how the run ended.
//!
//! ```sh
//! cargo run --release -p kestrel-control --example long_hover -- ekf 3600 [scenario.toml]
//! ```
//! Estimator: vision-only, complementary or ekf (the demo's gains); the scenario: a TOML
//! file or a shipped name (default: hover). Truth is recorded at 100 Hz.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use kestrel_control::metrics::{TrackSample, hover_metrics};
use kestrel_control::*;
use kestrel_sim::recording::RunEnd;
use kestrel_sim::scenario::Scenario;
use kestrel_types::FlightController;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let estimator = args.get(1).map_or("ekf", String::as_str);
    let secs: f64 = args.get(2).map_or(120.0, |s| s.parse().unwrap());
    let mut s = match args.get(3) {
        Some(p) if std::path::Path::new(p).is_file() => {
            Scenario::from_toml_str(p, &std::fs::read_to_string(p).unwrap()).unwrap()
        }
        Some(name) => Scenario::builtin(name).unwrap(),
        None => Scenario::builtin("hover").unwrap(),
    };
    s.duration_s = secs;
    s.recording.every_ticks = 10;
    let vehicle = VehicleParams::for_mass(s.vehicle.total_mass_kg());
    let mut ctl: Box<dyn FlightController> = match estimator {
        "vision-only" => Box::new(
            VisionOnlyController::new(VisionOnlyConfig {
                vehicle,
                ..Default::default()
            })
            .unwrap(),
        ),
        "complementary" => Box::new(
            ComplementaryController::new(ComplementaryConfig {
                vehicle,
                gains: Gains::tuned(),
                ..Default::default()
            })
            .unwrap(),
        ),
        _ => Box::new(
            EkfController::new(EkfControllerConfig {
                vehicle,
                ..Default::default()
            })
            .unwrap(),
        ),
    };
    let rec = kestrel_sim::runner::run(&s, ctl.as_mut(), &mut |t| {
        if (t.round() as u64).is_multiple_of(300) {
            eprintln!("  {t:.0} s");
        }
    })
    .unwrap();
    let samples: Vec<TrackSample> = rec
        .state
        .iter()
        .map(|t| {
            let t_s = t.t_ns as f64 * 1e-9;
            let sp = s.setpoint_at(t_s);
            TrackSample {
                t_s,
                position_m: t.position_m,
                setpoint_m: sp.position_m.into(),
                yaw_rad: t.yaw_pitch_roll_rad[0],
                yaw_setpoint_rad: sp.yaw_rad,
            }
        })
        .collect();
    let sm = rec.meta.summary;
    // The hover ends where the low-battery landing begins (or the run).
    let hover_end = match sm.end {
        RunEnd::Landed {
            battery_land_s: Some(t),
            ..
        } => t,
        _ => sm.sim_seconds,
    };
    println!(
        "{estimator} on {}: {:.1} s simulated, {}",
        s.name, sm.sim_seconds, sm.end
    );
    let window = 300.0_f64.min(hover_end);
    let mut t0 = 5.0;
    while t0 + 1.0 < hover_end {
        let t1 = (t0 + window).min(hover_end);
        if let Some(h) = hover_metrics(&samples, t0, t1) {
            println!(
                "  [{t0:6.0}, {t1:6.0}] s  rms_xy {:5.2} cm  rms_z {:5.2} cm  p2p_xy {:5.1} cm",
                h.rms_xy_m * 100.0,
                h.rms_z_m * 100.0,
                h.p2p_xy_m * 100.0
            );
        }
        t0 = t1;
    }
    // The landing, 0.5 s a line, from the low-battery failsafe on.
    for t in rec.state.iter().step_by(50) {
        let t_s = t.t_ns as f64 * 1e-9;
        if t_s + 0.5 >= hover_end {
            println!(
                "  landing {t_s:7.1} s  z {:6.3} m  vz {:6.3} m/s",
                t.position_m[2], t.velocity_m_s[2]
            );
        }
    }
    if let Some(h) = hover_metrics(&samples, 5.0, hover_end) {
        println!(
            "  [     5, {hover_end:6.0}] s  rms_xy {:5.2} cm  rms_z {:5.2} cm  p2p_xy {:5.1} cm (whole hover)",
            h.rms_xy_m * 100.0,
            h.rms_z_m * 100.0,
            h.p2p_xy_m * 100.0
        );
    }
}
