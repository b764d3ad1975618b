//! Live cameras: `kestrel cameras` (devices, modes, controls), the live source for
//! `kestrel track --live`, `kestrel capture` (frame folders from live cameras, for
//! `kestrel calibrate`), and Ctrl-C as the pipeline's stop flag. V4L2 needs the `v4l2`
//! cargo feature (`cargo build --release --features v4l2`; building it needs
//! `libclang-dev`); without it these commands say so.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static HANDLER: OnceLock<Result<(), String>> = OnceLock::new();

/// The stop flag, raised by Ctrl-C (the handler is installed once per process; a second
/// Ctrl-C while stopping exits at once).
pub fn stop_on_ctrl_c() -> anyhow::Result<&'static AtomicBool> {
    let installed = HANDLER.get_or_init(|| {
        ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\nstopping (Ctrl-C again to quit at once)…");
        })
        .map_err(|e| e.to_string())
    });
    match installed {
        Ok(()) => Ok(&STOP),
        Err(e) => anyhow::bail!("cannot install the Ctrl-C handler: {e}"),
    }
}

/// Live camera settings shared by `track --live` and `capture`.
#[derive(clap::Args, Debug, Clone)]
pub struct LiveArgs {
    /// Exposure time in milliseconds, set manually on every camera (the paper's trick:
    /// short, so that only the LEDs are bright); default: the cameras' own setting.
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub exposure_ms: Option<f64>,
    /// Analogue gain, set manually with `--exposure-ms` (device units, see `kestrel cameras`).
    #[arg(long, allow_negative_numbers = true)]
    pub gain: Option<i64>,
    /// White balance held fixed on every camera: a colour temperature in kelvin (e.g.
    /// 4600), or `lock` for the one each camera's auto balance is using now (printed, to
    /// pass next time). Default: the cameras' own setting (usually auto, which moves the
    /// marker colours as the scene changes: teach `kestrel colours` and track with the
    /// same fixed balance).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_fixed)]
    pub white_balance: Option<kestrel_capture::Fixed>,
    /// Focus held fixed on every camera: a value in the device's units (`kestrel
    /// cameras` lists the range), or `lock` for where each camera's auto focus is now
    /// (printed). Default: the cameras' own setting; a calibration holds only at the focus
    /// it was taken at, so calibrate and track with the same fixed focus.
    #[arg(long, allow_negative_numbers = true, value_parser = parse_fixed)]
    pub focus: Option<kestrel_capture::Fixed>,
    /// Capture format: mjpeg (default where offered: two uncompressed VGA streams do not
    /// fit one USB 2 bus) or yuyv.
    #[arg(long)]
    pub format: Option<String>,
    /// Frame rate to ask the cameras for (default: the fastest the mode offers).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::positive)]
    pub camera_fps: Option<f64>,
}

/// `--white-balance`, `--focus`: `lock` or a value (a whole number, ≥ 0).
fn parse_fixed(s: &str) -> Result<kestrel_capture::Fixed, String> {
    if s.eq_ignore_ascii_case("lock") {
        return Ok(kestrel_capture::Fixed::Lock);
    }
    match s.parse::<i64>() {
        Ok(v) if v >= 0 => Ok(kestrel_capture::Fixed::Value(v)),
        _ => Err(format!(
            "expected `lock` or a whole number (kelvin for the white balance, e.g. 4600; \
             the device's units for the focus), got `{s}`"
        )),
    }
}

