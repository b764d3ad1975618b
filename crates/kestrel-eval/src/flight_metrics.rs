//! The flight figures of the paper's Figs. 9–11, per scenario, from a run's *true*
//! vehicle positions: which window each figure covers, how the pushes of the disturbance
//! scenario are combined, where a run that ended early stops counting. The per-sample
//! statistics themselves (RMS, peak-to-peak, excursion and recovery of one push) are
//! `kestrel_control::metrics`'; this module decides what they are applied to, so that
//! `kestrel demo` and `kestrel eval flight` report the same numbers for the same run.
//!
//! Why here and not in `kestrel-sim`: the simulator is controller-agnostic (it flies any
//! `FlightController`) and must not depend on `kestrel-control`, whose tests fly the
//! simulator; the statistics live in `kestrel-control` and the scenarios and run ends in
//! `kestrel-sim`, and this crate is the one that sees both.
//!
//! Windows (times in seconds of simulated time):
//! - the figures stop at [`figures_end_s`]: the scenario's end, or where the run ended
//!   early (the low-battery landing began, the touch-down, the crash, the fly-away);
//! - they start after [`settle_s`]: an eighth of that, at most [`SETTLE_MAX_S`];
//! - hover: [`HOVER_WINDOW_S`] after settling (or up to the end);
//! - disturbance: from each push to the next push (the last one: to the end); recovery is
//!   within [`RECOVERY_THRESHOLD_M`] horizontally, held for [`RECOVERY_HOLD_S`];
//! - trajectory: from settling to the end.

use crate::flight::FlightScenario;
use kestrel_control::metrics::{
    HoverMetrics, TrackSample, disturbance_metrics, hover_metrics, tracking_rms_m, yaw_rms_deg,
};
use kestrel_sim::recording::{Recording, RunEnd};
use kestrel_sim::scenario::Scenario;
use serde::Serialize;

/// Longest settling time left out at the start of a run, s.
pub const SETTLE_MAX_S: f64 = 5.0;
/// Length of the hover window after settling, s.
pub const HOVER_WINDOW_S: f64 = 30.0;
/// Horizontal distance from the setpoint that counts as recovered after a push, m.
pub const RECOVERY_THRESHOLD_M: f64 = 0.05;
/// How long the vehicle must stay within [`RECOVERY_THRESHOLD_M`] to count as recovered, s.
pub const RECOVERY_HOLD_S: f64 = 1.0;

/// The figures of one run: the JSON object of `kestrel demo --json` and of each run of
/// `kestrel eval flight --json` (keys documented in `docs/eval/README.md`); `None` (JSON
/// `null`) where a figure does not apply to the scenario or the estimator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightMetrics {
    /// Scenario name (`hover`, `disturbance`, `trajectory`).
    pub scenario: String,
    /// Estimator name (`vision-only`, `complementary`, `ekf`).
    pub estimator: String,
    /// Hover: RMS horizontal distance from the setpoint, m.
    pub hover_rms_xy_m: Option<f64>,
    /// Hover: RMS height error, m.
    pub hover_rms_z_m: Option<f64>,
    /// Hover: peak-to-peak horizontal error, the larger of the x and y ranges, m.
    pub hover_p2p_xy_m: Option<f64>,
    /// Disturbance: largest horizontal distance from the setpoint after a push, m.
    pub disturbance_max_m: Option<f64>,
    /// Disturbance: seconds from a push until recovered (the slowest push), s.
    pub disturbance_recovery_s: Option<f64>,
    /// Disturbance runs: whether the vehicle recovered after every push (`None` for other
    /// scenarios), so a missing `disturbance_recovery_s` is not ambiguous.
    pub disturbance_recovered: Option<bool>,
    /// Trajectory: RMS 3-D distance from the moving setpoint, m.
    pub trajectory_rms_m: Option<f64>,
    /// Trajectory: RMS yaw error, degrees.
    pub yaw_rms_deg: Option<f64>,
    /// The vision delay the estimator estimated from the data, ms.
    pub vision_delay_est_ms: Option<f64>,
    /// How the run ended (completed, landed, crashed, left the flight volume).
    pub end: RunEnd,
    /// Mean capture-to-arrival delay from the message timestamps, ms.
    #[serde(rename = "vision_delay_timestamps_ms")]
    pub timestamp_delay_ms: Option<f64>,
}

