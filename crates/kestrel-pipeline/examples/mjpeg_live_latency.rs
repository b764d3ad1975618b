//! "Frame available → pose" with MJPEG decoding included, on the live path, in real time
//! (not a test: it takes seconds of wall time and its figures depend on the machine).
//!
//! Two paced MJPEG cameras stand in for USB webcams: each hands out the JPEG of a
//! rendered frame every 1/30 s (capture time stamped 8 ms before, the transfer), the
//! second 4 ms after the first. Each camera runs in its own `CaptureThread`, the
//! `LiveSource` pairs and decodes them, and the loop tracks and writes poses. The run is
//! repeated with the two frames of a set decoded side by side and one after the other,
//! alternating, so the ratio is measured on the same machine in the same minute.
//!
//! ```sh
//! cargo run --release -- render --rig configs/paper_rig.toml --body configs/quad.toml \
//!     --poses configs/example_poses.json --clutter 10 --out /tmp/lat/frames
//! cargo run --release -p kestrel-pipeline --example mjpeg_live_latency -- \
//!     /tmp/lat/frames configs/paper_rig.toml configs/quad.toml 300 2 /tmp/lat/run.mcap
//! cargo run --release -- replay /tmp/lat/run.mcap --json
//! ```
//!
//! Each round flies three runs: decoding side by side, one after the other, and side by
//! side while recording to MCAP (the JPEG bytes as "captured"; to the sixth argument, or
//! a temporary file). The last column is the process's CPU time per set (every thread,
//! from `getrusage`): recording's share of the loop is the third run's against the first.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use kestrel_capture::{
    Camera, CaptureError, CaptureFormat, CaptureThread, CapturedFrame, Clock, ControlId,
    ControlInfo, Grab, Interval, LiveSource, Mode, PairingConfig,
};
use kestrel_io::{FolderSource, FrameFolder};
use kestrel_pipeline::{McapSink, PoseLineBuilder, PosesJsonl, Sink, run};
use kestrel_record::{McapRecorder, RecorderConfig};
use kestrel_track::{FrameOfReference, GroundStation, StageClock, StationConfig};
use kestrel_types::{FrameSet, FrameSource, PixelFormat, TimeNs};

/// Nanoseconds since the first use, from `Instant` (CLOCK_MONOTONIC on Linux).
#[derive(Debug, Clone, Copy, Default)]
struct Real;

fn epoch() -> Instant {
    static START: OnceLock<Instant> = OnceLock::new();
    *START.get_or_init(Instant::now)
}

impl Clock for Real {
    fn now_ns(&self) -> TimeNs {
        epoch().elapsed().as_nanos() as TimeNs + 1_000_000_000
    }
}

impl StageClock for Real {
    fn now_ns(&mut self) -> Option<u64> {
        Some(Clock::now_ns(self))
    }
}

/// A webcam that hands out its JPEGs at its frame rate, in real time.
struct Paced {
    name: String,
    mode: Mode,
    jpegs: Arc<Vec<Vec<u8>>>,
    count: usize,
    offset_ns: TimeNs,
    t0_ns: TimeNs,
    next: usize,
}

const TRANSFER_NS: TimeNs = 8_000_000;

impl Camera for Paced {
    fn device(&self) -> &str {
        &self.name
    }
    fn modes(&self) -> Result<Vec<Mode>, CaptureError> {
        Ok(vec![self.mode])
    }
    fn mode(&self) -> Mode {
        self.mode
    }
    fn set_mode(&mut self, _mode: &Mode) -> Result<(), CaptureError> {
        Ok(())
    }
    fn controls(&self) -> Result<Vec<ControlInfo>, CaptureError> {
        Ok(Vec::new())
    }
    fn set_control(&mut self, _id: ControlId, _value: i64) -> Result<(), CaptureError> {
        Ok(())
    }
    fn start(&mut self) -> Result<(), CaptureError> {
        self.t0_ns = Real.now_ns() + 50_000_000;
        Ok(())
    }
    fn next_frame(&mut self, timeout_ns: TimeNs) -> Result<Grab<'_>, CaptureError> {
        if self.next >= self.count {
            return Ok(Grab::Ended);
        }
        let due = self.t0_ns + self.next as TimeNs * self.mode.interval.ns() + self.offset_ns;
        let now = Real.now_ns();
        if due > now {
            if due - now > timeout_ns {
                std::thread::sleep(Duration::from_nanos(timeout_ns));
                return Ok(Grab::TimedOut);
            }
            std::thread::sleep(Duration::from_nanos(due - now));
        }
        let i = self.next;
        self.next += 1;
        let jpeg = &self.jpegs[i % self.jpegs.len()];
        Ok(Grab::Frame(CapturedFrame {
            seq: i as u64,
            t_capture_ns: due - TRANSFER_NS,
            format: CaptureFormat::Mjpeg,
            width: self.mode.width,
            height: self.mode.height,
            data: jpeg,
            corrupt: false,
            t_dequeued_ns: None,
        }))
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let usage =
        "usage: mjpeg_live_latency FRAMES_DIR RIG.toml BODY.toml [FRAMES] [ROUNDS] [OUT.mcap]";
    let dir = std::path::PathBuf::from(args.next().expect(usage));
    let rig_path = std::path::PathBuf::from(args.next().expect(usage));
    let body_path = std::path::PathBuf::from(args.next().expect(usage));
    let rig = kestrel_io::read_rig(&rig_path).unwrap();
    let body = kestrel_io::read_body(&body_path).unwrap();
    let frames: usize = args.next().map_or(300, |s| s.parse().expect("FRAMES"));
    let rounds: usize = args.next().map_or(2, |s| s.parse().expect("ROUNDS"));
    let record_to = args.next().map(std::path::PathBuf::from);

