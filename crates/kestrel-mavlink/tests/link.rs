#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The sink against scripted peers: time sync with a known offset and round trip, lost
//! tracking, world resets, UDP on loopback, bad URLs, garbage on the link.

mod common;

use common::*;
use kestrel_mavlink::messages::{Message, Timesync};
use kestrel_mavlink::wire::{FrameHeader, Parsed, Parser, crc_extra, pack_v2};
use kestrel_mavlink::{
    Datagram, LinkUrl, MavlinkConfig, MavlinkError, MavlinkSink, TimeBase, UdpLink,
};
use kestrel_pipeline::Sink;
use kestrel_track::{FrameOfReference, WorldFrame};
use kestrel_types::FrameSet;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

fn frame(msg: &Message, seq: u8) -> Vec<u8> {
    let mut out = Vec::new();
    pack_v2(
        &mut out,
        FrameHeader {
            seq,
            system_id: 1,
            component_id: 1,
            msg_id: msg.id(),
        },
        crc_extra(msg.id()).unwrap(),
        &msg.payload(),
    );
    out
}

/// A small deterministic generator (SplitMix64) for jitter and garbage.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn pose(x: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, 0.0, -1.0), UnitQuaternion::identity())
}

/// Given a vehicle whose clock runs `OFFSET` ahead of ours, legs of 2 ms ± up to 200 µs
/// each (seeded) and every fifth reply delayed 40 ms on the way up only, when the sink
/// runs 20 s of sets at 10 Hz, then the offset estimate is within 100 µs of the truth.
///
/// Tolerance: a sample's offset error is half the difference of its two legs; the
/// inliers' legs differ by at most 200 µs, so each inlier — and their median — is within
/// 100 µs. The delayed replies (round trip ≈ 44 ms > 1.5 × the ≈ 4.2 ms median) are
/// left out; with them the error would be 20 ms.
#[test]
fn timesync_estimates_a_known_offset_and_round_trip() {
    const OFFSET: i64 = 3_600_000_000_123; // vehicle − ours, ns
    let link = MemLink::default();
    let clock = ManualClock::default();
    let config = MavlinkConfig {
        time_base: TimeBase::VehicleOnceSynced,
        ..MavlinkConfig::default()
    };
    let mut sink = MavlinkSink::new(link.clone(), clock.clone(), config);
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    let set = FrameSet::new(2);
    let mut rng = Rng(7);
    let mut replies = 0;
    for k in 0..200u64 {
        let t_ns = 10_000_000_000 + k * 100_000_000;
        clock.0.set(t_ns + 5_000_000); // the set is processed 5 ms after capture
        sink.on_set(&set, &with_pose(k, t_ns, pose(0.0), 0.001), &ctx(&world))
            .unwrap();
        for (_, m) in link.take_frames() {
            let Message::Timesync(req) = m else { continue };
            assert_eq!(req.tc1, 0);
            let up = 2_000_000
                + rng.below(200_001) as i64
                + if replies % 5 == 4 { 40_000_000 } else { 0 };
            let down = 2_000_000 + rng.below(200_001) as i64;
            replies += 1;
            assert_eq!(
                (req.target_system, req.target_component),
                (0, 0),
                "broadcast"
            );
            let reply = Message::Timesync(Timesync {
                tc1: req.ts1 + up + OFFSET,
                ts1: req.ts1,
                target_system: 1,
                target_component: 197,
            });
            clock.0.set((req.ts1 + up + down) as u64);
            link.inbox.borrow_mut().push_back(frame(&reply, 0));
            sink.poll();
        }
    }
    assert_eq!(replies, 20, "one request a second of capture time");
    let e = sink.timesync().unwrap();
    assert!(e.converged);
    assert!(
        (e.offset_ns - OFFSET).abs() <= 100_000,
        "offset error {} ns",
        e.offset_ns - OFFSET
    );
    // Round trip: inliers are 4.0–4.4 ms.
    assert!(
        (4_000_000..=4_400_000).contains(&e.rtt_ns),
        "rtt {} ns",
        e.rtt_ns
    );
    // Converged, time_usec is on the vehicle's clock.
    let t_ns = 40_000_000_000u64;
    sink.on_set(&set, &with_pose(999, t_ns, pose(0.0), 0.001), &ctx(&world))
        .unwrap();
    let want = (t_ns as i64 + e.offset_ns) as u64 / 1000;
    assert_eq!(sink.last_time_usec(), Some(want));
}

