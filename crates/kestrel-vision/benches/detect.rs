//! Marker detection on a VGA frame with 4 markers on a dark noisy background.
//!
//! `cargo bench -p kestrel-vision --bench detect`
//!
//! - `full_frame/*`: the detector with no history (reset before each frame).
//! - `roi/*`: steady-state ROI tracking of the 4 markers.
//! - `full_frame/{rgb8,yuyv}_bright_background`: the same scene brightened by 140 DN
//!   (a grey wall, Y ≈ 150; the markers, brightened too, leave their boxes), where the
//!   dark-pixel early reject never fires and every block of pixels must be shown to
//!   miss the colour boxes (worst case of the classification).
//! - `{full_frame,roi}/{rgb8,yuyv}_grey_wall`: the four markers on that grey wall
//!   (found, then tracked in their regions of interest).
//! - `roi_known/rgb8_one_hidden`: the search a tracker with a pose makes (each marker
//!   where the pose puts it, with its known radius), one marker a third hidden by a
//!   dark bar: its centre comes from the known-radius circle fit.
//! - `naive_baseline/rgb8`: per-pixel float RGB→YUV of the whole frame into a buffer,
//!   then one thresholding pass per colour with a plain centroid — the textbook
//!   pipeline, for a ratio measured in the same run.
//!
//! # Comparing with OpenCV
//!
//! `KESTREL_BENCH_DUMP=1 cargo bench -p kestrel-vision --bench detect` also writes the
//! four benchmarked frames and the colour boxes to `$TMPDIR/kestrel_bench/`
//! (`rgb8_dark.png`, `rgb8_bright.png`, `yuyv_dark.yuyv`, `yuyv_bright.yuyv` — raw
//! 640×480 YUYV — and `boxes.json`). Then
//!
//! ```text
//! python3 crates/kestrel-vision/benches/opencv_baseline.py \
//!     --criterion "${CARGO_TARGET_DIR:-target}/criterion"
//! ```
//!
//! runs the usual OpenCV pipeline on the same frames, single-threaded
//! (`cv2.setNumThreads(1)`): `cv2.cvtColor` to Y'CrCb (YUYV: to RGB first), one
//! `cv2.inRange` per colour, `cv2.findContours` and `cv2.moments` of every contour,
//! timed with `time.perf_counter` over many iterations, and prints its time per frame
//! next to criterion's estimate of `full_frame/*` and the ratio. Run both on the same
//! idle machine, one after the other.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_types::{ImageView, PixelFormat, YuvBox, rng::Rng};
use kestrel_vision::{DetectorConfig, MarkerClass, MarkerDetector, Search};
use nalgebra::Point2;
use std::hint::black_box;

const W: usize = 640;
const H: usize = 480;
const COLOURS: [[f64; 3]; 4] = [
    [255.0, 40.0, 40.0],
    [40.0, 255.0, 60.0],
    [60.0, 100.0, 255.0],
    [255.0, 60.0, 255.0],
];

fn yuv_f([r, g, b]: [f64; 3]) -> [f64; 3] {
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b,
    ]
}

/// Centres of the four discs, px.
const CENTRES: [(f64, f64); 4] = [
    (200.3, 180.6),
    (420.7, 190.2),
    (230.1, 330.9),
    (440.5, 320.4),
];

/// Linear canvas with four anti-aliased discs (r = 9 px) on the background `bg`.
fn canvas(bg: [f64; 3]) -> Vec<[f64; 3]> {
    let mut px = vec![bg; W * H];
    for (&(cu, cv), col) in CENTRES.iter().zip(COLOURS) {
        let r = 9.0;
        for y in (cv - r - 2.0) as usize..(cv + r + 2.0) as usize {
            for x in (cu - r - 2.0) as usize..(cu + r + 2.0) as usize {
                let mut n = 0;
                for j in 0..8 {
                    for i in 0..8 {
                        let u = x as f64 - 0.5 + (i as f64 + 0.5) / 8.0;
                        let v = y as f64 - 0.5 + (j as f64 + 0.5) / 8.0;
                        n += usize::from((u - cu).powi(2) + (v - cv).powi(2) <= r * r);
                    }
                }
                let c = n as f64 / 64.0;
                let p = &mut px[y * W + x];
                for k in 0..3 {
                    p[k] = p[k] * (1.0 - c) + col[k] * c;
                }
            }
        }
    }
    px
}

fn q(x: f64) -> u8 {
    x.round().clamp(0.0, 255.0) as u8
}

fn rgb8(px: &[[f64; 3]], rng: &mut Rng) -> Vec<u8> {
    px.iter()
        .flat_map(|p| p.map(|c| c + 3.0 * rng.normal()))
        .map(q)
        .collect()
}