/// The samples the figures are computed on: every recorded tick of the true vehicle state
/// against the scenario's setpoint at that time.
pub fn track_samples(recording: &Recording, scenario: &Scenario) -> Vec<TrackSample> {
    recording
        .state
        .iter()
        .map(|t| {
            let t_s = t.t_ns as f64 * 1e-9;
            let sp = scenario.setpoint_at(t_s);
            TrackSample {
                t_s,
                position_m: t.position_m,
                setpoint_m: [sp.position_m.x, sp.position_m.y, sp.position_m.z],
                yaw_rad: t.yaw_pitch_roll_rad[0],
                yaw_setpoint_rad: sp.yaw_rad,
            }
        })
        .collect()
}

/// Where the figures stop, s: the flight proper, up to the low-battery landing, the
/// touch-down, the crash or the fly-away that ended the run early; never past the
/// scenario's `duration_s`.
pub fn figures_end_s(end: RunEnd, duration_s: f64) -> f64 {
    match end {
        RunEnd::Completed => duration_s,
        RunEnd::Landed {
            battery_land_s: Some(b),
            ..
        } => b,
        RunEnd::Landed { t_s, .. }
        | RunEnd::Crashed { t_s, .. }
        | RunEnd::LeftFlightVolume { t_s, .. } => t_s,
    }
    .min(duration_s)
}

/// Settling time left out at the start, s: an eighth of the flight, at most
/// [`SETTLE_MAX_S`].
pub fn settle_s(end_s: f64) -> f64 {
    (end_s / 8.0).min(SETTLE_MAX_S)
}

/// Hover figures over [`HOVER_WINDOW_S`] after settling (or up to `end_s`); `None` when
/// that window holds no samples.
pub fn hover_figures(samples: &[TrackSample], end_s: f64) -> Option<HoverMetrics> {
    let from_s = settle_s(end_s);
    hover_metrics(samples, from_s, (from_s + HOVER_WINDOW_S).min(end_s))
}

/// Disturbance figures over all pushes of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceFigures {
    /// Largest horizontal distance from the setpoint after any push, m.
    pub max_m: f64,
    /// The slowest push's recovery time, s; `None` when some push was not recovered from.
    pub recovery_s: Option<f64>,
    /// Whether the vehicle recovered after every push.
    pub recovered: bool,
}

/// Disturbance figures for pushes at `push_times_s` (those before `end_s` count): each
/// push is looked at until the next one (the last until `end_s`); the largest excursion
/// over all of them and the slowest recovery. `None` when no push has samples.
pub fn disturbance_figures(
    samples: &[TrackSample],
    push_times_s: &[f64],
    end_s: f64,
) -> Option<DisturbanceFigures> {
    let pushes: Vec<f64> = push_times_s
        .iter()
        .copied()
        .filter(|t| *t < end_s)
        .collect();
    let mut max_m: Option<f64> = None;
    // None: no push looked at yet; Some(None): some push was never recovered from.
    let mut slowest: Option<Option<f64>> = None;
    for (i, t0) in pushes.iter().enumerate() {
        let t1 = pushes.get(i + 1).copied().unwrap_or(end_s);
        let Some(d) = disturbance_metrics(samples, *t0, t1, RECOVERY_THRESHOLD_M, RECOVERY_HOLD_S)
        else {
            continue;
        };
        max_m = Some(max_m.map_or(d.max_m, |x| x.max(d.max_m)));
        slowest = Some(match (slowest, d.recovery_s) {
            (None, r) => r,
            (Some(Some(a)), Some(b)) => Some(a.max(b)),
            _ => None,
        });
    }
    let slowest = slowest?;
    Some(DisturbanceFigures {
        max_m: max_m?,
        recovery_s: slowest,
        recovered: slowest.is_some(),
    })
}

