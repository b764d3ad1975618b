//! Frames to 6-DOF pose for a whole rig (paper §III): per-camera marker detection,
//! correspondence by marker colour, N-view triangulation with a correspondence check,
//! pose by Umeyama with the helper point, and the world frame (eqs. 15–16).
//!
//! The stages are separate methods ([`Tracker::detect`], [`Tracker::triangulate`],
//! [`Tracker::solve_pose`]) so a caller can time each; [`Tracker::process`] runs all
//! three. Nothing here reads files or the clock: frames arrive with their capture time.

use kestrel_geometry::{Camera, GeometryError, TriangulationConfig, View};
use kestrel_types::{Blob2, Body, BodyPose, Detections, ImageView, Marker3, Rig, TimeNs};
use kestrel_vision::{DetectorConfig, MarkerClass, MarkerDetector, VisionError};
use nalgebra::{Isometry3, Point3};

/// Everything that can stop the tracker from being built or a camera from being read.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// The rig has fewer cameras than triangulation needs.
    #[error("the rig has {found} camera(s); tracking needs at least 2")]
    TooFewCameras {
        /// Cameras in the rig.
        found: usize,
    },
    /// The number of images given does not match the rig.
    #[error("got {found} images for a rig of {expected} cameras")]
    ImageCount {
        /// Cameras in the rig.
        expected: usize,
        /// Images given.
        found: usize,
    },
    /// A camera's intrinsics are unusable.
    #[error("camera {camera:?}: {source}")]
    Camera {
        /// Camera name.
        camera: String,
        /// What the camera model said.
        source: GeometryError,
    },
    /// Detection failed on one camera's image (wrong size, wrong format, ...).
    #[error("camera {camera:?}: {source}")]
    Detection {
        /// Camera name.
        camera: String,
        /// What the detector said.
        source: VisionError,
    },
}

/// Why a frame has no pose (it is still reported, with this reason).
#[derive(Debug, Clone, PartialEq)]
pub enum InvalidPose {
    /// Fewer than three markers could be triangulated.
    TooFewMarkers {
        /// Names of the markers that were triangulated.
        found: Vec<String>,
    },
    /// The markers found do not fit the body's geometry.
    BadFit {
        /// RMS residual of the best fit, metres.
        residual_m: f64,
        /// The limit, metres.
        limit_m: f64,
    },
    /// The pose solver refused the markers (degenerate geometry).
    Solver(String),
}

impl std::fmt::Display for InvalidPose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InvalidPose::TooFewMarkers { found } => write!(
                f,
                "only {} marker(s) triangulated ({}); a pose needs 3",
                found.len(),
                if found.is_empty() {
                    "none".to_string()
                } else {
                    found.join(", ")
                }
            ),
            InvalidPose::BadFit {
                residual_m,
                limit_m,
            } => write!(
                f,
                "markers do not fit the body: RMS residual {:.1} mm > {:.1} mm",
                residual_m * 1e3,
                limit_m * 1e3
            ),
            InvalidPose::Solver(s) => write!(f, "pose solver: {s}"),
        }
    }
}

/// A marker that was seen but not triangulated, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerRejection {
    /// Marker index in the body.
    pub marker: usize,
    /// Why.
    pub reason: String,
}

/// Tracker settings.
#[derive(Debug, Clone)]
pub struct TrackerConfig {
    /// Marker detector settings (shared by all cameras).
    pub detector: DetectorConfig,
    /// Triangulation and correspondence check.
    pub triangulation: TriangulationConfig,
    /// Nearest plausible marker distance from a camera, metres (bounds blob size).
    pub min_distance_m: f64,
    /// Farthest plausible marker distance, metres (the paper recognised markers to ≈5 m).
    pub max_distance_m: f64,
    /// Largest RMS body-fit residual accepted, metres. With ≈1 mm triangulation noise a
    /// correct fit has a residual of ≈1 mm; a wrong correspondence moves a marker by at
    /// least a marker spacing (≫ 10 cm). 15 mm separates the two with wide margins.
    pub max_fit_residual_m: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            detector: DetectorConfig::default(),
            triangulation: TriangulationConfig::default(),
            min_distance_m: 0.4,
            max_distance_m: 6.0,
            max_fit_residual_m: 0.015,
        }
    }
}

