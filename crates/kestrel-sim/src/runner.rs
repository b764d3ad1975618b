//! The closed loop: one simulated clock at 1 kHz drives the vehicle, its IMU, the
//! black box, the on-board flight controller, the cameras, the ground station and the
//! link.
//!
//! Per tick `t` (1 ms):
//! 1. link messages that have arrived by `t` go to [`FlightController::on_link`];
//! 2. the IMU samples the true rate and specific force; the black box updates its
//!    attitude estimate; the controller's [`FlightController::step`] returns a command;
//!    the black box turns it into rotor commands;
//! 3. the vehicle is integrated over [t, t + 1 ms] (RK4) with pushes, gusts and wind;
//!    the floor stops it ([`crate::dynamics::Vehicle::rest_on_floor`]), and the run ends
//!    early (recorded in `summary.end`, [`RunEnd`]) when it crashes into the floor
//!    (touch-down faster than `[flight_volume] crash_speed_m_s`), has landed (rested on
//!    the floor for [`LANDED_REST_S`] after a gentle touch-down) or has left the flight
//!    volume (a fly-away);
//! 4. when a frame's exposure window has passed, every camera's frame is rendered from
//!    the true poses over the exposure and the frame set goes through the [`Vision`]
//!    pipeline (renderer + the real tracker); the result is converted to the world frame
//!    as the ground station does (first valid pose or stored origin), and sent at
//!    capture + camera delay + processing; the link delays it again (or loses it). The
//!    setpoint it carries is the schedule's until the battery (the ground station reads
//!    it as telemetry) falls to `[failsafe] battery_land_v`; from then the ground station
//!    lands the vehicle: the setpoint descends at `land_speed_m_s` from where it was.
//!
//! In positioning-table mode the pose follows the programmed table path and only the
//! cameras, tracker and recording run.

