//! What keeps long runs sane, each on a short constructed case: the height integral
//! holds a battery sagging to empty, a lost pose makes the link-pose controller descend
//! instead of flying away, the floor stops the vehicle (a gentle touch-down lands it, a
//! hard one is a crash), leaving the flight volume ends the run, the low-battery
//! failsafe lands the vehicle, and the clutter fits the rig's own image size.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_sim::SimError;
use kestrel_sim::dynamics::G_M_S2;
use kestrel_sim::recording::{Recording, RunEnd};
use kestrel_sim::render::Distractor;
use kestrel_sim::runner::{
    LinkPdController, NoisyTruthVision, RenderTrackVision, ScriptedController, Vision,
    VisionOutput, run_with_vision,
};
use kestrel_sim::scenario::Scenario;
use kestrel_track::{InvalidPose, StationOutput};
use kestrel_types::rng::Rng;
use kestrel_types::{AttitudeCommand, TimeNs};
use nalgebra::Isometry3;

/// The shipped hover without gusts or attitude-estimate bias, with an ideal IMU: the
/// height loop's own behaviour, not the disturbances', is what these tests look at.
fn quiet_hover(seconds: f64) -> Scenario {
    let mut s = Scenario::builtin("hover").unwrap();
    s.duration_s = seconds;
    s.wind.gust_std_n = 0.0;
    s.lowlevel.bias_std_deg = 0.0;
    s.imu = kestrel_sim::imu::ImuConfig::ideal();
    s.recording.every_ticks = 10;
    s
}

fn truth_vision() -> NoisyTruthVision {
    NoisyTruthVision {
        sigma_m: 0.001,
        sigma_rad: 0.001,
        rng: Rng::new(9),
    }
}

fn fly_pd(s: &Scenario) -> Recording {
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    run_with_vision(s, &mut c, &mut truth_vision(), &mut |_| {}).unwrap()
}

fn fly_scripted(s: &Scenario, roll_rad: f64, pitch_rad: f64, thrust_n: f64) -> Recording {
    let mut c = ScriptedController::new(vec![(
        0,
        AttitudeCommand {
            t_ns: 0,
            roll_rad,
            pitch_rad,
            yaw_rate_rad_s: 0.0,
            thrust_n,
        },
    )]);
    run_with_vision(s, &mut c, &mut truth_vision(), &mut |_| {}).unwrap()
}

fn mean_z(rec: &Recording, from_s: f64, to_s: f64) -> f64 {
    let zs: Vec<f64> = rec
        .state
        .iter()
        .filter(|t| (from_s * 1e9..=to_s * 1e9).contains(&(t.t_ns as f64)))
        .map(|t| t.position_m[2])
        .collect();
    zs.iter().sum::<f64>() / zs.len() as f64
}

#[test]
fn height_integral_holds_a_battery_sagging_to_empty() {
    // Given the battery sagging from 12 V to its 10 V floor in 40 s (0.05 V/s) and no
    // low-battery landing, when the link-pose PD flies 70 s, then the height is back on
    // the setpoint after the sag: mean |z| over [60, 70] s < 2 cm.
    //
    // Oracle (the battery physics, not the controller): at 10 V a command buys
    // (10/12)² of its thrust, so holding height needs (12/10)² − 1 = 44 % more thrust,
    // g · 0.44 = 4.3 m/s² from the integral. The former limit (1.6 m/s²) left
    // (4.3 − 1.6)/kp = 2.7/2.5 ≈ 1.1 m of sink. Bound: the z loop s³ + 2.5 s² + 2.5 s +
    // 0.8 (kd, kp, ki) has its slowest pole at s ≈ −0.58 (τ ≈ 1.7 s); the ramp's lag
    // (rate of the deficit ≈ 0.14 m/s³ / ki ≈ 0.17 m) decays by e^{−20/1.7} ≈ 1e-5 in
    // the 20 s after the sag, leaving the 1 mm vision noise: 2 cm is a loose bound.
    let mut s = quiet_hover(70.0);
    s.vehicle.battery.sag_v_per_s = 0.05;
    s.failsafe.battery_land_v = 0.0;
    let needed = G_M_S2 * ((12.0_f64 / 10.0).powi(2) - 1.0);
    assert!(LinkPdController::new(0.5).i_limit_z_m_s2 > needed);
    let rec = fly_pd(&s);
    assert_eq!(rec.meta.summary.end, RunEnd::Completed);
    assert!((rec.state.last().unwrap().battery_v - 10.0).abs() < 1e-12);
    let z = mean_z(&rec, 60.0, 70.0);
    assert!(z.abs() < 0.02, "mean height error {z} m after the sag");
}

