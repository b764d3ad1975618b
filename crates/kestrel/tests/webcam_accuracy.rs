#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Issue 8's accuracy figures on Kestrel's own renders, per webcam effect: seeded random
//! poses 2–4 m in front of the paper rig, the vehicle's own booms, motors and hub in the
//! picture, marker-coloured clutter in the room, rendered
//!
//! - by the ideal camera ([`CameraPreset::Ideal`]),
//! - by the webcam model with every stage neutral (`none`: linear light, sRGB in and
//!   out, no noise, sharp, one sub-exposure), then with each of the webcam preset's
//!   effects alone on top of that (the preset's value, the others neutral),
//! - by the full webcam preset ([`CameraPreset::Webcam`]),
//!
//! and run through the real detector, triangulation and pose solver: a fresh tracker per
//! frame (every frame a full-frame search, independent poses), and separately one
//! tracker over a smooth flight (a slow circle: predicted regions of interest).
//!
//! Per configuration: frames eligible (≥ 3 markers ≥ 60 % visible in both cameras, from
//! the renderer's truth), the share of those posed, wrong poses (> 5 cm or > 5°, over
//! every pose given), position error median / max (every pose given), rotation error
//! median, and the centre error (blob centre, taken from its image's centre to the
//! sphere centre's projection as the tracker does, vs. the projected sphere centre) of
//! fully visible markers (visible fraction ≥ 0.99 in that camera) and of 50–99 % visible
//! ones.
//!
//! Asserted here (holds today): never a wrong pose, in any configuration. The issue's own
//! thresholds on the webcam preset are separate tests; those not met yet are `#[ignore]`d
//! with today's figure (run them with `--ignored`).
//!
//! The table: `cargo test -p kestrel --release --test webcam_accuracy -- --nocapture
//! --include-ignored` prints it (`accuracy_table`) and writes it as JSON to
//! `$CARGO_TARGET_TMPDIR/webcam_accuracy/table.json` (one file per row beside it).
//! `KESTREL_ACC_FRAMES=n` changes the number of frames per configuration (default
//! [`DEFAULT_FRAMES`]), `KESTREL_ACC_CLUTTER=n` the clutter items per camera (default
//! [`CLUTTER`]).

#[path = "support/circle_flight.rs"]
mod circle_flight;

use circle_flight::circle_pose;
use kestrel_geometry::Camera as CameraModel;
use kestrel_geometry::rigs::paper_rig;
use kestrel_geometry::se3::pose_error;
use kestrel_sim::render::{
    CameraPreset, Distractor, MarkerRenderer, RenderConfig, RenderTruth, SensorNoise, WebcamModel,
};
use kestrel_sim::{default_body, ref_from_world_in_front};
use kestrel_track::{Tracker, TrackerConfig, blob_of};
use kestrel_types::{Body, Frame, ImageView, Rig, ns_from_s, rng::Rng};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::json;
use std::sync::OnceLock;

/// Frames per configuration unless `KESTREL_ACC_FRAMES` says otherwise: ≈ 7 s per row
/// in the debug test profile on one core (≈ 50 ms per frame for 2 cameras).
const DEFAULT_FRAMES: usize = 150;
/// Seed of everything random (poses, velocities, clutter, noise).
const SEED: u64 = 20_260_808;
/// Marker-coloured clutter items per camera (posters, lamps, specks), unless
/// `KESTREL_ACC_CLUTTER` says otherwise.
const CLUTTER: usize = 20;
/// Frame rate of the smooth flight, frames per second.
const FPS: f64 = 30.0;
/// One lap of the smooth flight, seconds (150 frames at [`FPS`]).
const LAP_S: f64 = 5.0;
/// The issue's "wrong pose": off by more than 5 cm or 5°.
const WRONG_M: f64 = 0.05;
const WRONG_DEG: f64 = 5.0;
/// Eligible marker: at least this visible in every camera (the issue's 60 %).
const ELIGIBLE_VISIBLE: f64 = 0.6;
/// "Fully visible": the renderer's truth is exactly 1 for an unhidden marker inside the
/// image; 0.99 admits the last anti-aliased ray of a boom's edge.
const WHOLE_VISIBLE: f64 = 0.99;
/// "Partly visible" markers reported separately: 50–99 %.
const PARTIAL_VISIBLE: f64 = 0.5;

