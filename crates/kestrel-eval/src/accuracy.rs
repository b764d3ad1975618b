//! The positioning-table runs of §IV-B: the vehicle on the simulated 600 × 1200 mm table
//! (`kestrel_sim`'s table mode), every frame rendered by the webcam model and tracked by
//! the real tracker on a rig from [`crate::calibration`]; the rectangle for Table II, the
//! 50 mm steps along x and y for Table III. The world (table) frame comes from the
//! tracker's own poses over the first rest (the paper's first-pose origin), never from the
//! truth.

use crate::EvalError;
use crate::stats::{
    AbsMean, Sample, StepStats, abs_mean, dwell_means, dwells, in_table, ref_from_table, step_stats,
};
use kestrel_sim::render::{Bloom, Glow, RenderConfig, VehicleModel};
use kestrel_sim::runner::{RenderTrackVision, ScriptedController, run_with_vision, streams};
use kestrel_sim::scenario::{Scenario, TablePath, table_pose_at, table_waypoints};
use kestrel_types::Rig;
use kestrel_types::rng::Rng;
use nalgebra::Isometry3;
use serde::Serialize;

/// Camera alignment of the two-camera rig (§II-B, Fig. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// Optical axes parallel.
    Parallel,
    /// Each camera turned 15° inward (the paper's choice).
    Converging,
}

impl Alignment {
    /// Inward turn of each camera, degrees.
    pub fn converge_deg(self) -> f64 {
        match self {
            Alignment::Parallel => 0.0,
            Alignment::Converging => kestrel_geometry::rigs::PAPER_CONVERGE_DEG,
        }
    }

    /// `parallel` / `converging`.
    pub fn name(self) -> &'static str {
        match self {
            Alignment::Parallel => "parallel",
            Alignment::Converging => "converging",
        }
    }

    /// The true rig: VGA, 60° HFOV, 1.4 m baseline, this alignment.
    pub fn rig(self) -> Rig {
        kestrel_geometry::rigs::two_camera_rig(
            kestrel_geometry::rigs::PAPER_BASELINE_M,
            self.converge_deg(),
            kestrel_geometry::rigs::PAPER_HFOV_DEG,
        )
    }
}

/// One row of Tables II/III: an alignment and the distance D of the table centre from
/// the baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Case {
    /// Camera alignment.
    pub alignment: Alignment,
    /// D, metres.
    pub distance_m: f64,
}

/// The paper's four cases, in its table order.
pub fn paper_cases() -> Vec<Case> {
    let mut v = Vec::new();
    for alignment in [Alignment::Parallel, Alignment::Converging] {
        for distance_m in [2.0, 4.0] {
            v.push(Case {
                alignment,
                distance_m,
            });
        }
    }
    v
}

/// Which error sources are on (all on: the webcam as it is).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Sources {
    /// Sensor read and shot noise.
    pub noise: bool,
    /// MJPEG compression.
    pub compression: bool,
    /// LED glow, blooming and the over-exposure that clips the LED cores.
    pub glow: bool,
    /// Lens defocus and motion blur over the exposure.
    pub blur: bool,
    /// The tracker works on the calibrated rig (off: on the true rig).
    pub calibration: bool,
    /// The vehicle's booms, motors and hub hide parts of the markers.
    pub occlusion: bool,
}

impl Sources {
    /// Everything on.
    pub const ALL: Sources = Sources {
        noise: true,
        compression: true,
        glow: true,
        blur: true,
        calibration: true,
        occlusion: true,
    };

    /// The error-budget rows: everything on, then each source off in turn, then all off.
    pub fn budget_rows() -> Vec<(&'static str, Sources)> {
        let a = Sources::ALL;
        vec![
            ("all sources on", a),
            ("no pixel noise", Sources { noise: false, ..a }),
            (
                "no compression",
                Sources {
                    compression: false,
                    ..a
                },
            ),
            ("no glow/saturation", Sources { glow: false, ..a }),
            ("no blur", Sources { blur: false, ..a }),
            (
                "no calibration error",
                Sources {
                    calibration: false,
                    ..a
                },
            ),
            (
                "no self-occlusion",
                Sources {
                    occlusion: false,
                    ..a
                },
            ),
            (
                "all sources off",
                Sources {
                    noise: false,
                    compression: false,
                    glow: false,
                    blur: false,
                    calibration: false,
                    occlusion: false,
                },
            ),
        ]
    }
}

/// How the table moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableSettings {
    /// Traverse speed, m/s.
    pub speed_m_s: f64,
    /// Rest at each corner and step, seconds.
    pub dwell_s: f64,
    /// Seed of every random stream (the paths add 0, 1, 2).
    pub seed: u64,
}

impl TableSettings {
    /// The default evaluation: 0.1 m/s (the shipped table scenario), 1 s rests
    /// (15 frames at 15 FPS per rest).
    pub fn full(seed: u64) -> Self {
        TableSettings {
            speed_m_s: 0.1,
            dwell_s: 1.0,
            seed,
        }
    }

