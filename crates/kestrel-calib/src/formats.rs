//! Calibration files users already have, as pure text functions:
//! OpenCV FileStorage YAML (`camera_matrix`, `distortion_coefficients`, `R`, `T`, as
//! written by `cv::FileStorage`; `M1`/`D1`/`K`/`D` are accepted as aliases) and ROS
//! `camera_info` YAML (`camera_calibration_parsers`, `distortion_model: plumb_bob`).
//!
//! Only the subset these files use is parsed: top-level `key: value` scalars and
//! matrices given as an indented block with `rows`, `cols` and `data: [ ... ]` (the list
//! may span lines). Anything else is skipped; a required key that is missing or
//! malformed is an error naming the key and line.

use crate::CalibError;
use kestrel_types::Intrinsics;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;

/// One camera as stored in an OpenCV or ROS YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraYaml {
    /// Camera name (`camera_name` in ROS files; OpenCV files have none).
    pub name: Option<String>,
    /// Intrinsics, distortion and image size.
    pub intrinsics: Intrinsics,
    /// `cam_from_ref` from `R`, `T` when present (OpenCV files only).
    pub cam_from_ref: Option<Isometry3<f64>>,
}

#[derive(Debug)]
enum Value {
    Scalar(String, usize),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
        line: usize,
    },
}

fn parse_blocks(text: &str, format: &'static str) -> Result<BTreeMap<String, Value>, CalibError> {
    let err = |line: usize, msg: String| CalibError::Parse { format, line, msg };
    let lines: Vec<&str> = text.lines().collect();
    let mut out = BTreeMap::new();
    let mut i = 0;
    while i < lines.len() {
        let raw = lines[i];
        let ln = i + 1;
        i += 1;
        let t = raw.trim_end();
        if t.trim().is_empty()
            || t.trim_start().starts_with('#')
            || t.starts_with('%')
            || t.starts_with("---")
            || t.starts_with(' ')
            || t.starts_with('\t')
        {
            continue;
        }
        let Some((key, rest)) = t.split_once(':') else {
            continue;
        };
        let key = key.trim().to_string();
        let rest = rest.trim();
        let rest = rest.strip_prefix("!!opencv-matrix").unwrap_or(rest).trim();
        if !rest.is_empty() {
            out.insert(
                key,
                Value::Scalar(rest.trim_matches('"').trim_matches('\'').to_string(), ln),
            );
            continue;
        }
        // Indented block: rows / cols / dt / data.
        let (mut rows, mut cols, mut data) = (None, None, None);
        while i < lines.len() && (lines[i].starts_with(' ') || lines[i].starts_with('\t')) {
            let l = lines[i].trim();
            let lno = i + 1;
            i += 1;
            if let Some(v) = l.strip_prefix("rows:") {
                rows = Some(
                    v.trim()
                        .parse::<usize>()
                        .map_err(|_| err(lno, format!("`{key}.rows`: expected an integer")))?,
                );
            } else if let Some(v) = l.strip_prefix("cols:") {
                cols = Some(
                    v.trim()
                        .parse::<usize>()
                        .map_err(|_| err(lno, format!("`{key}.cols`: expected an integer")))?,
                );
            } else if let Some(v) = l.strip_prefix("data:") {
                let mut s = v.trim().to_string();
                while !s.contains(']') && i < lines.len() {
                    s.push(' ');
                    s.push_str(lines[i].trim());
                    i += 1;
                }
                let inner = s
                    .trim()
                    .strip_prefix('[')
                    .and_then(|x| x.split(']').next())
                    .ok_or_else(|| err(lno, format!("`{key}.data`: expected [ ... ]")))?;
                let vals: Result<Vec<f64>, _> = inner
                    .split(',')
                    .map(|x| x.trim())
                    .filter(|x| !x.is_empty())
                    .map(|x| x.parse::<f64>())
                    .collect();
                data = Some(vals.map_err(|_| err(lno, format!("`{key}.data`: expected numbers")))?);
            }
        }
        if let (Some(rows), Some(cols), Some(data)) = (rows, cols, data) {
            if data.len() != rows * cols {
                return Err(err(
                    ln,
                    format!("`{key}`: {rows}×{cols} matrix with {} values", data.len()),
                ));
            }
            out.insert(
                key,
                Value::Matrix {
                    rows,
                    cols,
                    data,
                    line: ln,
                },
            );
        }
    }
    Ok(out)
}

