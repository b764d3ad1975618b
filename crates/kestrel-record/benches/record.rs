//! Recording cost per frame set: two VGA frames + a pose (+ 2 detection records), against a
//! baseline measured in the same run: copying the two frames' bytes (the least any
//! recorder must do). Raw YUYV (614 400 bytes a frame) and MJPEG (the camera's JPEG bytes,
//! with and without the decoded-pixel CRC) are measured, plus what base64 (the JSON
//! encoding of `bytes`) alone would add for YUYV. The files go to a temp folder on disk
//! (page cache), a fresh file every 50 sets (opened, closed and deleted untimed); `KESTREL_BENCH_DIR` picks another folder
//! (e.g. `/dev/shm` to leave the file system out).
//!
//! Ends with a table: median µs per set over interleaved rounds and the ratio to the copy.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group};
use image::ImageEncoder;
use kestrel_record::{DetectionRecord, McapRecorder, McapSource, PoseRecord, RecorderConfig};
use kestrel_types::FrameSource;
use kestrel_types::rng::Rng;
use kestrel_types::{
    Blob2, BodyPose, Detections, Frame, FrameSet, FrameSlot, PixelFormat, RawEncoding,
};
use nalgebra::{Isometry3, Point2, Vector3};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

const W: u32 = 640;
const H: u32 = 480;
const SETS_PER_FILE: u64 = 50;

