//! The walk, turn and GOTO action servers: goals in, feedback and results out. A goal that cannot be planned is
//! accepted and at once aborted with the reason in its result (so the gateway can pass the reason on); a goal
//! that arrives while a motion runs is rejected (the gateway queues).

use std::sync::Arc;
use std::time::Duration;

use rcp_common::ros2_client::action::{ExecutingGoalHandle, GoalEndStatus};
use rcp_common::ros2_client::action_msgs::GoalId;
use rcp_common::ros2_client::AsyncActionServer;
use rcp_common::RosNode;
use rcp_msgs::rcp::{
    GoToAction, GoToFeedback, GoToGoal, GoToResult, TurnAction, TurnFeedback, TurnGoal, TurnResult, WalkAction,
    WalkFeedback, WalkGoal, WalkResult,
};
use rcp_msgs::RosAction;
use tokio::sync::mpsc;
use tokio::task::JoinSet;

use super::execute::execute;
use super::state::{prepare_motion, Shared};
use super::NodeError;
use crate::geometry::Pose2;
use crate::request::Request;
use crate::topics;

/// How long a finished goal waits for its client to ask for the result.
const RESULT_TIMEOUT: Duration = Duration::from_secs(60);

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

/// One of the three actions, as the node serves it.
pub(super) trait MotionAction: RosAction {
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

pub(super) type Server<A> =
    AsyncActionServer<<A as RosAction>::Goal, <A as RosAction>::Result, <A as RosAction>::Feedback>;

pub(super) fn action_server<A: MotionAction>(node: &mut RosNode) -> Result<Server<A>, NodeError> {
    let name = rcp_common::node::topic_name(A::NAME)?;
    let server = rcp_msgs::ros::create_action_server::<A>(node.node_mut(), &name, topics::action_server_qos())
        .map_err(|e| NodeError::ActionServer { name: A::NAME.to_owned(), reason: e.to_string() })?;
    Ok(AsyncActionServer::new(server))
}

/// Spawns the goal and cancel loops of one action server into `tasks`; goals run as tasks of `motions`.
pub(super) fn serve<A: MotionAction>(tasks: &mut JoinSet<()>, server: Arc<Server<A>>, shared: Arc<Shared>) {
    let (s, sh) = (server.clone(), shared.clone());
    tasks.spawn(async move { serve_goals::<A>(s, sh).await });
    tasks.spawn(async move { serve_cancels::<A>(server, shared).await });
}

async fn serve_goals<A: MotionAction>(server: Arc<Server<A>>, shared: Arc<Shared>) {
    // Each goal's task is tracked here, so the loop ends only when every goal has sent its stop and its result
    // (or given up on its client): no endpoint of the node is used after the node is gone.
    let mut goals = JoinSet::new();
    loop {
        let handle = tokio::select! {
            r = server.receive_new_goal() => r,
            _ = shared.shutdown.wait() => break,
            Some(_) = goals.join_next(), if !goals.is_empty() => continue,
        };
        let handle = match handle {
            Ok(h) => h,
            Err(e) => {
                tracing::warn!(action = A::NAME, error = %e, "bad goal request");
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
                let reason = failure.reason();
                tracing::info!(action = A::NAME, ?request, %reason, "goal refused");
                let pose = shared.pelvis_pose().unwrap_or_default();
                let outcome = Outcome { success: false, cancelled: false, reason, pose, distance_to_target_m: 0.0 };
                goals.spawn(finish::<A>(server, executing, outcome));
            }
            Ok(motion) => {
                tracing::info!(action = A::NAME, ?request, primitives = motion.route.primitives.len(), "goal accepted");
                goals.spawn(async move {
                    let (tx, mut rx) = mpsc::channel::<Progress>(16);
                    let feedback = async {
                        while let Some(p) = rx.recv().await {
                            if let Err(e) = server.publish_feedback(executing.clone(), A::feedback(&p)).await {
                                tracing::debug!(error = ?e, "feedback not published");
                            }
                        }
                    };
                    let run = async {
                        let outcome = execute(&shared, motion, cancel, tx).await;
                        // The next goal may come as soon as the client has the result: free the slot first.
                        drop(claim);
                        outcome
                    };
                    let (outcome, ()) = tokio::join!(run, feedback);
                    tracing::info!(action = A::NAME, success = outcome.success, cancelled = outcome.cancelled, reason = %outcome.reason, "goal ended");
                    finish::<A>(server, executing, outcome).await;
                });
            }
        }
    }
    while goals.join_next().await.is_some() {}
}

async fn finish<A: MotionAction>(server: Arc<Server<A>>, handle: ExecutingGoalHandle<A::Goal>, outcome: Outcome) {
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
                tracing::warn!(action = A::NAME, error = %e, "bad cancel request");
                continue;
            }
        };
        let cancelling: Vec<GoalId> = handle.goals().filter(|g| shared.request_cancel(g)).collect();
        tracing::info!(action = A::NAME, goals = cancelling.len(), "cancel requested");
        if let Err(e) = server.respond_to_cancel_requests(&handle, cancelling.into_iter()).await {
            tracing::warn!(action = A::NAME, error = %e, "answering a cancel request failed");
        }
    }
}
