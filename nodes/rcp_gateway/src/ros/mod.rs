//! The gateway as the ROS 2 node `/rcp_gateway`: [`RosRobot`] reaches the planners, the simulator and the relay;
//! the dialogue goes out on `/rcp/transcript` and `/rcp/notifications`; [`run_node`] puts it all together with the
//! TCP server.

pub mod dialogue;
pub mod events;
pub mod goals;
pub mod names;
pub mod params;
pub mod robot;
pub mod sensors;
pub mod stillness;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rcp_common::params::{NodeParams, ParamError};
use rcp_common::{CommonError, RosNodeBuilder, Shutdown};
use rcp_msgs::rcp::{Notification, RcpLine};
use ros2_client::Publisher;
use serde::{Deserialize, Serialize};
use tokio::sync::mpsc;
use tracing::{info, warn};

pub use robot::{RosRobot, RosRobotConfig, RosRobotError};

use crate::config::GatewayConfig;
use crate::server::GatewayError;
use crate::transcript::{ChannelTranscript, TranscriptEntry};

/// Notifications of robot events waiting for their publisher.
const NOTIFICATION_QUEUE: usize = 1024;

/// The node's ROS 2 parameters (the `rcp_gateway:` section of `config/params.yaml`). Read at start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewayParams {
    /// The gateway config file (profiles, limits, RCP parameter name map). A relative path is taken from the
    /// params file's folder; empty: the built-in defaults (the same as the shipped `config/gateway.yaml`).
    pub gateway_config: String,
    /// TCP address operators connect to; empty: the gateway config's `listen`. `--listen` overrides both.
    pub listen: String,
    /// An object missing from the camera this long is reported lost (one missed frame must not flap).
    pub detection_hold_off_s: f64,
    /// The link reads DEGRADED this long after a message was dropped.
    pub link_degraded_s: f64,
    /// Once the relay has published `/link_state`, a silence this long takes the link DOWN (`on_link_loss`
    /// applies): the relay is gone or hangs, and its last word no longer holds. It must exceed the relay's
    /// period (`link_state_rate_hz`, once a second by default); 0: never.
    pub link_state_timeout_s: f64,
    /// A node whose `/rcp/heartbeat` stops for this long is lost: a motion that depends on it (its planner, the
    /// simulator) fails `UNAVAILABLE` naming it, and a watched node's loss is notified as a fault.
    pub heartbeat_timeout_s: f64,
    /// Nodes whose loss and return are notified as faults.
    pub watched_nodes: Vec<String>,
    /// STOP completes when every joint moves slower than this, rad/s...
    pub still_velocity_rad_s: f64,
    /// ...for this long, s.
    pub still_hold_s: f64,
    /// Transcript entries waiting for the publisher; beyond it entries are dropped (and counted), never waited for.
    pub transcript_queue: i64,
}

impl Default for GatewayParams {
    fn default() -> Self {
        GatewayParams {
            gateway_config: String::new(),
            listen: String::new(),
            detection_hold_off_s: 2.0,
            link_degraded_s: 5.0,
            link_state_timeout_s: 3.0,
            heartbeat_timeout_s: rcp_common::heartbeat::LOST_AFTER.as_secs_f64(),
            watched_nodes: ["/gait_planner", "/arm_planner", "/joint_state_sim", "/delay_relay", "/recorder"]
                .map(String::from)
                .to_vec(),
            still_velocity_rad_s: 0.05,
            still_hold_s: 0.2,
            transcript_queue: 65_536,
        }
    }
}

