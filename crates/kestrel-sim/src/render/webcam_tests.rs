//! Tests of the webcam model, each stage against an analytic or external reference.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

use super::raster::{FastRng, NOISE_TABLE_LEN};
use super::webcam::{Isp, vignetting_map};
use super::*;
use kestrel_types::Intrinsics;
use kestrel_vision::PxRect;

const F: f64 = 554.256;

fn camera() -> CameraSpec {
    CameraSpec {
        name: "test".to_string(),
        intrinsics: Intrinsics {
            width: 640,
            height: 480,
            fx: F,
            fy: F,
            cx: 319.5,
            cy: 239.5,
            distortion: [0.0; 5],
        },
        cam_from_ref: Isometry3::identity(),
        device: None,
    }
}

/// The default body's first marker alone (red, 40 mm).
fn one_marker_body() -> Body {
    let mut b = crate::default_body();
    b.markers.truncate(1);
    b.markers[0].position_in_body_m = Vector3::zeros();
    b
}

fn normals(seed: u64) -> Vec<f32> {
    let mut rng = Rng::new(seed);
    (0..NOISE_TABLE_LEN).map(|_| rng.normal() as f32).collect()
}

/// A linear-output model with every optional stage off (for measuring one stage).
fn linear_model() -> WebcamModel {
    WebcamModel {
        gamma: Gamma::Power { exponent: 1.0 },
        ..WebcamModel::neutral()
    }
}

fn full(w: usize, h: usize) -> PxRect {
    PxRect {
        u0: 0,
        v0: 0,
        u1: w,
        v1: h,
    }
}

#[test]
fn fast_dct_matches_the_defining_double_sum() {
    // Given random level-shifted samples in [−128, 127] (seeded), the AAN DCT with its
    // scale factors removed equals T.81's formula; f32 arithmetic over sums of 64 terms
    // of magnitude ≤ 128 keeps the error below 64 · 128 · 2⁻²⁴ · (a few) ≈ 2e-3.
    let mut rng = Rng::new(11);
    for _ in 0..20 {
        let mut f = [[0.0f64; 8]; 8];
        for row in f.iter_mut() {
            for x in row.iter_mut() {
                *x = rng.range(-128.0, 127.0).round();
            }
        }
        let a = reference_fdct(&f);
        let b = fast_fdct(&f);
        for v in 0..8 {
            for u in 0..8 {
                assert!(
                    (a[v][u] - b[v][u]).abs() < 5e-3,
                    "F({v},{u}) {} vs {}",
                    a[v][u],
                    b[v][u]
                );
            }
        }
    }
    // A pure horizontal cosine of frequency 3 puts all its energy into F(0, 3).
    let mut f = [[0.0f64; 8]; 8];
    for row in f.iter_mut() {
        for (x, p) in row.iter_mut().enumerate() {
            *p = 50.0 * ((2 * x + 1) as f64 * 3.0 * std::f64::consts::PI / 16.0).cos();
        }
    }
    let b = fast_fdct(&f);
    // F(0,3) = ¼ · C(0) · C(3) · Σᵧ Σₓ 50 cos² = ¼ · (1/√2) · 8 · 50 · 4 = 200√2.
    assert!(
        (b[0][3] - 200.0 * std::f64::consts::SQRT_2).abs() < 1e-3,
        "{}",
        b[0][3]
    );
    for v in 0..8 {
        for u in 0..8 {
            if (v, u) != (0, 3) {
                assert!(b[v][u].abs() < 1e-3, "F({v},{u}) = {}", b[v][u]);
            }
        }
    }
}

