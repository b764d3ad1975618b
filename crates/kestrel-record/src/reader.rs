//! [`McapReader`] (records in file order), [`McapSource`] (a [`FrameSource`]) and
//! [`read_recording`] (poses and detections of a recording).

use crate::records::{
    DetectionRecord, FrameMeta, FrameSetRecord, ImuRecord, PoseRecord, RawKind, format_from_name,
};
use crate::{DecodeError, RecordError, proto};
use image::ImageDecoder;
use kestrel_types::{Frame, FrameSet, FrameSource, PixelFormat, RawEncoding};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Longest record the reader accepts (a damaged length field must not allocate the world).
const RECORD_LENGTH_LIMIT: usize = 1 << 30;

#[derive(Debug, Clone)]
enum ChannelKind {
    RawImage(usize),
    CompressedImage(usize),
    FrameSet,
    Detections,
    Pose,
    Imu,
    Other(String),
}

/// One message of a recording, in file order.
#[derive(Debug)]
pub enum Entry<'a> {
    /// A camera's image (`foxglove.RawImage` or `foxglove.CompressedImage`).
    Image {
        /// Camera index.
        camera: usize,
        /// Whether it is a `CompressedImage` (else a `RawImage`).
        compressed: bool,
        /// Log time (the capture time), ns.
        log_time: u64,
        /// Width of a `RawImage` (0 for a compressed one).
        width: u32,
        /// Height of a `RawImage` (0 for a compressed one).
        height: u32,
        /// The pixels, or the compressed bytes.
        data: &'a [u8],
    },
    /// The end of a frame set: its per-slot metadata.
    FrameSet(FrameSetRecord),
    /// One camera's detections of a set.
    Detections(DetectionRecord),
    /// A set's pose record.
    Pose(PoseRecord),
    /// An IMU sample.
    Imu(ImuRecord),
    /// Any other message (`/pose`, `/tf`, telemetry), undecoded.
    Other {
        /// The channel's topic.
        topic: &'a str,
        /// Log time, ns.
        log_time: u64,
        /// The message bytes (JSON for everything the recorder writes).
        data: &'a [u8],
    },
}

/// Reads a kestrel MCAP recording from start to end, one message at a time, without
/// loading the file: memory stays at about one chunk.
///
/// A file that ends early or is damaged (a crashed recorder) reads up to its last complete
/// chunk; [`McapReader::damage`] then says what was found. Chunks are CRC-checked before
/// any of their messages is given out. Compressed chunks are not supported (the recorder
/// writes none).
pub struct McapReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    channels: HashMap<u16, ChannelKind>,
    camera_names: Vec<String>,
    metadata: BTreeMap<String, String>,
    damage: Option<String>,
    done: bool,
}

