//! ROS 2 message types of the system: standard ones and the project's own, with CDR serde and rosbag2 schema texts.
//!
//! Every message struct mirrors its `.msg` file field by field, in order, so that serde over CDR
//! (what ros2-client and RustDDS use) produces exactly the bytes a ROS 2 node sends. Each type
//! knows its ROS type name ([`RosMessage::TYPE_NAME`]) and, through [`definition`] and
//! [`schema_text`], the definition text embedded from the interface files in this directory.
//!
//! Modules are named after ROS packages: [`sensor_msgs::JointState`], [`geometry_msgs::Pose`], ...;
//! the project's own package `rcp_msgs` is the module [`rcp`]. Actions and services are described
//! by marker types implementing [`RosAction`] and [`RosService`]; [`ros`] creates ros2-client
//! topics, action servers/clients and service servers/clients from them.

pub mod action_msgs;
pub mod builtin_interfaces;
pub mod cdr;
mod definitions;
mod fixed_array;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod rcl_interfaces;
pub mod rcp;
pub mod ros;
pub mod rosgraph_msgs;
pub mod sample;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod trajectory_msgs;
mod type_hash;
pub mod unique_identifier_msgs;

use std::fmt::Debug;

use serde::{de::DeserializeOwned, Serialize};

pub use definitions::{
    definition, dependencies, fields, known_types, schema_text, FieldDef, SchemaError, TypeName,
};
pub use type_hash::type_hash;

/// A ROS 2 message type: serde in `.msg` field order, plus its full ROS type name. Every such type
/// is also a ros2-client `Message`, so it can be published, subscribed and used in actions and
/// services directly.
pub trait RosMessage:
    ros2_client::Message + Serialize + DeserializeOwned + Clone + Debug + PartialEq + Default + Send + Sync + 'static
{
    /// Full ROS type name, e.g. `sensor_msgs/msg/JointState` or `rcp_msgs/action/Walk_Goal`.
    const TYPE_NAME: &'static str;

    /// The type name split into package, kind and name.
    fn type_name() -> TypeName<'static> {
        match TypeName::parse(Self::TYPE_NAME) {
            Ok(name) => name,
            // Every TYPE_NAME in this crate is checked by a test; this arm is never taken.
            Err(_) => TypeName { package: "", kind: "", name: Self::TYPE_NAME },
        }
    }

    /// The type's own definition text, embedded from its interface file.
    fn definition() -> Option<&'static str> {
        definition(Self::TYPE_NAME)
    }

    /// The rosbag2 / MCAP schema text (own definition, then every nested one).
    fn schema_text() -> Result<String, SchemaError> {
        schema_text(Self::TYPE_NAME)
    }

    /// The ROS 2 type hash, `RIHS01_<hex>`.
    fn type_hash() -> Result<String, SchemaError> {
        type_hash(Self::TYPE_NAME)
    }
}

/// A ROS 2 action: its type name and its goal, result and feedback types.
pub trait RosAction: 'static {
    /// Full action type name, e.g. `rcp_msgs/action/Walk`.
    const TYPE_NAME: &'static str;
    type Goal: RosMessage;
    type Result: RosMessage;
    type Feedback: RosMessage;
}

/// A ROS 2 service: its type name and its request and response types.
pub trait RosService: 'static {
    /// Full service type name, e.g. `rcp_msgs/srv/ListGrabStrategies`.
    const TYPE_NAME: &'static str;
    type Request: RosMessage;
    type Response: RosMessage;
}

/// Implements [`RosMessage`] and ros2-client's `Message` for message structs.
macro_rules! ros_message {
    ($($ty:ty => $name:expr),* $(,)?) => {
        $(
            impl $crate::RosMessage for $ty {
                const TYPE_NAME: &'static str = $name;
            }
            impl ::ros2_client::Message for $ty {}
        )*
    };
}
pub(crate) use ros_message;

/// Calls `$callback!` with the list of every message type of the crate, so tests and tools can
/// iterate over all of them: `for_each_message_type!(my_macro)` expands to
/// `my_macro!(crate::std_msgs::Header, ...)`.
#[macro_export]
macro_rules! for_each_message_type {
    ($callback:ident) => {
        $callback! {
            $crate::builtin_interfaces::Time,
            $crate::builtin_interfaces::Duration,
            $crate::std_msgs::Header,
            $crate::std_msgs::String,
            $crate::std_msgs::Empty,
            $crate::sensor_msgs::JointState,
            $crate::sensor_msgs::CompressedImage,
            $crate::sensor_msgs::Image,
            $crate::geometry_msgs::Vector3,
            $crate::geometry_msgs::Point,
            $crate::geometry_msgs::Quaternion,
            $crate::geometry_msgs::Pose,
            $crate::geometry_msgs::PoseStamped,
            $crate::geometry_msgs::PoseWithCovariance,
            $crate::geometry_msgs::PoseWithCovarianceStamped,
            $crate::geometry_msgs::Twist,
            $crate::geometry_msgs::TwistWithCovariance,
            $crate::geometry_msgs::Transform,
            $crate::geometry_msgs::TransformStamped,
            $crate::tf2_msgs::TFMessage,
            $crate::nav_msgs::Odometry,
            $crate::trajectory_msgs::JointTrajectory,
            $crate::trajectory_msgs::JointTrajectoryPoint,
            $crate::rosgraph_msgs::Clock,
            $crate::rcl_interfaces::Log,
            $crate::rcl_interfaces::ParameterValue,
            $crate::rcl_interfaces::Parameter,
            $crate::rcl_interfaces::ParameterEvent,
            $crate::unique_identifier_msgs::UUID,
            $crate::action_msgs::GoalInfo,
            $crate::action_msgs::GoalStatus,
            $crate::action_msgs::GoalStatusArray,
            $crate::rcp::RcpLine,
            $crate::rcp::ObjectDetection,
            $crate::rcp::ObjectDetections,
            $crate::rcp::TrajectoryStatus,
            $crate::rcp::Notification,
            $crate::rcp::LinkState,
            $crate::rcp::Heartbeat,
            $crate::rcp::HeldObjects,
            $crate::rcp::ListGrabStrategiesRequest,
            $crate::rcp::ListGrabStrategiesResponse,
            $crate::rcp::ListDropStrategiesRequest,
            $crate::rcp::ListDropStrategiesResponse,
            $crate::rcp::WalkGoal,
            $crate::rcp::WalkResult,
            $crate::rcp::WalkFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::WalkFeedback>,
            $crate::rcp::TurnGoal,
            $crate::rcp::TurnResult,
            $crate::rcp::TurnFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::TurnFeedback>,
            $crate::rcp::GoToGoal,
            $crate::rcp::GoToResult,
            $crate::rcp::GoToFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::GoToFeedback>,
            $crate::rcp::GrabGoal,
            $crate::rcp::GrabResult,
            $crate::rcp::GrabFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::GrabFeedback>,
            $crate::rcp::DropGoal,
            $crate::rcp::DropResult,
            $crate::rcp::DropFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::DropFeedback>,
            $crate::rcp::MoveHeadGoal,
            $crate::rcp::MoveHeadResult,
            $crate::rcp::MoveHeadFeedback,
            $crate::rcp::FeedbackMessage<$crate::rcp::MoveHeadFeedback>,
        }
    };
}
