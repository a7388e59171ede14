//! The project's own interface package `rcp_msgs`: messages, the planners' actions and the
//! grasp strategy service. Field order and constants follow `msg/`, `action/` and `srv/`.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::geometry_msgs::Point;
use crate::std_msgs::Header;
use crate::unique_identifier_msgs::UUID;
use crate::{ros_message, RosAction, RosService};

/// One RCP line in or out of the gateway (`/rcp/transcript`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RcpLine {
    pub stamp: Time,
    pub session_id: u32,
    /// [`RcpLine::DIRECTION_IN`] or [`RcpLine::DIRECTION_OUT`].
    pub direction: u8,
    /// 0 when the line has no command id.
    pub command_id: u64,
    pub profile: String,
    pub text: String,
}

impl RcpLine {
    pub const DIRECTION_IN: u8 = 0;
    pub const DIRECTION_OUT: u8 = 1;
}

/// One named object as the head camera sees it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectDetection {
    pub object_id: String,
    pub visible: bool,
    /// In the odom frame, as the robot estimates it.
    pub position: Point,
    pub distance_m: f64,
    pub bearing_rad: f64,
    /// Bounding box in the head camera image, pixels; all zero when none.
    pub bbox_x: u32,
    pub bbox_y: u32,
    pub bbox_width: u32,
    pub bbox_height: u32,
}

/// All detections of one camera frame (`/detections`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectDetections {
    pub header: Header,
    pub detections: Vec<ObjectDetection>,
}

/// What became of a joint trajectory (`/joint_trajectory_status`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrajectoryStatus {
    pub header: Header,
    pub trajectory_id: String,
    /// One of the state constants.
    pub state: u8,
    /// Why it was rejected, preempted or aborted; empty otherwise.
    pub reason: String,
}

impl TrajectoryStatus {
    pub const ACCEPTED: u8 = 0;
    pub const REJECTED: u8 = 1;
    pub const EXECUTING: u8 = 2;
    pub const SUCCEEDED: u8 = 3;
    pub const PREEMPTED: u8 = 4;
    pub const ABORTED: u8 = 5;
}

/// An event for the operator (`/rcp/notifications`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Notification {
    pub stamp: Time,
    /// e.g. `object_detected`, `object_lost`, `control`, `link`, `progress`, `fault`.
    pub kind: String,
    pub subject: String,
    pub text: String,
}

/// State of the delayed operator link (`/link_state`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkState {
    pub header: Header,
    pub up: bool,
    pub uplink_delay_s: f64,
    pub downlink_delay_s: f64,
    pub queued: u64,
    pub dropped: u64,
}

/// A node's sign of life (`/rcp/heartbeat`), published by every node at a fixed rate.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub stamp: Time,
    /// Fully qualified node name, e.g. `/gait_planner`.
    pub node: String,
    pub pid: u32,
    /// The DDS participant's GUID prefix in hex: new at every start of the node.
    pub incarnation: String,
    /// Time between two beats.
    pub period_s: f64,
    /// Counts beats from 0 at the node's start.
    pub seq: u64,
}

/// `rcp_msgs/msg/HeldObjects`: what the robot's hands hold.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeldObjects {
    pub stamp: Time,
    pub object_ids: Vec<String>,
    /// One per object: `left` or `right`.
    pub hands: Vec<String>,
}

// ---- srv/ListGrabStrategies.srv

/// `rcp_msgs/srv/ListGrabStrategies`: the grasp strategies that can take an object, best first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ListGrabStrategiesService;

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ListGrabStrategiesRequest {
    pub object_id: String,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListGrabStrategiesResponse {
    pub success: bool,
    pub reason: String,
    pub strategies: Vec<String>,
    /// One per strategy, higher is better.
    pub scores: Vec<f64>,
}

impl RosService for ListGrabStrategiesService {
    const TYPE_NAME: &'static str = "rcp_msgs/srv/ListGrabStrategies";
    type Request = ListGrabStrategiesRequest;
    type Response = ListGrabStrategiesResponse;
}

// ---- srv/ListDropStrategies.srv

/// `rcp_msgs/srv/ListDropStrategies`: the ways to put a held object down at a place, best first, or where to
/// stand first when the place is out of reach.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ListDropStrategiesService;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListDropStrategiesRequest {
    pub object_id: String,
    /// False = below the hand (or where it was picked up).
    pub use_place_position: bool,
    /// Odom frame, the floor point the object's base is to stand on.
    pub place_position: Point,
    /// Non-empty: on this object, where the robot last saw it.
    pub place_on_object: String,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ListDropStrategiesResponse {
    pub success: bool,
    pub reason: String,
    /// Best first; empty when `walk_first`.
    pub strategies: Vec<String>,
    /// One per strategy, higher is better.
    pub scores: Vec<f64>,
    /// The place planned for, odom frame.
    pub place_position: Point,
    /// The place is out of reach from here: stand at `stand_position`, then ask again.
    pub walk_first: bool,
    /// Odom frame, z 0.
    pub stand_position: Point,
}

impl RosService for ListDropStrategiesService {
    const TYPE_NAME: &'static str = "rcp_msgs/srv/ListDropStrategies";
    type Request = ListDropStrategiesRequest;
    type Response = ListDropStrategiesResponse;
}

// ---- actions

/// The message on an action's `_action/feedback` topic: the goal it is about and its feedback.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeedbackMessage<F> {
    pub goal_id: UUID,
    pub feedback: F,
}

