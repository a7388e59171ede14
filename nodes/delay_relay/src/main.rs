//! Binary entry point of `delay_relay`: parses arguments, loads the config and calls [`delay_relay::run`].
//!
//! It takes the options every node of the system takes (`--config` scenario, `--params` params
//! file, `--domain`, as the launcher passes them); the relay's own settings come from
//! `--relay-config` (default `config/delay_relay.yaml`), and link parameters in the params file's
//! `delay_relay:` section override the link settings there.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::Parser;
use rcp_common::{NodeArgs, ParamsFile};
use tokio_util::sync::CancellationToken;

/// The space link between the robot's DDS domain and the ground's, and the delayed RCP port.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    node: NodeArgs,
    /// The relay's config file (its own, or one with a `delay_relay:` section).
    #[arg(long, value_name = "FILE")]
    relay_config: Option<PathBuf>,
    /// Ground DDS domain (overrides the config).
    #[arg(long, value_name = "ID")]
    ground_domain: Option<u16>,
    /// Delayed RCP port address (overrides the config).
    #[arg(long)]
    listen: Option<std::net::SocketAddr>,
    /// The gateway's address (overrides the config).
    #[arg(long)]
    gateway: Option<std::net::SocketAddr>,
    /// Delayed TLS port address: serves it (the bytes of TLS connections, unread) beside the line port.
    #[arg(long, value_name = "ADDR")]
    tls_listen: Option<std::net::SocketAddr>,
    /// The gateway's TLS port (default 127.0.0.1:4749); with --tls-listen.
    #[arg(long, value_name = "ADDR", requires = "tls_listen")]
    tls_gateway: Option<std::net::SocketAddr>,
    /// Print the default relay configuration as YAML and exit.
    #[arg(long)]
    print_default_config: bool,
}

const DEFAULT_RELAY_CONFIG: &str = "config/delay_relay.yaml";
/// Set by the launcher: ground domain = robot domain + this.
const GROUND_OFFSET_ENV: &str = "RCP_GROUND_DOMAIN_OFFSET";

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    rcp_common::logging::init();
    rcp_common::process::end_with_supervisor();
    rcp_common::process::exit_code(run_main(&args))
}

fn run_main(args: &Args) -> anyhow::Result<()> {
    if args.print_default_config {
        print!("{}", serde_yaml::to_string(&delay_relay::Config::default())?);
        return Ok(());
    }
    let config = resolve_config(args)?;
    if args.node.print_params {
        let decl = delay_relay::params::declarations(&config.uplink.link(), &config.downlink.link());
        println!("{}:\n  ros__parameters:", delay_relay::NODE_NAME);
        for (name, value) in decl {
            // JSON scalars and arrays are valid YAML flow values.
            println!("    {name}: {}", rcp_common::params::parameter_to_json(&value));
        }
        return Ok(());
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

fn resolve_config(args: &Args) -> anyhow::Result<delay_relay::Config> {
    let mut config = match &args.relay_config {
        Some(path) => delay_relay::Config::load(path).with_context(|| format!("loading {}", path.display()))?,
        None if Path::new(DEFAULT_RELAY_CONFIG).exists() => {
            delay_relay::Config::load(Path::new(DEFAULT_RELAY_CONFIG)).context("loading the default relay config")?
        }
        None => delay_relay::Config::default(),
    };
    let scenario = args.node.scenario().context("loading the scenario")?;
    if let Some(path) = args.node.params_path(&scenario) {
        let file = ParamsFile::load(&path).with_context(|| format!("loading {}", path.display()))?;
        let (mut up, mut down) = (config.uplink.link(), config.downlink.link());
        delay_relay::params::overlay(&file.section(delay_relay::NODE_NAME), &mut up, &mut down)
            .with_context(|| format!("{}: delay_relay parameters", path.display()))?;
        config.uplink.set_link(up);
        config.downlink.set_link(down);
    }
    if let Some(d) = args.node.domain {
        config.robot_domain_id = Some(d);
    }
    if config.robot_domain_id.is_none() {
        config.robot_domain_id = Some(rcp_common::domain_from_env()?);
    }
    if let Ok(offset) = std::env::var(GROUND_OFFSET_ENV) {
        config.ground_domain_offset =
            offset.trim().parse().with_context(|| format!("{GROUND_OFFSET_ENV}={offset:?} is not a domain offset"))?;
    }
    if let Some(d) = args.ground_domain {
        config.ground_domain_id = Some(d);
    }
    if let Some(a) = args.listen {
        config.rcp.listen = a;
    }
    if let Some(a) = args.gateway {
        config.rcp.gateway = a;
    }
    if let Some(a) = args.tls_listen {
        config.rcp_tls.enabled = true;
        config.rcp_tls.listen = a;
    }
    if let Some(a) = args.tls_gateway {
        config.rcp_tls.gateway = a;
    }
    // The launcher passes --use-sim-time to every node when the simulation runs scaled.
    config.use_sim_time |= args.node.use_sim_time;
    config.validate()?;
    Ok(config)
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