/// What one rig frame produced.
#[derive(Debug, Clone)]
pub struct TrackOutput {
    /// Capture time.
    pub t_ns: TimeNs,
    /// Per camera: the detections, or why the camera's image could not be used.
    pub detections: Vec<Result<Detections, String>>,
    /// Triangulated markers.
    pub markers: Vec<Marker3>,
    /// Markers seen in some camera but not triangulated.
    pub rejected: Vec<MarkerRejection>,
    /// The pose in the reference frame (camera 0), or why there is none.
    pub pose: Result<BodyPose, InvalidPose>,
}

/// The whole-rig tracker. Build once with [`Tracker::new`], then call
/// [`Tracker::process`] (or the three stages) for every rig frame.
pub struct Tracker {
    cameras: Vec<Camera>,
    camera_names: Vec<String>,
    detectors: Vec<MarkerDetector>,
    body_points: Vec<Point3<f64>>,
    marker_names: Vec<String>,
    config: TrackerConfig,
}

impl Tracker {
    /// Builds the detectors and camera models for `rig` and `body`.
    pub fn new(rig: &Rig, body: &Body, config: TrackerConfig) -> Result<Self, TrackError> {
        if rig.cameras.len() < 2 {
            return Err(TrackError::TooFewCameras {
                found: rig.cameras.len(),
            });
        }
        let mut cameras = Vec::new();
        let mut detectors = Vec::new();
        for spec in &rig.cameras {
            let cam = Camera::try_new(spec).map_err(|source| TrackError::Camera {
                camera: spec.name.clone(),
                source,
            })?;
            let k = &spec.intrinsics;
            let f = k.fx.max(k.fy);
            let classes: Vec<MarkerClass> = body
                .markers
                .iter()
                .map(|m| {
                    MarkerClass::from_marker(m, f, config.min_distance_m, config.max_distance_m)
                })
                .collect::<Result<_, _>>()
                .map_err(|source| TrackError::Detection {
                    camera: spec.name.clone(),
                    source,
                })?;
            let det = MarkerDetector::new(config.detector, classes, k.width, k.height).map_err(
                |source| TrackError::Detection {
                    camera: spec.name.clone(),
                    source,
                },
            )?;
            cameras.push(cam);
            detectors.push(det);
        }
        Ok(Tracker {
            cameras,
            camera_names: rig.cameras.iter().map(|c| c.name.clone()).collect(),
            detectors,
            body_points: body
                .markers
                .iter()
                .map(|m| Point3::from(m.position_in_body_m))
                .collect(),
            marker_names: body.markers.iter().map(|m| m.name.clone()).collect(),
            config,
        })
    }

    /// Camera names, rig order.
    pub fn camera_names(&self) -> &[String] {
        &self.camera_names
    }

    /// Marker names, body order.
    pub fn marker_names(&self) -> &[String] {
        &self.marker_names
    }

    /// Forgets every detector's region of interest (e.g. after a gap in the frames).
    pub fn reset(&mut self) {
        for d in &mut self.detectors {
            d.reset();
        }
    }

    /// Stage 1: detects the markers in each camera's image. `None` means the camera has
    /// no usable image this frame (a corrupt file, a dropped frame); its detector's ROI
    /// is reset so the next image is searched in full.
    pub fn detect(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
    ) -> Result<Vec<Result<Detections, String>>, TrackError> {
        if images.len() != self.detectors.len() {
            return Err(TrackError::ImageCount {
                expected: self.detectors.len(),
                found: images.len(),
            });
        }
        Ok(images
            .iter()
            .zip(self.detectors.iter_mut())
            .enumerate()
            .map(|(i, (img, det))| match img {
                None => {
                    det.reset();
                    Err("no image".to_string())
                }
                Some(img) => det
                    .process(img, t_ns)
                    .map(|mut d| {
                        d.camera = i;
                        d
                    })
                    .map_err(|e| {
                        det.reset();
                        e.to_string()
                    }),
            })
            .collect())
    }

