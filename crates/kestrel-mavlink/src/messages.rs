//! The messages Kestrel sends and reads, common dialect, fields in wire order (MAVLink 2
//! orders base fields by type size; extensions follow in declaration order).

use crate::wire::RawFrame;

/// `MAV_FRAME_LOCAL_FRD`.
pub const MAV_FRAME_LOCAL_FRD: u8 = 20;
/// `MAV_FRAME_BODY_FRD`.
pub const MAV_FRAME_BODY_FRD: u8 = 12;
/// `MAV_ESTIMATOR_TYPE_VISION`.
pub const MAV_ESTIMATOR_TYPE_VISION: u8 = 2;
/// `MAV_TYPE_ONBOARD_CONTROLLER`.
pub const MAV_TYPE_ONBOARD_CONTROLLER: u8 = 18;
/// `MAV_TYPE_GCS`.
pub const MAV_TYPE_GCS: u8 = 6;
/// `MAV_AUTOPILOT_INVALID`: not a flight controller.
pub const MAV_AUTOPILOT_INVALID: u8 = 8;
/// `MAV_AUTOPILOT_ARDUPILOTMEGA`.
pub const MAV_AUTOPILOT_ARDUPILOTMEGA: u8 = 3;
/// `MAV_AUTOPILOT_PX4`.
pub const MAV_AUTOPILOT_PX4: u8 = 12;
/// `MAV_STATE_ACTIVE`.
pub const MAV_STATE_ACTIVE: u8 = 4;
/// `MAV_MODE_FLAG_SAFETY_ARMED` in `base_mode`.
pub const MAV_MODE_FLAG_SAFETY_ARMED: u8 = 128;
/// `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED` in `base_mode`.
pub const MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: u8 = 1;
/// `MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY`.
pub const MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY: u8 = 197;
/// `MAV_FRAME_LOCAL_NED`: the vehicle's local frame (with vision as its reference, the
/// vision frame).
pub const MAV_FRAME_LOCAL_NED: u8 = 1;
/// `MAV_CMD_NAV_LAND`.
pub const MAV_CMD_NAV_LAND: u16 = 21;
/// `MAV_CMD_DO_SET_MODE`.
pub const MAV_CMD_DO_SET_MODE: u16 = 176;
/// `MAV_CMD_COMPONENT_ARM_DISARM`.
pub const MAV_CMD_COMPONENT_ARM_DISARM: u16 = 400;
/// `POSITION_TARGET_TYPEMASK` for a position and yaw setpoint: velocity (bits 3–5),
/// acceleration (6–8) and yaw rate (11) ignored.
pub const TYPE_MASK_POSITION_YAW: u16 = 0b0000_1001_1111_1000;

/// Message ids.
pub mod id {
    /// `HEARTBEAT`.
    pub const HEARTBEAT: u32 = 0;
    /// `ATTITUDE`.
    pub const ATTITUDE: u32 = 30;
    /// `LOCAL_POSITION_NED`.
    pub const LOCAL_POSITION_NED: u32 = 32;
    /// `COMMAND_LONG`.
    pub const COMMAND_LONG: u32 = 76;
    /// `COMMAND_ACK`.
    pub const COMMAND_ACK: u32 = 77;
    /// `SET_POSITION_TARGET_LOCAL_NED`.
    pub const SET_POSITION_TARGET_LOCAL_NED: u32 = 84;
    /// `VISION_POSITION_ESTIMATE`.
    pub const VISION_POSITION_ESTIMATE: u32 = 102;
    /// `VISION_SPEED_ESTIMATE`.
    pub const VISION_SPEED_ESTIMATE: u32 = 103;
    /// `HIGHRES_IMU`.
    pub const HIGHRES_IMU: u32 = 105;
    /// `TIMESYNC`.
    pub const TIMESYNC: u32 = 111;
    /// `STATUSTEXT`.
    pub const STATUSTEXT: u32 = 253;
    /// `ODOMETRY`.
    pub const ODOMETRY: u32 = 331;
}

