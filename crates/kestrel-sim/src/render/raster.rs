//! Image-space helpers of the renderer: 2-D shapes (distractors and occluders) and the
//! fast noise source (pixel rectangles and the blur are `kestrel-vision`'s).

use kestrel_vision::PxRect;

/// Half the diagonal of a pixel: the farthest a point inside a pixel is from its centre.
pub(crate) const PIXEL_HALF_DIAGONAL: f64 = std::f64::consts::FRAC_1_SQRT_2;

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
