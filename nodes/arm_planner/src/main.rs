//! Binary entry point of `arm_planner`. The ROS 2 node (action servers for grab, drop and head) is to be built on
//! the library's sans-IO planners; until then the binary does nothing.
fn main() {}
