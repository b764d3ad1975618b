//! Scenarios: everything one simulated run needs, read from TOML.
//!
//! Every section is optional except `name` and `duration_s`; a missing key takes the
//! default documented on its field; an unknown key is an error naming it. Angles in
//! files are degrees (`*_deg`), everything else SI.
//!
//! ```toml
//! name = "hover"
//! duration_s = 40.0
//! seed = 1
//! world_origin = "first_pose"      # or "rig": the ground station's ref_from_world
//!
//! [rig]                            # the paper's rig (defaults shown)
//! baseline_m = 1.4
//! converge_deg = 15.0              # 0 = parallel optical axes
//! hfov_deg = 60.0
//! fps = 15.0
//! distortion = [0.0, 0.0, 0.0, 0.0, 0.0]   # k1 k2 p1 p2 k3, every camera
//! calib_focal_std_pct = 0.0        # calibration error the tracker works with
//! calib_center_std_px = 0.0        # (the renderer always uses the true rig)
//! calib_rotation_std_deg = 0.0
//! calib_translation_std_mm = 0.0
//!
//! [camera]                         # capture and rendering
//! model = "webcam"                 # or "ideal": crate::render::CameraPreset
//! exposure_ms = 8.0
//! exposure_samples = 3             # poses sampled over the exposure (motion blur)
//! noise = true                     # sensor read + shot noise
//! occlusion = true                 # booms, motors and hub hide markers
//! yuyv = false                     # YUYV 4:2:2 frames instead of RGB
//! clutter = 0                      # similar-coloured distractors per camera
//! blur_sigma_px = 0.0              # defocus
//! supersample = 2                  # edge rays per pixel side
//! blur_min_px = 0.25               # render sub-exposures only above this smear
//! capture_skew_ms = 16.7           # camera k captures k × this after camera 0
//!                                  # (default: frame interval / (2 × cameras); 0 = in sync)
//!
//! [start]                          # where the start pose (= world origin) sits
//! distance_m = 2.6                 # in front of the baseline centre
//! below_m = 0.3                    # below the cameras
//! lateral_m = 0.0                  # to the right
//! yaw_deg = 0.0                    # heading relative to "facing away from the rig"
//!
//! [vehicle]                        # dynamics::VehicleParams (Hummingbird defaults)
//! payload_kg = 0.0
//! [vehicle.battery]
//! sag_v_per_s = 0.002
//!
//! [imu]                            # imu::ImuConfig
//! [lowlevel]                       # lowlevel::LowLevelConfig
//! bias_std_deg = 0.7
//!
//! [delays]                         # link::DelayModel each; Table I defaults
//! camera = { mean_ms = 53.9, std_ms = 7.8, min_ms = 35.0, max_ms = 75.0 }
//! link = { mean_ms = 27.55, std_ms = 9.4, min_ms = 5.0, max_ms = 48.0 }
//! processing = { mean_ms = 1.5, std_ms = 0.5, min_ms = 0.5, max_ms = 5.0 }
//! link_loss = 0.0
//!
//! [wind]
//! mean_m_s = [0.0, 0.0, 0.0]       # world frame, acts through drag
//! gust_std_n = 0.1                 # Gauss–Markov force per horizontal axis
//! gust_tau_s = 2.0
//! gust_vertical_ratio = 0.5
//!
//! [[push]]                         # F newtons (world frame) for Δt from t
//! t_s = 10.0
//! duration_s = 0.2
//! force_n = [2.0, 0.0, 0.0]
//!
//! [[setpoint]]                     # schedule: hold each key from its t_s on;
//! t_s = 0.0                        # ramp = true interpolates linearly from the
//! position_m = [0.0, 0.0, 0.0]     # previous key instead (ramps, waypoints)
//! yaw_deg = 0.0
//!
//! [flight_volume]                  # the room, metres from the start pose (world origin)
//! floor_m = 1.0                    # floor below the start pose (ground contact)
//! ceiling_m = 2.0                  # ceiling above the start pose
//! radius_m = 3.0                   # horizontal distance from the start pose
//! crash_speed_m_s = 1.0            # touching the floor faster than this is a crash
//!
//! [failsafe]                       # the ground station's low-battery landing
//! battery_land_v = 10.5            # land when the battery falls to this (0 = never)
//! land_speed_m_s = 0.3             # descent rate of the landing setpoint
//!
//! [controller]                     # for `kestrel sim` without a flight controller
//! kind = "pd"                      # "pd" (link-pose PD test double) or "scripted"
//! [[controller.command]]           # scripted: held from t_s on
//! t_s = 0.0
//! roll_deg = 0.0
//! pitch_deg = 0.0
//! yaw_rate_deg_s = 0.0
//! # thrust_n = 4.9                 # default: the nominal vehicle's weight
//!
//! [table]                          # present → positioning-table mode (no flight)
//! distance_m = 2.0                 # rig baseline → table centre
//! path = "rectangle"               # "rectangle", "steps_x", "steps_y", "turn"
//! speed_m_s = 0.1
//! step_m = 0.05
//! dwell_s = 1.0
//! ```

