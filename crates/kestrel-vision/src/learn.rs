//! Learning marker colour boxes from one image, or one per camera (see `kestrel colours`).
//!
//! The user points once at each LED ball in one image. For each pointed pixel:
//!
//! 1. **LED colour.** The median colour of the 5×5 window at the click, or, when the
//!    click is on a saturated core (`Y ≥` [`LearnConfig::saturated_y`]), the median of
//!    the unsaturated pixels just outside that core (the colour of the ball around it).
//! 2. **Segment** by the mixing model of an image edge: a pixel covered by the LED to a
//!    fraction `a` reads `a·led + (1 − a)·background` (YUV is affine in RGB, so the
//!    mixture holds in YUV too), so `a` is the projection of `pixel − background` onto
//!    `led − background`. The ball is the 8-connected region around the click with
//!    `a ≥ ½` (its edge is the coverage-½ outline, the disc the detector measures), plus
//!    saturated pixels, with holes filled (an LED ball has none). The background is first
//!    the image's median colour, then the median of the ring `[2r, 3r]` around the
//!    segmented ball (r its area radius) outside every ball, and the ball is segmented
//!    again with it.
//! 3. **Boxes.** The *core* is the ball's unsaturated pixels with `a ≥ ¾`; the seed box
//!    starts as its 1st–99th percentile box, the grow box as the 0.5th–99.5th
//!    percentile box of all the ball's unsaturated pixels (it contains the seed box).
//! 4. **Shrink** against everything else in the image (the *negatives*: every pixel
//!    farther than 2 px from this ball, other balls included): faces of the seed box move
//!    inwards, always by the step that removes the most negatives per marker pixel lost,
//!    while at least [`LearnConfig::seed_keep`] of the core stays inside; the grow box
//!    likewise against the negatives its growth can reach (the detector's growth window:
//!    the ball's bounding box widened by its radius + 2 px), keeping
//!    [`LearnConfig::grow_keep`] of the ball and never cutting into the seed box.
//! 5. **Margin.** Each face then moves outwards halfway to the nearest colour cluster of
//!    the negatives beyond it (a cluster: at least [`LearnConfig::min_cluster_pixels`]
//!    pixels, the area of the smallest marker image), so that lighting drift towards and
//!    away from the other colours present is tolerated equally.
//!
//! Reported per box ([`BoxMargin`]): the negatives it admits (count and fraction) and the
//! YUV distance from the box to the nearest negative cluster.

// The maths indexes the three channels of boxes and colours together; `for k in 0..3`
// reads clearer than zipped iterators.
#![allow(clippy::needless_range_loop)]

use crate::yuv_from_rgb_fixed;
use kestrel_types::{ImageView, PixelFormat, YuvBox, rgb_from_yuv};
use std::collections::HashMap;

/// Why colours could not be learned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// The image has no colour or the buffer does not match its size.
    #[error("{0}")]
    Image(String),
    /// A pointed pixel is outside the image.
    #[error(
        "point {index} ({u}, {v}) is outside the {width}x{height} image (pixel centres run from (0, 0) to ({}, {}))",
        *width as i64 - 1,
        *height as i64 - 1
    )]
    OutsideImage {
        /// Index of the point in the list.
        index: usize,
        /// Pointed u, px.
        u: f64,
        /// Pointed v, px.
        v: f64,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A pointed pixel is not brighter than most of the image: no LED there.
    #[error(
        "point {index} ({u}, {v}) is dark: its brightest channel is {value}, not above the image's median {median} (an LED is among the brightest things in view)"
    )]
    Dark {
        /// Index of the point in the list.
        index: usize,
        /// Pointed u, px.
        u: f64,
        /// Pointed v, px.
        v: f64,
        /// max(R, G, B) at the point (5×5 median).
        value: u8,
        /// Median of max(R, G, B) over the image.
        median: u8,
    },
    /// The region around a pointed pixel is no compact blob (a wall, a table, the sky).
    #[error(
        "point {index} ({u}, {v}): the region of its colour reaches {reach_px} px from it, farther than a ball of at most {max_radius_px} px radius"
    )]
    NotCompact {
        /// Index of the point in the list.
        index: usize,
        /// Pointed u, px.
        u: f64,
        /// Pointed v, px.
        v: f64,
        /// Half-size of the search window, px.
        reach_px: u32,
        /// Largest supported ball radius, px.
        max_radius_px: f64,
    },
    /// Two points of one image name the same marker.
    #[error("points {first} and {second} are both marker {marker}: point at each LED once")]
    SameMarker {
        /// Index of the first point.
        first: usize,
        /// Index of the second point.
        second: usize,
        /// The marker.
        marker: usize,
    },
    /// Two points lie on the same blob.
    #[error("points {first} and {second} lie on the same blob: point at each LED once")]
    SameBlob {
        /// Index of the first point.
        first: usize,
        /// Index of the second point.
        second: usize,
    },
    /// A configuration value is out of range.
    #[error("learn config: {0}")]
    Config(String),
    /// An error in one of several images ([`learn_colours_from`]).
    #[error("image {image}: {source}")]
    InImage {
        /// Index of the image.
        image: usize,
        /// What went wrong there.
        source: Box<LearnError>,
    },
}

/// Tuning of [`learn_colours`]; every default is derived in its field's documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnConfig {
    /// Luma at or above which a pixel is saturated (an over-exposed core). Default 235,
    /// the detector's [`crate::DetectorConfig::saturated_y`]: saturated pixels join any
    /// blob in the detector, so they need not be in any box.
    pub saturated_y: u8,
    /// Largest ball radius, px. Default 100 (the range of `kestrel detect`); the search
    /// window's half-size is 1.25× this (the detector's radius tolerance) + 4 px.
    pub max_radius_px: f64,
    /// Smallest share of the core's pixels the seed box keeps while shrinking. Default
    /// 0.8: the seed only has to start the blob and span it (its bounding box sets the
    /// detector's growth window); growth through the grow box and hole filling recover
    /// the pixels the seed drops.
    pub seed_keep: f64,
    /// Smallest share of the ball's pixels the grow box keeps while shrinking. Default
    /// 0.95: the grown blob is what the detector measures, so it must stay nearly whole
    /// (5 % scattered losses move the centre by far less than a pixel; holes are filled).
    pub grow_keep: f64,
    /// Pixels of one colour cluster that matter. Default 13 = ⌈π·2²⌉: the area of the
    /// smallest marker image (radius 2 px); fewer scattered pixels cannot form one.
    pub min_cluster_pixels: u32,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig {
            saturated_y: 235,
            max_radius_px: 100.0,
            seed_keep: 0.8,
            grow_keep: 0.9,
            min_cluster_pixels: 13,
        }
    }
}

