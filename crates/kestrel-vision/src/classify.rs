//! Per-pixel colour classification against all marker colour boxes at once.
//!
//! Each class gets one bit of a `u16` mask. Three 256-entry lookup tables per channel
//! (`Y`, `U`, `V`) hold, for every 8-bit value, the set of classes whose box admits it;
//! a pixel's mask is `ylut[Y] & ulut[U] & vlut[V]`. YUYV is looked up in its own space
//! (the pixel pair shares U and V). RGB pixels are converted one at a time with
//! [`yuv_from_rgb_fixed`] (exact integer BT.601 full range), never a whole frame.

use kestrel_types::YuvBox;

/// Most colour classes a detector handles (one bit each of a `u16` mask).
pub const MAX_CLASSES: usize = 16;

/// RGB → Y'CbCr, BT.601 full range, in exact integer arithmetic; bit-identical to
/// [`kestrel_types::yuv_from_rgb`] for all 2²⁴ colours.
///
/// The coefficients are exact decimals, so `1000·Y = 299R + 587G + 114B` and
/// `10⁶·U = 128·10⁶ − 168736R − 331264G + 500000B` (likewise V) are exact integers and
/// rounding half up is a compare. The only colours where this can disagree with the
/// reference are exact ties (value ≡ ½): there the reference's `f64` products carry a
/// rounding error of either sign, so it rounds ties up or down depending on the colour
/// (7 068 of the 2²⁴ colours differ from any fixed tie rule). For those the
/// reference's own decision is taken, so the two agree exactly (tested exhaustively).
#[inline]
pub fn yuv_from_rgb_fixed(r: u8, g: u8, b: u8) -> [u8; 3] {
    let (ri, gi, bi) = (r as i32, g as i32, b as i32);
    let ys = 299 * ri + 587 * gi + 114 * bi + 500;
    let us = 128_000_000 - 168_736 * ri - 331_264 * gi + 500_000 * bi + 500_000;
    let vs = 128_000_000 + 500_000 * ri - 418_688 * gi - 81_312 * bi + 500_000;
    let (yq, yr) = (ys / 1000, ys % 1000);
    let (uq, ur) = (us / 1_000_000, us % 1_000_000);
    let (vq, vr) = (vs / 1_000_000, vs % 1_000_000);
    if yr == 0 || ur == 0 || vr == 0 {
        // Exact tie in at least one channel: defer to the reference's rounding there.
        let reference = kestrel_types::yuv_from_rgb(r, g, b);
        let pick = |tie: bool, q: i32, c: usize| {
            if tie {
                reference[c]
            } else {
                q.clamp(0, 255) as u8
            }
        };
        return [
            pick(yr == 0, yq, 0),
            pick(ur == 0, uq, 1),
            pick(vr == 0, vq, 2),
        ];
    }
    [
        yq.clamp(0, 255) as u8,
        uq.clamp(0, 255) as u8,
        vq.clamp(0, 255) as u8,
    ]
}

/// Lookup tables mapping each 8-bit channel value to the set of admitting classes.
#[derive(Debug, Clone)]
pub(crate) struct ColourLut {
    pub y: [u16; 256],
    pub u: [u16; 256],
    pub v: [u16; 256],
    /// Smallest `Y` any class admits: a pixel whose Y (or, for RGB, whose brightest
    /// channel, which bounds Y from above) is below it is no hit of any class.
    pub gate: u8,
}

impl ColourLut {
    pub fn new(boxes: &[YuvBox]) -> Self {
        let mut lut = ColourLut {
            y: [0; 256],
            u: [0; 256],
            v: [0; 256],
            gate: 255,
        };
        for (c, b) in boxes.iter().enumerate().take(MAX_CLASSES) {
            let bit = 1u16 << c;
            for (ch, table) in [&mut lut.y, &mut lut.u, &mut lut.v].into_iter().enumerate() {
                for val in b.min[ch]..=b.max[ch] {
                    table[val as usize] |= bit;
                }
            }
            lut.gate = lut.gate.min(b.min[0]);
        }
        lut
    }

    /// Class mask of one RGB pixel (exact BT.601 conversion of that pixel only, channel
    /// by channel, stopping as soon as no class is left).
    #[inline(always)]
    pub fn mask_rgb(&self, r: u8, g: u8, b: u8) -> u16 {
        // Y ≤ max(R, G, B) (the luma weights are ≥ 0 and sum to 1), so this rejects the
        // dark background before any multiplication.
        if r.max(g).max(b) < self.gate {
            return 0;
        }
        let (ri, gi, bi) = (r as u32, g as u32, b as u32);
        // All three scaled values are > 0 for any colour (U, V ≥ 0.5·10⁶), so unsigned
        // arithmetic is exact; see `yuv_from_rgb_fixed` for the tie rule.
        let ys = 299 * ri + 587 * gi + 114 * bi + 500;
        let mut m = if ys % 1000 == 0 {
            self.y[kestrel_types::yuv_from_rgb(r, g, b)[0] as usize]
        } else {
            self.y[((ys / 1000).min(255)) as usize]
        };
        if m == 0 {
            return 0;
        }
        let us = (128_500_000 + 500_000 * bi) - (168_736 * ri + 331_264 * gi);
        m &= if us % 1_000_000 == 0 {
            self.u[kestrel_types::yuv_from_rgb(r, g, b)[1] as usize]
        } else {
            self.u[((us / 1_000_000).min(255)) as usize]
        };
        if m == 0 {
            return 0;
        }
        let vs = (128_500_000 + 500_000 * ri) - (418_688 * gi + 81_312 * bi);
        m & if vs % 1_000_000 == 0 {
            self.v[kestrel_types::yuv_from_rgb(r, g, b)[2] as usize]
        } else {
            self.v[((vs / 1_000_000).min(255)) as usize]
        }
    }
}

