//! Synthetic chessboard views for checking calibration: a planar board seen through a
//! pinhole camera with OpenCV distortion, anti-aliased by supersampling, with Gaussian
//! sensor noise.
//!
//! Board frame: inner corner `(c, r)` at `(c·s, r·s, 0)` (s = square side, metres), the
//! squares cover `[−s, cols·s] × [−s, rows·s]`, and the square that contains the
//! quadrant `x < 0, y < 0` of corner 0 is dark, so the inner square between corners
//! 0, 1, cols, cols+1 is dark too (the labelling `kestrel-calib` detects). A white
//! margin of `margin_squares` squares surrounds the squares.
//!
//! Rendering: each pixel is split into `n × n` sub-samples; each sub-sample's ray is
//! found by undistorting (`kestrel_geometry::undistort_normalized`) on the pixel-corner
//! lattice once per camera and interpolating bilinearly inside the pixel (distortion
//! varies on the scale of the image, so the interpolation error is ~1e-6 px), then
//! intersected with the board plane. Pixel (0, 0) is centred at (0, 0).

use kestrel_geometry::{distort_normalized, undistort_normalized};
use kestrel_types::Intrinsics;
use kestrel_types::rng::Rng;
use kestrel_vision::blur::{SeparableBlur, gaussian_kernel};
use nalgebra::{Isometry3, Point2, Point3, UnitQuaternion, Vector3};

/// A printed chessboard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chessboard {
    /// Inner corners along a row (squares along a row − 1).
    pub inner_cols: usize,
    /// Inner corners along a column.
    pub inner_rows: usize,
    /// Side of one square, metres.
    pub square_m: f64,
    /// Width of the white margin around the squares, in squares.
    pub margin_squares: f64,
    /// Grey level of a dark square.
    pub dark: u8,
    /// Grey level of a bright square and of the margin.
    pub bright: u8,
}

impl Chessboard {
    /// The board point of inner corner `k = r · inner_cols + c`.
    pub fn corner_in_board(&self, k: usize) -> Point3<f64> {
        let (c, r) = (k % self.inner_cols, k / self.inner_cols);
        Point3::new(c as f64 * self.square_m, r as f64 * self.square_m, 0.0)
    }

    /// Grey level at a board point, or `None` off the board.
    fn shade(&self, x: f64, y: f64) -> Option<f64> {
        let s = self.square_m;
        let m = self.margin_squares * s;
        let (x0, y0) = (-s, -s);
        let (x1, y1) = (self.inner_cols as f64 * s, self.inner_rows as f64 * s);
        if x < x0 - m || y < y0 - m || x > x1 + m || y > y1 + m {
            return None;
        }
        if x < x0 || y < y0 || x >= x1 || y >= y1 {
            return Some(self.bright as f64);
        }
        let i = ((x - x0) / s).floor() as i64;
        let j = ((y - y0) / s).floor() as i64;
        Some(if (i + j) % 2 == 0 {
            self.dark as f64
        } else {
            self.bright as f64
        })
    }
}

/// How a view is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSettings {
    /// Grey level off the board.
    pub background: u8,
    /// Sub-samples a pixel along each axis (anti-aliasing; `n²` samples).
    pub supersample: usize,
    /// Gaussian blur of the lens (point-spread σ), pixels; 0 for none. A real webcam's
    /// optics blur edges over a pixel or two, and gradient-based corner refinement
    /// relies on that: on a perfectly sharp, box-filtered edge it is biased by a few
    /// hundredths of a pixel depending on the sub-pixel phase.
    pub blur_px: f64,
    /// Gaussian sensor noise, grey levels (after blur, before rounding).
    pub noise_std: f64,
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            background: 120,
            supersample: 4,
            blur_px: 0.8,
            noise_std: 2.0,
        }
    }
}

/// Renders chessboard views through one camera (see the module docs).
#[derive(Debug, Clone)]
pub struct ChessboardRenderer {
    intrinsics: Intrinsics,
    /// Undistorted normalized coordinates at pixel corners `(u − ½, v − ½)`, a
    /// `(width + 1) × (height + 1)` lattice; NaN where undistortion fails.
    lattice: Vec<[f64; 2]>,
}