/// Arguments of `kestrel cameras`.
#[derive(clap::Args, Debug)]
pub struct CamerasArgs {
    /// Print one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `kestrel capture`.
#[derive(clap::Args, Debug)]
pub struct CaptureArgs {
    /// The rig file: its cameras' `device` entries (`device = "/dev/video0"`) and sizes.
    #[arg(long)]
    pub rig: PathBuf,
    /// Output frame folder (`DIR/<camera>/<index:06>.png` + `timestamps.csv`); created,
    /// must be empty.
    #[arg(long)]
    pub out: PathBuf,
    /// Keep a set only when this chessboard (inner corners, e.g. 9x6) is found in every
    /// camera and has moved since the last kept set: the input `kestrel calibrate` wants.
    #[arg(long)]
    pub board: Option<String>,
    /// Stop after this many kept sets (default: until Ctrl-C).
    #[arg(long, allow_negative_numbers = true, value_parser = crate::numeric::count_at_least_one)]
    pub count: Option<u32>,
    /// Camera settings.
    #[command(flatten)]
    pub live: LiveArgs,
}

#[cfg(not(feature = "v4l2"))]
const NO_V4L2: &str = "this kestrel was built without V4L2 support: build it with \
     `cargo build --release --features v4l2` (needs libclang-dev: `apt-get install libclang-dev`)";

/// Runs `kestrel cameras`.
#[cfg(not(feature = "v4l2"))]
pub fn run_cameras(_args: CamerasArgs) -> anyhow::Result<()> {
    anyhow::bail!("{NO_V4L2}")
}

/// Runs `kestrel capture`.
#[cfg(not(feature = "v4l2"))]
pub fn run_capture(_args: CaptureArgs) -> anyhow::Result<()> {
    anyhow::bail!("{NO_V4L2}")
}

/// The live source for `track --live`.
#[cfg(not(feature = "v4l2"))]
pub fn open_live(_rig: &kestrel_types::Rig, _args: &LiveArgs) -> anyhow::Result<NoLive> {
    anyhow::bail!("{NO_V4L2}")
}

/// Stands in for the live source in a build without V4L2 (never constructed).
#[cfg(not(feature = "v4l2"))]
pub struct NoLive(std::convert::Infallible);

#[cfg(not(feature = "v4l2"))]
impl kestrel_types::FrameSource for NoLive {
    type Error = kestrel_capture::CaptureError;
    fn camera_count(&self) -> usize {
        match self.0 {}
    }
    fn next_set(
        &mut self,
        _set: &mut kestrel_types::FrameSet,
    ) -> Result<bool, kestrel_capture::CaptureError> {
        match self.0 {}
    }
}

#[cfg(not(feature = "v4l2"))]
impl NoLive {
    /// The capture status line.
    pub fn status(&self) -> String {
        match self.0 {}
    }
}

#[cfg(feature = "v4l2")]
pub use v4l2::{open_live, run_cameras, run_capture};

/// The live source `track --live` runs on.
#[cfg(feature = "v4l2")]
pub type LiveSource = v4l2::Live;
/// The live source `track --live` runs on (none in a build without V4L2).
#[cfg(not(feature = "v4l2"))]
pub type LiveSource = NoLive;

#[cfg(feature = "v4l2")]
mod v4l2 {
    use super::*;
    use anyhow::Context;
    use kestrel_capture::{
        Camera, CaptureFormat, CaptureThread, ControlId, Fixed, LiveSource, MonotonicClock,
        PairingConfig, V4l2Camera, auto_control_on, choose_mode, list_cameras, set_manual_exposure,
        set_manual_focus, set_manual_white_balance,
    };
    use kestrel_types::{FrameSource, Rig};

    /// The live source for `track --live`, with a status line.
    /// The rig's cameras, each read by its own capture thread (so every frame is stamped
    /// when it arrives), paired by capture time.
    pub struct Live(LiveSource<CaptureThread<V4l2Camera, MonotonicClock>, MonotonicClock>);

    impl FrameSource for Live {
        type Error = kestrel_capture::CaptureError;
        fn camera_count(&self) -> usize {
            self.0.camera_count()
        }
        fn next_set(
            &mut self,
            set: &mut kestrel_types::FrameSet,
        ) -> Result<bool, kestrel_capture::CaptureError> {
            self.0.next_set(set)
        }
        fn decode_ns(&self) -> Option<kestrel_types::TimeNs> {
            self.0.decode_ns()
        }
    }

    impl Live {
        /// The capture status line (FPS per camera, dropped, skew).
        pub fn status(&self) -> String {
            self.0.stats().to_string()
        }
    }

