//! Centre estimation of an accepted blob: the paper's robust centre of gravity, then a
//! sub-pixel soft (luma-weighted) centroid seeded by it.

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

/// Scratch for [`soft_centroid`].
#[derive(Debug, Default)]
pub(crate) struct SoftScratch {
    pub ring: Vec<f64>,
    pub core: Vec<f64>,
}

/// Result of the soft centroid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Soft {
    pub u: f64,
    pub v: f64,
    /// Radius of the disc with the same soft area, pixels.
    pub radius: f64,
}

/// How far (px) the second pass may re-centre from the seed.
const RECENTRE_PX: f64 = 1.5;

impl Src<'_> {
    /// Calls `f(x, luma)` for pixels `xlo..=xhi` of row `y`.
    #[inline(always)]
    fn luma_span(&self, y: usize, xlo: usize, xhi: usize, mut f: impl FnMut(usize, f32)) {
        if self.yuyv {
            let row = &self.data[(y * self.width + xlo) * 2..(y * self.width + xhi + 1) * 2];
            for (i, p) in row.chunks_exact(2).enumerate() {
                f(xlo + i, p[0] as f32);
            }
        } else {
            let row = &self.data[(y * self.width + xlo) * 3..(y * self.width + xhi + 1) * 3];
            for (i, p) in row.chunks_exact(3).enumerate() {
                let l = 299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32;
                f(xlo + i, l as f32 * 1e-3);
            }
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

/// Sub-pixel centre by a luma-weighted ("soft membership") centroid.
///
/// An anti-aliased disc's pixels have luma `b + c·(m − b)` where `c` is the pixel's
/// coverage, `b` the background and `m` the marker's plateau. The weight
/// `w = min(Y − b, m − b)` is therefore proportional to coverage, and the weighted mean
/// of pixel centres is the disc's centre up to noise (the quantisation of a binary mask
/// disappears). `b` is the median luma of a 1.5-px ring just outside a circular window
/// of radius `r + pad` around the seed; `m` the median luma of the core (`d ≤ 0.6 r`).
/// Noise is not clamped at zero from below (only at −10 % of the plateau), so it adds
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
    s.ring.clear();
    s.core.clear();
    let core_r = (0.6 * radius).max(1.0);
    let win2 = win * win;
    for y in src.disc_rows(seed.1, reach) {
        let Some((a, b)) = src.disc_span(seed.0, seed.1, reach, y) else {
            continue;
        };
        let dy2 = (y as f64 - seed.1).powi(2);
        match src.disc_span(seed.0, seed.1, win, y) {
            Some((ia, ib)) => {
                if ia > a {
                    src.luma_span(y, a, ia - 1, |_, l| s.ring.push(l as f64));
                }
                if ib < b {
                    src.luma_span(y, ib + 1, b, |_, l| s.ring.push(l as f64));
                }
            }
            None => src.luma_span(y, a, b, |x, l| {
                if (x as f64 - seed.0).powi(2) + dy2 > win2 {
                    s.ring.push(l as f64)
                }
            }),
        }
        if let Some((ca, cb)) = src.disc_span(seed.0, seed.1, core_r, y) {
            src.luma_span(y, ca, cb, |_, l| s.core.push(l as f64));
        }
    }
    let b = median(&mut s.ring)?;
    let m = median(&mut s.core)?;
    let amp = m - b;
    if amp <= 1.0 {
        return None;
    }
    let (lo, hi) = ((-0.1 * amp) as f32, amp as f32);
    let bf = b as f32;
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
            src.luma_span(y, xa, xb, |x, l| {
                let w = (l - bf).clamp(lo, hi);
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
            radius: (sw / amp / std::f64::consts::PI).sqrt(),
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

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*m)
}
