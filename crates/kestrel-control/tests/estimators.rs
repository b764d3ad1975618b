//! Given/when/then tests of the delayed-fusion EKF with the simulator's IMU model.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use kestrel_control::ekf::{cov_block, idx};
use kestrel_control::{DelayedEkf, EkfConfig, Fusion};
use kestrel_sim::imu::{Imu, ImuConfig, SensorNoise};
use kestrel_types::TimeNs;
use kestrel_types::rng::Rng;
use nalgebra::Vector3;

const G: f64 = 9.81;
const MS: TimeNs = 1_000_000;

/// A level point mass swinging on x and y: position, velocity, acceleration at `t`.
fn truth(t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let (ax, wx, ay, wy) = (0.3, 1.3, 0.2, 2.1);
    (
        Vector3::new(ax * (wx * t).sin(), ay * (wy * t).cos(), 0.0),
        Vector3::new(ax * wx * (wx * t).cos(), -ay * wy * (wy * t).sin(), 0.0),
        Vector3::new(
            -ax * wx * wx * (wx * t).sin(),
            -ay * wy * wy * (wy * t).cos(),
            0.0,
        ),
    )
}

/// IMU with the simulator's default figures but no scale error (the EKF does not model it).
fn imu_config() -> ImuConfig {
    let mut c = ImuConfig::default();
    c.accel.scale_error_std = 0.0;
    c.gyro = SensorNoise::ideal();
    c
}

/// EKF settings matching `imu_config()`: white noise density, a bias random walk
/// (Gauss–Markov with τ long enough that σ²·2/τ equals the walk density², σ = the
/// initial bias std), vision σ as simulated below.
fn matched_config() -> EkfConfig {
    let imu = imu_config().accel;
    let sigma_b = imu.bias_initial_std;
    EkfConfig {
        accel_noise_m_s2_sqrt_hz: imu.noise_density,
        bias_sigma_m_s2: sigma_b,
        bias_tau_s: 2.0 * sigma_b * sigma_b / (imu.bias_random_walk * imu.bias_random_walk),
        vision_pos_sigma_m: 0.003,
        vision_yaw_sigma_rad: 0.01,
        gate_chi2: 1e9, // no gating in consistency tests
        ..EkfConfig::default()
    }
}

struct Flight {
    ekf: DelayedEkf,
    imu: Imu,
}

/// Flies `seconds` with vision at 15 Hz delayed by `delay_ms`; returns the EKF and the
/// true accelerometer bias.
fn fly(seed: u64, seconds: f64, delay_ms: u64, cfg: EkfConfig) -> Flight {
    let mut ekf = DelayedEkf::new(cfg).unwrap();
    let mut imu = Imu::new(imu_config(), Rng::derive(seed, 1));
    let mut rng = Rng::derive(seed, 2);
    let mut pending: Vec<(TimeNs, TimeNs, Vector3<f64>, f64)> = Vec::new();
    let steps = (seconds * 1000.0) as u64;
    for k in 1..=steps {
        let t_ns = k * MS;
        let t = k as f64 * 1e-3;
        let (p, _, a) = truth(t);
        let s = imu.sample(
            t_ns,
            &Vector3::zeros(),
            &(a - Vector3::new(0.0, 0.0, G)),
            1e-3,
        );
        ekf.predict(t_ns, s.accel_m_s2 + Vector3::new(0.0, 0.0, G), 0.0);
        if k % 67 == 0 {
            let noisy = p + Vector3::new(
                rng.gauss(0.0, 0.003),
                rng.gauss(0.0, 0.003),
                rng.gauss(0.0, 0.003),
            );
            pending.push((t_ns + delay_ms * MS, t_ns, noisy, rng.gauss(0.0, 0.01)));
        }
        while pending.first().is_some_and(|m| m.0 <= t_ns) {
            let (now, tc, pos, yaw) = pending.remove(0);
            ekf.fuse_vision(now, tc, &pos, yaw);
        }
    }
    Flight { ekf, imu }
}

#[test]
fn accelerometer_bias_converges() {
    // Given the simulator's IMU (bias σ 0.08 m/s², noise 0.01 m/s²/√Hz) on a swinging,
    // level vehicle and vision delayed by 110 ms, when the EKF has flown 30 s, then its
    // bias estimate matches the true bias within 4σ of its own reported covariance
    // (probability of a false failure < 1e-4 per axis if the filter is consistent), and that
    // σ is below 0.01 m/s² (bias observable through position over 30 s).
    let f = fly(11, 30.0, 110, matched_config());
    let x = f.ekf.state().unwrap();
    let p = f.ekf.covariance().unwrap();
    let truth_b = f.imu.accel_bias();
    let (b, p_b) = (
        idx::ACCEL_BIAS.get(&x),
        cov_block(&p, idx::ACCEL_BIAS, idx::ACCEL_BIAS),
    );
    for i in 0..3 {
        let sigma = p_b[(i, i)].sqrt();
        let err = b[i] - truth_b[i];
        assert!(sigma < 0.01, "axis {i}: sigma {sigma}");
        assert!(
            err.abs() < 4.0 * sigma,
            "axis {i}: bias err {err} vs 4σ {}",
            4.0 * sigma
        );
    }
    // And it is not trivially zero: the true bias is several σ away from the prior mean 0
    // on at least one axis (this seed draws |b| ≈ 0.1 m/s²).
    assert!(truth_b.norm() > 0.03);
}

