//! The shared position and heading controller: PID x, y, z and PI yaw in the world frame,
//! outputs rotated into the yaw-free frame 0̄ and inverted into attitude commands; and the
//! shell every flight controller runs it in ([`ControlShell`]: setpoint, time step,
//! failsafe), so that each controller only supplies its estimator.

use crate::failsafe::{Failsafe, FailsafeConfig, FlightMode};
use crate::inversion::{VehicleParams, invert};
use crate::math::{rot_z, wrap_angle};
use crate::pid::{PidAxis, PidGains};
use crate::{ControlError, require_non_negative};
use kestrel_types::{AttitudeCommand, LinkMessage, NavEstimate, OnboardInput, Setpoint, TimeNs};
use nalgebra::Vector3;

/// Gains of the four axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// x (world), output m/s².
    pub x: PidGains,
    /// y (world), output m/s².
    pub y: PidGains,
    /// z (world, down), output m/s².
    pub z: PidGains,
    /// Yaw PI (kd unused), output rad/s.
    pub yaw: PidGains,
    /// Feed the setpoint's rate of change (finite differences of the received setpoints,
    /// ≤ 1 m/s and ≤ the yaw-rate limit) forward into the D term and the yaw-rate command.
    pub setpoint_feedforward: bool,
}

/// Largest z I-term of every gain set, m/s²: the z integral carries the thrust the
/// battery sag takes away (paper §V-A: "an I-term is needed to keep the height constant
/// at changing battery voltages"). A command buys (V/V_ref)² of its nominal thrust, so a
/// 3S pack sagging from 12 V to 10 V, empty under load, needs (12/10)² − 1 = 44 % more,
/// g · 0.44 = 4.3 m/s²; 5 m/s² covers it with margin (or a 10 % payload on top of a
/// 10.5 V battery: (1.1 · 1.306 − 1) g = 4.3 m/s²). The former 3 m/s² ran out at
/// 10.5 V, and the vehicle then sank.
pub const Z_I_LIMIT_M_S2: f64 = 5.0;

/// Largest z output of every gain set, m/s²: the I-term's range plus 1 m/s² of authority
/// for the P and D terms. Thrust then stays within `VehicleParams::for_mass`'s 2 × hover:
/// (1 + 6/9.81) = 1.61 × hover.
pub const Z_OUT_LIMIT_M_S2: f64 = 6.0;

fn axis(kp: f64, ki: f64, kd: f64, i_limit: f64, out_limit: f64) -> PidGains {
    PidGains {
        kp,
        ki,
        kd,
        i_limit,
        out_limit,
    }
}

impl Gains {
    /// The paper's setting: small proportional gains (≈ 3 m/s² per m) — §V-A says they
    /// "had to be chosen small until oscillations occurred" because of the delays.
    pub fn paper() -> Self {
        Self {
            x: axis(3.0, 0.3, 2.5, 1.0, 3.5),
            y: axis(3.0, 0.3, 2.5, 1.0, 3.5),
            z: axis(3.0, 1.0, 2.5, Z_I_LIMIT_M_S2, Z_OUT_LIMIT_M_S2),
            yaw: axis(1.0, 0.1, 0.0, 0.3, 1.5),
            setpoint_feedforward: false,
        }
    }

    /// Tuned for a vision-only loop with ≈ 115 ms total delay (largest stable Kp ≈ 9 by
    /// the 1-D analysis in the design notes; half of that for margin).
    pub fn tuned_vision_only() -> Self {
        Self {
            x: axis(4.0, 0.5, 3.0, 1.0, 3.5),
            y: axis(4.0, 0.5, 3.0, 1.0, 3.5),
            z: axis(4.0, 1.5, 3.0, Z_I_LIMIT_M_S2, Z_OUT_LIMIT_M_S2),
            yaw: axis(1.5, 0.2, 0.0, 0.3, 1.5),
            setpoint_feedforward: true,
        }
    }

    /// Tuned for a fast, delay-compensated estimate (the EKF; also used for the
    /// complementary filter): Kp 24 s⁻², Kd 9 s⁻¹ (ω ≈ 4.9 rad/s, ζ ≈ 0.9), below the
    /// ≈ 0.07 s attitude loop. Chosen on the simulator (and an earlier point-mass model),
    /// where the EKF loop was still stable and improving at 1.33× these gains.
    pub fn tuned() -> Self {
        Self {
            x: axis(24.0, 6.0, 9.0, 1.5, 3.5),
            y: axis(24.0, 6.0, 9.0, 1.5, 3.5),
            z: axis(10.0, 4.0, 6.0, Z_I_LIMIT_M_S2, Z_OUT_LIMIT_M_S2),
            yaw: axis(2.0, 0.3, 0.0, 0.3, 1.5),
            setpoint_feedforward: true,
        }
    }

