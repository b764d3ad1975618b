//! N unsynchronised cameras as one [`FrameSource`]: frames paired by capture time.
//!
//! Pairing rule. The next set's reference time `t0` is the earliest capture time among the
//! frames waiting (one queue per camera). A camera's frame belongs to the set when it was
//! captured in `[t0, t0 + window]` (`window`: half the shortest frame interval, so a
//! camera can never put two frames into one set at its native rate). A camera is decided
//! for the set when its next frame is known: inside the window (in the set) or after it
//! (not in the set: `frame: None`). The set goes out as soon as every camera is decided, or
//! when the clock passes `t0 + window + max_latency` (the allowance for transfer and driver
//! delay): a camera still silent then is missing from the set. A frame that arrives after
//! its set went out (captured at or before that set's window end) is dropped and counted.

use std::collections::VecDeque;
use std::fmt;

use kestrel_types::{Frame, FrameSet, FrameSlot, FrameSource, PixelFormat, RawEncoding, TimeNs};

use crate::camera::OwnedFrame;
use crate::{Camera, CaptureError, CaptureFormat, Clock, Grab, MjpegDecoder, MjpegOutput};

/// How frames are paired, waited for and decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairingConfig {
    /// Frames pair when captured within this of the set's reference time. `None`: half the
    /// shortest frame interval of the cameras.
    pub window_ns: Option<TimeNs>,
    /// How long after a set's window closes a missing camera is waited for. `None`: two
    /// frame intervals (UVC MJPEG frames reach the host roughly one interval after capture).
    pub max_latency_ns: Option<TimeNs>,
    /// A camera that gives no frame for this long fails the source with
    /// [`CaptureError::Stalled`].
    pub stall_ns: TimeNs,
    /// The layout MJPEG frames are decoded to.
    pub mjpeg_output: MjpegOutput,
    /// Keep the MJPEG bytes in each slot's `raw` (for recordings).
    pub keep_raw: bool,
    /// Decode the MJPEG frames of a set side by side, one thread per camera (off: one
    /// after the other on the calling thread, e.g. on a single core).
    pub parallel_decode: bool,
}

impl Default for PairingConfig {
    fn default() -> Self {
        PairingConfig {
            window_ns: None,
            max_latency_ns: None,
            stall_ns: 3_000_000_000,
            mjpeg_output: MjpegOutput::Rgb8,
            keep_raw: true,
            parallel_decode: true,
        }
    }
}

/// One camera's counters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraStats {
    /// The camera's device name.
    pub device: String,
    /// Frames received from the camera.
    pub frames: u64,
    /// Frames that went into a set.
    pub paired: u64,
    /// Frames the camera or driver dropped (sequence-number gaps).
    pub dropped: u64,
    /// Frames that arrived after their set had gone out.
    pub late: u64,
    /// Frames flagged corrupt by the driver or that did not decode.
    pub corrupt: u64,
    /// Sets this camera was missing from.
    pub missing: u64,
    /// Frame rate from capture timestamps, over the last full second (0 until then).
    pub fps: f64,
    fps_window_start_ns: Option<TimeNs>,
    fps_window_frames: u64,
}

impl CameraStats {
    fn record_capture(&mut self, t_ns: TimeNs) {
        self.frames += 1;
        match self.fps_window_start_ns {
            None => {
                self.fps_window_start_ns = Some(t_ns);
                self.fps_window_frames = 0;
            }
            Some(start) => {
                self.fps_window_frames += 1;
                let span = t_ns.saturating_sub(start);
                if span >= 1_000_000_000 {
                    self.fps = self.fps_window_frames as f64 * 1e9 / span as f64;
                    self.fps_window_start_ns = Some(t_ns);
                    self.fps_window_frames = 0;
                }
            }
        }
    }
}

