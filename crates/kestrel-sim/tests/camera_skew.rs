//! Unsynchronised cameras: frames of one set captured at different times, tracked with
//! and without fitting each camera's views at its own capture time.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_sim::runner::{LinkPdController, RenderTrackVision, run_with_vision};
use kestrel_sim::scenario::Scenario;
use kestrel_track::{StationConfig, TrackerConfig};
use kestrel_types::rng::Rng;

/// The positioning table's rectangle at 0.6 m/s, no calibration error, camera 1
/// capturing `skew_ms` after camera 0: (median, 90th percentile) position error of the
/// frames posed while the table moves straight at full speed (a corner's change of
/// velocity is not what this measures: each leg's first 4 frames are skipped), mm, and
/// the number of such frames.
fn table_errors(skew_ms: f64, compensate: bool) -> (f64, f64, usize) {
    let mut s = Scenario::builtin("table").unwrap();
    s.duration_s = 6.0;
    s.rig.exact_calibration();
    s.camera.capture_skew_ms = Some(skew_ms);
    let table = s.table.as_mut().unwrap();
    table.speed_m_s = 0.6;
    table.dwell_s = 0.0;
    let tracked = s.tracker_config().unwrap();
    let mut vision = RenderTrackVision::with_configs(
        &s.rig(),
        &tracked.rig,
        &tracked.body,
        &RenderTrackVision::render_configs(&s),
        Rng::new(21),
    )
    .unwrap();
    let config = StationConfig {
        tracker: TrackerConfig {
            compensate_skew: compensate,
            ..TrackerConfig::default()
        },
        ..StationConfig::default()
    };
    vision
        .set_station_config(&tracked.rig, &tracked.body, config)
        .unwrap();
    let mut c = LinkPdController::new(s.vehicle.mass_kg);
    let rec = run_with_vision(&s, &mut c, &mut vision, &mut |_| {}).unwrap();
    // Frames moving straight: the true velocity of this frame and the 4 before it the
    // same (within 1 mm/s).
    let vel = |i: usize| {
        let (a, b) = (&rec.truth[i - 1], &rec.truth[i]);
        let dt = (b.t_ns - a.t_ns) as f64 * 1e-9;
        [0, 1, 2].map(|k| (b.position_m[k] - a.position_m[k]) / dt)
    };
    let mut err: Vec<f64> = Vec::new();
    for i in 5..rec.truth.len().min(rec.poses.len()) {
        let v = vel(i);
        // Camera 1 captures up to 30 ms after frame i: the leg must go on to frame i + 1.
        if i + 1 >= rec.truth.len() {
            break;
        }
        let straight = (i - 4..=i + 1).all(|j| {
            let w = vel(j);
            (0..3).all(|k| (w[k] - v[k]).abs() < 1e-3)
        });
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let (pose, truth) = (&rec.poses[i], &rec.truth[i]);
        assert_eq!(pose.frame, truth.frame);
        if let (true, true, Some(p)) = (straight, speed > 0.5, pose.position_m) {
            let d = [0, 1, 2].map(|k| p[k] - truth.position_m[k]);
            err.push(1e3 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
        }
    }
    err.sort_by(f64::total_cmp);
    let q = |f: f64| err[((err.len() - 1) as f64 * f).round() as usize];
    (q(0.5), q(0.9), err.len())
}

/// Given the table moving at 0.6 m/s and camera 1 capturing 30 ms after camera 0 (two
/// free-running webcams at 15 FPS can be up to 33 ms apart in one set), when the set is
/// tracked at camera 0's time: without the skew compensation camera 1 sees the vehicle
/// 18 mm farther along, which triangulation turns into an error of that order; with it
/// each camera's views are fitted where the vehicle was at its capture (the velocity of
/// the last 4 poses), and the error is within 1.5× (+0.3 mm) of the same run with
/// synchronised cameras. What remains is the velocity's own error times 30 ms: the
/// least-squares slope of 4 poses Δt apart, each σ off, errs by 0.45 σ/Δt, which over
/// 30 ms of a 67-ms interval is 0.2 σ in camera 1's view (≈ 2 % more in quadrature);
/// the bound leaves room for its lag of 1.5 intervals after a change of speed.
#[test]
fn a_skewed_camera_is_fitted_at_its_own_capture_time() {
    let (sync, sync90, n_sync) = table_errors(0.0, true);
    let (with, with90, n_with) = table_errors(30.0, true);
    let (without, without90, n_without) = table_errors(30.0, false);
    eprintln!(
        "table at 0.6 m/s, position error median / p90 (frames): synchronised {sync:.2} / \
         {sync90:.2} mm ({n_sync}); camera 1 30 ms late, compensated {with:.2} / {with90:.2} \
         mm ({n_with}), not compensated {without:.2} / {without90:.2} mm ({n_without})"
    );
    assert!(n_sync >= 20 && n_with >= 20 && n_without >= 10);
    assert!(without > 5.0, "not compensated: {without:.2} mm");
    assert!(
        with <= 1.5 * sync + 0.3,
        "compensated {with:.2} mm, synchronised {sync:.2} mm"
    );
}
