//! Linux webcams through the `v4l` crate (memory-mapped streaming I/O).

use std::io;
use std::path::Path;

use kestrel_types::TimeNs;
use v4l::buffer::{Flags as BufferFlags, Type as BufferType};
use v4l::capability::Flags as CapabilityFlags;
use v4l::control::{Control, Type as ControlType, Value};
use v4l::frameinterval::FrameIntervalEnum;
use v4l::framesize::FrameSizeEnum;
use v4l::io::traits::{CaptureStream, Stream as StreamTrait};
use v4l::prelude::{Device, MmapStream};
use v4l::video::Capture;
use v4l::video::capture::Parameters;
use v4l::{Format, FourCC, Fraction};

use crate::camera::mode_list;
use crate::{
    Camera, CaptureError, CaptureFormat, CapturedFrame, ControlId, ControlInfo, ControlKind, Grab,
    Interval, Mode,
};

/// Buffers the driver fills in turn: one held by Kestrel, the rest absorb scheduling
/// jitter without dropping frames.
const BUFFER_COUNT: u32 = 4;

/// A video device node, as [`list_devices`] finds it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    /// `/dev/videoN`.
    pub path: String,
    /// The driver's name for the hardware ("HD Pro Webcam C920").
    pub card: String,
    /// Driver ("uvcvideo").
    pub driver: String,
    /// Bus ("usb-0000:00:14.0-1").
    pub bus: String,
    /// Whether it streams video frames (UVC cameras also expose a metadata node that
    /// does not).
    pub is_capture: bool,
}

/// Every `/dev/video*` node, sorted by path, with what it is. Nodes that cannot be opened
/// (permissions, busy) are listed with an empty card and `is_capture: false`.
pub fn list_devices() -> Vec<DeviceInfo> {
    let mut paths: Vec<String> = std::fs::read_dir("/dev")
        .map(|entries| {
            entries
                .filter_map(Result::ok)
                .filter_map(|e| e.file_name().to_str().map(str::to_string))
                .filter(|name| name.starts_with("video"))
                .map(|name| format!("/dev/{name}"))
                .collect()
        })
        .unwrap_or_default();
    paths.sort_by_key(|p| {
        let digits: String = p.chars().filter(char::is_ascii_digit).collect();
        (digits.parse::<u64>().unwrap_or(u64::MAX), p.clone())
    });
    paths
        .into_iter()
        .map(
            |path| match guarded(|| Device::with_path(&path).and_then(|d| d.query_caps())) {
                Ok(caps) => DeviceInfo {
                    is_capture: is_streaming_capture(caps.capabilities),
                    card: caps.card,
                    driver: caps.driver,
                    bus: caps.bus,
                    path,
                },
                Err(_) => DeviceInfo {
                    path,
                    card: String::new(),
                    driver: String::new(),
                    bus: String::new(),
                    is_capture: false,
                },
            },
        )
        .collect()
}

/// Runs a `v4l` call that parses device data: `v4l` unwraps on what it does not expect
/// (card names that are not UTF-8, control types it does not know), and a camera's odd
/// answer must be an error, not a crash.
fn guarded<T>(call: impl FnOnce() -> io::Result<T>) -> io::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(call)).unwrap_or_else(|_| {
        Err(io::Error::other(
            "the v4l crate could not parse the device's answer",
        ))
    })
}

fn is_streaming_capture(caps: CapabilityFlags) -> bool {
    caps.contains(CapabilityFlags::VIDEO_CAPTURE) && caps.contains(CapabilityFlags::STREAMING)
}

/// One capture device as `kestrel cameras` shows it.
#[derive(Debug)]
pub struct CameraListing {
    /// The node.
    pub info: DeviceInfo,
    /// Its YUYV and MJPEG modes (empty when it could not be opened).
    pub modes: Vec<Mode>,
    /// Its controls with their current values (empty when it could not be opened).
    pub controls: Vec<ControlInfo>,
    /// Why it could not be opened or queried (busy, permissions), if so.
    pub error: Option<CaptureError>,
}

