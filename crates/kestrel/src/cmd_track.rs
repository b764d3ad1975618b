//! `kestrel track`: the tracking pipeline over a frame folder (`--frames`) or the rig's
//! live cameras (`--live`) → `poses.jsonl`, optionally recorded (`--record run.mcap`).
//! Wiring only: the source is a `FrameSource`, the loop and the summary are
//! `kestrel_pipeline`'s, the tracker is the `GroundStation`.

use crate::cmd_live::LiveArgs;
use crate::report::{WallClock, progress};
use anyhow::Context;
use kestrel_io::{FolderSource, FrameFolder};
use kestrel_pipeline::{McapSink, PoseLineBuilder, PosesJsonl, Sink, TrackSummary};
use kestrel_record::{McapRecorder, RecorderConfig};
use kestrel_track::{FrameOfReference, GroundStation, StationConfig};
use kestrel_types::{FrameSet, FrameSource};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `kestrel track`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The rig file (cameras; with `--live`, each camera's `device`).
    #[arg(long)]
    pub rig: PathBuf,
    /// The body file (markers).
    #[arg(long)]
    pub body: PathBuf,
    /// The frame folder: `DIR/<camera>/<index:06>.png` (+ optional `timestamps.csv`).
    #[arg(long, required_unless_present = "live", conflicts_with = "live")]
    pub frames: Option<PathBuf>,
    /// Track the rig's cameras live (V4L2) until Ctrl-C, with a status line on stderr.
    #[arg(long)]
    pub live: bool,
    /// Where to write one JSON line per frame set.
    #[arg(long)]
    pub out: PathBuf,
    /// Also record the frames as captured, the detections and the poses into this MCAP
    /// file (`kestrel replay` runs the pipeline on it again; Foxglove opens it).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Frame rate used for frame times when the folder has no timestamps.csv.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub fps: f64,
    /// Report poses relative to camera 0 or to the world frame (the vehicle's start pose:
    /// the rig's stored origin, else the first valid pose).
    #[arg(long, value_enum, default_value_t = Reference::Camera)]
    pub frame_of_reference: Reference,
    /// Largest reprojection residual a correct marker correspondence may have, pixels
    /// (raise it for a rig whose calibration is rough).
    #[arg(long, default_value_t = kestrel_geometry::TriangulationConfig::default().max_residual_px, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub max_residual_px: f64,
    /// Send the vehicle its pose over MAVLink 2 (PX4, ArduPilot): udpout:HOST:PORT (send
    /// there) or udpin:HOST:PORT (listen, answer the last sender). serial: is not
    /// supported yet (use a UDP bridge such as mavlink-router).
    #[arg(long, value_name = "URL", value_parser = parse_mavlink_url)]
    pub mavlink: Option<kestrel_mavlink::LinkUrl>,
    /// With --mavlink: VISION_POSITION_ESTIMATE + VISION_SPEED_ESTIMATE instead of ODOMETRY.
    #[arg(long, requires = "mavlink")]
    pub mavlink_vision_position_estimate: bool,
    /// Live camera settings (with `--live`).
    #[command(flatten)]
    pub camera: LiveArgs,
    /// Print the summary as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--frame-of-reference` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Reference {
    /// Camera 0 of the rig.
    Camera,
    /// The vehicle's start pose (paper eqs. 15–16).
    World,
}

/// Runs `kestrel track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = kestrel_io::read_rig(&args.rig)?;
    let body = kestrel_io::read_body(&args.body)?;
    match &args.frames {
        Some(dir) => {
            let folder = FrameFolder::open(dir, &rig, args.fps)?;
            let total = folder.frame_count;
            let source = FolderSource::new(folder, &rig).keep_png_bytes(args.record.is_some());
            let summary = track(source, &rig, &body, &args, total)?;
            if summary.sets_with_an_image == 0 {
                return Err(crate::report::Exit {
                    code: crate::report::exit::NO_FRAME_READ,
                    message: format!(
                        "none of the {} frame(s) in {} could be read (first error: {}); {} lists every frame",
                        summary.sets,
                        dir.display(),
                        summary
                            .first_unreadable
                            .as_ref()
                            .map_or("unknown", |(_, why)| why.as_str()),
                        args.out.display()
                    ),
                }
                .into());
            }
            Ok(())
        }
        None => {
            let live = crate::cmd_live::open_live(&rig, &args.camera)?;
            track(StatusLine::new(live), &rig, &body, &args, 0).map(|_| ())
        }
    }
}

