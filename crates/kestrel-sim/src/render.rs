//! The simulator's camera: renders the LED sphere markers of a [`Body`] as one rig camera
//! sees them, used by `kestrel render` and by the closed-loop simulator.
//!
//! # Model
//!
//! - **Geometry, exact.** At construction every pixel's undistorted ray is precomputed
//!   through [`kestrel_geometry::Camera::undistort_pixel`] (pixel centres and pixel
//!   corners), so lens distortion is exact at every pixel centre. A ray hits a marker
//!   sphere iff the angle between the ray and the centre direction is below
//!   `asin(R/d)`: the image is the exact perspective conic, not a circle. Pixels near an
//!   edge are supersampled (`supersample × supersample` rays bilinearly interpolated from
//!   the pixel's corner rays — exact without distortion; with distortion the error of
//!   an interpolated ray is `≈ h²/8 · |∂²xy/∂u²|` with h = 1 px, ≈ 3e-4 px for a strong
//!   webcam barrel `k1 = −0.3` near the image corner), and only pixels inside each
//!   shape's image bounding box are visited. Depth order (markers, the vehicle's own
//!   booms, motors and hub) is resolved per ray. Pixels where only vehicle parts are
//!   near (no marker) get `⌈supersample/4⌉²` rays: the dark frame's own edges matter
//!   little, its occlusion of markers is sampled at full density.
//! - **Shading.** A homogeneously lit diffuse ball (a table-tennis ball over an LED):
//!   radiance `gain · rgb · (1 − limb_darkening · (1 − μ))`, `μ` the cosine between the
//!   surface normal and the line of sight — a nearly flat disc with slightly darker rim.
//!   The vehicle is flat dark grey.
//! - **Motion blur.** [`MarkerRenderer::render`] takes the poses of the sub-exposures
//!   (see [`RenderConfig::sub_exposure_offsets_s`]) and averages their images.
//! - **Clutter.** [`Distractor`]s are drawn in image space: rectangles, discs and specks
//!   behind the vehicle, [`Distractor::Occluder`]s in front of everything.
//! - **Sensor.** Optional Gaussian defocus blur, then Gaussian read noise plus shot
//!   noise (variance `read² + shot · signal`, DN), saturation at 255 and rounding to 8
//!   bits; RGB8 or YUYV 4:2:2 (BT.601 full range, chroma of a pixel pair averaged).
//!
//! # Speed
//!
//! Only 8×8-pixel tiles that a conservative cone / capsule test cannot rule out are
//! visited pixel by pixel. Pixels far from any marker, vehicle part or distractor are
//! plain background: their
//! rows are copied from a precomputed table of noisy, quantised background pixels at a
//! random offset per row (one table of 65 536 pixels, built once from a fixed seed; the
//! per-row offsets come from the caller's [`Rng`]). The rows are therefore random windows
//! of one long noise sequence: per-pixel statistics are exact, but two rows may share a
//! stretch of identical noise. Pixels near objects get their own noise from a table of
//! 65 536 standard normals indexed by a cheap generator seeded from the caller's `Rng`.
//! Same seed → bit-identical frames.

mod jpeg;
mod pipeline;
mod raster;
mod shapes;
mod webcam;

use kestrel_geometry::Camera;
use kestrel_types::rng::Rng;
use kestrel_types::{Body, CameraSpec, Frame, PixelFormat, TimeNs, yuv_from_rgb};
use kestrel_vision::blur::{SeparableBlur, gaussian_kernel};
use kestrel_vision::{PxRect, merge_rects};
use nalgebra::{Isometry3, Matrix3, Point2, Point3, Vector3};
use pipeline::WebcamState;
use raster::{FastRng, NOISE_TABLE_LEN, Shape2, clip_continuous_rect};
use shapes::{Cone, Cover, Cylinder, Ellipsoid, Footprint, Sphere, sphere_normalized_bbox};

pub use jpeg::{
    JpegCodec, STD_CHROMA_QUANT, STD_LUMA_QUANT, fast_fdct, reference_fdct, scaled_quant_table,
};
pub use webcam::{Bloom, CameraPreset, Gamma, Glow, Vignetting, WebcamModel};

/// Everything that can go wrong when building or running a [`MarkerRenderer`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The camera cannot be rendered (bad intrinsics, odd width for YUYV, ...).
    #[error("camera `{camera}`: {what}")]
    InvalidCamera {
        /// Camera name.
        camera: String,
        /// What is wrong and what was expected.
        what: String,
    },
    /// A marker of the body cannot be rendered.
    #[error("body `{body}`, marker `{marker}`: {what}")]
    InvalidMarker {
        /// Body name.
        body: String,
        /// Marker name.
        marker: String,
        /// What is wrong and what was expected.
        what: String,
    },
    /// A render configuration value is out of range.
    #[error("render config `{field}`: {what}")]
    InvalidConfig {
        /// Field name (dotted for nested fields).
        field: String,
        /// What was expected.
        what: String,
    },
    /// `render` was called without any pose.
    #[error("render needs at least one pose (one per sub-exposure), got none")]
    NoPoses,
    /// A pose contains NaN or infinity.
    #[error("pose {index} of the exposure is not finite")]
    NonFinitePose {
        /// Index into the pose slice.
        index: usize,
    },
    /// The output frame passed to `render_into` does not match the camera.
    #[error("output frame is {found}, expected {expected}")]
    FrameMismatch {
        /// What the renderer produces.
        expected: String,
        /// What was passed.
        found: String,
    },
}

/// Brightness profile of an LED sphere marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedProfile {
    /// Multiplies the marker's `rgb` at the disc centre (1 = exactly `rgb`; larger values
    /// saturate at 255).
    pub gain: f64,
    /// Linear limb darkening coefficient in [0, 1]: the rim (grazing view) is
    /// `1 − limb_darkening` as bright as the centre.
    pub limb_darkening: f64,
}

impl Default for LedProfile {
    fn default() -> Self {
        LedProfile {
            gain: 1.0,
            limb_darkening: 0.15,
        }
    }
}

/// Sensor noise, in 8-bit digital numbers (DN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Standard deviation of the Gaussian read noise, DN.
    pub read_noise_dn: f64,
    /// Shot noise: variance added per DN of signal (the conversion gain, DN per
    /// electron). Total variance `read_noise_dn² + shot_dn2_per_dn · signal_dn`.
    pub shot_dn2_per_dn: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        SensorNoise {
            read_noise_dn: 1.5,
            shot_dn2_per_dn: 0.03,
        }
    }
}

impl SensorNoise {
    /// No noise at all.
    pub fn none() -> SensorNoise {
        SensorNoise {
            read_noise_dn: 0.0,
            shot_dn2_per_dn: 0.0,
        }
    }
}

/// Background clutter and foreground occluders, drawn in image space (pixel
/// coordinates, `(0, 0)` the centre of the top-left pixel), anti-aliased.
#[derive(Debug, Clone, PartialEq)]
pub enum Distractor {
    /// A filled rectangle behind the vehicle (a poster, an exit sign, a lamp).
    Rectangle {
        /// Centre, pixels.
        center_px: [f64; 2],
        /// Half width and half height, pixels.
        half_size_px: [f64; 2],
        /// Rotation, radians (from +u toward +v).
        angle_rad: f64,
        /// Colour, 8-bit RGB.
        rgb: [u8; 3],
    },
    /// A filled disc behind the vehicle (a round lamp, a ball of similar colour).
    Disc {
        /// Centre, pixels.
        center_px: [f64; 2],
        /// Radius, pixels.
        radius_px: f64,
        /// Colour, 8-bit RGB.
        rgb: [u8; 3],
    },
    /// A one-pixel speck (a disc of radius 0.5 px): a hot pixel or a distant light.
    Speck {
        /// Centre, pixels.
        center_px: [f64; 2],
        /// Colour, 8-bit RGB.
        rgb: [u8; 3],
    },
    /// A rectangle in front of everything (markers included): hides part of a marker,
    /// for testing occlusion recovery. See [`Distractor::half_plane`].
    Occluder {
        /// Centre, pixels.
        center_px: [f64; 2],
        /// Half width and half height, pixels.
        half_size_px: [f64; 2],
        /// Rotation, radians.
        angle_rad: f64,
        /// Colour, 8-bit RGB (dark).
        rgb: [u8; 3],
    },
}

impl Distractor {
    /// An occluder covering the half-plane `{p : (p − point_px) · n > 0}` with
    /// `n = (cos normal_angle, sin normal_angle)`: everything on the side `n` points to.
    pub fn half_plane(point_px: [f64; 2], normal_angle_rad: f64, rgb: [u8; 3]) -> Distractor {
        const L: f64 = 1.0e5;
        let (s, c) = normal_angle_rad.sin_cos();
        Distractor::Occluder {
            center_px: [point_px[0] + c * L, point_px[1] + s * L],
            half_size_px: [L, L],
            angle_rad: normal_angle_rad,
            rgb,
        }
    }

