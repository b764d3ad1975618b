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

/// Forward AAN 1-D DCT of `s` along its first index (`T = false`: lane `i` is column
/// `s[·][i]`) or along its second (`T = true`: lane `i` is row `s[i][·]`, a transpose
/// folded into the loads), for all 8 lanes; the result's first index is the frequency.
/// Written as a fresh block read by lanes, the transposing variant compiles to register
/// shuffles (an in-place transpose compiles to scalar stores that the next vector loads
/// stall on).
#[inline(always)]
fn fdct_pass<const T: bool>(s: &Block) -> Block {
    let mut b: Block = [[0.0; 8]; 8];
    for i in 0..8 {
        let x = |k: usize| if T { s[i][k] } else { s[k][i] };
        let tmp0 = x(0) + x(7);
        let tmp7 = x(0) - x(7);
        let tmp1 = x(1) + x(6);
        let tmp6 = x(1) - x(6);
        let tmp2 = x(2) + x(5);
        let tmp5 = x(2) - x(5);
        let tmp3 = x(3) + x(4);
        let tmp4 = x(3) - x(4);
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
    b
}

/// Inverse AAN 1-D DCT of `s`, lanes as in [`fdct_pass`]; the result's first index is
/// the sample position.
#[inline(always)]
fn idct_pass<const T: bool>(s: &Block) -> Block {
    let mut b: Block = [[0.0; 8]; 8];
    for i in 0..8 {
        let x = |k: usize| if T { s[i][k] } else { s[k][i] };
        // Even part.
        let tmp10 = x(0) + x(4);
        let tmp11 = x(0) - x(4);
        let tmp13 = x(2) + x(6);
        let tmp12 = (x(2) - x(6)) * std::f32::consts::SQRT_2 - tmp13;
        let tmp0 = tmp10 + tmp13;
        let tmp3 = tmp10 - tmp13;
        let tmp1 = tmp11 + tmp12;
        let tmp2 = tmp11 - tmp12;
        // Odd part.
        let z13 = x(5) + x(3);
        let z10 = x(5) - x(3);
        let z11 = x(1) + x(7);
        let z12 = x(1) - x(7);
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
    b
}

/// Rounds to the nearest integer (ties to even) for |x| < 2²², in f32 without a
/// conversion: adding 1.5·2²³ leaves no fraction bits. (libjpeg's float path rounds ties
/// up; exact ties do not occur in practice with float DCT outputs.)
#[inline(always)]
fn rne(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    (x + MAGIC) - MAGIC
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
    pub(crate) fn roundtrip(&self, block: &mut Block) {
        // [y][x] → [v][x] → [u][v] (the quantiser's layout) → [x][v] → [y][x].
        let mut b = fdct_pass::<true>(&fdct_pass::<false>(block));
        for r in 0..8 {
            for c in 0..8 {
                b[r][c] = rne(b[r][c] * self.fwd[r][c]) * self.inv[r][c];
            }
        }
        *block = idct_pass::<true>(&idct_pass::<false>(&b));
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
    let b = fdct_pass::<true>(&fdct_pass::<false>(&b));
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
///
/// The encoder half runs per 16 × 16 MCU (colour conversion, down-sampling and the six
/// block round trips on data that stays in L1), writing the decoded 8-bit samples into
/// planes; the decoder half then up-samples and converts back to RGB whole rows at a
/// time. All integer steps are exact (the f32 sums of colour conversion are integers
/// below 2²⁴), so the result is libjpeg's integer arithmetic to the bit.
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
    /// Decoded samples (decoder output, 8 bits), `pw × ph` and `pw/2 × ph/2`.
    y: Vec<u8>,
    cb: Vec<u8>,
    cr: Vec<u8>,
    /// Vertically filtered chroma of one output row (`3·near + far`), one per plane.
    colsum_cb: Vec<i16>,
    colsum_cr: Vec<i16>,
    /// Up-sampled chroma of one output row, full width.
    up_cb: Vec<u8>,
    up_cr: Vec<u8>,
    tables: YccTables,
}

/// Fixed-point colour conversion weights of libjpeg's `rgb_ycc_convert` (16 fraction
/// bits), and the offsets `½` (luma) and `128 + ½ − 2⁻¹⁶` (chroma) added before the
/// shift.
const Y_R: f32 = 19595.0;
const Y_G: f32 = 38470.0;
const Y_B: f32 = 7471.0;
const CB_R: f32 = -11059.0;
const CB_G: f32 = -21709.0;
const CR_G: f32 = -27439.0;
const CR_B: f32 = -5329.0;
const C_HALF: f32 = 32768.0;
const Y_OFFSET: f32 = 32768.0;
const C_OFFSET: f32 = ((128 << 16) + 32767) as f32;

/// `⌊x⌋` for `0 ≤ x < 2²²` in f32 arithmetic only (a float → int conversion does not
/// vectorise on baseline x86-64): round to nearest by adding `2²³`, then step down
/// where that rounded up. Exact: every step is.
#[inline(always)]
pub(crate) fn floor_small(x: f32) -> f32 {
    const TWO23: f32 = 8_388_608.0;
    let r = (x + TWO23) - TWO23;
    r - if r > x { 1.0 } else { 0.0 }
}

/// `S >> 16` for the colour-conversion sums `S` (integers in `[0, 2²⁴)`, exact in f32;
/// the quotient by 2¹⁶ is exact too).
#[inline(always)]
fn shr16(s: f32) -> f32 {
    floor_small(s * (1.0 / 65536.0))
}

/// `clamp(x, 0, 255)` rounded to the nearest integer (ties to even), as a byte: adding
/// `1.5·2²³` leaves the integer in the low mantissa bits (no float → int conversion).
#[inline(always)]
fn to_u8(x: f32) -> u8 {
    const MAGIC: f32 = 12_582_912.0;
    (x.clamp(0.0, 255.0) + MAGIC).to_bits() as u8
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
            y: vec![0; pw * ph],
            cb: vec![0; pw * ph / 4],
            cr: vec![0; pw * ph / 4],
            colsum_cb: vec![0; pw / 2],
            colsum_cr: vec![0; pw / 2],
            up_cb: vec![0; pw],
            up_cr: vec![0; pw],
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
        // The region's last real pixel column/row (replicated beyond).
        let ulast = u1.min(self.width) - 1;
        let vlast = v1.min(self.height) - 1;
        for bv in (v0..v1).step_by(16) {
            for bu in (u0..u1).step_by(16) {
                self.code_mcu(rgb, stride, bu, bv, ulast, vlast);
            }
        }
        self.decode_rows(rgb, stride, u0, v0, u1, v1);
    }

    /// Encoder and decoder for the MCU at `(bu, bv)`: colour conversion (libjpeg
    /// `rgb_ycc_convert`, 16-bit fixed point), 4:2:0 down-sampling (libjpeg
    /// `h2v2_downsample`: `(sum + bias) >> 2`, bias 1 and 2 alternating), and the six
    /// blocks' DCT round trips, into the decoded planes.
    #[inline(never)]
    fn code_mcu(
        &mut self,
        rgb: &[u8],
        stride: usize,
        bu: usize,
        bv: usize,
        ulast: usize,
        vlast: usize,
    ) {
        let (pw, cw) = (self.pw, self.pw / 2);
        // Luma blocks: top left, top right, bottom left, bottom right.
        let mut yb: [Block; 4] = [[[0.0; 8]; 8]; 4];
        let mut cbb: Block = [[0.0; 8]; 8];
        let mut crb: Block = [[0.0; 8]; 8];
        let interior = bu + 16 <= ulast + 1;
        for cr_row in 0..8 {
            let mut cb_sum = [0.0f32; 16];
            let mut cr_sum = [0.0f32; 16];
            for dv in 0..2 {
                let rr = cr_row * 2 + dv;
                let row_start = (bv + rr).min(vlast) * stride * 3;
                let mut px = [0u8; 48];
                if interior {
                    px.copy_from_slice(&rgb[row_start + bu * 3..row_start + bu * 3 + 48]);
                } else {
                    for (c, p) in px.chunks_exact_mut(3).enumerate() {
                        let s = row_start + (bu + c).min(ulast) * 3;
                        p.copy_from_slice(&rgb[s..s + 3]);
                    }
                }
                let mut r = [0.0f32; 16];
                let mut g = [0.0f32; 16];
                let mut b = [0.0f32; 16];
                for c in 0..16 {
                    r[c] = px[3 * c] as f32;
                    g[c] = px[3 * c + 1] as f32;
                    b[c] = px[3 * c + 2] as f32;
                }
                let mut ys = [0.0f32; 16];
                for c in 0..16 {
                    let (r, g, b) = (r[c], g[c], b[c]);
                    ys[c] = shr16(Y_R * r + Y_G * g + Y_B * b + Y_OFFSET) - 128.0;
                    cb_sum[c] += shr16(CB_R * r + CB_G * g + C_HALF * b + C_OFFSET);
                    cr_sum[c] += shr16(C_HALF * r + CR_G * g + CR_B * b + C_OFFSET);
                }
                let (top, row) = (rr / 8 * 2, rr % 8);
                yb[top][row].copy_from_slice(&ys[..8]);
                yb[top + 1][row].copy_from_slice(&ys[8..]);
            }
            for k in 0..8 {
                let bias = if k % 2 == 0 { 1.0 } else { 2.0 };
                let down = |s: &[f32; 16]| floor_small((s[2 * k] + s[2 * k + 1] + bias) * 0.25);
                cbb[cr_row][k] = down(&cb_sum) - 128.0;
                crb[cr_row][k] = down(&cr_sum) - 128.0;
            }
        }
        for (k, blk) in yb.iter_mut().enumerate() {
            self.luma.roundtrip(blk);
            let (ou, ov) = (bu + (k & 1) * 8, bv + (k >> 1) * 8);
            store_block(blk, &mut self.y, pw, ou, ov);
        }
        self.chroma.roundtrip(&mut cbb);
        store_block(&cbb, &mut self.cb, cw, bu / 2, bv / 2);
        self.chroma.roundtrip(&mut crb);
        store_block(&crb, &mut self.cr, cw, bu / 2, bv / 2);
    }

    /// The decoder's output side over the region: "fancy" h2v2 up-sampling (libjpeg
    /// `h2v2_fancy_upsample`: 3/4 nearer, 1/4 farther sample in each direction, the
    /// region's edge rows/columns replicated) and Y'CbCr → RGB (libjpeg
    /// `ycc_rgb_convert`'s tables), row by row.
    // Kept out of line (as `code_mcu`): inlined into the caller they measured slower.
    #[inline(never)]
    fn decode_rows(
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
        let (cu0, cu1) = (u0 / 2, u1 / 2);
        let (cv0, cv1) = (v0 / 2, v1 / 2);
        let uend = u1.min(w);
        let n = cu1 - cu0;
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
                for (plane, sums, up) in [
                    (&self.cb, &mut self.colsum_cb, &mut self.up_cb),
                    (&self.cr, &mut self.colsum_cr, &mut self.up_cr),
                ] {
                    let this = &plane[cv * cw + cu0..cv * cw + cu1];
                    let next = &plane[nv * cw + cu0..nv * cw + cu1];
                    let sums = &mut sums[..n];
                    for ((s, &t), &x) in sums.iter_mut().zip(this).zip(next) {
                        *s = 3 * t as i16 + x as i16;
                    }
                    upsample_row(sums, &mut up[..2 * n]);
                }
                let yrow = &self.y[v * pw + u0..v * pw + uend];
                let dst = &mut rgb[(v * stride + u0) * 3..(v * stride + uend) * 3];
                let t = &self.tables;
                for (((px, &yy), &cb), &cr) in dst
                    .chunks_exact_mut(3)
                    .zip(yrow)
                    .zip(&self.up_cb[..])
                    .zip(&self.up_cr[..])
                {
                    let yy = yy as i32;
                    let (cb, cr) = (cb as usize, cr as usize);
                    px[0] = (yy + t.cr_r[cr]).clamp(0, 255) as u8;
                    px[1] = (yy + ((t.cb_g[cb] + t.cr_g[cr]) >> 16)).clamp(0, 255) as u8;
                    px[2] = (yy + t.cb_b[cb]).clamp(0, 255) as u8;
                }
            }
        }
    }
}

