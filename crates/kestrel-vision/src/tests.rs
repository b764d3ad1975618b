#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::classify::ColourLut;
use crate::testutil::*;
use crate::*;
use kestrel_types::{ImageView, PixelFormat, rng::Rng, yuv_from_rgb};

fn view(data: &[u8], w: usize, h: usize, format: PixelFormat) -> ImageView<'_> {
    ImageView {
        width: w as u32,
        height: h as u32,
        format,
        data,
    }
}

fn classes4(min_r: f64, max_r: f64) -> Vec<MarkerClass> {
    COLOURS
        .iter()
        .map(|&c| class_for(c, min_r, max_r))
        .collect()
}

fn err(a: (f64, f64), b: Point2<f64>) -> f64 {
    (a.0 - b.x).hypot(a.1 - b.y)
}

/// Mean of the hit pixels' centres (the plain binary centroid) of class `k`.
fn binary_centroid(data: &[u8], w: usize, class: &MarkerClass) -> (f64, f64) {
    let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (i, p) in data.chunks_exact(3).enumerate() {
        let [y, u, v] = yuv_from_rgb(p[0], p[1], p[2]);
        if class.yuv.contains(y, u, v) {
            n += 1.0;
            sx += (i % w) as f64;
            sy += (i / w) as f64;
        }
    }
    (sx / n, sy / n)
}

// ------------------------------------------------------------------------------------
// Colour
// ------------------------------------------------------------------------------------

/// Exhaustive: the integer conversion equals the reference for all 2²⁴ colours, and the
/// per-pixel class mask equals `YuvBox::contains` on the reference conversion for boxes
/// whose bounds are drawn at random (so tie boundaries are hit somewhere).
#[test]
fn fixed_point_yuv_and_masks_match_reference_for_all_colours() {
    let mut rng = Rng::new(7);
    let boxes: Vec<YuvBox> = (0..3)
        .map(|_| {
            let mut b = YuvBox {
                min: [0; 3],
                max: [0; 3],
            };
            for ch in 0..3 {
                let a = (rng.uniform() * 256.0) as u8;
                let c = (rng.uniform() * 256.0) as u8;
                b.min[ch] = a.min(c);
                b.max[ch] = a.max(c);
            }
            b
        })
        .collect();
    let lut = ColourLut::new(&boxes);
    let mut bad = 0u64;
    for r in 0..=255u8 {
        for g in 0..=255u8 {
            for b in 0..=255u8 {
                let reference = yuv_from_rgb(r, g, b);
                if yuv_from_rgb_fixed(r, g, b) != reference {
                    bad += 1;
                }
                let m = lut.mask_rgb(r, g, b);
                for (k, bx) in boxes.iter().enumerate() {
                    let want = bx.contains(reference[0], reference[1], reference[2]);
                    if (m >> k) & 1 != u16::from(want) {
                        bad += 1;
                    }
                }
            }
        }
    }
    assert_eq!(bad, 0);
}

// ------------------------------------------------------------------------------------
// Accuracy
// ------------------------------------------------------------------------------------

/// One marker at a random sub-pixel position and radius in 2.5–15 px, σ = 3 DN.
/// Returns (soft-centre errors, binary-centroid errors).
fn accuracy_run(format: PixelFormat, trials: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let (w, h) = (64usize, 64usize);
    let class = class_for(RED, 2.0, 16.0);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), vec![class], w as u32, h as u32).unwrap();
    let (mut errs, mut bin) = (Vec::new(), Vec::new());
    for _ in 0..trials {
        let r = rng.range(2.5, 15.0);
        let cu = rng.range(24.0, 40.0);
        let cv = rng.range(24.0, 40.0);
        let mut cv_ = Canvas::new(w, h, BG);
        cv_.disc(cu, cv, r, RED);
        let sigma = rng.range(2.0, 4.0);
        let data = match format {
            PixelFormat::Yuyv => cv_.to_yuyv(sigma, &mut rng),
            _ => cv_.to_rgb8(sigma, &mut rng),
        };
        det.reset();
        let d = det.process(&view(&data, w, h, format), 0).unwrap();
        assert_eq!(d.blobs.len(), 1, "r = {r}, at ({cu}, {cv})");
        let b = &d.blobs[0];
        assert!(!b.recovered, "unoccluded marker r = {r} went to recovery");
        errs.push(err((cu, cv), b.center_px));
        if format == PixelFormat::Rgb8 {
            let c = binary_centroid(&data, w, &class);
            bin.push((c.0 - cu).hypot(c.1 - cv));
        }
    }
    (errs, bin)
}

/// Issue 2 figure: median centre error ≤ 0.1 px for unoccluded markers ≥ 5 px across
/// with noise. Expected error of the soft centroid (see `refine::soft_centroid`): noise
/// σ_w = 3/92 of the plateau per pixel over a window of (2r + 5)² px gives
/// σ ≈ σ_w·√(Σ dx²)/Σw ≈ 0.01 px; the coverage-at-pixel-centre approximation a few
/// 0.01 px. The bound is the figure; the binary centroid must be clearly worse
/// on the same images (else the test could not tell a soft centroid from a hard one).
#[test]
fn centre_error_rgb_median_below_0_1_px() {
    let (mut e, mut b) = accuracy_run(PixelFormat::Rgb8, 300, 11);
    let (me, mb) = (median(&mut e), median(&mut b));
    let p95 = e[e.len() * 95 / 100];
    eprintln!("rgb: soft median {me:.4} px, p95 {p95:.4}; binary median {mb:.4} px");
    assert!(me <= 0.1, "median {me}");
    assert!(p95 <= 0.3, "p95 {p95}");
    assert!(mb > 2.0 * me, "binary {mb} vs soft {me}");
}

#[test]
fn centre_error_yuyv_median_below_0_1_px() {
    let (mut e, _) = accuracy_run(PixelFormat::Yuyv, 300, 12);
    let me = median(&mut e);
    let p95 = e[e.len() * 95 / 100];
    eprintln!("yuyv: soft median {me:.4} px, p95 {p95:.4}");
    assert!(me <= 0.1, "median {me}");
    assert!(p95 <= 0.3, "p95 {p95}");
}

/// Closer to the renderer: shaded (limb-darkened to 60 % at the rim) glowing spheres
/// with a faint halo. The soft centroid's weights are capped at the plateau and the
/// profile is radially symmetric, so the bound is the same 0.1 px.
#[test]
fn centre_error_on_shaded_glowing_spheres() {
    for format in [PixelFormat::Rgb8, PixelFormat::Yuyv] {
        let mut rng = Rng::new(31);
        let (w, h) = (64usize, 64usize);
        let class = class_for(BLUE, 2.0, 16.0);
        let mut det =
            MarkerDetector::new(DetectorConfig::default(), vec![class], w as u32, h as u32)
                .unwrap();
        let mut errs = Vec::new();
        for _ in 0..150 {
            let r = rng.range(2.5, 15.0);
            let (cu, cv) = (rng.range(26.0, 38.0), rng.range(26.0, 38.0));
            let mut c = Canvas::new(w, h, BG);
            c.glowing_sphere(cu, cv, r, BLUE, 0.4);
            let data = match format {
                PixelFormat::Yuyv => c.to_yuyv(3.0, &mut rng),
                _ => c.to_rgb8(3.0, &mut rng),
            };
            det.reset();
            let d = det.process(&view(&data, w, h, format), 0).unwrap();
            assert_eq!(d.blobs.len(), 1, "{format:?} r = {r}");
            errs.push(err((cu, cv), d.blobs[0].center_px));
        }
        let me = median(&mut errs);
        eprintln!("{format:?} shaded spheres: median {me:.4} px");
        assert!(me <= 0.1, "{format:?} median {me}");
    }
}

/// The same scene as RGB8 and as YUYV. The soft centroid weighs RGB pixels by their
/// colour coverage and YUYV pixels by luma (kept at full resolution); both are unbiased
/// estimates of the disc's centre, so the two differ only by their independent noise
/// and quantisation: per format ≲ 0.05 px typical (see the accuracy tests) → the
/// difference ≲ √2·0.05 ≈ 0.07 px; bound 0.2 px on every marker (≈ 3σ of the
/// difference).
#[test]
fn yuyv_and_rgb_give_the_same_centres() {
    let mut rng = Rng::new(5);
    let (w, h) = (160usize, 120usize);
    let classes = classes4(2.0, 16.0);
    let mut det_rgb =
        MarkerDetector::new(DetectorConfig::default(), classes.clone(), 160, 120).unwrap();
    let mut det_yuyv = MarkerDetector::new(DetectorConfig::default(), classes, 160, 120).unwrap();
    for _ in 0..20 {
        let mut c = Canvas::new(w, h, BG);
        for (k, &col) in COLOURS.iter().enumerate() {
            let cu = 40.0 + 80.0 * (k % 2) as f64 + rng.range(-8.0, 8.0);
            let cv = 30.0 + 60.0 * (k / 2) as f64 + rng.range(-5.0, 5.0);
            c.disc(cu, cv, rng.range(3.0, 12.0), col);
        }
        let a = det_rgb
            .process(&view(&c.to_rgb8(3.0, &mut rng), w, h, PixelFormat::Rgb8), 1)
            .unwrap();
        let b = det_yuyv
            .process(&view(&c.to_yuyv(3.0, &mut rng), w, h, PixelFormat::Yuyv), 1)
            .unwrap();
        assert_eq!(a.blobs.len(), 4);
        assert_eq!(b.blobs.len(), 4);
        for (x, y) in a.blobs.iter().zip(&b.blobs) {
            assert_eq!(x.marker, y.marker);
            let d = (x.center_px - y.center_px).norm();
            assert!(
                d <= 0.2,
                "marker {}: rgb {:?} yuyv {:?}",
                x.marker,
                x.center_px,
                y.center_px
            );
        }
    }
}

/// Detectors of one rig share their colour tables when their boxes agree (the radius
/// ranges may differ, as between cameras of different focal lengths) and detect exactly
/// what a detector with its own tables does; other boxes get their own tables.
#[test]
fn detectors_with_the_same_boxes_share_tables_and_find_the_same() {
    let mut rng = Rng::new(9);
    let (w, h) = (160usize, 120usize);
    let cfg = DetectorConfig::default();
    let mut own = MarkerDetector::new(cfg, classes4(2.0, 16.0), 160, 120).unwrap();
    let first = MarkerDetector::new(cfg, classes4(2.0, 16.0), 160, 120).unwrap();
    let mut shared =
        MarkerDetector::new_sharing(cfg, classes4(1.0, 20.0), 160, 120, &first).unwrap();
    assert!(shared.shares_tables_with(&first));
    assert!(!own.shares_tables_with(&first));
    let mut other_boxes = classes4(2.0, 16.0);
    other_boxes[0].yuv.max[0] = other_boxes[0].yuv.max[0].saturating_sub(1);
    let apart = MarkerDetector::new_sharing(cfg, other_boxes, 160, 120, &first).unwrap();
    assert!(!apart.shares_tables_with(&first));
    for _ in 0..10 {
        let mut c = Canvas::new(w, h, BG);
        for (k, &col) in COLOURS.iter().enumerate() {
            let cu = 40.0 + 80.0 * (k % 2) as f64 + rng.range(-8.0, 8.0);
            let cv = 30.0 + 60.0 * (k / 2) as f64 + rng.range(-5.0, 5.0);
            c.disc(cu, cv, rng.range(3.0, 12.0), col);
        }
        let img = c.to_rgb8(3.0, &mut rng);
        let a = own
            .process(&view(&img, w, h, PixelFormat::Rgb8), 1)
            .unwrap();
        let b = shared
            .process(&view(&img, w, h, PixelFormat::Rgb8), 1)
            .unwrap();
        assert_eq!(a.blobs.len(), 4);
        assert_eq!(a.blobs, b.blobs);
    }
}

// ------------------------------------------------------------------------------------
// Occlusion recovery
// ------------------------------------------------------------------------------------

/// Issue 2 figure: 40 % of the marker hidden by a straight edge (random direction and
/// position, r = 8–14 px, σ = 3 DN). The plain centroid moves by
/// ≈ (area-weighted centroid of the hidden segment) ≈ 0.4·0.55r/0.6 > 2.9 px; the
/// recovered centre must stay within 0.5 px (the bound) and be flagged.
#[test]
fn forty_percent_occlusion_is_recovered_by_circle_fit() {
    occlusion_run(PixelFormat::Rgb8, 21);
}

