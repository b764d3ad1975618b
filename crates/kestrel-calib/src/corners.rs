//! Chessboard inner-corner detection with sub-pixel refinement.
//!
//! Pipeline (no OpenCV code, same refinement maths as OpenCV's `cornerSubPix`):
//! 0. multi-scale: the grid is looked for on a reduced image (2×2 means, halved until
//!    the longer side is at most [`DetectParams::max_detect_side`], 512 px), where soft
//!    edges are sharp and pixels few; then on one coarser level (blur and motion shrink
//!    with it), then on every finer one (small boards). Steps 1–6 run on one level;
//! 1. grey image (Rgb8 → BT.601 luma, YUYV → its Y bytes);
//! 2. saddle response `S = Ixy² − Ixx·Iyy` of the Gaussian-smoothed image (σ = 1.5 px),
//!    local maxima above a fraction of the strongest;
//! 3. a ring test (ChESS-like): on a circle of radius 4–5 px an X-corner shows exactly
//!    four alternating dark/bright runs with enough contrast;
//! 4. grid growth from a seed: nearest neighbour and the nearest roughly perpendicular
//!    neighbour span a 2×2 cell, which grows a row or column at a time by linear
//!    extrapolation (search radius 35 % of the local step); seeds are the strongest
//!    saddles not yet part of a grid;
//! 5. checks: windows of the pattern's size in each grid, rows and columns left out of
//!    the window much weaker, the squares alternate dark/bright; among all the grids
//!    that pass, the one covering the largest image area wins (a second, smaller board
//!    in view is ignored);
//! 6. ordering: `pattern_w` corners a row, rows along the board's second axis, handedness
//!    such that the row direction turns clockwise (on screen, v down) into the column
//!    direction, and the inner square between corners 0, 1, w, w+1 is dark — a physical
//!    labelling, so every camera of a rig numbers the same corner the same way (for a
//!    board with one odd and one even number of squares the dark corner square is unique;
//!    for an even×even or odd×odd board the 180° ambiguity remains and is reported as a
//!    warning-free choice);
//! 7. iterative gradient refinement identical in its maths to OpenCV's `cornerSubPix`
//!    (Gaussian window weights `exp(−(x/w)²)`, bilinear patch sampling, central-difference
//!    gradients, stop after `max_iter` or a step below `eps`), on the detection level and
//!    every finer one, last at full resolution with the caller's settings;
//! 8. a last check at full resolution that the border corners are X-corners (a grid off
//!    by one row under heavy blur is turned down, never returned);
//! 9. when every level fails: one more attempt on the full image at three times the
//!    smoothing scale (heavy motion blur).

use crate::CalibError;
use kestrel_types::{ImageView, PixelFormat};
use kestrel_vision::blur::{SeparableBlur, gaussian_kernel};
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
        let (xi, yi) = (floor_isize(x), floor_isize(y));
        let ax = x - xi as f64;
        let ay = y - yi as f64;
        let p00 = self.at(xi, yi) as f64;
        let p10 = self.at(xi + 1, yi) as f64;
        let p01 = self.at(xi, yi + 1) as f64;
        let p11 = self.at(xi + 1, yi + 1) as f64;
        (1.0 - ay) * ((1.0 - ax) * p00 + ax * p10) + ay * ((1.0 - ax) * p01 + ax * p11)
    }
}

/// `⌊x⌋` as an integer without a libm call (x86-64 without SSE4.1 has no rounding
/// instruction); saturates far outside any image.
#[inline]
fn floor_isize(x: f64) -> isize {
    let t = x as isize;
    if (t as f64) > x { t - 1 } else { t }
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
    corner_subpix_each(img, corners, params, |_| params.half_win);
}

