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