/// One pointed LED: the marker it is and the pixel (u, v) the user pointed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Click {
    /// Marker index (passed through to [`LearnedMarker::marker`]).
    pub marker: usize,
    /// Pointed pixel u (pixel-centre convention), px.
    pub u: f64,
    /// Pointed pixel v, px.
    pub v: f64,
}

/// How well a box separates the marker from the rest of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxMargin {
    /// Share of the marker's pixels (core for the seed box, whole ball for the grow box)
    /// inside the box.
    pub marker_fraction: f64,
    /// Negative pixels (farther than 2 px from the ball) the box admits.
    pub admitted_pixels: u64,
    /// `admitted_pixels` as a share of all negative pixels of the image.
    pub admitted_fraction: f64,
    /// Euclidean YUV distance (DN) from the box to the nearest cluster of
    /// [`LearnConfig::min_cluster_pixels`] negative pixels outside it; `None` when no
    /// such cluster exists.
    pub cluster_distance_dn: Option<f64>,
}

/// The learned boxes of one pointed marker.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedMarker {
    /// Marker index, from the [`Click`].
    pub marker: usize,
    /// Index of the image the click was on ([`learn_colours_from`]; 0 for
    /// [`learn_colours`]).
    pub image: usize,
    /// Seed box.
    pub seed: YuvBox,
    /// Grow box (contains the seed box).
    pub grow: YuvBox,
    /// Pixels of the segmented ball.
    pub pixels: u32,
    /// Centroid of the segmented ball, px.
    pub center_px: [f64; 2],
    /// Area radius `√(pixels / π)` of the segmented ball, px.
    pub radius_px: f64,
    /// The LED colour used for the segmentation, `[Y, U, V]`.
    pub led_yuv: [u8; 3],
    /// The local background colour, `[Y, U, V]`.
    pub background_yuv: [u8; 3],
    /// Separation of the seed box.
    pub seed_margin: BoxMargin,
    /// Separation of the grow box.
    pub grow_margin: BoxMargin,
}

struct Img {
    w: usize,
    h: usize,
    yuv: Vec<[u8; 3]>,
    /// max(R, G, B) of each pixel.
    bright: Vec<u8>,
}

fn to_img(image: &ImageView<'_>) -> Result<Img, LearnError> {
    let (w, h) = (image.width as usize, image.height as usize);
    if w == 0 || h == 0 {
        return Err(LearnError::Image(format!("image is {w}x{h} px")));
    }
    let expected = image.format.row_bytes(image.width) * h;
    if image.data.len() != expected {
        return Err(LearnError::Image(format!(
            "{:?} image of {w}x{h} px needs {expected} bytes, buffer has {}",
            image.format,
            image.data.len()
        )));
    }
    let mut yuv = Vec::with_capacity(w * h);
    let mut bright = Vec::with_capacity(w * h);
    match image.format {
        PixelFormat::Rgb8 => {
            for p in image.data.chunks_exact(3) {
                yuv.push(yuv_from_rgb_fixed(p[0], p[1], p[2]));
                bright.push(p[0].max(p[1]).max(p[2]));
            }
        }
        PixelFormat::Yuyv => {
            if !w.is_multiple_of(2) {
                return Err(LearnError::Image(format!(
                    "YUYV images need an even width, got {w}"
                )));
            }
            for q in image.data.chunks_exact(4) {
                for y in [q[0], q[2]] {
                    yuv.push([y, q[1], q[3]]);
                    let rgb = rgb_from_yuv(y, q[1], q[3]);
                    bright.push(rgb[0].max(rgb[1]).max(rgb[2]));
                }
            }
        }
        PixelFormat::Gray8 => {
            return Err(LearnError::Image(
                "the image is grey: learning marker colours needs a colour image".into(),
            ));
        }
    }
    Ok(Img { w, h, yuv, bright })
}

fn median_u8(v: &mut [u8]) -> u8 {
    if v.is_empty() {
        return 0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable(mid).1
}

fn median_yuv(pix: impl Iterator<Item = [u8; 3]>) -> Option<[u8; 3]> {
    let mut ch: [Vec<u8>; 3] = Default::default();
    for p in pix {
        for k in 0..3 {
            ch[k].push(p[k]);
        }
    }
    if ch[0].is_empty() {
        return None;
    }
    Some([
        median_u8(&mut ch[0]),
        median_u8(&mut ch[1]),
        median_u8(&mut ch[2]),
    ])
}

/// Coverage of `p` on the line from `bg` (0) to `led` (1).
#[inline]
fn coverage(p: [u8; 3], bg: [f64; 3], dir: [f64; 3], inv_len2: f64) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        s += (p[k] as f64 - bg[k]) * dir[k];
    }
    s * inv_len2
}

/// A segmented ball.
struct Ball {
    /// Pixel indices.
    pixels: Vec<usize>,
    led: [u8; 3],
    bg: [u8; 3],
    cu: f64,
    cv: f64,
    r: f64,
    /// Bounding box (inclusive).
    bbox: [usize; 4],
}

struct Segmenter<'a> {
    img: &'a Img,
    cfg: LearnConfig,
    /// Per pixel: generation stamp of the last visit.
    seen: Vec<u32>,
    gen_: u32,
    stack: Vec<usize>,
}

