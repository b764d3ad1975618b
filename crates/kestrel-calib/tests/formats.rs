//! OpenCV FileStorage YAML and ROS camera_info YAML, read and written as text.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_calib::{
    CalibError, CameraYaml, parse_opencv_yaml, parse_ros_camera_info, write_opencv_yaml,
    write_ros_camera_info,
};
use kestrel_types::Intrinsics;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Largest entry difference of two poses' rotation matrices. (Not `angle_to`: its
/// arc-cosine loses half the digits near zero.)
fn rot_diff(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.rotation.to_rotation_matrix().into_inner() - b.rotation.to_rotation_matrix().into_inner())
        .amax()
}

fn sample() -> CameraYaml {
    CameraYaml {
        name: Some("left".into()),
        intrinsics: Intrinsics {
            width: 640,
            height: 480,
            fx: 536.0653752298203,
            fy: 536.0081551977245,
            cx: 342.370397580671,
            cy: 235.53241333345724,
            distortion: [
                -0.26511712265884924,
                -0.046614764184649486,
                0.0018318965814489018,
                -0.00031472901642098716,
                0.252179827546994,
            ],
        },
        cam_from_ref: Some(Isometry3::from_parts(
            Translation3::new(
                -3.3442122556477374,
                0.041700079432848924,
                0.05280684622596647,
            ),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.01, -0.02, 0.003)),
        )),
    }
}

/// A file written by OpenCV 5.1's `cv2.FileStorage` (tests/golden/opencv_filestorage.yaml,
/// generated from `sample()`'s numbers with R = Rodrigues([0.01, −0.02, 0.003])).
#[test]
fn reads_a_file_written_by_opencv() {
    let text = include_str!("golden/opencv_filestorage.yaml");
    let c = parse_opencv_yaml(text).unwrap();
    let s = sample();
    assert_eq!(
        c.intrinsics, s.intrinsics,
        "OpenCV writes 17 significant digits: exact"
    );
    let (a, b) = (c.cam_from_ref.unwrap(), s.cam_from_ref.unwrap());
    // R was written as a matrix with 17 digits; Rodrigues (OpenCV) and from_scaled_axis
    // (nalgebra) of the same vector agree to a few ulps.
    assert!(rot_diff(&a, &b) < 1e-13);
    assert_eq!(a.translation.vector, b.translation.vector);
}

#[test]
fn opencv_round_trip() {
    let s = sample();
    let text = write_opencv_yaml(&s);
    assert!(text.starts_with("%YAML:1.0\n---\n"));
    let back = parse_opencv_yaml(&text).unwrap();
    assert_eq!(back.intrinsics, s.intrinsics);
    let (a, b) = (back.cam_from_ref.unwrap(), s.cam_from_ref.unwrap());
    assert!(rot_diff(&a, &b) < 1e-13);
    assert_eq!(a.translation.vector, b.translation.vector);
    // Without R and T.
    let mono = CameraYaml {
        cam_from_ref: None,
        ..s
    };
    assert_eq!(
        parse_opencv_yaml(&write_opencv_yaml(&mono))
            .unwrap()
            .cam_from_ref,
        None
    );
}

#[test]
fn ros_round_trip_and_sample() {
    let s = CameraYaml {
        cam_from_ref: None,
        ..sample()
    };
    let back = parse_ros_camera_info(&write_ros_camera_info(&s)).unwrap();
    assert_eq!(back, s);
    // The layout camera_calibration_parsers writes.
    let text = "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo/left\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [430.15, 0, 306.5, 0, 430.2, 236.8, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.3, 0.09, -0.001, 0.0002, 0]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [430.15, 0, 306.5, 0, 0, 430.2, 236.8, 0, 0, 0, 1, 0]\n";
    let c = parse_ros_camera_info(text).unwrap();
    assert_eq!(c.name.as_deref(), Some("narrow_stereo/left"));
    assert_eq!((c.intrinsics.fx, c.intrinsics.cy), (430.15, 236.8));
    assert_eq!(c.intrinsics.distortion, [-0.3, 0.09, -0.001, 0.0002, 0.0]);
}