    /// `--quick`: 0.3 m/s and 0.6 s rests (≈ 7 frames at rest per step after the
    /// margins): a third of the frames.
    pub fn quick(seed: u64) -> Self {
        TableSettings {
            speed_m_s: 0.3,
            dwell_s: 0.6,
            seed,
        }
    }
}

/// Samples closer than this to the start or end of a rest are not counted as at rest:
/// the 8 ms exposure plus a frame's worth of margin for the rounding of capture times.
pub const REST_MARGIN_S: f64 = 0.08;

/// Valid poses that define the world origin: the first second of tracking at 15 FPS
/// (the first rest, when the tracker sees the start).
pub const ORIGIN_POSES: usize = 15;

/// One tracked path.
#[derive(Debug, Clone, PartialEq)]
pub struct PathRun {
    /// Which path.
    pub path: TablePath,
    /// The programmed waypoints (t_s, x_m, y_m, yaw_rad).
    pub waypoints: Vec<(f64, f64, f64, f64)>,
    /// Every valid pose beside the programmed one.
    pub samples: Vec<Sample>,
    /// Frame sets captured.
    pub frames: usize,
    /// Frame sets with a valid pose.
    pub valid: usize,
}

impl PathRun {
    /// Valid poses, percent of the frame sets.
    pub fn valid_pct(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.valid as f64 / self.frames as f64 * 100.0
        }
    }
}

/// The table scenario for one case and path: the shipped `table` scenario with the
/// case's alignment and distance, the path, the table settings, the `webcam` preset's
/// defocus, and its own calibration noise off (the tracker gets the rig from
/// [`crate::calibration`] instead).
pub fn table_scenario(
    case: &Case,
    path: TablePath,
    settings: &TableSettings,
    sources: &Sources,
) -> Result<Scenario, EvalError> {
    let mut s = Scenario::builtin("table")?;
    s.name = format!("table-{}-{}m", case.alignment.name(), case.distance_m);
    s.seed = settings.seed.wrapping_add(match path {
        TablePath::Rectangle => 0,
        TablePath::StepsX => 1,
        TablePath::StepsY => 2,
        TablePath::Turn => 3,
    });
    s.rig.converge_deg = case.alignment.converge_deg();
    s.rig.exact_calibration();
    s.camera.blur_sigma_px = if sources.blur {
        RenderConfig::webcam().blur_sigma_px
    } else {
        0.0
    };
    if !sources.blur {
        s.camera.exposure_samples = 1;
    }
    s.camera.noise = sources.noise;
    s.camera.occlusion = sources.occlusion;
    let mut t = s.table.unwrap_or_default();
    t.distance_m = case.distance_m;
    t.path = path;
    t.speed_m_s = settings.speed_m_s;
    t.dwell_s = settings.dwell_s;
    s.table = Some(t);
    let end = table_waypoints(&t).last().map_or(1.0, |w| w.0);
    s.duration_s = end + 0.5;
    s.validate()?;
    Ok(s)
}

/// The render configurations of a scenario's cameras with the sources switched off that
/// the scenario's own keys do not cover (compression, glow/saturation, motion blur).
pub fn render_configs(s: &Scenario, sources: &Sources) -> Vec<RenderConfig> {
    let mut configs = RenderTrackVision::render_configs(s);
    for cfg in &mut configs {
        if !sources.blur {
            cfg.blur_sigma_px = 0.0;
            cfg.motion_blur_samples = 1;
        }
        if !sources.occlusion {
            cfg.vehicle = VehicleModel::None;
        }
        if let Some(w) = cfg.webcam.as_mut() {
            if !sources.compression {
                w.jpeg_quality = None;
            }
            if !sources.glow {
                w.glow = Glow::none();
                w.bloom = Bloom::none();
                w.exposure_gain = 1.0;
            }
        }
    }
    configs
}

