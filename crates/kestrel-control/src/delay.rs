//! Vision-delay estimation from the data: which time shift makes the vision motion agree
//! with the IMU motion?
//!
//! For three vision positions `L` frames apart (L = 1, 2, 4; the last received at `r₂`,
//! captured at the camera's regular period `h`, estimated from the receipt intervals), the
//! change of mean velocity `(p₂ − 2p₁ + p₀)/(L·h)` is compared with the same quantity
//! computed from IMU-integrated positions at the shifted times `r₂ − d − (2−i)·L·h`, for
//! each candidate
//! delay `d` on a grid. The unknown initial velocity cancels in this second difference, and
//! a constant accelerometer bias adds the same offset for every `d`. The candidate with the
//! smallest exponentially-weighted squared residual (refined by a parabola through its
//! neighbours) is the estimate of the mean capture-to-receipt delay. It needs motion
//! (accelerations well above the vision noise / frame interval²) to be sharp.

use kestrel_types::TimeNs;
use nalgebra::Vector3;
use std::collections::VecDeque;

/// Frame spacings (in frames) of the second differences: short lags resolve fast motion,
/// long lags give the slow hover wobble a usable signal-to-noise ratio.
const LAGS: [usize; 3] = [1, 2, 4];

/// Estimates the vision capture-to-receipt delay by matching vision and IMU motion.
#[derive(Debug, Clone)]
pub struct DelayEstimator {
    step_ns: TimeNs,
    sse: Vec<f64>,
    forget: f64,
    samples: u64,
    /// (t_ns, integrated position, integrated velocity) history.
    imu: VecDeque<(TimeNs, Vector3<f64>)>,
    v_m_s: Vector3<f64>,
    p_m: Vector3<f64>,
    last_t_ns: Option<TimeNs>,
    history_ns: TimeNs,
    frames: VecDeque<(TimeNs, Vector3<f64>)>,
    period_s: Option<f64>,
}

impl DelayEstimator {
    /// Candidates `0, step, …, max` (ms), forgetting factor per vision frame.
    pub fn new(max_delay_ms: u32, step_ms: u32, forget: f64) -> Self {
        let step_ms = step_ms.max(1);
        let n = (max_delay_ms / step_ms) as usize + 1;
        Self {
            step_ns: TimeNs::from(step_ms) * 1_000_000,
            sse: vec![0.0; n],
            forget: forget.clamp(0.0, 1.0),
            samples: 0,
            imu: VecDeque::new(),
            v_m_s: Vector3::zeros(),
            p_m: Vector3::zeros(),
            last_t_ns: None,
            // candidates + 2·4 frame intervals of up to 0.15 s each
            history_ns: TimeNs::from(max_delay_ms) * 1_000_000 + 1_200_000_000,
            frames: VecDeque::new(),
            period_s: None,
        }
    }

    /// Number of vision triples that have contributed.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Feeds one IMU tick: world-frame acceleration (gravity removed) at `t_ns`.
    pub fn push_imu(&mut self, t_ns: TimeNs, accel_world_m_s2: &Vector3<f64>) {
        let dt = self
            .last_t_ns
            .map_or(0.0, |t0| (t_ns.saturating_sub(t0) as f64 * 1e-9).min(0.02));
        self.last_t_ns = Some(t_ns);
        // Plain integration: a leak would shift the phase of the integrated motion and so
        // bias the delay (a τ = 5 s leak at 4 rad/s shifts by ≈ 12 ms). The unknown initial
        // velocity and a constant bias drop out of the second differences; f64 keeps mm
        // resolution for hours of drift.
        self.p_m += self.v_m_s * dt + 0.5 * accel_world_m_s2 * dt * dt;
        self.v_m_s += accel_world_m_s2 * dt;
        self.imu.push_back((t_ns, self.p_m));
        while let Some(&(t0, _)) = self.imu.front() {
            if t_ns.saturating_sub(t0) > self.history_ns {
                self.imu.pop_front();
            } else {
                break;
            }
        }
    }

    fn imu_position_at(&self, t_ns: TimeNs) -> Option<Vector3<f64>> {
        let i = self.imu.partition_point(|&(t, _)| t <= t_ns);
        if i == 0 {
            return None;
        }
        if i >= self.imu.len() {
            // Just past the newest tick (a message handled before this tick's IMU sample):
            // hold the newest value for up to 20 ms.
            let &(t_last, p_last) = self.imu.back()?;
            return (t_ns - t_last <= 20_000_000).then_some(p_last);
        }
        let (t0, p0) = self.imu[i - 1];
        let (t1, p1) = self.imu[i];
        let w = (t_ns - t0) as f64 / ((t1 - t0).max(1)) as f64;
        Some(p0 + (p1 - p0) * w)
    }

