//! The relay's configuration: strict YAML (`config/delay_relay.yaml`), units in field names.

use std::net::SocketAddr;
use std::path::Path;

use regex::Regex;
use serde::{Deserialize, Serialize};

use crate::link::{LinkParams, OutageWindow, ParamError};
use crate::store::StoreConfig;

/// The whole relay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Robot DDS domain; `None`: `ROS_DOMAIN_ID`, else 0.
    pub robot_domain_id: Option<u16>,
    /// Ground DDS domain; `None`: robot domain + `ground_domain_offset`.
    pub ground_domain_id: Option<u16>,
    pub ground_domain_offset: u16,
    /// Ground to robot (operator commands).
    pub uplink: DirectionConfig,
    /// Robot to ground (telemetry).
    pub downlink: DirectionConfig,
    pub rcp: RcpPortConfig,
    /// The delayed TLS port: TLS connections' bytes to the gateway's TLS port, delayed unread (off by default,
    /// as the gateway's TLS port is; no loss, and `max_line_bytes` is the chunk size).
    pub rcp_tls: RcpPortConfig,
    /// Bounds of what each direction may hold (each direction gets its own store).
    pub store: StoreConfig,
    /// History depth of the relay's readers and writers (discovery does not carry the writer's).
    pub qos_depth: usize,
    /// A reliable reader on the far side that has acknowledged nothing for this long is taken for dead (killed
    /// without leaving the graph): the topic's writer gets a standby that the live readers switch to, losing
    /// nothing, when the dead reader has filled the send window (`handover`).
    pub dead_reader_timeout_s: f64,
    /// How often the domains are scanned for new writers to relay.
    pub discovery_interval_s: f64,
    /// How often `/link_state` is published.
    pub link_state_rate_hz: f64,
    /// How often the ground end sends a keepalive through the uplink (`keepalive`).
    pub keepalive_s: f64,
    /// The robot end takes the ground for silent (`/link_state` on the robot domain says down) once nothing has
    /// arrived through the uplink for this long; it must exceed `keepalive_s`.
    pub link_timeout_s: f64,
    /// Seed of the loss and jitter draws; `None`: a fresh one each run.
    pub rng_seed: Option<u64>,
    /// Run the DDS side (off: only the delayed RCP port, e.g. for tests without DDS).
    pub dds_enabled: bool,
    /// The system runs in simulated time: `--use-sim-time` sets it, as the launcher passes it with `--time-scale`.
    pub use_sim_time: bool,
    /// What the link's seconds are in simulated time (delays, jitter, bandwidth, outage windows, keepalives):
    /// `sim` (the default) follows `/clock` on the robot domain ([`crate::clock`]), `wall` keeps wall-clock
    /// seconds whatever the simulation's pace. Without `use_sim_time` they are wall-clock seconds either way.
    pub link_time: LinkTime,
}

/// The clock the link counts in when the system runs in simulated time ([`Config::link_time`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkTime {
    /// Simulated seconds, from `/clock`.
    #[default]
    Sim,
    /// Wall-clock seconds.
    Wall,
}

/// One direction: its link settings and the topics it carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DirectionConfig {
    /// One-way delay, 0 to hours.
    pub delay_s: f64,
    /// Half-width of a uniform jitter on the delay.
    pub jitter_s: f64,
    /// Loss probability, 0..=1.
    pub loss: f64,
    /// Bytes per second; 0: unlimited.
    pub bandwidth_bps: u64,
    /// Scheduled outages, seconds since the relay started.
    pub outages: Vec<OutageWindow>,
    /// Topics carried: each entry is a regular expression matched against the whole topic name
    /// (so a plain name like `/tf` matches only itself).
    pub topics: Vec<String>,
}

/// The delayed RCP port.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RcpPortConfig {
    pub enabled: bool,
    /// Where operators connect.
    pub listen: SocketAddr,
    /// The gateway's own port.
    pub gateway: SocketAddr,
    pub connect_timeout_s: f64,
    /// Bytes each direction of one connection may hold in the link.
    pub buffer_bytes: u64,
    /// A line longer than this is forwarded in pieces of this size (the gateway answers KO).
    pub max_line_bytes: usize,
    /// Whether the configured loss applies to RCP lines too. Off by default: the operator's
    /// stream is reliable end to end (retransmitted, so a loss shows as delay, not as a gap).
    pub apply_loss: bool,
    /// Connections served at once.
    pub max_connections: usize,
    /// A client (or gateway) whose socket takes no byte for this long is dropped, as on the gateway: a reader
    /// that stopped reading must not hold the link's releases up.
    pub write_timeout_s: f64,
    /// A connection with no byte in either direction for this long is closed (after the gateway's own idle
    /// timeout, so this is the backstop for a half-open peer).
    pub idle_timeout_s: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            robot_domain_id: None,
            ground_domain_id: None,
            ground_domain_offset: 1,
            uplink: DirectionConfig {
                delay_s: 1.3,
                topics: ["/joint_trajectory", "/initialpose"].map(String::from).to_vec(),
                ..DirectionConfig::default()
            },
            downlink: DirectionConfig {
                delay_s: 1.3,
                topics: [
                    "/joint_states",
                    "/tf",
                    "/tf_static",
                    "/robot_description",
                    "/odom",
                    "/detections",
                    "/joint_trajectory_status",
                    "/rcp/.*",
                ]
                .map(String::from)
                .to_vec(),
                ..DirectionConfig::default()
            },
            rcp: RcpPortConfig::default(),
            rcp_tls: RcpPortConfig {
                enabled: false,
                listen: SocketAddr::from(([127, 0, 0, 1], 4750)),
                gateway: SocketAddr::from(([127, 0, 0, 1], 4749)),
                max_line_bytes: 16 * 1024,
                ..RcpPortConfig::default()
            },
            store: StoreConfig::default(),
            qos_depth: 10,
            dead_reader_timeout_s: 0.5,
            discovery_interval_s: 0.5,
            link_state_rate_hz: 1.0,
            keepalive_s: 1.0,
            link_timeout_s: 5.0,
            rng_seed: None,
            dds_enabled: true,
            use_sim_time: false,
            link_time: LinkTime::Sim,
        }
    }
}

