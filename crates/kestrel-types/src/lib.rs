//! Plain data types that cross Kestrel's stage boundaries.
//!
//! No algorithms live here. Conventions (see `shared/design.md`):
//! - SI units inside; names carry frames and units (`ref_from_body`, `t_ns`).
//! - Pixels `(u, v)`: u right, v down, `(0, 0)` is the centre of the top-left pixel.
//! - Camera frame: x right, y down, z forward. Reference frame: camera 0 of the rig.
//! - Extrinsics: `point_in_cam = R · point_in_ref + t` (`cam_from_ref`).
//! - Body frame: x forward (front marker), y right, z down.
//! - Colour: 8-bit Y'CbCr, BT.601 full range (JPEG).

pub mod rng;

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Vector3};

/// Nanoseconds on a monotonic clock. Every sample carries the time it was captured.
pub type TimeNs = u64;

/// Converts seconds to nanoseconds (saturating at 0 for negative input).
pub fn ns_from_s(t_s: f64) -> TimeNs {
    if t_s <= 0.0 {
        0
    } else {
        (t_s * 1e9).round() as TimeNs
    }
}

/// Converts nanoseconds to seconds.
pub fn s_from_ns(t_ns: TimeNs) -> f64 {
    t_ns as f64 * 1e-9
}

// ---------------------------------------------------------------------------------------
// Rig and body
// ---------------------------------------------------------------------------------------

/// Pinhole intrinsics plus OpenCV / Brown–Conrady distortion `[k1, k2, p1, p2, k3]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels (pixel-centre convention).
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
}

/// One calibrated camera of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// Camera name; also the sub-folder name in a frame folder.
    pub name: String,
    /// Intrinsics and distortion.
    pub intrinsics: Intrinsics,
    /// `point_in_cam = cam_from_ref * point_in_ref`.
    pub cam_from_ref: Isometry3<f64>,
    /// Optional capture device (e.g. `/dev/video0`).
    pub device: Option<String>,
}

/// A calibrated rig of N ≥ 1 cameras; camera 0 defines the reference frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The cameras, camera 0 first.
    pub cameras: Vec<CameraSpec>,
    /// Optional stored world origin: the vehicle's pose at its start position,
    /// `ref_from_world` (paper eqs. 15–16).
    pub ref_from_world: Option<Isometry3<f64>>,
}

/// An inclusive box in Y'CbCr (BT.601 full range).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct YuvBox {
    /// Inclusive lower corner `[Y, U, V]`.
    pub min: [u8; 3],
    /// Inclusive upper corner `[Y, U, V]`.
    pub max: [u8; 3],
}

impl YuvBox {
    /// Whether a `[Y, U, V]` triple lies in the box.
    #[inline]
    pub fn contains(&self, y: u8, u: u8, v: u8) -> bool {
        y >= self.min[0]
            && y <= self.max[0]
            && u >= self.min[1]
            && u <= self.max[1]
            && v >= self.min[2]
            && v <= self.max[2]
    }

    /// Whether `other` lies inside this box.
    pub fn contains_box(&self, other: &YuvBox) -> bool {
        (0..3).all(|k| self.min[k] <= other.min[k] && other.max[k] <= self.max[k])
    }
}

/// One active marker (an LED sphere) on a rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSpec {
    /// Marker name (`front`, `right`, ...).
    pub name: String,
    /// Centre in the body frame, metres.
    pub position_in_body_m: Vector3<f64>,
    /// Sphere diameter, metres.
    pub diameter_m: f64,
    /// Seed box: a pixel inside it is a *hit* of this marker (tight, so few things in a
    /// room other than the LED reach it).
    pub yuv: YuvBox,
    /// Grow box: pixels inside it that touch a seed hit belong to the same blob (the
    /// LED's halo and anti-aliased rim). `None`: see [`MarkerSpec::grow_box`].
    pub grow_yuv: Option<YuvBox>,
    /// The LED as the camera sees it, 8-bit RGB (used for rendering).
    pub rgb: [u8; 3],
}

