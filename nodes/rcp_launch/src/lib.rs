//! Supervisor: starts the node set of a scenario config, prefixes logs, restarts ended nodes, gives up on a node
//! that keeps ending, kills a hung one, stops all on Ctrl-C.
//!
//! The policy (what to start when, what to give up) is the sans-IO [`supervisor::Supervisor`]; this module is the
//! process and DDS side. The launcher is a ROS node itself, `/rcp_launch` on the robot domain: it beats like
//! every node, reads the nodes' beats on [`heartbeat::TOPIC`] to find a hung one, and reports what the beats
//! cannot (a node given up, one killed for silence) on [`heartbeat::FAULTS_TOPIC`], which the gateway turns into
//! `NOTIFY FAULT` for the operators.
//!
//! A beat belongs to the child whose pid it carries, so only the nodes that beat on the robot domain are
//! watched (the simulator, the planners, the gateway, the recorder); the HMI beats on the ground domain only,
//! which the launcher does not join, and is never killed for silence. A node is watched from its first beat on:
//! a node still starting has not beaten yet, and a node that never beats is never killed. A silent node is
//! killed only if it is not working either ([`liveness`]: stopped, or next to no CPU used while silent).
//!
//! The nodes never outlive the launcher: each child gets the launcher's pid in
//! [`rcp_common::process::SUPERVISOR_PID_VAR`] and ends itself when the launcher is gone (even after a
//! `kill -9`, see [`rcp_common::process::end_with_supervisor`]). Each child runs in its own process group, so a
//! Ctrl-C on the terminal reaches the launcher only, which then stops the nodes itself: no node ends before the
//! launcher knows it is shutting down, which it would otherwise take for an unasked exit to restart.

pub mod banner;
pub mod liveness;
pub mod supervisor;

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};

use futures::StreamExt as _;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use rcp_common::heartbeat::{self, Liveness, LivenessTracker};
use rcp_common::ros2_client::{Publisher, Subscription};
use rcp_common::{CommonError, NodeParams, RosNodeBuilder, Scenario, Shutdown};
use rcp_msgs::rcp::{Heartbeat, Notification};
use serde::{Deserialize, Serialize};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tokio::sync::mpsc;

use liveness::{HangJudge, Probe, Verdict};
use banner::Banner;
use supervisor::{Action, Exit, Policy, PolicyError, Supervisor};

/// How long children get to finish (close bags, leave the DDS graph) after SIGINT before SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(10);
/// The launcher's own ROS node.
pub const NODE_NAME: &str = "rcp_launch";
/// The `kind` of the notifications on [`heartbeat::FAULTS_TOPIC`].
pub const FAULT_KIND: &str = "fault";
/// Exits, "node up" lines and beats waiting for the loop. Beats beyond it are dropped: the next one comes 100 ms
/// later.
const EVENT_QUEUE: usize = 256;
/// History of the launcher's heartbeat reader. The topic has no key, so every node's beats share one instance:
/// with the beats' own depth of 1, one node's beat would replace another's whenever two arrive before the reader
/// takes them.
const BEAT_READER_DEPTH: usize = 64;

/// Why the launcher cannot run.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("no node to launch: every node of the scenario is disabled or filtered out")]
    NoNodes,
    #[error("--only names {unknown:?}, which the scenario does not list (it has {known:?})")]
    UnknownNodes { unknown: Vec<String>, known: Vec<String> },
    #[error("missing node binaries in {dir}: {names:?} (build them with `cargo build --release`, or drop --no-build)")]
    MissingBinaries { dir: PathBuf, names: Vec<String> },
    #[error("cannot run cargo to build {names:?}: {source}")]
    CargoNotRun {
        names: Vec<String>,
        #[source]
        source: std::io::Error,
    },
    #[error("cargo build of {names:?} failed ({status})")]
    BuildFailed { names: Vec<String>, status: ExitStatus },
    #[error("{path}: {source}")]
    Policy {
        path: PathBuf,
        #[source]
        source: PolicyError,
    },
    #[error("cannot bring up the launcher's ROS node /{NODE_NAME}: {0}")]
    Node(#[from] CommonError),
}