/// [`corner_subpix`] on the corners of a found grid, each with a window that holds no
/// other corner: half the distance to its nearest neighbour in the grid (rounded down,
/// at least 2 px), and at most `params.half_win`. With a fixed window larger than that
/// (OpenCV's 11 × 11 on squares under ≈ 22 px: a board 2–3.5 m from a VGA webcam) the
/// window takes in the far edges of the neighbouring squares, whose gradients do not
/// pass through the corner, and the solution slides along an edge by several pixels
/// (measured: 2–7 px on 6 of 88 simulated boards, all with squares of 8–20 px).
pub fn grid_subpix(
    img: &GrayImage,
    corners: &mut [Point2<f64>],
    board: BoardSize,
    params: &SubPixParams,
) {
    let (w, r) = (board.cols, board.rows);
    if corners.len() != w * r {
        corner_subpix(img, corners, params);
        return;
    }
    let half: Vec<usize> = (0..corners.len())
        .map(|k| {
            let (row, col) = (k / w, k % w);
            let mut d = f64::INFINITY;
            let mut near = |rr: usize, cc: usize| {
                d = d.min((corners[rr * w + cc] - corners[k]).norm());
            };
            if col > 0 {
                near(row, col - 1);
            }
            if col + 1 < w {
                near(row, col + 1);
            }
            if row > 0 {
                near(row - 1, col);
            }
            if row + 1 < r {
                near(row + 1, col);
            }
            let hw = if d.is_finite() {
                (0.5 * d).floor() as usize
            } else {
                params.half_win
            };
            hw.clamp(2, params.half_win.max(2))
        })
        .collect();
    corner_subpix_each(img, corners, params, |k| half[k]);
}

/// [`corner_subpix`] with the half window of corner `k` given by `half_win_of(k)`.
fn corner_subpix_each(
    img: &GrayImage,
    corners: &mut [Point2<f64>],
    params: &SubPixParams,
    half_win_of: impl Fn(usize) -> usize,
) {
    let mut mask: Vec<f64> = Vec::new();
    let mut mask_hw = 0isize;
    let mut patch: Vec<f64> = Vec::new();
    let eps2 = params.eps * params.eps;
    let max_iter = params.max_iter.clamp(1, 100);
    for (k, c) in corners.iter_mut().enumerate() {
        let hw = half_win_of(k).max(1) as isize;
        let win = (2 * hw + 1) as usize;
        let pw = win + 2;
        if hw != mask_hw {
            mask.clear();
            for i in 0..win {
                let y = (i as f64 - hw as f64) / hw as f64;
                for j in 0..win {
                    let x = (j as f64 - hw as f64) / hw as f64;
                    mask.push((-y * y).exp() * (-x * x).exp());
                }
            }
            patch.resize(pw * pw, 0.0);
            mask_hw = hw;
        }
        let start = *c;
        let mut ci = start;
        let mut iter = 0;
        loop {
            // Patch of (win+2)² samples centred on ci (getRectSubPix).
            let ox = ci.x - (hw + 1) as f64;
            let oy = ci.y - (hw + 1) as f64;
            // All samples share the same fractional offset: sample once with weights.
            let (xi, yi) = (floor_isize(ox), floor_isize(oy));
            let (ax, ay) = (ox - xi as f64, oy - yi as f64);
            let inside = xi >= 0
                && yi >= 0
                && xi + pw as isize + 1 < img.width as isize
                && yi + pw as isize + 1 < img.height as isize;
            if inside {
                let (w00, w10) = ((1.0 - ay) * (1.0 - ax), (1.0 - ay) * ax);
                let (w01, w11) = (ay * (1.0 - ax), ay * ax);
                let iw = img.width;
                for r in 0..pw {
                    let base = (yi as usize + r) * iw + xi as usize;
                    let r0 = &img.data[base..base + pw + 1];
                    let r1 = &img.data[base + iw..base + iw + pw + 1];
                    let out = &mut patch[r * pw..(r + 1) * pw];
                    for (q, o) in out.iter_mut().enumerate() {
                        *o = w00 * r0[q] as f64
                            + w10 * r0[q + 1] as f64
                            + w01 * r1[q] as f64
                            + w11 * r1[q + 1] as f64;
                    }
                }
            }
            for r in 0..pw {
                if inside {
                    break;
                }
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
    /// The grid is looked for on the pyramid level whose longer side is at most this
    /// (pixels; see [`find_chessboard`]).
    pub max_detect_side: usize,
}

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            subpix: SubPixParams::default(),
            sigma_px: 1.5,
            min_contrast: 20.0,
            max_detect_side: 512,
        }
    }
}

