//! [`MavlinkSink`]: the pipeline sink that sends the vehicle its pose.

use crate::messages::{
    CommandAck, Heartbeat, MAV_AUTOPILOT_INVALID, MAV_ESTIMATOR_TYPE_VISION, MAV_FRAME_BODY_FRD,
    MAV_FRAME_LOCAL_FRD, MAV_STATE_ACTIVE, MAV_TYPE_ONBOARD_CONTROLLER, Message, Odometry,
    Timesync, VisionPositionEstimate, VisionSpeedEstimate,
};
use crate::offboard::{Offboard, Tracking, due};
use crate::status::{VehicleHeartbeat, VehicleStatus};
use crate::timesync::{TimeSync, TimesyncConfig, TimesyncEstimate};
use crate::transport::Datagram;
use crate::wire::{FrameHeader, ParseCounts, Parsed, Parser, pack_v2};
use kestrel_pipeline::{LatencyStats, PipelineError, SetContext, Sink};
use kestrel_track::{StationOutput, Triangulation};
use kestrel_types::{BodyPose, FrameSet, yaw_pitch_roll};
use nalgebra::{Isometry3, Point3, Vector3};

/// "Now" on our monotonic clock, ns: injected (the CLI passes a monotonic clock on the
/// capture clock's timeline; tests pass a scripted one). Used for `TIMESYNC` only.
pub trait Clock {
    /// Now, ns.
    fn now_ns(&mut self) -> u64;
}

/// A closure is a clock: `MavlinkSink::new(link, move || t0.elapsed().as_nanos() as u64, …)`.
impl<F: FnMut() -> u64> Clock for F {
    fn now_ns(&mut self) -> u64 {
        self()
    }
}

/// Which pose messages go out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PoseMessages {
    /// `ODOMETRY` (#331), what PX4 (`EKF2_EV_CTRL`) and ArduPilot (`VISO_TYPE`) read.
    #[default]
    Odometry,
    /// `VISION_POSITION_ESTIMATE` (#102) + `VISION_SPEED_ESTIMATE` (#103, when a velocity
    /// is known), for older firmware.
    VisionPositionEstimate,
}

/// The clock `time_usec` is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeBase {
    /// Our capture clock. What PX4 and ArduPilot expect: PX4 converts a companion's
    /// `time_usec` itself with the offset *it* estimates from our answers to its
    /// `TIMESYNC` requests (and stamps arrival time until that converged); ArduPilot
    /// corrects the sender's clock with its own jitter filter. Converting here as well
    /// would shift PX4's stamps by the offset twice.
    #[default]
    Ours,
    /// The vehicle's clock once our time sync converged (our capture time + the estimated
    /// offset), ours before: for peers that take `time_usec` as their own time.
    VehicleOnceSynced,
}

/// The covariance model (see the crate documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CovarianceModel {
    /// Smallest position σ, m (per axis).
    pub position_floor_m: f64,
    /// Smallest attitude σ, rad (per axis).
    pub attitude_floor_rad: f64,
    /// Smallest marker lever arm used for the attitude σ, m.
    pub min_lever_m: f64,
}

impl Default for CovarianceModel {
    fn default() -> Self {
        CovarianceModel {
            position_floor_m: 0.002,
            attitude_floor_rad: 0.01,
            min_lever_m: 0.02,
        }
    }
}

