//! Pinhole camera with OpenCV / Brown–Conrady distortion `[k1, k2, p1, p2, k3]`.
//!
//! # Frames and coordinates
//!
//! - **Reference frame** (`ref`): camera 0 of the rig.
//! - **Camera frame** (`cam`): x right, y down, z forward (OpenCV). A point maps as
//!   `point_in_cam = cam_from_ref * point_in_ref = R · point_in_ref + t`.
//! - **Normalized coordinates** (`xy`): `(x, y) = (X/Z, Y/Z)` of a point in the camera
//!   frame, *undistorted* (ideal pinhole) unless the name says `dist`.
//! - **Distorted normalized coordinates** (`xy_dist`): the OpenCV model applied to `xy`:
//!   with `r² = x² + y²`, `radial = 1 + k1 r² + k2 r⁴ + k3 r⁶`,
//!   `x_d = x·radial + 2 p1 x y + p2 (r² + 2x²)`,
//!   `y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y`.
//! - **Pixels** (`px`): `(u, v)`, u right, v down, `(0, 0)` is the *centre* of the
//!   top-left pixel; `u = fx·x_d + cx`, `v = fy·y_d + cy` (no skew).
//!
//! A detected blob centre is a distorted pixel; [`Camera::undistort_pixel`] turns it into
//! undistorted normalized coordinates, [`Camera::project`] goes the other way.

use nalgebra::{Isometry3, Matrix2, Matrix2x3, Matrix3, Point2, Point3, SMatrix, Vector2, Vector3};

use kestrel_types::{CameraSpec, Intrinsics, Rig};

use crate::GeometryError;

/// Points with a camera-frame depth `z` at or below this (metres) are "behind the camera"
/// and do not project.
pub const MIN_DEPTH_M: f64 = 1e-9;

/// Convergence tolerance of [`Camera::undistort`] on `|distort(xy) − xy_dist|∞`, in
/// normalized units, for `|xy_dist|∞ ≤ 1` (scaled by `|xy_dist|∞` beyond). At VGA with
/// fx ≈ 554 px this is ≈ 6e-10 px, far below any detector's noise.
pub const UNDISTORT_TOL: f64 = 1e-12;

const NEWTON_MAX_ITERS: usize = 30;
const FIXED_POINT_MAX_ITERS: usize = 300;

/// One calibrated camera: intrinsics, distortion and pose in the reference frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics and distortion `[k1, k2, p1, p2, k3]`.
    pub intrinsics: Intrinsics,
    /// `point_in_cam = cam_from_ref * point_in_ref`.
    pub cam_from_ref: Isometry3<f64>,
}

