//! The flight experiments of the paper's §V-C (hover Fig. 9, disturbances Fig. 10,
//! trajectory Fig. 11) on the simulator's closed loop — vehicle, IMU, two webcams rendered
//! and tracked for real, the paper's delays — flown with each on-board estimator. The one
//! place that builds the controllers, picks their gains and turns a run into figures:
//! `kestrel demo` and `kestrel eval flight` both fly through [`run_flights`].

use crate::EvalError;
use crate::flight_metrics::{Delays, FlightMetrics, figures_end_s, flight_metrics, track_samples};
use kestrel_control::metrics::TrackSample;
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig, Gains,
    VehicleParams, VisionOnlyConfig, VisionOnlyController,
};
use kestrel_sim::recording::{McapRun, Recording, RunEnd};
use kestrel_sim::scenario::Scenario;
use kestrel_types::FlightController;
use std::path::Path;

/// The recording rate of the flights: every 10th 1 kHz tick (100 Hz).
pub const RECORDING_EVERY_TICKS: u32 = 10;

/// A flight scenario of the paper's §V-C (the shipped scenario of the same name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FlightScenario {
    /// Hold the start pose for 40 s (Fig. 9).
    Hover,
    /// Hold the start pose; pushes along x at 10 s and along y at 25 s (Fig. 10).
    Disturbance,
    /// A ramp of 0.8 m along x and back, then a 90° turn and back (Fig. 11).
    Trajectory,
}

impl FlightScenario {
    /// All three, in the paper's order.
    pub const ALL: [FlightScenario; 3] = [
        FlightScenario::Hover,
        FlightScenario::Disturbance,
        FlightScenario::Trajectory,
    ];

    /// The shipped scenario's name (`hover`, `disturbance`, `trajectory`).
    pub fn name(self) -> &'static str {
        match self {
            FlightScenario::Hover => "hover",
            FlightScenario::Disturbance => "disturbance",
            FlightScenario::Trajectory => "trajectory",
        }
    }

    /// The scenario called `name`, `None` for any other name.
    pub fn from_name(name: &str) -> Option<FlightScenario> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The paper's figure of this experiment (`Fig. 9` …).
    pub fn paper_figure(self) -> &'static str {
        match self {
            FlightScenario::Hover => "Fig. 9",
            FlightScenario::Disturbance => "Fig. 10",
            FlightScenario::Trajectory => "Fig. 11",
        }
    }
}

/// An on-board estimator (with its controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Estimator {
    /// The paper's §V-A: PID on the delayed vision positions alone.
    VisionOnly,
    /// The paper's §V-B: complementary filter of IMU accelerations and vision.
    Complementary,
    /// Beyond the paper: the delayed-fusion EKF.
    Ekf,
}

impl Estimator {
    /// All three, from the paper's first to ours.
    pub const ALL: [Estimator; 3] = [
        Estimator::VisionOnly,
        Estimator::Complementary,
        Estimator::Ekf,
    ];

    /// The estimator's name (`vision-only`, `complementary`, `ekf`).
    pub fn name(self) -> &'static str {
        match self {
            Estimator::VisionOnly => "vision-only",
            Estimator::Complementary => "complementary",
            Estimator::Ekf => "ekf",
        }
    }

    /// The estimator called `name`, `None` for any other name.
    pub fn from_name(name: &str) -> Option<Estimator> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }
}

/// Which gains the controllers fly with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GainsChoice {
    /// The paper's gains for vision-only, the tuned ones for the IMU-fused estimators.
    #[default]
    Auto,
    /// The paper's gains for every estimator.
    Paper,
    /// Tuned gains for every estimator (vision-only's own tuned set).
    Tuned,
}

impl GainsChoice {
    /// All choices.
    pub const ALL: [GainsChoice; 3] = [GainsChoice::Auto, GainsChoice::Paper, GainsChoice::Tuned];

