//! The ROS edge of `/gait_planner`: the walk, turn and GOTO action servers, the robot's state from
//! `/joint_states`, `/odom` and `/detections`, and the streaming of plans on `/joint_trajectory`.
//!
//! One motion at a time. A goal is checked and planned whole (every primitive, every sample)
//! before it is accepted for motion; a goal that cannot be planned is accepted and at once
//! aborted with the reason in its result, so the gateway can pass the reason on; a goal that
//! arrives while a motion runs is rejected (the gateway queues). The running motion follows the
//! plan's time on the node's clock (`/clock` with `use_sim_time`), and its end is confirmed by
//! the measured joints.
//!
//! Timing. The robot starts a trajectory when it receives it, not at its stamp (a stamp in the
//! past is "now"), and joins it from where its joints are. So a plan sent while the robot stands
//! starts at its second sample, and the time the robot acknowledged it (the stamp of the
//! `ACCEPTED` status) anchors the plan's timeline on the node clock. A trajectory sent while the
//! robot moves (a chunk of a long plan, a cancel's continuation) begins `stream_lead_s` ahead of
//! the plan time it is sent at: the robot closes that short gap at about the plan's own speed,
//! whatever the delivery delay.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use futures::StreamExt;
use hoap3_kinematics::Robot;
use rcp_common::clock::{time_from_ns, Clock};
use rcp_common::ros2_client::action::GoalEndStatus;
use rcp_common::ros2_client::action_msgs::GoalId;
use rcp_common::ros2_client::{AsyncActionServer, Publisher};
use rcp_common::{qos, CommonError, ParamHandle, RosNode, RosNodeBuilder, Scenario, Shutdown};
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{
    GoToAction, GoToFeedback, GoToGoal, GoToResult, ObjectDetections, TrajectoryStatus, TurnAction, TurnFeedback,
    TurnGoal, TurnResult, WalkAction, WalkFeedback, WalkGoal, WalkResult,
};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::trajectory_msgs::JointTrajectory;
use rcp_msgs::RosAction;
use tokio::sync::{broadcast, mpsc, watch};

use crate::convert::{self, Window};
use crate::geometry::Pose2;
use crate::joints::JointVector;
use crate::knowledge::Knowledge;
use crate::node_params::GaitNodeParams;
use crate::plan::{GaitPlanner, Plan, StartState, Support};
use crate::request::{self, range_and_bearing, Request, RequestError, Route};
use crate::robot_model::{self, RobotModelError};
use crate::session::{body_from_pelvis, Session, Tick};
use crate::topics;
use crate::PlanError;

/// The ROS node name.
pub const NODE_NAME: &str = "gait_planner";

/// Progress is checked this often (node clock).
const TICK: Duration = Duration::from_millis(20);
/// Feedback goes out at least this often while steps are not changing (node clock).
const FEEDBACK_PERIOD_S: f64 = 0.25;
/// A node clock that has not moved for this long (wall time) means the robot's clock stopped.
const CLOCK_STALL: Duration = Duration::from_secs(5);
/// Largest delivery delay believed (robot clock); more means the clocks differ.
const MAX_DELAY_S: f64 = 0.5;
/// How long a finished goal waits for its client to ask for the result.
const RESULT_TIMEOUT: Duration = Duration::from_secs(60);

/// Why the node could not start.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error("robot model: {0}")]
    Model(#[from] hoap3_kinematics::ModelError),
    #[error("gait planner: {0}")]
    Planner(#[from] RobotModelError),
    #[error("cannot create {what}: {reason}")]
    Create { what: String, reason: String },
}

/// What the node needs to run.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    pub scenario: Scenario,
    pub node: RosNodeBuilder,
}

/// Why a goal is refused, or a motion ended without reaching its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalFailure {
    #[error("no /joint_states from the robot in the last {max_age_s} s")]
    NoJointStates { max_age_s: f64 },
    #[error("no /odom estimate from the robot yet")]
    NoOdometry,
    #[error("no time on /clock yet (the node runs on simulated time)")]
    NoClock,
    #[error(transparent)]
    JointState(#[from] convert::JointStateError),
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error("plan refused: {0}")]
    Plan(#[from] PlanError),
    #[error("planner parameters: {0}")]
    Planner(String),
    #[error("the robot rejected trajectory {id}: {reason}")]
    TrajectoryRejected { id: String, reason: String },
    #[error("the robot rejected the stop continuation {id} ({reason}); the joints were held where they were")]
    StopRefused { id: String, reason: String },
    #[error("trajectory {id} was replaced by another controller's trajectory ({reason})")]
    Preempted { id: String, reason: String },
    #[error("the robot did not acknowledge trajectory {id} within {timeout_s} s on /joint_trajectory_status")]
    NoAcknowledgement { id: String, timeout_s: f64 },
    #[error("the robot did not settle at the planned posture: {joint} is {error_rad:.4} rad away after {timeout_s} s")]
    NotSettled { joint: &'static str, error_rad: f64, timeout_s: f64 },
    #[error("the robot's clock stopped (no /clock progress for {stall_s} s)")]
    ClockStopped { stall_s: f64 },
    #[error("the node is shutting down")]
    ShuttingDown,
}

/// Progress of a motion, for feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub steps_done: usize,
    pub steps_total: usize,
    /// GOTO only: from the estimated body pose to the route's end.
    pub distance_remaining_m: f64,
}

