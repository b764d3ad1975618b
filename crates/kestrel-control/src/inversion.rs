//! Vehicle parameters and the "inversion" block: desired accelerations in the yaw-free
//! frame 0̄ → roll, pitch and collective thrust (small-angle approximation, paper §V-A).

use crate::{ControlError, require_positive};

/// What the controllers need to know about the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Nominal collective thrust that balances the weight, N (the z I-term absorbs the
    /// difference from battery sag and payload).
    pub hover_thrust_n: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Largest commanded roll or pitch, rad.
    pub max_tilt_rad: f64,
    /// Smallest collective thrust command, N.
    pub min_thrust_n: f64,
    /// Largest collective thrust command, N.
    pub max_thrust_n: f64,
    /// Largest commanded yaw rate, rad/s.
    pub max_yaw_rate_rad_s: f64,
}

impl Default for VehicleParams {
    /// An AscTec Hummingbird-class vehicle: 0.5 kg, hover thrust m·g.
    fn default() -> Self {
        Self::for_mass(0.5)
    }
}

impl VehicleParams {
    /// Parameters for a vehicle of `mass_kg`, hover thrust `m·g`, thrust range 0.2–2 × hover,
    /// tilt limit 0.35 rad (20°), yaw-rate limit 1.5 rad/s.
    pub fn for_mass(mass_kg: f64) -> Self {
        let g = 9.81;
        Self {
            mass_kg,
            hover_thrust_n: mass_kg * g,
            gravity_m_s2: g,
            max_tilt_rad: 0.35,
            min_thrust_n: 0.2 * mass_kg * g,
            max_thrust_n: 2.0 * mass_kg * g,
            max_yaw_rate_rad_s: 1.5,
        }
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<(), ControlError> {
        require_positive("vehicle.mass_kg", self.mass_kg)?;
        require_positive("vehicle.hover_thrust_n", self.hover_thrust_n)?;
        require_positive("vehicle.gravity_m_s2", self.gravity_m_s2)?;
        require_positive("vehicle.max_tilt_rad", self.max_tilt_rad)?;
        require_positive("vehicle.max_thrust_n", self.max_thrust_n)?;
        require_positive("vehicle.max_yaw_rate_rad_s", self.max_yaw_rate_rad_s)?;
        if !(self.min_thrust_n >= 0.0 && self.min_thrust_n < self.max_thrust_n) {
            return Err(ControlError::InvalidConfig {
                field: "vehicle.min_thrust_n",
                reason: format!(
                    "expected 0 <= min_thrust_n < max_thrust_n ({}), got {}",
                    self.max_thrust_n, self.min_thrust_n
                ),
            });
        }
        Ok(())
    }
}

/// Output of the inversion, with flags telling which limit was hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inverted {
    /// Roll command, rad.
    pub roll_rad: f64,
    /// Pitch command, rad.
    pub pitch_rad: f64,
    /// Collective thrust, N.
    pub thrust_n: f64,
    /// The roll or pitch command was clipped to the tilt limit.
    pub tilt_saturated: bool,
    /// The thrust was clipped.
    pub thrust_saturated: bool,
}

/// Linear small-angle inversion of desired accelerations `a_0̄` (x forward, y right, z down,
/// m/s²) into attitude and thrust. With thrust `T` along −z_body, the model is
/// `a_x ≈ −g·θ`, `a_y ≈ g·φ`, `a_z = g − T/m`, so `θ = −a_x/g`, `φ = a_y/g` and
/// `T = T_hover·(1 − a_z/g)/(cos φ cos θ)` (the cosine term keeps the vertical component).
pub fn invert(a_level_m_s2: [f64; 3], params: &VehicleParams) -> Inverted {
    let g = params.gravity_m_s2;
    let pitch_raw = -a_level_m_s2[0] / g;
    let roll_raw = a_level_m_s2[1] / g;
    let lim = params.max_tilt_rad;
    let pitch_rad = pitch_raw.clamp(-lim, lim);
    let roll_rad = roll_raw.clamp(-lim, lim);
    let tilt_saturated = pitch_rad != pitch_raw || roll_rad != roll_raw;
    let thrust_raw =
        params.hover_thrust_n * (1.0 - a_level_m_s2[2] / g) / (roll_rad.cos() * pitch_rad.cos());
    let thrust_n = thrust_raw.clamp(params.min_thrust_n, params.max_thrust_n);
    Inverted {
        roll_rad,
        pitch_rad,
        thrust_n,
        tilt_saturated,
        thrust_saturated: thrust_n != thrust_raw,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn zero_acceleration_gives_level_hover() {
        let p = VehicleParams::default();
        let out = invert([0.0, 0.0, 0.0], &p);
        assert_relative_eq!(out.roll_rad, 0.0);
        assert_relative_eq!(out.pitch_rad, 0.0);
        assert_relative_eq!(out.thrust_n, p.hover_thrust_n, epsilon = 1e-12);
    }

    #[test]
    fn forward_acceleration_pitches_nose_down() {
        // Given a_x = +0.981 m/s² (forward), then pitch = −0.1 rad (nose down in FRD).
        let p = VehicleParams::default();
        let out = invert([0.981, -0.4905, 0.0], &p);
        assert_relative_eq!(out.pitch_rad, -0.1, epsilon = 1e-12);
        assert_relative_eq!(out.roll_rad, -0.05, epsilon = 1e-12);
        // Vertical balance: T cosφ cosθ = T_hover.
        assert_relative_eq!(
            out.thrust_n * out.roll_rad.cos() * out.pitch_rad.cos(),
            p.hover_thrust_n,
            epsilon = 1e-12
        );
    }

    #[test]
    fn tilt_and_thrust_saturate() {
        let p = VehicleParams::default();
        let out = invert([50.0, 0.0, -100.0], &p);
        assert!(out.tilt_saturated && out.thrust_saturated);
        assert_relative_eq!(out.pitch_rad, -p.max_tilt_rad);
        assert_relative_eq!(out.thrust_n, p.max_thrust_n);
    }

    #[test]
    fn bad_params_are_rejected() {
        let p = VehicleParams {
            mass_kg: -1.0,
            ..Default::default()
        };
        assert!(p.validate().is_err());
        let p = VehicleParams {
            min_thrust_n: 100.0,
            ..Default::default()
        };
        assert!(p.validate().is_err());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(5), ..Default::default() })]
        #[test]
        fn commands_respect_limits_and_invert_small_accelerations(
            ax in -20.0f64..20.0, ay in -20.0f64..20.0, az in -20.0f64..20.0,
        ) {
            let p = VehicleParams::default();
            let out = invert([ax, ay, az], &p);
            proptest::prop_assert!(out.roll_rad.abs() <= p.max_tilt_rad);
            proptest::prop_assert!(out.pitch_rad.abs() <= p.max_tilt_rad);
            proptest::prop_assert!(out.thrust_n >= p.min_thrust_n && out.thrust_n <= p.max_thrust_n);
            // Unsaturated: the forward model a_x = −g θ, a_y = g φ reproduces the request
            // exactly (the inversion is the model's exact inverse, so round-off only).
            if !out.tilt_saturated {
                proptest::prop_assert!((-p.gravity_m_s2 * out.pitch_rad - ax).abs() < 1e-9);
                proptest::prop_assert!((p.gravity_m_s2 * out.roll_rad - ay).abs() < 1e-9);
            }
        }
    }
}
