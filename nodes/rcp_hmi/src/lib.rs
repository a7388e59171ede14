//! `rcp_hmi`, the operator's web HMI (the seed paper's Fig. 5 as a web page): it serves the page from the
//! binary and a WebSocket that carries RCP lines to and from the gateway, through the delayed port by default,
//! and the ground-domain telemetry (camera pictures, detections, the estimated pose, joint states, link state).
//!
//! [`session::Session`] is the sans-IO core of one page's RCP session (reconnecting after a lost connection,
//! every command's state, only to the configured gateways); [`access`] decides who may use the HMI (the run's
//! token, the WebSocket's `Origin`, the page's security headers); [`telemetry`] turns ROS messages into the
//! page's JSON; [`run`] puts them on `http://127.0.0.1:8047/` and on the ROS graph as `/rcp_hmi`.

pub mod access;
pub mod config;
pub mod protocol;
mod server;
pub mod session;
pub mod telemetry;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rcp_common::{CommonError, RosNodeBuilder, Scenario, Shutdown};

pub use server::{APP_JS, INDEX_HTML, STYLE_CSS};

/// The ROS node name.
pub const NODE_NAME: &str = "rcp_hmi";
/// Where the page is served by default.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8047";

#[derive(Debug, thiserror::Error)]
pub enum HmiError {
    /// The `gateway_tls` files cannot be used.
    #[error("gateway_tls: {0}")]
    Tls(#[from] rcp_tls::TlsError),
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

/// The HMI's ROS parameters: only where its config file is. Its settings are not ROS parameters on purpose:
/// who may open the page and which hosts it reaches must not be changeable by any DDS participant.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HmiParams {
    /// The HMI config file (config/hmi.yaml), relative to the params file's folder; empty: built-in defaults.
    pub hmi_config: String,
}

impl rcp_common::NodeParams for HmiParams {}

impl HmiParams {
    /// The HMI config file, resolved against the params file's folder; `None` for the built-in defaults.
    pub fn hmi_config_path(&self, params_file: Option<&Path>) -> Option<PathBuf> {
        if self.hmi_config.is_empty() {
            return None;
        }
        let path = PathBuf::from(&self.hmi_config);
        match params_file.and_then(Path::parent) {
            Some(dir) if path.is_relative() => Some(dir.join(path)),
            _ => Some(path),
        }
    }
}

/// What the HMI needs to run.
#[derive(Debug, Clone)]
pub struct HmiConfig {
    /// Listen address, gateway addresses, allowed origins, limits (`token_file` and `secret_file` are read by
    /// the binary into `token` and `operator_secret`).
    pub settings: config::HmiSettings,
    /// Offer the gateway's own port first instead of the delayed one.
    pub direct_first: bool,
    pub token: access::Token,
    /// The operator secret sent when the page gives none.
    pub operator_secret: Option<Secret>,
    pub scenario: Scenario,
    /// The node on the ground domain; `None` runs without telemetry (tests of the RCP side).
    pub node: Option<RosNodeBuilder>,
    pub ground_domain: Option<u16>,
}

/// A secret that `Debug` does not show.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(pub String);

impl std::fmt::Debug for Secret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Secret(***)")
    }
}

/// A running HMI: where it listens, the URL to open, and the task to await.
#[derive(Debug)]
pub struct Running {
    pub addr: SocketAddr,
    pub url: String,
    pub task: tokio::task::JoinHandle<Result<(), HmiError>>,
}

/// Binds, subscribes and serves until `shutdown`; returns once listening (port 0 gets a free port).
pub async fn start(config: HmiConfig, shutdown: Shutdown) -> Result<Running, HmiError> {
    let s = &config.settings;
    // Read before anything listens: a wrong file ends the start with its name.
    let gateway_tls = s.gateway_tls.as_ref().map(|t| t.files().config()).transpose()?;
    let listener = tokio::net::TcpListener::bind(s.listen).await.map_err(|source| HmiError::Listen { addr: s.listen, source })?;
    let addr = listener.local_addr().map_err(|source| HmiError::Listen { addr: s.listen, source })?;
    let delayed = protocol::GatewayChoice { name: "delayed", addr: s.gateway.clone() };
    let direct = protocol::GatewayChoice { name: "direct", addr: s.gateway_direct.clone() };
    let gateways = if config.direct_first { vec![direct, delayed] } else { vec![delayed, direct] };
    let hello = protocol::ServerMsg::Hello {
        node: NODE_NAME.into(),
        default_addr: gateways[0].addr.clone(),
        direct_addr: s.gateway_direct.clone(),
        gateways: gateways.clone(),
        secret_held: config.operator_secret.is_some(),
        ground_domain: config.ground_domain,
    };
    let origins = access::Origins::new(addr, &s.allowed_origins);
    let url = access::page_url(addr, &config.token);
    // Logged before the node exists, so the line stays on the console: /rosout would carry the token to every
    // participant of the ground domain and into the bags.
    tracing::info!(rcp = %gateways[0].addr, origins = ?origins.list(), "HMI serving, open {url}");
    if addr.ip().is_unspecified() && s.allowed_origins.is_empty() {
        tracing::warn!("listening on every interface: pages loaded by another name than 127.0.0.1 or localhost need that origin (http://HOST:{}) in allowed_origins", addr.port());
    }
    let state = Arc::new(server::AppState {
        hub: telemetry::Hub::new(),
        hello,
        shutdown: shutdown.clone(),
        port: addr.port(),
        token: config.token.clone(),
        csp: origins.content_security_policy(),
        origins,
        pages: Arc::new(tokio::sync::Semaphore::new(s.max_connections)),
        max_connections: s.max_connections,
        max_message_bytes: s.max_message_bytes,
        gateways: gateways.into_iter().map(|g| g.addr).collect(),
        operator_secret: config.operator_secret.clone().map(|s| s.0),
        gateway_tls,
    });
    state.hub.publish_json("scenario", &telemetry::scenario_json(&config.scenario));
    let node = match config.node {
        Some(b) => {
            let (mut node, _params) = b.build::<HmiParams>()?;
            server::spawn_telemetry(&mut node, state.clone())?;
            Some(node)
        }
        None => None,
    };
    let app = server::router(state);
    let task = tokio::spawn(async move {
        let stop = shutdown.clone();
        let served = axum::serve(listener, app).with_graceful_shutdown(async move { stop.wait().await }).await;
        if let Some(n) = node {
            n.shutdown().await;
        }
        served.map_err(|source| HmiError::Serve { source })
    });
    Ok(Running { addr, url, task })
}

/// Runs the HMI until `shutdown`.
pub async fn run(config: HmiConfig, shutdown: Shutdown) -> Result<(), HmiError> {
    let running = start(config, shutdown).await?;
    running.task.await.unwrap_or(Ok(()))
}
