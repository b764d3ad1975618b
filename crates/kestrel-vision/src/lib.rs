//! Marker detection (paper §III-A) on RGB8 and YUYV 4:2:2 frames.
//!
//! One [`MarkerDetector`] per camera: [`MarkerDetector::new`] allocates every buffer
//! once, [`MarkerDetector::process`] runs per frame:
//!
//! 1. **Classify** — one pass over the frame (or over the regions of interest) tests
//!    every pixel against all marker colour boxes at once (a bit per class,
//!    `ylut[Y] & ulut[U] & vlut[V]`). YUYV is thresholded in its own space; RGB pixels
//!    are classified exactly (bit-identical to [`yuv_from_rgb_fixed`]); blocks of 64 and
//!    16 pixels whose channel ranges cannot reach any box are skipped whole (dark or
//!    bright background alike; on a lit background tested over bands of 16 rows at
//!    once), and the rest go through a coarse 32³ RGB table whose
//!    cells hold the mask when it is the same for every colour in the cell (exact
//!    conversion otherwise); see the `classify` module.
//! 2. **Group** — run-length connected components (8-connected) per class of the *seed*
//!    hits, then **grow** each seed component (hysteresis, the `grow` module): within a
//!    window around it, the 8-connected pixels in the class's grow box or saturated
//!    (`Y ≥` [`DetectorConfig::saturated_y`]: an over-exposed white core belongs to the
//!    coloured halo around it) join it, and enclosed holes are filled (a core just below
//!    saturation, JPEG block artefacts, noise dips). A growth that leaves its window (a
//!    bright wall, a window) falls back to the seed component.
//! 3. **Evaluate** — pixel count, bounding box, second moments. A blob is rejected when
//!    its size cannot be the marker at any plausible distance ([`MarkerClass`] radius
//!    range: specks, lamps, posters), when it fills its bounding box like a rectangle
//!    (exit sign, square sticker), when hits stick out of its circle (corners of a
//!    diamond or rotated square), or when it is neither round nor recoverable as an
//!    occluded circle.
//! 4. **Centre** — round blobs: the paper's robust centre of gravity (hits near the
//!    medians of x and y), refined to sub-pixel by a coverage-weighted soft centroid
//!    seeded by it: each pixel's colour is projected onto the line from the local
//!    background (ring median) to the marker's plateau (core median), which gives its
//!    coverage, so the anti-aliased rim counts by its share; pixels far off that line (a
//!    neighbouring marker of another colour, a vehicle part) weigh nothing. RGB uses all
//!    three channels (a blue marker is ≈ 15 DN above grey in luma but ≈ 200 DN in blue);
//!    YUYV uses luma (its chroma is shared by pixel pairs). Then the **limb check**: a
//!    circle fitted to the coverage-½ outline along rays from the soft centre; when
//!    rays end inside it (a boom or motor hides a slice of the limb, too little to make
//!    the blob non-round) the fitted centre is used and the blob flagged `recovered`.
//!    Non-round blobs: occlusion recovery — 3×3 closing of the blob's mask, edge pixels
//!    moved to the sub-pixel luma crossing, deterministic RANSAC + Kåsa + Gauss–Newton
//!    circle fit that drops edge points inside the circle and on the occluder's straight
//!    cut, and never treats the image border as an edge.
//! 5. **Choose** — at most one blob per marker: the candidate nearest the marker's last
//!    position (which must lie inside its ROI), or with no history the most marker-like
//!    (unrecovered before recovered, then roundest, then fill nearest π/4). Distinct
//!    blobs are never merged. The others are kept as alternates for the tracker, which
//!    checks them against the other cameras and the body; round blobs that failed only
//!    the outline test come last among them (see [`MarkerDetector::alternates`]).
//! 6. **Track** — the next frame searches only ROIs around found markers (or where the
//!    caller predicts them, [`MarkerDetector::process_with`] with a [`Search`] plan, e.g.
//!    the 3-D pose projected into this camera; [`Search::Skip`] for markers this camera
//!    cannot see). A marker missing from its ROI is searched in the whole frame *in the
//!    same frame* (with [`MarkerDetector::process`]; `kestrel-track` instead retries the
//!    whole rig in full only when the predicted search gives no pose). Every rejected
//!    candidate is kept with its reason ([`MarkerDetector::rejected`]).
//!
//! [`Blob2::roundness`] is `n / (4π λ₁)` (λ₁ the larger second moment of the hits, +1/12)
//! for COG blobs, the visible fraction `n / (π r²)` of the fitted circle for
//! recovered ones and, for blobs the limb check flagged, at most the share of limb rays
//! that reach the circle; all are 1 for a whole disc.
//!
//! Limits: a same-coloured disc of plausible size is indistinguishable from the marker
//! in one image (with history the nearer one wins); a square sticker under ≈ 12 px at an
//! arbitrary angle differs from the disc of equal area by ≲ 1 px and can pass; a marker
//! touching a same-coloured distractor merges with it and is rejected.

pub mod blur;
mod cc;
mod circle;
mod classify;
mod grow;
pub mod learn;
mod ray_limb;
mod rect;
mod refine;

#[cfg(test)]
mod golden_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod testutil;

pub use classify::{MAX_CLASSES, yuv_from_rgb_fixed};
pub use rect::{PxRect, merge_rects};