fn get_matrix<'a>(
    m: &'a BTreeMap<String, Value>,
    keys: &[&str],
    shapes: &[(usize, usize)],
    format: &'static str,
) -> Result<Option<&'a [f64]>, CalibError> {
    for k in keys {
        match m.get(*k) {
            Some(Value::Matrix {
                rows,
                cols,
                data,
                line,
            }) => {
                if !shapes.contains(&(*rows, *cols)) {
                    return Err(CalibError::Parse {
                        format,
                        line: *line,
                        msg: format!("`{k}`: expected {shapes:?} (rows, cols), got {rows}×{cols}"),
                    });
                }
                return Ok(Some(data));
            }
            Some(Value::Scalar(_, line)) => {
                return Err(CalibError::Parse {
                    format,
                    line: *line,
                    msg: format!("`{k}`: expected a matrix block"),
                });
            }
            None => {}
        }
    }
    Ok(None)
}

fn get_uint(
    m: &BTreeMap<String, Value>,
    key: &str,
    format: &'static str,
) -> Result<u32, CalibError> {
    match m.get(key) {
        Some(Value::Scalar(s, line)) => s.parse().map_err(|_| CalibError::Parse {
            format,
            line: *line,
            msg: format!("`{key}`: expected a positive integer, got `{s}`"),
        }),
        _ => Err(CalibError::Parse {
            format,
            line: 0,
            msg: format!("missing `{key}`"),
        }),
    }
}

fn intrinsics_from(
    k: &[f64],
    d: &[f64],
    width: u32,
    height: u32,
    format: &'static str,
) -> Result<Intrinsics, CalibError> {
    let mut dist = [0.0; 5];
    if d.len() < 4 || d.len() > 5 && d[5..].iter().any(|&v| v != 0.0) {
        return Err(CalibError::Parse {
            format,
            line: 0,
            msg: format!(
                "distortion: expected [k1, k2, p1, p2(, k3)] (higher terms zero), got {} values",
                d.len()
            ),
        });
    }
    for (o, v) in dist.iter_mut().zip(d) {
        *o = *v;
    }
    let intr = Intrinsics {
        width,
        height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        distortion: dist,
    };
    if !(intr.fx > 0.0 && intr.fy > 0.0) || k[1] != 0.0 {
        return Err(CalibError::Parse {
            format,
            line: 0,
            msg: "camera matrix: expected positive fx, fy and zero skew".into(),
        });
    }
    Ok(intr)
}

/// Parses an OpenCV FileStorage YAML camera file.
pub fn parse_opencv_yaml(text: &str) -> Result<CameraYaml, CalibError> {
    const F: &str = "OpenCV YAML";
    let m = parse_blocks(text, F)?;
    let k = get_matrix(
        &m,
        &["camera_matrix", "K", "M1", "cameraMatrix"],
        &[(3, 3)],
        F,
    )?
    .ok_or_else(|| CalibError::Parse {
        format: F,
        line: 0,
        msg: "missing `camera_matrix` (3×3 !!opencv-matrix)".into(),
    })?;
    let d = get_matrix(
        &m,
        &["distortion_coefficients", "D", "D1", "distCoeffs"],
        &[
            (1, 4),
            (1, 5),
            (4, 1),
            (5, 1),
            (1, 8),
            (8, 1),
            (1, 14),
            (14, 1),
        ],
        F,
    )?
    .ok_or_else(|| CalibError::Parse {
        format: F,
        line: 0,
        msg: "missing `distortion_coefficients` (1×5 !!opencv-matrix)".into(),
    })?;
    let width = get_uint(&m, "image_width", F)?;
    let height = get_uint(&m, "image_height", F)?;
    let intrinsics = intrinsics_from(k, d, width, height, F)?;
    let r = get_matrix(&m, &["R"], &[(3, 3)], F)?;
    let t = get_matrix(&m, &["T"], &[(3, 1), (1, 3)], F)?;
    let cam_from_ref = match (r, t) {
        (Some(r), Some(t)) => {
            let rm = Matrix3::from_row_slice(r);
            // Closed-form (Shepperd) quaternion of the matrix, normalized: exact to a few
            // ulps for a rotation matrix; a matrix that is not one is rejected below.
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rm));
            if (q.to_rotation_matrix().into_inner() - rm).abs().max() > 1e-4 {
                return Err(CalibError::Parse {
                    format: F,
                    line: 0,
                    msg: "`R` is not a rotation matrix".into(),
                });
            }
            Some(Isometry3::from_parts(
                Translation3::from(Vector3::new(t[0], t[1], t[2])),
                q,
            ))
        }
        (None, None) => None,
        _ => {
            return Err(CalibError::Parse {
                format: F,
                line: 0,
                msg: "`R` and `T` must be given together".into(),
            });
        }
    };
    Ok(CameraYaml {
        name: None,
        intrinsics,
        cam_from_ref,
    })
}

