//! A scripted camera for tests: plays back given buffers at given times.

use std::collections::VecDeque;
use std::sync::Arc;

use kestrel_types::TimeNs;

use crate::camera::mode_list;
use crate::{
    Camera, CaptureError, CapturedFrame, Clock, ControlId, ControlInfo, ControlKind, Grab,
    ManualClock, Mode,
};

/// One scripted frame.
#[derive(Debug, Clone)]
pub struct FakeFrame {
    /// Sequence number the "driver" reports.
    pub seq: u64,
    /// Capture timestamp.
    pub t_capture_ns: TimeNs,
    /// When the frame can be dequeued (capture + transfer); the camera's clock is advanced
    /// to this time when the frame is handed out.
    pub t_available_ns: TimeNs,
    /// The bytes (YUYV pixels or a JPEG, as the mode says).
    pub data: Arc<[u8]>,
    /// Flag the buffer as corrupted, as a driver does with `V4L2_BUF_FLAG_ERROR`.
    pub corrupt: bool,
}

/// One step of a [`FakeCamera`]'s script.
#[derive(Debug, Clone)]
pub enum FakeEvent {
    /// A frame.
    Frame(FakeFrame),
    /// The device disappears at `t_ns`: from then on every call fails with
    /// [`CaptureError::Unplugged`].
    Unplug {
        /// When.
        t_ns: TimeNs,
    },
}

/// A [`Camera`] that plays back a script of frames on a shared [`ManualClock`]: waiting
/// for a frame moves the clock to the frame's availability time (or by the timeout), so
/// several fake cameras and a [`crate::LiveSource`] on one clock run deterministically.
#[derive(Debug, Clone)]
pub struct FakeCamera {
    device: String,
    mode: Mode,
    modes: Vec<Mode>,
    controls: Vec<ControlInfo>,
    clock: ManualClock,
    script: VecDeque<FakeEvent>,
    current: Option<FakeFrame>,
    next_seq: u64,
    unplugged: bool,
}

impl FakeCamera {
    /// A camera named `device` in `mode` (its only mode until [`FakeCamera::with_modes`]),
    /// with the usual UVC exposure and gain controls, and an empty script.
    pub fn new(device: &str, mode: Mode, clock: ManualClock) -> Self {
        FakeCamera {
            device: device.to_string(),
            mode,
            modes: vec![mode],
            controls: default_controls(),
            clock,
            script: VecDeque::new(),
            current: None,
            next_seq: 0,
            unplugged: false,
        }
    }

    /// A camera that delivers `count` frames, frame `i` captured at
    /// `t0_ns + i * interval` and available `latency_ns` later, its bytes cycling through
    /// `buffers`.
    pub fn periodic(
        device: &str,
        mode: Mode,
        clock: ManualClock,
        buffers: &[Arc<[u8]>],
        count: usize,
        t0_ns: TimeNs,
        latency_ns: TimeNs,
    ) -> Self {
        let mut camera = FakeCamera::new(device, mode, clock);
        let interval = mode.interval.ns();
        for i in 0..count {
            if let Some(data) = buffers.get(i % buffers.len().max(1)) {
                camera.push_frame(t0_ns + i as TimeNs * interval, latency_ns, data.clone());
            }
        }
        camera
    }

    /// Replaces the modes the camera lists (the current mode stays as it is).
    pub fn with_modes(mut self, modes: Vec<Mode>) -> Self {
        self.modes = modes;
        self
    }

    /// Replaces the controls the camera lists.
    pub fn with_controls(mut self, controls: Vec<ControlInfo>) -> Self {
        self.controls = controls;
        self
    }

    /// Appends a frame captured at `t_capture_ns`, available `latency_ns` later, with the
    /// next sequence number.
    pub fn push_frame(
        &mut self,
        t_capture_ns: TimeNs,
        latency_ns: TimeNs,
        data: Arc<[u8]>,
    ) -> &mut Self {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.script.push_back(FakeEvent::Frame(FakeFrame {
            seq,
            t_capture_ns,
            t_available_ns: t_capture_ns + latency_ns,
            data,
            corrupt: false,
        }));
        self
    }

    /// Appends a script event as it is (its sequence number is not changed).
    pub fn push(&mut self, event: FakeEvent) -> &mut Self {
        if let FakeEvent::Frame(f) = &event {
            self.next_seq = self.next_seq.max(f.seq + 1);
        }
        self.script.push_back(event);
        self
    }

    /// Removes the scripted frame with sequence number `seq`, as if the driver dropped it:
    /// the sequence numbers after it keep their values, so a gap appears.
    pub fn drop_seq(&mut self, seq: u64) -> &mut Self {
        self.script
            .retain(|e| !matches!(e, FakeEvent::Frame(f) if f.seq == seq));
        self
    }

    /// Removes every scripted frame from sequence number `seq` on and unplugs the camera
    /// when that frame would have been captured.
    pub fn unplug_at_seq(&mut self, seq: u64) -> &mut Self {
        let t_ns = self.script.iter().find_map(|e| match e {
            FakeEvent::Frame(f) if f.seq >= seq => Some(f.t_capture_ns),
            _ => None,
        });
        if let Some(t_ns) = t_ns {
            self.script
                .retain(|e| !matches!(e, FakeEvent::Frame(f) if f.seq >= seq));
            self.script.push_back(FakeEvent::Unplug { t_ns });
        }
        self
    }

