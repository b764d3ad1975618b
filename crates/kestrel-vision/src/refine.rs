//! Centre estimation of an accepted blob: the paper's robust centre of gravity, then a
//! sub-pixel soft (coverage-weighted) centroid seeded by it, and the limb check (an
//! edge-based circle fit that finds a hidden slice of the limb).

use crate::cc::Run;

/// `x.ceil()` for |x| < 2⁶³ without a libm call (the x86-64 baseline has no `roundsd`).
#[inline(always)]
pub(crate) fn fceil(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t < x { t + 1.0 } else { t }
}

/// `x.floor()` for |x| < 2⁶³ without a libm call.
#[inline(always)]
pub(crate) fn ffloor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// The pixels of one frame, for reading luma around a blob.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Src<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub yuyv: bool,
}

impl Src<'_> {
    /// Luma of pixel (x, y), unrounded (RGB: exact BT.601 `0.299R + 0.587G + 0.114B`).
    #[inline]
    pub fn luma(&self, x: usize, y: usize) -> f64 {
        if self.yuyv {
            self.data[(y * self.width + x) * 2] as f64
        } else {
            let i = (y * self.width + x) * 3;
            let (r, g, b) = (
                self.data[i] as u32,
                self.data[i + 1] as u32,
                self.data[i + 2] as u32,
            );
            (299 * r + 587 * g + 114 * b) as f64 * 1e-3
        }
    }
}

/// The paper's robust centre of gravity (§III-A) of the hits in `runs` (all of one
/// component, in row order): only hits whose x and y both lie within `half_window_px`
/// of the medians of the hits' x and y enter the mean.
///
/// The row scan already sorts y; x is "presorted" within each run, so both medians come
/// from a difference-array histogram over the bounding box in O(runs + width + height)
/// without sorting any pixel list. `hist` is scratch space.
pub(crate) fn robust_cog<'r>(
    runs: impl Iterator<Item = &'r Run> + Clone,
    bbox: (u32, u32, u32, u32),
    count: u32,
    half_window_px: f64,
    hist: &mut Vec<i64>,
) -> Option<(f64, f64, u32)> {
    let (x_min, x_max, y_min, y_max) = bbox;
    let w = (x_max - x_min + 1) as usize;
    let h = (y_max - y_min + 1) as usize;
    hist.clear();
    hist.resize(w + 1 + h, 0);
    for r in runs.clone() {
        hist[(r.x0 - x_min) as usize] += 1;
        hist[(r.x1 - x_min) as usize + 1] -= 1;
        hist[w + 1 + (r.y - y_min) as usize] += r.len() as i64;
    }
    // Lower median: the ⌈n/2⌉-th smallest coordinate.
    let target = (count as i64 + 1) / 2;
    let median_of = |counts: &mut dyn Iterator<Item = i64>| -> Option<usize> {
        let mut acc = 0i64;
        for (i, c) in counts.enumerate() {
            acc += c;
            if acc >= target {
                return Some(i);
            }
        }
        None
    };
    let mut run_sum = 0i64;
    let mut xs = hist[..w].iter().map(|&d| {
        run_sum += d;
        run_sum
    });
    let mx = median_of(&mut xs)? as f64 + x_min as f64;
    let my = median_of(&mut hist[w + 1..].iter().copied())? as f64 + y_min as f64;
    let (lo_x, hi_x) = (mx - half_window_px, mx + half_window_px);
    let (mut n, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
    for r in runs {
        let y = r.y as f64;
        if (y - my).abs() > half_window_px {
            continue;
        }
        let a = (r.x0 as f64).max(fceil(lo_x));
        let b = (r.x1 as f64).min(ffloor(hi_x));
        if b < a {
            continue;
        }
        let k = b - a + 1.0;
        n += k as u32;
        sx += k * (a + b) * 0.5;
        sy += k * y;
    }
    if n == 0 {
        return None;
    }
    Some((sx / n as f64, sy / n as f64, n))
}

/// Scratch for [`soft_centroid`]: per-channel samples of the background ring and of
/// the marker's core.
#[derive(Debug, Default)]
pub(crate) struct SoftScratch {
    /// Per-channel 256-bin histograms (channel k at `256 k..256 (k + 1)`): pixel values
    /// are 8-bit, so the medians are a counting pass, not a selection.
    ring: Vec<u32>,
    core: Vec<u32>,
    /// Coverage patch of the limb check.
    patch: Vec<f32>,
    /// Limb points and their fit state.
    pts: Vec<(f64, f64)>,
    res: Vec<f64>,
    inlier: Vec<bool>,
    /// Unit directions of the limb rays, `LIMB_RAYS_MAX` evenly spaced.
    dirs: Vec<(f64, f64)>,
}

impl SoftScratch {
    /// Allocates the histograms.
    pub fn new() -> Self {
        SoftScratch {
            ring: vec![0; 3 * 256],
            core: vec![0; 3 * 256],
            dirs: (0..LIMB_RAYS_MAX)
                .map(|i| {
                    let (s, c) =
                        (std::f64::consts::TAU * i as f64 / LIMB_RAYS_MAX as f64).sin_cos();
                    (c, s)
                })
                .collect(),
            ..SoftScratch::default()
        }
    }

    /// Reserves the limb check's buffers for blobs of window side up to `win` px.
    pub fn reserve(&mut self, win: usize) {
        self.patch.reserve(win * win);
        self.pts.reserve(LIMB_RAYS_MAX);
        self.res.reserve(LIMB_RAYS_MAX);
        self.inlier.reserve(LIMB_RAYS_MAX);
    }
}

/// Lower median (the ⌊n/2⌋-th smallest value, as `select_nth_unstable(n / 2)`) of the
/// `n` 8-bit values counted in `h` (256 bins), or `None` when it is empty.
fn hist_median(h: &[u32], n: u32) -> Option<f64> {
    if n == 0 {
        return None;
    }
    let k = n / 2;
    let mut acc = 0u32;
    for (v, &c) in h.iter().enumerate() {
        acc += c;
        if acc > k {
            return Some(v as f64);
        }
    }
    None
}

/// Result of the soft centroid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Soft {
    pub u: f64,
    pub v: f64,
    /// Radius of the disc with the same soft area, pixels.
    pub radius: f64,
    /// Background colour and plateau − background (the coverage axis).
    pub bg: [f32; 3],
    pub dir: [f32; 3],
}

