#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use kestrel_types::{Intrinsics, MarkerSpec, YuvBox};
use nalgebra::{Matrix3, Translation3, UnitQuaternion};

const F: f64 = 554.256;

fn camera(distortion: [f64; 5]) -> CameraSpec {
    CameraSpec {
        name: "test".to_string(),
        intrinsics: Intrinsics {
            width: 640,
            height: 480,
            fx: F,
            fy: F,
            cx: 319.5,
            cy: 239.5,
            distortion,
        },
        cam_from_ref: Isometry3::identity(),
        device: None,
    }
}

fn marker(name: &str, p: [f64; 3], diameter_m: f64, rgb: [u8; 3]) -> MarkerSpec {
    MarkerSpec {
        name: name.to_string(),
        position_in_body_m: Vector3::new(p[0], p[1], p[2]),
        diameter_m,
        yuv: YuvBox {
            min: [0, 0, 0],
            max: [255, 255, 255],
        },
        grow_yuv: None,
        rgb,
    }
}

fn one_marker_body(diameter_m: f64, rgb: [u8; 3]) -> Body {
    Body {
        name: "ball".to_string(),
        markers: vec![marker("m", [0.0, 0.0, 0.0], diameter_m, rgb)],
    }
}

fn at(p: [f64; 3]) -> Isometry3<f64> {
    Isometry3::translation(p[0], p[1], p[2])
}

/// Flat white disc on black, no noise, no vehicle: pixel value = 255 · coverage.
fn flat_config(supersample: u32) -> RenderConfig {
    RenderConfig {
        supersample,
        background_rgb: [0.0; 3],
        led: LedProfile {
            gain: 1.0,
            limb_darkening: 0.0,
        },
        ..RenderConfig::ideal()
    }
}

/// Channel `c` of an RGB8 frame as f64 minus `bg`.
fn channel(frame: &Frame, c: usize, bg: f64) -> Vec<f64> {
    frame.data.chunks(3).map(|p| p[c] as f64 - bg).collect()
}

fn centroid(img: &[f64], w: usize) -> (f64, f64, f64) {
    let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (i, &x) in img.iter().enumerate() {
        s += x;
        su += x * (i % w) as f64;
        sv += x * (i / w) as f64;
    }
    (su / s, sv / s, s)
}

#[test]
fn rendered_centres_match_projection_within_0p1_px() {
    // Budget for the intensity-weighted centroid of a noise-free, 8-bit sphere image
    // against the projected centre, spheres of 40 mm at 1.5–4 m (5.5–15 px across):
    // - the conic's centre lies off the projected centre by ≈ f·tanθ·sec²θ·α² (second
    //   order, see `off_axis_conic_centre_matches_theory`): ≤ 0.04 px here (α ≤ 0.0134,
    //   tan θ ≤ 0.45);
    // - limb darkening is symmetric about the cone axis: shifts the centroid by the same
    //   order, a fraction of the above;
    // - 4×4 supersampling and 8-bit rounding: random per edge pixel, ≤ 0.01 px.
    // So ≤ 0.1 px (the figure) holds with margin; the mean is asserted smaller.
    for dist in [[0.0; 5], [-0.25, 0.08, 0.001, -0.001, 0.0]] {
        let cam = camera(dist);
        let body = one_marker_body(0.04, [255, 40, 40]);
        let mut r = MarkerRenderer::new(&cam, &body, RenderConfig::ideal()).unwrap();
        let mut rng = Rng::new(11);
        let mut pos_rng = Rng::new(5);
        let mut sum_err = 0.0;
        let n = 12;
        for i in 0..n {
            let z = pos_rng.range(1.5, 4.0);
            let p = [
                pos_rng.range(-0.4, 0.4) * z,
                pos_rng.range(-0.3, 0.3) * z,
                z,
            ];
            let (frame, truth) = r.render(&[at(p)], &mut rng, 0, i).unwrap();
            let img = channel(&frame, 0, 50.0);
            let (cu, cv, _) = centroid(&img, 640);
            let proj = project_sphere_center(&cam, &Point3::from(p)).unwrap();
            assert_eq!(truth.markers[0].center_px, Some(proj));
            assert!(truth.markers[0].radius_px * 2.0 >= 5.0);
            // Nothing hides it and it is inside the image: exactly fully visible.
            assert_eq!(truth.markers[0].visible_fraction, 1.0);
            let err = ((cu - proj.x).powi(2) + (cv - proj.y).powi(2)).sqrt();
            assert!(err <= 0.1, "distortion {dist:?}, p {p:?}: error {err} px");
            sum_err += err;
        }
        assert!(
            sum_err / (n as f64) < 0.05,
            "mean error {}",
            sum_err / n as f64
        );
    }
}

