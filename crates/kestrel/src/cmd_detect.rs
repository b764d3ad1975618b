//! `kestrel detect`: the marker detector on one image, with no rig — what it finds, what
//! it rejects and why, and an overlay image showing both and the classified pixels.

use anyhow::Context;
use kestrel_types::{Frame, MarkerSpec, PixelFormat};
use kestrel_vision::{DetectorConfig, MarkerClass, MarkerDetector, RejectReason};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Smallest ball radius `kestrel detect` looks for, px.
pub const MIN_RADIUS_PX: f64 = 2.0;
/// Largest ball radius `kestrel detect` looks for, px.
pub const MAX_RADIUS_PX: f64 = 100.0;

/// Arguments of `kestrel detect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The body file (marker colours).
    #[arg(long)]
    pub body: PathBuf,
    /// The image: PNG or JPEG, colour, any size up to 100 megapixels.
    #[arg(long)]
    pub image: PathBuf,
    /// Write an overlay PNG: found markers (cross, circle, name), rejected candidates
    /// (grey circle, short reason) and the classified pixels (seed hits tinted strongly,
    /// grow-only pixels lightly, in each marker's colour).
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Print the result as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Loads a colour image for the one-image commands, with a clear error for grey images.
pub fn load_colour_image(path: &Path, flag: &str) -> anyhow::Result<Frame> {
    let frame = kestrel_io::load_image(path, kestrel_io::MAX_IMAGE_PIXELS)
        .with_context(|| flag.to_string())?;
    anyhow::ensure!(
        frame.format == PixelFormat::Rgb8,
        "{flag} {}: the image is grey; marker detection needs colour (an RGB PNG or JPEG)",
        path.display()
    );
    Ok(frame)
}

/// The detector classes of `kestrel detect`: the body's boxes, any radius from
/// [`MIN_RADIUS_PX`] to [`MAX_RADIUS_PX`].
pub fn classes_of(markers: &[MarkerSpec]) -> Vec<MarkerClass> {
    markers
        .iter()
        .map(|m| MarkerClass {
            yuv: m.yuv,
            grow: m.grow_box(),
            min_radius_px: MIN_RADIUS_PX,
            max_radius_px: MAX_RADIUS_PX,
            diameter_m: Some(m.diameter_m),
        })
        .collect()
}

/// The detector `kestrel detect` runs on `frame`: the default configuration and the
/// classes of [`classes_of`] (also what `kestrel colours` checks its boxes with).
pub fn detector_for(
    markers: &[MarkerSpec],
    frame: &Frame,
) -> Result<MarkerDetector, kestrel_vision::VisionError> {
    MarkerDetector::new(
        DetectorConfig::default(),
        classes_of(markers),
        frame.width,
        frame.height,
    )
}

/// A short label for a rejected candidate in the overlay.
fn short_reason(r: &RejectReason) -> String {
    match r {
        RejectReason::TooSmall { .. } => "small".into(),
        RejectReason::RadiusOutOfRange { .. } => "size".into(),
        RejectReason::TooFull { .. } => "square".into(),
        RejectReason::NotRound { .. } => "not round".into(),
        RejectReason::NotCircular { .. } => "corners".into(),
        RejectReason::TooHidden { .. } => "hidden".into(),
        RejectReason::Elongated { .. } => "hidden".into(),
        RejectReason::ForeignCore { .. } => "other's core".into(),
        RejectReason::UncertainCentre { .. } => "no centre".into(),
        RejectReason::BehindOther { .. } => "inside another".into(),
        RejectReason::CutByRegion => "cut".into(),
        RejectReason::RunnerUp => "runner-up".into(),
        #[allow(unreachable_patterns)]
        other => other
            .to_string()
            .split([':', '('])
            .next()
            .unwrap_or("rejected")
            .trim()
            .to_string(),
    }
}

