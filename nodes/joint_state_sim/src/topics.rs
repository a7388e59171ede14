//! The simulator's topics and QoS, named once.

pub const JOINT_STATES: &str = "/joint_states";
pub const TF: &str = "/tf";
pub const TF_STATIC: &str = "/tf_static";
pub const ROBOT_DESCRIPTION: &str = "/robot_description";
pub const ODOM: &str = "/odom";
pub const CLOCK: &str = "/clock";
pub const INITIAL_POSE: &str = "/initialpose";
pub const JOINT_TRAJECTORY: &str = "/joint_trajectory";
pub const TRAJECTORY_STATUS: &str = "/joint_trajectory_status";
pub const DETECTIONS: &str = "/detections";
/// The head camera's rendered picture (sensor_msgs/CompressedImage, JPEG), frame `head_camera`.
pub const CAMERA_IMAGE: &str = "/camera/image/compressed";
pub const GROUND_TRUTH: &str = "/sim/ground_truth";
pub const OBJECT_POSES: &str = "/sim/object_poses";

/// Frames.
pub const ODOM_FRAME: &str = "odom";
pub const WORLD_FRAME: &str = "world";
pub const BASE_FRAME: &str = "base_link";
