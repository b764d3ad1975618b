//! The separable Gaussian blur: one kernel and one pass for the chessboard detector
//! (`f32` grey), the chessboard renderer (`f64` grey) and the marker renderer (`f32`
//! RGB, over sub-rectangles).
//!
//! Pixels beyond the image border are replicated. Every output value is the sum
//! `Σₜ kₜ · xₜ` taken in tap order from zero, whichever loop computes it (the interior of
//! a row runs one tap at a time over the whole run, which vectorises; the border clamps),
//! so a result does not depend on the rectangle it was computed in.

use std::ops::{AddAssign, Div, Mul};

use crate::PxRect;

/// A sample type the blur works in (`f32` or `f64`).
pub trait Sample: Copy + Mul<Output = Self> + Div<Output = Self> + AddAssign + 'static {
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// The nearest value to `x`.
    fn from_f64(x: f64) -> Self;
    /// The value as `f64` (exact).
    fn to_f64(self) -> f64;
}

impl Sample for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    fn from_f64(x: f64) -> f32 {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Sample for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    fn from_f64(x: f64) -> f64 {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
}

/// The normalized Gaussian kernel of standard deviation `sigma_px`: `2⌈3σ⌉ + 1` taps
/// `exp(−i²/2σ²)` computed in `f64`, rounded to `N`, divided by their sum in `N` and
/// rounded to `T`; `[1]` for `σ ≤ 0` or NaN (no blur). The marker renderer normalizes in
/// `f64` (`N = f64`), the chessboard detector in `f32` (`N = T = f32`: the precision its
/// recorded figures, OpenCV parity and the committed evaluation, were made with).
pub fn gaussian_kernel<T: Sample, N: Sample>(sigma_px: f64) -> Vec<T> {
    if sigma_px.is_nan() || sigma_px <= 0.0 {
        return vec![T::ONE];
    }
    let rad = (3.0 * sigma_px).ceil() as i64;
    let k: Vec<N> = (-rad..=rad)
        .map(|i| N::from_f64((-(i as f64).powi(2) / (2.0 * sigma_px * sigma_px)).exp()))
        .collect();
    let mut sum = N::ZERO;
    for &x in &k {
        sum += x;
    }
    k.into_iter()
        .map(|x| T::from_f64((x / sum).to_f64()))
        .collect()
}

/// A separable blur with a symmetric, odd-length kernel (a [`gaussian_kernel`]) and its
/// scratch buffer (allocated once, reused per call).
#[derive(Debug, Clone)]
pub struct SeparableBlur<T> {
    kernel: Vec<T>,
    tmp: Vec<T>,
}

impl<T: Sample> SeparableBlur<T> {
    /// A blur with `kernel` (odd length, symmetric).
    pub fn new(kernel: Vec<T>) -> Self {
        SeparableBlur {
            kernel,
            tmp: Vec::new(),
        }
    }

    /// The kernel's radius in pixels (`0`: no blur).
    pub fn radius(&self) -> usize {
        self.kernel.len() / 2
    }

    /// The blurred copy of the whole `width × height` image `src` (`channels`
    /// interleaved values per pixel).
    pub fn blur(&mut self, src: &[T], width: usize, height: usize, channels: usize) -> Vec<T> {
        let mut out = vec![T::ZERO; src.len()];
        self.blur_rect(
            src,
            &mut out,
            width,
            height,
            channels,
            &PxRect::full(width, height),
        );
        out
    }