impl ChessboardRenderer {
    /// Precomputes the ray lattice of a camera.
    pub fn new(intrinsics: &Intrinsics) -> Self {
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
        let mut lattice = Vec::with_capacity((w + 1) * (h + 1));
        for j in 0..=h {
            for i in 0..=w {
                let u = i as f64 - 0.5;
                let v = j as f64 - 0.5;
                let d = Point2::new(
                    (u - intrinsics.cx) / intrinsics.fx,
                    (v - intrinsics.cy) / intrinsics.fy,
                );
                let p = undistort_normalized(&intrinsics.distortion, d)
                    .ok()
                    .filter(|p| {
                        // Keep only rays that map back to this pixel (the good branch).
                        let back = distort_normalized(&intrinsics.distortion, *p);
                        (back - d).norm() < 1e-9
                    })
                    .map(|p| [p.x, p.y])
                    .unwrap_or([f64::NAN, f64::NAN]);
                lattice.push(p);
            }
        }
        ChessboardRenderer {
            intrinsics: *intrinsics,
            lattice,
        }
    }

    /// The camera's intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Renders one 8-bit grey view (row-major, `width × height` bytes) of `board` at
    /// `cam_from_board` with the given settings (noise drawn from `rng`; values rounded
    /// and clamped to 0–255).
    pub fn render(
        &self,
        board: &Chessboard,
        cam_from_board: &Isometry3<f64>,
        settings: &ViewSettings,
        rng: &mut Rng,
    ) -> Vec<u8> {
        let background = settings.background;
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let n = settings.supersample.max(1);
        let board_from_cam = cam_from_board.inverse();
        // Plane z = 0 of the board in camera coordinates: n·X = n·t.
        let normal = cam_from_board.rotation * Vector3::z();
        let nt = normal.dot(&cam_from_board.translation.vector);
        let mut lin = vec![0.0f64; w * h];
        let stride = w + 1;
        for j in 0..h {
            for i in 0..w {
                let l00 = self.lattice[j * stride + i];
                let l10 = self.lattice[j * stride + i + 1];
                let l01 = self.lattice[(j + 1) * stride + i];
                let l11 = self.lattice[(j + 1) * stride + i + 1];
                let mut acc = 0.0;
                for b in 0..n {
                    let fy = (b as f64 + 0.5) / n as f64;
                    for a in 0..n {
                        let fx = (a as f64 + 0.5) / n as f64;
                        let mut xy = [0.0; 2];
                        for (k, v) in xy.iter_mut().enumerate() {
                            *v = (1.0 - fy) * ((1.0 - fx) * l00[k] + fx * l10[k])
                                + fy * ((1.0 - fx) * l01[k] + fx * l11[k]);
                        }
                        let d = Vector3::new(xy[0], xy[1], 1.0);
                        let den = normal.dot(&d);
                        let mut g = background as f64;
                        if d.iter().all(|v| v.is_finite()) && den.abs() > 1e-12 {
                            let lambda = nt / den;
                            if lambda > 0.0 {
                                let pb = board_from_cam * Point3::from(d * lambda);
                                if let Some(s) = board.shade(pb.x, pb.y) {
                                    g = s;
                                }
                            }
                        }
                        acc += g;
                    }
                }
                lin[j * w + i] = acc / (n * n) as f64;
            }
        }
        if settings.blur_px > 0.0 {
            lin = SeparableBlur::new(gaussian_kernel::<f64, f64>(settings.blur_px))
                .blur(&lin, w, h, 1);
        }
        lin.iter()
            .map(|&v| {
                let v = if settings.noise_std > 0.0 {
                    v + rng.gauss(0.0, settings.noise_std)
                } else {
                    v
                };
                v.round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }

    /// Ground truth: the distorted pixel of every inner corner (`None` behind the camera).
    pub fn corner_pixels(
        &self,
        board: &Chessboard,
        cam_from_board: &Isometry3<f64>,
    ) -> Vec<Option<Point2<f64>>> {
        (0..board.inner_cols * board.inner_rows)
            .map(|k| {
                kestrel_geometry::project_point(
                    &self.intrinsics,
                    &(cam_from_board * board.corner_in_board(k)),
                )
            })
            .collect()
    }

    /// `count` random board poses, each showing every square of the board (margin
    /// included) at least `border_px` inside the image: the board centre `distance_m`
    /// (min, max) metres away, tilted 10°–40° about a random in-plane
    /// axis and turned up to ±25° in its plane. Gives up on a pose after 200 draws and
    /// returns the poses found so far.
    pub fn random_poses(
        &self,
        board: &Chessboard,
        count: usize,
        distance_m: (f64, f64),
        border_px: f64,
        rng: &mut Rng,
    ) -> Vec<Isometry3<f64>> {
        let s = board.square_m;
        let centre = Vector3::new(
            (board.inner_cols as f64 - 1.0) * s / 2.0,
            (board.inner_rows as f64 - 1.0) * s / 2.0,
            0.0,
        );
        let m = (1.0 + board.margin_squares) * s;
        let outline = [
            Point3::new(-m, -m, 0.0),
            Point3::new(board.inner_cols as f64 * s - s + m, -m, 0.0),
            Point3::new(-m, board.inner_rows as f64 * s - s + m, 0.0),
            Point3::new(
                board.inner_cols as f64 * s - s + m,
                board.inner_rows as f64 * s - s + m,
                0.0,
            ),
        ];
        let (w, h) = (self.intrinsics.width as f64, self.intrinsics.height as f64);
        let mut poses = Vec::with_capacity(count);
        for _ in 0..count {
            for _attempt in 0..200 {
                let tilt = rng.range(10f64.to_radians(), 40f64.to_radians());
                let axis_angle = rng.range(0.0, std::f64::consts::TAU);
                let axis = Vector3::new(axis_angle.cos(), axis_angle.sin(), 0.0);
                let spin = rng.range(-25f64.to_radians(), 25f64.to_radians());
                let rot = UnitQuaternion::from_scaled_axis(axis * tilt)
                    * UnitQuaternion::from_scaled_axis(Vector3::z() * spin);
                let z = rng.range(distance_m.0, distance_m.1);
                let x = rng.range(-0.25, 0.25) * z;
                let y = rng.range(-0.2, 0.2) * z;
                // cam_from_board maps the board centre to (x, y, z).
                let t = Vector3::new(x, y, z) - rot * centre;
                let pose = Isometry3::from_parts(t.into(), rot);
                let inside = outline.iter().all(|p| {
                    kestrel_geometry::project_point(&self.intrinsics, &(pose * p)).is_some_and(
                        |q| {
                            q.x >= border_px
                                && q.y >= border_px
                                && q.x <= w - 1.0 - border_px
                                && q.y <= h - 1.0 - border_px
                        },
                    )
                });
                if inside {
                    poses.push(pose);
                    break;
                }
            }
        }
        poses
    }
}

/// A harder capture than [`ViewSettings`], for testing detection on what real cameras
/// deliver: several boards in one view, uneven lighting, linear motion blur and a soft
/// lens. The order of the effects is that of a camera: scene radiance × illumination,
/// motion blur (the exposure integrates the scene along the motion), lens blur, sensor
/// noise, rounding to 8 bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptureSettings {
    /// Grey level off every board.
    pub background: u8,
    /// Sub-samples a pixel along each axis (`n²` samples; 1 is enough under strong blur).
    pub supersample: usize,
    /// Gaussian lens blur (point-spread σ), pixels; 0 for none.
    pub blur_px: f64,
    /// Length of a linear motion blur, pixels (box kernel along the motion); 0 for none.
    pub motion_px: f64,
    /// Direction of the motion, radians from +u towards +v.
    pub motion_angle_rad: f64,
    /// Illumination gain at the two ends of the image along `light_angle_rad`
    /// (`[1.0, 1.0]`: uniform); linear in between.
    pub light_gain: [f64; 2],
    /// Direction in which the illumination changes, radians from +u towards +v.
    pub light_angle_rad: f64,
    /// Gaussian sensor noise, grey levels.
    pub noise_std: f64,
}

impl Default for CaptureSettings {
    /// The same capture as `ViewSettings::default()`: no motion, uniform light.
    fn default() -> Self {
        CaptureSettings {
            background: 120,
            supersample: 4,
            blur_px: 0.8,
            motion_px: 0.0,
            motion_angle_rad: 0.0,
            light_gain: [1.0, 1.0],
            light_angle_rad: 0.0,
            noise_std: 2.0,
        }
    }
}

/// Linear motion blur: each pixel becomes the mean of `taps` bilinear samples along a
/// segment of `len` pixels centred on it (border replicated).
fn motion_blur(img: &[f64], w: usize, h: usize, len: f64, angle: f64) -> Vec<f64> {
    let taps = (len.ceil() as usize).max(1) * 2 + 1;
    let (dx, dy) = (angle.cos(), angle.sin());
    let at = |x: isize, y: isize| {
        img[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize]
    };
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for t in 0..taps {
                let s = (t as f64 / (taps - 1) as f64 - 0.5) * len;
                let (fx, fy) = (x as f64 + s * dx, y as f64 + s * dy);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (ax, ay) = (fx - x0, fy - y0);
                let (xi, yi) = (x0 as isize, y0 as isize);
                acc += (1.0 - ay) * ((1.0 - ax) * at(xi, yi) + ax * at(xi + 1, yi))
                    + ay * ((1.0 - ax) * at(xi, yi + 1) + ax * at(xi + 1, yi + 1));
            }
            out[y * w + x] = acc / taps as f64;
        }
    }
    out
}