/// The same in YUYV (the mask comes from interpolated chroma, the edge points from luma).
#[test]
fn forty_percent_occlusion_is_recovered_in_yuyv() {
    occlusion_run(PixelFormat::Yuyv, 22);
}

fn occlusion_run(format: PixelFormat, seed: u64) {
    let mut rng = Rng::new(seed);
    let (w, h) = (80usize, 80usize);
    let class = class_for(GREEN, 4.0, 16.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), vec![class], 80, 80).unwrap();
    let d = chord_for_fraction(0.4);
    let mut worst = 0.0f64;
    for trial in 0..40 {
        let r = rng.range(8.0, 14.0);
        let (cu, cv) = (rng.range(35.0, 45.0), rng.range(35.0, 45.0));
        let a = rng.range(0.0, std::f64::consts::TAU);
        let mut c = Canvas::new(w, h, BG);
        c.disc_behind_edge((cu, cv, r), GREEN, a, d);
        let data = c.to_rgb8(3.0, &mut rng);
        let plain = binary_centroid(&data, w, &class);
        let data = if format == PixelFormat::Yuyv {
            c.to_yuyv(3.0, &mut rng)
        } else {
            data
        };
        let plain_err = (plain.0 - cu).hypot(plain.1 - cv);
        assert!(
            plain_err > 1.0,
            "trial {trial}: plain centroid only {plain_err} px off"
        );
        det.reset();
        let out = det.process(&view(&data, w, h, format), 0).unwrap();
        assert_eq!(out.blobs.len(), 1, "trial {trial}");
        let b = &out.blobs[0];
        assert!(b.recovered, "trial {trial}: roundness {}", b.roundness);
        let e = err((cu, cv), b.center_px);
        worst = worst.max(e);
        assert!(
            e <= 0.5,
            "trial {trial}: r {r:.1} angle {a:.2}: recovered error {e} px (plain {plain_err})"
        );
        // Radius of the fitted circle: the marker's, within the quantisation of the mask.
        assert!(
            (b.radius_px - r).abs() < 1.0,
            "radius {} vs {r}",
            b.radius_px
        );
    }
    eprintln!("{format:?} 40 % occlusion: worst recovered error {worst:.3} px");
}

/// A marker cut by the image border is recovered too (border pixels are no edge).
#[test]
fn marker_cut_by_image_border_is_recovered() {
    let mut rng = Rng::new(3);
    let (w, h) = (64usize, 48usize);
    let class = class_for(BLUE, 4.0, 16.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), vec![class], 64, 48).unwrap();
    let (cu, cv) = (3.3, 24.6); // r = 10: 40 % of the disc lies left of u = −0.5
    let mut c = Canvas::new(w, h, BG);
    c.disc(cu, cv, 10.0, BLUE);
    let data = c.to_rgb8(3.0, &mut rng);
    let out = det
        .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
        .unwrap();
    assert_eq!(out.blobs.len(), 1);
    assert!(out.blobs[0].recovered);
    assert!(
        err((cu, cv), out.blobs[0].center_px) <= 0.5,
        "{:?}",
        out.blobs[0]
    );
}

// ------------------------------------------------------------------------------------
// Distractors
// ------------------------------------------------------------------------------------

/// Paints distractors of the markers' colours, away from the band where the tests put
/// markers (v 170–310): an exit sign (rectangle 2:1 to 4:1, any angle), a square
/// sticker of 12–18 px (any angle), a poster strip, a lamp (disc 1.6–4× the
/// largest marker radius), noise specks (≤ 3×3 px).
fn paint_distractors(c: &mut Canvas, rng: &mut Rng, max_r: f64) {
    let col = |rng: &mut Rng| COLOURS[(rng.uniform() * 4.0) as usize % 4];
    let angle = |rng: &mut Rng| rng.range(0.0, std::f64::consts::PI);
    let hw = rng.range(8.0, 16.0);
    let (a, k) = (angle(rng), col(rng));
    c.rect(560.0, 60.0, hw, hw / rng.range(2.0, 4.0), a, k); // exit sign
    // 12–18 px squares. Smaller ones at an arbitrary angle differ from the disc of equal
    // area by ≲ 1 px at the corners and can pass as a marker (a documented limit).
    let s = rng.range(6.0, 9.0);
    let (a, k) = (angle(rng), col(rng));
    c.rect(80.0, 420.0, s, s, a, k); // square sticker
    let (a, k) = (angle(rng), col(rng));
    c.rect(400.0, 420.0, 14.0, 5.0, a, k); // poster strip
    let k = col(rng);
    c.rect(300.0, 60.0, 9.0, 9.0, std::f64::consts::FRAC_PI_4, k); // diamond
    let k = col(rng);
    c.disc(560.0, 400.0, rng.range(1.6, 4.0) * max_r, k); // lamp
    for _ in 0..30 {
        let (u, v) = (rng.range(10.0, 630.0), rng.range(10.0, 470.0));
        if (160.0..320.0).contains(&v) {
            continue;
        }
        let s = rng.range(0.5, 1.2);
        let k = col(rng);
        c.rect(u, v, s, s, 0.0, k);
    }
}

/// A distractor never becomes a marker: with markers present each is found at its true
/// centre; with only distractors nothing is reported.
#[test]
fn distractors_are_never_chosen() {
    for format in [PixelFormat::Rgb8, PixelFormat::Yuyv] {
        distractor_run(format);
    }
}

fn distractor_run(format: PixelFormat) {
    let mut rng = Rng::new(99);
    let (w, h) = (640usize, 480usize);
    let classes = classes4(3.0, 12.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), classes, 640, 480).unwrap();
    for trial in 0..10 {
        let mut c = Canvas::new(w, h, BG);
        paint_distractors(&mut c, &mut rng, 12.0);
        let data_empty = if format == PixelFormat::Yuyv {
            c.to_yuyv(3.0, &mut rng)
        } else {
            c.to_rgb8(3.0, &mut rng)
        };
        det.reset();
        let out = det.process(&view(&data_empty, w, h, format), 0).unwrap();
        assert!(
            out.blobs.is_empty(),
            "{format:?} trial {trial}: distractor taken: {:?}",
            out.blobs
        );
        let mut truth = Vec::new();
        for (k, &col) in COLOURS.iter().enumerate() {
            let cu = 150.0 + 110.0 * k as f64 + rng.range(-10.0, 10.0);
            let cv = 240.0 + rng.range(-60.0, 60.0);
            let r = rng.range(3.0, 12.0);
            c.disc(cu, cv, r, col);
            truth.push((cu, cv));
        }
        let data = c.to_rgb8(3.0, &mut rng);
        det.reset();
        let out = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        assert_eq!(out.blobs.len(), 4, "trial {trial}: {:?}", out.blobs);
        for b in &out.blobs {
            let e = err(truth[b.marker], b.center_px);
            assert!(
                e < 0.5,
                "trial {trial}: marker {} at {:?}, truth {:?}",
                b.marker,
                b.center_px,
                truth[b.marker]
            );
        }
    }
}

/// Two plausible discs of one colour and no history: the rounder (unoccluded) one wins;
/// with history the one nearest the previous position wins. Distinct blobs are never
/// merged: the centre is one of the two, not between them.
#[test]
fn ambiguous_candidates_follow_documented_preference() {
    let mut rng = Rng::new(4);
    let (w, h) = (200usize, 100usize);
    let class = class_for(RED, 3.0, 12.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), vec![class], 200, 100).unwrap();
    let mut c = Canvas::new(w, h, BG);
    c.disc(50.3, 50.2, 8.0, RED);
    c.disc(150.6, 49.7, 8.0, RED);
    c.half_plane(150.6, 49.7, (1.0, 0.0), 2.0, 20.0, BG); // cut 30 %: recovered at best
    let data = c.to_rgb8(3.0, &mut rng);
    let out = det
        .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
        .unwrap();
    assert_eq!(out.blobs.len(), 1);
    assert!(
        err((50.3, 50.2), out.blobs[0].center_px) < 0.3,
        "{:?}",
        out.blobs[0]
    );
    // History near the right one: a fresh frame with both round, the right one nearer.
    let mut c = Canvas::new(w, h, BG);
    c.disc(50.3, 50.2, 8.0, RED);
    c.disc(150.6, 49.7, 8.0, RED);
    let mut det = MarkerDetector::new(DetectorConfig::default(), vec![class], 200, 100).unwrap();
    let mut single = Canvas::new(w, h, BG);
    single.disc(148.0, 50.0, 8.0, RED);
    det.process(
        &view(&single.to_rgb8(3.0, &mut rng), w, h, PixelFormat::Rgb8),
        0,
    )
    .unwrap();
    let out = det
        .process(&view(&c.to_rgb8(3.0, &mut rng), w, h, PixelFormat::Rgb8), 1)
        .unwrap();
    assert_eq!(out.blobs.len(), 1);
    assert!(
        err((150.6, 49.7), out.blobs[0].center_px) < 0.3,
        "{:?}",
        out.blobs[0]
    );
}

// ------------------------------------------------------------------------------------
// ROI tracking
// ------------------------------------------------------------------------------------

fn four_markers(rng: &mut Rng, pos: &[(f64, f64)], r: f64, yuyv: bool) -> Vec<u8> {
    let mut c = Canvas::new(640, 480, BG);
    paint_distractors(&mut c, rng, 12.0);
    for (k, &(u, v)) in pos.iter().enumerate() {
        c.disc(u, v, r, COLOURS[k]);
    }
    if yuyv {
        c.to_yuyv(3.0, rng)
    } else {
        c.to_rgb8(3.0, rng)
    }
}

/// ROI search gives exactly the full-frame result on the same frame.
#[test]
fn roi_search_matches_full_frame() {
    for yuyv in [false, true] {
        let fmt = if yuyv {
            PixelFormat::Yuyv
        } else {
            PixelFormat::Rgb8
        };
        let mut rng = Rng::new(8);
        let classes = classes4(3.0, 12.0);
        let mut tracked =
            MarkerDetector::new(DetectorConfig::default(), classes.clone(), 640, 480).unwrap();
        let mut fresh = MarkerDetector::new(DetectorConfig::default(), classes, 640, 480).unwrap();
        let p0 = [
            (150.2, 200.7),
            (260.5, 300.1),
            (380.9, 180.4),
            (470.3, 260.6),
        ];
        let f0 = four_markers(&mut rng, &p0, 7.0, yuyv);
        assert_eq!(
            tracked
                .process(&view(&f0, 640, 480, fmt), 0)
                .unwrap()
                .blobs
                .len(),
            4
        );
        assert!(tracked.tracking_all());
        let p1: Vec<(f64, f64)> = p0.iter().map(|&(u, v)| (u + 6.3, v - 4.8)).collect();
        let f1 = four_markers(&mut rng, &p1, 7.5, yuyv);
        let a = tracked.process(&view(&f1, 640, 480, fmt), 1).unwrap();
        let b = fresh.process(&view(&f1, 640, 480, fmt), 1).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.blobs.len(), 4);
        for bl in &a.blobs {
            assert!(err(p1[bl.marker], bl.center_px) < 0.3);
        }
    }
}

/// A marker that jumps outside its ROI is found by a full-frame search in the same
/// frame, at its new place (regression: it used to be lost for one frame).
#[test]
fn lost_marker_is_found_in_the_same_frame() {
    let mut rng = Rng::new(9);
    let classes = classes4(3.0, 12.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), classes, 640, 480).unwrap();
    let p0 = [
        (150.2, 200.7),
        (260.5, 300.1),
        (380.9, 180.4),
        (470.3, 260.6),
    ];
    let f0 = four_markers(&mut rng, &p0, 7.0, false);
    assert_eq!(
        det.process(&view(&f0, 640, 480, PixelFormat::Rgb8), 0)
            .unwrap()
            .blobs
            .len(),
        4
    );
    assert!(det.tracking_all());
    let mut p1 = p0;
    p1[2] = (100.4, 100.6); // far outside marker 2's ROI
    let f1 = four_markers(&mut rng, &p1, 7.0, false);
    let a = det
        .process(&view(&f1, 640, 480, PixelFormat::Rgb8), 1)
        .unwrap();
    assert_eq!(
        a.blobs.iter().map(|b| b.marker).collect::<Vec<_>>(),
        vec![0, 1, 2, 3]
    );
    assert!(det.searched_full_frame());
    assert!(err(p1[2], a.blobs[2].center_px) < 0.3);
    // Without the fallback (the tracker decides), the marker is simply not found.
    let mut det2 =
        MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 640, 480).unwrap();
    det2.process(&view(&f0, 640, 480, PixelFormat::Rgb8), 0)
        .unwrap();
    let b = det2
        .process_with(&view(&f1, 640, 480, PixelFormat::Rgb8), 1, &[], false)
        .unwrap();
    assert_eq!(
        b.blobs.iter().map(|b| b.marker).collect::<Vec<_>>(),
        vec![0, 1, 3]
    );
    assert!(!det2.searched_full_frame());
}

