//! `kestrel`: the command-line front door. Thin: it parses arguments, reads and writes
//! files, wires the library stages together and reports. All algorithms live in the
//! library crates.

mod cmd_calibrate;
mod cmd_colours;
mod cmd_demo;
mod cmd_detect;
mod cmd_render;
mod cmd_sim;
mod cmd_track;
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
    /// Run the tracking pipeline over a frame folder and write poses.jsonl.
    Track(cmd_track::Args),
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
    /// Learn markers' colour boxes from one image by pointing at each LED once, and write
    /// them into a body file.
    Colours(cmd_colours::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Track(a) => cmd_track::run(a),
        Command::Render(a) => cmd_render::run(a),
        Command::Sim(a) => cmd_sim::run(a),
        Command::Demo(a) => cmd_demo::run(a),
        Command::Calibrate(a) => cmd_calibrate::run(a),
        Command::Detect(a) => cmd_detect::run(a),
        Command::Colours(a) => cmd_colours::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
