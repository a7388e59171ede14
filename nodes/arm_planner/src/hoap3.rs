//! Binds the arm library to the HOAP-3 model of `hoap3_kinematics`: the two five-joint arms from the URDF (root
//! frame `base_link`, at a given waist pitch), their grippers, and the head pan/tilt limits.
//!
//! The chains are re-expressed as [`SerialChain`]s (fixed origins read once from the model's forward kinematics
//! at the zero posture), so that the CLIK hot loop composes five joints instead of walking the whole tree.
use hoap3_kinematics::{names, KinematicsError, Robot};
use nalgebra::Isometry3;
use thiserror::Error;

use crate::chain::{JointLimit, SerialChain, SerialJoint, ARM_DOF};

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// The robot's left arm (`l_*` joints, `l_grasp` tool frame).
    Left,
    /// The robot's right arm.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// `"left"` or `"right"`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
        }
    }

    /// Arm joint names, shoulder to wrist.
    #[must_use]
    pub fn arm_joints(self) -> [&'static str; ARM_DOF] {
        match self {
            Self::Left => names::LEFT_ARM,
            Self::Right => names::RIGHT_ARM,
        }
    }

    /// Gripper joint name.
    #[must_use]
    pub fn gripper_joint(self) -> &'static str {
        match self {
            Self::Left => names::L_GRIPPER,
            Self::Right => names::R_GRIPPER,
        }
    }

    /// Tool (grasp point) frame name.
    #[must_use]
    pub fn tool_frame(self) -> &'static str {
        match self {
            Self::Left => names::L_GRASP,
            Self::Right => names::R_GRASP,
        }
    }
}

/// The model does not have the shape the arm planner relies on.
#[derive(Debug, Error)]
pub enum BindError {
    /// A name lookup or kinematics call failed.
    #[error("robot model: {source}")]
    Model {
        /// Cause.
        #[from]
        source: KinematicsError,
    },
    /// The arm joints are not a serial chain ending at the tool frame.
    #[error("{frame} is not moved by exactly the waist and the five {side} arm joints (found: {found:?})")]
    NotAnArmChain {
        /// Tool frame.
        frame: &'static str,
        /// Arm side.
        side: &'static str,
        /// Joints that move the frame.
        found: Vec<String>,
    },
    /// The waist pitch asked for is outside its limits or not finite.
    #[error("waist pitch {value_rad} rad is outside [{lower_rad}, {upper_rad}]")]
    WaistPitch {
        /// Requested.
        value_rad: f64,
        /// Lower limit.
        lower_rad: f64,
        /// Upper limit.
        upper_rad: f64,
    },
}

/// One HOAP-3 arm: its chain and its gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Hoap3Arm {
    /// Which side.
    pub side: Side,
    /// The five arm joints, tool frame at the grasp point, root frame `base_link`.
    pub chain: SerialChain,
    /// Gripper joint name.
    pub gripper_joint: String,
    /// Gripper limits (0 = closed, positive opens).
    pub gripper_limit: JointLimit,
}

/// Head pan and tilt limits from the URDF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadLimits {
    /// `head_pan` (about z; positive turns left).
    pub pan: JointLimit,
    /// `head_tilt` (about y; positive looks down).
    pub tilt: JointLimit,
}

/// Both arms and the head of HOAP-3, for one waist pitch.
#[derive(Debug, Clone, PartialEq)]
pub struct Hoap3Arms {
    /// Left arm.
    pub left: Hoap3Arm,
    /// Right arm.
    pub right: Hoap3Arm,
    /// Head limits.
    pub head: HeadLimits,
    /// Waist pitch the chains were built for.
    pub waist_pitch_rad: f64,
}

