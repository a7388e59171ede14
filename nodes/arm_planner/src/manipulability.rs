//! Yoshikawa manipulability `w = sqrt(det(J J^T))` over the task rows actually used.
//!
//! A HOAP-3 arm has five joints, so over the full 6-D pose `det(J J^T)` is always zero. Arm selection scores on
//! the grasp task, [`TaskSpace::PositionAxis`]: the three position rows plus the two rows of angular velocity
//! perpendicular to the approach axis (the rotation about the approach axis is free). That task is square
//! (5 x 5), so `w = |det J_task|`; it is zero exactly where the arm loses the ability to move the tool point or to
//! tilt the approach axis in some direction. [`TaskSpace::Position`] (3 x 5) is available as well.
use nalgebra::{DMatrix, Isometry3, Unit, Vector3};

use crate::chain::{ArmChain, ArmJacobian, ArmVector};
use crate::task::{perpendicular_pair, TaskSpace};

/// The task rows of `jac` (LOCAL_WORLD_ALIGNED, at a tool pose with orientation `tool`) for `task`, as an
/// `r x 5` matrix: position rows, then the angular rows projected on the plane perpendicular to the current
/// approach axis.
#[must_use]
pub fn task_jacobian(task: &TaskSpace, tool: &Isometry3<f64>, jac: &ArmJacobian) -> DMatrix<f64> {
    let rows = task.rows();
    let mut out = DMatrix::zeros(rows, jac.ncols());
    out.rows_mut(0, 3).copy_from(&jac.fixed_rows::<3>(0));
    match task {
        TaskSpace::Position => {}
        TaskSpace::PositionAxis { tool_axis } => {
            let a = tool.rotation * tool_axis.into_inner();
            let (u, v) = perpendicular_pair(&a);
            let j_o = jac.fixed_rows::<3>(3);
            out.row_mut(3).copy_from(&(u.transpose() * j_o));
            out.row_mut(4).copy_from(&(v.transpose() * j_o));
        }
        TaskSpace::Pose => out.rows_mut(3, 3).copy_from(&jac.fixed_rows::<3>(3)),
    }
    out
}

/// `sqrt(det(J J^T))` of a task Jacobian (0 when rank-deficient; tiny negative determinants from rounding too).
#[must_use]
pub fn yoshikawa(j: &DMatrix<f64>) -> f64 {
    let det = (j * j.transpose()).determinant();
    det.max(0.0).sqrt()
}

/// Manipulability of `chain` at `q` over `task`.
#[must_use]
pub fn manipulability<C: ArmChain + ?Sized>(chain: &C, q: &ArmVector, task: &TaskSpace) -> f64 {
    let (tool, jac) = chain.forward(q);
    yoshikawa(&task_jacobian(task, &tool, &jac))
}

/// The grasp task used for scoring, for a given approach axis in the tool frame.
#[must_use]
pub fn grasp_task(tool_axis: Vector3<f64>) -> TaskSpace {
    TaskSpace::PositionAxis { tool_axis: Unit::new_normalize(tool_axis) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_chain::hoap3_like_arm;

    #[test]
    fn stretched_arm_is_singular_and_bent_arm_is_not() {
        let chain = hoap3_like_arm(1.0);
        let task = grasp_task(Vector3::x());
        // Elbow straight: the tool point cannot move along the arm.
        let straight = ArmVector::new(-0.5, 0.3, 0.2, 0.0, 0.1);
        let bent = ArmVector::new(-0.5, 0.3, 0.2, -1.2, 0.1);
        let w_straight = manipulability(&chain, &straight, &task);
        let w_bent = manipulability(&chain, &bent, &task);
        assert!(w_straight < 1e-9, "{w_straight}");
        assert!(w_bent > 1e-4, "{w_bent}");
        assert!(manipulability(&chain, &straight, &TaskSpace::Position) < 1e-9);
    }

    #[test]
    fn full_pose_manipulability_of_a_five_joint_arm_is_zero() {
        let chain = hoap3_like_arm(-1.0);
        let q = ArmVector::new(-0.5, -0.3, 0.2, -1.0, 0.1);
        assert!(manipulability(&chain, &q, &TaskSpace::Pose) < 1e-12);
    }

    #[test]
    fn five_row_score_does_not_depend_on_the_perpendicular_basis() {
        // |det| is invariant to the choice of (u, v): rotate them and compare.
        let chain = hoap3_like_arm(1.0);
        let q = ArmVector::new(-0.9, 0.5, -0.4, -0.8, 0.6);
        let (tool, jac) = chain.forward(&q);
        let task = grasp_task(Vector3::x());
        let w = yoshikawa(&task_jacobian(&task, &tool, &jac));
        let a = tool.rotation * Vector3::x();
        let (u, v) = perpendicular_pair(&a);
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        let (u2, v2) = (u * c + v * s, v * c - u * s);
        let mut j = DMatrix::zeros(5, 5);
        j.rows_mut(0, 3).copy_from(&jac.fixed_rows::<3>(0));
        j.row_mut(3).copy_from(&(u2.transpose() * jac.fixed_rows::<3>(3)));
        j.row_mut(4).copy_from(&(v2.transpose() * jac.fixed_rows::<3>(3)));
        assert!((yoshikawa(&j) - w).abs() < 1e-12 * w.max(1.0));
    }
}
