//! Per-pixel colour classification against all marker colour boxes at once.
//!
//! Each class gets one bit of a `u16` mask. Three 256-entry lookup tables per channel
//! (`Y`, `U`, `V`) hold, for every 8-bit value, the set of classes whose box admits it;
//! a pixel's mask is `ylut[Y] & ulut[U] & vlut[V]`. YUYV is looked up in its own space
//! (the pixel pair shares U and V). RGB pixels are converted one at a time with
//! [`yuv_from_rgb_fixed`] (exact integer BT.601 full range), never a whole frame.
//!
//! # Speed on any background: block rejection, bands and a coarse RGB table
//!
//! The masks are computed exactly as described above; four shortcuts only avoid work
//! where the answer is known to be 0 or known to be one mask, and each is exact:
//!
//! 1. **Block rejection** (RGB and YUYV). A row is processed in blocks of 64 pixels
//!    (then 16, then single pixels at the end of a row segment). For a block, the
//!    per-channel minimum and maximum of its bytes are taken with element-wise vector
//!    `min`/`max` over 16-byte lanes whose channel pattern repeats (48 bytes = 16 RGB
//!    pixels, 4 bytes = one YUYV pair), then folded by offsets that are multiples of
//!    the pattern (24, 12, 6, 3 for RGB; 8, 4 for YUYV). From the RGB box
//!    `[R_lo, R_hi] × [G_lo, G_hi] × [B_lo, B_hi]` the exact range of each *unrounded*
//!    Y, U, V over the box follows by interval arithmetic (each is linear in R, G, B,
//!    so its extremes lie at corners: the positive coefficients take one end, the
//!    negative ones the other), in the same scaled integers as [`yuv_from_rgb_fixed`].
//!    Any rounding of a value `x` — half up, half down, the reference's `f64` either
//!    way at a tie — lies in `[⌈x − ½⌉, ⌊x + ½⌋]`, and clamping is monotone, so every
//!    pixel's 8-bit Y, U, V lie in `[⌈lo − ½⌉, ⌊hi + ½⌋]` clamped. When that box of
//!    8-bit values meets no class box (one 16-lane vector compare for all classes), no
//!    pixel of the block is a hit of any class and the block's masks are 0 — exactly
//!    what the per-pixel path gives. For YUYV the Y, U, V bytes are the values
//!    themselves; a pixel's interpolated chroma `(3a + n + 2) >> 2` lies between its
//!    own pair's chroma `a` and the neighbour's `n`, so the block's chroma range
//!    includes the pairs just left and right of it. A dark-pixel reject is kept as the
//!    first, cheapest test of a block: for YUYV `Y < min Y of all boxes`, for RGB
//!    `max(R, G, B) < ColourLut::gate_rgb`, the smallest brightest channel of any colour
//!    a box admits (found exactly when the table is built; at least the smallest Y,
//!    since `Y ≤ max(R, G, B)`, and for LED colours far above it: a box with `V ≥ 175`
//!    needs `R ≥ 95` whatever its Y floor). It is implied by the box test but needs no
//!    fold.
//! 2. **Coarse RGB table** (RGB pixels of blocks that were not rejected). The RGB cube
//!    is cut into 32³ cells of 8×8×8 colours. For each cell the same interval bound
//!    gives the 8-bit Y, U, V ranges of its colours; the OR of `ylut` over the Y range
//!    (likewise U, V), ANDed across channels, contains every colour's mask, and the
//!    AND of `ylut` over the range (ANDed across channels) is contained in it. When
//!    the two are equal every colour of the cell has that mask and the cell stores it;
//!    otherwise (the cell straddles a box face) it stores [`MIXED`] and those pixels
//!    take the exact per-pixel conversion ([`ColourLut::mask_rgb`]). A mask that
//!    happens to equal [`MIXED`] (all 16 classes at once) is also stored as
//!    [`MIXED`] and computed exactly, so the sentinel never costs exactness.
//! 3. **Dark ends** (RGB and YUYV, before the block test). A 16-pixel chunk or a
//!    64-pixel block none of whose bytes (YUYV: luma bytes) reaches the gate — the dark
//!    reject above, for a whole chunk at once — is cut from either end of the row
//!    segment; a short segment (a region of interest) is first tested whole, against
//!    the Y gate even for RGB: the rows of a region of interest are mostly lit by the
//!    LED's glow, the trimming saves little there, and its data-dependent branches cost
//!    more than the band test they would replace (measured with `kestrel eval timing`:
//!    the ROI rows 10 % slower with the RGB gate, the full-frame search on the same dark
//!    webcam frames 1.5× faster). What is
//!    left, between the first and the last lit chunk, goes through the block test, or,
//!    when it is at most two chunks (a marker's row in its region of interest), pixel
//!    by pixel. The row functions return the range that holds every hit.
//! 4. **Bands** (RGB and YUYV, [`classify_rect`], the detector's scans). The rows of a
//!    rectangle go in bands of [`BAND_ROWS`], and each row's dark ends are trimmed as
//!    above. Where the lit rows of a band look like a lit background (their lit ranges
//!    span four chunks or more and fill half of the band's rows × that span), the
//!    largest and smallest value of every byte column of that span over the band's
//!    rows are taken, in one pass (strips of 64 columns held in registers): two "rows"
//!    that bound every pixel of the band byte by byte. The block test of shortcut 1 on
//!    them — per group of four 16-pixel chunks and, where a group fails, per chunk; for
//!    YUYV with the neighbouring pairs' chroma, which the column extremes hold too —
//!    clears the chunks that hold no hit in *any* row of the band: the RGB (YUYV: Y, U,
//!    V) box of a chunk's column extremes contains every pixel of that chunk in every
//!    row, so the argument of shortcut 1 holds as it is. Each row then classifies only
//!    the pieces of its lit range in chunks not cleared. On a lit background this pays
//!    the per-block cost of shortcut 1 (fold, interval bound, box test: ≈ 20 ns a
//!    64-pixel block, ≈ 8× the cost of reading it) once per band instead of once per
//!    row; a marker on a dark background is left to the rows' trimming, which cuts
//!    closer to it than chunks do.
//!
//! All are exact by construction, and the tests in this module check them against
//! [`ColourLut::mask_rgb`] on all 2²⁴ colours and on random rows, windows and
//! rectangles. Building
//! the table costs one pass over the 32 768 cells with ≤ 9 lookups per channel
//! (≈ 1 ms, once per [`ColourLut::new`]); the RGB gate's search visits the cells
//! dimmer than it (a few hundred for LED colours) and the colours of the mixed ones.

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

/// Cell value of the coarse RGB table meaning "colours of this cell have different
/// masks (or all 16 classes): classify the pixel exactly".
pub(crate) const MIXED: u16 = u16::MAX;

/// Bits per channel dropped by the coarse RGB table (cells of 8×8×8 colours).
const CELL_SHIFT: u32 = 3;
/// Cells per channel of the coarse RGB table.
const CELLS: usize = 256 >> CELL_SHIFT;

/// Cell code of [`CellTable`] for a mixed cell (its palette entry is [`MIXED`]).
const MIXED_CODE: u8 = u8::MAX;

/// The coarse RGB table: per cell of 8×8×8 colours, a one-byte code into a palette of
/// class masks, [`MIXED_CODE`] for [`MIXED`]. One byte a cell keeps the table at 32 KB
/// (half of a `u16` per cell), so more of it stays in cache between frames. A cell whose
/// mask finds no room among the 255 other codes is stored as mixed: its pixels are then
/// classified exactly, with the same result.
#[derive(Clone)]
pub(crate) struct CellTable {
    codes: Vec<u8>,
    masks: [u16; 256],
}

impl std::fmt::Debug for CellTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mixed = self.codes.iter().filter(|&&c| c == MIXED_CODE).count();
        write!(f, "CellTable({} cells, {mixed} mixed)", self.codes.len())
    }
}

impl CellTable {
    fn empty() -> Self {
        let mut masks = [0u16; 256];
        masks[MIXED_CODE as usize] = MIXED;
        CellTable {
            codes: Vec::new(),
            masks,
        }
    }

    /// The table of the cell masks `cells` (one per cell, [`MIXED`] for mixed).
    fn from_masks(cells: &[u16]) -> Self {
        let mut t = CellTable::empty();
        t.codes.reserve(cells.len());
        let mut used = 0usize;
        for &m in cells {
            let code = if m == MIXED {
                MIXED_CODE
            } else if let Some(k) = t.masks[..used].iter().position(|&p| p == m) {
                k as u8
            } else if used < MIXED_CODE as usize {
                t.masks[used] = m;
                used += 1;
                (used - 1) as u8
            } else {
                MIXED_CODE
            };
            t.codes.push(code);
        }
        t
    }

    /// The mask of cell `i`, [`MIXED`] for a mixed cell or one out of range.
    #[inline(always)]
    fn get(&self, i: usize) -> u16 {
        match self.codes.get(i) {
            Some(&c) => self.masks[c as usize],
            None => MIXED,
        }
    }
}

/// Per-class box bounds as 16 lanes (one per class bit), for the block test. Lanes of
/// absent classes are marked absent in `present`.
#[derive(Debug, Clone)]
struct Lanes {
    min: [[u8; MAX_CLASSES]; 3],
    max: [[u8; MAX_CLASSES]; 3],
    /// 0xff for lanes of absent classes (and boxes that admit nothing), else 0.
    absent: [u8; MAX_CLASSES],
}

