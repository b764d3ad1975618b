//! Vehicle dynamics: a 6-DOF rigid body (world z down), four fixed-pitch rotors in "+"
//! configuration, first-order motor lag, linear drag, a sagging battery, an optional
//! payload and ground contact with a flat floor, integrated with classic RK4 at a fixed
//! step (1 kHz in the runner).
//!
//! # Numbers and where they come from (AscTec Hummingbird class)
//!
//! | quantity | value | source |
//! |---|---|---|
//! | take-off mass | 0.50 kg | AscTec Hummingbird spec sheet / Gurdan et al. 2007 ("≈ 0.5 kg incl. battery") |
//! | motor to motor | 0.34 m → arm 0.17 m | AscTec spec; RotorS `hummingbird.xacro` `arm_length = 0.17` |
//! | inertia diag | (0.0051, 0.0051, 0.0088) kg m² | RotorS hummingbird (0.007, 0.007, 0.012) for 0.68 kg, scaled by 0.50/0.68 |
//! | thrust coeff k_f | 8.54858e-6 N/(rad/s)² | RotorS `motor_constant` |
//! | torque/thrust k_m | 0.016 m | RotorS `moment_constant` |
//! | motor lag | τ = 0.02 s (first order) | RotorS time constants 0.0125 s up / 0.025 s down, one value between them |
//! | max rotor speed | 838 rad/s | RotorS `max_rot_velocity` (thrust/weight ≈ 4.9) |
//! | linear drag | (0.15, 0.15, 0.10) N/(m/s) body x, y, z | rotor-drag order of magnitude for a 0.5 kg quad (≈ 0.3 s⁻¹ · m) |
//! | rotational drag | 2e-4 N m/(rad/s) | small; keeps free spin bounded |
//! | battery | 3S LiPo, 12.0 V at start, sagging 2 mV/s | AscTec 3S 2100 mAh; ≈ 1.2 V over a 10 min hover |
//! | battery land level | 10.5 V (3.5 V a cell) | PX4's `BAT_V_EMPTY` default region; the run's low-battery failsafe |
//!
//! Hover rotor speed: √(m g / (4 k_f)) = √(0.5 · 9.80665 / (4 · 8.54858e-6)) ≈ 378.68 rad/s.
//!
//! Rotors are ordered front, right, back, left (the marker order), at body positions
//! (±l, 0, 0), (0, ±l, 0); front and back spin one way (reaction torque +k_m·T about
//! body z), right and left the other (−k_m·T). Thrust acts along −z body. The battery
//! scales the rotor speed a given command reaches by V/V_ref, so the same command lifts
//! (V/V_ref)² as much: this is why a height controller needs an I-term.
//!
//! Payload: a point mass at an offset in the body; it adds mass and inertia (parallel
//! axis theorem); the centre-of-mass shift is neglected (documented approximation).
//!
//! Endurance: the battery model is linear (a LiPo's flat plateau) down to `min_v`, where it
//! stays (the model does not drain further). At the default 2 mV/s the battery reaches the
//! 3.5 V-a-cell land level after 750 s (12.5 min) and `min_v` (3.33 V a cell, empty
//! under load) after 1000 s, in line with the Hummingbird's "up to 20 min" with a
//! 2100 mAh 3S pack (23 Wh; momentum theory gives ≈ 20 W ideal rotor power for 4.9 N on
//! four 8" rotors, ≈ 50 W electrical at a figure of merit of 0.5 and 80 % motor
//! efficiency, so ≈ 20 min to empty). An hour's hover is beyond this airframe: the
//! runner's low-battery failsafe lands the vehicle instead (`crate::runner`).
//!
//! Ground contact ([`Vehicle::rest_on_floor`]): the floor is the plane the vehicle's
//! centre rests on when landed (the landing gear's height is folded into it). A vehicle
//! pushed through it stops there (inelastic, no sliding), level, and stays while its
//! thrust is below its weight; while resting, the accelerometer reads the floor's
//! support (`−g` along body z).

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const G_M_S2: f64 = 9.80665;