use crate::SimError;
use crate::dynamics::{StepInputs, Vehicle, VehicleState};
use crate::imu::Imu;
use crate::link::DelayLine;
use crate::lowlevel::LowLevel;
use crate::recording::{
    BlobRecord, CameraMeta, CommandRecord, DetectionRecord, EstimateRecord, FORMAT, ImuRecord,
    LinkRecord, Meta, PoseJson, Recording, RunEnd, RunRecord, RunSink, StateRecord, Summary, Tee,
    truth_line,
};
use crate::render::{MarkerRenderer, RenderConfig, RenderTruth, VehicleModel};
use crate::scenario::{ControllerKind, Scenario, table_pose_at, table_waypoints};
use kestrel_geometry::{interpolate_pose, wrap_angle};
use kestrel_pipeline::{PoseLineBuilder, SetContext};
use kestrel_track::{
    FrameOfReference, GroundStation as TrackStation, NoClock, StationConfig, StationOutput,
    WorldFrame,
};
use kestrel_types::rng::Rng;
use kestrel_types::{
    AttitudeCommand, Body, BodyPose, FlightController, Frame, FrameSet, FrameSlot, LinkMessage,
    NavEstimate, OnboardInput, PixelFormat, Rig, Setpoint, TimeNs, yaw_pitch_roll,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;
use std::sync::Mutex;

/// Simulation tick, nanoseconds (1 kHz).
pub const TICK_NS: TimeNs = 1_000_000;

/// Random stream ids derived from the scenario seed (one per component).
pub mod streams {
    /// IMU noise and biases.
    pub const IMU: u64 = 1;
    /// Black-box estimate bias.
    pub const LOWLEVEL: u64 = 2;
    /// Camera delays.
    pub const CAMERA_DELAY: u64 = 3;
    /// Processing delay.
    pub const PROCESSING: u64 = 4;
    /// Link delay and loss.
    pub const LINK: u64 = 5;
    /// Gusts.
    pub const GUST: u64 = 6;
    /// Rendering noise.
    pub const RENDER: u64 = 7;
    /// Clutter layout.
    pub const CLUTTER: u64 = 8;
}

/// What the vision pipeline made of one frame set.
#[derive(Debug, Clone)]
pub struct VisionOutput {
    /// Frames rendered for this set (one per camera).
    pub frames_rendered: u32,
    /// What the ground station made of the set (in the camera frame of reference): the
    /// detections per camera, the triangulation and the pose in the reference frame
    /// (camera 0), or why there is none.
    pub station: StationOutput,
    /// Per camera, what the renderer drew (empty when the vision draws nothing).
    pub truth: Vec<RenderTruth>,
}

/// The camera side of the simulation: render each camera's frame from the true pose and
/// run the tracking pipeline on the frames. The real implementation renders with the
/// marker renderer and tracks with `kestrel_track::Tracker`; tests may plug in others.
pub trait Vision {
    /// One frame set captured at `t_ns` (mid-exposure); `ref_from_body_over_exposure`
    /// holds the true pose sampled evenly over the exposure (one entry: no blur).
    fn capture(
        &mut self,
        t_ns: TimeNs,
        seq: u64,
        ref_from_body_over_exposure: &[Isometry3<f64>],
    ) -> Result<VisionOutput, SimError>;

    /// One frame set whose cameras captured at different times (unsynchronised
    /// cameras): per camera, its capture time (mid-exposure) and the true pose sampled
    /// over its exposure; `seq` as for [`Vision::capture`]. The default treats the set as
    /// captured at camera 0's time, as a vision without per-camera rendering must.
    fn capture_skewed(
        &mut self,
        seq: u64,
        per_camera: &[CameraExposure<'_>],
    ) -> Result<VisionOutput, SimError> {
        match per_camera.first() {
            Some(c) => self.capture(c.t_ns, seq, c.ref_from_body_over_exposure),
            None => Err(SimError::Vision("a frame set of no cameras".into())),
        }
    }

    /// The frame set the last [`Vision::capture`] rendered, for sinks that record frames
    /// (`None`: this vision renders none).
    fn frames_mut(&mut self) -> Option<&mut FrameSet> {
        None
    }
}

/// One camera's capture in [`Vision::capture_skewed`].
#[derive(Debug, Clone, Copy)]
pub struct CameraExposure<'a> {
    /// Capture time (mid-exposure), ns.
    pub t_ns: TimeNs,
    /// The true pose sampled evenly over this camera's exposure (one entry: no blur).
    pub ref_from_body_over_exposure: &'a [Isometry3<f64>],
}

impl<F> Vision for F
where
    F: FnMut(TimeNs, u64, &[Isometry3<f64>]) -> Result<VisionOutput, SimError>,
{
    fn capture(
        &mut self,
        t_ns: TimeNs,
        seq: u64,
        ref_from_body_over_exposure: &[Isometry3<f64>],
    ) -> Result<VisionOutput, SimError> {
        self(t_ns, seq, ref_from_body_over_exposure)
    }
}

/// A test double for [`Vision`] that renders nothing: it returns the mid-exposure true
/// pose with Gaussian noise (`sigma_m` per axis, `sigma_rad` per rotation axis). For
/// tests of the loop's timing and plumbing and of the on-board estimators (flown on this
/// plant without rendering, `kestrel-control`'s closed-loop tests) — real runs use the
/// renderer and the tracker.
#[derive(Debug, Clone)]
pub struct NoisyTruthVision {
    /// Position noise, metres.
    pub sigma_m: f64,
    /// Rotation noise, radians.
    pub sigma_rad: f64,
    /// Noise stream.
    pub rng: Rng,
}

impl Vision for NoisyTruthVision {
    fn capture(
        &mut self,
        t_ns: TimeNs,
        seq: u64,
        poses: &[Isometry3<f64>],
    ) -> Result<VisionOutput, SimError> {
        let Some(mid) = poses.get(poses.len() / 2) else {
            return Err(SimError::Vision("no pose over the exposure".to_string()));
        };
        let mut n = || Vector3::new(self.rng.normal(), self.rng.normal(), self.rng.normal());
        let dp = n() * self.sigma_m;
        let dr = n() * self.sigma_rad;
        let pose = Isometry3::from_parts(
            Translation3::from(mid.translation.vector + dp),
            UnitQuaternion::from_scaled_axis(dr) * mid.rotation,
        );
        let pose = BodyPose {
            t_ns,
            ref_from_body: pose,
            residual_m: 0.0,
            markers_used: vec![0, 1, 2, 3],
        };
        Ok(VisionOutput {
            frames_rendered: 0,
            station: StationOutput::from_pose(seq, t_ns, Ok(pose)),
            truth: Vec::new(),
        })
    }
}

/// The real camera side: every rig camera renders its frame with the marker renderer
/// ([`crate::render::MarkerRenderer`]) and the frame set goes through
/// `kestrel_track::Tracker` (detection, triangulation, pose) — the simulator never hands
/// the tracker a pose.
pub struct RenderTrackVision {
    renderers: Vec<MarkerRenderer>,
    /// The frame set the cameras render into (one slot per camera, always filled).
    set: FrameSet,
    station: TrackStation,
    rng: Rng,
    /// Whether the cameras render side by side, one thread each (the default; see
    /// [`RenderTrackVision::set_parallel_render`]).
    parallel: bool,
}

impl RenderTrackVision {
    /// Builds one renderer per camera of the true `rig` with `config` (its
    /// `camera_index` is set per camera) and the tracker, with its default settings, on
    /// `calibrated` (the rig as the ground station knows it; pass `rig` again for a
    /// perfect calibration); `rng` drives the sensor noise.
    pub fn new(
        rig: &Rig,
        calibrated: &Rig,
        body: &Body,
        config: &RenderConfig,
        rng: Rng,
    ) -> Result<Self, SimError> {
        let configs = vec![config.clone(); rig.cameras.len()];
        Self::with_configs(rig, calibrated, body, &configs, rng)
    }

    /// As [`RenderTrackVision::new`] with one render configuration per camera of `rig`
    /// (e.g. clutter laid out over each camera's own image size).
    pub fn with_configs(
        rig: &Rig,
        calibrated: &Rig,
        body: &Body,
        configs: &[RenderConfig],
        rng: Rng,
    ) -> Result<Self, SimError> {
        if configs.len() != rig.cameras.len() {
            return Err(SimError::Vision(format!(
                "{} render configurations for {} cameras",
                configs.len(),
                rig.cameras.len()
            )));
        }
        // Each camera's renderer (its static background through the webcam model is
        // most of a short run's time) is built on its own thread: they share nothing.
        let jobs: Vec<_> = rig.cameras.iter().zip(configs).enumerate().collect();
        let renderers = side_by_side(jobs, |(i, (cam, config))| {
            let cfg = RenderConfig {
                camera_index: i,
                ..config.clone()
            };
            MarkerRenderer::new(cam, body, cfg).map_err(|e| SimError::Vision(e.to_string()))
        })
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
        let mut set = FrameSet::new(0);
        for (i, (cam, config)) in rig.cameras.iter().zip(configs).enumerate() {
            let fmt = config.format;
            let (w, h) = (cam.intrinsics.width, cam.intrinsics.height);
            set.slots.push(FrameSlot {
                frame: Some(Frame {
                    camera: i,
                    seq: 0,
                    t_ns: 0,
                    width: w,
                    height: h,
                    format: fmt,
                    data: vec![0; fmt.row_bytes(w) * h as usize],
                }),
                ..FrameSlot::default()
            });
        }
        // The ground station's tracking, as on live cameras and recordings (the runner
        // converts to the world frame and schedules setpoints itself: it also knows the
        // failsafe).
        let station = TrackStation::new(calibrated, body, StationConfig::default())
            .map_err(|e| SimError::Vision(e.to_string()))?;
        Ok(RenderTrackVision {
            renderers,
            set,
            station,
            rng,
            parallel: true,
        })
    }

    /// Renders the cameras of a frame set one after the other on the calling thread
    /// (`false`) or side by side, one thread per camera (`true`, the default). The
    /// frames are the same either way (each camera's noise seed is drawn in camera
    /// order before the renders start); one thread gives one core's cost per frame
    /// set, side by side the wall time a machine with a core per camera gives.
    pub fn set_parallel_render(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// Rebuilds the ground station with `config` (tracking on `calibrated` for `body`,
    /// as in [`RenderTrackVision::new`]): e.g. a tracker setting switched off to measure
    /// what it does.
    pub fn set_station_config(
        &mut self,
        calibrated: &Rig,
        body: &Body,
        config: StationConfig,
    ) -> Result<(), SimError> {
        self.station = TrackStation::new(calibrated, body, config)
            .map_err(|e| SimError::Vision(e.to_string()))?;
        Ok(())
    }

    /// The render configuration a scenario's `[camera]` section asks for, for camera 0
    /// of its rig ([`RenderTrackVision::render_config_for`]).
    pub fn render_config(s: &Scenario) -> RenderConfig {
        Self::render_config_for(s, &s.rig(), 0)
    }

    /// The render configurations of every camera of the scenario's rig.
    pub fn render_configs(s: &Scenario) -> Vec<RenderConfig> {
        let rig = s.rig();
        (0..rig.cameras.len())
            .map(|i| Self::render_config_for(s, &rig, i))
            .collect()
    }

    /// The render configuration a scenario's `[camera]` section asks for, for camera
    /// `camera` of `rig` (the scenario's): the clutter is laid out over that camera's
    /// image (width × height), from the scenario's clutter stream, so cameras of one
    /// size share one layout. No clutter for a camera index the rig does not have.
    pub fn render_config_for(s: &Scenario, rig: &Rig, camera: usize) -> RenderConfig {
        let c = &s.camera;
        let mut cfg = RenderConfig {
            exposure_s: c.exposure_ms * 1e-3,
            motion_blur_samples: c.exposure_samples.max(1) as u32,
            supersample: c.supersample,
            blur_sigma_px: c.blur_sigma_px,
            format: if c.yuyv {
                PixelFormat::Yuyv
            } else {
                PixelFormat::Rgb8
            },
            ..c.model.config()
        };
        if !c.noise {
            cfg.noise = crate::render::SensorNoise::none();
        }
        if !c.occlusion {
            cfg.vehicle = VehicleModel::None;
        }
        if c.clutter > 0
            && let Some(cam) = rig.cameras.get(camera)
        {
            let colours: Vec<[u8; 3]> = s.body().markers.iter().map(|m| m.rgb).collect();
            let mut rng = Rng::derive(s.seed, streams::CLUTTER);
            let (w, h) = (cam.intrinsics.width, cam.intrinsics.height);
            cfg.distractors =
                crate::render::Distractor::random_clutter(&mut rng, w, h, &colours, c.clutter);
        }
        cfg
    }
}

/// `f` on every job, the first on the calling thread and each other on a scoped thread
/// of its own (inline when the system gives no thread), the results in the jobs' order.
/// A panic in a job is resumed on the calling thread.
pub fn side_by_side<J: Send, R: Send>(jobs: Vec<J>, f: impl Fn(J) -> R + Sync) -> Vec<R> {
    // Each job waits in a slot that its thread empties, so that a job whose thread could
    // not be made is still there to run inline.
    let slots: Vec<Mutex<Option<J>>> = jobs.into_iter().map(|j| Mutex::new(Some(j))).collect();
    let take = |i: usize| slots[i].lock().ok().and_then(|mut s| s.take());
    let f = &f;
    std::thread::scope(|scope| {
        let threads: Vec<_> = (1..slots.len())
            .map(|i| {
                std::thread::Builder::new()
                    .spawn_scoped(scope, move || take(i).map(f))
                    .ok()
            })
            .collect();
        let mut out = Vec::with_capacity(slots.len());
        out.extend(take(0).map(f));
        for (i, t) in (1..).zip(threads) {
            out.extend(match t {
                Some(t) => t.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
                None => take(i).map(f),
            });
        }
        out
    })
}

impl Vision for RenderTrackVision {
    fn frames_mut(&mut self) -> Option<&mut FrameSet> {
        Some(&mut self.set)
    }

    fn capture(
        &mut self,
        t_ns: TimeNs,
        seq: u64,
        ref_from_body_over_exposure: &[Isometry3<f64>],
    ) -> Result<VisionOutput, SimError> {
        self.render_and_track(seq, |_| (t_ns, ref_from_body_over_exposure))
    }

    fn capture_skewed(
        &mut self,
        seq: u64,
        per_camera: &[CameraExposure<'_>],
    ) -> Result<VisionOutput, SimError> {
        if per_camera.len() != self.renderers.len() {
            return Err(SimError::Vision(format!(
                "{} camera exposures for {} cameras",
                per_camera.len(),
                self.renderers.len()
            )));
        }
        self.render_and_track(seq, |c| {
            (
                per_camera[c].t_ns,
                per_camera[c].ref_from_body_over_exposure,
            )
        })
    }
}

impl RenderTrackVision {
    /// Renders camera `c` at the capture time and poses `exposure(c)` gives, then runs
    /// the ground station on the set.
    fn render_and_track<'p>(
        &mut self,
        seq: u64,
        exposure: impl Fn(usize) -> (TimeNs, &'p [Isometry3<f64>]),
    ) -> Result<VisionOutput, SimError> {
        self.set.index = seq;
        // One noise seed per rendered camera, drawn in camera order (as one render after
        // the other draws them), so the frames do not depend on how the renders overlap.
        let mut jobs = Vec::with_capacity(self.renderers.len());
        for (c, (r, slot)) in self
            .renderers
            .iter_mut()
            .zip(self.set.slots.iter_mut())
            .enumerate()
        {
            let Some(f) = slot.frame.as_mut() else {
                continue;
            };
            let (t_ns, poses) = exposure(c);
            f.t_ns = t_ns;
            f.seq = seq;
            jobs.push((r, f, t_ns, poses, self.rng.next_u64()));
        }
        let render = |(r, f, t_ns, poses, noise_seed): (
            &mut MarkerRenderer,
            &mut Frame,
            TimeNs,
            &[Isometry3<f64>],
            u64,
        )| {
            r.render_into_seeded(poses, noise_seed, t_ns, seq, f)
                .map_err(|e| SimError::Vision(e.to_string()))
        };
        let truth = if self.parallel {
            side_by_side(jobs, render)
        } else {
            jobs.into_iter().map(render).collect()
        }
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
        let station = self
            .station
            .process(&self.set, &mut NoClock)
            .map_err(|e| SimError::Vision(e.to_string()))?;
        Ok(VisionOutput {
            frames_rendered: self.set.slots.len() as u32,
            station,
            truth,
        })
    }
}

/// An open-loop controller that replays a command schedule (each key held from its
/// time on; before the first key, the first key).
#[derive(Debug, Clone)]
pub struct ScriptedController {
    keys: Vec<(TimeNs, AttitudeCommand)>,
}

impl ScriptedController {
    /// From `(time, command)` keys in time order.
    pub fn new(keys: Vec<(TimeNs, AttitudeCommand)>) -> Self {
        ScriptedController { keys }
    }
    /// From a scenario's `[[controller.command]]` keys; a missing thrust is the nominal
    /// vehicle's weight (without payload: the black box does not know the payload).
    pub fn from_scenario(s: &Scenario) -> Self {
        let weight = s.vehicle.mass_kg * crate::dynamics::G_M_S2;
        let keys = s
            .controller
            .commands
            .iter()
            .map(|k| {
                let t = kestrel_types::ns_from_s(k.t_s);
                (
                    t,
                    AttitudeCommand {
                        t_ns: t,
                        roll_rad: k.roll_deg.to_radians(),
                        pitch_rad: k.pitch_deg.to_radians(),
                        yaw_rate_rad_s: k.yaw_rate_deg_s.to_radians(),
                        thrust_n: k.thrust_n.unwrap_or(weight),
                    },
                )
            })
            .collect();
        ScriptedController { keys }
    }
}

impl FlightController for ScriptedController {
    fn on_link(&mut self, _now_ns: TimeNs, _msg: &LinkMessage) {}
    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let t = input.imu.t_ns;
        let i = self.keys.partition_point(|(tk, _)| *tk <= t);
        let mut c = match i
            .checked_sub(1)
            .or(if self.keys.is_empty() { None } else { Some(0) })
        {
            Some(i) => self.keys[i].1,
            None => AttitudeCommand {
                t_ns: t,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                yaw_rate_rad_s: 0.0,
                thrust_n: 0.0,
            },
        };
        c.t_ns = t;
        c
    }
}

/// A simple position controller on the delayed link pose — a test double, not one of
/// the paper's controllers: PD on position with the velocity from successive link poses
/// (at their capture times), the pose extrapolated to now, an integral on height
/// (battery sag), small-angle inversion to roll/pitch/thrust, P on yaw.
///
/// Without a pose for longer than `vision_timeout_s` (the vehicle out of the cameras'
/// view, tracking lost, link down) it stops extrapolating and descends: level, no yaw
/// rate, the vertical velocity — seeded from the link velocity, then integrated from the
/// IMU (leaky, τ = 2 s) — held at `descent_rate_m_s`, with the hover thrust it had
/// learnt (nominal + height integral). Position control resumes with the next pose.
#[derive(Debug, Clone)]
pub struct LinkPdController {
    /// Position gain, 1/s².
    pub kp: f64,
    /// Velocity gain, 1/s.
    pub kd: f64,
    /// Height integral gain, 1/s³.
    pub ki_z: f64,
    /// Largest magnitude of the height integral's contribution, m/s² (anti-windup).
    pub i_limit_z_m_s2: f64,
    /// Yaw gain, 1/s.
    pub k_yaw: f64,
    /// Nominal mass used for the thrust, kg.
    pub mass_kg: f64,
    /// Longest time without a pose before the failsafe descent, s.
    pub vision_timeout_s: f64,
    /// Failsafe descent rate, m/s (down).
    pub descent_rate_m_s: f64,
    /// Gain of the failsafe's vertical-velocity loop, (m/s²)/(m/s).
    pub descent_gain_per_s: f64,
    last: Option<(TimeNs, Vector3<f64>)>,
    last_pose_rx_ns: Option<TimeNs>,
    velocity: Vector3<f64>,
    yaw: f64,
    setpoint: Option<Setpoint>,
    integral_z: f64,
    last_step_ns: Option<TimeNs>,
    failsafe_vz: Option<f64>,
}

impl LinkPdController {
    /// Gains that are stable with the paper's ≈ 120 ms delays: kp 2.5, kd 2.5, ki_z 0.8.
    ///
    /// The height integral may contribute up to 5 m/s²: the thrust a command buys falls
    /// with (V/V_ref)², so the battery's whole range, 12 V down to its 10 V floor, needs
    /// (12/10)² − 1 = 44 % more thrust, g · 0.44 = 4.3 m/s², plus a margin. (A limit of
    /// 1.6 m/s² — ±2 m·s at this gain — was reached at 11.15 V after ≈ 425 s of the
    /// shipped scenarios; from there the vehicle sank until the cameras lost it.)
    /// Failsafe: 0.5 s timeout, 0.3 m/s descent, loop gain 2 s⁻¹, as the flight
    /// controllers' `kestrel_control::FailsafeConfig` defaults.
    pub fn new(mass_kg: f64) -> Self {
        LinkPdController {
            kp: 2.5,
            kd: 2.5,
            ki_z: 0.8,
            i_limit_z_m_s2: 5.0,
            k_yaw: 1.5,
            mass_kg,
            vision_timeout_s: 0.5,
            descent_rate_m_s: 0.3,
            descent_gain_per_s: 2.0,
            last: None,
            last_pose_rx_ns: None,
            velocity: Vector3::zeros(),
            yaw: 0.0,
            setpoint: None,
            integral_z: 0.0,
            last_step_ns: None,
            failsafe_vz: None,
        }
    }

    /// Whether the vision-loss failsafe is flying (no pose for longer than the timeout).
    pub fn in_failsafe(&self) -> bool {
        self.failsafe_vz.is_some()
    }

    /// The height integral's contribution now, m/s² (z down: negative = more thrust).
    pub fn integral_term_z_m_s2(&self) -> f64 {
        self.ki_z * self.integral_z
    }
}

impl FlightController for LinkPdController {
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        self.setpoint = Some(msg.setpoint);
        if let Some(p) = &msg.world_from_body {
            let pos = p.translation.vector;
            if let Some((t0, p0)) = self.last
                && msg.t_capture_ns > t0
            {
                let dt = (msg.t_capture_ns - t0) as f64 * 1e-9;
                let v = (pos - p0) / dt;
                self.velocity += 0.5 * (v - self.velocity);
            }
            self.last = Some((msg.t_capture_ns, pos));
            self.last_pose_rx_ns = Some(now_ns);
            self.yaw = yaw_pitch_roll(p.rotation.to_rotation_matrix().matrix())[0];
        }
    }

    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let t = input.imu.t_ns;
        let g = crate::dynamics::G_M_S2;
        let dt = self
            .last_step_ns
            .map(|t0| t.saturating_sub(t0) as f64 * 1e-9)
            .unwrap_or(0.0);
        self.last_step_ns = Some(t);
        let level = |thrust_n: f64| AttitudeCommand {
            t_ns: t,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust_n,
        };
        let (Some(sp), Some((tc, p)), Some(rx)) = (self.setpoint, self.last, self.last_pose_rx_ns)
        else {
            return level(self.mass_kg * g);
        };
        if t.saturating_sub(rx) as f64 * 1e-9 > self.vision_timeout_s {
            // Vertical acceleration in the level frame from the IMU (z down):
            // (Ry(pitch)·Rx(roll)·f)_z + g.
            let (s_roll, c_roll) = input.attitude.roll_rad.sin_cos();
            let (s_pitch, c_pitch) = input.attitude.pitch_rad.sin_cos();
            let f = input.imu.accel_m_s2;
            let a_z = -s_pitch * f.x + s_roll * c_pitch * f.y + c_roll * c_pitch * f.z + g;
            let vz = self.failsafe_vz.get_or_insert(self.velocity.z);
            *vz += (a_z - *vz / 2.0) * dt;
            let a_cmd = self.descent_gain_per_s * (self.descent_rate_m_s - *vz)
                + self.ki_z * self.integral_z;
            return level((self.mass_kg * (g - a_cmd)).clamp(0.0, 3.0 * self.mass_kg * g));
        }
        self.failsafe_vz = None;
        let age = t.saturating_sub(tc) as f64 * 1e-9;
        let p_now = p + self.velocity * age;
        let e = sp.position_m - p_now;
        let i_max = self.i_limit_z_m_s2 / self.ki_z.abs().max(1e-12);
        self.integral_z = (self.integral_z + e.z * dt).clamp(-i_max, i_max);
        let a = self.kp * e - self.kd * self.velocity
            + Vector3::new(0.0, 0.0, self.ki_z * self.integral_z);
        let (s, c) = self.yaw.sin_cos();
        // World → yaw-free body frame.
        let ax = c * a.x + s * a.y;
        let ay = -s * a.x + c * a.y;
        let lim = 0.35;
        AttitudeCommand {
            t_ns: t,
            roll_rad: (ay / g).clamp(-lim, lim),
            pitch_rad: (-ax / g).clamp(-lim, lim),
            yaw_rate_rad_s: (self.k_yaw * wrap_angle(sp.yaw_rad - self.yaw)).clamp(-1.0, 1.0),
            thrust_n: (self.mass_kg * (g - a.z)).clamp(0.0, 3.0 * self.mass_kg * g),
        }
    }

    fn estimate(&self) -> Option<NavEstimate> {
        let (tc, p) = self.last?;
        let t = self.last_step_ns.unwrap_or(tc);
        let age = (t.saturating_sub(tc) as f64 * 1e-9).min(self.vision_timeout_s);
        Some(NavEstimate {
            t_ns: t,
            position_m: p + self.velocity * age,
            velocity_m_s: self.velocity,
            yaw_rad: self.yaw,
        })
    }
}

