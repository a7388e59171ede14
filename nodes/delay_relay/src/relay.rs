//! The DDS relay as a node: two domains, the `/delay_relay` node with its link parameters,
//! `/link_state`, and the discovery loop that starts bridges for new topics.

use std::time::Duration;

use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{Context, ContextOptions, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile};
use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::rcp::LinkState;
use rcp_msgs::std_msgs::Header;
use tokio::sync::{mpsc, watch};
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use crate::clock::SimClock;
use crate::config::Config;
use crate::dds::{Bridge, BridgeSpec, DdsError};
use crate::keepalive::{Keepalive, KEEPALIVE_TOPIC};
use crate::link::LinkParams;
use crate::params::{self, Direction};
use crate::runner::LinkHandle;

/// The node's name, on the robot domain (and on the ground domain for `/link_state` there).
pub const NODE_NAME: &str = "delay_relay";
pub const LINK_STATE_TOPIC: &str = "link_state";
/// Parameter changes waiting to be applied; a caller beyond it is told to retry.
const PARAM_QUEUE: usize = 256;

const LINK_STATE_QOS: QosProfile = QosProfile::publisher_default()
    .reliability(Reliability::Reliable { when_full: WhenFull::DEFAULT })
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 1 });

/// The DDS side could not start.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    #[error("joining DDS domain {domain}: {source}")]
    Context { domain: u16, source: ros2_client::CreateError },
    #[error("creating node /{NODE_NAME} on domain {domain}: {source}")]
    Node { domain: u16, source: ros2_client::NodeCreateError },
    #[error("bad ROS name: {reason}")]
    Name { reason: String },
    #[error("creating /{LINK_STATE_TOPIC}: {source}")]
    LinkState { source: ros2_client::CreateError },
    #[error("the uplink thread stopped before the keepalive could be routed")]
    Keepalive,
    #[error("subscribing to /clock (use_sim_time): {source}")]
    Clock { source: ros2_client::CreateError },
    #[error("{source}")]
    Dds {
        #[from]
        source: DdsError,
    },
}

/// What the DDS side is given by [`crate::run`].
#[derive(Debug)]
pub(crate) struct RelayParts {
    pub uplink: LinkHandle,
    pub downlink: LinkHandle,
    pub uplink_watch: watch::Sender<LinkParams>,
    pub downlink_watch: watch::Sender<LinkParams>,
    /// The link threads, joined once their writers may go.
    pub threads: Vec<std::thread::JoinHandle<()>>,
    /// The links' clock, when it is the simulation's: fed from `/clock` on the robot domain.
    pub sim_clock: Option<std::sync::Arc<SimClock>>,
}

type ParamChange = (String, ParameterValue);

fn node_options(config: &Config, changes: mpsc::Sender<ParamChange>) -> NodeOptions {
    let mut options = NodeOptions::new().enable_rosout(true);
    for (name, value) in params::declarations(&config.uplink.link(), &config.downlink.link()) {
        options = options.declare_parameter(&name, value);
    }
    let (up, down) = (config.uplink.link(), config.downlink.link());
    // The validator checks one field at a time (every field validates on its own), so it needs
    // no view of the current values; the applying task does the same check again.
    options
        .parameter_validator(Box::new(move |name, value| {
            params::apply(name, value, &up, &down).map(|_| ()).map_err(|e| e.to_string())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            changes
                .try_send((name.to_owned(), value.clone()))
                .map_err(|_| "too many parameter changes at once; retry".to_owned())
        }))
}

