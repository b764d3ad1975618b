//! Recordings: what one simulated run produced, all timestamped, and its file format.
//!
//! # Format (a recording folder)
//!
//! JSON Lines files, one JSON object a line, times as integer nanoseconds on the
//! simulated clock (`t_ns`), positions in metres, angles in radians, quaternions as
//! `[w, x, y, z]`. World frame: x forward, y right, z down (the body at the start pose);
//! `ref` = camera 0.
//!
//! | file | one line per | keys |
//! |---|---|---|
//! | `meta.json` | (one object) | `format` (= "kestrel-sim-recording/1"), `scenario`, `seed`, `duration_s`, `fps`, `cameras`, `markers`, `true_ref_from_world` {`position_m`, `quaternion_wxyz`}, `summary` (with `end`: [`RunEnd`]) |
//! | `truth.jsonl` | recorded 1 kHz tick | `t_ns`, `position_m`, `velocity_m_s`, `quaternion_wxyz` (world_from_body), `yaw_pitch_roll_rad`, `rate_rad_s` (body), `rotor_rad_s` [front, right, back, left], `battery_v`, `external_force_n` (world: pushes + gusts), `estimate_bias_rad` [roll, pitch] |
//! | `imu.jsonl` | recorded tick | `t_ns`, `seq`, `gyro_rad_s`, `accel_m_s2`, `attitude_rad` [roll, pitch, yaw] (black-box estimate) |
//! | `commands.jsonl` | recorded tick | `t_ns`, `roll_rad`, `pitch_rad`, `yaw_rate_rad_s`, `thrust_n` |
//! | `estimates.jsonl` | tick where the controller reports one | `t_ns`, `position_m`, `velocity_m_s`, `yaw_rad` |
//! | `detections.jsonl` | camera frame | `t_ns` (capture), `camera`, `seq`, `t_delivered_ns`, `blobs` [{`marker`, `center_px`, `radius_px`, `pixel_count`, `roundness`, `recovered`}] |
//! | `poses.jsonl` | frame set (all cameras at one capture time) | `t_capture_ns`, `t_sent_ns`, `seq`, `valid`, `reason` (when invalid), `ref_from_body` and `world_from_body` {`position_m`, `quaternion_wxyz`} (when valid), `residual_m`, `markers_used`, `true_world_from_body` |
//! | `link.jsonl` | message sent to the vehicle | `t_capture_ns`, `t_sent_ns`, `t_arrival_ns` (null = lost), `has_pose`, `setpoint_m`, `setpoint_yaw_rad` |
//!
//! [`Recording::to_files`] produces the files' contents; [`Recording::from_files`] reads
//! them back. Same scenario and seed → byte-identical files.

use crate::SimError;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Format tag written in `meta.json`.
pub const FORMAT: &str = "kestrel-sim-recording/1";

/// A rigid transform as stored in the files.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// Translation, metres.
    pub position_m: [f64; 3],
    /// Rotation as a unit quaternion `[w, x, y, z]`.
    pub quaternion_wxyz: [f64; 4],
}

impl PoseJson {
    /// From an isometry.
    pub fn from_iso(p: &Isometry3<f64>) -> Self {
        let q = p.rotation.quaternion();
        PoseJson {
            position_m: p.translation.vector.into(),
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
        }
    }
    /// To an isometry (the quaternion is renormalised).
    pub fn to_iso(&self) -> Isometry3<f64> {
        let [w, x, y, z] = self.quaternion_wxyz;
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.position_m)),
            UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
        )
    }
}

/// Summary figures of a run (also in `meta.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Camera frames rendered (all cameras).
    pub frames_rendered: u64,
    /// Frame sets processed by the tracker.
    pub frame_sets: u64,
    /// Frame sets that gave a valid pose.
    pub poses_valid: u64,
    /// Link messages sent.
    pub link_sent: u64,
    /// Link messages lost.
    pub link_lost: u64,
    /// How the run ended (older recordings without it read as completed).
    #[serde(default)]
    pub end: RunEnd,
}

/// How a run ended (`summary.end` in `meta.json`, tagged by `kind`; times in seconds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RunEnd {
    /// It ran for the scenario's whole duration.
    #[default]
    Completed,
    /// The vehicle touched down gently and rested on the floor: the run ends
    /// (`battery_land_s`: when the low-battery failsafe began the landing, if it did).
    Landed {
        /// Time of the touch-down, s.
        t_s: f64,
        /// Touch-down speed, m/s (the hardest one, if it bounced or touched before).
        touchdown_m_s: f64,
        /// When the low-battery landing began, s.
        battery_land_s: Option<f64>,
    },
    /// The vehicle hit the floor faster than the crash speed.
    Crashed {
        /// Time of the impact, s.
        t_s: f64,
        /// Impact speed, m/s.
        impact_m_s: f64,
    },
    /// The vehicle left the scenario's flight volume (a fly-away).
    LeftFlightVolume {
        /// Time it crossed the boundary, s.
        t_s: f64,
        /// Its world position then, m.
        position_m: [f64; 3],
    },
}