use crate::SimError;
use crate::dynamics::VehicleParams;
use crate::imu::ImuConfig;
use crate::link::DelayModel;
use crate::lowlevel::LowLevelConfig;
use kestrel_types::{Body, Rig, Setpoint};
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

/// The shipped scenarios, embedded so `--scenario NAME` works anywhere.
pub const BUILTIN_SCENARIOS: [(&str, &str); 4] = [
    ("hover", include_str!("../../../scenarios/hover.toml")),
    (
        "disturbance",
        include_str!("../../../scenarios/disturbance.toml"),
    ),
    (
        "trajectory",
        include_str!("../../../scenarios/trajectory.toml"),
    ),
    ("table", include_str!("../../../scenarios/table.toml")),
];

/// The TOML text of a shipped scenario by name.
pub fn builtin_scenario(name: &str) -> Option<&'static str> {
    BUILTIN_SCENARIOS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}

/// How the ground station knows `ref_from_world`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum WorldOrigin {
    /// The first valid tracked pose is the world origin (paper eqs. 15–16).
    #[default]
    FirstPose,
    /// The true start pose is stored in the rig (`Rig::ref_from_world`), as after
    /// `kestrel calibrate --origin`.
    Rig,
}

/// The rig section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigSection {
    /// Distance between the camera centres, metres.
    pub baseline_m: f64,
    /// Inward turn of each camera, degrees (0 = parallel).
    pub converge_deg: f64,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Frame rate of every camera, frames per second.
    pub fps: f64,
    /// Lens distortion `[k1, k2, p1, p2, k3]` of every camera (rendered and known to
    /// the tracker, as after calibration).
    pub distortion: [f64; 5],
    /// Calibration error the tracker works with (the renderer uses the true rig): std of
    /// each camera's relative focal-length error, percent.
    pub calib_focal_std_pct: f64,
    /// Std of the principal-point error, pixels.
    pub calib_center_std_px: f64,
    /// Std of camera 1..N's extrinsic rotation error per axis, degrees.
    pub calib_rotation_std_deg: f64,
    /// Std of camera 1..N's extrinsic translation error per axis, millimetres.
    pub calib_translation_std_mm: f64,
}

impl RigSection {
    /// No calibration error: the tracker works on the true rig (all four `calib_*` 0).
    pub fn exact_calibration(&mut self) {
        self.calib_focal_std_pct = 0.0;
        self.calib_center_std_px = 0.0;
        self.calib_rotation_std_deg = 0.0;
        self.calib_translation_std_mm = 0.0;
    }
}

impl Default for RigSection {
    fn default() -> Self {
        RigSection {
            baseline_m: kestrel_geometry::rigs::PAPER_BASELINE_M,
            converge_deg: kestrel_geometry::rigs::PAPER_CONVERGE_DEG,
            hfov_deg: kestrel_geometry::rigs::PAPER_HFOV_DEG,
            fps: 15.0,
            distortion: [0.0; 5],
            calib_focal_std_pct: 0.0,
            calib_center_std_px: 0.0,
            calib_rotation_std_deg: 0.0,
            calib_translation_std_mm: 0.0,
        }
    }
}

/// The simulator's camera model when a scenario names none: the one place to switch it.
/// A typical USB webcam in MJPEG mode (see `crate::render::CameraPreset::Webcam`);
/// scenarios set `[camera] model = "ideal"` for exact, clean renders.
pub const SIM_CAMERA_MODEL: crate::render::CameraPreset = crate::render::CameraPreset::Webcam;

/// Capture and rendering options (see `crate::render` for the camera model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSection {
    /// The camera model the other keys adjust: `"webcam"` (glow, saturation, Bayer,
    /// vignetting, MJPEG; [`crate::render::RenderConfig::webcam`]) or `"ideal"`.
    pub model: crate::render::CameraPreset,
    /// Exposure time, ms (the pose is sampled over it for motion blur).
    pub exposure_ms: f64,
    /// Number of poses sampled over the exposure (≥ 1; 1 = no motion blur).
    pub exposure_samples: usize,
    /// Sensor noise on (the camera model's read + shot noise) or off.
    pub noise: bool,
    /// The vehicle's own booms, motors and hub occlude the markers.
    pub occlusion: bool,
    /// YUYV 4:2:2 output (as UVC webcams deliver) instead of RGB.
    pub yuyv: bool,
    /// Number of random similar-coloured distractors (clutter) per camera.
    pub clutter: usize,
    /// Gaussian defocus blur σ, pixels (0 = sharp).
    pub blur_sigma_px: f64,
    /// Edge supersampling (rays per pixel side), 1..=16.
    pub supersample: u32,
    /// Render the sub-exposures only when some marker centre moves at least this far
    /// over the exposure, pixels; below it one mid-exposure pose is rendered (a
    /// symmetric smear this short moves a blob's centroid by ≪ 0.01 px, and rendering
    /// one pose instead of `exposure_samples` is that many times cheaper). 0 = always.
    pub blur_min_px: f64,
    /// Camera k captures `k × capture_skew_ms` after camera 0, ms; `0`: all at once, as
    /// hardware-triggered cameras. Free-running USB webcams are not synchronised: each
    /// runs on its own clock, and a live source pairs frames captured up to half a frame
    /// interval apart (`kestrel_capture::PairingConfig`), so that is the range: at most
    /// half the frame interval between the first and the last camera. Default (absent):
    /// the frame interval / (2 × cameras) — for two cameras a quarter of the interval
    /// (16.7 ms at 15 FPS), the mean skew of two free-running webcams, whose phase
    /// difference is uniform and which pairing keeps within half an interval.
    pub capture_skew_ms: Option<f64>,
}

