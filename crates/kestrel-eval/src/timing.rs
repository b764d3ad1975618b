//! Table I on the running pipeline: frame folders rendered by the webcam model, read back
//! by `kestrel_io::FolderSource` (PNG decode: the "load image" row) and run through
//! `kestrel_pipeline::run` with the ground station; per-set stage times come from the
//! injected [`StageClock`] (the binary passes a wall clock; nothing here reads one).
//!
//! Three segments of frame sets: all four LEDs lit (recognised in their predicted ROIs),
//! one LED dark (three LEDs), every LED dark (no LED: the full-frame search). The first
//! [`SETTLE_SETS`] sets of each segment are left out (re-acquisition), and so are sets of
//! the lit segments whose prediction failed and that were searched again in full. The delays the
//! simulator draws (camera, link) and the end-to-end latency from a change of the vehicle
//! to the command reaching it are drawn from the simulator's delay models with the
//! measured processing time.

use crate::EvalError;
use crate::stats::mean_std_max;
use kestrel_pipeline::{SetContext, Sink};
use kestrel_sim::link::DelayModel;
use kestrel_sim::render::{MarkerRenderer, RenderConfig};
use kestrel_sim::scenario::{TableSection, table_pose_at, table_waypoints};
use kestrel_track::{GroundStation, StageClock, StationConfig, StationOutput};
use kestrel_types::rng::Rng;
use kestrel_types::{Body, Frame, FrameSet, Rig};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::path::Path;

/// Sets left out at the start of each segment (the tracker re-acquires).
pub const SETTLE_SETS: usize = 3;

/// Frame rate of the timing run (the paper's 15 FPS).
pub const FPS: f64 = 15.0;

/// Lit frame sets (after the settling ones) held in memory for the *warm* ROI row: the
/// same recognition with no image decoded between one set's detection and the next
/// (about 110 MB of images).
pub const WARM_SETS: usize = 60;

/// Passes of one fresh tracker over the [`WARM_SETS`]; the first (caches and branch
/// history cold, the tracker re-acquiring) is left out.
pub const WARM_PASSES: usize = 4;

/// Table I row: recognition with all four LEDs in their predicted ROIs.
pub const ROW_ROI: &str = "LED recognition, all 4 LEDs in ROIs (per image)";
/// Table I row: the same on frames held in memory (see [`WARM_SETS`]).
pub const ROW_ROI_WARM: &str =
    "LED recognition, all 4 LEDs in ROIs, frames held in memory (per image)";
/// Table I row: recognition with no LED lit (the full-frame search).
pub const ROW_FULL_FRAME: &str = "LED recognition, no LED: full-frame search (per image)";

/// The PNG of camera `camera`'s frame `k` in the frame folder `dir`.
fn frame_path(dir: &Path, camera: &str, k: usize) -> std::path::PathBuf {
    dir.join(camera).join(format!("{k:06}.png"))
}

/// One row of Table I.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageStat {
    /// Our row name.
    pub name: String,
    /// The row of [`crate::paper::TABLE1`] it compares with.
    pub paper_row: &'static str,
    /// Samples.
    pub count: usize,
    /// Mean, ms.
    pub mean_ms: f64,
    /// Standard deviation, ms.
    pub std_ms: f64,
    /// Maximum, ms.
    pub max_ms: f64,
}

/// Mean and maximum, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanMax {
    /// Mean, ms.
    pub mean: f64,
    /// Maximum, ms.
    pub max: f64,
}