    /// Opens every rig camera at the rig's image size with the requested settings.
    pub fn open_live(rig: &Rig, args: &LiveArgs) -> anyhow::Result<Live> {
        let format = match args.format.as_deref() {
            None => None,
            Some("mjpeg") => Some(CaptureFormat::Mjpeg),
            Some("yuyv") => Some(CaptureFormat::Yuyv),
            Some(f) => anyhow::bail!("--format {f}: expected mjpeg or yuyv"),
        };
        let mut cams = Vec::new();
        for (i, spec) in rig.cameras.iter().enumerate() {
            let device = spec.device.as_deref().with_context(|| {
                format!(
                    "camera[{i}] ({:?}) has no `device` in the rig file (e.g. device = \"/dev/video0\"; \
                     `kestrel cameras` lists them)",
                    spec.name
                )
            })?;
            let mut c = V4l2Camera::open(device)?;
            let modes = c.modes()?;
            let mode = choose_mode(
                device,
                &modes,
                format,
                spec.intrinsics.width,
                spec.intrinsics.height,
                args.camera_fps,
            )?;
            c.set_mode(&mode)?;
            if let Some(ms) = args.exposure_ms {
                set_manual_exposure(&mut c, ms * 1e-3, args.gain)?;
            }
            hold_fixed_settings(&mut c, &spec.name, args)?;
            eprintln!("camera {:?}: {device} {mode}", spec.name);
            cams.push(CaptureThread::new(c, MonotonicClock));
        }
        Ok(Live(LiveSource::new(
            cams,
            MonotonicClock,
            PairingConfig::default(),
        )?))
    }

    /// `--white-balance` and `--focus` on one camera, each set value printed (to pass
    /// next time); a setting left to the camera whose automatic mode is on is warned
    /// about.
    fn hold_fixed_settings(c: &mut V4l2Camera, name: &str, args: &LiveArgs) -> anyhow::Result<()> {
        type Set = fn(&mut V4l2Camera, Fixed) -> Result<i64, kestrel_capture::CaptureError>;
        let settings: [(Option<Fixed>, ControlId, Set, &str, &str); 2] = [
            (
                args.white_balance,
                ControlId::AUTO_WHITE_BALANCE,
                set_manual_white_balance,
                "white balance",
                "the marker colours move when the scene changes, and colour boxes learned \
                 under one balance miss under another",
            ),
            (
                args.focus,
                ControlId::FOCUS_AUTO,
                set_manual_focus,
                "focus",
                "the focal length moves with the focus, and a calibration holds only at the \
                 focus it was taken at",
            ),
        ];
        for (fixed, auto, set, what, why) in settings {
            let flag = what.replace(' ', "-");
            match fixed {
                Some(f) => {
                    let v = set(c, f)?;
                    eprintln!("camera {name:?}: {what} {v}, auto off (--{flag} {v})");
                }
                None if auto_control_on(c, auto) => eprintln!(
                    "camera {name:?}: auto {what} is on: {why}; pass --{flag} lock (or a value) \
                     here and when capturing for `kestrel calibrate` and `kestrel colours`"
                ),
                None => {}
            }
        }
        Ok(())
    }

    /// Runs `kestrel cameras`.
    pub fn run_cameras(args: CamerasArgs) -> anyhow::Result<()> {
        let list = list_cameras();
        if args.json {
            let doc: Vec<serde_json::Value> = list
                .iter()
                .map(|c| {
                    serde_json::json!({
                        "device": c.info.path, "card": c.info.card, "driver": c.info.driver,
                        "bus": c.info.bus,
                        "error": c.error.as_ref().map(|e| e.to_string()),
                        "modes": c.modes.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
                        "controls": c.controls.iter().map(|k| k.to_string()).collect::<Vec<_>>(),
                    })
                })
                .collect();
            println!("{}", serde_json::to_string_pretty(&doc)?);
            return Ok(());
        }
        if list.is_empty() {
            eprintln!("no V4L2 capture devices (/dev/video*) found");
        }
        for c in &list {
            println!(
                "{}: {} ({}, {})",
                c.info.path, c.info.card, c.info.driver, c.info.bus
            );
            if let Some(e) = &c.error {
                println!("  cannot open: {e}");
                continue;
            }
            for m in &c.modes {
                println!("  mode {m}");
            }
            for k in &c.controls {
                println!("  control {k}");
            }
        }
        Ok(())
    }

