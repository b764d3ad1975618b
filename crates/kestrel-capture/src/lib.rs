//! Live frame capture for Kestrel.
//!
//! - [`Camera`]: one capture device (modes, controls, frames with the kernel's capture
//!   timestamp and sequence number, in YUYV or MJPEG). Implemented by [`FakeCamera`]
//!   (scripted playback for tests) and, with the `v4l2` cargo feature, by
//!   `V4l2Camera` (Linux webcams through the `v4l` crate; needs libclang to build).
//! - [`LiveSource`]: N cameras as one [`kestrel_types::FrameSource`]: frames paired by
//!   capture time within half a frame interval, dropped frames counted from sequence gaps,
//!   a missing camera's slot left empty, MJPEG decoded (raw bytes kept for recordings),
//!   and a [`CaptureStats`] status for the CLI.
//! - [`CaptureThread`]: a camera read by a thread of its own, so each frame is taken from
//!   the driver and stamped the moment it is ready (`kestrel track --live` wraps every
//!   camera in one); the MJPEG frames of a set are decoded in parallel by `LiveSource`.
//! - [`mjpeg`]: the standard Huffman tables UVC cameras leave out, and [`MjpegDecoder`].
//!
//! Time is injected through [`Clock`]: the algorithm never reads the wall clock. The live
//! path uses `MonotonicClock` (CLOCK_MONOTONIC, the kernel's V4L2 timestamp clock), tests
//! use [`ManualClock`].
//!
//! ## The `v4l2` feature
//!
//! Off by default, so `cargo test` needs only the Rust toolchain. It pulls in `v4l` 0.14,
//! whose `v4l2-sys-mit` runs bindgen at build time and so needs libclang (Debian:
//! `apt-get install -y libclang-dev`). The `v4l` crate keeps every `unsafe` ioctl and mmap
//! behind its API, so this crate stays under the workspace's `unsafe_code = "forbid"`.
//!
//! ## What runs without a camera
//!
//! Everything but the V4L2 device itself: pairing, drops, late and missing cameras,
//! unplug and stall errors, MJPEG decoding and the control logic run on [`FakeCamera`]; of
//! `V4l2Camera` only the errors for a missing path and for a node that is not a video
//! device, and the sequence-number widening, are tested here.

mod camera;
mod clock;
mod error;
mod fake;
mod live;
pub mod mjpeg;
mod thread;
#[cfg(feature = "v4l2")]
mod v4l2;

pub use camera::{
    Camera, CaptureFormat, CapturedFrame, ControlId, ControlInfo, ControlKind, Fixed, Grab,
    Interval, Mode, auto_control_on, choose_mode, set_manual_exposure, set_manual_focus,
    set_manual_white_balance,
};
#[cfg(feature = "v4l2")]
pub use clock::MonotonicClock;
pub use clock::{Clock, ManualClock};
pub use error::CaptureError;
pub use fake::{FakeCamera, FakeEvent, FakeFrame};
pub use live::{CameraStats, CaptureStats, LiveSource, PairingConfig};
pub use mjpeg::{MjpegDecoder, MjpegOutput, insert_default_huffman_tables};
pub use thread::{CaptureThread, QUEUE_FRAMES};
#[cfg(feature = "v4l2")]
pub use v4l2::{CameraListing, DeviceInfo, V4l2Camera, list_cameras, list_devices};
