//! Helpers shared by the integration tests: the HOAP-3 arms and random in-limit postures.
#![allow(dead_code, unreachable_pub)]

use arm_planner::{ArmChain, ArmVector, Hoap3Arms};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

pub fn arms() -> Hoap3Arms {
    Hoap3Arms::hoap3().expect("embedded HOAP-3 model")
}

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

/// A posture drawn uniformly inside the limits shrunk by `margin`.
pub fn random_q<C: ArmChain + ?Sized>(chain: &C, rng: &mut StdRng, margin: f64) -> ArmVector {
    let limits = chain.limits();
    ArmVector::from_fn(|i, _| rng.random_range(limits[i].lower_rad + margin..limits[i].upper_rad - margin))
}