/// The launcher's ROS parameters: none of its own (its settings are the scenario's `launch:` section).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchParams {}

impl NodeParams for LaunchParams {}

/// What to launch.
#[derive(Debug, Clone)]
pub struct LaunchConfig {
    /// The scenario file every node is given.
    pub scenario_path: PathBuf,
    pub scenario: Scenario,
    /// Where the node binaries are (normally the launcher's own folder).
    pub bin_dir: PathBuf,
    /// Only these nodes (default: every enabled node of the scenario).
    pub only: Option<Vec<String>>,
    /// Override of the scenario's `record`.
    pub record: Option<bool>,
    /// Override of the scenario's `time_scale`.
    pub time_scale: Option<f64>,
    /// Build missing node binaries with cargo before starting.
    pub build_missing: bool,
    /// The robot's DDS domain, for the launcher and every node (default: `ROS_DOMAIN_ID`).
    pub domain: Option<u16>,
}

impl LaunchConfig {
    pub fn time_scale(&self) -> f64 {
        self.time_scale.unwrap_or(self.scenario.launch.time_scale)
    }

    /// The nodes to run, in the scenario's order.
    pub fn node_names(&self) -> Vec<String> {
        let record = self.record.unwrap_or(self.scenario.launch.record);
        self.scenario
            .launch
            .nodes
            .iter()
            .filter(|n| n.enabled)
            .filter(|n| record || n.name != "recorder")
            .filter(|n| self.only.as_ref().is_none_or(|only| only.contains(&n.name)))
            .map(|n| n.name.clone())
            .collect()
    }

    /// The names of `--only` the scenario does not list.
    fn check_only(&self) -> Result<(), LaunchError> {
        let Some(only) = &self.only else { return Ok(()) };
        let known: Vec<String> = self.scenario.launch.nodes.iter().map(|n| n.name.clone()).collect();
        let unknown: Vec<String> = only.iter().filter(|n| !known.contains(n)).cloned().collect();
        if unknown.is_empty() {
            Ok(())
        } else {
            Err(LaunchError::UnknownNodes { unknown, known })
        }
    }

    /// The command line of one node.
    pub fn args_for(&self, name: &str) -> Vec<String> {
        let mut args = vec!["--config".to_string(), self.scenario_path.display().to_string()];
        let params = self.scenario.params_path(&self.scenario_path);
        if params.exists() {
            args.extend(["--params".to_string(), params.display().to_string()]);
        }
        let scale = self.time_scale();
        if (scale - 1.0).abs() > 1e-9 {
            args.push("--use-sim-time".into());
            if name == "joint_state_sim" {
                args.extend(["--time-scale".to_string(), scale.to_string()]);
            }
        }
        if let Some(n) = self.scenario.launch.nodes.iter().find(|n| n.name == name) {
            args.extend(n.args.iter().cloned());
        }
        args
    }
}

/// The workspace this launcher was built from (to build missing nodes).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Builds the named binaries with the launcher's own profile.
pub async fn build_binaries(names: &[String], bin_dir: &Path) -> Result<(), LaunchError> {
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cmd.arg("build").current_dir(workspace_root());
    if bin_dir.ends_with("release") {
        cmd.arg("--release");
    }
    for n in names {
        cmd.args(["--bin", n]);
    }
    tracing::info!(nodes = ?names, "building node binaries");
    let status = cmd.status().await.map_err(|source| LaunchError::CargoNotRun { names: names.to_vec(), source })?;
    if !status.success() {
        return Err(LaunchError::BuildFailed { names: names.to_vec(), status });
    }
    Ok(())
}

#[derive(Debug)]
enum Event {
    Exited { name: String, pid: u32, status: std::io::Result<ExitStatus> },
    /// The node logged [`rcp_common::node::UP_MESSAGE`].
    Up { name: String },
    /// A beat on the robot domain, and when it arrived.
    Beat { beat: Heartbeat, at: Instant },
    /// A line of the node that announces where it can be reached ([`banner::parse`]).
    Announced { name: String, line: String },
}

