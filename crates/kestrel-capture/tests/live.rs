#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `LiveSource` driven by scripted `FakeCamera`s on one `ManualClock`: pairing, skew,
//! dropped, late and corrupt frames, unplug, YUYV passthrough, MJPEG decode. Every run is
//! deterministic (the fake cameras move the shared clock).

use std::sync::Arc;

use kestrel_capture::{
    Camera, CaptureError, CaptureFormat, Clock, ControlId, FakeCamera, FakeEvent, FakeFrame, Fixed,
    Interval, LiveSource, ManualClock, Mode, PairingConfig, auto_control_on, choose_mode,
    set_manual_exposure, set_manual_focus, set_manual_white_balance,
};
use kestrel_types::rng::Rng;
use kestrel_types::{FrameSet, FrameSource, PixelFormat, RawEncoding, TimeNs};

const W: u32 = 64;
const H: u32 = 48;
/// 30 FPS: 33 333 333 ns (V4L2's 1/30 interval rounded to ns).
const T: TimeNs = 33_333_333;
/// Half of it: the pairing window.
const WINDOW: TimeNs = T / 2;
/// Default allowance for a missing camera: two intervals.
const MAX_LATENCY: TimeNs = 2 * T;
const START: TimeNs = 1_000_000_000;
const MS: TimeNs = 1_000_000;

fn yuyv_mode() -> Mode {
    Mode {
        format: CaptureFormat::Yuyv,
        width: W,
        height: H,
        interval: Interval::from_fps(30),
    }
}

fn yuyv_buffer(rng: &mut Rng) -> Arc<[u8]> {
    (0..W * H * 2)
        .map(|_| (rng.next_u64() & 0xFF) as u8)
        .collect::<Vec<u8>>()
        .into()
}

fn buffers(seed: u64, n: usize) -> Vec<Arc<[u8]>> {
    let mut rng = Rng::new(seed);
    (0..n).map(|_| yuyv_buffer(&mut rng)).collect()
}

/// Two cameras, `right` captured `offset_ns` after `left`, both available 10 ms after
/// capture.
fn stereo(
    clock: &ManualClock,
    count: usize,
    offset_ns: TimeNs,
    edit_right: impl FnOnce(&mut FakeCamera),
) -> LiveSource<FakeCamera, ManualClock> {
    let bufs = buffers(7, 3);
    let left = FakeCamera::periodic(
        "fake-left",
        yuyv_mode(),
        clock.clone(),
        &bufs,
        count,
        START,
        10 * MS,
    );
    let mut right = FakeCamera::periodic(
        "fake-right",
        yuyv_mode(),
        clock.clone(),
        &bufs,
        count,
        START + offset_ns,
        10 * MS,
    );
    edit_right(&mut right);
    LiveSource::new(vec![left, right], clock.clone(), PairingConfig::default()).unwrap()
}

fn collect(source: &mut LiveSource<FakeCamera, ManualClock>) -> Vec<FrameSet> {
    let mut set = FrameSet::new(source.camera_count());
    let mut sets = Vec::new();
    while source.next_set(&mut set).unwrap() {
        sets.push(set.clone());
    }
    sets
}

/// The sets, and the source clock's time when each was handed out.
fn collect_emitted(
    source: &mut LiveSource<FakeCamera, ManualClock>,
    clock: &ManualClock,
) -> (Vec<FrameSet>, Vec<u64>) {
    let mut set = FrameSet::new(source.camera_count());
    let (mut sets, mut at) = (Vec::new(), Vec::new());
    while source.next_set(&mut set).unwrap() {
        sets.push(set.clone());
        at.push(clock.now_ns());
    }
    (sets, at)
}

fn seqs(set: &FrameSet) -> Vec<Option<u64>> {
    set.slots
        .iter()
        .map(|s| s.frame.as_ref().map(|f| f.seq))
        .collect()
}

