//! N-view triangulation (paper §III-B) with nonlinear refinement and a correspondence
//! check.
//!
//! # Linear method
//!
//! For each view `i` with pose `cam_from_ref = [R | t]` and the observed pixel turned into
//! *undistorted normalized* coordinates `(x, y)`, the projection `λ·(x, y, 1)ᵀ = [R|t]·X`
//! gives the paper's two rows (eqs. 3–4) `x·π³ᵀ − π¹ᵀ` and `y·π³ᵀ − π²ᵀ`, where `πʲᵀ` are
//! the rows of `Π = [R | t]`. Stacking `2N` rows gives `M X = 0`; the least-squares
//! solution is the eigenvector of `MᵀM` (4×4, symmetric) with the smallest eigenvalue,
//! normalised so its last coordinate is 1.
//!
//! The paper writes `Π = K[R | t]` on undistorted *pixels*. On normalized coordinates
//! the rows are those rows left-multiplied by `K⁻¹` — the same constraints, the same
//! exact solution — but all entries are O(1) instead of mixing O(1) and O(fx ≈ 500),
//! so `MᵀM` is far better conditioned. Distortion must be removed first because the
//! linear constraints hold only for an ideal pinhole.
//!
//! # Refinement
//!
//! Levenberg–Marquardt on the reprojection error in *distorted pixel* space (where the
//! detector's noise lives), with the analytic Jacobian of [`Camera::project_with_jacobian`].
//!
//! # Correspondence check
//!
//! A view's residual is `|project(X) − pixel|` in pixels. If the largest residual exceeds
//! [`TriangulationConfig::max_residual_px`] (or the point lies behind a camera that saw
//! it) and at least 3 views remain, the view whose removal leaves the most consistent
//! solution (smallest largest residual, leave-one-out) is dropped with its reason and the
//! check repeats; with 2 views left the call fails with
//! [`GeometryError::InconsistentCorrespondence`] (or [`GeometryError::PointBehindCamera`]),
//! which carries what was dropped. Note that a wrong correspondence whose pixel lies on
//! (or near) the epipolar line of the true one cannot be detected from two views by any
//! test.

use nalgebra::{Matrix3, Matrix4, Point2, Point3, SymmetricEigen, Vector3, Vector4};

use crate::{Camera, DropReason, GeometryError, MIN_DEPTH_M};

/// One observation of a point: a camera and the distorted pixel where it saw the point.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The camera.
    pub camera: &'a Camera,
    /// Distorted pixel `(u, v)` (a detected centre).
    pub center_px: Point2<f64>,
}

/// Triangulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulationConfig {
    /// Largest per-view reprojection residual (pixels) a correct correspondence may show.
    ///
    /// Default 2.0 px: a true correspondence's residual is made of detector centre noise
    /// (≈ 0.1–0.3 px for unoccluded markers), calibration error (webcam reprojection RMS
    /// typically 0.2–0.5 px) and inter-camera timing of a moving vehicle (≲ 1 px at
    /// 15 FPS sync) — together comfortably under 2 px. A wrong correspondence (another
    /// marker, ≥ 0.2 m away at 2–4 m, fx ≈ 554 px) is ≥ 25 px off in the image; unless
    /// that offset runs along the epipolar line its residual is many pixels.
    pub max_residual_px: f64,
    /// Whether to refine the linear solution by Levenberg–Marquardt.
    pub refine: bool,
    /// Maximum Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// Whether to drop inconsistent views when ≥ 3 are available (else fail at once).
    pub drop_inconsistent: bool,
}

impl Default for TriangulationConfig {
    fn default() -> Self {
        TriangulationConfig {
            max_residual_px: 2.0,
            refine: true,
            max_iterations: 20,
            drop_inconsistent: true,
        }
    }
}

/// A triangulated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulated {
    /// The point in the reference frame, metres.
    pub point_in_ref: Point3<f64>,
    /// Reprojection residual of each view used (same order as `views_used`), pixels.
    pub residuals_px: Vec<f64>,
    /// RMS of `residuals_px`, pixels.
    pub rms_px: f64,
    /// Indices (into the input views) of the views used, ascending.
    pub views_used: Vec<usize>,
    /// Views dropped, with the reason, in the order they were dropped.
    pub dropped: Vec<(usize, DropReason)>,
}

