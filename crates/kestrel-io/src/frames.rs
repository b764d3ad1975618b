//! Frame folders: `DIR/<camera name>/<index:06>.png`, index from 0, 8-bit RGB or grey
//! PNG, optional `DIR/timestamps.csv` with header `frame,t_s` (otherwise t = index / fps).

use crate::{IoError, fs_err};
use kestrel_types::{
    Frame, FrameSet, FrameSlot, FrameSource, PixelFormat, RawEncoding, Rig, TimeNs, ns_from_s,
};
use std::path::{Path, PathBuf};

/// An opened frame folder: which files exist, how many frames, and their times.
#[derive(Debug, Clone)]
pub struct FrameFolder {
    /// The folder.
    pub dir: PathBuf,
    /// Camera names (the rig's order).
    pub cameras: Vec<String>,
    /// Number of frames (the same for every camera).
    pub frame_count: usize,
    /// Capture time of each frame.
    pub t_ns: Vec<TimeNs>,
    /// Whether the times came from `timestamps.csv` (else from the frame rate).
    pub from_timestamps_csv: bool,
}

fn png_indices(dir: &Path) -> Result<Vec<usize>, IoError> {
    let mut idx = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(fs_err(dir))? {
        let entry = entry.map_err(fs_err(dir))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if let Some(stem) = name.strip_suffix(".png")
            && let Ok(i) = stem.parse::<usize>()
        {
            idx.push(i);
        }
    }
    idx.sort_unstable();
    Ok(idx)
}

impl FrameFolder {
    /// Opens `dir` for the cameras of `rig`. Checks that each camera's sub-folder exists,
    /// that frames are numbered 0..n without gaps and that every camera has the same
    /// number of frames; reads `timestamps.csv` if present, else uses `fps`.
    pub fn open(dir: &Path, rig: &Rig, fps: f64) -> Result<Self, IoError> {
        if !dir.is_dir() {
            return Err(IoError::Missing {
                path: dir.to_path_buf(),
                what: "frame folder".into(),
            });
        }
        let mut counts = Vec::new();
        for cam in &rig.cameras {
            let sub = dir.join(&cam.name);
            if !sub.is_dir() {
                return Err(IoError::Missing {
                    path: sub,
                    what: format!(
                        "folder for camera {:?} (one sub-folder per rig camera)",
                        cam.name
                    ),
                });
            }
            let idx = png_indices(&sub)?;
            if let Some((k, i)) = idx.iter().enumerate().find(|(k, i)| *k != **i) {
                return Err(IoError::Format {
                    path: sub.join(format!("{k:06}.png")),
                    message: format!(
                        "missing frame: frames must be numbered from 000000 without gaps (next found is {i:06}.png)"
                    ),
                });
            }
            if idx.is_empty() {
                return Err(IoError::Format {
                    path: sub,
                    message: "no frames: expected images named 000000.png, 000001.png, …"
                        .to_string(),
                });
            }
            // A rig whose image size differs from the frames is an error up front, not a
            // reason on every frame (the first frame's header is enough: all frames of a
            // camera are checked again as they are loaded).
            let first = sub.join("000000.png");
            if let Ok((w, h)) = image::ImageReader::open(&first)
                .and_then(|r| r.with_guessed_format())
                .map_err(|e| e.to_string())
                .and_then(|r| r.into_dimensions().map_err(|e| e.to_string()))
            {
                let (rw, rh) = (cam.intrinsics.width, cam.intrinsics.height);
                if (w, h) != (rw, rh) {
                    return Err(IoError::Format {
                        path: first,
                        message: format!(
                            "image is {w}x{h} but the rig says camera {:?} is {rw}x{rh} \
                             (wrong rig for these frames?)",
                            cam.name
                        ),
                    });
                }
            }
            counts.push(idx.len());
        }
        let frame_count = counts.first().copied().unwrap_or(0);
        if counts.iter().any(|&c| c != frame_count) {
            let list: Vec<String> = rig
                .cameras
                .iter()
                .zip(&counts)
                .map(|(c, n)| format!("{} has {n}", c.name))
                .collect();
            return Err(IoError::Format {
                path: dir.to_path_buf(),
                message: format!(
                    "unequal frame counts: {} (every camera needs the same frames)",
                    list.join(", ")
                ),
            });
        }
        let csv = dir.join("timestamps.csv");
        let (t_ns, from_csv) = if csv.is_file() {
            (read_timestamps(&csv, frame_count)?, true)
        } else {
            if !(fps.is_finite() && fps > 0.0) {
                return Err(IoError::Format {
                    path: dir.to_path_buf(),
                    message: format!(
                        "no timestamps.csv and --fps {fps} is not a positive frame rate"
                    ),
                });
            }
            (
                (0..frame_count)
                    .map(|i| ns_from_s(i as f64 / fps))
                    .collect(),
                false,
            )
        };
        Ok(FrameFolder {
            dir: dir.to_path_buf(),
            cameras: rig.cameras.iter().map(|c| c.name.clone()).collect(),
            frame_count,
            t_ns,
            from_timestamps_csv: from_csv,
        })
    }