impl Segmenter<'_> {
    fn next_gen(&mut self) -> u32 {
        self.gen_ = self.gen_.wrapping_add(1);
        if self.gen_ == 0 {
            self.seen.iter_mut().for_each(|s| *s = 0);
            self.gen_ = 1;
        }
        self.gen_
    }

    /// 8-connected flood fill from `start` over pixels accepted by `ok`, inside `win`
    /// (inclusive x0, y0, x1, y1). Returns the pixels and whether the fill touched a
    /// window edge that is not an image edge.
    fn fill(
        &mut self,
        start: &[usize],
        win: [usize; 4],
        ok: impl Fn(usize) -> bool,
    ) -> (Vec<usize>, bool) {
        let g = self.next_gen();
        let w = self.img.w;
        let mut out = Vec::new();
        let mut escaped = false;
        self.stack.clear();
        for &s in start {
            if self.seen[s] != g {
                self.seen[s] = g;
                self.stack.push(s);
            }
        }
        while let Some(i) = self.stack.pop() {
            out.push(i);
            let (x, y) = (i % w, i / w);
            if (x == win[0] && x > 0)
                || (y == win[1] && y > 0)
                || (x == win[2] && x + 1 < w)
                || (y == win[3] && y + 1 < self.img.h)
            {
                escaped = true;
            }
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < win[0] as i64
                        || ny < win[1] as i64
                        || nx > win[2] as i64
                        || ny > win[3] as i64
                    {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if self.seen[j] != g && ok(j) {
                        self.seen[j] = g;
                        self.stack.push(j);
                    }
                }
            }
        }
        (out, escaped)
    }

    fn window(&self, x: usize, y: usize) -> ([usize; 4], u32) {
        let reach = (self.cfg.max_radius_px * 1.25 + 4.0).ceil() as usize;
        (
            [
                x.saturating_sub(reach),
                y.saturating_sub(reach),
                (x + reach).min(self.img.w - 1),
                (y + reach).min(self.img.h - 1),
            ],
            reach as u32,
        )
    }

    /// Segments the ball at pixel `(x, y)` against background `bg`; `None` when the
    /// region escapes the window.
    fn segment(&mut self, x: usize, y: usize, led: [u8; 3], bg: [u8; 3]) -> Option<Ball> {
        let img = self.img;
        let (win, _) = self.window(x, y);
        let bgf = [bg[0] as f64, bg[1] as f64, bg[2] as f64];
        let dir = [
            led[0] as f64 - bgf[0],
            led[1] as f64 - bgf[1],
            led[2] as f64 - bgf[2],
        ];
        let len2 = dir.iter().map(|d| d * d).sum::<f64>().max(1.0);
        let inv = 1.0 / len2;
        let sat = self.cfg.saturated_y;
        let start = y * img.w + x;
        // The ball's edge is where coverage falls steeply; glow spilled on a nearby
        // surface lies on the same mixing line but falls off smoothly. So of the levels
        // ½, 0.55, …, 0.9 the one whose region changes least to the next level is
        // taken (the most stable region, as in MSER); regions that escape the window
        // are no ball.
        const LEVELS: [f64; 9] = [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9];
        let mut regions: Vec<Option<Vec<usize>>> = Vec::with_capacity(LEVELS.len());
        for t in LEVELS {
            let (px, escaped) = self.fill(&[start], win, |j| {
                let p = img.yuv[j];
                p[0] >= sat || coverage(p, bgf, dir, inv) >= t
            });
            regions.push((!escaped).then_some(px));
        }
        let mut best: Option<(f64, usize)> = None;
        for i in 0..LEVELS.len() - 1 {
            if let (Some(a), Some(b)) = (&regions[i], &regions[i + 1]) {
                let change = (a.len() - b.len()) as f64 / a.len() as f64;
                if best.is_none_or(|(c, _)| change < c) {
                    best = Some((change, i));
                }
            }
        }
        let mut pixels = match best {
            Some((_, i)) => regions.swap_remove(i)?,
            None => regions.pop().flatten()?,
        };
        // Fill holes: pixels of the bounding box not reachable from its border through
        // non-ball pixels.
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &i in &pixels {
            let (px, py) = (i % img.w, i / img.w);
            x0 = x0.min(px);
            x1 = x1.max(px);
            y0 = y0.min(py);
            y1 = y1.max(py);
        }
        let bw = x1 - x0 + 1;
        let bh = y1 - y0 + 1;
        let mut in_ball = vec![false; bw * bh];
        for &i in &pixels {
            in_ball[(i / img.w - y0) * bw + (i % img.w - x0)] = true;
        }
        let mut border = Vec::new();
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                if (yy == y0 || yy == y1 || xx == x0 || xx == x1)
                    && !in_ball[(yy - y0) * bw + (xx - x0)]
                {
                    border.push(yy * img.w + xx);
                }
            }
        }
        let (outside, _) = self.fill(&border, [x0, y0, x1, y1], |j| {
            !in_ball[(j / img.w - y0) * bw + (j % img.w - x0)]
        });
        let mut reached = vec![false; bw * bh];
        for &i in &outside {
            reached[(i / img.w - y0) * bw + (i % img.w - x0)] = true;
        }
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                let c = (yy - y0) * bw + (xx - x0);
                if !in_ball[c] && !reached[c] {
                    pixels.push(yy * img.w + xx);
                }
            }
        }
        let n = pixels.len() as f64;
        let (mut su, mut sv) = (0.0, 0.0);
        for &i in &pixels {
            su += (i % img.w) as f64;
            sv += (i / img.w) as f64;
        }
        Some(Ball {
            cu: su / n,
            cv: sv / n,
            r: (n / std::f64::consts::PI).sqrt(),
            pixels,
            led,
            bg,
            bbox: [x0, y0, x1, y1],
        })
    }
}

/// Sorted percentile of one channel.
fn percentile(sorted: &[u8], q: f64) -> u8 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn percentile_box(pix: &[[u8; 3]], q: f64) -> YuvBox {
    let mut b = YuvBox {
        min: [0; 3],
        max: [255; 3],
    };
    for k in 0..3 {
        let mut c: Vec<u8> = pix.iter().map(|p| p[k]).collect();
        c.sort_unstable();
        b.min[k] = percentile(&c, q);
        b.max[k] = percentile(&c, 1.0 - q);
    }
    b
}

