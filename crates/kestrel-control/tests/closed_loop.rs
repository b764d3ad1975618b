//! Closed-loop tests on the crate's analytic testbed (point mass, the paper's delays).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use kestrel_control::metrics::hover_metrics;
use kestrel_control::testbed::{TestbedConfig, run};
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig, Gains,
    VisionOnlyConfig, VisionOnlyController,
};

fn z_at(log: &[kestrel_control::testbed::Logged], t_s: f64) -> f64 {
    log.iter()
        .find(|l| l.track.t_s >= t_s)
        .unwrap()
        .track
        .position_m[2]
}

fn check_failsafe(cfg: TestbedConfig) {
    // Given a hovering EKF controller, when data is lost from 10 s to 13 s (timeout 0.5 s),
    // then it descends: after the 0.5 s timeout, ≈ 1 s to reach the 0.3 m/s descent rate
    // (loop gain 2/s) and the rest at that rate, the vehicle is ≥ 0.3 m lower at 13 s
    // (0.3 m/s × 2.5 s = 0.75 m minus the spin-up ≈ 0.15 m, halved for margin);
    // when data returns, then position control resumes and the vehicle is back within
    // 10 cm of its setpoint 6 s later.
    let mut c = EkfController::new(EkfControllerConfig::default()).unwrap();
    let log = run(&cfg, &mut c, 20.0, 4);
    let z10 = z_at(&log, 10.0);
    let z13 = z_at(&log, 13.0);
    assert!(z13 - z10 > 0.3, "descended only {} m", z13 - z10);
    assert!(z13 - z10 < 1.0, "fell {} m", z13 - z10);
    let end = log.last().unwrap().track;
    let err: f64 = (0..3)
        .map(|i| (end.position_m[i] - end.setpoint_m[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(err < 0.10, "not recovered: error {err} m");
    assert_eq!(c.mode(), kestrel_control::FlightMode::Normal);
}

#[test]
fn vision_loss_descends_and_recovers() {
    let mut cfg = TestbedConfig::default();
    cfg.vision_outages_s.push([10.0, 13.0]);
    check_failsafe(cfg);
}

#[test]
fn link_loss_descends_and_recovers() {
    let mut cfg = TestbedConfig::default();
    cfg.link_outages_s.push([10.0, 13.0]);
    check_failsafe(cfg);
}

#[test]
fn testbed_hover_orders_the_estimators() {
    // Given the testbed with the paper's delays and a drifting attitude-estimate bias, when
    // each estimator hovers 30 s (seed 1), then EKF < complementary < vision-only in
    // horizontal RMS.
    let cfg = TestbedConfig::default();
    let rms = |c: &mut dyn kestrel_types::FlightController| {
        let log = run(&cfg, c, 30.0, 1);
        let s: Vec<_> = log.iter().map(|l| l.track).collect();
        hover_metrics(&s, 5.0, 30.0).unwrap().rms_xy_m
    };
    let vo = rms(&mut VisionOnlyController::new(VisionOnlyConfig::default()).unwrap());
    let co = rms(&mut ComplementaryController::new(ComplementaryConfig {
        gains: Gains::tuned(),
        ..Default::default()
    })
    .unwrap());
    let ek = rms(&mut EkfController::new(EkfControllerConfig::default()).unwrap());
    assert!(
        ek < co && co < vo,
        "ekf {ek}, complementary {co}, vision-only {vo}"
    );
}

#[test]
fn estimated_delay_flies_without_timestamps() {
    // Given capture timestamps are not used (TimeSource::EstimatedDelay: receipt time minus
    // the delay estimated from vision-vs-IMU motion), when the EKF hovers 30 s on the
    // testbed (true mean delay 86.9 + 27.55 ≈ 114 ms, jitter ±23 ms), then it still
    // hovers within 1.5× the horizontal RMS of the timestamped filter and its estimate
    // is within 25 ms of the true mean delay (the jitter std, a conservative bound for a
    // mean over hundreds of frames with motion only from gusts).
    let cfg = TestbedConfig::default();
    let fly = |ts: kestrel_control::TimeSource| {
        let mut c = EkfController::new(EkfControllerConfig {
            ekf: kestrel_control::EkfConfig {
                time_source: ts,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        let log = run(&cfg, &mut c, 30.0, 2);
        let s: Vec<_> = log.iter().map(|l| l.track).collect();
        (
            hover_metrics(&s, 5.0, 30.0).unwrap().rms_xy_m,
            c.ekf().estimated_delay_s(),
            c.ekf().timestamp_delay_s(),
        )
    };
    let (rms_ts, _, _) = fly(kestrel_control::TimeSource::Timestamps);
    let (rms_est, d_est, d_ts) = fly(kestrel_control::TimeSource::EstimatedDelay);
    let (d_est, d_ts) = (d_est.unwrap(), d_ts.unwrap());
    assert!(
        rms_est < 1.5 * rms_ts,
        "estimated-delay rms {rms_est} vs timestamped {rms_ts}"
    );
    assert!(
        (d_est - d_ts).abs() < 0.025,
        "delay estimate {d_est} vs timestamps {d_ts}"
    );
}
