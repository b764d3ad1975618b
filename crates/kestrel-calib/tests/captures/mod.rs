//! Seeded synthetic captures with a known camera, one difficulty each (issue 14): the
//! shared generator of `tests/difficult_captures.rs` and `examples/speed_vs_opencv.rs`.
//!
//! Every capture set writes its images (PNG, or JPEG for the JPEG difficulty) into a
//! folder so that OpenCV (`tests/opencv/detect_folder.py`) reads exactly the same files.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use kestrel_calib::BoardSize;
use kestrel_sim::chessboard::{CaptureSettings, Chessboard, ChessboardRenderer};
use kestrel_types::Intrinsics;
use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// One difficulty of the issue, alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difficulty {
    /// VGA, a webcam-like lens blur (σ 0.8 px), the reference case.
    Clean,
    /// VGA, Gaussian lens blur σ = 2.5 px (10–90 % edge width 2.56σ = 6.4 px).
    GaussianBlur,
    /// VGA, linear motion blur of 9 px in a random direction per view.
    MotionBlur,
    /// VGA, linear motion blur of 16 px.
    HeavyMotionBlur,
    /// VGA, squares 95/150 grey levels lit from 45 % to 120 % across the image.
    LowContrastGradient,
    /// VGA, JPEG quality 40.
    Jpeg,
    /// VGA, a second board with the same inner corners and half-size squares in view.
    SecondBoard,
    /// 3840×2160, lens blur σ = 3 px (10–90 % edge width 7.7 px, the phones' 7–8 px).
    Soft4k,
    /// 1920×1080, mild blur (speed only).
    Hd1080,
}

impl Difficulty {
    /// All difficulties the tests check.
    pub const TESTED: [Difficulty; 7] = [
        Difficulty::Clean,
        Difficulty::GaussianBlur,
        Difficulty::MotionBlur,
        Difficulty::LowContrastGradient,
        Difficulty::Jpeg,
        Difficulty::SecondBoard,
        Difficulty::Soft4k,
    ];

    /// A short name (folder names, messages).
    pub fn name(self) -> &'static str {
        match self {
            Difficulty::Clean => "clean",
            Difficulty::GaussianBlur => "gaussian_blur",
            Difficulty::MotionBlur => "motion_blur",
            Difficulty::HeavyMotionBlur => "heavy_motion_blur",
            Difficulty::LowContrastGradient => "low_contrast_gradient",
            Difficulty::Jpeg => "jpeg",
            Difficulty::SecondBoard => "second_board",
            Difficulty::Soft4k => "soft_4k",
            Difficulty::Hd1080 => "hd_1080",
        }
    }

    /// The camera: a VGA webcam with strong barrel distortion (like OpenCV's samples),
    /// a 1080p action camera or a 4K phone.
    pub fn camera(self) -> Intrinsics {
        match self {
            Difficulty::Soft4k => Intrinsics {
                width: 3840,
                height: 2160,
                fx: 2900.0,
                fy: 2895.0,
                cx: 1915.0,
                cy: 1087.0,
                distortion: [-0.12, 0.05, 0.0004, -0.0003, 0.0],
            },
            Difficulty::Hd1080 => Intrinsics {
                width: 1920,
                height: 1080,
                fx: 1450.0,
                fy: 1447.0,
                cx: 957.0,
                cy: 542.0,
                distortion: [-0.26, 0.08, 0.0, 0.0, 0.0],
            },
            _ => Intrinsics {
                width: 640,
                height: 480,
                fx: 610.0,
                fy: 605.0,
                cx: 322.5,
                cy: 236.0,
                distortion: [-0.28, 0.11, 0.0012, -0.0008, -0.02],
            },
        }
    }

    /// The board asked for: 9×6 inner corners of 25 mm at VGA, 7×6 of 40 mm otherwise.
    pub fn board(self) -> Chessboard {
        let (cols, rows, square) = match self {
            Difficulty::Soft4k | Difficulty::Hd1080 => (7, 6, 0.04),
            _ => (9, 6, 0.025),
        };
        let (dark, bright) = match self {
            Difficulty::LowContrastGradient => (95, 150),
            _ => (30, 220),
        };
        Chessboard {
            inner_cols: cols,
            inner_rows: rows,
            square_m: square,
            margin_squares: 0.8,
            dark,
            bright,
        }
    }

    /// The board size for the detector.
    pub fn board_size(self) -> BoardSize {
        let b = self.board();
        BoardSize {
            cols: b.inner_cols,
            rows: b.inner_rows,
        }
    }

    /// Number of views rendered (fewer at 4K to keep the test run short).
    pub fn views(self) -> usize {
        match self {
            Difficulty::Soft4k | Difficulty::Hd1080 => 6,
            _ => 10,
        }
    }

    fn distance_m(self) -> (f64, f64) {
        match self {
            Difficulty::Soft4k => (0.9, 1.6),
            Difficulty::Hd1080 => (0.7, 1.2),
            _ => (0.35, 0.6),
        }
    }

    fn settings(self, rng: &mut Rng) -> CaptureSettings {
        // 2×2 sub-samples: every capture is blurred by ≥ 0.7 px, which hides the
        // difference to finer anti-aliasing (and halves the render time of the tests).
        let base = CaptureSettings {
            background: 120,
            supersample: 2,
            blur_px: 0.8,
            noise_std: 2.0,
            ..CaptureSettings::default()
        };
        match self {
            Difficulty::Clean | Difficulty::SecondBoard => base,
            Difficulty::GaussianBlur => CaptureSettings {
                blur_px: 2.5,
                ..base
            },
            Difficulty::MotionBlur => CaptureSettings {
                motion_px: 9.0,
                motion_angle_rad: rng.range(0.0, std::f64::consts::PI),
                ..base
            },
            Difficulty::HeavyMotionBlur => CaptureSettings {
                motion_px: 16.0,
                motion_angle_rad: rng.range(0.0, std::f64::consts::PI),
                ..base
            },
            Difficulty::LowContrastGradient => CaptureSettings {
                light_gain: [0.45, 1.2],
                light_angle_rad: rng.range(0.0, std::f64::consts::TAU),
                ..base
            },
            Difficulty::Jpeg => CaptureSettings {
                blur_px: 0.7,
                ..base
            },
            Difficulty::Soft4k => CaptureSettings {
                blur_px: 3.0,
                supersample: 1,
                ..base
            },
            Difficulty::Hd1080 => CaptureSettings {
                blur_px: 1.2,
                supersample: 1,
                ..base
            },
        }
    }
}

