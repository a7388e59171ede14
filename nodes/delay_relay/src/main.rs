//! Binary entry point of `delay_relay`: parses arguments, loads the config and calls [`delay_relay::run`].

use std::path::PathBuf;

use anyhow::Context as _;
use clap::Parser;
use tokio_util::sync::CancellationToken;

/// The space link between the robot's DDS domain and the ground's, and the delayed RCP port.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Config file: the relay's own (config/delay_relay.yaml) or one with a `delay_relay:` section.
    #[arg(long, short)]
    config: Option<PathBuf>,
    /// Ground DDS domain (overrides the config).
    #[arg(long)]
    ground_domain_id: Option<u16>,
    /// Robot DDS domain (overrides the config and ROS_DOMAIN_ID).
    #[arg(long)]
    robot_domain_id: Option<u16>,
    /// Delayed RCP port address (overrides the config).
    #[arg(long)]
    listen: Option<std::net::SocketAddr>,
    /// The gateway's address (overrides the config).
    #[arg(long)]
    gateway: Option<std::net::SocketAddr>,
    /// One-way delay of both directions, seconds (overrides the config).
    #[arg(long)]
    delay_s: Option<f64>,
    /// Print the default configuration as YAML and exit.
    #[arg(long)]
    print_default_config: bool,
}

const DEFAULT_CONFIG: &str = "config/delay_relay.yaml";

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    if args.print_default_config {
        print!("{}", serde_yaml::to_string(&delay_relay::Config::default())?);
        return Ok(());
    }
    let mut config = match &args.config {
        Some(path) => delay_relay::Config::load(path).with_context(|| format!("loading {}", path.display()))?,
        None if std::path::Path::new(DEFAULT_CONFIG).exists() => {
            delay_relay::Config::load(std::path::Path::new(DEFAULT_CONFIG)).context("loading the default config")?
        }
        None => delay_relay::Config::default(),
    };
    if let Some(d) = args.ground_domain_id {
        config.ground_domain_id = Some(d);
    }
    if let Some(d) = args.robot_domain_id {
        config.robot_domain_id = Some(d);
    }
    if let Some(a) = args.listen {
        config.rcp.listen = a;
    }
    if let Some(a) = args.gateway {
        config.rcp.gateway = a;
    }
    if let Some(d) = args.delay_s {
        config.uplink.delay_s = d;
        config.downlink.delay_s = d;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        let shutdown = CancellationToken::new();
        let on_signal = shutdown.clone();
        tokio::spawn(async move {
            wait_for_signal().await;
            on_signal.cancel();
        });
        delay_relay::run(config, shutdown).await.context("delay relay")
    })
}

async fn wait_for_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    let Ok(mut term) = signal(SignalKind::terminate()) else {
        let _ = tokio::signal::ctrl_c().await;
        return;
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}