/// Saddle-point candidates: `(position, response)`, strongest first.
/// The saddle response map.
struct SaddleMap {
    w: usize,
    h: usize,
    s: Vec<f32>,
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
        let mut m = 0.0f32;
        for y in y0..=y1 {
            for x in x0..=x1 {
                m = m.max(self.s[y * self.w + x]);
            }
        }
        Some(m as f64)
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
    // Normalized in f32, as the detector always did (its OpenCV-parity figures).
    let g = SeparableBlur::new(gaussian_kernel::<f32, f32>(p.sigma_px)).blur(&img.data, w, h, 1);
    let mut s = vec![0.0f32; w * h];
    let mut smax = 0.0f32;
    if w >= 3 {
        for y in 1..h.saturating_sub(1) {
            let (up, mid, dn) = (
                &g[(y - 1) * w..y * w],
                &g[y * w..(y + 1) * w],
                &g[(y + 1) * w..(y + 2) * w],
            );
            let out = &mut s[y * w + 1..(y + 1) * w - 1];
            for (x, o) in out.iter_mut().enumerate() {
                // x here is the column − 1.
                let c = mid[x + 1];
                let ixx = mid[x + 2] - 2.0 * c + mid[x];
                let iyy = dn[x + 1] - 2.0 * c + up[x + 1];
                let ixy = 0.25 * (dn[x + 2] - dn[x] - up[x + 2] + up[x]);
                *o = ixy * ixy - ixx * iyy;
            }
            smax = out.iter().fold(smax, |m, &v| m.max(v));
        }
    }
    if smax <= 0.0 {
        return (Vec::new(), SaddleMap { w, h, s });
    }
    let thr = smax * 0.01;
    // Scale of the detector: 1 at the default σ = 1.5 px; NMS window, border and ring
    // radii grow with σ.
    let scale = (p.sigma_px / 1.5).max(1.0);
    let nms = (3.0 * scale).round() as isize;
    let mut out = Vec::new();
    let border = (6.0 * scale).ceil() as usize;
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
            let sv = |j: usize| s[j] as f64;
            let v = v as f64;
            let dxv = 0.5 * (sv(i + 1) - sv(i - 1));
            let dxx = sv(i + 1) - 2.0 * v + sv(i - 1);
            let dyv = 0.5 * (sv(i + w) - sv(i - w));
            let dyy = sv(i + w) - 2.0 * v + sv(i - w);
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
            if ring_test(img, pt, p.min_contrast, scale) {
                out.push((pt, v));
            }
        }
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    (out, SaddleMap { w, h, s })
}

/// An X-corner shows four alternating runs on a small circle around it.
fn ring_test(img: &GrayImage, c: Point2<f64>, min_contrast: f64, scale: f64) -> bool {
    [4.0, 5.5]
        .iter()
        .any(|&r| ring_ok(img, c, r * scale, min_contrast))
}

fn ring_ok(img: &GrayImage, c: Point2<f64>, r: f64, min_contrast: f64) -> bool {
    let (contrast, four_runs, symmetric) = ring_shape(img, c, r);
    contrast >= min_contrast && four_runs && symmetric
}

/// The ring of radius `r` around `c`: its contrast (brightest − darkest sample),
/// whether it shows four alternating dark/bright runs, and whether they are
/// point-symmetric (as an X-corner's).
fn ring_shape(img: &GrayImage, c: Point2<f64>, r: f64) -> (f64, bool, bool) {
    let (contrast, trans, symmetric) = ring_runs(img, c, r);
    (contrast, trans == 4, trans == 4 && symmetric)
}

