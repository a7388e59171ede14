//! RCP gateway: TCP server for operators, sessions, control lock, robot-side command queue, dispatch to planners.
//!
//! The protocol's logic is the sans-IO [`core::GatewayCore`]; [`server`] is the tokio shell around it; the robot is
//! reached through the [`robot::RobotPort`] trait, which the ROS side implements with actions, parameter services
//! and topic caches. Every line in and out goes to a [`transcript::TranscriptSink`].

pub mod config;
pub mod core;
pub mod robot;
pub mod server;
pub mod transcript;

pub use config::{ConfigError, GatewayConfig, ParamSpec, ProfileConfig, StrategyConfig, StrategyPolicy};
pub use robot::{
    motion_channel, MotionDriver, MotionGoal, MotionHandle, ParamKind, ParamTarget, ParamValue, PoseEstimate,
    RobotError, RobotEvent, RobotPort, RobotView,
};
pub use server::{run, Gateway, GatewayError};
pub use transcript::{ChannelTranscript, Direction, NoTranscript, TranscriptEntry, TranscriptSink};
