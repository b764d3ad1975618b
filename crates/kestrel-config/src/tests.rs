#![allow(clippy::unwrap_used, clippy::expect_used)]
use super::*;

const RIG: &str = r#"
[[camera]]
name = "left"
width = 640
height = 480
fx = 554.26
fy = 554.26
cx = 319.5
cy = 239.5
distortion = [0.0, 0.0, 0.0, 0.0, 0.0]
rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
translation = [0.0, 0.0, 0.0]

[[camera]]
name = "right"
width = 640
height = 480
fx = 554.26
fy = 554.26
cx = 319.5
cy = 239.5
distortion = [0.01, -0.02, 0.0, 0.0, 0.0]
rotation = [[0.866025404, 0.0, 0.5], [0.0, 1.0, 0.0], [-0.5, 0.0, 0.866025404]]
translation = [-1.4, 0.0, 0.0]
device = "/dev/video1"
"#;

const BODY: &str = r#"
name = "quad"
[[marker]]
name = "front"
position = [0.17, 0.0, 0.0]
diameter = 0.04
yuv_min = [60, 60, 170]
yuv_max = [255, 140, 255]
[[marker]]
name = "right"
position = [0.0, 0.17, 0.0]
diameter = 0.04
yuv_min = [60, 0, 0]
yuv_max = [255, 110, 110]
rgb = [40, 255, 40]
[[marker]]
name = "back"
position = [-0.17, 0.0, 0.0]
diameter = 0.04
yuv_min = [40, 170, 40]
yuv_max = [255, 255, 140]
"#;

fn err_text(r: Result<impl std::fmt::Debug, ConfigError>) -> String {
    r.expect_err("should fail").to_string()
}

#[test]
fn good_rig_parses() {
    let rig = parse_rig(RIG, "rig.toml").unwrap();
    assert_eq!(rig.cameras.len(), 2);
    assert_eq!(rig.cameras[1].name, "right");
    assert_eq!(rig.cameras[1].device.as_deref(), Some("/dev/video1"));
    assert!(rig.ref_from_world.is_none());
    // The 9-digit rotation was projected onto an exact rotation.
    let r = rig.cameras[1].cam_from_ref.rotation.to_rotation_matrix();
    assert!((r.matrix()[(0, 2)] - 0.5).abs() < 1e-8);
}

