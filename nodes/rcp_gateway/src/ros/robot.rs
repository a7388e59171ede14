//! [`RosRobot`]: the robot as the gateway sees it, over ROS 2. Motions are goals of the planners' actions, grasp
//! strategies a service call, parameters the nodes' own parameter services; the topic caches answer queries from
//! memory; topic changes become [`RobotEvent`]s.
//!
//! This is where the [`RobotPort`] contract's limits are kept, and the only place: every round trip is bounded by
//! `robot_timeout` (a STOP by `cancel_timeout`, a cancelled goal's end too), and an action server or node that is
//! not running answers [`RobotError::Unavailable`], naming it, in that time. ros2-client's service clients match a response to its request by
//! dropping the others, so two calls on one client at once would lose one answer: each client is used by one
//! call at a time (a lock per client, per action).

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant as StdInstant, SystemTime};

use futures::StreamExt;
use rcp_common::heartbeat::{self, Gone, Liveness, LivenessTracker, Peers};
use rcp_common::clock::Clock;
use rcp_common::{matching, qos, CommonError, RosNode};
use rcp_msgs::geometry_msgs::{Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion};
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{
    DropAction, GoToAction, GrabAction, LinkState, ListDropStrategiesRequest, ListDropStrategiesResponse,
    ListDropStrategiesService, ListGrabStrategiesRequest, ListGrabStrategiesResponse, Heartbeat, ListGrabStrategiesService, MoveHeadAction, Notification, ObjectDetections, TrajectoryStatus, TurnAction, WalkAction,
};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::std_msgs::Header;
use rcp_msgs::ros;
use rcp_protocol::{DropTarget, ObjectId};
use ros2_client::action::{GoalId, GoalStatusEnum};
use ros2_client::builtin_interfaces::Time as RosTime;
use ros2_client::rcl_interfaces::{GetParametersRequest, GetParametersResponse, SetParametersRequest, SetParametersResponse};
use ros2_client::{ActionClient, Client, Name, Publisher, ServiceMapping, ServiceTypeName, Subscription};
use serde::de::DeserializeOwned;
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::task::JoinHandle;
use tokio::time::{timeout, timeout_at, Instant};
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};

use super::dialogue::event_notification;
use super::events::{trajectory_fault, DetectionTracker, LinkTracker};
use super::goals::{ActionGoal, MotionAction};
use super::names;
use super::params;
use super::sensors::{fix_covariance, OdomSample, SensorState};
use super::stillness::{Stillness, Verdict};
use crate::robot::{
    motion_channel, DropOffer, MiddlewareError, MotionGoal, MotionHandle, ParamTarget, ParamValue, PoseEstimate, RobotError,
    RobotEvent, RobotPort, RobotView, Strategy,
};

/// Events waiting for the gateway; a gateway that lags loses the oldest.
const EVENT_CAPACITY: usize = 256;
/// Feedback of one motion waiting for the gateway; newer feedback replaces what does not fit.
const FEEDBACK_CAPACITY: usize = 8;

/// How the ROS side behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct RosRobotConfig {
    /// Longest wait for a server to be matched and to answer.
    pub robot_timeout: Duration,
    /// Longest wait, after a cancel, for the planner's result.
    pub cancel_timeout: Duration,
    /// An object missing from the camera this long is lost.
    pub detection_hold_off: Duration,
    /// The link reads DEGRADED this long after a drop.
    pub link_degraded: Duration,
    /// The link reads DOWN once `/link_state` has been silent this long (after a first sample); `None`: never.
    pub link_state_timeout: Option<Duration>,
    /// A node whose heartbeat stops for this long is lost: the motions that depend on it fail, and if it is
    /// watched the operators are told.
    pub lost_after: Duration,
    /// Nodes whose loss (and return) is a fault for the operators.
    pub watched_nodes: Vec<String>,
    /// STOP: every joint slower than this, rad/s, is still...
    pub still_velocity_rad_s: f64,
    /// ...for this long.
    pub still_hold: Duration,
    /// Nodes whose parameters the name map reaches.
    pub param_nodes: Vec<String>,
    /// The node whose `/joint_trajectory_status` rejections are reported as faults.
    pub trajectory_source: String,
}

/// Why the ROS side could not start.
#[derive(Debug, thiserror::Error)]
pub enum RosRobotError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error("cannot create {what}")]
    Create {
        what: String,
        #[source]
        source: ros2_client::CreateError,
    },
}

type ParamGet = Client<GetParametersRequest, GetParametersResponse>;
type ParamSet = Client<SetParametersRequest, SetParametersResponse>;
type StrategyClient = Client<ListGrabStrategiesRequest, ListGrabStrategiesResponse>;
type DropStrategyClient = Client<ListDropStrategiesRequest, ListDropStrategiesResponse>;

struct ActionPort<A: MotionAction> {
    name: &'static str,
    /// The node that serves the action, e.g. `/gait_planner`.
    node: &'static str,
    client: ActionClient<A::Goal, A::Result, A::Feedback>,
    /// Held for each use of the cancel client: ros2-client reads its responses one stream for all callers and
    /// drops those it was not waiting for, so two cancels at once would lose an answer.
    cancelling: tokio::sync::Mutex<()>,
    /// The cancel of every goal left on the server (a previous gateway's) has been answered, or given up on:
    /// no goal of ours is sent before, so that sweep can never cancel one of ours.
    swept: watch::Sender<bool>,
    /// Held for a goal's whole life: the action's feedback and result clients serve one goal at a time.
    busy: tokio::sync::Mutex<()>,
    /// Goals waiting for `busy`, and their knock: a goal that only waits for a late acceptance gives way.
    queued: AtomicUsize,
    knock: tokio::sync::Notify,
}

struct ParamClients {
    get: tokio::sync::Mutex<ParamGet>,
    set: tokio::sync::Mutex<ParamSet>,
}

/// What the subscription tasks write and the gateway reads.
struct Shared {
    sensors: Mutex<SensorState>,
    stillness: Mutex<Stillness>,
    peers: watch::Sender<Peers>,
    events: broadcast::Sender<RobotEvent>,
    notifications: mpsc::Sender<Notification>,
}

impl Shared {
    fn sensors(&self) -> MutexGuard<'_, SensorState> {
        // A poisoned lock means a subscription task panicked mid-update of plain values: still readable.
        self.sensors.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn stillness(&self) -> MutexGuard<'_, Stillness> {
        self.stillness.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn emit(&self, event: RobotEvent) {
        info!(event = ?event, "robot event");
        if self.notifications.try_send(event_notification(&event, SystemTime::now())).is_err() {
            debug!("notification queue full; not published");
        }
        // No receiver yet is fine: the gateway subscribes once it runs.
        let _ = self.events.send(event);
    }
}

struct Inner {
    node: RosNode,
    /// The robot's clock (`/clock` when the node runs on simulated time), for `SUBSCRIBE TIME`.
    clock: Clock,
    config: RosRobotConfig,
    shared: Arc<Shared>,
    walk: ActionPort<WalkAction>,
    turn: ActionPort<TurnAction>,
    goto: ActionPort<GoToAction>,
    grab: ActionPort<GrabAction>,
    drop: ActionPort<DropAction>,
    head: ActionPort<MoveHeadAction>,
    strategies: tokio::sync::Mutex<StrategyClient>,
    drop_strategies: tokio::sync::Mutex<DropStrategyClient>,
    params: BTreeMap<String, ParamClients>,
    initial_pose: Publisher<PoseWithCovarianceStamped>,
    /// When the robot port was made: nodes not seen for [`DISCOVERY_GRACE`] after it are not running.
    started: StdInstant,
}