/// The capture skew between consecutive free-running cameras that the simulator
/// assumes when a scenario sets none (see [`CameraSection::capture_skew_ms`]): the frame
/// interval / (2 × cameras), ms.
pub fn default_capture_skew_ms(fps: f64, cameras: usize) -> f64 {
    1000.0 / fps / (2.0 * cameras.max(1) as f64)
}

impl Default for CameraSection {
    fn default() -> Self {
        CameraSection {
            model: SIM_CAMERA_MODEL,
            exposure_ms: 8.0,
            exposure_samples: 3,
            noise: true,
            occlusion: true,
            yuyv: false,
            clutter: 0,
            blur_sigma_px: 0.0,
            supersample: 2,
            blur_min_px: 0.25,
            capture_skew_ms: None,
        }
    }
}

impl CameraSection {
    /// Offsets of the sub-exposures from mid-exposure, seconds:
    /// `(k + ½)/N · T − T/2` (as the renderer expects).
    pub fn sub_exposure_offsets_s(&self) -> Vec<f64> {
        let n = self.exposure_samples.max(1);
        let t = self.exposure_ms * 1e-3;
        (0..n)
            .map(|k| (k as f64 + 0.5) / n as f64 * t - 0.5 * t)
            .collect()
    }
}

/// Where the start pose (the world origin) sits relative to the rig.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartSection {
    /// Distance in front of the baseline centre, metres.
    pub distance_m: f64,
    /// Height below the cameras, metres.
    pub below_m: f64,
    /// Offset to the right (seen from the cameras), metres.
    pub lateral_m: f64,
    /// Heading relative to facing straight away from the rig, degrees.
    pub yaw_deg: f64,
}

impl Default for StartSection {
    fn default() -> Self {
        StartSection {
            distance_m: 2.6,
            below_m: 0.3,
            lateral_m: 0.0,
            yaw_deg: 0.0,
        }
    }
}

/// Delays (paper Table I), see [`crate::link`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DelaySection {
    /// Camera capture → frame delivered to the ground station.
    pub camera: DelayModel,
    /// Ground-station processing time (frames delivered → message sent).
    pub processing: DelayModel,
    /// Ground station → vehicle (one way).
    pub link: DelayModel,
    /// Probability that a link message is lost.
    pub link_loss: f64,
}

impl Default for DelaySection {
    fn default() -> Self {
        DelaySection {
            camera: DelayModel::paper_camera(),
            processing: DelayModel::paper_processing(),
            link: DelayModel::paper_link(),
            link_loss: 0.0,
        }
    }
}

/// Wind and gusts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindSection {
    /// Mean wind, world frame, m/s (acts through the linear drag).
    pub mean_m_s: [f64; 3],
    /// Standard deviation of the gust force on each horizontal axis, newtons.
    pub gust_std_n: f64,
    /// Correlation time of the gusts, seconds.
    pub gust_tau_s: f64,
    /// Vertical gust std as a fraction of the horizontal.
    pub gust_vertical_ratio: f64,
}

impl Default for WindSection {
    fn default() -> Self {
        WindSection {
            mean_m_s: [0.0; 3],
            gust_std_n: 0.0,
            gust_tau_s: 2.0,
            gust_vertical_ratio: 0.5,
        }
    }
}

/// The flight volume: the room the vehicle flies in, in metres from the start pose (the
/// world origin; world z down). The run ends when the vehicle leaves it (a fly-away) or
/// crashes into the floor, and when it has landed (see `crate::runner`).
///
/// Defaults: the paper's flight volume (§IV-B: 1.5–4 m from the cameras, up to 1.5 m
/// high) seen from the default start 2.6 m in front of the rig reaches 1.4 m ahead, 1.1 m
/// back and, at 4 m, ±2.3 m sideways (60° HFOV); a 3 m radius holds all of it with
/// ≥ 0.7 m to spare, so a vehicle beyond it is no longer flying the scenario. The floor
/// 1.0 m below the start puts the cameras (0.3 m above the start) at 1.3 m, a tripod's
/// height; the ceiling 2 m above the start makes a 3 m room. At the start distance the
/// cameras' view ends ≈ 0.86 m below the start (VGA, 46.8° vertical FOV), so the last
/// ≈ 0.14 m of a landing happen out of view, as in a real lab.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightVolumeSection {
    /// Height of the start pose above the floor, metres: the floor is the plane
    /// world z = `floor_m` (the vehicle's centre when landed).
    pub floor_m: f64,
    /// Distance from the start pose up to the ceiling, metres.
    pub ceiling_m: f64,
    /// Largest horizontal distance from the start pose, metres.
    pub radius_m: f64,
    /// Touch-down speed above which floor contact is a crash, m/s (landing gear: a
    /// failsafe landing at 0.3 m/s stays well below, a free fall from 5 cm reaches 1 m/s).
    pub crash_speed_m_s: f64,
}