impl McapReader {
    /// Opens a recording and reads its `kestrel` metadata record (which the recorder puts
    /// ahead of any chunk).
    ///
    /// # Errors
    /// [`RecordError::Io`] when the file cannot be opened or read; [`RecordError::Format`]
    /// for a file that is not MCAP or has no `kestrel` metadata record first.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let file = File::open(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        let mut r = McapReader {
            path: path.to_path_buf(),
            file,
            reader: LinearReader::new_with_options(options),
            channels: HashMap::new(),
            camera_names: Vec::new(),
            metadata: BTreeMap::new(),
            damage: None,
            done: false,
        };
        r.read_metadata()?;
        Ok(r)
    }

    fn format_err(&self, message: String) -> RecordError {
        RecordError::Format {
            path: self.path.clone(),
            message,
        }
    }

    fn read_metadata(&mut self) -> Result<(), RecordError> {
        let expected =
            "expected a kestrel MCAP recording (header, then a \"kestrel\" metadata record)";
        loop {
            let event = match self.reader.next_event() {
                None => return Err(self.format_err(format!("empty file; {expected}"))),
                Some(Err(e)) => return Err(self.format_err(format!("{e}; {expected}"))),
                Some(Ok(event)) => event,
            };
            match event {
                LinearReadEvent::ReadRequest(n) => {
                    let buf = self.reader.insert(n);
                    let got = read_some(&mut self.file, buf).map_err(|source| RecordError::Io {
                        path: self.path.clone(),
                        source,
                    })?;
                    self.reader.notify_read(got);
                }
                LinearReadEvent::Record { opcode, data } => {
                    match mcap::parse_record(opcode, data) {
                        Ok(Record::Header(_)) => {}
                        Ok(Record::Metadata(m)) if m.name == crate::METADATA_NAME => {
                            self.metadata = m.metadata;
                            break;
                        }
                        Ok(other) => {
                            let op = other.opcode();
                            return Err(self.format_err(format!(
                            "record with opcode {op:#04x} before the \"kestrel\" metadata; {expected}"
                        )));
                        }
                        Err(e) => return Err(self.format_err(format!("{e}; {expected}"))),
                    }
                }
            }
        }
        let cameras = self.metadata.get("cameras").ok_or_else(|| {
            self.format_err(
                "\"kestrel\" metadata has no \"cameras\" key; expected a JSON list of camera names"
                    .into(),
            )
        })?;
        self.camera_names = serde_json::from_str(cameras).map_err(|e| {
            self.format_err(format!(
                "\"kestrel\" metadata \"cameras\": expected a JSON list of camera names: {e}"
            ))
        })?;
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Camera names in rig order, as recorded.
    pub fn camera_names(&self) -> &[String] {
        &self.camera_names
    }

    /// The recorded `rig.toml` text, if the recorder was given it.
    pub fn rig_toml(&self) -> Option<&str> {
        self.metadata.get("rig.toml").map(String::as_str)
    }

    /// The recorded `body.toml` text, if the recorder was given it.
    pub fn body_toml(&self) -> Option<&str> {
        self.metadata.get("body.toml").map(String::as_str)
    }

    /// All keys of the `kestrel` metadata record.
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// Set once the reader stopped early: the file ends inside a record or chunk, or a
    /// record is damaged. Everything before (all complete chunks) was read.
    pub fn damage(&self) -> Option<&str> {
        self.damage.as_deref()
    }

    /// Reads up to the next message and hands it to `f`; `Ok(None)` at the end of the
    /// file (or of its readable part, see [`damage`](Self::damage)).
    ///
    /// # Errors
    /// [`RecordError::Io`] when reading fails; [`RecordError::Format`] for a message on an
    /// unknown channel or a kestrel record that does not decode; whatever `f` returns.
    pub fn next_entry<R>(
        &mut self,
        mut f: impl FnMut(Entry<'_>) -> Result<R, RecordError>,
    ) -> Result<Option<R>, RecordError> {
        if self.done {
            return Ok(None);
        }
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.done = true;
                    return Ok(None);
                }
                Some(Err(mcap::McapError::UnsupportedCompression(name))) => {
                    self.done = true;
                    return Err(self.format_err(format!(
                        "chunks compressed with {name:?}; expected uncompressed chunks (as the \
                         recorder writes them): decompress the file first"
                    )));
                }
                Some(Err(e)) => {
                    self.damage = Some(format!(
                        "the file ends early or is damaged after its last complete chunk ({e}); \
                         was the recorder stopped without closing it?"
                    ));
                    self.done = true;
                    return Ok(None);
                }
                Some(Ok(event)) => event,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(n) => {
                    let buf = self.reader.insert(n);
                    let got = read_some(&mut self.file, buf).map_err(|source| RecordError::Io {
                        path: self.path.clone(),
                        source,
                    })?;
                    self.reader.notify_read(got);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => {
                    self.damage = Some(format!("a damaged record (opcode {opcode:#04x}): {e}"));
                    self.done = true;
                    return Ok(None);
                }
            };
            let (header, data) = match record {
                Record::Channel(ch) => {
                    let kind = classify(&ch.topic, &self.camera_names);
                    self.channels.insert(ch.id, kind);
                    continue;
                }
                Record::Message { header, data } => (header, data),
                _ => continue,
            };
            let path = &self.path;
            let bad = |message: String| RecordError::Format {
                path: path.clone(),
                message,
            };
            let Some(kind) = self.channels.get(&header.channel_id) else {
                return Err(bad(format!(
                    "message on channel {} before its channel record",
                    header.channel_id
                )));
            };
            let json = |what: &str| {
                let what = what.to_string();
                move |e: serde_json::Error| RecordError::Format {
                    path: path.clone(),
                    message: format!(
                        "{what} message at log time {} ns: expected a {what} JSON record: {e}",
                        header.log_time
                    ),
                }
            };
            let entry = match kind {
                ChannelKind::RawImage(camera) | ChannelKind::CompressedImage(camera) => {
                    let compressed = matches!(kind, ChannelKind::CompressedImage(_));
                    let fields = proto::decode_image(&data, !compressed).ok_or_else(|| {
                        bad(format!(
                            "camera {camera} image at log time {} ns: not a valid foxglove image message",
                            header.log_time
                        ))
                    })?;
                    Entry::Image {
                        camera: *camera,
                        compressed,
                        log_time: header.log_time,
                        width: fields.width,
                        height: fields.height,
                        data: fields.data,
                    }
                }
                ChannelKind::FrameSet => Entry::FrameSet(
                    serde_json::from_slice(&data).map_err(json("kestrel.FrameSet"))?,
                ),
                ChannelKind::Detections => Entry::Detections(
                    serde_json::from_slice(&data).map_err(json("kestrel.Detections"))?,
                ),
                ChannelKind::Pose => {
                    Entry::Pose(serde_json::from_slice(&data).map_err(json("kestrel.Pose"))?)
                }
                ChannelKind::Imu => {
                    Entry::Imu(serde_json::from_slice(&data).map_err(json("kestrel.Imu"))?)
                }
                ChannelKind::Other(topic) => Entry::Other {
                    topic,
                    log_time: header.log_time,
                    data: &data,
                },
            };
            return f(entry).map(Some);
        }
    }
}

