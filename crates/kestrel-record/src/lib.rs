//! Recording and replay in MCAP, the log format of ROS 2 and Foxglove.
//!
//! [`McapRecorder`] streams a run into an MCAP file: every frame set's raw frames as
//! captured (MJPEG and PNG bytes as `foxglove.CompressedImage`, YUYV / RGB / grey pixels as
//! `foxglove.RawImage`), the per-slot metadata a bit-exact replay needs, detections, poses
//! (`foxglove.PoseInFrame` and `foxglove.FrameTransform` for Foxglove's 3-D panel, plus the
//! full kestrel pose record), IMU samples and free-form JSON telemetry. The rig and body
//! (TOML text) go into a `kestrel` metadata record at the start of the file, so a replay is
//! self-contained. Messages are written in chunks that are closed only between frame sets
//! and flushed to the file when closed: a crash loses at most the chunk being written.
//!
//! [`McapSource`] reads a recording back as a [`kestrel_types::FrameSource`]: the same
//! frame sets, decoded to the pixels the live pipeline saw, with the recorded `seq`,
//! `t_ns`, `t_available_ns` and `dropped_before`. [`read_recording`] gives the recorded
//! poses and detections (to compare a replay with the original run). A truncated file
//! (a crashed recorder) reads up to its last complete chunk.
//!
//! The layout (topics, schemas, encodings, metadata) is described in `README.md` beside
//! this crate's `Cargo.toml`. Images use protobuf (hand-encoded: the pixels are copied
//! once, no base64), everything else JSON with JSON schemas.
//!
//! The crate never reads the wall clock: every time comes with the data.

mod proto;
mod reader;
mod records;
mod writer;

pub use reader::{
    Entry, FrameDecoder, JpegFixup, McapReader, McapSource, RecordedRun, decode_compressed,
    read_recording,
};
pub use records::{
    BlobRecord, DetectionRecord, FrameMeta, FrameSetRecord, ImuRecord, PoseRecord, RawKind,
    SlotRecord,
};
pub use writer::{McapRecorder, RecorderConfig, RecordingSummary};

use std::path::PathBuf;

/// Name of the MCAP metadata record that holds the recording's description.
pub const METADATA_NAME: &str = "kestrel";
/// Value of the `format` key of the [`METADATA_NAME`] metadata record.
pub const FORMAT_VERSION: &str = "kestrel-record/1";
/// Topic of the per-set metadata ([`FrameSetRecord`], JSON), written after the set's images.
pub const TOPIC_FRAME_SET: &str = "/kestrel/frame_set";
/// Topic of the detections ([`DetectionRecord`], JSON), one message per camera and set.
pub const TOPIC_DETECTIONS: &str = "/kestrel/detections";
/// Topic of the full pose records ([`PoseRecord`], JSON), one message per set.
pub const TOPIC_POSE: &str = "/kestrel/pose";
/// Topic of the valid poses as `foxglove.PoseInFrame` (JSON).
pub const TOPIC_FOXGLOVE_POSE: &str = "/pose";
/// Topic of the reference → body transforms as `foxglove.FrameTransform` (JSON).
pub const TOPIC_TF: &str = "/tf";
/// Topic of IMU samples ([`ImuRecord`], JSON).
pub const TOPIC_IMU: &str = "/imu";

/// Topic of camera `name`'s uncompressed frames (`foxglove.RawImage`, protobuf).
pub fn raw_image_topic(name: &str) -> String {
    format!("/camera/{name}/image")
}

/// Topic of camera `name`'s compressed frames (`foxglove.CompressedImage`, protobuf).
pub fn compressed_image_topic(name: &str) -> String {
    format!("/camera/{name}/compressed")
}

/// Topic of camera `name`'s detections drawn as circles (`foxglove.ImageAnnotations`, JSON).
pub fn annotations_topic(name: &str) -> String {
    format!("/camera/{name}/annotations")
}

/// Everything that can go wrong while recording or replaying.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created, written, opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The recording.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The MCAP library refused a write or a record.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The recording.
        path: PathBuf,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// The file is not a kestrel recording, or a record in it is not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The recording.
        path: PathBuf,
        /// What was found and what was expected.
        message: String,
    },
    /// A frame given to the recorder does not match its own description.
    #[error("{path}: {message}")]
    BadFrame {
        /// The recording.
        path: PathBuf,
        /// What is wrong with the frame.
        message: String,
    },
    /// A recorded image could not be decoded, or decoded to other pixels than recorded.
    #[error("{path}: set {set}, camera {camera}: {message}")]
    Decode {
        /// The recording.
        path: PathBuf,
        /// Frame-set index.
        set: u64,
        /// Camera index.
        camera: usize,
        /// What went wrong.
        message: String,
    },
}

/// The error type of a pluggable frame decoder (see [`FrameDecoder`]).
pub type DecodeError = Box<dyn std::error::Error + Send + Sync>;