#[test]
fn frames_within_half_an_interval_pair_and_the_skew_is_reported() {
    // Given two cameras, the right one capturing 5 ms after the left.
    let clock = ManualClock::new(0);
    let mut source = stereo(&clock, 10, 5 * MS, |_| {});
    assert_eq!(source.window_ns(), WINDOW);

    // When all sets are read.
    let (sets, emitted_at) = collect_emitted(&mut source, &clock);

    // Then each set pairs frame i of both, with its own capture times, 5 ms apart.
    assert_eq!(sets.len(), 10);
    for (i, set) in sets.iter().enumerate() {
        let i = i as u64;
        assert_eq!(set.index, i);
        assert_eq!(seqs(set), vec![Some(i), Some(i)]);
        let left = set.slots[0].frame.as_ref().unwrap();
        let right = set.slots[1].frame.as_ref().unwrap();
        assert_eq!((left.camera, right.camera), (0, 1));
        assert_eq!(left.t_ns, START + i * T);
        assert_eq!(right.t_ns, START + i * T + 5 * MS);
        assert_eq!(set.skew_ns(), 5 * MS);
        assert_eq!(set.t_capture_ns(), Some(left.t_ns));
        // Each frame is stamped when this source took it from its camera: not before it
        // arrived (capture + 10 ms), not after the set went out. The later camera's frame
        // completes the set, so it goes out the moment that frame arrives. (Read from one
        // thread, the earlier camera's frame is stamped when the source next polls it;
        // a `CaptureThread` per camera stamps it on arrival.)
        for (slot, t) in set.slots.iter().zip([left.t_ns, right.t_ns]) {
            let available = slot.t_available_ns.unwrap();
            assert!((t + 10 * MS..=emitted_at[i as usize]).contains(&available));
            assert_eq!(slot.dropped_before, 0);
        }
        assert_eq!(emitted_at[i as usize], right.t_ns + 10 * MS);
    }
    let stats = source.stats();
    assert_eq!((stats.sets, stats.incomplete_sets), (10, 0));
    assert_eq!((stats.last_skew_ns, stats.max_skew_ns), (5 * MS, 5 * MS));
    assert_eq!(stats.cameras[1].device, "fake-right");
    assert!(stats.to_string().contains("skew 5.0 ms"), "{stats}");
}

#[test]
fn frames_more_than_half_an_interval_apart_never_share_a_set() {
    // Given the right camera 20 ms behind the left (window 16.7 ms).
    let clock = ManualClock::new(0);
    let mut source = stereo(&clock, 4, 20 * MS, |_| {});

    // When all sets are read.
    let sets = collect(&mut source);

    // Then left 0 goes alone, and each later set pairs right i with left i + 1 (13.3 ms).
    assert_eq!(seqs(&sets[0]), vec![Some(0), None]);
    for (k, set) in sets.iter().enumerate().skip(1).take(3) {
        let k = k as u64;
        assert_eq!(seqs(set), vec![Some(k), Some(k - 1)]);
        assert_eq!(set.skew_ns(), T - 20 * MS);
    }
    assert_eq!(seqs(&sets[4]), vec![None, Some(3)]);
    assert!(sets.iter().all(|s| s.skew_ns() <= WINDOW));
}

#[test]
fn a_dropped_frame_leaves_its_slot_empty_and_is_counted_from_the_sequence_gap() {
    // Given the right camera's driver dropping frame 3.
    let clock = ManualClock::new(0);
    let mut source = stereo(&clock, 8, 5 * MS, |right| {
        right.drop_seq(3);
    });

    // When all sets are read.
    let (sets, emitted_at) = collect_emitted(&mut source, &clock);

    // Then set 3 has no right frame and says one was dropped; set 4 goes on normally.
    assert_eq!(sets.len(), 8);
    assert_eq!(seqs(&sets[3]), vec![Some(3), None]);
    assert_eq!(sets[3].slots[1].dropped_before, 1);
    assert_eq!(sets[3].slots[1].t_available_ns, None);
    // Set 3 went out as soon as right's frame 4 showed that frame 3 will not come.
    assert_eq!(emitted_at[3], START + 4 * T + 15 * MS);
    // Left's frame 3 was taken after it arrived (capture + 10 ms) and before the set
    // went out.
    let available = sets[3].slots[0].t_available_ns.unwrap();
    assert!((START + 3 * T + 10 * MS..=emitted_at[3]).contains(&available));
    assert_eq!(seqs(&sets[4]), vec![Some(4), Some(4)]);
    assert_eq!(sets[4].slots[1].dropped_before, 0);
    let stats = source.stats();
    assert_eq!(stats.cameras[1].dropped, 1);
    assert_eq!(stats.cameras[1].missing, 1);
    assert_eq!(stats.cameras[0].dropped, 0);
    assert_eq!(stats.incomplete_sets, 1);
}

