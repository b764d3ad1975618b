//! The world origin from frames of the vehicle standing at its start position (paper eqs.
//! 15–16, `kestrel calibrate origin`): the mean of the valid poses, refused when they
//! spread more than a limit (the vehicle moved, or the rig does not fit the frames).

use crate::{PipelineError, SetContext, Sink, TrackSummary};
use kestrel_geometry::se3::{MeanPose, mean_pose};
use kestrel_track::StationOutput;
use kestrel_types::FrameSet;
use nalgebra::Isometry3;

/// Collects the valid `ref_from_body` poses of a run.
#[derive(Debug, Clone, Default)]
pub struct PoseCollector {
    /// The valid poses, in order.
    pub ref_from_body: Vec<Isometry3<f64>>,
}

impl Sink for PoseCollector {
    fn on_set(
        &mut self,
        _set: &FrameSet,
        out: &StationOutput,
        _ctx: &SetContext<'_>,
    ) -> Result<(), PipelineError> {
        if let Ok(p) = &out.pose {
            self.ref_from_body.push(p.ref_from_body);
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), PipelineError> {
        Ok(())
    }
}

/// Why no origin could be stored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OriginError {
    /// No frame gave a pose.
    #[error("no valid pose in {sets} frame(s) ({causes}); {hint}")]
    NoPose {
        /// Frame sets tried.
        sets: usize,
        /// The invalid causes, counted.
        causes: String,
        /// What to check, from the causes.
        hint: String,
    },
    /// The poses spread more than the limit.
    #[error(
        "the {valid} valid poses spread {spread_mm:.1} mm / {spread_deg:.2}° around their mean \
         (limit {limit_mm} mm): the vehicle moved during these frames, or the rig's calibration \
         does not fit them (a rig from other cameras gives poses that jump)"
    )]
    Spread {
        /// Valid poses.
        valid: usize,
        /// Largest offset from the mean, mm.
        spread_mm: f64,
        /// Largest angle from the mean, degrees.
        spread_deg: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
}

/// The origin from the poses of a run and its summary; `max_spread_m` bounds how far a
/// pose may lie from the mean.
pub fn estimate_origin(
    poses: &[Isometry3<f64>],
    summary: &TrackSummary,
    max_spread_m: f64,
) -> Result<MeanPose, OriginError> {
    let Some(m) = mean_pose(poses) else {
        let causes = summary
            .invalid_reasons
            .iter()
            .map(|(r, n)| format!("{n}× {r}"))
            .collect::<Vec<_>>()
            .join("; ");
        let hint = if summary.sets_with_an_image == 0 {
            "no image could be read: check the frame folder".to_string()
        } else if summary.found.iter().flatten().all(|&n| n == 0) {
            "no marker was found in any image: are the LEDs lit, and is this the vehicle's \
             body file (its colour boxes)?"
                .to_string()
        } else {
            "markers were seen but gave no pose: is the vehicle in view of at least two \
             cameras, and does the rig file belong to these cameras?"
                .to_string()
        };
        return Err(OriginError::NoPose {
            sets: summary.sets,
            causes,
            hint,
        });
    };
    if m.max_offset_m > max_spread_m {
        return Err(OriginError::Spread {
            valid: poses.len(),
            spread_mm: m.max_offset_m * 1e3,
            spread_deg: m.max_angle_rad.to_degrees(),
            limit_mm: max_spread_m * 1e3,
        });
    }
    Ok(m)
}
