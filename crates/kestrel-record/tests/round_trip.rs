//! Given a seeded run of every frame format with detections, poses, IMU and telemetry,
//! when it is recorded and read back, then frames, times and records are bit-identical.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use kestrel_record::{McapReader, McapSource, RecordError, read_recording};
use kestrel_types::{FrameSet, FrameSource, ImuSample};

fn replay(path: &std::path::Path) -> (Vec<FrameSet>, McapSource) {
    let mut source = McapSource::open(path).unwrap();
    let mut set = FrameSet::new(source.camera_count());
    let mut out = vec![];
    while source.next_set(&mut set).unwrap() {
        out.push(set.clone());
    }
    (out, source)
}

#[test]
fn every_format_replays_bit_identically() {
    let dir = support::temp_dir("round-trip");
    let path = dir.join("run.mcap");
    let written = support::record(&path, 7, 12, 64 * 1024);

    let (sets, source) = replay(&path);
    assert_eq!(source.camera_count(), support::NAMES.len());
    assert_eq!(source.reader().damage(), None);
    assert_eq!(source.reader().rig_toml(), Some(support::RIG_TOML));
    assert_eq!(source.reader().body_toml(), Some(support::BODY_TOML));
    assert_eq!(sets.len(), written.sets.len());
    for (got, want) in sets.iter().zip(&written.sets) {
        // FrameSet equality covers index, pixels, seq, t_ns, size, format, raw bytes,
        // t_available_ns and dropped_before of every slot.
        assert_eq!(got, want, "set {}", want.index);
    }

    let run = read_recording(&path).unwrap();
    assert_eq!(run.damage, None);
    assert_eq!(run.poses, written.poses);
    assert_eq!(run.detections, written.detections);
    let imu: Vec<ImuSample> = run.imu.iter().map(ImuSample::from).collect();
    assert_eq!(imu, written.imu);
    // Valid poses come back as the identical isometry.
    for (got, want) in run.poses.iter().zip(&written.poses) {
        assert_eq!(got.pose(), want.pose());
    }
    assert_eq!(run.message_counts["/kestrel/frame_set"], 12);
    assert_eq!(run.message_counts["/kestrel/pose"], 12);
    assert_eq!(run.message_counts["/pose"], 11);
    assert_eq!(run.message_counts["/tf"], 11);
    assert_eq!(run.message_counts["/imu"], 36);
    assert_eq!(run.message_counts["/telemetry"], 12);
    assert_eq!(run.message_counts["/camera/grey/image"], 11);
    assert_eq!(run.message_counts["/camera/mjpeg/compressed"], 12);
    // One annotation message per detection record without an error (set 2 of camera 5 has one).
    assert_eq!(run.message_counts["/camera/png_grey/annotations"], 11);
    assert_eq!(run.message_counts["/camera/yuyv/annotations"], 12);
}

#[test]
fn a_decoder_that_gives_other_pixels_is_caught_by_the_recorded_crc() {
    let dir = support::temp_dir("crc");
    let path = dir.join("run.mcap");
    support::record(&path, 3, 2, 0);
    let mut source =
        McapSource::open(&path)
            .unwrap()
            .with_decoder(Box::new(|kind, bytes, frame| {
                kestrel_record::decode_compressed(kind, bytes, frame, None)?;
                frame.data[0] ^= 1;
                Ok(())
            }));
    let mut set = FrameSet::new(source.camera_count());
    let err = source.next_set(&mut set).unwrap_err();
    assert!(
        matches!(
            err,
            RecordError::Decode {
                set: 0,
                camera: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("CRC-32"), "{err}");
}

#[test]
fn a_file_that_is_not_a_recording_is_refused_naming_the_file() {
    let dir = support::temp_dir("not-mcap");
    let path = dir.join("poses.jsonl");
    std::fs::write(&path, b"{\"frame\": 0}\n").unwrap();
    let err = McapReader::open(&path).err().unwrap();
    let msg = err.to_string();
    assert!(
        msg.contains("poses.jsonl") && msg.contains("expected a kestrel MCAP recording"),
        "{msg}"
    );
    let missing = McapReader::open(&dir.join("nope.mcap")).err().unwrap();
    assert!(matches!(missing, RecordError::Io { .. }), "{missing}");
}

#[test]
fn a_set_with_the_wrong_number_of_slots_or_a_short_buffer_is_refused() {
    let dir = support::temp_dir("bad-frame");
    let path = dir.join("run.mcap");
    let mut rec = kestrel_record::McapRecorder::create(&path, support::config(0)).unwrap();
    let err = rec.write_frame_set(&FrameSet::new(2)).unwrap_err();
    assert!(err.to_string().contains("expected 6 slots"), "{err}");
    let mut rng = kestrel_types::rng::Rng::new(1);
    let mut set = support::frame_set(&mut rng, 0, 16, 8);
    set.slots[1].frame.as_mut().unwrap().data.pop();
    let err = rec.write_frame_set(&set).unwrap_err();
    assert!(
        err.to_string().contains("needs 384 bytes, got 383"),
        "{err}"
    );
    assert!(rec.write_json("/tf", 0, &1).is_err());
    let summary = rec.finish().unwrap();
    assert_eq!(summary.sets, 0);
    // Nothing of the refused sets was written: the file replays empty.
    let (sets, _) = replay(&path);
    assert!(sets.is_empty());
}

#[test]
fn the_recorder_and_the_source_can_move_to_another_thread() {
    fn send<T: Send>() {}
    send::<kestrel_record::McapRecorder>();
    send::<McapSource>();
    send::<RecordError>();
}
