//! Space-link relay: delayed, lossy, type-agnostic forwarding between two DDS domains, and a delayed RCP port.
//!
//! The link itself is a sans-IO model ([`link::Link`]) driven by a precise thread ([`runner`]) for
//! DDS traffic and by tokio time for the RCP port ([`rcp_port`]), so the same rules (delay, jitter,
//! loss, bandwidth, outages, order within a topic) apply to both. Both take their settings from
//! one place per direction, changed while running through the ROS 2 parameters of `/delay_relay`
//! ([`params`]), and count time on one [`clock::LinkClock`]: the wall clock, or `/clock` in simulated
//! time.

pub mod clock;
pub mod config;
pub mod dds;
pub mod handover;
pub mod keepalive;
pub mod link;
pub mod params;
pub mod rcp_port;
mod relay;
pub mod runner;
pub mod store;
pub mod writer;

use tokio::sync::watch;
use tokio_util::sync::CancellationToken;
use tracing::info;

pub use config::Config;
pub use link::{Delivery, DropReason, Link, LinkParams, LinkStats, OutageWindow, Submitted, TopicId};
pub use relay::{RelayError, LINK_STATE_TOPIC, NODE_NAME};
pub use store::{SpillConfig, StoreConfig};

/// The relay could not start or stopped on an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("invalid configuration: {source}")]
    Config {
        #[from]
        source: config::ConfigError,
    },
    #[error("{source}")]
    RcpPort {
        #[from]
        source: rcp_port::RcpPortError,
    },
    #[error("{direction} link: {source}")]
    Link { direction: &'static str, source: link::LinkError },
    #[error("starting the {direction} link thread: {source}")]
    Thread { direction: &'static str, source: std::io::Error },
    #[error("{source}")]
    Relay {
        #[from]
        source: RelayError,
    },
}

/// Runs the relay (DDS side and delayed RCP port, as configured) until `shutdown` is cancelled.
pub async fn run(config: Config, shutdown: CancellationToken) -> Result<(), RunError> {
    config.validate()?;
    // One clock for both drivers, so outage windows fall at the same instants everywhere.
    let (clock, sim_clock) = if config.sim_link_time() {
        let (clock, sim) = clock::LinkClock::sim(std::time::Instant::now());
        (clock, Some(sim))
    } else {
        (clock::LinkClock::wall(tokio::time::Instant::now().into_std()), None)
    };
    let seed = config.rng_seed.unwrap_or_else(rand::random);
    let (uplink_watch, uplink_rx) = watch::channel(config.uplink.link());
    let (downlink_watch, downlink_rx) = watch::channel(config.downlink.link());

    let links = rcp_port::LinkSettings { uplink: uplink_rx, downlink: downlink_rx, clock: clock.clone(), seed };
    let mut rcp = Vec::new();
    for (port, framing) in [(&config.rcp, rcp_port::Framing::Lines), (&config.rcp_tls, rcp_port::Framing::Bytes)] {
        if port.enabled {
            let listener = rcp_port::bind(port).await?;
            rcp.push(tokio::spawn(rcp_port::serve(listener, port.clone(), framing, links.clone(), shutdown.clone())));
        }
    }

    if config.dds_enabled {
        let start = |direction, d: &config::DirectionConfig, seed| {
            let link = Link::new(d.link(), config.store.clone(), seed)
                .map_err(|source| RunError::Link { direction, source })?;
            runner::spawn(direction, link, clock.clone(), runner::DEFAULT_CHANNEL_CAPACITY)
                .map_err(|source| RunError::Thread { direction, source })
        };
        let (uplink, up_thread) = start("uplink", &config.uplink, seed)?;
        let (downlink, down_thread) = start("downlink", &config.downlink, seed ^ 1)?;
        let parts = relay::RelayParts {
            uplink: uplink.clone(),
            downlink: downlink.clone(),
            uplink_watch,
            downlink_watch,
            threads: vec![up_thread, down_thread],
            sim_clock,
        };
        let result = relay::run(&config, parts, shutdown.clone()).await;
        // On an early error the threads still run: stopping them here is harmless otherwise.
        uplink.stop();
        downlink.stop();
        result?;
    } else {
        // Keep the senders alive: the RCP port follows them.
        shutdown.cancelled().await;
        drop((uplink_watch, downlink_watch));
    }
    for port in rcp {
        let _ = port.await;
    }
    info!("delay relay stopped");
    Ok(())
}
