//! Rigid alignment (Umeyama) and the paper's helper-point pose (§III-C, eqs. 5–14).
//!
//! # Derivation from eq. (5) — and why eqs. (7)–(10) as printed are not used verbatim
//!
//! We want `R ∈ SO(3)`, `t` minimising `e = Σᵢ |Xᵢ − (R·Yᵢ + t)|²` (eq. 5: `X = R·Y + T`,
//! `X` measured in the reference frame, `Y` the same markers in the body frame, so the
//! result is `ref_from_body`).
//!
//! 1. `∂e/∂t = 0` gives `t = μx − R·μy` (with the centroids of eq. 6). Eq. (10) as printed,
//!    `T = μy − R·μx`, is the translation of the *inverse* map `Y = R·X + T`.
//! 2. With centred `xᵢ = Xᵢ − μx`, `yᵢ = Yᵢ − μy`:
//!    `e = Σ|xᵢ|² + Σ|yᵢ|² − 2 Σ xᵢᵀ R yᵢ`, so we maximise
//!    `Σ xᵢᵀ R yᵢ = tr(R · Σ yᵢ xᵢᵀ) = tr(R · Bᵀ)` with `B = (1/n) Σ xᵢ yᵢᵀ`
//!    (Umeyama's Σxy; the paper's eq. 7 prints the transpose, `Σ yᵢ xᵢᵀ`).
//! 3. With `B = U S Vᵀ`: `tr(R V S Uᵀ) = tr(Uᵀ R V · S)`, maximal over rotations when
//!    `Uᵀ R V = S̃ = diag(1, 1, d)`, `d = sign(det U · det V)` (Umeyama's Lemma; with
//!    `d = −1` the smallest singular value's direction is flipped). Hence
//!    `R = U S̃ Vᵀ` (eq. 8–9 with `B` in place of the printed Σxy). Applying eq. (8) to
//!    the printed eq. (7) gives `Rᵀ`, i.e. again the inverse map, consistent with eq. (10)
//!    but not with eq. (5).
//!
//! `d` is computed from `det U · det V`, not by testing `det(R)` after the fact, so the
//! result is always a proper rotation (`det R = +1`), also when `B` has rank 2
//! (three points, or coplanar points) — the paper's "flip" case.
//!
//! # Helper point (eqs. 11–14)
//!
//! For markers listed in cyclic order (front, right, back, left), the normal `n` is the
//! polygon area vector of the *present* markers taken in that cyclic order,
//! `n = Σₖ (Pₖ − μ) × (Pₖ₊₁ − μ)` (Newell's method, indices cyclic). For four markers
//! f, r, b, l this is exactly `(f − b) × (r − l)` = `l₁ × l₂` of eqs. (11), (13); for three
//! markers X₁, X₂, X₃ (cyclic order) it is `(X₁ − X₂) × (X₁ − X₃)` = eqs. (12), (13) — the
//! identity `Σₖ Pₖ × Pₖ₊₁ = (P₃ − P₁) × (P₄ − P₂)` for a quadrilateral, `(P₂−P₁)×(P₃−P₁)`
//! for a triangle. It therefore extends the paper's construction unchanged to bodies
//! with more than four markers, using all present markers. Cross products commute
//! with rotations, `R(a × b) = Ra × Rb`, so the same construction on both sets gives
//! `n_X = R·n_Y` for exact data: the helper points correspond.
//!
//! Scale: eq. (14) puts the helper at `μ + n` with `|n|` = twice the polygon's area
//! (m², not m). We normalise `n` and put the helper at `μ + s·n̂`, with `s` the RMS
//! distance of the present *body* markers from their centroid, on both sets. The helper
//! then weighs in the covariance like a typical marker — neither dominant (which would
//! make the fit chase the normal) nor negligible (which would bring back the rank-2
//! ambiguity) — and it lies at the same distance on both sets, so it adds no scale
//! mismatch of its own.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::GeometryError;

