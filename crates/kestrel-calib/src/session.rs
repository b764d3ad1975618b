//! A calibration session: the chessboard views of every camera of a rig (already
//! detected) → per camera its intrinsics (calibrated, or known ones checked against
//! the images), quality and per-view residuals; across cameras the views matched by key,
//! the extrinsics, the rejected views and the per-pair figures; and the [`Rig`].
//!
//! Plain data in and out, no I/O: the caller reads the images, runs the detector
//! ([`crate::find_chessboard`]) and writes files. A view's `file` is only its label in
//! messages (the path as the user gave it), never opened. The session runs in two steps
//! so that a caller can report each camera as it goes: [`calibrate_views`] per camera,
//! then [`Session::new`] across them; [`calibrate_session`] does both.

use crate::{
    CalibError, CameraCalibration, Coverage, LmParams, Quality, assess, calibrate_camera,
    calibrate_rig,
};
use kestrel_types::{CameraSpec, Intrinsics, Rig};
use nalgebra::{Isometry3, Point2, Point3};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Views a camera calibration needs (Zhang's closed form: three homographies).
pub const MIN_VIEWS: usize = 3;

/// One image of a camera.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// What matches it with the other cameras' views (file number or stem).
    pub key: String,
    /// The image's path, as a label in messages.
    pub file: PathBuf,
    /// The detected corners, or why there are none (unreadable image, board not found).
    pub corners: Result<Vec<Point2<f64>>, String>,
    /// Reprojection RMS of this view in its camera's calibration, pixels (set by
    /// [`calibrate_views`] for views used in a calibration).
    pub rms_px: Option<f64>,
}

/// The file name of `path` (the label of a view in tables and per-pair messages).
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// One camera's views, gathered image by image; every readable image must have the
/// size of the first.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraViews {
    /// The camera's name.
    pub name: String,
    /// Its views, in the order added.
    pub views: Vec<View>,
    /// Width, height and file of the first readable image.
    size: Option<(u32, u32, PathBuf)>,
}

impl CameraViews {
    /// No views yet.
    pub fn new(name: impl Into<String>) -> Self {
        CameraViews {
            name: name.into(),
            views: Vec::new(),
            size: None,
        }
    }

    /// Adds a view whose image (`width`×`height`) was read; `corners` are the detector's
    /// result. An image of another size than the first is an error
    /// ([`CalibError::ImageSizeMismatch`]) and is not added.
    pub fn push_image(
        &mut self,
        key: impl Into<String>,
        file: impl Into<PathBuf>,
        width: u32,
        height: u32,
        corners: Result<Vec<Point2<f64>>, String>,
    ) -> Result<(), CalibError> {
        let file = file.into();
        match &self.size {
            None => self.size = Some((width, height, file.clone())),
            Some((w0, h0, f0)) if (*w0, *h0) != (width, height) => {
                return Err(CalibError::ImageSizeMismatch {
                    camera: self.name.clone(),
                    file: file.display().to_string(),
                    width,
                    height,
                    first_file: f0.display().to_string(),
                    first_width: *w0,
                    first_height: *h0,
                });
            }
            _ => {}
        }
        self.views.push(View {
            key: key.into(),
            file,
            corners,
            rms_px: None,
        });
        Ok(())
    }

    /// Adds a view whose image could not be read, with the reason.
    pub fn push_unreadable(
        &mut self,
        key: impl Into<String>,
        file: impl Into<PathBuf>,
        reason: impl Into<String>,
    ) {
        self.views.push(View {
            key: key.into(),
            file: file.into(),
            corners: Err(reason.into()),
            rms_px: None,
        });
    }

    /// Width and height of the camera's images (`None` while no image was read).
    pub fn size(&self) -> Option<(u32, u32)> {
        self.size.as_ref().map(|(w, h, _)| (*w, *h))
    }

    /// The first view's file and reason, for messages about all views (empty strings
    /// when there is none or it has corners).
    fn first_failure(&self) -> (String, String) {
        let first = self.views.first();
        (
            first
                .map(|v| v.file.display().to_string())
                .unwrap_or_default(),
            first
                .and_then(|v| v.corners.as_ref().err().cloned())
                .unwrap_or_default(),
        )
    }
}

/// Intrinsics the user already has for a camera, used instead of calibrating it.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownIntrinsics {
    /// The intrinsics (their `width`, `height` must be those of the camera's images).
    pub intrinsics: Intrinsics,
    /// Where they come from (a file name), in messages and as the camera's source.
    pub source: String,
}

