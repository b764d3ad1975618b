//! One capture device: its modes, its controls and its frames.

use std::fmt;

use kestrel_types::TimeNs;

use crate::CaptureError;

/// How the camera sends its pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CaptureFormat {
    /// Uncompressed YUYV 4:2:2 (V4L2 `YUYV`), `width * 2` bytes a row.
    Yuyv,
    /// Motion-JPEG (V4L2 `MJPG`), one JPEG a frame, usually without Huffman tables.
    Mjpeg,
}

impl CaptureFormat {
    /// The V4L2 four-character code.
    pub fn fourcc(self) -> [u8; 4] {
        match self {
            CaptureFormat::Yuyv => *b"YUYV",
            CaptureFormat::Mjpeg => *b"MJPG",
        }
    }

    /// The format with this V4L2 four-character code, if Kestrel reads it.
    pub fn from_fourcc(fourcc: [u8; 4]) -> Option<Self> {
        match &fourcc {
            b"YUYV" => Some(CaptureFormat::Yuyv),
            b"MJPG" => Some(CaptureFormat::Mjpeg),
            _ => None,
        }
    }
}

impl fmt::Display for CaptureFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CaptureFormat::Yuyv => "YUYV",
            CaptureFormat::Mjpeg => "MJPEG",
        })
    }
}

/// A frame interval in seconds, as V4L2 gives it (`numerator / denominator`; 1/30 for
/// 30 FPS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Interval {
    /// Seconds (numerator).
    pub numerator: u32,
    /// Seconds (denominator).
    pub denominator: u32,
}

impl Interval {
    /// The interval of `fps` whole frames a second.
    pub fn from_fps(fps: u32) -> Self {
        Interval {
            numerator: 1,
            denominator: fps.max(1),
        }
    }

    /// The interval in nanoseconds (rounded).
    pub fn ns(self) -> TimeNs {
        if self.denominator == 0 {
            return 0;
        }
        let num = u128::from(self.numerator) * 1_000_000_000;
        let den = u128::from(self.denominator);
        ((num + den / 2) / den) as TimeNs
    }

    /// Frames a second.
    pub fn fps(self) -> f64 {
        if self.numerator == 0 {
            return 0.0;
        }
        f64::from(self.denominator) / f64::from(self.numerator)
    }
}

/// One capture mode: format, size and frame rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Mode {
    /// Pixel format on the wire.
    pub format: CaptureFormat,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Time between frames.
    pub interval: Interval,
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let fps = self.interval.fps();
        if (fps - fps.round()).abs() < 1e-6 {
            write!(
                f,
                "{} {}x{} @ {} fps",
                self.format,
                self.width,
                self.height,
                fps.round()
            )
        } else {
            write!(
                f,
                "{} {}x{} @ {:.2} fps",
                self.format, self.width, self.height, fps
            )
        }
    }
}

