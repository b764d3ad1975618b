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

/// Upper bounds on the hover RMS from outside the code under test: the design notes'
/// one-axis model with the paper's delays (`design.md`, "Simulator realism") and the
/// paper's own figure. They hold for the testbed and for the simulator's hover, whose
/// disturbances (gusts 0.05–0.08 N, the drifting 0.7° attitude bias) lie inside that
/// model's range.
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
fn testbed_hover_orders_the_estimators() {
    // Given the testbed with the paper's delays and a drifting attitude-estimate bias, when
    // each estimator hovers 30 s (seed 1), then EKF < complementary < vision-only in
    // horizontal RMS, and each is below its bound from the design notes' model and the
    // paper ([`hover_bounds`]), so the three cannot all get worse together.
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
    eprintln!("testbed hover rms xy: vision-only {vo:.4}, complementary {co:.4}, ekf {ek:.4}");
    assert!(
        ek < co && co < vo,
        "ekf {ek}, complementary {co}, vision-only {vo}"
    );
    // The window is [5, 30] s: 25 s.
    let k = hover_bounds::window_factor(25.0);
    assert!(ek < k * hover_bounds::EKF_RMS_XY_M, "ekf {ek}");
    assert!(
        co < k * hover_bounds::COMPLEMENTARY_RMS_XY_M,
        "complementary {co}"
    );
    assert!(vo < hover_bounds::VISION_ONLY_RMS_XY_M, "vision-only {vo}");
}

/// Mean of `N(mean, std)` clamped to `[lo, hi]`, as the testbed draws its delays:
/// `lo·Φ(α) + hi·(1 − Φ(β)) + mean·(Φ(β) − Φ(α)) + std·(φ(α) − φ(β))` with
/// `α = (lo − mean)/std`, `β = (hi − mean)/std` (the clamped normal's first moment).
fn clamped_normal_mean(mean: f64, std: f64, lo: f64, hi: f64) -> f64 {
    // Φ by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7): ample for a bound in ms.
    let erf = |x: f64| {
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let y = 1.0
            - t * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))))
                * (-x * x).exp();
        y.copysign(x)
    };
    let cdf = |z: f64| 0.5 * (1.0 + erf(z / std::f64::consts::SQRT_2));
    let pdf = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let (a, b) = ((lo - mean) / std, (hi - mean) / std);
    lo * cdf(a) + hi * (1.0 - cdf(b)) + mean * (cdf(b) - cdf(a)) + std * (pdf(a) - pdf(b))
}

#[test]
fn estimated_delay_flies_without_timestamps() {
    // Given capture timestamps are not used (TimeSource::EstimatedDelay: receipt time minus
    // the delay estimated from vision-vs-IMU motion), when the EKF hovers 30 s on the
    // testbed, then it still hovers within 1.5× the horizontal RMS of the timestamped
    // filter, and both its delay figures agree with the delays the testbed configures.
    //
    // The oracle is the configuration: camera N(86.9, 20.6) ms clamped to [0.3·86.9, 121],
    // link N(27.55, 9.4) ms clamped to [0.3·27.55, 48]; their clamped means add up to
    // 86.49 + 27.57 = 114.06 ms, and the receipt waits for the next 1 ms tick (+0.5 ms
    // on average).
    // - The timestamps' mean (capture → receipt over ≈ 450 frames): the sum's std is
    //   √(20.6² + 9.4²) = 22.6 ms, so the mean of 450 is good to 22.6/√450 = 1.07 ms;
    //   5σ = 5.3 ms, plus ≤ 1 ms for the FIFO (a message never overtakes the previous
    //   one, which lengthens a few): within 6.5 ms.
    // - The motion-matched estimate: the best single shift of jittered data, from the
    //   hover's gust-driven motion only; bounded by the jitter std, 22.6 ms, rounded up
    //   to 25 ms (its grid is 5 ms).
    let cfg = TestbedConfig::default();
    let [cm, cs, cmax] = cfg.camera_delay_ms;
    let [lm, ls, lmax] = cfg.link_delay_ms;
    let configured_s = (clamped_normal_mean(cm, cs, 0.3 * cm, cmax)
        + clamped_normal_mean(lm, ls, 0.3 * lm, lmax)
        + 0.5)
        * 1e-3;
    assert!((configured_s - 0.11456).abs() < 2e-4, "{configured_s}");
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
    eprintln!(
        "delay: configured {configured_s:.4} s, timestamps {d_ts:.4} s, estimated {d_est:.4} s"
    );
    assert!(
        rms_est < 1.5 * rms_ts,
        "estimated-delay rms {rms_est} vs timestamped {rms_ts}"
    );
    assert!(
        (d_ts - configured_s).abs() < 0.0065,
        "timestamp mean delay {d_ts} vs configured {configured_s}"
    );
    assert!(
        (d_est - configured_s).abs() < 0.025,
        "delay estimate {d_est} vs configured {configured_s}"
    );
}
