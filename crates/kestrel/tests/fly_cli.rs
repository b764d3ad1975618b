//! `kestrel fly` (issue 10) against a vehicle played by pymavlink: nothing before the
//! vehicle's heartbeat, setpoints from the scenario's schedule at ≥ 20 Hz in the local
//! NED frame, addressed to the vehicle; when the frames end (tracking lost) the setpoint
//! holds the last tracked position after 0.5 s, and after 3 s `MAV_CMD_NAV_LAND` goes
//! out and the setpoints stop; no arming or mode switch without `--engage`.
//!
//! Needs python3 with `pymavlink` (PyPI, 2.4.50): without it the test prints `SKIPPED …`
//! on stderr and passes, unless `KESTREL_REQUIRE_PYMAVLINK=1`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;
use cli::{kestrel, root, s};
use serde_json::Value;
use std::io::{BufRead, Write};

fn pymavlink(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import pymavlink.dialects.v20.common"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var("KESTREL_REQUIRE_PYMAVLINK").as_deref() != Ok("1"),
            "{test}: python3 with pymavlink is required (KESTREL_REQUIRE_PYMAVLINK=1)"
        );
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED {test}: python3 with pymavlink not found (pip install pymavlink==2.4.50)"
        );
    }
    ok
}

/// Starts `support/fly_vehicle.py ARGS`: the child, the UDP port it listens on, and a
/// thread collecting the JSON lines it prints while it runs (a full pipe would stall it,
/// and its heartbeats, until the end).
fn spawn_vehicle(
    args: &[&str],
) -> (
    std::process::Child,
    String,
    std::thread::JoinHandle<Vec<Value>>,
) {
    let script = root().join("crates/kestrel/tests/support/fly_vehicle.py");
    let mut vehicle = std::process::Command::new("python3")
        .arg(script)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(vehicle.stdout.take().unwrap()).lines();
    let port = lines.next().unwrap().unwrap();
    let printed = std::thread::spawn(move || {
        lines
            .map(|l| serde_json::from_str::<Value>(&l.unwrap()).unwrap())
            .collect::<Vec<Value>>()
    });
    (vehicle, port, printed)
}

/// A flight's inputs: the paper rig and quad, `n` rendered frame sets (ideal camera,
/// `extra` render options) and the [`RAMP`] schedule, in a scratch folder.
struct Flight {
    dir: std::path::PathBuf,
    rig: std::path::PathBuf,
    body: std::path::PathBuf,
    frames: std::path::PathBuf,
    scenario: std::path::PathBuf,
}

