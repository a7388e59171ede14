//! Arm planner: grasping-arm selection by manipulability, CLIK with quaternion error, grab, drop and head motions.
//!
//! Sans-IO: everything here is pure functions over joint vectors, poses and times; the ROS node sits on top.
pub mod chain;
pub mod clik;
pub mod dls;
pub mod error;
pub mod manipulability;
pub mod quat_error;
pub mod task;

#[cfg(test)]
mod test_chain;

pub use chain::{ArmChain, ArmJacobian, ArmVector, JointLimit, SerialChain, SerialJoint, ARM_DOF};
pub use clik::{solve, track_step, ClikConfig, ClikSolution, TrackStep, Twist};
pub use error::{ConfigError, HeadError, IkError, PlanError};
pub use task::{TaskError, TaskSpace};
