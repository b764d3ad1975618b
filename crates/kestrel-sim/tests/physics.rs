//! Vehicle + black box + IMU against analytic results.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_sim::dynamics::{G_M_S2, StepInputs, Vehicle, VehicleParams, VehicleState};
use kestrel_sim::imu::{Imu, ImuConfig, SensorNoise, allan_deviation};
use kestrel_sim::lowlevel::{DOCUMENTED_RISE_TIME_S, LowLevel, LowLevelConfig};
use kestrel_types::rng::Rng;
use kestrel_types::{AttitudeCommand, yaw_pitch_roll};
use nalgebra::Vector3;

/// Flies the vehicle with the black box and an ideal IMU for `n` ms under a constant
/// command; returns the roll angle each ms and the final vehicle.
fn fly(
    params: VehicleParams,
    ll_cfg: LowLevelConfig,
    cmd: AttitudeCommand,
    n: usize,
) -> (Vec<f64>, Vehicle) {
    // Rotors start at the hover speed of the vehicle without payload (what the black box
    // believes it flies).
    let nominal = VehicleParams {
        payload_kg: 0.0,
        ..params
    };
    let mut v = Vehicle::new(params, VehicleState::at_rest(nominal.hover_rotor_rad_s()));
    let mut imu = Imu::new(ImuConfig::ideal(), Rng::new(1));
    let mut ll = LowLevel::new(ll_cfg, params, Rng::new(2));
    let mut roll = Vec::with_capacity(n);
    for k in 0..n {
        let t_ns = k as u64 * 1_000_000;
        let t_s = k as f64 * 1e-3;
        let mut inp = StepInputs::rotors([0.0; 4]);
        inp.speed_factor = params.battery.speed_factor(t_s);
        let f = v.specific_force_body(&inp);
        let s = imu.sample(t_ns, &v.state.rate_rad_s, &f, 1e-3);
        let est = ll.update_estimate(&s);
        inp.rotor_cmd_rad_s = ll.control(&cmd, &est, &s, 1e-3);
        roll.push(yaw_pitch_roll(v.state.attitude.to_rotation_matrix().matrix())[2]);
        v.step(1e-3, &inp);
    }
    (roll, v)
}

fn quiet_lowlevel() -> LowLevelConfig {
    LowLevelConfig {
        bias_std_deg: 0.0,
        accel_correction_tau_s: 0.0,
        ..Default::default()
    }
}

fn no_sag() -> VehicleParams {
    let mut p = VehicleParams::default();
    p.battery.sag_v_per_s = 0.0;
    p
}

fn cmd(roll_rad: f64, thrust_n: f64) -> AttitudeCommand {
    AttitudeCommand {
        t_ns: 0,
        roll_rad,
        pitch_rad: 0.0,
        yaw_rate_rad_s: 0.0,
        thrust_n,
    }
}

#[test]
fn hover_command_equal_to_weight_holds_height() {
    // Through the black box: a thrust command of m·g, level, with a full battery and
    // ideal sensors gives hover rotor speeds exactly; nothing moves (rounding only).
    let p = no_sag();
    let (_, v) = fly(
        p,
        quiet_lowlevel(),
        cmd(0.0, p.total_mass_kg() * G_M_S2),
        2000,
    );
    assert!(v.state.position_m.norm() < 1e-9, "{:?}", v.state.position_m);
    for w in v.state.rotor_rad_s {
        assert!((w - p.hover_rotor_rad_s()).abs() < 1e-6);
    }
}

#[test]
fn battery_sag_makes_the_same_command_lift_less() {
    // Sag s V/s from V_ref: lift factor (1 − s t/V)² ≈ 1 − 2 s t / V, so with drag off the
    // vehicle sinks with z̈ = 2 g s t / V → z(t) = g s t³ / (3 V). The 20 ms motor lag
    // shifts t by τ: z ≈ g s (t − τ)³ / (3V). The neglected (s t / V)² term is ≤ 0.4 %
    // of the lift deficit at t = 10 s. Tolerance 2 %.
    let mut p = VehicleParams {
        drag_n_s_m: [0.0; 3],
        ..Default::default()
    };
    p.battery.sag_v_per_s = 0.01;
    let (_, v) = fly(
        p,
        quiet_lowlevel(),
        cmd(0.0, p.total_mass_kg() * G_M_S2),
        10_000,
    );
    let t = 10.0 - p.motor_tau_s;
    let expect = G_M_S2 * 0.01 * t * t * t / (3.0 * p.battery.reference_v);
    let z = v.state.position_m.z;
    assert!(
        (z - expect).abs() < 0.02 * expect,
        "z = {z}, expected {expect}"
    );
}

