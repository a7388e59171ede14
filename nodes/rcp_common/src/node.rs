//! Node creation: a ros2-client node with its parameters declared from a typed struct, its spinner running
//! (discovery, parameter services, `/rosout`), and `/rosout` fed from `tracing`.

use std::path::PathBuf;

use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, Subscription};
use ros2_client::qos::QosProfile;
use serde::de::DeserializeOwned;
use serde::Serialize;

use rcp_msgs::rcp::Heartbeat;

use crate::params::{NodeParams, ParamHandle, ParamsFile, USE_SIM_TIME};
use crate::CommonError;

/// Splits `pkg/msg/Type` (or `pkg/Type`) into ros2-client's type name.
pub fn message_type_name(full: &str) -> MessageTypeName {
    let mut parts = full.split('/');
    let pkg = parts.next().unwrap_or_default();
    let ty = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, ty)
}

/// Parses an absolute or relative topic name (`/joint_states`, `/gait_planner/walk`).
pub fn topic_name(name: &str) -> Result<Name, CommonError> {
    Name::parse(name).map_err(|e| CommonError::Name { name: name.to_owned(), reason: format!("{e:?}") })
}

/// What a node logs once its DDS participant and ROS node exist; `rcp_launch` starts the next node when it
/// sees it, and the tests wait for it.
pub const UP_MESSAGE: &str = "node up";

/// How to bring a node up.
#[derive(Debug, Clone)]
pub struct RosNodeBuilder {
    name: String,
    namespace: String,
    domain: Option<u16>,
    params_file: Option<PathBuf>,
    rosout: bool,
    force_sim_time: bool,
}

impl RosNodeBuilder {
    /// A node called `name` (base name, e.g. `gait_planner`) in the root namespace.
    pub fn new(name: &str) -> Self {
        Self { name: name.to_owned(), namespace: "/".into(), domain: None, params_file: None, rosout: true, force_sim_time: false }
    }

    /// The DDS domain; without it, `ROS_DOMAIN_ID` (or 0).
    pub fn domain(mut self, domain: u16) -> Self {
        self.domain = Some(domain);
        self
    }

    /// A ROS 2 params-style YAML file whose section for this node overrides the parameter defaults.
    pub fn params_file(mut self, path: Option<PathBuf>) -> Self {
        self.params_file = path;
        self
    }

    /// Use simulated time whatever the params file says (the launcher's `--time-scale`).
    pub fn force_sim_time(mut self, yes: bool) -> Self {
        self.force_sim_time = yes;
        self
    }

    pub fn rosout(mut self, enable: bool) -> Self {
        self.rosout = enable;
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Resolves the parameters without creating anything (for `--print-params` and tests).
    pub fn resolve_params<P: NodeParams>(&self) -> Result<(P, bool), CommonError> {
        match &self.params_file {
            Some(path) => ParamsFile::load(path)?.resolve::<P>(&self.name),
            None => Ok((P::default(), false)),
        }
    }

    /// Creates the context and node, declares the parameters and starts the spinner on the current tokio runtime.
    pub fn build<P: NodeParams>(self) -> Result<(RosNode, ParamHandle<P>), CommonError> {
        let (params, use_sim_time) = self.resolve_params::<P>()?;
        let use_sim_time = use_sim_time || self.force_sim_time;
        let domain = match self.domain {
            Some(d) => d,
            None => crate::domain_from_env()?,
        };
        let context = crate::open_context(domain)?;
        let handle = ParamHandle::new(params)?;

        let mut options = NodeOptions::new().enable_rosout(self.rosout);
        for (name, value) in handle.declared() {
            options = options.declare_parameter(&name, value);
        }
        options = options.declare_parameter(USE_SIM_TIME, ParameterValue::Boolean(use_sim_time));
        let validator = handle.clone();
        options = options.parameter_validator(Box::new(move |name, value| {
            if name == USE_SIM_TIME {
                return Ok(());
            }
            validator.check(name, value).map(|_| ()).map_err(|e| e.to_string())
        }));
        let applier = handle.clone();
        options = options.parameter_set_action(Box::new(move |name, value| {
            if name == USE_SIM_TIME {
                return Ok(());
            }
            match applier.apply(name, value) {
                Ok(()) => {
                    tracing::debug!(parameter = name, value = ?value, "parameter set");
                    Ok(())
                }
                Err(e) => Err(e.to_string()),
            }
        }));

        let node_name = NodeName::new(&self.namespace, &self.name)
            .map_err(|e| CommonError::Name { name: self.name.clone(), reason: format!("{e:?}") })?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| CommonError::Name { name: self.name.clone(), reason: format!("{e:?}") })?;
        let spinner = node
            .spinner()
            .map_err(|source| CommonError::Create { what: "spinner".into(), source })?;
        let spin_task = tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::error!(error = ?e, "node spinner stopped");
            }
        });
        if self.rosout {
            crate::logging::attach_rosout(node.logging_handle());
        }
        let graph_refresh = Some(crate::graph_refresh::spawn(&context)?);
        let beats = {
            let qos = crate::heartbeat::qos();
            let name = topic_name(crate::heartbeat::TOPIC)?;
            let topic = node
                .create_topic(&name, message_type_name(<Heartbeat as rcp_msgs::RosMessage>::TYPE_NAME), &qos)
                .map_err(|source| CommonError::Create { what: format!("topic {}", crate::heartbeat::TOPIC), source })?;
            let publisher = node
                .create_publisher::<Heartbeat>(&topic, Some(qos))
                .map_err(|source| CommonError::Create { what: format!("publisher {}", crate::heartbeat::TOPIC), source })?;
            crate::heartbeat::spawn(publisher, node.fully_qualified_name(), crate::heartbeat::incarnation_of(&context))
        };
        tracing::info!(node = %self.name, domain, use_sim_time, "{UP_MESSAGE}");
        let node = RosNode { name: self.name, domain, use_sim_time, context, node, spin_task: Some(spin_task), graph_refresh, heartbeat: Some(beats) };
        Ok((node, handle))
    }
}

