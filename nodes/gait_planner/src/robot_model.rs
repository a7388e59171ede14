//! The gait planner's view of the HOAP-3 URDF model: joint limits, leg geometry (checked to be a
//! chain the analytic IK solves), and joint vectors in the model's configuration order.

use hoap3_kinematics::nalgebra::Vector3;
use hoap3_kinematics::{names, KinematicsError, Robot};

use crate::joints::{JointLimit, JointLimits, JointVector, MissingJoint, JOINT_COUNT, JOINT_NAMES};
use crate::leg_ik::{LegGeometry, Side};
use crate::params::GaitParams;
use crate::plan::GaitPlanner;
use crate::PlanError;

/// Why the robot model cannot drive the planner.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotModelError {
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error(transparent)]
    MissingJoint(#[from] MissingJoint),
    #[error("joint {joint}: {reason}; the analytic leg IK needs the HOAP-3 chain z, x, y, y, y, x with intersecting hip and ankle axes")]
    NotAnalyticChain { joint: &'static str, reason: &'static str },
    #[error("right leg is not the mirror of the left: {what} differs by {difference_m} m")]
    Asymmetric { what: &'static str, difference_m: f64 },
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Largest disagreement tolerated between geometry that must coincide (metres).
const GEOMETRY_TOLERANCE_M: f64 = 1e-9;

/// Limits of the 28 canonical joints from the model.
pub fn joint_limits(robot: &Robot) -> Result<JointLimits, RobotModelError> {
    let named = robot.joints().iter().map(|j| {
        let l = j.limits();
        (j.name(), JointLimit { lower_rad: l.lower_rad, upper_rad: l.upper_rad, velocity_rad_s: l.velocity_rad_s })
    });
    Ok(JointLimits::from_named(named)?)
}

/// Map a canonical joint vector into the model's configuration order.
pub fn to_model_order(robot: &Robot, q: &JointVector) -> Result<Vec<f64>, RobotModelError> {
    let mut out = robot.zero_configuration();
    for (i, name) in JOINT_NAMES.iter().enumerate() {
        out[robot.joint_index(name)?.get()] = q[i];
    }
    Ok(out)
}

/// Map a configuration in model order back to the canonical order.
pub fn from_model_order(robot: &Robot, q: &[f64]) -> Result<JointVector, RobotModelError> {
    let mut out = [0.0; JOINT_COUNT];
    for (i, name) in JOINT_NAMES.iter().enumerate() {
        let j = robot.joint_index(name)?.get();
        out[i] = q.get(j).copied().unwrap_or(0.0);
    }
    Ok(out)
}

/// Leg geometry read from the model at q = 0, after checking that each leg is the chain the
/// analytic IK assumes. The sole outline is not a kinematic quantity: it keeps the reference
/// figures of [`LegGeometry::hoap3`] (the URDF's foot box has the same 0.108 x 0.073).
pub fn leg_geometry(robot: &Robot) -> Result<LegGeometry, RobotModelError> {
    let q0 = robot.zero_configuration();
    let poses = robot.forward_kinematics(&q0)?;
    let leg = |chain: &[&'static str; 6], sole: &str| -> Result<([Vector3<f64>; 6], Vector3<f64>), RobotModelError> {
        let expected_axes = [Vector3::z(), Vector3::x(), Vector3::y(), Vector3::y(), Vector3::y(), Vector3::x()];
        let mut points = [Vector3::zeros(); 6];
        for (k, name) in chain.iter().enumerate() {
            let joint = robot.joint(robot.joint_index(name)?).ok_or(RobotModelError::NotAnalyticChain {
                joint: name,
                reason: "missing from the model",
            })?;
            let pose = poses[joint.frame()];
            if (pose.rotation.to_rotation_matrix().matrix() - hoap3_kinematics::nalgebra::Matrix3::identity()).norm() > 1e-9 {
                return Err(RobotModelError::NotAnalyticChain { joint: name, reason: "frame is rotated at q = 0" });
            }
            if (joint.axis().into_inner() - expected_axes[k]).norm() > 1e-9 {
                return Err(RobotModelError::NotAnalyticChain { joint: name, reason: "axis differs" });
            }
            points[k] = pose.translation.vector;
        }
        let sole_pose = poses[robot.frame_index(sole)?];
        Ok((points, sole_pose.translation.vector))
    };
    let (left, left_sole) = leg(&names::LEFT_LEG, names::L_SOLE)?;
    let (right, right_sole) = leg(&names::RIGHT_LEG, names::R_SOLE)?;
    let near = |a: &Vector3<f64>, b: &Vector3<f64>| (a - b).norm() <= GEOMETRY_TOLERANCE_M;
    if !(near(&left[0], &left[1]) && near(&left[1], &left[2])) {
        return Err(RobotModelError::NotAnalyticChain { joint: "l_hip_pitch", reason: "hip axes do not intersect" });
    }
    if !near(&left[4], &left[5]) {
        return Err(RobotModelError::NotAnalyticChain { joint: "l_ankle_roll", reason: "ankle axes do not intersect" });
    }
    let thigh = left[3] - left[2];
    let shin = left[4] - left[3];
    if thigh.x.hypot(thigh.y) > GEOMETRY_TOLERANCE_M || shin.x.hypot(shin.y) > GEOMETRY_TOLERANCE_M {
        return Err(RobotModelError::NotAnalyticChain { joint: "l_knee", reason: "knee not straight below the hip" });
    }
    let mirror = |v: &Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
    for (what, l, r) in [
        ("hip", left[0], right[0]),
        ("knee", left[3], right[3]),
        ("ankle", left[4], right[4]),
        ("sole", left_sole, right_sole),
    ] {
        let d = (mirror(&l) - r).norm();
        if d > GEOMETRY_TOLERANCE_M {
            return Err(RobotModelError::Asymmetric { what, difference_m: d });
        }
    }
    let reference = LegGeometry::hoap3();
    let to_sole = left_sole - left[4];
    Ok(LegGeometry {
        hip_offset_m: [left[0].x, left[0].y, left[0].z],
        thigh_m: thigh.norm(),
        shin_m: shin.norm(),
        ankle_to_sole_m: [to_sole.x, to_sole.y, to_sole.z],
        sole_half_length_m: reference.sole_half_length_m,
        sole_half_width_m: reference.sole_half_width_m,
    })
}

/// Whole-body CoM relative to the pelvis (`base_link`) at joint vector `q`.
pub fn com_in_pelvis(robot: &Robot, q: &JointVector) -> Result<[f64; 3], RobotModelError> {
    let c = robot.center_of_mass(&to_model_order(robot, q)?)?;
    Ok([c.x, c.y, c.z])
}

/// A planner whose geometry and limits come from the model.
pub fn planner(params: GaitParams, robot: &Robot) -> Result<GaitPlanner, RobotModelError> {
    Ok(GaitPlanner::new(params, leg_geometry(robot)?, joint_limits(robot)?)?)
}

/// `side`'s sole frame in the pelvis frame by the model's FK, as a (rotation, translation) pair.
pub fn sole_in_pelvis(
    robot: &Robot,
    q: &JointVector,
    side: Side,
) -> Result<crate::leg_ik::Transform, RobotModelError> {
    let frame = robot.frame_index(match side {
        Side::Left => names::L_SOLE,
        Side::Right => names::R_SOLE,
    })?;
    let pose = robot.frame_pose(&to_model_order(robot, q)?, frame)?;
    Ok(crate::leg_ik::Transform {
        rotation: *pose.rotation.to_rotation_matrix().matrix(),
        translation: pose.translation.vector,
    })
}
