//! Leg IK round trip over random in-limit postures: q -> FK -> IK -> the same q.

mod common;

use gait_planner::joints::{JointLimits, LEFT_LEG_START, RIGHT_LEG_START};
use gait_planner::leg_ik::{leg_fk, leg_ik, Transform};
use gait_planner::{LegGeometry, Side};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Keep away from the straight knee, where IK is singular and many hip-pitch / ankle-pitch
/// pairs give the same pose.
const MIN_KNEE_RAD: f64 = 0.15;

#[test]
fn random_in_limit_leg_postures_round_trip() {
    let g = LegGeometry::hoap3();
    let limits = JointLimits::hoap3_reference();
    let mut rng = StdRng::seed_from_u64(0x4f41_5033);
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        for (side, start) in [(Side::Left, LEFT_LEG_START), (Side::Right, RIGHT_LEG_START)] {
            let mut q = [0.0; 6];
            for (j, qj) in q.iter_mut().enumerate() {
                let l = limits.joints[start + j];
                let lo = if j == 3 { l.lower_rad.max(MIN_KNEE_RAD) } else { l.lower_rad };
                *qj = rng.random_range(lo..l.upper_rad);
            }
            // A random pelvis pose in the world: the solution must not depend on it.
            let pelvis = Transform {
                rotation: gait_planner::leg_ik::rot_z(rng.random_range(-3.0..3.0))
                    * gait_planner::leg_ik::rot_y(rng.random_range(-0.3..0.3)),
                translation: nalgebra::Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.3),
            };
            let sole = pelvis.compose(&leg_fk(&g, side, &q));
            let back = leg_ik(&g, side, &pelvis, &sole).unwrap_or_else(|e| panic!("{q:?}: {e}"));
            for (a, b) in q.iter().zip(&back) {
                worst = worst.max((a - b).abs());
            }
            assert!(q.iter().zip(&back).all(|(a, b)| (a - b).abs() < 1e-8), "{side:?} {q:?} -> {back:?}");
        }
    }
    assert!(worst < 1e-8, "worst joint error {worst}");
}
