//! A small analytic plant for tests and quick tuning — **not** the simulator (that is
//! `kestrel-sim`, which renders and tracks real frames). A point mass with first-order
//! attitude and thrust lags, a low-level attitude estimate with a drifting roll/pitch bias
//! and a drifting integrated yaw, an IMU with white noise and bias, gusts, pushes, battery
//! sag, and vision poses delayed by the paper's Table I statistics (camera 86.9 ± 20.6 ms,
//! max 121; link half of 55.1 ± 18.8 ms round trip, max 48). Deterministic for a seed.

use crate::metrics::TrackSample;
use kestrel_types::rng::Rng;
use kestrel_types::{
    AttitudeEstimate, FlightController, ImuSample, LinkMessage, NavEstimate, OnboardInput,
    Setpoint, TimeNs,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// A push: force `force_n` (world) during `[t_s, t_s + duration_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Start, s.
    pub t_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Force, world frame, N.
    pub force_n: [f64; 3],
}

/// Testbed settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TestbedConfig {
    /// Vehicle mass, kg.
    pub mass_kg: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Roll/pitch response time constant of the low-level loop, s.
    pub attitude_tau_s: f64,
    /// Thrust (motor) time constant, s.
    pub thrust_tau_s: f64,
    /// Yaw-rate response time constant, s.
    pub yaw_rate_tau_s: f64,
    /// Linear drag, 1/s.
    pub drag_per_s: f64,
    /// Accelerometer white noise per 1 kHz sample, m/s².
    pub accel_noise_m_s2: f64,
    /// Accelerometer constant bias 1σ (drawn per run), m/s².
    pub accel_bias_sigma_m_s2: f64,
    /// Roll/pitch estimate bias: stationary σ, rad (Gauss–Markov).
    pub attitude_bias_sigma_rad: f64,
    /// Roll/pitch estimate bias correlation time, s.
    pub attitude_bias_tau_s: f64,
    /// Gyro z bias (integrated yaw drift), rad/s.
    pub yaw_drift_rad_s: f64,
    /// Gust force: stationary σ per axis, N (Gauss–Markov, τ = 1 s).
    pub gust_sigma_n: f64,
    /// Battery sag: fraction of thrust lost per minute.
    pub battery_sag_per_min: f64,
    /// Vision frame rate, Hz.
    pub vision_rate_hz: f64,
    /// Vision position noise 1σ, m.
    pub vision_sigma_m: f64,
    /// Vision yaw noise 1σ, rad.
    pub vision_yaw_sigma_rad: f64,
    /// Camera delay mean, std, max, ms.
    pub camera_delay_ms: [f64; 3],
    /// One-way link delay mean, std, max, ms.
    pub link_delay_ms: [f64; 3],
    /// Vision dropouts `[from_s, to_s)` (messages still arrive, without a pose).
    pub vision_outages_s: Vec<[f64; 2]>,
    /// Link outages `[from_s, to_s)` (messages captured then are lost).
    pub link_outages_s: Vec<[f64; 2]>,
    /// Pushes.
    pub pushes: Vec<Push>,
    /// Setpoint schedule: (from time s, setpoint), held until the next entry.
    pub setpoints: Vec<(f64, Setpoint)>,
    /// Ground height (z down), m.
    pub ground_z_m: f64,
}

impl Default for TestbedConfig {
    /// Hover at the origin with the paper's delays and the design notes' disturbance levels.
    fn default() -> Self {
        Self {
            mass_kg: 0.5,
            gravity_m_s2: 9.81,
            attitude_tau_s: 0.07,
            thrust_tau_s: 0.02,
            yaw_rate_tau_s: 0.05,
            drag_per_s: 0.2,
            accel_noise_m_s2: 0.5,
            accel_bias_sigma_m_s2: 0.07,
            attitude_bias_sigma_rad: 0.7f64.to_radians(),
            attitude_bias_tau_s: 10.0,
            yaw_drift_rad_s: 0.002,
            gust_sigma_n: 0.05,
            battery_sag_per_min: 0.08,
            vision_rate_hz: 15.0,
            vision_sigma_m: 0.002,
            vision_yaw_sigma_rad: 0.01,
            camera_delay_ms: [86.9, 20.6, 121.0],
            link_delay_ms: [27.55, 9.4, 48.0],
            vision_outages_s: Vec::new(),
            link_outages_s: Vec::new(),
            pushes: Vec::new(),
            setpoints: vec![(
                0.0,
                Setpoint {
                    position_m: Vector3::zeros(),
                    yaw_rad: 0.0,
                },
            )],
            ground_z_m: 1.0,
        }
    }
}

