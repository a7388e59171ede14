//! rosgraph_msgs: `Clock`, the message on `/clock`.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

ros_message! {
    Clock => "rosgraph_msgs/msg/Clock",
}
