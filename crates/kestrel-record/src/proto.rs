//! Hand-written protobuf for the two Foxglove image schemas, and the JSON schemas.
//!
//! `foxglove.RawImage` and `foxglove.CompressedImage` (Foxglove's `.proto` files):
//!
//! ```text
//! message RawImage {
//!   google.protobuf.Timestamp timestamp = 1; string frame_id = 7; fixed32 width = 2;
//!   fixed32 height = 3; string encoding = 4; fixed32 step = 5; bytes data = 6; }
//! message CompressedImage {
//!   google.protobuf.Timestamp timestamp = 1; string frame_id = 4; bytes data = 2;
//!   string format = 3; }
//! ```
//!
//! The schema data of a protobuf channel is a `google.protobuf.FileDescriptorSet` holding
//! the message's file and its dependencies; it is built here from those few fields.

use kestrel_types::{ImageView, TimeNs};

// ---------------------------------------------------------------------------------------
// Wire format
// ---------------------------------------------------------------------------------------

const WIRE_VARINT: u32 = 0;
const WIRE_LEN: u32 = 2;
const WIRE_FIXED32: u32 = 5;

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_tag(out: &mut Vec<u8>, field: u32, wire: u32) {
    put_varint(out, u64::from((field << 3) | wire));
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_tag(out, field, WIRE_LEN);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

fn put_fixed32(out: &mut Vec<u8>, field: u32, v: u32) {
    put_tag(out, field, WIRE_FIXED32);
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_varint_field(out: &mut Vec<u8>, field: u32, v: u64) {
    put_tag(out, field, WIRE_VARINT);
    put_varint(out, v);
}

fn varint_len(v: u64) -> u64 {
    u64::from((64 - v.leading_zeros()).max(1).div_ceil(7))
}

/// `google.protobuf.Timestamp` (seconds 1, nanos 2) as an embedded message; proto3 omits
/// the fields that are zero.
fn put_timestamp(out: &mut Vec<u8>, field: u32, t_ns: TimeNs) {
    let sec = t_ns / 1_000_000_000;
    let nsec = t_ns % 1_000_000_000;
    let len = |v: u64| if v == 0 { 0 } else { 1 + varint_len(v) };
    put_tag(out, field, WIRE_LEN);
    put_varint(out, len(sec) + len(nsec));
    for (f, v) in [(1, sec), (2, nsec)] {
        if v != 0 {
            put_varint_field(out, f, v);
        }
    }
}

/// Encodes a `foxglove.RawImage` of `view` into `out` (cleared first).
pub(crate) fn encode_raw_image(
    out: &mut Vec<u8>,
    t_ns: TimeNs,
    frame_id: &str,
    view: ImageView<'_>,
) {
    out.clear();
    out.reserve(view.data.len() + 64 + frame_id.len());
    put_timestamp(out, 1, t_ns);
    put_fixed32(out, 2, view.width);
    put_fixed32(out, 3, view.height);
    put_bytes(out, 4, crate::records::format_name(view.format).as_bytes());
    put_fixed32(out, 5, view.format.row_bytes(view.width) as u32);
    put_bytes(out, 6, view.data);
    put_bytes(out, 7, frame_id.as_bytes());
}

/// Encodes a `foxglove.CompressedImage` into `out` (cleared first).
pub(crate) fn encode_compressed_image(
    out: &mut Vec<u8>,
    t_ns: TimeNs,
    frame_id: &str,
    format: &str,
    data: &[u8],
) {
    out.clear();
    out.reserve(data.len() + 64 + frame_id.len());
    put_timestamp(out, 1, t_ns);
    put_bytes(out, 2, data);
    put_bytes(out, 3, format.as_bytes());
    put_bytes(out, 4, frame_id.as_bytes());
}

/// Fields of a decoded image message that the reader needs.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct ImageFields<'a> {
    pub width: u32,
    pub height: u32,
    pub data: &'a [u8],
}

fn get_varint(buf: &[u8], pos: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *buf.get(*pos)?;
        *pos += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

/// Decodes the width, height and data of a `RawImage` (`raw`) or the data of a
/// `CompressedImage`; `None` for a malformed message.
pub(crate) fn decode_image(buf: &[u8], raw: bool) -> Option<ImageFields<'_>> {
    let data_field = if raw { 6 } else { 2 };
    let mut out = ImageFields::default();
    let mut pos = 0;
    while pos < buf.len() {
        let key = get_varint(buf, &mut pos)?;
        let field = key >> 3;
        match (key & 7) as u32 {
            WIRE_VARINT => {
                get_varint(buf, &mut pos)?;
            }
            WIRE_FIXED32 => {
                let b: [u8; 4] = buf.get(pos..pos + 4)?.try_into().ok()?;
                pos += 4;
                let v = u32::from_le_bytes(b);
                match (raw, field) {
                    (true, 2) => out.width = v,
                    (true, 3) => out.height = v,
                    _ => {}
                }
            }
            WIRE_LEN => {
                let len = usize::try_from(get_varint(buf, &mut pos)?).ok()?;
                let end = pos.checked_add(len)?;
                let bytes = buf.get(pos..end)?;
                pos = end;
                if field == data_field {
                    out.data = bytes;
                }
            }
            1 => pos += 8, // fixed64
            _ => return None,
        }
    }
    Some(out)
}

// ---------------------------------------------------------------------------------------
// Schemas
// ---------------------------------------------------------------------------------------

const TYPE_INT64: u64 = 3;
const TYPE_INT32: u64 = 5;
const TYPE_FIXED32: u64 = 7;
const TYPE_STRING: u64 = 9;
const TYPE_MESSAGE: u64 = 11;
const TYPE_BYTES: u64 = 12;
const LABEL_OPTIONAL: u64 = 1;

/// `FieldDescriptorProto`: name 1, number 3, label 4, type 5, type_name 6, json_name 10.
fn field(name: &str, number: u64, ty: u64, type_name: Option<&str>, json_name: &str) -> Vec<u8> {
    let mut f = Vec::new();
    put_bytes(&mut f, 1, name.as_bytes());
    put_varint_field(&mut f, 3, number);
    put_varint_field(&mut f, 4, LABEL_OPTIONAL);
    put_varint_field(&mut f, 5, ty);
    if let Some(t) = type_name {
        put_bytes(&mut f, 6, t.as_bytes());
    }
    put_bytes(&mut f, 10, json_name.as_bytes());
    f
}

/// `DescriptorProto`: name 1, field 2.
fn message(name: &str, fields: &[Vec<u8>]) -> Vec<u8> {
    let mut m = Vec::new();
    put_bytes(&mut m, 1, name.as_bytes());
    for f in fields {
        put_bytes(&mut m, 2, f);
    }
    m
}

/// `FileDescriptorProto`: name 1, package 2, dependency 3, message_type 4, syntax 12.
fn file(name: &str, package: &str, deps: &[&str], message: &[u8]) -> Vec<u8> {
    let mut f = Vec::new();
    put_bytes(&mut f, 1, name.as_bytes());
    put_bytes(&mut f, 2, package.as_bytes());
    for d in deps {
        put_bytes(&mut f, 3, d.as_bytes());
    }
    put_bytes(&mut f, 4, message);
    put_bytes(&mut f, 12, b"proto3");
    f
}

const TIMESTAMP_FILE: &str = "google/protobuf/timestamp.proto";

fn timestamp_file() -> Vec<u8> {
    let m = message(
        "Timestamp",
        &[
            field("seconds", 1, TYPE_INT64, None, "seconds"),
            field("nanos", 2, TYPE_INT32, None, "nanos"),
        ],
    );
    file(TIMESTAMP_FILE, "google.protobuf", &[], &m)
}

/// `FileDescriptorSet` (file 1) of `foxglove.RawImage`.
pub(crate) fn raw_image_descriptor() -> Vec<u8> {
    let ts = Some(".google.protobuf.Timestamp");
    let m = message(
        "RawImage",
        &[
            field("timestamp", 1, TYPE_MESSAGE, ts, "timestamp"),
            field("frame_id", 7, TYPE_STRING, None, "frameId"),
            field("width", 2, TYPE_FIXED32, None, "width"),
            field("height", 3, TYPE_FIXED32, None, "height"),
            field("encoding", 4, TYPE_STRING, None, "encoding"),
            field("step", 5, TYPE_FIXED32, None, "step"),
            field("data", 6, TYPE_BYTES, None, "data"),
        ],
    );
    let mut set = Vec::new();
    put_bytes(&mut set, 1, &timestamp_file());
    put_bytes(
        &mut set,
        1,
        &file("foxglove/RawImage.proto", "foxglove", &[TIMESTAMP_FILE], &m),
    );
    set
}

/// `FileDescriptorSet` (file 1) of `foxglove.CompressedImage`.
pub(crate) fn compressed_image_descriptor() -> Vec<u8> {
    let ts = Some(".google.protobuf.Timestamp");
    let m = message(
        "CompressedImage",
        &[
            field("timestamp", 1, TYPE_MESSAGE, ts, "timestamp"),
            field("frame_id", 4, TYPE_STRING, None, "frameId"),
            field("data", 2, TYPE_BYTES, None, "data"),
            field("format", 3, TYPE_STRING, None, "format"),
        ],
    );
    let mut set = Vec::new();
    put_bytes(&mut set, 1, &timestamp_file());
    put_bytes(
        &mut set,
        1,
        &file(
            "foxglove/CompressedImage.proto",
            "foxglove",
            &[TIMESTAMP_FILE],
            &m,
        ),
    );
    set
}

/// JSON schema of Foxglove's `Time` (`{sec, nsec}`).
macro_rules! time_schema {
    () => {
        r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#
    };
}
macro_rules! vector3_schema {
    () => {
        r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#
    };
}
macro_rules! quaternion_schema {
    () => {
        r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#
    };
}

/// `foxglove.PoseInFrame` (JSON schema).
pub(crate) const POSE_IN_FRAME_SCHEMA: &str = concat!(
    r#"{"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":"#,
    time_schema!(),
    r#","frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":"#,
    vector3_schema!(),
    r#","orientation":"#,
    quaternion_schema!(),
    r#"}}}}"#
);

/// `foxglove.FrameTransform` (JSON schema).
pub(crate) const FRAME_TRANSFORM_SCHEMA: &str = concat!(
    r#"{"title":"foxglove.FrameTransform","description":"A transform between two reference frames in 3D space","type":"object","properties":{"timestamp":"#,
    time_schema!(),
    r#","parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":"#,
    vector3_schema!(),
    r#","rotation":"#,
    quaternion_schema!(),
    r#"}}"#
);

macro_rules! color_schema {
    () => {
        r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#
    };
}

/// `foxglove.ImageAnnotations` (JSON schema; the recorder writes circles only).
pub(crate) const IMAGE_ANNOTATIONS_SCHEMA: &str = concat!(
    r#"{"title":"foxglove.ImageAnnotations","description":"Array of annotations for a 2D image","type":"object","properties":{"circles":{"type":"array","items":{"type":"object","properties":{"timestamp":"#,
    time_schema!(),
    r#","position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"}}},"diameter":{"type":"number"},"thickness":{"type":"number"},"fill_color":"#,
    color_schema!(),
    r#","outline_color":"#,
    color_schema!(),
    r#"}}},"points":{"type":"array","items":{"type":"object"}},"texts":{"type":"array","items":{"type":"object"}}}}"#
);

/// `kestrel.FrameSet` (JSON schema).
pub(crate) const FRAME_SET_SCHEMA: &str = r#"{"title":"kestrel.FrameSet","description":"Per-slot metadata of one frame set (written after its images)","type":"object","properties":{"index":{"type":"integer"},"slots":{"type":"array","items":{"type":"object","properties":{"camera":{"type":"integer"},"frame":{"type":["object","null"],"properties":{"seq":{"type":"integer"},"t_ns":{"type":"integer"},"width":{"type":"integer"},"height":{"type":"integer"},"format":{"type":"string","enum":["rgb8","mono8","yuyv"]},"raw":{"type":"string","enum":["pixels","mjpeg","png"]},"pixels_crc32":{"type":"integer"}}},"t_available_ns":{"type":["integer","null"]},"dropped_before":{"type":"integer"}}}}}}"#;

/// `kestrel.Detections` (JSON schema).
pub(crate) const DETECTIONS_SCHEMA: &str = r#"{"title":"kestrel.Detections","description":"Marker blobs found in one camera's frame of one set","type":"object","properties":{"set_index":{"type":"integer"},"camera":{"type":"integer"},"t_ns":{"type":"integer"},"blobs":{"type":"array","items":{"type":"object","properties":{"marker":{"type":"integer"},"center_px":{"type":"array","items":{"type":"number"}},"radius_px":{"type":"number"},"pixel_count":{"type":"integer"},"roundness":{"type":"number"},"recovered":{"type":"boolean"},"center_sigma_px":{"type":"number"}}}},"error":{"type":"string"}}}"#;

/// `kestrel.Pose` (JSON schema).
pub(crate) const POSE_SCHEMA: &str = r#"{"title":"kestrel.Pose","description":"The full pose record of one frame set","type":"object","properties":{"set_index":{"type":"integer"},"t_ns":{"type":"integer"},"frame_of_reference":{"type":"string"},"valid":{"type":"boolean"},"reason":{"type":"string"},"position_m":{"type":"array","items":{"type":"number"}},"orientation_xyzw":{"type":"array","items":{"type":"number"}},"residual_m":{"type":"number"},"markers_used":{"type":"array","items":{"type":"integer"}}}}"#;

/// `kestrel.Imu` (JSON schema).
pub(crate) const IMU_SCHEMA: &str = r#"{"title":"kestrel.Imu","description":"One IMU sample, body frame","type":"object","properties":{"t_ns":{"type":"integer"},"seq":{"type":"integer"},"gyro_rad_s":{"type":"array","items":{"type":"number"}},"accel_m_s2":{"type":"array","items":{"type":"number"}}}}"#;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn raw_image_round_trips_through_the_decoder() {
        let mut out = Vec::new();
        let data: Vec<u8> = (0..=255).collect();
        let view = ImageView {
            width: 8,
            height: 32,
            format: kestrel_types::PixelFormat::Gray8,
            data: &data,
        };
        encode_raw_image(&mut out, 1_500_000_000, "left", view);
        let f = decode_image(&out, true).unwrap();
        assert_eq!((f.width, f.height, f.data), (8, 32, &data[..]));
        encode_compressed_image(&mut out, 0, "left", "jpeg", &data);
        assert_eq!(decode_image(&out, false).unwrap().data, &data[..]);
    }

    #[test]
    fn schemas_are_json() {
        for s in [
            POSE_IN_FRAME_SCHEMA,
            FRAME_TRANSFORM_SCHEMA,
            FRAME_SET_SCHEMA,
            DETECTIONS_SCHEMA,
            POSE_SCHEMA,
            IMU_SCHEMA,
            IMAGE_ANNOTATIONS_SCHEMA,
        ] {
            serde_json::from_str::<serde_json::Value>(s).unwrap();
        }
    }
}