/// Trajectory figures from settling to `end_s`: RMS 3-D distance from the moving setpoint
/// (m) and RMS yaw error (degrees); `None` each when the window holds no samples.
pub fn trajectory_figures(samples: &[TrackSample], end_s: f64) -> (Option<f64>, Option<f64>) {
    let from_s = settle_s(end_s);
    (
        tracking_rms_m(samples, from_s, end_s),
        yaw_rms_deg(samples, from_s, end_s),
    )
}

/// The delays a run's estimator reported, ms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Delays {
    /// Estimated from the data (complementary, EKF).
    pub estimated_ms: Option<f64>,
    /// Mean capture-to-arrival delay from the message timestamps (vision-only, EKF).
    pub timestamps_ms: Option<f64>,
}

/// The figures of one run of `kind` (the scenario's figures only, the others `None`).
pub fn flight_metrics(
    kind: FlightScenario,
    estimator: &str,
    scenario: &Scenario,
    samples: &[TrackSample],
    end: RunEnd,
    delays: Delays,
) -> FlightMetrics {
    let end_s = figures_end_s(end, scenario.duration_s);
    let mut m = FlightMetrics {
        scenario: kind.name().to_string(),
        estimator: estimator.to_string(),
        hover_rms_xy_m: None,
        hover_rms_z_m: None,
        hover_p2p_xy_m: None,
        disturbance_max_m: None,
        disturbance_recovery_s: None,
        disturbance_recovered: None,
        trajectory_rms_m: None,
        yaw_rms_deg: None,
        vision_delay_est_ms: delays.estimated_ms,
        end,
        timestamp_delay_ms: delays.timestamps_ms,
    };
    match kind {
        FlightScenario::Hover => {
            if let Some(h) = hover_figures(samples, end_s) {
                m.hover_rms_xy_m = Some(h.rms_xy_m);
                m.hover_rms_z_m = Some(h.rms_z_m);
                m.hover_p2p_xy_m = Some(h.p2p_xy_m);
            }
        }
        FlightScenario::Disturbance => {
            let pushes: Vec<f64> = scenario.pushes.iter().map(|p| p.t_s).collect();
            if let Some(d) = disturbance_figures(samples, &pushes, end_s) {
                m.disturbance_max_m = Some(d.max_m);
                m.disturbance_recovery_s = d.recovery_s;
                m.disturbance_recovered = Some(d.recovered);
            }
        }
        FlightScenario::Trajectory => {
            let (rms_m, yaw_deg) = trajectory_figures(samples, end_s);
            m.trajectory_rms_m = rms_m;
            m.yaw_rms_deg = yaw_deg;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use std::f64::consts::{PI, TAU};

    const DT_S: f64 = 0.01; // the demo's recording rate: every 10th 1 kHz tick

    /// A path sampled at 100 Hz over `[0, end_s]`: position `f(t)` against a setpoint at
    /// the origin (yaw `yaw(t)` against 0).
    fn path(end_s: f64, f: impl Fn(f64) -> [f64; 3], yaw: impl Fn(f64) -> f64) -> Vec<TrackSample> {
        (0..=(end_s / DT_S).round() as usize)
            .map(|k| {
                let t_s = k as f64 * DT_S;
                TrackSample {
                    t_s,
                    position_m: f(t_s),
                    setpoint_m: [0.0; 3],
                    yaw_rad: yaw(t_s),
                    yaw_setpoint_rad: 0.0,
                }
            })
            .collect()
    }

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} != {b} ± {tol}");
    }

    #[test]
    fn the_windows_follow_the_run_end() {
        // Given a completed 40 s run, then the figures run to 40 s and settle for 5 s; a
        // 16 s run settles for 2 s; a landing begun by the low battery at 30 s ends them
        // there, a crash at 12 s at 12 s, and nothing counts past the scenario's end.
        assert_eq!(figures_end_s(RunEnd::Completed, 40.0), 40.0);
        assert_eq!(settle_s(40.0), 5.0);
        assert_eq!(settle_s(16.0), 2.0);
        let landed = RunEnd::Landed {
            t_s: 35.0,
            touchdown_m_s: 0.3,
            battery_land_s: Some(30.0),
        };
        assert_eq!(figures_end_s(landed, 40.0), 30.0);
        let crashed = RunEnd::Crashed {
            t_s: 12.0,
            impact_m_s: 3.0,
        };
        assert_eq!(figures_end_s(crashed, 40.0), 12.0);
        let away = RunEnd::LeftFlightVolume {
            t_s: 50.0,
            position_m: [4.0, 0.0, 0.0],
        };
        assert_eq!(figures_end_s(away, 40.0), 40.0);
    }

    #[test]
    fn hover_of_a_known_sinusoid() {
        // Given x = A sin(2π t / T) + a 20 cm excursion only during the first 5 s (the
        // settling, left out) and beyond 35 s (past the 30 s window), and z = c, then
        // RMS xy = A / √2, peak-to-peak = 2A (here 2 × 15 cm: the paper's Fig. 9 wobble),
        // RMS z = c.
        let (a, period, c) = (0.15, 4.0, 0.02);
        let s = path(
            40.0,
            |t| {
                let outside = if !(5.0..=35.0).contains(&t) { 0.2 } else { 0.0 };
                [a * (TAU * t / period).sin() + outside, 0.0, c]
            },
            |_| 0.0,
        );
        let h = hover_figures(&s, 40.0).unwrap();
        close(h.rms_xy_m, a / 2f64.sqrt(), 1e-4);
        close(h.p2p_xy_m, 2.0 * a, 1e-4);
        close(h.rms_z_m, c, 1e-12);
        // The y range counts when it is the larger one.
        let s = path(
            40.0,
            |t| [0.0, 0.3 * (TAU * t / period).cos(), 0.0],
            |_| 0.0,
        );
        close(hover_figures(&s, 40.0).unwrap().p2p_xy_m, 0.6, 1e-4);
        // No samples in the window: no figure.
        assert!(hover_figures(&s[..100], 40.0).is_none());
    }

    #[test]
    fn disturbance_of_two_pushes_with_known_recoveries() {
        // Given pushes at 10 s and 25 s, each followed by a step of the horizontal error
        // that holds for a while and then drops to zero (30 cm for 2 s after the first,
        // 20 cm along y for 3.5 s after the second), then the excursion is the larger step
        // (30 cm) and the recovery the slower one (3.5 s, to the sampling grid).
        let s = path(
            40.0,
            |t| {
                let x = if (10.0..12.0).contains(&t) { 0.3 } else { 0.0 };
                let y = if (25.0..28.5).contains(&t) { 0.2 } else { 0.0 };
                [x, y, 0.0]
            },
            |_| 0.0,
        );
        let d = disturbance_figures(&s, &[10.0, 25.0], 40.0).unwrap();
        close(d.max_m, 0.3, 1e-12);
        close(d.recovery_s.unwrap(), 3.5, DT_S + 1e-9);
        assert!(d.recovered);
        // A push after the end of the figures does not count.
        let d = disturbance_figures(&s, &[10.0, 45.0], 40.0).unwrap();
        close(d.recovery_s.unwrap(), 2.0, DT_S + 1e-9);
        // Given an exponential decay after the push, e(t) = 0.3 exp(−(t − 10)), then the
        // error is back within 5 cm after ln(0.3 / 0.05) s.
        let s = path(
            40.0,
            |t| {
                [
                    if t >= 10.0 {
                        0.3 * (-(t - 10.0)).exp()
                    } else {
                        0.0
                    },
                    0.0,
                    0.0,
                ]
            },
            |_| 0.0,
        );
        let d = disturbance_figures(&s, &[10.0], 40.0).unwrap();
        close(d.recovery_s.unwrap(), (0.3f64 / 0.05).ln(), DT_S + 1e-9);
    }

    #[test]
    fn a_push_never_recovered_from_is_not_a_recovery_time() {
        // Given a first push recovered from after 1 s and a second after which the error
        // stays at 10 cm (beyond the 5 cm threshold), then there is no recovery time and
        // `recovered` says why; an error back within 5 cm for less than the 1 s hold at
        // the end of the run does not count either.
        let s = path(
            40.0,
            |t| {
                let x = if (10.0..11.0).contains(&t) { 0.3 } else { 0.0 };
                let y = if t >= 25.0 { 0.1 } else { 0.0 };
                [x, y, 0.0]
            },
            |_| 0.0,
        );
        let d = disturbance_figures(&s, &[10.0, 25.0], 40.0).unwrap();
        assert_eq!(d.recovery_s, None);
        assert!(!d.recovered);
        close(d.max_m, 0.3, 1e-12);
        let s = path(
            40.0,
            |t| [if (10.0..39.5).contains(&t) { 0.3 } else { 0.0 }, 0.0, 0.0],
            |_| 0.0,
        );
        assert!(!disturbance_figures(&s, &[10.0], 40.0).unwrap().recovered);
        // No pushes: no figures.
        assert!(disturbance_figures(&s, &[], 40.0).is_none());
    }

    #[test]
    fn trajectory_of_a_known_offset_and_yaw_error() {
        // Given a constant 3-4 cm offset (x, z) and a yaw error of π − 0.01 against a
        // setpoint of −π + 0.01 (wrapping to 0.02 rad), then the 3-D RMS is 5 cm and the
        // yaw RMS 0.02 rad in degrees; the first 5 s (settling) do not count.
        let s: Vec<TrackSample> = path(
            40.0,
            |t| {
                if t < 5.0 {
                    [1.0, 1.0, 1.0]
                } else {
                    [0.03, 0.0, 0.04]
                }
            },
            |_| PI - 0.01,
        )
        .into_iter()
        .map(|mut s| {
            s.yaw_setpoint_rad = -PI + 0.01;
            s
        })
        .collect();
        let (rms, yaw) = trajectory_figures(&s, 40.0);
        close(rms.unwrap(), 0.05, 1e-12);
        close(yaw.unwrap(), 0.02f64.to_degrees(), 1e-9);
    }

    #[test]
    fn only_the_scenarios_figures_are_filled_in() {
        // Given a hover scenario's samples (a 15 cm sinusoid), then the hover keys are set,
        // the disturbance and trajectory keys are null and the delays pass through.
        let scenario = Scenario::builtin("hover").unwrap();
        let s = path(40.0, |t| [0.15 * (TAU * t / 4.0).sin(), 0.0, 0.0], |_| 0.0);
        let delays = Delays {
            estimated_ms: Some(90.0),
            timestamps_ms: None,
        };
        let m = flight_metrics(
            FlightScenario::Hover,
            "ekf",
            &scenario,
            &s,
            RunEnd::Completed,
            delays,
        );
        close(m.hover_p2p_xy_m.unwrap(), 0.3, 1e-4);
        assert!(m.disturbance_max_m.is_none() && m.disturbance_recovered.is_none());
        assert!(m.trajectory_rms_m.is_none() && m.yaw_rms_deg.is_none());
        assert_eq!(m.vision_delay_est_ms, Some(90.0));
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["scenario"], "hover");
        assert_eq!(json["end"]["kind"], "completed");
        assert!(json["vision_delay_timestamps_ms"].is_null());
        // The disturbance scenario's pushes (10 s along x, 25 s along y) are read from it.
        let scenario = Scenario::builtin("disturbance").unwrap();
        let s = path(
            40.0,
            |t| {
                let x = if (10.0..11.5).contains(&t) { 0.2 } else { 0.0 };
                let y = if (25.0..26.0).contains(&t) { 0.1 } else { 0.0 };
                [x, y, 0.0]
            },
            |_| 0.0,
        );
        let m = flight_metrics(
            FlightScenario::Disturbance,
            "ekf",
            &scenario,
            &s,
            RunEnd::Completed,
            Delays::default(),
        );
        close(m.disturbance_max_m.unwrap(), 0.2, 1e-12);
        close(m.disturbance_recovery_s.unwrap(), 1.5, DT_S + 1e-9);
        assert_eq!(m.disturbance_recovered, Some(true));
        assert!(m.hover_rms_xy_m.is_none());
    }
}