fn yuyv(px: &[[f64; 3]], rng: &mut Rng) -> Vec<u8> {
    let mut out = Vec::with_capacity(W * H * 2);
    for pair in px.chunks_exact(2) {
        let mean = [0, 1, 2].map(|k| 0.5 * (pair[0][k] + pair[1][k]));
        let [_, u, v] = yuv_f(mean);
        for val in [yuv_f(pair[0])[0], u, yuv_f(pair[1])[0], v] {
            out.push(q(val + 3.0 * rng.normal()));
        }
    }
    out
}

fn classes() -> Vec<MarkerClass> {
    COLOURS
        .iter()
        .map(|&c| {
            let [y, u, v] = yuv_f(c);
            let b = YuvBox {
                min: [q(0.55 * y), q(u - 30.0), q(v - 30.0)],
                max: [255, q(u + 30.0), q(v + 30.0)],
            };
            MarkerClass {
                yuv: b,
                grow: b,
                min_radius_px: 3.0,
                max_radius_px: 15.0,
                diameter_m: None,
            }
        })
        .collect()
}

/// The textbook pipeline: whole-frame float conversion, then one pass per colour.
fn naive(data: &[u8], yuv: &mut [[f32; 3]], boxes: &[YuvBox]) -> Vec<(f32, f32)> {
    for (p, o) in data.chunks_exact(3).zip(yuv.iter_mut()) {
        let (r, g, b) = (p[0] as f32, p[1] as f32, p[2] as f32);
        *o = [
            (0.299 * r + 0.587 * g + 0.114 * b).round(),
            (128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b).round(),
            (128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b).round(),
        ];
    }
    boxes
        .iter()
        .map(|bx| {
            let (mut n, mut sx, mut sy) = (0f32, 0f32, 0f32);
            for (i, p) in yuv.iter().enumerate() {
                let inside = (0..3).all(|c| p[c] >= bx.min[c] as f32 && p[c] <= bx.max[c] as f32);
                if inside {
                    n += 1.0;
                    sx += (i % W) as f32;
                    sy += (i / W) as f32;
                }
            }
            (sx / n, sy / n)
        })
        .collect()
}

/// Writes the benchmarked frames (PNG for RGB8, raw bytes for YUYV) and the colour
/// boxes (`boxes.json`: per colour `min` and `max` as `[Y, U, V]`) for
/// `opencv_baseline.py`.
fn dump(frames: &[(&str, &Vec<u8>)]) {
    let dir = std::env::temp_dir().join("kestrel_bench");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, data) in frames {
        let bytes = if name.ends_with(".png") {
            png_rgb8(W, H, data)
        } else {
            data.to_vec()
        };
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let boxes: Vec<String> = classes()
        .iter()
        .map(|c| format!("{{\"min\": {:?}, \"max\": {:?}}}", c.yuv.min, c.yuv.max))
        .collect();
    let json = format!(
        "{{\"width\": {W}, \"height\": {H}, \"boxes\": [{}]}}\n",
        boxes.join(", ")
    );
    std::fs::write(dir.join("boxes.json"), json).unwrap();
    eprintln!("frames and boxes written to {}", dir.display());
}

/// A minimal PNG encoder (8-bit RGB, filter 0, stored deflate blocks).
fn png_rgb8(w: usize, h: usize, rgb: &[u8]) -> Vec<u8> {
    fn crc32(data: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let crc = crc32(&out[start..]);
        out.extend_from_slice(&crc.to_be_bytes());
    }
    let mut raw = Vec::with_capacity(h * (3 * w + 1));
    for row in rgb.chunks_exact(3 * w) {
        raw.push(0);
        raw.extend_from_slice(row);
    }
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
    for (i, b) in blocks.iter().enumerate() {
        z.push(u8::from(i + 1 == blocks.len()));
        let len = b.len() as u16;
        z.extend_from_slice(&len.to_le_bytes());
        z.extend_from_slice(&(!len).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65_521;
        b = (b + a) % 65_521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&(w as u32).to_be_bytes());
    ihdr.extend_from_slice(&(h as u32).to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &z);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// Benchmarks detection of `data` with no history as `full_frame/{name}` and, when
/// `tracked` (the four markers are found), steady-state ROI tracking as `roi/{name}`.
fn bench_frame(c: &mut Criterion, name: &str, data: &[u8], format: PixelFormat, tracked: bool) {
    let view = ImageView {
        width: W as u32,
        height: H as u32,
        format,
        data,
    };
    let cfg = DetectorConfig::default();
    let mut det = MarkerDetector::new(cfg, classes(), W as u32, H as u32).unwrap();
    if tracked {
        assert_eq!(det.process(&view, 0).unwrap().blobs.len(), 4);
    }
    c.bench_function(&format!("full_frame/{name}"), |b| {
        b.iter(|| {
            det.reset();
            black_box(det.process(black_box(&view), 0).unwrap())
        })
    });
    if tracked {
        det.process(&view, 0).unwrap();
        assert!(det.tracking_all());
        c.bench_function(&format!("roi/{name}"), |b| {
            b.iter(|| black_box(det.process(black_box(&view), 0).unwrap()))
        });
    }
}

/// Benchmarks the search a tracker with a pose makes (every marker where the pose
/// puts it, with its known radius: `Search::Known`) on `data` as `roi_known/{name}`;
/// the first marker must come out recovered (partly hidden), so that the known-radius
/// fit is what is timed.
fn bench_known(c: &mut Criterion, name: &str, data: &[u8]) {
    let view = ImageView {
        width: W as u32,
        height: H as u32,
        format: PixelFormat::Rgb8,
        data,
    };
    let plan: Vec<Search> = CENTRES
        .iter()
        .map(|&(u, v)| Search::Known {
            center_px: Point2::new(u, v),
            radius_px: 9.0,
        })
        .collect();
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), classes(), W as u32, H as u32).unwrap();
    let first = det.process_with(&view, 0, &plan, false).unwrap();
    assert_eq!(first.blobs.len(), 4);
    assert!(first.blobs[0].recovered && !first.blobs[1].recovered);
    c.bench_function(&format!("roi_known/{name}"), |b| {
        b.iter(|| black_box(det.process_with(black_box(&view), 0, &plan, false).unwrap()))
    });
}

