//! Shared node plumbing: ROS 2 context and node creation, parameters from YAML, tracing, clock, shutdown.
//!
//! Every node of the system starts the same way: tracing to stderr (and `/rosout` once the node exists), a
//! context on the robot domain (`ROS_DOMAIN_ID`), a node whose ROS 2 parameters come from its section of a
//! params-style YAML file and stay settable over the parameter services, and a shutdown token that SIGINT and
//! SIGTERM trigger. This crate holds that sequence once.

pub mod cli;
pub mod clock;
pub mod context;
pub mod estimate;
pub mod error;
pub mod graph_refresh;
pub mod heartbeat;
pub mod logging;
pub mod matching;
pub mod node;
pub mod params;
pub mod process;
pub mod qos;
pub mod read;
pub mod raw;
pub mod scenario;
pub mod shutdown;
pub mod telemetry;

pub use cli::NodeArgs;
pub use context::{domain_from_env, open_context};
pub use error::CommonError;
pub use node::{RosNode, RosNodeBuilder};
pub use params::{NodeParams, ParamError, ParamHandle, ParamsFile};
pub use scenario::Scenario;
pub use shutdown::Shutdown;

/// Re-export of the ROS 2 client crate at the version (and distro feature) the whole workspace uses.
pub use ros2_client;
