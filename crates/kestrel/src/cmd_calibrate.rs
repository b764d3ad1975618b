//! `kestrel calibrate`: chessboard calibration of a rig → `rig.toml`, and
//! `kestrel calibrate origin`: store the vehicle's start pose as the world origin.
//!
//! Image folders: `DIR/<camera>/<view>.{jpg,png}` (one sub-folder per camera, views
//! matched by file stem), `DIR/<camera><view>.{jpg,png}` with two or more camera
//! prefixes sharing view numbers (OpenCV's `left01.jpg`, `right01.jpg`), or a flat
//! folder of one camera's images (any names; the camera is named after the folder or
//! `--camera`). Cameras are taken in alphabetical order unless `--cameras` names them;
//! camera 0 is the reference frame. An image that cannot be read is skipped with its
//! reason, like a view without the board.

use anyhow::{Context, bail};
use kestrel_calib::session::file_name;
use kestrel_calib::{
    BoardSize, CameraResult, CameraViews, CameraYaml, DetectParams, GrayImage, KnownIntrinsics,
    LmParams, RgbMap, Session, SessionOptions, calibrate_views, coverage_map, find_chessboard,
    parse_opencv_yaml, parse_ros_camera_info, views_csv, write_opencv_yaml, write_ros_camera_info,
};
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
    /// Name of the camera when `--images` is a flat folder of one camera's images
    /// (default: the folder's name).
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Write a quality report into this folder: per camera a coverage map
    /// `<camera>_coverage.png` (where in the image corners were observed) and the
    /// per-view residuals `<camera>_views.csv`.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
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
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub fps: f64,
    /// Largest spread of the valid poses around their mean, millimetres, before the
    /// vehicle is taken to have moved (an error).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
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

/// Camera name → (view key → file), from any of the folder layouts (module docs).
/// `camera` names the camera of a flat one-camera folder.
fn discover(
    dir: &Path,
    camera: Option<&str>,
) -> anyhow::Result<BTreeMap<String, BTreeMap<String, PathBuf>>> {
    let entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the image folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    let stem_of = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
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
                views.insert(stem_of(&p), p);
            }
        }
        if !views.is_empty() {
            cams.insert(name, views);
        }
    }
    let several = |cams: &BTreeMap<String, BTreeMap<String, PathBuf>>| {
        let names: Vec<&str> = cams.keys().map(|k| k.as_str()).collect();
        anyhow::anyhow!(
            "--camera names the camera of a flat one-camera folder, but {} holds several cameras ({}); use --cameras to choose and order them",
            dir.display(),
            names.join(", ")
        )
    };
    if !cams.is_empty() {
        if camera.is_some() {
            return Err(several(&cams));
        }
        return Ok(cams);
    }
    let files: Vec<&PathBuf> = entries.iter().filter(|p| is_image(p)).collect();
    if files.is_empty() {
        bail!(
            "{}: no images (.jpg/.png) and no camera sub-folders with images",
            dir.display()
        );
    }
    // `left01.jpg`, `right01.jpg`: camera prefix + view number, two or more prefixes.
    let mut prefixed: BTreeMap<String, BTreeMap<String, PathBuf>> = BTreeMap::new();
    let mut all_prefixed = true;
    for p in &files {
        let stem = stem_of(p);
        let split = stem.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        let (prefix, num) = stem.split_at(split);
        let prefix = prefix.trim_end_matches(['_', '-', '.']);
        if prefix.is_empty() || num.is_empty() {
            all_prefixed = false;
            break;
        }
        prefixed
            .entry(prefix.to_string())
            .or_default()
            .insert(num.to_string(), (*p).clone());
    }
    // Cameras of one rig share view numbers; prefixes that share none (IMG_0001.jpg,
    // DSC_0002.jpg) are one camera's differently named files.
    let shared = prefixed.values().enumerate().any(|(i, a)| {
        prefixed
            .values()
            .skip(i + 1)
            .any(|b| a.keys().any(|k| b.contains_key(k)))
    });
    if all_prefixed && prefixed.len() >= 2 && shared {
        if camera.is_some() {
            return Err(several(&prefixed));
        }
        return Ok(prefixed);
    }
    // A flat folder of one camera's images.
    let name = match camera {
        Some(n) => n.to_string(),
        None => std::fs::canonicalize(dir)
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| "camera".to_string()),
    };
    let views = files.iter().map(|p| (stem_of(p), (*p).clone())).collect();
    cams.insert(name, views);
    Ok(cams)
}

