//! The webcam model: what a cheap USB camera does to the light between the scene and the
//! bytes a driver hands over (see [`WebcamModel`] for the order of the stages).

use super::RenderError;
use super::jpeg::{JpegCodec, floor_small};
use super::raster::FastRng;
use kestrel_vision::PxRect;
use std::str::FromStr;

/// Named camera models for the CLI and scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraPreset {
    /// Exact, anti-aliased LED spheres with Gaussian noise ([`super::RenderConfig::default`]).
    Ideal,
    /// A typical 640 × 480 USB webcam in MJPEG mode ([`super::RenderConfig::webcam`]).
    #[default]
    Webcam,
}

impl CameraPreset {
    /// The render configuration of this preset.
    pub fn config(self) -> super::RenderConfig {
        match self {
            CameraPreset::Ideal => super::RenderConfig::default(),
            CameraPreset::Webcam => super::RenderConfig::webcam(),
        }
    }

    /// The preset's name as `FromStr` reads it.
    pub fn name(self) -> &'static str {
        match self {
            CameraPreset::Ideal => "ideal",
            CameraPreset::Webcam => "webcam",
        }
    }
}

impl std::fmt::Display for CameraPreset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CameraPreset {
    type Err = RenderError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ideal" => Ok(CameraPreset::Ideal),
            "webcam" => Ok(CameraPreset::Webcam),
            other => Err(RenderError::InvalidConfig {
                field: "camera model".to_string(),
                what: format!("`ideal` or `webcam`, got `{other}`"),
            }),
        }
    }
}

/// The halo around an LED: light the diffuser ball and the lens scatter beyond the
/// sphere's limb (veiling glare), added to the scene in linear light before the sensor.
///
/// Profile, `r` the distance from the sphere image's centre and `R` its radius (px):
/// `A` for `r < R` and `A · exp(−(r − R)/λ)` beyond, with `λ = width_radii · R +
/// width_px`; `A` is set so that the halo's total flux is `fraction` times the flux of
/// the (unoccluded) disc, `A = fraction · L · R² / (R² + 2λR + 2λ²)`, `L` the LED's
/// radiance. It scales with the marker's visible fraction (hidden light does not reach
/// the lens) and is cut off at `r = R + 8λ` (`e⁻⁸ ≈ 3·10⁻⁴` of the peak).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Glow {
    /// Halo flux over disc flux (0 = no glow).
    pub fraction: f64,
    /// Fall-off length in marker radii: scattering inside the diffuser ball and the
    /// lens's near PSF wings scale with the image of the source.
    pub width_radii: f64,
    /// Fall-off length in pixels that does not scale with the marker (the lens PSF's
    /// fixed wing width).
    pub width_px: f64,
}

impl Glow {
    /// No halo.
    pub fn none() -> Glow {
        Glow {
            fraction: 0.0,
            width_radii: 0.0,
            width_px: 0.0,
        }
    }

    /// Fall-off length λ for a marker image of radius `radius_px`.
    pub fn length_px(&self, radius_px: f64) -> f64 {
        self.width_radii * radius_px + self.width_px
    }

    /// The halo's radiance at distance `r_px` from the centre of a disc of radius
    /// `radius_px` and radiance `radiance` (see the type's docs).
    pub fn profile(&self, radiance: f64, radius_px: f64, r_px: f64) -> f64 {
        let l = self.length_px(radius_px);
        if self.fraction <= 0.0 || l <= 0.0 {
            return 0.0;
        }
        let r2 = radius_px * radius_px;
        let a = self.fraction * radiance * r2 / (r2 + 2.0 * l * radius_px + 2.0 * l * l);
        if r_px < radius_px {
            a
        } else {
            a * (-(r_px - radius_px) / l).exp()
        }
    }
}

