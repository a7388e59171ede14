//! Binary entry point of `rcp_hmi`: parses arguments, starts tracing, loads the scenario and the HMI config,
//! settles the access token and the operator secret, and calls [`rcp_hmi::run`].

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::Parser;
use rcp_common::{NodeArgs, Shutdown};
use rcp_hmi::access::Token;
use rcp_hmi::config::HmiSettings;
use rcp_hmi::{HmiParams, Secret};

/// Environment variables for the access token and the operator secret the HMI holds.
const TOKEN_ENV: &str = "RCP_HMI_TOKEN";
const SECRET_ENV: &str = "RCP_HMI_SECRET";

/// The operator's web HMI: open the URL it logs (http://127.0.0.1:8047/?token=...) in a browser. RCP goes
/// through the delayed port (127.0.0.1:4748) by default; telemetry is read on the ground DDS domain (robot
/// domain + the scenario's ground_domain_offset). Settings: config/hmi.yaml.
#[derive(Debug, Parser)]
#[command(name = "rcp_hmi", version, about)]
struct Args {
    /// HMI config file (listen address, gateway addresses, allowed origins, limits); overrides the
    /// `hmi_config` parameter.
    #[arg(long, value_name = "FILE")]
    hmi_config: Option<PathBuf>,
    /// Address to serve the page on (default: the config's listen, 127.0.0.1:8047).
    #[arg(long)]
    listen: Option<SocketAddr>,
    /// The delayed RCP address (default: the config's gateway, 127.0.0.1:4748).
    #[arg(long)]
    rcp: Option<String>,
    /// Offer the gateway's own port (the config's gateway_direct, 127.0.0.1:4747) first, without the link delay.
    #[arg(long)]
    direct: bool,
    /// Read the access token from this file (instead of RCP_HMI_TOKEN, or a random one per run).
    #[arg(long, value_name = "FILE")]
    token_file: Option<PathBuf>,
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

fn read_token(path: &Path) -> anyhow::Result<Token> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading the token file {}", path.display()))?;
    Token::parse(&text).with_context(|| format!("token file {}", path.display()))
}

/// The token: `--token-file`, else `RCP_HMI_TOKEN`, else the config's `token_file`, else a random one.
fn token(args: &Args, settings: &HmiSettings) -> anyhow::Result<Token> {
    if let Some(path) = &args.token_file {
        return read_token(path);
    }
    if let Some(t) = std::env::var(TOKEN_ENV).ok().filter(|t| !t.trim().is_empty()) {
        return Token::parse(&t).context(TOKEN_ENV);
    }
    match &settings.token_file {
        Some(path) => read_token(path),
        None => Ok(Token::random()),
    }
}

/// The operator secret the HMI holds: `RCP_HMI_SECRET`, else the config's `secret_file`, else none.
fn operator_secret(settings: &HmiSettings) -> anyhow::Result<Option<Secret>> {
    let text = match (std::env::var(SECRET_ENV).ok().filter(|s| !s.trim().is_empty()), &settings.secret_file) {
        (Some(s), _) => s,
        (None, Some(path)) => std::fs::read_to_string(path).with_context(|| format!("reading the secret file {}", path.display()))?,
        (None, None) => return Ok(None),
    };
    let secret = text.trim();
    anyhow::ensure!(secret.split_whitespace().count() == 1, "the operator secret ({SECRET_ENV} or secret_file) must be one word");
    Ok(Some(Secret(secret.to_owned())))
}

async fn run_main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scenario = args.node.scenario().context("loading the scenario")?;
    let builder = args.node.node_builder(rcp_hmi::NODE_NAME, &scenario);
    let (params, _) = builder.resolve_params::<HmiParams>()?;
    if args.node.print_params {
        print!("{}", rcp_common::params::to_params_yaml(rcp_hmi::NODE_NAME, &params));
        return Ok(());
    }
    let config_path = args.hmi_config.clone().or_else(|| params.hmi_config_path(args.node.params_path(&scenario).as_deref()));
    let mut settings = match &config_path {
        Some(path) => HmiSettings::from_file(path).with_context(|| format!("loading {}", path.display()))?,
        None => HmiSettings::default(),
    };
    if let Some(listen) = args.listen {
        settings.listen = listen;
    }
    if let Some(rcp) = &args.rcp {
        settings.gateway = rcp.clone();
    }
    settings.validate().context("checking the HMI config")?;
    let token = token(&args, &settings)?;
    let operator_secret = operator_secret(&settings)?;
    if operator_secret.is_some() {
        tracing::info!("the HMI holds the operator secret: pages may connect without typing it");
    }
    let robot = match args.node.domain {
        Some(d) => d,
        None => rcp_common::domain_from_env().context("reading ROS_DOMAIN_ID")?,
    };
    let ground = args.ground_domain.unwrap_or(robot + scenario.launch.ground_domain_offset);
    let node = (!args.no_telemetry).then(|| builder.domain(ground));
    let shutdown = Shutdown::new();
    shutdown.on_signals().context("installing signal handlers")?;
    let config = rcp_hmi::HmiConfig {
        settings,
        direct_first: args.direct,
        token,
        operator_secret,
        scenario,
        node,
        ground_domain: (!args.no_telemetry).then_some(ground),
    };
    Ok(rcp_hmi::run(config, shutdown).await?)
}