#[test]
fn roll_step_rise_time_matches_documented_and_linear_model() {
    // A 1° roll step. The linearised loop is I φ̈ = u, τ_m u̇ = Kp(φc − φ) − Kd φ̇ − u
    // (thrust linear in the command near hover). Integrate that independently with a
    // fine Euler step and compare 10–90 % rise times. Differences: the ω² rotor
    // nonlinearity (a 1° step needs ±0.035 N·m → ±0.1 N a rotor, ±8 % of hover thrust,
    // so the quadratic term changes the torque by ≲ 2 %), the 1 ms zero-order hold
    // (≈ 0.5 ms delay) and the 1 ms sampling of the crossing times (±1 ms each).
    // Tolerance: 5 % of the rise time + 3 ms.
    let p = no_sag();
    let ll = quiet_lowlevel();
    let step = 1f64.to_radians();
    let (roll, _) = fly(p, ll, cmd(step, p.total_mass_kg() * G_M_S2), 500);
    let crossing = |ys: &[f64], dt: f64, level: f64| {
        ys.iter().position(|y| *y >= level * step).unwrap() as f64 * dt
    };
    let rise_sim = crossing(&roll, 1e-3, 0.9) - crossing(&roll, 1e-3, 0.1);

    let ixx = p.inertia_kg_m2[0];
    let (mut th, mut w, mut u) = (0.0, 0.0, 0.0);
    let h = 1e-5;
    let mut lin = Vec::new();
    for _ in 0..50_000 {
        let uc = ll.kp_n_m_rad * (step - th) - ll.kd_n_m_s_rad * w;
        u += (uc - u) / p.motor_tau_s * h;
        w += u / ixx * h;
        th += w * h;
        lin.push(th);
    }
    let rise_lin = crossing(&lin, h, 0.9) - crossing(&lin, h, 0.1);
    let tol = 0.05 * rise_lin + 0.003;
    assert!(
        (rise_sim - rise_lin).abs() < tol,
        "sim {rise_sim} s, linear model {rise_lin} s"
    );
    // The documented figure is the linear model's, quoted to 5 ms.
    assert!(
        (DOCUMENTED_RISE_TIME_S - rise_lin).abs() < 0.05 * rise_lin,
        "documented {DOCUMENTED_RISE_TIME_S}, model {rise_lin}"
    );
    // Settles at the command (PD on the angle with no steady disturbance).
    assert!((roll[499] - step).abs() < 0.02 * step);
}

fn imu_series(cfg: ImuConfig, seed: u64, n: usize) -> Vec<[Vector3<f64>; 2]> {
    let mut imu = Imu::new(cfg, Rng::new(seed));
    let f = Vector3::new(0.0, 0.0, -G_M_S2);
    (0..n)
        .map(|k| {
            let s = imu.sample(k as u64 * 1_000_000, &Vector3::zeros(), &f, 1e-3);
            [s.gyro_rad_s, s.accel_m_s2]
        })
        .collect()
}

