#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `find_chessboard` on the views the simulated calibration renders: every board it
//! returns has its corners where the board is (the true projection), never a board found
//! with misplaced corners. Oracle: the renderer's pose and the pinhole projection of the
//! board's corners, not the detector.

use kestrel_calib::{BoardSize, DetectParams, GrayImage};
use kestrel_eval::accuracy::Alignment;
use kestrel_eval::calibration::{CalibSettings, stereo_poses};
use kestrel_sim::chessboard::ChessboardRenderer;
use kestrel_types::rng::Rng;
use nalgebra::Point3;

#[test]
fn boards_two_to_three_and_a_half_metres_away_are_found_where_they_are() {
    let (mut found, mut wrong, mut worst) = (0usize, Vec::new(), 0.0f64);
    let mut total = 0usize;
    for (alignment, seed) in [(Alignment::Converging, 1u64), (Alignment::Parallel, 2)] {
        let rig = alignment.rig();
        let settings = CalibSettings {
            stereo_views: 24,
            ..CalibSettings::webcam(seed)
        };
        let b = settings.board;
        let size = BoardSize {
            cols: b.inner_cols,
            rows: b.inner_rows,
        };
        let obj = size.object_points(b.square_m);
        let mut rng = Rng::derive(seed, 0xB0A4D);
        for (v, ref_from_board) in stereo_poses(&rig, &settings, &mut rng).iter().enumerate() {
            for cam in &rig.cameras {
                total += 1;
                let r = ChessboardRenderer::new(&cam.intrinsics);
                let cam_from_board = cam.cam_from_ref * ref_from_board;
                let px = r.render(&b, &cam_from_board, &settings.view, &mut rng);
                let k = &cam.intrinsics;
                let img = GrayImage::from_gray8(k.width as usize, k.height as usize, &px).unwrap();
                let Ok(corners) =
                    kestrel_calib::find_chessboard(&img, size, &DetectParams::default())
                else {
                    continue;
                };
                found += 1;
                let err = corners
                    .iter()
                    .zip(&obj)
                    .map(|(c, o)| {
                        let p = cam_from_board * Point3::new(o.x, o.y, 0.0);
                        let t = kestrel_geometry::project_point(k, &p).unwrap();
                        (c - t).norm()
                    })
                    .fold(0.0f64, f64::max);
                worst = worst.max(err);
                // Corner noise here is ≈ 0.05 px; a corner 1 px off is 20 σ away.
                if err > 1.0 {
                    wrong.push(format!(
                        "{} view {v} camera {}: {err:.1} px",
                        alignment.name(),
                        cam.name
                    ));
                }
            }
        }
    }
    eprintln!("found {found} of {total} boards; worst corner {worst:.3} px; misplaced: {wrong:?}");
    assert!(
        wrong.is_empty(),
        "boards returned with misplaced corners: {wrong:?}"
    );
    assert!(found * 10 >= total * 9, "found only {found} of {total}");
}
