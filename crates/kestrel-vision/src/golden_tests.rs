//! Golden output of the detector on seeded frame sequences: a regression net for
//! optimisations that must not change results.
//!
//! Each sequence tracks four markers through frames of one scene kind (plain and
//! glowing discs, over-exposed cores with a wider grow box, thin occluders on the limb,
//! straight-edge occlusion, same-colour distractors, a marker jumping out of its ROI,
//! predicted searches with a known radius) in RGB8 and YUYV, and writes every chosen
//! blob, alternate and rejection of every frame as one line of text. The test compares
//! that text with `testdata/roi_sequences.golden`, token by token: numbers within
//! 1e-9 (floating-point rounding of a reordered sum; a real change of a centre moves it
//! by ≫ 1e-6 px), everything else exactly.
//!
//! After a deliberate change of the detector's results, regenerate the file with
//! `KESTREL_UPDATE_GOLDEN=1 cargo test --release -p kestrel-vision golden` and review the
//! diff.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::testutil::*;
use crate::*;
use kestrel_types::{ImageView, PixelFormat, rng::Rng};
use std::fmt::Write as _;

const W: usize = 320;
const H: usize = 240;

/// What the frames of one sequence show besides the four markers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scene {
    /// Plain anti-aliased discs.
    Discs,
    /// Shaded glowing spheres, some over-exposed (white core), with a grow box wider
    /// than the seed box.
    Glowing,
    /// A dark motor or boom over a slice of each limb (limb check).
    ThinOccluders,
    /// A straight edge hiding 20–45 % of some markers (circle recovery).
    HalfOccluded,
    /// Same-colour discs, rectangles and specks around the markers.
    Distractors,
}

fn classes(scene: Scene) -> Vec<MarkerClass> {
    COLOURS
        .iter()
        .map(|&c| {
            let mut k = class_for(c, 2.5, 14.0);
            if scene == Scene::Glowing {
                // A looser grow box: the halo and the paler rim join the seed.
                let [y, u, v] = yuv_f(c);
                let q = |x: f64| x.round().clamp(0.0, 255.0) as u8;
                k.grow = YuvBox {
                    min: [q(0.35 * y), q(u - 45.0), q(v - 45.0)],
                    max: [255, q(u + 45.0), q(v + 45.0)],
                };
            }
            k
        })
        .collect()
}

/// Renders frame `f` of a sequence; returns the pixels and the markers' true images.
fn frame(scene: Scene, f: usize, yuyv: bool, rng: &mut Rng) -> (Vec<u8>, Vec<(f64, f64, f64)>) {
    let t = f as f64;
    let base = [(70.3, 60.7), (210.9, 70.2), (90.5, 170.4), (240.1, 165.8)];
    let mut c = Canvas::new(W, H, BG);
    let mut truth = Vec::new();
    for (k, &(u0, v0)) in base.iter().enumerate() {
        let kf = k as f64;
        let mut u = u0 + 7.0 * t + 3.0 * (0.9 * t + kf).sin();
        let v = v0 + 5.0 * (0.6 * t + 1.3 * kf).sin();
        // Marker 2 jumps far away once (out of its ROI: the same-frame full search).
        if f == 7 && k == 2 {
            u += 150.0;
        }
        let r = 3.2 + 0.35 * ((f * 5 + 3 * k) % 23) as f64;
        truth.push((u, v, r));
    }
    if scene == Scene::Distractors {
        for i in 0..6 {
            let k = i % 4;
            let (u, v) = (rng.range(20.0, 300.0), rng.range(20.0, 220.0));
            if truth
                .iter()
                .any(|&(tu, tv, _)| (tu - u).hypot(tv - v) < 45.0)
            {
                continue;
            }
            match i % 3 {
                0 => c.disc(u, v, rng.range(3.0, 10.0), COLOURS[k]),
                1 => c.rect(u, v, 6.0, 4.0, rng.range(0.0, 1.5), COLOURS[k]),
                _ => c.disc(u, v, 1.2, COLOURS[k]),
            }
        }
    }
    for (k, &(u, v, r)) in truth.iter().enumerate() {
        match scene {
            Scene::Glowing => {
                // Every other frame over-exposed: the colour clips to a white core.
                let gain = if (f + k).is_multiple_of(2) { 1.0 } else { 1.8 };
                let col = COLOURS[k].map(|x| (x * gain).min(255.0));
                c.glowing_sphere(u, v, r, col, 0.2);
            }
            _ => c.disc(u, v, r, COLOURS[k]),
        }
        let ang = rng.range(0.0, std::f64::consts::TAU);
        let (ca, sa) = (ang.cos(), ang.sin());
        let dark = [35.0, 35.0, 38.0];
        match scene {
            Scene::ThinOccluders if r >= 3.5 && !(f + k).is_multiple_of(3) => {
                if (f + k).is_multiple_of(2) {
                    let d = rng.range(0.8, 0.9) * r;
                    c.rect(u + (d + r) * ca, v + (d + r) * sa, r, 2.0 * r, ang, dark);
                } else {
                    c.rect(u + r * ca, v + r * sa, r, 0.25 * r, ang, dark);
                }
            }
            Scene::HalfOccluded if (f + k) % 2 == 1 => {
                let hidden = rng.range(0.2, 0.45);
                let d = chord_for_fraction(hidden);
                c.half_plane(u, v, (ca, sa), d * r, 2.0 * r, dark);
            }
            _ => {}
        }
    }
    let data = if yuyv {
        c.to_yuyv(3.0, rng)
    } else {
        c.to_rgb8(3.0, rng)
    };
    (data, truth)
}

