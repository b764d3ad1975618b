//! MAVLink 2 to PX4 and ArduPilot: the vision pose they fuse, heartbeats, time sync and
//! the vehicle's status read back, as a sink of the pipeline ([`MavlinkSink`]).
//!
//! The framing is written here ([`wire`]: CRC-16/MCRF4XX with each message's
//! `CRC_EXTRA`, payload truncation, a resynchronising parser) for the twelve messages
//! Kestrel needs ([`messages`]); pymavlink checks it from outside in the tests. The
//! `mavlink` crate (0.21, minimal features) costs about 28 s of CPU and 580 MB of memory
//! to build for the same: a short module was cheaper.
//!
//! # What goes out
//!
//! Per frame set with a capture time:
//! - `ODOMETRY` (#331): `frame_id = MAV_FRAME_LOCAL_FRD` (20), `child_frame_id =
//!   MAV_FRAME_BODY_FRD` (12) (ArduPilot drops other frames), `estimator_type =
//!   MAV_ESTIMATOR_TYPE_VISION` (2) (PX4's EKF2 reads vision, not MOCAP), `time_usec` the
//!   capture time ([`TimeBase`]), position and quaternion (w, x, y, z) of
//!   `world_from_body` (world x forward, y right, z down; the quaternion rotates body
//!   vectors into the world: a yaw ψ is `(cos ψ/2, 0, 0, sin ψ/2)`); linear velocity in the
//!   body frame (the child frame) and body angular rates from the previous pose when it is
//!   at most [`MavlinkConfig::max_velocity_gap_ns`] old, else NaN with NaN in element 0 of
//!   `velocity_covariance`; `quality` from the residual
//!   ([`quality_from_residual`]); `reset_counter` = world resets mod 256.
//! - or, with [`PoseMessages::VisionPositionEstimate`], `VISION_POSITION_ESTIMATE` (#102:
//!   position, roll/pitch/yaw ZYX, the same covariance) and `VISION_SPEED_ESTIMATE` (#103:
//!   world-frame velocity, 3×3 covariance) when a velocity is known.
//! - Tracking lost (no pose): with `ODOMETRY`, one message with `quality = −1`, NaN
//!   position, quaternion, velocities and NaN in element 0 of both covariances (the
//!   MAVLink "unknown" marker). PX4 rejects it (quality below `EKF2_EV_QMIN` ≥ 0; NaN
//!   position is not fused) and ArduPilot too (below `VISO_QUAL_MIN`, 0 by default):
//!   the vehicle learns at vision rate that vision failed instead of waiting for its
//!   timeout. Never set those minimums below 0. `VISION_POSITION_ESTIMATE` has no quality
//!   field: nothing is sent while lost.
//! - `HEARTBEAT` every [`MavlinkConfig::heartbeat_period_ns`] (1 s) of capture time:
//!   `MAV_TYPE_ONBOARD_CONTROLLER` (18), `MAV_AUTOPILOT_INVALID` (8) — a companion
//!   component, not a GCS (a GCS heartbeat makes PX4 treat us as its ground station for
//!   data-link loss) — `system_status = MAV_STATE_ACTIVE`. Default ids: system 1 (the
//!   vehicle's, as a companion computer on the vehicle uses), component
//!   `MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY` (197).
//! - `TIMESYNC` (#111): the vehicle's requests are answered at once; our own go out every
//!   [`MavlinkConfig::timesync_period_ns`] and give [`MavlinkSink::timesync`] (see
//!   [`timesync`]).
//!
//! # Covariance model
//!
//! From the rigid fit of `n` markers with RMS 3-D residual `r`: the per-coordinate marker
//! noise is `σ_m = r · √(n / (3n − 6))` (3n coordinates, 6 pose parameters fitted);
//! position σ = `σ_m / √n` (the centroid of n markers); attitude σ = `σ_m / (L · √n)` with
//! `L` the RMS distance of the used markers from their centroid in the body (at least
//! [`CovarianceModel::min_lever_m`]). Floors ([`CovarianceModel`]: 2 mm, 0.01 rad) keep
//! a perfect fit from claiming zero noise. The diagonal is at indices 0, 6, 11 (x, y, z,
//! σ²) and 15, 18, 20 (roll, pitch, yaw); everything else is 0. Velocity: σ_v =
//! √(σ_p,k² + σ_p,k−1²) / Δt, likewise for the rates. The model ignores the body
//! origin's offset from the marker centroid and correlations between axes.
//!
//! # Reading back
//!
//! Before each set the sink reads the link: `HEARTBEAT` of the vehicle (armed, mode),
//! `ATTITUDE`, `LOCAL_POSITION_NED`, `HIGHRES_IMU`, `STATUSTEXT` into a
//! [`VehicleStatus`]; bad CRCs and garbage are counted ([`LinkStats::received`]).

//! # Wiring (what the CLI does)
//!
//! ```ignore
//! use kestrel_mavlink::{LinkUrl, MavlinkConfig, MavlinkSink, PoseMessages};
//! use kestrel_pipeline::Sink;
//! # fn main() -> Result<(), kestrel_mavlink::MavlinkError> {
//! let url = LinkUrl::parse("udpout:127.0.0.1:14540")?;
//! let link = kestrel_mavlink::open(&url)?;
//! let config = MavlinkConfig {
//!     messages: PoseMessages::Odometry,
//!     ..MavlinkConfig::default()
//! };
//! // "Now" on the capture clock's timeline (live: CLOCK_MONOTONIC, as V4L2 stamps).
//! let t0 = std::time::Instant::now();
//! let mut mavlink = MavlinkSink::new(link, move || t0.elapsed().as_nanos() as u64, config);
//! let sinks: Vec<&mut dyn Sink> = vec![&mut mavlink];
//! // kestrel_pipeline::run(&mut source, &mut station, &mut sinks, …)?;
//! # drop(sinks);
//! eprintln!("{:?} {:?} {}", mavlink.stats(), mavlink.timesync(), mavlink.status().line());
//! # Ok(())
//! # }
//! ```

pub mod messages;
pub mod offboard;
pub mod serial;
#[cfg(feature = "sink")]
mod sink;
pub mod status;
pub mod timesync;
pub mod transport;
pub mod wire;

pub use offboard::{Offboard, OffboardConfig, OffboardStats, Phase, Tracking};
pub use serial::SerialLink;
#[cfg(feature = "sink")]
pub use sink::{
    COVARIANCE_DIAGONAL, Clock, CovarianceModel, LinkStats, MavlinkConfig, MavlinkSink,
    PoseMessages, PoseSigma, TimeBase, VEHICLE_LOG_CAP, VehicleMessage, pose_sigma,
    quality_from_residual, record_vehicle_messages,
};
pub use status::{VehicleHeartbeat, VehicleStatus};
pub use timesync::{TimeSync, TimesyncConfig, TimesyncEstimate};
pub use transport::{Datagram, Link, LinkUrl, UdpLink, open};

/// Everything that can go wrong on the MAVLink side.
#[derive(Debug, thiserror::Error)]
pub enum MavlinkError {
    /// A `--mavlink` URL that does not parse.
    #[error("--mavlink {url:?}: {why}")]
    Url {
        /// The URL as given.
        url: String,
        /// What is wrong and what was expected.
        why: String,
    },
    /// A socket operation failed.
    #[error("MAVLink link: {what}: {message}")]
    Io {
        /// What was being done.
        what: String,
        /// The system's message.
        message: String,
    },
    /// A link kind that is not supported yet.
    #[error("{0}")]
    Unsupported(String),
}
