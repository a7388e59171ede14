//! `arm_planner`: the ROS 2 node `/arm_planner` (grab, drop and head actions, the grasp strategy service).
use arm_planner::node::{run, ArmNodeConfig, ArmPlannerParams, NODE_NAME};
use clap::Parser;
use rcp_common::NodeArgs;

/// Arm planner: /arm_planner/grab, /arm_planner/drop, /arm_planner/move_head, /arm_planner/list_grab_strategies.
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
    let Some((scenario, node)) = args.common.prepare::<ArmPlannerParams>(NODE_NAME)? else {
        return Ok(());
    };
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals()?;
    run(ArmNodeConfig { scenario, node }, shutdown).await?;
    Ok(())
}
