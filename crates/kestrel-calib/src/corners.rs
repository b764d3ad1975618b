//! Chessboard inner-corner detection with sub-pixel refinement.
//!
//! Pipeline (no OpenCV code, same refinement maths as OpenCV's `cornerSubPix`):
//! 1. grey image (Rgb8 → BT.601 luma, YUYV → its Y bytes);
//! 2. saddle response `S = Ixy² − Ixx·Iyy` of the Gaussian-smoothed image (σ = 1.5 px),
//!    local maxima above a fraction of the strongest;
//! 3. a ring test (ChESS-like): on a circle of radius 4–5 px an X-corner shows exactly
//!    four alternating dark/bright runs with enough contrast;
//! 4. grid growth from a seed: nearest neighbour and the nearest roughly perpendicular
//!    neighbour span a 2×2 cell, which grows a row or column at a time by linear
//!    extrapolation (search radius 35 % of the local step);
//! 5. checks: the grid has exactly the pattern's size, the squares alternate dark/bright;
//! 6. ordering: `pattern_w` corners a row, rows along the board's second axis, handedness
//!    such that the row direction turns clockwise (on screen, v down) into the column
//!    direction, and the inner square between corners 0, 1, w, w+1 is dark — a physical
//!    labelling, so every camera of a rig numbers the same corner the same way (for a
//!    board with one odd and one even number of squares the dark corner square is unique;
//!    for an even×even or odd×odd board the 180° ambiguity remains and is reported as a
//!    warning-free choice);
//! 7. iterative gradient refinement identical in its maths to OpenCV's `cornerSubPix`
//!    (Gaussian window weights `exp(−(x/w)²)`, bilinear patch sampling, central-difference
//!    gradients, stop after `max_iter` or a step below `eps`).

use crate::CalibError;
use kestrel_types::{ImageView, PixelFormat};
use nalgebra::Point2;

/// A grey image as `f32` grey levels (0–255), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` grey levels.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// Converts any [`ImageView`] to grey (Rgb8 → BT.601 luma; YUYV → its Y bytes).
    pub fn from_view(img: &ImageView<'_>) -> Result<Self, CalibError> {
        let (w, h) = (img.width as usize, img.height as usize);
        let need = img.format.row_bytes(img.width) * h;
        if img.data.len() < need || w == 0 || h == 0 {
            return Err(CalibError::BadImage(format!(
                "{}×{} {:?} image needs {} bytes, got {}",
                w,
                h,
                img.format,
                need,
                img.data.len()
            )));
        }
        let data: Vec<f32> = match img.format {
            PixelFormat::Gray8 => img.data[..w * h].iter().map(|&v| v as f32).collect(),
            PixelFormat::Rgb8 => img.data[..w * h * 3]
                .chunks_exact(3)
                .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
                .collect(),
            PixelFormat::Yuyv => img.data[..w * h * 2]
                .chunks_exact(2)
                .map(|p| p[0] as f32)
                .collect(),
        };
        Ok(GrayImage {
            width: w,
            height: h,
            data,
        })
    }

    /// Wraps 8-bit grey bytes.
    pub fn from_gray8(width: usize, height: usize, bytes: &[u8]) -> Result<Self, CalibError> {
        if bytes.len() != width * height || width == 0 || height == 0 {
            return Err(CalibError::BadImage(format!(
                "{width}×{height} grey image needs {} bytes, got {}",
                width * height,
                bytes.len()
            )));
        }
        Ok(GrayImage {
            width,
            height,
            data: bytes.iter().map(|&v| v as f32).collect(),
        })
    }

    #[inline]
    fn at(&self, x: isize, y: isize) -> f32 {
        let xi = x.clamp(0, self.width as isize - 1) as usize;
        let yi = y.clamp(0, self.height as isize - 1) as usize;
        self.data[yi * self.width + xi]
    }

    /// Bilinear sample at `(x, y)` (pixel-centre convention), border replicated.
    #[inline]
    pub fn bilinear(&self, x: f64, y: f64) -> f64 {
        let x0 = x.floor();
        let y0 = y.floor();
        let ax = x - x0;
        let ay = y - y0;
        let (xi, yi) = (x0 as isize, y0 as isize);
        let p00 = self.at(xi, yi) as f64;
        let p10 = self.at(xi + 1, yi) as f64;
        let p01 = self.at(xi, yi + 1) as f64;
        let p11 = self.at(xi + 1, yi + 1) as f64;
        (1.0 - ay) * ((1.0 - ax) * p00 + ax * p10) + ay * ((1.0 - ax) * p01 + ax * p11)
    }
}