/// A running node: its context, the ros2-client node and its spinner.
pub struct RosNode {
    name: String,
    domain: u16,
    use_sim_time: bool,
    context: Context,
    node: Node,
    spin_task: Option<tokio::task::JoinHandle<()>>,
    /// Repeats of this participant's `ros_discovery_info` (see [`crate::graph_refresh`]).
    graph_refresh: Option<tokio::task::JoinHandle<()>>,
    /// The node's beats on [`crate::heartbeat::TOPIC`].
    heartbeat: Option<tokio::task::JoinHandle<()>>,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode").field("name", &self.name).field("domain", &self.domain).finish_non_exhaustive()
    }
}

impl RosNode {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn domain(&self) -> u16 {
        self.domain
    }

    /// Whether the params file asked for simulated time (`use_sim_time: true`).
    pub fn use_sim_time(&self) -> bool {
        self.use_sim_time
    }

    pub fn context(&self) -> &Context {
        &self.context
    }

    pub fn node(&self) -> &Node {
        &self.node
    }

    pub fn node_mut(&mut self) -> &mut Node {
        &mut self.node
    }

    /// A publisher of `type_name` (`pkg/msg/Type`) on `topic` with `qos`.
    pub fn publisher_of<T: Serialize>(&mut self, topic: &str, type_name: &str, qos: &QosProfile) -> Result<Publisher<T>, CommonError> {
        let name = topic_name(topic)?;
        let t = self
            .node
            .create_topic(&name, message_type_name(type_name), qos)
            .map_err(|source| CommonError::Create { what: format!("topic {topic}"), source })?;
        self.node
            .create_publisher::<T>(&t, Some(qos.clone()))
            .map_err(|source| CommonError::Create { what: format!("publisher {topic}"), source })
    }

    /// A subscription to `type_name` on `topic` with `qos`.
    pub fn subscription_of<T: DeserializeOwned + 'static>(&mut self, topic: &str, type_name: &str, qos: &QosProfile) -> Result<Subscription<T>, CommonError> {
        let name = topic_name(topic)?;
        let t = self
            .node
            .create_topic(&name, message_type_name(type_name), qos)
            .map_err(|source| CommonError::Create { what: format!("topic {topic}"), source })?;
        self.node
            .create_subscription::<T>(&t, Some(qos.clone()))
            .map_err(|source| CommonError::Create { what: format!("subscription {topic}"), source })
    }

    /// A publisher of the message type `T` on `topic`.
    pub fn publisher<T: rcp_msgs::RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<Publisher<T>, CommonError> {
        self.publisher_of::<T>(topic, T::TYPE_NAME, qos)
    }

    /// A subscription to the message type `T` on `topic`.
    pub fn subscription<T: rcp_msgs::RosMessage>(&mut self, topic: &str, qos: &QosProfile) -> Result<Subscription<T>, CommonError> {
        self.subscription_of::<T>(topic, T::TYPE_NAME, qos)
    }

    /// Drops the node, which stops its spinner, and then the context, so DDS announces the departure before the
    /// process ends.
    ///
    /// The order matters to RustDDS: every writer and reader must go while the participant's event loop still
    /// runs, or it logs `Cannot remove Writer ...` at ERROR. The node holds its own publishers (`/rosout`,
    /// `/parameter_events`) and one of the two handles on the context; dropped first, with our handle still
    /// held, its endpoints leave cleanly. Dropping it is also what tells the spinner to stop (a second stop
    /// request would find the spinner gone and log `Cannot notify spin task to stop`).
    pub async fn shutdown(self) {
        crate::logging::detach_rosout();
        let RosNode { name, context, node, spin_task, graph_refresh, heartbeat, .. } = self;
        // Their writers (`ros_discovery_info`, the heartbeat) are dropped once the aborted tasks have ended.
        for task in [graph_refresh, heartbeat].into_iter().flatten() {
            task.abort();
            let _ = task.await;
        }
        drop(node);
        if let Some(task) = spin_task {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(2), task).await;
        }
        drop(context);
        tracing::info!(node = %name, "node down");
    }
}