/// Every streaming capture device with its modes and controls (metadata nodes and other
/// non-capture nodes are left out; see [`list_devices`] for all of them).
pub fn list_cameras() -> Vec<CameraListing> {
    list_devices()
        .into_iter()
        .filter(|d| d.is_capture)
        .map(|info| {
            let queried = V4l2Camera::open(&info.path)
                .and_then(|camera| Ok((camera.modes()?, camera.controls()?)));
            match queried {
                Ok((modes, controls)) => CameraListing {
                    info,
                    modes,
                    controls,
                    error: None,
                },
                Err(e) => CameraListing {
                    info,
                    modes: Vec::new(),
                    controls: Vec::new(),
                    error: Some(e),
                },
            }
        })
        .collect()
}

fn available_devices() -> String {
    let found: Vec<String> = list_devices()
        .into_iter()
        .filter(|d| d.is_capture)
        .map(|d| format!("{} ({})", d.path, d.card))
        .collect();
    if found.is_empty() {
        "none".to_string()
    } else {
        found.join(", ")
    }
}

/// Maps an OS error on `device` to the error a user can act on.
fn os_error(device: &str, operation: &str, e: io::Error) -> CaptureError {
    match e.raw_os_error() {
        Some(code) if code == rustix::io::Errno::BUSY.raw_os_error() => CaptureError::Busy {
            device: device.to_string(),
        },
        Some(code)
            if code == rustix::io::Errno::NODEV.raw_os_error()
                || code == rustix::io::Errno::NXIO.raw_os_error() =>
        {
            CaptureError::Unplugged {
                device: device.to_string(),
            }
        }
        _ => CaptureError::Io {
            device: device.to_string(),
            operation: operation.to_string(),
            source: e,
        },
    }
}

/// A V4L2 webcam. Open it, pick a mode ([`Camera::modes`], [`crate::choose_mode`],
/// [`Camera::set_mode`]), set controls, then call [`Camera::next_frame`]; the first call
/// starts streaming.
pub struct V4l2Camera {
    path: String,
    device: Device,
    mode: Mode,
    stream: Option<MmapStream<'static>>,
    /// The first filled buffer has been dequeued (and dropped), so the `v4l` stream holds
    /// one buffer that its `next()` re-queues before dequeuing the next one.
    primed: bool,
    seq_high: u64,
    last_seq_low: Option<u32>,
}

impl std::fmt::Debug for V4l2Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Camera")
            .field("path", &self.path)
            .field("mode", &self.mode)
            .field("streaming", &self.stream.is_some())
            .finish()
    }
}

impl Drop for V4l2Camera {
    fn drop(&mut self) {
        // `v4l`'s stream panics in its drop when VIDIOC_STREAMOFF fails with anything but
        // ENODEV; a camera that fails oddly while closing must not abort the program.
        if let Some(stream) = self.stream.take() {
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || drop(stream)));
        }
    }
}

impl V4l2Camera {
    /// Opens `path` (`/dev/video0`): it must exist and be a streaming capture device. The
    /// camera stays in its current mode if that is YUYV or MJPEG, else takes its first
    /// such mode.
    pub fn open(path: &str) -> Result<Self, CaptureError> {
        if !Path::new(path).exists() {
            return Err(CaptureError::NotFound {
                device: path.to_string(),
                available: available_devices(),
            });
        }
        let device = Device::with_path(path).map_err(|e| os_error(path, "open", e))?;
        let caps =
            guarded(|| device.query_caps()).map_err(|e| os_error(path, "VIDIOC_QUERYCAP", e))?;
        if !is_streaming_capture(caps.capabilities) {
            return Err(CaptureError::NotACaptureDevice {
                device: path.to_string(),
                card: caps.card,
                driver: caps.driver,
            });
        }
        let mut camera = V4l2Camera {
            path: path.to_string(),
            device,
            mode: Mode {
                format: CaptureFormat::Yuyv,
                width: 0,
                height: 0,
                interval: Interval::from_fps(30),
            },
            stream: None,
            primed: false,
            seq_high: 0,
            last_seq_low: None,
        };
        let format = camera
            .device
            .format()
            .map_err(|e| os_error(path, "VIDIOC_G_FMT", e))?;
        let interval = camera
            .device
            .params()
            .map(|p| Interval {
                numerator: p.interval.numerator,
                denominator: p.interval.denominator,
            })
            .unwrap_or(Interval::from_fps(30));
        match CaptureFormat::from_fourcc(format.fourcc.repr) {
            Some(f) => {
                camera.mode = Mode {
                    format: f,
                    width: format.width,
                    height: format.height,
                    interval,
                };
            }
            None => {
                let modes = camera.modes()?;
                let first = modes
                    .first()
                    .copied()
                    .ok_or(CaptureError::UnsupportedMode {
                        device: path.to_string(),
                        requested: "YUYV or MJPEG".to_string(),
                        supported: format!(
                            "only {}",
                            String::from_utf8_lossy(&format.fourcc.repr).trim()
                        ),
                    })?;
                camera.set_mode(&first)?;
            }
        }
        Ok(camera)
    }