/// The modes as one comma-separated list (for error messages).
pub(crate) fn mode_list(modes: &[Mode]) -> String {
    if modes.is_empty() {
        return "no YUYV or MJPEG mode".to_string();
    }
    modes
        .iter()
        .map(Mode::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The mode to ask a camera for: `width`×`height`, in `format` if given (otherwise MJPEG
/// when the camera has it at that size: two uncompressed VGA streams at 30 FPS do not fit
/// one USB 2 bus), at the frame rate closest to `fps` if given (otherwise the fastest).
pub fn choose_mode(
    device: &str,
    modes: &[Mode],
    format: Option<CaptureFormat>,
    width: u32,
    height: u32,
    fps: Option<f64>,
) -> Result<Mode, CaptureError> {
    let sized = modes
        .iter()
        .filter(|m| m.width == width && m.height == height);
    let formats = match format {
        Some(f) => vec![f],
        None => vec![CaptureFormat::Mjpeg, CaptureFormat::Yuyv],
    };
    for f in formats {
        let candidates = sized.clone().filter(|m| m.format == f);
        let best = match fps {
            Some(want) => candidates.min_by(|a, b| {
                let da = (a.interval.fps() - want).abs();
                let db = (b.interval.fps() - want).abs();
                da.total_cmp(&db)
            }),
            None => candidates.max_by(|a, b| a.interval.fps().total_cmp(&b.interval.fps())),
        };
        if let Some(mode) = best {
            return Ok(*mode);
        }
    }
    let format_text = format.map_or("YUYV or MJPEG".to_string(), |f| f.to_string());
    let fps_text = fps.map_or(String::new(), |f| format!(" @ {f} fps"));
    Err(CaptureError::UnsupportedMode {
        device: device.to_string(),
        requested: format!("{format_text} {width}x{height}{fps_text}"),
        supported: mode_list(modes),
    })
}

/// A V4L2 control id (`V4L2_CID_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ControlId(pub u32);

impl ControlId {
    /// `V4L2_CID_BRIGHTNESS`.
    pub const BRIGHTNESS: ControlId = ControlId(0x0098_0900);
    /// `V4L2_CID_AUTOGAIN` (boolean).
    pub const AUTOGAIN: ControlId = ControlId(0x0098_0912);
    /// `V4L2_CID_GAIN` (integer, device units).
    pub const GAIN: ControlId = ControlId(0x0098_0913);
    /// `V4L2_CID_EXPOSURE_AUTO` (menu: 0 auto, 1 manual, 2 shutter priority, 3 aperture
    /// priority; UVC cameras usually offer 1 and 3).
    pub const EXPOSURE_AUTO: ControlId = ControlId(0x009a_0901);
    /// `V4L2_CID_EXPOSURE_ABSOLUTE` (integer, units of 100 µs).
    pub const EXPOSURE_ABSOLUTE: ControlId = ControlId(0x009a_0902);
    /// `V4L2_CID_EXPOSURE_AUTO_PRIORITY` (boolean: may auto exposure lower the frame rate).
    pub const EXPOSURE_AUTO_PRIORITY: ControlId = ControlId(0x009a_0903);
    /// `V4L2_EXPOSURE_MANUAL`, the value of [`ControlId::EXPOSURE_AUTO`] for manual exposure.
    pub const EXPOSURE_MANUAL: i64 = 1;
    /// `V4L2_CID_AUTO_WHITE_BALANCE` (boolean).
    pub const AUTO_WHITE_BALANCE: ControlId = ControlId(0x0098_090c);
    /// `V4L2_CID_WHITE_BALANCE_TEMPERATURE` (integer, kelvin).
    pub const WHITE_BALANCE_TEMPERATURE: ControlId = ControlId(0x0098_091a);
    /// `V4L2_CID_FOCUS_ABSOLUTE` (integer, device units).
    pub const FOCUS_ABSOLUTE: ControlId = ControlId(0x009a_090a);
    /// `V4L2_CID_FOCUS_AUTO` (boolean).
    pub const FOCUS_AUTO: ControlId = ControlId(0x009a_090c);
}

/// What kind of value a control takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControlKind {
    /// An integer in `min..=max` by `step`.
    Integer,
    /// 0 or 1.
    Boolean,
    /// One of the listed values (value, name).
    Menu(Vec<(i64, String)>),
    /// Buttons, strings, compound controls: listed, not settable here.
    Other,
}

/// A control as the camera describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlInfo {
    /// V4L2 id.
    pub id: ControlId,
    /// The driver's name ("Exposure, Auto", "Gain").
    pub name: String,
    /// Value kind.
    pub kind: ControlKind,
    /// Smallest value.
    pub min: i64,
    /// Largest value.
    pub max: i64,
    /// Step between values (≥ 1 for integers).
    pub step: u64,
    /// Default value.
    pub default: i64,
    /// Current value, when it could be read.
    pub value: Option<i64>,
}

impl ControlInfo {
    /// Checks that `value` is one this control takes.
    pub fn check(&self, device: &str, value: i64) -> Result<(), CaptureError> {
        let out_of_range = || CaptureError::ControlOutOfRange {
            device: device.to_string(),
            control: self.name.clone(),
            value,
            min: self.min,
            max: self.max,
            step: self.step,
        };
        match &self.kind {
            ControlKind::Other => Err(CaptureError::UnsupportedControl {
                device: device.to_string(),
                control: format!("{} (a value of this kind cannot be set)", self.name),
                supported: "integer, boolean and menu controls".to_string(),
            }),
            ControlKind::Menu(items) => {
                if items.iter().any(|(v, _)| *v == value) {
                    Ok(())
                } else {
                    Err(out_of_range())
                }
            }
            ControlKind::Integer | ControlKind::Boolean => {
                let step = i64::try_from(self.step.max(1)).unwrap_or(1);
                if value < self.min || value > self.max || (value - self.min) % step != 0 {
                    Err(out_of_range())
                } else {
                    Ok(())
                }
            }
        }
    }
}

impl fmt::Display for ControlInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (0x{:08x}): ", self.name, self.id.0)?;
        match &self.kind {
            ControlKind::Integer => write!(
                f,
                "integer {}..={} step {} default {}",
                self.min, self.max, self.step, self.default
            )?,
            ControlKind::Boolean => write!(f, "boolean default {}", self.default)?,
            ControlKind::Menu(items) => {
                let items: Vec<String> = items.iter().map(|(v, n)| format!("{v}={n}")).collect();
                write!(f, "menu [{}] default {}", items.join(", "), self.default)?;
            }
            ControlKind::Other => write!(f, "other")?,
        }
        if let Some(v) = self.value {
            write!(f, ", now {v}")?;
        }
        Ok(())
    }
}