/// What the camera between the scene and the frame does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Camera {
    /// [`CameraPreset::Ideal`]: exact spheres, 8-bit-space colours, Gaussian noise.
    IdealPreset,
    /// The webcam model with every stage neutral (the base of the per-effect rows).
    None,
    /// + the LED halo.
    Glow,
    /// + exposure gain 1.5 (full-well clipping) and bloom.
    Exposure,
    /// + RGGB mosaic and bilinear demosaicing.
    Bayer,
    /// + 10-bit ADC.
    Adc,
    /// + shot and read noise on the raw values.
    Noise,
    /// + radial vignetting.
    Vignetting,
    /// + MJPEG at the preset's quality.
    Jpeg,
    /// + 3 sub-exposures over 10 ms (each random pose gets a random velocity).
    MotionBlur,
    /// + Gaussian defocus.
    Defocus,
    /// [`CameraPreset::Webcam`]: everything.
    Webcam,
}

const ALL: [Camera; 12] = [
    Camera::IdealPreset,
    Camera::None,
    Camera::Glow,
    Camera::Exposure,
    Camera::Bayer,
    Camera::Adc,
    Camera::Noise,
    Camera::Vignetting,
    Camera::Jpeg,
    Camera::MotionBlur,
    Camera::Defocus,
    Camera::Webcam,
];

impl Camera {
    fn name(self) -> &'static str {
        match self {
            Camera::IdealPreset => "ideal preset",
            Camera::None => "none (neutral webcam)",
            Camera::Glow => "glow",
            Camera::Exposure => "exposure 1.5 + clip + bloom",
            Camera::Bayer => "bayer + demosaic",
            Camera::Adc => "adc 10 bit",
            Camera::Noise => "noise",
            Camera::Vignetting => "vignetting",
            Camera::Jpeg => "jpeg q80",
            Camera::MotionBlur => "motion blur",
            Camera::Defocus => "defocus 0.5 px",
            Camera::Webcam => "webcam preset (all)",
        }
    }

    fn file_name(self) -> String {
        format!("{self:?}").to_ascii_lowercase()
    }

    /// The render configuration, without clutter (added per camera) and with the
    /// vehicle (self-occlusion).
    fn config(self) -> RenderConfig {
        let preset = RenderConfig::webcam();
        let pm = WebcamModel::webcam();
        let mut c = RenderConfig {
            motion_blur_samples: 1,
            blur_sigma_px: 0.0,
            noise: SensorNoise::none(),
            webcam: Some(WebcamModel {
                // A rendering shortcut, not a camera property (exact without noise).
                background_bank: pm.background_bank,
                ..WebcamModel::neutral()
            }),
            ..preset.clone()
        };
        let m = c.webcam.as_mut().unwrap();
        match self {
            Camera::IdealPreset => return CameraPreset::Ideal.config(),
            Camera::Webcam => return CameraPreset::Webcam.config(),
            Camera::None => {}
            Camera::Glow => m.glow = pm.glow,
            Camera::Exposure => {
                m.exposure_gain = pm.exposure_gain;
                m.bloom = pm.bloom;
            }
            Camera::Bayer => m.bayer = pm.bayer,
            Camera::Adc => m.adc_bits = pm.adc_bits,
            Camera::Vignetting => m.vignetting = pm.vignetting,
            Camera::Jpeg => m.jpeg_quality = pm.jpeg_quality,
            Camera::Noise => c.noise = preset.noise,
            Camera::MotionBlur => c.motion_blur_samples = preset.motion_blur_samples,
            Camera::Defocus => c.blur_sigma_px = preset.blur_sigma_px,
        }
        c
    }
}

