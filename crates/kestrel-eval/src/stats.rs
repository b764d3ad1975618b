//! The statistics of Tables II and III on timed samples, as pure functions.
//!
//! A [`Sample`] is one valid tracked pose in the table frame beside the programmed table
//! pose at the same capture time. Table II is the mean absolute deviation per axis over
//! every sample of the rectangle ([`abs_mean`]); Table III the mean absolute deviation of
//! each measured 50 mm step from the programmed one ([`step_stats`]), a step measured
//! between the mean positions of two consecutive rests ([`dwells`], [`dwell_means`]).

use kestrel_types::yaw_pitch_roll;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// One tracked pose beside the programmed one, table frame (x, y metres; yaw radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Capture time, seconds.
    pub t_s: f64,
    /// Measured `[x_m, y_m, yaw_rad]`.
    pub measured: [f64; 3],
    /// Programmed `[x_m, y_m, yaw_rad]`.
    pub programmed: [f64; 3],
}

/// An angle wrapped into (−π, π].
pub fn wrap_rad(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a.rem_euclid(t);
    if w > std::f64::consts::PI { w - t } else { w }
}

/// Mean absolute deviations (Table II).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AbsMean {
    /// Mean |Δx|, mm.
    pub x_mm: f64,
    /// Mean |Δy|, mm.
    pub y_mm: f64,
    /// Mean |Δyaw|, degrees.
    pub yaw_deg: f64,
    /// Samples averaged.
    pub samples: usize,
}

/// Mean absolute deviation of the measured from the programmed pose per axis; `None`
/// without samples.
pub fn abs_mean(samples: &[Sample]) -> Option<AbsMean> {
    if samples.is_empty() {
        return None;
    }
    let n = samples.len() as f64;
    let mean = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(f).sum::<f64>() / n;
    Some(AbsMean {
        x_mm: mean(&|s| (s.measured[0] - s.programmed[0]).abs()) * 1e3,
        y_mm: mean(&|s| (s.measured[1] - s.programmed[1]).abs()) * 1e3,
        yaw_deg: mean(&|s| wrap_rad(s.measured[2] - s.programmed[2]).abs()).to_degrees(),
        samples: samples.len(),
    })
}

/// A rest of the table at a waypoint: samples captured in `[start_s, end_s]` are at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dwell {
    /// First capture time counted, seconds.
    pub start_s: f64,
    /// Last capture time counted, seconds.
    pub end_s: f64,
    /// The programmed `[x_m, y_m, yaw_rad]` there.
    pub programmed: [f64; 3],
}

/// The rests of a path from `kestrel_sim::scenario::table_waypoints` (pairs of arrival
/// and departure at one point), shrunk by `margin_s` at both ends so that no sample whose
/// exposure overlaps the motion is counted.
pub fn dwells(waypoints: &[(f64, f64, f64, f64)], margin_s: f64) -> Vec<Dwell> {
    waypoints
        .windows(2)
        .filter(|w| w[0].1 == w[1].1 && w[0].2 == w[1].2 && w[0].3 == w[1].3)
        .filter(|w| w[1].0 - w[0].0 > 2.0 * margin_s)
        .map(|w| Dwell {
            start_s: w[0].0 + margin_s,
            end_s: w[1].0 - margin_s,
            programmed: [w[0].1, w[0].2, w[0].3],
        })
        .collect()
}

/// The mean measured `[x_m, y_m, yaw_rad]` over each rest (`None`: no sample in it).
pub fn dwell_means(samples: &[Sample], dwells: &[Dwell]) -> Vec<Option<[f64; 3]>> {
    dwells
        .iter()
        .map(|d| {
            let inside: Vec<&Sample> = samples
                .iter()
                .filter(|s| s.t_s >= d.start_s && s.t_s <= d.end_s)
                .collect();
            if inside.is_empty() {
                return None;
            }
            let n = inside.len() as f64;
            let mut m = [0.0; 3];
            for s in &inside {
                for (k, v) in m.iter_mut().enumerate() {
                    *v += s.measured[k];
                }
            }
            Some(m.map(|v| v / n))
        })
        .collect()
}

/// Step deviations (Table III) along one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct StepStats {
    /// Mean |measured step − programmed step|, mm.
    pub mean_mm: f64,
    /// The same relative to the programmed step, percent.
    pub mean_pct: f64,
    /// Every measured step, mm (signed, along the axis).
    pub steps_mm: Vec<f64>,
}

/// Deviation of each measured step from the programmed one along `axis` (0 = x, 1 = y)
/// between consecutive rests that both have a mean; `None` when no step could be
/// measured.
pub fn step_stats(means: &[Option<[f64; 3]>], dwells: &[Dwell], axis: usize) -> Option<StepStats> {
    let mut devs_mm = Vec::new();
    let mut pcts = Vec::new();
    let mut steps_mm = Vec::new();
    for k in 1..means.len().min(dwells.len()) {
        let (Some(a), Some(b)) = (means[k - 1], means[k]) else {
            continue;
        };
        let programmed = dwells[k].programmed[axis] - dwells[k - 1].programmed[axis];
        if programmed.abs() < 1e-9 {
            continue;
        }
        let measured = b[axis] - a[axis];
        let dev = (measured - programmed).abs();
        devs_mm.push(dev * 1e3);
        pcts.push(dev / programmed.abs() * 100.0);
        steps_mm.push(measured * 1e3);
    }
    if devs_mm.is_empty() {
        return None;
    }
    let n = devs_mm.len() as f64;
    Some(StepStats {
        mean_mm: devs_mm.iter().sum::<f64>() / n,
        mean_pct: pcts.iter().sum::<f64>() / n,
        steps_mm,
    })
}

/// The table pose `[x, y, yaw]` as an isometry (world_from_body, z = 0).
pub fn table_iso(p: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p[2]),
    )
}

/// The table frame as the tracker knows it, from its own measurements (the paper's
/// eqs. 15–16: the first poses define the world origin): `ref_from_table`, the mean over
/// `first` of `ref_from_body · table_from_body⁻¹`, each tracked pose (reference frame)
/// beside the programmed table pose `[x, y, yaw]` at its capture time. `None` without
/// poses.
pub fn ref_from_table(first: &[(Isometry3<f64>, [f64; 3])]) -> Option<Isometry3<f64>> {
    let each: Vec<Isometry3<f64>> = first
        .iter()
        .map(|(p, prog)| p * table_iso(*prog).inverse())
        .collect();
    Some(kestrel_geometry::mean_pose(&each)?.mean)
}

/// `[x_m, y_m, yaw_rad]` of a body pose in the table frame.
pub fn in_table(ref_from_table: &Isometry3<f64>, ref_from_body: &Isometry3<f64>) -> [f64; 3] {
    let t = ref_from_table.inverse() * ref_from_body;
    let ypr = yaw_pitch_roll(t.rotation.to_rotation_matrix().matrix());
    [t.translation.vector.x, t.translation.vector.y, ypr[0]]
}

/// Mean, population standard deviation and maximum of a list; `None` when empty.
pub fn mean_std_max(v: &[f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let max = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    Some((mean, var.sqrt(), max))
}