/// Blooming: charge beyond a photosite's full well that the anti-blooming drain does not
/// catch spills into the neighbouring photosites (whatever their filter colour).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bloom {
    /// Share of the excess charge that spills (the rest is drained), 0..=1.
    pub fraction: f64,
    /// Gaussian σ of the spill around the saturated photosite, pixels (0.3..=5).
    pub sigma_px: f64,
}

impl Bloom {
    /// No blooming (a perfect anti-blooming drain).
    pub fn none() -> Bloom {
        Bloom {
            fraction: 0.0,
            sigma_px: 1.0,
        }
    }
}

/// Relative illumination over the image (light fall-off towards the corners), a factor
/// on the irradiance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vignetting {
    /// None.
    None,
    /// Natural vignetting of an uncorrected lens: `cos⁴θ`, θ the angle between the pixel's
    /// ray and the optical axis (through the camera model, distortion included).
    Cos4,
    /// `1 + k2·ρ² + k4·ρ⁴`, ρ the distance from the principal point over the distance of
    /// the farthest image corner (ρ = 1 there): what remains after an ISP's lens-shading
    /// correction.
    Radial {
        /// ρ² coefficient (negative: darker corners).
        k2: f64,
        /// ρ⁴ coefficient.
        k4: f64,
    },
}

/// The tone curve the ISP encodes linear sensor values with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gamma {
    /// sRGB / BT.709-like: `12.92·x` below 0.0031308, else `1.055·x^(1/2.4) − 0.055`.
    Srgb,
    /// A pure power law `x^(1/exponent)` (1 = linear output).
    Power {
        /// Display gamma (2.2 typical; 1 = none).
        exponent: f64,
    },
}

impl Gamma {
    /// Encodes a linear value in [0, 1].
    pub fn encode(self, x: f64) -> f64 {
        let x = x.clamp(0.0, 1.0);
        match self {
            Gamma::Srgb => {
                if x <= 0.003_130_8 {
                    12.92 * x
                } else {
                    1.055 * x.powf(1.0 / 2.4) - 0.055
                }
            }
            Gamma::Power { exponent } => x.powf(1.0 / exponent),
        }
    }

    /// Decodes an encoded value in [0, 1] to linear (inverse of [`Gamma::encode`]).
    pub fn decode(self, e: f64) -> f64 {
        let e = e.clamp(0.0, 1.0);
        match self {
            Gamma::Srgb => {
                if e <= 0.040_45 {
                    e / 12.92
                } else {
                    ((e + 0.055) / 1.055).powf(2.4)
                }
            }
            Gamma::Power { exponent } => e.powf(exponent),
        }
    }
}

