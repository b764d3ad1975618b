//! Regenerates the shipped example files in `configs/` (`paper_rig.toml`, `quad.toml`,
//! `example_poses.json`) from the paper rig (`kestrel_geometry::rigs::paper_rig`) and
//! the simulator's body and circle. Run from the workspace root:
//! `cargo run -p kestrel --example write_configs`; `tests/configs.rs` then checks them
//! (the test itself never writes).

#[path = "../tests/support/configs.rs"]
mod configs;

fn main() -> anyhow::Result<()> {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let rig = kestrel_geometry::rigs::paper_rig();
    let body = kestrel_sim::default_body();
    std::fs::write(
        root.join("configs/paper_rig.toml"),
        kestrel_config::rig_to_toml(&rig),
    )?;
    std::fs::write(
        root.join("configs/quad.toml"),
        kestrel_config::body_to_toml(&body),
    )?;
    let list: Vec<kestrel_io::PoseListEntry> = configs::example_poses()
        .iter()
        .map(|p| kestrel_io::PoseListEntry {
            position_m: p.translation.vector.into(),
            rotation: kestrel_io::rows(p.rotation.to_rotation_matrix().matrix()),
        })
        .collect();
    std::fs::write(
        root.join("configs/example_poses.json"),
        serde_json::to_string_pretty(&list)?,
    )?;
    eprintln!("wrote configs/paper_rig.toml, configs/quad.toml, configs/example_poses.json");
    Ok(())
}