/// Board geometry: inner corners per row and per column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners along a row (OpenCV `patternSize.width`, e.g. 9).
    pub cols: usize,
    /// Inner corners along a column (OpenCV `patternSize.height`, e.g. 6).
    pub rows: usize,
}

impl BoardSize {
    /// Parses `"9x6"` (also `9X6`, `9×6`); both numbers ≥ 2.
    pub fn parse(text: &str) -> Result<Self, CalibError> {
        let t = text.trim().replace(['X', '×'], "x");
        let bad = || {
            CalibError::BadBoard(format!(
                "`{text}`: expected inner corners as COLSxROWS, e.g. 9x6, both ≥ 2"
            ))
        };
        let (a, b) = t.split_once('x').ok_or_else(bad)?;
        let cols: usize = a.trim().parse().map_err(|_| bad())?;
        let rows: usize = b.trim().parse().map_err(|_| bad())?;
        if cols < 2 || rows < 2 {
            return Err(bad());
        }
        Ok(BoardSize { cols, rows })
    }

    /// Number of inner corners.
    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// Board points (z = 0) in units of one square, in the detector's corner order:
    /// corner `k = r * cols + c` at `(c, r, 0)`.
    pub fn object_points(&self, square: f64) -> Vec<nalgebra::Point3<f64>> {
        let mut v = Vec::with_capacity(self.count());
        for r in 0..self.rows {
            for c in 0..self.cols {
                v.push(nalgebra::Point3::new(
                    c as f64 * square,
                    r as f64 * square,
                    0.0,
                ));
            }
        }
        v
    }
}

/// Settings of the sub-pixel refinement (OpenCV `cornerSubPix` semantics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubPixParams {
    /// Half window size: the window is `(2·half_win + 1)²` pixels (OpenCV `winSize`).
    pub half_win: usize,
    /// Maximum iterations per corner.
    pub max_iter: usize,
    /// Stop when a step is shorter than this, pixels.
    pub eps: f64,
}

impl Default for SubPixParams {
    /// OpenCV's `stereo_calib` sample: `winSize (11, 11)`, 30 iterations, ε = 0.01.
    fn default() -> Self {
        SubPixParams {
            half_win: 11,
            max_iter: 30,
            eps: 0.01,
        }
    }
}

