//! `kestrel demo`: fly the closed loop on the simulator (frames rendered and tracked for
//! real) with each estimator in each scenario, print a metrics table, write PNG plots
//! like the paper's Figs. 9–11 and the recordings. The flying, the figures and the plots
//! are `kestrel_eval::flight`'s (shared with `kestrel eval flight`); this is the wiring.

use anyhow::Context;
use kestrel_control::metrics::TrackSample;
use kestrel_eval::flight::{
    Estimator, FlightEvent, FlightRun, FlightScenario, FlightSettings, GainsChoice, jobs,
    run_flights_recorded,
};
use kestrel_eval::flight_report;
use std::path::PathBuf;

/// What the columns of the demo's table mean (also in README.md and `demo --help`).
pub const COLUMNS: &str = flight_report::COLUMNS;

/// Arguments of `kestrel demo`.
#[derive(clap::Args, Debug)]
#[command(after_help = COLUMNS)]
pub struct Args {
    /// Scenario: hover, disturbance, trajectory or all.
    #[arg(long, default_value = "all")]
    scenario: String,
    /// Estimator: vision-only, complementary, ekf or all.
    #[arg(long, default_value = "all")]
    estimator: String,
    /// Output folder for plots and recordings.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Simulated seconds per run (default: the scenario's duration).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    seconds: Option<f64>,
    /// Gains: auto (paper gains for vision-only, tuned for the IMU-fused estimators),
    /// paper or tuned.
    #[arg(long, default_value = "auto")]
    gains: String,
    /// Also record each run as MCAP into this folder, `<scenario>_<estimator>.mcap` (the
    /// format of `kestrel track --record`: `kestrel replay` gives the same poses; about
    /// 28 MB per simulated second).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print one JSON document on stdout.
    #[arg(long)]
    json: bool,
}

/// `all` or one of `names` → the chosen items, or the error naming the expected ones.
fn pick<T: Copy>(
    arg: &str,
    all: &[T],
    name: fn(T) -> &'static str,
    what: &str,
) -> anyhow::Result<Vec<T>> {
    if arg == "all" {
        return Ok(all.to_vec());
    }
    all.iter()
        .find(|s| name(**s) == arg)
        .map(|s| vec![*s])
        .with_context(|| {
            format!(
                "unknown {what} `{arg}`: expected one of {} or all",
                all.iter().map(|s| name(*s)).collect::<Vec<_>>().join(", ")
            )
        })
}

/// Parses `--gains`.
pub fn gains(arg: &str) -> anyhow::Result<GainsChoice> {
    GainsChoice::from_name(arg)
        .with_context(|| format!("unknown --gains `{arg}`: expected auto, paper or tuned"))
}

/// Progress of one flight on stderr (shared with `kestrel eval flight`): its start, every
/// 10 simulated seconds, how it ended when early, the EKF's fusion counts, done.
pub fn print_event(job: &kestrel_eval::flight::FlightJob, event: FlightEvent<'_>) {
    let label = job.label();
    match event {
        FlightEvent::Started => eprintln!("  {label}: start"),
        FlightEvent::Flown { t_s } => {
            if (t_s.round() as i64) % 10 == 0 {
                eprintln!("  {label}: {t_s:.0} s");
            }
        }
        FlightEvent::Finished(r) => {
            if let Ok(run) = r {
                if run.ended_early() {
                    eprintln!(
                        "  {label}: the run ended early: {}; figures up to {:.1} s",
                        run.metrics.end, run.figures_end_s
                    );
                }
                if let Some([ok, gated, stale]) = run.ekf_fusion_counts {
                    eprintln!(
                        "  {label}: EKF fused {ok} poses, gated {gated}, out of window {stale}"
                    );
                }
            }
            eprintln!("  {label}: done");
        }
    }
}

/// The worker threads for `n` jobs: the available cores, at most one per job.
pub fn threads_for(n: usize) -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(n.max(1))
}

/// Runs `kestrel demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let scenarios = pick(
        &args.scenario,
        &FlightScenario::ALL,
        FlightScenario::name,
        "scenario",
    )?;
    let estimators = pick(
        &args.estimator,
        &Estimator::ALL,
        Estimator::name,
        "estimator",
    )?;
    let settings = FlightSettings {
        seconds: args.seconds,
        gains: gains(&args.gains)?,
        seed: None,
        keep_recording: true,
    };
    settings.validate()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let jobs = jobs(&scenarios, &estimators);
    eprintln!(
        "kestrel demo: {} run(s) → {}",
        jobs.len(),
        args.out.display()
    );
    if let Some(dir) = &args.record {
        std::fs::create_dir_all(dir).with_context(|| format!("--record {}", dir.display()))?;
    }
    let runs = run_flights_recorded(
        &jobs,
        &settings,
        threads_for(jobs.len()),
        args.record.as_deref(),
        &print_event,
    )
    .into_iter()
    .zip(&jobs)
    .map(|(r, job)| r.with_context(|| format!("flying {}", job.label())))
    .collect::<anyhow::Result<Vec<FlightRun>>>()?;
    for r in &runs {
        let dir = args.out.join(format!(
            "{}_{}",
            r.job.scenario.name(),
            r.job.estimator.name()
        ));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let Some(rec) = &r.recording else { continue };
        for (name, text) in rec.to_files()? {
            std::fs::write(dir.join(name), text)
                .with_context(|| format!("writing {}/{name}", dir.display()))?;
        }
    }

    let metrics: Vec<_> = runs.iter().map(|r| &r.metrics).collect();
    eprint!("\n{}", flight_report::demo_table(&metrics));
    eprintln!("{COLUMNS}");

    for s in &scenarios {
        let series: Vec<(&str, &[TrackSample])> = runs
            .iter()
            .filter(|r| r.job.scenario == *s)
            .map(|r| (r.job.estimator.name(), r.samples.as_slice()))
            .collect();
        let path = args.out.join(format!("{}.png", s.name()));
        flight_report::plot_demo(&path, s.name(), &series)
            .with_context(|| format!("plotting {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }

    if args.json {
        let doc = serde_json::json!({ "runs": metrics });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}