use cc::{Component, Labeller};
use circle::{FitParams, RecoveryScratch};
use classify::ColourLut;
use grow::{GrowScratch, Grown};
use kestrel_types::{Blob2, Detections, ImageView, MarkerSpec, PixelFormat, TimeNs, YuvBox};
use nalgebra::Point2;
use refine::{SoftScratch, Src, fceil, ffloor};

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// The image is not the size the detector was built for.
    #[error(
        "image is {got_width}x{got_height} px, expected {expected_width}x{expected_height} px (the size the detector was configured with)"
    )]
    SizeMismatch {
        /// Configured width.
        expected_width: u32,
        /// Configured height.
        expected_height: u32,
        /// Width of the image passed in.
        got_width: u32,
        /// Height of the image passed in.
        got_height: u32,
    },
    /// The buffer length does not match width, height and format.
    #[error("{format:?} image of {width}x{height} px needs {expected} bytes, buffer has {got}")]
    BufferLength {
        /// Pixel format.
        format: PixelFormat,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Bytes expected.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// A format without colour (or otherwise unsupported) was passed.
    #[error("pixel format {0:?} carries no colour; marker detection needs Rgb8 or Yuyv")]
    UnsupportedFormat(PixelFormat),
    /// YUYV needs pixel pairs.
    #[error("YUYV images need an even width, got {0}")]
    OddWidth(u32),
    /// A configuration value is out of range.
    #[error("detector config: {field} = {value}, expected {expected}")]
    InvalidConfig {
        /// Field name.
        field: &'static str,
        /// Value given.
        value: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// A marker class is invalid.
    #[error("marker class {index}: {reason}")]
    InvalidClass {
        /// Index in the class list.
        index: usize,
        /// What is wrong and what is expected.
        reason: String,
    },
}

/// Detector tuning. Every default is derived in its field's documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// ROI half-size added to `roi_radius_factor · r` around a marker's last centre, px.
    /// Default 24: a vehicle at 1 m/s, 2 m from a VGA camera with fx ≈ 554 px moves
    /// ≈ 18 px between frames at 15 FPS; 24 px leaves a third more.
    pub roi_margin_px: f64,
    /// ROI half-size per pixel of the marker's last radius. Default 2: the marker itself
    /// (1 r) plus its own size again for growth when the vehicle approaches.
    pub roi_radius_factor: f64,
    /// Relative tolerance on a class's `[min_radius_px, max_radius_px]`. Default 0.25:
    /// a sphere 30° off-axis images ≈ 1/cos 30° = 1.15× longer radially, plus lens
    /// distortion at the corners.
    pub radius_tolerance: f64,
    /// Absolute tolerance on the radius range, px. Default 0.5: the bounding box of the
    /// hits of a disc of radius r spans 2r ± 1 px (pixel quantisation). Kept small so a
    /// 3×3 speck (bounding radius 1.5) is below a marker of 3 px radius.
    pub radius_slack_px: f64,
    /// Fewest hits a blob needs. Default 5: a disc of the smallest supported radius
    /// (2.5 px, ≥ 5 px across) has ≈ π·2² ≈ 12 hits even when the box only admits the
    /// inner 2 px; 1–4 px specks of noise fall below.
    pub min_pixels: u32,
    /// Roundness `count / (4π λ₁)` (λ₁ the largest second moment, +1/12 for the pixel
    /// area) at or above which a large blob is a full disc and takes the COG path; below
    /// it occlusion recovery is tried. Default 0.8: a full disc gives 1, a disc with 40 %
    /// hidden by a straight edge ≈ 0.56, a 2:1 rectangle 0.48. Lowered for small blobs
    /// by [`DetectorConfig::roundness_slack_px`].
    pub min_roundness: f64,
    /// Size allowance of the roundness test, px: the threshold is
    /// `min_roundness − roundness_slack_px / r` for a blob of bounding-box radius `r`.
    /// Default 0.5: the roundness of a digitised disc falls with size (pixel centres
    /// inside r, random offsets: worst 0.77 at r = 2.5, 0.86 at 4, 0.90 at 5, 0.95 at 8,
    /// 0.98 at 15); the threshold (0.60, 0.68, 0.70, 0.74, 0.77) stays below all of them
    /// with noise to spare, and above a 40 % cut (≈ 0.56).
    pub roundness_slack_px: f64,
    /// Largest fill ratio `count / (w·h)` of the bounding box. Default 0.95: a disc fills
    /// π/4 ≈ 0.785, a disc cut by a straight edge at most ≈ 0.85, a digitised disc with
    /// a ≥ 8 px box (see [`DetectorConfig::fill_check_min_px`]) at most ≈ 0.92; an
    /// axis-aligned rectangle (exit sign, poster, square sticker) fills 1.
    pub max_fill: f64,
    /// Allowance of the disc fill test, px: a blob goes the COG path only if its fill
    /// ratio is at most `π/4 + 0.02 + disc_fill_slack_px / r`; fuller blobs (a rounded
    /// square sticker) must pass the circle fit. Default 0.6: digitised discs (pixel
    /// centres inside r, random offsets) fill at most π/4 plus 0.09 at r = 5, 0.07 at 8,
    /// 0.05 at 10 and 0.04 at 15, all below the bound; a whole disc sent to the fit by
    /// mistake comes back to the COG path (see `full_visible_fraction`).
    pub disc_fill_slack_px: f64,
    /// Smallest fill ratio for the COG path. Default 0.55: digitised discs with a ≥ 5 px
    /// box fill ≥ 0.6; a square rotated 45° fills 0.5 and must pass the circle fit.
    pub min_fill: f64,
    /// The fill tests apply only when both bounding-box sides have at least this many
    /// pixels. At full colour resolution 8 suffices: a hit is any pixel whose colour the box admits, which for the
    /// usual wide boxes means coverage ≳ 10–35 %, not ½. The corner pixels of a 5×5 or
    /// 6×6 box lie only ≈ 2.8–3.2 px from the centre of a disc that spans it
    /// (r ≈ 2.5–3.2), so they are covered by up to ≈ ½ and are hits: a small disc fills
    /// its box like a square (a 5×5 box of 24 or 25 hits, fill 0.96–1). At 7×7 the
    /// corner pixels' nearest points are 3.5 px from the centre of a disc of r ≤ 4, still
    /// a few % covered, enough for a loose box. From 8×8 on (corner at ≥ 4.2 px, r ≤ 4.5)
    /// they stay out. That holds at the resolution of the colour itself: webcams halve
    /// it (MJPEG 4:2:0 in both axes, YUYV 4:2:2 across), and their chroma upsampling
    /// turns a ball 8–15 px across into a rounded square of hits (measured: a 9 px blue
    /// ball of a JPEG q 80 webcam frame fills 95 % of its box). So the default is 16 px
    /// (8 chroma pixels). Below it an axis-aligned square sticker is not told from a disc
    /// (a documented limit, like small squares at any angle).
    pub fill_check_min_px: u32,
    /// Half-window of the robust COG around the medians, as a multiple of the blob's
    /// area radius `√(n/π)`. Default 1.5: every hit of a full or partly occluded disc
    /// lies within 1 r of the medians, so all of it is kept, while spurs and attached
    /// specks farther out are dropped.
    pub robust_cog_factor: f64,
    /// Pixels added to the radius for the soft-centroid window. Default 2.5: covers the
    /// anti-aliased rim (1 px) and the glow of the renderer, the ring beyond gives the
    /// background level.
    pub soft_pad_px: f64,
    /// An accepted blob must have no more than `max(2, max_outside_fraction · n)` hits
    /// farther than `r + outside_margin_px` from its centre (r: the fitted radius of a
    /// recovered circle, the area radius √(n/π) otherwise). Defaults ½ px and 0.02:
    /// hits are pixels of coverage ≳ ½, whose centres lie within r + ½ px of a true circle
    /// (+ noise); the corners of a diamond, an octagon or a rectangle stick out by more
    /// (a diamond: ≈ 6 % of its pixels beyond its area radius + 1 px).
    pub outside_margin_px: f64,
    /// Share of the radius added to both outside margins ([`DetectorConfig::outside_margin_px`],
    /// [`DetectorConfig::fit_outside_margin_px`]). Default 0.077 = (1/cos 30° − 1)/2: a
    /// sphere θ off the optical axis images as an ellipse 1/cos θ longer radially (30°,
    /// as for [`DetectorConfig::radius_tolerance`]), and a circle fitted between its
    /// axes leaves up to half the difference, ≈ 7.7 % of r, of its hits outside. On the
    /// small balls of a tracking rig that is a fraction of a pixel (0.3 px at r = 4); on
    /// a 40-px ball near a photo's corner 3 px, which the fixed margins alone call a
    /// polygon. A square's corners stick out of its area radius by ≈ 25 % of it.
    pub outside_margin_rel: f64,
    /// See [`DetectorConfig::outside_margin_px`].
    pub max_outside_fraction: f64,
    /// The margin of the same test against a *fitted* circle (occlusion recovery, limb
    /// check), px. Default 1: the fit places the circle on the ½-coverage outline from
    /// edge points, while hits end where the colour box stops admitting the blend of LED
    /// and background. With glow or lens blur spreading an edge over b ≈ 2 px (10–90 %),
    /// a box that admits anything from ≈ 25 % to 75 % coverage puts the hits' outline up
    /// to ≈ ¼ b = ½ px beyond the ½ level, and that varies around the ball with the
    /// background behind it (a dark boom, a grey wall); plus the ½ px of a pixel centre.
    pub fit_outside_margin_px: f64,
    /// The share of hits allowed outside a *fitted* circle (beyond its margin and the
    /// outline's median offset), at least 4. Default 0.04: the hits' outline on a webcam
    /// wanders by a pixel where a neighbour's glow, JPEG ringing or a Bayer fringe adds
    /// to it (a few pixels of a 60-pixel ball), while a diamond or rotated square sticks
    /// ≈ 6 % of its pixels out at its corners.
    pub max_fit_outside_fraction: f64,
    /// Smallest visible fraction `n / (π r²)` of a recovered circle (and of the limb
    /// check's share of limb rays). Default 0.5, the tracking issue's line: down to half
    /// visible a circle fit keeps the centre within ½ px; with more hidden the arc left
    /// (< 180°) leaves the radius, and so the centre along the cut's normal, poorly
    /// determined, so such a blob is rejected with its reason rather than used biased.
    pub min_visible_fraction: f64,
    /// Largest spread `(λ₁ − λ₂) / (A/π)` of a blob on the soft-centroid path: `λ₁ ≥ λ₂`
    /// the principal second moments of its coverage and `A` the number of pixels covered
    /// at least half (`refine::coverage_moments`, over the soft centroid's window around
    /// the final centre). `None`: no check. Default [`HALF_DISC_SPREAD`] =
    /// `32 / (9π²)` ≈ 0.360, a half disc's: a disc of radius `R` cut by a straight edge
    /// (a boom, a motor, the image border) at half its area has `λ∥ = R²/4` along the
    /// cut and `λ⊥ = R²/4 − (4R/3π)²` across it, so `λ₁ − λ₂ = (4R/3π)²`, over
    /// `A/π = R²/2`. Any isotropic blur (pixel box, defocus, demosaicing, a glow's halo,
    /// itself cut with the disc) adds the same variance to both moments and leaves the
    /// difference alone, and the half-coverage contour of a blurred straight edge stays
    /// on the edge, so `A` is the visible area whatever the glow (the coverage sum is
    /// not: a halo inflates it). A cut at less than half the area leaves a flatter
    /// segment whose spread per area grows as it shrinks (0.42 at 44 %, 0.55 at 31 %,
    /// 0.74 at 20 % visible); more visible, less (0.26 at 63 %, 0 whole). So a blob above
    /// it is, if a cut disc at all, less than half visible. Mostly these are the small
    /// blobs (r < 3 px, or < 3.5 px with a known radius) that the limb and known-radius
    /// fits cannot judge, their soft radius kept that of a whole ball by the glow:
    /// rejected as [`RejectReason::Elongated`] instead of used with a centre biased by
    /// ≳ ⅓ r. It catches only part of them (on the webcam preset ≈ ¼ of those accepted
    /// before): the ones just under half visible sit at the line itself, and the webcam's
    /// noise, JPEG and Bayer artefacts give whole balls `(λ₁ − λ₂) / r²` up to ≈ 0.28,
    /// above the half disc's 0.18, so no lower line would keep every whole ball.
    pub max_spread: Option<f64>,
    /// A recovered circle showing at least this fraction `n / (π r²)` is a whole disc
    /// after all (irregular mask, not occluded) and takes the soft-centroid path.
    /// Default 0.9: hits cover ≈ π r² ± perimeter·½ px for a whole disc (≥ 0.9 for
    /// r ≥ 5 px).
    pub full_visible_fraction: f64,
    /// With a known radius ([`Search::Known`]), a round blob whose area radius is below
    /// this share of it is taken as partly hidden and fitted with that radius. Default
    /// 0.9: a whole ball's hits cover its disc to within the ½-px rim (area radius
    /// ≥ 0.9 r for r ≥ 5 px with a loose box, ≈ r with a tight one), while ≥ 19 % hidden
    /// (√0.81 = 0.9) moves a plain centroid by ≳ 0.1 r.
    pub known_radius_whole: f64,
    /// Smallest known radius the known-radius fit is used for, px. Default 3.5: below
    /// it the 16 limb rays leave ≈ 11 points on the visible 70 % of a 30 %-hidden limb,
    /// too few against pixel ripple to pin the centre (measured: 1.3–1.5 px errors in 4
    /// of 40 balls of r ≈ 3.2 px; from 3.5 px up 1 in 40, see the vision tests). Below
    /// it a blob gets the limb check, as in a full search, and one taken whole is
    /// rejected as partly hidden when the area it covers at least half is below
    /// `known_radius_whole²` of the known disc. That area is what tells: a glow fills out
    /// the hits and the soft radius (and with it `kestrel-track`'s radius check), and
    /// pixelisation keeps a whole ball of r 3–3.5 px above 0.87 of its disc in 199 of
    /// 200 cases.
    pub min_known_radius_px: f64,
    /// Try occlusion recovery on non-round blobs. Default true.
    pub occlusion_recovery: bool,
    /// Smallest bounding-box radius for recovery, px. Default 3: below it the outline has
    /// too few edge pixels (≈ 2π·3 ≈ 19) for a credible circle fit.
    pub min_recovery_radius_px: f64,
    /// Radius of the square structuring element of the closing, px. Default 1 (3×3):
    /// fills single-pixel gaps from noise without rounding off the occluder's cut.
    pub closing_radius_px: u32,
    /// Largest RMS residual of the edge pixels on the fitted circle, px. Default 0.75:
    /// boundary-pixel centres scatter uniformly over ≈ 1 px around the circle (σ ≈ 0.3);
    /// 2.5σ.
    pub max_fit_rms_px: f64,
    /// Smallest share of edge pixels on the fitted circle. Default 0.5: with 40 % of the
    /// area hidden by a straight edge, ≈ 64 % of the outline is still arc; a 50 % cut
    /// leaves π/(π+2) = 61 %. A rectangle's corners give far less.
    pub min_inlier_fraction: f64,
    /// Run the limb check (see [`DetectorConfig::min_occluder_edge_pts`]) on blobs that
    /// take the soft-centroid path. Default true. Off, a thin slice of the limb hidden by
    /// a boom or a motor moves the centre by up to ≈ ½ px (the vehicle test's partly
    /// hidden markers: median 0.15 px instead of 0.08 px), or, where it leaves hits
    /// outside the blob's circle, gets the blob rejected as not circular (11 of the 40
    /// limb-check scenes of the tests), and costs ≈ ⅓ less time per tracked marker.
    pub limb_check: bool,
    /// Take the centre of a blob on the soft-centroid path from a least-squares fit of
    /// its round edge (see `refine::edge_fit`), seeded by the soft centroid. Default
    /// true. Off, the soft (coverage-weighted) centroid is the centre: it aliases a
    /// webcam's nonlinear edge profile (tone curve, clipping, glow, JPEG): median error
    /// ≈ 0.05 px on sharp renders and ≈ 0.11 px on the webcam preset, against ≈ 0.02
    /// and ≈ 0.09 px fitted; the fit costs ≈ 2 µs per tracked marker (r ≈ 9 px).
    pub edge_fit: bool,
    /// Measure each rim pixel of a ball against the background it is a blend with when
    /// the ring around the ball is not one colour (a poster's or a window's edge behind
    /// it; see `refine::SectorBg`), RGB images only. Default true, from what it measured
    /// (off → on):
    /// - a blue ball across the edge of a green poster (the test
    ///   `split_background_centres_a_ball_on_a_poster_edge`): median centre error 0.041
    ///   → 0.007 px, p90 0.079 → 0.018; with a neighbour beyond the rim instead
    ///   (`split_background_keeps_the_room_behind_a_rim_with_a_neighbour_beyond`):
    ///   unchanged;
    /// - POV-Ray sets (`kestrel track` against the truth, median / max mm): static
    ///   1.02 / 2.54 → 0.67 / 3.08, webcam 1.77 / 5.28 → 1.39 / 3.95, bright 1.90 / 7.78
    ///   → 1.90 / 6.11, path 0.81 / 2.55 → 0.72 / 1.57;
    /// - Kestrel's webcam accuracy table: webcam preset 0.963 / 13.2 → 0.909 / 8.3 mm,
    ///   circle flight 1.56 / 12.2 → 1.39 / 6.8, the single-effect rows' medians from
    ///   18 % lower (JPEG) to 6 % higher (neutral).
    pub split_background: bool,
    /// A blob rejected as no circle (not round and no circle fits its outline, or hits
    /// sticking out of its circle) is tried once more with its thin attachments cut off:
    /// a morphological opening by a square of half-size `ρ = ⌊r / 4⌋` (`r` its area
    /// radius; `ρ ≥ 2`, and `r` at least [`DetectorConfig::min_recovery_radius_px`])
    /// removes what is thinner than half a ball's radius — the LED's glow on the table
    /// under a ball, a thin object of its colour touching it — and keeps the ball (see
    /// `circle::open_blob`). When what came off reaches farther than `2ρ` from what is
    /// left (an attachment, not a polygon's corner, which the opening trims by at most
    /// `ρ √2`) and the largest piece is most of the blob, that piece is judged again and
    /// centred on the circle fitted to its outline (its soft centroid would see what was
    /// cut off); a whole one is not flagged `recovered`. Default true. Real photos
    /// (`colours_cli real_leds`): desk.png's red ball (a glow streak on the table under
    /// it) is found, 2.8 px from its hand label (r 31); Kestrel's webcam accuracy table
    /// and the POV-Ray sets are unchanged (their balls have r < 8 px, below `ρ = 2`).
    pub cut_attachments: bool,
    /// Find big balls by their limb's *edge* where their colour outline fails (see the
    /// `ray_limb` module: rays, the strongest colour edges along each, the circle on
    /// which the most of them lie). A real LED ball is not one colour — a near-white
    /// highlight on top, a lower half of the colour of the table it lights — so its
    /// colour box may hold only a band or a part of it, but its limb is an edge all
    /// round. Two uses, both for blobs of radius at least
    /// [`DetectorConfig::min_ray_limb_radius_px`]:
    /// - a blob still rejected as no circle after [`DetectorConfig::cut_attachments`],
    ///   as too little of its circle, or as elongated, is tried once more by its limb;
    /// - an untracked marker's chosen blob whose own outline is no edge (a box cut
    ///   through the shading) is replaced by the limb that contains it
    ///   (`MarkerDetector::extend_to_limbs`).
    ///
    /// A limb is taken when the edges lie on the circle on at least
    /// [`DetectorConfig::min_visible_fraction`] of the rays in one run of at least
    /// [`DetectorConfig::min_arc_deg`], at most an eighth of the rays end in a corner
    /// just beyond it (a square's corners take a third), the blob's centre of gravity
    /// lies inside it and its hits cover at least a quarter of its disc; flagged
    /// `recovered` when less than [`DetectorConfig::full_visible_fraction`] of the limb
    /// is seen. Default true. Real photos (`colours_cli real_leds`, each photo taught on
    /// itself): controllers.png's red ball (a band of it in the box, its glow on the
    /// table the colour of its lower half) found 1.1 px from its hand label, headset.png's
    /// red (spilled onto the table and the headset's plate) 1.2 px; taught on desk.png,
    /// headset.png's red (its pale upper part in the box) 1.2 px instead of 17 px. The
    /// whole teach × detect matrix: 9 → 15 of 24 balls found, 5 → 4 wrong. Kestrel's
    /// webcam accuracy table and the POV-Ray sets are unchanged (r < 8 px).
    pub ray_limb: bool,
    /// Smallest area radius a blob must have for [`DetectorConfig::ray_limb`], px.
    /// Default 8: below it, ball images are one colour up to the glow and blur of their
    /// rim (Kestrel's webcam accuracy table and the POV-Ray sets have r < 8 px and are
    /// unchanged by the fit); shading that a colour box cuts into a band needs a ball
    /// large enough to show it.
    pub min_ray_limb_radius_px: f64,
    /// Limb rays ending inside the limb check's fitted circle (by more than
    /// `max(3σ, 0.3 px)`) that mark a blob as partly hidden. Default 2: a whole disc's
    /// ray ends beyond the cut with probability ≈ 0.13 % (3σ, one-sided), so among ≤ 32
    /// rays P(≥ 2) ≈ C(32, 2)·0.0013² < 0.1 % (measured: none of 601 whole markers in
    /// the accuracy tests, 1 with a threshold of 1); a boom ½ r wide covers ≥ 2 rays at
    /// the ray spacing 2π r / 32 ≈ 0.2 r (r ≥ 3.8 px), 1–2 of the 16 rays of smaller
    /// blobs.
    pub min_occluder_edge_pts: u32,
    /// Smallest arc the fitted edge pixels must span, degrees. Default 150: a 40 % cut
    /// leaves ≈ 200°.
    pub min_arc_deg: f64,
    /// Grow each seed blob through the class's grow box and saturated pixels (see the
    /// `grow` module docs). Default true.
    pub grow: bool,
    /// Luma at or above which a pixel is *saturated* and joins any blob it touches,
    /// whatever its hue. Default 235: an LED clipped in all three channels reads
    /// Y = 255; clipped in two (R and G of a yellow-white core, B at ≥ 170), Y ≥ 0.886 ·
    /// 255 + 0.114 · 170 ≈ 245; a core clipped in its dominant channel with the others at
    /// ≥ 90 % of full scale, Y ≥ 0.9 · 255 ≈ 230. 235 sits between the last two; a grey
    /// wall lit for a short LED exposure stays far below, and a blob grown into a large
    /// bright area is abandoned for its seed (see `grow`). 255 turns it off.
    pub saturated_y: u8,
    /// Margin of the growth window around the seed blob's bounding box, as a multiple
    /// of its bounding-box radius, plus 2 px. Default 0.5: the seed admits at least the
    /// ball's core (for a white core, the ring around it, whose box is the ball's), and
    /// growth adds the soft rim, ≲ 2 px, or the paler core inside; half the radius
    /// again leaves room for a seed that covers only the inner half of a ball with a
    /// loose grow box. Growth that reaches farther is no ball.
    pub grow_margin_factor: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            roi_margin_px: 24.0,
            roi_radius_factor: 2.0,
            radius_tolerance: 0.25,
            radius_slack_px: 0.5,
            min_pixels: 5,
            min_roundness: 0.8,
            roundness_slack_px: 0.5,
            max_fill: 0.95,
            min_fill: 0.55,
            disc_fill_slack_px: 0.6,
            fill_check_min_px: 16,
            robust_cog_factor: 1.5,
            soft_pad_px: 2.5,
            outside_margin_px: 0.5,
            fit_outside_margin_px: 1.0,
            outside_margin_rel: 0.077,
            max_fit_outside_fraction: 0.04,
            max_outside_fraction: 0.02,
            min_visible_fraction: 0.5,
            max_spread: Some(HALF_DISC_SPREAD),
            full_visible_fraction: 0.9,
            occlusion_recovery: true,
            min_recovery_radius_px: 3.0,
            closing_radius_px: 1,
            max_fit_rms_px: 0.75,
            min_inlier_fraction: 0.5,
            min_arc_deg: 150.0,
            min_occluder_edge_pts: 2,
            limb_check: true,
            edge_fit: true,
            split_background: true,
            cut_attachments: true,
            ray_limb: true,
            min_ray_limb_radius_px: 8.0,
            known_radius_whole: 0.9,
            min_known_radius_px: 3.5,
            grow: true,
            saturated_y: 235,
            grow_margin_factor: 0.5,
        }
    }
}