/// Table I and the latency figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingReport {
    /// Frame sets processed.
    pub sets: usize,
    /// The stage rows.
    pub stages: Vec<StageStat>,
    /// Per segment (4, 3, no lit LEDs): sets whose prediction gave no pose and that were
    /// searched again in full (after the settling sets).
    pub full_search_retries: [usize; 3],
    /// Processing latency per set (hand-over by the source → pose out), ms.
    pub latency_ms: MeanMax,
    /// Share of one core the ground station needs at 15 FPS and at 30 FPS, percent:
    /// the mean per-set processing (load and decode of both images, recognition,
    /// reconstruction, pose) times the frame rate, from the stage clock.
    pub cpu_pct: [f64; 2],
    /// The same share measured by the operating system: the CPU time (user + system) the
    /// tracking run's thread used, per set, times the frame rate; `None` when the caller
    /// did not measure it (the library reads no OS counters: the binary does).
    pub cpu_os_pct: Option<[f64; 2]>,
    /// End to end: a change of the vehicle → the command reaching it (frame wait, the
    /// later cameras' capture after the first's — free-running cameras, the simulator's
    /// default skew —, camera delay, processing, link), ms, from 100 000 draws of the
    /// simulator's delay models.
    pub end_to_end_ms: MeanMax,
}

fn stat(name: &str, paper_row: &'static str, ns: &[u64]) -> StageStat {
    let ms: Vec<f64> = ns.iter().map(|v| *v as f64 * 1e-6).collect();
    let (mean_ms, std_ms, max_ms) = mean_std_max(&ms).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    StageStat {
        name: name.to_string(),
        paper_row,
        count: ms.len(),
        mean_ms,
        std_ms,
        max_ms,
    }
}

fn stat_ms(name: &str, paper_row: &'static str, ms: &[f64]) -> StageStat {
    let (mean_ms, std_ms, max_ms) = mean_std_max(ms).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    StageStat {
        name: name.to_string(),
        paper_row,
        count: ms.len(),
        mean_ms,
        std_ms,
        max_ms,
    }
}

/// Which LEDs are lit in set `index` of `total` (three equal segments).
pub fn lit_markers(index: usize, total: usize) -> usize {
    let third = total.div_ceil(3).max(1);
    match index / third {
        0 => 4,
        1 => 3,
        _ => 0,
    }
}

