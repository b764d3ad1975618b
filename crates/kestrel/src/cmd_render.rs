//! `kestrel render`: the synthetic camera. Draws the body's markers as glowing spheres
//! for each pose of a list, through every rig camera, and writes a frame folder plus
//! `truth.jsonl` (what was drawn).

use crate::report::progress;
use anyhow::Context;
use kestrel_geometry::interpolate_pose;
use kestrel_io::{read_pose_list, to_line, write_png};
use kestrel_sim::recording::truth_line;
use kestrel_sim::render::{
    CameraPreset, Distractor, Glow, MarkerRenderer, SensorNoise, VehicleModel,
};
use kestrel_types::{ns_from_s, rng::Rng, s_from_ns};
use nalgebra::Isometry3;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `kestrel render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The rig file (cameras).
    #[arg(long)]
    pub rig: PathBuf,
    /// The body file (markers).
    #[arg(long)]
    pub body: PathBuf,
    /// A JSON list of `{"position_m": [..], "rotation": [[..],[..],[..]]}` (ref_from_body,
    /// camera-0 frame), one per frame.
    #[arg(long)]
    pub poses: PathBuf,
    /// Output frame folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Frame rate: frame i is captured at i / fps seconds.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub fps: f64,
    /// Seed for noise and clutter (same seed → identical frames).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = crate::numeric::seed)]
    pub seed: u64,
    /// Camera model: `webcam` (glow, saturation, Bayer, vignetting, MJPEG) or `ideal`
    /// (exact anti-aliased spheres with Gaussian noise); the flags below adjust it.
    #[arg(long, default_value = "webcam")]
    pub camera_model: CameraPreset,
    /// Gaussian read noise, DN (default: the model's; the webcam's is on the linear raw
    /// scale); shot noise is added on top unless --no-noise.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::non_negative)]
    pub noise_dn: Option<f64>,
    /// Webcam: MJPEG quality 1..=100, 0 = uncompressed (default: the model's, 80).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::jpeg_quality)]
    pub jpeg_quality: Option<u8>,
    /// Webcam: LED halo flux as a fraction of the disc's (default: the model's, 0.25).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::non_negative)]
    pub glow: Option<f64>,
    /// Webcam: exposure × analogue gain relative to the body's colours (default 1.5;
    /// 3 gives white LED cores).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub exposure_gain: Option<f64>,
    /// Webcam: no Bayer mosaic / demosaicing.
    #[arg(long)]
    pub no_bayer: bool,
    /// No sensor noise at all.
    #[arg(long)]
    pub no_noise: bool,
    /// Gaussian lens blur σ, pixels (default: the model's: ideal 0, webcam 0.5).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::non_negative)]
    pub blur_px: Option<f64>,
    /// Number of similar-coloured distractors (posters, lamps, specks) in the background.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = crate::numeric::count)]
    pub clutter: usize,
    /// Do not draw the vehicle's booms, motors and hub (no self-occlusion).
    #[arg(long)]
    pub no_vehicle: bool,
    /// Motion blur: sub-exposure samples, poses interpolated towards the neighbouring
    /// frames (1 = none; default: the model's: ideal 1, webcam 3).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::count_at_least_one)]
    pub motion_blur_samples: Option<u32>,
    /// Exposure time, seconds (only matters with motion blur; default 0.01).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub exposure_s: Option<f64>,
    /// Replace the frames of an earlier render in `--out` (only files a render writes are
    /// removed; anything else there is an error).
    #[arg(long)]
    pub force: bool,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Makes `out` ready for a render: created when missing; an empty folder is used as it
/// is; a non-empty one is refused unless `force`, which removes what an earlier render
/// wrote there (camera sub-folders of PNGs, `truth.jsonl`, `timestamps.csv`) and refuses
/// to touch anything else.
fn prepare_out(out: &Path, camera_names: &[String], force: bool) -> anyhow::Result<()> {
    if !out.exists() {
        return std::fs::create_dir_all(out)
            .with_context(|| format!("{}: cannot create", out.display()));
    }
    anyhow::ensure!(
        out.is_dir(),
        "--out {}: exists and is not a folder",
        out.display()
    );
    let read = |d: &Path| -> anyhow::Result<Vec<PathBuf>> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(d).with_context(|| format!("{}: cannot read", d.display()))? {
            v.push(
                e.with_context(|| format!("{}: cannot read", d.display()))?
                    .path(),
            );
        }
        v.sort();
        Ok(v)
    };
    let entries = read(out)?;
    if entries.is_empty() {
        return Ok(());
    }
    anyhow::ensure!(
        force,
        "--out {}: the folder is not empty (an earlier render? its old frames would mix with \
         the new ones); choose an empty folder or pass --force to replace that render",
        out.display()
    );
    // Check everything first, delete only when all of it is a render's output.
    let mut files = Vec::new();
    let mut dirs = Vec::new();
    for e in &entries {
        let name = e
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if e.is_dir() && camera_names.contains(&name) {
            for f in read(e)? {
                let png = f.extension().is_some_and(|x| x == "png");
                anyhow::ensure!(
                    png && f.is_file(),
                    "--out {} --force: {} is not a rendered frame; not removing it \
                     (choose another folder)",
                    out.display(),
                    f.display()
                );
                files.push(f);
            }
            dirs.push(e.clone());
        } else if e.is_file() && (name == "truth.jsonl" || name == "timestamps.csv") {
            files.push(e.clone());
        } else {
            anyhow::bail!(
                "--out {} --force: {} was not written by a render of this rig; not removing \
                 it (choose another folder)",
                out.display(),
                e.display()
            );
        }
    }
    for f in files {
        std::fs::remove_file(&f).with_context(|| format!("{}: cannot remove", f.display()))?;
    }
    for d in dirs {
        std::fs::remove_dir(&d).with_context(|| format!("{}: cannot remove", d.display()))?;
    }
    Ok(())
}

/// Runs `kestrel render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = kestrel_io::read_rig(&args.rig)?;
    let body = kestrel_io::read_body(&args.body)?;
    let poses = read_pose_list(&args.poses)?;
    anyhow::ensure!(
        !poses.is_empty(),
        "{}: the pose list is empty",
        args.poses.display()
    );
    anyhow::ensure!(
        args.fps.is_finite() && args.fps > 0.0,
        "--fps {}: expected a positive frame rate",
        args.fps
    );
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    let mut renderers = Vec::new();
    for (i, cam) in rig.cameras.iter().enumerate() {
        let mut clutter_rng = Rng::derive(args.seed, 1000 + i as u64);
        let base = args.camera_model.config();
        let mut webcam = base.webcam.clone();
        if let Some(m) = &mut webcam {
            if let Some(q) = args.jpeg_quality {
                m.jpeg_quality = (q > 0).then_some(q);
            }
            if let Some(f) = args.glow {
                m.glow = Glow {
                    fraction: f,
                    ..m.glow
                };
            }
            if let Some(g) = args.exposure_gain {
                m.exposure_gain = g;
            }
            if args.no_bayer {
                m.bayer = false;
            }
        } else if args.jpeg_quality.is_some()
            || args.glow.is_some()
            || args.exposure_gain.is_some()
            || args.no_bayer
        {
            anyhow::bail!(
                "--jpeg-quality, --glow, --exposure-gain and --no-bayer need --camera-model webcam"
            );
        }
        let config = kestrel_sim::render::RenderConfig {
            exposure_s: args.exposure_s.unwrap_or(base.exposure_s),
            motion_blur_samples: args
                .motion_blur_samples
                .unwrap_or(base.motion_blur_samples)
                .max(1),
            noise: if args.no_noise {
                SensorNoise::none()
            } else {
                SensorNoise {
                    read_noise_dn: args.noise_dn.unwrap_or(base.noise.read_noise_dn),
                    ..base.noise
                }
            },
            blur_sigma_px: args.blur_px.unwrap_or(base.blur_sigma_px),
            webcam,
            distractors: Distractor::random_clutter(
                &mut clutter_rng,
                cam.intrinsics.width,
                cam.intrinsics.height,
                &colours,
                args.clutter,
            ),
            vehicle: if args.no_vehicle {
                VehicleModel::None
            } else {
                VehicleModel::Hummingbird
            },
            camera_index: i,
            ..base
        };
        let offsets = config.sub_exposure_offsets_s();
        let r = MarkerRenderer::new(cam, &body, config)
            .with_context(|| format!("camera {:?}", cam.name))?;
        renderers.push((r, offsets, Rng::derive(args.seed, i as u64)));
    }
    // Everything is checked: only now touch the output folder.
    let names: Vec<String> = rig.cameras.iter().map(|c| c.name.clone()).collect();
    let marker_names: Vec<String> = body.markers.iter().map(|m| m.name.clone()).collect();
    prepare_out(&args.out, &names, args.force)?;

    let mut truth_out = std::io::BufWriter::new(
        std::fs::File::create(args.out.join("truth.jsonl"))
            .with_context(|| format!("{}: cannot create truth.jsonl", args.out.display()))?,
    );
    let mut ts = String::from("frame,t_s\n");
    // The list on a time axis in frames: frame i's pose at t = i.
    let by_frame: Vec<(f64, Isometry3<f64>)> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| (k as f64, *p))
        .collect();
    let start = Instant::now();
    for (i, pose) in poses.iter().enumerate() {
        let t_ns = ns_from_s(i as f64 / args.fps);
        ts.push_str(&format!("{i},{:.9}\n", s_from_ns(t_ns)));
        // Each camera renders and writes its frame on its own thread (each has its own
        // noise stream, so the frames are those of one camera after the other).
        let jobs: Vec<_> = rig.cameras.iter().zip(renderers.iter_mut()).collect();
        let truths = kestrel_sim::runner::side_by_side(jobs, |(cam, (renderer, offsets, rng))| {
            let exposure: Vec<Isometry3<f64>> = offsets
                .iter()
                .filter_map(|&o| interpolate_pose(&by_frame, i as f64 + o * args.fps))
                .collect();
            let (frame, truth) = renderer
                .render(&exposure, rng, t_ns, i as u64)
                .with_context(|| format!("frame {i}, camera {:?}", cam.name))?;
            write_png(
                &args.out.join(&cam.name).join(format!("{i:06}.png")),
                &frame,
            )?;
            anyhow::Ok(truth)
        })
        .into_iter()
        .collect::<anyhow::Result<Vec<_>>>()?;
        let line = truth_line(i, t_ns, pose, &names, &marker_names, &truths);
        writeln!(truth_out, "{}", to_line(&line)).context("writing truth.jsonl")?;
        progress(i + 1, poses.len(), start, "frames rendered");
    }
    truth_out.flush().context("writing truth.jsonl")?;
    kestrel_io::write_atomic(&args.out.join("timestamps.csv"), ts.as_bytes())?;
    let wall_s = start.elapsed().as_secs_f64();
    if args.json {
        let summary = json!({
            "frames": poses.len(),
            "cameras": rig.cameras.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
            "out": args.out.display().to_string(),
            "wall_s": wall_s,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprintln!(
            "rendered {} frames × {} cameras into {} ({:.2} s)",
            poses.len(),
            rig.cameras.len(),
            args.out.display(),
            wall_s
        );
    }
    Ok(())
}
