//! Occlusion recovery (paper §III-A, Fig. 5): close the marker's mask, take its edge
//! pixels, fit a circle (Kåsa algebraic, then Gauss–Newton geometric) while discarding
//! edge pixels on the occluder's boundary.

use crate::cc::{Labeller, Run};
use crate::refine::{Src, median};
use nalgebra::{Matrix3, Vector3};

/// Tuning of the circle fit (copied from the detector configuration).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FitParams {
    pub closing_radius: usize,
    pub min_inlier_fraction: f64,
    pub max_rms_px: f64,
    pub min_arc_rad: f64,
}

/// Reusable buffers.
#[derive(Debug, Default)]
pub(crate) struct RecoveryScratch {
    mask: Vec<u8>,
    tmp: Vec<u8>,
    pts: Vec<(f64, f64)>,
    edge: Vec<(usize, usize, u8)>,
    inner: Vec<f64>,
    outer: Vec<f64>,
    inlier: Vec<bool>,
    angles: Vec<f64>,
    res: Vec<f64>,
    row_mask: Vec<u16>,
    blob: Vec<u8>,
    dist: Vec<u16>,
}

impl RecoveryScratch {
    /// The edge points the fit runs on (test access).
    #[cfg(test)]
    pub fn pts_mut(&mut self) -> &mut Vec<(f64, f64)> {
        &mut self.pts
    }
}

/// A fitted circle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CircleFit {
    pub cu: f64,
    pub cv: f64,
    pub r: f64,
}

