//! `kestrel calibrate`: chessboard calibration of a rig → `rig.toml`, and
//! `kestrel calibrate origin`: store the vehicle's start pose as the world origin.
//!
//! Image folders: `DIR/<camera>/<view>.{jpg,png}` (one sub-folder per camera, views
//! matched by file stem) or `DIR/<camera><view>.{jpg,png}` (OpenCV's `left01.jpg`,
//! `right01.jpg`). Cameras are taken in alphabetical order unless `--cameras` names
//! them; camera 0 is the reference frame.

use anyhow::{Context, bail};
use kestrel_calib::{
    BoardSize, CameraCalibration, CameraYaml, DetectParams, GrayImage, LmParams, calibrate_camera,
    calibrate_rig, find_chessboard, parse_opencv_yaml, parse_ros_camera_info, write_opencv_yaml,
    write_ros_camera_info,
};
use kestrel_types::{CameraSpec, Intrinsics, Rig};
use nalgebra::{Isometry3, Point2, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Arguments of `kestrel calibrate`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    /// `origin`: store the world origin instead of calibrating.
    #[command(subcommand)]
    pub command: Option<Sub>,
    /// Calibration from chessboard images.
    #[command(flatten)]
    pub images: ImagesArgs,
}

/// Subcommands of `kestrel calibrate`.
#[derive(clap::Subcommand, Debug)]
pub enum Sub {
    /// Store the vehicle's start pose (seen in a frame folder) as the rig's world origin.
    Origin(OriginArgs),
}

/// Arguments of `kestrel calibrate --images ...`.
#[derive(clap::Args, Debug)]
pub struct ImagesArgs {
    /// Folder of chessboard images: one sub-folder per camera, or files named like
    /// `left01.jpg`, `right01.jpg`.
    #[arg(long, required = true)]
    pub images: Option<PathBuf>,
    /// Inner corners of the board, COLSxROWS (e.g. 9x6 for a board of 10×7 squares).
    #[arg(long, required = true)]
    pub board: Option<String>,
    /// Side of one square, metres (translations come out in the same unit).
    #[arg(long, required = true)]
    pub square_m: Option<f64>,
    /// Where to write the rig (written atomically: nothing is left on failure).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Camera order, comma-separated (default alphabetical); the first is camera 0.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Use known intrinsics for a camera instead of calibrating it: NAME=FILE, FILE an
    /// OpenCV FileStorage YAML or a ROS camera_info YAML. Repeatable.
    #[arg(long = "intrinsics", value_name = "NAME=FILE")]
    pub intrinsics: Vec<String>,
    /// Refine the intrinsics jointly with the extrinsics (default: fixed, like OpenCV's
    /// CALIB_FIX_INTRINSIC).
    #[arg(long)]
    pub refine_jointly: bool,
    /// Also write OpenCV FileStorage YAML, one `<camera>.yaml` per camera, into this folder.
    #[arg(long, value_name = "DIR")]
    pub opencv_yaml: Option<PathBuf>,
    /// Also write ROS camera_info YAML, one `<camera>.yaml` per camera, into this folder.
    #[arg(long, value_name = "DIR")]
    pub ros_yaml: Option<PathBuf>,
    /// Print the result as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `kestrel calibrate origin`.
#[derive(clap::Args, Debug)]
pub struct OriginArgs {
    /// The rig file; the origin is stored in it unless `--out` is given.
    #[arg(long)]
    pub rig: PathBuf,
    /// The body file (markers).
    #[arg(long)]
    pub body: PathBuf,
    /// Frame folder of the vehicle standing at its start position.
    #[arg(long)]
    pub frames: PathBuf,
    /// Frame rate for frame times when the folder has no timestamps.csv.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Largest spread of the valid poses around their mean, millimetres, before the
    /// vehicle is taken to have moved (an error).
    #[arg(long, default_value_t = 20.0)]
    pub max_spread_mm: f64,
    /// Write the rig with its origin here instead of over `--rig`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `kestrel calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Some(Sub::Origin(o)) => run_origin(o),
        None => run_images(args.images),
    }
}

const IMAGE_EXT: [&str; 4] = ["jpg", "jpeg", "png", "bmp"];

fn is_image(p: &Path) -> bool {
    p.is_file()
        && p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXT.contains(&e.to_ascii_lowercase().as_str()))
}