/// Rotor positions in the body frame for arm length `l` (front, right, back, left).
pub fn rotor_positions_body(arm_m: f64) -> [Vector3<f64>; 4] {
    [
        Vector3::new(arm_m, 0.0, 0.0),
        Vector3::new(0.0, arm_m, 0.0),
        Vector3::new(-arm_m, 0.0, 0.0),
        Vector3::new(0.0, -arm_m, 0.0),
    ]
}

/// Sign of each rotor's reaction torque about body z (front, right, back, left).
pub const ROTOR_SPIN: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Battery model: open-circuit voltage falling linearly over the flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryParams {
    /// Voltage at t = 0, volts.
    pub start_v: f64,
    /// Voltage at which the thrust coefficient holds (the black box's assumption), volts.
    pub reference_v: f64,
    /// Sag rate, volts per second.
    pub sag_v_per_s: f64,
    /// Lowest voltage the model goes down to, volts.
    pub min_v: f64,
}

impl Default for BatteryParams {
    fn default() -> Self {
        BatteryParams {
            start_v: 12.0,
            reference_v: 12.0,
            sag_v_per_s: 0.002,
            min_v: 10.0,
        }
    }
}

impl BatteryParams {
    /// Battery voltage at time `t_s`, volts.
    pub fn voltage_v(&self, t_s: f64) -> f64 {
        (self.start_v - self.sag_v_per_s * t_s).max(self.min_v)
    }
    /// Factor by which a rotor-speed command is scaled at `t_s` (V / V_ref).
    pub fn speed_factor(&self, t_s: f64) -> f64 {
        self.voltage_v(t_s) / self.reference_v
    }
}

/// Physical parameters of the vehicle (defaults: AscTec Hummingbird class, see the
/// module table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Mass without payload, kg.
    pub mass_kg: f64,
    /// Diagonal of the inertia tensor about the centre, body axes, kg m².
    pub inertia_kg_m2: [f64; 3],
    /// Distance from the centre to each rotor, metres.
    pub arm_m: f64,
    /// Rotor thrust = k_f · ω², N/(rad/s)².
    pub thrust_coeff: f64,
    /// Rotor reaction torque = k_m · thrust, metres.
    pub torque_coeff_m: f64,
    /// First-order motor time constant, seconds.
    pub motor_tau_s: f64,
    /// Highest rotor speed, rad/s.
    pub max_rotor_rad_s: f64,
    /// Linear drag along body x, y, z, N per m/s of air-relative velocity.
    pub drag_n_s_m: [f64; 3],
    /// Rotational drag, N m per rad/s.
    pub rot_drag_n_m_s: f64,
    /// Payload mass, kg (0 = none).
    pub payload_kg: f64,
    /// Payload position in the body frame, metres.
    pub payload_offset_m: [f64; 3],
    /// Battery.
    pub battery: BatteryParams,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            mass_kg: 0.50,
            inertia_kg_m2: [0.0051, 0.0051, 0.0088],
            arm_m: 0.17,
            thrust_coeff: 8.54858e-6,
            torque_coeff_m: 0.016,
            motor_tau_s: 0.02,
            max_rotor_rad_s: 838.0,
            drag_n_s_m: [0.15, 0.15, 0.10],
            rot_drag_n_m_s: 2e-4,
            payload_kg: 0.0,
            payload_offset_m: [0.0; 3],
            battery: BatteryParams::default(),
        }
    }
}

