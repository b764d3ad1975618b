//! Closed-loop tests on the simulator's plant (`kestrel-sim`'s vehicle, IMU, black box,
//! gusts, battery, Table I delays and link) with noisy-truth vision (see `support`).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod support;

use kestrel_control::metrics::hover_metrics;
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig, Gains,
    VisionOnlyConfig, VisionOnlyController,
};
use kestrel_sim::link::DelayModel;
use support::{Logged, Outages, fly, hover, track, vehicle};

fn z_at(log: &[Logged], t_s: f64) -> f64 {
    log.iter()
        .find(|l| l.track.t_s >= t_s)
        .unwrap()
        .track
        .position_m[2]
}

fn check_failsafe(outages: Outages) {
    // Given a hovering EKF controller, when data is lost from 10 s to 13 s (timeout 0.5 s),
    // then it descends: after the 0.5 s timeout, ≈ 1 s to reach the 0.3 m/s descent rate
    // (loop gain 2/s) and the rest at that rate, the vehicle is ≥ 0.3 m lower at 13 s
    // (0.3 m/s × 2.5 s = 0.75 m minus the spin-up ≈ 0.15 m, halved for margin);
    // when data returns, then position control resumes and the vehicle is back within
    // 10 cm of its setpoint 6 s later.
    let s = hover(20.0, 4);
    let mut c = EkfController::new(EkfControllerConfig {
        vehicle: vehicle(&s),
        ..Default::default()
    })
    .unwrap();
    let log = fly(&s, &mut c, &outages);
    let z10 = z_at(&log, 10.0);
    let z13 = z_at(&log, 13.0);
    eprintln!("failsafe: descended {:.3} m", z13 - z10);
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
    check_failsafe(Outages {
        vision_s: vec![[10.0, 13.0]],
        ..Default::default()
    });
}

#[test]
fn link_loss_descends_and_recovers() {
    check_failsafe(Outages {
        link_s: vec![[10.0, 13.0]],
        ..Default::default()
    });
}

/// Upper bounds on the hover RMS from outside the code under test: the design notes'
/// one-axis model with the paper's delays (`design.md`, "Simulator realism") and the
/// paper's own figure. They hold for the simulator's hover, whose disturbances (gusts
/// 0.08 N, the drifting 0.7° attitude-estimate bias) lie inside that model's range.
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
    /// wobble driven by the drifting attitude bias (Gauss–Markov, correlation time `tau_s`)
    /// holds about `window_s / 2τ` independent stretches, so its mean square scatters by a
    /// relative √(2τ / window_s). A long-run figure, one such σ up, bounds the window's
    /// RMS: factor √(1 + √(2τ / window_s)) (1.38 for 25 s at τ = 10 s).
    pub fn window_factor(window_s: f64, tau_s: f64) -> f64 {
        (1.0 + (2.0 * tau_s / window_s).sqrt()).sqrt()
    }
}

#[test]
fn simulated_hover_orders_the_estimators() {
    // Given the simulator's hover (the paper's delays, gusts, a drifting attitude-estimate
    // bias), when each estimator hovers 30 s (seed 1), then EKF < complementary <
    // vision-only in horizontal RMS, and each is below its bound from the design notes'
    // model and the paper ([`hover_bounds`]), so the three cannot all get worse together.
    let s = hover(30.0, 1);
    let vehicle = vehicle(&s);
    let rms = |c: &mut dyn kestrel_types::FlightController| {
        let log = fly(&s, c, &Outages::default());
        hover_metrics(&track(&log), 5.0, 30.0).unwrap().rms_xy_m
    };
    let vo = rms(&mut VisionOnlyController::new(VisionOnlyConfig {
        vehicle,
        ..Default::default()
    })
    .unwrap());
    let co = rms(&mut ComplementaryController::new(ComplementaryConfig {
        vehicle,
        gains: Gains::tuned(),
        ..Default::default()
    })
    .unwrap());
    let ek = rms(&mut EkfController::new(EkfControllerConfig {
        vehicle,
        ..Default::default()
    })
    .unwrap());
    eprintln!("hover rms xy: vision-only {vo:.4}, complementary {co:.4}, ekf {ek:.4}");
    assert!(
        ek < co && co < vo,
        "ekf {ek}, complementary {co}, vision-only {vo}"
    );
    // The window is [5, 30] s: 25 s.
    let k = hover_bounds::window_factor(25.0, s.lowlevel.bias_tau_s);
    assert!(ek < k * hover_bounds::EKF_RMS_XY_M, "ekf {ek}");
    assert!(
        co < k * hover_bounds::COMPLEMENTARY_RMS_XY_M,
        "complementary {co}"
    );
    assert!(vo < hover_bounds::VISION_ONLY_RMS_XY_M, "vision-only {vo}");
}

