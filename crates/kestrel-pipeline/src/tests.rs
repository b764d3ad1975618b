#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The loop on an in-memory source: discs drawn where the paper rig projects the body's
//! markers (an independent oracle: the projection, not the tracker), a missing camera,
//! the stop flag, a source of the wrong size.

use super::*;
use kestrel_geometry::Camera;
use kestrel_io::PoseLine;
use kestrel_track::{FrameOfReference, NoClock, StationConfig};
use kestrel_types::{Body, Frame, FrameSlot, PixelFormat, Rig, TimeNs};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rig_body() -> (Rig, Body) {
    let rig = std::fs::read_to_string(root().join("configs/paper_rig.toml")).unwrap();
    let body = std::fs::read_to_string(root().join("configs/quad.toml")).unwrap();
    (
        kestrel_config::parse_rig(&rig, "paper_rig.toml").unwrap(),
        kestrel_config::parse_body(&body, "quad.toml").unwrap(),
    )
}

/// A pose 2.7 m in front of camera 0, tilted so that no marker hides another.
fn pose(i: usize) -> Isometry3<f64> {
    pose_at(i as f64)
}

/// [`pose`] between the sets: `x` in set intervals (the vehicle moves on while a later
/// camera captures).
fn pose_at(x: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.02 * x, 0.3, 2.7),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -1.4)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3 + 0.05 * x),
    )
}

/// A frame of camera `cam` with each marker drawn as a flat disc of its colour, radius
/// `f·R/depth` at its projection.
fn draw(rig: &Rig, body: &Body, cam: usize, ref_from_body: &Isometry3<f64>, t_ns: TimeNs) -> Frame {
    let spec = &rig.cameras[cam];
    let camera = Camera::new(spec);
    let (w, h) = (
        spec.intrinsics.width as usize,
        spec.intrinsics.height as usize,
    );
    let mut data = vec![12u8; w * h * 3];
    for m in &body.markers {
        let p_ref = ref_from_body * Point3::from(m.position_in_body_m);
        let depth = (spec.cam_from_ref * p_ref).z;
        let Some(px) = camera.project(&p_ref) else {
            continue;
        };
        let r = spec.intrinsics.fx * m.diameter_m * 0.5 / depth;
        for v in 0..h {
            for u in 0..w {
                let (du, dv) = (u as f64 - px.x, v as f64 - px.y);
                if du * du + dv * dv <= r * r {
                    data[(v * w + u) * 3..][..3].copy_from_slice(&m.rgb);
                }
            }
        }
    }
    Frame {
        camera: cam,
        seq: 0,
        t_ns,
        width: w as u32,
        height: h as u32,
        format: PixelFormat::Rgb8,
        data,
    }
}

/// Frame sets from memory; `None` entries are missing frames.
struct VecSource {
    sets: Vec<Vec<Option<Frame>>>,
    next: usize,
}

impl FrameSource for VecSource {
    type Error = std::io::Error;
    fn camera_count(&self) -> usize {
        self.sets.first().map_or(2, Vec::len)
    }
    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, std::io::Error> {
        let Some(frames) = self.sets.get(self.next) else {
            return Ok(false);
        };
        set.index = self.next as u64;
        set.slots = frames
            .iter()
            .map(|f| FrameSlot {
                frame: f.clone(),
                ..FrameSlot::default()
            })
            .collect();
        self.next += 1;
        Ok(true)
    }
}

fn source(n: usize, rig: &Rig, body: &Body) -> VecSource {
    let sets = (0..n)
        .map(|i| {
            let t = i as u64 * 33_333_333;
            (0..2)
                .map(|c| Some(draw(rig, body, c, &pose(i), t)))
                .collect()
        })
        .collect();
    VecSource { sets, next: 0 }
}

/// A station for the paper rig and a `poses.jsonl` sink into memory, in the camera frame.
fn station_and_sink() -> (GroundStation, PosesJsonl<Vec<u8>>) {
    let (rig, body) = rig_body();
    let station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
    let builder = PoseLineBuilder::new(
        station.tracker().camera_names(),
        station.tracker().marker_names(),
        FrameOfReference::Camera,
    );
    (station, PosesJsonl::new("poses.jsonl", builder, Vec::new()))
}

