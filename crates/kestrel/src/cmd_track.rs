//! `kestrel track` (placeholder until its issue lands; it reports that it is not built yet).

/// Arguments of `kestrel track`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `kestrel track`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel track` is not built yet")
}