/// How the poses come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flight {
    /// Independent random poses, a fresh tracker per frame (full-frame search).
    Random,
    /// One tracker over a slow circle (predicted regions of interest).
    Circle,
}

/// A random plausible pose: 2–4 m in front of the paper rig, within ±0.5 m laterally,
/// 0–0.5 m below the cameras, any heading, tilted up to 15° (as in `track_accuracy`),
/// with a random velocity (each component ±0.4 m/s in the camera-0 frame) and yaw rate
/// (±1 rad/s) for motion blur.
fn random_pose(rng: &mut Rng) -> (Isometry3<f64>, Vector3<f64>, f64) {
    let d = rng.range(2.0, 4.0);
    let start =
        ref_from_world_in_front(1.4, 15.0, d, rng.range(0.0, 0.5), rng.range(-0.5, 0.5), 0.0);
    let tilt = UnitQuaternion::from_euler_angles(
        rng.range(-15f64, 15.0).to_radians(),
        rng.range(-15f64, 15.0).to_radians(),
        rng.range(-180f64, 180.0).to_radians(),
    );
    let v = Vector3::new(
        rng.range(-0.4, 0.4),
        rng.range(-0.4, 0.4),
        rng.range(-0.4, 0.4),
    );
    let w = rng.range(-1.0, 1.0);
    (
        start * Isometry3::from_parts(Translation3::identity(), tilt),
        v,
        w,
    )
}

/// The pose `dt_s` from `pose` moving at `v_mps` (camera-0 frame) turning at `yaw_rad_s`
/// about the body's z axis.
fn moved(pose: &Isometry3<f64>, v_mps: &Vector3<f64>, yaw_rad_s: f64, dt_s: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + v_mps * dt_s),
        pose.rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad_s * dt_s),
    )
}

/// Whether a disc of `radius_px` around `p` overlaps any of `clutter`.
fn touches_clutter(clutter: &[Distractor], p: [f64; 2], radius_px: f64) -> bool {
    clutter.iter().any(|d| match *d {
        Distractor::Disc {
            center_px,
            radius_px: r,
            ..
        } => (p[0] - center_px[0]).hypot(p[1] - center_px[1]) < r + radius_px,
        Distractor::Speck { center_px, .. } => {
            (p[0] - center_px[0]).hypot(p[1] - center_px[1]) < 0.5 + radius_px
        }
        Distractor::Rectangle {
            center_px,
            half_size_px,
            angle_rad,
            ..
        }
        | Distractor::Occluder {
            center_px,
            half_size_px,
            angle_rad,
            ..
        } => {
            let (s, c) = angle_rad.sin_cos();
            let (du, dv) = (p[0] - center_px[0], p[1] - center_px[1]);
            let (x, y) = (c * du + s * dv, -s * du + c * dv);
            let ex = (x.abs() - half_size_px[0]).max(0.0);
            let ey = (y.abs() - half_size_px[1]).max(0.0);
            ex.hypot(ey) < radius_px
        }
    })
}

/// One row of the table.
#[derive(Debug, Clone, Default)]
struct Row {
    name: String,
    frames: usize,
    eligible: usize,
    eligible_posed: usize,
    posed: usize,
    wrong: Vec<String>,
    pos_err_mm: Vec<f64>,
    rot_err_deg: Vec<f64>,
    whole_err_px: Vec<f64>,
    /// Fully visible markers the detector did not report.
    whole_missed: usize,
    /// Of those, the ones whose image touches (within 2 px) a clutter item.
    whole_missed_on_clutter: usize,
    partial_err_px: Vec<f64>,
    partial_missed: usize,
    /// Why eligible frames got no pose: reason → count.
    lost: std::collections::BTreeMap<String, usize>,
    /// The frame with the largest position error, and that error (mm).
    worst_frame: Option<(usize, f64)>,
    /// What the worst frame saw (see [`describe`]).
    worst_detail: String,
    /// The first few eligible frames without a pose, described.
    lost_detail: Vec<String>,
}

