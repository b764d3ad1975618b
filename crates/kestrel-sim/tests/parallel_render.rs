//! The simulator's cameras rendered side by side (one thread each) give the frames, and
//! so the flight, that rendering them one after the other gives.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_sim::render::{MarkerRenderer, RenderConfig};
use kestrel_sim::runner::{
    CameraExposure, LinkPdController, Vision, render_track_vision, run_with_vision, streams,
};
use kestrel_sim::scenario::Scenario;
use kestrel_types::rng::Rng;

/// A short hover with the default (webcam) camera and free-running cameras.
fn hover(seconds: f64) -> Scenario {
    let mut s = Scenario::builtin("hover").unwrap();
    s.duration_s = seconds;
    s
}

#[test]
fn side_by_side_frames_are_the_frames_one_after_the_other_gives() {
    // Given the scenario's cameras, each its own renderer fed the renders' stream in
    // camera order (what the simulator did before it rendered them side by side),
    let s = hover(1.0);
    let rig = s.rig();
    let body = s.body();
    let configs = kestrel_sim::runner::RenderTrackVision::render_configs(&s);
    let mut rng = Rng::derive(s.seed, streams::RENDER);
    let mut serial: Vec<MarkerRenderer> = rig
        .cameras
        .iter()
        .zip(&configs)
        .enumerate()
        .map(|(i, (cam, cfg))| {
            MarkerRenderer::new(
                cam,
                &body,
                RenderConfig {
                    camera_index: i,
                    ..cfg.clone()
                },
            )
            .unwrap()
        })
        .collect();
    // when the simulator's vision renders three frame sets at capture times that
    // differ per camera, side by side,
    let mut vision = render_track_vision(&s).unwrap();
    let pose = s.true_ref_from_world();
    let poses = vec![pose; s.camera.exposure_samples.max(1)];
    for seq in 1..=3u64 {
        let t_ns = seq * 66_666_667;
        let exposures: Vec<CameraExposure<'_>> = (0..rig.cameras.len())
            .map(|c| CameraExposure {
                t_ns: t_ns + c as u64 * 16_666_667,
                ref_from_body_over_exposure: &poses,
            })
            .collect();
        vision.capture_skewed(seq, &exposures).unwrap();
        // then every camera's frame is byte for byte the one rendered alone, in order.
        let set = vision.frames_mut().unwrap();
        for (c, r) in serial.iter_mut().enumerate() {
            let (want, _) = r.render(&poses, &mut rng, exposures[c].t_ns, seq).unwrap();
            let got = set.slots[c].frame.as_ref().unwrap();
            assert_eq!(got.t_ns, want.t_ns, "set {seq}, camera {c}");
            assert!(
                got.data == want.data,
                "set {seq}, camera {c}: frames differ"
            );
        }
    }
}

#[test]
fn a_flight_rendered_side_by_side_is_the_flight_rendered_on_one_thread() {
    // Given the same scenario flown twice, the cameras side by side and on one thread,
    let s = hover(2.0);
    let fly = |parallel: bool| {
        let mut v = render_track_vision(&s).unwrap();
        v.set_parallel_render(parallel);
        let mut c = LinkPdController::new(s.vehicle.mass_kg);
        run_with_vision(&s, &mut c, &mut v, &mut |_| {}).unwrap()
    };
    let (side_by_side, one_thread) = (fly(true), fly(false));
    // then every record is the same (poses, detections, commands, states).
    assert!(!side_by_side.poses.is_empty());
    assert_eq!(side_by_side.detections, one_thread.detections);
    assert_eq!(side_by_side.poses, one_thread.poses);
    assert_eq!(side_by_side, one_thread);
}
