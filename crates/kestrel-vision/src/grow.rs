//! Hysteresis growth of a seed blob (a tight colour box) into the whole marker image.
//!
//! A webcam does not image an LED ball as a disc of one colour: the anti-aliased rim and
//! the glow around it are the LED's colour blended with the background, and an
//! over-exposed LED has a white core (every channel clipped) inside a coloured halo. A
//! colour box tight enough to reject the room (the *seed* box) admits only part of that
//! image — a ring when the core is white, a disc smaller than the ball when the rim is
//! soft — so the centroid of its hits is biased and the ring fails every shape test.
//!
//! Growth starts from the seed component's pixels and adds every 8-connected pixel in a
//! window around it that is in the class's *grow* box, *saturated* (`Y` at or above
//! the detector's saturation level: a clipped core belongs to the coloured blob it lies
//! in, whatever its hue), or on the seed's *over-exposure line* (brighter than the seed
//! and paler along the same hue: see `CoreLine`). Holes (pixels of the window enclosed by the grown mask and not
//! connected to the window's border through non-mask pixels: a core just below the
//! saturation level, a JPEG block artefact, a noise dip) are filled: an LED ball has no
//! hole. The result replaces the seed component for shape tests and centring.
//!
//! When the grown region reaches the border of its window (it is no compact blob: the
//! seed touches a large region of grow-box or saturated pixels, a bright window or a
//! white wall), growth is abandoned and the seed component is used as it is.

use crate::PxRect;
use crate::cc::{Labeller, Run};
use crate::classify::yuv_from_rgb_fixed;
use crate::classify::{self, ColourLut};
use crate::refine::Src;

/// Reusable buffers for [`grow`].
#[derive(Debug, Default)]
pub(crate) struct GrowScratch {
    /// Per window pixel: 0 = outside, 1 = candidate (grow or saturated), 2 = grown,
    /// 3 = background reached from the border.
    cells: Vec<u8>,
    stack: Vec<u32>,
    row_mask: Vec<u16>,
    seed_runs: Vec<Run>,
}

const OUT: u8 = 0;
const CAND: u8 = 1;
const GROWN: u8 = 2;
const BORDER: u8 = 3;

/// Outcome of one growth.
pub(crate) enum Grown {
    /// The grown blob is in `out` as its only component.
    Blob,
    /// Growth reached the window border: use the seed component.
    Unbounded,
}

/// Grows the seed runs of class `class` inside `win` (clipped to the image) and labels
/// the grown mask into `out` (one component, class `class`). `grow_lut` holds the grow
/// boxes (bit `k` for class `k`) and, at bit `sat_bit` when present, the saturated box.
#[allow(clippy::too_many_arguments)]
pub(crate) fn grow<'r>(
    src: &Src<'_>,
    grow_lut: &ColourLut,
    sat_bit: Option<u32>,
    class: u8,
    seed: impl Iterator<Item = &'r Run>,
    win: PxRect,
    scratch: &mut GrowScratch,
    out: &mut Labeller,
) -> Grown {
    let (w, h) = (win.u1 - win.u0, win.v1 - win.v0);
    let accept = (1u16 << class) | sat_bit.map_or(0, |b| 1u16 << b);
    scratch.seed_runs.clear();
    scratch.seed_runs.extend(seed.copied());
    let core = CoreLine::of_seed(src, &scratch.seed_runs);
    scratch.cells.clear();
    scratch.cells.resize(w * h, OUT);
    scratch.row_mask.resize(w.max(scratch.row_mask.len()), 0);
    let row_bytes = if src.yuyv {
        2 * src.width
    } else {
        3 * src.width
    };
    for y in win.v0..win.v1 {
        let row = &src.data[y * row_bytes..(y + 1) * row_bytes];
        let mask = &mut scratch.row_mask[..w];
        if src.yuyv {
            classify::classify_row_yuyv(grow_lut, row, win.u0, win.u1, mask);
        } else {
            classify::classify_row_rgb(grow_lut, row, win.u0, win.u1, mask);
        }
        let cells = &mut scratch.cells[(y - win.v0) * w..(y - win.v0 + 1) * w];
        for (i, (c, &m)) in cells.iter_mut().zip(mask.iter()).enumerate() {
            if m & accept != 0
                || core.is_some_and(|k| {
                    src.luma(win.u0 + i, y) >= k.y_min && k.admits(yuv_at(src, win.u0 + i, y))
                })
            {
                *c = CAND;
            }
        }
    }
    // Seeds: every seed pixel is grown (the seed box lies inside the grow box).
    scratch.stack.clear();
    for r in &scratch.seed_runs {
        let (y, x0, x1) = (r.y as usize, r.x0 as usize, r.x1 as usize);
        if y < win.v0 || y >= win.v1 {
            continue;
        }
        for x in x0.max(win.u0)..=x1.min(win.u1 - 1) {
            let i = (y - win.v0) * w + (x - win.u0);
            if scratch.cells[i] != GROWN {
                scratch.cells[i] = GROWN;
                scratch.stack.push(i as u32);
            }
        }
    }
    // Image borders do not count as window borders (a blob may be cut by the image).
    let open_left = win.u0 > 0;
    let open_top = win.v0 > 0;
    let open_right = win.u1 < src.width;
    let open_bottom = win.v1 < src.height;
    let mut unbounded = false;
    // Bounding box of the grown cells (window coordinates).
    let (mut gx0, mut gy0, mut gx1, mut gy1) = (w, h, 0usize, 0usize);
    while let Some(i) = scratch.stack.pop() {
        let (x, y) = ((i as usize) % w, (i as usize) / w);
        (gx0, gy0, gx1, gy1) = (gx0.min(x), gy0.min(y), gx1.max(x), gy1.max(y));
        if (open_left && x == 0)
            || (open_right && x + 1 == w)
            || (open_top && y == 0)
            || (open_bottom && y + 1 == h)
        {
            unbounded = true;
            break;
        }
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                continue;
            }
            let j = ny as usize * w + nx as usize;
            if scratch.cells[j] == CAND {
                scratch.cells[j] = GROWN;
                scratch.stack.push(j as u32);
            }
        }
    }
    if unbounded {
        return Grown::Unbounded;
    }
    // Holes: flood the non-grown cells from the window border (4-connected, the dual of
    // the blob's 8-connectivity); whatever is not reached is enclosed by the blob.
    // Every cell outside the grown cells' bounding box widened by one (`E`) is reached:
    // the window less a rectangle is strips that each touch the window border, and no
    // grown cell lies there. So those are marked at once, and the flood runs inside `E`
    // from its non-grown cells next to the outside or on the window border: the same
    // cells are reached as by a flood of the whole window.
    scratch.stack.clear();
    if gx1 < gx0 {
        // No seed pixel inside the window: nothing grown, nothing enclosed.
        (gx0, gy0, gx1, gy1) = (0, 0, 0, 0);
    }
    let (ex0, ey0) = (gx0.saturating_sub(1), gy0.saturating_sub(1));
    let (ex1, ey1) = ((gx1 + 1).min(w - 1), (gy1 + 1).min(h - 1));
    for y in 0..h {
        let row = &mut scratch.cells[y * w..(y + 1) * w];
        if y < ey0 || y > ey1 {
            row.fill(BORDER);
            continue;
        }
        row[..ex0].fill(BORDER);
        row[ex1 + 1..].fill(BORDER);
        for (x, c) in row.iter_mut().enumerate().take(ex1 + 1).skip(ex0) {
            let edge = x == ex0 || x == ex1 || y == ey0 || y == ey1;
            if edge && *c != GROWN && *c != BORDER {
                *c = BORDER;
                scratch.stack.push((y * w + x) as u32);
            }
        }
    }
    while let Some(i) = scratch.stack.pop() {
        let (x, y) = ((i as usize) % w, (i as usize) / w);
        for (dx, dy) in [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                continue;
            }
            let j = ny as usize * w + nx as usize;
            if scratch.cells[j] != GROWN && scratch.cells[j] != BORDER {
                scratch.cells[j] = BORDER;
                scratch.stack.push(j as u32);
            }
        }
    }
    // Everything not reached from the border is the blob (grown or a hole).
    out.label_window(
        (win.u0, win.v0),
        w,
        &scratch.cells,
        |c| c != BORDER,
        1u16 << class,
        &mut scratch.row_mask,
    );
    Grown::Blob
}

