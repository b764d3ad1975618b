//! End-to-end geometry accuracy on the paper's rig: exact marker projections plus
//! detector-like pixel noise → triangulation → helper-point pose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};

use crate::rigs::{paper_rig, quad_markers_in_body};
use crate::{
    TriangulationConfig, View, body_pose_from_markers, cameras_from_rig, rotation_angle_rad,
    triangulate,
};

/// `ref_from_body` for a level quadcopter seen by a horizontal rig: body x (forward) →
/// ref +z (away from the rig), body y (right) → ref +x, body z (down) → ref +y (down).
fn level_in_ref() -> UnitQuaternion<f64> {
    let m = Matrix3::from_columns(&[Vector3::z(), Vector3::x(), Vector3::y()]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Returns (median position error m, median rotation error rad, frames lost).
fn run(sigma_px: f64, arm_m: f64, n: usize, seed: u64) -> (f64, f64, usize) {
    let cams = cameras_from_rig(&paper_rig());
    let body = quad_markers_in_body(arm_m);
    let mut rng = Rng::new(seed);
    let (mut dp, mut da, mut lost) = (Vec::new(), Vec::new(), 0);
    while dp.len() + lost < n {
        // Rig frame: midway between cameras; the vehicle 2–4 m in front, ±0.5 m aside.
        let w_pos = Vector3::new(
            rng.range(-0.5, 0.5),
            rng.range(-0.3, 0.3),
            rng.range(2.0, 4.0),
        );
        let pos_in_ref = cams[0].center_in_ref().coords
            + UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -15f64.to_radians())
                * (w_pos + Vector3::new(0.7, 0.0, 0.0));
        let att = UnitQuaternion::from_euler_angles(
            rng.range(-0.26, 0.26),
            rng.range(-0.26, 0.26),
            rng.range(-std::f64::consts::PI, std::f64::consts::PI),
        );
        let truth = Isometry3::from_parts(Translation3::from(pos_in_ref), level_in_ref() * att);
        let mut measured = [None; 4];
        let mut visible = true;
        for (m, p) in body.iter().enumerate() {
            let p_ref = truth * p;
            let mut px = [Vector2::zeros(); 2];
            for (c, cam) in cams.iter().enumerate() {
                match cam.project(&p_ref) {
                    Some(q) if q.x >= 0.0 && q.y >= 0.0 && q.x <= 639.0 && q.y <= 479.0 => {
                        px[c] = q.coords
                            + Vector2::new(rng.gauss(0.0, sigma_px), rng.gauss(0.0, sigma_px));
                    }
                    _ => visible = false,
                }
            }
            if !visible {
                break;
            }
            let views = [
                View {
                    camera: &cams[0],
                    center_px: px[0].into(),
                },
                View {
                    camera: &cams[1],
                    center_px: px[1].into(),
                },
            ];
            measured[m] = triangulate(&views, &TriangulationConfig::default())
                .ok()
                .map(|t| t.point_in_ref);
        }
        if !visible {
            continue; // outside a camera's view: not a frame of this experiment
        }
        match body_pose_from_markers(&body, &measured) {
            Ok(fit) => {
                dp.push((fit.ref_from_body.translation.vector - truth.translation.vector).norm());
                da.push(rotation_angle_rad(
                    &fit.ref_from_body.rotation,
                    &truth.rotation,
                ));
            }
            Err(_) => lost += 1,
        }
    }
    (median(&mut dp), median(&mut da), lost)
}

#[test]
fn paper_rig_pose_accuracy_with_detector_noise() {
    // σ = 0.1 px per coordinate (the detector's target median centre error). Expected
    // errors (first order): a marker's depth error ≈ z²/(b·f)·σ·√2 ≈ 3²/(1.4·554)·0.14 ≈
    // 1.6 mm at 3 m, lateral ≈ z/f·σ ≈ 0.5 mm; the centroid of 4 markers halves that
    // (≈ 0.8 mm along depth) and the median of a 3-D error norm is ≈ 1.1× its largest
    // component's σ ⇒ ≈ 0.9 mm. Rotation: ≈ marker error / (arm·√2) ≈ 1.6 mm / (0.2·1.4)
    // ≈ 6 mrad for rotations that move markers along depth, less for others.
    let (p, a, lost) = run(0.1, 0.2, 400, 41);
    eprintln!(
        "median position error {:.3} mm, rotation {:.3} deg, lost {lost}",
        p * 1e3,
        a.to_degrees()
    );
    assert_eq!(lost, 0, "no frame with all markers visible may be lost");
    // The figures for the whole pipeline (≤ 1 mm, ≤ 0.3° median) must hold for the
    // geometry alone at the detector's target noise; the estimates above predict them.
    assert!(p <= 1e-3, "median position error {p} m");
    assert!(a <= 0.3f64.to_radians(), "median rotation error {a} rad");
    // And the noise must show at its predicted order (guards against a vacuous run).
    assert!(p > 1e-4 && a > 0.01f64.to_radians());
}
