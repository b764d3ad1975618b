//! The virtual lab: a simulated quadcopter (6-DOF rigid body, four rotors, motor lag,
//! drag, battery sag), its MEMS IMU, the low-level attitude "black box", webcams that
//! render frames which go through the real tracking pipeline, the paper's delays
//! (Table I), disturbances, setpoint schedules, a positioning-table mode, TOML scenarios
//! and timestamped recordings.
//!
//! One simulated clock (nanoseconds, 1 kHz ticks) drives every component; every sample
//! carries its capture time. Everything random draws from a seeded
//! [`kestrel_types::rng::Rng`], so the same scenario and seed give bit-identical
//! recordings. The crate does no file I/O and never reads the wall clock: scenarios come
//! in as TOML text and a run's records go out, as they are produced, to whatever
//! [`recording::RunSink`] the caller gives (the `kestrel sim` CLI hands it a writer).
//!
//! Module map:
//! - [`dynamics`]: rigid body, rotors, motor lag, drag, battery, payload (RK4 at 1 kHz),
//!   ground contact.
//! - [`imu`]: gyro + accelerometer model (white noise, bias random walk, scale error).
//! - [`lowlevel`]: the black box: attitude estimate + three PD loops + mixer at 1 kHz.
//! - [`link`]: delay distributions (camera, link), packet loss.
//! - [`scenario`]: TOML scenarios (rig, vehicle, disturbances, setpoints, table mode).
//! - [`runner`]: the closed loop (`run`), the vision hook, scripted/test controllers, the
//!   ground station's low-battery landing, how a run ends (landed, crashed, left the
//!   flight volume: [`recording::RunEnd`]).
//! - [`recording`]: the recording (types and format from `kestrel_io::sim_recording`;
//!   `poses.jsonl` and `truth.jsonl` in the layouts of `kestrel track` and `kestrel render`).
//! - [`render`]: the synthetic webcam (marker renderer); [`chessboard`]: calibration
//!   targets.
//!
//! Defaults are the paper's set-up and the design notes' realism list: Table I delays
//! (camera capture → delivery 53.9 ± 7.8 ms on top of the frame wait, link 27.6 ±
//! 9.4 ms one way), 15 FPS VGA converging rig, a drifting attitude-estimate bias
//! (σ 0.7°, τ 10 s), MEMS IMU noise and bias, gusts in the shipped scenarios, a
//! sagging battery, a small calibration error the tracker works with.
//!
//! Entry points: [`scenario::Scenario`] (parse / build a run),
//! [`runner::run`] (fly it with any [`kestrel_types::FlightController`]),
//! [`runner::run_into`] (the same, streaming into a sink),
//! [`recording::Recording`] (the result in memory; `to_files` / `from_files`).
//!
//! Frames: world x forward, y right, z down (the body frame at the start pose, paper
//! eqs. 15–16); body x forward, y right, z down; reference frame = camera 0.

pub mod chessboard;
pub mod dynamics;
pub mod imu;
pub mod link;
pub mod lowlevel;
pub mod mavlink_link;
pub mod recording;
pub mod render;
pub mod runner;
pub mod scenario;

use kestrel_geometry::rigs::{PAPER_BASELINE_M, PAPER_CONVERGE_DEG, rig_from_cam};
use kestrel_types::{Body, MarkerSpec, YuvBox};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The one error type of this crate.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario file could not be parsed (TOML syntax or an unknown/mistyped field).
    #[error("scenario {name}: {message}")]
    ScenarioParse {
        /// Scenario name or path.
        name: String,
        /// What the parser said, including the line and field.
        message: String,
    },
    /// A scenario value is out of its valid range.
    #[error("scenario field `{field}`: {message}")]
    InvalidField {
        /// Dotted field name, e.g. `delays.camera.std_ms`.
        field: String,
        /// What was expected.
        message: String,
    },
    /// The vision pipeline (renderer or tracker) could not be built or failed hard.
    #[error("vision pipeline: {0}")]
    Vision(String),
    /// A recording could not be written or read back.
    #[error(transparent)]
    Recording(#[from] kestrel_io::IoError),
    /// A pipeline sink (the MCAP recording) could not write.
    #[error(transparent)]
    Sink(#[from] kestrel_pipeline::PipelineError),
    /// The simulation state became non-finite (diverged).
    #[error("simulation diverged at t = {t_s:.3} s: {message}")]
    Diverged {
        /// Simulated time, seconds.
        t_s: f64,
        /// What became non-finite.
        message: String,
    },
}

/// `ref_from_world` for a vehicle that starts level at `distance_m` in front of the
/// baseline centre, `below_m` below the cameras' height, `lateral_m` to the right,
/// facing away from the cameras with heading `yaw_rad` (about world z, down), for a rig
/// built by [`kestrel_geometry::rigs::two_camera_rig`] with the given baseline and
/// convergence.
///
/// World/body axes in the rig frame at yaw 0: x forward = rig z (away from the cameras),
/// y right = rig x, z down = rig y.
pub fn ref_from_world_in_front(
    baseline_m: f64,
    converge_deg: f64,
    distance_m: f64,
    below_m: f64,
    lateral_m: f64,
    yaw_rad: f64,
) -> Isometry3<f64> {
    let rig_from_world_rot = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        0.0, 1.0, 0.0, //
        0.0, 0.0, 1.0, //
        1.0, 0.0, 0.0,
    ));
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad);
    let rig_from_world = Isometry3::from_parts(
        Translation3::new(lateral_m, below_m, distance_m),
        UnitQuaternion::from_rotation_matrix(&rig_from_world_rot) * yaw,
    );
    rig_from_cam(0, baseline_m, converge_deg).inverse() * rig_from_world
}

