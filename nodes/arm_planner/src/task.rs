//! Task spaces a five-joint arm can be asked to track, and the task rows (Jacobian and error) each one uses.
//!
//! A HOAP-3 arm has five joints, so a full 6-D pose task has `det(J J^T) = 0` and is generally unreachable.
//! The grasp planner uses [`TaskSpace::PositionAxis`]: the tool point's position plus the direction of one tool
//! axis (the approach axis), which is 3 + 2 = 5 rows, a square task. Rotation about the approach axis is left
//! free. [`TaskSpace::Pose`] exists for targets known to be reachable (for instance from forward kinematics).
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

use crate::chain::ArmJacobian;
use crate::dls::{TaskJacobian, TaskVector};
use crate::quat_error::orientation_error;

/// Which part of the tool pose the solver drives to the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskSpace {
    /// Tool point position only (3 rows; two joints of redundancy).
    Position,
    /// Tool point position plus the direction of `tool_axis` (a unit axis in the tool frame): 5 rows.
    PositionAxis {
        /// The approach axis, in the tool frame.
        tool_axis: Unit<Vector3<f64>>,
    },
    /// Full pose with the quaternion orientation error (6 rows, least squares over 5 joints).
    Pose,
}

impl TaskSpace {
    /// Number of task rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        match self {
            Self::Position => 3,
            Self::PositionAxis { .. } => 5,
            Self::Pose => 6,
        }
    }
}

/// Errors of the current pose against the target, in the sense of the task space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskError {
    /// Distance from the tool point to the target point, metres.
    pub position_m: f64,
    /// Orientation error the task cares about, radians: the whole rotation for [`TaskSpace::Pose`], the angle
    /// between current and desired approach axis for [`TaskSpace::PositionAxis`], 0 for [`TaskSpace::Position`].
    pub orientation_rad: f64,
}

/// Task rows at one configuration: `J_task dq = e_task` is what one CLIK step solves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TaskRows {
    pub(crate) jacobian: TaskJacobian,
    pub(crate) error: TaskVector,
    /// Basis the angular rows are projected on (rows 3.. of the task); used to project feed-forward too.
    pub(crate) angular_basis: [Vector3<f64>; 3],
    pub(crate) measured: TaskError,
}

/// Two unit vectors completing `a` to an orthonormal basis.
pub(crate) fn perpendicular_pair(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    // Cross with the world axis least aligned with `a`, so the result never degenerates.
    let helper = if a.x.abs() <= a.y.abs() && a.x.abs() <= a.z.abs() {
        Vector3::x()
    } else if a.y.abs() <= a.z.abs() {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let u = a.cross(&helper).normalize();
    let v = a.cross(&u);
    (u, v)
}

/// Orientation error towards the nearest orientation whose `tool_axis` points along `desired_axis`: the vector
/// part of the smallest rotation taking `current_axis` onto `desired_axis` (norm `sin(theta/2)`).
pub(crate) fn axis_error(current_axis: &Vector3<f64>, desired_axis: &Vector3<f64>) -> Vector3<f64> {
    match UnitQuaternion::rotation_between(current_axis, desired_axis) {
        Some(q) => {
            // rotation_between returns the short way (theta <= pi), so eta >= 0 and no flip is needed here.
            q.imag()
        }
        // Opposite axes: any perpendicular axis is a shortest way; theta = pi, so |e| = 1.
        None => perpendicular_pair(current_axis).0,
    }
}

/// Builds the task rows for `current` (tool pose and Jacobian) against `target`.
pub(crate) fn task_rows(
    task: &TaskSpace,
    current: &Isometry3<f64>,
    jac: &ArmJacobian,
    target: &Isometry3<f64>,
) -> TaskRows {
    let mut jacobian = TaskJacobian::zeros();
    let mut error = TaskVector::zeros();
    let e_p = target.translation.vector - current.translation.vector;
    jacobian.fixed_rows_mut::<3>(0).copy_from(&jac.fixed_rows::<3>(0));
    error.fixed_rows_mut::<3>(0).copy_from(&e_p);
    let j_o = jac.fixed_rows::<3>(3);
    let (angular_basis, orientation_rad) = match task {
        TaskSpace::Position => ([Vector3::zeros(); 3], 0.0),
        TaskSpace::PositionAxis { tool_axis } => {
            let a_d = target.rotation * tool_axis.into_inner();
            let a_e = current.rotation * tool_axis.into_inner();
            let e_o = axis_error(&a_e, &a_d);
            let (u, v) = perpendicular_pair(&a_d);
            for (k, b) in [u, v].iter().enumerate() {
                jacobian.set_row(3 + k, &(b.transpose() * j_o));
                error[3 + k] = b.dot(&e_o);
            }
            ([u, v, Vector3::zeros()], a_e.angle(&a_d))
        }
        TaskSpace::Pose => {
            let e_o = orientation_error(&target.rotation, &current.rotation);
            jacobian.fixed_rows_mut::<3>(3).copy_from(&j_o);
            error.fixed_rows_mut::<3>(3).copy_from(&e_o);
            ([Vector3::x(), Vector3::y(), Vector3::z()], target.rotation.angle_to(&current.rotation))
        }
    };
    TaskRows { jacobian, error, angular_basis, measured: TaskError { position_m: e_p.norm(), orientation_rad } }
}

/// Task error of `current` against `target`, without building the rows.
#[must_use]
pub fn task_error(task: &TaskSpace, current: &Isometry3<f64>, target: &Isometry3<f64>) -> TaskError {
    let position_m = (target.translation.vector - current.translation.vector).norm();
    let orientation_rad = match task {
        TaskSpace::Position => 0.0,
        TaskSpace::PositionAxis { tool_axis } => {
            (current.rotation * tool_axis.into_inner()).angle(&(target.rotation * tool_axis.into_inner()))
        }
        TaskSpace::Pose => target.rotation.angle_to(&current.rotation),
    };
    TaskError { position_m, orientation_rad }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perpendicular_pair_is_orthonormal_for_any_axis() {
        for a in [Vector3::x(), Vector3::y(), Vector3::z(), Vector3::new(1.0, 2.0, -3.0).normalize()] {
            let (u, v) = perpendicular_pair(&a);
            assert!(u.dot(&a).abs() < 1e-12 && v.dot(&a).abs() < 1e-12 && u.dot(&v).abs() < 1e-12);
            assert!((u.norm() - 1.0).abs() < 1e-12 && (v.norm() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn axis_error_is_perpendicular_and_sized_by_half_angle() {
        let a = Vector3::new(0.0, 0.0, 1.0);
        let b = Vector3::new(0.3f64.sin(), 0.0, 0.3f64.cos());
        let e = axis_error(&a, &b);
        assert!((e.norm() - 0.15f64.sin()).abs() < 1e-12);
        assert!(e.dot(&a).abs() < 1e-12 && e.dot(&b).abs() < 1e-12);
        assert!((axis_error(&a, &-a).norm() - 1.0).abs() < 1e-12);
    }
}