#[test]
fn a_late_frame_misses_its_set_which_goes_out_after_the_pairing_window() {
    // Given the right camera's frame 2 reaching the host 200 ms after capture (a USB
    // stall; frame 3 queues behind it).
    let clock = ManualClock::new(0);
    let bufs = buffers(7, 1);
    let left = FakeCamera::periodic(
        "fake-left",
        yuyv_mode(),
        clock.clone(),
        &bufs,
        8,
        START,
        10 * MS,
    );
    let mut right = FakeCamera::new("fake-right", yuyv_mode(), clock.clone());
    for seq in 0..8u64 {
        let t_capture_ns = START + seq * T + 5 * MS;
        let latency = if seq == 2 { 200 * MS } else { 10 * MS };
        right.push(FakeEvent::Frame(FakeFrame {
            seq,
            t_capture_ns,
            t_available_ns: t_capture_ns + latency,
            data: bufs[0].clone(),
            corrupt: false,
        }));
    }
    let mut source =
        LiveSource::new(vec![left, right], clock.clone(), PairingConfig::default()).unwrap();

    // When all sets are read.
    let (sets, emitted_at) = collect_emitted(&mut source, &clock);

    // Then set 2 went out without the right frame once the window and the latency
    // allowance had passed.
    assert_eq!(seqs(&sets[2]), vec![Some(2), None]);
    assert_eq!(emitted_at[2], START + 2 * T + WINDOW + MAX_LATENCY);
    // The stalled frame arrived after its set and was dropped as late; the cameras pair
    // again by the end.
    let stats = source.stats();
    assert!(stats.cameras[1].late >= 1, "{stats:?}");
    assert_eq!(seqs(sets.last().unwrap()), vec![Some(7), Some(7)]);
    // No frame is used twice and every set stays within the window.
    for cam in 0..2 {
        let used: Vec<u64> = sets.iter().filter_map(|s| seqs(s)[cam]).collect();
        assert!(used.windows(2).all(|w| w[0] < w[1]), "{used:?}");
    }
    assert!(sets.iter().all(|s| s.skew_ns() <= WINDOW));
    // Late frames are reported on the next set of that camera.
    let reported: u64 = sets.iter().map(|s| s.slots[1].dropped_before).sum();
    assert_eq!(reported, stats.cameras[1].late);
}

#[test]
fn a_camera_that_starts_late_leaves_the_first_sets_incomplete() {
    // Given the right camera's first frame 5 intervals after the left's.
    let clock = ManualClock::new(START);
    let bufs = buffers(3, 2);
    let left = FakeCamera::periodic("l", yuyv_mode(), clock.clone(), &bufs, 10, START, 10 * MS);
    let right = FakeCamera::periodic(
        "r",
        yuyv_mode(),
        clock.clone(),
        &bufs,
        5,
        START + 5 * T + MS,
        10 * MS,
    );
    let mut source =
        LiveSource::new(vec![left, right], clock.clone(), PairingConfig::default()).unwrap();

    // When all sets are read.
    let (sets, emitted_at) = collect_emitted(&mut source, &clock);

    // Then sets 0..=4 have only the left frame, set 0 emitted after the window and the
    // latency allowance; sets 5..=9 are complete.
    assert_eq!(sets.len(), 10);
    assert_eq!(emitted_at[0], START + WINDOW + MAX_LATENCY);
    for (i, set) in sets.iter().enumerate() {
        let i = i as u64;
        if i < 5 {
            assert_eq!(seqs(set), vec![Some(i), None]);
        } else {
            assert_eq!(seqs(set), vec![Some(i), Some(i - 5)]);
            assert_eq!(set.skew_ns(), MS);
        }
    }
    assert_eq!(source.stats().incomplete_sets, 5);
}

