//! Cost of one second of flight (1000 IMU ticks + 15 delayed vision fusions) per estimator;
//! the complementary filter is the simple baseline the EKF is compared against.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel_control::{
    ComplementaryConfig, ComplementaryController, EkfController, EkfControllerConfig,
};
use kestrel_types::{
    AttitudeEstimate, FlightController, ImuSample, LinkMessage, OnboardInput, Setpoint,
};
use nalgebra::{Isometry3, Vector3};

fn one_second(c: &mut dyn FlightController, t0_ns: u64) {
    for k in 0..1000u64 {
        let t_ns = t0_ns + k * 1_000_000;
        if k % 67 == 0 {
            let msg = LinkMessage {
                t_capture_ns: t_ns.saturating_sub(115_000_000),
                t_sent_ns: t_ns,
                world_from_body: Some(Isometry3::translation(0.001 * (k as f64).sin(), 0.0, 0.0)),
                setpoint: Setpoint {
                    position_m: Vector3::zeros(),
                    yaw_rad: 0.0,
                },
            };
            c.on_link(t_ns, &msg);
        }
        let input = OnboardInput {
            imu: ImuSample {
                t_ns,
                seq: k,
                gyro_rad_s: Vector3::zeros(),
                accel_m_s2: Vector3::new(0.01, -0.02, -9.81),
            },
            attitude: AttitudeEstimate {
                t_ns,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                yaw_rad: 0.0,
            },
        };
        std::hint::black_box(c.step(&input));
    }
}

fn bench(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("one_second_of_flight");
    g.bench_function("complementary", |b| {
        let mut c = ComplementaryController::new(ComplementaryConfig::default()).unwrap();
        one_second(&mut c, 0);
        let mut t = 1_000_000_000;
        b.iter(|| {
            one_second(&mut c, t);
            t += 1_000_000_000;
        })
    });
    g.bench_function("ekf", |b| {
        let mut c = EkfController::new(EkfControllerConfig::default()).unwrap();
        one_second(&mut c, 0);
        let mut t = 1_000_000_000;
        b.iter(|| {
            one_second(&mut c, t);
            t += 1_000_000_000;
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
