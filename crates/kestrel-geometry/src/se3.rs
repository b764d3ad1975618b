//! SE(3) / SO(3) helpers and the world frame (paper eqs. 15–16).
//!
//! # Conventions
//!
//! - A pose `a_from_b` maps points of frame `b` into frame `a`:
//!   `point_in_a = a_from_b * point_in_b`; composition reads right to left,
//!   `a_from_c = a_from_b * b_from_c`.
//! - Tangent vectors: `so(3)` is the rotation vector `ω` (axis · angle, radians);
//!   `se(3)` is `ξ = [ρ; ω]` (translation part first, then rotation), with
//!   `exp(ξ) = (exp(ω), V(ω)·ρ)`, the usual left-Jacobian form.
//! - World frame: the body frame at the vehicle's start pose. With `ref_from_world`
//!   the start pose (`ref_from_body` at the start),
//!   `world_from_body = ref_from_world⁻¹ · ref_from_body`, which written out is the
//!   paper's eqs. (15)–(16): `R₀ = R_startᵀ·R`, `T₀ = R_startᵀ·T − R_startᵀ·T_start`.

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector6};

/// Below this rotation angle (radians) the series expansions are used; their first
/// omitted term is `O(θ⁶)` ≈ 1e-18, while the closed forms lose ~`ε/θ²` to cancellation.
const SMALL_ANGLE: f64 = 1e-3;

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[inline]
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The inverse of [`hat`]: the vector of a skew-symmetric matrix (the skew part of `m`).
#[inline]
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// `exp: so(3) → SO(3)`: the rotation by `|ω|` radians about `ω/|ω|` (exact to first
/// order for tiny `ω`, unlike a thresholded axis-angle constructor).
pub fn so3_exp(omega: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta2 = omega.norm_squared();
    let theta = theta2.sqrt();
    let (w, s) = if theta < SMALL_ANGLE {
        // cos(θ/2) and sin(θ/2)/θ by their series.
        (
            1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0,
            0.5 - theta2 / 48.0,
        )
    } else {
        let (sh, ch) = (0.5 * theta).sin_cos();
        (ch, sh / theta)
    };
    UnitQuaternion::new_normalize(Quaternion::new(w, s * omega.x, s * omega.y, s * omega.z))
}

