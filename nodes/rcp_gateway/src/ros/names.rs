//! The gateway's ROS names and QoS, in one place: the topics it reads and writes, the planners' actions and
//! services (fixed: operators' scripts and ROS tools outside the project use them; README, "Looking at it
//! from ROS 2"), and the node name.

use rcp_common::qos;
use ros2_client::action::ActionClientQosPolicies;
use ros2_client::qos::QosProfile;

/// The ROS node name (`/rcp_gateway`).
pub const NODE_NAME: &str = "rcp_gateway";

/// Joint states of the simulated robot.
pub const JOINT_STATES: &str = "/joint_states";
/// The robot's own position estimate, with its covariance.
pub const ODOM: &str = "/odom";
/// An operator's position fix.
pub const INITIAL_POSE: &str = "/initialpose";
/// What the head camera sees.
pub const DETECTIONS: &str = "/detections";
/// What became of each joint trajectory.
pub const TRAJECTORY_STATUS: &str = "/joint_trajectory_status";
/// State of the space link, from the relay.
pub const LINK_STATE: &str = "/link_state";
/// Every RCP line in and out.
pub const TRANSCRIPT: &str = "/rcp/transcript";
/// Every notification, once.
pub const NOTIFICATIONS: &str = "/rcp/notifications";

/// Gait planner actions.
pub const WALK: &str = "/gait_planner/walk";
pub const TURN: &str = "/gait_planner/turn";
pub const GOTO: &str = "/gait_planner/goto";
/// Arm planner actions.
pub const GRAB: &str = "/arm_planner/grab";
pub const DROP: &str = "/arm_planner/drop";
pub const MOVE_HEAD: &str = "/arm_planner/move_head";
/// The arm planner's grasp strategy service.
pub const LIST_GRAB_STRATEGIES: &str = "/arm_planner/list_grab_strategies";
/// The arm planner's service for the ways to put a held object down.
pub const LIST_DROP_STRATEGIES: &str = "/arm_planner/list_drop_strategies";

/// The node that serves an action or service: `/gait_planner/walk` -> `/gait_planner`.
pub fn node_of(endpoint: &'static str) -> &'static str {
    match endpoint.trim_end_matches('/').rfind('/') {
        Some(0) | None => endpoint,
        Some(cut) => &endpoint[..cut],
    }
}

/// The frame of `/odom` and `/initialpose` (= the scenario frame).
pub const ODOM_FRAME: &str = "odom";

/// Transcript depth: a burst of a few hundred clients' lines must not be overwritten before a late reader (the
/// recorder) has taken it.
pub const TRANSCRIPT_DEPTH: usize = 1000;

/// QoS of `/rcp/transcript` and `/rcp/notifications`: reliable, so a bag holds the whole dialogue.
pub fn transcript_qos() -> QosProfile {
    qos::reliable(TRANSCRIPT_DEPTH)
}

/// QoS of the action clients: the ROS defaults (reliable services, reliable feedback, latched status).
pub fn action_client_qos() -> ActionClientQosPolicies {
    ActionClientQosPolicies {
        goal_service: qos::reliable(10),
        result_service: qos::reliable(10),
        cancel_service: qos::reliable(10),
        feedback_subscription: qos::reliable(10),
        status_subscription: qos::latched(),
    }
}

/// QoS of service clients (the ROS services default: reliable, volatile, keep last 10).
pub fn service_qos() -> QosProfile {
    qos::reliable(10)
}

/// `/link_state` is latched by the relay: subscribe the same way to get the current state at once.
pub fn link_state_qos() -> QosProfile {
    qos::latched()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_action_belongs_to_the_node_before_its_last_name() {
        assert_eq!(node_of(WALK), "/gait_planner");
        assert_eq!(node_of(MOVE_HEAD), "/arm_planner");
        assert_eq!(node_of("/lone"), "/lone");
    }
}
