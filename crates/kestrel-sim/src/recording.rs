//! Recordings: what one simulated run produced. The types, the folder format and its
//! writer and reader live in `kestrel_io::sim_recording` (re-exported here); the runner
//! streams its records into any [`RunSink`] — a [`Recording`] in memory, a
//! [`RecordingWriter`] that writes the folder as the run goes, an [`McapRun`] that writes
//! the MCAP recording `kestrel track --record` writes (the rendered frames included, so
//! `kestrel replay` runs the pipeline on them again), or several at once ([`Tee`]).
//!
//! What the simulator adds is how its own results become the shared line layouts:
//! [`truth_line`] turns the renderer's truth into a `truth.jsonl` line (the one
//! `kestrel render` writes); `poses.jsonl` lines come from the ground station's output
//! through `kestrel_pipeline::PoseLineBuilder`, as with `kestrel track`.

pub use kestrel_io::sim_recording::*;

use crate::SimError;
use crate::render::RenderTruth;
use kestrel_io::{TruthLine, TruthMarker, rows};
use kestrel_pipeline::{McapSink, SetContext, Sink};
use kestrel_track::StationOutput;
use kestrel_types::{FrameSet, ImuSample, TimeNs, s_from_ns};
use nalgebra::{Isometry3, Vector3};
use std::collections::BTreeMap;

/// Where a run's output goes, as it is produced.
pub trait RunSink {
    /// The run starts (`meta`'s summary is not known yet).
    fn begin(&mut self, meta: &Meta) -> Result<(), SimError>;
    /// One frame set as the cameras rendered it (each slot's `t_available_ns` = its
    /// delivery time) and what the ground station made of it, before the set's records.
    /// Only visions that render frames give them; the default ignores them.
    fn frame_set(
        &mut self,
        _set: &FrameSet,
        _out: &StationOutput,
        _ctx: &SetContext<'_>,
    ) -> Result<(), SimError> {
        Ok(())
    }
    /// One record.
    fn record(&mut self, record: RunRecord) -> Result<(), SimError>;
    /// The run has ended; `meta` holds its summary.
    fn finish(&mut self, meta: &Meta) -> Result<(), SimError>;
}

impl RunSink for Recording {
    fn begin(&mut self, meta: &Meta) -> Result<(), SimError> {
        self.meta = meta.clone();
        Ok(())
    }
    fn record(&mut self, record: RunRecord) -> Result<(), SimError> {
        self.push(record);
        Ok(())
    }
    fn finish(&mut self, meta: &Meta) -> Result<(), SimError> {
        self.meta = meta.clone();
        Ok(())
    }
}

impl<W: std::io::Write> RunSink for RecordingWriter<W> {
    fn begin(&mut self, meta: &Meta) -> Result<(), SimError> {
        Ok(RecordingWriter::begin(self, meta)?)
    }
    fn record(&mut self, record: RunRecord) -> Result<(), SimError> {
        Ok(self.write(&record)?)
    }
    fn finish(&mut self, meta: &Meta) -> Result<(), SimError> {
        Ok(RecordingWriter::finish(self, meta)?)
    }
}

/// The run into an MCAP recording, through the pipeline's own [`McapSink`]: each frame
/// set's rendered images, detections and pose exactly as `kestrel track --record` writes
/// them, the IMU on `/imu`, and the simulator's own records as JSON on `/sim/state`,
/// `/sim/commands`, `/sim/estimates`, `/sim/truth` (the `truth.jsonl` lines), `/sim/link`
/// and, at the end, `/sim/meta`. `kestrel replay` runs the same pipeline on the frames.
pub struct McapRun {
    sink: McapSink,
    last_t_ns: TimeNs,
}

impl McapRun {
    /// Around a sink on an open recorder (made with the rig the ground station uses).
    pub fn new(sink: McapSink) -> Self {
        McapRun { sink, last_t_ns: 0 }
    }

    /// A new MCAP file at `path` for a run tracked on `tracked` (its rig and body text are
    /// stored in the file, so `kestrel replay` tracks on exactly the same numbers).
    pub fn create(
        path: &std::path::Path,
        tracked: &crate::scenario::TrackerConfig,
    ) -> Result<Self, SimError> {
        let mut config = kestrel_record::RecorderConfig::new(
            tracked.rig.cameras.iter().map(|c| c.name.clone()).collect(),
        );
        config.rig_toml = Some(tracked.rig_toml.clone());
        config.body_toml = Some(tracked.body_toml.clone());
        let recorder = kestrel_record::McapRecorder::create(path, config).map_err(|e| {
            SimError::Sink(kestrel_pipeline::PipelineError::Sink {
                sink: path.display().to_string(),
                message: e.to_string(),
            })
        })?;
        Ok(McapRun::new(McapSink::new(recorder)))
    }