    /// `n` random clutter items of colours near `colours` (each channel jittered by
    /// ±20 DN) inside a `width × height` image — the kinds a real room has and that a
    /// detector can reject by size or shape alone:
    /// - elongated rectangles (signs, strips, poster edges): long half-side 6–60 px,
    ///   aspect ratio 2.5–6, any angle;
    /// - large discs (lamps): radius `width/16`–`width/8` (40–80 px at VGA: bigger than a
    ///   40 mm ball at 0.3 m with fx ≈ 554 px, 37 px);
    /// - one-pixel specks.
    ///
    /// Items do not overlap one another (bounding boxes 4 px apart), so that no
    /// fragment of one item cut by another forms a marker-like blob; an item that finds
    /// no free place in 50 tries is left out, so fewer than `n` may come back when the
    /// image is crowded. A round, marker-sized disc of a marker's colour is a true
    /// look-alike that no single-view test can reject; add one explicitly
    /// ([`Distractor::Disc`]) to test what happens then.
    pub fn random_clutter(
        rng: &mut Rng,
        width: u32,
        height: u32,
        colours: &[[u8; 3]],
        n: usize,
    ) -> Vec<Distractor> {
        let mut out: Vec<Distractor> = Vec::with_capacity(n);
        let mut boxes: Vec<[f64; 4]> = Vec::with_capacity(n);
        if colours.is_empty() {
            return out;
        }
        for _ in 0..n {
            let base = colours[(rng.next_u64() % colours.len() as u64) as usize];
            let rgb = base.map(|c| {
                (c as f64 + rng.range(-20.0, 20.0))
                    .round()
                    .clamp(0.0, 255.0) as u8
            });
            for _try in 0..50 {
                let center_px = [rng.range(0.0, width as f64), rng.range(0.0, height as f64)];
                let d = match rng.next_u64() % 3 {
                    0 => {
                        let long = rng.range(6.0, 60.0);
                        let short = long / rng.range(2.5, 6.0);
                        Distractor::Rectangle {
                            center_px,
                            half_size_px: [long, short],
                            angle_rad: rng.range(0.0, std::f64::consts::PI),
                            rgb,
                        }
                    }
                    1 => Distractor::Disc {
                        center_px,
                        radius_px: rng.range(width as f64 / 16.0, width as f64 / 8.0),
                        rgb,
                    },
                    _ => Distractor::Speck { center_px, rgb },
                };
                let b = d.shape().bounds();
                let gap = 4.0;
                let free = boxes.iter().all(|o| {
                    b[1] + gap < o[0] || o[1] + gap < b[0] || b[3] + gap < o[2] || o[3] + gap < b[2]
                });
                if free {
                    boxes.push(b);
                    out.push(d);
                    break;
                }
            }
        }
        out
    }

    fn is_occluder(&self) -> bool {
        matches!(self, Distractor::Occluder { .. })
    }

    fn rgb(&self) -> [u8; 3] {
        match self {
            Distractor::Rectangle { rgb, .. }
            | Distractor::Disc { rgb, .. }
            | Distractor::Speck { rgb, .. }
            | Distractor::Occluder { rgb, .. } => *rgb,
        }
    }

    fn shape(&self) -> Shape2 {
        match *self {
            Distractor::Rectangle {
                center_px,
                half_size_px,
                angle_rad,
                ..
            }
            | Distractor::Occluder {
                center_px,
                half_size_px,
                angle_rad,
                ..
            } => Shape2::Rect {
                cu: center_px[0],
                cv: center_px[1],
                hw: half_size_px[0],
                hh: half_size_px[1],
                cos: angle_rad.cos(),
                sin: angle_rad.sin(),
            },
            Distractor::Disc {
                center_px,
                radius_px,
                ..
            } => Shape2::Disc {
                cu: center_px[0],
                cv: center_px[1],
                r: radius_px,
            },
            Distractor::Speck { center_px, .. } => Shape2::Disc {
                cu: center_px[0],
                cv: center_px[1],
                r: 0.5,
            },
        }
    }

    fn numbers(&self) -> Vec<f64> {
        match *self {
            Distractor::Rectangle {
                center_px,
                half_size_px,
                angle_rad,
                ..
            }
            | Distractor::Occluder {
                center_px,
                half_size_px,
                angle_rad,
                ..
            } => vec![
                center_px[0],
                center_px[1],
                half_size_px[0],
                half_size_px[1],
                angle_rad,
            ],
            Distractor::Disc {
                center_px,
                radius_px,
                ..
            } => vec![center_px[0], center_px[1], radius_px],
            Distractor::Speck { center_px, .. } => vec![center_px[0], center_px[1]],
        }
    }
}

/// A capped cylinder in the body frame (a boom or a motor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderSpec {
    /// One end of the axis, body frame, metres.
    pub a_in_body_m: Vector3<f64>,
    /// The other end, body frame, metres.
    pub b_in_body_m: Vector3<f64>,
    /// Radius, metres.
    pub radius_m: f64,
}

/// An axis-aligned ellipsoid in the body frame (the central hub).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EllipsoidSpec {
    /// Centre, body frame, metres.
    pub center_in_body_m: Vector3<f64>,
    /// Semi-axes along body x, y, z, metres.
    pub semi_axes_m: Vector3<f64>,
}

/// The vehicle's own parts that can hide its markers (issue 3 item 4), body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleGeometry {
    /// Booms (from the hub to each marker).
    pub booms: Vec<CylinderSpec>,
    /// Motors (short upright cylinders near the boom ends).
    pub motors: Vec<CylinderSpec>,
    /// The central hub.
    pub hub: Option<EllipsoidSpec>,
    /// Colour of all parts, 8-bit RGB (dark grey).
    pub rgb: [u8; 3],
}

impl VehicleGeometry {
    /// A Hummingbird-like frame for `body`: a 10 mm boom from the body origin to every
    /// marker centre (0.17 m arms, 0.34 m motor to motor for the default body), the
    /// marker ball at the boom end with its motor (radius 14 mm, 20 mm tall) standing on
    /// the boom end above it (body z from −(R + 22 mm) to −(R + 2 mm), R the ball radius,
    /// body z down), and a flat ellipsoidal hub with semi-axes 40 × 40 × 15 mm. Dark grey
    /// (45, 45, 48). Seen from near the rotor plane the hub and the booms hide parts of
    /// the far markers; seen steeply from above, the motors hide the tops of the balls.
    pub fn hummingbird(body: &Body) -> VehicleGeometry {
        let mut booms = Vec::new();
        let mut motors = Vec::new();
        for m in &body.markers {
            let p = m.position_in_body_m;
            booms.push(CylinderSpec {
                a_in_body_m: Vector3::zeros(),
                b_in_body_m: p,
                radius_m: 0.005,
            });
            let r = 0.5 * m.diameter_m;
            motors.push(CylinderSpec {
                a_in_body_m: p + Vector3::new(0.0, 0.0, -(r + 0.022)),
                b_in_body_m: p + Vector3::new(0.0, 0.0, -(r + 0.002)),
                radius_m: 0.014,
            });
        }
        VehicleGeometry {
            booms,
            motors,
            hub: Some(EllipsoidSpec {
                center_in_body_m: Vector3::zeros(),
                semi_axes_m: Vector3::new(0.04, 0.04, 0.015),
            }),
            rgb: [45, 45, 48],
        }
    }
}

/// Which vehicle parts occlude the markers.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum VehicleModel {
    /// Markers only, nothing occludes them.
    None,
    /// [`VehicleGeometry::hummingbird`] built from the body's markers.
    #[default]
    Hummingbird,
    /// A custom geometry.
    Custom(VehicleGeometry),
}