/// Runs the DDS relay until `shutdown`.
pub(crate) async fn run(config: &Config, parts: RelayParts, shutdown: CancellationToken) -> Result<(), RelayError> {
    let (robot, ground) = (config.robot_domain(), config.ground_domain());
    let context = |domain| {
        Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|source| RelayError::Context { domain, source })
    };
    let robot_ctx = context(robot)?;
    let ground_ctx = context(ground)?;
    let (change_tx, mut change_rx) = mpsc::channel(PARAM_QUEUE);
    let node_name = || NodeName::new("/", NODE_NAME).map_err(|e| RelayError::Name { reason: format!("{e:?}") });
    let mut robot_node = robot_ctx
        .new_node(node_name()?, node_options(config, change_tx))
        .map_err(|source| RelayError::Node { domain: robot, source })?;
    let mut ground_node = ground_ctx
        .new_node(
            node_name()?,
            NodeOptions::new().enable_rosout(false).start_parameter_services(false),
        )
        .map_err(|source| RelayError::Node { domain: ground, source })?;
    let spinners = [spawn_spinner(&mut robot_node), spawn_spinner(&mut ground_node)];
    let link_state = [link_state_publisher(&mut robot_node)?, link_state_publisher(&mut ground_node)?];
    let clock_feed = match &parts.sim_clock {
        Some(sim) => Some(feed_clock(&mut robot_node, std::sync::Arc::clone(sim), shutdown.clone())?),
        None => None,
    };
    info!(robot_domain = robot, ground_domain = ground, "{} (DDS relay)", rcp_common::node::UP_MESSAGE);

    let patterns = |d: &crate::config::DirectionConfig, name| d.patterns(name).unwrap_or_default();
    let mut bridges = [
        Bridge::new(
            BridgeSpec {
                name: "uplink",
                src: ground_ctx.domain_participant(),
                dst: robot_ctx.domain_participant(),
                patterns: patterns(&config.uplink, "uplink"),
                link: parts.uplink.clone(),
                depth: config.qos_depth,
                dead_reader_timeout: Duration::from_secs_f64(config.dead_reader_timeout_s),
            },
            shutdown.clone(),
        )?,
        Bridge::new(
            BridgeSpec {
                name: "downlink",
                src: robot_ctx.domain_participant(),
                dst: ground_ctx.domain_participant(),
                patterns: patterns(&config.downlink, "downlink"),
                link: parts.downlink.clone(),
                depth: config.qos_depth,
                dead_reader_timeout: Duration::from_secs_f64(config.dead_reader_timeout_s),
            },
            shutdown.clone(),
        )?,
    ];
    let mut current = (config.uplink.link(), config.downlink.link());
    let mut scan = tokio::time::interval(Duration::from_secs_f64(config.discovery_interval_s));
    let mut state_tick = tokio::time::interval(Duration::from_secs_f64(1.0 / config.link_state_rate_hz));
    // The ground end's keepalives, and when the last one reached the robot end (ns since the epoch, 0: none yet).
    let hearing = Hearing::start(config.keepalive(), &parts.uplink)?;
    // In simulated time the ticks cannot follow the link's seconds, whose length in wall time the relay does not
    // know: they come often, and the keepalive goes when a keepalive_s of link time has passed.
    let sim = parts.sim_clock.is_some();
    let mut keepalive_tick = tokio::time::interval(if sim { SIM_TICK } else { hearing.keepalive.interval });
    let mut hearing_tick = tokio::time::interval(if sim { SIM_TICK } else { HEARING_CHECK });
    let mut last_keepalive = None;
    let mut robot_hears = true;
    loop {
        tokio::select! {
            () = shutdown.cancelled() => break,
            _ = scan.tick() => bridges.iter_mut().for_each(Bridge::scan),
            _ = state_tick.tick() => {
                robot_hears = hearing.hears(&parts.uplink);
                publish_link_state(&link_state, &robot_node, &parts, &current, robot_hears);
            }
            _ = keepalive_tick.tick() => {
                let now = parts.uplink.now();
                if !sim || hearing.keepalive.due(last_keepalive, now) {
                    last_keepalive = Some(now);
                    if let Err(e) = parts.uplink.submit(KEEPALIVE_TOPIC, Vec::new()) {
                        warn!(error = %e, "keepalive not sent");
                    }
                }
            }
            _ = hearing_tick.tick() => {
                // A change of what the robot end hears is told at once, not at the next periodic sample.
                let hears = hearing.hears(&parts.uplink);
                if hears != robot_hears {
                    robot_hears = hears;
                    let silence = hearing.silence(&parts.uplink);
                    if hears {
                        info!(silent_s = silence.as_secs_f64(), "the robot end hears the ground again");
                    } else {
                        warn!(silent_s = silence.as_secs_f64(), "the robot end has heard nothing from the ground: link down on the robot side");
                    }
                    publish_link_state(&link_state, &robot_node, &parts, &current, robot_hears);
                }
            }
            Some((name, value)) = change_rx.recv() => {
                match params::apply(&name, &value, &current.0, &current.1) {
                    Ok((direction, p)) => {
                        // Declaring the parameters at start calls the set action with the values
                        // already in force: nothing to change then.
                        let old = match direction { Direction::Uplink => &current.0, Direction::Downlink => &current.1 };
                        if *old == p {
                            continue;
                        }
                        apply_change(direction, p.clone(), &parts);
                        match direction {
                            Direction::Uplink => current.0 = p,
                            Direction::Downlink => current.1 = p,
                        }
                        info!(parameter = %name, value = ?value, "link parameter changed");
                        publish_link_state(&link_state, &robot_node, &parts, &current, robot_hears);
                    }
                    Err(e) => warn!(parameter = %name, error = %e, "parameter change not applied"),
                }
            }
        }
    }
    // Endpoints go before the participants that own them: readers, then the writers (held by the
    // link threads), then the nodes, whose drop stops their spinners and announces the departure, then the
    // spinners (they own the parameter services' endpoints), and last the contexts. An endpoint dropped after
    // its participant makes RustDDS log `Cannot remove Writer/Reader` at ERROR.
    for b in &mut bridges {
        b.join_readers().await;
        info!(topics = ?b.relayed().collect::<Vec<_>>(), "bridge stopped");
    }
    if let Some(feed) = clock_feed {
        let _ = feed.await;
    }
    parts.uplink.stop();
    parts.downlink.stop();
    for t in parts.threads {
        let _ = tokio::task::spawn_blocking(move || t.join()).await;
    }
    drop(bridges);
    drop(link_state);
    drop(robot_node);
    drop(ground_node);
    for spinner in spinners.into_iter().flatten() {
        let _ = tokio::time::timeout(Duration::from_secs(2), spinner).await;
    }
    drop((robot_ctx, ground_ctx));
    Ok(())
}