    /// Feeds a valid vision position received at `t_receipt_ns`. Call [`Self::break_sequence`]
    /// when a frame is missing, so triples never span a gap.
    pub fn push_vision(&mut self, t_receipt_ns: TimeNs, position_m: Vector3<f64>) {
        if let Some(&(t_last, _)) = self.frames.back()
            && t_receipt_ns <= t_last
        {
            return;
        }
        self.frames.push_back((t_receipt_ns, position_m));
        if self.frames.len() > 2 * LAGS[LAGS.len() - 1] + 1 {
            self.frames.pop_front();
        }
        let n = self.frames.len();
        if n >= 2 {
            // Receipt intervals carry the delay jitter; the frames were captured at the
            // camera's regular period, estimated as the running mean of receipt intervals.
            let dr_s = (self.frames[n - 1].0 - self.frames[n - 2].0) as f64 * 1e-9;
            if dr_s < 0.25 {
                self.period_s = Some(self.period_s.map_or(dr_s, |p| p + 0.02 * (dr_s - p)));
            }
        }
        let Some(h) = self.period_s else { return };
        let (r2, p2) = self.frames[n - 1];
        let mut residuals = vec![0.0; self.sse.len()];
        let mut used = false;
        for lag in LAGS {
            if n < 2 * lag + 1 {
                continue;
            }
            let (r0, p0) = self.frames[n - 1 - 2 * lag];
            let p1 = self.frames[n - 1 - lag].1;
            if (r2 - r0) as f64 * 1e-9 > (2 * lag) as f64 * h + 0.5 * h {
                continue; // a frame is missing in between
            }
            let hl = lag as f64 * h;
            let hl_ns = (hl * 1e9) as TimeNs;
            let s_vis = (p2 - 2.0 * p1 + p0) / hl;
            let mut row = Vec::with_capacity(self.sse.len());
            for k in 0..self.sse.len() {
                let d = self.step_ns * k as TimeNs;
                let q = |off: TimeNs| {
                    r2.checked_sub(d + off)
                        .and_then(|t| self.imu_position_at(t))
                };
                let (Some(q0), Some(q1), Some(q2)) = (q(2 * hl_ns), q(hl_ns), q(0)) else {
                    break;
                };
                row.push((s_vis - (q2 - 2.0 * q1 + q0) / hl).norm_squared());
            }
            if row.len() == self.sse.len() {
                for (acc, r) in residuals.iter_mut().zip(row) {
                    *acc += r;
                }
                used = true;
            }
        }
        if !used {
            return;
        }
        for (acc, r) in self.sse.iter_mut().zip(residuals) {
            *acc = self.forget * *acc + r;
        }
        self.samples += 1;
    }

    /// Forgets the last frames (a frame was missing).
    pub fn break_sequence(&mut self) {
        self.frames.clear();
    }

    /// The delay estimate, s, once at least `min_samples` triples contributed.
    pub fn estimate_s(&self, min_samples: u64) -> Option<f64> {
        if self.samples < min_samples.max(1) {
            return None;
        }
        let (k, _) = self
            .sse
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        let step_s = self.step_ns as f64 * 1e-9;
        let mut d = k as f64 * step_s;
        if k > 0 && k + 1 < self.sse.len() {
            let (a, b, c) = (self.sse[k - 1], self.sse[k], self.sse[k + 1]);
            let denom = a - 2.0 * b + c;
            if denom > 0.0 {
                d += 0.5 * (a - c) / denom * step_s;
            }
        }
        Some(d)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use kestrel_types::rng::Rng;

    #[test]
    fn recovers_a_known_delay_from_sinusoidal_motion() {
        // Given a vehicle swinging x = A sin(ωt) (A = 0.2 m, ω = 4 rad/s) seen by vision at
        // 15 Hz with σ = 1 mm noise and a delivery delay of 110 ± 20 ms (uniform jitter),
        // when the IMU reports the exact acceleration, then the estimate is the mean delay.
        // Tolerance: the 5 ms grid is refined by a parabola; jitter averages out over 600
        // frames (σ_mean ≈ 12 ms/√600 ≈ 0.5 ms), so ±5 ms (one grid step) is generous.
        let mut est = DelayEstimator::new(300, 5, 0.999);
        let mut rng = Rng::new(7);
        let (a, w) = (0.2, 4.0);
        let frame_ns: TimeNs = 66_666_667;
        let mut next_frame = 0;
        let mut pending: VecDeque<(TimeNs, Vector3<f64>)> = VecDeque::new();
        for k in 0..40_000u64 {
            let t_ns = k * 1_000_000;
            let t = t_ns as f64 * 1e-9;
            est.push_imu(t_ns, &Vector3::new(-a * w * w * (w * t).sin(), 0.0, 0.0));
            if t_ns >= next_frame {
                let p = Vector3::new(a * (w * t).sin() + rng.gauss(0.0, 0.001), 0.0, 0.0);
                let delay = ((110.0 + rng.range(-20.0, 20.0)) * 1e6) as TimeNs;
                pending.push_back((t_ns + delay, p));
                next_frame += frame_ns;
            }
            while let Some(&(tr, p)) = pending.front() {
                if tr <= t_ns {
                    est.push_vision(tr, p);
                    pending.pop_front();
                } else {
                    break;
                }
            }
        }
        let d = est.estimate_s(100).unwrap();
        assert!((d - 0.110).abs() < 0.005, "estimated {d}");
    }

    #[test]
    fn no_estimate_without_samples() {
        let est = DelayEstimator::new(300, 5, 0.99);
        assert!(est.estimate_s(1).is_none());
    }
}