impl MarkerSpec {
    /// The grow box in force: the body's, or else the seed box itself (growth then adds
    /// only saturated pixels and enclosed holes; see `kestrel-vision`). A wider default
    /// derived from the seed box alone (e.g. half its chroma offset from neutral) grows
    /// into the LED's glow and the background's colour cast and was measured to hurt;
    /// `kestrel colours` learns a grow box from an image instead.
    pub fn grow_box(&self) -> YuvBox {
        self.grow_yuv.unwrap_or(self.yuv)
    }
}

/// A rigid body with markers listed in cyclic order front, right, back, left.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Body name.
    pub name: String,
    /// Markers in cyclic order (the helper-point construction depends on it).
    pub markers: Vec<MarkerSpec>,
}

// ---------------------------------------------------------------------------------------
// Colour
// ---------------------------------------------------------------------------------------

/// RGB → Y'CbCr, BT.601 full range, rounded and clamped to 8 bits.
#[inline]
pub fn yuv_from_rgb(r: u8, g: u8, b: u8) -> [u8; 3] {
    let q = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    yuv_from_rgb_unrounded(r as f64, g as f64, b as f64).map(q)
}

/// RGB → Y'CbCr (BT.601 full range, the formula of [`yuv_from_rgb`]), unrounded.
#[inline]
pub fn yuv_from_rgb_unrounded(r: f64, g: f64, b: f64) -> [f64; 3] {
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b,
    ]
}

/// Y'CbCr (BT.601 full range) → RGB, rounded and clamped to 8 bits.
#[inline]
pub fn rgb_from_yuv(y: u8, u: u8, v: u8) -> [u8; 3] {
    let (y, u, v) = (y as f64, u as f64 - 128.0, v as f64 - 128.0);
    let r = y + 1.402 * v;
    let g = y - 0.344136 * u - 0.714136 * v;
    let b = y + 1.772 * u;
    let q = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    [q(r), q(g), q(b)]
}

// ---------------------------------------------------------------------------------------
// Frames
// ---------------------------------------------------------------------------------------

/// Pixel layout of a frame buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// 3 bytes a pixel, R G B.
    Rgb8,
    /// 8-bit grey, 1 byte a pixel.
    Gray8,
    /// YUYV 4:2:2 (Y0 U Y1 V for each pixel pair), as UVC webcams deliver.
    Yuyv,
}

impl PixelFormat {
    /// Bytes a row of `width` pixels takes (YUYV needs an even width).
    pub fn row_bytes(self, width: u32) -> usize {
        match self {
            PixelFormat::Rgb8 => width as usize * 3,
            PixelFormat::Gray8 => width as usize,
            PixelFormat::Yuyv => width as usize * 2,
        }
    }
}

/// One image from one camera, stamped with its capture time.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Index of the camera in the rig.
    pub camera: usize,
    /// Sequence number of this camera's frames.
    pub seq: u64,
    /// Capture time (mid-exposure), nanoseconds.
    pub t_ns: TimeNs,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Layout of `data`.
    pub format: PixelFormat,
    /// Tightly packed rows.
    pub data: Vec<u8>,
}

impl Frame {
    /// A borrowed view of the pixels.
    pub fn view(&self) -> ImageView<'_> {
        ImageView {
            width: self.width,
            height: self.height,
            format: self.format,
            data: &self.data,
        }
    }
}

/// A borrowed, tightly packed image.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Layout of `data`.
    pub format: PixelFormat,
    /// `height` rows of `format.row_bytes(width)` bytes.
    pub data: &'a [u8],
}

// ---------------------------------------------------------------------------------------
// Detections, markers, poses
// ---------------------------------------------------------------------------------------

/// A detected marker image in one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob2 {
    /// Index of the marker in the body.
    pub marker: usize,
    /// Sub-pixel centre (u, v) in distorted pixel coordinates.
    pub center_px: Point2<f64>,
    /// Radius, pixels.
    pub radius_px: f64,
    /// Number of hits that formed the blob.
    pub pixel_count: u32,
    /// Roundness in (0, 1]: 1 for a full disc (area / (π r²) of the fitted circle).
    pub roundness: f64,
    /// Whether the centre came from occlusion recovery (circle fit) rather than the COG.
    pub recovered: bool,
    /// Standard uncertainty of `center_px` per axis, pixels, as the centre's fit
    /// estimates it from its own residuals (least-squares covariance); `None` when the
    /// centre came from a method that gives none (circle fits, centroids). A lower bound
    /// on the error: a model misfit the residuals cannot see (a hidden slice, a
    /// neighbour's rim) adds to it, which is why it is used for *relative* weights.
    pub center_sigma_px: Option<f64>,
}

