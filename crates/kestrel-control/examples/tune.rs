//! Quick tuning run (not a test): the three flight controllers on the simulator's plant
//! with noisy-truth vision (no rendering; the closed-loop tests' `support`), two seeds.
//!
//! ```sh
//! cargo run --release -p kestrel-control --example tune -- [seconds] [push]
//! ```
//! `GAINS=tuned|paper|tvo` sets every controller's gains (`NOCOMP` then turns the
//! complementary filter's delay compensation off); `push`: 2 N × 0.2 s along y at 20 s.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../tests/support/mod.rs"]
mod support;

use kestrel_control::metrics::*;
use kestrel_control::*;
use kestrel_sim::scenario::Push;
use kestrel_types::FlightController;
use support::{Outages, fly, hover, track, vehicle};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).map_or(40.0, |s| s.parse().unwrap());
    let push = args.get(2).is_some_and(|s| s == "push");
    let gains = match std::env::var("GAINS").as_deref() {
        Ok("tuned") => Some(Gains::tuned()),
        Ok("paper") => Some(Gains::paper()),
        Ok("tvo") => Some(Gains::tuned_vision_only()),
        _ => None,
    };
    for seed in [1u64, 2] {
        let mut s = hover(secs, seed);
        if push {
            s.pushes.push(Push {
                t_s: 20.0,
                duration_s: 0.2,
                force_n: [0.0, 2.0, 0.0],
            });
        }
        let vehicle = vehicle(&s);
        let mut vo = VisionOnlyConfig {
            vehicle,
            ..Default::default()
        };
        let mut co = ComplementaryConfig {
            vehicle,
            ..Default::default()
        };
        let mut ek = EkfControllerConfig {
            vehicle,
            ..Default::default()
        };
        if let Some(g) = gains {
            vo.gains = g;
            co.gains = g;
            ek.gains = g;
            co.compensate_delay = std::env::var("NOCOMP").is_err();
        }
        let mut ctls: Vec<(&str, Box<dyn FlightController>)> = vec![
            (
                "vision-only",
                Box::new(VisionOnlyController::new(vo).unwrap()),
            ),
            (
                "complementary",
                Box::new(ComplementaryController::new(co).unwrap()),
            ),
            ("ekf", Box::new(EkfController::new(ek).unwrap())),
        ];
        for (name, c) in ctls.iter_mut() {
            let log = fly(&s, c.as_mut(), &Outages::default());
            let samples = track(&log);
            let h = hover_metrics(&samples, 5.0, if push { 19.9 } else { secs }).unwrap();
            let d = if push {
                disturbance_metrics(&samples, 20.0, secs, 0.05, 1.0)
            } else {
                None
            };
            let after_5s = || log.iter().filter(|l| l.track.t_s > 5.0);
            let ep = rms(after_5s().filter_map(|l| {
                l.estimate.map(|e| {
                    ((e.position_m - nalgebra::Vector3::from(l.track.position_m)).xy()).norm()
                })
            }))
            .unwrap_or(f64::NAN);
            let ev = rms(after_5s().filter_map(|l| {
                l.estimate.map(|e| {
                    ((e.velocity_m_s - nalgebra::Vector3::from(l.velocity_m_s)).xy()).norm()
                })
            }))
            .unwrap_or(f64::NAN);
            let vv = rms(after_5s().map(|l| nalgebra::Vector3::from(l.velocity_m_s).xy().norm()))
                .unwrap_or(f64::NAN);
            print!("est_p {ep:.4} est_v {ev:.4} |v| {vv:.4} ");
            println!(
                "seed {seed} {name:14} rms_xy {:.4} rms_z {:.4} p2p {:.4} dist {:?}",
                h.rms_xy_m, h.rms_z_m, h.p2p_xy_m, d
            );
        }
    }
}
