//! [`McapRecorder`]: the streaming writer.

use crate::records::{
    DetectionRecord, FoxCircle, FoxFrameTransform, FoxImageAnnotations, FoxPose, FoxPoseInFrame,
    FoxQuaternion, FoxTime, FoxVector3, FrameMeta, FrameSetRecord, ImuRecord, PoseRecord, RawKind,
    SlotRecord, format_name,
};
use crate::{RecordError, proto};
use kestrel_types::{FrameSet, ImuSample, RawEncoding, TimeNs};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What a recording is made for. Build with [`RecorderConfig::new`] and set the fields.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderConfig {
    /// Camera names, in rig order (topic names and image `frame_id`s).
    pub camera_names: Vec<String>,
    /// The rig as `rig.toml` text, stored in the `kestrel` metadata record.
    pub rig_toml: Option<String>,
    /// The body as `body.toml` text, stored in the `kestrel` metadata record.
    pub body_toml: Option<String>,
    /// Child frame id of the pose transforms (`/tf`). Default `"body"`.
    pub body_frame_id: String,
    /// A chunk is closed (and the file flushed) before a frame set once it holds at least
    /// this many bytes; 0 closes one after every set. Default 1 MiB. A crash loses at most
    /// the open chunk, so this bounds the loss (plus one frame set).
    pub chunk_bytes: u64,
    /// Store a CRC-32 of the decoded pixels of compressed (MJPEG / PNG) frames so that a
    /// replay can prove it decoded the same pixels. Costs one CRC pass over the decoded
    /// frame (see the bench). Default on.
    pub checksum_decoded: bool,
}

impl RecorderConfig {
    /// Defaults for a rig with these camera names.
    pub fn new(camera_names: Vec<String>) -> Self {
        RecorderConfig {
            camera_names,
            rig_toml: None,
            body_toml: None,
            body_frame_id: "body".to_string(),
            chunk_bytes: 1 << 20,
            checksum_decoded: true,
        }
    }
}

/// What [`McapRecorder::finish`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordingSummary {
    /// Frame sets written.
    pub sets: u64,
    /// Messages written, all channels.
    pub messages: u64,
    /// Chunks written.
    pub chunks: u64,
    /// File size, bytes.
    pub bytes: u64,
}

/// Streams a run into an MCAP file (layout in the crate docs and `README.md`).
///
/// Build once with [`McapRecorder::create`]; per frame set call
/// [`write_frame_set`](Self::write_frame_set), then the set's
/// [`write_detections`](Self::write_detections) and [`write_pose`](Self::write_pose);
/// IMU samples and telemetry whenever they come; [`finish`](Self::finish) at the end.
/// Dropping the recorder without `finish` still closes the file validly (errors are then
/// lost). Message buffers are reused: no allocation per frame beyond a few small strings.
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    names: Vec<String>,
    body_frame_id: String,
    chunk_bytes: u64,
    checksum_decoded: bool,
    raw_schema: u16,
    compressed_schema: u16,
    raw_channels: Vec<Option<u16>>,
    compressed_channels: Vec<Option<u16>>,
    annotation_channels: Vec<Option<u16>>,
    annotation_schema: Option<u16>,
    circles: Vec<FoxCircle>,
    ch_frame_set: u16,
    ch_detections: u16,
    ch_pose: u16,
    ch_fox_pose: u16,
    ch_tf: u16,
    ch_imu: Option<u16>,
    json_channels: HashMap<String, u16>,
    /// Next sequence number per channel id.
    sequences: Vec<u32>,
    buf: Vec<u8>,
    set_record: FrameSetRecord,
    bytes_in_chunk: u64,
    last_t_ns: TimeNs,
    sets: u64,
    messages: u64,
}