/// Camera name → (view key → file), from either folder layout.
fn discover(dir: &Path) -> anyhow::Result<BTreeMap<String, BTreeMap<String, PathBuf>>> {
    let entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the image folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    let mut cams: BTreeMap<String, BTreeMap<String, PathBuf>> = BTreeMap::new();
    for sub in entries.iter().filter(|p| p.is_dir()) {
        let name = sub
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut views = BTreeMap::new();
        for f in
            std::fs::read_dir(sub).with_context(|| format!("{}: cannot read", sub.display()))?
        {
            let p = f?.path();
            if is_image(&p) {
                let stem = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                views.insert(stem, p);
            }
        }
        if !views.is_empty() {
            cams.insert(name, views);
        }
    }
    if !cams.is_empty() {
        return Ok(cams);
    }
    for p in entries.iter().filter(|p| is_image(p)) {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let split = stem.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        let (prefix, num) = stem.split_at(split);
        let prefix = prefix.trim_end_matches(['_', '-', '.']);
        if prefix.is_empty() || num.is_empty() {
            bail!(
                "{}: expected names like left01.jpg (camera prefix + view number) or one sub-folder per camera",
                p.display()
            );
        }
        cams.entry(prefix.to_string())
            .or_default()
            .insert(num.to_string(), p.clone());
    }
    if cams.is_empty() {
        bail!(
            "{}: no images (.jpg/.png) and no camera sub-folders with images",
            dir.display()
        );
    }
    Ok(cams)
}

fn load_gray(path: &Path) -> anyhow::Result<GrayImage> {
    let img = image::open(path)
        .with_context(|| format!("{}: cannot read the image", path.display()))?
        .to_luma8();
    Ok(GrayImage::from_gray8(
        img.width() as usize,
        img.height() as usize,
        img.as_raw(),
    )?)
}

struct ViewResult {
    key: String,
    file: PathBuf,
    corners: Result<Vec<Point2<f64>>, String>,
    rms_px: Option<f64>,
}

struct CamResult {
    name: String,
    width: u32,
    height: u32,
    views: Vec<ViewResult>,
    calib: Option<CameraCalibration>,
    intrinsics: Intrinsics,
    source: String,
}

fn read_camera_yaml(path: &Path) -> anyhow::Result<CameraYaml> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let r = if text.contains("!!opencv-matrix") || text.starts_with("%YAML") {
        parse_opencv_yaml(&text)
    } else {
        parse_ros_camera_info(&text)
    };
    r.with_context(|| format!("{}: not an OpenCV or ROS camera YAML", path.display()))
}

