//! Reference set-ups from the paper, for tests, benchmarks and examples.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use kestrel_types::Intrinsics;

use crate::Camera;

/// VGA (640×480) intrinsics with a 60° horizontal field of view and no distortion:
/// `fx = fy = 320 / tan 30° ≈ 554.256` px, principal point at the image centre
/// `(319.5, 239.5)` (pixel-centre convention).
pub fn vga_60deg_intrinsics() -> Intrinsics {
    let f = 320.0 / 30f64.to_radians().tan();
    Intrinsics {
        width: 640,
        height: 480,
        fx: f,
        fy: f,
        cx: 319.5,
        cy: 239.5,
        distortion: [0.0; 5],
    }
}

/// The paper's stereo rig (§IV-B): two VGA cameras, 60° HFOV, `baseline_m` apart along
/// x, each turned `converge_rad` towards the other (optical axes meet at
/// `baseline/2 / tan(converge)` in front of the rig: 2.61 m for 1.4 m and 15°).
/// Camera 0 (left) is the reference frame, as everywhere in Kestrel.
pub fn stereo_rig(intrinsics: Intrinsics, baseline_m: f64, converge_rad: f64) -> [Camera; 2] {
    // Rig frame W: origin midway between the cameras, x right, y down, z forward.
    // Left camera at (−b/2, 0, 0) turned by +θ about y (its z axis towards +x), right
    // camera at (+b/2, 0, 0) turned by −θ.
    let w_from_cam = |x: f64, yaw: f64| {
        Isometry3::from_parts(
            Translation3::new(x, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw),
        )
    };
    let w_from_left = w_from_cam(-0.5 * baseline_m, converge_rad);
    let w_from_right = w_from_cam(0.5 * baseline_m, -converge_rad);
    let right_from_left = w_from_right.inv_mul(&w_from_left);
    [
        Camera::from_parts(intrinsics, Isometry3::identity()),
        Camera::from_parts(intrinsics, right_from_left),
    ]
}

/// [`stereo_rig`] with the paper's numbers: VGA 60° HFOV, 1.4 m baseline, 15° converging.
pub fn paper_stereo_rig() -> [Camera; 2] {
    stereo_rig(vga_60deg_intrinsics(), 1.4, 15f64.to_radians())
}

/// Where the paper rig's optical axes meet, in the reference frame (camera 0).
pub fn paper_rig_convergence_point() -> Point3<f64> {
    let th = 15f64.to_radians();
    let d = 0.7 / th.tan();
    // In W the point is (0, 0, d); W_from_left = (T(−0.7), Ry(θ)) ⇒ left_from_W = inverse.
    let w_from_left = Isometry3::from_parts(
        Translation3::new(-0.7, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th),
    );
    w_from_left.inverse_transform_point(&Point3::new(0.0, 0.0, d))
}

/// A quadcopter's four markers at the ends of `arm_m`-long booms, body frame (x forward,
/// y right, z down), cyclic order front, right, back, left; all in the x-y plane.
pub fn quad_markers_in_body(arm_m: f64) -> [Point3<f64>; 4] {
    [
        Point3::new(arm_m, 0.0, 0.0),
        Point3::new(0.0, arm_m, 0.0),
        Point3::new(-arm_m, 0.0, 0.0),
        Point3::new(0.0, -arm_m, 0.0),
    ]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn paper_rig_geometry() {
        let cams = paper_stereo_rig();
        let i = vga_60deg_intrinsics();
        // 60° HFOV: the image edge u = −0.5 (left edge of pixel 0) is 30° off axis.
        assert!(((320.0 / i.fx).atan().to_degrees() - 30.0).abs() < 1e-12);
        // Baseline 1.4 m; camera 1 to the right of camera 0 (+x in camera 0's frame,
        // rotated by 15° towards the scene).
        let c1 = cams[1].center_in_ref();
        assert!((c1.coords.norm() - 1.4).abs() < 1e-12);
        assert!((c1.z / c1.x - 15f64.to_radians().tan()).abs() < 1e-12);
        // Both optical axes pass through the convergence point, 0.7/tan 15° ≈ 2.61 m from
        // the baseline's middle.
        let p = paper_rig_convergence_point();
        for c in &cams {
            let px = c.project(&p).unwrap();
            assert!((px - nalgebra::Point2::new(i.cx, i.cy)).norm() < 1e-9);
        }
        let mid = nalgebra::center(&cams[0].center_in_ref(), &c1);
        assert!(((p - mid).norm() - 0.7 / 15f64.to_radians().tan()).abs() < 1e-12);
    }
}