#[test]
fn an_unplugged_camera_is_a_typed_error_naming_it() {
    // Given the right camera unplugged when its frame 5 would have been captured.
    let clock = ManualClock::new(0);
    let mut source = stereo(&clock, 10, 5 * MS, |right| {
        right.unplug_at_seq(5);
    });
    let mut set = FrameSet::new(2);

    // When sets are read: the first five are complete, the sixth read fails.
    for i in 0..5 {
        assert!(source.next_set(&mut set).unwrap());
        assert_eq!(seqs(&set), vec![Some(i), Some(i)]);
    }
    let err = source.next_set(&mut set).unwrap_err();

    // Then the error is `Unplugged` and names the camera.
    assert!(
        matches!(&err, CaptureError::Unplugged { device } if device == "fake-right"),
        "{err:?}"
    );
    assert!(err.to_string().contains("fake-right"), "{err}");
}

#[test]
fn a_silent_camera_stalls_the_source_with_an_error_naming_it() {
    // Given a right camera that never delivers.
    let clock = ManualClock::new(0);
    let bufs = buffers(1, 1);
    let left = FakeCamera::periodic("l", yuyv_mode(), clock.clone(), &bufs, 200, 0, 10 * MS);
    let mut right = FakeCamera::new("silent", yuyv_mode(), clock.clone());
    right.push(FakeEvent::Unplug { t_ns: 3600 * START });
    let config = PairingConfig {
        stall_ns: 500 * MS,
        ..PairingConfig::default()
    };
    let mut source = LiveSource::new(vec![left, right], clock.clone(), config).unwrap();
    let mut set = FrameSet::new(2);

    // When sets are read until it fails.
    let err = loop {
        match source.next_set(&mut set) {
            Ok(true) => assert!(set.slots[1].frame.is_none()),
            Ok(false) => panic!("source ended"),
            Err(e) => break e,
        }
    };

    // Then the error is a stall of that camera, soon after the allowed 500 ms.
    assert!(
        matches!(&err, CaptureError::Stalled { device, .. } if device == "silent"),
        "{err:?}"
    );
    assert!(clock.now_ns() < 600 * MS, "{}", clock.now_ns());
}

#[test]
fn yuyv_frames_pass_through_unchanged() {
    // Given one YUYV camera playing back three seeded buffers.
    let clock = ManualClock::new(0);
    let bufs = buffers(11, 3);
    let cam = FakeCamera::periodic("yuyv", yuyv_mode(), clock.clone(), &bufs, 3, 0, 5 * MS);
    let mut source = LiveSource::new(vec![cam], clock, PairingConfig::default()).unwrap();

    // When the sets are read, then each frame is the buffer, byte for byte, as YUYV.
    let sets = collect(&mut source);
    assert_eq!(sets.len(), 3);
    for (set, buf) in sets.iter().zip(&bufs) {
        let frame = set.slots[0].frame.as_ref().unwrap();
        assert_eq!(frame.format, PixelFormat::Yuyv);
        assert_eq!((frame.width, frame.height), (W, H));
        assert_eq!(frame.data.as_slice(), &buf[..]);
        assert_eq!(set.slots[0].raw, RawEncoding::None);
    }
}

#[test]
fn a_yuyv_buffer_of_the_wrong_size_is_a_missing_frame_not_a_crash() {
    let clock = ManualClock::new(0);
    let short: Arc<[u8]> = vec![0u8; 100].into();
    let cam = FakeCamera::periodic("yuyv", yuyv_mode(), clock.clone(), &[short], 2, 0, 5 * MS);
    let mut source = LiveSource::new(vec![cam], clock, PairingConfig::default()).unwrap();
    let sets = collect(&mut source);
    assert_eq!(sets.len(), 2);
    assert!(sets[0].slots[0].frame.is_none());
    assert_eq!(sets[0].slots[0].dropped_before, 1);
    assert_eq!(source.stats().cameras[0].corrupt, 2);
}

#[test]
fn frames_flagged_corrupt_by_the_driver_are_dropped_and_counted() {
    let clock = ManualClock::new(0);
    let bufs = buffers(5, 1);
    let mut cam = FakeCamera::new("c", yuyv_mode(), clock.clone());
    for seq in 0..3u64 {
        cam.push(FakeEvent::Frame(FakeFrame {
            seq,
            t_capture_ns: seq * T,
            t_available_ns: seq * T + MS,
            data: bufs[0].clone(),
            corrupt: seq == 1,
        }));
    }
    let mut source = LiveSource::new(vec![cam], clock, PairingConfig::default()).unwrap();
    let sets = collect(&mut source);
    assert_eq!(
        sets.iter().map(seqs).collect::<Vec<_>>(),
        vec![vec![Some(0)], vec![Some(2)]]
    );
    assert_eq!(sets[1].slots[0].dropped_before, 1);
    assert_eq!(source.stats().cameras[0].corrupt, 1);
}

