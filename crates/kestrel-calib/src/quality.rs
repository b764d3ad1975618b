//! How much a camera calibration can be trusted, and what to do about it (after mrcal's
//! habit of reporting uncertainty and coverage, not just an RMS): where in the image
//! corners were observed ([`Coverage`]), and warnings with advice in words
//! ([`assess`]).
//!
//! The parameter standard deviations themselves come with the calibration
//! ([`crate::CameraCalibration::intrinsics_std`]: `σ̂²·(JᵀJ)⁻¹`, σ̂ from the residuals).

use crate::CameraCalibration;
use nalgebra::{Point2, Vector3};

/// Where in the image corners were observed: a grid of about square cells, 16 across.
#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Cells across.
    pub cols: usize,
    /// Cells down.
    pub rows: usize,
    /// Corners observed in each cell, row-major.
    pub counts: Vec<u32>,
}

/// Cells across the image of a [`Coverage`].
pub const COVERAGE_COLS: usize = 16;

impl Coverage {
    /// Counts the corners of every view by cell (corners outside the image are ignored).
    pub fn new(width: u32, height: u32, views: &[Vec<Point2<f64>>]) -> Self {
        let cols = COVERAGE_COLS;
        let rows = ((cols as f64 * height as f64 / width.max(1) as f64).round() as usize).max(1);
        let mut counts = vec![0u32; cols * rows];
        let (w, h) = (width.max(1) as f64, height.max(1) as f64);
        for p in views.iter().flatten() {
            // Pixel centres: the image spans −½ … w − ½.
            let (x, y) = ((p.x + 0.5) / w, (p.y + 0.5) / h);
            if !(0.0..1.0).contains(&x) || !(0.0..1.0).contains(&y) {
                continue;
            }
            let (c, r) = ((x * cols as f64) as usize, (y * rows as f64) as usize);
            counts[r.min(rows - 1) * cols + c.min(cols - 1)] += 1;
        }
        Coverage {
            width,
            height,
            cols,
            rows,
            counts,
        }
    }

    /// Share of the cells with at least one corner, percent.
    pub fn percent(&self) -> f64 {
        let n = self.counts.iter().filter(|&&c| c > 0).count();
        100.0 * n as f64 / self.counts.len().max(1) as f64
    }

    /// The image corners (`"top-left"`, `"top-right"`, `"bottom-left"`,
    /// `"bottom-right"`) whose region — the outer quarter of the cells along each
    /// axis — holds no observed corner. Distortion is largest there, so an unobserved
    /// image corner leaves it extrapolated.
    pub fn empty_image_corners(&self) -> Vec<&'static str> {
        let (qc, qr) = (self.cols.div_ceil(4), self.rows.div_ceil(4));
        let mut out = Vec::new();
        for (name, right, bottom) in [
            ("top-left", false, false),
            ("top-right", true, false),
            ("bottom-left", false, true),
            ("bottom-right", true, true),
        ] {
            let cs = if right {
                self.cols - qc..self.cols
            } else {
                0..qc
            };
            let rs = if bottom {
                self.rows - qr..self.rows
            } else {
                0..qr
            };
            let any = rs
                .flat_map(|r| cs.clone().map(move |c| (r, c)))
                .any(|(r, c)| self.counts[r * self.cols + c] > 0);
            if !any {
                out.push(name);
            }
        }
        out
    }
}

/// Warnings and advice about one camera's calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Quality {
    /// Share of the image where corners were observed, percent ([`Coverage::percent`]).
    pub coverage_pct: f64,
    /// Largest tilt of the board against the image plane over the views, degrees.
    pub max_tilt_deg: f64,
    /// What is wrong with the result (empty when nothing is).
    pub warnings: Vec<String>,
    /// What to do about it, in words.
    pub advice: Vec<String>,
}

/// Below this coverage (percent of the image cells) the distortion model is fitted to
/// part of the image only and extrapolated elsewhere.
pub const MIN_COVERAGE_PCT: f64 = 50.0;