/// The built-in controller a scenario's `[controller]` section names (used by
/// `kestrel sim`; `kestrel demo` plugs in the real flight controllers).
pub fn builtin_controller(s: &Scenario) -> Box<dyn FlightController> {
    match s.controller.kind {
        ControllerKind::Pd => Box::new(LinkPdController::new(s.vehicle.mass_kg)),
        ControllerKind::Scripted => Box::new(ScriptedController::from_scenario(s)),
    }
}

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Pose history for sampling the exposure window: `(t_ns, pose)` (times exact in `f64`
/// below 2⁵³ ns ≈ 104 days), the latest 512.
struct History {
    samples: VecDeque<(f64, Isometry3<f64>)>,
}

impl History {
    fn push(&mut self, t_ns: TimeNs, p: Isometry3<f64>) {
        self.samples.push_back((t_ns as f64, p));
        while self.samples.len() > 512 {
            self.samples.pop_front();
        }
    }
    /// Interpolated pose at `t_ns` (clamped to the stored span).
    fn at(&mut self, t_ns: TimeNs) -> Option<Isometry3<f64>> {
        interpolate_pose(self.samples.make_contiguous(), t_ns as f64)
    }
}

/// Largest image motion of any marker centre between the first and the last pose of an
/// exposure over all cameras, pixels (pinhole, distortion ignored: it changes this by a
/// few percent at most).
pub fn blur_px(rig: &Rig, body: &Body, ref_from_body_over_exposure: &[Isometry3<f64>]) -> f64 {
    let (Some(a), Some(b)) = (
        ref_from_body_over_exposure.first(),
        ref_from_body_over_exposure.last(),
    ) else {
        return 0.0;
    };
    let mut worst: f64 = 0.0;
    for cam in &rig.cameras {
        let k = &cam.intrinsics;
        let project = |p: &Isometry3<f64>, m: &nalgebra::Vector3<f64>| {
            let pc = cam.cam_from_ref * (p * nalgebra::Point3::from(*m));
            (pc.z > 1e-6).then(|| nalgebra::Vector2::new(k.fx * pc.x / pc.z, k.fy * pc.y / pc.z))
        };
        for m in &body.markers {
            if let (Some(u0), Some(u1)) = (
                project(a, &m.position_in_body_m),
                project(b, &m.position_in_body_m),
            ) {
                worst = worst.max((u1 - u0).norm());
            }
        }
    }
    worst
}

/// Runs a scenario with a flight controller and a vision pipeline and collects the
/// recording in memory ([`run_into`] with a [`Recording`] as the sink); `progress` is
/// called with the simulated time in seconds about once per simulated second.
///
/// In positioning-table mode the controller is not used.
pub fn run_with_vision(
    scenario: &Scenario,
    controller: &mut dyn FlightController,
    vision: &mut dyn Vision,
    progress: &mut dyn FnMut(f64),
) -> Result<Recording, SimError> {
    scenario.validate()?;
    let mut rec = Recording::new(meta_of(scenario));
    run_into(scenario, controller, vision, &mut rec, progress)?;
    Ok(rec)
}

/// `meta.json` of a run of `s` (its summary still empty).
fn meta_of(s: &Scenario) -> Meta {
    let rig = s.rig();
    Meta {
        format: FORMAT.to_string(),
        scenario: s.name.clone(),
        seed: s.seed,
        duration_s: s.duration_s,
        fps: s.rig.fps,
        table: s.is_table(),
        cameras: rig
            .cameras
            .iter()
            .map(|c| CameraMeta {
                name: c.name.clone(),
                width: c.intrinsics.width,
                height: c.intrinsics.height,
                fx_fy_cx_cy: [
                    c.intrinsics.fx,
                    c.intrinsics.fy,
                    c.intrinsics.cx,
                    c.intrinsics.cy,
                ],
                cam_from_ref: PoseJson::from_iso(&c.cam_from_ref),
            })
            .collect(),
        markers: s.body().markers.iter().map(|m| m.name.clone()).collect(),
        true_ref_from_world: PoseJson::from_iso(&s.true_ref_from_world()),
        summary: Summary::default(),
    }
}

/// Runs a scenario with a flight controller and a vision pipeline, handing every record
/// to `sink` as it is produced (a [`crate::recording::RecordingWriter`] writes the folder
/// as the run goes); returns the run's `meta.json` with its summary. `progress` is
/// called with the simulated time in seconds about once per simulated second.
///
/// In positioning-table mode the controller is not used.
pub fn run_into(
    scenario: &Scenario,
    controller: &mut dyn FlightController,
    vision: &mut dyn Vision,
    sink: &mut dyn RunSink,
    progress: &mut dyn FnMut(f64),
) -> Result<Meta, SimError> {
    scenario.validate()?;
    let s = scenario;
    let seed = s.seed;
    let rig = s.rig();
    let body = s.body();
    let true_ref_from_world = s.true_ref_from_world();
    let mut world_frame = WorldFrame::new(FrameOfReference::World, rig.ref_from_world);

    let n_ticks = (s.duration_s * 1e3).round() as u64;
    let dt = TICK_NS as f64 * 1e-9;
    let frame_ns = (1e9 / s.rig.fps).round() as TimeNs;
    let exposure_ns = (s.camera.exposure_ms * 1e6).round() as TimeNs;
    let half_exp = exposure_ns / 2;
    let exposure_offsets_s = s.camera.sub_exposure_offsets_s();
    // Camera k captures k·skew after camera 0 (checked by `validate`: the last within
    // half a frame interval); the set is complete when the last has.
    let skew_ns = s.capture_skew_ns();
    let last_skew_ns = skew_ns * rig.cameras.len().saturating_sub(1) as u64;

    let table = s.table.map(|t| (t, table_waypoints(&t)));
    let start_state = VehicleState::at_rest(s.vehicle.hover_rotor_rad_s());
    let mut vehicle = Vehicle::new(s.vehicle, start_state);
    let mut imu = Imu::new(s.imu, Rng::derive(seed, streams::IMU));
    let mut lowlevel = LowLevel::new(s.lowlevel, s.vehicle, Rng::derive(seed, streams::LOWLEVEL));
    let mut cam_delay_rng = Rng::derive(seed, streams::CAMERA_DELAY);
    let mut proc_rng = Rng::derive(seed, streams::PROCESSING);
    let mut gust_rng = Rng::derive(seed, streams::GUST);
    // The link carries the MAVLink 2 bytes a real ground station sends.
    let mut link_encoder = crate::mavlink_link::LinkEncoder::default();
    let mut link: DelayLine<Vec<u8>> = DelayLine::new(
        s.delays.link,
        s.delays.link_loss,
        Rng::derive(seed, streams::LINK),
    );
    let n_cams = rig.cameras.len();
    let mut last_cam_delivery = vec![0 as TimeNs; n_cams];
    let mut last_sent: TimeNs = 0;

    let mut meta = meta_of(s);
    sink.begin(&meta)?;
    let camera_names: Vec<String> = rig.cameras.iter().map(|c| c.name.clone()).collect();
    let lines = PoseLineBuilder::new(&camera_names, &meta.markers, FrameOfReference::Camera);
    let camera_frame = WorldFrame::new(FrameOfReference::Camera, None);
    let no_misses: Vec<Option<String>> = vec![None; rig.cameras.len()];
    let every = s.recording.every_ticks as u64;
    let mut summary = Summary::default();
    let mut history = History {
        samples: VecDeque::new(),
    };
    let table_pose = |t_ns: TimeNs| -> Isometry3<f64> {
        match &table {
            Some((_, wps)) => {
                let (p, yaw) = table_pose_at(wps, t_ns as f64 * 1e-9);
                Isometry3::from_parts(
                    Translation3::from(p),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                )
            }
            None => Isometry3::identity(),
        }
    };
    let pose_of = |v: &Vehicle| {
        Isometry3::from_parts(Translation3::from(v.state.position_m), v.state.attitude)
    };
    history.push(
        0,
        if table.is_some() {
            table_pose(0)
        } else {
            pose_of(&vehicle)
        },
    );

    let mut gust = Vector3::zeros();
    let gust_a = (-dt / s.wind.gust_tau_s).exp();
    let gust_q = (1.0 - gust_a * gust_a).sqrt();
    let gust_std = Vector3::new(
        s.wind.gust_std_n,
        s.wind.gust_std_n,
        s.wind.gust_std_n * s.wind.gust_vertical_ratio,
    );
    if s.wind.gust_std_n > 0.0 {
        gust = Vector3::new(gust_rng.normal(), gust_rng.normal(), gust_rng.normal())
            .component_mul(&gust_std);
    }
    let wind = Vector3::from(s.wind.mean_m_s);

    let mut next_capture_ns: TimeNs = frame_ns;
    let mut frame_seq: u64 = 0;
    let mut next_progress = 1.0;
    let mut ground = FailsafeSetpoints::default();
    let mut contact = Contact::default();
    let mut end = RunEnd::Completed;
    let mut ticks_run = n_ticks;

    for k in 0..n_ticks {
        let t_ns = k * TICK_NS;
        let t_s = t_ns as f64 * 1e-9;
        if t_s >= next_progress {
            progress(t_s);
            next_progress += 1.0;
        }
        if table.is_none() {
            // 1. Link messages that have arrived.
            while let Some((_, bytes)) = link.receive(t_ns) {
                if let Some(msg) = crate::mavlink_link::decode(&bytes) {
                    controller.on_link(t_ns, &msg);
                }
            }
            // 2. Sensors, black box, controller.
            let ext = s.push_force_at(t_s) + gust;
            let mut inputs = StepInputs {
                rotor_cmd_rad_s: [0.0; 4],
                external_force_world_n: ext,
                wind_world_m_s: wind,
                speed_factor: s.vehicle.battery.speed_factor(t_s),
            };
            let f_body = vehicle.specific_force_body(&inputs);
            let sample = imu.sample(t_ns, &vehicle.state.rate_rad_s, &f_body, dt);
            let att = lowlevel.update_estimate(&sample);
            let input = OnboardInput {
                imu: sample,
                attitude: att,
            };
            let cmd = controller.step(&input);
            inputs.rotor_cmd_rad_s = lowlevel.control(&cmd, &att, &sample, dt);
            if k % every == 0 {
                let st = &vehicle.state;
                sink.record(RunRecord::State(StateRecord {
                    t_ns,
                    position_m: v3(&st.position_m),
                    velocity_m_s: v3(&st.velocity_m_s),
                    quaternion_wxyz: quat(&st.attitude),
                    yaw_pitch_roll_rad: yaw_pitch_roll(st.attitude.to_rotation_matrix().matrix()),
                    rate_rad_s: v3(&st.rate_rad_s),
                    rotor_rad_s: st.rotor_rad_s,
                    battery_v: s.vehicle.battery.voltage_v(t_s),
                    external_force_n: v3(&ext),
                    estimate_bias_rad: lowlevel.bias_rad(),
                }))?;
                sink.record(RunRecord::Imu(ImuRecord {
                    t_ns,
                    seq: sample.seq,
                    gyro_rad_s: v3(&sample.gyro_rad_s),
                    accel_m_s2: v3(&sample.accel_m_s2),
                    attitude_rad: [att.roll_rad, att.pitch_rad, att.yaw_rad],
                }))?;
                sink.record(RunRecord::Command(CommandRecord {
                    t_ns,
                    roll_rad: cmd.roll_rad,
                    pitch_rad: cmd.pitch_rad,
                    yaw_rate_rad_s: cmd.yaw_rate_rad_s,
                    thrust_n: cmd.thrust_n,
                }))?;
                if let Some(e) = controller.estimate() {
                    sink.record(RunRecord::Estimate(EstimateRecord {
                        t_ns,
                        position_m: v3(&e.position_m),
                        velocity_m_s: v3(&e.velocity_m_s),
                        yaw_rad: e.yaw_rad,
                    }))?;
                }
            }
            // 3. Integrate.
            vehicle.step(dt, &inputs);
            if !vehicle.is_finite() {
                return Err(SimError::Diverged {
                    t_s,
                    message: "vehicle state".to_string(),
                });
            }
            if s.wind.gust_std_n > 0.0 {
                let n = Vector3::new(gust_rng.normal(), gust_rng.normal(), gust_rng.normal());
                gust = gust * gust_a + n.component_mul(&gust_std) * gust_q;
            }
            history.push(t_ns + TICK_NS, pose_of(&vehicle));
            if let Some(e) = contact.check(&mut vehicle, s, t_ns + TICK_NS, ground.land_from_s()) {
                end = e;
                ticks_run = k + 1;
                break;
            }
        } else {
            let p = table_pose(t_ns);
            if k % every == 0 {
                let (p1, p0) = (table_pose(t_ns + TICK_NS), p);
                let vel = (p1.translation.vector - p0.translation.vector) / dt;
                sink.record(RunRecord::State(StateRecord {
                    t_ns,
                    position_m: v3(&p.translation.vector),
                    velocity_m_s: v3(&vel),
                    quaternion_wxyz: quat(&p.rotation),
                    yaw_pitch_roll_rad: yaw_pitch_roll(p.rotation.to_rotation_matrix().matrix()),
                    rate_rad_s: [0.0; 3],
                    rotor_rad_s: [0.0; 4],
                    battery_v: 0.0,
                    external_force_n: [0.0; 3],
                    estimate_bias_rad: [0.0; 2],
                }))?;
            }
            history.push(t_ns + TICK_NS, table_pose(t_ns + TICK_NS));
        }

        // 4. Cameras: a frame set whose exposure has ended by t + 1 ms.
        let now_ns = t_ns + TICK_NS;
        while next_capture_ns + last_skew_ns + half_exp <= now_ns
            && next_capture_ns < n_ticks * TICK_NS
        {
            let tc = next_capture_ns;
            let mut exposure_at = |tc: TimeNs| {
                let poses: Vec<Isometry3<f64>> = exposure_offsets_s
                    .iter()
                    .filter_map(|off| {
                        let t = (tc as f64 + off * 1e9).max(0.0).round() as TimeNs;
                        history.at(t).map(|wb| true_ref_from_world * wb)
                    })
                    .collect();
                if poses.len() > 1 && blur_px(&rig, &body, &poses) < s.camera.blur_min_px {
                    vec![poses[poses.len() / 2]]
                } else {
                    poses
                }
            };
            let captured: Vec<TimeNs> = (0..rig.cameras.len() as u64)
                .map(|k| tc + k * skew_ns)
                .collect();
            let out = if skew_ns == 0 {
                let poses = exposure_at(tc);
                vision.capture(tc, frame_seq, &poses)?
            } else {
                let poses: Vec<Vec<Isometry3<f64>>> =
                    captured.iter().map(|&t| exposure_at(t)).collect();
                let per_camera: Vec<CameraExposure<'_>> = captured
                    .iter()
                    .zip(&poses)
                    .map(|(&t_ns, p)| CameraExposure {
                        t_ns,
                        ref_from_body_over_exposure: p,
                    })
                    .collect();
                vision.capture_skewed(frame_seq, &per_camera)?
            };
            summary.frames_rendered += out.frames_rendered as u64;
            summary.frame_sets += 1;
            let mut delivered = tc;
            for (c, last) in last_cam_delivery.iter_mut().enumerate() {
                // Each camera's frame travels from its own capture.
                let d = (captured[c] + s.delays.camera.sample_ns(&mut cam_delay_rng)).max(*last);
                *last = d;
                delivered = delivered.max(d);
                if let Some(slot) = vision.frames_mut().and_then(|set| set.slots.get_mut(c)) {
                    slot.t_available_ns = Some(d);
                }
                if let Some(seen) = out.station.detections.get(c) {
                    let blobs = match seen {
                        Ok(det) => det.blobs.iter().map(BlobRecord::from).collect(),
                        Err(_) => Vec::new(),
                    };
                    sink.record(RunRecord::Detection(DetectionRecord {
                        t_ns: captured[c],
                        camera: c,
                        seq: frame_seq,
                        t_delivered_ns: d,
                        blobs,
                    }))?;
                }
            }
            let sent = (delivered + s.delays.processing.sample_ns(&mut proc_rng)).max(last_sent);
            last_sent = sent;
            let true_wb = history.at(tc).unwrap_or_else(Isometry3::identity);
            let world_from_body = match &out.station.pose {
                Ok(bp) => {
                    summary.poses_valid += 1;
                    Some(world_frame.convert(&bp.ref_from_body))
                }
                Err(_) => None,
            };
            if let Some(set) = vision.frames_mut() {
                let ctx = SetContext {
                    missing: &no_misses,
                    missing_kind: &no_misses,
                    latency_ns: None,
                    decode_ns: None,
                    world: &camera_frame,
                };
                sink.frame_set(set, &out.station, &ctx)?;
            }
            let line = lines.line(&out.station, &[], &camera_frame);
            sink.record(RunRecord::Pose(Box::new(line)))?;
            sink.record(RunRecord::Truth(Box::new(truth_line(
                frame_seq as usize,
                tc,
                &(true_ref_from_world * true_wb),
                &camera_names,
                &meta.markers,
                &out.truth,
            ))))?;
            if table.is_none() {
                let setpoint = ground.setpoint_at(s, sent as f64 * 1e-9);
                let msg = LinkMessage {
                    t_capture_ns: tc,
                    t_sent_ns: sent,
                    world_from_body,
                    setpoint,
                };
                let arrival = link.send(sent, link_encoder.encode(&msg));
                summary.link_sent += 1;
                if arrival.is_none() {
                    summary.link_lost += 1;
                }
                sink.record(RunRecord::Link(LinkRecord {
                    t_capture_ns: tc,
                    t_sent_ns: sent,
                    t_arrival_ns: arrival,
                    world_from_body: world_from_body.as_ref().map(PoseJson::from_iso),
                    setpoint_m: v3(&setpoint.position_m),
                    setpoint_yaw_rad: setpoint.yaw_rad,
                }))?;
            }
            frame_seq += 1;
            next_capture_ns += frame_ns;
        }
    }
    summary.sim_seconds = ticks_run as f64 * dt;
    summary.end = end;
    meta.summary = summary;
    sink.finish(&meta)?;
    Ok(meta)
}

/// Distance below the floor the low-battery landing setpoint descends to, metres: the
/// setpoint keeps moving down at the landing speed until the vehicle touches down,
/// instead of slowing it as it nears the floor.
const LAND_SETPOINT_BELOW_FLOOR_M: f64 = 0.3;

/// How long the vehicle must rest on the floor after a gentle touch-down before the run
/// ends as landed, seconds (a bounce or a touch-and-go lifts off within it).
pub const LANDED_REST_S: f64 = 1.0;

/// The ground station's side of the failsafe: it reads the battery voltage (telemetry)
/// and, once it has fallen to `[failsafe] battery_land_v`, sends a landing setpoint
/// instead of the schedule's.
#[derive(Debug, Clone, Copy, Default)]
struct FailsafeSetpoints {
    /// When the landing began (s) and the setpoint then.
    land_from: Option<(f64, Setpoint)>,
}

impl FailsafeSetpoints {
    /// When the low-battery landing began, s.
    fn land_from_s(&self) -> Option<f64> {
        self.land_from.map(|(t, _)| t)
    }

    /// The setpoint sent at `t_s`: the schedule's, or after the low-battery failsafe the
    /// landing setpoint — the schedule's position and heading when it engaged, descending
    /// at the landing speed to [`LAND_SETPOINT_BELOW_FLOOR_M`] below the floor.
    fn setpoint_at(&mut self, s: &Scenario, t_s: f64) -> Setpoint {
        let f = &s.failsafe;
        if self.land_from.is_none()
            && f.battery_land_v > 0.0
            && s.vehicle.battery.voltage_v(t_s) <= f.battery_land_v
        {
            self.land_from = Some((t_s, s.setpoint_at(t_s)));
        }
        match self.land_from {
            None => s.setpoint_at(t_s),
            Some((t0, sp0)) => {
                let bottom = s.flight_volume.floor_m + LAND_SETPOINT_BELOW_FLOOR_M;
                let z = (sp0.position_m.z + f.land_speed_m_s * (t_s - t0)).min(bottom);
                Setpoint {
                    position_m: Vector3::new(sp0.position_m.x, sp0.position_m.y, z),
                    yaw_rad: sp0.yaw_rad,
                }
            }
        }
    }
}

/// Floor contact and the flight volume, checked after every integration step.
#[derive(Debug, Clone, Copy, Default)]
struct Contact {
    /// Touch-down time (s) while the vehicle rests on the floor.
    touchdown_s: Option<f64>,
    /// The hardest touch-down so far (a bounce or an earlier touch counts), m/s.
    hardest_m_s: f64,
}

impl Contact {
    /// Applies the floor to `vehicle` at `t_ns` and returns how the run ends, if it does:
    /// crashed (touch-down faster than the crash speed), landed (rested on the floor for
    /// [`LANDED_REST_S`] after a gentle touch-down) or left the flight volume.
    fn check(
        &mut self,
        vehicle: &mut Vehicle,
        s: &Scenario,
        t_ns: TimeNs,
        battery_land_s: Option<f64>,
    ) -> Option<RunEnd> {
        let t_s = t_ns as f64 * 1e-9;
        let fv = &s.flight_volume;
        match vehicle.rest_on_floor(fv.floor_m) {
            Some(impact) => match self.touchdown_s {
                None => {
                    let speed = impact.norm();
                    if speed > fv.crash_speed_m_s {
                        return Some(RunEnd::Crashed {
                            t_s,
                            impact_m_s: speed,
                        });
                    }
                    self.touchdown_s = Some(t_s);
                    self.hardest_m_s = self.hardest_m_s.max(speed);
                }
                Some(t0) if t_s - t0 >= LANDED_REST_S - 1e-9 => {
                    return Some(RunEnd::Landed {
                        t_s: t0,
                        touchdown_m_s: self.hardest_m_s,
                        battery_land_s,
                    });
                }
                Some(_) => {}
            },
            None => self.touchdown_s = None,
        }
        let p = vehicle.state.position_m;
        (!fv.contains(&p)).then_some(RunEnd::LeftFlightVolume {
            t_s,
            position_m: [p.x, p.y, p.z],
        })
    }
}

/// Runs a scenario with a flight controller and the default vision pipeline.
pub fn run(
    scenario: &Scenario,
    controller: &mut dyn FlightController,
    progress: &mut dyn FnMut(f64),
) -> Result<Recording, SimError> {
    let mut vision = default_vision(scenario)?;
    run_with_vision(scenario, controller, vision.as_mut(), progress)
}

/// [`run`], the run also streamed into `also` as it goes (an MCAP recording: `kestrel
/// demo --record`).
pub fn run_also_into(
    scenario: &Scenario,
    controller: &mut dyn FlightController,
    also: &mut dyn RunSink,
    progress: &mut dyn FnMut(f64),
) -> Result<Recording, SimError> {
    scenario.validate()?;
    let mut vision = default_vision(scenario)?;
    let mut rec = Recording::new(meta_of(scenario));
    run_into(
        scenario,
        controller,
        vision.as_mut(),
        &mut Tee(vec![&mut rec, also]),
        progress,
    )?;
    Ok(rec)
}

/// The default vision pipeline for a scenario: the marker renderer for every camera and
/// the real tracker ([`RenderTrackVision`]).
pub fn default_vision(scenario: &Scenario) -> Result<Box<dyn Vision>, SimError> {
    Ok(Box::new(render_track_vision(scenario)?))
}

/// The vision [`default_vision`] boxes: the scenario's cameras rendered (side by side)
/// and tracked on the rig and body the tracker is configured with.
pub fn render_track_vision(scenario: &Scenario) -> Result<RenderTrackVision, SimError> {
    let tracked = scenario.tracker_config()?;
    RenderTrackVision::with_configs(
        &scenario.rig(),
        &tracked.rig,
        &tracked.body,
        &RenderTrackVision::render_configs(scenario),
        Rng::derive(scenario.seed, streams::RENDER),
    )
}