#[test]
fn frame_rate_comes_from_capture_timestamps() {
    let clock = ManualClock::new(0);
    let mut source = stereo(&clock, 40, 5 * MS, |_| {});
    let _ = collect(&mut source);
    // 31 intervals of 1/30 s span the first full second: 31 frames / 1.0333 s = 30 FPS.
    for c in &source.stats().cameras {
        assert!((c.fps - 30.0).abs() < 1e-3, "{}", c.fps);
        assert_eq!((c.frames, c.paired), (40, 40));
    }
}

/// Seeded random scripts (jitter, offsets, drops, latencies): whatever happens, every set
/// stays within the window, no frame is used twice or out of order, and every frame the
/// cameras sent is either paired or counted (dropped + late + corrupt).
#[test]
fn random_scripts_keep_the_pairing_invariants() {
    for seed in 0..20u64 {
        let mut rng = Rng::new(1000 + seed);
        let clock = ManualClock::new(0);
        let buf = buffers(seed, 1);
        let n_cams = 2 + (seed % 3) as usize;
        let mut cams = Vec::new();
        let mut sent = vec![0u64; n_cams];
        // Sequence numbers skipped between a camera's first and last frame: the drops a
        // receiver can see.
        let mut visible_gaps = vec![0u64; n_cams];
        for c in 0..n_cams {
            let mut seqs_sent = Vec::new();
            let mut cam = FakeCamera::new(&format!("cam{c}"), yuyv_mode(), clock.clone());
            let offset = (rng.uniform() * T as f64) as TimeNs;
            let mut t_avail_prev = 0;
            for seq in 0..60u64 {
                if rng.uniform() < 0.05 {
                    continue; // dropped by the driver
                }
                let jitter = (rng.uniform() * 2.0 * MS as f64) as TimeNs;
                let t_capture_ns = START + offset + seq * T + jitter;
                let latency = if rng.uniform() < 0.05 {
                    150 * MS
                } else {
                    (5.0 * MS as f64 + rng.uniform() * 20.0 * MS as f64) as TimeNs
                };
                let t_available_ns = (t_capture_ns + latency).max(t_avail_prev);
                t_avail_prev = t_available_ns;
                cam.push(FakeEvent::Frame(FakeFrame {
                    seq,
                    t_capture_ns,
                    t_available_ns,
                    data: buf[0].clone(),
                    corrupt: false,
                }));
                sent[c] += 1;
                seqs_sent.push(seq);
            }
            if let (Some(first), Some(last)) = (seqs_sent.first(), seqs_sent.last()) {
                visible_gaps[c] = last - first + 1 - seqs_sent.len() as u64;
            }
            cams.push(cam);
        }
        let mut source = LiveSource::new(cams, clock.clone(), PairingConfig::default()).unwrap();
        let window = source.window_ns();
        let sets = collect(&mut source);
        let mut last_t_available = vec![0; n_cams];
        for set in &sets {
            assert!(set.skew_ns() <= window, "seed {seed}");
            for (c, slot) in set.slots.iter().enumerate() {
                if let (Some(t), Some(f)) = (slot.t_available_ns, slot.frame.as_ref()) {
                    // Each camera's frames become available in order, after capture.
                    assert!(t >= last_t_available[c] && t >= f.t_ns, "seed {seed}");
                    last_t_available[c] = t;
                }
            }
        }
        let stats = source.stats();
        for c in 0..n_cams {
            let used: Vec<u64> = sets.iter().filter_map(|s| seqs(s)[c]).collect();
            assert!(used.windows(2).all(|w| w[0] < w[1]), "seed {seed} cam {c}");
            let cs = &stats.cameras[c];
            assert_eq!(cs.frames, sent[c], "seed {seed} cam {c}");
            assert_eq!(cs.paired, used.len() as u64, "seed {seed} cam {c}");
            // Frames taken in but never paired are the late ones (no frame is left queued
            // at the end of the script).
            assert_eq!(cs.paired + cs.late, cs.frames, "seed {seed} cam {c}");
            assert_eq!(cs.dropped, visible_gaps[c], "seed {seed} cam {c}");
        }
    }
}