    /// Checks that all gains and limits are finite and non-negative.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, g) in [
            ("x", self.x),
            ("y", self.y),
            ("z", self.z),
            ("yaw", self.yaw),
        ] {
            for (field, v) in [
                ("kp", g.kp),
                ("ki", g.ki),
                ("kd", g.kd),
                ("i_limit", g.i_limit),
                ("out_limit", g.out_limit),
            ] {
                require_non_negative(field, v).map_err(|_| ControlError::InvalidConfig {
                    field: "gains",
                    reason: format!("{name}.{field} must be finite and >= 0, got {v}"),
                })?;
            }
        }
        Ok(())
    }
}

/// What the controller needs from an estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlState {
    /// Position, world, m.
    pub position_m: Vector3<f64>,
    /// Velocity, world, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// World yaw used to rotate into the yaw-free frame 0̄, rad.
    pub yaw_rad: f64,
    /// Measured yaw rate (for the yaw integral's freeze test), rad/s.
    pub yaw_rate_rad_s: f64,
}

/// PID x/y/z + PI yaw, inversion to roll/pitch/thrust/yaw-rate.
///
/// The PID terms are computed on world-frame errors (so the integrators do not get
/// smeared when the heading changes) and the resulting acceleration is rotated into the
/// yaw-free frame 0̄ by `R_0̄0 = Rz(ψ)ᵀ` before the inversion — for the P and D terms this
/// is identical to rotating the errors first, as the paper does.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionController {
    /// Vehicle parameters.
    pub params: VehicleParams,
    x: PidAxis,
    y: PidAxis,
    z: PidAxis,
    yaw: PidAxis,
    feedforward: bool,
    last_setpoint: Option<(TimeNs, Setpoint)>,
    ff_velocity_m_s: Vector3<f64>,
    ff_yaw_rate_rad_s: f64,
}

/// Largest feed-forward speed, m/s (a setpoint *step* would otherwise kick the D term).
const MAX_FF_SPEED_M_S: f64 = 1.0;
/// Setpoint changes further apart than this are steps, not a ramp, ns.
const FF_GAP_NS: TimeNs = 250_000_000;

impl PositionController {
    /// A controller with the given vehicle and gains.
    pub fn new(params: VehicleParams, gains: Gains) -> Result<Self, ControlError> {
        params.validate()?;
        gains.validate()?;
        Ok(Self {
            params,
            x: PidAxis::new(gains.x),
            y: PidAxis::new(gains.y),
            z: PidAxis::new(gains.z),
            yaw: PidAxis::new(gains.yaw),
            feedforward: gains.setpoint_feedforward,
            last_setpoint: None,
            ff_velocity_m_s: Vector3::zeros(),
            ff_yaw_rate_rad_s: 0.0,
        })
    }

    /// The current hover-thrust estimate: nominal thrust corrected by the z I-term.
    pub fn hover_thrust_estimate_n(&self) -> f64 {
        self.params.hover_thrust_n * (1.0 - self.z.integral_term() / self.params.gravity_m_s2)
    }

    /// Integral contributions (x, y, z in m/s², yaw in rad/s), for inspection.
    pub fn integral_terms(&self) -> [f64; 4] {
        [
            self.x.integral_term(),
            self.y.integral_term(),
            self.z.integral_term(),
            self.yaw.integral_term(),
        ]
    }

    /// One control update from the estimate `est` toward `setpoint` with time step `dt_s`.
    pub fn update(
        &mut self,
        t_ns: TimeNs,
        est: &ControlState,
        setpoint: &Setpoint,
        dt_s: f64,
    ) -> AttitudeCommand {
        let (position_m, velocity_m_s) = (&est.position_m, &est.velocity_m_s);
        let (yaw_rad, yaw_rate_rad_s) = (est.yaw_rad, est.yaw_rate_rad_s);
        if self.feedforward {
            self.track_setpoint_rate(t_ns, setpoint);
        }
        let (v_sp, yaw_rate_sp) = (self.ff_velocity_m_s, self.ff_yaw_rate_rad_s);
        let e = setpoint.position_m - position_m;
        let ax = self.x.update(e.x, v_sp.x - velocity_m_s.x, dt_s);
        let ay = self.y.update(e.y, v_sp.y - velocity_m_s.y, dt_s);
        let az = self.z.update(e.z, v_sp.z - velocity_m_s.z, dt_s);
        let a_level = rot_z(yaw_rad).transpose() * Vector3::new(ax, ay, az);
        let inv = invert([a_level.x, a_level.y, a_level.z], &self.params);
        let e_yaw = wrap_angle(setpoint.yaw_rad - yaw_rad);
        let yaw_rate = (yaw_rate_sp + self.yaw.update(e_yaw, yaw_rate_sp - yaw_rate_rad_s, dt_s))
            .clamp(
                -self.params.max_yaw_rate_rad_s,
                self.params.max_yaw_rate_rad_s,
            );
        AttitudeCommand {
            t_ns,
            roll_rad: inv.roll_rad,
            pitch_rad: inv.pitch_rad,
            yaw_rate_rad_s: yaw_rate,
            thrust_n: inv.thrust_n,
        }
    }

