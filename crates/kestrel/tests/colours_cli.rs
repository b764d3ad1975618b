#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `kestrel colours` and `kestrel detect` through the binary: learning boxes from a
//! synthetic image and finding the balls again, the bad inputs of issue 3 (clear error
//! naming the argument, nothing written, non-zero exit), and the real-LED photos
//! (teach on `desk.png`, detect on `controllers.png` and `headset.png`).

use std::path::{Path, PathBuf};

#[path = "support/cli.rs"]
mod cli;
use cli::{kestrel, s};

fn tmp(name: &str) -> PathBuf {
    cli::tmp_dir("kestrel-colours-cli", name)
}

const BODY: &str = "# test body: keep this comment\nname = \"t\"\n\n[[marker]]\nname = \"red\"\nposition = [0.1, 0.0, 0.0]\ndiameter = 0.04\nyuv_min = [0, 0, 0]   # to be learned\nyuv_max = [255, 255, 255]\n\n[[marker]]\nname = \"green\"\nposition = [0.0, 0.1, 0.0]\ndiameter = 0.04\nyuv_min = [0, 0, 0]\nyuv_max = [255, 255, 255]\n\n[[marker]]\nname = \"blue\"\nposition = [-0.1, 0.0, 0.0]\ndiameter = 0.04\nyuv_min = [0, 0, 0]\nyuv_max = [1, 1, 1]\n";

/// A dark 200×150 image: a red ball at (50, 60) r 12, a green ball at (140, 70) r 9
/// (anti-aliased edges, 1 px glow), a dim red square, grey noise-free background.
fn scene(dir: &Path) -> PathBuf {
    let (w, h) = (200u32, 150u32);
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        let mut c = [30.0f64, 30.0, 34.0];
        for (cu, cv, r, rgb) in [
            (50.0, 60.0, 12.0, [250.0, 50.0, 40.0]),
            (140.0, 70.0, 9.0, [40.0, 240.0, 60.0]),
        ] {
            let d = (x as f64 - cu).hypot(y as f64 - cv);
            let a = (r + 0.5 - d).clamp(0.0, 1.0);
            for k in 0..3 {
                c[k] = a * rgb[k] + (1.0 - a) * c[k];
            }
        }
        if (90..104).contains(&x) && (120..134).contains(&y) {
            c = [110.0, 35.0, 30.0];
        }
        image::Rgb(c.map(|v| v.round() as u8))
    });
    let p = dir.join("scene.png");
    img.save(&p).unwrap();
    p
}

fn setup(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let d = tmp(name);
    let body = d.join("body.toml");
    std::fs::write(&body, BODY).unwrap();
    let img = scene(&d);
    (d, body, img)
}

