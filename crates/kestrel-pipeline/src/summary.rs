//! What a run's summary counts: valid poses, invalid ones by cause (an unusable image is
//! its own cause, not the missing markers it implies), markers found per camera, stage
//! times and latency.

use crate::SetContext;
use kestrel_track::StationOutput;
use kestrel_types::FrameSet;
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// The cause of a missing frame without the file path (paths differ on every frame; the
/// summary counts causes).
pub(crate) fn kind_of(e: &(dyn std::error::Error + 'static)) -> String {
    match e.downcast_ref::<kestrel_io::IoError>() {
        Some(kestrel_io::IoError::Fs { source, .. }) => {
            format!("cannot read the image file ({source})")
        }
        Some(kestrel_io::IoError::Missing { what, .. }) => format!("missing {what}"),
        Some(kestrel_io::IoError::Format { message, .. }) => message.clone(),
        _ => e.to_string(),
    }
}

/// Median, 99th percentile and maximum of a set of durations, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyStats {
    /// Median, ms.
    pub median_ms: f64,
    /// 99th percentile (nearest rank), ms.
    pub p99_ms: f64,
    /// Maximum, ms.
    pub max_ms: f64,
}

impl LatencyStats {
    /// From samples in nanoseconds; `None` when there are none.
    pub fn from_ns(samples: &[u64]) -> Option<Self> {
        if samples.is_empty() {
            return None;
        }
        let mut v = samples.to_vec();
        v.sort_unstable();
        let rank = |q: f64| {
            let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
            v[k - 1] as f64 * 1e-6
        };
        Some(LatencyStats {
            median_ms: rank(0.5),
            p99_ms: rank(0.99),
            max_ms: v[v.len() - 1] as f64 * 1e-6,
        })
    }

    /// `{"median": ms, "p99": ms, "max": ms}`.
    pub fn to_json(&self) -> Value {
        json!({"median": self.median_ms, "p99": self.p99_ms, "max": self.max_ms})
    }
}

/// Counts over a run.
#[derive(Debug, Clone)]
pub struct TrackSummary {
    camera_names: Vec<String>,
    marker_names: Vec<String>,
    /// Frame sets processed.
    pub sets: usize,
    /// Sets with a valid pose.
    pub valid: usize,
    /// Sets in which at least one camera gave an image.
    pub sets_with_an_image: usize,
    /// Invalid sets by cause.
    pub invalid_reasons: BTreeMap<String, usize>,
    /// The first reason a set had no image at all, with the set index.
    pub first_unreadable: Option<(u64, String)>,
    /// Per camera, per marker: sets in which it was detected.
    pub found: Vec<Vec<usize>>,
    /// Per camera: blobs whose centre came from occlusion recovery.
    pub recovered: Vec<usize>,
    /// Sets whose prediction gave no pose and that were searched again in full.
    pub full_frame_retries: usize,
    /// Frames missing from the sets (a camera gave none), per camera.
    pub frames_missing: Vec<usize>,
    /// Frames the source reported dropped before a set (sequence gaps), per camera.
    pub frames_dropped: Vec<u64>,
    /// Largest capture-time skew between the cameras of one set, ns.
    pub max_skew_ns: u64,
    /// Per-set stage times, ns: load, detect, triangulate, pose.
    pub stage_ns: [Vec<u64>; 4],
    /// Per-set latency, ns (source hand-over → pose out).
    pub latency_ns: Vec<u64>,
    /// Per-set latency from the frames being available, decoding included, ns
    /// ([`SetContext::decode_ns`] + hand-over → pose out).
    pub latency_with_decode_ns: Vec<u64>,
}

/// Stage names, in [`TrackSummary::stage_ns`] order.
pub const STAGES: [&str; 4] = ["load", "detect", "triangulate", "pose"];

