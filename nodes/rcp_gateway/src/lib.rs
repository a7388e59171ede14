//! RCP gateway: TCP server for operators, sessions, control lock, robot-side command queue, dispatch to planners.
//!
//! The protocol's logic is the sans-IO [`core::GatewayCore`]; [`server`] is the tokio shell around it; the robot is
//! reached through the [`robot::RobotPort`] trait, which [`ros::RosRobot`] implements with actions, parameter
//! services and topic caches. Every line in and out goes to a [`transcript::TranscriptSink`]; [`ros::run_node`]
//! runs the whole as the ROS 2 node `/rcp_gateway` and publishes the dialogue on `/rcp/transcript`.

pub mod config;
pub mod core;
pub mod reply_order;
pub mod robot;
pub mod ros;
pub mod server;
pub mod transcript;

pub use config::{ConfigError, GatewayConfig, ParamSpec, ProfileConfig, StrategyConfig, StrategyPolicy};
pub use robot::{
    motion_channel, MotionDriver, MotionGoal, MotionHandle, ParamKind, ParamTarget, ParamValue, PoseEstimate,
    RobotError, RobotEvent, RobotPort, RobotView,
};
pub use ros::{run_node, GatewayParams, NodeConfig, NodeError, RosRobot, RosRobotConfig};
pub use server::{run, Gateway, GatewayError};
pub use transcript::{ChannelTranscript, Direction, NoTranscript, TranscriptEntry, TranscriptSink};