/// All blobs found in one frame of one camera.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detections {
    /// Camera index.
    pub camera: usize,
    /// Capture time of the frame.
    pub t_ns: TimeNs,
    /// At most one blob per marker.
    pub blobs: Vec<Blob2>,
}

/// A triangulated marker centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker3 {
    /// Index of the marker in the body.
    pub marker: usize,
    /// Position in the reference frame, metres.
    pub point_in_ref_m: Point3<f64>,
    /// RMS reprojection residual over the views used, pixels.
    pub residual_px: f64,
    /// Camera indices that saw it.
    pub cameras: Vec<usize>,
}

/// The vehicle's pose in the reference frame at one capture time.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPose {
    /// Capture time.
    pub t_ns: TimeNs,
    /// `point_in_ref = ref_from_body * point_in_body` (paper eq. 5: X = R·Y + T).
    pub ref_from_body: Isometry3<f64>,
    /// RMS distance between measured markers and the transformed body markers, metres.
    pub residual_m: f64,
    /// Indices of markers used.
    pub markers_used: Vec<usize>,
}

/// Yaw, pitch, roll (ZYX Tait–Bryan) of a rotation, radians: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn yaw_pitch_roll(r: &Matrix3<f64>) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    [yaw, pitch, roll]
}

/// Rotation from yaw, pitch, roll (ZYX), radians.
pub fn rotation_from_yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> Matrix3<f64> {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

// ---------------------------------------------------------------------------------------
// Vehicle side
// ---------------------------------------------------------------------------------------

/// One IMU sample in the body frame (x forward, y right, z down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Sample time.
    pub t_ns: TimeNs,
    /// Sequence number.
    pub seq: u64,
    /// Angular rate, rad/s.
    pub gyro_rad_s: Vector3<f64>,
    /// Specific force (what an accelerometer measures), m/s². At rest, level: `[0, 0, -g]`.
    pub accel_m_s2: Vector3<f64>,
}

/// The low-level attitude controller's four inputs (paper §II-A / §V-A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeCommand {
    /// Time the command was issued.
    pub t_ns: TimeNs,
    /// Desired roll angle, rad.
    pub roll_rad: f64,
    /// Desired pitch angle, rad.
    pub pitch_rad: f64,
    /// Desired yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// Collective thrust command, newtons (sum over the rotors).
    pub thrust_n: f64,
}

/// The on-board attitude estimate of the low-level "black box" (paper §II-A): roll and
/// pitch absolute (accelerometer + gyro fusion), yaw only integrated from the gyro (drifts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEstimate {
    /// Estimate time.
    pub t_ns: TimeNs,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Integrated (relative, drifting) yaw, rad.
    pub yaw_rad: f64,
}

/// A position and heading setpoint in the world frame (x forward, y right, z down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Desired position, metres, world frame.
    pub position_m: Vector3<f64>,
    /// Desired yaw, rad, world frame.
    pub yaw_rad: f64,
}

/// What the ground station sends to the vehicle at vision rate over the (delayed) link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkMessage {
    /// Capture time of the frames the pose came from.
    pub t_capture_ns: TimeNs,
    /// Time the ground station sent the message.
    pub t_sent_ns: TimeNs,
    /// The vehicle's pose in the world frame, or `None` when tracking failed this frame.
    pub world_from_body: Option<Isometry3<f64>>,
    /// The current setpoint.
    pub setpoint: Setpoint,
}

/// What the vehicle's high-level processor sees each 1 kHz tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnboardInput {
    /// The IMU sample of this tick.
    pub imu: ImuSample,
    /// The low-level processor's attitude estimate.
    pub attitude: AttitudeEstimate,
}

/// An on-board flight controller (paper §V): runs at the IMU rate on the vehicle, receives
/// link messages when they arrive, and commands the low-level attitude controller.
/// Implementations must not read the wall clock: time comes with the data.
pub trait FlightController {
    /// A link message has arrived (at `now_ns`, which is later than its capture time).
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage);
    /// One on-board tick; returns the command for the low-level controller.
    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand;
    /// Optional: the estimator's current world-frame position/velocity/yaw, for recordings.
    fn estimate(&self) -> Option<NavEstimate> {
        None
    }
}

