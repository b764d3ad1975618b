//! Delays and links (paper Table I).
//!
//! Table I measures, from a change of the vehicle to the image delivered by the driver,
//! a camera delay of 86.9 ± 20.6 ms (max 121) at 15 FPS, and says this *includes* the
//! wait for the next frame (33 ms on average, 66 ms at most). The simulator captures
//! frames at discrete times, so that wait arises by itself; what remains to model is
//! capture → delivery. A uniform wait on [0, 66 ms] has mean 33 ms and std 19.1 ms, so
//! the remainder has mean 86.9 − 33 = 53.9 ms and std √(20.6² − 19.1²) ≈ 7.8 ms (and
//! the max 121 = 66 + 55). Default capture → delivery: N(53.9, 7.8) ms clamped to
//! [35, 75] ms ([`DelayModel::paper_camera`]). Set `mean_ms = 86.9, std_ms = 20.6,
//! max_ms = 121` to apply Table I literally on top of the frame wait.
//!
//! Ground → vehicle: half the 55.1 ± 18.8 ms round trip (max 96): N(27.55, 9.4) ms
//! clamped to [5, 48] ms ([`DelayModel::paper_link`]), optional packet loss.
//! Ground-station processing (Table I: load + recognition + reconstruction ≈ 1.3 ms
//! mean): N(1.5, 0.5) ms clamped [0.5, 5] ([`DelayModel::paper_processing`]).
//!
//! Deliveries are FIFO: a sample never overtakes the one before it (a driver and a
//! serial link deliver in order), so a drawn delay is raised to the previous delivery
//! time if needed.

use kestrel_types::TimeNs;
use kestrel_types::rng::Rng;
use serde::{Deserialize, Serialize};

/// A clamped normal delay distribution, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DelayModel {
    /// Mean, ms.
    pub mean_ms: f64,
    /// Standard deviation, ms.
    pub std_ms: f64,
    /// Smallest delay, ms.
    pub min_ms: f64,
    /// Largest delay, ms.
    pub max_ms: f64,
}

impl DelayModel {
    /// A fixed delay.
    pub fn constant(ms: f64) -> Self {
        DelayModel {
            mean_ms: ms,
            std_ms: 0.0,
            min_ms: ms,
            max_ms: ms,
        }
    }
    /// Camera capture → delivery, derived from Table I (module docs).
    pub fn paper_camera() -> Self {
        DelayModel {
            mean_ms: 53.9,
            std_ms: 7.8,
            min_ms: 35.0,
            max_ms: 75.0,
        }
    }
    /// Ground station → vehicle, half the Table I round trip.
    pub fn paper_link() -> Self {
        DelayModel {
            mean_ms: 27.55,
            std_ms: 9.4,
            min_ms: 5.0,
            max_ms: 48.0,
        }
    }
    /// Ground-station processing time.
    pub fn paper_processing() -> Self {
        DelayModel {
            mean_ms: 1.5,
            std_ms: 0.5,
            min_ms: 0.5,
            max_ms: 5.0,
        }
    }
    /// Draws one delay, nanoseconds.
    pub fn sample_ns(&self, rng: &mut Rng) -> TimeNs {
        let d = if self.std_ms > 0.0 {
            rng.gauss(self.mean_ms, self.std_ms)
        } else {
            self.mean_ms
        };
        let d = d.clamp(self.min_ms, self.max_ms).max(0.0);
        (d * 1e6).round() as TimeNs
    }
    /// Checks the fields; returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let all_finite = [self.mean_ms, self.std_ms, self.min_ms, self.max_ms]
            .iter()
            .all(|x| x.is_finite());
        if !all_finite || self.std_ms < 0.0 || self.min_ms < 0.0 || self.min_ms > self.max_ms {
            return Err(format!(
                "expected finite values with std_ms ≥ 0 and 0 ≤ min_ms ≤ max_ms, got {self:?}"
            ));
        }
        Ok(())
    }
}

/// A FIFO delay line: items go in at a send time and come out at send + delay, never
/// before an earlier item; optionally some are lost.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    delay: DelayModel,
    loss_probability: f64,
    rng: Rng,
    last_delivery_ns: TimeNs,
    queue: std::collections::VecDeque<(TimeNs, T)>,
}

impl<T> DelayLine<T> {
    /// A line with the delay distribution and loss probability, drawing from `rng`.
    pub fn new(delay: DelayModel, loss_probability: f64, rng: Rng) -> Self {
        DelayLine {
            delay,
            loss_probability,
            rng,
            last_delivery_ns: 0,
            queue: Default::default(),
        }
    }

    /// Sends `item` at `t_ns`. Returns its delivery time, or `None` when it was lost.
    pub fn send(&mut self, t_ns: TimeNs, item: T) -> Option<TimeNs> {
        let d = self.delay.sample_ns(&mut self.rng);
        let lost = self.loss_probability > 0.0 && self.rng.uniform() < self.loss_probability;
        if lost {
            return None;
        }
        let at = (t_ns + d).max(self.last_delivery_ns);
        self.last_delivery_ns = at;
        self.queue.push_back((at, item));
        Some(at)
    }

    /// Takes the next item delivered at or before `now_ns`, with its delivery time.
    pub fn receive(&mut self, now_ns: TimeNs) -> Option<(TimeNs, T)> {
        if self.queue.front().is_some_and(|(at, _)| *at <= now_ns) {
            self.queue.pop_front()
        } else {
            None
        }
    }

    /// Number of items in flight.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn fifo_and_bounds() {
        let mut line = DelayLine::new(DelayModel::paper_link(), 0.0, Rng::new(3));
        let mut last = 0;
        for k in 0..2000u64 {
            let t = k * 10_000_000;
            let at = line.send(t, k).unwrap();
            assert!(at >= last && at >= t + 5_000_000 && at <= t.max(last) + 48_000_000);
            last = at;
        }
        let mut prev = None;
        while let Some((_, k)) = line.receive(u64::MAX) {
            if let Some(p) = prev {
                assert_eq!(k, p + 1);
            }
            prev = Some(k);
        }
        assert_eq!(prev, Some(1999));
    }

    #[test]
    fn loss_rate_matches() {
        // 10 000 trials at p = 0.2: binomial std = √(n p (1−p)) = 40 → ±5σ = ±200.
        let mut line = DelayLine::new(DelayModel::constant(1.0), 0.2, Rng::new(4));
        let lost = (0..10_000u64)
            .filter(|k| line.send(*k, ()).is_none())
            .count();
        assert!((lost as i64 - 2000).abs() < 200, "{lost}");
    }

    #[test]
    fn camera_plus_frame_wait_reproduces_table_one() {
        // Total delay = uniform wait on [0, 66.7 ms] (15 FPS) + capture→delivery.
        // Table I: mean 86.9 ms, std 20.6 ms. With n = 20 000, the standard error of the
        // mean is 20.6/√n ≈ 0.15 ms, of the std ≈ 0.1 ms; the clamping of the normal part
        // at ±2.4σ moves its std by < 0.5 ms. Tolerances: 1.5 ms on both.
        let m = DelayModel::paper_camera();
        let mut rng = Rng::new(5);
        let n = 20_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| rng.range(0.0, 1000.0 / 15.0) + m.sample_ns(&mut rng) as f64 * 1e-6)
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!((mean - 87.2).abs() < 1.5, "mean {mean}");
        assert!((std - 20.6).abs() < 1.5, "std {std}");
    }
}
