//! The gateway's configuration: listen address, limits, timeouts, profiles and the RCP-name-to-ROS-parameter map.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rcp_protocol::{NotificationKind, NotificationSet, MAX_LINE_BYTES};
use serde::{Deserialize, Serialize};

use crate::robot::{ParamKind, ParamTarget};
use crate::tls::TlsConfig;

/// Prefix of the environment variables that override profile secrets (see
/// [`GatewayConfig::apply_secret_overrides`]).
pub const SECRET_ENV_PREFIX: &str = "RCP_GATEWAY_SECRET_";

/// The operator secret the project ships: it only guards against mistakes on loopback, and the gateway refuses
/// to serve plain TCP beyond loopback while a profile still has it.
pub const DEFAULT_SECRET: &str = "hoap3";

/// What `--print-default-config` prints in place of a secret.
pub const REDACTED_SECRET: &str = "***";

/// Everything the gateway reads from its config file. Unknown keys are refused; every field has a default, printed
/// by `rcp_gateway --print-default-config`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewayConfig {
    /// Where operators connect; the default `127.0.0.1:4747` is the port operators, scripts and the README rely on.
    pub listen: SocketAddr,
    /// Sessions served at once; a connection beyond it gets `KO RCP UNAVAILABLE ...` and is closed. At most half
    /// of them may be unauthenticated: a new connection beyond that half closes the oldest unauthenticated one,
    /// so silent sockets never keep an operator out.
    pub max_sessions: usize,
    /// A session that has not CONNECTed within this long gets `KO RCP NOT_CONNECTED ...` and is closed.
    pub auth_timeout_s: f64,
    /// `BAD_SECRET` answers after which a session is closed.
    pub max_bad_secrets: u32,
    /// Once a peer address has had `max_bad_secrets` failures, each further CONNECT with a secret from it is
    /// answered after this delay, doubled at each failure...
    pub bad_secret_delay_s: f64,
    /// ...up to this.
    pub bad_secret_max_delay_s: f64,
    /// Commands of one session waiting on the robot (QUERY PARAM, SET, POSITION); one more gets `KO ... BUSY`.
    pub max_inflight: usize,
    /// Lines per second one session may send on average; beyond it the gateway reads its socket later (the
    /// lines wait in the client's socket, none is refused or lost).
    pub line_rate_hz: f64,
    /// Lines one session may send at once above that rate.
    pub line_burst: u32,
    /// Idle time before TCP keepalive probes on every RCP socket (a peer that vanished without a FIN is found).
    pub keepalive_s: f64,
    /// A session that sends nothing for this long is closed (and loses control). Long, because lines may cross a
    /// link with minutes of delay.
    pub idle_timeout_s: f64,
    /// A connected session whose connection drops (or idles out) is kept this long for `CONNECT ... RESUME
    /// <token>`, with its control lock, subscriptions and the lines addressed to it; 0: sessions end with their
    /// connection.
    pub resume_grace_s: f64,
    /// Lines kept for a dropped session; beyond it the oldest are dropped (and the resume says how many).
    pub resume_buffer_lines: usize,
    /// Longest line content in bytes; at most the protocol's 1024.
    pub max_line_bytes: usize,
    /// Lines waiting to be written to one client; a client that lets it fill is dropped.
    pub output_queue_lines: usize,
    /// A client whose socket accepts no byte for this long is dropped (it may still be reading, just too slowly).
    pub write_timeout_s: f64,
    /// Motions waiting in the robot-side queue; one more gets `KO ... QUEUE_FULL`.
    pub queue_capacity: usize,
    /// Longest wait for a planner to accept a goal or a service to answer.
    pub robot_timeout_s: f64,
    /// Longest wait, after a cancel, for a planner to report the motion ended.
    pub cancel_timeout_s: f64,
    /// Shortest interval between two PROGRESS notifications of one motion.
    pub progress_interval_s: f64,
    /// The robot asks the controlling session for a fix (a robot-initiated `QUERY POSITION`) while its estimate's
    /// confidence is below this; 0: never.
    pub position_query_below: f64,
    /// At most one such question per this many seconds.
    pub position_query_interval_s: f64,
    /// GRAB's strategy dialogue.
    pub strategy: StrategyConfig,
    /// What becomes of the queued motions when one fails: `halt` (default) answers each `KO ... ABORTED`, so
    /// a GRAB never runs after its GOTO failed; `continue` starts the next one as if nothing happened.
    pub on_failure: FailurePolicy,
    /// What the robot does when the ground goes silent (the relay's robot end says the link is down):
    /// `finish_current` (default) lets the running motion end and holds the queue until the link is back;
    /// `hold` also stops the running motions at once at a stable posture; `continue` goes on as if nothing happened.
    pub on_link_loss: LinkLossPolicy,
    /// Kinds a new session receives until it SUBSCRIBEs/UNSUBSCRIBEs.
    pub default_subscriptions: Vec<SubscriptionKind>,
    /// CONNECT profiles by (lower-case) name.
    pub profiles: BTreeMap<String, ProfileConfig>,
    /// RCP parameter names (QUERY PARAM / SET) and the ROS parameters behind them.
    pub params: BTreeMap<String, ParamSpec>,
    /// RCP over TLS, beside the plain port.
    pub tls: TlsConfig,
}

