//! Binary entry point of `rcp_gateway`: parses arguments and calls [`rcp_gateway::run`].

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Parser;
use rcp_gateway::GatewayConfig;

/// RCP gateway: the operators' TCP endpoint of the HOAP-3 teleoperation stack.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Gateway config file (YAML); defaults apply to every field it leaves out.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Overrides the config's listen address, e.g. 127.0.0.1:4747.
    #[arg(long)]
    listen: Option<std::net::SocketAddr>,
    /// Prints the default config as YAML and exits.
    #[arg(long)]
    print_default_config: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if args.print_default_config {
        print!("{}", serde_yaml::to_string(&GatewayConfig::default()).context("serialising the default config")?);
        return Ok(());
    }
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    let mut config = match &args.config {
        Some(path) => GatewayConfig::from_file(path).with_context(|| format!("loading {}", path.display()))?,
        None => GatewayConfig::default(),
    };
    if let Some(listen) = args.listen {
        config.listen = listen;
    }
    config.validate().context("checking the config")?;
    // The gateway serves through a RobotPort; the one that reaches the planners over ROS 2 is wired in here.
    bail!("rcp_gateway needs its ROS 2 robot port, which this build does not include yet; config {} is valid", config.listen)
}
