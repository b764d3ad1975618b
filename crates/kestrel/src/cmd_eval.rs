//! `kestrel eval`: the paper's evaluation (§IV, §V-C) on the simulator, beside the paper's
//! published numbers. The work lives in `kestrel-eval`; this is the wiring: arguments,
//! the wall clock for the stage times, progress, files.

use anyhow::Context;
use kestrel_eval::accuracy::{
    Alignment, CaseResult, Job, Sources, TableSettings, case_jobs, collect_cases, paper_cases,
    run_jobs,
};
use kestrel_eval::calibration::{CalibSettings, CalibrationReport, calibrate_simulated};
use kestrel_eval::flight::{Estimator, FlightRun, FlightScenario, FlightSettings, run_flights};
use kestrel_eval::flight_report;
use kestrel_eval::report::{self, BudgetRow};
use kestrel_eval::timing::{self, TimingReport};
use kestrel_types::Rig;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `kestrel eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to evaluate.
    #[command(subcommand)]
    pub command: Sub,
}

/// Subcommands of `kestrel eval`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Tables II and III on the simulated positioning table (parallel / converging rig,
    /// D = 2 m / 4 m), the tracker on a rig calibrated from simulated chessboard views.
    Accuracy(RunArgs),
    /// The error budget: the converging runs with each error source switched off in turn.
    Budget(RunArgs),
    /// Table I: stage times of the running pipeline over rendered frame folders, the
    /// simulated delays and the end-to-end latency.
    Timing(TimingArgs),
    /// Figs. 9–11: the demo's scenarios (hover, disturbances, trajectory) flown with each
    /// estimator on the closed loop, the demo's figures beside the paper's.
    Flight(FlightArgs),
    /// Everything: writes DIR/report.md with every table and the flights (ours beside
    /// the paper's) and the plots (alias: `all`).
    #[command(alias = "all")]
    Report(ReportArgs),
}

/// Options shared by the table runs.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Print one JSON document on stdout (tables go to stderr).
    #[arg(long)]
    pub json: bool,
    /// Write the tables (Markdown) and plots (PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Faster table (0.3 m/s, 0.6 s rests) and fewer calibration views: about a third of
    /// the time, noisier figures.
    #[arg(long)]
    pub quick: bool,
    /// Seed of the table runs and the calibration views.
    #[arg(long, default_value_t = kestrel_eval::DEFAULT_SEED)]
    pub seed: u64,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Options of `kestrel eval timing`.
#[derive(clap::Args, Debug, Clone)]
pub struct TimingArgs {
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
    /// Frame sets to render and track, a third each with 4, 3 and no lit LEDs (the issue
    /// asks for ≥ 1000; fewer for a quick look).
    #[arg(long, default_value_t = 1200)]
    pub frames: usize,
    /// Keep the rendered frame folder here (default: a temporary folder, removed).
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Seed of the renders.
    #[arg(long, default_value_t = kestrel_eval::DEFAULT_SEED)]
    pub seed: u64,
}

/// Options of `kestrel eval flight`.
#[derive(clap::Args, Debug, Clone)]
pub struct FlightArgs {
    /// Print one JSON document on stdout (tables go to stderr).
    #[arg(long)]
    pub json: bool,
    /// Write the table (flight.md) and the figures (fig9_hover.png, fig10_disturbance.png,
    /// fig11_trajectory.png) into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seed of every scenario (default: each scenario's own, as `kestrel demo` flies
    /// them, so the figures are the demo's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated seconds per run (default: the scenario's duration, 40 s).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub seconds: Option<f64>,
    /// Gains: auto (paper gains for vision-only, tuned for the IMU-fused estimators),
    /// paper or tuned (as `kestrel demo --gains`).
    #[arg(long, default_value = "auto")]
    pub gains: String,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// Options of `kestrel eval report`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// Folder for report.md and its plots.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// See `kestrel eval accuracy --quick`.
    #[arg(long)]
    pub quick: bool,
    /// Seed of the table runs, the calibration views and the timing renders.
    #[arg(long, default_value_t = kestrel_eval::DEFAULT_SEED)]
    pub seed: u64,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Frame sets of the timing run.
    #[arg(long, default_value_t = 1200)]
    pub frames: usize,
}

/// Runs `kestrel eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Accuracy(a) => run_accuracy(&a),
        Sub::Budget(a) => run_budget(&a),
        Sub::Timing(a) => run_timing(&a),
        Sub::Flight(a) => run_flight(&a),
        Sub::Report(a) => run_report(&a),
    }
}