#[test]
fn off_axis_conic_centre_and_area_match_theory() {
    // A 100 mm ball 0.6 m away, 20° off axis to the right (and a little down): its image
    // is an ellipse elongated along the radial direction. In the normalized plane the
    // cone of half-angle α around a direction at θ off-axis cuts z = 1 between
    // tan(θ − α) and tan(θ + α) radially, so the ellipse centre is at
    // (tan(θ+α) + tan(θ−α))/2, not at tan θ (the projected centre).
    let radius = 0.05;
    let d = 0.6;
    let theta = 20f64.to_radians();
    let phi = 10f64.to_radians(); // direction of the offset in the image (from +u to +v)
    let c = Vector3::new(
        d * theta.sin() * phi.cos(),
        d * theta.sin() * phi.sin(),
        d * theta.cos(),
    );
    let cam = camera([0.0; 5]);
    let body = one_marker_body(2.0 * radius, [255, 255, 255]);
    let mut r = MarkerRenderer::new(&cam, &body, flat_config(8)).unwrap();
    let (frame, truth) = r
        .render(&[at([c.x, c.y, c.z])], &mut Rng::new(1), 0, 0)
        .unwrap();
    let img = channel(&frame, 0, 0.0);
    let (cu, cv, total) = centroid(&img, 640);

    let alpha = (radius / d).asin();
    let rho_c = 0.5 * ((theta + alpha).tan() + (theta - alpha).tan());
    let expect_u = 319.5 + F * rho_c * phi.cos();
    let expect_v = 239.5 + F * rho_c * phi.sin();
    let proj = truth.markers[0].center_px.unwrap();
    let offset = ((expect_u - proj.x).powi(2) + (expect_v - proj.y).powi(2)).sqrt();
    // The effect is large here (≈ 1.6 px), so the check below discriminates.
    assert!(offset > 1.0, "offset {offset}");
    // Centroid error budget (8×8 rays at ≈ 400 edge pixels, coverage error per edge
    // pixel ≲ 1/64, random: √400 · (1/64)/√12 · r / (π r²) with r ≈ 50 px ≈ 1e-3 px;
    // 8-bit rounding 0.5/255 per edge pixel, same order) ≪ 0.02 px.
    assert!((cu - expect_u).abs() < 0.02, "u {cu} vs {expect_u}");
    assert!((cv - expect_v).abs() < 0.02, "v {cv} vs {expect_v}");

    // Area, from the conic matrix independently of the renderer's formula: rays
    // p = (x, y, 1) inside the cone satisfy pᵀ Q p ≥ 0 with Q = c cᵀ − (|c|² − R²) I.
    // Written as the conic A x² + 2B xy + C y² + 2D x + 2E y + F0 ≤ 0 (negated), its
    // area is π |det M| / (AC − B²)^{3/2}, M the 3×3 symmetric conic matrix.
    let q = c * c.transpose() - Matrix3::identity() * (c.norm_squared() - radius * radius);
    let m = -q;
    let (a, b, cc) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    let area_norm = std::f64::consts::PI * m.determinant().abs() / (a * cc - b * b).powf(1.5);
    let area_px = area_norm * F * F;
    let rendered_area = total / 255.0;
    // Rendered area error: 8-bit rounding ≤ 0.5/255 px² per edge pixel (≤ 0.8 px² for
    // ≈ 400 edge pixels) plus random sampling error ≈ √400 · (1/64)/√12 ≈ 0.1 px²; the
    // area is ≈ 9000 px², so a relative 2e-4 bound holds. A circle of radius f·tan α
    // would be ≈ 20 % smaller.
    let circle = std::f64::consts::PI * (F * alpha.tan()).powi(2);
    assert!(area_px / circle > 1.1);
    assert!(
        (rendered_area - area_px).abs() < 2e-4 * area_px,
        "area {rendered_area} vs {area_px}"
    );
    // The truth's radius is that of the equal-area disc, and all of it is visible.
    let tr = &truth.markers[0];
    assert!((tr.radius_px - (area_px / std::f64::consts::PI).sqrt()).abs() < 1e-6 * tr.radius_px);
    assert!((tr.visible_fraction - 1.0).abs() < 2e-4);
}