/// Runs `kestrel detect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let body = kestrel_io::read_body(&args.body).with_context(|| "--body".to_string())?;
    let frame = load_colour_image(&args.image, "--image")?;
    let mut det = detector_for(&body.markers, &frame)
        .with_context(|| format!("--body {}: cannot build the detector", args.body.display()))?;
    let found = det
        .process(&frame.view(), 0)
        .with_context(|| format!("--image {}", args.image.display()))?;
    let names: Vec<&str> = body.markers.iter().map(|m| m.name.as_str()).collect();
    let name = |k: usize| names.get(k).copied().unwrap_or("?");

    if let Some(path) = &args.overlay {
        let img = overlay(&frame, &body.markers, &det, &found.blobs);
        kestrel_io::write_png_atomic(path, &img)
            .with_context(|| format!("--overlay {}", path.display()))?;
    }

    let markers: Vec<_> = found
        .blobs
        .iter()
        .map(|b| {
            json!({"name": name(b.marker), "center_px": [b.center_px.x, b.center_px.y],
                   "radius_px": b.radius_px, "recovered": b.recovered})
        })
        .collect();
    let rejected: Vec<_> = det
        .rejected()
        .iter()
        .map(|r| {
            json!({"name": name(r.marker), "center_px": [r.center_px.x, r.center_px.y],
                   "reason": r.reason.to_string()})
        })
        .collect();
    if args.json {
        let doc = json!({"width": frame.width, "height": frame.height,
                         "markers": markers, "rejected": rejected});
        println!("{doc}");
    } else {
        eprintln!(
            "{}: {}x{} px, {} of {} markers found",
            args.image.display(),
            frame.width,
            frame.height,
            found.blobs.len(),
            body.markers.len()
        );
        eprintln!(
            "{:<12}{:>10}{:>10}{:>10}  note",
            "marker", "u_px", "v_px", "r_px"
        );
        for (k, n) in names.iter().enumerate() {
            match found.blobs.iter().find(|b| b.marker == k) {
                Some(b) => eprintln!(
                    "{n:<12}{:>10.2}{:>10.2}{:>10.2}  {}",
                    b.center_px.x,
                    b.center_px.y,
                    b.radius_px,
                    if b.recovered {
                        "recovered (partly hidden)"
                    } else {
                        ""
                    }
                ),
                None => eprintln!("{n:<12}{:>10}{:>10}{:>10}  not found", "-", "-", "-"),
            }
        }
        if !det.rejected().is_empty() {
            eprintln!("rejected candidates:");
            for r in det.rejected() {
                eprintln!(
                    "  {:<10} at ({:.1}, {:.1}) r {:.1}: {}",
                    name(r.marker),
                    r.center_px.x,
                    r.center_px.y,
                    r.radius_px,
                    r.reason
                );
            }
        }
    }
    Ok(())
}

/// The overlay image (see [`Args::overlay`]).
fn overlay(
    frame: &Frame,
    markers: &[MarkerSpec],
    det: &MarkerDetector,
    blobs: &[kestrel_types::Blob2],
) -> Frame {
    let mut img = frame.clone();
    let colour = |k: usize| markers.get(k).map_or([255, 255, 255], |m| m.rgb);
    for px in img.data.chunks_exact_mut(3) {
        let yuv = kestrel_vision::yuv_from_rgb_fixed(px[0], px[1], px[2]);
        let c = det.pixel_classes(yuv);
        let (mask, alpha) = if c.seed != 0 {
            (c.seed, 0.7)
        } else if c.grow != 0 {
            (c.grow, 0.35)
        } else {
            // Dim the rest so the tints and drawings stand out.
            for v in px.iter_mut() {
                *v = (*v as u16 * 3 / 5) as u8;
            }
            continue;
        };
        let k = mask.trailing_zeros() as usize;
        let t = colour(k);
        for ch in 0..3 {
            px[ch] = (px[ch] as f64 * (1.0 - alpha) + t[ch] as f64 * alpha).round() as u8;
        }
    }
    let mut canvas = Canvas {
        w: img.width as i64,
        h: img.height as i64,
        data: &mut img.data,
    };
    let scale = ((frame.width.min(frame.height) / 400).max(1)) as i64;
    for r in det.rejected() {
        let (u, v) = (r.center_px.x, r.center_px.y);
        canvas.circle(u, v, r.radius_px.max(3.0), [160, 160, 160], true);
        let label = format!(
            "{}:{}",
            markers.get(r.marker).map_or("?", |m| m.name.as_str()),
            short_reason(&r.reason)
        );
        canvas.text(
            u.round() as i64 + 4,
            (v + r.radius_px.max(3.0)).round() as i64 + 3,
            &label,
            [200, 200, 200],
            scale,
        );
    }
    for b in blobs {
        let (u, v) = (b.center_px.x, b.center_px.y);
        let c = colour(b.marker);
        let bright = [c[0].max(128), c[1].max(128), c[2].max(128)];
        canvas.circle(u, v, b.radius_px, [255, 255, 255], false);
        canvas.circle(u, v, b.radius_px + 1.0, bright, false);
        let arm = (b.radius_px * 0.3).clamp(3.0, 12.0).round() as i64;
        let (iu, iv) = (u.round() as i64, v.round() as i64);
        for d in -arm..=arm {
            canvas.put(iu + d, iv, [255, 255, 255]);
            canvas.put(iu, iv + d, [255, 255, 255]);
        }
        let name = markers.get(b.marker).map_or("?", |m| m.name.as_str());
        let label = if b.recovered {
            format!("{name}*")
        } else {
            name.to_string()
        };
        canvas.text(
            (u - b.radius_px).round() as i64,
            (v - b.radius_px).round() as i64 - 7 * scale - 2,
            &label,
            bright,
            scale,
        );
    }
    img
}

