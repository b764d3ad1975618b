//! The lossy part of baseline JPEG, as a webcam's MJPEG mode applies it and a decoder
//! (libjpeg / libjpeg-turbo, as OpenCV uses) gives it back: RGB8 → Y'CbCr (BT.601 full
//! range), 4:2:0 chroma (2 × 2 box average), 8 × 8 forward DCT, quantisation with the
//! standard tables (ITU-T T.81 Annex K) scaled by quality as libjpeg's `jpeg_quality_scaling`
//! does, dequantisation, inverse DCT, rounding to 8 bits, "fancy" (triangular) chroma
//! upsampling and Y'CbCr → RGB8. Entropy coding is lossless and left out.
//!
//! The DCTs are libjpeg's floating-point AAN factorisations (`jfdctflt.c`, `jidctflt.c`:
//! 5 multiplications and 29 additions per 8 points) with their scale factors folded into
//! the quantisation tables, run on 8 columns at once so that the compiler vectorises them.

// The 8 × 8 kernels index rows and lanes explicitly: that is what makes them vectorise.
#![allow(clippy::needless_range_loop)]

use super::RenderError;

/// The luminance quantisation table of ITU-T T.81 Annex K (table K.1), natural
/// (row-major) order: quality 50.
pub const STD_LUMA_QUANT: [u16; 64] = [
    16, 11, 10, 16, 24, 40, 51, 61, //
    12, 12, 14, 19, 26, 58, 60, 55, //
    14, 13, 16, 24, 40, 57, 69, 56, //
    14, 17, 22, 29, 51, 87, 80, 62, //
    18, 22, 37, 56, 68, 109, 103, 77, //
    24, 35, 55, 64, 81, 104, 113, 92, //
    49, 64, 78, 87, 103, 121, 120, 101, //
    72, 92, 95, 98, 112, 100, 103, 99,
];

/// The chrominance quantisation table of ITU-T T.81 Annex K (table K.2), natural order.
pub const STD_CHROMA_QUANT: [u16; 64] = [
    17, 18, 24, 47, 99, 99, 99, 99, //
    18, 21, 26, 66, 99, 99, 99, 99, //
    24, 26, 56, 99, 99, 99, 99, 99, //
    47, 66, 99, 99, 99, 99, 99, 99, //
    99, 99, 99, 99, 99, 99, 99, 99, //
    99, 99, 99, 99, 99, 99, 99, 99, //
    99, 99, 99, 99, 99, 99, 99, 99, //
    99, 99, 99, 99, 99, 99, 99, 99,
];

/// A standard table scaled for `quality` (1..=100) exactly as libjpeg does
/// (`jpeg_quality_scaling` + `jpeg_add_quant_table` with `force_baseline`):
/// `s = 5000 / q` below 50, else `200 − 2q`; entry `clamp((t·s + 50) / 100, 1, 255)`
/// in integer arithmetic. Quality 50 gives the table itself, 100 all ones.
pub fn scaled_quant_table(base: &[u16; 64], quality: u8) -> Result<[u16; 64], RenderError> {
    if !(1..=100).contains(&quality) {
        return Err(RenderError::InvalidConfig {
            field: "webcam.jpeg_quality".to_string(),
            what: format!("a JPEG quality in 1..=100, got {quality}"),
        });
    }
    let q = quality as u32;
    let scale = if q < 50 { 5000 / q } else { 200 - 2 * q };
    let mut out = [0u16; 64];
    for (o, &t) in out.iter_mut().zip(base.iter()) {
        *o = ((t as u32 * scale + 50) / 100).clamp(1, 255) as u16;
    }
    Ok(out)
}

/// AAN scale factors: `1` for k = 0, `cos(kπ/16)·√2` otherwise.
fn aan_scale() -> [f32; 8] {
    let mut s = [1.0f32; 8];
    for (k, x) in s.iter_mut().enumerate().skip(1) {
        *x = ((k as f64 * std::f64::consts::PI / 16.0).cos() * std::f64::consts::SQRT_2) as f32;
    }
    s
}

/// An 8 × 8 block as 8 rows of 8 lanes.
type Block = [[f32; 8]; 8];