/// Lookup tables mapping each 8-bit channel value to the set of admitting classes.
#[derive(Debug, Clone)]
pub(crate) struct ColourLut {
    pub y: [u16; 256],
    pub u: [u16; 256],
    pub v: [u16; 256],
    /// Smallest `Y` any class admits: a YUYV pixel whose Y is below it is no hit of any
    /// class.
    pub gate: u8,
    /// Smallest brightest channel `max(R, G, B)` of any RGB colour some class admits
    /// (exact, see [`ColourLut::rgb_gate`]): an RGB pixel whose every channel is below
    /// it is no hit of any class. At least `gate` (`Y ≤ max(R, G, B)`), and often far
    /// above it: a red box with `V ≥ 175` needs `R ≥ 94` whatever its `Y` bound says,
    /// so a dark grey background is rejected by one compare per byte.
    pub gate_rgb: u8,
    lanes: Lanes,
    cells: CellTable,
}

/// Bounds `[lo, hi]` on the 8-bit BT.601 `[Y, U, V]` of every colour in the RGB box
/// `rgb_lo ..= rgb_hi`, whatever the rounding of ties (see the module docs).
#[inline(always)]
fn yuv_bounds(rgb_lo: [u8; 3], rgb_hi: [u8; 3]) -> ([u8; 3], [u8; 3]) {
    let [rl, gl, bl] = rgb_lo.map(i32::from);
    let [rh, gh, bh] = rgb_hi.map(i32::from);
    // Scaled exactly as in `yuv_from_rgb_fixed`: 1000·Y, 10⁶·U, 10⁶·V (all ≥ 0).
    let y_lo = 299 * rl + 587 * gl + 114 * bl;
    let y_hi = 299 * rh + 587 * gh + 114 * bh;
    let u_lo = 128_000_000 - 168_736 * rh - 331_264 * gh + 500_000 * bl;
    let u_hi = 128_000_000 - 168_736 * rl - 331_264 * gl + 500_000 * bh;
    let v_lo = 128_000_000 + 500_000 * rl - 418_688 * gh - 81_312 * bh;
    let v_hi = 128_000_000 + 500_000 * rh - 418_688 * gl - 81_312 * bl;
    // ⌈x − ½⌉ = ⌊(s − ½d + d − 1) / d⌋ and ⌊x + ½⌋ = ⌊(s + ½d) / d⌋ for x = s / d ≥ 0.
    let q = |s: i32, d: i32| (s / d).min(255) as u8;
    (
        [
            q(y_lo + 499, 1000),
            q(u_lo + 499_999, 1_000_000),
            q(v_lo + 499_999, 1_000_000),
        ],
        [
            q(y_hi + 500, 1000),
            q(u_hi + 500_000, 1_000_000),
            q(v_hi + 500_000, 1_000_000),
        ],
    )
}

impl ColourLut {
    pub fn new(boxes: &[YuvBox]) -> Self {
        let mut lut = ColourLut {
            y: [0; 256],
            u: [0; 256],
            v: [0; 256],
            gate: 255,
            gate_rgb: 255,
            lanes: Lanes {
                min: [[0; MAX_CLASSES]; 3],
                max: [[0; MAX_CLASSES]; 3],
                absent: [u8::MAX; MAX_CLASSES],
            },
            cells: CellTable::empty(),
        };
        for (c, b) in boxes.iter().enumerate().take(MAX_CLASSES) {
            let bit = 1u16 << c;
            for (ch, table) in [&mut lut.y, &mut lut.u, &mut lut.v].into_iter().enumerate() {
                for val in b.min[ch]..=b.max[ch] {
                    table[val as usize] |= bit;
                }
                lut.lanes.min[ch][c] = b.min[ch];
                lut.lanes.max[ch][c] = b.max[ch];
            }
            // A box with min > max in some channel admits nothing.
            lut.lanes.absent[c] = if (0..3).all(|ch| b.min[ch] <= b.max[ch]) {
                0
            } else {
                u8::MAX
            };
            lut.gate = lut.gate.min(b.min[0]);
        }
        // `mask_rgb` rejects below `gate_rgb` first: the Y bound is safe while the exact
        // one is searched.
        lut.gate_rgb = lut.gate;
        lut.cells = lut.build_cells();
        lut.gate_rgb = lut.rgb_gate();
        lut
    }

    /// The masks every colour of the cell with lower corner `lo` (8-bit RGB, cell
    /// aligned) contains (`lower`) and is contained in (`upper`).
    fn cell_bounds(&self, lo: [u8; 3]) -> (u16, u16) {
        let span = |t: &[u16; 256], lo: u8, hi: u8| {
            let s = &t[lo as usize..=hi as usize];
            (
                s.iter().fold(0u16, |a, &m| a | m),
                s.iter().fold(u16::MAX, |a, &m| a & m),
            )
        };
        let side = (1u8 << CELL_SHIFT) - 1;
        let (ql, qh) = yuv_bounds(lo, lo.map(|c| c + side));
        let (y_any, y_all) = span(&self.y, ql[0], qh[0]);
        let (u_any, u_all) = span(&self.u, ql[1], qh[1]);
        let (v_any, v_all) = span(&self.v, ql[2], qh[2]);
        (y_any & u_any & v_any, y_all & u_all & v_all)
    }