#[test]
fn manual_exposure_sets_the_papers_controls() {
    let clock = ManualClock::new(0);
    let mut cam = FakeCamera::new("/dev/fake0", yuyv_mode(), clock);
    // 2 ms exposure = 20 units of 100 µs.
    let units = set_manual_exposure(&mut cam, 0.002, Some(10)).unwrap();
    assert_eq!(units, 20);
    assert_eq!(cam.control_value(ControlId::EXPOSURE_AUTO), Some(1));
    assert_eq!(cam.control_value(ControlId::EXPOSURE_ABSOLUTE), Some(20));
    assert_eq!(
        cam.control_value(ControlId::EXPOSURE_AUTO_PRIORITY),
        Some(0)
    );
    assert_eq!(cam.control_value(ControlId::GAIN), Some(10));

    let err = set_manual_exposure(&mut cam, 0.002, Some(1000)).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("/dev/fake0") && text.contains("Gain") && text.contains("0..=255"),
        "{text}"
    );
    let err = cam.set_control(ControlId(0x1234), 1).unwrap_err();
    assert!(
        matches!(err, CaptureError::UnsupportedControl { .. }),
        "{err}"
    );
}

#[test]
fn a_fixed_white_balance_turns_the_auto_balance_off() {
    // Given a camera whose auto white balance has settled on 5230 K,
    let clock = ManualClock::new(0);
    let mut cam = FakeCamera::new("/dev/fake0", yuyv_mode(), clock.clone());
    assert!(auto_control_on(&cam, ControlId::AUTO_WHITE_BALANCE));
    // when a temperature is given, it is set with the auto balance off;
    assert_eq!(
        set_manual_white_balance(&mut cam, Fixed::Value(4000)).unwrap(),
        4000
    );
    assert_eq!(cam.control_value(ControlId::AUTO_WHITE_BALANCE), Some(0));
    assert_eq!(
        cam.control_value(ControlId::WHITE_BALANCE_TEMPERATURE),
        Some(4000)
    );
    assert!(!auto_control_on(&cam, ControlId::AUTO_WHITE_BALANCE));
    // when locked, the temperature it was using is kept (and said).
    let mut cam = FakeCamera::new("/dev/fake1", yuyv_mode(), clock.clone());
    assert_eq!(
        set_manual_white_balance(&mut cam, Fixed::Lock).unwrap(),
        5230
    );
    assert_eq!(cam.control_value(ControlId::AUTO_WHITE_BALANCE), Some(0));
    assert_eq!(
        cam.control_value(ControlId::WHITE_BALANCE_TEMPERATURE),
        Some(5230)
    );
    // A temperature outside the control's range names the device, the control and the
    // range, and changes nothing.
    let mut cam = FakeCamera::new("/dev/fake2", yuyv_mode(), clock.clone());
    let text = set_manual_white_balance(&mut cam, Fixed::Value(9000))
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("/dev/fake2")
            && text.contains("White Balance Temperature")
            && text.contains("2800..=6500"),
        "{text}"
    );
    assert_eq!(cam.control_value(ControlId::AUTO_WHITE_BALANCE), Some(1));
    // A camera with no temperature control says which control it lacks; one that cannot
    // report its temperature cannot be locked, and is told to give one.
    let no_wb: Vec<_> = cam
        .controls()
        .unwrap()
        .into_iter()
        .filter(|c| c.id != ControlId::WHITE_BALANCE_TEMPERATURE)
        .collect();
    let mut bare = FakeCamera::new("/dev/fake3", yuyv_mode(), clock.clone()).with_controls(no_wb);
    let err = set_manual_white_balance(&mut bare, Fixed::Value(4000)).unwrap_err();
    assert!(
        matches!(err, CaptureError::UnsupportedControl { .. })
            && err.to_string().contains("white_balance_temperature"),
        "{err}"
    );
    let silent: Vec<_> = cam
        .controls()
        .unwrap()
        .into_iter()
        .map(|mut c| {
            if c.id == ControlId::WHITE_BALANCE_TEMPERATURE {
                c.value = None;
            }
            c
        })
        .collect();
    let mut silent = FakeCamera::new("/dev/fake4", yuyv_mode(), clock).with_controls(silent);
    let text = set_manual_white_balance(&mut silent, Fixed::Lock)
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("/dev/fake4") && text.contains("give a value"),
        "{text}"
    );
    assert_eq!(silent.control_value(ControlId::AUTO_WHITE_BALANCE), Some(1));
}

