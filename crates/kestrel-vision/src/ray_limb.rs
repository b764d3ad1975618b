//! A ball's limb found by its edge rather than by its colour (see
//! [`crate::DetectorConfig::ray_limb`]): rays cast from a point inside the ball, the
//! strongest colour edges along each ray, and the circle through the most of them.
//!
//! A real LED ball is not one colour: its top is a near-white highlight, its lower half
//! has the colour of the table it lights, and a colour box holds a band of it. Its limb
//! is still an edge all round (the ball is brighter, or more saturated, than what is
//! behind it). Each ray keeps its [`EDGES_PER_RAY`] strongest local maxima of the colour
//! gradient (in full-range YUV, sampled bilinearly every ½ px, each maximum placed by a
//! parabola); circles through one of the two strongest edges on each of three rays 120°
//! apart are scored by how many rays have an edge on them (consensus over every such
//! triple, no randomness), the best is refitted (Kåsa, then Gauss–Newton on the
//! geometric distances) to the nearest edge of each ray within the band, and, unless
//! the rays started within the band of its centre, cast again from there so that the
//! share of the limb seen is measured about the ball's centre.
//!
//! Cost: ≈ 1 M instructions per cast of 64 rays over a blob of r 15 px (callgrind),
//! and one or two casts per fit. It runs only on big blobs the colour tests rejected,
//! and on an untracked marker's big chosen blob; Kestrel's simulated flights and the
//! POV-Ray sets (balls of r < 8 px) never reach it.

use crate::circle::{CircleFit, circumcircle, geometric, kasa};
use crate::refine::Src;
use kestrel_types::yuv_from_rgb_unrounded;

/// Rays per fit. At the smallest radius the fit is tried on (8 px) neighbouring rays
/// meet the limb 2π·8/64 ≈ 0.8 px apart: every limb pixel is crossed.
pub(crate) const RAYS: usize = 64;

/// Edges kept per ray (strongest first): the limb, and what lies beyond it or inside it
/// (a highlight's rim, the glow's edge on the table, an occluder).
pub(crate) const EDGES_PER_RAY: usize = 3;

/// Sampling step along a ray, px (bilinear samples).
const STEP_PX: f64 = 0.5;

/// Weakest edge kept, DN per px (colour distance in full-range YUV). JPEG and sensor
/// noise of σ ≈ 2 DN per channel give a central difference over 1 px whose norm over the
/// three channels averages ≈ 1.6·√2·σ ≈ 4.5 DN/px; a lit ball's limb measured 10–80
/// DN/px on the real photos.
const MIN_EDGE_DN_PER_PX: f32 = 6.0;

/// How far beyond the circle a polygon's corner reaches, as a share of the radius: a
/// square's corners lie `√2 − 1 ≈ 0.41` of the inscribed circle's radius beyond it,
/// a regular n-gon's `1/cos(π/n) − 1` (fewer sides reach farther, but a triangle is
/// no candidate for a circle).
pub(crate) const CORNER_REACH: f64 = 0.5;

/// Most corner rays (see [`RayLimb::corners`]) a ball may have: an eighth of the rays.
/// A square's sides leave ≈ ⅓ of the rays to its corners (the rays more than ≈ 30° off
/// a side's normal end beyond the band), a diamond of r 9 px measured 17–20 of 64; a
/// ball's own limb has none, and what lies beside it (the edge of a lit surface, a
/// neighbour) touched 1 of 64 rays of controllers.png's red ball and 1–4 of
/// headset.png's.
pub(crate) const MAX_CORNER_RAYS: usize = RAYS / 8;

/// One edge on a ray: position, px, and strength, DN/px.
#[derive(Debug, Clone, Copy, Default)]
struct Edge {
    x: f64,
    y: f64,
    g: f32,
}

/// Reusable buffers.
#[derive(Debug, Default)]
pub(crate) struct RayLimbScratch {
    /// Per ray, its edges (strongest first) and how many.
    edges: Vec<([Edge; EDGES_PER_RAY], usize)>,
    /// Samples of one ray, YUV.
    samples: Vec<[f32; 3]>,
    grad: Vec<f32>,
    /// Per ray, how far its samples reached, px.
    reach: Vec<f64>,
    patch: Patch,
    pts: Vec<(f64, f64)>,
    use_pt: Vec<bool>,
    on: Vec<bool>,
}