    /// Stage 2: triangulates each marker seen by ≥ 2 cameras (correspondence by marker
    /// colour, checked by the reprojection residual).
    pub fn triangulate(
        &self,
        detections: &[Result<Detections, String>],
    ) -> (Vec<Marker3>, Vec<MarkerRejection>) {
        let mut markers = Vec::new();
        let mut rejected = Vec::new();
        for marker in 0..self.body_points.len() {
            let mut views = Vec::new();
            let mut view_cams = Vec::new();
            for (cam, d) in detections.iter().enumerate() {
                if let Ok(d) = d
                    && let Some(b) = blob_of(d, marker)
                {
                    views.push(View {
                        camera: &self.cameras[cam],
                        pixel: b.center_px,
                    });
                    view_cams.push(cam);
                }
            }
            match views.len() {
                0 => continue,
                1 => {
                    rejected.push(MarkerRejection {
                        marker,
                        reason: format!(
                            "seen only by camera {:?}",
                            self.camera_names[view_cams[0]]
                        ),
                    });
                    continue;
                }
                _ => {}
            }
            match kestrel_geometry::triangulate(&views, &self.config.triangulation) {
                Ok(t) => {
                    for (v, why) in &t.dropped {
                        rejected.push(MarkerRejection {
                            marker,
                            reason: format!(
                                "camera {:?} dropped: {why}",
                                self.camera_names[view_cams[*v]]
                            ),
                        });
                    }
                    markers.push(Marker3 {
                        marker,
                        point_in_ref_m: t.point_in_ref,
                        residual_px: t.rms_px,
                        cameras: t.views_used.iter().map(|&v| view_cams[v]).collect(),
                    });
                }
                Err(e) => rejected.push(MarkerRejection {
                    marker,
                    reason: e.to_string(),
                }),
            }
        }
        (markers, rejected)
    }

    /// Stage 3: the body pose from the triangulated markers (Umeyama + helper point).
    /// When the fit is bad and a marker can be spared, the marker whose removal fits best
    /// is dropped (reported in `rejected`).
    pub fn solve_pose(
        &self,
        t_ns: TimeNs,
        markers: &[Marker3],
        rejected: &mut Vec<MarkerRejection>,
    ) -> Result<BodyPose, InvalidPose> {
        let n = self.body_points.len();
        let mut measured: Vec<Option<Point3<f64>>> = vec![None; n];
        for m in markers {
            if m.marker < n {
                measured[m.marker] = Some(m.point_in_ref_m);
            }
        }
        let found: Vec<String> = measured
            .iter()
            .enumerate()
            .filter(|(_, m)| m.is_some())
            .map(|(i, _)| self.marker_names[i].clone())
            .collect();
        if found.len() < 3 {
            return Err(InvalidPose::TooFewMarkers { found });
        }
        let fit = |meas: &[Option<Point3<f64>>]| {
            kestrel_geometry::body_pose_from_markers(&self.body_points, meas)
                .map_err(|e| InvalidPose::Solver(e.to_string()))
        };
        let mut best = fit(&measured)?;
        let limit = self.config.max_fit_residual_m;
        if best.residual_m > limit && found.len() > 3 {
            // Try leaving each marker out; keep the best fit.
            let mut candidate: Option<(usize, kestrel_geometry::PoseFit)> = None;
            for drop in 0..n {
                if measured[drop].is_none() {
                    continue;
                }
                let mut m2 = measured.clone();
                m2[drop] = None;
                if let Ok(f) = fit(&m2)
                    && candidate
                        .as_ref()
                        .is_none_or(|(_, c)| f.residual_m < c.residual_m)
                {
                    candidate = Some((drop, f));
                }
            }
            if let Some((drop, f)) = candidate
                && f.residual_m <= limit
            {
                rejected.push(MarkerRejection {
                    marker: drop,
                    reason: format!(
                        "does not fit the body (RMS {:.1} mm with it, {:.1} mm without)",
                        best.residual_m * 1e3,
                        f.residual_m * 1e3
                    ),
                });
                best = f;
            }
        }
        if best.residual_m > limit {
            return Err(InvalidPose::BadFit {
                residual_m: best.residual_m,
                limit_m: limit,
            });
        }
        Ok(BodyPose {
            t_ns,
            ref_from_body: best.ref_from_body,
            residual_m: best.residual_m,
            markers_used: best.markers_used,
        })
    }

