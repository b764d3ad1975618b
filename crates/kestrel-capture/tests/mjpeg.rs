#![allow(clippy::unwrap_used, clippy::expect_used)]
//! MJPEG without Huffman tables, as UVC webcams send it: made here by stripping the DHT
//! segments from JPEGs encoded with the standard tables (OpenCV's libjpeg-turbo on the real
//! desk photo, the `image` crate's encoder on seeded pictures, both at test time). With the
//! standard tables put back, the pixels must equal the decode of the original exactly: the
//! entropy-coded data is untouched, so any difference would be a wrong table.

use std::borrow::Cow;
use std::sync::Arc;

use kestrel_capture::mjpeg::DEFAULT_DHT_SEGMENT;
use kestrel_capture::{
    CaptureFormat, CaptureThread, FakeCamera, Interval, LiveSource, ManualClock, MjpegDecoder,
    MjpegOutput, Mode, PairingConfig, QUEUE_FRAMES, insert_default_huffman_tables,
};
use kestrel_types::rng::Rng;
use kestrel_types::{Frame, FrameSet, FrameSource, PixelFormat, RawEncoding};

mod support;

/// `desk.png` from `shared/data/real-leds` (640×480), encoded by OpenCV `imencode` at
/// quality 80 with 4:2:2 chroma (the UVC layout) and standard tables, made once per run by
/// `tests/support/encode_desk.py`; `None` (the test skips, with a notice) when the shared
/// folder or python3 with cv2 is missing, a failure when `KESTREL_REQUIRE_SHARED=1` or
/// `KESTREL_REQUIRE_OPENCV=1`.
fn desk_vga() -> Option<&'static [u8]> {
    support::desk_jpegs().map(|jpegs| jpegs.vga.as_slice())
}

/// The JPEG without its DHT segments (written independently of the crate's marker scan:
/// segments are walked from SOI to SOS, and every `FF C4` one is left out).
fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
    assert_eq!(&jpeg[..2], &[0xFF, 0xD8]);
    let mut out = vec![0xFF, 0xD8];
    let mut at = 2;
    loop {
        assert_eq!(jpeg[at], 0xFF, "marker expected at {at}");
        let marker = jpeg[at + 1];
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[at..]);
            return out;
        }
        let len = usize::from(u16::from_be_bytes([jpeg[at + 2], jpeg[at + 3]]));
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[at..at + 2 + len]);
        }
        at += 2 + len;
    }
}

fn has_dht(jpeg: &[u8]) -> bool {
    strip_dht(jpeg).len() != jpeg.len()
}

fn reference_rgb(jpeg: &[u8]) -> image::RgbImage {
    image::load_from_memory_with_format(jpeg, image::ImageFormat::Jpeg)
        .unwrap()
        .to_rgb8()
}

fn empty_frame() -> Frame {
    Frame {
        camera: 0,
        seq: 0,
        t_ns: 0,
        width: 0,
        height: 0,
        format: PixelFormat::Gray8,
        data: Vec::new(),
    }
}

/// A seeded test picture: smooth gradients, a few hard-edged discs and noise.
fn encoded_by_image_crate(width: u32, height: u32, seed: u64) -> Vec<u8> {
    let mut rng = Rng::new(seed);
    let discs: Vec<(f64, f64, f64, [u8; 3])> = (0..6)
        .map(|_| {
            (
                rng.uniform() * f64::from(width),
                rng.uniform() * f64::from(height),
                5.0 + rng.uniform() * 20.0,
                [
                    (rng.next_u64() & 0xFF) as u8,
                    (rng.next_u64() & 0xFF) as u8,
                    255,
                ],
            )
        })
        .collect();
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        for (cx, cy, r, c) in &discs {
            if (f64::from(x) - cx).hypot(f64::from(y) - cy) < *r {
                return image::Rgb(*c);
            }
        }
        let noise = (rng.next_u64() % 16) as u8;
        image::Rgb([
            (x * 255 / width) as u8 / 2 + noise,
            (y * 255 / height) as u8 / 2 + noise,
            96,
        ])
    });
    let mut out = Vec::new();
    let mut encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80);
    encoder.encode_image(&img).unwrap();
    out
}

