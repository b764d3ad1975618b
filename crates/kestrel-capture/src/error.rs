//! The crate's one error type.

/// Everything capture can get wrong. Each variant names the device (its path, or the fake
/// camera's name) or the frame, and what was expected or is supported.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// No device at this path.
    #[error("camera {device}: no such device (video devices present: {available})")]
    NotFound {
        /// Path asked for.
        device: String,
        /// The capture devices that exist, comma-separated, or "none".
        available: String,
    },
    /// The device exists but is not a streaming video-capture device (a UVC camera's
    /// metadata node, a codec, an output).
    #[error("camera {device}: not a streaming video-capture device ({card}, driver {driver})")]
    NotACaptureDevice {
        /// Path.
        device: String,
        /// The driver's name for the hardware.
        card: String,
        /// Driver name.
        driver: String,
    },
    /// Another program holds the device.
    #[error("camera {device} is busy: another program is using it (close it and retry)")]
    Busy {
        /// Path.
        device: String,
    },
    /// The device went away while in use.
    #[error("camera {device} was unplugged (or stopped responding) while capturing")]
    Unplugged {
        /// Path or camera name.
        device: String,
    },
    /// The USB controller cannot carry this stream next to the others (ENOSPC at
    /// VIDIOC_STREAMON).
    #[error(
        "camera {device}: not enough USB bandwidth for {mode} next to the cameras already streaming (use MJPEG, a lower size or rate, or another USB controller)"
    )]
    UsbBandwidth {
        /// Path.
        device: String,
        /// The mode that was to start.
        mode: String,
    },
    /// The camera gave no frame for longer than allowed.
    #[error(
        "camera {device} gave no frame for {waited_ms} ms (expected one every {interval_ms:.1} ms)"
    )]
    Stalled {
        /// Path or camera name.
        device: String,
        /// How long it was waited for.
        waited_ms: u64,
        /// The mode's frame interval.
        interval_ms: f64,
    },
    /// The mode asked for is not one the camera has.
    #[error("camera {device} cannot capture {requested}; it supports: {supported}")]
    UnsupportedMode {
        /// Path or camera name.
        device: String,
        /// The mode asked for.
        requested: String,
        /// The modes it has, comma-separated.
        supported: String,
    },
    /// The camera has no such control.
    #[error("camera {device} has no control {control}; it has: {supported}")]
    UnsupportedControl {
        /// Path or camera name.
        device: String,
        /// The control asked for.
        control: String,
        /// The controls it has, comma-separated.
        supported: String,
    },
    /// A control value outside the control's range.
    #[error("camera {device}: {control} = {value} is outside {min}..={max} (step {step})")]
    ControlOutOfRange {
        /// Path or camera name.
        device: String,
        /// Control name.
        control: String,
        /// Value asked for.
        value: i64,
        /// Smallest allowed value.
        min: i64,
        /// Largest allowed value.
        max: i64,
        /// Step between allowed values.
        step: u64,
    },
    /// A system call on the device failed.
    #[error("camera {device}: {operation} failed: {source}")]
    Io {
        /// Path.
        device: String,
        /// What was being done ("open", "VIDIOC_S_FMT", ...).
        operation: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// An MJPEG frame that does not decode.
    #[error("{what}: MJPEG frame does not decode: {reason}")]
    Decode {
        /// Which frame (device and sequence number).
        what: String,
        /// The decoder's reason.
        reason: String,
    },
    /// The cameras given to a [`crate::LiveSource`] cannot work together.
    #[error("live source: {0}")]
    Setup(String),
}
