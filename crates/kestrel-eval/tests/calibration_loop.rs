#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The calibration in the loop: a rig calibrated from simulated chessboard views (never
//! the true rig) drives the tracker on a short table run.

use kestrel_eval::accuracy::{Alignment, Case, Sources, TableSettings, run_path, steps_of};
use kestrel_eval::calibration::{CalibSettings, calibrate_simulated};
use kestrel_sim::scenario::TablePath;

#[test]
fn a_user_calibration_tracks_50_mm_steps_to_a_millimetre() {
    // Given the converging paper rig calibrated from 8 close and 6 shared simulated
    // chessboard views with the webcam's blur and noise,
    let truth = Alignment::Converging.rig();
    let (rig, rep) = calibrate_simulated(&truth, &CalibSettings::quick(3), "converging").unwrap();

    // then the calibration is a real one: not the true rig, and close to it.
    assert_ne!(rig.cameras[0].intrinsics, truth.cameras[0].intrinsics);
    // Corner noise ≈ 0.03–0.07 px RMS (σ 2 DN on 30-px squares blurred by 0.7 px): a
    // correct fit's RMS is of that order; 0.2 px is 3× more than any correct fit gives
    // and 10× less than one misplaced row of corners does.
    assert!(rep.rms_px < 0.2, "{rep:?}");
    for (e, c) in rep.focal_err_pct.iter().zip(&rep.center_err_px) {
        // 0.5 % of fx moves a point at the image edge (320 px out) by 1.6 px, ≈ 30× the
        // corner noise; a calibration beyond it has misfound corners. The principal
        // point is the worst-determined intrinsic (≈ 0.3–0.6 px from 14 views): 3 px.
        assert!(e.abs() < 0.5 && *c < 3.0, "{rep:?}");
    }
    // Camera 1's pose: 0.3° and 10 mm are 5–10× what the shared views determine
    // (0.05°, 1.5 mm with the full set of views).
    assert!(
        rep.rotation_err_deg < 0.3 && rep.translation_err_mm < 10.0,
        "{rep:?}"
    );

    // When the table steps 50 mm along x (depth) at D = 2 m, tracked on that rig,
    let case = Case {
        alignment: Alignment::Converging,
        distance_m: 2.0,
    };
    let run = run_path(
        &case,
        TablePath::StepsX,
        &TableSettings::quick(5),
        &Sources::ALL,
        &rig,
    )
    .unwrap();
    // then almost every frame gives a pose (the whole table is in both views), and
    assert!(run.valid_pct() > 95.0, "{}", run.valid_pct());
    // each step is measured to within a millimetre on average. Depth noise per frame
    // σ_Z ≈ Z²·σ_d/(f·B) = 4 · 0.1 px/(554 · 1.4) ≈ 0.5 mm; a rest's mean over ≥ 5
    // frames ≈ 0.23 mm; a step (difference of two) ≈ 0.33 mm, |·| averages 0.8σ ≈
    // 0.26 mm; the calibration's scale error (≲ 0.2 %) adds ≲ 0.1 mm. 1 mm is > 3× that
    // and the target at D = 2 m.
    let st = steps_of(&run, 0).unwrap();
    assert_eq!(st.steps_mm.len(), 12);
    assert!(st.mean_mm < 1.0, "{st:?}");
}
