//! `kestrel colours`: learn each marker's seed and grow colour boxes from one image (or
//! one per camera) in which the user points once at each LED, and write them into a copy
//! of the body file (all other text and comments kept).

use anyhow::{Context, bail};
use kestrel_types::{Body, YuvBox};
use kestrel_vision::learn::{
    BoxMargin, Click, LearnConfig, LearnedMarker, Teaching, learn_colours_from,
};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `kestrel colours`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The body file to start from (its markers' names; its text is kept).
    #[arg(long)]
    pub body: PathBuf,
    /// The image: PNG or JPEG, colour, any size up to 100 megapixels. Repeat for one
    /// image per camera: the boxes are learned to hold in all of them (each camera's
    /// colours differ a little), and every `--at` then says which image it is on.
    #[arg(long, required = true)]
    pub image: Vec<PathBuf>,
    /// One LED: `NAME=U,V`, the marker's name and a pixel on its ball (pixel-centre
    /// convention, (0, 0) the centre of the top-left pixel); with several `--image`s,
    /// `K:NAME=U,V` on the K-th image (1 the first). Repeat for each marker (in each
    /// image: point at every LED an image shows).
    #[arg(long = "at", value_name = "[K:]NAME=U,V", required = true)]
    pub at: Vec<String>,
    /// Where to write the body file with the learned `yuv_min`/`yuv_max`/`grow_min`/
    /// `grow_max` of the pointed markers (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the result as one JSON document on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Parses one `--at [K:]NAME=U,V`: (image index from 0 when `K` is given, name, u, v).
fn parse_at(s: &str) -> anyhow::Result<(Option<usize>, String, f64, f64)> {
    let bad = || {
        anyhow::anyhow!(
            "--at {s:?}: expected NAME=U,V or K:NAME=U,V (K the image, 1 the first; a marker \
             name and a pixel, e.g. front=320.5,240 or 2:front=320.5,240)"
        )
    };
    let (image, rest) = match s.split_once(':') {
        Some((k, rest)) if !k.trim().is_empty() && k.trim().bytes().all(|b| b.is_ascii_digit()) => {
            let k: usize = k.trim().parse().map_err(|_| bad())?;
            if k == 0 {
                return Err(bad());
            }
            (Some(k - 1), rest)
        }
        _ => (None, s),
    };
    let (name, uv) = rest.rsplit_once('=').ok_or_else(bad)?;
    let (u, v) = uv.split_once(',').ok_or_else(bad)?;
    let name = name.trim();
    let u: f64 = u.trim().parse().map_err(|_| bad())?;
    let v: f64 = v.trim().parse().map_err(|_| bad())?;
    if name.is_empty() || !u.is_finite() || !v.is_finite() {
        return Err(bad());
    }
    Ok((image, name.to_string(), u, v))
}

/// Runs `kestrel colours`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let body_text = std::fs::read_to_string(&args.body)
        .with_context(|| format!("--body {}: cannot read", args.body.display()))?;
    let file = args.body.display().to_string();
    let body = kestrel_config::parse_body(&body_text, &file).context("--body")?;
    let n_images = args.image.len();
    // Per image: its clicks, and each click's `--at` (for messages).
    let mut clicks: Vec<Vec<Click>> = vec![Vec::new(); n_images];
    let mut at_of: Vec<Vec<&str>> = vec![Vec::new(); n_images];
    for s in &args.at {
        let (image, name, u, v) = parse_at(s)?;
        let image = match image {
            Some(k) if k < n_images => k,
            Some(k) => bail!(
                "--at {s:?}: image {} was asked for, and {n_images} --image {} given",
                k + 1,
                if n_images == 1 { "is" } else { "are" }
            ),
            None if n_images == 1 => 0,
            None => bail!(
                "--at {s:?}: with {n_images} --image files, say which image the point is on: \
                 K:{s} (K from 1 to {n_images})"
            ),
        };
        let Some(k) = body.markers.iter().position(|m| m.name == name) else {
            let names: Vec<&str> = body.markers.iter().map(|m| m.name.as_str()).collect();
            bail!(
                "--at {s:?}: {file} has no marker {name:?} (its markers: {})",
                names.join(", ")
            );
        };
        if let Some(prev) = clicks[image].iter().position(|c: &Click| c.marker == k) {
            bail!(
                "--at {s:?}: marker {name:?} was already pointed at by --at {:?}{}; point at each \
                 marker once{}",
                at_of[image][prev],
                if n_images > 1 {
                    " in the same image"
                } else {
                    ""
                },
                if n_images > 1 { " per image" } else { "" },
            );
        }
        clicks[image].push(Click { marker: k, u, v });
        at_of[image].push(s);
    }
    if let Some(k) = clicks.iter().position(Vec::is_empty) {
        bail!(
            "--image {}: no --at points at an LED in it (point at every LED it shows{})",
            args.image[k].display(),
            if n_images > 1 {
                format!(", as {}:NAME=U,V", k + 1)
            } else {
                String::new()
            }
        );
    }
    let frames = args
        .image
        .iter()
        .map(|p| crate::cmd_detect::load_colour_image(p, "--image"))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let teachings: Vec<Teaching<'_>> = frames
        .iter()
        .zip(&clicks)
        .map(|(f, c)| Teaching {
            image: f.view(),
            clicks: c,
        })
        .collect();
    let learned = learn_colours_from(&teachings, &LearnConfig::default()).map_err(|e| {
        use kestrel_vision::learn::LearnError as E;
        let (image, e) = match e {
            E::InImage { image, source } => (image, *source),
            e => (0, e),
        };
        let at = &at_of[image];
        let which = match &e {
            E::OutsideImage { index, .. } | E::Dark { index, .. } | E::NotCompact { index, .. } => {
                format!(": --at {:?}", at[*index])
            }
            E::SameBlob { first, second } | E::SameMarker { first, second, .. } => {
                format!(": --at {:?} and --at {:?}", at[*first], at[*second])
            }
            _ => String::new(),
        };
        anyhow::anyhow!("--image {}{which}: {e}", args.image[image].display())
    })?;
    // One entry per marker for the body file (the clicks of a marker share its boxes).
    let mut per_marker: Vec<LearnedMarker> = Vec::new();
    for l in &learned {
        if per_marker.iter().all(|p| p.marker != l.marker) {
            per_marker.push(l.clone());
        }
    }

    let new_text = edit_body_text(&body_text, &body, &per_marker)
        .with_context(|| format!("--body {file}: cannot edit its [[marker]] tables"))?;
    // The edited text must parse to the same body with the learned boxes.
    let mut check = kestrel_config::parse_body(&new_text, &args.out.display().to_string())
        .context("internal error: the edited body file does not parse")?;
    let mut expected = body.clone();
    for l in &per_marker {
        expected.markers[l.marker].yuv = l.seed;
        expected.markers[l.marker].grow_yuv = Some(l.grow);
    }
    for (m, e) in check.markers.iter_mut().zip(&expected.markers) {
        // rgb defaults to the box centre when the file gives none.
        m.rgb = e.rgb;
    }
    anyhow::ensure!(
        check == expected,
        "internal error: the edited body file does not hold the learned boxes"
    );
    kestrel_io::write_atomic(&args.out, new_text.as_bytes())
        .with_context(|| format!("--out {}", args.out.display()))?;
    // The boxes are written whatever the check says; an image the detector cannot take
    // (wider or taller than it supports) skips the check, saying so.
    let checks: anyhow::Result<Vec<Check>> = frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mine: Vec<LearnedMarker> =
                learned.iter().filter(|l| l.image == k).cloned().collect();
            self_check(f, &check, &mine).with_context(|| args.image[k].display().to_string())
        })
        .collect::<anyhow::Result<Vec<Vec<Check>>>>()
        .map(|c| c.into_iter().flatten().collect());

    let name = |k: usize| body.markers[k].name.as_str();
    // A click's row label: the marker, and with several images the image too.
    let label = |l: &LearnedMarker| {
        if n_images > 1 {
            format!("{}:{}", l.image + 1, name(l.marker))
        } else {
            name(l.marker).to_string()
        }
    };
    if args.json {
        let ms: Vec<_> = learned
            .iter()
            .enumerate()
            .map(|(i, l)| {
                json!({
                    "name": name(l.marker),
                    "image": args.image[l.image].display().to_string(),
                    "seed_min": l.seed.min, "seed_max": l.seed.max,
                    "grow_min": l.grow.min, "grow_max": l.grow.max,
                    "pixels": l.pixels,
                    "center_px": l.center_px, "radius_px": l.radius_px,
                    "margin": {"seed": margin_json(&l.seed_margin), "grow": margin_json(&l.grow_margin)},
                    "check": checks.as_ref().ok().map(|c| check_json(&c[i])),
                })
            })
            .collect();
        println!("{}", json!({ "markers": ms }));
    } else {
        eprintln!(
            "{:<10}{:>8}{:>7}  {:<27}{:<27}{:>9}{:>9}",
            "marker", "pixels", "r_px", "seed box (min..max)", "grow box", "admits", "gap_dn"
        );
        for l in &learned {
            eprintln!(
                "{:<10}{:>8}{:>7.1}  {:<27}{:<27}{:>8.3}%{:>9}",
                label(l),
                l.pixels,
                l.radius_px,
                fmt_box(&l.seed),
                fmt_box(&l.grow),
                100.0 * l.seed_margin.admitted_fraction,
                l.seed_margin
                    .cluster_distance_dn
                    .map_or("-".to_string(), |d| format!("{d:.1}"))
            );
        }
        eprintln!(
            "(admits: share of the other pixels (of every image) the seed box admits; gap_dn: \
             YUV distance from the seed box to the nearest other colour cluster)\nwrote {}",
            args.out.display()
        );
        let checks = match checks {
            Ok(c) => c,
            Err(e) => {
                eprintln!("check skipped: {e:#}");
                return Ok(());
            }
        };
        eprintln!(
            "check: `kestrel detect` with the learned boxes on the image each ball was learned from:"
        );
        for (l, c) in learned.iter().zip(&checks) {
            eprintln!("  {:<10}{}", label(l), c.describe());
        }
        let missed = checks.iter().filter(|c| !c.found_ball).count();
        if missed > 0 {
            eprintln!(
                "warning: {missed} pointed ball(s) not found by the detector in the image they \
                 were learned from; a tracker with a rig predicts each ball's place and size \
                 and may still find them, but look at `kestrel detect --overlay` first"
            );
        }
    }
    Ok(())
}

