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

/// Given a recording of two MJPEG cameras with different pictures and a frame that does
/// not decode, when it is replayed with the default decoder, with one shared decoder
/// (frames decoded one after the other) and with a decoder per camera (side by side),
/// then all three give the same frame sets and fail on the same set and camera.
#[test]
fn decoding_side_by_side_gives_the_same_sets_as_one_after_the_other() {
    let dir = support::temp_dir("mjpeg-parallel");
    let path = dir.join("run.mcap");
    let mut rng = Rng::new(11);
    let (w, h) = (64, 48);
    let mut recorded = Vec::new();
    let mut rec = McapRecorder::create(
        &path,
        RecorderConfig::new(vec!["left".into(), "right".into()]),
    )
    .unwrap();
    for k in 0..4u64 {
        let mut set = FrameSet::new(2);
        set.index = k;
        for c in 0..2 {
            let rgb: Vec<u8> = (0..w * h * 3)
                .map(|i| (i % (241 + c as u32 * 10)) as u8 ^ (rng.next_u64() >> 59) as u8)
                .collect();
            let mut jpeg = support::encode_jpeg(&rgb, w, h);
            if k == 3 && c == 1 {
                // Cut short: no end-of-image marker, the image crate refuses it.
                jpeg.truncate(jpeg.len() / 3);
            }
            set.slots[c] = FrameSlot {
                frame: Some(Frame {
                    camera: c,
                    seq: k,
                    t_ns: 1_000 + k * 33_000_000 + c as u64,
                    width: w,
                    height: h,
                    format: PixelFormat::Rgb8,
                    data: if k == 3 && c == 1 {
                        vec![0; (w * h * 3) as usize]
                    } else {
                        support::decode_jpeg(&jpeg)
                    },
                }),
                raw: RawEncoding::Mjpeg(jpeg),
                t_available_ns: Some(2_000 + k * 33_000_000 + c as u64),
                dropped_before: 0,
            };
        }
        rec.write_frame_set(&set).unwrap();
        recorded.push(set);
    }
    rec.finish().unwrap();

    let shared = |kind, bytes: &[u8], frame: &mut Frame| {
        kestrel_record::decode_compressed(kind, bytes, frame, None)
    };
    let sources = [
        McapSource::open(&path).unwrap(),
        McapSource::open(&path)
            .unwrap()
            .with_decoder(Box::new(shared)),
        McapSource::open(&path)
            .unwrap()
            .with_decoders(|| Box::new(shared)),
    ];
    for (which, mut source) in sources.into_iter().enumerate() {
        let mut got = FrameSet::new(2);
        for want in &recorded[..3] {
            assert!(source.next_set(&mut got).unwrap(), "source {which}");
            assert_eq!(&got, want, "source {which}");
        }
        let err = source.next_set(&mut got).unwrap_err();
        assert!(
            matches!(
                err,
                RecordError::Decode {
                    set: 3,
                    camera: 1,
                    ..
                }
            ),
            "source {which}: {err}"
        );
    }
}
