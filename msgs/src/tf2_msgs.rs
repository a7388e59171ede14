//! tf2_msgs: `TFMessage`, the message on `/tf` and `/tf_static`.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;
use crate::ros_message;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}

ros_message! {
    TFMessage => "tf2_msgs/msg/TFMessage",
}
