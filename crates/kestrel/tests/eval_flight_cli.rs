//! `kestrel eval flight` (Figs. 9–11) flies the demo's runs through the same code: for the
//! same seed it reports the numbers `kestrel demo` reports, with the paper's beside them.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;

use cli::{kestrel, s, tmp_dir};

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn eval_flight_reports_the_demos_numbers_beside_the_papers() {
    // Given 8 s runs, when `eval flight --json --out DIR` and `demo --json` fly them, then
    // every run of the demo appears in eval flight's document with the same value for
    // every key, eval flight adds the paper's figures (Fig. 9's ≈ 30 cm peak to peak for
    // hover, Fig. 10's 5 s for the disturbances), prints its table with the paper's rows
    // and writes the paper-style figures and flight.md.
    let dir = tmp_dir("eval-flight", "cli");
    let out = dir.join("eval");
    let eval = json(&kestrel(&[
        "eval",
        "flight",
        "--seconds",
        "8",
        "--json",
        "--out",
        s(&out),
    ]));
    let demo_out = dir.join("demo");
    let demo = json(&kestrel(&[
        "demo",
        "--seconds",
        "8",
        "--json",
        "--out",
        s(&demo_out),
    ]));
    let (eval_runs, demo_runs) = (
        eval["runs"].as_array().unwrap(),
        demo["runs"].as_array().unwrap(),
    );
    assert_eq!(eval_runs.len(), 9);
    assert_eq!(demo_runs.len(), 9);
    for (e, d) in eval_runs.iter().zip(demo_runs) {
        for (k, v) in d.as_object().unwrap() {
            assert_eq!(&e[k], v, "{} {}: {k}", d["scenario"], d["estimator"]);
        }
        let paper = &e["paper"];
        match d["scenario"].as_str().unwrap() {
            "hover" => {
                assert_eq!(paper["hover_p2p_xy_m"], 0.3);
                assert_eq!(paper["figure"], "Fig. 9");
            }
            "disturbance" => assert_eq!(paper["disturbance_recovery_max_s"], 5.0),
            _ => assert!(paper["hover_p2p_xy_m"].is_null()),
        }
    }
    assert_eq!(eval["settings"]["seconds"], 8.0);
    for f in [
        "fig9_hover.png",
        "fig10_disturbance.png",
        "fig11_trajectory.png",
        "flight.md",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let md = std::fs::read_to_string(out.join("flight.md")).unwrap();
    assert!(md.contains("| hover | paper (Fig. 9) |"), "{md}");
    // The demo's table and eval flight's carry the same cells for a run.
    let row = md
        .lines()
        .find(|l| l.starts_with("| hover | ekf |"))
        .unwrap();
    let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
    let o = kestrel(&[
        "demo",
        "--seconds",
        "8",
        "--scenario",
        "hover",
        "--estimator",
        "ekf",
        "--out",
        s(&demo_out),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let demo_row = stderr
        .lines()
        .find(|l| l.starts_with("hover        ekf"))
        .unwrap();
    assert_eq!(
        demo_row.split_whitespace().collect::<Vec<_>>(),
        cells,
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_flight_refuses_a_bad_duration_before_flying() {
    let o = kestrel(&["eval", "flight", "--seconds", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("--seconds"), "{stderr}");
    assert!(!stderr.contains("flights:"), "it flew: {stderr}");
}
