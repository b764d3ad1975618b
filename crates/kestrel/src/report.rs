//! Shared reporting helpers for the commands: stage timing and progress on stderr.

use serde_json::{Value, json};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Wall-clock time per pipeline stage (the binary measures; the library crates never
/// read the clock).
pub struct StageTimer {
    names: Vec<&'static str>,
    samples_s: Vec<Vec<f64>>,
}

impl StageTimer {
    /// A timer for the named stages.
    pub fn new(names: &[&'static str]) -> Self {
        StageTimer {
            names: names.to_vec(),
            samples_s: vec![Vec::new(); names.len()],
        }
    }

    /// Records one duration for `stage` (unknown stage names are ignored).
    pub fn add(&mut self, stage: &str, d: Duration) {
        if let Some(i) = self.names.iter().position(|n| *n == stage) {
            self.samples_s[i].push(d.as_secs_f64());
        }
    }

    fn stats(xs: &[f64]) -> (f64, f64, f64) {
        if xs.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (mean, v[v.len() / 2], v[v.len() - 1])
    }

    /// `{"stage": {"mean": ms, "median": ms, "max": ms, "total": ms}}`.
    pub fn summary_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        for (n, xs) in self.names.iter().zip(&self.samples_s) {
            let (mean, med, max) = Self::stats(xs);
            m.insert(
                n.to_string(),
                json!({"mean": mean * 1e3, "median": med * 1e3, "max": max * 1e3, "total": xs.iter().sum::<f64>() * 1e3}),
            );
        }
        Value::Object(m)
    }

    /// A small human table (per rig frame, milliseconds).
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<14}{:>10}{:>10}{:>10}  (ms per rig frame)\n",
            "stage", "mean", "median", "max"
        );
        for (n, xs) in self.names.iter().zip(&self.samples_s) {
            let (mean, med, max) = Self::stats(xs);
            s.push_str(&format!(
                "{n:<14}{:>10.3}{:>10.3}{:>10.3}\n",
                mean * 1e3,
                med * 1e3,
                max * 1e3
            ));
        }
        s
    }
}

/// Progress on stderr: at most a few lines a second, only for runs long enough to need
/// it; an updating line on a terminal, plain lines otherwise.
pub fn progress(done: usize, total: usize, start: Instant, what: &str) {
    let elapsed = start.elapsed().as_secs_f64();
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
