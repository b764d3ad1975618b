//! `kestrel sim` from the outside: `--out` is checked before anything is simulated, and a
//! run that ends early says why — a low-battery landing exits 0 with the reason, a crash
//! or a fly-away (leaving the flight volume) exits non-zero; the recording is written and
//! `meta.json` / `--json` carry the end.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "support/cli.rs"]
mod cli;

use cli::{kestrel, s, tmp_dir};
use std::path::{Path, PathBuf};

/// A scenario file in `dir`: the shipped hover's set-up with the ideal camera (fast,
/// clean renders) and `extra` TOML appended.
fn scenario(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let text = format!(
        "name = \"{name}\"\nduration_s = 60.0\nseed = 1\n\n[camera]\nmodel = \"ideal\"\n\n\
         [wind]\ngust_std_n = 0.08\n\n[[setpoint]]\nt_s = 0.0\nposition_m = [0.0, 0.0, 0.0]\n\n{extra}"
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn meta_end(out: &Path) -> serde_json::Value {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    meta["summary"]["end"].clone()
}

#[test]
fn out_is_checked_before_the_run() {
    // Given --out naming an existing file, when an hour's hover is asked for, then the
    // command fails at once — non-zero, naming --out and the path — without simulating
    // (no progress and no "done" line on stderr).
    let dir = tmp_dir("kestrel-sim-cli", "out-file");
    let file = dir.join("not-a-folder");
    std::fs::write(&file, "x").unwrap();
    let o = kestrel(&[
        "sim",
        "--scenario",
        "hover",
        "--seconds",
        "3600",
        "--out",
        s(&file),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--out") && err.contains("not-a-folder"),
        "{err}"
    );
    assert!(!err.contains("done in") && !err.contains("sim "), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn a_fly_away_ends_the_run_with_a_non_zero_exit() {
    // Given an open-loop 10° forward pitch (a fly-away; the black box's accelerometer
    // correction off so the tilt stays 10°: ≈ 1.73 m/s² forward, 3 m in ≈ 2 s), when
    // simulated for 60 s, then the run ends when the vehicle leaves the 3 m flight volume:
    // non-zero exit, the reason on stderr, and the recording with its end written.
    let dir = tmp_dir("kestrel-sim-cli", "fly-away");
    let sc = scenario(
        &dir,
        "away",
        "[lowlevel]\naccel_correction_tau_s = 0.0\n\n[controller]\nkind = \"scripted\"\n\n\
         [[controller.command]]\nt_s = 0.0\npitch_deg = -10.0\n",
    );
    let out = dir.join("rec");
    let o = kestrel(&["sim", "--scenario", s(&sc), "--out", s(&out), "--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(err.contains("left the flight volume"), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["end"]["kind"], "left_flight_volume");
    assert!(doc["sim_seconds"].as_f64().unwrap() < 5.0, "{doc}");
    assert_eq!(meta_end(&out)["kind"], "left_flight_volume");
    assert!(out.join("truth.jsonl").is_file());
}

#[test]
fn a_crash_into_the_floor_ends_the_run_with_a_non_zero_exit() {
    // Given zero thrust (a free fall from 1 m above the floor, ≈ 4.4 m/s at impact), when
    // simulated, then the run ends as a crash: non-zero exit, the reason on stderr.
    let dir = tmp_dir("kestrel-sim-cli", "crash");
    let sc = scenario(
        &dir,
        "drop",
        "[controller]\nkind = \"scripted\"\n\n[[controller.command]]\nt_s = 0.0\nthrust_n = 0.0\n",
    );
    let out = dir.join("rec");
    let o = kestrel(&["sim", "--scenario", s(&sc), "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(err.contains("crashed into the floor"), "{err}");
    assert_eq!(meta_end(&out)["kind"], "crashed");
}

#[test]
fn a_low_battery_landing_ends_the_run_with_a_clear_message() {
    // Given a land level of 11.9 V that the battery (12 V, 0.01 V/s) reaches after 10 s,
    // when 60 s are asked for, then the ground station lands the vehicle (1 m at
    // ≈ 0.3 m/s) and the run ends there: exit 0, stderr says when and why, and the
    // recording's end is a landing begun by the battery at ≈ 10 s.
    let dir = tmp_dir("kestrel-sim-cli", "battery");
    let sc = scenario(
        &dir,
        "battery",
        "[vehicle.battery]\nsag_v_per_s = 0.01\n\n[failsafe]\nbattery_land_v = 11.9\n",
    );
    let out = dir.join("rec");
    let o = kestrel(&["sim", "--scenario", s(&sc), "--out", s(&out), "--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("the run ended at") && err.contains("low-battery failsafe landed"),
        "{err}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["end"]["kind"], "landed");
    let t = doc["sim_seconds"].as_f64().unwrap();
    assert!(t > 10.0 && t < 30.0, "{doc}");
    let end = meta_end(&out);
    let t_land = end["battery_land_s"].as_f64().unwrap();
    assert!((10.0..10.2).contains(&t_land), "{end}");
}

#[test]
fn a_simulated_run_recorded_in_mcap_replays_to_the_same_poses() {
    // Given a 2 s hover (30 frame sets of two rendered cameras) simulated with
    // --out DIR and --record FILE.mcap, when `kestrel replay FILE.mcap --out R.jsonl` runs
    // the pipeline again on the recorded frames with the rig and body stored in the file,
    // then every replayed pose is identical to the recorded one, and R.jsonl is the
    // simulator's own poses.jsonl byte for byte: the simulator, `track` and `replay`
    // write one layout from one pipeline. The folder's truth.jsonl has a line per frame
    // set in `kestrel render`'s layout, and link.jsonl carries the pose sent.
    let dir = tmp_dir("kestrel-sim-cli", "mcap");
    let out = dir.join("run");
    let mcap = dir.join("run.mcap");
    let o = kestrel(&[
        "sim",
        "--scenario",
        "hover",
        "--seconds",
        "2",
        "--out",
        s(&out),
        "--record",
        s(&mcap),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sets = doc["frame_sets"].as_u64().unwrap();
    assert_eq!(sets, 29, "{doc}");
    assert_eq!(doc["mcap"].as_str(), Some(s(&mcap)));
    let replayed = dir.join("replayed.jsonl");
    let r = kestrel(&["replay", s(&mcap), "--out", s(&replayed), "--json"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rdoc: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(rdoc["recorded_poses"].as_u64(), Some(sets), "{rdoc}");
    assert_eq!(rdoc["poses_identical"].as_u64(), Some(sets), "{rdoc}");
    assert_eq!(rdoc["poses_different"].as_u64(), Some(0), "{rdoc}");
    let sim_poses = std::fs::read_to_string(out.join("poses.jsonl")).unwrap();
    let replay_poses = std::fs::read_to_string(&replayed).unwrap();
    assert_eq!(sim_poses.lines().count() as u64, sets);
    assert_eq!(sim_poses, replay_poses);

    let truth: Vec<serde_json::Value> = std::fs::read_to_string(out.join("truth.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(truth.len() as u64, sets);
    for (k, t) in truth.iter().enumerate() {
        assert_eq!(t["frame"].as_u64(), Some(k as u64));
        // Capture times at 15 FPS: every whole-ns frame interval, round(1e9 / 15) ns.
        let want_ns = (k as u64 + 1) * 66_666_667;
        assert_eq!(t["t_ns"].as_u64(), Some(want_ns));
        assert_eq!(t["markers"].as_object().unwrap().len(), 4, "{t}");
        assert!(t["rotation"].as_array().is_some_and(|r| r.len() == 3));
    }
    let link: Vec<serde_json::Value> = std::fs::read_to_string(out.join("link.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(link.len() as u64, sets);
    let valid = sim_poses
        .lines()
        .filter(|l| l.contains("\"valid\":true"))
        .count();
    let sent = link
        .iter()
        .filter(|l| l.get("world_from_body").is_some())
        .count();
    assert_eq!(valid, sent);
    assert!(valid as u64 >= sets - 1, "{valid} of {sets} valid");
}
