//! `kestrel track`: the tracking pipeline over a frame folder → `poses.jsonl`.

use crate::report::{StageTimer, progress};
use anyhow::Context;
use kestrel_io::{FrameFolder, MarkerLine, PoseLine, rows, to_line};
use kestrel_track::{FrameOfReference, Tracker, TrackerConfig, WorldFrame, blob_of};
use kestrel_types::{Frame, ImageView, s_from_ns, yaw_pitch_roll};
use serde_json::json;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `kestrel track`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The rig file (cameras).
    #[arg(long)]
    pub rig: PathBuf,
    /// The body file (markers).
    #[arg(long)]
    pub body: PathBuf,
    /// The frame folder: `DIR/<camera>/<index:06>.png` (+ optional `timestamps.csv`).
    #[arg(long)]
    pub frames: PathBuf,
    /// Where to write one JSON line per frame.
    #[arg(long)]
    pub out: PathBuf,
    /// Frame rate used for frame times when the folder has no timestamps.csv.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub fps: f64,
    /// Report poses relative to camera 0 or to the world frame (the vehicle's start pose:
    /// the rig's stored origin, else the first valid pose).
    #[arg(long, value_enum, default_value_t = Reference::Camera)]
    pub frame_of_reference: Reference,
    /// Largest reprojection residual a correct marker correspondence may have, pixels
    /// (raise it for a rig whose calibration is rough).
    #[arg(long, default_value_t = kestrel_geometry::TriangulationConfig::default().max_residual_px, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub max_residual_px: f64,
    /// Print the summary as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--frame-of-reference` values.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Reference {
    /// Camera 0 of the rig.
    Camera,
    /// The vehicle's start pose (paper eqs. 15–16).
    World,
}

