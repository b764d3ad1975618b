//! The JSON records of a recording (kestrel channels) and of Foxglove's JSON schemas.

use kestrel_types::{Blob2, BodyPose, Detections, ImuSample, PixelFormat, TimeNs};
use nalgebra::{Isometry3, Point2, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// How a frame's bytes are stored in the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawKind {
    /// The decoded pixels themselves (`foxglove.RawImage`).
    Pixels,
    /// The camera's JPEG bytes (`foxglove.CompressedImage`, format `jpeg`).
    Mjpeg,
    /// The PNG file's bytes (`foxglove.CompressedImage`, format `png`).
    Png,
}

/// What a replay needs to rebuild one camera's frame exactly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameMeta {
    /// The camera's sequence number.
    pub seq: u64,
    /// Capture time, ns (also the image message's log and publish time).
    pub t_ns: TimeNs,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Layout of the decoded pixels: `rgb8`, `mono8` or `yuyv`.
    pub format: String,
    /// How the bytes are stored.
    pub raw: RawKind,
    /// CRC-32 (IEEE) of the decoded pixels, for compressed frames when the recorder was
    /// asked to keep it: a replay checks that its decoder gives the same pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixels_crc32: Option<u32>,
}

/// One slot of a recorded frame set.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlotRecord {
    /// Camera index.
    pub camera: usize,
    /// The frame, or `None` when the camera gave none for this set.
    pub frame: Option<FrameMeta>,
    /// When the frame became available, ns, when the source knew.
    #[serde(default)]
    pub t_available_ns: Option<TimeNs>,
    /// Frames dropped by this camera since the previous set.
    #[serde(default)]
    pub dropped_before: u64,
}

/// `kestrel.FrameSet`: written after the set's image messages, so a set whose message is
/// present has all its images before it.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FrameSetRecord {
    /// Frame-set index in the source.
    pub index: u64,
    /// One slot per camera, in rig order.
    pub slots: Vec<SlotRecord>,
}

/// One blob of a [`DetectionRecord`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlobRecord {
    /// Marker index in the body.
    pub marker: usize,
    /// Sub-pixel centre (u, v), distorted pixels.
    pub center_px: [f64; 2],
    /// Radius, pixels.
    pub radius_px: f64,
    /// Pixels that formed the blob.
    pub pixel_count: u32,
    /// Roundness in (0, 1].
    pub roundness: f64,
    /// Whether the centre came from occlusion recovery.
    pub recovered: bool,
    /// The centre's standard uncertainty per axis, pixels, when its fit estimated one
    /// (absent in recordings made before it was recorded: unknown, as for a centre
    /// whose fit gives none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center_sigma_px: Option<f64>,
}

impl From<&Blob2> for BlobRecord {
    fn from(b: &Blob2) -> Self {
        BlobRecord {
            marker: b.marker,
            center_px: [b.center_px.x, b.center_px.y],
            radius_px: b.radius_px,
            pixel_count: b.pixel_count,
            roundness: b.roundness,
            recovered: b.recovered,
            center_sigma_px: b.center_sigma_px,
        }
    }
}

impl From<&BlobRecord> for Blob2 {
    fn from(b: &BlobRecord) -> Self {
        Blob2 {
            marker: b.marker,
            center_px: Point2::new(b.center_px[0], b.center_px[1]),
            radius_px: b.radius_px,
            pixel_count: b.pixel_count,
            roundness: b.roundness,
            recovered: b.recovered,
            center_sigma_px: b.center_sigma_px,
        }
    }
}

