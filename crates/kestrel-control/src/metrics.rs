//! Flight metrics (pure functions): hover RMS and peak-to-peak, disturbance excursion and
//! recovery time, trajectory RMS, yaw RMS.

use crate::math::wrap_angle;

/// One logged sample of a flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackSample {
    /// Time, s.
    pub t_s: f64,
    /// True position, world, m.
    pub position_m: [f64; 3],
    /// Setpoint position, world, m.
    pub setpoint_m: [f64; 3],
    /// True yaw, rad.
    pub yaw_rad: f64,
    /// Setpoint yaw, rad.
    pub yaw_setpoint_rad: f64,
}

impl TrackSample {
    fn err(&self) -> [f64; 3] {
        [
            self.position_m[0] - self.setpoint_m[0],
            self.position_m[1] - self.setpoint_m[1],
            self.position_m[2] - self.setpoint_m[2],
        ]
    }
    fn err_xy(&self) -> f64 {
        let e = self.err();
        e[0].hypot(e[1])
    }
}

fn window(samples: &[TrackSample], from_s: f64, to_s: f64) -> impl Iterator<Item = &TrackSample> {
    samples
        .iter()
        .filter(move |s| s.t_s >= from_s && s.t_s <= to_s)
}

/// Root mean square of `values`; `None` when empty.
pub fn rms(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v * v;
        n += 1;
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// Hover figures over a window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverMetrics {
    /// RMS of the horizontal error distance, m.
    pub rms_xy_m: f64,
    /// RMS of the vertical error, m.
    pub rms_z_m: f64,
    /// Peak-to-peak horizontal error: the larger of the x and y ranges (max − min), m.
    pub p2p_xy_m: f64,
}

/// Hover metrics over `[from_s, to_s]`; `None` when the window holds no samples.
pub fn hover_metrics(samples: &[TrackSample], from_s: f64, to_s: f64) -> Option<HoverMetrics> {
    let rms_xy_m = rms(window(samples, from_s, to_s).map(TrackSample::err_xy))?;
    let rms_z_m = rms(window(samples, from_s, to_s).map(|s| s.err()[2]))?;
    let range = |axis: usize| {
        let (lo, hi) = window(samples, from_s, to_s).fold(
            (f64::INFINITY, f64::NEG_INFINITY),
            |(lo, hi), s| {
                let e = s.err()[axis];
                (lo.min(e), hi.max(e))
            },
        );
        hi - lo
    };
    Some(HoverMetrics {
        rms_xy_m,
        rms_z_m,
        p2p_xy_m: range(0).max(range(1)),
    })
}

/// Disturbance figures for one push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceMetrics {
    /// Largest horizontal error from the push until the end of the window, m.
    pub max_m: f64,
    /// Time from the push until the horizontal error, after its peak, is back within the
    /// threshold and stays there for the hold time, s; `None` if that never happens in
    /// the window.
    pub recovery_s: Option<f64>,
}

/// Disturbance metrics for a push at `push_s`, looking until `to_s`: largest horizontal
/// excursion, and the recovery time to within `threshold_m` (the issue uses 5 cm) held for
/// `hold_s` (so that a later hover wobble crossing the threshold is not counted as the
/// push's recovery, and a momentary dip inside it does not count as recovered).
pub fn disturbance_metrics(
    samples: &[TrackSample],
    push_s: f64,
    to_s: f64,
    threshold_m: f64,
    hold_s: f64,
) -> Option<DisturbanceMetrics> {
    let win: Vec<&TrackSample> = window(samples, push_s, to_s).collect();
    let (i_peak, max_m) = win
        .iter()
        .enumerate()
        .map(|(i, s)| (i, s.err_xy()))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let mut run_start: Option<f64> = None;
    let mut recovery_s = None;
    for s in &win[i_peak..] {
        if s.err_xy() <= threshold_m {
            let t0 = *run_start.get_or_insert(s.t_s);
            if s.t_s - t0 >= hold_s {
                recovery_s = Some(t0 - push_s);
                break;
            }
        } else {
            run_start = None;
        }
    }
    Some(DisturbanceMetrics { max_m, recovery_s })
}