/// What the detector, run with the learned boxes on the teaching image, makes of one
/// pointed ball (the check `kestrel colours` prints).
#[derive(Debug, Clone, PartialEq)]
struct Check {
    /// The detector's blob of this marker: centre u, v and radius, px.
    detected: Option<(f64, f64, f64)>,
    /// Distance from the segmented ball's centre (the learned blob's) to the detected
    /// centre, px.
    offset_px: Option<f64>,
    /// Whether the detected blob is the pointed ball: its disc holds the segmented
    /// ball's disc to within a third of that one's radius (`d + r_seg ≤ r_det + r_seg/3`,
    /// `d` the distance of the centres). On a whole ball both measure the same disc, and
    /// a third of the radius is far beyond either's error and far short of a
    /// neighbouring blob; where the learned boxes hold only a band or a part of a real
    /// ball, the detector finds the ball by its limb (`DetectorConfig::ray_limb`) around
    /// the segmented part.
    found_ball: bool,
    /// When not: why the detector turned down the candidate nearest the ball (within its
    /// radius), if any.
    reason: Option<String>,
}

impl Check {
    fn describe(&self) -> String {
        match (self.found_ball, self.offset_px, self.detected) {
            (true, Some(d), _) => format!("found, {d:.1} px from the learned blob's centre"),
            (_, _, detected) => {
                let why = self.reason.as_deref().map_or_else(
                    || "no candidate of its colour there".to_string(),
                    str::to_string,
                );
                match detected {
                    Some((u, v, r)) => format!(
                        "NOT FOUND at the pointed ball ({why}); chose ({u:.1}, {v:.1}), \
                         r {r:.1} px instead"
                    ),
                    None => format!("NOT FOUND at the pointed ball ({why}); nothing chosen"),
                }
            }
        }
    }
}