/// Runs the node set until `shutdown`, then stops every node (SIGINT, then SIGKILL after [`STOP_GRACE`]).
pub async fn run(config: LaunchConfig, shutdown: Shutdown) -> Result<(), LaunchError> {
    let policy = Policy::from_launch(&config.scenario.launch)
        .map_err(|source| LaunchError::Policy { path: config.scenario_path.clone(), source })?;
    config.check_only()?;
    let names = config.node_names();
    if names.is_empty() {
        return Err(LaunchError::NoNodes);
    }
    let missing: Vec<String> = names.iter().filter(|n| !config.bin_dir.join(n).exists()).cloned().collect();
    if !missing.is_empty() {
        if config.build_missing {
            build_binaries(&missing, &config.bin_dir).await?;
        } else {
            return Err(LaunchError::MissingBinaries { dir: config.bin_dir.clone(), names: missing });
        }
    }

    let mut builder = RosNodeBuilder::new(NODE_NAME);
    if let Some(d) = config.domain {
        builder = builder.domain(d);
    }
    let (mut node, _params) = builder.build::<LaunchParams>()?;
    let endpoints = node
        .publisher::<Notification>(heartbeat::FAULTS_TOPIC, &rcp_common::qos::reliable(10))
        .and_then(|faults| {
            let beats = node.subscription::<Heartbeat>(heartbeat::TOPIC, &rcp_common::qos::sensor(BEAT_READER_DEPTH))?;
            Ok((faults, beats))
        });
    let (faults, beats) = match endpoints {
        Ok(e) => e,
        Err(e) => {
            node.shutdown().await;
            return Err(e.into());
        }
    };
    let (tx, rx) = mpsc::channel::<Event>(EVENT_QUEUE);
    let beat_reader = tokio::spawn(forward_beats(beats, tx.clone()));

    let mut launcher = Launcher::new(&config, &policy, names, faults, tx);
    launcher.supervise(rx, &shutdown).await;

    // Every DDS endpoint goes before the participant (rcp_common::RosNode::shutdown).
    beat_reader.abort();
    let _ = beat_reader.await;
    drop(launcher);
    node.shutdown().await;
    Ok(())
}

/// Passes the beats on the robot domain to the loop, with their arrival time.
async fn forward_beats(beats: Subscription<Heartbeat>, events: mpsc::Sender<Event>) {
    let stream = beats.async_stream();
    futures::pin_mut!(stream);
    while let Some(sample) = stream.next().await {
        match sample {
            // A full queue drops the beat: the next comes one period later, well within any liveness timeout.
            Ok((beat, _)) => {
                let _ = events.try_send(Event::Beat { beat, at: Instant::now() });
            }
            Err(e) => tracing::debug!(error = ?e, "undecodable heartbeat"),
        }
    }
}

/// The running launcher: the policy, the children and the liveness of those that beat.
struct Launcher<'a> {
    config: &'a LaunchConfig,
    sup: Supervisor,
    liveness: LivenessTracker,
    judge: HangJudge,
    /// `/proc`'s unit of CPU time, per second.
    clock_ticks: Option<u64>,
    /// The pid of each node's current process.
    pids: BTreeMap<String, u32>,
    faults: Publisher<Notification>,
    events: mpsc::Sender<Event>,
    t0: Instant,
    /// Width of the `[name]` prefix of the nodes' lines.
    width: usize,
    banner: Banner,
}

impl<'a> Launcher<'a> {
    fn new(config: &'a LaunchConfig, policy: &Policy, names: Vec<String>, faults: Publisher<Notification>, events: mpsc::Sender<Event>) -> Self {
        let t0 = Instant::now();
        let width = names.iter().map(String::len).max().unwrap_or(8);
        let gateway_config = config.scenario_path.parent().unwrap_or(Path::new(".")).join("gateway.yaml");
        let rcp = config.bin_dir.join("rcp");
        let here = |p: &Path| std::env::current_dir().ok().and_then(|d| p.strip_prefix(d).ok().map(Path::to_path_buf)).unwrap_or(p.to_path_buf());
        let banner = Banner::new(&names, here(&rcp).display().to_string(), here(&gateway_config).display().to_string());
        Self {
            config,
            banner,
            sup: Supervisor::new(names, policy, 0.0),
            liveness: LivenessTracker::new(policy.liveness_timeout),
            judge: HangJudge::new(policy.liveness_timeout),
            clock_ticks: nix::unistd::sysconf(nix::unistd::SysconfVar::CLK_TCK).ok().flatten().and_then(|t| u64::try_from(t).ok()),
            pids: BTreeMap::new(),
            faults,
            events,
            t0,
            width,
        }
    }

