//! The contents of a calibration's quality report, as data: per camera the per-view
//! residuals as CSV text and the coverage map as RGB pixels. The caller encodes the
//! pixels (PNG) and writes the files.

use crate::session::file_name;
use crate::{CameraResult, Coverage};
use nalgebra::Point2;

/// Widest coverage map, pixels (larger images are scaled down to it).
pub const MAP_MAX_WIDTH: u32 = 640;

/// The per-view residuals of a camera as CSV: a header `file,found,rms_px,reason`, then
/// one row per view: its file name, whether the board was found, its RMS (4 decimals;
/// empty when not used) and the reason in double quotes (quotes in it become `'`).
pub fn views_csv(cam: &CameraResult) -> String {
    let mut csv = String::from("file,found,rms_px,reason\n");
    for v in &cam.views {
        let reason = v.corners.as_ref().err().cloned().unwrap_or_default();
        csv.push_str(&format!(
            "{},{},{},\"{}\"\n",
            file_name(&v.file),
            v.corners.is_ok(),
            v.rms_px.map(|r| format!("{r:.4}")).unwrap_or_default(),
            reason.replace('"', "'")
        ));
    }
    csv
}

/// An RGB8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbMap {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `3·width·height` bytes, `[r, g, b]` per pixel, row-major.
    pub rgb: Vec<u8>,
}

const GRID: [u8; 3] = [70, 70, 70];
const EMPTY: [u8; 3] = [0, 0, 0];
const CORNER: [u8; 3] = [255, 255, 255];

/// A coverage map: the image (at most [`MAP_MAX_WIDTH`] px wide) in cells shaded by how
/// many corners were observed there (black: none, through blue to yellow: the most, on
/// a log scale), `corners` (image pixels) as small white crosses, the cell grid in grey.
pub fn coverage_map(cov: &Coverage, corners: &[Point2<f64>]) -> RgbMap {
    let scale = (f64::from(MAP_MAX_WIDTH) / f64::from(cov.width.max(1))).min(1.0);
    let (w, h) = (
        ((f64::from(cov.width) * scale).round() as u32).max(1),
        ((f64::from(cov.height) * scale).round() as u32).max(1),
    );
    let (wu, hu) = (w as usize, h as usize);
    let max = f64::from(cov.counts.iter().copied().max().unwrap_or(0).max(1));
    let mut rgb = vec![0u8; 3 * wu * hu];
    for (i, px) in rgb.chunks_exact_mut(3).enumerate() {
        let (x, y) = (i % wu, i / wu);
        let c = ((x * cov.cols) / wu).min(cov.cols.saturating_sub(1));
        let r = ((y * cov.rows) / hu).min(cov.rows.saturating_sub(1));
        let n = cov.counts.get(r * cov.cols + c).copied().unwrap_or(0);
        let edge = (x * cov.cols) % wu < cov.cols || (y * cov.rows) % hu < cov.rows;
        let colour = if edge {
            GRID
        } else if n == 0 {
            EMPTY
        } else {
            let t = f64::from(n).ln_1p() / max.ln_1p();
            [
                (40.0 + 215.0 * t) as u8,
                (60.0 + 160.0 * t) as u8,
                (160.0 * (1.0 - t)) as u8,
            ]
        };
        px.copy_from_slice(&colour);
    }
    for p in corners {
        let (x, y) = ((p.x + 0.5) * scale, (p.y + 0.5) * scale);
        // A small cross per observed corner.
        for (dx, dy) in [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)] {
            let (xx, yy) = (x.floor() as i64 + dx, y.floor() as i64 + dy);
            if xx >= 0 && yy >= 0 && xx < i64::from(w) && yy < i64::from(h) {
                let k = 3 * (yy as usize * wu + xx as usize);
                rgb[k..k + 3].copy_from_slice(&CORNER);
            }
        }
    }
    RgbMap {
        width: w,
        height: h,
        rgb,
    }
}

impl CameraResult {
    /// Every detected corner of the camera's views, in view order (the coverage map's
    /// crosses).
    pub fn found_corners(&self) -> Vec<Point2<f64>> {
        self.views
            .iter()
            .filter_map(|v| v.corners.as_ref().ok())
            .flatten()
            .copied()
            .collect()
    }
}