#[test]
fn the_standard_tables_restore_an_opencv_jpeg_exactly() {
    let Some(desk) = desk_vga() else {
        return;
    };
    // Given OpenCV's JPEG and the same stream without Huffman tables.
    let stripped = strip_dht(desk);
    assert!(has_dht(desk));
    assert!(!has_dht(&stripped));
    assert!(stripped.len() < desk.len());
    // (Without tables the decoder gives up: this is the case being fixed.)
    assert!(image::load_from_memory_with_format(&stripped, image::ImageFormat::Jpeg).is_err());

    // When the tables are inserted and the result decoded (by the image crate, and by
    // the crate's decoder straight from the stripped bytes).
    let restored = insert_default_huffman_tables(&stripped);
    assert!(matches!(restored, Cow::Owned(_)));
    let mut decoder = MjpegDecoder::new(MjpegOutput::Rgb8);
    let mut frame = empty_frame();
    decoder.decode_into(&stripped, &mut frame, "desk").unwrap();

    // Then both equal the decode of the original, pixel for pixel.
    let original = reference_rgb(desk);
    assert_eq!(reference_rgb(&restored), original);
    assert_eq!((frame.width, frame.height), (640, 480));
    assert_eq!(frame.format, PixelFormat::Rgb8);
    assert_eq!(frame.data, original.into_raw());
}

#[test]
fn the_standard_tables_restore_an_image_crate_jpeg_exactly() {
    for (seed, (w, h)) in [(1u64, (320u32, 240u32)), (2, (96, 64)), (3, (17, 9))] {
        let jpeg = encoded_by_image_crate(w, h, seed);
        let stripped = strip_dht(&jpeg);
        assert!(!has_dht(&stripped), "seed {seed}");
        let mut decoder = MjpegDecoder::default();
        let mut frame = empty_frame();
        decoder.decode_into(&stripped, &mut frame, "test").unwrap();
        assert_eq!((frame.width, frame.height), (w, h));
        assert_eq!(frame.data, reference_rgb(&jpeg).into_raw(), "seed {seed}");
    }
}

#[test]
fn a_jpeg_with_tables_is_left_as_it_is() {
    let Some(desk) = desk_vga() else {
        return;
    };
    assert!(matches!(
        insert_default_huffman_tables(desk),
        Cow::Borrowed(b) if b == desk
    ));
    // Inserting into the stripped stream gives the table segment just before SOS.
    let stripped = strip_dht(desk);
    let restored = insert_default_huffman_tables(&stripped);
    let sos = stripped.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
    assert_eq!(&restored[..sos], &stripped[..sos]);
    assert_eq!(
        &restored[sos..sos + DEFAULT_DHT_SEGMENT.len()],
        &DEFAULT_DHT_SEGMENT
    );
    assert_eq!(
        &restored[sos + DEFAULT_DHT_SEGMENT.len()..],
        &stripped[sos..]
    );
}

#[test]
fn the_decoder_reuses_the_frame_buffer_across_sizes() {
    let Some(desk) = desk_vga() else {
        return;
    };
    let mut decoder = MjpegDecoder::default();
    let mut frame = empty_frame();
    let small = encoded_by_image_crate(32, 16, 5);
    decoder
        .decode_into(&strip_dht(desk), &mut frame, "vga")
        .unwrap();
    let capacity = frame.data.capacity();
    decoder.decode_into(&small, &mut frame, "small").unwrap();
    assert_eq!((frame.width, frame.height), (32, 16));
    assert_eq!(frame.data.len(), 32 * 16 * 3);
    assert_eq!(frame.data.capacity(), capacity);
    assert_eq!(frame.data, reference_rgb(&small).into_raw());
}