#[test]
fn same_seed_gives_bit_identical_frames() {
    let cam = camera([-0.1, 0.02, 0.0, 0.0, 0.0]);
    let body = Body {
        name: "quad".to_string(),
        markers: vec![
            marker("front", [0.17, 0.0, 0.0], 0.04, [255, 40, 40]),
            marker("right", [0.0, 0.17, 0.0], 0.04, [40, 255, 40]),
            marker("back", [-0.17, 0.0, 0.0], 0.04, [40, 40, 255]),
            marker("left", [0.0, -0.17, 0.0], 0.04, [255, 220, 40]),
        ],
    };
    let mut crng = Rng::new(3);
    let config = RenderConfig {
        motion_blur_samples: 3,
        blur_sigma_px: 0.8,
        distractors: Distractor::random_clutter(&mut crng, 640, 480, &[[255, 40, 40]], 10),
        ..RenderConfig::default()
    };
    let pose = |x: f64| {
        Isometry3::from_parts(
            Translation3::new(x, 0.1, 2.5),
            UnitQuaternion::from_euler_angles(-1.2, 0.1, 0.3),
        )
    };
    let poses = [pose(-0.01), pose(0.0), pose(0.01)];
    let mut a = MarkerRenderer::new(&cam, &body, config.clone()).unwrap();
    let mut b = MarkerRenderer::new(&cam, &body, config).unwrap();
    let (fa, ta) = a.render(&poses, &mut Rng::new(99), 5, 1).unwrap();
    let (fb, tb) = b.render(&poses, &mut Rng::new(99), 5, 1).unwrap();
    assert_eq!(fa, fb);
    assert_eq!(ta, tb);
    // A second frame from the same renderer (state reused) with the same seed is also
    // identical, and another seed gives different noise.
    let (fa2, _) = a.render(&poses, &mut Rng::new(99), 5, 1).unwrap();
    assert_eq!(fa, fa2);
    let (fc, _) = a.render(&poses, &mut Rng::new(100), 5, 1).unwrap();
    assert_ne!(fa.data, fc.data);
    assert!(ta.markers.iter().all(|m| m.visible_fraction > 0.3));
}

#[test]
fn yuyv_is_bt601_of_the_rgb_frame() {
    // Noise-free: the YUYV frame must be the BT.601 full-range conversion of the RGB
    // frame, each pixel's own Y and the pair's mean chroma (rounding: ≤ 1 DN from the
    // real-valued mean of the two per-pixel values).
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 40, 40]);
    let base = RenderConfig {
        distractors: vec![
            Distractor::Disc {
                center_px: [100.3, 200.7],
                radius_px: 12.0,
                rgb: [230, 60, 30],
            },
            Distractor::Rectangle {
                center_px: [500.0, 100.0],
                half_size_px: [30.0, 5.0],
                angle_rad: 0.4,
                rgb: [40, 240, 50],
            },
        ],
        ..RenderConfig::ideal()
    };
    let yuyv_cfg = RenderConfig {
        format: PixelFormat::Yuyv,
        ..base.clone()
    };
    let pose = [at([0.05, -0.02, 1.2])];
    let (rgb, _) = MarkerRenderer::new(&cam, &body, base)
        .unwrap()
        .render(&pose, &mut Rng::new(1), 0, 0)
        .unwrap();
    let (yuyv, _) = MarkerRenderer::new(&cam, &body, yuyv_cfg)
        .unwrap()
        .render(&pose, &mut Rng::new(1), 0, 0)
        .unwrap();
    assert_eq!(yuyv.format, PixelFormat::Yuyv);
    assert_eq!(yuyv.data.len(), 640 * 480 * 2);
    let mut coloured = 0;
    for (px, quad) in rgb.data.chunks(6).zip(yuyv.data.chunks(4)) {
        let a = yuv_from_rgb(px[0], px[1], px[2]);
        let b = yuv_from_rgb(px[3], px[4], px[5]);
        assert_eq!(quad[0], a[0]);
        assert_eq!(quad[2], b[0]);
        let u = 0.5 * (a[1] as f64 + b[1] as f64);
        let v = 0.5 * (a[2] as f64 + b[2] as f64);
        assert!((quad[1] as f64 - u).abs() <= 1.0 && (quad[3] as f64 - v).abs() <= 1.0);
        coloured += (quad[3] > 160) as usize;
    }
    assert!(
        coloured > 100,
        "the red marker and disc must be there: {coloured}"
    );
}

