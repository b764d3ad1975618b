//! Simulator recordings: what one simulated run produced, all timestamped, and its
//! folder format — written as the run goes ([`RecordingWriter`]), or collected in memory
//! ([`Recording`]); the simulator's runner streams its [`RunRecord`]s into either.
//!
//! # Format (a recording folder)
//!
//! JSON Lines files, one JSON object a line, times as integer nanoseconds on the
//! simulated clock (`t_ns`), positions in metres, angles in radians, quaternions as
//! `[w, x, y, z]`. World frame: x forward, y right, z down (the body at the start pose);
//! `ref` = camera 0. `poses.jsonl` and `truth.jsonl` have the one layout every command
//! writes (`kestrel track`, `kestrel render`: [`PoseLine`], [`TruthLine`]), so the tools
//! that read a tracked or rendered folder read a simulated run too.
//!
//! | file | one line per | keys |
//! |---|---|---|
//! | `meta.json` | (one object) | `format` (= "kestrel-sim-recording/2"), `scenario`, `seed`, `duration_s`, `fps`, `table`, `cameras`, `markers`, `true_ref_from_world` {`position_m`, `quaternion_wxyz`}, `summary` (with `end`: [`RunEnd`]) |
//! | `state.jsonl` | recorded 1 kHz tick | `t_ns`, `position_m`, `velocity_m_s`, `quaternion_wxyz` (world_from_body), `yaw_pitch_roll_rad`, `rate_rad_s` (body), `rotor_rad_s` [front, right, back, left], `battery_v`, `external_force_n` (world: pushes + gusts), `estimate_bias_rad` [roll, pitch] |
//! | `imu.jsonl` | recorded tick | `t_ns`, `seq`, `gyro_rad_s`, `accel_m_s2`, `attitude_rad` [roll, pitch, yaw] (black-box estimate) |
//! | `commands.jsonl` | recorded tick | `t_ns`, `roll_rad`, `pitch_rad`, `yaw_rate_rad_s`, `thrust_n` |
//! | `estimates.jsonl` | tick where the controller reports one | `t_ns`, `position_m`, `velocity_m_s`, `yaw_rad` |
//! | `detections.jsonl` | camera frame | `t_ns` (capture), `camera`, `seq`, `t_delivered_ns`, `blobs` [{`marker`, `center_px`, `radius_px`, `pixel_count`, `roundness`, `recovered`}] |
//! | `poses.jsonl` | frame set | [`PoseLine`] in the camera frame of reference (`ref_from_body`), as `kestrel track` writes it |
//! | `truth.jsonl` | frame set | [`TruthLine`]: the true `ref_from_body` at mid-exposure and each marker's projection, as `kestrel render` writes it |
//! | `link.jsonl` | message sent to the vehicle | `t_capture_ns`, `t_sent_ns`, `t_arrival_ns` (null = lost), `world_from_body` {`position_m`, `quaternion_wxyz`} (the pose sent; absent: none), `setpoint_m`, `setpoint_yaw_rad` |
//!
//! Same scenario and seed → byte-identical files.

use crate::jsonl::{PoseLine, TruthLine, parse_jsonl};
use crate::{IoError, fs_err};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Format tag written in `meta.json`.
pub const FORMAT: &str = "kestrel-sim-recording/2";

/// File names of a recording folder: `meta.json`, then the JSON Lines files in the order
/// of [`Recording::to_files`].
pub const FILES: [&str; 9] = [
    "meta.json",
    "state.jsonl",
    "imu.jsonl",
    "commands.jsonl",
    "estimates.jsonl",
    "detections.jsonl",
    "poses.jsonl",
    "truth.jsonl",
    "link.jsonl",
];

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
    /// How the run ended (a recording cut short before its end reads as completed).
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

