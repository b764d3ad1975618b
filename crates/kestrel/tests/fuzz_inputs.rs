//! Mutation fuzz of what a user hands Kestrel: rig and body files and frame PNGs.
//! Every mutated input must give a clean error or a result — never a panic, never an
//! allocation sized by an absurd value (issue 13: a rig with `fx = 1e9` aborted the
//! process allocating 62 PB, `fx = 1e12` panicked with "capacity overflow").
//!
//! Seeded: the same mutations every run. Each mutated rig/body that parses is built into
//! a tracker and run on two frames of its cameras' size (when that size is small enough
//! to allocate in a test); each mutated PNG that decodes is tracked.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/cli.rs"]
mod cli;

use kestrel_track::{Tracker, TrackerConfig};
use kestrel_types::rng::Rng;
use kestrel_types::{Frame, ImageView, PixelFormat, Rig};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Values that broke or could break size computations: zero, negative, huge, tiny,
/// non-finite, integer limits.
const NASTY: [&str; 24] = [
    "0",
    "-1",
    "1e9",
    "1e12",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "4294967295",
    "65536",
    "0.5",
    "1e-300",
    "18446744073709551615",
    "-0.0",
    "\"x\"",
    "[]", // plausible but wrong:
    "1e5",
    "2000",
    "0.001",
    "3",
    "255",
    "1",
    "16384",
    "0.2",
];

fn mutate(text: &str, rng: &mut Rng) -> String {
    let pick = |rng: &mut Rng, n: usize| (rng.next_u64() % n.max(1) as u64) as usize;
    let mut out = text.to_string();
    for _ in 0..1 + pick(rng, 2) {
        match pick(rng, 9) {
            // Replace one numeric token by a nasty value.
            0..=5 => {
                let spans: Vec<(usize, usize)> = numeric_spans(&out);
                if let Some(&(a, b)) = spans.get(pick(rng, spans.len())) {
                    out.replace_range(a..b, NASTY[pick(rng, NASTY.len())]);
                }
            }
            // Delete a line.
            6 => {
                let mut lines: Vec<&str> = out.lines().collect();
                if !lines.is_empty() {
                    lines.remove(pick(rng, lines.len()));
                }
                out = lines.join("\n");
            }
            // Duplicate a line.
            7 => {
                let mut lines: Vec<String> = out.lines().map(str::to_string).collect();
                if !lines.is_empty() {
                    let i = pick(rng, lines.len());
                    lines.insert(i, lines[i].clone());
                }
                out = lines.join("\n");
            }
            // Truncate.
            _ => {
                let cut = pick(rng, out.len());
                let mut cut = cut;
                while !out.is_char_boundary(cut) {
                    cut -= 1;
                }
                out.truncate(cut);
            }
        }
    }
    out
}

