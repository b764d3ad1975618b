#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The colour maths pinned to outside values (issue: colour reference).
//!
//! 1. Fixed published values: BT.601 full range as ITU-T T.871 (JFIF) §7 writes it,
//!    `Y = 0.299R + 0.587G + 0.114B`, `Cb = 128 − 0.1687R − 0.3313G + 0.5B`,
//!    `Cr = 128 + 0.5R − 0.4187G − 0.0813B`, rounded and clamped to 0..255, and its
//!    inverse `R = Y + 1.402(Cr − 128)`, `G = Y − 0.3441(Cb − 128) − 0.7141(Cr − 128)`,
//!    `B = Y + 1.772(Cb − 128)`. The expected numbers below were worked out by hand from
//!    those equations (arithmetic in the comments), not by calling the code. T.871's
//!    4-digit coefficients and Kestrel's 6-digit ones (0.168736, …) differ by < 5·10⁻⁵,
//!    i.e. < 0.013 DN at 255, and none of these values lies within 0.013 of a rounding
//!    tie, so both give the same integers.
//! 2. OpenCV: `cv2.cvtColor(..., cv2.COLOR_RGB2YCrCb)` (channel order Y, Cr, Cb) on
//!    4096 seeded random colours. OpenCV computes in 14-bit fixed point, and derives Cr
//!    and Cb from the *rounded* Y (`Cr = round((R − Y)·0.713 + 128)`,
//!    `Cb = round((B − Y)·0.564 + 128)`), so its result may differ from the exact
//!    rounding by 1 DN: the rounded Y is off by ≤ ½, which moves Cr by ≤ 0.36 and Cb by
//!    ≤ 0.28, plus the 14-bit coefficient error (< 3·10⁻⁵ · 255 < 0.01 DN). So every
//!    channel must agree within ±1 DN, and Y (whose only error is the coefficients')
//!    must agree exactly except within 0.01 DN of a tie. The share of ±1 differences is
//!    printed. Skipped with a notice when `python3 -c "import cv2, numpy"` fails, unless
//!    `KESTREL_REQUIRE_OPENCV=1`.

use kestrel_types::{rgb_from_yuv, rng::Rng, yuv_from_rgb};
use kestrel_vision::yuv_from_rgb_fixed;

/// (RGB, T.871 Y'CbCr).
const T871: [([u8; 3], [u8; 3]); 6] = [
    // Y = 0.299·255 = 76.245 → 76; Cb = 128 − 0.1687·255 = 84.98 → 85;
    // Cr = 128 + 0.5·255 = 255.5 → 256 → clamped 255.
    ([255, 0, 0], [76, 85, 255]),
    // Y = 0.587·255 = 149.685 → 150; Cb = 128 − 0.3313·255 = 43.52 → 44;
    // Cr = 128 − 0.4187·255 = 21.23 → 21.
    ([0, 255, 0], [150, 44, 21]),
    // Y = 0.114·255 = 29.07 → 29; Cb = 128 + 127.5 = 255.5 → clamped 255;
    // Cr = 128 − 0.0813·255 = 107.27 → 107.
    ([0, 0, 255], [29, 255, 107]),
    // The weights sum to 1 (Y) and to 0 (Cb, Cr).
    ([255, 255, 255], [255, 128, 128]),
    ([0, 0, 0], [0, 128, 128]),
    // 50 % grey.
    ([128, 128, 128], [128, 128, 128]),
];

/// (Y'CbCr, T.871 inverse RGB).
const T871_INVERSE: [([u8; 3], [u8; 3]); 6] = [
    // R = 76 + 1.402·127 = 254.05 → 254; G = 76 + 0.3441·43 − 0.7141·127 = 0.11 → 0;
    // B = 76 − 1.772·43 = −0.20 → 0 (red does not come back exactly: Cr clipped at 255).
    ([76, 85, 255], [254, 0, 0]),
    // R = 150 − 1.402·107 = −0.01 → 0; G = 150 + 0.3441·84 + 0.7141·107 = 255.31 → 255;
    // B = 150 − 1.772·84 = 1.15 → 1.
    ([150, 44, 21], [0, 255, 1]),
    // R = 29 − 1.402·21 = −0.44 → 0; G = 29 − 0.3441·127 + 0.7141·21 = 0.30 → 0;
    // B = 29 + 1.772·127 = 254.04 → 254.
    ([29, 255, 107], [0, 0, 254]),
    ([255, 128, 128], [255, 255, 255]),
    ([0, 128, 128], [0, 0, 0]),
    ([128, 128, 128], [128, 128, 128]),
];

#[test]
fn forward_conversion_matches_t871_values() {
    for (rgb, want) in T871 {
        assert_eq!(
            yuv_from_rgb(rgb[0], rgb[1], rgb[2]),
            want,
            "yuv_from_rgb{rgb:?}"
        );
        assert_eq!(
            yuv_from_rgb_fixed(rgb[0], rgb[1], rgb[2]),
            want,
            "yuv_from_rgb_fixed{rgb:?}"
        );
    }
}

