//! `kestrel calibrate` end to end on OpenCV's stereo samples, and its bad-input errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;
use cli::kestrel;
use std::path::{Path, PathBuf};

/// OpenCV's stereo samples in `../shared/data/opencv-stereo`, or `None` (a visible
/// notice; a failure under `KESTREL_REQUIRE_SHARED=1`).
fn data_dir() -> Option<PathBuf> {
    let d = cli::shared_data("opencv-stereo")?;
    assert!(
        d.join("left01.jpg").is_file(),
        "{}: OpenCV's stereo samples (left01.jpg …) are missing",
        d.display()
    );
    Some(d)
}

fn tmp(name: &str) -> PathBuf {
    cli::tmp_dir("kestrel_calib_cli", name)
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn calibrates_the_opencv_samples() {
    let Some(data) = data_dir() else { return };
    let out = tmp("ok");
    let rig_path = out.join("rig.toml");
    let yaml_dir = out.join("yaml");
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--out",
        p(&rig_path),
        "--json",
        "--opencv-yaml",
        p(&yaml_dir),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("left01.jpg") && stderr.contains("rms"),
        "per-view table on stderr: {stderr}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cams = doc["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), 2);
    // OpenCV 5.1 on the same images (tests/golden/opencv_stereo.json of kestrel-calib):
    // left fx 536.07 fy 536.01 rms 0.408; right fx 542.34 fy 541.60 rms 0.458. Loose
    // bounds here (the parity test in kestrel-calib holds the tight ones).
    for (c, name, fx, rms) in [
        (&cams[0], "left", 536.07, 0.408),
        (&cams[1], "right", 542.34, 0.458),
    ] {
        for key in [
            "name",
            "views_found",
            "views_used",
            "rms_px",
            "fx",
            "fy",
            "cx",
            "cy",
            "distortion",
        ] {
            assert!(!c[key].is_null(), "{name}: missing {key}");
        }
        assert_eq!(c["name"], name);
        assert_eq!(c["views_found"], 13);
        assert_eq!(c["views_used"], 13);
        assert!(c["rms_px"].as_f64().unwrap() <= rms + 0.02);
        assert!((c["fx"].as_f64().unwrap() - fx).abs() < 2.0);
        assert_eq!(c["distortion"].as_array().unwrap().len(), 5);
    }
    let st = &doc["stereo"].as_array().unwrap()[0];
    assert_eq!(st["name"], "right");
    assert!(st["rms_px"].as_f64().unwrap() <= 0.447 + 0.02);
    // OpenCV: T = (−3.344, 0.0417, 0.0528) squares → ×0.025 m.
    let t: Vec<f64> = st["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((t[0] - (-3.344 * 0.025)).abs() < 0.001, "T {t:?}");
    assert_eq!(st["rotation"].as_array().unwrap().len(), 3);
    // rig.toml reads back as a rig with the same numbers.
    let rig = kestrel_config::parse_rig(&std::fs::read_to_string(&rig_path).unwrap(), "rig.toml")
        .unwrap();
    assert_eq!(rig.cameras.len(), 2);
    assert_eq!(
        rig.cameras[1].intrinsics.fx,
        cams[1]["fx"].as_f64().unwrap()
    );
    assert_eq!(rig.cameras[1].cam_from_ref.translation.vector.x, t[0]);
    // Known intrinsics from the OpenCV YAML files just written: the stereo solve with
    // the same (fixed) intrinsics gives the same extrinsics (the YAML numbers carry 17
    // digits; LM stops at a relative cost change of 1e-12, so 1e-9 m is loose).
    let left = format!("left={}", p(&yaml_dir.join("left.yaml")));
    let right = format!("right={}", p(&yaml_dir.join("right.yaml")));
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--json",
        "--intrinsics",
        &left,
        "--intrinsics",
        &right,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc2: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc2["cameras"][0]["fx"], cams[0]["fx"]);
    assert!(
        doc2["cameras"][0]["intrinsics_source"]
            .as_str()
            .unwrap()
            .ends_with("left.yaml")
    );
    let t2 = doc2["stereo"][0]["translation"][0].as_f64().unwrap();
    assert!((t2 - t[0]).abs() < 1e-9, "{t2} vs {}", t[0]);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let Some(data) = data_dir() else { return };
    let out = tmp("bad");
    let rig_path = out.join("rig.toml");
    // Wrong --board: the 9×6 board is never found as 8×6.
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "8x6",
        "--square-m",
        "0.025",
        "--out",
        p(&rig_path),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("never found") && e.contains("left01.jpg") && e.contains("--board"),
        "{e}"
    );
    assert!(!rig_path.exists(), "nothing may be written on failure");
    // Unparsable --board.
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "nine",
        "--square-m",
        "0.025",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("COLSxROWS"));
    // Fewer than 3 usable views, and images of different sizes, in a per-camera folder.
    let few = out.join("few");
    std::fs::create_dir_all(few.join("cam")).unwrap();
    for n in ["01", "02"] {
        std::fs::copy(
            data.join(format!("left{n}.jpg")),
            few.join(format!("cam/{n}.jpg")),
        )
        .unwrap();
    }
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&few),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--out",
        p(&rig_path),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("2 usable views, need at least 3") && e.contains("02.jpg"),
        "{e}"
    );
    let small = image::GrayImage::new(320, 240);
    small.save(few.join("cam/03.png")).unwrap();
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&few),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--out",
        p(&rig_path),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("03.png") && e.contains("320×240") && e.contains("640×480"),
        "{e}"
    );
    assert!(!rig_path.exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn origin_needs_a_readable_rig() {
    let out = tmp("origin");
    let o = kestrel(&[
        "calibrate",
        "origin",
        "--rig",
        p(&out.join("missing.toml")),
        "--body",
        "b.toml",
        "--frames",
        p(&out),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.toml"));
    let _ = std::fs::remove_dir_all(&out);
}

/// `calibrate origin` end to end: frames of the vehicle standing still, rendered by
/// `kestrel render` from the example rig and body. The stored origin must be the mean of
/// the poses `kestrel track` reports for those frames in the camera frame (to JSON
/// round-off, 1e-9), and near the rendered pose: within 5 mm and 2° (the tracker's
/// figures are medians ≤ 1 mm and ≤ 0.3°, issue 2; one still pose measured 0.59°, so
/// these bounds only catch gross errors such as a swapped axis). Then `kestrel track
/// --frame-of-reference world` reports the vehicle at the world origin.
#[test]
fn origin_stores_the_start_pose_and_track_uses_it() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (rig, body) = (
        root.join("configs/paper_rig.toml"),
        root.join("configs/quad.toml"),
    );
    let poses: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("configs/example_poses.json")).unwrap(),
    )
    .unwrap();
    let first = poses.as_array().unwrap()[0].clone();
    let still = serde_json::Value::Array(vec![first.clone(); 4]);
    let out = tmp("origin_e2e");
    let poses_path = out.join("still.json");
    std::fs::write(&poses_path, still.to_string()).unwrap();
    let frames = out.join("frames");
    let o = kestrel(&[
        "render",
        "--rig",
        p(&rig),
        "--body",
        p(&body),
        "--poses",
        p(&poses_path),
        "--out",
        p(&frames),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rig_out = out.join("rig_world.toml");
    let o = kestrel(&[
        "calibrate",
        "origin",
        "--rig",
        p(&rig),
        "--body",
        p(&body),
        "--frames",
        p(&frames),
        "--out",
        p(&rig_out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["valid_poses"], 4);
    let t: Vec<f64> = doc["ref_from_world"]["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let truth: Vec<f64> = first["position_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for k in 0..3 {
        assert!(
            (t[k] - truth[k]).abs() < 0.005,
            "origin {t:?} vs rendered {truth:?}"
        );
    }
    let stored =
        kestrel_config::parse_rig(&std::fs::read_to_string(&rig_out).unwrap(), "rig").unwrap();
    let w = stored
        .ref_from_world
        .expect("the origin is stored in the rig");
    let r_true: Vec<Vec<f64>> = first["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        })
        .collect();
    let m = nalgebra::Matrix3::from_fn(|i, j| r_true[i][j]);
    let q_true = nalgebra::UnitQuaternion::from_matrix(&m);
    let ang = w.rotation.angle_to(&q_true).to_degrees();
    assert!(ang < 2.0, "origin rotation {ang}° from the rendered one");
    // The same frames tracked in the camera frame: the origin is their mean.
    let cam_out = out.join("poses_cam.jsonl");
    let o = kestrel(&[
        "track",
        "--rig",
        p(&rig),
        "--body",
        p(&body),
        "--frames",
        p(&frames),
        "--out",
        p(&cam_out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (mut tsum, mut qsum) = (nalgebra::Vector3::zeros(), nalgebra::Vector4::zeros());
    let mut q0: Option<nalgebra::Vector4<f64>> = None;
    let mut n = 0.0;
    for l in std::fs::read_to_string(&cam_out).unwrap().lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let f = |x: &serde_json::Value| x.as_f64().unwrap();
        let pm = &v["position_m"];
        tsum += nalgebra::Vector3::new(f(&pm[0]), f(&pm[1]), f(&pm[2]));
        let r = &v["rotation"];
        let m = nalgebra::Matrix3::from_fn(|i, j| f(&r[i][j]));
        let q = nalgebra::UnitQuaternion::from_matrix(&m)
            .into_inner()
            .coords;
        let q0v = *q0.get_or_insert(q);
        qsum += if q.dot(&q0v) < 0.0 { -q } else { q };
        n += 1.0;
    }
    assert_eq!(n, 4.0);
    let q_mean = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(qsum));
    assert!((w.translation.vector - tsum / n).amax() < 1e-9);
    assert!(w.rotation.angle_to(&q_mean) < 1e-7);
    // Tracking in the world frame now starts at the origin.
    let poses_out = out.join("poses.jsonl");
    let o = kestrel(&[
        "track",
        "--rig",
        p(&rig_out),
        "--body",
        p(&body),
        "--frames",
        p(&frames),
        "--out",
        p(&poses_out),
        "--frame-of-reference",
        "world",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(&poses_out)
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(line["frame_of_reference"], "world");
    let pos: Vec<f64> = line["position_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        pos.iter().all(|v| v.abs() < 0.005),
        "world position {pos:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Copies the sample pairs into `dir`, renaming `leftNN.jpg` by `name(cam, nn)`.
fn copy_samples(data: &Path, dir: &Path, cams: &[&str], name: impl Fn(&str, &str) -> String) {
    std::fs::create_dir_all(dir).unwrap();
    for e in std::fs::read_dir(data).unwrap() {
        let f = e.unwrap().file_name().to_string_lossy().into_owned();
        for cam in cams {
            if let Some(num) = f.strip_prefix(cam).and_then(|r| r.strip_suffix(".jpg")) {
                std::fs::copy(data.join(&f), dir.join(name(cam, num))).unwrap();
            }
        }
    }
}

fn json_of(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Issue 14 item 4: a flat folder of one camera's images is one camera, named after the
/// folder (or `--camera`); the report says nothing was written without `--out` and
/// that tracking needs two cameras (issue 13 item 10), and `--report` writes the
/// coverage map and per-view residuals; `--json` has coverage and warnings.
#[test]
fn a_flat_folder_is_one_camera() {
    let Some(data) = data_dir() else { return };
    let out = tmp("flat");
    let cam_dir = out.join("webcam");
    copy_samples(&data, &cam_dir, &["left"], |_, n| format!("shot_{n}.jpg"));
    // Names without numbers count too.
    std::fs::rename(cam_dir.join("shot_01.jpg"), cam_dir.join("first.jpg")).unwrap();
    let report = out.join("report");
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&cam_dir),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--json",
        "--report",
        p(&report),
    ]);
    let doc = json_of(&o);
    let e = String::from_utf8_lossy(&o.stderr);
    let cams = doc["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), 1);
    assert_eq!(cams[0]["name"], "webcam");
    assert_eq!(cams[0]["views_used"], 13);
    // The same views as the left camera of the stereo run: OpenCV's fx 536.07.
    assert!((cams[0]["fx"].as_f64().unwrap() - 536.07).abs() < 1.0);
    let cov = cams[0]["coverage_pct"].as_f64().unwrap();
    assert!(cov > 0.0 && cov <= 100.0, "coverage {cov}");
    assert!(cams[0]["warnings"].is_array());
    assert!(cams[0]["std"]["k1"].as_f64().unwrap() > 0.0);
    assert!(doc["out"].is_null());
    assert!(e.contains("the rig was not written"), "{e}");
    assert!(
        e.contains("needs a rig of two or more cameras"),
        "one camera: {e}"
    );
    assert!(
        doc["notes"][0]
            .as_str()
            .unwrap()
            .contains("two or more cameras")
    );
    let png = image::open(report.join("webcam_coverage.png")).unwrap();
    assert_eq!(png.width(), 640);
    let csv = std::fs::read_to_string(report.join("webcam_views.csv")).unwrap();
    assert_eq!(csv.lines().count(), 14, "{csv}");
    assert!(csv.contains("first.jpg,true,"), "{csv}");
    // --camera names it; two name prefixes that share no view number are one camera's
    // files too.
    std::fs::rename(cam_dir.join("first.jpg"), cam_dir.join("dsc_99.jpg")).unwrap();
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&cam_dir),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--json",
        "--camera",
        "front",
    ]);
    let doc = json_of(&o);
    assert_eq!(doc["cameras"].as_array().unwrap().len(), 1);
    assert_eq!(doc["cameras"][0]["name"], "front");
    assert_eq!(doc["cameras"][0]["views_used"], 13);
    // --camera on a multi-camera folder is refused.
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--camera",
        "front",
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("several cameras (left, right)"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 13 item 7: a corrupt or truncated image is skipped with its reason, like a
/// view without the board, and the calibration goes on.
#[test]
fn a_corrupt_image_is_skipped_with_its_reason() {
    let Some(data) = data_dir() else { return };
    let out = tmp("corrupt");
    let dir = out.join("pairs");
    copy_samples(&data, &dir, &["left", "right"], |c, n| {
        format!("{c}{n}.jpg")
    });
    let good = std::fs::read(data.join("left01.jpg")).unwrap();
    std::fs::write(dir.join("left15.jpg"), &good[..good.len() / 3]).unwrap();
    std::fs::write(dir.join("right15.jpg"), b"not a jpeg").unwrap();
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&dir),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--json",
    ]);
    let doc = json_of(&o);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("right15.jpg") && e.contains("skipped: cannot read the image"),
        "{e}"
    );
    for c in doc["cameras"].as_array().unwrap() {
        assert_eq!(c["views_total"], 14);
        assert_eq!(c["views_used"], 13);
        let v = c["views"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["file"].as_str().unwrap().ends_with("15.jpg"))
            .unwrap();
        assert_eq!(v["found"], false);
        // The truncated file decodes in part (the decoder fills the rest), so it is a
        // view without the board; the one that is no JPEG at all cannot be read.
        if c["name"] == "right" {
            assert!(
                v["reason"]
                    .as_str()
                    .unwrap()
                    .starts_with("cannot read the image"),
                "{v}"
            );
        }
    }
    assert_eq!(doc["stereo"][0]["views_used"], 13);
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 14 item 2: a pair whose two images show the board at poses that the other
/// pairs' extrinsics do not relate (here right05 replaced by right09: another board
/// pose) is reported and left out of the extrinsics, which stay those of the 12 good
/// pairs.
#[test]
fn an_inconsistent_pair_is_rejected_and_reported() {
    let Some(data) = data_dir() else { return };
    let out = tmp("inconsistent");
    let dir = out.join("pairs");
    copy_samples(&data, &dir, &["left", "right"], |c, n| {
        format!("{c}{n}.jpg")
    });
    std::fs::copy(data.join("right09.jpg"), dir.join("right05.jpg")).unwrap();
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&dir),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--json",
    ]);
    let doc = json_of(&o);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("left05.jpg and right05.jpg disagree"),
        "the pair is named: {e}"
    );
    let rej = doc["rejected_views"].as_array().unwrap();
    assert_eq!(rej.len(), 1, "{rej:?}");
    assert_eq!(rej[0]["view"], "05");
    assert_eq!(rej[0]["camera"], "right");
    let st = &doc["stereo"][0];
    assert_eq!(st["views_used"], 12);
    // OpenCV on all 13 good pairs: T = (−3.344, 0.0417, 0.0528) squares; 12 of them
    // give the same baseline within 1 mm (the parity test's bound on the full set is
    // 0.5° in direction, ≈ 0.7 mm here).
    let tx = st["translation"][0].as_f64().unwrap();
    assert!((tx - (-3.344 * 0.025)).abs() < 0.001, "T.x {tx}");
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 13 item 7: `--out` problems name the user's path, never the temporary file of
/// the atomic write, and are found before the images are processed.
#[test]
fn out_errors_name_the_users_path() {
    let Some(data) = data_dir() else { return };
    let out = tmp("outerr");
    let missing = out.join("no/such/folder/rig.toml");
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--out",
        p(&missing),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains(p(&missing)) && !e.contains(".tmp-"), "{e}");
    assert!(!e.contains("left01.jpg"), "checked before the images: {e}");
    let o = kestrel(&[
        "calibrate",
        "--images",
        p(&data),
        "--board",
        "9x6",
        "--square-m",
        "0.025",
        "--out",
        p(&out),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("is a folder"), "{e}");
    // A folder that exists but cannot take files (procfs refuses new files, even for
    // root): the error comes from the write itself.
    if cfg!(target_os = "linux") && Path::new("/proc/self").is_dir() {
        let o = kestrel(&[
            "calibrate",
            "--images",
            p(&data),
            "--board",
            "9x6",
            "--square-m",
            "0.025",
            "--out",
            "/proc/kestrel_rig.toml",
        ]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(
            e.contains("/proc/kestrel_rig.toml: cannot write the rig") && !e.contains(".tmp-"),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
