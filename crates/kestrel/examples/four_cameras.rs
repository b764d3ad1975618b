//! Issue 8: "4 cameras ≤ 2× the time of 2 on the same flight (mean per frame set, in
//! `track --json`)", end to end through the `kestrel` binary.
//!
//! 1. Writes a 4-camera rig: the paper pair plus two cameras at ±90° from the rig's
//!    forward axis, 3.2 m to each side of the flight's centre and looking at it (so the
//!    hub, booms and motors hide some markers from some cameras), and the paper pair
//!    alone as the 2-camera rig; the body is the simulator's default quad.
//! 2. Writes a smooth flight of [`FRAMES`] frames at 30 FPS (one lap of a 0.75 m circle
//!    2.25–3.75 m in front of the pair, turning once, rocking ±8°).
//! 3. `kestrel render` (webcam preset, 20 clutter items per camera) into one frame folder
//!    for the 4 cameras. The renderer seeds each camera from its index, so cameras 0 and
//!    1 of that folder are exactly what a 2-camera render would give: both rigs track the
//!    very same images of the pair.
//! 4. `kestrel track --json` with each rig, alternating, [`REPEATS`] times each; the
//!    fastest run of each counts (the machine is shared).
//! 5. Prints the ratios of `stage_ms.detect.mean` and of the per-frame total, the
//!    `full_frame_retries`, the valid poses and the position error against the truth.
//!
//! Run (the example calls the release binary next to it, or `$KESTREL_BIN`):
//!
//! ```text
//! cargo build --release -p kestrel --bin kestrel
//! cargo run --release -p kestrel --example four_cameras [-- OUT_DIR]
//! ```

#[path = "../tests/support/circle_flight.rs"]
mod circle_flight;