/// Fits the marker's circle to the blob made of `runs` (bounding box `bbox` =
/// `(x_min, x_max, y_min, y_max)`) in an image of `width × height`.
///
/// Occluder handling: an occluder only removes pixels, so its boundary lies *inside* the
/// true circle. Starting from the fit to all edge pixels, points whose signed residual
/// `|p − c| − r` is below `−max(1 px, 2.5σ)` are dropped as occluder boundary (and points
/// beyond `+max(1.5 px, 3σ)` as outliers, σ = 1.4826·MAD), the circle is refitted, and
/// this repeats until the inlier set is stable. The image border is never an edge:
/// outside the image counts as "unknown", so a marker cut by the border is fitted only to
/// its real outline.
///
/// Returns `None` when the fit is not a credible circle: fewer than half of the edge
/// pixels on it, RMS residual above `max_rms_px`, or inliers spanning less than
/// `min_arc_rad` of arc (a rectangle's corners, a straight streak).
pub(crate) fn recover<'r>(
    runs: impl Iterator<Item = &'r Run>,
    bbox: (u32, u32, u32, u32),
    src: &Src<'_>,
    p: &FitParams,
    s: &mut RecoveryScratch,
) -> Option<CircleFit> {
    let (width, height) = (src.width, src.height);
    let pad = p.closing_radius + 2;
    let (bx0, bx1, by0, by1) = (
        bbox.0 as usize,
        bbox.1 as usize,
        bbox.2 as usize,
        bbox.3 as usize,
    );
    let x0 = bx0.saturating_sub(pad);
    let y0 = by0.saturating_sub(pad);
    let x1 = (bx1 + pad).min(width - 1);
    let y1 = (by1 + pad).min(height - 1);
    let (ww, wh) = (x1 - x0 + 1, y1 - y0 + 1);
    // Which window sides are image borders (beyond them: unknown, treated as set).
    let border = rasterise(runs, (x0, y0, x1, y1), (width, height), &mut s.mask);
    for _ in 0..p.closing_radius {
        morph(&s.mask, &mut s.tmp, ww, wh, true, border);
        std::mem::swap(&mut s.mask, &mut s.tmp);
    }
    for _ in 0..p.closing_radius {
        morph(&s.mask, &mut s.tmp, ww, wh, false, border);
        std::mem::swap(&mut s.mask, &mut s.tmp);
    }
    // Edge pixels: set pixels with a 4-neighbour that is unset (inside the image).
    s.pts.clear();
    s.edge.clear();
    s.outer.clear();
    s.inner.clear();
    let at = |i: isize, j: isize| -> Option<bool> {
        // None: outside the image (unknown); Some(set) otherwise.
        if i < 0 {
            return if border.left { None } else { Some(false) };
        }
        if j < 0 {
            return if border.top { None } else { Some(false) };
        }
        if i >= ww as isize {
            return if border.right { None } else { Some(false) };
        }
        if j >= wh as isize {
            return if border.bottom { None } else { Some(false) };
        }
        Some(s.mask[j as usize * ww + i as usize] != 0)
    };
    const DIRS: [(isize, isize); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];
    for j in 0..wh {
        for i in 0..ww {
            if s.mask[j * ww + i] == 0 {
                continue;
            }
            let mut dirs = 0u8;
            for (d, &(di, dj)) in DIRS.iter().enumerate() {
                if at(i as isize + di, j as isize + dj) == Some(false) {
                    dirs |= 1 << d;
                }
            }
            let (x, y) = (x0 + i, y0 + j);
            if dirs == 0 {
                s.inner.push(src.luma(x, y));
            } else {
                s.edge.push((x, y, dirs));
                for (d, &(di, dj)) in DIRS.iter().enumerate() {
                    if dirs & (1 << d) != 0 {
                        let (qx, qy) = ((x as isize + di) as usize, (y as isize + dj) as usize);
                        s.outer.push(src.luma(qx, qy));
                    }
                }
            }
        }
    }
    // Sub-pixel edge points: along each outward direction, where luma crosses halfway
    // between the marker's plateau (median of interior pixels) and what lies outside
    // (median of the outer neighbours). Luma is linear in coverage, so this is the
    // coverage-½ point, i.e. the disc's outline, to a small fraction of a pixel.
    let plateau = median(&mut s.inner);
    let outside = median(&mut s.outer);
    let level = match (plateau, outside) {
        (Some(m), Some(b)) if m > b + 1.0 => Some(0.5 * (m + b)),
        _ => None,
    };
    for &(x, y, dirs) in &s.edge {
        let (mut sx, mut sy, mut k) = (0.0, 0.0, 0.0);
        let yp = src.luma(x, y);
        for (d, &(di, dj)) in DIRS.iter().enumerate() {
            if dirs & (1 << d) == 0 {
                continue;
            }
            // March outwards (up to MAX_MARCH px) to the first pixel below the level: the
            // mask can end inside the luma edge when the colour box is tighter than the
            // halfway level (or, in YUYV, where chroma is interpolated).
            let t = match level {
                Some(l) => {
                    let mut t = 0.0;
                    let mut prev = yp;
                    for step in 1..=MAX_MARCH {
                        let (qx, qy) = (x as isize + di * step, y as isize + dj * step);
                        if qx < 0 || qy < 0 || qx >= width as isize || qy >= height as isize {
                            t = (step - 1) as f64;
                            break;
                        }
                        let yq = src.luma(qx as usize, qy as usize);
                        if yq < l {
                            t = (step - 1) as f64
                                + if prev > yq {
                                    ((prev - l) / (prev - yq)).clamp(0.0, 1.0)
                                } else {
                                    0.5
                                };
                            break;
                        }
                        prev = yq;
                        t = step as f64;
                    }
                    t
                }
                None => 0.0,
            };
            sx += x as f64 + t * di as f64;
            sy += y as f64 + t * dj as f64;
            k += 1.0;
        }
        s.pts.push((sx / k, sy / k));
    }
    fit_robust(p, s)
}

