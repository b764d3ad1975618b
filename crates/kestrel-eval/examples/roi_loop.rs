//! Profiling harness for the ROI path of `kestrel eval timing` (issue 11): the frames
//! written by `kestrel eval timing --keep DIR` are read into memory once; the first
//! third (all four LEDs lit) is then tracked `passes` times by one tracker, and the mean
//! detection time per image is printed.
//!
//! `cargo run --release -p kestrel-eval --example roi_loop -- DIR [passes] [mode]`
//!
//! Modes (what happens before each frame set's detection):
//! - `warm` (default): nothing; the sets were decoded once at the start.
//! - `decode`: the set's PNG files (held in memory) are decoded again, as the pipeline
//!   of `kestrel eval timing` does, and detected.
//! - `file`: as `decode`, the files read from disk again.
//! - `pollute`: the set is decoded again and dropped; the detection runs on the copy
//!   decoded at the start.
//! - `selfcopy`: the copy decoded at the start is copied into one buffer per camera,
//!   reused over the sets (as much memory written as a decode, without the decoder).
//!
//! Measured (2 vCPUs, shared host, best of 3, µs per image): warm 45, selfcopy 43,
//! decode 55–64, pollute 61–68, file 63–71; `kestrel eval timing` 70–74. The detection
//! itself is the same work in every mode: what costs is that the decoder ran just
//! before, not that the image is new or that memory was written — presumably its code
//! and data evict the detector's from the core's caches and branch predictors (this
//! host exposes no hardware counters to show it).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_types::{Frame, ImageView};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(&args[1]);
    let passes: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let mode = args.get(3).map_or("warm", String::as_str);
    let rig = kestrel_eval::accuracy::Alignment::Converging.rig();
    let body = kestrel_sim::default_body();
    let mut names: Vec<_> = std::fs::read_dir(dir.join(&rig.cameras[0].name))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    let lit = names.len() / 3;
    let files: Vec<Vec<(PathBuf, Vec<u8>)>> = names[..lit]
        .iter()
        .map(|n| {
            rig.cameras
                .iter()
                .map(|c| {
                    let p = dir.join(&c.name).join(n);
                    let bytes = std::fs::read(&p).unwrap();
                    (p, bytes)
                })
                .collect()
        })
        .collect();
    let decode_set = |set: &[(PathBuf, Vec<u8>)]| -> Vec<Frame> {
        set.iter()
            .map(|(p, b)| kestrel_io::decode_png(p, b).unwrap())
            .collect()
    };
    let frames: Vec<Vec<Frame>> = files.iter().map(|s| decode_set(s)).collect();
    let mut pool: Vec<Frame> = frames[0].clone();
    let mut best = f64::INFINITY;
    for _ in 0..passes {
        let mut tracker =
            kestrel_track::Tracker::new(&rig, &body, kestrel_track::TrackerConfig::default())
                .unwrap();
        let mut ns = 0u128;
        let mut n = 0usize;
        for k in 0..files.len() {
            let fresh;
            let set: &[Frame] = match mode {
                "warm" => &frames[k],
                "decode" => {
                    fresh = decode_set(&files[k]);
                    &fresh
                }
                "file" => {
                    fresh = files[k]
                        .iter()
                        .map(|(p, _)| kestrel_io::load_png(p).unwrap())
                        .collect();
                    &fresh
                }
                "pollute" => {
                    std::hint::black_box(decode_set(&files[k]));
                    &frames[k]
                }
                "selfcopy" => {
                    for (p, f) in pool.iter_mut().zip(&frames[k]) {
                        p.data.copy_from_slice(&f.data);
                    }
                    &pool
                }
                other => panic!("unknown mode {other}"),
            };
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