/// Pixels per chunk of the early-reject scan (a chunk with no bright byte is skipped).
pub(crate) const CHUNK_PX: usize = 16;

/// Classifies pixels `x0..x1` of one RGB row into `mask[x - x0]`. Chunks whose bytes
/// are all below the gate are zero-filled without per-pixel work. Returns whether any
/// pixel is a hit.
#[inline]
pub(crate) fn classify_row_rgb(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> bool {
    let gate = lut.gate;
    let px = &row[x0 * 3..x1 * 3];
    let out = &mut mask[..x1 - x0];
    let mut chunks = px.chunks_exact(CHUNK_PX * 3);
    let mut outs = out.chunks_exact_mut(CHUNK_PX);
    let mut any = 0u16;
    for (c, o) in (&mut chunks).zip(&mut outs) {
        if !any_at_least(c, gate) {
            o.fill(0);
            continue;
        }
        for (p, m) in c.chunks_exact(3).zip(o.iter_mut()) {
            *m = lut.mask_rgb(p[0], p[1], p[2]);
            any |= *m;
        }
    }
    for (p, m) in chunks
        .remainder()
        .chunks_exact(3)
        .zip(outs.into_remainder().iter_mut())
    {
        *m = lut.mask_rgb(p[0], p[1], p[2]);
        any |= *m;
    }
    any != 0
}

/// Whether any byte of `c` is ≥ `gate`. Written as a saturating-subtract/OR reduction,
/// which the compiler turns into vector instructions (a max reduction does not always).
#[inline(always)]
fn any_at_least(c: &[u8], gate: u8) -> bool {
    if gate == 0 {
        return true;
    }
    let g1 = gate - 1;
    let mut acc = 0u8;
    for b in c {
        acc |= b.saturating_sub(g1);
    }
    acc != 0
}

/// Whether any Y byte (even position) of a YUYV chunk is ≥ `gate`.
#[inline(always)]
fn any_y_at_least(c: &[u8], gate: u8) -> bool {
    if gate == 0 {
        return true;
    }
    let g1 = gate - 1;
    let mut acc = 0u8;
    if let Ok(c) = <&[u8; 2 * CHUNK_PX]>::try_from(c) {
        for (b, k) in c.iter().zip(&Y_BYTES) {
            acc |= b.saturating_sub(g1) & k;
        }
    } else {
        for p in c.chunks_exact(2) {
            acc |= p[0].saturating_sub(g1);
        }
    }
    acc != 0
}

/// Keeps the Y bytes of YUYV (even positions).
const Y_BYTES: [u8; 32] = [
    0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff,
    0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0, 0xff, 0,
];

/// Classifies pixels `x0..x1` of one YUYV row (`x0` and `x1` even) into `mask[x - x0]`.
///
/// YUYV carries one U, V pair per two pixels. Thresholding that pair for both pixels
/// makes every blob's left and right edges 2-px steps (a small disc turns into a
/// rectangle); instead each pixel's chroma is interpolated from its own pair (¾) and
/// the neighbouring pair on its side (¼), the linear interpolation for chroma sited
/// between the two pixels. Still in Y'CbCr, per pixel, never a converted frame.
#[inline]
pub(crate) fn classify_row_yuyv(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> bool {
    let gate = lut.gate;
    let mut any = 0u16;
    let px = &row[x0 * 2..x1 * 2];
    let out = &mut mask[..x1 - x0];
    let mut chunks = px.chunks_exact(CHUNK_PX * 2);
    let mut outs = out.chunks_exact_mut(CHUNK_PX);
    let mut k0 = x0 / 2;
    for (c, o) in (&mut chunks).zip(&mut outs) {
        if any_y_at_least(c, gate) {
            any |= yuyv_pairs(lut, row, k0, o);
        } else {
            o.fill(0);
        }
        k0 += CHUNK_PX / 2;
    }
    any |= yuyv_pairs(lut, row, k0, outs.into_remainder());
    any != 0
}

/// Masks of the pixel pairs `k0..` of a YUYV row into `o` (two entries a pair), with
/// chroma interpolated from the neighbouring pairs.
#[inline(always)]
fn yuyv_pairs(lut: &ColourLut, row: &[u8], k0: usize, o: &mut [u16]) -> u16 {
    let pairs = row.len() / 4;
    let mut any = 0u16;
    for (i, m) in o.chunks_exact_mut(2).enumerate() {
        let k = k0 + i;
        let b = 4 * k;
        let (u, v) = (row[b + 1] as u16, row[b + 3] as u16);
        let (ul, vl) = if k > 0 {
            (row[b - 3] as u16, row[b - 1] as u16)
        } else {
            (u, v)
        };
        let (ur, vr) = if k + 1 < pairs {
            (row[b + 5] as u16, row[b + 7] as u16)
        } else {
            (u, v)
        };
        let ch = |a: u16, n: u16| ((3 * a + n + 2) >> 2) as usize;
        m[0] = lut.y[row[b] as usize] & lut.u[ch(u, ul)] & lut.v[ch(v, vl)];
        m[1] = lut.y[row[b + 2] as usize] & lut.u[ch(u, ur)] & lut.v[ch(v, vr)];
        any |= m[0] | m[1];
    }
    any
}
