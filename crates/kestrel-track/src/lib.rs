//! Frames to 6-DOF pose for a whole rig (paper §III): per-camera marker detection,
//! correspondence by marker colour, N-view triangulation with a correspondence check,
//! pose by Umeyama with the helper point, and the world frame (eqs. 15–16).
//!
//! Beyond the paper, the pose is then fitted to the pixels
//! ([`kestrel_geometry::refine_body_pose`], see [`TrackerConfig::pixel_fit`]): every
//! view of every marker, including markers only one camera saw, weighed by what the
//! cameras measure rather than by the triangulated points' depth-dominated errors.
//! Views more than [`TriangulationConfig::max_residual_px`] from where the pose puts
//! them are dropped (at most two, keeping two triangulated markers and three in all);
//! two triangulated markers plus single views of a third give a pose too (when the
//! single views do not fit together, each is left out in turn), and so do three
//! triangulated markers that do not fit the body, from the two that do (the third's
//! views tried as single views). While tracking, one marker seen by two cameras plus
//! single views of two more give a pose as well, fitted from the predicted pose and
//! kept only near it (a camera that sees three markers while the other sees one
//! behind the hub); its unused markers are then looked for again where it puts them.
//! Blobs the detector refused only for their outline (a glow bent by the background)
//! reach the tracker as alternates and are used when the other camera and the body
//! confirm them.
//!
//! The stages are separate methods ([`Tracker::detect`], [`Tracker::triangulate`],
//! [`Tracker::solve_pose`]) so a caller can time each; [`Tracker::process`] runs all
//! three. Nothing here reads files or the clock: frames arrive with their capture time.

pub mod station;

pub use station::{GroundStation, NoClock, StageClock, StageTimes, StationConfig, StationOutput};

use kestrel_geometry::{Camera, GeometryError, PixelObservation, TriangulationConfig, View};
use kestrel_types::{Blob2, Body, BodyPose, Detections, ImageView, Marker3, Rig, TimeNs};
use kestrel_vision::{DetectorConfig, MarkerClass, MarkerDetector, Search, VisionError};
use nalgebra::{Isometry3, Point2, Point3, Translation3, Vector3};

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

/// Why a camera contributed no detections to a frame (the frame goes on without it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraMiss {
    /// The camera gave no image for this frame (unreadable file, dropped frame, late or
    /// unplugged camera).
    #[error("no image")]
    NoImage,
    /// The detector refused the image (wrong size or format for this camera).
    #[error(transparent)]
    Detection(#[from] VisionError),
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
    /// The pose that fits the triangulated markers does not reproject onto what the
    /// cameras saw (a marker's view off by more than the limit, and no marker to spare),
    /// or, from two triangulated markers and single views, the turn about them is
    /// ambiguous.
    BadReprojection {
        /// What did not fit.
        what: String,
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
            InvalidPose::BadReprojection { what } => {
                write!(f, "markers do not fit the images: {what}")
            }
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
    /// Smallest ratio of a whole-looking blob's radius to the radius the pose predicts
    /// for it (`f·R/depth`). Default 0.75: a whole ball's measured radius is within ≈ 10 %
    /// of the prediction (off-axis stretch ≤ 1/cos 30° along one axis, the estimator's
    /// ±5 %); a ball partly hidden by an edge that the detector did not recognise as cut
    /// has the area radius `√visible · r`, so this rejects those ≲ 56 % visible, whose
    /// centres are off by ≳ 1 px, instead of using them biased. A blob the detector
    /// recovered carries the radius of the circle fitted to its limb, the whole ball's
    /// when the fit found the ball: one below this ratio was fitted to part of an outline
    /// (seen: r 2.1 px for a ball of 3.3 px, 36 % visible, its centre 1.6 px off), and is
    /// dropped the same way.
    pub min_radius_ratio: f64,
    /// Fit the pose to the pixels (multi-camera PnP over every view, single-camera views
    /// of untriangulated markers included) after the helper-point fit. Default true. The
    /// per-view limit is [`TriangulationConfig::max_residual_px`]: the same detector
    /// noise, calibration error and camera skew as a two-view correspondence.
    pub pixel_fit: bool,
    /// Fit each camera's views at that camera's own capture time (see
    /// [`Tracker::with_capture_times`]). Default true. Free-running webcams are not
    /// synchronised: a frame set pairs frames up to half a frame interval apart (33 ms at
    /// 15 FPS), and a vehicle at 1 m/s moves 33 mm in that time — in one camera's view
    /// only, which triangulation turns into an error of that order along the baseline.
    pub compensate_skew: bool,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            detector: DetectorConfig::default(),
            triangulation: TriangulationConfig::default(),
            min_distance_m: 0.4,
            max_distance_m: 6.0,
            max_fit_residual_m: 0.015,
            min_radius_ratio: 0.75,
            pixel_fit: true,
            compensate_skew: true,
        }
    }
}

/// What one rig frame produced.
#[derive(Debug, Clone)]
pub struct TrackOutput {
    /// Capture time.
    pub t_ns: TimeNs,
    /// Per camera: the detections, or why the camera's image could not be used.
    pub detections: Vec<Result<Detections, CameraMiss>>,
    /// Triangulated markers (those the pose used, when there is a pose).
    pub markers: Vec<Marker3>,
    /// Per entry of `markers`: the `(camera, blob)` pairs it was triangulated from.
    pub used_blobs: Vec<Vec<(usize, Blob2)>>,
    /// Markers seen in some camera but not triangulated or not used, and why.
    pub rejected: Vec<MarkerRejection>,
    /// The pose in the reference frame (camera 0), or why there is none.
    pub pose: Result<BodyPose, InvalidPose>,
}

/// Huber threshold of the pixel fit, px ([`kestrel_geometry::refine_body_pose_robust`]):
/// about 1.345 σ (Huber's 95 %-efficiency constant) for the centre noise of whole
/// markers on the webcam model, σ ≈ 0.15 px (median error 0.09 px, p90 0.38 px: heavier
/// tails than a Gaussian's, which is what the loss is for). A view farther off — a
/// partly hidden ball's biased centre, a neighbour's glow — pulls the pose by the
/// threshold instead of its whole residual. Used only while every camera that gives
/// views gives at least three (see `Tracker::pixel_pose`).
const HUBER_PX: f64 = 0.2;

/// Valid poses the skew compensation's velocity is fitted to
/// ([`Tracker::with_capture_times`]). Its views are shifted by that velocity, and the
/// poses it is fitted to were themselves fitted with shifted views: an error in one
/// pose feeds back into the next through the velocity. From the last two poses (a
/// slope over one interval) the loop's gain is `α·s/Δt` (skew `s`, frame interval `Δt`,
/// `α` ≈ 1–2 how much a shifted view moves the triangulated depth), up to 1 at half a
/// frame of skew: measured on the table at 0.6 m/s with 30 ms at 15 FPS, errors of
/// ±3 mm alternating from frame to frame for 10 frames after each corner. The
/// least-squares slope of 4 weighs the newest pose by 0.3 instead of 1 (and its noise
/// falls 3×), at the cost of lagging an acceleration by 1.5 intervals instead of ½.
pub const SKEW_VELOCITY_POSES: usize = 4;

/// Most alternate 3-D hypotheses kept per marker.
pub const MAX_HYPOTHESES: usize = 4;

/// Levenberg–Marquardt iterations of the pixel fit (it converges in 3–6 from the
/// helper-point pose).
const POSE_ITERATIONS: usize = 30;

/// Two turns about the line through two triangulated markers that both fit the single
/// views are told apart when they differ by more than this (radians, 2°); closer ones
/// are one minimum found twice.
const AMBIGUOUS_TURN_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// A second turn about the line through two triangulated markers is a second answer
/// only when it fits about as well as the best: one whose RMS reprojection error is
/// more than [`AMBIGUITY_RATIO`] times the best's *and* more than
/// [`AMBIGUITY_MARGIN_PX`] above it is not. The margin is the centre noise of a whole
/// marker (≈ 0.4–0.5 px at the 90th percentile on the webcam model and on POV-Ray's
/// renders): RMS values closer than that cannot be told apart. The ratio covers the
/// best pose carrying one biased view (a partly hidden ball up to the 2 px view
/// limit), which can triple its RMS, against a symmetric flip that fits as well (seen
/// on the webcam model: 0.23 against 0.28 px, left ambiguous); the flips it settles
/// there fit 4–11 times worse (e.g. 0.20 against 1.18 px).
const AMBIGUITY_RATIO: f64 = 3.0;
const AMBIGUITY_MARGIN_PX: f64 = 0.5;

/// A pose at most this old (ns, 100 ms: one frame at 10 FPS) tells ambiguous turns
/// apart ([`Tracker::pose_from_two`]).
const PREDICTION_MAX_AGE_NS: TimeNs = 100_000_000;

/// The turn within this of the last pose's rotation (radians, 15°) is the one it had: a
/// vehicle yawing at 2 rad/s turns 11.5° in [`PREDICTION_MAX_AGE_NS`], and the
/// ambiguous turns seen lie 150–176° apart.
const PREDICTED_TURN_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// The turn the last pose had is taken only when the vehicle lies within this of where
/// the last poses predict it (metres): constant velocity over [`PREDICTION_MAX_AGE_NS`]
/// is off by `a·t²/2`, 2.5 cm at 5 m/s², and the turns about the line through two
/// markers move the body's origin by its distance from that line at most twice
/// (≲ 0.3 m on the default quad); farther off, the vehicle jumped.
const PREDICTED_POSITION_M: f64 = 0.1;

/// Two poses closer than this (metres, and radians below) are one answer measured from
/// different views: the issue's line for a wrong pose (5 cm, 5°); a second solution of
/// the same views (a flip about the line through two markers) lies far beyond it.
const SAME_POSE_M: f64 = 0.05;
const SAME_POSE_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Most views the pixel fit drops before it gives up on a frame. One or two bad views
/// (a biased centre of a partly hidden ball, a lookalike in one camera) are what a
/// frame of good data holds; more mean the start pose itself was wrong, and a fit that
/// keeps dropping until what is left agrees can agree on a wrong pose (seen: a
/// 170° flip from one triangulated marker and two single views).
const MAX_DROPPED_VIEWS: usize = 2;

/// One view for the pixel fit.
#[derive(Clone, Copy)]
struct Obs<'a> {
    marker: usize,
    camera: usize,
    /// Not (or no longer) part of a triangulated marker.
    single: bool,
    /// The blob's centre uncertainty, when its fit gave one.
    sigma_px: Option<f64>,
    view: PixelObservation<'a>,
}

