//! Geometry for Kestrel: the camera model (pinhole + OpenCV distortion), SE(3) helpers,
//! N-view triangulation (paper §III-B) and rigid alignment with the helper point
//! (paper §III-C, eqs. 5–16).
//!
//! # Frame conventions (see `shared/design.md`)
//!
//! - Reference frame `ref`: camera 0 of the rig. Camera frame: x right, y down, z forward.
//! - `cam_from_ref` maps reference points into a camera: `point_in_cam = R·point_in_ref + t`.
//! - `ref_from_body` maps body points (x forward, y right, z down) into the reference
//!   frame (paper eq. 5, `X = R·Y + T`).
//! - `world_from_body`: the body pose relative to the vehicle's start pose (eqs. 15–16).
//! - Pixels `(u, v)`: u right, v down, `(0, 0)` the centre of the top-left pixel.
//!
//! All lengths are metres, angles radians, pixels are pixels.
//!
//! # One frame, end to end
//!
//! ```
//! use kestrel_geometry::rigs::{paper_rig, paper_rig_convergence_point, quad_markers_in_body};
//! use kestrel_geometry::{body_pose_from_markers, cameras_from_rig, triangulate, TriangulationConfig, View};
//! use nalgebra::{Isometry3, Translation3, UnitQuaternion};
//!
//! let cams = cameras_from_rig(&paper_rig());
//! let body = quad_markers_in_body(0.2);
//! let truth = Isometry3::from_parts(
//!     Translation3::from(paper_rig_convergence_point().coords),
//!     UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
//! );
//! // Per marker: its detected (distorted) pixel in each camera → a 3-D point.
//! let mut measured = Vec::new();
//! for p in &body {
//!     let views: Vec<View> = cams
//!         .iter()
//!         .map(|c| View { camera: c, center_px: c.project(&(truth * p)).unwrap() })
//!         .collect();
//!     let t = triangulate(&views, &TriangulationConfig::default()).ok();
//!     measured.push(t.map(|t| t.point_in_ref));
//! }
//! let fit = body_pose_from_markers(&body, &measured).unwrap();
//! assert!((fit.ref_from_body.translation.vector - truth.translation.vector).norm() < 1e-9);
//! ```

pub mod align;
pub mod camera;
pub mod error;
pub mod reproject;
pub mod rigs;
pub mod se3;
pub mod triangulate;

#[cfg(test)]
mod accuracy_tests;
#[cfg(test)]
mod testutil;

pub use align::{MIN_MARKERS, PoseFit, body_pose_from_markers, umeyama};
pub use camera::{
    Camera, MIN_DEPTH_M, UNDISTORT_TOL, cameras_from_rig, distort_normalized,
    distort_normalized_with_jacobian, distortion_param_jacobian, project_point,
    undistort_normalized, validate_intrinsics,
};
pub use error::{DropReason, GeometryError};
pub use reproject::{
    PixelObservation, ReprojectionFit, pose_from_axis_and_views, refine_body_pose,
    refine_body_pose_robust,
};
pub use se3::{
    MeanPose, hat, interpolate_pose, mean_pose, pose_error, rotation_angle_rad, se3_exp, se3_log,
    so3_exp, so3_log, vee, world_from_body, wrap_angle,
};
pub use triangulate::{
    Triangulated, TriangulationConfig, View, refine_point, triangulate, triangulate_linear,
    triangulate_linear_normalized,
};