/// `HEARTBEAT` (#0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct Heartbeat {
    /// `MAV_TYPE`.
    pub mav_type: u8,
    /// `MAV_AUTOPILOT`.
    pub autopilot: u8,
    /// `MAV_MODE_FLAG` bits.
    pub base_mode: u8,
    /// Autopilot-specific mode.
    pub custom_mode: u32,
    /// `MAV_STATE`.
    pub system_status: u8,
    /// MAVLink version (3).
    pub mavlink_version: u8,
}

/// `ODOMETRY` (#331).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct Odometry {
    /// Timestamp, µs.
    pub time_usec: u64,
    /// Position, m, in `frame_id`.
    pub x: f32,
    /// Position y.
    pub y: f32,
    /// Position z.
    pub z: f32,
    /// Quaternion w, x, y, z: `frame_id` from `child_frame_id`.
    pub q: [f32; 4],
    /// Linear velocity, m/s, in `child_frame_id`.
    pub vx: f32,
    /// Velocity y.
    pub vy: f32,
    /// Velocity z.
    pub vz: f32,
    /// Angular rate about x, rad/s.
    pub rollspeed: f32,
    /// Angular rate about y.
    pub pitchspeed: f32,
    /// Angular rate about z.
    pub yawspeed: f32,
    /// Upper triangle of the 6×6 pose covariance (x, y, z, roll, pitch, yaw), row-major.
    pub pose_covariance: [f32; 21],
    /// Upper triangle of the 6×6 velocity covariance.
    pub velocity_covariance: [f32; 21],
    /// `MAV_FRAME` of the pose.
    pub frame_id: u8,
    /// `MAV_FRAME` of the velocity.
    pub child_frame_id: u8,
    /// Incremented at every discontinuity (world frame reset).
    pub reset_counter: u8,
    /// `MAV_ESTIMATOR_TYPE` (extension).
    pub estimator_type: u8,
    /// Quality, −1 failed, 0 unknown, 1–100 (extension).
    pub quality: i8,
}

/// `VISION_POSITION_ESTIMATE` (#102).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct VisionPositionEstimate {
    /// Timestamp, µs.
    pub usec: u64,
    /// Position x, m (local NED/FRD).
    pub x: f32,
    /// Position y.
    pub y: f32,
    /// Position z.
    pub z: f32,
    /// Roll, rad.
    pub roll: f32,
    /// Pitch, rad.
    pub pitch: f32,
    /// Yaw, rad.
    pub yaw: f32,
    /// Upper triangle of the 6×6 covariance (x, y, z, roll, pitch, yaw) (extension).
    pub covariance: [f32; 21],
    /// Reset counter (extension).
    pub reset_counter: u8,
}

/// `VISION_SPEED_ESTIMATE` (#103).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct VisionSpeedEstimate {
    /// Timestamp, µs.
    pub usec: u64,
    /// Velocity x, m/s (local NED/FRD).
    pub x: f32,
    /// Velocity y.
    pub y: f32,
    /// Velocity z.
    pub z: f32,
    /// Row-major 3×3 covariance (extension).
    pub covariance: [f32; 9],
    /// Reset counter (extension).
    pub reset_counter: u8,
}

/// `TIMESYNC` (#111).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct Timesync {
    /// 0 in a request; the responder's time (ns) in a reply.
    pub tc1: i64,
    /// The requester's time (ns).
    pub ts1: i64,
    /// Request: 0 (broadcast); reply: the requester's system id (extension).
    pub target_system: u8,
    /// Request: 0; reply: the requester's component id (extension).
    pub target_component: u8,
}

/// `ATTITUDE` (#30).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct Attitude {
    /// Vehicle boot time, ms.
    pub time_boot_ms: u32,
    /// Roll, rad.
    pub roll: f32,
    /// Pitch, rad.
    pub pitch: f32,
    /// Yaw, rad.
    pub yaw: f32,
    /// Roll rate, rad/s.
    pub rollspeed: f32,
    /// Pitch rate, rad/s.
    pub pitchspeed: f32,
    /// Yaw rate, rad/s.
    pub yawspeed: f32,
}

