//! Shared helpers for this crate's unit tests.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_types::rng::Rng;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use proptest::test_runner::{Config, RngSeed};

/// A deterministic proptest configuration: fixed seed, no persistence files.
pub fn prop_config(cases: u32, seed: u64) -> Config {
    Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed),
        ..Config::default()
    }
}

/// A uniformly distributed random rotation (normalised 4-D Gaussian).
pub fn random_rotation(rng: &mut Rng) -> UnitQuaternion<f64> {
    loop {
        let q = Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
        if q.norm() > 1e-3 {
            return UnitQuaternion::new_normalize(q);
        }
    }
}

/// A random vector with components uniform in `[-a, a]`.
pub fn random_vec(rng: &mut Rng, a: f64) -> Vector3<f64> {
    Vector3::new(rng.range(-a, a), rng.range(-a, a), rng.range(-a, a))
}

/// A random rigid transform: uniform rotation, translation components in `[-a, a]`.
pub fn random_isometry(rng: &mut Rng, a: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(random_vec(rng, a)), random_rotation(rng))
}