/// How the synthetic camera renders (see the module docs for the model).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderConfig {
    /// Exposure time, seconds (used by [`RenderConfig::sub_exposure_offsets_s`]).
    pub exposure_s: f64,
    /// Sub-exposure samples for motion blur (1 = none); the caller renders with this
    /// many poses.
    pub motion_blur_samples: u32,
    /// Rays per pixel side at edge pixels (4 → 16 rays), 1..=16.
    pub supersample: u32,
    /// LED brightness profile.
    pub led: LedProfile,
    /// Background level, RGB in DN (0..=255).
    pub background_rgb: [f64; 3],
    /// Sensor noise.
    pub noise: SensorNoise,
    /// Gaussian lens-defocus blur σ, pixels (0 = sharp), at most 20.
    pub blur_sigma_px: f64,
    /// Clutter and occluders, in drawing order (occluders always on top).
    pub distractors: Vec<Distractor>,
    /// The vehicle's own parts (booms, motors, hub) that hide markers.
    pub vehicle: VehicleModel,
    /// Output pixel format: [`PixelFormat::Rgb8`] or [`PixelFormat::Yuyv`].
    pub format: PixelFormat,
    /// Camera index written into each [`Frame`].
    pub camera_index: usize,
    /// The webcam between the scene and the frame (`None`: the ideal sensor above, colours
    /// mixed in 8-bit output space). With a model, `noise` applies to the linear raw
    /// values and every colour is linear light (see [`WebcamModel`]).
    pub webcam: Option<WebcamModel>,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            exposure_s: 0.01,
            motion_blur_samples: 1,
            supersample: 4,
            led: LedProfile::default(),
            background_rgb: [50.0, 50.0, 50.0],
            noise: SensorNoise::default(),
            blur_sigma_px: 0.0,
            distractors: Vec::new(),
            vehicle: VehicleModel::Hummingbird,
            format: PixelFormat::Rgb8,
            camera_index: 0,
            webcam: None,
        }
    }
}

impl RenderConfig {
    /// A noise-free, sharp configuration without the vehicle (for analytic tests).
    pub fn ideal() -> RenderConfig {
        RenderConfig {
            noise: SensorNoise::none(),
            vehicle: VehicleModel::None,
            ..RenderConfig::default()
        }
    }

    /// The same as [`RenderConfig::default`]: the ideal camera ([`CameraPreset::Ideal`]).
    pub fn ideal_camera() -> RenderConfig {
        RenderConfig::default()
    }

    /// A typical 640 × 480 USB webcam in MJPEG mode at 30 FPS ([`CameraPreset::Webcam`]):
    /// [`WebcamModel::webcam`] plus
    /// - exposure 10 ms (1/100 s: within the 1/60–1/100 s an auto-exposure picks indoors,
    ///   and flicker-free under 50 Hz mains lighting), motion blur from 3 sub-exposures;
    /// - defocus σ 0.5 px: a fixed-focus plastic lens spreads a point over ≈ 1–1.5 px at
    ///   VGA;
    /// - noise on the linear raw scale (full well = 255 DN): a small-pixel CMOS sensor
    ///   with a full well of ≈ 6000 e⁻ has 0.0425 DN/e⁻, so shot noise adds
    ///   0.04 DN² per DN; read noise ≈ 8 e⁻ = 0.35 DN. After the sRGB curve (slope ≈ 2.6
    ///   at a dim room's level) and demosaicing, that is ≈ 2 DN in the 8-bit output, the
    ///   noise webcams show in the dark parts of a lit room.
    pub fn webcam() -> RenderConfig {
        RenderConfig {
            exposure_s: 0.01,
            motion_blur_samples: 3,
            blur_sigma_px: 0.5,
            noise: SensorNoise {
                read_noise_dn: 0.35,
                shot_dn2_per_dn: 0.04,
            },
            webcam: Some(WebcamModel::webcam()),
            ..RenderConfig::default()
        }
    }

    /// Times of the sub-exposures relative to mid-exposure, seconds: `motion_blur_samples`
    /// values evenly spread over the exposure (`(k + ½)/N · T − T/2`). Render with the
    /// poses at these times (frame time = mid-exposure).
    pub fn sub_exposure_offsets_s(&self) -> Vec<f64> {
        let n = self.motion_blur_samples.max(1);
        (0..n)
            .map(|k| (k as f64 + 0.5) / n as f64 * self.exposure_s - 0.5 * self.exposure_s)
            .collect()
    }

    fn validate(&self) -> Result<(), RenderError> {
        let bad = |field: &str, what: &str| {
            Err(RenderError::InvalidConfig {
                field: field.to_string(),
                what: what.to_string(),
            })
        };
        if !(self.exposure_s.is_finite() && self.exposure_s >= 0.0) {
            return bad("exposure_s", "a finite exposure time ≥ 0 s");
        }
        if self.motion_blur_samples == 0 || self.motion_blur_samples > 1024 {
            return bad("motion_blur_samples", "1..=1024 sub-exposures");
        }
        if self.supersample == 0 || self.supersample > 16 {
            return bad("supersample", "1..=16 rays per pixel side");
        }
        if !(self.led.gain.is_finite() && self.led.gain >= 0.0) {
            return bad("led.gain", "a finite gain ≥ 0");
        }
        if !(0.0..=1.0).contains(&self.led.limb_darkening) {
            return bad("led.limb_darkening", "a coefficient in [0, 1]");
        }
        if self
            .background_rgb
            .iter()
            .any(|c| !(0.0..=255.0).contains(c))
        {
            return bad("background_rgb", "levels in [0, 255] DN");
        }
        let n = &self.noise;
        if !(n.read_noise_dn.is_finite() && n.read_noise_dn >= 0.0 && n.read_noise_dn <= 100.0) {
            return bad("noise.read_noise_dn", "a standard deviation in [0, 100] DN");
        }
        if !(n.shot_dn2_per_dn.is_finite()
            && n.shot_dn2_per_dn >= 0.0
            && n.shot_dn2_per_dn <= 100.0)
        {
            return bad("noise.shot_dn2_per_dn", "a variance per DN in [0, 100]");
        }
        if !(self.blur_sigma_px.is_finite() && (0.0..=20.0).contains(&self.blur_sigma_px)) {
            return bad("blur_sigma_px", "a blur σ in [0, 20] px");
        }
        if !matches!(self.format, PixelFormat::Rgb8 | PixelFormat::Yuyv) {
            return bad("format", "Rgb8 or Yuyv");
        }
        if let Some(m) = &self.webcam {
            m.validate()?;
        }
        for (i, d) in self.distractors.iter().enumerate() {
            let nums = d.numbers();
            if nums.iter().any(|x| !x.is_finite()) {
                return bad(&format!("distractors[{i}]"), "finite coordinates and sizes");
            }
            let sizes_ok = match d {
                Distractor::Rectangle { half_size_px, .. }
                | Distractor::Occluder { half_size_px, .. } => {
                    half_size_px.iter().all(|&s| s >= 0.0)
                }
                Distractor::Disc { radius_px, .. } => *radius_px >= 0.0,
                Distractor::Speck { .. } => true,
            };
            if !sizes_ok {
                return bad(&format!("distractors[{i}]"), "sizes ≥ 0 px");
            }
        }
        if let VehicleModel::Custom(g) = &self.vehicle {
            let cyl_ok = |c: &CylinderSpec| {
                c.a_in_body_m
                    .iter()
                    .chain(c.b_in_body_m.iter())
                    .all(|x| x.is_finite())
                    && c.radius_m.is_finite()
                    && c.radius_m > 0.0
            };
            if !g.booms.iter().chain(g.motors.iter()).all(cyl_ok) {
                return bad("vehicle.booms/motors", "finite ends and a radius > 0 m");
            }
            if let Some(h) = &g.hub
                && !(h.center_in_body_m.iter().all(|x| x.is_finite())
                    && h.semi_axes_m.iter().all(|x| x.is_finite() && *x > 0.0))
            {
                return bad("vehicle.hub", "a finite centre and semi-axes > 0 m");
            }
        }
        Ok(())
    }
}

/// What the renderer drew for one marker (ground truth for tests and recordings).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTruth {
    /// Index of the marker in the body.
    pub marker: usize,
    /// Marker centre in the reference frame, metres (mean over the sub-exposures).
    pub center_in_ref_m: Point3<f64>,
    /// The sphere centre projected through the camera model (distorted pixels); `None`
    /// when it is behind the camera or outside the image (`[−½, W−½] × [−½, H−½]`).
    pub center_px: Option<Point2<f64>>,
    /// Radius of the disc with the area of the sphere's image (the exact conic, times
    /// the distortion's area scale at the centre), pixels; 0 when not in front.
    pub radius_px: f64,
    /// Rendered visible area over the full area of the sphere's image, in [0, 1]
    /// (sub-exposures averaged): accounts for the vehicle's parts, other markers,
    /// occluders and the image border. Both areas come from the same rays, so a marker
    /// that nothing hides and that lies inside the image has exactly 1.0; the part of an
    /// image beyond the border is taken from the analytic conic area.
    pub visible_fraction: f64,
}

/// Ground truth for one rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderTruth {
    /// Capture (mid-exposure) time.
    pub t_ns: TimeNs,
    /// Frame sequence number.
    pub seq: u64,
    /// One entry per body marker, in body order.
    pub markers: Vec<MarkerTruth>,
}

/// Projects a reference-frame point (a sphere centre) to distorted pixels through the
/// camera model; `None` behind the camera. (The image of the sphere itself is a conic
/// whose centre lies slightly farther from the principal point.)
pub fn project_sphere_center(
    camera: &CameraSpec,
    point_in_ref: &Point3<f64>,
) -> Option<Point2<f64>> {
    Camera::new(camera).project(point_in_ref)
}