#[test]
fn bad_files_name_the_problem() {
    let e = parse_opencv_yaml("%YAML:1.0\nimage_width: 640\nimage_height: 480\n").unwrap_err();
    assert!(e.to_string().contains("camera_matrix"), "{e}");
    let text = write_opencv_yaml(&sample()).replace(
        "rows: 3\n   cols: 3\n   dt: d\n   data: [ 5",
        "rows: 2\n   cols: 3\n   dt: d\n   data: [ 5",
    );
    let e = parse_opencv_yaml(&text).unwrap_err();
    assert!(matches!(e, CalibError::Parse { line: 5, .. }), "{e}");
    let text = write_ros_camera_info(&sample()).replace("plumb_bob", "equidistant");
    let e = parse_ros_camera_info(&text).unwrap_err();
    assert!(
        e.to_string().contains("equidistant") && e.to_string().contains("line 8"),
        "{e}"
    );
    let text = write_ros_camera_info(&sample()).replace("image_width: 640", "image_width: wide");
    let e = parse_ros_camera_info(&text).unwrap_err();
    assert!(e.to_string().contains("image_width"), "{e}");
}

/// OpenCV itself reads what we write, when python3 with cv2 is present (skipped with a
/// message otherwise; `KESTREL_REQUIRE_OPENCV=1` makes it fail instead).
#[test]
fn opencv_reads_what_we_write() {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import cv2"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var("KESTREL_REQUIRE_OPENCV").as_deref() != Ok("1"),
            "KESTREL_REQUIRE_OPENCV=1 but cv2 is missing"
        );
        {
            // Straight to stderr: the harness hides `eprintln!` of passing tests.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "SKIPPED: python3 with cv2 not available");
        }
        return;
    }
    let path = std::env::temp_dir().join(format!("kestrel_fs_{}.yaml", std::process::id()));
    std::fs::write(&path, write_opencv_yaml(&sample())).unwrap();
    let script = "import cv2,sys\nfs=cv2.FileStorage(sys.argv[1],cv2.FILE_STORAGE_READ)\nk=fs.getNode('camera_matrix').mat(); d=fs.getNode('distortion_coefficients').mat(); t=fs.getNode('T').mat()\nprint(repr(float(k[0,0])),repr(float(d[0,4])),repr(float(t[0,0])),int(fs.getNode('image_width').real()))";
    let out = std::process::Command::new("python3")
        .args(["-c", script])
        .arg(&path)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&path);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let vals: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    let s = sample();
    assert_eq!(
        vals,
        vec![
            s.intrinsics.fx,
            s.intrinsics.distortion[4],
            s.cam_from_ref.unwrap().translation.vector.x,
            640.0
        ]
    );
}

mod props {
    use super::*;
    use proptest::prelude::*;

    fn camera() -> impl Strategy<Value = CameraYaml> {
        (
            (
                1u32..5000,
                1u32..5000,
                1.0f64..5000.0,
                1.0f64..5000.0,
                -1e3f64..1e4,
                -1e3f64..1e4,
            ),
            prop::array::uniform5(-1.0f64..1.0),
            prop::array::uniform3(-3.0f64..3.0),
            prop::array::uniform3(-10.0f64..10.0),
        )
            .prop_map(|((w, h, fx, fy, cx, cy), distortion, rv, t)| CameraYaml {
                name: Some("cam".into()),
                intrinsics: Intrinsics {
                    width: w,
                    height: h,
                    fx,
                    fy,
                    cx,
                    cy,
                    distortion,
                },
                cam_from_ref: Some(Isometry3::from_parts(
                    Translation3::new(t[0], t[1], t[2]),
                    UnitQuaternion::from_scaled_axis(Vector3::new(rv[0], rv[1], rv[2])),
                )),
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(5), failure_persistence: None, ..ProptestConfig::default() })]

        /// Numbers are written with 17 significant digits, so they read back exactly;
        /// the rotation goes through a matrix and back (matrix entries agree to 1e-13: the
        /// matrix→quaternion→matrix conversions cost a few ulps).
        #[test]
        fn opencv_and_ros_round_trip(c in camera()) {
            let back = parse_opencv_yaml(&write_opencv_yaml(&c)).unwrap();
            prop_assert_eq!(back.intrinsics, c.intrinsics);
            let (a, b) = (back.cam_from_ref.unwrap(), c.cam_from_ref.unwrap());
            prop_assert_eq!(a.translation.vector, b.translation.vector);
            prop_assert!(rot_diff(&a, &b) < 1e-13);
            let ros = parse_ros_camera_info(&write_ros_camera_info(&c)).unwrap();
            prop_assert_eq!(ros.intrinsics, c.intrinsics);
        }
    }
}