/// A frame as the camera delivered it, borrowed until the next call to
/// [`Camera::next_frame`].
#[derive(Debug, Clone, Copy)]
pub struct CapturedFrame<'a> {
    /// The camera's sequence number (the kernel's, widened past 32-bit wrap-around); a gap
    /// means frames were dropped.
    pub seq: u64,
    /// Capture time from the kernel (CLOCK_MONOTONIC, ns).
    pub t_capture_ns: TimeNs,
    /// Format of `data`.
    pub format: CaptureFormat,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The bytes (for YUYV exactly `width * height * 2`; for MJPEG the JPEG).
    pub data: &'a [u8],
    /// The driver flagged the buffer as corrupted (`V4L2_BUF_FLAG_ERROR`).
    pub corrupt: bool,
    /// When the frame was taken from the driver, on the capture clock, when the camera
    /// stamps it itself ([`crate::CaptureThread`] does, the moment its thread gets the
    /// frame); `None`: [`crate::LiveSource`] stamps the time it received the frame.
    pub t_dequeued_ns: Option<TimeNs>,
}

/// A [`CapturedFrame`] with its own bytes (in a reused buffer), stamped with the time
/// Kestrel took it from the driver: how frames wait in queues.
#[derive(Debug)]
pub(crate) struct OwnedFrame {
    pub seq: u64,
    pub t_capture_ns: TimeNs,
    /// When Kestrel took it from the driver (the camera's own stamp, or when the reader
    /// got it).
    pub t_dequeued_ns: TimeNs,
    pub format: CaptureFormat,
    pub width: u32,
    pub height: u32,
    pub bytes: Vec<u8>,
    pub corrupt: bool,
}

impl OwnedFrame {
    /// `frame` copied into `bytes` (cleared first), stamped `t_dequeued_ns`.
    pub fn copy_of(frame: &CapturedFrame<'_>, t_dequeued_ns: TimeNs, mut bytes: Vec<u8>) -> Self {
        bytes.clear();
        bytes.extend_from_slice(frame.data);
        OwnedFrame {
            seq: frame.seq,
            t_capture_ns: frame.t_capture_ns,
            t_dequeued_ns,
            format: frame.format,
            width: frame.width,
            height: frame.height,
            bytes,
            corrupt: frame.corrupt,
        }
    }

    /// The frame as a camera hands it out, with its stamp.
    pub fn as_captured(&self) -> CapturedFrame<'_> {
        CapturedFrame {
            seq: self.seq,
            t_capture_ns: self.t_capture_ns,
            format: self.format,
            width: self.width,
            height: self.height,
            data: &self.bytes,
            corrupt: self.corrupt,
            t_dequeued_ns: Some(self.t_dequeued_ns),
        }
    }
}

/// The outcome of waiting for a frame.
#[derive(Debug)]
pub enum Grab<'a> {
    /// A frame.
    Frame(CapturedFrame<'a>),
    /// None arrived within the timeout.
    TimedOut,
    /// The source has no more frames (a played-back script); live cameras never end.
    Ended,
}

