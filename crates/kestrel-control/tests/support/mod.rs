//! Test support: the flight controllers flown on `kestrel-sim`'s closed loop — its 6-DOF
//! vehicle (rotors, motor lag, drag, battery sag), MEMS IMU, low-level black box with the
//! drifting attitude-estimate bias, gusts, the paper's Table I delays and the MAVLink link —
//! with a vision hook that renders nothing: the true pose plus noise
//! ([`kestrel_sim::runner::NoisyTruthVision`]). One plant model for the whole workspace,
//! and a 30 s hover in well under a second. Vision and link outages are windows on the
//! vehicle's side of the link ([`Outages`]).
//!
//! Shared by the closed-loop tests and the `tune` example (which includes this file).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use kestrel_control::VehicleParams;
use kestrel_control::metrics::TrackSample;
use kestrel_sim::recording::{Recording, StateRecord};
use kestrel_sim::runner::{NoisyTruthVision, run_with_vision, streams};
use kestrel_sim::scenario::Scenario;
use kestrel_types::rng::Rng;
use kestrel_types::{
    AttitudeCommand, FlightController, LinkMessage, NavEstimate, OnboardInput, TimeNs,
};

/// Vision position noise 1σ, m: the tracker's error on the simulator's converging rig
/// (`docs/eval/report.md`, error budget: Δx 1.53 mm at 2 m, 1.96 mm at 4 m; the hover
/// starts 2.6 m from the rig).
pub const VISION_SIGMA_M: f64 = 0.002;
/// Vision rotation noise 1σ, rad (0.29°; the same budget: Δyaw 0.22° at 2 m).
pub const VISION_SIGMA_RAD: f64 = 0.005;

/// The shipped `hover` scenario (gusts 0.08 N, τ 2 s; attitude-estimate bias 0.7°,
/// τ 10 s; Table I delays; battery sag) for `duration_s` with `seed`, truth logged
/// every 10 ms.
pub fn hover(duration_s: f64, seed: u64) -> Scenario {
    let mut s = Scenario::builtin("hover").expect("the shipped hover scenario parses");
    s.duration_s = duration_s;
    s.seed = seed;
    s.recording.every_ticks = 10;
    s
}

/// The controllers' vehicle parameters for the scenario's vehicle (as `kestrel demo`).
pub fn vehicle(s: &Scenario) -> VehicleParams {
    VehicleParams::for_mass(s.vehicle.total_mass_kg())
}

/// Windows `[from_s, to_s)` of capture time in which the vehicle gets no vision (messages
/// still arrive, without a pose) or no link at all (messages captured then are lost).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outages {
    /// Vision dropouts.
    pub vision_s: Vec<[f64; 2]>,
    /// Link dropouts.
    pub link_s: Vec<[f64; 2]>,
}

fn within(windows: &[[f64; 2]], t_ns: TimeNs) -> bool {
    let t_s = t_ns as f64 * 1e-9;
    windows.iter().any(|w| t_s >= w[0] && t_s < w[1])
}

/// The vehicle's end of the link with [`Outages`] applied; logs the controller's estimate
/// every tick.
struct OnboardSide<'a> {
    inner: &'a mut dyn FlightController,
    outages: &'a Outages,
    estimates: Vec<(TimeNs, Option<NavEstimate>)>,
}

impl FlightController for OnboardSide<'_> {
    fn on_link(&mut self, now_ns: TimeNs, msg: &LinkMessage) {
        if within(&self.outages.link_s, msg.t_capture_ns) {
            return;
        }
        if within(&self.outages.vision_s, msg.t_capture_ns) {
            let blind = LinkMessage {
                world_from_body: None,
                ..msg.clone()
            };
            self.inner.on_link(now_ns, &blind);
        } else {
            self.inner.on_link(now_ns, msg);
        }
    }

    fn step(&mut self, input: &OnboardInput) -> AttitudeCommand {
        let cmd = self.inner.step(input);
        self.estimates.push((input.imu.t_ns, self.inner.estimate()));
        cmd
    }

    fn estimate(&self) -> Option<NavEstimate> {
        self.inner.estimate()
    }
}

/// One logged tick (every 10 ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Logged {
    /// Truth vs. setpoint.
    pub track: TrackSample,
    /// True velocity, world, m/s.
    pub velocity_m_s: [f64; 3],
    /// The controller's estimate after that tick's step, if it gives one.
    pub estimate: Option<NavEstimate>,
}

/// The simulator's true state at each recorded tick.
fn states(rec: &Recording) -> &[StateRecord] {
    &rec.state
}

/// Flies `controller` on scenario `s` with noisy-truth vision and `outages`; the run must
/// complete (no crash, no fly-away).
pub fn fly(s: &Scenario, controller: &mut dyn FlightController, outages: &Outages) -> Vec<Logged> {
    let mut vision = NoisyTruthVision {
        sigma_m: VISION_SIGMA_M,
        sigma_rad: VISION_SIGMA_RAD,
        rng: Rng::derive(s.seed, streams::RENDER),
    };
    let mut onboard = OnboardSide {
        inner: controller,
        outages,
        estimates: Vec::new(),
    };
    let rec = run_with_vision(s, &mut onboard, &mut vision, &mut |_| {}).expect("the run");
    let end = rec.meta.summary.end;
    assert!(
        matches!(end, kestrel_sim::recording::RunEnd::Completed),
        "{}: {end}",
        s.name
    );
    let estimates = onboard.estimates;
    states(&rec)
        .iter()
        .map(|st| {
            let t_s = st.t_ns as f64 * 1e-9;
            let sp = s.setpoint_at(t_s);
            let estimate = estimates
                .binary_search_by_key(&st.t_ns, |e| e.0)
                .ok()
                .and_then(|i| estimates[i].1);
            Logged {
                track: TrackSample {
                    t_s,
                    position_m: st.position_m,
                    setpoint_m: sp.position_m.into(),
                    yaw_rad: st.yaw_pitch_roll_rad[0],
                    yaw_setpoint_rad: sp.yaw_rad,
                },
                velocity_m_s: st.velocity_m_s,
                estimate,
            }
        })
        .collect()
}

/// The truth-vs-setpoint samples of a log.
pub fn track(log: &[Logged]) -> Vec<TrackSample> {
    log.iter().map(|l| l.track).collect()
}
