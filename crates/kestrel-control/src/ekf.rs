//! Delayed-fusion EKF (beyond the paper): propagated with the IMU at 1 kHz, fusing each
//! vision pose at its capture time (ring buffer of past states and inputs, re-propagation
//! to now), with χ² innovation gating and a vision-delay estimate.
//!
//! State (10), in named blocks ([`idx`], PX4 EKF2's `IdxDof` slices): position `p`
//! ([`idx::POS`], world, m), velocity `v` ([`idx::VEL`], world, m/s), yaw offset `δψ`
//! ([`idx::YAW_OFFSET`], rad, world yaw = IMU integrated yaw + δψ), and an acceleration
//! bias `b` ([`idx::ACCEL_BIAS`], m/s²) in the yaw-free frame 0̄. Model: `a_world = Rz(ψ_imu + δψ)·(a_0̄ − b)` with
//! `a_0̄ = R_0̄B·f_B + g·e_z`. Because `b` lives in the level frame, it absorbs both the
//! accelerometer bias and the roll/pitch-estimate bias of the low-level processor (a tilt
//! error δθ appears as a horizontal acceleration g·δθ) — the design notes name the latter
//! as what dominates the paper's wobble. `b` is a first-order Gauss–Markov process so it
//! can follow a drifting attitude bias.

use crate::controller::{ControlShell, Gains, PositionController, TickEstimate};
use crate::delay::DelayEstimator;
use crate::failsafe::{FailsafeConfig, FlightMode};
use crate::inversion::VehicleParams;
use crate::math::{level_accel, rot_z, wrap_angle, yaw_of};
use crate::{ControlError, require_positive};
use kestrel_types::{
    AttitudeCommand, FlightController, LinkMessage, NavEstimate, OnboardInput, TimeNs,
};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use std::collections::VecDeque;

/// A named block of the state vector: where it starts, and (in the type) how many
/// elements it has — PX4 EKF2's `IdxDof` (`State::vel`, `State::pos`, …). The same block
/// indexes the covariance's rows and columns ([`cov_block`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IdxDof<const DOF: usize> {
    /// Index of the block's first element.
    pub idx: usize,
}

impl<const DOF: usize> IdxDof<DOF> {
    /// Number of elements (degrees of freedom) of the block.
    pub const DOF: usize = DOF;

    /// The block's values in `x`.
    pub fn get(self, x: &State) -> SVector<f64, DOF> {
        x.fixed_rows::<DOF>(self.idx).into_owned()
    }

    /// Writes the block's values into `x`.
    pub fn set(self, x: &mut State, value: &SVector<f64, DOF>) {
        x.fixed_rows_mut::<DOF>(self.idx).copy_from(value);
    }

    /// The block's indices into the state (and the covariance's rows or columns).
    pub fn indices(self) -> std::ops::Range<usize> {
        self.idx..self.idx + DOF
    }
}

impl IdxDof<1> {
    /// The value of a one-element block.
    pub fn scalar(self, x: &State) -> f64 {
        x[self.idx]
    }

    /// Writes a one-element block.
    pub fn set_scalar(self, x: &mut State, value: f64) {
        x[self.idx] = value;
    }
}

/// The state's blocks, in order (they tile `0..N`).
pub mod idx {
    use super::IdxDof;
    /// Position, world frame, m.
    pub const POS: IdxDof<3> = IdxDof { idx: 0 };
    /// Velocity, world frame, m/s.
    pub const VEL: IdxDof<3> = IdxDof { idx: 3 };
    /// Yaw offset δψ, rad: world yaw = the IMU's integrated yaw + δψ.
    pub const YAW_OFFSET: IdxDof<1> = IdxDof { idx: 6 };
    /// Acceleration bias in the yaw-free frame 0̄, m/s².
    pub const ACCEL_BIAS: IdxDof<3> = IdxDof { idx: 7 };
}

/// Number of states.
pub const N: usize = idx::ACCEL_BIAS.idx + 3;
/// State vector.
pub type State = SVector<f64, N>;
/// State covariance.
pub type Cov = SMatrix<f64, N, N>;