/// Relative size of the second singular value of the covariance (against the largest)
/// below which the points count as collinear: the rotation about their line is then
/// decided by noise at the 1e-10 level (f64 SVD is good to ≈1e-15 relative).
const COLLINEAR_REL: f64 = 1e-10;

/// Relative size of the helper normal `|n| / s²` below which markers count as collinear.
/// For a square of half-diagonal s, `|n| / s² = 4`; for a triangle with one angle
/// flattened to δ radians it is ≈ δ. 1e-6 rejects only configurations whose normal is
/// meaningless.
const HELPER_COLLINEAR_REL: f64 = 1e-6;

/// Markers a pose needs.
pub const MIN_MARKERS: usize = 3;

/// A body pose fitted to measured markers.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFit {
    /// `point_in_ref = ref_from_body * point_in_body` (paper eq. 5, `X = R·Y + T`).
    pub ref_from_body: nalgebra::Isometry3<f64>,
    /// RMS distance between the measured markers and the transformed body markers,
    /// metres, over the real markers used (not the helper point).
    pub residual_m: f64,
    /// Indices of the markers used (into the body's marker list), ascending.
    pub markers_used: Vec<usize>,
}

impl PoseFit {
    /// The boundary type, stamped with the capture time of the frames it came from.
    pub fn to_body_pose(&self, t_ns: kestrel_types::TimeNs) -> kestrel_types::BodyPose {
        kestrel_types::BodyPose {
            t_ns,
            ref_from_body: self.ref_from_body,
            residual_m: self.residual_m,
            markers_used: self.markers_used.clone(),
        }
    }
}

fn check_finite(points: &[Point3<f64>], what: &'static str) -> Result<(), GeometryError> {
    if points
        .iter()
        .all(|p| p.coords.iter().all(|c| c.is_finite()))
    {
        Ok(())
    } else {
        Err(GeometryError::NonFinite { what })
    }
}

fn centroid(points: &[Point3<f64>]) -> Vector3<f64> {
    let mut s = Vector3::zeros();
    for p in points {
        s += p.coords;
    }
    s / points.len() as f64
}

/// The rigid transform `T` (a proper rotation and a translation) minimising
/// `Σ |x_i − T·y_i|²`, i.e. `x_i ≈ R·y_i + t` (paper eq. 5, derivation in the module docs).
/// For markers, `x` are measured in the reference frame and `y` are the body-frame
/// markers, so the result is `ref_from_body`.
///
/// Errors: different lengths, fewer than 3 pairs, non-finite input, or points
/// coincident/collinear (`GeometryError::Degenerate`).
pub fn umeyama(x: &[Point3<f64>], y: &[Point3<f64>]) -> Result<Isometry3<f64>, GeometryError> {
    if x.len() != y.len() {
        return Err(GeometryError::LengthMismatch {
            what: "umeyama: x and y point sets",
            expected: x.len(),
            found: y.len(),
        });
    }
    if x.len() < 3 {
        return Err(GeometryError::TooFewMarkers {
            found: x.len(),
            needed: 3,
        });
    }
    check_finite(x, "umeyama: x points")?;
    check_finite(y, "umeyama: y points")?;
    let mu_x = centroid(x);
    let mu_y = centroid(y);
    // B = (1/n) Σ (x_i − μx)(y_i − μy)ᵀ
    let mut b = Matrix3::zeros();
    for (xi, yi) in x.iter().zip(y) {
        b += (xi.coords - mu_x) * (yi.coords - mu_y).transpose();
    }
    b /= x.len() as f64;
    let r = rotation_from_covariance(&b)?;
    let t = mu_x - r * mu_y;
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        // R is orthonormal to rounding (a product of orthogonal factors).
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}

