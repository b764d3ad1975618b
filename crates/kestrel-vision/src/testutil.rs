//! Test-only rasteriser: anti-aliased discs and shapes with analytic geometry, seeded
//! Gaussian noise, written as RGB8 or YUYV. Independent of the simulator crate.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::MarkerClass;
use kestrel_types::{YuvBox, rng::Rng};

/// Supersampling per axis (64 samples a pixel: coverage quantised to 1/64).
const SS: usize = 8;

/// Linear-light RGB canvas in 8-bit units (not yet quantised).
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    pub px: Vec<[f64; 3]>,
}

pub const BG: [f64; 3] = [12.0, 14.0, 18.0];
pub const RED: [f64; 3] = [255.0, 40.0, 40.0];
pub const GREEN: [f64; 3] = [40.0, 255.0, 60.0];
pub const BLUE: [f64; 3] = [60.0, 100.0, 255.0];
pub const MAGENTA: [f64; 3] = [255.0, 60.0, 255.0];
pub const COLOURS: [[f64; 3]; 4] = [RED, GREEN, BLUE, MAGENTA];

impl Canvas {
    pub fn new(w: usize, h: usize, bg: [f64; 3]) -> Self {
        Canvas {
            w,
            h,
            px: vec![bg; w * h],
        }
    }