/// Per marker: visible fraction per camera (truth), detected (`+`) or not (`-`), and
/// the tracker's rejection reasons; then the markers the pose used.
fn describe(
    k: usize,
    body: &Body,
    truth: &[RenderTruth],
    out: &kestrel_track::TrackOutput,
) -> String {
    let mut s = format!("frame {k}:");
    for (m, spec) in body.markers.iter().enumerate() {
        s.push_str(&format!(" {}[", spec.name));
        for (cam, t) in truth.iter().enumerate() {
            let mt = &t.markers[m];
            let found = out.detections[cam]
                .as_ref()
                .ok()
                .and_then(|d| blob_of(d, m))
                .map(|b| match mt.center_px {
                    Some(px) => format!("+{:.2}px", (b.center_px - px).norm()),
                    None => "+?".to_string(),
                })
                .unwrap_or_else(|| "-".to_string());
            s.push_str(&format!(
                "{}{:.2}{found}",
                if cam > 0 { " " } else { "" },
                if mt.center_px.is_some() {
                    mt.visible_fraction
                } else {
                    0.0
                }
            ));
        }
        s.push(']');
        for r in out.rejected.iter().filter(|r| r.marker == m) {
            s.push_str(&format!(" ({})", r.reason));
        }
    }
    match &out.pose {
        Ok(p) => s.push_str(&format!("; used {:?}", p.markers_used)),
        Err(e) => s.push_str(&format!("; {e}")),
    }
    s
}

fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

impl Row {
    fn pct_posed(&self) -> f64 {
        100.0 * self.eligible_posed as f64 / self.eligible.max(1) as f64
    }

    fn header() -> String {
        format!(
            "{:<28} {:>6} {:>5} {:>7} {:>5} {:>7} {:>7} {:>7} {:>8} {:>8} {:>12} {:>8} {:>8}",
            "camera",
            "frames",
            "elig",
            "posed%",
            "wrong",
            "med mm",
            "max mm",
            "med °",
            "whole px",
            "p90 px",
            "n/miss(clut)",
            "part px",
            "n/miss"
        )
    }

    fn line(&self) -> String {
        format!(
            "{:<28} {:>6} {:>5} {:>7.1} {:>5} {:>7.3} {:>7.3} {:>7.3} {:>8.4} {:>8.4} {:>12} {:>8.4} {:>8}",
            self.name,
            self.frames,
            self.eligible,
            self.pct_posed(),
            self.wrong.len(),
            median(&self.pos_err_mm),
            max(&self.pos_err_mm),
            median(&self.rot_err_deg),
            median(&self.whole_err_px),
            quantile(&self.whole_err_px, 0.9),
            format!(
                "{}/{}({})",
                self.whole_err_px.len(),
                self.whole_missed,
                self.whole_missed_on_clutter
            ),
            median(&self.partial_err_px),
            format!("{}/{}", self.partial_err_px.len(), self.partial_missed),
        )
    }

    fn to_json(&self) -> serde_json::Value {
        json!({
            "camera": self.name,
            "frames": self.frames,
            "eligible": self.eligible,
            "eligible_posed": self.eligible_posed,
            "posed_pct_of_eligible": self.pct_posed(),
            "posed_total": self.posed,
            "wrong_poses": self.wrong.len(),
            "wrong_pose_frames": self.wrong,
            "pos_err_mm_median": median(&self.pos_err_mm),
            "pos_err_mm_p90": quantile(&self.pos_err_mm, 0.9),
            "pos_err_mm_max": max(&self.pos_err_mm),
            "worst_pos_frame": self.worst_frame.map(|(k, _)| k),
            "rot_err_deg_median": median(&self.rot_err_deg),
            "rot_err_deg_max": max(&self.rot_err_deg),
            "whole_centre_err_px_median": median(&self.whole_err_px),
            "whole_centre_err_px_p90": quantile(&self.whole_err_px, 0.9),
            "whole_markers_measured": self.whole_err_px.len(),
            "whole_markers_missed": self.whole_missed,
            "whole_markers_missed_touching_clutter": self.whole_missed_on_clutter,
            "partial_centre_err_px_median": median(&self.partial_err_px),
            "partial_centre_err_px_p90": quantile(&self.partial_err_px, 0.9),
            "partial_markers_measured": self.partial_err_px.len(),
            "partial_markers_missed": self.partial_missed,
            "eligible_lost_reasons": self.lost,
            "eligible_lost_frames": self.lost_detail,
            "worst_pose": self.worst_detail,
        })
    }
}