/// One camera of the rig, as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraMeta {
    /// Name.
    pub name: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `[fx, fy, cx, cy]`, pixels.
    pub fx_fy_cx_cy: [f64; 4],
    /// `cam_from_ref`.
    pub cam_from_ref: PoseJson,
}

/// `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// [`FORMAT`].
    pub format: String,
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Duration, seconds.
    pub duration_s: f64,
    /// Frame rate, FPS.
    pub fps: f64,
    /// Whether this was a positioning-table run.
    pub table: bool,
    /// The rig's cameras.
    pub cameras: Vec<CameraMeta>,
    /// Marker names in body order.
    pub markers: Vec<String>,
    /// The true start pose seen from camera 0.
    pub true_ref_from_world: PoseJson,
    /// Summary figures.
    pub summary: Summary,
}

/// `truth.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthRecord {
    /// Time, ns.
    pub t_ns: u64,
    /// Position, world, m.
    pub position_m: [f64; 3],
    /// Velocity, world, m/s.
    pub velocity_m_s: [f64; 3],
    /// world_from_body `[w, x, y, z]`.
    pub quaternion_wxyz: [f64; 4],
    /// ZYX yaw, pitch, roll, rad.
    pub yaw_pitch_roll_rad: [f64; 3],
    /// Body rates, rad/s.
    pub rate_rad_s: [f64; 3],
    /// Rotor speeds, rad/s.
    pub rotor_rad_s: [f64; 4],
    /// Battery voltage, V.
    pub battery_v: f64,
    /// External force (pushes + gusts), world, N.
    pub external_force_n: [f64; 3],
    /// Black-box roll/pitch estimate bias, rad.
    pub estimate_bias_rad: [f64; 2],
}

/// `imu.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuRecord {
    /// Time, ns.
    pub t_ns: u64,
    /// Sequence number.
    pub seq: u64,
    /// Gyro, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Accelerometer, m/s².
    pub accel_m_s2: [f64; 3],
    /// Black-box estimate [roll, pitch, yaw], rad.
    pub attitude_rad: [f64; 3],
}

/// `commands.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    /// Time, ns.
    pub t_ns: u64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// Thrust, N.
    pub thrust_n: f64,
}

/// `estimates.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimateRecord {
    /// Time, ns.
    pub t_ns: u64,
    /// Position, world, m.
    pub position_m: [f64; 3],
    /// Velocity, world, m/s.
    pub velocity_m_s: [f64; 3],
    /// Yaw, rad.
    pub yaw_rad: f64,
}

/// One blob in `detections.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlobRecord {
    /// Marker index.
    pub marker: usize,
    /// Centre (u, v), pixels.
    pub center_px: [f64; 2],
    /// Radius, pixels.
    pub radius_px: f64,
    /// Hits.
    pub pixel_count: u32,
    /// Roundness.
    pub roundness: f64,
    /// From occlusion recovery.
    pub recovered: bool,
}

/// `detections.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// Capture time, ns.
    pub t_ns: u64,
    /// Camera index.
    pub camera: usize,
    /// Frame sequence number.
    pub seq: u64,
    /// Time the frame reached the ground station, ns.
    pub t_delivered_ns: u64,
    /// Blobs.
    pub blobs: Vec<BlobRecord>,
}

/// `poses.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Capture time, ns.
    pub t_capture_ns: u64,
    /// Time the ground station sent the result, ns.
    pub t_sent_ns: u64,
    /// Frame-set sequence number.
    pub seq: u64,
    /// Whether tracking gave a pose.
    pub valid: bool,
    /// Why not, when invalid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Tracked pose in the reference frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ref_from_body: Option<PoseJson>,
    /// Tracked pose in the world frame (as the ground station computes it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_body: Option<PoseJson>,
    /// Residual, m.
    #[serde(default)]
    pub residual_m: f64,
    /// Markers used.
    #[serde(default)]
    pub markers_used: Vec<usize>,
    /// The true pose at capture time (mid-exposure).
    pub true_world_from_body: PoseJson,
}

/// `link.jsonl`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkRecord {
    /// Capture time of the pose in the message, ns.
    pub t_capture_ns: u64,
    /// Send time, ns.
    pub t_sent_ns: u64,
    /// Arrival time at the vehicle, ns (`None` = lost).
    pub t_arrival_ns: Option<u64>,
    /// Whether the message carried a pose.
    pub has_pose: bool,
    /// Setpoint position, world, m.
    pub setpoint_m: [f64; 3],
    /// Setpoint yaw, rad.
    pub setpoint_yaw_rad: f64,
}