/// A webcam between the scene and the frame. With a model set
/// ([`super::RenderConfig::webcam`]), the scene is rendered in *linear light*: the colours
/// of the body (`rgb`), the background, the vehicle and the distractors are the 8-bit
/// values an ideal, white-balanced sRGB camera at exposure gain 1 would record, decoded
/// through the sRGB curve to linear radiance on a scale where 255 is the sensor's full
/// well. Anti-aliasing, motion blur (sub-exposures) and defocus blur then mix light as
/// optics do. Per frame, in this order:
///
/// 1. **Optics.** Defocus ([`super::RenderConfig::blur_sigma_px`]), [`Glow`] halos,
///    [`Vignetting`], all times `exposure_gain`.
/// 2. **Sensor.** With `bayer`, each photosite sees one channel of an RGGB mosaic (R at
///    even row and column). Shot and read noise ([`super::RenderConfig::noise`], in
///    linear raw DN on the 0..=255 full-well scale), full-well clipping at 255 with
///    [`Bloom`], then an ADC of `adc_bits`.
/// 3. **ISP.** Bilinear demosaicing (each missing channel the mean of its 2 or 4 nearest
///    photosites of that colour), white-balance gains, clipping, the [`Gamma`] curve,
///    rounding to 8 bits.
/// 4. **Output.** With `jpeg_quality`, the lossy part of MJPEG (4:2:0, DCT, quantisation,
///    decoding; [`super::JpegCodec`]) gives RGB8 back; then RGB8 or YUYV as
///    [`super::RenderConfig::format`] asks.
#[derive(Debug, Clone, PartialEq)]
pub struct WebcamModel {
    /// Exposure time × analogue gain relative to the exposure at which the scene's
    /// colours are defined (1 = the colours as given; 2 = one stop more: bright LEDs clip
    /// to white cores with coloured halos).
    pub exposure_gain: f64,
    /// LED halo.
    pub glow: Glow,
    /// Spill of charge beyond the full well.
    pub bloom: Bloom,
    /// RGGB colour-filter mosaic with bilinear demosaicing (`false`: every pixel sees all
    /// three channels, each with its own noise).
    pub bayer: bool,
    /// ADC resolution of the raw values, bits (8..=16).
    pub adc_bits: u32,
    /// White-balance gains on the demosaiced linear R, G, B (1 = the scene colours as
    /// given).
    pub white_balance: [f64; 3],
    /// Tone curve from linear raw to 8-bit output.
    pub gamma: Gamma,
    /// Light fall-off towards the corners.
    pub vignetting: Vignetting,
    /// MJPEG quality (libjpeg scale 1..=100); `None`: uncompressed (the camera's YUYV or
    /// RGB mode).
    pub jpeg_quality: Option<u8>,
    /// Rendering shortcut, not a camera property: `0` runs every stage over every block
    /// of every frame; `n > 0` runs the whole pipeline over the static scene `n` times at
    /// construction and, per frame, copies each 16 × 16 block that no moving object (with
    /// its halo, blur, bloom and the pipeline's reach) touches from one of those `n`
    /// frames picked at random, running the pipeline only over the rest (plus a ring of
    /// one block for context, then discarded). The copied blocks' statistics are exact
    /// but their noise repeats over frames, and the chroma up-sampling across a copied
    /// block's border sees a different noise draw than one decoder pass would.
    pub background_bank: u32,
}

impl WebcamModel {
    /// A typical 640 × 480 USB webcam (UVC, MJPEG at 30 FPS) filming bright LED markers
    /// in a lit room. Where the numbers come from:
    /// - `exposure_gain` 1.5: auto-exposure meters the room, and an LED marker is far
    ///   brighter than the room; the body's colours are the marker at its brightest
    ///   channel's full scale, so the preset sits half a stop above it — saturated
    ///   primary channels, cores desaturating towards white where bloom spills.
    /// - `glow` 25 % of the disc flux, λ = 0.35 R + 0.8 px: an LED behind a diffusing
    ///   table-tennis ball plus a plastic lens's veiling glare; assumed orders of
    ///   magnitude (the halo reaches about one marker radius beyond the limb).
    /// - `bloom` 30 % spill, σ 1 px: consumer CMOS anti-blooming drains catch most but not
    ///   all excess charge; the spill reaches the next photosites.
    /// - `bayer` RGGB + bilinear: what cheap webcam ISPs do (no edge-aware demosaic).
    /// - `adc_bits` 10: typical VGA/HD webcam sensors (e.g. OmniVision OV7725 / OV2640
    ///   class) digitise 10 bits.
    /// - white balance 1: the scene colours are defined as a white-balanced camera sees
    ///   them.
    /// - sRGB gamma: UVC cameras deliver BT.709/sRGB-encoded video.
    /// - vignetting `Radial { k2: −0.25 }`: 25 % fall-off in the corners after the ISP's
    ///   lens-shading correction (uncorrected cos⁴ at a 60° horizontal field of view would
    ///   be ≈ 57 %).
    /// - `jpeg_quality` 80: UVC MJPEG firmware typically encodes at q ≈ 75–85.
    /// - `background_bank` 8 (speed; see the field).
    ///
    /// [`super::RenderConfig::webcam`] adds the exposure, motion-blur, defocus and noise
    /// figures.
    pub fn webcam() -> WebcamModel {
        WebcamModel {
            exposure_gain: 1.5,
            glow: Glow {
                fraction: 0.25,
                width_radii: 0.35,
                width_px: 0.8,
            },
            bloom: Bloom {
                fraction: 0.3,
                sigma_px: 1.0,
            },
            bayer: true,
            adc_bits: 10,
            white_balance: [1.0, 1.0, 1.0],
            gamma: Gamma::Srgb,
            vignetting: Vignetting::Radial { k2: -0.25, k4: 0.0 },
            jpeg_quality: Some(80),
            background_bank: 8,
        }
    }