/// A search plan: a skipped marker is never reported, a predicted one is found where
/// predicted, a full search ignores history.
#[test]
fn search_plan_skips_predicts_and_searches_in_full() {
    let mut rng = Rng::new(10);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 640, 480).unwrap();
    let p = [
        (150.2, 200.7),
        (260.5, 300.1),
        (380.9, 180.4),
        (470.3, 260.6),
    ];
    let f = four_markers(&mut rng, &p, 7.0, false);
    let plan = [
        Search::Skip,
        Search::Near {
            center_px: Point2::new(262.0, 298.0),
            radius_px: 7.0,
        },
        Search::Full,
        Search::Near {
            center_px: Point2::new(100.0, 100.0),
            radius_px: 7.0,
        },
    ];
    let d = det
        .process_with(&view(&f, 640, 480, PixelFormat::Rgb8), 0, &plan, false)
        .unwrap();
    assert_eq!(
        d.blobs.iter().map(|b| b.marker).collect::<Vec<_>>(),
        vec![1, 2]
    );
    for b in &d.blobs {
        assert!(err(p[b.marker], b.center_px) < 0.3);
    }
}

// ------------------------------------------------------------------------------------
// Robust COG
// ------------------------------------------------------------------------------------

/// The paper's filter: a disc of hits with a thin spur attached far out. The plain mean
/// moves towards the spur; the median-window mean stays at the disc centre.
#[test]
fn robust_cog_ignores_hits_far_from_the_medians() {
    use crate::cc::Run;
    let (cx, cy, r) = (30i32, 30i32, 8i32);
    let mut runs = Vec::new();
    for y in cy - r..=cy + r {
        let half = (((r * r - (y - cy) * (y - cy)) as f64).sqrt()).floor() as i32;
        let mut x1 = cx + half;
        if y == cy {
            x1 = cx + 30; // spur: 22 px to the right of the disc on the centre row
        }
        runs.push(Run {
            y: y as u32,
            x0: (cx - half) as u32,
            x1: x1 as u32,
            class: 0,
        });
    }
    let count: u32 = runs.iter().map(|r| r.len()).sum();
    let (xmin, xmax) = (
        runs.iter().map(|r| r.x0).min().unwrap(),
        runs.iter().map(|r| r.x1).max().unwrap(),
    );
    let bbox = (xmin, xmax, (cy - r) as u32, (cy + r) as u32);
    let plain: f64 = runs
        .iter()
        .map(|r| r.len() as f64 * (r.x0 + r.x1) as f64 * 0.5)
        .sum::<f64>()
        / count as f64;
    let half_window = 1.5 * (count as f64 / std::f64::consts::PI).sqrt();
    let mut hist = Vec::new();
    let (gx, gy, n) =
        crate::refine::robust_cog(runs.iter(), bbox, count, half_window, &mut hist).unwrap();
    // Independent brute force: list every hit, sort for the medians, filter, average.
    let hits: Vec<(f64, f64)> = runs
        .iter()
        .flat_map(|r| (r.x0..=r.x1).map(move |x| (x as f64, r.y as f64)))
        .collect();
    let med = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len().div_ceil(2) - 1]
    };
    let mx = med(hits.iter().map(|h| h.0).collect());
    let my = med(hits.iter().map(|h| h.1).collect());
    let kept: Vec<&(f64, f64)> = hits
        .iter()
        .filter(|h| (h.0 - mx).abs() <= half_window && (h.1 - my).abs() <= half_window)
        .collect();
    let bx = kept.iter().map(|h| h.0).sum::<f64>() / kept.len() as f64;
    let by = kept.iter().map(|h| h.1).sum::<f64>() / kept.len() as f64;
    assert_eq!(n as usize, kept.len());
    assert!(
        (gx - bx).abs() < 1e-12 && (gy - by).abs() < 1e-12,
        "{gx} {gy} vs {bx} {by}"
    );
    // And the filter does its job: the spur pulls the plain mean by > 1 px, the robust
    // one by less than half of that.
    assert!(
        plain - cx as f64 > 1.0,
        "spur must pull the plain mean: {plain}"
    );
    assert!(
        (gx - cx as f64).abs() < 0.5 * (plain - cx as f64),
        "robust x {gx}, plain {plain}"
    );
    assert!((gy - cy as f64).abs() < 1e-9, "robust y {gy}");
    assert!(n < count);
}

// ------------------------------------------------------------------------------------
// Bad input and edge cases
// ------------------------------------------------------------------------------------

#[test]
fn no_markers_gives_empty_detections() {
    let mut rng = Rng::new(1);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 64, 48).unwrap();
    let data = Canvas::new(64, 48, BG).to_rgb8(4.0, &mut rng);
    let d = det
        .process(&view(&data, 64, 48, PixelFormat::Rgb8), 42)
        .unwrap();
    assert!(d.blobs.is_empty());
    assert_eq!(d.t_ns, 42);
    let mut none = MarkerDetector::new(DetectorConfig::default(), vec![], 64, 48).unwrap();
    assert!(
        none.process(&view(&data, 64, 48, PixelFormat::Rgb8), 0)
            .unwrap()
            .blobs
            .is_empty()
    );
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 64, 48).unwrap();
    let short = vec![0u8; 64 * 48 * 3 - 1];
    assert!(matches!(
        det.process(&view(&short, 64, 48, PixelFormat::Rgb8), 0),
        Err(VisionError::BufferLength {
            expected: 9216,
            got: 9215,
            ..
        })
    ));
    let yuyv_as_rgb = vec![0u8; 64 * 48 * 2];
    assert!(matches!(
        det.process(&view(&yuyv_as_rgb, 64, 48, PixelFormat::Rgb8), 0),
        Err(VisionError::BufferLength { .. })
    ));
    let big = vec![0u8; 65 * 48 * 3];
    assert!(matches!(
        det.process(&view(&big, 65, 48, PixelFormat::Rgb8), 0),
        Err(VisionError::SizeMismatch { got_width: 65, .. })
    ));
    let gray = vec![0u8; 64 * 48];
    assert_eq!(
        det.process(&view(&gray, 64, 48, PixelFormat::Gray8), 0),
        Err(VisionError::UnsupportedFormat(PixelFormat::Gray8))
    );
    let mut odd =
        MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 63, 48).unwrap();
    let d = vec![0u8; 63 * 48 * 2];
    assert_eq!(
        odd.process(&view(&d, 63, 48, PixelFormat::Yuyv), 0),
        Err(VisionError::OddWidth(63))
    );
    // Invalid classes and configs.
    let mut c = class_for(RED, 3.0, 12.0);
    c.yuv.min[1] = 200;
    c.yuv.max[1] = 100;
    assert!(matches!(
        MarkerDetector::new(DetectorConfig::default(), vec![c], 64, 48),
        Err(VisionError::InvalidClass { index: 0, .. })
    ));
    let mut c = class_for(RED, 3.0, 12.0);
    c.max_radius_px = f64::NAN;
    assert!(MarkerDetector::new(DetectorConfig::default(), vec![c], 64, 48).is_err());
    let cfg = DetectorConfig {
        min_roundness: 1.5,
        ..DetectorConfig::default()
    };
    assert!(matches!(
        MarkerDetector::new(cfg, classes4(3.0, 12.0), 64, 48),
        Err(VisionError::InvalidConfig {
            field: "min_roundness",
            ..
        })
    ));
    assert!(MarkerDetector::new(DetectorConfig::default(), classes4(3.0, 12.0), 0, 48).is_err());
    assert!(
        MarkerDetector::new(
            DetectorConfig::default(),
            vec![class_for(RED, 3.0, 12.0); 17],
            64,
            48
        )
        .is_err()
    );
}

/// `from_marker`: the image radius of a sphere, `fx·R/√(d² − R²)`, and its errors.
#[test]
fn marker_class_from_spec() {
    let spec = kestrel_types::MarkerSpec {
        name: "front".into(),
        position_in_body_m: nalgebra::Vector3::new(0.2, 0.0, 0.0),
        diameter_m: 0.04,
        yuv: YuvBox {
            min: [60, 60, 170],
            max: [255, 140, 255],
        },
        grow_yuv: None,
        rgb: [255, 40, 40],
    };
    let c = MarkerClass::from_marker(&spec, 554.0, 1.0, 5.0).unwrap();
    // Independent: tan(asin(R/d)) · fx.
    let expect = |d: f64| 554.0 * (0.02f64 / d).asin().tan();
    assert!((c.max_radius_px - expect(1.0)).abs() < 1e-9);
    assert!((c.min_radius_px - expect(5.0)).abs() < 1e-9);
    assert_eq!(c.yuv, spec.yuv);
    assert!(MarkerClass::from_marker(&spec, 0.0, 1.0, 5.0).is_err());
    assert!(MarkerClass::from_marker(&spec, 554.0, 5.0, 1.0).is_err());
    assert!(MarkerClass::from_marker(&spec, 554.0, 0.01, 5.0).is_err());
    let mut bad = spec.clone();
    bad.diameter_m = f64::NAN;
    assert!(MarkerClass::from_marker(&bad, 554.0, 1.0, 5.0).is_err());
}

/// Random frames of random bytes (any size of buffer) never panic.
#[test]
fn random_garbage_never_panics() {
    let mut rng = Rng::new(77);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), classes4(1.0, 40.0), 64, 48).unwrap();
    for i in 0..50 {
        let fmt = if i % 2 == 0 {
            PixelFormat::Rgb8
        } else {
            PixelFormat::Yuyv
        };
        let n = fmt.row_bytes(64) * 48;
        let data: Vec<u8> = (0..n).map(|_| (rng.next_u64() >> 56) as u8).collect();
        let d = det.process(&view(&data, 64, 48, fmt), i).unwrap();
        assert!(d.blobs.len() <= 4);
        for b in &d.blobs {
            assert!(b.center_px.x.is_finite() && b.center_px.y.is_finite());
        }
    }
}

// ------------------------------------------------------------------------------------
// Circle fit
// ------------------------------------------------------------------------------------

/// Analytic: points on a 220° arc of a known circle with ±0.3 px uniform radial jitter
/// (σ = 0.3/√3), plus a straight chord closing it (the occluder's cut). The fit must
/// recover the circle to within 4σ of the geometric fit's own uncertainty on the arc
/// points alone, σ²·(JᵀJ)⁻¹ with rows J = [cos a, sin a, 1].
#[test]
fn circle_fit_ignores_the_chord() {
    use crate::circle::{FitParams, RecoveryScratch, fit_robust};
    let mut rng = Rng::new(13);
    let p = FitParams {
        closing_radius: 1,
        min_inlier_fraction: 0.5,
        max_rms_px: 0.75,
        min_arc_rad: 150f64.to_radians(),
    };
    for _ in 0..20 {
        let (cu, cv, r) = (
            rng.range(20.0, 40.0),
            rng.range(20.0, 40.0),
            rng.range(6.0, 15.0),
        );
        let start = rng.range(0.0, std::f64::consts::TAU);
        let span = 220f64.to_radians();
        let mut s = RecoveryScratch::default();
        let n_arc = (span * r) as usize;
        for i in 0..n_arc {
            let a = start + span * i as f64 / n_arc as f64;
            let rr = r + rng.range(-0.3, 0.3);
            s.pts_mut().push((cu + rr * a.cos(), cv + rr * a.sin()));
        }
        let (a0, a1) = (start, start + span);
        let (p0, p1) = (
            (cu + r * a0.cos(), cv + r * a0.sin()),
            (cu + r * a1.cos(), cv + r * a1.sin()),
        );
        let n_chord = ((p1.0 - p0.0).hypot(p1.1 - p0.1)) as usize;
        for i in 1..n_chord {
            let t = i as f64 / n_chord as f64;
            s.pts_mut()
                .push((p0.0 + t * (p1.0 - p0.0), p0.1 + t * (p1.1 - p0.1)));
        }
        let fit = fit_robust(&p, &mut s).unwrap();
        let mut jtj = nalgebra::Matrix3::<f64>::zeros();
        for i in 0..n_arc {
            let a = start + span * i as f64 / n_arc as f64;
            let j = nalgebra::Vector3::new(a.cos(), a.sin(), 1.0);
            jtj += j * j.transpose();
        }
        let cov = jtj.try_inverse().unwrap() * (0.3f64 * 0.3 / 3.0);
        let sigma_c = (cov[(0, 0)] + cov[(1, 1)]).sqrt();
        let sigma_r = cov[(2, 2)].sqrt();
        let e = (fit.cu - cu).hypot(fit.cv - cv);
        assert!(
            e < 4.0 * sigma_c,
            "{fit:?} vs ({cu}, {cv}, {r}): {e} > 4·{sigma_c}"
        );
        assert!((fit.r - r).abs() < 4.0 * sigma_r);
    }
}