/// The wall clock handed to the pipeline for the stage times.
struct WallClock(Instant);

impl kestrel_track::StageClock for WallClock {
    fn now_ns(&mut self) -> Option<u64> {
        Some(self.0.elapsed().as_nanos() as u64)
    }
}

fn threads(n: Option<usize>) -> usize {
    n.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

fn settings(quick: bool, seed: u64) -> (TableSettings, CalibSettings) {
    if quick {
        (TableSettings::quick(seed), CalibSettings::quick(seed))
    } else {
        (TableSettings::full(seed), CalibSettings::webcam(seed))
    }
}

/// A calibrated rig and its report, per alignment.
type Calibrated = (Alignment, Rig, CalibrationReport);

/// Calibrates both rigs (in parallel) the way a user does.
fn calibrate(cal: &CalibSettings) -> anyhow::Result<Vec<Calibrated>> {
    let t0 = Instant::now();
    let out = std::thread::scope(|s| {
        let handles: Vec<_> = [Alignment::Parallel, Alignment::Converging]
            .into_iter()
            .map(|a| {
                s.spawn(move || {
                    calibrate_simulated(&a.rig(), cal, a.name()).map(|(rig, rep)| (a, rig, rep))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| anyhow::anyhow!("a calibration thread panicked"))?
                    .map_err(anyhow::Error::from)
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    eprintln!(
        "calibrated both rigs from simulated chessboard views in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(out)
}

fn rig_for(cals: &[Calibrated], a: Alignment) -> anyhow::Result<&Rig> {
    cals.iter()
        .find(|(x, _, _)| *x == a)
        .map(|(_, r, _)| r)
        .context("no calibration for this alignment")
}

fn run_cases(
    jobs: Vec<Job>,
    table: &TableSettings,
    threads: usize,
) -> anyhow::Result<Vec<CaseResult>> {
    let t0 = Instant::now();
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results = run_jobs(&jobs, table, threads, &|_, job| {
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        eprintln!(
            "  [{n}/{total}] {} D = {} m {:?} ({:.0} s)",
            job.case.alignment.name(),
            job.case.distance_m,
            job.path,
            t0.elapsed().as_secs_f64()
        );
    });
    Ok(collect_cases(&jobs, results)?)
}

struct Accuracy {
    results: Vec<CaseResult>,
    cals: Vec<CalibrationReport>,
}

fn accuracy(
    table: &TableSettings,
    cal: &CalibSettings,
    threads: usize,
) -> anyhow::Result<(Accuracy, Vec<Calibrated>)> {
    let cals = calibrate(cal)?;
    let mut jobs = Vec::new();
    for case in paper_cases() {
        jobs.extend(case_jobs(
            case,
            Sources::ALL,
            rig_for(&cals, case.alignment)?,
        ));
    }
    eprintln!(
        "positioning table: {} runs on {threads} thread(s)",
        jobs.len()
    );
    let results = run_cases(jobs, table, threads)?;
    let reports = cals.iter().map(|(_, _, r)| r.clone()).collect();
    Ok((
        Accuracy {
            results,
            cals: reports,
        },
        cals,
    ))
}

/// The error budget. `done`: cases already run with the same table settings and rig
/// (the accuracy runs); a budget case among them is taken from there, not run again
/// (every run is seeded, so it would give the same figures).
fn budget(
    table: &TableSettings,
    cals: &[Calibrated],
    threads: usize,
    done: &[CaseResult],
) -> anyhow::Result<Vec<BudgetRow>> {
    let rig = rig_for(cals, Alignment::Converging)?;
    let cases: Vec<_> = paper_cases()
        .into_iter()
        .filter(|c| c.alignment == Alignment::Converging)
        .collect();
    let rows = Sources::budget_rows();
    let reuse = |case: &kestrel_eval::accuracy::Case, sources: &Sources| {
        done.iter()
            .find(|r| r.case == *case && r.sources == *sources)
            .cloned()
    };
    let mut jobs = Vec::new();
    for (_, sources) in &rows {
        for case in &cases {
            if reuse(case, sources).is_none() {
                jobs.extend(case_jobs(*case, *sources, rig));
            }
        }
    }
    eprintln!(
        "error budget: {} runs on {threads} thread(s){}",
        jobs.len(),
        if jobs.len() < rows.len() * cases.len() * 3 {
            " (the rest from the accuracy runs)"
        } else {
            ""
        }
    );
    let mut it = run_cases(jobs, table, threads)?.into_iter();
    rows.iter()
        .map(|(name, sources)| {
            let results = cases
                .iter()
                .map(|case| {
                    reuse(case, sources)
                        .or_else(|| it.next())
                        .context("an error-budget run is missing")
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok((name.to_string(), results))
        })
        .collect()
}

fn create_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    kestrel_io::write_atomic(path, text.as_bytes())?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn accuracy_plots(dir: &Path, a: &Accuracy) -> anyhow::Result<()> {
    for r in &a.results {
        let stem = format!("{}_{}m", r.case.alignment.name(), r.case.distance_m);
        let p = dir.join(format!("fig7_{stem}.png"));
        report::plot_rectangle(&p, r)?;
        let p = dir.join(format!("steps_{stem}.png"));
        report::plot_steps(&p, r)?;
    }
    Ok(())
}

fn print_accuracy(a: &Accuracy) {
    eprintln!(
        "\ncalibration (simulated chessboard views → kestrel-calib), errors against the true rig:"
    );
    eprint!("{}", report::calibration_table(&a.cals, false));
    eprintln!("\nTable II — mean absolute deviation from the programmed rectangle (ours / paper):");
    eprint!("{}", report::table2(&a.results, false));
    eprintln!("\nTable III — mean absolute deviation of 50 mm steps (ours / paper):");
    eprint!("{}", report::table3(&a.results, false));
}

fn run_accuracy(a: &RunArgs) -> anyhow::Result<()> {
    let (table, cal) = settings(a.quick, a.seed);
    let (acc, _) = accuracy(&table, &cal, threads(a.threads))?;
    print_accuracy(&acc);
    if let Some(dir) = &a.out {
        create_dir(dir)?;
        accuracy_plots(dir, &acc)?;
        let md = format!(
            "{}\n\n{}\n\n{}",
            report::calibration_table(&acc.cals, true),
            report::table2(&acc.results, true),
            report::table3(&acc.results, true)
        );
        write(&dir.join("accuracy.md"), &md)?;
    }
    if a.json {
        let doc = report::accuracy_json(&acc.results, &acc.cals);
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}

fn run_budget(a: &RunArgs) -> anyhow::Result<()> {
    let (table, cal) = settings(a.quick, a.seed);
    let cals = calibrate(&cal)?;
    let rows = budget(&table, &cals, threads(a.threads), &[])?;
    eprintln!("\nerror budget (converging rig; each source off in turn):");
    eprint!("{}", report::budget_table(&rows, false));
    if let Some(dir) = &a.out {
        create_dir(dir)?;
        for (i, d) in ["2", "4"].iter().enumerate() {
            report::plot_budget(&dir.join(format!("budget_converging_{d}m.png")), &rows, i)?;
        }
        write(&dir.join("budget.md"), &report::budget_table(&rows, true))?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::budget_json(&rows))?
        );
    }
    Ok(())
}

fn timing_run(frames: usize, keep: Option<&Path>, seed: u64) -> anyhow::Result<TimingReport> {
    if frames < 3 * (timing::SETTLE_SETS + 1) {
        anyhow::bail!(
            "--frames: expected at least {} frame sets",
            3 * (timing::SETTLE_SETS + 1)
        );
    }
    let tmp;
    let dir = match keep {
        Some(d) => {
            if std::fs::read_dir(d).is_ok_and(|mut e| e.next().is_some()) {
                anyhow::bail!(
                    "--keep {}: the folder is not empty (its frames would be tracked too); give a new or empty folder",
                    d.display()
                );
            }
            d.to_path_buf()
        }
        None => {
            tmp = std::env::temp_dir().join(format!("kestrel-eval-timing-{}", std::process::id()));
            tmp
        }
    };
    let t0 = Instant::now();
    eprintln!("rendering {frames} frame sets into {}", dir.display());
    let (rig, body) = timing::write_frames(&dir, frames, seed)?;
    eprintln!(
        "rendered in {:.1} s; tracking them through the pipeline",
        t0.elapsed().as_secs_f64()
    );
    let mut clock = WallClock(Instant::now());
    let cpu0 = thread_cpu_s();
    let report = timing::run_timing(&dir, &rig, &body, &mut clock, seed);
    let cpu1 = thread_cpu_s();
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    let mut report = report?;
    if let (Some(a), Some(b)) = (cpu0, cpu1)
        && report.sets > 0
    {
        let per_set_s = (b - a) / report.sets as f64;
        report.cpu_os_pct = Some([per_set_s * 15.0 * 100.0, per_set_s * 30.0 * 100.0]);
    }
    Ok(report)
}

/// CPU time (user + system) this thread has used, seconds (the tracking run is
/// single-threaded and runs on the calling thread); `None` where it cannot be read.
fn thread_cpu_s() -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        use nix::sys::resource::{UsageWho, getrusage};
        let u = getrusage(UsageWho::RUSAGE_THREAD).ok()?;
        let s = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
        Some(s(u.user_time()) + s(u.system_time()))
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

/// The process's peak resident set (Linux `VmHWM`), MB; `None` elsewhere.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn timing_json(t: &TimingReport) -> serde_json::Value {
    serde_json::json!({
        "cpu_pct": t.cpu_pct[0],
        "cpu_pct_by_fps": {"15": t.cpu_pct[0], "30": t.cpu_pct[1]},
        "cpu_os_pct_by_fps": t.cpu_os_pct.map(|c| serde_json::json!({"15": c[0], "30": c[1]})),
        "peak_memory_mb": peak_memory_mb(),
        "sets": t.sets,
        "stages": t.stages.iter().map(|s| serde_json::json!({
            "name": s.name, "paper_row": s.paper_row, "count": s.count,
            "mean_ms": s.mean_ms, "std_ms": s.std_ms, "max_ms": s.max_ms,
        })).collect::<Vec<_>>(),
        "latency_ms": {"mean": t.end_to_end_ms.mean, "max": t.end_to_end_ms.max},
        "processing_latency_ms": {"mean": t.latency_ms.mean, "max": t.latency_ms.max},
        "full_search_retries": {"all_leds": t.full_search_retries[0],
                                "three_leds": t.full_search_retries[1]},
        "paper": {"latency_ms": {"mean": kestrel_eval::paper::LATENCY_MEAN_MS,
                                 "max": kestrel_eval::paper::LATENCY_WORST_MS}},
    })
}

fn print_timing(t: &TimingReport) {
    eprintln!(
        "\nTable I — processing times and delays over {} frame sets (ours / paper):",
        t.sets
    );
    eprint!("{}", report::timing_table(t, false));
    eprint!("{}", report::speed_targets(t).trim_start());
    eprintln!(
        "sets searched again in full after a failed prediction (left out of the ROI rows): {} with all LEDs lit, {} with three",
        t.full_search_retries[0], t.full_search_retries[1]
    );
    eprintln!(
        "processing latency (set handed over → pose out): mean {:.2} ms, max {:.2} ms",
        t.latency_ms.mean, t.latency_ms.max
    );
    let measured = t.cpu_os_pct.map_or(String::new(), |[a, b]| {
        format!("{a:.1} % at 15 FPS, {b:.1} % at 30 FPS measured (thread CPU time); ")
    });
    eprintln!(
        "CPU share of one core: {measured}{:.1} % at 15 FPS, {:.1} % at 30 FPS from the stage clock (per-set processing × frame rate); peak resident memory {} (includes the renderer)",
        t.cpu_pct[0],
        t.cpu_pct[1],
        peak_memory_mb().map_or("n/a".to_string(), |m| format!("{m:.0} MB"))
    );
    eprintln!(
        "end to end (change of the vehicle → command at the vehicle): mean {:.1} ms, max {:.1} ms (paper: {} / {} ms)",
        t.end_to_end_ms.mean,
        t.end_to_end_ms.max,
        kestrel_eval::paper::LATENCY_MEAN_MS,
        kestrel_eval::paper::LATENCY_WORST_MS
    );
}

fn run_timing(a: &TimingArgs) -> anyhow::Result<()> {
    let t = timing_run(a.frames, a.keep.as_deref(), a.seed)?;
    print_timing(&t);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&timing_json(&t))?);
    }
    Ok(())
}

fn run_report(a: &ReportArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let (table, cal) = settings(a.quick, a.seed);
    let n = threads(a.threads);
    create_dir(&a.out)?;
    let (acc, cals) = accuracy(&table, &cal, n)?;
    print_accuracy(&acc);
    accuracy_plots(&a.out, &acc)?;
    let rows = budget(&table, &cals, n, &acc.results)?;
    for (i, d) in ["2", "4"].iter().enumerate() {
        report::plot_budget(&a.out.join(format!("budget_converging_{d}m.png")), &rows, i)?;
    }
    // The flights on the scenarios' own seeds: the figures `kestrel demo` prints.
    let flight_settings = FlightSettings::default();
    let flights = flights(&flight_settings, n)?;
    print_flights(&flights);
    write_flight_figures(&a.out, &flights)?;
    let t = timing_run(a.frames, None, a.seed)?;
    print_timing(&t);
    let command = format!(
        "kestrel eval report --out {}{} --seed {} --frames {}",
        a.out.display(),
        if a.quick { " --quick" } else { "" },
        a.seed,
        a.frames
    );
    let flight_md = flight_report::flight_markdown(&flights, &flight_settings);
    let md = report::markdown_report(
        &acc.results,
        &acc.cals,
        &rows,
        &t,
        &table,
        &flight_md,
        &command,
    );
    write(&a.out.join("report.md"), &md)?;
    eprintln!("eval report done in {:.0} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// Flies every scenario with every estimator, progress on stderr.
fn flights(settings: &FlightSettings, threads: usize) -> anyhow::Result<Vec<FlightRun>> {
    let t0 = Instant::now();
    let jobs = kestrel_eval::flight::jobs(&FlightScenario::ALL, &Estimator::ALL);
    eprintln!("flights: {} runs on {threads} thread(s)", jobs.len());
    let runs = run_flights(
        jobs.as_slice(),
        settings,
        threads,
        &crate::cmd_demo::print_event,
    )
    .into_iter()
    .zip(&jobs)
    .map(|(r, job)| r.with_context(|| format!("flying {}", job.label())))
    .collect::<anyhow::Result<Vec<_>>>()?;
    eprintln!(
        "flew {} runs in {:.1} s",
        runs.len(),
        t0.elapsed().as_secs_f64()
    );
    Ok(runs)
}

fn print_flights(runs: &[FlightRun]) {
    eprintln!(
        "\nFigs. 9–11 — flight, every estimator (ours; the paper's row under each scenario):"
    );
    eprint!("{}", flight_report::flight_table(runs, false));
    eprintln!("{}", flight_report::PAPER_ROW_NOTE);
}

fn write_flight_figures(dir: &Path, runs: &[FlightRun]) -> anyhow::Result<()> {
    for p in flight_report::write_paper_figures(dir, runs)? {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

fn run_flight(a: &FlightArgs) -> anyhow::Result<()> {
    let settings = FlightSettings {
        seconds: a.seconds,
        seed: a.seed,
        gains: crate::cmd_demo::gains(&a.gains)?,
        keep_recording: false,
    };
    settings.validate()?;
    let runs = flights(&settings, threads(a.threads))?;
    print_flights(&runs);
    if let Some(dir) = &a.out {
        create_dir(dir)?;
        write_flight_figures(dir, &runs)?;
        write(
            &dir.join("flight.md"),
            &flight_report::flight_markdown(&runs, &settings),
        )?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&flight_report::flight_json(&runs, &settings))?
        );
    }
    Ok(())
}
