//! The low-level "black box" (paper §II-A): the IMU's own attitude estimate and three PD
//! attitude controllers at 1 kHz, plus the motor mixer.
//!
//! Inputs (the paper's four): roll angle, pitch angle, yaw rate, collective thrust.
//!
//! Attitude estimate: roll and pitch by complementary fusion — gyro-integrated Euler
//! angles pulled toward the accelerometer's gravity direction with time constant
//! `accel_correction_tau_s` (in flight the accelerometer also sees drag and pushes, so
//! the estimate is slightly wrong while the vehicle accelerates, as on the real thing);
//! yaw only integrated from the gyro, so it drifts with the gyro bias. On top, a slowly
//! drifting attitude-estimate bias on roll and pitch (first-order Gauss–Markov,
//! σ = `bias_std_deg` ≈ 0.7°, τ = `bias_tau_s` ≈ 10 s — the design notes' finding that
//! the paper's ±15 cm wobble needs it). The PD loops act on the biased estimate, so the
//! vehicle really tilts by the bias.
//!
//! Control law (per tick, torques in N m):
//! - roll: `τx = Kp (φ_cmd − φ̂) − Kd p̃`, pitch likewise with `q̃` (p̃, q̃: gyro rates);
//! - yaw: a heading reference integrates the commanded rate,
//!   `τz = Kp_ψ (ψ_ref − ψ̂) + Kd_ψ (r_cmd − r̃)`;
//! - mixer: solves the "+" rotor equations for four thrusts, clamps them to
//!   [0, T_max], and commands `ω = √(T/k_f)` (assuming the reference battery voltage).
//!
//! Default gains: Kp = 4.0 N m/rad, Kd = 0.26 N m s/rad on roll and pitch. With
//! Ixx = 0.0051 kg m² and the 20 ms motor lag the linearised loop
//! `τ_m I s³ + I s² + Kd s + Kp` has a 10–90 % rise time of [`DOCUMENTED_RISE_TIME_S`]
//! ≈ 0.065 s and < 1 % overshoot (ideal sensors). Yaw: Kp_ψ = 0.9, Kd_ψ = 0.14.

use crate::dynamics::VehicleParams;
use kestrel_geometry::wrap_angle;
use kestrel_types::rng::Rng;
use kestrel_types::{AttitudeCommand, AttitudeEstimate, ImuSample};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// 10–90 % rise time of the roll/pitch loop with the default gains and vehicle (linear
/// model with motor lag, ideal sensors), seconds.
pub const DOCUMENTED_RISE_TIME_S: f64 = 0.065;

/// Configuration of the black box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LowLevelConfig {
    /// Roll/pitch proportional gain, N m/rad.
    pub kp_n_m_rad: f64,
    /// Roll/pitch derivative gain, N m s/rad.
    pub kd_n_m_s_rad: f64,
    /// Yaw proportional gain on the heading error, N m/rad.
    pub yaw_kp_n_m_rad: f64,
    /// Yaw derivative gain on the rate error, N m s/rad.
    pub yaw_kd_n_m_s_rad: f64,
    /// Complementary-filter time constant pulling roll/pitch to the accelerometer,
    /// seconds; 0 switches the accelerometer correction off (pure gyro integration).
    pub accel_correction_tau_s: f64,
    /// Standard deviation of the drifting roll/pitch estimate bias, degrees (0 = none).
    pub bias_std_deg: f64,
    /// Correlation time of that bias, seconds.
    pub bias_tau_s: f64,
    /// Largest roll/pitch command accepted, degrees (commands are clamped).
    pub max_tilt_deg: f64,
    /// Largest heading-reference lead over the estimate, rad (yaw anti-windup).
    pub max_yaw_error_rad: f64,
}

impl Default for LowLevelConfig {
    fn default() -> Self {
        LowLevelConfig {
            kp_n_m_rad: 4.0,
            kd_n_m_s_rad: 0.26,
            yaw_kp_n_m_rad: 0.9,
            yaw_kd_n_m_s_rad: 0.14,
            accel_correction_tau_s: 2.0,
            bias_std_deg: 0.7,
            bias_tau_s: 10.0,
            max_tilt_deg: 35.0,
            max_yaw_error_rad: 0.5,
        }
    }
}