use anyhow::{Context, bail, ensure};
use circle_flight::{CENTRE_BELOW_M, CENTRE_DISTANCE_M, circle_pose_list};
use kestrel_geometry::Camera;
use kestrel_geometry::rigs::{PAPER_BASELINE_M, PAPER_CONVERGE_DEG, paper_rig, rig_from_cam};
use kestrel_sim::default_body;
use kestrel_types::{CameraSpec, Rig};
use nalgebra::{Point3, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Frames of the flight.
const FRAMES: usize = 200;
/// Frame rate, frames per second.
const FPS: f64 = 30.0;
/// Timed `track` runs per rig.
const REPEATS: usize = 3;
/// Side cameras: this far to each side of the flight centre, and above it, m.
const SIDE_DISTANCE_M: f64 = 3.2;
const SIDE_ABOVE_M: f64 = 0.45;

/// The paper pair plus two side cameras looking at the circle's centre, image rows as
/// close to the pair's "down" as the view allows ([`Camera::look_at`] in the reference
/// frame, camera 0's).
fn four_camera_rig() -> anyhow::Result<Rig> {
    let pair = paper_rig();
    // The rig frame of `two_camera_rig`: centred between the pair, x right, y down,
    // z forward.
    let ref_from_rig = rig_from_cam(0, PAPER_BASELINE_M, PAPER_CONVERGE_DEG).inverse();
    let centre = ref_from_rig * Point3::new(0.0, CENTRE_BELOW_M, CENTRE_DISTANCE_M);
    let up = ref_from_rig * -Vector3::y();
    let mut cameras = pair.cameras.clone();
    for (name, side) in [("side_right", 1.0), ("side_left", -1.0)] {
        let eye = ref_from_rig
            * Point3::new(
                side * SIDE_DISTANCE_M,
                CENTRE_BELOW_M - SIDE_ABOVE_M,
                CENTRE_DISTANCE_M,
            );
        let intrinsics = pair.cameras[0].intrinsics;
        let camera = Camera::look_at(intrinsics, &eye, &centre, &up)
            .map_err(|e| anyhow::anyhow!("side camera {name}: {e}"))?;
        cameras.push(CameraSpec {
            name: name.to_string(),
            intrinsics,
            cam_from_ref: camera.cam_from_ref,
            device: None,
        });
    }
    Ok(Rig {
        cameras,
        ref_from_world: None,
    })
}

fn kestrel_bin() -> anyhow::Result<PathBuf> {
    if let Some(p) = std::env::var_os("KESTREL_BIN") {
        return Ok(PathBuf::from(p));
    }
    // target/<profile>/examples/four_cameras → target/<profile>/kestrel
    let exe = std::env::current_exe().context("locating this example")?;
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .map(|d| d.join(format!("kestrel{}", std::env::consts::EXE_SUFFIX)))
        .context("locating the target folder")?;
    ensure!(
        bin.exists(),
        "{}: not found; build it first (cargo build --release -p kestrel --bin kestrel) or set KESTREL_BIN",
        bin.display()
    );
    Ok(bin)
}

fn run_json(bin: &Path, args: &[&str]) -> anyhow::Result<Value> {
    let out = Command::new(bin)
        .args(args)
        .output()
        .with_context(|| format!("running {}", bin.display()))?;
    if !out.status.success() {
        bail!(
            "kestrel {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    serde_json::from_slice(&out.stdout).context("parsing the --json summary")
}

fn path_str(p: &Path) -> anyhow::Result<&str> {
    p.to_str()
        .with_context(|| format!("{}: not UTF-8", p.display()))
}

fn ms(summary: &Value, stage: &str) -> f64 {
    summary["stage_ms"][stage]["mean"]
        .as_f64()
        .unwrap_or(f64::NAN)
}

/// Per-frame processing time: detect + triangulate + pose means, ms (without loading the
/// PNGs).
fn processing_ms(summary: &Value) -> f64 {
    ["detect", "triangulate", "pose"]
        .iter()
        .map(|s| ms(summary, s))
        .sum()
}

/// Position errors (mm) of the valid poses against `truth.jsonl`.
fn position_errors_mm(poses: &Path, truth: &Path) -> anyhow::Result<Vec<f64>> {
    let read = |p: &Path| -> anyhow::Result<Vec<Value>> {
        std::fs::read_to_string(p)
            .with_context(|| format!("{}: cannot read", p.display()))?
            .lines()
            .map(|l| serde_json::from_str(l).with_context(|| format!("{}", p.display())))
            .collect()
    };
    let (poses, truth) = (read(poses)?, read(truth)?);
    let mut err = Vec::new();
    for (p, t) in poses.iter().zip(&truth) {
        if p["valid"] != true {
            continue;
        }
        let v = |x: &Value, i: usize| x["position_m"][i].as_f64().unwrap_or(f64::NAN);
        let d: f64 = (0..3).map(|i| (v(p, i) - v(t, i)).powi(2)).sum();
        err.push(d.sqrt() * 1e3);
    }
    err.sort_by(f64::total_cmp);
    Ok(err)
}

/// The scenes: `kestrel render` flags on top of the rig, body, poses and seed.
const SCENES: [(&str, &[&str]); 2] = [
    // Issue 8's case: the webcam preset with clutter.
    ("webcam", &["--clutter", "20"]),
    // A scene both rigs track in every frame (ROIs throughout): the per-camera cost alone.
    ("ideal", &["--camera-model", "ideal"]),
];

/// Renders the flight with the 4-camera rig into `dir/frames` and tracks it with both
/// rigs; prints the figures.
fn scene(
    bin: &Path,
    dir: &Path,
    name: &str,
    extra: &[&str],
    rigs: [&Path; 2],
    body_path: &Path,
    poses_path: &Path,
) -> anyhow::Result<()> {
    let frames = dir.join("frames");
    std::fs::create_dir_all(dir)?;
    eprintln!(
        "{name}: rendering {FRAMES} frames × 4 cameras into {} ...",
        frames.display()
    );
    let fps = FPS.to_string();
    let r = run_json(
        bin,
        &[
            "render",
            "--rig",
            path_str(rigs[1])?,
            "--body",
            path_str(body_path)?,
            "--poses",
            path_str(poses_path)?,
            "--out",
            path_str(&frames)?,
            "--fps",
            &fps,
            "--seed",
            "8",
        ]
        .into_iter()
        .chain(extra.iter().copied())
        .chain(["--json"])
        .collect::<Vec<_>>(),
    )?;
    eprintln!(
        "rendered in {:.1} s",
        r["wall_s"].as_f64().unwrap_or(f64::NAN)
    );

    let mut best: [Option<Value>; 2] = [None, None];
    for rep in 0..REPEATS {
        for (k, (n, rig)) in [(2, rigs[0]), (4, rigs[1])].into_iter().enumerate() {
            let out = dir.join(format!("poses{n}.jsonl"));
            let s = run_json(
                bin,
                &[
                    "track",
                    "--rig",
                    path_str(rig)?,
                    "--body",
                    path_str(body_path)?,
                    "--frames",
                    path_str(&frames)?,
                    "--out",
                    path_str(&out)?,
                    "--json",
                ],
            )?;
            eprintln!(
                "run {rep}, {n} cameras: detect {:.3} ms, processing {:.3} ms per frame",
                ms(&s, "detect"),
                processing_ms(&s)
            );
            if best[k]
                .as_ref()
                .is_none_or(|b| processing_ms(&s) < processing_ms(b))
            {
                best[k] = Some(s);
            }
        }
    }
    let [Some(s2), Some(s4)] = best else {
        bail!("no track run");
    };
    println!(
        "\ncameras  detect ms  processing ms  load ms  valid  retries  pos err mm median / max"
    );
    for (n, s) in [(2, &s2), (4, &s4)] {
        let err = position_errors_mm(
            &dir.join(format!("poses{n}.jsonl")),
            &frames.join("truth.jsonl"),
        )?;
        println!(
            "{n:>7}  {:>9.3}  {:>13.3}  {:>7.3}  {:>5}  {:>7}  {:.3} / {:.3}",
            ms(s, "detect"),
            processing_ms(s),
            ms(s, "load"),
            s["valid_poses"],
            s["full_frame_retries"],
            err.get(err.len() / 2).copied().unwrap_or(f64::NAN),
            err.last().copied().unwrap_or(f64::NAN),
        );
    }
    println!(
        "4 vs 2: detect × {:.2}, processing (detect + triangulate + pose) × {:.2}; issue 8 asks ≤ 2×",
        ms(&s4, "detect") / ms(&s2, "detect"),
        processing_ms(&s4) / processing_ms(&s2)
    );
    println!(
        "invalid reasons: 2 cameras {}; 4 cameras {}",
        s2["invalid_reasons"], s4["invalid_reasons"]
    );
    println!("markers found: 4 cameras {}", s4["markers_found"]);
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let bin = kestrel_bin()?;
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("kestrel-four-cameras"));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;

    let rig4 = four_camera_rig()?;
    let rig2 = paper_rig();
    let rig4_path = dir.join("rig4.toml");
    let rig2_path = dir.join("rig2.toml");
    let body_path = dir.join("quad.toml");
    std::fs::write(&rig4_path, kestrel_config::rig_to_toml(&rig4))?;
    std::fs::write(&rig2_path, kestrel_config::rig_to_toml(&rig2))?;
    std::fs::write(&body_path, kestrel_config::body_to_toml(&default_body()))?;

    let poses = circle_pose_list(FRAMES, FPS, FRAMES);
    let poses_path = dir.join("poses.json");
    std::fs::write(&poses_path, serde_json::to_string_pretty(&poses)?)?;

    for (name, extra) in SCENES {
        scene(
            &bin,
            &dir.join(name),
            name,
            extra,
            [&rig2_path, &rig4_path],
            &body_path,
            &poses_path,
        )?;
    }
    println!("files in {}", dir.display());
    Ok(())
}