/// What a [`LiveSource`] has seen so far, for a status line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CaptureStats {
    /// One entry per camera, in the source's order.
    pub cameras: Vec<CameraStats>,
    /// Sets emitted.
    pub sets: u64,
    /// Sets with at least one camera missing.
    pub incomplete_sets: u64,
    /// Capture-time skew of the last set (latest minus earliest frame), ns.
    pub last_skew_ns: TimeNs,
    /// Largest skew so far, ns.
    pub max_skew_ns: TimeNs,
}

impl fmt::Display for CaptureStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in &self.cameras {
            write!(
                f,
                "{} {:.1} fps ({} dropped, {} late, {} corrupt) | ",
                c.device, c.fps, c.dropped, c.late, c.corrupt
            )?;
        }
        write!(
            f,
            "sets {} ({} incomplete), skew {:.1} ms (max {:.1})",
            self.sets,
            self.incomplete_sets,
            self.last_skew_ns as f64 / 1e6,
            self.max_skew_ns as f64 / 1e6
        )
    }
}

/// A frame taken from a camera and waiting for its set.
type Pending = OwnedFrame;

/// One camera and its queue.
#[derive(Debug)]
struct Lane<C> {
    camera: C,
    /// This camera's own decoder, so that the cameras of a set decode in parallel.
    decoder: MjpegDecoder,
    pending: VecDeque<Pending>,
    /// Byte buffers to reuse for pending frames.
    pool: Vec<Vec<u8>>,
    /// A decoded-frame buffer kept while the camera's slot is empty.
    spare_frame: Option<Frame>,
    last_seq: Option<u64>,
    dropped_since_set: u64,
    last_frame_at_ns: TimeNs,
    ended: bool,
}

/// At most this many frames wait per camera; older ones are dropped (and counted late).
const MAX_PENDING: usize = 4;

/// N cameras as one [`FrameSource`] (see the module notes for the pairing rule). Each slot
/// gets its camera's frame with its own capture time and sequence number, the MJPEG bytes
/// in `raw`, `t_available_ns` when the frame was taken from the driver (before decoding;
/// exact when the camera runs in its own [`crate::CaptureThread`], otherwise when this
/// source polled it), and `dropped_before` counting sequence gaps, late and corrupt frames
/// since the previous set. The MJPEG frames of a set are decoded in parallel, one thread
/// per camera; [`LiveSource::last_decode_ns`] is how long that took.
#[derive(Debug)]
pub struct LiveSource<C: Camera, K: Clock> {
    lanes: Vec<Lane<C>>,
    clock: K,
    /// Wall time of the last set's decoding, on `clock`.
    last_decode_ns: TimeNs,
    window_ns: TimeNs,
    max_latency_ns: TimeNs,
    interval_ns: TimeNs,
    config: PairingConfig,
    /// End of the last emitted set's window: frames captured up to here are late.
    last_close_ns: Option<TimeNs>,
    next_index: u64,
    started: bool,
    stats: CaptureStats,
}

