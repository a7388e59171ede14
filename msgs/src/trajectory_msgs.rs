//! trajectory_msgs: `JointTrajectory` and its points.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::ros_message;
use crate::std_msgs::Header;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}

ros_message! {
    JointTrajectory => "trajectory_msgs/msg/JointTrajectory",
    JointTrajectoryPoint => "trajectory_msgs/msg/JointTrajectoryPoint",
}