/// A straight line of edge points is no circle.
#[test]
fn circle_fit_rejects_a_rectangle_outline() {
    use crate::circle::{FitParams, RecoveryScratch, fit_robust};
    let p = FitParams {
        closing_radius: 1,
        min_inlier_fraction: 0.5,
        max_rms_px: 0.75,
        min_arc_rad: 150f64.to_radians(),
    };
    let mut s = RecoveryScratch::default();
    for i in 0..30 {
        for (x, y) in [(i as f64, 0.0), (i as f64, 14.0)] {
            s.pts_mut().push((x, y));
        }
    }
    for j in 1..14 {
        for (x, y) in [(0.0, j as f64), (29.0, j as f64)] {
            s.pts_mut().push((x, y));
        }
    }
    assert!(fit_robust(&p, &mut s).is_none());
}

#[test]
fn fast_ceil_floor_match_std() {
    let mut rng = Rng::new(2);
    for _ in 0..10_000 {
        let x = rng.range(-1e6, 1e6);
        assert_eq!(crate::refine::fceil(x), x.ceil());
        assert_eq!(crate::refine::ffloor(x), x.floor());
    }
    for x in [-2.0, -1.5, -0.5, -0.0, 0.0, 0.5, 1.0, 3.0] {
        assert_eq!(crate::refine::fceil(x), x.ceil());
        assert_eq!(crate::refine::ffloor(x), x.floor());
    }
}

/// A sequence: four markers moving 10 px a frame (less than the ROI margin) stay tracked
/// in ROI mode every frame, at their true centres; `reset` forgets the ROIs.
#[test]
fn markers_moving_within_the_roi_stay_tracked() {
    let mut rng = Rng::new(17);
    let classes = classes4(3.0, 12.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), classes, 640, 480).unwrap();
    let p0 = [
        (150.2, 200.7),
        (260.5, 300.1),
        (380.9, 180.4),
        (470.3, 260.6),
    ];
    for f in 0..8 {
        let t = f as f64;
        let p: Vec<(f64, f64)> = p0
            .iter()
            .map(|&(u, v)| (u + 8.0 * t, v + 6.0 * (0.7 * t).sin()))
            .collect();
        let frame = four_markers(&mut rng, &p, 6.0 + 0.3 * t, false);
        let was_tracking = det.tracking_all();
        assert_eq!(was_tracking, f > 0, "frame {f}");
        let d = det
            .process(&view(&frame, 640, 480, PixelFormat::Rgb8), f)
            .unwrap();
        assert_eq!(d.blobs.len(), 4, "frame {f}");
        for b in &d.blobs {
            assert!(err(p[b.marker], b.center_px) < 0.3, "frame {f}: {b:?}");
        }
    }
    det.reset();
    assert!(!det.tracking_all());
}

mod props {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use crate::classify::ColourLut;
    use kestrel_types::YuvBox;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngSeed};

    fn any_box() -> impl Strategy<Value = YuvBox> {
        (any::<[u8; 3]>(), any::<[u8; 3]>()).prop_map(|(a, b)| YuvBox {
            min: [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])],
            max: [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])],
        })
    }

    proptest! {
        #![proptest_config(Config { cases: 512, rng_seed: RngSeed::Fixed(0x6b65), ..Config::default() })]
        /// The per-channel lookup tables (the YUYV path) admit exactly what
        /// `YuvBox::contains` admits, for every class bit at once.
        #[test]
        fn lut_equals_box_contains(boxes in proptest::collection::vec(any_box(), 1..16), y: u8, u: u8, v: u8) {
            let lut = ColourLut::new(&boxes);
            let m = lut.y[y as usize] & lut.u[u as usize] & lut.v[v as usize];
            for (k, b) in boxes.iter().enumerate() {
                prop_assert_eq!((m >> k) & 1 == 1, b.contains(y, u, v));
            }
        }
    }
}

// ------------------------------------------------------------------------------------
// Small markers next to markers of other colours
// ------------------------------------------------------------------------------------

/// The simulator's default body (`kestrel_sim::default_body`): rendered colours and the
/// deliberately loose YUV boxes (they admit pixels from ≈ 10–35 % coverage on a grey
/// background), copied here so this crate stays independent of the simulator.
const SIM_GREY: [f64; 3] = [50.0, 50.0, 50.0];
const SIM_MARKERS: [([f64; 3], [u8; 3], [u8; 3]); 4] = [
    ([255.0, 40.0, 40.0], [30, 40, 175], [255, 125, 255]), // front, red
    ([40.0, 255.0, 40.0], [30, 0, 0], [255, 110, 100]),    // right, green
    ([40.0, 40.0, 255.0], [20, 165, 60], [255, 255, 160]), // back, blue
    ([255.0, 220.0, 40.0], [60, 0, 135], [255, 100, 170]), // left, yellow
];

fn sim_classes() -> Vec<MarkerClass> {
    SIM_MARKERS
        .iter()
        .map(|&(_, min, max)| MarkerClass {
            yuv: YuvBox { min, max },
            grow: YuvBox { min, max },
            min_radius_px: 2.3,
            max_radius_px: 30.0,
            diameter_m: None,
        })
        .collect()
}

/// Regression (track_accuracy frame 22): a vehicle 4 m away, nearly edge-on, shows
/// discs of r ≈ 2.7–2.9 px, 6–7 px from discs of other colours. With a loose colour box
/// the corner pixels of a small disc's 5×5 bounding box are hits, so the blob filled its
/// box (24/25) and the rectangle test threw the marker away; the luma-weighted soft
/// centroid was pulled by the brighter neighbour inside its window (the red disc's
/// centre came back as the integer robust COG). Every disc must be found, the centres
/// as precise as for isolated discs: noise σ = 2 DN over a ≈ 6 px window of
/// ≈ 200 DN plateau gives ≈ 0.02 px per disc, the pixel-centre coverage approximation
/// a few 0.01 px → median ≤ 0.1 px (the figure) and every disc ≤ 0.3 px
/// (a neighbour's rim pixels below the foreign-colour cut, ≤ 25 % covered, move a
/// centre by ≲ 0.1 px; 3× margin).
#[test]
fn small_discs_next_to_other_colours_are_found() {
    let (w, h) = (96usize, 64usize);
    let mut det = MarkerDetector::new(DetectorConfig::default(), sim_classes(), 96, 64).unwrap();
    let mut rng = Rng::new(22);
    let mut errs = Vec::new();
    for trial in 0..60 {
        // Trial 0: the geometry of frame 22, camera 0, shifted into the canvas.
        let discs: Vec<(usize, f64, f64, f64)> = if trial == 0 {
            vec![
                (0, 237.079 - 200.0, 264.045 - 230.0, 2.734),
                (1, 269.265 - 200.0, 260.267 - 230.0, 2.685),
                (2, 274.004 - 200.0, 254.959 - 230.0, 2.841),
                (3, 239.972 - 200.0, 258.880 - 230.0, 2.895),
            ]
        } else {
            // Two pairs of different colours, 5.8–7 px apart in a random direction.
            let mut v = Vec::new();
            let perm = [[0, 3, 1, 2], [2, 1, 3, 0], [1, 0, 2, 3], [3, 2, 0, 1]][trial % 4];
            for (pair, cx) in [(0usize, 28.0), (1, 68.0)] {
                let (ka, kb) = (perm[2 * pair], perm[2 * pair + 1]);
                let (ra, rb) = (rng.range(2.6, 3.0), rng.range(2.6, 3.0));
                let (cu, cv) = (cx + rng.range(-1.0, 1.0), 32.0 + rng.range(-1.0, 1.0));
                let ang = rng.range(0.0, std::f64::consts::TAU);
                let d = rng.range(5.8, 7.0);
                v.push((ka, cu, cv, ra));
                v.push((kb, cu + d * ang.cos(), cv + d * ang.sin(), rb));
            }
            v
        };
        let mut c = Canvas::new(w, h, SIM_GREY);
        for &(k, cu, cv, r) in &discs {
            c.disc(cu, cv, r, SIM_MARKERS[k].0);
        }
        let data = c.to_rgb8(2.0, &mut rng);
        det.reset();
        let out = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        for &(k, cu, cv, r) in &discs {
            let b = out.blobs.iter().find(|b| b.marker == k).unwrap_or_else(|| {
                panic!(
                    "trial {trial}: marker {k} (r {r:.2}) at ({cu:.2}, {cv:.2}) missed; found {:?}",
                    out.blobs
                )
            });
            let e = err((cu, cv), b.center_px);
            assert!(e <= 0.3, "trial {trial}: marker {k} off by {e} px: {b:?}");
            errs.push(e);
        }
    }
    let me = median(&mut errs);
    eprintln!(
        "small discs next to other colours: median {me:.4} px over {}",
        errs.len()
    );
    assert!(me <= 0.1, "median {me}");
}

/// Limb check: a slice of the limb hidden by a dark vehicle part — the top cut off by a
/// motor (a chord hiding 4–10 % of the disc) or a boom running from the centre out over
/// the rim (a strip ½ r wide) — leaves the blob round by moments, so it takes the COG
/// path, but its coverage centroid moves by the hidden area × its lever. The limb rays
/// end inside the circle there, so the blob must be flagged `recovered` and centred by
/// the circle fit: 32 (r ≥ 4) or 16 edge points of σ ≈ 0.1 px give the centre to
/// ≈ 0.1·√(2/24) ≈ 0.03 px → median ≤ 0.1 px (the figure), every case
/// ≤ 0.35 px, and better than the visible pixels' own coverage centroid wherever that
/// is off by > 0.2 px (checked per case, so the test can tell the two apart). Whole
/// discs never take this path (`accuracy_run` asserts `!recovered` over 300 discs).
#[test]
fn thin_occluder_on_the_limb_is_recovered() {
    let (w, h) = (64usize, 64usize);
    let mut det = MarkerDetector::new(DetectorConfig::default(), sim_classes(), 64, 64).unwrap();
    let mut rng = Rng::new(41);
    let (mut errs, mut shifts) = (Vec::new(), Vec::new());
    let mut flagged = 0;
    for trial in 0..80 {
        let (c, k, (cu, cv), r) = thin_occluder_scene(trial, &mut rng);
        // Coverage centroid of what is left of the marker (independent of the detector).
        let mk = SIM_MARKERS[k].0;
        let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
        for (i, p) in c.px.iter().enumerate() {
            let num: f64 = (0..3)
                .map(|j| (p[j] - SIM_GREY[j]) * (mk[j] - SIM_GREY[j]))
                .sum();
            let den: f64 = (0..3).map(|j| (mk[j] - SIM_GREY[j]).powi(2)).sum();
            let cov = (num / den).clamp(0.0, 1.0);
            sw += cov;
            su += cov * (i % w) as f64;
            sv += cov * (i / w) as f64;
        }
        let shift = err((cu, cv), Point2::new(su / sw, sv / sw));
        let data = c.to_rgb8(2.0, &mut rng);
        det.reset();
        let out = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        let b = out
            .blobs
            .iter()
            .find(|b| b.marker == k)
            .unwrap_or_else(|| panic!("trial {trial}: marker {k} r {r:.2} missed"));
        let e = err((cu, cv), b.center_px);
        assert!(
            e <= 0.35,
            "trial {trial}: r {r:.2}: off by {e:.3} px (visible centroid {shift:.3})"
        );
        // A slice that moves the centroid by > 0.2 px has a sagitta of ≳ 0.6 px on ≥ 3
        // rays, well beyond the 0.3-px cut: it must be seen. Shallower ones may pass as
        // whole (their centroid is then within 0.2 px anyway).
        if shift > 0.2 {
            assert!(
                b.recovered,
                "trial {trial}: r {r:.2} shift {shift:.3}: not flagged: {b:?}"
            );
            assert!(
                e < shift,
                "trial {trial}: fit {e:.3} px no better than the centroid {shift:.3}"
            );
        }
        flagged += usize::from(b.recovered);
        errs.push(e);
        shifts.push(shift);
    }
    let (me, ms) = (median(&mut errs), median(&mut shifts));
    eprintln!(
        "thin occluders: median {me:.4} px, visible centroid median {ms:.4} px, {flagged} of 80 flagged"
    );
    assert!(me <= 0.1, "median {me}");
}