/// Morphological opening of the blob made of `runs` (bounding box `bbox` =
/// `(x_min, x_max, y_min, y_max)`) by a square of half-size `rho`: erosion then dilation
/// (by chessboard distance transforms). What survives is the union of the squares of side `2 rho + 1`
/// that fit in the blob, so a ball of radius `r > rho` keeps its outline (its edge
/// pixels move in by at most `rho² / 2r`, ≤ 0.3 px for `rho = r / 4` at `r ≤ 30`) while
/// a glow streak or a touching object thinner than `2 rho + 1` comes off. Outside the
/// image counts as blob (a ball cut by the image border is not eroded from there). The
/// result, a subset of the blob, is labelled into `out` with class bit `class`.
///
/// Returns whether something was cut off that reaches farther than `2 rho` (Chebyshev)
/// from what is left: an attachment longer than the square is wide. An opening also
/// trims a polygon's corners, by at most `rho √2` for corners of 90° or more; those are
/// no attachment.
pub(crate) fn open_blob<'r>(
    runs: impl Iterator<Item = &'r Run>,
    bbox: (u32, u32, u32, u32),
    (width, height): (usize, usize),
    rho: usize,
    class: u8,
    s: &mut RecoveryScratch,
    out: &mut Labeller,
) -> bool {
    let (x0, x1, y0, y1) = (
        bbox.0 as usize,
        (bbox.1 as usize).min(width - 1),
        bbox.2 as usize,
        (bbox.3 as usize).min(height - 1),
    );
    let (ww, wh) = (x1 + 1 - x0, y1 + 1 - y0);
    let border = rasterise(runs, (x0, y0, x1, y1), (width, height), &mut s.blob);
    s.mask.resize(s.blob.len(), 0);
    // Erosion: the pixels farther than rho from every unset pixel (beyond a window side
    // inside the image: unset; beyond the image border: set). Then dilation: the pixels
    // within rho of an eroded one.
    let none = Borders {
        left: false,
        right: false,
        top: false,
        bottom: false,
    };
    let inside = Borders {
        left: !border.left,
        right: !border.right,
        top: !border.top,
        bottom: !border.bottom,
    };
    let rho16 = u16::try_from(rho).unwrap_or(u16::MAX / 4);
    chessboard_dt(&s.blob, false, (ww, wh), inside, &mut s.dist);
    for (m, &d) in s.mask.iter_mut().zip(&s.dist) {
        *m = u8::from(d > rho16);
    }
    chessboard_dt(&s.mask, true, (ww, wh), none, &mut s.dist);
    for ((m, &d), &b) in s.mask.iter_mut().zip(&s.dist).zip(&s.blob) {
        *m = u8::from(d <= rho16 && b != 0);
    }
    // What came off and lies farther than 2 rho from what is left.
    chessboard_dt(&s.mask, true, (ww, wh), none, &mut s.dist);
    let attached = s
        .blob
        .iter()
        .zip(&s.dist)
        .any(|(&b, &d)| b != 0 && d > 2 * rho16);
    out.label_window(
        (x0, y0),
        ww,
        &s.mask,
        |c| c != 0,
        1u16 << class,
        &mut s.row_mask,
    );
    attached
}

/// Chessboard (Chebyshev) distance of every pixel of a `w × h` window to the nearest
/// pixel whose mask value is set (`target`) or unset, saturating at `u16::MAX`; beyond
/// each window side marked in `beyond` lies target, elsewhere none. Two raster passes
/// (exact for the chessboard metric).
fn chessboard_dt(
    mask: &[u8],
    target: bool,
    (w, h): (usize, usize),
    beyond: Borders,
    d: &mut Vec<u16>,
) {
    const FAR: u16 = u16::MAX;
    d.clear();
    d.resize(w * h, FAR);
    let at = |d: &[u16], i: isize, j: isize| -> u16 {
        if i < 0 || j < 0 || i >= w as isize || j >= h as isize {
            let t = (i < 0 && beyond.left)
                || (j < 0 && beyond.top)
                || (i >= w as isize && beyond.right)
                || (j >= h as isize && beyond.bottom);
            if t { 0 } else { FAR }
        } else {
            d[j as usize * w + i as usize]
        }
    };
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            if (mask[k] != 0) == target {
                d[k] = 0;
                continue;
            }
            let (i, j) = (i as isize, j as isize);
            let m = at(d, i - 1, j)
                .min(at(d, i - 1, j - 1))
                .min(at(d, i, j - 1))
                .min(at(d, i + 1, j - 1));
            d[k] = m.saturating_add(1);
        }
    }
    for j in (0..h).rev() {
        for i in (0..w).rev() {
            let k = j * w + i;
            let (ii, jj) = (i as isize, j as isize);
            let m = at(d, ii + 1, jj)
                .min(at(d, ii + 1, jj + 1))
                .min(at(d, ii, jj + 1))
                .min(at(d, ii - 1, jj + 1));
            d[k] = d[k].min(m.saturating_add(1));
        }
    }
}

/// Paints `runs` into `mask`, the window `x0..=x1 × y0..=y1` of a `width × height`
/// image (1 set, 0 unset); returns which window sides are image borders.
fn rasterise<'r>(
    runs: impl Iterator<Item = &'r Run>,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    (width, height): (usize, usize),
    mask: &mut Vec<u8>,
) -> Borders {
    let ww = x1 + 1 - x0;
    mask.clear();
    mask.resize(ww * (y1 + 1 - y0), 0);
    for r in runs {
        let row = (r.y as usize - y0) * ww;
        mask[row + r.x0 as usize - x0..=row + r.x1 as usize - x0].fill(1);
    }
    Borders {
        left: x0 == 0,
        right: x1 == width - 1,
        top: y0 == 0,
        bottom: y1 == height - 1,
    }
}