impl ChessboardRenderer {
    /// Renders one 8-bit grey capture (row-major) of several boards, each at its
    /// `cam_from_board`; where boards overlap the nearer one is seen. See
    /// [`CaptureSettings`] for the effects and their order.
    pub fn render_capture(
        &self,
        boards: &[(Chessboard, Isometry3<f64>)],
        settings: &CaptureSettings,
        rng: &mut Rng,
    ) -> Vec<u8> {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let n = settings.supersample.max(1);
        let planes: Vec<(Isometry3<f64>, Vector3<f64>, f64)> = boards
            .iter()
            .map(|(_, p)| {
                let normal = p.rotation * Vector3::z();
                (p.inverse(), normal, normal.dot(&p.translation.vector))
            })
            .collect();
        let (lx, ly) = (
            settings.light_angle_rad.cos(),
            settings.light_angle_rad.sin(),
        );
        // Projection of the image corners on the light direction: the gain's range.
        let proj: Vec<f64> = [
            (0.0, 0.0),
            (w as f64, 0.0),
            (0.0, h as f64),
            (w as f64, h as f64),
        ]
        .iter()
        .map(|(x, y)| x * lx + y * ly)
        .collect();
        let pmin = proj.iter().cloned().fold(f64::INFINITY, f64::min);
        let pmax = proj.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut lin = vec![0.0f64; w * h];
        let stride = w + 1;
        for j in 0..h {
            for i in 0..w {
                let l00 = self.lattice[j * stride + i];
                let l10 = self.lattice[j * stride + i + 1];
                let l01 = self.lattice[(j + 1) * stride + i];
                let l11 = self.lattice[(j + 1) * stride + i + 1];
                let mut acc = 0.0;
                for b in 0..n {
                    let fy = (b as f64 + 0.5) / n as f64;
                    for a in 0..n {
                        let fx = (a as f64 + 0.5) / n as f64;
                        let mut xy = [0.0; 2];
                        for (k, v) in xy.iter_mut().enumerate() {
                            *v = (1.0 - fy) * ((1.0 - fx) * l00[k] + fx * l10[k])
                                + fy * ((1.0 - fx) * l01[k] + fx * l11[k]);
                        }
                        let d = Vector3::new(xy[0], xy[1], 1.0);
                        let mut g = settings.background as f64;
                        if d.iter().all(|v| v.is_finite()) {
                            let mut nearest = f64::INFINITY;
                            for ((board, _), (board_from_cam, normal, nt)) in
                                boards.iter().zip(&planes)
                            {
                                let den = normal.dot(&d);
                                if den.abs() <= 1e-12 {
                                    continue;
                                }
                                let lambda = nt / den;
                                if lambda <= 0.0 || lambda >= nearest {
                                    continue;
                                }
                                let pb = board_from_cam * Point3::from(d * lambda);
                                if let Some(s) = board.shade(pb.x, pb.y) {
                                    g = s;
                                    nearest = lambda;
                                }
                            }
                        }
                        acc += g;
                    }
                }
                let along = ((i as f64 + 0.5) * lx + (j as f64 + 0.5) * ly - pmin)
                    / (pmax - pmin).max(1e-12);
                let gain = settings.light_gain[0]
                    + (settings.light_gain[1] - settings.light_gain[0]) * along;
                lin[j * w + i] = gain * acc / (n * n) as f64;
            }
        }
        if settings.motion_px > 0.0 {
            lin = motion_blur(&lin, w, h, settings.motion_px, settings.motion_angle_rad);
        }
        if settings.blur_px > 0.0 {
            lin = SeparableBlur::new(gaussian_kernel::<f64, f64>(settings.blur_px))
                .blur(&lin, w, h, 1);
        }
        lin.iter()
            .map(|&v| {
                let v = if settings.noise_std > 0.0 {
                    v + rng.gauss(0.0, settings.noise_std)
                } else {
                    v
                };
                v.round().clamp(0.0, 255.0) as u8
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn camera() -> Intrinsics {
        Intrinsics {
            width: 80,
            height: 60,
            fx: 100.0,
            fy: 100.0,
            cx: 40.0,
            cy: 30.0,
            distortion: [0.0; 5],
        }
    }

    fn board() -> Chessboard {
        Chessboard {
            inner_cols: 3,
            inner_rows: 2,
            square_m: 0.1,
            margin_squares: 0.5,
            dark: 0,
            bright: 200,
        }
    }

    /// A fronto-parallel board 1 m away (1 mm = 0.1 px): corner 0 at pixel
    /// (20.25, 30.0). With 4×4 sub-samples at ±1/8, ±3/8 px, pixel u = 20 (spanning
    /// 19.5–20.5) has 3 of 4 sample columns left of the edge at 20.25: exactly
    /// 0.75·left + 0.25·right, and pixels away from edges are pure square colours.
    #[test]
    fn fronto_parallel_area_weights_are_exact() {
        let r = ChessboardRenderer::new(&camera());
        let b = board();
        let pose = Isometry3::translation(-0.1975, 0.0, 1.0);
        let truth = r.corner_pixels(&b, &pose);
        let c0 = truth[0].unwrap();
        assert!((c0.x - 20.25).abs() < 1e-12 && (c0.y - 30.0).abs() < 1e-12);
        let s = ViewSettings {
            background: 100,
            supersample: 4,
            blur_px: 0.0,
            noise_std: 0.0,
        };
        let img = r.render(&b, &pose, &s, &mut Rng::new(1));
        let at = |u: usize, v: usize| img[v * 80 + u];
        // Square (1, 1) (x in [0, 0.1), y in [0, 0.1)) is dark: right of and below corner 0.
        // Pixel (25, 35) lies inside it; pixel (15, 35) in square (0, 1), bright.
        assert_eq!(at(25, 35), 0);
        assert_eq!(at(15, 35), 200);
        assert_eq!(at(15, 25), 0);
        // Row v = 35: pixel 20 straddles the edge at u = 20.25: 0.75 bright + 0.25 dark.
        assert_eq!(at(20, 35), 150);
        // Off the board (margin ends 0.15 m = 15 px left of corner 0 → u = 5.25).
        assert_eq!(at(2, 35), 100);
    }

    /// `render_capture` with one board and the default settings is `render` with the
    /// default `ViewSettings` (same effects, same order, same noise draws).
    #[test]
    fn capture_with_one_board_equals_render() {
        let r = ChessboardRenderer::new(&camera());
        let b = board();
        let pose = Isometry3::translation(-0.1975, 0.0, 1.0);
        let a = r.render(&b, &pose, &ViewSettings::default(), &mut Rng::new(3));
        let c = r.render_capture(&[(b, pose)], &CaptureSettings::default(), &mut Rng::new(3));
        assert_eq!(a, c);
    }

    /// A horizontal motion blur of length L turns a vertical edge into a ramp L pixels
    /// wide and leaves a horizontal edge sharp.
    #[test]
    fn motion_blur_smears_along_the_motion_only() {
        let (w, h) = (40, 40);
        let img: Vec<f64> = (0..w * h)
            .map(|i| {
                if (i % w) < 20 && (i / w) < 20 {
                    0.0
                } else {
                    100.0
                }
            })
            .collect();
        let out = motion_blur(&img, w, h, 8.0, 0.0);
        // Row 10 crosses the vertical edge between u = 19 and 20: a ramp from 16 to 23.
        assert!(out[10 * w + 14] < 1e-9 && (out[10 * w + 25] - 100.0).abs() < 1e-9);
        assert!(out[10 * w + 19] > 20.0 && out[10 * w + 19] < 80.0);
        // Column 10 crosses the horizontal edge: unchanged.
        assert_eq!(out[19 * w + 10], 0.0);
        assert_eq!(out[20 * w + 10], 100.0);
    }

    /// Every generated pose shows the whole board inside the image border.
    #[test]
    fn random_poses_keep_the_board_in_view() {
        let cam = Intrinsics {
            width: 640,
            height: 480,
            fx: 600.0,
            fy: 600.0,
            cx: 320.0,
            cy: 240.0,
            distortion: [-0.2, 0.05, 0.0, 0.0, 0.0],
        };
        let b = Chessboard {
            inner_cols: 9,
            inner_rows: 6,
            square_m: 0.025,
            margin_squares: 0.8,
            dark: 30,
            bright: 220,
        };
        let r = ChessboardRenderer::new(&cam);
        let mut rng = Rng::new(9);
        let poses = r.random_poses(&b, 20, (0.35, 0.6), 10.0, &mut rng);
        assert_eq!(poses.len(), 20);
        for p in &poses {
            for c in r.corner_pixels(&b, p) {
                let c = c.unwrap();
                assert!(c.x > 10.0 && c.y > 10.0 && c.x < 629.0 && c.y < 469.0);
            }
        }
    }
}