/// A vision pipeline that sees the vehicle (the true pose + 1 mm noise) until `lost_ns`
/// and nothing after it (out of view).
fn vision_lost_after(
    lost_ns: TimeNs,
) -> impl FnMut(TimeNs, u64, &[Isometry3<f64>]) -> Result<VisionOutput, SimError> {
    let mut v = truth_vision();
    move |t_ns, seq, poses| {
        if t_ns < lost_ns {
            v.capture(t_ns, seq, poses)
        } else {
            Ok(VisionOutput {
                frames_rendered: 0,
                station: StationOutput::from_pose(
                    seq,
                    t_ns,
                    Err(InvalidPose::TooFewMarkers { found: Vec::new() }),
                ),
                truth: Vec::new(),
            })
        }
    }
}

#[test]
fn lost_pose_makes_the_link_pd_descend_and_land_instead_of_flying_away() {
    // Given the link-pose PD hovering, when the pose is lost from 5 s on (link still
    // up), then after its 0.5 s timeout it descends level and lands on the floor 1 m
    // below: the run ends landed, gently, within [2, 8] s of the loss (1 m at between
    // 0.5 and 0.125 m/s on average — the loop holds ≈ 0.3 m/s), and the vehicle stays
    // within 0.3 m of the start horizontally (it had been extrapolating the last pose
    // without bound: a phantom position it chased away).
    let s = quiet_hover(30.0);
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let mut v = vision_lost_after(5_000_000_000);
    let rec = run_with_vision(&s, &mut c, &mut v, &mut |_| {}).unwrap();
    let RunEnd::Landed {
        t_s,
        touchdown_m_s,
        battery_land_s,
    } = rec.meta.summary.end
    else {
        panic!("expected a landing, got {:?}", rec.meta.summary.end);
    };
    assert!(c.in_failsafe());
    assert_eq!(battery_land_s, None);
    assert!((7.0..=13.0).contains(&t_s), "landed at {t_s} s");
    assert!(
        touchdown_m_s > 0.05 && touchdown_m_s < s.flight_volume.crash_speed_m_s,
        "touch-down {touchdown_m_s} m/s"
    );
    for t in &rec.state {
        let p = t.position_m;
        assert!(p[0].hypot(p[1]) < 0.3, "drifted to {p:?}");
        assert!(p[2] <= s.flight_volume.floor_m, "below the floor: {p:?}");
    }
    // The run ends LANDED_REST_S after the touch-down.
    assert!((rec.meta.summary.sim_seconds - t_s - kestrel_sim::runner::LANDED_REST_S).abs() < 2e-3);
}

#[test]
fn a_hard_hit_on_the_floor_is_a_crash_and_nothing_goes_below_it() {
    // Given zero thrust (a free fall from the start pose, 1 m above the floor), when the
    // vehicle hits the floor, then the run ends as a crash at the impact speed, and no
    // recorded position lies below the floor.
    // Oracle: without drag and motor lag, √(2 g h) = √(2 · 9.807 · 1) = 4.43 m/s after
    // √(2h/g) = 0.45 s; drag (c/m = 0.2 s⁻¹ vertical, ≈ 0.2 · 2.2 m/s · 0.45 s ≈ 0.2 m/s)
    // and the rotors' spin-down (≈ g τ/2 = 0.1 m/s) only take speed away: [3.9, 4.43].
    let s = quiet_hover(5.0);
    let rec = fly_scripted(&s, 0.0, 0.0, 0.0);
    let RunEnd::Crashed { t_s, impact_m_s } = rec.meta.summary.end else {
        panic!("expected a crash, got {:?}", rec.meta.summary.end);
    };
    assert!(
        (3.9..=4.43).contains(&impact_m_s),
        "impact {impact_m_s} m/s"
    );
    assert!((0.45..=0.55).contains(&t_s), "impact at {t_s} s");
    assert!(rec.meta.summary.sim_seconds < 0.6);
    assert!(rec.state.iter().all(|t| t.position_m[2] <= 1.0));
}

