//! `rcp_hmi`, the operator's web HMI (the seed paper's Fig. 5 as a web page): it serves the page from the
//! binary and a WebSocket that carries RCP lines to and from the gateway, through the delayed port by default,
//! and the ground-domain telemetry (camera pictures, detections, the estimated pose, joint states, link state).
//!
//! [`session::Session`] is the sans-IO core of one page's RCP session (reconnecting after a lost connection,
//! every command's state); [`telemetry`] turns ROS messages into the page's JSON; [`run`] puts both on
//! `http://127.0.0.1:8047/` and on the ROS graph as `/rcp_hmi`.

pub mod protocol;
mod server;
pub mod session;
pub mod telemetry;

use std::net::SocketAddr;
use std::sync::Arc;

use rcp_common::{CommonError, RosNodeBuilder, Scenario, Shutdown};

pub use server::{APP_JS, INDEX_HTML, STYLE_CSS};

/// The ROS node name.
pub const NODE_NAME: &str = "rcp_hmi";
/// Where the page is served by default.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8047";

#[derive(Debug, thiserror::Error)]
pub enum HmiError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("HTTP server: {source}")]
    Serve {
        #[source]
        source: std::io::Error,
    },
}

/// The HMI node has no tunable parameters beyond `use_sim_time`: its settings are command-line options.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HmiParams {}

impl rcp_common::NodeParams for HmiParams {}

/// What the HMI needs to run.
#[derive(Debug, Clone)]
pub struct HmiConfig {
    pub listen: SocketAddr,
    /// The RCP address the page's connection panel offers (the delayed port by default).
    pub default_addr: String,
    pub direct_addr: String,
    pub scenario: Scenario,
    /// The node on the ground domain; `None` runs without telemetry (tests of the RCP side).
    pub node: Option<RosNodeBuilder>,
    pub ground_domain: Option<u16>,
}

/// A running HMI: where it listens, and the task to await.
#[derive(Debug)]
pub struct Running {
    pub addr: SocketAddr,
    pub task: tokio::task::JoinHandle<Result<(), HmiError>>,
}

/// Binds, subscribes and serves until `shutdown`; returns once listening (port 0 gets a free port).
pub async fn start(config: HmiConfig, shutdown: Shutdown) -> Result<Running, HmiError> {
    let hello = protocol::ServerMsg::Hello {
        node: NODE_NAME.into(),
        default_addr: config.default_addr.clone(),
        direct_addr: config.direct_addr.clone(),
        ground_domain: config.ground_domain,
    };
    let state = Arc::new(server::AppState { hub: telemetry::Hub::new(), hello, shutdown: shutdown.clone() });
    state.hub.publish_json("scenario", &telemetry::scenario_json(&config.scenario));
    let node = match config.node {
        Some(b) => {
            let (mut node, _params) = b.build::<HmiParams>()?;
            server::spawn_telemetry(&mut node, state.clone())?;
            Some(node)
        }
        None => None,
    };
    let listener = tokio::net::TcpListener::bind(config.listen).await.map_err(|source| HmiError::Listen { addr: config.listen, source })?;
    let addr = listener.local_addr().map_err(|source| HmiError::Listen { addr: config.listen, source })?;
    tracing::info!(url = %format!("http://{addr}/"), rcp = %config.default_addr, "HMI serving");
    let app = server::router(state);
    let task = tokio::spawn(async move {
        let stop = shutdown.clone();
        let served = axum::serve(listener, app).with_graceful_shutdown(async move { stop.wait().await }).await;
        if let Some(n) = node {
            n.shutdown().await;
        }
        served.map_err(|source| HmiError::Serve { source })
    });
    Ok(Running { addr, task })
}

/// Runs the HMI until `shutdown`.
pub async fn run(config: HmiConfig, shutdown: Shutdown) -> Result<(), HmiError> {
    let running = start(config, shutdown).await?;
    running.task.await.unwrap_or(Ok(()))
}