/// Largest radius of the core whose median colour is the plateau, px.
const CORE_MAX_PX: f64 = 3.0;

/// How far (px) the second pass may re-centre from the seed.
const RECENTRE_PX: f64 = 1.5;

/// Foreign-colour test of the soft centroid: a pixel whose colour lies farther than
/// `FOREIGN_REL · |m − b| + FOREIGN_ABS_DN` from the line background → plateau belongs
/// to something else (another marker's rim, a vehicle part) and gets no weight.
///
/// Derivation: along the line lie the marker's anti-aliased rim pixels
/// `b + c (m − b)`. Off it: sensor noise (σ ≤ 3.2 DN per channel at 255 DN:
/// √(1.5² + 0.03·255); two orthogonal dimensions, 4σ ≈ 13 DN → `FOREIGN_ABS_DN`) and
/// the limb darkening, which scales the rim's colour by ≥ 0.85 rather than mixing it
/// with the background: at most 0.15·|m| off the line, ≈ 0.1·|m − b| for the default
/// markers on a grey background. `FOREIGN_REL = 0.2` keeps both; a pixel of a
/// neighbouring marker of another colour (off the line by ≈ 0.8–1.4 |m − b| at full
/// coverage) is dropped from ≈ 25 % coverage on.
const FOREIGN_REL: f64 = 0.2;
/// See [`FOREIGN_REL`].
const FOREIGN_ABS_DN: f64 = 13.0;