/// The robot over ROS 2. Cheap to share; [`RosRobot::stop`] ends its tasks and gives the node back.
pub struct RosRobot {
    inner: Arc<Inner>,
    stop: CancellationToken,
    tasks: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for RosRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosRobot").field("node", &self.inner.node).field("config", &self.inner.config).finish_non_exhaustive()
    }
}

fn name(text: &str) -> Result<Name, RosRobotError> {
    Ok(rcp_common::node::topic_name(text)?)
}

fn action_port<A: MotionAction>(node: &mut RosNode, action: &'static str) -> Result<ActionPort<A>, RosRobotError>
where
    A::Goal: Clone,
    A::Result: Clone,
{
    let client = ros::create_action_client::<A>(node.node_mut(), &name(action)?, names::action_client_qos())
        .map_err(|source| RosRobotError::Create { what: format!("action client {action}"), source })?;
    Ok(ActionPort {
        name: action,
        node: names::node_of(action),
        client,
        cancelling: tokio::sync::Mutex::new(()),
        swept: watch::channel(false).0,
        busy: tokio::sync::Mutex::new(()),
        queued: AtomicUsize::new(0),
        knock: tokio::sync::Notify::new(),
    })
}

fn param_clients(node: &mut RosNode, target: &str) -> Result<ParamClients, RosRobotError> {
    let qos = names::service_qos();
    let service = |suffix: &str| name(&format!("{}/{suffix}", target.trim_end_matches('/')));
    let get = node
        .node_mut()
        .create_client(
            ServiceMapping::Enhanced,
            &service("get_parameters")?,
            &ServiceTypeName::new("rcl_interfaces", "GetParameters"),
            qos.clone(),
            qos.clone(),
        )
        .map_err(|source| RosRobotError::Create { what: format!("{target}/get_parameters client"), source })?;
    let set = node
        .node_mut()
        .create_client(
            ServiceMapping::Enhanced,
            &service("set_parameters")?,
            &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
            qos.clone(),
            qos,
        )
        .map_err(|source| RosRobotError::Create { what: format!("{target}/set_parameters client"), source })?;
    Ok(ParamClients { get: tokio::sync::Mutex::new(get), set: tokio::sync::Mutex::new(set) })
}

/// The DDS topic on which an action server reads requests of one of its services (`send_goal`, `get_result`,
/// `cancel_goal`).
fn action_request_topic(action: &str, service: &str) -> String {
    format!("rq/{}/_action/{service}Request", action.trim_start_matches('/').trim_end_matches('/'))
}

/// The first node whose incarnation a motion started with is no longer the one that beats (silent, or
/// replaced by a new process): the motion cannot end well any more.
fn lost_dependency(started_with: &[(String, String)], peers: &Peers, now: StdInstant) -> Option<RobotError> {
    started_with.iter().find_map(|(node, incarnation)| {
        peers.gone(node, incarnation, now).map(|gone| match gone {
            Gone::Silent { silent_s } => RobotError::Lost { node: node.clone(), silent_s },
            Gone::Restarted { pid } => RobotError::Restarted { node: node.clone(), pid },
        })
    })
}

impl RosRobot {
    /// Creates every endpoint on `node` and starts the subscription tasks. `notifications` receives one message
    /// per robot event (for `/rcp/notifications`).
    pub fn start(
        mut node: RosNode,
        config: RosRobotConfig,
        notifications: mpsc::Sender<Notification>,
    ) -> Result<Self, RosRobotError> {
        let clock = Clock::for_node(&mut node)?;
        let walk = action_port::<WalkAction>(&mut node, names::WALK)?;
        let turn = action_port::<TurnAction>(&mut node, names::TURN)?;
        let goto = action_port::<GoToAction>(&mut node, names::GOTO)?;
        let grab = action_port::<GrabAction>(&mut node, names::GRAB)?;
        let drop = action_port::<DropAction>(&mut node, names::DROP)?;
        let head = action_port::<MoveHeadAction>(&mut node, names::MOVE_HEAD)?;
        let qos = names::service_qos();
        let strategies = ros::create_client::<ListGrabStrategiesService>(
            node.node_mut(),
            &name(names::LIST_GRAB_STRATEGIES)?,
            qos.clone(),
            qos,
        )
        .map_err(|source| RosRobotError::Create { what: names::LIST_GRAB_STRATEGIES.into(), source })?;
        let drop_strategies = ros::create_client::<ListDropStrategiesService>(
            node.node_mut(),
            &name(names::LIST_DROP_STRATEGIES)?,
            names::service_qos(),
            names::service_qos(),
        )
        .map_err(|source| RosRobotError::Create { what: names::LIST_DROP_STRATEGIES.into(), source })?;
        let mut params = BTreeMap::new();
        for target in &config.param_nodes {
            if !params.contains_key(target) {
                params.insert(target.clone(), param_clients(&mut node, target)?);
            }
        }
        let initial_pose = node.publisher::<PoseWithCovarianceStamped>(names::INITIAL_POSE, &qos::reliable(10))?;

        // High-rate data: only the newest sample matters, so best effort (it matches reliable publishers too).
        let joint_states = node.subscription::<JointState>(names::JOINT_STATES, &qos::sensor(5))?;
        let odom = node.subscription::<Odometry>(names::ODOM, &qos::sensor(5))?;
        // Changes matter: every detection frame and status is read.
        let detections = node.subscription::<ObjectDetections>(names::DETECTIONS, &qos::reliable(10))?;
        let status = node.subscription::<TrajectoryStatus>(names::TRAJECTORY_STATUS, &qos::reliable(50))?;
        let link = node.subscription::<LinkState>(names::LINK_STATE, &names::link_state_qos())?;
        let beats = node.subscription::<Heartbeat>(heartbeat::TOPIC, &heartbeat::qos())?;
        let faults = node.subscription::<Notification>(heartbeat::FAULTS_TOPIC, &qos::reliable(10))?;

        let (events, _) = broadcast::channel(EVENT_CAPACITY);
        // A stream silent for a heartbeat's loss time is no evidence of stillness.
        let stillness = Stillness::new(config.still_velocity_rad_s, config.still_hold, config.lost_after);
        let shared = Arc::new(Shared {
            sensors: Mutex::new(SensorState::default()),
            stillness: Mutex::new(stillness),
            peers: watch::channel(Peers::new()).0,
            events,
            notifications,
        });
        let stop = CancellationToken::new();
        let mut tasks = Vec::new();
        tasks.push(tokio::spawn(read_topic(
            joint_states,
            shared.clone(),
            stop.clone(),
            Box::new(|s: &Shared, now, msg: JointState| {
                s.stillness().on_sample(now, msg.velocity.iter().copied());
                s.sensors().on_joint_states(&msg);
            }),
        )));
        tasks.push(tokio::spawn(read_topic(
            odom,
            shared.clone(),
            stop.clone(),
            Box::new(|s: &Shared, _, msg: Odometry| s.sensors().on_odom(OdomSample::from_msg(&msg))),
        )));
        let source = config.trajectory_source.clone();
        tasks.push(tokio::spawn(read_topic(
            status,
            shared.clone(),
            stop.clone(),
            Box::new(move |s: &Shared, _, msg: TrajectoryStatus| {
                s.sensors().on_trajectory_status(&msg);
                if let Some(fault) = trajectory_fault(&source, &msg) {
                    s.emit(fault);
                }
            }),
        )));
        let link_tracker = Arc::new(Mutex::new(LinkTracker::new(config.link_degraded, config.link_state_timeout)));
        let tracker = link_tracker.clone();
        tasks.push(tokio::spawn(read_topic(
            link,
            shared.clone(),
            stop.clone(),
            Box::new(move |s: &Shared, now, msg: LinkState| {
                s.sensors().on_link_state(&msg);
                if let Some(event) = tracker.lock().ok().and_then(|mut t| t.on_state(now, &msg)) {
                    s.emit(event);
                }
            }),
        )));
        tasks.push(tokio::spawn(watch_link_silence(link_tracker, shared.clone(), stop.clone())));
        tasks.push(tokio::spawn(read_detections(detections, shared.clone(), stop.clone(), config.detection_hold_off)));
        tasks.push(tokio::spawn(read_topic(
            faults,
            shared.clone(),
            stop.clone(),
            Box::new(|s: &Shared, _, msg: Notification| {
                s.emit(RobotEvent::Fault { source: msg.subject, text: msg.text });
            }),
        )));
        let tracker = LivenessTracker::new(config.lost_after);
        {
            let (shared, stop, watched) = (shared.clone(), stop.clone(), config.watched_nodes.clone());
            let until = async move { stop.cancelled().await };
            tasks.push(tokio::spawn(heartbeat::watch(beats, tracker, until, move |change, now| {
                on_liveness(&shared, &watched, change, now)
            })));
        }

        let inner = Arc::new(Inner {
            clock,
            node,
            config,
            shared,
            walk,
            turn,
            goto,
            grab,
            drop,
            head,
            strategies: tokio::sync::Mutex::new(strategies),
            drop_strategies: tokio::sync::Mutex::new(drop_strategies),
            params,
            initial_pose,
            started: StdInstant::now(),
        });
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.walk, stop.clone())));
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.turn, stop.clone())));
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.goto, stop.clone())));
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.grab, stop.clone())));
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.drop, stop.clone())));
        tasks.push(tokio::spawn(sweep(inner.clone(), |i| &i.head, stop.clone())));
        Ok(RosRobot { inner, stop, tasks })
    }

    /// Ends the tasks and returns the node, for [`RosNode::shutdown`]. `None` when a goal task still holds it
    /// after the wait (the node then leaves the graph when that task ends).
    pub async fn stop(self) -> Option<RosNode> {
        self.stop.cancel();
        for task in self.tasks {
            let _ = task.await;
        }
        let mut inner = self.inner;
        let deadline = Instant::now() + inner.config.cancel_timeout.min(Duration::from_secs(5));
        loop {
            match Arc::try_unwrap(inner) {
                Ok(inner) => return Some(inner.node),
                Err(still_shared) if Instant::now() < deadline => {
                    inner = still_shared;
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                Err(_) => {
                    warn!("a motion task still runs; leaving the ROS graph when it ends");
                    return None;
                }
            }
        }
    }
}

