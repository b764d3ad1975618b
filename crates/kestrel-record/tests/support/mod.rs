//! A seeded recording: six cameras, one per way a frame can arrive (raw YUYV, RGB and grey
//! pixels, MJPEG, RGB and grey PNG), with a missing frame, drops, availability times,
//! detections, poses (valid and not), IMU samples and telemetry.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use image::ImageEncoder;
use kestrel_record::{DetectionRecord, McapRecorder, PoseRecord, RecorderConfig};
use kestrel_types::rng::Rng;
use kestrel_types::{
    Blob2, BodyPose, Detections, Frame, FrameSet, FrameSlot, ImuSample, PixelFormat, RawEncoding,
};
use nalgebra::{Isometry3, Point2, Vector3};
use std::path::{Path, PathBuf};

/// Camera names, in rig order; the name says how the camera's frames arrive.
pub const NAMES: [&str; 6] = ["yuyv", "rgb", "grey", "mjpeg", "png", "png_grey"];

pub const RIG_TOML: &str = "# a rig\n[[camera]]\nname = \"yuyv\"\nwidth = 64\n";
pub const BODY_TOML: &str = "name = \"quad\"\n[[marker]]\nname = \"front\"\n";

/// A fresh temporary folder under the target dir.
pub fn temp_dir(name: &str) -> PathBuf {
    let base = std::env::var_os("CARGO_TARGET_TMPDIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    let dir = base.join(format!("kestrel-record-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn noise(rng: &mut Rng, n: usize) -> Vec<u8> {
    (0..n).map(|_| (rng.next_u64() >> 56) as u8).collect()
}

/// A smooth image with noise (so JPEG has something to keep).
fn picture(rng: &mut Rng, w: u32, h: u32, channels: usize) -> Vec<u8> {
    let mut v = Vec::with_capacity((w * h) as usize * channels);
    for y in 0..h {
        for x in 0..w {
            for c in 0..channels {
                let base = (x * 3 + y * 2 + c as u32 * 40) as u8;
                v.push(base.wrapping_add((rng.next_u64() >> 60) as u8));
            }
        }
    }
    v
}

pub fn encode_png(data: &[u8], w: u32, h: u32, colour: image::ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(data, w, h, colour)
        .unwrap();
    out
}

pub fn encode_jpeg(data: &[u8], w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
        .write_image(data, w, h, image::ExtendedColorType::Rgb8)
        .unwrap();
    out
}

/// The frame a live camera delivering `bytes` as MJPEG gives (decoded by `image`).
pub fn decode_jpeg(bytes: &[u8]) -> Vec<u8> {
    image::load_from_memory_with_format(bytes, image::ImageFormat::Jpeg)
        .unwrap()
        .to_rgb8()
        .into_raw()
}

/// Frame set `k` of the seeded run.
pub fn frame_set(rng: &mut Rng, k: u64, w: u32, h: u32) -> FrameSet {
    let mut set = FrameSet::new(NAMES.len());
    set.index = k;
    for (c, slot) in set.slots.iter_mut().enumerate() {
        // Grey camera misses set 4; the MJPEG camera dropped 2 frames before set 3.
        if c == 2 && k == 4 {
            *slot = FrameSlot {
                frame: None,
                raw: RawEncoding::None,
                t_available_ns: None,
                dropped_before: 0,
            };
            continue;
        }
        let dropped = u64::from(c == 3 && k == 3) * 2;
        let t_ns = 1_000_000_000 + k * 33_333_333 + c as u64 * 1_234_567 + (rng.next_u64() % 1000);
        let (format, data, raw) = match NAMES[c] {
            "yuyv" => (
                PixelFormat::Yuyv,
                noise(rng, (w * h * 2) as usize),
                RawEncoding::None,
            ),
            "rgb" => (
                PixelFormat::Rgb8,
                noise(rng, (w * h * 3) as usize),
                RawEncoding::None,
            ),
            "grey" => (
                PixelFormat::Gray8,
                noise(rng, (w * h) as usize),
                RawEncoding::None,
            ),
            "mjpeg" => {
                let jpeg = encode_jpeg(&picture(rng, w, h, 3), w, h);
                (
                    PixelFormat::Rgb8,
                    decode_jpeg(&jpeg),
                    RawEncoding::Mjpeg(jpeg),
                )
            }
            "png" => {
                let px = picture(rng, w, h, 3);
                let png = encode_png(&px, w, h, image::ExtendedColorType::Rgb8);
                (PixelFormat::Rgb8, px, RawEncoding::Png(png))
            }
            _ => {
                let px = picture(rng, w, h, 1);
                let png = encode_png(&px, w, h, image::ExtendedColorType::L8);
                (PixelFormat::Gray8, px, RawEncoding::Png(png))
            }
        };
        let live = c < 4;
        *slot = FrameSlot {
            frame: Some(Frame {
                camera: c,
                seq: k + 100 * c as u64 + if c == 3 && k >= 3 { 2 } else { 0 },
                t_ns,
                width: w,
                height: h,
                format,
                data,
            }),
            raw,
            t_available_ns: live.then_some(t_ns + 4_000_000 + (rng.next_u64() % 999_999)),
            dropped_before: dropped,
        };
    }
    set
}

pub fn detections(rng: &mut Rng, set: &FrameSet) -> Vec<DetectionRecord> {
    set.slots
        .iter()
        .enumerate()
        .filter_map(|(c, s)| s.frame.as_ref().map(|f| (c, f.t_ns)))
        .map(|(c, t_ns)| {
            if c == 5 && set.index == 2 {
                return DetectionRecord {
                    set_index: set.index,
                    camera: c,
                    t_ns,
                    blobs: vec![],
                    error: Some("frame is 64x48, the rig says 640x480".into()),
                };
            }
            let blobs = (0..4)
                .map(|m| Blob2 {
                    marker: m,
                    center_px: Point2::new(rng.range(0.0, 64.0), rng.range(0.0, 48.0)),
                    radius_px: rng.range(1.0, 9.0),
                    pixel_count: (rng.next_u64() % 200) as u32,
                    roundness: rng.uniform(),
                    recovered: m == 2,
                    center_sigma_px: (m != 2).then_some(0.05 * (m + 1) as f64),
                })
                .collect();
            DetectionRecord::new(
                set.index,
                &Detections {
                    camera: c,
                    t_ns,
                    blobs,
                },
            )
        })
        .collect()
}

pub fn pose(rng: &mut Rng, set: &FrameSet) -> PoseRecord {
    let t_ns = set.t_capture_ns().unwrap();
    if set.index == 4 {
        return PoseRecord::invalid(set.index, t_ns, "world", "only 2 markers triangulated");
    }
    let iso = Isometry3::new(
        Vector3::new(
            rng.gauss(0.0, 1.0),
            rng.gauss(0.0, 1.0),
            rng.range(1.0, 4.0),
        ),
        Vector3::new(
            rng.gauss(0.0, 1.0),
            rng.gauss(0.0, 1.0),
            rng.gauss(0.0, 1.0),
        ),
    );
    PoseRecord::valid(
        set.index,
        "world",
        &BodyPose {
            t_ns,
            ref_from_body: iso,
            residual_m: rng.range(0.0, 0.01),
            markers_used: vec![0, 1, 3],
        },
    )
}

pub fn imu(rng: &mut Rng, k: u64) -> ImuSample {
    ImuSample {
        t_ns: 1_000_000_000 + k * 1_000_000,
        seq: k,
        gyro_rad_s: Vector3::new(rng.normal(), rng.normal(), rng.normal()),
        accel_m_s2: Vector3::new(rng.normal(), rng.normal(), -9.81 + rng.normal()),
    }
}

/// What was written.
pub struct Written {
    pub sets: Vec<FrameSet>,
    pub detections: Vec<DetectionRecord>,
    pub poses: Vec<PoseRecord>,
    pub imu: Vec<ImuSample>,
}

pub fn config(chunk_bytes: u64) -> RecorderConfig {
    let mut config = RecorderConfig::new(NAMES.iter().map(|s| s.to_string()).collect());
    config.rig_toml = Some(RIG_TOML.to_string());
    config.body_toml = Some(BODY_TOML.to_string());
    config.chunk_bytes = chunk_bytes;
    config
}

/// Writes `count` seeded sets (with their detections, pose, 3 IMU samples and a telemetry
/// message each) into `rec`, returning what was written. The recorder is left open.
pub fn write_run(rec: &mut McapRecorder, seed: u64, count: u64, w: u32, h: u32) -> Written {
    let mut rng = Rng::new(seed);
    let mut out = Written {
        sets: vec![],
        detections: vec![],
        poses: vec![],
        imu: vec![],
    };
    for k in 0..count {
        let set = frame_set(&mut rng, k, w, h);
        rec.write_frame_set(&set).unwrap();
        for d in detections(&mut rng, &set) {
            rec.write_detections(&d).unwrap();
            out.detections.push(d);
        }
        let p = pose(&mut rng, &set);
        rec.write_pose(&p).unwrap();
        out.poses.push(p);
        for i in 0..3 {
            let s = imu(&mut rng, k * 3 + i);
            rec.write_imu(&s).unwrap();
            out.imu.push(s);
        }
        rec.write_json(
            "/telemetry",
            set.t_capture_ns().unwrap(),
            &serde_json::json!({"battery_v": 11.1, "set": k}),
        )
        .unwrap();
        out.sets.push(set);
    }
    out
}

/// Records `count` sets into `path` and closes the file.
pub fn record(path: &Path, seed: u64, count: u64, chunk_bytes: u64) -> Written {
    let mut rec = McapRecorder::create(path, config(chunk_bytes)).unwrap();
    let written = write_run(&mut rec, seed, count, 64, 48);
    rec.finish().unwrap();
    written
}