#[test]
fn timesync_before_convergence_and_by_default_stamps_our_capture_time() {
    let link = MemLink::default();
    let mut sink = MavlinkSink::new(
        link.clone(),
        ManualClock::default(),
        MavlinkConfig::default(),
    );
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    sink.on_set(
        &FrameSet::new(2),
        &with_pose(0, 1_234_567_891, pose(0.0), 0.0),
        &ctx(&world),
    )
    .unwrap();
    assert_eq!(sink.last_time_usec(), Some(1_234_567));
    // A reply to nobody's request is ignored.
    let stray = Timesync {
        tc1: 5,
        ts1: 42,
        target_system: 0,
        target_component: 0,
    };
    link.inbox
        .borrow_mut()
        .push_back(frame(&Message::Timesync(stray), 0));
    sink.poll();
    assert!(sink.timesync().is_none());
    // Our request went out at clock 0 (ts1 = 0): a reply to it targeted at another
    // component is not ours; one targeted at us (1, 197) is.
    let mut reply = Timesync {
        tc1: 5,
        ts1: 0,
        target_system: 1,
        target_component: 190,
    };
    link.inbox
        .borrow_mut()
        .push_back(frame(&Message::Timesync(reply), 0));
    sink.poll();
    assert!(sink.timesync().is_none());
    reply.target_component = 197;
    link.inbox
        .borrow_mut()
        .push_back(frame(&Message::Timesync(reply), 0));
    sink.poll();
    let e = sink.timesync().unwrap();
    assert_eq!((e.offset_ns, e.rtt_ns, e.converged), (5, 0, false));
}

#[test]
fn lost_tracking_sends_quality_minus_one_and_nothing_else() {
    let link = MemLink::default();
    let mut sink = MavlinkSink::new(
        link.clone(),
        ManualClock::default(),
        MavlinkConfig::default(),
    );
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    let set = FrameSet::new(2);
    sink.on_set(&set, &with_pose(0, 0, pose(0.0), 0.001), &ctx(&world))
        .unwrap();
    link.take_frames();
    // Given tracking lost (within the heartbeat period), then one ODOMETRY with quality −1.
    sink.on_set(&set, &lost(1, 50_000_000), &ctx(&world))
        .unwrap();
    let sent = link.take_frames();
    assert_eq!(sent.len(), 1);
    let Message::Odometry(o) = &sent[0].1 else {
        panic!("{:?}", sent[0].1)
    };
    assert_eq!(o.quality, -1);
    assert!(o.x.is_nan() && o.q[0].is_nan() && o.pose_covariance[0].is_nan());
    assert_eq!(sink.stats().lost, 1);
    // A set with no frame at all has no capture time: nothing is sent.
    let mut none = lost(2, 0);
    none.t_capture_ns = None;
    sink.on_set(&set, &none, &ctx(&world)).unwrap();
    assert!(link.take_frames().is_empty());
}