/// What a topic reader does with each message and its arrival time.
type OnMessage<T> = Box<dyn FnMut(&Shared, StdInstant, T) + Send>;

/// Reads one topic until `stop`, handing each message and its arrival time to `on`.
async fn read_topic<T: DeserializeOwned + 'static>(
    sub: Subscription<T>,
    shared: Arc<Shared>,
    stop: CancellationToken,
    mut on: OnMessage<T>,
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    loop {
        tokio::select! {
            () = stop.cancelled() => return,
            item = stream.next() => match item {
                Some(Ok((msg, _info))) => on(&shared, StdInstant::now(), msg),
                Some(Err(e)) => debug!(error = ?e, "undecodable sample"),
                None => return,
            },
        }
    }
}

/// Takes the link DOWN when `/link_state` stops (a dead or hung relay), looking every [`LINK_SILENCE_POLL`].
async fn watch_link_silence(tracker: Arc<Mutex<LinkTracker>>, shared: Arc<Shared>, stop: CancellationToken) {
    let mut tick = tokio::time::interval(LINK_SILENCE_POLL);
    loop {
        tokio::select! {
            () = stop.cancelled() => return,
            _ = tick.tick() => {
                if let Some(event) = tracker.lock().ok().and_then(|mut t| t.on_silence(StdInstant::now())) {
                    shared.emit(event);
                }
            }
        }
    }
}

/// How often a silent relay is looked for.
const LINK_SILENCE_POLL: Duration = Duration::from_millis(250);

/// `/detections` into the sensor cache and object events, expiring objects also when frames stop.
async fn read_detections(sub: Subscription<ObjectDetections>, shared: Arc<Shared>, stop: CancellationToken, hold_off: Duration) {
    let mut tracker = DetectionTracker::new(hold_off);
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    let mut tick = tokio::time::interval((hold_off / 2).max(Duration::from_millis(10)));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        let events = tokio::select! {
            () = stop.cancelled() => return,
            _ = tick.tick() => tracker.expire(StdInstant::now()),
            item = stream.next() => match item {
                Some(Ok((msg, _info))) => {
                    shared.sensors().on_detections(&msg);
                    tracker.on_frame(StdInstant::now(), &msg)
                }
                Some(Err(e)) => {
                    debug!(error = ?e, "undecodable detections");
                    continue;
                }
                None => return,
            },
        };
        for event in events {
            shared.emit(event);
        }
    }
}

/// A change from `/rcp/heartbeat` into [`Peers`]: a node lost or back becomes a fault event when it is watched,
/// and the motions that depend on it learn of it through the watch.
fn on_liveness(shared: &Shared, watched: &[String], change: Liveness, now: StdInstant) {
    let was_lost = |node: &str| shared.peers.borrow().get(node).is_some_and(|p| !p.alive);
    let fault = match &change {
        Liveness::Up { node, pid, restarted, .. } => {
            info!(%node, pid, restarted, "node beating");
            if *restarted {
                Some(format!("is back: restarted as pid {pid}"))
            } else {
                was_lost(node).then(|| "is back: beating again".to_owned())
            }
        }
        Liveness::Lost { node, silent, .. } => {
            warn!(%node, silent_s = silent.as_secs_f64(), "node stopped beating");
            Some(format!("stopped: no heartbeat for {:.1} s (the node died or hangs)", silent.as_secs_f64()))
        }
    };
    shared.peers.send_modify(|peers| peers.apply(&change, now));
    let node = match change {
        Liveness::Up { node, .. } | Liveness::Lost { node, .. } => node,
    };
    if let Some(text) = fault {
        if watched.contains(&node) {
            shared.emit(RobotEvent::Fault { source: node, text });
        }
    }
}