impl TrackSummary {
    /// An empty summary for these cameras and markers.
    pub fn new(camera_names: &[String], marker_names: &[String]) -> Self {
        let cams = camera_names.len();
        TrackSummary {
            camera_names: camera_names.to_vec(),
            marker_names: marker_names.to_vec(),
            sets: 0,
            valid: 0,
            sets_with_an_image: 0,
            invalid_reasons: BTreeMap::new(),
            first_unreadable: None,
            found: vec![vec![0; marker_names.len()]; cams],
            recovered: vec![0; cams],
            full_frame_retries: 0,
            frames_missing: vec![0; cams],
            frames_dropped: vec![0; cams],
            max_skew_ns: 0,
            stage_ns: Default::default(),
            latency_ns: Vec::new(),
            latency_with_decode_ns: Vec::new(),
        }
    }

    /// Adds one processed set (`load_ns`: the source's read time, when measured).
    pub fn add(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
        load_ns: Option<u64>,
    ) {
        self.sets += 1;
        if out.any_image() {
            self.sets_with_an_image += 1;
        } else if self.first_unreadable.is_none() {
            let why = ctx
                .missing
                .iter()
                .flatten()
                .next()
                .cloned()
                .unwrap_or_else(|| "no camera gave a frame".to_string());
            self.first_unreadable = Some((out.index, why));
        }
        for (cam, slot) in set.slots.iter().enumerate().take(self.frames_missing.len()) {
            self.frames_missing[cam] += usize::from(slot.frame.is_none());
            self.frames_dropped[cam] += slot.dropped_before;
        }
        self.max_skew_ns = self.max_skew_ns.max(set.skew_ns());
        for (cam, d) in out.detections.iter().enumerate() {
            if let Ok(d) = d {
                for b in &d.blobs {
                    if let Some(n) = self.found.get_mut(cam).and_then(|f| f.get_mut(b.marker)) {
                        *n += 1;
                    }
                    self.recovered[cam] += usize::from(b.recovered);
                }
            }
        }
        self.full_frame_retries += usize::from(out.full_search_retry);
        match &out.pose {
            Ok(_) => self.valid += 1,
            Err(why) => {
                // An unusable image is the cause, not the missing markers it implies.
                let problems: Vec<String> = ctx
                    .missing_kind
                    .iter()
                    .enumerate()
                    .filter_map(|(c, k)| {
                        k.as_ref()
                            .map(|k| format!("camera {:?}: {k}", self.camera_names[c]))
                    })
                    .collect();
                let key = if problems.is_empty() {
                    why.to_string()
                } else {
                    problems.join("; ")
                };
                *self.invalid_reasons.entry(key).or_default() += 1;
            }
        }
        if let Some(t) = out.stage_times {
            if let Some(l) = load_ns {
                self.stage_ns[0].push(l);
            }
            self.stage_ns[1].push(t.detect_ns);
            self.stage_ns[2].push(t.triangulate_ns);
            self.stage_ns[3].push(t.pose_ns);
        }
        if let Some(l) = ctx.latency_ns {
            self.latency_ns.push(l);
            if let Some(d) = ctx.decode_ns {
                self.latency_with_decode_ns.push(l + d);
            }
        }
    }

    /// Latency statistics, when measured.
    pub fn latency(&self) -> Option<LatencyStats> {
        LatencyStats::from_ns(&self.latency_ns)
    }

    /// Statistics of the latency from the frames being available, decoding included.
    pub fn latency_with_decode(&self) -> Option<LatencyStats> {
        LatencyStats::from_ns(&self.latency_with_decode_ns)
    }

    /// Per stage that was measured: its name and `[mean, median, max, total]` over the
    /// sets, milliseconds.
    pub fn stage_stats_ms(&self) -> Vec<(&'static str, [f64; 4])> {
        STAGES
            .iter()
            .zip(&self.stage_ns)
            .filter(|(_, xs)| !xs.is_empty())
            .map(|(name, xs)| {
                let mut v = xs.clone();
                v.sort_unstable();
                let total: u64 = v.iter().sum();
                let ms = |ns: u64| ns as f64 * 1e-6;
                (
                    *name,
                    [
                        ms(total) / v.len() as f64,
                        ms(v[v.len() / 2]),
                        ms(v[v.len() - 1]),
                        ms(total),
                    ],
                )
            })
            .collect()
    }