    /// The setpoint rate used as feed-forward: (velocity m/s, yaw rate rad/s).
    pub fn setpoint_rate(&self) -> (Vector3<f64>, f64) {
        (self.ff_velocity_m_s, self.ff_yaw_rate_rad_s)
    }

    fn track_setpoint_rate(&mut self, t_ns: TimeNs, sp: &Setpoint) {
        match self.last_setpoint {
            Some((t0, sp0)) if sp0 == *sp => {
                if t_ns.saturating_sub(t0) > FF_GAP_NS {
                    self.ff_velocity_m_s = Vector3::zeros();
                    self.ff_yaw_rate_rad_s = 0.0;
                }
            }
            Some((t0, sp0)) => {
                let dt = t_ns.saturating_sub(t0);
                if dt > 0 && dt <= FF_GAP_NS {
                    let dt_s = dt as f64 * 1e-9;
                    let v = (sp.position_m - sp0.position_m) / dt_s;
                    let speed = v.norm();
                    self.ff_velocity_m_s = if speed > MAX_FF_SPEED_M_S {
                        v * (MAX_FF_SPEED_M_S / speed)
                    } else {
                        v
                    };
                    let lim = self.params.max_yaw_rate_rad_s;
                    self.ff_yaw_rate_rad_s =
                        (wrap_angle(sp.yaw_rad - sp0.yaw_rad) / dt_s).clamp(-lim, lim);
                } else {
                    self.ff_velocity_m_s = Vector3::zeros();
                    self.ff_yaw_rate_rad_s = 0.0;
                }
                self.last_setpoint = Some((t_ns, *sp));
            }
            None => self.last_setpoint = Some((t_ns, *sp)),
        }
    }

    /// The command when no position estimate exists yet: level, hover thrust.
    pub fn idle(&self, t_ns: TimeNs) -> AttitudeCommand {
        AttitudeCommand {
            t_ns,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust_n: self.hover_thrust_estimate_n(),
        }
    }
}

/// Largest time step one control tick integrates over, s (a stalled caller does not make
/// the integrators jump).
const MAX_TICK_S: f64 = 0.02;

/// What an estimator hands the [`ControlShell`] on one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickEstimate {
    /// The estimate to fly on (`None` before the first one: level at hover thrust).
    pub nav: Option<NavEstimate>,
    /// Vertical velocity (z down) that seeds the failsafe's descent loop on entry, m/s.
    pub vertical_velocity_m_s: Option<f64>,
    /// This tick's level-frame vertical acceleration (z down) for the failsafe's descent
    /// loop, m/s².
    pub level_accel_z_m_s2: f64,
}

/// The outer loop the three flight controllers share: the setpoint and data freshness
/// from the link, the tick's time step, the [`Failsafe`], and the [`PositionController`]
/// fed with whatever estimate the controller's estimator gives. A controller calls
/// [`ControlShell::on_link`] from `on_link`, and [`ControlShell::begin_tick`], then its
/// estimator, then [`ControlShell::command`] from `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlShell {
    ctl: PositionController,
    failsafe: Failsafe,
    setpoint: Option<Setpoint>,
    last_t_ns: Option<TimeNs>,
}

impl ControlShell {
    /// A shell for the given vehicle, gains and failsafe settings.
    pub fn new(
        vehicle: VehicleParams,
        gains: Gains,
        failsafe: FailsafeConfig,
    ) -> Result<Self, ControlError> {
        failsafe.validate()?;
        Ok(Self {
            ctl: PositionController::new(vehicle, gains)?,
            failsafe: Failsafe::new(failsafe),
            setpoint: None,
            last_t_ns: None,
        })
    }