/// `R = U·diag(1, 1, d)·Vᵀ` for `B = U S Vᵀ`, `d = sign(det U · det V)`.
fn rotation_from_covariance(b: &Matrix3<f64>) -> Result<Matrix3<f64>, GeometryError> {
    let svd = b.svd(true, true); // singular values sorted, largest first
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::Degenerate {
            what: "SVD of the covariance failed",
        });
    };
    let s = svd.singular_values;
    if s[0] <= f64::MIN_POSITIVE {
        return Err(GeometryError::Degenerate {
            what: "all points coincide",
        });
    }
    if s[1] <= COLLINEAR_REL * s[0] {
        return Err(GeometryError::Degenerate {
            what: "points are collinear: the rotation about their line is undetermined",
        });
    }
    let d = if u.determinant() * v_t.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let s_tilde = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d));
    Ok(u * s_tilde * v_t)
}

/// The helper normal of points in cyclic order: the polygon area vector
/// `Σₖ (Pₖ − μ) × (Pₖ₊₁ − μ)` (equals `l₁ × l₂` of eqs. 11–13 for 4 and 3 points).
fn polygon_normal(points: &[Point3<f64>], mu: &Vector3<f64>) -> Vector3<f64> {
    let n = points.len();
    let mut acc = Vector3::zeros();
    for k in 0..n {
        let a = points[k].coords - mu;
        let b = points[(k + 1) % n].coords - mu;
        acc += a.cross(&b);
    }
    acc
}

fn rms_spread(points: &[Point3<f64>], mu: &Vector3<f64>) -> f64 {
    let ss: f64 = points.iter().map(|p| (p.coords - mu).norm_squared()).sum();
    (ss / points.len() as f64).sqrt()
}

