//! The paper's set-up (§II-B) and two-camera rigs like it: the one rig builder of the
//! workspace (the simulator, the evaluation, `configs/paper_rig.toml`, tests, benchmarks
//! and examples all use it), and the quadcopter's marker layout.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use kestrel_types::{CameraSpec, Intrinsics, Rig};

/// Paper rig baseline (distance between the two camera centres), metres (§II-B).
pub const PAPER_BASELINE_M: f64 = 1.4;
/// Paper rig convergence angle of each camera, degrees (§II-B).
pub const PAPER_CONVERGE_DEG: f64 = 15.0;
/// Paper cameras' horizontal field of view, degrees (§II-B).
pub const PAPER_HFOV_DEG: f64 = 60.0;

/// Pinhole intrinsics of a VGA (640×480) camera with the given horizontal field of view
/// and no distortion: `fx = fy = (640/2) / tan(hfov/2)`, principal point at the image
/// centre `(319.5, 239.5)` in the pixel-centre convention.
pub fn vga_intrinsics(hfov_deg: f64) -> Intrinsics {
    let f = 320.0 / (0.5 * hfov_deg.to_radians()).tan();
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

/// `rig_from_cam` of camera `i` (0 = left, 1 = right) of a [`two_camera_rig`]: the rig
/// frame is centred between the cameras, x right, y down, z forward; each camera sits
/// at x = ∓baseline/2 and is turned inward by `converge_deg` about its y axis.
pub fn rig_from_cam(i: usize, baseline_m: f64, converge_deg: f64) -> Isometry3<f64> {
    let (sign, x) = if i == 0 {
        (1.0, -0.5 * baseline_m)
    } else {
        (-1.0, 0.5 * baseline_m)
    };
    // A rotation about +y by +a turns the optical axis z toward +x (inward for the left
    // camera).
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), sign * converge_deg.to_radians());
    Isometry3::from_parts(Translation3::new(x, 0.0, 0.0), rot)
}

/// A two-camera VGA rig ([`vga_intrinsics`]): baseline, convergence angle per camera
/// (0 = parallel axes), horizontal FOV. Camera 0 ("left") is the reference frame, as
/// everywhere in Kestrel; no stored world origin.
pub fn two_camera_rig(baseline_m: f64, converge_deg: f64, hfov_deg: f64) -> Rig {
    let rig_from_cam0 = rig_from_cam(0, baseline_m, converge_deg);
    let cameras = (0..2)
        .map(|i| {
            let cam_from_rig = rig_from_cam(i, baseline_m, converge_deg).inverse();
            CameraSpec {
                name: if i == 0 { "left" } else { "right" }.to_string(),
                intrinsics: vga_intrinsics(hfov_deg),
                cam_from_ref: cam_from_rig * rig_from_cam0,
                device: None,
            }
        })
        .collect();
    Rig {
        cameras,
        ref_from_world: None,
    }
}

/// The paper's rig (§II-B): two VGA webcams, 60° HFOV (fx = fy = 320/tan 30° ≈ 554.26),
/// 1.4 m baseline, each converging 15°. The optical axes cross 0.7/tan 15° ≈ 2.61 m in
/// front of the baseline ([`paper_rig_convergence_point`]). No stored world origin.
pub fn paper_rig() -> Rig {
    two_camera_rig(PAPER_BASELINE_M, PAPER_CONVERGE_DEG, PAPER_HFOV_DEG)
}

/// Where the [`paper_rig`]'s optical axes meet, in the reference frame (camera 0):
/// `baseline/2 / tan(converge)` in front of the baseline's middle.
pub fn paper_rig_convergence_point() -> Point3<f64> {
    let d = 0.5 * PAPER_BASELINE_M / PAPER_CONVERGE_DEG.to_radians().tan();
    rig_from_cam(0, PAPER_BASELINE_M, PAPER_CONVERGE_DEG)
        .inverse_transform_point(&Point3::new(0.0, 0.0, d))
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
    use crate::cameras_from_rig;

    #[test]
    fn paper_rig_geometry() {
        let rig = paper_rig();
        let cams = cameras_from_rig(&rig);
        let i = cams[0].intrinsics;
        // 60° HFOV: fx = 320 / tan 30° = 320 √3, so the image edge u = −0.5 (left edge
        // of pixel 0) is 30° off axis.
        assert!((i.fx - 320.0 * 3f64.sqrt()).abs() < 1e-9);
        assert!(((320.0 / i.fx).atan().to_degrees() - 30.0).abs() < 1e-12);
        assert_eq!(
            (rig.cameras[0].name.as_str(), rig.cameras[1].name.as_str()),
            ("left", "right")
        );
        // Camera 0 is the reference frame.
        assert!(
            (cams[0].cam_from_ref.to_homogeneous() - nalgebra::Matrix4::identity())
                .abs()
                .max()
                < 1e-15
        );
        // Baseline 1.4 m; camera 1 to the right of camera 0 (+x in camera 0's frame,
        // rotated by 15° towards the scene); the optical axes 30° apart.
        let c1 = cams[1].center_in_ref();
        assert!((c1.coords.norm() - 1.4).abs() < 1e-12);
        assert!((c1.z / c1.x - 15f64.to_radians().tan()).abs() < 1e-12);
        let z1 = cams[1].cam_from_ref.rotation.inverse() * Vector3::z();
        assert!((Vector3::z().angle(&z1).to_degrees() - 30.0).abs() < 1e-9);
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

    #[test]
    fn parallel_rig_has_parallel_axes() {
        let rig = two_camera_rig(0.5, 0.0, 90.0);
        let cams = cameras_from_rig(&rig);
        // 90° HFOV: fx = 320 / tan 45° = 320.
        assert!((cams[1].intrinsics.fx - 320.0).abs() < 1e-9);
        assert!((cams[1].center_in_ref() - Point3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        assert!(cams[1].cam_from_ref.rotation.angle() < 1e-15);
    }
}