/// Byte spans of numbers in a TOML text (after `=` or inside arrays).
fn numeric_spans(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit() || b[i] == b'-')
            && i > 0
            && matches!(b[i - 1], b' ' | b'[' | b',' | b'=');
        if starts {
            let a = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b".-+".contains(&b[i])) {
                i += 1;
            }
            spans.push((a, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// A frame of camera `cam`'s size with a few coloured discs (so detection has work).
fn frame_for(rig: &Rig, cam: usize, colours: &[[u8; 3]]) -> Option<Frame> {
    let k = &rig.cameras[cam].intrinsics;
    if u64::from(k.width) * u64::from(k.height) > 2_000_000 {
        return None;
    }
    let (w, h) = (k.width as usize, k.height as usize);
    let mut data = vec![16u8; w * h * 3];
    for (i, c) in colours.iter().enumerate() {
        let (cu, cv, r) = (
            (i + 1) * w / (colours.len() + 1),
            h / 2,
            (w.min(h) / 12).max(1),
        );
        for v in cv.saturating_sub(r)..(cv + r).min(h) {
            for u in cu.saturating_sub(r)..(cu + r).min(w) {
                let (du, dv) = (u as i64 - cu as i64, v as i64 - cv as i64);
                if du * du + dv * dv <= (r * r) as i64 {
                    data[(v * w + u) * 3..][..3].copy_from_slice(c);
                }
            }
        }
    }
    Some(Frame {
        camera: cam,
        seq: 0,
        t_ns: 0,
        width: k.width,
        height: k.height,
        format: PixelFormat::Rgb8,
        data,
    })
}

/// Builds a tracker and runs two frame sets; panics only if Kestrel does. Returns
/// whether the input got as far as tracking.
fn exercise(rig_text: &str, body_text: &str) -> bool {
    let (Ok(rig), Ok(body)) = (
        kestrel_config::parse_rig(rig_text, "rig.toml"),
        kestrel_config::parse_body(body_text, "body.toml"),
    ) else {
        return false;
    };
    let Ok(mut tracker) = Tracker::new(&rig, &body, TrackerConfig::default()) else {
        return false;
    };
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    let frames: Vec<Option<Frame>> = (0..rig.cameras.len())
        .map(|c| frame_for(&rig, c, &colours))
        .collect();
    let views: Vec<Option<ImageView<'_>>> =
        frames.iter().map(|f| f.as_ref().map(Frame::view)).collect();
    for t_ns in [0, 33_000_000] {
        let _ = tracker.process(t_ns, &views);
    }
    true
}

/// A small rig (160×120, the paper's geometry) so each case runs in well under a
/// millisecond of detection.
fn small_rig_text() -> String {
    let text = std::fs::read_to_string(cli::root().join("configs/paper_rig.toml")).unwrap();
    text.replace("width = 640", "width = 160")
        .replace("height = 480", "height = 120")
        .replace("fx = 554.2562584220408", "fx = 138.5640646055102")
        .replace("fy = 554.2562584220408", "fy = 138.5640646055102")
        .replace("cx = 319.5", "cx = 79.5")
        .replace("cy = 239.5", "cy = 59.5")
}

#[test]
fn mutated_rig_and_body_files_never_crash() {
    let rig = small_rig_text();
    let body = std::fs::read_to_string(cli::root().join("configs/quad.toml")).unwrap();
    let mut rng = Rng::new(13);
    let mut failures = Vec::new();
    let mut tracked = 0;
    let cases = 6000;
    for case in 0..cases {
        let (r, b) = match case % 3 {
            0 => (mutate(&rig, &mut rng), body.clone()),
            1 => (rig.clone(), mutate(&body, &mut rng)),
            _ => (mutate(&rig, &mut rng), mutate(&body, &mut rng)),
        };
        match catch_unwind(AssertUnwindSafe(|| exercise(&r, &b))) {
            Ok(t) => tracked += usize::from(t),
            Err(_) => failures.push(format!("case {case}:\n--- rig\n{r}\n--- body\n{b}")),
        }
    }
    // Not vacuous: a good share of the mutants must still parse and be tracked (a
    // deleted comment line, a harmless value); otherwise the fuzz tests only the parser.
    assert!(
        tracked > cases / 20,
        "only {tracked} of {cases} mutants reached the tracker"
    );
    eprintln!("{tracked} of {cases} mutants reached the tracker");
    assert!(
        failures.is_empty(),
        "{} crash(es); first:\n{}",
        failures.len(),
        failures[0]
    );
}

#[test]
fn absurd_focal_lengths_are_refused_by_name_not_allocated() {
    let rig = small_rig_text();
    let body = std::fs::read_to_string(cli::root().join("configs/quad.toml")).unwrap();
    for fx in ["1e6", "1e9", "1e12", "1e300"] {
        let bad = rig.replacen("fx = 138.5640646055102", &format!("fx = {fx}"), 1);
        let err = kestrel_config::parse_rig(&bad, "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("fx") && err.contains("focal length"),
            "{fx}: {err}"
        );
    }
    // Large but possible (a 0.09° field of view): accepted, and the detector's buffers
    // stay bounded by the image (this reserved ~700 MB at VGA before).
    let long = rig.replacen("fx = 138.5640646055102", "fx = 1e5", 1);
    assert!(kestrel_config::parse_rig(&long, "rig.toml").is_ok());
    assert!(exercise(&long, &body));
}

#[test]
fn mutated_pngs_never_crash() {
    let rig_text = small_rig_text();
    let rig = kestrel_config::parse_rig(&rig_text, "rig.toml").unwrap();
    let body_text = std::fs::read_to_string(cli::root().join("configs/quad.toml")).unwrap();
    let body = kestrel_config::parse_body(&body_text, "body.toml").unwrap();
    let colours: Vec<[u8; 3]> = body.markers.iter().map(|m| m.rgb).collect();
    let dir = cli::tmp_dir("fuzz", "png");
    let good = dir.join("good.png");
    kestrel_io::write_png(&good, &frame_for(&rig, 0, &colours).unwrap()).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let mut tracker = Tracker::new(&rig, &body, TrackerConfig::default()).unwrap();
    let mut rng = Rng::new(14);
    let path = dir.join("mutated.png");
    let mut failures = Vec::new();
    for case in 0..300u64 {
        let mut b = bytes.clone();
        match case % 3 {
            0 => b.truncate((rng.next_u64() % b.len() as u64) as usize),
            1 => {
                for _ in 0..1 + rng.next_u64() % 8 {
                    let i = (rng.next_u64() % b.len() as u64) as usize;
                    b[i] = rng.next_u64() as u8;
                }
            }
            // The header fields (IHDR width/height at bytes 16..24).
            _ => {
                let i = 16 + (rng.next_u64() % 8) as usize;
                b[i] = rng.next_u64() as u8;
            }
        }
        std::fs::write(&path, &b).unwrap();
        let run = catch_unwind(AssertUnwindSafe(|| {
            if let Ok(f) = kestrel_io::load_png(&path) {
                let views = [Some(f.view()), Some(f.view())];
                let _ = tracker.process(case * 33_000_000, &views);
            }
        }));
        if run.is_err() {
            failures.push(case);
        }
    }
    assert!(
        failures.is_empty(),
        "crashes on mutated PNG cases {failures:?}"
    );
}
