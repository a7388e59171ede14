//! The node's topics, actions and QoS profiles, named once.

use rcp_common::qos;
use rcp_common::ros2_client::action::ActionServerQosPolicies;
use rcp_common::ros2_client::qos::{Durability, History, QosProfile};

pub const JOINT_STATES: &str = "/joint_states";
pub const ODOM: &str = "/odom";
pub const DETECTIONS: &str = "/detections";
pub const HELD_OBJECTS: &str = "/arm_planner/held_objects";
pub const JOINT_TRAJECTORY: &str = "/joint_trajectory";
pub const TRAJECTORY_STATUS: &str = "/joint_trajectory_status";

pub const WALK_ACTION: &str = "/gait_planner/walk";
pub const TURN_ACTION: &str = "/gait_planner/turn";
pub const GOTO_ACTION: &str = "/gait_planner/goto";

/// Action QoS as ROS 2 defines it (rcl's action defaults), so that rclpy, `ros2 action` and the
/// gateway's client all match: services reliable and volatile, feedback reliable, status
/// transient local with one sample. A client should pause briefly after `wait_for_service`
/// before its first goal: the server's response writer may match it a moment after the
/// client sees the server.
pub fn action_server_qos() -> ActionServerQosPolicies {
    let service = qos::reliable(10);
    ActionServerQosPolicies {
        goal_service: service.clone(),
        result_service: service.clone(),
        cancel_service: service,
        feedback_publisher: qos::reliable(10),
        status_publisher: status_qos(),
    }
}

/// `_action/status`: transient local, depth 1, so a late client sees the current statuses.
pub fn status_qos() -> QosProfile {
    qos::reliable(1).durability(Durability::TransientLocal).history(History::KeepLast { depth: 1 })
}

/// Trajectories are large (a few hundred kilobytes a chunk): a short reliable queue.
pub fn trajectory_qos() -> QosProfile {
    qos::reliable(4)
}
