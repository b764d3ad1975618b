//! MJPEG frames from webcams: the standard Huffman tables most UVC cameras leave out, and a
//! decoder that writes into a reused [`Frame`].

use std::borrow::Cow;

use kestrel_types::{Frame, PixelFormat};
use zune_jpeg::JpegDecoder;
use zune_jpeg::zune_core::bytestream::ZCursor;
use zune_jpeg::zune_core::colorspace::ColorSpace;
use zune_jpeg::zune_core::options::DecoderOptions;

use crate::CaptureError;

/// The DHT segment (marker, length and the four tables) with the example tables of
/// ITU-T T.81 Annex K.3 (Tables K.3–K.6), the ones Motion-JPEG streams (AVI1, UVC) assume
/// when they send none: DC luminance (class 0, id 0), DC chrominance (0, 1), AC luminance
/// (1, 0), AC chrominance (1, 1). Each table is its class/id byte, the 16 code counts for
/// code lengths 1..=16, then the symbols.
#[rustfmt::skip]
pub const DEFAULT_DHT_SEGMENT: [u8; 420] = [
    0xFF, 0xC4, 0x01, 0xA2,
    // Table K.3: DC luminance.
    0x00,
    0x00, 0x01, 0x05, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A, 0x0B,
    // Table K.4: DC chrominance.
    0x01,
    0x00, 0x03, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A, 0x0B,
    // Table K.5: AC luminance.
    0x10,
    0x00, 0x02, 0x01, 0x03, 0x03, 0x02, 0x04, 0x03, 0x05, 0x05, 0x04, 0x04, 0x00, 0x00, 0x01, 0x7D,
    0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61, 0x07,
    0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xA1, 0x08, 0x23, 0x42, 0xB1, 0xC1, 0x15, 0x52, 0xD1, 0xF0,
    0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0A, 0x16, 0x17, 0x18, 0x19, 0x1A, 0x25, 0x26, 0x27, 0x28,
    0x29, 0x2A, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49,
    0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69,
    0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
    0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7,
    0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3, 0xC4, 0xC5,
    0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA, 0xE1, 0xE2,
    0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF1, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
    // Table K.6: AC chrominance.
    0x11,
    0x00, 0x02, 0x01, 0x02, 0x04, 0x04, 0x03, 0x04, 0x07, 0x05, 0x04, 0x04, 0x00, 0x01, 0x02, 0x77,
    0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61, 0x71,
    0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xA1, 0xB1, 0xC1, 0x09, 0x23, 0x33, 0x52, 0xF0,
    0x15, 0x62, 0x72, 0xD1, 0x0A, 0x16, 0x24, 0x34, 0xE1, 0x25, 0xF1, 0x17, 0x18, 0x19, 0x1A, 0x26,
    0x27, 0x28, 0x29, 0x2A, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48,
    0x49, 0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68,
    0x69, 0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87,
    0x88, 0x89, 0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5,
    0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3,
    0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA,
    0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
];

/// What the marker scan of [`scan_headers`] found before the first SOS.
struct HeaderScan {
    has_dht: bool,
    /// Byte offset of the first SOS marker (`FF DA`), if any.
    sos_at: Option<usize>,
}

/// Walks the marker segments from SOI up to the first SOS (never into entropy-coded data).
fn scan_headers(jpeg: &[u8]) -> HeaderScan {
    let mut scan = HeaderScan {
        has_dht: false,
        sos_at: None,
    };
    if jpeg.len() < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8 {
        return scan;
    }
    let mut at = 2;
    while at + 4 <= jpeg.len() {
        if jpeg[at] != 0xFF {
            return scan;
        }
        let marker = jpeg[at + 1];
        match marker {
            // Fill bytes before a marker.
            0xFF => at += 1,
            // Stand-alone markers without a length: TEM, RSTn.
            0x01 | 0xD0..=0xD7 => at += 2,
            0xDA => {
                scan.sos_at = Some(at);
                return scan;
            }
            _ => {
                if marker == 0xC4 {
                    scan.has_dht = true;
                }
                let length = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
                at += 2 + length;
            }
        }
    }
    scan
}

