//! Parsing and validation of `rig.toml` and `body.toml` (formats in `shared/design.md`).
//!
//! The functions take the file's text and its name (for messages); the caller reads the
//! file. Every problem is reported as a [`ConfigError`] naming the file, the field and
//! what was expected — never a panic and never a silent default.

use kestrel_types::{Body, CameraSpec, Intrinsics, MarkerSpec, Rig, YuvBox, rgb_from_yuv};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::fmt::Write as _;

/// Largest element of |RᵀR − I| (and |det R − 1|) accepted for a rotation matrix.
///
/// Calibration tools print rotations with 6–9 significant digits; rounding a proper
/// rotation to 6 digits perturbs RᵀR − I by at most ≈ 3·0.5e-6 ≈ 1.5e-6, so 1e-5 accepts
/// every honestly printed rotation and rejects anything visibly wrong (a transposed-sign
/// typo or a scaled matrix is off by ≥ 1e-2). Accepted matrices are projected onto the
/// nearest rotation so that downstream maths sees an exact rotation.
pub const ROTATION_TOLERANCE: f64 = 1e-5;

/// What can be wrong with a rig or body file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The text is not valid TOML or does not have the expected shape (missing key,
    /// wrong type, unknown key).
    #[error("{file}: {message}")]
    Syntax {
        /// File name as given by the caller.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A field has a value outside what it may be.
    #[error("{file}: {field}: expected {expected}, got {got}")]
    Invalid {
        /// File name.
        file: String,
        /// Field path, e.g. `camera[1] ("right").fx`.
        field: String,
        /// What was expected.
        expected: String,
        /// What was found.
        got: String,
    },
}