    /// The driver's name for the hardware and its bus, for listings.
    pub fn describe(&self) -> Result<DeviceInfo, CaptureError> {
        let caps = guarded(|| self.device.query_caps())
            .map_err(|e| os_error(&self.path, "VIDIOC_QUERYCAP", e))?;
        Ok(DeviceInfo {
            path: self.path.clone(),
            is_capture: is_streaming_capture(caps.capabilities),
            card: caps.card,
            driver: caps.driver,
            bus: caps.bus,
        })
    }
}

fn interval_list(intervals: Vec<v4l::frameinterval::FrameInterval>) -> Vec<Interval> {
    let mut out = Vec::new();
    for i in intervals {
        match i.interval {
            FrameIntervalEnum::Discrete(f) => out.push(Interval {
                numerator: f.numerator,
                denominator: f.denominator,
            }),
            FrameIntervalEnum::Stepwise(s) => {
                for f in [s.min, s.max] {
                    out.push(Interval {
                        numerator: f.numerator,
                        denominator: f.denominator,
                    });
                }
            }
        }
    }
    out.dedup();
    out
}

impl Camera for V4l2Camera {
    fn device(&self) -> &str {
        &self.path
    }

    fn modes(&self) -> Result<Vec<Mode>, CaptureError> {
        let path = &self.path;
        let formats = guarded(|| self.device.enum_formats())
            .map_err(|e| os_error(path, "VIDIOC_ENUM_FMT", e))?;
        let mut modes = Vec::new();
        for desc in formats {
            let Some(format) = CaptureFormat::from_fourcc(desc.fourcc.repr) else {
                continue;
            };
            let sizes = guarded(|| self.device.enum_framesizes(desc.fourcc))
                .map_err(|e| os_error(path, "VIDIOC_ENUM_FRAMESIZES", e))?;
            for size in sizes {
                let discrete: Vec<(u32, u32)> = match size.size {
                    FrameSizeEnum::Discrete(d) => vec![(d.width, d.height)],
                    // Stepwise ranges: the extremes only (UVC cameras list discrete sizes).
                    FrameSizeEnum::Stepwise(s) => {
                        vec![(s.min_width, s.min_height), (s.max_width, s.max_height)]
                    }
                };
                for (width, height) in discrete {
                    let intervals =
                        guarded(|| self.device.enum_frameintervals(desc.fourcc, width, height))
                            .map_err(|e| os_error(path, "VIDIOC_ENUM_FRAMEINTERVALS", e))?;
                    for interval in interval_list(intervals) {
                        modes.push(Mode {
                            format,
                            width,
                            height,
                            interval,
                        });
                    }
                }
            }
        }
        Ok(modes)
    }

    fn mode(&self) -> Mode {
        self.mode
    }