fn dir() -> PathBuf {
    let base = std::env::var_os("KESTREL_BENCH_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let d = base.join("kestrel-record-bench");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A VGA picture: smooth gradient, four bright discs, sensor-like noise.
fn picture(rng: &mut Rng, channels: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity((W * H) as usize * channels);
    for y in 0..H {
        for x in 0..W {
            let disc = [(160, 120), (480, 120), (160, 360), (480, 360)].iter().any(
                |&(cx, cy): &(i32, i32)| (x as i32 - cx).pow(2) + (y as i32 - cy).pow(2) < 100,
            );
            for c in 0..channels {
                let base = if disc {
                    250
                } else {
                    ((x / 4 + y / 3) as u8 / 2).wrapping_add(c as u8 * 20)
                };
                v.push(base.saturating_add((rng.next_u64() >> 61) as u8));
            }
        }
    }
    v
}

fn yuyv_set(rng: &mut Rng) -> FrameSet {
    let mut set = FrameSet::new(2);
    for (c, slot) in set.slots.iter_mut().enumerate() {
        *slot = FrameSlot {
            frame: Some(Frame {
                camera: c,
                seq: 0,
                t_ns: 0,
                width: W,
                height: H,
                format: PixelFormat::Yuyv,
                data: picture(rng, 2),
            }),
            raw: RawEncoding::None,
            t_available_ns: Some(0),
            dropped_before: 0,
        };
    }
    set
}

fn mjpeg_set(rng: &mut Rng) -> FrameSet {
    let mut set = FrameSet::new(2);
    for (c, slot) in set.slots.iter_mut().enumerate() {
        let rgb = picture(rng, 3);
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 80)
            .write_image(&rgb, W, H, image::ExtendedColorType::Rgb8)
            .unwrap();
        let data = image::load_from_memory(&jpeg).unwrap().to_rgb8().into_raw();
        *slot = FrameSlot {
            frame: Some(Frame {
                camera: c,
                seq: 0,
                t_ns: 0,
                width: W,
                height: H,
                format: PixelFormat::Rgb8,
                data,
            }),
            raw: RawEncoding::Mjpeg(jpeg),
            t_available_ns: Some(0),
            dropped_before: 0,
        };
    }
    set
}

/// A recorder that writes set after set, starting a fresh file every `SETS_PER_FILE`.
struct Bench {
    name: &'static str,
    checksum: bool,
    rec: Option<McapRecorder>,
    written: u64,
    file: u64,
    bytes_per_set: f64,
    pose: BodyPose,
    blobs: Vec<Blob2>,
}

impl Bench {
    fn new(name: &'static str, checksum: bool) -> Self {
        Bench {
            name,
            checksum,
            rec: None,
            written: 0,
            file: 0,
            bytes_per_set: 0.0,
            pose: BodyPose {
                t_ns: 0,
                ref_from_body: Isometry3::new(
                    Vector3::new(0.1, -0.2, 2.5),
                    Vector3::new(0.1, 0.2, 0.3),
                ),
                residual_m: 0.0012,
                markers_used: vec![0, 1, 2, 3],
            },
            blobs: (0..4)
                .map(|m| Blob2 {
                    marker: m,
                    center_px: Point2::new(100.25 + m as f64, 200.125),
                    radius_px: 9.5,
                    pixel_count: 280,
                    roundness: 0.97,
                    recovered: false,
                    center_sigma_px: None,
                })
                .collect(),
        }
    }

    /// Starts a fresh file (not timed: a real recording never truncates one).
    fn start_file(&mut self) {
        self.end_file();
        self.file += 1;
        let path = dir().join(format!("{}-{}.mcap", self.name, self.file));
        let mut config = RecorderConfig::new(vec!["left".into(), "right".into()]);
        config.checksum_decoded = self.checksum;
        self.rec = Some(McapRecorder::create(&path, config).unwrap());
    }

    /// Closes and deletes the current file (not timed).
    fn end_file(&mut self) {
        if let Some(rec) = self.rec.take() {
            let path = rec.path().to_path_buf();
            let summary = rec.finish().unwrap();
            self.bytes_per_set = summary.bytes as f64 / summary.sets.max(1) as f64;
            std::fs::remove_file(path).unwrap();
        }
    }

    fn record(&mut self, set: &mut FrameSet) {
        let t_ns = 1_000_000_000 + self.written * 33_333_333;
        set.index = self.written;
        for slot in &mut set.slots {
            if let Some(f) = slot.frame.as_mut() {
                f.t_ns = t_ns;
                f.seq = self.written;
            }
        }
        let rec = self.rec.as_mut().unwrap();
        rec.write_frame_set(set).unwrap();
        for camera in 0..2 {
            let d = Detections {
                camera,
                t_ns,
                blobs: self.blobs.clone(),
            };
            rec.write_detections(&DetectionRecord::new(self.written, &d))
                .unwrap();
        }
        self.pose.t_ns = t_ns;
        rec.write_pose(&PoseRecord::valid(self.written, "world", &self.pose))
            .unwrap();
        self.written += 1;
    }
}

/// Copies both frames' bytes (what is stored) into a reused buffer.
fn copy_frames(set: &FrameSet, out: &mut Vec<u8>) {
    out.clear();
    for slot in &set.slots {
        match &slot.raw {
            RawEncoding::Mjpeg(b) | RawEncoding::Png(b) => out.extend_from_slice(b),
            RawEncoding::None => out.extend_from_slice(&slot.frame.as_ref().unwrap().data),
        }
    }
    black_box(&out);
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 into a reused buffer: the extra work a JSON `bytes` field would cost.
fn base64(data: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(data.len().div_ceil(3) * 4);
    let mut chunks = data.chunks_exact(3);
    for c in &mut chunks {
        let n = (u32::from(c[0]) << 16) | (u32::from(c[1]) << 8) | u32::from(c[2]);
        out.extend_from_slice(&[
            B64[(n >> 18) as usize & 63],
            B64[(n >> 12) as usize & 63],
            B64[(n >> 6) as usize & 63],
            B64[n as usize & 63],
        ]);
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let b1 = rest.get(1).copied().unwrap_or(0);
        let n = (u32::from(rest[0]) << 16) | (u32::from(b1) << 8);
        out.push(B64[(n >> 18) as usize & 63]);
        out.push(B64[(n >> 12) as usize & 63]);
        out.push(if rest.len() == 2 {
            B64[(n >> 6) as usize & 63]
        } else {
            b'='
        });
        out.push(b'=');
    }
}

fn base64_frames(set: &FrameSet, out: &mut Vec<u8>) {
    for slot in &set.slots {
        base64(&slot.frame.as_ref().unwrap().data, out);
        black_box(&out);
    }
}

/// Records `n` sets, timing only the recording calls.
fn timed(bench: &mut Bench, set: &mut FrameSet, n: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut done = 0;
    while done < n {
        bench.start_file();
        let k = (n - done).min(SETS_PER_FILE);
        let t = Instant::now();
        (0..k).for_each(|_| bench.record(set));
        total += t.elapsed();
        done += k;
    }
    bench.end_file();
    total
}

fn benches(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let mut yuyv = yuyv_set(&mut rng);
    let mut mjpeg = mjpeg_set(&mut rng);
    let mut buf = Vec::new();
    let mut g = c.benchmark_group("record_set_2x_vga");
    g.bench_function("baseline_copy_yuyv", |b| {
        b.iter(|| copy_frames(&yuyv, &mut buf))
    });
    g.bench_function("record_yuyv", |b| {
        b.iter_custom(|n| timed(&mut Bench::new("yuyv", true), &mut yuyv, n))
    });
    g.bench_function("base64_only_yuyv", |b| {
        b.iter(|| base64_frames(&yuyv, &mut buf))
    });
    g.bench_function("record_mjpeg_crc", |b| {
        b.iter_custom(|n| timed(&mut Bench::new("mjpeg", true), &mut mjpeg, n))
    });
    g.bench_function("record_mjpeg_no_crc", |b| {
        b.iter_custom(|n| timed(&mut Bench::new("mjpeg-nocrc", false), &mut mjpeg, n))
    });
    g.finish();
}

/// Interleaved rounds of `n` sets each; median µs per set of each variant.
fn ratio_table() {
    let mut rng = Rng::new(2);
    let mut yuyv = yuyv_set(&mut rng);
    let mut mjpeg = mjpeg_set(&mut rng);
    let jpeg_bytes: usize = mjpeg
        .slots
        .iter()
        .map(|s| match &s.raw {
            RawEncoding::Mjpeg(b) => b.len(),
            _ => 0,
        })
        .sum();
    let mut buf = Vec::new();
    let mut recs = [
        Bench::new("t-yuyv", true),
        Bench::new("t-mjpeg", true),
        Bench::new("t-mjpeg-nocrc", false),
    ];
    let n = SETS_PER_FILE;
    let rounds = 15;
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); 6];
    let per_set = |d: Duration| d.as_secs_f64() * 1e6 / n as f64;
    let n_usize = n as usize;
    for _ in 0..rounds {
        let t = Instant::now();
        (0..n_usize).for_each(|_| copy_frames(&yuyv, &mut buf));
        times[0].push(per_set(t.elapsed()));
        times[1].push(per_set(timed(&mut recs[0], &mut yuyv, n)));
        let t = Instant::now();
        (0..n_usize).for_each(|_| base64_frames(&yuyv, &mut buf));
        times[2].push(per_set(t.elapsed()));
        let t = Instant::now();
        (0..n_usize).for_each(|_| copy_frames(&mjpeg, &mut buf));
        times[3].push(per_set(t.elapsed()));
        times[4].push(per_set(timed(&mut recs[1], &mut mjpeg, n)));
        times[5].push(per_set(timed(&mut recs[2], &mut mjpeg, n)));
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let m: Vec<f64> = times.iter_mut().map(med).collect();
    let lines = [
        format!(
            "copy 2 YUYV frames (baseline, 1 228 800 B)  {:8.1} µs",
            m[0]
        ),
        format!(
            "record 2 YUYV frames                        {:8.1} µs = {:5.2} × copy; {:.0} B a set in the file",
            m[1],
            m[1] / m[0],
            recs[0].bytes_per_set
        ),
        format!(
            "base64 of the 2 YUYV frames alone (JSON)    {:8.1} µs = {:5.2} × copy",
            m[2],
            m[2] / m[0]
        ),
        format!(
            "copy the 2 JPEGs ({jpeg_bytes} B)              {:8.1} µs",
            m[3]
        ),
        format!(
            "record 2 MJPEG frames, pixel CRC            {:8.1} µs = {:5.2} × YUYV copy; {:.0} B a set in the file",
            m[4],
            m[4] / m[0],
            recs[1].bytes_per_set
        ),
        format!(
            "record 2 MJPEG frames, no CRC               {:8.1} µs = {:5.2} × YUYV copy",
            m[5],
            m[5] / m[0]
        ),
    ];
    eprintln!(
        "\nper set of 2 VGA frames + 2 detection records + pose, median of {rounds} interleaved rounds of {n} sets:"
    );
    for line in lines {
        eprintln!("  {line}");
    }
}

/// Peak resident memory of this process, kB (Linux), to see that replay stays flat.
fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Replay cost: `McapSource::next_set` over a 50-set file (read, CRC check, copy or JPEG
/// decode of both frames), median µs per set over passes; peak RSS after the first pass
/// and after all of them.
fn replay_table() {
    let mut rng = Rng::new(3);
    eprintln!("\nreplay, per set of 2 VGA frames (McapSource::next_set, file in the page cache):");
    for (name, mut set) in [("YUYV", yuyv_set(&mut rng)), ("MJPEG", mjpeg_set(&mut rng))] {
        let mut bench = Bench::new("replay", true);
        bench.start_file();
        (0..SETS_PER_FILE).for_each(|_| bench.record(&mut set));
        let rec = bench.rec.take().unwrap();
        let path = rec.path().to_path_buf();
        rec.finish().unwrap();
        let mut times = vec![];
        let mut after_first = None;
        let passes = 20;
        for _ in 0..passes {
            let mut source = McapSource::open(&path).unwrap();
            let mut out = FrameSet::new(2);
            let t = Instant::now();
            let mut n = 0;
            while source.next_set(&mut out).unwrap() {
                n += 1;
            }
            times.push(t.elapsed().as_secs_f64() * 1e6 / n as f64);
            after_first = after_first.or(peak_rss_kb());
        }
        std::fs::remove_file(&path).unwrap();
        times.sort_by(f64::total_cmp);
        eprintln!(
            "  {name:5}  {:8.1} µs a set; peak RSS {} kB after 1 pass, {} kB after {passes}",
            times[times.len() / 2],
            after_first.unwrap_or(0),
            peak_rss_kb().unwrap_or(0)
        );
    }
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = benches
}

fn main() {
    group();
    ratio_table();
    replay_table();
    Criterion::default().configure_from_args().final_summary();
    let _ = std::fs::remove_dir_all(dir());
}
