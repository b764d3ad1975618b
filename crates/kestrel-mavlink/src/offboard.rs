//! Setpoints for the vehicle (`kestrel fly`): the state machine that decides what goes
//! to the flight controller, with no I/O and no clock of its own (time comes with each
//! [`Offboard::tick`]).
//!
//! - Nothing is sent before the vehicle's heartbeat was seen; everything is addressed to
//!   the system and component that sent it.
//! - **Streaming**: `SET_POSITION_TARGET_LOCAL_NED` every
//!   [`OffboardConfig::setpoint_period_ns`] (25 Hz by default; PX4 leaves OFFBOARD when
//!   the stream falls under 2 Hz, ArduPilot's GUIDED holds the last target), position and
//!   yaw from the schedule, in `MAV_FRAME_LOCAL_NED` — the vehicle's local frame, which is
//!   Kestrel's world frame (x forward, y right, z down) when vision is its position and
//!   heading reference (PX4 `EKF2_EV_CTRL` with yaw, ArduPilot `EK3_SRC1_YAW = 6`). The
//!   schedule's clock starts with the first setpoint.
//! - **Engaging** only with [`OffboardConfig::engage`] (the CLI's explicit flag): after
//!   [`OffboardConfig::engage_after_ns`] of streaming (PX4 refuses OFFBOARD without a
//!   stream), `MAV_CMD_DO_SET_MODE` to OFFBOARD (PX4, main mode 6) or GUIDED (ArduPilot,
//!   mode 4), then `MAV_CMD_COMPONENT_ARM_DISARM`, each repeated every
//!   [`OffboardConfig::command_period_ns`] until the heartbeat shows it.
//! - **Holding**: tracking lost for longer than [`OffboardConfig::hold_after_lost_ns`], or
//!   a stop (Ctrl-C): the setpoint freezes at the last tracked position and heading and
//!   the schedule's clock stops. Tracking back (not after a stop) resumes the schedule
//!   where it stopped.
//! - **Landing**: lost for longer than [`OffboardConfig::land_after_lost_ns`]:
//!   `MAV_CMD_NAV_LAND` every command period, no more setpoints. Final.

use crate::messages::{
    CommandLong, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4, MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE, MAV_CMD_NAV_LAND, MAV_FRAME_LOCAL_NED, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    Message, SetPositionTargetLocalNed, TYPE_MASK_POSITION_YAW,
};
use crate::status::{VehicleHeartbeat, VehicleStatus};
use kestrel_types::Setpoint;
use nalgebra::Vector3;

/// PX4's custom main mode OFFBOARD.
pub const PX4_MAIN_MODE_OFFBOARD: u32 = 6;
/// ArduCopter's GUIDED mode.
pub const COPTER_MODE_GUIDED: u32 = 4;

/// Settings of [`Offboard`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffboardConfig {
    /// Period of the setpoint stream, ns. Default 40 ms (25 Hz, above the ≥ 20 Hz asked
    /// for with room for jitter).
    pub setpoint_period_ns: u64,
    /// Tracking lost this long → hold, ns. Default 0.5 s: a few frames at 15–30 FPS are
    /// lost routinely; half a second is ≈ 10 cm of drift for a vehicle whose EKF coasts
    /// on its IMU.
    pub hold_after_lost_ns: u64,
    /// Tracking lost this long → land, ns. Default 3 s.
    pub land_after_lost_ns: u64,
    /// Arm and switch to OFFBOARD / GUIDED (only with the CLI's explicit flag).
    pub engage: bool,
    /// Streaming time before the mode switch, ns. Default 1 s.
    pub engage_after_ns: u64,
    /// Repeat period of commands not yet reflected in the heartbeat, ns. Default 1 s.
    pub command_period_ns: u64,
}

impl Default for OffboardConfig {
    fn default() -> Self {
        OffboardConfig {
            setpoint_period_ns: 40_000_000,
            hold_after_lost_ns: 500_000_000,
            land_after_lost_ns: 3_000_000_000,
            engage: false,
            engage_after_ns: 1_000_000_000,
            command_period_ns: 1_000_000_000,
        }
    }
}

/// Where the state machine is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No heartbeat from the vehicle yet: nothing is sent.
    WaitingForVehicle,
    /// Setpoints from the schedule.
    Streaming,
    /// The setpoint frozen at the last tracked pose (tracking lost, or stopped).
    Holding,
    /// `MAV_CMD_NAV_LAND` sent (final).
    Landing,
}