impl Default for FlightVolumeSection {
    fn default() -> Self {
        FlightVolumeSection {
            floor_m: 1.0,
            ceiling_m: 2.0,
            radius_m: 3.0,
            crash_speed_m_s: 1.0,
        }
    }
}

impl FlightVolumeSection {
    /// Whether a world position lies inside the flight volume (the floor counts as
    /// inside: a landed vehicle has not left it).
    pub fn contains(&self, position_m: &Vector3<f64>) -> bool {
        position_m.xy().norm() <= self.radius_m
            && position_m.z >= -self.ceiling_m
            && position_m.z <= self.floor_m
    }
}

/// The ground station's low-battery failsafe (PX4's low-battery "land" action): once the
/// vehicle's battery (telemetry) falls to `battery_land_v`, the setpoint it sends stops
/// following the schedule and descends from the setpoint of that moment at
/// `land_speed_m_s` to below the floor; the vehicle lands and the run ends.
///
/// Default 10.5 V = 3.5 V a cell of the 3S pack, a common "land now" level for LiPos
/// (PX4's default `BAT_V_EMPTY` is 3.6 V a cell; below ≈ 3.3 V a cell under load the
/// voltage collapses); 0.3 m/s is the flight controllers' own failsafe descent rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FailsafeSection {
    /// Battery voltage at which the landing starts, volts (0 = never).
    pub battery_land_v: f64,
    /// Descent rate of the landing setpoint, m/s.
    pub land_speed_m_s: f64,
}

impl Default for FailsafeSection {
    fn default() -> Self {
        FailsafeSection {
            battery_land_v: 10.5,
            land_speed_m_s: 0.3,
        }
    }
}

/// A push: a constant world-frame force for a while.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Start, seconds.
    pub t_s: f64,
    /// Duration, seconds.
    pub duration_s: f64,
    /// Force, world frame, newtons.
    pub force_n: [f64; 3],
}

/// One key of the setpoint schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetpointKey {
    /// Time from which this key holds (or is reached, with `ramp`), seconds.
    pub t_s: f64,
    /// Position, world frame, metres.
    pub position_m: [f64; 3],
    /// Heading, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Interpolate linearly from the previous key over [previous t_s, t_s].
    #[serde(default)]
    pub ramp: bool,
}

/// One key of a scripted open-loop command schedule (held from `t_s` on).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandKey {
    /// Time from which the command holds, seconds.
    pub t_s: f64,
    /// Roll, degrees.
    #[serde(default)]
    pub roll_deg: f64,
    /// Pitch, degrees.
    #[serde(default)]
    pub pitch_deg: f64,
    /// Yaw rate, degrees per second.
    #[serde(default)]
    pub yaw_rate_deg_s: f64,
    /// Collective thrust, newtons; default: the nominal vehicle's weight.
    #[serde(default)]
    pub thrust_n: Option<f64>,
}

/// Which built-in controller `kestrel sim` flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// PD position control on the delayed link pose (a simple test double).
    #[default]
    Pd,
    /// The open-loop command schedule.
    Scripted,
}

/// The built-in controller section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Which controller.
    pub kind: ControllerKind,
    /// Scripted commands.
    #[serde(rename = "command")]
    pub commands: Vec<CommandKey>,
}

/// A programmed positioning-table path (§IV-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TablePath {
    /// The rectangle using the whole travel.
    #[default]
    Rectangle,
    /// Steps of `step_m` along x (depth) over the whole travel.
    StepsX,
    /// Steps of `step_m` along y (lateral) over the whole travel.
    StepsY,
    /// Turns about z at the table centre: −45° → +45° in 15° steps.
    Turn,
}

/// Positioning-table mode (§IV-B): the vehicle bolted to a 2-D table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableSection {
    /// Distance D from the baseline centre to the table centre, metres.
    pub distance_m: f64,
    /// Table height below the cameras, metres.
    pub below_m: f64,
    /// Travel along x (depth, away from the rig), metres.
    pub travel_x_m: f64,
    /// Travel along y (lateral), metres.
    pub travel_y_m: f64,
    /// The path.
    pub path: TablePath,
    /// Traverse speed, m/s.
    pub speed_m_s: f64,
    /// Step size for the step paths, metres.
    pub step_m: f64,
    /// Rest at each corner / step, seconds.
    pub dwell_s: f64,
    /// Vehicle heading on the table, degrees.
    pub yaw_deg: f64,
}