#[test]
fn inverse_conversion_matches_t871_values() {
    for (yuv, want) in T871_INVERSE {
        assert_eq!(
            rgb_from_yuv(yuv[0], yuv[1], yuv[2]),
            want,
            "rgb_from_yuv{yuv:?}"
        );
    }
}

/// Round trip RGB → Y'CbCr → RGB: each 8-bit rounding adds ≤ ½ DN of error in Y'CbCr,
/// which the inverse amplifies by at most its largest row sum of |coefficients|
/// (G: 1 + 0.344136 + 0.714136 = 2.06), so ≤ 1.03 DN, plus ½ for the final rounding:
/// |error| ≤ 1.53, i.e. ≤ 1 DN in integers — except where Cb or Cr clip at 0 or 255
/// (saturated colours such as pure red), which are excluded.
#[test]
fn round_trip_within_one_dn_where_nothing_clips() {
    let mut rng = Rng::new(601);
    let mut checked = 0;
    for _ in 0..20000 {
        let rgb = [0; 3].map(|_: u8| (rng.next_u64() % 256) as u8);
        let yuv = yuv_from_rgb(rgb[0], rgb[1], rgb[2]);
        if yuv[1..].iter().any(|&c| c == 0 || c == 255) {
            continue;
        }
        let back = rgb_from_yuv(yuv[0], yuv[1], yuv[2]);
        for k in 0..3 {
            assert!(
                (back[k] as i32 - rgb[k] as i32).abs() <= 1,
                "{rgb:?} → {yuv:?} → {back:?}"
            );
        }
        checked += 1;
    }
    assert!(checked > 15000);
}

fn opencv_available() -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import cv2, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var("KESTREL_REQUIRE_OPENCV").as_deref() != Ok("1"),
            "KESTREL_REQUIRE_OPENCV=1 but `python3 -c 'import cv2, numpy'` fails \
             (pip install opencv-python-headless numpy)"
        );
        {
            // Straight to stderr: the harness hides `eprintln!` of passing tests.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: python3 with cv2 and numpy not available"
            );
        }
    }
    ok
}

#[test]
fn forward_conversion_matches_opencv_within_its_fixed_point_rounding() {
    if !opencv_available() {
        return;
    }
    let mut rng = Rng::new(871);
    let colours: Vec<[u8; 3]> = (0..4096)
        .map(|_| [0; 3].map(|_: u8| (rng.next_u64() % 256) as u8))
        .collect();
    let input: String = colours
        .iter()
        .map(|c| format!("{} {} {}\n", c[0], c[1], c[2]))
        .collect();
    let script = "import sys, numpy as np, cv2\n\
        a = np.array([[int(x) for x in l.split()] for l in sys.stdin if l.strip()], np.uint8)\n\
        out = cv2.cvtColor(a.reshape(-1, 1, 3), cv2.COLOR_RGB2YCrCb).reshape(-1, 3)\n\
        sys.stdout.write(''.join('%d %d %d\\n' % tuple(r) for r in out))\n";
    let mut child = std::process::Command::new("python3")
        .args(["-c", script])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(input.as_bytes())
            .unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "the OpenCV script failed");
    let text = String::from_utf8(out.stdout).unwrap();
    let cv: Vec<[i32; 3]> = text
        .lines()
        .map(|l| {
            let v: Vec<i32> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    assert_eq!(cv.len(), colours.len());
    let mut off_by_one = [0usize; 3];
    for (c, ycrcb) in colours.iter().zip(&cv) {
        // OpenCV's order is Y, Cr, Cb; ours Y, Cb (U), Cr (V).
        let theirs = [ycrcb[0], ycrcb[2], ycrcb[1]];
        let ours = yuv_from_rgb(c[0], c[1], c[2]);
        assert_eq!(ours, yuv_from_rgb_fixed(c[0], c[1], c[2]));
        let y_exact = 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64;
        let near_tie = (y_exact.fract() - 0.5).abs() < 0.01;
        for k in 0..3 {
            let d = (ours[k] as i32 - theirs[k]).abs();
            assert!(
                d <= 1,
                "RGB {c:?}: ours {ours:?}, OpenCV (Y, Cb, Cr) {theirs:?}"
            );
            if k == 0 && !near_tie {
                assert_eq!(d, 0, "RGB {c:?}: Y {} vs OpenCV {}", ours[0], theirs[0]);
            }
            off_by_one[k] += d as usize;
        }
    }
    eprintln!(
        "OpenCV parity on {} colours: ±1 DN differences in Y {}, Cb {}, Cr {} \
         (OpenCV derives Cb/Cr from its rounded Y)",
        colours.len(),
        off_by_one[0],
        off_by_one[1],
        off_by_one[2]
    );
}
