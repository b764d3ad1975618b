//! Intrinsic (Zhang + Levenberg–Marquardt) and rig (stereo / N-camera) calibration.
//!
//! One bundle adjustment serves both: cameras with intrinsics `[fx, fy, cx, cy, k1, k2,
//! p1, p2, k3]` (free or fixed), `cam_from_ref` extrinsics (camera 0 fixed at identity)
//! and one `ref_from_board` pose per view. The residual of each observed corner is its
//! projection minus its detection, in pixels. Jacobians are analytic: poses are updated
//! by a left perturbation `R ← exp(δ)·R`, `t ← t + ε`, so `∂X/∂δ = −[R·p]×`. The normal
//! equations are dense (a 13-view stereo problem has 102 unknowns) and solved by
//! Cholesky with Marquardt's diagonal damping. Parameter standard deviations come from
//! `σ̂²·(JᵀJ)⁻¹` with `σ̂² = Σr² / (m − n)` (m residual components, n unknowns).

use crate::CalibError;
use kestrel_geometry::{
    distort_normalized_with_jacobian, distortion_param_jacobian, undistort_normalized,
};
use kestrel_types::Intrinsics;
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix2x3, Matrix3, Point2, Point3, Translation3, UnitQuaternion,
    Vector2, Vector3,
};

/// Settings of the Levenberg–Marquardt refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmParams {
    /// Iteration limit.
    pub max_iter: usize,
    /// Stop when the relative decrease of the cost is below this.
    pub rel_tol: f64,
}

impl Default for LmParams {
    fn default() -> Self {
        LmParams {
            max_iter: 200,
            rel_tol: 1e-12,
        }
    }
}

/// Result of [`calibrate_camera`].
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    /// The estimated intrinsics and distortion.
    pub intrinsics: Intrinsics,
    /// Standard deviations of `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`.
    pub intrinsics_std: [f64; 9],
    /// Total reprojection RMS `sqrt(Σ|e|² / N)` over all N corners, pixels (OpenCV's).
    pub rms_px: f64,
    /// Per-view reprojection RMS, pixels.
    pub per_view_rms_px: Vec<f64>,
    /// Pose of the board in the camera for each view.
    pub cam_from_board: Vec<Isometry3<f64>>,
    /// LM iterations used.
    pub iterations: usize,
}

/// Result of [`calibrate_rig`].
#[derive(Debug, Clone, PartialEq)]
pub struct RigCalibration {
    /// Intrinsics of each camera (refined when asked, else as given).
    pub intrinsics: Vec<Intrinsics>,
    /// `cam_from_ref` of each camera; camera 0 is the identity.
    pub cam_from_ref: Vec<Isometry3<f64>>,
    /// Standard deviations of each camera's extrinsics: rotation perturbation (rad, 3)
    /// then translation (units of the board points, 3). Zero for camera 0.
    pub extrinsics_std: Vec<[f64; 6]>,
    /// Reprojection RMS over all observations of all cameras, pixels.
    pub rms_px: f64,
    /// Reprojection RMS of each camera's observations, pixels.
    pub per_camera_rms_px: Vec<f64>,
    /// Per camera, the views the fit used (rejected observations and views left with
    /// nothing that ties two cameras together are not counted).
    pub per_camera_views: Vec<usize>,
    /// Per-view RMS over the cameras that saw it, pixels.
    pub per_view_rms_px: Vec<f64>,
    /// LM iterations used.
    pub iterations: usize,
    /// Observations left out because the board pose they give disagrees with the
    /// other views through the extrinsics (a different board, or the board's corners
    /// numbered the other way round): see [`calibrate_rig`].
    pub rejected: Vec<RejectedObservation>,
}

/// One (view, camera) observation that [`calibrate_rig`] left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RejectedObservation {
    /// Index into `observations`.
    pub view: usize,
    /// The camera whose corners disagree with camera 0's.
    pub camera: usize,
    /// RMS distance between its corners and the board as camera 0 saw it, carried over
    /// by the consensus extrinsics, pixels.
    pub transfer_rms_px: f64,
}

/// Largest transfer RMS (see [`RejectedObservation`]) of a view consistent with the
/// others, as a fraction of the board's size in that camera's image (the RMS distance
/// of its corners from their centroid). The transfer error of a consistent view comes
/// from the two single-view pose estimates (homography starts, fixed intrinsics): on
/// OpenCV's stereo samples it measured 0.13–1.5 % of that size through the winning
/// proposal, and at most 2.9 % through any of the 13 proposals. A different board, or
/// the same board numbered from the opposite corner, moves the corners by a sizeable
/// part of the board (≥ 25 % for a board at another place or turned by 180°), so 10 %
/// separates the two with a wide margin on each side.
const MAX_TRANSFER_FRACTION: f64 = 0.10;

// ---------------------------------------------------------------------------------------
// Homographies, Zhang's closed form, planar pose
// ---------------------------------------------------------------------------------------