/// How a motion ended, for the result.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub success: bool,
    pub cancelled: bool,
    pub reason: String,
    /// `base_link` in `odom` from the latest `/odom` at the end.
    pub pose: Pose2,
    /// GOTO only: from the estimated body pose (between the feet) to the target.
    pub distance_to_target_m: f64,
}

/// How long a hold of the measured posture takes to reach it: a few simulator ticks, so the move back to where the
/// joints were a moment ago stays far below their speed limits.
const HOLD_S: f64 = 0.1;

/// The last joint state and when it arrived (wall clock).
#[derive(Debug, Clone, Copy)]
struct Measured {
    q: JointVector,
    at: Instant,
}

struct Active {
    goal: GoalId,
    cancel: watch::Sender<bool>,
}

struct Shared {
    clock: Clock,
    params: ParamHandle<GaitNodeParams>,
    robot: Robot,
    planner: Mutex<GaitPlanner>,
    joints: watch::Receiver<Option<Measured>>,
    odom: watch::Receiver<Option<Pose2>>,
    knowledge: Mutex<Knowledge>,
    status: broadcast::Sender<TrajectoryStatus>,
    trajectories: Publisher<JointTrajectory>,
    active: Mutex<Option<Active>>,
    shutdown: Shutdown,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned lock only means a panic elsewhere mid-update of plain data.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The single motion slot, held by the goal that moves the robot; dropping it frees the slot.
struct Claim {
    shared: Arc<Shared>,
    goal: GoalId,
}

impl Drop for Claim {
    fn drop(&mut self) {
        let mut active = lock(&self.shared.active);
        if active.as_ref().is_some_and(|a| a.goal == self.goal) {
            *active = None;
        }
    }
}

impl Shared {
    fn now_s(&self) -> f64 {
        self.clock.now_ns() as f64 * 1e-9
    }

    fn claim(self: &Arc<Self>, goal: GoalId) -> Option<(Claim, watch::Receiver<bool>)> {
        let mut active = lock(&self.active);
        if active.is_some() {
            return None;
        }
        let (tx, rx) = watch::channel(false);
        *active = Some(Active { goal, cancel: tx });
        Some((Claim { shared: self.clone(), goal }, rx))
    }

    /// Asks the running motion to stop, if it is `goal`'s.
    fn request_cancel(&self, goal: &GoalId) -> bool {
        let active = lock(&self.active);
        match active.as_ref() {
            Some(a) if &a.goal == goal => {
                a.cancel.send_replace(true);
                true
            }
            _ => false,
        }
    }

    fn measured(&self) -> Result<JointVector, GoalFailure> {
        let max_age_s = self.params.current().stream.joint_state_max_age_s;
        match *self.joints.borrow() {
            Some(m) if m.at.elapsed().as_secs_f64() <= max_age_s => Ok(m.q),
            _ => Err(GoalFailure::NoJointStates { max_age_s }),
        }
    }

    fn pelvis_pose(&self) -> Result<Pose2, GoalFailure> {
        (*self.odom.borrow()).ok_or(GoalFailure::NoOdometry)
    }

    /// The planner for the current parameters (rebuilt when they changed since the last goal).
    fn planner(&self, p: &GaitNodeParams) -> Result<GaitPlanner, GoalFailure> {
        let mut planner = lock(&self.planner);
        if planner.params() != &p.gait {
            *planner = robot_model::planner(p.gait.clone(), &self.robot).map_err(|e| GoalFailure::Planner(e.to_string()))?;
            tracing::info!("gait parameters changed: planner rebuilt");
        }
        Ok(planner.clone())
    }

