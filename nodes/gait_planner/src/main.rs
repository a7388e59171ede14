//! `gait_planner`: walking, turning and GOTO navigation for HOAP-3, as the ROS node `/gait_planner`.

use clap::Parser;
use gait_planner::{run, GaitNodeParams, NodeConfig, NODE_NAME};
use rcp_common::NodeArgs;

/// Gait planner: serves /gait_planner/walk, /gait_planner/turn and /gait_planner/goto, streams
/// whole-body trajectories on /joint_trajectory.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    common: NodeArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let Some((scenario, node)) = args.common.prepare::<GaitNodeParams>(NODE_NAME)? else {
        return Ok(());
    };
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals()?;
    run(NodeConfig { scenario, node }, shutdown).await?;
    Ok(())
}