/// How far (px) a view may lie from where the pose puts its marker before the pixel fit
/// drops it: the limit for a view of the common weight or more, and `limit / √weight`
/// for one the fit weighs less ([`weigh_views`]: a centre its own fit calls less
/// certain). The gate is in units of the view's uncertainty, as the fit is; a view
/// weighing ¼ is allowed twice as far. Never tighter than the limit: the weights come
/// from residuals that miss the errors common to every view (calibration, the frame
/// set's timing), which the limit is set for.
fn view_gate_px(limit_px: f64, weight: f64) -> f64 {
    if weight < 1.0 && weight > 0.0 {
        limit_px / weight.sqrt()
    } else {
        limit_px
    }
}

/// Smallest centre uncertainty [`weigh_views`] takes from a blob, px: a thousandth of a
/// pixel, below any centre error the detector reaches (0.017 px median on ideal renders),
/// so that a fit with next to no residual cannot take all the weight.
const MIN_SIGMA_PX: f64 = 1e-3;

/// The views' relative weights in the pixel fit: inverse variances `(σ_med / σ)²` of
/// their centres' own uncertainties ([`Blob2::center_sigma_px`], the edge fit's
/// least-squares σ), `σ_med` the median over the views that have one. A centre whose
/// method gives no σ (a circle fit through a partly hidden limb, a centroid) weighs as
/// the least certain view that has one: on the webcam accuracy table those centres err
/// like the worst fifth of the edge-fitted ones (median 0.21 px for whole balls taken
/// by a circle fit, against 0.05 → 0.40 px from the lowest fifth of σ to the highest).
/// All views weigh 1 when none has a σ.
///
/// Why: the errors of the centres differ by an order of magnitude within one frame (a
/// ball in the clear against one beside a boom, half hidden or on a bright poster), and
/// the fit's residuals see much of that; weighing every view alike let the worst view
/// move the pose as much as the best. Measured on that table (150 frames a row),
/// position error median / max, equal weights → these: webcam preset 0.91 / 8.3 →
/// 0.76 / 5.0 mm, in flight 1.38 / 6.8 → 1.10 / 5.3 mm, ideal camera 0.50 / 5.2 → 0.31 /
/// 1.9 mm. Weighting the σ-less centres as the median view instead (0.84 / 9.5 mm on the
/// webcam preset) does worse, which is what says they are the uncertain ones.
fn weigh_views(obs: &mut [Obs<'_>]) {
    // A view's σ as the weights use it: finite, at least `MIN_SIGMA_PX`.
    let usable = |o: &Obs<'_>| {
        o.sigma_px
            .filter(|s| s.is_finite())
            .map(|s| s.max(MIN_SIGMA_PX))
    };
    let mut known: Vec<f64> = obs.iter().filter_map(usable).collect();
    if known.is_empty() {
        return;
    }
    known.sort_by(f64::total_cmp);
    let median = known[(known.len() - 1) / 2];
    let least_certain = known[known.len() - 1];
    for o in obs.iter_mut() {
        let sigma = usable(o).unwrap_or(least_certain);
        o.view.weight = (median / sigma).powi(2);
    }
}

/// What stage 2 produced for one rig frame.
#[derive(Debug, Clone, Default)]
pub struct Triangulation {
    /// One triangulated point per marker found.
    pub markers: Vec<Marker3>,
    /// Per entry of `markers`: the `(camera, blob)` pairs it came from.
    pub blobs: Vec<Vec<(usize, Blob2)>>,
    /// Other consistent hypotheses (from runner-up blobs), with their blobs.
    pub alternates: Vec<(Marker3, Vec<(usize, Blob2)>)>,
    /// Markers seen but not triangulated or not used, and why.
    pub rejected: Vec<MarkerRejection>,
    /// Markers whose blobs proved inconsistent (their ROIs are dropped).
    pub inconsistent: Vec<usize>,
    /// Markers chosen in exactly one camera and not triangulated: `(marker, camera,
    /// blob)`. The pixel fit can use them.
    pub single_views: Vec<(usize, usize, Blob2)>,
}

impl Triangulation {
    /// The pixels each camera contributed to the triangulated `marker`, if it was.
    pub fn pixels(&self, marker: usize) -> Option<&[(usize, Blob2)]> {
        self.markers
            .iter()
            .position(|m| m.marker == marker)
            .map(|k| self.blobs[k].as_slice())
    }
}

/// One consistent triangulation of a marker from particular blobs.
struct Hypothesis {
    marker: Marker3,
    blobs: Vec<(usize, Blob2)>,
}

impl Hypothesis {
    /// Names of the cameras whose blob differs from the chosen one.
    fn cameras_differing_from(&self, primary: &[(usize, Blob2)], names: &[String]) -> String {
        let v: Vec<&str> = self
            .blobs
            .iter()
            .filter(|(cam, b)| !primary.iter().any(|(c, p)| c == cam && p == b))
            .map(|(cam, _)| names[*cam].as_str())
            .collect();
        v.join(", ")
    }
}

/// The whole-rig tracker. Build once with [`Tracker::new`], then call
/// [`Tracker::process`] (or the three stages) for every rig frame.
pub struct Tracker {
    cameras: Vec<Camera>,
    camera_names: Vec<String>,
    detectors: Vec<MarkerDetector>,
    body_points: Vec<Point3<f64>>,
    marker_radii_m: Vec<f64>,
    marker_names: Vec<String>,
    config: TrackerConfig,
    /// The last [`SKEW_VELOCITY_POSES`] valid poses `(t_ns, ref_from_body)`, newest
    /// last, cleared by a frame without a pose: the velocities of the skew compensation
    /// over all of them, the prediction over the last two ([`Tracker::last_two`]).
    history: Vec<(TimeNs, Isometry3<f64>)>,
    /// This frame's first pose when the radius check then dropped views from it.
    provisional: Option<Isometry3<f64>>,
    /// The disagreeing candidates of this frame's [`Tracker::pose_from_pairs`], with the
    /// triangulations they used, when they left it ambiguous (see
    /// [`Tracker::resolve_ambiguity`]).
    ambiguous: Vec<(Isometry3<f64>, Triangulation)>,
    /// Whether this frame's pose came from [`Tracker::pose_from_prediction`] (fewer than
    /// two triangulated markers: weaker than what a full search may find).
    from_prediction: bool,
    predicted: bool,
    plan: Vec<Search>,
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
            // The cameras look for the same colours: one set of colour tables for all.
            let det = match detectors.first() {
                Some(first) => {
                    MarkerDetector::new_sharing(config.detector, classes, k.width, k.height, first)
                }
                None => MarkerDetector::new(config.detector, classes, k.width, k.height),
            }
            .map_err(|source| TrackError::Detection {
                camera: spec.name.clone(),
                source,
            })?;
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
            marker_radii_m: body.markers.iter().map(|m| 0.5 * m.diameter_m).collect(),
            marker_names: body.markers.iter().map(|m| m.name.clone()).collect(),
            config,
            history: Vec::with_capacity(SKEW_VELOCITY_POSES),
            provisional: None,
            ambiguous: Vec::new(),
            from_prediction: false,
            predicted: false,
            plan: vec![Search::Full; body.markers.len()],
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

    /// Forgets every detector's region of interest and the pose history (e.g. after a
    /// gap in the frames): the next frame is searched in full.
    pub fn reset(&mut self) {
        for d in &mut self.detectors {
            d.reset();
        }
        self.history.clear();
    }

    /// Whether the last [`Tracker::detect`] searched only where the pose predicted the
    /// markers. When such a frame gives no pose, [`Tracker::detect_full`] searches it
    /// again in full ([`Tracker::process`] does so itself).
    pub fn used_prediction(&self) -> bool {
        self.predicted
    }

    /// The pose predicted for `t_ns` from the last two valid poses (constant velocity of
    /// the translation, the last rotation), if there is a recent one.
    pub fn predict(&self, t_ns: TimeNs) -> Option<Isometry3<f64>> {
        let &(t1, p1) = self.history.last()?;
        let mut pose = p1;
        if let Some(v) = self.velocity_m_per_ns(t_ns) {
            pose.translation.vector += v * t_ns.saturating_sub(t1) as f64;
        }
        Some(pose)
    }

    /// The last two valid poses (fewer after a frame without a pose), newest last.
    fn last_two(&self) -> &[(TimeNs, Isometry3<f64>)] {
        &self.history[self.history.len().saturating_sub(2)..]
    }

    /// The translation velocity of the last two valid poses, m/ns, when the newer is
    /// recent enough at `t_ns` to extrapolate from (no more than 4 of their intervals
    /// before it).
    fn velocity_m_per_ns(&self, t_ns: TimeNs) -> Option<Vector3<f64>> {
        let [(t0, p0), (t1, p1)] = *self.last_two() else {
            return None;
        };
        let dt01 = t1.saturating_sub(t0) as f64;
        let dt12 = t_ns.saturating_sub(t1) as f64;
        (dt01 > 0.0 && dt12 <= 4.0 * dt01)
            .then(|| (p1.translation.vector - p0.translation.vector) / dt01)
    }

