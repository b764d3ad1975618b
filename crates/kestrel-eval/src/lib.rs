//! The paper's evaluation (§IV, Tables I–III, Fig. 7; §V-C, Figs. 9–11) reproduced on the
//! simulator and set beside the published numbers.
//!
//! - [`paper`]: the published figures (Tables I–III, Figs. 9–11), the one place they are
//!   typed in.
//! - [`stats`]: the statistics of Tables II and III on timed samples (pure functions).
//! - [`calibration`]: a rig calibration obtained the way a user gets one — simulated
//!   chessboard views with the webcam's blur and noise, corners found and the rig
//!   calibrated by `kestrel-calib` — and its errors against the true rig.
//! - [`accuracy`]: the positioning-table runs (parallel / converging rig, D = 2 m / 4 m;
//!   rectangle, 50 mm steps along x and y) through the real renderer and tracker, and the
//!   error budget (each error source switched off in turn).
//! - [`timing`]: Table I's statistics from per-frame stage times (the clock is injected;
//!   nothing here reads it).
//! - [`report`]: tables (text and Markdown, ours beside the paper's), JSON and PNG plots.
//! - [`flight`]: the flight experiments (hover, disturbances, trajectory) flown on the
//!   closed loop with each estimator — the controllers, their gains, the worker pool —
//!   shared by `kestrel demo` and `kestrel eval flight`; [`flight_metrics`]: their
//!   figures (which window, which pushes), [`flight_report`]: their tables, JSON and
//!   plots.
//!
//! Table axes (the simulator's and, we argue, the paper's): the table's x points away
//! from the cameras (along the viewing direction, 600 mm of travel), y to the right
//! (across, 1200 mm); the world origin is the table's start corner. The paper does not
//! define them in words; its Table III shows it: δx at D = 4 m with parallel cameras is
//! 26 mm (52 %) against δy 3.7 mm — the depth error of a stereo pair grows with D², the
//! lateral with D, and one pixel of lateral error at 4 m is only ≈ 7 mm. So x is depth.

pub mod accuracy;
pub mod calibration;
pub mod flight;
pub mod flight_metrics;
pub mod flight_report;
pub mod paper;
pub mod pool;
pub mod report;
pub mod stats;
pub mod timing;

/// The seed of the committed report (`docs/eval/report.md`) and the CLI's default.
pub const DEFAULT_SEED: u64 = 11;

/// Everything that can go wrong in `kestrel-eval`.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The simulator (scenario, renderer or tracker) failed.
    #[error("simulator: {0}")]
    Sim(#[from] kestrel_sim::SimError),
    /// The calibration of the simulated chessboard views failed.
    #[error("calibration of the {alignment} rig: {message}")]
    Calibration {
        /// Which rig (`parallel`, `converging`).
        alignment: String,
        /// What went wrong.
        message: String,
    },
    /// A run gave too few valid poses to compute a figure.
    #[error("{what}: {message}")]
    NoData {
        /// Which figure.
        what: String,
        /// Why.
        message: String,
    },
    /// The tracking pipeline failed.
    #[error("pipeline: {0}")]
    Pipeline(String),
    /// A flight controller could not be built from its configuration.
    #[error("controller: {0}")]
    Control(#[from] kestrel_control::ControlError),
    /// A setting is out of its valid range.
    #[error("{name}: {message}")]
    Setting {
        /// The setting (as the command line names it, without `--`).
        name: String,
        /// What was expected.
        message: String,
    },
    /// A report file could not be written.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}