/// Settings of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionOptions {
    /// The board as the user wrote it (`9x6`), in messages.
    pub board: String,
    /// Refine the intrinsics jointly with the extrinsics (else fixed, like OpenCV's
    /// `CALIB_FIX_INTRINSIC`).
    pub refine_jointly: bool,
    /// The solver's settings.
    pub lm: LmParams,
}

/// One camera's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraResult {
    /// The camera's name.
    pub name: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Its views, with the per-view RMS of those used.
    pub views: Vec<View>,
    /// The calibration (`None` when known intrinsics were given).
    pub calibration: Option<CameraCalibration>,
    /// The intrinsics: calibrated or known (before any joint refinement).
    pub intrinsics: Intrinsics,
    /// `calibrated`, or the known intrinsics' source.
    pub source: String,
    /// Coverage, warnings and advice (calibrated cameras only).
    pub quality: Option<(Coverage, Quality)>,
}

impl CameraResult {
    /// The views in which the board was found.
    pub fn views_found(&self) -> usize {
        self.views.iter().filter(|v| v.corners.is_ok()).count()
    }

    /// The views used in the camera's calibration (0 with known intrinsics).
    pub fn views_used(&self) -> usize {
        self.calibration
            .as_ref()
            .map_or(0, |k| k.per_view_rms_px.len())
    }

    /// The file label of the view with `key` (empty when the camera has none).
    fn file_of(&self, key: &str) -> String {
        self.views
            .iter()
            .find(|v| v.key == key)
            .map(|v| file_name(&v.file))
            .unwrap_or_default()
    }
}

/// Calibrates one camera from its views, or checks `known` intrinsics against its
/// image size. `obj` are the board's points in the detector's corner order.
///
/// Errors (each names the camera): no readable image, known intrinsics of another image
/// size, the board never found, fewer than [`MIN_VIEWS`] usable views, the
/// calibration itself.
pub fn calibrate_views(
    cam: CameraViews,
    known: Option<&KnownIntrinsics>,
    obj: &[Point3<f64>],
    opts: &SessionOptions,
) -> Result<CameraResult, CalibError> {
    let name = cam.name.clone();
    let count = cam.views.len();
    let Some((width, height)) = cam.size() else {
        let (file, reason) = cam.first_failure();
        return Err(CalibError::NoReadableImage {
            camera: name,
            count,
            file,
            reason,
        });
    };
    if let Some(k) = known {
        if (k.intrinsics.width, k.intrinsics.height) != (width, height) {
            return Err(CalibError::IntrinsicsSize {
                source_label: k.source.clone(),
                width: k.intrinsics.width,
                height: k.intrinsics.height,
                camera: name,
                image_width: width,
                image_height: height,
            });
        }
        return Ok(CameraResult {
            name,
            width,
            height,
            views: cam.views,
            calibration: None,
            intrinsics: k.intrinsics,
            source: k.source.clone(),
            quality: None,
        });
    }
    let good: Vec<Vec<Point2<f64>>> = cam
        .views
        .iter()
        .filter_map(|v| v.corners.as_ref().ok().cloned())
        .collect();
    if good.is_empty() {
        let (file, reason) = cam.first_failure();
        return Err(CalibError::BoardNeverFound {
            camera: name,
            board: opts.board.clone(),
            count,
            file,
            reason,
        });
    }
    if good.len() < MIN_VIEWS {
        let list: Vec<String> = cam
            .views
            .iter()
            .map(|v| {
                let found = if v.corners.is_ok() {
                    "found"
                } else {
                    "not found"
                };
                format!("{} ({found})", v.file.display())
            })
            .collect();
        return Err(CalibError::TooFewUsableViews {
            camera: name,
            got: good.len(),
            need: MIN_VIEWS,
            views: list.join(", "),
        });
    }
    let c = calibrate_camera(obj, &good, width, height, &opts.lm).map_err(|e| {
        CalibError::CameraFailed {
            camera: name.clone(),
            source: Box::new(e),
        }
    })?;
    let mut views = cam.views;
    for (k, v) in views.iter_mut().filter(|v| v.corners.is_ok()).enumerate() {
        v.rms_px = c.per_view_rms_px.get(k).copied();
    }
    let quality = Some(assess(&c, &good, count));
    Ok(CameraResult {
        name,
        width,
        height,
        views,
        intrinsics: c.intrinsics,
        calibration: Some(c),
        source: "calibrated".to_string(),
        quality,
    })
}