#[test]
fn rig_round_trips_through_toml() {
    let rig = parse_rig(RIG, "rig.toml").unwrap();
    let mut with_world = rig.clone();
    with_world.ref_from_world = Some(rig.cameras[1].cam_from_ref.inverse());
    let text = rig_to_toml(&with_world);
    let back = parse_rig(&text, "written.toml").unwrap();
    assert_eq!(back.cameras.len(), 2);
    // Floats are written in shortest round-trip form, so only the matrix → quaternion →
    // matrix conversions on parsing add error: a few ulp (≈1e-16) per element. 1e-12 leaves
    // margin for that and still catches any truncated printing (≥ 1e-10 at 10 digits).
    for (a, b) in back.cameras.iter().zip(&with_world.cameras) {
        assert_eq!(a.intrinsics, b.intrinsics);
        assert!(
            (a.cam_from_ref.to_homogeneous() - b.cam_from_ref.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
    }
    let w0 = with_world.ref_from_world.unwrap().to_homogeneous();
    let w1 = back.ref_from_world.unwrap().to_homogeneous();
    assert!((w0 - w1).abs().max() < 1e-12);
}

#[test]
fn missing_key_names_the_key_and_file() {
    let text = RIG.replacen("fy = 554.26\n", "", 1);
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(e.starts_with("rig.toml:"), "{e}");
    assert!(e.contains("missing field `fy`"), "{e}");
}

#[test]
fn nan_is_rejected() {
    let text = RIG.replacen("cx = 319.5", "cx = nan", 1);
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(e.contains("camera[0] (\"left\").cx"), "{e}");
    assert!(e.contains("finite"), "{e}");
}

#[test]
fn non_positive_focal_length_is_rejected() {
    let text = RIG.replacen("fx = 554.26", "fx = 0.0", 1);
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(
        e.contains("camera[0] (\"left\").fx: expected a positive focal length"),
        "{e}"
    );
}

#[test]
fn non_orthonormal_rotation_is_rejected_with_tolerance() {
    let text = RIG.replacen(
        "[[1.0, 0.0, 0.0], [0.0, 1.0",
        "[[1.01, 0.0, 0.0], [0.0, 1.0",
        1,
    );
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(e.contains("camera[0] (\"left\").rotation"), "{e}");
    assert!(e.contains("1e-5"), "{e}");
    // A reflection (det −1) is orthonormal but not a rotation.
    let text = RIG.replacen(
        "[[1.0, 0.0, 0.0], [0.0, 1.0",
        "[[-1.0, 0.0, 0.0], [0.0, 1.0",
        1,
    );
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(e.contains("det = -1"), "{e}");
    // Rounding to 6 digits is accepted.
    let text = RIG.replace("0.866025404", "0.866025");
    parse_rig(&text, "rig.toml").unwrap();
}

#[test]
fn duplicate_camera_names_are_rejected() {
    let text = RIG.replace("name = \"right\"", "name = \"left\"");
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(
        e.contains("camera[1] (\"left\").name: expected a name unique"),
        "{e}"
    );
}

#[test]
fn unknown_key_is_rejected() {
    let text = RIG.replacen("cy = 239.5", "cy = 239.5\ndistorsion = 1", 1);
    let e = err_text(parse_rig(&text, "rig.toml"));
    assert!(e.contains("unknown field `distorsion`"), "{e}");
}

#[test]
fn good_body_parses_with_default_rgb() {
    let body = parse_body(BODY, "body.toml").unwrap();
    assert_eq!(body.markers.len(), 3);
    assert_eq!(body.markers[1].rgb, [40, 255, 40]);
    // Default rgb: the centre of the YUV box, which must classify as the marker itself.
    let m = &body.markers[0];
    let [y, u, v] = kestrel_types::yuv_from_rgb(m.rgb[0], m.rgb[1], m.rgb[2]);
    assert!(m.yuv.contains(y, u, v), "{:?} -> {:?}", m.rgb, [y, u, v]);
    let back = parse_body(&body_to_toml(&body), "b.toml").unwrap();
    assert_eq!(back, body);
}

#[test]
fn fewer_than_three_markers_is_rejected() {
    let idx = BODY.rfind("[[marker]]").unwrap();
    let e = err_text(parse_body(&BODY[..idx], "body.toml"));
    assert!(e.contains("body.toml: marker: expected at least 3"), "{e}");
    assert!(e.contains("got 2"), "{e}");
}

#[test]
fn duplicate_marker_names_are_rejected() {
    let text = BODY.replace("name = \"back\"", "name = \"front\"");
    let e = err_text(parse_body(&text, "body.toml"));
    assert!(e.contains("marker[2] (\"front\").name"), "{e}");
}

#[test]
fn yuv_min_above_max_is_rejected() {
    let text = BODY.replacen("yuv_min = [60, 60, 170]", "yuv_min = [60, 150, 170]", 1);
    let e = err_text(parse_body(&text, "body.toml"));
    assert!(e.contains("marker[0] (\"front\").yuv_min[1]"), "{e}");
    assert!(e.contains("150 > yuv_max[1] = 140"), "{e}");
}

#[test]
fn non_positive_diameter_and_coincident_markers_are_rejected() {
    let text = BODY.replacen("diameter = 0.04", "diameter = -0.04", 1);
    let e = err_text(parse_body(&text, "body.toml"));
    assert!(e.contains("diameter: expected a positive diameter"), "{e}");
    let text = BODY.replacen(
        "position = [-0.17, 0.0, 0.0]",
        "position = [0.17, 0.0, 0.001]",
        1,
    );
    let e = err_text(parse_body(&text, "body.toml"));
    assert!(e.contains("apart from marker \"front\""), "{e}");
}

#[test]
fn collinear_markers_are_rejected() {
    // Given three markers on the body's x axis, when parsed, then the error says the
    // rotation about that line is undetermined (issue 13: such a body was accepted).
    let text = BODY.replacen(
        "position = [0.0, 0.17, 0.0]",
        "position = [0.05, 0.0, 0.0]",
        1,
    );
    let e = err_text(parse_body(&text, "body.toml"));
    assert!(e.contains("one line") && e.contains("body.toml"), "{e}");
    // Off the line by a marker diameter: accepted.
    let text = BODY.replacen(
        "position = [0.0, 0.17, 0.0]",
        "position = [0.05, 0.04, 0.0]",
        1,
    );
    assert!(parse_body(&text, "body.toml").is_ok());
}

#[test]
fn absurd_image_sizes_and_focal_lengths_are_rejected() {
    // fx = 1e9 aborted the tracker allocating 62 PB; 1e12 panicked (issue 13).
    for (from, to, field) in [
        ("fx = 554.26", "fx = 1e9", "fx"),
        ("fy = 554.26", "fy = 1e12", "fy"),
        ("fx = 554.26", "fx = 10.0", "fx"),
        ("width = 640", "width = 100000", "width"),
        (
            "width = 640\nheight = 480",
            "width = 16000\nheight = 16000",
            "100 megapixels",
        ),
    ] {
        let text = RIG.replacen(from, to, 1);
        let e = err_text(parse_rig(&text, "rig.toml"));
        assert!(e.contains(field) && e.contains("rig.toml"), "{to}: {e}");
    }
}
