#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `kestrel eval timing`'s Table I from a short rendered run, with a clock that advances
//! by a fixed step at every reading: every row is where it should be, counts the sets it
//! should, and the ROI rows time detection calls, not the decode around them.

use kestrel_eval::timing::{SETTLE_SETS, WARM_PASSES, lit_markers, run_timing, write_frames};
use kestrel_track::StageClock;

/// Each reading is `STEP_NS` after the previous one: any timed interval with no reading
/// inside it lasts exactly one step.
struct Steps(u64);

const STEP_NS: u64 = 1_000;

impl StageClock for Steps {
    fn now_ns(&mut self) -> Option<u64> {
        self.0 += STEP_NS;
        Some(self.0)
    }
}

#[test]
fn table_one_rows_count_the_sets_of_their_segment() {
    let sets = 30;
    let dir = std::env::temp_dir().join(format!("kestrel-eval-timing-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (rig, body) = write_frames(&dir, sets, 5).unwrap();
    let t = run_timing(&dir, &rig, &body, &mut Steps(0), 5).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(t.sets, sets);
    let row = |name: &str| {
        t.stages
            .iter()
            .find(|s| s.name == name)
            .unwrap_or_else(|| panic!("no row {name:?}: {:?}", t.stages))
    };
    // Ten sets per segment (all lit, one dark, all dark), the first SETTLE_SETS of each
    // left out, and with them any set searched again in full.
    let per_segment = (0..sets).filter(|&k| lit_markers(k, sets) == 4).count();
    assert_eq!(per_segment, 10);
    let lit = row("LED recognition, all 4 LEDs in ROIs (per image)");
    assert_eq!(
        lit.count,
        per_segment - SETTLE_SETS - t.full_search_retries[0],
        "{t:?}"
    );
    let none = row("LED recognition, no LED: full-frame search (per image)");
    assert_eq!(none.count, per_segment - SETTLE_SETS);
    // The warm row: the lit sets after the settling ones, again after the tracker's
    // own SETTLE_SETS per pass, over WARM_PASSES − 1 passes, less sets with no pose.
    let warm = row("LED recognition, all 4 LEDs in ROIs, frames held in memory (per image)");
    let most = (per_segment - 2 * SETTLE_SETS) * (WARM_PASSES - 1);
    assert!(
        warm.count <= most && warm.count + WARM_PASSES > most,
        "{warm:?}"
    );
    // A detection of both cameras is one interval of the stepping clock; per image, half.
    let half_step_ms = 0.5 * STEP_NS as f64 * 1e-6;
    assert!((warm.mean_ms - half_step_ms).abs() < 1e-12, "{warm:?}");
    assert!((warm.max_ms - half_step_ms).abs() < 1e-12, "{warm:?}");
}

/// The report's line on the speed targets reads the rows it names: 20.1 ms over
/// 0.4 ms is 50.2× (≥ 40×: met), 0.7 over 0.05 ms 14.0× (< 20×: not met), 0.7 over
/// 0.03 ms 23.3× (met).
#[test]
fn the_speed_targets_line_says_met_or_not_from_the_rows() {
    use kestrel_eval::report::speed_targets;
    use kestrel_eval::timing::{MeanMax, StageStat, TimingReport};
    let row = |name: &str, paper_row: &'static str, mean_ms: f64| StageStat {
        name: name.to_string(),
        paper_row,
        count: 10,
        mean_ms,
        std_ms: 0.0,
        max_ms: mean_ms,
    };
    let mut t = TimingReport {
        sets: 30,
        stages: vec![
            row(
                "LED recognition, no LED: full-frame search (per image)",
                "LED-recogn., no LED",
                0.4,
            ),
            row(
                "LED recognition, all 4 LEDs in ROIs (per image)",
                "LED-recogn., all LEDs",
                0.05,
            ),
            row(
                "LED recognition, all 4 LEDs in ROIs, frames held in memory (per image)",
                "LED-recogn., all LEDs",
                0.03,
            ),
        ],
        full_search_retries: [0; 3],
        latency_ms: MeanMax {
            mean: 0.1,
            max: 0.2,
        },
        cpu_pct: [1.0, 2.0],
        cpu_os_pct: None,
        end_to_end_ms: MeanMax {
            mean: 100.0,
            max: 150.0,
        },
    };
    let line = speed_targets(&t);
    for part in [
        "full-frame LED recognition 50.2× the paper's (0.400 against 20.1 ms; target ≥ 40×: met)",
        "the ROI path in the pipeline 14.0× the paper's (0.050 against 0.7 ms; target ≥ 20×: not met)",
        "the ROI path on frames held in memory 23.3× the paper's (0.030 against 0.7 ms; target ≥ 20×: met)",
    ] {
        assert!(line.contains(part), "{line}");
    }
    t.stages.clear();
    assert_eq!(speed_targets(&t), "");
}