fn num(out: &mut String, x: f64) {
    let _ = write!(out, " {x:?}");
}

fn blob_line(out: &mut String, tag: &str, f: usize, b: &Blob2) {
    let _ = write!(out, "{tag} f{f} m{}", b.marker);
    num(out, b.center_px.x);
    num(out, b.center_px.y);
    num(out, b.radius_px);
    let _ = write!(out, " n{}", b.pixel_count);
    num(out, b.roundness);
    let _ = writeln!(out, " rec{}", b.recovered);
}

/// Runs every sequence and returns the report, one line per blob, alternate and
/// rejection.
fn report() -> String {
    let mut out = String::new();
    let scenes = [
        Scene::Discs,
        Scene::Glowing,
        Scene::ThinOccluders,
        Scene::HalfOccluded,
        Scene::Distractors,
    ];
    for (si, &scene) in scenes.iter().enumerate() {
        for yuyv in [false, true] {
            let fmt = if yuyv {
                PixelFormat::Yuyv
            } else {
                PixelFormat::Rgb8
            };
            // Every scene once with the detector's own ROIs and once (the second half of
            // the frames) with plans predicted from the truth: near, known radius, skip.
            let mut det = MarkerDetector::new(
                DetectorConfig::default(),
                classes(scene),
                W as u32,
                H as u32,
            )
            .unwrap();
            let mut rng = Rng::new(100 + si as u64 * 2 + u64::from(yuyv));
            let _ = writeln!(out, "# {scene:?} {fmt:?}");
            for f in 0..14 {
                let (data, truth) = frame(scene, f, yuyv, &mut rng);
                let img = ImageView {
                    width: W as u32,
                    height: H as u32,
                    format: fmt,
                    data: &data,
                };
                let d = if f < 9 {
                    det.process(&img, f as u64).unwrap()
                } else {
                    let plan: Vec<Search> = truth
                        .iter()
                        .enumerate()
                        .map(|(k, &(u, v, r))| {
                            let center_px = Point2::new(u + 0.7, v - 0.4);
                            match (k + f) % 4 {
                                0 => Search::Near {
                                    center_px,
                                    radius_px: r,
                                },
                                1 | 2 => Search::Known {
                                    center_px,
                                    radius_px: r,
                                },
                                _ if f == 12 => Search::Skip,
                                _ => Search::Auto,
                            }
                        })
                        .collect();
                    det.process_with(&img, f as u64, &plan, f % 2 == 0).unwrap()
                };
                let _ = writeln!(
                    out,
                    "F f{f} full{} tracking{}",
                    det.searched_full_frame(),
                    det.tracking_all()
                );
                for b in &d.blobs {
                    blob_line(&mut out, "B", f, b);
                }
                for b in det.alternates() {
                    blob_line(&mut out, "A", f, b);
                }
                for r in det.rejected() {
                    let _ = write!(out, "R f{f} m{}", r.marker);
                    num(&mut out, r.center_px.x);
                    num(&mut out, r.center_px.y);
                    num(&mut out, r.radius_px);
                    let reason = format!("{:?}", r.reason).replace(['{', '}', ',', ':'], " ");
                    let _ = writeln!(
                        out,
                        " {}",
                        reason.split_whitespace().collect::<Vec<_>>().join(" ")
                    );
                }
            }
        }
    }
    out
}

/// Whether two report tokens agree: equal text, or numbers within 1e-9.
fn same_token(a: &str, b: &str) -> bool {
    if a == b {
        return true;
    }
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => (x - y).abs() <= 1e-9,
        _ => false,
    }
}

/// The detector's results on the seeded sequences are those recorded in the golden file
/// (see the module docs).
#[test]
fn detector_output_matches_golden_sequences() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/testdata/roi_sequences.golden");
    let got = report();
    if std::env::var_os("KESTREL_UPDATE_GOLDEN").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).expect("golden file (see the module docs)");
    let (gl, wl): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
    for (i, (g, w)) in gl.iter().zip(&wl).enumerate() {
        let (gt, wt): (Vec<&str>, Vec<&str>) = (
            g.split_whitespace().collect(),
            w.split_whitespace().collect(),
        );
        let same = gt.len() == wt.len() && gt.iter().zip(&wt).all(|(a, b)| same_token(a, b));
        assert!(same, "line {}:\n got  {g}\n want {w}", i + 1);
    }
    assert_eq!(gl.len(), wl.len(), "number of lines");
}