    fn set_mode(&mut self, mode: &Mode) -> Result<(), CaptureError> {
        let modes = self.modes()?;
        let unsupported = |modes: &[Mode]| CaptureError::UnsupportedMode {
            device: self.path.clone(),
            requested: mode.to_string(),
            supported: mode_list(modes),
        };
        if !modes.contains(mode) {
            return Err(unsupported(&modes));
        }
        if self.stream.is_some() {
            return Err(CaptureError::Setup(format!(
                "camera {}: the mode cannot change while streaming",
                self.path
            )));
        }
        let wanted = Format::new(mode.width, mode.height, FourCC::new(&mode.format.fourcc()));
        let got = self
            .device
            .set_format(&wanted)
            .map_err(|e| os_error(&self.path, "VIDIOC_S_FMT", e))?;
        if got.width != mode.width
            || got.height != mode.height
            || got.fourcc.repr != mode.format.fourcc()
        {
            return Err(unsupported(&modes));
        }
        let params = Parameters::new(Fraction::new(
            mode.interval.numerator,
            mode.interval.denominator,
        ));
        let got = self
            .device
            .set_params(&params)
            .map_err(|e| os_error(&self.path, "VIDIOC_S_PARM", e))?;
        self.mode = Mode {
            interval: Interval {
                numerator: got.interval.numerator,
                denominator: got.interval.denominator,
            },
            ..*mode
        };
        Ok(())
    }

    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError> {
        let descriptions = guarded(|| self.device.query_controls())
            .map_err(|e| os_error(&self.path, "VIDIOC_QUERY_EXT_CTRL", e))?;
        let mut out = Vec::new();
        for d in descriptions {
            let kind = match d.typ {
                ControlType::Integer | ControlType::Integer64 => ControlKind::Integer,
                ControlType::Boolean => ControlKind::Boolean,
                ControlType::Menu | ControlType::IntegerMenu => ControlKind::Menu(
                    d.items
                        .iter()
                        .flatten()
                        .map(|(index, item)| (i64::from(*index), item.to_string()))
                        .collect(),
                ),
                ControlType::CtrlClass => continue,
                _ => ControlKind::Other,
            };
            let value = match kind {
                ControlKind::Other => None,
                _ => match self.device.control(d.id) {
                    Ok(Control {
                        value: Value::Integer(v),
                        ..
                    }) => Some(v),
                    Ok(Control {
                        value: Value::Boolean(b),
                        ..
                    }) => Some(i64::from(b)),
                    _ => None,
                },
            };
            out.push(ControlInfo {
                id: ControlId(d.id),
                name: d.name,
                kind,
                min: d.minimum,
                max: d.maximum,
                step: d.step,
                default: d.default,
                value,
            });
        }
        Ok(out)
    }

    fn set_control(&mut self, id: ControlId, value: i64) -> Result<(), CaptureError> {
        let controls = self.controls()?;
        let control = controls.iter().find(|c| c.id == id).ok_or_else(|| {
            CaptureError::UnsupportedControl {
                device: self.path.clone(),
                control: format!("0x{:08x}", id.0),
                supported: controls
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            }
        })?;
        control.check(&self.path, value)?;
        let value = match control.kind {
            ControlKind::Boolean => Value::Boolean(value != 0),
            _ => Value::Integer(value),
        };
        self.device
            .set_control(Control { id: id.0, value })
            .map_err(|e| os_error(&self.path, &format!("setting {}", control.name), e))
    }

