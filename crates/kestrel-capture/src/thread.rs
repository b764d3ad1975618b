//! A camera read by a thread of its own.
//!
//! [`crate::LiveSource`] reads its cameras from one thread: while it waits on one camera
//! for the rest of a set, the next frame of another sits in the kernel's queue, and the
//! time the source receives it is late by that wait. [`CaptureThread`] moves the camera
//! into a thread that takes every frame from the driver as soon as it is ready and stamps
//! that moment ([`crate::CapturedFrame::t_dequeued_ns`]), so each slot's
//! `t_available_ns` is its own camera's, and "frame available → pose" is measured from
//! when the frame really was available.
//!
//! The thread keeps at most [`QUEUE_FRAMES`] frames; when the consumer falls behind, the
//! oldest is dropped, and shows up downstream as a sequence gap (a dropped frame), like a
//! frame the driver dropped. Buffers are recycled: after the first frames no allocation.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kestrel_types::TimeNs;

use crate::camera::OwnedFrame;
use crate::{Camera, CaptureError, Clock, ControlId, ControlInfo, Grab, Mode};

/// Frames the capture thread holds for the consumer (two frame intervals of slack on top
/// of the pairing's own queue, [`crate::LiveSource`]'s four).
pub const QUEUE_FRAMES: usize = 4;

/// How often the capture thread looks at the stop flag while its camera gives nothing.
const POLL_NS: TimeNs = 50_000_000;

/// One frame taken from the camera, owned.
type Held = OwnedFrame;

/// How the capture thread ended.
#[derive(Debug)]
enum End {
    /// The camera has no more frames (a played-back script).
    Ended,
    /// The camera failed; handed to the consumer once.
    Failed(CaptureError),
}

#[derive(Debug, Default)]
struct Queue {
    frames: VecDeque<Held>,
    spare: Vec<Vec<u8>>,
    end: Option<End>,
    /// Frames dropped because the consumer did not keep up.
    overflowed: u64,
}

#[derive(Debug, Default)]
struct Shared {
    queue: Mutex<Queue>,
    ready: Condvar,
    stop: AtomicBool,
}

impl Shared {
    /// The queue, also after a panic in the other thread (its contents stay consistent:
    /// every change is one push or pop).
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[derive(Debug)]
enum State<C, K> {
    /// Not streaming yet: the camera is here, modes and controls can be changed.
    Idle { camera: C, clock: K },
    /// Streaming in the thread.
    Running(JoinHandle<()>),
    /// Start failed or the thread is gone.
    Stopped,
}

/// A [`Camera`] whose frames are taken from the device by a dedicated thread (see the
/// module notes). Before [`Camera::start`] it is the camera itself (modes and controls go
/// straight to it); from then on the camera lives in the thread, which stamps each frame
/// with `clock` the moment the driver hands it over. Dropping it stops and joins the
/// thread.
#[derive(Debug)]
pub struct CaptureThread<C: Camera + Send + 'static, K: Clock + Send + 'static> {
    device: String,
    mode: Mode,
    state: State<C, K>,
    shared: Arc<Shared>,
    /// The frame last handed out (its bytes go back to the pool on the next call).
    held: Option<Held>,
}

impl<C: Camera + Send + 'static, K: Clock + Send + 'static> CaptureThread<C, K> {
    /// Wraps `camera`; `clock` stamps the frames (the cameras' timestamp clock, as for
    /// [`crate::LiveSource`]).
    pub fn new(camera: C, clock: K) -> Self {
        CaptureThread {
            device: camera.device().to_string(),
            mode: camera.mode(),
            state: State::Idle { camera, clock },
            shared: Arc::new(Shared::default()),
            held: None,
        }
    }

    /// Frames dropped in the thread because they were not taken in time (each also a
    /// sequence gap downstream).
    pub fn overflowed(&self) -> u64 {
        self.shared.lock().overflowed
    }

    /// Frames waiting in the thread's queue.
    pub fn queued(&self) -> usize {
        self.shared.lock().frames.len()
    }

