//! The quality report's contents (`kestrel_calib::report`): the per-view CSV and the
//! coverage map's pixels, against hand-worked cases.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_calib::{CameraResult, Coverage, View, coverage_map, views_csv};
use kestrel_geometry::rigs::vga_intrinsics;
use nalgebra::Point2;

fn pixel(map: &kestrel_calib::RgbMap, x: usize, y: usize) -> [u8; 3] {
    let k = 3 * (y * map.width as usize + x);
    [map.rgb[k], map.rgb[k + 1], map.rgb[k + 2]]
}

/// 160×120 px: 16 × 12 cells of 10 px, one corner at (5, 5) in cell (0, 0), the most
/// observed cell: shade t = ln 2 / ln 2 = 1 → (40 + 215, 60 + 160, 0). Grid lines where
/// `x·cols mod width < cols`, i.e. every 10th column and row; the corner a white cross
/// on the pixel (⌊5 + 0.5⌋, ⌊5 + 0.5⌋).
#[test]
fn the_coverage_map_shades_cells_draws_the_grid_and_marks_corners() {
    let corners = vec![Point2::new(5.0, 5.0)];
    let cov = Coverage::new(160, 120, std::slice::from_ref(&corners));
    let map = coverage_map(&cov, &corners);
    assert_eq!((map.width, map.height), (160, 120));
    assert_eq!(map.rgb.len(), 3 * 160 * 120);
    assert_eq!(pixel(&map, 7, 7), [255, 220, 0], "the observed cell");
    assert_eq!(pixel(&map, 25, 25), [0, 0, 0], "an empty cell");
    for (x, y) in [(10, 3), (3, 10), (0, 0), (159, 110)] {
        assert_eq!(pixel(&map, x, y), [70, 70, 70], "grid at ({x}, {y})");
    }
    for (x, y) in [(5, 5), (4, 5), (6, 5), (5, 4), (5, 6)] {
        assert_eq!(pixel(&map, x, y), [255, 255, 255], "cross at ({x}, {y})");
    }
    assert_eq!(pixel(&map, 6, 6), [255, 220, 0], "beside the cross");
}

/// A 1280×960 image maps to 640×480 (at most 640 px wide), corners scaled with it.
#[test]
fn a_wide_image_is_scaled_to_640_px() {
    let corners = vec![Point2::new(101.0, 201.0)];
    let cov = Coverage::new(1280, 960, std::slice::from_ref(&corners));
    let map = coverage_map(&cov, &corners);
    assert_eq!((map.width, map.height), (640, 480));
    // (101.5, 201.5) / 2 → pixel (50, 100).
    assert_eq!(pixel(&map, 50, 100), [255, 255, 255]);
}

/// One row per view: file name (not path), found, RMS to 4 decimals or empty, the reason
/// quoted with its own quotes turned into `'`.
#[test]
fn the_views_csv_lists_every_view() {
    let view = |key: &str, corners: Result<Vec<Point2<f64>>, String>, rms_px| View {
        key: key.into(),
        file: format!("imgs/left/{key}.png").into(),
        corners,
        rms_px,
    };
    let cam = CameraResult {
        name: "left".into(),
        width: 640,
        height: 480,
        views: vec![
            view("01", Ok(vec![Point2::new(1.0, 2.0)]), Some(0.123456)),
            view("02", Err("no \"9x6\" board".into()), None),
        ],
        calibration: None,
        intrinsics: vga_intrinsics(60.0),
        source: "known.yaml".into(),
        quality: None,
    };
    assert_eq!(
        views_csv(&cam),
        "file,found,rms_px,reason\n01.png,true,0.1235,\"\"\n02.png,false,,\"no '9x6' board\"\n"
    );
    assert_eq!(cam.found_corners(), vec![Point2::new(1.0, 2.0)]);
}