    fn start(&mut self) -> Result<(), CaptureError> {
        if self.stream.is_some() {
            return Ok(());
        }
        let path = self.path.clone();
        let mut stream =
            MmapStream::with_buffers(&self.device, BufferType::VideoCapture, BUFFER_COUNT)
                .map_err(|e| os_error(&path, "VIDIOC_REQBUFS/mmap", e))?;
        for index in 0..BUFFER_COUNT as usize {
            if let Err(e) = CaptureStream::queue(&mut stream, index) {
                // A driver may grant fewer buffers than asked; two are enough to stream.
                if index < 2 || e.raw_os_error() != Some(rustix::io::Errno::INVAL.raw_os_error()) {
                    return Err(os_error(&path, "VIDIOC_QBUF", e));
                }
                break;
            }
        }
        if let Err(e) = StreamTrait::start(&mut stream) {
            return Err(
                if e.raw_os_error() == Some(rustix::io::Errno::NOSPC.raw_os_error()) {
                    CaptureError::UsbBandwidth {
                        device: path,
                        mode: self.mode.to_string(),
                    }
                } else {
                    os_error(&path, "VIDIOC_STREAMON", e)
                },
            );
        }
        self.stream = Some(stream);
        self.primed = false;
        Ok(())
    }

    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError> {
        self.start()?;
        let path = self.path.clone();
        let mode = self.mode;
        let timeout_ms = i32::try_from(timeout_ns.div_ceil(1_000_000)).unwrap_or(i32::MAX);
        let handle = self.device.handle();
        // Wait for a filled buffer here: `v4l`'s own timeout leaves its stream unable to
        // go on (it would re-queue a buffer that is already queued).
        let wait = |timeout_ms: i32| -> Result<bool, CaptureError> {
            handle
                .poll(POLLIN, timeout_ms)
                .map(|ready| ready > 0)
                .map_err(|e| os_error(&path, "poll", e))
        };
        let Some(stream) = self.stream.as_mut() else {
            return Err(CaptureError::Unplugged { device: path });
        };
        if !self.primed {
            // `v4l`'s `next()` re-queues the buffer it handed out last before dequeuing;
            // dequeue the very first one ourselves so that buffer exists. That frame is not
            // handed out (its bytes are only reachable through `next()`).
            if !wait(timeout_ms)? {
                return Ok(Grab::TimedOut);
            }
            CaptureStream::dequeue(stream).map_err(|e| dequeue_error(&path, e))?;
            self.primed = true;
        }
        if !wait(timeout_ms)? {
            return Ok(Grab::TimedOut);
        }
        let (data, meta) = CaptureStream::next(stream).map_err(|e| dequeue_error(&path, e))?;
        let used = (meta.bytesused as usize).min(data.len());
        let corrupt = meta.flags.contains(BufferFlags::ERROR);
        let t_capture_ns = (meta.timestamp.sec.max(0) as TimeNs) * 1_000_000_000
            + (meta.timestamp.usec.max(0) as TimeNs) * 1_000;
        let seq = widen_seq(&mut self.seq_high, &mut self.last_seq_low, meta.sequence);
        Ok(Grab::Frame(CapturedFrame {
            seq,
            t_capture_ns,
            format: mode.format,
            width: mode.width,
            height: mode.height,
            data: &data[..used],
            corrupt,
            t_dequeued_ns: None,
        }))
    }
}

/// `POLLIN`, the same value on every Linux architecture.
const POLLIN: i16 = 0x0001;

/// A failed QBUF/DQBUF: after an unplug the kernel answers ENODEV, or EIO/EPIPE once the
/// queue has errored out because of it.
fn dequeue_error(path: &str, e: io::Error) -> CaptureError {
    let unplugged = [
        rustix::io::Errno::NODEV,
        rustix::io::Errno::IO,
        rustix::io::Errno::PIPE,
    ]
    .iter()
    .any(|errno| e.raw_os_error() == Some(errno.raw_os_error()));
    if unplugged {
        CaptureError::Unplugged {
            device: path.to_string(),
        }
    } else {
        os_error(path, "VIDIOC_QBUF/DQBUF", e)
    }
}

/// Widens the kernel's 32-bit sequence number past wrap-around.
fn widen_seq(high: &mut u64, last_low: &mut Option<u32>, low: u32) -> u64 {
    if let Some(last) = *last_low
        && low < last
        && last - low > u32::MAX / 2
    {
        *high += 1 << 32;
    }
    *last_low = Some(low);
    *high + u64::from(low)
}

#[cfg(test)]
mod tests {
    use super::widen_seq;

    #[test]
    fn sequence_numbers_widen_past_the_32_bit_wrap() {
        let (mut high, mut last) = (0, None);
        let got: Vec<u64> = [u32::MAX - 1, u32::MAX, 0, 1, 1, 3]
            .into_iter()
            .map(|low| widen_seq(&mut high, &mut last, low))
            .collect();
        let wrap = 1u64 << 32;
        assert_eq!(
            got,
            vec![wrap - 2, wrap - 1, wrap, wrap + 1, wrap + 1, wrap + 3]
        );
    }
}