/// Sink settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MavlinkConfig {
    /// Our system id: the vehicle's (1), as a companion computer's.
    pub system_id: u8,
    /// Our component id: `MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY` (197).
    pub component_id: u8,
    /// `ODOMETRY` or `VISION_POSITION_ESTIMATE` (+ speed).
    pub messages: PoseMessages,
    /// The clock of `time_usec`.
    pub time_base: TimeBase,
    /// Heartbeat period on the capture clock, ns.
    pub heartbeat_period_ns: u64,
    /// Period of our `TIMESYNC` requests on the capture clock, ns.
    pub timesync_period_ns: u64,
    /// The time-sync estimator.
    pub timesync: TimesyncConfig,
    /// The covariance model.
    pub covariance: CovarianceModel,
    /// Residual at which `quality` reaches 1, m (0 gives 100).
    pub quality_worst_residual_m: f64,
    /// Longest gap between two poses that still gives a velocity, ns.
    pub max_velocity_gap_ns: u64,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        MavlinkConfig {
            system_id: 1,
            component_id: crate::messages::MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY,
            messages: PoseMessages::Odometry,
            time_base: TimeBase::Ours,
            heartbeat_period_ns: 1_000_000_000,
            timesync_period_ns: 1_000_000_000,
            timesync: TimesyncConfig::default(),
            covariance: CovarianceModel::default(),
            quality_worst_residual_m: 0.02,
            max_velocity_gap_ns: 200_000_000,
        }
    }
}

/// What the sink did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Messages handed to the link.
    pub sent: u64,
    /// Messages the link dropped (would block, no peer yet, send error).
    pub dropped: u64,
    /// Pose messages (`ODOMETRY` or `VISION_POSITION_ESTIMATE`) with a pose.
    pub poses: u64,
    /// `ODOMETRY` messages with quality −1 (tracking lost).
    pub lost: u64,
    /// Heartbeats.
    pub heartbeats: u64,
    /// Our `TIMESYNC` requests.
    pub timesync_requests: u64,
    /// The vehicle's `TIMESYNC` requests answered.
    pub timesync_answers: u64,
    /// World-frame resets (the `reset_counter`, unwrapped).
    pub resets: u64,
    /// Receive errors of the link (counted, not fatal).
    pub receive_errors: u64,
    /// What the parser found in the incoming bytes.
    pub received: ParseCounts,
    /// The vehicle's messages kept for the recording ([`MavlinkSink::with_vehicle_log`]).
    pub logged: u64,
    /// The vehicle's messages not kept because the log was full (nobody took it).
    pub log_dropped: u64,
}

/// One message the vehicle sent, with the sink's clock at its arrival (the capture
/// timeline) and who sent it.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleMessage {
    /// Arrival, on the sink's clock, ns.
    pub t_ns: u64,
    /// Sender's system id.
    pub system_id: u8,
    /// Sender's component id.
    pub component_id: u8,
    /// The message.
    pub message: Message,
}

/// Messages kept between two [`MavlinkSink::take_vehicle_log`] calls at most (about a
/// minute of a flight controller's usual telemetry streams); more are counted as dropped.
pub const VEHICLE_LOG_CAP: usize = 10_000;

/// Writes the vehicle's messages into a recording: each on `/vehicle/<name>` (e.g.
/// `/vehicle/attitude`) at its arrival time, as JSON `{t_ns, system_id, component_id,
/// …the message's fields}` (MAVLink field names; NaN as `null`).
pub fn record_vehicle_messages(
    messages: &[VehicleMessage],
    recording: &mut kestrel_pipeline::McapSink,
) -> Result<(), PipelineError> {
    #[derive(serde::Serialize)]
    struct Logged<'a> {
        t_ns: u64,
        system_id: u8,
        component_id: u8,
        #[serde(flatten)]
        fields: &'a Message,
    }
    for m in messages {
        recording.write_json(
            &format!("/vehicle/{}", m.message.name()),
            m.t_ns,
            &Logged {
                t_ns: m.t_ns,
                system_id: m.system_id,
                component_id: m.component_id,
                fields: &m.message,
            },
        )?;
    }
    Ok(())
}

/// Position and attitude standard deviations of one pose (per axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSigma {
    /// Position σ, m.
    pub position_m: f64,
    /// Attitude σ, rad.
    pub attitude_rad: f64,
}

