//! `kestrel track`: the tracking pipeline over a frame folder → `poses.jsonl`. Wiring
//! only: the folder is a `FrameSource`, the loop and the summary are
//! `kestrel_pipeline`'s, the tracker is the `GroundStation`.

use crate::report::{WallClock, progress};
use anyhow::Context;
use kestrel_io::{FolderSource, FrameFolder};
use kestrel_pipeline::{PoseLineBuilder, PosesJsonl};
use kestrel_track::{FrameOfReference, GroundStation, StationConfig};
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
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
    let frame_count = folder.frame_count;
    let mut config = StationConfig {
        frame_of_reference: match args.frame_of_reference {
            Reference::Camera => FrameOfReference::Camera,
            Reference::World => FrameOfReference::World,
        },
        ..StationConfig::default()
    };
    config.tracker.triangulation.max_residual_px = args.max_residual_px;
    let mode = config.frame_of_reference;
    let mut station = GroundStation::new(&rig, &body, config)
        .with_context(|| format!("{}: cannot track with this rig", args.rig.display()))?;
    let mut source = FolderSource::new(folder, &rig);

    let file = std::fs::File::create(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let builder = PoseLineBuilder::new(
        station.tracker().camera_names(),
        station.tracker().marker_names(),
        mode,
    );
    let mut poses = PosesJsonl::new(
        &args.out.display().to_string(),
        builder,
        std::io::BufWriter::new(file),
    );
    let start = Instant::now();
    let mut clock = WallClock::new();
    let stop = AtomicBool::new(false);
    let summary = kestrel_pipeline::run(
        &mut source,
        &mut station,
        &mut [&mut poses],
        &mut clock,
        &stop,
        &mut |n| progress(n as usize, frame_count, start, "frames"),
    )?;
    let wall_s = start.elapsed().as_secs_f64();

    if args.json {
        let mut doc = summary.to_json();
        doc["frame_of_reference"] = json!(mode.as_str());
        doc["wall_s"] = json!(wall_s);
        doc["out"] = json!(args.out.display().to_string());
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        eprintln!(
            "\ntracked {} frames: {} valid poses, {} invalid → {}",
            summary.sets,
            summary.valid,
            summary.sets - summary.valid,
            args.out.display()
        );
        eprint!("{}", summary.table());
    }
    if summary.sets_with_an_image == 0 {
        return Err(crate::report::Exit {
            code: crate::report::exit::NO_FRAME_READ,
            message: format!(
                "none of the {} frame(s) in {} could be read (first error: {}); {} lists every frame",
                summary.sets,
                args.frames.display(),
                summary
                    .first_unreadable
                    .as_ref()
                    .map_or("unknown", |(_, why)| why.as_str()),
                args.out.display()
            ),
        }
        .into());
    }
    Ok(())
}