impl DetectorConfig {
    /// The tolerances of [`DetectorConfig::ray_limb`]'s fit for `class`.
    fn ray_limb_params(&self, class: &MarkerClass) -> ray_limb::RayLimbParams {
        let (r_lo, r_hi) = self.radius_range(class);
        ray_limb::RayLimbParams {
            r_lo: r_lo.max(self.min_ray_limb_radius_px),
            r_hi,
            band_px: self.fit_outside_margin_px,
            band_rel: self.outside_margin_rel,
        }
    }

    /// Whether a circle fitted to a limb's edges is a ball's: enough of the rays (at
    /// least half of them in the image) on it, in one run of at least
    /// [`DetectorConfig::min_arc_deg`], and no more corners than a ball's surroundings
    /// make (see `ray_limb::MAX_CORNER_RAYS`).
    fn ray_limb_passes(&self, fit: &ray_limb::RayLimb) -> bool {
        2 * fit.rays >= ray_limb::RAYS
            && fit.seen() >= self.min_visible_fraction
            && fit.arc_rad >= self.min_arc_deg.to_radians()
            && fit.corners <= ray_limb::MAX_CORNER_RAYS
    }

    /// The blob of marker `marker` (`pixel_count` hits) whose ball a limb fit found:
    /// centred on its circle, its roundness the share of the limb seen, `recovered`
    /// when less than [`DetectorConfig::full_visible_fraction`] of it is.
    fn ray_limb_blob(&self, fit: &ray_limb::RayLimb, marker: usize, pixel_count: u32) -> Blob2 {
        Blob2 {
            marker,
            center_px: Point2::new(fit.cu, fit.cv),
            radius_px: fit.r,
            pixel_count,
            roundness: fit.seen().min(1.0),
            recovered: fit.seen() < self.full_visible_fraction,
            center_sigma_px: None,
        }
    }

    /// The radii a blob of `class` may have, px: the class's range widened by the
    /// radius tolerance and slack.
    fn radius_range(&self, class: &MarkerClass) -> (f64, f64) {
        (
            class.min_radius_px * (1.0 - self.radius_tolerance) - self.radius_slack_px,
            class.max_radius_px * (1.0 + self.radius_tolerance) + self.radius_slack_px,
        )
    }

    /// The outside test's margin for a blob judged against its own area radius `r`:
    /// [`DetectorConfig::outside_margin_px`], or [`DetectorConfig::outside_margin_rel`]
    /// of `r` when that is larger.
    fn area_outside_margin(&self, r: f64) -> f64 {
        self.outside_margin_px.max(self.outside_margin_rel * r)
    }

    /// The outside test's margin against a fitted circle of radius `r`:
    /// [`DetectorConfig::fit_outside_margin_px`], or
    /// [`DetectorConfig::outside_margin_rel`] of `r` when that is larger.
    fn fit_outside_margin(&self, r: f64) -> f64 {
        self.fit_outside_margin_px.max(self.outside_margin_rel * r)
    }

    fn validate(&self) -> Result<(), VisionError> {
        let pos = |field: &'static str, v: f64, allow_zero: bool| {
            if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) {
                Ok(())
            } else {
                Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    expected: if allow_zero {
                        "a finite value >= 0"
                    } else {
                        "a finite value > 0"
                    },
                })
            }
        };
        let unit = |field: &'static str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    expected: "a value in [0, 1]",
                })
            }
        };
        pos("roi_margin_px", self.roi_margin_px, true)?;
        pos("roi_radius_factor", self.roi_radius_factor, true)?;
        pos("radius_tolerance", self.radius_tolerance, true)?;
        pos("radius_slack_px", self.radius_slack_px, true)?;
        pos("robust_cog_factor", self.robust_cog_factor, false)?;
        pos("soft_pad_px", self.soft_pad_px, true)?;
        pos("min_recovery_radius_px", self.min_recovery_radius_px, true)?;
        pos("max_fit_rms_px", self.max_fit_rms_px, false)?;
        pos("min_arc_deg", self.min_arc_deg, true)?;
        pos("grow_margin_factor", self.grow_margin_factor, true)?;
        unit("min_roundness", self.min_roundness)?;
        pos("roundness_slack_px", self.roundness_slack_px, true)?;
        pos("disc_fill_slack_px", self.disc_fill_slack_px, true)?;
        pos("outside_margin_px", self.outside_margin_px, true)?;
        pos("fit_outside_margin_px", self.fit_outside_margin_px, true)?;
        unit("outside_margin_rel", self.outside_margin_rel)?;
        unit("max_fit_outside_fraction", self.max_fit_outside_fraction)?;
        unit("max_outside_fraction", self.max_outside_fraction)?;
        unit("min_visible_fraction", self.min_visible_fraction)?;
        if let Some(m) = self.max_spread {
            pos("max_spread", m, false)?;
        }
        unit("known_radius_whole", self.known_radius_whole)?;
        pos("min_known_radius_px", self.min_known_radius_px, true)?;
        unit("full_visible_fraction", self.full_visible_fraction)?;
        unit("max_fill", self.max_fill)?;
        unit("min_fill", self.min_fill)?;
        unit("min_inlier_fraction", self.min_inlier_fraction)?;
        if self.closing_radius_px > 8 {
            return Err(VisionError::InvalidConfig {
                field: "closing_radius_px",
                value: self.closing_radius_px.to_string(),
                expected: "at most 8",
            });
        }
        Ok(())
    }
}

/// What the detector looks for: one marker's colour box and plausible image radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerClass {
    /// Seed colour box; pixels inside it are this marker's *hits* and can start a blob.
    pub yuv: YuvBox,
    /// Grow colour box (contains `yuv`): pixels inside it, connected to a seed hit, join
    /// the blob (halo, anti-aliased rim). Pixels with `Y ≥`
    /// [`DetectorConfig::saturated_y`] join any blob they touch (over-exposed cores).
    pub grow: YuvBox,
    /// Smallest plausible image radius, px (marker at the largest distance).
    pub min_radius_px: f64,
    /// Largest plausible image radius, px (marker at the smallest distance).
    pub max_radius_px: f64,
    /// The ball's diameter, m, when known (from the body file). Between two found
    /// balls whose diameters are known the detector can tell that one cannot be in
    /// front of the other (see [`RejectReason::BehindOther`]); `None` skips that test.
    pub diameter_m: Option<f64>,
}

impl MarkerClass {
    /// The class of a marker seen by a camera of focal length `fx` (px) from
    /// `min_distance_m` to `max_distance_m` (metres, centre of the sphere).
    ///
    /// A sphere of radius R at distance d subtends the half-angle asin(R/d), so on the
    /// optical axis its image radius is `fx · R / √(d² − R²)`. Off-axis stretching is
    /// covered by [`DetectorConfig::radius_tolerance`].
    pub fn from_marker(
        spec: &MarkerSpec,
        fx: f64,
        min_distance_m: f64,
        max_distance_m: f64,
    ) -> Result<Self, VisionError> {
        let radius_m = 0.5 * spec.diameter_m;
        let bad = |reason: String| VisionError::InvalidClass { index: 0, reason };
        if !(fx.is_finite() && fx > 0.0) {
            return Err(bad(format!(
                "focal length fx = {fx}, expected a finite value > 0 px"
            )));
        }
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return Err(bad(format!(
                "marker '{}' diameter = {} m, expected a finite value > 0",
                spec.name, spec.diameter_m
            )));
        }
        if !(min_distance_m.is_finite()
            && max_distance_m.is_finite()
            && min_distance_m > radius_m
            && max_distance_m >= min_distance_m)
        {
            return Err(bad(format!(
                "distance range [{min_distance_m}, {max_distance_m}] m, expected finite with \
                 marker radius {radius_m} m < min <= max"
            )));
        }
        let image_radius = |d: f64| fx * radius_m / (d * d - radius_m * radius_m).sqrt();
        let class = MarkerClass {
            yuv: spec.yuv,
            grow: spec.grow_box(),
            min_radius_px: image_radius(max_distance_m),
            max_radius_px: image_radius(min_distance_m),
            diameter_m: Some(spec.diameter_m),
        };
        class.validate(0)?;
        Ok(class)
    }

    fn validate(&self, index: usize) -> Result<(), VisionError> {
        let bad = |reason: String| Err(VisionError::InvalidClass { index, reason });
        for (ch, name) in ["Y", "U", "V"].iter().enumerate() {
            if self.yuv.min[ch] > self.yuv.max[ch] {
                return bad(format!(
                    "yuv_min {name} = {} > yuv_max {name} = {}, expected min <= max",
                    self.yuv.min[ch], self.yuv.max[ch]
                ));
            }
        }
        if !(self.min_radius_px.is_finite()
            && self.max_radius_px.is_finite()
            && self.min_radius_px > 0.0
            && self.max_radius_px >= self.min_radius_px)
        {
            return bad(format!(
                "radius range [{}, {}] px, expected finite with 0 < min <= max",
                self.min_radius_px, self.max_radius_px
            ));
        }
        Ok(())
    }
}