impl VehicleParams {
    /// Total mass including payload, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass_kg + self.payload_kg
    }
    /// Inertia tensor including the payload (parallel axis), kg m².
    pub fn inertia(&self) -> Matrix3<f64> {
        let i = self.inertia_kg_m2;
        let r = Vector3::from(self.payload_offset_m);
        Matrix3::from_diagonal(&Vector3::new(i[0], i[1], i[2]))
            + self.payload_kg * (Matrix3::identity() * r.norm_squared() - r * r.transpose())
    }
    /// Rotor speed at which four rotors together balance the weight, rad/s.
    pub fn hover_rotor_rad_s(&self) -> f64 {
        (self.total_mass_kg() * G_M_S2 / (4.0 * self.thrust_coeff)).sqrt()
    }
    /// Largest thrust of one rotor, newtons.
    pub fn max_rotor_thrust_n(&self) -> f64 {
        self.thrust_coeff * self.max_rotor_rad_s * self.max_rotor_rad_s
    }
    /// Checks the values are physical; names the first bad field.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((
                    name.to_string(),
                    format!("expected a positive number, got {v}"),
                ))
            }
        };
        pos("mass_kg", self.mass_kg)?;
        for (k, v) in self.inertia_kg_m2.iter().enumerate() {
            pos(&format!("inertia_kg_m2[{k}]"), *v)?;
        }
        pos("arm_m", self.arm_m)?;
        pos("thrust_coeff", self.thrust_coeff)?;
        pos("torque_coeff_m", self.torque_coeff_m)?;
        pos("motor_tau_s", self.motor_tau_s)?;
        pos("max_rotor_rad_s", self.max_rotor_rad_s)?;
        pos("battery.reference_v", self.battery.reference_v)?;
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((name.to_string(), format!("expected a number ≥ 0, got {v}")))
            }
        };
        for (k, v) in self.drag_n_s_m.iter().enumerate() {
            nonneg(&format!("drag_n_s_m[{k}]"), *v)?;
        }
        nonneg("rot_drag_n_m_s", self.rot_drag_n_m_s)?;
        nonneg("payload_kg", self.payload_kg)?;
        Ok(())
    }
}

/// The vehicle's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Position of the centre in the world frame, metres.
    pub position_m: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// `world_from_body` rotation.
    pub attitude: UnitQuaternion<f64>,
    /// Angular rate in the body frame, rad/s.
    pub rate_rad_s: Vector3<f64>,
    /// Rotor speeds (front, right, back, left), rad/s.
    pub rotor_rad_s: [f64; 4],
}

impl VehicleState {
    /// At rest at the origin, level, rotors at `rotor_rad_s`.
    pub fn at_rest(rotor_rad_s: f64) -> Self {
        VehicleState {
            position_m: Vector3::zeros(),
            velocity_m_s: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_rad_s: Vector3::zeros(),
            rotor_rad_s: [rotor_rad_s; 4],
        }
    }
}

/// What acts on the vehicle during one integration step (held constant over it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInputs {
    /// Rotor speed commands as the black box computes them (before battery scaling), rad/s.
    pub rotor_cmd_rad_s: [f64; 4],
    /// External force on the centre, world frame, newtons (pushes, gusts).
    pub external_force_world_n: Vector3<f64>,
    /// Air velocity, world frame, m/s (drag acts on the air-relative velocity).
    pub wind_world_m_s: Vector3<f64>,
    /// Battery factor V/V_ref applied to the rotor commands.
    pub speed_factor: f64,
}

