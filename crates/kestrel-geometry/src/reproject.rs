//! Body pose from pixels: the rigid pose that best reprojects the body's markers onto
//! their detected image centres in every camera (a multi-camera PnP), refined by
//! Levenberg–Marquardt.
//!
//! The helper-point alignment (paper §III-C, [`crate::body_pose_from_markers`]) fits
//! triangulated 3-D points with equal weight in every direction, while a stereo point is
//! ≈ `Z / B` times less certain along the viewing direction than across it (≈ 2–3× at
//! 2–4 m with the paper's 1.4 m baseline). Fitting the pose to the pixels weighs every
//! direction by what the cameras actually measure, and it can use a marker that only one
//! camera sees: two triangulated markers fix the pose up to a turn about the line
//! through them, which a third marker's single view decides
//! ([`pose_from_axis_and_views`]).

use nalgebra::{
    Isometry3, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::camera::Camera;
use crate::error::GeometryError;
use crate::se3::{hat, so3_exp};

/// One marker seen by one camera.
#[derive(Debug, Clone, Copy)]
pub struct PixelObservation<'a> {
    /// The camera that saw it.
    pub camera: &'a Camera,
    /// The marker's centre in the body frame, metres.
    pub point_in_body_m: Point3<f64>,
    /// Its detected (distorted) image centre, pixels.
    pub center_px: Point2<f64>,
    /// Its weight in the fit relative to the other views (> 0; 1 when all are alike):
    /// the inverse of its centre's variance on a common scale, so the fit is the
    /// maximum-likelihood pose for independent Gaussian centre errors of those variances.
    pub weight: f64,
}

/// The result of [`refine_body_pose`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReprojectionFit {
    /// The refined pose.
    pub ref_from_body: Isometry3<f64>,
    /// Per observation (input order): the distance between the detected centre and the
    /// reprojected marker, pixels.
    pub residuals_px: Vec<f64>,
    /// RMS of `residuals_px`.
    pub rms_px: f64,
    /// Iterations run.
    pub iterations: usize,
}

impl ReprojectionFit {
    /// The largest residual and its observation index.
    pub fn worst(&self) -> (usize, f64) {
        self.residuals_px
            .iter()
            .copied()
            .enumerate()
            .fold((0, 0.0), |a, (i, r)| if r > a.1 { (i, r) } else { a })
    }
}