/// Runs `kestrel track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = kestrel_io::read_rig(&args.rig)?;
    let body = kestrel_io::read_body(&args.body)?;
    let folder = FrameFolder::open(&args.frames, &rig, args.fps)?;
    anyhow::ensure!(
        args.max_residual_px.is_finite() && args.max_residual_px > 0.0,
        "--max-residual-px {}: expected a positive number of pixels",
        args.max_residual_px
    );
    let mut config = TrackerConfig::default();
    config.triangulation.max_residual_px = args.max_residual_px;
    let mut tracker = Tracker::new(&rig, &body, config)
        .with_context(|| format!("{}: cannot track with this rig", args.rig.display()))?;
    let mode = match args.frame_of_reference {
        Reference::Camera => FrameOfReference::Camera,
        Reference::World => FrameOfReference::World,
    };
    let mut world = WorldFrame::new(mode, rig.ref_from_world);
    let cam_names = tracker.camera_names().to_vec();
    let marker_names = tracker.marker_names().to_vec();

    let mut out = std::io::BufWriter::new(
        std::fs::File::create(&args.out)
            .with_context(|| format!("{}: cannot create", args.out.display()))?,
    );
    let mut timer = StageTimer::new(&["load", "detect", "triangulate", "pose"]);
    // Frames whose predicted search gave no pose and were searched again in full.
    let mut full_searches = 0usize;
    let mut valid = 0usize;
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let mut found = vec![vec![0usize; marker_names.len()]; cam_names.len()];
    let mut recovered = vec![0usize; cam_names.len()];
    let start = Instant::now();
    // Frames where at least one camera's image could be read; the first read error.
    let mut frames_read = 0usize;
    let mut first_image_error: Option<String> = None;

    for index in 0..folder.frame_count {
        let t_ns = folder.t_ns[index];
        let t0 = Instant::now();
        let mut frames: Vec<Option<Frame>> = Vec::with_capacity(cam_names.len());
        let mut image_errors: Vec<String> = Vec::new();
        // The cause of each unusable image without its path, for the summary.
        let mut image_reasons: Vec<String> = Vec::new();
        for (cam, spec) in rig.cameras.iter().enumerate() {
            match folder.load(cam, index, spec.intrinsics.width, spec.intrinsics.height) {
                Ok(f) => frames.push(Some(f)),
                Err(e) => {
                    image_reasons.push(format!(
                        "camera {:?}: {}",
                        cam_names[cam],
                        image_error_kind(&e)
                    ));
                    image_errors.push(e.to_string());
                    frames.push(None);
                }
            }
        }
        if frames.iter().any(Option::is_some) {
            frames_read += 1;
        } else if first_image_error.is_none() {
            first_image_error = image_errors.first().cloned();
        }
        timer.add("load", t0.elapsed());
        let views: Vec<Option<ImageView<'_>>> =
            frames.iter().map(|f| f.as_ref().map(Frame::view)).collect();

        // One pass of the three stages (the predicted search, or a full one), timed.
        let (mut d_detect, mut d_tri, mut d_pose) = Default::default();
        let mut pass = |tracker: &mut Tracker, full: bool| -> anyhow::Result<_> {
            let t1 = Instant::now();
            let detections = if full {
                tracker.detect_full(t_ns, &views)?
            } else {
                tracker.detect(t_ns, &views)?
            };
            d_detect += t1.elapsed();
            let t2 = Instant::now();
            let mut tri = tracker.triangulate(&detections);
            d_tri += t2.elapsed();
            let t3 = Instant::now();
            let pose = tracker.solve_pose(t_ns, &mut tri);
            d_pose += t3.elapsed();
            Ok((detections, tri, pose))
        };
        let (mut detections, mut tri, mut pose) = pass(&mut tracker, false)?;
        if pose.is_err() && tracker.used_prediction() {
            // The prediction found no pose: search this frame again in full.
            (detections, tri, pose) = pass(&mut tracker, true)?;
            full_searches += 1;
        }
        // A pose from a full search: look again where it puts the markers it did not use.
        let t4 = Instant::now();
        if tracker.refine_with_pose(t_ns, &views, &mut detections, &mut tri, &mut pose) {
            d_detect += t4.elapsed();
        }
        timer.add("detect", d_detect);
        timer.add("triangulate", d_tri);
        timer.add("pose", d_pose);

        // Per-marker report.
        let mut markers: BTreeMap<String, MarkerLine> = BTreeMap::new();
        for (cam, d) in detections.iter().enumerate() {
            match d {
                Ok(d) => {
                    for b in &d.blobs {
                        found[cam][b.marker] += 1;
                        recovered[cam] += usize::from(b.recovered);
                    }
                }
                Err(e) if frames[cam].is_some() => {
                    image_reasons.push(format!("camera {:?}: {e}", cam_names[cam]));
                    image_errors.push(format!("camera {:?}: {e}", cam_names[cam]))
                }
                Err(_) => {}
            }
        }
        for (k, name) in marker_names.iter().enumerate() {
            // Pixels: those the marker was triangulated from, else what each camera chose.
            let mut pixels = BTreeMap::new();
            match tri.pixels(k) {
                Some(used) => {
                    for (cam, b) in used {
                        pixels.insert(cam_names[*cam].clone(), [b.center_px.x, b.center_px.y]);
                    }
                }
                None => {
                    for (cam, d) in detections.iter().enumerate() {
                        if let Ok(d) = d
                            && let Some(b) = blob_of(d, k)
                        {
                            pixels.insert(cam_names[cam].clone(), [b.center_px.x, b.center_px.y]);
                        }
                    }
                }
            }
            let m3 = tri.markers.iter().find(|m| m.marker == k);
            let why: Vec<&str> = tri
                .rejected
                .iter()
                .filter(|r| r.marker == k)
                .map(|r| r.reason.as_str())
                .collect();
            if pixels.is_empty() && m3.is_none() {
                continue;
            }
            markers.insert(
                name.clone(),
                MarkerLine {
                    position_m: None,
                    pixels,
                    rejected: (!why.is_empty()).then(|| why.join("; ")),
                },
            );
        }

        let mut line = PoseLine {
            frame: index,
            t_s: s_from_ns(t_ns),
            valid: false,
            frame_of_reference: mode.as_str().to_string(),
            position_m: None,
            rotation: None,
            yaw_pitch_roll_deg: None,
            markers_used: Vec::new(),
            markers,
            residual_m: None,
            reason: None,
        };
        match pose {
            Ok(p) => {
                valid += 1;
                let q = world.convert(&p.ref_from_body);
                let r = q.rotation.to_rotation_matrix().into_inner();
                let ypr = yaw_pitch_roll(&r);
                line.valid = true;
                line.position_m = Some(q.translation.vector.into());
                line.rotation = Some(rows(&r));
                line.yaw_pitch_roll_deg = Some(ypr.map(f64::to_degrees));
                line.markers_used = p
                    .markers_used
                    .iter()
                    .map(|&i| marker_names[i].clone())
                    .collect();
                line.residual_m = Some(p.residual_m);
            }
            Err(why) => {
                let mut reason = why.to_string();
                if !image_errors.is_empty() {
                    reason = format!("{}; {reason}", image_errors.join("; "));
                }
                // An unusable image is the cause, not the missing markers it implies.
                let key = if image_reasons.is_empty() {
                    why.to_string()
                } else {
                    image_reasons.join("; ")
                };
                *reasons.entry(key).or_default() += 1;
                line.reason = Some(reason);
            }
        }
        // Marker positions in the same frame of reference as the pose.
        for m in &tri.markers {
            if let Some(ml) = line.markers.get_mut(&marker_names[m.marker]) {
                let p = world.convert_point(&m.point_in_ref_m);
                ml.position_m = Some([p.x, p.y, p.z]);
            }
        }
        writeln!(out, "{}", to_line(&line))
            .with_context(|| format!("{}: write failed", args.out.display()))?;
        progress(index + 1, folder.frame_count, start, "frames");
    }
    out.flush()
        .with_context(|| format!("{}: write failed", args.out.display()))?;

    let wall_s = start.elapsed().as_secs_f64();
    let markers_found: BTreeMap<&str, BTreeMap<&str, usize>> = cam_names
        .iter()
        .enumerate()
        .map(|(c, cn)| {
            (
                cn.as_str(),
                marker_names
                    .iter()
                    .enumerate()
                    .map(|(k, mn)| (mn.as_str(), found[c][k]))
                    .collect(),
            )
        })
        .collect();
    let summary = json!({
        "frames": folder.frame_count,
        "valid_poses": valid,
        "invalid_poses": folder.frame_count - valid,
        "invalid_reasons": reasons,
        "frame_of_reference": mode.as_str(),
        "markers_found": markers_found,
        "recovered_blobs": cam_names.iter().zip(&recovered).map(|(n, r)| (n.clone(), *r)).collect::<BTreeMap<_, _>>(),
        "stage_ms": timer.summary_json(),
        "full_frame_retries": full_searches,
        "frames_read": frames_read,
        "wall_s": wall_s,
        "out": args.out.display().to_string(),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprintln!(
            "\ntracked {} frames: {} valid poses, {} invalid → {}",
            folder.frame_count,
            valid,
            folder.frame_count - valid,
            args.out.display()
        );
        for (r, n) in &reasons {
            eprintln!("  invalid ×{n}: {r}");
        }
        eprintln!("markers found (frames) per camera:");
        eprint!("  {:<10}", "camera");
        for m in &marker_names {
            eprint!("{m:>8}");
        }
        eprintln!();
        for (c, cn) in cam_names.iter().enumerate() {
            eprint!("  {cn:<10}");
            for n in &found[c] {
                eprint!("{n:>8}");
            }
            eprintln!();
        }
        eprintln!("{}", timer.table());
    }
    if frames_read == 0 {
        return Err(crate::report::Exit {
            code: crate::report::exit::NO_FRAME_READ,
            message: format!(
                "none of the {} frame(s) in {} could be read (first error: {}); {} lists every frame",
                folder.frame_count,
                args.frames.display(),
                first_image_error.as_deref().unwrap_or("unknown"),
                args.out.display()
            ),
        }
        .into());
    }
    Ok(())
}

/// What was wrong with an image, without its path (the path differs on every frame; the
/// summary counts causes).
fn image_error_kind(e: &kestrel_io::IoError) -> String {
    match e {
        kestrel_io::IoError::Fs { source, .. } => format!("cannot read the image file ({source})"),
        kestrel_io::IoError::Missing { what, .. } => format!("missing {what}"),
        kestrel_io::IoError::Format { message, .. } => message.clone(),
        other => other.to_string(),
    }
}