/// The test's own ray–cylinder test: rotate into the cylinder frame (axis = z'), then
/// the ray is inside where x'² + y'² ≤ r² and 0 ≤ z' ≤ L; returns the entry depth.
fn cylinder_entry(ray: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> Option<f64> {
    let axis = (b - a).normalize();
    let rot = UnitQuaternion::rotation_between(&axis, &Vector3::z()).unwrap();
    let o = rot * (-a);
    let d = rot * ray;
    let len = (b - a).norm();
    // Dense march along the ray in depth (test-only brute force, 1e-5 m steps near
    // the boom): first depth where the point is inside.
    let t0 = (a.z.min(b.z) - r - 0.01).max(0.0);
    let t1 = a.z.max(b.z) + r + 0.01;
    let n = ((t1 - t0) / 1e-5) as usize;
    for i in 0..=n {
        let t = t0 + (t1 - t0) * i as f64 / n as f64;
        let p = o + d * t;
        if p.x * p.x + p.y * p.y <= r * r && p.z >= 0.0 && p.z <= len {
            return Some(t);
        }
    }
    None
}

#[test]
fn boom_hides_the_marker_where_ray_cylinder_intersection_says() {
    // A white 40 mm ball at 1 m on the optical axis (≈ 22 px across) and a 10 mm boom
    // crossing in front of it at 0.8 m, tilted; everything else black, vehicle black.
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 255, 255]);
    let a = Vector3::new(-0.05, -0.012, -0.2); // body frame = camera frame offset below
    let b = Vector3::new(0.05, 0.004, -0.2);
    let boom_r = 0.005;
    let geometry = VehicleGeometry {
        booms: vec![CylinderSpec {
            a_in_body_m: a,
            b_in_body_m: b,
            radius_m: boom_r,
        }],
        motors: vec![],
        hub: None,
        rgb: [0, 0, 0],
    };
    let cfg = RenderConfig {
        vehicle: VehicleModel::Custom(geometry),
        ..flat_config(4)
    };
    let pose = at([0.0, 0.0, 1.0]);
    let mut r = MarkerRenderer::new(&cam, &body, cfg).unwrap();
    let (frame, truth) = r.render(&[pose], &mut Rng::new(1), 0, 0).unwrap();
    let (a_cam, b_cam) = (pose * Point3::from(a), pose * Point3::from(b));
    let centre = Vector3::new(0.0, 0.0, 1.0);
    let sphere_hit = |ray: &Vector3<f64>| -> bool {
        // Angle test of the issue: angle(ray, centre) < asin(R/d).
        ray.angle(&centre) < (0.02f64 / 1.0).asin()
    };
    let sees_marker = |u: f64, v: f64| -> bool {
        let ray = Vector3::new((u - 319.5) / F, (v - 239.5) / F, 1.0);
        sphere_hit(&ray) && cylinder_entry(&ray, &a_cam.coords, &b_cam.coords, boom_r).is_none()
    };
    let sees_boom = |u: f64, v: f64| -> bool {
        let ray = Vector3::new((u - 319.5) / F, (v - 239.5) / F, 1.0);
        sphere_hit(&ray) && cylinder_entry(&ray, &a_cam.coords, &b_cam.coords, boom_r).is_some()
    };
    let (mut n_marker, mut n_boom, mut expected_visible) = (0, 0, 0.0);
    for v in 225..255 {
        for u in 305..335 {
            let (uf, vf) = (u as f64, v as f64);
            let pts = [
                (0.0, 0.0),
                (-0.5, -0.5),
                (0.5, -0.5),
                (-0.5, 0.5),
                (0.5, 0.5),
            ];
            let val = frame.data[(v * 640 + u) * 3];
            if pts.iter().all(|(du, dv)| sees_marker(uf + du, vf + dv)) {
                assert_eq!(val, 255, "pixel ({u}, {v}) should show the marker");
                n_marker += 1;
            }
            if pts.iter().all(|(du, dv)| sees_boom(uf + du, vf + dv)) {
                assert_eq!(val, 0, "pixel ({u}, {v}) should show the boom");
                n_boom += 1;
            }
            // 4×4 samples per pixel (the test's own) for the visible area.
            for sy in 0..4 {
                for sx in 0..4 {
                    let su = uf - 0.5 + (sx as f64 + 0.5) / 4.0;
                    let sv = vf - 0.5 + (sy as f64 + 0.5) / 4.0;
                    expected_visible += sees_marker(su, sv) as u32 as f64 / 16.0;
                }
            }
        }
    }
    assert!(n_marker > 100 && n_boom > 20, "{n_marker} {n_boom}");
    // Visible fraction: the same sampling on the same rays (the renderer's rays equal
    // the pinhole rays here up to f32 storage), so the areas agree to a handful of
    // samples; the full conic area is ≈ 380 px², so 1 % is ≈ 60 samples.
    let full = truth.markers[0].radius_px.powi(2) * std::f64::consts::PI;
    let expect_frac = expected_visible / full;
    assert!(
        expect_frac < 0.85,
        "the boom must hide a real part: {expect_frac}"
    );
    assert!(
        (truth.markers[0].visible_fraction - expect_frac).abs() < 0.01,
        "{} vs {expect_frac}",
        truth.markers[0].visible_fraction
    );
}