impl Default for TableSection {
    fn default() -> Self {
        TableSection {
            distance_m: 2.0,
            below_m: 0.3,
            travel_x_m: 0.6,
            travel_y_m: 1.2,
            path: TablePath::Rectangle,
            speed_m_s: 0.1,
            step_m: 0.05,
            dwell_s: 1.0,
            yaw_deg: 0.0,
        }
    }
}

/// What the recording keeps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSection {
    /// Keep every n-th 1 kHz truth/IMU/command sample (1 = all).
    pub every_ticks: u32,
}

impl Default for RecordingSection {
    fn default() -> Self {
        RecordingSection { every_ticks: 1 }
    }
}

fn default_seed() -> u64 {
    1
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated duration, seconds.
    pub duration_s: f64,
    /// Seed of every random stream.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// How the ground station knows the world origin.
    #[serde(default)]
    pub world_origin: WorldOrigin,
    /// The rig.
    #[serde(default)]
    pub rig: RigSection,
    /// Capture/rendering.
    #[serde(default)]
    pub camera: CameraSection,
    /// Start pose relative to the rig.
    #[serde(default)]
    pub start: StartSection,
    /// Vehicle parameters.
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// IMU figures.
    #[serde(default)]
    pub imu: ImuConfig,
    /// Low-level black box.
    #[serde(default)]
    pub lowlevel: LowLevelConfig,
    /// Delays.
    #[serde(default)]
    pub delays: DelaySection,
    /// Wind and gusts.
    #[serde(default)]
    pub wind: WindSection,
    /// Pushes.
    #[serde(default, rename = "push")]
    pub pushes: Vec<Push>,
    /// Setpoint schedule (empty: hold the origin).
    #[serde(default, rename = "setpoint")]
    pub setpoints: Vec<SetpointKey>,
    /// The room: floor, ceiling, horizontal extent.
    #[serde(default)]
    pub flight_volume: FlightVolumeSection,
    /// The ground station's low-battery landing.
    #[serde(default)]
    pub failsafe: FailsafeSection,
    /// Built-in controller for `kestrel sim`.
    #[serde(default)]
    pub controller: ControllerSection,
    /// Positioning-table mode.
    #[serde(default)]
    pub table: Option<TableSection>,
    /// Recording options.
    #[serde(default)]
    pub recording: RecordingSection,
    /// A rig to use instead of the `[rig]` geometry (set in code, e.g. from a rig.toml).
    #[serde(skip)]
    pub rig_override: Option<Rig>,
    /// A body to use instead of [`crate::default_body`] (set in code).
    #[serde(skip)]
    pub body_override: Option<Body>,
}

fn bad(field: &str, message: impl Into<String>) -> SimError {
    SimError::InvalidField {
        field: field.to_string(),
        message: message.into(),
    }
}

