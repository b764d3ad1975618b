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
use std::sync::{Arc, Mutex};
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
    /// there), udpin:HOST:PORT (listen, answer the last sender) or serial:DEVICE:BAUD
    /// (a telemetry radio or the flight controller's USB port, e.g.
    /// serial:/dev/ttyUSB0:921600).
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
    run_with(args, None)
}

/// What `kestrel fly` adds to `kestrel track`: setpoints for the vehicle.
pub struct FlyPlan {
    /// The setpoint state machine's settings.
    pub offboard: kestrel_mavlink::OffboardConfig,
    /// Time since the stream began, s → setpoint (world frame).
    pub schedule: Box<dyn FnMut(f64) -> kestrel_types::Setpoint + Send>,
    /// Seconds the link stays up after the frames end (or after Ctrl-C, holding).
    pub linger_s: f64,
}

/// `kestrel track`, or with `fly` `kestrel fly`: frame folders are then played at their
/// capture times (the setpoints and the tracking-loss timers run on the wall clock), and
/// the link is served from its own timer thread.
pub fn run_with(args: Args, mut fly: Option<FlyPlan>) -> anyhow::Result<()> {
    let rig = kestrel_io::read_rig(&args.rig)?;
    let body = kestrel_io::read_body(&args.body)?;
    match &args.frames {
        Some(dir) => {
            let folder = FrameFolder::open(dir, &rig, args.fps)?;
            let total = folder.frame_count;
            let source = FolderSource::new(folder, &rig).keep_png_bytes(args.record.is_some());
            let summary = if fly.is_some() {
                track(Paced::new(source), &rig, &body, &args, total, fly.take())?
            } else {
                track(source, &rig, &body, &args, total, None)?
            };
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
            let capture = Arc::new(Mutex::new(String::new()));
            let source = StatusLine::new(live, capture.clone());
            track_with(source, &rig, &body, &args, 0, fly.take(), Some(capture)).map(|_| ())
        }
    }
}

/// The pipeline from `source` into `poses.jsonl` (and the recording), with the summary
/// on stderr or as JSON; `total` is the number of sets when known (0: until the source
/// ends or Ctrl-C).
fn track<S: FrameSource>(
    source: S,
    rig: &kestrel_types::Rig,
    body: &kestrel_types::Body,
    args: &Args,
    total: usize,
    fly: Option<FlyPlan>,
) -> anyhow::Result<TrackSummary> {
    track_with(source, rig, body, args, total, fly, None)
}

