//! `rcp_launch`: brings up the whole system on a scenario (default: the lunar one) and supervises it.

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Parser;
use rcp_common::Scenario;
use rcp_launch::{run, LaunchConfig};

/// Starts every node of the scenario, restarts a node that ends or stops beating (with backoff, giving it up after
/// the scenario's `max_restarts` within `restart_window_s`), and stops all cleanly on Ctrl-C.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Scenario file. Default: config/lunar.yaml of this checkout.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Run only these nodes (comma-separated binary names).
    #[arg(long, value_delimiter = ',')]
    only: Option<Vec<String>>,
    /// Do not record the session (overrides the scenario's `record`).
    #[arg(long)]
    no_record: bool,
    /// Simulated seconds per real second (overrides the scenario's `time_scale`).
    #[arg(long, value_name = "X")]
    time_scale: Option<f64>,
    /// Folder of the node binaries. Default: the launcher's own folder.
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// Fail instead of building missing node binaries.
    #[arg(long)]
    no_build: bool,
    /// DDS domain of the robot side, for the launcher and every node. Default: ROS_DOMAIN_ID, else 0.
    #[arg(long, value_name = "ID")]
    domain: Option<u16>,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario_path = match args.config {
        Some(p) => p,
        None => rcp_common::cli::default_config_path().context("config/lunar.yaml not found: pass --config")?,
    };
    let scenario_path = scenario_path.canonicalize().with_context(|| format!("cannot open the scenario {}", scenario_path.display()))?;
    let scenario = Scenario::load(&scenario_path)?;
    if let Some(s) = args.time_scale {
        anyhow::ensure!(s.is_finite() && s > 0.0, "--time-scale must be positive");
    }
    if let Some(d) = args.domain {
        let max = rcp_common::context::MAX_DOMAIN_ID;
        anyhow::ensure!(d <= max, "--domain {d} is not a DDS domain id (0..={max})");
    }
    let bin_dir = match args.bin_dir {
        Some(d) => d,
        None => std::env::current_exe()?.parent().context("launcher has no folder")?.to_owned(),
    };
    let config = LaunchConfig {
        scenario_path,
        scenario,
        bin_dir,
        only: args.only,
        record: args.no_record.then_some(false),
        time_scale: args.time_scale,
        build_missing: !args.no_build,
        domain: args.domain,
    };
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals().context("installing the signal handlers")?;
    Ok(run(config, shutdown).await?)
}
