#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `kestrel detect` on one image: the JSON document's exact shape, a marker absent from
//! the image is absent from `markers`, the human table goes to stderr, JPEG input works.
//! (Bad images for both one-image commands: `colours_cli.rs`.)

use std::path::PathBuf;
use std::process::Command;

const BODY: &str = "name = \"t\"\n\n[[marker]]\nname = \"red\"\nposition = [0.1, 0.0, 0.0]\ndiameter = 0.04\nyuv_min = [40, 0, 170]\nyuv_max = [255, 120, 255]\n\n[[marker]]\nname = \"green\"\nposition = [0.0, 0.1, 0.0]\ndiameter = 0.04\nyuv_min = [40, 0, 0]\nyuv_max = [255, 110, 100]\n\n[[marker]]\nname = \"blue\"\nposition = [-0.1, 0.0, 0.0]\ndiameter = 0.04\nyuv_min = [20, 170, 0]\nyuv_max = [255, 255, 150]\n";

fn setup(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kestrel-detect-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("body.toml"), BODY).unwrap();
    // A red ball at (40.0, 30.0) r 10 on a dark 120×90 image; no green or blue ball.
    let img = image::RgbImage::from_fn(120, 90, |x, y| {
        let dd = (x as f64 - 40.0).hypot(y as f64 - 30.0);
        let a = (10.5 - dd).clamp(0.0, 1.0);
        let c = [
            250.0 * a + 20.0 * (1.0 - a),
            40.0 * a + 20.0 * (1.0 - a),
            40.0 * a + 20.0 * (1.0 - a),
        ];
        image::Rgb(c.map(|v: f64| v.round() as u8))
    });
    img.save(d.join("ball.png")).unwrap();
    img.save(d.join("ball.jpg")).unwrap();
    d
}

#[test]
fn json_has_exactly_the_documented_shape() {
    let d = setup("json");
    for file in ["ball.png", "ball.jpg"] {
        let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
            .args(["detect", "--body"])
            .arg(d.join("body.toml"))
            .arg("--image")
            .arg(d.join(file))
            .arg("--json")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let keys: Vec<&String> = doc.as_object().unwrap().keys().collect();
        assert_eq!(keys, ["height", "markers", "rejected", "width"]);
        assert_eq!(
            (doc["width"].as_u64(), doc["height"].as_u64()),
            (Some(120), Some(90))
        );
        let ms = doc["markers"].as_array().unwrap();
        assert_eq!(ms.len(), 1, "{doc}");
        let m = ms[0].as_object().unwrap();
        let mk: Vec<&String> = m.keys().collect();
        assert_eq!(mk, ["center_px", "name", "radius_px", "recovered"]);
        assert_eq!(m["name"], "red");
        let c = m["center_px"].as_array().unwrap();
        // JPEG blurs the edge a little; ½ px is a generous bound for a whole disc.
        assert!(
            (c[0].as_f64().unwrap() - 40.0).hypot(c[1].as_f64().unwrap() - 30.0) < 0.5,
            "{file}: {doc}"
        );
        for r in doc["rejected"].as_array().unwrap() {
            let rk: Vec<&String> = r.as_object().unwrap().keys().collect();
            assert_eq!(rk, ["center_px", "name", "reason"]);
        }
    }
}

#[test]
fn without_json_a_table_goes_to_stderr_and_stdout_stays_empty() {
    let d = setup("table");
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["detect", "--body"])
        .arg(d.join("body.toml"))
        .arg("--image")
        .arg(d.join("ball.png"))
        .arg("--overlay")
        .arg(d.join("ov.png"))
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(o.stdout.is_empty());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1 of 3 markers found"), "{err}");
    assert!(err.contains("green") && err.contains("not found"), "{err}");
    let ov = image::open(d.join("ov.png")).unwrap();
    assert_eq!((ov.width(), ov.height()), (120, 90));
}

/// Regression: a 48×48 crop of Kestrel's own webcam-preset render (frame 76 of the
/// webcam accuracy table, camera 0, `configs/quad.toml`), with the yellow marker ("left")
/// 63 % visible behind the vehicle at (23.55, 23.68) and r 2.97 px. Its blob is round only
/// within the small-blob slack (0.75) and its soft centroid strays from its centre of
/// gravity; the detector used to report that centre of gravity, 1.74 px off (the table's
/// worst pose then). Given the crop, when detected in full, then "left" is either not
/// reported or within ½ px of the truth.
#[test]
fn a_barely_round_blob_whose_centres_disagree_is_not_reported_off() {
    let img =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/webcam_partial_yellow.png");
    let body = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/quad.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["detect", "--body"])
        .arg(&body)
        .arg("--image")
        .arg(&img)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for m in doc["markers"].as_array().unwrap() {
        if m["name"] == "left" {
            let c = m["center_px"].as_array().unwrap();
            let e = (c[0].as_f64().unwrap() - 23.55).hypot(c[1].as_f64().unwrap() - 23.68);
            assert!(e <= 0.5, "left reported {e:.2} px off: {doc}");
        }
    }
}
