//! `kestrel`: the command-line front door. Thin: it parses arguments, reads and writes
//! files, wires the library stages together and reports. All algorithms live in the
//! library crates.

mod cmd_calibrate;
mod cmd_colours;
mod cmd_demo;
mod cmd_detect;
mod cmd_eval;
mod cmd_fly;
mod cmd_live;
mod cmd_render;
mod cmd_replay;
mod cmd_sim;
mod cmd_track;
mod numeric;
mod report;

use clap::{Parser, Subcommand};

/// Track and fly quadcopters with ordinary webcams.
#[derive(Parser, Debug)]
#[command(name = "kestrel", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the tracking pipeline over a frame folder or live cameras and write
    /// poses.jsonl (and optionally an MCAP recording).
    Track(cmd_track::Args),
    /// Track and send the vehicle setpoints from a scenario's schedule over MAVLink
    /// (SET_POSITION_TARGET_LOCAL_NED); hold, then land, when tracking is lost. Arms and
    /// switches modes only with --engage.
    Fly(cmd_fly::FlyArgs),
    /// Run the tracking pipeline again on a recording and check that it gives the
    /// recorded poses bit for bit.
    Replay(cmd_replay::Args),
    /// List the V4L2 cameras with their modes and controls.
    Cameras(cmd_live::CamerasArgs),
    /// Save frame sets from the rig's live cameras into a frame folder (with --board,
    /// only sets with the chessboard seen by every camera: calibration input).
    Capture(cmd_live::CaptureArgs),
    /// Render a frame folder of the markers from a list of poses (the synthetic camera).
    Render(cmd_render::Args),
    /// Run a simulator scenario and write a recording.
    Sim(cmd_sim::Args),
    /// Fly the closed loop on the simulator with each estimator and report metrics.
    Demo(cmd_demo::Args),
    /// Calibrate a rig from chessboard images, or store the world origin.
    Calibrate(cmd_calibrate::Args),
    /// Run the marker detector on one image (no rig): found markers, rejected candidates
    /// and why, and an optional overlay image.
    Detect(cmd_detect::Args),
    /// Reproduce the paper's evaluation (Tables I–III, Figs. 7, 9–11) on the simulator, beside
    /// the paper's numbers.
    Eval(cmd_eval::Args),
    /// Learn markers' colour boxes from one image by pointing at each LED once, and write
    /// them into a body file.
    Colours(cmd_colours::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Track(a) => cmd_track::run(a),
        Command::Fly(a) => cmd_fly::run(a),
        Command::Replay(a) => cmd_replay::run(a),
        Command::Cameras(a) => cmd_live::run_cameras(a),
        Command::Capture(a) => cmd_live::run_capture(a),
        Command::Render(a) => cmd_render::run(a),
        Command::Sim(a) => cmd_sim::run(a),
        Command::Demo(a) => cmd_demo::run(a),
        Command::Calibrate(a) => cmd_calibrate::run(a),
        Command::Detect(a) => cmd_detect::run(a),
        Command::Colours(a) => cmd_colours::run(a),
        Command::Eval(a) => cmd_eval::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            match e.downcast_ref::<report::Exit>() {
                Some(exit) => std::process::ExitCode::from(exit.code),
                None => std::process::ExitCode::FAILURE,
            }
        }
    }
}

/// The error and its causes on one line, each cause once: library errors often show their
/// source in their own message too ("x: No such file (os error 2)"), and anyhow's `{:#}`
/// would repeat it.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&c);
    }
    text
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_command_line_is_well_formed() {
        // clap's own consistency checks (unique names, valid defaults, conflicts): a
        // clash otherwise panics only when that subcommand is first used.
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }

    #[test]
    fn each_cause_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file (os error 2)");
        let e = anyhow::Error::new(kestrel_io::IoError::Fs {
            path: "rig.toml".into(),
            source: io,
        })
        .context("reading the rig");
        assert_eq!(
            super::error_text(&e),
            "reading the rig: rig.toml: No such file (os error 2)"
        );
    }
}