impl std::fmt::Display for RunEnd {
    /// One sentence for people: how the run ended.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            RunEnd::Completed => write!(f, "the run completed"),
            RunEnd::Landed {
                t_s,
                touchdown_m_s,
                battery_land_s: Some(t_land),
            } => write!(
                f,
                "the battery reached the land level at {t_land:.1} s and the low-battery \
                 failsafe landed the vehicle at {t_s:.1} s (touch-down {touchdown_m_s:.2} m/s)"
            ),
            RunEnd::Landed {
                t_s,
                touchdown_m_s,
                battery_land_s: None,
            } => write!(
                f,
                "the vehicle landed at {t_s:.1} s (touch-down {touchdown_m_s:.2} m/s)"
            ),
            RunEnd::Crashed { t_s, impact_m_s } => write!(
                f,
                "the vehicle crashed into the floor at {t_s:.1} s ({impact_m_s:.2} m/s)"
            ),
            RunEnd::LeftFlightVolume { t_s, position_m: p } => write!(
                f,
                "the vehicle left the flight volume at {t_s:.1} s (at x {:.2}, y {:.2}, z {:.2} m \
                 from the start, z down)",
                p[0], p[1], p[2]
            ),
        }
    }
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

/// `state.jsonl`: the true vehicle state at one recorded tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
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

/// One blob in `detections.jsonl`: the recording crate's record (the same fields as
/// its `/kestrel/detections` messages).
pub use kestrel_record::BlobRecord;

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

/// `link.jsonl`: one message the ground station sent to the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinkRecord {
    /// Capture time of the frame set behind the message, ns.
    pub t_capture_ns: u64,
    /// Send time, ns.
    pub t_sent_ns: u64,
    /// Arrival time at the vehicle, ns (`None` = lost).
    pub t_arrival_ns: Option<u64>,
    /// The tracked pose sent, in the world frame (`None`: the message carried none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_body: Option<PoseJson>,
    /// Setpoint position, world, m.
    pub setpoint_m: [f64; 3],
    /// Setpoint yaw, rad.
    pub setpoint_yaw_rad: f64,
}

/// One record of a run, in the order the runner produces them.
#[derive(Debug, Clone, PartialEq)]
pub enum RunRecord {
    /// A `state.jsonl` line.
    State(StateRecord),
    /// An `imu.jsonl` line.
    Imu(ImuRecord),
    /// A `commands.jsonl` line.
    Command(CommandRecord),
    /// An `estimates.jsonl` line.
    Estimate(EstimateRecord),
    /// A `detections.jsonl` line.
    Detection(DetectionRecord),
    /// A `poses.jsonl` line.
    Pose(Box<PoseLine>),
    /// A `truth.jsonl` line.
    Truth(Box<TruthLine>),
    /// A `link.jsonl` line.
    Link(LinkRecord),
}

impl RunRecord {
    /// Index into [`FILES`] of the file this record goes to.
    fn file(&self) -> usize {
        match self {
            RunRecord::State(_) => 1,
            RunRecord::Imu(_) => 2,
            RunRecord::Command(_) => 3,
            RunRecord::Estimate(_) => 4,
            RunRecord::Detection(_) => 5,
            RunRecord::Pose(_) => 6,
            RunRecord::Truth(_) => 7,
            RunRecord::Link(_) => 8,
        }
    }

    fn to_json(&self) -> Result<String, serde_json::Error> {
        match self {
            RunRecord::State(r) => serde_json::to_string(r),
            RunRecord::Imu(r) => serde_json::to_string(r),
            RunRecord::Command(r) => serde_json::to_string(r),
            RunRecord::Estimate(r) => serde_json::to_string(r),
            RunRecord::Detection(r) => serde_json::to_string(r),
            RunRecord::Pose(r) => serde_json::to_string(r),
            RunRecord::Truth(r) => serde_json::to_string(r),
            RunRecord::Link(r) => serde_json::to_string(r),
        }
    }
}

/// A whole recording in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// `meta.json`.
    pub meta: Meta,
    /// `state.jsonl`.
    pub state: Vec<StateRecord>,
    /// `imu.jsonl`.
    pub imu: Vec<ImuRecord>,
    /// `commands.jsonl`.
    pub commands: Vec<CommandRecord>,
    /// `estimates.jsonl`.
    pub estimates: Vec<EstimateRecord>,
    /// `detections.jsonl`.
    pub detections: Vec<DetectionRecord>,
    /// `poses.jsonl`.
    pub poses: Vec<PoseLine>,
    /// `truth.jsonl`.
    pub truth: Vec<TruthLine>,
    /// `link.jsonl`.
    pub link: Vec<LinkRecord>,
}