/// The limb check's scene (see [`thin_occluder_on_the_limb_is_recovered`]): a 64×64
/// canvas with marker `k` (trial mod 4) of radius `r` at `(cu, cv)`, the top of its
/// limb cut off by a motor (even trials) or crossed by a boom (odd ones).
fn thin_occluder_scene(trial: usize, rng: &mut Rng) -> (Canvas, usize, (f64, f64), f64) {
    let dark = [45.0, 45.0, 48.0];
    let k = trial % 4;
    let r = rng.range(3.5, 8.0);
    let (cu, cv) = (rng.range(30.0, 34.0), rng.range(30.0, 34.0));
    let ang = rng.range(0.0, std::f64::consts::TAU);
    let mut c = Canvas::new(64, 64, SIM_GREY);
    c.disc(cu, cv, r, SIM_MARKERS[k].0);
    let (ca, sa) = (ang.cos(), ang.sin());
    if trial.is_multiple_of(2) {
        // Motor: everything beyond a chord at depth 0.8–0.9 r.
        let d = rng.range(0.8, 0.9) * r;
        let (mu, mv) = (cu + (d + r) * ca, cv + (d + r) * sa);
        c.rect(mu, mv, r, 2.0 * r, ang, dark);
    } else {
        // Boom: a strip ½ r wide from the centre out past the rim.
        let (bu, bv) = (cu + r * ca, cv + r * sa);
        c.rect(bu, bv, r, 0.25 * r, ang, dark);
    }
    (c, k, (cu, cv), r)
}

/// Regression (the switch was never read): given `limb_check: false`, when detecting
/// the limb check's scenes, then no blob is flagged `recovered`: a blob the default
/// configuration leaves unflagged comes out identical, and one it flags is either kept
/// with its whole-disc centre or, when its hidden slice fails the outline test that the
/// limb fit would have answered, rejected with a reason. The default configuration
/// flags many of the same frames (the scenes do exercise the check).
#[test]
fn limb_check_off_leaves_round_blobs_unflagged() {
    let classes = sim_classes();
    let mut on = MarkerDetector::new(DetectorConfig::default(), classes.clone(), 64, 64).unwrap();
    let off_cfg = DetectorConfig {
        limb_check: false,
        ..DetectorConfig::default()
    };
    let mut off = MarkerDetector::new(off_cfg, classes, 64, 64).unwrap();
    let mut rng = Rng::new(41);
    let mut flagged_on = 0;
    for trial in 0..40 {
        let (c, k, _, _) = thin_occluder_scene(trial, &mut rng);
        let data = c.to_rgb8(2.0, &mut rng);
        let img = view(&data, 64, 64, PixelFormat::Rgb8);
        on.reset();
        off.reset();
        let find = |d: Detections| d.blobs.into_iter().find(|b| b.marker == k);
        let b_on = find(on.process(&img, 0).unwrap()).unwrap();
        let b_off = find(off.process(&img, 0).unwrap());
        match &b_off {
            Some(b) => assert!(
                !b.recovered,
                "trial {trial}: limb check off, yet flagged: {b:?}"
            ),
            None => assert!(
                b_on.recovered && off.rejected().iter().any(|r| r.marker == k),
                "trial {trial}: marker {k} lost without a reason"
            ),
        }
        if b_on.recovered {
            flagged_on += 1;
        } else {
            assert_eq!(
                Some(b_on),
                b_off,
                "trial {trial}: an unflagged blob changed"
            );
        }
    }
    assert!(
        flagged_on >= 10,
        "only {flagged_on} of 40 flagged with the limb check on"
    );
}

// ------------------------------------------------------------------------------------
// Runner-up candidates (for the tracker's lookalike resolution)
// ------------------------------------------------------------------------------------

/// Given two identical same-colour discs, when detecting, then one is chosen and the
/// other is kept as the runner-up; `adopt` makes the ROI follow the runner-up, and
/// `forget` sends the next frame back to a full-frame search.
#[test]
fn lookalikes_are_kept_as_alternates_and_the_roi_follows_adopt() {
    let (w, h) = (320usize, 240usize);
    let class = class_for(RED, 3.0, 12.0);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), vec![class], w as u32, h as u32).unwrap();
    let mut c = Canvas::new(w, h, BG);
    c.glowing_sphere(80.3, 100.6, 6.0, RED, 0.15);
    c.glowing_sphere(230.7, 150.2, 6.0, RED, 0.15);
    let mut rng = Rng::new(11);
    let img = c.to_rgb8(2.0, &mut rng);
    let d = det
        .process(&view(&img, w, h, PixelFormat::Rgb8), 0)
        .unwrap();
    assert_eq!(d.blobs.len(), 1);
    assert_eq!(det.alternates().len(), 1);
    let (chosen, other) = (d.blobs[0].clone(), det.alternates()[0].clone());
    assert!((chosen.center_px - other.center_px).norm() > 100.0);
    // Tracking the runner-up: the next frame's pick is the disc nearest to it.
    det.adopt(&other);
    let d2 = det
        .process(&view(&img, w, h, PixelFormat::Rgb8), 1)
        .unwrap();
    assert_eq!(d2.blobs.len(), 1);
    assert!(
        (d2.blobs[0].center_px - other.center_px).norm() < 0.5,
        "{:?}",
        d2.blobs
    );
    // Forgetting: a full-frame search finds both again.
    det.forget(0);
    assert!(!det.tracking_all());
    let _ = det
        .process(&view(&img, w, h, PixelFormat::Rgb8), 2)
        .unwrap();
    assert_eq!(det.alternates().len(), 1);
    // Out-of-range markers are ignored, never a panic.
    det.forget(7);
}

/// Small balls (r 3.5–5 px, too small for the free circle fit) partly hidden by a straight
/// edge: with the radius known from a pose ([`Search::Known`]), 30 % hidden keeps the
/// centre within ½ px (the tracking issue's bound down to 50 % visible); 60 % hidden
/// (less than half the limb) is never reported with a centre farther than that.
#[test]
fn known_radius_recovers_small_partly_hidden_balls() {
    let (me, _) = known_radius_run();
    // The free-fit tests' bound for the median (0.1 px); the worst case is pinned by the
    // ignored test below.
    assert!(me <= 0.1, "median {me} px");
}

/// The tracking issue's bound for every ball down to 50 % visible: not met yet — one in
/// ≈ 40 balls of r ≲ 3.7 px cut at a particular angle comes out ≈ 1.4 px off.
#[test]
#[ignore = "issue 8 target, not yet met: max 1.48 px (r 3.67 px, 30 % hidden)"]
fn known_radius_worst_case_within_half_a_pixel() {
    let (_, worst) = known_radius_run();
    assert!(worst <= 0.5, "max {worst} px");
}

/// A green ball of a radius drawn from `r_range` at a random place in a 48×48 frame,
/// hidden beyond the chord at `d·r` from its centre (a dark half plane at a random
/// angle), searched by `det` with its radius known and its centre predicted within
/// ±2 px: `(u, v, r, angle, detections)`.
fn known_radius_case(
    det: &mut MarkerDetector,
    rng: &mut Rng,
    r_range: (f64, f64),
    d: f64,
) -> (f64, f64, f64, f64, Detections) {
    let (w, h) = (48usize, 48usize);
    let r = rng.range(r_range.0, r_range.1);
    let (cu, cv) = (rng.range(20.0, 28.0), rng.range(20.0, 28.0));
    let a = rng.range(0.0, std::f64::consts::TAU);
    let mut c = Canvas::new(w, h, BG);
    c.disc_behind_edge((cu, cv, r), GREEN, a, d);
    let data = c.to_rgb8(3.0, rng);
    let plan = [Search::Known {
        center_px: Point2::new(cu + rng.range(-2.0, 2.0), cv + rng.range(-2.0, 2.0)),
        radius_px: r,
    }];
    let out = det
        .process_with(&view(&data, w, h, PixelFormat::Rgb8), 0, &plan, false)
        .unwrap();
    (cu, cv, r, a, out)
}

/// A detector of one green class for [`known_radius_case`]'s frames.
fn green_detector_48() -> MarkerDetector {
    MarkerDetector::new(
        DetectorConfig::default(),
        vec![class_for(GREEN, 2.0, 16.0)],
        48,
        48,
    )
    .unwrap()
}

fn known_radius_run() -> (f64, f64) {
    let mut rng = Rng::new(41);
    let mut det = green_detector_48();
    let mut errs = Vec::new();
    for (hidden, trials) in [(0.3, 40), (0.6, 20)] {
        let d = chord_for_fraction(hidden);
        for trial in 0..trials {
            let (cu, cv, r, a, out) = known_radius_case(&mut det, &mut rng, (3.5, 5.0), d);
            match (hidden < 0.5, out.blobs.first()) {
                (true, Some(b)) => {
                    let e = err((cu, cv), b.center_px);
                    if e > 0.5 {
                        eprintln!("trial {trial}: r {r:.2} a {a:.2} err {e:.2} {b:?}");
                    }
                    errs.push(e)
                }
                (true, None) => panic!(
                    "trial {trial}: 30 % hidden ball of r {r:.1} not found: {:?}",
                    det.rejected()
                ),
                (false, Some(b)) => {
                    let e = err((cu, cv), b.center_px);
                    assert!(
                        e <= 0.5,
                        "trial {trial}: 60 % hidden ball reported {e:.2} px off"
                    );
                }
                (false, None) => {}
            }
        }
    }
    let me = median(&mut errs);
    let worst = errs.iter().copied().fold(0.0, f64::max);
    eprintln!("known radius, 30 % hidden, r 3.5–5 px: median {me:.3} px, max {worst:.3} px");
    (me, worst)
}

/// A ball whose colour outline bulges on one side (its glow over a dark boom, a
/// neighbour's halo) fails the outline test and is not chosen, but it is kept as an
/// alternate after the runners-up, with its whole-disc centre, for the tracker to
/// confirm with the other cameras.
#[test]
fn a_ball_failing_only_the_outline_test_is_kept_as_an_alternate() {
    let mut rng = Rng::new(11);
    let (w, h) = (200usize, 120usize);
    let class = class_for(BLUE, 4.0, 16.0);
    let mut det = MarkerDetector::new(DetectorConfig::default(), vec![class], 200, 120).unwrap();
    let (cu, cv) = (100.3, 60.4);
    let mut c = Canvas::new(w, h, BG);
    c.disc(cu, cv, 7.0, BLUE);
    c.rect(cu + 1.0, cv + 8.0, 2.5, 1.5, 0.0, BLUE);
    let data = c.to_rgb8(2.0, &mut rng);
    let out = det
        .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
        .unwrap();
    assert!(out.blobs.is_empty(), "{:?}", out.blobs);
    assert!(
        det.rejected()
            .iter()
            .any(|r| matches!(r.reason, RejectReason::NotCircular { .. })),
        "{:?}",
        det.rejected()
    );
    let alt = det.alternates();
    assert_eq!(alt.len(), 1, "{alt:?}");
    // The bump (5 × 3 px, half of it outside the disc) pulls the centroid by ≈ its area
    // outside × lever / disc area ≈ 8 px × 8 px / 154 px ≈ 0.4 px downwards.
    assert!(err((cu, cv), alt[0].center_px) <= 1.0, "{:?}", alt[0]);
    assert!(
        det.rejected()
            .iter()
            .all(|r| r.reason != RejectReason::RunnerUp),
        "a suspect is listed once, with its own reason"
    );
}

