//! `kestrel sim`: runs a simulator scenario (frames rendered and tracked for real) with
//! the scenario's built-in controller and writes a recording folder (format: see
//! `kestrel_sim::recording`).

use anyhow::Context;
use kestrel_sim::recording::Recording;
use kestrel_sim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Arguments of `kestrel sim`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario: a shipped name (hover, disturbance, trajectory, table) or a TOML file.
    #[arg(long)]
    pub scenario: String,
    /// Override the scenario's duration, seconds.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Recording folder (default: `sim-out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Finds a scenario: an existing file path, `scenarios/NAME.toml` under the current
/// directory, or a built-in one.
pub fn load_scenario(spec: &str) -> anyhow::Result<Scenario> {
    let as_path = Path::new(spec);
    let local = Path::new("scenarios").join(format!("{spec}.toml"));
    for p in [as_path, local.as_path()] {
        if p.is_file() {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            return Ok(Scenario::from_toml_str(&p.display().to_string(), &text)?);
        }
    }
    Ok(Scenario::builtin(spec)?)
}

/// Writes a recording's files into `dir` (created if needed).
pub fn write_recording(rec: &Recording, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, text) in rec.to_files()? {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// Runs `kestrel sim`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut scenario = load_scenario(&args.scenario)?;
    if let Some(s) = args.seconds {
        anyhow::ensure!(
            s.is_finite() && s > 0.0,
            "--seconds: expected a positive number, got {s}"
        );
        scenario.duration_s = s;
    }
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    scenario.validate()?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("sim-out").join(&scenario.name));
    let mut controller = kestrel_sim::runner::builtin_controller(&scenario);
    let duration = scenario.duration_s;
    let start = std::time::Instant::now();
    let mut progress = |t: f64| {
        if (t.round() as u64).is_multiple_of(5) {
            eprint!("\rsim {t:6.1} / {duration:.1} s");
        }
    };
    let rec = kestrel_sim::runner::run(&scenario, controller.as_mut(), &mut progress)?;
    let wall = start.elapsed().as_secs_f64();
    eprintln!("\rsim {duration:6.1} / {duration:.1} s done in {wall:.2} s wall");
    write_recording(&rec, &out)?;
    let s = rec.meta.summary;
    if args.json {
        let doc = serde_json::json!({
            "scenario": scenario.name,
            "seed": scenario.seed,
            "sim_seconds": s.sim_seconds,
            "wall_seconds": wall,
            "frames_rendered": s.frames_rendered,
            "frame_sets": s.frame_sets,
            "poses_valid": s.poses_valid,
            "link_sent": s.link_sent,
            "link_lost": s.link_lost,
            "recording": out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        eprintln!(
            "{}: {:.1} s simulated in {:.2} s wall, {} frames rendered, {}/{} poses valid, recording in {}",
            scenario.name,
            s.sim_seconds,
            wall,
            s.frames_rendered,
            s.poses_valid,
            s.frame_sets,
            out.display()
        );
    }
    Ok(())
}