/// `LOCAL_POSITION_NED` (#32).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct LocalPositionNed {
    /// Vehicle boot time, ms.
    pub time_boot_ms: u32,
    /// Position x, m.
    pub x: f32,
    /// Position y.
    pub y: f32,
    /// Position z.
    pub z: f32,
    /// Velocity x, m/s.
    pub vx: f32,
    /// Velocity y.
    pub vy: f32,
    /// Velocity z.
    pub vz: f32,
}

/// `HIGHRES_IMU` (#105), the parts Kestrel shows.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct HighresImu {
    /// Timestamp, µs.
    pub time_usec: u64,
    /// Acceleration, m/s² (body FRD).
    pub acc: [f32; 3],
    /// Angular rate, rad/s.
    pub gyro: [f32; 3],
}

/// `STATUSTEXT` (#253).
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct StatusText {
    /// `MAV_SEVERITY` (0 emergency … 7 debug).
    pub severity: u8,
    /// The text (up to 50 bytes, lossy UTF-8).
    pub text: String,
}

/// `SET_POSITION_TARGET_LOCAL_NED` (#84).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct SetPositionTargetLocalNed {
    /// Our time since boot, ms.
    pub time_boot_ms: u32,
    /// Position, m, in `coordinate_frame`.
    pub x: f32,
    /// Position, m.
    pub y: f32,
    /// Position, m (down).
    pub z: f32,
    /// Velocity, m/s (ignored with [`TYPE_MASK_POSITION_YAW`]).
    pub vx: f32,
    /// Velocity, m/s.
    pub vy: f32,
    /// Velocity, m/s.
    pub vz: f32,
    /// Acceleration, m/s² (ignored with [`TYPE_MASK_POSITION_YAW`]).
    pub afx: f32,
    /// Acceleration, m/s².
    pub afy: f32,
    /// Acceleration, m/s².
    pub afz: f32,
    /// Heading, rad.
    pub yaw: f32,
    /// Heading rate, rad/s (ignored with [`TYPE_MASK_POSITION_YAW`]).
    pub yaw_rate: f32,
    /// Which fields to ignore (`POSITION_TARGET_TYPEMASK`).
    pub type_mask: u16,
    /// The vehicle's system id.
    pub target_system: u8,
    /// The vehicle's component id.
    pub target_component: u8,
    /// `MAV_FRAME` of the position.
    pub coordinate_frame: u8,
}

/// `COMMAND_LONG` (#76).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct CommandLong {
    /// Parameters 1–7.
    pub params: [f32; 7],
    /// `MAV_CMD`.
    pub command: u16,
    /// The vehicle's system id.
    pub target_system: u8,
    /// The vehicle's component id.
    pub target_component: u8,
    /// 0 for the first transmission, then 1, 2, … for repeats.
    pub confirmation: u8,
}

/// `COMMAND_ACK` (#77).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "sink", derive(serde::Serialize))]
pub struct CommandAck {
    /// `MAV_CMD` acknowledged.
    pub command: u16,
    /// `MAV_RESULT` (0 accepted).
    pub result: u8,
}