/// The covariance block of `rows` × `cols` (e.g. `cov_block(&p, idx::POS, idx::VEL)`).
pub fn cov_block<const R: usize, const C: usize>(
    p: &Cov,
    rows: IdxDof<R>,
    cols: IdxDof<C>,
) -> SMatrix<f64, R, C> {
    p.fixed_view::<R, C>(rows.idx, cols.idx).into_owned()
}

/// Writes the covariance (or Jacobian) block of `rows` × `cols`.
fn set_block<const R: usize, const C: usize>(
    m: &mut Cov,
    rows: IdxDof<R>,
    cols: IdxDof<C>,
    value: &SMatrix<f64, R, C>,
) {
    m.fixed_view_mut::<R, C>(rows.idx, cols.idx)
        .copy_from(value);
}

/// Which capture time the EKF uses for a vision pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// The capture timestamp carried by the message.
    Timestamps,
    /// Receipt time minus the delay estimated from the data (for cameras whose timestamps
    /// cannot be trusted); until the estimate exists, `nominal_delay_s`.
    EstimatedDelay,
}

/// Settings of the EKF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfConfig {
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// White acceleration noise density (accelerometer noise + unmodelled forces), m/s²/√Hz.
    pub accel_noise_m_s2_sqrt_hz: f64,
    /// Stationary standard deviation of the level-frame acceleration bias, m/s².
    pub bias_sigma_m_s2: f64,
    /// Correlation time of the bias (Gauss–Markov), s.
    pub bias_tau_s: f64,
    /// Random walk of the yaw offset (gyro yaw drift), rad/√s.
    pub yaw_walk_rad_sqrt_s: f64,
    /// Vision position noise (1σ), m.
    pub vision_pos_sigma_m: f64,
    /// Vision yaw noise (1σ), rad.
    pub vision_yaw_sigma_rad: f64,
    /// χ² gate on the 4-D innovation (18.47 = 99.9 % for 4 degrees of freedom).
    pub gate_chi2: f64,
    /// Rejections in a row after which the filter re-initialises from vision.
    pub max_rejects: u32,
    /// Length of the state/input history, s (must exceed the largest vision delay).
    pub buffer_s: f64,
    /// Capture-time source.
    pub time_source: TimeSource,
    /// Delay assumed with [`TimeSource::EstimatedDelay`] until the estimate exists, s.
    pub nominal_delay_s: f64,
    /// Initial 1σ of velocity, m/s.
    pub init_velocity_sigma_m_s: f64,
}

impl Default for EkfConfig {
    fn default() -> Self {
        Self {
            gravity_m_s2: 9.81,
            accel_noise_m_s2_sqrt_hz: 0.1,
            bias_sigma_m_s2: 0.2,
            bias_tau_s: 10.0,
            yaw_walk_rad_sqrt_s: 0.005,
            vision_pos_sigma_m: 0.003,
            vision_yaw_sigma_rad: 0.02,
            gate_chi2: 18.47,
            max_rejects: 8,
            buffer_s: 0.6,
            time_source: TimeSource::Timestamps,
            nominal_delay_s: 0.115,
            init_velocity_sigma_m_s: 0.3,
        }
    }
}

impl EkfConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), ControlError> {
        require_positive("ekf.gravity_m_s2", self.gravity_m_s2)?;
        require_positive(
            "ekf.accel_noise_m_s2_sqrt_hz",
            self.accel_noise_m_s2_sqrt_hz,
        )?;
        require_positive("ekf.bias_sigma_m_s2", self.bias_sigma_m_s2)?;
        require_positive("ekf.bias_tau_s", self.bias_tau_s)?;
        require_positive("ekf.yaw_walk_rad_sqrt_s", self.yaw_walk_rad_sqrt_s)?;
        require_positive("ekf.vision_pos_sigma_m", self.vision_pos_sigma_m)?;
        require_positive("ekf.vision_yaw_sigma_rad", self.vision_yaw_sigma_rad)?;
        require_positive("ekf.gate_chi2", self.gate_chi2)?;
        require_positive("ekf.buffer_s", self.buffer_s)?;
        require_positive("ekf.init_velocity_sigma_m_s", self.init_velocity_sigma_m_s)?;
        crate::require_non_negative("ekf.nominal_delay_s", self.nominal_delay_s)
    }
}

