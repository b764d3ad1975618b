#![allow(clippy::unwrap_used, clippy::expect_used)]
use super::*;
use kestrel_types::{Frame, PixelFormat, Rig};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kestrel-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn rig() -> Rig {
    kestrel_config::parse_rig(
        r#"
[[camera]]
name = "a"
width = 4
height = 2
fx = 1.0
fy = 1.0
cx = 1.5
cy = 0.5
distortion = [0.0, 0.0, 0.0, 0.0, 0.0]
rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, 0.0]
"#,
        "rig.toml",
    )
    .unwrap()
}

fn frame(format: PixelFormat, data: Vec<u8>) -> Frame {
    Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width: 4,
        height: 2,
        format,
        data,
    }
}

#[test]
fn png_round_trips_rgb_and_gray() {
    let d = tmp("png");
    let rgb: Vec<u8> = (0..24).map(|i| (i * 10) as u8).collect();
    write_png(
        &d.join("a/000000.png"),
        &frame(PixelFormat::Rgb8, rgb.clone()),
    )
    .unwrap();
    let back = load_png(&d.join("a/000000.png")).unwrap();
    assert_eq!(
        (back.format, back.width, back.height),
        (PixelFormat::Rgb8, 4, 2)
    );
    assert_eq!(back.data, rgb);
    let grey: Vec<u8> = (0..8).collect();
    write_png(&d.join("g.png"), &frame(PixelFormat::Gray8, grey.clone())).unwrap();
    let back = load_png(&d.join("g.png")).unwrap();
    assert_eq!((back.format, back.data), (PixelFormat::Gray8, grey));
}

#[test]
fn yuyv_is_written_as_bt601_rgb() {
    let d = tmp("yuyv");
    // Two pixel pairs per row: (Y0 U Y1 V).
    let yuyv = vec![
        76, 85, 150, 255, 29, 255, 226, 107, //
        128, 128, 128, 128, 0, 128, 255, 128,
    ];
    write_png(&d.join("y.png"), &frame(PixelFormat::Yuyv, yuyv.clone())).unwrap();
    let back = load_png(&d.join("y.png")).unwrap();
    for (k, q) in yuyv.chunks_exact(4).enumerate() {
        let p0 = kestrel_types::rgb_from_yuv(q[0], q[1], q[3]);
        let p1 = kestrel_types::rgb_from_yuv(q[2], q[1], q[3]);
        assert_eq!(&back.data[6 * k..6 * k + 3], &p0);
        assert_eq!(&back.data[6 * k + 3..6 * k + 6], &p1);
    }
}

#[test]
fn timestamps_csv_is_read_and_checked() {
    let d = tmp("ts");
    for i in 0..3 {
        write_png(
            &d.join(format!("a/{i:06}.png")),
            &frame(PixelFormat::Rgb8, vec![0; 24]),
        )
        .unwrap();
    }
    std::fs::write(
        d.join("timestamps.csv"),
        "frame,t_s\n0,0.5\n1,0.55\n2,0.625\n",
    )
    .unwrap();
    let f = FrameFolder::open(&d, &rig(), 30.0).unwrap();
    assert!(f.from_timestamps_csv);
    assert_eq!(f.t_ns, vec![500_000_000, 550_000_000, 625_000_000]);
    // A missing frame time, a bad number, a wrong header: each names the file and line.
    for (text, needle) in [
        ("frame,t_s\n0,0.5\n2,0.6\n", "no time for frame 1"),
        (
            "frame,t_s\n0,0.5\n1,abc\n2,1\n",
            "line 3: t_s `abc` is not a number",
        ),
        ("t,frame\n", "expected the header `frame,t_s`"),
        ("frame,t_s\n0,0.5\n1,0.6\n7,0.7\n", "frame 7 does not exist"),
        // Issue 13: out-of-order and repeated rows were accepted.
        (
            "frame,t_s\n0,0.5\n1,0.7\n2,0.6\n",
            "line 4: frame 2 is at 0.600000000 s, not after frame 1",
        ),
        ("frame,t_s\n0,0.5\n1,0.5\n2,0.6\n", "not after frame 0"),
        (
            "frame,t_s\n0,0.5\n1,0.6\n1,0.6\n2,0.7\n",
            "line 4: frame 1 is listed twice",
        ),
    ] {
        std::fs::write(d.join("timestamps.csv"), text).unwrap();
        let e = FrameFolder::open(&d, &rig(), 30.0).unwrap_err().to_string();
        assert!(e.contains("timestamps.csv") && e.contains(needle), "{e}");
    }
    // Without the csv: index / fps.
    std::fs::remove_file(d.join("timestamps.csv")).unwrap();
    let f = FrameFolder::open(&d, &rig(), 20.0).unwrap();
    assert_eq!(f.t_ns, vec![0, 50_000_000, 100_000_000]);
    assert!(FrameFolder::open(&d, &rig(), 0.0).is_err());
}

