#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The statistics of Tables II and III on analytic cases: known paths with known offsets
//! give known Δ and δ.

use kestrel_eval::stats::*;
use kestrel_sim::scenario::{TablePath, TableSection, table_pose_at, table_waypoints};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Samples of a programmed path every 1/15 s with the measurement offset by `f(t, prog)`.
fn sampled(wps: &[(f64, f64, f64, f64)], f: &dyn Fn(usize, [f64; 3]) -> [f64; 3]) -> Vec<Sample> {
    let end = wps.last().unwrap().0;
    (0..)
        .map(|k| k as f64 / 15.0)
        .take_while(|t| *t <= end)
        .enumerate()
        .map(|(k, t)| {
            let (p, yaw) = table_pose_at(wps, t);
            let prog = [p.x, p.y, yaw];
            Sample {
                t_s: t,
                measured: f(k, prog),
                programmed: prog,
            }
        })
        .collect()
}

#[test]
fn constant_offsets_give_their_size_as_the_mean_absolute_deviation() {
    // Given the rectangle measured with a constant offset of +3 mm in x, −2 mm in y and
    // 0.5° in yaw, when Δ is computed, then it is exactly those sizes (floating point:
    // 1e-9 mm on sums of a few hundred terms of order 1e-3 m).
    let wps = table_waypoints(&TableSection::default());
    let s = sampled(&wps, &|_, p| {
        [p[0] + 0.003, p[1] - 0.002, p[2] + 0.5f64.to_radians()]
    });
    let a = abs_mean(&s).unwrap();
    assert!((a.x_mm - 3.0).abs() < 1e-9, "{a:?}");
    assert!((a.y_mm - 2.0).abs() < 1e-9, "{a:?}");
    assert!((a.yaw_deg - 0.5).abs() < 1e-9, "{a:?}");
    assert_eq!(a.samples, s.len());
}

#[test]
fn alternating_offsets_count_by_their_magnitude() {
    // ±4 mm alternating: the mean deviation is 0 but the mean absolute deviation 4 mm.
    let wps = table_waypoints(&TableSection::default());
    let s = sampled(&wps, &|k, p| {
        let e = if k % 2 == 0 { 0.004 } else { -0.004 };
        [p[0] + e, p[1] - e, p[2]]
    });
    let a = abs_mean(&s).unwrap();
    assert!((a.x_mm - 4.0).abs() < 1e-9 && (a.y_mm - 4.0).abs() < 1e-9);
    assert!(a.yaw_deg.abs() < 1e-12);
    assert!(abs_mean(&[]).is_none());
}

#[test]
fn yaw_deviation_is_taken_across_the_wrap() {
    let s = [Sample {
        t_s: 0.0,
        measured: [0.0, 0.0, 179f64.to_radians()],
        programmed: [0.0, 0.0, -179f64.to_radians()],
    }];
    assert!((abs_mean(&s).unwrap().yaw_deg - 2.0).abs() < 1e-9);
}

/// Timed waypoints (t_s, x_m, y_m, yaw_rad).
type Waypoints = Vec<(f64, f64, f64, f64)>;

fn steps_x() -> (Waypoints, Vec<Dwell>) {
    let t = TableSection {
        path: TablePath::StepsX,
        ..TableSection::default()
    };
    let wps = table_waypoints(&t);
    let rests = dwells(&wps, 0.08);
    (wps, rests)
}

#[test]
fn rests_are_the_waypoints_of_the_step_path() {
    // 600 mm in 50 mm steps: 13 rests at x = 0, 50, …, 600 mm, y at the table centre.
    let (_, rests) = steps_x();
    assert_eq!(rests.len(), 13);
    for (k, d) in rests.iter().enumerate() {
        assert!((d.programmed[0] - 0.05 * k as f64).abs() < 1e-12);
        assert!((d.programmed[1] - 0.6).abs() < 1e-12);
        assert!(d.end_s - d.start_s > 0.8);
    }
}

#[test]
fn a_scale_error_gives_its_share_of_every_step() {
    // Given measurements 2 % too long along x (a scale error), when δx is computed over
    // the rests, then every step is 51 mm: δ = 1 mm, 2 %.
    let (wps, rests) = steps_x();
    let s = sampled(&wps, &|_, p| [p[0] * 1.02, p[1], p[2]]);
    let st = step_stats(&dwell_means(&s, &rests), &rests, 0).unwrap();
    assert_eq!(st.steps_mm.len(), 12);
    assert!((st.mean_mm - 1.0).abs() < 1e-9, "{st:?}");
    assert!((st.mean_pct - 2.0).abs() < 1e-9, "{st:?}");
    // Along y nothing was stepped: no step to measure.
    assert!(step_stats(&dwell_means(&s, &rests), &rests, 1).is_none());
}

#[test]
fn a_constant_offset_does_not_change_the_steps_and_motion_is_not_counted() {
    // An offset cancels in the differences; noise while moving (outside the rests) is
    // never averaged into a rest.
    let (wps, rests) = steps_x();
    let s = sampled(&wps, &|_, p| {
        let moving = !rests.iter().any(|d| {
            let (q, _) = table_pose_at(&wps, d.start_s);
            (q.x - p[0]).abs() < 1e-12
        });
        [p[0] + 0.01 + if moving { 0.05 } else { 0.0 }, p[1], p[2]]
    });
    let st = step_stats(&dwell_means(&s, &rests), &rests, 0).unwrap();
    assert!(st.mean_mm.abs() < 1e-9, "{st:?}");
}

#[test]
fn a_rest_without_samples_drops_only_its_two_steps() {
    let (wps, rests) = steps_x();
    let s = sampled(&wps, &|_, p| p);
    let mut means = dwell_means(&s, &rests);
    means[5] = None;
    let st = step_stats(&means, &rests, 0).unwrap();
    assert_eq!(st.steps_mm.len(), 10);
}

#[test]
fn the_table_frame_comes_back_from_poses_that_follow_the_program() {
    // Given tracked poses that are exactly ref_from_table · table pose (any table frame),
    // the frame is recovered and every pose maps back to its programmed [x, y, yaw]
    // (1e-9: a mean of unit quaternions and a few compositions).
    let ref_from_table_true = Isometry3::from_parts(
        Translation3::new(-0.3, 0.4, 2.2),
        UnitQuaternion::from_scaled_axis(Vector3::new(1.2, -0.4, 0.9)),
    );
    let progs = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.05, 0.1]];
    let first: Vec<(Isometry3<f64>, [f64; 3])> = progs
        .iter()
        .map(|p| (ref_from_table_true * table_iso(*p), *p))
        .collect();
    let est = ref_from_table(&first).unwrap();
    assert!((est.translation.vector - ref_from_table_true.translation.vector).norm() < 1e-9);
    assert!(est.rotation.angle_to(&ref_from_table_true.rotation) < 1e-9);
    for (pose, p) in &first {
        let back = in_table(&est, pose);
        for k in 0..3 {
            assert!((back[k] - p[k]).abs() < 1e-9, "{back:?} vs {p:?}");
        }
    }
}

#[test]
fn mean_std_max_of_a_known_list() {
    let (m, s, x) = mean_std_max(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert!((m - 2.5).abs() < 1e-12 && (s - 1.25f64.sqrt()).abs() < 1e-12 && x == 4.0);
    assert!(mean_std_max(&[]).is_none());
}
