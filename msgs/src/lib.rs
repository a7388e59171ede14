//! ROS 2 message types of the system: standard ones and the project's own, with CDR serde and rosbag2 schema texts.