fn lines(bytes: &[u8]) -> Vec<PoseLine> {
    String::from_utf8(bytes.to_vec())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn every_set_gives_a_line_and_the_poses_match_the_drawn_ones() {
    // Given five frame sets drawn from known poses, when run through the loop, then each
    // gives a poses.jsonl line with its capture time, valid, within 5 mm of the drawn pose
    // (flat hard-edged discs: centres within ≈0.1 px → ≈1 mm at 2.7 m; 5 mm leaves room
    // for the 4-marker fit), and the summary counts five valid sets.
    let (rig, body) = rig_body();
    let mut src = source(5, &rig, &body);
    let (mut station, mut sink) = station_and_sink();
    let stop = AtomicBool::new(false);
    let mut seen = 0;
    let summary = run(
        &mut src,
        &mut station,
        &mut [&mut sink],
        &mut NoClock,
        &stop,
        &mut |n| seen = n,
    )
    .unwrap();
    assert_eq!((summary.sets, summary.valid, seen), (5, 5, 5));
    let ls = lines(&sink.into_inner());
    assert_eq!(ls.len(), 5);
    for (i, l) in ls.iter().enumerate() {
        assert!(l.valid, "{i}: {:?}", l.reason);
        assert_eq!(l.t_ns, i as u64 * 33_333_333);
        let err_m = (l.pose().unwrap().translation.vector - pose(i).translation.vector).norm();
        assert!(err_m < 0.005, "set {i}: {err_m} m");
    }
    assert!(
        summary.to_json()["latency_ms"].is_null(),
        "NoClock measures nothing"
    );
}

#[test]
fn a_missing_camera_is_named_as_the_cause() {
    // Given a set where the right camera gave no frame, then that set is invalid with
    // the camera named in the line and counted under that cause, and the loop goes on.
    let (rig, body) = rig_body();
    let mut src = source(3, &rig, &body);
    src.sets[1][1] = None;
    let (mut station, mut sink) = station_and_sink();
    let stop = AtomicBool::new(false);
    let summary = run(
        &mut src,
        &mut station,
        &mut [&mut sink],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(summary.valid, 2);
    assert_eq!(summary.frames_missing, vec![0, 1]);
    let key = summary.invalid_reasons.keys().next().unwrap();
    assert!(
        key.contains("\"right\"") && key.contains("no frame"),
        "{key}"
    );
    let ls = lines(&sink.into_inner());
    assert!(
        ls[1].reason.as_ref().unwrap().contains("camera \"right\""),
        "{:?}",
        ls[1].reason
    );
    assert!(ls[2].valid);
}

#[test]
fn the_stop_flag_ends_the_run_with_the_sinks_finished() {
    struct Counting(usize, bool);
    impl Sink for Counting {
        fn on_set(
            &mut self,
            _: &FrameSet,
            _: &StationOutput,
            _: &SetContext<'_>,
        ) -> Result<(), PipelineError> {
            self.0 += 1;
            Ok(())
        }
        fn finish(&mut self) -> Result<(), PipelineError> {
            self.1 = true;
            Ok(())
        }
    }
    let (rig, body) = rig_body();
    let mut src = source(6, &rig, &body);
    let mut station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
    let mut sink = Counting(0, false);
    let stop = AtomicBool::new(false);
    // Ctrl-C arrives during the third set.
    let summary = run(
        &mut src,
        &mut station,
        &mut [&mut sink],
        &mut NoClock,
        &stop,
        &mut |n| {
            if n == 3 {
                stop.store(true, Ordering::Relaxed);
            }
        },
    )
    .unwrap();
    assert_eq!((summary.sets, sink.0, sink.1), (3, 3, true));
}

#[test]
fn a_source_with_another_camera_count_is_refused() {
    let (rig, body) = rig_body();
    let mut src = VecSource {
        sets: vec![vec![None, None, None]],
        next: 0,
    };
    let mut station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
    let stop = AtomicBool::new(false);
    let e = run(
        &mut src,
        &mut station,
        &mut [],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("3 camera(s), the rig 2"), "{e}");
}

#[test]
fn latency_percentiles_use_the_nearest_rank() {
    let ns: Vec<u64> = (1..=100).map(|i| i * 1_000_000).collect();
    let l = LatencyStats::from_ns(&ns).unwrap();
    assert_eq!((l.median_ms, l.p99_ms, l.max_ms), (50.0, 99.0, 100.0));
    assert!(LatencyStats::from_ns(&[]).is_none());
}

fn origin_of(src: &mut VecSource, limit_m: f64) -> Result<nalgebra::Isometry3<f64>, OriginError> {
    let (rig, body) = rig_body();
    let mut station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
    let mut poses = PoseCollector::default();
    let stop = AtomicBool::new(false);
    let summary = run(
        src,
        &mut station,
        &mut [&mut poses],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap();
    estimate_origin(&poses.ref_from_body, &summary, limit_m).map(|m| m.mean)
}

#[test]
fn the_origin_is_the_standing_pose_and_moving_or_unreadable_runs_are_refused_with_the_cause() {
    let (rig, body) = rig_body();
    // Given four sets of one pose, the origin is that pose (5 mm: as above).
    let still: Vec<Vec<Option<Frame>>> = (0..4)
        .map(|i| {
            (0..2)
                .map(|c| Some(draw(&rig, &body, c, &pose(0), i * 33_000_000)))
                .collect()
        })
        .collect();
    let o = origin_of(
        &mut VecSource {
            sets: still,
            next: 0,
        },
        0.02,
    )
    .unwrap();
    assert!((o.translation.vector - pose(0).translation.vector).norm() < 0.005);
    // Given poses 2 cm apart per set (6 cm over four), the spread is refused, naming the
    // rig as a possible cause too (issue 13: the hint blamed visibility).
    let e = origin_of(&mut source(4, &rig, &body), 0.02)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the vehicle moved") && e.contains("rig's calibration"),
        "{e}"
    );
    // Given no frame at all, the hint says no image could be read.
    let none = VecSource {
        sets: vec![vec![None, None]; 3],
        next: 0,
    };
    let mut none = none;
    let e = origin_of(&mut none, 0.02).unwrap_err().to_string();
    assert!(
        e.contains("no image could be read") && e.contains("no valid pose in 3"),
        "{e}"
    );
}

/// Two fake 640x480 30 fps cameras, "fake-left" and "fake-right" (`right_offset_ns`
/// behind), each with `n` frames drawn from `pose(i)` and encoded by `encode`; with their
/// clock, the first capture time and the frame period.
fn fake_cameras(
    format: kestrel_capture::CaptureFormat,
    n: usize,
    right_offset_ns: u64,
    encode: fn(&Frame) -> Vec<u8>,
) -> (
    Vec<kestrel_capture::FakeCamera>,
    kestrel_capture::ManualClock,
    u64,
    u64,
) {
    use kestrel_capture::{FakeCamera, Interval, ManualClock, Mode};
    let (rig, body) = rig_body();
    let mode = Mode {
        format,
        width: 640,
        height: 480,
        interval: Interval::from_fps(30),
    };
    let clock = ManualClock::new(0);
    let t0 = 1_000_000_000;
    let period = mode.interval.ns();
    let mut cams = Vec::new();
    for (c, name, offset) in [(0, "fake-left", 0), (1, "fake-right", right_offset_ns)] {
        let mut cam = FakeCamera::new(name, mode, clock.clone());
        for i in 0..n {
            let t = t0 + i as u64 * period + offset;
            // Drawn where the vehicle is at this camera's own capture time.
            let at = pose_at(i as f64 + offset as f64 / period as f64);
            let bytes: std::sync::Arc<[u8]> = encode(&draw(&rig, &body, c, &at, t)).into();
            cam.push_frame(t, 8_000_000, bytes);
        }
        cams.push(cam);
    }
    (cams, clock, t0, period)
}

/// YUYV bytes of an RGB frame (BT.601 full range; each pair's chroma from its mean).
fn yuyv_of(f: &Frame) -> Vec<u8> {
    f.data
        .chunks_exact(6)
        .flat_map(|p| {
            let a = kestrel_types::yuv_from_rgb(p[0], p[1], p[2]);
            let b = kestrel_types::yuv_from_rgb(p[3], p[4], p[5]);
            let u = ((a[1] as u16 + b[1] as u16) / 2) as u8;
            let v = ((a[2] as u16 + b[2] as u16) / 2) as u8;
            [a[0], u, b[0], v]
        })
        .collect()
}

#[test]
fn live_cameras_drive_the_same_loop_with_drops_and_an_unplug() {
    // Given two fake V4L2 cameras (YUYV 640x480 at 30 fps, the right one 4 ms behind)
    // sending frames drawn from known poses (each where the vehicle is at that camera's
    // capture: 0.6 m/s, 1.5 rad/s), the right one dropping frame 3 and unplugged
    // at frame 7; when the live source runs through the loop; then sets 0..7 give lines,
    // set 3 is invalid naming the right camera, the others are within 5 mm of the drawn
    // poses, the drop is counted, and the unplug ends the run with an error naming the
    // camera — after the poses sink was finished (the file holds every line).
    use kestrel_capture::{CaptureFormat, LiveSource, PairingConfig};
    let (mut cams, clock, t0, period) = fake_cameras(CaptureFormat::Yuyv, 10, 4_000_000, yuyv_of);
    cams[1].drop_seq(3);
    cams[1].unplug_at_seq(7);
    let mut src = LiveSource::new(cams, clock.clone(), PairingConfig::default()).unwrap();
    let (mut station, mut sink) = station_and_sink();
    let stop = AtomicBool::new(false);
    let e = run(
        &mut src,
        &mut station,
        &mut [&mut sink],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("fake-right"), "{e}");
    let ls = lines(&sink.into_inner());
    assert_eq!(ls.len(), 7, "sets 0..7 before the unplug");
    for (i, l) in ls.iter().enumerate() {
        if i == 3 {
            assert!(!l.valid);
            assert!(
                l.reason.as_ref().unwrap().contains("camera \"right\""),
                "{:?}",
                l.reason
            );
            continue;
        }
        assert!(l.valid, "set {i}: {:?}", l.reason);
        // The set's time is its earliest frame: the left camera's capture time.
        assert_eq!(l.t_ns, t0 + i as u64 * period);
        let err_m = (l.pose().unwrap().translation.vector - pose(i).translation.vector).norm();
        assert!(err_m < 0.005, "set {i}: {err_m} m");
    }
}

/// Baseline JPEG bytes of an RGB frame (quality 90) with every DHT segment removed, as
/// UVC webcams send MJPEG: the decoder must insert the standard tables.
fn uvc_mjpeg_of(f: &Frame) -> Vec<u8> {
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode(&f.data, f.width, f.height, image::ExtendedColorType::Rgb8)
        .unwrap();
    // Markers up to the first SOS (0xFFDA) carry a 2-byte length; drop the DHTs (0xFFC4).
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while i + 4 <= jpeg.len() && jpeg[i] == 0xFF && jpeg[i + 1] != 0xDA {
        let len = u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize;
        if jpeg[i + 1] != 0xC4 {
            out.extend_from_slice(&jpeg[i..i + 2 + len]);
        }
        i += 2 + len;
    }
    out.extend_from_slice(&jpeg[i..]);
    assert!(
        out.len() < jpeg.len(),
        "the encoder wrote no DHT segment to drop"
    );
    out
}

#[test]
fn mjpeg_cameras_record_and_replay_to_the_same_poses() {
    // Given two fake V4L2 cameras in MJPEG 640x480 at 30 fps sending, as UVC webcams do,
    // JPEG frames without Huffman tables (quality 90, drawn from known poses); when the
    // live source runs through the loop into poses.jsonl and an MCAP recording, then every
    // set is valid within 5 mm of its pose (as for YUYV above: JPEG at quality 90 moves a
    // disc's centre by well under 0.1 px), the recording holds the MJPEG bytes as captured
    // (a `CompressedImage` per frame), and replaying it through the same loop (the same
    // decoder, tables inserted again) gives poses.jsonl byte for byte.
    use kestrel_capture::{CaptureFormat, LiveSource, MjpegDecoder, MjpegOutput, PairingConfig};
    use kestrel_record::{McapRecorder, McapSource, RecorderConfig};
    let rig = rig_body().0;
    let n = 6;
    let (cams, clock, _, _) = fake_cameras(CaptureFormat::Mjpeg, n, 3_000_000, uvc_mjpeg_of);
    let dir = std::env::temp_dir().join(format!("kestrel-pipeline-mjpeg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mcap = dir.join("live.mcap");
    let names: Vec<String> = rig.cameras.iter().map(|c| c.name.clone()).collect();
    let mut recording =
        McapSink::new(McapRecorder::create(&mcap, RecorderConfig::new(names.clone())).unwrap());
    let mut src = LiveSource::new(cams, clock.clone(), PairingConfig::default()).unwrap();
    let (mut station, mut sink) = station_and_sink();
    let stop = AtomicBool::new(false);
    let summary = run(
        &mut src,
        &mut station,
        &mut [&mut sink, &mut recording],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(summary.sets, n);
    let live = sink.into_inner();
    let ls = lines(&live);
    assert_eq!(ls.len(), n);
    for (i, l) in ls.iter().enumerate() {
        assert!(l.valid, "set {i}: {:?}", l.reason);
        let err_m = (l.pose().unwrap().translation.vector - pose(i).translation.vector).norm();
        assert!(err_m < 0.005, "set {i}: {err_m} m");
    }
    let run_back = kestrel_record::read_recording(&mcap).unwrap();
    for name in &names {
        let topic = kestrel_record::compressed_image_topic(name);
        assert_eq!(
            run_back.message_counts.get(&topic),
            Some(&(n as u64)),
            "{topic}"
        );
    }

    // Replay with the live decoder (what `kestrel replay` plugs in).
    let mut rgb = MjpegDecoder::new(MjpegOutput::Rgb8);
    let mut replay_src =
        McapSource::open(&mcap)
            .unwrap()
            .with_decoder(Box::new(move |_kind, bytes, frame| {
                Ok(rgb.decode_into(bytes, frame, "replay")?)
            }));
    let (mut station, mut sink) = station_and_sink();
    run(
        &mut replay_src,
        &mut station,
        &mut [&mut sink],
        &mut NoClock,
        &stop,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(
        String::from_utf8(sink.into_inner()).unwrap(),
        String::from_utf8(live).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