    fn publish(&self, msg: JointTrajectory) {
        if let Err(e) = self.trajectories.publish(msg) {
            tracing::warn!(error = ?e, "publishing /joint_trajectory failed");
        }
    }
}

/// A motion checked and planned, ready to run.
struct Motion {
    params: GaitNodeParams,
    planner: GaitPlanner,
    route: Route,
    /// `None` when the route is empty (already there).
    session: Option<(Session, Plan)>,
}

/// Checks and plans `request` from the robot's current state.
fn prepare_motion(shared: &Shared, request: &Request) -> Result<Motion, GoalFailure> {
    let params = shared.params.current();
    if shared.clock.now_ns() <= 0 {
        return Err(GoalFailure::NoClock);
    }
    let q = shared.measured()?;
    let pelvis = shared.pelvis_pose()?;
    let body = body_from_pelvis(&params.gait, &pelvis);
    let route = {
        let knowledge = lock(&shared.knowledge);
        request::prepare(request, &body, &knowledge, &params)?
    };
    let planner = shared.planner(&params)?;
    let session = start_session(&planner, &route, &q, pelvis)?;
    Ok(Motion { params, planner, route, session })
}

fn start_session(planner: &GaitPlanner, route: &Route, q: &JointVector, pelvis: Pose2) -> Result<Option<(Session, Plan)>, GoalFailure> {
    if route.primitives.is_empty() {
        return Ok(None);
    }
    let start = StartState::from_joints(planner.geometry(), q)?;
    Ok(Some(Session::start(planner, &route.primitives, &start, q, pelvis, 0.0)?))
}

/// One of the three actions, as the node serves it.
trait MotionAction: RosAction {
    const NAME: &'static str;
    fn request(goal: &Self::Goal) -> Request;
    fn feedback(p: &Progress) -> Self::Feedback;
    fn result(o: &Outcome) -> Self::Result;
}

fn count(n: usize) -> i32 {
    i32::try_from(n).unwrap_or(i32::MAX)
}

impl MotionAction for WalkAction {
    const NAME: &'static str = topics::WALK_ACTION;
    fn request(goal: &WalkGoal) -> Request {
        Request::Walk { steps: goal.steps }
    }
    fn feedback(p: &Progress) -> WalkFeedback {
        WalkFeedback { steps_done: count(p.steps_done), steps_total: count(p.steps_total) }
    }
    fn result(o: &Outcome) -> WalkResult {
        WalkResult { success: o.success, reason: o.reason.clone(), x_m: o.pose.x_m, y_m: o.pose.y_m, yaw_rad: o.pose.yaw_rad }
    }
}

impl MotionAction for TurnAction {
    const NAME: &'static str = topics::TURN_ACTION;
    fn request(goal: &TurnGoal) -> Request {
        Request::Turn { angle_deg: goal.angle_deg }
    }
    fn feedback(p: &Progress) -> TurnFeedback {
        TurnFeedback { steps_done: count(p.steps_done), steps_total: count(p.steps_total) }
    }
    fn result(o: &Outcome) -> TurnResult {
        TurnResult { success: o.success, reason: o.reason.clone(), x_m: o.pose.x_m, y_m: o.pose.y_m, yaw_rad: o.pose.yaw_rad }
    }
}

impl MotionAction for GoToAction {
    const NAME: &'static str = topics::GOTO_ACTION;
    fn request(goal: &GoToGoal) -> Request {
        if goal.object_id.is_empty() {
            Request::GoToPoint { x_m: goal.x_m, y_m: goal.y_m }
        } else {
            Request::GoToObject { id: goal.object_id.clone() }
        }
    }
    fn feedback(p: &Progress) -> GoToFeedback {
        GoToFeedback {
            steps_done: count(p.steps_done),
            steps_total: count(p.steps_total),
            distance_remaining_m: p.distance_remaining_m,
        }
    }
    fn result(o: &Outcome) -> GoToResult {
        GoToResult {
            success: o.success,
            reason: o.reason.clone(),
            x_m: o.pose.x_m,
            y_m: o.pose.y_m,
            yaw_rad: o.pose.yaw_rad,
            distance_to_target_m: o.distance_to_target_m,
        }
    }
}

type Server<A> =
    AsyncActionServer<<A as RosAction>::Goal, <A as RosAction>::Result, <A as RosAction>::Feedback>;

/// Runs `/gait_planner` until `shutdown`, then leaves the ROS graph.
pub async fn run(config: NodeConfig, shutdown: Shutdown) -> Result<(), NodeError> {
    let (mut node, params) = config.node.build::<GaitNodeParams>()?;
    let robot = Robot::hoap3()?;
    let planner = robot_model::planner(params.current().gait, &robot)?;
    let clock = Clock::for_node(&mut node)?;

    let (joints_tx, joints) = watch::channel(None);
    let (odom_tx, odom) = watch::channel(None);
    let (status, _) = broadcast::channel(256);
    let knowledge = Knowledge::from_scenario(&config.scenario);
    // Latest-value telemetry, best effort: a reliable reader that dies without leaving the graph holds the
    // simulator's send window until its lease ends (README, Known issues), stalling these topics for every
    // node; a best-effort one is never waited for. Only the newest joint state and pose are used.
    let joint_sub = node.subscription::<JointState>(topics::JOINT_STATES, &qos::sensor(10))?;
    let odom_sub = node.subscription::<Odometry>(topics::ODOM, &qos::sensor(10))?;
    let detection_sub = node.subscription::<ObjectDetections>(topics::DETECTIONS, &qos::reliable(10))?;
    let status_sub = node.subscription::<TrajectoryStatus>(topics::TRAJECTORY_STATUS, &qos::reliable(50))?;
    let trajectories = node.publisher::<JointTrajectory>(topics::JOINT_TRAJECTORY, &topics::trajectory_qos())?;

    let walk = Arc::new(action_server::<WalkAction>(&mut node)?);
    let turn = Arc::new(action_server::<TurnAction>(&mut node)?);
    let goto = Arc::new(action_server::<GoToAction>(&mut node)?);

    let shared = Arc::new(Shared {
        clock,
        params,
        robot,
        planner: Mutex::new(planner),
        joints,
        odom,
        knowledge: Mutex::new(knowledge),
        status: status.clone(),
        trajectories,
        active: Mutex::new(None),
        shutdown: shutdown.clone(),
    });

    let mut tasks = tokio::task::JoinSet::new();
    {
        let stop = shutdown.clone();
        tasks.spawn(async move {
            let mut stream = Box::pin(joint_sub.async_stream());
            loop {
                tokio::select! {
                    item = stream.next() => match item {
                        Some(Ok((msg, _))) => match convert::joint_vector(&msg) {
                            Ok(q) => { joints_tx.send_replace(Some(Measured { q, at: Instant::now() })); }
                            Err(e) => tracing::warn!(error = %e, "unusable /joint_states"),
                        },
                        Some(Err(e)) => tracing::warn!(error = ?e, "bad /joint_states sample"),
                        None => break,
                    },
                    _ = stop.wait() => break,
                }
            }
        });
    }
    {
        let stop = shutdown.clone();
        tasks.spawn(async move {
            let mut stream = Box::pin(odom_sub.async_stream());
            loop {
                tokio::select! {
                    item = stream.next() => match item {
                        Some(Ok((msg, _))) => { odom_tx.send_replace(Some(convert::odom_pose(&msg))); }
                        Some(Err(e)) => tracing::warn!(error = ?e, "bad /odom sample"),
                        None => break,
                    },
                    _ = stop.wait() => break,
                }
            }
        });
    }
    {
        let stop = shutdown.clone();
        let shared = shared.clone();
        tasks.spawn(async move {
            let mut stream = Box::pin(detection_sub.async_stream());
            loop {
                tokio::select! {
                    item = stream.next() => match item {
                        Some(Ok((msg, _))) => lock(&shared.knowledge).observe(&msg),
                        Some(Err(e)) => tracing::warn!(error = ?e, "bad /detections sample"),
                        None => break,
                    },
                    _ = stop.wait() => break,
                }
            }
        });
    }
    {
        let stop = shutdown.clone();
        tasks.spawn(async move {
            let mut stream = Box::pin(status_sub.async_stream());
            loop {
                tokio::select! {
                    item = stream.next() => match item {
                        // No receiver just means no motion is waiting for statuses now.
                        Some(Ok((msg, _))) => { let _ = status.send(msg); }
                        Some(Err(e)) => tracing::warn!(error = ?e, "bad /joint_trajectory_status sample"),
                        None => break,
                    },
                    _ = stop.wait() => break,
                }
            }
        });
    }
    serve::<WalkAction>(&mut tasks, walk, shared.clone());
    serve::<TurnAction>(&mut tasks, turn, shared.clone());
    serve::<GoToAction>(&mut tasks, goto, shared.clone());
    tracing::info!(actions = ?[topics::WALK_ACTION, topics::TURN_ACTION, topics::GOTO_ACTION], "gait planner ready");

    shutdown.wait().await;
    // Motions see the shutdown too and send their stop before they end.
    while tokio::time::timeout(Duration::from_secs(3), tasks.join_next()).await.ok().flatten().is_some() {}
    tasks.abort_all();
    drop(shared);
    node.shutdown().await;
    Ok(())
}

fn action_server<A: MotionAction>(node: &mut RosNode) -> Result<Server<A>, NodeError> {
    let name = rcp_common::node::topic_name(A::NAME)?;
    let server = rcp_msgs::ros::create_action_server::<A>(node.node_mut(), &name, topics::action_server_qos())
        .map_err(|e| NodeError::Create { what: format!("action server {name:?}"), reason: format!("{e:?}") })?;
    Ok(AsyncActionServer::new(server))
}

/// Spawns the goal and cancel loops of one action server.
fn serve<A: MotionAction>(tasks: &mut tokio::task::JoinSet<()>, server: Arc<Server<A>>, shared: Arc<Shared>) {
    let (s, sh) = (server.clone(), shared.clone());
    tasks.spawn(async move { serve_goals::<A>(s, sh).await });
    tasks.spawn(async move { serve_cancels::<A>(server, shared).await });
}

async fn serve_goals<A: MotionAction>(server: Arc<Server<A>>, shared: Arc<Shared>) {
    loop {
        let handle = tokio::select! {
            r = server.receive_new_goal() => r,
            _ = shared.shutdown.wait() => return,
        };
        let handle = match handle {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(action = A::NAME, error = ?e, "bad goal request");
                continue;
            }
        };
        let Some(goal) = server.get_new_goal(handle.clone()) else { continue };
        let request = A::request(&goal);
        let Some((claim, cancel)) = shared.claim(handle.goal_id()) else {
            tracing::info!(action = A::NAME, ?request, "goal rejected: another motion is running");
            if let Err(e) = server.reject_goal(handle).await {
                tracing::warn!(action = A::NAME, error = ?e, "rejecting a goal failed");
            }
            continue;
        };
        let prepared = prepare_motion(&shared, &request);
        let accepted = match server.accept_goal(handle).await {
            Ok(a) => a,
            Err(e) => {
                tracing::warn!(action = A::NAME, error = ?e, "accepting a goal failed");
                continue;
            }
        };
        let executing = match server.start_executing_goal(accepted).await {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(action = A::NAME, error = ?e, "starting a goal failed");
                continue;
            }
        };
        let (server, shared) = (server.clone(), shared.clone());
        match prepared {
            Err(failure) => {
                drop(claim);
                tracing::info!(action = A::NAME, ?request, reason = %failure, "goal refused");
                let pose = shared.pelvis_pose().unwrap_or_default();
                let outcome = Outcome { success: false, cancelled: false, reason: failure.to_string(), pose, distance_to_target_m: 0.0 };
                tokio::spawn(finish::<A>(server, executing, outcome));
            }
            Ok(motion) => {
                tracing::info!(action = A::NAME, ?request, primitives = motion.route.primitives.len(), "goal accepted");
                tokio::spawn(async move {
                    let (tx, mut rx) = mpsc::channel::<Progress>(16);
                    let feedback = {
                        let (server, handle) = (server.clone(), executing.clone());
                        tokio::spawn(async move {
                            while let Some(p) = rx.recv().await {
                                if let Err(e) = server.publish_feedback(handle.clone(), A::feedback(&p)).await {
                                    tracing::debug!(error = ?e, "feedback not published");
                                }
                            }
                        })
                    };
                    let outcome = execute(&shared, motion, cancel, tx).await;
                    // The next goal may come as soon as the client has the result: free the slot first.
                    drop(claim);
                    let _ = feedback.await;
                    tracing::info!(action = A::NAME, success = outcome.success, cancelled = outcome.cancelled, reason = %outcome.reason, "goal ended");
                    finish::<A>(server, executing, outcome).await;
                });
            }
        }
    }
}