    fn now(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// Until `shutdown`: starts what is due, handles exits and beats, kills hung nodes; then stops them all.
    async fn supervise(&mut self, mut events: mpsc::Receiver<Event>, shutdown: &Shutdown) {
        loop {
            for Action::Start(name) in self.sup.poll(self.now()) {
                self.start(&name);
            }
            if self.sup.launch_can_proceed() {
                continue;
            }
            let wake = self.next_wake();
            tokio::select! {
                _ = shutdown.wait() => break,
                _ = tokio::time::sleep_until(wake.into()) => {}
                Some(event) = events.recv() => self.handle(event),
            }
            // Every beat already here first: a launcher that was itself held up must not judge on stale news.
            while let Ok(event) = events.try_recv() {
                self.handle(event);
            }
            self.kill_the_silent(Instant::now());
        }
        self.stop_all(&mut events).await;
    }

    /// The next start that is due, the next node that would go silent or the next silent one to judge again,
    /// whichever is first.
    fn next_wake(&self) -> Instant {
        let start = self.sup.next_deadline().map(|s| self.t0 + Duration::from_secs_f64(s.max(0.0)));
        [start, self.liveness.next_deadline(), self.judge.next_deadline()]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or_else(|| Instant::now() + Duration::from_secs(3600))
    }

    fn start(&mut self, name: &str) {
        match spawn_node(self.config, name, self.width, self.events.clone()) {
            Ok(pid) => {
                self.pids.insert(name.to_owned(), pid);
                tracing::info!(node = %name, pid, "started");
            }
            Err(e) => {
                tracing::error!(node = %name, error = %e, "cannot start");
                self.ended(name, &format!("not started: {e}"), false);
            }
        }
    }

    fn handle(&mut self, event: Event) {
        match event {
            Event::Up { name } => {
                tracing::debug!(node = %name, "up");
                self.sup.ready(&name);
                if let Some(text) = self.banner.up(&name) {
                    println!("{text}");
                }
            }
            Event::Announced { name, line } => {
                if let Some(text) = self.banner.line(&name, &line) {
                    println!("{text}");
                }
            }
            Event::Exited { name, pid, status } => {
                if self.pids.get(&name) == Some(&pid) {
                    self.pids.remove(&name);
                }
                self.judge.forget(pid);
                let clean = status.as_ref().is_ok_and(ExitStatus::success);
                self.ended(&name, &describe(&status), clean);
            }
            Event::Beat { beat, at } => {
                // Only our children's beats: the launcher's own, and those of nodes some other launcher or a
                // person started on this domain, are none of its business.
                let Some(name) = self.pids.iter().find(|(_, pid)| **pid == beat.pid).map(|(n, _)| n.clone()) else {
                    return;
                };
                let spared = self.judge.is_spared(beat.pid);
                self.judge.beat(beat.pid, at, self.probe(beat.pid));
                // Known incarnation: the same process, silent for a while and beating again.
                let back = self.liveness.incarnation(&beat.node) == Some(beat.incarnation.as_str());
                if let Some(Liveness::Up { node, pid, .. }) = self.liveness.on_beat(&beat, at) {
                    if back {
                        tracing::info!(node = %name, pid, ros_node = %node, spared, "beating again");
                    } else {
                        tracing::info!(node = %name, pid, ros_node = %node, "heartbeat seen; liveness watched");
                        self.sup.ready(&name);
                    }
                }
            }
        }
    }

    /// A node's process ended (or could not start): restart it later, or give it up.
    fn ended(&mut self, name: &str, how: &str, clean: bool) {
        match self.sup.exited(name, self.now()) {
            Exit::Restart { delay_s, in_window } => {
                let what = if clean { "node exited unasked; restarting" } else { "node died; restarting" };
                tracing::warn!(node = %name, exit = %how, restart_in_s = delay_s, restarts_in_window = in_window, "{what}");
            }
            Exit::GiveUp { restarts, window_s } => {
                tracing::error!(node = %name, exit = %how, restarts, window_s, "node keeps ending; given up, not restarted again");
                self.fault(name, format!("ended ({how}) after {restarts} restarts within {window_s} s; not restarted again"));
            }
            Exit::Stopped => tracing::info!(node = %name, exit = %how, "stopped"),
        }
    }

    /// Judges every child that stopped beating, and those spared before that stay silent; SIGKILLs the hung
    /// ones, whose exits then restart them like crashes.
    fn kill_the_silent(&mut self, now: Instant) {
        let mut silent: Vec<(u32, String, bool)> = vec![];
        for lost in self.liveness.expire(now) {
            if let Liveness::Lost { node, pid, .. } = lost {
                silent.push((pid, node, true));
            }
        }
        for pid in self.judge.due(now) {
            silent.push((pid, String::new(), false));
        }
        for (pid, ros_node, first) in silent {
            let Some(name) = self.pids.iter().find(|(_, p)| **p == pid).map(|(n, _)| n.clone()) else {
                // An earlier process of a node, already gone: its silence is its exit's.
                self.judge.forget(pid);
                continue;
            };
            if !self.sup.hung(&name) {
                continue;
            }
            let timeout_s = self.liveness.lost_after().as_secs_f64();
            match self.judge.silent(pid, now, self.probe(pid)) {
                Verdict::Working { cpu_share } if first => tracing::warn!(
                    node = %name, pid, ros_node = %ros_node, timeout_s, cpu_share,
                    "no heartbeat, but the node is working; not killed"
                ),
                Verdict::Working { cpu_share } => tracing::debug!(node = %name, pid, cpu_share, "still silent and working"),
                Verdict::Hung { cpu_share } => {
                    tracing::warn!(node = %name, pid, ros_node = %ros_node, cpu_share = ?cpu_share, "no heartbeat; killing the hung node");
                    self.fault(&name, format!("no heartbeat for {timeout_s:.1} s or more and not working; killed (pid {pid}) to be restarted"));
                    if let Err(e) = kill(Pid::from_raw(pid as i32), Signal::SIGKILL) {
                        tracing::warn!(node = %name, pid, error = %e, "SIGKILL failed (already gone?)");
                    }
                }
            }
        }
    }

    /// CPU time and state of process `pid`, from `/proc/<pid>/stat`.
    fn probe(&self, pid: u32) -> Option<Probe> {
        let ticks_per_s = self.clock_ticks.filter(|t| *t > 0)?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The command name, in parentheses, may hold spaces and parentheses itself: the fields follow the last ')'.
        let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
        let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<u64>().ok());
        let (user, system) = (ticks(11)?, ticks(12)?);
        Some(Probe {
            cpu: Duration::from_secs_f64((user + system) as f64 / ticks_per_s as f64),
            stopped: matches!(fields.first(), Some(&"T") | Some(&"t")),
        })
    }

