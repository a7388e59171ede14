//! Helpers shared by the test modules: random in-limit configurations and finite-difference derivatives.

use hoap3_kinematics::nalgebra::{Isometry3, Matrix6xX, Vector3};
use hoap3_kinematics::{FrameIndex, Robot};
use rand::{rngs::StdRng, Rng, SeedableRng};

pub(crate) fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

/// A configuration drawn uniformly within every joint's limits.
pub(crate) fn random_q(robot: &Robot, rng: &mut StdRng) -> Vec<f64> {
    robot
        .joints()
        .iter()
        .map(|j| rng.random_range(j.limits().lower_rad..=j.limits().upper_rad))
        .collect()
}

/// Central-difference Jacobian of a frame (linear velocity of its origin, angular velocity, root frame).
pub(crate) fn numeric_jacobian(robot: &Robot, q: &[f64], frame: FrameIndex) -> Matrix6xX<f64> {
    let h = 1e-6;
    let mut jacobian = Matrix6xX::zeros(q.len());
    for i in 0..q.len() {
        let mut plus = q.to_vec();
        let mut minus = q.to_vec();
        plus[i] += h;
        minus[i] -= h;
        let a: Isometry3<f64> = robot.frame_pose(&plus, frame).expect("pose");
        let b: Isometry3<f64> = robot.frame_pose(&minus, frame).expect("pose");
        let linear = (a.translation.vector - b.translation.vector) / (2.0 * h);
        // R(q+h) R(q-h)^T = exp(2h [w]) with w in the root frame.
        let angular: Vector3<f64> = (a.rotation * b.rotation.inverse()).scaled_axis() / (2.0 * h);
        jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&linear);
        jacobian.fixed_view_mut::<3, 1>(3, i).copy_from(&angular);
    }
    jacobian
}