/// The runs of component `ci`, in row order.
fn comp_runs(l: &Labeller, ci: u32) -> impl Iterator<Item = &cc::Run> + Clone {
    l.runs
        .iter()
        .zip(&l.comp_of_run)
        .filter(move |(_, c)| **c == ci)
        .map(|(r, _)| r)
}

/// Number of hits of component `ci` farther than `reach` from `(cu, cv)`.
fn hits_outside(l: &Labeller, ci: u32, cu: f64, cv: f64, reach: f64) -> u32 {
    let reach2 = reach * reach;
    comp_runs(l, ci)
        .map(|r| {
            let dy2 = (r.y as f64 - cv).powi(2);
            let inside2 = reach2 - dy2;
            if inside2 < 0.0 {
                return r.len();
            }
            // Pixels of the run within [cu − s, cu + s] are inside.
            let s = inside2.sqrt();
            let (a, b) = (r.x0 as f64, r.x1 as f64);
            let lo = a.max(fceil(cu - s));
            let hi = b.min(ffloor(cu + s));
            let inside = if hi >= lo { (hi - lo) as u32 + 1 } else { 0 };
            r.len() - inside
        })
        .sum()
}

/// How far the blob's hit outline lies beyond a circle fitted to its ½-coverage edge:
/// the median of `d − r` over the outline pixels (the ends of the runs) with
/// `d − r > −1.5` px (those on the visible arc; an occluder's cut lies farther inside),
/// at least 0. The colour box admits the LED's glow and a soft rim down to a coverage
/// below ½, so on a webcam the hits end a pixel or two beyond the edge all around; the
/// outside test measures from there. A polygon's corners stick out of that median too.
/// `d` is scratch space.
fn outline_offset(l: &Labeller, ci: u32, (cu, cv, r): (f64, f64, f64), d: &mut Vec<f64>) -> f64 {
    d.clear();
    for run in comp_runs(l, ci) {
        let dy = run.y as f64 - cv;
        for x in [run.x0, run.x1] {
            let e = (x as f64 - cu).hypot(dy) + 0.5 - r;
            if e > -1.5 {
                d.push(e);
            }
        }
    }
    if d.is_empty() {
        return 0.0;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    m.max(0.0)
}

/// Smallest opening half-size [`DetectorConfig::cut_attachments`] uses (balls of area
/// radius ≥ 8 px). A 3×3 opening takes off only one-pixel strands: what it leaves of a
/// small ball touching an object of its colour keeps part of that object, and on
/// Kestrel's webcam accuracy table (r 4–6 px) such pieces were centred 0.2–3.7 px off.
const MIN_CUT_RHO: usize = 2;

/// Smallest share of its disc a blob's hits must cover for [`DetectorConfig::ray_limb`]
/// to take the circle as its ball. A colour box holding only a band of a real ball
/// (controllers.png's red: between the highlight and the lower half) covers 0.6 of it,
/// the lit part of a shaded one (the vision tests' `shaded_ball`, brightness ≥ 0.8)
/// 0.4; a quarter leaves room for a narrower band, and a circular edge that merely
/// passes near a fragment of the marker's colour covers far less.
const RAY_LIMB_MIN_COVER: f64 = 0.25;

/// Whether `hits` of a blob cover [`RAY_LIMB_MIN_COVER`] of a disc of radius `r`.
fn ray_limb_covers(hits: u32, r: f64) -> bool {
    f64::from(hits) >= RAY_LIMB_MIN_COVER * std::f64::consts::PI * r * r
}

/// Last known image of a tracked marker.
#[derive(Debug, Clone, Copy)]
struct Track {
    u: f64,
    v: f64,
    r: f64,
}

/// Why a candidate blob of a marker's colour was not taken as the marker.
#[derive(Debug, Clone, PartialEq)]
pub enum RejectReason {
    /// Too few pixels.
    TooSmall {
        /// Pixels in the blob.
        pixels: u32,
        /// Fewest accepted.
        min: u32,
    },
    /// Its radius is outside the class's plausible range.
    RadiusOutOfRange {
        /// The blob's radius, px.
        radius_px: f64,
        /// Smallest plausible radius, px.
        min_px: f64,
        /// Largest plausible radius, px.
        max_px: f64,
    },
    /// It fills its bounding box like a rectangle.
    TooFull {
        /// Fill ratio of the bounding box.
        fill: f64,
        /// Largest accepted.
        max: f64,
    },
    /// Not round, and no circle could be fitted to its outline.
    NotRound {
        /// Roundness `n / (4π λ₁)`.
        roundness: f64,
    },
    /// Hits stick out of the fitted circle (a diamond, a polygon, a rectangle).
    NotCircular {
        /// Hits outside the circle.
        outside: u32,
    },
    /// Too little of the circle is visible for an unbiased centre.
    TooHidden {
        /// Visible fraction of the fitted circle.
        visible: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// Its coverage is elongated like a disc cut at less than half its area (see
    /// [`DetectorConfig::max_spread`]).
    Elongated {
        /// `(λ₁ − λ₂) / (A/π)` of its coverage.
        spread: f64,
        /// Largest accepted.
        max: f64,
    },
    /// The core its centre was measured on (the soft centroid's plateau colour) is
    /// another marker's colour and not its own, nor saturated: the blob is that
    /// marker's ball with a rim blended into this marker's box (a red rim over a green
    /// background reads yellow), not this marker.
    ForeignCore {
        /// Index of the class whose seed box admits the core colour.
        other: usize,
    },
    /// Rounder than [`DetectorConfig::min_roundness`] only within the small-blob slack,
    /// or taken for a whole disc by a circle fit, and its coverage-weighted centre
    /// strays from its robust centre of gravity (or cannot be computed): no centre to
    /// trust (a neighbour's light in the window, a hidden part).
    UncertainCentre {
        /// Roundness of its hits.
        roundness: f64,
    },
    /// Most of its disc lies inside another found marker's disc in front of which it
    /// cannot be (its image is smaller than a ball of its diameter in front would be):
    /// a fragment of that ball's rim read as this colour, or this ball more than
    /// [`DetectorConfig::min_visible_fraction`] hidden behind it (centre biased).
    BehindOther {
        /// Index of the class whose disc covers it.
        other: usize,
        /// Share of its disc inside the other's.
        covered: f64,
    },
    /// Touches the border of its search region (cut: searched again in full).
    CutByRegion,
    /// A plausible marker, but another candidate of the same colour was preferred.
    RunnerUp,
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RejectReason::TooSmall { pixels, min } => {
                write!(f, "too small: {pixels} px < {min} px")
            }
            RejectReason::RadiusOutOfRange {
                radius_px,
                min_px,
                max_px,
            } => write!(
                f,
                "radius {radius_px:.1} px outside the plausible {min_px:.1}..{max_px:.1} px"
            ),
            RejectReason::TooFull { fill, max } => write!(
                f,
                "fills {:.0} % of its bounding box (> {:.0} %): a rectangle, not a ball",
                fill * 100.0,
                max * 100.0
            ),
            RejectReason::NotRound { roundness } => write!(
                f,
                "not round (roundness {roundness:.2}) and no circle fits its outline"
            ),
            RejectReason::NotCircular { outside } => {
                write!(f, "{outside} px stick out of the fitted circle: not a ball")
            }
            RejectReason::TooHidden { visible, min } => write!(
                f,
                "only {:.0} % of the circle visible (< {:.0} %): centre would be biased",
                visible * 100.0,
                min * 100.0
            ),
            RejectReason::Elongated { spread, max } => write!(
                f,
                "elongated (spread {spread:.2} > {max:.2}, a half disc's): less than half \
                 visible, centre would be biased"
            ),
            RejectReason::ForeignCore { other } => write!(
                f,
                "its core has the colour of the body's marker {other}, not its own: that \
                 marker's ball inside a rim of this colour, not this marker"
            ),
            RejectReason::UncertainCentre { roundness } => write!(
                f,
                "roundness {roundness:.2} and its coverage centre strays from its centre of \
                 gravity: no centre to trust"
            ),
            RejectReason::BehindOther { other, covered } => write!(
                f,
                "{:.0} % of its disc lies inside the disc of the body's marker {other}, \
                 which it cannot be in front of: a fragment of that ball, or hidden behind it",
                covered * 100.0
            ),
            RejectReason::CutByRegion => write!(f, "cut by the border of its search region"),
            RejectReason::RunnerUp => {
                write!(f, "a plausible ball, but another of this colour was chosen")
            }
        }
    }
}

/// Smallest share of a known radius ([`Search::Known`]) that a limb check's circle may
/// have. A sphere's image is never narrower than `f·R/depth`, the radius a pose
/// predicts (on the axis it is that circle; off the axis an ellipse whose minor
/// semi-axis it is), and the limb fit measures a whole limb's radius to ≈ 0.2–0.3 px
/// at r ≈ 3 px: a circle 10 % smaller than predicted was fitted to the curve of a cut,
/// not to the ball (measured on balls of r 3–3.5 px 45–60 % hidden: such fits, 0.8–0.9
/// of the radius, put the centre 0.56–0.74 px off).
const KNOWN_LIMB_MIN_RATIO: f64 = 0.9;

/// `(λ₁ − λ₂) / (A/π)` of a half disc (area `A`, radius `R`): `(4R/3π)² / (R²/2)` =
/// `32 / (9π²)` (see [`DetectorConfig::max_spread`]).
pub const HALF_DISC_SPREAD: f64 = 32.0 / (9.0 * std::f64::consts::PI * std::f64::consts::PI);

/// A candidate blob of a marker's colour that was not taken (see
/// [`MarkerDetector::rejected`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// Marker index (the class whose colour it has).
    pub marker: usize,
    /// Centre of the blob (its bounding-box centre when no better centre was computed), px.
    pub center_px: Point2<f64>,
    /// Rough radius, px.
    pub radius_px: f64,
    /// Why it was not taken.
    pub reason: RejectReason,
}

/// Where to look for one marker in the next frame (see [`MarkerDetector::process_with`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// The detector's own memory: the ROI around the marker's last image, or the whole
    /// frame when it has none.
    Auto,
    /// Around a predicted image (e.g. the 3-D pose projected into this camera).
    Near {
        /// Predicted centre, px.
        center_px: Point2<f64>,
        /// Predicted radius, px.
        radius_px: f64,
    },
    /// Around a predicted image whose radius is known (a pose predicts `f·R/depth`): a
    /// blob there that is smaller than the prediction or not round is a partly hidden
    /// ball, and its centre is fitted as a circle of this radius through its visible
    /// limb (flagged `recovered`; rejected when less than
    /// [`DetectorConfig::min_visible_fraction`] of the disc shows).
    Known {
        /// Predicted centre, px.
        center_px: Point2<f64>,
        /// Predicted radius, px.
        radius_px: f64,
    },
    /// The whole frame, with no history.
    Full,
    /// Not at all (the marker cannot be in this image).
    Skip,
}

/// Class masks of one pixel: bit `k` set when marker class `k`'s box admits it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PixelClasses {
    /// Seed boxes (a hit that can start a blob).
    pub seed: u16,
    /// Grow boxes (may join a blob that a seed started).
    pub grow: u16,
}

#[derive(Debug, Clone)]
struct Candidate {
    blob: Blob2,
    score: f64,
    /// Round by its moments but its outline failed the shape test
    /// ([`RejectReason::NotCircular`], already listed in `rejected`): never chosen here,
    /// kept as an alternate after the plausible runners-up so that the tracker can use it
    /// when the other cameras and the body's geometry confirm it. An LED's glow over a
    /// dark boom or a bright wall bends its colour outline by a pixel on one side, which
    /// the shape test cannot tell from a polygon's corner.
    suspect: bool,
}

/// Score added to a suspect candidate (see `Candidate::suspect`): it sorts after every
/// runner-up of its marker (scores are pixel distances or shape terms ≲ 12).
const SUSPECT_PENALTY: f64 = 1.0e6;

/// Most runner-up candidates kept per marker (see [`MarkerDetector::alternates`]).
pub const MAX_ALTERNATES: usize = 3;