fn frames_per_config() -> usize {
    std::env::var("KESTREL_ACC_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(DEFAULT_FRAMES)
}

fn clutter() -> usize {
    std::env::var("KESTREL_ACC_CLUTTER")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CLUTTER)
}

/// One renderer per camera, each with its own fixed clutter (a room does not change
/// between frames).
fn renderers(rig: &Rig, body: &Body, camera: Camera) -> Vec<MarkerRenderer> {
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    rig.cameras
        .iter()
        .enumerate()
        .map(|(i, cam)| {
            let mut clutter_rng = Rng::derive(SEED, 100 + i as u64);
            let config = RenderConfig {
                camera_index: i,
                distractors: Distractor::random_clutter(
                    &mut clutter_rng,
                    cam.intrinsics.width,
                    cam.intrinsics.height,
                    &colours,
                    clutter(),
                ),
                ..camera.config()
            };
            MarkerRenderer::new(cam, body, config).unwrap()
        })
        .collect()
}

/// Renders and tracks `n` frames of `flight` through `camera`; the figures of one row.
fn measure(camera: Camera, flight: Flight, n: usize) -> Row {
    let rig = paper_rig();
    let body = default_body();
    let mut ren = renderers(&rig, &body, camera);
    let offsets = ren[0].config().sub_exposure_offsets_s();
    // Separate streams: the poses are the same in every configuration.
    let mut pose_rng = Rng::derive(SEED, 1);
    let mut noise_rng = Rng::derive(SEED, 2);
    let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
    let cams: Vec<CameraModel> = rig.cameras.iter().map(CameraModel::new).collect();
    let mut row = Row {
        name: match flight {
            Flight::Random => camera.name().to_string(),
            Flight::Circle => format!("{}, circle", camera.name()),
        },
        frames: n,
        ..Row::default()
    };
    for k in 0..n {
        let t_s = k as f64 / FPS;
        let (pose, exposure): (Isometry3<f64>, Vec<Isometry3<f64>>) = match flight {
            Flight::Random => {
                let (p, v, w) = random_pose(&mut pose_rng);
                (p, offsets.iter().map(|&o| moved(&p, &v, w, o)).collect())
            }
            Flight::Circle => (
                circle_pose(t_s, LAP_S),
                offsets
                    .iter()
                    .map(|&o| circle_pose(t_s + o, LAP_S))
                    .collect(),
            ),
        };
        let t_ns = ns_from_s(t_s);
        let (frames, truth): (Vec<Frame>, Vec<RenderTruth>) = ren
            .iter_mut()
            .map(|r| r.render(&exposure, &mut noise_rng, t_ns, k as u64).unwrap())
            .unzip();
        if flight == Flight::Random {
            tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
        }
        let views: Vec<Option<ImageView<'_>>> = frames.iter().map(|f| Some(f.view())).collect();
        let out = tracker.process(t_ns, &views).unwrap();

        let eligible_markers = (0..body.markers.len())
            .filter(|&m| {
                truth.iter().all(|t| {
                    let mt = &t.markers[m];
                    mt.center_px.is_some() && mt.visible_fraction >= ELIGIBLE_VISIBLE
                })
            })
            .count();
        let eligible = eligible_markers >= 3;
        row.eligible += usize::from(eligible);
        for (cam, t) in truth.iter().enumerate() {
            for mt in &t.markers {
                let Some(px) = mt.center_px else { continue };
                let blob = out.detections[cam]
                    .as_ref()
                    .ok()
                    .and_then(|d| blob_of(d, mt.marker));
                // The centre the tracker's geometry uses (the blob's image centre taken
                // to the sphere centre's projection) against the projected sphere centre.
                let err = blob.map(|b| {
                    let c = cams[cam]
                        .sphere_centre_px(b.center_px, b.radius_px)
                        .unwrap_or(b.center_px);
                    (c - px).norm()
                });
                if mt.visible_fraction >= WHOLE_VISIBLE {
                    match err {
                        Some(e) => row.whole_err_px.push(e),
                        None => {
                            row.whole_missed += 1;
                            row.whole_missed_on_clutter += usize::from(touches_clutter(
                                &ren[cam].config().distractors,
                                [px.x, px.y],
                                mt.radius_px + 2.0,
                            ));
                        }
                    }
                } else if mt.visible_fraction >= PARTIAL_VISIBLE {
                    match err {
                        Some(e) => row.partial_err_px.push(e),
                        None => row.partial_missed += 1,
                    }
                }
            }
        }
        match &out.pose {
            Ok(p) => {
                row.posed += 1;
                row.eligible_posed += usize::from(eligible);
                let (dt, dr) = pose_error(&p.ref_from_body, &pose);
                let (mm, deg) = (dt * 1e3, dr.to_degrees());
                if dt > WRONG_M || deg > WRONG_DEG {
                    row.wrong.push(format!(
                        "off {mm:.1} mm, {deg:.2}°; {}",
                        describe(k, &body, &truth, &out)
                    ));
                }
                if row.worst_frame.is_none_or(|(_, w)| mm > w) {
                    row.worst_frame = Some((k, mm));
                    row.worst_detail = format!(
                        "{mm:.2} mm, {deg:.2}°; {}",
                        describe(k, &body, &truth, &out)
                    );
                }
                row.pos_err_mm.push(mm);
                row.rot_err_deg.push(deg);
            }
            Err(why) if eligible => {
                // Reasons without their numbers, so that like counts with like.
                let reason: String = why
                    .to_string()
                    .split(['(', ':'])
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_string();
                *row.lost.entry(reason).or_default() += 1;
                if row.lost_detail.len() < 10 {
                    row.lost_detail.push(describe(k, &body, &truth, &out));
                }
            }
            Err(_) => {}
        }
    }
    row
}

