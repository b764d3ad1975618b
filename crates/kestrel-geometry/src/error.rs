//! The crate's single error type.

use thiserror::Error;

/// Why a view was dropped from a triangulation (kept so the caller can report it).
#[derive(Debug, Clone, PartialEq)]
pub enum DropReason {
    /// Removing this view made the remaining views agree; with it the largest
    /// reprojection residual was `max_residual_px` (above the configured limit).
    InconsistentResidual {
        /// Largest per-view residual of the solution that still included this view, pixels.
        max_residual_px: f64,
        /// This view's own residual in that solution, pixels.
        residual_px: f64,
    },
    /// The point triangulated from all views lay behind this camera.
    BehindCamera,
    /// This view's pixel could not be undistorted.
    UndistortionFailed,
    /// All views together gave no finite point (e.g. at infinity); without this view
    /// they did.
    NoSolutionWithView,
}

impl std::fmt::Display for DropReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DropReason::InconsistentResidual {
                max_residual_px,
                residual_px,
            } => write!(
                f,
                "inconsistent correspondence (own residual {residual_px:.3} px, max {max_residual_px:.3} px)"
            ),
            DropReason::BehindCamera => write!(f, "point behind this camera"),
            DropReason::UndistortionFailed => write!(f, "pixel could not be undistorted"),
            DropReason::NoSolutionWithView => {
                write!(f, "no finite point with this view, one without it")
            }
        }
    }
}

/// Everything that can go wrong in `kestrel-geometry`.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// The iterative inversion of the distortion model did not reach its tolerance.
    #[error(
        "undistortion of normalized point ({x_dist}, {y_dist}) did not converge after {iterations} iterations (residual {residual:e}): {reason}"
    )]
    UndistortionDidNotConverge {
        /// Distorted normalized x that was being inverted.
        x_dist: f64,
        /// Distorted normalized y that was being inverted.
        y_dist: f64,
        /// Iterations spent (Newton + fixed point).
        iterations: usize,
        /// Final residual `|distort(x) - x_dist|∞`, normalized units.
        residual: f64,
        /// What stopped it.
        reason: &'static str,
    },
    /// A numeric input was NaN or infinite.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// Camera intrinsics that cannot describe a camera.
    #[error("invalid intrinsics: {what}")]
    InvalidIntrinsics {
        /// What is wrong and what was expected.
        what: String,
    },
    /// Two slices that must pair up element by element have different lengths.
    #[error("length mismatch: {what} (expected {expected}, found {found})")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// Triangulation needs at least two views.
    #[error("too few views: found {found}, need at least {needed}")]
    TooFewViews {
        /// Views given (or left after dropping).
        found: usize,
        /// Views needed.
        needed: usize,
    },
    /// The linear triangulation put the point at infinity (parallel rays).
    #[error("triangulated point is at infinity (rays parallel); |w| = {w:e}")]
    PointAtInfinity {
        /// Homogeneous coordinate of the normalised eigenvector.
        w: f64,
    },
    /// The triangulated point lies behind a camera that observed it.
    #[error("triangulated point lies behind camera of view {view} (depth {depth_m} m)")]
    PointBehindCamera {
        /// Index of the view (into the input slice).
        view: usize,
        /// Depth along that camera's z axis, metres.
        depth_m: f64,
    },
    /// The views do not agree on one 3-D point: the correspondence is wrong (or the
    /// calibration is); nothing could be dropped to make them agree.
    #[error(
        "inconsistent correspondence: RMS residual {rms_px:.3} px, max {max_residual_px:.3} px (view {worst_view}) exceeds {limit_px} px with {views} views"
    )]
    InconsistentCorrespondence {
        /// RMS reprojection residual of the best solution found, pixels.
        rms_px: f64,
        /// Largest per-view residual of that solution, pixels.
        max_residual_px: f64,
        /// View (index into the input slice) with the largest residual.
        worst_view: usize,
        /// The configured limit, pixels.
        limit_px: f64,
        /// Number of views in that solution.
        views: usize,
        /// Views already dropped before giving up.
        dropped: Vec<(usize, DropReason)>,
    },
    /// Fewer markers than a pose needs.
    #[error("too few markers: found {found}, need at least {needed}")]
    TooFewMarkers {
        /// Markers present.
        found: usize,
        /// Markers needed.
        needed: usize,
    },
    /// The point configuration does not determine a rotation (coincident or collinear).
    #[error("degenerate point configuration: {what}")]
    Degenerate {
        /// What is degenerate.
        what: &'static str,
    },
}