#[test]
fn a_gentle_touch_down_rests_on_the_floor_and_ends_as_landed() {
    // Given a thrust of 98 % of the weight (a slow sink), when the vehicle reaches the
    // floor 1 m below, then it touches down below the crash speed, rests there (on the
    // floor, at rest, its accelerometer reading the floor's support, −g), and the run
    // ends as landed 1 s later.
    // Oracle: a = 0.02 g = 0.196 m/s² with drag c/m = 0.2 s⁻¹: v(t) = 0.98 (1 − e^{−0.2 t}),
    // z(t) = 0.98 t − 4.9 (1 − e^{−0.2 t}); z = 1 m at t ≈ 3.6 s, v ≈ 0.50 m/s
    // (without drag √(2 · 0.196) = 0.63 m/s is the upper bound). Bound [0.4, 0.63].
    let s = quiet_hover(20.0);
    let weight = s.vehicle.mass_kg * G_M_S2;
    let rec = fly_scripted(&s, 0.0, 0.0, 0.98 * weight);
    let RunEnd::Landed {
        t_s, touchdown_m_s, ..
    } = rec.meta.summary.end
    else {
        panic!("expected a landing, got {:?}", rec.meta.summary.end);
    };
    assert!((0.4..=0.63).contains(&touchdown_m_s), "{touchdown_m_s} m/s");
    assert!((3.2..=4.2).contains(&t_s), "touched down at {t_s} s");
    let resting: Vec<_> = rec
        .state
        .iter()
        .zip(&rec.imu)
        .filter(|(t, _)| t.t_ns as f64 * 1e-9 > t_s + 0.01)
        .collect();
    assert!(resting.len() >= 90, "{} resting samples", resting.len());
    for (t, imu) in resting {
        assert_eq!(t.position_m[2], 1.0);
        assert_eq!(t.velocity_m_s, [0.0; 3]);
        // Ideal IMU, level: the specific force is exactly −g along body z.
        assert!((imu.accel_m_s2[2] + G_M_S2).abs() < 1e-9, "{imu:?}");
    }
}

#[test]
fn leaving_the_flight_volume_ends_the_run() {
    // Given a 10° forward pitch held open loop (a fly-away), when the vehicle passes
    // 3 m from the start horizontally, then the run ends there with the position on
    // the boundary (within the 1 ms tick's travel, < 1 cm at < 10 m/s).
    // Oracle: a ≈ g tan 10° = 1.73 m/s² reaches 3 m after √(2 · 3/1.73) ≈ 1.9 s (drag,
    // c/m = 0.3 s⁻¹, and the attitude loop's 0.07 s rise add a little): t in [1.8, 3].
    // The black box's accelerometer correction is off: during a steady acceleration it
    // would pull the estimate toward level and the vehicle would tilt further.
    let mut s = quiet_hover(20.0);
    s.lowlevel.accel_correction_tau_s = 0.0;
    let weight = s.vehicle.mass_kg * G_M_S2;
    let tilt = 10f64.to_radians();
    let rec = fly_scripted(&s, 0.0, -tilt, weight / tilt.cos());
    let RunEnd::LeftFlightVolume { t_s, position_m } = rec.meta.summary.end else {
        panic!("expected a fly-away end, got {:?}", rec.meta.summary.end);
    };
    let r = position_m[0].hypot(position_m[1]);
    assert!((3.0..3.01).contains(&r), "ended {r} m out");
    assert!(
        position_m[0] > 2.9,
        "pitched nose down flies forward (+x): {position_m:?}"
    );
    assert!((1.8..=3.0).contains(&t_s), "left at {t_s} s");
    assert!((rec.meta.summary.sim_seconds - t_s).abs() < 1e-9);
}

