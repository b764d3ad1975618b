//! Ray–shape intersections for the renderer, all in the camera frame.
//!
//! Rays start at the camera centre and have the direction `r = (x, y, 1)` where `(x, y)`
//! are undistorted normalized coordinates, so the ray parameter `t` of a hit is its
//! camera-frame depth `z`: depths of different shapes along one ray compare directly.

use nalgebra::{Matrix3, Vector3};

/// Pixel-level classification of a shape against a pixel's footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Cover {
    /// No ray through the pixel hits the shape.
    Out,
    /// Every ray through the pixel hits the shape.
    In,
    /// Unknown: supersample.
    Edge,
}

/// Angular test helper: a sphere seen from the camera centre as a cone.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cone {
    /// Unit direction of the centre.
    pub dir: Vector3<f64>,
    /// cos of (half-angle − pixel footprint): above → surely inside (2.0 = never).
    pub cos_in: f64,
    /// cos of (half-angle + pixel footprint): below → surely outside.
    pub cos_out: f64,
    /// cos of (half-angle + tile footprint): below → the whole tile is outside.
    pub cos_out_tile: f64,
}

/// How far rays stray from a centre ray: over one pixel and over one tile of pixels.
/// Both are normalized-plane distances, which bound angles (the gnomonic map only
/// stretches).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Footprint {
    /// Largest distance from a pixel's centre ray to any ray through that pixel.
    pub pixel: f64,
    /// Largest distance from a tile's centre ray to any ray through that tile.
    pub tile: f64,
}

impl Cone {
    /// `center`: sphere centre (camera frame), `radius` its radius, `fp` the footprints
    /// (bounds on the angle between a centre ray and the rays it stands for).
    /// `None` when the camera is inside the sphere.
    pub fn new(center: &Vector3<f64>, radius: f64, fp: Footprint) -> Option<Cone> {
        let eps = fp.pixel;
        let d = center.norm();
        if d <= radius || d <= 0.0 {
            return None;
        }
        let alpha = (radius / d).asin();
        let cos_in = if alpha > eps {
            (alpha - eps).cos()
        } else {
            2.0
        };
        let cos_out = (alpha + eps).min(std::f64::consts::PI).cos();
        let cos_out_tile = (alpha + fp.tile).min(std::f64::consts::PI).cos();
        Some(Cone {
            dir: center / d,
            cos_in,
            cos_out,
            cos_out_tile,
        })
    }

    /// Whether every ray of the tile whose centre ray is `r` misses the cone.
    #[inline]
    pub fn tile_out(&self, r: &Vector3<f64>) -> bool {
        self.dir.dot(r) / r.norm() < self.cos_out_tile
    }

    /// Classifies the pixel whose centre ray is `r` (not necessarily unit).
    #[inline]
    pub fn classify(&self, r: &Vector3<f64>) -> Cover {
        let c = self.dir.dot(r) / r.norm();
        if c > self.cos_in {
            Cover::In
        } else if c < self.cos_out {
            Cover::Out
        } else {
            Cover::Edge
        }
    }
}

/// A sphere in the camera frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sphere {
    /// Centre, camera frame, metres.
    pub c: Vector3<f64>,
    /// |c|² − R².
    pub d2_minus_r2: f64,
    /// 1 / R².
    pub inv_r2: f64,
}

impl Sphere {
    pub fn new(c: Vector3<f64>, radius: f64) -> Sphere {
        let d2 = c.norm_squared();
        Sphere {
            c,
            d2_minus_r2: d2 - radius * radius,
            inv_r2: 1.0 / (radius * radius),
        }
    }

    /// The ray `r` hits the sphere at depth `t` with `μ = cos(angle between the surface
    /// normal and the viewing direction)`; `None` if it misses.
    ///
    /// Hit ⇔ `r·c > 0` and `(r·c)² > |r|²(|c|² − R²)`, which is exactly "the angle
    /// between the ray and the centre direction is below asin(R/|c|)".
    #[inline]
    pub fn hit(&self, r: &Vector3<f64>) -> Option<(f64, f64)> {
        let dot = r.dot(&self.c);
        if dot <= 0.0 {
            return None;
        }
        let rr = r.norm_squared();
        let disc = dot * dot - rr * self.d2_minus_r2;
        if disc <= 0.0 {
            return None;
        }
        let sd = disc.sqrt();
        let t = (dot - sd) / rr;
        if t <= 0.0 {
            return None;
        }
        // disc = |r|² (R² − ρ²) with ρ the distance from the centre to the ray line, and
        // μ = √(1 − ρ²/R²).
        let mu = (disc * self.inv_r2 / rr).sqrt().min(1.0);
        Some((t, mu))
    }
}

