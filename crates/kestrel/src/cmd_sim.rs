//! `kestrel sim`: runs a simulator scenario (frames rendered and tracked for real) with
//! the scenario's built-in controller and writes a recording folder (format: see
//! `kestrel_sim::recording`).
//!
//! The run ends early when the vehicle lands (the low-battery failsafe, or a controller's
//! own descent), crashes into the floor or leaves the scenario's flight volume
//! (`[flight_volume]`, see `kestrel_sim::scenario::FlightVolumeSection`). The recording is
//! written in every case; a crash or a fly-away then exits non-zero, a landing exits 0
//! with a note of when and why the run ended.

use anyhow::Context;
use kestrel_sim::recording::{McapRun, RecordingWriter, RunEnd, RunSink, Tee};
use kestrel_sim::scenario::Scenario;
use std::path::{Path, PathBuf};

/// Arguments of `kestrel sim`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario: a shipped name (hover, disturbance, trajectory, table) or a TOML file.
    #[arg(long)]
    pub scenario: String,
    /// Override the scenario's duration, seconds.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub seconds: Option<f64>,
    /// Override the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Recording folder (default: `sim-out/<scenario name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also record the run as MCAP (the format of `kestrel track --record`: the rendered
    /// frames, detections, poses, IMU, and the simulator's truth on `/sim/*`), which
    /// `kestrel replay` runs the pipeline on again and Foxglove opens.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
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

/// Makes sure `dir` can take the recording before anything is simulated: it is created
/// if needed (it must be a folder) and a probe file is written into it and removed.
pub fn prepare_out_dir(dir: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        !dir.exists() || dir.is_dir(),
        "--out {}: exists and is not a folder",
        dir.display()
    );
    std::fs::create_dir_all(dir).with_context(|| format!("--out: creating {}", dir.display()))?;
    let probe = dir.join(format!(".kestrel-sim-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: cannot write into it", dir.display()))?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("--out {}: removing {}", dir.display(), probe.display()))?;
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
    prepare_out_dir(&out)?;
    let mut controller = kestrel_sim::runner::builtin_controller(&scenario);
    let duration = scenario.duration_s;
    let start = std::time::Instant::now();
    let mut progress = |t: f64| {
        if (t.round() as u64).is_multiple_of(5) {
            eprint!("\rsim {t:6.1} / {duration:.1} s");
        }
    };
    // The ground station works on the rig and body as written into the MCAP recording
    // (their TOML text, parsed back: `Scenario::tracker_config`), so that a replay, which
    // reads them from there, tracks with exactly the same numbers.
    let mut vision = kestrel_sim::runner::default_vision(&scenario)?;
    let mut mcap = match &args.record {
        Some(path) => Some(
            McapRun::create(path, &scenario.tracker_config()?)
                .with_context(|| format!("--record {}", path.display()))?,
        ),
        None => None,
    };
    // The recording is written as the run goes: memory does not grow with its length.
    let mut writer = RecordingWriter::create(&out)?;
    let mut sinks: Vec<&mut dyn RunSink> = vec![&mut writer];
    if let Some(m) = mcap.as_mut() {
        sinks.push(m);
    }
    let meta = kestrel_sim::runner::run_into(
        &scenario,
        controller.as_mut(),
        vision.as_mut(),
        &mut Tee(sinks),
        &mut progress,
    )?;
    let wall = start.elapsed().as_secs_f64();
    let s = meta.summary;
    eprintln!(
        "\rsim {:6.1} / {duration:.1} s done in {wall:.2} s wall",
        s.sim_seconds
    );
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
            "end": s.end,
            "recording": out.display().to_string(),
            "mcap": args.record.as_ref().map(|p| p.display().to_string()),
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
        if let (Some(p), Some(r)) = (&args.record, mcap.as_ref().and_then(McapRun::summary)) {
            eprintln!(
                "MCAP recording in {}: {} frame sets, {} messages, {:.1} MB",
                p.display(),
                r.sets,
                r.messages,
                r.bytes as f64 * 1e-6
            );
        }
    }
    match s.end {
        RunEnd::Completed => Ok(()),
        RunEnd::Landed { .. } => {
            eprintln!(
                "{}: the run ended at {:.1} s of {duration:.1} s: {}",
                scenario.name, s.sim_seconds, s.end
            );
            Ok(())
        }
        RunEnd::Crashed { .. } | RunEnd::LeftFlightVolume { .. } => Err(crate::report::Exit {
            code: crate::report::exit::FLIGHT_ENDED,
            message: format!(
                "{}: {} (recording in {})",
                scenario.name,
                s.end,
                out.display()
            ),
        }
        .into()),
    }
}