#[test]
fn a_fixed_focus_turns_the_auto_focus_off() {
    // Given a camera whose auto focus settled at 35,
    let clock = ManualClock::new(0);
    let mut cam = FakeCamera::new("/dev/fake0", yuyv_mode(), clock.clone());
    assert!(auto_control_on(&cam, ControlId::FOCUS_AUTO));
    // locking keeps it with the auto focus off; a value sets it; an off-step or
    // out-of-range one is refused naming the control and its range.
    assert_eq!(set_manual_focus(&mut cam, Fixed::Lock).unwrap(), 35);
    assert_eq!(cam.control_value(ControlId::FOCUS_AUTO), Some(0));
    assert!(!auto_control_on(&cam, ControlId::FOCUS_AUTO));
    assert_eq!(set_manual_focus(&mut cam, Fixed::Value(0)).unwrap(), 0);
    assert_eq!(cam.control_value(ControlId::FOCUS_ABSOLUTE), Some(0));
    for bad in [7, 255] {
        let text = set_manual_focus(&mut cam, Fixed::Value(bad))
            .unwrap_err()
            .to_string();
        assert!(
            text.contains("Focus, Absolute") && text.contains("0..=250") && text.contains("step 5"),
            "{text}"
        );
    }
    assert_eq!(cam.control_value(ControlId::FOCUS_ABSOLUTE), Some(0));
    // The white balance is another control: untouched.
    assert_eq!(cam.control_value(ControlId::AUTO_WHITE_BALANCE), Some(1));
}

#[test]
fn choosing_a_mode_prefers_mjpeg_and_an_unsupported_one_lists_what_there_is() {
    let yuyv30 = yuyv_mode();
    let mjpeg = |fps| Mode {
        format: CaptureFormat::Mjpeg,
        width: W,
        height: H,
        interval: Interval::from_fps(fps),
    };
    let modes = vec![yuyv30, mjpeg(15), mjpeg(30)];
    assert_eq!(
        choose_mode("c", &modes, None, W, H, None).unwrap(),
        mjpeg(30)
    );
    assert_eq!(
        choose_mode("c", &modes, None, W, H, Some(14.0)).unwrap(),
        mjpeg(15)
    );
    assert_eq!(
        choose_mode("c", &modes, Some(CaptureFormat::Yuyv), W, H, None).unwrap(),
        yuyv30
    );
    let err = choose_mode("/dev/video4", &modes, None, 1920, 1080, None).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("/dev/video4"), "{text}");
    assert!(text.contains("1920x1080"), "{text}");
    assert!(text.contains("MJPEG 64x48 @ 15 fps"), "{text}");

    let mut cam = FakeCamera::new("c", yuyv30, ManualClock::new(0)).with_modes(modes);
    cam.set_mode(&mjpeg(15)).unwrap();
    assert_eq!(cam.mode(), mjpeg(15));
    let bad = Mode {
        width: 1,
        ..mjpeg(15)
    };
    assert!(matches!(
        cam.set_mode(&bad),
        Err(CaptureError::UnsupportedMode { .. })
    ));
}

#[test]
fn a_source_needs_cameras() {
    let none: Vec<FakeCamera> = Vec::new();
    let err = LiveSource::new(none, ManualClock::new(0), PairingConfig::default()).unwrap_err();
    assert!(matches!(err, CaptureError::Setup(_)));
}

#[test]
fn boxed_cameras_and_clocks_make_a_source_too() {
    let clock = ManualClock::new(0);
    let bufs = buffers(9, 1);
    let cam: Box<dyn Camera> = Box::new(FakeCamera::periodic(
        "boxed",
        yuyv_mode(),
        clock.clone(),
        &bufs,
        2,
        0,
        MS,
    ));
    let boxed_clock: Box<dyn Clock> = Box::new(clock);
    let mut source = LiveSource::new(vec![cam], boxed_clock, PairingConfig::default()).unwrap();
    let mut set = FrameSet::new(1);
    assert!(source.next_set(&mut set).unwrap());
    assert!(source.next_set(&mut set).unwrap());
    assert!(!source.next_set(&mut set).unwrap());
}