/// Renders `sets` frame sets of the converging paper rig watching the vehicle on the
/// table's rectangle (D = 2 m, 0.1 m/s, webcam model) into the frame folder `dir`
/// (`<camera>/<index:06>.png`), the LEDs lit as [`lit_markers`] says. Returns the rig and
/// the body to track with.
pub fn write_frames(dir: &Path, sets: usize, seed: u64) -> Result<(Rig, Body), EvalError> {
    let rig = crate::accuracy::Alignment::Converging.rig();
    let body = kestrel_sim::default_body();
    let table = TableSection::default();
    let wps = table_waypoints(&table);
    let ref_from_world = kestrel_sim::ref_from_world_in_front(
        kestrel_geometry::rigs::PAPER_BASELINE_M,
        kestrel_geometry::rigs::PAPER_CONVERGE_DEG,
        table.distance_m - 0.5 * table.travel_x_m,
        table.below_m,
        -0.5 * table.travel_y_m,
        0.0,
    );
    let cfg = RenderConfig {
        blur_sigma_px: RenderConfig::webcam().blur_sigma_px,
        motion_blur_samples: 1,
        ..RenderConfig::webcam()
    };
    let mut dark_one = body.clone();
    dark_one.markers[3].rgb = [0, 0, 0];
    let mut dark_all = body.clone();
    for m in &mut dark_all.markers {
        m.rgb = [0, 0, 0];
    }
    let mut rng = Rng::derive(seed, 0x7131);
    let write_err = |p: &Path, e: &dyn std::fmt::Display| EvalError::Write {
        path: p.display().to_string(),
        message: e.to_string(),
    };
    for cam in &rig.cameras {
        let d = dir.join(&cam.name);
        std::fs::create_dir_all(&d).map_err(|e| write_err(&d, &e))?;
    }
    let period = table_waypoints(&table).last().map_or(1.0, |w| w.0);
    // Every frame's noise seed, drawn set by set and camera by camera (the order of one
    // render after the other), so that the cameras can render and write side by side.
    let seeds: Vec<u64> = (0..sets * rig.cameras.len())
        .map(|_| rng.next_u64())
        .collect();
    let n_cams = rig.cameras.len();
    // One camera's sets: its renderers for the three bodies, one frame buffer reused.
    let camera_job = |c: usize| -> Result<(), EvalError> {
        let cam = &rig.cameras[c];
        let c_cfg = RenderConfig {
            camera_index: c,
            ..cfg.clone()
        };
        let mut renderers = Vec::with_capacity(3);
        for b in [&body, &dark_one, &dark_all] {
            renderers.push(
                MarkerRenderer::new(cam, b, c_cfg.clone())
                    .map_err(|e| EvalError::Sim(kestrel_sim::SimError::Vision(e.to_string())))?,
            );
        }
        let mut frame = Frame {
            camera: c,
            seq: 0,
            t_ns: 0,
            width: cam.intrinsics.width,
            height: cam.intrinsics.height,
            format: cfg.format,
            data: vec![
                0;
                cfg.format.row_bytes(cam.intrinsics.width) * cam.intrinsics.height as usize
            ],
        };
        for k in 0..sets {
            let t_s = (k as f64 / FPS) % period;
            let (p, yaw) = table_pose_at(&wps, t_s);
            let pose = ref_from_world
                * Isometry3::from_parts(
                    Translation3::from(p),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                );
            let set = match lit_markers(k, sets) {
                4 => 0,
                3 => 1,
                _ => 2,
            };
            let t_ns = (k as f64 / FPS * 1e9).round() as u64;
            frame.seq = k as u64;
            frame.t_ns = t_ns;
            renderers[set]
                .render_into_seeded(&[pose], seeds[k * n_cams + c], t_ns, k as u64, &mut frame)
                .map_err(|e| EvalError::Sim(kestrel_sim::SimError::Vision(e.to_string())))?;
            let path = frame_path(dir, &cam.name, k);
            kestrel_io::frames::write_png(&path, &frame).map_err(|e| write_err(&path, &e))?;
        }
        Ok(())
    };
    // Camera 0 on this thread, each other on its own (the first error in camera order).
    kestrel_sim::runner::side_by_side((0..n_cams).collect(), camera_job)
        .into_iter()
        .collect::<Result<Vec<()>, _>>()?;

    Ok((rig, body))
}

/// Per-set facts the timing needs, collected from the loop.
#[derive(Default)]
struct Collect {
    rows: Vec<(u64, Option<kestrel_track::StageTimes>, bool)>,
}

impl Sink for Collect {
    fn on_set(
        &mut self,
        set: &FrameSet,
        out: &StationOutput,
        _ctx: &SetContext<'_>,
    ) -> Result<(), kestrel_pipeline::PipelineError> {
        self.rows
            .push((set.index, out.stage_times, out.full_search_retry));
        Ok(())
    }
    fn finish(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        Ok(())
    }
}

