//! Command-line options every node binary shares, so the launcher can start any of them the same way.

use std::path::{Path, PathBuf};

use crate::params::NodeParams;
use crate::{CommonError, RosNodeBuilder, Scenario};

/// `--config`, `--params`, `--use-sim-time`, `--domain`, `--print-params`: flatten into each node's arguments.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct NodeArgs {
    /// Scenario file (world and node set). Default: config/lunar.yaml of this checkout, else the embedded copy.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// ROS 2 params file. Default: the one the scenario names (config/params.yaml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Take time from /clock (the simulator publishes it when it runs faster than real time).
    #[arg(long)]
    pub use_sim_time: bool,
    /// DDS domain of the robot side. Default: ROS_DOMAIN_ID, else 0.
    #[arg(long, value_name = "ID")]
    pub domain: Option<u16>,
    /// Print the resolved parameters as a params file and exit.
    #[arg(long)]
    pub print_params: bool,
}

/// The checkout's config folder, when the binary runs from a checkout.
pub fn default_config_path() -> Option<PathBuf> {
    let local = Path::new("config/lunar.yaml");
    if local.exists() {
        return Some(local.to_owned());
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/lunar.yaml");
    built.exists().then_some(built)
}

impl NodeArgs {
    /// The scenario file in use (`None`: the embedded default).
    pub fn scenario_path(&self) -> Option<PathBuf> {
        self.config.clone().or_else(default_config_path)
    }

    pub fn scenario(&self) -> Result<Scenario, CommonError> {
        Scenario::load_or_default(self.scenario_path().as_deref())
    }

    /// The params file in use, if any.
    pub fn params_path(&self, scenario: &Scenario) -> Option<PathBuf> {
        if let Some(p) = &self.params {
            return Some(p.clone());
        }
        let sp = self.scenario_path()?;
        let p = scenario.params_path(&sp);
        p.exists().then_some(p)
    }

    /// A node builder honouring these options.
    pub fn node_builder(&self, name: &str, scenario: &Scenario) -> RosNodeBuilder {
        let mut b = RosNodeBuilder::new(name).params_file(self.params_path(scenario)).force_sim_time(self.use_sim_time);
        if let Some(d) = self.domain {
            b = b.domain(d);
        }
        b
    }

    /// What every node's `main` does before it runs: load the scenario and make the node builder, or, with
    /// `--print-params`, print the resolved parameters of `P` and return `None` (the node should exit).
    pub fn prepare<P: NodeParams>(&self, name: &str) -> Result<Option<(Scenario, RosNodeBuilder)>, CommonError> {
        let scenario = self.scenario()?;
        let node = self.node_builder(name, &scenario);
        if self.print_params {
            let (p, _) = node.resolve_params::<P>()?;
            print!("{}", crate::params::to_params_yaml(name, &p));
            return Ok(None);
        }
        Ok(Some((scenario, node)))
    }
}