#[derive(Debug, Clone, Copy)]
struct Borders {
    left: bool,
    right: bool,
    top: bool,
    bottom: bool,
}

/// 3×3 dilation (`dilate`) or erosion of a binary window.
fn morph(src: &[u8], dst: &mut Vec<u8>, w: usize, h: usize, dilate: bool, b: Borders) {
    dst.clear();
    dst.resize(w * h, 0);
    for j in 0..h {
        for i in 0..w {
            let mut any = false;
            let mut all = true;
            for dj in -1isize..=1 {
                for di in -1isize..=1 {
                    let (ii, jj) = (i as isize + di, j as isize + dj);
                    let v = if ii < 0 {
                        b.left
                    } else if jj < 0 {
                        b.top
                    } else if ii >= w as isize {
                        b.right
                    } else if jj >= h as isize {
                        b.bottom
                    } else {
                        src[jj as usize * w + ii as usize] != 0
                    };
                    any |= v;
                    all &= v;
                }
            }
            dst[j * w + i] = u8::from(if dilate { any } else { all });
        }
    }
}

/// The robust fit on `s.pts` described at [`recover`]: a deterministic RANSAC over
/// point triples spread around the outline (circumcircle of points `i`, `i + n·s`,
/// `i + 2n·s` in angular order, s ∈ {1/3, 1/4, 1/6}), keeping the circle with the most
/// edge pixels within `INLIER_BAND_PX`; then Kåsa + Gauss–Newton on its inliers,
/// re-selecting inliers three times. A straight occluder cut is a chord: its points
/// never lie on a circle through the arc, so they drop out.
pub(crate) fn fit_robust(p: &FitParams, s: &mut RecoveryScratch) -> Option<CircleFit> {
    let n = s.pts.len();
    if n < 8 {
        return None;
    }
    // Angular order around the centroid.
    let (mx, my) = s.pts.iter().fold((0.0, 0.0), |a, &(x, y)| {
        (a.0 + x / n as f64, a.1 + y / n as f64)
    });
    s.pts.sort_by(|a, b| {
        (a.1 - my)
            .atan2(a.0 - mx)
            .total_cmp(&(b.1 - my).atan2(b.0 - mx))
    });
    let mut best: Option<(usize, f64, CircleFit)> = None;
    for div in [3usize, 4, 6] {
        let step = (n / div).max(1);
        for i in 0..n {
            let (a, b, c) = (s.pts[i], s.pts[(i + step) % n], s.pts[(i + 2 * step) % n]);
            let Some(circ) = circumcircle(a, b, c) else {
                continue;
            };
            let (mut k, mut sum) = (0usize, 0.0);
            for &(x, y) in &s.pts {
                let e = ((x - circ.cu).hypot(y - circ.cv) - circ.r).abs();
                if e <= INLIER_BAND_PX {
                    k += 1;
                    sum += e;
                }
            }
            let better = match &best {
                None => true,
                Some((bk, bs, _)) => k > *bk || (k == *bk && sum < *bs),
            };
            if better {
                best = Some((k, sum, circ));
            }
        }
    }
    let (_, _, mut c) = best?;
    let mut band = INLIER_BAND_PX;
    for _ in 0..3 {
        s.inlier.clear();
        s.inlier.extend(
            s.pts
                .iter()
                .map(|&(x, y)| ((x - c.cu).hypot(y - c.cv) - c.r).abs() <= band),
        );
        exclude_straight_cut(&s.pts, &mut s.inlier, c);
        if s.inlier.iter().filter(|&&b| b).count() < 8 {
            return None;
        }
        c = geometric(&s.pts, &s.inlier, kasa(&s.pts, &s.inlier)?)?;
        s.res.clear();
        s.res.extend(
            s.pts
                .iter()
                .zip(&s.inlier)
                .filter(|p| *p.1)
                .map(|(&(x, y), _)| ((x - c.cu).hypot(y - c.cv) - c.r).abs()),
        );
        band = (3.0 * 1.4826 * median(&mut s.res)?).clamp(0.75, INLIER_BAND_PX);
    }
    // Acceptance.
    let (mut k, mut ss) = (0usize, 0.0);
    s.angles.clear();
    for (&(x, y), &inl) in s.pts.iter().zip(&s.inlier) {
        if inl {
            let e = (x - c.cu).hypot(y - c.cv) - c.r;
            ss += e * e;
            k += 1;
            s.angles.push((y - c.cv).atan2(x - c.cu));
        }
    }
    let rms = (ss / k.max(1) as f64).sqrt();
    if (k as f64) < p.min_inlier_fraction * n as f64 || rms > p.max_rms_px {
        return None;
    }
    s.angles.sort_by(|a, b| a.total_cmp(b));
    let mut max_gap = 0.0f64;
    for w in s.angles.windows(2) {
        max_gap = max_gap.max(w[1] - w[0]);
    }
    if let (Some(first), Some(last)) = (s.angles.first(), s.angles.last()) {
        max_gap = max_gap.max(first + std::f64::consts::TAU - last);
    }
    if std::f64::consts::TAU - max_gap < p.min_arc_rad {
        return None;
    }
    Some(c)
}