/// The ring of radius `r` around `c`: contrast, number of dark/bright transitions,
/// and whether opposite samples agree (point symmetry).
fn ring_runs(img: &GrayImage, c: Point2<f64>, r: f64) -> (f64, usize, bool) {
    const N: usize = 24;
    // cos, sin of k·360°/24 (k = 0..6; the rest by symmetry).
    const CS: [f64; 7] = [
        1.0,
        0.965_925_826_289_068_2,
        0.866_025_403_784_438_6,
        std::f64::consts::FRAC_1_SQRT_2,
        0.5,
        0.258_819_045_102_521,
        0.0,
    ];
    let mut v = [0.0f64; N];
    for (k, val) in v.iter_mut().enumerate() {
        let (q, j) = (k / 6, k % 6);
        let (ca, sa) = (CS[j], CS[6 - j]);
        let (cos, sin) = match q {
            0 => (ca, sa),
            1 => (-sa, ca),
            2 => (-ca, -sa),
            _ => (sa, -ca),
        };
        *val = img.bilinear(c.x + r * cos, c.y + r * sin);
    }
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if hi <= lo {
        return (0.0, 0, false);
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
    // Opposite samples should have equal class (point symmetry of an X-corner).
    let agree = (0..N / 2).filter(|&k| b[k] == b[k + N / 2]).count();
    (hi - lo, trans, agree * 10 >= (N / 2) * 7)
}

/// The final check at full resolution: every inner corner of a chessboard is an
/// X-corner. A window off by one row or column (which happens when heavy blur hides a
/// row of inner corners on a coarse level and the grid takes the row of junctions
/// between the outer squares and the white border instead: their squares alternate
/// just as well) fails it on that whole border row. The ring (see `ring_shape`) has
/// [`RING_FRAC`] of the distance to the nearest grid neighbour as radius, so it stays
/// inside the four squares whatever the scale; it must show four dark/bright runs, with
/// a contrast of at least a quarter of the board's median (a light gradient halves it at
/// worst on these boards; an L-junction at the border shows two runs whatever its
/// contrast). Passing: at least half the corners of each border row and column, and
/// 70 % of all.
fn x_corners_ok(img: &GrayImage, c: &[Point2<f64>], board: BoardSize) -> bool {
    let (all, sides) = x_corner_check(img, c, board);
    all && sides.iter().all(|&s| s)
}

/// Ring radius of [`x_corners_ok`] as a fraction of the local grid step. At 0.4 the
/// corners beside the strongly foreshortened squares of OpenCV's `left02.jpg` failed
/// (their ring reached into the next squares); 0.3 passes all 26 sample images and still
/// turns down every off-by-one grid of the 16 px motion-blur set.
const RING_FRAC: f64 = 0.3;

/// [`x_corners_ok`]'s parts: whether 70 % of all corners pass, and whether half of the
/// corners of each border line pass (top row, bottom row, left column, right column).
fn x_corner_check(img: &GrayImage, c: &[Point2<f64>], board: BoardSize) -> (bool, [bool; 4]) {
    let (w, h) = (board.cols, board.rows);
    let shape: Vec<(f64, bool, bool)> = (0..c.len())
        .map(|k| {
            let (i, j) = ((k % w) as isize, (k / w) as isize);
            let mut step = f64::INFINITY;
            for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (ii, jj) = (i + di, j + dj);
                if ii >= 0 && jj >= 0 && (ii as usize) < w && (jj as usize) < h {
                    step = step.min((c[jj as usize * w + ii as usize] - c[k]).norm());
                }
            }
            ring_shape(img, c[k], (RING_FRAC * step).max(1.5))
        })
        .collect();
    let mut contrasts: Vec<f64> = shape.iter().map(|s| s.0).collect();
    contrasts.sort_by(f64::total_cmp);
    let median = contrasts[contrasts.len() / 2];
    let pass: Vec<bool> = shape
        .iter()
        .map(|&(con, four, _)| four && con >= 0.25 * median)
        .collect();
    let half = |ks: &mut dyn Iterator<Item = usize>| {
        let (mut n, mut p) = (0usize, 0usize);
        for k in ks {
            n += 1;
            p += pass[k] as usize;
        }
        p * 2 >= n
    };
    let all = pass.iter().filter(|&&p| p).count();
    (
        all * 10 >= c.len() * 7,
        [
            half(&mut (0..w)),
            half(&mut ((h - 1) * w..h * w)),
            half(&mut (0..h).map(|j| j * w)),
            half(&mut (0..h).map(|j| j * w + w - 1)),
        ],
    )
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
///
/// Multi-scale: the grid is looked for on a reduced image (2×2 means, halved until the
/// longer side is at most [`DetectParams::max_detect_side`]), where soft edges are
/// sharper and there are fewer pixels; the corners are then refined on that level and
/// at full resolution. When the first level finds no board, one coarser level (blur
/// and motion shrink with it) and then every finer level (small boards) are tried.
/// Among all complete grids of the requested size on a level, the one covering the
/// largest image area is taken (a second, smaller board in view is ignored), the best
/// dark/bright alternation breaking ties.
pub fn find_chessboard(
    img: &GrayImage,
    board: BoardSize,
    params: &DetectParams,
) -> Result<Vec<Point2<f64>>, CalibError> {
    if board.cols < 2 || board.rows < 2 {
        return Err(CalibError::BadBoard(format!(
            "{}×{}: both numbers must be ≥ 2",
            board.cols, board.rows
        )));
    }
    let max_side = params.max_detect_side.max(MIN_LEVEL_SIDE);
    let mut start = 0usize;
    while (img.width.max(img.height) >> start) > max_side
        && (img.width.min(img.height) >> (start + 1)) >= MIN_LEVEL_SIDE
    {
        start += 1;
    }
    let mut order = vec![start];
    if (img.width.min(img.height) >> (start + 1)) >= MIN_LEVEL_SIDE {
        order.push(start + 1);
    }
    order.extend((0..start).rev());
    // Level l > 0 is pyramid[l − 1], built when first needed.
    let mut pyramid: Vec<GrayImage> = Vec::new();
    let mut failure: Option<Failure> = None;
    for level in order {
        while pyramid.len() < level {
            let next = downsample2(pyramid.last().unwrap_or(img));
            pyramid.push(next);
        }
        let im = if level == 0 { img } else { &pyramid[level - 1] };
        match find_on_level(im, board, params) {
            Ok(mut corners) => {
                // Refine on the level and on every finer one (a window of at most 5
                // pixels each side there), then at full resolution with the caller's
                // settings. Pixel centres: finer = 2·coarser + ½.
                let coarse = SubPixParams {
                    half_win: params.subpix.half_win.clamp(1, 5),
                    ..params.subpix
                };
                for l in (1..=level).rev() {
                    grid_subpix(&pyramid[l - 1], &mut corners, board, &coarse);
                    for c in corners.iter_mut() {
                        *c = Point2::new(2.0 * c.x + 0.5, 2.0 * c.y + 0.5);
                    }
                }
                grid_subpix(img, &mut corners, board, &params.subpix);
                if x_corners_ok(img, &corners, board) {
                    return Ok(corners);
                }
                let f = Failure {
                    rank: 3,
                    reason: format!(
                        "a {}×{} grid was found but at full resolution its border corners are not all chessboard corners (a row of inner corners lost in blur?)",
                        board.cols, board.rows
                    ),
                };
                if failure.as_ref().is_none_or(|g| f.rank > g.rank) {
                    failure = Some(f);
                }
            }
            Err(f) => {
                if failure.as_ref().is_none_or(|g| f.rank > g.rank) {
                    failure = Some(f);
                }
            }
        }
    }
    // Last resort for heavy (motion) blur: the full image at twice the smoothing scale.
    if params.sigma_px < BLUR_FALLBACK_SIGMA_PX {
        let coarse = DetectParams {
            sigma_px: BLUR_FALLBACK_SIGMA_PX,
            ..*params
        };
        if let Ok(mut corners) = find_on_level(img, board, &coarse) {
            grid_subpix(img, &mut corners, board, &params.subpix);
            if x_corners_ok(img, &corners, board) {
                return Ok(corners);
            }
        }
    }
    Err(CalibError::BoardNotFound {
        reason: failure.map(|f| f.reason).unwrap_or_default(),
    })
}

/// σ of the last attempt of [`find_chessboard`] on the full image (three times the
/// default: suppression window and ring three times as large), for blur that hides
/// corners on every level at the default scale. On the 16 px motion-blur set 3 px
/// recovered none of the three views lost, 4.5 px all three (at full resolution, where
/// the squares are large enough for a ring of 12–16 px).
const BLUR_FALLBACK_SIGMA_PX: f64 = 4.5;

/// Levels of the pyramid are not made smaller than this (shorter side, pixels).
const MIN_LEVEL_SIDE: usize = 120;

/// Seeds (strongest saddles not yet part of a grid) tried on one level.
const MAX_SEEDS: usize = 60;

/// Why one level gave no board; the most telling reason (highest rank) is reported.
struct Failure {
    /// 0: too few corner candidates; 1: grids smaller than the board; 2: only windows of
    /// a larger grid; 3: a grid of the right size whose squares do not alternate.
    rank: u8,
    reason: String,
}

/// Halves an image: each pixel the mean of a 2×2 block (odd last row/column dropped).
fn downsample2(img: &GrayImage) -> GrayImage {
    let (w, h) = (img.width / 2, img.height / 2);
    let mut data = vec![0.0f32; w * h];
    for y in 0..h {
        let r0 = &img.data[2 * y * img.width..];
        let r1 = &img.data[(2 * y + 1) * img.width..];
        for (x, o) in data[y * w..(y + 1) * w].iter_mut().enumerate() {
            *o = 0.25 * (r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1]);
        }
    }
    GrayImage {
        width: w,
        height: h,
        data,
    }
}