    /// Every stage switched off: linear-light rendering, sRGB in and out, no mosaic, no
    /// compression, exposure gain 1 (with no noise, the ideal renderer's colours come
    /// back within the 8-bit rounding of the gamma round trip).
    pub fn neutral() -> WebcamModel {
        WebcamModel {
            exposure_gain: 1.0,
            glow: Glow::none(),
            bloom: Bloom::none(),
            bayer: false,
            adc_bits: 16,
            white_balance: [1.0, 1.0, 1.0],
            gamma: Gamma::Srgb,
            vignetting: Vignetting::None,
            jpeg_quality: None,
            background_bank: 0,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        let bad = |field: &str, what: &str| {
            Err(RenderError::InvalidConfig {
                field: format!("webcam.{field}"),
                what: what.to_string(),
            })
        };
        let fin = |x: f64| x.is_finite();
        if !(fin(self.exposure_gain) && self.exposure_gain > 0.0 && self.exposure_gain <= 1e4) {
            return bad("exposure_gain", "a gain in (0, 10000]");
        }
        let g = &self.glow;
        if !(fin(g.fraction) && (0.0..=10.0).contains(&g.fraction)) {
            return bad("glow.fraction", "a flux ratio in [0, 10]");
        }
        if !(fin(g.width_radii) && (0.0..=20.0).contains(&g.width_radii)) {
            return bad("glow.width_radii", "a length in [0, 20] marker radii");
        }
        if !(fin(g.width_px) && (0.0..=50.0).contains(&g.width_px)) {
            return bad("glow.width_px", "a length in [0, 50] px");
        }
        if !(fin(self.bloom.fraction) && (0.0..=1.0).contains(&self.bloom.fraction)) {
            return bad("bloom.fraction", "a share in [0, 1]");
        }
        if !(fin(self.bloom.sigma_px) && (0.3..=5.0).contains(&self.bloom.sigma_px)) {
            return bad("bloom.sigma_px", "a σ in [0.3, 5] px");
        }
        if !(8..=16).contains(&self.adc_bits) {
            return bad("adc_bits", "8..=16 bits");
        }
        if self
            .white_balance
            .iter()
            .any(|&x| !(fin(x) && x > 0.0 && x <= 16.0))
        {
            return bad("white_balance", "gains in (0, 16]");
        }
        if let Gamma::Power { exponent } = self.gamma
            && !(fin(exponent) && (0.2..=5.0).contains(&exponent))
        {
            return bad("gamma.exponent", "an exponent in [0.2, 5]");
        }
        if let Vignetting::Radial { k2, k4 } = self.vignetting
            && !(fin(k2) && fin(k4) && 1.0 + k2 + k4 > 0.0 && k2.abs() <= 10.0 && k4.abs() <= 10.0)
        {
            return bad(
                "vignetting",
                "finite coefficients |k| ≤ 10 with a positive corner factor 1 + k2 + k4",
            );
        }
        if let Some(q) = self.jpeg_quality
            && !(1..=100).contains(&q)
        {
            return bad("jpeg_quality", "a quality in 1..=100");
        }
        if self.background_bank > 64 {
            return bad("background_bank", "0..=64 frames");
        }
        Ok(())
    }

    /// How far (px) a change of the scene can reach in the output through the sensor
    /// and ISP stages: bloom spill, demosaic neighbours, and JPEG (whole 16 × 16 MCUs,
    /// handled by aligning, plus chroma up-sampling's reach of one chroma sample).
    pub(crate) fn reach_px(&self) -> usize {
        let bloom = if self.bloom.fraction > 0.0 {
            (3.0 * self.bloom.sigma_px).ceil() as usize
        } else {
            0
        };
        let jpeg = if self.jpeg_quality.is_some() { 2 } else { 0 };
        bloom + 1 + jpeg
    }
}

/// Vignetting factor per pixel: `rays[p]` is the undistorted normalized (x, y) of pixel p.
pub(crate) fn vignetting_map(
    v: &Vignetting,
    rays: &[[f32; 2]],
    w: usize,
    h: usize,
    cx: f64,
    cy: f64,
) -> Vec<f32> {
    match *v {
        Vignetting::None => vec![1.0; w * h],
        Vignetting::Cos4 => rays
            .iter()
            .map(|r| {
                let (x, y) = (r[0] as f64, r[1] as f64);
                if !(x.is_finite() && y.is_finite()) {
                    return 0.0;
                }
                let c2 = 1.0 / (1.0 + x * x + y * y);
                (c2 * c2) as f32
            })
            .collect(),
        Vignetting::Radial { k2, k4 } => {
            let corners = [(-0.5, -0.5), (w as f64 - 0.5, -0.5), (-0.5, h as f64 - 0.5)]
                .into_iter()
                .chain(std::iter::once((w as f64 - 0.5, h as f64 - 0.5)));
            let rmax2 = corners
                .map(|(u, v)| (u - cx).powi(2) + (v - cy).powi(2))
                .fold(0.0f64, f64::max)
                .max(1e-9);
            let mut out = Vec::with_capacity(w * h);
            for v in 0..h {
                for u in 0..w {
                    let p2 = ((u as f64 - cx).powi(2) + (v as f64 - cy).powi(2)) / rmax2;
                    out.push((1.0 + k2 * p2 + k4 * p2 * p2).max(0.0) as f32);
                }
            }
            out
        }
    }
}

/// Size of the gamma look-up table: linear 0..=255 DN in steps of 1/64 DN.
const GAMMA_LUT_STEPS_PER_DN: f32 = 64.0;

/// Entries of the gamma table as stored: `255 · 64 + 1` used, padded to a power of two.
const LUT_LEN: usize = 1 << 14;

/// The sensor and ISP stages over whole-frame buffers, run per region.
#[derive(Debug, Clone)]
pub(crate) struct Isp {
    pub model: WebcamModel,
    w: usize,
    read2: f32,
    shot: f32,
    /// Raw photosite values (Bayer) or linear RGB (no mosaic), `w × h (× 3)`.
    raw: Vec<f32>,
    /// Bloom spill accumulator, same layout as `raw` (zero outside a frame's use).
    spill: Vec<f32>,
    spill_kernel: Vec<f32>,
    /// Per image row: whether this frame's sampling left a photosite above full well.
    sat_rows: Vec<bool>,
    /// Linear → 8-bit encoded, padded with 255 to a power of two.
    lut: Box<[u8; LUT_LEN]>,
    adc_step: f32,
    pub jpeg: Option<JpegCodec>,
}

impl Isp {
    pub(crate) fn new(
        model: &WebcamModel,
        w: usize,
        h: usize,
        read_noise_dn: f64,
        shot_dn2_per_dn: f64,
    ) -> Result<Isp, RenderError> {
        let n = (255.0 * GAMMA_LUT_STEPS_PER_DN) as usize + 1;
        let mut lut = Box::new([255u8; LUT_LEN]);
        for (i, e) in lut.iter_mut().enumerate().take(n) {
            let x = i as f64 / GAMMA_LUT_STEPS_PER_DN as f64 / 255.0;
            *e = (model.gamma.encode(x) * 255.0 + 0.5)
                .floor()
                .clamp(0.0, 255.0) as u8;
        }
        let jpeg = match model.jpeg_quality {
            Some(q) => Some(JpegCodec::new(w, h, q)?),
            None => None,
        };
        let chans = if model.bayer { 1 } else { 3 };
        let spill_kernel = if model.bloom.fraction > 0.0 {
            kestrel_vision::blur::gaussian_kernel::<f32, f64>(model.bloom.sigma_px)
        } else {
            Vec::new()
        };
        Ok(Isp {
            model: model.clone(),
            w,
            read2: (read_noise_dn * read_noise_dn) as f32,
            shot: shot_dn2_per_dn as f32,
            raw: vec![0.0; w * h * chans],
            spill: vec![0.0; w * h * chans],
            spill_kernel,
            sat_rows: vec![false; h],
            lut,
            adc_step: 255.0 / ((1u32 << model.adc_bits) - 1) as f32,
            jpeg,
        })
    }