/// The occluder's boundary: when the edge points *inside* the circle (off the band)
/// lie on one straight line (PCA line fit, RMS ≤ `CUT_RMS_PX`), every point within
/// `CUT_BAND_PX` of that line and between its ends is dropped too — near the ends of the
/// cut the chord meets the circle, and those points would otherwise pass the band and
/// pull the centre towards the occluder.
fn exclude_straight_cut(pts: &[(f64, f64)], inlier: &mut [bool], c: CircleFit) {
    let (mut n, mut mx, mut my) = (0.0, 0.0, 0.0);
    let inside = |&(x, y): &(f64, f64)| (x - c.cu).hypot(y - c.cv) < c.r;
    for (p, &inl) in pts.iter().zip(inlier.iter()) {
        if !inl && inside(p) {
            n += 1.0;
            mx += p.0;
            my += p.1;
        }
    }
    if n < 4.0 {
        return;
    }
    mx /= n;
    my /= n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (p, &inl) in pts.iter().zip(inlier.iter()) {
        if !inl && inside(p) {
            let (dx, dy) = (p.0 - mx, p.1 - my);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
    }
    // Principal direction (dx, dy) and its normal.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (dir_x, dir_y) = (theta.cos(), theta.sin());
    let (mut ss, mut t_lo, mut t_hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for (p, &inl) in pts.iter().zip(inlier.iter()) {
        if !inl && inside(p) {
            let (dx, dy) = (p.0 - mx, p.1 - my);
            let d = -dir_y * dx + dir_x * dy;
            let t = dir_x * dx + dir_y * dy;
            ss += d * d;
            t_lo = t_lo.min(t);
            t_hi = t_hi.max(t);
        }
    }
    if (ss / n).sqrt() > CUT_RMS_PX {
        return;
    }
    for (p, inl) in pts.iter().zip(inlier.iter_mut()) {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        let d = -dir_y * dx + dir_x * dy;
        let t = dir_x * dx + dir_y * dy;
        if d.abs() <= CUT_BAND_PX && t >= t_lo - CUT_BAND_PX - 1.0 && t <= t_hi + CUT_BAND_PX + 1.0
        {
            *inl = false;
        }
    }
}

/// Farthest an edge point is searched beyond its mask pixel, px.
const MAX_MARCH: isize = 2;

/// Largest RMS distance of the off-circle points from their line for a straight cut, px.
const CUT_RMS_PX: f64 = 0.75;
/// Points this close to a straight cut's line belong to the occluder's boundary, px.
const CUT_BAND_PX: f64 = 0.75;

/// Half-width of the band around a candidate circle within which an edge pixel counts as
/// on it, px: boundary-pixel centres of a digitised disc lie within ±½ px of the circle
/// through their mean radius (±0.7 px on diagonals), plus noise.
const INLIER_BAND_PX: f64 = 1.0;

/// The circle through three points (`None` when they are (nearly) collinear).
pub(crate) fn circumcircle(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> Option<CircleFit> {
    let (bx, by) = (b.0 - a.0, b.1 - a.1);
    let (cx, cy) = (c.0 - a.0, c.1 - a.1);
    let d = 2.0 * (bx * cy - by * cx);
    if d.abs() < 1e-9 {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    let r = ux.hypot(uy);
    if !(r.is_finite() && r < 1e4) {
        return None;
    }
    Some(CircleFit {
        cu: a.0 + ux,
        cv: a.1 + uy,
        r,
    })
}

/// Kåsa's algebraic fit: minimises Σ (x² + y² + D x + E y + F)² (centred coordinates).
pub(crate) fn kasa(pts: &[(f64, f64)], use_pt: &[bool]) -> Option<CircleFit> {
    let (mut n, mut mx, mut my) = (0.0, 0.0, 0.0);
    for (&(x, y), _) in pts.iter().zip(use_pt).filter(|p| *p.1) {
        n += 1.0;
        mx += x;
        my += y;
    }
    if n < 3.0 {
        return None;
    }
    mx /= n;
    my /= n;
    let mut a = Matrix3::<f64>::zeros();
    let mut rhs = Vector3::<f64>::zeros();
    for (&(x, y), _) in pts.iter().zip(use_pt).filter(|p| *p.1) {
        let (u, v) = (x - mx, y - my);
        let z = u * u + v * v;
        let row = Vector3::new(u, v, 1.0);
        a += row * row.transpose();
        rhs -= row * z;
    }
    let sol = a.lu().solve(&rhs)?;
    let (d, e, f) = (sol[0], sol[1], sol[2]);
    let r2 = 0.25 * (d * d + e * e) - f;
    if r2.is_nan() || r2 <= 0.0 || !r2.is_finite() {
        return None;
    }
    Some(CircleFit {
        cu: mx - 0.5 * d,
        cv: my - 0.5 * e,
        r: r2.sqrt(),
    })
}

/// Gauss–Newton on the geometric distances `|p − c| − r`.
pub(crate) fn geometric(pts: &[(f64, f64)], use_pt: &[bool], init: CircleFit) -> Option<CircleFit> {
    let mut c = init;
    for _ in 0..20 {
        let mut jtj = Matrix3::<f64>::zeros();
        let mut jte = Vector3::<f64>::zeros();
        for (&(x, y), _) in pts.iter().zip(use_pt).filter(|p| *p.1) {
            let (dx, dy) = (x - c.cu, y - c.cv);
            let d = dx.hypot(dy);
            if d < 1e-9 {
                continue;
            }
            let j = Vector3::new(-dx / d, -dy / d, -1.0);
            let e = d - c.r;
            jtj += j * j.transpose();
            jte += j * e;
        }
        let step = jtj.lu().solve(&(-jte))?;
        c.cu += step[0];
        c.cv += step[1];
        c.r += step[2];
        if !(c.r > 0.0 && c.cu.is_finite() && c.cv.is_finite()) {
            return None;
        }
        if step.norm() < 1e-7 {
            break;
        }
    }
    Some(c)
}

#[cfg(test)]
mod dt_tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::{Borders, chessboard_dt};
    use proptest::prelude::*;

    /// Brute force: the smallest `max(|di|, |dj|)` to a target pixel or to a cell beyond
    /// a marked side (the cells just beyond the window, at any distance along it).
    fn brute(mask: &[u8], target: bool, w: usize, h: usize, b: Borders) -> Vec<u16> {
        let mut out = vec![u16::MAX; w * h];
        for j in 0..h {
            for i in 0..w {
                let mut best = u16::MAX;
                for q in 0..h {
                    for p in 0..w {
                        if (mask[q * w + p] != 0) == target {
                            let d = (i.abs_diff(p)).max(j.abs_diff(q)) as u16;
                            best = best.min(d);
                        }
                    }
                }
                if b.left {
                    best = best.min(i as u16 + 1);
                }
                if b.right {
                    best = best.min((w - i) as u16);
                }
                if b.top {
                    best = best.min(j as u16 + 1);
                }
                if b.bottom {
                    best = best.min((h - j) as u16);
                }
                out[j * w + i] = best;
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(17), ..ProptestConfig::default() })]
        /// The two-pass transform equals the brute-force chessboard distance.
        #[test]
        fn chessboard_dt_matches_brute_force(
            w in 1usize..12, h in 1usize..12, bits in proptest::collection::vec(0u8..4, 144),
            target in any::<bool>(), sides in 0u8..16,
        ) {
            // Sparse targets (one pixel in four set) so that distances grow beyond 1.
            let mask: Vec<u8> = bits[..w * h].iter().map(|&b| u8::from(b == 0)).collect();
            let b = Borders { left: sides & 1 != 0, right: sides & 2 != 0, top: sides & 4 != 0, bottom: sides & 8 != 0 };
            let mut d = Vec::new();
            chessboard_dt(&mask, target, (w, h), b, &mut d);
            prop_assert_eq!(d, brute(&mask, target, w, h, b));
        }
    }
}
