//! Given a seeded recording, when the `mcap` Python package (PyPI) reads it, then it sees
//! the channels, schemas, encodings and message counts written, the `kestrel` metadata,
//! each camera's first image equal to the frame (pixels) or to the captured bytes, and the
//! pose records. Skips with a notice when Python or its `mcap` module is missing; fails
//! instead when `KESTREL_REQUIRE_MCAP_PY=1` (CI).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use kestrel_types::{PixelFormat, RawEncoding};
use serde_json::{Value, json};
use std::io::Write;
use std::process::Command;

#[test]
fn the_mcap_python_package_reads_the_recording() {
    let dir = support::temp_dir("python");
    let path = dir.join("run.mcap");
    let written = support::record(&path, 21, 8, 32 * 1024);

    let count = |f: &dyn Fn(usize) -> bool| -> u64 {
        written
            .sets
            .iter()
            .map(|s| {
                s.slots
                    .iter()
                    .enumerate()
                    .filter(|(c, sl)| sl.frame.is_some() && f(*c))
                    .count() as u64
            })
            .sum()
    };
    let valid = written.poses.iter().filter(|p| p.valid).count();
    let n = written.sets.len();
    let ch = |enc: &str, schema: Option<(&str, &str)>, count: u64| {
        json!({
            "message_encoding": enc,
            "schema_name": schema.map(|s| s.0),
            "schema_encoding": schema.map(|s| s.1),
            "count": count,
        })
    };
    let mut channels = serde_json::Map::new();
    channels.insert(
        "/kestrel/frame_set".into(),
        ch("json", Some(("kestrel.FrameSet", "jsonschema")), n as u64),
    );
    channels.insert(
        "/kestrel/detections".into(),
        ch(
            "json",
            Some(("kestrel.Detections", "jsonschema")),
            written.detections.len() as u64,
        ),
    );
    channels.insert(
        "/kestrel/pose".into(),
        ch("json", Some(("kestrel.Pose", "jsonschema")), n as u64),
    );
    channels.insert(
        "/pose".into(),
        ch(
            "json",
            Some(("foxglove.PoseInFrame", "jsonschema")),
            valid as u64,
        ),
    );
    channels.insert(
        "/tf".into(),
        ch(
            "json",
            Some(("foxglove.FrameTransform", "jsonschema")),
            valid as u64,
        ),
    );
    channels.insert(
        "/imu".into(),
        ch(
            "json",
            Some(("kestrel.Imu", "jsonschema")),
            written.imu.len() as u64,
        ),
    );
    channels.insert("/telemetry".into(), ch("json", None, n as u64));

    let mut images = serde_json::Map::new();
    for (c, name) in support::NAMES.iter().enumerate() {
        // The first set every camera has a frame in is set 0.
        let slot = &written.sets[0].slots[c];
        let frame = slot.frame.as_ref().unwrap();
        let data_file = dir.join(format!("{name}.bin"));
        let (topic, schema, entry) = match &slot.raw {
            RawEncoding::None => {
                std::fs::write(&data_file, &frame.data).unwrap();
                let (encoding, bpp) = match frame.format {
                    PixelFormat::Rgb8 => ("rgb8", 3),
                    PixelFormat::Gray8 => ("mono8", 1),
                    PixelFormat::Yuyv => ("yuyv", 2),
                };
                (
                    format!("/camera/{name}/image"),
                    "foxglove.RawImage",
                    json!({"width": frame.width, "height": frame.height, "encoding": encoding,
                           "step": frame.width * bpp}),
                )
            }
            RawEncoding::Mjpeg(bytes) | RawEncoding::Png(bytes) => {
                std::fs::write(&data_file, bytes).unwrap();
                let format = if matches!(slot.raw, RawEncoding::Mjpeg(_)) {
                    "jpeg"
                } else {
                    "png"
                };
                (
                    format!("/camera/{name}/compressed"),
                    "foxglove.CompressedImage",
                    json!({"format": format}),
                )
            }
        };
        let mut entry = entry.as_object().unwrap().clone();
        entry.insert("t_ns".into(), json!(frame.t_ns));
        entry.insert("frame_id".into(), json!(name));
        entry.insert("data_file".into(), json!(data_file));
        images.insert(topic.clone(), Value::Object(entry));
        channels.insert(
            topic,
            ch("protobuf", Some((schema, "protobuf")), count(&|k| k == c)),
        );
        let annotated = written
            .detections
            .iter()
            .filter(|d| d.camera == c && d.error.is_none())
            .count();
        channels.insert(
            format!("/camera/{name}/annotations"),
            ch(
                "json",
                Some(("foxglove.ImageAnnotations", "jsonschema")),
                annotated as u64,
            ),
        );
    }
    let mut circles: Vec<usize> = written
        .detections
        .iter()
        .filter(|d| d.error.is_none())
        .map(|d| d.blobs.len())
        .collect();
    circles.sort();
    let expected = json!({
        "channels": channels,
        "images": images,
        "metadata": {
            "format": kestrel_record::FORMAT_VERSION,
            "cameras": serde_json::to_string(&support::NAMES).unwrap(),
            "body_frame_id": "body",
            "rig.toml": support::RIG_TOML,
            "body.toml": support::BODY_TOML,
        },
        "poses": written.poses,
        "annotation_circles": circles,
    });
    let expected_path = dir.join("expected.json");
    std::fs::write(
        &expected_path,
        serde_json::to_vec_pretty(&expected).unwrap(),
    )
    .unwrap();

    let require = std::env::var("KESTREL_REQUIRE_MCAP_PY").as_deref() == Ok("1");
    let python = std::env::var("KESTREL_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/check_mcap.py");
    let skip = |why: String| {
        assert!(!require, "KESTREL_REQUIRE_MCAP_PY=1 but {why}");
        // Straight to the stderr stream, past the test harness's output capture, so the
        // skip shows in a plain `cargo test` run.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the_mcap_python_package_reads_the_recording: {why} (pip install mcap; set KESTREL_REQUIRE_MCAP_PY=1 to make this a failure)"
        );
    };
    let out = match Command::new(&python)
        .arg(script)
        .arg(&path)
        .arg(&expected_path)
        .output()
    {
        Ok(out) => out,
        Err(e) => return skip(format!("cannot run {python}: {e}")),
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(3) {
        return skip(format!("{python} has no `mcap` module"));
    }
    assert!(
        out.status.success(),
        "check_mcap.py failed:\n{stdout}\n{stderr}"
    );
    eprintln!("{stdout}");
}