/// Forward AAN 1-D DCT down the rows of `b` (along the first index), for all 8 lanes.
#[inline(always)]
fn fdct_pass(b: &mut Block) {
    for i in 0..8 {
        let tmp0 = b[0][i] + b[7][i];
        let tmp7 = b[0][i] - b[7][i];
        let tmp1 = b[1][i] + b[6][i];
        let tmp6 = b[1][i] - b[6][i];
        let tmp2 = b[2][i] + b[5][i];
        let tmp5 = b[2][i] - b[5][i];
        let tmp3 = b[3][i] + b[4][i];
        let tmp4 = b[3][i] - b[4][i];
        // Even part.
        let tmp10 = tmp0 + tmp3;
        let tmp13 = tmp0 - tmp3;
        let tmp11 = tmp1 + tmp2;
        let tmp12 = tmp1 - tmp2;
        b[0][i] = tmp10 + tmp11;
        b[4][i] = tmp10 - tmp11;
        let z1 = (tmp12 + tmp13) * 0.707_106_77;
        b[2][i] = tmp13 + z1;
        b[6][i] = tmp13 - z1;
        // Odd part.
        let tmp10 = tmp4 + tmp5;
        let tmp11 = tmp5 + tmp6;
        let tmp12 = tmp6 + tmp7;
        let z5 = (tmp10 - tmp12) * 0.382_683_43;
        let z2 = 0.541_196_1 * tmp10 + z5;
        let z4 = 1.306_563 * tmp12 + z5;
        let z3 = tmp11 * 0.707_106_77;
        let z11 = tmp7 + z3;
        let z13 = tmp7 - z3;
        b[5][i] = z13 + z2;
        b[3][i] = z13 - z2;
        b[1][i] = z11 + z4;
        b[7][i] = z11 - z4;
    }
}

/// Inverse AAN 1-D DCT down the rows of `b`, for all 8 lanes.
#[inline(always)]
fn idct_pass(b: &mut Block) {
    for i in 0..8 {
        // Even part.
        let tmp10 = b[0][i] + b[4][i];
        let tmp11 = b[0][i] - b[4][i];
        let tmp13 = b[2][i] + b[6][i];
        let tmp12 = (b[2][i] - b[6][i]) * std::f32::consts::SQRT_2 - tmp13;
        let tmp0 = tmp10 + tmp13;
        let tmp3 = tmp10 - tmp13;
        let tmp1 = tmp11 + tmp12;
        let tmp2 = tmp11 - tmp12;
        // Odd part.
        let z13 = b[5][i] + b[3][i];
        let z10 = b[5][i] - b[3][i];
        let z11 = b[1][i] + b[7][i];
        let z12 = b[1][i] - b[7][i];
        let tmp7 = z11 + z13;
        let tmp11 = (z11 - z13) * std::f32::consts::SQRT_2;
        let z5 = (z10 + z12) * 1.847_759;
        let tmp10 = 1.082_392_2 * z12 - z5;
        let tmp12 = -2.613_126 * z10 + z5;
        let tmp6 = tmp12 - tmp7;
        let tmp5 = tmp11 - tmp6;
        let tmp4 = tmp10 + tmp5;
        b[0][i] = tmp0 + tmp7;
        b[7][i] = tmp0 - tmp7;
        b[1][i] = tmp1 + tmp6;
        b[6][i] = tmp1 - tmp6;
        b[2][i] = tmp2 + tmp5;
        b[5][i] = tmp2 - tmp5;
        b[4][i] = tmp3 + tmp4;
        b[3][i] = tmp3 - tmp4;
    }
}

#[inline(always)]
fn transpose(b: &mut Block) {
    for r in 0..8 {
        for c in (r + 1)..8 {
            let t = b[r][c];
            b[r][c] = b[c][r];
            b[c][r] = t;
        }
    }
}

/// Rounds to the nearest integer (ties to even) for |x| < 2²², in f32 without a
/// conversion: adding 1.5·2²³ leaves no fraction bits. (libjpeg's float path rounds ties
/// up; exact ties do not occur in practice with float DCT outputs.)
#[inline(always)]
fn rne(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    (x + MAGIC) - MAGIC
}

/// `floor` for the non-negative sums of 8-bit samples here (truncation; `f32::floor` is
/// a library call without SSE4.1).
#[inline(always)]
fn trunc(x: f32) -> f32 {
    x as i32 as f32
}

/// One component's quantiser: the forward divisors and inverse multipliers with the AAN
/// scale factors folded in, both in the transposed layout the passes leave behind.
#[derive(Debug, Clone)]
pub(crate) struct Quantiser {
    /// `1 / (q[u][v] · s[u] · s[v] · 8)`, indexed `[v][u]` (transposed).
    fwd: Block,
    /// `q[u][v] · s[u] · s[v] / 8`, indexed `[v][u]`.
    inv: Block,
}