/// Area of the perspective image (a conic) of a sphere of radius `radius_m` at
/// `center_in_cam` in the normalized image plane, or `None` when the sphere is not
/// wholly in front of the camera. With `α = asin(R/d)` and `θ` the angle of the centre
/// off the optical axis the section of the cone is an ellipse of area
/// `π sin²α cos α / (cos²θ − sin²α)^{3/2}`.
fn sphere_image_area_normalized(center_in_cam: &Vector3<f64>, radius_m: f64) -> Option<f64> {
    let d = center_in_cam.norm();
    if d <= radius_m {
        return None;
    }
    let sa = radius_m / d;
    let ca = (1.0 - sa * sa).sqrt();
    let ct = center_in_cam.z / d;
    let den = ct * ct - sa * sa;
    if ct <= 0.0 || den <= 0.0 {
        return None;
    }
    Some(std::f64::consts::PI * sa * sa * ca / den.powf(1.5))
}

/// Side of the square pixel tiles that are skipped whole when no shape is near.
const TILE: usize = 8;

/// Corner-grid index of the centre of tile `(tu, tv)` (clipped to the image).
#[inline]
fn tile_centre_index(tu: usize, tv: usize, w: usize, h: usize) -> usize {
    let i = (tu * TILE + TILE / 2).min(w);
    let j = (tv * TILE + TILE / 2).min(h);
    j * (w + 1) + i
}

#[derive(Debug, Clone, Copy)]
enum ObjKind {
    Marker {
        index: usize,
        sphere: Sphere,
        cone: Cone,
    },
    Cyl(Cylinder),
    Ell(Ellipsoid),
}

#[derive(Debug, Clone, Copy)]
struct Obj {
    kind: ObjKind,
    rect: PxRect,
}

impl Obj {
    /// Whether the whole tile with centre ray `r` surely misses this shape.
    #[inline]
    fn tile_out(&self, r: &Vector3<f64>) -> bool {
        match &self.kind {
            ObjKind::Marker { cone, .. } => cone.tile_out(r),
            ObjKind::Cyl(c) => c.tile_out(r),
            ObjKind::Ell(e) => e.outer.tile_out(r),
        }
    }

    #[inline]
    fn classify(&self, r: &Vector3<f64>) -> Cover {
        match &self.kind {
            ObjKind::Marker { cone, .. } => cone.classify(r),
            ObjKind::Cyl(c) => c.classify(r),
            ObjKind::Ell(e) => e.classify(r),
        }
    }
}

/// The synthetic camera. Build once per camera; [`MarkerRenderer::render`] then renders
/// frames without allocating (except the returned frame; see
/// [`MarkerRenderer::render_into`]).
#[derive(Debug, Clone)]
pub struct MarkerRenderer {
    camera: Camera,
    camera_name: String,
    width: usize,
    height: usize,
    config: RenderConfig,
    /// Marker radius (m), position in body, rendered colour (DN, gain applied).
    markers: Vec<(f64, Vector3<f64>, [f64; 3])>,
    vehicle: Option<VehicleGeometry>,
    vehicle_rgb: [f64; 3],
    /// Undistorted normalized (x, y) of every pixel centre (NaN where undefined).
    center_xy: Vec<[f32; 2]>,
    /// Same for pixel corners, `(W+1) × (H+1)`, corner (i, j) at pixel (i−½, j−½).
    corner_xy: Vec<[f32; 2]>,
    /// Normalized bounding box of all pixel rays `[xmin, xmax, ymin, ymax]`.
    image_nbox: [f64; 4],
    /// Bounds on how far rays stray from a pixel's / tile's centre ray.
    footprint: Footprint,
    no_distortion: bool,
    /// Background with the static distractors (sharp), RGB f32.
    static_layer: Vec<f32>,
    /// The same, blurred (empty when no blur).
    static_blurred: Vec<f32>,
    /// Pixel rectangles where the static layer differs from the plain background
    /// (grown by the blur radius).
    static_rects: Vec<PxRect>,
    occluders: Vec<Shape2>,
    /// Working signal, RGB f32 (equals `static_layer` outside `prev_rects`).
    signal: Vec<f32>,
    blurred: Vec<f32>,
    blur: SeparableBlur<f32>,
    prev_rects: Vec<PxRect>,
    normal_table: Vec<f32>,
    /// Noisy quantised background: RGB8 pixels or YUYV pixel pairs (4 bytes).
    bg_table: Vec<u8>,
    // Scratch reused every frame.
    objs: Vec<Vec<Obj>>,
    rects: Vec<PxRect>,
    out_rects: Vec<PxRect>,
    /// Per tile: drawn into this frame.
    touched: Vec<bool>,
    /// Per tile: needs the exact (per-pixel noise) output path.
    exact_tiles: Vec<bool>,
    /// Tile pieces of `out_rects` that take the exact path.
    out_tiles: Vec<PxRect>,
    visible_px: Vec<f64>,
    /// Per marker: rendered area ignoring anything in front of it (same sampling).
    unoccluded_px: Vec<f64>,
    /// Per marker: whether its image box reaches the image border this frame.
    at_border: Vec<bool>,
    /// The webcam pipeline's state (`None`: the ideal sensor).
    webcam: Option<Box<WebcamState>>,
}

