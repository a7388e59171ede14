//! Binary entry point of `recorder`: parses arguments and calls [`recorder::run`].

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Parser;
use rcp_common::NodeArgs;
use recorder::{params::base_dir, run, RecorderConfig, RecorderParams, NODE_NAME};

/// Records every topic of the robot domain to a rosbag2-compatible MCAP bag, `bags/<UTC start>/` by default.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    common: NodeArgs,
    /// Folder the bag directory is created in (overrides the `output_dir` parameter).
    #[arg(long, value_name = "DIR")]
    output: Option<PathBuf>,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let Some((_, node)) = args.common.prepare::<RecorderParams>(NODE_NAME)? else {
        return Ok(());
    };
    let cwd = std::env::current_dir().context("reading the working directory")?;
    let base = base_dir(args.common.scenario_path().as_deref(), &cwd);
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals()?;
    let report = run(RecorderConfig { node, base_dir: base, output_dir: args.output }, shutdown).await?;
    println!("{}", report.dir.display());
    Ok(())
}