    /// Path of one frame.
    pub fn path(&self, camera: usize, index: usize) -> PathBuf {
        self.dir
            .join(&self.cameras[camera])
            .join(format!("{index:06}.png"))
    }

    /// Loads one frame as RGB8 (or Gray8 for grey PNGs), checking its size against
    /// `width`×`height`.
    pub fn load(
        &self,
        camera: usize,
        index: usize,
        width: u32,
        height: u32,
    ) -> Result<Frame, IoError> {
        self.load_with_bytes(camera, index, width, height, false)
            .map(|(f, _)| f)
    }

    /// [`FrameFolder::load`], also returning the file's bytes when `keep_bytes`.
    pub fn load_with_bytes(
        &self,
        camera: usize,
        index: usize,
        width: u32,
        height: u32,
        keep_bytes: bool,
    ) -> Result<(Frame, Option<Vec<u8>>), IoError> {
        let path = self.path(camera, index);
        let bytes = std::fs::read(&path).map_err(fs_err(&path))?;
        let mut frame = decode_png(&path, &bytes)?;
        if frame.width != width || frame.height != height {
            return Err(IoError::Format {
                path,
                message: format!(
                    "image is {}x{} but the rig says camera {:?} is {width}x{height}",
                    frame.width, frame.height, self.cameras[camera]
                ),
            });
        }
        frame.camera = camera;
        frame.seq = index as u64;
        frame.t_ns = self.t_ns.get(index).copied().unwrap_or(0);
        Ok((frame, keep_bytes.then_some(bytes)))
    }
}

fn read_timestamps(path: &Path, frame_count: usize) -> Result<Vec<TimeNs>, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let fmt = |line: usize, message: String| IoError::Format {
        path: path.to_path_buf(),
        message: format!("line {}: {message}", line + 1),
    };
    match lines.next() {
        Some((_, h)) if h.trim().replace(' ', "") == "frame,t_s" => {}
        Some((n, h)) => {
            return Err(fmt(
                n,
                format!("expected the header `frame,t_s`, got `{h}`"),
            ));
        }
        None => return Err(fmt(0, "empty file; expected the header `frame,t_s`".into())),
    }
    let mut t: Vec<Option<(TimeNs, usize)>> = vec![None; frame_count];
    for (n, line) in lines {
        let mut parts = line.split(',');
        let (Some(f), Some(ts), None) = (parts.next(), parts.next(), parts.next()) else {
            return Err(fmt(n, format!("expected `frame,t_s`, got `{line}`")));
        };
        let f: usize = f
            .trim()
            .parse()
            .map_err(|_| fmt(n, format!("frame `{f}` is not a frame index")))?;
        let ts: f64 = ts
            .trim()
            .parse()
            .map_err(|_| fmt(n, format!("t_s `{ts}` is not a number")))?;
        if !ts.is_finite() || ts < 0.0 {
            return Err(fmt(
                n,
                format!("t_s {ts} is not a non-negative time in seconds"),
            ));
        }
        if f >= frame_count {
            return Err(fmt(
                n,
                format!("frame {f} does not exist (the folder has {frame_count} frames)"),
            ));
        }
        if t[f].is_some() {
            return Err(fmt(n, format!("frame {f} is listed twice")));
        }
        t[f] = Some((ns_from_s(ts), n));
    }
    let mut out: Vec<TimeNs> = Vec::with_capacity(frame_count);
    for (i, x) in t.into_iter().enumerate() {
        let Some((t_ns, line)) = x else {
            return Err(IoError::Format {
                path: path.to_path_buf(),
                message: format!("no time for frame {i}"),
            });
        };
        if let Some(&prev) = out.last()
            && t_ns <= prev
        {
            return Err(fmt(
                line,
                format!(
                    "frame {i} is at {:.9} s, not after frame {} ({:.9} s): capture times must \
                     increase with the frame index",
                    t_ns as f64 * 1e-9,
                    i - 1,
                    prev as f64 * 1e-9
                ),
            ));
        }
        out.push(t_ns);
    }
    Ok(out)
}

/// Decodes a PNG file into an RGB8 (or Gray8) frame. A corrupt or truncated file is an
/// error naming the file.
pub fn load_png(path: &Path) -> Result<Frame, IoError> {
    let bytes = std::fs::read(path).map_err(fs_err(path))?;
    decode_png(path, &bytes)
}