    fn idle(&mut self, what: &str) -> Result<&mut C, CaptureError> {
        match &mut self.state {
            State::Idle { camera, .. } => Ok(camera),
            _ => Err(CaptureError::Setup(format!(
                "camera {}: cannot {what} while it streams in its capture thread (set modes \
                 and controls before starting)",
                self.device
            ))),
        }
    }
}

/// The capture thread's loop: frames into the queue until stopped, ended or failed.
fn capture_loop<C: Camera, K: Clock>(mut camera: C, clock: K, shared: &Shared) {
    while !shared.stop.load(Ordering::Relaxed) {
        let end = match camera.next_frame(POLL_NS) {
            Ok(Grab::Frame(frame)) => {
                let t_dequeued_ns = clock.now_ns();
                let bytes = shared.lock().spare.pop().unwrap_or_default();
                let held = OwnedFrame::copy_of(&frame, t_dequeued_ns, bytes);
                let mut q = shared.lock();
                if q.frames.len() >= QUEUE_FRAMES
                    && let Some(old) = q.frames.pop_front()
                {
                    q.overflowed += 1;
                    q.spare.push(old.bytes);
                }
                q.frames.push_back(held);
                drop(q);
                shared.ready.notify_all();
                continue;
            }
            Ok(Grab::TimedOut) => continue,
            Ok(Grab::Ended) => End::Ended,
            Err(e) => End::Failed(e),
        };
        shared.lock().end = Some(end);
        shared.ready.notify_all();
        return;
    }
}

impl<C: Camera + Send + 'static, K: Clock + Send + 'static> Camera for CaptureThread<C, K> {
    fn device(&self) -> &str {
        &self.device
    }

    fn modes(&self) -> Result<Vec<Mode>, CaptureError> {
        match &self.state {
            State::Idle { camera, .. } => camera.modes(),
            _ => Ok(vec![self.mode]),
        }
    }

    fn mode(&self) -> Mode {
        self.mode
    }

    fn set_mode(&mut self, mode: &Mode) -> Result<(), CaptureError> {
        self.idle("change its mode")?.set_mode(mode)?;
        self.mode = *mode;
        Ok(())
    }

    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError> {
        match &self.state {
            State::Idle { camera, .. } => camera.controls(),
            _ => Err(CaptureError::Setup(format!(
                "camera {}: its controls are read before it starts streaming",
                self.device
            ))),
        }
    }

    fn set_control(&mut self, id: ControlId, value: i64) -> Result<(), CaptureError> {
        self.idle("set a control")?.set_control(id, value)
    }

