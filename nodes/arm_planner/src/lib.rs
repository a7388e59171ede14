//! Arm planner: grasping-arm selection by manipulability, CLIK with quaternion error, grab, drop and head motions.
//!
//! Sans-IO: everything here is pure functions over joint vectors, poses and times; the ROS node sits on top.
//!
//! - [`hoap3::Hoap3Arms`] binds the two five-joint HOAP-3 arms (`l_shoulder_pitch`..`l_wrist` to `l_grasp`, and the
//!   right one) from `config/hoap3.urdf`, rooted at `base_link` for a given waist pitch.
//! - [`clik::solve`] / [`clik::track_step`]: CLIK with the quaternion error, DLS damped only below a singular-value
//!   threshold, and joint limits kept by a projected step (never clamped afterwards).
//! - Task subspace: grasping uses position plus the approach axis (tool +x, the side the gripper opens to),
//!   5 rows for 5 joints; [`manipulability`] scores on exactly those rows.
//! - [`selection::rank_strategies`]: one named strategy per feasible arm, best manipulability first;
//!   [`grasp::plan_grasp`] / [`grasp::plan_drop`] / [`head::plan_head`] produce joint trajectories.
//! - [`node`] is the ROS 2 node `/arm_planner` built on them (the `arm_planner` binary calls [`node::run`]).
pub mod chain;
pub mod clik;
pub mod dls;
pub mod error;
pub mod grasp;
pub mod head;
pub mod hoap3;
pub mod manipulability;
pub mod node;
pub mod quat_error;
pub mod selection;
pub mod task;
pub mod trajectory;

#[cfg(test)]
mod test_chain;

pub use chain::{ArmChain, ArmJacobian, ArmVector, JointLimit, SerialChain, SerialJoint, ARM_DOF};
pub use clik::{solve, track_step, ClikConfig, ClikSolution, TrackStep, Twist};
pub use error::{ConfigError, HeadError, IkError, PlanError};
pub use task::{TaskError, TaskSpace};
pub use grasp::{plan_drop, plan_grasp, GraspConfig, GraspType, MotionPlan, PhaseSpan};
pub use head::{plan_head, HeadConfig, HeadDirection, HeadPose};
pub use hoap3::{Hoap3Arm, Hoap3Arms, HeadLimits, Side};
pub use selection::{pick, rank_strategies, ArmsState, Strategy};
pub use trajectory::{JointTrajectory, TrajectoryPoint};