impl Recording {
    /// An empty recording of the run `meta` describes.
    pub fn new(meta: Meta) -> Self {
        Recording {
            meta,
            state: Vec::new(),
            imu: Vec::new(),
            commands: Vec::new(),
            estimates: Vec::new(),
            detections: Vec::new(),
            poses: Vec::new(),
            truth: Vec::new(),
            link: Vec::new(),
        }
    }

    /// The records in the order the files hold them (file by file).
    fn records(&self) -> impl Iterator<Item = RunRecord> + '_ {
        let s = self.state.iter().copied().map(RunRecord::State);
        let i = self.imu.iter().copied().map(RunRecord::Imu);
        let c = self.commands.iter().copied().map(RunRecord::Command);
        let e = self.estimates.iter().copied().map(RunRecord::Estimate);
        let d = self.detections.iter().cloned().map(RunRecord::Detection);
        let p = self
            .poses
            .iter()
            .map(|l| RunRecord::Pose(Box::new(l.clone())));
        let t = self
            .truth
            .iter()
            .map(|l| RunRecord::Truth(Box::new(l.clone())));
        let l = self.link.iter().copied().map(RunRecord::Link);
        s.chain(i)
            .chain(c)
            .chain(e)
            .chain(d)
            .chain(p)
            .chain(t)
            .chain(l)
    }

    /// The contents of every file of the recording folder: `(file name, text)`, in the
    /// order of [`FILES`] — what [`RecordingWriter`] writes for the same records.
    pub fn to_files(&self) -> Result<Vec<(&'static str, String)>, IoError> {
        let mut w = RecordingWriter::in_memory();
        w.begin(&self.meta)?;
        for r in self.records() {
            w.write(&r)?;
        }
        w.finish(&self.meta)?;
        let meta = w.meta_text.take().unwrap_or_default();
        let mut out = vec![(FILES[0], meta)];
        for (k, (_, buf)) in w.files.into_iter().enumerate() {
            let text = String::from_utf8(buf).map_err(|e| IoError::Format {
                path: PathBuf::from(FILES[k + 1]),
                message: format!("not UTF-8: {e}"),
            })?;
            out.push((FILES[k + 1], text));
        }
        Ok(out)
    }

    /// Reads a recording back; `read(name)` returns a file's text, `None` when absent
    /// (`meta.json` is required, a missing `.jsonl` file reads as empty). Errors name the
    /// file (as `folder/name` with `folder` given) and the line.
    pub fn from_files(
        folder: &Path,
        read: &mut dyn FnMut(&str) -> Option<String>,
    ) -> Result<Recording, IoError> {
        let meta_path = folder.join(FILES[0]);
        let meta_text = read(FILES[0]).ok_or_else(|| IoError::Missing {
            path: meta_path.clone(),
            what: "meta.json (expected a kestrel sim recording folder)".to_string(),
        })?;
        let meta: Meta = serde_json::from_str(&meta_text).map_err(|e| IoError::Format {
            path: meta_path.clone(),
            message: format!("line {}: {e}", e.line()),
        })?;
        if meta.format != FORMAT {
            return Err(IoError::Format {
                path: meta_path,
                message: format!("format {:?}, expected {FORMAT:?}", meta.format),
            });
        }
        let mut get = |k: usize| {
            let text = read(FILES[k]).unwrap_or_default();
            (text, folder.join(FILES[k]))
        };
        let (s, sp) = get(1);
        let (i, ip) = get(2);
        let (c, cp) = get(3);
        let (e, ep) = get(4);
        let (d, dp) = get(5);
        let (p, pp) = get(6);
        let (t, tp) = get(7);
        let (l, lp) = get(8);
        Ok(Recording {
            meta,
            state: parse_jsonl(&sp, &s)?,
            imu: parse_jsonl(&ip, &i)?,
            commands: parse_jsonl(&cp, &c)?,
            estimates: parse_jsonl(&ep, &e)?,
            detections: parse_jsonl(&dp, &d)?,
            poses: parse_jsonl(&pp, &p)?,
            truth: parse_jsonl(&tp, &t)?,
            link: parse_jsonl(&lp, &l)?,
        })
    }

    /// Reads a recording folder.
    pub fn read(dir: &Path) -> Result<Recording, IoError> {
        let mut failed: Option<IoError> = None;
        let rec = Recording::from_files(dir, &mut |name| {
            let p = dir.join(name);
            match std::fs::read_to_string(&p) {
                Ok(t) => Some(t),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => {
                    failed.get_or_insert(fs_err(&p)(e));
                    None
                }
            }
        });
        match failed {
            Some(e) => Err(e),
            None => rec,
        }
    }

    /// Appends one record to its file's list.
    pub fn push(&mut self, record: RunRecord) {
        match record {
            RunRecord::State(r) => self.state.push(r),
            RunRecord::Imu(r) => self.imu.push(r),
            RunRecord::Command(r) => self.commands.push(r),
            RunRecord::Estimate(r) => self.estimates.push(r),
            RunRecord::Detection(r) => self.detections.push(r),
            RunRecord::Pose(r) => self.poses.push(*r),
            RunRecord::Truth(r) => self.truth.push(*r),
            RunRecord::Link(r) => self.link.push(r),
        }
    }

    /// The true `world_from_body` of a `truth.jsonl` line (its `ref_from_body` seen from
    /// the true start pose).
    pub fn true_world_from_body(&self, truth: &TruthLine) -> Isometry3<f64> {
        self.meta.true_ref_from_world.to_iso().inverse() * truth.ref_from_body()
    }
}