/// [`track`]; with `live_status` (the live source's capture counters), also the status
/// line of `--live` once a second ([`LiveStatus`]).
fn track_with<S: FrameSource>(
    mut source: S,
    rig: &kestrel_types::Rig,
    body: &kestrel_types::Body,
    args: &Args,
    total: usize,
    fly: Option<FlyPlan>,
    live_status: Option<Arc<Mutex<String>>>,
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
    let linger_s = fly.as_ref().map_or(0.0, |f| f.linger_s);
    // Live and paced (`fly`) runs print what the vehicle says, once a second.
    let status_line = args.live || fly.is_some();
    let mavlink = match &args.mavlink {
        Some(url) => {
            let mut m = open_mavlink(url, args.mavlink_vision_position_estimate, args.live)?;
            if args.record.is_some() {
                // What the vehicle sends goes into the recording (`/vehicle/*`).
                m = m.with_vehicle_log();
            }
            if let Some(f) = fly {
                m = m.with_offboard(kestrel_mavlink::Offboard::new(f.offboard, f.schedule));
            }
            Some(std::sync::Arc::new(std::sync::Mutex::new(m)))
        }
        None => None,
    };
    let mut link_sink = mavlink.clone().map(|link| SharedSink {
        link,
        status_line,
        last_status: None,
    });
    // With setpoints, a timer serves the link between frames (heartbeats, setpoints, the
    // vehicle's messages): the cameras may stall, the vehicle must not notice.
    let ticker_done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let ticker = match &mavlink {
        Some(m) if m.lock().is_ok_and(|m| m.offboard().is_some()) => {
            let (m, done) = (m.clone(), ticker_done.clone());
            Some(std::thread::spawn(move || {
                while !done.load(std::sync::atomic::Ordering::Relaxed) {
                    if let Ok(mut m) = m.lock() {
                        m.tick();
                    }
                    std::thread::sleep(std::time::Duration::from_millis(10));
                }
            }))
        }
        _ => None,
    };
    // The vehicle link first: its latency excludes the file sinks, and the pose goes out
    // before anything is written.
    let mut sinks: Vec<&mut dyn Sink> = Vec::new();
    if let Some(m) = link_sink.as_mut() {
        sinks.push(m);
    }
    sinks.push(&mut poses);
    let mut recording_sink = recording.as_mut().map(|r| RecordingSink {
        recording: r,
        link: mavlink.clone(),
    });
    if let Some(r) = recording_sink.as_mut() {
        sinks.push(r);
    }
    let mut live_status =
        live_status.map(|c| LiveStatus::new(c, station.tracker().marker_names().len()));
    if let Some(s) = live_status.as_mut() {
        sinks.push(s);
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
    );
    drop(sinks);
    drop(recording_sink);
    if let Some(t) = ticker {
        // Ctrl-C: hold where the vehicle is. The frames ran out: tracking is lost, and the
        // state machine holds, then lands, as it would live.
        if stop.load(std::sync::atomic::Ordering::Relaxed)
            && let Some(m) = &mavlink
            && let Ok(mut m) = m.lock()
        {
            m.stop_offboard();
        }
        if linger_s > 0.0 {
            eprintln!("\nkeeping the vehicle link up for {linger_s} s");
            std::thread::sleep(std::time::Duration::from_secs_f64(linger_s));
        }
        ticker_done.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = t.join();
    }
    drop(link_sink);
    let summary = summary?;
    let mavlink = mavlink.and_then(|m| std::sync::Arc::try_unwrap(m).ok()?.into_inner().ok());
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
            if let Some(d) = suggested_delay_ms(m) {
                eprintln!(
                    "mavlink: capture → wire {d:.1} ms with half the round trip: the least \
                     EKF2_EV_DELAY / VISO_DELAY_MS (add the camera's own delay, docs/fly.md)"
                );
            }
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
pub type MavSink =
    kestrel_mavlink::MavlinkSink<kestrel_mavlink::Link, Box<dyn FnMut() -> u64 + Send>>;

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
        let clock: Box<dyn FnMut() -> u64 + Send> =
            Box::new(|| kestrel_capture::MonotonicClock.now_ns());
        return Ok(MavlinkSink::new(link, clock, config));
    }
    let _ = live;
    let t0 = Instant::now();
    let clock: Box<dyn FnMut() -> u64 + Send> = Box::new(move || t0.elapsed().as_nanos() as u64);
    Ok(MavlinkSink::new(link, clock, config))
}

/// The MCAP recording, with the vehicle's messages received since the last set written
/// before each set (`/vehicle/*`, see `kestrel_mavlink::record_vehicle_messages`).
struct RecordingSink<'a> {
    recording: &'a mut McapSink,
    link: Option<std::sync::Arc<std::sync::Mutex<MavSink>>>,
}

impl RecordingSink<'_> {
    fn vehicle_messages(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        let Some(link) = &self.link else {
            return Ok(());
        };
        // A panicked timer thread: the link is gone, the recording goes on.
        let messages = link
            .lock()
            .map(|mut m| m.take_vehicle_log())
            .unwrap_or_default();
        kestrel_mavlink::record_vehicle_messages(&messages, self.recording)
    }
}

impl Sink for RecordingSink<'_> {
    fn on_set(
        &mut self,
        set: &FrameSet,
        out: &kestrel_track::StationOutput,
        ctx: &kestrel_pipeline::SetContext<'_>,
    ) -> Result<(), kestrel_pipeline::PipelineError> {
        self.vehicle_messages()?;
        self.recording.on_set(set, out, ctx)
    }
    fn finish(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        self.vehicle_messages()?;
        self.recording.finish()
    }
}

/// The vehicle link shared with its timer thread; with `status_line`, it also prints the
/// vehicle's status (armed, mode, position, attitude, last text) on stderr about once a
/// second of wall time.
struct SharedSink {
    link: std::sync::Arc<std::sync::Mutex<MavSink>>,
    status_line: bool,
    last_status: Option<Instant>,
}

impl Sink for SharedSink {
    fn on_set(
        &mut self,
        set: &FrameSet,
        out: &kestrel_track::StationOutput,
        ctx: &kestrel_pipeline::SetContext<'_>,
    ) -> Result<(), kestrel_pipeline::PipelineError> {
        // A panicked timer thread: the link is gone, the tracking goes on.
        let Ok(mut m) = self.link.lock() else {
            return Ok(());
        };
        if self.status_line
            && self
                .last_status
                .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0)
        {
            self.last_status = Some(Instant::now());
            eprintln!("{}", m.status().line());
        }
        m.on_set(set, out, ctx)
    }
    fn finish(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        match self.link.lock() {
            Ok(mut m) => m.finish(),
            Err(_) => Ok(()),
        }
    }
}