fn apply_change(direction: Direction, p: LinkParams, parts: &RelayParts) {
    let (handle, watch) = match direction {
        Direction::Uplink => (&parts.uplink, &parts.uplink_watch),
        Direction::Downlink => (&parts.downlink, &parts.downlink_watch),
    };
    if let Err(e) = handle.set_params(p.clone()) {
        warn!(direction = direction.name(), error = %e, "link refused the change");
        return;
    }
    watch.send_replace(p);
}

fn spawn_spinner(node: &mut Node) -> Option<tokio::task::JoinHandle<()>> {
    match node.spinner() {
        Ok(spinner) => Some(tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                warn!(error = ?e, "spinner stopped");
            }
        })),
        Err(e) => {
            warn!(error = ?e, "no spinner: parameters and discovery will not be served");
            None
        }
    }
}

/// How often the robot end looks whether it still hears the ground.
const HEARING_CHECK: Duration = Duration::from_millis(100);
/// The keepalive's and the hearing's tick in simulated time: 10 ms of wall time is a second of link time at 100x.
const SIM_TICK: Duration = Duration::from_millis(10);

/// Feeds the links' simulated clock from `/clock` on the robot domain until `shutdown`; the task owns the
/// subscription, so it is awaited before the node goes.
fn feed_clock(
    node: &mut Node,
    sim: std::sync::Arc<SimClock>,
    shutdown: CancellationToken,
) -> Result<tokio::task::JoinHandle<()>, RelayError> {
    use futures::StreamExt;
    let name = Name::new("/", "clock").map_err(|e| RelayError::Name { reason: format!("{e:?}") })?;
    let topic = rcp_msgs::ros::create_topic::<rcp_msgs::rosgraph_msgs::Clock>(node, &name, &rcp_common::qos::sensor(1))
        .map_err(|source| RelayError::Clock { source })?;
    let sub = node
        .create_subscription::<rcp_msgs::rosgraph_msgs::Clock>(&topic, None)
        .map_err(|source| RelayError::Clock { source })?;
    Ok(tokio::spawn(async move {
        let mut samples = Box::pin(sub.async_stream());
        loop {
            tokio::select! {
                () = shutdown.cancelled() => break,
                sample = samples.next() => match sample {
                    Some(Ok((msg, _))) => {
                        let at = std::time::Instant::now();
                        let t = u64::try_from(msg.clock.sec).unwrap_or(0) * 1_000_000_000 + u64::from(msg.clock.nanosec);
                        sim.observe(Duration::from_nanos(t), at);
                    }
                    Some(Err(e)) => warn!(error = ?e, "bad /clock sample"),
                    None => break,
                },
            }
        }
    }))
}