/// `kestrel.Detections`: what one camera's frame of one set gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// Frame-set index.
    pub set_index: u64,
    /// Camera index.
    pub camera: usize,
    /// Capture time of the frame, ns.
    pub t_ns: TimeNs,
    /// The blobs found (empty with an `error`).
    pub blobs: Vec<BlobRecord>,
    /// Why the camera's image could not be used, if it could not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl DetectionRecord {
    /// The record of a successful detection.
    pub fn new(set_index: u64, detections: &Detections) -> Self {
        DetectionRecord {
            set_index,
            camera: detections.camera,
            t_ns: detections.t_ns,
            blobs: detections.blobs.iter().map(BlobRecord::from).collect(),
            error: None,
        }
    }

    /// The detections back as the pipeline's type (`None` for an error record).
    pub fn detections(&self) -> Option<Detections> {
        if self.error.is_some() {
            return None;
        }
        Some(Detections {
            camera: self.camera,
            t_ns: self.t_ns,
            blobs: self.blobs.iter().map(Blob2::from).collect(),
        })
    }
}

/// `kestrel.Pose`: the full pose record of one frame set, valid or not.
///
/// The orientation is the isometry's own unit quaternion, so [`PoseRecord::pose`] gives back
/// the identical `Isometry3` (JSON floats round-trip exactly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Frame-set index.
    pub set_index: u64,
    /// Capture time of the set, ns.
    pub t_ns: TimeNs,
    /// Name of the frame the pose is in: `"camera"` (camera 0) or `"world"`.
    pub frame_of_reference: String,
    /// Whether a pose was found.
    pub valid: bool,
    /// Why not, when invalid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// `ref_from_body` translation, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_m: Option<[f64; 3]>,
    /// `ref_from_body` rotation as a unit quaternion `[x, y, z, w]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation_xyzw: Option<[f64; 4]>,
    /// RMS marker fit residual, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_m: Option<f64>,
    /// Marker indices the pose used.
    #[serde(default)]
    pub markers_used: Vec<usize>,
}

impl PoseRecord {
    /// The record of a valid pose in `frame_of_reference`.
    pub fn valid(set_index: u64, frame_of_reference: &str, pose: &BodyPose) -> Self {
        let t = pose.ref_from_body.translation.vector;
        let q = pose.ref_from_body.rotation.quaternion().coords;
        PoseRecord {
            set_index,
            t_ns: pose.t_ns,
            frame_of_reference: frame_of_reference.to_string(),
            valid: true,
            reason: None,
            position_m: Some([t.x, t.y, t.z]),
            orientation_xyzw: Some([q.x, q.y, q.z, q.w]),
            residual_m: Some(pose.residual_m),
            markers_used: pose.markers_used.clone(),
        }
    }

    /// The record of a set that gave no pose, and why.
    pub fn invalid(set_index: u64, t_ns: TimeNs, frame_of_reference: &str, reason: &str) -> Self {
        PoseRecord {
            set_index,
            t_ns,
            frame_of_reference: frame_of_reference.to_string(),
            valid: false,
            reason: Some(reason.to_string()),
            position_m: None,
            orientation_xyzw: None,
            residual_m: None,
            markers_used: Vec::new(),
        }
    }

    /// `ref_from_body`, bit-identical to the recorded isometry, when the record has one.
    pub fn ref_from_body(&self) -> Option<Isometry3<f64>> {
        let [x, y, z] = self.position_m?;
        let [qx, qy, qz, qw] = self.orientation_xyzw?;
        Some(Isometry3::from_parts(
            Translation3::from(Vector3::new(x, y, z)),
            UnitQuaternion::new_unchecked(Quaternion::new(qw, qx, qy, qz)),
        ))
    }

    /// The pose as the pipeline's type, when valid.
    pub fn pose(&self) -> Option<BodyPose> {
        if !self.valid {
            return None;
        }
        Some(BodyPose {
            t_ns: self.t_ns,
            ref_from_body: self.ref_from_body()?,
            residual_m: self.residual_m.unwrap_or(0.0),
            markers_used: self.markers_used.clone(),
        })
    }
}

/// `kestrel.Imu`: one IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuRecord {
    /// Sample time, ns.
    pub t_ns: TimeNs,
    /// Sequence number.
    pub seq: u64,
    /// Angular rate, body frame, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force, body frame, m/s².
    pub accel_m_s2: [f64; 3],
}

