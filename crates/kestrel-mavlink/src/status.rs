//! The vehicle's side read back: its heartbeat (armed, mode), attitude, local position,
//! IMU and status texts, for the CLI's status line.

use crate::messages::{
    Attitude, Heartbeat, HighresImu, LocalPositionNed, MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED, StatusText,
};

/// Status texts kept.
pub const STATUS_TEXTS_KEPT: usize = 8;

/// The last heartbeat of the vehicle (a sender whose autopilot is not
/// `MAV_AUTOPILOT_INVALID`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VehicleHeartbeat {
    /// The vehicle's system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
    /// The message.
    pub heartbeat: Heartbeat,
}

impl VehicleHeartbeat {
    /// Whether the vehicle says it is armed (`MAV_MODE_FLAG_SAFETY_ARMED`).
    pub fn armed(&self) -> bool {
        self.heartbeat.base_mode & MAV_MODE_FLAG_SAFETY_ARMED != 0
    }

    /// The flight mode's name: PX4's main/sub mode, ArduCopter's mode numbers, else the
    /// number.
    pub fn mode(&self) -> String {
        let hb = &self.heartbeat;
        if hb.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 0 {
            return format!("base mode {:#04x}", hb.base_mode);
        }
        match hb.autopilot {
            MAV_AUTOPILOT_PX4 => px4_mode(hb.custom_mode),
            // Multicopters: quadrotor, coaxial, hexarotor, octorotor, tricopter, dodecarotor.
            MAV_AUTOPILOT_ARDUPILOTMEGA if matches!(hb.mav_type, 2..=4 | 13..=15 | 29) => {
                copter_mode(hb.custom_mode)
            }
            _ => format!("mode {}", hb.custom_mode),
        }
    }
}

fn px4_mode(custom_mode: u32) -> String {
    let main = (custom_mode >> 16) & 0xFF;
    let sub = (custom_mode >> 24) & 0xFF;
    let name = match (main, sub) {
        (1, _) => "MANUAL",
        (2, _) => "ALTCTL",
        (3, _) => "POSCTL",
        (4, 1) => "AUTO.READY",
        (4, 2) => "AUTO.TAKEOFF",
        (4, 3) => "AUTO.LOITER",
        (4, 4) => "AUTO.MISSION",
        (4, 5) => "AUTO.RTL",
        (4, 6) => "AUTO.LAND",
        (4, 8) => "AUTO.FOLLOW_TARGET",
        (4, 9) => "AUTO.PRECLAND",
        (4, _) => "AUTO",
        (5, _) => "ACRO",
        (6, _) => "OFFBOARD",
        (7, _) => "STABILIZED",
        _ => return format!("PX4 mode {main}.{sub}"),
    };
    name.to_string()
}

fn copter_mode(custom_mode: u32) -> String {
    let name = match custom_mode {
        0 => "STABILIZE",
        1 => "ACRO",
        2 => "ALT_HOLD",
        3 => "AUTO",
        4 => "GUIDED",
        5 => "LOITER",
        6 => "RTL",
        7 => "CIRCLE",
        9 => "LAND",
        11 => "DRIFT",
        13 => "SPORT",
        14 => "FLIP",
        15 => "AUTOTUNE",
        16 => "POSHOLD",
        17 => "BRAKE",
        18 => "THROW",
        20 => "GUIDED_NOGPS",
        21 => "SMART_RTL",
        n => return format!("copter mode {n}"),
    };
    name.to_string()
}

/// What the vehicle told us, latest first where it matters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VehicleStatus {
    /// Its last heartbeat.
    pub heartbeat: Option<VehicleHeartbeat>,
    /// Heartbeats received from it.
    pub heartbeats: u64,
    /// Its last `ATTITUDE`.
    pub attitude: Option<Attitude>,
    /// Its last `LOCAL_POSITION_NED`.
    pub local_position: Option<LocalPositionNed>,
    /// Its last `HIGHRES_IMU`.
    pub imu: Option<HighresImu>,
    /// Its last [`STATUS_TEXTS_KEPT`] status texts, oldest first.
    pub status_texts: Vec<StatusText>,
}

impl VehicleStatus {
    /// Adds a status text, keeping the last [`STATUS_TEXTS_KEPT`].
    pub fn push_text(&mut self, t: StatusText) {
        self.status_texts.push(t);
        if self.status_texts.len() > STATUS_TEXTS_KEPT {
            self.status_texts.remove(0);
        }
    }

    /// One line for a terminal: armed, mode, position, attitude, the last text.
    pub fn line(&self) -> String {
        let mut parts = Vec::new();
        match &self.heartbeat {
            Some(hb) => parts.push(format!(
                "vehicle {}: {} {}",
                hb.system_id,
                if hb.armed() { "ARMED" } else { "disarmed" },
                hb.mode()
            )),
            None => parts.push("no vehicle heartbeat".to_string()),
        }
        if let Some(p) = &self.local_position {
            parts.push(format!("pos {:.2} {:.2} {:.2} m", p.x, p.y, p.z));
        }
        if let Some(a) = &self.attitude {
            parts.push(format!(
                "rpy {:.1} {:.1} {:.1} deg",
                a.roll.to_degrees(),
                a.pitch.to_degrees(),
                a.yaw.to_degrees()
            ));
        }
        if let Some(t) = self.status_texts.last() {
            parts.push(format!("\"{}\"", t.text));
        }
        parts.join(" | ")
    }
}
