#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The flights through the real closed loop: seeded (the same figures whatever the thread
//! count), the scenario's figures only, the settings a user can get wrong refused.

use kestrel_eval::flight::{
    Estimator, FlightEvent, FlightJob, FlightScenario, FlightSettings, jobs, run_flights,
};

#[test]
fn flights_are_seeded_and_fill_in_their_scenarios_figures() {
    // Given short runs of hover/ekf and disturbance/vision-only (12 s: the first push at
    // 10 s is in), when they are flown on one thread and on two, then the figures are the
    // same, and each run has its scenario's figures and no others.
    let jobs = vec![
        FlightJob {
            scenario: FlightScenario::Hover,
            estimator: Estimator::Ekf,
        },
        FlightJob {
            scenario: FlightScenario::Disturbance,
            estimator: Estimator::VisionOnly,
        },
    ];
    let settings = FlightSettings {
        seconds: Some(12.0),
        ..FlightSettings::default()
    };
    let events = std::sync::atomic::AtomicUsize::new(0);
    let count = |_: &FlightJob, e: FlightEvent<'_>| {
        if matches!(e, FlightEvent::Finished(Ok(_))) {
            events.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let one: Vec<_> = run_flights(&jobs, &settings, 1, &count)
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    let two: Vec<_> = run_flights(&jobs, &settings, 2, &|_, _| {})
        .into_iter()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(events.load(std::sync::atomic::Ordering::Relaxed), 2);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.metrics, b.metrics);
        assert_eq!(a.job, b.job);
    }
    let hover = &one[0].metrics;
    assert_eq!(
        (hover.scenario.as_str(), hover.estimator.as_str()),
        ("hover", "ekf")
    );
    let rms = hover.hover_rms_xy_m.unwrap();
    assert!(rms > 0.0 && rms < 0.1, "hover rms {rms}");
    assert!(hover.hover_p2p_xy_m.unwrap() >= rms);
    assert!(hover.disturbance_max_m.is_none() && hover.trajectory_rms_m.is_none());
    assert!(hover.vision_delay_est_ms.is_some() && hover.timestamp_delay_ms.is_some());
    assert_eq!(one[0].ekf_fusion_counts.map(|c| c[0] > 0), Some(true));
    assert!(one[0].recording.is_none());
    // 100 Hz samples over the 12 s.
    assert!(
        (1150..=1250).contains(&one[0].samples.len()),
        "{}",
        one[0].samples.len()
    );

    let dist = &one[1].metrics;
    assert!(dist.disturbance_max_m.unwrap() > 0.05, "{dist:?}");
    assert!(dist.disturbance_recovered.is_some());
    assert!(dist.hover_rms_xy_m.is_none() && dist.vision_delay_est_ms.is_none());
    assert_eq!(one[1].push_times_s, vec![10.0, 25.0]);
}

#[test]
fn a_bad_duration_is_an_error_not_a_flight() {
    let settings = FlightSettings {
        seconds: Some(-3.0),
        ..FlightSettings::default()
    };
    let started = std::sync::atomic::AtomicBool::new(false);
    let r = run_flights(
        &jobs(&[FlightScenario::Trajectory], &[Estimator::Complementary]),
        &settings,
        1,
        &|_, e| {
            if matches!(e, FlightEvent::Flown { .. }) {
                started.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        },
    );
    let e = r.into_iter().next().unwrap().unwrap_err();
    assert!(e.to_string().contains("seconds"), "{e}");
    assert!(!started.load(std::sync::atomic::Ordering::Relaxed));
}