    /// Starts the camera here (so a device error comes back from this call), then hands
    /// it to its thread.
    fn start(&mut self) -> Result<(), CaptureError> {
        let (mut camera, clock) = match std::mem::replace(&mut self.state, State::Stopped) {
            State::Idle { camera, clock } => (camera, clock),
            // Already streaming, or stopped: nothing to start.
            other => {
                self.state = other;
                return Ok(());
            }
        };
        camera.start()?;
        let shared = Arc::clone(&self.shared);
        let handle = std::thread::Builder::new()
            .name(format!("capture {}", self.device))
            .spawn(move || capture_loop(camera, clock, &shared))
            .map_err(|e| {
                CaptureError::Setup(format!(
                    "camera {}: cannot start its capture thread: {e}",
                    self.device
                ))
            })?;
        self.state = State::Running(handle);
        Ok(())
    }

    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError> {
        if matches!(self.state, State::Idle { .. }) {
            self.start()?;
        }
        let deadline = Instant::now() + Duration::from_nanos(timeout_ns);
        let mut q = self.shared.lock();
        if let Some(old) = self.held.take() {
            q.spare.push(old.bytes);
        }
        loop {
            if let Some(held) = q.frames.pop_front() {
                self.held = Some(held);
                break;
            }
            match q.end.take() {
                Some(End::Failed(e)) => {
                    q.end = Some(End::Ended);
                    return Err(e);
                }
                Some(End::Ended) => {
                    q.end = Some(End::Ended);
                    return Ok(Grab::Ended);
                }
                None => {}
            }
            if matches!(self.state, State::Stopped) {
                return Ok(Grab::Ended);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(Grab::TimedOut);
            }
            q = self
                .shared
                .ready
                .wait_timeout(q, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        drop(q);
        Ok(match self.held.as_ref() {
            Some(h) => Grab::Frame(h.as_captured()),
            None => Grab::TimedOut,
        })
    }
}

impl<C: Camera + Send + 'static, K: Clock + Send + 'static> Drop for CaptureThread<C, K> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let State::Running(handle) = std::mem::replace(&mut self.state, State::Stopped) {
            // The thread looks at the flag at least every POLL_NS; a panic in it has
            // already been reported on stderr and leaves nothing to clean up.
            let _ = handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::{CaptureFormat, FakeCamera, Interval, ManualClock};

    fn mode() -> Mode {
        Mode {
            format: CaptureFormat::Yuyv,
            width: 4,
            height: 2,
            interval: Interval {
                numerator: 1,
                denominator: 30,
            },
        }
    }

    /// Given a camera whose frames are ready before anyone asks, when the consumer asks
    /// only later, then each frame carries the time the thread took it, not the later
    /// time of the request (the reason the thread exists).
    #[test]
    fn frames_are_stamped_when_the_thread_takes_them_not_when_they_are_asked_for() {
        let clock = ManualClock::new(0);
        let buffers: Vec<Arc<[u8]>> = vec![Arc::from(vec![7u8; 16])];
        let camera = FakeCamera::periodic(
            "/dev/fake0",
            mode(),
            clock.clone(),
            &buffers,
            3,
            1_000,
            5_000_000,
        );
        let mut threaded = CaptureThread::new(camera, clock.clone());
        threaded.start().unwrap();
        // The fake camera moves the clock to each frame's availability as it hands it out.
        let waited = Instant::now();
        while threaded.queued() < 3 && waited.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(threaded.queued(), 3, "the thread took all three frames");
        // Much later on the capture clock, the consumer asks.
        clock.advance_by(1_000_000_000);
        for i in 0..3u64 {
            let Grab::Frame(f) = threaded.next_frame(0).unwrap() else {
                panic!("frame {i} expected");
            };
            let t_capture = 1_000 + i * mode().interval.ns();
            assert_eq!(f.t_capture_ns, t_capture);
            // Stamped when available (capture + 5 ms transfer), not 1 s later.
            assert_eq!(f.t_dequeued_ns, Some(t_capture + 5_000_000));
            assert_eq!(f.data, &[7u8; 16][..]);
        }
        assert!(matches!(
            threaded.next_frame(1_000_000).unwrap(),
            Grab::Ended
        ));
        assert!(matches!(threaded.next_frame(0).unwrap(), Grab::Ended));
    }

    /// Given a consumer that does not keep up, then the oldest frames are dropped in the
    /// thread (counted), and the ones handed out keep their sequence numbers, so the gap
    /// shows downstream.
    #[test]
    fn a_slow_consumer_loses_the_oldest_frames_as_a_sequence_gap() {
        let clock = ManualClock::new(0);
        let buffers: Vec<Arc<[u8]>> = vec![Arc::from(vec![1u8; 16])];
        let camera = FakeCamera::periodic(
            "/dev/fake0",
            mode(),
            clock.clone(),
            &buffers,
            10,
            0,
            1_000_000,
        );
        let mut threaded = CaptureThread::new(camera, clock);
        threaded.start().unwrap();
        let waited = Instant::now();
        while threaded.overflowed() < 6 && waited.elapsed() < Duration::from_secs(20) {
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(threaded.overflowed(), 6);
        let mut seqs = Vec::new();
        while let Grab::Frame(f) = threaded.next_frame(1_000_000_000).unwrap() {
            seqs.push(f.seq);
        }
        assert_eq!(seqs, vec![6, 7, 8, 9]);
    }

    /// Given a camera that is unplugged while streaming, then the consumer gets its error
    /// once, naming the device, and the camera has ended from then on.
    #[test]
    fn an_unplug_in_the_thread_reaches_the_consumer() {
        let clock = ManualClock::new(0);
        let mut camera = FakeCamera::new("/dev/fake1", mode(), clock.clone());
        camera.push(crate::FakeEvent::Unplug { t_ns: 10 });
        let mut threaded = CaptureThread::new(camera, clock);
        let err = loop {
            match threaded.next_frame(1_000_000_000) {
                Err(e) => break e,
                Ok(Grab::TimedOut) => continue,
                Ok(other) => panic!("expected the unplug, got {other:?}"),
            }
        };
        assert!(err.to_string().contains("/dev/fake1"), "{err}");
        assert!(matches!(threaded.next_frame(0).unwrap(), Grab::Ended));
        assert!(threaded.set_control(ControlId::GAIN, 1).is_err());
    }
}
