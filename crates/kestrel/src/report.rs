//! Shared reporting helpers for the commands: progress on stderr, exit codes, the stage
//! clock.

use std::io::IsTerminal;
use std::time::Instant;

/// Progress on stderr: at most a few lines a second, only for runs long enough to need
/// it; an updating line on a terminal, plain lines otherwise.
pub fn progress(done: usize, total: usize, start: Instant, what: &str) {
    let elapsed = start.elapsed().as_secs_f64();
    if total == 0 {
        // An open-ended run (a recording, live cameras): a line every 300 items.
        if elapsed >= 1.0 && done.is_multiple_of(300) {
            eprintln!("{done} {what} ({elapsed:.1} s)");
        }
        return;
    }
    if total < 50 || elapsed < 1.0 {
        return;
    }
    let step = (total / 20).max(1);
    if !done.is_multiple_of(step) && done != total {
        return;
    }
    let eta = elapsed / done as f64 * (total - done) as f64;
    if std::io::stderr().is_terminal() {
        eprint!(
            "\r{done}/{total} {what} ({:.0} %, {elapsed:.1} s, eta {eta:.1} s)   ",
            100.0 * done as f64 / total as f64
        );
        if done == total {
            eprintln!();
        }
    } else {
        eprintln!(
            "{done}/{total} {what} ({:.0} %)",
            100.0 * done as f64 / total as f64
        );
    }
}

/// Exit codes beyond 0 (success), 1 (an error) and 2 (bad arguments, from the parser):
/// README's "Exit codes" lists them.
pub mod exit {
    /// `track`: not one frame of the folder could be read.
    pub const NO_FRAME_READ: u8 = 3;
    /// `sim`: the vehicle crashed or left the flight volume.
    pub const FLIGHT_ENDED: u8 = 4;
}

/// An error that ends the process with a particular exit code.
#[derive(Debug)]
pub struct Exit {
    /// The process exit code.
    pub code: u8,
    /// What happened.
    pub message: String,
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Exit {}

/// The binary's stage clock: nanoseconds since it was made, from the monotonic clock
/// (the library crates never read the clock; this is handed to them).
pub struct WallClock(Instant);

impl WallClock {
    /// A clock starting now.
    pub fn new() -> Self {
        WallClock(Instant::now())
    }
}

impl kestrel_track::StageClock for WallClock {
    fn now_ns(&mut self) -> Option<u64> {
        Some(self.0.elapsed().as_nanos() as u64)
    }
}