#[test]
fn marker_behind_camera_is_not_drawn() {
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 40, 40]);
    let mut r = MarkerRenderer::new(&cam, &body, RenderConfig::ideal()).unwrap();
    for z in [-1.0, -0.01, 0.0] {
        let (frame, truth) = r
            .render(&[at([0.0, 0.0, z])], &mut Rng::new(1), 0, 0)
            .unwrap();
        assert!(
            frame.data.iter().all(|&x| x == 50),
            "z = {z}: something was drawn"
        );
        assert_eq!(truth.markers[0].center_px, None);
        assert_eq!(truth.markers[0].visible_fraction, 0.0);
    }
    // Off the image to the side (in front): not drawn, no centre, nothing visible.
    let (frame, truth) = r
        .render(&[at([5.0, 0.0, 1.0])], &mut Rng::new(1), 0, 0)
        .unwrap();
    assert!(frame.data.iter().all(|&x| x == 50));
    assert_eq!(truth.markers[0].center_px, None);
    assert_eq!(truth.markers[0].visible_fraction, 0.0);
}

#[test]
fn half_plane_occluder_hides_the_circular_segment() {
    // A 40 mm ball on the axis at 1.2 m (radius ≈ 9.2 px). An occluder edge at distance h
    // from the disc centre hides the segment of area r² acos(h/r) − h √(r² − h²).
    // Choose h so that 40 % is hidden; the truth must say 0.6 visible (the conic on the
    // axis is a circle; sampling error ≈ √(edge pixels) · (1/16)/√12 / area ≈ 1e-3).
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 255, 255]);
    let d: f64 = 1.2;
    let alpha = (0.02 / d).asin();
    let r_px = F * alpha.tan();
    let hidden = |h: f64| {
        (r_px * r_px * (h / r_px).acos() - h * (r_px * r_px - h * h).sqrt())
            / (std::f64::consts::PI * r_px * r_px)
    };
    // Bisection for hidden(h) = 0.4.
    let (mut lo, mut hi) = (0.0, r_px);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if hidden(mid) > 0.4 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let h = 0.5 * (lo + hi);
    let angle = 0.3f64;
    let point = [319.5 + h * angle.cos(), 239.5 + h * angle.sin()];
    let cfg = RenderConfig {
        distractors: vec![Distractor::half_plane(point, angle, [10, 10, 10])],
        ..flat_config(4)
    };
    let mut r = MarkerRenderer::new(&cam, &body, cfg).unwrap();
    let (frame, truth) = r
        .render(&[at([0.0, 0.0, d])], &mut Rng::new(1), 0, 0)
        .unwrap();
    assert!(
        (truth.markers[0].visible_fraction - 0.6).abs() < 0.005,
        "{}",
        truth.markers[0].visible_fraction
    );
    // Pixels well inside the occluded side are the occluder's colour.
    let u = (319.5 + (h + 4.0) * angle.cos()).round() as usize;
    let v = (239.5 + (h + 4.0) * angle.sin()).round() as usize;
    assert_eq!(frame.data[(v * 640 + u) * 3], 10);
    // And the visible part's centroid is pushed away from the occluder (what the
    // detector's circle fit must undo): by more than 1 px.
    let img: Vec<f64> = channel(&frame, 0, 0.0)
        .into_iter()
        .map(|x| if x > 20.0 { x } else { 0.0 })
        .collect();
    let (cu, cv, _) = centroid(&img, 640);
    let shift = (cu - 319.5) * angle.cos() + (cv - 239.5) * angle.sin();
    assert!(shift < -1.0, "shift {shift}");
}

