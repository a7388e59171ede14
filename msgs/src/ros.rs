//! ros2-client endpoints from the message types: topics, action servers and clients, service
//! servers and clients, with the type names taken from the types themselves.
//!
//! Services and actions use `ServiceMapping::Enhanced`, the mapping of rmw_fastrtps (the ROS 2
//! default) that rclpy peers were checked against; call `Node` directly for another mapping.
//!
//! ```no_run
//! use rcp_msgs::rcp::{WalkAction, ListGrabStrategiesService};
//! use rcp_msgs::sensor_msgs::JointState;
//! use ros2_client::action::ActionServerQosPolicies;
//! use ros2_client::{AsyncActionServer, Context, Name, NodeName, NodeOptions, QosProfile};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let context = Context::new()?;
//! let mut node = context.new_node(NodeName::new("/", "gait_planner")?, NodeOptions::new())?;
//! let qos = QosProfile::publisher_default();
//!
//! // A topic and a publisher: the type name comes from the message type.
//! let topic = rcp_msgs::ros::create_topic::<JointState>(&node, &Name::new("/", "joint_states")?, &qos)?;
//! let publisher = node.create_publisher::<JointState>(&topic, None)?;
//!
//! // An action server for rcp_msgs/action/Walk: goals are `WalkGoal`, results `WalkResult`, ...
//! let server = rcp_msgs::ros::create_action_server::<WalkAction>(
//!     &mut node,
//!     &Name::new("/gait_planner", "walk")?,
//!     ActionServerQosPolicies {
//!         goal_service: qos.clone(),
//!         result_service: qos.clone(),
//!         cancel_service: qos.clone(),
//!         feedback_publisher: qos.clone(),
//!         status_publisher: qos.clone(),
//!     },
//! )?;
//! let server = AsyncActionServer::new(server);
//!
//! // A service server for rcp_msgs/srv/ListGrabStrategies.
//! let strategies = rcp_msgs::ros::create_server::<ListGrabStrategiesService>(
//!     &mut node,
//!     &Name::new("/arm_planner", "list_grab_strategies")?,
//!     qos.clone(),
//!     qos,
//! )?;
//! # let _ = (publisher, server, strategies);
//! # Ok(())
//! # }
//! ```

use ros2_client::action::{ActionClientQosPolicies, ActionServerQosPolicies};
use ros2_client::{
    ActionClient, ActionServer, ActionTypeName, Client, CreateResult, MessageTypeName, Name, Node, QosProfile,
    Server, ServiceMapping, ServiceTypeName,
};

use crate::{RosAction, RosMessage, RosService, TypeName};

/// Splits a full type name into (package, name); a malformed one yields ("", name) so that the
/// endpoint's type is visibly wrong rather than the call failing (the crate's names are tested).
fn package_and_name(full: &'static str) -> (&'static str, &'static str) {
    match TypeName::parse(full) {
        Ok(t) => (t.package, t.name),
        Err(_) => ("", full),
    }
}

/// ros2-client's name for a message type (`sensor_msgs`, `JointState`).
pub fn message_type_name<T: RosMessage>() -> MessageTypeName {
    let (package, name) = package_and_name(T::TYPE_NAME);
    MessageTypeName::new(package, name)
}

/// ros2-client's name for an action type (`rcp_msgs`, `Walk`).
pub fn action_type_name<A: RosAction>() -> ActionTypeName {
    let (package, name) = package_and_name(A::TYPE_NAME);
    ActionTypeName::new(package, name)
}

/// ros2-client's name for a service type (`rcp_msgs`, `ListGrabStrategies`).
pub fn service_type_name<S: RosService>() -> ServiceTypeName {
    let (package, name) = package_and_name(S::TYPE_NAME);
    ServiceTypeName::new(package, name)
}

/// A topic carrying `T`: `create_topic::<JointState>(&node, &Name::new("/", "joint_states")?, &qos)`.
pub fn create_topic<T: RosMessage>(
    node: &Node,
    name: &Name,
    qos: &QosProfile,
) -> CreateResult<ros2_client::dds::rustdds::Topic> {
    node.create_topic(name, message_type_name::<T>(), qos)
}

/// An action server for `A`; wrap it in `ros2_client::AsyncActionServer::new(..)` to serve goals.
pub fn create_action_server<A: RosAction>(
    node: &mut Node,
    name: &Name,
    qos: ActionServerQosPolicies,
) -> CreateResult<ActionServer<A::Goal, A::Result, A::Feedback>> {
    node.create_action_server(ServiceMapping::Enhanced, name, &action_type_name::<A>(), qos)
}

/// An action client for `A`.
pub fn create_action_client<A: RosAction>(
    node: &mut Node,
    name: &Name,
    qos: ActionClientQosPolicies,
) -> CreateResult<ActionClient<A::Goal, A::Result, A::Feedback>> {
    node.create_action_client(ServiceMapping::Enhanced, name, &action_type_name::<A>(), qos)
}

/// A service server for `S`.
pub fn create_server<S: RosService>(
    node: &mut Node,
    name: &Name,
    request_qos: QosProfile,
    response_qos: QosProfile,
) -> CreateResult<Server<S::Request, S::Response>> {
    node.create_server(ServiceMapping::Enhanced, name, &service_type_name::<S>(), request_qos, response_qos)
}

/// A service client for `S`.
pub fn create_client<S: RosService>(
    node: &mut Node,
    name: &Name,
    request_qos: QosProfile,
    response_qos: QosProfile,
) -> CreateResult<Client<S::Request, S::Response>> {
    node.create_client(ServiceMapping::Enhanced, name, &service_type_name::<S>(), request_qos, response_qos)
}
