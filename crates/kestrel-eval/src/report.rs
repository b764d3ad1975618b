//! Tables (aligned text for the terminal, Markdown for the report), the JSON documents
//! and the PNG plots. Every figure of ours is printed beside the paper's.

use crate::EvalError;
use crate::accuracy::{Alignment, CaseResult, PathRun};
use crate::calibration::CalibrationReport;
use crate::paper;
use crate::stats::AbsMean;
use crate::timing::TimingReport;
use plotters::prelude::*;
use serde_json::{Value, json};
use std::path::Path;

/// Formats a table: aligned columns for the terminal, or GitHub Markdown.
pub fn table(header: &[&str], rows: &[Vec<String>], markdown: bool) -> String {
    let mut out = String::new();
    if markdown {
        out.push_str(&format!("| {} |\n", header.join(" | ")));
        out.push_str(&format!(
            "|{}|\n",
            header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
        ));
        for r in rows {
            out.push_str(&format!("| {} |\n", r.join(" | ")));
        }
        return out;
    }
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate() {
            if let Some(x) = w.get_mut(i) {
                *x = (*x).max(c.chars().count());
            }
        }
    }
    let line = |cells: Vec<&str>| {
        cells
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{:>width$}", c, width = w.get(i).copied().unwrap_or(0)))
            .collect::<Vec<_>>()
            .join("  ")
    };
    out.push_str(&line(header.to_vec()));
    out.push('\n');
    for r in rows {
        out.push_str(&line(r.iter().map(|s| s.as_str()).collect()));
        out.push('\n');
    }
    out
}

fn f(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "n/a".to_string(),
    }
}

fn label(r: &CaseResult) -> String {
    format!("{}, D = {} m", r.case.alignment.name(), r.case.distance_m)
}

fn converging(r: &CaseResult) -> bool {
    r.case.alignment == Alignment::Converging
}

/// Table II, ours beside the paper's (`ours / paper`).
pub fn table2(results: &[CaseResult], markdown: bool) -> String {
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| {
            let p = paper::table2(converging(r), r.case.distance_m);
            vec![
                label(r),
                format!(
                    "{} / {}",
                    f(r.abs.map(|a| a.x_mm), 1),
                    f(p.map(|p| p.x_mm), 0)
                ),
                format!(
                    "{} / {}",
                    f(r.abs.map(|a| a.y_mm), 1),
                    f(p.map(|p| p.y_mm), 0)
                ),
                format!(
                    "{} / {}",
                    f(r.abs.map(|a| a.yaw_deg), 2),
                    f(p.map(|p| p.yaw_deg), 1)
                ),
                format!("{:.0}", r.rectangle.valid_pct()),
            ]
        })
        .collect();
    table(
        &[
            "alignment",
            "Δx mm (ours / paper)",
            "Δy mm (ours / paper)",
            "Δyaw ° (ours / paper)",
            "valid %",
        ],
        &rows,
        markdown,
    )
}

/// Table III, ours beside the paper's (`ours / paper`).
pub fn table3(results: &[CaseResult], markdown: bool) -> String {
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| {
            let p = paper::table3(converging(r), r.case.distance_m);
            let (x, y) = (r.step_x.as_ref(), r.step_y.as_ref());
            vec![
                label(r),
                format!(
                    "{} / {}",
                    f(x.map(|s| s.mean_mm), 2),
                    f(p.map(|p| p.x_mm), 1)
                ),
                format!(
                    "{} / {}",
                    f(x.map(|s| s.mean_pct), 2),
                    f(p.map(|p| p.x_pct), 1)
                ),
                format!(
                    "{} / {}",
                    f(y.map(|s| s.mean_mm), 2),
                    f(p.map(|p| p.y_mm), 1)
                ),
                format!(
                    "{} / {}",
                    f(y.map(|s| s.mean_pct), 2),
                    f(p.map(|p| p.y_pct), 1)
                ),
                format!(
                    "{} / {}",
                    x.map_or(0, |s| s.steps_mm.len()),
                    y.map_or(0, |s| s.steps_mm.len())
                ),
            ]
        })
        .collect();
    table(
        &[
            "alignment",
            "δx mm (ours / paper)",
            "δx % (ours / paper)",
            "δy mm (ours / paper)",
            "δy % (ours / paper)",
            "steps x / y",
        ],
        &rows,
        markdown,
    )
}