#[test]
fn motion_blur_is_the_mean_of_the_sub_exposures() {
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 40, 40]);
    let mut r = MarkerRenderer::new(&cam, &body, RenderConfig::ideal()).unwrap();
    let p0 = at([-0.01, 0.0, 1.5]);
    let p1 = at([0.01, 0.005, 1.5]);
    let (f0, t0) = r.render(&[p0], &mut Rng::new(1), 0, 0).unwrap();
    let (f1, t1) = r.render(&[p1], &mut Rng::new(1), 0, 0).unwrap();
    let (fb, tb) = r.render(&[p0, p1], &mut Rng::new(1), 0, 0).unwrap();
    // Each frame rounds once: |blurred − (a + b)/2| ≤ 0.5 + 0.5 (both inputs rounded).
    let mut differs = 0;
    for ((a, b), m) in f0.data.iter().zip(&f1.data).zip(&fb.data) {
        let mean = 0.5 * (*a as f64 + *b as f64);
        assert!((*m as f64 - mean).abs() <= 1.0);
        differs += (a != b) as usize;
    }
    assert!(differs > 50);
    let c = tb.markers[0].center_in_ref_m;
    let mid = 0.5 * (t0.markers[0].center_in_ref_m.coords + t1.markers[0].center_in_ref_m.coords);
    assert!((c.coords - mid).norm() < 1e-15);
    assert!((tb.markers[0].visible_fraction - 1.0).abs() < 0.01);
    // Sub-exposure times are centred on mid-exposure.
    let cfg = RenderConfig {
        exposure_s: 0.02,
        motion_blur_samples: 4,
        ..RenderConfig::default()
    };
    let offs = cfg.sub_exposure_offsets_s();
    assert_eq!(offs.len(), 4);
    assert!((offs.iter().sum::<f64>()).abs() < 1e-15);
    assert!((offs[0] + 0.0075).abs() < 1e-15);
}

#[test]
fn defocus_blur_keeps_the_energy_and_the_centre() {
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 255, 255]);
    let p = [at([0.1, 0.05, 1.5])];
    let mut sharp = MarkerRenderer::new(&cam, &body, flat_config(4)).unwrap();
    let cfg = RenderConfig {
        blur_sigma_px: 1.5,
        ..flat_config(4)
    };
    let mut blurred = MarkerRenderer::new(&cam, &body, cfg).unwrap();
    let (fs, _) = sharp.render(&p, &mut Rng::new(1), 0, 0).unwrap();
    let (fb, _) = blurred.render(&p, &mut Rng::new(1), 0, 0).unwrap();
    let (us, vs, es) = centroid(&channel(&fs, 0, 0.0), 640);
    let (ub, vb, eb) = centroid(&channel(&fb, 0, 0.0), 640);
    // The kernel is normalized: energy is kept up to rounding (≤ 0.5 DN on each of the
    // ≈ 700 pixels the blur spreads over, random: ≈ √700 · 0.29 ≈ 8 DN of ≈ 8e4).
    assert!((eb - es).abs() < 1e-3 * es, "{eb} vs {es}");
    assert!((ub - us).abs() < 0.01 && (vb - vs).abs() < 0.01);
    // And it did blur: the light spreads over more pixels (a σ = 1.5 px blur widens
    // the lit ring by ≈ 3σ on every side of a ≈ 15 px disc).
    let lit = |f: &Frame| f.data.iter().step_by(3).filter(|&&x| x > 0).count();
    assert!(lit(&fb) > lit(&fs) + 100, "{} vs {}", lit(&fb), lit(&fs));
}