#[test]
fn imu_white_noise_allan_deviation_matches_density() {
    // White noise only: σ_A(τ) = N / √τ. For the overlapping estimator with n samples
    // and cluster m the relative standard error is ≈ 1/√(n/m) (white noise has many
    // degrees of freedom); n = 200 000, m ≤ 100 → ≤ 2.2 %; averaging 3 axes → 1.3 %.
    // Tolerance 6 % (> 4σ).
    let mut cfg = ImuConfig::ideal();
    cfg.gyro.noise_density = ImuConfig::default().gyro.noise_density;
    cfg.accel.noise_density = ImuConfig::default().accel.noise_density;
    let n = 200_000;
    let data = imu_series(cfg, 11, n);
    for (sensor, density) in [(0, cfg.gyro.noise_density), (1, cfg.accel.noise_density)] {
        for m in [1usize, 10, 100] {
            let mut mean = 0.0;
            for axis in 0..3 {
                let x: Vec<f64> = data.iter().map(|d| d[sensor][axis]).collect();
                let offset = if sensor == 1 && axis == 2 {
                    -G_M_S2
                } else {
                    0.0
                };
                let x: Vec<f64> = x.iter().map(|v| v - offset).collect();
                mean += allan_deviation(&x, 1e-3, m).unwrap() / 3.0;
            }
            let expect = density / (m as f64 * 1e-3).sqrt();
            assert!(
                (mean / expect - 1.0).abs() < 0.06,
                "sensor {sensor} m {m}: {mean} vs {expect}"
            );
        }
    }
}

#[test]
fn imu_bias_random_walk_allan_deviation_matches() {
    // Bias random walk only: σ_A(τ) = K √(τ/3). 200 s at 1 kHz, τ = 5 s: n/m = 40
    // clusters; for random-walk noise the overlapping estimator has ≈ 0.75·n/m ≈ 30
    // equivalent degrees of freedom → relative std ≈ 1/√(2·30) ≈ 13 % per axis, 7.5 % over
    // 3 axes. Tolerance 30 % (4σ).
    let mut cfg = ImuConfig::ideal();
    cfg.gyro = SensorNoise {
        bias_random_walk: 1e-3,
        ..SensorNoise::ideal()
    };
    let n = 200_000;
    let data = imu_series(cfg, 12, n);
    let m = 5000;
    let mut mean = 0.0;
    for axis in 0..3 {
        let x: Vec<f64> = data.iter().map(|d| d[0][axis]).collect();
        mean += allan_deviation(&x, 1e-3, m).unwrap() / 3.0;
    }
    let expect = 1e-3 * (5.0f64 / 3.0).sqrt();
    assert!((mean / expect - 1.0).abs() < 0.3, "{mean} vs {expect}");
}

#[test]
fn imu_initial_bias_and_scale_spread_match_configuration() {
    // 2000 IMUs at rest, no white noise: the first gyro sample is the initial bias; the
    // first accel z sample is −g(1 + s) + b. Sample std of n normals has relative std
    // 1/√(2n) = 1.6 %; tolerance 8 % (5σ).
    let cfg = ImuConfig {
        gyro: SensorNoise {
            noise_density: 0.0,
            bias_random_walk: 0.0,
            ..ImuConfig::default().gyro
        },
        accel: SensorNoise {
            noise_density: 0.0,
            bias_random_walk: 0.0,
            bias_initial_std: 0.0,
            ..ImuConfig::default().accel
        },
    };
    let n = 2000;
    let (mut g2, mut s2) = (0.0, 0.0);
    for seed in 0..n {
        let d = imu_series(cfg, 1000 + seed, 1);
        g2 += d[0][0].x * d[0][0].x;
        let s = d[0][1].z / -G_M_S2 - 1.0;
        s2 += s * s;
    }
    let g_std = (g2 / n as f64).sqrt();
    let s_std = (s2 / n as f64).sqrt();
    assert!(
        (g_std / cfg.gyro.bias_initial_std - 1.0).abs() < 0.08,
        "{g_std}"
    );
    assert!(
        (s_std / cfg.accel.scale_error_std - 1.0).abs() < 0.08,
        "{s_std}"
    );
}