/// A capped cylinder (flat end discs) in the camera frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cylinder {
    /// One end of the axis.
    pub a: Vector3<f64>,
    /// The other end.
    pub b: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
    /// Distance from the pixel centre ray to the axis above which the pixel is surely
    /// outside (radius + footprint at the farthest point).
    pub out_dist: f64,
    /// A cheaper test in the normalized image plane, when both end spheres are in
    /// front of the camera: the image lies within the 2-D capsule around the segment
    /// between the projected ends (`p`, `q`) of radius `r2d` (squared, footprint
    /// included).
    flat: Option<Flat>,
    /// `b − a`, `|b − a|²`, `(b − a)·(−a)`, and the constant term of the quadratic.
    ba: Vector3<f64>,
    baba: f64,
    baoc: f64,
    k0: f64,
}

#[derive(Debug, Clone, Copy)]
struct Flat {
    p: [f64; 2],
    e: [f64; 2],
    ee: f64,
    r2d_sq: f64,
    r2d_tile_sq: f64,
}

impl Flat {
    /// Squared distance from `(x, y)` to the projected segment.
    #[inline]
    fn dist_sq(&self, r: &Vector3<f64>) -> f64 {
        let w = [r.x - self.p[0], r.y - self.p[1]];
        let t = if self.ee > 0.0 {
            ((w[0] * self.e[0] + w[1] * self.e[1]) / self.ee).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let dx = w[0] - t * self.e[0];
        let dy = w[1] - t * self.e[1];
        dx * dx + dy * dy
    }
}

/// A disc in the normalized plane containing the conic of a sphere, centred at the
/// projected centre `p`. With `α = asin(R/d)` and `θ` the centre's angle off the axis,
/// the conic is an ellipse with radial semi-axis `(tan(θ+α) − tan(θ−α))/2`, tangential
/// semi-axis `sin α / √(cos²θ − sin²α)`, centred `(tan(θ+α) + tan(θ−α))/2 − tan θ`
/// beyond `p`; every point of it lies within (offset + larger semi-axis) of `p`.
fn conic_disc(c: &Vector3<f64>, radius: f64) -> Option<([f64; 2], f64)> {
    let d = c.norm();
    if c.z <= radius * (1.0 + 1e-9) || d <= radius {
        return None;
    }
    let p = [c.x / c.z, c.y / c.z];
    let sa = radius / d;
    let alpha = sa.asin();
    let ct = c.z / d;
    let den = ct * ct - sa * sa;
    if den <= 0.0 {
        return None;
    }
    let theta = ct.clamp(-1.0, 1.0).acos();
    let (tp, tm, t0) = ((theta + alpha).tan(), (theta - alpha).tan(), theta.tan());
    let a_rad = 0.5 * (tp - tm);
    let b_tan = sa / den.sqrt();
    let offset = (0.5 * (tp + tm) - t0).abs();
    // 1e-9 relative slack for rounding.
    Some((p, (offset + a_rad.max(b_tan)) * (1.0 + 1e-9) + 1e-12))
}

impl Cylinder {
    pub fn new(a: Vector3<f64>, b: Vector3<f64>, radius: f64, fp: Footprint) -> Cylinder {
        let eps = fp.pixel;
        let far = a.norm().max(b.norm()) + radius;
        // Rays through one pixel diverge from its centre ray by at most eps (radians),
        // so at distance L from the camera by at most L·tan(eps); 1 % margin.
        let out_dist = radius + 1.01 * far * eps.tan() + 1e-12;
        // The capped cylinder lies in the convex hull of its two end spheres; the image
        // of that hull is the convex hull of the two conics, which lies in the 2-D
        // capsule around the discs containing them. `eps` is also the largest
        // normalized-plane distance between a pixel's centre and any of its rays.
        let flat = match (conic_disc(&a, radius), conic_disc(&b, radius)) {
            (Some((p, rp)), Some((q, rq))) => {
                let e = [q[0] - p[0], q[1] - p[1]];
                let r2d = rp.max(rq) * (1.0 + 1e-9) + eps;
                let r2d_tile = rp.max(rq) * (1.0 + 1e-9) + fp.tile;
                Some(Flat {
                    p,
                    e,
                    ee: e[0] * e[0] + e[1] * e[1],
                    r2d_sq: r2d * r2d,
                    r2d_tile_sq: r2d_tile * r2d_tile,
                })
            }
            _ => None,
        };
        let ba = b - a;
        let baba = ba.norm_squared();
        let baoc = -ba.dot(&a);
        let k0 = baba * a.norm_squared() - baoc * baoc - radius * radius * baba;
        Cylinder {
            a,
            b,
            radius,
            out_dist,
            flat,
            ba,
            baba,
            baoc,
            k0,
        }
    }