impl Src<'_> {
    /// Calls `f(x, colour)` for pixels `xlo..=xhi` of row `y`: RGB as `[R, G, B]`; YUYV
    /// as `[Y, 0, 0]` (its chroma is shared by pixel pairs, which would bias a centroid
    /// by up to ½ px at the pairs' edges).
    #[inline(always)]
    fn colour_span(&self, y: usize, xlo: usize, xhi: usize, mut f: impl FnMut(usize, [f32; 3])) {
        if self.yuyv {
            let row = &self.data[(y * self.width + xlo) * 2..(y * self.width + xhi + 1) * 2];
            for (i, p) in row.chunks_exact(2).enumerate() {
                f(xlo + i, [p[0] as f32, 0.0, 0.0]);
            }
        } else {
            let row = &self.data[(y * self.width + xlo) * 3..(y * self.width + xhi + 1) * 3];
            for (i, p) in row.chunks_exact(3).enumerate() {
                f(xlo + i, [p[0] as f32, p[1] as f32, p[2] as f32]);
            }
        }
    }

    /// Colour of one pixel as [`Src::colour_span`] gives it.
    #[inline(always)]
    fn colour(&self, x: usize, y: usize) -> [f32; 3] {
        if self.yuyv {
            [self.data[(y * self.width + x) * 2] as f32, 0.0, 0.0]
        } else {
            let i = (y * self.width + x) * 3;
            [
                self.data[i] as f32,
                self.data[i + 1] as f32,
                self.data[i + 2] as f32,
            ]
        }
    }

    /// Pixel range of row `y` within distance `r` of `(cu, cv)`, clipped to the image.
    #[inline(always)]
    fn disc_span(&self, cu: f64, cv: f64, r: f64, y: usize) -> Option<(usize, usize)> {
        let dy = y as f64 - cv;
        let s2 = r * r - dy * dy;
        if s2 < 0.0 {
            return None;
        }
        let s = s2.sqrt();
        let lo = fceil(cu - s).max(0.0);
        let hi = ffloor(cu + s).min(self.width as f64 - 1.0);
        if hi < lo {
            return None;
        }
        Some((lo as usize, hi as usize))
    }

    /// Rows within distance `r` of `cv`, clipped to the image.
    #[inline(always)]
    fn disc_rows(&self, cv: f64, r: f64) -> std::ops::Range<usize> {
        let lo = fceil(cv - r).max(0.0) as usize;
        let hi = ffloor(cv + r).min(self.height as f64 - 1.0);
        if hi < lo as f64 {
            return 0..0;
        }
        lo..hi as usize + 1
    }
}