/// A circle fitted to a limb's edges.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayLimb {
    pub cu: f64,
    pub cv: f64,
    pub r: f64,
    /// Rays (of those that stayed in the image) with an edge on the circle.
    pub on_limb: usize,
    /// Rays that stayed in the image for the circle's whole radius and beyond.
    pub rays: usize,
    /// Rays off the circle whose strongest edge lies beyond it by at most
    /// [`CORNER_REACH`] of the radius: a polygon's corners.
    pub corners: usize,
    /// The longest run of neighbouring rays on the circle (gaps of one ray bridged),
    /// as an angle, rad.
    pub arc_rad: f64,
}

/// Tolerances of the fit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayLimbParams {
    /// Plausible radii, px.
    pub r_lo: f64,
    pub r_hi: f64,
    /// Half-width of the band around a circle within which an edge is on it: the larger
    /// of this, px, …
    pub band_px: f64,
    /// … and this share of the radius (a sphere off the optical axis images as an
    /// ellipse; see `DetectorConfig::outside_margin_rel`).
    pub band_rel: f64,
}

impl RayLimb {
    /// The share of the rays in the image that meet an edge on the circle.
    pub fn seen(&self) -> f64 {
        self.on_limb as f64 / self.rays.max(1) as f64
    }
}

impl RayLimbParams {
    /// Half-width of the band around a circle of radius `r`, px.
    pub fn band(&self, r: f64) -> f64 {
        self.band_px.max(self.band_rel * r)
    }
}

/// The limb of the ball around `(u0, v0)` (a point inside it): rays out to `reach` px.
/// `None` when no circle in the plausible radius range has edges on a third of the
/// rays.
pub(crate) fn fit(
    src: &Src<'_>,
    (u0, v0): (f64, f64),
    reach: f64,
    p: &RayLimbParams,
    s: &mut RayLimbScratch,
) -> Option<RayLimb> {
    cast(src, (u0, v0), reach, s);
    let (k, c) = consensus(p, s)?;
    // Seen from an off-centre start the near side's rays meet the limb steeply, but a
    // ball's limb still carries most of them (headset.png's red, started ⅚ r off its
    // centre: 42 of 64); fewer than a third is no ball, and not worth the second cast.
    if 3 * k < RAYS {
        return None;
    }
    let c = refit(c, p, s)?;
    // Again from the circle's own centre: the share of the limb seen is an angle about
    // the ball's centre, and rays from an off-centre point meet the near side steeply.
    // From a start within the band of the centre the rays are those rays already (and
    // reach past the limb: `reach` covers the blob, which the circle holds).
    let off = (c.cu - u0).hypot(c.cv - v0);
    if off > p.band(c.r) || reach < c.r + 2.0 * p.band(c.r) {
        cast(src, (c.cu, c.cv), 2.0 * c.r, s);
        let c = refit(c, p, s)?;
        return Some(measure(c, (c.cu, c.cv), p, s));
    }
    Some(measure(c, (u0, v0), p, s))
}

/// The share of the rays from the centre of circle `c` that meet an edge on it (of the
/// rays that stay in the image past it).
pub(crate) fn seen_on(
    src: &Src<'_>,
    c: (f64, f64, f64),
    p: &RayLimbParams,
    s: &mut RayLimbScratch,
) -> f64 {
    let c = CircleFit {
        cu: c.0,
        cv: c.1,
        r: c.2,
    };
    cast(src, (c.cu, c.cv), c.r + 2.0 * p.band(c.r) + 2.0, s);
    measure(c, (c.cu, c.cv), p, s).seen()
}

/// The image around the rays as f32 YUV, converted once per pixel (each sample reads
/// four): `w × h` pixels from `(x0, y0)`. YUYV's chroma is interpolated between the
/// centres of the pixel pairs it belongs to (`x = 2i + ½`), at its own resolution: read
/// per pixel it would be a staircase whose steps move each chroma edge by up to ½ px.
#[derive(Debug, Default)]
struct Patch {
    px: Vec<[f32; 3]>,
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

impl Patch {
    /// Fills the patch with the pixels within `reach` (+1) of `(u0, v0)`.
    fn fill(&mut self, src: &Src<'_>, (u0, v0): (f64, f64), reach: f64) {
        let lo = |c: f64| (c - reach - 1.0).floor().max(0.0) as usize;
        let hi = |c: f64, n: usize| ((c + reach + 2.0).ceil().max(0.0) as usize).min(n);
        (self.x0, self.y0) = (lo(u0), lo(v0));
        let (x1, y1) = (hi(u0, src.width), hi(v0, src.height));
        self.w = x1.saturating_sub(self.x0);
        self.h = y1.saturating_sub(self.y0);
        self.px.clear();
        for y in self.y0..self.y0 + self.h {
            for x in self.x0..self.x0 + self.w {
                let p = if src.yuyv {
                    // Y of this pixel; chroma between its pair's centre and the
                    // neighbouring pair's, a quarter of the way (clamped at the image's
                    // first and last pair).
                    let pair = |i: isize| {
                        let i = i.clamp(0, (src.width / 2) as isize - 1) as usize;
                        let b = (y * src.width + 2 * i) * 2;
                        [f32::from(src.data[b + 1]), f32::from(src.data[b + 3])]
                    };
                    let own = (x / 2) as isize;
                    let other = if x % 2 == 0 { own - 1 } else { own + 1 };
                    let (a, b) = (pair(own), pair(other));
                    [
                        f32::from(src.data[(y * src.width + x) * 2]),
                        a[0] + (b[0] - a[0]) * 0.25,
                        a[1] + (b[1] - a[1]) * 0.25,
                    ]
                } else {
                    let i = (y * src.width + x) * 3;
                    let [r, g, b] = [src.data[i], src.data[i + 1], src.data[i + 2]].map(f64::from);
                    yuv_from_rgb_unrounded(r, g, b).map(|c| c as f32)
                };
                self.px.push(p);
            }
        }
    }

