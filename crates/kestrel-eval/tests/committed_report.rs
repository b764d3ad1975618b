#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The committed report cannot drift from the code: its Table II and III rows for the
//! paper's own rig (converging, D = 2 m), and its flight row of the EKF hovering (Fig. 9),
//! are recomputed here with the committed seeds and must match character for character (every random stream is seeded, so a run is
//! bit-identical whatever the machine or thread count). When the renderer, the tracker
//! or the calibration change on purpose, regenerate the report (command in its first
//! lines and in docs/eval/README.md).

use kestrel_eval::DEFAULT_SEED;
use kestrel_eval::accuracy::{
    Alignment, Case, Sources, TableSettings, case_jobs, collect_cases, run_jobs,
};
use kestrel_eval::calibration::{CalibSettings, calibrate_simulated};
use kestrel_eval::report::{calibration_table, table2, table3};

fn last_line(table: &str) -> String {
    table.lines().last().unwrap().to_string()
}

#[test]
fn the_committed_tables_are_what_the_code_produces() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/eval/report.md");
    let committed = std::fs::read_to_string(path).unwrap();
    assert!(committed.contains(&format!("--seed {DEFAULT_SEED}")));

    let alignment = Alignment::Converging;
    let (rig, cal) = calibrate_simulated(
        &alignment.rig(),
        &CalibSettings::webcam(DEFAULT_SEED),
        alignment.name(),
    )
    .unwrap();
    let case = Case {
        alignment,
        distance_m: 2.0,
    };
    let jobs = case_jobs(case, Sources::ALL, &rig);
    let results = run_jobs(&jobs, &TableSettings::full(DEFAULT_SEED), 2, &|_, _| {});
    let results = collect_cases(&jobs, results).unwrap();

    for (what, row) in [
        ("calibration", last_line(&calibration_table(&[cal], true))),
        ("Table II", last_line(&table2(&results, true))),
        ("Table III", last_line(&table3(&results, true))),
    ] {
        assert!(
            committed.lines().any(|l| l == row),
            "{what}: the committed report has no row\n{row}\nregenerate docs/eval (see docs/eval/README.md)"
        );
    }
}

#[test]
fn the_committed_flight_row_is_what_the_code_produces() {
    // The hover scenario flown with the EKF on the scenario's own seed, as `kestrel demo`
    // and the report fly it.
    use kestrel_eval::flight::{Estimator, FlightJob, FlightScenario, FlightSettings, fly};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/eval/report.md");
    let committed = std::fs::read_to_string(path).unwrap();
    let job = FlightJob {
        scenario: FlightScenario::Hover,
        estimator: Estimator::Ekf,
    };
    let run = fly(job, &FlightSettings::default(), &mut |_| {}).unwrap();
    let table = kestrel_eval::flight_report::flight_table(&[run], true);
    let row = table
        .lines()
        .find(|l| l.starts_with("| hover | ekf |"))
        .unwrap();
    assert!(
        committed.lines().any(|l| l == row),
        "flight: the committed report has no row\n{row}\nregenerate docs/eval (see docs/eval/README.md)"
    );
}