fn run_images(a: ImagesArgs) -> anyhow::Result<()> {
    let (Some(dir), Some(board_text), Some(square_m)) =
        (a.images.clone(), a.board.clone(), a.square_m)
    else {
        bail!(
            "`kestrel calibrate` needs --images DIR --board COLSxROWS --square-m S (or the `origin` subcommand)"
        );
    };
    let board = BoardSize::parse(&board_text).context("--board")?;
    if !(square_m.is_finite() && square_m > 0.0) {
        bail!("--square-m: expected a positive length in metres, got {square_m}");
    }
    let mut known: BTreeMap<String, (PathBuf, CameraYaml)> = BTreeMap::new();
    for spec in &a.intrinsics {
        let Some((name, file)) = spec.split_once('=') else {
            bail!("--intrinsics `{spec}`: expected NAME=FILE");
        };
        let path = PathBuf::from(file);
        known.insert(name.to_string(), (path.clone(), read_camera_yaml(&path)?));
    }
    let mut found = discover(&dir)?;
    let order: Vec<String> = if a.cameras.is_empty() {
        found.keys().cloned().collect()
    } else {
        for c in &a.cameras {
            if !found.contains_key(c) {
                bail!(
                    "--cameras: no camera `{c}` in {} (found: {})",
                    dir.display(),
                    found.keys().cloned().collect::<Vec<_>>().join(", ")
                );
            }
        }
        a.cameras.clone()
    };
    if let Some(k) = known.keys().find(|k| !order.contains(k)) {
        bail!("--intrinsics: no camera `{k}` among {}", order.join(", "));
    }
    let obj = board.object_points(square_m);
    let params = DetectParams::default();
    let mut cams: Vec<CamResult> = Vec::new();
    for name in &order {
        let files = found.remove(name).unwrap_or_default();
        let mut size: Option<(u32, u32, PathBuf)> = None;
        let mut views = Vec::new();
        for (key, file) in files {
            let img = load_gray(&file)?;
            let (w, h) = (img.width as u32, img.height as u32);
            match &size {
                None => size = Some((w, h, file.clone())),
                Some((w0, h0, f0)) if (*w0, *h0) != (w, h) => bail!(
                    "camera `{name}`: {} is {w}×{h} but {} is {w0}×{h0}; all images of a camera must have one size",
                    file.display(),
                    f0.display()
                ),
                _ => {}
            }
            let corners = find_chessboard(&img, board, &params).map_err(|e| e.to_string());
            eprintln!(
                "{:<28} {}",
                file.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                match &corners {
                    Ok(_) => "found".to_string(),
                    Err(e) => format!("rejected: {e}"),
                }
            );
            views.push(ViewResult {
                key,
                file,
                corners,
                rms_px: None,
            });
        }
        let Some((width, height, _)) = size else {
            bail!("camera `{name}`: no images");
        };
        let good: Vec<Vec<Point2<f64>>> = views
            .iter()
            .filter_map(|v| v.corners.as_ref().ok().cloned())
            .collect();
        let (calib, intrinsics, source) = if let Some((path, y)) = known.get(name) {
            if (y.intrinsics.width, y.intrinsics.height) != (width, height) {
                bail!(
                    "{}: intrinsics for {}×{} images, but camera `{name}`'s images are {width}×{height}",
                    path.display(),
                    y.intrinsics.width,
                    y.intrinsics.height
                );
            }
            (None, y.intrinsics, format!("{}", path.display()))
        } else {
            if good.is_empty() {
                let first = views
                    .first()
                    .map(|v| v.file.display().to_string())
                    .unwrap_or_default();
                let reason = views
                    .first()
                    .and_then(|v| v.corners.as_ref().err().cloned())
                    .unwrap_or_default();
                bail!(
                    "camera `{name}`: the {} board was never found in its {} images (e.g. {first}: {reason}); \
                     check --board (inner corners, COLSxROWS)",
                    board_text,
                    views.len()
                );
            }
            if good.len() < 3 {
                let list: Vec<String> = views
                    .iter()
                    .map(|v| {
                        format!(
                            "{} ({})",
                            v.file.display(),
                            if v.corners.is_ok() {
                                "found"
                            } else {
                                "not found"
                            }
                        )
                    })
                    .collect();
                bail!(
                    "camera `{name}`: {} usable views, need at least 3: {}",
                    good.len(),
                    list.join(", ")
                );
            }
            let c = calibrate_camera(&obj, &good, width, height, &LmParams::default())
                .with_context(|| format!("camera `{name}`: calibration failed"))?;
            for (k, v) in views.iter_mut().filter(|v| v.corners.is_ok()).enumerate() {
                v.rms_px = c.per_view_rms_px.get(k).copied();
            }
            let i = c.intrinsics;
            (Some(c), i, "calibrated".to_string())
        };
        cams.push(CamResult {
            name: name.clone(),
            width,
            height,
            views,
            calib,
            intrinsics,
            source,
        });
    }

    // Per-view table.
    for c in &cams {
        eprintln!(
            "\ncamera {:?} ({}×{}, {})",
            c.name, c.width, c.height, c.source
        );
        eprintln!("  {:<24} {:>6} {:>9}", "view", "found", "rms_px");
        for v in &c.views {
            let f = v
                .file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            eprintln!(
                "  {:<24} {:>6} {:>9}",
                f,
                if v.corners.is_ok() { "yes" } else { "no" },
                v.rms_px
                    .map(|r| format!("{r:.3}"))
                    .unwrap_or_else(|| "-".into())
            );
        }
        if let Some(k) = &c.calib {
            let i = &k.intrinsics;
            let s = &k.intrinsics_std;
            eprintln!(
                "  rms {:.3} px; fx {:.2}±{:.2} fy {:.2}±{:.2} cx {:.2}±{:.2} cy {:.2}±{:.2}; distortion {:?}",
                k.rms_px, i.fx, s[0], i.fy, s[1], i.cx, s[2], i.cy, s[3], i.distortion
            );
        }
    }

    // Extrinsics.
    let mut cam_from_ref = vec![Isometry3::identity(); cams.len()];
    let mut intrinsics: Vec<Intrinsics> = cams.iter().map(|c| c.intrinsics).collect();
    let mut stereo_json = Vec::new();
    if cams.len() >= 2 {
        let keys: std::collections::BTreeSet<&String> = cams
            .iter()
            .flat_map(|c| c.views.iter().map(|v| &v.key))
            .collect();
        let mut obs = Vec::new();
        for key in keys {
            let row: Vec<Option<Vec<Point2<f64>>>> = cams
                .iter()
                .map(|c| {
                    c.views
                        .iter()
                        .find(|v| &v.key == key)
                        .and_then(|v| v.corners.as_ref().ok().cloned())
                })
                .collect();
            if row.iter().filter(|o| o.is_some()).count() >= 2 {
                obs.push(row);
            }
        }
        for (ci, c) in cams.iter().enumerate().skip(1) {
            let shared = obs
                .iter()
                .filter(|r| r[0].is_some() && r[ci].is_some())
                .count();
            if shared == 0 {
                bail!(
                    "camera `{}` shares no view in which both it and `{}` found the board (views are matched by file number/stem)",
                    c.name,
                    cams[0].name
                );
            }
        }
        let rig = calibrate_rig(
            &obj,
            &intrinsics,
            &obs,
            a.refine_jointly,
            &LmParams::default(),
        )
        .context("rig (stereo) calibration failed")?;
        cam_from_ref = rig.cam_from_ref.clone();
        intrinsics = rig.intrinsics.clone();
        eprintln!(
            "\nrig: {} multi-camera views, rms {:.3} px",
            obs.len(),
            rig.rms_px
        );
        for (ci, c) in cams.iter().enumerate().skip(1) {
            let p = &cam_from_ref[ci];
            let r = p.rotation.to_rotation_matrix().into_inner();
            let t = p.translation.vector;
            let views_used = obs.iter().filter(|o| o[ci].is_some()).count();
            // RMS over this pair's observations (camera 0 and camera ci), OpenCV
            // stereoCalibrate's definition; for a two-camera rig it is the rig RMS.
            let n0 = obs.iter().filter(|o| o[0].is_some()).count() as f64;
            let ni = views_used as f64;
            let (r0, ri) = (rig.per_camera_rms_px[0], rig.per_camera_rms_px[ci]);
            let pair_rms = ((r0 * r0 * n0 + ri * ri * ni) / (n0 + ni).max(1.0)).sqrt();
            eprintln!(
                "  {} from {}: rms {:.3} px (this camera {:.3} px), T = [{:.5}, {:.5}, {:.5}] m (|T| {:.5} m), rotation {:.3}°",
                c.name,
                cams[0].name,
                pair_rms,
                rig.per_camera_rms_px[ci],
                t.x,
                t.y,
                t.z,
                t.norm(),
                p.rotation.angle().to_degrees()
            );
            stereo_json.push(json!({
                "name": c.name,
                "reference": cams[0].name,
                "views_used": views_used,
                "rms_px": pair_rms,
                "camera_rms_px": rig.per_camera_rms_px[ci],
                "rig_rms_px": rig.rms_px,
                "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
                "translation": [t.x, t.y, t.z],
                "baseline_m": t.norm(),
                "std_rotation_rad": &rig.extrinsics_std[ci][..3],
                "std_translation_m": &rig.extrinsics_std[ci][3..],
            }));
        }
    }

    let rig = Rig {
        cameras: cams
            .iter()
            .enumerate()
            .map(|(i, c)| CameraSpec {
                name: c.name.clone(),
                intrinsics: intrinsics[i],
                cam_from_ref: cam_from_ref[i],
                device: None,
            })
            .collect(),
        ref_from_world: None,
    };
    let text = kestrel_config::rig_to_toml(&rig);
    // Check that what we write reads back.
    kestrel_config::parse_rig(&text, "generated rig")
        .context("internal: the generated rig does not parse")?;
    if let Some(out) = &a.out {
        kestrel_io::write_atomic(out, text.as_bytes())?;
        eprintln!("\nwrote {}", out.display());
    }
    for (dir_opt, ros) in [(&a.opencv_yaml, false), (&a.ros_yaml, true)] {
        let Some(d) = dir_opt else { continue };
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create", d.display()))?;
        for s in &rig.cameras {
            let y = CameraYaml {
                name: Some(s.name.clone()),
                intrinsics: s.intrinsics,
                cam_from_ref: Some(s.cam_from_ref),
            };
            let body = if ros {
                write_ros_camera_info(&y)
            } else {
                write_opencv_yaml(&y)
            };
            let p = d.join(format!("{}.yaml", s.name));
            kestrel_io::write_atomic(&p, body.as_bytes())?;
            eprintln!("wrote {}", p.display());
        }
    }
    if a.json {
        let cameras: Vec<Value> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let k = &intrinsics[i];
                json!({
                    "name": c.name,
                    "width": c.width,
                    "height": c.height,
                    "intrinsics_source": c.source,
                    "views_total": c.views.len(),
                    "views_found": c.views.iter().filter(|v| v.corners.is_ok()).count(),
                    "views_used": c.calib.as_ref().map(|k| k.per_view_rms_px.len()).unwrap_or(0),
                    "rms_px": c.calib.as_ref().map(|k| k.rms_px),
                    "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                    "distortion": k.distortion,
                    "std": c.calib.as_ref().map(|k| json!({
                        "fx": k.intrinsics_std[0], "fy": k.intrinsics_std[1],
                        "cx": k.intrinsics_std[2], "cy": k.intrinsics_std[3],
                        "distortion": &k.intrinsics_std[4..],
                    })),
                    "views": c.views.iter().map(|v| json!({
                        "file": v.file.display().to_string(),
                        "found": v.corners.is_ok(),
                        "reason": v.corners.as_ref().err(),
                        "rms_px": v.rms_px,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        let doc = json!({
            "board": {"cols": board.cols, "rows": board.rows, "square_m": square_m},
            "cameras": cameras,
            "stereo": stereo_json,
            "out": a.out.as_ref().map(|p| p.display().to_string()),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}

/// Mean of poses: sign-aligned quaternion mean and mean translation; also the largest
/// deviation of any pose from it (metres, radians).
fn mean_pose(poses: &[Isometry3<f64>]) -> (Isometry3<f64>, f64, f64) {
    let q0 = poses[0].rotation.into_inner().coords;
    let mut qs = Vector4::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        let q = p.rotation.into_inner().coords;
        qs += if q.dot(&q0) < 0.0 { -q } else { q };
        t += p.translation.vector;
    }
    let mean = Isometry3::from_parts(
        Translation3::from(t / poses.len() as f64),
        UnitQuaternion::from_quaternion(Quaternion::from(qs)),
    );
    let (mut dt, mut dr) = (0.0f64, 0.0f64);
    for p in poses {
        dt = dt.max((p.translation.vector - mean.translation.vector).norm());
        dr = dr.max(p.rotation.angle_to(&mean.rotation));
    }
    (mean, dt, dr)
}

fn run_origin(a: OriginArgs) -> anyhow::Result<()> {
    use kestrel_track::{Tracker, TrackerConfig};
    let mut rig = kestrel_io::read_rig(&a.rig)?;
    let body = kestrel_io::read_body(&a.body)?;
    let folder = kestrel_io::FrameFolder::open(&a.frames, &rig, a.fps)?;
    let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default())
        .with_context(|| format!("{}: cannot track with this rig", a.rig.display()))?;
    let mut poses = Vec::new();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    for index in 0..folder.frame_count {
        let mut frames = Vec::with_capacity(rig.cameras.len());
        for (cam, spec) in rig.cameras.iter().enumerate() {
            frames.push(
                folder
                    .load(cam, index, spec.intrinsics.width, spec.intrinsics.height)
                    .ok(),
            );
        }
        let views: Vec<_> = frames
            .iter()
            .map(|f| f.as_ref().map(kestrel_types::Frame::view))
            .collect();
        let out = tracker.process(folder.t_ns[index], &views)?;
        match out.pose {
            Ok(p) => poses.push(p.ref_from_body),
            Err(e) => *reasons.entry(e.to_string()).or_default() += 1,
        }
    }
    if poses.is_empty() {
        bail!(
            "{}: no valid pose in {} frames ({}); the vehicle must be visible to the rig",
            a.frames.display(),
            folder.frame_count,
            reasons
                .iter()
                .map(|(r, n)| format!("{n}× {r}"))
                .collect::<Vec<_>>()
                .join("; ")
        );
    }
    let (origin, spread_m, spread_rad) = mean_pose(&poses);
    if spread_m * 1e3 > a.max_spread_mm {
        bail!(
            "{}: the valid poses spread {:.1} mm around their mean (limit --max-spread-mm {}): the vehicle moved",
            a.frames.display(),
            spread_m * 1e3,
            a.max_spread_mm
        );
    }
    rig.ref_from_world = Some(origin);
    let out = a.out.clone().unwrap_or_else(|| a.rig.clone());
    kestrel_io::write_atomic(&out, kestrel_config::rig_to_toml(&rig).as_bytes())?;
    let t = origin.translation.vector;
    let r = origin.rotation.to_rotation_matrix().into_inner();
    eprintln!(
        "world origin from {} of {} frames: position [{:.4}, {:.4}, {:.4}] m in camera 0, spread {:.2} mm / {:.3}°; wrote {}",
        poses.len(),
        folder.frame_count,
        t.x,
        t.y,
        t.z,
        spread_m * 1e3,
        spread_rad.to_degrees(),
        out.display()
    );
    if a.json {
        let doc = json!({
            "frames": folder.frame_count,
            "valid_poses": poses.len(),
            "ref_from_world": {
                "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
                "translation": [t.x, t.y, t.z],
            },
            "spread_mm": spread_m * 1e3,
            "spread_deg": spread_rad.to_degrees(),
            "out": out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}