#[test]
fn noise_statistics_match_the_configuration() {
    // Background pixels (fast path) and pixels of a flat distractor (exact path) must
    // have mean ≈ level and variance ≈ read² + shot · level. With n samples the
    // standard error of the variance is σ²·√(2/n); 5σ bounds. 8-bit rounding adds
    // 1/12 DN² of variance (included).
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 40, 40]);
    let noise = SensorNoise {
        read_noise_dn: 2.0,
        shot_dn2_per_dn: 0.05,
    };
    let cfg = RenderConfig {
        noise,
        vehicle: VehicleModel::None,
        distractors: vec![Distractor::Rectangle {
            center_px: [320.0, 240.0],
            half_size_px: [100.0, 60.0],
            angle_rad: 0.0,
            rgb: [180, 180, 180],
        }],
        ..RenderConfig::default()
    };
    let mut r = MarkerRenderer::new(&cam, &body, cfg).unwrap();
    let (frame, _) = r
        .render(&[at([0.0, 0.0, -1.0])], &mut Rng::new(7), 0, 0)
        .unwrap();
    let stats = |pred: &dyn Fn(usize, usize) -> bool| {
        let mut xs = Vec::new();
        for v in 0..480 {
            for u in 0..640 {
                if pred(u, v) {
                    xs.push(frame.data[(v * 640 + u) * 3 + 1] as f64);
                }
            }
        }
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
        (m, var, n)
    };
    for (level, pred) in [
        (
            50.0,
            &(|u: usize, v: usize| !(200..440).contains(&u) || !(160..320).contains(&v))
                as &dyn Fn(usize, usize) -> bool,
        ),
        (180.0, &|u: usize, v: usize| {
            (230..410).contains(&u) && (190..290).contains(&v)
        }),
    ] {
        let (m, var, n) = stats(pred);
        let expect = noise.read_noise_dn.powi(2) + noise.shot_dn2_per_dn * level + 1.0 / 12.0;
        let se_var = expect * (2.0 / n).sqrt();
        assert!(
            (m - level).abs() < 5.0 * (expect / n).sqrt() + 0.02,
            "level {level}: mean {m}"
        );
        assert!(
            (var - expect).abs() < 5.0 * se_var + 0.05,
            "level {level}: var {var} vs {expect}"
        );
    }
}

#[test]
fn hummingbird_frame_hides_markers_where_its_parts_are() {
    // The default frame: booms to the balls in the rotor plane, a motor standing on
    // each boom end above its ball (body z down), a flat hub.
    // - Seen from straight below (body z toward the camera) nothing is in front of the
    //   balls but the boom ends, which reach the limb at the ball's centre depth and
    //   can hide at most a sliver there (< 1 %).
    // - Seen from straight above, each motor (radius 14 mm) covers the middle of its
    //   ball (radius 20 mm): about (14/20)² ≈ 49 % hidden (a little more: the motor is
    //   nearer the camera).
    // - Seen almost along a boom, the hub and the front ball hide the back ball.
    let cam = camera([0.0; 5]);
    let body = Body {
        name: "quad".to_string(),
        markers: vec![
            marker("front", [0.17, 0.0, 0.0], 0.04, [255, 40, 40]),
            marker("right", [0.0, 0.17, 0.0], 0.04, [40, 255, 40]),
            marker("back", [-0.17, 0.0, 0.0], 0.04, [40, 40, 255]),
            marker("left", [0.0, -0.17, 0.0], 0.04, [255, 220, 40]),
        ],
    };
    let mut r = MarkerRenderer::new(&cam, &body, RenderConfig::ideal()).unwrap();
    let mut with = MarkerRenderer::new(
        &cam,
        &body,
        RenderConfig {
            vehicle: VehicleModel::Hummingbird,
            ..RenderConfig::ideal()
        },
    )
    .unwrap();
    let below = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 2.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let (_, t) = with.render(&[below], &mut Rng::new(1), 0, 0).unwrap();
    for m in &t.markers {
        assert!((m.visible_fraction - 1.0).abs() < 0.01, "{m:?}");
    }
    let above = Isometry3::translation(0.0, 0.0, 2.0);
    let (_, t) = with.render(&[above], &mut Rng::new(1), 0, 0).unwrap();
    for m in &t.markers {
        assert!(
            m.visible_fraction > 0.35 && m.visible_fraction < 0.6,
            "{m:?}"
        );
    }
    // Body x (front boom) pointing at the camera, slightly tilted: the front marker hides
    // the boom; the back marker is behind the hub and boom.
    let rot =
        UnitQuaternion::rotation_between(&Vector3::x(), &Vector3::new(0.03, 0.05, -1.0)).unwrap();
    let grazing = Isometry3::from_parts(Translation3::new(0.0, 0.0, 2.0), rot);
    let (_, t_with) = with.render(&[grazing], &mut Rng::new(1), 0, 0).unwrap();
    let (_, t_without) = r.render(&[grazing], &mut Rng::new(1), 0, 0).unwrap();
    assert!(t_with.markers[2].visible_fraction < t_without.markers[2].visible_fraction - 0.05);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let cam = camera([0.0; 5]);
    let body = one_marker_body(0.04, [255, 40, 40]);
    let mut r = MarkerRenderer::new(&cam, &body, RenderConfig::ideal()).unwrap();
    assert_eq!(
        r.render(&[], &mut Rng::new(1), 0, 0).unwrap_err(),
        RenderError::NoPoses
    );
    let nan = at([f64::NAN, 0.0, 1.0]);
    assert_eq!(
        r.render(&[at([0.0; 3]), nan], &mut Rng::new(1), 0, 0)
            .unwrap_err(),
        RenderError::NonFinitePose { index: 1 }
    );
    let mut odd = camera([0.0; 5]);
    odd.intrinsics.width = 641;
    let yuyv = RenderConfig {
        format: PixelFormat::Yuyv,
        ..RenderConfig::ideal()
    };
    assert!(matches!(
        MarkerRenderer::new(&odd, &body, yuyv),
        Err(RenderError::InvalidCamera { .. })
    ));
    let mut bad_f = camera([0.0; 5]);
    bad_f.intrinsics.fx = -1.0;
    assert!(MarkerRenderer::new(&bad_f, &body, RenderConfig::ideal()).is_err());
    let bad_body = one_marker_body(0.0, [255, 0, 0]);
    assert!(matches!(
        MarkerRenderer::new(&cam, &bad_body, RenderConfig::ideal()),
        Err(RenderError::InvalidMarker { .. })
    ));
    for cfg in [
        RenderConfig {
            supersample: 0,
            ..RenderConfig::ideal()
        },
        RenderConfig {
            blur_sigma_px: f64::NAN,
            ..RenderConfig::ideal()
        },
        RenderConfig {
            format: PixelFormat::Gray8,
            ..RenderConfig::ideal()
        },
        RenderConfig {
            background_rgb: [300.0, 0.0, 0.0],
            ..RenderConfig::ideal()
        },
    ] {
        assert!(matches!(
            MarkerRenderer::new(&cam, &body, cfg),
            Err(RenderError::InvalidConfig { .. })
        ));
    }
    let mut wrong = Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width: 320,
        height: 240,
        format: PixelFormat::Rgb8,
        data: vec![0; 320 * 240 * 3],
    };
    assert!(matches!(
        r.render_into(&[at([0.0, 0.0, 1.0])], &mut Rng::new(1), 0, 0, &mut wrong),
        Err(RenderError::FrameMismatch { .. })
    ));
}