/// Rows are computed once per test process and shared by the tests that read them.
fn row(camera: Camera, flight: Flight) -> &'static Row {
    static RANDOM: [OnceLock<Row>; ALL.len()] = [const { OnceLock::new() }; ALL.len()];
    static CIRCLE: [OnceLock<Row>; ALL.len()] = [const { OnceLock::new() }; ALL.len()];
    let i = ALL.iter().position(|&c| c == camera).unwrap();
    let cell = match flight {
        Flight::Random => &RANDOM[i],
        Flight::Circle => &CIRCLE[i],
    };
    cell.get_or_init(|| {
        let start = std::time::Instant::now();
        let r = measure(camera, flight, frames_per_config());
        eprintln!(
            "{}\n{}\n({:.1} s)",
            Row::header(),
            r.line(),
            start.elapsed().as_secs_f64()
        );
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("webcam_accuracy");
        std::fs::create_dir_all(&dir).unwrap();
        let file = match flight {
            Flight::Random => camera.file_name(),
            Flight::Circle => format!("{}_circle", camera.file_name()),
        };
        std::fs::write(
            dir.join(format!("{file}.json")),
            serde_json::to_string_pretty(&r.to_json()).unwrap(),
        )
        .unwrap();
        r
    })
}

/// Never a pose off by more than 5 cm or 5° (issue 8), and the row's sanity: enough
/// eligible frames and whole markers for the medians to mean something.
fn never_wrong(camera: Camera, flight: Flight) {
    let r = row(camera, flight);
    assert!(
        r.wrong.is_empty(),
        "{}: {} wrong pose(s): {:?}",
        r.name,
        r.wrong.len(),
        r.wrong
    );
    assert!(
        r.eligible * 2 >= r.frames,
        "{}: only {} of {} frames eligible",
        r.name,
        r.eligible,
        r.frames
    );
}