/// What happens when no USE STRATEGY arrives in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StrategyPolicy {
    /// Use the first (best) strategy offered.
    TakeBest,
    /// Fail the GRAB with `STRATEGY_TIMEOUT`.
    Fail,
}

/// What a failed motion does to the queue behind it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailurePolicy {
    /// Refuse every queued motion with `ABORTED`.
    #[default]
    Halt,
    /// Go on with the next queued motion.
    Continue,
}

/// What a silent ground does to the robot's motions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkLossPolicy {
    /// Go on: the queue runs, as with the link up.
    Continue,
    /// The running motion ends; the queued ones wait until the link is back.
    #[default]
    FinishCurrent,
    /// The running motions stop at once at a stable posture (`KO ... LINK_LOST`); the queued ones wait.
    Hold,
}

impl LinkLossPolicy {
    /// The name in the config file.
    pub fn name(self) -> &'static str {
        match self {
            LinkLossPolicy::Continue => "continue",
            LinkLossPolicy::FinishCurrent => "finish_current",
            LinkLossPolicy::Hold => "hold",
        }
    }
}

/// GRAB's strategy dialogue.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrategyConfig {
    /// How long to wait for USE STRATEGY after SELECT STRATEGY.
    pub timeout_s: f64,
    /// What to do then.
    pub on_timeout: StrategyPolicy,
}

impl Default for StrategyConfig {
    fn default() -> Self {
        StrategyConfig { timeout_s: 120.0, on_timeout: StrategyPolicy::TakeBest }
    }
}

/// A notification kind in the config file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SubscriptionKind {
    /// Objects detected or lost.
    Object,
    /// Control taken or released by another session.
    Control,
    /// Link state.
    Link,
    /// Progress of motions.
    Progress,
    /// Faults.
    Fault,
}

impl From<SubscriptionKind> for NotificationKind {
    fn from(kind: SubscriptionKind) -> Self {
        match kind {
            SubscriptionKind::Object => NotificationKind::Object,
            SubscriptionKind::Control => NotificationKind::Control,
            SubscriptionKind::Link => NotificationKind::Link,
            SubscriptionKind::Progress => NotificationKind::Progress,
            SubscriptionKind::Fault => NotificationKind::Fault,
        }
    }
}

/// One CONNECT profile.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileConfig {
    /// The secret CONNECT must give; `None` for a profile open to anyone.
    #[serde(default)]
    pub secret: Option<String>,
    /// A file whose first line is the secret (relative to the config file's folder), instead of `secret`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secret_file: Option<PathBuf>,
    /// Whether the profile may take control, move the robot, STOP, SET and POSITION.
    #[serde(default)]
    pub may_control: bool,
    /// Whether the profile may `CONTROL TAKE`: take the lock from whoever holds it, a dropped session waiting
    /// to resume included.
    #[serde(default)]
    pub may_take_control: bool,
}

/// One entry of the name map: which node and ROS parameter an RCP name stands for, and what values it takes.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// Fully qualified node name.
    pub node: String,
    /// ROS parameter name on that node.
    pub parameter: String,
    /// Value type.
    #[serde(rename = "type")]
    pub kind: ParamKind,
    /// Lowest value accepted by SET (numbers only).
    #[serde(default)]
    pub min: Option<f64>,
    /// Highest value accepted by SET (numbers only).
    #[serde(default)]
    pub max: Option<f64>,
    /// What it does, with its unit.
    #[serde(default)]
    pub description: String,
}