impl Phase {
    /// Name for status lines and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::WaitingForVehicle => "waiting for the vehicle",
            Phase::Streaming => "streaming",
            Phase::Holding => "holding",
            Phase::Landing => "landing",
        }
    }
}

/// What the tracker last said, on the same clock as [`Offboard::tick`]'s `now_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tracking {
    /// When the last pose arrived, ns; `None` before the first.
    pub last_pose_ns: Option<u64>,
    /// The last pose's position, world frame, m.
    pub position_m: Option<Vector3<f64>>,
    /// The last pose's heading, rad.
    pub yaw_rad: f64,
}

/// Counts, for status lines and JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OffboardStats {
    /// Setpoints produced.
    pub setpoints: u64,
    /// Mode-switch commands.
    pub mode_commands: u64,
    /// Arm commands.
    pub arm_commands: u64,
    /// Land commands.
    pub land_commands: u64,
}

/// The setpoint state machine (see the module docs).
pub struct Offboard {
    config: OffboardConfig,
    schedule: Box<dyn FnMut(f64) -> Setpoint + Send>,
    phase: Phase,
    stopped: bool,
    start_ns: Option<u64>,
    paused_ns: u64,
    pause_began_ns: Option<u64>,
    hold: Option<Setpoint>,
    last_setpoint_ns: Option<u64>,
    last_command_ns: Option<u64>,
    last_schedule_s: f64,
    stats: OffboardStats,
}