struct Canvas<'a> {
    w: i64,
    h: i64,
    data: &'a mut [u8],
}

impl Canvas<'_> {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && x < self.w && y < self.h {
            let i = ((y * self.w + x) * 3) as usize;
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    fn circle(&mut self, u: f64, v: f64, r: f64, c: [u8; 3], dashed: bool) {
        let n = ((std::f64::consts::TAU * r).ceil() as usize * 2).max(16);
        for i in 0..n {
            if dashed && (i * 8 / n) % 2 == 1 {
                continue;
            }
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            self.put(
                (u + r * a.cos()).round() as i64,
                (v + r * a.sin()).round() as i64,
                c,
            );
        }
    }

    /// Draws `s` in the built-in 3×5 font (upper case; unknown characters as a box),
    /// each font pixel `scale`×`scale`, on a dark backing for contrast.
    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3], scale: i64) {
        let mut cx = x;
        for ch in s.chars() {
            let g = glyph(ch.to_ascii_uppercase());
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    let on = bits & (0b100 >> col) != 0;
                    for sy in 0..scale {
                        for sx in 0..scale {
                            let (px, py) = (cx + col * scale + sx, y + row as i64 * scale + sy);
                            if on {
                                self.put(px, py, c);
                            } else {
                                self.put(px, py, [0, 0, 0]);
                            }
                        }
                    }
                }
            }
            // One column of spacing (backing only).
            for sy in 0..5 * scale {
                for sx in 0..scale {
                    self.put(cx + 3 * scale + sx, y + sy, [0, 0, 0]);
                }
            }
            cx += 4 * scale;
        }
    }
}

/// The 3×5 bitmap of a character: five rows, bit 2 = left column.
fn glyph(c: char) -> [u8; 5] {
    match c {
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'F' => [0b111, 0b100, 0b110, 0b100, 0b100],
        'G' => [0b011, 0b100, 0b101, 0b101, 0b011],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'K' => [0b101, 0b101, 0b110, 0b101, 0b101],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'Q' => [0b010, 0b101, 0b101, 0b110, 0b011],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'V' => [0b101, 0b101, 0b101, 0b101, 0b010],
        'W' => [0b101, 0b101, 0b111, 0b111, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        'Z' => [0b111, 0b001, 0b010, 0b100, 0b111],
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b110, 0b001, 0b010, 0b100, 0b111],
        '3' => [0b110, 0b001, 0b010, 0b001, 0b110],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b110, 0b001, 0b110],
        '6' => [0b011, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b110],
        ' ' => [0; 5],
        '-' => [0, 0, 0b111, 0, 0],
        '_' => [0, 0, 0, 0, 0b111],
        '.' => [0, 0, 0, 0, 0b010],
        ':' => [0, 0b010, 0, 0b010, 0],
        '*' => [0b101, 0b010, 0b101, 0, 0],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        _ => [0b110, 0b001, 0b010, 0, 0b010],
    }
}
