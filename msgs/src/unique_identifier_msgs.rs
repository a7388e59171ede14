//! unique_identifier_msgs: `UUID`, the goal id of actions.

use serde::{Deserialize, Serialize};

use crate::ros_message;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct UUID {
    pub uuid: [u8; 16],
}

impl From<ros2_client::action::GoalId> for UUID {
    fn from(id: ros2_client::action::GoalId) -> Self {
        UUID { uuid: *id.uuid.as_bytes() }
    }
}

ros_message! {
    UUID => "unique_identifier_msgs/msg/UUID",
}