impl Quantiser {
    pub(crate) fn new(table: &[u16; 64]) -> Quantiser {
        let s = aan_scale();
        let mut fwd = [[0.0f32; 8]; 8];
        let mut inv = [[0.0f32; 8]; 8];
        for u in 0..8 {
            for v in 0..8 {
                let q = table[u * 8 + v] as f64;
                let sc = s[u] as f64 * s[v] as f64;
                fwd[v][u] = (1.0 / (q * sc * 8.0)) as f32;
                inv[v][u] = (q * sc / 8.0) as f32;
            }
        }
        Quantiser { fwd, inv }
    }

    /// Level-shifted samples in, level-shifted reconstruction out (not rounded): FDCT,
    /// quantise (round half up), dequantise, IDCT.
    #[inline]
    pub(crate) fn roundtrip(&self, b: &mut Block) {
        fdct_pass(b);
        transpose(b);
        fdct_pass(b);
        for r in 0..8 {
            for c in 0..8 {
                b[r][c] = rne(b[r][c] * self.fwd[r][c]) * self.inv[r][c];
            }
        }
        idct_pass(b);
        transpose(b);
        idct_pass(b);
    }
}

/// Reference 2-D DCT of an 8 × 8 block by the defining double sum (ITU-T T.81 A.3.3),
/// `F(u,v) = ¼ C(u) C(v) Σₓ Σᵧ f(x,y) cos((2x+1)uπ/16) cos((2y+1)vπ/16)`, `C(0) = 1/√2`;
/// `f[y][x]`, result `[v][u]` (v the vertical frequency). O(n⁴): for tests.
pub fn reference_fdct(f: &[[f64; 8]; 8]) -> [[f64; 8]; 8] {
    let c = |k: usize| {
        if k == 0 {
            std::f64::consts::FRAC_1_SQRT_2
        } else {
            1.0
        }
    };
    let pi = std::f64::consts::PI;
    let mut out = [[0.0; 8]; 8];
    for (v, row) in out.iter_mut().enumerate() {
        for (u, o) in row.iter_mut().enumerate() {
            let mut s = 0.0;
            for (y, fr) in f.iter().enumerate() {
                for (x, &fx) in fr.iter().enumerate() {
                    s += fx
                        * ((2 * x + 1) as f64 * u as f64 * pi / 16.0).cos()
                        * ((2 * y + 1) as f64 * v as f64 * pi / 16.0).cos();
                }
            }
            *o = 0.25 * c(u) * c(v) * s;
        }
    }
    out
}

/// The fast forward DCT of one block (the path [`JpegCodec`] uses), returned in the same
/// convention as [`reference_fdct`]: for tests.
pub fn fast_fdct(f: &[[f64; 8]; 8]) -> [[f64; 8]; 8] {
    let s = aan_scale();
    let mut b: Block = [[0.0; 8]; 8];
    for y in 0..8 {
        for x in 0..8 {
            b[y][x] = f[y][x] as f32;
        }
    }
    fdct_pass(&mut b);
    transpose(&mut b);
    fdct_pass(&mut b);
    // b[u][v] now: u horizontal frequency (first index after the transpose).
    let mut out = [[0.0; 8]; 8];
    for (v, row) in out.iter_mut().enumerate() {
        for (u, o) in row.iter_mut().enumerate() {
            *o = b[u][v] as f64 / (8.0 * s[u] as f64 * s[v] as f64);
        }
    }
    out
}

/// The JPEG stage for one image size: owns its planes (allocated once) and applies the
/// lossy part of JPEG to an RGB8 image, in place.
#[derive(Debug, Clone)]
pub struct JpegCodec {
    width: usize,
    height: usize,
    quality: u8,
    /// Padded to whole 16 × 16 MCUs.
    pw: usize,
    ph: usize,
    luma: Quantiser,
    chroma: Quantiser,
    y: Vec<f32>,
    cb: Vec<f32>,
    cr: Vec<f32>,
    /// Decoded chroma rows, full width (scratch for upsampling two rows).
    up_cb: Vec<f32>,
    up_cr: Vec<f32>,
    colsum: Vec<i32>,
    tables: YccTables,
}