impl LowLevelConfig {
    /// Checks ranges; returns the bad field and what was expected.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let checks: [(&str, f64, bool); 7] = [
            ("kp_n_m_rad", self.kp_n_m_rad, self.kp_n_m_rad >= 0.0),
            ("kd_n_m_s_rad", self.kd_n_m_s_rad, self.kd_n_m_s_rad >= 0.0),
            (
                "accel_correction_tau_s",
                self.accel_correction_tau_s,
                self.accel_correction_tau_s >= 0.0,
            ),
            ("bias_std_deg", self.bias_std_deg, self.bias_std_deg >= 0.0),
            ("bias_tau_s", self.bias_tau_s, self.bias_tau_s > 0.0),
            (
                "max_tilt_deg",
                self.max_tilt_deg,
                self.max_tilt_deg > 0.0 && self.max_tilt_deg < 90.0,
            ),
            (
                "max_yaw_error_rad",
                self.max_yaw_error_rad,
                self.max_yaw_error_rad > 0.0,
            ),
        ];
        for (name, v, ok) in checks {
            if !(ok && v.is_finite()) {
                return Err((name.to_string(), format!("value {v} out of range")));
            }
        }
        Ok(())
    }
}

/// The low-level processor: attitude estimate + PD loops + mixer.
#[derive(Debug, Clone)]
pub struct LowLevel {
    cfg: LowLevelConfig,
    nominal: VehicleParams,
    roll: f64,
    pitch: f64,
    yaw: f64,
    yaw_ref: f64,
    bias_rad: [f64; 2],
    rng: Rng,
    last_t_ns: Option<u64>,
}

impl LowLevel {
    /// A black box for a vehicle with `nominal` parameters (its mixer uses the nominal
    /// thrust and torque coefficients and arm length), starting level with zero yaw.
    /// The estimate bias starts from its stationary distribution, drawn from `rng`.
    pub fn new(cfg: LowLevelConfig, nominal: VehicleParams, mut rng: Rng) -> Self {
        let s = cfg.bias_std_deg.to_radians();
        let bias_rad = [rng.normal() * s, rng.normal() * s];
        LowLevel {
            cfg,
            nominal,
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
            yaw_ref: 0.0,
            bias_rad,
            rng,
            last_t_ns: None,
        }
    }

    /// Starts the estimate at given roll/pitch/yaw (e.g. the true start attitude).
    pub fn set_estimate(&mut self, roll_rad: f64, pitch_rad: f64, yaw_rad: f64) {
        self.roll = roll_rad;
        self.pitch = pitch_rad;
        self.yaw = yaw_rad;
        self.yaw_ref = yaw_rad;
    }

    /// The current drifting roll/pitch estimate bias, rad (for recordings).
    pub fn bias_rad(&self) -> [f64; 2] {
        self.bias_rad
    }

    /// Updates the attitude estimate with one IMU sample and returns it.
    pub fn update_estimate(&mut self, imu: &ImuSample) -> AttitudeEstimate {
        let dt = match self.last_t_ns {
            Some(t0) if imu.t_ns > t0 => (imu.t_ns - t0) as f64 * 1e-9,
            _ => 0.0,
        };
        self.last_t_ns = Some(imu.t_ns);
        let w = imu.gyro_rad_s;
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let cp = if cp.abs() < 1e-3 {
            1e-3f64.copysign(cp)
        } else {
            cp
        };
        let tp = sp / cp;
        self.roll += dt * (w.x + sr * tp * w.y + cr * tp * w.z);
        self.pitch += dt * (cr * w.y - sr * w.z);
        self.yaw += dt * (sr * w.y + cr * w.z) / cp;
        let f = imu.accel_m_s2;
        if self.cfg.accel_correction_tau_s > 0.0 && f.norm() > 1e-6 {
            let roll_acc = (-f.y).atan2(-f.z);
            let pitch_acc = f.x.atan2((f.y * f.y + f.z * f.z).sqrt());
            let k = (dt / self.cfg.accel_correction_tau_s).min(1.0);
            self.roll += k * wrap_angle(roll_acc - self.roll);
            self.pitch += k * (pitch_acc - self.pitch);
        }
        self.roll = wrap_angle(self.roll);
        // Gauss–Markov bias: b ← b·e^{−dt/τ} + σ √(1 − e^{−2dt/τ}) n.
        let s = self.cfg.bias_std_deg.to_radians();
        if s > 0.0 && dt > 0.0 {
            let a = (-dt / self.cfg.bias_tau_s).exp();
            let q = s * (1.0 - a * a).sqrt();
            for b in &mut self.bias_rad {
                *b = *b * a + q * self.rng.normal();
            }
        }
        AttitudeEstimate {
            t_ns: imu.t_ns,
            roll_rad: self.roll + self.bias_rad[0],
            pitch_rad: self.pitch + self.bias_rad[1],
            yaw_rad: self.yaw,
        }
    }

