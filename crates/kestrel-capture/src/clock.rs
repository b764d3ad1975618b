//! Where "now" comes from: injected, so the pairing logic is deterministic under test.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use kestrel_types::TimeNs;

/// A monotonic clock on the same time base as the cameras' capture timestamps.
pub trait Clock {
    /// Now, in nanoseconds.
    fn now_ns(&self) -> TimeNs;
}

/// A boxed clock is a clock.
impl<K: Clock + ?Sized> Clock for Box<K> {
    fn now_ns(&self) -> TimeNs {
        (**self).now_ns()
    }
}

/// A clock that only moves when told to; clones share one time. [`crate::FakeCamera`]
/// advances it as it "waits" for its scripted frames, so a whole multi-camera run is
/// deterministic.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now_ns: Arc<AtomicU64>,
}

impl ManualClock {
    /// A clock reading `t_ns`.
    pub fn new(t_ns: TimeNs) -> Self {
        ManualClock {
            now_ns: Arc::new(AtomicU64::new(t_ns)),
        }
    }

    /// Sets the time (it may not go backwards: an earlier `t_ns` is ignored).
    pub fn advance_to(&self, t_ns: TimeNs) {
        self.now_ns.fetch_max(t_ns, Ordering::SeqCst);
    }

    /// Moves the time forward by `dt_ns`.
    pub fn advance_by(&self, dt_ns: TimeNs) {
        self.now_ns.fetch_add(dt_ns, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> TimeNs {
        self.now_ns.load(Ordering::SeqCst)
    }
}

/// CLOCK_MONOTONIC, the clock V4L2 stamps buffers with (`V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`).
#[cfg(feature = "v4l2")]
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

#[cfg(feature = "v4l2")]
impl Clock for MonotonicClock {
    fn now_ns(&self) -> TimeNs {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        (t.tv_sec as TimeNs) * 1_000_000_000 + t.tv_nsec as TimeNs
    }
}