fn read_some(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match file.read(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

fn classify(topic: &str, names: &[String]) -> ChannelKind {
    match topic {
        crate::TOPIC_FRAME_SET => return ChannelKind::FrameSet,
        crate::TOPIC_DETECTIONS => return ChannelKind::Detections,
        crate::TOPIC_POSE => return ChannelKind::Pose,
        crate::TOPIC_IMU => return ChannelKind::Imu,
        _ => {}
    }
    for (i, name) in names.iter().enumerate() {
        if topic == crate::raw_image_topic(name) {
            return ChannelKind::RawImage(i);
        }
        if topic == crate::compressed_image_topic(name) {
            return ChannelKind::CompressedImage(i);
        }
    }
    ChannelKind::Other(topic.to_string())
}

// ---------------------------------------------------------------------------------------
// Decoding
// ---------------------------------------------------------------------------------------

/// A pluggable decoder for compressed frames: given how the bytes are stored and the
/// bytes, fills `frame.data` for the frame's recorded `width`, `height` and `format`.
/// Plug in the live capture's own decoder so that a replay sees the same pixels.
pub type FrameDecoder =
    Box<dyn FnMut(RawKind, &[u8], &mut Frame) -> Result<(), DecodeError> + Send>;

/// A hook that repairs camera JPEG bytes before decoding, e.g. inserting the standard
/// Huffman tables UVC MJPEG leaves out.
pub type JpegFixup = fn(&[u8]) -> Cow<'_, [u8]>;

/// The default decoder: the `image` crate's PNG or JPEG decoder, giving `Rgb8` or `Gray8`
/// like `kestrel-io`'s loaders (a grey image stays grey, anything else becomes RGB). The
/// pixels are decoded straight into `frame.data` when the image is already 8-bit RGB or
/// grey. `fixup` is applied to JPEG bytes first.
///
/// # Errors
/// When the bytes do not decode, decode to another size than the frame's, or the frame
/// is YUYV (compressed frames decode to RGB or grey).
pub fn decode_compressed(
    kind: RawKind,
    bytes: &[u8],
    frame: &mut Frame,
    fixup: Option<JpegFixup>,
) -> Result<(), DecodeError> {
    match kind {
        RawKind::Pixels => Err("uncompressed frames need no decoding".into()),
        RawKind::Png => {
            let dec = image::codecs::png::PngDecoder::new(std::io::Cursor::new(bytes))?;
            decode_into(dec, frame)
        }
        RawKind::Mjpeg => {
            let bytes = match fixup {
                Some(fix) => fix(bytes),
                None => Cow::Borrowed(bytes),
            };
            let dec = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(&*bytes))?;
            decode_into(dec, frame)
        }
    }
}

fn decode_into(dec: impl ImageDecoder, frame: &mut Frame) -> Result<(), DecodeError> {
    if frame.format == PixelFormat::Yuyv {
        return Err(
            "the frame was recorded as YUYV decoded from a compressed image; the \
                    default decoder gives RGB or grey: plug in the capture's decoder with \
                    McapSource::with_decoder"
                .into(),
        );
    }
    let (w, h) = dec.dimensions();
    if (w, h) != (frame.width, frame.height) {
        return Err(format!(
            "the image is {w}x{h}; the recorded frame is {}x{}",
            frame.width, frame.height
        )
        .into());
    }
    let colour = dec.color_type();
    let direct = matches!(
        (frame.format, colour),
        (PixelFormat::Rgb8, image::ColorType::Rgb8) | (PixelFormat::Gray8, image::ColorType::L8)
    );
    if direct {
        frame.data.resize(dec.total_bytes() as usize, 0);
        dec.read_image(&mut frame.data)?;
        return Ok(());
    }
    let img = image::DynamicImage::from_decoder(dec)?;
    frame.data = match frame.format {
        PixelFormat::Rgb8 => img.to_rgb8().into_raw(),
        PixelFormat::Gray8 => img.to_luma8().into_raw(),
        PixelFormat::Yuyv => unreachable!("refused above"),
    };
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The frame source
// ---------------------------------------------------------------------------------------

#[derive(Debug, Default)]
struct Staged {
    present: bool,
    compressed: bool,
    width: u32,
    height: u32,
    bytes: Vec<u8>,
}

/// A recording as a [`FrameSource`]: the recorded frame sets in recorded order, each frame
/// decoded to the pixels the live pipeline saw (raw frames are copied, compressed ones
/// decoded, and checked against the recorded CRC when there is one), with the recorded
/// set index, `seq`, `t_ns`, `t_available_ns` and `dropped_before`. A set cut off by a
/// truncated file is not given out.
pub struct McapSource {
    reader: McapReader,
    staged: Vec<Staged>,
    decoder: Option<FrameDecoder>,
    /// One decoder per camera ([`McapSource::with_decoders`]): a set's frames then decode
    /// side by side.
    decoders: Vec<FrameDecoder>,
    fixup: Option<JpegFixup>,
    sets: u64,
}

/// A frame decoded ahead of [`McapSource::fill`]'s checks, and how its decoding went.
type Predecoded = Option<(Frame, Result<(), DecodeError>)>;

impl McapSource {
    /// Opens a recording (see [`McapReader::open`]).
    ///
    /// # Errors
    /// As [`McapReader::open`].
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let reader = McapReader::open(path)?;
        let staged = (0..reader.camera_names().len())
            .map(|_| Staged::default())
            .collect();
        Ok(McapSource {
            reader,
            staged,
            decoder: None,
            decoders: Vec::new(),
            fixup: None,
            sets: 0,
        })
    }

    /// Decodes compressed frames with `decoder` instead of [`decode_compressed`].
    pub fn with_decoder(mut self, decoder: FrameDecoder) -> Self {
        self.decoder = Some(decoder);
        self
    }

    /// Decodes compressed frames with one decoder per camera, each made by `make`, so the
    /// frames of a set decode side by side, one thread per camera (as the live source
    /// does). The default decoder ([`decode_compressed`]) already decodes side by side.
    pub fn with_decoders(mut self, mut make: impl FnMut() -> FrameDecoder) -> Self {
        self.decoders = (0..self.staged.len()).map(|_| make()).collect();
        self.decoder = None;
        self
    }

    /// Applies `fixup` to JPEG bytes before the default decoder (e.g.
    /// `kestrel_capture::insert_default_huffman_tables`).
    pub fn with_jpeg_fixup(mut self, fixup: JpegFixup) -> Self {
        self.fixup = Some(fixup);
        self
    }

    /// The reader (camera names, rig and body text, damage).
    pub fn reader(&self) -> &McapReader {
        &self.reader
    }

    /// Frame sets given out so far.
    pub fn sets_read(&self) -> u64 {
        self.sets
    }

    /// Decodes the set's compressed frames into the slots' frame buffers, each camera on
    /// its own thread, when there are two or more and each camera has a decoder of its own
    /// (or the stateless default); `None` for the frames [`McapSource::fill`] handles
    /// itself (raw pixels, a single compressed frame, one shared decoder, or anything it
    /// will refuse).
    fn predecode(&mut self, record: &FrameSetRecord, set: &mut FrameSet) -> Vec<Predecoded> {
        let n = self.staged.len();
        let mut out: Vec<Predecoded> = (0..n).map(|_| None).collect();
        let per_camera = self.decoders.len() == n;
        if !(per_camera || self.decoder.is_none()) || record.slots.len() != n {
            return out;
        }
        set.slots.resize_with(n, Default::default);
        let mut jobs = Vec::new();
        for (camera, ((rec, slot), staged)) in record
            .slots
            .iter()
            .zip(set.slots.iter_mut())
            .zip(&self.staged)
            .enumerate()
        {
            let Some(meta) = &rec.frame else { continue };
            if meta.raw == RawKind::Pixels || !staged.present || !staged.compressed {
                continue;
            }
            let Some(format) = format_from_name(&meta.format) else {
                continue;
            };
            let frame = frame_for(slot, camera, meta, format);
            jobs.push((camera, meta.raw, frame));
        }
        if jobs.len() < 2 {
            // Nothing to overlap: hand the buffers back for `fill`.
            for (camera, _, frame) in jobs {
                set.slots[camera].frame = Some(frame);
            }
            return out;
        }
        let fixup = self.fixup;
        let staged = &self.staged;
        let mut decoders: Vec<Option<&mut FrameDecoder>> = if per_camera {
            self.decoders.iter_mut().map(Some).collect()
        } else {
            (0..n).map(|_| None).collect()
        };
        let decode =
            |kind: RawKind, bytes: &[u8], frame: &mut Frame, dec: Option<&mut FrameDecoder>| {
                match dec {
                    Some(d) => d(kind, bytes, frame),
                    None => decode_compressed(kind, bytes, frame, fixup),
                }
            };
        let done: Vec<(usize, Frame, Result<(), DecodeError>)> = std::thread::scope(|scope| {
            let mut jobs = jobs;
            let last = jobs.pop();
            let handles: Vec<_> = jobs
                .into_iter()
                .map(|(camera, kind, mut frame)| {
                    let dec = decoders[camera].take();
                    let bytes = &staged[camera].bytes;
                    scope.spawn(move || {
                        let r = decode(kind, bytes, &mut frame, dec);
                        (camera, frame, r)
                    })
                })
                .collect();
            let mut done = Vec::new();
            if let Some((camera, kind, mut frame)) = last {
                let r = decode(
                    kind,
                    &staged[camera].bytes,
                    &mut frame,
                    decoders[camera].take(),
                );
                done.push((camera, frame, r));
            }
            for h in handles {
                // A decoder that panicked lost its frame buffer: `fill` makes a new one
                // and decodes that frame again on this thread, where the panic shows.
                if let Ok(d) = h.join() {
                    done.push(d);
                }
            }
            done
        });
        for (camera, frame, r) in done {
            out[camera] = Some((frame, r));
        }
        out
    }

    fn fill(&mut self, record: &FrameSetRecord, set: &mut FrameSet) -> Result<(), RecordError> {
        let mut predecoded = self.predecode(record, set);
        let n = self.staged.len();
        let path = self.reader.path.clone();
        let bad = |message: String| RecordError::Format {
            path: path.clone(),
            message,
        };
        if record.slots.len() != n {
            return Err(bad(format!(
                "frame set {}: expected {n} slots (one per recorded camera), got {}",
                record.index,
                record.slots.len()
            )));
        }
        set.index = record.index;
        set.slots.resize_with(n, Default::default);
        for (camera, (rec, slot)) in record.slots.iter().zip(set.slots.iter_mut()).enumerate() {
            slot.t_available_ns = rec.t_available_ns;
            slot.dropped_before = rec.dropped_before;
            let Some(meta) = &rec.frame else {
                slot.frame = None;
                slot.raw = RawEncoding::None;
                continue;
            };
            let staged = &mut self.staged[camera];
            let compressed = meta.raw != RawKind::Pixels;
            if !staged.present || staged.compressed != compressed {
                return Err(bad(format!(
                    "frame set {}, camera {camera}: the set names a {:?} frame but no such image message came before it",
                    record.index, meta.raw
                )));
            }
            let format = format_from_name(&meta.format).ok_or_else(|| {
                bad(format!(
                    "frame set {}, camera {camera}: format {:?}; expected rgb8, mono8 or yuyv",
                    record.index, meta.format
                ))
            })?;
            let (mut frame, early) = match predecoded[camera].take() {
                Some((frame, r)) => (frame, Some(r)),
                None => (frame_for(slot, camera, meta, format), None),
            };
            let old_raw = std::mem::take(&mut slot.raw);
            if compressed {
                let decoded = match (early, &mut self.decoder, self.decoders.get_mut(camera)) {
                    (Some(r), _, _) => r,
                    (None, _, Some(d)) => d(meta.raw, &staged.bytes, &mut frame),
                    (None, Some(d), None) => d(meta.raw, &staged.bytes, &mut frame),
                    (None, None, None) => {
                        decode_compressed(meta.raw, &staged.bytes, &mut frame, self.fixup)
                    }
                };
                let decode_err = |message: String| RecordError::Decode {
                    path: path.clone(),
                    set: record.index,
                    camera,
                    message,
                };
                decoded.map_err(|e| decode_err(format!("{:?} frame: {e}", meta.raw)))?;
                let expected = format.row_bytes(meta.width) * meta.height as usize;
                let same =
                    (frame.width, frame.height, frame.format) == (meta.width, meta.height, format);
                if !same || frame.data.len() != expected {
                    return Err(decode_err(format!(
                        "the decoder gave a {}x{} {:?} frame of {} bytes; the recorded frame is {}x{} {} ({expected} bytes)",
                        frame.width,
                        frame.height,
                        frame.format,
                        frame.data.len(),
                        meta.width,
                        meta.height,
                        meta.format
                    )));
                }
                if let Some(crc) = meta.pixels_crc32 {
                    let got = crc32fast::hash(&frame.data);
                    if got != crc {
                        return Err(decode_err(format!(
                            "decoded pixels have CRC-32 {got:#010x}, the recorded frame {crc:#010x}: \
                             this decoder does not give the pixels the live pipeline saw"
                        )));
                    }
                }
                // Hand the compressed bytes to the slot; reuse the slot's old buffer.
                let mut spare = match old_raw {
                    RawEncoding::Mjpeg(v) | RawEncoding::Png(v) => v,
                    RawEncoding::None => Vec::new(),
                };
                std::mem::swap(&mut spare, &mut staged.bytes);
                slot.raw = match meta.raw {
                    RawKind::Png => RawEncoding::Png(spare),
                    _ => RawEncoding::Mjpeg(spare),
                };
            } else {
                let expected = format.row_bytes(meta.width) * meta.height as usize;
                if (staged.width, staged.height) != (meta.width, meta.height)
                    || staged.bytes.len() != expected
                {
                    return Err(bad(format!(
                        "frame set {}, camera {camera}: the image is {}x{} with {} bytes; the set says {}x{} {} ({expected} bytes)",
                        record.index,
                        staged.width,
                        staged.height,
                        staged.bytes.len(),
                        meta.width,
                        meta.height,
                        meta.format
                    )));
                }
                std::mem::swap(&mut frame.data, &mut staged.bytes);
                slot.raw = RawEncoding::None;
            }
            slot.frame = Some(frame);
        }
        for s in &mut self.staged {
            s.present = false;
        }
        Ok(())
    }
}

/// The slot's frame buffer (or a new one) with the recorded frame's metadata set.
fn frame_for(
    slot: &mut kestrel_types::FrameSlot,
    camera: usize,
    meta: &FrameMeta,
    format: PixelFormat,
) -> Frame {
    let mut frame = slot.frame.take().unwrap_or_else(|| Frame {
        camera,
        seq: 0,
        t_ns: 0,
        width: 0,
        height: 0,
        format,
        data: Vec::new(),
    });
    set_meta(&mut frame, camera, meta, format);
    frame
}

fn set_meta(frame: &mut Frame, camera: usize, meta: &FrameMeta, format: PixelFormat) {
    frame.camera = camera;
    frame.seq = meta.seq;
    frame.t_ns = meta.t_ns;
    frame.width = meta.width;
    frame.height = meta.height;
    frame.format = format;
}

impl FrameSource for McapSource {
    type Error = RecordError;

    fn camera_count(&self) -> usize {
        self.staged.len()
    }

    fn next_set(&mut self, set: &mut FrameSet) -> Result<bool, RecordError> {
        loop {
            let staged = &mut self.staged;
            let got = self.reader.next_entry(|entry| {
                Ok(match entry {
                    Entry::Image {
                        camera,
                        compressed,
                        width,
                        height,
                        data,
                        ..
                    } => {
                        let s = &mut staged[camera];
                        s.present = true;
                        s.compressed = compressed;
                        s.width = width;
                        s.height = height;
                        s.bytes.clear();
                        s.bytes.extend_from_slice(data);
                        None
                    }
                    Entry::FrameSet(record) => Some(record),
                    _ => None,
                })
            })?;
            match got {
                None => return Ok(false),
                Some(None) => continue,
                Some(Some(record)) => {
                    self.fill(&record, set)?;
                    self.sets += 1;
                    return Ok(true);
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Whole-recording summary
// ---------------------------------------------------------------------------------------

/// The non-image content of a recording, to compare a replay with the original run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordedRun {
    /// Camera names, rig order.
    pub camera_names: Vec<String>,
    /// The recorded `rig.toml` text.
    pub rig_toml: Option<String>,
    /// The recorded `body.toml` text.
    pub body_toml: Option<String>,
    /// Per-set metadata of the complete sets.
    pub frame_sets: Vec<FrameSetRecord>,
    /// Pose records, in recorded order.
    pub poses: Vec<PoseRecord>,
    /// Detection records, in recorded order.
    pub detections: Vec<DetectionRecord>,
    /// IMU samples, in recorded order.
    pub imu: Vec<ImuRecord>,
    /// Messages per topic (all channels).
    pub message_counts: BTreeMap<String, u64>,
    /// See [`McapReader::damage`].
    pub damage: Option<String>,
}

/// Reads a whole recording except the pixels (images are counted, not decoded).
///
/// # Errors
/// As [`McapReader::open`] and [`McapReader::next_entry`].
pub fn read_recording(path: &Path) -> Result<RecordedRun, RecordError> {
    let mut reader = McapReader::open(path)?;
    let names = reader.camera_names().to_vec();
    let mut run = RecordedRun {
        camera_names: names.clone(),
        rig_toml: reader.rig_toml().map(str::to_string),
        body_toml: reader.body_toml().map(str::to_string),
        ..RecordedRun::default()
    };
    let counts = &mut run.message_counts;
    let (sets, poses, dets, imu) = (
        &mut run.frame_sets,
        &mut run.poses,
        &mut run.detections,
        &mut run.imu,
    );
    while reader
        .next_entry(|entry| {
            let topic = match entry {
                Entry::Image {
                    camera, compressed, ..
                } => {
                    if compressed {
                        crate::compressed_image_topic(&names[camera])
                    } else {
                        crate::raw_image_topic(&names[camera])
                    }
                }
                Entry::FrameSet(r) => {
                    sets.push(r);
                    crate::TOPIC_FRAME_SET.to_string()
                }
                Entry::Detections(r) => {
                    dets.push(r);
                    crate::TOPIC_DETECTIONS.to_string()
                }
                Entry::Pose(r) => {
                    poses.push(r);
                    crate::TOPIC_POSE.to_string()
                }
                Entry::Imu(r) => {
                    imu.push(r);
                    crate::TOPIC_IMU.to_string()
                }
                Entry::Other { topic, .. } => topic.to_string(),
            };
            *counts.entry(topic).or_insert(0) += 1;
            Ok(())
        })?
        .is_some()
    {}
    run.damage = reader.damage().map(str::to_string);
    Ok(run)
}