/// Mean of the largest of `n` independent draws from a delay model (`N(mean, std)`
/// clamped to `[min, max]`), ms: `E = lo + ∫_lo^hi (1 − F(x)ⁿ) dx`, where the clamped
/// CDF `F` is `Φ((x − mean)/std)` on `[lo, hi)` (midpoint rule, 10⁴ steps: far finer than
/// a bound in ms). `n = 1` gives the clamped normal's mean.
fn mean_of_largest_ms(d: &DelayModel, n: i32) -> f64 {
    if d.std_ms == 0.0 {
        return d.mean_ms.clamp(d.min_ms, d.max_ms);
    }
    // Φ by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
    let erf = |x: f64| {
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let y = 1.0
            - t * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))))
                * (-x * x).exp();
        y.copysign(x)
    };
    let cdf = |x: f64| 0.5 * (1.0 + erf((x - d.mean_ms) / (d.std_ms * std::f64::consts::SQRT_2)));
    let steps = 10_000;
    let h = (d.max_ms - d.min_ms) / steps as f64;
    let tail: f64 = (0..steps)
        .map(|k| 1.0 - cdf(d.min_ms + (k as f64 + 0.5) * h).powi(n))
        .sum();
    d.min_ms + tail * h
}

#[test]
fn estimated_delay_flies_without_timestamps() {
    // Given capture timestamps are not used (TimeSource::EstimatedDelay: receipt time minus
    // the delay estimated from vision-vs-IMU motion), when the EKF hovers 30 s on the
    // simulator, then it still hovers within 1.5× the horizontal RMS of the timestamped
    // filter, and both its delay figures agree with the delays the scenario configures.
    //
    // The oracle is the configuration (`kestrel_sim::link`): a frame set is delivered when
    // the later of the two cameras' frames is, each N(53.9, 7.8) ms clamped to [35, 75];
    // processing N(1.5, 0.5) clamped to [0.5, 5]; the link N(27.55, 9.4) clamped to
    // [5, 48]; the vehicle reads the link at the next 1 ms tick (+0.5 ms on average).
    // Their means add up to 58.28 + 1.50 + 27.53 + 0.5 = 87.82 ms; by hand, without the
    // clamps: 53.9 + 7.8/√π (the larger of two normals) + 1.5 + 27.55 + 0.5 = 87.85 ms.
    // - The timestamps' mean (capture → receipt over ≈ 450 frames): the per-frame std is
    //   √(6.39² + 0.49² + 9.21² + 0.29²) = 11.2 ms (the larger camera's, processing, link,
    //   tick), so the mean of 450 is good to 11.2/√450 = 0.53 ms; 5σ = 2.7 ms. The FIFOs
    //   (a message never overtakes the one before) never bind for the cameras and
    //   processing (their spread, 40 and 4.5 ms, is below the 66.7 ms frame interval) and
    //   for the link only when its delay drops by more than the send interval, a > 4σ
    //   event: within 3 ms.
    // - The motion-matched estimate: the best single shift of jittered data, from the
    //   hover's gust-driven motion only; bounded by the per-frame jitter std, 11.2 ms,
    //   rounded up to its 5 ms grid: 15 ms.
    let mut s = hover(30.0, 2);
    // Synchronised cameras: the configured delay below is the later of the cameras'
    // delays from one capture (with a skew, the later camera's starts later).
    s.camera.capture_skew_ms = Some(0.0);
    let d = &s.delays;
    let cameras = s.rig().cameras.len() as i32;
    let configured_ms = mean_of_largest_ms(&d.camera, cameras)
        + mean_of_largest_ms(&d.processing, 1)
        + mean_of_largest_ms(&d.link, 1)
        + 0.5;
    let by_hand_ms = 53.9 + 7.8 / std::f64::consts::PI.sqrt() + 1.5 + 27.55 + 0.5;
    assert!((configured_ms - by_hand_ms).abs() < 0.1, "{configured_ms}");
    let configured_s = configured_ms * 1e-3;
    let fly_with = |ts: kestrel_control::TimeSource| {
        let mut c = EkfController::new(EkfControllerConfig {
            vehicle: vehicle(&s),
            ekf: kestrel_control::EkfConfig {
                time_source: ts,
                ..Default::default()
            },
            ..Default::default()
        })
        .unwrap();
        let log = fly(&s, &mut c, &Outages::default());
        (
            hover_metrics(&track(&log), 5.0, 30.0).unwrap().rms_xy_m,
            c.ekf().estimated_delay_s(),
            c.ekf().timestamp_delay_s(),
        )
    };
    let (rms_ts, _, _) = fly_with(kestrel_control::TimeSource::Timestamps);
    let (rms_est, d_est, d_ts) = fly_with(kestrel_control::TimeSource::EstimatedDelay);
    let (d_est, d_ts) = (d_est.unwrap(), d_ts.unwrap());
    eprintln!(
        "delay: configured {configured_s:.4} s, timestamps {d_ts:.4} s, estimated {d_est:.4} s; \
         rms xy {rms_ts:.4} (timestamps) vs {rms_est:.4} m (estimated)"
    );
    assert!(
        rms_est < 1.5 * rms_ts,
        "estimated-delay rms {rms_est} vs timestamped {rms_ts}"
    );
    assert!(
        (d_ts - configured_s).abs() < 0.003,
        "timestamp mean delay {d_ts} vs configured {configured_s}"
    );
    assert!(
        (d_est - configured_s).abs() < 0.015,
        "delay estimate {d_est} vs configured {configured_s}"
    );
}
