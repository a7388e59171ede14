//! sensor_msgs: `JointState`, `CompressedImage`, `Image`.

use serde::{Deserialize, Serialize};

use crate::ros_message;
use crate::std_msgs::Header;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    /// Written as one byte block, not element by element: several times faster for camera frames.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

ros_message! {
    JointState => "sensor_msgs/msg/JointState",
    CompressedImage => "sensor_msgs/msg/CompressedImage",
    Image => "sensor_msgs/msg/Image",
}