impl NodeParams for GatewayParams {
    fn validate(&self) -> Result<(), ParamError> {
        ParamError::check_range("detection_hold_off_s", self.detection_hold_off_s, 0.0, 60.0)?;
        ParamError::check_range("link_degraded_s", self.link_degraded_s, 0.0, 3600.0)?;
        ParamError::check_range("link_state_timeout_s", self.link_state_timeout_s, 0.0, 3600.0)?;
        // Below three beats a busy machine's scheduling would be taken for a death.
        ParamError::check_range("heartbeat_timeout_s", self.heartbeat_timeout_s, 0.3, 60.0)?;
        ParamError::check_range("still_velocity_rad_s", self.still_velocity_rad_s, 1e-4, 1.0)?;
        ParamError::check_range("still_hold_s", self.still_hold_s, 0.0, 5.0)?;
        ParamError::check_range("transcript_queue", self.transcript_queue as f64, 1.0, 1e7)?;
        if !self.listen.is_empty() && self.listen.parse::<SocketAddr>().is_err() {
            return Err(ParamError::Invalid { name: "listen".into(), reason: format!("{:?} is not an address like 127.0.0.1:4747", self.listen) });
        }
        if let Some(bad) = self.watched_nodes.iter().find(|n| !n.starts_with('/')) {
            return Err(ParamError::Invalid { name: "watched_nodes".into(), reason: format!("{bad:?} is not a fully qualified node name") });
        }
        Ok(())
    }
}

impl GatewayParams {
    /// The gateway config file, resolved against the params file's folder; `None` for the built-in defaults.
    pub fn gateway_config_path(&self, params_file: Option<&Path>) -> Option<PathBuf> {
        if self.gateway_config.is_empty() {
            return None;
        }
        let path = PathBuf::from(&self.gateway_config);
        match params_file.and_then(Path::parent) {
            Some(dir) if path.is_relative() => Some(dir.join(path)),
            _ => Some(path),
        }
    }
}

/// Why the node could not run.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    Robot(#[from] RosRobotError),
    #[error(transparent)]
    Gateway(#[from] GatewayError),
}

/// What [`run_node`] needs.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// The gateway's own config (after overrides).
    pub gateway: GatewayConfig,
    /// The node's ROS parameters, as resolved from the params file.
    pub params: GatewayParams,
    /// How to bring the node up.
    pub node: RosNodeBuilder,
}

impl NodeConfig {
    /// The ROS side's settings.
    pub fn robot_config(&self) -> RosRobotConfig {
        let mut param_nodes: Vec<String> = self.gateway.params.values().map(|s| s.node.clone()).collect();
        param_nodes.sort();
        param_nodes.dedup();
        RosRobotConfig {
            robot_timeout: self.gateway.robot_timeout(),
            cancel_timeout: self.gateway.cancel_timeout(),
            detection_hold_off: Duration::from_secs_f64(self.params.detection_hold_off_s.max(0.0)),
            link_degraded: Duration::from_secs_f64(self.params.link_degraded_s.max(0.0)),
            link_state_timeout: (self.params.link_state_timeout_s > 0.0).then(|| Duration::from_secs_f64(self.params.link_state_timeout_s)),
            lost_after: Duration::from_secs_f64(self.params.heartbeat_timeout_s.max(0.3)),
            watched_nodes: self.params.watched_nodes.clone(),
            still_velocity_rad_s: self.params.still_velocity_rad_s,
            still_hold: Duration::from_secs_f64(self.params.still_hold_s.max(0.0)),
            param_nodes,
            trajectory_source: "/joint_state_sim".into(),
        }
    }
}

