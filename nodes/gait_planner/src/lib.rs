//! Gait planner: footsteps, ZMP preview control / 3D-LIPM, swing feet, analytic leg IK, GOTO navigation.
//!
//! Everything but the node is sans-IO. Plans ([`plan`]) are pure functions of parameters, robot geometry,
//! limits and the start state, checked ([`check`]) before anything moves; a request ([`request`], [`goto`]) becomes
//! a route of primitives; a [`session::Session`] advances a route's plans by the caller's clock; a
//! [`stream::Streamer`] decides which samples go to the robot in which message and how a stop joins the running
//! motion. The I/O edge is the node ([`run`], `src/node/`): the walk, turn and GOTO action servers, the robot's
//! topics, and the publishing of what the streamer says; [`convert`] and [`topics`] are its message mappings.
//!
//! ```
//! use gait_planner::{robot_model, GaitParams, Motion, StartState};
//! let robot = hoap3_kinematics::Robot::hoap3()?;
//! let params = GaitParams::default();
//! let planner = robot_model::planner(params.clone(), &robot)?;
//! // The current joint positions (canonical order); legs bent as in the walking posture here.
//! let current = planner.plan(&Motion::forward(1, &params), &StartState::nominal(&params), &[0.0; 28])?
//!     .samples[0].positions_rad;
//! let start = StartState::from_joints(planner.geometry(), &current)?;
//! let plan = planner.plan(&Motion::forward(4, &params), &start, &current)?;
//! assert!((plan.pelvis_displacement().x_m - 4.0 * params.step_length_m).abs() < 2e-3);
//! // Stop 1.3 s in: finish the swing, close the feet, settle.
//! let stop = planner.cancel(&plan, plan.sample_index_at(1.3))?;
//! assert_eq!(stop.samples.last().map(|s| s.support), Some(gait_planner::Support::Double));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod check;
pub mod convert;
pub mod error;
pub mod footsteps;
pub mod geometry;
pub mod goto;
pub mod joints;
pub mod knowledge;
pub mod leg_ik;
pub mod lipm;
mod node;
pub mod node_params;
pub mod params;
pub mod plan;
pub mod preview;
pub mod request;
pub mod sample;
pub mod robot_model;
pub mod session;
pub mod stream;
pub mod swing;
pub mod topics;

pub use error::PlanError;
pub use footsteps::{Feet, Footstep, Motion};
pub use geometry::{FlatPose, Pose2};
pub use joints::{JointLimit, JointLimits, JointVector, JOINT_COUNT, JOINT_NAMES};
pub use leg_ik::{LegGeometry, Side};
pub use params::{GaitParams, ParamError};
pub use plan::{GaitPlanner, Plan, Sample, StartState, Support};

// The ROS node `/gait_planner` built on the library above.
pub use node::{run, GoalFailure, NodeConfig, NodeError, Outcome, Progress, NODE_NAME};
pub use node_params::GaitNodeParams;