#[derive(Debug, Clone)]
struct Slot {
    t_ns: TimeNs,
    x: State,
    p: Cov,
    a_level: Vector3<f64>,
    imu_yaw_rad: f64,
    dt_s: f64,
}

/// Outcome of one vision fusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fusion {
    /// First pose: the filter was (re)initialised.
    Initialised,
    /// Fused.
    Accepted,
    /// Rejected by the χ² gate.
    Rejected,
    /// Capture time older than the history (or newer than now): dropped.
    OutOfWindow,
}

/// The delayed-fusion EKF.
#[derive(Debug, Clone)]
pub struct DelayedEkf {
    cfg: EkfConfig,
    buf: VecDeque<Slot>,
    cap: usize,
    initialised: bool,
    rejects_in_row: u32,
    /// Counters: accepted, rejected, out-of-window.
    counts: [u64; 3],
    last_nis: Option<f64>,
    delay: DelayEstimator,
    ts_delay_sum_s: f64,
    ts_delay_n: u64,
}

fn dyaw_matrix(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0)
}

impl DelayedEkf {
    /// A filter with the given configuration (uninitialised until the first vision pose).
    pub fn new(cfg: EkfConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        let cap = ((cfg.buffer_s * 1000.0).ceil() as usize).max(2);
        Ok(Self {
            cfg,
            buf: VecDeque::with_capacity(cap + 1),
            cap,
            initialised: false,
            rejects_in_row: 0,
            counts: [0; 3],
            last_nis: None,
            delay: DelayEstimator::new(300, 5, 0.998),
            ts_delay_sum_s: 0.0,
            ts_delay_n: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.cfg
    }

    /// Whether a vision pose has initialised the filter.
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// The current state `[p, v, δψ, b]` (blocks: [`idx`]).
    pub fn state(&self) -> Option<State> {
        self.buf.back().filter(|_| self.initialised).map(|s| s.x)
    }

    /// The current covariance.
    pub fn covariance(&self) -> Option<Cov> {
        self.buf.back().filter(|_| self.initialised).map(|s| s.p)
    }

    /// The IMU's integrated yaw at the latest tick, rad.
    pub fn imu_yaw_rad(&self) -> f64 {
        self.buf.back().map_or(0.0, |s| s.imu_yaw_rad)
    }

    /// World yaw estimate = IMU yaw + δψ, rad.
    pub fn yaw_rad(&self) -> Option<f64> {
        self.state()
            .map(|x| wrap_angle(self.imu_yaw_rad() + idx::YAW_OFFSET.scalar(&x)))
    }

    /// Counts of accepted, rejected (gated) and out-of-window vision poses.
    pub fn fusion_counts(&self) -> [u64; 3] {
        self.counts
    }

    /// Normalised innovation squared of the last fused/gated pose.
    pub fn last_nis(&self) -> Option<f64> {
        self.last_nis
    }

    /// The vision delay estimated from the data (vision vs. IMU motion), s.
    pub fn estimated_delay_s(&self) -> Option<f64> {
        self.delay.estimate_s(30)
    }

    /// The mean capture-to-receipt delay from the message timestamps, s.
    pub fn timestamp_delay_s(&self) -> Option<f64> {
        (self.ts_delay_n > 0).then(|| self.ts_delay_sum_s / self.ts_delay_n as f64)
    }

    fn propagate(
        &self,
        x: &State,
        p: &Cov,
        a_level: &Vector3<f64>,
        imu_yaw: f64,
        dt: f64,
    ) -> (State, Cov) {
        use idx::{ACCEL_BIAS, POS, VEL, YAW_OFFSET};
        let yaw = imu_yaw + YAW_OFFSET.scalar(x);
        let r = rot_z(yaw);
        let b = ACCEL_BIAS.get(x);
        let a_corr = a_level - b;
        let a_w = r * a_corr;
        let mut xn = *x;
        let v = VEL.get(x);
        let pn = POS.get(x) + v * dt + 0.5 * a_w * dt * dt;
        let vn = v + a_w * dt;
        let decay = (-dt / self.cfg.bias_tau_s).exp();
        POS.set(&mut xn, &pn);
        VEL.set(&mut xn, &vn);
        ACCEL_BIAS.set(&mut xn, &(b * decay));
        // Jacobian of the transition.
        let mut f = Cov::identity();
        set_block(&mut f, POS, VEL, &(Matrix3::identity() * dt));
        let dv_dyaw = dyaw_matrix(yaw) * a_corr * dt;
        set_block(&mut f, VEL, YAW_OFFSET, &dv_dyaw);
        set_block(&mut f, POS, YAW_OFFSET, &(dv_dyaw * (0.5 * dt)));
        set_block(&mut f, VEL, ACCEL_BIAS, &(-r * dt));
        set_block(&mut f, POS, ACCEL_BIAS, &(-r * (0.5 * dt * dt)));
        for i in ACCEL_BIAS.indices() {
            f[(i, i)] = decay;
        }
        let qa = self.cfg.accel_noise_m_s2_sqrt_hz.powi(2) * dt;
        let qb = 2.0 * self.cfg.bias_sigma_m_s2.powi(2) / self.cfg.bias_tau_s * dt;
        let qy = self.cfg.yaw_walk_rad_sqrt_s.powi(2) * dt;
        let mut pn_cov = f * p * f.transpose();
        for k in 0..3 {
            // white acceleration: velocity gets qa, position qa·dt²/3, cross qa·dt/2
            let (ip, iv, ib) = (POS.idx + k, VEL.idx + k, ACCEL_BIAS.idx + k);
            pn_cov[(ip, ip)] += qa * dt * dt / 3.0;
            pn_cov[(ip, iv)] += qa * dt / 2.0;
            pn_cov[(iv, ip)] += qa * dt / 2.0;
            pn_cov[(iv, iv)] += qa;
            pn_cov[(ib, ib)] += qb;
        }
        pn_cov[(YAW_OFFSET.idx, YAW_OFFSET.idx)] += qy;
        (xn, pn_cov)
    }

    /// One IMU tick at `t_ns`: `a_level` is `R_0̄B·f_B + g·e_z` (from the low-level
    /// processor's roll and pitch), `imu_yaw_rad` its integrated yaw.
    pub fn predict(&mut self, t_ns: TimeNs, a_level: Vector3<f64>, imu_yaw_rad: f64) {
        let (x, p, dt) = match self.buf.back() {
            Some(last) if t_ns > last.t_ns => {
                let dt = ((t_ns - last.t_ns) as f64 * 1e-9).min(0.02);
                let (x, p) = self.propagate(&last.x, &last.p, &a_level, imu_yaw_rad, dt);
                (x, p, dt)
            }
            Some(_) => return,
            None => (State::zeros(), Cov::identity(), 0.0),
        };
        if let Some(xs) = self.initialised.then_some(&x) {
            let a_w = rot_z(imu_yaw_rad + idx::YAW_OFFSET.scalar(xs)) * a_level;
            self.delay.push_imu(t_ns, &a_w);
        }
        self.buf.push_back(Slot {
            t_ns,
            x,
            p,
            a_level,
            imu_yaw_rad,
            dt_s: dt,
        });
        while self.buf.len() > self.cap {
            self.buf.pop_front();
        }
    }

    fn init_state(&self, pos: &Vector3<f64>, yaw_off: f64) -> (State, Cov) {
        use idx::{ACCEL_BIAS, POS, VEL, YAW_OFFSET};
        let mut x = State::zeros();
        POS.set(&mut x, pos);
        YAW_OFFSET.set_scalar(&mut x, yaw_off);
        let mut p = Cov::zeros();
        for (block, sigma) in [
            (POS, self.cfg.vision_pos_sigma_m),
            (VEL, self.cfg.init_velocity_sigma_m_s),
            (ACCEL_BIAS, self.cfg.bias_sigma_m_s2),
        ] {
            for i in block.indices() {
                p[(i, i)] = sigma.powi(2);
            }
        }
        p[(YAW_OFFSET.idx, YAW_OFFSET.idx)] = self.cfg.vision_yaw_sigma_rad.powi(2);
        (x, p)
    }

    fn repropagate_from(&mut self, k: usize) {
        for j in k + 1..self.buf.len() {
            let (x, p) = {
                let prev = &self.buf[j - 1];
                let cur = &self.buf[j];
                self.propagate(&prev.x, &prev.p, &cur.a_level, cur.imu_yaw_rad, cur.dt_s)
            };
            self.buf[j].x = x;
            self.buf[j].p = p;
        }
    }

    /// Fuses a vision pose (world position, world yaw) received at `now_ns`, captured at
    /// `t_capture_ns` (used or replaced per [`TimeSource`]).
    pub fn fuse_vision(
        &mut self,
        now_ns: TimeNs,
        t_capture_ns: TimeNs,
        position_m: &Vector3<f64>,
        yaw_rad: f64,
    ) -> Fusion {
        if now_ns >= t_capture_ns {
            self.ts_delay_sum_s += (now_ns - t_capture_ns) as f64 * 1e-9;
            self.ts_delay_n += 1;
        }
        if self.initialised {
            self.delay.push_vision(now_ns, *position_m);
        }
        let t_used = match self.cfg.time_source {
            TimeSource::Timestamps => t_capture_ns,
            TimeSource::EstimatedDelay => {
                let d = self.estimated_delay_s().unwrap_or(self.cfg.nominal_delay_s);
                now_ns.saturating_sub((d * 1e9) as TimeNs)
            }
        };
        let k = self.buf.partition_point(|s| s.t_ns <= t_used);
        if k == 0 || self.buf.is_empty() {
            self.counts[2] += 1;
            return Fusion::OutOfWindow;
        }
        let k = k - 1;
        let imu_yaw_k = self.buf[k].imu_yaw_rad;
        if !self.initialised || self.rejects_in_row >= self.cfg.max_rejects {
            let (x, p) = self.init_state(position_m, wrap_angle(yaw_rad - imu_yaw_k));
            self.buf[k].x = x;
            self.buf[k].p = p;
            self.repropagate_from(k);
            self.initialised = true;
            self.rejects_in_row = 0;
            self.delay.break_sequence();
            return Fusion::Initialised;
        }
        use idx::{POS, YAW_OFFSET};
        let (x, p) = (self.buf[k].x, self.buf[k].p);
        // Measurement: rows 0..3 the position, row 3 the world yaw.
        let mut h = SMatrix::<f64, 4, N>::zeros();
        for (row, i) in POS.indices().enumerate() {
            h[(row, i)] = 1.0;
        }
        h[(3, YAW_OFFSET.idx)] = 1.0;
        let dp = position_m - POS.get(&x);
        let y = nalgebra::Vector4::new(
            dp.x,
            dp.y,
            dp.z,
            wrap_angle(yaw_rad - imu_yaw_k - YAW_OFFSET.scalar(&x)),
        );
        let sp = self.cfg.vision_pos_sigma_m.powi(2);
        let r = nalgebra::Matrix4::from_diagonal(&nalgebra::Vector4::new(
            sp,
            sp,
            sp,
            self.cfg.vision_yaw_sigma_rad.powi(2),
        ));
        let s = h * p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            self.counts[1] += 1;
            return Fusion::Rejected;
        };
        let nis = (y.transpose() * s_inv * y)[(0, 0)];
        self.last_nis = Some(nis);
        if nis > self.cfg.gate_chi2 {
            self.rejects_in_row += 1;
            self.counts[1] += 1;
            return Fusion::Rejected;
        }
        self.rejects_in_row = 0;
        let kg = p * h.transpose() * s_inv;
        let mut xn = x + kg * y;
        let yaw_offset = wrap_angle(YAW_OFFSET.scalar(&xn));
        YAW_OFFSET.set_scalar(&mut xn, yaw_offset);
        let ikh = Cov::identity() - kg * h;
        let pn = ikh * p * ikh.transpose() + kg * r * kg.transpose();
        self.buf[k].x = xn;
        self.buf[k].p = 0.5 * (pn + pn.transpose());
        self.repropagate_from(k);
        self.counts[0] += 1;
        Fusion::Accepted
    }

    /// Notes that a link message arrived without a pose (breaks the delay estimator's triples).
    pub fn vision_missing(&mut self) {
        self.delay.break_sequence();
    }
}

/// Settings of the EKF controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfControllerConfig {
    /// Vehicle parameters.
    pub vehicle: VehicleParams,
    /// Controller gains.
    pub gains: Gains,
    /// Failsafe settings.
    pub failsafe: FailsafeConfig,
    /// The filter.
    pub ekf: EkfConfig,
}