/// Per-camera marker detector with ROI tracking state (see the crate docs).
#[derive(Debug)]
pub struct MarkerDetector {
    config: DetectorConfig,
    classes: Vec<MarkerClass>,
    width: u32,
    height: u32,
    camera: usize,
    /// The seed boxes' table and the grow boxes' (with the saturated box), shared by
    /// the detectors of a rig whose classes have the same boxes
    /// ([`MarkerDetector::new_sharing`]).
    lut: std::sync::Arc<ColourLut>,
    grow_lut: std::sync::Arc<ColourLut>,
    /// The boxes those tables were built from.
    table_boxes: (Vec<YuvBox>, Vec<YuvBox>),
    sat_bit: Option<u32>,
    labeller: Labeller,
    grown: Labeller,
    grow_scratch: GrowScratch,
    claimed: Vec<cc::Run>,
    rejected: Vec<Rejected>,
    plan: Vec<Search>,
    full_pass: bool,
    row_mask: Vec<u16>,
    band: classify::Band,
    tracks: Vec<Option<Track>>,
    rois: Vec<Option<PxRect>>,
    best: Vec<Option<Candidate>>,
    alt_scratch: Vec<Candidate>,
    alternates: Vec<Blob2>,
    rects: Vec<PxRect>,
    hist: Vec<i64>,
    offsets: Vec<f64>,
    soft: SoftScratch,
    rec: RecoveryScratch,
    /// The opened blob of [`DetectorConfig::cut_attachments`].
    opened: Labeller,
    /// Buffers of [`DetectorConfig::ray_limb`].
    ray_limb: ray_limb::RayLimbScratch,
    /// The reason of the rejection the last `consider` call made, if any.
    last_reject: Option<RejectReason>,
}

impl MarkerDetector {
    /// A detector for `width × height` frames looking for `classes` (one per marker, in
    /// body order; `Blob2::marker` is the index into this list). Allocates all buffers.
    ///
    /// # Errors
    /// [`VisionError::InvalidConfig`] for a configuration value out of range, a zero or
    /// huge image size, or more than [`MAX_CLASSES`] classes; [`VisionError::InvalidClass`]
    /// for a colour box with `min > max` or a radius range that is not `0 < min <= max`.
    pub fn new(
        config: DetectorConfig,
        classes: Vec<MarkerClass>,
        width: u32,
        height: u32,
    ) -> Result<Self, VisionError> {
        Self::build(config, classes, width, height, None)
    }

    /// [`MarkerDetector::new`], taking the colour tables of `other` when its classes
    /// have the same seed and grow boxes (and the same saturation level): the cameras of
    /// a rig look for the same colours, and one table each (32 KB of cells) instead of
    /// one per camera keeps more of every detector's data in the core's caches. With
    /// other boxes the tables are built as by `new`; the result is the same either way.
    ///
    /// # Errors
    /// As [`MarkerDetector::new`].
    pub fn new_sharing(
        config: DetectorConfig,
        classes: Vec<MarkerClass>,
        width: u32,
        height: u32,
        other: &MarkerDetector,
    ) -> Result<Self, VisionError> {
        Self::build(config, classes, width, height, Some(other))
    }

    /// Whether this detector uses the colour tables of `other` (the same allocation).
    pub fn shares_tables_with(&self, other: &MarkerDetector) -> bool {
        std::sync::Arc::ptr_eq(&self.lut, &other.lut)
            && std::sync::Arc::ptr_eq(&self.grow_lut, &other.grow_lut)
    }

    fn build(
        config: DetectorConfig,
        classes: Vec<MarkerClass>,
        width: u32,
        height: u32,
        tables_of: Option<&MarkerDetector>,
    ) -> Result<Self, VisionError> {
        config.validate()?;
        if width == 0 || height == 0 || width > 1 << 15 || height > 1 << 15 {
            return Err(VisionError::InvalidConfig {
                field: "width x height",
                value: format!("{width}x{height}"),
                expected: "1..=32768 px each",
            });
        }
        if classes.len() > MAX_CLASSES {
            return Err(VisionError::InvalidConfig {
                field: "classes",
                value: classes.len().to_string(),
                expected: "at most 16 marker classes",
            });
        }
        for (i, c) in classes.iter().enumerate() {
            c.validate(i)?;
        }
        let boxes: Vec<YuvBox> = classes.iter().map(|c| c.yuv).collect();
        let n = classes.len();
        let mut grow_boxes: Vec<YuvBox> = classes.iter().map(|c| c.grow).collect();
        // The saturated box takes the first free class bit (none free with 16 classes:
        // saturated pixels then join no blob).
        let sat_bit = (n < MAX_CLASSES && config.saturated_y < 255).then(|| {
            grow_boxes.push(YuvBox {
                min: [config.saturated_y, 0, 0],
                max: [255, 255, 255],
            });
            n as u32
        });
        let max_r = classes
            .iter()
            .map(|c| c.max_radius_px * (1.0 + config.radius_tolerance) + config.radius_slack_px)
            .fold(0.0, f64::max)
            // No ball can show a radius larger than half the image's diagonal: every
            // buffer sized by the radius is bounded by the image, whatever the config.
            .min(0.5 * (width as f64).hypot(height as f64));
        let win = (2.0 * (max_r + config.soft_pad_px + 4.0)).ceil() as usize;
        let mut soft = SoftScratch::new();
        soft.reserve(win);
        let (lut, grow_lut) = match tables_of {
            Some(o) if o.table_boxes.0 == boxes && o.table_boxes.1 == grow_boxes => {
                (o.lut.clone(), o.grow_lut.clone())
            }
            _ => (
                std::sync::Arc::new(ColourLut::new(&boxes)),
                std::sync::Arc::new(ColourLut::new(&grow_boxes)),
            ),
        };
        Ok(MarkerDetector {
            config,
            classes,
            width,
            height,
            camera: 0,
            lut,
            grow_lut,
            table_boxes: (boxes, grow_boxes),
            sat_bit,
            labeller: Labeller::new(width as usize, n, 8 * height as usize + 1024),
            grown: Labeller::new(width as usize, n, 4 * win + 64),
            grow_scratch: GrowScratch::default(),
            claimed: Vec::with_capacity(256),
            rejected: Vec::with_capacity(64),
            plan: vec![Search::Auto; n],
            full_pass: false,
            row_mask: vec![0; width as usize],
            band: classify::Band::new(3 * width as usize),
            tracks: vec![None; n],
            rois: vec![None; n],
            best: vec![None; n],
            alt_scratch: Vec::with_capacity(4 * n),
            alternates: Vec::with_capacity(MAX_ALTERNATES * n),
            rects: Vec::with_capacity(n + 1),
            hist: Vec::with_capacity(3 * win),
            offsets: Vec::with_capacity(4 * win),
            soft,
            rec: RecoveryScratch::default(),
            opened: Labeller::new(width as usize, n, 4 * win + 64),
            ray_limb: ray_limb::RayLimbScratch::default(),
            last_reject: None,
        })
    }

    /// Sets the camera index written into [`Detections::camera`] (default 0).
    pub fn set_camera(&mut self, camera: usize) {
        self.camera = camera;
    }

    /// Forgets all ROIs: the next frame is a full-frame search with no history.
    pub fn reset(&mut self) {
        self.tracks.iter_mut().for_each(|t| *t = None);
    }

    /// The configuration in use.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// The marker classes, in `Blob2::marker` order.
    pub fn classes(&self) -> &[MarkerClass] {
        &self.classes
    }

    /// Whether the next frame searches only ROIs (every marker currently tracked).
    pub fn tracking_all(&self) -> bool {
        !self.tracks.is_empty() && self.tracks.iter().all(Option::is_some)
    }

    /// Detects the markers in one frame captured at `t_ns`: at most one [`Blob2`] per
    /// class, sorted by marker index. Updates the ROI state.
    ///
    /// # Errors
    /// [`VisionError::UnsupportedFormat`] for `Gray8`, [`VisionError::SizeMismatch`] for
    /// an image of another size than configured, [`VisionError::OddWidth`] for YUYV of
    /// odd width, [`VisionError::BufferLength`] when `data` is not `height` rows of
    /// `format.row_bytes(width)` bytes. The ROI state is untouched on error.
    pub fn process(
        &mut self,
        image: &ImageView<'_>,
        t_ns: TimeNs,
    ) -> Result<Detections, VisionError> {
        self.plan.iter_mut().for_each(|p| *p = Search::Auto);
        self.run(image, t_ns, true)
    }

    /// Like [`MarkerDetector::process`], but with a search plan per marker (body order;
    /// missing entries are [`Search::Auto`]) — e.g. each marker's image predicted from
    /// the 3-D pose, or [`Search::Skip`] where it cannot be seen. With `fallback`, a
    /// marker not found where it was looked for is searched in the whole frame in the
    /// same frame; without it, the caller decides (see `kestrel-track`).
    ///
    /// # Errors
    /// As [`MarkerDetector::process`].
    pub fn process_with(
        &mut self,
        image: &ImageView<'_>,
        t_ns: TimeNs,
        plan: &[Search],
        fallback: bool,
    ) -> Result<Detections, VisionError> {
        for (k, p) in self.plan.iter_mut().enumerate() {
            *p = plan.get(k).copied().unwrap_or(Search::Auto);
        }
        self.run(image, t_ns, fallback)
    }

    /// The candidates of the last frame that were not taken, and why (runner-ups
    /// included). For diagnosis (`kestrel detect`); costs nothing extra.
    pub fn rejected(&self) -> &[Rejected] {
        &self.rejected
    }

    /// Whether the last frame searched the whole image for some marker.
    pub fn searched_full_frame(&self) -> bool {
        self.full_pass
    }

    /// The classes whose seed and grow boxes admit one `[Y, U, V]` pixel.
    pub fn pixel_classes(&self, yuv: [u8; 3]) -> PixelClasses {
        let [y, u, v] = [yuv[0] as usize, yuv[1] as usize, yuv[2] as usize];
        let n_mask = if self.classes.len() >= 16 {
            u16::MAX
        } else {
            (1u16 << self.classes.len()) - 1
        };
        PixelClasses {
            seed: self.lut.y[y] & self.lut.u[u] & self.lut.v[v],
            grow: self.grow_lut.y[y] & self.grow_lut.u[u] & self.grow_lut.v[v] & n_mask,
        }
    }

    fn run(
        &mut self,
        image: &ImageView<'_>,
        t_ns: TimeNs,
        fallback: bool,
    ) -> Result<Detections, VisionError> {
        let yuyv = match image.format {
            PixelFormat::Rgb8 => false,
            PixelFormat::Yuyv => true,
            other => return Err(VisionError::UnsupportedFormat(other)),
        };
        if image.width != self.width || image.height != self.height {
            return Err(VisionError::SizeMismatch {
                expected_width: self.width,
                expected_height: self.height,
                got_width: image.width,
                got_height: image.height,
            });
        }
        if yuyv && !image.width.is_multiple_of(2) {
            return Err(VisionError::OddWidth(image.width));
        }
        let row_bytes = image.format.row_bytes(image.width);
        let expected = row_bytes * image.height as usize;
        if image.data.len() != expected {
            return Err(VisionError::BufferLength {
                format: image.format,
                width: image.width,
                height: image.height,
                expected,
                got: image.data.len(),
            });
        }
        let (w, h) = (self.width as usize, self.height as usize);
        let src = Src {
            data: image.data,
            width: w,
            height: h,
            yuyv,
        };
        self.best.iter_mut().for_each(|b| *b = None);
        self.alt_scratch.clear();
        self.rejected.clear();
        self.claimed.clear();
        let wanted = self.plan_regions(yuyv);
        self.scan_rects(&src, row_bytes, wanted);
        // A marker missing from its ROI is searched in the whole frame in this frame
        // (the vehicle jumped, a frame was lost, the prediction was wrong).
        if fallback {
            let missing: u16 = (0..self.classes.len())
                .filter(|&k| self.rois[k].is_some() && self.best[k].is_none())
                .fold(0, |m, k| m | (1 << k));
            if missing != 0 {
                for k in 0..self.classes.len() {
                    if missing & (1 << k) != 0 {
                        self.rois[k] = None;
                        self.tracks[k] = None;
                    }
                }
                self.claimed.clear();
                if self.full_pass {
                    // The whole frame is labelled already: look at the missing classes'
                    // blobs again, now without their ROIs.
                    self.consider_labelled(&src, missing);
                } else {
                    self.rects.clear();
                    self.rects.push(PxRect::full(w, h));
                    self.full_pass = true;
                    self.scan_rects(&src, row_bytes, missing);
                }
            }
        }
        self.prefer_wholes_to_parts();
        if self.config.ray_limb {
            self.extend_to_limbs(&src);
        }
        self.reject_behind_others();
        let mut out = Detections {
            camera: self.camera,
            t_ns,
            blobs: Vec::with_capacity(self.classes.len()),
        };
        for (k, best) in self.best.iter_mut().enumerate() {
            self.tracks[k] = best.as_ref().map(|c| Track {
                u: c.blob.center_px.x,
                v: c.blob.center_px.y,
                r: c.blob.radius_px,
            });
            if let Some(c) = best.take() {
                out.blobs.push(c.blob);
            }
        }
        // Runner-up candidates, best first per marker, at most MAX_ALTERNATES each.
        self.alt_scratch.sort_by(|a, b| {
            a.blob
                .marker
                .cmp(&b.blob.marker)
                .then(a.score.total_cmp(&b.score))
        });
        self.alternates.clear();
        let mut last = (usize::MAX, 0usize);
        for c in &self.alt_scratch {
            let n = if c.blob.marker == last.0 {
                last.1 + 1
            } else {
                1
            };
            last = (c.blob.marker, n);
            if n <= MAX_ALTERNATES {
                self.alternates.push(c.blob.clone());
            }
            if c.suspect {
                // Listed with its own reason already.
                continue;
            }
            self.rejected.push(Rejected {
                marker: c.blob.marker,
                center_px: c.blob.center_px,
                radius_px: c.blob.radius_px,
                reason: RejectReason::RunnerUp,
            });
        }
        Ok(out)
    }