/// A camera's observation left out of the extrinsics (see [`calibrate_rig`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RejectedView {
    /// The view's key.
    pub view: String,
    /// Index of the camera whose observation was left out.
    pub camera: usize,
    /// That camera's name.
    pub camera_name: String,
    /// Its file name for this view.
    pub file: String,
    /// Camera 0's file name for this view.
    pub reference_file: String,
    /// RMS of camera 0's board carried into this camera through the other views'
    /// extrinsics, pixels.
    pub transfer_rms_px: f64,
}

impl RejectedView {
    /// The warning in words.
    pub fn message(&self) -> String {
        format!(
            "view {}: {} and {} disagree on where the board is (transfer RMS {:.1} px through the other views' extrinsics): not the same board, or its corners numbered from the other end; {} left out of the extrinsics",
            self.view, self.reference_file, self.file, self.transfer_rms_px, self.file
        )
    }
}

/// The extrinsics of one camera relative to camera 0, with its pair's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoPair {
    /// Index of the camera (≥ 1).
    pub camera: usize,
    /// Its name.
    pub name: String,
    /// Camera 0's name.
    pub reference: String,
    /// Views of this camera used in the extrinsics (rejected ones excluded).
    pub views_used: usize,
    /// RMS over this pair's observations (see [`pair_rms_px`]), pixels.
    pub rms_px: f64,
    /// RMS of this camera's observations in the rig fit, pixels.
    pub camera_rms_px: f64,
    /// RMS of the whole rig fit, pixels.
    pub rig_rms_px: f64,
    /// The camera's `cam_from_ref`.
    pub cam_from_ref: Isometry3<f64>,
    /// `|T|`, units of the board points.
    pub baseline_m: f64,
    /// Standard deviations of the rotation perturbation, radians.
    pub std_rotation_rad: [f64; 3],
    /// Standard deviations of the translation, units of the board points.
    pub std_translation_m: [f64; 3],
}

/// The RMS of one camera pair, OpenCV `stereoCalibrate`'s definition: the RMS over the
/// observations of camera 0 (`n0` views at RMS `rms0_px`) and of the other camera (`ni`
/// views at `rmsi_px`), every view having the same corners:
/// `sqrt((rms0²·n0 + rmsi²·ni) / (n0 + ni))`. For a two-camera rig it is the rig RMS.
pub fn pair_rms_px(rms0_px: f64, n0: usize, rmsi_px: f64, ni: usize) -> f64 {
    let (n0, ni) = (n0 as f64, ni as f64);
    ((rms0_px * rms0_px * n0 + rmsi_px * rmsi_px * ni) / (n0 + ni).max(1.0)).sqrt()
}

/// The extrinsic part of a session (two or more cameras).
#[derive(Debug, Clone, PartialEq)]
pub struct StereoSummary {
    /// Views seen by at least two cameras (the rig fit's views).
    pub views: usize,
    /// Their keys, in the fit's order.
    pub view_keys: Vec<String>,
    /// RMS of the rig fit over all observations, pixels.
    pub rms_px: f64,
    /// Cameras 1.. relative to camera 0.
    pub pairs: Vec<StereoPair>,
    /// Observations left out of the extrinsics.
    pub rejected: Vec<RejectedView>,
}

/// The outcome of a session.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// Per camera, in rig order.
    pub cameras: Vec<CameraResult>,
    /// The rig: final intrinsics (jointly refined when asked) and extrinsics, camera 0
    /// the reference; no world origin.
    pub rig: Rig,
    /// The extrinsics' figures (`None` for one camera).
    pub stereo: Option<StereoSummary>,
}

