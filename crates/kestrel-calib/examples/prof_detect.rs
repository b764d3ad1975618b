//! Profiling helper: runs the detector on one image many times.
//! `cargo run --release -p kestrel-calib --example prof_detect -- IMAGE COLSxROWS [N]`
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use kestrel_calib::{BoardSize, DetectParams, GrayImage, find_chessboard};
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let g = image::open(&a[0]).unwrap().to_luma8();
    let img = GrayImage::from_gray8(g.width() as usize, g.height() as usize, g.as_raw()).unwrap();
    let b = BoardSize::parse(&a[1]).unwrap();
    let n: usize = a.get(2).map(|v| v.parse().unwrap()).unwrap_or(100);
    let t0 = std::time::Instant::now();
    let mut ok = 0;
    for _ in 0..n {
        ok += find_chessboard(&img, b, &DetectParams::default()).is_ok() as usize;
    }
    println!(
        "{:.3} ms/run, found {ok}/{n}",
        t0.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