    /// A `fault` notification about `name` on [`heartbeat::FAULTS_TOPIC`].
    fn fault(&self, name: &str, text: String) {
        let n = Notification {
            stamp: rcp_common::clock::time_from_ns(rcp_common::clock::system_now_ns()),
            kind: FAULT_KIND.into(),
            subject: format!("/{name}"),
            text,
        };
        if let Err(e) = self.faults.publish(n) {
            tracing::warn!(node = %name, error = ?e, "fault notification not sent");
        }
    }

    /// SIGINT to every node, SIGKILL to those still there after [`STOP_GRACE`]; returns once all are reaped.
    async fn stop_all(&mut self, events: &mut mpsc::Receiver<Event>) {
        self.sup.begin_shutdown();
        tracing::info!("stopping all nodes");
        for (name, pid) in &self.pids {
            if let Err(e) = kill(Pid::from_raw(*pid as i32), Signal::SIGINT) {
                tracing::debug!(node = %name, error = %e, "SIGINT failed (already gone?)");
            }
        }
        let deadline = tokio::time::Instant::now() + STOP_GRACE;
        while !self.pids.is_empty() {
            match tokio::time::timeout_at(deadline, events.recv()).await {
                Ok(Some(Event::Exited { name, pid, status })) => {
                    self.pids.remove(&name);
                    tracing::info!(node = %name, pid, exit = %describe(&status), "stopped");
                }
                Ok(Some(_)) => {}
                Ok(None) => break,
                Err(_) => {
                    for (name, pid) in &self.pids {
                        tracing::warn!(node = %name, "did not stop in time; killing");
                        let _ = kill(Pid::from_raw(*pid as i32), Signal::SIGKILL);
                    }
                    // Reap them so nothing is left behind.
                    let reap = tokio::time::Instant::now() + Duration::from_secs(5);
                    while !self.pids.is_empty() {
                        match tokio::time::timeout_at(reap, events.recv()).await {
                            Ok(Some(Event::Exited { name, .. })) => {
                                self.pids.remove(&name);
                            }
                            Ok(Some(_)) => {}
                            _ => break,
                        }
                    }
                    break;
                }
            }
        }
    }
}

