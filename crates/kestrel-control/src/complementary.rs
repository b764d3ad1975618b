//! The paper's §V-B: a 1 kHz complementary filter fusing IMU accelerations with vision
//! position and velocity, and control in the yaw-free frame 0̄.

use crate::controller::{ControlShell, Gains, PositionController, TickEstimate};
use crate::failsafe::{FailsafeConfig, FlightMode};
use crate::inversion::VehicleParams;
use crate::math::{level_accel, rot_z, wrap_angle, yaw_of};
use crate::vision_only::VisionVelocity;
use crate::{ControlError, require_non_negative, require_positive};
use kestrel_types::{
    AttitudeCommand, FlightController, LinkMessage, NavEstimate, OnboardInput, TimeNs,
};
use nalgebra::Vector3;
use std::collections::VecDeque;

const CO_KP: f64 = 3.0;
const CO_KV: f64 = 2.0;
const CO_KB: f64 = 2.0;

/// Settings of the complementary-filter controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplementaryConfig {
    /// Vehicle parameters.
    pub vehicle: VehicleParams,
    /// Controller gains.
    pub gains: Gains,
    /// Failsafe settings.
    pub failsafe: FailsafeConfig,
    /// Crossover of the position correction toward vision, rad/s (per-frame gain
    /// `1 − exp(−ω·Δt)`).
    pub position_crossover_rad_s: f64,
    /// Crossover of the velocity correction toward the vision-derived velocity, rad/s.
    pub velocity_crossover_rad_s: f64,
    /// Crossover of the yaw-offset correction (vision yaw vs. IMU integrated yaw), rad/s.
    pub yaw_crossover_rad_s: f64,
    /// Time constant of the vision finite-difference velocity filter, s.
    pub velocity_filter_tau_s: f64,
    /// Gain of the slow acceleration-offset integrator driven by the velocity residual,
    /// 1/s² (0 = the plain two-input complementary filter).
    pub accel_offset_gain_per_s2: f64,
    /// Compare each vision pose with the filter's own estimate at the pose's capture time
    /// (a 1 kHz history; corrections then shift the whole history) instead of with the
    /// current estimate. Off = the paper's literal filter, which corrects the current
    /// estimate toward a 70–170 ms old measurement.
    pub compensate_delay: bool,
}

impl Default for ComplementaryConfig {
    /// The paper's structure and gains, with the vision comparison made at the capture
    /// time (`compensate_delay`; on the simulator this halves the hover error of the
    /// literal structure) and a slow acceleration-offset integrator.
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            gains: Gains::paper(),
            failsafe: FailsafeConfig::default(),
            position_crossover_rad_s: CO_KP,
            velocity_crossover_rad_s: CO_KV,
            yaw_crossover_rad_s: 1.0,
            velocity_filter_tau_s: 0.1,
            accel_offset_gain_per_s2: CO_KB,
            compensate_delay: true,
        }
    }
}

/// The complementary-filter controller. The filter state lives in the world frame; the
/// world heading is the IMU's integrated yaw plus an offset learned from vision
/// (`R_0̄0` built from vision yaw vs. IMU yaw), so the 1 kHz loop never waits for vision.
#[derive(Debug, Clone)]
pub struct ComplementaryController {
    cfg: ComplementaryConfig,
    shell: ControlShell,
    vel: VisionVelocity,
    p_m: Vector3<f64>,
    v_m_s: Vector3<f64>,
    yaw_offset_rad: f64,
    accel_offset_m_s2: Vector3<f64>,
    imu_yaw_rad: f64,
    initialised: bool,
    history: VecDeque<(TimeNs, Vector3<f64>, Vector3<f64>)>,
    delay: crate::delay::DelayEstimator,
    last_vision_ns: Option<TimeNs>,
}

impl ComplementaryController {
    /// A controller with the given configuration.
    pub fn new(cfg: ComplementaryConfig) -> Result<Self, ControlError> {
        require_non_negative("position_crossover_rad_s", cfg.position_crossover_rad_s)?;
        require_non_negative("velocity_crossover_rad_s", cfg.velocity_crossover_rad_s)?;
        require_non_negative("yaw_crossover_rad_s", cfg.yaw_crossover_rad_s)?;
        require_positive("velocity_filter_tau_s", cfg.velocity_filter_tau_s)?;
        Ok(Self {
            cfg,
            shell: ControlShell::new(cfg.vehicle, cfg.gains, cfg.failsafe)?,
            vel: VisionVelocity::new(cfg.velocity_filter_tau_s),
            p_m: Vector3::zeros(),
            v_m_s: Vector3::zeros(),
            yaw_offset_rad: 0.0,
            accel_offset_m_s2: Vector3::zeros(),
            imu_yaw_rad: 0.0,
            initialised: false,
            history: VecDeque::new(),
            delay: crate::delay::DelayEstimator::new(300, 5, 0.998),
            last_vision_ns: None,
        })
    }

    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.shell.mode()
    }

    /// The vision delay estimated from vision vs. IMU motion (reported, not used), s.
    pub fn estimated_delay_s(&self) -> Option<f64> {
        self.delay.estimate_s(30)
    }

    /// The position controller (for inspection).
    pub fn position_controller(&self) -> &PositionController {
        self.shell.position_controller()
    }
}