    /// The choice's name (`auto`, `paper`, `tuned`).
    pub fn name(self) -> &'static str {
        match self {
            GainsChoice::Auto => "auto",
            GainsChoice::Paper => "paper",
            GainsChoice::Tuned => "tuned",
        }
    }

    /// The choice called `name`, `None` for any other name.
    pub fn from_name(name: &str) -> Option<GainsChoice> {
        Self::ALL.into_iter().find(|g| g.name() == name)
    }

    /// The gains `estimator` flies with under this choice.
    pub fn gains(self, estimator: Estimator) -> Gains {
        match (self, estimator) {
            (GainsChoice::Paper, _) | (GainsChoice::Auto, Estimator::VisionOnly) => Gains::paper(),
            (GainsChoice::Tuned, Estimator::VisionOnly) => Gains::tuned_vision_only(),
            (GainsChoice::Tuned, _) | (GainsChoice::Auto, _) => Gains::tuned(),
        }
    }
}

/// How the flights are flown.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlightSettings {
    /// Simulated seconds per run (`None`: the scenario's duration, 40 s).
    pub seconds: Option<f64>,
    /// The controllers' gains.
    pub gains: GainsChoice,
    /// Seed of every random stream of every scenario (`None`: each scenario's own seed,
    /// as `kestrel demo` flies them: hover 1, disturbance 2, trajectory 3).
    pub seed: Option<u64>,
    /// Keep each run's whole recording in [`FlightRun::recording`] (for `kestrel demo`,
    /// which writes them).
    pub keep_recording: bool,
}

impl FlightSettings {
    /// Checks the settings a user can get wrong.
    pub fn validate(&self) -> Result<(), EvalError> {
        if let Some(s) = self.seconds
            && !(s.is_finite() && s > 0.0)
        {
            return Err(EvalError::Setting {
                name: "seconds".to_string(),
                message: format!("expected a finite number of seconds > 0, got {s}"),
            });
        }
        Ok(())
    }
}

/// The scenario `kind` as it is flown under `settings` (duration and seed replaced where
/// the settings say so, recorded at 100 Hz).
pub fn flight_scenario(
    kind: FlightScenario,
    settings: &FlightSettings,
) -> Result<Scenario, EvalError> {
    settings.validate()?;
    let mut scenario = Scenario::builtin(kind.name())?;
    if let Some(s) = settings.seconds {
        scenario.duration_s = s;
    }
    if let Some(seed) = settings.seed {
        scenario.seed = seed;
    }
    scenario.recording.every_ticks = RECORDING_EVERY_TICKS;
    scenario.validate()?;
    Ok(scenario)
}

/// One flight: a scenario flown with an estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FlightJob {
    /// The scenario.
    pub scenario: FlightScenario,
    /// The estimator.
    pub estimator: Estimator,
}

impl FlightJob {
    /// `scenario/estimator`, e.g. `hover/ekf`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.scenario.name(), self.estimator.name())
    }

    /// `scenario_estimator.mcap`, e.g. `hover_ekf.mcap`: the file `kestrel demo --record`
    /// writes this run to.
    pub fn recording_name(&self) -> String {
        format!("{}_{}.mcap", self.scenario.name(), self.estimator.name())
    }
}

/// Every estimator in every scenario, scenario by scenario.
pub fn jobs(scenarios: &[FlightScenario], estimators: &[Estimator]) -> Vec<FlightJob> {
    scenarios
        .iter()
        .flat_map(|s| {
            estimators.iter().map(move |e| FlightJob {
                scenario: *s,
                estimator: *e,
            })
        })
        .collect()
}

/// The result of one flight.
#[derive(Debug, Clone)]
pub struct FlightRun {
    /// What was flown.
    pub job: FlightJob,
    /// Its figures.
    pub metrics: FlightMetrics,
    /// The true vehicle state against the setpoint, every recorded tick (100 Hz).
    pub samples: Vec<TrackSample>,
    /// Where the figures stop, s (the scenario's end, or where the run ended early).
    pub figures_end_s: f64,
    /// The scenario's push times, s (the disturbance scenario; empty otherwise).
    pub push_times_s: Vec<f64>,
    /// EKF runs: vision poses fused, gated out, outside the history window.
    pub ekf_fusion_counts: Option<[u64; 3]>,
    /// The whole recording, when [`FlightSettings::keep_recording`] asked for it.
    pub recording: Option<Recording>,
}