impl StepInputs {
    /// Rotors commanded to `rotor_cmd_rad_s`, no disturbance, full battery.
    pub fn rotors(rotor_cmd_rad_s: [f64; 4]) -> Self {
        StepInputs {
            rotor_cmd_rad_s,
            external_force_world_n: Vector3::zeros(),
            wind_world_m_s: Vector3::zeros(),
            speed_factor: 1.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Deriv {
    dp: Vector3<f64>,
    dv: Vector3<f64>,
    dq: Quaternion<f64>,
    dw: Vector3<f64>,
    drotor: [f64; 4],
}

/// The simulated vehicle: parameters plus state, stepped by RK4.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Physical parameters.
    pub params: VehicleParams,
    /// True state.
    pub state: VehicleState,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    rotor_pos: [Vector3<f64>; 4],
    on_floor: bool,
}

impl Vehicle {
    /// A vehicle with the given parameters and initial state. Parameters are assumed
    /// valid ([`VehicleParams::validate`]); a singular inertia falls back to identity.
    pub fn new(params: VehicleParams, state: VehicleState) -> Self {
        let inertia = params.inertia();
        let inertia_inv = inertia.try_inverse().unwrap_or_else(Matrix3::identity);
        Vehicle {
            params,
            state,
            inertia,
            inertia_inv,
            rotor_pos: rotor_positions_body(params.arm_m),
            on_floor: false,
        }
    }

    /// Whether the vehicle rests on the floor (set by [`Vehicle::rest_on_floor`]).
    pub fn on_floor(&self) -> bool {
        self.on_floor
    }

    /// Ground contact with a flat floor at world `z = floor_z_m` (z down), applied after
    /// each integration step. When the step carried the centre to or through the floor,
    /// the vehicle stops on it: position on the floor, velocity and roll/pitch rates
    /// zero, attitude levelled (heading kept) — an inelastic touch-down on landing gear,
    /// without bouncing or sliding. Returns the world velocity it had just before (the
    /// impact velocity; a resting vehicle reports the ≈ g·dt its weight gained in the
    /// step), or `None` when the vehicle is above the floor (flying, or lifting off
    /// because its thrust exceeds its weight).
    pub fn rest_on_floor(&mut self, floor_z_m: f64) -> Option<Vector3<f64>> {
        if self.state.position_m.z < floor_z_m {
            self.on_floor = false;
            return None;
        }
        let impact = self.state.velocity_m_s;
        let s = &mut self.state;
        s.position_m.z = floor_z_m;
        s.velocity_m_s = Vector3::zeros();
        let fwd = s.attitude * Vector3::x();
        let yaw = fwd.y.atan2(fwd.x);
        s.attitude = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        s.rate_rad_s = Vector3::new(0.0, 0.0, s.rate_rad_s.z);
        self.on_floor = true;
        Some(impact)
    }

    /// Inertia tensor in use (with payload), kg m².
    pub fn inertia(&self) -> Matrix3<f64> {
        self.inertia
    }

    /// Rotor thrusts for given rotor speeds, newtons.
    pub fn rotor_thrusts_n(&self, rotor_rad_s: &[f64; 4]) -> [f64; 4] {
        rotor_rad_s.map(|w| self.params.thrust_coeff * w * w)
    }

    /// Non-gravitational force on the vehicle in the body frame (rotor thrust, drag,
    /// external), newtons.
    fn force_body(&self, s: &VehicleState, inp: &StepInputs) -> Vector3<f64> {
        let thrust: f64 = self.rotor_thrusts_n(&s.rotor_rad_s).iter().sum();
        let r_inv = s.attitude.inverse();
        let v_air_body = r_inv * (s.velocity_m_s - inp.wind_world_m_s);
        let d = self.params.drag_n_s_m;
        let drag = -Vector3::new(
            d[0] * v_air_body.x,
            d[1] * v_air_body.y,
            d[2] * v_air_body.z,
        );
        Vector3::new(0.0, 0.0, -thrust) + drag + r_inv * inp.external_force_world_n
    }

    /// Specific force (what an ideal accelerometer at the centre measures), body frame,
    /// m/s², for the current state and inputs.
    /// While the vehicle rests on the floor the floor carries what the thrust does not:
    /// the reading is `−g` along body z (level).
    pub fn specific_force_body(&self, inp: &StepInputs) -> Vector3<f64> {
        if self.on_floor {
            return self.state.attitude.inverse() * Vector3::new(0.0, 0.0, -G_M_S2);
        }
        self.force_body(&self.state, inp) / self.params.total_mass_kg()
    }

    fn deriv(&self, s: &VehicleState, inp: &StepInputs) -> Deriv {
        let m = self.params.total_mass_kg();
        let f_body = self.force_body(s, inp);
        let dv = Vector3::new(0.0, 0.0, G_M_S2) + s.attitude * f_body / m;
        let thrusts = self.rotor_thrusts_n(&s.rotor_rad_s);
        let mut torque = -self.params.rot_drag_n_m_s * s.rate_rad_s;
        for k in 0..4 {
            torque += self.rotor_pos[k].cross(&Vector3::new(0.0, 0.0, -thrusts[k]));
            torque.z += ROTOR_SPIN[k] * self.params.torque_coeff_m * thrusts[k];
        }
        let w = s.rate_rad_s;
        let dw = self.inertia_inv * (torque - w.cross(&(self.inertia * w)));
        let q = s.attitude.into_inner();
        let dq = q * Quaternion::from_parts(0.0, w) * 0.5;
        let drotor: [f64; 4] = std::array::from_fn(|k| {
            let cmd =
                (inp.rotor_cmd_rad_s[k] * inp.speed_factor).clamp(0.0, self.params.max_rotor_rad_s);
            (cmd - s.rotor_rad_s[k]) / self.params.motor_tau_s
        });
        Deriv {
            dp: s.velocity_m_s,
            dv,
            dq,
            dw,
            drotor,
        }
    }

    fn advance(s: &VehicleState, d: &Deriv, h: f64) -> VehicleState {
        let q = s.attitude.into_inner() + d.dq * h;
        let rotor: [f64; 4] = std::array::from_fn(|k| s.rotor_rad_s[k] + d.drotor[k] * h);
        VehicleState {
            position_m: s.position_m + d.dp * h,
            velocity_m_s: s.velocity_m_s + d.dv * h,
            attitude: UnitQuaternion::new_normalize(q),
            rate_rad_s: s.rate_rad_s + d.dw * h,
            rotor_rad_s: rotor,
        }
    }

    /// Advances the state by `dt_s` with classic RK4 (inputs held over the step).
    pub fn step(&mut self, dt_s: f64, inp: &StepInputs) {
        let s0 = self.state;
        let k1 = self.deriv(&s0, inp);
        let k2 = self.deriv(&Self::advance(&s0, &k1, 0.5 * dt_s), inp);
        let k3 = self.deriv(&Self::advance(&s0, &k2, 0.5 * dt_s), inp);
        let k4 = self.deriv(&Self::advance(&s0, &k3, dt_s), inp);
        let sum = Deriv {
            dp: (k1.dp + 2.0 * k2.dp + 2.0 * k3.dp + k4.dp) / 6.0,
            dv: (k1.dv + 2.0 * k2.dv + 2.0 * k3.dv + k4.dv) / 6.0,
            dq: (k1.dq + k2.dq * 2.0 + k3.dq * 2.0 + k4.dq) / 6.0,
            dw: (k1.dw + 2.0 * k2.dw + 2.0 * k3.dw + k4.dw) / 6.0,
            drotor: std::array::from_fn(|k| {
                (k1.drotor[k] + 2.0 * k2.drotor[k] + 2.0 * k3.drotor[k] + k4.drotor[k]) / 6.0
            }),
        };
        self.state = Self::advance(&s0, &sum, dt_s);
        for w in &mut self.state.rotor_rad_s {
            *w = w.clamp(0.0, self.params.max_rotor_rad_s);
        }
    }

    /// Total mechanical energy (kinetic + rotational + potential with z down), joules.
    pub fn energy_j(&self) -> f64 {
        let m = self.params.total_mass_kg();
        let s = &self.state;
        0.5 * m * s.velocity_m_s.norm_squared()
            + 0.5 * s.rate_rad_s.dot(&(self.inertia * s.rate_rad_s))
            - m * G_M_S2 * s.position_m.z
    }

    /// Angular momentum about the centre in the world frame, kg m²/s.
    pub fn angular_momentum_world(&self) -> Vector3<f64> {
        self.state.attitude * (self.inertia * self.state.rate_rad_s)
    }

    /// Whether every state component is finite.
    pub fn is_finite(&self) -> bool {
        let s = &self.state;
        s.position_m.iter().all(|x| x.is_finite())
            && s.velocity_m_s.iter().all(|x| x.is_finite())
            && s.rate_rad_s.iter().all(|x| x.is_finite())
            && s.attitude.coords.iter().all(|x| x.is_finite())
            && s.rotor_rad_s.iter().all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn hover_speed_balances_weight() {
        let p = VehicleParams::default();
        let w = p.hover_rotor_rad_s();
        // Golden: √(0.5 · 9.80665 / (4 · 8.54858e-6)) = √143396.6 = 378.677 rad/s.
        assert!((w - 378.677).abs() < 0.001, "{w}");
        let mut v = Vehicle::new(p, VehicleState::at_rest(w));
        let f = v.specific_force_body(&StepInputs::rotors([w; 4]));
        assert!((f.z + G_M_S2).abs() < 1e-12);
        for _ in 0..1000 {
            v.step(1e-3, &StepInputs::rotors([w; 4]));
        }
        // Thrust exactly balances weight: nothing moves (up to rounding, ~1e-12).
        assert!(v.state.position_m.norm() < 1e-9, "{:?}", v.state.position_m);
        assert!(v.state.rate_rad_s.norm() < 1e-12);
    }

    #[test]
    fn free_fall_with_drag_matches_analytic() {
        // Rotors off, level: vertical motion m v' = m g − c v → v(t) = (m g / c)(1 − e^{−c t/m}),
        // z(t) = (m g / c)(t − (m/c)(1 − e^{−c t/m})). RK4 at 1 ms has local error
        // O(h⁵ (c/m)⁴ g) ≈ 1e-15 · 0.01 · 10, so 1e-9 m over 1 s is a loose bound.
        let p = VehicleParams::default();
        let mut v = Vehicle::new(p, VehicleState::at_rest(0.0));
        for _ in 0..1000 {
            v.step(1e-3, &StepInputs::rotors([0.0; 4]));
        }
        let (m, c, g, t) = (p.total_mass_kg(), p.drag_n_s_m[2], G_M_S2, 1.0);
        let vt = m * g / c * (1.0 - (-c * t / m).exp());
        let zt = m * g / c * (t - m / c * (1.0 - (-c * t / m).exp()));
        assert!((v.state.velocity_m_s.z - vt).abs() < 1e-9);
        assert!((v.state.position_m.z - zt).abs() < 1e-9);
        // Without drag: exactly ½ g t².
        let mut p0 = p;
        p0.drag_n_s_m = [0.0; 3];
        let mut v0 = Vehicle::new(p0, VehicleState::at_rest(0.0));
        for _ in 0..1000 {
            v0.step(1e-3, &StepInputs::rotors([0.0; 4]));
        }
        assert!((v0.state.position_m.z - 0.5 * g).abs() < 1e-9);
        assert!((v0.state.velocity_m_s.z - g).abs() < 1e-9);
    }

    #[test]
    fn torque_free_tumble_conserves_energy_and_momentum() {
        // Drag and rotors off, asymmetric inertia, spin about a non-principal axis:
        // the intermediate-axis dynamics are non-trivial. RK4 at h = 1 ms with
        // |ω| ≈ 7 rad/s has local error ~ (|ω| h)⁵ ≈ 2e-11 relative per step; over 5000
        // steps the drift stays below 1e-7 relative (plus quaternion renormalisation,
        // which does not change ω). Bound: 1e-6 relative.
        let p = VehicleParams {
            drag_n_s_m: [0.0; 3],
            rot_drag_n_m_s: 0.0,
            inertia_kg_m2: [0.004, 0.0055, 0.0088],
            ..Default::default()
        };
        let mut s = VehicleState::at_rest(0.0);
        s.rate_rad_s = Vector3::new(3.0, 5.0, 4.0);
        s.velocity_m_s = Vector3::new(1.0, -2.0, -3.0);
        let mut v = Vehicle::new(p, s);
        let (e0, l0) = (v.energy_j(), v.angular_momentum_world());
        for _ in 0..5000 {
            v.step(1e-3, &StepInputs::rotors([0.0; 4]));
        }
        let (e1, l1) = (v.energy_j(), v.angular_momentum_world());
        assert!(((e1 - e0) / e0.abs().max(1.0)).abs() < 1e-6, "{e0} → {e1}");
        assert!((l1 - l0).norm() / l0.norm() < 1e-6, "{l0:?} → {l1:?}");
        // And it really tumbled (the body rates changed direction).
        assert!((v.state.rate_rad_s - s.rate_rad_s).norm() > 1.0);
    }

    #[test]
    fn motor_lag_is_first_order() {
        // From 300 to 400 rad/s: ω(t) = 400 − 100 e^{−t/τ}; at t = τ, 400 − 100/e.
        // RK4 on a linear ODE with x = h/τ = 0.05 errs by x⁵/120 ≈ 2.6e-9 relative a step,
        // 20 steps → ≈ 5e-8 · 100 rad/s = 5e-6 rad/s; tolerance 1e-4 rad/s.
        let p = VehicleParams::default();
        let mut v = Vehicle::new(p, VehicleState::at_rest(300.0));
        let n = (p.motor_tau_s / 1e-3).round() as usize;
        for _ in 0..n {
            v.step(1e-3, &StepInputs::rotors([400.0; 4]));
        }
        let expect = 400.0 - 100.0 / std::f64::consts::E;
        assert!((v.state.rotor_rad_s[0] - expect).abs() < 1e-4);
    }

    #[test]
    fn roll_torque_sign_right_side_down() {
        // Left rotor faster → positive roll torque (right side goes down, +x rotation).
        let p = VehicleParams::default();
        let w = p.hover_rotor_rad_s();
        let mut v = Vehicle::new(p, VehicleState::at_rest(w));
        let cmd = [w, w, w, w * 1.05];
        v.step(1e-3, &StepInputs::rotors(cmd));
        v.state.rotor_rad_s = cmd;
        v.step(1e-3, &StepInputs::rotors(cmd));
        assert!(v.state.rate_rad_s.x > 0.0);
        // Pitch only through the gyroscopic term ω × Iω (second order in the rates).
        assert!(v.state.rate_rad_s.y.abs() < 1e-3 * v.state.rate_rad_s.x);
    }

    #[test]
    fn floor_holds_a_vehicle_below_hover_thrust_and_releases_it_above() {
        // Given a vehicle resting on the floor at z = 1 m with rotors at 90 % of the
        // hover speed (81 % of the weight), when stepped 100 ms, then it stays on the
        // floor at rest and its accelerometer reads −g; when the rotors run 5 % above
        // hover (thrust 1.1025 × weight), then it lifts off (rises above the floor).
        let p = VehicleParams::default();
        let w = p.hover_rotor_rad_s();
        let mut s = VehicleState::at_rest(0.9 * w);
        s.position_m.z = 1.0;
        let mut v = Vehicle::new(p, s);
        let low = StepInputs::rotors([0.9 * w; 4]);
        for _ in 0..100 {
            v.step(1e-3, &low);
            assert!(v.rest_on_floor(1.0).is_some());
        }
        assert!(v.on_floor());
        assert_eq!(v.state.position_m.z, 1.0);
        assert_eq!(v.state.velocity_m_s, Vector3::zeros());
        let f = v.specific_force_body(&low);
        assert!(
            (f - Vector3::new(0.0, 0.0, -G_M_S2)).norm() < 1e-12,
            "{f:?}"
        );
        let high = StepInputs::rotors([1.05 * w; 4]);
        let lifted = (0..100).any(|_| {
            v.step(1e-3, &high);
            v.rest_on_floor(1.0).is_none()
        });
        assert!(lifted && !v.on_floor() && v.state.position_m.z < 1.0);
    }

    #[test]
    fn battery_sag_reduces_lift() {
        let b = BatteryParams::default();
        assert!((b.speed_factor(0.0) - 1.0).abs() < 1e-12);
        assert!(b.speed_factor(60.0) < 1.0);
        assert!((b.voltage_v(1e6) - b.min_v).abs() < 1e-12);
    }
}
