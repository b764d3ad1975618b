//! On-board estimators and position/heading controllers (paper §V and beyond).
//!
//! Three flight controllers implement [`kestrel_types::FlightController`]:
//!
//! * [`VisionOnlyController`] — the paper's §V-A: independent PID x/y/z and PI yaw, the
//!   differential terms from filtered finite differences of the (delayed) vision positions,
//!   the non-linear integral, small-angle inversion.
//! * [`ComplementaryController`] — the paper's §V-B: a 1 kHz complementary filter fusing
//!   IMU accelerations (rotated by `R_0̄B` from the IMU's roll/pitch) with vision position
//!   and velocity; control in the yaw-free frame 0̄.
//! * [`EkfController`] — beyond the paper: a delayed-fusion EKF ([`DelayedEkf`]) on
//!   position, velocity, yaw offset and a level-frame acceleration bias, fusing every vision
//!   pose at its capture time, with χ² gating, and a vision-delay estimator.
//!
//! All run in one [`ControlShell`] (setpoint, time step, the [`Failsafe`] logic and the
//! [`PositionController`]: PID/PI + inversion) and supply only their estimator.
//! [`metrics`] holds the pure flight-metric functions the demo reports. The crate holds no
//! plant model: its closed-loop tests fly the controllers on `kestrel-sim`'s.
//!
//! Frames: world x forward, y right, z down; the yaw-free frame 0̄ is the world frame
//! turned by the vehicle's heading. No I/O, no wall clock: time comes with the data.

pub mod complementary;
pub mod controller;
pub mod delay;
pub mod ekf;
pub mod failsafe;
pub mod inversion;
pub mod math;
pub mod metrics;
pub mod pid;
pub mod vision_only;

pub use complementary::{ComplementaryConfig, ComplementaryController};
pub use controller::{ControlShell, ControlState, Gains, PositionController, TickEstimate};
pub use delay::DelayEstimator;
pub use ekf::{DelayedEkf, EkfConfig, EkfController, EkfControllerConfig, Fusion, TimeSource};
pub use failsafe::{Failsafe, FailsafeConfig, FlightMode};
pub use inversion::VehicleParams;
pub use pid::{PidAxis, PidGains};
pub use vision_only::{VisionOnlyConfig, VisionOnlyController};

/// Errors of this crate: configuration values that cannot work.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ControlError {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// What was expected.
        reason: String,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn require_positive(field: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidConfig {
            field,
            reason: format!("expected a finite value > 0, got {value}"),
        })
    }
}

/// Checks that `value` is finite and ≥ 0.
pub(crate) fn require_non_negative(field: &'static str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::InvalidConfig {
            field,
            reason: format!("expected a finite value >= 0, got {value}"),
        })
    }
}