/// Decodes PNG bytes read from `path` (named in errors) into an RGB8 or Gray8 frame.
pub fn decode_png(path: &Path, bytes: &[u8]) -> Result<Frame, IoError> {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png).map_err(|e| {
        IoError::Format {
            path: path.to_path_buf(),
            message: format!("not a readable PNG: {e}"),
        }
    })?;
    let (format, width, height, data) = match img {
        image::DynamicImage::ImageLuma8(g) => {
            (PixelFormat::Gray8, g.width(), g.height(), g.into_raw())
        }
        other => {
            let rgb = other.to_rgb8();
            (PixelFormat::Rgb8, rgb.width(), rgb.height(), rgb.into_raw())
        }
    };
    Ok(Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width,
        height,
        format,
        data,
    })
}

/// Encodes a frame as PNG (YUYV is converted to RGB with BT.601 full range).
pub fn write_png(path: &Path, frame: &Frame) -> Result<(), IoError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(fs_err(parent))?;
    }
    let bad = |m: &str| IoError::Format {
        path: path.to_path_buf(),
        message: m.to_string(),
    };
    let expected = frame.format.row_bytes(frame.width) * frame.height as usize;
    if frame.data.len() != expected {
        return Err(bad(
            "frame buffer length does not match its size and format",
        ));
    }
    let (data, color) = match frame.format {
        PixelFormat::Rgb8 => (frame.data.clone(), image::ExtendedColorType::Rgb8),
        PixelFormat::Gray8 => (frame.data.clone(), image::ExtendedColorType::L8),
        PixelFormat::Yuyv => {
            let mut rgb = Vec::with_capacity(frame.width as usize * frame.height as usize * 3);
            for q in frame.data.chunks_exact(4) {
                rgb.extend_from_slice(&kestrel_types::rgb_from_yuv(q[0], q[1], q[3]));
                rgb.extend_from_slice(&kestrel_types::rgb_from_yuv(q[2], q[1], q[3]));
            }
            (rgb, image::ExtendedColorType::Rgb8)
        }
    };
    let file = std::fs::File::create(path).map_err(fs_err(path))?;
    let w = std::io::BufWriter::new(file);
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        w,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    );
    image::ImageEncoder::write_image(enc, &data, frame.width, frame.height, color)
        .map_err(|e| bad(&format!("PNG encoding failed: {e}")))
}

/// A frame folder as a [`FrameSource`]: one set per frame index, each camera's PNG decoded
/// (an unreadable or wrongly sized file gives that camera no frame, with the reason in
/// [`FrameSource::missing_reason`]); optionally the PNG bytes in `slot.raw` for
/// recordings.
pub struct FolderSource {
    folder: FrameFolder,
    sizes: Vec<(u32, u32)>,
    next: usize,
    errors: Vec<Option<IoError>>,
    keep_png: bool,
}

impl FolderSource {
    /// A source over an opened folder for `rig`'s cameras.
    pub fn new(folder: FrameFolder, rig: &Rig) -> Self {
        let sizes = rig
            .cameras
            .iter()
            .map(|c| (c.intrinsics.width, c.intrinsics.height))
            .collect::<Vec<_>>();
        let errors = (0..sizes.len()).map(|_| None).collect();
        FolderSource {
            folder,
            sizes,
            next: 0,
            errors,
            keep_png: false,
        }
    }

    /// Also hand out each file's bytes (`RawEncoding::Png`), for recordings.
    pub fn keep_png_bytes(mut self, keep: bool) -> Self {
        self.keep_png = keep;
        self
    }

    /// The folder.
    pub fn folder(&self) -> &FrameFolder {
        &self.folder
    }

    /// The load error of `camera` in the last set, typed.
    pub fn error(&self, camera: usize) -> Option<&IoError> {
        self.errors.get(camera).and_then(Option::as_ref)
    }
}

impl FrameSource for FolderSource {
    type Error = IoError;

    fn camera_count(&self) -> usize {
        self.sizes.len()
    }

    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, IoError> {
        let index = self.next;
        if index >= self.folder.frame_count {
            return Ok(false);
        }
        self.next += 1;
        set.index = index as u64;
        set.slots.resize_with(self.sizes.len(), FrameSlot::default);
        for (cam, slot) in set.slots.iter_mut().enumerate() {
            let (w, h) = self.sizes[cam];
            slot.t_available_ns = None;
            slot.dropped_before = 0;
            slot.raw = RawEncoding::None;
            match self.folder.load_with_bytes(cam, index, w, h, self.keep_png) {
                Ok((frame, bytes)) => {
                    slot.frame = Some(frame);
                    if let Some(b) = bytes {
                        slot.raw = RawEncoding::Png(b);
                    }
                    self.errors[cam] = None;
                }
                Err(e) => {
                    slot.frame = None;
                    self.errors[cam] = Some(e);
                }
            }
        }
        Ok(true)
    }

    fn missing_reason(&self, camera: usize) -> Option<&(dyn std::error::Error + 'static)> {
        self.error(camera)
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}