impl Scenario {
    /// Parses and validates a scenario; `name` (a file path or scenario name) goes into
    /// error messages.
    pub fn from_toml_str(name: &str, text: &str) -> Result<Scenario, SimError> {
        let s: Scenario = toml::from_str(text).map_err(|e| SimError::ScenarioParse {
            name: name.to_string(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// A shipped scenario by name.
    pub fn builtin(name: &str) -> Result<Scenario, SimError> {
        let text = builtin_scenario(name).ok_or_else(|| SimError::ScenarioParse {
            name: name.to_string(),
            message: format!(
                "no such built-in scenario; expected one of {:?} or a path to a .toml file",
                BUILTIN_SCENARIOS.map(|(n, _)| n)
            ),
        })?;
        Scenario::from_toml_str(name, text)
    }

    /// Checks every range; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 86_400.0) {
            return Err(bad("duration_s", "expected 0 < duration_s ≤ 86400"));
        }
        if !(self.rig.fps.is_finite() && self.rig.fps > 0.0 && self.rig.fps <= 500.0) {
            return Err(bad("rig.fps", "expected 0 < fps ≤ 500"));
        }
        if !(self.rig.baseline_m > 0.0 && self.rig.hfov_deg > 1.0 && self.rig.hfov_deg < 179.0) {
            return Err(bad("rig", "expected baseline_m > 0 and 1 < hfov_deg < 179"));
        }
        let frame_ms = 1000.0 / self.rig.fps;
        if !(self.camera.exposure_ms >= 0.0 && self.camera.exposure_ms <= frame_ms) {
            return Err(bad(
                "camera.exposure_ms",
                format!("expected 0 ≤ exposure_ms ≤ the frame interval {frame_ms:.1} ms"),
            ));
        }
        if let Some(skew) = self.camera.capture_skew_ms {
            // Camera k captures k·skew after camera 0: the last at (n − 1)·skew.
            let last_ms = skew * self.camera_count().saturating_sub(1) as f64;
            if !(skew >= 0.0 && last_ms <= 0.5 * frame_ms) {
                return Err(bad(
                    "camera.capture_skew_ms",
                    format!(
                        "{skew} ms puts the last of {} cameras {last_ms:.1} ms after the \
                         first, expected 0 ≤ that ≤ half the frame interval ({:.1} ms): a \
                         live source pairs no frames farther apart",
                        self.camera_count(),
                        0.5 * frame_ms
                    ),
                ));
            }
        }
        if self.camera.blur_min_px.is_nan() || self.camera.blur_min_px < 0.0 {
            return Err(bad("camera.blur_min_px", "expected a number ≥ 0"));
        }
        if self.camera.exposure_samples == 0 || self.camera.exposure_samples > 64 {
            return Err(bad("camera.exposure_samples", "expected 1..=64"));
        }
        self.vehicle
            .validate()
            .map_err(|(f, m)| bad(&format!("vehicle.{f}"), m))?;
        self.lowlevel
            .validate()
            .map_err(|(f, m)| bad(&format!("lowlevel.{f}"), m))?;
        for (f, d) in [
            ("delays.camera", &self.delays.camera),
            ("delays.processing", &self.delays.processing),
            ("delays.link", &self.delays.link),
        ] {
            d.validate().map_err(|m| bad(f, m))?;
        }
        if !(0.0..=1.0).contains(&self.delays.link_loss) {
            return Err(bad("delays.link_loss", "expected a probability in [0, 1]"));
        }
        if !(self.wind.gust_std_n >= 0.0 && self.wind.gust_tau_s > 0.0) {
            return Err(bad("wind", "expected gust_std_n ≥ 0 and gust_tau_s > 0"));
        }
        for (i, p) in self.pushes.iter().enumerate() {
            if !(p.t_s >= 0.0 && p.duration_s >= 0.0 && p.force_n.iter().all(|f| f.is_finite())) {
                return Err(bad(
                    &format!("push[{i}]"),
                    "expected t_s ≥ 0, duration_s ≥ 0, finite force_n",
                ));
            }
        }
        for (i, w) in self.setpoints.windows(2).enumerate() {
            if w[1].t_s < w[0].t_s {
                return Err(bad(
                    &format!("setpoint[{}].t_s", i + 1),
                    "keys must be in time order",
                ));
            }
        }
        for (i, w) in self.controller.commands.windows(2).enumerate() {
            if w[1].t_s < w[0].t_s {
                return Err(bad(
                    &format!("controller.command[{}].t_s", i + 1),
                    "keys must be in time order",
                ));
            }
        }
        if let Some(t) = &self.table
            && !(t.distance_m > 0.0
                && t.speed_m_s > 0.0
                && t.step_m > 0.0
                && t.dwell_s >= 0.0
                && t.travel_x_m >= 0.0
                && t.travel_y_m >= 0.0)
        {
            return Err(bad(
                "table",
                "expected distance_m, speed_m_s, step_m > 0 and dwell_s, travels ≥ 0",
            ));
        }
        let fv = &self.flight_volume;
        for (name, v) in [
            ("flight_volume.floor_m", fv.floor_m),
            ("flight_volume.ceiling_m", fv.ceiling_m),
            ("flight_volume.radius_m", fv.radius_m),
            ("flight_volume.crash_speed_m_s", fv.crash_speed_m_s),
            ("failsafe.land_speed_m_s", self.failsafe.land_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(name, format!("expected a positive number, got {v}")));
            }
        }
        if !(self.failsafe.battery_land_v.is_finite() && self.failsafe.battery_land_v >= 0.0) {
            return Err(bad(
                "failsafe.battery_land_v",
                format!(
                    "expected a voltage ≥ 0 (0 = never), got {}",
                    self.failsafe.battery_land_v
                ),
            ));
        }
        if self.table.is_none() {
            for (i, k) in self.setpoints.iter().enumerate() {
                let p = Vector3::from(k.position_m);
                if !fv.contains(&p) || p.z >= fv.floor_m {
                    return Err(bad(
                        &format!("setpoint[{i}].position_m"),
                        format!(
                            "{:?} lies outside the flight volume (within {} m of the start \
                             horizontally, from {} m above it to above the floor {} m below it)",
                            k.position_m, fv.radius_m, fv.ceiling_m, fv.floor_m
                        ),
                    ));
                }
            }
        }
        if self.recording.every_ticks == 0 {
            return Err(bad("recording.every_ticks", "expected ≥ 1"));
        }
        Ok(())
    }

    /// The rig used: the override, or the `[rig]` geometry. Its `ref_from_world` is set
    /// to the true start pose when `world_origin = "rig"`.
    pub fn rig(&self) -> Rig {
        let mut rig = self.rig_override.clone().unwrap_or_else(|| {
            kestrel_geometry::rigs::two_camera_rig(
                self.rig.baseline_m,
                self.rig.converge_deg,
                self.rig.hfov_deg,
            )
        });
        rig.ref_from_world = match self.world_origin {
            WorldOrigin::Rig => Some(self.true_ref_from_world()),
            WorldOrigin::FirstPose => None,
        };
        rig
    }

    /// The rig as calibrated: [`Scenario::rig`] with the `calib_*` errors of `[rig]`
    /// drawn once from the seed (camera 0's extrinsics stay the identity: it defines the
    /// reference frame). This is what the tracker and the ground station use.
    pub fn calibrated_rig(&self) -> Rig {
        let mut rig = self.rig();
        let r = &self.rig;
        if r.calib_focal_std_pct == 0.0
            && r.calib_center_std_px == 0.0
            && r.calib_rotation_std_deg == 0.0
            && r.calib_translation_std_mm == 0.0
        {
            return rig;
        }
        let mut rng = kestrel_types::rng::Rng::derive(self.seed, 0xCA11B);
        for (i, c) in rig.cameras.iter_mut().enumerate() {
            let k = 1.0 + rng.normal() * r.calib_focal_std_pct * 1e-2;
            c.intrinsics.fx *= k;
            c.intrinsics.fy *= k;
            c.intrinsics.cx += rng.normal() * r.calib_center_std_px;
            c.intrinsics.cy += rng.normal() * r.calib_center_std_px;
            if i > 0 {
                let rot = Vector3::new(rng.normal(), rng.normal(), rng.normal())
                    * r.calib_rotation_std_deg.to_radians();
                let tr = Vector3::new(rng.normal(), rng.normal(), rng.normal())
                    * (r.calib_translation_std_mm * 1e-3);
                c.cam_from_ref = Isometry3::from_parts(
                    nalgebra::Translation3::from(c.cam_from_ref.translation.vector + tr),
                    nalgebra::UnitQuaternion::from_scaled_axis(rot) * c.cam_from_ref.rotation,
                );
            }
        }
        rig
    }

    /// The body used.
    pub fn body(&self) -> Body {
        self.body_override
            .clone()
            .unwrap_or_else(crate::default_body)
    }

    /// What the ground station tracks on: [`Scenario::calibrated_rig`] and
    /// [`Scenario::body`] written as `rig.toml` / `body.toml` text and parsed back. A
    /// recording stores that text and a replay reads it, so tracking on the parsed-back
    /// values (rather than on the in-memory ones, which the text rounds) is what makes a
    /// replay of any simulated run give the same poses.
    pub fn tracker_config(&self) -> Result<TrackerConfig, SimError> {
        let rig_toml = kestrel_config::rig_to_toml(&self.calibrated_rig());
        let body_toml = kestrel_config::body_to_toml(&self.body());
        let bad = |e: kestrel_config::ConfigError| SimError::Vision(e.to_string());
        let rig =
            kestrel_config::parse_rig(&rig_toml, "the scenario's calibrated rig").map_err(bad)?;
        let body = kestrel_config::parse_body(&body_toml, "the scenario's body").map_err(bad)?;
        Ok(TrackerConfig {
            rig_toml,
            body_toml,
            rig,
            body,
        })
    }

    /// The true `ref_from_world`: the start pose (world origin) seen from camera 0. In
    /// table mode the world origin is the table's start corner.
    pub fn true_ref_from_world(&self) -> Isometry3<f64> {
        let (d, below, lat, yaw) = match &self.table {
            Some(t) => (
                t.distance_m - 0.5 * t.travel_x_m,
                t.below_m,
                -0.5 * t.travel_y_m,
                t.yaw_deg,
            ),
            None => (
                self.start.distance_m,
                self.start.below_m,
                self.start.lateral_m,
                self.start.yaw_deg,
            ),
        };
        // In table mode the vehicle's heading is part of the path (world axes stay the
        // table axes), so the origin's yaw is the table's yaw only for flight.
        let yaw = if self.table.is_some() { 0.0 } else { yaw };
        crate::ref_from_world_in_front(
            self.rig.baseline_m,
            self.rig.converge_deg,
            d,
            below,
            lat,
            yaw.to_radians(),
        )
    }

    /// The setpoint at time `t_s`.
    pub fn setpoint_at(&self, t_s: f64) -> Setpoint {
        let key = |k: &SetpointKey| (Vector3::from(k.position_m), k.yaw_deg.to_radians());
        let keys = &self.setpoints;
        let Some(first) = keys.first() else {
            return Setpoint {
                position_m: Vector3::zeros(),
                yaw_rad: 0.0,
            };
        };
        let idx = keys.iter().rposition(|k| k.t_s <= t_s);
        let (p, y) = match idx {
            None => key(first),
            Some(i) => {
                let (p0, y0) = key(&keys[i]);
                match keys.get(i + 1) {
                    Some(next) if next.ramp && next.t_s > keys[i].t_s => {
                        let a = ((t_s - keys[i].t_s) / (next.t_s - keys[i].t_s)).clamp(0.0, 1.0);
                        let (p1, y1) = key(next);
                        (p0 + (p1 - p0) * a, y0 + (y1 - y0) * a)
                    }
                    _ => (p0, y0),
                }
            }
        };
        Setpoint {
            position_m: p,
            yaw_rad: y,
        }
    }

    /// Total push force at `t_s`, world frame, newtons.
    pub fn push_force_at(&self, t_s: f64) -> Vector3<f64> {
        self.pushes
            .iter()
            .filter(|p| t_s >= p.t_s && t_s < p.t_s + p.duration_s)
            .map(|p| Vector3::from(p.force_n))
            .sum()
    }

    /// The capture skew between consecutive cameras of the scenario's rig, ns (see
    /// [`CameraSection::capture_skew_ms`]).
    pub fn capture_skew_ns(&self) -> kestrel_types::TimeNs {
        let ms = self
            .camera
            .capture_skew_ms
            .unwrap_or_else(|| default_capture_skew_ms(self.rig.fps, self.camera_count()));
        (ms * 1e6).round() as kestrel_types::TimeNs
    }

    /// Cameras of [`Scenario::rig`]: the override's, else the `[rig]` section's two.
    fn camera_count(&self) -> usize {
        self.rig_override.as_ref().map_or(2, |r| r.cameras.len())
    }

    /// Whether this is a positioning-table run.
    pub fn is_table(&self) -> bool {
        self.table.is_some()
    }
}

/// The programmed table path as timed waypoints (t_s, x_m, y_m, yaw_rad) in the world
/// frame (origin at the start corner, x away from the rig, y right); the table moves
/// between waypoints at constant speed and rests `dwell_s` at each.
pub fn table_waypoints(t: &TableSection) -> Vec<(f64, f64, f64, f64)> {
    let yaw0 = t.yaw_deg.to_radians();
    let mut pts: Vec<(f64, f64, f64)> = Vec::new();
    let (cx, cy) = (0.5 * t.travel_x_m, 0.5 * t.travel_y_m);
    match t.path {
        TablePath::Rectangle => {
            pts.extend([
                (0.0, 0.0, yaw0),
                (t.travel_x_m, 0.0, yaw0),
                (t.travel_x_m, t.travel_y_m, yaw0),
                (0.0, t.travel_y_m, yaw0),
                (0.0, 0.0, yaw0),
            ]);
        }
        TablePath::StepsX => {
            let n = (t.travel_x_m / t.step_m + 1e-9).floor() as usize;
            pts.extend((0..=n).map(|k| (k as f64 * t.step_m, cy, yaw0)));
        }
        TablePath::StepsY => {
            let n = (t.travel_y_m / t.step_m + 1e-9).floor() as usize;
            pts.extend((0..=n).map(|k| (cx, k as f64 * t.step_m, yaw0)));
        }
        TablePath::Turn => {
            pts.extend((0..=6).map(|k| (cx, cy, yaw0 + (-45.0 + 15.0 * k as f64).to_radians())));
        }
    }
    // Time them: dwell, then move at speed (turns at 15°/s).
    let mut out = Vec::with_capacity(pts.len() * 2);
    let mut now = 0.0;
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            let q = pts[i - 1];
            let dist = ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2)).sqrt();
            let turn = (p.2 - q.2).abs() / 15f64.to_radians();
            now += (dist / t.speed_m_s).max(turn);
        }
        out.push((now, p.0, p.1, p.2));
        now += t.dwell_s;
        out.push((now, p.0, p.1, p.2));
    }
    out
}