#[test]
fn never_a_wrong_pose_ideal_preset() {
    never_wrong(Camera::IdealPreset, Flight::Random);
}

#[test]
fn never_a_wrong_pose_neutral_webcam() {
    never_wrong(Camera::None, Flight::Random);
}

#[test]
fn never_a_wrong_pose_glow() {
    never_wrong(Camera::Glow, Flight::Random);
}

#[test]
fn never_a_wrong_pose_exposure_and_bloom() {
    never_wrong(Camera::Exposure, Flight::Random);
}

#[test]
fn never_a_wrong_pose_bayer() {
    never_wrong(Camera::Bayer, Flight::Random);
}

#[test]
fn never_a_wrong_pose_adc() {
    never_wrong(Camera::Adc, Flight::Random);
}

#[test]
fn never_a_wrong_pose_noise() {
    never_wrong(Camera::Noise, Flight::Random);
}

#[test]
fn never_a_wrong_pose_vignetting() {
    never_wrong(Camera::Vignetting, Flight::Random);
}

#[test]
fn never_a_wrong_pose_jpeg() {
    never_wrong(Camera::Jpeg, Flight::Random);
}

#[test]
fn never_a_wrong_pose_motion_blur() {
    never_wrong(Camera::MotionBlur, Flight::Random);
}

#[test]
fn never_a_wrong_pose_defocus() {
    never_wrong(Camera::Defocus, Flight::Random);
}

#[test]
fn never_a_wrong_pose_webcam_preset() {
    never_wrong(Camera::Webcam, Flight::Random);
}

/// One tracker over the circle. Regression: frame 23 (front 52 % visible in the left
/// camera, centre 2 px off; right, whole, dropped as the body-fit outlier) gave a pose
/// 15.6 mm and 6.0° off.
#[test]
fn never_a_wrong_pose_webcam_preset_circle() {
    never_wrong(Camera::Webcam, Flight::Circle);
}

/// The per-effect rows cover the whole preset: switching every effect on in the neutral
/// base gives exactly [`RenderConfig::webcam`] (a new field of the preset would show up
/// here before it could hide from the table).
#[test]
fn the_effects_add_up_to_the_webcam_preset() {
    let mut all = Camera::None.config();
    let preset = RenderConfig::webcam();
    for c in ALL {
        if matches!(c, Camera::IdealPreset | Camera::None | Camera::Webcam) {
            continue;
        }
        let e = c.config();
        let (m, em) = (all.webcam.as_mut().unwrap(), e.webcam.as_ref().unwrap());
        let neutral = Camera::None.config();
        let nm = neutral.webcam.as_ref().unwrap();
        if em.glow != nm.glow {
            m.glow = em.glow;
        }
        if em.exposure_gain != nm.exposure_gain {
            m.exposure_gain = em.exposure_gain;
        }
        if em.bloom != nm.bloom {
            m.bloom = em.bloom;
        }
        if em.bayer != nm.bayer {
            m.bayer = em.bayer;
        }
        if em.adc_bits != nm.adc_bits {
            m.adc_bits = em.adc_bits;
        }
        if em.vignetting != nm.vignetting {
            m.vignetting = em.vignetting;
        }
        if em.jpeg_quality != nm.jpeg_quality {
            m.jpeg_quality = em.jpeg_quality;
        }
        if e.noise != neutral.noise {
            all.noise = e.noise;
        }
        if e.motion_blur_samples != neutral.motion_blur_samples {
            all.motion_blur_samples = e.motion_blur_samples;
        }
        if e.blur_sigma_px != neutral.blur_sigma_px {
            all.blur_sigma_px = e.blur_sigma_px;
        }
    }
    assert_eq!(all, preset);
}

