#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The shipped example files in `configs/` describe the simulator's built-in rig and
//! body exactly (set KESTREL_WRITE_CONFIGS=1 to regenerate them).

#[path = "support/cli.rs"]
mod cli;
use cli::root;

#[test]
fn shipped_configs_match_the_builtin_scene() {
    let rig = kestrel_sim::paper_rig();
    let body = kestrel_sim::default_body();
    let rig_path = root().join("configs/paper_rig.toml");
    let body_path = root().join("configs/quad.toml");
    if std::env::var_os("KESTREL_WRITE_CONFIGS").is_some() {
        std::fs::write(&rig_path, kestrel_config::rig_to_toml(&rig)).unwrap();
        std::fs::write(&body_path, kestrel_config::body_to_toml(&body)).unwrap();
    }
    let rig2 = kestrel_io::read_rig(&rig_path).unwrap();
    let body2 = kestrel_io::read_body(&body_path).unwrap();
    assert_eq!(body2, body);
    assert_eq!(rig2.cameras.len(), rig.cameras.len());
    for (a, b) in rig2.cameras.iter().zip(&rig.cameras) {
        assert_eq!(a.intrinsics, b.intrinsics);
        // Written in shortest round-trip form; only quaternion conversions add ulps.
        let d = (a.cam_from_ref.to_homogeneous() - b.cam_from_ref.to_homogeneous())
            .abs()
            .max();
        assert!(d < 1e-12, "{d}");
    }
}

/// The example pose list: 3 s at 30 FPS of the vehicle flying a 0.5 m circle around its
/// start point (paper rig, 2.6 m out) while turning once, in the camera-0 frame.
fn example_poses() -> Vec<nalgebra::Isometry3<f64>> {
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

#[test]
fn example_pose_list_is_the_documented_circle() {
    let path = root().join("configs/example_poses.json");
    let poses = example_poses();
    if std::env::var_os("KESTREL_WRITE_CONFIGS").is_some() {
        let list: Vec<kestrel_io::PoseListEntry> = poses
            .iter()
            .map(|p| kestrel_io::PoseListEntry {
                position_m: p.translation.vector.into(),
                rotation: kestrel_io::rows(p.rotation.to_rotation_matrix().matrix()),
            })
            .collect();
        std::fs::write(&path, serde_json::to_string_pretty(&list).unwrap()).unwrap();
    }
    let read = kestrel_io::read_pose_list(&path).unwrap();
    assert_eq!(read.len(), poses.len());
    // The reader re-orthonormalises each rotation by an iteration that stops at 1e-12,
    // so differences of ≈1e-12 remain; 1e-9 still catches any printing truncation.
    for (a, b) in read.iter().zip(&poses) {
        let d = (a.to_homogeneous() - b.to_homogeneous()).abs().max();
        assert!(d < 1e-9, "{d}");
    }
}
