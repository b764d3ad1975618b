//! `kestrel fly`: `kestrel track` with the vehicle link, plus setpoints from a scenario's
//! schedule (`SET_POSITION_TARGET_LOCAL_NED` at 25 Hz in the world frame), arming and the
//! mode switch only with `--engage`, hold and then land on tracking loss, hold on
//! Ctrl-C. Wiring only: the state machine is `kestrel_mavlink::Offboard`.

use crate::cmd_track::{self, FlyPlan, Reference};
use kestrel_mavlink::OffboardConfig;

/// Arguments of `kestrel fly`.
#[derive(clap::Args, Debug)]
pub struct FlyArgs {
    /// Everything `kestrel track` takes; `--mavlink` is required, and poses are in the
    /// world frame.
    #[command(flatten)]
    pub track: cmd_track::Args,
    /// The setpoint schedule: a scenario name (`hover`, `trajectory`, … as for `kestrel
    /// sim`) or a scenario file; only its `[[setpoint]]` keys are used.
    #[arg(long)]
    pub scenario: String,
    /// Arm the vehicle and switch it to OFFBOARD (PX4) or GUIDED (ArduPilot). Without it
    /// Kestrel only streams setpoints; the pilot arms and switches.
    #[arg(long)]
    pub engage: bool,
    /// Tracking lost this long → hold the last tracked position, seconds.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub hold_after_s: f64,
    /// Tracking lost this long → land (MAV_CMD_NAV_LAND), seconds.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub land_after_s: f64,
    /// Setpoint rate, Hz (at least 20).
    #[arg(long, default_value_t = 25.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub setpoint_hz: f64,
    /// Seconds the link stays up after the frames end or Ctrl-C (holding, then landing
    /// if tracking stays lost).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true, value_parser = crate::numeric::non_negative)]
    pub linger_s: f64,
}

/// Runs `kestrel fly`.
pub fn run(mut args: FlyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.track.mavlink.is_some(),
        "kestrel fly needs --mavlink URL (the vehicle link)"
    );
    anyhow::ensure!(
        args.setpoint_hz >= 20.0,
        "--setpoint-hz {}: expected at least 20 (PX4 and ArduPilot want a steady stream)",
        args.setpoint_hz
    );
    anyhow::ensure!(
        args.land_after_s > args.hold_after_s,
        "--land-after-s {} must be longer than --hold-after-s {}",
        args.land_after_s,
        args.hold_after_s
    );
    let scenario = crate::cmd_sim::load_scenario(&args.scenario)?;
    anyhow::ensure!(
        !scenario.setpoints.is_empty(),
        "--scenario {}: has no [[setpoint]] keys to fly",
        args.scenario
    );
    args.track.frame_of_reference = Reference::World;
    let ns = |s: f64| (s * 1e9).round() as u64;
    let plan = FlyPlan {
        offboard: OffboardConfig {
            setpoint_period_ns: ns(1.0 / args.setpoint_hz),
            hold_after_lost_ns: ns(args.hold_after_s),
            land_after_lost_ns: ns(args.land_after_s),
            engage: args.engage,
            ..OffboardConfig::default()
        },
        schedule: Box::new(move |t| scenario.setpoint_at(t)),
        linger_s: args.linger_s,
    };
    cmd_track::run_with(args.track, Some(plan))
}