impl From<&ImuSample> for ImuRecord {
    fn from(s: &ImuSample) -> Self {
        ImuRecord {
            t_ns: s.t_ns,
            seq: s.seq,
            gyro_rad_s: [s.gyro_rad_s.x, s.gyro_rad_s.y, s.gyro_rad_s.z],
            accel_m_s2: [s.accel_m_s2.x, s.accel_m_s2.y, s.accel_m_s2.z],
        }
    }
}

impl From<&ImuRecord> for ImuSample {
    fn from(r: &ImuRecord) -> Self {
        ImuSample {
            t_ns: r.t_ns,
            seq: r.seq,
            gyro_rad_s: Vector3::from(r.gyro_rad_s),
            accel_m_s2: Vector3::from(r.accel_m_s2),
        }
    }
}

/// The recorded name of a pixel format (Foxglove's `RawImage.encoding` names).
pub(crate) fn format_name(format: PixelFormat) -> &'static str {
    match format {
        PixelFormat::Rgb8 => "rgb8",
        PixelFormat::Gray8 => "mono8",
        PixelFormat::Yuyv => "yuyv",
    }
}

/// The pixel format of a recorded name.
pub(crate) fn format_from_name(name: &str) -> Option<PixelFormat> {
    match name {
        "rgb8" => Some(PixelFormat::Rgb8),
        "mono8" => Some(PixelFormat::Gray8),
        "yuyv" | "yuv422_yuy2" => Some(PixelFormat::Yuyv),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------
// Foxglove JSON messages
// ---------------------------------------------------------------------------------------

/// Foxglove's JSON time.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxTime {
    pub sec: u64,
    pub nsec: u32,
}

impl FoxTime {
    pub fn from_ns(t_ns: TimeNs) -> Self {
        FoxTime {
            sec: t_ns / 1_000_000_000,
            nsec: (t_ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxVector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxQuaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxPose {
    pub position: FoxVector3,
    pub orientation: FoxQuaternion,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FoxPoseInFrame<'a> {
    pub timestamp: FoxTime,
    pub frame_id: &'a str,
    pub pose: FoxPose,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FoxFrameTransform<'a> {
    pub timestamp: FoxTime,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: FoxVector3,
    pub rotation: FoxQuaternion,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxPoint2 {
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxColor {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// `foxglove.CircleAnnotation`.
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct FoxCircle {
    pub timestamp: FoxTime,
    pub position: FoxPoint2,
    pub diameter: f64,
    pub thickness: f64,
    pub fill_color: FoxColor,
    pub outline_color: FoxColor,
}

/// `foxglove.ImageAnnotations` (circles only).
#[derive(Debug, Clone, Serialize)]
pub(crate) struct FoxImageAnnotations {
    pub circles: Vec<FoxCircle>,
    pub points: [u8; 0],
    pub texts: [u8; 0],
}

impl FoxImageAnnotations {
    /// A circle per blob. Foxglove puts (0, 0) at the top-left corner of the image, Kestrel
    /// at the centre of the top-left pixel: +0.5 px. Recovered blobs are orange, others green.
    pub fn of(record: &DetectionRecord, out: &mut Vec<FoxCircle>) {
        out.clear();
        let timestamp = FoxTime::from_ns(record.t_ns);
        let clear = FoxColor {
            r: 0.0,
            g: 0.0,
            b: 0.0,
            a: 0.0,
        };
        out.extend(record.blobs.iter().map(|b| FoxCircle {
            timestamp,
            position: FoxPoint2 {
                x: b.center_px[0] + 0.5,
                y: b.center_px[1] + 0.5,
            },
            diameter: 2.0 * b.radius_px,
            thickness: 1.5,
            fill_color: clear,
            outline_color: if b.recovered {
                FoxColor {
                    r: 1.0,
                    g: 0.6,
                    b: 0.0,
                    a: 1.0,
                }
            } else {
                FoxColor {
                    r: 0.0,
                    g: 1.0,
                    b: 0.2,
                    a: 1.0,
                }
            },
        }));
    }
}
