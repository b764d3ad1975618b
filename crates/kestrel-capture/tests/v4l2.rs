#![allow(clippy::unwrap_used, clippy::expect_used)]
//! What of the V4L2 path can run without a camera: listing, and the errors for a missing
//! device and for a node that is not a video device. Streaming, modes and controls need a
//! real webcam (see the crate notes).
#![cfg(feature = "v4l2")]

use kestrel_capture::{CaptureError, Clock, MonotonicClock, V4l2Camera, list_devices};

#[test]
fn a_missing_device_is_named_with_the_devices_present() {
    let err = V4l2Camera::open("/dev/video-kestrel-missing").unwrap_err();
    assert!(matches!(err, CaptureError::NotFound { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.contains("/dev/video-kestrel-missing"), "{text}");
    assert!(text.contains("video devices present"), "{text}");
}

#[test]
fn a_node_that_is_not_a_video_device_is_an_error_naming_it() {
    // /dev/null answers VIDIOC_QUERYCAP with ENOTTY.
    let err = V4l2Camera::open("/dev/null").unwrap_err();
    let text = err.to_string();
    assert!(text.contains("/dev/null"), "{text}");
    assert!(text.contains("VIDIOC_QUERYCAP"), "{text}");
}

#[test]
fn listing_finds_only_video_nodes() {
    for d in list_devices() {
        assert!(d.path.starts_with("/dev/video"), "{d:?}");
    }
}

#[test]
fn the_monotonic_clock_moves_forward() {
    let clock = MonotonicClock;
    let a = clock.now_ns();
    let b = clock.now_ns();
    assert!(a > 0 && b >= a);
}
