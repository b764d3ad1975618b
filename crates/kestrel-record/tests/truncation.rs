//! Given a recording cut short (a crashed recorder), when it is replayed, then every set of
//! every complete chunk comes back and nothing after.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use kestrel_record::{McapRecorder, McapSource, read_recording};
use kestrel_types::{FrameSet, FrameSource};
use std::path::Path;

/// Top-level chunk records `(start, end)` of an MCAP file, found by walking the records
/// (magic, then `opcode u8, length u64 LE, body`) independently of the reader under test.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut pos = 8;
    let mut out = vec![];
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let end = pos + 9 + len;
        if op == 0x06 {
            out.push((pos, end));
        }
        if op == 0x02 {
            break; // footer
        }
        pos = end;
    }
    out
}

fn replay(path: &Path) -> (Vec<FrameSet>, Option<String>) {
    let mut source = McapSource::open(path).unwrap();
    let mut set = FrameSet::new(source.camera_count());
    let mut out = vec![];
    while source.next_set(&mut set).unwrap() {
        out.push(set.clone());
    }
    (out, source.reader().damage().map(str::to_string))
}

#[test]
fn a_file_cut_at_or_inside_a_chunk_keeps_every_complete_chunk() {
    let dir = support::temp_dir("truncation");
    let path = dir.join("run.mcap");
    // chunk_bytes 0: one chunk per frame set (with that set's detections and pose).
    let written = support::record(&path, 11, 6, 0);
    let bytes = std::fs::read(&path).unwrap();
    let chunks = chunks(&bytes);
    assert_eq!(chunks.len(), 6);

    for (j, &(start, end)) in chunks.iter().enumerate() {
        for (what, cut) in [
            ("at the start of", start),
            ("inside", (start + end) / 2),
            ("one byte short of the end of", end - 1),
            ("at the end of", end),
        ] {
            let cut_path = dir.join(format!("cut-{j}-{}.mcap", what.replace(' ', "-")));
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let complete = if cut == end { j + 1 } else { j };
            let (sets, damage) = replay(&cut_path);
            assert_eq!(sets.len(), complete, "cut {what} chunk {j}");
            assert_eq!(sets[..], written.sets[..complete], "cut {what} chunk {j}");
            assert!(
                damage.is_some(),
                "cut {what} chunk {j}: the damage is reported"
            );
            let run = read_recording(&cut_path).unwrap();
            assert_eq!(run.poses[..], written.poses[..complete]);
            assert_eq!(run.rig_toml.as_deref(), Some(support::RIG_TOML));
        }
    }
}

#[test]
fn a_recorder_that_dies_without_closing_loses_at_most_the_open_chunk() {
    let dir = support::temp_dir("crash");
    let path = dir.join("run.mcap");
    let mut rec = McapRecorder::create(&path, support::config(0)).unwrap();
    let written = support::write_run(&mut rec, 5, 5, 64, 48);
    // A crash: no finish, no drop, no flush of what is buffered.
    std::mem::forget(rec);
    let (sets, damage) = replay(&path);
    // Chunks close before each new set, so sets 0..=3 are in closed, flushed chunks.
    assert_eq!(sets[..], written.sets[..4]);
    assert!(damage.is_some());
}