fn invalid(file: &str, field: String, expected: &str, got: impl std::fmt::Display) -> ConfigError {
    ConfigError::Invalid {
        file: file.to_string(),
        field,
        expected: expected.to_string(),
        got: got.to_string(),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRig {
    camera: Vec<RawCamera>,
    world: Option<RawWorld>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    name: String,
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    distortion: [f64; 5],
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    device: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBody {
    name: String,
    marker: Vec<RawMarker>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMarker {
    name: String,
    position: [f64; 3],
    diameter: f64,
    yuv_min: [u8; 3],
    yuv_max: [u8; 3],
    grow_min: Option<[u8; 3]>,
    grow_max: Option<[u8; 3]>,
    rgb: Option<[u8; 3]>,
}

fn finite(file: &str, field: String, x: f64) -> Result<f64, ConfigError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(invalid(file, field, "a finite number", x))
    }
}

fn finite3(file: &str, field: &str, v: [f64; 3]) -> Result<Vector3<f64>, ConfigError> {
    for (i, x) in v.iter().enumerate() {
        finite(file, format!("{field}[{i}]"), *x)?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// Validates a 3×3 matrix as a proper rotation within [`ROTATION_TOLERANCE`] and returns
/// the nearest exact rotation.
fn rotation(file: &str, field: &str, m: [[f64; 3]; 3]) -> Result<UnitQuaternion<f64>, ConfigError> {
    for (r, row) in m.iter().enumerate() {
        for (c, x) in row.iter().enumerate() {
            finite(file, format!("{field}[{r}][{c}]"), *x)?;
        }
    }
    let mat = Matrix3::from_fn(|r, c| m[r][c]);
    let err = (mat.transpose() * mat - Matrix3::identity()).abs().max();
    let det = mat.determinant();
    if err > ROTATION_TOLERANCE || (det - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(invalid(
            file,
            field.to_string(),
            &format!(
                "an orthonormal rotation matrix with det +1 (max |RᵀR − I| and |det − 1| ≤ {ROTATION_TOLERANCE:e})"
            ),
            format_args!("max |RᵀR − I| = {err:.3e}, det = {det:.6}"),
        ));
    }
    let rot = Rotation3::from_matrix_eps(&mat, 1e-12, 100, Rotation3::identity());
    Ok(UnitQuaternion::from_rotation_matrix(&rot))
}

fn isometry(rot: UnitQuaternion<f64>, t: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(t), rot)
}

/// Parses and validates a rig file's text. `file` names it in messages.
pub fn parse_rig(text: &str, file: &str) -> Result<Rig, ConfigError> {
    let raw: RawRig = toml::from_str(text).map_err(|e| ConfigError::Syntax {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    if raw.camera.is_empty() {
        return Err(invalid(
            file,
            "camera".into(),
            "at least one [[camera]] table",
            "none",
        ));
    }
    let mut cameras = Vec::with_capacity(raw.camera.len());
    for (i, c) in raw.camera.into_iter().enumerate() {
        let at = |f: &str| format!("camera[{i}] ({:?}).{f}", c.name);
        if c.name.trim().is_empty() {
            return Err(invalid(
                file,
                format!("camera[{i}].name"),
                "a non-empty name",
                "\"\"",
            ));
        }
        if cameras.iter().any(|p: &CameraSpec| p.name == c.name) {
            return Err(invalid(
                file,
                at("name"),
                "a name unique in the rig",
                "a duplicate",
            ));
        }
        if c.width == 0 {
            return Err(invalid(
                file,
                at("width"),
                "a positive width in pixels",
                c.width,
            ));
        }
        if c.height == 0 {
            return Err(invalid(
                file,
                at("height"),
                "a positive height in pixels",
                c.height,
            ));
        }
        // Images beyond this are no camera's: every buffer the tracker allocates per
        // camera is sized from width and height, so absurd values must stop here.
        const MAX_SIDE_PX: u32 = 16_384;
        const MAX_PIXELS: u64 = 100_000_000;
        for (key, v) in [("width", c.width), ("height", c.height)] {
            if v > MAX_SIDE_PX {
                return Err(invalid(
                    file,
                    at(key),
                    &format!("at most {MAX_SIDE_PX} pixels"),
                    v,
                ));
            }
        }
        if u64::from(c.width) * u64::from(c.height) > MAX_PIXELS {
            return Err(invalid(
                file,
                at("width"),
                "width × height at most 100 megapixels",
                format_args!("{} × {}", c.width, c.height),
            ));
        }
        for (key, v) in [("fx", c.fx), ("fy", c.fy)] {
            finite(file, at(key), v)?;
            if v <= 0.0 {
                return Err(invalid(
                    file,
                    at(key),
                    "a positive focal length in pixels",
                    v,
                ));
            }
        }
        // The focal length against the image: fx = width / (2 tan(hfov / 2)). Between
        // 0.05 and 1000 image widths is a field of view from about 169° down to 0.06°,
        // wider than any lens the pinhole-plus-distortion model can describe and
        // narrower than any telephoto. Outside that the value is a typo (pixels vs mm,
        // a stray exponent) and would make every size derived from it absurd.
        for (key, v, size) in [("fx", c.fx, c.width), ("fy", c.fy, c.height)] {
            let (lo, hi) = (0.05 * size as f64, 1000.0 * size as f64);
            if !(lo..=hi).contains(&v) {
                return Err(invalid(
                    file,
                    at(key),
                    &format!(
                        "a focal length in pixels between {lo} and {hi} for an image {} px {} \
                         (0.05 to 1000 times it)",
                        size,
                        if key == "fx" { "wide" } else { "high" }
                    ),
                    v,
                ));
            }
        }
        finite(file, at("cx"), c.cx)?;
        finite(file, at("cy"), c.cy)?;
        for (k, d) in c.distortion.iter().enumerate() {
            finite(file, format!("{}[{k}]", at("distortion")), *d)?;
        }
        let rot = rotation(file, &at("rotation"), c.rotation)?;
        let t = finite3(file, &at("translation"), c.translation)?;
        cameras.push(CameraSpec {
            name: c.name.clone(),
            intrinsics: Intrinsics {
                width: c.width,
                height: c.height,
                fx: c.fx,
                fy: c.fy,
                cx: c.cx,
                cy: c.cy,
                distortion: c.distortion,
            },
            cam_from_ref: isometry(rot, t),
            device: c.device,
        });
    }
    let ref_from_world = match raw.world {
        None => None,
        Some(w) => {
            let rot = rotation(file, "world.rotation", w.rotation)?;
            let t = finite3(file, "world.translation", w.translation)?;
            Some(isometry(rot, t))
        }
    };
    Ok(Rig {
        cameras,
        ref_from_world,
    })
}

/// Parses and validates a body file's text. `file` names it in messages.
pub fn parse_body(text: &str, file: &str) -> Result<Body, ConfigError> {
    let raw: RawBody = toml::from_str(text).map_err(|e| ConfigError::Syntax {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    if raw.marker.len() < 3 {
        return Err(invalid(
            file,
            "marker".into(),
            "at least 3 [[marker]] tables (a 6-DOF pose needs three)",
            raw.marker.len(),
        ));
    }
    let mut markers: Vec<MarkerSpec> = Vec::with_capacity(raw.marker.len());
    for (i, m) in raw.marker.into_iter().enumerate() {
        let at = |f: &str| format!("marker[{i}] ({:?}).{f}", m.name);
        if m.name.trim().is_empty() {
            return Err(invalid(
                file,
                format!("marker[{i}].name"),
                "a non-empty name",
                "\"\"",
            ));
        }
        if markers.iter().any(|p| p.name == m.name) {
            return Err(invalid(
                file,
                at("name"),
                "a name unique in the body",
                "a duplicate",
            ));
        }
        let position = finite3(file, &at("position"), m.position)?;
        finite(file, at("diameter"), m.diameter)?;
        if m.diameter <= 0.0 {
            return Err(invalid(
                file,
                at("diameter"),
                "a positive diameter in metres",
                m.diameter,
            ));
        }
        for (k, ch) in ["Y", "U", "V"].iter().enumerate() {
            if m.yuv_min[k] > m.yuv_max[k] {
                return Err(invalid(
                    file,
                    format!("{}[{k}] / yuv_max[{k}]", at("yuv_min")),
                    &format!("yuv_min ≤ yuv_max for {ch}"),
                    format_args!(
                        "yuv_min[{k}] = {} > yuv_max[{k}] = {}",
                        m.yuv_min[k], m.yuv_max[k]
                    ),
                ));
            }
        }
        let yuv = YuvBox {
            min: m.yuv_min,
            max: m.yuv_max,
        };
        let grow_yuv = match (m.grow_min, m.grow_max) {
            (None, None) => None,
            (Some(min), Some(max)) => {
                let grow = YuvBox { min, max };
                if !grow.contains_box(&yuv) {
                    return Err(invalid(
                        file,
                        format!("{} / grow_max", at("grow_min")),
                        "a grow box containing the seed box yuv_min..yuv_max",
                        format_args!(
                            "grow {:?}..{:?} around seed {:?}..{:?}",
                            min, max, yuv.min, yuv.max
                        ),
                    ));
                }
                Some(grow)
            }
            (Some(_), None) | (None, Some(_)) => {
                return Err(invalid(
                    file,
                    at(if m.grow_min.is_some() {
                        "grow_max"
                    } else {
                        "grow_min"
                    }),
                    "grow_min and grow_max together, or neither",
                    "only one of them",
                ));
            }
        };
        let rgb = m.rgb.unwrap_or_else(|| {
            let mid = |k: usize| ((m.yuv_min[k] as u16 + m.yuv_max[k] as u16) / 2) as u8;
            rgb_from_yuv(mid(0), mid(1), mid(2))
        });
        markers.push(MarkerSpec {
            name: m.name.clone(),
            position_in_body_m: position,
            diameter_m: m.diameter,
            yuv,
            grow_yuv,
            rgb,
        });
    }
    // Markers must not coincide: the pose would be undetermined.
    for i in 0..markers.len() {
        for j in 0..i {
            let d = (markers[i].position_in_body_m - markers[j].position_in_body_m).norm();
            if d < 0.5 * markers[i].diameter_m.max(markers[j].diameter_m) {
                return Err(invalid(
                    file,
                    format!("marker[{i}] ({:?}).position", markers[i].name),
                    &format!("a position apart from marker {:?}", markers[j].name),
                    format_args!("{:.4} m between their centres", d),
                ));
            }
        }
    }
    // Markers on one line leave the rotation about that line undetermined. The line
    // through the two markers farthest apart; the body needs a marker off it by at least
    // half a marker diameter (the same scale as the coincidence check above: a centre is
    // measured far better than that, so the roll about the line stays observable).
    if markers.len() >= 3 {
        let mut far = (0, 1, 0.0);
        for i in 0..markers.len() {
            for j in 0..i {
                let d = (markers[i].position_in_body_m - markers[j].position_in_body_m).norm();
                if d > far.2 {
                    far = (i, j, d);
                }
            }
        }
        let (a, b) = (
            markers[far.0].position_in_body_m,
            markers[far.1].position_in_body_m,
        );
        let dir = (b - a) / far.2.max(f64::MIN_POSITIVE);
        let off_line = |p: &nalgebra::Vector3<f64>| (p - a).cross(&dir).norm();
        let max_off = markers
            .iter()
            .map(|m| off_line(&m.position_in_body_m))
            .fold(0.0, f64::max);
        let diameter = markers.iter().map(|m| m.diameter_m).fold(0.0, f64::max);
        if max_off < 0.5 * diameter {
            return Err(invalid(
                file,
                "marker[*].position".to_string(),
                "markers that are not all on one line (the rotation about that line would be \
                 undetermined)",
                format_args!(
                    "every marker within {:.4} m of the line through {:?} and {:?}",
                    max_off, markers[far.0].name, markers[far.1].name
                ),
            ));
        }
    }
    Ok(Body {
        name: raw.name,
        markers,
    })
}

fn fmt_f(x: f64) -> String {
    // Shortest representation that round-trips, always with a decimal point.
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| fmt_f(*x)).collect();
    format!("[{}]", parts.join(", "))
}

fn fmt_rot(m: &Matrix3<f64>) -> String {
    let rows: Vec<String> = (0..3)
        .map(|r| fmt_vec(&[m[(r, 0)], m[(r, 1)], m[(r, 2)]]))
        .collect();
    format!("[{}]", rows.join(", "))
}

/// Writes a rig in `rig.toml` format (round-trips through [`parse_rig`]).
pub fn rig_to_toml(rig: &Rig) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Kestrel rig: camera 0 is the reference frame; rotation/translation are cam_from_ref\n# (point_in_cam = R * point_in_ref + t), metres."
    );
    for c in &rig.cameras {
        let k = &c.intrinsics;
        let r = c.cam_from_ref.rotation.to_rotation_matrix().into_inner();
        let t = c.cam_from_ref.translation.vector;
        let _ = writeln!(s, "\n[[camera]]");
        let _ = writeln!(s, "name = {:?}", c.name);
        let _ = writeln!(s, "width = {}\nheight = {}", k.width, k.height);
        let _ = writeln!(
            s,
            "fx = {}\nfy = {}\ncx = {}\ncy = {}",
            fmt_f(k.fx),
            fmt_f(k.fy),
            fmt_f(k.cx),
            fmt_f(k.cy)
        );
        let _ = writeln!(s, "distortion = {}", fmt_vec(&k.distortion));
        let _ = writeln!(s, "rotation = {}", fmt_rot(&r));
        let _ = writeln!(s, "translation = {}", fmt_vec(t.as_slice()));
        if let Some(d) = &c.device {
            let _ = writeln!(s, "device = {d:?}");
        }
    }
    if let Some(w) = &rig.ref_from_world {
        let r = w.rotation.to_rotation_matrix().into_inner();
        let t = w.translation.vector;
        let _ = writeln!(
            s,
            "\n# World origin: the vehicle's start pose seen from camera 0 (ref_from_world, paper eqs. 15-16).\n[world]"
        );
        let _ = writeln!(s, "rotation = {}", fmt_rot(&r));
        let _ = writeln!(s, "translation = {}", fmt_vec(t.as_slice()));
    }
    s
}

/// Writes a body in `body.toml` format (round-trips through [`parse_body`]).
pub fn body_to_toml(body: &Body) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Kestrel body: markers in cyclic order front, right, back, left; body frame x forward, y right, z down."
    );
    let _ = writeln!(s, "name = {:?}", body.name);
    for m in &body.markers {
        let _ = writeln!(s, "\n[[marker]]\nname = {:?}", m.name);
        let _ = writeln!(s, "position = {}", fmt_vec(m.position_in_body_m.as_slice()));
        let _ = writeln!(s, "diameter = {}", fmt_f(m.diameter_m));
        let _ = writeln!(s, "yuv_min = {:?}\nyuv_max = {:?}", m.yuv.min, m.yuv.max);
        if let Some(g) = &m.grow_yuv {
            let _ = writeln!(s, "grow_min = {:?}\ngrow_max = {:?}", g.min, g.max);
        }
        let _ = writeln!(s, "rgb = {:?}", m.rgb);
    }
    s
}

#[cfg(test)]
mod tests;