/// The second board of [`Difficulty::SecondBoard`]: the same 9×6 inner corners with
/// 12.5 mm squares, on a wall 1 m away, upper left of the view.
pub fn second_board() -> (Chessboard, Isometry3<f64>) {
    let b = Chessboard {
        inner_cols: 9,
        inner_rows: 6,
        square_m: 0.0125,
        margin_squares: 0.8,
        dark: 30,
        bright: 220,
    };
    let pose = Isometry3::from_parts(
        Translation3::new(-0.36, -0.3, 1.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.25, 0.05)),
    );
    (b, pose)
}

/// A rendered capture set.
pub struct CaptureSet {
    /// What was rendered.
    pub difficulty: Difficulty,
    /// The true camera.
    pub camera: Intrinsics,
    /// The image files, in view order.
    pub files: Vec<PathBuf>,
    /// True pixel of every inner corner of the board asked for, per view.
    pub truth: Vec<Vec<Point2<f64>>>,
}

/// Renders the views of one difficulty into `dir` (created), seeded by `seed`.
pub fn render_set(difficulty: Difficulty, dir: &Path, seed: u64) -> CaptureSet {
    std::fs::create_dir_all(dir).unwrap();
    let camera = difficulty.camera();
    let board = difficulty.board();
    let r = ChessboardRenderer::new(&camera);
    let mut rng = Rng::new(seed);
    let border = 0.02 * camera.width as f64;
    let poses = r.random_poses(
        &board,
        difficulty.views(),
        difficulty.distance_m(),
        border,
        &mut rng,
    );
    assert_eq!(poses.len(), difficulty.views(), "poses for {difficulty:?}");
    let mut files = Vec::new();
    let mut truth = Vec::new();
    for (v, pose) in poses.iter().enumerate() {
        let settings = difficulty.settings(&mut rng);
        let mut boards = vec![(board, *pose)];
        if difficulty == Difficulty::SecondBoard {
            boards.push(second_board());
        }
        let px = r.render_capture(&boards, &settings, &mut rng);
        let img = image::GrayImage::from_raw(camera.width, camera.height, px).unwrap();
        let file = if difficulty == Difficulty::Jpeg {
            let f = dir.join(format!("view{v:02}.jpg"));
            let mut out = std::io::BufWriter::new(std::fs::File::create(&f).unwrap());
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 40)
                .encode_image(&img)
                .unwrap();
            f
        } else {
            let f = dir.join(format!("view{v:02}.png"));
            img.save(&f).unwrap();
            f
        };
        files.push(file);
        truth.push(
            r.corner_pixels(&board, pose)
                .into_iter()
                .map(|p| p.unwrap())
                .collect(),
        );
    }
    CaptureSet {
        difficulty,
        camera,
        files,
        truth,
    }
}

/// OpenCV's result on one folder (`tests/opencv/detect_folder.py`), or `None` when
/// python3 with cv2 is missing (a visible notice; a failure when
/// `KESTREL_REQUIRE_OPENCV=1`).
pub fn opencv_on_folder(dir: &Path, board: BoardSize, repeats: usize) -> Option<serde_json::Value> {
    let has_cv = std::process::Command::new("python3")
        .args(["-c", "import cv2, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !has_cv {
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
                "SKIPPED (OpenCV comparison): python3 with cv2 and numpy not available"
            );
        }
        return None;
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/opencv/detect_folder.py");
    let out = dir.join("opencv.json");
    let st = std::process::Command::new("python3")
        .arg(&script)
        .arg(dir)
        .arg(format!("{}x{}", board.cols, board.rows))
        .arg(&out)
        .arg(repeats.to_string())
        .status()
        .unwrap();
    assert!(st.success(), "detect_folder.py failed on {}", dir.display());
    let text = std::fs::read_to_string(&out).unwrap();
    Some(serde_json::from_str(&text).unwrap())
}