/// `log: SO(3) → so(3)`: the rotation vector with angle in `[0, π]` (via `atan2`, so
/// accurate for tiny and for near-π angles alike).
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let n = v.norm();
    if n < 1e-8 {
        // angle = 2·atan2(n, w) ≈ 2n/w·(1 − n²/(3w²)); w ≈ 1 here.
        v * (2.0 / w * (1.0 - n * n / (3.0 * w * w)))
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

/// `V(ω) = I + (1−cos θ)/θ²·[ω]× + (θ−sin θ)/θ³·[ω]×²`, the SO(3) left Jacobian.
fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let k = hat(omega);
    let (a, b) = if theta2.sqrt() < SMALL_ANGLE {
        (
            0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0,
        )
    } else {
        let theta = theta2.sqrt();
        let half_sin = (0.5 * theta).sin();
        (
            2.0 * half_sin * half_sin / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    Matrix3::identity() + k * a + k * k * b
}

/// `V(ω)⁻¹ = I − ½[ω]× + (1/θ²)(1 − θ sin θ / (2(1−cos θ)))·[ω]×²`.
fn left_jacobian_inv(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let k = hat(omega);
    let c = if theta2.sqrt() < SMALL_ANGLE {
        1.0 / 12.0 + theta2 / 720.0 + theta2 * theta2 / 30240.0
    } else {
        let theta = theta2.sqrt();
        // 1 − cos θ = 2 sin²(θ/2); θ sin θ / (2(1 − cos θ)) = (θ/2)·cot(θ/2).
        let half = 0.5 * theta;
        (1.0 - half * half.cos() / half.sin()) / theta2
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// `exp: se(3) → SE(3)` for `ξ = [ρ; ω]` (translation part first).
pub fn se3_exp(xi: &Vector6<f64>) -> Isometry3<f64> {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    let t = left_jacobian(&omega) * rho;
    Isometry3::from_parts(Translation3::from(t), so3_exp(&omega))
}

/// `log: SE(3) → se(3)`, the inverse of [`se3_exp`] for rotation angles below π.
pub fn se3_log(pose: &Isometry3<f64>) -> Vector6<f64> {
    let omega = so3_log(&pose.rotation);
    let rho = left_jacobian_inv(&omega) * pose.translation.vector;
    Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z)
}

/// Wraps an angle to (−π, π] (the one angle wrap of the workspace).
pub fn wrap_angle(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = a_rad % two_pi;
    if a > std::f64::consts::PI {
        a -= two_pi;
    } else if a <= -std::f64::consts::PI {
        a += two_pi;
    }
    a
}

/// The angle of the rotation taking `a` to `b` (`|log(a⁻¹·b)|`), radians in `[0, π]`.
pub fn rotation_angle_rad(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    so3_log(&(a.inverse() * b)).norm()
}

/// Translation distance (metres) and rotation angle (radians) between two poses of the
/// same kind (e.g. an estimate and the truth, both `ref_from_body`).
pub fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        rotation_angle_rad(&a.rotation, &b.rotation),
    )
}

/// The body pose in the world frame (paper eqs. 15–16):
/// `world_from_body = ref_from_world⁻¹ · ref_from_body`, where `ref_from_world` is the
/// vehicle's pose (`ref_from_body`) at its start position.
#[inline]
pub fn world_from_body(
    ref_from_world: &Isometry3<f64>,
    ref_from_body: &Isometry3<f64>,
) -> Isometry3<f64> {
    ref_from_world.inv_mul(ref_from_body)
}

/// The mean of a set of poses and how far they stray from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanPose {
    /// Mean translation; chordal mean rotation (sign-aligned quaternion sum, normalised).
    pub mean: Isometry3<f64>,
    /// Largest distance of a pose's translation from the mean, metres.
    pub max_offset_m: f64,
    /// Largest rotation angle between a pose and the mean, radians.
    pub max_angle_rad: f64,
}

/// The mean pose of `poses` (`None` for an empty list). The chordal mean is the rotation
/// closest to all of them in the Frobenius sense; for the small spreads it is used on
/// (repeated measurements of one pose) it equals the geodesic mean to second order.
pub fn mean_pose(poses: &[Isometry3<f64>]) -> Option<MeanPose> {
    let first = poses.first()?;
    let q0 = first.rotation.into_inner().coords;
    let mut qs = nalgebra::Vector4::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        let q = p.rotation.into_inner().coords;
        qs += if q.dot(&q0) < 0.0 { -q } else { q };
        t += p.translation.vector;
    }
    let mean = Isometry3::from_parts(
        Translation3::from(t / poses.len() as f64),
        UnitQuaternion::from_quaternion(Quaternion::from(qs)),
    );
    let (mut max_offset_m, mut max_angle_rad) = (0.0f64, 0.0f64);
    for p in poses {
        max_offset_m = max_offset_m.max((p.translation.vector - mean.translation.vector).norm());
        max_angle_rad = max_angle_rad.max(rotation_angle_rad(&p.rotation, &mean.rotation));
    }
    Some(MeanPose {
        mean,
        max_offset_m,
        max_angle_rad,
    })
}

