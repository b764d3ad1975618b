//! The flight experiments' tables (the demo's terminal table; ours beside the paper's in
//! text and Markdown), the `eval flight --json` document and the PNG plots (the demo's
//! four panels per scenario; Figs. 9–11 as the paper draws them).

use crate::EvalError;
use crate::flight::{FlightRun, FlightScenario, FlightSettings};
use crate::flight_metrics::{FlightMetrics, HOVER_WINDOW_S, RECOVERY_HOLD_S, RECOVERY_THRESHOLD_M};
use crate::paper;
use crate::report::{font_loaded, plot_err, table};
use kestrel_control::metrics::TrackSample;
use plotters::prelude::*;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// What the columns of the flight tables mean (`kestrel demo --help`, README.md).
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

/// The column names of the flight tables, after `scenario` and `estimator`.
pub const FIGURE_COLUMNS: [&str; 9] = [
    "rms_xy_cm",
    "rms_z_cm",
    "p2p_xy_cm",
    "dist_max",
    "recov_s",
    "traj_cm",
    "yaw_deg",
    "delay_est",
    "delay_ts",
];

/// A figure scaled and rounded, or `n/a` where it does not apply (see [`COLUMNS`]).
fn cell(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("n/a".to_string(), |x| format!("{:.*}", digits, x * scale))
}

/// The nine figures of a run as the tables print them (cm, s, degrees, ms), in the order
/// of [`FIGURE_COLUMNS`].
pub fn figure_cells(m: &FlightMetrics) -> [String; 9] {
    [
        cell(m.hover_rms_xy_m, 100.0, 2),
        cell(m.hover_rms_z_m, 100.0, 2),
        cell(m.hover_p2p_xy_m, 100.0, 2),
        cell(m.disturbance_max_m, 100.0, 1),
        match m.disturbance_recovered {
            Some(false) => "never".to_string(),
            _ => cell(m.disturbance_recovery_s, 1.0, 2),
        },
        cell(m.trajectory_rms_m, 100.0, 2),
        cell(m.yaw_rms_deg, 1.0, 2),
        cell(m.vision_delay_est_ms, 1.0, 1),
        cell(m.timestamp_delay_ms, 1.0, 1),
    ]
}

/// `kestrel demo`'s terminal table: a header and one line per run, fixed widths.
pub fn demo_table(runs: &[&FlightMetrics]) -> String {
    let line = |c: [&str; 11]| {
        format!(
            "{:<12} {:<14} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}\n",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10]
        )
    };
    let mut header = ["scenario", "estimator", "", "", "", "", "", "", "", "", ""];
    header[2..].copy_from_slice(&FIGURE_COLUMNS);
    let mut out = line(header);
    for m in runs {
        let f = figure_cells(m);
        out.push_str(&line([
            &m.scenario,
            &m.estimator,
            &f[0],
            &f[1],
            &f[2],
            &f[3],
            &f[4],
            &f[5],
            &f[6],
            &f[7],
            &f[8],
        ]));
    }
    out
}

/// The paper's figures for a scenario's row, where it gives them (`–` where it does not),
/// in the order of [`FIGURE_COLUMNS`]; sources in [`crate::paper`].
pub fn paper_cells(kind: FlightScenario) -> [String; 9] {
    let none = || "–".to_string();
    let mut c: [String; 9] = std::array::from_fn(|_| none());
    match kind {
        FlightScenario::Hover => {
            c[2] = format!(
                "≈ {:.0} (±{:.0})",
                paper::HOVER_P2P_XY_M * 100.0,
                paper::HOVER_AMPLITUDE_M * 100.0
            );
        }
        FlightScenario::Disturbance => {
            c[4] = format!("≤ {:.0}", paper::DISTURBANCE_RECOVERY_MAX_S);
        }
        FlightScenario::Trajectory => {}
    }
    c[8] = format!("{:.1}", paper::CAPTURE_TO_VEHICLE_MS);
    c
}