    /// What was written, once finished.
    pub fn summary(&self) -> Option<kestrel_record::RecordingSummary> {
        self.sink.summary()
    }
}

impl RunSink for McapRun {
    fn begin(&mut self, _meta: &Meta) -> Result<(), SimError> {
        Ok(())
    }

    fn frame_set(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
    ) -> Result<(), SimError> {
        Ok(self.sink.on_set(set, out, ctx)?)
    }

    fn record(&mut self, record: RunRecord) -> Result<(), SimError> {
        let s = &mut self.sink;
        let t_ns = match &record {
            RunRecord::State(r) => {
                s.write_json("/sim/state", r.t_ns, r)?;
                r.t_ns
            }
            RunRecord::Imu(r) => {
                s.write_imu(&ImuSample {
                    t_ns: r.t_ns,
                    seq: r.seq,
                    gyro_rad_s: Vector3::from(r.gyro_rad_s),
                    accel_m_s2: Vector3::from(r.accel_m_s2),
                })?;
                r.t_ns
            }
            RunRecord::Command(r) => {
                s.write_json("/sim/commands", r.t_ns, r)?;
                r.t_ns
            }
            RunRecord::Estimate(r) => {
                s.write_json("/sim/estimates", r.t_ns, r)?;
                r.t_ns
            }
            RunRecord::Truth(r) => {
                s.write_json("/sim/truth", r.t_ns, r.as_ref())?;
                r.t_ns
            }
            RunRecord::Link(r) => {
                s.write_json("/sim/link", r.t_sent_ns, r)?;
                r.t_sent_ns
            }
            // Written from the station's output by `frame_set` (`/kestrel/detections`,
            // `/kestrel/pose`).
            RunRecord::Detection(_) | RunRecord::Pose(_) => self.last_t_ns,
        };
        self.last_t_ns = self.last_t_ns.max(t_ns);
        Ok(())
    }

    fn finish(&mut self, meta: &Meta) -> Result<(), SimError> {
        self.sink.write_json("/sim/meta", self.last_t_ns, meta)?;
        Ok(self.sink.finish()?)
    }
}

/// Several sinks fed the same run, in order.
pub struct Tee<'a>(pub Vec<&'a mut dyn RunSink>);

impl RunSink for Tee<'_> {
    fn begin(&mut self, meta: &Meta) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|s| s.begin(meta))
    }
    fn frame_set(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
    ) -> Result<(), SimError> {
        self.0
            .iter_mut()
            .try_for_each(|s| s.frame_set(set, out, ctx))
    }
    fn record(&mut self, record: RunRecord) -> Result<(), SimError> {
        let Some((last, first)) = self.0.split_last_mut() else {
            return Ok(());
        };
        for s in first {
            s.record(record.clone())?;
        }
        last.record(record)
    }
    fn finish(&mut self, meta: &Meta) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|s| s.finish(meta))
    }
}

/// The `truth.jsonl` line of one frame set: the true `ref_from_body` (mid-exposure) and,
/// per marker, its centre and each camera's projection, visible fraction and radius
/// (`per_camera[i]` is camera `i`'s truth; `camera_names` and `marker_names` name them).
pub fn truth_line(
    frame: usize,
    t_ns: TimeNs,
    ref_from_body: &Isometry3<f64>,
    camera_names: &[String],
    marker_names: &[String],
    per_camera: &[RenderTruth],
) -> TruthLine {
    let mut markers: BTreeMap<String, TruthMarker> = BTreeMap::new();
    for (cam, truth) in camera_names.iter().zip(per_camera) {
        for m in &truth.markers {
            let Some(name) = marker_names.get(m.marker) else {
                continue;
            };
            let entry = markers.entry(name.clone()).or_insert_with(|| TruthMarker {
                position_m: m.center_in_ref_m.coords.into(),
                projected_px: BTreeMap::new(),
                visible_fraction: BTreeMap::new(),
                radius_px: BTreeMap::new(),
            });
            entry
                .projected_px
                .insert(cam.clone(), m.center_px.map(|p| [p.x, p.y]));
            entry
                .visible_fraction
                .insert(cam.clone(), m.visible_fraction);
            entry.radius_px.insert(cam.clone(), m.radius_px);
        }
    }
    TruthLine {
        frame,
        t_ns,
        t_s: s_from_ns(t_ns),
        position_m: ref_from_body.translation.vector.into(),
        rotation: rows(ref_from_body.rotation.to_rotation_matrix().matrix()),
        markers,
    }
}
