//! Binary entry point of `rcp_hmi`: parses arguments, starts tracing, loads the scenario and calls
//! [`rcp_hmi::run`].

use std::net::SocketAddr;

use anyhow::Context as _;
use clap::Parser;
use rcp_common::{NodeArgs, Shutdown};

/// The operator's web HMI: open http://127.0.0.1:8047/ in a browser. RCP goes through the delayed port
/// (127.0.0.1:4748) by default; telemetry is read on the ground DDS domain (robot domain + the scenario's
/// ground_domain_offset).
#[derive(Debug, Parser)]
#[command(name = "rcp_hmi", version, about)]
struct Args {
    /// Address to serve the page on.
    #[arg(long, default_value = rcp_hmi::DEFAULT_LISTEN)]
    listen: SocketAddr,
    /// RCP address the connection panel offers.
    #[arg(long, default_value = rcp_cli::DEFAULT_ADDR)]
    rcp: String,
    /// Offer the gateway's own port (127.0.0.1:4747), without the link delay.
    #[arg(long, conflicts_with = "rcp")]
    direct: bool,
    /// Ground DDS domain. Default: the robot domain + the scenario's ground_domain_offset.
    #[arg(long)]
    ground_domain: Option<u16>,
    /// No DDS at all (RCP only).
    #[arg(long)]
    no_telemetry: bool,
    #[command(flatten)]
    node: NodeArgs,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = args.node.scenario().context("loading the scenario")?;
    if args.node.print_params {
        print!("{}", rcp_common::params::to_params_yaml(rcp_hmi::NODE_NAME, &rcp_hmi::HmiParams::default()));
        return Ok(());
    }
    let robot = match args.node.domain {
        Some(d) => d,
        None => rcp_common::domain_from_env().context("reading ROS_DOMAIN_ID")?,
    };
    let ground = args.ground_domain.unwrap_or(robot + scenario.launch.ground_domain_offset);
    let node = (!args.no_telemetry).then(|| args.node.node_builder(rcp_hmi::NODE_NAME, &scenario).domain(ground));
    let shutdown = Shutdown::new();
    shutdown.on_signals().context("installing signal handlers")?;
    let config = rcp_hmi::HmiConfig {
        listen: args.listen,
        default_addr: if args.direct { rcp_cli::DIRECT_ADDR.to_owned() } else { args.rcp },
        direct_addr: rcp_cli::DIRECT_ADDR.to_owned(),
        scenario,
        node,
        ground_domain: (!args.no_telemetry).then_some(ground),
    };
    Ok(rcp_hmi::run(config, shutdown).await?)
}