/// Sub-pixel centre by a coverage-weighted ("soft membership") centroid.
///
/// An anti-aliased disc's pixels have colour `b + c·(m − b)` where `c` is the pixel's
/// coverage, `b` the background colour and `m` the marker's plateau. Projecting a
/// pixel's colour onto the line from `b` to `m`, `c = (p − b)·(m − b) / |m − b|²`,
/// gives its coverage, and the coverage-weighted mean of pixel centres is the disc's
/// centre up to noise (the quantisation of a binary mask disappears). Working in colour
/// rather than luma matters twice over: a blue marker is only ≈ 15 DN brighter than a
/// grey background in luma but ≈ 200 DN in its blue channel, and a dark vehicle part
/// or a neighbouring marker of another colour in the window is far off the line:
/// pixels off it by more than [`FOREIGN_REL`]` · |m − b| + `[`FOREIGN_ABS_DN`] get no
/// weight, instead of pulling the centroid (bright neighbour) or pushing it (a dark
/// part below the background level). `b` is the per-channel median of a 1.5-px ring
/// just outside a circular window of radius `r + pad` around the seed (local, and
/// robust to a neighbour or a boom covering less than half of it); `m` the per-channel
/// median of the core (`d ≤ 0.6 r`). Coverage is clamped to `[−0.1, 1]`, so noise adds
/// variance but no bias. A second pass, re-centred on the first result, runs when the
/// first moved by more than ¼ px.
pub(crate) fn soft_centroid(
    src: &Src<'_>,
    seed: (f64, f64),
    radius: f64,
    pad: f64,
    s: &mut SoftScratch,
) -> Option<Soft> {
    let win = radius + pad;
    let reach = win + 1.5;
    // Background (ring win < d ≤ reach) and plateau (core), once, around the seed.
    if s.ring.len() != 3 * 256 || s.core.len() != 3 * 256 || s.dirs.len() != LIMB_RAYS_MAX {
        *s = SoftScratch::new();
    }
    s.ring.fill(0);
    s.core.fill(0);
    // The core: d ≤ 0.6 r, at most CORE_MAX_PX (≤ 29 px are plenty for a median).
    let core_r = (0.6 * radius).clamp(1.0, CORE_MAX_PX);
    let win2 = win * win;
    // Colour values are 8-bit integers (as f32), so they index the histograms exactly.
    let (mut n_ring, mut n_core) = (0u32, 0u32);
    let push = |h: &mut [u32], n: &mut u32, c: [f32; 3]| {
        *n += 1;
        h[c[0] as usize] += 1;
        h[256 + c[1] as usize] += 1;
        h[512 + c[2] as usize] += 1;
    };
    for y in src.disc_rows(seed.1, reach) {
        let Some((a, b)) = src.disc_span(seed.0, seed.1, reach, y) else {
            continue;
        };
        let dy2 = (y as f64 - seed.1).powi(2);
        match src.disc_span(seed.0, seed.1, win, y) {
            Some((ia, ib)) => {
                if ia > a {
                    src.colour_span(y, a, ia - 1, |_, c| push(&mut s.ring, &mut n_ring, c));
                }
                if ib < b {
                    src.colour_span(y, ib + 1, b, |_, c| push(&mut s.ring, &mut n_ring, c));
                }
            }
            None => src.colour_span(y, a, b, |x, c| {
                if (x as f64 - seed.0).powi(2) + dy2 > win2 {
                    push(&mut s.ring, &mut n_ring, c)
                }
            }),
        }
        if let Some((ca, cb)) = src.disc_span(seed.0, seed.1, core_r, y) {
            src.colour_span(y, ca, cb, |_, c| push(&mut s.core, &mut n_core, c));
        }
    }
    let mut bg = [0.0f64; 3];
    let mut dir = [0.0f64; 3];
    for k in 0..3 {
        bg[k] = hist_median(&s.ring[256 * k..256 * (k + 1)], n_ring)?;
        dir[k] = hist_median(&s.core[256 * k..256 * (k + 1)], n_core)? - bg[k];
    }
    let d2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL * d2.sqrt() + FOREIGN_ABS_DN;
    let foreign2 = (foreign * foreign) as f32;
    let inv_d2 = (1.0 / d2) as f32;
    let bgf = [bg[0] as f32, bg[1] as f32, bg[2] as f32];
    let df = [dir[0] as f32, dir[1] as f32, dir[2] as f32];
    let (mut cu, mut cv) = seed;
    let mut out = None;
    for _ in 0..2 {
        if (cu - seed.0).abs() > RECENTRE_PX || (cv - seed.1).abs() > RECENTRE_PX {
            break;
        }
        let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for y in src.disc_rows(cv, win) {
            let Some((xa, xb)) = src.disc_span(cu, cv, win, y) else {
                continue;
            };
            let (mut rw, mut rx) = (0.0f32, 0.0f32);
            src.colour_span(y, xa, xb, |x, p| {
                let q = [p[0] - bgf[0], p[1] - bgf[1], p[2] - bgf[2]];
                let dot = q[0] * df[0] + q[1] * df[1] + q[2] * df[2];
                let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
                // |q|² − (q·d)²/|d|²: squared distance from the line b → m; off it by
                // more than `foreign`, the pixel is something else and weighs 0.
                let keep = qq - dot * dot * inv_d2 <= foreign2;
                let w = if keep {
                    (dot * inv_d2).clamp(-0.1, 1.0)
                } else {
                    0.0
                };
                rw += w;
                rx += w * (x - xa) as f32;
            });
            sw += rw as f64;
            sx += rx as f64 + rw as f64 * xa as f64;
            sy += rw as f64 * y as f64;
        }
        if sw <= 0.0 {
            return out;
        }
        let (nu, nv) = (sx / sw, sy / sw);
        out = Some(Soft {
            u: nu,
            v: nv,
            radius: (sw / std::f64::consts::PI).sqrt(),
            bg: bgf,
            dir: df,
        });
        // Re-centre only when the window was noticeably off: a window displaced by δ
        // biases the centroid only through the (median-subtracted, ≈ 0) background, so
        // below ¼ px a second pass changes nothing measurable (tested: same errors).
        if (nu - cu).abs() < 0.25 && (nv - cv).abs() < 0.25 {
            break;
        }
        cu = nu;
        cv = nv;
    }
    out
}

/// A circle fitted to a blob's limb, with how much of the limb is missing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LimbFit {
    pub cu: f64,
    pub cv: f64,
    pub r: f64,
    /// Rays whose edge lies inside the fitted circle (hidden limb).
    pub inside: usize,
    /// Rays with an edge point.
    pub rays: usize,
}