    /// `{"stage": {"mean", "median", "max", "total"}}` in milliseconds.
    pub fn stage_json(&self) -> Value {
        let m: serde_json::Map<String, Value> = self
            .stage_stats_ms()
            .into_iter()
            .map(|(name, [mean, median, max, total])| {
                (
                    name.to_string(),
                    json!({"mean": mean, "median": median, "max": max, "total": total}),
                )
            })
            .collect();
        Value::Object(m)
    }

    /// Per camera name, per marker name: sets in which it was detected.
    pub fn markers_found(&self) -> BTreeMap<String, BTreeMap<String, usize>> {
        self.camera_names
            .iter()
            .zip(&self.found)
            .map(|(c, f)| {
                (
                    c.clone(),
                    self.marker_names
                        .iter()
                        .cloned()
                        .zip(f.iter().copied())
                        .collect(),
                )
            })
            .collect()
    }

    /// The summary as JSON (the keys `kestrel track --json` documents).
    pub fn to_json(&self) -> Value {
        let per_cam = |v: &[usize]| -> BTreeMap<String, usize> {
            self.camera_names
                .iter()
                .cloned()
                .zip(v.iter().copied())
                .collect()
        };
        json!({
            "frames": self.sets,
            "valid_poses": self.valid,
            "invalid_poses": self.sets - self.valid,
            "invalid_reasons": self.invalid_reasons,
            "frames_read": self.sets_with_an_image,
            "markers_found": self.markers_found(),
            "recovered_blobs": per_cam(&self.recovered),
            "frames_missing": per_cam(&self.frames_missing),
            "frames_dropped": self.camera_names.iter().cloned().zip(self.frames_dropped.iter().copied()).collect::<BTreeMap<_, _>>(),
            "max_skew_ms": self.max_skew_ns as f64 * 1e-6,
            "full_frame_retries": self.full_frame_retries,
            "stage_ms": self.stage_json(),
            "latency_ms": self.latency().map(|l| l.to_json()),
            "latency_with_decode_ms": self.latency_with_decode().map(|l| l.to_json()),
        })
    }

    /// The human table for stderr: invalid causes, markers found per camera, stage times.
    pub fn table(&self) -> String {
        let mut s = String::new();
        for (r, n) in &self.invalid_reasons {
            s.push_str(&format!("  invalid ×{n}: {r}\n"));
        }
        s.push_str("markers found (frames) per camera:\n");
        s.push_str(&format!("  {:<10}", "camera"));
        for m in &self.marker_names {
            s.push_str(&format!("{m:>8}"));
        }
        s.push('\n');
        for (c, cn) in self.camera_names.iter().enumerate() {
            s.push_str(&format!("  {cn:<10}"));
            for n in &self.found[c] {
                s.push_str(&format!("{n:>8}"));
            }
            s.push('\n');
        }
        s.push_str(&format!(
            "{:<12} {:>9} {:>9} {:>9}\n",
            "stage", "mean ms", "median", "max"
        ));
        for (name, [mean, median, max, _]) in self.stage_stats_ms() {
            s.push_str(&format!(
                "{name:<12} {mean:>9.3} {median:>9.3} {max:>9.3}\n"
            ));
        }
        if let Some(l) = self.latency() {
            s.push_str(&format!(
                "latency (frame set → pose): median {:.3} ms, p99 {:.3} ms, max {:.3} ms\n",
                l.median_ms, l.p99_ms, l.max_ms
            ));
        }
        if let Some(l) = self.latency_with_decode() {
            s.push_str(&format!(
                "latency (frames available → pose, decode included): median {:.3} ms, p99 {:.3} ms, max {:.3} ms\n",
                l.median_ms, l.p99_ms, l.max_ms
            ));
        }
        s
    }
}