/// Refines corner positions in place, with the maths of OpenCV's `cornerSubPix` (no zero
/// zone): each corner `q` solves `Σ w·g gᵀ (q − p) = 0` over the window, iterated.
/// A corner that moves more than `half_win` from its start keeps its start (as OpenCV).
pub fn corner_subpix(img: &GrayImage, corners: &mut [Point2<f64>], params: &SubPixParams) {
    let hw = params.half_win.max(1) as isize;
    let win = (2 * hw + 1) as usize;
    let pw = win + 2;
    let mut mask = vec![0.0f64; win * win];
    for i in 0..win {
        let y = (i as f64 - hw as f64) / hw as f64;
        for j in 0..win {
            let x = (j as f64 - hw as f64) / hw as f64;
            mask[i * win + j] = (-y * y).exp() * (-x * x).exp();
        }
    }
    let mut patch = vec![0.0f64; pw * pw];
    let eps2 = params.eps * params.eps;
    let max_iter = params.max_iter.clamp(1, 100);
    for c in corners.iter_mut() {
        let start = *c;
        let mut ci = start;
        let mut iter = 0;
        loop {
            // Patch of (win+2)² samples centred on ci (getRectSubPix).
            let ox = ci.x - (hw + 1) as f64;
            let oy = ci.y - (hw + 1) as f64;
            // All samples share the same fractional offset: sample once with weights.
            let x0 = ox.floor();
            let y0 = oy.floor();
            let (ax, ay) = (ox - x0, oy - y0);
            let (xi, yi) = (x0 as isize, y0 as isize);
            for r in 0..pw {
                for q in 0..pw {
                    let xx = xi + q as isize;
                    let yy = yi + r as isize;
                    let p00 = img.at(xx, yy) as f64;
                    let p10 = img.at(xx + 1, yy) as f64;
                    let p01 = img.at(xx, yy + 1) as f64;
                    let p11 = img.at(xx + 1, yy + 1) as f64;
                    patch[r * pw + q] = (1.0 - ay) * ((1.0 - ax) * p00 + ax * p10)
                        + ay * ((1.0 - ax) * p01 + ax * p11);
                }
            }
            let (mut a, mut b, mut cc, mut bb1, mut bb2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..win {
                let py = i as f64 - hw as f64;
                let row = (i + 1) * pw;
                for j in 0..win {
                    let m = mask[i * win + j];
                    let k = row + j + 1;
                    let gx = patch[k + 1] - patch[k - 1];
                    let gy = patch[k + pw] - patch[k - pw];
                    let gxx = gx * gx * m;
                    let gxy = gx * gy * m;
                    let gyy = gy * gy * m;
                    let px = j as f64 - hw as f64;
                    a += gxx;
                    b += gxy;
                    cc += gyy;
                    bb1 += gxx * px + gxy * py;
                    bb2 += gxy * px + gyy * py;
                }
            }
            let det = a * cc - b * b;
            if det.abs() <= f64::EPSILON * f64::EPSILON {
                break;
            }
            let s = 1.0 / det;
            let nx = ci.x + cc * s * bb1 - b * s * bb2;
            let ny = ci.y - b * s * bb1 + a * s * bb2;
            let err = (nx - ci.x).powi(2) + (ny - ci.y).powi(2);
            ci = Point2::new(nx, ny);
            if ci.x < 0.0 || ci.x >= img.width as f64 || ci.y < 0.0 || ci.y >= img.height as f64 {
                break;
            }
            iter += 1;
            if iter >= max_iter || err <= eps2 {
                break;
            }
        }
        if (ci.x - start.x).abs() > hw as f64 || (ci.y - start.y).abs() > hw as f64 {
            ci = start;
        }
        *c = ci;
    }
}

/// Settings of the chessboard detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectParams {
    /// Final sub-pixel refinement.
    pub subpix: SubPixParams,
    /// Gaussian σ of the saddle response, pixels.
    pub sigma_px: f64,
    /// Minimum dark/bright contrast on the ring test, grey levels.
    pub min_contrast: f64,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            subpix: SubPixParams::default(),
            sigma_px: 1.5,
            min_contrast: 20.0,
        }
    }
}

fn gaussian_blur(img: &GrayImage, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil().max(1.0) as isize;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    let (w, h) = (img.width, img.height);
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (t, kv) in k.iter().enumerate() {
                acc += kv * img.at(x as isize + t as isize - r, y as isize) as f64;
            }
            tmp[y * w + x] = acc;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let yy = (y as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
                acc += kv * tmp[yy * w + x];
            }
            out[y * w + x] = acc;
        }
    }
    out
}

/// Saddle-point candidates: `(position, response)`, strongest first.
/// The saddle response map.
struct SaddleMap {
    w: usize,
    h: usize,
    s: Vec<f64>,
}

impl SaddleMap {
    /// Largest response within `r` pixels of `p`; `None` when `p` is off the image.
    fn max_near(&self, p: Point2<f64>, r: f64) -> Option<f64> {
        if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= (self.w - 1) as f64 && p.y <= (self.h - 1) as f64) {
            return None;
        }
        let r = r.max(1.0);
        let (x0, x1) = (
            (p.x - r).floor().max(0.0) as usize,
            ((p.x + r).ceil() as usize).min(self.w - 1),
        );
        let (y0, y1) = (
            (p.y - r).floor().max(0.0) as usize,
            ((p.y + r).ceil() as usize).min(self.h - 1),
        );
        let mut m = 0.0f64;
        for y in y0..=y1 {
            for x in x0..=x1 {
                m = m.max(self.s[y * self.w + x]);
            }
        }
        Some(m)
    }
}