/// The JPEG with the standard Huffman tables ([`DEFAULT_DHT_SEGMENT`]) inserted just before
/// its first SOS segment when its headers define no table at all (the usual UVC webcam
/// MJPEG frame); borrowed unchanged when it has a DHT segment or is not a JPEG this scan
/// understands (the decoder then reports the problem).
pub fn insert_default_huffman_tables(jpeg: &[u8]) -> Cow<'_, [u8]> {
    let scan = scan_headers(jpeg);
    match scan.sos_at {
        Some(sos_at) if !scan.has_dht => {
            let mut out = Vec::with_capacity(jpeg.len() + DEFAULT_DHT_SEGMENT.len());
            out.extend_from_slice(&jpeg[..sos_at]);
            out.extend_from_slice(&DEFAULT_DHT_SEGMENT);
            out.extend_from_slice(&jpeg[sos_at..]);
            Cow::Owned(out)
        }
        _ => Cow::Borrowed(jpeg),
    }
}

/// The pixel layout [`MjpegDecoder`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MjpegOutput {
    /// RGB8, as every JPEG decoder gives it (exactly zune-jpeg's / the `image` crate's
    /// conversion).
    #[default]
    Rgb8,
    /// YUYV 4:2:2 straight from the JPEG's Y'CbCr (BT.601 full range, the colour space the
    /// detector thresholds in): no conversion to RGB and back. Chroma of each pixel pair is
    /// the mean of the decoder's two upsampled samples.
    Yuyv,
}

/// Decodes MJPEG frames into a reused [`Frame`]. Frames without Huffman tables get the
/// standard ones first. The inserted-table copy and the YCbCr scratch buffer are owned by
/// the decoder and reused; zune-jpeg itself allocates its per-image component buffers on
/// every call (its API has no reusable decoder state).
#[derive(Debug, Default)]
pub struct MjpegDecoder {
    output: MjpegOutput,
    with_tables: Vec<u8>,
    ycbcr: Vec<u8>,
}

impl MjpegDecoder {
    /// A decoder writing `output`.
    pub fn new(output: MjpegOutput) -> Self {
        MjpegDecoder {
            output,
            with_tables: Vec::new(),
            ycbcr: Vec::new(),
        }
    }

    /// The layout this decoder writes.
    pub fn output(&self) -> MjpegOutput {
        self.output
    }

    /// Decodes `jpeg` into `frame`: sets its width, height, format and pixels (the buffer is
    /// reused when large enough); leaves camera, sequence number and time alone. `what`
    /// names the frame in errors (device and sequence number, or a file). A stream that
    /// does not end with the end-of-image marker (zero padding after it is fine) is an
    /// error: it was cut short.
    pub fn decode_into(
        &mut self,
        jpeg: &[u8],
        frame: &mut Frame,
        what: &str,
    ) -> Result<(), CaptureError> {
        if !ends_with_eoi(jpeg) {
            // zune-jpeg decodes a cut-off stream to a partly grey image without an error;
            // a webcam frame cut short on the bus must be a bad frame instead.
            return Err(CaptureError::Decode {
                what: what.to_string(),
                reason: format!(
                    "truncated: {} bytes without the end-of-image marker FF D9",
                    jpeg.len()
                ),
            });
        }
        let scan = scan_headers(jpeg);
        let bytes: &[u8] = match scan.sos_at {
            Some(sos_at) if !scan.has_dht => {
                self.with_tables.clear();
                self.with_tables.extend_from_slice(&jpeg[..sos_at]);
                self.with_tables.extend_from_slice(&DEFAULT_DHT_SEGMENT);
                self.with_tables.extend_from_slice(&jpeg[sos_at..]);
                &self.with_tables
            }
            _ => jpeg,
        };
        let colorspace = match self.output {
            MjpegOutput::Rgb8 => ColorSpace::RGB,
            MjpegOutput::Yuyv => ColorSpace::YCbCr,
        };
        let options = DecoderOptions::default().jpeg_set_out_colorspace(colorspace);
        let mut decoder = JpegDecoder::new_with_options(ZCursor::new(bytes), options);
        let decode_error = |e: zune_jpeg::errors::DecodeErrors| CaptureError::Decode {
            what: what.to_string(),
            reason: e.to_string(),
        };
        decoder.decode_headers().map_err(decode_error)?;
        let (width, height) = decoder.dimensions().ok_or_else(|| CaptureError::Decode {
            what: what.to_string(),
            reason: "no frame header (SOF) before the scan".to_string(),
        })?;
        let size = decoder
            .output_buffer_size()
            .ok_or_else(|| CaptureError::Decode {
                what: what.to_string(),
                reason: "no frame header (SOF) before the scan".to_string(),
            })?;
        let out_colorspace = decoder.output_colorspace().unwrap_or(colorspace);
        if out_colorspace.num_components() != 3 || size != width * height * 3 {
            return Err(CaptureError::Decode {
                what: what.to_string(),
                reason: format!(
                    "decoder gives {out_colorspace:?} ({size} bytes for {width}x{height}), expected 3 components"
                ),
            });
        }
        let (Ok(width_u32), Ok(height_u32)) = (u32::try_from(width), u32::try_from(height)) else {
            return Err(CaptureError::Decode {
                what: what.to_string(),
                reason: format!("frame size {width}x{height} too large"),
            });
        };
        match self.output {
            MjpegOutput::Rgb8 => {
                frame.data.resize(size, 0);
                decoder.decode_into(&mut frame.data).map_err(decode_error)?;
                frame.format = PixelFormat::Rgb8;
            }
            MjpegOutput::Yuyv => {
                if width % 2 != 0 {
                    return Err(CaptureError::Decode {
                        what: what.to_string(),
                        reason: format!("YUYV output needs an even width, the frame is {width}"),
                    });
                }
                self.ycbcr.resize(size, 0);
                decoder.decode_into(&mut self.ycbcr).map_err(decode_error)?;
                frame.data.resize(width * height * 2, 0);
                pack_yuyv(&self.ycbcr, &mut frame.data);
                frame.format = PixelFormat::Yuyv;
            }
        }
        frame.width = width_u32;
        frame.height = height_u32;
        Ok(())
    }
}