/// The pipeline from `source` into `poses.jsonl` (and the recording), with the summary
/// on stderr or as JSON; `total` is the number of sets when known (0: until the source
/// ends or Ctrl-C).
fn track<S: FrameSource>(
    mut source: S,
    rig: &kestrel_types::Rig,
    body: &kestrel_types::Body,
    args: &Args,
    total: usize,
) -> anyhow::Result<TrackSummary> {
    let mut config = StationConfig {
        frame_of_reference: match args.frame_of_reference {
            Reference::Camera => FrameOfReference::Camera,
            Reference::World => FrameOfReference::World,
        },
        ..StationConfig::default()
    };
    config.tracker.triangulation.max_residual_px = args.max_residual_px;
    let mode = config.frame_of_reference;
    let mut station = GroundStation::new(rig, body, config)
        .with_context(|| format!("{}: cannot track with this rig", args.rig.display()))?;

    let file = std::fs::File::create(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let builder = PoseLineBuilder::new(
        station.tracker().camera_names(),
        station.tracker().marker_names(),
        mode,
    );
    let mut poses = PosesJsonl::new(
        &args.out.display().to_string(),
        builder,
        std::io::BufWriter::new(file),
    );
    let mut recording = match &args.record {
        Some(path) => Some(McapSink::new(open_recorder(
            path, &args.rig, &args.body, rig,
        )?)),
        None => None,
    };
    let mut mavlink = match &args.mavlink {
        Some(url) => Some(open_mavlink(
            url,
            args.mavlink_vision_position_estimate,
            args.live,
        )?),
        None => None,
    };
    // The vehicle link first: its latency excludes the file sinks, and the pose goes out
    // before anything is written.
    let mut sinks: Vec<&mut dyn Sink> = Vec::new();
    if let Some(m) = mavlink.as_mut() {
        sinks.push(m);
    }
    sinks.push(&mut poses);
    if let Some(r) = recording.as_mut() {
        sinks.push(r);
    }
    let start = Instant::now();
    let stop = crate::cmd_live::stop_on_ctrl_c()?;
    let summary = kestrel_pipeline::run(
        &mut source,
        &mut station,
        &mut sinks,
        &mut WallClock::new(),
        stop,
        &mut |n| progress(n as usize, total, start, "frames"),
    )?;
    let wall_s = start.elapsed().as_secs_f64();
    let rec_summary = recording.as_ref().and_then(McapSink::summary);

    if args.json {
        let mut doc = summary.to_json();
        doc["frame_of_reference"] = json!(mode.as_str());
        doc["wall_s"] = json!(wall_s);
        doc["out"] = json!(args.out.display().to_string());
        if let (Some(p), Some(r)) = (&args.record, rec_summary) {
            doc["recording"] = json!({"file": p.display().to_string(), "sets": r.sets,
                "messages": r.messages, "bytes": r.bytes});
        }
        if let Some(m) = &mavlink {
            doc["mavlink"] = mavlink_json(m);
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        eprintln!(
            "\ntracked {} frames: {} valid poses, {} invalid → {}",
            summary.sets,
            summary.valid,
            summary.sets - summary.valid,
            args.out.display()
        );
        if let (Some(p), Some(r)) = (&args.record, rec_summary) {
            eprintln!(
                "recorded {} sets ({:.1} MB) → {}",
                r.sets,
                r.bytes as f64 / 1e6,
                p.display()
            );
        }
        if let Some(m) = &mavlink {
            let st = m.stats();
            eprintln!(
                "mavlink: {} sent, {} dropped; {}",
                st.sent,
                st.dropped,
                m.status().line()
            );
        }
        eprint!("{}", summary.table());
    }
    Ok(summary)
}

/// `--mavlink URL` values.
pub fn parse_mavlink_url(s: &str) -> Result<kestrel_mavlink::LinkUrl, String> {
    kestrel_mavlink::LinkUrl::parse(s).map_err(|e| e.to_string())
}

/// The MAVLink sink with the binary's clock.
pub type MavSink = kestrel_mavlink::MavlinkSink<kestrel_mavlink::UdpLink, Box<dyn FnMut() -> u64>>;

/// Opens the vehicle link. TIMESYNC's "now" must be on the capture timeline: live V4L2
/// frames are stamped on CLOCK_MONOTONIC, files with their own times.
pub fn open_mavlink(
    url: &kestrel_mavlink::LinkUrl,
    vision_position: bool,
    live: bool,
) -> anyhow::Result<MavSink> {
    use kestrel_mavlink::{MavlinkConfig, MavlinkSink, PoseMessages};
    let link = kestrel_mavlink::open(url)?;
    let config = MavlinkConfig {
        messages: if vision_position {
            PoseMessages::VisionPositionEstimate
        } else {
            PoseMessages::Odometry
        },
        ..MavlinkConfig::default()
    };
    #[cfg(feature = "v4l2")]
    if live {
        use kestrel_capture::Clock as _;
        let clock: Box<dyn FnMut() -> u64> = Box::new(|| kestrel_capture::MonotonicClock.now_ns());
        return Ok(MavlinkSink::new(link, clock, config));
    }
    let _ = live;
    let t0 = Instant::now();
    let clock: Box<dyn FnMut() -> u64> = Box::new(move || t0.elapsed().as_nanos() as u64);
    Ok(MavlinkSink::new(link, clock, config))
}

/// The link's figures for `--json`.
pub fn mavlink_json(m: &MavSink) -> serde_json::Value {
    let s = m.stats();
    json!({
        "sent": s.sent, "dropped": s.dropped, "poses": s.poses, "lost": s.lost,
        "heartbeats": s.heartbeats, "resets": s.resets,
        "latency_ms": m.latency().map(|l| l.to_json()),
        "timesync": m.timesync().map(|e| json!({"offset_ms": e.offset_ns as f64 * 1e-6,
            "rtt_ms": e.rtt_ns as f64 * 1e-6, "samples": e.samples, "converged": e.converged})),
        "received": {"frames": s.received.frames, "bad_crc": s.received.bad_crc,
            "unknown": s.received.unknown, "garbage_bytes": s.received.garbage_bytes},
        "vehicle": m.status().line(),
    })
}

/// A recorder for `rig`'s cameras, holding the rig and body files' text so that a replay
/// needs nothing else.
pub fn open_recorder(
    path: &Path,
    rig_path: &Path,
    body_path: &Path,
    rig: &kestrel_types::Rig,
) -> anyhow::Result<McapRecorder> {
    let mut config = RecorderConfig::new(rig.cameras.iter().map(|c| c.name.clone()).collect());
    config.rig_toml = Some(
        std::fs::read_to_string(rig_path)
            .with_context(|| format!("{}: cannot read", rig_path.display()))?,
    );
    config.body_toml = Some(
        std::fs::read_to_string(body_path)
            .with_context(|| format!("{}: cannot read", body_path.display()))?,
    );
    Ok(McapRecorder::create(path, config)?)
}

/// A live source that prints its status line (FPS per camera, dropped frames, skew) about
/// once a second.
struct StatusLine<S> {
    inner: S,
    last: Instant,
}

impl<S> StatusLine<S> {
    fn new(inner: S) -> Self {
        StatusLine {
            inner,
            last: Instant::now(),
        }
    }
}

impl FrameSource for StatusLine<crate::cmd_live::LiveSource> {
    type Error = kestrel_capture::CaptureError;
    fn camera_count(&self) -> usize {
        self.inner.camera_count()
    }
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, Self::Error> {
        let more = self.inner.next_set(set)?;
        if self.last.elapsed().as_secs_f64() >= 1.0 {
            self.last = Instant::now();
            eprintln!("{}", self.inner.status());
        }
        Ok(more)
    }
}