#[test]
fn reset_counter_increments_when_the_world_origin_changes() {
    let link = MemLink::default();
    let mut sink = MavlinkSink::new(
        link.clone(),
        ManualClock::default(),
        MavlinkConfig::default(),
    );
    let set = FrameSet::new(2);
    let first = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    let moved = WorldFrame::new(FrameOfReference::World, Some(pose(0.5)));
    let counters = |link: &MemLink| -> Vec<u8> {
        link.take_frames()
            .into_iter()
            .filter_map(|(_, m)| match m {
                Message::Odometry(o) => Some(o.reset_counter),
                _ => None,
            })
            .collect()
    };
    sink.on_set(&set, &with_pose(0, 0, pose(0.0), 0.001), &ctx(&first))
        .unwrap();
    sink.on_set(
        &set,
        &with_pose(1, 66_000_000, pose(0.01), 0.001),
        &ctx(&first),
    )
    .unwrap();
    assert_eq!(counters(&link), [0, 0]);
    // Given a new origin, then the counter goes up and no velocity spans the jump.
    sink.on_set(
        &set,
        &with_pose(2, 133_000_000, pose(0.02), 0.001),
        &ctx(&moved),
    )
    .unwrap();
    let sent = link.take_frames();
    let Message::Odometry(o) = &sent.last().unwrap().1 else {
        panic!()
    };
    assert_eq!(o.reset_counter, 1);
    assert!(o.vx.is_nan());
    // An explicit reset (the CLI's) too.
    sink.reset_world();
    sink.on_set(
        &set,
        &with_pose(3, 200_000_000, pose(0.03), 0.001),
        &ctx(&moved),
    )
    .unwrap();
    assert_eq!(counters(&link), [2]);
    assert_eq!(sink.stats().resets, 2);
}

#[test]
fn heartbeats_at_one_hertz_of_capture_time() {
    let link = MemLink::default();
    let mut sink = MavlinkSink::new(
        link.clone(),
        ManualClock::default(),
        MavlinkConfig::default(),
    );
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    for k in 0..46u64 {
        // 15 Hz for 3 s.
        let t_ns = k * 66_666_667;
        sink.on_set(
            &FrameSet::new(2),
            &with_pose(k, t_ns, pose(0.0), 0.001),
            &ctx(&world),
        )
        .unwrap();
    }
    let beats = link
        .take_frames()
        .iter()
        .filter(|(_, m)| matches!(m, Message::Heartbeat(_)))
        .count();
    // At 0, ≥ 1 s, ≥ 2 s (frame 30 at 2.000 s), ≥ 3 s (frame 45 at 3.000 s).
    assert_eq!(beats, 4);
    assert_eq!(sink.stats().heartbeats, 4);
}

#[test]
fn udp_loopback_round_trip() {
    // Given a "vehicle" socket on loopback and the sink sending to it (udpout).
    let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    vehicle
        .set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    let url = LinkUrl::parse(&format!("udpout:{}", vehicle.local_addr().unwrap())).unwrap();
    let link = kestrel_mavlink::open(&url).unwrap();
    let clock = ManualClock::default();
    clock.0.set(77);
    let mut sink = MavlinkSink::new(link, clock, MavlinkConfig::default());
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    sink.on_set(
        &FrameSet::new(2),
        &with_pose(0, 0, pose(1.0), 0.001),
        &ctx(&world),
    )
    .unwrap();
    // Then it gets heartbeat, time sync request and odometry, one datagram each.
    let mut parser = Parser::new();
    let mut ids = Vec::new();
    let mut from = None;
    let mut buf = [0u8; 2048];
    while ids.len() < 3 {
        let (n, addr) = vehicle.recv_from(&mut buf).unwrap();
        from = Some(addr);
        parser.push_datagram(&buf[..n], &mut |p| {
            if let Parsed::Frame(f) = p {
                ids.push(f.header.msg_id);
            }
        });
    }
    assert_eq!(ids, [0, 111, 331]);
    // When the vehicle answers its source address with a heartbeat and a time request…
    let hb = Message::Heartbeat(kestrel_mavlink::messages::Heartbeat {
        mav_type: 2,
        autopilot: 3,
        base_mode: 1,
        custom_mode: 5,
        system_status: 4,
        mavlink_version: 3,
    });
    let mut reply = frame(&hb, 0);
    let request = Timesync {
        tc1: 0,
        ts1: 99,
        target_system: 0,
        target_component: 0,
    };
    reply.extend(frame(&Message::Timesync(request), 1));
    vehicle.send_to(&reply, from.unwrap()).unwrap();
    // …then the sink reads both (loopback delivers at send; a bounded wait guards only
    // against a slow machine) and answers the time request.
    for _ in 0..10_000 {
        sink.poll();
        if sink.status().heartbeat.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    assert_eq!(sink.status().heartbeat.unwrap().mode(), "LOITER");
    let (n, _) = vehicle.recv_from(&mut buf).unwrap();
    let mut got = None;
    parser.push_datagram(&buf[..n], &mut |p| {
        if let Parsed::Frame(f) = p {
            got = Message::decode(&f);
        }
    });
    // The reply is targeted at the requester (system 1, component 1).
    let want = Timesync {
        tc1: 77,
        ts1: 99,
        target_system: 1,
        target_component: 1,
    };
    assert_eq!(got, Some(Message::Timesync(want)));
}

#[test]
fn udpin_answers_the_last_sender_and_drops_before_one() {
    let mut link = UdpLink::udpin("127.0.0.1:0".parse().unwrap()).unwrap();
    let port = link.local_addr().unwrap();
    // Nobody has called: a send is dropped, not an error.
    assert!(!link.send(b"x").unwrap());
    let peer = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    peer.send_to(b"hello", port).unwrap();
    let mut buf = [0u8; 64];
    let mut n = None;
    for _ in 0..10_000 {
        n = link.recv(&mut buf).unwrap();
        if n.is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    assert_eq!(n, Some(5));
    assert_eq!(link.peer(), Some(peer.local_addr().unwrap()));
    assert!(link.send(b"back").unwrap());
    let (m, _) = peer.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..m], b"back");
    // The port in use: a clear bind error.
    let err = UdpLink::udpin(port).unwrap_err();
    assert!(matches!(err, MavlinkError::Io { .. }));
    assert!(err.to_string().contains("bind 127.0.0.1:"), "{err}");
}