/// Whether the corner grid `m` (rows × cols) continues beyond one of its sides: the
/// saddle response one grid step outside, relative to the response on the adjacent
/// edge row/column of the grid. Returns the largest such ratio.
fn outside_ratio(map: &SaddleMap, m: &[Vec<Point2<f64>>]) -> f64 {
    let (rows, cols) = (m.len(), m[0].len());
    let mut worst: f64 = 0.0;
    let sides: [Vec<(Point2<f64>, Point2<f64>)>; 4] = [
        (0..cols).map(|c| (m[0][c], m[1][c])).collect(),
        (0..cols)
            .map(|c| (m[rows - 1][c], m[rows - 2][c]))
            .collect(),
        (0..rows).map(|r| (m[r][0], m[r][1])).collect(),
        (0..rows)
            .map(|r| (m[r][cols - 1], m[r][cols - 2]))
            .collect(),
    ];
    for side in sides.iter() {
        let (mut inside, mut outside, mut n) = (0.0, 0.0, 0usize);
        for &(edge, inner) in side {
            let step = edge - inner;
            let rad = 0.3 * step.norm();
            let Some(o) = map.max_near(edge + step, rad) else {
                continue;
            };
            let Some(i) = map.max_near(edge, rad) else {
                continue;
            };
            inside += i;
            outside += o;
            n += 1;
        }
        if n * 2 >= side.len() && inside > 0.0 {
            worst = worst.max(outside / inside);
        }
    }
    worst
}

