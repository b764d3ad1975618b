//! `TIMESYNC` (#111, protocol v2): answering the vehicle's requests and estimating the
//! offset between its clock and ours from the replies to our own.
//!
//! A request carries `tc1 = 0` and the requester's time in `ts1` (ns); the reply carries
//! the responder's time in `tc1` and the request's `ts1`. For a reply to one of our
//! requests received at our time `t_rx`: round trip `rtt = t_rx − ts1`, offset
//! `offset = tc1 − (ts1 + t_rx) / 2` (their clock minus ours), exact when the two legs
//! take equally long and off by half their difference otherwise (at most `rtt / 2`).
//!
//! Replies carry the requester's ids in the `target_system`/`target_component`
//! extension (current common.xml); a reply targeted at another component is not ours,
//! an untargeted one (0/0, older peers) is taken.
//!
//! Robustness: a reply is used only when its `ts1` is one of the last requests we sent
//! (replies to other systems' requests, stale or duplicated replies are ignored) and its
//! round trip is at most [`TimesyncConfig::max_rtt_ns`]. The estimate is the median offset
//! over the last [`TimesyncConfig::window`] samples whose round trip is within
//! [`TimesyncConfig::rtt_outlier_factor`] × the window's median round trip (a congested
//! round trip is where the legs are most likely unequal). It has converged once
//! [`TimesyncConfig::min_samples`] samples are in the window.

use crate::messages::Timesync;

/// Time-sync settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimesyncConfig {
    /// Samples kept.
    pub window: usize,
    /// Samples needed before the estimate is used.
    pub min_samples: usize,
    /// Replies with a longer round trip are dropped, ns.
    pub max_rtt_ns: u64,
    /// Samples whose round trip exceeds this factor × the median round trip of the
    /// window are left out of the estimate.
    pub rtt_outlier_factor: f64,
    /// Requests remembered for matching replies.
    pub pending: usize,
}

impl Default for TimesyncConfig {
    fn default() -> Self {
        TimesyncConfig {
            window: 15,
            min_samples: 5,
            max_rtt_ns: 100_000_000,
            rtt_outlier_factor: 1.5,
            pending: 8,
        }
    }
}

/// The current estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimesyncEstimate {
    /// Vehicle clock minus our clock, ns.
    pub offset_ns: i64,
    /// Median round trip of the samples used, ns.
    pub rtt_ns: u64,
    /// Samples used.
    pub samples: usize,
    /// Whether enough samples are in (the offset is then used).
    pub converged: bool,
}

/// The time-sync state: pending requests and the sample window.
#[derive(Debug, Clone)]
pub struct TimeSync {
    config: TimesyncConfig,
    pending: Vec<i64>,
    samples: Vec<(i64, u64)>,
    rejected: u64,
    answered: u64,
}

impl TimeSync {
    /// A fresh state.
    pub fn new(config: TimesyncConfig) -> Self {
        TimeSync {
            config,
            pending: Vec::new(),
            samples: Vec::new(),
            rejected: 0,
            answered: 0,
        }
    }

    /// A request to send now (`now_ns` on our clock); remembered for its reply.
    pub fn request(&mut self, now_ns: u64) -> Timesync {
        let ts1 = now_ns as i64;
        self.pending.push(ts1);
        if self.pending.len() > self.config.pending.max(1) {
            self.pending.remove(0);
        }
        Timesync {
            tc1: 0,
            ts1,
            target_system: 0,
            target_component: 0,
        }
    }

    /// Handles a `TIMESYNC` from `from` = (system, component) received at `now_ns`, we
    /// being `us` = (system, component): a request gets the reply to send back (targeted
    /// at the requester); a reply to one of ours becomes a sample. A reply targeted at
    /// another component is ignored (an old peer's untargeted reply, 0/0, is taken).
    pub fn on_message(
        &mut self,
        msg: &Timesync,
        from: (u8, u8),
        us: (u8, u8),
        now_ns: u64,
    ) -> Option<Timesync> {
        if msg.tc1 == 0 {
            if msg.target_system != 0 && msg.target_system != us.0 {
                return None; // a request for someone else
            }
            self.answered += 1;
            return Some(Timesync {
                tc1: now_ns as i64,
                ts1: msg.ts1,
                target_system: from.0,
                target_component: from.1,
            });
        }
        let for_us = (msg.target_system == 0 && msg.target_component == 0)
            || (msg.target_system == us.0 && msg.target_component == us.1);
        if !for_us {
            return None;
        }
        let Some(k) = self.pending.iter().position(|&t| t == msg.ts1) else {
            return None; // not ours (or already used)
        };
        self.pending.remove(k);
        let rtt = (now_ns as i64).saturating_sub(msg.ts1);
        if rtt < 0 || rtt as u64 > self.config.max_rtt_ns {
            self.rejected += 1;
            return None;
        }
        // tc1 − (ts1 + now) / 2, in i128 so nothing overflows.
        let offset = (2 * msg.tc1 as i128 - msg.ts1 as i128 - now_ns as i128) / 2;
        self.samples.push((offset as i64, rtt as u64));
        if self.samples.len() > self.config.window.max(1) {
            self.samples.remove(0);
        }
        None
    }

    /// Forgets the samples (the vehicle rebooted: its clock jumped).
    pub fn reset(&mut self) {
        self.samples.clear();
        self.pending.clear();
    }

    /// Replies dropped for their round trip.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Requests of the vehicle answered.
    pub fn answered(&self) -> u64 {
        self.answered
    }

    /// The estimate, once there is a sample.
    pub fn estimate(&self) -> Option<TimesyncEstimate> {
        if self.samples.is_empty() {
            return None;
        }
        let mut rtts: Vec<u64> = self.samples.iter().map(|s| s.1).collect();
        let rtt_median = median_u64(&mut rtts);
        let limit = rtt_median as f64 * self.config.rtt_outlier_factor;
        let mut used: Vec<(i64, u64)> = self
            .samples
            .iter()
            .copied()
            .filter(|s| s.1 as f64 <= limit)
            .collect();
        if used.is_empty() {
            used = self.samples.clone();
        }
        let mut offsets: Vec<i64> = used.iter().map(|s| s.0).collect();
        let mut rtts: Vec<u64> = used.iter().map(|s| s.1).collect();
        Some(TimesyncEstimate {
            offset_ns: median_i64(&mut offsets),
            rtt_ns: median_u64(&mut rtts),
            samples: used.len(),
            converged: self.samples.len() >= self.config.min_samples,
        })
    }
}

/// Median (the lower middle of an even count, so the value is one of the samples).
fn median_i64(v: &mut [i64]) -> i64 {
    v.sort_unstable();
    v[(v.len() - 1) / 2]
}

fn median_u64(v: &mut [u64]) -> u64 {
    v.sort_unstable();
    v[(v.len() - 1) / 2]
}
