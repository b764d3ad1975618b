//! One PID axis with the paper's non-linear integral, output saturation and anti-windup.

/// Gains and limits of one axis. Output units are m/s² (a desired acceleration) for the
/// position axes and rad/s (a yaw rate) for yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain (output per unit error).
    pub kp: f64,
    /// Integral gain (output per unit error·second).
    pub ki: f64,
    /// Differential gain (output per unit error rate).
    pub kd: f64,
    /// Largest magnitude of the integral contribution `ki·∫e` (anti-windup clamp).
    pub i_limit: f64,
    /// Largest magnitude of the output (saturation).
    pub out_limit: f64,
}

/// One controller axis: `u = kp·e + ki·∫e + kd·ė`, saturated to `±out_limit`.
///
/// The integral is the paper's non-linear one: the error is **not** summed while the
/// vehicle already moves toward its setpoint (`e·ė < 0`), which reduces overshoot. It is
/// also not summed while the output is saturated in the direction the error pushes
/// (conditional-integration anti-windup), and the integral contribution is clamped to
/// `±i_limit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidAxis {
    /// The gains.
    pub gains: PidGains,
    integral: f64,
}

impl PidAxis {
    /// A fresh axis with zero integral.
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
        }
    }

    /// The integral contribution `ki·∫e` now.
    pub fn integral_term(&self) -> f64 {
        self.gains.ki * self.integral
    }

    /// Resets the integral to zero.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// One update with error `err`, error rate `err_rate` (e.g. `v_setpoint − v`) and time
    /// step `dt_s`; returns the saturated output.
    pub fn update(&mut self, err: f64, err_rate: f64, dt_s: f64) -> f64 {
        let g = self.gains;
        let pd = g.kp * err + g.kd * err_rate;
        let unsat = pd + g.ki * self.integral;
        let moving_toward = err * err_rate < 0.0;
        let saturated_same_way = unsat.abs() >= g.out_limit && unsat * err > 0.0;
        if !moving_toward && !saturated_same_way && dt_s > 0.0 && g.ki != 0.0 {
            self.integral += err * dt_s;
            let i_max = g.i_limit / g.ki.abs();
            self.integral = self.integral.clamp(-i_max, i_max);
        }
        (pd + g.ki * self.integral).clamp(-g.out_limit, g.out_limit)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    fn gains() -> PidGains {
        PidGains {
            kp: 2.0,
            ki: 0.5,
            kd: 1.0,
            i_limit: 1.0,
            out_limit: 5.0,
        }
    }

    #[test]
    fn integral_sums_when_error_not_shrinking() {
        // Given a constant error and no motion, when updated 100 × 10 ms, then ∫e = e·t exactly.
        let mut pid = PidAxis::new(gains());
        for _ in 0..100 {
            pid.update(0.5, 0.0, 0.01);
        }
        // ∫e = 0.5 m · 1 s; ki·∫e = 0.25 (below i_limit 1.0).
        assert_relative_eq!(pid.integral_term(), 0.25, epsilon = 1e-12);
    }

    #[test]
    fn integral_freezes_while_moving_toward_setpoint() {
        // Given an error of +0.5 and the vehicle moving toward the setpoint (ė = −0.2),
        // when updated, then the integral does not change (the paper's non-linear I-term).
        let mut pid = PidAxis::new(gains());
        pid.update(0.5, 0.0, 0.1); // ∫e = 0.05
        let before = pid.integral_term();
        for _ in 0..50 {
            pid.update(0.5, -0.2, 0.01);
        }
        assert_relative_eq!(pid.integral_term(), before, epsilon = 1e-15);
        // When it moves away (ė > 0), then it sums again.
        pid.update(0.5, 0.2, 0.01);
        assert!(pid.integral_term() > before);
    }

    #[test]
    fn output_saturates() {
        // Given a huge error, when updated, then the output is exactly the limit.
        let mut pid = PidAxis::new(gains());
        assert_relative_eq!(pid.update(100.0, 0.0, 0.0), 5.0);
        assert_relative_eq!(pid.update(-100.0, 0.0, 0.0), -5.0);
    }

    #[test]
    fn anti_windup_stops_integration_while_saturated() {
        // Given an error that saturates the P-term alone (kp·e = 6 > 5), when held for 10 s,
        // then the integral stays zero; when the error then drops into the linear range the
        // output is the unsaturated P-term with no stored wind-up.
        let mut pid = PidAxis::new(gains());
        for _ in 0..1000 {
            pid.update(3.0, 0.0, 0.01);
        }
        assert_relative_eq!(pid.integral_term(), 0.0);
        let u = pid.update(0.1, 0.0, 0.0);
        assert_relative_eq!(u, 0.2, epsilon = 1e-12);
    }

    #[test]
    fn integral_is_clamped() {
        // Given a small error held for a long time, when summed, then ki·∫e stops at i_limit.
        let mut pid = PidAxis::new(gains());
        for _ in 0..100_000 {
            pid.update(0.1, 0.0, 0.01);
        }
        assert_relative_eq!(pid.integral_term(), 1.0, epsilon = 1e-12);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(4), ..Default::default() })]
        #[test]
        fn output_and_integral_stay_within_limits(
            errs in proptest::collection::vec((-10.0f64..10.0, -5.0f64..5.0), 1..200),
        ) {
            // Given any error sequence, the output never exceeds out_limit and the integral
            // contribution never exceeds i_limit.
            let mut pid = PidAxis::new(gains());
            for (e, r) in errs {
                let u = pid.update(e, r, 0.01);
                proptest::prop_assert!(u.abs() <= 5.0 + 1e-12);
                proptest::prop_assert!(pid.integral_term().abs() <= 1.0 + 1e-12);
            }
        }
    }
}