/// Homography `H` with `[u, v, 1]ᵀ ∝ H·[x, y, 1]ᵀ` by the normalized DLT.
pub fn homography(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Result<Matrix3<f64>, CalibError> {
    if src.len() != dst.len() || src.len() < 4 {
        return Err(CalibError::TooFewPoints {
            what: "homography",
            got: src.len().min(dst.len()),
            need: 4,
        });
    }
    let norm = |p: &[Point2<f64>]| -> Matrix3<f64> {
        let n = p.len() as f64;
        let (mx, my) = (
            p.iter().map(|q| q.x).sum::<f64>() / n,
            p.iter().map(|q| q.y).sum::<f64>() / n,
        );
        let d = p
            .iter()
            .map(|q| ((q.x - mx).powi(2) + (q.y - my).powi(2)).sqrt())
            .sum::<f64>()
            / n;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
    };
    let ts = norm(src);
    let td = norm(dst);
    let mut a = DMatrix::<f64>::zeros(2 * src.len(), 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let ps = ts * Vector3::new(s.x, s.y, 1.0);
        let pd = td * Vector3::new(d.x, d.y, 1.0);
        let (x, y) = (ps.x / ps.z, ps.y / ps.z);
        let (u, v) = (pd.x / pd.z, pd.y / pd.z);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for k in 0..9 {
            a[(2 * i, k)] = r0[k];
            a[(2 * i + 1, k)] = r1[k];
        }
    }
    let h = smallest_right_singular(&a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let td_inv = td
        .try_inverse()
        .ok_or(CalibError::Degenerate("homography"))?;
    let hm = td_inv * hn * ts;
    if !hm.iter().all(|v| v.is_finite()) || hm[(2, 2)].abs() < 1e-300 {
        return Err(CalibError::Degenerate("homography"));
    }
    Ok(hm / hm[(2, 2)])
}

fn smallest_right_singular(a: &DMatrix<f64>) -> Result<DVector<f64>, CalibError> {
    // Eigenvector of AᵀA with the smallest eigenvalue (A is already normalized).
    let ata = a.transpose() * a;
    let eig = ata.symmetric_eigen();
    let (imin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .ok_or(CalibError::Degenerate("null space"))?;
    Ok(eig.eigenvectors.column(imin).into_owned())
}

/// Zhang's closed-form intrinsics from ≥ 3 board→pixel homographies (zero skew imposed).
/// Pixel coordinates are shifted to the image centre and scaled by `max(w, h)/2` first
/// for conditioning. Returns `[fx, fy, cx, cy]`.
pub fn zhang_intrinsics(
    homographies: &[Matrix3<f64>],
    width: u32,
    height: u32,
) -> Result<[f64; 4], CalibError> {
    if homographies.len() < 3 {
        return Err(CalibError::TooFewViews {
            got: homographies.len(),
            need: 3,
        });
    }
    let s = width.max(height) as f64 / 2.0;
    let (ox, oy) = (width as f64 / 2.0, height as f64 / 2.0);
    let n = Matrix3::new(1.0 / s, 0.0, -ox / s, 0.0, 1.0 / s, -oy / s, 0.0, 0.0, 1.0);
    let rows = 2 * homographies.len() + 1;
    let mut v = DMatrix::<f64>::zeros(rows, 6);
    for (k, h0) in homographies.iter().enumerate() {
        let h = n * h0;
        let vij = |i: usize, j: usize| -> [f64; 6] {
            let hi = h.column(i);
            let hj = h.column(j);
            [
                hi[0] * hj[0],
                hi[0] * hj[1] + hi[1] * hj[0],
                hi[1] * hj[1],
                hi[2] * hj[0] + hi[0] * hj[2],
                hi[2] * hj[1] + hi[1] * hj[2],
                hi[2] * hj[2],
            ]
        };
        let v12 = vij(0, 1);
        let v11 = vij(0, 0);
        let v22 = vij(1, 1);
        for c in 0..6 {
            v[(2 * k, c)] = v12[c];
            v[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0.
    v[(rows - 1, 1)] = 1.0;
    let b = smallest_right_singular(&v)?;
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let bad = CalibError::Degenerate("Zhang's closed form (views too similar?)");
    if den.abs() < 1e-300 || b11.abs() < 1e-300 {
        return Err(bad);
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let a2 = lambda / b11;
    let be2 = lambda * b11 / den;
    if !(a2 > 0.0 && be2 > 0.0) {
        return Err(bad);
    }
    let alpha = a2.sqrt();
    let beta = be2.sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = [alpha * s, beta * s, u0 * s + ox, v0 * s + oy];
    if !k.iter().all(|x| x.is_finite()) {
        return Err(bad);
    }
    Ok(k)
}

/// Fallback start (as OpenCV's): principal point at the image centre, focal lengths from
/// the orthogonality constraints of the homographies by linear least squares.
fn centre_intrinsics(homographies: &[Matrix3<f64>], width: u32, height: u32) -> [f64; 4] {
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let t = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut a = DMatrix::<f64>::zeros(2 * homographies.len(), 2);
    let mut b = DVector::<f64>::zeros(2 * homographies.len());
    for (k, h0) in homographies.iter().enumerate() {
        let h = t * h0;
        let (h1, h2) = (h.column(0), h.column(1));
        // h1ᵀ D h2 = 0 and h1ᵀ D h1 − h2ᵀ D h2 = 0 with D = diag(a, b, 1).
        a[(2 * k, 0)] = h1[0] * h2[0];
        a[(2 * k, 1)] = h1[1] * h2[1];
        b[2 * k] = -h1[2] * h2[2];
        a[(2 * k + 1, 0)] = h1[0] * h1[0] - h2[0] * h2[0];
        a[(2 * k + 1, 1)] = h1[1] * h1[1] - h2[1] * h2[1];
        b[2 * k + 1] = -(h1[2] * h1[2] - h2[2] * h2[2]);
    }
    let f_guess = width.max(height) as f64;
    let sol = (a.transpose() * &a)
        .try_inverse()
        .map(|inv| inv * a.transpose() * b);
    let (fx, fy) = match sol {
        Some(s) if s[0] > 0.0 && s[1] > 0.0 => (1.0 / s[0].sqrt(), 1.0 / s[1].sqrt()),
        _ => (f_guess, f_guess),
    };
    [fx, fy, cx, cy]
}

/// Pose of a planar board (z = 0 points `obj`) from undistorted normalized image
/// coordinates, via the homography, orthonormalized (a start for refinement).
pub fn planar_pose(
    obj: &[Point3<f64>],
    normalized: &[Point2<f64>],
) -> Result<Isometry3<f64>, CalibError> {
    let src: Vec<Point2<f64>> = obj.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let h = homography(&src, normalized)?;
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let mut l = 1.0 / h1.norm();
    if (l * h3)[2] < 0.0 {
        l = -l;
    }
    let r1 = h1 * l;
    let r2 = h2 * l;
    let r3 = r1.cross(&r2);
    let t = h3 * l;
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = m.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(CalibError::Degenerate("planar pose"));
    };
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    let rot = UnitQuaternion::from_matrix(&r);
    Ok(Isometry3::from_parts(Translation3::from(t), rot))
}

fn normalize_points(intr: &Intrinsics, px: &[Point2<f64>]) -> Result<Vec<Point2<f64>>, CalibError> {
    px.iter()
        .map(|p| {
            let d = Point2::new((p.x - intr.cx) / intr.fx, (p.y - intr.cy) / intr.fy);
            undistort_normalized(&intr.distortion, d)
                .map_err(|e| CalibError::Geometry(e.to_string()))
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Bundle adjustment
// ---------------------------------------------------------------------------------------

struct Obs<'a> {
    cam: usize,
    view: usize,
    px: &'a [Point2<f64>],
}

struct Problem<'a> {
    obj: &'a [Point3<f64>],
    /// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]` per camera.
    cams: Vec<[f64; 9]>,
    cam_free: Vec<bool>,
    extr: Vec<Isometry3<f64>>,
    views: Vec<Isometry3<f64>>,
    obs: Vec<Obs<'a>>,
}

/// Cost, optional (JᵀJ, Jᵀr), and per-observation squared-residual sums.
type Evaluation = (f64, Option<(DMatrix<f64>, DVector<f64>)>, Vec<f64>);

struct Layout {
    cam_off: Vec<Option<usize>>,
    extr_off: Vec<Option<usize>>,
    view_off: Vec<usize>,
    n: usize,
}

impl Problem<'_> {
    fn layout(&self) -> Layout {
        let mut n = 0;
        let cam_off = self
            .cam_free
            .iter()
            .map(|&f| {
                f.then(|| {
                    n += 9;
                    n - 9
                })
            })
            .collect();
        let extr_off = (0..self.extr.len())
            .map(|c| {
                (c > 0).then(|| {
                    n += 6;
                    n - 6
                })
            })
            .collect();
        let view_off = (0..self.views.len())
            .map(|_| {
                n += 6;
                n - 6
            })
            .collect();
        Layout {
            cam_off,
            extr_off,
            view_off,
            n,
        }
    }

    /// Cost Σ|r|², and optionally JᵀJ, Jᵀr; also per-observation squared sums.
    fn eval(&self, lay: &Layout, want_j: bool) -> Evaluation {
        let n = lay.n;
        let mut h = if want_j {
            DMatrix::<f64>::zeros(n, n)
        } else {
            DMatrix::<f64>::zeros(0, 0)
        };
        let mut g = DVector::<f64>::zeros(if want_j { n } else { 0 });
        let mut cost = 0.0;
        let mut per_obs = Vec::with_capacity(self.obs.len());
        // Column indices and the 2×k Jacobian block of one residual.
        let mut idx: Vec<usize> = Vec::with_capacity(21);
        let mut jc: Vec<Vector2<f64>> = Vec::with_capacity(21);
        for o in &self.obs {
            let k = &self.cams[o.cam];
            let ext = &self.extr[o.cam];
            let vw = &self.views[o.view];
            let rc = ext.rotation.to_rotation_matrix().into_inner();
            let mut sum = 0.0;
            for (x, m) in self.obj.iter().zip(o.px) {
                let rx = vw.rotation * x.coords;
                let p_ref = rx + vw.translation.vector;
                let rp = rc * p_ref;
                let xc = rp + ext.translation.vector;
                let z = if xc.z.abs() < 1e-12 { 1e-12 } else { xc.z };
                let xy = Point2::new(xc.x / z, xc.y / z);
                let (d, jd) = distort_normalized_with_jacobian(&[k[4], k[5], k[6], k[7], k[8]], xy);
                let u = k[0] * d.x + k[2];
                let v = k[1] * d.y + k[3];
                let r = Vector2::new(u - m.x, v - m.y);
                sum += r.norm_squared();
                if !want_j {
                    continue;
                }
                idx.clear();
                jc.clear();
                if let Some(off) = lay.cam_off[o.cam] {
                    jc.push(Vector2::new(d.x, 0.0));
                    jc.push(Vector2::new(0.0, d.y));
                    jc.push(Vector2::new(1.0, 0.0));
                    jc.push(Vector2::new(0.0, 1.0));
                    let jk = distortion_param_jacobian(xy);
                    for c in 0..5 {
                        jc.push(Vector2::new(k[0] * jk[(0, c)], k[1] * jk[(1, c)]));
                    }
                    idx.extend(off..off + 9);
                }
                // ∂(u,v)/∂X_cam
                let jproj = Matrix2x3::new(1.0 / z, 0.0, -xy.x / z, 0.0, 1.0 / z, -xy.y / z);
                let mut jx = jd * jproj;
                jx.row_mut(0).scale_mut(k[0]);
                jx.row_mut(1).scale_mut(k[1]);
                if let Some(off) = lay.extr_off[o.cam] {
                    let jr = jx * (-kestrel_geometry::se3::hat(&rp));
                    for c in 0..3 {
                        jc.push(jr.column(c).into_owned());
                    }
                    for c in 0..3 {
                        jc.push(jx.column(c).into_owned());
                    }
                    idx.extend(off..off + 6);
                }
                let off = lay.view_off[o.view];
                let jt = jx * rc;
                let jr = jt * (-kestrel_geometry::se3::hat(&rx));
                for c in 0..3 {
                    jc.push(jr.column(c).into_owned());
                }
                for c in 0..3 {
                    jc.push(jt.column(c).into_owned());
                }
                idx.extend(off..off + 6);
                for (a, &ia) in idx.iter().enumerate() {
                    g[ia] += jc[a].dot(&r);
                    for (b, &ib) in idx.iter().enumerate().skip(a) {
                        let val = jc[a].dot(&jc[b]);
                        h[(ia, ib)] += val;
                        if ia != ib {
                            h[(ib, ia)] += val;
                        }
                    }
                }
            }
            cost += sum;
            per_obs.push(sum);
        }
        (cost, want_j.then_some((h, g)), per_obs)
    }

    fn apply(&mut self, lay: &Layout, dx: &DVector<f64>) {
        for (c, off) in lay.cam_off.iter().enumerate() {
            if let Some(off) = *off {
                for i in 0..9 {
                    self.cams[c][i] += dx[off + i];
                }
            }
        }
        let upd = |p: &mut Isometry3<f64>, off: usize| {
            let dr = Vector3::new(dx[off], dx[off + 1], dx[off + 2]);
            let dt = Vector3::new(dx[off + 3], dx[off + 4], dx[off + 5]);
            p.rotation = UnitQuaternion::from_scaled_axis(dr) * p.rotation;
            p.translation.vector += dt;
        };
        for (c, off) in lay.extr_off.iter().enumerate() {
            if let Some(off) = *off {
                upd(&mut self.extr[c], off);
            }
        }
        for (v, &off) in lay.view_off.iter().enumerate() {
            upd(&mut self.views[v], off);
        }
    }

    /// Levenberg–Marquardt; returns (iterations, final cost, covariance scale-free
    /// inverse of JᵀJ at the solution).
    fn solve(&mut self, params: &LmParams) -> Result<(usize, f64, DMatrix<f64>), CalibError> {
        let lay = self.layout();
        let mut lambda = 1e-3;
        let (mut cost, _, _) = self.eval(&lay, false);
        let mut it = 0;
        while it < params.max_iter {
            it += 1;
            let (_, hg, _) = self.eval(&lay, true);
            let Some((h, g)) = hg else { break };
            let mut improved = false;
            for _ in 0..12 {
                let mut a = h.clone();
                for i in 0..lay.n {
                    a[(i, i)] += lambda * h[(i, i)].max(1e-12);
                }
                let Some(ch) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let dx = -ch.solve(&g);
                let saved = (self.cams.clone(), self.extr.clone(), self.views.clone());
                self.apply(&lay, &dx);
                let (new_cost, _, _) = self.eval(&lay, false);
                if new_cost.is_finite() && new_cost < cost {
                    let rel = (cost - new_cost) / cost.max(1e-300);
                    cost = new_cost;
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = true;
                    if rel < params.rel_tol {
                        improved = false; // converged
                    }
                    break;
                }
                (self.cams, self.extr, self.views) = saved;
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        let (_, hg, _) = self.eval(&lay, true);
        let cov = hg
            .and_then(|(h, _)| h.cholesky().map(|c| c.inverse()))
            .ok_or(CalibError::Degenerate("normal equations at the solution"))?;
        Ok((it, cost, cov))
    }
}

fn intr_array(i: &Intrinsics) -> [f64; 9] {
    let d = i.distortion;
    [i.fx, i.fy, i.cx, i.cy, d[0], d[1], d[2], d[3], d[4]]
}

fn intr_from(a: &[f64; 9], width: u32, height: u32) -> Intrinsics {
    Intrinsics {
        width,
        height,
        fx: a[0],
        fy: a[1],
        cx: a[2],
        cy: a[3],
        distortion: [a[4], a[5], a[6], a[7], a[8]],
    }
}

fn check_views(obj: &[Point3<f64>], views: &[&[Point2<f64>]]) -> Result<(), CalibError> {
    if obj.len() < 4 {
        return Err(CalibError::TooFewPoints {
            what: "board",
            got: obj.len(),
            need: 4,
        });
    }
    if let Some(p) = obj
        .iter()
        .find(|p| p.z != 0.0 || !p.x.is_finite() || !p.y.is_finite())
    {
        return Err(CalibError::BadInput(format!(
            "board points must be planar (z = 0) and finite; got {p}"
        )));
    }
    for (i, v) in views.iter().enumerate() {
        if v.len() != obj.len() {
            return Err(CalibError::BadInput(format!(
                "view {i} has {} corners, the board has {}",
                v.len(),
                obj.len()
            )));
        }
        if v.iter().any(|p| !p.x.is_finite() || !p.y.is_finite()) {
            return Err(CalibError::BadInput(format!(
                "view {i} has a non-finite corner"
            )));
        }
    }
    Ok(())
}

/// Calibrates one camera from ≥ 3 views of a planar board: Zhang's closed form (or,
/// when that is degenerate, OpenCV's centred start), then LM over K, the five
/// distortion coefficients and every view's pose.
pub fn calibrate_camera(
    obj: &[Point3<f64>],
    views: &[Vec<Point2<f64>>],
    width: u32,
    height: u32,
    params: &LmParams,
) -> Result<CameraCalibration, CalibError> {
    let refs: Vec<&[Point2<f64>]> = views.iter().map(|v| v.as_slice()).collect();
    check_views(obj, &refs)?;
    if views.len() < 3 {
        return Err(CalibError::TooFewViews {
            got: views.len(),
            need: 3,
        });
    }
    if width == 0 || height == 0 {
        return Err(CalibError::BadInput("image size must be positive".into()));
    }
    let src: Vec<Point2<f64>> = obj.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let hs: Vec<Matrix3<f64>> = views
        .iter()
        .map(|v| homography(&src, v))
        .collect::<Result<_, _>>()?;
    let size = width.max(height) as f64;
    let k0 = match zhang_intrinsics(&hs, width, height) {
        Ok(k)
            if k[0] > 0.05 * size
                && k[1] > 0.05 * size
                && k[0] < 50.0 * size
                && k[1] < 50.0 * size
                && (k[0] / k[1]).abs() < 3.0
                && k[2].abs() < 2.0 * width as f64
                && k[3].abs() < 2.0 * height as f64 =>
        {
            k
        }
        _ => centre_intrinsics(&hs, width, height),
    };
    let mut best: Option<CameraCalibration> = None;
    for start in [k0, centre_intrinsics(&hs, width, height)] {
        let res = refine_camera(obj, views, width, height, start, params);
        if let Ok(r) = res
            && best.as_ref().is_none_or(|b| r.rms_px < b.rms_px)
        {
            best = Some(r);
        }
        if best.as_ref().is_some_and(|b| b.rms_px < 5.0) {
            break;
        }
    }
    best.ok_or(CalibError::Degenerate("intrinsic calibration"))
}

fn refine_camera(
    obj: &[Point3<f64>],
    views: &[Vec<Point2<f64>>],
    width: u32,
    height: u32,
    k0: [f64; 4],
    params: &LmParams,
) -> Result<CameraCalibration, CalibError> {
    let intr0 = Intrinsics {
        width,
        height,
        fx: k0[0],
        fy: k0[1],
        cx: k0[2],
        cy: k0[3],
        distortion: [0.0; 5],
    };
    let poses: Vec<Isometry3<f64>> = views
        .iter()
        .map(|v| planar_pose(obj, &normalize_points(&intr0, v)?))
        .collect::<Result<_, _>>()?;
    let mut prob = Problem {
        obj,
        cams: vec![intr_array(&intr0)],
        cam_free: vec![true],
        extr: vec![Isometry3::identity()],
        views: poses,
        obs: views
            .iter()
            .enumerate()
            .map(|(i, v)| Obs {
                cam: 0,
                view: i,
                px: v,
            })
            .collect(),
    };
    let (iterations, cost, cov) = prob.solve(params)?;
    let m = 2 * obj.len() * views.len();
    let n = 9 + 6 * views.len();
    let sigma2 = cost / (m.saturating_sub(n).max(1)) as f64;
    let mut std = [0.0; 9];
    for (i, s) in std.iter_mut().enumerate() {
        *s = (sigma2 * cov[(i, i)]).max(0.0).sqrt();
    }
    let (_, _, per_obs) = prob.eval(&prob.layout(), false);
    let per_view_rms_px = per_obs
        .iter()
        .map(|s| (s / obj.len() as f64).sqrt())
        .collect();
    Ok(CameraCalibration {
        intrinsics: intr_from(&prob.cams[0], width, height),
        intrinsics_std: std,
        rms_px: (cost / (obj.len() * views.len()) as f64).sqrt(),
        per_view_rms_px,
        cam_from_board: prob.views.clone(),
        iterations,
    })
}

/// Calibrates the extrinsics of N ≥ 2 cameras relative to camera 0 from views of a
/// board seen by several cameras at once. `observations[view][camera]` holds the
/// corners (or `None` when that camera did not find the board). Each camera must share
/// at least one view with camera 0. With `refine_intrinsics` the intrinsics are refined
/// jointly, otherwise they stay fixed (OpenCV `CALIB_FIX_INTRINSIC`).
pub fn calibrate_rig(
    obj: &[Point3<f64>],
    intrinsics: &[Intrinsics],
    observations: &[Vec<Option<Vec<Point2<f64>>>>],
    refine_intrinsics: bool,
    params: &LmParams,
) -> Result<RigCalibration, CalibError> {
    let nc = intrinsics.len();
    if nc < 2 {
        return Err(CalibError::BadInput(format!(
            "a rig calibration needs ≥ 2 cameras, got {nc}"
        )));
    }
    if let Some((v, row)) = observations.iter().enumerate().find(|(_, r)| r.len() != nc) {
        return Err(CalibError::BadInput(format!(
            "view {v} lists {} cameras, the rig has {nc}",
            row.len()
        )));
    }
    let all: Vec<&[Point2<f64>]> = observations
        .iter()
        .flat_map(|r| r.iter().flatten().map(|v| v.as_slice()))
        .collect();
    check_views(obj, &all)?;
    // Per (view, camera) board poses from the fixed intrinsics.
    let mut cam_from_board: Vec<Vec<Option<Isometry3<f64>>>> = Vec::new();
    for row in observations {
        let mut r = Vec::with_capacity(nc);
        for (c, o) in row.iter().enumerate() {
            r.push(match o {
                Some(px) => Some(planar_pose(obj, &normalize_points(&intrinsics[c], px)?)?),
                None => None,
            });
        }
        cam_from_board.push(r);
    }
    // Extrinsic start: rotation/translation averaged over the views shared with camera
    // 0 that agree with each other. Each shared view proposes `cam_c_from_cam_0`; the
    // proposal that carries the most other views' boards from camera 0 onto camera c's
    // corners (transfer RMS within MAX_TRANSFER_FRACTION of the board's size) wins, and
    // the views it does not carry are left out and reported.
    let mut observations: Vec<Vec<Option<Vec<Point2<f64>>>>> = observations.to_vec();
    let mut rejected = Vec::new();
    let mut extr = vec![Isometry3::identity(); nc];
    for (c, e) in extr.iter_mut().enumerate().skip(1) {
        let shared: Vec<(usize, Isometry3<f64>, Isometry3<f64>)> = cam_from_board
            .iter()
            .enumerate()
            .filter_map(|(v, r)| match (&r[0], &r[c]) {
                (Some(p0), Some(pc)) => Some((v, *p0, pc * p0.inverse())),
                _ => None,
            })
            .collect();
        if shared.is_empty() {
            return Err(CalibError::TooFewViews { got: 0, need: 1 });
        }
        let transfer = |rel: &Isometry3<f64>, v: usize, p0: &Isometry3<f64>| -> (f64, f64) {
            let Some(px) = observations[v][c].as_ref() else {
                return (f64::INFINITY, 1.0);
            };
            let pred = reproject(&intrinsics[c], &(rel * p0), obj);
            let n = px.len() as f64;
            let rms = (pred
                .iter()
                .zip(px)
                .map(|(a, b)| (a - b).norm_squared())
                .sum::<f64>()
                / n)
                .sqrt();
            let (mx, my) = (
                px.iter().map(|p| p.x).sum::<f64>() / n,
                px.iter().map(|p| p.y).sum::<f64>() / n,
            );
            let size = (px
                .iter()
                .map(|p| (p.x - mx).powi(2) + (p.y - my).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            (rms, size)
        };
        let mut best: Option<(usize, f64, Vec<bool>, Vec<f64>)> = None;
        for (_, _, rel) in &shared {
            let mut inl = Vec::with_capacity(shared.len());
            let mut errs = Vec::with_capacity(shared.len());
            let mut total = 0.0;
            for (u, p0, _) in &shared {
                let (rms, size) = transfer(rel, *u, p0);
                let ok = rms <= MAX_TRANSFER_FRACTION * size;
                if ok {
                    total += rms;
                }
                inl.push(ok);
                errs.push(rms);
            }
            let count = inl.iter().filter(|&&b| b).count();
            if best
                .as_ref()
                .is_none_or(|b| count > b.0 || (count == b.0 && total < b.1))
            {
                best = Some((count, total, inl, errs));
            }
        }
        let Some((_, _, inl, errs)) = best else {
            return Err(CalibError::TooFewViews { got: 0, need: 1 });
        };
        let mut rel_in = Vec::new();
        for ((v, _, rel), (ok, err)) in shared.iter().zip(inl.iter().zip(&errs)) {
            if *ok {
                rel_in.push(*rel);
            } else {
                rejected.push(RejectedObservation {
                    view: *v,
                    camera: c,
                    transfer_rms_px: *err,
                });
                observations[*v][c] = None;
                cam_from_board[*v][c] = None;
            }
        }
        *e = average_pose(&rel_in);
    }
    rejected.sort_by_key(|r| (r.view, r.camera));
    let mut views = Vec::new();
    let mut obs = Vec::new();
    for (v, row) in observations.iter().enumerate() {
        if row.iter().filter(|o| o.is_some()).count() < 2 && rejected.iter().any(|r| r.view == v) {
            // Nothing left that ties cameras together (its other camera was rejected).
            continue;
        }
        let Some(c) = (0..nc).find(|&c| row[c].is_some()) else {
            continue;
        };
        let Some(p) = cam_from_board[v][c] else {
            continue;
        };
        let view_idx = views.len();
        views.push(extr[c].inverse() * p);
        for (cam, o) in row.iter().enumerate() {
            if let Some(px) = o {
                obs.push(Obs {
                    cam,
                    view: view_idx,
                    px,
                });
            }
        }
    }
    if views.is_empty() {
        return Err(CalibError::TooFewViews { got: 0, need: 1 });
    }
    let nviews = views.len();
    let mut prob = Problem {
        obj,
        cams: intrinsics.iter().map(intr_array).collect(),
        cam_free: vec![refine_intrinsics; nc],
        extr,
        views,
        obs,
    };
    let (iterations, cost, cov) = prob.solve(params)?;
    let lay = prob.layout();
    let m: usize = 2 * obj.len() * prob.obs.len();
    let sigma2 = cost / (m.saturating_sub(lay.n).max(1)) as f64;
    let extrinsics_std = lay
        .extr_off
        .iter()
        .map(|o| {
            let mut s = [0.0; 6];
            if let Some(off) = *o {
                for (i, v) in s.iter_mut().enumerate() {
                    *v = (sigma2 * cov[(off + i, off + i)]).max(0.0).sqrt();
                }
            }
            s
        })
        .collect();
    let (_, _, per_obs) = prob.eval(&lay, false);
    let npts = obj.len() as f64;
    let mut cam_sum = vec![(0.0, 0usize); nc];
    let mut view_sum = vec![(0.0, 0usize); nviews];
    for (o, s) in prob.obs.iter().zip(&per_obs) {
        cam_sum[o.cam].0 += s;
        cam_sum[o.cam].1 += 1;
        view_sum[o.view].0 += s;
        view_sum[o.view].1 += 1;
    }
    let rms = |(s, k): (f64, usize)| {
        if k == 0 {
            0.0
        } else {
            (s / (k as f64 * npts)).sqrt()
        }
    };
    Ok(RigCalibration {
        intrinsics: prob
            .cams
            .iter()
            .zip(intrinsics)
            .map(|(a, i)| intr_from(a, i.width, i.height))
            .collect(),
        cam_from_ref: prob.extr.clone(),
        extrinsics_std,
        rms_px: (cost / (prob.obs.len() as f64 * npts)).sqrt(),
        per_camera_views: cam_sum.iter().map(|c| c.1).collect(),
        per_camera_rms_px: cam_sum.into_iter().map(rms).collect(),
        per_view_rms_px: view_sum.into_iter().map(rms).collect(),
        iterations,
        rejected,
    })
}

/// Chordal mean of rotations (sign-aligned quaternion sum) and mean translation.
fn average_pose(poses: &[Isometry3<f64>]) -> Isometry3<f64> {
    let q0 = poses[0].rotation.into_inner();
    let mut qs = nalgebra::Vector4::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        let q = p.rotation.into_inner();
        let v = if q.coords.dot(&q0.coords) < 0.0 {
            -q.coords
        } else {
            q.coords
        };
        qs += v;
        t += p.translation.vector;
    }
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(qs));
    Isometry3::from_parts(Translation3::from(t / poses.len() as f64), q)
}

/// Reprojects board points through intrinsics and a `cam_from_board` pose (pixels).
pub fn reproject(
    intr: &Intrinsics,
    cam_from_board: &Isometry3<f64>,
    obj: &[Point3<f64>],
) -> Vec<Point2<f64>> {
    obj.iter()
        .map(|p| {
            let x = cam_from_board * p;
            let xy = Point2::new(x.x / x.z, x.y / x.z);
            let d = kestrel_geometry::distort_normalized(&intr.distortion, xy);
            Point2::new(intr.fx * d.x + intr.cx, intr.fy * d.y + intr.cy)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    /// The analytic JᵀJ and Jᵀr equal those from central differences of the residuals.
    /// Step 1e-6 on parameters of order 1–500: the central-difference truncation error
    /// is O(h²·r‴) ≈ 1e-12·|r‴| and the rounding error ≈ ε·|r|/h ≈ 1e-10·|r|, so a
    /// relative agreement of 1e-5 on the entries is a loose bound.
    #[test]
    fn analytic_jacobian_matches_central_differences() {
        let obj: Vec<Point3<f64>> = (0..12)
            .map(|k| Point3::new((k % 4) as f64 * 0.03, (k / 4) as f64 * 0.03, 0.0))
            .collect();
        let px: Vec<Point2<f64>> = (0..12)
            .map(|k| Point2::new(300.0 + k as f64, 200.0 - k as f64))
            .collect();
        let view = Isometry3::from_parts(
            Translation3::new(-0.05, 0.02, 0.6),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.3, 0.1)),
        );
        let extr = Isometry3::from_parts(
            Translation3::new(-0.1, 0.01, 0.02),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.01, 0.05, -0.02)),
        );
        let cam = [600.0, 590.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.002, 0.01];
        let prob = Problem {
            obj: &obj,
            cams: vec![cam, cam],
            cam_free: vec![true, true],
            extr: vec![Isometry3::identity(), extr],
            views: vec![view],
            obs: vec![
                Obs {
                    cam: 0,
                    view: 0,
                    px: &px,
                },
                Obs {
                    cam: 1,
                    view: 0,
                    px: &px,
                },
            ],
        };
        let lay = prob.layout();
        let (_, hg, _) = prob.eval(&lay, true);
        let (h, g) = hg.unwrap();
        // Numeric Jacobian of the stacked residuals.
        let resid = |p: &Problem| -> DVector<f64> {
            let mut r = Vec::new();
            for o in &p.obs {
                let k = &p.cams[o.cam];
                let i = intr_from(k, 640, 480);
                let pose = p.extr[o.cam] * p.views[o.view];
                for (q, m) in reproject(&i, &pose, p.obj).iter().zip(o.px) {
                    r.push(q.x - m.x);
                    r.push(q.y - m.y);
                }
            }
            DVector::from_vec(r)
        };
        let r0 = resid(&prob);
        let mut j = DMatrix::<f64>::zeros(r0.len(), lay.n);
        for c in 0..lay.n {
            let step = 1e-6;
            let mut dx = DVector::<f64>::zeros(lay.n);
            dx[c] = step;
            let mut pp = Problem {
                obj: &obj,
                cams: prob.cams.clone(),
                cam_free: prob.cam_free.clone(),
                extr: prob.extr.clone(),
                views: prob.views.clone(),
                obs: vec![
                    Obs {
                        cam: 0,
                        view: 0,
                        px: &px,
                    },
                    Obs {
                        cam: 1,
                        view: 0,
                        px: &px,
                    },
                ],
            };
            pp.apply(&lay, &dx);
            let rp = resid(&pp);
            dx[c] = -step;
            let mut pm = Problem {
                obj: &obj,
                cams: prob.cams.clone(),
                cam_free: prob.cam_free.clone(),
                extr: prob.extr.clone(),
                views: prob.views.clone(),
                obs: vec![
                    Obs {
                        cam: 0,
                        view: 0,
                        px: &px,
                    },
                    Obs {
                        cam: 1,
                        view: 0,
                        px: &px,
                    },
                ],
            };
            pm.apply(&lay, &dx);
            let rm = resid(&pm);
            j.set_column(c, &((rp - rm) / (2.0 * step)));
        }
        let hn = j.transpose() * &j;
        let gn = j.transpose() * &r0;
        let scale_h = hn.amax();
        let scale_g = gn.amax();
        assert!((h - hn).amax() <= 1e-5 * scale_h, "JᵀJ differs");
        assert!((g - gn).amax() <= 1e-5 * scale_g, "Jᵀr differs");
    }
}
