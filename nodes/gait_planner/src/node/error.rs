//! Why the node could not start, and why a goal was refused or a motion ended short of its end.

use rcp_common::CommonError;

use crate::convert;
use crate::request::RequestError;
use crate::robot_model::RobotModelError;
use crate::PlanError;

/// Why the node could not start.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error("robot model")]
    Model(#[from] hoap3_kinematics::ModelError),
    #[error("gait planner")]
    Planner(#[from] RobotModelError),
    #[error("cannot create the action server {name:?}: {reason}")]
    ActionServer { name: String, reason: String },
}

/// Why a goal is refused, or a motion ended without reaching its end. [`GoalFailure::reason`] is the action
/// result's text, which the gateway passes on to the operator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalFailure {
    #[error("no /joint_states from the robot in the last {max_age_s} s")]
    NoJointStates { max_age_s: f64 },
    #[error("no /odom estimate from the robot yet")]
    NoOdometry,
    #[error("no time on /clock yet (the node runs on simulated time)")]
    NoClock,
    #[error(transparent)]
    JointState(#[from] convert::JointStateError),
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error("plan refused")]
    Plan(#[from] PlanError),
    #[error("planner parameters")]
    Planner(#[source] RobotModelError),
    #[error("the robot rejected trajectory {id}: {reason}")]
    TrajectoryRejected { id: String, reason: String },
    #[error("the robot rejected the stop continuation {id} ({reason}); the joints were held where they were")]
    StopRefused { id: String, reason: String },
    #[error("trajectory {id} was replaced by another controller's trajectory ({reason})")]
    Preempted { id: String, reason: String },
    #[error("the robot ended trajectory {id} itself: {reason}")]
    Halted { id: String, reason: String },
    #[error("the robot did not acknowledge trajectory {id} within {timeout_s} s on /joint_trajectory_status")]
    NoAcknowledgement { id: String, timeout_s: f64 },
    #[error("the robot did not settle at the planned posture: {joint} is {error_rad:.4} rad away after {timeout_s} s")]
    NotSettled { joint: &'static str, error_rad: f64, timeout_s: f64 },
    #[error("the robot ({node}) {gone}; the motion was given up")]
    ExecutorGone { node: String, gone: String },
    #[error("the robot's clock stopped (no /clock progress for {stall_s} s)")]
    ClockStopped { stall_s: f64 },
    #[error("the node is shutting down")]
    ShuttingDown,
}

impl GoalFailure {
    /// The failure and its causes on one line, as the action result says it.
    pub fn reason(&self) -> String {
        rcp_common::process::one_line(self)
    }
}