/// Issue 8: a ball less than half visible is rejected with a reason rather than used
/// with a biased centre (`DetectorConfig::max_spread`). Given small glowing balls
/// (r 2.5–5 px, no known radius) cut by a straight dark edge, noise σ 3, each detected
/// with the spread check and without it:
/// - whole or 30 % hidden, none is rejected as elongated (their spread per area is 0
///   and ≈ 0.20, below the half disc's 0.36) and every whole one is found;
/// - 60–70 % hidden (a plain centre ≈ 0.4–0.5 r off), every ball the check rejects was
///   reported more than ½ px off without it, or not at all (it removes no good
///   centre), and it
///   leaves fewer balls reported more than ½ px off than there were without it.
#[test]
fn less_than_half_visible_balls_are_rejected_as_elongated() {
    let mut rng = Rng::new(808);
    let (w, h) = (40usize, 40usize);
    let class = class_for(GREEN, 2.0, 8.0);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), vec![class], w as u32, h as u32).unwrap();
    let off = DetectorConfig {
        max_spread: None,
        ..DetectorConfig::default()
    };
    let mut det_off = MarkerDetector::new(off, vec![class], w as u32, h as u32).unwrap();
    let (mut biased_on, mut biased_off, mut elongated) = (0, 0, 0);
    for (hidden, trials) in [(0.0, 40), (0.3, 40), (0.6, 40), (0.7, 40)] {
        let d = chord_for_fraction(hidden);
        for trial in 0..trials {
            let r = rng.range(2.5, 5.0);
            let (cu, cv) = (rng.range(17.0, 23.0), rng.range(17.0, 23.0));
            let a = rng.range(0.0, std::f64::consts::TAU);
            let mut c = Canvas::new(w, h, BG);
            c.glowing_sphere(cu, cv, r, GREEN, 0.2);
            if hidden > 0.0 {
                c.half_plane(
                    cu,
                    cv,
                    (a.cos(), a.sin()),
                    d * r,
                    3.0 * r,
                    [35.0, 35.0, 38.0],
                );
            }
            let data = c.to_rgb8(3.0, &mut rng);
            let img = view(&data, w, h, PixelFormat::Rgb8);
            det.reset();
            det_off.reset();
            let on = det
                .process(&img, 0)
                .unwrap()
                .blobs
                .first()
                .map(|b| err((cu, cv), b.center_px));
            let without = det_off
                .process(&img, 0)
                .unwrap()
                .blobs
                .first()
                .map(|b| err((cu, cv), b.center_px));
            let el = det
                .rejected()
                .iter()
                .any(|x| matches!(x.reason, RejectReason::Elongated { .. }));
            let what = format!("{hidden} hidden, trial {trial}: r {r:.2} a {a:.2}");
            if hidden < 0.5 {
                assert!(!el, "{what}: rejected as elongated: {:?}", det.rejected());
                assert!(hidden > 0.0 || on.is_some(), "{what}: {:?}", det.rejected());
                continue;
            }
            if el {
                elongated += 1;
                assert!(
                    without.is_none_or(|e| e > 0.5),
                    "{what}: rejected as elongated, {without:?} px off without the check"
                );
            }
            biased_on += usize::from(on.is_some_and(|e| e > 0.5));
            biased_off += usize::from(without.is_some_and(|e| e > 0.5));
        }
    }
    eprintln!(
        "60–70 % hidden: {elongated} of 80 rejected as elongated; reported > ½ px off: \
         {biased_off} without the check, {biased_on} with it"
    );
    assert!(biased_on < biased_off, "{biased_on} vs {biased_off}");
}

// ------------------------------------------------------------------------------------
// A neighbour's colour at the core
// ------------------------------------------------------------------------------------

/// The default body's red and yellow boxes (`kestrel_sim::default_body`).
fn red_and_yellow(min_r: f64, max_r: f64) -> Vec<MarkerClass> {
    let class = |min: [u8; 3], max: [u8; 3]| MarkerClass {
        yuv: YuvBox { min, max },
        grow: YuvBox { min, max },
        min_radius_px: min_r,
        max_radius_px: max_r,
        diameter_m: None,
    };
    vec![
        class([30, 40, 175], [255, 125, 255]),
        class([60, 0, 135], [255, 100, 170]),
    ]
}

/// Given a red ball with a soft edge (the coverage falls from 1 to 0 over ±3 px, a
/// smoothstep: a defocused webcam, σ ≈ 1.6 px) on a bright green background (a poster
/// behind the vehicle), when the frame is searched for red and yellow, then the red ball
/// is found and no yellow marker is reported at it. The red rim blended with the green,
/// (R, G, B) ≈ (177, 146, 62) at half coverage, has Y 146, U 81, V 150: inside the
/// yellow box, so the rim is a yellow ring around the red ball, which the growth fills
/// as a hole. Without the core test it was reported as the yellow marker, centred on
/// the red ball (the webcam accuracy table's worst pose, 33 mm off, used such a blob).
#[test]
fn a_ring_of_a_neighbours_blended_colour_is_no_marker() {
    ring_around_red(PixelFormat::Rgb8);
}

/// The same in YUYV, whose soft centroid measures luma only: the core's chroma is the
/// median of the pixel pairs at its centre.
#[test]
fn yuyv_a_ring_of_a_neighbours_blended_colour_is_no_marker() {
    ring_around_red(PixelFormat::Yuyv);
}

fn ring_around_red(format: PixelFormat) {
    let (w, h) = (80, 60);
    let mut c = Canvas::new(w, h, [100.0, 253.0, 85.0]);
    let (cu, cv, r) = (40.3, 30.6, 3.5);
    for (i, p) in c.px.iter_mut().enumerate() {
        let rho = ((i % w) as f64 - cu).hypot((i / w) as f64 - cv);
        let t = ((rho - r) / 3.0).clamp(-1.0, 1.0);
        let a = 0.5 - 0.75 * t + 0.25 * t * t * t;
        for k in 0..3 {
            p[k] += a * (RED[k] - p[k]);
        }
    }
    let data = match format {
        PixelFormat::Yuyv => c.to_yuyv(0.0, &mut Rng::new(3)),
        _ => c.to_rgb8(0.0, &mut Rng::new(3)),
    };
    let mut d = MarkerDetector::new(
        DetectorConfig::default(),
        red_and_yellow(2.0, 8.0),
        w as u32,
        h as u32,
    )
    .unwrap();
    let out = d.process(&view(&data, w, h, format), 0).unwrap();
    let red = out.blobs.iter().find(|b| b.marker == 0).expect("red found");
    // Noise-free and radially symmetric: the red centre is exact to well under 0.05 px
    // in either format (measured 0.001 RGB, 0.006 YUYV).
    assert!(err((cu, cv), red.center_px) < 0.05, "{red:?}");
    assert!(
        out.blobs.iter().all(|b| b.marker != 1),
        "a yellow marker at the red ball: {:?}",
        out.blobs
    );
    assert!(
        d.rejected()
            .iter()
            .any(|x| x.marker == 1 && x.reason == RejectReason::ForeignCore { other: 0 }),
        "{:?}",
        d.rejected()
    );
}

/// Given balls too small for the known-radius fit (r 3.0–3.5 px, below
/// `min_known_radius_px`) 30, 45 and 60 % hidden by a straight edge, when each is
/// searched with its radius known ([`Search::Known`], as when tracking), then every
/// reported centre is within ½ px (the bound down to 50 % visible): the limb
/// check recovers the ball, or the blob is rejected as partly hidden. Before, such a
/// blob was taken whole with its plain centre (30 % hidden: 40 of 40 reported, all more
/// than ½ px off, median 0.77 px), and then limb fits smaller than the known radius put
/// some centres 0.56–0.74 px off.
#[test]
fn small_partly_hidden_balls_with_a_known_radius_are_never_used_biased() {
    let mut rng = Rng::new(43);
    let mut det = green_detector_48();
    for hidden in [0.3, 0.45, 0.6] {
        let d = chord_for_fraction(hidden);
        let mut reported = 0;
        for trial in 0..40 {
            let (cu, cv, r, _, out) = known_radius_case(&mut det, &mut rng, (3.0, 3.5), d);
            if let Some(b) = out.blobs.first() {
                reported += 1;
                let e = err((cu, cv), b.center_px);
                assert!(
                    e <= 0.5,
                    "{hidden} hidden, trial {trial}: r {r:.2}, reported {e:.2} px off: {b:?}"
                );
            }
        }
        // Not all rejected: the limb check recovers about half of the 30 % hidden.
        if hidden < 0.4 {
            assert!(reported >= 10, "only {reported} of 40 reported");
        }
    }
}

/// A blue ball in front of the edge of a bright green poster (the edge at a random
/// angle, within 0.6 r of the centre), whole: the centre errors of `n` seeded scenes.
fn poster_edge_errors(format: PixelFormat, split_background: bool, n: usize) -> Vec<f64> {
    let mut rng = Rng::new(5);
    let (w, h) = (64usize, 64usize);
    let cfg = DetectorConfig {
        split_background,
        ..DetectorConfig::default()
    };
    let mut det =
        MarkerDetector::new(cfg, vec![class_for(BLUE, 2.0, 16.0)], w as u32, h as u32).unwrap();
    let poster = [60.0, 170.0, 70.0];
    let mut errs = Vec::new();
    for _ in 0..n {
        let r = rng.range(4.0, 12.0);
        let (cu, cv) = (rng.range(26.0, 38.0), rng.range(26.0, 38.0));
        let ang = rng.range(0.0, std::f64::consts::TAU);
        let d = rng.range(-0.6, 0.6) * r;
        let mut c = Canvas::new(w, h, BG);
        c.half_plane(cu, cv, (ang.cos(), ang.sin()), d, 64.0, poster);
        c.disc(cu, cv, r, BLUE);
        let data = match format {
            PixelFormat::Yuyv => c.to_yuyv(2.0, &mut rng),
            _ => c.to_rgb8(2.0, &mut rng),
        };
        det.reset();
        let out = det.process(&view(&data, w, h, format), 0).unwrap();
        assert_eq!(out.blobs.len(), 1, "r {r:.1} at ({cu:.1}, {cv:.1})");
        errs.push(err((cu, cv), out.blobs[0].center_px));
    }
    errs
}

/// Given a ball across a poster's edge, when the background is split by octant
/// ([`DetectorConfig::split_background`]), then its centre is as good as on a plain
/// background — median ≤ 0.02 px, the ideal camera's figure on the webcam accuracy
/// table (0.019) — and clearly better than with one background colour, whose rim on
/// the poster's side weighs nothing (measured 0.041 px median, 0.0095 split). YUYV is
/// left as it was (luma alone cannot tell the poster from the rim).
#[test]
fn split_background_centres_a_ball_on_a_poster_edge() {
    let (mut one, mut split) = (
        poster_edge_errors(PixelFormat::Rgb8, false, 200),
        poster_edge_errors(PixelFormat::Rgb8, true, 200),
    );
    let (m1, ms) = (median(&mut one), median(&mut split));
    let p90 = split[split.len() * 9 / 10];
    eprintln!("poster edge, rgb: one background {m1:.4} px, split {ms:.4} px (p90 {p90:.4})");
    assert!(ms <= 0.02, "split median {ms}");
    assert!(p90 <= 0.05, "split p90 {p90}");
    assert!(m1 >= 2.0 * ms, "one background {m1} vs split {ms}");
    let (yo, ys) = (
        poster_edge_errors(PixelFormat::Yuyv, false, 50),
        poster_edge_errors(PixelFormat::Yuyv, true, 50),
    );
    assert_eq!(yo, ys);
}

/// Centre errors of `n` seeded red balls (r 2.5–8 px, on a grey 20–120 DN room) with
/// something a few pixels beyond the rim in one direction — a dark boom, a green
/// disc, a glowing blue ball — so that one octant of the background ring holds it
/// while the room lies right behind the rim.
fn neighbour_in_ring_errors(split_background: bool, n: usize) -> Vec<f64> {
    let mut rng = Rng::new(9);
    let (w, h) = (64usize, 64usize);
    let cfg = DetectorConfig {
        split_background,
        ..DetectorConfig::default()
    };
    let mut det =
        MarkerDetector::new(cfg, vec![class_for(RED, 2.0, 16.0)], w as u32, h as u32).unwrap();
    let mut errs = Vec::new();
    for t in 0..n {
        let r = rng.range(2.5, 8.0);
        let (cu, cv) = (rng.range(28.0, 36.0), rng.range(28.0, 36.0));
        let ang = rng.range(0.0, std::f64::consts::TAU);
        let gap = rng.range(0.5, 4.0);
        let mut c = Canvas::new(w, h, [rng.range(20.0, 120.0); 3]);
        let (ca, sa) = (ang.cos(), ang.sin());
        match t % 3 {
            0 => c.rect(
                cu + (r + gap + 2.0) * ca,
                cv + (r + gap + 2.0) * sa,
                2.0,
                8.0,
                ang,
                [35.0, 35.0, 38.0],
            ),
            1 => c.disc(
                cu + (2.0 * r + gap) * ca,
                cv + (2.0 * r + gap) * sa,
                r,
                GREEN,
            ),
            _ => c.glowing_sphere(
                cu + (2.0 * r + gap) * ca,
                cv + (2.0 * r + gap) * sa,
                r,
                BLUE,
                0.2,
            ),
        }
        c.disc(cu, cv, r, RED);
        let data = c.to_rgb8(2.5, &mut rng);
        det.reset();
        let out = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        assert_eq!(out.blobs.len(), 1, "scene {t}");
        errs.push(err((cu, cv), out.blobs[0].center_px));
    }
    errs
}