    /// A link message arrived at `now_ns`: keeps its setpoint and tells the failsafe
    /// whether it carried a pose.
    pub fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        self.setpoint = Some(msg.setpoint);
        self.failsafe.on_link(now_ns, msg.world_from_body.is_some());
    }

    /// Starts the tick at `t_ns`; returns its time step (0 on the first tick, at most
    /// 20 ms), s.
    pub fn begin_tick(&mut self, t_ns: TimeNs) -> f64 {
        let dt_s = self.last_t_ns.map_or(0.0, |t0| {
            (t_ns.saturating_sub(t0) as f64 * 1e-9).min(MAX_TICK_S)
        });
        self.last_t_ns = Some(t_ns);
        dt_s
    }

    /// Ends the tick begun by [`ControlShell::begin_tick`] (time step `dt_s`): updates
    /// the failsafe and returns its descent command, or the position controller's command
    /// on `est.nav` toward the latest setpoint (the yaw rate from the gyro), or the idle
    /// command while there is no estimate or no setpoint yet.
    pub fn command(
        &mut self,
        input: &OnboardInput,
        dt_s: f64,
        est: &TickEstimate,
    ) -> AttitudeCommand {
        let t = input.imu.t_ns;
        if self.failsafe.update(t, est.vertical_velocity_m_s) == FlightMode::Failsafe {
            let hover = self.ctl.hover_thrust_estimate_n();
            return self
                .failsafe
                .command(t, est.level_accel_z_m_s2, dt_s, hover, &self.ctl.params);
        }
        match (est.nav, self.setpoint) {
            (Some(nav), Some(sp)) => self.ctl.update(
                t,
                &ControlState {
                    position_m: nav.position_m,
                    velocity_m_s: nav.velocity_m_s,
                    yaw_rad: nav.yaw_rad,
                    yaw_rate_rad_s: input.imu.gyro_rad_s.z,
                },
                &sp,
                dt_s,
            ),
            _ => self.ctl.idle(t),
        }
    }

    /// The vehicle parameters the controller inverts with.
    pub fn params(&self) -> &VehicleParams {
        &self.ctl.params
    }

    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.failsafe.mode()
    }

    /// The position controller (for inspection).
    pub fn position_controller(&self) -> &PositionController {
        &self.ctl
    }

    /// The time of the latest tick, ns.
    pub fn last_t_ns(&self) -> Option<TimeNs> {
        self.last_t_ns
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    fn st(p: Vector3<f64>, yaw: f64) -> ControlState {
        ControlState {
            position_m: p,
            velocity_m_s: Vector3::zeros(),
            yaw_rad: yaw,
            yaw_rate_rad_s: 0.0,
        }
    }

    fn sp(x: f64, y: f64, z: f64, yaw: f64) -> Setpoint {
        Setpoint {
            position_m: Vector3::new(x, y, z),
            yaw_rad: yaw,
        }
    }

    #[test]
    fn error_ahead_pitches_forward_in_vehicle_frame() {
        // Given the setpoint 0.1 m ahead in world x, heading 0, when updated with dt = 0,
        // then pitch = −kp·0.1/g (nose down) and roll = 0.
        let mut c = PositionController::new(VehicleParams::default(), Gains::paper()).unwrap();
        let cmd = c.update(0, &st(Vector3::zeros(), 0.0), &sp(0.1, 0.0, 0.0, 0.0), 0.0);
        assert_relative_eq!(cmd.pitch_rad, -3.0 * 0.1 / 9.81, epsilon = 1e-12);
        assert_relative_eq!(cmd.roll_rad, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn heading_rotates_the_command_into_the_yaw_free_frame() {
        // Given heading +90° (vehicle x points along world y) and a world-x error, then the
        // error is to the vehicle's left: roll negative, no pitch.
        let mut c = PositionController::new(VehicleParams::default(), Gains::paper()).unwrap();
        let yaw = std::f64::consts::FRAC_PI_2;
        let cmd = c.update(0, &st(Vector3::zeros(), yaw), &sp(0.1, 0.0, 0.0, yaw), 0.0);
        assert_relative_eq!(cmd.roll_rad, -3.0 * 0.1 / 9.81, epsilon = 1e-12);
        assert_relative_eq!(cmd.pitch_rad, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn z_integral_absorbs_missing_thrust() {
        // Given the vehicle held 5 cm below its setpoint (z error < 0 → up), when integrated
        // for 2 s, then the hover-thrust estimate rises by T_hover·ki·∫e/g exactly.
        let mut c = PositionController::new(VehicleParams::default(), Gains::paper()).unwrap();
        for _ in 0..2000 {
            c.update(
                0,
                &st(Vector3::new(0.0, 0.0, 0.05), 0.0),
                &sp(0.0, 0.0, 0.0, 0.0),
                0.001,
            );
        }
        let expect = c.params.hover_thrust_n * (1.0 + 1.0 * 0.05 * 2.0 / 9.81);
        assert_relative_eq!(c.hover_thrust_estimate_n(), expect, epsilon = 1e-9);
    }

    #[test]
    fn invalid_gains_rejected() {
        let mut g = Gains::paper();
        g.x.kp = f64::NAN;
        assert!(PositionController::new(VehicleParams::default(), g).is_err());
    }

    #[test]
    fn ramp_setpoint_feeds_its_velocity_forward() {
        // Given a setpoint ramping at 0.5 m/s in x, received every 66 ms, when the vehicle
        // follows exactly (zero error, moving at 0.5 m/s), then the feed-forward velocity is
        // 0.5 m/s and the command is level (the D term sees no velocity error); when the ramp
        // stops for longer than the 250 ms gap, then the feed-forward returns to zero.
        let mut c = PositionController::new(VehicleParams::default(), Gains::tuned()).unwrap();
        let mut cmd = c.idle(0);
        for k in 0..60u64 {
            let t = k * 66_000_000;
            let x = 0.5 * t as f64 * 1e-9;
            let est = ControlState {
                position_m: Vector3::new(x, 0.0, 0.0),
                velocity_m_s: Vector3::new(0.5, 0.0, 0.0),
                yaw_rad: 0.0,
                yaw_rate_rad_s: 0.0,
            };
            cmd = c.update(t, &est, &sp(x, 0.0, 0.0, 0.0), 0.0);
        }
        assert_relative_eq!(c.setpoint_rate().0.x, 0.5, epsilon = 1e-9);
        assert_relative_eq!(cmd.pitch_rad, 0.0, epsilon = 1e-9);
        let hold = sp(1.0, 0.0, 0.0, 0.0);
        c.update(4_000_000_000, &st(Vector3::zeros(), 0.0), &hold, 0.0);
        c.update(4_300_000_000, &st(Vector3::zeros(), 0.0), &hold, 0.0);
        assert_relative_eq!(c.setpoint_rate().0.norm(), 0.0);
    }

    #[test]
    fn shell_idles_until_it_has_an_estimate_and_a_setpoint() {
        // Given a shell, when ticks come at 0, 1 ms and then 50 ms later, then the time
        // steps are 0, 1 ms and the 20 ms cap; with an estimate but no setpoint it idles
        // (level, hover thrust); once a message brings the setpoint, then the command is the
        // position controller's on that estimate (here 0.1 m behind the setpoint in x:
        // pitch −kp·0.1/g, as `error_ahead_pitches_forward_in_vehicle_frame`).
        use kestrel_types::{AttitudeEstimate, ImuSample};
        let mut shell = ControlShell::new(
            VehicleParams::default(),
            Gains::paper(),
            FailsafeConfig::default(),
        )
        .unwrap();
        let input = |t_ns| OnboardInput {
            imu: ImuSample {
                t_ns,
                seq: 0,
                gyro_rad_s: Vector3::zeros(),
                accel_m_s2: Vector3::new(0.0, 0.0, -9.81),
            },
            attitude: AttitudeEstimate {
                t_ns,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                yaw_rad: 0.0,
            },
        };
        let est = TickEstimate {
            nav: Some(NavEstimate {
                t_ns: 0,
                position_m: Vector3::zeros(),
                velocity_m_s: Vector3::zeros(),
                yaw_rad: 0.0,
            }),
            vertical_velocity_m_s: Some(0.0),
            level_accel_z_m_s2: 0.0,
        };
        assert_eq!(shell.begin_tick(0), 0.0);
        let idle = shell.command(&input(0), 0.0, &est);
        assert_eq!(idle, shell.position_controller().idle(0));
        assert_relative_eq!(shell.begin_tick(1_000_000), 1e-3, epsilon = 1e-15);
        shell.on_link(
            1_000_000,
            &LinkMessage {
                t_capture_ns: 0,
                t_sent_ns: 0,
                world_from_body: Some(nalgebra::Isometry3::identity()),
                setpoint: sp(0.1, 0.0, 0.0, 0.0),
            },
        );
        let dt = shell.begin_tick(51_000_000);
        assert_eq!(dt, MAX_TICK_S);
        let cmd = shell.command(&input(51_000_000), 0.0, &est);
        assert_eq!(shell.mode(), FlightMode::Normal);
        assert_relative_eq!(cmd.pitch_rad, -3.0 * 0.1 / 9.81, epsilon = 1e-12);
    }
}