    /// Blurs `src` (`width × height`, `channels` interleaved values per pixel) inside
    /// `rect` (within the image), writing those pixels of `dst` and no others. Pixels
    /// outside `rect` are read as they are in `src` (up to the kernel radius away), so a
    /// rectangle blurs exactly as the same pixels of the whole image.
    pub fn blur_rect(
        &mut self,
        src: &[T],
        dst: &mut [T],
        width: usize,
        height: usize,
        channels: usize,
        rect: &PxRect,
    ) {
        if rect.is_empty() {
            return;
        }
        let (w, h, c) = (width, height, channels);
        let SeparableBlur { kernel, tmp } = self;
        let rad = kernel.len() / 2;
        // Rows the vertical pass reads; one row of `tmp` holds the rectangle's columns.
        let rv0 = rect.v0.saturating_sub(rad);
        let rv1 = (rect.v1 + rad).min(h);
        let rw = (rect.u1 - rect.u0) * c;
        tmp.clear();
        tmp.resize((rv1 - rv0) * rw, T::ZERO);
        // Columns whose taps all lie inside the row: [lo, hi).
        let lo = rect.u0.max(rad).min(rect.u1);
        let hi = rect.u1.min(w.saturating_sub(rad)).max(lo);
        for v in rv0..rv1 {
            let row = &src[v * w * c..(v + 1) * w * c];
            let out = &mut tmp[(v - rv0) * rw..(v - rv0 + 1) * rw];
            if lo < hi {
                let n = (hi - lo) * c;
                let inner = &mut out[(lo - rect.u0) * c..(lo - rect.u0) * c + n];
                for (t, &kt) in kernel.iter().enumerate() {
                    let s0 = (lo + t - rad) * c;
                    for (a, &x) in inner.iter_mut().zip(&row[s0..s0 + n]) {
                        *a += kt * x;
                    }
                }
            }
            for u in (rect.u0..lo).chain(hi..rect.u1) {
                for ch in 0..c {
                    let mut acc = T::ZERO;
                    for (t, &kt) in kernel.iter().enumerate() {
                        let uu = (u + t).saturating_sub(rad).min(w - 1);
                        acc += kt * row[uu * c + ch];
                    }
                    out[(u - rect.u0) * c + ch] = acc;
                }
            }
        }
        for v in rect.v0..rect.v1 {
            let o = &mut dst[(v * w + rect.u0) * c..(v * w + rect.u1) * c];
            o.fill(T::ZERO);
            for (t, &kt) in kernel.iter().enumerate() {
                let vv = (v + t).saturating_sub(rad).min(h - 1) - rv0;
                for (a, &x) in o.iter_mut().zip(&tmp[vv * rw..(vv + 1) * rw]) {
                    *a += kt * x;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blur written out directly from its definition, one output value at a time:
    /// `Σₛ kₛ · (Σₜ kₜ · x[v+s−r][u+t−r])` with the border replicated, each sum taken in
    /// tap order from zero (the row sums first, as a separable pass rounds them).
    fn reference(src: &[f64], w: usize, h: usize, c: usize, k: &[f64]) -> Vec<f64> {
        let r = (k.len() / 2) as isize;
        let at = |x: usize, t: usize, n: usize| {
            (x as isize + t as isize - r).clamp(0, n as isize - 1) as usize
        };
        let mut out = vec![0.0; src.len()];
        for v in 0..h {
            for u in 0..w {
                for ch in 0..c {
                    let mut acc = 0.0;
                    for (s, ks) in k.iter().enumerate() {
                        let mut row = 0.0;
                        for (t, kt) in k.iter().enumerate() {
                            row += kt * src[(at(v, s, h) * w + at(u, t, w)) * c + ch];
                        }
                        acc += ks * row;
                    }
                    out[(v * w + u) * c + ch] = acc;
                }
            }
        }
        out
    }

    fn image(w: usize, h: usize, c: usize) -> Vec<f64> {
        // A deterministic, irregular pattern (no symmetry to hide index mistakes).
        (0..w * h * c)
            .map(|i| ((i * 7919) % 251) as f64 + 0.25 * (i % 3) as f64)
            .collect()
    }

    #[test]
    fn kernel_is_normalized_and_symmetric() {
        for sigma in [0.5, 0.8, 1.0, 1.5, 4.5] {
            let k: Vec<f64> = gaussian_kernel::<f64, f64>(sigma);
            assert_eq!(k.len(), 2 * (3.0 * sigma).ceil() as usize + 1);
            assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            assert!(k.iter().zip(k.iter().rev()).all(|(a, b)| a == b));
        }
        // Normalized in f32: the sum is 1 up to ~len f32 roundings.
        let k = gaussian_kernel::<f32, f32>(1.5);
        assert!((k.iter().map(|&x| x as f64).sum::<f64>() - 1.0).abs() < 1e-6);
        assert_eq!(gaussian_kernel::<f32, f64>(0.0), vec![1.0]);
        assert_eq!(gaussian_kernel::<f64, f64>(f64::NAN), vec![1.0]);
    }

    #[test]
    fn whole_image_matches_the_definition_bit_for_bit() {
        // Also images narrower than the kernel (every column clamps).
        for (w, h, c, sigma) in [(23, 17, 1, 1.5), (9, 31, 3, 1.0), (4, 3, 1, 2.0)] {
            let src = image(w, h, c);
            let k = gaussian_kernel::<f64, f64>(sigma);
            let got = SeparableBlur::new(k.clone()).blur(&src, w, h, c);
            assert_eq!(got, reference(&src, w, h, c, &k), "{w}x{h}x{c} σ {sigma}");
        }
    }

    #[test]
    fn a_rectangle_blurs_as_the_whole_image_and_writes_nothing_else() {
        let (w, h, c) = (30, 20, 3);
        let src = image(w, h, c);
        let mut b = SeparableBlur::new(gaussian_kernel::<f64, f64>(1.2));
        let whole = b.blur(&src, w, h, c);
        for rect in [
            PxRect {
                u0: 0,
                v0: 0,
                u1: 7,
                v1: 5,
            },
            PxRect {
                u0: 11,
                v0: 6,
                u1: 19,
                v1: 13,
            },
            PxRect {
                u0: 26,
                v0: 15,
                u1: 30,
                v1: 20,
            },
        ] {
            let mut dst = vec![-1.0; src.len()];
            b.blur_rect(&src, &mut dst, w, h, c, &rect);
            for v in 0..h {
                for u in 0..w {
                    let p = (v * w + u) * c;
                    let want = if rect.contains(u, v) {
                        &whole[p..p + c]
                    } else {
                        &[-1.0; 3][..]
                    };
                    assert_eq!(&dst[p..p + c], want, "{rect:?} at ({u}, {v})");
                }
            }
        }
    }

    #[test]
    fn blur_keeps_a_constant_and_the_mass_of_a_point() {
        // A constant stays constant (normalized kernel); a bright pixel far from the
        // border keeps its total (the kernel sums to 1 in each direction). f32 sums of
        // ~100 terms of size ≤ 110: error ≲ 100 · 110 · 6e-8 ≈ 1e-3.
        let (w, h) = (32, 24);
        let mut src = vec![10.0f32; w * h];
        src[12 * w + 16] = 110.0;
        let out = SeparableBlur::new(gaussian_kernel::<f32, f64>(1.5)).blur(&src, w, h, 1);
        let total: f64 = out.iter().map(|&x| x as f64 - 10.0).sum();
        assert!((total - 100.0).abs() < 1e-3, "{total}");
        assert!((out[0] - 10.0).abs() < 1e-5);
    }
}
