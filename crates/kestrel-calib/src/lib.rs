//! Chessboard calibration for Kestrel rigs: corner detection with sub-pixel refinement
//! ([`corners`]), intrinsic calibration by Zhang's closed form and Levenberg–Marquardt,
//! stereo / N-camera extrinsics ([`calibrate`]), and the text formats users already have:
//! OpenCV FileStorage YAML and ROS `camera_info` YAML ([`formats`]), and a quality report
//! (coverage, warnings, advice: [`quality`]).
//!
//! No I/O: images arrive as [`kestrel_types::ImageView`] or [`GrayImage`], files as text.
//! Conventions follow `shared/design.md`: pixels `(u, v)` with `(0, 0)` the centre of the
//! top-left pixel, distortion `[k1, k2, p1, p2, k3]`, extrinsics `cam_from_ref`.

pub mod calibrate;
pub mod corners;
pub mod formats;
pub mod quality;

pub use calibrate::{
    CameraCalibration, LmParams, RejectedObservation, RigCalibration, calibrate_camera,
    calibrate_rig, homography, planar_pose, reproject, zhang_intrinsics,
};
pub use corners::{
    BoardSize, DetectParams, GrayImage, SubPixParams, corner_subpix, find_chessboard, grid_subpix,
};
pub use formats::{
    CameraYaml, parse_opencv_yaml, parse_ros_camera_info, write_opencv_yaml, write_ros_camera_info,
};
pub use quality::{Coverage, Quality, assess};

/// Everything that can go wrong in `kestrel-calib`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibError {
    /// The image buffer does not match its stated size or format.
    #[error("bad image: {0}")]
    BadImage(String),
    /// The board description is not usable.
    #[error("bad board size {0}")]
    BadBoard(String),
    /// The chessboard was not found in a view.
    #[error("chessboard not found: {reason}")]
    BoardNotFound {
        /// Why the detector gave up.
        reason: String,
    },
    /// Too few points for an estimate.
    #[error("{what}: {got} points, need at least {need}")]
    TooFewPoints {
        /// What was being estimated.
        what: &'static str,
        /// Points given.
        got: usize,
        /// Points needed.
        need: usize,
    },
    /// Too few usable views.
    #[error("{got} usable views, need at least {need}")]
    TooFewViews {
        /// Views given.
        got: usize,
        /// Views needed.
        need: usize,
    },
    /// The data do not determine the estimate (e.g. all views parallel).
    #[error("degenerate configuration in {0}")]
    Degenerate(&'static str),
    /// Inconsistent or invalid input data.
    #[error("bad input: {0}")]
    BadInput(String),
    /// A geometry operation failed (e.g. undistortion did not converge).
    #[error("geometry: {0}")]
    Geometry(String),
    /// A text file could not be parsed.
    #[error("{format}: line {line}: {msg}")]
    Parse {
        /// Which format (`OpenCV YAML`, `ROS camera_info`).
        format: &'static str,
        /// 1-based line number (0 when not tied to a line).
        line: usize,
        /// What was expected.
        msg: String,
    },
}