/// Without a view tilted by at least this much (degrees), focal length and board
/// distance trade off against each other (Zhang's method needs views that are not
/// parallel to the image; OpenCV's guide asks for about 45°).
pub const MIN_MAX_TILT_DEG: f64 = 20.0;

/// A focal length whose σ exceeds this fraction of it is flagged as uncertain (the
/// issue's accuracy figure, 0.5 %).
pub const MAX_REL_FOCAL_STD: f64 = 0.005;

/// Views below which more views are advised (OpenCV's guide: 10–20).
pub const MIN_GOOD_VIEWS: usize = 10;

/// Reprojection RMS above which the fit itself is suspect, pixels (sharp, flat boards
/// give 0.1–0.5 px; OpenCV's samples 0.41–0.46).
pub const MAX_GOOD_RMS_PX: f64 = 1.0;

/// Warnings and advice for a calibration from `views_used` of `views_total` images
/// (`views` the corners used, in the calibration's view order).
pub fn assess(
    calib: &CameraCalibration,
    views: &[Vec<Point2<f64>>],
    views_total: usize,
) -> (Coverage, Quality) {
    let i = &calib.intrinsics;
    let cov = Coverage::new(i.width, i.height, views);
    let pct = cov.percent();
    let used = views.len();
    let mut warnings = Vec::new();
    let mut advice = Vec::new();
    if used * 2 < views_total {
        warnings.push(format!(
            "only {used} of {views_total} images were usable (fewer than half): the board was not found in the others"
        ));
        advice.push(
            "keep the whole board in view, in focus and still while each image is taken"
                .to_string(),
        );
    }
    if used < MIN_GOOD_VIEWS {
        advice.push(format!(
            "take more views ({MIN_GOOD_VIEWS}–20): {used} were usable"
        ));
    }
    if pct < MIN_COVERAGE_PCT {
        warnings.push(format!(
            "the corners cover only {pct:.0} % of the image (less than {MIN_COVERAGE_PCT:.0} %): distortion is extrapolated elsewhere"
        ));
    }
    let empty = cov.empty_image_corners();
    if !empty.is_empty() {
        advice.push(format!(
            "cover the corners of the image: no board corner was seen in the {} corner{}",
            empty.join(", "),
            if empty.len() > 1 { "s" } else { "" }
        ));
    } else if pct < MIN_COVERAGE_PCT {
        advice.push("move the board over the whole image, edges included".to_string());
    }
    let max_tilt_deg = calib
        .cam_from_board
        .iter()
        .map(|p| {
            let n = p.rotation * Vector3::z();
            n.z.abs().clamp(0.0, 1.0).acos().to_degrees()
        })
        .fold(0.0, f64::max);
    if max_tilt_deg < MIN_MAX_TILT_DEG {
        warnings.push(format!(
            "the board was never tilted by more than {max_tilt_deg:.0}° against the image: focal length and distance are poorly separated"
        ));
        advice.push(
            "tilt the board more (30–45°), to the left and right and up and down".to_string(),
        );
    }
    let s = &calib.intrinsics_std;
    for (name, f, sd) in [("fx", i.fx, s[0]), ("fy", i.fy, s[1])] {
        if sd > MAX_REL_FOCAL_STD * f {
            warnings.push(format!(
                "{name} is uncertain: {f:.1} ± {sd:.1} px (σ above {:.1} %)",
                100.0 * MAX_REL_FOCAL_STD
            ));
        }
    }
    if calib.rms_px > MAX_GOOD_RMS_PX {
        warnings.push(format!(
            "reprojection RMS {:.2} px is high (above {MAX_GOOD_RMS_PX} px)",
            calib.rms_px
        ));
        advice.push(
            "check --board and that the board is flat; drop blurred views (see the per-view RMS)"
                .to_string(),
        );
    }
    (
        cov,
        Quality {
            coverage_pct: pct,
            max_tilt_deg,
            warnings,
            advice,
        },
    )
}
