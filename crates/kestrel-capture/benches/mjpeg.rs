//! MJPEG decode time at VGA and 720p on table-less webcam-style frames (OpenCV-encoded real
//! photo, quality 80, 4:2:2, Huffman tables stripped), and the ratio to OpenCV's
//! `cv2.imdecode` on the same bytes, measured in the same run.
//!
//! `cargo bench -p kestrel-capture --bench mjpeg`. The frames are made at start-up from
//! `../shared/data/real-leds/desk.png` by `tests/support/encode_desk.py` (python3 with
//! opencv-python-headless), as for the tests: without the shared folder or cv2 the cases
//! are skipped with a `SKIPPED:` notice (a failure when `KESTREL_REQUIRE_SHARED=1` or
//! `KESTREL_REQUIRE_OPENCV=1`). The OpenCV side of the ratio runs
//! `benches/opencv_imdecode.py`; without it the ratio is skipped with a note.

use std::hint::black_box;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use kestrel_capture::{MjpegDecoder, MjpegOutput};
use kestrel_types::{Frame, PixelFormat};

#[path = "../tests/support/mod.rs"]
mod support;

/// The stream without its DHT segments, as a UVC webcam sends it.
fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
    let mut out = vec![0xFF, 0xD8];
    let mut at = 2;
    while at + 4 <= jpeg.len() {
        let marker = jpeg[at + 1];
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[at..]);
            break;
        }
        let len = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[at..(at + 2 + len).min(jpeg.len())]);
        }
        at += 2 + len;
    }
    out
}

fn frame() -> Frame {
    Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width: 0,
        height: 0,
        format: PixelFormat::Rgb8,
        data: Vec::new(),
    }
}

/// The table-less VGA and 720p desk frames; none (after a notice) without OpenCV or the
/// shared folder.
fn inputs() -> Vec<(&'static str, Vec<u8>)> {
    match support::desk_jpegs() {
        Some(jpegs) => vec![
            ("vga", strip_dht(&jpegs.vga)),
            ("720p", strip_dht(&jpegs.hd)),
        ],
        None => Vec::new(),
    }
}

fn bench_decode(c: &mut Criterion) {
    let mut group = c.benchmark_group("mjpeg_decode");
    for (name, jpeg) in inputs() {
        for (out_name, output) in [("rgb8", MjpegOutput::Rgb8), ("yuyv", MjpegOutput::Yuyv)] {
            let mut decoder = MjpegDecoder::new(output);
            let mut f = frame();
            group.bench_function(format!("{name}_{out_name}"), |b| {
                b.iter(|| {
                    decoder
                        .decode_into(black_box(&jpeg), &mut f, name)
                        .map(|()| f.data.len())
                        .unwrap_or(0)
                })
            });
        }
    }
    group.finish();
}

/// (median, min) in µs.
fn summary_us(mut times_ns: Vec<u128>) -> (f64, f64) {
    times_ns.sort_unstable();
    (
        times_ns[times_ns.len() / 2] as f64 / 1000.0,
        times_ns[0] as f64 / 1000.0,
    )
}

/// Kestrel's decode and OpenCV's on the same bytes, the same statistics (median and
/// minimum of `N`), in `ROUNDS` alternating rounds so that a change in machine load hits
/// both; each side keeps its best round.
fn compare_with_opencv() {
    const N: usize = 200;
    const ROUNDS: usize = 3;
    let inputs = inputs();
    if inputs.is_empty() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("kestrel-mjpeg-bench-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        eprintln!("opencv comparison skipped: cannot create {}", dir.display());
        return;
    }
    let mut files: Vec<PathBuf> = Vec::new();
    for (name, jpeg) in &inputs {
        let path = dir.join(format!("{name}_no_dht.jpg"));
        if std::fs::write(&path, jpeg).is_err() {
            eprintln!("opencv comparison skipped: cannot write {}", path.display());
            return;
        }
        files.push(path);
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/opencv_imdecode.py");
    let n_inputs = inputs.len();
    let mut ours = vec![(f64::INFINITY, f64::INFINITY); n_inputs];
    let mut theirs = vec![(f64::INFINITY, f64::INFINITY); n_inputs];
    let mut sizes = vec![(0, 0); n_inputs];
    for _ in 0..ROUNDS {
        for (k, (name, jpeg)) in inputs.iter().enumerate() {
            let mut decoder = MjpegDecoder::new(MjpegOutput::Rgb8);
            let mut f = frame();
            let mut times = Vec::with_capacity(N);
            for i in 0..N + 10 {
                let t0 = Instant::now();
                let ok = decoder.decode_into(black_box(jpeg), &mut f, name).is_ok();
                let dt = t0.elapsed().as_nanos();
                assert!(ok, "{name} does not decode");
                if i >= 10 {
                    times.push(dt);
                }
            }
            let (median, min) = summary_us(times);
            ours[k] = (ours[k].0.min(median), ours[k].1.min(min));
            sizes[k] = (f.width, f.height);
        }
        let output = Command::new("python3")
            .arg(&script)
            .arg(N.to_string())
            .args(&files)
            .output();
        match output {
            Ok(o) if o.status.success() => {
                let text = String::from_utf8_lossy(&o.stdout);
                for (k, line) in text.lines().take(n_inputs).enumerate() {
                    let mut fields = line.split_whitespace().skip(1);
                    let median: f64 = fields
                        .next()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(f64::NAN);
                    let min: f64 = fields
                        .next()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(f64::NAN);
                    theirs[k] = (theirs[k].0.min(median), theirs[k].1.min(min));
                }
            }
            Ok(o) => {
                eprintln!(
                    "opencv comparison skipped: {} failed: {}",
                    script.display(),
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                let _ = std::fs::remove_dir_all(&dir);
                return;
            }
            Err(e) => {
                eprintln!("opencv comparison skipped: python3: {e}");
                let _ = std::fs::remove_dir_all(&dir);
                return;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "MJPEG decode without Huffman tables to RGB, single thread, best of {ROUNDS} alternating rounds of {N}:"
    );
    for k in 0..n_inputs {
        let (name, (w, h)) = (inputs[k].0, sizes[k]);
        let ((om, omin), (tm, tmin)) = (ours[k], theirs[k]);
        println!(
            "  {name:>5} {w}x{h}: kestrel (zune-jpeg + inserted tables) median {om:.1} µs (min {omin:.1}), \
             OpenCV imdecode median {tm:.1} µs (min {tmin:.1}); ratio kestrel/OpenCV median {:.2}, min {:.2}",
            om / tm,
            omin / tmin
        );
    }
}

criterion_group!(benches, bench_decode);

fn main() {
    benches();
    // Only under `cargo bench` (which passes `--bench`), not the quick `cargo test` pass.
    if std::env::args().any(|a| a == "--bench") {
        compare_with_opencv();
    }
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
