#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The shipped example files in `configs/` describe the one rig builder's paper rig
//! (`kestrel_geometry::rigs::paper_rig`) and the simulator's body exactly. The test only
//! reads them; `cargo run -p kestrel --example write_configs` regenerates them.

#[path = "support/cli.rs"]
mod cli;
#[path = "support/configs.rs"]
mod configs;
use cli::root;
use configs::example_poses;

#[test]
fn shipped_configs_match_the_builtin_scene() {
    let rig = kestrel_geometry::rigs::paper_rig();
    let body = kestrel_sim::default_body();
    let rig_path = root().join("configs/paper_rig.toml");
    let body_path = root().join("configs/quad.toml");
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

#[test]
fn example_pose_list_is_the_documented_circle() {
    let path = root().join("configs/example_poses.json");
    let poses = example_poses();
    let read = kestrel_io::read_pose_list(&path).unwrap();
    assert_eq!(read.len(), poses.len());
    // The reader re-orthonormalises each rotation by an iteration that stops at 1e-12,
    // so differences of ≈1e-12 remain; 1e-9 still catches any printing truncation.
    for (a, b) in read.iter().zip(&poses) {
        let d = (a.to_homogeneous() - b.to_homogeneous()).abs().max();
        assert!(d < 1e-9, "{d}");
    }
}