/// Decoder output samples of a block (level shift undone, rounded, range-limited to
/// 8 bits) into `plane` at `(ou, ov)`.
#[inline(always)]
fn store_block(b: &Block, plane: &mut [u8], pstride: usize, ou: usize, ov: usize) {
    for (r, row) in b.iter().enumerate() {
        let o = (ov + r) * pstride + ou;
        for (d, &x) in plane[o..o + 8].iter_mut().zip(row) {
            *d = to_u8(x + 128.0);
        }
    }
}

/// The horizontal half of libjpeg's fancy up-sampling of one row: `sums` are the
/// vertically filtered samples (`3·near + far`, ≤ 1020); output `2i` is
/// `(3·s[i] + s[i−1] + 8) >> 4`, `2i + 1` is `(3·s[i] + s[i+1] + 7) >> 4`, the end
/// samples replicated (there libjpeg's `(4·s + 8) >> 4` is the same value).
fn upsample_row(sums: &[i16], out: &mut [u8]) {
    let n = sums.len();
    if n == 0 {
        return;
    }
    let last = sums[n - 1];
    for (i, (pair, &t)) in out.chunks_exact_mut(2).zip(sums).enumerate() {
        let l = if i > 0 { sums[i - 1] } else { t };
        let r = if i + 1 < n { sums[i + 1] } else { last };
        pair[0] = ((3 * t + l + 8) >> 4) as u8;
        pair[1] = ((3 * t + r + 7) >> 4) as u8;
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