/// Sum of the views' weights × their squared residuals under `pose`; `None` when a
/// marker lands behind a camera.
fn cost(obs: &[PixelObservation<'_>], pose: &Isometry3<f64>) -> Option<f64> {
    weighted_cost(obs, pose, obs.iter().map(|o| o.weight))
}

/// The sum of `weights[i]` × the squared residual of view `i` at `pose`.
fn weighted_cost(
    obs: &[PixelObservation<'_>],
    pose: &Isometry3<f64>,
    weights: impl IntoIterator<Item = f64>,
) -> Option<f64> {
    let mut s = 0.0;
    for (o, w) in obs.iter().zip(weights) {
        let px = o.camera.project(&(pose * o.point_in_body_m))?;
        s += w * (px - o.center_px).norm_squared();
    }
    Some(s)
}

/// Refines `initial` (ref_from_body) to minimise the weighted squared reprojection error
/// of `obs` (`Σ weight · |residual|²`; Levenberg–Marquardt on a left-multiplied rotation
/// increment and the translation, analytic Jacobians). Needs at least 3 observations of
/// at least 2 distinct body points (6 unknowns); the normal matrix must be invertible.
///
/// # Errors
/// [`GeometryError::NonFinite`] for a centre or a weight that is not finite, or a weight
/// that is not positive; [`GeometryError::TooFewMarkers`] with fewer than 3 observations;
/// [`GeometryError::PointBehindCamera`] when the initial pose puts a marker behind its
/// camera; [`GeometryError::Degenerate`] when the observations do not fix the pose.
pub fn refine_body_pose(
    obs: &[PixelObservation<'_>],
    initial: &Isometry3<f64>,
    max_iterations: usize,
) -> Result<ReprojectionFit, GeometryError> {
    refine_body_pose_with(obs, initial, max_iterations, None)
}

/// [`refine_body_pose`] with a Huber loss of threshold `huber_px` on each view's
/// residual (iteratively reweighted: a view farther off than `huber_px` weighs
/// `huber_px / residual`), so one view off by several times the centre noise pulls the
/// pose by its threshold, not by its whole residual.
///
/// # Errors
/// As [`refine_body_pose`].
pub fn refine_body_pose_robust(
    obs: &[PixelObservation<'_>],
    initial: &Isometry3<f64>,
    max_iterations: usize,
    huber_px: f64,
) -> Result<ReprojectionFit, GeometryError> {
    refine_body_pose_with(obs, initial, max_iterations, Some(huber_px))
}

fn refine_body_pose_with(
    obs: &[PixelObservation<'_>],
    initial: &Isometry3<f64>,
    max_iterations: usize,
    huber_px: Option<f64>,
) -> Result<ReprojectionFit, GeometryError> {
    if obs.len() < 3 {
        return Err(GeometryError::TooFewMarkers {
            found: obs.len(),
            needed: 3,
        });
    }
    for (i, o) in obs.iter().enumerate() {
        if !(o.center_px.x.is_finite() && o.center_px.y.is_finite()) {
            return Err(GeometryError::NonFinite {
                what: "observed marker centre",
            });
        }
        if !(o.weight.is_finite() && o.weight > 0.0) {
            return Err(GeometryError::NonFinite {
                what: "view weight (must be finite and positive)",
            });
        }
        let depth = o.camera.depth_of(&(initial * o.point_in_body_m));
        if o.camera.project(&(initial * o.point_in_body_m)).is_none() {
            return Err(GeometryError::PointBehindCamera {
                view: i,
                depth_m: depth,
            });
        }
    }
    let mut pose = *initial;
    let mut current = cost(obs, &pose).ok_or(GeometryError::Degenerate {
        what: "a marker projects behind its camera",
    })?;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    // Iteratively reweighted: each iteration fixes the Huber weights at the current pose
    // and takes a Levenberg–Marquardt step on that weighted sum of squares (a smooth
    // cost, so its steps are accepted as least squares' are).
    let mut weights: Vec<f64> = Vec::with_capacity(obs.len());
    for _ in 0..max_iterations {
        iterations += 1;
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        weights.clear();
        let mut weighted = 0.0;
        for o in obs {
            let q = pose.rotation * o.point_in_body_m.coords;
            let p = Point3::from(q + pose.translation.vector);
            let Some((px, j_p)) = o.camera.project_with_jacobian(&p) else {
                return Err(GeometryError::Degenerate {
                    what: "a marker projects behind its camera",
                });
            };
            let r = px - o.center_px;
            // The Huber loss on the residual in the views' common scale, √w·|r|.
            let z = o.weight.sqrt() * r.norm();
            let w = o.weight
                * match huber_px {
                    Some(k) if z > k => k / z,
                    _ => 1.0,
                };
            weights.push(w);
            weighted += w * r.norm_squared();
            // p(ω, τ) = exp(ω)·R·b + t + τ: ∂p/∂ω = −[R·b]×, ∂p/∂τ = I.
            let j_w = -(j_p * hat(&q));
            let mut j = nalgebra::Matrix2x6::<f64>::zeros();
            j.fixed_view_mut::<2, 3>(0, 0).copy_from(&j_w);
            j.fixed_view_mut::<2, 3>(0, 3).copy_from(&j_p);
            jtj += w * (j.transpose() * j);
            jtr += w * (j.transpose() * r);
        }
        if iterations == 1 && !determined(&jtj) {
            return Err(GeometryError::Degenerate {
                what: "the observations do not fix the body pose",
            });
        }
        let mut accepted = false;
        for _ in 0..8 {
            let mut a = jtj;
            for d in 0..6 {
                a[(d, d)] += lambda * jtj[(d, d)].max(1e-9);
            }
            let Some(chol) = a.cholesky() else {
                return Err(GeometryError::Degenerate {
                    what: "the observations do not fix the body pose",
                });
            };
            let step = -chol.solve(&jtr);
            let omega = Vector3::new(step[0], step[1], step[2]);
            let tau = Vector3::new(step[3], step[4], step[5]);
            let trial = Isometry3::from_parts(
                Translation3::from(pose.translation.vector + tau),
                so3_exp(&omega) * pose.rotation,
            );
            let (trial_cost, before) = match huber_px {
                None => (cost(obs, &trial), current),
                Some(_) => (
                    weighted_cost(obs, &trial, weights.iter().copied()),
                    weighted,
                ),
            };
            match trial_cost {
                Some(c) if c <= before => {
                    // Least squares converges quadratically: it stops on a step of 1e-10.
                    // The reweighted steps shrink only linearly (by ≈ 0.45 a step on the
                    // tracker's frames, 14 iterations to 1e-6 against 20 to 1e-8): a
                    // step of 1e-6 (1 µm, 1 µrad, a thousandth of the tracking's error)
                    // is converged for any use here.
                    let small = match huber_px {
                        None => step.norm() < 1e-10,
                        Some(_) => step.norm() < 1e-6,
                    };
                    pose = trial;
                    current = c;
                    lambda = (lambda * 0.3).max(1e-9);
                    accepted = true;
                    if small {
                        return Ok(finish(obs, pose, iterations));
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
    Ok(finish(obs, pose, iterations))
}

/// Whether the normal matrix has full rank: its smallest eigenvalue after scaling to a
/// unit diagonal (rotation and translation columns have different units) is not lost in
/// rounding. A body seen only at two points (or one) leaves a turn (or more) free.
fn determined(jtj: &Matrix6<f64>) -> bool {
    let d = jtj.diagonal();
    if d.iter().any(|&x| !(x.is_finite() && x > 0.0)) {
        return false;
    }
    let s = d.map(|x| 1.0 / x.sqrt());
    let n = Matrix6::from_diagonal(&s) * jtj * Matrix6::from_diagonal(&s);
    let eig = n.symmetric_eigenvalues();
    eig.min() > 1e-9 * eig.max()
}

fn finish(
    obs: &[PixelObservation<'_>],
    pose: Isometry3<f64>,
    iterations: usize,
) -> ReprojectionFit {
    let residuals_px: Vec<f64> = obs
        .iter()
        .map(|o| {
            o.camera
                .project(&(pose * o.point_in_body_m))
                .map_or(f64::INFINITY, |px| (px - o.center_px).norm())
        })
        .collect();
    let rms_px =
        (residuals_px.iter().map(|r| r * r).sum::<f64>() / residuals_px.len() as f64).sqrt();
    ReprojectionFit {
        ref_from_body: pose,
        residuals_px,
        rms_px,
        iterations,
    }
}

/// Candidate poses when only two markers could be triangulated: the body's points
/// `a_body`, `b_body` sit at the measured `a_ref`, `b_ref` (their midpoint exactly, the
/// direction between them), and the turn about that line is chosen by the reprojection
/// error of `obs` (which should include single-camera views of the other markers, or
/// it decides nothing). The turn is swept in 5° steps; every local minimum is refined
/// with [`refine_body_pose`] over `obs`, and the fits are returned best first.
///
/// # Errors
/// [`GeometryError::Degenerate`] when the two points coincide (in the body or as
/// measured); errors of [`refine_body_pose`] when no candidate could be refined.
pub fn pose_from_axis_and_views(
    (a_body, b_body): (Point3<f64>, Point3<f64>),
    (a_ref, b_ref): (Point3<f64>, Point3<f64>),
    obs: &[PixelObservation<'_>],
    max_iterations: usize,
) -> Result<Vec<ReprojectionFit>, GeometryError> {
    let d_body = b_body - a_body;
    let d_ref = b_ref - a_ref;
    if d_body.norm() < 1e-9 || d_ref.norm() < 1e-9 {
        return Err(GeometryError::Degenerate {
            what: "the two triangulated markers coincide",
        });
    }
    let align = UnitQuaternion::rotation_between(&d_body, &d_ref).unwrap_or_else(|| {
        // Opposite directions: any half turn about an axis normal to them.
        let n = d_body.cross(&Vector3::x());
        let n = if n.norm() < 1e-6 {
            d_body.cross(&Vector3::y())
        } else {
            n
        };
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(n), std::f64::consts::PI)
    });
    let axis = nalgebra::Unit::new_normalize(d_ref);
    let mid_body = nalgebra::center(&a_body, &b_body);
    let mid_ref = nalgebra::center(&a_ref, &b_ref);
    const STEPS: usize = 72;
    let pose_at = |k: usize| {
        let turn =
            UnitQuaternion::from_axis_angle(&axis, k as f64 * std::f64::consts::TAU / STEPS as f64);
        let r = turn * align;
        Isometry3::from_parts(Translation3::from(mid_ref.coords - r * mid_body.coords), r)
    };
    let costs: Vec<f64> = (0..STEPS)
        .map(|k| cost(obs, &pose_at(k)).unwrap_or(f64::INFINITY))
        .collect();
    let mut fits: Vec<ReprojectionFit> = Vec::new();
    let mut last_err = None;
    for k in 0..STEPS {
        let (prev, next) = (costs[(k + STEPS - 1) % STEPS], costs[(k + 1) % STEPS]);
        if !(costs[k].is_finite() && costs[k] <= prev && costs[k] < next) {
            continue;
        }
        match refine_body_pose(obs, &pose_at(k), max_iterations) {
            Ok(f) => fits.push(f),
            Err(e) => last_err = Some(e),
        }
    }
    if fits.is_empty() {
        return Err(last_err.unwrap_or(GeometryError::Degenerate {
            what: "no turn about the two triangulated markers puts the others in front of the cameras",
        }));
    }
    fits.sort_by(|a, b| a.rms_px.total_cmp(&b.rms_px));
    Ok(fits)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::cameras_from_rig;
    use crate::rigs::{paper_rig, paper_rig_convergence_point, quad_markers_in_body};
    use proptest::prelude::*;

    fn truth(roll: f64, pitch: f64, yaw: f64, offset: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(paper_rig_convergence_point().coords + offset),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    fn observe<'a>(
        cams: &'a [Camera],
        body: &[Point3<f64>],
        pose: &Isometry3<f64>,
        skip: &[(usize, usize)],
    ) -> Vec<PixelObservation<'a>> {
        let mut obs = Vec::new();
        for (ci, c) in cams.iter().enumerate() {
            for (mi, p) in body.iter().enumerate() {
                if skip.contains(&(ci, mi)) {
                    continue;
                }
                obs.push(PixelObservation {
                    camera: c,
                    point_in_body_m: *p,
                    center_px: c.project(&(pose * p)).unwrap(),
                    weight: 1.0,
                });
            }
        }
        obs
    }

    fn pose_gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        (
            (a.translation.vector - b.translation.vector).norm(),
            a.rotation.angle_to(&b.rotation),
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, rng_seed: proptest::test_runner::RngSeed::Fixed(8), ..ProptestConfig::default() })]
        /// Exact pixels: from a start up to 5 cm and ≈ 9° off, the refinement lands on
        /// the true pose (to the solver's tolerance) with zero residuals.
        #[test]
        fn exact_pixels_give_the_true_pose(
            r in -0.5f64..0.5, p in -0.5f64..0.5, y in -3.1f64..3.1,
            dx in -0.3f64..0.3, dz in -0.5f64..0.5,
            er in -0.09f64..0.09, ep in -0.09f64..0.09, ey in -0.09f64..0.09,
            ex in -0.05f64..0.05, ez in -0.05f64..0.05,
        ) {
            let cams = cameras_from_rig(&paper_rig());
            let body = quad_markers_in_body(0.17);
            let t = truth(r, p, y, Vector3::new(dx, 0.0, dz));
            let obs = observe(&cams, &body, &t, &[]);
            let start = Isometry3::from_parts(
                Translation3::from(t.translation.vector + Vector3::new(ex, 0.02, ez)),
                UnitQuaternion::from_euler_angles(er, ep, ey) * t.rotation,
            );
            let fit = refine_body_pose(&obs, &start, 30).unwrap();
            let (dt, da) = pose_gap(&fit.ref_from_body, &t);
            prop_assert!(dt < 1e-7 && da < 1e-7, "{dt} m {da} rad after {} iterations", fit.iterations);
            prop_assert!(fit.rms_px < 1e-5);
        }

        /// Two triangulated markers and one marker seen by a single camera determine the
        /// pose: the best candidate is the truth.
        #[test]
        fn two_markers_and_one_single_view_give_the_true_pose(
            r in -0.3f64..0.3, p in -0.3f64..0.3, y in -3.1f64..3.1,
            dx in -0.3f64..0.3, dz in -0.5f64..0.5,
        ) {
            let cams = cameras_from_rig(&paper_rig());
            let body = quad_markers_in_body(0.17);
            let t = truth(r, p, y, Vector3::new(dx, 0.0, dz));
            // Markers 0 and 2 (front, back) in both cameras, marker 1 in camera 0 only,
            // marker 3 nowhere.
            let obs = observe(&cams, &body, &t, &[(1, 1), (0, 3), (1, 3)]);
            let fits = pose_from_axis_and_views(
                (body[0], body[2]),
                (t * body[0], t * body[2]),
                &obs,
                30,
            )
            .unwrap();
            let (dt, da) = pose_gap(&fits[0].ref_from_body, &t);
            prop_assert!(dt < 1e-7 && da < 1e-7, "{dt} m {da} rad");
        }
    }

    /// Weights are relative: all views' weights scaled by one factor give the same least-
    /// squares pose (the cost is only scaled); a biased view given weight `w` pulls the
    /// pose by `w / (w + Σ others' leverage)` of its full pull, so at weight 10⁻⁴ it
    /// moves it by less than 10⁻³ of what it does at weight 1 (the other seven views'
    /// leverage on the pose is of the same order as its own at weight 1; measured ratio
    /// 1.6·10⁻⁴). A weight that is not positive or not finite is refused.
    #[test]
    fn views_weigh_as_their_weights_say() {
        let cams = cameras_from_rig(&paper_rig());
        let body = quad_markers_in_body(0.17);
        let t = truth(0.1, -0.05, 0.7, Vector3::new(0.1, 0.0, 0.2));
        let mut obs = observe(&cams, &body, &t, &[]);
        obs[3].center_px.x += 1.0;
        obs[3].center_px.y -= 0.5;
        let equal = refine_body_pose(&obs, &t, 30).unwrap();
        let mut scaled = obs.clone();
        scaled.iter_mut().for_each(|o| o.weight = 7.5);
        let scaled = refine_body_pose(&scaled, &t, 30).unwrap();
        let (dt, da) = pose_gap(&equal.ref_from_body, &scaled.ref_from_body);
        assert!(
            dt < 1e-9 && da < 1e-9,
            "scaled weights moved the pose {dt} m {da} rad"
        );
        let (full, _) = pose_gap(&equal.ref_from_body, &t);
        assert!(
            full > 1e-4,
            "the biased view should move the pose: {full} m"
        );
        obs[3].weight = 1e-4;
        let light = refine_body_pose(&obs, &t, 30).unwrap();
        let (moved, _) = pose_gap(&light.ref_from_body, &t);
        assert!(
            moved < 1e-3 * full,
            "{moved} m against {full} m at weight 1"
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            obs[3].weight = bad;
            assert!(
                matches!(
                    refine_body_pose(&obs, &t, 30),
                    Err(GeometryError::NonFinite { .. })
                ),
                "weight {bad} accepted"
            );
        }
    }

    /// One view of eight 2 px off (a biased centre), Huber threshold k = 0.2 px: at the
    /// answer that view weighs `k / r` ≈ 0.1, and the others, whose residuals rise to at
    /// most ≈ 0.6 px as the pose gives way, weigh at least k / 0.6 px = ⅓; to first
    /// order the view pulls the pose at most 0.1 / ⅓ = 0.3 as far as in least squares.
    /// Asserted: at most half as far (room for the nonlinearity; measured 0.17–0.36).
    /// With exact views both give the truth.
    #[test]
    fn the_huber_fit_bounds_one_biased_view() {
        let cams = cameras_from_rig(&paper_rig());
        let body = quad_markers_in_body(0.17);
        for (i, yaw) in [0.3f64, 1.2, 2.5, -0.8].into_iter().enumerate() {
            let t = truth(0.1, -0.05, yaw, Vector3::new(0.1, 0.0, 0.2));
            let mut obs = observe(&cams, &body, &t, &[]);
            let exact = refine_body_pose_robust(&obs, &t, 30, 0.2).unwrap();
            let (dt, da) = pose_gap(&exact.ref_from_body, &t);
            assert!(dt < 1e-9 && da < 1e-9, "exact views: {dt} m {da} rad");
            let k = (2 * i + 1) % obs.len();
            obs[k].center_px.x += 2.0 * yaw.cos();
            obs[k].center_px.y += 2.0 * yaw.sin();
            let ls = refine_body_pose(&obs, &t, 30).unwrap();
            let robust = refine_body_pose_robust(&obs, &t, 30, 0.2).unwrap();
            let (e_ls, _) = pose_gap(&ls.ref_from_body, &t);
            let (e_robust, _) = pose_gap(&robust.ref_from_body, &t);
            assert!(
                e_robust <= 0.5 * e_ls,
                "yaw {yaw}: Huber {e_robust} m against least squares {e_ls} m"
            );
        }
    }

    /// Pixel noise of σ = 0.2 px on both cameras (seeded): the pixel fit is at least as
    /// close to the truth as the helper-point fit of the triangulated points, summed
    /// over many poses (it is the maximum-likelihood pose under isotropic pixel noise).
    #[test]
    fn pixel_fit_beats_the_point_fit_under_pixel_noise() {
        use crate::{TriangulationConfig, View, body_pose_from_markers, triangulate};
        let cams = cameras_from_rig(&paper_rig());
        let body = quad_markers_in_body(0.17);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut gauss = move || {
            // Box–Muller on a xorshift stream.
            let mut u = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let (a, b) = (u().max(1e-12), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let (mut e_point, mut e_pixel) = (0.0, 0.0);
        for k in 0..200 {
            let t = truth(0.1, -0.2, k as f64 * 0.31, Vector3::new(0.0, 0.0, 0.5));
            let mut obs = observe(&cams, &body, &t, &[]);
            for o in &mut obs {
                o.center_px += nalgebra::Vector2::new(0.2 * gauss(), 0.2 * gauss());
            }
            let measured: Vec<Option<Point3<f64>>> = (0..body.len())
                .map(|m| {
                    let views: Vec<View<'_>> = obs
                        .iter()
                        .filter(|o| o.point_in_body_m == body[m])
                        .map(|o| View {
                            camera: o.camera,
                            center_px: o.center_px,
                        })
                        .collect();
                    triangulate(&views, &TriangulationConfig::default())
                        .ok()
                        .map(|t| t.point_in_ref)
                })
                .collect();
            let point_fit = body_pose_from_markers(&body, &measured).unwrap();
            let pixel_fit = refine_body_pose(&obs, &point_fit.ref_from_body, 30).unwrap();
            e_point += pose_gap(&point_fit.ref_from_body, &t).0;
            e_pixel += pose_gap(&pixel_fit.ref_from_body, &t).0;
        }
        assert!(
            e_pixel <= e_point,
            "mean error: pixel fit {:.3} mm, point fit {:.3} mm",
            e_pixel / 0.2,
            e_point / 0.2
        );
        eprintln!(
            "mean position error over 200 poses, σ 0.2 px: pixel fit {:.3} mm, point fit {:.3} mm",
            e_pixel / 0.2,
            e_point / 0.2
        );
    }

    #[test]
    fn too_few_or_degenerate_observations_are_errors() {
        let cams = cameras_from_rig(&paper_rig());
        let body = quad_markers_in_body(0.17);
        let t = truth(0.0, 0.0, 0.0, Vector3::zeros());
        let obs = observe(&cams, &body[..1], &t, &[]);
        assert!(matches!(
            refine_body_pose(&obs, &t, 10),
            Err(GeometryError::TooFewMarkers { .. })
        ));
        // One body point seen three times (twice by camera 0): rotation undetermined.
        let mut obs = observe(&cams, &body[..1], &t, &[]);
        obs.push(obs[0]);
        assert!(refine_body_pose(&obs, &t, 10).is_err());
        let same =
            pose_from_axis_and_views((body[0], body[0]), (t * body[0], t * body[2]), &obs, 10);
        assert!(matches!(same, Err(GeometryError::Degenerate { .. })));
    }
}