    /// The velocities of the skew compensation, `(v, ω)` in m/ns and rad/ns (the body's
    /// origin and its rotation, both in the reference frame): the least-squares slopes of
    /// the last [`SKEW_VELOCITY_POSES`] valid poses (at least two) — of their positions,
    /// and of their rotations as rotation vectors relative to the newest — when the
    /// newest is recent enough at `t_ns` (no more than 4 of their mean intervals before
    /// it).
    fn skew_velocity(&self, t_ns: TimeNs) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (&(t_first, _), &(t_last, last)) = (self.history.first()?, self.history.last()?);
        let n = self.history.len();
        let span = t_last.saturating_sub(t_first) as f64;
        if n < 2 || span <= 0.0 || t_ns.saturating_sub(t_last) as f64 > 4.0 * span / (n - 1) as f64
        {
            return None;
        }
        let t_mean = self.history.iter().map(|(t, _)| *t as f64).sum::<f64>() / n as f64;
        // Positions, and rotations relative to the newest: R_i = exp(r_i) · R_last (the
        // history holds at most SKEW_VELOCITY_POSES: no allocation per frame set).
        let mut samples = [(0.0, Vector3::zeros(), Vector3::zeros()); SKEW_VELOCITY_POSES];
        for (sample, (t, p)) in samples.iter_mut().zip(&self.history) {
            let r = kestrel_geometry::se3::so3_log(&(p.rotation * last.rotation.inverse()));
            *sample = (*t as f64 - t_mean, p.translation.vector, r);
        }
        let samples = &samples[..n];
        let p_mean = samples.iter().map(|s| s.1).sum::<Vector3<f64>>() / n as f64;
        let r_mean = samples.iter().map(|s| s.2).sum::<Vector3<f64>>() / n as f64;
        let (mut stp, mut str_, mut stt) = (Vector3::zeros(), Vector3::zeros(), 0.0);
        for (dt, p, r) in samples {
            stp += (p - p_mean) * *dt;
            str_ += (r - r_mean) * *dt;
            stt += dt * dt;
        }
        (stt > 0.0).then(|| (stp / stt, str_ / stt))
    }

    /// Runs `f` (any of the stages, or [`Tracker::process_timed`]) with each camera's
    /// views taken at that camera's capture time `capture_ns[k]` while the pose is the
    /// one at `t_ns` (the set's reference time). Unsynchronised cameras see the vehicle
    /// at different times; at the velocity of the last few poses
    /// ([`SKEW_VELOCITY_POSES`]) the vehicle moves by `v·(t_k − t_ns)` between the
    /// reference time and camera k's capture, which is the same image as camera k moved
    /// by the opposite: so camera k's model is shifted by that while `f` runs (its ROIs,
    /// triangulation and pixel fit all see the vehicle where it was when camera k
    /// captured it), and restored after.
    /// The vehicle's rotation in that time is modelled the same way, about the body's
    /// origin at the reference time, at the angular velocity of the same poses (at
    /// 1.5 rad/s and 17 ms a marker 0.17 m from the centre moves 4 mm).
    ///
    /// Without a recent velocity (no two recent poses), with
    /// [`TrackerConfig::compensate_skew`] off, with all times equal to `t_ns` (`None`: the
    /// camera gave no frame) or with `capture_ns` not one time per camera, `f` runs on
    /// the rig's cameras as they are.
    pub fn with_capture_times<R>(
        &mut self,
        t_ns: TimeNs,
        capture_ns: &[Option<TimeNs>],
        f: impl FnOnce(&mut Self) -> R,
    ) -> R {
        let skewed = capture_ns.len() == self.cameras.len()
            && capture_ns.iter().flatten().any(|&t| t != t_ns);
        let motion = if self.config.compensate_skew && skewed {
            self.skew_velocity(t_ns)
        } else {
            None
        };
        let (Some((v, w)), Some(&(t_last, last))) = (motion, self.history.last()) else {
            return f(self);
        };
        // The body's origin at the reference time (predicted), which the rotation turns
        // about.
        let c = last.translation.vector + v * t_ns.saturating_sub(t_last) as f64;
        let mut shifted = self.cameras.clone();
        for (cam, t) in shifted.iter_mut().zip(capture_ns) {
            if let Some(t) = *t {
                let dt = t as f64 - t_ns as f64;
                // The vehicle's motion from the reference time to this capture, in the
                // reference frame: x ↦ c + v·dt + exp(ω·dt)·(x − c). cam'(x) = cam(that):
                // the point where the vehicle has moved it to.
                let moved = Translation3::from(c + v * dt)
                    * kestrel_geometry::se3::so3_exp(&(w * dt))
                    * Translation3::from(-c);
                cam.cam_from_ref *= moved;
            }
        }
        std::mem::swap(&mut self.cameras, &mut shifted);
        let out = f(self);
        std::mem::swap(&mut self.cameras, &mut shifted);
        out
    }

    /// The search plan for camera `cam` from a predicted pose: each marker's projected
    /// centre and radius, or [`Search::Skip`] when it projects outside the image (by
    /// more than its radius) or behind the camera.
    fn plan_for(&mut self, cam: usize, ref_from_body: &Isometry3<f64>) {
        let camera = &self.cameras[cam];
        let k = camera.intrinsics;
        for m in 0..self.plan.len() {
            let centre = ref_from_body * self.body_points[m];
            self.plan[m] = match (
                camera.project(&centre),
                self.predicted_radius_px(cam, m, &centre),
            ) {
                (Some(px), Some(r)) => {
                    let inside = px.x >= -r
                        && px.y >= -r
                        && px.x <= k.width as f64 - 1.0 + r
                        && px.y <= k.height as f64 - 1.0 + r;
                    if inside {
                        Search::Known {
                            center_px: px,
                            radius_px: r,
                        }
                    } else {
                        Search::Skip
                    }
                }
                _ => Search::Skip,
            };
        }
    }

    /// [`Tracker::plan_for`] `ref_from_body`, skipping the markers `tri` triangulated
    /// with a view from camera `cam` (and, with `singles`, those it used as single
    /// views from it); returns whether any marker is left to search.
    fn plan_unused(
        &mut self,
        cam: usize,
        ref_from_body: &Isometry3<f64>,
        tri: &Triangulation,
        singles: bool,
    ) -> bool {
        self.plan_for(cam, ref_from_body);
        let mut any = false;
        for (m, plan) in self.plan.iter_mut().enumerate() {
            let used = tri
                .markers
                .iter()
                .zip(&tri.blobs)
                .any(|(mk, bl)| mk.marker == m && bl.iter().any(|(c, _)| *c == cam))
                || (singles
                    && tri
                        .single_views
                        .iter()
                        .any(|(sm, c, _)| *sm == m && *c == cam));
            if used {
                *plan = Search::Skip;
            }
            any |= matches!(plan, Search::Known { .. });
        }
        any
    }

    /// The image radius `f·R/depth` of marker `m` centred at `centre` (reference frame)
    /// in camera `cam`; `None` when the sphere is not in front of the camera.
    fn predicted_radius_px(&self, cam: usize, m: usize, centre: &Point3<f64>) -> Option<f64> {
        let camera = &self.cameras[cam];
        let depth = camera.depth_of(centre);
        let radius_m = self.marker_radii_m[m];
        (depth > radius_m)
            .then(|| camera.intrinsics.fx.max(camera.intrinsics.fy) * radius_m / depth)
    }

    /// Stage 1: detects the markers in each camera's image. With a recent pose, each
    /// camera searches only where the predicted pose puts each marker (and skips markers
    /// it cannot see); otherwise every image is searched in full. `None` means the camera
    /// has no usable image this frame (a corrupt file, a dropped frame).
    pub fn detect(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
    ) -> Result<Vec<Result<Detections, CameraMiss>>, TrackError> {
        let prediction = self.predict(t_ns);
        self.run_detectors(t_ns, images, prediction)
    }

    /// Stage 1 with no prediction and no history: every image searched in full, as a
    /// fresh tracker would. Used when a predicted search gave no pose (the vehicle
    /// jumped, frames were lost, it came back into view).
    pub fn detect_full(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
    ) -> Result<Vec<Result<Detections, CameraMiss>>, TrackError> {
        self.run_detectors(t_ns, images, None)
    }

    fn run_detectors(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
        prediction: Option<Isometry3<f64>>,
    ) -> Result<Vec<Result<Detections, CameraMiss>>, TrackError> {
        if images.len() != self.detectors.len() {
            return Err(TrackError::ImageCount {
                expected: self.detectors.len(),
                found: images.len(),
            });
        }
        self.predicted = prediction.is_some();
        let mut out = Vec::with_capacity(images.len());
        for (i, img) in images.iter().enumerate() {
            match &prediction {
                Some(p) => self.plan_for(i, p),
                None => self.plan.iter_mut().for_each(|s| *s = Search::Full),
            }
            let det = &mut self.detectors[i];
            out.push(match img {
                None => {
                    det.reset();
                    Err(CameraMiss::NoImage)
                }
                Some(img) => det
                    .process_with(img, t_ns, &self.plan, false)
                    .map(|mut d| {
                        d.camera = i;
                        d
                    })
                    .map_err(|e| {
                        det.reset();
                        CameraMiss::Detection(e)
                    }),
            });
        }
        Ok(out)
    }

    /// Stage 2: triangulates each marker seen by ≥ 2 cameras (correspondence by marker
    /// colour, checked by the reprojection residual).
    ///
    /// Each camera's chosen blob comes first; when those views disagree, the detectors'
    /// runner-up candidates from the last [`Tracker::detect`] call (same-colour
    /// lookalikes) are tried, and the most-viewed, lowest-residual consistent combination
    /// wins. Other consistent combinations are kept as alternates for the pose stage,
    /// which can tell a lookalike on the epipolar line by the body's geometry.
    pub fn triangulate(&self, detections: &[Result<Detections, CameraMiss>]) -> Triangulation {
        let mut tri = Triangulation::default();
        let exhaustive = TriangulationConfig {
            drop_inconsistent: false,
            ..self.config.triangulation
        };
        for marker in 0..self.body_points.len() {
            // Candidates per camera: the chosen blob first, then the runners-up.
            let cands: Vec<Vec<Blob2>> = detections
                .iter()
                .enumerate()
                .map(|(cam, d)| match d {
                    Ok(d) => blob_of(d, marker)
                        .into_iter()
                        .chain(
                            self.detectors[cam]
                                .alternates()
                                .iter()
                                .filter(|b| b.marker == marker),
                        )
                        .cloned()
                        .collect(),
                    Err(_) => Vec::new(),
                })
                .collect();
            // Whether camera `cam` has a chosen blob of this marker (then it is
            // `cands[cam][0]`, and everything after it is a runner-up).
            let has_primary: Vec<bool> = detections
                .iter()
                .map(|d| d.as_ref().is_ok_and(|d| blob_of(d, marker).is_some()))
                .collect();
            let primary: Vec<(usize, Blob2)> = cands
                .iter()
                .enumerate()
                .filter(|(cam, _)| has_primary[*cam])
                .filter_map(|(cam, c)| c.first().map(|b| (cam, b.clone())))
                .collect();
            let has_alternates = cands
                .iter()
                .zip(&has_primary)
                .any(|(c, &p)| c.len() > usize::from(p));
            if primary.is_empty() && !has_alternates {
                continue;
            }
            let mut chosen: Option<Hypothesis> = None;
            if primary.len() == 1 && !has_alternates {
                tri.rejected.push(MarkerRejection {
                    marker,
                    reason: format!("seen only by camera {:?}", self.camera_names[primary[0].0]),
                });
                tri.single_views
                    .push((marker, primary[0].0, primary[0].1.clone()));
                continue;
            }
            if primary.len() >= 2 {
                match self.hypothesis(marker, &primary, &self.config.triangulation) {
                    Ok((h, dropped)) => {
                        for (cam, why) in dropped {
                            tri.rejected.push(MarkerRejection {
                                marker,
                                reason: format!(
                                    "camera {:?} dropped: {why}",
                                    self.camera_names[cam]
                                ),
                            });
                        }
                        chosen = Some(h);
                    }
                    Err(e) => tri.rejected.push(MarkerRejection {
                        marker,
                        reason: e.to_string(),
                    }),
                }
            }
            // Every consistent combination that uses a runner-up somewhere.
            let mut others: Vec<Hypothesis> = Vec::new();
            if has_alternates {
                let mut pick = vec![0usize; cands.len()];
                'combos: loop {
                    let views: Vec<(usize, Blob2)> = pick
                        .iter()
                        .enumerate()
                        .filter_map(|(cam, &i)| cands[cam].get(i).map(|b| (cam, b.clone())))
                        .collect();
                    let uses_alternate = pick
                        .iter()
                        .zip(&cands)
                        .zip(&has_primary)
                        .any(|((&i, c), &p)| i >= usize::from(p) && i < c.len());
                    if views.len() >= 2
                        && uses_alternate
                        && let Ok((h, _)) = self.hypothesis(marker, &views, &exhaustive)
                    {
                        others.push(h);
                    }
                    // Next combination: each camera picks one candidate or none.
                    for (cam, i) in pick.iter_mut().enumerate() {
                        *i += 1;
                        if *i <= cands[cam].len() {
                            continue 'combos;
                        }
                        *i = 0;
                    }
                    break;
                }
                others.sort_by(|a, b| {
                    b.blobs
                        .len()
                        .cmp(&a.blobs.len())
                        .then(a.marker.residual_px.total_cmp(&b.marker.residual_px))
                });
                others.truncate(MAX_HYPOTHESES);
            }
            if chosen.is_none() && !others.is_empty() {
                let h = others.remove(0);
                tri.rejected.push(MarkerRejection {
                    marker,
                    reason: format!(
                        "used a runner-up blob in camera(s) {} instead",
                        h.cameras_differing_from(&primary, &self.camera_names)
                    ),
                });
                chosen = Some(h);
            }
            if chosen.is_none() {
                tri.inconsistent.push(marker);
                if let [(cam, b)] = primary.as_slice() {
                    tri.single_views.push((marker, *cam, b.clone()));
                }
            }
            if let Some(h) = chosen {
                tri.markers.push(h.marker);
                tri.blobs.push(h.blobs);
            }
            for h in others {
                tri.alternates.push((h.marker, h.blobs));
            }
        }
        tri
    }

    /// Where the centre of the ball seen as blob `b` by camera `cam` projects: the
    /// detector measures the centre of the ball's image, a conic whose centre lies
    /// farther from the principal point ([`Camera::sphere_centre_px`]; ≈ `r² / f · sin θ`,
    /// 0.02 px for a 5-px ball 25° off the axis). Triangulation and the pixel fit use
    /// this; an undistortion that fails leaves the blob's centre (and fails there).
    fn sphere_px(&self, cam: usize, b: &Blob2) -> Point2<f64> {
        self.cameras
            .get(cam)
            .and_then(|c| c.sphere_centre_px(b.center_px, b.radius_px).ok())
            .unwrap_or(b.center_px)
    }

    fn hypothesis(
        &self,
        marker: usize,
        views: &[(usize, Blob2)],
        config: &TriangulationConfig,
    ) -> Result<(Hypothesis, Vec<(usize, kestrel_geometry::DropReason)>), GeometryError> {
        let v: Vec<View<'_>> = views
            .iter()
            .map(|(cam, b)| View {
                camera: &self.cameras[*cam],
                center_px: self.sphere_px(*cam, b),
            })
            .collect();
        let t = kestrel_geometry::triangulate(&v, config)?;
        let dropped = t
            .dropped
            .iter()
            .map(|(i, why)| (views[*i].0, why.clone()))
            .collect();
        Ok((
            Hypothesis {
                marker: Marker3 {
                    marker,
                    point_in_ref_m: t.point_in_ref,
                    residual_px: t.rms_px,
                    cameras: t.views_used.iter().map(|&i| views[i].0).collect(),
                },
                blobs: t.views_used.iter().map(|&i| views[i].clone()).collect(),
            },
            dropped,
        ))
    }

    /// Stage 3: the body pose from the triangulated markers (Umeyama + helper point).
    /// When the fit is bad, the single change that fits best — leaving out one marker
    /// (when a marker can be spared) or replacing it by one of its alternates — is made
    /// and reported in `tri.rejected`; `tri.markers` is updated to what the pose used.
    /// The detectors then track the blobs that were used and search afresh for markers
    /// whose blobs proved inconsistent.
    pub fn solve_pose(
        &mut self,
        t_ns: TimeNs,
        tri: &mut Triangulation,
    ) -> Result<BodyPose, InvalidPose> {
        let result = self.fit_body(t_ns, tri);
        self.commit(t_ns, tri, &result);
        result
    }

    /// What [`Tracker::solve_pose`] keeps of a frame's result: the detectors track the
    /// blobs `tri` used (and search afresh for its inconsistent markers); a pose joins
    /// the history (replacing this frame's earlier one), no pose clears it.
    fn commit(
        &mut self,
        t_ns: TimeNs,
        tri: &Triangulation,
        result: &Result<BodyPose, InvalidPose>,
    ) {
        self.update_tracks(tri);
        match result {
            Ok(p) => {
                if self.history.last().is_some_and(|(t, _)| *t == t_ns) {
                    self.history.pop();
                }
                if self.history.len() == SKEW_VELOCITY_POSES {
                    self.history.remove(0);
                }
                self.history.push((t_ns, p.ref_from_body));
            }
            Err(_) => self.history.clear(),
        }
    }

    /// [`Tracker::fit_body_once`], then the radius check: a blob that the detector took
    /// for a whole ball but whose radius is well below the radius the pose predicts
    /// (`f·R/depth`) is a partly hidden ball with a biased centre; its view is dropped
    /// (the marker re-triangulated from its other views, or dropped) and the pose
    /// refitted.
    fn fit_body(&mut self, t_ns: TimeNs, tri: &mut Triangulation) -> Result<BodyPose, InvalidPose> {
        self.provisional = None;
        self.ambiguous.clear();
        self.from_prediction = false;
        for _ in 0..self.body_points.len() {
            let pose = self.fit_body_once(t_ns, tri)?;
            if !self.drop_small_views(&pose.ref_from_body, tri) {
                return Ok(pose);
            }
            self.provisional.get_or_insert(pose.ref_from_body);
        }
        self.fit_body_once(t_ns, tri)
    }

    /// Drops the views whose unrecovered blob is smaller than
    /// [`TrackerConfig::min_radius_ratio`] of the radius `ref_from_body` predicts;
    /// returns whether anything changed.
    fn drop_small_views(&self, ref_from_body: &Isometry3<f64>, tri: &mut Triangulation) -> bool {
        let mut changed = false;
        let mut k = 0;
        while k < tri.markers.len() {
            let m = tri.markers[k].marker;
            let centre = ref_from_body * self.body_points[m];
            let mut small: Vec<(usize, f64, f64)> = Vec::new();
            for (cam, b) in &tri.blobs[k] {
                let Some(expected) = self.predicted_radius_px(*cam, m, &centre) else {
                    continue;
                };
                if b.radius_px < self.config.min_radius_ratio * expected {
                    small.push((*cam, b.radius_px, expected));
                }
            }
            if small.is_empty() {
                k += 1;
                continue;
            }
            changed = true;
            for &(cam, got, expected) in &small {
                tri.rejected.push(MarkerRejection {
                    marker: m,
                    reason: format!(
                        "camera {:?}: blob radius {got:.1} px < {:.0} % of the {expected:.1} px \
                         the pose predicts (partly hidden, centre biased)",
                        self.camera_names[cam],
                        self.config.min_radius_ratio * 100.0
                    ),
                });
            }
            let rest: Vec<(usize, Blob2)> = tri.blobs[k]
                .iter()
                .filter(|(c, _)| !small.iter().any(|(s, _, _)| s == c))
                .cloned()
                .collect();
            match self.retriangulate(tri, k, m, rest) {
                None => k += 1,
                // The marker's other view is still a good view: the pixel fit can use it.
                Some(left) => {
                    for (c, b) in left {
                        tri.single_views.push((m, c, b));
                    }
                }
            }
        }
        changed
    }

    /// Triangulates entry `k` of `tri` (marker `m`) again from the views `rest`; with
    /// fewer than two views, or views that no longer agree, the entry is removed and its
    /// views are returned.
    fn retriangulate(
        &self,
        tri: &mut Triangulation,
        k: usize,
        m: usize,
        rest: Vec<(usize, Blob2)>,
    ) -> Option<Vec<(usize, Blob2)>> {
        let redone = (rest.len() >= 2)
            .then(|| self.hypothesis(m, &rest, &self.config.triangulation).ok())
            .flatten();
        match redone {
            Some((h, _)) => {
                tri.markers[k] = h.marker;
                tri.blobs[k] = h.blobs;
                None
            }
            None => {
                tri.markers.remove(k);
                tri.blobs.remove(k);
                Some(rest)
            }
        }
    }

    fn fit_body_once(
        &mut self,
        t_ns: TimeNs,
        tri: &mut Triangulation,
    ) -> Result<BodyPose, InvalidPose> {
        let n = self.body_points.len();
        let mut measured: Vec<Option<Point3<f64>>> = vec![None; n];
        for m in &tri.markers {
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
            if self.config.pixel_fit && found.len() == 2 {
                if let Some(init) = self.pose_from_two(t_ns, tri)? {
                    return self.pixel_pose(t_ns, tri, &init, 2);
                }
                if let Some((pose, redone)) = self.pose_from_two_dropping_one(t_ns, tri)? {
                    *tri = redone;
                    return Ok(pose);
                }
            }
            if self.config.pixel_fit
                && let Some((pose, redone)) = self.pose_from_prediction(t_ns, tri)
            {
                *tri = redone;
                self.from_prediction = true;
                return Ok(pose);
            }
            return Err(InvalidPose::TooFewMarkers { found });
        }
        let fit = |meas: &[Option<Point3<f64>>]| {
            kestrel_geometry::body_pose_from_markers(&self.body_points, meas)
                .map_err(|e| InvalidPose::Solver(e.to_string()))
        };
        let mut best = fit(&measured)?;
        let limit = self.config.max_fit_residual_m;
        if best.residual_m > limit {
            // Candidate changes: (marker, Some(alternate index) | None = leave it out).
            let mut candidate: Option<(usize, Option<usize>, kestrel_geometry::PoseFit)> = None;
            // Leaving out a marker seen partly hidden (a recovered blob: the least certain
            // centre) is preferred to leaving out a whole one, when both bring the fit
            // within the limit: with three markers left any fit is close, so the residual
            // alone can blame a good marker.
            let mut partial = vec![false; n];
            for (mk, blobs) in tri.markers.iter().zip(&tri.blobs) {
                if mk.marker < n {
                    partial[mk.marker] = blobs.iter().any(|(_, b)| b.recovered);
                }
            }
            let rank = |m: usize, alt: Option<usize>, f: &kestrel_geometry::PoseFit| {
                let partial_out = alt.is_none() && partial[m];
                (f.residual_m > limit, !partial_out, f.residual_m)
            };
            for m in 0..n {
                if measured[m].is_none() {
                    continue;
                }
                let alternates = tri
                    .alternates
                    .iter()
                    .enumerate()
                    .filter(|(_, (a, _))| a.marker == m)
                    .map(|(i, (a, _))| (Some(i), Some(a.point_in_ref_m)));
                let leave_out = (found.len() > 3).then_some((None, None));
                for (alt, point) in alternates.chain(leave_out) {
                    let mut m2 = measured.clone();
                    m2[m] = point;
                    let Ok(f) = fit(&m2) else { continue };
                    let better = candidate.as_ref().is_none_or(|(cm, calt, c)| {
                        rank(m, alt, &f).partial_cmp(&rank(*cm, *calt, c))
                            == Some(std::cmp::Ordering::Less)
                    });
                    if better {
                        candidate = Some((m, alt, f));
                    }
                }
            }
            if let Some((m, alt, f)) = candidate
                && f.residual_m <= limit
            {
                let k = tri.markers.iter().position(|x| x.marker == m);
                let why = match alt {
                    None => "does not fit the body",
                    Some(_) => "does not fit the body; a runner-up blob does",
                };
                tri.rejected.push(MarkerRejection {
                    marker: m,
                    reason: format!(
                        "{why} (RMS {:.1} mm before, {:.1} mm after)",
                        best.residual_m * 1e3,
                        f.residual_m * 1e3
                    ),
                });
                if let Some(k) = k {
                    match alt {
                        Some(i) => {
                            let (a, blobs) = tri.alternates[i].clone();
                            tri.markers[k] = a;
                            tri.blobs[k] = blobs;
                        }
                        None => {
                            tri.markers.remove(k);
                            tri.blobs.remove(k);
                            tri.inconsistent.push(m);
                        }
                    }
                }
                best = f;
            }
        }
        if self.config.pixel_fit
            && best.residual_m > limit
            && tri.markers.len() == 3
            && let Some((pose, redone)) = self.pose_from_pairs(t_ns, tri)?
        {
            *tri = redone;
            return Ok(pose);
        }
        if !self.config.pixel_fit {
            if best.residual_m > limit {
                return Err(InvalidPose::BadFit {
                    residual_m: best.residual_m,
                    limit_m: limit,
                });
            }
            return Ok(BodyPose {
                t_ns,
                ref_from_body: best.ref_from_body,
                residual_m: best.residual_m,
                markers_used: best.markers_used,
            });
        }
        // The 3-D residual is dominated by depth, which stereo measures worst; what the
        // cameras saw decides (views that do not fit are dropped there). A point fit
        // ten times over its limit gives the pixel fit no start worth refining.
        if best.residual_m > 10.0 * limit {
            return Err(InvalidPose::BadFit {
                residual_m: best.residual_m,
                limit_m: limit,
            });
        }
        match self.pixel_pose(t_ns, tri, &best.ref_from_body, 2) {
            Err(InvalidPose::Solver(_)) if best.residual_m > limit => Err(InvalidPose::BadFit {
                residual_m: best.residual_m,
                limit_m: limit,
            }),
            r => r,
        }
    }

    /// Three triangulated markers that do not fit the body, so one of them came from a
    /// wrong blob (a lookalike, a neighbour's colour) and, with three, none can be left
    /// out of the point fit. Each pair is taken as the two triangulated markers of
    /// [`Tracker::pose_from_two`], with the third marker's views — each alone, all, or
    /// none — as single views, then fitted to the pixels ([`Tracker::pixel_pose`]).
    /// Candidates that give a pose and differ by less than a wrong pose
    /// ([`SAME_POSE_M`], [`SAME_POSE_RAD`]) are one answer, and the one that keeps the
    /// most views wins; candidates farther apart make the frame ambiguous, an error,
    /// never a guess. Returns the pose and the triangulation it used (the third
    /// marker's views that it dropped are reported there as not fitting the body).
    fn pose_from_pairs(
        &mut self,
        t_ns: TimeNs,
        tri: &Triangulation,
    ) -> Result<Option<(BodyPose, Triangulation)>, InvalidPose> {
        let mut found: Vec<(BodyPose, Triangulation, usize)> = Vec::new();
        for k in 0..tri.markers.len() {
            let views = &tri.blobs[k];
            // Subsets of the third marker's views kept as single views: none, each
            // alone, and (with two or more) all of them.
            let mut subsets: Vec<Vec<(usize, Blob2)>> = vec![Vec::new()];
            subsets.extend(views.iter().map(|v| vec![v.clone()]));
            if views.len() >= 2 {
                subsets.push(views.clone());
            }
            for keep in subsets {
                let mut t2 = tri.clone();
                let m = t2.markers.remove(k).marker;
                t2.blobs.remove(k);
                t2.single_views
                    .extend(keep.iter().map(|(cam, b)| (m, *cam, b.clone())));
                found.extend(self.pose_of_subset(t_ns, t2));
            }
        }
        let candidates: Vec<(Isometry3<f64>, Triangulation)> = found
            .iter()
            .map(|(p, t, _)| (p.ref_from_body, t.clone()))
            .collect();
        let answer = one_answer(found, |dt, dr| {
            format!(
                "three triangulated markers do not fit the body, and leaving out one \
                 marker's views in turn gives poses {:.0} mm and {:.0}° apart",
                dt * 1e3,
                dr.to_degrees()
            )
        });
        if answer.is_err() {
            self.ambiguous = candidates;
        }
        let Some((pose, mut redone)) = answer? else {
            return Ok(None);
        };
        for (mk, views) in tri.markers.iter().zip(&tri.blobs) {
            let kept = |cam: usize| {
                redone
                    .blobs
                    .iter()
                    .flatten()
                    .any(|(c, b)| *c == cam && b.marker == mk.marker)
                    || redone
                        .single_views
                        .iter()
                        .any(|(m, c, _)| *m == mk.marker && *c == cam)
            };
            let lost: Vec<&str> = views
                .iter()
                .filter(|(cam, _)| !kept(*cam))
                .map(|(cam, _)| self.camera_names.get(*cam).map_or("?", String::as_str))
                .collect();
            if !lost.is_empty() && !redone.inconsistent.contains(&mk.marker) {
                redone.rejected.push(MarkerRejection {
                    marker: mk.marker,
                    reason: format!(
                        "three triangulated markers did not fit the body; its view(s) in \
                         camera(s) {lost:?} did not fit the other two and were dropped"
                    ),
                });
                redone.inconsistent.push(mk.marker);
            }
        }
        Ok(Some((pose, redone)))
    }

    /// Two triangulated markers whose single views give no pose together
    /// ([`Tracker::pose_from_two`] found no turn that fits them all), so one of them came
    /// from a wrong blob (a lookalike of its colour, or the marker in front of something
    /// of its own colour). With two or more single views, each is left out in turn and
    /// the rest tried as [`Tracker::pose_from_pairs`] tries its subsets: candidates less
    /// than a wrong pose apart ([`SAME_POSE_M`], [`SAME_POSE_RAD`]) are one answer (the
    /// one keeping the most views wins), candidates farther apart make the frame
    /// ambiguous, an error. The dropped view is reported as not fitting.
    fn pose_from_two_dropping_one(
        &self,
        t_ns: TimeNs,
        tri: &Triangulation,
    ) -> Result<Option<(BodyPose, Triangulation)>, InvalidPose> {
        if tri.single_views.len() < 2 {
            return Ok(None);
        }
        let mut found: Vec<(BodyPose, Triangulation, usize)> = Vec::new();
        for drop in 0..tri.single_views.len() {
            let mut t2 = tri.clone();
            t2.single_views.remove(drop);
            found.extend(self.pose_of_subset(t_ns, t2));
        }
        let Some((pose, mut redone)) = one_answer(found, |dt, dr| {
            format!(
                "two triangulated markers and single views that do not fit together; \
                 leaving out one single view in turn gives poses {:.0} mm and {:.0}° apart",
                dt * 1e3,
                dr.to_degrees()
            )
        })?
        else {
            return Ok(None);
        };
        for (m, cam, _) in &tri.single_views {
            let kept = redone
                .single_views
                .iter()
                .any(|(m2, c2, _)| m2 == m && c2 == cam);
            if !kept && !redone.inconsistent.contains(m) {
                redone.rejected.push(MarkerRejection {
                    marker: *m,
                    reason: format!(
                        "its single view in camera {:?} did not fit the two triangulated \
                         markers with the other single views and was dropped",
                        self.camera_names.get(*cam).map_or("?", String::as_str)
                    ),
                });
                redone.inconsistent.push(*m);
            }
        }
        Ok(Some((pose, redone)))
    }

    /// One candidate of [`Tracker::pose_from_pairs`] and
    /// [`Tracker::pose_from_two_dropping_one`]: `t2` (two triangulated markers and a
    /// subset of the views as single views, alternates dropped) posed by
    /// [`Tracker::pose_from_two`] and fitted to the pixels, with the triangulation the
    /// fit used and how many views it kept. `None` when the subset gives no pose; a
    /// subset that is ambiguous by itself says nothing either way.
    fn pose_of_subset(
        &self,
        t_ns: TimeNs,
        mut t2: Triangulation,
    ) -> Option<(BodyPose, Triangulation, usize)> {
        t2.alternates.clear();
        let init = self.pose_from_two(t_ns, &t2).ok()??;
        let pose = self.pixel_pose(t_ns, &mut t2, &init, 2).ok()?;
        let views_used = views_of(&t2);
        Some((pose, t2, views_used))
    }

    /// The last pose of an earlier frame, when it is at most [`PREDICTION_MAX_AGE_NS`]
    /// old, and the pose predicted for `t_ns` ([`Tracker::predict`]). An earlier frame's
    /// only: this frame's own first pose (before the refine pass) is no independent
    /// witness.
    fn recent_pose(&self, t_ns: TimeNs) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        let &(t_last, last) = self.last_two().iter().rev().find(|(t, _)| *t < t_ns)?;
        if t_ns - t_last > PREDICTION_MAX_AGE_NS {
            return None;
        }
        Some((last, self.predict(t_ns)?))
    }

    /// Fewer than three triangulated markers and no pose from two, while tracking: the
    /// pixel fit over every view, started at the pose the earlier frames predict
    /// ([`Tracker::predict`], the last pose at most [`PREDICTION_MAX_AGE_NS`] old). A
    /// camera that sees three or four markers while the other sees only one (the others
    /// hidden behind the hub, or lost on a background of their colour) still fixes the
    /// pose: its views fix the turn, the marker seen by both fixes the depth. Needs at
    /// least one triangulated marker that keeps both views, three markers and four views
    /// in all, and the answer must lie within [`PREDICTED_POSITION_M`] and
    /// [`PREDICTED_TURN_RAD`] of the prediction (a flip of the views of one camera, or
    /// a vehicle that jumped, lies beyond); `None` otherwise. Returns the pose and the
    /// triangulation it used.
    fn pose_from_prediction(
        &self,
        t_ns: TimeNs,
        tri: &Triangulation,
    ) -> Option<(BodyPose, Triangulation)> {
        if tri.markers.is_empty() {
            return None;
        }
        let (_, predicted) = self.recent_pose(t_ns)?;
        let obs = self.observations(tri);
        let mut markers: Vec<usize> = obs.iter().map(|o| o.marker).collect();
        markers.sort_unstable();
        markers.dedup();
        if markers.len() < 3 || obs.len() < 4 {
            return None;
        }
        let mut t2 = tri.clone();
        let pose = self.pixel_pose(t_ns, &mut t2, &predicted, 1).ok()?;
        let moved_m = (pose.ref_from_body.translation.vector - predicted.translation.vector).norm();
        let turned_rad = pose.ref_from_body.rotation.angle_to(&predicted.rotation);
        (moved_m <= PREDICTED_POSITION_M && turned_rad <= PREDICTED_TURN_RAD).then_some((pose, t2))
    }

    /// With exactly two triangulated markers: the pose from them and the single-camera
    /// views of the others ([`kestrel_geometry::pose_from_axis_and_views`]), or `None`
    /// when no other marker was seen. Two turns that both reproject within the limit are
    /// ambiguous, and an error — unless the tracker posed the vehicle within the last
    /// [`PREDICTION_MAX_AGE_NS`] and exactly one of the turns lies within
    /// [`PREDICTED_TURN_RAD`] of that pose's rotation: in flight, the turn it had.
    fn pose_from_two(
        &self,
        t_ns: TimeNs,
        tri: &Triangulation,
    ) -> Result<Option<Isometry3<f64>>, InvalidPose> {
        let Some(fits) = self.turn_fits(tri)? else {
            return Ok(None);
        };
        match fits.as_slice() {
            [] => Ok(None),
            [best, rest @ ..] => {
                if let Some(other) = rest.iter().find(|f| {
                    f.ref_from_body
                        .rotation
                        .angle_to(&best.ref_from_body.rotation)
                        > AMBIGUOUS_TURN_RAD
                        && !(f.rms_px > AMBIGUITY_RATIO * best.rms_px
                            && f.rms_px - best.rms_px > AMBIGUITY_MARGIN_PX)
                }) {
                    if let Some(pose) = self.turn_as_before(t_ns, &fits) {
                        return Ok(Some(pose));
                    }
                    return Err(InvalidPose::BadReprojection {
                        what: format!(
                            "two triangulated markers and single views allow two turns {:.0}° \
                             apart (RMS {:.2} and {:.2} px)",
                            other
                                .ref_from_body
                                .rotation
                                .angle_to(&best.ref_from_body.rotation)
                                .to_degrees(),
                            best.rms_px,
                            other.rms_px
                        ),
                    });
                }
                Ok(Some(best.ref_from_body))
            }
        }
    }

    /// With exactly two triangulated markers and single views of others: the turns about
    /// the line through the two that reproject every view within the limit, best first
    /// ([`kestrel_geometry::pose_from_axis_and_views`]); `None` without single views.
    fn turn_fits(
        &self,
        tri: &Triangulation,
    ) -> Result<Option<Vec<kestrel_geometry::ReprojectionFit>>, InvalidPose> {
        let (Some(a), Some(b)) = (tri.markers.first(), tri.markers.get(1)) else {
            return Ok(None);
        };
        let n = self.body_points.len();
        if a.marker >= n || b.marker >= n {
            return Ok(None);
        }
        let obs = self.observations(tri);
        if !obs.iter().any(|o| o.single) {
            return Ok(None);
        }
        let views: Vec<PixelObservation<'_>> = obs.iter().map(|o| o.view).collect();
        let fits = kestrel_geometry::pose_from_axis_and_views(
            (self.body_points[a.marker], self.body_points[b.marker]),
            (a.point_in_ref_m, b.point_in_ref_m),
            &views,
            POSE_ITERATIONS,
        )
        .map_err(|e| InvalidPose::Solver(e.to_string()))?;
        let limit = self.config.triangulation.max_residual_px;
        Ok(Some(
            fits.into_iter().filter(|f| f.worst().1 <= limit).collect(),
        ))
    }

    /// Of ambiguous turns `fits`, the one the last pose had: the fit nearest the rotation
    /// of an earlier frame's pose from the last [`PREDICTION_MAX_AGE_NS`], when it lies within
    /// [`PREDICTED_TURN_RAD`] of it, every fit that is another minimum (more than
    /// [`AMBIGUOUS_TURN_RAD`] from it) lies beyond that, and its position lies within
    /// [`PREDICTED_POSITION_M`] of the predicted one ([`Tracker::predict`]). Used in the
    /// full-search retry of a frame too: the history is kept for it.
    fn turn_as_before(
        &self,
        t_ns: TimeNs,
        fits: &[kestrel_geometry::ReprojectionFit],
    ) -> Option<Isometry3<f64>> {
        let (last, predicted) = self.recent_pose(t_ns)?;
        // The vehicle must be where the earlier poses put it: after a jump (lost
        // frames, a fresh entry into view) their rotation says nothing about this one.
        let near_prediction = |f: &kestrel_geometry::ReprojectionFit| {
            (f.ref_from_body.translation.vector - predicted.translation.vector).norm()
                <= PREDICTED_POSITION_M
        };
        let off = |f: &kestrel_geometry::ReprojectionFit| {
            f.ref_from_body.rotation.angle_to(&last.rotation)
        };
        let near = fits.iter().min_by(|a, b| off(a).total_cmp(&off(b)))?;
        let alone = fits.iter().all(|f| {
            f.ref_from_body
                .rotation
                .angle_to(&near.ref_from_body.rotation)
                <= AMBIGUOUS_TURN_RAD
                || off(f) > PREDICTED_TURN_RAD
        });
        (off(near) <= PREDICTED_TURN_RAD && alone && near_prediction(near))
            .then_some(near.ref_from_body)
    }

    /// Every view the pixel fit can use: the views of the triangulated markers, then the
    /// single-camera views.
    fn observations<'a>(&'a self, tri: &Triangulation) -> Vec<Obs<'a>> {
        let n = self.body_points.len();
        let mut obs = Vec::new();
        for (mk, blobs) in tri.markers.iter().zip(&tri.blobs) {
            for (cam, b) in blobs {
                if mk.marker < n && *cam < self.cameras.len() {
                    obs.push(Obs {
                        marker: mk.marker,
                        camera: *cam,
                        single: false,
                        sigma_px: b.center_sigma_px,
                        view: PixelObservation {
                            camera: &self.cameras[*cam],
                            point_in_body_m: self.body_points[mk.marker],
                            center_px: self.sphere_px(*cam, b),
                            weight: 1.0,
                        },
                    });
                }
            }
        }
        for (m, cam, b) in &tri.single_views {
            if *m < n && *cam < self.cameras.len() {
                obs.push(Obs {
                    marker: *m,
                    camera: *cam,
                    single: true,
                    sigma_px: b.center_sigma_px,
                    view: PixelObservation {
                        camera: &self.cameras[*cam],
                        point_in_body_m: self.body_points[*m],
                        center_px: self.sphere_px(*cam, b),
                        weight: 1.0,
                    },
                });
            }
        }
        weigh_views(&mut obs);
        obs
    }

    /// The pose fitted to the pixels from `init` with the Huber loss of [`HUBER_PX`]
    /// when every camera that gives views gives three or more (else least squares: a
    /// camera's only two views cannot spare one), then views farther than the limit from
    /// where the pose puts their marker are dropped one at a time, worst first (a
    /// triangulated marker left with one view becomes a single view), as long as three
    /// markers remain, `min_triangulated` of them still seen by two cameras; `tri` is
    /// updated to what the pose used.
    fn pixel_pose(
        &self,
        t_ns: TimeNs,
        tri: &mut Triangulation,
        init: &Isometry3<f64>,
        min_triangulated: usize,
    ) -> Result<BodyPose, InvalidPose> {
        let limit = self.config.triangulation.max_residual_px;
        let mut obs = self.observations(tri);
        let mut init = *init;
        let mut dropped = 0usize;
        let mut dropped_views: Vec<Obs<'_>> = Vec::new();
        loop {
            let views: Vec<PixelObservation<'_>> = obs.iter().map(|o| o.view).collect();
            // Each camera must keep a view to spare: down-weighting one of a camera's
            // only two views would leave the depth to the other camera alone.
            let spare = (0..self.cameras.len()).all(|c| {
                let n = obs.iter().filter(|o| o.camera == c).count();
                n == 0 || n >= 3
            });
            let fit = if spare {
                kestrel_geometry::refine_body_pose_robust(&views, &init, POSE_ITERATIONS, HUBER_PX)
            } else {
                kestrel_geometry::refine_body_pose(&views, &init, POSE_ITERATIONS)
            }
            .map_err(|e| InvalidPose::Solver(e.to_string()))?;
            // The view farthest over its gate (see `view_gate_px`).
            let (i, worst, gate) = fit
                .residuals_px
                .iter()
                .zip(&obs)
                .map(|(&r, o)| (r, view_gate_px(limit, o.view.weight)))
                .enumerate()
                .fold((0, 0.0, limit), |a, (k, (r, g))| {
                    if r / g > a.1 / a.2 { (k, r, g) } else { a }
                });
            let mut markers: Vec<usize> = obs.iter().map(|o| o.marker).collect();
            markers.sort_unstable();
            markers.dedup();
            if worst <= gate {
                let pose = fit.ref_from_body;
                for d in &dropped_views {
                    let off = d
                        .view
                        .camera
                        .project(&(pose * d.view.point_in_body_m))
                        .map_or(f64::INFINITY, |px| (px - d.view.center_px).norm());
                    let gate = view_gate_px(limit, d.view.weight);
                    tri.rejected.push(MarkerRejection {
                        marker: d.marker,
                        reason: format!(
                            "camera {:?}: {off:.1} px from where the pose puts it (limit \
                             {gate:.1} px); view dropped",
                            self.camera_names.get(d.camera).map_or("?", String::as_str)
                        ),
                    });
                }
                // Single views the pose used are no longer "rejected".
                tri.rejected.retain(|r| {
                    !(obs.iter().any(|o| o.single && o.marker == r.marker)
                        && !tri.markers.iter().any(|m| m.marker == r.marker)
                        && r.reason.starts_with("seen only by camera"))
                });
                let sq: f64 = tri
                    .markers
                    .iter()
                    .filter(|m| m.marker < self.body_points.len())
                    .map(|m| (pose * self.body_points[m.marker] - m.point_in_ref_m).norm_squared())
                    .sum();
                let residual_m = if tri.markers.is_empty() {
                    0.0
                } else {
                    (sq / tri.markers.len() as f64).sqrt()
                };
                return Ok(BodyPose {
                    t_ns,
                    ref_from_body: pose,
                    residual_m,
                    markers_used: markers,
                });
            }
            let bad = obs.remove(i);
            let name = |m: usize| self.marker_names.get(m).map_or("?", String::as_str);
            let cam_name = self
                .camera_names
                .get(bad.camera)
                .map_or("?", String::as_str);
            dropped += 1;
            let left = {
                let mut m: Vec<usize> = obs.iter().map(|o| o.marker).collect();
                m.sort_unstable();
                m.dedup();
                m.len()
            };
            // Markers still seen by two or more cameras (a view of `bad`'s marker may be
            // gone).
            let triangulated_left = tri
                .markers
                .iter()
                .filter(|m| {
                    obs.iter()
                        .filter(|o| !o.single && o.marker == m.marker)
                        .count()
                        >= 2
                })
                .count();
            if left < 3 || triangulated_left < min_triangulated || dropped > MAX_DROPPED_VIEWS {
                return Err(InvalidPose::BadReprojection {
                    what: format!(
                        "marker {:?} in camera {cam_name:?} is {worst:.1} px from where the \
                         pose puts it (limit {gate:.1} px) and no view can be spared",
                        name(bad.marker)
                    ),
                });
            }
            dropped_views.push(bad);
            if bad.single {
                tri.single_views
                    .retain(|(m, c, _)| !(*m == bad.marker && *c == bad.camera));
            } else if let Some(k) = tri.markers.iter().position(|m| m.marker == bad.marker) {
                let rest: Vec<(usize, Blob2)> = tri.blobs[k]
                    .iter()
                    .filter(|(c, _)| *c != bad.camera)
                    .cloned()
                    .collect();
                if let Some(left) = self.retriangulate(tri, k, bad.marker, rest) {
                    for (c, b) in left {
                        tri.single_views.push((bad.marker, c, b));
                    }
                    for o in obs.iter_mut().filter(|o| o.marker == bad.marker) {
                        o.single = true;
                    }
                }
            }
            init = fit.ref_from_body;
        }
    }

    /// Points every detector's ROI at the blobs the tracker used, and makes it search
    /// afresh for markers whose blobs were inconsistent.
    fn update_tracks(&mut self, tri: &Triangulation) {
        for blobs in &tri.blobs {
            for (cam, b) in blobs {
                if let Some(d) = self.detectors.get_mut(*cam) {
                    d.adopt(b);
                }
            }
        }
        for &m in &tri.inconsistent {
            for d in &mut self.detectors {
                d.forget(m);
            }
        }
    }

    /// When two triangulated markers and the single views of others allow two (or more)
    /// turns about the line through them that fit alike (the error "… allow two turns
    /// … apart"), looks again, in this frame, where each turn puts the markers that a
    /// camera gave no triangulated view of: every camera searches them as balls of the
    /// radius that turn predicts ([`Search::Known`]: a ball the full search turned down
    /// as not round is judged with that radius), then triangulates and solves. A turn
    /// is confirmed when its search adds views and gives a pose within a wrong pose
    /// (5 cm, 5°) of the turn itself; the frame takes that pose only when exactly one
    /// turn is confirmed (two confirmed, or none: the ambiguity stands, no guess).
    /// Likewise when three triangulated markers left the pose stage with disagreeing
    /// candidates (one of them from a wrong blob): each candidate looks again where it
    /// puts the markers it did not use, and the frame takes the one candidate whose
    /// search gives a pose within a wrong pose of it. [`Tracker::process`] runs it after
    /// the pose stage. Returns whether it took a pose.
    pub fn resolve_ambiguity(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
        detections: &mut Vec<Result<Detections, CameraMiss>>,
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
    ) -> bool {
        if images.len() != self.detectors.len() {
            return false;
        }
        let mut search = |det: &mut MarkerDetector, cam: usize, plan: &[Search]| {
            let img = images.get(cam).copied().flatten()?;
            det.process_with(&img, t_ns, plan, false).ok()
        };
        self.resolve_with(t_ns, detections, tri, pose, &mut search)
    }

    /// [`Tracker::resolve_ambiguity`] with the search of one camera by `search(detector,
    /// camera, plan)` (the camera's detector run on its image with the plan, or `None`).
    fn resolve_with(
        &mut self,
        t_ns: TimeNs,
        detections: &mut Vec<Result<Detections, CameraMiss>>,
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
        search: &mut CameraSearch<'_>,
    ) -> bool {
        if pose.is_ok() || detections.len() != self.detectors.len() {
            return false;
        }
        if !self.ambiguous.is_empty() {
            return self.resolve_pairs(t_ns, detections, tri, pose, search);
        }
        if tri.markers.len() != 2 {
            return false;
        }
        let Ok(Some(fits)) = self.turn_fits(tri) else {
            return false;
        };
        // One turn per minimum, best first.
        let mut turns: Vec<Isometry3<f64>> = Vec::new();
        for f in &fits {
            if turns
                .iter()
                .all(|t| t.rotation.angle_to(&f.ref_from_body.rotation) > AMBIGUOUS_TURN_RAD)
            {
                turns.push(f.ref_from_body);
            }
        }
        if turns.len() < 2 {
            return false;
        }
        // Confirmed only by adding views to the two markers' own.
        let min_views = views_of(tri) + 1;
        let candidates: Vec<(Isometry3<f64>, &Triangulation, usize)> =
            turns.iter().map(|t| (*t, &*tri, min_views)).collect();
        let Some((dets, t2)) = self.confirm_one(t_ns, detections, &candidates, false, search)
        else {
            return false;
        };
        self.take_confirmed(t_ns, (dets, t2), detections, tri, pose)
    }

    /// Of `candidates` (a pose, the triangulation it used, the views its confirmation
    /// must keep), the one confirmed: each looks again in every camera where it puts the
    /// markers it did not use there ([`Tracker::plan_unused`], with `singles` its single
    /// views counted as used), as balls of the radius it predicts, and is confirmed when
    /// those detections, triangulated and solved afresh, give a pose within a wrong pose
    /// (5 cm, 5°) of it that keeps at least its views. `None` unless exactly one is
    /// confirmed (two confirmed, or none: the ambiguity stands, no guess). The
    /// candidates' fits leave neither their provisional pose nor their ambiguity behind.
    fn confirm_one(
        &mut self,
        t_ns: TimeNs,
        detections: &[Result<Detections, CameraMiss>],
        candidates: &[(Isometry3<f64>, &Triangulation, usize)],
        singles: bool,
        search: &mut CameraSearch<'_>,
    ) -> Option<(Vec<Result<Detections, CameraMiss>>, Triangulation)> {
        let provisional = self.provisional;
        let mut confirmed: Vec<(Vec<Result<Detections, CameraMiss>>, Triangulation)> = Vec::new();
        for &(cand, used, min_views) in candidates {
            let mut dets = detections.to_vec();
            for cam in 0..dets.len() {
                let Some(Ok(d)) = dets.get_mut(cam) else {
                    continue;
                };
                if !self.plan_unused(cam, &cand, used, singles) {
                    continue;
                }
                if let Some(found) = search(&mut self.detectors[cam], cam, &self.plan) {
                    take_found(d, found);
                }
            }
            let mut t2 = self.triangulate(&dets);
            if let Ok(p) = self.fit_body(t_ns, &mut t2) {
                let (dt, dr) = kestrel_geometry::se3::pose_error(&p.ref_from_body, &cand);
                if views_of(&t2) >= min_views && dt <= SAME_POSE_M && dr <= SAME_POSE_RAD {
                    confirmed.push((dets, t2));
                }
            }
        }
        self.provisional = provisional;
        self.ambiguous.clear();
        if confirmed.len() != 1 {
            return None;
        }
        confirmed.pop()
    }

    /// The frame takes the detections and triangulation of a confirmed candidate and
    /// the pose solved from them; returns whether that gave a pose.
    fn take_confirmed(
        &mut self,
        t_ns: TimeNs,
        (dets, mut t2): (Vec<Result<Detections, CameraMiss>>, Triangulation),
        detections: &mut Vec<Result<Detections, CameraMiss>>,
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
    ) -> bool {
        *pose = self.solve_pose(t_ns, &mut t2);
        *detections = dets;
        *tri = t2;
        pose.is_ok()
    }

    /// After a pose from a *full* search (no prediction) — or a pose that fell apart
    /// because partly hidden views were dropped from it — searches again, in this frame,
    /// every marker the pose puts inside a camera's image that the pose did not use from
    /// that camera, as a ball of the radius the pose predicts ([`Search::Known`]: a
    /// partly hidden marker is fitted with that radius instead of being lost or biased),
    /// then triangulates and solves again. Returns whether it searched. After a
    /// predicted search the markers were already searched this way, so nothing is done.
    pub fn refine_with_pose(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
        detections: &mut [Result<Detections, CameraMiss>],
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
    ) -> bool {
        // The pose, or the one the radius check took apart (its depth is good enough
        // to predict where and how large the markers are).
        let ref_from_body = match (pose.as_ref(), self.provisional) {
            (Ok(p), _) => p.ref_from_body,
            (Err(_), Some(p)) => p,
            (Err(_), None) => return false,
        };
        if self.predicted || images.len() != self.detectors.len() {
            return false;
        }
        let mut searched = false;
        for (cam, img) in images.iter().enumerate() {
            let (Some(img), Some(Ok(d))) = (img, detections.get_mut(cam)) else {
                continue;
            };
            if !self.plan_unused(cam, &ref_from_body, tri, false) {
                continue;
            }
            searched = true;
            // The blobs the pose used stay (runners-up and suspects among them: this
            // search replaces the detector's alternates).
            for (mk, bl) in tri.markers.iter().zip(&tri.blobs) {
                if let Some((_, b)) = bl.iter().find(|(c, _)| *c == cam) {
                    d.blobs.retain(|x| x.marker != mk.marker);
                    d.blobs.push(b.clone());
                }
            }
            if let Ok(found) = self.detectors[cam].process_with(img, t_ns, &self.plan, false) {
                take_found(d, found);
            }
        }
        if searched {
            *tri = self.triangulate(detections);
            *pose = self.solve_pose(t_ns, tri);
        }
        searched
    }

    /// [`Tracker::resolve_with`] for three triangulated markers whose pairs gave poses
    /// that disagree ([`Tracker::pose_from_pairs`]: one marker came from a wrong blob, a
    /// lookalike or a runner-up, and which one the views alone cannot tell). Each
    /// distinct candidate looks again where it puts every marker that it did not use in
    /// a camera, as balls of the radius it predicts ([`Search::Known`]: the real ball
    /// the wrong blob stood in for, touching another, is judged with its radius); it is
    /// confirmed when the views found then, triangulated and solved afresh, give a pose
    /// within a wrong pose of it that keeps at least as many views as it did. The
    /// searches also replace the detectors' runner-ups, so a candidate that stood on a
    /// runner-up blob is not confirmed unless its search finds that blob again (the
    /// webcam accuracy table's frame 83: a yellow ball touching a red one, 2.9 px in
    /// radius, stood for by a runner-up; the two other candidates, 55 and 185 mm off,
    /// are not confirmed). The frame takes that pose only when exactly one candidate is
    /// confirmed.
    fn resolve_pairs(
        &mut self,
        t_ns: TimeNs,
        detections: &mut Vec<Result<Detections, CameraMiss>>,
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
        search: &mut CameraSearch<'_>,
    ) -> bool {
        let mut candidates = std::mem::take(&mut self.ambiguous);
        candidates.sort_by_key(|(_, t)| std::cmp::Reverse(views_of(t)));
        let mut distinct: Vec<(Isometry3<f64>, Triangulation)> = Vec::new();
        for (p, t) in candidates {
            let apart = |q: &Isometry3<f64>| {
                let (dt, dr) = kestrel_geometry::se3::pose_error(&p, q);
                dt > SAME_POSE_M || dr > SAME_POSE_RAD
            };
            if distinct.iter().all(|(q, _)| apart(q)) {
                distinct.push((p, t));
            }
        }
        if distinct.len() < 2 {
            return false;
        }
        let candidates: Vec<(Isometry3<f64>, &Triangulation, usize)> =
            distinct.iter().map(|(p, t)| (*p, t, views_of(t))).collect();
        let Some(found) = self.confirm_one(t_ns, detections, &candidates, true, search) else {
            return false;
        };
        self.take_confirmed(t_ns, found, detections, tri, pose)
    }

    /// After a pose from [`Tracker::pose_from_prediction`] (one triangulated marker):
    /// searches this frame again where that pose puts every marker, judging each blob
    /// as a full search would ([`Search::Near`]: no known radius, so a whole ball beside
    /// clutter that the known-radius fit refused is fitted as a circle, and a view the
    /// first pass took is measured afresh), then triangulates and solves again — what a
    /// full-frame retry finds, at the cost of a few regions of interest. The new pose
    /// replaces the first when it no longer needed the prediction or uses more markers;
    /// else the first stands. Returns whether it replaced it.
    fn look_again_near(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
        detections: &mut [Result<Detections, CameraMiss>],
        tri: &mut Triangulation,
        pose: &mut Result<BodyPose, InvalidPose>,
    ) -> bool {
        let Ok(first) = pose.as_ref() else {
            return false;
        };
        let ref_from_body = first.ref_from_body;
        if images.len() != self.detectors.len() {
            return false;
        }
        let mut dets = detections.to_vec();
        let mut searched = false;
        for (cam, img) in images.iter().enumerate() {
            let (Some(img), Some(Ok(d))) = (img, dets.get_mut(cam)) else {
                continue;
            };
            self.plan_for(cam, &ref_from_body);
            for plan in &mut self.plan {
                if let Search::Known {
                    center_px,
                    radius_px,
                } = *plan
                {
                    *plan = Search::Near {
                        center_px,
                        radius_px,
                    };
                }
            }
            searched = true;
            if let Ok(found) = self.detectors[cam].process_with(img, t_ns, &self.plan, false) {
                *d = found;
            }
        }
        if !searched {
            return false;
        }
        let used_before = first.markers_used.len();
        let mut t2 = self.triangulate(&dets);
        let fit = self.fit_body(t_ns, &mut t2);
        let better = fit
            .as_ref()
            .is_ok_and(|p| !self.from_prediction || p.markers_used.len() > used_before);
        if better {
            self.commit(t_ns, &t2, &fit);
            *tri = t2;
            *pose = fit;
            detections.clone_from_slice(&dets);
        } else {
            self.from_prediction = true;
            self.update_tracks(tri);
        }
        better
    }

    /// All three stages for one rig frame.
    pub fn process(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
    ) -> Result<TrackOutput, TrackError> {
        self.process_timed(t_ns, images, &mut NoClock)
            .map(|(out, _)| out)
    }

    /// [`Tracker::process_timed`] for a frame set whose cameras captured at
    /// `capture_ns` (one per camera, `None` for a camera without a frame) with the pose
    /// at `t_ns`: see [`Tracker::with_capture_times`].
    pub fn process_timed_at(
        &mut self,
        t_ns: TimeNs,
        capture_ns: &[Option<TimeNs>],
        images: &[Option<ImageView<'_>>],
        clock: &mut dyn StageClock,
    ) -> Result<(TrackOutput, TimedPass), TrackError> {
        self.with_capture_times(t_ns, capture_ns, |t| t.process_timed(t_ns, images, clock))
    }

    /// [`Tracker::process`] with stage times from `clock`: the predicted search; a full
    /// search when the prediction gave no pose; the refine pass where the pose puts
    /// markers it did not use. Also says whether the full search was needed.
    pub fn process_timed(
        &mut self,
        t_ns: TimeNs,
        images: &[Option<ImageView<'_>>],
        clock: &mut dyn StageClock,
    ) -> Result<(TrackOutput, TimedPass), TrackError> {
        let mut pass = TimedPass::default();
        let mut measured = true;
        let mut lap = |clock: &mut dyn StageClock, since: Option<u64>, into: &mut u64| match (
            since,
            clock.now_ns(),
        ) {
            (Some(a), Some(b)) => *into += b.saturating_sub(a),
            _ => measured = false,
        };
        let mut times = StageTimes::default();
        let t0 = clock.now_ns();
        let mut detections = self.detect(t_ns, images)?;
        lap(clock, t0, &mut times.detect_ns);
        let t1 = clock.now_ns();
        let mut tri = self.triangulate(&detections);
        lap(clock, t1, &mut times.triangulate_ns);
        let t2 = clock.now_ns();
        let mut pose = self.fit_body(t_ns, &mut tri);
        // The prediction found no pose: this frame is searched again in full below.
        // That pass's result is the frame's, so this one is not kept: the poses of the
        // frames before still tell ambiguous turns apart there
        // ([`Tracker::turn_as_before`], which checks that the vehicle is where they
        // predict), and the full search sets every detector's tracks afresh.
        let retry = pose.is_err() && self.predicted;
        if !retry {
            self.commit(t_ns, &tri, &pose);
        }
        lap(clock, t2, &mut times.pose_ns);
        if pose.is_ok() && self.from_prediction {
            // A pose from fewer than two triangulated markers, fitted from the
            // prediction: look again where it puts every marker.
            let t0 = clock.now_ns();
            self.look_again_near(t_ns, images, &mut detections, &mut tri, &mut pose);
            lap(clock, t0, &mut times.detect_ns);
        }
        if retry {
            pass.full_search_retry = true;
            let t0 = clock.now_ns();
            detections = self.detect_full(t_ns, images)?;
            lap(clock, t0, &mut times.detect_ns);
            let t1 = clock.now_ns();
            tri = self.triangulate(&detections);
            lap(clock, t1, &mut times.triangulate_ns);
            let t2 = clock.now_ns();
            pose = self.solve_pose(t_ns, &mut tri);
            lap(clock, t2, &mut times.pose_ns);
        }
        // A pose from a full search: look again where it puts the markers it did not use;
        // two turns, or pairs of triangulated markers, that fit alike: look again where
        // each puts them.
        let t3 = clock.now_ns();
        self.resolve_ambiguity(t_ns, images, &mut detections, &mut tri, &mut pose);
        self.refine_with_pose(t_ns, images, &mut detections, &mut tri, &mut pose);
        lap(clock, t3, &mut times.detect_ns);
        pass.stage_times = measured.then_some(times);
        Ok((
            TrackOutput {
                t_ns,
                detections,
                markers: tri.markers,
                used_blobs: tri.blobs,
                rejected: tri.rejected,
                pose,
            },
            pass,
        ))
    }
}

/// One camera's search in [`Tracker::resolve_ambiguity`]: `(detector, camera, plan)` →
/// what the detector finds on the camera's image with that plan (`None`: no image).
/// Views a triangulation uses: every camera's view of each triangulated marker, and
/// its single views.
fn views_of(t: &Triangulation) -> usize {
    t.blobs.iter().map(Vec::len).sum::<usize>() + t.single_views.len()
}

/// Puts the blobs of `found` (a camera searched again) into that camera's detections
/// `d` in place of the blobs of the same markers, in marker order.
fn take_found(d: &mut Detections, found: Detections) {
    for b in found.blobs {
        d.blobs.retain(|x| x.marker != b.marker);
        d.blobs.push(b);
    }
    d.blobs.sort_by_key(|b| b.marker);
}

type CameraSearch<'s> = dyn FnMut(&mut MarkerDetector, usize, &[Search]) -> Option<Detections> + 's;

/// Of candidate poses (each with the triangulation it used and how many views it kept),
/// the answer: the one keeping the most views (among equals, the closest fit of the
/// triangulated points), when every candidate lies within a wrong pose
/// ([`SAME_POSE_M`], [`SAME_POSE_RAD`]) of it; `None` without candidates; an error
/// (`what` given the distance in metres and radians to the farthest-off candidate
/// found first) when they disagree: ambiguous, never a guess.
fn one_answer(
    mut found: Vec<(BodyPose, Triangulation, usize)>,
    what: impl Fn(f64, f64) -> String,
) -> Result<Option<(BodyPose, Triangulation)>, InvalidPose> {
    let Some(best) = (0..found.len()).max_by(|&i, &j| {
        (found[i].2, -found[i].0.residual_m)
            .partial_cmp(&(found[j].2, -found[j].0.residual_m))
            .unwrap_or(std::cmp::Ordering::Equal)
    }) else {
        return Ok(None);
    };
    let reference = found[best].0.ref_from_body;
    if let Some((dt, dr)) = found
        .iter()
        .map(|(p, ..)| kestrel_geometry::se3::pose_error(&p.ref_from_body, &reference))
        .find(|&(dt, dr)| dt > SAME_POSE_M || dr > SAME_POSE_RAD)
    {
        return Err(InvalidPose::BadReprojection { what: what(dt, dr) });
    }
    let (pose, redone, _) = found.swap_remove(best);
    Ok(Some((pose, redone)))
}

/// How [`Tracker::process_timed`] went.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimedPass {
    /// Whether the prediction gave no pose and the frame was searched again in full.
    pub full_search_retry: bool,
    /// Stage times, when the clock measures.
    pub stage_times: Option<StageTimes>,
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
