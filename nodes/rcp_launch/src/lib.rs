//! Supervisor: starts the node set of a scenario config, prefixes logs, restarts crashed nodes, stops all on Ctrl-C.
//!
//! The policy (what to start when) is the sans-IO [`supervisor::Supervisor`]; this module is the process side.
//! Restarts follow systemd's `on-failure`: a node that exits with an error or is killed by a signal other than
//! SIGINT/SIGTERM is restarted with backoff; a clean exit (including one asked for by Ctrl-C) is not.

pub mod supervisor;

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use rcp_common::{Scenario, Shutdown};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::process::{Child, Command};
use tokio::sync::mpsc;

use supervisor::{Action, Supervisor};

/// How long children get to finish (close bags, leave the DDS graph) after SIGINT before SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(10);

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
pub async fn build_binaries(names: &[String], bin_dir: &Path) -> anyhow::Result<()> {
    let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cmd.arg("build").current_dir(workspace_root());
    if bin_dir.ends_with("release") {
        cmd.arg("--release");
    }
    for n in names {
        cmd.args(["--bin", n]);
    }
    tracing::info!(nodes = ?names, "building node binaries");
    let status = cmd.status().await.context("running cargo build")?;
    if !status.success() {
        bail!("cargo build of {names:?} failed ({status})");
    }
    Ok(())
}

enum Event {
    Exited { name: String, status: std::io::Result<ExitStatus> },
    /// The node logged [`rcp_common::node::UP_MESSAGE`].
    Up { name: String },
}

/// Runs the node set until `shutdown`, then stops every node (SIGINT, then SIGKILL after [`STOP_GRACE`]).
pub async fn run(config: LaunchConfig, shutdown: Shutdown) -> anyhow::Result<()> {
    let names = config.node_names();
    if names.is_empty() {
        bail!("no node to launch");
    }
    let missing: Vec<String> = names.iter().filter(|n| !config.bin_dir.join(n).exists()).cloned().collect();
    if !missing.is_empty() {
        if config.build_missing {
            build_binaries(&missing, &config.bin_dir).await?;
        } else {
            bail!("missing node binaries in {}: {missing:?}", config.bin_dir.display());
        }
    }

    let t0 = Instant::now();
    let now = || t0.elapsed().as_secs_f64();
    let sc = &config.scenario.launch;
    let mut sup = Supervisor::new(
        names.clone(),
        Duration::from_secs_f64(sc.restart_initial_backoff_s),
        Duration::from_secs_f64(sc.restart_max_backoff_s),
        Duration::from_secs_f64(sc.start_wait_s),
        now(),
    );
    let (tx, mut rx) = mpsc::channel::<Event>(64);
    let mut pids: BTreeMap<String, u32> = BTreeMap::new();

    loop {
        for Action::Start(name) in sup.poll(now()) {
            match spawn_node(&config, &name, tx.clone()) {
                Ok(pid) => {
                    pids.insert(name.clone(), pid);
                    tracing::info!(node = %name, pid, "started");
                }
                Err(e) => {
                    tracing::error!(node = %name, error = %e, "cannot start");
                    if let Some(d) = sup.exited(&name, now()) {
                        tracing::info!(node = %name, retry_in_s = d, "will retry");
                    }
                }
            }
        }
        if sup.launch_can_proceed() {
            continue;
        }
        let wait = sup.next_deadline().map(|d| Duration::from_secs_f64((d - now()).max(0.0))).unwrap_or(Duration::from_secs(3600));
        tokio::select! {
            _ = shutdown.wait() => break,
            _ = tokio::time::sleep(wait) => {}
            Some(event) = rx.recv() => match event {
                Event::Up { name } => {
                    tracing::debug!(node = %name, "up");
                    sup.ready(&name);
                }
                Event::Exited { name, status } => {
                    pids.remove(&name);
                    let crashed = match &status {
                        Ok(s) => is_failure(s),
                        Err(_) => true,
                    };
                    let how = describe(&status);
                    if crashed {
                        match sup.exited(&name, now()) {
                            Some(d) => tracing::warn!(node = %name, exit = %how, restart_in_s = d, "node died; restarting"),
                            None => tracing::warn!(node = %name, exit = %how, "node died"),
                        }
                    } else {
                        tracing::info!(node = %name, exit = %how, "node exited cleanly; not restarting");
                        sup.mark_stopped(&name);
                    }
                }
            },
        }
    }

    sup.begin_shutdown();
    tracing::info!("stopping all nodes");
    for (name, pid) in &pids {
        if let Err(e) = kill(Pid::from_raw(*pid as i32), Signal::SIGINT) {
            tracing::debug!(node = %name, error = %e, "SIGINT failed (already gone?)");
        }
    }
    let deadline = tokio::time::Instant::now() + STOP_GRACE;
    while !pids.is_empty() {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Ok(Some(Event::Exited { name, status })) => {
                tracing::info!(node = %name, exit = %describe(&status), "stopped");
                pids.remove(&name);
            }
            Ok(Some(Event::Up { .. })) => {}
            Ok(None) => break,
            Err(_) => {
                for (name, pid) in &pids {
                    tracing::warn!(node = %name, "did not stop in time; killing");
                    let _ = kill(Pid::from_raw(*pid as i32), Signal::SIGKILL);
                }
                // Reap them so nothing is left behind.
                let reap = tokio::time::Instant::now() + Duration::from_secs(5);
                while !pids.is_empty() {
                    match tokio::time::timeout_at(reap, rx.recv()).await {
                        Ok(Some(Event::Exited { name, .. })) => {
                            pids.remove(&name);
                        }
                        Ok(Some(Event::Up { .. })) => {}
                        _ => break,
                    }
                }
                break;
            }
        }
    }
    Ok(())
}

fn is_failure(s: &ExitStatus) -> bool {
    match s.signal() {
        Some(sig) => sig != Signal::SIGINT as i32 && sig != Signal::SIGTERM as i32,
        None => !s.success(),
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
fn spawn_node(config: &LaunchConfig, name: &str, events: mpsc::Sender<Event>) -> anyhow::Result<u32> {
    let bin = config.bin_dir.join(name);
    let mut child: Child = Command::new(&bin)
        .args(config.args_for(name))
        .env("RCP_GROUND_DOMAIN_OFFSET", config.scenario.launch.ground_domain_offset.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .with_context(|| format!("spawning {}", bin.display()))?;
    let pid = child.id().context("child has no pid")?;
    let width = config.node_names().iter().map(String::len).max().unwrap_or(8);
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
        let _ = events.send(Event::Exited { name, status }).await;
    });
    Ok(pid)
}

async fn prefix_lines<R: tokio::io::AsyncRead + Unpin>(
    reader: BufReader<R>,
    prefix: String,
    to_stderr: bool,
    mut up: Option<(String, mpsc::Sender<Event>)>,
) {
    let mut lines = reader.lines();
    while let Ok(Some(line)) = lines.next_line().await {
        if to_stderr {
            eprintln!("{prefix} {line}");
        } else {
            println!("{prefix} {line}");
        }
        if line.contains(rcp_common::node::UP_MESSAGE) {
            if let Some((name, tx)) = up.take() {
                let _ = tx.send(Event::Up { name }).await;
            }
        }
    }
}