    /// For each untracked marker, replaces the chosen blob by a larger plausible
    /// candidate of the same marker whose disc overlaps it, until none does. A marker
    /// class has one ball, so two of its candidates that overlap in the image are at
    /// most one ball: the larger, with the smaller a piece of it (an over-exposed
    /// highlight's rim, a lit patch of the glow beside it, the part of a ball on one
    /// side of a wire) — round on its own and whole, so the shape score alone prefers
    /// it to the ball that explains it, when that ball is partly hidden and recovered
    /// by a circle fit. A tracked marker keeps its choice by distance (see
    /// `MarkerDetector::score`).
    fn prefer_wholes_to_parts(&mut self) {
        for k in 0..self.best.len() {
            if self.tracks.get(k).copied().flatten().is_some() {
                continue;
            }
            while let Some(best) = &self.best[k] {
                let (p, r) = (best.blob.center_px, best.blob.radius_px);
                let larger = self
                    .alt_scratch
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| {
                        c.blob.marker == k
                            && !c.suspect
                            && c.blob.radius_px > r
                            && (c.blob.center_px - p).norm() < c.blob.radius_px + r
                    })
                    .max_by(|a, b| a.1.blob.radius_px.total_cmp(&b.1.blob.radius_px))
                    .map(|(i, _)| i);
                let Some(i) = larger else {
                    break;
                };
                let whole = self.alt_scratch.swap_remove(i);
                if let Some(part) = self.best[k].replace(whole) {
                    self.alt_scratch.push(part);
                }
            }
        }
    }

    /// For each untracked marker whose chosen blob has a radius of at least
    /// [`DetectorConfig::min_ray_limb_radius_px`] and no limb of its own (fewer than
    /// [`DetectorConfig::min_visible_fraction`] of the rays from its centre meet an edge
    /// on its circle: its outline is where a colour box cut through shading, not an
    /// edge), the ball's limb by its edge ([`DetectorConfig::ray_limb`]): when a circle
    /// passing the same tests as the retry's contains the blob's and is larger, it is the
    /// ball, the blob the part of it the colour box holds (headset.png's red ball seen
    /// with desk.png's boxes: its pale upper part, r 33 px, 17 px from the label; the
    /// limb: r 46 px, 1.2 px from it). A tracked marker keeps its blob (its ROI follows
    /// what it tracked; the pose checks the radius).
    fn extend_to_limbs(&mut self, src: &Src<'_>) {
        let cfg = self.config;
        for k in 0..self.best.len() {
            if self.tracks.get(k).copied().flatten().is_some() {
                continue;
            }
            let (Some(best), Some(class)) = (&self.best[k], self.classes.get(k).copied()) else {
                continue;
            };
            let b = &best.blob;
            let (bu, bv, br) = (b.center_px.x, b.center_px.y, b.radius_px);
            if br < cfg.min_ray_limb_radius_px {
                continue;
            }
            let params = cfg.ray_limb_params(&class);
            if ray_limb::seen_on(src, (bu, bv, br), &params, &mut self.ray_limb)
                >= cfg.min_visible_fraction
            {
                continue;
            }
            let Some(fit) =
                ray_limb::fit(src, (bu, bv), 3.0 * br + 2.0, &params, &mut self.ray_limb)
            else {
                continue;
            };
            let band = params.band(fit.r);
            let inside = (fit.cu - bu).hypot(fit.cv - bv) + br <= fit.r + band;
            if !(cfg.ray_limb_passes(&fit)
                && inside
                && fit.r > br + band
                && ray_limb_covers(b.pixel_count, fit.r))
            {
                continue;
            }
            if let Some(c) = self.best[k].as_mut() {
                c.blob = cfg.ray_limb_blob(&fit, k, c.blob.pixel_count);
            }
        }
    }

    /// Drops each chosen blob that lies mostly inside another chosen blob's disc and
    /// cannot be in front of it ([`RejectReason::BehindOther`]). A ball in front of
    /// another is nearer, so its image is at least as large as the other's scaled by
    /// their diameters (`r_k ≥ r_j · d_k / d_j`); a smaller one is behind it, and with
    /// more than `1 −` [`DetectorConfig::min_visible_fraction`] of its disc inside the
    /// other's it is either hidden past the point where its centre can be trusted or
    /// not a ball at all (a rim of the other ball whose blend reads as this colour).
    fn reject_behind_others(&mut self) {
        let max_covered = 1.0 - self.config.min_visible_fraction;
        for k in 0..self.best.len() {
            let (Some(ck), Some(dk)) = (&self.best[k], self.classes[k].diameter_m) else {
                continue;
            };
            let (pk, rk) = (ck.blob.center_px, ck.blob.radius_px);
            let behind = (0..self.best.len()).find_map(|j| {
                let cj = self.best[j].as_ref().filter(|_| j != k)?;
                let dj = self.classes[j].diameter_m?;
                let rj = cj.blob.radius_px;
                if rk >= rj * dk / dj {
                    return None;
                }
                let covered = disc_overlap((pk - cj.blob.center_px).norm(), rk, rj)
                    / (std::f64::consts::PI * rk * rk);
                (covered > max_covered).then_some((j, covered))
            });
            if let Some((other, covered)) = behind
                && let Some(c) = self.best[k].take()
            {
                self.rejected.push(Rejected {
                    marker: k,
                    center_px: c.blob.center_px,
                    radius_px: c.blob.radius_px,
                    reason: RejectReason::BehindOther { other, covered },
                });
            }
        }
    }

    /// The plausible candidates of the last [`MarkerDetector::process`] call that lost to
    /// the chosen blob of their marker (a same-colour lookalike, or the real marker when a
    /// lookalike won), best first per marker, at most [`MAX_ALTERNATES`] per marker. A
    /// single image cannot tell a same-size, same-colour lookalike from the marker; the
    /// tracker decides between them with the other cameras and the body's geometry.
    /// After those come *suspects*: blobs round by their moments whose outline failed the
    /// shape test (listed in [`MarkerDetector::rejected`] as
    /// [`RejectReason::NotCircular`]), with the whole-disc centre; never chosen by the
    /// detector itself.
    pub fn alternates(&self) -> &[Blob2] {
        &self.alternates
    }

    /// Makes `blob` the marker's tracked image (its ROI for the next frame), e.g. when
    /// the tracker chose an alternate over the detector's pick.
    pub fn adopt(&mut self, blob: &Blob2) {
        if let Some(t) = self.tracks.get_mut(blob.marker) {
            *t = Some(Track {
                u: blob.center_px.x,
                v: blob.center_px.y,
                r: blob.radius_px,
            });
        }
    }

    /// Forgets the tracked image of `marker` (the tracker found it inconsistent): the
    /// next frame searches for it in the whole image.
    pub fn forget(&mut self, marker: usize) {
        if let Some(t) = self.tracks.get_mut(marker) {
            *t = None;
        }
    }

    /// Fills `self.rects` (disjoint regions to scan) and `self.rois` (per-class ROI) from
    /// `self.plan` and the tracks; returns the mask of classes to look for.
    fn plan_regions(&mut self, yuyv: bool) -> u16 {
        let (w, h) = (self.width as usize, self.height as usize);
        self.rects.clear();
        self.full_pass = false;
        let full = PxRect::full(w, h);
        let mut wanted = 0u16;
        let mut need_full = false;
        for k in 0..self.classes.len() {
            let track = match self.plan[k] {
                Search::Auto => self.tracks[k],
                Search::Near {
                    center_px,
                    radius_px,
                }
                | Search::Known {
                    center_px,
                    radius_px,
                } => Some(Track {
                    u: center_px.x,
                    v: center_px.y,
                    r: radius_px.max(0.0),
                }),
                Search::Full => None,
                Search::Skip => {
                    self.rois[k] = None;
                    self.tracks[k] = None;
                    continue;
                }
            };
            wanted |= 1 << k;
            self.tracks[k] = track;
            self.rois[k] = track.and_then(|t| {
                let half = self.config.roi_radius_factor * t.r + self.config.roi_margin_px;
                if !(t.u.is_finite() && t.v.is_finite() && half.is_finite()) {
                    return None;
                }
                let clampi = |x: f64, hi: usize| x.clamp(0.0, hi as f64) as usize;
                let mut r = PxRect {
                    u0: clampi((t.u - half).floor(), w),
                    v0: clampi((t.v - half).floor(), h),
                    u1: clampi((t.u + half).ceil() + 1.0, w),
                    v1: clampi((t.v + half).ceil() + 1.0, h),
                };
                if yuyv {
                    r.u0 &= !1;
                    r.u1 = (r.u1 + 1).min(w) & !1;
                }
                (!r.is_empty()).then_some(r)
            });
            if self.rois[k].is_none() {
                self.tracks[k] = None;
                need_full = true;
            }
        }
        if wanted == 0 {
            return 0;
        }
        if need_full {
            self.rects.push(full);
            self.full_pass = true;
            return wanted;
        }
        for r in self.rois.iter().flatten() {
            self.rects.push(*r);
        }
        // Disjoint rectangles, so no pixel is classified twice.
        merge_rects(&mut self.rects);
        wanted
    }

    /// Scans every rectangle of `self.rects` and considers the blobs of the `wanted`
    /// classes.
    fn scan_rects(&mut self, src: &Src<'_>, row_bytes: usize, wanted: u16) {
        for ri in 0..self.rects.len() {
            let rect = self.rects[ri];
            self.scan_region(src, rect, row_bytes);
            self.labeller.finish();
            self.consider_labelled(src, wanted);
        }
    }

    /// Grows and considers every labelled seed component of the `wanted` classes.
    fn consider_labelled(&mut self, src: &Src<'_>, wanted: u16) {
        let seeds = std::mem::take(&mut self.labeller);
        for (ci, comp) in seeds.comps.iter().enumerate() {
            if wanted & (1 << comp.class) != 0 {
                self.seed(src, &seeds, ci, comp);
            }
        }
        self.labeller = seeds;
    }

    /// Grows one seed component (unless already part of a grown blob) and considers the
    /// result.
    fn seed(&mut self, src: &Src<'_>, seeds: &Labeller, ci: usize, comp: &Component) {
        let k = comp.class;
        let cfg = self.config;
        let Some(class) = self.classes.get(k as usize).copied() else {
            return;
        };
        // Specks: too few seed hits to be a ball (see `DetectorConfig::min_pixels`).
        if comp.count < cfg.min_pixels {
            return;
        }
        if self.claimed.iter().any(|r| r.class == k) {
            let first = comp_runs(seeds, ci as u32).next().copied();
            if let Some(f) = first
                && self
                    .claimed
                    .iter()
                    .any(|r| r.class == k && r.y == f.y && r.x0 <= f.x1 && f.x0 <= r.x1)
            {
                return;
            }
        }
        let r_hi = class.max_radius_px * (1.0 + cfg.radius_tolerance) + cfg.radius_slack_px;
        let r_bb = 0.5 * comp.width().max(comp.height()) as f64;
        // A seed blob that is already a whole, filled disc (a ball lit below clipping,
        // its rim left to the soft centroid) gains nothing from growth when the grow
        // box is the seed box: skip the window.
        let whole_disc = class.grow == class.yuv
            && r_bb > 0.0
            && comp.roundness() >= cfg.min_roundness - cfg.roundness_slack_px / r_bb
            && comp.fill() >= std::f64::consts::FRAC_PI_4 - 0.05;
        if !cfg.grow || r_bb > r_hi || whole_disc {
            self.consider_or_cut(src, seeds, ci, comp);
            return;
        }
        let m = (cfg.grow_margin_factor * r_bb + 2.0).ceil() as usize;
        // YUYV is classified in whole pixel pairs (the width is even).
        let win = PxRect {
            u0: comp.x_min as usize,
            v0: comp.y_min as usize,
            u1: comp.x_max as usize + 1,
            v1: comp.y_max as usize + 1,
        }
        .grown(m, src.width, src.height, src.yuyv);
        let mut grown = std::mem::take(&mut self.grown);
        let outcome = grow::grow(
            src,
            &self.grow_lut,
            self.sat_bit,
            k,
            comp_runs(seeds, ci as u32),
            win,
            &mut self.grow_scratch,
            &mut grown,
        );
        match outcome {
            Grown::Blob if grown.comps.len() == 1 => {
                self.claimed.extend(grown.runs.iter().copied());
                let gc = grown.comps[0];
                self.consider_or_cut(src, &grown, 0, &gc);
            }
            _ => self.consider_or_cut(src, seeds, ci, comp),
        }
        self.grown = grown;
    }

    /// Classifies and labels one rectangle.
    fn scan_region(&mut self, src: &Src<'_>, rect: PxRect, row_bytes: usize) {
        self.labeller.clear();
        let labeller = &mut self.labeller;
        classify::classify_rect(
            &self.lut,
            &mut self.band,
            src.data,
            row_bytes,
            src.yuyv,
            rect.u0..rect.u1,
            rect.v0..rect.v1,
            &mut self.row_mask,
            |y, hits, mask| match hits {
                // Outside `a..b` the masks are 0: no runs there.
                Some((a, b)) => labeller.push_row(y as u32, (rect.u0 + a) as u32, &mask[a..b]),
                None => labeller.break_rows(),
            },
        );
    }

    /// The class (other than `k`) whose seed box admits the core colour of the soft
    /// centroid `sf`, when class `k`'s grow box does not and the core is not saturated.
    /// RGB: the plateau the coverage was measured against; YUYV (whose plateau is luma
    /// only): with the median chroma of the 3×3 pixels at the soft centre.
    fn foreign_core(&self, src: &Src<'_>, k: usize, sf: &refine::Soft) -> Option<usize> {
        let plateau = [0, 1, 2].map(|c| (sf.bg[c] + sf.dir[c]).round().clamp(0.0, 255.0) as u8);
        let yuv = if src.yuyv {
            let (x0, y0) = (sf.u.round() as i64, sf.v.round() as i64);
            let (mut us, mut vs) = ([0u8; 9], [0u8; 9]);
            let mut n = 0;
            for y in (y0 - 1..=y0 + 1).filter(|&y| y >= 0 && y < src.height as i64) {
                for x in (x0 - 1..=x0 + 1).filter(|&x| x >= 0 && x < src.width as i64) {
                    let [_, u, v] = grow::yuv_at(src, x as usize, y as usize);
                    (us[n], vs[n]) = (u, v);
                    n += 1;
                }
            }
            if n == 0 {
                return None;
            }
            us[..n].sort_unstable();
            vs[..n].sort_unstable();
            [plateau[0], us[n / 2], vs[n / 2]]
        } else {
            classify::yuv_from_rgb_fixed(plateau[0], plateau[1], plateau[2])
        };
        let own = self.classes.get(k)?;
        if yuv[0] >= self.config.saturated_y || own.grow.contains(yuv[0], yuv[1], yuv[2]) {
            return None;
        }
        self.classes
            .iter()
            .enumerate()
            .find(|(j, c)| *j != k && c.yuv.contains(yuv[0], yuv[1], yuv[2]))
            .map(|(j, _)| j)
    }

    /// How well `blob` fits its marker (lower is better): the distance to the marker's
    /// last image when it is tracked, else how marker-like it is (unrecovered before
    /// recovered, then roundest, then fill nearest π/4).
    fn score(&self, blob: &Blob2, fill: f64) -> f64 {
        match self.tracks.get(blob.marker).copied().flatten() {
            Some(t) => (blob.center_px.x - t.u).hypot(blob.center_px.y - t.v),
            None => {
                f64::from(u8::from(blob.recovered)) * 10.0
                    + (1.0 - blob.roundness)
                    + (fill - std::f64::consts::FRAC_PI_4).abs()
            }
        }
    }

    /// Keeps a blob that failed only the outline test as a suspect alternate (see
    /// `Candidate::suspect`).
    fn push_suspect(&mut self, blob: Blob2, fill: f64) {
        let score = self.score(&blob, fill) + SUSPECT_PENALTY;
        self.alt_scratch.push(Candidate {
            blob,
            score,
            suspect: true,
        });
    }

    /// Round blobs can still miss a slice of their limb (a motor above the ball, a boom
    /// in front of it): few pixels, so the moments stay round, but the centroid moves by
    /// ≈ the hidden area × its lever. The limb fit (`refine::limb_fit`) finds the
    /// missing arc from edge points: an occluder only removes coverage, so at least
    /// [`DetectorConfig::min_occluder_edge_pts`] limb rays ending inside the fitted
    /// circle mean part of the limb is hidden; the fitted centre is then used and the
    /// blob flagged `recovered` with roundness the visible share of the circle. `None`:
    /// keep the whole-disc centre.
    fn limb_check(
        &mut self,
        src: &Src<'_>,
        soft: &refine::Soft,
        whole: &Blob2,
        (r_lo, r_hi): (f64, f64),
    ) -> Option<Blob2> {
        let cfg = self.config;
        let fit = refine::limb_fit(src, soft, &mut self.soft)?;
        if (fit.inside as u32) < cfg.min_occluder_edge_pts {
            return None;
        }
        if fit.r < r_lo || fit.r > r_hi {
            return None;
        }
        // The fit may move the centre by at most the hidden part's lever (half the
        // radius); farther means the rays caught something else.
        let shift = (fit.cu - whole.center_px.x).hypot(fit.cv - whole.center_px.y);
        if shift > 0.5 * fit.r {
            return None;
        }
        let visible = 1.0 - fit.inside as f64 / fit.rays as f64;
        if visible < cfg.min_visible_fraction {
            return None;
        }
        Some(Blob2 {
            center_px: Point2::new(fit.cu, fit.cv),
            radius_px: fit.r,
            roundness: visible.min(whole.roundness),
            recovered: true,
            center_sigma_px: None,
            ..whole.clone()
        })
    }

    /// [`MarkerDetector::consider`], and when the blob is rejected as no circle, again
    /// with its thin attachments cut off ([`DetectorConfig::cut_attachments`]), then by
    /// its limb's edge ([`DetectorConfig::ray_limb`]). When a retry is taken, the
    /// rejections before it are withdrawn from the list.
    fn consider_or_cut(&mut self, src: &Src<'_>, lab: &Labeller, ci: usize, comp: &Component) {
        let listed = self.rejected.len();
        self.consider(src, lab, ci, comp, false);
        let no_circle = matches!(
            self.last_reject,
            Some(RejectReason::NotRound { .. } | RejectReason::NotCircular { .. })
        );
        if no_circle && self.consider_cut(src, lab, ci, comp) {
            self.rejected.truncate(listed);
            return;
        }
        // A colour box that holds only a band of a ball also leaves too little of its
        // disc, or an elongated piece: the limb's edge says how much of it is seen.
        let retry = no_circle
            || matches!(
                self.last_reject,
                Some(RejectReason::TooHidden { .. } | RejectReason::Elongated { .. })
            );
        if retry && self.consider_ray_limb(src, lab, ci, comp) {
            self.rejected.truncate(listed);
        }
    }

    /// The retry of [`DetectorConfig::cut_attachments`]; true when the cut blob was
    /// taken.
    fn consider_cut(&mut self, src: &Src<'_>, lab: &Labeller, ci: usize, comp: &Component) -> bool {
        let cfg = self.config;
        if !cfg.cut_attachments {
            return false;
        }
        let area_r = (comp.count as f64 / std::f64::consts::PI).sqrt();
        let rho = (area_r / 4.0).floor() as usize;
        if rho < MIN_CUT_RHO || area_r < cfg.min_recovery_radius_px {
            return false;
        }
        let mut opened = std::mem::take(&mut self.opened);
        let attached = circle::open_blob(
            comp_runs(lab, ci as u32),
            (comp.x_min, comp.x_max, comp.y_min, comp.y_max),
            (src.width, src.height),
            rho,
            comp.class,
            &mut self.rec,
            &mut opened,
        );
        // The ball is the largest piece and most of the blob; what came off must reach
        // beyond a trimmed polygon corner (a polygon's corners would be trimmed into
        // something rounder).
        let piece = opened
            .comps
            .iter()
            .copied()
            .enumerate()
            .max_by_key(|(_, c)| c.count)
            .filter(|(_, c)| attached && 2 * c.count >= comp.count);
        let mut taken = false;
        if let Some((oi, oc)) = piece {
            self.consider(src, &opened, oi, &oc, true);
            taken = self.last_reject.is_none();
        }
        self.opened = opened;
        taken
    }

    /// The retry of [`DetectorConfig::ray_limb`]; true when the ball was found by its
    /// limb's edge and offered as a candidate.
    fn consider_ray_limb(
        &mut self,
        src: &Src<'_>,
        lab: &Labeller,
        ci: usize,
        comp: &Component,
    ) -> bool {
        let cfg = self.config;
        let k = comp.class as usize;
        let Some(class) = self.classes.get(k).copied() else {
            return false;
        };
        let count = comp.count as f64;
        let area_r = (count / std::f64::consts::PI).sqrt();
        if !cfg.ray_limb || area_r < cfg.min_ray_limb_radius_px {
            return false;
        }
        let params = cfg.ray_limb_params(&class);
        let (mu, mv) = comp.mean();
        let r_bb = 0.5 * comp.width().max(comp.height()) as f64;
        let Some(fit) = ray_limb::fit(src, (mu, mv), 2.0 * r_bb + 2.0, &params, &mut self.ray_limb)
        else {
            return false;
        };
        if !cfg.ray_limb_passes(&fit) {
            return false;
        }
        // The circle is this blob's ball: the blob's centre of gravity inside it, and
        // its hits covering a share of its disc (a circular edge near a fragment of the
        // marker's colour is not that marker).
        if (mu - fit.cu).hypot(mv - fit.cv) > fit.r {
            return false;
        }
        let inside = comp.count - hits_outside(lab, ci as u32, fit.cu, fit.cv, fit.r);
        if !ray_limb_covers(inside, fit.r) {
            return false;
        }
        self.offer(cfg.ray_limb_blob(&fit, k, comp.count), comp.fill());
        true
    }

    /// Evaluates one component and keeps it if it beats the class's best candidate;
    /// `cut`: the component is a piece cut off a larger blob
    /// ([`DetectorConfig::cut_attachments`]).
    fn consider(&mut self, src: &Src<'_>, lab: &Labeller, ci: usize, comp: &Component, cut: bool) {
        self.last_reject = None;
        let k = comp.class as usize;
        let Some(class) = self.classes.get(k).copied() else {
            return;
        };
        let cfg = self.config;
        let (mu, mv) = comp.mean();
        let r_rough = 0.5 * comp.width().max(comp.height()) as f64;
        let reject = |me: &mut Self, center: (f64, f64), radius_px: f64, reason: RejectReason| {
            me.last_reject = Some(reason.clone());
            if me.rejected.len() < 256 {
                me.rejected.push(Rejected {
                    marker: k,
                    center_px: Point2::new(center.0, center.1),
                    radius_px,
                    reason,
                });
            }
        };
        if comp.count < cfg.min_pixels {
            // Specks are too many to list.
            return;
        }
        // A tracked marker accepts only blobs strictly inside its ROI (touching the ROI
        // border would mean a cut blob; the image border is fine).
        if let Some(roi) = self.rois[k] {
            let (w, h) = (src.width, src.height);
            let inside = (comp.x_min as usize > roi.u0 || roi.u0 == 0)
                && (comp.y_min as usize > roi.v0 || roi.v0 == 0)
                && ((comp.x_max as usize) + 1 < roi.u1 || roi.u1 == w)
                && ((comp.y_max as usize) + 1 < roi.v1 || roi.v1 == h);
            if !inside {
                reject(self, (mu, mv), r_rough, RejectReason::CutByRegion);
                return;
            }
        }
        let (bw, bh) = (comp.width(), comp.height());
        let r_bb = 0.5 * bw.max(bh) as f64;
        let (r_lo, r_hi) = cfg.radius_range(&class);
        if r_bb < r_lo || r_bb > r_hi {
            if r_bb > r_lo {
                reject(
                    self,
                    (mu, mv),
                    r_bb,
                    RejectReason::RadiusOutOfRange {
                        radius_px: r_bb,
                        min_px: r_lo,
                        max_px: r_hi,
                    },
                );
            }
            return;
        }
        let fill = comp.fill();
        let fill_checked = bw.min(bh) >= cfg.fill_check_min_px;
        if fill_checked && fill > cfg.max_fill {
            reject(
                self,
                (mu, mv),
                r_bb,
                RejectReason::TooFull {
                    fill,
                    max: cfg.max_fill,
                },
            );
            return;
        }
        let count = comp.count as f64;
        let roundness = comp.roundness();
        let bbox = (comp.x_min, comp.x_max, comp.y_min, comp.y_max);
        let ci32 = ci as u32;
        let min_round = cfg.min_roundness - cfg.roundness_slack_px / r_bb;
        let disc_fill_max = std::f64::consts::FRAC_PI_4 + 0.02 + cfg.disc_fill_slack_px / r_bb;
        let round = roundness >= min_round
            && (!fill_checked || (fill >= cfg.min_fill && fill <= disc_fill_max));
        let mut recovered = None;
        let known = match self.plan[k] {
            Search::Known { radius_px, .. } if radius_px.is_finite() && radius_px > 0.0 => {
                Some(radius_px)
            }
            _ => None,
        };
        // A piece cut off a larger blob is centred on the circle through its outline: a
        // soft centroid would see what was cut off in its window.
        if (!round || cut) && known.is_none() {
            if !cfg.occlusion_recovery || r_bb < cfg.min_recovery_radius_px {
                reject(self, (mu, mv), r_bb, RejectReason::NotRound { roundness });
                return;
            }
            let params = FitParams {
                closing_radius: cfg.closing_radius_px as usize,
                min_inlier_fraction: cfg.min_inlier_fraction,
                max_rms_px: cfg.max_fit_rms_px,
                min_arc_rad: cfg.min_arc_deg.to_radians(),
            };
            let runs = comp_runs(lab, ci32);
            let Some(fit) = circle::recover(runs, bbox, src, &params, &mut self.rec) else {
                reject(self, (mu, mv), r_bb, RejectReason::NotRound { roundness });
                return;
            };
            // Edge points sit at the coverage-½ outline: the fitted radius is the disc's.
            if fit.r < r_lo || fit.r > r_hi {
                reject(
                    self,
                    (fit.cu, fit.cv),
                    fit.r,
                    RejectReason::RadiusOutOfRange {
                        radius_px: fit.r,
                        min_px: r_lo,
                        max_px: r_hi,
                    },
                );
                return;
            }
            let visible = count / (std::f64::consts::PI * fit.r * fit.r);
            let fitted = Blob2 {
                marker: k,
                center_px: Point2::new(fit.cu, fit.cv),
                radius_px: fit.r,
                pixel_count: comp.count,
                roundness: visible.min(1.0),
                recovered: true,
                center_sigma_px: None,
            };
            // An occluder only removes pixels: hits well outside the circle mean the blob
            // is no circle at all (a diamond, a rectangle whose sides were fitted).
            let glow = outline_offset(lab, ci32, (fit.cu, fit.cv, fit.r), &mut self.offsets);
            let outside = hits_outside(
                lab,
                ci32,
                fit.cu,
                fit.cv,
                fit.r + glow + cfg.fit_outside_margin(fit.r),
            );
            if outside as f64 > (cfg.max_fit_outside_fraction * count).max(4.0) {
                reject(
                    self,
                    (fit.cu, fit.cv),
                    fit.r,
                    RejectReason::NotCircular { outside },
                );
                if visible >= cfg.min_visible_fraction {
                    self.push_suspect(fitted, fill);
                }
                return;
            }
            if visible < cfg.min_visible_fraction {
                reject(
                    self,
                    (fit.cu, fit.cv),
                    fit.r,
                    RejectReason::TooHidden {
                        visible,
                        min: cfg.min_visible_fraction,
                    },
                );
                return;
            }
            if visible < cfg.full_visible_fraction {
                recovered = Some(fitted);
            } else if cut {
                // A whole ball whose attachments were cut off: centred on its circle, but
                // nothing of it is hidden.
                recovered = Some(Blob2 {
                    recovered: false,
                    ..fitted
                });
            }
            // else: the circle says nothing is hidden (an irregular but whole disc):
            // the soft centroid below is more precise.
        }
        let blob = match recovered {
            Some(b) => b,
            None => {
                let area_r = (count / std::f64::consts::PI).sqrt();
                let Some((gu, gv, _)) = refine::robust_cog(
                    comp_runs(lab, ci32),
                    bbox,
                    comp.count,
                    cfg.robust_cog_factor * area_r,
                    &mut self.hist,
                ) else {
                    return;
                };
                let soft = refine::soft_centroid(
                    src,
                    (gu, gv),
                    (r_bb, cfg.soft_pad_px),
                    cfg.split_background,
                    &mut self.soft,
                );
                if let Some(other) = soft.as_ref().and_then(|sf| self.foreign_core(src, k, sf)) {
                    reject(self, (mu, mv), r_bb, RejectReason::ForeignCore { other });
                    return;
                }
                let (u, v, sigma, radius, soft) = match soft {
                    Some(s) if (s.u - gu).abs() <= 1.0 && (s.v - gv).abs() <= 1.0 => {
                        let fitted = if cfg.edge_fit {
                            refine::edge_fit(src, &s, &mut self.soft)
                        } else {
                            None
                        };
                        let (u, v, sigma) =
                            fitted.map_or((s.u, s.v, None), |f| (f.u, f.v, f.sigma_px));
                        (u, v, sigma, s.radius, Some(s))
                    }
                    // The soft centroid strayed (a bright neighbour in the window): keep
                    // the robust COG of a round blob (with a known radius, one that is not
                    // round is rejected below). Any other has no centre to trust: on the
                    // webcam accuracy table 186 of 192 COG fallbacks were more than ½ px
                    // off (median ≈ 2 px), nearly all partly hidden balls round only by
                    // the small-blob slack or whole by a circle fit; of the 6 within ½ px,
                    // 5 were round ≥ 0.9.
                    _ if roundness >= cfg.min_roundness || (!round && known.is_some()) => {
                        (gu, gv, None, area_r, None)
                    }
                    _ => {
                        reject(
                            self,
                            (mu, mv),
                            r_bb,
                            RejectReason::UncertainCentre { roundness },
                        );
                        return;
                    }
                };
                let whole = Blob2 {
                    marker: k,
                    center_px: Point2::new(u, v),
                    radius_px: radius,
                    pixel_count: comp.count,
                    roundness,
                    recovered: false,
                    center_sigma_px: sigma,
                };
                // With a known radius the known-radius fit below decides instead.
                let limb = match soft {
                    Some(soft)
                        if known.is_none_or(|re| re < cfg.min_known_radius_px)
                            && cfg.limb_check
                            && cfg.occlusion_recovery
                            && r_bb >= cfg.min_recovery_radius_px =>
                    {
                        // With a known radius the fitted circle must not be smaller than
                        // it (see `KNOWN_LIMB_MIN_RATIO`) nor larger than the radius
                        // tolerance allows.
                        let (lo, hi) = match known {
                            Some(re) => (
                                r_lo.max(re * KNOWN_LIMB_MIN_RATIO),
                                r_hi.min(re * (1.0 + cfg.radius_tolerance)),
                            ),
                            None => (r_lo, r_hi),
                        };
                        self.limb_check(src, &soft, &whole, (lo, hi))
                    }
                    _ => None,
                };
                // A known radius (from a pose): a blob smaller than it, or not round, is
                // a partly hidden ball; fit the circle of that radius to its limb.
                let limb = match (limb, known, soft) {
                    (None, Some(re), Some(sf))
                        if re >= cfg.min_known_radius_px
                            && (!round || area_r < cfg.known_radius_whole * re) =>
                    {
                        match refine::known_radius_fit(src, &sf, re, &mut self.soft) {
                            Some(f) => {
                                // The soft (coverage-weighted) area: hit counts overstate
                                // small balls by their rim.
                                let visible = (sf.radius / re).powi(2).min(1.0);
                                if visible < cfg.min_visible_fraction {
                                    reject(
                                        self,
                                        (f.cu, f.cv),
                                        re,
                                        RejectReason::TooHidden {
                                            visible,
                                            min: cfg.min_visible_fraction,
                                        },
                                    );
                                    return;
                                }
                                Some(Blob2 {
                                    center_px: Point2::new(f.cu, f.cv),
                                    radius_px: re,
                                    roundness: visible,
                                    recovered: true,
                                    center_sigma_px: None,
                                    ..whole.clone()
                                })
                            }
                            None if !round => {
                                reject(self, (mu, mv), r_bb, RejectReason::NotRound { roundness });
                                return;
                            }
                            None => None,
                        }
                    }
                    (None, Some(_), None) if !round => {
                        reject(self, (mu, mv), r_bb, RejectReason::NotRound { roundness });
                        return;
                    }
                    (l, ..) => l,
                };
                // Two checks on the coverage's moments, which are computed once for both.
                // Elongated like a disc cut at less than half its area: rejected, its
                // centre would be biased (see `DetectorConfig::max_spread`). Taken whole
                // with a known radius too small for the known-radius fit: partly hidden
                // when the area covered at least half (inside the edge's middle) has a
                // radius below `known_radius_whole` of the known one; such a centre cannot
                // be fitted, so it is not used. The hits and the soft radius cannot tell:
                // the glow fills them out (a ball 41 % visible behind a boom read 24 hits,
                // a whole disc's, on the webcam preset).
                let small_known = match (&limb, known) {
                    (None, Some(re)) if re < cfg.min_known_radius_px => Some(re),
                    _ => None,
                };
                if let Some(sf) = soft.as_ref()
                    && (cfg.max_spread.is_some() || small_known.is_some())
                {
                    let (c, r) = match &limb {
                        Some(b) => (b.center_px, b.radius_px),
                        None => (whole.center_px, whole.radius_px),
                    };
                    if let Some((l1, l2, area)) =
                        refine::coverage_moments(src, sf, (c.x, c.y), r + cfg.soft_pad_px)
                    {
                        let spread = (l1 - l2) * std::f64::consts::PI / area;
                        if let Some(max) = cfg.max_spread
                            && spread > max
                        {
                            reject(self, (c.x, c.y), r, RejectReason::Elongated { spread, max });
                            return;
                        }
                        if let Some(re) = small_known {
                            let visible = area / (std::f64::consts::PI * re * re);
                            let min = cfg.known_radius_whole * cfg.known_radius_whole;
                            if visible < min {
                                reject(
                                    self,
                                    (c.x, c.y),
                                    re,
                                    RejectReason::TooHidden { visible, min },
                                );
                                return;
                            }
                        }
                    }
                }
                // The same shape check as for recovered circles: against the fitted
                // circle when part of the limb is hidden, else against the disc of the
                // blob's own area (a diamond or an octagonal sticker is round by moments
                // but sticks out of that disc at its corners).
                let (ou, ov, or, margin) = match &limb {
                    Some(b) => (
                        b.center_px.x,
                        b.center_px.y,
                        b.radius_px,
                        cfg.fit_outside_margin(b.radius_px)
                            + outline_offset(
                                lab,
                                ci32,
                                (b.center_px.x, b.center_px.y, b.radius_px),
                                &mut self.offsets,
                            ),
                    ),
                    None => (u, v, area_r, cfg.area_outside_margin(area_r)),
                };
                let max_out = (cfg.max_outside_fraction * count).max(2.0);
                let max_fit_out = (cfg.max_fit_outside_fraction * count).max(4.0);
                let outside = hits_outside(lab, ci32, ou, ov, or + margin);
                let over = if limb.is_some() { max_fit_out } else { max_out };
                if outside as f64 > over {
                    // A limb (or known-radius) circle that the hits overrun was fitted to
                    // an outline a neighbour's colour or glow had eaten into, not to a cut:
                    // the blob may still be a whole ball, judged against its own area.
                    let whole_out = if limb.is_some() && round {
                        hits_outside(lab, ci32, u, v, area_r + cfg.area_outside_margin(area_r))
                    } else {
                        u32::MAX
                    };
                    if whole_out as f64 > max_out {
                        reject(self, (ou, ov), or, RejectReason::NotCircular { outside });
                        // Round by its moments, or a whole disc by the circle fit.
                        self.push_suspect(whole, fill);
                        return;
                    }
                    whole
                } else {
                    limb.unwrap_or(whole)
                }
            }
        };
        self.offer(blob, fill);
    }

    /// Keeps `blob` as its marker's best candidate when it scores better than the one
    /// kept, else as an alternate.
    fn offer(&mut self, blob: Blob2, fill: f64) {
        let k = blob.marker;
        let score = self.score(&blob, fill);
        let better = match self.best.get(k) {
            Some(Some(c)) => score < c.score,
            Some(None) => true,
            None => return,
        };
        let cand = Candidate {
            blob,
            score,
            suspect: false,
        };
        if better {
            if let Some(old) = self.best[k].replace(cand) {
                self.alt_scratch.push(old);
            }
        } else {
            self.alt_scratch.push(cand);
        }
    }
}

/// Area of the intersection of two discs of radii `r1` and `r2` whose centres lie `d`
/// apart (the lens of two circular segments), px².
pub(crate) fn disc_overlap(d: f64, r1: f64, r2: f64) -> f64 {
    use std::f64::consts::PI;
    let (small, large) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    if d >= r1 + r2 {
        return 0.0;
    }
    if d + small <= large {
        return PI * small * small;
    }
    // Each disc's segment beyond the common chord: r² acos(x / r) − x √(r² − x²), with
    // x the chord's distance from that disc's centre.
    let x1 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let x2 = d - x1;
    let seg = |r: f64, x: f64| {
        r * r * (x / r).clamp(-1.0, 1.0).acos() - x * (r * r - x * x).max(0.0).sqrt()
    };
    seg(r1, x1) + seg(r2, x2)
}