async fn finish<A: MotionAction>(
    server: Arc<Server<A>>,
    handle: rcp_common::ros2_client::action::ExecutingGoalHandle<A::Goal>,
    outcome: Outcome,
) {
    let status = if outcome.success {
        GoalEndStatus::Succeeded
    } else if outcome.cancelled {
        GoalEndStatus::Canceled
    } else {
        GoalEndStatus::Aborted
    };
    match tokio::time::timeout(RESULT_TIMEOUT, server.send_result_response(handle, status, A::result(&outcome))).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::warn!(action = A::NAME, error = ?e, "sending the result failed"),
        Err(_) => tracing::warn!(action = A::NAME, "the client never asked for the result"),
    }
}

async fn serve_cancels<A: MotionAction>(server: Arc<Server<A>>, shared: Arc<Shared>) {
    loop {
        let request = tokio::select! {
            r = server.receive_cancel_request() => r,
            _ = shared.shutdown.wait() => return,
        };
        let handle = match request {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(action = A::NAME, error = ?e, "bad cancel request");
                continue;
            }
        };
        let cancelling: Vec<GoalId> = handle.goals().filter(|g| shared.request_cancel(g)).collect();
        tracing::info!(action = A::NAME, goals = cancelling.len(), "cancel requested");
        if let Err(e) = server.respond_to_cancel_requests(&handle, cancelling.into_iter()).await {
            tracing::warn!(action = A::NAME, error = ?e, "answering a cancel request failed");
        }
    }
}

