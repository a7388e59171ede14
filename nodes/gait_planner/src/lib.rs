//! Gait planner: footsteps, ZMP preview control / 3D-LIPM, swing feet, analytic leg IK, GOTO navigation.
//!
//! Everything here is sans-IO: plans are pure functions of parameters, robot geometry, limits
//! and the start state. The node streams [`plan::Plan`] samples to the simulator.

pub mod check;
pub mod error;
pub mod footsteps;
pub mod geometry;
pub mod goto;
pub mod joints;
pub mod leg_ik;
pub mod lipm;
pub mod params;
pub mod plan;
pub mod preview;
pub mod robot_model;
pub mod swing;

pub use error::PlanError;
pub use footsteps::{Feet, Footstep, Motion};
pub use geometry::{FlatPose, Pose2};
pub use joints::{JointLimit, JointLimits, JointVector, JOINT_COUNT, JOINT_NAMES};
pub use leg_ik::{LegGeometry, Side};
pub use params::{GaitParams, ParamError};
pub use plan::{GaitPlanner, Plan, Sample, StartState, Support};