/// Coverage `(p − b)·d / |d|²` of one pixel (0 for a foreign colour), as in
/// [`soft_centroid`].
#[inline(always)]
fn coverage(p: [f32; 3], bg: [f32; 3], dir: [f32; 3], inv_d2: f32, foreign2: f32) -> f32 {
    let q = [p[0] - bg[0], p[1] - bg[1], p[2] - bg[2]];
    let dot = q[0] * dir[0] + q[1] * dir[1] + q[2] * dir[2];
    let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
    if qq - dot * dot * inv_d2 > foreign2 {
        0.0
    } else {
        (dot * inv_d2).clamp(0.0, 1.0)
    }
}

/// `√(x² + y²)` without `hypot`'s overflow care (small pixel offsets only).
#[inline(always)]
fn dist(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// The coverage axis of [`coverage`].
struct CovParams {
    bg: [f32; 3],
    dir: [f32; 3],
    inv_d2: f32,
    foreign2: f32,
}

/// Coverage of image pixel `xy` (patch cell `ij` of a patch `pw` wide), computed on
/// first use.
#[inline(always)]
fn cov(
    patch: &mut [f32],
    src: &Src<'_>,
    pw: usize,
    xy: (usize, usize),
    ij: (usize, usize),
    p: &CovParams,
) -> f32 {
    let j = ij.1 * pw + ij.0;
    let c = patch[j];
    if !c.is_nan() {
        return c;
    }
    let c = coverage(src.colour(xy.0, xy.1), p.bg, p.dir, p.inv_d2, p.foreign2);
    patch[j] = c;
    c
}

/// Where the coverage patch lies in the image.
struct PatchGeom {
    x0: usize,
    y0: usize,
    pw: usize,
    ph: usize,
}

/// Bilinear coverage at image point `(x, y)`, `None` outside the patch.
#[inline(always)]
fn bilinear(
    patch: &mut [f32],
    src: &Src<'_>,
    g: &PatchGeom,
    cp: &CovParams,
    x: f64,
    y: f64,
) -> Option<f32> {
    let (x0, y0, pw, ph) = (g.x0, g.y0, g.pw, g.ph);
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    if fx < 0.0 || fy < 0.0 || fx > (pw - 1) as f64 || fy > (ph - 1) as f64 {
        return None;
    }
    let (ix, iy) = ((fx as usize).min(pw - 2), (fy as usize).min(ph - 2));
    let (ax, ay) = ((fx - ix as f64) as f32, (fy - iy as f64) as f32);
    let (c00, c10, c01, c11) = (
        cov(patch, src, pw, (x0 + ix, y0 + iy), (ix, iy), cp),
        cov(patch, src, pw, (x0 + ix + 1, y0 + iy), (ix + 1, iy), cp),
        cov(patch, src, pw, (x0 + ix, y0 + iy + 1), (ix, iy + 1), cp),
        cov(
            patch,
            src,
            pw,
            (x0 + ix + 1, y0 + iy + 1),
            (ix + 1, iy + 1),
            cp,
        ),
    );
    let top = c00 + ax * (c10 - c00);
    let bot = c01 + ax * (c11 - c01);
    Some(top + ay * (bot - top))
}

/// Inlier bands of the successive limb fits, px.
const LIMB_BANDS_PX: [f64; 3] = [1.0, 0.6, 0.4];

/// Fewest limb rays (blobs with 2π r < 24); must divide [`LIMB_RAYS_MAX`].
const LIMB_RAYS_MIN: usize = 16;
/// Largest number of limb rays: 32 edge points with σ ≈ 0.1 px give the centre to
/// ≈ 0.1·√(2/32) ≈ 0.025 px, below the figure to reach.
const LIMB_RAYS_MAX: usize = 32;
/// March step along a limb ray, px; the crossing is interpolated linearly between the
/// two samples around it (the bilinear coverage is nearly linear over ½ px of a ray).
const LIMB_STEP_PX: f64 = 0.5;
/// How far inside the soft-area radius the limb rays start, px: an occluder that hides
/// part of the limb comes in from outside the disc, so it crosses the last 1 px of
/// every ray it hides (a boom into the ball's centre, a motor over its top).
const LIMB_START_IN_PX: f64 = 1.0;
/// Floor of the inside/outside cut of the limb fit, px: edge points of a whole disc
/// scatter by σ ≈ 0.05–0.1 px (noise over a ≈ 100 DN/px coverage ramp) plus the
/// pixel-grid ripple of a box-filtered edge (≲ 0.1 px); 0.3 px is ≥ 3σ of both.
const LIMB_CUT_MIN_PX: f64 = 0.3;

/// Edge-based check of a round blob's limb. Along `2π r` rays from the soft centre
/// `s0` the coverage (bilinear over a patch of pixel coverages, foreign colours 0) is
/// marched outwards from `max(r/2, r − LIMB_START_IN_PX)` in ½-px steps to its ½ crossing, the disc's outline. A
/// circle is fitted to these points (Kåsa's algebraic fit) three times, each on the
/// points within [`LIMB_BANDS_PX`] of the last circle; a ray ending more than
/// `max(3σ, LIMB_CUT_MIN_PX)` inside the final circle (σ = 1.4826 × the median of the
/// residuals outside it, which no occluder can produce) is hidden. An occluder
/// only removes coverage, so its rays end *inside* the circle: `inside` counts them.
/// Rays that leave the image are not used. `None` when fewer than 8 rays remain.
pub(crate) fn limb_fit(src: &Src<'_>, s0: &Soft, s: &mut SoftScratch) -> Option<LimbFit> {
    let r0 = s0.radius;
    let half = fceil(r0 + 3.5) as isize;
    let (cx, cy) = (ffloor(s0.u) as isize, ffloor(s0.v) as isize);
    let x0 = (cx - half).max(0) as usize;
    let y0 = (cy - half).max(0) as usize;
    let x1 = ((cx + half + 1) as usize).min(src.width - 1);
    let y1 = ((cy + half + 1) as usize).min(src.height - 1);
    if x1 <= x0 + 2 || y1 <= y0 + 2 {
        return None;
    }
    let (pw, ph) = (x1 - x0 + 1, y1 - y0 + 1);
    let d2 = s0.dir.iter().map(|d| d * d).sum::<f32>();
    if d2 <= 1.0 {
        return None;
    }
    let foreign = FOREIGN_REL as f32 * d2.sqrt() + FOREIGN_ABS_DN as f32;
    let (inv_d2, foreign2) = (1.0 / d2, foreign * foreign);
    // Coverage of the patch's pixels, computed on first use (NaN: not yet): the rays
    // touch only a band around the limb.
    s.patch.clear();
    s.patch.resize(pw * ph, f32::NAN);
    let cp = CovParams {
        bg: s0.bg,
        dir: s0.dir,
        inv_d2,
        foreign2,
    };
    let g = PatchGeom { x0, y0, pw, ph };
    let mut at = |x: f64, y: f64| bilinear(&mut s.patch, src, &g, &cp, x, y);
    // 2π r rays, rounded to 16 or 32 (directions from a table).
    let n_rays = if std::f64::consts::TAU * r0 < 24.0 {
        LIMB_RAYS_MIN
    } else {
        LIMB_RAYS_MAX
    };
    s.pts.clear();
    let (t0, t_max) = ((0.5 * r0).max(r0 - LIMB_START_IN_PX), r0 + 2.5);
    let stride = LIMB_RAYS_MAX / n_rays;
    for i in 0..n_rays {
        let (dx, dy) = s.dirs[i * stride];
        let mut t = t0;
        let Some(mut prev) = at(s0.u + t * dx, s0.v + t * dy) else {
            continue;
        };
        let mut edge = None;
        if prev < 0.5 {
            edge = Some(t0);
        }
        while edge.is_none() && t < t_max {
            let tn = t + LIMB_STEP_PX;
            let Some(c) = at(s0.u + tn * dx, s0.v + tn * dy) else {
                break;
            };
            if c < 0.5 {
                edge = Some(t + LIMB_STEP_PX * ((prev - 0.5) / (prev - c)).clamp(0.0, 1.0) as f64);
            }
            prev = c;
            t = tn;
        }
        if let Some(rho) = edge {
            s.pts.push((s0.u + rho * dx, s0.v + rho * dy));
        }
    }
    let n = s.pts.len();
    if n < 8 {
        return None;
    }
    // Start from the soft centre and the median edge radius (robust to a hidden arc),
    // then two fits, each on the points within the cut of the previous circle.
    s.res.clear();
    s.res
        .extend(s.pts.iter().map(|&(x, y)| dist(x - s0.u, y - s0.v)));
    let mut c = (s0.u, s0.v, median(&mut s.res)?);
    // Refit on the points within a shrinking band of the last circle: the start is
    // biased towards the visible side (the soft centre), so a tight band at once could
    // keep a shallow cut; 1 px, then 0.6, then 0.4 px (≥ 3σ of whole-limb edge points).
    for band in LIMB_BANDS_PX {
        s.inlier.clear();
        s.inlier.extend(
            s.pts
                .iter()
                .map(|&(x, y)| (dist(x - c.0, y - c.1) - c.2).abs() <= band),
        );
        if s.inlier.iter().filter(|&&b| b).count() < 8 {
            return None;
        }
        c = circle_kasa(&s.pts, &s.inlier, (s0.u, s0.v))?;
    }
    // Noise scale from the residuals outside the circle only: an occluder pulls edges
    // inwards, never outwards, so those are free of it (the median of |e| for a
    // half-normal is 0.6745 σ, as for the MAD).
    s.res.clear();
    s.res.extend(s.pts.iter().filter_map(|&(x, y)| {
        let e = dist(x - c.0, y - c.1) - c.2;
        (e > 0.0).then_some(e)
    }));
    let sigma = if s.res.len() >= 4 {
        1.4826 * median(&mut s.res)?
    } else {
        0.0
    };
    let cut = (3.0 * sigma).max(LIMB_CUT_MIN_PX);
    let inside = s
        .pts
        .iter()
        .filter(|&&(x, y)| dist(x - c.0, y - c.1) - c.2 < -cut)
        .count();
    Some(LimbFit {
        cu: c.0,
        cv: c.1,
        r: c.2,
        inside,
        rays: n,
    })
}

/// Kåsa's algebraic circle fit to the points marked in `use_pt`: least squares on
/// `x² + y² + D x + E y + F = 0`, in coordinates centred on `origin`. With the edge
/// points spread over most of the circle (a whole or nearly whole limb) its bias is
/// far below the points' scatter, and it needs no iteration.
fn circle_kasa(pts: &[(f64, f64)], use_pt: &[bool], origin: (f64, f64)) -> Option<(f64, f64, f64)> {
    let (mut sxx, mut sxy, mut syy, mut sx, mut sy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut sxz, mut syz, mut sz) = (0.0, 0.0, 0.0);
    for (&(x, y), _) in pts.iter().zip(use_pt).filter(|p| *p.1) {
        let (u, v) = (x - origin.0, y - origin.1);
        let z = u * u + v * v;
        sxx += u * u;
        sxy += u * v;
        syy += v * v;
        sx += u;
        sy += v;
        n += 1.0;
        sxz += u * z;
        syz += v * z;
        sz += z;
    }
    let m = nalgebra::Matrix3::new(sxx, sxy, sx, sxy, syy, sy, sx, sy, n);
    let sol = m.lu().solve(&nalgebra::Vector3::new(-sxz, -syz, -sz))?;
    let (d, e, f) = (sol[0], sol[1], sol[2]);
    let r2 = 0.25 * (d * d + e * e) - f;
    if !(r2.is_finite() && r2 > 0.0) {
        return None;
    }
    Some((origin.0 - 0.5 * d, origin.1 - 0.5 * e, r2.sqrt()))
}

/// Upper median (the ⌊n/2⌋-th smallest value) of `v`, reordering it in place; `None` when
/// it is empty. The one median of the crate (the circle fit uses it too).
pub(crate) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*m)
}

