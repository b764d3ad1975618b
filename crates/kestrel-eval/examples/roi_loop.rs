//! Profiling harness for the ROI path of `kestrel eval timing` (issue 11): the frames
//! written by `kestrel eval timing --keep DIR` are loaded into memory once; the first
//! third (all four LEDs lit) is then tracked `passes` times by one tracker, and the mean
//! detection time per image is printed. `cargo run --release -p kestrel-eval --example
//! roi_loop -- DIR [passes]`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_types::ImageView;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let passes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let rig = kestrel_eval::accuracy::Alignment::Converging.rig();
    let body = kestrel_sim::default_body();
    let mut names: Vec<_> = std::fs::read_dir(dir.join(&rig.cameras[0].name))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    let lit = names.len() / 3;
    let frames: Vec<Vec<kestrel_types::Frame>> = names[..lit]
        .iter()
        .map(|n| {
            rig.cameras
                .iter()
                .map(|c| kestrel_io::load_png(&dir.join(&c.name).join(n)).unwrap())
                .collect()
        })
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..passes {
        let mut tracker =
            kestrel_track::Tracker::new(&rig, &body, kestrel_track::TrackerConfig::default())
                .unwrap();
        let mut ns = 0u128;
        let mut n = 0usize;
        for (k, set) in frames.iter().enumerate() {
            let views: Vec<Option<ImageView<'_>>> = set.iter().map(|f| Some(f.view())).collect();
            let t_ns = (k as u64) * 66_666_667;
            let t0 = Instant::now();
            let d = tracker.detect(t_ns, &views).unwrap();
            let dt = t0.elapsed().as_nanos();
            let mut tri = tracker.triangulate(&d);
            let _ = tracker.solve_pose(t_ns, &mut tri);
            if k > 3 {
                ns += dt;
                n += 2;
            }
        }
        let per_image_us = ns as f64 / n as f64 * 1e-3;
        best = best.min(per_image_us);
        eprintln!("pass: {per_image_us:.2} us per image");
    }
    println!("best of {passes}: {best:.2} us per image");
}
