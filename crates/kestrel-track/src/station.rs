//! The ground station: the tracker and the world frame, run once per
//! frame set, whatever the source (frame folder, recording, live cameras, the simulator's
//! rendered cameras). copper-rs is the model: sources and sinks change, this does not.
//!
//! Per frame set: the predicted search; a full-frame search when the prediction gave no
//! pose; the refine pass where the pose puts markers it did not use; the pose in the
//! chosen frame of reference and in the world frame (what the vehicle is sent; the sinks,
//! e.g. `kestrel-mavlink`, turn it into messages). Stage times come from an
//! injected [`StageClock`] (the binary passes a wall clock; the simulator and the tests
//! pass [`NoClock`]): nothing here reads the clock itself.

use crate::{
    CameraMiss, FrameOfReference, InvalidPose, TrackError, Tracker, TrackerConfig, Triangulation,
    WorldFrame,
};
use kestrel_types::{Body, BodyPose, Detections, FrameSet, ImageView, Rig, TimeNs};
use nalgebra::Isometry3;

/// A source of timestamps for stage timings, nanoseconds on any monotonic clock.
pub trait StageClock {
    /// Now, or `None` when this clock does not measure (then no stage times are kept).
    fn now_ns(&mut self) -> Option<u64>;
}

/// A clock that does not measure: stage times stay `None`.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl StageClock for NoClock {
    fn now_ns(&mut self) -> Option<u64> {
        None
    }
}

/// Nanoseconds spent in each stage of one frame set (all passes together).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Detection (predicted search, full retry and refine pass).
    pub detect_ns: u64,
    /// Triangulation.
    pub triangulate_ns: u64,
    /// Pose.
    pub pose_ns: u64,
}

/// Ground-station settings.
#[derive(Debug, Clone)]
pub struct StationConfig {
    /// The tracker's settings.
    pub tracker: TrackerConfig,
    /// Frame poses are reported in.
    pub frame_of_reference: FrameOfReference,
}

impl Default for StationConfig {
    fn default() -> Self {
        StationConfig {
            tracker: TrackerConfig::default(),
            frame_of_reference: FrameOfReference::Camera,
        }
    }
}

/// What the ground station made of one frame set.
#[derive(Debug, Clone)]
pub struct StationOutput {
    /// Index of the frame set in its source.
    pub index: u64,
    /// The set's capture time: the earliest capture time of its frames (`None`: no camera
    /// gave a frame). The pose is stamped with it.
    pub t_capture_ns: Option<TimeNs>,
    /// Per camera: the detections, or why there are none.
    pub detections: Vec<Result<Detections, CameraMiss>>,
    /// Triangulated markers, their pixels and the rejected ones.
    pub triangulation: Triangulation,
    /// The pose in the reference frame (camera 0), or why there is none.
    pub pose: Result<BodyPose, InvalidPose>,
    /// The pose in the chosen frame of reference (`ref_from_body` for the camera frame,
    /// `world_from_body` for the world frame), when there is a pose.
    pub pose_in_frame: Option<Isometry3<f64>>,
    /// The pose in the world frame (what the vehicle is sent), whatever frame the
    /// station reports in, when there is a pose.
    pub world_from_body: Option<Isometry3<f64>>,
    /// Whether the prediction gave no pose and the set was searched again in full.
    pub full_search_retry: bool,
    /// Stage times, when the clock measures.
    pub stage_times: Option<StageTimes>,
}

impl StationOutput {
    /// The output of a station that was handed its pose (a test double or a replayed
    /// pose, with no image behind it): no detections, no triangulation, the pose in the
    /// camera frame of reference, captured at `t_capture_ns`.
    pub fn from_pose(
        index: u64,
        t_capture_ns: TimeNs,
        pose: Result<BodyPose, InvalidPose>,
    ) -> Self {
        let pose_in_frame = pose.as_ref().ok().map(|p| p.ref_from_body);
        StationOutput {
            index,
            t_capture_ns: Some(t_capture_ns),
            detections: Vec::new(),
            triangulation: Triangulation::default(),
            pose,
            pose_in_frame,
            world_from_body: None,
            full_search_retry: false,
            stage_times: None,
        }
    }

    /// Whether at least one camera gave an image.
    pub fn any_image(&self) -> bool {
        self.detections
            .iter()
            .any(|d| !matches!(d, Err(CameraMiss::NoImage)))
    }
}

/// The ground station. Build once with [`GroundStation::new`], then
/// [`GroundStation::process`] every frame set.
pub struct GroundStation {
    tracker: Tracker,
    world: WorldFrame,
    /// The world frame for the vehicle (latches the first pose when no origin is stored).
    vehicle_world: WorldFrame,
}

impl GroundStation {
    /// A station for `rig` and `body`; in the world frame of reference the origin is the
    /// rig's stored one, else the first valid pose.
    pub fn new(rig: &Rig, body: &Body, config: StationConfig) -> Result<Self, TrackError> {
        let tracker = Tracker::new(rig, body, config.tracker)?;
        Ok(GroundStation {
            tracker,
            world: WorldFrame::new(config.frame_of_reference, rig.ref_from_world),
            vehicle_world: WorldFrame::new(FrameOfReference::World, rig.ref_from_world),
        })
    }

    /// The tracker (camera and marker names, prediction state).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The world frame converter (its origin once known).
    pub fn world(&self) -> &WorldFrame {
        &self.world
    }

    /// Runs the tracker on one frame set. `None` slots (no frame from that camera) are
    /// reported as [`CameraMiss::NoImage`]; a set with the wrong number of slots is an
    /// error.
    pub fn process(
        &mut self,
        set: &FrameSet,
        clock: &mut dyn StageClock,
    ) -> Result<StationOutput, TrackError> {
        let views: Vec<Option<ImageView<'_>>> = set
            .slots
            .iter()
            .map(|s| s.frame.as_ref().map(|f| f.view()))
            .collect();
        let t_capture_ns = set.t_capture_ns();
        let t_ns = t_capture_ns.unwrap_or(0);
        // Each camera's views at its own capture time, the pose at the set's earliest.
        let capture_ns: Vec<Option<TimeNs>> = set
            .slots
            .iter()
            .map(|s| s.frame.as_ref().map(|f| f.t_ns))
            .collect();
        let (out, pass) = self
            .tracker
            .process_timed_at(t_ns, &capture_ns, &views, clock)?;
        let pose = out.pose;
        let detections = out.detections;
        let triangulation = Triangulation {
            markers: out.markers,
            blobs: out.used_blobs,
            rejected: out.rejected,
            ..Triangulation::default()
        };
        let pose_in_frame = pose
            .as_ref()
            .ok()
            .map(|p| self.world.convert(&p.ref_from_body));
        let world_from_body = pose
            .as_ref()
            .ok()
            .map(|p| self.vehicle_world.convert(&p.ref_from_body));
        Ok(StationOutput {
            index: set.index,
            t_capture_ns,
            detections,
            triangulation,
            pose,
            pose_in_frame,
            world_from_body,
            full_search_retry: pass.full_search_retry,
            stage_times: pass.stage_times,
        })
    }
}