/// Renders and tracks one path of one case; the tracker works on `calibrated` (or on the
/// true rig when the calibration source is off).
pub fn run_path(
    case: &Case,
    path: TablePath,
    settings: &TableSettings,
    sources: &Sources,
    calibrated: &Rig,
) -> Result<PathRun, EvalError> {
    let s = table_scenario(case, path, settings, sources)?;
    let true_rig = s.rig();
    let tracker_rig = if sources.calibration {
        calibrated.clone()
    } else {
        Rig {
            ref_from_world: None,
            ..true_rig.clone()
        }
    };
    let configs = render_configs(&s, sources);
    let mut vision = RenderTrackVision::with_configs(
        &true_rig,
        &tracker_rig,
        &s.body(),
        &configs,
        Rng::derive(s.seed, streams::RENDER),
    )?;
    let mut controller = ScriptedController::new(Vec::new());
    let rec = run_with_vision(&s, &mut controller, &mut vision, &mut |_| {})?;
    let table = s.table.unwrap_or_default();
    let waypoints = table_waypoints(&table);
    let poses: Vec<(f64, Isometry3<f64>)> = rec
        .poses
        .iter()
        .filter_map(|p| p.ref_from_body().map(|r| (p.t_ns as f64 * 1e-9, r)))
        .collect();
    // The world origin: the first ORIGIN_POSES valid poses, each beside the programmed
    // table pose at its capture time (the table's program is known; its start corner is
    // out of one camera's view for the parallel rig at D = 2 m).
    let first: Vec<(Isometry3<f64>, [f64; 3])> = poses
        .iter()
        .take(ORIGIN_POSES)
        .map(|(t, p)| {
            let (pos, yaw) = table_pose_at(&waypoints, *t);
            (*p, [pos.x, pos.y, yaw])
        })
        .collect();
    let origin = ref_from_table(&first).ok_or_else(|| EvalError::NoData {
        what: format!("{} {:?}", s.name, path),
        message: "no valid pose: the world origin is unknown".to_string(),
    })?;
    let samples = poses
        .iter()
        .map(|(t, p)| {
            let (pos, yaw) = table_pose_at(&waypoints, *t);
            Sample {
                t_s: *t,
                measured: in_table(&origin, p),
                programmed: [pos.x, pos.y, yaw],
            }
        })
        .collect();
    Ok(PathRun {
        path,
        waypoints,
        samples,
        frames: rec.poses.len(),
        valid: poses.len(),
    })
}

/// The figures of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// The sources that were on.
    pub sources: Sources,
    /// The rectangle (Table II).
    pub rectangle: PathRun,
    /// Steps along x (Table III).
    pub steps_x: PathRun,
    /// Steps along y (Table III).
    pub steps_y: PathRun,
    /// Table II figures.
    pub abs: Option<AbsMean>,
    /// Table III along x.
    pub step_x: Option<StepStats>,
    /// Table III along y.
    pub step_y: Option<StepStats>,
}

/// Table III figures of a step run along `axis`.
pub fn steps_of(run: &PathRun, axis: usize) -> Option<StepStats> {
    let rests = dwells(&run.waypoints, REST_MARGIN_S);
    step_stats(&dwell_means(&run.samples, &rests), &rests, axis)
}

/// Builds a [`CaseResult`] from its three runs.
pub fn case_result(
    case: Case,
    sources: Sources,
    rectangle: PathRun,
    steps_x: PathRun,
    steps_y: PathRun,
) -> CaseResult {
    CaseResult {
        abs: abs_mean(&rectangle.samples),
        step_x: steps_of(&steps_x, 0),
        step_y: steps_of(&steps_y, 1),
        case,
        sources,
        rectangle,
        steps_x,
        steps_y,
    }
}

/// One unit of work for [`run_jobs`].
#[derive(Debug, Clone)]
pub struct Job {
    /// The case.
    pub case: Case,
    /// The path.
    pub path: TablePath,
    /// Sources on.
    pub sources: Sources,
    /// The calibrated rig for the case's alignment.
    pub calibrated: Rig,
}

/// Runs jobs on `threads` worker threads (≥ 1), results in job order; `done` is called
/// (from the workers) with the index of each job as it finishes.
pub fn run_jobs(
    jobs: &[Job],
    settings: &TableSettings,
    threads: usize,
    done: &(dyn Fn(usize, &Job) + Sync),
) -> Vec<Result<PathRun, EvalError>> {
    crate::pool::run_parallel(jobs, threads, "job", &|i, job: &Job| {
        let r = run_path(&job.case, job.path, settings, &job.sources, &job.calibrated);
        done(i, job);
        r
    })
}

/// The three jobs of a case (rectangle, steps along x, steps along y).
pub fn case_jobs(case: Case, sources: Sources, calibrated: &Rig) -> Vec<Job> {
    [TablePath::Rectangle, TablePath::StepsX, TablePath::StepsY]
        .into_iter()
        .map(|path| Job {
            case,
            path,
            sources,
            calibrated: calibrated.clone(),
        })
        .collect()
}

/// Groups job results three at a time (as [`case_jobs`] made them) into case results.
pub fn collect_cases(
    jobs: &[Job],
    results: Vec<Result<PathRun, EvalError>>,
) -> Result<Vec<CaseResult>, EvalError> {
    let mut out = Vec::new();
    let mut it = jobs.chunks(3).zip({
        let mut v = Vec::new();
        let mut r = results.into_iter();
        while let (Some(a), Some(b), Some(c)) = (r.next(), r.next(), r.next()) {
            v.push((a, b, c));
        }
        v
    });
    for (chunk, (a, b, c)) in &mut it {
        out.push(case_result(chunk[0].case, chunk[0].sources, a?, b?, c?));
    }
    Ok(out)
}
