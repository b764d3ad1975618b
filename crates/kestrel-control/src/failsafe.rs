//! Failsafe: vision or link lost for longer than a configurable time → level attitude and
//! a slow descent; normal control resumes when data returns.

use crate::{ControlError, require_non_negative, require_positive};
use kestrel_types::{AttitudeCommand, TimeNs};

/// Failsafe settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeConfig {
    /// Longest time without a valid vision pose before the failsafe engages, s.
    pub vision_timeout_s: f64,
    /// Longest time without any link message before the failsafe engages, s.
    pub link_timeout_s: f64,
    /// Descent rate in failsafe, m/s (positive = down).
    pub descent_rate_m_s: f64,
    /// Gain of the vertical-velocity loop in failsafe, (m/s²)/(m/s).
    pub descent_gain_per_s: f64,
    /// Valid vision poses in a row needed to leave the failsafe.
    pub recover_frames: u32,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            vision_timeout_s: 0.5,
            link_timeout_s: 0.5,
            descent_rate_m_s: 0.3,
            descent_gain_per_s: 2.0,
            recover_frames: 3,
        }
    }
}

impl FailsafeConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), ControlError> {
        require_positive("failsafe.vision_timeout_s", self.vision_timeout_s)?;
        require_positive("failsafe.link_timeout_s", self.link_timeout_s)?;
        require_non_negative("failsafe.descent_rate_m_s", self.descent_rate_m_s)?;
        require_non_negative("failsafe.descent_gain_per_s", self.descent_gain_per_s)
    }
}

/// The flight mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// Position control on.
    Normal,
    /// Data lost: level attitude, slow descent.
    Failsafe,
}

/// Tracks data freshness and produces the descent command.
#[derive(Debug, Clone, PartialEq)]
pub struct Failsafe {
    /// Settings.
    pub config: FailsafeConfig,
    last_link_ns: Option<TimeNs>,
    last_vision_ns: Option<TimeNs>,
    start_ns: Option<TimeNs>,
    good_in_row: u32,
    mode: FlightMode,
    vz_m_s: f64,
    engagements: u32,
}

impl Failsafe {
    /// A new monitor (normal mode; the timeouts count from the first tick).
    pub fn new(config: FailsafeConfig) -> Self {
        Self {
            config,
            last_link_ns: None,
            last_vision_ns: None,
            start_ns: None,
            good_in_row: 0,
            mode: FlightMode::Normal,
            vz_m_s: 0.0,
            engagements: 0,
        }
    }

    /// Current mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// How many times the failsafe has engaged.
    pub fn engagements(&self) -> u32 {
        self.engagements
    }

    /// A link message arrived at `now_ns`; `vision_valid` tells whether it carried a pose.
    pub fn on_link(&mut self, now_ns: TimeNs, vision_valid: bool) {
        self.last_link_ns = Some(now_ns);
        if vision_valid {
            self.last_vision_ns = Some(now_ns);
            self.good_in_row = self.good_in_row.saturating_add(1);
        } else {
            self.good_in_row = 0;
        }
    }

    /// Updates the mode at `now_ns`. `vz_est_m_s` is the estimator's vertical velocity,
    /// used to seed the failsafe's own IMU-integrated vertical velocity on entry.
    pub fn update(&mut self, now_ns: TimeNs, vz_est_m_s: Option<f64>) -> FlightMode {
        let start = *self.start_ns.get_or_insert(now_ns);
        let age = |t: Option<TimeNs>| now_ns.saturating_sub(t.unwrap_or(start)) as f64 * 1e-9;
        let lost = age(self.last_vision_ns) > self.config.vision_timeout_s
            || age(self.last_link_ns) > self.config.link_timeout_s;
        match self.mode {
            FlightMode::Normal if lost => {
                self.mode = FlightMode::Failsafe;
                self.engagements += 1;
                self.good_in_row = 0;
                self.vz_m_s = vz_est_m_s.unwrap_or(0.0);
            }
            FlightMode::Failsafe if !lost && self.good_in_row >= self.config.recover_frames => {
                self.mode = FlightMode::Normal;
            }
            _ => {}
        }
        self.mode
    }

    /// The failsafe command: level, no yaw rate, thrust from a vertical-velocity loop on
    /// the IMU-integrated vertical velocity (`a_z_level_m_s2`: this tick's level-frame
    /// vertical acceleration, z down). `hover_thrust_n` is the controller's current hover
    /// thrust estimate (nominal + z I-term).
    pub fn command(
        &mut self,
        t_ns: TimeNs,
        a_z_level_m_s2: f64,
        dt_s: f64,
        hover_thrust_n: f64,
        params: &crate::VehicleParams,
    ) -> AttitudeCommand {
        // Leaky integration (τ = 2 s) so an accelerometer bias cannot run the velocity away.
        self.vz_m_s += (a_z_level_m_s2 - self.vz_m_s / 2.0) * dt_s;
        let a_cmd = self.config.descent_gain_per_s * (self.config.descent_rate_m_s - self.vz_m_s);
        let g = params.gravity_m_s2;
        let thrust_n =
            (hover_thrust_n * (1.0 - a_cmd / g)).clamp(params.min_thrust_n, params.max_thrust_n);
        AttitudeCommand {
            t_ns,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            thrust_n,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    const MS: TimeNs = 1_000_000;

    #[test]
    fn vision_loss_engages_and_return_recovers() {
        // Given vision every 66 ms, when it stops for longer than the 0.5 s timeout, then
        // the failsafe engages; when 3 valid frames return, normal control resumes.
        let mut fs = Failsafe::new(FailsafeConfig::default());
        let mut t = 0;
        fs.update(t, None);
        for _ in 0..10 {
            t += 66 * MS;
            fs.on_link(t, true);
            assert_eq!(fs.update(t, None), FlightMode::Normal);
        }
        // Link still alive but no pose (tracking failed).
        for _ in 0..10 {
            t += 66 * MS;
            fs.on_link(t, false);
            fs.update(t, Some(0.0));
        }
        assert_eq!(fs.mode(), FlightMode::Failsafe);
        for k in 0..3 {
            t += 66 * MS;
            fs.on_link(t, true);
            let m = fs.update(t, None);
            assert_eq!(m == FlightMode::Normal, k == 2);
        }
        assert_eq!(fs.engagements(), 1);
    }

    #[test]
    fn link_loss_engages() {
        let mut fs = Failsafe::new(FailsafeConfig::default());
        fs.update(0, None);
        fs.on_link(10 * MS, true);
        assert_eq!(fs.update(500 * MS, None), FlightMode::Normal);
        assert_eq!(fs.update(511 * MS, None), FlightMode::Failsafe);
    }

    #[test]
    fn failsafe_command_is_level_and_descends() {
        // Given the vehicle at rest in failsafe, then the command is level with thrust below
        // hover (accelerate downward toward the descent rate); once descending faster than
        // the rate, thrust is above hover.
        let p = crate::VehicleParams::default();
        let mut fs = Failsafe::new(FailsafeConfig::default());
        let c = fs.command(0, 0.0, 0.001, p.hover_thrust_n, &p);
        assert_eq!((c.roll_rad, c.pitch_rad, c.yaw_rate_rad_s), (0.0, 0.0, 0.0));
        assert!(c.thrust_n < p.hover_thrust_n);
        for _ in 0..1000 {
            fs.command(0, 1.0, 0.001, p.hover_thrust_n, &p); // 1 s at 1 m/s² down
        }
        let c = fs.command(0, 0.0, 0.001, p.hover_thrust_n, &p);
        assert!(c.thrust_n > p.hover_thrust_n);
    }
}
