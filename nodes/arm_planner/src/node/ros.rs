//! The node's ROS edge: topics, the service and the three action servers, named once, and the loops that feed
//! the shared state from the subscriptions and hand each goal to its handler.
use std::collections::BTreeMap;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use hoap3_kinematics::Robot;
use nalgebra::Point3;
use rcp_common::clock::Clock;
use rcp_common::heartbeat::{self, LivenessTracker};
use rcp_common::{qos, CommonError, RosNode, RosNodeBuilder, Scenario, Shutdown};
use rcp_msgs::geometry_msgs::PoseStamped;
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{
    DropAction, GrabAction, HeldObjects, ListDropStrategiesService, ListGrabStrategiesRequest, ListGrabStrategiesService,
    MoveHeadAction, ObjectDetections, TrajectoryStatus,
};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::tf2_msgs::TFMessage;
use rcp_msgs::trajectory_msgs::JointTrajectory as RosTrajectory;
use rcp_msgs::RosAction;
use ros2_client::action::{ActionServerQosPolicies, GoalEndStatus, GoalId};
use ros2_client::qos::QosProfile;
use ros2_client::{AsyncActionServer, Message, Name, Subscription};
use tokio::sync::{mpsc, watch};

use crate::node::goals;
use crate::node::params::ArmPlannerParams;
use crate::node::state::Shared;
use crate::hoap3::Side;
use crate::node::world::{isometry, Catalogue};

/// The ROS node name.
pub const NODE_NAME: &str = "arm_planner";

const JOINT_STATES: &str = "/joint_states";
const ODOM: &str = "/odom";
const DETECTIONS: &str = "/detections";
const JOINT_TRAJECTORY: &str = "/joint_trajectory";
const TRAJECTORY_STATUS: &str = "/joint_trajectory_status";
const OBJECT_POSES: &str = "/sim/object_poses";
const GROUND_TRUTH: &str = "/sim/ground_truth";
const NAMESPACE: &str = "/arm_planner";
const GRAB: &str = "grab";
const DROP: &str = "drop";
const MOVE_HEAD: &str = "move_head";
const LIST_STRATEGIES: &str = "list_grab_strategies";
const LIST_DROP_STRATEGIES: &str = "list_drop_strategies";
const HELD_OBJECTS: &str = "/arm_planner/held_objects";
/// A finished goal's result waits this long for the client to ask for it.
const RESULT_TIMEOUT: Duration = Duration::from_secs(60);

/// Services and action services: reliable and volatile, ROS 2's service default. A transient-local request
/// reader matches no volatile client writer (DDS refuses a reader asking more durability than the writer
/// offers), so the gateway's and rclpy's default clients would never reach the server.
fn service_qos() -> QosProfile {
    qos::reliable(10)
}

fn action_qos() -> ActionServerQosPolicies {
    ActionServerQosPolicies {
        goal_service: service_qos(),
        result_service: service_qos(),
        cancel_service: service_qos(),
        feedback_publisher: qos::reliable(10),
        status_publisher: qos::latched(),
    }
}