/// The ROI recognition of the lit segment once more, on [`WARM_SETS`] of its sets read
/// into memory first: [`WARM_PASSES`] passes of a fresh tracker (the station's settings)
/// over them, each set's detection (both cameras) timed by `clock`, the first pass left
/// out. In the pipeline the PNG decoder runs just before each detection (which makes it
/// 1.2–1.5× slower, presumably by evicting the detector's code and data from the core's
/// caches); this row is the detection without that (the `roi_loop` example of this
/// crate measures the same in more ways). Sets
/// whose prediction gave no pose are left out, as in the pipeline rows. Empty when the
/// clock does not measure.
fn warm_roi_ns(
    dir: &Path,
    rig: &Rig,
    body: &Body,
    total: usize,
    clock: &mut dyn StageClock,
) -> Result<Vec<u64>, EvalError> {
    let lit_end = (0..total)
        .find(|&k| lit_markers(k, total) != 4)
        .unwrap_or(total);
    let sets: Vec<Vec<Frame>> = (SETTLE_SETS..lit_end.min(SETTLE_SETS + WARM_SETS))
        .map(|k| {
            rig.cameras
                .iter()
                .map(|c| {
                    let path = frame_path(dir, &c.name, k);
                    kestrel_io::load_png(&path).map_err(|e| EvalError::Pipeline(e.to_string()))
                })
                .collect::<Result<Vec<Frame>, EvalError>>()
        })
        .collect::<Result<_, _>>()?;
    let config = StationConfig::default().tracker;
    let mut out = Vec::new();
    for pass in 0..WARM_PASSES {
        let mut tracker = kestrel_track::Tracker::new(rig, body, config.clone())
            .map_err(|e| EvalError::Pipeline(e.to_string()))?;
        for (i, set) in sets.iter().enumerate() {
            let t_ns = ((SETTLE_SETS + i) as f64 / FPS * 1e9).round() as u64;
            let views: Vec<Option<kestrel_types::ImageView<'_>>> =
                set.iter().map(|f| Some(f.view())).collect();
            let t0 = clock.now_ns();
            let detections = tracker
                .detect(t_ns, &views)
                .map_err(|e| EvalError::Pipeline(e.to_string()))?;
            let t1 = clock.now_ns();
            let mut tri = tracker.triangulate(&detections);
            let posed = tracker.solve_pose(t_ns, &mut tri).is_ok();
            // The first sets of a pass re-acquire (full-frame search); a set whose
            // predicted search gave no pose would be searched again in full: neither
            // is the ROI path.
            if let (Some(a), Some(b), true, true, true) =
                (t0, t1, pass > 0, i >= SETTLE_SETS, posed)
            {
                out.push(b.saturating_sub(a));
            }
        }
    }
    Ok(out)
}