/// The OpenCV distortion of undistorted normalized coordinates (see the module docs).
#[inline]
pub fn distort_normalized(distortion: &[f64; 5], xy: Point2<f64>) -> Point2<f64> {
    let [k1, k2, p1, p2, k3] = *distortion;
    let (x, y) = (xy.x, xy.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    Point2::new(
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// The distortion and its 2×2 Jacobian `∂xy_dist/∂xy` (rows: x_d, y_d; columns: x, y).
#[inline]
pub fn distort_normalized_with_jacobian(
    distortion: &[f64; 5],
    xy: Point2<f64>,
) -> (Point2<f64>, Matrix2<f64>) {
    let [k1, k2, p1, p2, k3] = *distortion;
    let (x, y) = (xy.x, xy.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    // d radial / d(r²)
    let dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    let cross = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
    let j = Matrix2::new(
        radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x,
        cross,
        cross,
        radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x,
    );
    (Point2::new(xd, yd), j)
}

/// Jacobian of the distorted normalized point w.r.t. the distortion coefficients
/// `[k1, k2, p1, p2, k3]` (2×5), for calibration.
#[inline]
pub fn distortion_param_jacobian(xy: Point2<f64>) -> SMatrix<f64, 2, 5> {
    let (x, y) = (xy.x, xy.y);
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    SMatrix::<f64, 2, 5>::new(
        x * r2,
        x * r4,
        2.0 * x * y,
        r2 + 2.0 * x * x,
        x * r6,
        y * r2,
        y * r4,
        r2 + 2.0 * y * y,
        2.0 * x * y,
        y * r6,
    )
}

/// Projects a camera-frame point to distorted pixels with the given intrinsics;
/// `None` when the point is behind the camera (`z ≤ MIN_DEPTH_M`).
#[inline]
pub fn project_point(intrinsics: &Intrinsics, point_in_cam: &Point3<f64>) -> Option<Point2<f64>> {
    if point_in_cam.z.is_nan() || point_in_cam.z <= MIN_DEPTH_M {
        return None;
    }
    let xy = Point2::new(
        point_in_cam.x / point_in_cam.z,
        point_in_cam.y / point_in_cam.z,
    );
    let d = distort_normalized(&intrinsics.distortion, xy);
    Some(Point2::new(
        intrinsics.fx * d.x + intrinsics.cx,
        intrinsics.fy * d.y + intrinsics.cy,
    ))
}

/// Checks that intrinsics describe a camera: finite values, positive focal lengths and
/// image size.
pub fn validate_intrinsics(intrinsics: &Intrinsics) -> Result<(), GeometryError> {
    let i = intrinsics;
    if i.width == 0 || i.height == 0 {
        return Err(GeometryError::InvalidIntrinsics {
            what: format!(
                "image size {}x{}: expected width and height > 0",
                i.width, i.height
            ),
        });
    }
    for (name, v) in [("fx", i.fx), ("fy", i.fy)] {
        if !v.is_finite() || v <= 0.0 {
            return Err(GeometryError::InvalidIntrinsics {
                what: format!("{name} = {v}: expected a finite focal length > 0 pixels"),
            });
        }
    }
    for (name, v) in [("cx", i.cx), ("cy", i.cy)] {
        if !v.is_finite() {
            return Err(GeometryError::InvalidIntrinsics {
                what: format!("{name} = {v}: expected a finite principal point"),
            });
        }
    }
    if i.distortion.iter().any(|d| !d.is_finite()) {
        return Err(GeometryError::InvalidIntrinsics {
            what: format!(
                "distortion = {:?}: expected 5 finite coefficients",
                i.distortion
            ),
        });
    }
    Ok(())
}

/// Cameras for every camera of a rig, in rig order (camera 0 first).
pub fn cameras_from_rig(rig: &Rig) -> Vec<Camera> {
    rig.cameras.iter().map(Camera::new).collect()
}

impl Camera {
    /// A camera from a rig entry (no validation; see [`Camera::try_new`]).
    pub fn new(spec: &CameraSpec) -> Camera {
        Camera {
            intrinsics: spec.intrinsics,
            cam_from_ref: spec.cam_from_ref,
        }
    }

    /// A camera from a rig entry, checking the intrinsics ([`validate_intrinsics`]).
    pub fn try_new(spec: &CameraSpec) -> Result<Camera, GeometryError> {
        validate_intrinsics(&spec.intrinsics)?;
        Ok(Camera::new(spec))
    }

    /// A camera from its parts.
    pub fn from_parts(intrinsics: Intrinsics, cam_from_ref: Isometry3<f64>) -> Camera {
        Camera {
            intrinsics,
            cam_from_ref,
        }
    }

    /// A camera at `eye_in_ref` looking at `target_in_ref`, with `up_in_ref` appearing
    /// up in the image (towards −v; it need not be orthogonal to the viewing direction).
    /// Errors (`Degenerate`) if eye and target coincide or `up` is parallel to the view.
    pub fn look_at(
        intrinsics: Intrinsics,
        eye_in_ref: &Point3<f64>,
        target_in_ref: &Point3<f64>,
        up_in_ref: &Vector3<f64>,
    ) -> Result<Camera, GeometryError> {
        let z = target_in_ref - eye_in_ref;
        let (zn, upn) = (z.norm(), up_in_ref.norm());
        if zn.is_nan() || upn.is_nan() || zn <= 1e-12 || upn <= 1e-12 {
            return Err(GeometryError::Degenerate {
                what: "look_at: eye equals target or up is zero",
            });
        }
        let z = z / zn;
        let x = (-up_in_ref / upn).cross(&z);
        if x.norm().is_nan() || x.norm() <= 1e-9 {
            return Err(GeometryError::Degenerate {
                what: "look_at: up is parallel to the viewing direction",
            });
        }
        let x = x.normalize();
        let y = z.cross(&x);
        // Columns of ref_from_cam are the camera axes in ref; cam_from_ref = its transpose.
        let ref_from_cam = Matrix3::from_columns(&[x, y, z]);
        let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(ref_from_cam.transpose()),
        );
        let t = -(rot * eye_in_ref.coords);
        Ok(Camera::from_parts(
            intrinsics,
            Isometry3::from_parts(nalgebra::Translation3::from(t), rot),
        ))
    }

    /// The intrinsic matrix `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        let i = &self.intrinsics;
        Matrix3::new(i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0)
    }

    /// The camera centre in the reference frame, metres (`−Rᵀ t`).
    pub fn center_in_ref(&self) -> Point3<f64> {
        self.cam_from_ref.inverse_transform_point(&Point3::origin())
    }

    /// Applies the distortion model to undistorted normalized coordinates.
    #[inline]
    pub fn distort(&self, xy_undist: Point2<f64>) -> Point2<f64> {
        distort_normalized(&self.intrinsics.distortion, xy_undist)
    }

    /// Whether `xy_undist` lies in the usable region of the distortion model: positive
    /// radial factor and a distortion Jacobian with positive determinant (the model has not
    /// folded over). Points outside cannot be recovered by [`Camera::undistort`]; a renderer
    /// should not draw them.
    pub fn distortion_valid_at(&self, xy_undist: Point2<f64>) -> bool {
        let [k1, k2, _, _, k3] = self.intrinsics.distortion;
        let r2 = xy_undist.coords.norm_squared();
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let (_, j) = self.distort_with_jacobian(xy_undist);
        radial > 0.0 && j.determinant() > 0.0
    }

    /// [`Camera::distort`] and its Jacobian `∂xy_dist/∂xy_undist` (2×2).
    #[inline]
    pub fn distort_with_jacobian(&self, xy_undist: Point2<f64>) -> (Point2<f64>, Matrix2<f64>) {
        distort_normalized_with_jacobian(&self.intrinsics.distortion, xy_undist)
    }

    /// Inverts the distortion: the undistorted normalized point whose distortion is
    /// `xy_dist`.
    ///
    /// Damped Newton on `distort(xy) − xy_dist = 0` from `xy = xy_dist`; if Newton fails
    /// (singular Jacobian, no progress), a fixed-point iteration
    /// `xy ← (xy_dist − tangential(xy)) / radial(xy)` (OpenCV's) takes over. Converged
    /// means `|distort(xy) − xy_dist|∞ ≤ UNDISTORT_TOL · max(1, |xy_dist|∞)`. The solution
    /// must also lie on the lens's usable branch (positive radial factor and a
    /// distortion Jacobian with positive determinant); a distorted point beyond the
    /// model's fold has no such preimage. Otherwise
    /// [`GeometryError::UndistortionDidNotConverge`].
    pub fn undistort(&self, xy_dist: Point2<f64>) -> Result<Point2<f64>, GeometryError> {
        undistort_normalized(&self.intrinsics.distortion, xy_dist)
    }

    /// Undistorted normalized → pixel with `K` only (no distortion).
    #[inline]
    pub fn pixel_from_normalized(&self, xy: Point2<f64>) -> Point2<f64> {
        let i = &self.intrinsics;
        Point2::new(i.fx * xy.x + i.cx, i.fy * xy.y + i.cy)
    }

    /// Pixel → normalized with `K⁻¹` only (no distortion): a distorted pixel gives
    /// distorted normalized coordinates.
    #[inline]
    pub fn normalized_from_pixel(&self, px: Point2<f64>) -> Point2<f64> {
        let i = &self.intrinsics;
        Point2::new((px.x - i.cx) / i.fx, (px.y - i.cy) / i.fy)
    }

    /// A distorted pixel (a detected centre) → undistorted normalized coordinates.
    pub fn undistort_pixel(&self, px: Point2<f64>) -> Result<Point2<f64>, GeometryError> {
        if !px.x.is_finite() || !px.y.is_finite() {
            return Err(GeometryError::NonFinite { what: "pixel" });
        }
        self.undistort(self.normalized_from_pixel(px))
    }

    /// The projection of a sphere's centre (distorted pixels) from the centre of its
    /// image, `conic_centre_px`, and the radius of the disc with its image's area,
    /// `radius_px`: what a detector measures of a ball.
    ///
    /// A sphere's perspective image is a conic, off the optical axis an ellipse whose
    /// centre lies farther from the principal point than the projected sphere centre. In
    /// the undistorted normalized plane, along the radial direction the image spans
    /// `[tan(θ − α), tan(θ + α)]` (`θ` the centre's angle off the axis, `α` the sphere's
    /// angular radius), so its centre lies at `c = sin 2θ / (cos 2θ + cos 2α)`, and
    /// `tan θ = 2c cos²α / (1 + √(1 + c² sin² 2α))`. The shift is second order in `α`:
    /// ≈ `r² / f · sin θ` px for an image of radius `r` px at focal length `f`
    /// (0.02 px for `r` = 5 px 25° off the axis at `f` = 554 px; 0.08 px at `r` = 10 px,
    /// 1.2 px for a 40-px ball in a photo).
    /// `α` comes from the image's area `π r_n² = π sin²α cos α / (cos²θ − sin²α)^{3/2}`
    /// (`r_n` the radius in normalized units), solved with `θ` by joint fixed-point rounds.
    /// The distortion's own bending of the
    /// image (its centre is not the distorted conic centre) is not modelled. A radius that
    /// is not positive and finite leaves the centre as it is.
    pub fn sphere_centre_px(
        &self,
        conic_centre_px: Point2<f64>,
        radius_px: f64,
    ) -> Result<Point2<f64>, GeometryError> {
        let xy = self.undistort_pixel(conic_centre_px)?;
        let c = xy.coords.norm();
        if !(radius_px.is_finite() && radius_px > 0.0) || c == 0.0 {
            return Ok(conic_centre_px);
        }
        let i = &self.intrinsics;
        let r_n = radius_px / (i.fx * i.fy).sqrt();
        // α from the area and θ from α, together by fixed-point rounds from tan θ = c,
        // α = 0 (each gains a factor ≈ α² tan² θ: three leave < 1e-6 px at α = 0.06), in
        // `sin α` and `cos² α = 1 − sin² α` (square roots only: this runs for every view
        // the geometry uses).
        let (mut scale, mut sin_a) = (1.0, 0.0f64);
        for _ in 0..3 {
            let cos2_theta = 1.0 / (1.0 + (c * scale).powi(2));
            let q = (cos2_theta - sin_a * sin_a).max(0.0).sqrt();
            let cos2_a = 1.0 - sin_a * sin_a;
            sin_a =
                (r_n * q * q.sqrt() / cos2_a.sqrt().sqrt()).min(std::f64::consts::FRAC_1_SQRT_2);
            let cos2_a = 1.0 - sin_a * sin_a;
            let c_sin_2a = 2.0 * c * sin_a * cos2_a.sqrt();
            scale = 2.0 * cos2_a / (1.0 + (1.0 + c_sin_2a * c_sin_2a).sqrt());
        }
        Ok(self.pixel_from_normalized(self.distort(Point2::from(xy.coords * scale))))
    }

    /// A distorted pixel → the unit ray through it, camera frame (z > 0).
    pub fn unproject(&self, px: Point2<f64>) -> Result<Vector3<f64>, GeometryError> {
        let xy = self.undistort_pixel(px)?;
        Ok(Vector3::new(xy.x, xy.y, 1.0).normalize())
    }

    /// A camera-frame point → distorted pixel; `None` behind the camera
    /// (`z ≤ MIN_DEPTH_M`).
    ///
    /// The distortion polynomial is evaluated wherever asked: far outside the
    /// calibrated field of view a strongly distorting model can fold back into the
    /// image; callers that render wide angles should check the field of view.
    #[inline]
    pub fn project_cam(&self, point_in_cam: &Point3<f64>) -> Option<Point2<f64>> {
        project_point(&self.intrinsics, point_in_cam)
    }

    /// A reference-frame point → distorted pixel; `None` behind the camera.
    #[inline]
    pub fn project(&self, point_in_ref: &Point3<f64>) -> Option<Point2<f64>> {
        self.project_cam(&(self.cam_from_ref * point_in_ref))
    }

    /// A camera-frame point → distorted pixel and `∂px/∂point_in_cam` (2×3, pixels per
    /// metre); `None` behind the camera.
    pub fn project_cam_with_jacobian(
        &self,
        point_in_cam: &Point3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let p = point_in_cam;
        if p.z.is_nan() || p.z <= MIN_DEPTH_M {
            return None;
        }
        let iz = 1.0 / p.z;
        let xy = Point2::new(p.x * iz, p.y * iz);
        let (d, jd) = self.distort_with_jacobian(xy);
        let i = &self.intrinsics;
        // ∂xy/∂p = [[1/z, 0, −x/z²], [0, 1/z, −y/z²]]
        let jn = Matrix2x3::new(iz, 0.0, -xy.x * iz, 0.0, iz, -xy.y * iz);
        let jf = Matrix2::new(i.fx, 0.0, 0.0, i.fy);
        Some((
            Point2::new(i.fx * d.x + i.cx, i.fy * d.y + i.cy),
            jf * jd * jn,
        ))
    }

    /// A reference-frame point → distorted pixel and `∂px/∂point_in_ref` (2×3, pixels per
    /// metre, analytic); `None` behind the camera. Used by triangulation refinement.
    pub fn project_with_jacobian(
        &self,
        point_in_ref: &Point3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let (px, j_cam) = self.project_cam_with_jacobian(&(self.cam_from_ref * point_in_ref))?;
        Some((
            px,
            j_cam * self.cam_from_ref.rotation.to_rotation_matrix().matrix(),
        ))
    }

    /// Depth (camera-frame z, metres) of a reference-frame point.
    #[inline]
    pub fn depth_of(&self, point_in_ref: &Point3<f64>) -> f64 {
        (self.cam_from_ref * point_in_ref).z
    }
}

/// [`Camera::undistort`] on bare distortion coefficients.
pub fn undistort_normalized(
    distortion: &[f64; 5],
    xy_dist: Point2<f64>,
) -> Result<Point2<f64>, GeometryError> {
    if !xy_dist.x.is_finite() || !xy_dist.y.is_finite() {
        return Err(GeometryError::NonFinite {
            what: "distorted normalized point",
        });
    }
    if distortion.iter().all(|&d| d == 0.0) {
        return Ok(xy_dist);
    }
    let target = xy_dist.coords;
    let tol = UNDISTORT_TOL * target.amax().max(1.0);
    let residual_at = |xy: &Vector2<f64>| -> (Vector2<f64>, Matrix2<f64>) {
        let (d, j) = distort_normalized_with_jacobian(distortion, Point2::from(*xy));
        (d.coords - target, j)
    };
    let on_good_branch = |xy: &Vector2<f64>, j: &Matrix2<f64>| -> bool {
        let [k1, k2, _, _, k3] = *distortion;
        let r2 = xy.norm_squared();
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        radial > 0.0 && j.determinant() > 0.0
    };

    // --- damped Newton ---
    let mut xy = target;
    let (mut f, mut j) = residual_at(&xy);
    let mut err = f.amax();
    let mut iterations = 0;
    let mut newton_ok = false;
    while iterations < NEWTON_MAX_ITERS {
        if err <= tol {
            newton_ok = true;
            break;
        }
        iterations += 1;
        let Some(j_inv) = j.try_inverse() else {
            break;
        };
        let step = j_inv * f;
        // Backtracking: halve the step until the residual decreases.
        let mut alpha = 1.0;
        let mut improved = false;
        for _ in 0..20 {
            let cand = xy - step * alpha;
            let (fc, jc) = residual_at(&cand);
            let ec = fc.amax();
            if ec.is_finite() && ec < err {
                xy = cand;
                f = fc;
                j = jc;
                err = ec;
                improved = true;
                break;
            }
            alpha *= 0.5;
        }
        if !improved {
            // At machine precision the residual may stop decreasing just above tol.
            break;
        }
    }
    if !newton_ok && err <= tol {
        newton_ok = true;
    }
    if newton_ok && on_good_branch(&xy, &j) {
        return Ok(Point2::from(xy));
    }

    // --- fixed-point fallback (OpenCV's iteration) ---
    let [k1, k2, p1, p2, k3] = *distortion;
    let mut xy_fp = target;
    let mut err_fp = f64::INFINITY;
    let mut j_fp = Matrix2::identity();
    for _ in 0..FIXED_POINT_MAX_ITERS {
        iterations += 1;
        let (x, y) = (xy_fp.x, xy_fp.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        if radial.abs() < 1e-12 || !radial.is_finite() {
            break;
        }
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        xy_fp = Vector2::new((target.x - dx) / radial, (target.y - dy) / radial);
        let (fc, jc) = residual_at(&xy_fp);
        err_fp = fc.amax();
        j_fp = jc;
        if !err_fp.is_finite() {
            break;
        }
        if err_fp <= tol {
            break;
        }
    }
    if err_fp <= tol && on_good_branch(&xy_fp, &j_fp) {
        return Ok(Point2::from(xy_fp));
    }
    let (residual, reason) = if newton_ok || err_fp <= tol {
        (
            err.min(err_fp),
            "the only solution lies beyond the distortion model's fold (outside the usable field of view)",
        )
    } else {
        (
            err.min(err_fp),
            "neither Newton nor the fixed-point iteration reached the tolerance",
        )
    };
    Err(GeometryError::UndistortionDidNotConverge {
        x_dist: xy_dist.x,
        y_dist: xy_dist.y,
        iterations,
        residual,
        reason,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::rigs::{PAPER_HFOV_DEG, vga_intrinsics};
    use crate::testutil::{prop_config, random_isometry};
    use kestrel_types::rng::Rng;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    fn simple_intrinsics(distortion: [f64; 5]) -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 400.0,
            cx: 320.0,
            cy: 240.0,
            distortion,
        }
    }

    /// The centre of a sphere's image, built from its radial extremes (the tangent rays
    /// at `θ ± α`, an independent form of the conic's centre) and its exact area, is
    /// taken back to the sphere centre's projection (to 1e-6 px), for spheres up to 35° off the axis and 30 px in radius, with
    /// and without distortion; the shift itself matches `r² / f · sin θ` to 10 %.
    #[test]
    fn sphere_centre_from_its_conic_image() {
        let mut rng = Rng::new(23);
        for distortion in [[0.0; 5], [-0.12, 0.05, 0.001, -0.0005, 0.0]] {
            let cam = Camera::from_parts(simple_intrinsics(distortion), Isometry3::identity());
            for _ in 0..500 {
                let theta = rng.range(0.0, 35f64.to_radians());
                let phi = rng.range(0.0, std::f64::consts::TAU);
                let d = rng.range(0.5, 6.0);
                let radius_m = d * rng.range(0.002, 0.06);
                let alpha = (radius_m / d).asin();
                let dir = Vector3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                );
                let centre = Point3::from(dir * d);
                let c = 0.5 * ((theta + alpha).tan() + (theta - alpha).tan());
                let area_n = std::f64::consts::PI * alpha.sin().powi(2) * alpha.cos()
                    / (theta.cos().powi(2) - alpha.sin().powi(2)).powf(1.5);
                let r_px = (area_n / std::f64::consts::PI).sqrt() * (500.0f64 * 400.0).sqrt();
                let conic = cam
                    .pixel_from_normalized(cam.distort(Point2::new(c * phi.cos(), c * phi.sin())));
                let truth = cam.project_cam(&centre).unwrap();
                let got = cam.sphere_centre_px(conic, r_px).unwrap();
                assert!(
                    (got - truth).norm() < 1e-6,
                    "theta {theta} alpha {alpha}: {got} vs {truth}"
                );
                if distortion == [0.0; 5] && theta > 0.05 {
                    let f = (500.0f64 * 400.0).sqrt();
                    let predicted = r_px * r_px / f * theta.sin();
                    let shift_n = c - theta.tan();
                    let shift_px = shift_n * f;
                    assert!(
                        (shift_px / predicted - 1.0).abs() < 0.1 || predicted < 1e-4,
                        "shift {shift_px} vs {predicted}"
                    );
                }
            }
        }
        // No radius, no shift.
        let cam = Camera::from_parts(simple_intrinsics([0.0; 5]), Isometry3::identity());
        let p = Point2::new(500.0, 100.0);
        assert_eq!(cam.sphere_centre_px(p, 0.0).unwrap(), p);
    }

    #[test]
    fn projects_known_point_without_distortion() {
        let cam = Camera::from_parts(simple_intrinsics([0.0; 5]), Isometry3::identity());
        // (0.1, −0.2, 2) → xy = (0.05, −0.1) → u = 320 + 500·0.05, v = 240 − 400·0.1.
        let px = cam.project(&Point3::new(0.1, -0.2, 2.0)).unwrap();
        assert!((px - Point2::new(345.0, 200.0)).norm() < 1e-12);
    }

    #[test]
    fn projects_known_point_through_posed_distorted_camera() {
        // Camera centred at ref (1, 0, 0), ref_from_cam rotation Ry(−90°) =
        // [[0, 0, −1], [0, 1, 0], [1, 0, 0]]: its optical axis (cam z) points along ref −x,
        // its x axis (image right) along ref +z.
        let ref_from_cam = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
        );
        let k1 = 0.1;
        let cam = Camera::from_parts(
            simple_intrinsics([k1, 0.0, 0.0, 0.0, 0.0]),
            ref_from_cam.inverse(),
        );
        // Ref point (−1, 0, −0.4) is (−2, 0, −0.4) from the centre; cam_from_ref rotation
        // Ry(90°) = [[0, 0, 1], [0, 1, 0], [−1, 0, 0]] gives (−0.4, 0, 2). So xy = (−0.2, 0),
        // r² = 0.04, radial = 1.004, x_d = −0.2008, u = 320 − 500·0.2008 = 219.6, v = 240.
        let p = Point3::new(-1.0, 0.0, -0.4);
        let pc = cam.cam_from_ref * p;
        assert!((pc - Point3::new(-0.4, 0.0, 2.0)).norm() < 1e-12);
        let px = cam.project(&p).unwrap();
        assert!((px - Point2::new(219.6, 240.0)).norm() < 1e-9, "{px}");
        assert!((cam.center_in_ref() - Point3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn tangential_distortion_matches_hand_values() {
        // x = 0.1, y = 0.2, r² = 0.05; p1 = 0.01, p2 = 0.02, no radial.
        // x_d = 0.1 + 2·0.01·0.02 + 0.02·(0.05 + 0.02) = 0.1 + 0.0004 + 0.0014 = 0.1018
        // y_d = 0.2 + 0.01·(0.05 + 0.08) + 2·0.02·0.02 = 0.2 + 0.0013 + 0.0008 = 0.2021
        let d = distort_normalized(&[0.0, 0.0, 0.01, 0.02, 0.0], Point2::new(0.1, 0.2));
        assert!((d - Point2::new(0.1018, 0.2021)).norm() < 1e-15);
    }

    #[test]
    fn behind_camera_does_not_project() {
        let cam = Camera::from_parts(simple_intrinsics([0.0; 5]), Isometry3::identity());
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(&Point3::new(1.0, 0.0, 0.0)).is_none());
        assert!(cam.project(&Point3::new(0.0, 0.0, 1e-3)).is_some());
        assert!(
            cam.project_with_jacobian(&Point3::new(0.0, 0.0, -1.0))
                .is_none()
        );
    }

    #[test]
    fn look_at_puts_target_on_the_principal_point() {
        let intr = vga_intrinsics(PAPER_HFOV_DEG);
        let eye = Point3::new(1.0, -2.0, 0.5);
        let target = Point3::new(-0.3, 0.4, 3.0);
        let cam = Camera::look_at(intr, &eye, &target, &Vector3::new(0.0, -1.0, 0.0)).unwrap();
        let px = cam.project(&target).unwrap();
        assert!((px - Point2::new(intr.cx, intr.cy)).norm() < 1e-9);
        assert!((cam.center_in_ref() - eye).norm() < 1e-12);
        // A point above the target (−y in ref, i.e. "up") images above the centre.
        let above = cam
            .project(&(target + Vector3::new(0.0, -0.1, 0.0)))
            .unwrap();
        assert!(above.y < intr.cy);
        assert!(Camera::look_at(intr, &eye, &eye, &Vector3::new(0.0, -1.0, 0.0)).is_err());
    }

    // Central differences with step h: truncation error h²/6·|f'''| (f''' = O(1) for these
    // polynomials at |xy| ≤ 1 and |k| ≤ 0.3) ≈ 2e-12, rounding ≈ ε/h ≈ 2e-10. Tolerance 1e-8.
    const FD_H: f64 = 1e-6;
    const FD_TOL: f64 = 1e-8;

    #[test]
    fn distortion_jacobian_matches_finite_differences() {
        let dist = [-0.28, 0.11, 0.003, -0.002, -0.04];
        let mut rng = Rng::new(11);
        for _ in 0..50 {
            let xy = Point2::new(rng.range(-0.6, 0.6), rng.range(-0.45, 0.45));
            let (_, j) = distort_normalized_with_jacobian(&dist, xy);
            for c in 0..2 {
                let mut e = Vector2::zeros();
                e[c] = FD_H;
                let fd = (distort_normalized(&dist, xy + e) - distort_normalized(&dist, xy - e))
                    / (2.0 * FD_H);
                assert!((j.column(c) - fd).norm() < FD_TOL, "col {c}: {j} vs {fd}");
            }
            // Parameter Jacobian: the model is linear in the coefficients, so differences
            // are exact up to rounding.
            let jp = distortion_param_jacobian(xy);
            for c in 0..5 {
                let mut dp = dist;
                let mut dm = dist;
                dp[c] += FD_H;
                dm[c] -= FD_H;
                let fd = (distort_normalized(&dp, xy) - distort_normalized(&dm, xy)) / (2.0 * FD_H);
                assert!((jp.column(c) - fd).norm() < FD_TOL);
            }
        }
    }

    #[test]
    fn projection_jacobian_matches_finite_differences() {
        let mut intr = vga_intrinsics(PAPER_HFOV_DEG);
        intr.distortion = [-0.2, 0.05, 0.001, 0.002, 0.0];
        let mut rng = Rng::new(12);
        for _ in 0..50 {
            let pose = random_isometry(&mut rng, 1.0);
            let cam = Camera::from_parts(intr, pose);
            // A point 2–4 m in front of the camera, inside the field of view.
            let pc = Point3::new(
                rng.range(-0.8, 0.8),
                rng.range(-0.6, 0.6),
                rng.range(2.0, 4.0),
            );
            let p = pose.inverse_transform_point(&pc);
            let (px, j) = cam.project_with_jacobian(&p).unwrap();
            assert!((px - cam.project(&p).unwrap()).norm() < 1e-12);
            for c in 0..3 {
                let mut e = Vector3::zeros();
                e[c] = FD_H;
                let fd = (cam.project(&(p + e)).unwrap() - cam.project(&(p - e)).unwrap())
                    / (2.0 * FD_H);
                // Pixels scale the derivative by fx/z ≈ 280: tolerance scaled alike.
                assert!((j.column(c) - fd).norm() < FD_TOL * 1e3, "{j} vs {fd}");
            }
        }
    }

    #[test]
    fn unproject_inverts_project() {
        let mut intr = vga_intrinsics(PAPER_HFOV_DEG);
        intr.distortion = [-0.25, 0.08, 0.001, -0.001, 0.01];
        let mut rng = Rng::new(13);
        let cam = Camera::from_parts(intr, random_isometry(&mut rng, 1.0));
        for _ in 0..100 {
            let pc = Point3::new(
                rng.range(-1.0, 1.0),
                rng.range(-0.7, 0.7),
                rng.range(1.5, 5.0),
            );
            let p = cam.cam_from_ref.inverse_transform_point(&pc);
            let ray = cam.unproject(cam.project(&p).unwrap()).unwrap();
            // Angle between the ray and the point direction: undistortion is good to
            // 1e-12/σmin(J) ≈ 2e-12 rad here; 1e-10 leaves margin.
            assert!(ray.cross(&pc.coords.normalize()).norm() < 1e-10);
            assert!(ray.z > 0.0);
        }
    }

    #[test]
    fn undistort_beyond_the_fold_reports_non_convergence() {
        // k1 = −0.3 alone: r_d(r) = r(1 − 0.3 r²) peaks at r = 1/√0.9, r_d ≈ 0.703; no
        // undistorted point maps to r_d = 0.8.
        let e =
            undistort_normalized(&[-0.3, 0.0, 0.0, 0.0, 0.0], Point2::new(0.8, 0.0)).unwrap_err();
        assert!(
            matches!(e, GeometryError::UndistortionDidNotConverge { .. }),
            "{e}"
        );
        // Just inside the fold it converges and inverts.
        let xy = Point2::new(0.9, 0.0);
        let d = distort_normalized(&[-0.3, 0.0, 0.0, 0.0, 0.0], xy);
        let back = undistort_normalized(&[-0.3, 0.0, 0.0, 0.0, 0.0], d).unwrap();
        assert!((back - xy).norm() < 1e-10);
        assert!(matches!(
            undistort_normalized(&[0.1, 0.0, 0.0, 0.0, 0.0], Point2::new(f64::NAN, 0.0)),
            Err(GeometryError::NonFinite { .. })
        ));
    }

    #[test]
    fn validates_intrinsics() {
        let mut i = simple_intrinsics([0.0; 5]);
        assert!(validate_intrinsics(&i).is_ok());
        i.fx = 0.0;
        assert!(validate_intrinsics(&i).is_err());
        i.fx = 500.0;
        i.distortion[2] = f64::NAN;
        assert!(validate_intrinsics(&i).is_err());
    }

    /// Smallest singular value of a 2×2 matrix.
    fn sigma_min(j: &Matrix2<f64>) -> f64 {
        j.svd(false, false).singular_values.min()
    }

    proptest! {
        #![proptest_config(prop_config(256, 0x6e0_0001))]

        /// undistort(distort(xy)) = xy over the whole VGA image for realistic distortion.
        ///
        /// Tolerance: undistort stops at |distort(x̂) − x_d|∞ ≤ 1e-12 (|x_d| < 1), so
        /// |x̂ − x| ≤ √2·1e-12 / σmin(J). We keep cases with σmin(J) ≥ 0.1 along the ray
        /// (the lens's usable, injective region), giving ≤ 1.5e-11 < 1e-10.
        #[test]
        fn undistort_inverts_distort(
            u in 0.0f64..639.0, v in 0.0f64..479.0,
            k1 in -0.3f64..0.3, k2 in -0.2f64..0.2, k3 in -0.1f64..0.1,
            p1 in -0.005f64..0.005, p2 in -0.005f64..0.005,
        ) {
            let mut intr = vga_intrinsics(PAPER_HFOV_DEG);
            intr.distortion = [k1, k2, p1, p2, k3];
            let cam = Camera::from_parts(intr, Isometry3::identity());
            let xy = cam.normalized_from_pixel(Point2::new(u, v));
            for s in 0..=20 {
                let (_, j) = cam.distort_with_jacobian(Point2::from(xy.coords * (s as f64 / 20.0)));
                prop_assume!(j.determinant() > 0.0 && sigma_min(&j) >= 0.1);
            }
            let back = cam.undistort(cam.distort(xy)).unwrap();
            prop_assert!((back - xy).norm() < 1e-10, "{} vs {}", back, xy);
            // The same through pixels.
            let px = cam.project_cam(&Point3::new(xy.x, xy.y, 1.0)).unwrap();
            let back_px = cam.undistort_pixel(px).unwrap();
            prop_assert!((back_px - xy).norm() < 1e-10);
        }
    }
}