/// The table pose at `t_s` from [`table_waypoints`] (linear between waypoints, holding
/// the last one): (position, yaw).
pub fn table_pose_at(wps: &[(f64, f64, f64, f64)], t_s: f64) -> (Vector3<f64>, f64) {
    let Some(first) = wps.first() else {
        return (Vector3::zeros(), 0.0);
    };
    let i = wps.iter().rposition(|w| w.0 <= t_s).unwrap_or(0);
    let a = wps[i];
    let (x, y, yaw) = match wps.get(i + 1) {
        Some(b) if b.0 > a.0 && t_s >= a.0 => {
            let s = ((t_s - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            (
                a.1 + (b.1 - a.1) * s,
                a.2 + (b.2 - a.2) * s,
                a.3 + (b.3 - a.3) * s,
            )
        }
        _ if t_s < first.0 => (first.1, first.2, first.3),
        _ => (a.1, a.2, a.3),
    };
    (Vector3::new(x, y, 0.0), yaw)
}

/// The rig and body the ground station tracks on, as text and parsed
/// ([`Scenario::tracker_config`]).
#[derive(Debug, Clone)]
pub struct TrackerConfig {
    /// The calibrated rig as `rig.toml` text.
    pub rig_toml: String,
    /// The body as `body.toml` text.
    pub body_toml: String,
    /// `rig_toml` parsed.
    pub rig: Rig,
    /// `body_toml` parsed.
    pub body: Body,
}
