//! `kestrel sim` (placeholder until its issue lands; it reports that it is not built yet).

/// Arguments of `kestrel sim`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `kestrel sim`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel sim` is not built yet")
}