#[test]
fn gaps_in_frame_numbers_are_reported() {
    let d = tmp("gap");
    for i in [0, 1, 3] {
        write_png(
            &d.join(format!("a/{i:06}.png")),
            &frame(PixelFormat::Rgb8, vec![0; 24]),
        )
        .unwrap();
    }
    let e = FrameFolder::open(&d, &rig(), 30.0).unwrap_err().to_string();
    assert!(
        e.contains("000002.png") && e.contains("missing frame"),
        "{e}"
    );
}

#[test]
fn pose_lists_reject_bad_rotations() {
    let d = tmp("poses");
    let p = d.join("poses.json");
    std::fs::write(
        &p,
        r#"[{"position_m": [0, 0, 1], "rotation": [[1,0,0],[0,1,0],[0,0,1]]}]"#,
    )
    .unwrap();
    assert_eq!(read_pose_list(&p).unwrap().len(), 1);
    std::fs::write(
        &p,
        r#"[{"position_m": [0, 0, 1], "rotation": [[2,0,0],[0,1,0],[0,0,1]]}]"#,
    )
    .unwrap();
    let e = read_pose_list(&p).unwrap_err().to_string();
    assert!(e.contains("entry 0: rotation"), "{e}");
    std::fs::write(&p, r#"[{"position": [0, 0, 1]}]"#).unwrap();
    let e = read_pose_list(&p).unwrap_err().to_string();
    assert!(e.contains("expected a JSON list"), "{e}");
}

#[test]
fn pose_lines_round_trip() {
    let line = PoseLine {
        frame: 3,
        t_ns: 100_000_000,
        t_s: 0.1,
        valid: false,
        frame_of_reference: "camera".into(),
        position_m: None,
        rotation: None,
        yaw_pitch_roll_deg: None,
        markers_used: vec![],
        markers: Default::default(),
        residual_m: None,
        reason: Some("only 2 marker(s)".into()),
    };
    let text = to_line(&line);
    assert!(
        !text.contains("position_m"),
        "absent fields are omitted: {text}"
    );
    let back: PoseLine = serde_json::from_str(&text).unwrap();
    assert_eq!(back, line);
}

#[test]
fn atomic_write_leaves_no_temp_file() {
    let d = tmp("atomic");
    write_atomic(&d.join("x.txt"), b"hello").unwrap();
    assert_eq!(std::fs::read(d.join("x.txt")).unwrap(), b"hello");
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    // A target that cannot be written (here: a folder in its place) is named in the
    // error, not the temporary file (issue 13), and no temporary file is left behind.
    std::fs::create_dir_all(d.join("rig.toml")).unwrap();
    let e = write_atomic(&d.join("rig.toml"), b"x")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rig.toml") && !e.contains(".rig.toml.tmp"),
        "{e}"
    );
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
}

#[test]
fn empty_camera_folders_and_wrong_sizes_are_errors_up_front() {
    // Given a camera folder with no frames, when the folder is opened, then it is an
    // error naming that folder (it gave an empty output before).
    let d = tmp("empty");
    std::fs::create_dir_all(d.join("a")).unwrap();
    let e = FrameFolder::open(&d, &rig(), 30.0).unwrap_err().to_string();
    assert!(e.contains("no frames") && e.contains('a'), "{e}");
    // Given frames of another size than the rig's camera, when opened, then the error
    // names the first frame and both sizes (it was a per-frame reason before).
    let d = tmp("size");
    let big = Frame {
        width: 6,
        height: 2,
        ..frame(PixelFormat::Rgb8, vec![0; 36])
    };
    write_png(&d.join("a/000000.png"), &big).unwrap();
    let e = FrameFolder::open(&d, &rig(), 30.0).unwrap_err().to_string();
    assert!(
        e.contains("000000.png") && e.contains("6x2") && e.contains("4x2"),
        "{e}"
    );
}
