//! `kestrel track --record` then `kestrel replay` (issue 9): the replay of a recording
//! gives the original poses byte for byte, through the same pipeline, with the rig and
//! body taken from the recording; a recording cut short replays its complete part.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;
use cli::{kestrel, root, s};

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_replay_gives_the_recorded_poses_byte_for_byte() {
    let dir = cli::tmp_dir("kestrel-replay", "roundtrip");
    let (rig, body) = (
        root().join("configs/paper_rig.toml"),
        root().join("configs/quad.toml"),
    );
    let frames = dir.join("frames");
    // The webcam model: MJPEG-like compression and noise, so bit-exactness is not trivial.
    let o = cli::render_example(&dir, &frames, 6, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (live, rec) = (dir.join("live.jsonl"), dir.join("run.mcap"));
    let o = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(&frames),
        "--out",
        s(&live),
        "--record",
        s(&rec),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["recording"]["sets"], 6);
    assert!(doc["valid_poses"].as_u64().unwrap() >= 5, "{doc}");
    // The latency figures the issue asks for are reported.
    for k in ["median", "p99", "max"] {
        assert!(doc["latency_ms"][k].as_f64().unwrap() > 0.0, "{doc}");
    }
    // Given the recording alone (no rig, no body, no frames), when replayed, then every
    // pose equals the recorded one and poses.jsonl is the same file.
    let replayed = dir.join("replay.jsonl");
    let o = kestrel(&["replay", s(&rec), "--out", s(&replayed), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (
            doc["poses_identical"].as_u64(),
            doc["poses_different"].as_u64()
        ),
        (Some(6), Some(0))
    );
    assert_eq!(
        std::fs::read(&live).unwrap(),
        std::fs::read(&replayed).unwrap()
    );
    // Given the file cut in the middle (a crash), the complete part replays.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = kestrel(&["replay", s(&cut), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = doc["frames"].as_u64().unwrap();
    assert!((1..6).contains(&n), "{doc}");
    assert_eq!(doc["poses_different"], 0);
    assert!(stderr(&o).contains("warning"), "{}", stderr(&o));
}

#[test]
fn track_sends_the_vehicle_odometry_over_mavlink() {
    // Given a UDP listener standing in for the vehicle, when a folder is tracked with
    // --mavlink udpout:127.0.0.1:PORT, then one MAVLink 2 ODOMETRY (#331) arrives per frame
    // set (valid or lost), and --json counts what was sent. (The message contents are
    // checked against pymavlink in kestrel-mavlink's tests.)
    let dir = cli::tmp_dir("kestrel-replay", "mavlink");
    let (rig, body) = (
        root().join("configs/paper_rig.toml"),
        root().join("configs/quad.toml"),
    );
    let frames = dir.join("frames");
    let o = cli::render_example(&dir, &frames, 4, &["--camera-model", "ideal"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let url = format!("udpout:{}", vehicle.local_addr().unwrap());
    let o = kestrel(&[
        "track",
        "--rig",
        s(&rig),
        "--body",
        s(&body),
        "--frames",
        s(&frames),
        "--out",
        s(&dir.join("p.jsonl")),
        "--mavlink",
        &url,
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        doc["mavlink"]["poses"].as_u64().unwrap() + doc["mavlink"]["lost"].as_u64().unwrap(),
        4,
        "{doc}"
    );
    vehicle.set_nonblocking(true).unwrap();
    let (mut odometry, mut buf) = (0, [0u8; 2048]);
    while let Ok(n) = vehicle.recv(&mut buf) {
        // MAVLink 2: STX 0xFD, len, incompat, compat, seq, sysid, compid, msgid (3 bytes LE).
        let mut i = 0;
        while i + 10 <= n {
            if buf[i] != 0xFD {
                i += 1;
                continue;
            }
            let len = buf[i + 1] as usize;
            let id =
                u32::from(buf[i + 7]) | u32::from(buf[i + 8]) << 8 | u32::from(buf[i + 9]) << 16;
            odometry += usize::from(id == 331);
            i += 12 + len; // header 10 + payload + CRC 2 (no signature)
        }
    }
    assert_eq!(odometry, 4, "ODOMETRY frames received");
}