    /// Paints `col` with supersampled coverage of the shape `inside(u, v)` over the pixel
    /// box `[u0, u1] × [v0, v1]` (pixel centres at integer coordinates).
    pub fn paint(
        &mut self,
        (u0, v0, u1, v1): (f64, f64, f64, f64),
        col: [f64; 3],
        inside: impl Fn(f64, f64) -> bool,
    ) {
        let x0 = (u0.floor() - 1.0).max(0.0) as usize;
        let y0 = (v0.floor() - 1.0).max(0.0) as usize;
        let x1 = ((u1.ceil() + 1.0) as usize).min(self.w - 1);
        let y1 = ((v1.ceil() + 1.0) as usize).min(self.h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let mut n = 0;
                for j in 0..SS {
                    for i in 0..SS {
                        let su = x as f64 - 0.5 + (i as f64 + 0.5) / SS as f64;
                        let sv = y as f64 - 0.5 + (j as f64 + 0.5) / SS as f64;
                        n += usize::from(inside(su, sv));
                    }
                }
                if n > 0 {
                    let c = n as f64 / (SS * SS) as f64;
                    let p = &mut self.px[y * self.w + x];
                    for k in 0..3 {
                        p[k] = p[k] * (1.0 - c) + col[k] * c;
                    }
                }
            }
        }
    }

    /// A glowing, shaded sphere: brightness `1 − limb·(ρ/r)²` across the disc (ρ the
    /// distance from the centre), supersampled, over a faint halo of radius 1.6 r and
    /// opacity 0.15 — radially symmetric, so the centre stays `(cu, cv)`.
    pub fn glowing_sphere(&mut self, cu: f64, cv: f64, r: f64, col: [f64; 3], limb: f64) {
        let halo = 1.6 * r;
        let e = halo + 1.0;
        let x0 = ((cu - e).floor().max(0.0)) as usize;
        let y0 = ((cv - e).floor().max(0.0)) as usize;
        let x1 = ((cu + e).ceil() as usize).min(self.w - 1);
        let y1 = ((cv + e).ceil() as usize).min(self.h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (mut c_halo, mut c_disc, mut shade) = (0.0, 0.0, 0.0);
                for j in 0..SS {
                    for i in 0..SS {
                        let su = x as f64 - 0.5 + (i as f64 + 0.5) / SS as f64;
                        let sv = y as f64 - 0.5 + (j as f64 + 0.5) / SS as f64;
                        let rho2 = (su - cu).powi(2) + (sv - cv).powi(2);
                        if rho2 <= r * r {
                            c_disc += 1.0;
                            shade += 1.0 - limb * rho2 / (r * r);
                        } else if rho2 <= halo * halo {
                            c_halo += 1.0;
                        }
                    }
                }
                let n = (SS * SS) as f64;
                let p = &mut self.px[y * self.w + x];
                for k in 0..3 {
                    let glow = 0.15 * c_halo / n;
                    p[k] = p[k] * (1.0 - c_disc / n - glow) + col[k] * (shade / n + glow);
                }
            }
        }
    }

    /// A disc of colour `col` hidden beyond the chord at `d·r` from its centre, in the
    /// direction `angle`, by a dark grey occluder with a straight edge (the frame of the
    /// quadcopter, a boom).
    pub fn disc_behind_edge(
        &mut self,
        (cu, cv, r): (f64, f64, f64),
        col: [f64; 3],
        angle: f64,
        d: f64,
    ) {
        self.disc(cu, cv, r, col);
        self.half_plane(
            cu,
            cv,
            (angle.cos(), angle.sin()),
            d * r,
            2.0 * r,
            [35.0, 35.0, 38.0],
        );
    }

    pub fn disc(&mut self, cu: f64, cv: f64, r: f64, col: [f64; 3]) {
        self.paint((cu - r, cv - r, cu + r, cv + r), col, |u, v| {
            (u - cu).powi(2) + (v - cv).powi(2) <= r * r
        });
    }

    /// A real LED ball on a table, as in the real photos (`../shared/data/real-leds`):
    /// its glow on the table first (an ellipse of `glow`, 1.6 r × 0.8 r, centred 0.9 r
    /// below the ball), then the ball in three zones — a near-white highlight (`top`)
    /// within 0.9 r of the point r above its centre, the colour of its lower half
    /// (`bottom`, the glow's hue but brighter) within 0.9 r of the point r below it, and
    /// the LED's colour (`band`) between them, a band thin in the middle and wide at the
    /// flanks. Each zone is a piece of the one disc, so its limb is the circle
    /// `(cu, cv, r)`.
    pub fn lit_ball(
        &mut self,
        (cu, cv, r): (f64, f64, f64),
        top: [f64; 3],
        band: [f64; 3],
        bottom: [f64; 3],
        glow: [f64; 3],
    ) {
        let (gu, gv, ga, gb) = (cu, cv + 0.9 * r, 1.6 * r, 0.8 * r);
        self.paint((gu - ga, gv - gb, gu + ga, gv + gb), glow, |u, v| {
            ((u - gu) / ga).powi(2) + ((v - gv) / gb).powi(2) <= 1.0
        });
        let in_disc = move |u: f64, v: f64| (u - cu).powi(2) + (v - cv).powi(2) <= r * r;
        let near = move |u: f64, v: f64, dv: f64| {
            (u - cu).powi(2) + (v - cv - dv).powi(2) <= (0.9 * r).powi(2)
        };
        let bbox = (cu - r, cv - r, cu + r, cv + r);
        self.paint(bbox, band, in_disc);
        self.paint(bbox, top, |u, v| in_disc(u, v) && near(u, v, -r));
        self.paint(bbox, bottom, |u, v| in_disc(u, v) && near(u, v, r));
    }

    /// A ball lit from one side: `col` scaled by `1 − falloff·(d / r)²` (at least 0.2),
    /// `d` the distance from the light's point `(cu, cv) + r·light` on it, supersampled
    /// over its disc. The shading has no edge; the limb `(cu, cv, r)` does.
    pub fn shaded_ball(
        &mut self,
        (cu, cv, r): (f64, f64, f64),
        col: [f64; 3],
        light: (f64, f64),
        falloff: f64,
    ) {
        let (lu, lv) = (cu + r * light.0, cv + r * light.1);
        let x0 = (cu - r - 1.0).floor().max(0.0) as usize;
        let y0 = (cv - r - 1.0).floor().max(0.0) as usize;
        let x1 = ((cu + r + 1.0).ceil() as usize).min(self.w - 1);
        let y1 = ((cv + r + 1.0).ceil() as usize).min(self.h - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (mut n, mut sum) = (0usize, [0.0f64; 3]);
                for j in 0..SS {
                    for i in 0..SS {
                        let su = x as f64 - 0.5 + (i as f64 + 0.5) / SS as f64;
                        let sv = y as f64 - 0.5 + (j as f64 + 0.5) / SS as f64;
                        if (su - cu).powi(2) + (sv - cv).powi(2) > r * r {
                            continue;
                        }
                        let d2 = ((su - lu).powi(2) + (sv - lv).powi(2)) / (r * r);
                        let b = (1.0 - falloff * d2).max(0.2);
                        n += 1;
                        for k in 0..3 {
                            sum[k] += b * col[k];
                        }
                    }
                }
                if n > 0 {
                    let c = n as f64 / (SS * SS) as f64;
                    let p = &mut self.px[y * self.w + x];
                    for k in 0..3 {
                        p[k] = p[k] * (1.0 - c) + sum[k] / (SS * SS) as f64;
                    }
                }
            }
        }
    }

    /// Rectangle of half-sizes `(hw, hh)` centred at `(cu, cv)`, rotated by `angle` rad.
    pub fn rect(&mut self, cu: f64, cv: f64, hw: f64, hh: f64, angle: f64, col: [f64; 3]) {
        let (s, c) = angle.sin_cos();
        let e = hw.hypot(hh);
        self.paint((cu - e, cv - e, cu + e, cv + e), col, |u, v| {
            let (du, dv) = (u - cu, v - cv);
            let a = c * du + s * dv;
            let b = -s * du + c * dv;
            a.abs() <= hw && b.abs() <= hh
        });
    }

    /// Paints `col` over the half-plane `(p − (cu, cv))·n > d` within `extent` px of
    /// `(cu, cv)`: an occluder with a straight edge.
    pub fn half_plane(
        &mut self,
        cu: f64,
        cv: f64,
        n: (f64, f64),
        d: f64,
        extent: f64,
        col: [f64; 3],
    ) {
        self.paint(
            (cu - extent, cv - extent, cu + extent, cv + extent),
            col,
            |u, v| (u - cu) * n.0 + (v - cv) * n.1 > d,
        );
    }

    pub fn to_rgb8(&self, sigma: f64, rng: &mut Rng) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.w * self.h * 3);
        for p in &self.px {
            for &c in p {
                out.push(q(c + sigma * rng.normal()));
            }
        }
        out
    }

    /// YUYV 4:2:2 as a webcam makes it: Y per pixel, U and V of the pair's mean colour.
    pub fn to_yuyv(&self, sigma: f64, rng: &mut Rng) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.w * self.h * 2);
        for pair in self.px.chunks_exact(2) {
            let [y0, _, _] = yuv_f(pair[0]);
            let [y1, _, _] = yuv_f(pair[1]);
            let mean = [
                0.5 * (pair[0][0] + pair[1][0]),
                0.5 * (pair[0][1] + pair[1][1]),
                0.5 * (pair[0][2] + pair[1][2]),
            ];
            let [_, u, v] = yuv_f(mean);
            out.push(q(y0 + sigma * rng.normal()));
            out.push(q(u + sigma * rng.normal()));
            out.push(q(y1 + sigma * rng.normal()));
            out.push(q(v + sigma * rng.normal()));
        }
        out
    }
}