/// Prints the whole table and writes it as JSON. Rows already measured by the other
/// tests of this process are reused; alone it measures every row itself.
#[test]
fn accuracy_table() {
    let mut rows: Vec<&Row> = ALL.iter().rev().map(|&c| row(c, Flight::Random)).collect();
    rows.reverse();
    rows.push(row(Camera::Webcam, Flight::Circle));
    let mut table = Row::header();
    for r in &rows {
        table.push('\n');
        table.push_str(&r.line());
    }
    eprintln!("\n{table}");
    for r in &rows {
        if !r.lost.is_empty() {
            eprintln!("{}: eligible frames without a pose: {:?}", r.name, r.lost);
        }
    }
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("webcam_accuracy");
    std::fs::create_dir_all(&dir).unwrap();
    let doc = json!({
        "seed": SEED,
        "frames_per_row": frames_per_config(),
        "clutter_per_camera": clutter(),
        "rows": rows.iter().map(|r| r.to_json()).collect::<Vec<_>>(),
    });
    std::fs::write(
        dir.join("table.json"),
        serde_json::to_string_pretty(&doc).unwrap(),
    )
    .unwrap();
    eprintln!("written to {}", dir.join("table.json").display());
}

/// The webcam rows the issue's thresholds apply to: independent frames and the flight.
fn webcam_rows() -> [&'static Row; 2] {
    [
        row(Camera::Webcam, Flight::Random),
        row(Camera::Webcam, Flight::Circle),
    ]
}

/// Issue 8: ≥ 99 % of the eligible frames give a pose.
fn assert_99_percent_posed(r: &Row) {
    assert!(
        r.pct_posed() >= 99.0,
        "{}: {:.1} % of {} eligible frames posed (lost: {:?})",
        r.name,
        r.pct_posed(),
        r.eligible,
        r.lost
    );
}

/// Met on independent frames: 129 of 130. The one lost, frame 102, has one marker
/// triangulated: camera "right" misses a fully visible ball and a 66 % visible one, and
/// the third is 41 % visible there. Frame 83 (a yellow ball touching a red one in camera
/// "right", stood for by a runner-up blob) is posed since the tracker looks again where
/// each disagreeing candidate puts the markers it did not use.
#[test]
fn issue8_target_99_percent_of_eligible_frames_posed() {
    assert_99_percent_posed(row(Camera::Webcam, Flight::Random));
}

/// Met on the flight: 129 of 129. Frames 43–45 have the green LED wholly in front of a
/// green poster of its own colour; the blob found there does not fit the two
/// triangulated markers, and the pose comes from them and the other single view (it was
/// 97.7 % before the tracker left such a view out).
#[test]
fn issue8_target_99_percent_of_eligible_frames_posed_in_flight() {
    assert_99_percent_posed(row(Camera::Webcam, Flight::Circle));
}

#[test]
#[ignore = "issue 8 target, not yet met: median 0.76 mm (circle 1.11 mm)"]
fn issue8_target_median_position_error_half_a_millimetre() {
    for r in webcam_rows() {
        let m = median(&r.pos_err_mm);
        assert!(m <= 0.5, "{}: median position error {m:.3} mm", r.name);
    }
}

#[test]
#[ignore = "issue 8 target, not yet met: max 5.0 mm (circle 5.3 mm)"]
fn issue8_target_max_position_error_3_mm() {
    for r in webcam_rows() {
        let m = max(&r.pos_err_mm);
        assert!(
            m <= 3.0,
            "{}: max position error {m:.3} mm (frame {:?})",
            r.name,
            r.worst_frame
        );
    }
}

#[test]
#[ignore = "issue 8 target, not yet met: median 0.087 px (circle 0.093 px)"]
fn issue8_target_whole_marker_centres_0_05_px_median() {
    for r in webcam_rows() {
        let m = median(&r.whole_err_px);
        assert!(
            m <= 0.05,
            "{}: median centre error of fully visible markers {m:.4} px over {}",
            r.name,
            r.whole_err_px.len()
        );
    }
}