impl JpegCodec {
    /// A codec for `width × height` images at `quality` (1..=100, libjpeg's scale).
    pub fn new(width: usize, height: usize, quality: u8) -> Result<JpegCodec, RenderError> {
        if width == 0 || height == 0 {
            return Err(RenderError::InvalidConfig {
                field: "jpeg size".to_string(),
                what: format!("an image of at least 1 × 1 pixels, got {width} × {height}"),
            });
        }
        let luma = Quantiser::new(&scaled_quant_table(&STD_LUMA_QUANT, quality)?);
        let chroma = Quantiser::new(&scaled_quant_table(&STD_CHROMA_QUANT, quality)?);
        let pw = width.div_ceil(16) * 16;
        let ph = height.div_ceil(16) * 16;
        Ok(JpegCodec {
            width,
            height,
            quality,
            pw,
            ph,
            luma,
            chroma,
            y: vec![0.0; pw * ph],
            cb: vec![0.0; pw * ph / 4],
            cr: vec![0.0; pw * ph / 4],
            up_cb: vec![0.0; pw * 2],
            up_cr: vec![0.0; pw * 2],
            colsum: vec![0; pw / 2],
            tables: YccTables::new(),
        })
    }

    /// The quality this codec quantises at.
    pub fn quality(&self) -> u8 {
        self.quality
    }

    /// Encodes and decodes the whole image (`rgb`: `width × height × 3` bytes, row-major),
    /// writing the decoded pixels back into it.
    pub fn roundtrip_rgb8(&mut self, rgb: &mut [u8]) -> Result<(), RenderError> {
        if rgb.len() != self.width * self.height * 3 {
            return Err(RenderError::InvalidConfig {
                field: "jpeg input".to_string(),
                what: format!(
                    "{} bytes for {} × {} RGB8, got {}",
                    self.width * self.height * 3,
                    self.width,
                    self.height,
                    rgb.len()
                ),
            });
        }
        let w = self.width;
        self.roundtrip_region(rgb, w, 0, 0, self.pw, self.ph);
        Ok(())
    }