impl Triangulated {
    /// The boundary type for marker `marker`; `camera_of_view[i]` is the rig camera index
    /// of input view `i` (so `Marker3::cameras` lists rig cameras, not view slots).
    /// View slots without an entry in `camera_of_view` are left out of `cameras`.
    pub fn to_marker3(&self, marker: usize, camera_of_view: &[usize]) -> kestrel_types::Marker3 {
        kestrel_types::Marker3 {
            marker,
            point_in_ref_m: self.point_in_ref,
            residual_px: self.rms_px,
            cameras: self
                .views_used
                .iter()
                .filter_map(|&v| camera_of_view.get(v).copied())
                .collect(),
        }
    }
}

/// The paper's linear triangulation on undistorted normalized coordinates, for
/// `N ≥ 2` views: `cam_from_ref[i]` and `xy_undist[i]` belong together.
pub fn triangulate_linear_normalized(
    cams_from_ref: &[nalgebra::Isometry3<f64>],
    xy_undist: &[Point2<f64>],
) -> Result<Point3<f64>, GeometryError> {
    if cams_from_ref.len() != xy_undist.len() {
        return Err(GeometryError::LengthMismatch {
            what: "triangulate: camera poses vs observations",
            expected: cams_from_ref.len(),
            found: xy_undist.len(),
        });
    }
    if cams_from_ref.len() < 2 {
        return Err(GeometryError::TooFewViews {
            found: cams_from_ref.len(),
            needed: 2,
        });
    }
    let mut mtm = Matrix4::<f64>::zeros();
    for (pose, xy) in cams_from_ref.iter().zip(xy_undist) {
        if !xy.x.is_finite() || !xy.y.is_finite() {
            return Err(GeometryError::NonFinite {
                what: "normalized observation",
            });
        }
        let r: Matrix3<f64> = pose.rotation.to_rotation_matrix().into_inner();
        let t = pose.translation.vector;
        let row = |k: usize| Vector4::new(r[(k, 0)], r[(k, 1)], r[(k, 2)], t[k]);
        let (p1, p2, p3) = (row(0), row(1), row(2));
        let a = p3 * xy.x - p1;
        let b = p3 * xy.y - p2;
        mtm += a * a.transpose() + b * b.transpose();
    }
    let eig = SymmetricEigen::new(mtm);
    let mut k_min = 0;
    for k in 1..4 {
        if eig.eigenvalues[k] < eig.eigenvalues[k_min] {
            k_min = k;
        }
    }
    let v = eig.eigenvectors.column(k_min).normalize();
    // |w| ≤ 1e-10 ⇔ the point is ≥ 1e10 × (unit) from the origin: at infinity for any rig.
    if v[3].is_nan() || v[3].abs() <= 1e-10 {
        return Err(GeometryError::PointAtInfinity { w: v[3] });
    }
    Ok(Point3::new(v[0] / v[3], v[1] / v[3], v[2] / v[3]))
}

