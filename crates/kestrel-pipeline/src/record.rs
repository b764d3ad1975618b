//! The recording sink: every frame set as captured, its detections and its pose into an
//! MCAP file ([`kestrel_record::McapRecorder`]), from the same loop as `poses.jsonl`.

use crate::{PipelineError, SetContext, Sink};
use kestrel_record::{DetectionRecord, McapRecorder, PoseRecord, RecordingSummary};
use kestrel_track::{CameraMiss, StationOutput};
use kestrel_types::{Detections, FrameSet};

/// Records the run. Poses are stored as `ref_from_body` (frame `"camera"`), the exact
/// values a replay is compared with.
pub struct McapSink {
    name: String,
    recorder: Option<McapRecorder>,
    summary: Option<RecordingSummary>,
}

impl McapSink {
    /// A sink around an open recorder.
    pub fn new(recorder: McapRecorder) -> Self {
        McapSink {
            name: recorder.path().display().to_string(),
            recorder: Some(recorder),
            summary: None,
        }
    }

    /// What was written, once finished.
    pub fn summary(&self) -> Option<RecordingSummary> {
        self.summary
    }

    /// Writes an IMU sample (`/imu`) — for sources that have one, e.g. the simulator.
    pub fn write_imu(&mut self, sample: &kestrel_types::ImuSample) -> Result<(), PipelineError> {
        match self.recorder.as_mut() {
            Some(rec) => rec.write_imu(sample).map_err(|e| self.err(e)),
            None => Ok(()),
        }
    }

    /// Writes any serialisable value as JSON on `topic` at `t_ns` (telemetry, the
    /// simulator's truth): [`McapRecorder::write_json`].
    pub fn write_json<T: serde::Serialize + ?Sized>(
        &mut self,
        topic: &str,
        t_ns: kestrel_types::TimeNs,
        value: &T,
    ) -> Result<(), PipelineError> {
        match self.recorder.as_mut() {
            Some(rec) => rec.write_json(topic, t_ns, value).map_err(|e| self.err(e)),
            None => Ok(()),
        }
    }

    fn err(&self, e: kestrel_record::RecordError) -> PipelineError {
        PipelineError::Sink {
            sink: self.name.clone(),
            message: e.to_string(),
        }
    }
}

impl Sink for McapSink {
    fn on_set(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        _ctx: &SetContext<'_>,
    ) -> Result<(), PipelineError> {
        let Some(rec) = self.recorder.as_mut() else {
            return Ok(());
        };
        let mut result = rec.write_frame_set(set);
        for (cam, d) in out.detections.iter().enumerate() {
            if result.is_err() {
                break;
            }
            let t_ns = set
                .slots
                .get(cam)
                .and_then(|s| s.frame.as_ref())
                .map_or(out.t_capture_ns.unwrap_or(0), |f| f.t_ns);
            let record = match d {
                Ok(d) => DetectionRecord::new(set.index, d),
                Err(e) => {
                    let mut r = DetectionRecord::new(
                        set.index,
                        &Detections {
                            camera: cam,
                            t_ns,
                            blobs: Vec::new(),
                        },
                    );
                    r.error = Some(match e {
                        CameraMiss::NoImage => "no image".to_string(),
                        other => other.to_string(),
                    });
                    r
                }
            };
            result = rec.write_detections(&record);
        }
        if result.is_ok() {
            result = rec.write_pose(&pose_record(set.index, out));
        }
        result.map_err(|e| self.err(e))
    }

    fn finish(&mut self) -> Result<(), PipelineError> {
        if let Some(rec) = self.recorder.take() {
            let s = rec.finish().map_err(|e| self.err(e))?;
            self.summary = Some(s);
        }
        Ok(())
    }
}

/// The recording record of a set's pose (`ref_from_body`, frame `"camera"`): what
/// [`McapSink`] writes and what a replay is compared with.
pub fn pose_record(set_index: u64, out: &StationOutput) -> PoseRecord {
    match &out.pose {
        Ok(p) => PoseRecord::valid(set_index, "camera", p),
        Err(why) => PoseRecord::invalid(
            set_index,
            out.t_capture_ns.unwrap_or(0),
            "camera",
            &why.to_string(),
        ),
    }
}
