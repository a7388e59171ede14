//! Simulated HOAP-3 in the lunar scenario: executes joint trajectories, publishes joint states, tf, odometry
//! with drift, and detections of the scenario's objects by the head camera.
//!
//! [`world::SimWorld`] is the sans-IO simulation; [`run`] puts it on the ROS graph as `/joint_state_sim`.

pub mod camera;
pub mod convert;
pub mod deadman;
mod node;
pub mod params;
pub mod topics;
pub mod trajectory;
pub mod world;

pub use node::load_robot;
pub use params::SimParams;

use rcp_common::{CommonError, RosNodeBuilder, Scenario, Shutdown};

/// The ROS node name.
pub const NODE_NAME: &str = "joint_state_sim";

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error("robot model: {0}")]
    Model(#[from] hoap3_kinematics::ModelError),
    #[error("robot model: {0}")]
    Kinematics(#[from] hoap3_kinematics::KinematicsError),
    #[error("world: {0}")]
    World(#[from] world::WorldError),
    #[error("cannot read URDF {path}: {source}")]
    Urdf {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("simulation thread panicked")]
    Panicked,
}

/// What the simulator needs to run.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub scenario: Scenario,
    pub node: RosNodeBuilder,
    /// Overrides the `time_scale` parameter (the launcher's `--time-scale`).
    pub time_scale: Option<f64>,
}

/// Runs the simulator until `shutdown`, then leaves the ROS graph.
pub async fn run(config: SimConfig, shutdown: Shutdown) -> Result<(), SimError> {
    let (node, params) = config.node.build::<SimParams>()?;
    if let Some(scale) = config.time_scale {
        params
            .apply("time_scale", &ros2_client::ParameterValue::Double(scale))
            .map_err(CommonError::from)?;
        let _ = node.node().set_parameter("time_scale", ros2_client::ParameterValue::Double(scale));
    }
    let scenario = config.scenario;
    let stop = shutdown.clone();
    let handle = std::thread::Builder::new()
        .name("sim-loop".into())
        .spawn(move || node::run_loop(node, params, scenario, stop))
        .map_err(|_| SimError::Panicked)?;
    // The loop thread ends on shutdown; wait for it without blocking the runtime.
    let node = tokio::task::spawn_blocking(move || handle.join()).await.map_err(|_| SimError::Panicked)?.map_err(|_| SimError::Panicked)??;
    node.shutdown().await;
    Ok(())
}
