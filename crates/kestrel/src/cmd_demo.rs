//! `kestrel demo`: fly the closed loop on the simulator (frames rendered and tracked for
//! real) with each estimator in each scenario, print a metrics table, write PNG plots
//! like the paper's Figs. 9–11 and the recordings.

use anyhow::Context;
use kestrel_control::metrics::{
    TrackSample, disturbance_metrics, hover_metrics, tracking_rms_m, yaw_rms_deg,
};
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig, Gains,
    VehicleParams, VisionOnlyConfig, VisionOnlyController,
};
use kestrel_sim::scenario::Scenario;
use kestrel_types::FlightController;
use std::path::{Path, PathBuf};

/// What the columns of the demo's table mean (also in README.md and `demo --help`).
pub const COLUMNS: &str = "\
Table columns (one row per scenario × estimator; all from the TRUE vehicle position):
  rms_xy_cm   hover: RMS horizontal distance from the setpoint over 30 s after settling, cm
  rms_z_cm    hover: RMS height error, cm
  p2p_xy_cm   hover: peak-to-peak horizontal error, the larger of the x and y ranges, cm
              (the paper's 'wobble')
  dist_max    disturbance: largest horizontal distance from the setpoint after a push, cm
  recov_s     disturbance: seconds from the push until within 5 cm horizontally, held
              for 1 s (the slowest push)
  traj_cm     trajectory: RMS 3-D distance from the moving setpoint, cm
  yaw_deg     trajectory: RMS yaw error, degrees
  delay_est   vision delay the estimator estimated from the data, ms
  delay_ts    mean capture-to-arrival delay from the message timestamps, ms
Marks: n/a = does not apply to this scenario or estimator; never = the vehicle did not
recover within the run.";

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
    /// Print one JSON document on stdout.
    #[arg(long)]
    json: bool,
}

const SCENARIOS: [&str; 3] = ["hover", "disturbance", "trajectory"];
const ESTIMATORS: [&str; 3] = ["vision-only", "complementary", "ekf"];

fn pick<'a>(arg: &str, all: &[&'a str], what: &str) -> anyhow::Result<Vec<&'a str>> {
    if arg == "all" {
        return Ok(all.to_vec());
    }
    all.iter()
        .find(|s| **s == arg)
        .map(|s| vec![*s])
        .with_context(|| {
            format!(
                "unknown {what} `{arg}`: expected one of {} or all",
                all.join(", ")
            )
        })
}

/// Metrics of one run (`None` where a key does not apply).
#[derive(Debug, Clone, serde::Serialize)]
struct RunMetrics {
    scenario: String,
    estimator: String,
    hover_rms_xy_m: Option<f64>,
    hover_rms_z_m: Option<f64>,
    hover_p2p_xy_m: Option<f64>,
    disturbance_max_m: Option<f64>,
    disturbance_recovery_s: Option<f64>,
    /// Disturbance runs: whether the vehicle recovered after every push (`None` for other
    /// scenarios), so a missing `disturbance_recovery_s` is not ambiguous.
    disturbance_recovered: Option<bool>,
    trajectory_rms_m: Option<f64>,
    yaw_rms_deg: Option<f64>,
    vision_delay_est_ms: Option<f64>,
    /// How the run ended (completed, landed, crashed, left the flight volume).
    end: kestrel_sim::recording::RunEnd,
    /// Mean capture-to-receipt delay from the message timestamps (extra key).
    #[serde(rename = "vision_delay_timestamps_ms")]
    timestamp_delay_ms: Option<f64>,
}

struct Run {
    metrics: RunMetrics,
    samples: Vec<TrackSample>,
}

fn gains_for(estimator: &str, gains: &str) -> anyhow::Result<Gains> {
    Ok(match (gains, estimator) {
        ("paper", _) | ("auto", "vision-only") => Gains::paper(),
        ("tuned", "vision-only") => Gains::tuned_vision_only(),
        ("tuned", _) | ("auto", _) => Gains::tuned(),
        (g, _) => anyhow::bail!("unknown --gains `{g}`: expected auto, paper or tuned"),
    })
}

enum Ctl {
    Vision(Box<VisionOnlyController>),
    Comp(Box<ComplementaryController>),
    Ekf(Box<EkfController>),
}