/// One capture device. Constructors are the implementations' own (`V4l2Camera::open`,
/// [`crate::FakeCamera::new`]).
pub trait Camera {
    /// The device's name in messages (its path, e.g. `/dev/video0`).
    fn device(&self) -> &str;
    /// Every YUYV and MJPEG mode the camera offers, at its native sizes and rates.
    fn modes(&self) -> Result<Vec<Mode>, CaptureError>;
    /// The mode frames come in.
    fn mode(&self) -> Mode;
    /// Switches to `mode` (before the first frame); an error lists the supported modes.
    fn set_mode(&mut self, mode: &Mode) -> Result<(), CaptureError>;
    /// The camera's controls, with their current values.
    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError>;
    /// Sets one control; the value is checked against the control's range first.
    fn set_control(&mut self, id: ControlId, value: i64) -> Result<(), CaptureError>;
    /// Starts streaming (buffers queued, the device running) without waiting for a frame,
    /// so several cameras start together; `next_frame` starts a camera not yet started.
    /// The mode cannot change after this.
    fn start(&mut self) -> Result<(), CaptureError> {
        Ok(())
    }
    /// Waits up to `timeout_ns` for the next frame.
    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError>;
}

fn find_control<'c>(
    device: &str,
    controls: &'c [ControlInfo],
    id: ControlId,
    what: &str,
) -> Result<&'c ControlInfo, CaptureError> {
    controls
        .iter()
        .find(|c| c.id == id)
        .ok_or_else(|| CaptureError::UnsupportedControl {
            device: device.to_string(),
            control: what.to_string(),
            supported: if controls.is_empty() {
                "none".to_string()
            } else {
                controls
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })
}

/// The paper's setting: manual exposure of `exposure_s` seconds (short, so only the bright
/// LEDs stay bright), the frame rate held (auto priority off, where the camera has it) and,
/// when `gain` is given, auto gain off and that gain (device units). Returns the exposure
/// set, in the camera's 100 µs units.
pub fn set_manual_exposure<C: Camera + ?Sized>(
    camera: &mut C,
    exposure_s: f64,
    gain: Option<i64>,
) -> Result<i64, CaptureError> {
    let controls = camera.controls()?;
    let device = camera.device().to_string();
    let exposure_units = (exposure_s * 1e4).round() as i64;
    if let Ok(auto) = find_control(&device, &controls, ControlId::EXPOSURE_AUTO, "") {
        auto.check(&device, ControlId::EXPOSURE_MANUAL)?;
        camera.set_control(ControlId::EXPOSURE_AUTO, ControlId::EXPOSURE_MANUAL)?;
    }
    if controls
        .iter()
        .any(|c| c.id == ControlId::EXPOSURE_AUTO_PRIORITY)
    {
        camera.set_control(ControlId::EXPOSURE_AUTO_PRIORITY, 0)?;
    }
    find_control(
        &device,
        &controls,
        ControlId::EXPOSURE_ABSOLUTE,
        "exposure_time_absolute (V4L2_CID_EXPOSURE_ABSOLUTE)",
    )?;
    camera.set_control(ControlId::EXPOSURE_ABSOLUTE, exposure_units)?;
    if let Some(gain) = gain {
        if controls.iter().any(|c| c.id == ControlId::AUTOGAIN) {
            camera.set_control(ControlId::AUTOGAIN, 0)?;
        }
        find_control(&device, &controls, ControlId::GAIN, "gain (V4L2_CID_GAIN)")?;
        camera.set_control(ControlId::GAIN, gain)?;
    }
    Ok(exposure_units)
}

/// A value held fixed for a setting the camera can also run automatically
/// ([`set_manual_white_balance`], [`set_manual_focus`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fixed {
    /// This value (kelvin for the white balance, the device's units for the focus).
    Value(i64),
    /// The value the camera reports now (while its automatic mode runs, a UVC camera
    /// reports the one it is using), held from here on.
    Lock,
}