    /// Bilinear YUV at image point `(x, y)`; `None` off the patch (or on its last row
    /// or column).
    #[inline]
    fn sample(&self, x: f64, y: f64) -> Option<[f32; 3]> {
        let (lx, ly) = (x - self.x0 as f64, y - self.y0 as f64);
        if !(lx >= 0.0 && ly >= 0.0) {
            return None;
        }
        let (ix, iy) = (lx as usize, ly as usize);
        if ix + 1 >= self.w || iy + 1 >= self.h {
            return None;
        }
        let (fx, fy) = ((lx - ix as f64) as f32, (ly - iy as f64) as f32);
        let i = iy * self.w + ix;
        let (a, b, c, d) = (
            self.px[i],
            self.px[i + 1],
            self.px[i + self.w],
            self.px[i + self.w + 1],
        );
        let lerp = |k: usize| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            top + (bottom - top) * fy
        };
        Some([lerp(0), lerp(1), lerp(2)])
    }
}

/// Casts the rays from `(u0, v0)` and keeps each ray's strongest edges.
fn cast(src: &Src<'_>, (u0, v0): (f64, f64), reach: f64, s: &mut RayLimbScratch) {
    s.patch.fill(src, (u0, v0), reach);
    s.edges.clear();
    s.reach.clear();
    let n_steps = (reach / STEP_PX).ceil().max(0.0) as usize;
    for i in 0..RAYS {
        let a = std::f64::consts::TAU * i as f64 / RAYS as f64;
        let (dx, dy) = (a.cos(), a.sin());
        s.samples.clear();
        for j in 0..=n_steps {
            let t = j as f64 * STEP_PX;
            match s.patch.sample(u0 + t * dx, v0 + t * dy) {
                Some(yuv) => s.samples.push(yuv),
                None => break,
            }
        }
        // Central differences over 1 px, squared (the maxima are those of the
        // gradient; the square root is taken only at the maxima).
        s.grad.clear();
        s.grad.push(0.0);
        for w in s.samples.windows(3) {
            let (d0, d1, d2) = (w[2][0] - w[0][0], w[2][1] - w[0][1], w[2][2] - w[0][2]);
            s.grad.push(d0 * d0 + d1 * d1 + d2 * d2);
        }
        // (2·STEP_PX = 1 px: the difference is the gradient per px.)
        let min2 = MIN_EDGE_DN_PER_PX * MIN_EDGE_DN_PER_PX;
        let mut edges = [Edge::default(); EDGES_PER_RAY];
        let mut n = 0usize;
        for j in 1..s.grad.len().saturating_sub(1) {
            let g2 = s.grad[j];
            if !(g2 >= min2 && g2 >= s.grad[j - 1] && g2 > s.grad[j + 1]) {
                continue;
            }
            let (gm, g, gp) = (s.grad[j - 1].sqrt(), g2.sqrt(), s.grad[j + 1].sqrt());
            // Parabola through the three gradients: the maximum's offset, in steps.
            let den = gm - 2.0 * g + gp;
            let off = if den < 0.0 {
                (0.5 * (gm - gp) / den).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let t = (j as f64 + off as f64) * STEP_PX;
            let e = Edge {
                x: u0 + t * dx,
                y: v0 + t * dy,
                g,
            };
            // Insert by strength into the kept few.
            let mut at = n.min(EDGES_PER_RAY);
            while at > 0 && edges[at - 1].g < g {
                at -= 1;
            }
            if at < EDGES_PER_RAY {
                for q in (at + 1..EDGES_PER_RAY).rev() {
                    edges[q] = edges[q - 1];
                }
                edges[at] = e;
                n = (n + 1).min(EDGES_PER_RAY);
            }
        }
        s.edges.push((edges, n));
        s.reach
            .push(s.samples.len().saturating_sub(1) as f64 * STEP_PX);
    }
}

/// Distance of the edge of `ray` nearest to circle `c`, from the circle.
fn nearest(edges: &([Edge; EDGES_PER_RAY], usize), c: &CircleFit) -> Option<(f64, Edge)> {
    let mut best: Option<(f64, Edge)> = None;
    for e in &edges.0[..edges.1] {
        let (dx, dy) = (e.x - c.cu, e.y - c.cv);
        let d = ((dx * dx + dy * dy).sqrt() - c.r).abs();
        if best.is_none_or(|b| d < b.0) {
            best = Some((d, *e));
        }
    }
    best
}

/// The circle through one of the two strongest edges on each of three rays 120° apart
/// with the most rays having an edge within the band (ties: the smaller summed
/// distance), and that count.
fn consensus(p: &RayLimbParams, s: &RayLimbScratch) -> Option<(usize, CircleFit)> {
    let third = RAYS / 3;
    let mut best: Option<(usize, f64, CircleFit)> = None;
    // The two strongest edges of each ray make the hypotheses (the limb is one of
    // them on nearly every ray: 58–63 of 64 rays of the real photos' balls); all kept
    // edges score them.
    let top2 = |e: &([Edge; EDGES_PER_RAY], usize)| e.1.min(2);
    for i in 0..RAYS {
        let (ea, eb, ec) = (
            &s.edges[i],
            &s.edges[(i + third) % RAYS],
            &s.edges[(i + 2 * third) % RAYS],
        );
        for a in &ea.0[..top2(ea)] {
            for b in &eb.0[..top2(eb)] {
                for c in &ec.0[..top2(ec)] {
                    let Some(circ) = circumcircle((a.x, a.y), (b.x, b.y), (c.x, c.y)) else {
                        continue;
                    };
                    if circ.r < p.r_lo || circ.r > p.r_hi {
                        continue;
                    }
                    let band = p.band(circ.r);
                    let (mut k, mut sum) = (0usize, 0.0);
                    for (left, ray) in s.edges.iter().enumerate().map(|(j, e)| (RAYS - j, e)) {
                        if let Some((k_best, ..)) = best
                            && k + left < k_best
                        {
                            break;
                        }
                        if let Some((d, _)) = nearest(ray, &circ)
                            && d <= band
                        {
                            k += 1;
                            sum += d;
                        }
                    }
                    let better = match &best {
                        None => true,
                        Some((bk, bs, _)) => k > *bk || (k == *bk && sum < *bs),
                    };
                    if better {
                        best = Some((k, sum, circ));
                    }
                }
            }
        }
    }
    best.filter(|b| b.0 >= 3).map(|b| (b.0, b.2))
}

/// Least-squares circle through the nearest edge of each ray within the band, three
/// times (the band follows the radius).
fn refit(mut c: CircleFit, p: &RayLimbParams, s: &mut RayLimbScratch) -> Option<CircleFit> {
    for _ in 0..3 {
        let band = p.band(c.r);
        s.pts.clear();
        for ray in &s.edges {
            if let Some((d, e)) = nearest(ray, &c)
                && d <= band
            {
                s.pts.push((e.x, e.y));
            }
        }
        if s.pts.len() < 3 {
            return None;
        }
        s.use_pt.clear();
        s.use_pt.resize(s.pts.len(), true);
        c = geometric(&s.pts, &s.use_pt, kasa(&s.pts, &s.use_pt)?)?;
        if !(c.r >= p.r_lo && c.r <= p.r_hi) {
            return None;
        }
    }
    Some(c)
}

/// Which rays (cast from `origin`, within the band of `c`'s centre) have an edge on `c`,
/// the longest run of them, and the corner rays.
fn measure(c: CircleFit, origin: (f64, f64), p: &RayLimbParams, s: &mut RayLimbScratch) -> RayLimb {
    let band = p.band(c.r);
    // A ray that left the image before passing the limb says nothing: it counts neither
    // as seen nor in the total, and breaks a run.
    let (mut rays, mut corners) = (0usize, 0usize);
    s.on.clear();
    // The rays start within the band of the centre.
    let off = (c.cu - origin.0).hypot(c.cv - origin.1);
    for (ray, reach) in s.edges.iter().zip(&s.reach) {
        let reached = *reach >= c.r + band + off;
        rays += usize::from(reached);
        let on = reached && nearest(ray, &c).is_some_and(|(d, _)| d <= band);
        s.on.push(on);
        // Off the circle, its strongest edge just beyond it: a corner.
        if reached && !on && ray.1 > 0 {
            let out = (ray.0[0].x - c.cu).hypot(ray.0[0].y - c.cv) - c.r;
            corners += usize::from(out > band && out <= CORNER_REACH * c.r);
        }
    }
    let on_limb = s.on.iter().filter(|&&b| b).count();
    // Longest circular run of rays on the limb, a single ray off between two on bridged
    // (noise, a speck on the ball).
    let bridged = |i: usize| s.on[i] || (s.on[(i + RAYS - 1) % RAYS] && s.on[(i + 1) % RAYS]);
    let run = match (0..RAYS).find(|&i| !bridged(i)) {
        None => RAYS,
        Some(start) => {
            let (mut best, mut run) = (0usize, 0usize);
            for q in 1..=RAYS {
                if bridged((start + q) % RAYS) {
                    run += 1;
                    best = best.max(run);
                } else {
                    run = 0;
                }
            }
            best
        }
    };
    RayLimb {
        cu: c.cu,
        cv: c.cv,
        r: c.r,
        on_limb,
        rays,
        corners,
        arc_rad: std::f64::consts::TAU * run as f64 / RAYS as f64,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::testutil::{BG, COLOURS, Canvas};
    use kestrel_types::rng::Rng;

    const PARAMS: RayLimbParams = RayLimbParams {
        r_lo: 4.0,
        r_hi: 80.0,
        band_px: 1.0,
        band_rel: 0.077,
    };

    fn run(
        cnv: &Canvas,
        yuyv: bool,
        start: (f64, f64),
        reach: f64,
        rng: &mut Rng,
    ) -> Option<RayLimb> {
        let data = if yuyv {
            cnv.to_yuyv(2.0, rng)
        } else {
            cnv.to_rgb8(2.0, rng)
        };
        let src = Src {
            data: &data,
            width: cnv.w,
            height: cnv.h,
            yuyv,
        };
        fit(&src, start, reach, &PARAMS, &mut RayLimbScratch::default())
    }

    /// Discs (r 8–40 px, any colour, RGB and YUYV, started off-centre by up to ½ r) are
    /// fitted with all but at most two rays on the limb, no corner, and the centre within
    /// ¼ px; squares of the same areas at any angle leave more than [`MAX_CORNER_RAYS`]
    /// rays to their corners (a square's corners take ≈ ⅓ of the rays: measured ≥ 14 of
    /// 64 here), whatever circle the consensus chose.
    #[test]
    fn discs_have_no_corners_and_squares_have_many() {
        let mut rng = Rng::new(41);
        let (w, h) = (120usize, 120usize);
        let mut fewest_square_corners = usize::MAX;
        for trial in 0..40 {
            let yuyv = trial % 2 == 1;
            let r = rng.range(8.0, 40.0);
            let col = COLOURS[trial % 4];
            let (cu, cv) = (rng.range(58.0, 62.0), rng.range(58.0, 62.0));
            let a = rng.range(0.0, std::f64::consts::TAU);
            let start = (
                cu + 0.5 * r * rng.uniform() * a.cos(),
                cv + 0.5 * r * rng.uniform() * a.sin(),
            );
            let mut disc = Canvas::new(w, h, BG);
            disc.disc(cu, cv, r, col);
            let f = run(&disc, yuyv, start, 2.0 * r + 2.0, &mut rng).expect("disc fitted");
            let e = (f.cu - cu).hypot(f.cv - cv);
            assert!(
                e < 0.25,
                "trial {trial}: disc r {r:.1} centred {e:.3} px off"
            );
            assert_eq!(f.corners, 0, "trial {trial}: disc r {r:.1}: {f:?}");
            assert!(f.on_limb >= RAYS - 2, "trial {trial}: disc r {r:.1}: {f:?}");
            let mut square = Canvas::new(w, h, BG);
            // Of the disc's area.
            let half = 0.5 * r * std::f64::consts::PI.sqrt();
            square.rect(
                cu,
                cv,
                half,
                half,
                rng.range(0.0, std::f64::consts::FRAC_PI_2),
                col,
            );
            if let Some(f) = run(&square, yuyv, start, 2.0 * r + 2.0, &mut rng) {
                fewest_square_corners = fewest_square_corners.min(f.corners);
                assert!(
                    f.corners > MAX_CORNER_RAYS,
                    "trial {trial}: square {half:.1}: {f:?}"
                );
            }
        }
        eprintln!("fewest corner rays of a square: {fewest_square_corners}");
    }
}