impl Ctl {
    fn as_dyn(&mut self) -> &mut dyn FlightController {
        match self {
            Ctl::Vision(c) => c.as_mut(),
            Ctl::Comp(c) => c.as_mut(),
            Ctl::Ekf(c) => c.as_mut(),
        }
    }
    fn delays_ms(&self) -> (Option<f64>, Option<f64>) {
        match self {
            Ctl::Vision(c) => (None, c.mean_timestamp_delay_s().map(|d| d * 1e3)),
            Ctl::Comp(c) => (c.estimated_delay_s().map(|d| d * 1e3), None),
            Ctl::Ekf(c) => (
                c.ekf().estimated_delay_s().map(|d| d * 1e3),
                c.ekf().timestamp_delay_s().map(|d| d * 1e3),
            ),
        }
    }
}

fn make_controller(estimator: &str, gains: Gains, vehicle: VehicleParams) -> anyhow::Result<Ctl> {
    Ok(match estimator {
        "vision-only" => Ctl::Vision(Box::new(VisionOnlyController::new(VisionOnlyConfig {
            vehicle,
            gains,
            ..VisionOnlyConfig::default()
        })?)),
        "complementary" => Ctl::Comp(Box::new(ComplementaryController::new(
            ComplementaryConfig {
                vehicle,
                gains,
                ..ComplementaryConfig::default()
            },
        )?)),
        _ => Ctl::Ekf(Box::new(EkfController::new(EkfControllerConfig {
            vehicle,
            gains,
            ..EkfControllerConfig::default()
        })?)),
    })
}

fn fly(scenario_name: &str, estimator: &str, args: &Args, out: &Path) -> anyhow::Result<Run> {
    let mut scenario = Scenario::builtin(scenario_name)
        .with_context(|| format!("loading scenario `{scenario_name}`"))?;
    if let Some(s) = args.seconds {
        anyhow::ensure!(s.is_finite() && s > 0.0, "--seconds must be > 0, got {s}");
        scenario.duration_s = s;
    }
    scenario.recording.every_ticks = 10;
    let mass = scenario.vehicle.total_mass_kg();
    let vehicle = VehicleParams::for_mass(mass);
    let mut ctl = make_controller(estimator, gains_for(estimator, &args.gains)?, vehicle)?;
    let label = format!("{scenario_name}/{estimator}");
    let mut progress = |t: f64| {
        if (t.round() as i64) % 10 == 0 {
            eprintln!("  {label}: {t:.0} s");
        }
    };
    let rec = kestrel_sim::runner::run(&scenario, ctl.as_dyn(), &mut progress)
        .with_context(|| format!("flying {label}"))?;
    let dir = out.join(format!("{scenario_name}_{estimator}"));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, text) in rec.to_files()? {
        std::fs::write(dir.join(name), text)
            .with_context(|| format!("writing {}/{name}", dir.display()))?;
    }
    let samples: Vec<TrackSample> = rec
        .truth
        .iter()
        .map(|t| {
            let t_s = t.t_ns as f64 * 1e-9;
            let sp = scenario.setpoint_at(t_s);
            TrackSample {
                t_s,
                position_m: t.position_m,
                setpoint_m: [sp.position_m.x, sp.position_m.y, sp.position_m.z],
                yaw_rad: t.yaw_pitch_roll_rad[0],
                yaw_setpoint_rad: sp.yaw_rad,
            }
        })
        .collect();
    // Figures only over the flight proper: up to the low-battery landing, the touch-down,
    // the crash or the fly-away that ended the run early.
    use kestrel_sim::recording::RunEnd;
    let run_end = rec.meta.summary.end;
    let end = match run_end {
        RunEnd::Completed => scenario.duration_s,
        RunEnd::Landed {
            battery_land_s: Some(b),
            ..
        } => b,
        RunEnd::Landed { t_s, .. }
        | RunEnd::Crashed { t_s, .. }
        | RunEnd::LeftFlightVolume { t_s, .. } => t_s,
    }
    .min(scenario.duration_s);
    if run_end != RunEnd::Completed {
        eprintln!("  {label}: the run ended early: {run_end}; figures up to {end:.1} s");
    }
    let settle = (end / 8.0).min(5.0);
    let (est_delay, ts_delay) = ctl.delays_ms();
    if let Ctl::Ekf(c) = &ctl {
        let [ok, gated, stale] = c.ekf().fusion_counts();
        eprintln!("  {label}: EKF fused {ok} poses, gated {gated}, out of window {stale}");
    }
    let mut m = RunMetrics {
        scenario: scenario_name.to_string(),
        estimator: estimator.to_string(),
        hover_rms_xy_m: None,
        hover_rms_z_m: None,
        hover_p2p_xy_m: None,
        disturbance_max_m: None,
        disturbance_recovery_s: None,
        disturbance_recovered: None,
        trajectory_rms_m: None,
        yaw_rms_deg: None,
        vision_delay_est_ms: est_delay,
        end: run_end,
        timestamp_delay_ms: ts_delay,
    };
    match scenario_name {
        "hover" => {
            if let Some(h) = hover_metrics(&samples, settle, (settle + 30.0).min(end)) {
                m.hover_rms_xy_m = Some(h.rms_xy_m);
                m.hover_rms_z_m = Some(h.rms_z_m);
                m.hover_p2p_xy_m = Some(h.p2p_xy_m);
            }
        }
        "disturbance" => {
            let pushes: Vec<f64> = scenario
                .pushes
                .iter()
                .map(|p| p.t_s)
                .filter(|t| *t < end)
                .collect();
            let mut max_m: Option<f64> = None;
            let mut rec_s: Option<Option<f64>> = None;
            for (i, t0) in pushes.iter().enumerate() {
                let t1 = pushes.get(i + 1).copied().unwrap_or(end);
                if let Some(d) = disturbance_metrics(&samples, *t0, t1, 0.05, 1.0) {
                    max_m = Some(max_m.map_or(d.max_m, |x| x.max(d.max_m)));
                    rec_s = Some(match (rec_s, d.recovery_s) {
                        (None, r) => r,
                        (Some(Some(a)), Some(b)) => Some(a.max(b)),
                        _ => None,
                    });
                }
            }
            m.disturbance_max_m = max_m;
            m.disturbance_recovered = rec_s.map(|r| r.is_some());
            m.disturbance_recovery_s = rec_s.flatten();
        }
        _ => {
            m.trajectory_rms_m = tracking_rms_m(&samples, settle, end);
            m.yaw_rms_deg = yaw_rms_deg(&samples, settle, end);
        }
    }
    Ok(Run {
        metrics: m,
        samples,
    })
}

