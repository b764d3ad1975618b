//! The seam between sources, the ground station and sinks (copper-rs style: the simulator,
//! a recording, a frame folder or live cameras replace the source; `poses.jsonl`, an MCAP
//! recording or the vehicle link are sinks; the loop in between is this one).
//!
//! [`run`] pulls frame sets from a [`FrameSource`], runs the [`GroundStation`] on each,
//! hands the result to every [`Sink`] and keeps a [`TrackSummary`]. It stops at the end of
//! the source or when the stop flag is raised (Ctrl-C), and always finishes the sinks, so
//! files are closed and valid. No wall clock is read here: stage times and latency come
//! from the injected [`StageClock`].

mod origin;
mod poses;
mod record;
mod summary;

pub use origin::{OriginError, PoseCollector, estimate_origin};
pub use poses::{PoseLineBuilder, PosesJsonl};
pub use record::{McapSink, pose_record};
pub use summary::{LatencyStats, TrackSummary};

use kestrel_track::{GroundStation, StageClock, StationOutput, TrackError, WorldFrame};
use kestrel_types::{FrameSet, FrameSource};
use std::sync::atomic::{AtomicBool, Ordering};

/// Everything that can stop the loop.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The source failed as a whole (an unplugged camera, a corrupt recording).
    #[error("source: {0}")]
    Source(Box<dyn std::error::Error + Send + Sync>),
    /// The ground station refused a set (wrong number of cameras).
    #[error(transparent)]
    Track(#[from] TrackError),
    /// A sink could not write.
    #[error("{sink}: {message}")]
    Sink {
        /// Which sink (usually its file).
        sink: String,
        /// What went wrong.
        message: String,
    },
    /// The source has another number of cameras than the station's rig.
    #[error("the source has {source_cameras} camera(s), the rig {rig_cameras}")]
    CameraCount {
        /// Cameras of the source.
        source_cameras: usize,
        /// Cameras of the rig.
        rig_cameras: usize,
    },
}

/// What a sink gets besides the station's output.
pub struct SetContext<'a> {
    /// Per camera: why it has no frame or no detections in this set, when known (the
    /// source's reason for a missing frame, the detector's for a refused image).
    pub missing: &'a [Option<String>],
    /// Per camera: the cause without file paths (for counting in summaries).
    pub missing_kind: &'a [Option<String>],
    /// From the set being handed over by the source to its pose being out, on the stage
    /// clock (`None` when the clock does not measure).
    pub latency_ns: Option<u64>,
    /// How long the frames took to decode before the set was handed over: measured by
    /// the source where it decodes after the frames arrived (live cameras, on its clock);
    /// for files the whole read (the `load` stage: read and decode). "Frame available →
    /// pose" is `decode_ns + latency_ns`.
    pub decode_ns: Option<u64>,
    /// The station's frame-of-reference converter (its origin once latched).
    pub world: &'a WorldFrame,
}

/// A consumer of the ground station's output, fed from the one loop.
pub trait Sink {
    /// One processed frame set.
    fn on_set(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
    ) -> Result<(), PipelineError>;
    /// The loop ended (the source ran out or was stopped): flush and close.
    fn finish(&mut self) -> Result<(), PipelineError>;
}

/// Runs `source` through `station` into `sinks` until the source ends or `stop` is raised;
/// `progress` is called after every set with the number of sets done. The sinks are
/// finished in every case; the first error wins.
pub fn run<S: FrameSource>(
    source: &mut S,
    station: &mut GroundStation,
    sinks: &mut [&mut dyn Sink],
    clock: &mut dyn StageClock,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Result<TrackSummary, PipelineError> {
    let cams = station.tracker().camera_names().len();
    if source.camera_count() != cams {
        return Err(PipelineError::CameraCount {
            source_cameras: source.camera_count(),
            rig_cameras: cams,
        });
    }
    let mut summary = TrackSummary::new(
        station.tracker().camera_names(),
        station.tracker().marker_names(),
    );
    let result = run_inner(source, station, sinks, clock, stop, progress, &mut summary);
    let mut finished = Ok(());
    for sink in sinks.iter_mut() {
        let r = sink.finish();
        if finished.is_ok() {
            finished = r;
        }
    }
    result?;
    finished?;
    Ok(summary)
}

fn run_inner<S: FrameSource>(
    source: &mut S,
    station: &mut GroundStation,
    sinks: &mut [&mut dyn Sink],
    clock: &mut dyn StageClock,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(u64),
    summary: &mut TrackSummary,
) -> Result<(), PipelineError> {
    let cams = station.tracker().camera_names().len();
    let mut set = FrameSet::new(cams);
    let mut missing: Vec<Option<String>> = vec![None; cams];
    let mut missing_kind: Vec<Option<String>> = vec![None; cams];
    let mut done = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let t_read = clock.now_ns();
        let more = source
            .next_set(&mut set)
            .map_err(|e| PipelineError::Source(Box::new(e)))?;
        if !more {
            break;
        }
        let t_loaded = clock.now_ns();
        for cam in 0..cams {
            let reason = source.missing_reason(cam);
            let absent = set.slots.get(cam).is_none_or(|s| s.frame.is_none());
            missing[cam] = reason.map(|e| e.to_string());
            missing_kind[cam] = reason.map(summary::kind_of);
            if absent && reason.is_none() {
                missing[cam] = Some("no frame from this camera".to_string());
                missing_kind[cam] = missing[cam].clone();
            }
        }
        let out = station.process(&set, clock)?;
        for (cam, d) in out.detections.iter().enumerate() {
            if let Err(kestrel_track::CameraMiss::Detection(e)) = d {
                missing[cam] = Some(e.to_string());
                missing_kind[cam] = Some(e.to_string());
            }
        }
        // Latency: from the set being handed to Kestrel (the source's read returned: for
        // a live source that is when its last frame arrived) to the pose being out. The
        // stage clock need not be the cameras' clock, so the slots' own
        // `t_available_ns` are recorded but not mixed in here.
        let latency_ns = match (t_loaded, clock.now_ns()) {
            (Some(a), Some(b)) => Some(b.saturating_sub(a)),
            _ => None,
        };
        let load_ns = match (t_read, t_loaded) {
            (Some(a), Some(b)) => Some(b.saturating_sub(a)),
            _ => None,
        };
        let ctx = SetContext {
            missing: &missing,
            missing_kind: &missing_kind,
            latency_ns,
            decode_ns: source.decode_ns().or(load_ns),
            world: station.world(),
        };
        summary.add(&set, &out, &ctx, load_ns);
        for sink in sinks.iter_mut() {
            sink.on_set(&set, &out, &ctx)?;
        }
        done += 1;
        progress(done);
    }
    Ok(())
}

#[cfg(test)]
mod tests;
