//! Triangulation + pose for one frame of the paper's set-up: 4 markers, 2 VGA cameras
//! (60° HFOV, 1.4 m baseline, 15° converging), the quadcopter ≈ 2.6 m away.
//! Baselines in the same run: the paper's linear triangulation alone, and the pose alone;
//! group `parts` splits the linear step into undistortion and the 4×4 eigen-solve.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_geometry::cameras_from_rig;
use kestrel_geometry::rigs::{paper_rig, paper_rig_convergence_point, quad_markers_in_body};
use kestrel_geometry::{
    Camera, TriangulationConfig, View, body_pose_from_markers, triangulate, triangulate_linear,
    triangulate_linear_normalized,
};
use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector2};

struct Scene {
    cams: Vec<Camera>,
    body: [Point3<f64>; 4],
    pixels: [[Point2<f64>; 2]; 4],
}

fn scene() -> Scene {
    let mut cams = cameras_from_rig(&paper_rig());
    for c in &mut cams {
        c.intrinsics.distortion = [-0.12, 0.05, 0.0005, -0.0003, 0.0];
    }
    let body = quad_markers_in_body(0.25);
    let ref_from_body = Isometry3::from_parts(
        Translation3::from(paper_rig_convergence_point().coords),
        UnitQuaternion::from_euler_angles(-1.2, 0.1, 0.4),
    );
    let mut rng = Rng::new(7);
    let pixels = body.map(|p| {
        let p_ref = ref_from_body * p;
        [0, 1].map(|c| {
            cams[c].project(&p_ref).unwrap()
                + Vector2::new(rng.gauss(0.0, 0.1), rng.gauss(0.0, 0.1))
        })
    });
    Scene { cams, body, pixels }
}

fn bench(c: &mut Criterion) {
    let s = scene();
    let cfg = TriangulationConfig::default();
    let views = |m: usize| {
        [
            View {
                camera: &s.cams[0],
                center_px: s.pixels[m][0],
            },
            View {
                camera: &s.cams[1],
                center_px: s.pixels[m][1],
            },
        ]
    };
    let mut g = c.benchmark_group("frame_4_markers_2_cams");
    g.bench_function("baseline_linear_triangulation_only", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for m in 0..4 {
                acc += triangulate_linear(black_box(&views(m))).unwrap().z;
            }
            acc
        })
    });
    g.bench_function("triangulate_refined_checked", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for m in 0..4 {
                acc += triangulate(black_box(&views(m)), &cfg)
                    .unwrap()
                    .point_in_ref
                    .z;
            }
            acc
        })
    });
    let measured: Vec<Option<Point3<f64>>> = (0..4)
        .map(|m| Some(triangulate(&views(m), &cfg).unwrap().point_in_ref))
        .collect();
    g.bench_function("pose_helper_point_only", |b| {
        b.iter(|| body_pose_from_markers(black_box(&s.body), black_box(&measured)).unwrap())
    });
    g.bench_function("triangulate_plus_pose", |b| {
        b.iter(|| {
            let mut m3 = [None; 4];
            for (m, slot) in m3.iter_mut().enumerate() {
                *slot = Some(
                    triangulate(black_box(&views(m)), &cfg)
                        .unwrap()
                        .point_in_ref,
                );
            }
            body_pose_from_markers(&s.body, &m3).unwrap()
        })
    });
    g.finish();

    let mut parts = c.benchmark_group("parts");
    parts.bench_function("undistort_8_pixels", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for m in 0..4 {
                for (k, cam) in s.cams.iter().enumerate() {
                    acc += cam.undistort_pixel(black_box(s.pixels[m][k])).unwrap().x;
                }
            }
            acc
        })
    });
    let poses = [s.cams[0].cam_from_ref, s.cams[1].cam_from_ref];
    let xy: Vec<[Point2<f64>; 2]> = (0..4)
        .map(|m| [0, 1].map(|k| s.cams[k].undistort_pixel(s.pixels[m][k]).unwrap()))
        .collect();
    parts.bench_function("linear_eigen_4_points", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for o in &xy {
                acc += triangulate_linear_normalized(black_box(&poses), black_box(o))
                    .unwrap()
                    .z;
            }
            acc
        })
    });
    parts.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
