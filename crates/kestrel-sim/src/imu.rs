//! IMU model: 3-axis gyro and accelerometer sampled at the simulation rate (1 kHz) with
//! white noise, a bias that starts at a random value and random-walks, and a constant
//! per-axis scale error drawn at start.
//!
//! Discrete model, sample interval Δt: `meas = (1 + s) ⊙ true + b + n`, `n ~ N(0, N²/Δt)`
//! (N = noise density), `b_{k+1} = b_k + w`, `w ~ N(0, K² Δt)` (K = bias random walk).
//! Allan deviation: σ(τ) = N/√τ for white noise, K·√(τ/3) for the walk.
//!
//! # Default figures (MEMS IMU of the Hummingbird's class)
//!
//! The AscTec AutoPilot carries ADXRS610-type rate gyros and an LIS3L02DQ-type
//! accelerometer. Data-sheet noise densities are 0.05 °/s/√Hz and ≈ 50 µg/√Hz; on a
//! flying quad, motor vibration dominates the accelerometer, so the default is raised to
//! 0.01 m/s²/√Hz (≈ 0.32 m/s² per 1 kHz sample, inside the 0.3–1 m/s² the design notes
//! use).
//!
//! | quantity | gyro | accelerometer |
//! |---|---|---|
//! | noise density N | 8.7e-4 rad/s/√Hz (0.05 °/s/√Hz) → 0.028 rad/s per sample | 0.01 m/s²/√Hz → 0.32 m/s² per sample |
//! | initial bias σ | 0.0035 rad/s (0.2 °/s, after start-up calibration) | 0.08 m/s² (8 mg) |
//! | bias random walk K | 3e-5 rad/s/√s | 1e-3 m/s²/√s |
//! | scale error σ | 0.5 % | 1 % |

use kestrel_types::rng::Rng;
use kestrel_types::{ImuSample, TimeNs};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Noise figures of one 3-axis sensor (same on each axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// White-noise density N, units/√Hz (units: rad/s or m/s²).
    pub noise_density: f64,
    /// Standard deviation of the bias at start, units.
    pub bias_initial_std: f64,
    /// Bias random walk K, units/√s.
    pub bias_random_walk: f64,
    /// Standard deviation of the constant scale error (fraction, 0.01 = 1 %).
    pub scale_error_std: f64,
}

impl SensorNoise {
    /// A perfect sensor.
    pub fn ideal() -> Self {
        SensorNoise {
            noise_density: 0.0,
            bias_initial_std: 0.0,
            bias_random_walk: 0.0,
            scale_error_std: 0.0,
        }
    }
}

/// IMU configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Gyro figures (rad/s).
    pub gyro: SensorNoise,
    /// Accelerometer figures (m/s²).
    pub accel: SensorNoise,
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            gyro: SensorNoise {
                noise_density: 0.05f64.to_radians(),
                bias_initial_std: 0.2f64.to_radians(),
                bias_random_walk: 3e-5,
                scale_error_std: 0.005,
            },
            accel: SensorNoise {
                noise_density: 0.01,
                bias_initial_std: 0.08,
                bias_random_walk: 1e-3,
                scale_error_std: 0.01,
            },
        }
    }
}

impl ImuConfig {
    /// A noise-free, bias-free IMU.
    pub fn ideal() -> Self {
        ImuConfig {
            gyro: SensorNoise::ideal(),
            accel: SensorNoise::ideal(),
        }
    }
}

#[derive(Debug, Clone)]
struct Channel {
    cfg: SensorNoise,
    bias: Vector3<f64>,
    scale: Vector3<f64>,
}

impl Channel {
    fn new(cfg: SensorNoise, rng: &mut Rng) -> Self {
        let mut v = || Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let bias = v() * cfg.bias_initial_std;
        let scale = v() * cfg.scale_error_std;
        Channel { cfg, bias, scale }
    }

    fn measure(&mut self, truth: &Vector3<f64>, dt_s: f64, rng: &mut Rng) -> Vector3<f64> {
        let sigma_white = if dt_s > 0.0 {
            self.cfg.noise_density / dt_s.sqrt()
        } else {
            0.0
        };
        let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma_white;
        let out = truth + truth.component_mul(&self.scale) + self.bias + noise;
        let walk = Vector3::new(rng.normal(), rng.normal(), rng.normal())
            * (self.cfg.bias_random_walk * dt_s.max(0.0).sqrt());
        self.bias += walk;
        out
    }
}

/// A simulated IMU with its own random stream.
#[derive(Debug, Clone)]
pub struct Imu {
    gyro: Channel,
    accel: Channel,
    rng: Rng,
    seq: u64,
}

impl Imu {
    /// An IMU drawing its biases and scale errors (and later its noise) from `rng`.
    pub fn new(cfg: ImuConfig, mut rng: Rng) -> Self {
        let gyro = Channel::new(cfg.gyro, &mut rng);
        let accel = Channel::new(cfg.accel, &mut rng);
        Imu {
            gyro,
            accel,
            rng,
            seq: 0,
        }
    }

    /// One sample at `t_ns` from the true body rate (rad/s) and specific force (m/s²),
    /// both in the body frame; `dt_s` is the sample interval.
    pub fn sample(
        &mut self,
        t_ns: TimeNs,
        rate_body_rad_s: &Vector3<f64>,
        specific_force_body_m_s2: &Vector3<f64>,
        dt_s: f64,
    ) -> ImuSample {
        let gyro = self.gyro.measure(rate_body_rad_s, dt_s, &mut self.rng);
        let accel = self
            .accel
            .measure(specific_force_body_m_s2, dt_s, &mut self.rng);
        let s = ImuSample {
            t_ns,
            seq: self.seq,
            gyro_rad_s: gyro,
            accel_m_s2: accel,
        };
        self.seq += 1;
        s
    }

    /// Current true gyro bias, rad/s (for recordings and estimator tests).
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.gyro.bias
    }

    /// Current true accelerometer bias, m/s².
    pub fn accel_bias(&self) -> Vector3<f64> {
        self.accel.bias
    }
}

/// Overlapping Allan deviation of a sequence sampled every `dt_s`, at cluster size `m`
/// samples (τ = m·dt). Returns `None` when the series is too short (< 2m + 1 samples).
pub fn allan_deviation(x: &[f64], dt_s: f64, m: usize) -> Option<f64> {
    let n = x.len();
    if m == 0 || n < 2 * m + 1 {
        return None;
    }
    // Integrate to θ, then σ²(τ) = Σ (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² (N − 2m)).
    let mut theta = Vec::with_capacity(n + 1);
    theta.push(0.0);
    let mut acc = 0.0;
    for v in x {
        acc += v * dt_s;
        theta.push(acc);
    }
    let tau = m as f64 * dt_s;
    let count = theta.len() - 2 * m;
    let mut sum = 0.0;
    for k in 0..count {
        let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
        sum += d * d;
    }
    Some((sum / (2.0 * tau * tau * count as f64)).sqrt())
}