/// The body pose from its markers with the paper's helper point (eqs. 11–14, module docs).
///
/// - `body_markers_in_body`: marker centres in the body frame, metres, in the body's
///   cyclic order (front, right, back, left for the paper's quadcopter).
/// - `measured`: the same markers measured in the reference frame (`None` = not found),
///   same order and length.
///
/// Uses all present markers (≥ 3) plus one helper point built identically on both sets,
/// then [`umeyama`]. The result's rotation is always proper. Errors: length mismatch,
/// fewer than 3 present markers (`TooFewMarkers { found, needed: 3 }`), collinear
/// markers in either set (`Degenerate`), non-finite input.
pub fn body_pose_from_markers(
    body_markers_in_body: &[Point3<f64>],
    measured: &[Option<Point3<f64>>],
) -> Result<PoseFit, GeometryError> {
    if body_markers_in_body.len() != measured.len() {
        return Err(GeometryError::LengthMismatch {
            what: "body_pose_from_markers: measured markers vs body markers",
            expected: body_markers_in_body.len(),
            found: measured.len(),
        });
    }
    let markers_used: Vec<usize> = measured
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.map(|_| i))
        .collect();
    if markers_used.len() < MIN_MARKERS {
        return Err(GeometryError::TooFewMarkers {
            found: markers_used.len(),
            needed: MIN_MARKERS,
        });
    }
    let n = markers_used.len();
    let mut x: Vec<Point3<f64>> = Vec::with_capacity(n + 1);
    let mut y: Vec<Point3<f64>> = Vec::with_capacity(n + 1);
    for &i in &markers_used {
        if let Some(p) = measured[i] {
            x.push(p);
        }
        y.push(body_markers_in_body[i]);
    }
    check_finite(&x, "measured markers")?;
    check_finite(&y, "body markers")?;

    let mu_x = centroid(&x);
    let mu_y = centroid(&y);
    let s = rms_spread(&y, &mu_y);
    if s <= f64::MIN_POSITIVE {
        return Err(GeometryError::Degenerate {
            what: "body markers coincide",
        });
    }
    let n_x = polygon_normal(&x, &mu_x);
    let n_y = polygon_normal(&y, &mu_y);
    let s_x = rms_spread(&x, &mu_x);
    if n_y.norm() <= HELPER_COLLINEAR_REL * s * s {
        return Err(GeometryError::Degenerate {
            what: "body markers used are collinear: no plane for the helper point",
        });
    }
    if s_x <= f64::MIN_POSITIVE || n_x.norm() <= HELPER_COLLINEAR_REL * s_x * s_x {
        return Err(GeometryError::Degenerate {
            what: "measured markers are collinear: no plane for the helper point",
        });
    }
    x.push(Point3::from(mu_x + n_x.normalize() * s));
    y.push(Point3::from(mu_y + n_y.normalize() * s));

    let ref_from_body = umeyama(&x, &y)?;
    let ss: f64 = x[..n]
        .iter()
        .zip(&y[..n])
        .map(|(xi, yi)| (xi - ref_from_body * yi).norm_squared())
        .sum();
    Ok(PoseFit {
        ref_from_body,
        residual_m: (ss / n as f64).sqrt(),
        markers_used,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::rigs::quad_markers_in_body;
    use crate::se3::rotation_angle_rad;
    use crate::testutil::{prop_config, random_isometry, random_vec};
    use kestrel_types::rng::Rng;
    use proptest::prelude::*;

    fn det(t: &Isometry3<f64>) -> f64 {
        t.rotation.to_rotation_matrix().matrix().determinant()
    }

    /// Random points in a ±0.5 m box whose spread is not too flat in two directions:
    /// second singular value of the centred set ≥ 5 % of the first, so the rotation is
    /// well determined (conditioning ≤ 20).
    fn random_points(rng: &mut Rng, n: usize) -> Vec<Point3<f64>> {
        loop {
            let pts: Vec<Point3<f64>> =
                (0..n).map(|_| Point3::from(random_vec(rng, 0.5))).collect();
            let mu = centroid(&pts);
            let mut c = Matrix3::zeros();
            for p in &pts {
                c += (p.coords - mu) * (p.coords - mu).transpose();
            }
            let s = c.svd(false, false).singular_values;
            if s[1].sqrt() >= 0.05 * s[0].sqrt() {
                return pts;
            }
        }
    }

    proptest! {
        #![proptest_config(prop_config(256, 0xa11_0003))]

        /// Umeyama recovers a random rigid transform from 3, 4 and 10 exact pairs.
        ///
        /// Tolerance: the SVD of the 3×3 covariance is backward stable (≈1e-15 relative);
        /// the rotation error is ≈ ε · s₁/s₂ ≤ 2e-15·20 (the spread condition above) and the
        /// translation error ≈ rotation error · |μy| + ε·|t| ≈ 1e-13 m. 1e-9 is far above
        /// both; a wrong convention (R vs Rᵀ, eq. 10 as printed) is off by O(1).
        #[test]
        fn umeyama_recovers_random_rigid_transforms(seed in any::<u64>(), which in 0usize..3) {
            let n = [3, 4, 10][which];
            let mut rng = Rng::new(seed);
            let truth = random_isometry(&mut rng, 5.0);
            let y = random_points(&mut rng, n);
            let x: Vec<Point3<f64>> = y.iter().map(|p| truth * p).collect();
            let est = umeyama(&x, &y).unwrap();
            prop_assert!((det(&est) - 1.0).abs() < 1e-12);
            prop_assert!(rotation_angle_rad(&est.rotation, &truth.rotation) < 1e-9);
            prop_assert!((est.translation.vector - truth.translation.vector).norm() < 1e-9);
            // X ≈ R·Y + t for every pair (eq. 5).
            for (xi, yi) in x.iter().zip(&y) {
                prop_assert!((xi - est * yi).norm() < 1e-9);
            }
        }

        /// The helper-point pose recovers random poses of the (coplanar) quad markers from
        /// all four and from every three; det = +1 always.
        #[test]
        fn helper_point_pose_recovers_quad_poses(seed in any::<u64>(), missing in 0usize..5) {
            let mut rng = Rng::new(seed);
            let truth = random_isometry(&mut rng, 4.0);
            let body = quad_markers_in_body(0.2);
            let measured: Vec<Option<Point3<f64>>> = body
                .iter()
                .enumerate()
                .map(|(i, p)| (i != missing).then(|| truth * p))
                .collect();
            let fit = body_pose_from_markers(&body, &measured).unwrap();
            prop_assert!((det(&fit.ref_from_body) - 1.0).abs() < 1e-12);
            prop_assert!(rotation_angle_rad(&fit.ref_from_body.rotation, &truth.rotation) < 1e-9);
            prop_assert!((fit.ref_from_body.translation.vector - truth.translation.vector).norm() < 1e-9);
            prop_assert!(fit.residual_m < 1e-9);
            let expected: Vec<usize> = (0..4).filter(|&i| i != missing).collect();
            prop_assert_eq!(fit.markers_used, expected);
        }

        /// Bodies with more than four markers (non-planar), any ≥ 3 of them present.
        #[test]
        fn helper_point_pose_handles_many_markers(seed in any::<u64>(), mask in 0u32..64) {
            prop_assume!(mask.count_ones() >= 3);
            let mut rng = Rng::new(seed);
            let truth = random_isometry(&mut rng, 4.0);
            // Six markers on a ring of radius 0.25 m with ±3 cm height, cyclic order.
            let body: Vec<Point3<f64>> = (0..6)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 6.0;
                    Point3::new(0.25 * a.cos(), 0.25 * a.sin(), rng.range(-0.03, 0.03))
                })
                .collect();
            let measured: Vec<Option<Point3<f64>>> = body
                .iter()
                .enumerate()
                .map(|(i, p)| (mask & (1 << i) != 0).then(|| truth * p))
                .collect();
            let fit = body_pose_from_markers(&body, &measured).unwrap();
            prop_assert!((det(&fit.ref_from_body) - 1.0).abs() < 1e-12);
            prop_assert!(rotation_angle_rad(&fit.ref_from_body.rotation, &truth.rotation) < 1e-9);
            prop_assert!((fit.ref_from_body.translation.vector - truth.translation.vector).norm() < 1e-9);
            prop_assert_eq!(fit.markers_used.len(), mask.count_ones() as usize);
        }
    }

    /// The uncorrected SVD solution `U Vᵀ` (what the paper's text warns about).
    fn naive_rotation(x: &[Point3<f64>], y: &[Point3<f64>]) -> Matrix3<f64> {
        let (mx, my) = (centroid(x), centroid(y));
        let mut b = Matrix3::zeros();
        for (xi, yi) in x.iter().zip(y) {
            b += (xi.coords - mx) * (yi.coords - my).transpose();
        }
        let svd = b.svd(true, true);
        svd.u.unwrap() * svd.v_t.unwrap()
    }

    #[test]
    fn coplanar_noisy_markers_never_flip() {
        // The paper's flip case: four coplanar markers with 1 mm noise. The covariance is
        // (nearly) rank 2 and the uncorrected SVD returns a reflection for about half the
        // noise draws. Ours must always give a proper rotation close to the truth:
        // rotation error of a 4-marker fit with σ = 1 mm at 0.2 m arms is
        // ≈ σ / (0.2·√2) ≈ 3.5 mrad (1σ); bound 0.03 rad (≈ 8σ), translation 6σ = 6 mm.
        // A flipped solution is off by ≥ 0.1 rad for these poses.
        let body = quad_markers_in_body(0.2);
        let mut rng = Rng::new(31);
        let mut naive_flips = 0;
        for _ in 0..200 {
            let truth = random_isometry(&mut rng, 3.0);
            let x: Vec<Point3<f64>> = body
                .iter()
                .map(|p| {
                    truth * p
                        + Vector3::new(
                            rng.gauss(0.0, 1e-3),
                            rng.gauss(0.0, 1e-3),
                            rng.gauss(0.0, 1e-3),
                        )
                })
                .collect();
            if naive_rotation(&x, &body).determinant() < 0.0 {
                naive_flips += 1;
            }
            let measured: Vec<Option<Point3<f64>>> = x.iter().map(|p| Some(*p)).collect();
            let fit = body_pose_from_markers(&body, &measured).unwrap();
            assert!((det(&fit.ref_from_body) - 1.0).abs() < 1e-12);
            assert!(rotation_angle_rad(&fit.ref_from_body.rotation, &truth.rotation) < 0.03);
            assert!(
                (fit.ref_from_body.translation.vector - truth.translation.vector).norm() < 6e-3
            );
            // Residual: RMS of 4 markers' 3-D noise ≈ σ·√3·√(1 − 7/12) (7 dof of the fit
            // absorbed over 12 coordinates, helper aside) ≈ 1.1 mm; must be O(σ).
            assert!(fit.residual_m > 1e-5 && fit.residual_m < 5e-3);
            // Plain Umeyama (no helper) also stays proper thanks to the det correction.
            let plain = umeyama(&x, &body).unwrap();
            assert!((det(&plain) - 1.0).abs() < 1e-12);
        }
        // The flip case is real: the naive solution reflects in a good share of draws.
        assert!(naive_flips > 20, "naive flips: {naive_flips}");
    }

    #[test]
    fn helper_normal_reduces_to_paper_equations() {
        let mut rng = Rng::new(32);
        for _ in 0..20 {
            let p: Vec<Point3<f64>> = (0..4)
                .map(|_| Point3::from(random_vec(&mut rng, 1.0)))
                .collect();
            let (f, r, b, l) = (p[0], p[1], p[2], p[3]);
            let n4 = polygon_normal(&p, &centroid(&p));
            let eq11 = (f - b).cross(&(r - l));
            assert!((n4 - eq11).norm() < 1e-12 * eq11.norm().max(1.0));
            let tri = [p[0], p[1], p[3]];
            let n3 = polygon_normal(&tri, &centroid(&tri));
            let eq12 = (tri[0] - tri[1]).cross(&(tri[0] - tri[2]));
            assert!((n3 - eq12).norm() < 1e-12 * eq12.norm().max(1.0));
        }
        // For the body layout the normal points along +z (down), for any three markers.
        let body = quad_markers_in_body(0.2);
        for skip in 0..4 {
            let tri: Vec<Point3<f64>> = (0..4).filter(|&i| i != skip).map(|i| body[i]).collect();
            assert!(polygon_normal(&tri, &centroid(&tri)).z > 0.0);
        }
    }

    #[test]
    fn bad_inputs_give_clear_errors() {
        let body = quad_markers_in_body(0.2);
        let two = [Some(body[0]), None, Some(body[2]), None];
        assert!(matches!(
            body_pose_from_markers(&body, &two),
            Err(GeometryError::TooFewMarkers {
                found: 2,
                needed: 3
            })
        ));
        assert!(matches!(
            body_pose_from_markers(&body, &[Some(body[0])]),
            Err(GeometryError::LengthMismatch { .. })
        ));
        let line = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.1, 0.0, 0.0),
            Point3::new(0.2, 0.0, 0.0),
        ];
        let line_meas: Vec<Option<Point3<f64>>> = line.iter().map(|p| Some(*p)).collect();
        assert!(matches!(
            body_pose_from_markers(&line, &line_meas),
            Err(GeometryError::Degenerate { .. })
        ));
        assert!(matches!(
            umeyama(&line, &line),
            Err(GeometryError::Degenerate { .. })
        ));
        // Measured markers collinear while the body's are not.
        let meas = [Some(line[0]), Some(line[1]), Some(line[2]), None];
        assert!(matches!(
            body_pose_from_markers(&body, &meas),
            Err(GeometryError::Degenerate { .. })
        ));
        let nan = [
            Some(Point3::new(f64::NAN, 0.0, 0.0)),
            Some(body[1]),
            Some(body[2]),
            Some(body[3]),
        ];
        assert!(matches!(
            body_pose_from_markers(&body, &nan),
            Err(GeometryError::NonFinite { .. })
        ));
    }
}