impl Session {
    /// Matches the cameras' views by key and calibrates the extrinsics (two or more
    /// cameras); one camera gives a rig of its intrinsics alone.
    ///
    /// Errors: a camera sharing no view with camera 0 in which both found the board
    /// ([`CalibError::NoSharedView`]), the rig fit itself ([`CalibError::RigFailed`]).
    pub fn new(
        cameras: Vec<CameraResult>,
        obj: &[Point3<f64>],
        opts: &SessionOptions,
    ) -> Result<Session, CalibError> {
        let mut cam_from_ref = vec![Isometry3::identity(); cameras.len()];
        let mut intrinsics: Vec<Intrinsics> = cameras.iter().map(|c| c.intrinsics).collect();
        let mut stereo = None;
        if cameras.len() >= 2 {
            let (obs, view_keys) = match_views(&cameras);
            for (ci, c) in cameras.iter().enumerate().skip(1) {
                if !obs.iter().any(|r| r[0].is_some() && r[ci].is_some()) {
                    return Err(CalibError::NoSharedView {
                        camera: c.name.clone(),
                        reference: cameras[0].name.clone(),
                    });
                }
            }
            let fit = calibrate_rig(obj, &intrinsics, &obs, opts.refine_jointly, &opts.lm)
                .map_err(|e| CalibError::RigFailed {
                    source: Box::new(e),
                })?;
            cam_from_ref = fit.cam_from_ref.clone();
            intrinsics = fit.intrinsics.clone();
            let rejected = fit
                .rejected
                .iter()
                .map(|r| {
                    let key = &view_keys[r.view];
                    RejectedView {
                        view: key.clone(),
                        camera: r.camera,
                        camera_name: cameras[r.camera].name.clone(),
                        file: cameras[r.camera].file_of(key),
                        reference_file: cameras[0].file_of(key),
                        transfer_rms_px: r.transfer_rms_px,
                    }
                })
                .collect();
            // The views each camera's RMS is over: what the fit used.
            let n0 = fit.per_camera_views.first().copied().unwrap_or(0);
            let pairs = cameras
                .iter()
                .enumerate()
                .skip(1)
                .map(|(ci, c)| {
                    let views_used = fit.per_camera_views.get(ci).copied().unwrap_or(0);
                    let (r0, ri) = (fit.per_camera_rms_px[0], fit.per_camera_rms_px[ci]);
                    let s = fit.extrinsics_std[ci];
                    StereoPair {
                        camera: ci,
                        name: c.name.clone(),
                        reference: cameras[0].name.clone(),
                        views_used,
                        rms_px: pair_rms_px(r0, n0, ri, views_used),
                        camera_rms_px: ri,
                        rig_rms_px: fit.rms_px,
                        cam_from_ref: cam_from_ref[ci],
                        baseline_m: cam_from_ref[ci].translation.vector.norm(),
                        std_rotation_rad: [s[0], s[1], s[2]],
                        std_translation_m: [s[3], s[4], s[5]],
                    }
                })
                .collect();
            stereo = Some(StereoSummary {
                views: obs.len(),
                view_keys,
                rms_px: fit.rms_px,
                pairs,
                rejected,
            });
        }
        let rig = Rig {
            cameras: cameras
                .iter()
                .enumerate()
                .map(|(i, c)| CameraSpec {
                    name: c.name.clone(),
                    intrinsics: intrinsics[i],
                    cam_from_ref: cam_from_ref[i],
                    device: None,
                })
                .collect(),
            ref_from_world: None,
        };
        Ok(Session {
            cameras,
            rig,
            stereo,
        })
    }
}

/// One row of observations per view key (sorted) seen by at least two cameras, each row
/// one entry per camera (`None` where that camera has no such view or no board in it),
/// and the rows' keys.
#[allow(clippy::type_complexity)]
pub fn match_views(cameras: &[CameraResult]) -> (Vec<Vec<Option<Vec<Point2<f64>>>>>, Vec<String>) {
    let keys: BTreeSet<&String> = cameras
        .iter()
        .flat_map(|c| c.views.iter().map(|v| &v.key))
        .collect();
    let mut obs = Vec::new();
    let mut obs_keys = Vec::new();
    for key in keys {
        let row: Vec<Option<Vec<Point2<f64>>>> = cameras
            .iter()
            .map(|c| {
                c.views
                    .iter()
                    .find(|v| &v.key == key)
                    .and_then(|v| v.corners.as_ref().ok().cloned())
            })
            .collect();
        if row.iter().filter(|o| o.is_some()).count() >= 2 {
            obs.push(row);
            obs_keys.push(key.clone());
        }
    }
    (obs, obs_keys)
}

/// A whole session: [`calibrate_views`] for each camera (with its known intrinsics, if
/// any), in order, then [`Session::new`].
pub fn calibrate_session(
    cameras: Vec<(CameraViews, Option<KnownIntrinsics>)>,
    obj: &[Point3<f64>],
    opts: &SessionOptions,
) -> Result<Session, CalibError> {
    let results = cameras
        .into_iter()
        .map(|(views, known)| calibrate_views(views, known.as_ref(), obj, opts))
        .collect::<Result<Vec<_>, _>>()?;
    Session::new(results, obj, opts)
}