/// The flight table, ours beside the paper's: one row per run, and after each scenario's
/// runs the paper's row (`paper (Fig. 9)` …). Aligned text or GitHub Markdown.
pub fn flight_table(runs: &[FlightRun], markdown: bool) -> String {
    let mut rows: Vec<Vec<String>> = Vec::new();
    for kind in FlightScenario::ALL {
        let of_kind: Vec<&FlightRun> = runs.iter().filter(|r| r.job.scenario == kind).collect();
        if of_kind.is_empty() {
            continue;
        }
        for r in of_kind {
            let mut row = vec![r.metrics.scenario.clone(), r.metrics.estimator.clone()];
            row.extend(figure_cells(&r.metrics));
            rows.push(row);
        }
        let mut row = vec![
            kind.name().to_string(),
            format!("paper ({})", kind.paper_figure()),
        ];
        row.extend(paper_cells(kind));
        rows.push(row);
    }
    let mut header = vec!["scenario", "estimator"];
    header.extend(FIGURE_COLUMNS);
    table(&header, &rows, markdown)
}

/// The legend printed under the flight table of `eval flight` and the report.
pub const PAPER_ROW_NOTE: &str = "\
paper rows: Fig. 9's oscillation 'with an amplitude of ≈ 15 cm' (§V-C) is ≈ 30 cm
peak to peak; Fig. 10's large push 'could be compensated within 5 s' (§V-C); delay_ts
from Table I: the 86.9 ms camera delay less its 33 ms mean wait for the frame (§IV-A),
plus half the 55.1 ms round trip = 81.5 ms. – : the paper gives no figure.";

/// The `eval flight --json` document (keys documented in `docs/eval/README.md`): each
/// run's object is `kestrel demo --json`'s, with the paper's figures for its scenario
/// under `paper` (`null` where the paper gives none).
pub fn flight_json(runs: &[FlightRun], settings: &FlightSettings) -> Value {
    let runs: Vec<Value> = runs
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(&r.metrics).unwrap_or(Value::Null);
            let kind = r.job.scenario;
            let hover = kind == FlightScenario::Hover;
            let dist = kind == FlightScenario::Disturbance;
            if let Value::Object(map) = &mut v {
                map.insert(
                    "paper".to_string(),
                    json!({
                        "figure": kind.paper_figure(),
                        "hover_amplitude_m": hover.then_some(paper::HOVER_AMPLITUDE_M),
                        "hover_p2p_xy_m": hover.then_some(paper::HOVER_P2P_XY_M),
                        "disturbance_recovery_max_s":
                            dist.then_some(paper::DISTURBANCE_RECOVERY_MAX_S),
                        "vision_delay_timestamps_ms": paper::CAPTURE_TO_VEHICLE_MS,
                    }),
                );
            }
            v
        })
        .collect();
    json!({
        "runs": runs,
        "settings": {
            "gains": settings.gains.name(),
            "seed": settings.seed,
            "seconds": settings.seconds,
        },
    })
}

/// One panel of a flight plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotAxis {
    /// World x, m.
    X,
    /// World y, m.
    Y,
    /// World z (down), m.
    Z,
    /// Yaw, degrees.
    Yaw,
}

impl PlotAxis {
    fn label(self) -> &'static str {
        match self {
            PlotAxis::X => "x [m]",
            PlotAxis::Y => "y [m]",
            PlotAxis::Z => "z [m] (down)",
            PlotAxis::Yaw => "yaw [deg]",
        }
    }

    fn value(self, s: &TrackSample, setpoint: bool) -> f64 {
        let pick = |i: usize| {
            if setpoint {
                s.setpoint_m[i]
            } else {
                s.position_m[i]
            }
        };
        match self {
            PlotAxis::X => pick(0),
            PlotAxis::Y => pick(1),
            PlotAxis::Z => pick(2),
            PlotAxis::Yaw => if setpoint {
                s.yaw_setpoint_rad
            } else {
                s.yaw_rad
            }
            .to_degrees(),
        }
    }

    fn is_position(self) -> bool {
        self != PlotAxis::Yaw
    }
}