/// A figure, or `n/a` where it does not apply (see [`COLUMNS`]).
fn fmt_opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("n/a".to_string(), |x| format!("{:.*}", digits, x * scale))
}

/// Runs `kestrel demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let scenarios = pick(&args.scenario, &SCENARIOS, "scenario")?;
    let estimators = pick(&args.estimator, &ESTIMATORS, "estimator")?;
    gains_for("ekf", &args.gains)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let jobs: Vec<(&str, &str)> = scenarios
        .iter()
        .flat_map(|s| estimators.iter().map(move |e| (*s, *e)))
        .collect();
    eprintln!(
        "kestrel demo: {} run(s) → {}",
        jobs.len(),
        args.out.display()
    );
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(usize, anyhow::Result<Run>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some((s, e)) = jobs.get(i) else { break };
                        eprintln!("  {s}/{e}: start");
                        out.push((i, fly(s, e, &args, &args.out)));
                        eprintln!("  {s}/{e}: done");
                    }
                    out
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut runs: Vec<Option<Run>> = (0..jobs.len()).map(|_| None).collect();
    for (i, r) in results {
        runs[i] = Some(r?);
    }
    let runs: Vec<Run> = runs.into_iter().flatten().collect();
    anyhow::ensure!(runs.len() == jobs.len(), "a demo worker thread failed");

    eprintln!(
        "\n{:<12} {:<14} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}",
        "scenario",
        "estimator",
        "rms_xy_cm",
        "rms_z_cm",
        "p2p_xy_cm",
        "dist_max",
        "recov_s",
        "traj_cm",
        "yaw_deg",
        "delay_est",
        "delay_ts"
    );
    for r in &runs {
        let m = &r.metrics;
        eprintln!(
            "{:<12} {:<14} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}",
            m.scenario,
            m.estimator,
            fmt_opt(m.hover_rms_xy_m, 100.0, 2),
            fmt_opt(m.hover_rms_z_m, 100.0, 2),
            fmt_opt(m.hover_p2p_xy_m, 100.0, 2),
            fmt_opt(m.disturbance_max_m, 100.0, 1),
            match m.disturbance_recovered {
                Some(false) => "never".to_string(),
                _ => fmt_opt(m.disturbance_recovery_s, 1.0, 2),
            },
            fmt_opt(m.trajectory_rms_m, 100.0, 2),
            fmt_opt(m.yaw_rms_deg, 1.0, 2),
            fmt_opt(m.vision_delay_est_ms, 1.0, 1),
            fmt_opt(m.timestamp_delay_ms, 1.0, 1),
        );
    }
    eprintln!("{COLUMNS}");

    for s in &scenarios {
        let series: Vec<(&str, &[TrackSample])> = runs
            .iter()
            .filter(|r| r.metrics.scenario == *s)
            .map(|r| (r.metrics.estimator.as_str(), r.samples.as_slice()))
            .collect();
        let path = args.out.join(format!("{s}.png"));
        plot::plot_scenario(&path, s, &series)
            .with_context(|| format!("plotting {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }

    if args.json {
        let doc =
            serde_json::json!({ "runs": runs.iter().map(|r| &r.metrics).collect::<Vec<_>>() });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}

mod plot {
    //! PNG plots: x, y, z, yaw against the setpoint over time, all estimators on one chart.
    use kestrel_control::metrics::TrackSample;
    use plotters::prelude::*;
    use std::path::Path;

    fn font_loaded() -> bool {
        static LOADED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *LOADED.get_or_init(|| {
            for p in [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            ] {
                if let Ok(bytes) = std::fs::read(p) {
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                        .is_ok()
                    {
                        return true;
                    }
                }
            }
            false
        })
    }

    /// Writes a 4-panel PNG (x, y, z in m; yaw in degrees) for one scenario.
    pub fn plot_scenario(
        path: &Path,
        scenario: &str,
        series: &[(&str, &[TrackSample])],
    ) -> anyhow::Result<()> {
        let text = font_loaded();
        let root = BitMapBackend::new(path, (1200, 1000)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((4, 1));
        let colours = [RED, BLUE, RGBColor(0, 150, 0), MAGENTA];
        let names = ["x [m]", "y [m]", "z [m] (down)", "yaw [deg]"];
        for (axis, area) in panels.iter().enumerate() {
            let val = |s: &TrackSample, sp: bool| -> f64 {
                if axis < 3 {
                    if sp {
                        s.setpoint_m[axis]
                    } else {
                        s.position_m[axis]
                    }
                } else if sp {
                    s.yaw_setpoint_rad.to_degrees()
                } else {
                    s.yaw_rad.to_degrees()
                }
            };
            let (mut lo, mut hi, mut t_end) = (f64::INFINITY, f64::NEG_INFINITY, 1.0f64);
            for (_, ss) in series {
                for s in ss.iter() {
                    for v in [val(s, false), val(s, true)] {
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                    t_end = t_end.max(s.t_s);
                }
            }
            if !lo.is_finite() {
                continue;
            }
            let pad = ((hi - lo) * 0.1).max(if axis < 3 { 0.02 } else { 1.0 });
            // The legend sits in the top panel, in headroom kept free of data.
            let legend_room = if axis == 0 && text {
                0.6 * (hi - lo + 2.0 * pad)
            } else {
                0.0
            };
            let last = axis == panels.len() - 1;
            let mut b = ChartBuilder::on(area);
            b.margin(8);
            if text {
                // Only the bottom panel carries the time label, with room below its ticks.
                b.x_label_area_size(if last { 45 } else { 25 })
                    .y_label_area_size(60);
                if axis == 0 {
                    b.caption(
                        format!(
                            "kestrel demo: {scenario} — the vehicle's true position (from the \
                             simulator) against the setpoint"
                        ),
                        ("sans-serif", 18),
                    );
                }
            }
            let mut chart =
                b.build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad + legend_room))?;
            if text {
                let mut mesh = chart.configure_mesh();
                mesh.y_desc(names[axis]);
                if last {
                    mesh.x_desc("t [s]");
                }
                mesh.draw()?;
            }
            if let Some((_, ss)) = series.first() {
                let sp = chart.draw_series(LineSeries::new(
                    ss.iter().map(|s| (s.t_s, val(s, true))),
                    BLACK.stroke_width(2),
                ))?;
                if text {
                    sp.label("setpoint")
                        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
                }
            }
            for (i, (name, ss)) in series.iter().enumerate() {
                let c = colours[i % colours.len()];
                let line = chart.draw_series(LineSeries::new(
                    ss.iter().map(|s| (s.t_s, val(s, false))),
                    c,
                ))?;
                if text {
                    line.label(format!("{name}: true position"))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
                }
            }
            if text && axis == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    }
}