    /// Runs the sensor and ISP over `r` (a region whose border pixels replicate, as an
    /// image's border does) from the linear irradiance `scene` (RGB, `w × h × 3`, DN on
    /// the full-well scale, exposure and vignetting applied), writing encoded RGB8 into
    /// `out` (`w × h × 3`) over `r`.
    pub(crate) fn process(
        &mut self,
        scene: &[f32],
        r: &PxRect,
        out: &mut [u8],
        fast: &mut FastRng,
        normals: &[f32],
    ) {
        let w = self.w;
        let noisy = self.read2 > 0.0 || self.shot > 0.0;
        let (read2, shot) = (self.read2, self.shot);
        let chans = if self.model.bayer { 1 } else { 3 };
        // 1. Sample, add noise (the generator in a local, so that it stays in registers).
        let mut rng = fast.clone();
        let mut any_sat = false;
        for v in r.v0..r.v1 {
            let src = &scene[(v * w + r.u0) * 3..(v * w + r.u1) * 3];
            let dst = &mut self.raw[(v * w + r.u0) * chans..(v * w + r.u1) * chans];
            // R 0, G 1, B 2 (RGGB): channel (v & 1) + (u & 1).
            let (c0, parity) = (v & 1, r.u0 & 1);
            let sat = match (noisy, self.model.bayer) {
                (true, true) => {
                    sample_row::<true, true>(src, dst, c0, parity, read2, shot, normals, &mut rng)
                }
                (true, false) => {
                    sample_row::<true, false>(src, dst, c0, parity, read2, shot, normals, &mut rng)
                }
                (false, true) => {
                    sample_row::<false, true>(src, dst, c0, parity, read2, shot, normals, &mut rng)
                }
                (false, false) => {
                    sample_row::<false, false>(src, dst, c0, parity, read2, shot, normals, &mut rng)
                }
            };
            self.sat_rows[v] = sat;
            any_sat |= sat;
        }
        *fast = rng;
        // 2. Full well + bloom (spill of the excess, re-clipped), ADC.
        let bloom = self.model.bloom.fraction as f32;
        if any_sat && bloom > 0.0 {
            let k = &self.spill_kernel;
            let rad = k.len() / 2;
            // Rows without a saturated photosite spill nothing (skipping them keeps the
            // order of every pixel's spill sum).
            for v in (r.v0..r.v1).filter(|&v| self.sat_rows[v]) {
                for u in r.u0..r.u1 {
                    for c in 0..chans {
                        let p = (v * w + u) * chans + c;
                        let ex = self.raw[p] - 255.0;
                        if ex <= 0.0 {
                            continue;
                        }
                        let q = ex * bloom;
                        for (j, &kj) in k.iter().enumerate() {
                            let vv = (v + j).wrapping_sub(rad);
                            if vv < r.v0 || vv >= r.v1 {
                                continue;
                            }
                            for (i, &ki) in k.iter().enumerate() {
                                let uu = (u + i).wrapping_sub(rad);
                                if uu < r.u0 || uu >= r.u1 {
                                    continue;
                                }
                                // Charge lands in whatever photosite is there.
                                let cc = if chans == 1 { 0 } else { c };
                                self.spill[(vv * w + uu) * chans + cc] += q * kj * ki;
                            }
                        }
                    }
                }
            }
            for v in r.v0..r.v1 {
                let a = (v * w + r.u0) * chans;
                let b = (v * w + r.u1) * chans;
                for (x, s) in self.raw[a..b].iter_mut().zip(self.spill[a..b].iter_mut()) {
                    *x = x.min(255.0) + *s;
                    *s = 0.0;
                }
            }
        }
        let step = self.adc_step;
        let inv_step = 1.0 / step;
        for v in r.v0..r.v1 {
            let a = (v * w + r.u0) * chans;
            let b = (v * w + r.u1) * chans;
            for x in &mut self.raw[a..b] {
                // ⌊·⌋ of a value in [0, 2¹⁶ + ½] (NaN → 0): exact in f32, and it
                // vectorises (a float → int conversion does not).
                *x = floor_small(clamp_full_well(*x) * inv_step + 0.5) * step;
            }
        }
        // 3. Demosaic, white balance, gamma.
        let wb = self.model.white_balance.map(|g| g as f32);
        let lut = &self.lut;
        let enc = |x: f32| -> u8 { encode_lut(lut, x) };
        if !self.model.bayer {
            for v in r.v0..r.v1 {
                for u in r.u0..r.u1 {
                    let p = (v * w + u) * 3;
                    for c in 0..3 {
                        out[p + c] = enc(self.raw[p + c] * wb[c]);
                    }
                }
            }
            return;
        }
        // Reflect at the region border (keeps the mosaic's parity: -1 → 1, n → n − 2).
        let (u0, u1, v0, v1) = (r.u0 as isize, r.u1 as isize, r.v0 as isize, r.v1 as isize);
        let ru = |u: isize| -> usize {
            let x = if u < u0 {
                2 * u0 - u
            } else if u >= u1 {
                2 * (u1 - 1) - u
            } else {
                u
            };
            x.clamp(u0, u1 - 1) as usize
        };
        let rv = |v: isize| -> usize {
            let x = if v < v0 {
                2 * v0 - v
            } else if v >= v1 {
                2 * (v1 - 1) - v
            } else {
                v
            };
            x.clamp(v0, v1 - 1) as usize
        };
        let raw = &self.raw;
        for v in r.v0..r.v1 {
            let vi = v as isize;
            let (vn, vs) = (rv(vi - 1), rv(vi + 1));
            let (rn, rc, rs) = (
                &raw[vn * w..(vn + 1) * w],
                &raw[v * w..(v + 1) * w],
                &raw[vs * w..(vs + 1) * w],
            );
            let orow = &mut out[v * w * 3..(v + 1) * w * 3];
            let rows = [rn, rc, rs];
            // The region's edge columns reflect; the interior needs no reflection.
            let (first, last) = (r.u0, r.u1 - 1);
            let mut pixel = |u: usize, uw: usize, ue: usize| {
                let rgb = demosaic_px(&rows, v & 1, u, uw, ue);
                let o = &mut orow[u * 3..u * 3 + 3];
                for c in 0..3 {
                    o[c] = enc(rgb[c] * wb[c]);
                }
            };
            pixel(first, ru(first as isize - 1), ru(first as isize + 1));
            if last > first {
                pixel(last, ru(last as isize - 1), ru(last as isize + 1));
            }
            if last > first + 1 {
                demosaic_row(
                    &rows,
                    v & 1,
                    first + 1,
                    last,
                    &mut orow[..last * 3],
                    wb,
                    lut,
                );
            }
        }
    }
}

/// Samples one row of the region: `src` the scene's RGB, `dst` the photosites (one
/// channel each with `BAYER`, channel `c0 + ((i ^ parity) & 1)`, else three), with
/// shot and read noise when `NOISY` (one draw per photosite, in order). Returns whether
/// a photosite ended above full well.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sample_row<const NOISY: bool, const BAYER: bool>(
    src: &[f32],
    dst: &mut [f32],
    c0: usize,
    parity: usize,
    read2: f32,
    shot: f32,
    normals: &[f32],
    rng: &mut FastRng,
) -> bool {
    let mut sat = false;
    let mut noise = |s: f32| -> f32 {
        let x = if NOISY {
            s + normals[rng.next_u16()] * (read2 + shot * s.max(0.0)).sqrt()
        } else {
            s
        };
        sat |= x > 255.0;
        x
    };
    if BAYER {
        for (i, (x, px)) in dst.iter_mut().zip(src.chunks_exact(3)).enumerate() {
            *x = noise(px[c0 + ((i ^ parity) & 1)]);
        }
    } else {
        for (x, &s) in dst.iter_mut().zip(src) {
            *x = noise(s);
        }
    }
    sat
}