/// `rcp_msgs/action/Walk`: walk a number of steps straight.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WalkAction;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WalkGoal {
    /// Positive forward, negative backward.
    pub steps: i32,
}

/// Outcome and final estimated pose in the odom frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WalkResult {
    pub success: bool,
    pub reason: String,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WalkFeedback {
    pub steps_done: i32,
    pub steps_total: i32,
}

/// `rcp_msgs/action/Turn`: turn in place.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TurnAction;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TurnGoal {
    /// Positive = left.
    pub angle_deg: f64,
}

/// Outcome and final estimated pose in the odom frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TurnResult {
    pub success: bool,
    pub reason: String,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TurnFeedback {
    pub steps_done: i32,
    pub steps_total: i32,
}

/// `rcp_msgs/action/GoTo`: walk to a named object or to a point of the odom frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GoToAction;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoToGoal {
    /// Empty = use `x_m`/`y_m`.
    pub object_id: String,
    pub x_m: f64,
    pub y_m: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoToResult {
    pub success: bool,
    pub reason: String,
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
    pub distance_to_target_m: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoToFeedback {
    pub steps_done: i32,
    pub steps_total: i32,
    pub distance_remaining_m: f64,
}

/// `rcp_msgs/action/Grab`: grasp a named object.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GrabAction;

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GrabGoal {
    pub object_id: String,
    /// Empty = the best one.
    pub strategy: String,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GrabResult {
    pub success: bool,
    pub reason: String,
    pub arm: String,
    pub strategy: String,
    pub position_error_m: f64,
    pub orientation_error_rad: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GrabFeedback {
    pub phase: String,
    /// 0 to 1.
    pub progress: f32,
}

/// `rcp_msgs/action/Drop`: put down a held object.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DropAction;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DropGoal {
    pub object_id: String,
    /// False = drop where the hand is.
    pub use_place_position: bool,
    /// In the odom frame.
    pub place_position: Point,
    /// Empty = the best one.
    pub strategy: String,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DropResult {
    pub success: bool,
    pub reason: String,
    pub arm: String,
    pub strategy: String,
    pub position_error_m: f64,
    pub orientation_error_rad: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DropFeedback {
    pub phase: String,
    /// 0 to 1.
    pub progress: f32,
}

/// `rcp_msgs/action/MoveHead`: point the head.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MoveHeadAction;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MoveHeadGoal {
    /// True = add to the current angles.
    pub relative: bool,
    pub pan_deg: f64,
    pub tilt_deg: f64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MoveHeadResult {
    pub success: bool,
    pub reason: String,
    pub pan_rad: f64,
    pub tilt_rad: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MoveHeadFeedback {
    /// 0 to 1.
    pub progress: f32,
}

/// Implements [`RosAction`] for an action marker and [`crate::RosMessage`] for its parts.
macro_rules! ros_action {
    ($($action:ident => $name:literal { $goal:ident, $result:ident, $feedback:ident }),* $(,)?) => {
        $(
            impl RosAction for $action {
                const TYPE_NAME: &'static str = concat!("rcp_msgs/action/", $name);
                type Goal = $goal;
                type Result = $result;
                type Feedback = $feedback;
            }
            ros_message! {
                $goal => concat!("rcp_msgs/action/", $name, "_Goal"),
                $result => concat!("rcp_msgs/action/", $name, "_Result"),
                $feedback => concat!("rcp_msgs/action/", $name, "_Feedback"),
                FeedbackMessage<$feedback> => concat!("rcp_msgs/action/", $name, "_FeedbackMessage"),
            }
        )*
    };
}

ros_action! {
    WalkAction => "Walk" { WalkGoal, WalkResult, WalkFeedback },
    TurnAction => "Turn" { TurnGoal, TurnResult, TurnFeedback },
    GoToAction => "GoTo" { GoToGoal, GoToResult, GoToFeedback },
    GrabAction => "Grab" { GrabGoal, GrabResult, GrabFeedback },
    DropAction => "Drop" { DropGoal, DropResult, DropFeedback },
    MoveHeadAction => "MoveHead" { MoveHeadGoal, MoveHeadResult, MoveHeadFeedback },
}

ros_message! {
    RcpLine => "rcp_msgs/msg/RcpLine",
    ObjectDetection => "rcp_msgs/msg/ObjectDetection",
    ObjectDetections => "rcp_msgs/msg/ObjectDetections",
    TrajectoryStatus => "rcp_msgs/msg/TrajectoryStatus",
    Notification => "rcp_msgs/msg/Notification",
    LinkState => "rcp_msgs/msg/LinkState",
    Heartbeat => "rcp_msgs/msg/Heartbeat",
    HeldObjects => "rcp_msgs/msg/HeldObjects",
    ListGrabStrategiesRequest => "rcp_msgs/srv/ListGrabStrategies_Request",
    ListGrabStrategiesResponse => "rcp_msgs/srv/ListGrabStrategies_Response",
    ListDropStrategiesRequest => "rcp_msgs/srv/ListDropStrategies_Request",
    ListDropStrategiesResponse => "rcp_msgs/srv/ListDropStrategies_Response",
}