/// The innermost cause of an error (the decoder's words), without the outer context.
fn root_cause(e: &anyhow::Error) -> String {
    e.chain()
        .last()
        .map(|c| c.to_string())
        .unwrap_or_else(|| e.to_string())
}

/// Writes `bytes` to `path` atomically; an error names `path` (not the temporary file
/// the atomic write goes through).
fn write_file(path: &Path, bytes: &[u8], what: &str) -> anyhow::Result<()> {
    kestrel_io::write_atomic(path, bytes).map_err(|e| match e {
        kestrel_io::IoError::Fs { source, .. } => {
            anyhow::anyhow!("{}: cannot write the {what}: {source}", path.display())
        }
        other => anyhow::anyhow!("{}: cannot write the {what}: {other}", path.display()),
    })
}

/// Fails early when `path`'s folder does not exist or `path` is a folder.
fn check_writable(path: &Path, flag: &str) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!(
            "{flag} {}: is a folder; expected a file path",
            path.display()
        );
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        bail!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            parent.display()
        );
    }
    Ok(())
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
    let mut known: BTreeMap<String, KnownIntrinsics> = BTreeMap::new();
    for spec in &a.intrinsics {
        let Some((name, file)) = spec.split_once('=') else {
            bail!("--intrinsics `{spec}`: expected NAME=FILE");
        };
        let path = PathBuf::from(file);
        let yaml = read_camera_yaml(&path)?;
        known.insert(
            name.to_string(),
            KnownIntrinsics {
                intrinsics: yaml.intrinsics,
                source: path.display().to_string(),
            },
        );
    }
    if let Some(out) = &a.out {
        check_writable(out, "--out")?;
    }
    let mut found = discover(&dir, a.camera.as_deref())?;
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
    let opts = SessionOptions {
        board: board_text,
        refine_jointly: a.refine_jointly,
        lm: LmParams::default(),
    };
    let params = DetectParams::default();
    let mut cams: Vec<CameraResult> = Vec::new();
    for name in &order {
        let mut views = CameraViews::new(name.as_str());
        for (key, file) in found.remove(name).unwrap_or_default() {
            let img = match load_gray(&file) {
                Ok(img) => img,
                Err(e) => {
                    let reason = format!("cannot read the image: {}", root_cause(&e));
                    eprintln!("{:<28} skipped: {reason}", file_name(&file));
                    views.push_unreadable(key, file, reason);
                    continue;
                }
            };
            let corners = find_chessboard(&img, board, &params).map_err(|e| e.to_string());
            let line = match &corners {
                Ok(_) => "found".to_string(),
                Err(e) => format!("rejected: {e}"),
            };
            let (w, h) = (img.width as u32, img.height as u32);
            views.push_image(key, file.clone(), w, h, corners)?;
            eprintln!("{:<28} {line}", file_name(&file));
        }
        cams.push(calibrate_views(views, known.get(name), &obj, &opts)?);
    }

    // Per-view table.
    for c in &cams {
        eprintln!(
            "\ncamera {:?} ({}×{}, {})",
            c.name, c.width, c.height, c.source
        );
        eprintln!("  {:<24} {:>6} {:>9}", "view", "found", "rms_px");
        for v in &c.views {
            eprintln!(
                "  {:<24} {:>6} {:>9}",
                file_name(&v.file),
                if v.corners.is_ok() { "yes" } else { "no" },
                v.rms_px
                    .map(|r| format!("{r:.3}"))
                    .unwrap_or_else(|| "-".into())
            );
        }
        if let Some(k) = &c.calibration {
            let i = &k.intrinsics;
            let s = &k.intrinsics_std;
            let d = &i.distortion;
            eprintln!(
                "  rms {:.3} px; fx {:.2}±{:.2} fy {:.2}±{:.2} cx {:.2}±{:.2} cy {:.2}±{:.2} (±1σ from the residuals)",
                k.rms_px, i.fx, s[0], i.fy, s[1], i.cx, s[2], i.cy, s[3]
            );
            eprintln!(
                "  distortion k1 {:.5}±{:.5} k2 {:.5}±{:.5} p1 {:.6}±{:.6} p2 {:.6}±{:.6} k3 {:.5}±{:.5}",
                d[0], s[4], d[1], s[5], d[2], s[6], d[3], s[7], d[4], s[8]
            );
        }
        if let Some((_, q)) = &c.quality {
            eprintln!(
                "  corners cover {:.0} % of the image; largest board tilt {:.0}°",
                q.coverage_pct, q.max_tilt_deg
            );
            for w in &q.warnings {
                eprintln!("  warning: {w}");
            }
            for a in &q.advice {
                eprintln!("  advice: {a}");
            }
        }
    }

    // Extrinsics.
    let session = Session::new(cams, &obj, &opts)?;
    let mut stereo_json = Vec::new();
    let mut rejected_json: Vec<Value> = Vec::new();
    if let Some(st) = &session.stereo {
        for r in &st.rejected {
            eprintln!("warning: {}", r.message());
            rejected_json.push(json!({
                "view": r.view,
                "camera": r.camera_name,
                "file": r.file,
                "reference_file": r.reference_file,
                "transfer_rms_px": r.transfer_rms_px,
            }));
        }
        eprintln!(
            "\nrig: {} multi-camera views, rms {:.3} px",
            st.views, st.rms_px
        );
        for p in &st.pairs {
            let r = p.cam_from_ref.rotation.to_rotation_matrix().into_inner();
            let t = p.cam_from_ref.translation.vector;
            eprintln!(
                "  {} from {}: rms {:.3} px (this camera {:.3} px), T = [{:.5}, {:.5}, {:.5}] m (|T| {:.5} m), rotation {:.3}°",
                p.name,
                p.reference,
                p.rms_px,
                p.camera_rms_px,
                t.x,
                t.y,
                t.z,
                p.baseline_m,
                p.cam_from_ref.rotation.angle().to_degrees()
            );
            stereo_json.push(json!({
                "name": p.name,
                "reference": p.reference,
                "views_used": p.views_used,
                "rms_px": p.rms_px,
                "camera_rms_px": p.camera_rms_px,
                "rig_rms_px": p.rig_rms_px,
                "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
                "translation": [t.x, t.y, t.z],
                "baseline_m": p.baseline_m,
                "std_rotation_rad": p.std_rotation_rad,
                "std_translation_m": p.std_translation_m,
            }));
        }
    }
    let (rig, cams) = (&session.rig, &session.cameras);
    let text = kestrel_config::rig_to_toml(rig);
    // Check that what we write reads back.
    kestrel_config::parse_rig(&text, "generated rig")
        .context("internal: the generated rig does not parse")?;
    if let Some(out) = &a.out {
        write_file(out, text.as_bytes(), "rig")?;
        eprintln!("\nwrote {}", out.display());
    } else {
        eprintln!("\nno --out given: the rig was not written (add --out rig.toml to keep it)");
    }
    let mut notes = Vec::new();
    if cams.len() == 1 {
        let n = "one camera calibrated (intrinsics only): `kestrel track` needs a rig of two or more cameras; calibrate them together (one sub-folder per camera) to get the extrinsics".to_string();
        eprintln!("note: {n}");
        notes.push(n);
    }
    if let Some(dir) = &a.report {
        write_report(dir, cams)?;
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
            write_file(&p, body.as_bytes(), "camera YAML")?;
            eprintln!("wrote {}", p.display());
        }
    }
    if a.json {
        let cameras: Vec<Value> = cams
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let k = &rig.cameras[i].intrinsics;
                json!({
                    "name": c.name,
                    "width": c.width,
                    "height": c.height,
                    "intrinsics_source": c.source,
                    "views_total": c.views.len(),
                    "views_found": c.views_found(),
                    "views_used": c.views_used(),
                    "rms_px": c.calibration.as_ref().map(|k| k.rms_px),
                    "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                    "distortion": k.distortion,
                    "std": c.calibration.as_ref().map(|k| json!({
                        "fx": k.intrinsics_std[0], "fy": k.intrinsics_std[1],
                        "cx": k.intrinsics_std[2], "cy": k.intrinsics_std[3],
                        "distortion": &k.intrinsics_std[4..],
                        "k1": k.intrinsics_std[4], "k2": k.intrinsics_std[5],
                        "p1": k.intrinsics_std[6], "p2": k.intrinsics_std[7],
                        "k3": k.intrinsics_std[8],
                    })),
                    "coverage_pct": c.quality.as_ref().map(|q| q.1.coverage_pct),
                    "max_tilt_deg": c.quality.as_ref().map(|q| q.1.max_tilt_deg),
                    "warnings": c.quality.as_ref().map(|q| q.1.warnings.clone()).unwrap_or_default(),
                    "advice": c.quality.as_ref().map(|q| q.1.advice.clone()).unwrap_or_default(),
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
            "rejected_views": rejected_json,
            "notes": notes,
            "out": a.out.as_ref().map(|p| p.display().to_string()),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}

/// The quality report of `--report DIR`: per calibrated camera a coverage map PNG and
/// the per-view residuals as CSV.
fn write_report(dir: &Path, cams: &[CameraResult]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for c in cams {
        let p = dir.join(format!("{}_views.csv", c.name));
        write_file(&p, views_csv(c).as_bytes(), "per-view residuals")?;
        eprintln!("wrote {}", p.display());
        let Some((cov, _)) = &c.quality else { continue };
        let png = png(coverage_map(cov, &c.found_corners()))?;
        let p = dir.join(format!("{}_coverage.png", c.name));
        write_file(&p, &png, "coverage map")?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// Encodes a coverage map as PNG.
fn png(map: RgbMap) -> anyhow::Result<Vec<u8>> {
    let img = image::RgbImage::from_raw(map.width, map.height, map.rgb)
        .context("internal: the coverage map's pixels do not fill its size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .context("internal: cannot encode the coverage map")?;
    Ok(out.into_inner())
}

fn run_origin(a: OriginArgs) -> anyhow::Result<()> {
    use kestrel_pipeline::{PoseCollector, estimate_origin};
    use kestrel_track::{GroundStation, StationConfig};
    let mut rig = kestrel_io::read_rig(&a.rig)?;
    let body = kestrel_io::read_body(&a.body)?;
    let out = a.out.clone().unwrap_or_else(|| a.rig.clone());
    let folder = kestrel_io::FrameFolder::open(&a.frames, &rig, a.fps)?;
    let frame_count = folder.frame_count;
    let mut station = GroundStation::new(&rig, &body, StationConfig::default())
        .with_context(|| format!("{}: cannot track with this rig", a.rig.display()))?;
    let mut source = kestrel_io::FolderSource::new(folder, &rig);
    let mut poses = PoseCollector::default();
    let summary = kestrel_pipeline::run(
        &mut source,
        &mut station,
        &mut [&mut poses],
        &mut kestrel_track::NoClock,
        &std::sync::atomic::AtomicBool::new(false),
        &mut |_| {},
    )?;
    let m = estimate_origin(&poses.ref_from_body, &summary, a.max_spread_mm * 1e-3)
        .with_context(|| format!("{}", a.frames.display()))?;
    let origin = m.mean;
    rig.ref_from_world = Some(origin);
    kestrel_io::write_atomic(&out, kestrel_config::rig_to_toml(&rig).as_bytes())?;
    let t = origin.translation.vector;
    let r = origin.rotation.to_rotation_matrix().into_inner();
    eprintln!(
        "world origin from {} of {} frames: position [{:.4}, {:.4}, {:.4}] m in camera 0, spread {:.2} mm / {:.3}°; wrote {}",
        poses.ref_from_body.len(),
        frame_count,
        t.x,
        t.y,
        t.z,
        m.max_offset_m * 1e3,
        m.max_angle_rad.to_degrees(),
        out.display()
    );
    if a.json {
        let doc = json!({
            "frames": frame_count,
            "valid_poses": poses.ref_from_body.len(),
            "ref_from_world": {
                "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
                "translation": [t.x, t.y, t.z],
            },
            "spread_mm": m.max_offset_m * 1e3,
            "spread_deg": m.max_angle_rad.to_degrees(),
            "out": out.display().to_string(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    Ok(())
}