/// Auto white balance off and the colour temperature `balance` says; returns the
/// temperature set, kelvin.
///
/// Marker colours are told apart by their YUV boxes (`kestrel colours` learns them from
/// one image per camera), and a camera's auto white balance moves every colour when the scene
/// changes (a person in a red shirt, the vehicle's own LEDs filling more of the image): a
/// box learned under one balance misses the ball under another. Teach and track with the
/// same fixed temperature.
pub fn set_manual_white_balance<C: Camera + ?Sized>(
    camera: &mut C,
    balance: Fixed,
) -> Result<i64, CaptureError> {
    hold_fixed(
        camera,
        ControlId::AUTO_WHITE_BALANCE,
        ControlId::WHITE_BALANCE_TEMPERATURE,
        "white_balance_temperature (V4L2_CID_WHITE_BALANCE_TEMPERATURE)",
        balance,
    )
}

/// Auto focus off and the focus `focus` says (device units, see `kestrel cameras`);
/// returns the value set.
///
/// A lens focused at distance `d` sits `≈ f²/d` farther from the sensor than at
/// infinity, and the image scale grows by that share of `f`: a 3.7-mm webcam lens
/// refocused from infinity to 0.5 m scales the image by ≈ 0.7 % (≈ 4 px of fx at VGA),
/// from 3 m to 1 m by ≈ 0.25 %. So a calibration holds only at the focus it was taken
/// at: calibrate and track with the same fixed focus.
pub fn set_manual_focus<C: Camera + ?Sized>(
    camera: &mut C,
    focus: Fixed,
) -> Result<i64, CaptureError> {
    hold_fixed(
        camera,
        ControlId::FOCUS_AUTO,
        ControlId::FOCUS_ABSOLUTE,
        "focus_absolute (V4L2_CID_FOCUS_ABSOLUTE)",
        focus,
    )
}

/// The automatic control `auto` (boolean) off and the control `value` (integer) at
/// `fixed`, checked against its range before anything is set; [`Fixed::Lock`] needs a
/// camera that reports the control's current value. Returns the value set.
fn hold_fixed<C: Camera + ?Sized>(
    camera: &mut C,
    auto: ControlId,
    value: ControlId,
    what: &str,
    fixed: Fixed,
) -> Result<i64, CaptureError> {
    let controls = camera.controls()?;
    let device = camera.device().to_string();
    let control = find_control(&device, &controls, value, what)?;
    let v = match fixed {
        Fixed::Value(v) => v,
        Fixed::Lock => control
            .value
            .ok_or_else(|| CaptureError::UnsupportedControl {
                device: device.clone(),
                control: format!(
                    "{} read back (to lock the value it is using; give a value instead)",
                    control.name
                ),
                supported: format!("a value in {}..={}", control.min, control.max),
            })?,
    };
    control.check(&device, v)?;
    if let Ok(a) = find_control(&device, &controls, auto, "") {
        a.check(&device, 0)?;
        camera.set_control(auto, 0)?;
    }
    camera.set_control(value, v)?;
    Ok(v)
}

/// Whether the camera's automatic control `auto` (a boolean such as
/// [`ControlId::AUTO_WHITE_BALANCE`] or [`ControlId::FOCUS_AUTO`]) is on; `false` when
/// it has none or cannot say.
pub fn auto_control_on<C: Camera + ?Sized>(camera: &C, auto: ControlId) -> bool {
    camera.controls().is_ok_and(|cs| {
        cs.iter()
            .any(|c| c.id == auto && c.value.is_some_and(|v| v != 0))
    })
}

/// A boxed camera is a camera: sources can mix kinds (`LiveSource<Box<dyn Camera>, _>`).
impl<C: Camera + ?Sized> Camera for Box<C> {
    fn device(&self) -> &str {
        (**self).device()
    }
    fn modes(&self) -> Result<Vec<Mode>, CaptureError> {
        (**self).modes()
    }
    fn mode(&self) -> Mode {
        (**self).mode()
    }
    fn set_mode(&mut self, mode: &Mode) -> Result<(), CaptureError> {
        (**self).set_mode(mode)
    }
    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError> {
        (**self).controls()
    }
    fn set_control(&mut self, id: ControlId, value: i64) -> Result<(), CaptureError> {
        (**self).set_control(id, value)
    }
    fn start(&mut self) -> Result<(), CaptureError> {
        (**self).start()
    }
    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError> {
        (**self).next_frame(timeout_ns)
    }
}
