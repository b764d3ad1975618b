//! Small rotation helpers (ZYX yaw–pitch–roll, z down).

use nalgebra::{Matrix3, Vector3};

/// Wraps an angle to (−π, π] (kestrel-geometry's, the one of the workspace).
pub use kestrel_geometry::wrap_angle;

/// Rotation about z by `yaw_rad` (world from yaw-free frame 0̄, `R_00̄`).
pub fn rot_z(yaw_rad: f64) -> Matrix3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `R_0̄B`: the yaw-free frame from the body frame, from roll and pitch (`Ry(pitch)·Rx(roll)`).
pub fn level_from_body(roll_rad: f64, pitch_rad: f64) -> Matrix3<f64> {
    kestrel_types::rotation_from_yaw_pitch_roll(0.0, pitch_rad, roll_rad)
}

/// Acceleration in the yaw-free frame from a specific-force sample in the body frame:
/// `a_0̄ = R_0̄B · f_B + g·e_z` (z down, so gravity is `+g` on z).
pub fn level_accel(
    accel_body_m_s2: &Vector3<f64>,
    roll_rad: f64,
    pitch_rad: f64,
    g_m_s2: f64,
) -> Vector3<f64> {
    level_from_body(roll_rad, pitch_rad) * accel_body_m_s2 + Vector3::new(0.0, 0.0, g_m_s2)
}

/// The world yaw of a rotation matrix (ZYX).
pub fn yaw_of(r: &Matrix3<f64>) -> f64 {
    kestrel_types::yaw_pitch_roll(r)[0]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn level_accel_is_zero_at_rest_for_any_tilt() {
        // Given a vehicle at rest tilted by (roll, pitch), its accelerometer reads R_B0̄·(−g e_z);
        // when rotated back, then the level acceleration is zero.
        let g = 9.81;
        let (roll, pitch) = (0.2, -0.15);
        let f_body = level_from_body(roll, pitch).transpose() * Vector3::new(0.0, 0.0, -g);
        let a = level_accel(&f_body, roll, pitch, g);
        assert_relative_eq!(a.norm(), 0.0, epsilon = 1e-12);
    }
}
