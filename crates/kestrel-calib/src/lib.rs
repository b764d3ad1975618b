//! Chessboard calibration for Kestrel rigs: corner detection with sub-pixel refinement
//! ([`corners`]), intrinsic calibration by Zhang's closed form and Levenberg–Marquardt,
//! stereo / N-camera extrinsics ([`calibrate`]), and the text formats users already have:
//! OpenCV FileStorage YAML and ROS `camera_info` YAML ([`formats`]), and a quality report
//! (coverage, warnings, advice: [`quality`]; its per-view CSV and coverage map:
//! [`report`]); a whole calibration session of a rig from
//! its cameras' detected views to the [`kestrel_types::Rig`] ([`session`]).
//!
//! No I/O: images arrive as [`kestrel_types::ImageView`] or [`GrayImage`], files as text.
//! Conventions follow `shared/design.md`: pixels `(u, v)` with `(0, 0)` the centre of the
//! top-left pixel, distortion `[k1, k2, p1, p2, k3]`, extrinsics `cam_from_ref`.

pub mod calibrate;
pub mod corners;
pub mod formats;
pub mod quality;
pub mod report;
pub mod session;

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
pub use report::{RgbMap, coverage_map, views_csv};
pub use session::{
    CameraResult, CameraViews, KnownIntrinsics, RejectedView, Session, SessionOptions, StereoPair,
    StereoSummary, View, calibrate_session, calibrate_views, pair_rms_px,
};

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
    /// A camera's images have different sizes.
    #[error(
        "camera `{camera}`: {file} is {width}×{height} but {first_file} is {first_width}×{first_height}; all images of a camera must have one size"
    )]
    ImageSizeMismatch {
        /// The camera.
        camera: String,
        /// The image of the other size.
        file: String,
        /// Its width, pixels.
        width: u32,
        /// Its height, pixels.
        height: u32,
        /// The camera's first readable image.
        first_file: String,
        /// Its width, pixels.
        first_width: u32,
        /// Its height, pixels.
        first_height: u32,
    },
    /// None of a camera's images could be read.
    #[error("camera `{camera}`: none of its {count} images could be read (e.g. {file}: {reason})")]
    NoReadableImage {
        /// The camera.
        camera: String,
        /// Its images.
        count: usize,
        /// The first image.
        file: String,
        /// Why it could not be read.
        reason: String,
    },
    /// Known intrinsics are for another image size than the camera's images.
    #[error(
        "{source_label}: intrinsics for {width}×{height} images, but camera `{camera}`'s images are {image_width}×{image_height}"
    )]
    IntrinsicsSize {
        /// Where the intrinsics come from.
        source_label: String,
        /// Their image width, pixels.
        width: u32,
        /// Their image height, pixels.
        height: u32,
        /// The camera.
        camera: String,
        /// Its images' width, pixels.
        image_width: u32,
        /// Its images' height, pixels.
        image_height: u32,
    },
    /// The board was found in none of a camera's images.
    #[error(
        "camera `{camera}`: the {board} board was never found in its {count} images (e.g. {file}: {reason}); check --board (inner corners, COLSxROWS)"
    )]
    BoardNeverFound {
        /// The camera.
        camera: String,
        /// The board asked for, as written.
        board: String,
        /// Its images.
        count: usize,
        /// The first image.
        file: String,
        /// Why the board was not found there.
        reason: String,
    },
    /// A camera has too few views with the board for a calibration.
    #[error("camera `{camera}`: {got} usable views, need at least {need}: {views}")]
    TooFewUsableViews {
        /// The camera.
        camera: String,
        /// Views with the board.
        got: usize,
        /// Views needed.
        need: usize,
        /// Every view, `file (found)` or `file (not found)`.
        views: String,
    },
    /// A camera's calibration failed.
    #[error("camera `{camera}`: calibration failed")]
    CameraFailed {
        /// The camera.
        camera: String,
        /// Why.
        #[source]
        source: Box<CalibError>,
    },
    /// A camera shares no view with camera 0 in which both found the board.
    #[error(
        "camera `{camera}` shares no view in which both it and `{reference}` found the board (views are matched by file number/stem)"
    )]
    NoSharedView {
        /// The camera.
        camera: String,
        /// Camera 0.
        reference: String,
    },
    /// The rig (extrinsics) fit failed.
    #[error("rig (stereo) calibration failed")]
    RigFailed {
        /// Why.
        #[source]
        source: Box<CalibError>,
    },
}