impl Flight {
    fn new(name: &str, n: usize, extra: &[&str]) -> Flight {
        let dir = cli::tmp_dir("kestrel-fly", name);
        let frames = dir.join("frames");
        let mut args = vec!["--camera-model", "ideal"];
        args.extend_from_slice(extra);
        let o = cli::render_example(&dir, &frames, n, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let scenario = dir.join("ramp.toml");
        std::fs::write(&scenario, RAMP).unwrap();
        Flight {
            rig: root().join("configs/paper_rig.toml"),
            body: root().join("configs/quad.toml"),
            dir,
            frames,
            scenario,
        }
    }
}

const RAMP: &str = r#"name = "ramp"
duration_s = 20.0

[[setpoint]]
t_s = 0.0
position_m = [0.0, 0.0, -1.0]

[[setpoint]]
t_s = 10.0
position_m = [1.0, 0.0, -1.0]
ramp = true
"#;

#[test]
fn fly_streams_the_schedule_holds_and_lands_when_tracking_is_lost() {
    if !pymavlink("fly_streams_the_schedule_holds_and_lands_when_tracking_is_lost") {
        return;
    }
    // Given 45 frame sets (1.5 s at 30 FPS) and a schedule ramping x at 0.1 m/s,
    let f = Flight::new("ramp", 45, &[]);
    let (rig, body, frames, scenario) = (&f.rig, &f.body, &f.frames, &f.scenario);
    let dir = &f.dir;
    // and a vehicle that answers 0.5 s after our first datagram,
    let (mut vehicle, port, printed) = spawn_vehicle(&["7.5", "0.5"]);
    // when flying it, with the link kept up 4 s after the frames end, recording the run,
    let poses = dir.join("p.jsonl");
    let recording = dir.join("fly.mcap");
    let o = kestrel(&[
        "fly",
        "--rig",
        s(rig),
        "--body",
        s(body),
        "--frames",
        s(frames),
        "--out",
        s(&poses),
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--scenario",
        s(scenario),
        "--linger-s",
        "4",
        "--record",
        s(&recording),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["mavlink"]["offboard"]["phase"], "landing", "{doc}");
    // The vehicle answered our TIMESYNC: the least delay to configure is reported
    // (capture → wire plus half a loopback round trip: well under 50 ms).
    let delay = doc["mavlink"]["suggested_ev_delay_ms"].as_f64().unwrap();
    assert!(delay > 0.0 && delay < 50.0, "{doc}");
    // What the vehicle sent while the frames ran (a heartbeat and its attitude every
    // 0.25 s from 0.5 s on, one status text) is in the recording, on `/vehicle/*`, with
    // the values the vehicle sent and arrival times on the frames' clock.
    let recorded = vehicle_messages(&recording);
    let of_topic = |t: &str| -> Vec<&(String, u64, Value)> {
        recorded.iter().filter(|(topic, ..)| topic == t).collect()
    };
    let hb = of_topic("/vehicle/heartbeat");
    let att = of_topic("/vehicle/attitude");
    let txt = of_topic("/vehicle/statustext");
    assert!(hb.len() >= 2, "{recorded:?}");
    assert!(
        hb.iter()
            .all(|(_, _, v)| v["autopilot"] == 12 && v["system_id"] == 1)
    );
    assert!(att.len() >= 2, "{recorded:?}");
    for (_, t_ns, v) in &att {
        assert!((v["yaw"].as_f64().unwrap() - 0.5).abs() < 1e-6, "{v}");
        assert!((v["pitch"].as_f64().unwrap() + 0.02).abs() < 1e-6, "{v}");
        assert_eq!(v["t_ns"].as_u64(), Some(*t_ns));
        // Arrival while 45 frame sets at 30 FPS were played: within their 1.5 s.
        assert!(*t_ns < 2_000_000_000, "{t_ns}");
    }
    assert_eq!(txt.len(), 1, "{recorded:?}");
    assert_eq!(txt[0].2["text"], "test vehicle ready");
    assert_eq!(
        doc["mavlink"]["vehicle_messages_log_full"].as_u64(),
        Some(0)
    );
    let msgs: Vec<Value> = printed.join().unwrap();
    assert!(vehicle.wait().unwrap().success());
    let first_hb = msgs.last().unwrap()["first_heartbeat_t"].as_f64().unwrap();
    let msgs = &msgs[..msgs.len() - 1];

    // then every message is valid MAVLink 2 (pymavlink's CRC check),
    assert!(msgs.iter().all(|m| m["crc_ok"] == true), "a bad frame");
    let of = |t: &str| -> Vec<&Value> { msgs.iter().filter(|m| m["type"] == t).collect() };
    let sp = of("SET_POSITION_TARGET_LOCAL_NED");
    let cmds = of("COMMAND_LONG");
    // no setpoint before the vehicle's first heartbeat (0.5 s),
    assert!(!sp.is_empty());
    assert!(
        sp[0]["t"].as_f64().unwrap() >= first_hb,
        "setpoint before the heartbeat"
    );
    for m in &sp {
        let f = &m["fields"];
        assert_eq!(f["coordinate_frame"], 1, "MAV_FRAME_LOCAL_NED");
        assert_eq!(
            (f["target_system"].as_u64(), f["target_component"].as_u64()),
            (Some(1), Some(1))
        );
    }
    // only the land command (no arming or mode switch without --engage),
    assert!(!cmds.is_empty(), "no MAV_CMD_NAV_LAND");
    assert!(
        cmds.iter().all(|c| c["fields"]["command"] == 21),
        "{cmds:?}"
    );
    let t_land = cmds[0]["t"].as_f64().unwrap();
    // and no setpoint after it.
    assert!(sp.iter().all(|m| m["t"].as_f64().unwrap() < t_land));

    // The last tracked position (world frame) is what the hold holds.
    let last_pose: Value = std::fs::read_to_string(&poses)
        .unwrap()
        .lines()
        .rev()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .find(|p| p["valid"] == true)
        .unwrap();
    let hold: Vec<f64> = (0..3)
        .map(|i| last_pose["position_m"][i].as_f64().unwrap())
        .collect();
    let xyz = |m: &Value| -> [f64; 3] {
        let f = &m["fields"];
        [
            f["x"].as_f64().unwrap(),
            f["y"].as_f64().unwrap(),
            f["z"].as_f64().unwrap(),
        ]
    };
    let (streamed, held): (Vec<&&Value>, Vec<&&Value>) = sp.iter().partition(|m| {
        let p = xyz(m);
        (p[1].abs() < 1e-6) && ((p[2] + 1.0).abs() < 1e-6)
    });
    // Streaming: on the ramp (x = 0.1 m/s × time since the first setpoint, to the
    // receiver's timing jitter of a few ms), at ≥ 20 Hz on average.
    assert!(
        streamed.len() >= 10,
        "{} streamed setpoints",
        streamed.len()
    );
    let t0 = streamed[0]["t"].as_f64().unwrap();
    for m in &streamed {
        let dt = m["t"].as_f64().unwrap() - t0;
        let x = xyz(m)[0];
        assert!((x - 0.1 * dt).abs() < 0.01, "x {x} at {dt:.3} s");
    }
    let span = streamed.last().unwrap()["t"].as_f64().unwrap() - t0;
    let rate = (streamed.len() - 1) as f64 / span;
    assert!(rate >= 20.0, "{rate:.1} setpoints per second");
    // Holding: exactly the last tracked pose, until the land command ≈ 3 s after it.
    assert!(!held.is_empty(), "no hold setpoints");
    for m in &held {
        let p = xyz(m);
        for i in 0..3 {
            assert!(
                (p[i] - hold[i]).abs() < 1e-4,
                "held {p:?}, last pose {hold:?}"
            );
        }
    }
    let t_hold = held[0]["t"].as_f64().unwrap();
    assert!(
        (2.0..4.0).contains(&(t_land - t_hold)),
        "hold {t_hold:.2} s, land {t_land:.2} s"
    );
}

#[test]
fn fly_engage_switches_a_px4_vehicle_to_offboard_then_arms_it_and_stops_asking() {
    if !pymavlink("fly_engage_switches_a_px4_vehicle_to_offboard_then_arms_it_and_stops_asking") {
        return;
    }
    // Given 90 frame sets at 20 FPS (4.5 s of tracking) and the ramp schedule,
    let f = Flight::new("engage", 90, &["--fps", "20"]);
    let (rig, body, frames, scenario) = (&f.rig, &f.body, &f.frames, &f.scenario);
    let dir = &f.dir;
    // and a PX4 vehicle (pymavlink) that answers after 0.3 s and obeys mode and arming
    // commands as PX4 does (arming only in OFFBOARD),
    let (mut vehicle, port, printed) = spawn_vehicle(&["7", "0.3", "obey"]);
    // when flying with --engage,
    let o = kestrel(&[
        "fly",
        "--rig",
        s(rig),
        "--body",
        s(body),
        "--frames",
        s(frames),
        "--out",
        s(&dir.join("p.jsonl")),
        "--mavlink",
        &format!("udpout:127.0.0.1:{port}"),
        "--scenario",
        s(scenario),
        "--engage",
        "--linger-s",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let msgs: Vec<Value> = printed.join().unwrap();
    assert!(vehicle.wait().unwrap().success());
    let msgs = &msgs[..msgs.len() - 1];
    let t = |m: &Value| m["t"].as_f64().unwrap();
    let of = |typ: &str| -> Vec<&Value> { msgs.iter().filter(|m| m["type"] == typ).collect() };
    let commands = of("COMMAND_LONG");
    let with = |c: u64| -> Vec<&&Value> {
        commands
            .iter()
            .filter(|m| m["fields"]["command"] == c)
            .collect()
    };
    let (set_mode, arm) = (with(176), with(400));
    let first_sp = t(of("SET_POSITION_TARGET_LOCAL_NED")[0]);
    let states = of("VEHICLE_STATE");
    let switched = states
        .iter()
        .find(|m| (m["fields"]["custom_mode"].as_u64().unwrap() >> 16) & 0xFF == 6)
        .map(|m| t(m))
        .expect("the vehicle never switched to OFFBOARD");
    let armed = states
        .iter()
        .find(|m| m["fields"]["base_mode"].as_u64().unwrap() & 128 != 0)
        .map(|m| t(m))
        .expect("the vehicle was never armed");
    // then the mode command (PX4 main mode 6) comes after 1 s of setpoints (PX4 refuses
    // OFFBOARD without a stream), the arm command only once the heartbeat shows OFFBOARD,
    // and neither is repeated after the heartbeats (every 0.25 s) show it done: a command
    // is repeated once a second at most, so nothing is sent 0.5 s after the change;
    assert!(!set_mode.is_empty() && !arm.is_empty(), "{commands:?}");
    assert!(t(set_mode[0]) >= first_sp + 0.95, "mode switch too early");
    assert!(set_mode.iter().all(|m| m["fields"]["param2"] == 6.0));
    assert!(
        set_mode.iter().all(|m| t(m) <= switched + 0.5),
        "{set_mode:?}"
    );
    assert!(arm.iter().all(|m| t(m) > switched), "armed before OFFBOARD");
    assert!(arm.iter().all(|m| m["fields"]["param1"] == 1.0));
    assert!(arm.iter().all(|m| t(m) <= armed + 0.5), "{arm:?}");
    // and the vehicle's acknowledgements and its armed state are reported.
    let acks = &doc["mavlink"]["offboard"]["acks"];
    assert!(
        acks.as_array()
            .unwrap()
            .iter()
            .any(|a| a["command"] == 176 && a["result"] == 0),
        "{acks}"
    );
    assert!(
        acks.as_array()
            .unwrap()
            .iter()
            .any(|a| a["command"] == 400 && a["result"] == 0),
        "{acks}"
    );
    let status = doc["mavlink"]["vehicle"].as_str().unwrap();
    assert!(status.contains("ARMED"), "{status}");
    // While flying, the vehicle's status line went to stderr once a second: disarmed
    // before the engage, armed after it.
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("vehicle 1:"))
        .collect();
    assert!(lines.len() >= 3, "{err}");
    assert!(lines.first().unwrap().contains("disarmed"), "{lines:?}");
    assert!(lines.iter().any(|l| l.contains("ARMED")), "{lines:?}");
}

/// The `/vehicle/*` messages of a recording: (topic, log time, JSON).
fn vehicle_messages(path: &std::path::Path) -> Vec<(String, u64, Value)> {
    let mut reader = kestrel_record::McapReader::open(path).unwrap();
    let mut out = Vec::new();
    while reader
        .next_entry(|e| {
            if let kestrel_record::Entry::Other {
                topic,
                log_time,
                data,
            } = e
                && topic.starts_with("/vehicle/")
            {
                out.push((
                    topic.to_string(),
                    log_time,
                    serde_json::from_slice(data).unwrap(),
                ));
            }
            Ok(())
        })
        .unwrap()
        .is_some()
    {}
    out
}