impl Hoap3Arms {
    /// Builds both arms from `robot`, the chains rooted at `base_link` with the waist at `waist_pitch_rad`.
    ///
    /// # Errors
    /// When a joint or frame is missing, the arm is not the expected serial chain, or the waist pitch is out of
    /// its limits.
    pub fn from_robot(robot: &Robot, waist_pitch_rad: f64) -> Result<Self, BindError> {
        let waist = robot.joint_index(names::WAIST_PITCH)?;
        let wl = robot.joints()[waist.get()].limits();
        if !(waist_pitch_rad.is_finite() && wl.contains(waist_pitch_rad)) {
            return Err(BindError::WaistPitch { value_rad: waist_pitch_rad, lower_rad: wl.lower_rad, upper_rad: wl.upper_rad });
        }
        let head_limit = |name| -> Result<JointLimit, BindError> {
            let l = robot.joints()[robot.joint_index(name)?.get()].limits();
            Ok(JointLimit { lower_rad: l.lower_rad, upper_rad: l.upper_rad })
        };
        Ok(Self {
            left: arm(robot, Side::Left, waist_pitch_rad)?,
            right: arm(robot, Side::Right, waist_pitch_rad)?,
            head: HeadLimits { pan: head_limit(names::HEAD_PAN)?, tilt: head_limit(names::HEAD_TILT)? },
            waist_pitch_rad,
        })
    }

    /// The embedded HOAP-3 model at zero waist pitch.
    ///
    /// # Errors
    /// When the embedded URDF cannot be loaded as expected (a build defect, tested).
    pub fn hoap3() -> Result<Self, Box<dyn std::error::Error + Send + Sync>> {
        let robot = Robot::hoap3()?;
        Ok(Self::from_robot(&robot, 0.0)?)
    }

    /// The arm on `side`.
    #[must_use]
    pub fn arm(&self, side: Side) -> &Hoap3Arm {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

fn arm(robot: &Robot, side: Side, waist_pitch_rad: f64) -> Result<Hoap3Arm, BindError> {
    let tool = robot.frame_index(side.tool_frame())?;
    let joint_names = side.arm_joints();
    let chain_joints: Vec<String> =
        robot.chain(tool)?.iter().map(|j| robot.joints()[j.get()].name().to_owned()).collect();
    let expected: Vec<&str> = std::iter::once(names::WAIST_PITCH).chain(joint_names).collect();
    if chain_joints != expected {
        return Err(BindError::NotAnArmChain { frame: side.tool_frame(), side: side.as_str(), found: chain_joints });
    }
    let mut q = robot.zero_configuration();
    q[robot.joint_index(names::WAIST_PITCH)?.get()] = waist_pitch_rad;
    // With the arm joints at zero, each joint frame's pose is the product of the fixed origins up to it, so the
    // origin of joint i relative to joint i-1 is the quotient of consecutive poses.
    let mut previous = Isometry3::identity();
    let mut joints = Vec::with_capacity(ARM_DOF);
    for name in joint_names {
        let joint = &robot.joints()[robot.joint_index(name)?.get()];
        let pose = robot.frame_pose(&q, joint.frame())?;
        let l = joint.limits();
        joints.push(SerialJoint {
            name: name.to_owned(),
            origin: previous.inverse() * pose,
            axis: joint.axis(),
            limit: JointLimit { lower_rad: l.lower_rad, upper_rad: l.upper_rad },
        });
        previous = pose;
    }
    let tool_pose = previous.inverse() * robot.frame_pose(&q, tool)?;
    let joints: [SerialJoint; ARM_DOF] = joints.try_into().map_err(|_| BindError::NotAnArmChain {
        frame: side.tool_frame(),
        side: side.as_str(),
        found: Vec::new(),
    })?;
    let gripper = &robot.joints()[robot.joint_index(side.gripper_joint())?.get()];
    let gl = gripper.limits();
    Ok(Hoap3Arm {
        side,
        chain: SerialChain::new(joints, tool_pose),
        gripper_joint: side.gripper_joint().to_owned(),
        gripper_limit: JointLimit { lower_rad: gl.lower_rad, upper_rad: gl.upper_rad },
    })
}
