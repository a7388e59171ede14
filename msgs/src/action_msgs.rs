//! action_msgs: goal status messages, as carried by every action's `_action/status` topic
//! (here so recorders can decode them; action servers use ros2-client's own copies).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;
use crate::unique_identifier_msgs::UUID;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalInfo {
    pub goal_id: UUID,
    pub stamp: Time,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatus {
    pub goal_info: GoalInfo,
    pub status: i8,
}

impl GoalStatus {
    pub const STATUS_UNKNOWN: i8 = 0;
    pub const STATUS_ACCEPTED: i8 = 1;
    pub const STATUS_EXECUTING: i8 = 2;
    pub const STATUS_CANCELING: i8 = 3;
    pub const STATUS_SUCCEEDED: i8 = 4;
    pub const STATUS_CANCELED: i8 = 5;
    pub const STATUS_ABORTED: i8 = 6;
}

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    pub status_list: Vec<GoalStatus>,
}

ros_message! {
    GoalInfo => "action_msgs/msg/GoalInfo",
    GoalStatus => "action_msgs/msg/GoalStatus",
    GoalStatusArray => "action_msgs/msg/GoalStatusArray",
}