    /// The region `[u0, u1) × [v0, v1)` (multiples of 16, within the padded size) of the
    /// `stride`-wide RGB8 image `rgb`, whose size is this codec's: encodes and decodes it
    /// as if it were a whole image (edge pixels replicated at the region's border, as an
    /// encoder pads an image), writing the decoded pixels that lie in the image back.
    pub(crate) fn roundtrip_region(
        &mut self,
        rgb: &mut [u8],
        stride: usize,
        u0: usize,
        v0: usize,
        u1: usize,
        v1: usize,
    ) {
        let (w, h, pw) = (self.width, self.height, self.pw);
        let cw = pw / 2;
        // The region's last real pixel column/row (replicated beyond).
        let ulast = u1.min(w) - 1;
        let vlast = v1.min(h) - 1;
        // 1. Colour conversion (libjpeg `rgb_ycc_convert`, 16-bit fixed point) and
        //    4:2:0 down-sampling (libjpeg `h2v2_downsample`: (sum + bias) >> 2, bias 1
        //    and 2 alternating).
        let (cb_row, cr_row) = (&mut self.up_cb, &mut self.up_cr);
        for v in (v0..v1).step_by(2) {
            for dv in 0..2 {
                let sv = (v + dv).min(vlast);
                let src = &rgb[sv * stride * 3..(sv * stride + ulast + 1) * 3];
                let yrow = &mut self.y[(v + dv) * pw..(v + dv + 1) * pw];
                for u in u0..u1 {
                    let p = u.min(ulast) * 3;
                    let (r, g, b) = (src[p] as i32, src[p + 1] as i32, src[p + 2] as i32);
                    yrow[u] = ((19595 * r + 38470 * g + 7471 * b + 32768) >> 16) as f32;
                    cb_row[dv * pw + u] =
                        ((-11059 * r - 21709 * g + 32768 * b + (128 << 16) + 32767) >> 16) as f32;
                    cr_row[dv * pw + u] =
                        ((32768 * r - 27439 * g - 5329 * b + (128 << 16) + 32767) >> 16) as f32;
                }
            }
            let crow = (v / 2) * cw;
            for u in (u0..u1).step_by(2) {
                let bias = if (u / 2) % 2 == 0 { 1.0 } else { 2.0 };
                let sb = cb_row[u] + cb_row[u + 1] + cb_row[pw + u] + cb_row[pw + u + 1];
                let sr = cr_row[u] + cr_row[u + 1] + cr_row[pw + u] + cr_row[pw + u + 1];
                self.cb[crow + u / 2] = trunc((sb + bias) * 0.25);
                self.cr[crow + u / 2] = trunc((sr + bias) * 0.25);
            }
        }
        // 2. Blocks.
        let mut blk: Block = [[0.0; 8]; 8];
        let mut code = |plane: &mut [f32], pstride: usize, bu: usize, bv: usize, q: &Quantiser| {
            for (r, row) in blk.iter_mut().enumerate() {
                let o = (bv + r) * pstride + bu;
                for (c, x) in row.iter_mut().enumerate() {
                    *x = plane[o + c] - 128.0;
                }
            }
            q.roundtrip(&mut blk);
            for (r, row) in blk.iter().enumerate() {
                let o = (bv + r) * pstride + bu;
                for (c, &x) in row.iter().enumerate() {
                    // Decoder output samples: rounded and range-limited to 8 bits.
                    plane[o + c] = rne((x + 128.0).clamp(0.0, 255.0));
                }
            }
        };
        for bv in (v0..v1).step_by(8) {
            for bu in (u0..u1).step_by(8) {
                code(&mut self.y, pw, bu, bv, &self.luma);
            }
        }
        for bv in (v0 / 2..v1 / 2).step_by(8) {
            for bu in (u0 / 2..u1 / 2).step_by(8) {
                code(&mut self.cb, cw, bu, bv, &self.chroma);
                code(&mut self.cr, cw, bu, bv, &self.chroma);
            }
        }
        // 3. Fancy h2v2 up-sampling (libjpeg `h2v2_fancy_upsample`: 3/4 nearer, 1/4
        //    farther sample in each direction, the region's edge rows/columns
        //    replicated) and Y'CbCr → RGB (libjpeg `ycc_rgb_convert`'s tables).
        let (cu0, cu1) = (u0 / 2, u1 / 2);
        let (cv0, cv1) = (v0 / 2, v1 / 2);
        let uend = u1.min(w);
        for cv in cv0..cv1 {
            for half in 0..2 {
                let v = cv * 2 + half;
                if v >= h {
                    break;
                }
                let nv = if half == 0 {
                    cv.saturating_sub(1).max(cv0)
                } else {
                    (cv + 1).min(cv1 - 1)
                };
                for (plane, up) in [(&self.cb, &mut self.up_cb), (&self.cr, &mut self.up_cr)] {
                    let this = &plane[cv * cw + cu0..cv * cw + cu1];
                    let next = &plane[nv * cw + cu0..nv * cw + cu1];
                    let sums = &mut self.colsum[..cu1 - cu0];
                    for ((s, &t), &n) in sums.iter_mut().zip(this).zip(next) {
                        *s = 3 * t as i32 + n as i32;
                    }
                    let out = &mut up[2 * cu0..2 * cu1];
                    let n = sums.len();
                    for i in 0..n {
                        let t = sums[i];
                        let l = if i > 0 { sums[i - 1] } else { t };
                        let r = if i + 1 < n { sums[i + 1] } else { t };
                        // First and last columns: libjpeg's `t·4 + 8 >> 4` = l or r = t.
                        out[2 * i] = ((3 * t + l + 8) >> 4) as f32;
                        out[2 * i + 1] = ((3 * t + r + 7) >> 4) as f32;
                    }
                }
                let row = &self.y[v * pw..(v + 1) * pw];
                let dst = &mut rgb[(v * stride + u0) * 3..(v * stride + uend) * 3];
                for (i, px) in dst.chunks_exact_mut(3).enumerate() {
                    let u = u0 + i;
                    let yy = row[u] as i32;
                    let cb = self.up_cb[u] as usize;
                    let cr = self.up_cr[u] as usize;
                    let t = &self.tables;
                    px[0] = (yy + t.cr_r[cr]).clamp(0, 255) as u8;
                    px[1] = (yy + ((t.cb_g[cb] + t.cr_g[cr]) >> 16)).clamp(0, 255) as u8;
                    px[2] = (yy + t.cb_b[cb]).clamp(0, 255) as u8;
                }
            }
        }
    }
}

/// libjpeg's `build_ycc_rgb_table` (16-bit fixed point, `x = i − 128`).
#[derive(Debug, Clone)]
struct YccTables {
    cr_r: [i32; 256],
    cb_b: [i32; 256],
    cr_g: [i32; 256],
    cb_g: [i32; 256],
}

impl YccTables {
    fn new() -> YccTables {
        let fix = |x: f64| (x * 65536.0 + 0.5) as i32;
        let half = 1 << 15;
        let mut t = YccTables {
            cr_r: [0; 256],
            cb_b: [0; 256],
            cr_g: [0; 256],
            cb_g: [0; 256],
        };
        for i in 0..256 {
            let x = i as i32 - 128;
            t.cr_r[i] = (fix(1.402) * x + half) >> 16;
            t.cb_b[i] = (fix(1.772) * x + half) >> 16;
            t.cr_g[i] = -fix(0.714_136_286) * x;
            t.cb_g[i] = -fix(0.344_136_286) * x + half;
        }
        t
    }
}