/// Once the action server is there, cancels every goal it still runs from before this gateway (a gateway that
/// died leaves its goals running with nobody to stop them), then lets goals through.
async fn sweep<A: MotionAction>(inner: Arc<Inner>, port: fn(&Inner) -> &ActionPort<A>, stop: CancellationToken)
where
    A::Goal: Clone,
    A::Result: Clone,
{
    let p = port(&inner);
    tokio::select! {
        () = stop.cancelled() => return,
        () = matching::wait_for_service(p.client.cancel_client(), inner.node.node()) => {}
    }
    match cancel_all(p, inner.config.cancel_timeout).await {
        Ok(0) => debug!(action = p.name, "no goal left from before"),
        Ok(n) => warn!(action = p.name, goals = n, "cancelled goals left running from before this gateway"),
        Err(error) => warn!(action = p.name, error = ?error, "the start-up cancel of left goals was not answered"),
    }
    p.swept.send_replace(true);
}

/// Why a cancel of every goal of an action server was not answered.
#[derive(Debug, thiserror::Error)]
enum CancelAllError {
    #[error("the cancel request failed")]
    Failed(#[source] ros2_client::service::CallServiceError<()>),
    #[error("no answer within {limit_s} s")]
    Unanswered { limit_s: f64 },
}

/// Cancels every goal of the action server (zero goal id, zero stamp) within `limit`; the number of goals it
/// started cancelling.
async fn cancel_all<A: MotionAction>(p: &ActionPort<A>, limit: Duration) -> Result<usize, CancelAllError>
where
    A::Goal: Clone,
    A::Result: Clone,
{
    let cancel = async {
        let _cancelling = p.cancelling.lock().await;
        p.client.async_cancel_goal(GoalId::ZERO, RosTime::ZERO).await
    };
    match timeout(limit, cancel).await {
        Ok(Ok(response)) => Ok(response.goals_canceling.len()),
        Ok(Err(e)) => Err(CancelAllError::Failed(e)),
        Err(_) => Err(CancelAllError::Unanswered { limit_s: limit.as_secs_f64() }),
    }
}

/// Cancels one goal, best effort, within `limit`.
async fn cancel_one<A: MotionAction>(p: &ActionPort<A>, goal_id: GoalId, limit: Duration)
where
    A::Goal: Clone,
    A::Result: Clone,
{
    let cancel = async {
        let _cancelling = p.cancelling.lock().await;
        p.client.async_cancel_goal(goal_id, RosTime::ZERO).await
    };
    match timeout(limit, cancel).await {
        Ok(Ok(r)) => debug!(action = p.name, code = ?r.return_code, "cancel answered"),
        Ok(Err(e)) => warn!(action = p.name, error = ?e, "cancel request failed"),
        Err(_) => warn!(action = p.name, "cancel request not answered"),
    }
}

/// How often a wait for a restarted node's endpoints looks at the discovery tables.
const DISCOVERY_POLL: Duration = Duration::from_millis(20);

/// Waits until the node serving `p` can take a goal: its start-up sweep is done, and, when the node beats, it is
/// alive and its current incarnation's goal and result readers are discovered. A node killed and restarted keeps
/// its dead predecessor's readers in the discovery tables until their lease ends, so "the service is matched"
/// says nothing; a goal sent before the new readers are known would go to the dead one only.
async fn ready_for_goal<A: MotionAction>(inner: &Inner, p: &ActionPort<A>, deadline: Instant) -> Result<(), RobotError>
where
    A::Goal: Clone,
    A::Result: Clone,
{
    let mut swept = p.swept.subscribe();
    if timeout_at(deadline, swept.wait_for(|done| *done)).await.is_err() {
        return Err(inner.unavailable(p.name));
    }
    let mut peers = inner.shared.peers.subscribe();
    let incarnation = loop {
        let peer = peers.borrow_and_update().get(p.node).cloned();
        match peer {
            // A node that does not beat (not one of ours, or no beat seen yet): nothing more to go by.
            None => return Ok(()),
            Some(peer) if peer.alive => break peer.incarnation,
            // Lost: give it until the deadline to come back (the launcher restarts it within a second).
            Some(peer) => {
                if timeout_at(deadline, peers.changed()).await.is_err() {
                    let silent_s = peer.silent_since.map_or(0.0, |since| since.elapsed().as_secs_f64());
                    return Err(RobotError::Lost { node: p.node.to_owned(), silent_s });
                }
            }
        }
    };
    let wanted = [action_request_topic(p.name, "send_goal"), action_request_topic(p.name, "get_result")];
    loop {
        let readers = inner.node.context().domain_participant().discovered_readers();
        let known = wanted.iter().all(|topic| {
            readers.iter().any(|r| {
                r.subscription_topic_data.topic_name == *topic
                    && format!("{:?}", r.reader_proxy.remote_reader_guid.prefix) == incarnation
            })
        });
        if known {
            return Ok(());
        }
        if Instant::now() >= deadline {
            return Err(inner.unavailable(format!("{} (its new process is not discovered yet)", p.name)));
        }
        tokio::time::sleep(DISCOVERY_POLL).await;
    }
}

/// How long after the gateway's start a node that never beat and whose endpoint is not matched counts as not
/// running: discovery of a running node takes well under a second, and nodes started with the gateway beat within
/// this.
const DISCOVERY_GRACE: Duration = Duration::from_secs(5);

impl Inner {
    fn timeout_s(&self) -> f64 {
        self.config.robot_timeout.as_secs_f64()
    }

    /// `node` has never beaten and `endpoint` is not matched, well after the gateway started: the request fails at
    /// once, naming the node. A node that beats (or beat once: it is lost, or restarting) is waited for as before.
    fn not_running(&self, node: &str, endpoint: &str, matched: bool) -> Option<RobotError> {
        let up = self.started.elapsed();
        let never_beat = self.shared.peers.borrow().get(node).is_none();
        (up >= DISCOVERY_GRACE && never_beat && !matched).then(|| RobotError::NotRunning {
            node: node.to_owned(),
            endpoint: endpoint.to_owned(),
            waited_s: up.as_secs_f64(),
        })
    }

    fn unavailable(&self, service: impl Into<String>) -> RobotError {
        RobotError::Unavailable { service: service.into(), timeout_s: self.timeout_s() }
    }
}

/// How long a goal the gateway gave up on is still watched, so that a late acceptance can be cancelled.
const LATE_ACCEPT_WAIT: Duration = Duration::from_secs(120);

/// How a goal the gateway gave up on was answered after all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LateAnswer {
    Accepted,
    Refused,
    /// Another goal for the same action came first.
    Preempted,
    /// Not within [`LATE_ACCEPT_WAIT`] (or the response could not be read).
    Never,
}

/// Waits for the answer to `request` until [`LATE_ACCEPT_WAIT`], or until another goal queues for the port.
async fn late_answer<A: MotionAction>(p: &ActionPort<A>, request: ros2_client::RmwRequestId) -> LateAnswer {
    let response = p.client.goal_client().async_receive_response(request);
    futures::pin_mut!(response);
    let until = Instant::now() + LATE_ACCEPT_WAIT;
    loop {
        // Registered before the check, so a knock between the two is not missed.
        let knocked = p.knock.notified();
        futures::pin_mut!(knocked);
        knocked.as_mut().enable();
        if p.queued.load(Ordering::SeqCst) > 0 {
            return LateAnswer::Preempted;
        }
        tokio::select! {
            r = &mut response => return match r {
                Ok(r) if r.accepted => LateAnswer::Accepted,
                Ok(_) => LateAnswer::Refused,
                Err(_) => LateAnswer::Never,
            },
            () = &mut knocked => {}
            () = tokio::time::sleep_until(until) => return LateAnswer::Never,
        }
    }
}