/// The linear solution for views given as distorted pixels (undistorts each first).
pub fn triangulate_linear(views: &[View<'_>]) -> Result<Point3<f64>, GeometryError> {
    let mut poses = Vec::with_capacity(views.len());
    let mut xys = Vec::with_capacity(views.len());
    for v in views {
        poses.push(v.camera.cam_from_ref);
        xys.push(v.camera.undistort_pixel(v.center_px)?);
    }
    triangulate_linear_normalized(&poses, &xys)
}

const STEP_TOL: f64 = 1e-12;
const COST_REL_TOL: f64 = 1e-10;

fn reprojection_cost(views: &[View<'_>], idx: &[usize], p: &Point3<f64>) -> Option<f64> {
    let mut cost = 0.0;
    for &i in idx {
        let px = views[i].camera.project(p)?;
        cost += (px - views[i].center_px).norm_squared();
    }
    Some(cost)
}

/// Levenberg–Marquardt refinement of `initial` on the reprojection error (distorted
/// pixels) of the views `idx`. Never moves the point behind a camera; returns the best
/// point found.
pub fn refine_point(
    views: &[View<'_>],
    idx: &[usize],
    initial: Point3<f64>,
    max_iterations: usize,
) -> Point3<f64> {
    let Some(mut cost) = reprojection_cost(views, idx, &initial) else {
        return initial;
    };
    let mut p = initial;
    let mut lambda = 1e-6;
    for _ in 0..max_iterations {
        let mut h = Matrix3::<f64>::zeros();
        let mut g = Vector3::<f64>::zeros();
        for &i in idx {
            let Some((px, j)) = views[i].camera.project_with_jacobian(&p) else {
                return p;
            };
            let r = px - views[i].center_px;
            h += j.transpose() * j;
            g += j.transpose() * r;
        }
        let mut accepted = false;
        for _ in 0..10 {
            let mut a = h;
            for k in 0..3 {
                a[(k, k)] += lambda * h[(k, k)].max(1e-12);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-g))) else {
                lambda *= 10.0;
                continue;
            };
            // Converged when the step is below 1e-12 of the point's scale (picometres at a
            // few metres: three orders under the 1e-9 m this module promises).
            if step.norm() <= STEP_TOL * (1.0 + p.coords.norm()) {
                return p;
            }
            let cand = p + step;
            match reprojection_cost(views, idx, &cand) {
                Some(c) if c < cost => {
                    // ... or when the cost stopped decreasing (relative 1e-10).
                    let converged = cost - c <= COST_REL_TOL * cost;
                    p = cand;
                    cost = c;
                    lambda = (lambda * 0.1).max(1e-12);
                    accepted = true;
                    if converged {
                        return p;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !accepted {
            break;
        }
    }
    p
}

/// A solution on a subset of views, with per-view residuals (`∞` where the point is
/// behind that camera).
#[derive(Debug, Clone)]
struct Solution {
    point: Point3<f64>,
    residuals: Vec<f64>,
    behind: Option<(usize, f64)>,
}

impl Solution {
    fn max_residual(&self) -> (usize, f64) {
        let mut worst = (0, 0.0);
        for (k, &r) in self.residuals.iter().enumerate() {
            if r > worst.1 || (r.is_infinite() && worst.1.is_finite()) {
                worst = (k, r);
            }
        }
        worst
    }
    fn rms(&self) -> f64 {
        let n = self.residuals.len().max(1) as f64;
        (self.residuals.iter().map(|r| r * r).sum::<f64>() / n).sqrt()
    }
    fn is_good(&self, limit: f64) -> bool {
        self.behind.is_none() && self.max_residual().1 <= limit
    }
}

fn solve_subset(
    views: &[View<'_>],
    xy: &[Option<Point2<f64>>],
    idx: &[usize],
    cfg: &TriangulationConfig,
) -> Result<Solution, GeometryError> {
    let mut poses = Vec::with_capacity(idx.len());
    let mut obs = Vec::with_capacity(idx.len());
    for &i in idx {
        poses.push(views[i].camera.cam_from_ref);
        obs.push(xy[i].ok_or(GeometryError::NonFinite {
            what: "undistorted observation",
        })?);
    }
    let mut point = triangulate_linear_normalized(&poses, &obs)?;
    let in_front = |p: &Point3<f64>| {
        idx.iter()
            .all(|&i| views[i].camera.depth_of(p) > MIN_DEPTH_M)
    };
    if cfg.refine && in_front(&point) {
        point = refine_point(views, idx, point, cfg.max_iterations);
    }
    let mut behind = None;
    let mut residuals = Vec::with_capacity(idx.len());
    for &i in idx {
        let depth = views[i].camera.depth_of(&point);
        match views[i].camera.project(&point) {
            Some(px) if depth > MIN_DEPTH_M => residuals.push((px - views[i].center_px).norm()),
            _ => {
                if behind.is_none() {
                    behind = Some((i, depth));
                }
                residuals.push(f64::INFINITY);
            }
        }
    }
    Ok(Solution {
        point,
        residuals,
        behind,
    })
}

/// Triangulates one point seen in `N ≥ 2` views (linear method, refinement, correspondence
/// check; see the module docs).
pub fn triangulate(
    views: &[View<'_>],
    config: &TriangulationConfig,
) -> Result<Triangulated, GeometryError> {
    if views.len() < 2 {
        return Err(GeometryError::TooFewViews {
            found: views.len(),
            needed: 2,
        });
    }
    let mut dropped: Vec<(usize, DropReason)> = Vec::new();
    let mut xy: Vec<Option<Point2<f64>>> = Vec::with_capacity(views.len());
    let mut first_undistort_error = None;
    for v in views {
        match v.camera.undistort_pixel(v.center_px) {
            Ok(p) => xy.push(Some(p)),
            Err(e) => {
                first_undistort_error.get_or_insert(e);
                xy.push(None);
            }
        }
    }
    let mut active: Vec<usize> = (0..views.len()).filter(|&i| xy[i].is_some()).collect();
    if active.len() < views.len() {
        if let Some(e) = first_undistort_error
            && (active.len() < 2 || !config.drop_inconsistent)
        {
            return Err(e);
        }
        for (i, obs) in xy.iter().enumerate() {
            if obs.is_none() {
                dropped.push((i, DropReason::UndistortionFailed));
            }
        }
    }

    let limit = config.max_residual_px;
    let mut current = solve_subset(views, &xy, &active, config);
    loop {
        if let Ok(sol) = &current
            && sol.is_good(limit)
        {
            let rms_px = sol.rms();
            return Ok(Triangulated {
                point_in_ref: sol.point,
                residuals_px: sol.residuals.clone(),
                rms_px,
                views_used: active,
                dropped,
            });
        }
        if active.len() < 3 || !config.drop_inconsistent {
            return Err(failure(current, &active, limit, dropped));
        }
        // Leave one out: keep the subset whose solution is most consistent.
        let mut best: Option<(usize, Solution)> = None;
        for k in 0..active.len() {
            let subset: Vec<usize> = active
                .iter()
                .enumerate()
                .filter_map(|(j, &i)| (j != k).then_some(i))
                .collect();
            let Ok(cand) = solve_subset(views, &xy, &subset, config) else {
                continue;
            };
            let key = |s: &Solution| (s.behind.is_some(), s.max_residual().1);
            if best.as_ref().is_none_or(|(_, b)| key(&cand) < key(b)) {
                best = Some((k, cand));
            }
        }
        let Some((k, cand)) = best else {
            return Err(failure(current, &active, limit, dropped));
        };
        let reason = match &current {
            Ok(sol) if sol.residuals[k].is_infinite() => DropReason::BehindCamera,
            Ok(sol) => DropReason::InconsistentResidual {
                max_residual_px: sol.max_residual().1,
                residual_px: sol.residuals[k],
            },
            Err(_) => DropReason::NoSolutionWithView,
        };
        dropped.push((active[k], reason));
        active.remove(k);
        current = Ok(cand);
    }
}

/// The error for a solution (or a failed solve) that did not pass the check.
fn failure(
    current: Result<Solution, GeometryError>,
    active: &[usize],
    limit_px: f64,
    dropped: Vec<(usize, DropReason)>,
) -> GeometryError {
    let sol = match current {
        Ok(sol) => sol,
        Err(e) => return e,
    };
    if let Some((view, depth_m)) = sol.behind {
        return GeometryError::PointBehindCamera { view, depth_m };
    }
    let (k, max_residual_px) = sol.max_residual();
    GeometryError::InconsistentCorrespondence {
        rms_px: sol.rms(),
        max_residual_px,
        worst_view: active[k],
        limit_px,
        views: active.len(),
        dropped,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::cameras_from_rig;
    use crate::rigs::{PAPER_HFOV_DEG, paper_rig, paper_rig_convergence_point, vga_intrinsics};
    use crate::testutil::{prop_config, random_rotation};
    use kestrel_types::Intrinsics;
    use kestrel_types::rng::Rng;
    use nalgebra::{Isometry3, Vector2, Vector3};
    use proptest::prelude::*;

    fn intr500() -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
            distortion: [0.0; 5],
        }
    }

    /// Camera 0 at the origin, camera 1 at ref (1, 0, 0), both looking along +z.
    fn parallel_pair() -> [Camera; 2] {
        [
            Camera::from_parts(intr500(), Isometry3::identity()),
            Camera::from_parts(intr500(), Isometry3::translation(-1.0, 0.0, 0.0)),
        ]
    }

    #[test]
    fn triangulates_hand_computed_pixels() {
        // Point (0.5, 0.2, 4): camera 0 sees xy = (0.125, 0.05) → (382.5, 265);
        // camera 1 sees (−0.5, 0.2, 4) → xy = (−0.125, 0.05) → (257.5, 265).
        let cams = parallel_pair();
        let views = [
            View {
                camera: &cams[0],
                center_px: Point2::new(382.5, 265.0),
            },
            View {
                camera: &cams[1],
                center_px: Point2::new(257.5, 265.0),
            },
        ];
        let lin = triangulate_linear(&views).unwrap();
        assert!((lin - Point3::new(0.5, 0.2, 4.0)).norm() < 1e-12);
        let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
        assert!((t.point_in_ref - Point3::new(0.5, 0.2, 4.0)).norm() < 1e-12);
        assert_eq!(t.views_used, vec![0, 1]);
        assert!(t.dropped.is_empty());
        assert!(t.rms_px < 1e-9);
    }

    #[test]
    fn residual_of_a_vertical_offset_splits_between_views() {
        // Shift camera 1's pixel by 1 px in v: the best point puts the two images 0.5 px
        // from each observation (symmetric rig, same depth): residuals ≈ 0.5 px each.
        let cams = parallel_pair();
        let views = [
            View {
                camera: &cams[0],
                center_px: Point2::new(382.5, 265.0),
            },
            View {
                camera: &cams[1],
                center_px: Point2::new(257.5, 266.0),
            },
        ];
        let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
        for r in &t.residuals_px {
            assert!((r - 0.5).abs() < 1e-6, "{r}");
        }
        assert!((t.rms_px - 0.5).abs() < 1e-6);
    }

    #[test]
    fn parallel_rays_are_a_point_at_infinity() {
        let cams = parallel_pair();
        let views = [
            View {
                camera: &cams[0],
                center_px: Point2::new(320.0, 240.0),
            },
            View {
                camera: &cams[1],
                center_px: Point2::new(320.0, 240.0),
            },
        ];
        let e = triangulate(&views, &TriangulationConfig::default()).unwrap_err();
        assert!(matches!(e, GeometryError::PointAtInfinity { .. }), "{e}");
    }

    #[test]
    fn point_behind_the_cameras_is_rejected() {
        // The lines through these pixels meet at (0.5, 0, −4), behind both cameras.
        let cams = parallel_pair();
        let views = [
            View {
                camera: &cams[0],
                center_px: Point2::new(257.5, 240.0),
            },
            View {
                camera: &cams[1],
                center_px: Point2::new(382.5, 240.0),
            },
        ];
        let e = triangulate(&views, &TriangulationConfig::default()).unwrap_err();
        assert!(matches!(e, GeometryError::PointBehindCamera { .. }), "{e}");
    }

    #[test]
    fn too_few_views() {
        let cams = parallel_pair();
        let views = [View {
            camera: &cams[0],
            center_px: Point2::new(300.0, 200.0),
        }];
        assert!(matches!(
            triangulate(&views, &TriangulationConfig::default()),
            Err(GeometryError::TooFewViews {
                found: 1,
                needed: 2
            })
        ));
    }

    /// Two markers of a quadcopter at 3 m in front of the paper rig: front (x + 0.2 m) and
    /// left (y − 0.2 m in the reference frame, i.e. 0.2 m *up*, off the epipolar lines).
    fn two_markers() -> (Point3<f64>, Point3<f64>) {
        let c = paper_rig_convergence_point();
        (
            c + Vector3::new(0.2, 0.0, 0.0),
            c + Vector3::new(0.0, -0.2, 0.0),
        )
    }

    #[test]
    fn mismatched_correspondence_is_rejected_with_reason() {
        let cams = cameras_from_rig(&paper_rig());
        let (a, b) = two_markers();
        let views = [
            View {
                camera: &cams[0],
                center_px: cams[0].project(&a).unwrap(),
            },
            // Camera 1 reports marker B's pixel for marker A.
            View {
                camera: &cams[1],
                center_px: cams[1].project(&b).unwrap(),
            },
        ];
        let e = triangulate(&views, &TriangulationConfig::default()).unwrap_err();
        match e {
            GeometryError::InconsistentCorrespondence {
                rms_px,
                max_residual_px,
                views,
                ..
            } => {
                // B is 0.2 m above/beside A at ≈ 2.7 m: ≈ 40 px apart, mostly across the
                // (horizontal-ish) epipolar line; the residual must far exceed 2 px.
                assert!(rms_px > 5.0 && max_residual_px > 5.0, "{rms_px}");
                assert_eq!(views, 2);
            }
            other => panic!("expected InconsistentCorrespondence, got {other}"),
        }
    }

    #[test]
    fn mismatched_view_among_three_is_dropped() {
        let mut cams = cameras_from_rig(&paper_rig());
        // A third camera above the rig, looking down at the convergence point.
        let target = paper_rig_convergence_point();
        let c2 = Camera::look_at(
            vga_intrinsics(PAPER_HFOV_DEG),
            &Point3::new(0.7, -1.5, 0.5),
            &target,
            &Vector3::new(0.0, 0.0, -1.0),
        )
        .unwrap();
        cams.push(c2);
        let (a, b) = two_markers();
        for bad in 0..3 {
            let views: Vec<View> = (0..3)
                .map(|i| View {
                    camera: &cams[i],
                    center_px: cams[i].project(if i == bad { &b } else { &a }).unwrap(),
                })
                .collect();
            let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
            assert_eq!(t.dropped.len(), 1, "bad view {bad}: {:?}", t.dropped);
            assert_eq!(t.dropped[0].0, bad);
            assert!(matches!(
                t.dropped[0].1,
                DropReason::InconsistentResidual { max_residual_px, .. } if max_residual_px > 2.0
            ));
            assert_eq!(t.views_used.len(), 2);
            assert!((t.point_in_ref - a).norm() < 1e-9);
            // Without dropping, the caller gets the error and its reason.
            let cfg = TriangulationConfig {
                drop_inconsistent: false,
                ..Default::default()
            };
            assert!(matches!(
                triangulate(&views, &cfg),
                Err(GeometryError::InconsistentCorrespondence { views: 3, .. })
            ));
        }
    }

    /// A random camera looking roughly at `target` from `dist` metres.
    fn random_camera(
        rng: &mut Rng,
        intr: Intrinsics,
        target: &Point3<f64>,
    ) -> (Camera, Vector3<f64>) {
        let dir = random_rotation(rng) * Vector3::z();
        let dist = rng.range(1.5, 5.0);
        let eye = target - dir * dist;
        // Aim within ±10° of the target and roll at random.
        let aim = target + crate::testutil::random_vec(rng, 0.17 * dist);
        let up = random_rotation(rng) * Vector3::x();
        let cam = Camera::look_at(intr, &eye, &aim, &up).unwrap_or_else(|_| {
            Camera::look_at(intr, &eye, &aim, &dir.cross(&Vector3::x())).unwrap()
        });
        (cam, dir)
    }

    proptest! {
        #![proptest_config(prop_config(256, 0x7e1_0002))]

        /// Exact projections of a random point into 2–5 random cameras triangulate back to
        /// the point within 1e-9 m.
        ///
        /// Tolerance: pixels are exact to f64 rounding (≈1e-13 px). The linear step's
        /// undistortion is good to ≈1e-11 (normalized, see camera tests); an angular error
        /// δ in a ray moves the intersection by ≤ depth·δ / sin(angle between rays) ≤
        /// 5 m · 1e-11 / sin 10° ≈ 3e-10 m (we keep camera pairs ≥ 10° apart), and the
        /// pixel-space refinement then converges to the zero-residual point.
        #[test]
        fn exact_projections_triangulate_exactly(seed in any::<u64>(), n in 2usize..=5) {
            let mut rng = Rng::new(seed);
            let mut intr = vga_intrinsics(PAPER_HFOV_DEG);
            intr.distortion = [
                rng.range(-0.2, 0.2), rng.range(-0.1, 0.1),
                rng.range(-0.002, 0.002), rng.range(-0.002, 0.002), 0.0,
            ];
            let point = Point3::from(crate::testutil::random_vec(&mut rng, 2.0));
            let mut cams = Vec::new();
            let mut dirs: Vec<Vector3<f64>> = Vec::new();
            while cams.len() < n {
                let (cam, dir) = random_camera(&mut rng, intr, &point);
                if dirs.iter().all(|d| d.angle(&dir) > 10f64.to_radians() && d.angle(&dir) < 170f64.to_radians()) {
                    cams.push(cam);
                    dirs.push(dir);
                }
            }
            let views: Vec<View> = cams
                .iter()
                .map(|c| View { camera: c, center_px: c.project(&point).unwrap() })
                .collect();
            let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
            prop_assert!((t.point_in_ref - point).norm() < 1e-9, "{}", (t.point_in_ref - point).norm());
            prop_assert!(t.dropped.is_empty());
            prop_assert_eq!(t.views_used.len(), n);
            let lin = triangulate_linear(&views).unwrap();
            prop_assert!((lin - point).norm() < 1e-9);
        }
    }

    #[test]
    fn noisy_pixels_give_small_residuals_and_errors() {
        // Paper rig, point near the convergence distance, pixel noise σ = 0.2 px. The
        // depth error of a stereo pair is ≈ z²/(b·f)·σ_disparity ≈ 2.7²/(1.4·554)·0.28
        // ≈ 2.6 mm (1σ); 5σ bound 15 mm. Residuals stay well under the 2 px limit.
        let cams = cameras_from_rig(&paper_rig());
        let c = paper_rig_convergence_point();
        let mut rng = Rng::new(21);
        for _ in 0..200 {
            let p = c + crate::testutil::random_vec(&mut rng, 0.5);
            let views: Vec<View> = cams
                .iter()
                .map(|cam| {
                    let px = cam.project(&p).unwrap();
                    View {
                        camera: cam,
                        center_px: px + Vector2::new(rng.gauss(0.0, 0.2), rng.gauss(0.0, 0.2)),
                    }
                })
                .collect();
            let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
            assert!((t.point_in_ref - p).norm() < 0.015);
            assert!(t.rms_px < 1.5);
        }
    }
}

#[cfg(test)]
mod drop_tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::rigs::{PAPER_HFOV_DEG, vga_intrinsics};
    use nalgebra::Isometry3;

    /// Three cameras on a line along x (at x = 0, 0.5, 1), all looking along +z.
    fn three_cams(distortion: [f64; 5]) -> [Camera; 3] {
        let mut intr = vga_intrinsics(PAPER_HFOV_DEG);
        intr.distortion = distortion;
        [0.0, 0.5, 1.0].map(|x| Camera::from_parts(intr, Isometry3::translation(-x, 0.0, 0.0)))
    }

    #[test]
    fn view_seeing_the_point_from_behind_is_dropped() {
        let cams = three_cams([0.0; 5]);
        let p = Point3::new(0.3, 0.1, 3.0);
        let mut views: Vec<View> = cams
            .iter()
            .map(|c| View {
                camera: c,
                center_px: c.project(&p).unwrap(),
            })
            .collect();
        // A fourth camera centred at z = +5 m, facing +z: the point (z = 3 m) is behind it,
        // yet it reports a pixel (a mismatched detection).
        let behind = Camera::from_parts(
            vga_intrinsics(PAPER_HFOV_DEG),
            Isometry3::translation(0.0, 0.0, -5.0),
        );
        views.push(View {
            camera: &behind,
            center_px: Point2::new(400.0, 250.0),
        });
        let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
        assert_eq!(t.views_used, vec![0, 1, 2]);
        assert_eq!(t.dropped.len(), 1);
        // The all-views solution stays near the consistent rays' intersection, which is
        // behind camera 3: hence this reason rather than a residual.
        assert_eq!(t.dropped[0], (3, DropReason::BehindCamera));
        assert!((t.point_in_ref - p).norm() < 1e-9);
    }

    #[test]
    fn view_whose_pixel_cannot_be_undistorted_is_dropped() {
        // k1 = −0.3: the image corner (normalized r ≈ 0.72) is beyond r_d max ≈ 0.703.
        let cams = three_cams([-0.3, 0.0, 0.0, 0.0, 0.0]);
        let p = Point3::new(0.3, 0.1, 3.0);
        let mut views: Vec<View> = cams
            .iter()
            .map(|c| View {
                camera: c,
                center_px: c.project(&p).unwrap(),
            })
            .collect();
        views[1].center_px = Point2::new(639.0, 479.0);
        let t = triangulate(&views, &TriangulationConfig::default()).unwrap();
        assert_eq!(t.views_used, vec![0, 2]);
        assert_eq!(t.dropped, vec![(1, DropReason::UndistortionFailed)]);
        assert!((t.point_in_ref - p).norm() < 1e-9);
        // With two views only, the failure is the error.
        assert!(matches!(
            triangulate(&views[..2], &TriangulationConfig::default()),
            Err(GeometryError::UndistortionDidNotConverge { .. })
        ));
    }
}