/// RMS of the 3-D position error over `[from_s, to_s]`, m.
pub fn tracking_rms_m(samples: &[TrackSample], from_s: f64, to_s: f64) -> Option<f64> {
    rms(window(samples, from_s, to_s).map(|s| {
        let e = s.err();
        (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
    }))
}

/// RMS of the (wrapped) yaw error over `[from_s, to_s]`, degrees.
pub fn yaw_rms_deg(samples: &[TrackSample], from_s: f64, to_s: f64) -> Option<f64> {
    rms(window(samples, from_s, to_s)
        .map(|s| wrap_angle(s.yaw_rad - s.yaw_setpoint_rad).to_degrees()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    fn sample(t: f64, x: f64, y: f64, z: f64, yaw: f64) -> TrackSample {
        TrackSample {
            t_s: t,
            position_m: [x, y, z],
            setpoint_m: [0.0; 3],
            yaw_rad: yaw,
            yaw_setpoint_rad: 0.0,
        }
    }

    #[test]
    fn hover_of_a_sinusoid() {
        // Given x = A sin(2π t) sampled densely over whole periods, then RMS = A/√2,
        // peak-to-peak = 2A, and a constant z offset c gives rms_z = c.
        let a = 0.15;
        let s: Vec<_> = (0..10_000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                sample(t, a * (std::f64::consts::TAU * t).sin(), 0.0, 0.02, 0.0)
            })
            .collect();
        let h = hover_metrics(&s, 0.0, 10.0).unwrap();
        assert_relative_eq!(h.rms_xy_m, a / 2f64.sqrt(), epsilon = 1e-4);
        assert_relative_eq!(h.p2p_xy_m, 2.0 * a, epsilon = 1e-4);
        assert_relative_eq!(h.rms_z_m, 0.02, epsilon = 1e-12);
        assert!(hover_metrics(&s, 20.0, 30.0).is_none());
    }

    #[test]
    fn disturbance_of_a_decaying_excursion() {
        // Given e(t) = 0.3·exp(−(t − 1)) after a push at t = 1, then the maximum is 0.3 and
        // it is back within 5 cm at ln(0.3/0.05) = 1.79 s after the push (to the 1 ms grid).
        let mut s: Vec<_> = (0..10_000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let e = if t < 1.0 {
                    0.0
                } else {
                    0.3 * (-(t - 1.0)).exp()
                };
                sample(t, 0.0, e, 0.0, 0.0)
            })
            .collect();
        let d = disturbance_metrics(&s, 1.0, 10.0, 0.05, 1.0).unwrap();
        assert_relative_eq!(d.max_m, 0.3, epsilon = 1e-9);
        assert_relative_eq!(d.recovery_s.unwrap(), (0.3f64 / 0.05).ln(), epsilon = 2e-3);
        // Not settled for the hold time inside the window → None.
        let d = disturbance_metrics(&s, 1.0, 3.5, 0.05, 1.0).unwrap();
        assert!(d.recovery_s.is_none());
        // A later wobble crossing the threshold (at t = 8 s) does not move the recovery.
        s[8000].position_m[1] = 0.08;
        let d = disturbance_metrics(&s, 1.0, 10.0, 0.05, 1.0).unwrap();
        assert_relative_eq!(d.recovery_s.unwrap(), (0.3f64 / 0.05).ln(), epsilon = 2e-3);
        // A dip inside the threshold shorter than the hold time does not count.
        for smp in &mut s[2000..2200] {
            smp.position_m[1] = 0.0; // 1.0–1.2 s after the push: inside for 0.2 s only
        }
        let d = disturbance_metrics(&s, 1.0, 10.0, 0.05, 1.0).unwrap();
        assert_relative_eq!(d.recovery_s.unwrap(), (0.3f64 / 0.05).ln(), epsilon = 2e-3);
    }

    #[test]
    fn tracking_and_yaw_rms() {
        // Given a 3-4-5 error (3 cm, 4 cm), then the 3-D RMS is 5 cm; given yaw π − 0.01
        // against a setpoint −π + 0.01, then the error wraps to 0.02 rad, not 2π − 0.02.
        let pi = std::f64::consts::PI;
        let s = vec![TrackSample {
            yaw_setpoint_rad: -pi + 0.01,
            ..sample(0.0, 0.03, 0.0, 0.04, pi - 0.01)
        }];
        assert_relative_eq!(tracking_rms_m(&s, 0.0, 1.0).unwrap(), 0.05, epsilon = 1e-12);
        assert_relative_eq!(
            yaw_rms_deg(&s, 0.0, 1.0).unwrap(),
            0.02f64.to_degrees(),
            epsilon = 1e-9
        );
    }
}
