//! `rcp_gateway`: the RCP server as the ROS 2 node `/rcp_gateway` (TCP, default `127.0.0.1:4747`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use rcp_common::NodeArgs;
use rcp_gateway::ros::names::NODE_NAME;
use rcp_gateway::{run_node, GatewayConfig, GatewayParams, NodeConfig};

/// RCP gateway: operators' TCP endpoint; dispatches to /gait_planner and /arm_planner, reads the simulator's
/// topics, publishes /rcp/transcript and /rcp/notifications.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    common: NodeArgs,
    /// Gateway config file (profiles, limits, RCP parameter name map); overrides the `gateway_config` parameter.
    #[arg(long, value_name = "FILE")]
    gateway_config: Option<PathBuf>,
    /// TCP address to serve on, e.g. 127.0.0.1:4747 (port 0: any free port, logged at start).
    #[arg(long, value_name = "ADDR")]
    listen: Option<std::net::SocketAddr>,
    /// Serve RCP over TLS on this address too (default 127.0.0.1:4749; needs --tls-cert and --tls-key).
    #[arg(long, value_name = "ADDR")]
    tls_listen: Option<std::net::SocketAddr>,
    /// The gateway's TLS certificate chain (PEM), its own certificate first.
    #[arg(long, value_name = "FILE", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// The private key of --tls-cert (PEM).
    #[arg(long, value_name = "FILE", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// TLS clients must present a certificate signed by this CA (PEM); the config's `tls.profiles` maps
    /// certificate subjects to profiles.
    #[arg(long, value_name = "FILE")]
    tls_client_ca: Option<PathBuf>,
    /// Revoked client certificates (PEM CRL), re-read when the file changes.
    #[arg(long, value_name = "FILE", requires = "tls_client_ca")]
    tls_crl: Option<PathBuf>,
    /// Print the gateway config in use (defaults, file and overrides applied) as YAML, secrets as `***`, and exit.
    #[arg(long)]
    print_default_config: bool,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main().await)
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = args.common.scenario()?;
    let params_path = args.common.params_path(&scenario);
    let node = args.common.node_builder(NODE_NAME, &scenario);
    let (params, _) = node.resolve_params::<GatewayParams>()?;
    if args.common.print_params {
        print!("{}", rcp_common::params::to_params_yaml(NODE_NAME, &params));
        return Ok(());
    }
    let config_path = args.gateway_config.clone().or_else(|| params.gateway_config_path(params_path.as_deref()));
    let mut gateway = match &config_path {
        Some(path) => GatewayConfig::from_file(path).with_context(|| format!("loading {}", path.display()))?,
        None => GatewayConfig::default(),
    };
    if !params.listen.is_empty() {
        gateway.listen = params.listen.parse().context("parameter listen")?;
    }
    if let Some(listen) = args.listen {
        gateway.listen = listen;
    }
    // Command-line files are relative to the working directory, as a shell user expects.
    let tls = &mut gateway.tls;
    if let Some(listen) = args.tls_listen {
        tls.listen = listen;
    }
    for (file, given) in [(&mut tls.cert, args.tls_cert), (&mut tls.key, args.tls_key), (&mut tls.client_ca, args.tls_client_ca), (&mut tls.crl, args.tls_crl)] {
        if given.is_some() {
            *file = given;
        }
    }
    for profile in gateway.apply_secret_overrides(|var| std::env::var(var).ok()) {
        tracing::info!(%profile, "profile secret taken from the environment");
    }
    gateway.validate().context("checking the gateway config")?;
    if args.print_default_config {
        // Secrets never reach a terminal, a log or a pasted bug report.
        print!("{}", serde_yaml::to_string(&gateway.redacted()).context("serialising the config")?);
        return Ok(());
    }
    // Before the node joins the graph: a refused set-up ends with its one line and nothing else.
    gateway.check_exposure().context("checking the gateway config")?;
    let shutdown = rcp_common::Shutdown::new();
    shutdown.on_signals()?;
    run_node(NodeConfig { gateway, params, node }, shutdown).await?;
    Ok(())
}