fn union(a: &YuvBox, b: &YuvBox) -> YuvBox {
    let mut u = *a;
    for k in 0..3 {
        u.min[k] = a.min[k].min(b.min[k]);
        u.max[k] = a.max[k].max(b.max[k]);
    }
    u
}

fn inside(b: &YuvBox, p: [u8; 3]) -> bool {
    b.contains(p[0], p[1], p[2])
}

/// Distinct colours with their pixel counts.
type Hist = Vec<([u8; 3], u32)>;

fn hist_of(pix: impl Iterator<Item = [u8; 3]>) -> Hist {
    let mut m: HashMap<[u8; 3], u32> = HashMap::new();
    for p in pix {
        *m.entry(p).or_insert(0) += 1;
    }
    let mut v: Hist = m.into_iter().collect();
    v.sort_unstable();
    v
}

fn count_in(b: &YuvBox, h: &Hist) -> u64 {
    h.iter()
        .filter(|(c, _)| inside(b, *c))
        .map(|(_, n)| *n as u64)
        .sum()
}

/// Greedy shrink of `b` (see the module docs): moves a face inwards by the step that
/// removes the most negatives per positive lost, while each view's positives (`pos`:
/// per image the marker was pointed in, its histogram and how many must stay) keep at
/// least their count inside and the box still contains `floor` (when given).
fn shrink(mut b: YuvBox, pos: &[(Hist, u64)], neg: &Hist, floor: Option<&YuvBox>) -> YuvBox {
    let mut pos_in: Vec<Hist> = pos
        .iter()
        .map(|(h, _)| h.iter().copied().filter(|(c, _)| inside(&b, *c)).collect())
        .collect();
    let mut neg_in: Hist = neg
        .iter()
        .copied()
        .filter(|(c, _)| inside(&b, *c))
        .collect();
    loop {
        if neg_in.is_empty() {
            return b;
        }
        let npos: Vec<u64> = pos_in
            .iter()
            .map(|h| h.iter().map(|(_, n)| *n as u64).sum())
            .collect();
        // For each face (channel k, side s: 0 = min, 1 = max) and depth t ≥ 1: negatives
        // and positives with value within t − 1 of the face.
        let mut best: Option<(f64, usize, usize, u8)> = None;
        for k in 0..3 {
            let span = (b.max[k] - b.min[k]) as usize;
            if span == 0 {
                continue;
            }
            for s in 0..2 {
                let mut nn = vec![0u64; span + 1];
                let mut pp = vec![vec![0u64; span + 1]; pos_in.len()];
                let depth = |c: [u8; 3]| {
                    if s == 0 {
                        (c[k] - b.min[k]) as usize
                    } else {
                        (b.max[k] - c[k]) as usize
                    }
                };
                for (c, n) in &neg_in {
                    nn[depth(*c)] += *n as u64;
                }
                for (h, p) in pos_in.iter().zip(&mut pp) {
                    for (c, n) in h {
                        p[depth(*c)] += *n as u64;
                    }
                }
                let limit = match floor {
                    Some(f) => {
                        if s == 0 {
                            (f.min[k] - b.min[k]) as usize
                        } else {
                            (b.max[k] - f.max[k]) as usize
                        }
                    }
                    None => span,
                };
                let (mut cn, mut cp) = (0u64, vec![0u64; pos_in.len()]);
                for t in 0..limit.min(span) {
                    cn += nn[t];
                    for (c, p) in cp.iter_mut().zip(&pp) {
                        *c += p[t];
                    }
                    if (0..cp.len()).any(|v| npos[v] - cp[v] < pos[v].1) {
                        break;
                    }
                    if nn[t] == 0 {
                        continue;
                    }
                    let lost: u64 = cp.iter().sum();
                    let score = cn as f64 / (lost as f64 + 1.0);
                    if best.is_none_or(|(bs, ..)| score > bs) {
                        best = Some((score, k, s, (t + 1) as u8));
                    }
                }
            }
        }
        let Some((_, k, s, t)) = best else {
            return b;
        };
        if s == 0 {
            b.min[k] += t;
        } else {
            b.max[k] -= t;
        }
        for h in &mut pos_in {
            h.retain(|(c, _)| inside(&b, *c));
        }
        neg_in.retain(|(c, _)| inside(&b, *c));
    }
}

/// Moves each face outwards halfway to the nearest cluster (`min_cluster` pixels) of
/// negatives beyond it, never admitting a cluster's worth of new negatives in total.
fn widen(b: YuvBox, neg: &Hist, min_cluster: u64) -> YuvBox {
    let base = count_in(&b, neg);
    let mut steps = [[0u8; 2]; 3];
    for (k, step) in steps.iter_mut().enumerate() {
        for (s, st) in step.iter_mut().enumerate() {
            // Room to the end of the channel.
            let room = if s == 0 { b.min[k] } else { 255 - b.max[k] } as usize;
            if room == 0 {
                continue;
            }
            let mut at = vec![0u64; room + 1];
            for (c, n) in neg {
                let others = (0..3).all(|j| j == k || (b.min[j] <= c[j] && c[j] <= b.max[j]));
                if !others {
                    continue;
                }
                let d = if s == 0 {
                    (b.min[k] as i32 - c[k] as i32) as i64
                } else {
                    (c[k] as i32 - b.max[k] as i32) as i64
                };
                if d >= 1 {
                    at[d as usize] += *n as u64;
                }
            }
            // Gap: distance of the first value where a cluster's worth has accumulated.
            let mut acc = 0;
            let mut gap = None;
            for (d, n) in at.iter().enumerate().skip(1) {
                acc += n;
                if acc >= min_cluster {
                    gap = Some(d);
                    break;
                }
            }
            // Values 1..gap−1 are free; move halfway. With no cluster beyond, the end
            // of the channel is the nearest other colour.
            *st = (((gap.unwrap_or(room + 1)) - 1) / 2) as u8;
        }
    }
    // Apply together; corners can admit negatives no single face does, so halve all
    // steps until the total stays below a cluster.
    for _ in 0..9 {
        let mut w = b;
        for k in 0..3 {
            w.min[k] = b.min[k] - steps[k][0];
            w.max[k] = b.max[k] + steps[k][1];
        }
        if count_in(&w, neg) < base + min_cluster {
            return w;
        }
        for st in steps.iter_mut().flatten() {
            *st /= 2;
        }
    }
    b
}

