//! Image-space helpers of the renderer: pixel rectangles, 2-D shapes (distractors and
//! occluders), the fast noise source and the separable Gaussian blur.

/// Half the diagonal of a pixel: the farthest a point inside a pixel is from its centre.
pub(crate) const PIXEL_HALF_DIAGONAL: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A rectangle of pixels `[u0, u1) × [v0, v1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct PxRect {
    pub u0: usize,
    pub v0: usize,
    pub u1: usize,
    pub v1: usize,
}

impl PxRect {
    #[inline]
    pub fn contains(&self, u: usize, v: usize) -> bool {
        u >= self.u0 && u < self.u1 && v >= self.v0 && v < self.v1
    }

    pub fn is_empty(&self) -> bool {
        self.u0 >= self.u1 || self.v0 >= self.v1
    }

    #[inline]
    pub fn overlaps(&self, o: &PxRect) -> bool {
        self.u0 < o.u1 && o.u0 < self.u1 && self.v0 < o.v1 && o.v0 < self.v1
    }

    fn union(&self, o: &PxRect) -> PxRect {
        PxRect {
            u0: self.u0.min(o.u0),
            v0: self.v0.min(o.v0),
            u1: self.u1.max(o.u1),
            v1: self.v1.max(o.v1),
        }
    }

    /// Grown by `m` pixels on every side, clipped to `w × h`; for YUYV (`even`) the
    /// column range is widened to whole pixel pairs.
    pub fn grown(&self, m: usize, w: usize, h: usize, even: bool) -> PxRect {
        let mut r = PxRect {
            u0: self.u0.saturating_sub(m),
            v0: self.v0.saturating_sub(m),
            u1: (self.u1 + m).min(w),
            v1: (self.v1 + m).min(h),
        };
        if even {
            r.u0 &= !1;
            r.u1 = (r.u1 + 1).min(w) & !1;
        }
        r
    }
}

/// Merges overlapping rectangles in place until none overlap (few rectangles: the
/// quadratic loop is cheaper than anything clever).
pub(crate) fn merge_rects(rects: &mut Vec<PxRect>) {
    rects.retain(|r| !r.is_empty());
    let mut changed = true;
    while changed {
        changed = false;
        'outer: for i in 0..rects.len() {
            for j in (i + 1)..rects.len() {
                if rects[i].overlaps(&rects[j]) {
                    let u = rects[i].union(&rects[j]);
                    rects[i] = u;
                    rects.swap_remove(j);
                    changed = true;
                    break 'outer;
                }
            }
        }
    }
}

/// A filled 2-D shape in pixel coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Shape2 {
    /// Rotated rectangle: centre, half sizes, cos and sin of its angle.
    Rect {
        cu: f64,
        cv: f64,
        hw: f64,
        hh: f64,
        cos: f64,
        sin: f64,
    },
    /// Disc: centre and radius.
    Disc { cu: f64, cv: f64, r: f64 },
}

impl Shape2 {
    /// Whether the point `(u, v)` (pixel coordinates) lies inside.
    #[inline]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        match *self {
            Shape2::Rect {
                cu,
                cv,
                hw,
                hh,
                cos,
                sin,
            } => {
                let (du, dv) = (u - cu, v - cv);
                let x = du * cos + dv * sin;
                let y = -du * sin + dv * cos;
                x.abs() <= hw && y.abs() <= hh
            }
            Shape2::Disc { cu, cv, r } => (u - cu).powi(2) + (v - cv).powi(2) <= r * r,
        }
    }

    /// Classifies the whole pixel `(u, v)` (centre coordinates).
    #[inline]
    pub fn classify(&self, u: f64, v: f64) -> super::shapes::Cover {
        use super::shapes::Cover;
        let h = PIXEL_HALF_DIAGONAL;
        match *self {
            Shape2::Rect {
                cu,
                cv,
                hw,
                hh,
                cos,
                sin,
            } => {
                let (du, dv) = (u - cu, v - cv);
                let x = (du * cos + dv * sin).abs();
                let y = (-du * sin + dv * cos).abs();
                if x > hw + h || y > hh + h {
                    Cover::Out
                } else if x <= hw - h && y <= hh - h {
                    Cover::In
                } else {
                    Cover::Edge
                }
            }
            Shape2::Disc { cu, cv, r } => {
                let d = ((u - cu).powi(2) + (v - cv).powi(2)).sqrt();
                if d > r + h {
                    Cover::Out
                } else if d <= r - h {
                    Cover::In
                } else {
                    Cover::Edge
                }
            }
        }
    }

    /// Bounding rectangle of pixels, clipped to the image; `None` when off-image.
    pub fn pixel_rect(&self, w: usize, h: usize) -> Option<PxRect> {
        let [umin, umax, vmin, vmax] = self.bounds();
        clip_continuous_rect(umin, umax, vmin, vmax, w, h)
    }

    /// Continuous bounding box `[umin, umax, vmin, vmax]`, pixels.
    pub fn bounds(&self) -> [f64; 4] {
        match *self {
            Shape2::Rect {
                cu,
                cv,
                hw,
                hh,
                cos,
                sin,
            } => {
                let eu = hw * cos.abs() + hh * sin.abs();
                let ev = hw * sin.abs() + hh * cos.abs();
                [cu - eu, cu + eu, cv - ev, cv + ev]
            }
            Shape2::Disc { cu, cv, r } => [cu - r, cu + r, cv - r, cv + r],
        }
    }
}

/// Pixels whose area can meet the continuous box `[umin, umax] × [vmin, vmax]`, plus one
/// pixel of margin, clipped to `w × h`.
pub(crate) fn clip_continuous_rect(
    umin: f64,
    umax: f64,
    vmin: f64,
    vmax: f64,
    w: usize,
    h: usize,
) -> Option<PxRect> {
    if !(umin <= umax && vmin <= vmax) {
        return None;
    }
    let lo =
        |x: f64, n: usize| -> usize { ((x - 0.5).floor() - 1.0).clamp(0.0, n as f64) as usize };
    let hi =
        |x: f64, n: usize| -> usize { ((x + 0.5).floor() + 2.0).clamp(0.0, n as f64) as usize };
    let r = PxRect {
        u0: lo(umin, w),
        u1: hi(umax, w),
        v0: lo(vmin, h),
        v1: hi(vmax, h),
    };
    (!r.is_empty()).then_some(r)
}

/// Number of entries of the standard-normal noise table (a power of two).
pub(crate) const NOISE_TABLE_LEN: usize = 1 << 16;

/// A cheap generator (wyrand) for indexing the noise tables; seeded per frame from the
/// caller's [`kestrel_types::rng::Rng`], so frames stay reproducible.
#[derive(Debug, Clone)]
pub(crate) struct FastRng {
    state: u64,
    buf: u64,
    left: u32,
}

impl FastRng {
    pub fn new(seed: u64) -> FastRng {
        FastRng {
            state: seed,
            buf: 0,
            left: 0,
        }
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0xa076_1d64_78bd_642f);
        let t = (self.state as u128).wrapping_mul((self.state ^ 0xe703_7ed1_a0b4_28db) as u128);
        ((t >> 64) ^ t) as u64
    }

    /// 16 random bits (four per 64-bit draw).
    #[inline]
    pub fn next_u16(&mut self) -> usize {
        if self.left == 0 {
            self.buf = self.next_u64();
            self.left = 4;
        }
        let x = (self.buf & 0xffff) as usize;
        self.buf >>= 16;
        self.left -= 1;
        x
    }
}

/// A normalized Gaussian kernel of radius `ceil(3σ)`.
pub(crate) fn gaussian_kernel(sigma_px: f64) -> Vec<f32> {
    if sigma_px <= 0.0 {
        return vec![1.0];
    }
    let rad = (3.0 * sigma_px).ceil() as i64;
    let mut k: Vec<f64> = (-rad..=rad)
        .map(|i| (-(i as f64).powi(2) / (2.0 * sigma_px * sigma_px)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= s);
    k.into_iter().map(|x| x as f32).collect()
}

/// Blurs the RGB f32 image `src` (`w × h`, interleaved) with the separable `kernel`
/// inside `rect`, writing into the same pixels of `dst`; pixels beyond the image border
/// are replicated. `tmp` is scratch.
pub(crate) fn blur_rect(
    src: &[f32],
    dst: &mut [f32],
    tmp: &mut Vec<f32>,
    w: usize,
    h: usize,
    rect: &PxRect,
    kernel: &[f32],
) {
    let rad = kernel.len() / 2;
    let rv0 = rect.v0.saturating_sub(rad);
    let rv1 = (rect.v1 + rad).min(h);
    let rw = rect.u1 - rect.u0;
    tmp.clear();
    tmp.resize((rv1 - rv0) * rw * 3, 0.0);
    for v in rv0..rv1 {
        let row = &src[v * w * 3..(v + 1) * w * 3];
        let trow = &mut tmp[(v - rv0) * rw * 3..(v - rv0 + 1) * rw * 3];
        for (i, u) in (rect.u0..rect.u1).enumerate() {
            let mut acc = [0.0f32; 3];
            for (k, &wk) in kernel.iter().enumerate() {
                let uu = (u + k).saturating_sub(rad).min(w - 1);
                for c in 0..3 {
                    acc[c] += wk * row[uu * 3 + c];
                }
            }
            trow[i * 3..i * 3 + 3].copy_from_slice(&acc);
        }
    }
    for v in rect.v0..rect.v1 {
        for (i, u) in (rect.u0..rect.u1).enumerate() {
            let mut acc = [0.0f32; 3];
            for (k, &wk) in kernel.iter().enumerate() {
                let vv = (v + k).saturating_sub(rad).min(h - 1) - rv0;
                for c in 0..3 {
                    acc[c] += wk * tmp[(vv * rw + i) * 3 + c];
                }
            }
            let p = (v * w + u) * 3;
            dst[p..p + 3].copy_from_slice(&acc);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_rects_do_not_overlap_and_cover_inputs() {
        let a = PxRect {
            u0: 0,
            v0: 0,
            u1: 10,
            v1: 10,
        };
        let b = PxRect {
            u0: 5,
            v0: 5,
            u1: 20,
            v1: 12,
        };
        let c = PxRect {
            u0: 30,
            v0: 30,
            u1: 31,
            v1: 31,
        };
        let mut v = vec![a, b, c];
        merge_rects(&mut v);
        assert_eq!(v.len(), 2);
        for r in [a, b, c] {
            assert!(
                v.iter()
                    .any(|m| m.contains(r.u0, r.v0) && m.contains(r.u1 - 1, r.v1 - 1))
            );
        }
    }

    #[test]
    fn blur_preserves_constant_and_mass() {
        // A constant image stays constant (normalized kernel); a single bright pixel far
        // from the border keeps its total (the kernel sums to 1 in each direction).
        let (w, h) = (32, 24);
        let mut src = vec![10.0f32; w * h * 3];
        src[(12 * w + 16) * 3] = 110.0;
        let mut dst = vec![0.0f32; w * h * 3];
        let mut tmp = Vec::new();
        let k = gaussian_kernel(1.5);
        let full = PxRect {
            u0: 0,
            v0: 0,
            u1: w,
            v1: h,
        };
        blur_rect(&src, &mut dst, &mut tmp, w, h, &full, &k);
        let total: f64 = dst.iter().step_by(3).map(|&x| x as f64 - 10.0).sum();
        assert!((total - 100.0).abs() < 1e-3, "{total}");
        assert!((dst[1] - 10.0).abs() < 1e-5);
    }
}