#[test]
fn yuyv_output_keeps_the_jpegs_own_luma_and_pairs_its_chroma() {
    let Some(desk) = desk_vga() else {
        return;
    };
    // Reference: zune-jpeg's Y'CbCr output (no colour conversion) of the original, packed
    // here pixel pair by pixel pair (chroma: the rounded-up mean of the pair).
    let options = zune_jpeg::zune_core::options::DecoderOptions::default()
        .jpeg_set_out_colorspace(zune_jpeg::zune_core::colorspace::ColorSpace::YCbCr);
    let ycbcr = zune_jpeg::JpegDecoder::new_with_options(
        zune_jpeg::zune_core::bytestream::ZCursor::new(desk),
        options,
    )
    .decode()
    .unwrap();
    let expected: Vec<u8> = ycbcr
        .chunks_exact(6)
        .flat_map(|p| {
            let u = (u16::from(p[1]) + u16::from(p[4])).div_ceil(2) as u8;
            let v = (u16::from(p[2]) + u16::from(p[5])).div_ceil(2) as u8;
            [p[0], u, p[3], v]
        })
        .collect();

    let mut decoder = MjpegDecoder::new(MjpegOutput::Yuyv);
    let mut frame = empty_frame();
    decoder
        .decode_into(&strip_dht(desk), &mut frame, "desk")
        .unwrap();
    assert_eq!(frame.format, PixelFormat::Yuyv);
    assert_eq!(frame.data.len(), 640 * 480 * 2);
    assert_eq!(frame.data, expected);
}

#[test]
fn garbage_is_a_decode_error_naming_the_frame() {
    let mut decoder = MjpegDecoder::default();
    let mut frame = empty_frame();
    let err = decoder
        .decode_into(
            b"\xFF\xD8 definitely not a jpeg",
            &mut frame,
            "/dev/video0 frame 7",
        )
        .unwrap_err();
    assert!(err.to_string().contains("/dev/video0 frame 7"), "{err}");
    let Some(desk) = desk_vga() else {
        return;
    };
    let truncated = &strip_dht(desk)[..200];
    assert!(decoder.decode_into(truncated, &mut frame, "cut").is_err());
}

#[test]
fn live_mjpeg_frames_are_decoded_and_their_bytes_kept_for_recording() {
    let Some(desk) = desk_vga() else {
        return;
    };
    // Given a fake MJPEG camera sending the table-less desk frame.
    let clock = ManualClock::new(0);
    let mode = Mode {
        format: CaptureFormat::Mjpeg,
        width: 640,
        height: 480,
        interval: Interval::from_fps(30),
    };
    let stripped: Arc<[u8]> = strip_dht(desk).into();
    let garbage: Arc<[u8]> = b"\xFF\xD8\xFF\xD9".to_vec().into();
    let mut cam = FakeCamera::new("mjpeg-cam", mode, clock.clone());
    cam.push_frame(0, 20_000_000, stripped.clone());
    cam.push_frame(33_333_333, 20_000_000, garbage);
    cam.push_frame(66_666_667, 20_000_000, stripped.clone());
    let mut source = LiveSource::new(vec![cam], clock, PairingConfig::default()).unwrap();
    let mut set = FrameSet::new(1);
    let original = reference_rgb(desk).into_raw();

    // When the sets are read: decoded RGB, the camera's bytes in `raw`.
    assert!(source.next_set(&mut set).unwrap());
    let frame = set.slots[0].frame.as_ref().unwrap();
    assert_eq!(frame.format, PixelFormat::Rgb8);
    assert_eq!(frame.data, original);
    assert_eq!(set.slots[0].raw, RawEncoding::Mjpeg(stripped.to_vec()));
    assert_eq!(set.slots[0].t_available_ns, Some(20_000_000));

    // A frame that does not decode is a missing frame, counted, and the stream goes on.
    assert!(source.next_set(&mut set).unwrap());
    assert!(set.slots[0].frame.is_none());
    assert_eq!(set.slots[0].raw, RawEncoding::None);
    assert_eq!(set.slots[0].dropped_before, 1);
    assert!(source.next_set(&mut set).unwrap());
    assert_eq!(set.slots[0].frame.as_ref().unwrap().data, original);
    assert_eq!(set.slots[0].frame.as_ref().unwrap().seq, 2);
    assert!(!source.next_set(&mut set).unwrap());
    assert_eq!(source.stats().cameras[0].corrupt, 1);
}