/// The robot end's ear: keepalives delivered by the uplink set when the ground was last heard.
struct Hearing {
    keepalive: Keepalive,
    last_heard_ns: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Hearing {
    fn start(keepalive: Keepalive, uplink: &LinkHandle) -> Result<Self, RelayError> {
        use std::sync::atomic::{AtomicU64, Ordering};
        let last_heard_ns = std::sync::Arc::new(AtomicU64::new(0));
        let sink = std::sync::Arc::clone(&last_heard_ns);
        let heard = move |d: crate::link::Delivery| {
            let ns = u64::try_from(d.release_at.as_nanos()).unwrap_or(u64::MAX).max(1);
            sink.fetch_max(ns, Ordering::Relaxed);
        };
        uplink.route(KEEPALIVE_TOPIC, Box::new(heard)).map_err(|_| RelayError::Keepalive)?;
        Ok(Hearing { keepalive, last_heard_ns })
    }

    fn last_heard(&self) -> Option<Duration> {
        let ns = self.last_heard_ns.load(std::sync::atomic::Ordering::Relaxed);
        (ns > 0).then(|| Duration::from_nanos(ns))
    }

    fn hears(&self, uplink: &LinkHandle) -> bool {
        self.keepalive.hears(self.last_heard(), uplink.now())
    }

    fn silence(&self, uplink: &LinkHandle) -> Duration {
        self.keepalive.silence(self.last_heard(), uplink.now())
    }
}

fn link_state_publisher(node: &mut Node) -> Result<Publisher<LinkState>, RelayError> {
    let name = Name::new("/", LINK_STATE_TOPIC).map_err(|e| RelayError::Name { reason: format!("{e:?}") })?;
    let topic = rcp_msgs::ros::create_topic::<LinkState>(node, &name, &LINK_STATE_QOS)
        .map_err(|source| RelayError::LinkState { source })?;
    node.create_publisher(&topic, None).map_err(|source| RelayError::LinkState { source })
}

fn publish_link_state(
    publishers: &[Publisher<LinkState>; 2],
    node: &Node,
    parts: &RelayParts,
    current: &(LinkParams, LinkParams),
    robot_hears: bool,
) {
    let (up, down) = (parts.uplink.stats(), parts.downlink.stats());
    let now = parts.uplink.now();
    let dropped = |s: &crate::runner::RunnerStats| {
        s.link.lost + s.link.overflow_dropped + s.link.never_up_dropped + s.link.spill_failures + s.queue_full
    };
    let ground = LinkState {
        header: Header { stamp: Time::from(node.time_now_not_simulated()), frame_id: String::new() },
        up: !current.0.in_outage(now) && !current.1.in_outage(now),
        uplink_delay_s: current.0.delay_s,
        downlink_delay_s: current.1.delay_s,
        queued: up.link.held_messages + down.link.held_messages,
        dropped: dropped(&up) + dropped(&down),
    };
    // The ground knows the contact plan; the robot knows only whether the ground's keepalives still arrive.
    let robot = LinkState { up: robot_hears, ..ground.clone() };
    for (p, msg) in publishers.iter().zip([robot, ground]) {
        if let Err(e) = p.publish(msg) {
            warn!(error = ?e, "publishing /link_state failed");
        }
    }
}