fn q(x: f64) -> u8 {
    x.round().clamp(0.0, 255.0) as u8
}

pub fn yuv_f(c: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = c;
    [
        0.299 * r + 0.587 * g + 0.114 * b,
        128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b,
        128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b,
    ]
}

/// A class for a marker of colour `col`: Y from 55 % of the marker's luma (hits where
/// coverage ≳ ½ over the dark background), U and V within ±30 of the marker's.
pub fn class_for(col: [f64; 3], min_r: f64, max_r: f64) -> MarkerClass {
    let [y, u, v] = yuv_f(col);
    let c = |x: f64| x.round().clamp(0.0, 255.0) as u8;
    let b = YuvBox {
        min: [c(0.55 * y), c(u - 30.0), c(v - 30.0)],
        max: [255, c(u + 30.0), c(v + 30.0)],
    };
    MarkerClass {
        yuv: b,
        grow: b,
        min_radius_px: min_r,
        max_radius_px: max_r,
        diameter_m: None,
    }
}

/// Fraction of a disc's area beyond a chord at distance `d·R` from the centre.
pub fn segment_fraction(d: f64) -> f64 {
    (d.acos() - d * (1.0 - d * d).sqrt()) / std::f64::consts::PI
}

/// Chord distance (in radii) that hides `frac` of the disc (bisection).
pub fn chord_for_fraction(frac: f64) -> f64 {
    let (mut lo, mut hi) = (-1.0f64, 1.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if segment_fraction(mid) > frac {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}
