//! Soak test of the replay loop (not a test: it runs for minutes): replays one MCAP
//! recording through the whole pipeline (`McapSource` → `GroundStation` → a `poses.jsonl`
//! sink into nothing) again and again in one process for SECONDS, and prints the
//! resident memory (Linux `VmRSS`, and the peak `VmHWM`) after each pass, to show that
//! it stays flat.
//!
//! ```sh
//! cargo run --release -p kestrel-pipeline --example replay_soak -- run.mcap 600
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_pipeline::{PoseLineBuilder, PosesJsonl, run};
use kestrel_record::McapSource;
use kestrel_track::{FrameOfReference, GroundStation, NoClock, StationConfig};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// `VmRSS` and `VmHWM` of this process, kB.
fn memory_kb() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| -> u64 {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = std::path::PathBuf::from(args.next().expect("usage: replay_soak FILE.mcap SECONDS"));
    let seconds: f64 = args
        .next()
        .map_or(60.0, |s| s.parse().expect("SECONDS: a number"));
    let probe = McapSource::open(&path).expect("an MCAP recording");
    let reader = probe.reader();
    let rig = kestrel_config::parse_rig(reader.rig_toml().expect("rig.toml in the file"), "rig")
        .expect("a valid rig");
    let body =
        kestrel_config::parse_body(reader.body_toml().expect("body.toml in the file"), "body")
            .expect("a valid body");
    drop(probe);
    let start = Instant::now();
    let stop = AtomicBool::new(false);
    let (mut passes, mut sets) = (0u64, 0u64);
    let mut first: Option<(u64, u64)> = None;
    let mut rss_min = u64::MAX;
    let mut rss_max = 0;
    while start.elapsed().as_secs_f64() < seconds {
        let mut source = McapSource::open(&path).expect("an MCAP recording");
        let mut station = GroundStation::new(&rig, &body, StationConfig::default()).unwrap();
        let builder = PoseLineBuilder::new(
            station.tracker().camera_names(),
            station.tracker().marker_names(),
            FrameOfReference::Camera,
        );
        let mut poses = PosesJsonl::new("poses.jsonl", builder, std::io::sink());
        let summary = run(
            &mut source,
            &mut station,
            &mut [&mut poses],
            &mut NoClock,
            &stop,
            &mut |_| {},
        )
        .expect("the replay runs");
        passes += 1;
        sets += summary.sets as u64;
        let (rss, hwm) = memory_kb();
        first.get_or_insert((rss, hwm));
        // The first pass allocates what the loop keeps; after it, memory must not grow.
        if passes > 1 {
            rss_min = rss_min.min(rss);
            rss_max = rss_max.max(rss);
        }
        if passes.is_power_of_two() || passes % 100 == 0 {
            eprintln!(
                "{:7.1} s  pass {passes:5}  {sets:8} sets  VmRSS {rss:7} kB  VmHWM {hwm:7} kB",
                start.elapsed().as_secs_f64()
            );
        }
    }
    let (rss, hwm) = memory_kb();
    let (rss1, hwm1) = first.unwrap_or((0, 0));
    println!(
        "{{\"seconds\": {:.1}, \"passes\": {passes}, \"sets\": {sets}, \"rss_after_first_kb\": {rss1}, \"hwm_after_first_kb\": {hwm1}, \"rss_min_kb\": {rss_min}, \"rss_max_kb\": {rss_max}, \"rss_end_kb\": {rss}, \"hwm_end_kb\": {hwm}}}",
        start.elapsed().as_secs_f64()
    );
}