/// Euclidean distance from `b` to the nearest `min_cluster` negatives outside it.
fn cluster_distance(b: &YuvBox, neg: &Hist, min_cluster: u64) -> Option<f64> {
    let mut d: Vec<(f64, u32)> = neg
        .iter()
        .filter(|(c, _)| !inside(b, *c))
        .map(|(c, n)| {
            let mut s = 0.0;
            for k in 0..3 {
                let e = if c[k] < b.min[k] {
                    (b.min[k] - c[k]) as f64
                } else if c[k] > b.max[k] {
                    (c[k] - b.max[k]) as f64
                } else {
                    0.0
                };
                s += e * e;
            }
            (s.sqrt(), *n)
        })
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut acc = 0u64;
    for (dist, n) in d {
        acc += n as u64;
        if acc >= min_cluster {
            return Some(dist);
        }
    }
    None
}

fn margin(b: &YuvBox, pos: &Hist, neg: &Hist, neg_total: u64, min_cluster: u64) -> BoxMargin {
    let npos: u64 = pos.iter().map(|(_, n)| *n as u64).sum();
    let admitted = count_in(b, neg);
    BoxMargin {
        marker_fraction: count_in(b, pos) as f64 / npos.max(1) as f64,
        admitted_pixels: admitted,
        admitted_fraction: admitted as f64 / neg_total.max(1) as f64,
        cluster_distance_dn: cluster_distance(b, neg, min_cluster),
    }
}

/// Learns the seed and grow boxes of each pointed marker from one RGB8 or YUYV image
/// (see the module docs). Results come in the order of `clicks`.
///
/// # Errors
/// [`LearnError::Image`] for a grey image or a bad buffer, [`LearnError::OutsideImage`],
/// [`LearnError::Dark`], [`LearnError::NotCompact`] and [`LearnError::SameBlob`] for a
/// bad point (naming its index in `clicks`), [`LearnError::Config`] for a config value
/// out of range.
pub fn learn_colours(
    image: &ImageView<'_>,
    clicks: &[Click],
    config: &LearnConfig,
) -> Result<Vec<LearnedMarker>, LearnError> {
    learn_colours_from(
        &[Teaching {
            image: *image,
            clicks,
        }],
        config,
    )
    .map_err(|e| match e {
        LearnError::InImage { source, .. } => *source,
        e => e,
    })
}

/// One image to learn from and the LEDs pointed at in it ([`learn_colours_from`]).
#[derive(Debug, Clone, Copy)]
pub struct Teaching<'a> {
    /// The image.
    pub image: ImageView<'a>,
    /// The LEDs pointed at in it (each marker at most once per image).
    pub clicks: &'a [Click],
}

