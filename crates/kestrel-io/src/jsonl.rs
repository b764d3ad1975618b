//! JSON documents at the edges: `poses.jsonl` (one line a frame), pose lists for
//! `kestrel render`, and `truth.jsonl` (what the renderer drew); the one JSON Lines
//! reader.

use crate::{IoError, fs_err};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One marker in a `poses.jsonl` line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkerLine {
    /// Triangulated position in the line's frame of reference, metres.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub position_m: Option<[f64; 3]>,
    /// Detected centre per camera name, distorted pixels (u, v).
    pub pixels: BTreeMap<String, [f64; 2]>,
    /// Why this marker was not used, if it was not.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub rejected: Option<String>,
}

/// One line of `poses.jsonl`, the layout of every command that tracks frames (`track`,
/// `track --live`, `replay`; format in `docs/formats.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseLine {
    /// Frame (set) index in its source.
    pub frame: usize,
    /// Capture time of the frame set, nanoseconds on the source's clock (with
    /// unsynchronised cameras: the earliest frame of the set).
    #[serde(default)]
    pub t_ns: u64,
    /// The same capture time in seconds, for people.
    pub t_s: f64,
    /// Whether a pose was found.
    pub valid: bool,
    /// `"camera"` (camera 0) or `"world"` (start pose, paper eqs. 15–16).
    pub frame_of_reference: String,
    /// Translation of the pose in the line's frame of reference (`ref_from_body` for
    /// `"camera"`, `world_from_body` for `"world"`), metres.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub position_m: Option<[f64; 3]>,
    /// Rotation of the same pose, rows.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub rotation: Option<[[f64; 3]; 3]>,
    /// ZYX yaw, pitch, roll of `rotation`, degrees.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub yaw_pitch_roll_deg: Option<[f64; 3]>,
    /// Names of the markers the pose was computed from.
    #[serde(default)]
    pub markers_used: Vec<String>,
    /// What was seen of each marker.
    #[serde(default)]
    pub markers: BTreeMap<String, MarkerLine>,
    /// RMS marker fit residual, metres.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub residual_m: Option<f64>,
    /// Why the frame is invalid.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub reason: Option<String>,
}

impl PoseLine {
    /// The pose in the line's frame of reference (`frame_of_reference` from body), when
    /// valid.
    pub fn pose(&self) -> Option<Isometry3<f64>> {
        Some(isometry_from_rows(self.rotation?, self.position_m?))
    }

    /// The pose as `ref_from_body`: only for lines in the camera frame of reference.
    pub fn ref_from_body(&self) -> Option<Isometry3<f64>> {
        (self.frame_of_reference == "camera")
            .then(|| self.pose())
            .flatten()
    }
}

/// Rows of a rotation matrix.
pub fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// An isometry from rotation rows and a translation (the rotation is re-orthonormalised).
pub fn isometry_from_rows(r: [[f64; 3]; 3], t: [f64; 3]) -> Isometry3<f64> {
    let m = Matrix3::from_fn(|i, j| r[i][j]);
    let rot = Rotation3::from_matrix_eps(&m, 1e-12, 100, Rotation3::identity());
    Isometry3::from_parts(
        Translation3::from(Vector3::from(t)),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// One entry of the `poses.json` list that `kestrel render` reads: `ref_from_body`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseListEntry {
    /// Translation, metres, reference frame.
    pub position_m: [f64; 3],
    /// Rotation rows.
    pub rotation: [[f64; 3]; 3],
}

/// Reads a pose list (`[{"position_m": [..], "rotation": [[..],[..],[..]]}, ...]`),
/// validating that every rotation is a proper rotation (same tolerance as rig files).
pub fn read_pose_list(path: &Path) -> Result<Vec<Isometry3<f64>>, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    let list: Vec<PoseListEntry> = serde_json::from_str(&text).map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        message: format!(
            "expected a JSON list of {{\"position_m\": [x, y, z], \"rotation\": [[..],[..],[..]]}}: {e}"
        ),
    })?;
    let tol = kestrel_config::ROTATION_TOLERANCE;
    list.iter()
        .enumerate()
        .map(|(i, p)| {
            let bad = |m: String| IoError::Format {
                path: path.to_path_buf(),
                message: format!("entry {i}: {m}"),
            };
            if p.position_m.iter().chain(p.rotation.iter().flatten()).any(|x| !x.is_finite()) {
                return Err(bad("expected finite numbers".into()));
            }
            let m = Matrix3::from_fn(|r, c| p.rotation[r][c]);
            let err = (m.transpose() * m - Matrix3::identity()).abs().max();
            if err > tol || (m.determinant() - 1.0).abs() > tol {
                return Err(bad(format!(
                    "rotation: expected an orthonormal matrix with det +1 (tolerance {tol:e}), got max |RᵀR − I| = {err:.3e}, det = {:.6}",
                    m.determinant()
                )));
            }
            Ok(isometry_from_rows(p.rotation, p.position_m))
        })
        .collect()
}

/// One marker of a `truth.jsonl` line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthMarker {
    /// Marker centre in the reference frame, metres.
    pub position_m: [f64; 3],
    /// Projection of the centre per camera, distorted pixels (`null` when not in view).
    pub projected_px: BTreeMap<String, Option<[f64; 2]>>,
    /// Fraction of the marker's image that is visible per camera (0..1).
    #[serde(default)]
    pub visible_fraction: BTreeMap<String, f64>,
    /// Apparent radius per camera, pixels.
    #[serde(default)]
    pub radius_px: BTreeMap<String, f64>,
}

/// One line of `truth.jsonl`: what `kestrel render` drew for a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthLine {
    /// Frame index.
    pub frame: usize,
    /// Capture (mid-exposure) time, nanoseconds (files written before it existed read 0).
    #[serde(default)]
    pub t_ns: u64,
    /// The same capture time in seconds, for people.
    pub t_s: f64,
    /// `ref_from_body` translation, metres.
    pub position_m: [f64; 3],
    /// `ref_from_body` rotation rows.
    pub rotation: [[f64; 3]; 3],
    /// Markers by name.
    pub markers: BTreeMap<String, TruthMarker>,
}

impl TruthLine {
    /// The true pose, `ref_from_body`.
    pub fn ref_from_body(&self) -> Isometry3<f64> {
        isometry_from_rows(self.rotation, self.position_m)
    }
}

/// Reads a JSON Lines file of `T`, naming the line of any error.
pub fn read_jsonl<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    parse_jsonl(path, &text)
}

/// Parses the text of a JSON Lines file of `T` (blank lines skipped); errors name `path`
/// and the 1-based line.
pub fn parse_jsonl<T: for<'de> Deserialize<'de>>(
    path: &Path,
    text: &str,
) -> Result<Vec<T>, IoError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, l)| {
            serde_json::from_str(l).map_err(|e| IoError::Format {
                path: path.to_path_buf(),
                message: format!("line {}: {e}", n + 1),
            })
        })
        .collect()
}

/// Serialises one JSON line (no trailing newline).
pub fn to_line<T: Serialize>(value: &T) -> String {
    // Serialising these plain structs cannot fail (no maps with non-string keys).
    serde_json::to_string(value).unwrap_or_else(|e| format!("{{\"error\": {:?}}}", e.to_string()))
}