    /// Conservative pixel classification: `Out` or `Edge` (thin shapes are never
    /// classified `In`; they are always supersampled).
    #[inline]
    pub fn classify(&self, r: &Vector3<f64>) -> Cover {
        if let Some(f) = &self.flat
            && f.dist_sq(r) > f.r2d_sq
        {
            return Cover::Out;
        }
        if line_segment_distance(r, &self.a, &self.b) > self.out_dist {
            Cover::Out
        } else {
            Cover::Edge
        }
    }

    /// Whether every ray of the tile whose centre ray is `r` misses the cylinder
    /// (`false` when unknown).
    #[inline]
    pub fn tile_out(&self, r: &Vector3<f64>) -> bool {
        self.flat.is_some_and(|f| f.dist_sq(r) > f.r2d_tile_sq)
    }

    /// Depth of the first hit of the ray `r` (from the camera centre), if any.
    #[inline]
    pub fn hit(&self, r: &Vector3<f64>) -> Option<f64> {
        // The same quadratic as `ray_capped_cylinder` with the ray-independent terms
        // precomputed; for a convex solid the side entry, when it lies between the cap
        // planes, is the first hit, otherwise only the cap on that side can be.
        let bard = self.ba.dot(r);
        let rr = r.norm_squared();
        let k2 = self.baba * rr - bard * bard;
        if k2 <= 1e-12 * self.baba * rr {
            return ray_capped_cylinder(r, &self.a, &self.b, self.radius);
        }
        let k1 = -self.baba * self.a.dot(r) - self.baoc * bard;
        let h = k1 * k1 - k2 * self.k0;
        if h < 0.0 {
            return None;
        }
        let h = h.sqrt();
        let t = (-k1 - h) / k2;
        if t <= 0.0 {
            return ray_capped_cylinder(r, &self.a, &self.b, self.radius);
        }
        let y = self.baoc + t * bard;
        if y > 0.0 && y < self.baba {
            return Some(t);
        }
        let plane = if y <= 0.0 { 0.0 } else { self.baba };
        let tc = (plane - self.baoc) / bard;
        ((k1 + k2 * tc).abs() < h && tc > 0.0).then_some(tc)
    }
}

/// Distance between the line through the origin with direction `r` and the segment
/// `a`–`b`.
#[inline]
pub(crate) fn line_segment_distance(r: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let rn = r / r.norm();
    let e = b - a;
    let a_perp = a - rn * rn.dot(a);
    let e_perp = e - rn * rn.dot(&e);
    let ee = e_perp.norm_squared();
    let u = if ee > 0.0 {
        (-a_perp.dot(&e_perp) / ee).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a_perp + e_perp * u).norm()
}

/// First intersection depth (`t > 0`, ray `t·r` from the origin) of a ray with a capped
/// cylinder of axis `a`–`b` and radius `radius`.
pub(crate) fn ray_capped_cylinder(
    r: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    radius: f64,
) -> Option<f64> {
    let ba = b - a;
    let oc = -a; // ray origin (0) minus a
    let baba = ba.norm_squared();
    let bard = ba.dot(r);
    let baoc = ba.dot(&oc);
    let rr = r.norm_squared();
    // Quadratic k2 t² + 2 k1 t + k0 = 0 for the infinite cylinder (times |ba|²).
    let k2 = baba * rr - bard * bard;
    let k1 = baba * oc.dot(r) - baoc * bard;
    let k0 = baba * oc.norm_squared() - baoc * baoc - radius * radius * baba;
    let mut best: Option<f64> = None;
    let mut consider = |t: f64| {
        if t > 0.0 && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    };
    if k2 > 1e-18 * baba * rr {
        let h = k1 * k1 - k2 * k0;
        if h < 0.0 {
            return None;
        }
        let h = h.sqrt();
        let t = (-k1 - h) / k2;
        let y = baoc + t * bard;
        if y > 0.0 && y < baba {
            consider(t);
        }
    }
    // End caps: planes through a and b perpendicular to the axis.
    if bard.abs() > 0.0 {
        for plane in [0.0, baba] {
            let t = (plane - baoc) / bard;
            let p = r * t; // point on the ray
            let w = p - a;
            let along = w.dot(&ba) / baba;
            let perp2 = (w - ba * along).norm_squared();
            if perp2 <= radius * radius {
                consider(t);
            }
        }
    }
    best
}

/// An ellipsoid, as seen from the camera: ray coordinates mapped into its unit-sphere
/// frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ellipsoid {
    /// Maps a camera-frame direction into the unit-sphere frame.
    pub m: Matrix3<f64>,
    /// The camera centre in the unit-sphere frame.
    pub o: Vector3<f64>,
    /// Bounding cone of the circumscribed sphere (for `Out`).
    pub outer: Cone,
    /// Bounding cone of the inscribed sphere (for `In`), if the camera is outside it.
    pub inner: Option<Cone>,
}