impl FlightRun {
    /// Whether the run ended before the scenario's end (landed, crashed, flew away).
    pub fn ended_early(&self) -> bool {
        self.metrics.end != RunEnd::Completed
    }
}

/// A controller of one of the three kinds, kept concrete for its delay figures.
enum Controller {
    VisionOnly(Box<VisionOnlyController>),
    Complementary(Box<ComplementaryController>),
    Ekf(Box<EkfController>),
}

impl Controller {
    fn new(estimator: Estimator, gains: Gains, vehicle: VehicleParams) -> Result<Self, EvalError> {
        Ok(match estimator {
            Estimator::VisionOnly => {
                Controller::VisionOnly(Box::new(VisionOnlyController::new(VisionOnlyConfig {
                    vehicle,
                    gains,
                    ..VisionOnlyConfig::default()
                })?))
            }
            Estimator::Complementary => Controller::Complementary(Box::new(
                ComplementaryController::new(ComplementaryConfig {
                    vehicle,
                    gains,
                    ..ComplementaryConfig::default()
                })?,
            )),
            Estimator::Ekf => Controller::Ekf(Box::new(EkfController::new(EkfControllerConfig {
                vehicle,
                gains,
                ..EkfControllerConfig::default()
            })?)),
        })
    }

    fn as_dyn(&mut self) -> &mut dyn FlightController {
        match self {
            Controller::VisionOnly(c) => c.as_mut(),
            Controller::Complementary(c) => c.as_mut(),
            Controller::Ekf(c) => c.as_mut(),
        }
    }

    fn delays(&self) -> Delays {
        let ms = |s: Option<f64>| s.map(|d| d * 1e3);
        match self {
            Controller::VisionOnly(c) => Delays {
                estimated_ms: None,
                timestamps_ms: ms(c.mean_timestamp_delay_s()),
            },
            Controller::Complementary(c) => Delays {
                estimated_ms: ms(c.estimated_delay_s()),
                timestamps_ms: None,
            },
            Controller::Ekf(c) => Delays {
                estimated_ms: ms(c.ekf().estimated_delay_s()),
                timestamps_ms: ms(c.ekf().timestamp_delay_s()),
            },
        }
    }

    fn fusion_counts(&self) -> Option<[u64; 3]> {
        match self {
            Controller::Ekf(c) => Some(c.ekf().fusion_counts()),
            _ => None,
        }
    }
}

/// Flies one job; `progress(t_s)` is called about once per simulated second.
pub fn fly(
    job: FlightJob,
    settings: &FlightSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<FlightRun, EvalError> {
    fly_recorded(job, settings, None, progress)
}

/// [`fly`], also recording the run as MCAP at `mcap` when given (the format of `kestrel
/// track --record`; `kestrel replay` gives the same poses).
pub fn fly_recorded(
    job: FlightJob,
    settings: &FlightSettings,
    mcap: Option<&Path>,
    progress: &mut dyn FnMut(f64),
) -> Result<FlightRun, EvalError> {
    let scenario = flight_scenario(job.scenario, settings)?;
    let vehicle = VehicleParams::for_mass(scenario.vehicle.total_mass_kg());
    let mut controller =
        Controller::new(job.estimator, settings.gains.gains(job.estimator), vehicle)?;
    let recording = match mcap {
        None => kestrel_sim::runner::run(&scenario, controller.as_dyn(), progress)?,
        Some(path) => {
            let mut file = McapRun::create(path, &scenario.tracker_config()?)?;
            kestrel_sim::runner::run_also_into(&scenario, controller.as_dyn(), &mut file, progress)?
        }
    };
    let samples = track_samples(&recording, &scenario);
    let end = recording.meta.summary.end;
    let metrics = flight_metrics(
        job.scenario,
        job.estimator.name(),
        &scenario,
        &samples,
        end,
        controller.delays(),
    );
    Ok(FlightRun {
        job,
        metrics,
        samples,
        figures_end_s: figures_end_s(end, scenario.duration_s),
        push_times_s: scenario.pushes.iter().map(|p| p.t_s).collect(),
        ekf_fusion_counts: controller.fusion_counts(),
        recording: settings.keep_recording.then_some(recording),
    })
}

/// What a flight reports while [`run_flights`] flies it.
#[derive(Debug, Clone, Copy)]
pub enum FlightEvent<'a> {
    /// It starts.
    Started,
    /// It has flown `t_s` simulated seconds (about once a second).
    Flown {
        /// Simulated time, s.
        t_s: f64,
    },
    /// It is done (or failed).
    Finished(Result<&'a FlightRun, &'a EvalError>),
}