/// Writes a recording folder as the run goes: each record is one line appended to its
/// file (buffered), so memory does not grow with the run; `meta.json` is written when the
/// run begins and again, atomically, with the summary when it ends (a run cut short
/// leaves a readable folder whose summary reads as not run).
pub struct RecordingWriter<W: Write> {
    dir: Option<PathBuf>,
    files: Vec<(PathBuf, W)>,
    meta_text: Option<String>,
}

impl RecordingWriter<std::io::BufWriter<std::fs::File>> {
    /// Creates `dir` if needed and its JSON Lines files (replacing any there).
    pub fn create(dir: &Path) -> Result<Self, IoError> {
        std::fs::create_dir_all(dir).map_err(fs_err(dir))?;
        let mut files = Vec::with_capacity(FILES.len() - 1);
        for name in &FILES[1..] {
            let p = dir.join(name);
            let f = std::fs::File::create(&p).map_err(fs_err(&p))?;
            files.push((p, std::io::BufWriter::with_capacity(1 << 16, f)));
        }
        Ok(RecordingWriter {
            dir: Some(dir.to_path_buf()),
            files,
            meta_text: None,
        })
    }
}

impl RecordingWriter<Vec<u8>> {
    /// A writer into memory buffers (what [`Recording::to_files`] uses).
    pub fn in_memory() -> Self {
        RecordingWriter {
            dir: None,
            files: FILES[1..]
                .iter()
                .map(|n| (PathBuf::from(n), Vec::new()))
                .collect(),
            meta_text: None,
        }
    }
}

impl<W: Write> RecordingWriter<W> {
    fn write_meta(&mut self, meta: &Meta) -> Result<(), IoError> {
        let text = serde_json::to_string_pretty(meta).map_err(|e| IoError::Format {
            path: PathBuf::from(FILES[0]),
            message: format!("cannot serialise: {e}"),
        })? + "\n";
        if let Some(dir) = &self.dir {
            crate::write_atomic(&dir.join(FILES[0]), text.as_bytes())?;
        }
        self.meta_text = Some(text);
        Ok(())
    }
}

impl<W: Write> RecordingWriter<W> {
    /// The run starts: `meta.json` without its summary.
    pub fn begin(&mut self, meta: &Meta) -> Result<(), IoError> {
        self.write_meta(meta)
    }

    /// One record: a line appended to its file.
    pub fn write(&mut self, record: &RunRecord) -> Result<(), IoError> {
        let k = record.file() - 1;
        let Some((path, w)) = self.files.get_mut(k) else {
            return Ok(());
        };
        let line = record.to_json().map_err(|e| IoError::Format {
            path: path.clone(),
            message: format!("cannot serialise: {e}"),
        })?;
        w.write_all(line.as_bytes())
            .and_then(|()| w.write_all(b"\n"))
            .map_err(fs_err(path))
    }

    /// The run has ended: the files flushed, `meta.json` rewritten with the summary.
    pub fn finish(&mut self, meta: &Meta) -> Result<(), IoError> {
        for (path, w) in &mut self.files {
            w.flush().map_err(fs_err(path))?;
        }
        self.write_meta(meta)
    }
}