/// Whether the stream ends with EOI (`FF D9`), ignoring zero padding after it (some
/// cameras pad frames).
fn ends_with_eoi(jpeg: &[u8]) -> bool {
    let end = jpeg.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    end >= 2 && jpeg[end - 2] == 0xFF && jpeg[end - 1] == 0xD9
}

/// Interleaved 4:4:4 Y'CbCr → YUYV: each pixel pair keeps both lumas and the rounded mean
/// of its chromas.
fn pack_yuyv(ycbcr: &[u8], yuyv: &mut [u8]) {
    for (pair, out) in ycbcr.chunks_exact(6).zip(yuyv.chunks_exact_mut(4)) {
        let u = (u16::from(pair[1]) + u16::from(pair[4])).div_ceil(2);
        let v = (u16::from(pair[2]) + u16::from(pair[5])).div_ceil(2);
        out[0] = pair[0];
        out[1] = u as u8;
        out[2] = pair[3];
        out[3] = v as u8;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn dht_segment_length_matches_its_tables() {
        // Segment length field counts itself (2) plus each table's 1 + 16 + symbols bytes.
        let length = usize::from(u16::from_be_bytes([
            DEFAULT_DHT_SEGMENT[2],
            DEFAULT_DHT_SEGMENT[3],
        ]));
        assert_eq!(length + 2, DEFAULT_DHT_SEGMENT.len());
        let mut at = 4;
        let mut symbols_per_table = Vec::new();
        while at < DEFAULT_DHT_SEGMENT.len() {
            let counts = &DEFAULT_DHT_SEGMENT[at + 1..at + 17];
            let symbols: usize = counts.iter().map(|&c| usize::from(c)).sum();
            symbols_per_table.push((DEFAULT_DHT_SEGMENT[at], symbols));
            at += 17 + symbols;
        }
        assert_eq!(at, DEFAULT_DHT_SEGMENT.len());
        // T.81 Annex K: 12 DC symbols (categories 0..=11), 162 AC symbols.
        assert_eq!(
            symbols_per_table,
            vec![(0x00, 12), (0x01, 12), (0x10, 162), (0x11, 162)]
        );
    }

    #[test]
    fn non_jpeg_and_truncated_input_is_left_alone() {
        assert!(matches!(
            insert_default_huffman_tables(b"not a jpeg"),
            Cow::Borrowed(_)
        ));
        assert!(matches!(
            insert_default_huffman_tables(&[0xFF, 0xD8, 0xFF, 0xDB, 0x00]),
            Cow::Borrowed(_)
        ));
        assert!(matches!(
            insert_default_huffman_tables(&[]),
            Cow::Borrowed(_)
        ));
    }

    #[test]
    fn yuyv_packing_averages_chroma_of_each_pair() {
        let ycbcr = [10, 100, 200, 20, 101, 202];
        let mut yuyv = [0; 4];
        pack_yuyv(&ycbcr, &mut yuyv);
        assert_eq!(yuyv, [10, 101, 20, 201]);
    }
}