/// Flies `jobs` on `threads` worker threads (each run is seeded, so the figures do not
/// depend on the thread count); `event` hears from each run as it goes (from the worker
/// threads). Results in the order of `jobs`.
pub fn run_flights(
    jobs: &[FlightJob],
    settings: &FlightSettings,
    threads: usize,
    event: &(dyn Fn(&FlightJob, FlightEvent<'_>) + Sync),
) -> Vec<Result<FlightRun, EvalError>> {
    run_flights_recorded(jobs, settings, threads, None, event)
}

/// [`run_flights`], each run also recorded as MCAP into `record_dir` when given, as
/// `<scenario>_<estimator>.mcap` (the folder must exist).
pub fn run_flights_recorded(
    jobs: &[FlightJob],
    settings: &FlightSettings,
    threads: usize,
    record_dir: Option<&Path>,
    event: &(dyn Fn(&FlightJob, FlightEvent<'_>) + Sync),
) -> Vec<Result<FlightRun, EvalError>> {
    crate::pool::run_parallel(jobs, threads, "flight", &|_, job: &FlightJob| {
        event(job, FlightEvent::Started);
        let path = record_dir.map(|d| d.join(job.recording_name()));
        let r = fly_recorded(*job, settings, path.as_deref(), &mut |t_s| {
            event(job, FlightEvent::Flown { t_s })
        });
        event(job, FlightEvent::Finished(r.as_ref()));
        r
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in FlightScenario::ALL {
            assert_eq!(FlightScenario::from_name(s.name()), Some(s));
        }
        for e in Estimator::ALL {
            assert_eq!(Estimator::from_name(e.name()), Some(e));
        }
        for g in GainsChoice::ALL {
            assert_eq!(GainsChoice::from_name(g.name()), Some(g));
        }
        assert_eq!(Estimator::from_name("magic"), None);
        assert_eq!(
            jobs(&FlightScenario::ALL, &Estimator::ALL)[4].label(),
            "disturbance/complementary"
        );
    }

    #[test]
    fn auto_gains_are_the_papers_for_vision_only_only() {
        let g = GainsChoice::Auto;
        assert_eq!(g.gains(Estimator::VisionOnly), Gains::paper());
        assert_eq!(g.gains(Estimator::Ekf), Gains::tuned());
        assert_eq!(g.gains(Estimator::Complementary), Gains::tuned());
        assert_eq!(
            GainsChoice::Tuned.gains(Estimator::VisionOnly),
            Gains::tuned_vision_only()
        );
        assert_eq!(GainsChoice::Paper.gains(Estimator::Ekf), Gains::paper());
    }

    #[test]
    fn bad_seconds_are_refused_before_flying() {
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let settings = FlightSettings {
                seconds: Some(s),
                ..FlightSettings::default()
            };
            let e = flight_scenario(FlightScenario::Hover, &settings).unwrap_err();
            assert!(e.to_string().contains("seconds"), "{e}");
        }
        let settings = FlightSettings {
            seconds: Some(3.0),
            seed: Some(7),
            ..FlightSettings::default()
        };
        let s = flight_scenario(FlightScenario::Disturbance, &settings).unwrap();
        assert_eq!((s.duration_s, s.seed), (3.0, 7));
        assert_eq!(s.recording.every_ticks, RECORDING_EVERY_TICKS);
    }
}