impl MarkerRenderer {
    /// Builds the renderer for one camera and body: validates the inputs, precomputes the
    /// per-pixel rays, the static clutter layer and the noise tables.
    pub fn new(
        camera: &CameraSpec,
        body: &Body,
        config: RenderConfig,
    ) -> Result<MarkerRenderer, RenderError> {
        config.validate()?;
        // With a webcam model the scene is linear light: 8-bit sRGB colours decoded.
        let linear = config.webcam.is_some();
        let lin = |c: f64| -> f64 {
            if linear {
                255.0 * Gamma::Srgb.decode(c / 255.0)
            } else {
                c
            }
        };
        let cam_err = |what: String| RenderError::InvalidCamera {
            camera: camera.name.clone(),
            what,
        };
        let cam = Camera::try_new(camera).map_err(|e| cam_err(e.to_string()))?;
        let (w, h) = (
            camera.intrinsics.width as usize,
            camera.intrinsics.height as usize,
        );
        if w == 0 || h == 0 || w > 16384 || h > 16384 {
            return Err(cam_err(format!(
                "image size {w}×{h}: expected 1..=16384 pixels each way"
            )));
        }
        if config.format == PixelFormat::Yuyv && w % 2 != 0 {
            return Err(cam_err(format!("YUYV needs an even width, got {w}")));
        }
        if !cam
            .cam_from_ref
            .translation
            .vector
            .iter()
            .all(|x| x.is_finite())
            || !cam
                .cam_from_ref
                .rotation
                .coords
                .iter()
                .all(|x| x.is_finite())
        {
            return Err(cam_err("cam_from_ref is not finite".to_string()));
        }
        let mut markers = Vec::with_capacity(body.markers.len());
        for m in &body.markers {
            let merr = |what: &str| RenderError::InvalidMarker {
                body: body.name.clone(),
                marker: m.name.clone(),
                what: what.to_string(),
            };
            if !(m.diameter_m.is_finite() && m.diameter_m > 0.0) {
                return Err(merr("diameter must be a finite length > 0 m"));
            }
            if !m.position_in_body_m.iter().all(|x| x.is_finite()) {
                return Err(merr("position must be finite"));
            }
            let rgb = m.rgb.map(|c| lin(c as f64) * config.led.gain);
            markers.push((0.5 * m.diameter_m, m.position_in_body_m, rgb));
        }
        let vehicle = match &config.vehicle {
            VehicleModel::None => None,
            VehicleModel::Hummingbird => Some(VehicleGeometry::hummingbird(body)),
            VehicleModel::Custom(g) => Some(g.clone()),
        };
        let vehicle_rgb = vehicle
            .as_ref()
            .map(|g| g.rgb.map(|c| lin(c as f64)))
            .unwrap_or([0.0; 3]);

        // Per-pixel rays.
        let no_distortion = camera.intrinsics.distortion.iter().all(|&k| k == 0.0);
        let ray = |u: f64, v: f64| -> [f32; 2] {
            let px = Point2::new(u, v);
            let xy = if no_distortion {
                Ok(cam.normalized_from_pixel(px))
            } else {
                cam.undistort_pixel(px)
            };
            match xy {
                Ok(p) => [p.x as f32, p.y as f32],
                Err(_) => [f32::NAN, f32::NAN],
            }
        };
        let mut center_xy = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                center_xy.push(ray(u as f64, v as f64));
            }
        }
        let mut corner_xy = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                corner_xy.push(ray(i as f64 - 0.5, j as f64 - 0.5));
            }
        }
        let mut image_nbox = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for c in &corner_xy {
            if c[0].is_finite() && c[1].is_finite() {
                image_nbox[0] = image_nbox[0].min(c[0] as f64);
                image_nbox[1] = image_nbox[1].max(c[0] as f64);
                image_nbox[2] = image_nbox[2].min(c[1] as f64);
                image_nbox[3] = image_nbox[3].max(c[1] as f64);
            }
        }
        if !(image_nbox[0] < image_nbox[1] && image_nbox[2] < image_nbox[3]) {
            return Err(cam_err("no pixel ray could be undistorted".to_string()));
        }
        // The angle between two rays through (x, y, 1) is at most their distance in the
        // normalized plane (the gnomonic map only stretches), and every sample of a pixel
        // lies in the convex hull of its corners, so the largest centre-to-corner
        // distance bounds the footprint.
        let mut eps2 = 0.0f64;
        for v in 0..h {
            for u in 0..w {
                let c = center_xy[v * w + u];
                for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let k = corner_xy[(v + dj) * (w + 1) + u + di];
                    let d2 = ((k[0] - c[0]) as f64).powi(2) + ((k[1] - c[1]) as f64).powi(2);
                    if d2.is_finite() {
                        eps2 = eps2.max(d2);
                    }
                }
            }
        }
        // f32 storage: allow for its rounding (≈ 1e-7 relative).
        let pixel_eps_rad = eps2.sqrt() * 1.001 + 1e-6;
        // Tiles of TILE × TILE pixels: the farthest point of the tile's outline (every
        // corner-grid point on it; distortion bends the outline negligibly between
        // them, 1 % margin) from the tile's centre ray.
        let mut tile2 = 0.0f64;
        for tv in 0..h.div_ceil(TILE) {
            for tu in 0..w.div_ceil(TILE) {
                let (i0, j0) = (tu * TILE, tv * TILE);
                let (i1, j1) = ((i0 + TILE).min(w), (j0 + TILE).min(h));
                let c = corner_xy[tile_centre_index(tu, tv, w, h)];
                let mut check = |i: usize, j: usize| {
                    let k = corner_xy[j * (w + 1) + i];
                    let d2 = ((k[0] - c[0]) as f64).powi(2) + ((k[1] - c[1]) as f64).powi(2);
                    if d2.is_finite() {
                        tile2 = tile2.max(d2);
                    }
                };
                for i in i0..=i1 {
                    check(i, j0);
                    check(i, j1);
                }
                for j in j0..=j1 {
                    check(i0, j);
                    check(i1, j);
                }
            }
        }
        let tile_eps = tile2.sqrt() * 1.01 + 1e-6;

        // Static layer: background plus distractors, occluders on top.
        let bg = config.background_rgb;
        let mut static_layer = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            static_layer.extend(bg.iter().map(|&c| lin(c) as f32));
        }
        let even = config.format == PixelFormat::Yuyv;
        let mut blur = SeparableBlur::new(gaussian_kernel::<f32, f64>(config.blur_sigma_px));
        let rad = blur.radius();
        let s = config.supersample as usize;
        let mut static_rects = Vec::new();
        let mut occluders = Vec::new();
        let ordered = config
            .distractors
            .iter()
            .filter(|d| !d.is_occluder())
            .chain(config.distractors.iter().filter(|d| d.is_occluder()));
        for d in ordered {
            let shape = d.shape();
            if d.is_occluder() {
                occluders.push(shape);
            }
            let Some(rect) = shape.pixel_rect(w, h) else {
                continue;
            };
            let rgb = d.rgb().map(|c| lin(c as f64) as f32);
            for v in rect.v0..rect.v1 {
                for u in rect.u0..rect.u1 {
                    let cov = match shape.classify(u as f64, v as f64) {
                        Cover::Out => continue,
                        Cover::In => 1.0,
                        Cover::Edge => {
                            let mut n = 0usize;
                            for sy in 0..s {
                                for sx in 0..s {
                                    let pu = u as f64 - 0.5 + (sx as f64 + 0.5) / s as f64;
                                    let pv = v as f64 - 0.5 + (sy as f64 + 0.5) / s as f64;
                                    n += shape.contains(pu, pv) as usize;
                                }
                            }
                            n as f32 / (s * s) as f32
                        }
                    };
                    let p = (v * w + u) * 3;
                    for c in 0..3 {
                        static_layer[p + c] = static_layer[p + c] * (1.0 - cov) + rgb[c] * cov;
                    }
                }
            }
            static_rects.push(rect.grown(rad, w, h, even));
        }
        merge_rects(&mut static_rects);
        let static_blurred = if rad > 0 {
            let mut out = static_layer.clone();
            for r in &static_rects {
                blur.blur_rect(&static_layer, &mut out, w, h, 3, r);
            }
            out
        } else {
            Vec::new()
        };

        // Noise tables (fixed seed: the per-frame randomness comes from the caller).
        let mut trng = Rng::new(0x6b65_7374_7265_6c21);
        let normal_table: Vec<f32> = (0..NOISE_TABLE_LEN).map(|_| trng.normal() as f32).collect();
        let noise = config.noise;
        let q = |s: f64, n: f64| -> u8 {
            let sd = (noise.read_noise_dn.powi(2) + noise.shot_dn2_per_dn * s.max(0.0)).sqrt();
            (s + n * sd).round().clamp(0.0, 255.0) as u8
        };
        let mut bg_table = Vec::new();
        match config.format {
            PixelFormat::Yuyv => {
                for _ in 0..(NOISE_TABLE_LEN + w) / 2 {
                    let a = bg.map(|c| q(c, trng.normal()));
                    let b = bg.map(|c| q(c, trng.normal()));
                    bg_table.extend_from_slice(&yuyv_pair(a, b));
                }
            }
            _ => {
                for _ in 0..NOISE_TABLE_LEN + w {
                    for &c in &bg {
                        bg_table.push(q(c, trng.normal()));
                    }
                }
            }
        }

        let blurred = if rad > 0 {
            static_layer.clone()
        } else {
            Vec::new()
        };
        let n_markers = markers.len();
        let webcam = match &config.webcam {
            None => None,
            Some(model) => {
                let i = &camera.intrinsics;
                let static_src = if rad > 0 {
                    &static_blurred
                } else {
                    &static_layer
                };
                Some(Box::new(WebcamState::new(
                    model,
                    &config.noise,
                    w,
                    h,
                    (i.cx, i.cy),
                    &center_xy,
                    static_src,
                    &normal_table,
                )?))
            }
        };
        Ok(MarkerRenderer {
            webcam,
            camera: cam,
            camera_name: camera.name.clone(),
            width: w,
            height: h,
            config,
            markers,
            vehicle,
            vehicle_rgb,
            center_xy,
            corner_xy,
            image_nbox,
            footprint: Footprint {
                pixel: pixel_eps_rad,
                tile: tile_eps,
            },
            no_distortion,
            signal: static_layer.clone(),
            static_layer,
            static_blurred,
            static_rects,
            occluders,
            blurred,
            blur,
            prev_rects: Vec::new(),
            normal_table,
            bg_table,
            objs: Vec::new(),
            rects: Vec::new(),
            out_rects: Vec::new(),
            touched: vec![false; w.div_ceil(TILE) * h.div_ceil(TILE)],
            exact_tiles: vec![false; w.div_ceil(TILE) * h.div_ceil(TILE)],
            out_tiles: Vec::new(),
            visible_px: vec![0.0; n_markers],
            unoccluded_px: vec![0.0; n_markers],
            at_border: vec![false; n_markers],
        })
    }

    /// The configuration this renderer was built with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The vehicle geometry in use (`None` when switched off).
    pub fn vehicle(&self) -> Option<&VehicleGeometry> {
        self.vehicle.as_ref()
    }

    /// Renders one frame. `ref_from_body_over_exposure` holds the body pose at each
    /// sub-exposure (one pose: no motion blur); `t_ns` is the mid-exposure time.
    pub fn render(
        &mut self,
        ref_from_body_over_exposure: &[Isometry3<f64>],
        rng: &mut Rng,
        t_ns: TimeNs,
        seq: u64,
    ) -> Result<(Frame, RenderTruth), RenderError> {
        let mut frame = Frame {
            camera: self.config.camera_index,
            seq,
            t_ns,
            width: self.width as u32,
            height: self.height as u32,
            format: self.config.format,
            data: vec![0; self.config.format.row_bytes(self.width as u32) * self.height],
        };
        let truth = self.render_into(ref_from_body_over_exposure, rng, t_ns, seq, &mut frame)?;
        Ok((frame, truth))
    }

    /// Like [`MarkerRenderer::render`] but into an existing frame of this camera's size
    /// and format (no allocation).
    pub fn render_into(
        &mut self,
        ref_from_body_over_exposure: &[Isometry3<f64>],
        rng: &mut Rng,
        t_ns: TimeNs,
        seq: u64,
        frame: &mut Frame,
    ) -> Result<RenderTruth, RenderError> {
        self.render_into_seeded(
            ref_from_body_over_exposure,
            rng.next_u64(),
            t_ns,
            seq,
            frame,
        )
    }

    /// [`MarkerRenderer::render_into`] with the frame's noise drawn from `noise_seed`
    /// (what `render_into` draws from its stream, once per frame): cameras rendered side
    /// by side, each with a seed drawn in camera order, give the frames one after the
    /// other would.
    pub fn render_into_seeded(
        &mut self,
        ref_from_body_over_exposure: &[Isometry3<f64>],
        noise_seed: u64,
        t_ns: TimeNs,
        seq: u64,
        frame: &mut Frame,
    ) -> Result<RenderTruth, RenderError> {
        let (w, h) = (self.width, self.height);
        let fmt = self.config.format;
        if frame.width as usize != w
            || frame.height as usize != h
            || frame.format != fmt
            || frame.data.len() != fmt.row_bytes(w as u32) * h
        {
            return Err(RenderError::FrameMismatch {
                expected: format!("{w}×{h} {fmt:?} for camera `{}`", self.camera_name),
                found: format!(
                    "{}×{} {:?} with {} bytes",
                    frame.width,
                    frame.height,
                    frame.format,
                    frame.data.len()
                ),
            });
        }
        let poses = ref_from_body_over_exposure;
        if poses.is_empty() {
            return Err(RenderError::NoPoses);
        }
        for (i, p) in poses.iter().enumerate() {
            if !p.translation.vector.iter().all(|x| x.is_finite())
                || !p.rotation.coords.iter().all(|x| x.is_finite())
            {
                return Err(RenderError::NonFinitePose { index: i });
            }
        }
        frame.camera = self.config.camera_index;
        frame.seq = seq;
        frame.t_ns = t_ns;

        // 1. Reset the signal where the last frame drew.
        for r in &self.prev_rects {
            for v in r.v0..r.v1 {
                let a = (v * w + r.u0) * 3;
                let b = (v * w + r.u1) * 3;
                self.signal[a..b].copy_from_slice(&self.static_layer[a..b]);
            }
        }

        // 2. Shapes of every sub-exposure, in the camera frame, with pixel boxes.
        let n_sub = poses.len();
        if self.objs.len() < n_sub {
            self.objs.resize_with(n_sub, Vec::new);
        }
        self.rects.clear();
        for (k, pose) in poses.iter().enumerate() {
            let cam_from_body = self.camera.cam_from_ref * pose;
            let mut list = std::mem::take(&mut self.objs[k]);
            list.clear();
            self.build_objects(&cam_from_body, &mut list);
            self.rects.extend(list.iter().map(|o| o.rect));
            self.objs[k] = list;
        }
        merge_rects(&mut self.rects);

        // 3. Rasterise.
        self.touched.iter_mut().for_each(|x| *x = false);
        self.visible_px.iter_mut().for_each(|x| *x = 0.0);
        self.unoccluded_px.iter_mut().for_each(|x| *x = 0.0);
        self.at_border.iter_mut().for_each(|x| *x = false);
        for list in &self.objs[..n_sub] {
            for o in list {
                if let ObjKind::Marker { index, .. } = o.kind {
                    let r = &o.rect;
                    self.at_border[index] |=
                        r.u0 == 0 || r.v0 == 0 || r.u1 == self.width || r.v1 == self.height;
                }
            }
        }
        let weight = 1.0 / n_sub as f64;
        for k in 0..n_sub {
            self.rasterise(k, weight);
        }

        // 4. Blur, then noise + quantisation.
        let even = fmt == PixelFormat::Yuyv;
        let rad = self.blur.radius();
        self.out_rects.clear();
        self.out_rects
            .extend(self.rects.iter().map(|r| r.grown(rad, w, h, even)));
        merge_rects(&mut self.out_rects);
        // Only tiles that were drawn into (and, with blur, their neighbours within the
        // kernel radius) can differ from the background: the rest of each rectangle
        // keeps the fast-path pixels.
        let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let k = rad.div_ceil(TILE) as isize;
        self.exact_tiles.iter_mut().for_each(|x| *x = false);
        for tv in 0..th {
            for tu in 0..tw {
                if !self.touched[tv * tw + tu] {
                    continue;
                }
                for dv in -k..=k {
                    for du in -k..=k {
                        let (a, b) = (tu as isize + du, tv as isize + dv);
                        if a >= 0 && b >= 0 && (a as usize) < tw && (b as usize) < th {
                            self.exact_tiles[b as usize * tw + a as usize] = true;
                        }
                    }
                }
            }
        }
        self.out_tiles.clear();
        for r in &self.out_rects {
            for tv in r.v0 / TILE..=(r.v1 - 1) / TILE {
                for tu in r.u0 / TILE..=(r.u1 - 1) / TILE {
                    if self.exact_tiles[tv * tw + tu] {
                        // Tiles start at multiples of 8 and YUYV rectangles at even
                        // columns, so pixel pairs stay whole.
                        self.out_tiles.push(PxRect {
                            u0: (tu * TILE).max(r.u0),
                            v0: (tv * TILE).max(r.v0),
                            u1: ((tu + 1) * TILE).min(r.u1),
                            v1: ((tv + 1) * TILE).min(r.v1),
                        });
                    }
                }
            }
        }
        if rad > 0 {
            for r in &self.out_tiles {
                self.blur
                    .blur_rect(&self.signal, &mut self.blurred, w, h, 3, r);
            }
        }
        let mut fast = FastRng::new(noise_seed);
        if let Some(mut wc) = self.webcam.take() {
            let truth = self.truth(poses, t_ns, seq);
            wc.render(self, &truth, frame, &mut fast);
            self.webcam = Some(wc);
            self.prev_rects.clear();
            self.prev_rects.extend_from_slice(&self.rects);
            return Ok(truth);
        }
        self.fill_background(frame, &mut fast);
        let static_src: &[f32] = if rad > 0 {
            &self.static_blurred
        } else {
            &self.static_layer
        };
        for r in &self.static_rects {
            write_exact(self, static_src, r, frame, &mut fast);
        }
        let dyn_src: &[f32] = if rad > 0 { &self.blurred } else { &self.signal };
        for r in &self.out_tiles {
            write_exact(self, dyn_src, r, frame, &mut fast);
        }
        self.prev_rects.clear();
        self.prev_rects.extend_from_slice(&self.rects);

        Ok(self.truth(poses, t_ns, seq))
    }

    /// Normalized box → pixel rectangle (clipped); distortion handled by sampling the
    /// box outline (the image of a box is bounded by the image of its outline).
    fn pixel_rect_from_nbox(&self, nb: Option<[f64; 4]>) -> Option<PxRect> {
        let ib = self.image_nbox;
        let nb = nb.unwrap_or(ib);
        let x0 = nb[0].max(ib[0]);
        let x1 = nb[1].min(ib[1]);
        let y0 = nb[2].max(ib[2]);
        let y1 = nb[3].min(ib[3]);
        if !(x0 <= x1 && y0 <= y1) {
            return None;
        }
        let (mut umin, mut umax, mut vmin, mut vmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let n = if self.no_distortion { 1 } else { 16 };
        let mut add = |x: f64, y: f64| {
            let xy = Point2::new(x, y);
            let d = if self.no_distortion {
                xy
            } else {
                self.camera.distort(xy)
            };
            let p = self.camera.pixel_from_normalized(d);
            umin = umin.min(p.x);
            umax = umax.max(p.x);
            vmin = vmin.min(p.y);
            vmax = vmax.max(p.y);
        };
        for i in 0..=n {
            let f = i as f64 / n as f64;
            let x = x0 + (x1 - x0) * f;
            let y = y0 + (y1 - y0) * f;
            add(x, y0);
            add(x, y1);
            add(x0, y);
            add(x1, y);
        }
        // Sampling the outline of a distorted box misses at most a sliver between
        // samples: 2 px of extra margin when distorted.
        let m = if self.no_distortion { 0.0 } else { 2.0 };
        clip_continuous_rect(
            umin - m,
            umax + m,
            vmin - m,
            vmax + m,
            self.width,
            self.height,
        )
    }

    fn build_objects(&self, cam_from_body: &Isometry3<f64>, list: &mut Vec<Obj>) {
        let eps = self.footprint;
        for (index, &(radius, p_body, _)) in self.markers.iter().enumerate() {
            let c = (cam_from_body * Point3::from(p_body)).coords;
            let Some(cone) = Cone::new(&c, radius, eps) else {
                continue;
            };
            if c.z <= -radius {
                continue;
            }
            let Some(rect) = self.pixel_rect_from_nbox(sphere_normalized_bbox(&c, radius)) else {
                continue;
            };
            list.push(Obj {
                kind: ObjKind::Marker {
                    index,
                    sphere: Sphere::new(c, radius),
                    cone,
                },
                rect,
            });
        }
        let Some(g) = &self.vehicle else {
            return;
        };
        let union = |a: Option<[f64; 4]>, b: Option<[f64; 4]>| -> Option<[f64; 4]> {
            match (a, b) {
                (Some(a), Some(b)) => Some([
                    a[0].min(b[0]),
                    a[1].max(b[1]),
                    a[2].min(b[2]),
                    a[3].max(b[3]),
                ]),
                _ => None,
            }
        };
        for cyl in g.booms.iter().chain(g.motors.iter()) {
            let a = (cam_from_body * Point3::from(cyl.a_in_body_m)).coords;
            let b = (cam_from_body * Point3::from(cyl.b_in_body_m)).coords;
            if a.z <= -cyl.radius_m && b.z <= -cyl.radius_m {
                continue;
            }
            // The capped cylinder lies inside the convex hull of the two end spheres of
            // its radius, whose image is the convex hull of their conics.
            let nb = union(
                sphere_normalized_bbox(&a, cyl.radius_m),
                sphere_normalized_bbox(&b, cyl.radius_m),
            );
            let Some(rect) = self.pixel_rect_from_nbox(nb) else {
                continue;
            };
            list.push(Obj {
                kind: ObjKind::Cyl(Cylinder::new(a, b, cyl.radius_m, eps)),
                rect,
            });
        }
        if let Some(hub) = &g.hub {
            let c = (cam_from_body * Point3::from(hub.center_in_body_m)).coords;
            let s = hub.semi_axes_m;
            let r_out = s.max();
            let r_in = s.min();
            let Some(outer) = Cone::new(&c, r_out, eps) else {
                return;
            };
            let Some(rect) = self.pixel_rect_from_nbox(sphere_normalized_bbox(&c, r_out)) else {
                return;
            };
            // Ray t·r in the camera → body: R_bc (t r) + (t_bc) ; then scale by 1/s.
            let body_from_cam = cam_from_body.inverse();
            let rbc = body_from_cam.rotation.to_rotation_matrix().into_inner();
            let scale = Matrix3::from_diagonal(&Vector3::new(1.0 / s.x, 1.0 / s.y, 1.0 / s.z));
            let m = scale * rbc;
            let o = scale * (body_from_cam.translation.vector - hub.center_in_body_m);
            list.push(Obj {
                kind: ObjKind::Ell(Ellipsoid {
                    m,
                    o,
                    outer,
                    inner: Cone::new(&c, r_in, eps),
                }),
                rect,
            });
        }
    }

    /// Accumulates sub-exposure `k` with `weight` into the signal.
    fn rasterise(&mut self, k: usize, weight: f64) {
        let w = self.width;
        let s_full = self.config.supersample as usize;
        // Pixels where only vehicle parts are near get a quarter of the rays per side
        // (1 for the default 4): the dark frame's own anti-aliasing matters little (it is
        // barely darker than the background and no detector looks for it), while its
        // occlusion of markers is always sampled at full density.
        let s_vehicle = s_full.div_ceil(4);
        let ld = self.config.led.limb_darkening;
        let objs = std::mem::take(&mut self.objs[k]);
        let rects = std::mem::take(&mut self.rects);
        let mut cands: Vec<(usize, Cover)> = Vec::with_capacity(objs.len());
        let mut hits: Vec<u32> = Vec::with_capacity(objs.len());
        let mut own: Vec<u32> = Vec::with_capacity(objs.len());
        let mut partial_occ: Vec<usize> = Vec::with_capacity(self.occluders.len());
        // First hit of a ray: depth and, for markers, μ (cos of the viewing angle).
        let depth_of = |obj: &Obj, r: &Vector3<f64>| -> Option<(f64, f64)> {
            match &obj.kind {
                ObjKind::Marker { sphere, .. } => sphere.hit(r),
                ObjKind::Cyl(c) => c.hit(r).map(|t| (t, 0.0)),
                ObjKind::Ell(e) => e.hit(r).map(|t| (t, 0.0)),
            }
        };
        let markers = &self.markers;
        let vehicle_rgb = self.vehicle_rgb;
        let colour_of = |obj: &Obj, mu: f64| -> [f64; 3] {
            match &obj.kind {
                ObjKind::Marker { index, .. } => {
                    let f = 1.0 - ld * (1.0 - mu);
                    let c = markers[*index].2;
                    [c[0] * f, c[1] * f, c[2] * f]
                }
                _ => vehicle_rgb,
            }
        };
        let h = self.height;
        let mut tile_objs: Vec<usize> = Vec::with_capacity(objs.len());
        for rect in &rects {
            for tv in rect.v0 / TILE..=(rect.v1 - 1) / TILE {
                for tu in rect.u0 / TILE..=(rect.u1 - 1) / TILE {
                    let tile = PxRect {
                        u0: (tu * TILE).max(rect.u0),
                        v0: (tv * TILE).max(rect.v0),
                        u1: ((tu + 1) * TILE).min(rect.u1),
                        v1: ((tv + 1) * TILE).min(rect.v1),
                    };
                    let tc = self.corner_xy[tile_centre_index(tu, tv, w, h)];
                    let rt = Vector3::new(tc[0] as f64, tc[1] as f64, 1.0);
                    tile_objs.clear();
                    for (i, o) in objs.iter().enumerate() {
                        if o.rect.overlaps(&tile)
                            && !(rt.x.is_finite() && rt.y.is_finite() && o.tile_out(&rt))
                        {
                            tile_objs.push(i);
                        }
                    }
                    if tile_objs.is_empty() {
                        continue;
                    }
                    self.touched[tv * w.div_ceil(TILE) + tu] = true;
                    for v in tile.v0..tile.v1 {
                        for u in tile.u0..tile.u1 {
                            let cxy = self.center_xy[v * w + u];
                            if !cxy[0].is_finite() {
                                continue;
                            }
                            let rc = Vector3::new(cxy[0] as f64, cxy[1] as f64, 1.0);
                            cands.clear();
                            for &i in &tile_objs {
                                let o = &objs[i];
                                if !o.rect.contains(u, v) {
                                    continue;
                                }
                                match o.classify(&rc) {
                                    Cover::Out => {}
                                    c => cands.push((i, c)),
                                }
                            }
                            if cands.is_empty() {
                                continue;
                            }
                            let is_marker =
                                |i: usize| matches!(objs[i].kind, ObjKind::Marker { .. });
                            let near_marker = cands.iter().any(|&(i, _)| is_marker(i));
                            partial_occ.clear();
                            let mut fully_occluded = false;
                            for (i, occ) in self.occluders.iter().enumerate() {
                                match occ.classify(u as f64, v as f64) {
                                    Cover::In => fully_occluded = true,
                                    Cover::Edge => partial_occ.push(i),
                                    Cover::Out => {}
                                }
                            }
                            if fully_occluded && !near_marker {
                                continue;
                            }
                            let p = (v * w + u) * 3;
                            let bg = [
                                self.static_layer[p] as f64,
                                self.static_layer[p + 1] as f64,
                                self.static_layer[p + 2] as f64,
                            ];
                            if cands.len() == 1
                                && cands[0].1 == Cover::In
                                && partial_occ.is_empty()
                                && !fully_occluded
                            {
                                let obj = &objs[cands[0].0];
                                if let Some((_, mu)) = depth_of(obj, &rc) {
                                    let col = colour_of(obj, mu);
                                    for c in 0..3 {
                                        self.signal[p + c] += (weight * (col[c] - bg[c])) as f32;
                                    }
                                    if let ObjKind::Marker { index, .. } = obj.kind {
                                        self.visible_px[index] += weight;
                                        self.unoccluded_px[index] += weight;
                                    }
                                    continue;
                                }
                            }
                            // Supersample. `hits`: samples where a candidate is the
                            // visible surface; `own`: samples where a marker candidate
                            // is hit at all (its unoccluded image, for the truth).
                            let s = if near_marker { s_full } else { s_vehicle };
                            let inv_s = 1.0 / s as f64;
                            let inv_ss = 1.0 / (s * s) as f64;
                            hits.clear();
                            hits.resize(cands.len(), 0);
                            own.clear();
                            own.resize(cands.len(), 0);
                            let mut acc = [0.0f64; 3];
                            let ci = v * (w + 1) + u;
                            // Bilinear ray over the pixel: r = a + fx·bx + fy·by + fx·fy·bxy.
                            let corner = |k: usize| {
                                let c = self.corner_xy[k];
                                [c[0] as f64, c[1] as f64]
                            };
                            let (c00, c10) = (corner(ci), corner(ci + 1));
                            let (c01, c11) = (corner(ci + w + 1), corner(ci + w + 2));
                            let bx = [c10[0] - c00[0], c10[1] - c00[1]];
                            let by = [c01[0] - c00[0], c01[1] - c00[1]];
                            let bxy = [
                                c11[0] - c10[0] - c01[0] + c00[0],
                                c11[1] - c10[1] - c01[1] + c00[1],
                            ];
                            for sy in 0..s {
                                let fy = (sy as f64 + 0.5) * inv_s;
                                let row = [
                                    c00[0] + fy * by[0],
                                    c00[1] + fy * by[1],
                                    bx[0] + fy * bxy[0],
                                    bx[1] + fy * bxy[1],
                                ];
                                for sx in 0..s {
                                    let fx = (sx as f64 + 0.5) * inv_s;
                                    let occluded = fully_occluded || {
                                        let pu = u as f64 - 0.5 + fx;
                                        let pv = v as f64 - 0.5 + fy;
                                        partial_occ
                                            .iter()
                                            .any(|&i| self.occluders[i].contains(pu, pv))
                                    };
                                    if occluded && !near_marker {
                                        continue;
                                    }
                                    let r = Vector3::new(
                                        row[0] + fx * row[2],
                                        row[1] + fx * row[3],
                                        1.0,
                                    );
                                    if !r.x.is_finite() || !r.y.is_finite() {
                                        continue;
                                    }
                                    let mut best: Option<(usize, f64, f64)> = None;
                                    for (j, &(i, _)) in cands.iter().enumerate() {
                                        let marker = is_marker(i);
                                        if occluded && !marker {
                                            continue;
                                        }
                                        if let Some((t, mu)) = depth_of(&objs[i], &r) {
                                            own[j] += marker as u32;
                                            if best.is_none_or(|b| t < b.1) {
                                                best = Some((j, t, mu));
                                            }
                                        }
                                    }
                                    if occluded {
                                        continue;
                                    }
                                    if let Some((j, _, mu)) = best {
                                        hits[j] += 1;
                                        let col = colour_of(&objs[cands[j].0], mu);
                                        for c in 0..3 {
                                            acc[c] += col[c] - bg[c];
                                        }
                                    }
                                }
                            }
                            for (c, a) in acc.iter().enumerate() {
                                self.signal[p + c] += (weight * a * inv_ss) as f32;
                            }
                            for (j, &(i, _)) in cands.iter().enumerate() {
                                if let ObjKind::Marker { index, .. } = objs[i].kind {
                                    self.visible_px[index] += weight * hits[j] as f64 * inv_ss;
                                    self.unoccluded_px[index] += weight * own[j] as f64 * inv_ss;
                                }
                            }
                        }
                    }
                }
            }
        }
        self.objs[k] = objs;
        self.rects = rects;
    }

    /// Fills every row from the noisy background table at a random offset per row.
    fn fill_background(&self, frame: &mut Frame, fast: &mut FastRng) {
        let (w, h) = (self.width, self.height);
        let row_bytes = self.config.format.row_bytes(w as u32);
        let (unit_bytes, units_per_row) = match self.config.format {
            PixelFormat::Yuyv => (4, w / 2),
            _ => (3, w),
        };
        let table_units = NOISE_TABLE_LEN / if unit_bytes == 4 { 2 } else { 1 };
        for v in 0..h {
            let start = (fast.next_u64() % table_units as u64) as usize * unit_bytes;
            let src = &self.bg_table[start..start + units_per_row * unit_bytes];
            frame.data[v * row_bytes..(v + 1) * row_bytes].copy_from_slice(src);
        }
    }

    fn truth(&self, poses: &[Isometry3<f64>], t_ns: TimeNs, seq: u64) -> RenderTruth {
        let n = poses.len() as f64;
        let (w, h) = (self.width as f64, self.height as f64);
        let markers = self
            .markers
            .iter()
            .enumerate()
            .map(|(index, &(radius, p_body, _))| {
                let mut sum = Vector3::zeros();
                for pose in poses {
                    sum += (pose * Point3::from(p_body)).coords;
                }
                let center_in_ref_m = Point3::from(sum / n);
                let c = (self.camera.cam_from_ref * center_in_ref_m).coords;
                let center_px = self
                    .camera
                    .project_cam(&Point3::from(c))
                    .filter(|p| p.x >= -0.5 && p.x <= w - 0.5 && p.y >= -0.5 && p.y <= h - 0.5);
                let area = self.area_px(&c, radius);
                let radius_px = area
                    .map(|a| (a / std::f64::consts::PI).sqrt())
                    .unwrap_or(0.0);
                // Mean visible area over the sub-exposures divided by the mean conic area.
                let mut mean_area = 0.0;
                for pose in poses {
                    let ck = (self.camera.cam_from_ref * (pose * Point3::from(p_body))).coords;
                    mean_area += self.area_px(&ck, radius).unwrap_or(0.0) / n;
                }
                // Visible over full area, both from the same rays, so an unoccluded
                // marker inside the image has exactly 1; the part beyond the image border
                // (no rays there) comes from the analytic area.
                let seen = self.unoccluded_px[index];
                let beyond = if self.at_border[index] {
                    (mean_area - seen).max(0.0)
                } else {
                    0.0
                };
                let full = seen + beyond;
                let visible_fraction = if full > 0.0 {
                    (self.visible_px[index] / full).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                MarkerTruth {
                    marker: index,
                    center_in_ref_m,
                    center_px,
                    radius_px,
                    visible_fraction,
                }
            })
            .collect();
        RenderTruth { t_ns, seq, markers }
    }

    /// Area of a sphere's image in pixels: the exact conic area in the normalized plane
    /// times `fx·fy·|det J_distortion|` at the projected centre.
    fn area_px(&self, center_in_cam: &Vector3<f64>, radius: f64) -> Option<f64> {
        let a = sphere_image_area_normalized(center_in_cam, radius)?;
        let xy = Point2::new(
            center_in_cam.x / center_in_cam.z,
            center_in_cam.y / center_in_cam.z,
        );
        let det = if self.no_distortion {
            1.0
        } else {
            self.camera.distort_with_jacobian(xy).1.determinant().abs()
        };
        let i = &self.camera.intrinsics;
        Some(a * i.fx * i.fy * det)
    }
}

/// YUYV bytes of two RGB8 pixels: each pixel's Y, the pair's mean U and V (rounded).
#[inline]
fn yuyv_pair(a: [u8; 3], b: [u8; 3]) -> [u8; 4] {
    let ya = yuv_from_rgb(a[0], a[1], a[2]);
    let yb = yuv_from_rgb(b[0], b[1], b[2]);
    let u = (ya[1] as u16 + yb[1] as u16).div_ceil(2) as u8;
    let v = (ya[2] as u16 + yb[2] as u16).div_ceil(2) as u8;
    [ya[0], u, yb[0], v]
}

/// Writes the pixels of `rect` from the float image `src` with per-pixel noise.
fn write_exact(
    r: &MarkerRenderer,
    src: &[f32],
    rect: &PxRect,
    frame: &mut Frame,
    fast: &mut FastRng,
) {
    let w = r.width;
    let noise = r.config.noise;
    let read2 = (noise.read_noise_dn * noise.read_noise_dn) as f32;
    let shot = noise.shot_dn2_per_dn as f32;
    let noisy = noise.read_noise_dn > 0.0 || noise.shot_dn2_per_dn > 0.0;
    let table = &r.normal_table;
    let mut q = |s: f32| -> u8 {
        let x = if noisy {
            let n = table[fast.next_u16()];
            s + n * (read2 + shot * s.max(0.0)).sqrt()
        } else {
            s
        };
        // Round half up after clamping (`as` truncates; NaN → 0); cheaper than
        // `f32::round`, which is a library call without SSE4.1.
        (x.clamp(0.0, 255.0) + 0.5) as u8
    };
    let row_bytes = r.config.format.row_bytes(w as u32);
    match r.config.format {
        PixelFormat::Yuyv => {
            for v in rect.v0..rect.v1 {
                let mut u = rect.u0;
                while u + 1 < rect.u1 {
                    let p = (v * w + u) * 3;
                    let a = [q(src[p]), q(src[p + 1]), q(src[p + 2])];
                    let b = [q(src[p + 3]), q(src[p + 4]), q(src[p + 5])];
                    let o = v * row_bytes + u * 2;
                    frame.data[o..o + 4].copy_from_slice(&yuyv_pair(a, b));
                    u += 2;
                }
            }
        }
        _ => {
            for v in rect.v0..rect.v1 {
                for u in rect.u0..rect.u1 {
                    let p = (v * w + u) * 3;
                    let o = v * row_bytes + u * 3;
                    for c in 0..3 {
                        frame.data[o + c] = q(src[p + c]);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod webcam_tests;