/// Runs the detector of `kestrel detect` with the learned `body` on the teaching image
/// and compares each pointed marker's blob with its segmented ball.
fn self_check(
    frame: &kestrel_types::Frame,
    body: &Body,
    learned: &[LearnedMarker],
) -> anyhow::Result<Vec<Check>> {
    let mut det = crate::cmd_detect::detector_for(&body.markers, frame)
        .context("the detector cannot take this image")?;
    let found = det
        .process(&frame.view(), 0)
        .context("the detector cannot take this image")?;
    Ok(learned
        .iter()
        .map(|l| {
            let [cu, cv] = l.center_px;
            let dist = |u: f64, v: f64| (u - cu).hypot(v - cv);
            let blob = found.blobs.iter().find(|b| b.marker == l.marker);
            let detected = blob.map(|b| (b.center_px.x, b.center_px.y, b.radius_px));
            let offset_px = detected.map(|(u, v, _)| dist(u, v));
            let found_ball =
                detected.is_some_and(|(u, v, r)| dist(u, v) + l.radius_px <= r + l.radius_px / 3.0);
            let reason = (!found_ball)
                .then(|| {
                    det.rejected()
                        .iter()
                        .filter(|r| r.marker == l.marker)
                        .map(|r| (dist(r.center_px.x, r.center_px.y), r))
                        .filter(|(d, _)| *d <= l.radius_px)
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                        .map(|(_, r)| r.reason.to_string())
                })
                .flatten();
            Check {
                detected,
                offset_px,
                found_ball,
                reason,
            }
        })
        .collect())
}

fn check_json(c: &Check) -> serde_json::Value {
    json!({
        "found": c.found_ball,
        "detected_px": c.detected.map(|(u, v, _)| [u, v]),
        "detected_radius_px": c.detected.map(|(_, _, r)| r),
        "offset_px": c.offset_px,
        "reason": c.reason,
    })
}