/// A whole recording in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// `meta.json`.
    pub meta: Meta,
    /// `truth.jsonl`.
    pub truth: Vec<TruthRecord>,
    /// `imu.jsonl`.
    pub imu: Vec<ImuRecord>,
    /// `commands.jsonl`.
    pub commands: Vec<CommandRecord>,
    /// `estimates.jsonl`.
    pub estimates: Vec<EstimateRecord>,
    /// `detections.jsonl`.
    pub detections: Vec<DetectionRecord>,
    /// `poses.jsonl`.
    pub poses: Vec<PoseRecord>,
    /// `link.jsonl`.
    pub link: Vec<LinkRecord>,
}

fn jsonl<T: Serialize>(file: &str, rows: &[T]) -> Result<String, SimError> {
    let mut out = String::with_capacity(rows.len() * 128);
    for (i, r) in rows.iter().enumerate() {
        let line = serde_json::to_string(r).map_err(|e| SimError::RecordingParse {
            file: file.to_string(),
            line: i + 1,
            message: format!("cannot serialise: {e}"),
        })?;
        out.push_str(&line);
        out.push('\n');
    }
    Ok(out)
}

fn parse_jsonl<T: for<'de> Deserialize<'de>>(file: &str, text: &str) -> Result<Vec<T>, SimError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| SimError::RecordingParse {
                file: file.to_string(),
                line: i + 1,
                message: e.to_string(),
            })
        })
        .collect()
}

/// File names of a recording folder, in the order [`Recording::to_files`] returns them.
pub const FILES: [&str; 8] = [
    "meta.json",
    "truth.jsonl",
    "imu.jsonl",
    "commands.jsonl",
    "estimates.jsonl",
    "detections.jsonl",
    "poses.jsonl",
    "link.jsonl",
];

impl Recording {
    /// The contents of every file of the recording folder: `(file name, text)`.
    pub fn to_files(&self) -> Result<Vec<(&'static str, String)>, SimError> {
        let meta =
            serde_json::to_string_pretty(&self.meta).map_err(|e| SimError::RecordingParse {
                file: FILES[0].to_string(),
                line: 0,
                message: format!("cannot serialise: {e}"),
            })? + "\n";
        Ok(vec![
            (FILES[0], meta),
            (FILES[1], jsonl(FILES[1], &self.truth)?),
            (FILES[2], jsonl(FILES[2], &self.imu)?),
            (FILES[3], jsonl(FILES[3], &self.commands)?),
            (FILES[4], jsonl(FILES[4], &self.estimates)?),
            (FILES[5], jsonl(FILES[5], &self.detections)?),
            (FILES[6], jsonl(FILES[6], &self.poses)?),
            (FILES[7], jsonl(FILES[7], &self.link)?),
        ])
    }

    /// Reads a recording back; `read(name)` returns a file's text, `None` when absent
    /// (`meta.json` is required, a missing `.jsonl` file reads as empty).
    pub fn from_files(read: &mut dyn FnMut(&str) -> Option<String>) -> Result<Recording, SimError> {
        let meta_text = read(FILES[0]).ok_or_else(|| SimError::RecordingParse {
            file: FILES[0].to_string(),
            line: 0,
            message: "missing (expected a kestrel sim recording folder)".to_string(),
        })?;
        let meta: Meta =
            serde_json::from_str(&meta_text).map_err(|e| SimError::RecordingParse {
                file: FILES[0].to_string(),
                line: e.line(),
                message: e.to_string(),
            })?;
        if meta.format != FORMAT {
            return Err(SimError::RecordingParse {
                file: FILES[0].to_string(),
                line: 0,
                message: format!("format {:?}, expected {FORMAT:?}", meta.format),
            });
        }
        let mut get = |f: &str| read(f).unwrap_or_default();
        Ok(Recording {
            meta,
            truth: parse_jsonl(FILES[1], &get(FILES[1]))?,
            imu: parse_jsonl(FILES[2], &get(FILES[2]))?,
            commands: parse_jsonl(FILES[3], &get(FILES[3]))?,
            estimates: parse_jsonl(FILES[4], &get(FILES[4]))?,
            detections: parse_jsonl(FILES[5], &get(FILES[5]))?,
            poses: parse_jsonl(FILES[6], &get(FILES[6]))?,
            link: parse_jsonl(FILES[7], &get(FILES[7]))?,
        })
    }

    /// The true world position at `t_ns` (nearest recorded tick at or before it).
    pub fn truth_at(&self, t_ns: u64) -> Option<&TruthRecord> {
        let i = self.truth.partition_point(|r| r.t_ns <= t_ns);
        i.checked_sub(1).map(|i| &self.truth[i])
    }
}