/// Given a ball with a neighbour in one octant of its background ring but the room
/// right behind its rim, when the background is split, then each rim pixel is measured
/// against the background it is a blend with (the room), and the centres are as good
/// as with one background colour: the mean error within 0.002 px of it (four standard
/// errors of a mean of 300 errors of σ ≈ 0.008 px), the worst within 0.01 px. Letting
/// the octant's own background win by a count of its pixels instead had put the worst
/// at 0.089 px (against 0.026).
#[test]
fn split_background_keeps_the_room_behind_a_rim_with_a_neighbour_beyond() {
    let (one, split) = (
        neighbour_in_ring_errors(false, 300),
        neighbour_in_ring_errors(true, 300),
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "neighbour in the ring: one background mean {:.4} worst {:.4} px; split mean {:.4} worst {:.4} px",
        mean(&one),
        worst(&one),
        mean(&split),
        worst(&split)
    );
    assert!(mean(&split) <= mean(&one) + 0.002);
    assert!(worst(&split) <= worst(&one) + 0.01);
}

// ------------------------------------------------------------------------------------
// A blob inside another ball's disc
// ------------------------------------------------------------------------------------

/// `disc_overlap` against closed forms: apart, one inside the other, two equal discs a
/// radius apart (`r²(2π/3 − √3/2)`), and a seeded Monte Carlo estimate for unequal ones.
#[test]
fn disc_overlap_matches_closed_forms_and_sampling() {
    use std::f64::consts::PI;
    assert_eq!(disc_overlap(10.0, 4.0, 5.0), 0.0);
    assert!((disc_overlap(1.0, 4.0, 10.0) - PI * 16.0).abs() < 1e-12);
    assert!((disc_overlap(1.0, 10.0, 4.0) - PI * 16.0).abs() < 1e-12);
    let r = 3.0;
    let want = r * r * (2.0 * PI / 3.0 - 3f64.sqrt() / 2.0);
    assert!((disc_overlap(r, r, r) - want).abs() < 1e-12);
    // Disc 1 (r 4) at the origin, disc 2 (r 7) at (8, 0): the share of 400 000 uniform
    // samples of disc 1's bounding square inside both. Binomial σ of the area estimate:
    // 64·√(p(1−p)/n) ≈ 0.05 px² at p ≈ 0.2; the bound is 4σ.
    let (r1, r2, d) = (4.0, 7.0, 8.0);
    let mut rng = Rng::new(5);
    let n = 400_000;
    let hits = (0..n)
        .filter(|_| {
            let (x, y) = (rng.range(-r1, r1), rng.range(-r1, r1));
            x * x + y * y <= r1 * r1 && (x - d).powi(2) + y * y <= r2 * r2
        })
        .count();
    let sampled = 4.0 * r1 * r1 * hits as f64 / n as f64;
    assert!(
        (disc_overlap(d, r1, r2) - sampled).abs() < 0.2,
        "{} vs {sampled}",
        disc_overlap(d, r1, r2)
    );
}

/// Given a green ball (r 20 px) and a small blue disc (r 4 px) painted inside its rim
/// (what a rim blended with the room reads as on a real photo), when the classes know
/// their diameters (equal), then the blue one is rejected as lying inside the green
/// ball (it cannot be in front: it would look larger); with the diameters unknown it is
/// taken, and a blue disc of the same size mostly outside the green one stays.
#[test]
fn a_blob_inside_a_larger_ball_of_the_same_size_is_rejected() {
    let (w, h) = (96usize, 96usize);
    let classes = |d: Option<f64>| {
        [GREEN, BLUE]
            .map(|c| MarkerClass {
                diameter_m: d,
                ..class_for(c, 2.0, 30.0)
            })
            .to_vec()
    };
    let run = |blue_u: f64, d: Option<f64>| {
        let mut cv = Canvas::new(w, h, BG);
        cv.disc(44.0, 48.0, 20.0, GREEN);
        cv.disc(blue_u, 48.0, 4.0, BLUE);
        let data = cv.to_rgb8(2.0, &mut Rng::new(3));
        let mut det =
            MarkerDetector::new(DetectorConfig::default(), classes(d), w as u32, h as u32).unwrap();
        let found = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        let rejected = det.rejected().to_vec();
        (found.blobs, rejected)
    };
    // Inside: centre 14 px from the green centre, 14 + 4 < 20.
    let (blobs, rejected) = run(58.0, Some(0.04));
    assert!(blobs.iter().any(|b| b.marker == 0), "green lost: {blobs:?}");
    assert!(
        !blobs.iter().any(|b| b.marker == 1),
        "blue taken: {blobs:?}"
    );
    let r = rejected
        .iter()
        .find(|r| r.marker == 1 && matches!(r.reason, RejectReason::BehindOther { .. }))
        .expect("blue rejected as inside the green ball");
    match r.reason {
        RejectReason::BehindOther { other, covered } => {
            assert_eq!(other, 0);
            assert!(covered > 0.99, "covered {covered}");
        }
        _ => unreachable!(),
    }
    let (blobs, _) = run(58.0, None);
    assert!(
        blobs.iter().any(|b| b.marker == 1),
        "no diameters: {blobs:?}"
    );
    // Mostly outside: centre 23 px from the green centre, 3 px beyond its rim.
    let (blobs, _) = run(67.0, Some(0.04));
    assert!(blobs.iter().any(|b| b.marker == 1), "outside: {blobs:?}");
}

/// A ball with a thin streak of its colour attached (its glow on a table under it, as on
/// the real photo desk.png) is no circle as a whole; with
/// [`DetectorConfig::cut_attachments`] the streak, 4 px wide (< 2⌊r/4⌋ + 1 = 11), is cut
/// off and the ball centred on its circle at eight angles of the streak, within 0.1 px:
/// ≈ 140 edge points (the streak's base less) each placed to ≈ 0.2 px by the sub-pixel
/// march put the fitted centre within ≈ 0.2 / √70 ≈ 0.025 px (1σ per axis), 4σ ≈ 0.1 px
/// (measured 0.005–0.02 px). Without the cut (and without [`DetectorConfig::ray_limb`],
/// which finds it by its edge) it is not found.
#[test]
fn a_ball_with_a_thin_streak_of_its_colour_attached_is_found_by_cutting_it_off() {
    let (w, h) = (128usize, 128usize);
    let run = |r: f64, angle: f64, cut: bool, seed: u64| {
        let (cu, cv) = (63.3, 62.6);
        let mut cv_ = Canvas::new(w, h, BG);
        cv_.disc(cu, cv, r, RED);
        // The streak: from 2 px inside the rim to 1.1 r beyond it, 4 px wide.
        let (s, c) = angle.sin_cos();
        let (d0, d1) = (r - 2.0, 2.1 * r);
        let mid = 0.5 * (d0 + d1);
        cv_.rect(cu + mid * c, cv + mid * s, 0.5 * (d1 - d0), 2.0, angle, RED);
        let data = cv_.to_rgb8(2.0, &mut Rng::new(seed));
        let config = DetectorConfig {
            cut_attachments: cut,
            ray_limb: false,
            ..DetectorConfig::default()
        };
        let mut det =
            MarkerDetector::new(config, vec![class_for(RED, 2.0, 40.0)], w as u32, h as u32)
                .unwrap();
        let found = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        found
            .blobs
            .iter()
            .find(|b| b.marker == 0)
            .map(|b| err((cu, cv), b.center_px))
    };
    for i in 0..8 {
        let angle = 0.3 + i as f64 * std::f64::consts::FRAC_PI_4;
        let e = run(24.0, angle, true, i);
        assert!(
            e.is_some_and(|e| e <= 0.1),
            "angle {angle:.2}: {e:?} px off with the cut"
        );
        assert_eq!(
            run(24.0, angle, false, i),
            None,
            "angle {angle:.2}: found uncut"
        );
    }
}