fn bench(c: &mut Criterion) {
    let mut rng = Rng::new(1);
    let px = canvas([12.0, 14.0, 18.0]);
    let rgb = rgb8(&px, &mut rng);
    let yuv = yuyv(&px, &mut rng);
    bench_frame(c, "rgb8", &rgb, PixelFormat::Rgb8, true);
    bench_frame(c, "yuyv", &yuv, PixelFormat::Yuyv, true);
    // Worst case for the dark-pixel early reject: a bright grey background (Y ≈ 150),
    // so no chunk is dark and every block must be tested against the colour boxes.
    let bright: Vec<u8> = rgb.iter().map(|&b| b.saturating_add(140)).collect();
    let bright_px: Vec<[f64; 3]> = px.iter().map(|p| p.map(|c| c + 140.0)).collect();
    let bright_yuv = yuyv(&bright_px, &mut rng);
    bench_frame(
        c,
        "rgb8_bright_background",
        &bright,
        PixelFormat::Rgb8,
        false,
    );
    bench_frame(
        c,
        "yuyv_bright_background",
        &bright_yuv,
        PixelFormat::Yuyv,
        false,
    );
    // A dim grey background (Y ≈ 58, a webcam's black level and noise at a short
    // exposure): above every box's Y floor, below the RGB gate (the dimmest colour the
    // boxes admit), so rows are rejected by one compare per byte.
    let dim: Vec<u8> = rgb.iter().map(|&b| b.saturating_add(44)).collect();
    bench_frame(c, "rgb8_dim_background", &dim, PixelFormat::Rgb8, false);
    // The markers on a grey wall (Y ≈ 154): the bright background with the markers
    // still in their boxes, found and then tracked in their regions of interest.
    let wall_px = canvas([152.0, 154.0, 158.0]);
    let wall = rgb8(&wall_px, &mut rng);
    let wall_yuv = yuyv(&wall_px, &mut rng);
    bench_frame(c, "rgb8_grey_wall", &wall, PixelFormat::Rgb8, true);
    bench_frame(c, "yuyv_grey_wall", &wall_yuv, PixelFormat::Yuyv, true);
    if std::env::var_os("KESTREL_BENCH_DUMP").is_some_and(|v| v == "1") {
        dump(&[
            ("rgb8_dark.png", &rgb),
            ("rgb8_bright.png", &bright),
            ("yuyv_dark.yuyv", &yuv),
            ("yuyv_bright.yuyv", &bright_yuv),
        ]);
    }
    let boxes: Vec<YuvBox> = classes().iter().map(|c| c.yuv).collect();
    let mut buf = vec![[0f32; 3]; W * H];
    // The first disc a third hidden by a dark bar (a boom in front of the ball), all
    // four searched where a pose would predict them, with their known radius: the
    // hidden one is fitted as a circle of that radius through its visible limb.
    let mut hidden_px = px.clone();
    let (cu, cv) = CENTRES[0];
    for y in (cv - 12.0) as usize..(cv + 12.0) as usize {
        for x in (cu + 3.0) as usize..(cu + 14.0) as usize {
            hidden_px[y * W + x] = [25.0, 25.0, 25.0];
        }
    }
    let hidden = rgb8(&hidden_px, &mut rng);
    bench_known(c, "rgb8_one_hidden", &hidden);
    c.bench_function("naive_baseline/rgb8", |b| {
        b.iter(|| black_box(naive(black_box(&rgb), &mut buf, &boxes)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