    /// Runs `kestrel capture`.
    pub fn run_capture(args: CaptureArgs) -> anyhow::Result<()> {
        let rig = kestrel_io::read_rig(&args.rig)?;
        let board = match &args.board {
            Some(b) => Some(kestrel_calib::BoardSize::parse(b).context("--board")?),
            None => None,
        };
        super::capture_loop(&rig, &args, board, open_live(&rig, &args.live)?)
    }
}

/// Saves frame sets from `source` into `args.out` (the frame-folder contract): every
/// complete set, or with a board only the sets where it is found in every camera and
/// has moved since the last kept one.
#[cfg(feature = "v4l2")]
fn capture_loop<S: kestrel_types::FrameSource>(
    rig: &kestrel_types::Rig,
    args: &CaptureArgs,
    board: Option<kestrel_calib::BoardSize>,
    mut source: S,
) -> anyhow::Result<()> {
    use kestrel_types::{Frame, FrameSet};
    anyhow::ensure!(
        !args.out.exists()
            || std::fs::read_dir(&args.out)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false),
        "--out {}: the folder is not empty; choose an empty or new folder",
        args.out.display()
    );
    let stop = stop_on_ctrl_c()?;
    let mut set = FrameSet::new(rig.cameras.len());
    let mut kept = 0u32;
    let mut times = String::from("frame,t_s\n");
    let mut last_corners: Option<Vec<nalgebra::Point2<f64>>> = None;
    while !stop.load(Ordering::Relaxed) && args.count.is_none_or(|n| kept < n) {
        if !source
            .next_set(&mut set)
            .map_err(|e| anyhow::anyhow!("{e}"))?
        {
            break;
        }
        let frames: Vec<&Frame> = set.slots.iter().filter_map(|s| s.frame.as_ref()).collect();
        if frames.len() != rig.cameras.len() {
            continue;
        }
        if let Some(b) = board {
            // The board in every camera; moved by > 2 % of the image width since the last
            // kept set in camera 0 (the mean corner shift).
            let mut found = Vec::new();
            for f in &frames {
                let grey = kestrel_calib::GrayImage::from_view(&f.view())?;
                match kestrel_calib::find_chessboard(&grey, b, &Default::default()) {
                    Ok(c) => found.push(c),
                    Err(_) => break,
                }
            }
            if found.len() != frames.len() {
                continue;
            }
            let moved = last_corners.as_ref().is_none_or(|prev| {
                let shift: f64 = prev
                    .iter()
                    .zip(&found[0])
                    .map(|(a, b)| (a - b).norm())
                    .sum::<f64>()
                    / prev.len().max(1) as f64;
                shift > 0.02 * frames[0].width as f64
            });
            if !moved {
                continue;
            }
            last_corners = Some(found[0].clone());
        }
        for (cam, f) in frames.iter().enumerate() {
            let path = args
                .out
                .join(&rig.cameras[cam].name)
                .join(format!("{kept:06}.png"));
            kestrel_io::write_png(&path, f)?;
        }
        let t = set.t_capture_ns().unwrap_or(0);
        times.push_str(&format!("{kept},{:.9}\n", t as f64 * 1e-9));
        kept += 1;
        eprintln!(
            "kept set {kept} (skew {:.1} ms)",
            set.skew_ns() as f64 * 1e-6
        );
    }
    kestrel_io::write_atomic(&args.out.join("timestamps.csv"), times.as_bytes())?;
    eprintln!("{kept} frame sets in {}", args.out.display());
    Ok(())
}