/// Runs a motion to its end and says how it ended.
async fn execute(shared: &Shared, motion: Motion, mut cancel: watch::Receiver<bool>, progress: mpsc::Sender<Progress>) -> Outcome {
    let Motion { params, planner, mut route, session } = motion;
    let mut steps_before = 0usize;
    let mut session = session;
    let outcome = loop {
        let Some((s, first)) = session.take() else {
            break Ok((false, String::new()));
        };
        let mut run = Run::new(shared, &params, &planner, s, first, steps_before);
        match run.go(&route, &mut cancel, &progress).await {
            Ok(LegEnd::Finished { cancelled, note, steps_done }) => {
                if !cancelled {
                    let distance_remaining_m = remaining_m(shared, &params, &route);
                    let _ = progress.try_send(Progress { steps_done, steps_total: steps_done, distance_remaining_m });
                }
                break Ok((cancelled, note));
            }
            Ok(LegEnd::Replan { steps_done }) => {
                steps_before = steps_done;
                match replan(shared, &params, &planner, &route) {
                    Ok((r, s)) => {
                        tracing::info!(target = %r.target.as_ref().map(|t| t.describe()).unwrap_or_default(), "route re-planned");
                        route = r;
                        session = s;
                    }
                    Err(e) => break Err(e),
                }
            }
            Err(e) => break Err(e),
        }
    };
    let pose = shared.pelvis_pose().unwrap_or_default();
    let body = body_from_pelvis(&params.gait, &pose);
    let distance_to_target_m = route.target.as_ref().map_or(0.0, |t| range_and_bearing(&body, t).0);
    match outcome {
        Ok((true, note)) => Outcome { success: false, cancelled: true, reason: format!("cancelled: {note}"), pose, distance_to_target_m },
        Ok((false, note)) => {
            let reason = match &route.target {
                Some(t) => format!("reached {}{}", t.describe(), if note.is_empty() { String::new() } else { format!("; {note}") }),
                None => note,
            };
            Outcome { success: true, cancelled: false, reason, pose, distance_to_target_m }
        }
        Err(e) => Outcome { success: false, cancelled: false, reason: e.to_string(), pose, distance_to_target_m },
    }
}