/// The calibrations: RMS and errors against the true rig.
pub fn calibration_table(cals: &[CalibrationReport], markdown: bool) -> String {
    let list = |v: &[f64], d: usize| {
        v.iter()
            .map(|x| format!("{x:.d$}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rows: Vec<Vec<String>> = cals
        .iter()
        .map(|c| {
            vec![
                c.alignment.clone(),
                format!("{:.3} ({})", c.rms_px, list(&c.camera_rms_px, 3)),
                format!(
                    "{} of {} ({} shared)",
                    c.views
                        .iter()
                        .map(|v| v.to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                    c.views_rendered,
                    c.stereo_views
                ),
                list(&c.focal_err_pct, 3),
                list(&c.center_err_px, 2),
                format!("{:.3}", c.rotation_err_deg),
                format!("{:.2}", c.translation_err_mm),
                format!("{:+.2}", c.baseline_err_mm),
            ]
        })
        .collect();
    table(
        &[
            "rig",
            "RMS px (rig; per camera)",
            "views used",
            "focal err %",
            "centre err px",
            "rot err °",
            "transl err mm",
            "baseline err mm",
        ],
        &rows,
        markdown,
    )
}

/// The `eval accuracy --json` document (keys documented in the README).
pub fn accuracy_json(results: &[CaseResult], cals: &[CalibrationReport]) -> Value {
    let cal_json = |c: &CalibrationReport| serde_json::to_value(c).unwrap_or(Value::Null);
    let cases: Vec<Value> = results
        .iter()
        .map(|r| {
            let p2 = paper::table2(converging(r), r.case.distance_m);
            let p3 = paper::table3(converging(r), r.case.distance_m);
            json!({
                "alignment": r.case.alignment.name(),
                "distance_m": r.case.distance_m,
                "abs_mean_mm": {"x": r.abs.map(|a| a.x_mm), "y": r.abs.map(|a| a.y_mm)},
                "abs_mean_yaw_deg": r.abs.map(|a| a.yaw_deg),
                "step_mean_mm": {"x": r.step_x.as_ref().map(|s| s.mean_mm),
                                 "y": r.step_y.as_ref().map(|s| s.mean_mm)},
                "step_mean_pct": {"x": r.step_x.as_ref().map(|s| s.mean_pct),
                                  "y": r.step_y.as_ref().map(|s| s.mean_pct)},
                "valid_pct": {"rectangle": r.rectangle.valid_pct(),
                              "steps_x": r.steps_x.valid_pct(),
                              "steps_y": r.steps_y.valid_pct()},
                "samples": r.abs.map_or(0, |a| a.samples),
                "paper": {
                    "abs_mean_mm": {"x": p2.map(|p| p.x_mm), "y": p2.map(|p| p.y_mm)},
                    "abs_mean_yaw_deg": p2.map(|p| p.yaw_deg),
                    "step_mean_mm": {"x": p3.map(|p| p.x_mm), "y": p3.map(|p| p.y_mm)},
                    "step_mean_pct": {"x": p3.map(|p| p.x_pct), "y": p3.map(|p| p.y_pct)},
                },
                "calibration": cals.iter().find(|c| c.alignment == r.case.alignment.name()).map(cal_json),
            })
        })
        .collect();
    json!({
        "cases": cases,
        "calibration": cals.iter().find(|c| c.alignment == "converging").map(cal_json),
        "calibrations": cals.iter().map(cal_json).collect::<Vec<_>>(),
    })
}

/// One error-budget row: a name and the results of its cases.
pub type BudgetRow = (String, Vec<CaseResult>);

fn budget_figures(r: &CaseResult) -> [Option<f64>; 5] {
    [
        r.abs.map(|a| a.x_mm),
        r.abs.map(|a| a.y_mm),
        r.abs.map(|a| a.yaw_deg),
        r.step_x.as_ref().map(|s| s.mean_mm),
        r.step_y.as_ref().map(|s| s.mean_mm),
    ]
}

/// The error budget: one row per (sources, case).
pub fn budget_table(rows: &[BudgetRow], markdown: bool) -> String {
    let mut out = Vec::new();
    for (name, results) in rows {
        for r in results {
            let v = budget_figures(r);
            out.push(vec![
                name.clone(),
                label(r),
                f(v[0], 2),
                f(v[1], 2),
                f(v[2], 3),
                f(v[3], 3),
                f(v[4], 3),
            ]);
        }
    }
    table(
        &[
            "sources", "case", "Δx mm", "Δy mm", "Δyaw °", "δx mm", "δy mm",
        ],
        &out,
        markdown,
    )
}

/// The `eval budget --json` document.
pub fn budget_json(rows: &[BudgetRow]) -> Value {
    json!({"rows": rows.iter().map(|(name, results)| json!({
        "sources": name,
        "cases": results.iter().map(|r| {
            let v = budget_figures(r);
            json!({"alignment": r.case.alignment.name(), "distance_m": r.case.distance_m,
                   "abs_mean_mm": {"x": v[0], "y": v[1]}, "abs_mean_yaw_deg": v[2],
                   "step_mean_mm": {"x": v[3], "y": v[4]}})
        }).collect::<Vec<_>>(),
    })).collect::<Vec<_>>()})
}

/// The evaluation issue's speed targets against this run's Table I: full-frame LED
/// recognition ≥ 40× faster than the paper's, the ROI path ≥ 20× (in the pipeline, and
/// from memory), each with "met" or "not met".
pub fn speed_targets(t: &TimingReport) -> String {
    let ratio = |ours: &str| {
        let s = t.stages.iter().find(|s| s.name == ours)?;
        let p = paper::TABLE1.iter().find(|p| p.name == s.paper_row)?;
        (s.mean_ms > 0.0).then(|| (p.mean_ms / s.mean_ms, s.mean_ms, p.mean_ms))
    };
    use crate::timing::{ROW_FULL_FRAME, ROW_ROI, ROW_ROI_WARM};
    let parts: Vec<String> = [
        ("full-frame LED recognition", ROW_FULL_FRAME, 40.0),
        ("the ROI path in the pipeline", ROW_ROI, 20.0),
        ("the ROI path on frames held in memory", ROW_ROI_WARM, 20.0),
    ]
    .iter()
    .filter_map(|&(label, row, target)| {
        let (r, ours, paper) = ratio(row)?;
        Some(format!(
            "{label} {r:.1}× the paper's ({ours:.3} against {paper} ms; target ≥ {target}×: {})",
            if r >= target { "met" } else { "not met" }
        ))
    })
    .collect();
    if parts.is_empty() {
        return String::new();
    }
    format!(
        "\nAgainst the evaluation issue's speed targets: {}.\n",
        parts.join("; ")
    )
}

/// Table I, ours beside the paper's.
pub fn timing_table(t: &TimingReport, markdown: bool) -> String {
    let rows: Vec<Vec<String>> = t
        .stages
        .iter()
        .map(|s| {
            let p = paper::TABLE1.iter().find(|p| p.name == s.paper_row);
            vec![
                s.name.clone(),
                format!("{}", s.count),
                format!("{:.3} / {}", s.mean_ms, f(p.map(|p| p.mean_ms), 1)),
                format!("{:.3} / {}", s.std_ms, f(p.and_then(|p| p.std_ms), 1)),
                format!("{:.3} / {}", s.max_ms, f(p.and_then(|p| p.max_ms), 1)),
                match p {
                    Some(p) if s.mean_ms > 0.0 => format!("{:.2}×", p.mean_ms / s.mean_ms),
                    _ => "n/a".to_string(),
                },
            ]
        })
        .collect();
    table(
        &[
            "stage",
            "n",
            "mean ms (ours / paper)",
            "std ms (ours / paper)",
            "max ms (ours / paper)",
            "paper mean / ours",
        ],
        &rows,
        markdown,
    )
}

pub(crate) fn font_loaded() -> bool {
    static LOADED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *LOADED.get_or_init(|| {
        for p in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        ] {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

pub(crate) fn plot_err(path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Fig. 7: the measured path (blue) against the programmed rectangle (red), seen from
/// above: table y (across) to the right, table x (away from the cameras) up; below it the
/// deviations Δx (red) and Δy (blue) over time. Millimetres.
pub fn plot_rectangle(path: &Path, r: &CaseResult) -> Result<(), EvalError> {
    let text = font_loaded();
    let root = BitMapBackend::new(path, (560, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (top, bottom) = root.split_vertically(440);
    draw_rectangle(&top, r, text).map_err(|e| plot_err(path, e))?;
    draw_deviation(&bottom, &r.rectangle, text).map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

fn draw_rectangle(
    area: &Area<'_>,
    r: &CaseResult,
    text: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let run = &r.rectangle;
    let mut b = ChartBuilder::on(area);
    b.margin(10);
    if text {
        b.caption(
            format!("{}: measured (blue) vs programmed (red)", label(r)),
            ("sans-serif", 16),
        )
        .x_label_area_size(35)
        .y_label_area_size(50);
    }
    let mut chart = b.build_cartesian_2d(-100.0..1300.0, -100.0..700.0)?;
    if text {
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("table y [mm] (across)")
            .y_desc("table x [mm] (away from the cameras)")
            .draw()?;
    }
    let prog: Vec<(f64, f64)> = run
        .waypoints
        .iter()
        .map(|w| (w.2 * 1e3, w.1 * 1e3))
        .collect();
    chart.draw_series(LineSeries::new(prog, RED.stroke_width(2)))?;
    chart.draw_series(
        run.samples
            .iter()
            .map(|s| Circle::new((s.measured[1] * 1e3, s.measured[0] * 1e3), 2, BLUE.filled())),
    )?;
    Ok(())
}

fn draw_deviation(
    area: &Area<'_>,
    run: &PathRun,
    text: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let t_end = run.waypoints.last().map_or(1.0, |w| w.0);
    let dev = |s: &crate::stats::Sample, k: usize| (s.measured[k] - s.programmed[k]) * 1e3;
    let lim = run
        .samples
        .iter()
        .flat_map(|s| [dev(s, 0).abs(), dev(s, 1).abs()])
        .fold(1.0f64, f64::max)
        * 1.1;
    let mut b = ChartBuilder::on(area);
    b.margin(10);
    if text {
        b.caption("deviation Δx (red), Δy (blue)", ("sans-serif", 14))
            .x_label_area_size(30)
            .y_label_area_size(50);
    }
    let mut chart = b.build_cartesian_2d(0.0..t_end, -lim..lim)?;
    if text {
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("t [s]")
            .y_desc("mm")
            .draw()?;
    }
    for (k, c) in [(0, RED), (1, BLUE)] {
        chart.draw_series(
            run.samples
                .iter()
                .map(move |s| Circle::new((s.t_s, dev(s, k)), 1, c.filled())),
        )?;
    }
    Ok(())
}

/// The step runs: measured position along the step axis over time (blue) against the
/// programmed steps (red), x on top, y below, millimetres.
pub fn plot_steps(path: &Path, r: &CaseResult) -> Result<(), EvalError> {
    let text = font_loaded();
    let root = BitMapBackend::new(path, (640, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let panels = root.split_evenly((2, 1));
    for (axis, (area, run)) in panels.iter().zip([&r.steps_x, &r.steps_y]).enumerate() {
        draw_steps(area, run, axis, text, &label(r)).map_err(|e| plot_err(path, e))?;
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_steps(
    area: &Area<'_>,
    run: &PathRun,
    axis: usize,
    text: bool,
    name: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let t_end = run.waypoints.last().map_or(1.0, |w| w.0);
    let hi = run
        .waypoints
        .iter()
        .map(|w| if axis == 0 { w.1 } else { w.2 })
        .fold(0.0f64, f64::max)
        * 1e3;
    let mut b = ChartBuilder::on(area);
    b.margin(8);
    if text {
        b.caption(
            format!(
                "{name}: 50 mm steps along {}",
                if axis == 0 { "x" } else { "y" }
            ),
            ("sans-serif", 15),
        )
        .x_label_area_size(30)
        .y_label_area_size(50);
    }
    let mut chart = b.build_cartesian_2d(0.0..t_end, -30.0..hi + 30.0)?;
    if text {
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("t [s]")
            .y_desc(if axis == 0 { "x [mm]" } else { "y [mm]" })
            .draw()?;
    }
    let prog: Vec<(f64, f64)> = run
        .waypoints
        .iter()
        .map(|w| (w.0, if axis == 0 { w.1 } else { w.2 } * 1e3))
        .collect();
    chart.draw_series(LineSeries::new(prog, RED.stroke_width(2)))?;
    chart.draw_series(
        run.samples
            .iter()
            .map(|s| Circle::new((s.t_s, s.measured[axis] * 1e3), 1, BLUE.filled())),
    )?;
    Ok(())
}

/// The error budget as a bar chart: Δx, Δy and δx of each row for one case, mm.
pub fn plot_budget(path: &Path, rows: &[BudgetRow], case_index: usize) -> Result<(), EvalError> {
    let text = font_loaded();
    let data: Vec<(String, [f64; 3])> = rows
        .iter()
        .filter_map(|(name, results)| {
            let r = results.get(case_index)?;
            let v = budget_figures(r);
            Some((name.clone(), [v[0]?, v[1]?, v[3]?]))
        })
        .collect();
    let Some(case) = rows.first().and_then(|(_, r)| r.get(case_index)) else {
        return Ok(());
    };
    let hi = data
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(0.1f64, f64::max)
        * 1.25;
    let root = BitMapBackend::new(path, (800, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let n = data.len();
    let mut b = ChartBuilder::on(&root);
    b.margin(10);
    if text {
        b.caption(
            format!(
                "error budget, {}: Δx (red), Δy (blue), δx (green), mm",
                label(case)
            ),
            ("sans-serif", 16),
        )
        .x_label_area_size(70)
        .y_label_area_size(50);
    }
    let mut chart = b
        .build_cartesian_2d(0.0..n as f64, 0.0..hi)
        .map_err(|e| plot_err(path, e))?;
    if text {
        let names: Vec<String> = data.iter().map(|(n, _)| n.clone()).collect();
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .disable_x_mesh()
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.01 {
                    names.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_label_style(("sans-serif", 11))
            .y_desc("mm")
            .draw()
            .map_err(|e| plot_err(path, e))?;
    }
    let colours = [RED, BLUE, RGBColor(0, 150, 0)];
    for (i, (_, v)) in data.iter().enumerate() {
        for (k, c) in colours.iter().enumerate() {
            let x0 = i as f64 + 0.15 + 0.23 * k as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, 0.0), (x0 + 0.22, v[k])],
                    c.filled(),
                )))
                .map_err(|e| plot_err(path, e))?;
        }
    }
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

/// The whole report (Markdown): every table ours beside the paper's, the plots (written
/// beside it by the caller under the names used here), how it was made. `flight`: the
/// flight section ([`crate::flight_report::flight_markdown`]), placed after Table I.
pub fn markdown_report(
    results: &[CaseResult],
    cals: &[CalibrationReport],
    budget: &[BudgetRow],
    timing: &TimingReport,
    table_settings: &crate::accuracy::TableSettings,
    flight: &str,
    command: &str,
) -> String {
    let mut s = String::new();
    s.push_str("# Kestrel against the paper's evaluation (§IV, §V-C)\n\n");
    s.push_str(&format!(
        "Generated by `{command}` (release build). Every figure is measured on the simulator: \
         the `webcam` camera model renders each frame (glow, exposure and clipping, Bayer \
         demosaicing, noise, vignetting, sRGB gamma, MJPEG q 80, defocus σ 0.5 px, 8 ms \
         exposure with motion blur) and the real tracker finds the markers, triangulates them \
         and solves the pose. Numbers are `ours / paper`.\n\n"
    ));
    s.push_str(
        "## Set-up\n\n\
         - Rig (§II-B): two VGA cameras, 60° horizontal FOV, 1.4 m baseline, optical axes \
           parallel or each turned 15° inward (converging).\n\
         - Positioning table (§IV-B): 600 mm of travel along x and 1200 mm along y, the \
           table centre D = 2 m or 4 m in front of the baseline, 0.3 m below the cameras. \
           **Axes**: table x points away from the cameras (along the viewing direction), \
           y to the right (across). The paper does not say so in words; its Table III does: \
           δx at D = 4 m with parallel cameras is 26 mm (52 %) against δy 3.7 mm, the \
           signature of stereo depth error (∝ D²) against lateral error (∝ D; one pixel at \
           4 m is ≈ 7 mm).\n",
    );
    s.push_str(&format!(
        "- Paths: the rectangle over the whole travel (Table II, Fig. 7) and 50 mm steps \
           along x (12 steps) and along y (24 steps) through the table centre (Table III), \
           at {} m/s with {} s rests.\n",
        table_settings.speed_m_s, table_settings.dwell_s
    ));
    s.push_str(
        "- World (table) frame: from the tracker's own poses — the mean over the first 15 \
           valid poses (the first second; the first rest where the start is in view) of \
           each pose composed with the inverse of the programmed table pose at its capture \
           time (the paper's first-pose origin, eqs. 15–16), never the true one.\n\
         - Δ (Table II): mean absolute difference per axis between each valid tracked pose \
           and the programmed table pose at its capture time, over the whole rectangle \
           (moving and resting). δ (Table III): each measured step is the difference of the \
           mean positions over two consecutive rests (samples within 80 ms of a rest's ends \
           left out); δ is the mean |measured − 50 mm|.\n\
         - Calibration: the tracker never sees the true rig. Each rig is calibrated the way a \
           user does it: a 9 × 6 board of 100 mm squares rendered by the simulator's \
           chessboard renderer through each true camera (blur σ 0.7 px, noise σ 2 DN: the \
           webcam model's), 15 close views per camera and 12 views both cameras see 1.6–3.4 m \
           in front of the rig, corners by `kestrel_calib::find_chessboard`, intrinsics by \
           `calibrate_camera`, extrinsics by `calibrate_rig` (intrinsics fixed), views whose \
           own RMS is > 3× the median (and > 0.25 px) dropped and the camera calibrated \
           again — what a user does with the per-view table `kestrel calibrate` prints.\n\n",
    );
    s.push_str("## Calibration (errors against the true rig)\n\n");
    s.push_str(&calibration_table(cals, true));
    s.push_str("\n## Table II — absolute accuracy (rectangle)\n\n");
    s.push_str(&table2(results, true));
    s.push_str("\n## Table III — relative accuracy (50 mm steps)\n\n");
    s.push_str(&table3(results, true));
    s.push_str("\n## Fig. 7 — measured (blue) vs programmed (red) rectangle\n\n");
    for r in results {
        let stem = format!("{}_{}m", r.case.alignment.name(), r.case.distance_m);
        s.push_str(&format!("![{}](fig7_{stem}.png) ", label(r)));
    }
    s.push_str("\n\nThe step runs (the paper has no figure for them):\n\n");
    for r in results {
        let stem = format!("{}_{}m", r.case.alignment.name(), r.case.distance_m);
        s.push_str(&format!("![{}](steps_{stem}.png) ", label(r)));
    }
    s.push_str(
        "\n\n## Error budget (converging rig)\n\n\
         The same runs with one error source switched off at a time: pixel noise (sensor \
         read and shot noise), compression (MJPEG), glow/saturation (LED halo, blooming and \
         the half stop of over-exposure that clips the cores), blur (defocus and motion \
         blur), calibration error (the tracker on the true rig), self-occlusion (booms, \
         motors and hub). The table's own mounting error is not modelled (the simulated \
         table is exact).\n\n",
    );
    s.push_str(&budget_table(budget, true));
    s.push_str("\n![budget D = 2 m](budget_converging_2m.png) ![budget D = 4 m](budget_converging_4m.png)\n");
    s.push_str(&format!(
        "\n## Table I — processing times and delays ({} frame sets, 15 FPS)\n\n\
         Stage times from the pipeline's injected clock (`kestrel_pipeline::run` over a \
         rendered frame folder read by `FolderSource`); recognition and load per image (the \
         per-set time over two). The first {} sets of each segment (all LEDs lit, one LED \
         dark, all dark) are left out. Timings depend on the machine that generated the \
         report; the paper's ran on a 2.4 GHz Core2Duo. The camera and link rows are the \
         simulator's delay models (Table I's own figures), drawn. The row \"frames held in \
         memory\" is the same ROI recognition measured in the same run on {} lit sets read \
         into memory first ({} passes of a fresh tracker, the first left out): with no PNG \
         decode between two detections (in the pipeline the decode presumably evicts the \
         detector's code and data from the core's caches).\n\n",
        timing.sets,
        crate::timing::SETTLE_SETS,
        crate::timing::WARM_SETS,
        crate::timing::WARM_PASSES
    ));
    s.push_str(&timing_table(timing, true));
    s.push_str(&speed_targets(timing));
    s.push_str(&format!(
        "\nProcessing latency (set handed over → pose out): mean {:.2} ms, max {:.2} ms. \
         End to end, a change of the vehicle → the command reaching it (frame wait + the \
         later camera's capture (free-running cameras) + camera delay + processing + link, \
         100 000 draws): mean {:.1} ms, max {:.1} ms (paper: {} ms mean, {} ms worst).\n",
        timing.latency_ms.mean,
        timing.latency_ms.max,
        timing.end_to_end_ms.mean,
        timing.end_to_end_ms.max,
        paper::LATENCY_MEAN_MS,
        paper::LATENCY_WORST_MS
    ));
    s.push_str(&format!(
        "\nSets whose predicted search gave no pose and were searched again in full \
         (left out of the ROI rows): {} with all LEDs lit, {} with three.\n",
        timing.full_search_retries[0], timing.full_search_retries[1]
    ));
    let measured = match timing.cpu_os_pct {
        Some([a, b]) => format!(
            "{a:.1} % at 15 FPS and {b:.1} % at 30 FPS measured by the operating system \
             (the tracking thread's user + system CPU time per set × frame rate); "
        ),
        None => String::new(),
    };
    s.push_str(&format!(
        "\nGround-station CPU share, of one core: {measured}{:.1} % at 15 FPS, {:.1} % at \
         30 FPS from the stage clock (mean per-set processing × frame rate) (paper: 25–30 % \
         at 15 FPS with three LEDs, including 15 % for the camera drivers).\n",
        timing.cpu_pct[0], timing.cpu_pct[1]
    ));
    if !flight.is_empty() {
        s.push('\n');
        s.push_str(flight);
    }
    s.push_str(&findings(results, cals, budget));
    s.push_str(
        "\n## Not reproduced here\n\n\
         - Figs. 9–11 on the paper's vehicle: the flights above are the simulator's \
           (its vehicle, IMU and attitude loop modelled after the paper's §II-A, its \
           delays after Table I); the paper does not give the size of its pushes \
           nor its Fig. 11 trajectory in numbers (ours: 0.8 m along x and back, a 90° \
           turn and back).\n\
         - Peak memory (the paper: 50 MB): `kestrel eval timing --json` reports the \
           process's peak resident set, which includes the renderer's.\n\
         - Why ours are smaller than the paper's: the simulated table is exact and \
           perfectly mounted, the lenses have no distortion the calibration could miss, \
           the LEDs are ideal diffuse spheres and the cameras' capture times are known \
           exactly (the table moves slowly: against synchronised cameras, its cameras' \
           compensated 16.7 ms skew moves Tables II–III by ≤ 0.2 mm); the \
           paper's Table II is dominated by such systematic errors (its δ, the relative \
           accuracy, is within a few × of ours).\n",
    );
    s
}

/// The case of `results` with this alignment and distance.
fn case_of<'a>(
    results: &'a [CaseResult],
    alignment: &str,
    distance_m: f64,
) -> Option<&'a CaseResult> {
    results.iter().find(|r| {
        r.case.alignment.name() == alignment && (r.case.distance_m - distance_m).abs() < 1e-9
    })
}

/// The findings section, every figure taken from the results it sums up.
fn findings(results: &[CaseResult], cals: &[CalibrationReport], budget: &[BudgetRow]) -> String {
    let mut s = String::from("\n## Findings\n\n");
    let met = |ok: bool| if ok { "met" } else { "**not met**" };
    let num = |v: Option<f64>, d: usize| v.map_or("n/a".to_string(), |v| format!("{v:.d$}"));
    let c2 = case_of(results, "converging", 2.0);
    let c4 = case_of(results, "converging", 4.0);
    let abs = |r: Option<&CaseResult>| r.and_then(|r| r.abs);
    let (a2, a4) = (abs(c2), abs(c4));
    let delta_ok = |a: Option<AbsMean>, lim: f64| a.is_some_and(|a| a.x_mm <= lim && a.y_mm <= lim);
    let step2 = c2.and_then(|r| Some(r.step_x.as_ref()?.mean_mm.max(r.step_y.as_ref()?.mean_mm)));
    s.push_str(&format!(
        "- The issue's targets for the paper's rig (converging): Δx, Δy ≤ 5 mm at D = 2 m \
         ({} / {} mm: {}) and ≤ 15 mm at 4 m ({} / {} mm: {}); δ ≤ 1 mm at 2 m (worst axis \
         {} mm: {}); Δyaw ≤ 0.3° at 2 m ({}°: {}).\n",
        num(a2.map(|a| a.x_mm), 1),
        num(a2.map(|a| a.y_mm), 1),
        met(delta_ok(a2, 5.0)),
        num(a4.map(|a| a.x_mm), 1),
        num(a4.map(|a| a.y_mm), 1),
        met(delta_ok(a4, 15.0)),
        num(step2, 2),
        met(step2.is_some_and(|v| v <= 1.0)),
        num(a2.map(|a| a.yaw_deg), 2),
        met(a2.is_some_and(|a| a.yaw_deg <= 0.3)),
    ));
    if let Some(p2) = case_of(results, "parallel", 2.0) {
        s.push_str(&format!(
            "- With parallel axes at D = 2 m the table's corners are outside one camera's \
             view (a 1.4 m baseline and 60° HFOV overlap only ±0.2 m at 1.6 m): {:.0} % of \
             the rectangle is tracked, the part nearest both optical axes, and {} of the \
             24 steps along y. At D = 4 m both alignments see everything. The paper's gap \
             between the alignments (its Table II is dominated by systematic errors of a \
             real set-up) is not something an exact simulation reproduces.\n",
            p2.rectangle.valid_pct(),
            p2.step_y.as_ref().map_or(0, |st| st.steps_mm.len())
        ));
    }
    let budget_abs = |name: &str, d: f64| {
        budget
            .iter()
            .find(|(n, _)| n == name)
            .and_then(|(_, rs)| case_of(rs, "converging", d))
            .and_then(|r| r.abs)
    };
    let on2 = budget_abs("all sources on", 2.0);
    let on4 = budget_abs("all sources on", 4.0);
    let blur4 = budget_abs("no blur", 4.0);
    let off4 = budget_abs("all sources off", 4.0);
    // The sources by what switching each off alone gains at D = 2 m.
    let mut alone: Vec<(&str, AbsMean)> = budget
        .iter()
        .filter_map(|(n, _)| {
            let name = n.strip_prefix("no ")?;
            Some((name, budget_abs(n, 2.0)?))
        })
        .collect();
    alone.sort_by(|a, b| a.1.x_mm.total_cmp(&b.1.x_mm));
    let ranked: Vec<String> = alone
        .iter()
        .take(3)
        .map(|(n, a)| format!("{n} ({:.2} mm, {:.2}° without it)", a.x_mm, a.yaw_deg))
        .collect();
    // At D = 4 m, what switching off blur, or everything, does to Δx: said as measured.
    let versus = |off: Option<AbsMean>| match (on4, off) {
        (Some(on), Some(off)) => format!(
            "{:.2} mm ({})",
            off.x_mm,
            if off.x_mm > on.x_mm {
                "worse"
            } else {
                "better"
            }
        ),
        _ => "n/a".to_string(),
    };
    let worse =
        |off: Option<AbsMean>| matches!((on4, off), (Some(on), Some(off)) if off.x_mm > on.x_mm);
    s.push_str(&format!(
        "- Error budget, converging: at D = 2 m (Δx {} mm, Δyaw {}° with every source on) \
         the sources that matter most, each switched off alone: {}. At D = 4 m (markers \
         ≈ 5.5 px across, Δx {} mm with every source on), without blur Δx is {}, with \
         every source off {}{}.\n",
        num(on2.map(|a| a.x_mm), 2),
        num(on2.map(|a| a.yaw_deg), 2),
        if ranked.is_empty() {
            "n/a".to_string()
        } else {
            ranked.join(", ")
        },
        num(on4.map(|a| a.x_mm), 2),
        versus(blur4),
        versus(off4),
        if worse(blur4) || worse(off4) {
            ": where it is worse, the centre of a small, sharp disc is biased toward the \
             pixel grid, and the webcam's blur and noise dither it away"
        } else {
            ""
        },
    ));
    for c in cals {
        s.push_str(&format!(
            "- Calibration ({}): the board was found in {} of {} views per camera (views \
             both cameras found: {}); reprojection RMS {:.3} px.\n",
            c.alignment,
            c.views_found
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(" / "),
            c.views_rendered,
            c.stereo_views,
            c.rms_px
        ));
    }
    s
}