/// A frame folder played at its capture times (`kestrel fly`): set k is handed over
/// when `t_capture(k) − t_capture(0)` has passed on the wall clock.
struct Paced<S> {
    inner: S,
    start: Option<(Instant, u64)>,
}

impl<S> Paced<S> {
    fn new(inner: S) -> Self {
        Paced { inner, start: None }
    }
}

impl<S: FrameSource> FrameSource for Paced<S> {
    type Error = S::Error;
    fn camera_count(&self) -> usize {
        self.inner.camera_count()
    }
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, Self::Error> {
        let more = self.inner.next_set(set)?;
        if let Some(t) = set.t_capture_ns() {
            let (wall0, t0) = *self.start.get_or_insert((Instant::now(), t));
            let due = std::time::Duration::from_nanos(t.saturating_sub(t0));
            if let Some(wait) = due.checked_sub(wall0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        Ok(more)
    }
}

/// A lower bound for `EKF2_EV_DELAY` / `VISO_DELAY_MS`: frame set available → message
/// on the wire (median) plus half the time-sync round trip (the link), ms; `None` before
/// both are known. The camera's own exposure-to-timestamp delay comes on top (see
/// docs/fly.md).
fn suggested_delay_ms(m: &MavSink) -> Option<f64> {
    let l = m.latency()?;
    let t = m.timesync()?;
    Some(l.median_ms + 0.5 * t.rtt_ns as f64 * 1e-6)
}

/// The link's figures for `--json`.
pub fn mavlink_json(m: &MavSink) -> serde_json::Value {
    let s = m.stats();
    let offboard = m.offboard().map(|o| {
        let st = o.stats();
        json!({"phase": o.phase().as_str(), "setpoints": st.setpoints,
            "mode_commands": st.mode_commands, "arm_commands": st.arm_commands,
            "land_commands": st.land_commands, "schedule_s": o.schedule_s(),
            "acks": m.acks().iter().map(|a| json!({"command": a.command, "result": a.result}))
                .collect::<Vec<_>>()})
    });
    json!({
        "offboard": offboard,
        "sent": s.sent, "dropped": s.dropped, "poses": s.poses, "lost": s.lost,
        "heartbeats": s.heartbeats, "resets": s.resets, "link_reopened": m.link().reopened(),
        "vehicle_messages_logged": s.logged, "vehicle_messages_log_full": s.log_dropped,
        "latency_ms": m.latency().map(|l| l.to_json()),
        "suggested_ev_delay_ms": suggested_delay_ms(m),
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

/// A live source that keeps its capture counters (FPS per camera, dropped, late and
/// corrupt frames, skew) where the status line ([`LiveStatus`]) reads them.
struct StatusLine<S> {
    inner: S,
    capture: Arc<Mutex<String>>,
}

impl<S> StatusLine<S> {
    fn new(inner: S, capture: Arc<Mutex<String>>) -> Self {
        StatusLine { inner, capture }
    }
}

impl FrameSource for StatusLine<crate::cmd_live::LiveSource> {
    type Error = kestrel_capture::CaptureError;
    fn camera_count(&self) -> usize {
        self.inner.camera_count()
    }
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, Self::Error> {
        let more = self.inner.next_set(set)?;
        if let Ok(mut c) = self.capture.lock() {
            *c = self.inner.status();
        }
        Ok(more)
    }
    fn missing_reason(&self, camera: usize) -> Option<&(dyn std::error::Error + 'static)> {
        self.inner.missing_reason(camera)
    }
    fn decode_ns(&self) -> Option<kestrel_types::TimeNs> {
        self.inner.decode_ns()
    }
}

/// The status line of `kestrel track --live`, printed about once a second: the capture
/// counters, then what the loop made of the last second — markers found per camera in
/// the last set, poses and sets per second, and the latency from the frames being
/// available to the pose (decoding included), median and max over the second.
struct LiveStatus {
    capture: Arc<Mutex<String>>,
    marker_count: usize,
    since: Instant,
    sets: u32,
    poses: u32,
    latency_ms: Vec<f64>,
    markers: Vec<usize>,
}

impl LiveStatus {
    fn new(capture: Arc<Mutex<String>>, marker_count: usize) -> Self {
        LiveStatus {
            capture,
            marker_count,
            since: Instant::now(),
            sets: 0,
            poses: 0,
            latency_ms: Vec::new(),
            markers: Vec::new(),
        }
    }

    /// Counts one set's result.
    fn add(&mut self, out: &kestrel_track::StationOutput, ctx: &kestrel_pipeline::SetContext<'_>) {
        self.sets += 1;
        self.poses += u32::from(out.pose.is_ok());
        if let Some(l) = ctx.latency_ns {
            self.latency_ms
                .push((l + ctx.decode_ns.unwrap_or(0)) as f64 * 1e-6);
        }
        self.markers.clear();
        self.markers.extend(
            out.detections
                .iter()
                .map(|d| d.as_ref().map_or(0, |d| d.blobs.len())),
        );
    }

    /// The loop's part of the line over the last `dt_s` seconds; starts the next second.
    fn take_line(&mut self, dt_s: f64) -> String {
        self.latency_ms.sort_by(f64::total_cmp);
        let median = self.latency_ms.get(self.latency_ms.len() / 2).copied();
        let max = self.latency_ms.last().copied();
        let markers: Vec<String> = self.markers.iter().map(usize::to_string).collect();
        let latency = match (median, max) {
            (Some(m), Some(x)) => format!("latency {m:.2} ms (max {x:.2})"),
            _ => "latency n/a".to_string(),
        };
        let line = format!(
            "markers {} of {} | poses {:.1}/s of {:.1} sets/s | {latency}",
            markers.join("/"),
            self.marker_count,
            f64::from(self.poses) / dt_s,
            f64::from(self.sets) / dt_s,
        );
        self.sets = 0;
        self.poses = 0;
        self.latency_ms.clear();
        line
    }
}

impl Sink for LiveStatus {
    fn on_set(
        &mut self,
        _set: &FrameSet,
        out: &kestrel_track::StationOutput,
        ctx: &kestrel_pipeline::SetContext<'_>,
    ) -> Result<(), kestrel_pipeline::PipelineError> {
        self.add(out, ctx);
        let dt_s = self.since.elapsed().as_secs_f64();
        if dt_s >= 1.0 {
            self.since = Instant::now();
            let capture = self.capture.lock().map(|c| c.clone()).unwrap_or_default();
            eprintln!("{capture} | {}", self.take_line(dt_s));
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use kestrel_track::{InvalidPose, StationOutput, WorldFrame};
    use kestrel_types::{Blob2, Detections};

    fn blob(marker: usize) -> Blob2 {
        Blob2 {
            marker,
            center_px: nalgebra::Point2::new(0.0, 0.0),
            radius_px: 5.0,
            pixel_count: 80,
            roundness: 1.0,
            recovered: false,
            center_sigma_px: None,
        }
    }

    /// Given one second of sets (4 found markers in one camera, 3 in the other; 3 of 4 sets
    /// with a pose; latencies 1, 2, 3, 4 ms of which 0.5 ms decoding), when the status line
    /// is taken, then it says so per second, and the next second starts from nothing.
    #[test]
    fn the_live_status_line_reports_the_last_second() {
        let mut status = LiveStatus::new(Arc::new(Mutex::new(String::new())), 4);
        let world = WorldFrame::new(FrameOfReference::Camera, None);
        for i in 0..4u64 {
            let pose = if i == 0 {
                Err(InvalidPose::TooFewMarkers { found: Vec::new() })
            } else {
                Ok(kestrel_types::BodyPose {
                    t_ns: 0,
                    ref_from_body: nalgebra::Isometry3::identity(),
                    residual_m: 0.0,
                    markers_used: vec![0, 1, 2],
                })
            };
            let mut out = StationOutput::from_pose(i, 0, pose);
            out.detections = vec![
                Ok(Detections {
                    camera: 0,
                    t_ns: 0,
                    blobs: (0..4).map(blob).collect(),
                }),
                Ok(Detections {
                    camera: 1,
                    t_ns: 0,
                    blobs: (0..3).map(blob).collect(),
                }),
            ];
            let ctx = kestrel_pipeline::SetContext {
                missing: &[],
                missing_kind: &[],
                latency_ns: Some(500_000 + i * 1_000_000),
                decode_ns: Some(500_000),
                world: &world,
            };
            status.add(&out, &ctx);
        }
        assert_eq!(
            status.take_line(2.0),
            "markers 4/3 of 4 | poses 1.5/s of 2.0 sets/s | latency 3.00 ms (max 4.00)"
        );
        assert_eq!(
            status.take_line(1.0),
            "markers 4/3 of 4 | poses 0.0/s of 0.0 sets/s | latency n/a"
        );
    }
}