/// Runs the frame folder `dir` (from [`write_frames`]) through the pipeline with `clock`
/// and computes Table I.
pub fn run_timing(
    dir: &Path,
    rig: &Rig,
    body: &Body,
    clock: &mut dyn StageClock,
    seed: u64,
) -> Result<TimingReport, EvalError> {
    let perr = |e: &dyn std::fmt::Display| EvalError::Pipeline(e.to_string());
    let folder = kestrel_io::FrameFolder::open(dir, rig, FPS).map_err(|e| perr(&e))?;
    let mut source = kestrel_io::FolderSource::new(folder, rig);
    let mut station =
        GroundStation::new(rig, body, StationConfig::default()).map_err(|e| perr(&e))?;
    let mut collect = Collect::default();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let summary = {
        let mut sinks: [&mut dyn Sink; 1] = [&mut collect];
        kestrel_pipeline::run(
            &mut source,
            &mut station,
            &mut sinks,
            clock,
            &stop,
            &mut |_| {},
        )
        .map_err(|e| perr(&e))?
    };
    let total = collect.rows.len();
    let mut detect: [Vec<u64>; 3] = Default::default();
    let (mut tri, mut pose) = (Vec::new(), Vec::new());
    let mut last_segment = usize::MAX;
    let mut since = 0usize;
    let mut retries = [0usize; 3];
    for (index, times, retry) in &collect.rows {
        let seg = match lit_markers(*index as usize, total) {
            4 => 0,
            3 => 1,
            _ => 2,
        };
        if seg != last_segment {
            last_segment = seg;
            since = 0;
        }
        since += 1;
        if *retry && since > SETTLE_SETS {
            retries[seg] += 1;
        }
        // A set whose prediction failed and was searched again in full is not on the
        // ROI path: left out of the lit segments (it is the no-LED segment's norm).
        let (Some(t), true) = (times, since > SETTLE_SETS && (seg == 2 || !retry)) else {
            continue;
        };
        detect[seg].push(t.detect_ns);
        if seg < 2 {
            tri.push(t.triangulate_ns);
            pose.push(t.pose_ns);
        }
    }
    // Detection times are for both cameras together; Table I's rows are per image.
    let per_image = |v: &[u64]| -> Vec<u64> { v.iter().map(|x| x / 2).collect() };
    let load_per_image = per_image(&summary.stage_ns[0]);
    let mut stages = vec![
        stat(
            "load + decode PNG (per image)",
            "load image from driver",
            &load_per_image,
        ),
        stat(ROW_ROI, "LED-recogn., all LEDs", &per_image(&detect[0])),
        stat(
            "LED recognition, 3 LEDs (per image)",
            "LED-recogn., three LEDs",
            &per_image(&detect[1]),
        ),
        stat(
            ROW_FULL_FRAME,
            "LED-recogn., no LED",
            &per_image(&detect[2]),
        ),
        stat(
            ROW_ROI_WARM,
            "LED-recogn., all LEDs",
            &per_image(&warm_roi_ns(dir, rig, body, total, clock)?),
        ),
        stat("3-D reconstruction", "3D-reconstruction", &tri),
        stat("pose", "position- and orientation", &pose),
    ];
    // Delays of the simulator (Table I defaults), drawn.
    let mut rng = Rng::derive(seed, 0xDE1A);
    let draws = 100_000;
    let cam = DelayModel::paper_camera();
    let link = DelayModel::paper_link();
    let frame_ms = 1000.0 / FPS;
    // A frame set is complete when its last camera has captured: free-running cameras
    // capture one after another (the simulator's default skew between consecutive ones).
    let set_wait_ms = rig.cameras.len().saturating_sub(1) as f64
        * kestrel_sim::scenario::default_capture_skew_ms(FPS, rig.cameras.len());
    let (mut cam_ms, mut rt_ms, mut e2e) = (Vec::new(), Vec::new(), Vec::new());
    let proc_ms: Vec<f64> = summary
        .latency_ns
        .iter()
        .map(|v| *v as f64 * 1e-6)
        .collect();
    for k in 0..draws {
        let wait = rng.uniform() * frame_ms;
        let c = wait + cam.sample_ns(&mut rng) as f64 * 1e-6;
        let l1 = link.sample_ns(&mut rng) as f64 * 1e-6;
        let l2 = link.sample_ns(&mut rng) as f64 * 1e-6;
        let p = proc_ms
            .get(k % proc_ms.len().max(1))
            .copied()
            .unwrap_or(0.0);
        cam_ms.push(c);
        rt_ms.push(l1 + l2);
        e2e.push(c + set_wait_ms + p + l1);
    }
    stages.push(stat_ms(
        "link round trip (simulated)",
        "communication, roundtrip",
        &rt_ms,
    ));
    stages.push(stat_ms(
        "camera delay incl. frame wait (simulated)",
        "camera delay",
        &cam_ms,
    ));
    let per_set_ms: Vec<f64> = summary.stage_ns[0]
        .iter()
        .zip(&summary.latency_ns)
        .map(|(l, p)| (l + p) as f64 * 1e-6)
        .collect();
    let per_set = mean_std_max(&per_set_ms).map_or(f64::NAN, |m| m.0);
    let cpu_pct = [per_set * 15.0 / 10.0, per_set * 30.0 / 10.0];
    let (lat_mean, _, lat_max) = mean_std_max(&proc_ms).unwrap_or((f64::NAN, 0.0, f64::NAN));
    let (e_mean, _, e_max) = mean_std_max(&e2e).unwrap_or((f64::NAN, 0.0, f64::NAN));
    Ok(TimingReport {
        sets: total,
        stages,
        latency_ms: MeanMax {
            mean: lat_mean,
            max: lat_max,
        },
        cpu_pct,
        cpu_os_pct: None,
        full_search_retries: retries,
        end_to_end_ms: MeanMax {
            mean: e_mean,
            max: e_max,
        },
    })
}
