//! Quick tuning run on the testbed (not a test).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use kestrel_control::metrics::*;
use kestrel_control::testbed::*;
use kestrel_control::*;
use kestrel_types::FlightController;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).map_or(40.0, |s| s.parse().unwrap());
    let mut cfg = TestbedConfig::default();
    let push = args.get(2).is_some_and(|s| s == "push");
    if push {
        cfg.pushes.push(Push {
            t_s: 20.0,
            duration_s: 0.2,
            force_n: [0.0, 2.0, 0.0],
        });
    }
    let gains = match std::env::var("GAINS").as_deref() {
        Ok("tuned") => Some(Gains::tuned()),
        Ok("paper") => Some(Gains::paper()),
        Ok("tvo") => Some(Gains::tuned_vision_only()),
        _ => None,
    };
    for seed in [1u64, 2] {
        let mut vo = VisionOnlyConfig::default();
        let mut co = ComplementaryConfig::default();
        let mut ek = EkfControllerConfig::default();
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
            let log = run(&cfg, c.as_mut(), secs, seed);
            let s: Vec<_> = log.iter().map(|l| l.track).collect();
            let h = hover_metrics(&s, 5.0, if push { 19.9 } else { secs }).unwrap();
            let d = if push {
                disturbance_metrics(&s, 20.0, secs, 0.05, 1.0)
            } else {
                None
            };
            let ep = rms(log.iter().filter(|l| l.track.t_s > 5.0).filter_map(|l| {
                l.estimate.map(|e| {
                    ((e.position_m - nalgebra::Vector3::from(l.track.position_m)).xy()).norm()
                })
            }))
            .unwrap_or(f64::NAN);
            let ev = rms(log.iter().filter(|l| l.track.t_s > 5.0).filter_map(|l| {
                l.estimate.map(|e| {
                    ((e.velocity_m_s - nalgebra::Vector3::from(l.velocity_m_s)).xy()).norm()
                })
            }))
            .unwrap_or(f64::NAN);
            let vv = rms(log
                .iter()
                .filter(|l| l.track.t_s > 5.0)
                .map(|l| nalgebra::Vector3::from(l.velocity_m_s).xy().norm()))
            .unwrap_or(f64::NAN);
            print!("est_p {ep:.4} est_v {ev:.4} |v| {vv:.4} ");
            println!(
                "seed {seed} {name:14} rms_xy {:.4} rms_z {:.4} p2p {:.4} dist {:?}",
                h.rms_xy_m, h.rms_z_m, h.p2p_xy_m, d
            );
        }
    }
}