impl Default for EkfControllerConfig {
    /// Tuned gains, default filter.
    fn default() -> Self {
        Self {
            vehicle: VehicleParams::default(),
            gains: Gains::tuned(),
            failsafe: FailsafeConfig::default(),
            ekf: EkfConfig::default(),
        }
    }
}

/// PID/PI control on the delayed-fusion EKF's estimate.
#[derive(Debug, Clone)]
pub struct EkfController {
    ekf: DelayedEkf,
    shell: ControlShell,
}

impl EkfController {
    /// A controller with the given configuration.
    pub fn new(cfg: EkfControllerConfig) -> Result<Self, ControlError> {
        Ok(Self {
            shell: ControlShell::new(cfg.vehicle, cfg.gains, cfg.failsafe)?,
            ekf: DelayedEkf::new(cfg.ekf)?,
        })
    }

    /// The filter.
    pub fn ekf(&self) -> &DelayedEkf {
        &self.ekf
    }

    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.shell.mode()
    }

    /// The position controller (for inspection).
    pub fn position_controller(&self) -> &PositionController {
        self.shell.position_controller()
    }
}

impl FlightController for EkfController {
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        self.shell.on_link(now_ns, msg);
        match &msg.world_from_body {
            Some(iso) => {
                let yaw = yaw_of(iso.rotation.to_rotation_matrix().matrix());
                self.ekf
                    .fuse_vision(now_ns, msg.t_capture_ns, &iso.translation.vector, yaw);
            }
            None => self.ekf.vision_missing(),
        }
    }

    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let t = input.imu.t_ns;
        let dt = self.shell.begin_tick(t);
        let a_level = level_accel(
            &input.imu.accel_m_s2,
            input.attitude.roll_rad,
            input.attitude.pitch_rad,
            self.shell.params().gravity_m_s2,
        );
        self.ekf.predict(t, a_level, input.attitude.yaw_rad);
        let x = self.ekf.state();
        let est = TickEstimate {
            nav: self.estimate(),
            vertical_velocity_m_s: x.map(|x| idx::VEL.get(&x).z),
            level_accel_z_m_s2: a_level.z - x.map_or(0.0, |x| idx::ACCEL_BIAS.get(&x).z),
        };
        self.shell.command(input, dt, &est)
    }

    fn estimate(&self) -> Option<NavEstimate> {
        let x = self.ekf.state()?;
        Some(NavEstimate {
            t_ns: self.shell.last_t_ns().unwrap_or(0),
            position_m: idx::POS.get(&x),
            velocity_m_s: idx::VEL.get(&x),
            yaw_rad: self.ekf.yaw_rad()?,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn state_blocks_tile_the_state_in_order() {
        // Given the named blocks, then they cover 0..N once each, in the documented order
        // [p, v, δψ, b], and a block writes exactly its own elements.
        let blocks = [
            idx::POS.indices(),
            idx::VEL.indices(),
            idx::YAW_OFFSET.indices(),
            idx::ACCEL_BIAS.indices(),
        ];
        let flat: Vec<usize> = blocks.iter().cloned().flatten().collect();
        assert_eq!(flat, (0..N).collect::<Vec<_>>());
        let mut x = State::zeros();
        idx::VEL.set(&mut x, &Vector3::new(1.0, 2.0, 3.0));
        idx::YAW_OFFSET.set_scalar(&mut x, 4.0);
        assert_eq!(
            x.as_slice(),
            &[0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0]
        );
        let mut p = Cov::zeros();
        p[(3, 7)] = 5.0;
        assert_eq!(cov_block(&p, idx::VEL, idx::ACCEL_BIAS)[(0, 0)], 5.0);
    }
}