/// A decoded message.
#[derive(Debug, Clone, PartialEq)]
// Serialised as the message's own fields (its type is the recording's topic).
#[cfg_attr(feature = "sink", derive(serde::Serialize), serde(untagged))]
pub enum Message {
    /// `HEARTBEAT`.
    Heartbeat(Heartbeat),
    /// `ODOMETRY`.
    Odometry(Box<Odometry>),
    /// `VISION_POSITION_ESTIMATE`.
    VisionPositionEstimate(Box<VisionPositionEstimate>),
    /// `VISION_SPEED_ESTIMATE`.
    VisionSpeedEstimate(VisionSpeedEstimate),
    /// `TIMESYNC`.
    Timesync(Timesync),
    /// `ATTITUDE`.
    Attitude(Attitude),
    /// `LOCAL_POSITION_NED`.
    LocalPositionNed(LocalPositionNed),
    /// `HIGHRES_IMU`.
    HighresImu(HighresImu),
    /// `STATUSTEXT`.
    StatusText(StatusText),
    /// `SET_POSITION_TARGET_LOCAL_NED`.
    SetPositionTargetLocalNed(Box<SetPositionTargetLocalNed>),
    /// `COMMAND_LONG`.
    CommandLong(CommandLong),
    /// `COMMAND_ACK`.
    CommandAck(CommandAck),
}

struct W(Vec<u8>);

impl W {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn i8(&mut self, v: i8) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i64(&mut self, v: i64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        for &x in v {
            self.f32(x);
        }
    }
}

/// Reads a payload, zero-extending past its (truncated) end.
struct R<'a> {
    b: &'a [u8],
    pos: usize,
}

impl R<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.b.get(self.pos + i).copied().unwrap_or(0);
        }
        self.pos += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn i8(&mut self) -> i8 {
        i8::from_le_bytes(self.take::<1>())
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take::<2>())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take::<4>())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take::<8>())
    }
    fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take::<8>())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take::<4>())
    }
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        let mut out = [0f32; N];
        for o in &mut out {
            *o = self.f32();
        }
        out
    }
}