/// The panels the paper's figure of `kind` shows: Fig. 9 x, y, z; Fig. 10 x and y;
/// Fig. 11 x and yaw.
pub fn paper_axes(kind: FlightScenario) -> &'static [PlotAxis] {
    match kind {
        FlightScenario::Hover => &[PlotAxis::X, PlotAxis::Y, PlotAxis::Z],
        FlightScenario::Disturbance => &[PlotAxis::X, PlotAxis::Y],
        FlightScenario::Trajectory => &[PlotAxis::X, PlotAxis::Yaw],
    }
}

/// The file name of the paper-style figure of `kind` (`fig9_hover.png` …).
pub fn figure_file(kind: FlightScenario) -> String {
    let number = kind.paper_figure().trim_start_matches("Fig. ");
    format!("fig{number}_{}.png", kind.name())
}

/// `kestrel demo`'s plot of one scenario: x, y, z (m) and yaw (degrees) of the true
/// vehicle against the setpoint over time, every estimator on one chart.
pub fn plot_demo(
    path: &Path,
    scenario: &str,
    series: &[(&str, &[TrackSample])],
) -> Result<(), EvalError> {
    plot_panels(
        path,
        (1200, 1000),
        &format!(
            "kestrel demo: {scenario} — the vehicle's true position (from the simulator) \
             against the setpoint"
        ),
        &[PlotAxis::X, PlotAxis::Y, PlotAxis::Z, PlotAxis::Yaw],
        series,
        &[],
    )
}

/// The paper-style figure of `kind` ([`paper_axes`]) from `runs` of that scenario, every
/// estimator on one chart, the pushes marked; written to `path`.
pub fn plot_paper_figure(
    path: &Path,
    kind: FlightScenario,
    runs: &[&FlightRun],
) -> Result<(), EvalError> {
    let series: Vec<(&str, &[TrackSample])> = runs
        .iter()
        .map(|r| (r.job.estimator.name(), r.samples.as_slice()))
        .collect();
    let pushes: Vec<f64> = runs
        .first()
        .map(|r| r.push_times_s.clone())
        .unwrap_or_default();
    let axes = paper_axes(kind);
    let what = match kind {
        FlightScenario::Hover => "stationary hovering",
        FlightScenario::Disturbance => "disturbances of x- and y-position",
        FlightScenario::Trajectory => "following trajectories for x and yaw",
    };
    plot_panels(
        path,
        (1100, 40 + 240 * axes.len() as u32),
        &format!(
            "{} ({what}), simulated: true position against the setpoint",
            kind.paper_figure()
        ),
        axes,
        &series,
        &pushes,
    )
}

/// Writes the paper-style figure of every scenario `runs` holds into `dir`; returns the
/// paths written.
pub fn write_paper_figures(dir: &Path, runs: &[FlightRun]) -> Result<Vec<PathBuf>, EvalError> {
    let mut written = Vec::new();
    for kind in FlightScenario::ALL {
        let of_kind: Vec<&FlightRun> = runs.iter().filter(|r| r.job.scenario == kind).collect();
        if of_kind.is_empty() {
            continue;
        }
        let path = dir.join(figure_file(kind));
        plot_paper_figure(&path, kind, &of_kind)?;
        written.push(path);
    }
    Ok(written)
}

fn plot_panels(
    path: &Path,
    size: (u32, u32),
    caption: &str,
    axes: &[PlotAxis],
    series: &[(&str, &[TrackSample])],
    pushes_s: &[f64],
) -> Result<(), EvalError> {
    draw_panels(path, size, caption, axes, series, pushes_s).map_err(|e| plot_err(path, e))
}