/// Area of the board's outline (shoelace over its four outer corners), pixels².
fn outline_area(c: &[Point2<f64>], board: BoardSize) -> f64 {
    let (w, r) = (board.cols, board.rows);
    let q = [c[0], c[w - 1], c[w * r - 1], c[w * (r - 1)]];
    let mut a = 0.0;
    for k in 0..4 {
        let (p, n) = (q[k], q[(k + 1) % 4]);
        a += p.x * n.y - n.x * p.y;
    }
    0.5 * a.abs()
}

/// One pyramid level: the largest complete grid of the board's size, unrefined.
fn find_on_level(
    img: &GrayImage,
    board: BoardSize,
    params: &DetectParams,
) -> Result<Vec<Point2<f64>>, Failure> {
    let (bc, br) = (board.cols, board.rows);
    let (cands, map) = saddle_candidates(img, params);
    if cands.len() < board.count() {
        return Err(Failure {
            rank: 0,
            reason: format!(
                "only {} corner-like points, a {bc}×{br} board has {} inner corners",
                cands.len(),
                board.count()
            ),
        });
    }
    let pts: Vec<Point2<f64>> = cands.iter().map(|c| c.0).collect();
    let max_dim = board.cols.max(board.rows);
    let mut best_dims = (0usize, 0usize);
    let mut failure: Option<Failure> = None;
    let mut fail = |rank: u8, reason: String| {
        if failure.as_ref().is_none_or(|f| rank > f.rank) {
            failure = Some(Failure { rank, reason });
        }
    };
    let mut consumed = vec![false; pts.len()];
    let mut found: Vec<(f64, f64, Vec<Point2<f64>>)> = Vec::new();
    let mut tried = 0;
    for seed in 0..pts.len() {
        if consumed[seed] {
            continue;
        }
        if tried >= MAX_SEEDS {
            break;
        }
        tried += 1;
        let Some(grid) = grow_grid(&pts, seed, max_dim + 1) else {
            continue;
        };
        let (gr, gc) = (grid.idx.len(), grid.idx[0].len());
        if gr * gc > best_dims.0 * best_dims.1 {
            best_dims = (gc, gr);
        }
        if gr >= 3 && gc >= 3 {
            // Seeds inside a grown grid would grow the same grid again.
            grid.idx.iter().flatten().for_each(|&i| consumed[i] = true);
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
                        fail(
                            2,
                            format!(
                                "no {bc}×{br} board on its own: every {bc}×{br} window found is part of a larger {gc}×{gr} grid of equally strong corners (a board with more inner corners, or another grid-like pattern; check --board)"
                            ),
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
                        fail(
                            2,
                            format!(
                                "no {bc}×{br} board on its own: the {bc}×{br} grid found continues beyond its edge (response ratio {ratio:.2}; a board with more inner corners, or another grid-like pattern; check --board)"
                            ),
                        );
                        continue;
                    }
                    match order_and_check(img, sub, board) {
                        Ok((score, c)) => {
                            if best.as_ref().is_none_or(|b| score > b.0) {
                                best = Some((score, c));
                            }
                        }
                        Err(r) => fail(3, r),
                    }
                }
            }
        }
        if let Some((score, corners)) = best {
            grid.idx.iter().flatten().for_each(|&i| consumed[i] = true);
            found.push((outline_area(&corners, board), score, corners));
        }
    }
    if let Some((_, _, corners)) = found
        .into_iter()
        .max_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)))
    {
        return Ok(corners);
    }
    if let Some(f) = failure {
        return Err(f);
    }
    Err(Failure {
        rank: 1,
        reason: format!(
            "no complete {bc}×{br} grid of corners: the largest grid found is {}×{} (board cut off by the image edge, too blurred, too small or partly hidden?)",
            best_dims.0, best_dims.1
        ),
    })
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