fn describe(s: &std::io::Result<ExitStatus>) -> String {
    match s {
        Ok(s) => match (s.code(), s.signal()) {
            (Some(c), _) => format!("code {c}"),
            (None, Some(sig)) => Signal::try_from(sig).map(|s| s.as_str().to_owned()).unwrap_or_else(|_| format!("signal {sig}")),
            _ => "unknown".into(),
        },
        Err(e) => format!("wait failed: {e}"),
    }
}

/// Starts one node with its output prefixed by `[name]`; its exit is reported on `events`.
///
/// Called from the supervising loop, never from a blocking-pool thread: the kernel's parent-death signal the
/// child asks for fires when the *thread* that spawned it ends, and the loop's thread lives as long as the
/// launcher.
fn spawn_node(config: &LaunchConfig, name: &str, width: usize, events: mpsc::Sender<Event>) -> std::io::Result<u32> {
    let bin = config.bin_dir.join(name);
    let mut cmd = Command::new(&bin);
    cmd.args(config.args_for(name))
        .env("RCP_GROUND_DOMAIN_OFFSET", config.scenario.launch.ground_domain_offset.to_string())
        .env(rcp_common::process::SUPERVISOR_PID_VAR, std::process::id().to_string())
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true);
    if let Some(d) = config.domain {
        cmd.env("ROS_DOMAIN_ID", d.to_string());
    }
    let mut child: Child = cmd.spawn().map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", bin.display())))?;
    let pid = child.id().ok_or_else(|| std::io::Error::other("child has no pid"))?;
    let prefix = format!("[{name:<width$}]");
    if let Some(out) = child.stdout.take() {
        tokio::spawn(prefix_lines(BufReader::new(out), prefix.clone(), false, None));
    }
    if let Some(err) = child.stderr.take() {
        // Logs go to stderr: that is where the node says it is up.
        tokio::spawn(prefix_lines(BufReader::new(err), prefix, true, Some((name.to_owned(), events.clone()))));
    }
    let name = name.to_owned();
    tokio::spawn(async move {
        let status = child.wait().await;
        let _ = events.send(Event::Exited { name, pid, status }).await;
    });
    Ok(pid)
}

async fn prefix_lines<R: tokio::io::AsyncRead + Unpin>(
    reader: BufReader<R>,
    prefix: String,
    to_stderr: bool,
    up: Option<(String, mpsc::Sender<Event>)>,
) {
    let mut said_up = false;
    let mut lines = reader.lines();
    while let Ok(Some(line)) = lines.next_line().await {
        if to_stderr {
            eprintln!("{prefix} {line}");
        } else {
            println!("{prefix} {line}");
        }
        let Some((name, tx)) = &up else { continue };
        if !banner::parse(name, &line).is_empty() {
            let _ = tx.send(Event::Announced { name: name.clone(), line: line.clone() }).await;
        }
        if line.contains(rcp_common::node::UP_MESSAGE) && !said_up {
            said_up = true;
            let _ = tx.send(Event::Up { name: name.clone() }).await;
        }
    }
}