/// The default start pose for [`kestrel_geometry::rigs::paper_rig`]: 2.6 m in front of
/// the baseline centre (near where the optical axes cross), 0.3 m below the cameras,
/// facing away from them.
pub fn paper_ref_from_world() -> Isometry3<f64> {
    ref_from_world_in_front(PAPER_BASELINE_M, PAPER_CONVERGE_DEG, 2.6, 0.3, 0.0, 0.0)
}

/// Distance from the body centre to each marker (boom end), metres: 0.34 m motor to
/// motor (AscTec Hummingbird).
pub const DEFAULT_MARKER_ARM_M: f64 = 0.17;
/// Default marker diameter, metres.
pub const DEFAULT_MARKER_DIAMETER_M: f64 = 0.04;

/// The default body: four 40 mm LED spheres at the boom ends, 0.17 m from the centre,
/// in the cyclic order front (red), right (green), back (blue), left (yellow).
///
/// The rendering colours and their BT.601 full-range Y'CbCr values:
/// red (255, 40, 40) → (104, 92, 236); green (40, 255, 40) → (166, 57, 38);
/// blue (40, 40, 255) → (65, 236, 111); yellow (255, 220, 40) → (210, 32, 160).
/// The boxes keep a margin of ≥ 25 levels around these, also admit the half-brightness
/// rim of each sphere (chroma shrinks toward 128 as brightness falls: half-bright red is
/// (U, V) ≈ (110, 182), green (92, 83), blue (182, 119), yellow (80, 144)), and are
/// pairwise disjoint (red/green/yellow differ in V, blue in U). Grey background pixels
/// (U ≈ V ≈ 128) fall in none.
pub fn default_body() -> Body {
    let a = DEFAULT_MARKER_ARM_M;
    let mk = |name: &str, p: [f64; 3], rgb: [u8; 3], min: [u8; 3], max: [u8; 3]| MarkerSpec {
        name: name.to_string(),
        position_in_body_m: Vector3::new(p[0], p[1], p[2]),
        diameter_m: DEFAULT_MARKER_DIAMETER_M,
        yuv: YuvBox { min, max },
        grow_yuv: None,
        rgb,
    };
    Body {
        name: "quad".to_string(),
        markers: vec![
            mk(
                "front",
                [a, 0.0, 0.0],
                [255, 40, 40],
                [30, 40, 175],
                [255, 125, 255],
            ),
            mk(
                "right",
                [0.0, a, 0.0],
                [40, 255, 40],
                [30, 0, 0],
                [255, 110, 100],
            ),
            mk(
                "back",
                [-a, 0.0, 0.0],
                [40, 40, 255],
                [20, 165, 60],
                [255, 255, 160],
            ),
            mk(
                "left",
                [0.0, -a, 0.0],
                [255, 220, 40],
                [60, 0, 135],
                [255, 100, 170],
            ),
        ],
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use kestrel_geometry::rigs::paper_rig;
    use kestrel_types::yuv_from_rgb;
    use nalgebra::Point3;

    #[test]
    fn start_pose_projects_near_both_image_centres() {
        // The start point is 2.6 m out, near the 2.61 m crossing of the axes, and 0.3 m
        // below: both cameras see it within ~60 px of the centre column and below it.
        let rig = paper_rig();
        let p_ref = paper_ref_from_world() * Point3::origin();
        for cam in &rig.cameras {
            let p = cam.cam_from_ref * p_ref;
            let u = cam.intrinsics.fx * p.x / p.z + cam.intrinsics.cx;
            let v = cam.intrinsics.fy * p.y / p.z + cam.intrinsics.cy;
            assert!((u - 319.5).abs() < 5.0, "u = {u}");
            assert!(v > 239.5 && v < 320.0, "v = {v}");
        }
        // World z (down) is the camera's y (down); world x points away from the cameras.
        let r = paper_ref_from_world().rotation;
        assert!((r * Vector3::z() - Vector3::y()).norm() < 0.3);
        assert!((r * Vector3::x()).z > 0.9);
    }

    #[test]
    fn body_colours_fall_in_their_own_box_only() {
        let body = default_body();
        for (i, m) in body.markers.iter().enumerate() {
            for scale in [1.0, 0.75, 0.5] {
                let c = m.rgb.map(|x| (x as f64 * scale).round() as u8);
                let [y, u, v] = yuv_from_rgb(c[0], c[1], c[2]);
                for (j, n) in body.markers.iter().enumerate() {
                    assert_eq!(
                        n.yuv.contains(y, u, v),
                        i == j,
                        "{} at {scale} in {}",
                        m.name,
                        n.name
                    );
                }
            }
            let [y, u, v] = yuv_from_rgb(128, 128, 128);
            assert!(!m.yuv.contains(y, u, v));
        }
    }
}