    // The rendered frames, JPEG q 80 (4:2:0), per camera.
    let folder = FrameFolder::open(&dir, &rig, 30.0).unwrap();
    let mut source = FolderSource::new(folder, &rig);
    let mut set = FrameSet::new(source.camera_count());
    let mut jpegs: Vec<Vec<Vec<u8>>> = vec![Vec::new(); rig.cameras.len()];
    let (mut width, mut height) = (0, 0);
    while source.next_set(&mut set).unwrap() {
        for (c, slot) in set.slots.iter().enumerate() {
            let f = slot.frame.as_ref().expect("every frame readable");
            assert_eq!(f.format, PixelFormat::Rgb8);
            (width, height) = (f.width, f.height);
            let mut out = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
                .encode(&f.data, f.width, f.height, image::ExtendedColorType::Rgb8)
                .unwrap();
            jpegs[c].push(out);
        }
    }
    let jpegs: Vec<Arc<Vec<Vec<u8>>>> = jpegs.into_iter().map(Arc::new).collect();
    let mean_kb = jpegs[0].iter().map(Vec::len).sum::<usize>() as f64 / jpegs[0].len() as f64 / 1e3;
    eprintln!(
        "{} frames per camera, {width}x{height}, JPEG q 80, mean {mean_kb:.1} kB; {frames} sets a run at 30 FPS",
        jpegs[0].len()
    );
    let mode = Mode {
        format: CaptureFormat::Mjpeg,
        width,
        height,
        interval: Interval::from_fps(30),
    };
    println!(
        "run\tround\tsets\tvalid\tdecode_ms median/p99\tavailable_to_pose_ms median/p99/max\thandover_to_pose_ms median/p99\tcpu_ms_per_set"
    );
    let record_path =
        record_to.unwrap_or_else(|| std::env::temp_dir().join("mjpeg_live_latency.mcap"));
    let runs = [
        ("parallel", true, false),
        ("serial", false, false),
        ("parallel+record", true, true),
    ];
    for round in 0..rounds {
        for (label, parallel_decode, record) in runs {
            let cameras: Vec<_> = jpegs
                .iter()
                .enumerate()
                .map(|(c, j)| {
                    let cam = Paced {
                        name: format!("paced-{c}"),
                        mode,
                        jpegs: Arc::clone(j),
                        count: frames,
                        offset_ns: c as TimeNs * 4_000_000,
                        t0_ns: 0,
                        next: 0,
                    };
                    CaptureThread::new(cam, Real)
                })
                .collect();
            let config = PairingConfig {
                parallel_decode,
                ..PairingConfig::default()
            };
            let mut live = LiveSource::new(cameras, Real, config).unwrap();
            let mut station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
            let builder = PoseLineBuilder::new(
                station.tracker().camera_names(),
                station.tracker().marker_names(),
                FrameOfReference::Camera,
            );
            let mut poses = PosesJsonl::new("poses.jsonl", builder, std::io::sink());
            let mut decode = DecodeTimes {
                source: &mut live,
                ns: Vec::new(),
            };
            let mut recording = match &record_path {
                path if record => {
                    let mut config =
                        RecorderConfig::new(rig.cameras.iter().map(|c| c.name.clone()).collect());
                    config.rig_toml = Some(std::fs::read_to_string(&rig_path).unwrap());
                    config.body_toml = Some(std::fs::read_to_string(&body_path).unwrap());
                    Some(McapSink::new(McapRecorder::create(path, config).unwrap()))
                }
                _ => None,
            };
            let mut sinks: Vec<&mut dyn Sink> = vec![&mut poses];
            if let Some(r) = recording.as_mut() {
                sinks.push(r);
            }
            let cpu_before = cpu_ns();
            let summary = run(
                &mut decode,
                &mut station,
                &mut sinks,
                &mut Real,
                &AtomicBool::new(false),
                &mut |_| {},
            )
            .unwrap();
            let cpu_ms_per_set = (cpu_ns() - cpu_before) as f64 / 1e6 / summary.sets.max(1) as f64;
            let mut d = decode.ns;
            d.sort_unstable();
            let q = |v: &[u64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1e6;
            let a = summary.latency_with_decode().unwrap();
            let h = summary.latency().unwrap();
            println!(
                "{label}\t{round}\t{}\t{}\t{:.3}/{:.3}\t{:.3}/{:.3}/{:.3}\t{:.3}/{:.3}\t{cpu_ms_per_set:.3}",
                summary.sets,
                summary.valid,
                q(&d, 0.5),
                q(&d, 0.99),
                a.median_ms,
                a.p99_ms,
                a.max_ms,
                h.median_ms,
                h.p99_ms,
            );
        }
    }
}

/// CPU time of the whole process so far (every thread, ended ones included), ns.
fn cpu_ns() -> u64 {
    use nix::sys::resource::{UsageWho, getrusage};
    let u = getrusage(UsageWho::RUSAGE_SELF).unwrap();
    let ns =
        |t: nix::sys::time::TimeVal| t.tv_sec() as u64 * 1_000_000_000 + t.tv_usec() as u64 * 1_000;
    ns(u.user_time()) + ns(u.system_time())
}

/// The live source, keeping each set's decode time.
struct DecodeTimes<'a, S: FrameSource> {
    source: &'a mut S,
    ns: Vec<u64>,
}

impl<S: FrameSource> FrameSource for DecodeTimes<'_, S> {
    type Error = S::Error;
    fn camera_count(&self) -> usize {
        self.source.camera_count()
    }
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, S::Error> {
        let more = self.source.next_set(set)?;
        if more && let Some(d) = self.source.decode_ns() {
            self.ns.push(d);
        }
        Ok(more)
    }
    fn decode_ns(&self) -> Option<TimeNs> {
        self.source.decode_ns()
    }
}
