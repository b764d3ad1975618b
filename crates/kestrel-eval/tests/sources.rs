#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Each error source of the budget switches off what it names, and nothing else.

use kestrel_eval::accuracy::{
    Alignment, Case, Sources, TableSettings, render_configs, table_scenario,
};
use kestrel_eval::timing::lit_markers;
use kestrel_sim::render::{RenderConfig, VehicleModel};
use kestrel_sim::scenario::TablePath;

fn configs(sources: &Sources) -> (kestrel_sim::scenario::Scenario, RenderConfig) {
    let case = Case {
        alignment: Alignment::Converging,
        distance_m: 4.0,
    };
    let s = table_scenario(
        &case,
        TablePath::Rectangle,
        &TableSettings::quick(1),
        sources,
    )
    .unwrap();
    let c = render_configs(&s, sources).remove(0);
    (s, c)
}

#[test]
fn with_every_source_on_the_cameras_are_the_webcam_preset() {
    let (s, c) = configs(&Sources::ALL);
    let w = RenderConfig::webcam();
    assert_eq!(c.webcam, w.webcam);
    assert_eq!(c.noise, w.noise);
    assert_eq!(c.blur_sigma_px, w.blur_sigma_px);
    assert_eq!(c.vehicle, VehicleModel::Hummingbird);
    assert!(c.motion_blur_samples > 1 && s.camera.exposure_samples > 1);
    // The table scenario: the case's rig and distance, no calibration noise of its own.
    assert_eq!(s.rig.converge_deg, 15.0);
    assert_eq!(s.table.unwrap().distance_m, 4.0);
    assert_eq!(s.rig.calib_focal_std_pct, 0.0);
}

#[test]
fn each_source_off_changes_only_its_part() {
    let all = configs(&Sources::ALL).1;
    let on = Sources::ALL;
    let (_, c) = configs(&Sources { noise: false, ..on });
    assert_eq!(c.noise.read_noise_dn, 0.0);
    assert_eq!(c.noise.shot_dn2_per_dn, 0.0);
    assert_eq!(c.webcam, all.webcam);
    let (_, c) = configs(&Sources {
        compression: false,
        ..on
    });
    let w = c.webcam.as_ref().unwrap();
    assert_eq!(w.jpeg_quality, None);
    assert_eq!(w.glow, all.webcam.as_ref().unwrap().glow);
    let (_, c) = configs(&Sources { glow: false, ..on });
    let w = c.webcam.as_ref().unwrap();
    assert_eq!(
        (w.glow.fraction, w.bloom.fraction, w.exposure_gain),
        (0.0, 0.0, 1.0)
    );
    assert_eq!(w.jpeg_quality, Some(80));
    let (s, c) = configs(&Sources { blur: false, ..on });
    assert_eq!((c.blur_sigma_px, c.motion_blur_samples), (0.0, 1));
    assert_eq!(s.camera.exposure_samples, 1);
    assert_eq!(c.noise, all.noise);
    let (_, c) = configs(&Sources {
        occlusion: false,
        ..on
    });
    assert_eq!(c.vehicle, VehicleModel::None);
    // The calibration source changes the tracker's rig, not the cameras.
    assert_eq!(
        configs(&Sources {
            calibration: false,
            ..on
        })
        .1,
        all
    );
}

#[test]
fn the_budget_has_every_source_off_once() {
    let rows = Sources::budget_rows();
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[0].1, Sources::ALL);
    for (_, s) in &rows[1..7] {
        let off = [
            s.noise,
            s.compression,
            s.glow,
            s.blur,
            s.calibration,
            s.occlusion,
        ]
        .iter()
        .filter(|x| !**x)
        .count();
        assert_eq!(off, 1);
    }
}

#[test]
fn the_timing_segments_light_four_three_then_no_leds() {
    let n = 1200;
    assert_eq!(lit_markers(0, n), 4);
    assert_eq!(lit_markers(399, n), 4);
    assert_eq!(lit_markers(400, n), 3);
    assert_eq!(lit_markers(799, n), 3);
    assert_eq!(lit_markers(800, n), 0);
    assert_eq!(lit_markers(1199, n), 0);
}
