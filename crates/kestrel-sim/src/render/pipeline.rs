//! The per-frame webcam pipeline of [`super::MarkerRenderer`]: the rasterised linear
//! scene → glow, vignetting, exposure → sensor and ISP ([`super::webcam::Isp`]) → MJPEG
//! → the output format. See [`super::WebcamModel`] for the model.

use super::raster::FastRng;
use super::webcam::{Isp, WebcamModel, vignetting_map};
use super::{MarkerRenderer, RenderError, RenderTruth, SensorNoise, yuyv_pair};
use kestrel_types::{Frame, PixelFormat};
use kestrel_vision::{PxRect, merge_rects};

/// Side of a JPEG 4:2:0 MCU, pixels: the unit the pipeline works in.
const MCU: usize = 16;

#[derive(Debug, Clone)]
pub(crate) struct WebcamState {
    isp: Isp,
    w: usize,
    h: usize,
    /// Padded to whole MCUs.
    pw: usize,
    ph: usize,
    /// `exposure_gain · vignetting` per pixel.
    vig: Vec<f32>,
    /// The static scene (background and distractors, blurred) × `vig`, linear RGB.
    lin_static: Vec<f32>,
    /// This frame's linear irradiance (equals `lin_static` outside `dirty_scene`).
    scene: Vec<f32>,
    dirty_scene: Vec<PxRect>,
    regions: Vec<PxRect>,
    /// Processed static frames (RGB8, decoded), see `WebcamModel::background_bank`.
    bank: Vec<Vec<u8>>,
    /// Scratch RGB8 frame for region processing.
    work: Vec<u8>,
    /// RGB8 output before YUYV packing.
    rgb: Vec<u8>,
    normals: Vec<f32>,
}