/// A circle of *known* radius through a partly hidden limb.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KnownFit {
    pub cu: f64,
    pub cv: f64,
}

/// Band of a limb point on the known circle, px: the ½-coverage edge points of a whole
/// limb scatter by σ ≲ 0.15 px (see [`LIMB_CUT_MIN_PX`]) and the predicted radius is
/// good to ≈ 3 % (≈ 0.15 px at r = 5); 0.5 px is ≈ 3σ of both together.
const KNOWN_BAND_PX: f64 = 0.5;

/// The centre of a ball of known image radius `r` (from a pose: `f·R/depth`) whose limb
/// is partly hidden. Limb points come from [`limb_fit`]'s rays, cast from the soft centre
/// out to `r + 2.5` px; an occluder ends its rays *inside* the true circle, never
/// outside, so of the centres through each pair of points (two per pair) the one with
/// the most points on the circle and at most a tenth well outside it (noise, glow) wins, and is refined by
/// Gauss–Newton on the points within [`KNOWN_BAND_PX`]. With the radius known, two
/// parameters rest on the visible arc, far better conditioned than a free circle on a
/// short arc. `None` with fewer than 6 points on the circle.
pub(crate) fn known_radius_fit(
    src: &Src<'_>,
    s0: &Soft,
    r: f64,
    s: &mut SoftScratch,
) -> Option<KnownFit> {
    if !(r.is_finite() && r > 0.5) {
        return None;
    }
    let probe = Soft { radius: r, ..*s0 };
    s.pts.clear();
    let _ = limb_fit(src, &probe, s);
    let pts = &s.pts;
    let n = pts.len();
    if n < 6 {
        return None;
    }
    let score = |cu: f64, cv: f64| -> (usize, usize) {
        let (mut on, mut out) = (0, 0);
        for &(x, y) in pts {
            let d = dist(x - cu, y - cv) - r;
            if d.abs() <= KNOWN_BAND_PX {
                on += 1;
            } else if d > 2.0 * KNOWN_BAND_PX {
                out += 1;
            }
        }
        (on, out)
    };
    let mut best: Option<(f64, f64, usize)> = None;
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (pts[i], pts[j]);
            let (mx, my) = (0.5 * (a.0 + b.0), 0.5 * (a.1 + b.1));
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let chord = dist(dx, dy);
            if chord < 0.5 || chord > 2.0 * r {
                continue;
            }
            let h = (r * r - 0.25 * chord * chord).max(0.0).sqrt();
            let (nx, ny) = (-dy / chord, dx / chord);
            for sign in [1.0, -1.0] {
                let (cu, cv) = (mx + sign * h * nx, my + sign * h * ny);
                let (on, out) = score(cu, cv);
                if out <= n / 10 && best.is_none_or(|(_, _, b)| on > b) {
                    best = Some((cu, cv, on));
                }
            }
        }
    }
    let (mut cu, mut cv, _) = best?;
    // Gauss–Newton on the centre: minimise Σ (|p − c| − r)² over the points on the circle.
    for _ in 0..5 {
        let (mut jtj, mut jtr) = (nalgebra::Matrix2::zeros(), nalgebra::Vector2::zeros());
        for &(x, y) in pts {
            let d = dist(x - cu, y - cv);
            let e = d - r;
            if e.abs() > KNOWN_BAND_PX || d < 1e-9 {
                continue;
            }
            let j = nalgebra::Vector2::new(-(x - cu) / d, -(y - cv) / d);
            jtj += j * j.transpose();
            jtr += j * e;
        }
        let step = jtj.lu().solve(&(-jtr))?;
        cu += step[0];
        cv += step[1];
        if step.norm() < 1e-6 {
            break;
        }
    }
    let (inliers, out) = score(cu, cv);
    if inliers < 6 || out > n / 10 {
        return None;
    }
    // The visible limb must span more than a half circle: a circle of radius r through
    // an arc of more than 180° is unique, through a shorter one it can slide along the
    // cut (the centre is then not determined, and the ball is more than half hidden).
    s.res.clear();
    s.res.extend(
        pts.iter()
            .filter(|&&(x, y)| (dist(x - cu, y - cv) - r).abs() <= KNOWN_BAND_PX)
            .map(|&(x, y)| (y - cv).atan2(x - cu)),
    );
    s.res.sort_by(f64::total_cmp);
    let mut gap = s.res[0] + std::f64::consts::TAU - s.res[s.res.len() - 1];
    for w in s.res.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    // One ray spacing of slack: the arc's end points are partly cut by the occluder.
    let spacing = std::f64::consts::TAU / n.max(LIMB_RAYS_MIN) as f64;
    (gap < std::f64::consts::PI + spacing).then_some(KnownFit { cu, cv })
}