/// GOTO feedback: from the estimated body pose to where the route stops (for an object, the
/// approach distance from it as known now); 0 for walks and turns.
fn remaining_m(shared: &Shared, params: &GaitNodeParams, route: &Route) -> f64 {
    let (Some(target), Ok(pelvis)) = (&route.target, shared.pelvis_pose()) else { return 0.0 };
    let body = body_from_pelvis(&params.gait, &pelvis);
    match &target.object {
        Some(o) => {
            let known = lock(&shared.knowledge).object(&o.id).unwrap_or_else(|| o.clone());
            let stop = (params.nav.approach_range_m - params.stream.approach_margin_m).max(known.radius_m + params.nav.min_standoff_m);
            ((known.x_m - body.x_m).hypot(known.y_m - body.y_m) - stop).max(0.0)
        }
        None => body.distance_to(&route.final_body),
    }
}

/// The rest of a GOTO from where the robot stands now, with what it knows now.
fn replan(shared: &Shared, params: &GaitNodeParams, planner: &GaitPlanner, route: &Route) -> Result<(Route, Option<(Session, Plan)>), GoalFailure> {
    let q = shared.measured()?;
    let pelvis = shared.pelvis_pose()?;
    let body = body_from_pelvis(&params.gait, &pelvis);
    let knowledge = lock(&shared.knowledge);
    let target = match route.target.as_ref() {
        Some(t) => updated_target(t, &knowledge),
        None => return Ok((route.clone(), None)),
    };
    let next = request::route_to(target, &body, &knowledge, params)?;
    drop(knowledge);
    let session = start_session(planner, &next, &q, pelvis)?;
    Ok((next, session))
}

fn updated_target(t: &request::Target, knowledge: &Knowledge) -> request::Target {
    match t.object.as_ref().and_then(|o| knowledge.object(&o.id)) {
        Some(o) => request::Target { x_m: o.x_m, y_m: o.y_m, object: Some(o) },
        None => t.clone(),
    }
}

enum LegEnd {
    /// `steps_done` counts every leg.
    Finished { cancelled: bool, note: String, steps_done: usize },
    /// Stopped between two primitives to re-plan; `steps_done` counts every leg so far.
    Replan { steps_done: usize },
}

/// One session on the robot: the plan being executed and how its timeline maps to the node clock.
struct Run<'a> {
    shared: &'a Shared,
    params: &'a GaitNodeParams,
    planner: &'a GaitPlanner,
    session: Session,
    plan: Plan,
    /// Session time at which `plan` starts.
    plan_start_s: f64,
    /// Node time minus session time.
    offset_s: f64,
    /// Plan time up to which points have been sent.
    sent_until_s: f64,
    /// Trajectories sent for this motion: id -> stamp (ns).
    mine: BTreeMap<String, i64>,
    /// Latest delay between a trajectory's stamp and the robot taking it (robot clock).
    delay_s: f64,
    steps_before: usize,
    cancelled: bool,
    /// The trajectory that brings the robot to a stop, once a cancel sent it.
    stop_trajectory: Option<String>,
    note: String,
}

impl<'a> Run<'a> {
    fn new(shared: &'a Shared, params: &'a GaitNodeParams, planner: &'a GaitPlanner, session: Session, first: Plan, steps_before: usize) -> Self {
        Run {
            shared,
            params,
            planner,
            session,
            plan: first,
            plan_start_s: 0.0,
            offset_s: 0.0,
            sent_until_s: 0.0,
            mine: BTreeMap::new(),
            delay_s: 0.0,
            steps_before,
            cancelled: false,
            stop_trajectory: None,
            note: String::new(),
        }
    }

    fn chunk_end(&self, from_s: f64) -> f64 {
        let s = &self.params.stream;
        if s.trajectory_chunk_s > 0.0 {
            from_s + s.trajectory_chunk_s + s.chunk_overlap_s
        } else {
            f64::INFINITY
        }
    }

    /// Publishes the samples of the current plan in `window` now; returns the trajectory id and its stamp.
    fn send(&mut self, window: Window) -> (String, i64) {
        let stamp_ns = self.shared.clock.now_ns();
        let msg = convert::trajectory(&self.plan, &window, time_from_ns(stamp_ns));
        let id = convert::trajectory_id(&msg.header.stamp);
        tracing::debug!(trajectory = %id, points = msg.points.len(), from_s = window.from_s, "trajectory sent");
        self.mine.insert(id.clone(), stamp_ns);
        self.sent_until_s = window.to_s.min(self.plan.duration_s());
        self.shared.publish(msg);
        (id, stamp_ns)
    }

    /// Sends the current plan from its start, the robot standing at its first sample, and anchors
    /// the plan's timeline where the robot acknowledged it.
    async fn send_fresh(&mut self, status: &mut broadcast::Receiver<TrajectoryStatus>) -> Result<(), GoalFailure> {
        let from_s = self.plan.dt_s();
        let window = Window { plan_time_at_stamp_s: 0.0, from_s, to_s: self.chunk_end(from_s) };
        let (id, stamp_ns) = self.send(window);
        let timeout_s = self.params.stream.status_timeout_s;
        let ack = tokio::time::timeout(Duration::from_secs_f64(timeout_s), async {
            loop {
                match status.recv().await {
                    Ok(st) if st.trajectory_id == id => match st.state {
                        TrajectoryStatus::ACCEPTED => return Ok(rcp_common::clock::ns_from_time(&st.header.stamp)),
                        TrajectoryStatus::REJECTED => {
                            return Err(GoalFailure::TrajectoryRejected { id: id.clone(), reason: st.reason })
                        }
                        _ => {}
                    },
                    Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => return Err(GoalFailure::ShuttingDown),
                }
            }
        })
        .await
        .map_err(|_| GoalFailure::NoAcknowledgement { id: id.clone(), timeout_s })??;
        // The robot starts a trajectory when it takes it: anchor the plan there (bounded, in case
        // the robot's clock and this node's are not the same clock).
        self.note_delay(ack, stamp_ns);
        self.offset_s = stamp_ns as f64 * 1e-9 + self.delay_s - self.plan_start_s;
        Ok(())
    }