/// The σ of a pose from its fit (see the crate documentation for the model).
pub fn pose_sigma(pose: &BodyPose, tri: &Triangulation, model: &CovarianceModel) -> PoseSigma {
    let n = pose.markers_used.len().max(1);
    let dof = (3 * n).saturating_sub(6).max(1);
    // Per-coordinate σ of one marker from the RMS 3-D residual r: n·r² over 3n − 6 dof.
    let sigma_marker = pose.residual_m * (n as f64 / dof as f64).sqrt();
    // Lever arm: RMS distance of the used markers from their centroid, in the body.
    let body_from_ref = pose.ref_from_body.inverse();
    let points: Vec<Point3<f64>> = tri
        .markers
        .iter()
        .filter(|m| pose.markers_used.contains(&m.marker))
        .map(|m| body_from_ref * m.point_in_ref_m)
        .collect();
    let lever = if points.is_empty() {
        model.min_lever_m
    } else {
        let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64;
        let ms = points
            .iter()
            .map(|p| (p.coords - c).norm_squared())
            .sum::<f64>()
            / points.len() as f64;
        ms.sqrt().max(model.min_lever_m)
    };
    let sn = (n as f64).sqrt();
    PoseSigma {
        position_m: (sigma_marker / sn).max(model.position_floor_m),
        attitude_rad: (sigma_marker / (lever * sn)).max(model.attitude_floor_rad),
    }
}