/// Why the node could not run.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Node plumbing.
    #[error(transparent)]
    Common(#[from] CommonError),
    /// The URDF.
    #[error("robot model: {0}")]
    Model(#[from] hoap3_kinematics::ModelError),
    /// The URDF file.
    #[error("cannot read URDF {path}: {source}")]
    Urdf {
        /// File.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The arm chains.
    #[error("arm model: {0}")]
    Arms(#[from] crate::hoap3::BindError),
    /// An endpoint.
    #[error("cannot create {what}: {reason}")]
    Create {
        /// Endpoint.
        what: String,
        /// Cause.
        reason: String,
    },
}

fn create_err(what: &str) -> impl FnOnce(ros2_client::CreateError) -> NodeError + '_ {
    move |e| NodeError::Create { what: what.to_owned(), reason: format!("{e:?}") }
}

/// What the node needs to run.
#[derive(Debug, Clone)]
pub struct ArmNodeConfig {
    /// The scenario (object models).
    pub scenario: Scenario,
    /// How to bring the node up.
    pub node: RosNodeBuilder,
}

fn load_robot(path: &str) -> Result<Robot, NodeError> {
    if path.is_empty() {
        return Ok(Robot::hoap3()?);
    }
    let text = std::fs::read_to_string(path).map_err(|source| NodeError::Urdf { path: path.into(), source })?;
    Ok(Robot::from_urdf_str_named(&text, path)?)
}

/// Runs `/arm_planner` until `shutdown`, then leaves the ROS graph.
///
/// # Errors
/// When the node, its model or an endpoint cannot be created.
pub async fn run(config: ArmNodeConfig, shutdown: Shutdown) -> Result<(), NodeError> {
    let (mut node, params) = config.node.build::<ArmPlannerParams>()?;
    let p = params.current();
    let robot = load_robot(&p.urdf_path)?;
    // Fail at start, not at the first request, when the model and the gripper settings disagree.
    let arms = crate::hoap3::Hoap3Arms::from_robot(&robot, 0.0)?;
    for side in crate::hoap3::Side::BOTH {
        if let Err(e) = p.grasp.validate_for(arms.arm(side)) {
            return Err(CommonError::from(rcp_common::ParamError::Invalid { name: format!("grasp.{}", e.field), reason: e.to_string() }).into());
        }
    }
    let clock = Clock::for_node(&mut node)?;
    let trajectories = node.publisher::<RosTrajectory>(JOINT_TRAJECTORY, &qos::reliable(20))?;
    let shared = Arc::new(Shared::new(params, robot, Catalogue::from_scenario(&config.scenario), clock, trajectories, shutdown.clone()));

    let mut tasks = Vec::new();
    // Latest-value telemetry, best effort (see the gait planner: a dead reliable reader stalls the publisher).
    tasks.push(subscribe(&mut node, JOINT_STATES, qos::sensor(10), &shutdown, {
        let s = Arc::clone(&shared);
        move |m: JointState| s.update(|st| st.joints.update(&m.name, &m.position))
    })?);
    tasks.push(subscribe(&mut node, ODOM, qos::sensor(10), &shutdown, {
        let s = Arc::clone(&shared);
        move |m: Odometry| {
            let pose = &m.pose.pose;
            let iso = isometry(
                [pose.position.x, pose.position.y, pose.position.z],
                [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w],
            );
            s.update(|st| st.odom = Some(iso));
        }
    })?);
    tasks.push(subscribe(&mut node, DETECTIONS, qos::reliable(10), &shutdown, {
        let s = Arc::clone(&shared);
        move |m: ObjectDetections| {
            let now = s.clock.now_ns();
            s.update(|st| {
                for d in m.detections.iter().filter(|d| d.visible) {
                    st.memory.detected(&d.object_id, Point3::new(d.position.x, d.position.y, d.position.z), now);
                }
            });
        }
    })?);
    {
        let sub = node.subscription::<TrajectoryStatus>(TRAJECTORY_STATUS, &qos::reliable(50))?;
        let s = Arc::clone(&shared);
        tasks.push(tokio::spawn(rcp_common::read::with_info(sub, TRAJECTORY_STATUS, shutdown.clone(), move |m, info| {
            // The executor is named before the status is passed on, so a motion that reads the status finds it.
            s.answered_by(&heartbeat::incarnation_of_writer(info.publisher_gid()));
            // No running motion means no receiver: nothing to tell.
            let _ = s.status_tx.send(m);
        })));
    }
    {
        let beats = node.subscription(heartbeat::TOPIC, &heartbeat::qos())?;
        let s = Arc::clone(&shared);
        let until = shutdown.clone();
        let until = async move { until.wait().await };
        tasks.push(tokio::spawn(heartbeat::watch(beats, LivenessTracker::new(heartbeat::LOST_AFTER), until, move |change, now| {
            s.peers.send_modify(|p| p.apply(&change, now))
        })));
    }
    if p.use_sim_truth {
        tasks.push(subscribe(&mut node, OBJECT_POSES, qos::sensor(10), &shutdown, {
            let s = Arc::clone(&shared);
            move |m: TFMessage| {
                s.update(|st| {
                    for t in &m.transforms {
                        let (v, r) = (&t.transform.translation, &t.transform.rotation);
                        st.truth_objects.insert(t.child_frame_id.clone(), isometry([v.x, v.y, v.z], [r.x, r.y, r.z, r.w]));
                    }
                });
            }
        })?);
        tasks.push(subscribe(&mut node, GROUND_TRUTH, qos::sensor(10), &shutdown, {
            let s = Arc::clone(&shared);
            move |m: PoseStamped| {
                let (v, r) = (&m.pose.position, &m.pose.orientation);
                let iso = isometry([v.x, v.y, v.z], [r.x, r.y, r.z, r.w]);
                s.update(|st| st.truth_base = Some(iso));
            }
        })?);
    }

    let rn = node.node_mut();
    let name = |base: &str| Name::new(NAMESPACE, base).map_err(|e| NodeError::Create { what: base.into(), reason: format!("{e:?}") });
    let grab = AsyncActionServer::new(
        rcp_msgs::ros::create_action_server::<GrabAction>(rn, &name(GRAB)?, action_qos()).map_err(create_err("grab action"))?,
    );
    let drop = AsyncActionServer::new(
        rcp_msgs::ros::create_action_server::<DropAction>(rn, &name(DROP)?, action_qos()).map_err(create_err("drop action"))?,
    );
    let head = AsyncActionServer::new(
        rcp_msgs::ros::create_action_server::<MoveHeadAction>(rn, &name(MOVE_HEAD)?, action_qos())
            .map_err(create_err("move_head action"))?,
    );
    let strategies = rcp_msgs::ros::create_server::<ListGrabStrategiesService>(rn, &name(LIST_STRATEGIES)?, service_qos(), service_qos())
        .map_err(create_err("list_grab_strategies service"))?;
    let drop_strategies = rcp_msgs::ros::create_server::<ListDropStrategiesService>(
        rn,
        &name(LIST_DROP_STRATEGIES)?,
        service_qos(),
        service_qos(),
    )
    .map_err(create_err("list_drop_strategies service"))?;

    tasks.extend(serve_action::<GrabAction, _, _>(Arc::new(grab), &shared, GRAB, goals::grab));
    tasks.extend(serve_action::<DropAction, _, _>(Arc::new(drop), &shared, DROP, goals::drop_object));
    tasks.extend(serve_action::<MoveHeadAction, _, _>(Arc::new(head), &shared, MOVE_HEAD, goals::move_head));
    tasks.push(serve_service(strategies, &shared, &shutdown, LIST_STRATEGIES, |s, r: ListGrabStrategiesRequest| {
        goals::list(s, r.object_id)
    }));
    tasks.push(serve_service(drop_strategies, &shared, &shutdown, LIST_DROP_STRATEGIES, goals::list_drops));
    // What the hands hold, on every change: the gait planner leaves those objects out of the ones it walks around.
    let held_pub = node.publisher::<HeldObjects>(HELD_OBJECTS, &qos::latched())?;
    tasks.push(tokio::spawn({
        let s = Arc::clone(&shared);
        let stop = shutdown.clone();
        let mut held = shared.held.subscribe();
        async move {
            loop {
                let now: Vec<(String, Side)> = held.borrow_and_update().clone();
                let msg = HeldObjects {
                    stamp: s.clock.now(),
                    object_ids: now.iter().map(|(id, _)| id.clone()).collect(),
                    hands: now.iter().map(|(_, side)| side.as_str().to_owned()).collect(),
                };
                if let Err(e) = held_pub.async_publish(msg).await {
                    tracing::warn!(topic = HELD_OBJECTS, error = ?e, "not published");
                }
                tokio::select! {
                    () = stop.wait() => break,
                    r = held.changed() => if r.is_err() { break },
                }
            }
        }
    }));
    tracing::info!(
        namespace = NAMESPACE,
        "arm planner serving grab, drop, move_head, list_grab_strategies and list_drop_strategies"
    );

    shutdown.wait().await;
    for t in &tasks {
        t.abort();
    }
    for t in tasks {
        let _ = t.await;
    }
    drop_node(node, shared).await;
    Ok(())
}

async fn drop_node(node: RosNode, shared: Arc<Shared>) {
    // Endpoints owned by the shared state go before the node, so DDS sees them leave.
    drop(shared);
    node.shutdown().await;
}

/// Feeds every message of `topic` to `on_message` until shutdown.
fn subscribe<T: rcp_msgs::RosMessage + 'static + Send>(
    node: &mut RosNode,
    topic: &'static str,
    qos: QosProfile,
    shutdown: &Shutdown,
    on_message: impl FnMut(T) + Send + 'static,
) -> Result<tokio::task::JoinHandle<()>, NodeError>
where
    Subscription<T>: Send,
{
    let sub = node.subscription::<T>(topic, &qos)?;
    Ok(tokio::spawn(rcp_common::read::until_shutdown(sub, topic, shutdown.clone(), on_message)))
}

/// Answers the requests of one service with `handler`, one at a time, until shutdown.
fn serve_service<Q, R, H, Fut>(
    server: ros2_client::Server<Q, R>,
    shared: &Arc<Shared>,
    shutdown: &Shutdown,
    service: &'static str,
    handler: H,
) -> tokio::task::JoinHandle<()>
where
    Q: Message + Send + Sync + 'static,
    R: Message + Send + Sync + 'static,
    H: Fn(Arc<Shared>, Q) -> Fut + Send + 'static,
    Fut: Future<Output = R> + Send,
    ros2_client::Server<Q, R>: Send,
{
    let s = Arc::clone(shared);
    let stop = shutdown.clone();
    tokio::spawn(async move {
        loop {
            let (id, request) = tokio::select! {
                () = stop.wait() => break,
                r = server.async_receive_request() => match r {
                    Ok(x) => x,
                    Err(e) => { tracing::warn!(service, error = ?e, "bad request"); continue; }
                },
            };
            let response = handler(Arc::clone(&s), request).await;
            if let Err(e) = server.async_send_response(id, response).await {
                tracing::warn!(service, error = ?e, "response not sent");
            }
        }
    })
}

type Server<A> = AsyncActionServer<<A as RosAction>::Goal, <A as RosAction>::Result, <A as RosAction>::Feedback>;
type CancelRegistry = Arc<Mutex<BTreeMap<GoalId, watch::Sender<bool>>>>;

fn registry_lock(r: &CancelRegistry) -> std::sync::MutexGuard<'_, BTreeMap<GoalId, watch::Sender<bool>>> {
    r.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Serves one action: every goal is accepted (a refusal is an aborted goal with its reason in the result, which
/// a plain goal rejection could not carry) and run by `handler` on its own task; cancels reach it by a watch.
fn serve_action<A, H, Fut>(
    server: Arc<Server<A>>,
    shared: &Arc<Shared>,
    action: &'static str,
    handler: H,
) -> Vec<tokio::task::JoinHandle<()>>
where
    A: RosAction,
    A::Goal: Message + Clone + Send + Sync + std::fmt::Debug + 'static,
    A::Result: Message + Clone + Send + Sync + 'static,
    A::Feedback: Message + Send + Sync + 'static,
    H: Fn(Arc<Shared>, A::Goal, watch::Receiver<bool>, mpsc::Sender<A::Feedback>) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = (GoalEndStatus, A::Result)> + Send + 'static,
    Server<A>: Send + Sync,
{
    let registry: CancelRegistry = Arc::default();
    let goals_task = tokio::spawn({
        let server = Arc::clone(&server);
        let shared = Arc::clone(shared);
        let registry = Arc::clone(&registry);
        let stop = shared.shutdown.clone();
        let handler = Arc::new(handler);
        async move {
            loop {
                let new = tokio::select! {
                    () = stop.wait() => break,
                    g = server.receive_new_goal() => g,
                };
                let handle = match new {
                    Ok(h) => h,
                    Err(e) => {
                        tracing::warn!(action, error = ?e, "bad goal request");
                        continue;
                    }
                };
                let Some(goal) = server.get_new_goal(handle.clone()) else { continue };
                let goal_id = handle.goal_id();
                let accepted = match server.accept_goal(handle).await {
                    Ok(a) => a,
                    Err(e) => {
                        tracing::warn!(action, error = ?e, "goal not accepted");
                        continue;
                    }
                };
                let executing = match server.start_executing_goal(accepted).await {
                    Ok(x) => x,
                    Err(e) => {
                        tracing::warn!(action, error = ?e, "goal not started");
                        continue;
                    }
                };
                tracing::info!(action, goal = ?goal, "goal accepted");
                let (cancel_tx, cancel_rx) = watch::channel(false);
                registry_lock(&registry).insert(goal_id, cancel_tx);
                let (fb_tx, mut fb_rx) = mpsc::channel::<A::Feedback>(16);
                let feedback_task = tokio::spawn({
                    let server = Arc::clone(&server);
                    let h = executing.clone();
                    async move {
                        while let Some(f) = fb_rx.recv().await {
                            if let Err(e) = server.publish_feedback(h.clone(), f).await {
                                tracing::debug!(action, error = ?e, "feedback not published");
                            }
                        }
                    }
                });
                let run = handler(Arc::clone(&shared), goal, cancel_rx, fb_tx);
                let server = Arc::clone(&server);
                let registry = Arc::clone(&registry);
                tokio::spawn(async move {
                    let (status, result) = run.await;
                    // The handler dropped its feedback sender: the forwarder drains and ends before the result.
                    let _ = feedback_task.await;
                    registry_lock(&registry).remove(&goal_id);
                    tracing::info!(action, status = ?status, "goal finished");
                    match tokio::time::timeout(RESULT_TIMEOUT, server.send_result_response(executing, status, result)).await {
                        Ok(Ok(())) => {}
                        Ok(Err(e)) => tracing::warn!(action, error = ?e, "result not sent"),
                        Err(_) => tracing::warn!(action, "no client asked for the result"),
                    }
                });
            }
        }
    });
    let cancel_task = tokio::spawn({
        let stop = shared.shutdown.clone();
        async move {
            loop {
                let request = tokio::select! {
                    () = stop.wait() => break,
                    c = server.receive_cancel_request() => c,
                };
                let handle = match request {
                    Ok(h) => h,
                    Err(e) => {
                        tracing::warn!(action, error = ?e, "bad cancel request");
                        continue;
                    }
                };
                let ours: Vec<GoalId> = {
                    let reg = registry_lock(&registry);
                    handle.goals().filter(|g| reg.contains_key(g)).collect()
                };
                if let Err(e) = server.respond_to_cancel_requests(&handle, ours.iter().copied()).await {
                    tracing::warn!(action, error = ?e, "cancel response not sent");
                }
                let reg = registry_lock(&registry);
                for g in &ours {
                    if let Some(tx) = reg.get(g) {
                        tx.send_replace(true);
                    }
                }
                tracing::info!(action, goals = ours.len(), "cancel requested");
            }
        }
    });
    vec![goals_task, cancel_task]
}