    /// Bounded, in case the robot's clock and this node's are not the same clock.
    fn note_delay(&mut self, ack_ns: i64, stamp_ns: i64) {
        self.delay_s = ((ack_ns - stamp_ns) as f64 * 1e-9).clamp(0.0, MAX_DELAY_S);
    }

    /// How far ahead of the plan time it is sent at a trajectory sent during motion starts: at
    /// least twice the delivery delay last seen, so that the robot, which joins the trajectory
    /// from where it is when it takes it, never has to go back along the plan.
    fn lead_s(&self) -> f64 {
        self.params.stream.stream_lead_s.max(2.0 * self.delay_s + TICK.as_secs_f64())
    }

    fn session_now(&self) -> f64 {
        self.shared.now_s() - self.offset_s
    }

    fn progress(&self, steps_done: usize, route: &Route) -> Progress {
        let distance_remaining_m = remaining_m(self.shared, self.params, route);
        Progress {
            steps_done: self.steps_before + steps_done,
            steps_total: self.steps_before + self.session.steps_total(),
            distance_remaining_m,
        }
    }

    /// Whether to send the next chunk now: within the overlap before the sent points run out, at
    /// a moment whose first point falls in double support (a chunk joins the plan by a short
    /// straight segment, which must not cut a swing), or when the points are about to run out.
    fn chunk_due(&self, elapsed_s: f64, overlap_s: f64) -> bool {
        if elapsed_s < self.sent_until_s - overlap_s {
            return false;
        }
        let lead = self.lead_s();
        let first = self.plan.sample_index_at(elapsed_s + lead);
        let double = self.plan.samples.get(first).is_some_and(|s| s.support == Support::Double);
        double || elapsed_s >= self.sent_until_s - 2.0 * lead - TICK.as_secs_f64()
    }

    /// Whether the target has been seen away from where the route was planned to.
    fn target_moved(&self, route: &Route) -> bool {
        let Some(t) = &route.target else { return false };
        let Some(o) = &t.object else { return false };
        let knowledge = lock(&self.shared.knowledge);
        knowledge
            .object(&o.id)
            .is_some_and(|now| (now.x_m - t.x_m).hypot(now.y_m - t.y_m) > self.params.stream.goto_replan_threshold_m)
    }

    /// Stops at the nearest stable posture: the continuation replaces the running trajectory.
    fn cancel(&mut self) {
        let lead = self.lead_s();
        let at = self.session_now() + lead;
        match self.session.cancel(self.planner, at) {
            Ok(cont) => {
                self.plan = cont;
                self.plan_start_s = at;
                let to_s = self.chunk_end(0.0);
                let (id, _) = self.send(Window { plan_time_at_stamp_s: -lead, from_s: 0.0, to_s });
                self.stop_trajectory = Some(id);
                self.cancelled = true;
                tracing::info!(duration_s = self.plan.duration_s(), "stopping: continuation to double support sent");
            }
            Err(e) => {
                tracing::warn!(error = %e, "no stop continuation: the motion runs to its planned end");
                self.note = format!("cancel could not be planned ({e}); the motion ran to its end");
            }
        }
    }

    /// Waits until the measured joints are at the plan's last sample.
    async fn settle(&self) -> Result<(), GoalFailure> {
        let Some(last) = self.plan.samples.last() else { return Ok(()) };
        let target = last.positions_rad;
        let tol = self.params.stream.settle_tolerance_rad;
        let timeout_s = self.params.stream.settle_timeout_s;
        let mut joints = self.shared.joints.clone();
        let since = Instant::now();
        let mut worst = (f64::INFINITY, "");
        let reached = tokio::time::timeout(Duration::from_secs_f64(timeout_s), async {
            loop {
                if let Some(m) = *joints.borrow_and_update() {
                    if m.at >= since {
                        worst = convert::max_joint_error(&m.q, &target);
                        if worst.0 <= tol {
                            return true;
                        }
                    }
                }
                if joints.changed().await.is_err() {
                    return false;
                }
            }
        })
        .await;
        match reached {
            Ok(true) => Ok(()),
            Ok(false) => Err(GoalFailure::ShuttingDown),
            Err(_) => Err(GoalFailure::NotSettled { joint: worst.1, error_rad: worst.0, timeout_s }),
        }
    }