fn saddle_candidates(img: &GrayImage, p: &DetectParams) -> (Vec<(Point2<f64>, f64)>, SaddleMap) {
    let (w, h) = (img.width, img.height);
    let g = gaussian_blur(img, p.sigma_px);
    let mut s = vec![0.0f64; w * h];
    let mut smax = 0.0f64;
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let i = y * w + x;
            let ixx = g[i + 1] - 2.0 * g[i] + g[i - 1];
            let iyy = g[i + w] - 2.0 * g[i] + g[i - w];
            let ixy = 0.25 * (g[i + w + 1] - g[i + w - 1] - g[i - w + 1] + g[i - w - 1]);
            let v = ixy * ixy - ixx * iyy;
            s[i] = v;
            smax = smax.max(v);
        }
    }
    if smax <= 0.0 {
        return (Vec::new(), SaddleMap { w, h, s });
    }
    let thr = smax * 0.01;
    let nms = 3isize;
    let mut out = Vec::new();
    let border = 6usize;
    for y in border..h.saturating_sub(border) {
        'px: for x in border..w.saturating_sub(border) {
            let v = s[y * w + x];
            if v < thr {
                continue;
            }
            for dy in -nms..=nms {
                for dx in -nms..=nms {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (xx, yy) = ((x as isize + dx) as usize, (y as isize + dy) as usize);
                    let o = s[yy * w + xx];
                    // Ties: keep the first in raster order.
                    if o > v || (o == v && (dy < 0 || (dy == 0 && dx < 0))) {
                        continue 'px;
                    }
                }
            }
            // Sub-pixel peak by a quadratic fit of the response.
            let i = y * w + x;
            let dxv = 0.5 * (s[i + 1] - s[i - 1]);
            let dxx = s[i + 1] - 2.0 * v + s[i - 1];
            let dyv = 0.5 * (s[i + w] - s[i - w]);
            let dyy = s[i + w] - 2.0 * v + s[i - w];
            let ox = if dxx < 0.0 {
                (-dxv / dxx).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let oy = if dyy < 0.0 {
                (-dyv / dyy).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let pt = Point2::new(x as f64 + ox, y as f64 + oy);
            if ring_test(img, pt, p.min_contrast) {
                out.push((pt, v));
            }
        }
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    (out, SaddleMap { w, h, s })
}

/// An X-corner shows four alternating runs on a small circle around it.
fn ring_test(img: &GrayImage, c: Point2<f64>, min_contrast: f64) -> bool {
    [4.0, 5.5].iter().any(|&r| ring_ok(img, c, r, min_contrast))
}

fn ring_ok(img: &GrayImage, c: Point2<f64>, r: f64, min_contrast: f64) -> bool {
    const N: usize = 24;
    let mut v = [0.0f64; N];
    for (k, val) in v.iter_mut().enumerate() {
        let a = k as f64 * std::f64::consts::TAU / N as f64;
        *val = img.bilinear(c.x + r * a.cos(), c.y + r * a.sin());
    }
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo < min_contrast {
        return false;
    }
    let mid = 0.5 * (lo + hi);
    let b: Vec<bool> = v.iter().map(|&x| x > mid).collect();
    // Count transitions and the shortest run.
    let mut trans = 0;
    for k in 0..N {
        if b[k] != b[(k + 1) % N] {
            trans += 1;
        }
    }
    if trans != 4 {
        return false;
    }
    // Opposite samples should have equal class (point symmetry of an X-corner).
    let agree = (0..N / 2).filter(|&k| b[k] == b[k + N / 2]).count();
    agree * 10 >= (N / 2) * 7
}

struct Grid {
    /// `rows × cols` indices into the candidate list.
    idx: Vec<Vec<usize>>,
}

fn nearest_within(
    pts: &[Point2<f64>],
    used: &[bool],
    p: Point2<f64>,
    radius: f64,
) -> Option<usize> {
    let mut best = None;
    let mut bd = radius * radius;
    for (i, q) in pts.iter().enumerate() {
        if used[i] {
            continue;
        }
        let d = (q - p).norm_squared();
        if d < bd {
            bd = d;
            best = Some(i);
        }
    }
    best
}

fn grow_grid(pts: &[Point2<f64>], seed: usize, max_dim: usize) -> Option<Grid> {
    let s = pts[seed];
    let mut order: Vec<usize> = (0..pts.len()).filter(|&i| i != seed).collect();
    order.sort_by(|&a, &b| {
        (pts[a] - s)
            .norm_squared()
            .total_cmp(&(pts[b] - s).norm_squared())
    });
    let n1 = *order.first()?;
    let a = pts[n1] - s;
    let n2 = *order.iter().take(8).find(|&&i| {
        let b = pts[i] - s;
        let cos = a.dot(&b) / (a.norm() * b.norm());
        cos.abs() < 0.5
    })?;
    let b = pts[n2] - s;
    let mut used = vec![false; pts.len()];
    used[seed] = true;
    used[n1] = true;
    used[n2] = true;
    let tol = 0.35;
    let n3 = nearest_within(pts, &used, s + a + b, tol * a.norm().min(b.norm()))?;
    used[n3] = true;
    let mut g: Vec<Vec<usize>> = vec![vec![seed, n1], vec![n2, n3]];
    // Grow rows/cols by linear extrapolation until nothing more fits.
    loop {
        let mut grown = false;
        // 4 directions: right, left, down, up.
        for dir in 0..4 {
            let rows = g.len();
            let cols = g[0].len();
            if (dir < 2 && cols >= max_dim) || (dir >= 2 && rows >= max_dim) {
                continue;
            }
            let n = if dir < 2 { rows } else { cols };
            let mut new = Vec::with_capacity(n);
            let mut ok = true;
            let mut tmp_used = used.clone();
            for k in 0..n {
                let (p1, p2) = match dir {
                    0 => (pts[g[k][cols - 1]], pts[g[k][cols - 2]]),
                    1 => (pts[g[k][0]], pts[g[k][1]]),
                    2 => (pts[g[rows - 1][k]], pts[g[rows - 2][k]]),
                    _ => (pts[g[0][k]], pts[g[1][k]]),
                };
                let step = p1 - p2;
                let pred = p1 + step;
                match nearest_within(pts, &tmp_used, pred, tol * step.norm()) {
                    Some(i) => {
                        tmp_used[i] = true;
                        new.push(i);
                    }
                    None => {
                        ok = false;
                        break;
                    }
                }
            }
            if !ok {
                continue;
            }
            used = tmp_used;
            grown = true;
            match dir {
                0 => g.iter_mut().zip(&new).for_each(|(r, &i)| r.push(i)),
                1 => g.iter_mut().zip(&new).for_each(|(r, &i)| r.insert(0, i)),
                2 => g.push(new),
                _ => g.insert(0, new),
            }
        }
        if !grown {
            break;
        }
    }
    Some(Grid { idx: g })
}

/// Finds the chessboard's inner corners, ordered as described in the module docs, and
/// refines them to sub-pixel accuracy. Fails with [`CalibError::BoardNotFound`] and the
/// reason when the board is not (entirely) visible.
pub fn find_chessboard(
    img: &GrayImage,
    board: BoardSize,
    params: &DetectParams,
) -> Result<Vec<Point2<f64>>, CalibError> {
    let not_found = |reason: String| CalibError::BoardNotFound { reason };
    let (cands, map) = saddle_candidates(img, params);
    if cands.len() < board.count() {
        return Err(not_found(format!(
            "only {} corner-like points, the board has {} inner corners",
            cands.len(),
            board.count()
        )));
    }
    let pts: Vec<Point2<f64>> = cands.iter().map(|c| c.0).collect();
    let max_dim = board.cols.max(board.rows);
    let mut best_dims = (0usize, 0usize);
    let mut last_reason = String::new();
    for seed in 0..pts.len().min(60) {
        let Some(grid) = grow_grid(&pts, seed, max_dim + 1) else {
            continue;
        };
        let (gr, gc) = (grid.idx.len(), grid.idx[0].len());
        if gr * gc > best_dims.0 * best_dims.1 {
            best_dims = (gc, gr);
        }
        let m: Vec<Vec<Point2<f64>>> = grid
            .idx
            .iter()
            .map(|r| r.iter().map(|&i| pts[i]).collect())
            .collect();
        // Every window of the pattern's size (either orientation) inside the grid; a
        // grid larger than the board has picked up corner-like points beside it.
        let resp: Vec<Vec<f64>> = grid
            .idx
            .iter()
            .map(|r| r.iter().map(|&i| cands[i].1).collect())
            .collect();
        let mut best: Option<(f64, Vec<Point2<f64>>)> = None;
        for (m, resp, gr, gc) in [
            (m.clone(), resp.clone(), gr, gc),
            (transpose(&m), transpose(&resp), gc, gr),
        ] {
            if gc < board.cols || gr < board.rows {
                continue;
            }
            for r0 in 0..=gr - board.rows {
                for c0 in 0..=gc - board.cols {
                    let (r1, c1) = (r0 + board.rows, c0 + board.cols);
                    // Rows/columns of the grid left out must be much weaker saddles
                    // than the board's (edge junctions beside the board, not corners
                    // of a larger board than asked for).
                    let mean = |rs: std::ops::Range<usize>, cs: std::ops::Range<usize>| {
                        let n = (rs.len() * cs.len()).max(1) as f64;
                        rs.flat_map(|r| cs.clone().map(move |c| (r, c)))
                            .map(|(r, c)| resp[r][c])
                            .sum::<f64>()
                            / n
                    };
                    let inside = mean(r0..r1, c0..c1);
                    let mut outside: f64 = 0.0;
                    for r in (0..r0).chain(r1..gr) {
                        outside = outside.max(mean(r..r + 1, c0..c1));
                    }
                    for c in (0..c0).chain(c1..gc) {
                        outside = outside.max(mean(r0..r1, c..c + 1));
                    }
                    if outside > MAX_OUTSIDE_RESPONSE * inside {
                        last_reason = format!(
                            "the board has more inner corners than {}×{} (a {gc}×{gr} grid of equally strong corners was found)",
                            board.cols, board.rows
                        );
                        continue;
                    }
                    let sub: Vec<Vec<Point2<f64>>> =
                        m[r0..r1].iter().map(|r| r[c0..c1].to_vec()).collect();
                    // One step beyond the window the response of a larger board's next
                    // corners is close to the edge row's (measured 0.85–0.88 on OpenCV's
                    // samples asked for as 8×6), while the junctions of the outer squares
                    // with the board's border give 0.30–0.51.
                    let ratio = outside_ratio(&map, &sub);
                    if ratio > MAX_BEYOND_RATIO {
                        last_reason = format!(
                            "the board has more inner corners than {}×{} (the corner grid continues beyond it; response ratio {ratio:.2})",
                            board.cols, board.rows
                        );
                        continue;
                    }
                    match order_and_check(img, sub, board) {
                        Ok((score, c)) => {
                            if best.as_ref().is_none_or(|b| score > b.0) {
                                best = Some((score, c));
                            }
                        }
                        Err(r) => last_reason = r,
                    }
                }
            }
        }
        if let Some((_, mut corners)) = best {
            corner_subpix(img, &mut corners, &params.subpix);
            return Ok(corners);
        }
    }
    if !last_reason.is_empty() {
        return Err(not_found(last_reason));
    }
    Err(not_found(format!(
        "largest corner grid found is {}×{}, expected {}×{}",
        best_dims.0, best_dims.1, board.cols, board.rows
    )))
}

/// A grid row or column left out of the board window must have a mean saddle response
/// below this fraction of the board's mean (see [`find_chessboard`]).
const MAX_OUTSIDE_RESPONSE: f64 = 0.35;

/// Largest ratio of the saddle response one grid step beyond the board window to that
/// on its edge row (see `outside_ratio`).
const MAX_BEYOND_RATIO: f64 = 0.7;

fn transpose<T: Copy>(m: &[Vec<T>]) -> Vec<Vec<T>> {
    let (r, c) = (m.len(), m[0].len());
    (0..c).map(|j| (0..r).map(|i| m[i][j]).collect()).collect()
}

fn cell_mean(img: &GrayImage, m: &[Vec<Point2<f64>>], r: usize, c: usize) -> f64 {
    let p = [m[r][c], m[r][c + 1], m[r + 1][c], m[r + 1][c + 1]];
    let ctr = Point2::new(
        (p[0].x + p[1].x + p[2].x + p[3].x) / 4.0,
        (p[0].y + p[1].y + p[2].y + p[3].y) / 4.0,
    );
    // Mean over points halfway between the centre and each corner.
    let mut acc = img.bilinear(ctr.x, ctr.y);
    for q in p {
        acc += img.bilinear(0.5 * (ctr.x + q.x), 0.5 * (ctr.y + q.y));
    }
    acc / 5.0
}

fn order_and_check(
    img: &GrayImage,
    mut m: Vec<Vec<Point2<f64>>>,
    board: BoardSize,
) -> Result<(f64, Vec<Point2<f64>>), String> {
    let (rows, cols) = (board.rows, board.cols);
    // Handedness: row direction × column direction > 0 in (u, v) (clockwise on screen).
    let a = m[0][cols - 1] - m[0][0];
    let b = m[rows - 1][0] - m[0][0];
    if a.x * b.y - a.y * b.x < 0.0 {
        m.reverse();
    }
    // Squares must alternate.
    let means: Vec<Vec<f64>> = (0..rows - 1)
        .map(|r| (0..cols - 1).map(|c| cell_mean(img, &m, r, c)).collect())
        .collect();
    let (mut good, mut total) = (0usize, 0usize);
    let mut contrast = 0.0;
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let dark = (r + c) % 2 == 0;
            let mut check = |o: f64| {
                total += 1;
                let me = means[r][c];
                contrast += (me - o).abs();
                if (dark && me < o) || (!dark && me > o) {
                    good += 1;
                }
            };
            if c + 1 < cols - 1 {
                check(means[r][c + 1]);
            }
            if r + 1 < rows - 1 {
                check(means[r + 1][c]);
            }
        }
    }
    // Either all agree with "cell (0,0) dark" or all with "cell (0,0) bright".
    let flip = good * 2 < total;
    let agree = if flip { total - good } else { good };
    if agree * 10 < total * 9 {
        return Err(format!(
            "a {cols}×{rows} corner grid was found but its squares do not alternate dark/bright ({agree} of {total} neighbour pairs)"
        ));
    }
    if flip {
        // 180° turn keeps the handedness and makes the first square dark.
        m.reverse();
        m.iter_mut().for_each(|r| r.reverse());
    }
    // Score: agreement first, then mean contrast of neighbouring squares.
    let score = agree as f64 / total.max(1) as f64 + 1e-3 * contrast / total.max(1) as f64;
    Ok((score, m.into_iter().flatten().collect()))
}