    /// All three stages for one rig frame.
    pub fn process(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
    ) -> Result<TrackOutput, TrackError> {
        let detections = self.detect(t_ns, images)?;
        let (markers, mut rejected) = self.triangulate(&detections);
        let pose = self.solve_pose(t_ns, &markers, &mut rejected);
        Ok(TrackOutput {
            t_ns,
            detections,
            markers,
            rejected,
            pose,
        })
    }
}

/// The blob of `marker` in one camera's detections, if any.
pub fn blob_of(d: &Detections, marker: usize) -> Option<&Blob2> {
    d.blobs.iter().find(|b| b.marker == marker)
}

/// Which frame poses are reported in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameOfReference {
    /// Camera 0 of the rig.
    Camera,
    /// The vehicle's start pose (paper eqs. 15–16).
    World,
}

impl FrameOfReference {
    /// The name used in `poses.jsonl`.
    pub fn as_str(self) -> &'static str {
        match self {
            FrameOfReference::Camera => "camera",
            FrameOfReference::World => "world",
        }
    }
}

/// Converts reference-frame poses to the requested frame of reference. In the world
/// frame the origin is the rig's stored origin if it has one, else the first valid pose
/// (the vehicle standing at its start position).
#[derive(Debug, Clone)]
pub struct WorldFrame {
    mode: FrameOfReference,
    ref_from_world: Option<Isometry3<f64>>,
}

impl WorldFrame {
    /// A converter; `stored_origin` is the rig's `ref_from_world`, if any.
    pub fn new(mode: FrameOfReference, stored_origin: Option<Isometry3<f64>>) -> Self {
        WorldFrame {
            mode,
            ref_from_world: stored_origin,
        }
    }

    /// The frame of reference.
    pub fn mode(&self) -> FrameOfReference {
        self.mode
    }

    /// The world origin in use (`ref_from_world`), once known.
    pub fn origin(&self) -> Option<&Isometry3<f64>> {
        self.ref_from_world.as_ref()
    }

    /// The pose in the chosen frame: `ref_from_body` itself for the camera frame,
    /// `world_from_body = ref_from_world⁻¹ · ref_from_body` for the world frame (the first
    /// call fixes the origin when none was stored).
    pub fn convert(&mut self, ref_from_body: &Isometry3<f64>) -> Isometry3<f64> {
        match self.mode {
            FrameOfReference::Camera => *ref_from_body,
            FrameOfReference::World => {
                let origin = *self.ref_from_world.get_or_insert(*ref_from_body);
                kestrel_geometry::se3::world_from_body(&origin, ref_from_body)
            }
        }
    }

    /// A point in the reference frame expressed in the chosen frame (identity until
    /// the world origin is known).
    pub fn convert_point(&self, point_in_ref: &Point3<f64>) -> Point3<f64> {
        match (self.mode, &self.ref_from_world) {
            (FrameOfReference::World, Some(o)) => o.inverse_transform_point(point_in_ref),
            _ => *point_in_ref,
        }
    }
}

#[cfg(test)]
mod tests;