/// [`learn_colours`] from several images at once (one per camera of a rig, say): each
/// image's balls are segmented on their own (steps 1–2), and each marker's boxes are
/// learned from its balls in every image it was pointed at in and against the negatives
/// of every image (steps 3–5 on the pixels of all of them), so that they hold in all.
/// Point at every LED an image shows: an unpointed ball is one of that image's
/// negatives. One [`LearnedMarker`] per click, in image then click order, with
/// [`LearnedMarker::image`] its image's index; the clicks of one marker share their
/// boxes and margins. Errors of one image come as [`LearnError::InImage`].
pub fn learn_colours_from(
    images: &[Teaching<'_>],
    config: &LearnConfig,
) -> Result<Vec<LearnedMarker>, LearnError> {
    if !(config.max_radius_px.is_finite() && config.max_radius_px >= 1.0) {
        return Err(LearnError::Config(format!(
            "max_radius_px = {}, expected a finite value >= 1",
            config.max_radius_px
        )));
    }
    for (name, v) in [
        ("seed_keep", config.seed_keep),
        ("grow_keep", config.grow_keep),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(LearnError::Config(format!(
                "{name} = {v}, expected a value in [0, 1]"
            )));
        }
    }
    let mut seen = Vec::with_capacity(images.len());
    for (i, t) in images.iter().enumerate() {
        let (img, balls) =
            balls_of(&t.image, t.clicks, config).map_err(|e| LearnError::InImage {
                image: i,
                source: Box::new(e),
            })?;
        // A marker's ball in an image is its view there: one click per marker (after
        // the image's own checks, so that two points on one ball say so).
        for (second, c) in t.clicks.iter().enumerate() {
            if let Some(first) = t.clicks[..second].iter().position(|p| p.marker == c.marker) {
                return Err(LearnError::InImage {
                    image: i,
                    source: Box::new(LearnError::SameMarker {
                        first,
                        second,
                        marker: c.marker,
                    }),
                });
            }
        }
        seen.push((img, balls));
    }
    let min_cluster = config.min_cluster_pixels.max(1) as u64;
    let sat = config.saturated_y;
    // Per image, per click: the pixels within 2 px of its ball (neither marker nor
    // negative: the edge).
    let near_of = |img: &Img, ball: &Ball| {
        let (w, h) = (img.w, img.h);
        let mut near = vec![false; w * h];
        for &i in &ball.pixels {
            let (px, py) = ((i % w) as i64, (i / w) as i64);
            for dy in -2..=2i64 {
                for dx in -2..=2i64 {
                    let (nx, ny) = (px + dx, py + dy);
                    if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                        near[ny as usize * w + nx as usize] = true;
                    }
                }
            }
        }
        near
    };
    let mut markers: Vec<usize> = images
        .iter()
        .flat_map(|t| t.clicks.iter().map(|c| c.marker))
        .collect();
    markers.sort_unstable();
    markers.dedup();
    // Per marker: its boxes and margins, learned from all its balls.
    let mut boxes = HashMap::new();
    for &marker in &markers {
        // This marker's ball in each image (if pointed there) and its edge mask.
        let views: Vec<View<'_>> = seen
            .iter()
            .zip(images)
            .map(|((img, balls), t)| {
                let ball = t
                    .clicks
                    .iter()
                    .position(|c| c.marker == marker)
                    .map(|k| (&balls[k], near_of(img, &balls[k])));
                (img, ball)
            })
            .collect();
        let neg = hist_of(views.iter().flat_map(|(img, b)| {
            let near = b.as_ref().map(|(_, n)| n);
            (0..img.w * img.h)
                .filter(move |&i| near.is_none_or(|n| !n[i]))
                .map(|i| img.yuv[i])
        }));
        let neg_total: u64 = neg.iter().map(|(_, n)| *n as u64).sum();
        // The detector's growth window around each ball: bounding box widened by its
        // radius + 2 px.
        let local_neg = hist_of(views.iter().flat_map(|(img, b)| {
            b.iter().flat_map(move |(ball, near)| {
                let (w, h) = (img.w, img.h);
                let m = (0.5
                    * (ball.bbox[2] - ball.bbox[0]).max(ball.bbox[3] - ball.bbox[1]) as f64
                    + 3.0)
                    .ceil() as usize;
                let (gx0, gy0) = (
                    ball.bbox[0].saturating_sub(m),
                    ball.bbox[1].saturating_sub(m),
                );
                let (gx1, gy1) = ((ball.bbox[2] + m).min(w - 1), (ball.bbox[3] + m).min(h - 1));
                (gy0..=gy1)
                    .flat_map(move |yy| (gx0..=gx1).map(move |xx| yy * w + xx))
                    .filter(move |&i| !near[i])
                    .map(move |i| img.yuv[i])
            })
        }));
        // Each view's core and ball pixels: the boxes start from the union of the views'
        // percentile boxes, and the shrink keeps each view's share of its own pixels.
        let parts: Vec<(Pixels, Pixels)> = views
            .iter()
            .filter_map(|(img, b)| {
                b.as_ref()
                    .map(|(ball, _)| core_and_ball(img, ball, sat, min_cluster))
            })
            .collect();
        let keep = |n: usize, f: f64| (n as f64 * f).ceil() as u64;
        let (Some(seed0), Some(grow_pct)) = (
            parts
                .iter()
                .map(|(c, _)| percentile_box(c, 0.01))
                .reduce(|a, b| union(&a, &b)),
            parts
                .iter()
                .map(|(_, p)| percentile_box(p, 0.005))
                .reduce(|a, b| union(&a, &b)),
        ) else {
            continue;
        };
        let core_pos: Vec<(Hist, u64)> = parts
            .iter()
            .map(|(c, _)| (hist_of(c.iter().copied()), keep(c.len(), config.seed_keep)))
            .collect();
        let ball_pos: Vec<(Hist, u64)> = parts
            .iter()
            .map(|(_, p)| (hist_of(p.iter().copied()), keep(p.len(), config.grow_keep)))
            .collect();
        let core_h = hist_of(parts.iter().flat_map(|(c, _)| c.iter().copied()));
        let ball_h = hist_of(parts.iter().flat_map(|(_, p)| p.iter().copied()));

        let seed = shrink(seed0, &core_pos, &neg, None);
        let seed = widen(seed, &neg, min_cluster);
        let grow0 = union(&grow_pct, &seed);
        let grow = shrink(grow0, &ball_pos, &local_neg, Some(&seed));
        let grow = union(&widen(grow, &local_neg, min_cluster), &seed);
        let seed_margin = margin(&seed, &core_h, &neg, neg_total, min_cluster);
        let grow_margin = margin(&grow, &ball_h, &neg, neg_total, min_cluster);
        boxes.insert(marker, (seed, grow, seed_margin, grow_margin));
    }
    let mut out = Vec::new();
    for (image, ((_, balls), t)) in seen.iter().zip(images).enumerate() {
        for (c, ball) in t.clicks.iter().zip(balls) {
            let Some(&(seed, grow, seed_margin, grow_margin)) = boxes.get(&c.marker) else {
                continue;
            };
            out.push(LearnedMarker {
                marker: c.marker,
                image,
                seed,
                grow,
                pixels: ball.pixels.len() as u32,
                center_px: [ball.cu, ball.cv],
                radius_px: ball.r,
                led_yuv: ball.led,
                background_yuv: ball.bg,
                seed_margin,
                grow_margin,
            });
        }
    }
    Ok(out)
}