impl<C: Camera, K: Clock> LiveSource<C, K> {
    /// A source over `cameras` (in rig order), already in their modes and controls, timed
    /// by `clock` (the cameras' timestamp clock: `MonotonicClock` for V4L2). The cameras
    /// start streaming at the first [`FrameSource::next_set`].
    pub fn new(cameras: Vec<C>, clock: K, config: PairingConfig) -> Result<Self, CaptureError> {
        if cameras.is_empty() {
            return Err(CaptureError::Setup("no cameras given".to_string()));
        }
        let mut interval_ns = TimeNs::MAX;
        for c in &cameras {
            let ns = c.mode().interval.ns();
            if ns == 0 {
                return Err(CaptureError::Setup(format!(
                    "camera {} has no frame interval in its mode {}",
                    c.device(),
                    c.mode()
                )));
            }
            interval_ns = interval_ns.min(ns);
        }
        let now = clock.now_ns();
        let stats = CaptureStats {
            cameras: cameras
                .iter()
                .map(|c| CameraStats {
                    device: c.device().to_string(),
                    ..CameraStats::default()
                })
                .collect(),
            ..CaptureStats::default()
        };
        let lanes = cameras
            .into_iter()
            .map(|camera| Lane {
                camera,
                decoder: MjpegDecoder::new(config.mjpeg_output),
                pending: VecDeque::new(),
                pool: Vec::new(),
                spare_frame: None,
                last_seq: None,
                dropped_since_set: 0,
                last_frame_at_ns: now,
                ended: false,
            })
            .collect();
        Ok(LiveSource {
            lanes,
            clock,
            last_decode_ns: 0,
            window_ns: config.window_ns.unwrap_or(interval_ns / 2),
            max_latency_ns: config.max_latency_ns.unwrap_or(2 * interval_ns),
            interval_ns,
            config,
            last_close_ns: None,
            next_index: 0,
            started: false,
            stats,
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> &CaptureStats {
        &self.stats
    }

    /// How long decoding the last set's frames took (all cameras, in parallel), ns on the
    /// source's clock: the part of "frame available → pose" spent before the set is handed
    /// over.
    pub fn last_decode_ns(&self) -> TimeNs {
        self.last_decode_ns
    }

    /// The pairing window in use, ns.
    pub fn window_ns(&self) -> TimeNs {
        self.window_ns
    }

    /// The cameras, in order.
    pub fn cameras(&self) -> impl Iterator<Item = &C> {
        self.lanes.iter().map(|l| &l.camera)
    }

    /// Takes at most one frame from camera `i`, waiting up to `timeout_ns`. Returns whether
    /// one was queued.
    fn grab(&mut self, i: usize, timeout_ns: TimeNs) -> Result<bool, CaptureError> {
        let last_close = self.last_close_ns;
        let now_before = self.clock.now_ns();
        let lane = &mut self.lanes[i];
        let stats = &mut self.stats.cameras[i];
        let frame = match lane.camera.next_frame(timeout_ns)? {
            Grab::Frame(frame) => frame,
            Grab::TimedOut => {
                let waited = self.clock.now_ns().saturating_sub(lane.last_frame_at_ns);
                if waited > self.config.stall_ns {
                    return Err(CaptureError::Stalled {
                        device: lane.camera.device().to_string(),
                        waited_ms: waited / 1_000_000,
                        interval_ms: self.interval_ns as f64 / 1e6,
                    });
                }
                return Ok(false);
            }
            Grab::Ended => {
                lane.ended = true;
                return Ok(false);
            }
        };
        let now_after = self.clock.now_ns();
        lane.last_frame_at_ns = now_before.max(now_after);
        let t_dequeued_ns = frame.t_dequeued_ns.unwrap_or(now_after);
        stats.record_capture(frame.t_capture_ns);
        if let Some(last) = lane.last_seq
            && frame.seq > last + 1
        {
            let gap = frame.seq - last - 1;
            stats.dropped += gap;
            lane.dropped_since_set += gap;
        }
        lane.last_seq = Some(frame.seq);
        if frame.corrupt {
            stats.corrupt += 1;
            lane.dropped_since_set += 1;
            return Ok(false);
        }
        if last_close.is_some_and(|close| frame.t_capture_ns <= close) {
            stats.late += 1;
            lane.dropped_since_set += 1;
            return Ok(false);
        }
        if lane.pending.len() >= MAX_PENDING
            && let Some(old) = lane.pending.pop_front()
        {
            stats.late += 1;
            lane.dropped_since_set += 1;
            lane.pool.push(old.bytes);
        }
        let bytes = lane.pool.pop().unwrap_or_default();
        lane.pending
            .push_back(OwnedFrame::copy_of(&frame, t_dequeued_ns, bytes));
        Ok(true)
    }

    /// Fills `set` from the queues: every camera's head frame captured by `close_ns`.
    fn emit(&mut self, set: &mut FrameSet, close_ns: TimeNs) {
        set.index = self.next_index;
        self.next_index += 1;
        set.slots.resize_with(self.lanes.len(), FrameSlot::default);
        let mut missing = false;
        // 1. Each camera's frame for the set, and a buffer to decode it into.
        let mut work: Vec<Option<(Pending, Frame)>> = Vec::with_capacity(self.lanes.len());
        for (i, (lane, slot)) in self.lanes.iter_mut().zip(set.slots.iter_mut()).enumerate() {
            if let RawEncoding::Mjpeg(bytes) = std::mem::take(&mut slot.raw) {
                lane.pool.push(bytes);
            }
            slot.t_available_ns = None;
            let head_in_set = lane
                .pending
                .front()
                .is_some_and(|p| p.t_capture_ns <= close_ns);
            let taken = if head_in_set {
                lane.pending.pop_front()
            } else {
                None
            };
            let Some(pending) = taken else {
                if let Some(frame) = slot.frame.take() {
                    lane.spare_frame = Some(frame);
                }
                slot.dropped_before = std::mem::take(&mut lane.dropped_since_set);
                self.stats.cameras[i].missing += 1;
                missing = true;
                work.push(None);
                continue;
            };
            let mut frame = slot
                .frame
                .take()
                .or_else(|| lane.spare_frame.take())
                .unwrap_or_else(|| Frame {
                    camera: i,
                    seq: 0,
                    t_ns: 0,
                    width: 0,
                    height: 0,
                    format: PixelFormat::Rgb8,
                    data: Vec::new(),
                });
            frame.camera = i;
            frame.seq = pending.seq;
            frame.t_ns = pending.t_capture_ns;
            work.push(Some((pending, frame)));
        }
        // 2. Decode, the cameras side by side.
        let t_decode = self.clock.now_ns();
        let ok = decode_all(&mut self.lanes, &mut work, self.config.parallel_decode);
        self.last_decode_ns = self.clock.now_ns().saturating_sub(t_decode);
        // 3. Into the slots.
        for (i, ((lane, slot), (item, ok))) in self
            .lanes
            .iter_mut()
            .zip(set.slots.iter_mut())
            .zip(work.into_iter().zip(ok))
            .enumerate()
        {
            let Some((pending, frame)) = item else {
                continue;
            };
            let stats = &mut self.stats.cameras[i];
            if ok {
                stats.paired += 1;
                slot.frame = Some(frame);
                slot.t_available_ns = Some(pending.t_dequeued_ns);
                slot.dropped_before = std::mem::take(&mut lane.dropped_since_set);
                if pending.format == CaptureFormat::Mjpeg && self.config.keep_raw {
                    slot.raw = RawEncoding::Mjpeg(pending.bytes);
                } else {
                    lane.pool.push(pending.bytes);
                }
            } else {
                // A bad frame is data: the slot stays empty and the frame counts as dropped.
                stats.corrupt += 1;
                stats.missing += 1;
                missing = true;
                lane.spare_frame = Some(frame);
                lane.pool.push(pending.bytes);
                slot.dropped_before = std::mem::take(&mut lane.dropped_since_set) + 1;
            }
        }
        self.last_close_ns = Some(close_ns);
        let skew = set.skew_ns();
        self.stats.sets += 1;
        if missing {
            self.stats.incomplete_sets += 1;
        }
        self.stats.last_skew_ns = skew;
        self.stats.max_skew_ns = self.stats.max_skew_ns.max(skew);
    }
}

/// Decodes (MJPEG) or copies (YUYV) each camera's frame of a set into its buffer; whether
/// each worked. With two or more MJPEG frames, each decodes on its own thread (the last on
/// this one), so a set's decode takes about one frame's time instead of the sum.
fn decode_all<C: Camera>(
    lanes: &mut [Lane<C>],
    work: &mut [Option<(Pending, Frame)>],
    parallel: bool,
) -> Vec<bool> {
    // One entry per camera; `false` for cameras without a frame (never read).
    let mut ok = vec![false; work.len()];
    let mjpeg = work
        .iter()
        .flatten()
        .filter(|(p, _)| p.format == CaptureFormat::Mjpeg)
        .count();
    let mut jobs = lanes
        .iter_mut()
        .zip(work.iter_mut())
        .zip(ok.iter_mut())
        .filter_map(|((lane, item), ok)| {
            Some((lane.camera.device(), &mut lane.decoder, item.as_mut()?, ok))
        });
    if parallel && mjpeg >= 2 {
        std::thread::scope(|scope| {
            let last = jobs.next();
            let handles: Vec<_> = jobs
                .map(|(device, decoder, item, ok)| {
                    scope.spawn(move || *ok = decode_one(device, decoder, item))
                })
                .collect();
            if let Some((device, decoder, item, ok)) = last {
                *ok = decode_one(device, decoder, item);
            }
            // A decoder that panicked gave no frame: its slot stays `false` (corrupt).
            for h in handles {
                let _ = h.join();
            }
        });
    } else {
        for (device, decoder, item, ok) in jobs {
            *ok = decode_one(device, decoder, item);
        }
    }
    ok
}

/// One camera's frame into `frame`: YUYV copied (when its size is right), MJPEG decoded.
fn decode_one(
    device: &str,
    decoder: &mut MjpegDecoder,
    (pending, frame): &mut (Pending, Frame),
) -> bool {
    match pending.format {
        CaptureFormat::Yuyv => {
            let expected = pending.width as usize * pending.height as usize * 2;
            if pending.bytes.len() != expected {
                return false;
            }
            frame.width = pending.width;
            frame.height = pending.height;
            frame.format = PixelFormat::Yuyv;
            frame.data.clear();
            frame.data.extend_from_slice(&pending.bytes);
            true
        }
        CaptureFormat::Mjpeg => {
            let what = format!("camera {device} frame {}", pending.seq);
            decoder.decode_into(&pending.bytes, frame, &what).is_ok()
        }
    }
}

impl<C: Camera, K: Clock> FrameSource for LiveSource<C, K> {
    type Error = CaptureError;

    fn camera_count(&self) -> usize {
        self.lanes.len()
    }

    fn decode_ns(&self) -> Option<TimeNs> {
        Some(self.last_decode_ns)
    }

    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, CaptureError> {
        if !self.started {
            // Start every camera before waiting on any, so none drops frames while another
            // is still starting; the stall timers run from here.
            for lane in &mut self.lanes {
                lane.camera.start()?;
            }
            let now = self.clock.now_ns();
            for lane in &mut self.lanes {
                lane.last_frame_at_ns = now;
            }
            self.started = true;
        }
        loop {
            // Take whatever is ready from cameras with nothing queued.
            for i in 0..self.lanes.len() {
                if self.lanes[i].pending.is_empty() && !self.lanes[i].ended {
                    self.grab(i, 0)?;
                }
            }
            let t0 = self
                .lanes
                .iter()
                .filter_map(|l| l.pending.front().map(|p| p.t_capture_ns))
                .min();
            let Some(t0) = t0 else {
                if self.lanes.iter().all(|l| l.ended) {
                    return Ok(false);
                }
                // Nothing anywhere: wait on each live camera in turn.
                let slice = self.window_ns.max(1);
                for i in 0..self.lanes.len() {
                    if !self.lanes[i].ended && self.grab(i, slice)? {
                        break;
                    }
                }
                continue;
            };
            let close = t0.saturating_add(self.window_ns);
            let deadline = close.saturating_add(self.max_latency_ns);
            let undecided = self
                .lanes
                .iter()
                .position(|l| l.pending.is_empty() && !l.ended);
            let now = self.clock.now_ns();
            match undecided {
                Some(i) if now < deadline => {
                    self.grab(i, deadline - now)?;
                }
                _ => {
                    self.emit(set, close);
                    return Ok(true);
                }
            }
        }
    }
}
