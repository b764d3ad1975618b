//! `kestrel demo` (placeholder until its issue lands; it reports that it is not built yet).

/// Arguments of `kestrel demo`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs `kestrel demo`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`kestrel demo` is not built yet")
}