fn draw_panels(
    path: &Path,
    size: (u32, u32),
    caption: &str,
    axes: &[PlotAxis],
    series: &[(&str, &[TrackSample])],
    pushes_s: &[f64],
) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_loaded();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((axes.len(), 1));
    let colours = [RED, BLUE, RGBColor(0, 150, 0), MAGENTA];
    for (i, (area, axis)) in panels.iter().zip(axes).enumerate() {
        let (mut lo, mut hi, mut t_end) = (f64::INFINITY, f64::NEG_INFINITY, 1.0f64);
        for (_, ss) in series {
            for s in ss.iter() {
                for v in [axis.value(s, false), axis.value(s, true)] {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
                t_end = t_end.max(s.t_s);
            }
        }
        if !lo.is_finite() {
            continue;
        }
        let pad = ((hi - lo) * 0.1).max(if axis.is_position() { 0.02 } else { 1.0 });
        // The legend sits in the top panel, in headroom kept free of data.
        let legend_room = if i == 0 && text {
            0.6 * (hi - lo + 2.0 * pad)
        } else {
            0.0
        };
        let last = i == panels.len() - 1;
        let mut b = ChartBuilder::on(area);
        b.margin(8);
        if text {
            // Only the bottom panel carries the time label, with room below its ticks.
            b.x_label_area_size(if last { 45 } else { 25 })
                .y_label_area_size(60);
            if i == 0 {
                b.caption(caption, ("sans-serif", 18));
            }
        }
        let (y0, y1) = (lo - pad, hi + pad + legend_room);
        let mut chart = b.build_cartesian_2d(0.0..t_end, y0..y1)?;
        if text {
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(axis.label());
            if last {
                mesh.x_desc("t [s]");
            }
            mesh.draw()?;
        }
        if let Some((_, ss)) = series.first() {
            let sp = chart.draw_series(LineSeries::new(
                ss.iter().map(|s| (s.t_s, axis.value(s, true))),
                BLACK.stroke_width(2),
            ))?;
            if text {
                sp.label("setpoint")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            }
        }
        for (k, (name, ss)) in series.iter().enumerate() {
            let c = colours[k % colours.len()];
            let line = chart.draw_series(LineSeries::new(
                ss.iter().map(|s| (s.t_s, axis.value(s, false))),
                c,
            ))?;
            if text {
                line.label(format!("{name}: true position"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            }
        }
        let grey = RGBColor(120, 120, 120);
        for (k, t) in pushes_s.iter().filter(|t| **t <= t_end).enumerate() {
            let mark = chart.draw_series(LineSeries::new(
                vec![(*t, y0), (*t, hi + pad)],
                grey.stroke_width(1),
            ))?;
            if text && i == 0 && k == 0 {
                mark.label("push")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            }
        }
        if text && i == 0 {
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

fn run_of<'a>(
    runs: &'a [FlightRun],
    kind: FlightScenario,
    estimator: &str,
) -> Option<&'a FlightRun> {
    runs.iter()
        .find(|r| r.job.scenario == kind && r.job.estimator.name() == estimator)
}

/// The flight section of the report (Markdown): set-up, the table ours beside the
/// paper's, the figures (written beside it by [`write_paper_figures`]) and findings
/// computed from the runs.
pub fn flight_markdown(runs: &[FlightRun], settings: &FlightSettings) -> String {
    let mut s = String::from("## Figs. 9–11 — flight: hover, disturbances, trajectory (§V-C)\n\n");
    s.push_str(&format!(
        "The closed loop on the simulator, as `kestrel demo` flies it (the same code and, \
         for the same seed, the same numbers): the vehicle (6-DOF dynamics, motor lag, \
         drag, sagging battery, gusts of 0.08 N), its IMU and low-level attitude loop with \
         the drifting attitude bias, two free-running webcams rendered (`webcam` model; \
         the second capturing a quarter frame, 16.7 ms, after the first) and tracked by \
         the real tracker at 15 FPS (each camera's views at its own capture time), the \
         pose sent to the vehicle with Table I's delays once the later camera's frame \
         is in. \
         Each scenario is flown with each on-board estimator: `vision-only` (§V-A, the \
         paper's PID gains), `complementary` (§V-B, Fig. 8) and `ekf` (ours, a \
         delayed-fusion EKF) — the IMU-fused two with tuned gains{}. Every figure is \
         measured on the simulator's *true* vehicle position, not on what the tracker saw. \
         Seeds: {}.\n\n",
        match settings.gains {
            crate::flight::GainsChoice::Auto => String::new(),
            g => format!(" (here: `--gains {}`)", g.name()),
        },
        match settings.seed {
            Some(seed) => format!("{seed} for every scenario"),
            None => "each scenario's own (hover 1, disturbance 2, trajectory 3)".to_string(),
        },
    ));
    s.push_str(&format!(
        "- Hover (Fig. 9): hold the start pose; RMS and peak-to-peak over {HOVER_WINDOW_S:.0} s \
           after settling.\n\
         - Disturbances (Fig. 10): 2 N × 0.2 s pushes along x at 10 s and along y at 25 s \
           (the paper's came at 12.5 s along x and 3.5 s along y, of a size it does not \
           give); recovered = back within {:.0} cm horizontally and held for {RECOVERY_HOLD_S:.0} s, \
           the slower push counts.\n\
         - Trajectory (Fig. 11): a ramp of 0.8 m along x and back, then a 90° turn and back.\n\n",
        RECOVERY_THRESHOLD_M * 100.0
    ));
    s.push_str(
        "The paper does not say which controller flew its Figs. 9–11; its §V-C follows the \
         complementary filter of §V-B, so the `complementary` rows are the closest \
         counterpart, `vision-only` is §V-A's controller. Its only numbers: Fig. 9's \
         oscillation \"with an amplitude of ≈ 15 cm\" (≈ 30 cm peak to peak), Fig. 10's \
         large push \"compensated within 5 s\", and the delays of Table I (capture → vehicle \
         86.9 − 33 + 55.1 / 2 = 81.5 ms: the camera delay less its mean wait for the frame, \
         plus half the round trip). `–`: the paper gives no figure; `n/a`: the figure does \
         not apply; `never`: not recovered within the run.\n\n",
    );
    s.push_str(&flight_table(runs, true));
    s.push('\n');
    for kind in FlightScenario::ALL {
        if runs.iter().any(|r| r.job.scenario == kind) {
            s.push_str(&format!(
                "![{} {}]({}) ",
                kind.paper_figure(),
                kind.name(),
                figure_file(kind)
            ));
        }
    }
    s.push('\n');
    s.push_str(&flight_findings(runs));
    s
}

/// Findings about the flights, every figure taken from the runs.
fn flight_findings(runs: &[FlightRun]) -> String {
    let mut s = String::from("\n### Flight findings\n\n");
    let cm = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.1}", v * 100.0));
    let hover = |e: &str| run_of(runs, FlightScenario::Hover, e).map(|r| &r.metrics);
    if let Some(vo) = hover("vision-only") {
        let p2p = vo.hover_p2p_xy_m;
        s.push_str(&format!(
            "- Hover, vision-only with the paper's gains: a wobble of {} cm peak to peak \
             (RMS {} cm), {} the paper's ≈ {:.0} cm (an amplitude of ≈ {:.0} cm).",
            cm(p2p),
            cm(vo.hover_rms_xy_m),
            match p2p {
                Some(p) if p <= paper::HOVER_P2P_XY_M => "within",
                Some(_) => "**larger than**",
                None => "n/a against",
            },
            paper::HOVER_P2P_XY_M * 100.0,
            paper::HOVER_AMPLITUDE_M * 100.0,
        ));
        let fused: Vec<String> = ["complementary", "ekf"]
            .iter()
            .filter_map(|e| {
                let m = hover(e)?;
                Some(format!(
                    "{e} {} cm (RMS {} cm)",
                    cm(m.hover_p2p_xy_m),
                    cm(m.hover_rms_xy_m)
                ))
            })
            .collect();
        if !fused.is_empty() {
            s.push_str(&format!(" With the IMU fused in: {}.", fused.join(", ")));
        }
        s.push('\n');
    }
    let dist: Vec<&FlightMetrics> = runs
        .iter()
        .filter(|r| r.job.scenario == FlightScenario::Disturbance)
        .map(|r| &r.metrics)
        .collect();
    if !dist.is_empty() {
        let parts: Vec<String> = dist
            .iter()
            .map(|m| {
                let rec = match (m.disturbance_recovered, m.disturbance_recovery_s) {
                    (Some(true), Some(t)) => format!(
                        "recovered in {t:.1} s ({})",
                        if t <= paper::DISTURBANCE_RECOVERY_MAX_S {
                            "within the paper's 5 s"
                        } else {
                            "**slower than the paper's 5 s**"
                        }
                    ),
                    (Some(false), _) => format!(
                        "**never** back within {:.0} cm for {RECOVERY_HOLD_S:.0} s",
                        RECOVERY_THRESHOLD_M * 100.0
                    ),
                    _ => "n/a".to_string(),
                };
                format!(
                    "{} pushed {} cm away, {rec}",
                    m.estimator,
                    cm(m.disturbance_max_m)
                )
            })
            .collect();
        s.push_str(&format!("- Disturbances: {}.", parts.join("; ")));
        let never = dist
            .iter()
            .any(|m| m.estimator == "vision-only" && m.disturbance_recovered == Some(false));
        let wobble_m = run_of(runs, FlightScenario::Hover, "vision-only")
            .and_then(|r| r.metrics.hover_rms_xy_m)
            .filter(|w| *w > RECOVERY_THRESHOLD_M);
        if let (true, Some(w)) = (never, wobble_m) {
            s.push_str(&format!(
                " Vision-only's hover wobble alone (RMS {} cm) exceeds the {:.0} cm \
                 recovery band.",
                cm(Some(w)),
                RECOVERY_THRESHOLD_M * 100.0
            ));
        }
        s.push('\n');
    }
    let traj: Vec<String> = runs
        .iter()
        .filter(|r| r.job.scenario == FlightScenario::Trajectory)
        .map(|r| {
            format!(
                "{} {} cm, {}°",
                r.metrics.estimator,
                cm(r.metrics.trajectory_rms_m),
                r.metrics
                    .yaw_rms_deg
                    .map_or("n/a".to_string(), |v| format!("{v:.2}"))
            )
        })
        .collect();
    if !traj.is_empty() {
        s.push_str(&format!(
            "- Trajectory (RMS distance from the moving setpoint, RMS yaw error): {}. The \
             paper gives no number for Fig. 11; its yaw graph is smoother than x because the \
             IMU controls the yaw rate at 1 kHz and the position controller only corrects \
             drift (§V-C), as the simulated low-level loop does here.\n",
            traj.join("; ")
        ));
    }
    let ts: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.metrics.timestamp_delay_ms)
        .collect();
    let est: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.metrics.vision_delay_est_ms)
        .collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if v.is_empty() {
            "n/a".to_string()
        } else {
            format!("{lo:.1}–{hi:.1} ms")
        }
    };
    s.push_str(&format!(
        "- Delays: capture → vehicle from the message timestamps {}, estimated from the data \
         {} (Table I's: {:.1} ms).\n",
        range(&ts),
        range(&est),
        paper::CAPTURE_TO_VEHICLE_MS
    ));
    for r in runs.iter().filter(|r| r.ended_early()) {
        s.push_str(&format!(
            "- {}: the run ended early ({}); its figures stop at {:.1} s.\n",
            r.job.label(),
            r.metrics.end,
            r.figures_end_s
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::flight::{Estimator, FlightJob};
    use kestrel_sim::recording::RunEnd;

    fn metrics(scenario: &str, estimator: &str) -> FlightMetrics {
        FlightMetrics {
            scenario: scenario.to_string(),
            estimator: estimator.to_string(),
            hover_rms_xy_m: None,
            hover_rms_z_m: None,
            hover_p2p_xy_m: None,
            disturbance_max_m: None,
            disturbance_recovery_s: None,
            disturbance_recovered: None,
            trajectory_rms_m: None,
            yaw_rms_deg: None,
            vision_delay_est_ms: None,
            end: RunEnd::Completed,
            timestamp_delay_ms: None,
        }
    }

    fn run(kind: FlightScenario, estimator: Estimator, m: FlightMetrics) -> FlightRun {
        FlightRun {
            job: FlightJob {
                scenario: kind,
                estimator,
            },
            metrics: m,
            samples: Vec::new(),
            figures_end_s: 40.0,
            push_times_s: Vec::new(),
            ekf_fusion_counts: None,
            recording: None,
        }
    }

    #[test]
    fn the_demo_table_keeps_its_layout() {
        let mut m = metrics("hover", "ekf");
        m.hover_rms_xy_m = Some(0.0141);
        m.hover_rms_z_m = Some(0.0077);
        m.hover_p2p_xy_m = Some(0.0472);
        m.vision_delay_est_ms = Some(92.94);
        m.timestamp_delay_ms = Some(87.27);
        let mut d = metrics("disturbance", "vision-only");
        d.disturbance_max_m = Some(0.46);
        d.disturbance_recovered = Some(false);
        let t = demo_table(&[&m, &d]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(
            lines[0],
            "scenario     estimator      rms_xy_cm rms_z_cm p2p_xy_cm  dist_max   recov_s   traj_cm  yaw_deg delay_est  delay_ts"
        );
        assert_eq!(
            lines[1],
            "hover        ekf                 1.41     0.77      4.72       n/a       n/a       n/a      n/a      92.9      87.3"
        );
        assert_eq!(
            lines[2],
            "disturbance  vision-only          n/a      n/a       n/a      46.0     never       n/a      n/a       n/a       n/a"
        );
    }

    #[test]
    fn the_flight_table_puts_the_papers_row_under_each_scenario() {
        let mut h = metrics("hover", "vision-only");
        h.hover_p2p_xy_m = Some(0.2611);
        let mut d = metrics("disturbance", "ekf");
        d.disturbance_recovery_s = Some(0.62);
        d.disturbance_recovered = Some(true);
        let runs = [
            run(FlightScenario::Hover, Estimator::VisionOnly, h),
            run(FlightScenario::Disturbance, Estimator::Ekf, d),
        ];
        let md = flight_table(&runs, true);
        let lines: Vec<&str> = md.lines().collect();
        assert!(
            lines[0].starts_with("| scenario | estimator | rms_xy_cm |"),
            "{md}"
        );
        assert!(
            lines[2].starts_with("| hover | vision-only | n/a | n/a | 26.11 |"),
            "{md}"
        );
        assert!(
            lines[3].starts_with("| hover | paper (Fig. 9) | – | – | ≈ 30 (±15) |"),
            "{md}"
        );
        assert!(lines[3].ends_with("| 81.5 |"), "{md}");
        assert!(lines[5].contains("| paper (Fig. 10) |") && lines[5].contains("| ≤ 5 |"));
        assert_eq!(lines.len(), 6);
        let text = flight_table(&runs, false);
        assert!(text.contains("paper (Fig. 9)") && !text.contains('|'));
    }

    #[test]
    fn the_json_carries_the_demo_keys_and_the_papers() {
        let mut h = metrics("hover", "ekf");
        h.hover_rms_xy_m = Some(0.014);
        let runs = [run(FlightScenario::Hover, Estimator::Ekf, h.clone())];
        let doc = flight_json(&runs, &FlightSettings::default());
        let r = &doc["runs"][0];
        let demo = serde_json::to_value(&h).unwrap();
        for (k, v) in demo.as_object().unwrap() {
            assert_eq!(&r[k], v, "{k}");
        }
        assert_eq!(r["paper"]["hover_p2p_xy_m"], 0.3);
        assert_eq!(r["paper"]["figure"], "Fig. 9");
        assert!(r["paper"]["disturbance_recovery_max_s"].is_null());
        assert_eq!(doc["settings"]["gains"], "auto");
        assert!(doc["settings"]["seed"].is_null());
    }

    #[test]
    fn figures_are_named_after_the_papers() {
        assert_eq!(figure_file(FlightScenario::Hover), "fig9_hover.png");
        assert_eq!(
            figure_file(FlightScenario::Trajectory),
            "fig11_trajectory.png"
        );
        assert_eq!(
            paper_axes(FlightScenario::Disturbance),
            &[PlotAxis::X, PlotAxis::Y]
        );
    }
}