#[test]
fn delayed_update_equals_undelayed_update_at_capture_time() {
    // Given two filters fed the same IMU stream, when one receives each vision pose at its
    // capture time (zero delay) and the other 50 ms later (buffer + re-propagation), then
    // their current states and covariances agree to round-off once both have seen the pose.
    let cfg = matched_config();
    let mut a = DelayedEkf::new(cfg).unwrap();
    let mut b = DelayedEkf::new(cfg).unwrap();
    let mut imu = Imu::new(imu_config(), Rng::new(5));
    let mut rng = Rng::new(6);
    let mut pending = Vec::new();
    let mut compared = 0;
    for k in 1..=3000u64 {
        let t_ns = k * MS;
        let (p, _, acc) = truth(k as f64 * 1e-3);
        let s = imu.sample(
            t_ns,
            &Vector3::zeros(),
            &(acc - Vector3::new(0.0, 0.0, G)),
            1e-3,
        );
        let a_level = s.accel_m_s2 + Vector3::new(0.0, 0.0, G);
        a.predict(t_ns, a_level, 0.0);
        b.predict(t_ns, a_level, 0.0);
        if k % 67 == 0 {
            let pos = p + Vector3::new(rng.gauss(0.0, 0.003), 0.0, 0.0);
            a.fuse_vision(t_ns, t_ns, &pos, 0.0);
            pending.push((t_ns + 50 * MS, t_ns, pos));
        }
        while pending
            .first()
            .is_some_and(|m: &(TimeNs, TimeNs, Vector3<f64>)| m.0 <= t_ns)
        {
            let (now, tc, pos) = pending.remove(0);
            let r = b.fuse_vision(now, tc, &pos, 0.0);
            assert!(matches!(r, Fusion::Accepted | Fusion::Initialised));
        }
        if pending.is_empty() && a.is_initialised() && k % 67 > 0 {
            let (xa, xb) = (a.state().unwrap(), b.state().unwrap());
            let (pa, pb) = (a.covariance().unwrap(), b.covariance().unwrap());
            assert!(
                (xa - xb).amax() < 1e-9,
                "state differs by {}",
                (xa - xb).amax()
            );
            assert!((pa - pb).amax() < 1e-12);
            compared += 1;
        }
    }
    assert!(compared > 100);
}

/// Wilson–Hilferty quantile of χ²(k) for the standard-normal quantile `z`.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

#[test]
fn estimation_error_is_consistent_with_reported_covariance() {
    // Given M = 24 seeded flights, when each ends after 8 s, then the average normalised
    // estimation error squared (NEES) of [p, v] lies inside the two-sided 99 % interval of
    // χ²(6M)/M (z = ±2.576, Wilson–Hilferty) — i.e. the reported covariance is neither
    // optimistic nor pessimistic.
    let m = 24;
    let mut sum = 0.0;
    for seed in 0..m {
        let f = fly(100 + seed, 8.0, 100, matched_config());
        let x = f.ekf.state().unwrap();
        let p = f.ekf.covariance().unwrap();
        let (tp, tv, _) = truth(8.0);
        let mut e = nalgebra::SVector::<f64, 6>::zeros();
        for i in 0..3 {
            e[i] = x[i] - tp[i];
            e[i + 3] = x[i + 3] - tv[i];
        }
        let p6 = p.fixed_view::<6, 6>(0, 0).into_owned();
        sum += (e.transpose() * p6.try_inverse().unwrap() * e)[(0, 0)];
    }
    let k = 6.0 * m as f64;
    let (lo, hi) = (
        chi2_quantile(k, -2.576) / m as f64,
        chi2_quantile(k, 2.576) / m as f64,
    );
    let nees = sum / m as f64;
    assert!(
        nees > lo && nees < hi,
        "mean NEES {nees} outside [{lo}, {hi}]"
    );
}

#[test]
fn outliers_are_gated() {
    // Given a converged filter, when a pose 0.5 m off arrives (≈ 100σ), then it is rejected
    // and the state does not move; the next good pose is accepted.
    let mut cfg = matched_config();
    cfg.gate_chi2 = 18.47;
    let mut f = fly(3, 5.0, 100, cfg);
    let before = f.ekf.state().unwrap();
    let t_ns = 5000 * MS;
    let (p, _, _) = truth(5.0);
    let r = f.ekf.fuse_vision(
        t_ns,
        t_ns - 100 * MS,
        &(p + Vector3::new(0.5, 0.0, 0.0)),
        0.0,
    );
    assert_eq!(r, Fusion::Rejected);
    assert_eq!(f.ekf.state().unwrap(), before);
    let (p_then, _, _) = truth(4.9);
    let r = f.ekf.fuse_vision(t_ns, t_ns - 100 * MS, &p_then, 0.0);
    assert_eq!(r, Fusion::Accepted);
}