    /// One control tick: from the command, the estimate and the IMU's rates, the rotor
    /// speed commands (front, right, back, left), rad/s, at the reference voltage.
    pub fn control(
        &mut self,
        cmd: &AttitudeCommand,
        est: &AttitudeEstimate,
        imu: &ImuSample,
        dt_s: f64,
    ) -> [f64; 4] {
        let c = &self.cfg;
        let max_tilt = c.max_tilt_deg.to_radians();
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let roll_cmd = finite(cmd.roll_rad).clamp(-max_tilt, max_tilt);
        let pitch_cmd = finite(cmd.pitch_rad).clamp(-max_tilt, max_tilt);
        let rate_cmd = finite(cmd.yaw_rate_rad_s);
        self.yaw_ref += rate_cmd * dt_s;
        let e_yaw = (self.yaw_ref - est.yaw_rad).clamp(-c.max_yaw_error_rad, c.max_yaw_error_rad);
        self.yaw_ref = est.yaw_rad + e_yaw;
        let w = imu.gyro_rad_s;
        let torque = Vector3::new(
            c.kp_n_m_rad * (roll_cmd - est.roll_rad) - c.kd_n_m_s_rad * w.x,
            c.kp_n_m_rad * (pitch_cmd - est.pitch_rad) - c.kd_n_m_s_rad * w.y,
            c.yaw_kp_n_m_rad * e_yaw + c.yaw_kd_n_m_s_rad * (rate_cmd - w.z),
        );
        let t_max = self.nominal.max_rotor_thrust_n();
        let thrust = finite(cmd.thrust_n).clamp(0.0, 4.0 * t_max);
        let thrusts = mix(
            thrust,
            &torque,
            self.nominal.arm_m,
            self.nominal.torque_coeff_m,
        );
        thrusts.map(|t| (t.clamp(0.0, t_max) / self.nominal.thrust_coeff).sqrt())
    }
}

/// "+" mixer: rotor thrusts (front, right, back, left) giving collective `thrust_n` and
/// body torque `torque` for arm `l` and torque coefficient `k_m`:
/// τx = l (T_l − T_r), τy = l (T_f − T_b), τz = k_m (T_f + T_b − T_r − T_l).
pub fn mix(thrust_n: f64, torque: &Vector3<f64>, arm_m: f64, k_m: f64) -> [f64; 4] {
    let t4 = thrust_n / 4.0;
    let x = torque.x / (2.0 * arm_m);
    let y = torque.y / (2.0 * arm_m);
    let z = torque.z / (4.0 * k_m);
    [t4 + y + z, t4 - x - z, t4 - y + z, t4 + x - z]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::dynamics::{ROTOR_SPIN, rotor_positions_body};

    #[test]
    fn mixer_inverts_the_rotor_equations() {
        let (l, km) = (0.17, 0.016);
        let tq = Vector3::new(0.05, -0.03, 0.002);
        let t = mix(4.9, &tq, l, km);
        let pos = rotor_positions_body(l);
        let mut back = Vector3::zeros();
        for k in 0..4 {
            back += pos[k].cross(&Vector3::new(0.0, 0.0, -t[k]));
            back.z += ROTOR_SPIN[k] * km * t[k];
        }
        assert!((back - tq).norm() < 1e-12);
        assert!((t.iter().sum::<f64>() - 4.9).abs() < 1e-12);
    }

    #[test]
    fn level_estimate_from_gravity() {
        let mut ll = LowLevel::new(
            LowLevelConfig {
                bias_std_deg: 0.0,
                accel_correction_tau_s: 0.5,
                ..Default::default()
            },
            VehicleParams::default(),
            Rng::new(1),
        );
        ll.set_estimate(0.2, -0.1, 0.0);
        // Still, level: accel (0, 0, −g); the estimate relaxes to 0 with τ = 0.5 s:
        // after 5 s the residual is 0.2 · e^{−10} ≈ 9e-6.
        let mut est = None;
        for k in 0..5001u64 {
            let s = ImuSample {
                t_ns: k * 1_000_000,
                seq: k,
                gyro_rad_s: Vector3::zeros(),
                accel_m_s2: Vector3::new(0.0, 0.0, -9.81),
            };
            est = Some(ll.update_estimate(&s));
        }
        let e = est.unwrap();
        assert!(e.roll_rad.abs() < 2e-5 && e.pitch_rad.abs() < 2e-5, "{e:?}");
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }
}