impl Default for DirectionConfig {
    fn default() -> Self {
        Self { delay_s: 0.0, jitter_s: 0.0, loss: 0.0, bandwidth_bps: 0, outages: Vec::new(), topics: Vec::new() }
    }
}

impl Default for RcpPortConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            listen: SocketAddr::from(([127, 0, 0, 1], 4748)),
            gateway: SocketAddr::from(([127, 0, 0, 1], 4747)),
            connect_timeout_s: 3.0,
            buffer_bytes: 1 << 20,
            max_line_bytes: 4096,
            apply_loss: false,
            max_connections: 64,
            write_timeout_s: 30.0,
            idle_timeout_s: 3600.0,
        }
    }
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A lost chunk of a TLS stream breaks the whole connection.
    #[error("rcp_tls.apply_loss: a TLS stream cannot lose bytes (a lost chunk ends the connection); set it false")]
    TlsLoss,
    /// The robot end would take the ground for silent between two keepalives.
    #[error("link_timeout_s ({timeout_s}) must exceed keepalive_s ({keepalive_s}), or the ground is lost between two keepalives")]
    LinkTimeout { timeout_s: f64, keepalive_s: f64 },
    #[error("reading {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("parsing {path}: {source}")]
    Parse { path: String, source: serde_yaml::Error },
    #[error("{direction}: {source}")]
    Link { direction: &'static str, source: ParamError },
    #[error("{direction}: topic pattern {pattern:?}: {source}")]
    Pattern { direction: &'static str, pattern: String, source: regex::Error },
    #[error("{name} must be > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    /// Simulated time comes from `/clock`, which only the DDS side reads.
    #[error("link_time sim under use_sim_time needs dds_enabled: the relay follows /clock on the robot's DDS domain (or set link_time: wall)")]
    SimTimeWithoutDds,
}

impl Config {
    /// Reads a file holding either the relay's config alone or a document with a `delay_relay:` section.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: p.clone(), source })?;
        Self::parse(&text, &p)
    }

    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let parse_err = |source| ConfigError::Parse { path: origin.to_owned(), source };
        let value: serde_yaml::Value = serde_yaml::from_str(text).map_err(parse_err)?;
        let section = match value.get("delay_relay") {
            Some(s) => s.clone(),
            None => value,
        };
        let config: Config = if section.is_null() { Config::default() } else { serde_yaml::from_value(section).map_err(parse_err)? };
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        for (direction, d) in [("uplink", &self.uplink), ("downlink", &self.downlink)] {
            d.link().validate().map_err(|source| ConfigError::Link { direction, source })?;
            d.patterns(direction)?;
        }
        for (name, value) in [
            ("discovery_interval_s", self.discovery_interval_s),
            ("dead_reader_timeout_s", self.dead_reader_timeout_s),
            ("link_state_rate_hz", self.link_state_rate_hz),
            ("keepalive_s", self.keepalive_s),
            ("link_timeout_s", self.link_timeout_s),
            ("rcp.connect_timeout_s", self.rcp.connect_timeout_s),
            ("qos_depth", self.qos_depth as f64),
            ("rcp.max_line_bytes", self.rcp.max_line_bytes as f64),
            ("rcp.max_connections", self.rcp.max_connections as f64),
            ("rcp_tls.connect_timeout_s", self.rcp_tls.connect_timeout_s),
            ("rcp_tls.max_line_bytes", self.rcp_tls.max_line_bytes as f64),
            ("rcp_tls.max_connections", self.rcp_tls.max_connections as f64),
            ("rcp.write_timeout_s", self.rcp.write_timeout_s),
            ("rcp.idle_timeout_s", self.rcp.idle_timeout_s),
            ("rcp_tls.write_timeout_s", self.rcp_tls.write_timeout_s),
            ("rcp_tls.idle_timeout_s", self.rcp_tls.idle_timeout_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::NotPositive { name, value });
            }
        }
        if self.link_timeout_s <= self.keepalive_s {
            return Err(ConfigError::LinkTimeout { timeout_s: self.link_timeout_s, keepalive_s: self.keepalive_s });
        }
        if self.rcp_tls.apply_loss {
            return Err(ConfigError::TlsLoss);
        }
        if self.sim_link_time() && !self.dds_enabled {
            return Err(ConfigError::SimTimeWithoutDds);
        }
        Ok(())
    }

    /// Whether the link counts in simulated seconds.
    pub fn sim_link_time(&self) -> bool {
        self.use_sim_time && self.link_time == LinkTime::Sim
    }

    /// The keepalive's settings.
    pub fn keepalive(&self) -> crate::keepalive::Keepalive {
        crate::keepalive::Keepalive {
            interval: std::time::Duration::from_secs_f64(self.keepalive_s),
            timeout: std::time::Duration::from_secs_f64(self.link_timeout_s),
        }
    }

    /// The robot domain: the config's, else `ROS_DOMAIN_ID`, else 0.
    pub fn robot_domain(&self) -> u16 {
        self.robot_domain_id
            .or_else(|| std::env::var("ROS_DOMAIN_ID").ok().and_then(|v| v.trim().parse().ok()))
            .unwrap_or(0)
    }

    pub fn ground_domain(&self) -> u16 {
        self.ground_domain_id.unwrap_or_else(|| self.robot_domain().saturating_add(self.ground_domain_offset))
    }
}