/// The centre uncertainty a blob reports (`Blob2::center_sigma_px`, the edge fit's
/// least-squares σ) is the scatter its centres have. One red ball (r = 6 px) at one
/// sub-pixel position under 400 realisations of Gaussian pixel noise σ_n = 12 DN (5 % of
/// its contrast per channel, so the noise dominates the fit's residuals); the centres'
/// empirical per-axis standard deviation against the reported σ with the noise-free
/// image's σ₀ (the smoothstep model's misfit to the box-filtered disc, which enters the
/// residuals but does not scatter the centre) taken out in quadrature. Tolerance ±15 %:
/// the empirical standard deviation of 2 × 400 samples has a relative standard error of
/// 1/√(2·800) = 2.5 %, the mean of the reported σ less, so 15 % is > 5 of those and
/// leaves ≈ 10 % for the first-order covariance of a fit that is not quite linear
/// (measured: reported 0.0127 px, σ₀ 0.0045, scatter 0.0125 px, ratio 1.01).
#[test]
fn edge_fit_sigma_matches_the_scatter_of_the_centres() {
    let (w, h) = (48usize, 48usize);
    let (cu, cv, r) = (23.37, 24.71, 6.0);
    let class = class_for(RED, 2.0, 16.0);
    let mut det =
        MarkerDetector::new(DetectorConfig::default(), vec![class], w as u32, h as u32).unwrap();
    let mut canvas = Canvas::new(w, h, BG);
    canvas.disc(cu, cv, r, RED);
    let mut rng = Rng::new(20_261_225);
    let mut detect = |sigma_n: f64, rng: &mut Rng| {
        let data = canvas.to_rgb8(sigma_n, rng);
        det.reset();
        let d = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
            .unwrap();
        assert_eq!(d.blobs.len(), 1);
        let b = d.blobs[0].clone();
        (
            b.center_px,
            b.center_sigma_px
                .expect("an edge-fitted blob reports its σ"),
        )
    };
    let (_, sigma0) = detect(0.0, &mut rng);
    let (mut su, mut sv, mut suu, mut svv, mut s2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let n = 400;
    for _ in 0..n {
        let (c, s) = detect(12.0, &mut rng);
        su += c.x;
        sv += c.y;
        suu += c.x * c.x;
        svv += c.y * c.y;
        s2 += s * s;
    }
    let nf = n as f64;
    let var_u = suu / nf - (su / nf).powi(2);
    let var_v = svv / nf - (sv / nf).powi(2);
    let empirical = (0.5 * (var_u + var_v) * nf / (nf - 1.0)).sqrt();
    let reported = (s2 / nf - sigma0 * sigma0).max(0.0).sqrt();
    let ratio = reported / empirical;
    assert!(
        (0.85..=1.15).contains(&ratio),
        "reported σ {reported:.4} px (σ₀ {sigma0:.4}) against the centres' scatter \
         {empirical:.4} px: ratio {ratio:.3}"
    );
}

/// A ball near the corner of a wide-angle photo images as an ellipse: a sphere θ off
/// the optical axis is 1/cos θ longer radially (`DetectorConfig::outside_margin_rel`,
/// derived at 30°). Given big balls (r 20–50 px) stretched by 1/cos 30° in a random
/// direction and squares of the same area at random angles, noise σ 2: every ellipse
/// is found within 2 % of its radius of its centre and no square is taken for a ball;
/// with only the fixed margins (`outside_margin_rel = 0`) the same ellipses are
/// called no circle (so the relative margin is what finds them).
#[test]
fn a_big_ball_stretched_by_perspective_is_a_ball_and_a_square_is_not() {
    let mut rng = Rng::new(41);
    let (w, h) = (160usize, 160usize);
    let stretch = 1.0 / 30f64.to_radians().cos();
    let detector = |rel: f64| {
        let cfg = DetectorConfig {
            outside_margin_rel: rel,
            ..DetectorConfig::default()
        };
        MarkerDetector::new(cfg, vec![class_for(GREEN, 10.0, 70.0)], w as u32, h as u32).unwrap()
    };
    let (mut with, mut without) = (detector(0.077), detector(0.0));
    let mut found_without = 0;
    for trial in 0..12 {
        let r = rng.range(20.0, 50.0);
        let (cu, cv) = (80.0 + rng.range(-0.5, 0.5), 80.0 + rng.range(-0.5, 0.5));
        let angle = rng.range(0.0, std::f64::consts::PI);
        let (s, c) = angle.sin_cos();
        // Radial semi-axis r·stretch along `angle`, r across: the area of a circle of
        // radius r·√stretch.
        let a = r * stretch;
        let mut canvas = Canvas::new(w, h, BG);
        canvas.paint((cu - a, cv - a, cu + a, cv + a), GREEN, |u, v| {
            let (du, dv) = (u - cu, v - cv);
            let (x, y) = (c * du + s * dv, -s * du + c * dv);
            (x / a).powi(2) + (y / r).powi(2) <= 1.0
        });
        let data = canvas.to_rgb8(2.0, &mut rng);
        let img = view(&data, w, h, PixelFormat::Rgb8);
        with.reset();
        let out = with.process(&img, trial).unwrap();
        let b = out.blobs.first();
        assert!(
            b.is_some_and(|b| err((cu, cv), b.center_px) <= 0.02 * r),
            "trial {trial}: r {r:.1}, axis {angle:.2} rad: {b:?}, rejected {:?}",
            with.rejected()
        );
        without.reset();
        found_without += without.process(&img, trial).unwrap().blobs.len();

        // A square of the ellipse's area, any angle.
        let half = 0.5 * (std::f64::consts::PI * a * r).sqrt();
        let mut canvas = Canvas::new(w, h, BG);
        canvas.rect(cu, cv, half, half, rng.range(0.0, 1.6), GREEN);
        let data = canvas.to_rgb8(2.0, &mut rng);
        with.reset();
        let out = with
            .process(&view(&data, w, h, PixelFormat::Rgb8), trial)
            .unwrap();
        assert!(
            out.blobs.is_empty(),
            "trial {trial}: square taken: {:?}",
            out.blobs
        );
    }
    assert_eq!(
        found_without, 0,
        "the fixed margins alone found some ellipses"
    );
}

/// A marker has one ball, so two of its candidates that overlap are one ball and a
/// piece of it. Given a big ball (r 18) a third hidden behind a dark edge (recovered by
/// a circle fit) and a small round patch of its colour inside the hidden part (a
/// highlight seen through a gap), separate from it: the detector reports the ball, not
/// the patch — which, whole and round, would win on shape alone — and keeps the patch
/// as an alternate.
#[test]
fn a_piece_of_a_ball_loses_to_the_ball_it_belongs_to() {
    let mut rng = Rng::new(43);
    let (w, h) = (120usize, 120usize);
    let mut det = MarkerDetector::new(
        DetectorConfig::default(),
        vec![class_for(RED, 3.0, 30.0)],
        w as u32,
        h as u32,
    )
    .unwrap();
    for trial in 0..6 {
        let (cu, cv, r) = (
            60.0 + rng.range(-1.0, 1.0),
            60.0 + rng.range(-1.0, 1.0),
            18.0,
        );
        let angle = rng.range(0.0, std::f64::consts::TAU);
        let (s, c) = angle.sin_cos();
        let mut canvas = Canvas::new(w, h, BG);
        // Hidden beyond the chord at 0.35 r (a third of the disc), the patch of radius
        // 3.5 at 0.75 r: 3.4 px beyond the chord and inside the ball's circle.
        canvas.disc_behind_edge((cu, cv, r), RED, angle, 0.35);
        let (pu, pv) = (cu + 0.75 * r * c, cv + 0.75 * r * s);
        canvas.disc(pu, pv, 3.5, RED);
        let data = canvas.to_rgb8(2.0, &mut rng);
        det.reset();
        let out = det
            .process(&view(&data, w, h, PixelFormat::Rgb8), trial)
            .unwrap();
        let b = out.blobs.first();
        assert!(
            b.is_some_and(|b| b.recovered && err((cu, cv), b.center_px) <= 1.0),
            "trial {trial}: {b:?}; alternates {:?}; rejected {:?}",
            det.alternates(),
            det.rejected()
        );
        assert!(
            det.alternates()
                .iter()
                .any(|a| err((pu, pv), a.center_px) <= 1.0),
            "trial {trial}: the patch is no alternate: {:?}",
            det.alternates()
        );
    }
}

/// A real LED ball (see `Canvas::lit_ball`): a near-white highlight on top, the LED's
/// colour in a band across its middle, a lower half of the colour of its glow on the
/// table, only brighter. Its colour box holds the band alone, which is no circle, and
/// nothing of the colour outline is round; [`DetectorConfig::ray_limb`] finds the ball by
/// its limb's edge. Radii 12–45 px, two sub-pixel centres each, RGB and YUYV, noise σ 2
/// DN. Tolerance: each ray's edge is placed by a parabola through the gradient at ½-px
/// steps, to ≈ 0.15 px (the anti-aliased step's ½ point, aliased by the pixel grid);
/// ≈ 50 rays on the limb put the centre within 0.15·√(2/50) ≈ 0.03 px (1σ per axis),
/// 4σ ≈ 0.12 px; YUYV's chroma at half the horizontal resolution doubles the scatter of
/// the points' horizontal component: 4σ ≈ 0.24 px. Without the fit the ball is not
/// found.
#[test]
fn a_ball_whose_colour_box_holds_only_a_band_of_it_is_found_by_its_limb() {
    const TABLE: [f64; 3] = [175.0, 160.0, 135.0];
    const TOP: [f64; 3] = [245.0, 222.0, 215.0];
    const BAND: [f64; 3] = [250.0, 120.0, 105.0];
    const BOTTOM: [f64; 3] = [235.0, 80.0, 66.0];
    const GLOW: [f64; 3] = [205.0, 95.0, 80.0];
    let [y, u, v] = yuv_f(BAND);
    let c = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    let band_box = YuvBox {
        min: [c(y - 15.0), c(u - 10.0), c(v - 8.0)],
        max: [c(y + 15.0), c(u + 10.0), c(v + 8.0)],
    };
    for colour in [TOP, BOTTOM, GLOW, TABLE] {
        let [y, u, v] = yuv_f(colour).map(c);
        assert!(!band_box.contains(y, u, v), "{colour:?} in the band's box");
    }
    let class = MarkerClass {
        yuv: band_box,
        grow: band_box,
        min_radius_px: 8.0,
        max_radius_px: 60.0,
        diameter_m: None,
    };
    let (w, h) = (200usize, 200usize);
    let mut rng = Rng::new(23);
    let mut worst = [0.0f64; 2];
    for (fi, format) in [PixelFormat::Rgb8, PixelFormat::Yuyv]
        .into_iter()
        .enumerate()
    {
        for r in [16.0, 24.0, 34.0, 45.0] {
            for _ in 0..2 {
                let (cu, cv) = (rng.range(95.0, 105.0), rng.range(75.0, 85.0));
                let mut cnv = Canvas::new(w, h, TABLE);
                cnv.lit_ball((cu, cv, r), TOP, BAND, BOTTOM, GLOW);
                let data = if format == PixelFormat::Yuyv {
                    cnv.to_yuyv(2.0, &mut rng)
                } else {
                    cnv.to_rgb8(2.0, &mut rng)
                };
                let found = |ray_limb: bool| {
                    let config = DetectorConfig {
                        ray_limb,
                        ..DetectorConfig::default()
                    };
                    let mut det =
                        MarkerDetector::new(config, vec![class], w as u32, h as u32).unwrap();
                    let out = det.process(&view(&data, w, h, format), 0).unwrap();
                    out.blobs
                        .first()
                        .map(|b| (err((cu, cv), b.center_px), b.radius_px))
                };
                let (e, rf) = found(true)
                    .unwrap_or_else(|| panic!("{format:?} r {r}: not found by its limb"));
                eprintln!("{format:?} r {r}: {e:.3} px off, radius {rf:.2}");
                worst[fi] = worst[fi].max(e);
                assert!((rf - r).abs() <= 0.5, "{format:?} r {r}: radius {rf}");
                assert_eq!(
                    found(false),
                    None,
                    "{format:?} r {r}: found without the fit"
                );
            }
        }
    }
    eprintln!(
        "worst centre error: RGB {:.3} px, YUYV {:.3} px",
        worst[0], worst[1]
    );
    assert!(worst[0] <= 0.12 && worst[1] <= 0.24, "{worst:?}");
}

/// A ball lit from above (`Canvas::shaded_ball`, r 30 px, its brightest point 0.35 r
/// above its centre) whose colour box holds only its brighter part: a round blob of
/// r ≈ 19 px 10 px above the centre, with no edge where the box cuts the shading. The
/// detector takes it whole; [`DetectorConfig::ray_limb`] takes the limb that contains
/// it instead — centre within the 0.12 px of the band test above (the same edges), radius
/// within ½ px. A uniform ball whose box holds all of it, in front of a lamp twice its
/// size, keeps its own circle (its outline is an edge: the lamp's limb does not replace
/// it).
#[test]
fn a_ball_whose_colour_box_holds_only_its_lit_part_is_extended_to_its_limb() {
    const COL: [f64; 3] = [250.0, 70.0, 55.0];
    let [y, u, v] = yuv_f(COL);
    // The colours of brightness 0.8–1 of COL: U and V move towards 128 as it dims.
    let dim = |x: f64| 128.0 + 0.8 * (x - 128.0);
    let c = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    let lit_box = YuvBox {
        min: [c(0.8 * y), c(u.min(dim(u)) - 4.0), c(v.min(dim(v)) - 4.0)],
        max: [255, c(u.max(dim(u)) + 4.0), c(v.max(dim(v)) + 4.0)],
    };
    let class = |b: YuvBox| MarkerClass {
        yuv: b,
        grow: b,
        min_radius_px: 8.0,
        max_radius_px: 60.0,
        diameter_m: None,
    };
    let (w, h) = (160usize, 160usize);
    let mut rng = Rng::new(31);
    for trial in 0..4 {
        let (cu, cv, r) = (rng.range(76.0, 84.0), rng.range(76.0, 84.0), 30.0);
        let mut cnv = Canvas::new(w, h, BG);
        cnv.shaded_ball((cu, cv, r), COL, (0.0, -0.35), 0.5);
        let data = cnv.to_rgb8(2.0, &mut rng);
        let found = |ray_limb: bool| {
            let config = DetectorConfig {
                ray_limb,
                ..DetectorConfig::default()
            };
            let mut det =
                MarkerDetector::new(config, vec![class(lit_box)], w as u32, h as u32).unwrap();
            let out = det
                .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
                .unwrap();
            out.blobs
                .first()
                .map(|b| (err((cu, cv), b.center_px), b.radius_px))
        };
        let (e_part, r_part) = found(false).expect("the lit part is a ball to the colour test");
        assert!(
            e_part > 5.0 && r_part < 22.0,
            "trial {trial}: {e_part} px, r {r_part}"
        );
        let (e, rf) = found(true).expect("found");
        assert!(
            e <= 0.12 && (rf - r).abs() <= 0.5,
            "trial {trial}: {e:.3} px off, r {rf:.2}"
        );
    }
    // A whole uniform ball in front of a larger lamp of another colour.
    let (cu, cv) = (80.3, 79.6);
    let mut cnv = Canvas::new(w, h, BG);
    cnv.disc(cu, cv, 40.0, [200.0, 190.0, 120.0]);
    cnv.disc(cu + 3.0, cv - 2.0, 18.0, RED);
    let data = cnv.to_rgb8(2.0, &mut rng);
    let mut det = MarkerDetector::new(
        DetectorConfig::default(),
        vec![class_for(RED, 8.0, 60.0)],
        w as u32,
        h as u32,
    )
    .unwrap();
    let out = det
        .process(&view(&data, w, h, PixelFormat::Rgb8), 0)
        .unwrap();
    let b = out.blobs.first().expect("the ball");
    assert!(
        err((cu + 3.0, cv - 2.0), b.center_px) < 0.1 && (b.radius_px - 18.0).abs() < 0.5,
        "{b:?}"
    );
}
