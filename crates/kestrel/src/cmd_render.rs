//! `kestrel render` (placeholder until its issue lands; it reports that it is not built yet).

/// Arguments of `kestrel render`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `kestrel render`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel render` is not built yet")
}
