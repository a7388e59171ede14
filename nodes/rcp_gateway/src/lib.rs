//! RCP gateway: the operators' TCP endpoint for the HOAP-3. It serves the Robot Command Protocol (sessions and
//! profiles, the control lock, the robot-side motion queue, STOP / DIRECT / COMBINE, GRAB's strategy dialogue,
//! parameters, queries, notifications) and dispatches motions to the planners.
//!
//! What is pure: [`core::GatewayCore`] is the whole protocol as a sans-IO state machine (lines, robot answers and
//! "now" in, actions out), tested without sockets or clocks; [`config`], [`reply_order`], the per-connection
//! [`limits`] and the ROS-side models in [`ros`] (sensor caches, stillness, detection and link trackers, the
//! parameter mapping) are pure too.
//!
//! Where the I/O edge is: [`server`] owns the sockets, the tasks and the clock and carries out the core's actions;
//! the robot is reached through the [`robot::RobotPort`] trait, whose calls resolve within their limits by
//! contract, and which [`ros::RosRobot`] implements with actions, parameter services and topic caches. Every line
//! in and out goes to a [`transcript::TranscriptSink`]; [`ros::run_node`] runs the whole as the ROS 2 node
//! `/rcp_gateway` and publishes the dialogue on `/rcp/transcript`.

pub mod config;
pub mod core;
pub mod limits;
pub mod reply_order;
pub mod robot;
pub mod ros;
pub mod server;
pub mod tls;
pub mod transcript;

pub use config::{ConfigError, GatewayConfig, ParamSpec, ProfileConfig, StrategyConfig, StrategyPolicy};
pub use robot::{
    motion_channel, DropOffer, MiddlewareError, MotionDriver, MotionGoal, MotionHandle, ParamKind, ParamTarget, ParamValue,
    PoseEstimate, RobotError, RobotEvent, RobotPort, RobotView, Strategy,
};
pub use ros::{run_node, GatewayParams, NodeConfig, NodeError, RosRobot, RosRobotConfig};
pub use server::{run, Gateway, GatewayError};
pub use tls::TlsConfig;
pub use transcript::{ChannelTranscript, Direction, NoTranscript, TranscriptEntry, TranscriptSink};
