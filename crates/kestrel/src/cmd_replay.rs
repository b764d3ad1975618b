//! `kestrel replay`: the same pipeline on a recording's frames (MCAP, written by
//! `track --record` or `track --live --record`), with the recorded rig and body unless
//! others are given; compares the new poses with the recorded ones bit for bit.

use crate::report::{WallClock, progress};
use anyhow::Context;
use kestrel_capture::{MjpegDecoder, MjpegOutput};
use kestrel_pipeline::{PoseLineBuilder, PosesJsonl, Sink};
use kestrel_record::{McapSource, RawKind, decode_compressed, read_recording};
use kestrel_track::{FrameOfReference, GroundStation, StationConfig};
use kestrel_types::PixelFormat;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `kestrel replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording (`.mcap`).
    pub file: PathBuf,
    /// Write one `poses.jsonl` line per frame set here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Track with this rig instead of the recorded one.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Track with this body instead of the recorded one.
    #[arg(long)]
    pub body: Option<PathBuf>,
    /// Report poses relative to camera 0 or to the world frame.
    #[arg(long, value_enum, default_value_t = crate::cmd_track::Reference::Camera)]
    pub frame_of_reference: crate::cmd_track::Reference,
    /// Send the poses to a vehicle over MAVLink 2, as `track --mavlink` does.
    #[arg(long, value_name = "URL", value_parser = crate::cmd_track::parse_mavlink_url)]
    pub mavlink: Option<kestrel_mavlink::LinkUrl>,
    /// With --mavlink: VISION_POSITION_ESTIMATE + VISION_SPEED_ESTIMATE instead of ODOMETRY.
    #[arg(long, requires = "mavlink")]
    pub mavlink_vision_position_estimate: bool,
    /// Print the summary as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// A recording as a frame source whose compressed frames decode to exactly the pixels
/// the live pipeline saw: MJPEG through the live decoder (`kestrel-capture`, standard
/// Huffman tables inserted), PNG through the frame folders' decoder.
pub fn replay_source(path: &Path) -> anyhow::Result<McapSource> {
    // One live decoder per camera: a set's frames decode side by side, as live.
    let source = McapSource::open(path)?.with_decoders(|| {
        let mut rgb = MjpegDecoder::new(MjpegOutput::Rgb8);
        let mut yuyv = MjpegDecoder::new(MjpegOutput::Yuyv);
        Box::new(move |kind, bytes, frame| match (kind, frame.format) {
            (RawKind::Mjpeg, PixelFormat::Yuyv) => Ok(yuyv.decode_into(bytes, frame, "replay")?),
            (RawKind::Mjpeg, _) => Ok(rgb.decode_into(bytes, frame, "replay")?),
            _ => decode_compressed(kind, bytes, frame, None),
        })
    });
    Ok(source)
}

/// Runs `kestrel replay`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut source = replay_source(&args.file)?;
    let name = args.file.display().to_string();
    let rig = match &args.rig {
        Some(p) => kestrel_io::read_rig(p)?,
        None => {
            let text = source.reader().rig_toml().with_context(|| {
                format!("{name}: the recording holds no rig; pass --rig rig.toml")
            })?;
            kestrel_config::parse_rig(text, &format!("{name} (recorded rig.toml)"))?
        }
    };
    let body = match &args.body {
        Some(p) => kestrel_io::read_body(p)?,
        None => {
            let text = source.reader().body_toml().with_context(|| {
                format!("{name}: the recording holds no body; pass --body body.toml")
            })?;
            kestrel_config::parse_body(text, &format!("{name} (recorded body.toml)"))?
        }
    };
    let mode = match args.frame_of_reference {
        crate::cmd_track::Reference::Camera => FrameOfReference::Camera,
        crate::cmd_track::Reference::World => FrameOfReference::World,
    };
    let config = StationConfig {
        frame_of_reference: mode,
        ..StationConfig::default()
    };
    let mut station = GroundStation::new(&rig, &body, config)
        .with_context(|| format!("{name}: cannot track with this rig"))?;
    let builder = PoseLineBuilder::new(
        station.tracker().camera_names(),
        station.tracker().marker_names(),
        mode,
    );
    let mut poses_out = match &args.out {
        Some(p) => Some(PosesJsonl::new(
            &p.display().to_string(),
            builder,
            std::io::BufWriter::new(
                std::fs::File::create(p)
                    .with_context(|| format!("{}: cannot create", p.display()))?,
            ),
        )),
        None => None,
    };
    let mut collector = PoseRecorder::default();
    let start = Instant::now();
    let stop = crate::cmd_live::stop_on_ctrl_c()?;
    let mut mavlink = match &args.mavlink {
        Some(url) => Some(crate::cmd_track::open_mavlink(
            url,
            args.mavlink_vision_position_estimate,
            false,
        )?),
        None => None,
    };
    let mut sinks: Vec<&mut dyn Sink> = Vec::new();
    if let Some(m) = mavlink.as_mut() {
        sinks.push(m);
    }
    sinks.push(&mut collector);
    if let Some(p) = poses_out.as_mut() {
        sinks.push(p);
    }
    let summary = kestrel_pipeline::run(
        &mut source,
        &mut station,
        &mut sinks,
        &mut WallClock::new(),
        stop,
        &mut |n| progress(n as usize, 0, start, "frame sets"),
    )?;
    if let Some(d) = source.reader().damage() {
        eprintln!("warning: {name}: {d} (replayed the complete part)");
    }
    // The recorded poses, set by set, against the replayed ones.
    let recorded = read_recording(&args.file)?;
    let (mut same, mut differ, mut first_diff) = (0usize, 0usize, None);
    for (i, new) in collector.poses.iter().enumerate() {
        let old = recorded.poses.iter().find(|p| p.set_index == new.set_index);
        let equal = old.is_some_and(|o| o == new);
        if equal {
            same += 1;
        } else {
            differ += 1;
            first_diff.get_or_insert(i);
        }
    }
    let compared = args.rig.is_none() && args.body.is_none();
    if args.json {
        let mut doc = summary.to_json();
        doc["recording"] = json!(name);
        doc["recorded_poses"] = json!(recorded.poses.len());
        doc["poses_identical"] = json!(same);
        doc["poses_different"] = json!(differ);
        doc["wall_s"] = json!(start.elapsed().as_secs_f64());
        if let Some(m) = &mavlink {
            doc["mavlink"] = crate::cmd_track::mavlink_json(m);
        }
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        eprintln!(
            "\nreplayed {} frame sets of {name}: {} valid poses; {same} identical to the recording, {differ} different",
            summary.sets, summary.valid
        );
        eprint!("{}", summary.table());
    }
    if compared && differ > 0 {
        anyhow::bail!(
            "{name}: {differ} replayed pose(s) differ from the recorded ones (first at set {}): \
             the pipeline is not the one that recorded it",
            first_diff.unwrap_or(0)
        );
    }
    Ok(())
}

/// Keeps the replayed poses as recording records, for the comparison.
#[derive(Default)]
struct PoseRecorder {
    poses: Vec<kestrel_record::PoseRecord>,
}

impl Sink for PoseRecorder {
    fn on_set(
        &mut self,
        set: &kestrel_types::FrameSet,
        out: &kestrel_track::StationOutput,
        _ctx: &kestrel_pipeline::SetContext<'_>,
    ) -> Result<(), kestrel_pipeline::PipelineError> {
        self.poses
            .push(kestrel_pipeline::pose_record(set.index, out));
        Ok(())
    }

    fn finish(&mut self) -> Result<(), kestrel_pipeline::PipelineError> {
        Ok(())
    }
}
