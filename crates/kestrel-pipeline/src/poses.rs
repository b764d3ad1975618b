//! The `poses.jsonl` sink: one [`PoseLine`] per frame set, written as it comes.

use crate::{PipelineError, SetContext, Sink};
use kestrel_io::{MarkerLine, PoseLine, rows, to_line};
use kestrel_track::{FrameOfReference, StationOutput, WorldFrame, blob_of};
use kestrel_types::{FrameSet, s_from_ns, yaw_pitch_roll};
use nalgebra::Isometry3;
use std::collections::BTreeMap;
use std::io::Write;

/// Builds the `poses.jsonl` line of one station output.
#[derive(Debug, Clone)]
pub struct PoseLineBuilder {
    camera_names: Vec<String>,
    marker_names: Vec<String>,
    mode: FrameOfReference,
}

impl PoseLineBuilder {
    /// A builder for a rig's cameras and a body's markers, in frame of reference `mode`.
    pub fn new(camera_names: &[String], marker_names: &[String], mode: FrameOfReference) -> Self {
        PoseLineBuilder {
            camera_names: camera_names.to_vec(),
            marker_names: marker_names.to_vec(),
            mode,
        }
    }

    /// The line for `out`. `missing` holds per camera why it gave nothing (prefixed to
    /// the reason of an invalid frame); `world` converts marker positions into the
    /// line's frame of reference (the station's).
    pub fn line(
        &self,
        out: &StationOutput,
        missing: &[Option<String>],
        world: &WorldFrame,
    ) -> PoseLine {
        let tri = &out.triangulation;
        let mut markers: BTreeMap<String, MarkerLine> = BTreeMap::new();
        for (k, name) in self.marker_names.iter().enumerate() {
            // Pixels: those the marker was triangulated from, else what each camera chose.
            let mut pixels = BTreeMap::new();
            match tri.pixels(k) {
                Some(used) => {
                    for (cam, b) in used {
                        pixels.insert(
                            self.camera_names[*cam].clone(),
                            [b.center_px.x, b.center_px.y],
                        );
                    }
                }
                None => {
                    for (cam, d) in out.detections.iter().enumerate() {
                        if let Ok(d) = d
                            && let Some(b) = blob_of(d, k)
                        {
                            pixels.insert(
                                self.camera_names[cam].clone(),
                                [b.center_px.x, b.center_px.y],
                            );
                        }
                    }
                }
            }
            let m3 = tri.markers.iter().find(|m| m.marker == k);
            let why: Vec<&str> = tri
                .rejected
                .iter()
                .filter(|r| r.marker == k)
                .map(|r| r.reason.as_str())
                .collect();
            if pixels.is_empty() && m3.is_none() {
                continue;
            }
            let position_m = m3.map(|m| {
                let p = world.convert_point(&m.point_in_ref_m);
                [p.x, p.y, p.z]
            });
            markers.insert(
                name.clone(),
                MarkerLine {
                    position_m,
                    pixels,
                    rejected: (!why.is_empty()).then(|| why.join("; ")),
                },
            );
        }
        let t_ns = out.t_capture_ns.unwrap_or(0);
        let mut line = PoseLine {
            frame: out.index as usize,
            t_ns,
            t_s: s_from_ns(t_ns),
            valid: false,
            frame_of_reference: self.mode.as_str().to_string(),
            position_m: None,
            rotation: None,
            yaw_pitch_roll_deg: None,
            markers_used: Vec::new(),
            markers,
            residual_m: None,
            reason: None,
        };
        match (&out.pose, &out.pose_in_frame) {
            (Ok(p), Some(q)) => {
                set_pose(&mut line, q);
                line.valid = true;
                line.markers_used = p
                    .markers_used
                    .iter()
                    .map(|&i| self.marker_names[i].clone())
                    .collect();
                line.residual_m = Some(p.residual_m);
            }
            (Err(why), _) => {
                let problems: Vec<String> = missing
                    .iter()
                    .enumerate()
                    .filter_map(|(c, m)| {
                        m.as_ref()
                            .map(|m| format!("camera {:?}: {m}", self.camera_names[c]))
                    })
                    .collect();
                line.reason = Some(if problems.is_empty() {
                    why.to_string()
                } else {
                    format!("{}; {why}", problems.join("; "))
                });
            }
            (Ok(_), None) => line.reason = Some("pose not converted".to_string()),
        }
        line
    }
}

/// Writes `pose` (in the line's frame) into the line's position, rotation and angles.
fn set_pose(line: &mut PoseLine, pose: &Isometry3<f64>) {
    let r = pose.rotation.to_rotation_matrix().into_inner();
    line.position_m = Some(pose.translation.vector.into());
    line.rotation = Some(rows(&r));
    line.yaw_pitch_roll_deg = Some(yaw_pitch_roll(&r).map(f64::to_degrees));
}

/// The `poses.jsonl` sink: a line per set, streamed to `W` (flushed at the end).
pub struct PosesJsonl<W: Write> {
    name: String,
    builder: PoseLineBuilder,
    out: W,
}

impl<W: Write> PosesJsonl<W> {
    /// A sink writing to `out` (`name`, usually the file, appears in errors).
    pub fn new(name: &str, builder: PoseLineBuilder, out: W) -> Self {
        PosesJsonl {
            name: name.to_string(),
            builder,
            out,
        }
    }

    /// The writer back (after the run).
    pub fn into_inner(self) -> W {
        self.out
    }

    fn write_err(&self, e: std::io::Error) -> PipelineError {
        PipelineError::Sink {
            sink: self.name.clone(),
            message: format!("write failed: {e}"),
        }
    }
}

impl<W: Write> Sink for PosesJsonl<W> {
    fn on_set(
        &mut self,
        _set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
    ) -> Result<(), PipelineError> {
        let line = self.builder.line(out, ctx.missing, ctx.world);
        writeln!(self.out, "{}", to_line(&line)).map_err(|e| self.write_err(e))
    }

    fn finish(&mut self) -> Result<(), PipelineError> {
        self.out.flush().map_err(|e| self.write_err(e))
    }
}