#[test]
fn learns_boxes_keeps_the_text_and_detect_finds_the_balls() {
    let (d, body, img) = setup("ok");
    let out = d.join("out.toml");
    let o = kestrel(&[
        "colours",
        "--body",
        s(&body),
        "--image",
        s(&img),
        "--at",
        "red=50,60",
        "--at",
        "green=141,69",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let ms = doc["markers"].as_array().unwrap();
    assert_eq!(ms.len(), 2);
    assert_eq!(ms[0]["name"], "red");
    for m in ms {
        for k in [
            "seed_min", "seed_max", "grow_min", "grow_max", "pixels", "margin",
        ] {
            assert!(!m[k].is_null(), "missing {k}");
        }
        // The self-check: the detector with the learned boxes finds each pointed ball
        // (segmented centroid and detected centre of one anti-aliased disc: ½ px).
        let c = &m["check"];
        assert_eq!(c["found"], true, "{m}");
        assert!(c["offset_px"].as_f64().unwrap() < 0.5, "{m}");
        assert!(c["reason"].is_null(), "{m}");
    }
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# test body: keep this comment\n"));
    assert!(
        text.contains("# to be learned"),
        "trailing comment lost:\n{text}"
    );
    assert!(text.contains("grow_min"));
    // The blue marker was not pointed at: untouched.
    assert!(text.contains("yuv_max = [1, 1, 1]"));
    let o = kestrel(&[
        "detect",
        "--body",
        s(&out),
        "--image",
        s(&img),
        "--json",
        "--overlay",
        s(&d.join("ov.png")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let det: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(det["width"], 200);
    assert_eq!(det["height"], 150);
    let find = |n: &str| {
        det["markers"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == n)
            .unwrap_or_else(|| panic!("{n} not found: {det}"))
            .clone()
    };
    // Anti-aliased discs: the detector's centre is sub-pixel; ½ px is generous.
    for (n, u, v, r) in [("red", 50.0, 60.0, 12.0), ("green", 140.0, 70.0, 9.0)] {
        let m = find(n);
        let c = m["center_px"].as_array().unwrap();
        let (du, dv) = (c[0].as_f64().unwrap() - u, c[1].as_f64().unwrap() - v);
        assert!(du.hypot(dv) < 0.5, "{n}: {m}");
        assert!(
            (m["radius_px"].as_f64().unwrap() - r).abs() < 1.5,
            "{n}: {m}"
        );
    }
    assert!(image::open(d.join("ov.png")).is_ok());
}

/// Runs `kestrel colours` with `args` twice, with `--json` and without; both must
/// succeed and write `out`. Returns the JSON document and the text report (stderr).
fn colours_json_and_text(args: &[&str], out: &Path) -> (serde_json::Value, String) {
    let o = kestrel(&[args, &["--json"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    let doc = serde_json::from_slice(&o.stdout).unwrap();
    std::fs::remove_file(out).unwrap();
    let o = kestrel(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    (doc, String::from_utf8_lossy(&o.stderr).into_owned())
}

/// A pointed ball that the detector cannot use: the red ball of the scene (r 12) with a
/// dark bar over all but its left 7 px, a cap whose limb spans 2·acos(5.5 / 12.5) ≈ 128°,
/// less than the 150° a circle fit needs. The boxes are still learned and written, and
/// the self-check says the ball is not found, and why (no circle fits its outline).
#[test]
fn the_self_check_says_when_a_pointed_ball_is_not_found() {
    let d = tmp("hidden");
    let body = d.join("body.toml");
    std::fs::write(&body, BODY).unwrap();
    let img_path = scene(&d);
    let mut img = image::open(&img_path).unwrap().to_rgb8();
    for y in 40..80 {
        for x in 45..70 {
            img.put_pixel(x, y, image::Rgb([20, 20, 22]));
        }
    }
    img.save(&img_path).unwrap();
    let out = d.join("out.toml");
    let args = [
        "colours",
        "--body",
        s(&body),
        "--image",
        s(&img_path),
        "--at",
        "red=42,60",
        "--at",
        "green=141,69",
        "--out",
        s(&out),
    ];
    let (doc, err) = colours_json_and_text(&args, &out);
    let ms = doc["markers"].as_array().unwrap();
    let red = &ms[0]["check"];
    assert_eq!(red["found"], false, "{doc}");
    let reason = red["reason"]
        .as_str()
        .unwrap_or_else(|| panic!("no reason: {doc}"));
    assert!(reason.contains("no circle fits"), "{reason}");
    assert_eq!(ms[1]["check"]["found"], true, "{doc}");
    // The text report says it too.
    assert!(err.contains("NOT FOUND at the pointed ball"), "{err}");
    assert!(
        err.contains("warning: 1 pointed ball(s) not found"),
        "{err}"
    );
}

/// An image wider than the detector takes (33 000 px; it supports 32 768 per side): the
/// boxes are learned and written, and the check is skipped, saying why (`check: null`).
#[test]
fn the_self_check_is_skipped_on_an_image_the_detector_cannot_take() {
    let d = tmp("wide");
    let body = d.join("body.toml");
    std::fs::write(&body, BODY).unwrap();
    let img = image::RgbImage::from_fn(33_000, 40, |x, y| {
        let inside = (x as f64 - 100.0).hypot(y as f64 - 20.0) <= 10.0;
        image::Rgb(if inside { [250, 50, 40] } else { [30, 30, 34] })
    });
    let path = d.join("wide.png");
    img.save(&path).unwrap();
    let out = d.join("out.toml");
    let args = [
        "colours",
        "--body",
        s(&body),
        "--image",
        s(&path),
        "--at",
        "red=100,20",
        "--out",
        s(&out),
    ];
    let (doc, err) = colours_json_and_text(&args, &out);
    assert!(doc["markers"][0]["check"].is_null(), "{doc}");
    assert!(
        err.contains("check skipped") && err.contains("32768"),
        "{err}"
    );
}

fn fails_with(args: &[&str], needles: &[&str], not_written: &Path) {
    let o = kestrel(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks {n:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !not_written.exists(),
        "{} was written",
        not_written.display()
    );
}

#[test]
fn bad_points_are_clear_errors_and_nothing_is_written() {
    let (d, body, img) = setup("bad");
    let out = d.join("out.toml");
    let colours = |at: &[&str]| {
        let mut a = vec![
            "colours",
            "--body",
            s(&body),
            "--image",
            s(&img),
            "--out",
            s(&out),
        ];
        for x in at {
            a.push("--at");
            a.push(x);
        }
        a.into_iter().map(str::to_string).collect::<Vec<_>>()
    };
    let run = |at: &[&str], needles: &[&str]| {
        let a = colours(at);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        fails_with(&a, needles, &out);
    };
    run(&["red=250,60"], &["red=250,60", "outside"]);
    run(&["red=-3,60"], &["red=-3,60", "outside"]);
    run(&["red=5,5"], &["red=5,5", "dark"]);
    run(
        &["red=50,60", "green=53,62"],
        &["red=50,60", "green=53,62", "same blob"],
    );
    run(
        &["purple=50,60"],
        &["purple", "no marker", "red, green, blue"],
    );
    run(&["red=50,60", "red=51,60"], &["red", "once"]);
    for bad in [
        "red",
        "red=50",
        "red=a,60",
        "red=50;60",
        "=50,60",
        "0:red=50,60",
    ] {
        run(&[bad], &[bad, "NAME=U,V"]);
    }
    // With one image, `1:` names it; `2:` is an image not given.
    run(
        &["2:red=50,60"],
        &["2:red=50,60", "image 2", "1 --image is given"],
    );
    // With two images: every point says which image it is on, each image gets a point,
    // and a marker is pointed at once per image; an error in the second image names it.
    let two = |at: &[&str], needles: &[&str]| {
        let mut a = colours(at);
        a.splice(5..5, ["--image".to_string(), s(&img).to_string()]);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        fails_with(&a, needles, &out);
    };
    two(
        &["1:red=50,60", "green=80,60"],
        &["green=80,60", "say which image", "K:green=80,60"],
    );
    two(
        &["1:red=50,60", "1:green=80,60"],
        &["no --at points", "2:NAME=U,V"],
    );
    two(
        &["1:red=50,60", "2:red=50,60", "2:red=51,60"],
        &["2:red=51,60", "once per image"],
    );
    two(
        &["1:red=50,60", "2:red=5,5"],
        &["--image", "2:red=5,5", "dark"],
    );
}

#[test]
fn bad_images_are_clear_errors_for_both_commands() {
    let (d, body, img) = setup("badimg");
    let out = d.join("out.toml");
    let ov = d.join("ov.png");
    let text = d.join("not_an_image.png");
    std::fs::write(&text, "hello, I am text").unwrap();
    let grey = d.join("grey.png");
    image::GrayImage::from_pixel(20, 20, image::Luma([200]))
        .save(&grey)
        .unwrap();
    let truncated = d.join("truncated.png");
    let bytes = std::fs::read(&img).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // A PNG header claiming 20000 × 20000 (400 megapixels): refused before decoding.
    let huge = d.join("huge.png");
    std::fs::write(&huge, png_header(20000, 20000)).unwrap();
    let zero = d.join("zero.png");
    std::fs::write(&zero, png_header(0, 10)).unwrap();
    let missing = d.join("missing.png");
    for (file, needle) in [
        (&text, "not a readable"),
        (&grey, "grey"),
        (&truncated, "truncated.png"),
        (&huge, "megapixels"),
        (&zero, "zero.png"),
        (&missing, "missing.png"),
    ] {
        fails_with(
            &[
                "colours",
                "--body",
                s(&body),
                "--image",
                s(file),
                "--at",
                "red=50,60",
                "--out",
                s(&out),
            ],
            &["--image", s(file), needle],
            &out,
        );
        fails_with(
            &[
                "detect",
                "--body",
                s(&body),
                "--image",
                s(file),
                "--overlay",
                s(&ov),
            ],
            &["--image", s(file), needle],
            &ov,
        );
    }
    // A body that is no body.
    fails_with(
        &["detect", "--body", s(&text), "--image", s(&img)],
        &["not_an_image.png"],
        &ov,
    );
}

/// The 8-byte signature and an IHDR chunk (CRC included) of a `w`×`h` RGB8 PNG, and an empty IDAT.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut v = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    let mut chunk = b"IHDR".to_vec();
    chunk.extend_from_slice(&w.to_be_bytes());
    chunk.extend_from_slice(&h.to_be_bytes());
    chunk.extend_from_slice(&[8, 2, 0, 0, 0]);
    v.extend_from_slice(&13u32.to_be_bytes());
    v.extend_from_slice(&chunk);
    v.extend_from_slice(&crc32(&chunk).to_be_bytes());
    // An empty IDAT: decoders read the header up to the first data chunk.
    v.extend_from_slice(&0u32.to_be_bytes());
    v.extend_from_slice(b"IDAT");
    v.extend_from_slice(&crc32(b"IDAT").to_be_bytes());
    v
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// `../shared/data/real-leds` beside the workspace, or `None` (with a notice) when it is
/// absent and `KESTREL_REQUIRE_SHARED` is not 1.
fn real_leds() -> Option<PathBuf> {
    cli::shared_data("real-leds")
}

/// Teaches the balls of `img` (pointing at their labelled centres) with `kestrel
/// colours` into `dir/learned-<img>.toml`, returning its path.
fn teach(dir: &Path, labels: &serde_json::Value, tmp_dir: &Path, img: &str) -> PathBuf {
    teach_on(dir, labels, tmp_dir, &[img])
}

/// [`teach`] on several images at once (`--image` each, `--at K:NAME=U,V`), into
/// `dir/learned-<img1>+<img2>….toml`.
fn teach_on(dir: &Path, labels: &serde_json::Value, tmp_dir: &Path, imgs: &[&str]) -> PathBuf {
    let body = tmp_dir.join("body.toml");
    std::fs::write(
        &body,
        BODY.replace("yuv_max = [1, 1, 1]", "yuv_max = [255, 255, 255]"),
    )
    .unwrap();
    let out = tmp_dir.join(format!("learned-{}.toml", imgs.join("+")));
    let mut args = vec![
        "colours".to_string(),
        "--body".into(),
        s(&body).into(),
        "--out".into(),
        s(&out).into(),
    ];
    for (k, img) in imgs.iter().enumerate() {
        args.push("--image".into());
        args.push(s(&dir.join(img)).into());
        for l in labels["images"][img].as_array().unwrap() {
            let c = l["center_px"].as_array().unwrap();
            let prefix = if imgs.len() > 1 {
                format!("{}:", k + 1)
            } else {
                String::new()
            };
            args.push("--at".into());
            args.push(format!(
                "{prefix}{}={},{}",
                l["marker"].as_str().unwrap(),
                c[0],
                c[1]
            ));
        }
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = kestrel(&a);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// `kestrel detect` with `learned` on `img`: (balls found, balls reported in the wrong
/// place, balls labelled). A ball counts as found when `detect` reports it within a
/// third of its labelled radius (the labels are ±3 px and the balls unevenly lit:
/// centres to a fraction of the radius).
fn detect_labelled(
    dir: &Path,
    labels: &serde_json::Value,
    learned: &Path,
    img: &str,
) -> (usize, usize, usize) {
    let o = kestrel(&[
        "detect",
        "--body",
        s(learned),
        "--image",
        s(&dir.join(img)),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let det: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (mut found, mut wrong, mut total) = (0, 0, 0);
    for l in labels["images"][img].as_array().unwrap() {
        let name = l["marker"].as_str().unwrap();
        let c = l["center_px"].as_array().unwrap();
        let r = l["radius_px"].as_f64().unwrap();
        let m = det["markers"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name);
        let err = m.map(|m| {
            let p = m["center_px"].as_array().unwrap();
            (p[0].as_f64().unwrap() - c[0].as_f64().unwrap())
                .hypot(p[1].as_f64().unwrap() - c[1].as_f64().unwrap())
        });
        let ok = err.is_some_and(|e| e <= r / 3.0);
        eprintln!(
            "{img} {name}: {}",
            match err {
                Some(e) => format!(
                    "found {e:.1} px from the label (r {r}){}",
                    if ok { "" } else { ": WRONG" }
                ),
                None => "not found".into(),
            }
        );
        total += 1;
        found += usize::from(ok);
        wrong += usize::from(err.is_some() && !ok);
    }
    (found, wrong, total)
}

/// The real photos' folder and its `labels.json`, or `None` as for [`real_leds`].
fn real_leds_labelled() -> Option<(PathBuf, serde_json::Value)> {
    let dir = real_leds()?;
    let labels =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    Some((dir, labels))
}

const PHOTOS: [&str; 3] = ["desk.png", "controllers.png", "headset.png"];

/// Teach on desk.png, detect on the other two photos (taken with other cameras, lit and
/// white-balanced otherwise). The figures are printed; the test pins what works today so
/// regressions show.
#[test]
fn real_leds_teach_on_desk_detect_on_the_others() {
    let Some((dir, labels)) = real_leds_labelled() else {
        return;
    };
    let d = tmp("real");
    let learned = teach(&dir, &labels, &d, "desk.png");
    let (self_found, mut wrong, _) = detect_labelled(&dir, &labels, &learned, "desk.png");
    let (mut found, mut total) = (0, 0);
    for img in &PHOTOS[1..] {
        let (f, w, t) = detect_labelled(&dir, &labels, &learned, img);
        found += f;
        wrong += w;
        total += t;
    }
    eprintln!(
        "real LEDs: taught on desk.png ({self_found}/3 found there); held out: {found}/{total} found; {wrong} wrong"
    );
    assert_eq!(
        self_found, 3,
        "only {self_found}/3 balls found in the teaching image"
    );
    // Today, held out: headset.png's green (the ball, preferred to a 5-px piece of its
    // glow that overlaps it), headset.png's red (the desk's boxes hold only its pale
    // upper part, r 33 px, 17 px from the label; its limb, found by its edge, is the
    // ball) and controllers.png's red (a band of it in the boxes: found by its limb).
    assert!(found >= 3, "{found}/{total} held-out balls found");
    assert_eq!(wrong, 0, "{wrong} balls detected in the wrong place");
}

/// Teach on each photo and detect on that photo: what a user who points at the balls
/// once in their own camera's image gets there. Printed per photo; pinned to what works
/// today (every ball found, none wrong) so regressions show. controllers.png's red and
/// headset.png's red are found by their limbs' edges (`DetectorConfig::ray_limb`): the
/// lower half of each ball and the table it lights read as one colour, so no box holds
/// the ball without the table.
#[test]
fn real_leds_teach_on_each_detect_on_itself() {
    let Some((dir, labels)) = real_leds_labelled() else {
        return;
    };
    let d = tmp("real-self");
    let mut found = Vec::new();
    for img in PHOTOS {
        let learned = teach(&dir, &labels, &d, img);
        let (f, w, t) = detect_labelled(&dir, &labels, &learned, img);
        found.push((img, f, w, t));
    }
    let line: Vec<String> = found
        .iter()
        .map(|(img, f, w, t)| format!("{img} {f}/{t} ({w} wrong)"))
        .collect();
    eprintln!("real LEDs, each taught on itself: {}", line.join(", "));
    let total: usize = found.iter().map(|x| x.1).sum();
    let wrong: usize = found.iter().map(|x| x.2).sum();
    assert_eq!(total, 8, "{line:?}");
    assert_eq!(wrong, 0, "{line:?}");
}

/// The whole teach × detect matrix: teach on each photo, detect on each (a user's own
/// camera on the diagonal; another camera, light and white balance off it). Printed as a
/// table; pinned to what works today (15 of 24 balls found, 4 wrong) so regressions
/// show. The wrong ones are all off the diagonal: boxes learned in one camera's colours
/// admitting another object (a drawer knob, a button) or another ball in another's.
#[test]
fn real_leds_teach_on_each_detect_on_each() {
    let Some((dir, labels)) = real_leds_labelled() else {
        return;
    };
    let d = tmp("real-matrix");
    let (mut found, mut wrong, mut total) = (0, 0, 0);
    let mut table =
        String::from("real LEDs, taught on (row) × detected on (column), found/balls (wrong):\n");
    for teach_on in PHOTOS {
        let learned = teach(&dir, &labels, &d, teach_on);
        table.push_str(&format!("  {teach_on:16}"));
        for img in PHOTOS {
            let (f, w, t) = detect_labelled(&dir, &labels, &learned, img);
            table.push_str(&format!(" {f}/{t} ({w})"));
            found += f;
            wrong += w;
            total += t;
        }
        table.push('\n');
    }
    eprintln!("{table}  total: {found}/{total} found, {wrong} wrong");
    assert_eq!(total, 24);
    assert!(found >= 15, "{found}/{total} found");
    assert!(wrong <= 4, "{wrong} wrong");
}

/// Taught on two photos at once (a user with two cameras pointing in each camera's
/// image: `--image A --image B`, `--at K:NAME=U,V`), detected on each of the three: the
/// two taught on and the one held out. Printed per pair; pinned to what works today so
/// regressions show: on the photos taught on 14 of 16 balls found, 2 wrong; held out 5
/// of 8, 2 wrong. For comparison, one body taught on one photo of each pair, detected on
/// both (the user's other choice; `real_leds_teach_on_each_detect_on_each`), averages
/// 11.5 of 16 found, 2 wrong, and on the photo held out 3.5 of 8, 2 wrong. The wrong
/// ones are the red balls of desk.png and controllers.png when headset.png is taught
/// with them: its red ball's lower half and the table it lights read as one colour, and
/// a box holding them and the other photo's red admits a knob of the other photo.
#[test]
fn real_leds_teach_on_two_detect_on_all_three() {
    let Some((dir, labels)) = real_leds_labelled() else {
        return;
    };
    let d = tmp("real-pairs");
    let mut table = String::from(
        "real LEDs, taught on two photos at once, found/balls (wrong) on each photo:\n",
    );
    let (mut taught, mut held_out) = ((0, 0, 0), (0, 0, 0));
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let pair = [PHOTOS[a], PHOTOS[b]];
        let learned = teach_on(&dir, &labels, &d, &pair);
        table.push_str(&format!("  {:32}", pair.join(" + ")));
        for (k, img) in PHOTOS.iter().enumerate() {
            let (f, w, t) = detect_labelled(&dir, &labels, &learned, img);
            table.push_str(&format!(" {img} {f}/{t} ({w})"));
            let acc = if k == a || k == b {
                &mut taught
            } else {
                &mut held_out
            };
            acc.0 += f;
            acc.1 += w;
            acc.2 += t;
        }
        table.push('\n');
    }
    eprintln!(
        "{table}  on the photos taught on: {}/{} found, {} wrong; held out: {}/{} found, {} wrong",
        taught.0, taught.2, taught.1, held_out.0, held_out.2, held_out.1
    );
    assert_eq!((taught.2, held_out.2), (16, 8));
    assert!(taught.0 >= 14 && taught.1 <= 2, "taught on: {taught:?}");
    assert!(held_out.0 >= 5 && held_out.1 <= 2, "held out: {held_out:?}");
}