impl DirectionConfig {
    /// Takes over the link settings of `p` (the topics stay).
    pub fn set_link(&mut self, p: LinkParams) {
        self.delay_s = p.delay_s;
        self.jitter_s = p.jitter_s;
        self.loss = p.loss;
        self.bandwidth_bps = p.bandwidth_bps;
        self.outages = p.outages;
    }

    /// The link model's settings of this direction.
    pub fn link(&self) -> LinkParams {
        LinkParams {
            delay_s: self.delay_s,
            jitter_s: self.jitter_s,
            loss: self.loss,
            bandwidth_bps: self.bandwidth_bps,
            outages: self.outages.clone(),
        }
    }

    /// The topic patterns, anchored so that they match whole names.
    pub fn patterns(&self, direction: &'static str) -> Result<Vec<Regex>, ConfigError> {
        self.topics
            .iter()
            .map(|p| {
                Regex::new(&format!("^(?:{p})$"))
                    .map_err(|source| ConfigError::Pattern { direction, pattern: p.clone(), source })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_config_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/delay_relay.yaml");
        let c = Config::load(&path).expect("config/delay_relay.yaml is valid");
        assert!(c.uplink.delay_s > 0.0);
        assert!(!c.downlink.topics.is_empty());
    }

    #[test]
    fn section_of_a_larger_file_and_unknown_keys() {
        let c = Config::parse("delay_relay:\n  ground_domain_id: 9\n  uplink: { delay_s: 3, topics: ['/cmd'] }\n", "t")
            .expect("valid");
        assert_eq!((c.ground_domain(), c.uplink.delay_s), (9, 3.0));
        assert!(Config::parse("uplink: { delay: 3 }\n", "t").is_err());
        assert!(Config::parse("bogus: 1\n", "t").is_err());
        assert!(matches!(Config::parse("uplink: { loss: 2 }\n", "t"), Err(ConfigError::Link { .. })));
        assert!(matches!(Config::parse("uplink: { topics: ['(('] }\n", "t"), Err(ConfigError::Pattern { .. })));
        assert!(matches!(Config::parse("dead_reader_timeout_s: 0\n", "t"), Err(ConfigError::NotPositive { .. })));
    }

    #[test]
    fn link_time_is_simulated_only_under_use_sim_time_and_needs_the_dds_side() {
        let c = Config::parse("link_time: wall\n", "t").expect("valid");
        assert_eq!(c.link_time, LinkTime::Wall);
        assert!(!Config { use_sim_time: true, ..c }.sim_link_time());
        let c = Config::default();
        assert!(!c.sim_link_time(), "wall-clock seconds when the system runs in real time");
        assert!(Config { use_sim_time: true, ..Config::default() }.sim_link_time());
        let err = Config { use_sim_time: true, dds_enabled: false, ..Config::default() }.validate().expect_err("no /clock");
        assert!(err.to_string().contains("link_time: wall"), "{err}");
        assert!(Config { dds_enabled: false, ..Config::default() }.validate().is_ok());
        assert!(Config::parse("link_time: lunar\n", "t").is_err());
    }

    #[test]
    fn patterns_match_whole_names() {
        let d = DirectionConfig { topics: vec!["/tf".into(), "/rcp/.*".into()], ..Default::default() };
        let p = d.patterns("downlink").expect("valid");
        let hit = |n: &str| p.iter().any(|r| r.is_match(n));
        assert!(hit("/tf") && hit("/rcp/transcript"));
        assert!(!hit("/tf_static") && !hit("/x/tf"));
    }
}