impl McapRecorder {
    /// Creates (truncates) `path` and writes the header and the `kestrel` metadata record
    /// (camera names, rig and body text) ahead of any chunk, so a truncated file keeps them.
    ///
    /// # Errors
    /// [`RecordError::Io`] when the file cannot be created; [`RecordError::Mcap`] when the
    /// first records cannot be written.
    pub fn create(path: &Path, config: RecorderConfig) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| RecordError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let options = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            // Every message byte is already covered by its chunk's CRC; a data-section CRC
            // would be a second pass over the same bytes (the spec allows 0: not computed).
            .calculate_data_section_crc(false)
            .library(concat!("kestrel-record/", env!("CARGO_PKG_VERSION")))
            .profile("");
        let mut writer = options
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_err)?;

        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), crate::FORMAT_VERSION.to_string());
        meta.insert(
            "cameras".to_string(),
            serde_json::to_string(&config.camera_names).map_err(|e| RecordError::Format {
                path: path.to_path_buf(),
                message: format!("camera names: {e}"),
            })?,
        );
        meta.insert("body_frame_id".to_string(), config.body_frame_id.clone());
        if let Some(rig) = &config.rig_toml {
            meta.insert("rig.toml".to_string(), rig.clone());
        }
        if let Some(body) = &config.body_toml {
            meta.insert("body.toml".to_string(), body.clone());
        }
        writer
            .write_metadata(&Metadata {
                name: crate::METADATA_NAME.to_string(),
                metadata: meta,
            })
            .map_err(mcap_err)?;

        let no_meta = BTreeMap::new();
        let json_channel = |w: &mut mcap::Writer<_>, name: &str, schema: &str, topic: &str| {
            let s = w.add_schema(name, "jsonschema", schema.as_bytes())?;
            w.add_channel(s, topic, "json", &no_meta)
        };
        let ch_frame_set = json_channel(
            &mut writer,
            "kestrel.FrameSet",
            proto::FRAME_SET_SCHEMA,
            crate::TOPIC_FRAME_SET,
        )
        .map_err(mcap_err)?;
        let ch_detections = json_channel(
            &mut writer,
            "kestrel.Detections",
            proto::DETECTIONS_SCHEMA,
            crate::TOPIC_DETECTIONS,
        )
        .map_err(mcap_err)?;
        let ch_pose = json_channel(
            &mut writer,
            "kestrel.Pose",
            proto::POSE_SCHEMA,
            crate::TOPIC_POSE,
        )
        .map_err(mcap_err)?;
        let ch_fox_pose = json_channel(
            &mut writer,
            "foxglove.PoseInFrame",
            proto::POSE_IN_FRAME_SCHEMA,
            crate::TOPIC_FOXGLOVE_POSE,
        )
        .map_err(mcap_err)?;
        let ch_tf = json_channel(
            &mut writer,
            "foxglove.FrameTransform",
            proto::FRAME_TRANSFORM_SCHEMA,
            crate::TOPIC_TF,
        )
        .map_err(mcap_err)?;
        let raw_schema = writer
            .add_schema(
                "foxglove.RawImage",
                "protobuf",
                &proto::raw_image_descriptor(),
            )
            .map_err(mcap_err)?;
        let compressed_schema = writer
            .add_schema(
                "foxglove.CompressedImage",
                "protobuf",
                &proto::compressed_image_descriptor(),
            )
            .map_err(mcap_err)?;
        let n = config.camera_names.len();
        Ok(McapRecorder {
            path: path.to_path_buf(),
            writer,
            names: config.camera_names,
            body_frame_id: config.body_frame_id,
            chunk_bytes: config.chunk_bytes,
            checksum_decoded: config.checksum_decoded,
            raw_schema,
            compressed_schema,
            raw_channels: vec![None; n],
            compressed_channels: vec![None; n],
            annotation_channels: vec![None; n],
            annotation_schema: None,
            circles: Vec::new(),
            ch_frame_set,
            ch_detections,
            ch_pose,
            ch_fox_pose,
            ch_tf,
            ch_imu: None,
            json_channels: HashMap::new(),
            sequences: Vec::new(),
            buf: Vec::new(),
            set_record: FrameSetRecord {
                index: 0,
                slots: Vec::with_capacity(n),
            },
            bytes_in_chunk: 0,
            last_t_ns: 0,
            sets: 0,
            messages: 0,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn mcap_err(&self) -> impl Fn(mcap::McapError) -> RecordError + '_ {
        |source| RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes `self.buf` as the next message on `channel`.
    fn emit(&mut self, channel: u16, t_ns: TimeNs) -> Result<(), RecordError> {
        let i = usize::from(channel);
        if self.sequences.len() <= i {
            self.sequences.resize(i + 1, 0);
        }
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequences[i],
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequences[i] = self.sequences[i].wrapping_add(1);
        let result = self.writer.write_to_known_channel(&header, &self.buf);
        result.map_err(self.mcap_err())?;
        self.bytes_in_chunk += self.buf.len() as u64 + 31;
        self.messages += 1;
        Ok(())
    }

    fn json_to_buf<T: Serialize + ?Sized>(
        &mut self,
        what: &str,
        value: &T,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| RecordError::Format {
            path: self.path.clone(),
            message: format!("{what}: cannot encode as JSON: {e}"),
        })
    }

    fn image_channel(&mut self, camera: usize, compressed: bool) -> Result<u16, RecordError> {
        let slot = if compressed {
            self.compressed_channels[camera]
        } else {
            self.raw_channels[camera]
        };
        if let Some(id) = slot {
            return Ok(id);
        }
        let name = &self.names[camera];
        let (topic, schema) = if compressed {
            (crate::compressed_image_topic(name), self.compressed_schema)
        } else {
            (crate::raw_image_topic(name), self.raw_schema)
        };
        let mut meta = BTreeMap::new();
        meta.insert("camera".to_string(), camera.to_string());
        let id = self
            .writer
            .add_channel(schema, &topic, "protobuf", &meta)
            .map_err(self.mcap_err())?;
        if compressed {
            self.compressed_channels[camera] = Some(id);
        } else {
            self.raw_channels[camera] = Some(id);
        }
        Ok(id)
    }

    fn bad_frame(&self, message: String) -> RecordError {
        RecordError::BadFrame {
            path: self.path.clone(),
            message,
        }
    }

    /// Records one frame set: each camera's frame as captured (the `raw` bytes when the
    /// slot has them, else the pixels), then the set's `kestrel.FrameSet` metadata. Closes
    /// and flushes the current chunk first when it has reached
    /// [`RecorderConfig::chunk_bytes`].
    ///
    /// # Errors
    /// [`RecordError::BadFrame`] for a set with another number of slots than cameras, or a
    /// frame whose buffer does not match its size and format (nothing of the set is then
    /// written); [`RecordError::Mcap`] when writing fails.
    pub fn write_frame_set(&mut self, set: &FrameSet) -> Result<(), RecordError> {
        if set.slots.len() != self.names.len() {
            return Err(self.bad_frame(format!(
                "frame set {}: expected {} slots (one per camera), got {}",
                set.index,
                self.names.len(),
                set.slots.len()
            )));
        }
        for (camera, slot) in set.slots.iter().enumerate() {
            if let Some(frame) = &slot.frame {
                let expected = frame.format.row_bytes(frame.width) * frame.height as usize;
                if frame.data.len() != expected {
                    return Err(self.bad_frame(format!(
                        "frame set {}, camera {camera}: a {}x{} {:?} frame needs {expected} bytes, got {}",
                        set.index,
                        frame.width,
                        frame.height,
                        frame.format,
                        frame.data.len()
                    )));
                }
            }
        }
        if self.bytes_in_chunk > 0 && self.bytes_in_chunk >= self.chunk_bytes {
            self.flush()?;
        }
        let mut record = std::mem::take(&mut self.set_record);
        record.index = set.index;
        record.slots.clear();
        let result = self.write_slots(set, &mut record);
        self.set_record = record;
        result?;
        let t_ns = set.t_capture_ns().unwrap_or(self.last_t_ns);
        self.last_t_ns = t_ns;
        let record = std::mem::take(&mut self.set_record);
        let encoded = self.json_to_buf("frame set", &record);
        self.set_record = record;
        encoded?;
        self.emit(self.ch_frame_set, t_ns)?;
        self.sets += 1;
        Ok(())
    }

    fn write_slots(
        &mut self,
        set: &FrameSet,
        record: &mut FrameSetRecord,
    ) -> Result<(), RecordError> {
        for (camera, slot) in set.slots.iter().enumerate() {
            let meta = match &slot.frame {
                None => None,
                Some(frame) => {
                    let frame_id = &self.names[camera];
                    let (raw, compressed) = match &slot.raw {
                        RawEncoding::None => {
                            proto::encode_raw_image(
                                &mut self.buf,
                                frame.t_ns,
                                frame_id,
                                frame.view(),
                            );
                            (RawKind::Pixels, false)
                        }
                        RawEncoding::Mjpeg(bytes) => {
                            proto::encode_compressed_image(
                                &mut self.buf,
                                frame.t_ns,
                                frame_id,
                                "jpeg",
                                bytes,
                            );
                            (RawKind::Mjpeg, true)
                        }
                        RawEncoding::Png(bytes) => {
                            proto::encode_compressed_image(
                                &mut self.buf,
                                frame.t_ns,
                                frame_id,
                                "png",
                                bytes,
                            );
                            (RawKind::Png, true)
                        }
                    };
                    let channel = self.image_channel(camera, compressed)?;
                    self.emit(channel, frame.t_ns)?;
                    Some(FrameMeta {
                        seq: frame.seq,
                        t_ns: frame.t_ns,
                        width: frame.width,
                        height: frame.height,
                        format: format_name(frame.format).to_string(),
                        raw,
                        pixels_crc32: (compressed && self.checksum_decoded)
                            .then(|| crc32fast::hash(&frame.data)),
                    })
                }
            };
            record.slots.push(SlotRecord {
                camera,
                frame: meta,
                t_available_ns: slot.t_available_ns,
                dropped_before: slot.dropped_before,
            });
        }
        Ok(())
    }

    /// Records what one camera's frame of a set gave (`kestrel.Detections` on
    /// `/kestrel/detections`), and its blobs as circles over the camera's image
    /// (`foxglove.ImageAnnotations` on `/camera/<name>/annotations`), at the frame's
    /// capture time.
    ///
    /// # Errors
    /// [`RecordError::BadFrame`] for a camera index outside the rig; [`RecordError::Mcap`]
    /// when writing fails.
    pub fn write_detections(&mut self, record: &DetectionRecord) -> Result<(), RecordError> {
        if record.camera >= self.names.len() {
            return Err(self.bad_frame(format!(
                "detections of set {}: camera {} is not one of the {} cameras",
                record.set_index,
                record.camera,
                self.names.len()
            )));
        }
        self.json_to_buf("detections", record)?;
        self.emit(self.ch_detections, record.t_ns)?;
        if record.error.is_some() {
            return Ok(());
        }
        let channel = match self.annotation_channels[record.camera] {
            Some(c) => c,
            None => {
                let schema = match self.annotation_schema {
                    Some(s) => s,
                    None => {
                        let s = self
                            .writer
                            .add_schema(
                                "foxglove.ImageAnnotations",
                                "jsonschema",
                                proto::IMAGE_ANNOTATIONS_SCHEMA.as_bytes(),
                            )
                            .map_err(self.mcap_err())?;
                        self.annotation_schema = Some(s);
                        s
                    }
                };
                let topic = crate::annotations_topic(&self.names[record.camera]);
                let c = self
                    .writer
                    .add_channel(schema, &topic, "json", &BTreeMap::new())
                    .map_err(self.mcap_err())?;
                self.annotation_channels[record.camera] = Some(c);
                c
            }
        };
        let mut circles = std::mem::take(&mut self.circles);
        FoxImageAnnotations::of(record, &mut circles);
        let msg = FoxImageAnnotations {
            circles,
            points: [],
            texts: [],
        };
        let encoded = self.json_to_buf("image annotations", &msg);
        self.circles = msg.circles;
        encoded?;
        self.emit(channel, record.t_ns)
    }

    /// Records a set's pose record (`/kestrel/pose`) and, when valid, the pose as
    /// `foxglove.PoseInFrame` (`/pose`, in the record's frame of reference) and
    /// `foxglove.FrameTransform` (`/tf`, reference → body), all at the set's capture time.
    ///
    /// # Errors
    /// [`RecordError::Mcap`] when writing fails.
    pub fn write_pose(&mut self, record: &PoseRecord) -> Result<(), RecordError> {
        self.json_to_buf("pose", record)?;
        self.emit(self.ch_pose, record.t_ns)?;
        if let (true, Some(p), Some(q)) = (record.valid, record.position_m, record.orientation_xyzw)
        {
            let pose = FoxPose {
                position: FoxVector3 {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                },
                orientation: FoxQuaternion {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                    w: q[3],
                },
            };
            let timestamp = FoxTime::from_ns(record.t_ns);
            let msg = FoxPoseInFrame {
                timestamp,
                frame_id: &record.frame_of_reference,
                pose,
            };
            self.json_to_buf("pose", &msg)?;
            self.emit(self.ch_fox_pose, record.t_ns)?;
            let body = std::mem::take(&mut self.body_frame_id);
            let tf = FoxFrameTransform {
                timestamp,
                parent_frame_id: &record.frame_of_reference,
                child_frame_id: &body,
                translation: pose.position,
                rotation: pose.orientation,
            };
            let encoded = self.json_to_buf("transform", &tf);
            self.body_frame_id = body;
            encoded?;
            self.emit(self.ch_tf, record.t_ns)?;
        }
        Ok(())
    }

    /// Records an IMU sample (`/imu`, `kestrel.Imu`).
    ///
    /// # Errors
    /// [`RecordError::Mcap`] when writing fails.
    pub fn write_imu(&mut self, sample: &ImuSample) -> Result<(), RecordError> {
        let channel = match self.ch_imu {
            Some(c) => c,
            None => {
                let s = self
                    .writer
                    .add_schema("kestrel.Imu", "jsonschema", proto::IMU_SCHEMA.as_bytes())
                    .map_err(self.mcap_err())?;
                let c = self
                    .writer
                    .add_channel(s, crate::TOPIC_IMU, "json", &BTreeMap::new())
                    .map_err(self.mcap_err())?;
                self.ch_imu = Some(c);
                c
            }
        };
        self.json_to_buf("IMU sample", &ImuRecord::from(sample))?;
        self.emit(channel, sample.t_ns)
    }

    /// Records any serialisable value as JSON on `topic` (a schemaless `json` channel made
    /// on first use), at `t_ns`: telemetry, link messages, estimates.
    ///
    /// # Errors
    /// [`RecordError::Format`] for one of the recorder's own topics (`/kestrel/*`, `/pose`,
    /// `/tf`, `/imu`, `/camera/*`) or a value that cannot be encoded;
    /// [`RecordError::Mcap`] when writing fails.
    pub fn write_json<T: Serialize + ?Sized>(
        &mut self,
        topic: &str,
        t_ns: TimeNs,
        value: &T,
    ) -> Result<(), RecordError> {
        let channel = match self.json_channels.get(topic) {
            Some(&c) => c,
            None => {
                let reserved = topic.starts_with("/kestrel/")
                    || topic.starts_with("/camera/")
                    || [
                        crate::TOPIC_FOXGLOVE_POSE,
                        crate::TOPIC_TF,
                        crate::TOPIC_IMU,
                    ]
                    .contains(&topic);
                if reserved {
                    return Err(RecordError::Format {
                        path: self.path.clone(),
                        message: format!(
                            "topic {topic:?} is one of the recorder's own; expected another topic for telemetry"
                        ),
                    });
                }
                let c = self
                    .writer
                    .add_channel(0, topic, "json", &BTreeMap::new())
                    .map_err(self.mcap_err())?;
                self.json_channels.insert(topic.to_string(), c);
                c
            }
        };
        self.json_to_buf(topic, value)?;
        self.emit(channel, t_ns)
    }

    /// Closes the current chunk and flushes the file (to the operating system: a crash of
    /// the process loses nothing written before; a power loss may).
    ///
    /// # Errors
    /// [`RecordError::Mcap`] when writing fails.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let result = self.writer.flush();
        result.map_err(self.mcap_err())?;
        self.bytes_in_chunk = 0;
        Ok(())
    }

    /// Writes the summary section and footer and closes the file.
    ///
    /// # Errors
    /// [`RecordError::Mcap`] or [`RecordError::Io`] when writing fails.
    pub fn finish(mut self) -> Result<RecordingSummary, RecordError> {
        let summary = self.writer.finish().map_err(self.mcap_err())?;
        let chunks = summary.chunk_indexes.len() as u64;
        let path = self.path.clone();
        let io = |source| RecordError::Io {
            path: path.clone(),
            source,
        };
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        let bytes = file.metadata().map_err(io)?.len();
        Ok(RecordingSummary {
            sets: self.sets,
            messages: self.messages,
            chunks,
            bytes,
        })
    }
}