impl FlightController for ComplementaryController {
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        self.shell.on_link(now_ns, msg);
        let Some(iso) = &msg.world_from_body else {
            self.delay.break_sequence();
            return;
        };
        let p_vis = iso.translation.vector;
        let yaw_vis = yaw_of(iso.rotation.to_rotation_matrix().matrix());
        let v_vis = self.vel.push(msg.t_capture_ns, p_vis);
        self.delay.push_vision(now_ns, p_vis);
        let dt_v = self
            .last_vision_ns
            .map_or(0.0, |t0| msg.t_capture_ns.saturating_sub(t0) as f64 * 1e-9);
        self.last_vision_ns = Some(msg.t_capture_ns);
        if !self.initialised || dt_v > 1.0 {
            self.p_m = p_vis;
            self.v_m_s = Vector3::zeros();
            self.yaw_offset_rad = wrap_angle(yaw_vis - self.imu_yaw_rad);
            self.initialised = true;
            return;
        }
        let gain = |w: f64| 1.0 - (-w * dt_v).exp();
        let (p_ref, v_ref) = if self.cfg.compensate_delay {
            // The finite-difference velocity describes the middle of the frame interval,
            // lagged further by its filter.
            let lag_ns = ((0.5 * dt_v + self.cfg.velocity_filter_tau_s) * 1e9) as TimeNs;
            let at = |t: TimeNs| {
                let i = self.history.partition_point(|h| h.0 <= t);
                self.history.get(i.saturating_sub(1)).copied()
            };
            match (
                at(msg.t_capture_ns),
                at(msg.t_capture_ns.saturating_sub(lag_ns)),
            ) {
                (Some(hp), Some(hv)) => (hp.1, hv.2),
                _ => (self.p_m, self.v_m_s),
            }
        } else {
            (self.p_m, self.v_m_s)
        };
        let dp = gain(self.cfg.position_crossover_rad_s) * (p_vis - p_ref);
        let e_v = v_vis - v_ref;
        let dv = gain(self.cfg.velocity_crossover_rad_s) * e_v;
        self.p_m += dp;
        self.v_m_s += dv;
        for h in self.history.iter_mut() {
            h.1 += dp;
            h.2 += dv;
        }
        self.accel_offset_m_s2 += self.cfg.accel_offset_gain_per_s2 * dt_v * e_v;
        let e_yaw = wrap_angle(yaw_vis - self.imu_yaw_rad - self.yaw_offset_rad);
        self.yaw_offset_rad =
            wrap_angle(self.yaw_offset_rad + gain(self.cfg.yaw_crossover_rad_s) * e_yaw);
    }

    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let t = input.imu.t_ns;
        let dt = self.shell.begin_tick(t);
        self.imu_yaw_rad = input.attitude.yaw_rad;
        let g = self.shell.params().gravity_m_s2;
        let a_level = level_accel(
            &input.imu.accel_m_s2,
            input.attitude.roll_rad,
            input.attitude.pitch_rad,
            g,
        );
        let yaw_world = wrap_angle(self.imu_yaw_rad + self.yaw_offset_rad);
        if self.initialised {
            let a_world = rot_z(yaw_world) * a_level + self.accel_offset_m_s2;
            self.p_m += self.v_m_s * dt + 0.5 * a_world * dt * dt;
            self.v_m_s += a_world * dt;
            self.delay.push_imu(t, &(a_world - self.accel_offset_m_s2));
            if self.cfg.compensate_delay {
                self.history.push_back((t, self.p_m, self.v_m_s));
                while self.history.len() > 600 {
                    self.history.pop_front();
                }
            }
        }
        let est = TickEstimate {
            nav: self.estimate(),
            vertical_velocity_m_s: Some(self.v_m_s.z),
            level_accel_z_m_s2: a_level.z,
        };
        self.shell.command(input, dt, &est)
    }

    fn estimate(&self) -> Option<NavEstimate> {
        self.initialised.then(|| NavEstimate {
            t_ns: self.shell.last_t_ns().unwrap_or(0),
            position_m: self.p_m,
            velocity_m_s: self.v_m_s,
            yaw_rad: wrap_angle(self.imu_yaw_rad + self.yaw_offset_rad),
        })
    }
}
