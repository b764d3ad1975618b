//! `kestrel calibrate` (placeholder until its issue lands; it reports that it is not built yet).

/// Arguments of `kestrel calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `kestrel calibrate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel calibrate` is not built yet")
}
