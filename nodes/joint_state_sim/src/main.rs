//! `joint_state_sim`: the simulated HOAP-3 in the lunar scenario, as the ROS node `/joint_state_sim`.

use clap::Parser;
use joint_state_sim::{run, SimConfig, SimParams, NODE_NAME};
use rcp_common::NodeArgs;

/// Simulated HOAP-3: executes /joint_trajectory, publishes /joint_states, /tf, /odom (drifting), /detections.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    common: NodeArgs,
    /// Simulated seconds per real second (publishes /clock when not 1).
    #[arg(long, value_name = "X")]
    time_scale: Option<f64>,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let Some((scenario, node)) = args.common.prepare::<SimParams>(NODE_NAME)? else {
        return Ok(());
    };
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals()?;
    run(SimConfig { scenario, node, time_scale: args.time_scale }, shutdown).await?;
    Ok(())
}