impl ParamSpec {
    /// Where it lives.
    pub fn target(&self) -> ParamTarget {
        ParamTarget { node: self.node.clone(), parameter: self.parameter.clone() }
    }
}

/// The config does not hold together.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// YAML that does not match the struct.
    #[error("config does not parse")]
    Parse {
        /// Why.
        #[from]
        source: serde_yaml::Error,
    },
    /// The file could not be read.
    #[error("cannot read config {path}")]
    Read {
        /// Which file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A profile's secret file could not be read or holds no secret.
    #[error("profiles.{profile}.secret_file {path}: {reason}")]
    SecretFile {
        /// Which profile.
        profile: String,
        /// Which file.
        path: String,
        /// Why.
        reason: String,
    },
    /// TLS beyond loopback without client certificates while a profile has the shipped secret.
    #[error(
        "tls.listen {listen} is not a loopback address, clients need no certificate and profile {profile} still has the \
         shipped secret {DEFAULT_SECRET:?}: set tls.client_ca, or profiles.{profile}.secret_file (or \
         {SECRET_ENV_PREFIX}{env_suffix}), or listen on 127.0.0.1"
    )]
    DefaultSecretOverTls {
        /// The TLS listen address.
        listen: SocketAddr,
        /// The profile.
        profile: String,
        /// The profile's name upper-cased, as its environment variable ends.
        env_suffix: String,
    },
    /// Plain TCP beyond loopback while a profile has the shipped secret.
    #[error(
        "listen {listen} is not a loopback address and profile {profile} still has the shipped secret {DEFAULT_SECRET:?}: \
         set profiles.{profile}.secret_file (or {SECRET_ENV_PREFIX}{env_suffix}), or listen on 127.0.0.1"
    )]
    DefaultSecretExposed {
        /// The listen address.
        listen: SocketAddr,
        /// The profile.
        profile: String,
        /// The profile's name upper-cased, as its environment variable ends.
        env_suffix: String,
    },
    /// A value outside what the gateway can work with.
    #[error("config field {field}: {reason}")]
    Invalid {
        /// Which field.
        field: String,
        /// Why.
        reason: String,
    },
}

fn spec(node: &str, parameter: &str, kind: ParamKind, range: Option<(f64, f64)>, description: &str) -> ParamSpec {
    ParamSpec {
        node: node.into(),
        parameter: parameter.into(),
        kind,
        min: range.map(|r| r.0),
        max: range.map(|r| r.1),
        description: description.into(),
    }
}