/// `quality` 1–100 from the residual: 100 at 0, falling linearly to 1 at `worst_m`.
pub fn quality_from_residual(residual_m: f64, worst_m: f64) -> i8 {
    let frac = if worst_m > 0.0 {
        (residual_m / worst_m).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let frac = if frac.is_nan() { 1.0 } else { frac };
    (100.0 - 99.0 * frac).round() as i8
}

/// Upper-triangle indices of the 6×6 diagonal (row-major).
pub const COVARIANCE_DIAGONAL: [usize; 6] = [0, 6, 11, 15, 18, 20];

fn diag21(pos: f64, att: f64) -> [f32; 21] {
    let mut c = [0f32; 21];
    for (k, &i) in COVARIANCE_DIAGONAL.iter().enumerate() {
        c[i] = if k < 3 { pos * pos } else { att * att } as f32;
    }
    c
}

struct Previous {
    t_ns: u64,
    world_from_body: Isometry3<f64>,
    sigma: PoseSigma,
    resets: u64,
}

/// The MAVLink sink: per frame set a pose message; heartbeats and our `TIMESYNC`
/// requests at their periods on the capture clock; everything the vehicle sends read
/// (and its `TIMESYNC` requests answered) before each set. The link never stops the
/// pipeline: send failures are counted as dropped, receive errors counted.
pub struct MavlinkSink<L: Datagram, C: Clock> {
    link: L,
    clock: C,
    config: MavlinkConfig,
    seq: u8,
    parser: Parser,
    rx: Vec<u8>,
    tx: Vec<u8>,
    timesync: TimeSync,
    status: VehicleStatus,
    stats: LinkStats,
    last_heartbeat_t: Option<u64>,
    last_timesync_t: Option<u64>,
    last_origin: Option<Isometry3<f64>>,
    previous: Option<Previous>,
    last_time_usec: Option<u64>,
    latency_ns: Vec<u64>,
    offboard: Option<Offboard>,
    tracking: Tracking,
    last_heartbeat_clock_ns: Option<u64>,
    acks: Vec<CommandAck>,
    vehicle_log: Option<Vec<VehicleMessage>>,
}

impl<L: Datagram, C: Clock> MavlinkSink<L, C> {
    /// A sink on `link`, with `clock` for time sync.
    pub fn new(link: L, clock: C, config: MavlinkConfig) -> Self {
        MavlinkSink {
            link,
            clock,
            config,
            seq: 0,
            parser: Parser::new(),
            rx: vec![0u8; 65536],
            tx: Vec::with_capacity(300),
            timesync: TimeSync::new(config.timesync),
            status: VehicleStatus::default(),
            stats: LinkStats::default(),
            last_heartbeat_t: None,
            last_timesync_t: None,
            last_origin: None,
            previous: None,
            last_time_usec: None,
            latency_ns: Vec::new(),
            offboard: None,
            tracking: Tracking::default(),
            last_heartbeat_clock_ns: None,
            acks: Vec::new(),
            vehicle_log: None,
        }
    }

    /// Keeps every message the vehicle sends (up to [`VEHICLE_LOG_CAP`] between takes)
    /// for the recording: take them with [`MavlinkSink::take_vehicle_log`].
    pub fn with_vehicle_log(mut self) -> Self {
        self.vehicle_log = Some(Vec::new());
        self
    }

    /// The vehicle's messages since the last take, oldest first (empty without
    /// [`MavlinkSink::with_vehicle_log`]).
    pub fn take_vehicle_log(&mut self) -> Vec<VehicleMessage> {
        self.vehicle_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Adds setpoints for the vehicle ([`Offboard`], `kestrel fly`): they go out from
    /// [`MavlinkSink::tick`] and with every frame set.
    pub fn with_offboard(mut self, offboard: Offboard) -> Self {
        self.offboard = Some(offboard);
        self
    }

    /// The setpoint state machine, when there is one.
    pub fn offboard(&self) -> Option<&Offboard> {
        self.offboard.as_ref()
    }

    /// Hold from now on (Ctrl-C; see [`Offboard::stop`]).
    pub fn stop_offboard(&mut self) {
        if let Some(o) = self.offboard.as_mut() {
            o.stop();
        }
    }

    /// The vehicle's command acknowledgements so far (the last 16).
    pub fn acks(&self) -> &[CommandAck] {
        &self.acks
    }

    /// Work that does not wait for frames, called often (every 10 ms) from a timer:
    /// reads the link, sends a heartbeat when none went out for a period on the sink's
    /// clock (the cameras may be stalled), and the setpoints that are due.
    pub fn tick(&mut self) {
        self.poll();
        let now = self.clock.now_ns();
        if due(
            &mut self.last_heartbeat_clock_ns,
            now,
            self.config.heartbeat_period_ns,
        ) {
            self.send_heartbeat();
        }
        self.run_offboard(now);
    }

    fn run_offboard(&mut self, now: u64) {
        let Some(o) = self.offboard.as_mut() else {
            return;
        };
        let msgs = o.tick(now, &self.status, &self.tracking);
        for m in &msgs {
            self.send(m);
        }
    }

    fn send_heartbeat(&mut self) {
        let hb = Heartbeat {
            mav_type: MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MAV_AUTOPILOT_INVALID,
            base_mode: 0,
            custom_mode: 0,
            system_status: MAV_STATE_ACTIVE,
            mavlink_version: 3,
        };
        self.send(&Message::Heartbeat(hb));
        self.stats.heartbeats += 1;
    }

    /// What the vehicle told us.
    pub fn status(&self) -> &VehicleStatus {
        &self.status
    }

    /// Counts.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            received: self.parser.counts(),
            ..self.stats
        }
    }

    /// The time-sync estimate (vehicle clock − ours, round trip), once a reply came.
    pub fn timesync(&self) -> Option<TimesyncEstimate> {
        self.timesync.estimate()
    }

    /// The `time_usec` of the last pose message.
    pub fn last_time_usec(&self) -> Option<u64> {
        self.last_time_usec
    }

    /// Frame set handed over → pose message sent: the pipeline's latency to the pose
    /// ([`SetContext::latency_ns`], stage clock) plus the sink's own time up to the send
    /// (reading the link included, on the injected clock); `None` when the stage clock
    /// does not measure.
    pub fn latency(&self) -> Option<LatencyStats> {
        LatencyStats::from_ns(&self.latency_ns)
    }

    /// The link (tests, the bound port).
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The link, mutable.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// The world frame was reset (a new origin): increments `reset_counter` and forgets
    /// the previous pose (no velocity across the jump). Called by the sink itself when the
    /// station's world origin changes.
    pub fn reset_world(&mut self) {
        self.stats.resets += 1;
        self.previous = None;
    }

    /// Reads everything waiting on the link: answers `TIMESYNC` requests, takes replies
    /// to ours, updates the vehicle's status.
    pub fn poll(&mut self) {
        loop {
            let n = match self.link.recv(&mut self.rx) {
                Ok(Some(n)) => n,
                Ok(None) => break,
                Err(_) => {
                    self.stats.receive_errors += 1;
                    break;
                }
            };
            let mut frames = Vec::new();
            self.parser.push_datagram(&self.rx[..n], &mut |p| {
                if let Parsed::Frame(f) = p {
                    frames.push(f);
                }
            });
            for f in frames {
                if let Some(m) = Message::decode(&f) {
                    self.handle(f.header, m);
                }
            }
        }
    }

    fn handle(&mut self, header: FrameHeader, msg: Message) {
        if let Some(log) = self.vehicle_log.as_mut() {
            if log.len() < VEHICLE_LOG_CAP {
                log.push(VehicleMessage {
                    t_ns: self.clock.now_ns(),
                    system_id: header.system_id,
                    component_id: header.component_id,
                    message: msg.clone(),
                });
                self.stats.logged += 1;
            } else {
                self.stats.log_dropped += 1;
            }
        }
        match msg {
            Message::Timesync(ts) => {
                let now = self.clock.now_ns();
                let from = (header.system_id, header.component_id);
                let us = (self.config.system_id, self.config.component_id);
                if let Some(reply) = self.timesync.on_message(&ts, from, us, now) {
                    self.stats.timesync_answers += 1;
                    self.send(&Message::Timesync(reply));
                }
            }
            Message::Heartbeat(hb) if hb.autopilot != MAV_AUTOPILOT_INVALID => {
                self.status.heartbeats += 1;
                self.status.heartbeat = Some(VehicleHeartbeat {
                    system_id: header.system_id,
                    component_id: header.component_id,
                    heartbeat: hb,
                });
            }
            Message::Attitude(a) => self.status.attitude = Some(a),
            Message::LocalPositionNed(p) => self.status.local_position = Some(p),
            Message::HighresImu(i) => self.status.imu = Some(i),
            Message::StatusText(t) => self.status.push_text(t),
            Message::CommandAck(a) => {
                if self.acks.len() == 16 {
                    self.acks.remove(0);
                }
                self.acks.push(a);
            }
            _ => {}
        }
    }

    fn send(&mut self, msg: &Message) {
        let id = msg.id();
        let Some(extra) = crate::wire::crc_extra(id) else {
            return;
        };
        self.tx.clear();
        pack_v2(
            &mut self.tx,
            FrameHeader {
                seq: self.seq,
                system_id: self.config.system_id,
                component_id: self.config.component_id,
                msg_id: id,
            },
            extra,
            &msg.payload(),
        );
        self.seq = self.seq.wrapping_add(1);
        match self.link.send(&self.tx) {
            Ok(true) => self.stats.sent += 1,
            _ => self.stats.dropped += 1,
        }
    }

    fn time_usec(&self, t_capture_ns: u64) -> u64 {
        let t = match (self.config.time_base, self.timesync.estimate()) {
            (TimeBase::VehicleOnceSynced, Some(e)) if e.converged => {
                (t_capture_ns as i128 + e.offset_ns as i128).max(0) as u64
            }
            _ => t_capture_ns,
        };
        t / 1000
    }

    fn reset_counter(&self) -> u8 {
        (self.stats.resets % 256) as u8
    }

    fn send_pose(&mut self, t_ns: u64, pose: &BodyPose, w: &Isometry3<f64>, tri: &Triangulation) {
        let sigma = pose_sigma(pose, tri, &self.config.covariance);
        let quality = quality_from_residual(pose.residual_m, self.config.quality_worst_residual_m);
        let time_usec = self.time_usec(t_ns);
        let p = w.translation.vector;
        let q = w.rotation;
        // Velocity from the previous pose: world-frame linear, body-frame angular.
        let motion = self.previous.as_ref().and_then(|prev| {
            let dt_ns = t_ns.checked_sub(prev.t_ns)?;
            if dt_ns == 0
                || dt_ns > self.config.max_velocity_gap_ns
                || prev.resets != self.stats.resets
            {
                return None;
            }
            let dt = dt_ns as f64 * 1e-9;
            let v_world = (p - prev.world_from_body.translation.vector) / dt;
            let omega_body = (prev.world_from_body.rotation.inverse() * q).scaled_axis() / dt;
            let sv = (sigma.position_m.powi(2) + prev.sigma.position_m.powi(2)).sqrt() / dt;
            let sw = (sigma.attitude_rad.powi(2) + prev.sigma.attitude_rad.powi(2)).sqrt() / dt;
            Some((v_world, omega_body, sv, sw))
        });
        match self.config.messages {
            PoseMessages::Odometry => {
                let (v, w_b, vel_cov) = match motion {
                    Some((v_world, omega, sv, sw)) => {
                        let v_body = q.inverse() * v_world;
                        (v_body, omega, diag21(sv, sw))
                    }
                    None => {
                        let mut c = [0f32; 21];
                        c[0] = f32::NAN;
                        (Vector3::repeat(f64::NAN), Vector3::repeat(f64::NAN), c)
                    }
                };
                let msg = Odometry {
                    time_usec,
                    x: p.x as f32,
                    y: p.y as f32,
                    z: p.z as f32,
                    q: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
                    vx: v.x as f32,
                    vy: v.y as f32,
                    vz: v.z as f32,
                    rollspeed: w_b.x as f32,
                    pitchspeed: w_b.y as f32,
                    yawspeed: w_b.z as f32,
                    pose_covariance: diag21(sigma.position_m, sigma.attitude_rad),
                    velocity_covariance: vel_cov,
                    frame_id: MAV_FRAME_LOCAL_FRD,
                    child_frame_id: MAV_FRAME_BODY_FRD,
                    reset_counter: self.reset_counter(),
                    estimator_type: MAV_ESTIMATOR_TYPE_VISION,
                    quality,
                };
                self.send(&Message::Odometry(Box::new(msg)));
            }
            PoseMessages::VisionPositionEstimate => {
                let r = q.to_rotation_matrix().into_inner();
                let [yaw, pitch, roll] = yaw_pitch_roll(&r);
                let msg = VisionPositionEstimate {
                    usec: time_usec,
                    x: p.x as f32,
                    y: p.y as f32,
                    z: p.z as f32,
                    roll: roll as f32,
                    pitch: pitch as f32,
                    yaw: yaw as f32,
                    covariance: diag21(sigma.position_m, sigma.attitude_rad),
                    reset_counter: self.reset_counter(),
                };
                self.send(&Message::VisionPositionEstimate(Box::new(msg)));
                if let Some((v, _, sv, _)) = motion {
                    let var = (sv * sv) as f32;
                    let mut c = [0f32; 9];
                    c[0] = var;
                    c[4] = var;
                    c[8] = var;
                    let msg = VisionSpeedEstimate {
                        usec: time_usec,
                        x: v.x as f32,
                        y: v.y as f32,
                        z: v.z as f32,
                        covariance: c,
                        reset_counter: self.reset_counter(),
                    };
                    self.send(&Message::VisionSpeedEstimate(msg));
                }
            }
        }
        self.stats.poses += 1;
        self.last_time_usec = Some(time_usec);
        self.previous = Some(Previous {
            t_ns,
            world_from_body: *w,
            sigma,
            resets: self.stats.resets,
        });
    }

    fn send_lost(&mut self, t_ns: u64) {
        if self.config.messages != PoseMessages::Odometry {
            return; // VISION_POSITION_ESTIMATE has no quality: send nothing.
        }
        let nan = f32::NAN;
        let mut cov = [0f32; 21];
        cov[0] = nan;
        let time_usec = self.time_usec(t_ns);
        let msg = Odometry {
            time_usec,
            x: nan,
            y: nan,
            z: nan,
            q: [nan; 4],
            vx: nan,
            vy: nan,
            vz: nan,
            rollspeed: nan,
            pitchspeed: nan,
            yawspeed: nan,
            pose_covariance: cov,
            velocity_covariance: cov,
            frame_id: MAV_FRAME_LOCAL_FRD,
            child_frame_id: MAV_FRAME_BODY_FRD,
            reset_counter: self.reset_counter(),
            estimator_type: MAV_ESTIMATOR_TYPE_VISION,
            quality: -1,
        };
        self.send(&Message::Odometry(Box::new(msg)));
        self.stats.lost += 1;
        self.last_time_usec = Some(time_usec);
    }

    /// One set's messages at capture time `t_ns`; `pose` with its world pose when the
    /// set has one.
    fn on_capture(
        &mut self,
        t_ns: u64,
        pose: Option<(&BodyPose, &Isometry3<f64>)>,
        tri: &Triangulation,
    ) {
        // With a timer ([`MavlinkSink::tick`]), heartbeats go on its clock instead.
        if self.offboard.is_none()
            && due(
                &mut self.last_heartbeat_t,
                t_ns,
                self.config.heartbeat_period_ns,
            )
        {
            self.send_heartbeat();
        }
        if due(
            &mut self.last_timesync_t,
            t_ns,
            self.config.timesync_period_ns,
        ) {
            let now = self.clock.now_ns();
            let req: Timesync = self.timesync.request(now);
            self.send(&Message::Timesync(req));
            self.stats.timesync_requests += 1;
        }
        match pose {
            Some((p, w)) => self.send_pose(t_ns, p, w, tri),
            None => self.send_lost(t_ns),
        }
    }
}