/// Given two MJPEG cameras, each read by its own capture thread, with different pictures
/// and a bad frame in one; when the sets are read, then every frame decodes to its own
/// camera's picture (the two decode side by side and must not be mixed up), the bad
/// frame is a counted missing frame, and each slot is stamped with the moment its own
/// frame arrived (capture + that camera's transfer time).
#[test]
fn two_cameras_in_capture_threads_decode_side_by_side_each_to_its_own_picture() {
    for parallel_decode in [true, false] {
        two_cameras_in_capture_threads(parallel_decode);
    }
}

fn two_cameras_in_capture_threads(parallel_decode: bool) {
    let mode = Mode {
        format: CaptureFormat::Mjpeg,
        width: 160,
        height: 120,
        interval: Interval::from_fps(30),
    };
    let pictures: Vec<Vec<u8>> = (0..2)
        .map(|seed| encoded_by_image_crate(160, 120, 40 + seed))
        .collect();
    let latency_ns = [12_000_000, 21_000_000];
    let garbage: Arc<[u8]> = b"\xFF\xD8\xFF\xD9".to_vec().into();
    let cameras: Vec<_> = (0..2)
        .map(|c| {
            // Each camera on its own clock: the threads stamp with it, independently.
            let clock = ManualClock::new(0);
            let mut cam = FakeCamera::new(&format!("mjpeg-{c}"), mode, clock.clone());
            let stripped: Arc<[u8]> = strip_dht(&pictures[c]).into();
            // At most QUEUE_FRAMES: a fake camera has all its frames ready at once, and a
            // thread holding more would drop the oldest (a real one paces them).
            for i in 0..QUEUE_FRAMES as u64 {
                let bytes = if c == 1 && i == 2 {
                    garbage.clone()
                } else {
                    stripped.clone()
                };
                cam.push_frame(
                    i * mode.interval.ns() + c as u64 * 3_000_000,
                    latency_ns[c],
                    bytes,
                );
            }
            CaptureThread::new(cam, clock)
        })
        .collect();
    // The source's own clock stands still: with a long latency allowance, sets go out
    // when every camera is decided, whatever the threads' timing.
    let config = PairingConfig {
        max_latency_ns: Some(10_000_000_000),
        parallel_decode,
        ..PairingConfig::default()
    };
    let mut source = LiveSource::new(cameras, ManualClock::new(0), config).unwrap();
    let reference: Vec<Vec<u8>> = pictures
        .iter()
        .map(|p| reference_rgb(p).into_raw())
        .collect();
    let mut set = FrameSet::new(2);
    let mut sets = 0;
    while source.next_set(&mut set).unwrap() {
        for (c, slot) in set.slots.iter().enumerate() {
            if c == 1 && sets == 2 {
                assert!(slot.frame.is_none(), "the bad frame gives no picture");
                assert_eq!(slot.dropped_before, 1);
                continue;
            }
            let frame = slot.frame.as_ref().unwrap();
            assert_eq!(frame.seq, sets);
            assert!(
                frame.data == reference[c],
                "set {sets} camera {c}: another picture"
            );
            assert_eq!(slot.t_available_ns, Some(frame.t_ns + latency_ns[c]));
        }
        sets += 1;
    }
    assert_eq!(sets, QUEUE_FRAMES as u64);
    assert_eq!(source.stats().cameras[1].corrupt, 1);
    assert_eq!(source.stats().cameras[0].paired, QUEUE_FRAMES as u64);
}

#[test]
fn zero_padding_after_the_end_of_image_is_fine() {
    let Some(desk) = desk_vga() else {
        return;
    };
    // Some cameras pad a frame after its EOI marker.
    let mut padded = strip_dht(desk);
    padded.extend_from_slice(&[0; 37]);
    let mut decoder = MjpegDecoder::default();
    let mut frame = empty_frame();
    decoder.decode_into(&padded, &mut frame, "padded").unwrap();
    assert_eq!(frame.data, reference_rgb(desk).into_raw());
}