/// Runs `/rcp_gateway` until `shutdown`: the node, its robot port and dialogue publishers, and the TCP server.
/// Shutdown order: stop accepting and close the sessions, end the robot's tasks, flush the dialogue, leave the
/// graph.
pub async fn run_node(config: NodeConfig, shutdown: Shutdown) -> Result<(), NodeError> {
    let robot_config = config.robot_config();
    let (mut node, _params) = config.node.build::<GatewayParams>()?;
    let lines = node.publisher::<RcpLine>(names::TRANSCRIPT, &names::transcript_qos())?;
    let notes = node.publisher::<Notification>(names::NOTIFICATIONS, &names::transcript_qos())?;
    let queue = usize::try_from(config.params.transcript_queue).unwrap_or(1).max(1);
    let (sink, entries) = ChannelTranscript::new(queue);
    let sink = Arc::new(sink);
    let (notes_tx, notes_rx) = mpsc::channel(NOTIFICATION_QUEUE);
    let robot = Arc::new(RosRobot::start(node, robot_config, notes_tx)?);
    let publisher = tokio::spawn(publish_dialogue(lines, notes, entries, notes_rx));

    let served = crate::server::run(config.gateway, robot.clone(), sink.clone(), shutdown.wait()).await;
    if sink.dropped() > 0 {
        warn!(dropped = sink.dropped(), "transcript entries dropped: the publisher could not keep up");
    }
    drop(sink);
    let node = match Arc::try_unwrap(robot) {
        Ok(robot) => robot.stop().await,
        Err(_) => None,
    };
    let _ = tokio::time::timeout(Duration::from_secs(5), publisher).await;
    if let Some(node) = node {
        node.shutdown().await;
    }
    served?;
    Ok(())
}

/// Publishes the transcript and the notifications; ends when both queues have closed and are drained.
async fn publish_dialogue(
    lines: Publisher<RcpLine>,
    notes: Publisher<Notification>,
    mut entries: mpsc::Receiver<TranscriptEntry>,
    mut events: mpsc::Receiver<Notification>,
) {
    let mut builder = dialogue::LineBuilder::default();
    let mut picker = dialogue::NotificationPicker::default();
    let (mut entries_open, mut events_open) = (true, true);
    let mut failures = 0u64;
    while entries_open || events_open {
        let note = tokio::select! {
            entry = entries.recv(), if entries_open => match entry {
                Some(entry) => {
                    if lines.async_publish(builder.line(&entry)).await.is_err() {
                        failures += 1;
                    }
                    picker.pick(&entry)
                }
                None => {
                    entries_open = false;
                    None
                }
            },
            note = events.recv(), if events_open => match note {
                Some(note) => Some(note),
                None => {
                    events_open = false;
                    None
                }
            },
        };
        if let Some(note) = note {
            if notes.async_publish(note).await.is_err() {
                failures += 1;
            }
        }
    }
    if failures > 0 {
        warn!(failures, "dialogue messages that could not be published");
    }
    info!("dialogue publisher stopped");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_params_are_valid_and_bad_ones_are_refused() {
        GatewayParams::default().validate().expect("defaults valid");
        let bad = GatewayParams { listen: "localhost".into(), ..Default::default() };
        assert!(bad.validate().is_err());
        let bad = GatewayParams { watched_nodes: vec!["gait_planner".into()], ..Default::default() };
        assert!(bad.validate().is_err());
        let bad = GatewayParams { detection_hold_off_s: -1.0, ..Default::default() };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_config_path_is_taken_from_the_params_files_folder() {
        let p = GatewayParams { gateway_config: "gateway.yaml".into(), ..Default::default() };
        assert_eq!(p.gateway_config_path(Some(Path::new("/repo/config/params.yaml"))), Some(PathBuf::from("/repo/config/gateway.yaml")));
        assert_eq!(p.gateway_config_path(None), Some(PathBuf::from("gateway.yaml")));
        let abs = GatewayParams { gateway_config: "/etc/rcp/gw.yaml".into(), ..Default::default() };
        assert_eq!(abs.gateway_config_path(Some(Path::new("/repo/config/params.yaml"))), Some(PathBuf::from("/etc/rcp/gw.yaml")));
        assert_eq!(GatewayParams::default().gateway_config_path(None), None);
    }

    #[test]
    fn every_map_node_gets_parameter_clients_once() {
        let config = NodeConfig { gateway: GatewayConfig::default(), params: GatewayParams::default(), node: RosNodeBuilder::new("rcp_gateway") };
        let robot = config.robot_config();
        assert_eq!(robot.param_nodes, ["/arm_planner", "/delay_relay", "/gait_planner", "/joint_state_sim"]);
        assert_eq!(robot.robot_timeout, config.gateway.robot_timeout());
    }
}
