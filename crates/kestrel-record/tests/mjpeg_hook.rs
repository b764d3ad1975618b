//! Given MJPEG frames without Huffman tables (as UVC webcams send them), when they are
//! replayed, then the default decoder refuses them and the JPEG fix-up hook (the capture
//! crate's `insert_default_huffman_tables`) makes them replay bit-identically.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use kestrel_record::{McapRecorder, McapSource, RecordError, RecorderConfig};
use kestrel_types::rng::Rng;
use kestrel_types::{Frame, FrameSet, FrameSlot, FrameSource, PixelFormat, RawEncoding};
use std::borrow::Cow;
use std::sync::OnceLock;

/// The DHT segments taken out of the test JPEG (the encoder's standard tables).
static TABLES: OnceLock<Vec<u8>> = OnceLock::new();

/// Offset of the SOS marker and the DHT segments `(start, end)` of a baseline JPEG.
fn scan(jpeg: &[u8]) -> (usize, Vec<(usize, usize)>) {
    let mut at = 2;
    let mut dht = vec![];
    loop {
        assert_eq!(jpeg[at], 0xFF);
        let marker = jpeg[at + 1];
        if marker == 0xDA {
            return (at, dht);
        }
        let len = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
        if marker == 0xC4 {
            dht.push((at, at + 2 + len));
        }
        at += 2 + len;
    }
}

fn strip_tables(jpeg: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let (_, dht) = scan(jpeg);
    let mut out = vec![];
    let mut tables = vec![];
    let mut last = 0;
    for (s, e) in dht {
        out.extend_from_slice(&jpeg[last..s]);
        tables.extend_from_slice(&jpeg[s..e]);
        last = e;
    }
    out.extend_from_slice(&jpeg[last..]);
    (out, tables)
}

fn insert_tables(jpeg: &[u8]) -> Cow<'_, [u8]> {
    let (sos, dht) = scan(jpeg);
    if !dht.is_empty() {
        return Cow::Borrowed(jpeg);
    }
    let mut out = jpeg[..sos].to_vec();
    out.extend_from_slice(TABLES.get().unwrap());
    out.extend_from_slice(&jpeg[sos..]);
    Cow::Owned(out)
}

#[test]
fn jpegs_without_huffman_tables_replay_through_the_fixup_hook() {
    let dir = support::temp_dir("mjpeg-hook");
    let path = dir.join("run.mcap");
    let mut rng = Rng::new(4);
    let (w, h) = (64, 48);
    let rgb: Vec<u8> = (0..w * h * 3)
        .map(|i| (i % 251) as u8 ^ (rng.next_u64() >> 60) as u8)
        .collect();
    let jpeg = support::encode_jpeg(&rgb, w, h);
    let (bare, tables) = strip_tables(&jpeg);
    assert!(!tables.is_empty() && bare.len() < jpeg.len());
    TABLES.set(tables).unwrap();

    let mut set = FrameSet::new(1);
    set.slots[0] = FrameSlot {
        frame: Some(Frame {
            camera: 0,
            seq: 9,
            t_ns: 123_456_789,
            width: w,
            height: h,
            format: PixelFormat::Rgb8,
            data: support::decode_jpeg(&jpeg),
        }),
        raw: RawEncoding::Mjpeg(bare),
        t_available_ns: Some(130_000_000),
        dropped_before: 0,
    };
    let mut rec = McapRecorder::create(&path, RecorderConfig::new(vec!["left".into()])).unwrap();
    rec.write_frame_set(&set).unwrap();
    rec.finish().unwrap();

    let mut plain = McapSource::open(&path).unwrap();
    let mut got = FrameSet::new(1);
    let err = plain.next_set(&mut got).unwrap_err();
    assert!(
        matches!(
            err,
            RecordError::Decode {
                set: 0,
                camera: 0,
                ..
            }
        ),
        "{err}"
    );

    let mut fixed = McapSource::open(&path)
        .unwrap()
        .with_jpeg_fixup(insert_tables);
    assert!(fixed.next_set(&mut got).unwrap());
    assert_eq!(got, set);
    assert!(!fixed.next_set(&mut got).unwrap());
}
