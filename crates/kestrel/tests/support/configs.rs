//! The shipped example files' generators (included by path by `tests/configs.rs`, which
//! checks the files, and by `examples/write_configs.rs`, which writes them).
#![allow(dead_code)]

/// The example pose list: 3 s at 30 FPS of the vehicle flying a 0.5 m circle around its
/// start point (paper rig, 2.6 m out) while turning once, in the camera-0 frame.
pub fn example_poses() -> Vec<nalgebra::Isometry3<f64>> {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let start = kestrel_sim::paper_ref_from_world();
    (0..90)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 90.0;
            let world_from_body = Isometry3::from_parts(
                Translation3::new(0.5 * a.sin(), 0.5 * (1.0 - a.cos()), -0.2 * a.sin()),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
                    * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1 * a.cos()),
            );
            start * world_from_body
        })
        .collect()
}