/// The pose at time `t` along `samples` (`(time, pose)`, sorted by time, ascending):
/// between samples `k` and `k + 1` (`t_k ≤ t < t_k+1`) the translation moves linearly
/// and the rotation along the shorter arc (slerp), by the fraction
/// `(t − t_k) / (t_k+1 − t_k)`; before the first sample it is the first, from the last
/// sample on the last (clamped at both ends). At an inner sample's time it is that sample
/// (the translation exactly, the rotation to rounding). `None` without samples.
pub fn interpolate_pose(samples: &[(f64, Isometry3<f64>)], t: f64) -> Option<Isometry3<f64>> {
    let i = samples.partition_point(|(ti, _)| *ti <= t);
    match (
        i.checked_sub(1).and_then(|j| samples.get(j)),
        samples.get(i),
    ) {
        (Some((t0, p0)), Some((t1, p1))) if t1 > t0 => {
            Some(p0.lerp_slerp(p1, (t - t0) / (t1 - t0)))
        }
        (Some((_, p0)), _) => Some(*p0),
        (None, Some((_, p1))) => Some(*p1),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::testutil::{prop_config, random_isometry, random_rotation};
    use kestrel_types::rng::Rng;
    use nalgebra::Matrix4;
    use proptest::prelude::*;

    /// The 4×4 twist matrix `[[ω]×, ρ; 0, 0]`.
    fn twist(xi: &Vector6<f64>) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        let w = hat(&Vector3::new(xi[3], xi[4], xi[5]));
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        m[(0, 3)] = xi[0];
        m[(1, 3)] = xi[1];
        m[(2, 3)] = xi[2];
        m
    }

    #[test]
    fn rotation_angle_of_known_rotations() {
        let a = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
        assert!((rotation_angle_rad(&UnitQuaternion::identity(), &a) - 0.3).abs() < 1e-15);
        let b = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 3.1);
        assert!((rotation_angle_rad(&UnitQuaternion::identity(), &b) - 3.1).abs() < 1e-14);
        let tiny = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1e-10);
        assert!((rotation_angle_rad(&UnitQuaternion::identity(), &tiny) - 1e-10).abs() < 1e-24);
        // Symmetric, and composed rotations about one axis add.
        let c = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.5);
        assert!((rotation_angle_rad(&a, &c) - 0.8).abs() < 1e-15);
        assert!((rotation_angle_rad(&c, &a) - 0.8).abs() < 1e-15);
    }

    #[test]
    fn hat_and_vee() {
        let v = Vector3::new(0.3, -1.2, 2.0);
        let w = Vector3::new(-0.7, 0.4, 0.1);
        assert!((hat(&v) * w - v.cross(&w)).norm() < 1e-15);
        assert!((vee(&hat(&v)) - v).norm() < 1e-15);
    }

    proptest! {
        #![proptest_config(prop_config(256, 0x5e3_0004))]

        /// exp∘log and log∘exp are identities; exp agrees with the matrix exponential of
        /// the twist (an independent series computation) — angles from 1e-9 to π − 0.01.
        ///
        /// Tolerance 1e-12: all operations are O(1) with a handful of flops; the series
        /// branch's omitted terms are < 1e-18; the matrix exponential (Padé) is good to ≈1e-15.
        #[test]
        fn se3_exp_log_round_trip(seed in any::<u64>(), log_angle in -9.0f64..0.497) {
            let mut rng = Rng::new(seed);
            let angle = 10f64.powf(log_angle).min(std::f64::consts::PI - 0.01);
            let axis = random_rotation(&mut rng) * Vector3::z();
            let omega = axis * angle;
            let rho = crate::testutil::random_vec(&mut rng, 3.0);
            let xi = Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z);
            let t = se3_exp(&xi);
            let xi_back = se3_log(&t);
            prop_assert!((xi_back - xi).norm() < 1e-12 * (1.0 + xi.norm()), "{} vs {}", xi_back, xi);
            let m = twist(&xi).exp();
            let h = t.to_homogeneous();
            prop_assert!((m - h).norm() < 1e-12 * (1.0 + xi.norm()), "{} vs {}", m, h);
            // so(3) alone.
            let q = so3_exp(&omega);
            prop_assert!((so3_log(&q) - omega).norm() < 1e-12);
            prop_assert!((rotation_angle_rad(&UnitQuaternion::identity(), &q) - angle).abs() < 1e-12);
            // log∘exp starting from a random pose.
            let p = random_isometry(&mut rng, 3.0);
            let p_back = se3_exp(&se3_log(&p));
            prop_assert!((p_back.to_homogeneous() - p.to_homogeneous()).norm() < 1e-12);
        }

        /// world_from_body = ref_from_world⁻¹·ref_from_body equals the paper's eqs. 15–16
        /// written out, and is the identity at the start pose.
        #[test]
        fn world_frame_matches_paper_equations(seed in any::<u64>()) {
            let mut rng = Rng::new(seed);
            let start = random_isometry(&mut rng, 4.0); // ref_from_body at the start
            let now = random_isometry(&mut rng, 4.0); // ref_from_body now
            let w = world_from_body(&start, &now);
            let r_start = start.rotation.to_rotation_matrix().into_inner();
            let r_cam = now.rotation.to_rotation_matrix().into_inner();
            let r0 = r_start.transpose() * r_cam; // eq. (15)
            let t0 = r_start.transpose() * now.translation.vector
                - r_start.transpose() * start.translation.vector; // eq. (16)
            prop_assert!((w.rotation.to_rotation_matrix().into_inner() - r0).norm() < 1e-12);
            prop_assert!((w.translation.vector - t0).norm() < 1e-12);
            let at_start = world_from_body(&start, &start);
            prop_assert!(at_start.translation.vector.norm() < 1e-12);
            prop_assert!(rotation_angle_rad(&at_start.rotation, &UnitQuaternion::identity()) < 1e-12);
        }
    }

    #[test]
    fn interpolated_pose_midway_between_two_poses() {
        // Given the identity at t = 1 s and a pose 2 m along x, 4 m along z, turned 90°
        // about z at t = 3 s, when sampled at 2 s, then it is halfway: (1, 0, 2) m, 45°.
        let end = Isometry3::from_parts(
            Translation3::new(2.0, 0.0, 4.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let samples = [(1.0, Isometry3::identity()), (3.0, end)];
        let mid = interpolate_pose(&samples, 2.0).unwrap();
        assert!((mid.translation.vector - Vector3::new(1.0, 0.0, 2.0)).norm() < 1e-15);
        let want = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4);
        assert!(rotation_angle_rad(&mid.rotation, &want) < 1e-15);
        // A quarter of the way: 22.5°.
        let q = interpolate_pose(&samples, 1.5).unwrap();
        assert!((q.rotation.angle() - std::f64::consts::FRAC_PI_8).abs() < 1e-15);
    }

    #[test]
    fn interpolated_pose_is_clamped_at_the_ends() {
        // Given three poses at 0, 1, 2 s, when sampled before the first or after the
        // last, then the end pose comes back exactly; with one sample it is that sample;
        // with none there is no pose.
        let mut rng = Rng::new(0x1e5);
        let p: Vec<Isometry3<f64>> = (0..3).map(|_| random_isometry(&mut rng, 2.0)).collect();
        let samples: Vec<(f64, Isometry3<f64>)> =
            p.iter().enumerate().map(|(k, q)| (k as f64, *q)).collect();
        for t in [-1e9, -0.5, -1e-12] {
            assert_eq!(interpolate_pose(&samples, t), Some(p[0]));
        }
        for t in [2.0, 2.0 + 1e-12, 7.0, 1e9] {
            assert_eq!(interpolate_pose(&samples, t), Some(p[2]));
        }
        assert_eq!(interpolate_pose(&samples[..1], 5.0), Some(p[0]));
        assert_eq!(interpolate_pose(&samples[..1], -5.0), Some(p[0]));
        assert_eq!(interpolate_pose(&[], 0.0), None);
    }

    proptest! {
        #![proptest_config(prop_config(256, 0x5e3_0005))]

        /// Along a list of random poses at increasing random times: at every sample time
        /// the pose is that sample, and inside a segment it is the geodesic between its
        /// two end poses, `a·exp(s·log(a⁻¹b))` (an independent formula through this
        /// module's exp/log), translation `a + s(b − a)`.
        ///
        /// Tolerance 1e-12: slerp, exp and log are each good to a few ulps for arcs
        /// below π − 0.01 (the acos/sin conditioning costs at most a factor 1/sin(0.005)
        /// ≈ 200 near the far end), and translations are ≤ 2√3 m.
        #[test]
        fn interpolated_pose_follows_the_geodesic(seed in any::<u64>(), s in 0.0f64..1.0) {
            let mut rng = Rng::new(seed);
            let mut t = rng.range(-5.0, 5.0);
            let mut samples = Vec::new();
            for _ in 0..4 {
                samples.push((t, random_isometry(&mut rng, 1.0)));
                t += rng.range(1e-3, 2.0);
            }
            for (tk, pk) in &samples {
                let got = interpolate_pose(&samples, *tk).unwrap();
                prop_assert_eq!(got.translation, pk.translation);
                prop_assert!(rotation_angle_rad(&got.rotation, &pk.rotation) < 1e-12);
            }
            for w in samples.windows(2) {
                let ((t0, a), (t1, b)) = (w[0], w[1]);
                let a_to_b = so3_log(&(a.rotation.inverse() * b.rotation));
                prop_assume!(a_to_b.norm() < std::f64::consts::PI - 0.01);
                let ts = t0 + s * (t1 - t0);
                let f = (ts - t0) / (t1 - t0);
                let got = interpolate_pose(&samples, ts).unwrap();
                let tr = a.translation.vector + f * (b.translation.vector - a.translation.vector);
                prop_assert!((got.translation.vector - tr).norm() < 1e-12);
                let rot = a.rotation * so3_exp(&(a_to_b * f));
                prop_assert!(rotation_angle_rad(&got.rotation, &rot) < 1e-12, "{}", rotation_angle_rad(&got.rotation, &rot));
            }
        }
    }

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        // Given angles beyond ±π, when wrapped, then they land in (−π, π] with the same
        // sine and cosine; π stays π and −π becomes π.
        for a in [
            -10.0,
            -std::f64::consts::PI,
            0.3,
            4.0,
            7.0,
            100.0,
            3.0 * std::f64::consts::PI,
        ] {
            let w = wrap_angle(a);
            assert!(
                w > -std::f64::consts::PI && w <= std::f64::consts::PI,
                "{a} → {w}"
            );
            assert!((w.sin() - a.sin()).abs() < 1e-12 && (w.cos() - a.cos()).abs() < 1e-12);
        }
        assert_eq!(wrap_angle(-std::f64::consts::PI), std::f64::consts::PI);
    }

    #[test]
    fn mean_pose_of_symmetric_offsets_is_the_centre() {
        // Poses at ±d along each axis and rotated ±a about each axis around a random
        // centre: by symmetry the mean is the centre, the largest offset d and the
        // largest angle a (quaternion signs flipped at random must not matter).
        let mut rng = Rng::new(52);
        let centre = random_isometry(&mut rng, 3.0);
        let (d, a) = (0.01, 0.02);
        let mut poses = Vec::new();
        for axis in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
            for s in [-1.0, 1.0] {
                let dq = UnitQuaternion::from_axis_angle(&axis, s * a);
                let q = centre.rotation * dq;
                let q = if rng.uniform() < 0.5 {
                    UnitQuaternion::new_unchecked(-q.into_inner())
                } else {
                    q
                };
                poses.push(Isometry3::from_parts(
                    Translation3::from(centre.translation.vector + axis.into_inner() * s * d),
                    q,
                ));
            }
        }
        let m = mean_pose(&poses).unwrap();
        let (dt, dr) = pose_error(&m.mean, &centre);
        assert!(dt < 1e-12 && dr < 1e-12, "{dt} {dr}");
        assert!((m.max_offset_m - d).abs() < 1e-12);
        assert!((m.max_angle_rad - a).abs() < 1e-9);
        assert!(mean_pose(&[]).is_none());
    }

    #[test]
    fn pose_error_of_known_offsets() {
        let a = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1),
        );
        let b = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.5),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.25),
        );
        let (dt, da) = pose_error(&a, &b);
        assert!((dt - 0.5).abs() < 1e-15);
        assert!((da - 0.15).abs() < 1e-14);
    }
}