#[test]
fn low_battery_failsafe_lands_the_vehicle_and_ends_the_run() {
    // Given a land level of 11.9 V reached after 10 s (12 V sagging 0.01 V/s), when the
    // link-pose PD hovers, then from the first message sent after 10 s the ground station's
    // setpoint descends at 0.3 m/s from the hover setpoint, and the vehicle lands: the
    // run ends landed, gently, 1 m at ≈ 0.3 m/s after ≈ 3.3 s (bound [2, 8] s).
    let mut s = quiet_hover(60.0);
    s.vehicle.battery.sag_v_per_s = 0.01;
    s.failsafe.battery_land_v = 11.9;
    let rec = fly_pd(&s);
    let RunEnd::Landed {
        t_s,
        touchdown_m_s,
        battery_land_s: Some(t_land),
    } = rec.meta.summary.end
    else {
        panic!(
            "expected a low-battery landing, got {:?}",
            rec.meta.summary.end
        );
    };
    // Messages go every 1/15 s, jittered by the camera delay's [35, 75] ms range and the
    // processing's [0.5, 5] ms: the first one sent at or after 10 s is within
    // 66.7 + 40 + 4.5 = 111 ms of it.
    assert!((10.0..10.112).contains(&t_land), "failsafe at {t_land} s");
    assert!((2.0..=8.0).contains(&(t_s - t_land)), "landed {t_s} s");
    assert!(touchdown_m_s < s.flight_volume.crash_speed_m_s);
    for l in &rec.link {
        let t = l.t_sent_ns as f64 * 1e-9;
        let expect = if t < t_land {
            0.0
        } else {
            (0.3 * (t - t_land)).min(1.3)
        };
        assert!((l.setpoint_m[2] - expect).abs() < 1e-9, "{l:?}");
        assert_eq!([l.setpoint_m[0], l.setpoint_m[1]], [0.0, 0.0]);
    }
}

#[test]
fn setpoints_outside_the_flight_volume_are_refused() {
    let mut s = quiet_hover(10.0);
    s.setpoints[0].position_m = [3.5, 0.0, 0.0];
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("setpoint[0]") && e.contains("flight volume"),
        "{e}"
    );
    let mut s = quiet_hover(10.0);
    s.flight_volume.floor_m = 0.0;
    assert!(s.validate().unwrap_err().to_string().contains("floor_m"));
}

fn centre(d: &Distractor) -> Option<[f64; 2]> {
    match d {
        Distractor::Rectangle { center_px, .. }
        | Distractor::Disc { center_px, .. }
        | Distractor::Speck { center_px, .. } => Some(*center_px),
        _ => None,
    }
}

#[test]
fn clutter_covers_the_rigs_own_image_not_vga() {
    // Given a rig of 1280×720 cameras and 40 clutter items, when the runner sets up the
    // cameras, then the clutter is spread over the whole 1280×720 image: every centre
    // inside it, some beyond VGA's 640×480 (uniform centres: the chance that all 40 fall
    // inside the VGA corner is (640·480 / (1280·720))⁴⁰ = 3⁻⁴⁰), and the rig renders
    // and tracks with it.
    let mut s = Scenario::builtin("hover").unwrap();
    s.camera.clutter = 40;
    let mut rig = s.rig();
    for c in &mut rig.cameras {
        let k = &mut c.intrinsics;
        (k.width, k.height) = (1280, 720);
        (k.fx, k.fy) = (2.0 * k.fx, 2.0 * k.fy);
        (k.cx, k.cy) = (639.5, 359.5);
    }
    s.rig_override = Some(rig.clone());
    let configs = RenderTrackVision::render_configs(&s);
    assert_eq!(configs.len(), 2);
    for cfg in &configs {
        let centres: Vec<[f64; 2]> = cfg.distractors.iter().filter_map(centre).collect();
        assert!(centres.len() >= 30, "{} items placed", centres.len());
        assert!(
            centres
                .iter()
                .all(|c| (0.0..1280.0).contains(&c[0]) && (0.0..720.0).contains(&c[1]))
        );
        assert!(centres.iter().any(|c| c[0] >= 640.0 || c[1] >= 480.0));
    }
    let mut v = kestrel_sim::runner::default_vision(&s).unwrap();
    let out = v.capture(0, 0, &[s.true_ref_from_world()]).unwrap();
    assert_eq!(out.frames_rendered, 2);
}