impl<L: Datagram, C: Clock> Sink for MavlinkSink<L, C> {
    fn on_set(
        &mut self,
        _set: &FrameSet,
        out: &StationOutput,
        ctx: &SetContext<'_>,
    ) -> Result<(), PipelineError> {
        let t_enter = self.clock.now_ns();
        self.poll();
        // A new world origin (the station's frame of reference re-latched): a reset.
        let origin = ctx.world.origin().copied();
        if let (Some(prev), Some(now)) = (self.last_origin, origin)
            && prev != now
        {
            self.reset_world();
        }
        if origin.is_some() {
            self.last_origin = origin;
        }
        let Some(t_ns) = out.t_capture_ns else {
            return Ok(()); // no frame at all: no capture time to stamp anything with
        };
        let pose = match (&out.pose, &out.world_from_body) {
            (Ok(p), Some(w)) => Some((p, w)),
            _ => None,
        };
        self.on_capture(t_ns, pose, &out.triangulation);
        if self.offboard.is_some() {
            let now = self.clock.now_ns();
            if let Some((_, w)) = pose {
                self.tracking = Tracking {
                    last_pose_ns: Some(now),
                    position_m: Some(w.translation.vector),
                    yaw_rad: yaw_pitch_roll(w.rotation.to_rotation_matrix().matrix())[0],
                };
            }
            self.run_offboard(now);
        }
        if let Some(l) = ctx.latency_ns {
            let own = self.clock.now_ns().saturating_sub(t_enter);
            self.latency_ns.push(l.saturating_add(own));
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), PipelineError> {
        self.poll();
        Ok(())
    }
}
