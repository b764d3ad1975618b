#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The paper's numbers are printed beside ours, in the terminal tables, the Markdown and
//! the JSON.

use kestrel_eval::accuracy::{Alignment, Case, CaseResult, PathRun, Sources, case_result};
use kestrel_eval::paper;
use kestrel_eval::report::{accuracy_json, table2, table3};
use kestrel_eval::stats::Sample;
use kestrel_sim::scenario::{TablePath, TableSection, table_pose_at, table_waypoints};

/// A run whose measurements are the program offset by `dx` metres in x.
fn run(path: TablePath, dx: f64) -> PathRun {
    let t = TableSection {
        path,
        ..TableSection::default()
    };
    let waypoints = table_waypoints(&t);
    let end = waypoints.last().unwrap().0;
    let samples: Vec<Sample> = (0..(end * 15.0) as usize)
        .map(|k| {
            let t_s = k as f64 / 15.0;
            let (p, yaw) = table_pose_at(&waypoints, t_s);
            Sample {
                t_s,
                measured: [p.x + dx, p.y, yaw],
                programmed: [p.x, p.y, yaw],
            }
        })
        .collect();
    PathRun {
        path,
        frames: samples.len(),
        valid: samples.len(),
        waypoints,
        samples,
    }
}

fn results() -> Vec<CaseResult> {
    [(Alignment::Parallel, 4.0), (Alignment::Converging, 2.0)]
        .into_iter()
        .map(|(alignment, distance_m)| {
            case_result(
                Case {
                    alignment,
                    distance_m,
                },
                Sources::ALL,
                run(TablePath::Rectangle, 0.0015),
                run(TablePath::StepsX, 0.0),
                run(TablePath::StepsY, 0.0),
            )
        })
        .collect()
}

#[test]
fn table_ii_shows_ours_beside_the_papers() {
    let r = results();
    for md in [false, true] {
        let t = table2(&r, md);
        // Ours: 1.5 mm in x; the paper's parallel 4 m row: 98 / 137 mm, 2.8°; converging
        // 2 m: 18 / 87 mm, 1.1°.
        assert!(
            t.contains("1.5 / 98") && t.contains("0.0 / 137") && t.contains("/ 2.8"),
            "{t}"
        );
        assert!(
            t.contains("1.5 / 18") && t.contains("0.0 / 87") && t.contains("/ 1.1"),
            "{t}"
        );
    }
    assert!(table2(&r, true).starts_with("| alignment |"));
}

#[test]
fn table_iii_shows_ours_beside_the_papers() {
    let t = table3(&results(), false);
    let p = paper::table3(false, 4.0).unwrap();
    assert_eq!((p.x_mm, p.x_pct), (26.0, 52.1));
    assert!(
        t.contains("0.00 / 26.0") && t.contains("0.00 / 52.1") && t.contains("0.00 / 7.3"),
        "{t}"
    );
    assert!(t.contains("0.00 / 4.2") && t.contains("0.00 / 1.7"), "{t}");
    assert!(t.contains("12 / 24"), "{t}");
}

#[test]
fn the_json_has_the_documented_keys_and_the_papers_figures() {
    let j = accuracy_json(&results(), &[]);
    let c = &j["cases"][1];
    assert_eq!(c["alignment"], "converging");
    assert_eq!(c["distance_m"], 2.0);
    assert!((c["abs_mean_mm"]["x"].as_f64().unwrap() - 1.5).abs() < 1e-9);
    assert!(c["abs_mean_yaw_deg"].as_f64().unwrap().abs() < 1e-9);
    assert!(c["step_mean_mm"]["x"].as_f64().unwrap().abs() < 1e-9);
    assert!(c["step_mean_pct"]["y"].as_f64().unwrap().abs() < 1e-9);
    assert_eq!(c["paper"]["abs_mean_mm"]["y"], 87.0);
    assert_eq!(c["paper"]["step_mean_pct"]["x"], 8.3);
}
