//! Shared test helpers: an in-memory link, a scripted clock, station outputs built from
//! known poses, the pymavlink gate.
#![allow(dead_code)]

use kestrel_mavlink::messages::Message;
use kestrel_mavlink::wire::{Parsed, Parser, RawFrame};
use kestrel_mavlink::{Clock, Datagram, MavlinkError};
use kestrel_pipeline::SetContext;
use kestrel_track::{InvalidPose, StationOutput, Triangulation, WorldFrame};
use kestrel_types::{BodyPose, Marker3};
use nalgebra::{Isometry3, Point3};
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::io::Write;
use std::rc::Rc;

/// Datagrams sent, and datagrams waiting to be received.
#[derive(Clone, Default)]
pub struct MemLink {
    pub sent: Rc<RefCell<Vec<Vec<u8>>>>,
    pub inbox: Rc<RefCell<VecDeque<Vec<u8>>>>,
}

impl Datagram for MemLink {
    fn send(&mut self, bytes: &[u8]) -> Result<bool, MavlinkError> {
        self.sent.borrow_mut().push(bytes.to_vec());
        Ok(true)
    }
    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError> {
        Ok(self.inbox.borrow_mut().pop_front().map(|d| {
            buf[..d.len()].copy_from_slice(&d);
            d.len()
        }))
    }
}

impl MemLink {
    /// Everything sent so far, decoded by our own parser, and forgets it.
    pub fn take_frames(&self) -> Vec<(RawFrame, Message)> {
        let mut parser = Parser::new();
        let mut out = Vec::new();
        for d in self.sent.borrow_mut().drain(..) {
            parser.push(&d, &mut |p| {
                if let Parsed::Frame(f) = p {
                    let m = Message::decode(&f).unwrap();
                    out.push((f, m));
                }
            });
        }
        out
    }
}

/// A clock the test sets.
#[derive(Clone, Default)]
pub struct ManualClock(pub Rc<Cell<u64>>);

impl Clock for ManualClock {
    fn now_ns(&mut self) -> u64 {
        self.0.get()
    }
}

/// The paper's quad: four markers 0.2 m from the centre, front, right, back, left.
pub fn body_markers() -> Vec<Point3<f64>> {
    vec![
        Point3::new(0.2, 0.0, 0.0),
        Point3::new(0.0, 0.2, 0.0),
        Point3::new(-0.2, 0.0, 0.0),
        Point3::new(0.0, -0.2, 0.0),
    ]
}

/// A station output with a pose `ref_from_body` (the world origin is the identity, so
/// this is also `world_from_body`).
pub fn with_pose(index: u64, t_ns: u64, pose: Isometry3<f64>, residual_m: f64) -> StationOutput {
    let markers: Vec<Marker3> = body_markers()
        .iter()
        .enumerate()
        .map(|(k, p)| Marker3 {
            marker: k,
            point_in_ref_m: pose * p,
            residual_px: 0.3,
            cameras: vec![0, 1],
        })
        .collect();
    StationOutput {
        index,
        t_capture_ns: Some(t_ns),
        detections: Vec::new(),
        triangulation: Triangulation {
            markers,
            ..Triangulation::default()
        },
        pose: Ok(BodyPose {
            t_ns,
            ref_from_body: pose,
            residual_m,
            markers_used: vec![0, 1, 2, 3],
        }),
        pose_in_frame: Some(pose),
        world_from_body: Some(pose),
        full_search_retry: false,
        stage_times: None,
    }
}

/// A station output without a pose (tracking lost).
pub fn lost(index: u64, t_ns: u64) -> StationOutput {
    StationOutput {
        index,
        t_capture_ns: Some(t_ns),
        detections: Vec::new(),
        triangulation: Triangulation::default(),
        pose: Err(InvalidPose::TooFewMarkers { found: Vec::new() }),
        pose_in_frame: None,
        world_from_body: None,
        full_search_retry: false,
        stage_times: None,
    }
}

pub fn ctx(world: &WorldFrame) -> SetContext<'_> {
    SetContext {
        missing: &[],
        missing_kind: &[],
        latency_ns: None,
        decode_ns: None,
        world,
    }
}

/// Whether python3 with pymavlink is here. Without it: a visible `SKIPPED` on stderr
/// (written to the handle, past the test harness's capture), or a failure when
/// `KESTREL_REQUIRE_PYMAVLINK=1`.
pub fn pymavlink(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import pymavlink.dialects.v20.common"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return true;
    }
    if std::env::var("KESTREL_REQUIRE_PYMAVLINK").as_deref() == Ok("1") {
        panic!(
            "{test}: python3 with pymavlink is required (KESTREL_REQUIRE_PYMAVLINK=1): pip install pymavlink==2.4.50"
        );
    }
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: python3 with pymavlink not found (pip install pymavlink==2.4.50)"
    );
    false
}

/// Runs `tests/pymavlink_peer.py` with `args`; its stdout.
pub fn peer(args: &[&str]) -> String {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pymavlink_peer.py");
    let out = std::process::Command::new("python3")
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pymavlink_peer.py {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A scratch file path unique to this test process (the test removes it).
pub fn scratch(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("kestrel-mavlink-{}-{name}", std::process::id()))
}