/// Bilinear demosaicing of the photosite at column `u` of the middle row of `rows`
/// (north, this, south; `row_parity` this row's `v & 1`), `uw`/`ue` its west and east
/// neighbours' columns: linear RGB. Only the estimates the photosite needs, each summed
/// in the written order.
#[inline(always)]
fn demosaic_px(rows: &[&[f32]; 3], row_parity: usize, u: usize, uw: usize, ue: usize) -> [f32; 3] {
    let [rn, rc, rs] = *rows;
    let c = rc[u];
    let cross = || 0.25 * (rn[u] + rs[u] + rc[uw] + rc[ue]);
    let diag = || 0.25 * (rn[uw] + rn[ue] + rs[uw] + rs[ue]);
    let horiz = || 0.5 * (rc[uw] + rc[ue]);
    let vert = || 0.5 * (rn[u] + rs[u]);
    match (row_parity, u & 1) {
        (0, 0) => [c, cross(), diag()],
        (0, _) => [horiz(), c, vert()],
        (_, 0) => [vert(), c, horiz()],
        _ => [diag(), cross(), c],
    }
}

/// [`demosaic_px`], white balance and the tone curve over the interior columns
/// `u0..u1` of a row (whose neighbours need no reflection), into `orow` (RGB8).
// Out of line: inlined into `Isp::process` it measured slower.
#[inline(never)]
fn demosaic_row(
    rows: &[&[f32]; 3],
    row_parity: usize,
    u0: usize,
    u1: usize,
    orow: &mut [u8],
    wb: [f32; 3],
    lut: &[u8; LUT_LEN],
) {
    for (u, o) in (u0..u1).zip(orow[u0 * 3..u1 * 3].chunks_exact_mut(3)) {
        let rgb = demosaic_px(rows, row_parity, u, u - 1, u + 1);
        for c in 0..3 {
            o[c] = encode_lut(lut, rgb[c] * wb[c]);
        }
    }
}

/// The tone curve by table: entry `⌊clamp(x, 0, 255)·64 + ½⌋` (NaN → 0), the index
/// taken from the float's bits (no float → int conversion, no bounds check).
#[inline(always)]
fn encode_lut(lut: &[u8; LUT_LEN], x: f32) -> u8 {
    let i = floor_small(x.clamp(0.0, 255.0) * GAMMA_LUT_STEPS_PER_DN + 0.5) + 8_388_608.0;
    lut[i.to_bits() as usize & (LUT_LEN - 1)]
}

/// `x` clipped to `[0, 255]`, NaN to 0 (as the integer conversion it replaces did;
/// `f32::clamp` keeps NaN).
#[allow(clippy::manual_clamp)]
#[inline(always)]
fn clamp_full_well(x: f32) -> f32 {
    x.max(0.0).min(255.0)
}