/// The over-exposed core of an LED: towards its centre the dominant channel clips first
/// and the others keep rising, so the colour moves along the line from the LED's hue to
/// white — luma up, chroma down along the same hue (a ring of seed hits around a paler
/// core). A pixel at least as bright as the seed's mean luma whose chroma points along
/// the seed's mean chroma (within ≈ 27°) with a quarter to all of its magnitude is on
/// that line; a white wall (chroma ≈ 0), another hue or a more saturated neighbour is
/// not.
#[derive(Debug, Clone, Copy)]
struct CoreLine {
    y_min: f64,
    dir: (f64, f64),
    min_proj: f64,
    max_proj: f64,
}

impl CoreLine {
    fn of_seed(src: &Src<'_>, runs: &[Run]) -> Option<CoreLine> {
        let (mut n, mut sy, mut su, mut sv) = (0.0, 0.0, 0.0, 0.0);
        for r in runs {
            for x in r.x0 as usize..=r.x1 as usize {
                let [y, u, v] = yuv_at(src, x, r.y as usize);
                n += 1.0;
                sy += y as f64;
                su += u as f64 - 128.0;
                sv += v as f64 - 128.0;
            }
        }
        if n < 1.0 {
            return None;
        }
        let (cu, cv) = (su / n, sv / n);
        let mag = cu.hypot(cv);
        // A seed without a hue (a white marker) has no line to follow.
        (mag >= 8.0).then(|| CoreLine {
            y_min: sy / n,
            dir: (cu / mag, cv / mag),
            min_proj: 0.25 * mag,
            max_proj: mag,
        })
    }

    #[inline]
    fn admits(&self, [y, u, v]: [u8; 3]) -> bool {
        if (y as f64) < self.y_min {
            return false;
        }
        let (cu, cv) = (u as f64 - 128.0, v as f64 - 128.0);
        let proj = cu * self.dir.0 + cv * self.dir.1;
        let perp = (cv * self.dir.0 - cu * self.dir.1).abs();
        // Paler than the seed's mean, on its hue (within ≈ 27°): not a neighbouring LED
        // of a nearby hue, which is as saturated as its own seed.
        proj >= self.min_proj && proj <= self.max_proj && perp <= 0.5 * proj
    }
}

/// `[Y, U, V]` of one pixel (YUYV: the pair's chroma).
#[inline]
pub(crate) fn yuv_at(src: &Src<'_>, x: usize, y: usize) -> [u8; 3] {
    if src.yuyv {
        let b = (y * src.width + (x & !1)) * 2;
        [
            src.data[(y * src.width + x) * 2],
            src.data[b + 1],
            src.data[b + 3],
        ]
    } else {
        let i = (y * src.width + x) * 3;
        yuv_from_rgb_fixed(src.data[i], src.data[i + 1], src.data[i + 2])
    }
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];