/// One image as [`learn_colours_from`] sees a marker: its pixels and the marker's ball
/// there with the ball's edge mask (`None`: not pointed at in it).
type View<'a> = (&'a Img, Option<(&'a Ball, Vec<bool>)>);

/// Colours of pixels, YUV.
type Pixels = Vec<[u8; 3]>;

/// A ball's pixels for its boxes: the *core* (unsaturated, coverage ≥ ¾ on the line
/// background → LED; all unsaturated ones when that leaves fewer than `min_cluster`)
/// and the whole ball's unsaturated pixels; a fully saturated ball gives its pixels
/// (white) for both.
fn core_and_ball(img: &Img, ball: &Ball, sat: u8, min_cluster: u64) -> (Pixels, Pixels) {
    let bgf = [ball.bg[0] as f64, ball.bg[1] as f64, ball.bg[2] as f64];
    let dir = [
        ball.led[0] as f64 - bgf[0],
        ball.led[1] as f64 - bgf[1],
        ball.led[2] as f64 - bgf[2],
    ];
    let inv = 1.0 / dir.iter().map(|d| d * d).sum::<f64>().max(1.0);
    let unsat: Vec<[u8; 3]> = ball
        .pixels
        .iter()
        .map(|&i| img.yuv[i])
        .filter(|p| p[0] < sat)
        .collect();
    let mut core: Vec<[u8; 3]> = unsat
        .iter()
        .copied()
        .filter(|p| coverage(*p, bgf, dir, inv) >= 0.75)
        .collect();
    if (core.len() as u64) < min_cluster {
        core = unsat.clone();
    }
    let mut ball_pix = unsat;
    if core.is_empty() {
        // A fully saturated ball: only white is left to seed it.
        core = ball.pixels.iter().map(|&i| img.yuv[i]).collect();
        ball_pix = core.clone();
    }
    (core, ball_pix)
}

/// Steps 1–2 of [`learn_colours`] on one image: its pixels in YUV and the segmented
/// ball of each click, in click order.
fn balls_of(
    image: &ImageView<'_>,
    clicks: &[Click],
    config: &LearnConfig,
) -> Result<(Img, Vec<Ball>), LearnError> {
    let img = to_img(image)?;
    let (w, h) = (img.w, img.h);
    let mut bright = img.bright.clone();
    let median_bright = median_u8(&mut bright);
    let global_bg = median_yuv(img.yuv.iter().copied()).unwrap_or([128; 3]);
    let mut seg = Segmenter {
        img: &img,
        cfg: *config,
        seen: vec![0; w * h],
        gen_: 0,
        stack: Vec::new(),
    };

    // 1–2: LED colour and a first segmentation of every ball against the image median.
    let mut balls = Vec::with_capacity(clicks.len());
    let mut starts = Vec::with_capacity(clicks.len());
    for (index, c) in clicks.iter().enumerate() {
        let outside = || LearnError::OutsideImage {
            index,
            u: c.u,
            v: c.v,
            width: w as u32,
            height: h as u32,
        };
        if !(c.u.is_finite() && c.v.is_finite()) {
            return Err(outside());
        }
        let (x, y) = (c.u.round(), c.v.round());
        if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
            return Err(outside());
        }
        let (x, y) = (x as usize, y as usize);
        let win5 = |r: usize| {
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
            (y0..=y1).flat_map(move |yy| (x0..=x1).map(move |xx| yy * w + xx))
        };
        let mut b5: Vec<u8> = win5(2).map(|i| img.bright[i]).collect();
        let value = median_u8(&mut b5);
        if value <= median_bright {
            return Err(LearnError::Dark {
                index,
                u: c.u,
                v: c.v,
                value,
                median: median_bright,
            });
        }
        let (win, reach) = seg.window(x, y);
        let not_compact = || LearnError::NotCompact {
            index,
            u: c.u,
            v: c.v,
            reach_px: reach,
            max_radius_px: config.max_radius_px,
        };
        let sat = config.saturated_y;
        let led = if img.yuv[y * w + x][0] >= sat {
            let (core, escaped) = seg.fill(&[y * w + x], win, |j| img.yuv[j][0] >= sat);
            if escaped {
                return Err(not_compact());
            }
            // The unsaturated pixels within 2 px of the core.
            let mut ring = Vec::new();
            let g = seg.next_gen();
            for &i in &core {
                seg.seen[i] = g;
            }
            for &i in &core {
                let (px, py) = ((i % w) as i64, (i / w) as i64);
                for dy in -2..=2i64 {
                    for dx in -2..=2i64 {
                        let (nx, ny) = (px + dx, py + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let j = ny as usize * w + nx as usize;
                        if seg.seen[j] != g && img.yuv[j][0] < sat {
                            seg.seen[j] = g;
                            ring.push(img.yuv[j]);
                        }
                    }
                }
            }
            median_yuv(ring.into_iter()).unwrap_or(img.yuv[y * w + x])
        } else {
            median_yuv(win5(2).map(|i| img.yuv[i])).unwrap_or(img.yuv[y * w + x])
        };
        let ball = seg.segment(x, y, led, global_bg).ok_or_else(not_compact)?;
        balls.push(ball);
        starts.push((x, y));
    }

    // Refine the background: the ring [2r, 3r] around each ball, outside every ball.
    let mut any_ball = vec![false; w * h];
    for b in &balls {
        for &i in &b.pixels {
            any_ball[i] = true;
        }
    }
    for (index, ball) in balls.iter_mut().enumerate() {
        let (r_in, r_out) = (2.0 * ball.r.max(1.0), 3.0 * ball.r.max(1.0) + 1.0);
        let (x0, x1) = (
            (ball.cu - r_out).floor().max(0.0) as usize,
            ((ball.cu + r_out).ceil() as usize).min(w - 1),
        );
        let (y0, y1) = (
            (ball.cv - r_out).floor().max(0.0) as usize,
            ((ball.cv + r_out).ceil() as usize).min(h - 1),
        );
        let mut ring = Vec::new();
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                let d = (xx as f64 - ball.cu).hypot(yy as f64 - ball.cv);
                if d >= r_in && d <= r_out && !any_ball[yy * w + xx] {
                    ring.push(img.yuv[yy * w + xx]);
                }
            }
        }
        if let Some(bg) = median_yuv(ring.into_iter()) {
            let (x, y) = starts[index];
            if let Some(b) = seg.segment(x, y, ball.led, bg) {
                *ball = b;
            }
        }
    }

    // Two points on one blob.
    let mut owner = vec![usize::MAX; w * h];
    for (index, ball) in balls.iter().enumerate() {
        for &i in &ball.pixels {
            if owner[i] != usize::MAX {
                return Err(LearnError::SameBlob {
                    first: owner[i],
                    second: index,
                });
            }
            owner[i] = index;
        }
    }

    drop(seg);
    Ok((img, balls))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    /// A dark 64×48 image with a red and a green disc of radius 6 (hard edges, a
    /// saturated white core in the red one) and a dim red square.
    fn scene() -> Vec<u8> {
        scene_in([250, 60, 50], [50, 240, 60], [120, 30, 30])
    }

    /// [`scene`] with the balls' colours `red` and `green` and the square's `square`
    /// (another camera's, another object).
    fn scene_in(red: [u8; 3], green: [u8; 3], square: [u8; 3]) -> Vec<u8> {
        let (w, h) = (64usize, 48usize);
        let mut px = vec![20u8; w * h * 3];
        let mut put = |x: usize, y: usize, c: [u8; 3]| {
            px[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        };
        for y in 0..h {
            for x in 0..w {
                let d1 = (x as f64 - 15.0).hypot(y as f64 - 20.0);
                let d2 = (x as f64 - 45.0).hypot(y as f64 - 20.0);
                if d1 <= 2.0 {
                    put(x, y, [255, 255, 255]);
                } else if d1 <= 6.0 {
                    put(x, y, red);
                }
                if d2 <= 6.0 {
                    put(x, y, green);
                }
                if (28..36).contains(&x) && (38..46).contains(&y) {
                    put(x, y, square);
                }
            }
        }
        px
    }

    /// A click at the red ball (marker 0) and one at the green ball (marker 1).
    fn ball_clicks() -> [Click; 2] {
        [(0, 15.0), (1, 45.0)].map(|(marker, u)| Click { marker, u, v: 20.0 })
    }

    fn view(px: &[u8]) -> ImageView<'_> {
        ImageView {
            width: 64,
            height: 48,
            format: PixelFormat::Rgb8,
            data: px,
        }
    }

    #[test]
    fn boxes_learned_from_two_cameras_hold_in_both() {
        // Given the scene in two cameras whose colours differ (the second renders the red
        // ball oranger and the green one bluer) and which see different things (the
        // second a red square much nearer the ball's colour than the first's), a ball
        // pointed at in each,
        let (red_b, green_b, square_b) = ([245, 100, 60], [40, 225, 120], [225, 50, 45]);
        let (pa, pb) = (scene(), scene_in(red_b, green_b, square_b));
        let clicks = ball_clicks();
        let cfg = LearnConfig::default();
        let has = |b: &YuvBox, [r, g, bl]: [u8; 3]| {
            let c = yuv_from_rgb_fixed(r, g, bl);
            b.contains(c[0], c[1], c[2])
        };
        // the red box learned in the first camera alone takes the second camera's square
        // for the ball,
        let alone = learn_colours(&view(&pa), &clicks, &cfg).unwrap();
        assert!(has(&alone[0].seed, square_b));
        // and learned from both at once, holds both cameras' balls and neither's rest.
        let learn_both = |ca: &[Click], cb: &[Click]| {
            let teach = [
                Teaching {
                    image: view(&pa),
                    clicks: ca,
                },
                Teaching {
                    image: view(&pb),
                    clicks: cb,
                },
            ];
            learn_colours_from(&teach, &cfg)
        };
        let both = learn_both(&clicks, &clicks).unwrap();
        let order: Vec<(usize, usize)> = both.iter().map(|l| (l.image, l.marker)).collect();
        assert_eq!(order, [(0, 0), (0, 1), (1, 0), (1, 1)]);
        for (a, b) in [(0, 2), (1, 3)] {
            assert_eq!((both[a].seed, both[a].grow), (both[b].seed, both[b].grow));
        }
        let (red, green) = (&both[0], &both[1]);
        for (col, in_red, in_green) in [
            ([250, 60, 50], true, false),
            (red_b, true, false),
            ([50, 240, 60], false, true),
            (green_b, false, true),
            ([120, 30, 30], false, false),
            (square_b, false, false),
            ([20, 20, 20], false, false),
        ] {
            assert_eq!(has(&red.seed, col), in_red, "red seed box, {col:?}");
            assert_eq!(has(&green.seed, col), in_green, "green seed box, {col:?}");
            assert!(!in_red || has(&red.grow, col), "red grow box, {col:?}");
            assert!(
                !in_green || has(&green.grow, col),
                "green grow box, {col:?}"
            );
        }
        // An error in one image names it.
        let far = [Click {
            marker: 0,
            u: 99.0,
            v: 20.0,
        }];
        let err = learn_both(&clicks, &far).unwrap_err();
        assert!(
            matches!(&err, LearnError::InImage { image: 1, source } if matches!(**source, LearnError::OutsideImage { index: 0, .. })),
            "{err}"
        );
        assert!(err.to_string().starts_with("image 1: point 0"), "{err}");
        // One marker pointed at twice in one image (its ball and the square) is refused:
        // its ball there is its view.
        let twice = [
            clicks[0],
            clicks[1],
            Click {
                u: 31.0,
                v: 41.0,
                ..clicks[0]
            },
        ];
        let err = learn_colours(&view(&pa), &twice, &cfg).unwrap_err();
        assert_eq!(
            err,
            LearnError::SameMarker {
                first: 0,
                second: 2,
                marker: 0
            }
        );
    }

    #[test]
    fn learns_boxes_that_admit_the_ball_and_not_the_rest() {
        let px = scene();
        let clicks = ball_clicks();
        let out = learn_colours(&view(&px), &clicks, &LearnConfig::default()).unwrap();
        assert_eq!(out.len(), 2);
        let red = yuv_from_rgb_fixed(250, 60, 50);
        let green = yuv_from_rgb_fixed(50, 240, 60);
        let dim = yuv_from_rgb_fixed(120, 30, 30);
        let bg = yuv_from_rgb_fixed(20, 20, 20);
        let has = |b: &YuvBox, c: [u8; 3]| b.contains(c[0], c[1], c[2]);
        assert!(has(&out[0].seed, red) && has(&out[0].grow, red));
        assert!(!has(&out[0].seed, green) && !has(&out[0].seed, bg));
        assert!(!has(&out[0].seed, dim), "{:?} admits {dim:?}", out[0].seed);
        assert!(has(&out[1].seed, green) && !has(&out[1].seed, red));
        for m in &out {
            assert!(m.grow.contains_box(&m.seed));
            assert_eq!(m.seed_margin.admitted_pixels, 0);
        }
        // Whole discs of radius 6 (113 pixel centres inside), white core included.
        assert!((out[0].pixels as i64 - 113).abs() <= 8, "{}", out[0].pixels);
        assert!((out[0].center_px[0] - 15.0).abs() < 0.2);
    }

    #[test]
    fn bad_points_are_errors() {
        let px = scene();
        let cfg = LearnConfig::default();
        let at = |u, v| Click { marker: 0, u, v };
        assert!(matches!(
            learn_colours(&view(&px), &[at(64.0, 3.0)], &cfg),
            Err(LearnError::OutsideImage { index: 0, .. })
        ));
        assert!(matches!(
            learn_colours(&view(&px), &[at(5.0, 5.0)], &cfg),
            Err(LearnError::Dark { index: 0, .. })
        ));
        assert!(matches!(
            learn_colours(&view(&px), &[at(15.0, 20.0), at(17.0, 22.0)], &cfg),
            Err(LearnError::SameBlob {
                first: 0,
                second: 1
            })
        ));
    }
}