impl Default for GatewayConfig {
    fn default() -> Self {
        // The name map: RCP names (what operators type) to the nodes' real ROS 2 parameters. Ranges are at most
        // the nodes' own (a node still refuses a value its cross-field rules forbid, with its reason). Kept equal
        // to config/gateway.yaml and to the table in docs/rcp-protocol.md; a test checks each entry against the
        // node's parameter struct.
        let gait = "/gait_planner";
        let arm = "/arm_planner";
        let sim = "/joint_state_sim";
        let relay = "/delay_relay";
        let (f, i) = (ParamKind::Float, ParamKind::Integer);
        let params = [
            ("step_length", spec(gait, "step_length_m", f, Some((0.005, 0.08)), "forward length of one step, m (at most max_step_length_m)")),
            ("step_height", spec(gait, "step_height_m", f, Some((0.005, 0.08)), "swing foot lift, m")),
            ("step_period", spec(gait, "step_period_s", f, Some((0.2, 3.0)), "duration of one step, s")),
            ("double_support_ratio", spec(gait, "double_support_ratio", f, Some((0.05, 0.6)), "share of a step on both feet")),
            ("com_height", spec(gait, "com_height_m", f, Some((0.1, 0.4)), "centre-of-mass height of the walking model, m")),
            ("max_turn_per_step", spec(gait, "max_turn_per_step_rad", f, Some((0.01, 0.35)), "largest heading change in one step, rad")),
            ("max_steps", spec(gait, "max_steps", i, Some((1.0, 500.0)), "most steps one walk may ask for")),
            ("zmp_margin", spec(gait, "zmp_margin_m", f, Some((0.0, 0.03)), "ZMP distance kept from the support polygon's edge, m")),
            ("approach_range", spec(gait, "approach_range_m", f, Some((0.05, 2.0)), "GOTO OBJECT stops this far from the object's centre, m")),
            ("head_speed", spec(arm, "head.max_speed_rad_s", f, Some((0.05, 3.0)), "peak head pan/tilt speed, rad/s")),
            ("arm_speed", spec(arm, "grasp.linear_speed_m_s", f, Some((0.005, 0.2)), "speed of the hand's straight-line segments, m/s")),
            ("camera_range", spec(sim, "camera_range_m", f, Some((0.1, 100.0)), "farthest distance the head camera detects objects at, m")),
            ("camera_hfov", spec(sim, "camera_hfov_deg", f, Some((1.0, 170.0)), "head camera horizontal field of view, degrees")),
            ("odom_drift", spec(sim, "odom_sigma_per_m", f, Some((0.0, 10.0)), "growth of the position uncertainty per metre walked, m/m")),
            ("odom_scale_error", spec(sim, "odom_scale_error", f, Some((-0.5, 0.5)), "fraction by which odometry overshoots distances")),
            ("uplink_delay", spec(relay, "uplink_delay_s", f, Some((0.0, 3600.0)), "ground-to-robot delay, s")),
            ("downlink_delay", spec(relay, "downlink_delay_s", f, Some((0.0, 3600.0)), "robot-to-ground delay, s")),
            ("uplink_jitter", spec(relay, "uplink_jitter_s", f, Some((0.0, 600.0)), "ground-to-robot delay jitter, s")),
            ("downlink_jitter", spec(relay, "downlink_jitter_s", f, Some((0.0, 600.0)), "robot-to-ground delay jitter, s")),
            ("uplink_loss", spec(relay, "uplink_loss", f, Some((0.0, 1.0)), "ground-to-robot loss probability")),
            ("downlink_loss", spec(relay, "downlink_loss", f, Some((0.0, 1.0)), "robot-to-ground loss probability")),
            ("uplink_bandwidth", spec(relay, "uplink_bandwidth_bps", i, Some((0.0, 1e12)), "ground-to-robot bandwidth, bytes/s (0: unlimited)")),
            ("downlink_bandwidth", spec(relay, "downlink_bandwidth_bps", i, Some((0.0, 1e12)), "robot-to-ground bandwidth, bytes/s (0: unlimited)")),
        ]
        .into_iter()
        .map(|(name, spec)| (name.to_owned(), spec))
        .collect();
        let profiles = [
            // The shipped secret only guards against mistakes on loopback; deployments set their own.
            ("operator".to_owned(), ProfileConfig { secret: Some(DEFAULT_SECRET.into()), secret_file: None, may_control: true, may_take_control: true }),
            ("observer".to_owned(), ProfileConfig { secret: None, secret_file: None, may_control: false, may_take_control: false }),
        ]
        .into_iter()
        .collect();
        GatewayConfig {
            listen: SocketAddr::from(([127, 0, 0, 1], 4747)),
            max_sessions: 64,
            auth_timeout_s: 10.0,
            max_bad_secrets: 3,
            bad_secret_delay_s: 1.0,
            bad_secret_max_delay_s: 30.0,
            max_inflight: 16,
            line_rate_hz: 200.0,
            line_burst: 400,
            keepalive_s: 30.0,
            idle_timeout_s: 3600.0,
            resume_grace_s: 300.0,
            resume_buffer_lines: 10_000,
            max_line_bytes: MAX_LINE_BYTES,
            output_queue_lines: 1024,
            write_timeout_s: 30.0,
            queue_capacity: 32,
            robot_timeout_s: 15.0,
            cancel_timeout_s: 10.0,
            progress_interval_s: 1.0,
            position_query_below: 0.5,
            position_query_interval_s: 60.0,
            strategy: StrategyConfig::default(),
            on_failure: FailurePolicy::Halt,
            on_link_loss: LinkLossPolicy::FinishCurrent,
            default_subscriptions: vec![SubscriptionKind::Object, SubscriptionKind::Control, SubscriptionKind::Link, SubscriptionKind::Fault],
            profiles,
            params,
            tls: TlsConfig::default(),
        }
    }
}