    /// Delays every scripted frame's availability by `delay_ns` (a camera whose frames
    /// arrive late).
    pub fn delay_all(&mut self, delay_ns: TimeNs) -> &mut Self {
        for e in &mut self.script {
            if let FakeEvent::Frame(f) = e {
                f.t_available_ns += delay_ns;
            }
        }
        self
    }

    /// The current value of a control, if the camera has it.
    pub fn control_value(&self, id: ControlId) -> Option<i64> {
        self.controls
            .iter()
            .find(|c| c.id == id)
            .and_then(|c| c.value)
    }
}

/// Controls like a typical UVC webcam's.
fn default_controls() -> Vec<ControlInfo> {
    // An integer control in `min..=max` by `step`, and a boolean one, with their default
    // and current values.
    let integer = |id, name: &str, (min, max, step), default, value| ControlInfo {
        id,
        name: name.to_string(),
        kind: ControlKind::Integer,
        min,
        max,
        step,
        default,
        value: Some(value),
    };
    let boolean = |id, name: &str, default, value| ControlInfo {
        kind: ControlKind::Boolean,
        ..integer(id, name, (0, 1, 1), default, value)
    };
    vec![
        integer(ControlId::GAIN, "Gain", (0, 255, 1), 32, 32),
        ControlInfo {
            id: ControlId::EXPOSURE_AUTO,
            name: "Auto Exposure".to_string(),
            kind: ControlKind::Menu(vec![
                (1, "Manual Mode".to_string()),
                (3, "Aperture Priority Mode".to_string()),
            ]),
            min: 0,
            max: 3,
            step: 1,
            default: 3,
            value: Some(3),
        },
        integer(
            ControlId::EXPOSURE_ABSOLUTE,
            "Exposure Time, Absolute",
            (3, 2047, 1),
            250,
            250,
        ),
        boolean(
            ControlId::EXPOSURE_AUTO_PRIORITY,
            "Exposure, Dynamic Framerate",
            0,
            1,
        ),
        boolean(
            ControlId::AUTO_WHITE_BALANCE,
            "White Balance, Automatic",
            1,
            1,
        ),
        // The current temperature: what the auto white balance settled on.
        integer(
            ControlId::WHITE_BALANCE_TEMPERATURE,
            "White Balance Temperature",
            (2800, 6500, 10),
            4600,
            5230,
        ),
        boolean(ControlId::FOCUS_AUTO, "Focus, Automatic Continuous", 1, 1),
        // The current focus: where the auto focus settled.
        integer(
            ControlId::FOCUS_ABSOLUTE,
            "Focus, Absolute",
            (0, 250, 5),
            0,
            35,
        ),
    ]
}

impl Camera for FakeCamera {
    fn device(&self) -> &str {
        &self.device
    }

    fn modes(&self) -> Result<Vec<Mode>, CaptureError> {
        if self.unplugged {
            return Err(CaptureError::Unplugged {
                device: self.device.clone(),
            });
        }
        Ok(self.modes.clone())
    }

    fn mode(&self) -> Mode {
        self.mode
    }

    fn set_mode(&mut self, mode: &Mode) -> Result<(), CaptureError> {
        if !self.modes.contains(mode) {
            return Err(CaptureError::UnsupportedMode {
                device: self.device.clone(),
                requested: mode.to_string(),
                supported: mode_list(&self.modes),
            });
        }
        self.mode = *mode;
        Ok(())
    }

    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError> {
        Ok(self.controls.clone())
    }

    fn set_control(&mut self, id: ControlId, value: i64) -> Result<(), CaptureError> {
        let device = self.device.clone();
        let supported = self
            .controls
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let control = self.controls.iter_mut().find(|c| c.id == id).ok_or(
            CaptureError::UnsupportedControl {
                device,
                control: format!("0x{:08x}", id.0),
                supported,
            },
        )?;
        control.check(&self.device, value)?;
        control.value = Some(value);
        Ok(())
    }

    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError> {
        let unplugged = || CaptureError::Unplugged {
            device: self.device.clone(),
        };
        if self.unplugged {
            return Err(unplugged());
        }
        let now = self.clock.now_ns();
        let deadline = now.saturating_add(timeout_ns);
        match self.script.front() {
            None => Ok(Grab::Ended),
            Some(FakeEvent::Unplug { t_ns }) => {
                if *t_ns <= deadline {
                    self.clock.advance_to(*t_ns);
                    self.unplugged = true;
                    self.script.clear();
                    Err(unplugged())
                } else {
                    self.clock.advance_to(deadline);
                    Ok(Grab::TimedOut)
                }
            }
            Some(FakeEvent::Frame(f)) if f.t_available_ns > deadline => {
                self.clock.advance_to(deadline);
                Ok(Grab::TimedOut)
            }
            Some(FakeEvent::Frame(_)) => {
                let Some(FakeEvent::Frame(f)) = self.script.pop_front() else {
                    return Ok(Grab::Ended);
                };
                self.clock.advance_to(f.t_available_ns);
                let frame = self.current.insert(f);
                Ok(Grab::Frame(CapturedFrame {
                    seq: frame.seq,
                    t_capture_ns: frame.t_capture_ns,
                    format: self.mode.format,
                    width: self.mode.width,
                    height: self.mode.height,
                    data: &frame.data,
                    corrupt: frame.corrupt,
                    t_dequeued_ns: None,
                }))
            }
        }
    }
}
