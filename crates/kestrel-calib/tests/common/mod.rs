//! Shared helpers of the real-data tests: locating `shared/data/opencv-stereo`, loading
//! images, and the parity checks against an OpenCV reference JSON.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use kestrel_calib::{BoardSize, DetectParams, GrayImage, find_chessboard};
use nalgebra::{Point2, Point3};
use std::path::PathBuf;

/// The sample pairs (upstream has no pair 10).
pub const PAIRS: [&str; 13] = [
    "01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14",
];

/// `<workspace>/../shared/data/opencv-stereo`, or `None` with a visible notice when it is
/// absent (a fresh clone without `../shared`) — unless `KESTREL_REQUIRE_SHARED=1` (CI),
/// where its absence fails the test.
pub fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/opencv-stereo");
    if d.join("left01.jpg").is_file() {
        return Some(d);
    }
    assert!(
        std::env::var("KESTREL_REQUIRE_SHARED").as_deref() != Ok("1"),
        "KESTREL_REQUIRE_SHARED=1 but {} is missing (OpenCV's stereo samples beside the repository)",
        d.display()
    );
    // Straight to the stderr handle: the test harness captures `eprintln!` of passing tests.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: {} is missing (set KESTREL_REQUIRE_SHARED=1 to fail)",
        d.display()
    );
    None
}

/// Loads an image as grey.
pub fn load_gray(path: &std::path::Path) -> GrayImage {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_luma8();
    GrayImage::from_gray8(img.width() as usize, img.height() as usize, img.as_raw()).unwrap()
}

/// The 9×6 board of the samples.
pub fn board() -> BoardSize {
    BoardSize { cols: 9, rows: 6 }
}

/// One image's detection: its file name and the corners or the reason.
pub type Detection = (String, Result<Vec<Point2<f64>>, String>);

/// Detected corners of every image, keyed `left01.jpg` etc., in PAIRS order.
pub fn detect_all(dir: &std::path::Path) -> Vec<Detection> {
    let mut out = Vec::new();
    for p in PAIRS {
        for cam in ["left", "right"] {
            let name = format!("{cam}{p}.jpg");
            let img = load_gray(&dir.join(&name));
            let r =
                find_chessboard(&img, board(), &DetectParams::default()).map_err(|e| e.to_string());
            out.push((name, r));
        }
    }
    out
}

/// Board points in squares.
pub fn object_points() -> Vec<Point3<f64>> {
    board().object_points(1.0)
}

/// Reads a JSON file.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap()
}

/// The parity checks of issue 5 against an OpenCV reference document (see
/// `tests/opencv/reference.py`); `what` names the reference in messages.
///
/// Tolerances are the figures: corners within 0.05 px (OpenCV's own cornerSubPix
/// stops at steps below 0.01 px, and two JPEG decoders may differ by one grey level, so
/// the same maths lands within a few thousandths); RMS at most 0.02 px above OpenCV's;
/// fx, fy, cx, cy within 1 px; the stereo baseline direction within 0.5°.
pub fn check_parity(dir: &std::path::Path, reference: &serde_json::Value, what: &str) {
    use kestrel_calib::{LmParams, calibrate_camera, calibrate_rig};
    let detections = detect_all(dir);
    let mut per_cam: std::collections::BTreeMap<&str, Vec<Vec<Point2<f64>>>> = Default::default();
    let mut max_corner_err: f64 = 0.0;
    for (name, r) in &detections {
        let corners = r
            .as_ref()
            .unwrap_or_else(|e| panic!("{name}: board not found by kestrel-calib: {e}"));
        let cv = &reference["images"][name];
        assert!(
            cv["found"].as_bool().unwrap(),
            "{what}: OpenCV did not find {name}"
        );
        let cvc: Vec<Point2<f64>> = cv["corners"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| Point2::new(f(&p[0]), f(&p[1])))
            .collect();
        assert_eq!(cvc.len(), corners.len(), "{name}: corner count");
        // Ordering may differ from OpenCV's by a board symmetry: match each corner to its
        // nearest OpenCV corner and require the matching to be one-to-one.
        let mut used = vec![false; cvc.len()];
        for p in corners {
            let (j, d) = cvc
                .iter()
                .enumerate()
                .map(|(j, q)| (j, (q - p).norm()))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(!used[j], "{name}: two corners matched OpenCV corner {j}");
            used[j] = true;
            max_corner_err = max_corner_err.max(d);
            assert!(
                d <= 0.05,
                "{name}: corner {p} is {d:.4} px from OpenCV's {}",
                cvc[j]
            );
        }
        let cam = if name.starts_with("left") {
            "left"
        } else {
            "right"
        };
        per_cam.entry(cam).or_default().push(corners.clone());
    }
    eprintln!("{what}: max corner distance to OpenCV {max_corner_err:.4} px");
    let obj = object_points();
    let mut intr = Vec::new();
    for cam in ["left", "right"] {
        let c = calibrate_camera(&obj, &per_cam[cam], 640, 480, &LmParams::default()).unwrap();
        let r = &reference["cameras"][cam];
        let i = &c.intrinsics;
        eprintln!(
            "{what} {cam}: rms {:.4} (OpenCV {:.4}) fx {:.3} ({:.3}) fy {:.3} ({:.3}) cx {:.3} ({:.3}) cy {:.3} ({:.3}) std {:?}",
            c.rms_px,
            f(&r["rms_px"]),
            i.fx,
            f(&r["fx"]),
            i.fy,
            f(&r["fy"]),
            i.cx,
            f(&r["cx"]),
            i.cy,
            f(&r["cy"]),
            c.intrinsics_std
        );
        assert!(
            c.rms_px <= f(&r["rms_px"]) + 0.02,
            "{cam}: RMS {} vs OpenCV {}",
            c.rms_px,
            f(&r["rms_px"])
        );
        for (k, v) in [("fx", i.fx), ("fy", i.fy), ("cx", i.cx), ("cy", i.cy)] {
            assert!(
                (v - f(&r[k])).abs() <= 1.0,
                "{cam}: {k} {v} vs OpenCV {}",
                f(&r[k])
            );
        }
        intr.push(c.intrinsics);
    }
    let obs: Vec<Vec<Option<Vec<Point2<f64>>>>> = (0..PAIRS.len())
        .map(|v| {
            vec![
                Some(per_cam["left"][v].clone()),
                Some(per_cam["right"][v].clone()),
            ]
        })
        .collect();
    let rig = calibrate_rig(&obj, &intr, &obs, false, &LmParams::default()).unwrap();
    let t = rig.cam_from_ref[1].translation.vector;
    let tr = &reference["stereo"]["translation"];
    let tcv = nalgebra::Vector3::new(f(&tr[0]), f(&tr[1]), f(&tr[2]));
    let ang_deg = t.angle(&tcv).to_degrees();
    eprintln!(
        "{what} stereo: rms {:.4} (OpenCV {:.4}) T {:?} (OpenCV {:?}) angle {ang_deg:.4}°",
        rig.rms_px,
        f(&reference["stereo"]["rms_px"]),
        t.as_slice(),
        tcv.as_slice()
    );
    assert!(
        ang_deg <= 0.5,
        "stereo T direction {ang_deg}° from OpenCV's"
    );
}