fn fmt_box(b: &YuvBox) -> String {
    format!("{:?}..{:?}", b.min, b.max)
        .replace(' ', "")
        .replace(",", " ")
}

fn margin_json(m: &BoxMargin) -> serde_json::Value {
    json!({
        "marker_fraction": m.marker_fraction,
        "admitted_pixels": m.admitted_pixels,
        "admitted_fraction": m.admitted_fraction,
        "cluster_distance_dn": m.cluster_distance_dn,
    })
}

/// Whether a (trimmed, comment-free) line is a table header.
fn header(line: &str) -> Option<&str> {
    let t = line.split('#').next().unwrap_or("").trim();
    t.starts_with('[').then_some(t)
}

/// If `line` assigns `key` (`key = ...`), the byte offset just after its `=`.
fn assigns(line: &str, key: &str) -> Option<usize> {
    let lead = line.len() - line.trim_start().len();
    let rest = line[lead..].strip_prefix(key)?;
    let after = rest.trim_start();
    after.starts_with('=').then(|| line.len() - after.len() + 1)
}

/// Replaces or inserts `yuv_min`, `yuv_max`, `grow_min`, `grow_max` of the learned
/// markers in the text of their `[[marker]]` tables (the k-th `[[marker]]` table is
/// marker k), keeping every other line, comment and trailing comment.
fn edit_body_text(text: &str, body: &Body, learned: &[LearnedMarker]) -> anyhow::Result<String> {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let tables: Vec<usize> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| header(l) == Some("[[marker]]"))
        .map(|(i, _)| i)
        .collect();
    anyhow::ensure!(
        tables.len() == body.markers.len(),
        "found {} `[[marker]]` headers for {} markers (only plain [[marker]] tables can be edited)",
        tables.len(),
        body.markers.len()
    );
    // Edit from the last table up, so earlier line numbers stay valid.
    let mut order: Vec<&LearnedMarker> = learned.iter().collect();
    order.sort_by_key(|l| std::cmp::Reverse(l.marker));
    for l in order {
        let start = tables[l.marker];
        let end = (start + 1..lines.len())
            .find(|&i| header(&lines[i]).is_some())
            .unwrap_or(lines.len());
        let values = [
            ("yuv_min", l.seed.min),
            ("yuv_max", l.seed.max),
            ("grow_min", l.grow.min),
            ("grow_max", l.grow.max),
        ];
        let mut end = end;
        let mut last_box_line = None;
        for (key, val) in values {
            let value = format!("[{}, {}, {}]", val[0], val[1], val[2]);
            let found = (start + 1..end).find_map(|i| assigns(&lines[i], key).map(|at| (i, at)));
            match found {
                Some((i, at)) => {
                    // The value runs from `[` to the matching `]`, maybe over lines.
                    let open = lines[i][at..]
                        .find('[')
                        .map(|o| at + o)
                        .with_context(|| format!("line {}: {key} is not an array", i + 1))?;
                    let mut j = i;
                    let mut from = open;
                    let close = loop {
                        if let Some(c) = lines[j][from..].find(']') {
                            break from + c;
                        }
                        j += 1;
                        from = 0;
                        anyhow::ensure!(j < end, "line {}: unterminated {key} array", i + 1);
                    };
                    let tail = lines[j][close + 1..].to_string();
                    let head = lines[i][..at].to_string();
                    lines[i] = format!("{head} {value}{tail}");
                    // Drop the continuation lines of a multi-line array.
                    lines.drain(i + 1..=j);
                    end -= j - i;
                    last_box_line = Some(i);
                }
                None => {
                    let at = match last_box_line {
                        Some(i) => i + 1,
                        None => {
                            // After the table's last key line.
                            let mut k = end;
                            while k > start + 1 {
                                let t = lines[k - 1].trim();
                                if !(t.is_empty() || t.starts_with('#')) {
                                    break;
                                }
                                k -= 1;
                            }
                            k
                        }
                    };
                    lines.insert(at, format!("{key} = {value}"));
                    end += 1;
                    last_box_line = Some(at);
                }
            }
        }
    }
    let mut out = lines.join("\n");
    if text.ends_with('\n') {
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn at_parses_and_rejects() {
        assert_eq!(
            parse_at("front=1.5,2").unwrap(),
            (None, "front".into(), 1.5, 2.0)
        );
        assert_eq!(
            parse_at("12:front=1.5,2").unwrap(),
            (Some(11), "front".into(), 1.5, 2.0)
        );
        for bad in [
            "front",
            "front=1",
            "=1,2",
            "front=a,2",
            "front=1,2,3",
            "front=nan,1",
            "0:front=1,2",
            "1:=1,2",
        ] {
            assert!(parse_at(bad).is_err(), "{bad}");
        }
    }
}