/// One logged tick (every 10 ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Logged {
    /// Truth vs. setpoint.
    pub track: TrackSample,
    /// True velocity, world, m/s.
    pub velocity_m_s: [f64; 3],
    /// The controller's estimate, if it gives one.
    pub estimate: Option<NavEstimate>,
}

fn gm_step(x: f64, sigma: f64, tau: f64, dt: f64, rng: &mut Rng) -> f64 {
    let a = (-dt / tau).exp();
    a * x + sigma * (1.0 - a * a).sqrt() * rng.normal()
}

fn setpoint_at(cfg: &TestbedConfig, t_s: f64) -> Setpoint {
    cfg.setpoints
        .iter()
        .rev()
        .find(|(t0, _)| *t0 <= t_s)
        .or(cfg.setpoints.first())
        .map_or(
            Setpoint {
                position_m: Vector3::zeros(),
                yaw_rad: 0.0,
            },
            |(_, s)| *s,
        )
}

/// Flies `controller` on the testbed for `duration_s`, starting hovering at the origin.
pub fn run(
    cfg: &TestbedConfig,
    controller: &mut dyn FlightController,
    duration_s: f64,
    seed: u64,
) -> Vec<Logged> {
    let mut rng = Rng::new(seed);
    let dt = 1e-3;
    let g = cfg.gravity_m_s2;
    let m = cfg.mass_kg;
    let mut p = Vector3::<f64>::zeros();
    let mut v = Vector3::<f64>::zeros();
    let (mut roll, mut pitch, mut yaw, mut yaw_rate) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut thrust = m * g;
    let bias_acc = Vector3::new(
        rng.gauss(0.0, cfg.accel_bias_sigma_m_s2),
        rng.gauss(0.0, cfg.accel_bias_sigma_m_s2),
        rng.gauss(0.0, cfg.accel_bias_sigma_m_s2),
    );
    let mut att_bias = [
        rng.gauss(0.0, cfg.attitude_bias_sigma_rad),
        rng.gauss(0.0, cfg.attitude_bias_sigma_rad),
    ];
    let mut gust = [0.0f64; 3];
    let mut imu_yaw_drift = 0.0;
    let frame_ns = (1e9 / cfg.vision_rate_hz) as TimeNs;
    let mut next_frame_ns: TimeNs = 0;
    let mut last_delivery: TimeNs = 0;
    let mut pending: VecDeque<(TimeNs, LinkMessage)> = VecDeque::new();
    let mut log = Vec::new();
    let steps = (duration_s / dt).round() as u64;
    for k in 0..steps {
        let t_ns = k * 1_000_000;
        let t_s = k as f64 * dt;
        // Vision capture.
        if t_ns >= next_frame_ns {
            next_frame_ns += frame_ns;
            let lost = cfg
                .vision_outages_s
                .iter()
                .any(|w| t_s >= w[0] && t_s < w[1]);
            let pose = (!lost).then(|| {
                let noisy = p + Vector3::new(
                    rng.gauss(0.0, cfg.vision_sigma_m),
                    rng.gauss(0.0, cfg.vision_sigma_m),
                    rng.gauss(0.0, cfg.vision_sigma_m),
                );
                let q = UnitQuaternion::from_euler_angles(
                    roll,
                    pitch,
                    yaw + rng.gauss(0.0, cfg.vision_yaw_sigma_rad),
                );
                Isometry3::from_parts(Translation3::from(noisy), q)
            });
            let draw = |rng: &mut Rng, d: [f64; 3]| rng.gauss(d[0], d[1]).clamp(0.3 * d[0], d[2]);
            let cam = draw(&mut rng, cfg.camera_delay_ms);
            let link = draw(&mut rng, cfg.link_delay_ms);
            let sent = t_ns + (cam * 1e6) as TimeNs;
            let arrive = (sent + (link * 1e6) as TimeNs).max(last_delivery);
            last_delivery = arrive;
            let link_down = cfg.link_outages_s.iter().any(|w| t_s >= w[0] && t_s < w[1]);
            if !link_down {
                pending.push_back((
                    arrive,
                    LinkMessage {
                        t_capture_ns: t_ns,
                        t_sent_ns: sent,
                        world_from_body: pose,
                        setpoint: setpoint_at(cfg, t_s),
                    },
                ));
            }
        }
        while let Some((arrive, _)) = pending.front() {
            if *arrive <= t_ns {
                if let Some((_, msg)) = pending.pop_front() {
                    controller.on_link(t_ns, &msg);
                }
            } else {
                break;
            }
        }
        // Environment.
        for gi in &mut gust {
            *gi = gm_step(*gi, cfg.gust_sigma_n, 1.0, dt, &mut rng);
        }
        for b in &mut att_bias {
            *b = gm_step(
                *b,
                cfg.attitude_bias_sigma_rad,
                cfg.attitude_bias_tau_s,
                dt,
                &mut rng,
            );
        }
        imu_yaw_drift += cfg.yaw_drift_rad_s * dt;
        let mut f_ext = Vector3::new(gust[0], gust[1], gust[2]);
        for push in &cfg.pushes {
            if t_s >= push.t_s && t_s < push.t_s + push.duration_s {
                f_ext += Vector3::from(push.force_n);
            }
        }
        // Dynamics.
        let r = kestrel_types::rotation_from_yaw_pitch_roll(yaw, pitch, roll);
        let a = r * Vector3::new(0.0, 0.0, -thrust / m) + Vector3::new(0.0, 0.0, g) + f_ext / m
            - cfg.drag_per_s * v;
        // IMU and attitude estimate (before this tick's command).
        let f_body = r.transpose() * (a - Vector3::new(0.0, 0.0, g))
            + bias_acc
            + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * cfg.accel_noise_m_s2;
        let input = OnboardInput {
            imu: ImuSample {
                t_ns,
                seq: k,
                gyro_rad_s: Vector3::new(0.0, 0.0, yaw_rate + cfg.yaw_drift_rad_s),
                accel_m_s2: f_body,
            },
            attitude: AttitudeEstimate {
                t_ns,
                roll_rad: roll + att_bias[0],
                pitch_rad: pitch + att_bias[1],
                yaw_rad: yaw + imu_yaw_drift,
            },
        };
        let cmd = controller.step(&input);
        // Integrate.
        p += v * dt + 0.5 * a * dt * dt;
        v += a * dt;
        if p.z > cfg.ground_z_m {
            p.z = cfg.ground_z_m;
            v.z = v.z.min(0.0);
            v.x *= 0.9;
            v.y *= 0.9;
        }
        // The black box holds its *estimated* attitude at the command, so the true attitude
        // settles at command − bias.
        roll += (cmd.roll_rad - att_bias[0] - roll) * dt / cfg.attitude_tau_s;
        pitch += (cmd.pitch_rad - att_bias[1] - pitch) * dt / cfg.attitude_tau_s;
        yaw_rate += (cmd.yaw_rate_rad_s - yaw_rate) * dt / cfg.yaw_rate_tau_s;
        yaw += yaw_rate * dt;
        let eff = 1.0 - cfg.battery_sag_per_min * t_s / 60.0;
        thrust += (cmd.thrust_n * eff - thrust) * dt / cfg.thrust_tau_s;
        if k % 10 == 0 {
            let sp = setpoint_at(cfg, t_s);
            log.push(Logged {
                track: TrackSample {
                    t_s,
                    position_m: [p.x, p.y, p.z],
                    setpoint_m: [sp.position_m.x, sp.position_m.y, sp.position_m.z],
                    yaw_rad: yaw,
                    yaw_setpoint_rad: sp.yaw_rad,
                },
                velocity_m_s: [v.x, v.y, v.z],
                estimate: controller.estimate(),
            });
        }
    }
    log
}
