#![allow(clippy::unwrap_used, clippy::expect_used)]
//! pymavlink, a decoder nobody here wrote, reads what the sink sends (CRC, message ids,
//! sequence numbers, frame ids, covariance indices, quaternion convention), and writes
//! what a PX4 vehicle sends for the sink to read back.
//!
//! Needs python3 with `pymavlink` (PyPI, tested with 2.4.50): without it the tests print
//! `SKIPPED …` on stderr and pass, unless `KESTREL_REQUIRE_PYMAVLINK=1`.

mod common;

use common::*;
use kestrel_mavlink::{MavlinkConfig, MavlinkSink, PoseMessages};
use kestrel_pipeline::Sink;
use kestrel_track::{FrameOfReference, WorldFrame};
use kestrel_types::FrameSet;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;

fn f(v: &Value) -> f64 {
    match v {
        Value::String(s) if s == "NaN" => f64::NAN,
        v => v.as_f64().unwrap(),
    }
}

/// The sink's datagrams for: 3 poses at 15 Hz yawed 30° (moving +x at 0.3 m/s), one lost
/// set, one more pose; written to a file, decoded by pymavlink.
fn decoded(messages: PoseMessages, test: &str) -> Vec<Value> {
    let link = MemLink::default();
    let config = MavlinkConfig {
        messages,
        ..MavlinkConfig::default()
    };
    let mut sink = MavlinkSink::new(link.clone(), ManualClock::default(), config);
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    let set = FrameSet::new(2);
    let yaw = 30f64.to_radians();
    let dt_ns = 66_666_667u64;
    for k in 0..5u64 {
        let t_ns = 1_000_000_000 + k * dt_ns;
        let out = if k == 3 {
            lost(k, t_ns)
        } else {
            let pose = Isometry3::from_parts(
                Translation3::new(1.0 + 0.3 * (k as f64 * dt_ns as f64 * 1e-9), -0.5, -1.2),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            );
            with_pose(k, t_ns, pose, 0.001)
        };
        sink.on_set(&set, &out, &ctx(&world)).unwrap();
    }
    let bytes: Vec<u8> = link.sent.borrow().concat();
    let path = scratch(&format!("{test}.bin"));
    std::fs::write(&path, &bytes).unwrap();
    let out = peer(&["decode", path.to_str().unwrap()]);
    std::fs::remove_file(&path).unwrap();
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn pymavlink_decodes_odometry_heartbeat_and_timesync() {
    if !pymavlink("pymavlink_decodes_odometry_heartbeat_and_timesync") {
        return;
    }
    let msgs = decoded(PoseMessages::Odometry, "odometry");
    // Given a HEARTBEAT and a TIMESYNC request at the first set, then one ODOMETRY a set.
    let types: Vec<&str> = msgs.iter().map(|m| m["type"].as_str().unwrap()).collect();
    assert_eq!(
        types,
        [
            "HEARTBEAT",
            "TIMESYNC",
            "ODOMETRY",
            "ODOMETRY",
            "ODOMETRY",
            "ODOMETRY",
            "ODOMETRY"
        ]
    );
    for (k, m) in msgs.iter().enumerate() {
        assert_eq!(m["crc_ok"], true);
        assert_eq!(m["v2"], true, "MAVLink 2 framing");
        assert_eq!(
            m["seq"].as_u64().unwrap(),
            k as u64,
            "consecutive sequence numbers"
        );
        assert_eq!(m["sysid"], 1);
        assert_eq!(m["compid"], 197);
    }
    let hb = &msgs[0]["fields"];
    assert_eq!(hb["type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER");
    assert_eq!(hb["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
    assert_eq!(hb["mavlink_version"], 3);
    assert_eq!(msgs[1]["fields"]["tc1"], 0, "a request");

    let odo: Vec<&Value> = msgs[2..].iter().map(|m| &m["fields"]).collect();
    let dt_ns = 66_666_667u64;
    let yaw = 30f64.to_radians();
    for (k, o) in odo.iter().enumerate() {
        assert_eq!(o["frame_id"], 20, "MAV_FRAME_LOCAL_FRD");
        assert_eq!(o["child_frame_id"], 12, "MAV_FRAME_BODY_FRD");
        assert_eq!(o["estimator_type"], 2, "MAV_ESTIMATOR_TYPE_VISION");
        assert_eq!(o["reset_counter"], 0);
        // time_usec: the capture time in µs (truncated).
        let t_ns = 1_000_000_000 + k as u64 * dt_ns;
        assert_eq!(o["time_usec"].as_u64().unwrap(), t_ns / 1000);
    }
    // The lost set: quality −1, NaN pose.
    assert_eq!(odo[3]["quality"], -1);
    assert!(f(&odo[3]["x"]).is_nan());
    assert!(f(&odo[3]["pose_covariance"][0]).is_nan());
    for k in [0usize, 1, 2, 4] {
        let o = odo[k];
        // residual 1 mm of 20 mm worst: round(100 − 99·0.05) = 95.
        assert_eq!(o["quality"], 95);
        let x = 1.0 + 0.3 * (k as f64 * dt_ns as f64 * 1e-9);
        // f32 on the wire: relative error ≤ 2⁻²⁴.
        assert!((f(&o["x"]) - x).abs() < 1e-6);
        assert!((f(&o["y"]) + 0.5).abs() < 1e-6);
        assert!((f(&o["z"]) + 1.2).abs() < 1e-6);
        // A yaw ψ about z (down) is q = (cos ψ/2, 0, 0, sin ψ/2), w first.
        let q: Vec<f64> = o["q"].as_array().unwrap().iter().map(f).collect();
        let want = [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()];
        for i in 0..4 {
            assert!((q[i] - want[i]).abs() < 1e-6, "q = {q:?}, want {want:?}");
        }
        // Covariance: the diagonal at 0, 6, 11 (position) and 15, 18, 20 (attitude),
        // positive and finite; every other entry 0.
        let cov: Vec<f64> = o["pose_covariance"]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .collect();
        assert_eq!(cov.len(), 21);
        // σ_m = 1 mm·√(4/6), σ_p = σ_m/2 = 0.41 mm → the 2 mm floor; attitude: L = 0.2 m,
        // σ_m/(0.2·2) = 2 mrad → the 10 mrad floor.
        for (i, &c) in cov.iter().enumerate() {
            match i {
                0 | 6 | 11 => assert!((c - 0.002f64.powi(2)).abs() < 1e-10, "cov[{i}] = {c}"),
                15 | 18 | 20 => assert!((c - 0.01f64.powi(2)).abs() < 1e-9, "cov[{i}] = {c}"),
                _ => assert_eq!(c, 0.0, "cov[{i}]"),
            }
        }
    }
    // Velocity: none for the first pose, nor right after the loss... the pose after the
    // loss is 2 frames (133 ms ≤ 200 ms) from the last one, so it has one.
    assert!(f(&odo[0]["vx"]).is_nan());
    assert!(f(&odo[0]["velocity_covariance"][0]).is_nan());
    for k in [1usize, 2, 4] {
        let o = odo[k];
        // 0.3 m/s along world x, in the body frame yawed 30°: (0.3 cos ψ, −0.3 sin ψ, 0).
        assert!(
            (f(&o["vx"]) - 0.3 * yaw.cos()).abs() < 1e-4,
            "vx {}",
            o["vx"]
        );
        assert!(
            (f(&o["vy"]) + 0.3 * yaw.sin()).abs() < 1e-4,
            "vy {}",
            o["vy"]
        );
        assert!(f(&o["vz"]).abs() < 1e-4);
        assert!(f(&o["yawspeed"]).abs() < 1e-4);
        let vc: Vec<f64> = o["velocity_covariance"]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .collect();
        assert!(vc.iter().all(|c| c.is_finite()));
        for i in [0, 6, 11, 15, 18, 20] {
            assert!(vc[i] > 0.0);
        }
    }
}

#[test]
fn pymavlink_decodes_vision_position_and_speed() {
    if !pymavlink("pymavlink_decodes_vision_position_and_speed") {
        return;
    }
    let msgs = decoded(PoseMessages::VisionPositionEstimate, "vision");
    let types: Vec<&str> = msgs.iter().map(|m| m["type"].as_str().unwrap()).collect();
    // No velocity at the first pose; nothing while lost (no quality field to say so).
    assert_eq!(
        types,
        [
            "HEARTBEAT",
            "TIMESYNC",
            "VISION_POSITION_ESTIMATE",
            "VISION_POSITION_ESTIMATE",
            "VISION_SPEED_ESTIMATE",
            "VISION_POSITION_ESTIMATE",
            "VISION_SPEED_ESTIMATE",
            "VISION_POSITION_ESTIMATE",
            "VISION_SPEED_ESTIMATE",
        ]
    );
    assert!(msgs.iter().all(|m| m["crc_ok"] == true));
    let vpe = &msgs[2]["fields"];
    assert!((f(&vpe["yaw"]) - 30f64.to_radians()).abs() < 1e-6);
    assert!(f(&vpe["roll"]).abs() < 1e-6 && f(&vpe["pitch"]).abs() < 1e-6);
    assert!((f(&vpe["x"]) - 1.0).abs() < 1e-6);
    let cov: Vec<f64> = vpe["covariance"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    assert!(cov[0] > 0.0 && cov[20] > 0.0 && cov[1] == 0.0);
    let vse = &msgs[4]["fields"];
    // World-frame velocity: 0.3 m/s along x.
    assert!((f(&vse["x"]) - 0.3).abs() < 1e-4);
    assert!(f(&vse["y"]).abs() < 1e-4);
    let c: Vec<f64> = vse["covariance"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    assert!(c[0] > 0.0 && c[4] > 0.0 && c[8] > 0.0 && c[1] == 0.0);
}

#[test]
fn vehicle_written_by_pymavlink_is_read_back() {
    if !pymavlink("vehicle_written_by_pymavlink_is_read_back") {
        return;
    }
    let path = scratch("vehicle.bin");
    peer(&["vehicle", path.to_str().unwrap()]);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let link = MemLink::default();
    let clock = ManualClock::default();
    clock.0.set(5_000_000_000);
    let mut sink = MavlinkSink::new(link.clone(), clock, MavlinkConfig::default());
    // Given the vehicle's bytes, garbage and a bad CRC included, in one datagram.
    link.inbox.borrow_mut().push_back(bytes);
    sink.poll();
    let s = sink.status();
    let hb = s.heartbeat.expect("the vehicle's heartbeat");
    assert!(hb.armed());
    assert_eq!(hb.mode(), "OFFBOARD");
    assert_eq!(hb.system_id, 1);
    let a = s.attitude.unwrap();
    assert_eq!(a.time_boot_ms, 12345);
    assert!((a.yaw - 1.5).abs() < 1e-6);
    let p = s.local_position.unwrap();
    assert_eq!((p.x, p.y, p.z), (1.0, -2.0, -0.5));
    let imu = s.imu.unwrap();
    assert!((imu.acc[2] + 9.81).abs() < 1e-5);
    assert_eq!(
        s.status_texts.last().unwrap().text,
        "EKF2 IMU0 is using external vision"
    );
    assert!(s.line().contains("ARMED OFFBOARD"));
    let stats = sink.stats();
    assert_eq!(stats.received.frames, 6);
    assert_eq!(stats.received.bad_crc, 1);
    assert!(stats.received.garbage_bytes > 0);
    // The TIMESYNC request is answered: tc1 = our now, ts1 echoed.
    let sent = link.take_frames();
    assert_eq!(sent.len(), 1);
    match &sent[0].1 {
        kestrel_mavlink::messages::Message::Timesync(t) => {
            assert_eq!(t.tc1, 5_000_000_000);
            assert_eq!(t.ts1, 123456789);
        }
        other => panic!("expected TIMESYNC, got {other:?}"),
    }
    // pymavlink reads the reply too (its dialect may predate the target extension
    // fields; MAVLink 2 lets it ignore them).
    let reply_path = scratch("reply.bin");
    std::fs::write(&reply_path, link_bytes(&sent[0].0)).unwrap();
    let decoded = peer(&["decode", reply_path.to_str().unwrap()]);
    std::fs::remove_file(&reply_path).unwrap();
    let got: Value = serde_json::from_str(decoded.lines().next().unwrap()).unwrap();
    assert_eq!(got["type"], "TIMESYNC");
    assert_eq!(got["fields"]["tc1"], 5_000_000_000i64);
    assert_eq!(got["fields"]["ts1"], 123456789);
}

/// A received frame packed again as it was (MAVLink 2).
fn link_bytes(f: &kestrel_mavlink::wire::RawFrame) -> Vec<u8> {
    let mut out = Vec::new();
    kestrel_mavlink::wire::pack_v2(
        &mut out,
        f.header,
        kestrel_mavlink::wire::crc_extra(f.header.msg_id).unwrap(),
        &f.payload,
    );
    out
}