fn fmt_list(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.17e}")).collect();
    s.join(", ")
}

fn cv_matrix(name: &str, rows: usize, cols: usize, data: &[f64]) -> String {
    format!(
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        fmt_list(data)
    )
}

fn k_data(i: &Intrinsics) -> [f64; 9] {
    [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0]
}

/// Writes an OpenCV FileStorage YAML camera file (readable by `cv::FileStorage`).
pub fn write_opencv_yaml(cam: &CameraYaml) -> String {
    let i = &cam.intrinsics;
    let mut s = String::from("%YAML:1.0\n---\n");
    s += &format!("image_width: {}\nimage_height: {}\n", i.width, i.height);
    s += &cv_matrix("camera_matrix", 3, 3, &k_data(i));
    s += &cv_matrix("distortion_coefficients", 1, 5, &i.distortion);
    if let Some(p) = &cam.cam_from_ref {
        let r = p.rotation.to_rotation_matrix();
        let m = r.matrix();
        let rd: Vec<f64> = (0..3)
            .flat_map(|a| (0..3).map(move |b| m[(a, b)]))
            .collect();
        s += &cv_matrix("R", 3, 3, &rd);
        s += &cv_matrix("T", 3, 1, p.translation.vector.as_slice());
    }
    s
}

/// Parses a ROS `camera_info` YAML file (`distortion_model: plumb_bob`).
pub fn parse_ros_camera_info(text: &str) -> Result<CameraYaml, CalibError> {
    const F: &str = "ROS camera_info";
    let m = parse_blocks(text, F)?;
    if let Some(Value::Scalar(model, line)) = m.get("distortion_model")
        && model != "plumb_bob"
        && model != "rational_polynomial"
    {
        return Err(CalibError::Parse {
            format: F,
            line: *line,
            msg: format!("`distortion_model`: expected plumb_bob, got `{model}`"),
        });
    }
    let k = get_matrix(&m, &["camera_matrix"], &[(3, 3)], F)?.ok_or_else(|| CalibError::Parse {
        format: F,
        line: 0,
        msg: "missing `camera_matrix` (rows: 3, cols: 3, data: [...])".into(),
    })?;
    let d = get_matrix(
        &m,
        &["distortion_coefficients"],
        &[(1, 4), (1, 5), (1, 8)],
        F,
    )?
    .ok_or_else(|| CalibError::Parse {
        format: F,
        line: 0,
        msg: "missing `distortion_coefficients` (rows: 1, cols: 5, data: [...])".into(),
    })?;
    let width = get_uint(&m, "image_width", F)?;
    let height = get_uint(&m, "image_height", F)?;
    let name = match m.get("camera_name") {
        Some(Value::Scalar(s, _)) => Some(s.clone()),
        _ => None,
    };
    Ok(CameraYaml {
        name,
        intrinsics: intrinsics_from(k, d, width, height, F)?,
        cam_from_ref: None,
    })
}

/// Writes a ROS `camera_info` YAML file (identity rectification; the projection matrix
/// is `K` with a zero fourth column, as for a monocular camera).
pub fn write_ros_camera_info(cam: &CameraYaml) -> String {
    let i = &cam.intrinsics;
    let block = |name: &str, rows: usize, cols: usize, data: &[f64]| {
        format!(
            "{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{}]\n",
            fmt_list(data)
        )
    };
    let mut s = format!("image_width: {}\nimage_height: {}\n", i.width, i.height);
    s += &format!(
        "camera_name: {}\n",
        cam.name.clone().unwrap_or_else(|| "camera".into())
    );
    s += &block("camera_matrix", 3, 3, &k_data(i));
    s += "distortion_model: plumb_bob\n";
    s += &block("distortion_coefficients", 1, 5, &i.distortion);
    s += &block(
        "rectification_matrix",
        3,
        3,
        &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
    );
    s += &block(
        "projection_matrix",
        3,
        4,
        &[
            i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    );
    s
}