impl Ellipsoid {
    /// Conservative pixel classification.
    #[inline]
    pub fn classify(&self, r: &Vector3<f64>) -> Cover {
        match self.outer.classify(r) {
            Cover::Out => Cover::Out,
            _ => match self.inner.map(|c| c.classify(r)) {
                Some(Cover::In) => Cover::In,
                _ => Cover::Edge,
            },
        }
    }

    /// Depth of the first hit of ray `r`, if any.
    #[inline]
    pub fn hit(&self, r: &Vector3<f64>) -> Option<f64> {
        let d = self.m * r;
        let dd = d.norm_squared();
        let od = self.o.dot(&d);
        let oo = self.o.norm_squared() - 1.0;
        let disc = od * od - dd * oo;
        if disc <= 0.0 {
            return None;
        }
        let t = (-od - disc.sqrt()) / dd;
        (t > 0.0).then_some(t)
    }
}

/// Exact normalized-plane bounding box `[xmin, xmax, ymin, ymax]` of the image of a
/// sphere (the conic), or `None` when the sphere reaches behind the camera's `z = 0`
/// plane (then its image is unbounded).
pub(crate) fn sphere_normalized_bbox(c: &Vector3<f64>, radius: f64) -> Option<[f64; 4]> {
    if c.z <= radius * (1.0 + 1e-9) {
        return None;
    }
    // Planes x = k z tangent to the sphere: (c.x − k c.z)² = R² (1 + k²).
    let axis = |cx: f64| -> [f64; 2] {
        let a = c.z * c.z - radius * radius;
        let s = radius * (cx * cx + a).max(0.0).sqrt();
        [(cx * c.z - s) / a, (cx * c.z + s) / a]
    };
    let [x0, x1] = axis(c.x);
    let [y0, y1] = axis(c.y);
    Some([x0, x1, y0, y1])
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn cylinder_side_and_cap_hits() {
        // Axis along x from (−1, 0, 5) to (1, 0, 5), radius 0.5: the ray along z hits
        // the side at depth 4.5; a ray along the axis direction from far away hits a cap.
        let a = Vector3::new(-1.0, 0.0, 5.0);
        let b = Vector3::new(1.0, 0.0, 5.0);
        let t = ray_capped_cylinder(&Vector3::new(0.0, 0.0, 1.0), &a, &b, 0.5).unwrap();
        assert!((t - 4.5).abs() < 1e-12);
        // Vertical cylinder (axis along z, from z = 4 to 6) seen end-on: cap at depth 4.
        let a = Vector3::new(0.0, 0.0, 4.0);
        let b = Vector3::new(0.0, 0.0, 6.0);
        let t = ray_capped_cylinder(&Vector3::new(0.05, 0.0, 1.0), &a, &b, 0.5).unwrap();
        assert!((t - 4.0).abs() < 1e-12);
        // Miss beside it.
        assert!(ray_capped_cylinder(&Vector3::new(0.2, 0.0, 1.0), &a, &b, 0.5).is_none());
    }

    #[test]
    fn fast_cylinder_hit_agrees_with_reference() {
        // Random cylinders in front of the camera and random rays: the precomputed form
        // must give the same first hit as the direct one (to rounding), and the
        // conservative classification must never call a hit pixel centre `Out`.
        let mut rng = kestrel_types::rng::Rng::new(17);
        let mut hits = 0;
        for _ in 0..200 {
            let a = Vector3::new(
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
                rng.range(0.5, 2.0),
            );
            let b = a + Vector3::new(
                rng.range(-0.2, 0.2),
                rng.range(-0.2, 0.2),
                rng.range(-0.2, 0.2),
            );
            let radius = rng.range(0.003, 0.03);
            let cyl = Cylinder::new(
                a,
                b,
                radius,
                Footprint {
                    pixel: 1e-3,
                    tile: 8e-3,
                },
            );
            for _ in 0..200 {
                let mid = (a + b) * 0.5;
                let r = Vector3::new(
                    mid.x / mid.z + rng.range(-0.15, 0.15),
                    mid.y / mid.z + rng.range(-0.15, 0.15),
                    1.0,
                );
                let fast = cyl.hit(&r);
                let slow = ray_capped_cylinder(&r, &a, &b, radius);
                match (fast, slow) {
                    (Some(x), Some(y)) => {
                        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
                        assert_ne!(cyl.classify(&r), Cover::Out);
                        hits += 1;
                    }
                    (None, None) => {}
                    // Grazing rays may differ by rounding: only when the hit is tangent.
                    (x, y) => {
                        let t = x.or(y).unwrap();
                        let p = r * t;
                        let w = p - a;
                        let e = b - a;
                        let along = w.dot(&e) / e.norm_squared();
                        let perp = (w - e * along).norm();
                        assert!(
                            (perp - radius).abs() < 1e-9
                                || along.abs() < 1e-9
                                || (along - 1.0).abs() < 1e-9,
                            "{x:?} vs {y:?}"
                        );
                    }
                }
            }
        }
        assert!(hits > 1000, "{hits}");
    }

    #[test]
    fn conic_disc_contains_the_conic() {
        // Sample the cone's boundary rays (angle α around the centre direction): every
        // one must meet z = 1 inside the disc, and the disc must not be loose (its
        // radius within 5 % of the farthest boundary point).
        let mut rng = kestrel_types::rng::Rng::new(4);
        for _ in 0..200 {
            let c = Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-0.8, 0.8),
                rng.range(0.5, 3.0),
            );
            let radius = rng.range(0.005, 0.2).min(0.5 * c.z);
            let Some((p, rho)) = conic_disc(&c, radius) else {
                continue;
            };
            let dir = c.normalize();
            let alpha = (radius / c.norm()).asin();
            let e1 = dir.cross(&Vector3::x()).normalize();
            let e2 = dir.cross(&e1);
            let mut far = 0.0f64;
            for k in 0..720 {
                let phi = k as f64 * std::f64::consts::TAU / 720.0;
                let ray = dir * alpha.cos() + (e1 * phi.cos() + e2 * phi.sin()) * alpha.sin();
                let q = [ray.x / ray.z, ray.y / ray.z];
                let dist = (q[0] - p[0]).hypot(q[1] - p[1]);
                assert!(dist <= rho, "{dist} > {rho}");
                far = far.max(dist);
            }
            assert!(rho < 1.05 * far, "{rho} vs {far}");
        }
    }

    #[test]
    fn sphere_bbox_is_tangent() {
        // A sphere at (0.3, −0.2, 2) with R = 0.1: the bbox edges are tangent directions:
        // the ray through each edge touches the sphere (distance to centre = R).
        let c = Vector3::new(0.3, -0.2, 2.0);
        let bb = sphere_normalized_bbox(&c, 0.1).unwrap();
        for (x, y) in [(bb[0], c.y / c.z), (bb[1], c.y / c.z)] {
            // Distance from the centre to the plane x = k z.
            let _ = y;
            let k = x;
            let dist = (c.x - k * c.z).abs() / (1.0 + k * k).sqrt();
            assert!((dist - 0.1).abs() < 1e-12);
        }
        for k in [bb[2], bb[3]] {
            let dist = (c.y - k * c.z).abs() / (1.0 + k * k).sqrt();
            assert!((dist - 0.1).abs() < 1e-12);
        }
    }
}
