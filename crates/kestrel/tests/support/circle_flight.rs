//! The smooth test flight shared by `tests/webcam_accuracy.rs` and
//! `examples/four_cameras.rs` (included by path: it is not a test crate of its own).

use kestrel_sim::ref_from_world_in_front;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Distance of the circle's centre in front of the paper rig's baseline, metres.
pub const CENTRE_DISTANCE_M: f64 = 3.0;
/// Height of the circle's centre below the cameras, metres.
pub const CENTRE_BELOW_M: f64 = 0.25;

/// `ref_from_body` (camera-0 frame) at `t_s`: a level circle of radius 0.75 m in the
/// world's horizontal plane around a point [`CENTRE_DISTANCE_M`] in front of the paper
/// rig's baseline and [`CENTRE_BELOW_M`] below the cameras (so 2.25–3.75 m out), one lap
/// in `lap_s`, turning once with it and rocking ±8° in roll and pitch.
pub fn circle_pose(t_s: f64, lap_s: f64) -> Isometry3<f64> {
    let centre = ref_from_world_in_front(1.4, 15.0, CENTRE_DISTANCE_M, CENTRE_BELOW_M, 0.0, 0.0);
    let a = std::f64::consts::TAU * t_s / lap_s;
    let world_from_body = Isometry3::from_parts(
        Translation3::new(0.75 * a.sin(), 0.75 * (1.0 - a.cos()) - 0.75, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
            * UnitQuaternion::from_euler_angles(
                8f64.to_radians() * (2.0 * a).sin(),
                8f64.to_radians() * (3.0 * a).cos(),
                0.0,
            ),
    );
    centre * world_from_body
}

/// The first `frames` poses of a lap of `lap_frames` frames at `fps`, as a
/// `kestrel render --poses` list.
#[allow(dead_code)] // not every crate that includes this file renders through the CLI
pub fn circle_pose_list(
    frames: usize,
    fps: f64,
    lap_frames: usize,
) -> Vec<kestrel_io::PoseListEntry> {
    let lap_s = lap_frames as f64 / fps;
    (0..frames)
        .map(|i| {
            let p = circle_pose(i as f64 / fps, lap_s);
            kestrel_io::PoseListEntry {
                position_m: p.translation.vector.into(),
                rotation: kestrel_io::rows(p.rotation.to_rotation_matrix().matrix()),
            }
        })
        .collect()
}