/// Area of the sphere's image in the normalized plane from its conic matrix (see
/// `off_axis_conic_centre_and_area_match_theory`).
fn conic_area_normalized(c: &Vector3<f64>, radius: f64) -> f64 {
    let m = -(c * c.transpose() - Matrix3::identity() * (c.norm_squared() - radius * radius));
    let (a, b, cc) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
    std::f64::consts::PI * m.determinant().abs() / (a * cc - b * b).powf(1.5)
}

#[test]
fn image_border_cuts_the_visible_fraction() {
    // A 60 mm ball at 1 m whose image straddles the left border: the visible fraction is
    // the in-image part of the conic (the test's own 8×8 rays per pixel against the
    // angle criterion) over the conic's whole area (conic matrix). Sampling error
    // ≈ √(edge px) · (1/64)/√12 / area ≈ 1e-4; 2e-3 leaves room.
    let cam = camera([0.0; 5]);
    let radius = 0.03;
    let body = one_marker_body(2.0 * radius, [255, 255, 255]);
    let c = Vector3::new(-319.5 / F * 1.0 + 0.004, 0.02, 1.0);
    let mut r = MarkerRenderer::new(&cam, &body, flat_config(8)).unwrap();
    let (_, truth) = r
        .render(&[at([c.x, c.y, c.z])], &mut Rng::new(1), 0, 0)
        .unwrap();
    let alpha = (radius / c.norm()).asin();
    let mut inside = 0.0;
    for v in 200..300 {
        for u in 0..40 {
            for sy in 0..8 {
                for sx in 0..8 {
                    let su = u as f64 - 0.5 + (sx as f64 + 0.5) / 8.0;
                    let sv = v as f64 - 0.5 + (sy as f64 + 0.5) / 8.0;
                    let ray = Vector3::new((su - 319.5) / F, (sv - 239.5) / F, 1.0);
                    inside += (ray.angle(&c) < alpha) as u32 as f64 / 64.0;
                }
            }
        }
    }
    let expect = inside / (conic_area_normalized(&c, radius) * F * F);
    assert!(expect > 0.3 && expect < 0.8, "{expect}");
    let got = truth.markers[0].visible_fraction;
    assert!((got - expect).abs() < 2e-3, "{got} vs {expect}");
    // The centre itself lies just inside the image, so it is reported.
    assert!(truth.markers[0].center_px.is_some());
}
