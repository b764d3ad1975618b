//! Vision-only control (paper §V-A): the differential terms from vision-derived velocity.

use crate::controller::{ControlShell, Gains, PositionController, TickEstimate};
use crate::failsafe::{FailsafeConfig, FlightMode};
use crate::inversion::VehicleParams;
use crate::math::{level_accel, yaw_of};
use crate::{ControlError, require_positive};
use kestrel_types::{
    AttitudeCommand, FlightController, LinkMessage, NavEstimate, OnboardInput, TimeNs,
};
use nalgebra::Vector3;

/// Settings of the vision-only controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionOnlyConfig {
    /// Vehicle parameters (mass, hover thrust, limits).
    pub vehicle: VehicleParams,
    /// Controller gains.
    pub gains: Gains,
    /// Failsafe settings.
    pub failsafe: FailsafeConfig,
    /// Time constant of the first-order filter on the finite-difference velocity, s.
    pub velocity_filter_tau_s: f64,
}

impl Default for VisionOnlyConfig {
    /// The paper's gains.
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            gains: Gains::paper(),
            failsafe: FailsafeConfig::default(),
            velocity_filter_tau_s: 0.1,
        }
    }
}

/// Finite-difference velocity from successive vision positions (by capture time), with a
/// first-order low-pass filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisionVelocity {
    tau_s: f64,
    last: Option<(TimeNs, Vector3<f64>)>,
    /// The filtered velocity, m/s.
    pub velocity_m_s: Vector3<f64>,
}

impl VisionVelocity {
    /// A filter with time constant `tau_s`.
    pub fn new(tau_s: f64) -> Self {
        Self {
            tau_s,
            last: None,
            velocity_m_s: Vector3::zeros(),
        }
    }

    /// Feeds a position captured at `t_capture_ns`; returns the filtered velocity.
    /// Out-of-order or duplicate captures are ignored; after a gap over 0.5 s the filter restarts.
    pub fn push(&mut self, t_capture_ns: TimeNs, position_m: Vector3<f64>) -> Vector3<f64> {
        match self.last {
            Some((t0, p0)) if t_capture_ns > t0 => {
                let dt = (t_capture_ns - t0) as f64 * 1e-9;
                if dt > 0.5 {
                    self.velocity_m_s = Vector3::zeros();
                } else {
                    let v_raw = (position_m - p0) / dt;
                    let alpha = dt / (self.tau_s + dt);
                    self.velocity_m_s += alpha * (v_raw - self.velocity_m_s);
                }
                self.last = Some((t_capture_ns, position_m));
            }
            Some(_) => {}
            None => self.last = Some((t_capture_ns, position_m)),
        }
        self.velocity_m_s
    }
}

/// The paper's §V-A controller: PID x/y/z and PI yaw on the latest (delayed) vision pose,
/// velocity from filtered finite differences; runs at 1 kHz on held vision data.
#[derive(Debug, Clone)]
pub struct VisionOnlyController {
    shell: ControlShell,
    vel: VisionVelocity,
    pose: Option<(TimeNs, Vector3<f64>, f64)>,
    last_delay_ns: Option<TimeNs>,
    delay_sum_s: f64,
    delay_count: u64,
}

impl VisionOnlyController {
    /// A controller with the given configuration.
    pub fn new(config: VisionOnlyConfig) -> Result<Self, ControlError> {
        require_positive("velocity_filter_tau_s", config.velocity_filter_tau_s)?;
        Ok(Self {
            shell: ControlShell::new(config.vehicle, config.gains, config.failsafe)?,
            vel: VisionVelocity::new(config.velocity_filter_tau_s),
            pose: None,
            last_delay_ns: None,
            delay_sum_s: 0.0,
            delay_count: 0,
        })
    }

    /// Mean capture-to-receipt delay from the message timestamps, s.
    pub fn mean_timestamp_delay_s(&self) -> Option<f64> {
        (self.delay_count > 0).then(|| self.delay_sum_s / self.delay_count as f64)
    }

    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.shell.mode()
    }

    /// The position controller (for inspection).
    pub fn position_controller(&self) -> &PositionController {
        self.shell.position_controller()
    }
}

impl FlightController for VisionOnlyController {
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        self.shell.on_link(now_ns, msg);
        if let Some(iso) = &msg.world_from_body {
            let p = iso.translation.vector;
            let yaw = yaw_of(iso.rotation.to_rotation_matrix().matrix());
            self.vel.push(msg.t_capture_ns, p);
            self.pose = Some((msg.t_capture_ns, p, yaw));
            let d = now_ns.saturating_sub(msg.t_capture_ns);
            self.last_delay_ns = Some(d);
            self.delay_sum_s += d as f64 * 1e-9;
            self.delay_count += 1;
        }
    }

    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let dt = self.shell.begin_tick(input.imu.t_ns);
        let a = level_accel(
            &input.imu.accel_m_s2,
            input.attitude.roll_rad,
            input.attitude.pitch_rad,
            self.shell.params().gravity_m_s2,
        );
        let est = TickEstimate {
            nav: self.estimate(),
            vertical_velocity_m_s: Some(self.vel.velocity_m_s.z),
            level_accel_z_m_s2: a.z,
        };
        self.shell.command(input, dt, &est)
    }

    fn estimate(&self) -> Option<NavEstimate> {
        let (t, p, yaw) = self.pose?;
        Some(NavEstimate {
            t_ns: t,
            position_m: p,
            velocity_m_s: self.vel.velocity_m_s,
            yaw_rad: yaw,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn finite_difference_velocity_converges_to_constant_speed() {
        // Given positions moving at 0.5 m/s sampled at 15 Hz, when filtered (τ = 0.1 s), then
        // the velocity converges geometrically to 0.5 m/s: after 30 frames the residual is
        // 0.5·(1 − α)^29 with α = 0.0667/0.1667 = 0.4 → ≈ 2e-7 m/s.
        let mut f = VisionVelocity::new(0.1);
        let dt_ns: TimeNs = 66_666_667;
        let mut v = Vector3::zeros();
        for k in 0..30u64 {
            let t = k * dt_ns;
            v = f.push(t, Vector3::new(0.5 * t as f64 * 1e-9, 0.0, 0.0));
        }
        assert_relative_eq!(v.x, 0.5, epsilon = 1e-5);
    }
}