impl Offboard {
    /// A state machine flying `schedule` (time since the stream began, s → setpoint in the
    /// world frame).
    pub fn new(config: OffboardConfig, schedule: Box<dyn FnMut(f64) -> Setpoint + Send>) -> Self {
        Offboard {
            config,
            schedule,
            phase: Phase::WaitingForVehicle,
            stopped: false,
            start_ns: None,
            paused_ns: 0,
            pause_began_ns: None,
            hold: None,
            last_setpoint_ns: None,
            last_command_ns: None,
            last_schedule_s: 0.0,
            stats: OffboardStats::default(),
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Counts.
    pub fn stats(&self) -> OffboardStats {
        self.stats
    }

    /// The schedule's clock, s (stopped while holding).
    pub fn schedule_s(&self) -> f64 {
        self.last_schedule_s
    }

    /// Hold from now on (Ctrl-C): the setpoint freezes at the last tracked pose and stays
    /// there even when tracking is fine.
    pub fn stop(&mut self) {
        self.stopped = true;
    }

    /// What to send at `now_ns`, given the vehicle's status and the tracking.
    pub fn tick(
        &mut self,
        now_ns: u64,
        vehicle: &VehicleStatus,
        tracking: &Tracking,
    ) -> Vec<Message> {
        let mut out = Vec::new();
        let Some(hb) = vehicle.heartbeat else {
            return out;
        };
        let start = *self.start_ns.get_or_insert(now_ns);
        if self.phase == Phase::WaitingForVehicle {
            self.phase = Phase::Streaming;
        }
        let lost_ns = now_ns.saturating_sub(tracking.last_pose_ns.unwrap_or(start));
        // Transitions.
        match self.phase {
            Phase::Streaming if self.stopped || lost_ns > self.config.hold_after_lost_ns => {
                self.begin_hold(now_ns, tracking);
            }
            Phase::Holding if !self.stopped && lost_ns > self.config.land_after_lost_ns => {
                self.phase = Phase::Landing;
                self.last_command_ns = None;
            }
            Phase::Holding if !self.stopped && lost_ns <= self.config.hold_after_lost_ns => {
                // Tracking is back: resume the schedule where it stopped.
                if let Some(b) = self.pause_began_ns.take() {
                    self.paused_ns += now_ns.saturating_sub(b);
                }
                self.hold = None;
                self.phase = Phase::Streaming;
            }
            _ => {}
        }
        let target = (hb.system_id, hb.component_id);
        match self.phase {
            Phase::WaitingForVehicle => {}
            Phase::Streaming | Phase::Holding => {
                if due(
                    &mut self.last_setpoint_ns,
                    now_ns,
                    self.config.setpoint_period_ns,
                ) {
                    let sp = match (self.phase, self.hold) {
                        (Phase::Holding, Some(h)) => Some(h),
                        (Phase::Holding, None) => None,
                        _ => {
                            let t = now_ns.saturating_sub(start).saturating_sub(self.paused_ns);
                            self.last_schedule_s = t as f64 * 1e-9;
                            Some((self.schedule)(self.last_schedule_s))
                        }
                    };
                    if let Some(sp) = sp {
                        out.push(setpoint_message(now_ns, start, &sp, target));
                        self.stats.setpoints += 1;
                    }
                }
                if self.config.engage
                    && self.phase == Phase::Streaming
                    && now_ns.saturating_sub(start) >= self.config.engage_after_ns
                    && due(
                        &mut self.last_command_ns,
                        now_ns,
                        self.config.command_period_ns,
                    )
                {
                    if !in_offboard_mode(&hb) {
                        if let Some(mode) = offboard_mode(&hb) {
                            out.push(command(MAV_CMD_DO_SET_MODE, mode, target));
                            self.stats.mode_commands += 1;
                        }
                    } else if !hb.armed() {
                        out.push(command(
                            MAV_CMD_COMPONENT_ARM_DISARM,
                            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                            target,
                        ));
                        self.stats.arm_commands += 1;
                    }
                }
            }
            Phase::Landing => {
                if due(
                    &mut self.last_command_ns,
                    now_ns,
                    self.config.command_period_ns,
                ) {
                    out.push(command(MAV_CMD_NAV_LAND, [0.0; 7], target));
                    self.stats.land_commands += 1;
                }
            }
        }
        out
    }

    fn begin_hold(&mut self, now_ns: u64, tracking: &Tracking) {
        self.phase = Phase::Holding;
        self.pause_began_ns = Some(now_ns);
        self.hold = tracking.position_m.map(|p| Setpoint {
            position_m: p,
            yaw_rad: tracking.yaw_rad,
        });
    }
}

/// Due at the first call, every `period` after the last time it was due, and again
/// after the clock went back (a replay from the start).
pub(crate) fn due(last: &mut Option<u64>, now: u64, period: u64) -> bool {
    let d = last.is_none_or(|l| now < l || now - l >= period);
    if d {
        *last = Some(now);
    }
    d
}

fn setpoint_message(now_ns: u64, start_ns: u64, sp: &Setpoint, target: (u8, u8)) -> Message {
    let p = sp.position_m;
    Message::SetPositionTargetLocalNed(Box::new(SetPositionTargetLocalNed {
        time_boot_ms: (now_ns.saturating_sub(start_ns) / 1_000_000) as u32,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: sp.yaw_rad as f32,
        yaw_rate: 0.0,
        type_mask: TYPE_MASK_POSITION_YAW,
        target_system: target.0,
        target_component: target.1,
        coordinate_frame: MAV_FRAME_LOCAL_NED,
    }))
}

fn command(cmd: u16, params: [f32; 7], target: (u8, u8)) -> Message {
    Message::CommandLong(CommandLong {
        params,
        command: cmd,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

/// Whether the heartbeat shows OFFBOARD (PX4) or GUIDED (ArduPilot).
fn in_offboard_mode(hb: &VehicleHeartbeat) -> bool {
    let h = &hb.heartbeat;
    if h.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 0 {
        return false;
    }
    match h.autopilot {
        MAV_AUTOPILOT_PX4 => (h.custom_mode >> 16) & 0xFF == PX4_MAIN_MODE_OFFBOARD,
        MAV_AUTOPILOT_ARDUPILOTMEGA => h.custom_mode == COPTER_MODE_GUIDED,
        _ => false,
    }
}

/// `MAV_CMD_DO_SET_MODE` parameters for OFFBOARD / GUIDED; `None` for an autopilot this
/// module does not know how to switch.
fn offboard_mode(hb: &VehicleHeartbeat) -> Option<[f32; 7]> {
    let custom = f32::from(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED);
    match hb.heartbeat.autopilot {
        MAV_AUTOPILOT_PX4 => Some([
            custom,
            PX4_MAIN_MODE_OFFBOARD as f32,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ]),
        MAV_AUTOPILOT_ARDUPILOTMEGA => {
            Some([custom, COPTER_MODE_GUIDED as f32, 0.0, 0.0, 0.0, 0.0, 0.0])
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::messages::{Heartbeat, MAV_MODE_FLAG_SAFETY_ARMED};

    const MS: u64 = 1_000_000;

    fn vehicle(autopilot: u8, base_mode: u8, custom_mode: u32) -> VehicleStatus {
        VehicleStatus {
            heartbeat: Some(VehicleHeartbeat {
                system_id: 1,
                component_id: 1,
                heartbeat: Heartbeat {
                    mav_type: 2,
                    autopilot,
                    base_mode,
                    custom_mode,
                    system_status: 4,
                    mavlink_version: 3,
                },
            }),
            ..VehicleStatus::default()
        }
    }

    /// A ramp along x at 0.1 m/s, 1 m up (z = −1).
    fn ramp() -> Box<dyn FnMut(f64) -> Setpoint + Send> {
        Box::new(|t| Setpoint {
            position_m: Vector3::new(0.1 * t, 0.0, -1.0),
            yaw_rad: 0.0,
        })
    }

    fn tracked(now: u64, x: f64) -> Tracking {
        Tracking {
            last_pose_ns: Some(now),
            position_m: Some(Vector3::new(x, 0.0, -1.0)),
            yaw_rad: 0.3,
        }
    }

    fn setpoints(msgs: &[Message]) -> Vec<SetPositionTargetLocalNed> {
        msgs.iter()
            .filter_map(|m| match m {
                Message::SetPositionTargetLocalNed(s) => Some(**s),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn nothing_goes_to_a_vehicle_that_has_not_answered() {
        let mut o = Offboard::new(OffboardConfig::default(), ramp());
        for k in 0..100 {
            assert!(
                o.tick(
                    k * 10 * MS,
                    &VehicleStatus::default(),
                    &tracked(k * 10 * MS, 0.0)
                )
                .is_empty()
            );
        }
        assert_eq!(o.phase(), Phase::WaitingForVehicle);
    }

    #[test]
    fn the_schedule_streams_at_25_hz_addressed_to_the_vehicle() {
        // Given a PX4 vehicle and a tracked vehicle, when ticking every 10 ms for 2 s,
        let v = vehicle(MAV_AUTOPILOT_PX4, 0, 0);
        let mut o = Offboard::new(OffboardConfig::default(), ramp());
        let mut all = Vec::new();
        for k in 0..200 {
            let now = k * 10 * MS;
            all.extend(o.tick(now, &v, &tracked(now, 0.0)));
        }
        // then 50 setpoints (every 40 ms), in the local NED frame, on the ramp.
        let sp = setpoints(&all);
        assert_eq!(sp.len(), 50);
        assert!(sp.iter().all(|s| s.coordinate_frame == MAV_FRAME_LOCAL_NED
            && s.type_mask == TYPE_MASK_POSITION_YAW
            && s.target_system == 1));
        let last = sp.last().unwrap();
        assert!((last.x - 0.196).abs() < 1e-6, "{last:?}");
        assert_eq!(last.z, -1.0);
        // No commands without the engage flag.
        assert!(all.iter().all(|m| !matches!(m, Message::CommandLong(_))));
    }

    #[test]
    fn lost_tracking_holds_then_lands_and_tracking_back_resumes() {
        let v = vehicle(MAV_AUTOPILOT_PX4, 0, 0);
        let mut o = Offboard::new(OffboardConfig::default(), ramp());
        // Tracked for 1 s (last pose at x = 0.42 at 1 s).
        for k in 0..=100 {
            let now = k * 10 * MS;
            o.tick(now, &v, &tracked(now, 0.42));
        }
        let lost = tracked(1000 * MS, 0.42);
        // Given tracking lost at 1 s, when 0.6 s pass, then the setpoint holds at 0.42.
        let mut sp = Vec::new();
        for k in 101..=160 {
            sp.extend(setpoints(&o.tick(k * 10 * MS, &v, &lost)));
        }
        assert_eq!(o.phase(), Phase::Holding);
        let held = sp.last().unwrap();
        assert!(
            (held.x - 0.42).abs() < 1e-6 && (held.yaw - 0.3).abs() < 1e-6,
            "{held:?}"
        );
        let paused_at = o.schedule_s();
        // When tracking comes back at 1.6 s, the schedule resumes where it stopped.
        o.tick(1610 * MS, &v, &tracked(1610 * MS, 0.5));
        assert_eq!(o.phase(), Phase::Streaming);
        assert!(
            o.schedule_s() - paused_at < 0.05,
            "{} after {}",
            o.schedule_s(),
            paused_at
        );
        // Given tracking lost again for more than 3 s, then land, once per second.
        let mut cmds = Vec::new();
        for k in 162..=600 {
            cmds.extend(o.tick(k * 10 * MS, &v, &tracked(1610 * MS, 0.5)));
        }
        assert_eq!(o.phase(), Phase::Landing);
        let lands = cmds
            .iter()
            .filter(|m| matches!(m, Message::CommandLong(c) if c.command == MAV_CMD_NAV_LAND))
            .count();
        // Landing began at 1.61 + 3 s; commands at 4.62, 5.62 (the last tick at 6.0 s).
        assert_eq!(lands, 2);
        // And tracking back does not undo a landing.
        o.tick(6010 * MS, &v, &tracked(6010 * MS, 0.5));
        assert_eq!(o.phase(), Phase::Landing);
    }

    #[test]
    fn a_stop_holds_the_current_position_for_good() {
        let v = vehicle(MAV_AUTOPILOT_PX4, 0, 0);
        let mut o = Offboard::new(OffboardConfig::default(), ramp());
        o.tick(0, &v, &tracked(0, 0.0));
        o.stop();
        let sp = setpoints(&o.tick(100 * MS, &v, &tracked(100 * MS, 0.25)));
        assert_eq!(o.phase(), Phase::Holding);
        assert!((sp[0].x - 0.25).abs() < 1e-6);
        // Tracking fine for 10 s: still holding, never landing.
        for k in 2..100 {
            o.tick(k * 100 * MS, &v, &tracked(k * 100 * MS, 0.3));
        }
        assert_eq!(o.phase(), Phase::Holding);
    }

    #[test]
    fn engaging_switches_px4_to_offboard_then_arms() {
        let config = OffboardConfig {
            engage: true,
            ..OffboardConfig::default()
        };
        let mut o = Offboard::new(config, ramp());
        let mut v = vehicle(MAV_AUTOPILOT_PX4, 0, 0);
        let mut cmds = Vec::new();
        for k in 0..=150 {
            let now = k * 10 * MS;
            cmds.extend(
                o.tick(now, &v, &tracked(now, 0.0))
                    .into_iter()
                    .filter_map(|m| match m {
                        Message::CommandLong(c) => Some(c),
                        _ => None,
                    }),
            );
        }
        // Nothing before 1 s of streaming, then DO_SET_MODE(custom, main mode 6).
        assert_eq!(cmds.len(), 1, "{cmds:?}");
        assert_eq!(cmds[0].command, MAV_CMD_DO_SET_MODE);
        assert_eq!(cmds[0].params[..2], [1.0, 6.0]);
        // When the heartbeat shows OFFBOARD, the next command arms.
        v = vehicle(
            MAV_AUTOPILOT_PX4,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            6 << 16,
        );
        let c: Vec<_> = o.tick(2100 * MS, &v, &tracked(2100 * MS, 0.0));
        assert!(c.iter().any(|m| matches!(m, Message::CommandLong(c)
            if c.command == MAV_CMD_COMPONENT_ARM_DISARM && c.params[0] == 1.0)));
        // Armed in OFFBOARD: no more commands.
        v = vehicle(
            MAV_AUTOPILOT_PX4,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED,
            6 << 16,
        );
        let c = o.tick(3200 * MS, &v, &tracked(3200 * MS, 0.0));
        assert!(c.iter().all(|m| !matches!(m, Message::CommandLong(_))));
    }

    #[test]
    fn ardupilot_is_switched_to_guided() {
        let config = OffboardConfig {
            engage: true,
            engage_after_ns: 0,
            ..OffboardConfig::default()
        };
        let mut o = Offboard::new(config, ramp());
        let v = vehicle(
            MAV_AUTOPILOT_ARDUPILOTMEGA,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            5,
        );
        let c = o.tick(0, &v, &tracked(0, 0.0));
        assert!(c.iter().any(|m| matches!(m, Message::CommandLong(c)
            if c.command == MAV_CMD_DO_SET_MODE && c.params[1] == 4.0)));
    }
}