#[test]
fn urls_parse_or_say_what_is_wrong() {
    assert_eq!(
        LinkUrl::parse("udpout:127.0.0.1:14540").unwrap(),
        LinkUrl::UdpOut("127.0.0.1:14540".parse().unwrap())
    );
    assert_eq!(
        LinkUrl::parse("udpin:[::1]:14550").unwrap(),
        LinkUrl::UdpIn("[::1]:14550".parse().unwrap())
    );
    assert_eq!(
        LinkUrl::parse("serial:/dev/ttyUSB0:921600").unwrap(),
        LinkUrl::Serial {
            device: "/dev/ttyUSB0".to_string(),
            baud: 921600
        }
    );
    for (url, says) in [
        ("udp:1.2.3.4:5", "unknown scheme \"udp\""),
        ("udpout:127.0.0.1", "expected HOST:PORT"),
        ("udpout:127.0.0.1:99999", "not a number 0–65535"),
        ("udpout:127.0.0.1:0", "other than 0"),
        ("udpin::14550", "host is empty"),
        ("serial:/dev/ttyUSB0:fast", "baud rate \"fast\""),
        ("14550", "expected udpout:HOST:PORT"),
    ] {
        let err = LinkUrl::parse(url).unwrap_err().to_string();
        assert!(err.contains(says), "{url}: {err}");
        assert!(err.contains(url), "{url}: the message names the URL: {err}");
    }
    // A serial device that is not there: an error naming it (no panic, no silent link).
    let err = kestrel_mavlink::open(&LinkUrl::parse("serial:/dev/kestrel-missing:921600").unwrap())
        .unwrap_err();
    assert!(matches!(err, MavlinkError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("/dev/kestrel-missing"), "{err}");
}

/// Given seeded garbage between valid frames, fed to the stream parser in random
/// chunks, then every valid frame comes out, in order, and nothing panics.
#[test]
fn garbage_between_frames_is_skipped() {
    let mut rng = Rng(11);
    let mut stream = Vec::new();
    let mut want = Vec::new();
    for k in 0..200u32 {
        let n = rng.below(40) as usize;
        for _ in 0..n {
            // Start bytes are likelier than chance, to exercise false starts.
            let b = if rng.below(8) == 0 {
                0xFD
            } else {
                rng.below(256) as u8
            };
            stream.push(b);
        }
        let msg = Message::Timesync(Timesync {
            tc1: k as i64,
            ts1: -(k as i64),
            target_system: k as u8,
            target_component: 3,
        });
        stream.extend(frame(&msg, k as u8));
        want.push(msg);
    }
    // A false start waits for up to one frame's length of bytes (a stream goes on; here
    // the line stays idle-low after the last frame).
    stream.extend([0u8; 300]);
    let mut parser = Parser::new();
    let mut got = Vec::new();
    let mut pos = 0;
    while pos < stream.len() {
        let n = (1 + rng.below(64) as usize).min(stream.len() - pos);
        parser.push(&stream[pos..pos + n], &mut |p| {
            if let Parsed::Frame(f) = p {
                got.push(Message::decode(&f).unwrap());
            }
        });
        pos += n;
    }
    // A valid frame can only be lost to a false start whose CRC matched by chance
    // (2⁻¹⁶ per false start): with this seed none is.
    assert_eq!(got, want);
    assert!(parser.counts().garbage_bytes > 0);
}

/// CRC-16/MCRF4XX's catalogue check value: "123456789" → 0x6F91.
#[test]
fn crc_matches_the_catalogue_check_value() {
    assert_eq!(
        kestrel_mavlink::wire::crc_accumulate(0xFFFF, b"123456789"),
        0x6F91
    );
}

/// Given the pipeline's latency in the context (1 ms) and a clock that advances 20 µs at
/// every reading, then the sink reports their sum: the first set reads it three times
/// (entry, the time-sync request, after the send: 40 µs), the second twice (20 µs).
#[test]
fn latency_adds_the_sinks_own_time() {
    struct Ticking(u64);
    impl kestrel_mavlink::Clock for Ticking {
        fn now_ns(&mut self) -> u64 {
            self.0 += 20_000;
            self.0
        }
    }
    let mut sink = MavlinkSink::new(MemLink::default(), Ticking(0), MavlinkConfig::default());
    let world = WorldFrame::new(FrameOfReference::World, Some(Isometry3::identity()));
    let mut c = ctx(&world);
    c.latency_ns = Some(1_000_000);
    sink.on_set(&FrameSet::new(2), &with_pose(0, 0, pose(0.0), 0.001), &c)
        .unwrap();
    sink.on_set(
        &FrameSet::new(2),
        &with_pose(1, 66_000_000, pose(0.0), 0.001),
        &c,
    )
    .unwrap();
    let l = sink.latency().unwrap();
    assert!((l.median_ms - 1.02).abs() < 1e-9, "{l:?}");
    assert!((l.max_ms - 1.04).abs() < 1e-9, "{l:?}");
}

#[test]
fn the_vehicle_log_keeps_what_the_vehicle_sent_until_taken_and_counts_what_overflows() {
    use kestrel_mavlink::messages::Attitude;
    use kestrel_mavlink::{VEHICLE_LOG_CAP, VehicleMessage};
    // Given a sink keeping the vehicle's messages, and the vehicle's ATTITUDE arriving at
    // t = 5 ms,
    let link = MemLink::default();
    let clock = ManualClock::default();
    let mut sink =
        MavlinkSink::new(link.clone(), clock.clone(), MavlinkConfig::default()).with_vehicle_log();
    let att = Attitude {
        time_boot_ms: 42,
        roll: 0.1,
        pitch: -0.2,
        yaw: 1.5,
        rollspeed: 0.0,
        pitchspeed: 0.0,
        yawspeed: 0.0,
    };
    clock.0.set(5_000_000);
    link.inbox
        .borrow_mut()
        .push_back(frame(&Message::Attitude(att), 0));
    // when the link is read and the log taken, then it holds that message, stamped with
    // the sink's clock and its sender, and a second take is empty;
    sink.poll();
    let log = sink.take_vehicle_log();
    assert_eq!(
        log,
        vec![VehicleMessage {
            t_ns: 5_000_000,
            system_id: 1,
            component_id: 1,
            message: Message::Attitude(att),
        }]
    );
    assert!(sink.take_vehicle_log().is_empty());
    // when more than the cap arrive before a take, the cap is kept and the rest counted.
    for k in 0..VEHICLE_LOG_CAP + 3 {
        link.inbox
            .borrow_mut()
            .push_back(frame(&Message::Attitude(att), k as u8));
    }
    sink.poll();
    assert_eq!(sink.take_vehicle_log().len(), VEHICLE_LOG_CAP);
    let stats = sink.stats();
    assert_eq!(stats.logged, VEHICLE_LOG_CAP as u64 + 1);
    assert_eq!(stats.log_dropped, 3);
    // Without the log nothing is kept.
    let mut plain = MavlinkSink::new(link.clone(), clock, MavlinkConfig::default());
    link.inbox
        .borrow_mut()
        .push_back(frame(&Message::Attitude(att), 0));
    plain.poll();
    assert!(plain.take_vehicle_log().is_empty());
}

/// A UDP port on 127.0.0.1 that nothing listens on (bound, read and released).
fn free_port() -> u16 {
    let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap().port()
}

fn recv_within(socket: &std::net::UdpSocket, timeout_ms: u64) -> Option<Vec<u8>> {
    socket
        .set_read_timeout(Some(std::time::Duration::from_millis(timeout_ms)))
        .unwrap();
    let mut buf = [0u8; 512];
    socket
        .recv_from(&mut buf)
        .ok()
        .map(|(n, _)| buf[..n].to_vec())
}

#[test]
fn udpout_reaches_a_vehicle_that_starts_listening_later() {
    // Given udpout to a port nobody listens on yet, when messages are sent (the kernel
    // reports the refusals back), then none is an error and the socket is not reopened
    // (nothing is wrong with it); when the vehicle then binds the port, the next message
    // reaches it: there is nothing to reconnect.
    let port = free_port();
    let mut link = UdpLink::udpout(format!("127.0.0.1:{port}").parse().unwrap()).unwrap();
    for _ in 0..5 {
        link.send(b"early").unwrap();
        let mut buf = [0u8; 64];
        assert_eq!(link.recv(&mut buf).unwrap(), None);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!((link.reopened(), link.failures()), (0, 0));
    let vehicle = std::net::UdpSocket::bind(("127.0.0.1", port)).unwrap();
    assert!(link.send(b"hello").unwrap());
    assert_eq!(recv_within(&vehicle, 1000).as_deref(), Some(&b"hello"[..]));
}

#[test]
fn udpin_follows_a_vehicle_that_comes_back_on_another_port() {
    // Given udpin answering a vehicle on port A, when the vehicle restarts and sends from
    // port B, then the answers go to B and no longer to A.
    let mut link = UdpLink::udpin("127.0.0.1:0".parse().unwrap()).unwrap();
    let ours = link.local_addr().unwrap();
    let mut buf = [0u8; 64];
    let a = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    a.send_to(b"hb from a", ours).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(link.recv(&mut buf).unwrap(), Some(9));
    assert!(link.send(b"to a").unwrap());
    assert_eq!(recv_within(&a, 1000).as_deref(), Some(&b"to a"[..]));
    let b = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    b.send_to(b"hb from b", ours).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert_eq!(link.recv(&mut buf).unwrap(), Some(9));
    assert_eq!(link.peer(), Some(b.local_addr().unwrap()));
    assert!(link.send(b"to b").unwrap());
    assert_eq!(recv_within(&b, 1000).as_deref(), Some(&b"to b"[..]));
    assert_eq!(recv_within(&a, 100), None);
}

#[test]
fn a_socket_that_fails_is_reopened_at_most_once_a_second() {
    // Given udpout to the broadcast address without SO_BROADCAST (Linux refuses every
    // send with EACCES: an error the socket does not recover from, like an address that
    // vanished), when messages are sent for 1.5 s, then every one is a drop, not an
    // error; the socket is closed after the first failure and reopened once a second at
    // most (one reopen in 1.5 s).
    let mut link = UdpLink::udpout("255.255.255.255:9".parse().unwrap()).unwrap();
    let start = std::time::Instant::now();
    let mut sent = 0;
    while start.elapsed() < std::time::Duration::from_millis(1500) {
        assert!(!link.send(b"x").unwrap());
        sent += 1;
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(sent > 1, "{sent}");
    assert_eq!(link.reopened(), 1);
    // The first failure and the one right after the reopen.
    assert_eq!(link.failures(), 2);
}