/// A navigation estimate, for recordings and plots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavEstimate {
    /// Estimate time.
    pub t_ns: TimeNs,
    /// Position, world frame, metres.
    pub position_m: Vector3<f64>,
    /// Velocity, world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Yaw in the world frame, rad.
    pub yaw_rad: f64,
}

// ---------------------------------------------------------------------------------------
// Frame sources (the pipeline seam)
// ---------------------------------------------------------------------------------------

/// How a frame's pixels arrived from the camera, kept beside the decoded [`Frame`] so a
/// recording can store exactly what was captured.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RawEncoding {
    /// Nothing beyond the decoded frame (renders, PNG folders, raw YUYV capture).
    #[default]
    None,
    /// The compressed JPEG bytes as the camera sent them (MJPEG; may lack Huffman tables).
    Mjpeg(Vec<u8>),
    /// The bytes of the PNG file the frame was read from.
    Png(Vec<u8>),
}

/// One camera's slot of a [`FrameSet`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameSlot {
    /// The decoded frame, with its own capture time (`frame.t_ns`) and sequence number;
    /// `None` when this camera gave no frame for this set (dropped, late, unplugged).
    pub frame: Option<Frame>,
    /// The bytes as captured, when the source has them (for recordings).
    pub raw: RawEncoding,
    /// When the frame became available to Kestrel (transferred and taken from the driver,
    /// before decoding), on the same clock as `frame.t_ns`; `None` when the source cannot
    /// say (files).
    pub t_available_ns: Option<TimeNs>,
    /// Frames this camera dropped since the previous set (from sequence-number gaps).
    pub dropped_before: u64,
}

/// One frame set: a slot per rig camera, in the rig's order. Webcams are not synchronised:
/// every slot carries its own capture time. Sources fill a set that the caller reuses
/// (buffers inside `Some(frame)` may be overwritten in place).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameSet {
    /// Index of this set in the source, from 0.
    pub index: u64,
    /// One slot per camera.
    pub slots: Vec<FrameSlot>,
}

impl FrameSet {
    /// An empty set for `cameras` cameras.
    pub fn new(cameras: usize) -> Self {
        FrameSet {
            index: 0,
            slots: vec![FrameSlot::default(); cameras],
        }
    }

    /// The set's reference capture time: the earliest capture time of its frames, or
    /// `None` when no camera gave a frame.
    pub fn t_capture_ns(&self) -> Option<TimeNs> {
        self.slots
            .iter()
            .filter_map(|s| s.frame.as_ref().map(|f| f.t_ns))
            .min()
    }

    /// Largest difference between the capture times of the frames of this set.
    pub fn skew_ns(&self) -> TimeNs {
        let times = self
            .slots
            .iter()
            .filter_map(|s| s.frame.as_ref().map(|f| f.t_ns));
        let (lo, hi) = times.fold((TimeNs::MAX, 0), |(lo, hi), t| (lo.min(t), hi.max(t)));
        hi.saturating_sub(lo.min(hi))
    }
}

/// A source of frame sets: frame folders, recordings, live cameras or the simulator's
/// rendered cameras. The same ground-station code runs on all of them.
pub trait FrameSource {
    /// The source's error type.
    type Error: std::error::Error + Send + Sync + 'static;
    /// Number of cameras (slots in each set).
    fn camera_count(&self) -> usize;
    /// Fills `set` with the next frame set. Returns `Ok(false)` at the end of the source
    /// (the set's contents are then unspecified). A camera with no frame gets
    /// `frame: None`; only a failure of the source as a whole is an `Err`.
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, Self::Error>;
    /// Why `camera` has no frame in the set filled last (an unreadable file, a dropped
    /// frame), when the source can say.
    fn missing_reason(&self, camera: usize) -> Option<&(dyn std::error::Error + 'static)> {
        let _ = camera;
        None
    }
    /// How long the source spent decoding the set filled last, measured on its own clock,
    /// when it decodes after the frames became available and can measure it (live cameras);
    /// `None` otherwise (files: there the whole read, decode included, is the load time).
    /// "Frame available → pose" is this plus the time from hand-over to pose.
    fn decode_ns(&self) -> Option<TimeNs> {
        None
    }
}