/// One goal from request to result. Acceptance (or why not) goes to `accepted`; after that the goal's feedback,
/// cancel and result go through the [`MotionDriver`](crate::robot::MotionDriver) handed over with it.
async fn run_goal<A: MotionAction>(
    inner: Arc<Inner>,
    port: fn(&Inner) -> &ActionPort<A>,
    goal: A::Goal,
    accepted: oneshot::Sender<Result<MotionHandle, RobotError>>,
) where
    A::Goal: Clone,
    A::Result: Clone,
{
    let p = port(&inner);
    let deadline = Instant::now() + inner.config.robot_timeout;
    p.queued.fetch_add(1, Ordering::SeqCst);
    p.knock.notify_waiters();
    let busy = timeout_at(deadline, p.busy.lock()).await;
    p.queued.fetch_sub(1, Ordering::SeqCst);
    let Ok(_busy) = busy else {
        let _ = accepted.send(Err(inner.unavailable(format!("{} (still ending the previous goal)", p.name))));
        return;
    };
    let node = inner.node.node();
    let goal_matched = matching::is_matched(p.client.goal_client(), node);
    if let Some(absent) = inner.not_running(p.node, p.name, goal_matched) {
        let _ = accepted.send(Err(absent));
        return;
    }
    let matched = async {
        matching::wait_for_service(p.client.goal_client(), node).await;
        matching::wait_for_service(p.client.result_client(), node).await;
    };
    if timeout_at(deadline, matched).await.is_err() {
        let _ = accepted.send(Err(inner.unavailable(p.name)));
        return;
    }
    if let Err(e) = ready_for_goal(&inner, p, deadline).await {
        let _ = accepted.send(Err(e));
        return;
    }
    // The nodes the motion depends on, as they beat now: the planner that runs it and the simulator that
    // executes it. Either one lost, or replaced by a new process, ends the motion within the heartbeat's loss
    // time, instead of the DDS lease or the silence limit below.
    let mut peers = inner.shared.peers.subscribe();
    let started_with: Vec<(String, String)> = {
        let known = peers.borrow_and_update();
        [p.node, inner.config.trajectory_source.as_str()]
            .iter()
            .filter_map(|n| known.get(n).filter(|peer| peer.alive).map(|peer| ((*n).to_owned(), peer.incarnation.clone())))
            .collect()
    };
    let (request, goal_id) = match p.client.send_goal(goal) {
        Ok(ids) => ids,
        Err(e) => {
            let error = RobotError::Middleware { endpoint: p.name.into(), step: "sending the goal: ", source: MiddlewareError::new(e) };
            let _ = accepted.send(Err(error));
            return;
        }
    };
    // The answer, or the planner (or simulator) lost while it is awaited: a frozen planner is named within the
    // heartbeat's loss time, not after the whole robot timeout.
    let answer = async {
        let response = p.client.goal_client().async_receive_response(request);
        futures::pin_mut!(response);
        loop {
            tokio::select! {
                r = &mut response => return Ok(r),
                changed = peers.changed() => {
                    let lost = lost_dependency(&started_with, &peers.borrow_and_update(), StdInstant::now());
                    if let Some(lost) = lost.filter(|_| changed.is_ok()) {
                        return Err(lost);
                    }
                }
            }
        }
    };
    let response = match timeout_at(deadline, answer).await {
        Ok(Err(lost)) => {
            warn!(action = p.name, error = %lost, "a node the goal depends on was lost before it answered");
            let _ = accepted.send(Err(lost));
            // As for an unanswered goal: should the node still accept it, cancel it.
            cancel_one(p, goal_id, Duration::from_secs(1)).await;
            return;
        }
        Ok(Ok(Ok(response))) => response,
        Ok(Ok(Err(e))) => {
            let error = RobotError::Middleware { endpoint: p.name.into(), step: "goal response: ", source: MiddlewareError::new(e) };
            let _ = accepted.send(Err(error));
            return;
        }
        Err(_) => {
            let _ = accepted.send(Err(inner.unavailable(p.name)));
            // The server may still accept the goal later (a planner that plans before it answers). A cancel sent
            // now would reach it before the goal exists and be ignored, leaving the robot moving with nobody
            // following: keep waiting for the answer, and cancel the goal once it is accepted. But a server that
            // died never answers, and its restarted successor must not wait behind this: the next goal for the
            // port ends the wait (the client reads one response stream, so the two cannot wait together). The
            // stale goal is then cancelled blind; should a slow server still accept it, the planner refuses the
            // next goal as "another motion is running", which the operator sees, and STOP ends it.
            match late_answer(p, request).await {
                LateAnswer::Accepted => {
                    tracing::warn!(action = p.name, goal = ?goal_id, "goal accepted after the gateway gave up; cancelling it");
                    cancel_one(p, goal_id, inner.config.cancel_timeout).await;
                }
                LateAnswer::Preempted => {
                    debug!(action = p.name, goal = ?goal_id, "the next goal came before the unanswered one: cancelling it blind");
                    cancel_one(p, goal_id, Duration::from_secs(1)).await;
                }
                LateAnswer::Refused | LateAnswer::Never => {}
            }
            return;
        }
    };
    if !response.accepted {
        let _ = accepted.send(Err(RobotError::Rejected { planner: p.name.into(), reason: "the planner refused the goal".into() }));
        return;
    }
    debug!(action = p.name, goal = ?goal_id, "goal accepted");
    let (handle, mut driver) = motion_channel(FEEDBACK_CAPACITY);
    if accepted.send(Ok(handle)).is_err() {
        // The gateway is gone: stop the goal nobody will follow.
        cancel_one(p, goal_id, inner.config.robot_timeout).await;
        return;
    }
    let result = p.client.async_request_result(goal_id);
    futures::pin_mut!(result);
    let feedback = p.client.feedback_stream(goal_id);
    futures::pin_mut!(feedback);
    let mut give_up: Option<Instant> = None;
    // A planner killed mid-goal never answers, and DDS notices its absence only when its lease (50 s) runs out;
    // its restarted successor knows nothing of the goal. The planners send feedback several times a second while
    // a goal runs, so silence for `robot_timeout` ends the goal with a reason instead of hanging the command.
    let silence_limit = inner.config.robot_timeout;
    let mut silent_after = Instant::now() + silence_limit;
    // A goal given up on is still cancelled, after its answer: the operator learns of the fault at once, not
    // after a cancel that a dead planner never answers.
    let mut cancel_after = false;
    let outcome = loop {
        let stall = async {
            match give_up {
                Some(at) => tokio::time::sleep_until(at).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            ended = &mut result => {
                let outcome = outcome_of::<A>(p.name, ended);
                if matches!(outcome, Err(RobotError::Failed { .. })) {
                    // A planner gives a goal up when the simulator stops beating, and the gateway watches the
                    // same beats: both see the silence within a beat of each other. Named the one way whoever
                    // noticed first, the operator always reads `UNAVAILABLE /joint_state_sim ...`.
                    if let Ok(lost) = timeout(LOSS_AGREEMENT, lost_soon(&started_with, &mut peers)).await {
                        break Err(lost);
                    }
                }
                break outcome;
            }
            changed = peers.changed() => {
                let lost = lost_dependency(&started_with, &peers.borrow_and_update(), StdInstant::now());
                if let Some(lost) = lost.filter(|_| changed.is_ok()) {
                    warn!(action = p.name, error = %lost, "a node the goal depends on was lost: giving it up");
                    // A planner that hangs rather than died, or one whose simulator died, must stop streaming:
                    // a restarted simulator would otherwise go on with the rest of the motion.
                    cancel_after = true;
                    break Err(lost);
                }
            }
            () = tokio::time::sleep_until(silent_after), if give_up.is_none() => {
                warn!(action = p.name, timeout_s = silence_limit.as_secs_f64(), "goal silent: giving it up");
                // Best effort: a planner that hangs rather than died should stop the motion too.
                cancel_after = true;
                break Err(RobotError::Silent { planner: p.name.to_owned(), timeout_s: silence_limit.as_secs_f64() });
            }
            Some(fb) = feedback.next() => {
                silent_after = Instant::now() + silence_limit;
                if let Ok(fb) = fb {
                    let (fraction, text) = A::progress(&fb);
                    driver.feedback(fraction, text);
                }
            }
            () = driver.cancelled(), if give_up.is_none() => {
                give_up = Some(Instant::now() + inner.config.cancel_timeout);
                // Bounded by the cancel timeout too, so that an unanswered cancel still ends the goal within it.
                cancel_one(p, goal_id, inner.config.cancel_timeout).await;
            }
            () = stall => {
                // Named by its node (`/gait_planner (cancel)`), as operators have read it.
                break Err(RobotError::Unavailable {
                    service: format!("{} (cancel)", p.node),
                    timeout_s: inner.config.cancel_timeout.as_secs_f64(),
                });
            }
        }
    };
    debug!(action = p.name, outcome = ?outcome, "goal ended");
    driver.finish(outcome);
    if cancel_after {
        // Moot once the planner beats as a new process, which knows nothing of the goal: waiting on for the dead
        // one's answer would only hold up the next goal, which is sent after this cancel.
        let planner = started_with.iter().find(|(node, _)| node == p.node).cloned();
        let restarted = async {
            let Some((node, incarnation)) = planner else { return std::future::pending().await };
            let gone = |peers: &Peers| matches!(peers.gone(&node, &incarnation, StdInstant::now()), Some(Gone::Restarted { .. }));
            if peers.wait_for(gone).await.is_err() {
                std::future::pending::<()>().await;
            }
        };
        tokio::select! {
            () = cancel_one(p, goal_id, Duration::from_secs(1)) => {}
            () = restarted => debug!(action = p.name, "cancel left: the planner restarted, its new process runs no goal"),
        }
    }
}

/// How long a goal that failed waits for the gateway's own heartbeat watch to name a node it depends on as lost:
/// two beats, far more than the watches of two nodes on one set of beats differ by.
const LOSS_AGREEMENT: Duration = Duration::from_millis(2 * heartbeat::PERIOD.as_millis() as u64);

/// The first node of `started_with` the gateway's heartbeat watch calls gone, as soon as it does.
async fn lost_soon(started_with: &[(String, String)], peers: &mut watch::Receiver<Peers>) -> RobotError {
    loop {
        if let Some(lost) = lost_dependency(started_with, &peers.borrow_and_update(), StdInstant::now()) {
            return lost;
        }
        if peers.changed().await.is_err() {
            return std::future::pending().await;
        }
    }
}

/// What a STOP that did not end within the cancel timeout names as not answering.
const STOP_NAME: &str = "robot stop";
/// How often a STOP looks whether the robot is still yet.
const STILL_POLL: Duration = Duration::from_millis(10);
/// How long a STOP waits for an action server's cancel service to be matched: a planner that is not running has
/// nothing to cancel, and must not delay the stop of the others.
const STOP_MATCH_WAIT: Duration = Duration::from_millis(300);
/// How long a STOP waits for one action server to answer its cancel: a server that died answers never, and the
/// stillness check that follows is what confirms the stop.
const STOP_CANCEL_WAIT: Duration = Duration::from_secs(1);
/// ...and one whose node has stopped beating: the cancel still goes out (a hung node may wake), but a dead
/// server's silence must not hold up the STOP's answer.
const STOP_CANCEL_WAIT_LOST: Duration = Duration::from_millis(50);

/// STOP on one action server: cancel everything it runs. The number of goals it started cancelling.
async fn stop_port<A: MotionAction>(inner: &Inner, p: &ActionPort<A>) -> usize
where
    A::Goal: Clone,
    A::Result: Clone,
{
    if timeout(STOP_MATCH_WAIT, matching::wait_for_service(p.client.cancel_client(), inner.node.node())).await.is_err() {
        debug!(action = p.name, "stop: no action server to cancel on");
        return 0;
    }
    let lost = inner.shared.peers.borrow().get(p.node).is_some_and(|peer| !peer.alive);
    match cancel_all(p, if lost { STOP_CANCEL_WAIT_LOST } else { STOP_CANCEL_WAIT }).await {
        Ok(n) => n,
        Err(_) if lost => {
            debug!(action = p.name, "stop: the cancel went to a node that stopped beating; not waited for");
            0
        }
        Err(error) => {
            warn!(action = p.name, error = ?error, "stop: the cancel of all goals was not answered");
            0
        }
    }
}

fn outcome_of<A: MotionAction>(
    planner: &str,
    ended: Result<(GoalStatusEnum, A::Result), ros2_client::service::CallServiceError<()>>,
) -> Result<Option<String>, RobotError> {
    let (status, result) = ended.map_err(|e| RobotError::Middleware {
        endpoint: planner.into(),
        step: "result request: ",
        source: MiddlewareError::new(e),
    })?;
    let summary = A::summary(&result);
    match status {
        GoalStatusEnum::Succeeded if summary.success => Ok(summary.completed),
        GoalStatusEnum::Canceled => Err(RobotError::Cancelled),
        other => Err(RobotError::Failed {
            planner: planner.into(),
            reason: if summary.reason.is_empty() { format!("the goal ended {other:?}") } else { summary.reason },
        }),
    }
}

impl RobotView for RosRobot {
    fn pose_estimate(&self) -> Option<PoseEstimate> {
        self.inner.shared.sensors().pose_estimate()
    }

    fn heading_rad(&self) -> Option<f64> {
        self.inner.shared.sensors().odom().map(|o| o.yaw_rad)
    }

    fn robot_time_ns(&self) -> Option<i64> {
        // 0: no /clock sample yet.
        Some(self.inner.clock.now_ns()).filter(|ns| *ns > 0)
    }

    fn sensor_labels(&self) -> Vec<String> {
        self.inner.shared.sensors().labels()
    }

    fn sensor_value(&self, label: &str) -> Option<String> {
        self.inner.shared.sensors().value(label)
    }
}

/// One service call, given up on at `deadline`.
async fn call<Req, Resp>(
    inner: &Inner,
    client: &tokio::sync::Mutex<Client<Req, Resp>>,
    service: &str,
    request: Req,
    deadline: Instant,
) -> Result<Resp, RobotError>
where
    Req: ros2_client::Message + 'static,
    Resp: ros2_client::Message + 'static,
{
    let client = timeout_at(deadline, client.lock()).await.map_err(|_| inner.unavailable(service))?;
    let node = service.rsplit_once('/').map_or(service, |(node, _)| node);
    if let Some(absent) = inner.not_running(node, service, matching::is_matched(&*client, inner.node.node())) {
        return Err(absent);
    }
    timeout_at(deadline, matching::wait_for_service(&*client, inner.node.node())).await.map_err(|_| inner.unavailable(service))?;
    match timeout_at(deadline, client.async_call_service(request)).await {
        Ok(Ok(response)) => Ok(response),
        Ok(Err(e)) => Err(RobotError::Middleware { endpoint: service.into(), step: "", source: MiddlewareError::new(e) }),
        Err(_) => Err(inner.unavailable(service)),
    }
}

impl RobotPort for RosRobot {
    fn start_motion(&self, goal: MotionGoal) -> impl Future<Output = Result<MotionHandle, RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let (tx, rx) = oneshot::channel();
            let action = ActionGoal::from_motion(&goal);
            let name = action.action_name();
            info!(command = goal.id.0, action = name, goal = ?action, "sending goal");
            // The goal runs in its own task, so a gateway that stops waiting cannot leave it half-sent.
            match action {
                ActionGoal::Walk(g) => tokio::spawn(run_goal::<WalkAction>(inner.clone(), |i| &i.walk, g, tx)),
                ActionGoal::Turn(g) => tokio::spawn(run_goal::<TurnAction>(inner.clone(), |i| &i.turn, g, tx)),
                ActionGoal::GoTo(g) => tokio::spawn(run_goal::<GoToAction>(inner.clone(), |i| &i.goto, g, tx)),
                ActionGoal::Grab(g) => tokio::spawn(run_goal::<GrabAction>(inner.clone(), |i| &i.grab, g, tx)),
                ActionGoal::Drop(g) => tokio::spawn(run_goal::<DropAction>(inner.clone(), |i| &i.drop, g, tx)),
                ActionGoal::MoveHead(g) => tokio::spawn(run_goal::<MoveHeadAction>(inner.clone(), |i| &i.head, g, tx)),
            };
            rx.await.unwrap_or_else(|_| Err(inner.unavailable(name)))
        }
    }

    fn grab_strategies(&self, object: ObjectId) -> impl Future<Output = Result<Vec<Strategy>, RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let request = ListGrabStrategiesRequest { object_id: object.as_str().to_owned() };
            let deadline = Instant::now() + inner.config.robot_timeout;
            let response = call(&inner, &inner.strategies, names::LIST_GRAB_STRATEGIES, request, deadline).await?;
            if response.success {
                // One score per strategy; a planner that sent fewer leaves the rest unknown.
                let scores = response.scores.iter().copied().map(Some).chain(std::iter::repeat(None));
                Ok(response.strategies.into_iter().zip(scores).map(|(name, score)| Strategy::new(name, score.unwrap_or(f64::NAN))).collect())
            } else {
                Err(RobotError::Rejected { planner: names::LIST_GRAB_STRATEGIES.into(), reason: response.reason })
            }
        }
    }

    fn drop_strategies(&self, object: ObjectId, target: DropTarget) -> impl Future<Output = Result<DropOffer, RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let mut request = ListDropStrategiesRequest { object_id: object.as_str().to_owned(), ..Default::default() };
            match target {
                // Scenario frame = odom frame: the point passes unchanged.
                DropTarget::At { x_m, y_m } => {
                    request.use_place_position = true;
                    request.place_position = Point { x: x_m, y: y_m, z: 0.0 };
                }
                DropTarget::On(support) => request.place_on_object = support.as_str().to_owned(),
            }
            let deadline = Instant::now() + inner.config.robot_timeout;
            let response = call(&inner, &inner.drop_strategies, names::LIST_DROP_STRATEGIES, request, deadline).await?;
            if !response.success {
                return Err(RobotError::Rejected { planner: names::LIST_DROP_STRATEGIES.into(), reason: response.reason });
            }
            let p = &response.place_position;
            let place = [p.x, p.y, p.z];
            if response.walk_first {
                return Ok(DropOffer::WalkFirst { stand: [response.stand_position.x, response.stand_position.y], place });
            }
            let scores = response.scores.iter().copied().map(Some).chain(std::iter::repeat(None));
            let strategies =
                response.strategies.into_iter().zip(scores).map(|(name, score)| Strategy::new(name, score.unwrap_or(f64::NAN))).collect();
            Ok(DropOffer::Here { strategies, place })
        }
    }

    fn get_param(&self, target: ParamTarget) -> impl Future<Output = Result<ParamValue, RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let clients = inner.params.get(&target.node).ok_or_else(|| RobotError::ParamRefused {
                node: target.node.clone(),
                parameter: target.parameter.clone(),
                reason: "the gateway has no parameter client for this node".into(),
            })?;
            let deadline = Instant::now() + inner.config.robot_timeout;
            let service = format!("{}/get_parameters", target.node);
            let request = GetParametersRequest { names: vec![target.parameter.clone()] };
            let response = call(&inner, &clients.get, &service, request, deadline).await?;
            params::get_response(&target, response.values)
        }
    }

    fn set_param(&self, target: ParamTarget, value: ParamValue) -> impl Future<Output = Result<(), RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let clients = inner.params.get(&target.node).ok_or_else(|| RobotError::ParamRefused {
                node: target.node.clone(),
                parameter: target.parameter.clone(),
                reason: "the gateway has no parameter client for this node".into(),
            })?;
            // One limit for the write and the read that may follow it.
            let deadline = Instant::now() + inner.config.robot_timeout;
            let service = format!("{}/set_parameters", target.node);
            let request = SetParametersRequest { parameter: params::set_request(&target, &value) };
            let response = call(&inner, &clients.set, &service, request, deadline).await?;
            if response.results.first().is_some_and(|r| r.successful) {
                info!(node = %target.node, parameter = %target.parameter, %value, "parameter set");
                return Ok(());
            }
            // Refused: read the current value to tell a type the name map has wrong from a value the node refuses.
            let service = format!("{}/get_parameters", target.node);
            let request = GetParametersRequest { names: vec![target.parameter.clone()] };
            let current = call(&inner, &clients.get, &service, request, deadline)
                .await
                .ok()
                .and_then(|r| r.values.into_iter().next())
                .map(ros2_client::ParameterValue::from);
            params::set_response(&target, &value, &response.results, current.as_ref())
        }
    }

    fn stop_all(&self) -> impl Future<Output = Result<(), RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let asked = StdInstant::now();
            let deadline = Instant::now() + inner.config.cancel_timeout;
            let unanswered =
                || RobotError::Unavailable { service: STOP_NAME.into(), timeout_s: inner.config.cancel_timeout.as_secs_f64() };
            // Every action server at once: a STOP must not wait for one that is gone before telling the next.
            let cancels = async {
                tokio::join!(
                    stop_port(&inner, &inner.walk),
                    stop_port(&inner, &inner.turn),
                    stop_port(&inner, &inner.goto),
                    stop_port(&inner, &inner.grab),
                    stop_port(&inner, &inner.drop),
                    stop_port(&inner, &inner.head),
                )
            };
            let (walk, turn, goto, grab, drop, head) = timeout_at(deadline, cancels).await.map_err(|_| unanswered())?;
            let cancelling = walk + turn + goto + grab + drop + head;
            info!(goals = cancelling, "stop: every goal cancelled; waiting for the robot to be still");
            loop {
                let now = StdInstant::now();
                let verdict = inner.shared.stillness().verdict(now, asked);
                match verdict {
                    Verdict::Still => {
                        info!(after_s = now.duration_since(asked).as_secs_f64(), "stop: the robot is still");
                        return Ok(());
                    }
                    // The stream may be starting up, or the simulator restarting: give it the heartbeat's loss
                    // time from the request before saying nobody can tell.
                    Verdict::NoData if now.duration_since(asked) >= inner.config.lost_after => {
                        let reason = format!("no {} for {:.1} s", names::JOINT_STATES, inner.config.lost_after.as_secs_f64());
                        return Err(RobotError::NotStill { reason });
                    }
                    Verdict::Moving { fastest_rad_s } if Instant::now() >= deadline => {
                        let reason = format!(
                            "a joint still moves at {fastest_rad_s:.3} rad/s {:.1} s after the stop",
                            inner.config.cancel_timeout.as_secs_f64()
                        );
                        return Err(RobotError::NotStill { reason });
                    }
                    // No sample yet, and the heartbeat's loss time is longer than the stop may take.
                    Verdict::NoData if Instant::now() >= deadline => return Err(unanswered()),
                    _ => tokio::time::sleep(STILL_POLL).await,
                }
            }
        }
    }

    fn set_pose(&self, fix: PoseEstimate) -> impl Future<Output = Result<(), RobotError>> + Send {
        let inner = self.inner.clone();
        async move {
            let odom = inner.shared.sensors().odom();
            // The operator gives a position only: the fix keeps the estimated heading.
            let (yaw, yaw_sigma) = odom.map_or((0.0, 0.0), |o| (o.yaw_rad, o.yaw_sigma_rad));
            let deadline = Instant::now() + inner.config.robot_timeout;
            let wait = matching::wait_for_subscription(&inner.initial_pose, inner.node.node());
            timeout_at(deadline, wait)
                .await
                .map_err(|_| inner.unavailable(format!("{} (nobody subscribes)", names::INITIAL_POSE)))?;
            let msg = PoseWithCovarianceStamped {
                header: Header { stamp: super::dialogue::ros_time(SystemTime::now()), frame_id: names::ODOM_FRAME.into() },
                pose: PoseWithCovariance {
                    pose: Pose { position: Point { x: fix.x_m, y: fix.y_m, z: 0.0 }, orientation: Quaternion::from_yaw(yaw) },
                    covariance: fix_covariance(fix.confidence, yaw_sigma),
                },
            };
            match timeout_at(deadline, inner.initial_pose.async_publish(msg)).await {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    let source = MiddlewareError::new(e);
                    return Err(RobotError::Middleware { endpoint: names::INITIAL_POSE.into(), step: "", source });
                }
                Err(_) => return Err(inner.unavailable(names::INITIAL_POSE)),
            }
            info!(x = fix.x_m, y = fix.y_m, confidence = fix.confidence, "position fix published");
            Ok(())
        }
    }

    fn events(&self) -> broadcast::Receiver<RobotEvent> {
        self.inner.shared.events.subscribe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_action_servers_request_readers_are_on_its_dds_request_topics() {
        assert_eq!(action_request_topic("/gait_planner/walk", "send_goal"), "rq/gait_planner/walk/_action/send_goalRequest");
        assert_eq!(action_request_topic("/arm_planner/grab/", "get_result"), "rq/arm_planner/grab/_action/get_resultRequest");
    }

    #[test]
    fn a_motion_depends_on_the_incarnations_it_started_with() {
        let t0 = StdInstant::now();
        let up = |node: &str, incarnation: &str| Liveness::Up { node: node.into(), incarnation: incarnation.into(), pid: 9, restarted: false };
        let started = vec![("/gait_planner".to_owned(), "a".to_owned()), ("/joint_state_sim".to_owned(), "s".to_owned())];
        let mut peers = Peers::new();
        peers.apply(&up("/gait_planner", "a"), t0);
        peers.apply(&up("/joint_state_sim", "s"), t0);
        assert_eq!(lost_dependency(&started, &peers, t0), None);
        // The simulator silent for 0.6 s: the motion is lost, naming it.
        let silent = Duration::from_millis(600);
        peers.apply(&Liveness::Lost { node: "/joint_state_sim".into(), incarnation: "s".into(), pid: 9, silent }, t0 + silent);
        let lost = lost_dependency(&started, &peers, t0 + silent);
        assert!(matches!(&lost, Some(RobotError::Lost { node, silent_s }) if node == "/joint_state_sim" && (*silent_s - 0.6).abs() < 1e-9));
        // A planner restarted so fast that it was never called lost: its new process knows nothing of the goal.
        peers.apply(&up("/joint_state_sim", "s"), t0);
        peers.apply(&up("/gait_planner", "b"), t0);
        assert!(matches!(lost_dependency(&started, &peers, t0), Some(RobotError::Restarted { node, pid: 9 }) if node == "/gait_planner"));
        // A node the motion did not start with (it did not beat then) is not waited on.
        assert_eq!(lost_dependency(&[], &peers, t0), None);
    }

    #[tokio::test(start_paused = true)]
    async fn a_loss_the_gateway_sees_a_beat_after_the_planner_is_still_named_as_the_loss() {
        let up = Liveness::Up { node: "/joint_state_sim".into(), incarnation: "s".into(), pid: 9, restarted: false };
        let started = vec![("/joint_state_sim".to_owned(), "s".to_owned())];
        let (tx, mut rx) = watch::channel(Peers::new());
        tx.send_modify(|p| p.apply(&up, StdInstant::now()));
        // Still beating: nothing to name within the agreement window.
        assert!(timeout(LOSS_AGREEMENT, lost_soon(&started, &mut rx)).await.is_err());
        // Called lost 50 ms after the planner's failure came in: the loss is what the goal ends with.
        let lost = Liveness::Lost { node: "/joint_state_sim".into(), incarnation: "s".into(), pid: 9, silent: LOSS_AGREEMENT * 4 };
        let watcher = tokio::spawn(async move { timeout(LOSS_AGREEMENT, lost_soon(&started, &mut rx)).await });
        tokio::time::sleep(Duration::from_millis(50)).await;
        tx.send_modify(|p| p.apply(&lost, StdInstant::now()));
        let named = watcher.await.unwrap();
        assert!(matches!(named, Ok(RobotError::Lost { ref node, .. }) if node == "/joint_state_sim"), "{named:?}");
    }
}