    /// Executes the session to its end (or to the next re-plan point of a GOTO).
    async fn go(&mut self, route: &Route, cancel: &mut watch::Receiver<bool>, progress: &mpsc::Sender<Progress>) -> Result<LegEnd, GoalFailure> {
        let mut status = self.shared.status.subscribe();
        self.send_fresh(&mut status).await?;
        let mut last_steps = usize::MAX;
        let mut last_feedback_s = f64::NEG_INFINITY;
        let tick_s = TICK.as_secs_f64();
        loop {
            let next_ns = self.shared.clock.now_ns() + TICK.as_nanos() as i64;
            tokio::select! {
                waited = tokio::time::timeout(CLOCK_STALL, self.shared.clock.wait_until_ns(next_ns, &self.shared.shutdown)) => {
                    match waited {
                        Ok(true) => {}
                        Ok(false) => {
                            self.stop_for_shutdown();
                            return Err(GoalFailure::ShuttingDown);
                        }
                        Err(_) => return Err(GoalFailure::ClockStopped { stall_s: CLOCK_STALL.as_secs_f64() }),
                    }
                }
                st = status.recv() => {
                    if let Ok(st) = st {
                        self.check_status(&st)?;
                    }
                    continue;
                }
                changed = cancel.changed(), if !self.cancelled && self.note.is_empty() => {
                    if changed.is_ok() && *cancel.borrow() {
                        self.cancel();
                    }
                    continue;
                }
            }
            let now = self.session_now();
            match self.session.tick(now) {
                Tick::Running { steps_done, .. } => {
                    let due = steps_done != last_steps || now - last_feedback_s >= FEEDBACK_PERIOD_S - tick_s / 2.0;
                    // A cancelling goal takes no feedback.
                    if due && !self.cancelled {
                        last_steps = steps_done;
                        last_feedback_s = now;
                        let _ = progress.try_send(self.progress(steps_done, route));
                    }
                    let elapsed = now - self.plan_start_s;
                    let overlap = self.params.stream.chunk_overlap_s;
                    if self.sent_until_s < self.plan.duration_s() && self.chunk_due(elapsed, overlap) {
                        let from_s = elapsed + self.lead_s();
                        let to_s = self.chunk_end(from_s);
                        self.send(Window { plan_time_at_stamp_s: elapsed, from_s, to_s });
                    }
                }
                Tick::Next { plan, steps_done, .. } => {
                    let _ = progress.try_send(self.progress(steps_done, route));
                    if self.target_moved(route) {
                        self.settle().await?;
                        return Ok(LegEnd::Replan { steps_done: self.steps_before + steps_done });
                    }
                    self.plan_start_s += self.plan.duration_s();
                    self.plan = *plan;
                    self.send_fresh(&mut status).await?;
                }
                Tick::Finished { steps_done, cancelled, .. } => {
                    self.settle().await?;
                    let total = self.steps_before + self.session.steps_total();
                    let done = self.steps_before + steps_done;
                    let note = if cancelled {
                        format!("stopped in double support after {done} of {total} steps")
                    } else {
                        self.note.clone()
                    };
                    return Ok(LegEnd::Finished { cancelled, note, steps_done: done });
                }
            }
        }
    }

    fn check_status(&mut self, st: &TrajectoryStatus) -> Result<(), GoalFailure> {
        let Some(&stamp_ns) = self.mine.get(&st.trajectory_id) else {
            return Ok(());
        };
        match st.state {
            TrajectoryStatus::ACCEPTED => {
                self.note_delay(rcp_common::clock::ns_from_time(&st.header.stamp), stamp_ns);
                Ok(())
            }
            TrajectoryStatus::REJECTED if self.stop_trajectory.as_ref() == Some(&st.trajectory_id) => {
                // A refused stop must still stop: the robot would otherwise walk on along the trajectory it
                // has. Holding the measured posture is the last resort (the feet may not both be down).
                self.hold_where_measured();
                Err(GoalFailure::StopRefused { id: st.trajectory_id.clone(), reason: st.reason.clone() })
            }
            TrajectoryStatus::REJECTED => {
                Err(GoalFailure::TrajectoryRejected { id: st.trajectory_id.clone(), reason: st.reason.clone() })
            }
            TrajectoryStatus::PREEMPTED => {
                // Replaced by the next chunk or the stop of this same motion: expected.
                let by_me = st.reason.strip_prefix("replaced by ").is_some_and(|by| self.mine.contains_key(by));
                if by_me {
                    Ok(())
                } else {
                    Err(GoalFailure::Preempted { id: st.trajectory_id.clone(), reason: st.reason.clone() })
                }
            }
            _ => Ok(()),
        }
    }

    /// Replaces whatever the robot executes by the posture last measured, reached within [`HOLD_S`].
    fn hold_where_measured(&mut self) {
        let Some(measured) = *self.shared.joints.borrow() else {
            tracing::error!("stop refused and no joint state to hold: the robot may go on moving");
            return;
        };
        let stamp_ns = self.shared.clock.now_ns();
        let msg = convert::hold(&measured.q, HOLD_S, time_from_ns(stamp_ns));
        self.mine.insert(convert::trajectory_id(&msg.header.stamp), stamp_ns);
        tracing::warn!("stop continuation refused: holding the measured posture");
        self.shared.publish(msg);
    }

    /// On shutdown the robot is left on its way to double support, not mid-swing.
    fn stop_for_shutdown(&mut self) {
        if !self.cancelled {
            self.cancel();
        }
    }
}