#[test]
fn attitude_estimate_bias_has_configured_statistics() {
    // The black box's Gauss–Markov bias: stationary std σ, correlation e^{−Δ/τ}.
    // 2000 s with τ = 10 s → ≈ 100 independent stretches per axis, 200 over both axes:
    // the std estimate has relative error ≈ 1/√200 ≈ 7 %; tolerance 25 %.
    let cfg = LowLevelConfig {
        bias_std_deg: 0.7,
        bias_tau_s: 10.0,
        ..Default::default()
    };
    let mut ll = LowLevel::new(cfg, VehicleParams::default(), Rng::new(21));
    let mut sq = 0.0;
    let n = 2_000_000u64;
    for k in 0..n {
        let s = kestrel_types::ImuSample {
            t_ns: k * 1_000_000,
            seq: k,
            gyro_rad_s: Vector3::zeros(),
            accel_m_s2: Vector3::new(0.0, 0.0, -G_M_S2),
        };
        ll.update_estimate(&s);
        if k % 100 == 0 {
            let b = ll.bias_rad();
            sq += b[0] * b[0] + b[1] * b[1];
        }
    }
    let std_deg = (sq / (2.0 * (n / 100) as f64)).sqrt().to_degrees();
    assert!((std_deg / 0.7 - 1.0).abs() < 0.25, "{std_deg}");
}

#[test]
fn payload_the_black_box_does_not_know_about_sinks_at_the_analytic_rate() {
    // Command = the nominal (no payload) weight; true mass m0 + mp: z̈ = g·mp/(m0 + mp)
    // → z(t) = ½ g mp/(m0+mp) t² with drag off. The black box's mixer uses the nominal
    // coefficients, so the rotors spin at the nominal hover speed. Over 1 s the only
    // error is RK4 (≪ 1e-9 m); tolerance 1e-6 m.
    let mut p = no_sag();
    p.drag_n_s_m = [0.0; 3];
    p.payload_kg = 0.1;
    let (_, v) = fly(p, quiet_lowlevel(), cmd(0.0, p.mass_kg * G_M_S2), 1000);
    let expect = 0.5 * G_M_S2 * 0.1 / 0.6;
    assert!(
        (v.state.position_m.z - expect).abs() < 1e-6,
        "{} vs {expect}",
        v.state.position_m.z
    );
}

#[test]
fn wind_drags_a_level_hovering_vehicle_to_the_wind_speed() {
    // Level hover, wind 1 m/s along x, linear drag c_x: m v̇ = c (w − v) →
    // v(t) = w (1 − e^{−c t / m}); at t = 2 s with c/m = 0.3 s⁻¹, 0.4512 m/s. RK4 error
    // negligible; the attitude stays level (ideal sensors, no torque from drag at the
    // centre). Tolerance 1e-6 m/s.
    let p = no_sag();
    let mut v = Vehicle::new(p, VehicleState::at_rest(p.hover_rotor_rad_s()));
    let w = p.hover_rotor_rad_s();
    let inp = StepInputs {
        wind_world_m_s: Vector3::new(1.0, 0.0, 0.0),
        ..StepInputs::rotors([w; 4])
    };
    for _ in 0..2000 {
        v.step(1e-3, &inp);
    }
    let expect = 1.0 - (-p.drag_n_s_m[0] / p.total_mass_kg() * 2.0).exp();
    assert!(
        (v.state.velocity_m_s.x - expect).abs() < 1e-6,
        "{}",
        v.state.velocity_m_s.x
    );
}

mod mixer_props {
    use kestrel_sim::dynamics::{ROTOR_SPIN, rotor_positions_body};
    use kestrel_sim::lowlevel::mix;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]
        #[test]
        fn mixer_reproduces_thrust_and_torque(
            t in 0.0f64..20.0, tx in -0.5f64..0.5, ty in -0.5f64..0.5, tz in -0.05f64..0.05,
            l in 0.05f64..0.5, km in 0.005f64..0.05,
        ) {
            let tq = Vector3::new(tx, ty, tz);
            let th = mix(t, &tq, l, km);
            let pos = rotor_positions_body(l);
            let mut back = Vector3::zeros();
            for k in 0..4 {
                back += pos[k].cross(&Vector3::new(0.0, 0.0, -th[k]));
                back.z += ROTOR_SPIN[k] * km * th[k];
            }
            // Linear algebra on values ≤ 20: rounding ≲ 1e-13.
            prop_assert!((back - tq).norm() < 1e-10);
            prop_assert!((th.iter().sum::<f64>() - t).abs() < 1e-10);
        }
    }
}