fn duration(field: &str, seconds: f64) -> Result<Duration, ConfigError> {
    Duration::try_from_secs_f64(seconds).map_err(|e| ConfigError::Invalid { field: field.into(), reason: e.to_string() })
}

impl GatewayConfig {
    /// Parses and checks YAML text; secret files are taken from the working directory.
    pub fn from_yaml(text: &str) -> Result<Self, ConfigError> {
        Self::from_yaml_in(text, Path::new("."))
    }

    /// Parses and checks YAML text whose relative secret files are in `dir`.
    pub fn from_yaml_in(text: &str, dir: &Path) -> Result<Self, ConfigError> {
        let mut config: GatewayConfig = serde_yaml::from_str(text)?;
        config.read_secret_files(dir)?;
        config.tls.resolve_in(dir);
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and checks a YAML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.display().to_string(), source })?;
        Self::from_yaml_in(&text, path.parent().unwrap_or(Path::new(".")))
    }

    /// Sets each profile's secret from its `secret_file` (first line, blanks around it trimmed). A profile may
    /// name a file or a secret, not both.
    fn read_secret_files(&mut self, dir: &Path) -> Result<(), ConfigError> {
        for (name, profile) in &mut self.profiles {
            let Some(file) = &profile.secret_file else { continue };
            let path = dir.join(file);
            let fail = |reason: String| ConfigError::SecretFile { profile: name.clone(), path: path.display().to_string(), reason };
            if profile.secret.is_some() {
                return Err(fail("give secret or secret_file, not both".into()));
            }
            let text = std::fs::read_to_string(&path).map_err(|e| fail(e.to_string()))?;
            let secret = text.lines().next().unwrap_or("").trim();
            if secret.is_empty() {
                return Err(fail("no secret on its first line".into()));
            }
            profile.secret = Some(secret.to_owned());
        }
        Ok(())
    }

    /// Refuses plain TCP beyond loopback while a profile has the shipped secret: anyone on the network could
    /// drive the robot with it.
    pub fn check_exposure(&self) -> Result<(), ConfigError> {
        let Some((name, _)) = self.profiles.iter().find(|(_, p)| p.secret.as_deref() == Some(DEFAULT_SECRET)) else {
            return Ok(());
        };
        let (profile, env_suffix) = (name.clone(), name.to_ascii_uppercase());
        if !self.listen.ip().is_loopback() {
            return Err(ConfigError::DefaultSecretExposed { listen: self.listen, profile, env_suffix });
        }
        // TLS hides the secret on the wire, but a shipped secret is known to everyone: only client certificates
        // keep strangers out then.
        if self.tls.enabled() && !self.tls.listen.ip().is_loopback() && self.tls.client_ca.is_none() {
            return Err(ConfigError::DefaultSecretOverTls { listen: self.tls.listen, profile, env_suffix });
        }
        Ok(())
    }

    /// The config with every secret replaced by [`REDACTED_SECRET`], for printing.
    pub fn redacted(&self) -> GatewayConfig {
        let mut config = self.clone();
        for profile in config.profiles.values_mut() {
            if profile.secret.is_some() {
                profile.secret = Some(REDACTED_SECRET.into());
            }
        }
        config
    }

    /// Checks what serde cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |field: &str, reason: &str| Err(ConfigError::Invalid { field: field.into(), reason: reason.into() });
        for (field, value) in [
            ("auth_timeout_s", self.auth_timeout_s),
            ("bad_secret_delay_s", self.bad_secret_delay_s),
            ("bad_secret_max_delay_s", self.bad_secret_max_delay_s),
            ("keepalive_s", self.keepalive_s),
            ("idle_timeout_s", self.idle_timeout_s),
            ("resume_grace_s", self.resume_grace_s),
            ("robot_timeout_s", self.robot_timeout_s),
            ("write_timeout_s", self.write_timeout_s),
            ("cancel_timeout_s", self.cancel_timeout_s),
            ("progress_interval_s", self.progress_interval_s),
            ("position_query_interval_s", self.position_query_interval_s),
            ("strategy.timeout_s", self.strategy.timeout_s),
        ] {
            duration(field, value)?;
        }
        if !(0.0..=1.0).contains(&self.position_query_below) {
            return invalid("position_query_below", "must be a confidence in [0, 1]");
        }
        if self.max_sessions == 0 {
            return invalid("max_sessions", "must be at least 1");
        }
        if self.max_bad_secrets == 0 {
            return invalid("max_bad_secrets", "must be at least 1");
        }
        if self.max_inflight == 0 {
            return invalid("max_inflight", "must be at least 1");
        }
        if !(self.line_rate_hz.is_finite() && self.line_rate_hz > 0.0) {
            return invalid("line_rate_hz", "must be a positive number");
        }
        if self.line_burst == 0 {
            return invalid("line_burst", "must be at least 1");
        }
        if self.keepalive_s < 1.0 {
            return invalid("keepalive_s", "must be at least 1 s");
        }
        if self.max_line_bytes == 0 || self.max_line_bytes > MAX_LINE_BYTES {
            return invalid("max_line_bytes", "must be 1..=1024, the protocol's limit");
        }
        if self.resume_buffer_lines == 0 {
            return invalid("resume_buffer_lines", "must be at least 1");
        }
        if self.output_queue_lines == 0 {
            return invalid("output_queue_lines", "must be at least 1");
        }
        self.tls.validate(&self.profiles)?;
        for (name, profile) in &self.profiles {
            if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c.is_ascii_uppercase()) {
                return invalid("profiles", "names are lower case without spaces (CONNECT lower-cases them)");
            }
            if profile.may_take_control && !profile.may_control {
                return invalid("profiles", "may_take_control needs may_control");
            }
        }
        for (name, spec) in &self.params {
            let valid_name = !name.is_empty()
                && name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'.');
            if !valid_name {
                return invalid(&format!("params.{name}"), "names are lower-case letters, digits, '_' and '.'");
            }
            if let (Some(min), Some(max)) = (spec.min, spec.max) {
                // NaN bounds compare false both ways, so they are refused too.
                if min.partial_cmp(&max).is_none_or(|o| o == std::cmp::Ordering::Greater) {
                    return invalid(&format!("params.{name}"), "min must not exceed max");
                }
            }
        }
        Ok(())
    }

    /// Replaces profile secrets from the environment: `RCP_GATEWAY_SECRET_<PROFILE>` (profile name upper-cased,
    /// e.g. `RCP_GATEWAY_SECRET_OPERATOR`) sets that profile's secret, so a deployment need not keep it in a file.
    /// An empty variable is ignored (it would otherwise open the profile to anyone). Returns the profiles changed.
    pub fn apply_secret_overrides(&mut self, lookup: impl Fn(&str) -> Option<String>) -> Vec<String> {
        let mut changed = Vec::new();
        for (name, profile) in &mut self.profiles {
            let var = format!("{SECRET_ENV_PREFIX}{}", name.to_ascii_uppercase());
            if let Some(secret) = lookup(&var).filter(|s| !s.is_empty()) {
                profile.secret = Some(secret);
                changed.push(name.clone());
            }
        }
        changed
    }

    /// `auth_timeout_s` as a duration.
    pub fn auth_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.auth_timeout_s.max(0.0))
    }

    /// `resume_grace_s` as a duration (valid after [`validate`](Self::validate)).
    pub fn resume_grace(&self) -> Duration {
        Duration::from_secs_f64(self.resume_grace_s.max(0.0))
    }

    /// `keepalive_s` as a duration.
    pub fn keepalive(&self) -> Duration {
        Duration::from_secs_f64(self.keepalive_s.max(1.0))
    }

    /// The most unauthenticated sessions at once: half the slots.
    pub fn max_unauthenticated(&self) -> usize {
        (self.max_sessions / 2).max(1)
    }

    /// The most sessions of profiles without a secret at once: a quarter of the slots. With the unauthenticated
    /// half, anybody who can reach the port holds at most three quarters of them, so an operator with the secret
    /// always finds one.
    pub fn max_open_profile_sessions(&self) -> usize {
        (self.max_sessions / 4).max(1)
    }

    /// `idle_timeout_s` as a duration (valid after [`validate`](Self::validate)).
    pub fn idle_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.idle_timeout_s.max(0.0))
    }

    /// `robot_timeout_s` as a duration.
    pub fn robot_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.robot_timeout_s.max(0.0))
    }

    /// `write_timeout_s` as a duration.
    pub fn write_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.write_timeout_s.max(0.0))
    }

    /// `cancel_timeout_s` as a duration.
    pub fn cancel_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.cancel_timeout_s.max(0.0))
    }

    /// The default subscriptions as a set.
    pub fn default_subscription_set(&self) -> NotificationSet {
        self.default_subscriptions.iter().map(|k| NotificationKind::from(*k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_yaml() {
        let config = GatewayConfig::default();
        config.validate().expect("default config is valid");
        let text = serde_yaml::to_string(&config).expect("serialises");
        assert_eq!(GatewayConfig::from_yaml(&text).expect("parses back"), config);
        assert_eq!(config.listen.to_string(), "127.0.0.1:4747");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        assert!(matches!(GatewayConfig::from_yaml("listen_port: 1\n"), Err(ConfigError::Parse { .. })));
        assert!(matches!(GatewayConfig::from_yaml("max_line_bytes: 4096\n"), Err(ConfigError::Invalid { .. })));
        assert!(matches!(GatewayConfig::from_yaml("idle_timeout_s: -1\n"), Err(ConfigError::Invalid { .. })));
        assert!(matches!(GatewayConfig::from_yaml("max_sessions: 0\n"), Err(ConfigError::Invalid { .. })));
        assert!(matches!(GatewayConfig::from_yaml("resume_buffer_lines: 0\n"), Err(ConfigError::Invalid { .. })));
        let yaml = "profiles:\n  watcher: { secret: null, may_take_control: true }\n";
        assert!(matches!(GatewayConfig::from_yaml(yaml), Err(ConfigError::Invalid { .. })));
        let bad_range = "params:\n  x:\n    node: /n\n    parameter: p\n    type: float\n    min: 2\n    max: 1\n";
        assert!(matches!(GatewayConfig::from_yaml(bad_range), Err(ConfigError::Invalid { .. })));
        let partial = GatewayConfig::from_yaml("strategy:\n  on_timeout: fail\n").expect("partial config parses");
        assert_eq!(partial.strategy.on_timeout, StrategyPolicy::Fail);
        assert_eq!(partial.strategy.timeout_s, StrategyConfig::default().timeout_s);
    }

    #[test]
    fn secrets_are_overridden_from_the_environment_but_never_emptied() {
        let mut config = GatewayConfig::default();
        let env = |var: &str| match var {
            "RCP_GATEWAY_SECRET_OPERATOR" => Some("s3cret".to_owned()),
            "RCP_GATEWAY_SECRET_OBSERVER" => Some(String::new()),
            _ => None,
        };
        assert_eq!(config.apply_secret_overrides(env), ["operator"]);
        assert_eq!(config.profiles["operator"].secret.as_deref(), Some("s3cret"));
        assert_eq!(config.profiles["observer"].secret, None, "an empty variable does not change a profile");
    }

    #[test]
    fn a_secret_file_gives_the_profile_its_secret() {
        let dir = std::env::temp_dir().join(format!("rcp_gateway_secret_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::fs::write(dir.join("operator.secret"), "  moon-base \nignored\n").expect("write");
        let yaml = "profiles:\n  operator: { secret_file: operator.secret, may_control: true }\n";
        let config = GatewayConfig::from_yaml_in(yaml, &dir).expect("parses");
        assert_eq!(config.profiles["operator"].secret.as_deref(), Some("moon-base"));
        let printed = serde_yaml::to_string(&config.redacted()).expect("serialises");
        assert!(!printed.contains("moon-base") && printed.contains("'***'"), "{printed}");
        let both = "profiles:\n  operator: { secret: x, secret_file: operator.secret }\n";
        assert!(matches!(GatewayConfig::from_yaml_in(both, &dir), Err(ConfigError::SecretFile { .. })));
        std::fs::write(dir.join("empty.secret"), "\n").expect("write");
        let empty = "profiles:\n  operator: { secret_file: empty.secret }\n";
        assert!(matches!(GatewayConfig::from_yaml_in(empty, &dir), Err(ConfigError::SecretFile { .. })));
        let missing = "profiles:\n  operator: { secret_file: missing.secret }\n";
        let e = GatewayConfig::from_yaml_in(missing, &dir).expect_err("missing file");
        assert!(e.to_string().starts_with("profiles.operator.secret_file "), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_shipped_secret_is_refused_beyond_loopback_and_the_error_names_the_setting() {
        let mut config = GatewayConfig::default();
        config.check_exposure().expect("loopback is fine");
        config.listen = "0.0.0.0:4747".parse().expect("address");
        let e = config.check_exposure().expect_err("refused");
        let text = e.to_string();
        assert!(text.contains("profiles.operator.secret_file") && text.contains("RCP_GATEWAY_SECRET_OPERATOR"), "{text}");
        assert!(!text.contains('\n'));
        config.apply_secret_overrides(|v| (v == "RCP_GATEWAY_SECRET_OPERATOR").then(|| "own".to_owned()));
        config.check_exposure().expect("an own secret may be served anywhere");
        assert_eq!(GatewayConfig::default().redacted().profiles["operator"].secret.as_deref(), Some("***"));
    }

    fn shipped() -> GatewayConfig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/gateway.yaml");
        GatewayConfig::from_file(&path).expect("config/gateway.yaml parses")
    }

    #[test]
    fn the_shipped_config_file_is_the_default() {
        assert_eq!(shipped(), GatewayConfig::default());
    }

    /// Every ROS parameter the flattened parameter struct of a node declares, with its type.
    fn declared<P: serde::Serialize>(params: &P) -> BTreeMap<String, ParamKind> {
        use ros2_client::ParameterValue as V;
        rcp_common::params::flatten(params)
            .expect("parameter struct flattens")
            .into_iter()
            .filter_map(|(name, value)| {
                let kind = match value {
                    V::Double(_) => ParamKind::Float,
                    V::Integer(_) => ParamKind::Integer,
                    V::Boolean(_) => ParamKind::Bool,
                    V::String(_) => ParamKind::String,
                    _ => return None,
                };
                Some((name, kind))
            })
            .collect()
    }

    #[test]
    fn every_mapped_parameter_exists_on_its_node_with_the_mapped_type() {
        let relay: BTreeMap<String, ParamKind> = delay_relay::params::declarations(&Default::default(), &Default::default())
            .into_iter()
            .filter_map(|(name, value)| match value {
                ros2_client::ParameterValue::Double(_) => Some((name, ParamKind::Float)),
                ros2_client::ParameterValue::Integer(_) => Some((name, ParamKind::Integer)),
                _ => None,
            })
            .collect();
        let nodes: BTreeMap<&str, BTreeMap<String, ParamKind>> = [
            ("/gait_planner", declared(&gait_planner::GaitNodeParams::default())),
            ("/arm_planner", declared(&arm_planner::node::ArmPlannerParams::default())),
            ("/joint_state_sim", declared(&joint_state_sim::SimParams::default())),
            ("/delay_relay", relay),
        ]
        .into_iter()
        .collect();
        let mut checked = 0;
        for (name, spec) in &GatewayConfig::default().params {
            let Some(declared) = nodes.get(spec.node.as_str()) else { continue };
            assert_eq!(
                declared.get(&spec.parameter),
                Some(&spec.kind),
                "RCP {name} -> {} {}: not declared with that type; the node has {:?}",
                spec.node,
                spec.parameter,
                declared.keys().collect::<Vec<_>>()
            );
            checked += 1;
        }
        assert_eq!(checked, GatewayConfig::default().params.len(), "an entry for a node the test does not know");
    }

    #[test]
    fn mapped_ranges_stay_inside_the_nodes_own_ranges() {
        let config = GatewayConfig::default();
        for (name, spec) in config.params.iter().filter(|(_, s)| s.node == "/gait_planner" && s.parameter != "approach_range_m") {
            let Some(&(_, min, max)) = gait_planner::params::RANGES.iter().find(|(p, _, _)| *p == spec.parameter) else {
                panic!("{name}: {} has no range in the gait planner", spec.parameter)
            };
            let (lo, hi) = (spec.min.expect("ranged"), spec.max.expect("ranged"));
            assert!(lo >= min && hi <= max, "{name}: [{lo}, {hi}] outside the node's [{min}, {max}]");
        }
    }
}