impl Message {
    /// The message's name in lower case (`"heartbeat"`, `"attitude"`, …): the last part
    /// of its topic in a recording (`/vehicle/<name>`).
    pub fn name(&self) -> &'static str {
        match self {
            Message::Heartbeat(_) => "heartbeat",
            Message::Odometry(_) => "odometry",
            Message::VisionPositionEstimate(_) => "vision_position_estimate",
            Message::VisionSpeedEstimate(_) => "vision_speed_estimate",
            Message::Timesync(_) => "timesync",
            Message::Attitude(_) => "attitude",
            Message::LocalPositionNed(_) => "local_position_ned",
            Message::HighresImu(_) => "highres_imu",
            Message::StatusText(_) => "statustext",
            Message::SetPositionTargetLocalNed(_) => "set_position_target_local_ned",
            Message::CommandLong(_) => "command_long",
            Message::CommandAck(_) => "command_ack",
        }
    }

    /// The message id.
    pub fn id(&self) -> u32 {
        match self {
            Message::Heartbeat(_) => id::HEARTBEAT,
            Message::Odometry(_) => id::ODOMETRY,
            Message::VisionPositionEstimate(_) => id::VISION_POSITION_ESTIMATE,
            Message::VisionSpeedEstimate(_) => id::VISION_SPEED_ESTIMATE,
            Message::Timesync(_) => id::TIMESYNC,
            Message::Attitude(_) => id::ATTITUDE,
            Message::LocalPositionNed(_) => id::LOCAL_POSITION_NED,
            Message::HighresImu(_) => id::HIGHRES_IMU,
            Message::StatusText(_) => id::STATUSTEXT,
            Message::SetPositionTargetLocalNed(_) => id::SET_POSITION_TARGET_LOCAL_NED,
            Message::CommandLong(_) => id::COMMAND_LONG,
            Message::CommandAck(_) => id::COMMAND_ACK,
        }
    }

    /// The full (untruncated) payload in wire order.
    pub fn payload(&self) -> Vec<u8> {
        let mut w = W(Vec::with_capacity(232));
        match self {
            Message::Heartbeat(m) => {
                w.u32(m.custom_mode);
                w.u8(m.mav_type);
                w.u8(m.autopilot);
                w.u8(m.base_mode);
                w.u8(m.system_status);
                w.u8(m.mavlink_version);
            }
            Message::Odometry(m) => {
                w.u64(m.time_usec);
                w.f32s(&[m.x, m.y, m.z]);
                w.f32s(&m.q);
                w.f32s(&[m.vx, m.vy, m.vz, m.rollspeed, m.pitchspeed, m.yawspeed]);
                w.f32s(&m.pose_covariance);
                w.f32s(&m.velocity_covariance);
                w.u8(m.frame_id);
                w.u8(m.child_frame_id);
                w.u8(m.reset_counter);
                w.u8(m.estimator_type);
                w.i8(m.quality);
            }
            Message::VisionPositionEstimate(m) => {
                w.u64(m.usec);
                w.f32s(&[m.x, m.y, m.z, m.roll, m.pitch, m.yaw]);
                w.f32s(&m.covariance);
                w.u8(m.reset_counter);
            }
            Message::VisionSpeedEstimate(m) => {
                w.u64(m.usec);
                w.f32s(&[m.x, m.y, m.z]);
                w.f32s(&m.covariance);
                w.u8(m.reset_counter);
            }
            Message::Timesync(m) => {
                w.i64(m.tc1);
                w.i64(m.ts1);
                w.u8(m.target_system);
                w.u8(m.target_component);
            }
            Message::Attitude(m) => {
                w.u32(m.time_boot_ms);
                w.f32s(&[
                    m.roll,
                    m.pitch,
                    m.yaw,
                    m.rollspeed,
                    m.pitchspeed,
                    m.yawspeed,
                ]);
            }
            Message::LocalPositionNed(m) => {
                w.u32(m.time_boot_ms);
                w.f32s(&[m.x, m.y, m.z, m.vx, m.vy, m.vz]);
            }
            Message::HighresImu(m) => {
                w.u64(m.time_usec);
                w.f32s(&m.acc);
                w.f32s(&m.gyro);
                w.f32s(&[0.0; 7]); // mag, pressures, altitude, temperature
                w.0.extend_from_slice(&0x3Fu16.to_le_bytes()); // fields_updated: acc, gyro
                w.u8(0);
            }
            Message::SetPositionTargetLocalNed(m) => {
                w.u32(m.time_boot_ms);
                w.f32s(&[
                    m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw, m.yaw_rate,
                ]);
                w.u16(m.type_mask);
                w.u8(m.target_system);
                w.u8(m.target_component);
                w.u8(m.coordinate_frame);
            }
            Message::CommandLong(m) => {
                w.f32s(&m.params);
                w.u16(m.command);
                w.u8(m.target_system);
                w.u8(m.target_component);
                w.u8(m.confirmation);
            }
            Message::CommandAck(m) => {
                w.u16(m.command);
                w.u8(m.result);
            }
            Message::StatusText(m) => {
                w.u8(m.severity);
                let mut text = [0u8; 50];
                let n = m.text.len().min(50);
                text[..n].copy_from_slice(&m.text.as_bytes()[..n]);
                w.0.extend_from_slice(&text);
                w.0.extend_from_slice(&0u16.to_le_bytes()); // id: not chunked
                w.u8(0);
            }
        }
        w.0
    }

    /// Decodes a frame with a valid CRC (`None` for a message id this crate does not
    /// decode).
    pub fn decode(frame: &RawFrame) -> Option<Message> {
        let mut r = R {
            b: &frame.payload,
            pos: 0,
        };
        Some(match frame.header.msg_id {
            id::HEARTBEAT => {
                let custom_mode = r.u32();
                Message::Heartbeat(Heartbeat {
                    custom_mode,
                    mav_type: r.u8(),
                    autopilot: r.u8(),
                    base_mode: r.u8(),
                    system_status: r.u8(),
                    mavlink_version: r.u8(),
                })
            }
            id::ODOMETRY => {
                let time_usec = r.u64();
                let [x, y, z] = r.f32s::<3>();
                let q = r.f32s::<4>();
                let [vx, vy, vz, rollspeed, pitchspeed, yawspeed] = r.f32s::<6>();
                Message::Odometry(Box::new(Odometry {
                    time_usec,
                    x,
                    y,
                    z,
                    q,
                    vx,
                    vy,
                    vz,
                    rollspeed,
                    pitchspeed,
                    yawspeed,
                    pose_covariance: r.f32s::<21>(),
                    velocity_covariance: r.f32s::<21>(),
                    frame_id: r.u8(),
                    child_frame_id: r.u8(),
                    reset_counter: r.u8(),
                    estimator_type: r.u8(),
                    quality: r.i8(),
                }))
            }
            id::VISION_POSITION_ESTIMATE => {
                let usec = r.u64();
                let [x, y, z, roll, pitch, yaw] = r.f32s::<6>();
                Message::VisionPositionEstimate(Box::new(VisionPositionEstimate {
                    usec,
                    x,
                    y,
                    z,
                    roll,
                    pitch,
                    yaw,
                    covariance: r.f32s::<21>(),
                    reset_counter: r.u8(),
                }))
            }
            id::VISION_SPEED_ESTIMATE => {
                let usec = r.u64();
                let [x, y, z] = r.f32s::<3>();
                Message::VisionSpeedEstimate(VisionSpeedEstimate {
                    usec,
                    x,
                    y,
                    z,
                    covariance: r.f32s::<9>(),
                    reset_counter: r.u8(),
                })
            }
            id::TIMESYNC => Message::Timesync(Timesync {
                tc1: r.i64(),
                ts1: r.i64(),
                target_system: r.u8(),
                target_component: r.u8(),
            }),
            id::ATTITUDE => {
                let time_boot_ms = r.u32();
                let [roll, pitch, yaw, rollspeed, pitchspeed, yawspeed] = r.f32s::<6>();
                Message::Attitude(Attitude {
                    time_boot_ms,
                    roll,
                    pitch,
                    yaw,
                    rollspeed,
                    pitchspeed,
                    yawspeed,
                })
            }
            id::LOCAL_POSITION_NED => {
                let time_boot_ms = r.u32();
                let [x, y, z, vx, vy, vz] = r.f32s::<6>();
                Message::LocalPositionNed(LocalPositionNed {
                    time_boot_ms,
                    x,
                    y,
                    z,
                    vx,
                    vy,
                    vz,
                })
            }
            id::HIGHRES_IMU => {
                let time_usec = r.u64();
                let acc = r.f32s::<3>();
                let gyro = r.f32s::<3>();
                let _rest = r.f32s::<7>();
                let _fields = r.u16();
                Message::HighresImu(HighresImu {
                    time_usec,
                    acc,
                    gyro,
                })
            }
            id::STATUSTEXT => {
                let severity = r.u8();
                let text = r.take::<50>();
                let n = text.iter().position(|&c| c == 0).unwrap_or(50);
                Message::StatusText(StatusText {
                    severity,
                    text: String::from_utf8_lossy(&text[..n]).into_owned(),
                })
            }
            id::SET_POSITION_TARGET_LOCAL_NED => {
                let time_boot_ms = r.u32();
                let [x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate] = r.f32s::<11>();
                Message::SetPositionTargetLocalNed(Box::new(SetPositionTargetLocalNed {
                    time_boot_ms,
                    x,
                    y,
                    z,
                    vx,
                    vy,
                    vz,
                    afx,
                    afy,
                    afz,
                    yaw,
                    yaw_rate,
                    type_mask: r.u16(),
                    target_system: r.u8(),
                    target_component: r.u8(),
                    coordinate_frame: r.u8(),
                }))
            }
            id::COMMAND_LONG => {
                let params = r.f32s::<7>();
                Message::CommandLong(CommandLong {
                    params,
                    command: r.u16(),
                    target_system: r.u8(),
                    target_component: r.u8(),
                    confirmation: r.u8(),
                })
            }
            id::COMMAND_ACK => Message::CommandAck(CommandAck {
                command: r.u16(),
                result: r.u8(),
            }),
            _ => return None,
        })
    }
}