impl WebcamState {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        model: &WebcamModel,
        noise: &SensorNoise,
        w: usize,
        h: usize,
        principal_px: (f64, f64),
        center_xy: &[[f32; 2]],
        static_src: &[f32],
        normals: &[f32],
    ) -> Result<WebcamState, RenderError> {
        let isp = Isp::new(model, w, h, noise.read_noise_dn, noise.shot_dn2_per_dn)?;
        let gain = model.exposure_gain as f32;
        let vig: Vec<f32> = vignetting_map(
            &model.vignetting,
            center_xy,
            w,
            h,
            principal_px.0,
            principal_px.1,
        )
        .into_iter()
        .map(|x| x * gain)
        .collect();
        let lin_static: Vec<f32> = static_src
            .iter()
            .enumerate()
            .map(|(i, &x)| x * vig[i / 3])
            .collect();
        let mut st = WebcamState {
            isp,
            w,
            h,
            pw: w.div_ceil(MCU) * MCU,
            ph: h.div_ceil(MCU) * MCU,
            vig,
            scene: lin_static.clone(),
            lin_static,
            dirty_scene: Vec::new(),
            regions: Vec::new(),
            bank: Vec::new(),
            work: vec![0; w * h * 3],
            rgb: vec![0; w * h * 3],
            normals: normals.to_vec(),
        };
        let full = PxRect {
            u0: 0,
            v0: 0,
            u1: st.pw,
            v1: st.ph,
        };
        for k in 0..model.background_bank {
            let mut fast = FastRng::new(0x6261_6e6b_0000_0000 ^ k as u64);
            let mut out = vec![0u8; w * h * 3];
            st.process_region(&full, &mut out, &mut fast);
            st.bank.push(out);
        }
        Ok(st)
    }

    /// Sensor, ISP and JPEG over the MCU-aligned region `r` (padded coordinates) of
    /// `scene`, into `out` (RGB8, `w × h`).
    fn process_region(&mut self, r: &PxRect, out: &mut [u8], fast: &mut FastRng) {
        let clipped = PxRect {
            u0: r.u0,
            v0: r.v0,
            u1: r.u1.min(self.w),
            v1: r.v1.min(self.h),
        };
        self.isp
            .process(&self.scene, &clipped, out, fast, &self.normals);
        if let Some(j) = &mut self.isp.jpeg {
            j.roundtrip_region(out, self.w, r.u0, r.v0, r.u1, r.v1);
        }
    }

    /// Renders the frame from the rasterised signal of `r` (its `out_tiles` hold where
    /// this frame differs from the static scene).
    pub(crate) fn render(
        &mut self,
        r: &MarkerRenderer,
        truth: &RenderTruth,
        frame: &mut Frame,
        fast: &mut FastRng,
    ) {
        let (w, h) = (self.w, self.h);
        // 1. Reset the scene where the last frame drew.
        for d in &self.dirty_scene {
            for v in d.v0..d.v1 {
                let a = (v * w + d.u0) * 3;
                let b = (v * w + d.u1) * 3;
                self.scene[a..b].copy_from_slice(&self.lin_static[a..b]);
            }
        }
        self.dirty_scene.clear();
        // 2. This frame's objects, times exposure and vignetting.
        let src: &[f32] = if r.blur.radius() > 0 {
            &r.blurred
        } else {
            &r.signal
        };
        for t in &r.out_tiles {
            for v in t.v0..t.v1 {
                for u in t.u0..t.u1 {
                    let p = v * w + u;
                    let g = self.vig[p];
                    for c in 0..3 {
                        self.scene[p * 3 + c] = src[p * 3 + c] * g;
                    }
                }
            }
            self.dirty_scene.push(*t);
        }
        // 3. Glow around every marker, at its mid-exposure position (the halo is smooth:
        //    its motion blur is negligible), scaled by the visible fraction.
        let glow = self.isp.model.glow;
        if glow.fraction > 0.0 {
            for m in &truth.markers {
                let (radius_m, _, rgb) = r.markers[m.marker];
                let Some(c) = m.center_px else {
                    continue;
                };
                let c_cam = r.camera.cam_from_ref * m.center_in_ref_m;
                let Some(area) = r.area_px(&c_cam.coords, radius_m) else {
                    continue;
                };
                let rad = (area / std::f64::consts::PI).sqrt();
                let l = glow.length_px(rad);
                if l <= 0.0 || m.visible_fraction <= 0.0 {
                    continue;
                }
                let reach = rad + 8.0 * l;
                let Some(rect) = super::raster::clip_continuous_rect(
                    c.x - reach,
                    c.x + reach,
                    c.y - reach,
                    c.y + reach,
                    w,
                    h,
                ) else {
                    continue;
                };
                let a = glow.profile(m.visible_fraction, rad, 0.0) as f32;
                let col = rgb.map(|x| x as f32 * a);
                let (cx, cy) = (c.x as f32, c.y as f32);
                let (radf, inv_l) = (rad as f32, 1.0 / l as f32);
                for v in rect.v0..rect.v1 {
                    let dy = v as f32 - cy;
                    for u in rect.u0..rect.u1 {
                        let dx = u as f32 - cx;
                        let d = (dx * dx + dy * dy).sqrt();
                        let f = if d < radf {
                            1.0
                        } else {
                            (-(d - radf) * inv_l).exp()
                        };
                        let p = v * w + u;
                        let g = f * self.vig[p];
                        for (x, &cc) in self.scene[p * 3..p * 3 + 3].iter_mut().zip(&col) {
                            *x += cc * g;
                        }
                    }
                }
                self.dirty_scene.push(rect);
            }
        }
        // 4. Regions to process.
        self.regions.clear();
        let (pw, ph) = (self.pw, self.ph);
        let full = PxRect {
            u0: 0,
            v0: 0,
            u1: pw,
            v1: ph,
        };
        let use_bank = !self.bank.is_empty();
        if use_bank {
            let reach = self.isp.model.reach_px();
            for d in &self.dirty_scene {
                let g = PxRect {
                    u0: (d.u0.saturating_sub(reach) / MCU).saturating_sub(1) * MCU,
                    v0: (d.v0.saturating_sub(reach) / MCU).saturating_sub(1) * MCU,
                    u1: ((d.u1 + reach).div_ceil(MCU) * MCU + MCU).min(pw),
                    v1: ((d.v1 + reach).div_ceil(MCU) * MCU + MCU).min(ph),
                };
                self.regions.push(g);
            }
            merge_rects(&mut self.regions);
        } else {
            self.regions.push(full);
        }
        // 5. Output RGB8: bank blocks, then the processed regions' interiors.
        let mut out = std::mem::take(if frame.format == PixelFormat::Rgb8 {
            &mut frame.data
        } else {
            &mut self.rgb
        });
        if use_bank {
            let n = self.bank.len() as u64;
            for bv in (0..h).step_by(MCU) {
                for bu in (0..w).step_by(MCU) {
                    let k = (fast.next_u64() % n) as usize;
                    let src = &self.bank[k];
                    let (u1, v1) = ((bu + MCU).min(w), (bv + MCU).min(h));
                    for v in bv..v1 {
                        let a = (v * w + bu) * 3;
                        let b = (v * w + u1) * 3;
                        out[a..b].copy_from_slice(&src[a..b]);
                    }
                }
            }
            let mut work = std::mem::take(&mut self.work);
            for i in 0..self.regions.len() {
                let g = self.regions[i];
                self.process_region(&g, &mut work, fast);
                // The ring of one MCU only gave context, except at the image border.
                let inner = PxRect {
                    u0: if g.u0 == 0 { 0 } else { g.u0 + MCU },
                    v0: if g.v0 == 0 { 0 } else { g.v0 + MCU },
                    u1: if g.u1 >= pw { w } else { (g.u1 - MCU).min(w) },
                    v1: if g.v1 >= ph { h } else { (g.v1 - MCU).min(h) },
                };
                for v in inner.v0..inner.v1 {
                    let a = (v * w + inner.u0) * 3;
                    let b = (v * w + inner.u1) * 3;
                    out[a..b].copy_from_slice(&work[a..b]);
                }
            }
            self.work = work;
        } else {
            self.process_region(&full, &mut out, fast);
        }
        // 6. Pack.
        if frame.format == PixelFormat::Rgb8 {
            frame.data = out;
        } else {
            let row_bytes = frame.format.row_bytes(w as u32);
            for v in 0..h {
                for u in (0..w).step_by(2) {
                    let p = (v * w + u) * 3;
                    let a = [out[p], out[p + 1], out[p + 2]];
                    let b = [out[p + 3], out[p + 4], out[p + 5]];
                    let o = v * row_bytes + u * 2;
                    frame.data[o..o + 4].copy_from_slice(&yuyv_pair(a, b));
                }
            }
            self.rgb = out;
        }
    }
}