    /// The exact [`ColourLut::gate_rgb`]: the smallest `max(R, G, B)` of a colour with a
    /// nonzero [`ColourLut::mask_rgb`] (255 when no colour has one). The cells are
    /// visited in shells of growing `max` of their lower corner, which bounds the
    /// brightest channel of each of their colours from below; a cell whose upper mask is
    /// 0 holds no hit, one of a single nonzero mask has its lower corner as a hit, and a
    /// mixed cell is searched colour by colour. The search ends at the first shell that
    /// cannot hold a dimmer hit than the best found: a few hundred cells for boxes of
    /// LED colours, all of them only for boxes that admit nothing.
    fn rgb_gate(&self) -> u8 {
        let side = 1u16 << CELL_SHIFT;
        let mut best = 255u16;
        for shell in 0..CELLS as u16 {
            let shell_lo = shell * side;
            if shell_lo >= best {
                break;
            }
            // The cells whose largest index is `shell`.
            for ri in 0..=shell {
                for gi in 0..=shell {
                    for bi in 0..=shell {
                        if ri.max(gi).max(bi) != shell {
                            continue;
                        }
                        let lo = [ri, gi, bi].map(|c| (c * side) as u8);
                        let (upper, lower) = self.cell_bounds(lo);
                        if upper == 0 {
                            continue;
                        }
                        if upper == lower {
                            best = best.min(shell_lo);
                            continue;
                        }
                        for r in lo[0]..=lo[0] + (side as u8 - 1) {
                            for g in lo[1]..=lo[1] + (side as u8 - 1) {
                                for b in lo[2]..=lo[2] + (side as u8 - 1) {
                                    let m = u16::from(r.max(g).max(b));
                                    if m < best && self.mask_rgb(r, g, b) != 0 {
                                        best = m;
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        best as u8
    }

    /// The coarse RGB table (see the module docs).
    fn build_cells(&self) -> CellTable {
        let mut cells = Vec::with_capacity(CELLS * CELLS * CELLS);
        for r in 0..CELLS as u8 {
            for g in 0..CELLS as u8 {
                for b in 0..CELLS as u8 {
                    let (upper, lower) = self.cell_bounds([r, g, b].map(|c| c << CELL_SHIFT));
                    cells.push(if upper == lower { upper } else { MIXED });
                }
            }
        }
        CellTable::from_masks(&cells)
    }

    /// Whether any class box meets the box `lo ..= hi` of 8-bit `[Y, U, V]` values.
    /// Per lane (class), `min − hi` and `lo − max` saturate to 0 exactly when the two
    /// ranges overlap in that channel (one vector of 16 lanes for all classes).
    #[inline(always)]
    fn meets_any(&self, lo: [u8; 3], hi: [u8; 3]) -> bool {
        let l = &self.lanes;
        let mut miss = l.absent;
        for ch in 0..3 {
            let (lo, hi) = (lo[ch], hi[ch]);
            for ((m, &a), &b) in miss.iter_mut().zip(&l.min[ch]).zip(&l.max[ch]) {
                *m |= a.saturating_sub(hi) | lo.saturating_sub(b);
            }
        }
        // Some lane 0 (a min reduction: vector instructions, not a `memchr` call).
        miss.iter().fold(u8::MAX, |a, &m| a.min(m)) == 0
    }

    /// Class mask of one RGB pixel through the coarse table, exact per pixel only in
    /// mixed cells.
    #[inline(always)]
    fn mask_rgb_cell(&self, r: u8, g: u8, b: u8) -> u16 {
        let i = ((r as usize >> CELL_SHIFT) * CELLS + (g as usize >> CELL_SHIFT)) * CELLS
            + (b as usize >> CELL_SHIFT);
        match self.cells.get(i) {
            MIXED => self.mask_rgb(r, g, b),
            m => m,
        }
    }
    /// Class mask of one RGB pixel (exact BT.601 conversion of that pixel only, channel
    /// by channel, stopping as soon as no class is left).
    #[inline(always)]
    pub fn mask_rgb(&self, r: u8, g: u8, b: u8) -> u16 {
        // Y ≤ max(R, G, B) (the luma weights are ≥ 0 and sum to 1), so this rejects the
        // dark background before any multiplication.
        if r.max(g).max(b) < self.gate_rgb {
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

/// Pixels per block of the block rejection (see the module docs).
const BLOCK_PX: usize = 4 * CHUNK_PX;

/// Longest row segment tested whole for darkness before the trimming (see
/// [`any_lit`]): regions of interest (`2 (2 r + margin) + 1` px wide, ≈ 90 px for the
/// default margin); in longer rows a lit pixel usually ends the trimming early.
const SHORT_ROW_PX: usize = 4 * BLOCK_PX;

/// Longest span [`classify_span_rgb`] and [`classify_span_yuyv`] classify pixel by
/// pixel without the block test (two chunks: the bright middle of a marker's row).
const SHORT_SPAN_PX: usize = 2 * CHUNK_PX;

/// Blocks per extremes pass (a stack buffer of per-block lane extremes).
const BATCH: usize = 16;

/// Classifies pixels `x0..x1` of one RGB row into `mask[x - x0]`. Blocks of pixels
/// that provably hit no class (see the module docs) are zero-filled without per-pixel
/// work. Returns `Some((a, b))` when some pixel is a hit, every hit lying in
/// `mask[a..b]`; `None` when no pixel is a hit.
#[inline]
pub(crate) fn classify_row_rgb(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> Option<(usize, usize)> {
    classify_row::<3>(lut, row, x0, x1, mask)
}

/// [`classify_row_rgb`] (`BPP` 3) or [`classify_row_yuyv`] (`BPP` 2).
#[inline(always)]
fn classify_row<const BPP: usize>(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> Option<(usize, usize)> {
    let hits = classify_hits::<BPP>(lut, row, x0, x1, mask);
    fill_outside(hits, &mut mask[..x1 - x0]);
    hits
}

/// Zeroes `mask` outside the hit range `hits` (all of it for `None`).
#[inline(always)]
fn fill_outside(hits: Option<(usize, usize)>, mask: &mut [u16]) {
    let (a, b) = hits.unwrap_or((0, 0));
    let n = mask.len();
    mask[..a].fill(0);
    mask[b.max(a)..n].fill(0);
}

/// [`classify_row_rgb`] (`BPP` 3) or [`classify_row_yuyv`] (`BPP` 2) for callers that
/// only read the hit range: `mask[a..b]` is written, the rest of `mask[..x1 - x0]` is
/// left as it was (all of it with `None`).
///
/// The dark ends of the row are trimmed first ([`lit_range`]): a chunk none of whose
/// bytes (YUYV: luma bytes) reaches the gate has no hit, whatever its chroma. Only the
/// rest goes through the block test, so a dark row of a region of interest costs a few
/// vector compares. For YUYV chunk starts stay pair-aligned (`n` and the chunk size are
/// even).
#[inline(always)]
fn classify_hits<const BPP: usize>(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> Option<(usize, usize)> {
    let (a, b) = lit_range::<BPP>(lut, row, x0, x1)?;
    classify_span::<BPP>(lut, row, x0 + a, x0 + b, &mut mask[a..b]).then_some((a, b))
}

/// The pixels `a..b` of `x0..x1` (relative to `x0`) left when the dark ends of the
/// row segment are trimmed (see [`trim_dark`]; a short segment is first tested whole);
/// `None` when it is dark.
#[inline(always)]
fn lit_range<const BPP: usize>(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
) -> Option<(usize, usize)> {
    let px = &row[BPP * x0..BPP * x1];
    let n = x1 - x0;
    // YUYV: the luma bytes against the smallest Y; RGB: every byte against the
    // smallest brightest channel, except in short segments (see the module docs).
    let gate = if BPP == 2 || n <= SHORT_ROW_PX {
        lut.gate
    } else {
        lut.gate_rgb
    };
    if n <= SHORT_ROW_PX && !any_lit::<BPP>(px, gate) {
        return None;
    }
    let (a, b) = trim_dark(n, |a, len| !lit::<BPP>(&px[BPP * a..], len, gate));
    (a < b).then_some((a, b))
}

/// The masks of the pixels `x0..x1` of a row into `mask` without the trimming
/// ([`classify_span_rgb`], [`classify_span_yuyv`]); returns whether any is a hit.
#[inline(always)]
fn classify_span<const BPP: usize>(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> bool {
    if BPP == 2 {
        classify_span_yuyv(lut, row, x0, x1, mask)
    } else {
        classify_span_rgb(lut, &row[BPP * x0..BPP * x1], mask)
    }
}

/// Whether any of the first `len` pixels of `px` (all of them when fewer remain)
/// reaches `gate` (the dark reject of a chunk or a block; see [`lit_bytes`]). A chunk
/// or a block is tested as a fixed-size array, which compiles to a few vector
/// instructions.
#[inline(always)]
fn lit<const BPP: usize>(px: &[u8], len: usize, gate: u8) -> bool {
    let c = match (BPP, len) {
        (3, BLOCK_PX) => px
            .first_chunk::<{ 3 * BLOCK_PX }>()
            .map(|c| lit_bytes::<BPP>(c, gate)),
        (3, CHUNK_PX) => px
            .first_chunk::<{ 3 * CHUNK_PX }>()
            .map(|c| lit_bytes::<BPP>(c, gate)),
        (_, BLOCK_PX) => px
            .first_chunk::<{ 2 * BLOCK_PX }>()
            .map(|c| lit_bytes::<BPP>(c, gate)),
        (_, CHUNK_PX) => px
            .first_chunk::<{ 2 * CHUNK_PX }>()
            .map(|c| lit_bytes::<BPP>(c, gate)),
        _ => None,
    };
    c.unwrap_or_else(|| lit_bytes::<BPP>(&px[..(BPP * len).min(px.len())], gate))
}

/// Whether a byte of the pixels `c` (`BPP` bytes a pixel: 3 RGB, 2 YUYV) reaches
/// `gate`: for RGB any byte, for YUYV any luma byte ([`any_at_least`],
/// [`any_luma_at_least`]).
#[inline(always)]
fn lit_bytes<const BPP: usize>(c: &[u8], gate: u8) -> bool {
    if BPP == 2 {
        any_luma_at_least(c, gate)
    } else {
        any_at_least(c, gate)
    }
}

/// Whether any pixel of `px` (`BPP` bytes a pixel: 3 RGB, 2 YUYV) reaches the gate: for
/// RGB any byte, for YUYV any luma byte (see [`any_at_least`], [`any_luma_at_least`]).
/// One pass in fixed-size pieces without early exits (the last piece may overlap the
/// one before), so that a dark row segment costs a few vector instructions and one
/// branch. Meant for short segments (regions of interest), where the trimming would
/// test as many pieces one branch at a time.
#[inline(always)]
fn any_lit<const BPP: usize>(px: &[u8], gate: u8) -> bool {
    // Each test on a fixed-size array, so that it compiles to vector instructions.
    let (blocks, rest) = px.as_chunks::<192>();
    let mut lit = false;
    for b in blocks {
        lit |= lit_bytes::<BPP>(b, gate);
    }
    let (chunks, tail) = rest.as_chunks::<48>();
    for c in chunks {
        lit |= lit_bytes::<BPP>(c, gate);
    }
    if !tail.is_empty() {
        // 48 bytes are whole pixels (pairs) of either format, so the last 48 bytes
        // start on a pixel (pair) boundary.
        lit |= match px.last_chunk::<48>() {
            Some(c) => lit_bytes::<BPP>(c, gate),
            None => lit_bytes::<BPP>(px, gate),
        };
    }
    lit
}

/// The range `[a, b)` of `0..n` left when dark chunks are cut from the left end, then
/// from the right end: one 16-pixel chunk, then whole 64-pixel blocks, then 16-pixel
/// chunks. `dark(start, len)` (`len` 16 or 64) tells whether pixels
/// `start..start + len` (or `start..n` when fewer remain) have no hit; a right-hand
/// chunk is the 16 pixels ending at `b`, or `0..16` when `b < 16` (reaching left of
/// `a`, into pixels already known dark, or beyond `b`: a dark superset leaves `0..b`
/// dark). `a == b` when everything is dark.
#[inline(always)]
fn trim_dark(n: usize, dark: impl Fn(usize, usize) -> bool) -> (usize, usize) {
    if n < CHUNK_PX {
        return if dark(0, CHUNK_PX) { (0, 0) } else { (0, n) };
    }
    // One chunk first at either end: on a lit background that is all the trimming
    // costs; dark stretches are then skipped a block at a time.
    let mut a = 0;
    if dark(0, CHUNK_PX) {
        a = CHUNK_PX;
        while a + BLOCK_PX <= n && dark(a, BLOCK_PX) {
            a += BLOCK_PX;
        }
        while a + CHUNK_PX <= n && dark(a, CHUNK_PX) {
            a += CHUNK_PX;
        }
    }
    let mut b = n;
    if b > a && dark(b - CHUNK_PX, CHUNK_PX) {
        b = (b - CHUNK_PX).max(a);
        while b >= a + BLOCK_PX && dark(b - BLOCK_PX, BLOCK_PX) {
            b -= BLOCK_PX;
        }
        while b > a && dark(b.saturating_sub(CHUNK_PX), CHUNK_PX) {
            b = b.saturating_sub(CHUNK_PX).max(a);
        }
    }
    (a, b)
}

/// [`classify_row_rgb`] without the trimming: the masks of the RGB pixels `px` into
/// `mask` (one entry a pixel); returns whether any pixel is a hit.
#[inline(always)]
fn classify_span_rgb(lut: &ColourLut, px: &[u8], mask: &mut [u16]) -> bool {
    let out = &mut mask[..px.len() / 3];
    let mut any = 0u16;
    if out.len() <= SHORT_SPAN_PX {
        // What the trimming left of a short row segment holds bright pixels at both
        // ends: a marker's row, where the block test would only cost its extremes.
        for (p, m) in px.as_chunks::<3>().0.iter().zip(out.iter_mut()) {
            *m = lut.mask_rgb_cell(p[0], p[1], p[2]);
            any |= *m;
        }
        return any != 0;
    }
    classify_blocks_rgb(lut, px, out)
}

/// [`classify_span_rgb`] of a long span: the block test (see the module docs). Out of
/// line, so that this loop keeps the registers it had before the trimming joined it.
#[inline(never)]
fn classify_blocks_rgb(lut: &ColourLut, px: &[u8], out: &mut [u16]) -> bool {
    let mut any = 0u16;
    let mut ext = [[0u8; 6 * CHUNK_PX]; BATCH];
    let n_blocks = out.len() / BLOCK_PX * BLOCK_PX;
    let n_chunks = out.len() / CHUNK_PX * CHUNK_PX;
    let (body, tail) = px.split_at(3 * n_chunks);
    let (obody, otail) = out.split_at_mut(n_chunks);
    let (blocks, chunks) = body.split_at(3 * n_blocks);
    let (oblocks, ochunks) = obody.split_at_mut(n_blocks);
    for (part, o, block_px) in [(blocks, oblocks, BLOCK_PX), (chunks, ochunks, CHUNK_PX)] {
        for (pb, ob) in part
            .chunks(3 * BATCH * block_px)
            .zip(o.chunks_mut(BATCH * block_px))
        {
            rgb_extremes(pb, pb, 3 * block_px, &mut ext);
            for ((c, oc), e) in pb
                .chunks_exact(3 * block_px)
                .zip(ob.chunks_exact_mut(block_px))
                .zip(&ext)
            {
                any |= rgb_block(lut, c, oc, e);
            }
        }
    }
    for (p, m) in tail.chunks_exact(3).zip(otail.iter_mut()) {
        *m = lut.mask_rgb_cell(p[0], p[1], p[2]);
        any |= *m;
    }
    any != 0
}

/// Per block of `block_bytes` (whole 48-byte chunks): the element-wise maximum of its
/// chunks of `hi` (`e[..48]`) and minimum of its chunks of `lo` (`e[48..]`); byte `i`
/// of every chunk is channel `i mod 3`. A row passes itself as both; the band test
/// passes its column maxima and minima. Kept out of line so that the compiler keeps
/// the extremes in vector registers (inlined into the block test, it splits them into
/// scalars).
#[inline(never)]
fn rgb_extremes(hi: &[u8], lo: &[u8], block_bytes: usize, ext: &mut [[u8; 6 * CHUNK_PX]]) {
    let blocks = hi
        .chunks_exact(block_bytes)
        .zip(lo.chunks_exact(block_bytes));
    for ((bh, bl), e) in blocks.zip(ext.iter_mut()) {
        let (mut h, mut l) = ([0u8; 3 * CHUNK_PX], [u8::MAX; 3 * CHUNK_PX]);
        for c in bh.chunks_exact(3 * CHUNK_PX) {
            for (h, &b) in h.iter_mut().zip(c) {
                *h = (*h).max(b);
            }
        }
        for c in bl.chunks_exact(3 * CHUNK_PX) {
            for (l, &b) in l.iter_mut().zip(c) {
                *l = (*l).min(b);
            }
        }
        e[..3 * CHUNK_PX].copy_from_slice(&h);
        e[3 * CHUNK_PX..].copy_from_slice(&l);
    }
}

/// Masks of one block of whole 16-pixel chunks (`px.len()` a multiple of 48, `o` one
/// entry a pixel) with its extremes `e` from [`rgb_extremes`]; returns the OR.
#[inline(always)]
fn rgb_block(lut: &ColourLut, px: &[u8], o: &mut [u16], e: &[u8; 6 * CHUNK_PX]) -> u16 {
    if rgb_misses(lut, e) {
        o.fill(0);
        return 0;
    }
    let mut any = 0u16;
    let several = px.len() > 3 * CHUNK_PX;
    for (c, oc) in px
        .chunks_exact(3 * CHUNK_PX)
        .zip(o.chunks_exact_mut(CHUNK_PX))
    {
        if several && !any_at_least(c, lut.gate_rgb) {
            oc.fill(0);
            continue;
        }
        for (p, m) in c.chunks_exact(3).zip(oc.iter_mut()) {
            *m = lut.mask_rgb_cell(p[0], p[1], p[2]);
            any |= *m;
        }
    }
    any
}

/// Whether no colour in the RGB box spanned by the lane extremes `e` (from
/// [`rgb_extremes`]) is a hit of any class: the dark reject, then the box test (see the
/// module docs).
#[inline(always)]
fn rgb_misses(lut: &ColourLut, e: &[u8; 6 * CHUNK_PX]) -> bool {
    let (hi, lo) = e.split_at(3 * CHUNK_PX);
    if !any_at_least(hi, lut.gate_rgb) {
        return true;
    }
    let (ql, qh) = yuv_bounds(fold_rgb(lo, u8::min), fold_rgb(hi, u8::max));
    !lut.meets_any(ql, qh)
}

/// Reduces 48 interleaved RGB bytes to one value per channel with `f` (min or max):
/// every fold pairs bytes a multiple of 3 apart, so channels never mix.
#[inline(always)]
fn fold_rgb(a: &[u8], f: fn(u8, u8) -> u8) -> [u8; 3] {
    let mut b = [0u8; 24];
    for i in 0..24 {
        b[i] = f(a[i], a[i + 24]);
    }
    let mut c = [0u8; 12];
    for i in 0..12 {
        c[i] = f(b[i], b[i + 12]);
    }
    let mut d = [0u8; 6];
    for i in 0..6 {
        d[i] = f(c[i], c[i + 6]);
    }
    [f(d[0], d[3]), f(d[1], d[4]), f(d[2], d[5])]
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

/// Classifies pixels `x0..x1` of one YUYV row (`x0` and `x1` even) into `mask[x - x0]`;
/// returns the range of the hits as [`classify_row_rgb`] does.
///
/// YUYV carries one U, V pair per two pixels. Thresholding that pair for both pixels
/// makes every blob's left and right edges 2-px steps (a small disc turns into a
/// rectangle); instead each pixel's chroma is interpolated from its own pair (¾) and
/// the neighbouring pair on its side (¼), the linear interpolation for chroma sited
/// between the two pixels. Still in Y'CbCr, per pixel, never a converted frame. Blocks
/// that provably hit no class are zero-filled (see the module docs).
#[inline]
pub(crate) fn classify_row_yuyv(
    lut: &ColourLut,
    row: &[u8],
    x0: usize,
    x1: usize,
    mask: &mut [u16],
) -> Option<(usize, usize)> {
    classify_row::<2>(lut, row, x0, x1, mask)
}

/// Whether any luma byte (even offset) of the YUYV bytes `c` is ≥ `gate` (as
/// [`any_at_least`], the chroma bytes masked out).
#[inline(always)]
fn any_luma_at_least(c: &[u8], gate: u8) -> bool {
    if gate == 0 {
        return true;
    }
    let g1 = gate - 1;
    let mut acc = 0u8;
    for (i, &b) in c.iter().enumerate() {
        // 0xff at even offsets (luma), 0 at odd ones (chroma).
        acc |= b.saturating_sub(g1) & ((i & 1) as u8).wrapping_sub(1);
    }
    acc != 0
}

/// [`classify_row_yuyv`] without the trimming; returns whether any pixel is a hit.
#[inline(always)]
fn classify_span_yuyv(lut: &ColourLut, row: &[u8], x0: usize, x1: usize, mask: &mut [u16]) -> bool {
    let mut any = 0u16;
    let out = &mut mask[..x1 - x0];
    if out.len() <= SHORT_SPAN_PX {
        // As for RGB: a marker's row, no block test.
        return yuyv_pairs(lut, row, x0 / 2, out) != 0;
    }
    let mut ext = [[0u8; 32]; BATCH];
    let n_blocks = out.len() / BLOCK_PX * BLOCK_PX;
    let n_chunks = out.len() / CHUNK_PX * CHUNK_PX;
    let (obody, otail) = out.split_at_mut(n_chunks);
    let (oblocks, ochunks) = obody.split_at_mut(n_blocks);
    let mut k0 = x0 / 2;
    for (o, block_px) in [(oblocks, BLOCK_PX), (ochunks, CHUNK_PX)] {
        for ob in o.chunks_mut(BATCH * block_px) {
            let px = &row[4 * k0..4 * k0 + 2 * ob.len()];
            yuyv_extremes(px, px, 2 * block_px, &mut ext);
            for (oc, e) in ob.chunks_exact_mut(block_px).zip(&ext) {
                any |= yuyv_block(lut, row, k0, oc, e);
                k0 += block_px / 2;
            }
        }
    }
    any |= yuyv_pairs(lut, row, k0, otail);
    any != 0
}

/// Per block of `block_bytes` (whole 16-byte lanes): the element-wise maximum of its
/// lanes of `hi` (`e[..16]`) and minimum of its lanes of `lo` (`e[16..]`), as
/// [`rgb_extremes`]; byte `i` of every lane is Y, U, Y, V for `i mod 4` = 0, 1, 2, 3.
/// Out of line for the reason given there.
#[inline(never)]
fn yuyv_extremes(hi: &[u8], lo: &[u8], block_bytes: usize, ext: &mut [[u8; 32]]) {
    let blocks = hi
        .chunks_exact(block_bytes)
        .zip(lo.chunks_exact(block_bytes));
    for ((bh, bl), e) in blocks.zip(ext.iter_mut()) {
        let (mut h, mut l) = ([0u8; 16], [u8::MAX; 16]);
        for c in bh.chunks_exact(16) {
            for (h, &b) in h.iter_mut().zip(c) {
                *h = (*h).max(b);
            }
        }
        for c in bl.chunks_exact(16) {
            for (l, &b) in l.iter_mut().zip(c) {
                *l = (*l).min(b);
            }
        }
        e[..16].copy_from_slice(&h);
        e[16..].copy_from_slice(&l);
    }
}

/// Masks of the pairs `k0..` of a YUYV row into `o` (a multiple of 16 entries, two a
/// pair) with the block's extremes `e` from [`yuyv_extremes`], zero-filled when the
/// block provably hits no class; returns the OR.
#[inline(always)]
fn yuyv_block(lut: &ColourLut, row: &[u8], k0: usize, o: &mut [u16], e: &[u8; 32]) -> u16 {
    if yuyv_misses(lut, e, neighbour_chroma(row, row, k0, o.len() / 2)) {
        o.fill(0);
        return 0;
    }
    yuyv_pairs(lut, row, k0, o)
}

/// The smallest and the largest `[U, V]` of the pairs just left and right of the pairs
/// `k0..k0 + pairs` (those that exist), from the bytes `lo` and `hi` of a row (a row
/// passes itself as both, the band test its column minima and maxima): their chroma
/// enters the interpolation of the block's edge pixels.
#[inline(always)]
fn neighbour_chroma(lo: &[u8], hi: &[u8], k0: usize, pairs: usize) -> ([u8; 2], [u8; 2]) {
    let (mut nl, mut nh) = ([u8::MAX; 2], [0u8; 2]);
    for k in [k0.checked_sub(1), Some(k0 + pairs)].into_iter().flatten() {
        if let (Some(l), Some(h)) = (lo.get(4 * k..4 * k + 4), hi.get(4 * k..4 * k + 4)) {
            nl = [nl[0].min(l[1]), nl[1].min(l[3])];
            nh = [nh[0].max(h[1]), nh[1].max(h[3])];
        }
    }
    (nl, nh)
}

/// Whether no pixel of a YUYV block with lane extremes `e` (from [`yuyv_extremes`])
/// is a hit of any class, its chroma range widened by the neighbouring pairs' `nb`
/// (from [`neighbour_chroma`]).
#[inline(always)]
fn yuyv_misses(lut: &ColourLut, e: &[u8; 32], (nl, nh): ([u8; 2], [u8; 2])) -> bool {
    let (hi, lo) = e.split_at(16);
    let (mut l4, mut h4) = ([0u8; 4], [0u8; 4]);
    for i in 0..4 {
        l4[i] = lo[i].min(lo[i + 4]).min(lo[i + 8].min(lo[i + 12]));
        h4[i] = hi[i].max(hi[i + 4]).max(hi[i + 8].max(hi[i + 12]));
    }
    let ql = [l4[0].min(l4[2]), l4[1].min(nl[0]), l4[3].min(nl[1])];
    let qh = [h4[0].max(h4[2]), h4[1].max(nh[0]), h4[3].max(nh[1])];
    !lut.meets_any(ql, qh)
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

/// Rows per band of the band test (see the module docs).
const BAND_ROWS: usize = 16;

/// Fewest 16-pixel chunks the lit ranges of a band's rows must span for the band test
/// to run (see [`classify_rect`]).
const BAND_TEST_MIN_CHUNKS: usize = 4;

/// Scratch of the band test (see the module docs); one per detector, reused.
#[derive(Debug, Clone)]
pub(crate) struct Band {
    /// Per byte column of the tested pixels (YUYV: with the pairs just left and right
    /// of them): the largest and the smallest value over the band's rows.
    hi: Vec<u8>,
    lo: Vec<u8>,
    /// Bit `j % 64` of word `j / 64`: 16-pixel chunk `j` of the tested pixels (the
    /// last, shorter one tested as the 16 pixels that end them) holds no hit in any
    /// row of the band.
    skip: Vec<u64>,
}

impl Band {
    /// Scratch for rows of up to `row_bytes` bytes.
    pub fn new(row_bytes: usize) -> Self {
        Band {
            hi: Vec::with_capacity(row_bytes),
            lo: Vec::with_capacity(row_bytes),
            skip: Vec::with_capacity(row_bytes / (3 * CHUNK_PX * 64) + 2),
        }
    }
}

/// Classifies the pixels `cols` of the rows `rows` (`row_bytes` bytes each, YUYV or
/// RGB; for YUYV `cols` starts and ends even) of `data` into `mask` one row at a
/// time, and calls `emit(y, hits, mask)` for each row in order, with the hit range as
/// [`classify_hits`] returns it (`mask[a..b]` written, the rest not; relative to
/// `cols.start`).
///
/// The rows go in bands of [`BAND_ROWS`]. Each row's dark ends are trimmed first, as
/// in the row functions. Where the lit ranges of a band's rows span at least
/// [`BAND_TEST_MIN_CHUNKS`] chunks and fill at least half of the band's rows × that
/// span (a lit background), the band test clears the chunks of the span with no hit
/// in any of its rows, and each row classifies only what is left of its lit range
/// (see the module docs). A marker on a dark background is left to the rows'
/// trimming, which cuts closer to it than chunks do and needs no band test.
#[allow(clippy::too_many_arguments)]
pub(crate) fn classify_rect(
    lut: &ColourLut,
    band: &mut Band,
    data: &[u8],
    row_bytes: usize,
    yuyv: bool,
    cols: std::ops::Range<usize>,
    rows: std::ops::Range<usize>,
    mask: &mut [u16],
    emit: impl FnMut(usize, Option<(usize, usize)>, &[u16]),
) {
    let (x0, x1) = (cols.start, cols.end);
    let mask = &mut mask[..x1 - x0];
    if yuyv {
        rect::<2>(lut, band, data, row_bytes, (x0, x1), rows, mask, emit);
    } else {
        rect::<3>(lut, band, data, row_bytes, (x0, x1), rows, mask, emit);
    }
}

/// [`classify_rect`] for YUYV (`BPP` 2) or RGB (`BPP` 3).
#[allow(clippy::too_many_arguments)]
fn rect<const BPP: usize>(
    lut: &ColourLut,
    band: &mut Band,
    data: &[u8],
    row_bytes: usize,
    (x0, x1): (usize, usize),
    rows: std::ops::Range<usize>,
    mask: &mut [u16],
    mut emit: impl FnMut(usize, Option<(usize, usize)>, &[u16]),
) {
    let row_at = |y: usize| &data[y * row_bytes..(y + 1) * row_bytes];
    let mut y0 = rows.start;
    while y0 < rows.end {
        let y1 = (y0 + BAND_ROWS).min(rows.end);
        let mut lit = [None; BAND_ROWS];
        let (mut a0, mut b0, mut area) = (x1 - x0, 0, 0);
        for (l, y) in lit.iter_mut().zip(y0..y1) {
            *l = lit_range::<BPP>(lut, row_at(y), x0, x1);
            if let Some((a, b)) = *l {
                (a0, b0, area) = (a0.min(a), b0.max(b), area + b - a);
            }
        }
        // A lit background: the lit ranges fill half their bounding box or more.
        let tested = b0 >= a0 + BAND_TEST_MIN_CHUNKS * CHUNK_PX
            && 2 * area >= (y1 - y0) * (b0 - a0)
            && band.test(
                lut,
                &data[y0 * row_bytes..y1 * row_bytes],
                row_bytes,
                BPP == 2,
                x0 + a0,
                x0 + b0,
            );
        for (&l, y) in lit.iter().zip(y0..y1) {
            let hits = l.and_then(|(a, b)| {
                if tested {
                    band.classify_row::<BPP>(lut, row_at(y), x0, a0, (a, b), mask)
                } else {
                    classify_span::<BPP>(lut, row_at(y), x0 + a, x0 + b, &mut mask[a..b])
                        .then_some((a, b))
                }
            });
            emit(y, hits, mask);
        }
        y0 = y1;
    }
}

impl Band {
    /// The band test of the rows `rows` (whole rows of `row_bytes` bytes) over the
    /// pixels `x0..x1` (at least 16): sets `skip`; returns whether it cleared any
    /// chunk.
    fn test(
        &mut self,
        lut: &ColourLut,
        rows: &[u8],
        row_bytes: usize,
        yuyv: bool,
        x0: usize,
        x1: usize,
    ) -> bool {
        let n = x1 - x0;
        let chunks = n.div_ceil(CHUNK_PX);
        self.skip.resize(chunks.div_ceil(64), 0);
        self.skip.fill(0);
        // Byte columns: the pixels', and for YUYV the pairs just left and right of
        // them (their chroma enters the edge pixels). Pixel `x0 + x` is at byte
        // `off + 2 x` of `hi`/`lo`, pair `k` at byte `4 k` (`off` is 0 or 4).
        let (b0, b1) = if yuyv {
            ((2 * x0).saturating_sub(4), (2 * x1 + 4).min(row_bytes))
        } else {
            (3 * x0, 3 * x1)
        };
        let (hi, lo, skip) = (&mut self.hi, &mut self.lo, &mut self.skip);
        hi.resize(b1 - b0, 0);
        lo.resize(b1 - b0, 0);
        column_extremes(rows, row_bytes, b0, hi, lo);
        if yuyv {
            let off = 2 * x0 - b0;
            let mut ext = [[0u8; 32]; 4];
            mark_chunks(
                skip,
                n,
                &mut ext,
                |x, chunks, per, ext| {
                    let (a, b) = (off + 2 * x, off + 2 * (x + CHUNK_PX * chunks));
                    yuyv_extremes(&hi[a..b], &lo[a..b], 2 * CHUNK_PX * per, ext);
                },
                |x, chunks, e| {
                    let nb = neighbour_chroma(lo, hi, (off + 2 * x) / 4, CHUNK_PX / 2 * chunks);
                    yuyv_misses(lut, e, nb)
                },
            );
        } else {
            let mut ext = [[0u8; 6 * CHUNK_PX]; 4];
            mark_chunks(
                skip,
                n,
                &mut ext,
                |x, chunks, per, ext| {
                    let (a, b) = (3 * x, 3 * (x + CHUNK_PX * chunks));
                    rgb_extremes(&hi[a..b], &lo[a..b], 3 * CHUNK_PX * per, ext);
                },
                |_, _, e| rgb_misses(lut, e),
            );
        }
        skip.iter().any(|&w| w != 0)
    }

    /// The hit range (relative to `x0`) of one row of the band tested last, whose lit
    /// range is `a..b` (relative to `x0`, inside the tested pixels, which start at
    /// `x0 + t0`): its pieces in chunks the band test did not clear are classified,
    /// the masks between the pieces that hold hits are zeroed.
    fn classify_row<const BPP: usize>(
        &self,
        lut: &ColourLut,
        row: &[u8],
        x0: usize,
        t0: usize,
        (a, b): (usize, usize),
        mask: &mut [u16],
    ) -> Option<(usize, usize)> {
        // Chunks of the tested pixels that meet `a..b`.
        let (ja, jb) = ((a - t0) / CHUNK_PX, (b - t0).div_ceil(CHUNK_PX));
        let mut hits: Option<(usize, usize)> = None;
        let mut j = next_bit(&self.skip, ja, jb, false);
        while j < jb {
            let j1 = next_bit(&self.skip, j, jb, true);
            let (s, e) = ((t0 + CHUNK_PX * j).max(a), (t0 + CHUNK_PX * j1).min(b));
            if classify_span::<BPP>(lut, row, x0 + s, x0 + e, &mut mask[s..e]) {
                hits = Some(match hits {
                    Some((h0, h1)) => {
                        mask[h1..s].fill(0);
                        (h0, e)
                    }
                    None => (s, e),
                });
            }
            j = next_bit(&self.skip, j1, jb, false);
        }
        hits
    }
}

/// The first `i` in `j..n` whose bit in `bits` is `set`, or `n`.
#[inline]
fn next_bit(bits: &[u64], mut j: usize, n: usize, set: bool) -> usize {
    let flip = if set { 0 } else { u64::MAX };
    while j < n {
        let w = (bits[j / 64] ^ flip) >> (j % 64);
        if w != 0 {
            return (j + w.trailing_zeros() as usize).min(n);
        }
        j = (j / 64 + 1) * 64;
    }
    n
}

/// The groups of the band test over an `n`-pixel row segment (`n ≥ 16`): up to four
/// whole chunks from the left, then the last, shorter chunk as the 16 pixels that end
/// the segment; `f(j, x, chunks)` for each, with its first chunk `j`, first pixel `x`
/// and number of chunks.
#[inline(always)]
fn for_groups(n: usize, mut f: impl FnMut(usize, usize, usize)) {
    let full = n / CHUNK_PX;
    let mut j = 0;
    while j < full {
        let g = (full - j).min(4);
        f(j, CHUNK_PX * j, g);
        j += g;
    }
    if !n.is_multiple_of(CHUNK_PX) {
        f(full, n - CHUNK_PX, 1);
    }
}

/// Sets the bits of `skip` of the chunks the box test clears, group by group (see
/// [`for_groups`]): a group is tested whole and, when that fails, chunk by chunk.
/// `ext(x, chunks, per, buf)` writes the lane extremes of the `chunks` chunks from
/// pixel `x`, taken `per` chunks at a time, into `buf`; `misses(x, chunks, e)` tells
/// whether the pixels `x..x + 16 chunks` with the lane extremes `e` hold no hit.
#[inline(always)]
fn mark_chunks<const N: usize>(
    skip: &mut [u64],
    n: usize,
    buf: &mut [[u8; N]; 4],
    ext: impl Fn(usize, usize, usize, &mut [[u8; N]]),
    misses: impl Fn(usize, usize, &[u8; N]) -> bool,
) {
    for_groups(n, |j, x, g| {
        ext(x, g, g, buf);
        let mut set = |i: usize| skip[i / 64] |= 1 << (i % 64);
        if misses(x, g, &buf[0]) {
            (j..j + g).for_each(&mut set);
        } else if g > 1 {
            ext(x, g, 1, buf);
            for (i, e) in buf[..g].iter().enumerate() {
                if misses(x + CHUNK_PX * i, 1, e) {
                    set(j + i);
                }
            }
        }
    });
}

/// Per byte column `c0..c0 + hi.len()` of the whole rows `rows` (`row_bytes` bytes
/// each): the largest value over the rows into `hi`, the smallest into `lo` (as long).
/// Strips of 64 columns are accumulated over the rows in registers; the last strip
/// overlaps the one before rather than ending in a scalar tail (a column taken twice
/// gives the same extremes). Fewer than 64 columns (never in the band test, whose
/// segments span four chunks or more) go one byte at a time.
#[inline(never)]
fn column_extremes(rows: &[u8], row_bytes: usize, c0: usize, hi: &mut [u8], lo: &mut [u8]) {
    const S: usize = 64;
    let n = hi.len().min(lo.len());
    let n_rows = rows.len() / row_bytes;
    if n < S {
        hi.fill(0);
        lo.fill(u8::MAX);
        for y in 0..n_rows {
            let p = &rows[y * row_bytes + c0..];
            for ((h, l), &b) in hi.iter_mut().zip(lo.iter_mut()).zip(p) {
                *h = (*h).max(b);
                *l = (*l).min(b);
            }
        }
        return;
    }
    let last = (!n.is_multiple_of(S)).then(|| n - S);
    for s in (0..n / S).map(|i| S * i).chain(last) {
        let (mut ah, mut al) = ([0u8; S], [u8::MAX; S]);
        // Indexed rows: as fast as one read of the band (an iterator over the rows
        // here costs 1.7x that).
        for y in 0..n_rows {
            if let Some(p) = rows[y * row_bytes + c0 + s..].first_chunk::<S>() {
                for k in 0..S {
                    ah[k] = ah[k].max(p[k]);
                    al[k] = al[k].min(p[k]);
                }
            }
        }
        hi[s..s + S].copy_from_slice(&ah);
        lo[s..s + S].copy_from_slice(&al);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use kestrel_types::rng::Rng;

    fn random_box(rng: &mut Rng) -> YuvBox {
        let mut b = YuvBox {
            min: [0; 3],
            max: [0; 3],
        };
        for ch in 0..3 {
            let a = (rng.uniform() * 256.0) as u8;
            let c = (rng.uniform() * 256.0) as u8;
            b.min[ch] = a.min(c);
            b.max[ch] = a.max(c);
        }
        b
    }

    /// Box sets: random ones, marker-like ones (Y from a floor up, U/V ±30 around a
    /// colour), boxes touching 0 and 255, an empty-looking narrow one, and a full one.
    fn box_sets() -> Vec<Vec<YuvBox>> {
        let mut rng = Rng::new(11);
        let mut sets: Vec<Vec<YuvBox>> = (0..3)
            .map(|i| (0..1 + 5 * i).map(|_| random_box(&mut rng)).collect())
            .collect();
        let marker = |y: u8, u: u8, v: u8| YuvBox {
            min: [y, u.saturating_sub(30), v.saturating_sub(30)],
            max: [255, u.saturating_add(30), v.saturating_add(30)],
        };
        sets.push(vec![
            marker(83, 92, 235),
            marker(96, 67, 36),
            marker(62, 212, 95),
            marker(92, 193, 210),
            YuvBox {
                min: [235, 0, 0],
                max: [255, 255, 255],
            },
        ]);
        sets.push(vec![
            YuvBox {
                min: [0, 0, 0],
                max: [10, 128, 255],
            },
            YuvBox {
                min: [100, 128, 128],
                max: [100, 128, 128],
            },
        ]);
        sets.push(vec![
            YuvBox {
                min: [0; 3],
                max: [255; 3],
            };
            16
        ]);
        sets
    }

    /// Every colour, laid out as rows of 4096 pixels (B fastest, then G), classified by
    /// the row function equals the exact per-pixel mask: exercises the block test on
    /// blocks that span B and the coarse table in every cell.
    #[test]
    fn rgb_rows_equal_exact_masks_for_all_colours() {
        for boxes in box_sets() {
            let lut = ColourLut::new(&boxes);
            let mut row = vec![0u8; 3 * 4096];
            let mut mask = vec![0u16; 4096];
            let mut bad = 0u64;
            for r in 0..=255u8 {
                for g0 in (0..256).step_by(16) {
                    for (i, p) in row.chunks_exact_mut(3).enumerate() {
                        p.copy_from_slice(&[r, (g0 + i / 256) as u8, (i % 256) as u8]);
                    }
                    let any = classify_row_rgb(&lut, &row, 0, 4096, &mut mask).is_some();
                    let mut want_any = false;
                    for (p, &m) in row.chunks_exact(3).zip(&mask) {
                        let want = lut.mask_rgb(p[0], p[1], p[2]);
                        want_any |= want != 0;
                        bad += u64::from(m != want);
                    }
                    bad += u64::from(any != want_any);
                }
            }
            assert_eq!(bad, 0, "boxes {boxes:?}");
        }
    }

    /// The RGB gate against the boxes themselves (the reference BT.601 conversion of
    /// `kestrel_types`, no table): no colour whose brightest channel is below it falls
    /// in a box, and one whose brightest channel equals it does (unless no colour at all
    /// does, gate 255); `mask_rgb`, which rejects below the gate first, agrees with the
    /// boxes on every colour up to it.
    #[test]
    fn rgb_gate_is_the_dimmest_admitted_colour() {
        let in_boxes = |boxes: &[YuvBox], rgb: [u8; 3]| -> u16 {
            let yuv = kestrel_types::yuv_from_rgb(rgb[0], rgb[1], rgb[2]);
            boxes.iter().enumerate().fold(0u16, |m, (k, b)| {
                let inside = (0..3).all(|c| b.min[c] <= yuv[c] && yuv[c] <= b.max[c]);
                m | (u16::from(inside) << k)
            })
        };
        for boxes in box_sets() {
            let lut = ColourLut::new(&boxes);
            let gate = lut.gate_rgb;
            assert!(gate >= lut.gate, "boxes {boxes:?}");
            let mut at_gate = false;
            for r in 0..=gate {
                for g in 0..=gate {
                    for b in 0..=gate {
                        let want = in_boxes(&boxes, [r, g, b]);
                        assert_eq!(lut.mask_rgb(r, g, b), want, "({r}, {g}, {b}) {boxes:?}");
                        let top = r.max(g).max(b);
                        assert!(want == 0 || top >= gate, "({r}, {g}, {b}) below {gate}");
                        at_gate |= want != 0 && top == gate;
                    }
                }
            }
            assert!(
                at_gate || gate == 255,
                "gate {gate} not tight for {boxes:?}"
            );
        }
        // The default body's boxes (`kestrel_sim::default_body`): green (V ≤ 100) needs
        // G ≥ 65 (at (0, 65, 4)), yellow 69, blue 85, red 95; the Y floors say 20.
        let body = [
            ([30, 40, 175], [255, 125, 255]),
            ([30, 0, 0], [255, 110, 100]),
            ([20, 165, 60], [255, 255, 160]),
            ([60, 0, 135], [255, 100, 170]),
        ]
        .map(|(min, max)| YuvBox { min, max });
        let lut = ColourLut::new(&body);
        assert_eq!((lut.gate, lut.gate_rgb), (20, 65));
    }

    /// Random rows of noisy patches of random colour (near box faces and not) and random
    /// windows: the row function equals the exact per-pixel masks.
    #[test]
    fn rgb_windows_equal_exact_masks() {
        let mut rng = Rng::new(5);
        for boxes in box_sets() {
            let lut = ColourLut::new(&boxes);
            for _ in 0..300 {
                let w = 1 + (rng.uniform() * 300.0) as usize;
                let mut row = Vec::with_capacity(3 * w);
                let mut base = [0.0f64; 3];
                for x in 0..w {
                    if x % 37 == 0 {
                        base = [0, 1, 2].map(|_| rng.uniform() * 255.0);
                    }
                    for c in base {
                        row.push((c + 4.0 * rng.normal()).round().clamp(0.0, 255.0) as u8);
                    }
                }
                let x0 = (rng.uniform() * w as f64) as usize;
                let x1 = x0 + (rng.uniform() * (w - x0 + 1) as f64) as usize;
                let x1 = x1.min(w);
                let mut mask = vec![0xAAAAu16; w];
                let hits = classify_row_rgb(&lut, &row, x0, x1, &mut mask);
                for x in x0..x1 {
                    let p = &row[3 * x..3 * x + 3];
                    assert_eq!(mask[x - x0], lut.mask_rgb(p[0], p[1], p[2]), "x {x}");
                }
                check_hit_range(hits, &mask[..x1 - x0]);
            }
        }
    }

    /// The range a row function returns holds every hit of `mask`, and is `None`
    /// exactly when there is none.
    fn check_hit_range(hits: Option<(usize, usize)>, mask: &[u16]) {
        match hits {
            None => assert!(mask.iter().all(|&m| m == 0), "hits but None"),
            Some((a, b)) => {
                assert!(a < b && b <= mask.len(), "range {a}..{b} of {}", mask.len());
                assert!(mask[a..b].iter().any(|&m| m != 0), "empty range {a}..{b}");
                assert!(
                    mask[..a].iter().chain(&mask[b..]).all(|&m| m == 0),
                    "hits outside {a}..{b}"
                );
            }
        }
    }

    /// Dark rows (every byte below the gate) with a few marker-coloured pixels at random
    /// places, in random windows: the whole-segment test and the trimming of dark
    /// chunks at both ends of a row (including windows shorter than a chunk and chunks
    /// overlapping at the right end) keep exactly the per-pixel masks.
    #[test]
    fn dark_rows_with_sparse_hits_equal_exact_masks() {
        let mut rng = Rng::new(21);
        let boxes = &box_sets()[3];
        let lut = ColourLut::new(boxes);
        assert!(lut.gate > 40);
        let bright: [[u8; 3]; 3] = [[255, 40, 40], [40, 255, 60], [60, 100, 255]];
        for _ in 0..3000 {
            // Up to 400 px: short segments (tested whole first) and long ones.
            let w = 2 * (1 + (rng.uniform() * 200.0) as usize);
            let dark = |rng: &mut Rng| (rng.uniform() * 40.0) as u8;
            let mut rgb: Vec<u8> = (0..3 * w).map(|_| dark(&mut rng)).collect();
            let mut yuyv: Vec<u8> = (0..2 * w).map(|_| dark(&mut rng)).collect();
            // Chroma of the dark YUYV pixels anywhere: only Y decides a dark chunk.
            for k in 0..w / 2 {
                yuyv[4 * k + 1] = (rng.uniform() * 256.0) as u8;
                yuyv[4 * k + 3] = (rng.uniform() * 256.0) as u8;
            }
            for _ in 0..(rng.uniform() * 3.0) as usize {
                let x = (rng.uniform() * w as f64) as usize;
                let c = bright[(rng.uniform() * 3.0) as usize];
                rgb[3 * x..3 * x + 3].copy_from_slice(&c);
                let [y, u, v] = yuv_from_rgb_fixed(c[0], c[1], c[2]);
                yuyv[2 * x] = y;
                yuyv[4 * (x / 2) + 1] = u;
                yuyv[4 * (x / 2) + 3] = v;
            }
            let x0 = 2 * (rng.uniform() * (w / 2) as f64) as usize;
            let x1 = (x0 + 2 * (rng.uniform() * ((w - x0) / 2 + 1) as f64) as usize).min(w);
            let mut mask = vec![0xAAAAu16; w];
            let hits = classify_row_rgb(&lut, &rgb, x0, x1, &mut mask);
            for x in x0..x1 {
                let p = &rgb[3 * x..3 * x + 3];
                assert_eq!(mask[x - x0], lut.mask_rgb(p[0], p[1], p[2]), "rgb x {x}");
            }
            check_hit_range(hits, &mask[..x1 - x0]);
            let mut mask = vec![0xAAAAu16; w];
            let hits = classify_row_yuyv(&lut, &yuyv, x0, x1, &mut mask);
            for x in x0..x1 {
                assert_eq!(mask[x - x0], yuyv_reference(&lut, &yuyv, x), "yuyv x {x}");
            }
            check_hit_range(hits, &mask[..x1 - x0]);
        }
    }

    /// Reference YUYV classification, one pixel at a time.
    fn yuyv_reference(lut: &ColourLut, row: &[u8], x: usize) -> u16 {
        let pairs = row.len() / 4;
        let k = x / 2;
        let own = [row[4 * k + 1], row[4 * k + 3]].map(u16::from);
        let nk = if x.is_multiple_of(2) {
            k.checked_sub(1)
        } else {
            (k + 1 < pairs).then_some(k + 1)
        };
        let nb = nk.map_or(own, |n| [row[4 * n + 1], row[4 * n + 3]].map(u16::from));
        let ch = |a: u16, n: u16| ((3 * a + n + 2) >> 2) as usize;
        lut.y[row[2 * x] as usize] & lut.u[ch(own[0], nb[0])] & lut.v[ch(own[1], nb[1])]
    }

    #[test]
    fn yuyv_windows_equal_reference() {
        let mut rng = Rng::new(9);
        for boxes in box_sets() {
            let lut = ColourLut::new(&boxes);
            for _ in 0..400 {
                let w = 2 * (1 + (rng.uniform() * 200.0) as usize);
                let mut row = Vec::with_capacity(2 * w);
                let mut base = [0.0f64; 3];
                for k in 0..w / 2 {
                    if k % 19 == 0 {
                        base = [0, 1, 2].map(|_| rng.uniform() * 255.0);
                    }
                    let n = |c: f64, rng: &mut Rng| {
                        (c + 4.0 * rng.normal()).round().clamp(0.0, 255.0) as u8
                    };
                    let y0 = n(base[0], &mut rng);
                    let u = n(base[1], &mut rng);
                    let y1 = n(base[0], &mut rng);
                    let v = n(base[2], &mut rng);
                    row.extend_from_slice(&[y0, u, y1, v]);
                }
                let x0 = 2 * (rng.uniform() * (w / 2) as f64) as usize;
                let x1 = (x0 + 2 * (rng.uniform() * ((w - x0) / 2 + 1) as f64) as usize).min(w);
                let mut mask = vec![0xAAAAu16; w];
                let hits = classify_row_yuyv(&lut, &row, x0, x1, &mut mask);
                for x in x0..x1 {
                    assert_eq!(mask[x - x0], yuyv_reference(&lut, &row, x), "x {x}");
                }
                check_hit_range(hits, &mask[..x1 - x0]);
            }
        }
    }

    /// An RGB image of `w × h` noisy pixels and its YUYV twin (chroma of the even pixel
    /// of each pair), from `base(x, y)`.
    fn image(
        w: usize,
        h: usize,
        rng: &mut Rng,
        base: impl Fn(usize, usize) -> [f64; 3],
    ) -> (Vec<u8>, Vec<u8>) {
        let mut rgb = Vec::with_capacity(3 * w * h);
        let mut yuyv = Vec::with_capacity(2 * w * h);
        for y in 0..h {
            for x in 0..w {
                let p =
                    base(x, y).map(|c| (c + 3.0 * rng.normal()).round().clamp(0.0, 255.0) as u8);
                rgb.extend_from_slice(&p);
                let [l, u, v] = yuv_from_rgb_fixed(p[0], p[1], p[2]);
                yuyv.extend_from_slice(&[l, if x % 2 == 0 { u } else { v }]);
            }
        }
        (rgb, yuyv)
    }

    /// Every row [`classify_rect`] hands out equals the exact per-pixel masks inside its
    /// hit range, and the range holds every hit.
    fn check_rect(
        lut: &ColourLut,
        band: &mut Band,
        data: &[u8],
        w: usize,
        yuyv: bool,
        cols: std::ops::Range<usize>,
        rows: std::ops::Range<usize>,
    ) {
        let bpp = if yuyv { 2 } else { 3 };
        let mut mask = vec![0xAAAAu16; w];
        let mut next = rows.start;
        classify_rect(
            lut,
            band,
            data,
            bpp * w,
            yuyv,
            cols.clone(),
            rows.clone(),
            &mut mask,
            |y, hits, m| {
                assert_eq!(y, next);
                next += 1;
                let row = &data[bpp * w * y..bpp * w * (y + 1)];
                let want: Vec<u16> = cols
                    .clone()
                    .map(|x| match yuyv {
                        true => yuyv_reference(lut, row, x),
                        false => lut.mask_rgb(row[3 * x], row[3 * x + 1], row[3 * x + 2]),
                    })
                    .collect();
                check_hit_range(hits, &want);
                if let Some((a, b)) = hits {
                    assert_eq!(
                        &m[a..b],
                        &want[a..b],
                        "yuyv {yuyv}: row {y} of {cols:?} x {rows:?}"
                    );
                }
            },
        );
        assert_eq!(next, rows.end);
    }

    /// Random images in random rectangles (RGB ones also on odd columns): patches of
    /// random colour, some dark; and a bright grey wall with marker-coloured discs and
    /// specks, where the band test clears most chunks. The band path gives every row
    /// the exact per-pixel masks.
    #[test]
    fn rect_rows_equal_exact_masks() {
        let mut rng = Rng::new(17);
        let marker = [
            [255.0, 40.0, 40.0],
            [40.0, 255.0, 60.0],
            [60.0, 100.0, 255.0],
        ];
        for (set, boxes) in box_sets().into_iter().enumerate() {
            let lut = ColourLut::new(&boxes);
            let mut band = Band::new(3 * 400);
            for trial in 0..120 {
                let (w, h) = (
                    2 * (1 + (rng.uniform() * 200.0) as usize),
                    1 + (rng.uniform() * 50.0) as usize,
                );
                let (rgb, yuyv) = if trial % 2 == 0 {
                    // Patches of up to 40 px by 12 rows.
                    let cells: Vec<[f64; 3]> = (0..100)
                        .map(|_| {
                            let s = if rng.uniform() < 0.3 { 40.0 } else { 255.0 };
                            [0, 1, 2].map(|_| rng.uniform() * s)
                        })
                        .collect();
                    let (pw, ph) = (
                        1 + (rng.uniform() * 40.0) as usize,
                        1 + (rng.uniform() * 12.0) as usize,
                    );
                    image(w, h, &mut rng, |x, y| cells[(x / pw + 7 * (y / ph)) % 100])
                } else {
                    // A grey wall with discs of up to 8 px radius and single specks.
                    let discs: Vec<(f64, f64, f64, [f64; 3])> = (0..3)
                        .map(|k| {
                            (
                                rng.uniform() * w as f64,
                                rng.uniform() * h as f64,
                                rng.uniform() * 8.0,
                                marker[k],
                            )
                        })
                        .collect();
                    image(w, h, &mut rng, |x, y| {
                        let (u, v) = (x as f64, y as f64);
                        discs
                            .iter()
                            .find(|d| (u - d.0).hypot(v - d.1) <= d.2)
                            .map_or([150.0, 152.0, 156.0], |d| d.3)
                    })
                };
                let x0 = 2 * (rng.uniform() * (w / 2) as f64) as usize;
                let x1 = (x0 + 2 * (rng.uniform() * ((w - x0) / 2 + 1) as f64) as usize).min(w);
                let y0 = (rng.uniform() * h as f64) as usize;
                let y1 = (y0 + 1 + (rng.uniform() * (h - y0) as f64) as usize).min(h);
                check_rect(&lut, &mut band, &yuyv, w, true, x0..x1, y0..y1);
                let (x0, x1) = match trial % 4 {
                    1 | 2 => (x0.saturating_sub(1), (x1 + 1).min(w)),
                    _ => (x0, x1),
                };
                check_rect(&lut, &mut band, &rgb, w, false, x0..x1, y0..y1);
                let _ = set;
            }
        }
    }

    /// On a bright grey wall (every byte above the gate) with one marker-coloured disc,
    /// the band test clears every chunk but those the disc's columns meet, in RGB and
    /// in YUYV.
    #[test]
    fn band_test_clears_a_grey_wall_but_the_marker() {
        let lut = ColourLut::new(&box_sets()[3]);
        let (w, h) = (320, 16);
        let mut rng = Rng::new(4);
        let (rgb, yuyv) = image(w, h, &mut rng, |x, y| {
            if (x as f64 - 100.0).hypot(y as f64 - 8.0) <= 5.0 {
                [255.0, 40.0, 40.0]
            } else {
                [150.0, 152.0, 156.0]
            }
        });
        for (data, bpp, yuv) in [(&rgb, 3, false), (&yuyv, 2, true)] {
            let mut band = Band::new(bpp * w);
            assert!(band.test(&lut, data, bpp * w, yuv, 0, w));
            let kept: Vec<usize> = (0..w / CHUNK_PX)
                .filter(|j| band.skip[0] & 1 << j == 0)
                .collect();
            // The disc spans x 95..=105: chunks 5 and 6 (YUYV: its chroma also reaches
            // the pair just outside it, still inside them).
            assert_eq!(kept, [5, 6], "yuyv {yuv}");
        }
    }

    /// The interval bound contains the reference conversion of every colour of random
    /// RGB boxes (small and large).
    #[test]
    fn yuv_bounds_contain_every_colour() {
        let mut rng = Rng::new(3);
        for _ in 0..2000 {
            let side = if rng.uniform() < 0.5 { 8.0 } else { 256.0 };
            let lo: [u8; 3] = [0, 1, 2].map(|_| (rng.uniform() * 256.0) as u8);
            let hi = lo.map(|c| (c as f64 + rng.uniform() * side).min(255.0) as u8);
            let (ql, qh) = yuv_bounds(lo, hi);
            for _ in 0..50 {
                let p: [u8; 3] = [0, 1, 2]
                    .map(|c| (lo[c] as f64 + rng.uniform() * (hi[c] - lo[c] + 1) as f64) as u8);
                let yuv = kestrel_types::yuv_from_rgb(p[0], p[1], p[2]);
                for c in 0..3 {
                    assert!(ql[c] <= yuv[c] && yuv[c] <= qh[c], "{lo:?}..{hi:?} {p:?}");
                }
            }
        }
    }
}