#[test]
fn quant_tables_follow_libjpeg_scaling() {
    // Quality 50 is Annex K itself, 100 all ones.
    assert_eq!(
        scaled_quant_table(&STD_LUMA_QUANT, 50).unwrap(),
        STD_LUMA_QUANT
    );
    assert_eq!(
        scaled_quant_table(&STD_CHROMA_QUANT, 50).unwrap(),
        STD_CHROMA_QUANT
    );
    assert!(
        scaled_quant_table(&STD_LUMA_QUANT, 100)
            .unwrap()
            .iter()
            .all(|&q| q == 1)
    );
    // libjpeg's (cjpeg -quality 75 / 90) luminance tables, first two rows, as its
    // `jpeg_quality_scaling` documents them (scale 50 % and 20 %).
    let q75 = scaled_quant_table(&STD_LUMA_QUANT, 75).unwrap();
    assert_eq!(
        &q75[..16],
        &[8, 6, 5, 8, 12, 20, 26, 31, 6, 6, 7, 10, 13, 29, 30, 28]
    );
    let q90 = scaled_quant_table(&STD_LUMA_QUANT, 90).unwrap();
    assert_eq!(&q90[..8], &[3, 2, 2, 3, 5, 8, 10, 12]);
    let c75 = scaled_quant_table(&STD_CHROMA_QUANT, 75).unwrap();
    assert_eq!(&c75[..8], &[9, 9, 12, 24, 50, 50, 50, 50]);
    // Low quality: scale 5000/q, clamped to 255 (baseline).
    let q10 = scaled_quant_table(&STD_LUMA_QUANT, 10).unwrap();
    assert_eq!(q10[0], 80);
    assert_eq!(q10[63], 255);
    for bad in [0u8, 101] {
        let e = scaled_quant_table(&STD_LUMA_QUANT, bad).unwrap_err();
        assert!(
            matches!(e, RenderError::InvalidConfig { ref field, .. } if field == "webcam.jpeg_quality")
        );
    }
}

#[test]
fn jpeg_at_quality_100_is_near_identity_on_grey() {
    // Grey pixels have Cb = Cr = 128 exactly, so only luma is coded; at q = 100 every
    // step is 1, the coefficient errors are uniform in ±½ (variance 1/12, carried to the
    // pixels unchanged by the orthonormal DCT) plus the output rounding (1/12): RMS
    // √(1/6) ≈ 0.41. The bound 0.6 leaves room for the luma conversion's rounding.
    let (w, h) = (64, 48);
    let mut rng = Rng::new(3);
    let mut img = Vec::with_capacity(w * h * 3);
    for v in 0..h {
        for u in 0..w {
            let g = (100.0
                + 60.0 * ((u as f64) * 0.2).sin() * ((v as f64) * 0.15).cos()
                + rng.normal() * 5.0)
                .round()
                .clamp(0.0, 255.0) as u8;
            img.extend_from_slice(&[g, g, g]);
        }
    }
    let mut out = img.clone();
    JpegCodec::new(w, h, 100)
        .unwrap()
        .roundtrip_rgb8(&mut out)
        .unwrap();
    let se: f64 = img
        .iter()
        .zip(&out)
        .map(|(&a, &b)| (a as f64 - b as f64).powi(2))
        .sum();
    let rms = (se / img.len() as f64).sqrt();
    assert!(rms < 0.6, "rms {rms}");
    let max = img
        .iter()
        .zip(&out)
        .map(|(&a, &b)| (a as i32 - b as i32).abs())
        .max()
        .unwrap();
    assert!(max <= 3, "max {max}");
}

/// A test image: smooth colour gradients, saturated discs (LED-like) and noise.
fn test_image(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng::new(seed);
    let mut img = Vec::with_capacity(w * h * 3);
    for v in 0..h {
        for u in 0..w {
            let (x, y) = (u as f64, v as f64);
            let mut c = [60.0 + 0.2 * x, 50.0 + 0.3 * y, 70.0 + 0.1 * (x + y)];
            for (k, col) in [
                [255.0, 40.0, 40.0],
                [40.0, 255.0, 40.0],
                [40.0, 40.0, 255.0],
            ]
            .iter()
            .enumerate()
            {
                let (cx, cy) = (30.0 + 50.0 * k as f64, 40.0 + 20.0 * k as f64);
                if (x - cx).hypot(y - cy) < 9.0 {
                    c = *col;
                }
            }
            for ch in c.iter_mut() {
                *ch = (*ch + 2.5 * rng.normal()).round().clamp(0.0, 255.0);
            }
            img.extend(c.iter().map(|&x| x as u8));
        }
    }
    img
}

fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let se: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    10.0 * (255.0f64.powi(2) / (se / a.len() as f64)).log10()
}

#[test]
fn jpeg_matches_opencv_imencode_imdecode() {
    // Given the same image, OpenCV (libjpeg-turbo: integer "islow" DCT, the same tables,
    // 4:2:0, fancy up-sampling) and our float-DCT codec differ only where a coefficient
    // sits within rounding of a quantisation boundary: most pixels agree to ±1 DN. Bounds:
    // mean |difference| ≤ 1 DN, PSNR against the original within 0.5 dB of OpenCV's.
    let require = std::env::var("KESTREL_REQUIRE_OPENCV").is_ok_and(|v| v == "1");
    let have = std::process::Command::new("python3")
        .args(["-c", "import cv2, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            !require,
            "KESTREL_REQUIRE_OPENCV=1 but python3 with cv2 is not available"
        );
        {
            // Straight to stderr: the harness hides `eprintln!` of passing tests.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "NOTICE: jpeg_matches_opencv_imencode_imdecode skipped: no python3 + cv2"
            );
        }
        return;
    }
    let (w, h) = (160, 112);
    let img = test_image(w, h, 5);
    let dir = std::env::temp_dir().join(format!("kestrel-jpeg-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("in.ppm");
    let mut ppm = format!("P6\n{w} {h}\n255\n").into_bytes();
    ppm.extend_from_slice(&img);
    std::fs::write(&input, &ppm).unwrap();
    for q in [50u8, 70, 80, 95] {
        let output = dir.join(format!("out{q}.raw"));
        let script = format!(
            "import cv2, numpy as np\n\
             im = cv2.imread({:?}, cv2.IMREAD_COLOR)\n\
             ok, buf = cv2.imencode('.jpg', im, [cv2.IMWRITE_JPEG_QUALITY, {q}])\n\
             d = cv2.imdecode(buf, cv2.IMREAD_COLOR)\n\
             open({:?}, 'wb').write(np.ascontiguousarray(d[:, :, ::-1]).tobytes())\n",
            input.display().to_string(),
            output.display().to_string()
        );
        let st = std::process::Command::new("python3")
            .args(["-c", &script])
            .status()
            .unwrap();
        assert!(st.success());
        let cv = std::fs::read(&output).unwrap();
        assert_eq!(cv.len(), img.len());
        let mut ours = img.clone();
        JpegCodec::new(w, h, q)
            .unwrap()
            .roundtrip_rgb8(&mut ours)
            .unwrap();
        let mad: f64 = ours
            .iter()
            .zip(&cv)
            .map(|(&a, &b)| (a as f64 - b as f64).abs())
            .sum::<f64>()
            / img.len() as f64;
        let (p_ours, p_cv) = (psnr(&img, &ours), psnr(&img, &cv));
        eprintln!(
            "q {q}: mean |ours − OpenCV| {mad:.3} DN, PSNR ours {p_ours:.2} dB, OpenCV {p_cv:.2} dB"
        );
        assert!(mad <= 1.0, "q {q}: mean abs diff {mad}");
        assert!(
            (p_ours - p_cv).abs() <= 0.5,
            "q {q}: PSNR {p_ours} vs {p_cv}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bilinear_demosaic_of_a_flat_field_returns_its_colour() {
    // Every bilinear estimate is a mean of equal photosites: a flat field comes back
    // exactly (linear output, 16-bit ADC step 0.004 DN, LUT step 1/64 DN, then rounding).
    let (w, h) = (32, 24);
    let model = WebcamModel {
        bayer: true,
        ..linear_model()
    };
    let mut isp = Isp::new(&model, w, h, 0.0, 0.0).unwrap();
    let col = [100.0f32, 50.0, 200.0];
    let scene: Vec<f32> = (0..w * h).flat_map(|_| col).collect();
    let mut out = vec![0u8; w * h * 3];
    isp.process(
        &scene,
        &full(w, h),
        &mut out,
        &mut FastRng::new(1),
        &normals(1),
    );
    for px in out.chunks(3) {
        assert_eq!(px, &[100, 50, 200]);
    }
}

#[test]
fn demosaic_reconstructs_a_horizontal_ramp_in_every_channel() {
    // Bilinear interpolation is exact on a linear ramp away from the border.
    let (w, h) = (32, 24);
    let model = WebcamModel {
        bayer: true,
        ..linear_model()
    };
    let mut isp = Isp::new(&model, w, h, 0.0, 0.0).unwrap();
    let scene: Vec<f32> = (0..w * h)
        .flat_map(|p| {
            let u = (p % w) as f32;
            [10.0 + 4.0 * u, 20.0 + 2.0 * u, 5.0 + 6.0 * u]
        })
        .collect();
    let mut out = vec![0u8; w * h * 3];
    isp.process(
        &scene,
        &full(w, h),
        &mut out,
        &mut FastRng::new(1),
        &normals(1),
    );
    for v in 1..h - 1 {
        for u in 1..w - 1 {
            let p = (v * w + u) * 3;
            for c in 0..3 {
                assert_eq!(
                    out[p + c] as f32,
                    scene[p + c].round(),
                    "({u}, {v}) channel {c}"
                );
            }
        }
    }
}

#[test]
fn noise_variance_is_read_squared_plus_shot_times_signal() {
    // Flat linear signal s = 100 DN, read 2 DN, shot 0.5 DN²/DN, no mosaic, linear
    // output: variance 4 + 50 = 54, plus the output rounding (1/12). N = 3 · 65 536
    // samples: the sample variance's standard error is 54 · √(2/N) ≈ 0.17; bound 1.0
    // (about 6 standard errors).
    let (w, h) = (256, 256);
    let mut isp = Isp::new(&linear_model(), w, h, 2.0, 0.5).unwrap();
    let scene = vec![100.0f32; w * h * 3];
    let mut out = vec![0u8; w * h * 3];
    isp.process(
        &scene,
        &full(w, h),
        &mut out,
        &mut FastRng::new(42),
        &normals(7),
    );
    let n = out.len() as f64;
    let mean = out.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = out.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    assert!((mean - 100.0).abs() < 0.1, "mean {mean}");
    assert!((var - (54.0 + 1.0 / 12.0)).abs() < 1.0, "variance {var}");
}

#[test]
fn full_well_clips_and_bloom_spills_the_configured_share() {
    // One photosite at 255 + 100 DN in a dark field, no mosaic, bloom 40 %, σ 1 px:
    // the neighbours receive 40 DN in total (minus the kernel's own share at the centre,
    // which the clipped photosite cannot hold: it stays at 255).
    let (w, h) = (21, 21);
    let model = WebcamModel {
        bloom: Bloom {
            fraction: 0.4,
            sigma_px: 1.0,
        },
        ..linear_model()
    };
    let mut isp = Isp::new(&model, w, h, 0.0, 0.0).unwrap();
    let mut scene = vec![0.0f32; w * h * 3];
    let c = (10 * w + 10) * 3;
    scene[c] = 355.0;
    let mut out = vec![0u8; w * h * 3];
    isp.process(
        &scene,
        &full(w, h),
        &mut out,
        &mut FastRng::new(1),
        &normals(1),
    );
    assert_eq!(out[c], 255);
    let k = kestrel_vision::blur::gaussian_kernel::<f32, f64>(1.0);
    let centre_share = (k[k.len() / 2] * k[k.len() / 2]) as f64;
    let spilled: f64 = out.iter().step_by(3).map(|&x| x as f64).sum::<f64>() - 255.0;
    let expected = 40.0 * (1.0 - centre_share);
    // Each of the ~48 touched photosites rounds by ≤ ½ DN (mean 0): ±3 DN.
    assert!(
        (spilled - expected).abs() < 3.0,
        "spilled {spilled}, expected {expected}"
    );
    // Green and blue stay dark: no mosaic, the charge stays in its channel.
    assert!(out.iter().skip(1).step_by(3).all(|&x| x == 0));
}

#[test]
fn glow_profile_integrates_to_the_configured_fraction() {
    // ∫ A·[r<R] + A·e^{−(r−R)/λ}[r≥R] dA = A (πR² + 2π(λR + λ²)) = fraction · πR² · L.
    for (fraction, width_radii, width_px, radius) in [
        (0.25, 0.35, 0.8, 8.0),
        (0.1, 1.0, 0.0, 5.0),
        (1.0, 0.0, 3.0, 12.0),
    ] {
        let g = Glow {
            fraction,
            width_radii,
            width_px,
        };
        // Midpoint rule on a 0.05 px grid out to R + 30λ.
        let l = g.length_px(radius);
        let rmax = radius + 30.0 * l;
        let dr = 0.01;
        let mut sum = 0.0;
        let mut r = 0.5 * dr;
        while r < rmax {
            sum += g.profile(1.0, radius, r) * 2.0 * std::f64::consts::PI * r * dr;
            r += dr;
        }
        let disc = std::f64::consts::PI * radius * radius;
        assert!(
            (sum / disc - fraction).abs() < 1e-3 * fraction,
            "{sum} vs {}",
            fraction * disc
        );
    }
}

#[test]
fn rendered_glow_adds_the_configured_fraction_of_the_disc_flux() {
    // Given a red LED 1 m away (R ≈ 11 px, linear red 127.5 DN, no limb darkening) on a
    // grey background (8-bit 60 → 11.4 DN linear), linear output, read noise 1 DN (it
    // dithers the 8-bit rounding; both renders draw the same noise, same seed): the glow
    // adds `fraction` of the disc's red flux πR²·127.5 to the red channel. Losses: the
    // tail beyond R + 8λ (< 0.1 %); rounding is dithered, ≈ 0.3 % over the ~25 000
    // pixels of the halo. Bound 2 %.
    let body = one_marker_body();
    let mut frames = Vec::new();
    let mut radius_px = 0.0;
    for fraction in [0.0, 0.3] {
        let m = WebcamModel {
            glow: Glow {
                fraction,
                width_radii: 0.5,
                width_px: 1.0,
            },
            ..linear_model()
        };
        let cfg = RenderConfig {
            background_rgb: [60.0; 3],
            noise: SensorNoise {
                read_noise_dn: 1.0,
                shot_dn2_per_dn: 0.0,
            },
            webcam: Some(m),
            led: LedProfile {
                gain: 0.5,
                limb_darkening: 0.0,
            },
            ..RenderConfig::ideal()
        };
        let mut r = MarkerRenderer::new(&camera(), &body, cfg).unwrap();
        let (f, t) = r.render(&[at(1.0)], &mut Rng::new(1), 0, 0).unwrap();
        radius_px = t.markers[0].radius_px;
        frames.push(f.data);
    }
    let added: f64 = frames[1]
        .iter()
        .zip(&frames[0])
        .step_by(3)
        .map(|(&a, &b)| a as f64 - b as f64)
        .sum();
    let disc = std::f64::consts::PI * radius_px * radius_px * 127.5;
    let ratio = added / disc;
    assert!((ratio - 0.3).abs() < 0.3 * 0.02, "glow / disc = {ratio}");
}

fn at(z: f64) -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, z)
}

#[test]
fn vignetting_at_the_corner_equals_the_formula() {
    let (w, h) = (640usize, 480usize);
    let (cx, cy) = (319.5, 239.5);
    let rays: Vec<[f32; 2]> = (0..w * h)
        .map(|p| {
            let (u, v) = ((p % w) as f64, (p / w) as f64);
            [((u - cx) / F) as f32, ((v - cy) / F) as f32]
        })
        .collect();
    // Radial: ρ = 1 at the outer corner of the image (−½, −½); pixel (0, 0)'s centre is
    // at ρ² = (319.5² + 239.5²) / (320² + 240²).
    let m = vignetting_map(
        &Vignetting::Radial {
            k2: -0.25,
            k4: 0.05,
        },
        &rays,
        w,
        h,
        cx,
        cy,
    );
    let rho2 = (319.5f64.powi(2) + 239.5f64.powi(2)) / (320.0f64.powi(2) + 240.0f64.powi(2));
    let expect = 1.0 - 0.25 * rho2 + 0.05 * rho2 * rho2;
    assert!((m[0] as f64 - expect).abs() < 1e-6, "{} vs {expect}", m[0]);
    let centre = m[240 * w + 320] as f64;
    assert!((centre - (1.0 - 0.25 * (0.25 / 160000.0))).abs() < 1e-5);
    // cos⁴θ with tan²θ = x² + y² of the pinhole ray.
    let m = vignetting_map(&Vignetting::Cos4, &rays, w, h, cx, cy);
    let t2 = (319.5f64.powi(2) + 239.5f64.powi(2)) / (F * F);
    let theta = t2.sqrt().atan();
    assert!((m[w * h - 1] as f64 - theta.cos().powi(4)).abs() < 1e-6);
}

#[test]
fn gamma_round_trips_and_matches_srgb_values() {
    for g in [Gamma::Srgb, Gamma::Power { exponent: 2.2 }] {
        for i in 0..=100 {
            let x = i as f64 / 100.0;
            assert!((g.decode(g.encode(x)) - x).abs() < 1e-12, "{g:?} at {x}");
        }
    }
    // sRGB reference points (IEC 61966-2-1): linear 0.5 → 0.7354, 8-bit 50 → 0.0319.
    assert!((Gamma::Srgb.encode(0.5) - 0.735_356_6).abs() < 1e-6);
    assert!((Gamma::Srgb.decode(50.0 / 255.0) - 0.031_896).abs() < 1e-5);
    assert_eq!(Gamma::Srgb.encode(0.002), 12.92 * 0.002);
}

#[test]
fn neutral_model_gives_back_the_ideal_colours() {
    // Linear-light rendering with sRGB out and nothing else: a flat region's 8-bit
    // colour survives decode → encode within rounding (the LUT's 1/64 DN step moves an
    // encoded value by < 0.2 DN even at the curve's steepest, 12.92 × 255/255/64).
    let body = one_marker_body();
    let ideal = RenderConfig::ideal();
    let neutral = RenderConfig {
        webcam: Some(WebcamModel::neutral()),
        ..RenderConfig::ideal()
    };
    let mut a = MarkerRenderer::new(&camera(), &body, ideal).unwrap();
    let mut b = MarkerRenderer::new(&camera(), &body, neutral).unwrap();
    let (fa, _) = a.render(&[at(1.5)], &mut Rng::new(1), 0, 0).unwrap();
    let (fb, _) = b.render(&[at(1.5)], &mut Rng::new(1), 0, 0).unwrap();
    // Centre pixel (inside the disc) and a corner pixel (background).
    for p in [(240 * 640 + 320) * 3, 0] {
        for c in 0..3 {
            assert!(
                (fa.data[p + c] as i32 - fb.data[p + c] as i32).abs() <= 1,
                "pixel {p} channel {c}"
            );
        }
    }
}

#[test]
fn webcam_preset_saturates_leds_darkens_corners_and_is_reproducible() {
    let body = crate::default_body();
    let cfg = RenderConfig {
        vehicle: VehicleModel::None,
        ..RenderConfig::webcam()
    };
    let mut r = MarkerRenderer::new(&camera(), &body, cfg.clone()).unwrap();
    let pose = at(2.0);
    let poses = vec![pose; cfg.motion_blur_samples as usize];
    let (f1, truth) = r.render(&poses, &mut Rng::new(9), 0, 0).unwrap();
    let (f2, _) = MarkerRenderer::new(&camera(), &body, cfg)
        .unwrap()
        .render(&poses, &mut Rng::new(9), 0, 0)
        .unwrap();
    assert_eq!(f1.data, f2.data, "same seed, same frame");
    // The red front marker's centre: red clipped (exposure gain 1.5 on a full-scale
    // channel), green and blue low.
    let c = truth.markers[0].center_px.unwrap();
    let p = ((c.y.round() as usize) * 640 + c.x.round() as usize) * 3;
    assert!(f1.data[p] >= 245, "red {:?}", &f1.data[p..p + 3]);
    assert!(
        f1.data[p + 1] < 120 && f1.data[p + 2] < 120,
        "{:?}",
        &f1.data[p..p + 3]
    );
    // Background: a corner (ρ = 1, 25 % less light) darker than the bottom centre (5 % less).
    let mean = |u0: usize, v0: usize| {
        let mut s = 0.0;
        for v in v0..v0 + 16 {
            for u in u0..u0 + 16 {
                s += f1.data[(v * 640 + u) * 3 + 1] as f64;
            }
        }
        s / 256.0
    };
    assert!(
        mean(0, 0) + 4.0 < mean(312, 400),
        "{} vs {}",
        mean(0, 0),
        mean(312, 400)
    );
}

#[test]
fn background_bank_agrees_with_full_frame_processing_without_noise() {
    // Without noise the bank frames equal the static scene's own processing, so the
    // shortcut differs from processing every block only through JPEG chroma
    // up-sampling across a processed region's edge (one chroma sample's reach, where the
    // moving objects have faded below a DN): a few pixels by a DN or two.
    let body = crate::default_body();
    let mut out = Vec::new();
    for bank in [0u32, 4] {
        let cfg = RenderConfig {
            noise: SensorNoise::none(),
            webcam: Some(WebcamModel {
                background_bank: bank,
                ..WebcamModel::webcam()
            }),
            ..RenderConfig::webcam()
        };
        let n = cfg.motion_blur_samples as usize;
        let mut r = MarkerRenderer::new(&camera(), &body, cfg).unwrap();
        let (f, _) = r.render(&vec![at(1.8); n], &mut Rng::new(2), 0, 0).unwrap();
        out.push(f.data);
    }
    let diffs: Vec<i32> = out[0]
        .iter()
        .zip(&out[1])
        .map(|(&a, &b)| (a as i32 - b as i32).abs())
        .collect();
    let max = *diffs.iter().max().unwrap();
    let n_diff = diffs.iter().filter(|&&d| d > 0).count();
    assert!(max <= 2, "max difference {max}");
    assert!(n_diff < 500, "{n_diff} values differ");
}

#[test]
fn invalid_webcam_parameters_name_their_field() {
    let body = one_marker_body();
    let cases: Vec<(WebcamModel, &str)> = vec![
        (
            WebcamModel {
                exposure_gain: -1.0,
                ..WebcamModel::webcam()
            },
            "webcam.exposure_gain",
        ),
        (
            WebcamModel {
                jpeg_quality: Some(0),
                ..WebcamModel::webcam()
            },
            "webcam.jpeg_quality",
        ),
        (
            WebcamModel {
                adc_bits: 4,
                ..WebcamModel::webcam()
            },
            "webcam.adc_bits",
        ),
        (
            WebcamModel {
                glow: Glow {
                    fraction: f64::NAN,
                    ..Glow::none()
                },
                ..WebcamModel::webcam()
            },
            "webcam.glow.fraction",
        ),
        (
            WebcamModel {
                vignetting: Vignetting::Radial { k2: -2.0, k4: 0.0 },
                ..WebcamModel::webcam()
            },
            "webcam.vignetting",
        ),
    ];
    for (m, field) in cases {
        let cfg = RenderConfig {
            webcam: Some(m),
            ..RenderConfig::default()
        };
        match MarkerRenderer::new(&camera(), &body, cfg) {
            Err(RenderError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected InvalidConfig, got {other:?}"),
        }
    }
}

#[test]
fn camera_preset_parses_names() {
    assert_eq!(
        "ideal".parse::<CameraPreset>().unwrap(),
        CameraPreset::Ideal
    );
    assert_eq!(
        " Webcam ".parse::<CameraPreset>().unwrap(),
        CameraPreset::Webcam
    );
    assert!("gopro".parse::<CameraPreset>().is_err());
    assert_eq!(CameraPreset::Ideal.config(), RenderConfig::default());
    assert_eq!(CameraPreset::Webcam.config(), RenderConfig::webcam());
    assert_eq!(CameraPreset::Webcam.to_string(), "webcam");
}
