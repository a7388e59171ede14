//! One handler per action and for the strategy service: plan against the node's state, execute, confirm with
//! the simulator's truth when there is some, update what is held, and say how it went.
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use rcp_msgs::rcp::{
    DropFeedback, DropGoal, DropResult, GrabFeedback, GrabGoal, GrabResult, ListDropStrategiesRequest,
    ListDropStrategiesResponse, ListGrabStrategiesResponse, MoveHeadFeedback, MoveHeadGoal, MoveHeadResult,
};
use rcp_msgs::geometry_msgs::Point;
use ros2_client::action::GoalEndStatus;
use tokio::sync::{mpsc, watch};

use crate::chain::ArmChain;
use crate::grasp::MotionPlan;
use crate::node::executor::{execute, MotionEnd, MotionError};
use crate::node::placing::{list_drop_strategies, plan_drop_request, DropOptions, DropPlace, DropPlan};
use crate::node::requests::{list_strategies, plan_grab, plan_head_goal, GrabPlan, HeadGoal, RequestError};
use crate::node::state::{Planning, Resource, Shared, Snapshot};

/// What a goal handler returns: how the goal ends and its result message.
pub type Outcome<R> = (GoalEndStatus, R);

/// The reason text of a failure that happened before or during a motion.
#[derive(Debug, thiserror::Error)]
enum GoalFailure {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Motion(#[from] MotionError),
    #[error("planning task failed: {0}")]
    Join(String),
    #[error("{0}")]
    Verify(String),
}

/// Plans on a blocking thread (CLIK over several approach directions takes milliseconds, which the DDS tasks
/// should not wait for).
async fn plan_blocking<T: Send + 'static>(
    shared: &Arc<Shared>,
    f: impl FnOnce(&Shared, &Planning) -> Result<T, RequestError> + Send + 'static,
) -> Result<(T, Planning), GoalFailure> {
    let s = Arc::clone(shared);
    tokio::task::spawn_blocking(move || {
        let planning = s.planning()?;
        let out = f(&s, &planning)?;
        Ok::<_, RequestError>((out, planning))
    })
    .await
    .map_err(|e| GoalFailure::Join(e.to_string()))?
    .map_err(GoalFailure::from)
}

fn send<F>(tx: &mpsc::Sender<F>, f: F) {
    // Feedback is best effort: when the publisher lags, drop a sample rather than slow the motion.
    let _ = tx.try_send(f);
}

/// Where the simulator says the grasp point of `id` is (world), if it says.
fn truth_grasp_point(snapshot: &Snapshot, id: &str, grasp_height_m: f64) -> Option<Point3<f64>> {
    snapshot.truth_objects.get(id).map(|pose| pose * Point3::new(0.0, 0.0, grasp_height_m))
}

/// `/arm_planner/list_grab_strategies`.
pub async fn list(shared: Arc<Shared>, object_id: String) -> ListGrabStrategiesResponse {
    let id = object_id.clone();
    match plan_blocking(&shared, move |s, p| list_strategies(&p.ctx(&s.catalogue), &id)).await {
        Ok((list, _)) => {
            tracing::info!(object = %object_id, strategies = list.strategies.len(), "strategies listed");
            ListGrabStrategiesResponse {
                success: true,
                reason: String::new(),
                strategies: list.strategies.iter().map(|s| s.name.clone()).collect(),
                scores: list.strategies.iter().map(|s| s.manipulability).collect(),
            }
        }
        Err(e) => {
            tracing::info!(object = %object_id, reason = %e, "no strategy");
            ListGrabStrategiesResponse { success: false, reason: e.to_string(), strategies: vec![], scores: vec![] }
        }
    }
}

/// Where a drop request asks the object to go.
fn drop_place(use_place_position: bool, place_position: &Point, place_on_object: &str) -> DropPlace {
    if !place_on_object.is_empty() {
        DropPlace::On(place_on_object.to_owned())
    } else if use_place_position {
        DropPlace::Floor(Point3::new(place_position.x, place_position.y, place_position.z))
    } else {
        DropPlace::BelowHand
    }
}

fn point(p: &Point3<f64>) -> Point {
    Point { x: p.x, y: p.y, z: p.z }
}

/// `/arm_planner/list_drop_strategies`.
pub async fn list_drops(shared: Arc<Shared>, request: ListDropStrategiesRequest) -> ListDropStrategiesResponse {
    let place = drop_place(request.use_place_position, &request.place_position, &request.place_on_object);
    let id = request.object_id.clone();
    let asked = place.clone();
    match plan_blocking(&shared, move |s, p| list_drop_strategies(&p.ctx(&s.catalogue), &id, &asked)).await {
        Ok((DropOptions::Here { place_odom, strategies }, _)) => {
            tracing::info!(object = %request.object_id, ?place, ways = strategies.len(), "drop strategies listed");
            ListDropStrategiesResponse {
                success: true,
                strategies: strategies.iter().map(|s| s.name.clone()).collect(),
                scores: strategies.iter().map(|s| s.manipulability).collect(),
                place_position: point(&place_odom),
                ..Default::default()
            }
        }
        Ok((DropOptions::WalkFirst { place_odom, stand_odom, reason }, _)) => {
            tracing::info!(
                object = %request.object_id, ?place, x = stand_odom.x, y = stand_odom.y, %reason, "drop needs a walk first"
            );
            ListDropStrategiesResponse {
                success: true,
                place_position: point(&place_odom),
                walk_first: true,
                stand_position: point(&stand_odom),
                ..Default::default()
            }
        }
        Err(e) => {
            tracing::info!(object = %request.object_id, ?place, reason = %e, "no drop strategy");
            ListDropStrategiesResponse { success: false, reason: e.to_string(), ..Default::default() }
        }
    }
}

fn grab_result(plan: Option<&GrabPlan>, success: bool, reason: String) -> GrabResult {
    GrabResult {
        success,
        reason,
        arm: plan.map(|p| p.strategy.side.as_str().to_owned()).unwrap_or_default(),
        strategy: plan.map(|p| p.strategy.name.clone()).unwrap_or_default(),
        position_error_m: plan.map_or(0.0, |p| p.strategy.plan.contact_error.position_m),
        orientation_error_rad: plan.map_or(0.0, |p| p.strategy.plan.contact_error.orientation_rad),
    }
}

/// `/arm_planner/grab`.
pub async fn grab(
    shared: Arc<Shared>,
    goal: GrabGoal,
    mut cancel: watch::Receiver<bool>,
    feedback: mpsc::Sender<GrabFeedback>,
) -> Outcome<GrabResult> {
    let what = format!("GRAB of {}", goal.object_id);
    let claim = match shared.claim(Resource::Arms, &what) {
        Ok(c) => c,
        Err(busy) => return (GoalEndStatus::Aborted, grab_result(None, false, busy)),
    };
    let id = goal.object_id.clone();
    let strategy = (!goal.strategy.trim().is_empty()).then(|| goal.strategy.trim().to_owned());
    let planned = plan_blocking(&shared, move |s, p| plan_grab(&p.ctx(&s.catalogue), &id, strategy.as_deref())).await;
    let (plan, planning) = match planned {
        Ok(x) => x,
        Err(e) => {
            tracing::info!(object = %goal.object_id, reason = %e, "grab refused");
            return (GoalEndStatus::Aborted, grab_result(None, false, e.to_string()));
        }
    };
    let s = &plan.strategy;
    tracing::info!(
        object = %goal.object_id, strategy = %s.name, manipulability = s.manipulability,
        x = plan.grasp_point_base.x, y = plan.grasp_point_base.y, z = plan.grasp_point_base.z,
        duration_s = s.plan.trajectory.duration_s(), "grab planned"
    );
    let run = execute(&shared, &s.plan.trajectory, &s.plan.phases, &mut cancel, |phase, progress| {
        send(&feedback, GrabFeedback { phase: phase.to_owned(), progress });
        async {}
    })
    .await;
    let outcome = match run {
        Ok(MotionEnd::Done) => match confirm_grab(&shared, &planning, &plan) {
            Ok(()) => (GoalEndStatus::Succeeded, grab_result(Some(&plan), true, String::new())),
            Err(e) => (GoalEndStatus::Aborted, grab_result(Some(&plan), false, e.to_string())),
        },
        Ok(MotionEnd::Cancelled { at_s }) => {
            let holds = held_after_cancel(&shared, &planning, &plan, at_s);
            let phase = crate::node::motion::phase_at(&s.plan.phases, at_s);
            let reason = if holds {
                format!("cancelled during {phase}; the {} hand holds {}", s.side.as_str(), goal.object_id)
            } else {
                format!("cancelled during {phase}; nothing was grasped")
            };
            (GoalEndStatus::Canceled, grab_result(Some(&plan), false, reason))
        }
        Err(e) => (GoalEndStatus::Aborted, grab_result(Some(&plan), false, GoalFailure::from(e).to_string())),
    };
    drop(claim);
    outcome
}

/// Checks with the simulator's truth that the object came with the hand, and records the hold.
fn confirm_grab(shared: &Shared, planning: &Planning, plan: &GrabPlan) -> Result<(), GoalFailure> {
    let p = &planning.params;
    let id = &plan.held.object_id;
    let grasp_height = shared.catalogue.graspable(id).map(|m| m.grasp_height_m).map_err(RequestError::from)?;
    let before = &planning.snapshot;
    let after = shared.snapshot();
    let mp: &MotionPlan = &plan.strategy.plan;
    if p.use_sim_truth {
        if let (Some(b), Some(a), Some(base)) =
            (truth_grasp_point(before, id, grasp_height), truth_grasp_point(&after, id, grasp_height), before.truth_base)
        {
            let arm = planning.arms.arm(plan.strategy.side);
            let hand_moved = (arm.chain.forward(&mp.final_q).0.translation.vector - mp.contact_pose.translation.vector).norm();
            let moved = (a - b).norm();
            let believed = base * Point3::from(mp.contact_pose.translation.vector);
            let truth_contact_error_m = (believed - b).norm();
            tracing::info!(object = %id, truth_contact_error_m, object_moved_m = moved, hand_moved_m = hand_moved, "grab checked against truth");
            if moved < p.truth_follow_fraction * hand_moved {
                return Err(GoalFailure::Verify(format!(
                    "the gripper closed but {id} did not come with the hand (it moved {moved:.3} m, the hand {hand_moved:.3} m); \
                     the hand closed {truth_contact_error_m:.3} m from its grasp point"
                )));
            }
        }
    }
    shared.update_holdings(|st| st.holdings.grasped(plan.held.clone())).map_err(RequestError::from)?;
    tracing::info!(object = %id, hand = plan.strategy.side.as_str(), "object held");
    Ok(())
}

/// A gripper below this is closed, as the simulator counts it.
const GRIPPER_CLOSED_RAD: f64 = 0.15;
/// A closed hand this near the grasp point holds the object (the simulator's capture radius).
const HOLD_RADIUS_M: f64 = 0.04;

/// After a cancel: does the hand hold the object? The truth says, if there is one (the object moved with the
/// hand, or the hand is closed at its grasp point); else the plan's timing.
fn held_after_cancel(shared: &Shared, planning: &Planning, plan: &GrabPlan, at_s: f64) -> bool {
    let id = &plan.held.object_id;
    let side = plan.strategy.side;
    let grasp_height = shared.catalogue.graspable(id).map_or(0.0, |m| m.grasp_height_m);
    let after = shared.snapshot();
    let by_truth = (|| {
        if !planning.params.use_sim_truth {
            return None;
        }
        let b = truth_grasp_point(&planning.snapshot, id, grasp_height)?;
        let a = truth_grasp_point(&after, id, grasp_height)?;
        let base = after.truth_base?;
        let q = after.joints.arms_state().ok()?.of(side);
        let hand = base * Point3::from(planning.arms.arm(side).chain.forward(&q.0).0.translation.vector);
        Some((a - b).norm() > 0.005 || (q.1 < GRIPPER_CLOSED_RAD && (hand - a).norm() < HOLD_RADIUS_M))
    })();
    let holds = by_truth.unwrap_or_else(|| plan.strategy.plan.phase("close").is_some_and(|c| at_s >= c.end_s));
    if holds {
        if let Err(e) = shared.update_holdings(|st| st.holdings.grasped(plan.held.clone())) {
            tracing::warn!(error = %e, "hold not recorded");
        }
    }
    holds
}

fn drop_result(plan: Option<&DropPlan>, success: bool, reason: String) -> DropResult {
    DropResult {
        success,
        reason,
        arm: plan.map(|p| p.held.side.as_str().to_owned()).unwrap_or_default(),
        strategy: plan.map(|p| p.strategy.clone()).unwrap_or_default(),
        position_error_m: plan.map_or(0.0, |p| p.plan.contact_error.position_m),
        orientation_error_rad: plan.map_or(0.0, |p| p.plan.contact_error.orientation_rad),
    }
}

/// `/arm_planner/drop`.
pub async fn drop_object(
    shared: Arc<Shared>,
    goal: DropGoal,
    mut cancel: watch::Receiver<bool>,
    feedback: mpsc::Sender<DropFeedback>,
) -> Outcome<DropResult> {
    let what = format!("DROP of {}", goal.object_id);
    let claim = match shared.claim(Resource::Arms, &what) {
        Ok(c) => c,
        Err(busy) => return (GoalEndStatus::Aborted, drop_result(None, false, busy)),
    };
    let id = goal.object_id.clone();
    let place = drop_place(goal.use_place_position, &goal.place_position, "");
    let asked = place.clone();
    let strategy = Some(goal.strategy.clone()).filter(|s| !s.is_empty());
    let planned = plan_blocking(&shared, move |s, p| {
        plan_drop_request(&p.ctx(&s.catalogue), &id, &asked, strategy.as_deref())
    })
    .await;
    let (plan, planning) = match planned {
        Ok(x) => x,
        Err(e) => {
            tracing::info!(object = %goal.object_id, reason = %e, "drop refused");
            return (GoalEndStatus::Aborted, drop_result(None, false, e.to_string()));
        }
    };
    tracing::info!(
        object = %goal.object_id, hand = plan.held.side.as_str(), strategy = %plan.strategy,
        x = plan.landing_odom.x, y = plan.landing_odom.y,
        landing_error_m = plan.landing_error_m, duration_s = plan.plan.trajectory.duration_s(), "drop planned"
    );
    let run = execute(&shared, &plan.plan.trajectory, &plan.plan.phases, &mut cancel, |phase, progress| {
        send(&feedback, DropFeedback { phase: phase.to_owned(), progress });
        async {}
    })
    .await;
    let outcome = match run {
        Ok(MotionEnd::Done) => {
            record_release(&shared, &planning, &plan, &place);
            (GoalEndStatus::Succeeded, drop_result(Some(&plan), true, String::new()))
        }
        Ok(MotionEnd::Cancelled { at_s }) => {
            let phase = crate::node::motion::phase_at(&plan.plan.phases, at_s);
            let released = released_after_cancel(&shared, &plan, at_s);
            if released {
                record_release(&shared, &planning, &plan, &place);
            }
            let reason = if released {
                format!("cancelled during {phase}; {} was released", goal.object_id)
            } else {
                format!("cancelled during {phase}; the {} hand still holds {}", plan.held.side.as_str(), goal.object_id)
            };
            (GoalEndStatus::Canceled, drop_result(Some(&plan), false, reason))
        }
        Err(e) => (GoalEndStatus::Aborted, drop_result(Some(&plan), false, GoalFailure::from(e).to_string())),
    };
    drop(claim);
    outcome
}

fn released_after_cancel(shared: &Shared, plan: &DropPlan, at_s: f64) -> bool {
    let p = shared.params.current();
    let truth = shared.snapshot().truth_objects.get(&plan.held.object_id).copied();
    match truth {
        // Released objects stand on the floor; held ones hang from the hand.
        Some(pose) if p.use_sim_truth => pose.translation.z.abs() < 1e-3,
        _ => plan.plan.phase("open").is_some_and(|o| at_s >= o.end_s),
    }
}

/// Records that the object left the hand, where the plan put it, and logs where the truth says it is.
fn record_release(shared: &Shared, planning: &Planning, plan: &DropPlan, asked: &DropPlace) {
    let id = &plan.held.object_id;
    let half_height = shared.catalogue.graspable(id).map_or(0.0, |m| m.size_m[2] / 2.0);
    let now = shared.clock.now_ns();
    shared.update_holdings(|st| {
        st.holdings.released(id);
        // The sighting convention is the middle of the object's box.
        st.memory.placed(id, plan.landing_odom + Vector3::z() * half_height, now);
    });
    if planning.params.use_sim_truth {
        if let Some(pose) = shared.snapshot().truth_objects.get(id) {
            let t = pose.translation.vector;
            let target = match asked {
                DropPlace::Floor(p) => *p,
                DropPlace::BelowHand | DropPlace::On(_) => plan.landing_odom,
            };
            tracing::info!(
                object = %id, x = t.x, y = t.y, truth_landing_error_m = (t.xy() - target.coords.xy()).norm(),
                "drop checked against truth (odom frame = world frame up to drift)"
            );
        }
    }
    tracing::info!(object = %id, "object released");
}

/// `/arm_planner/move_head`.
pub async fn move_head(
    shared: Arc<Shared>,
    goal: MoveHeadGoal,
    mut cancel: watch::Receiver<bool>,
    feedback: mpsc::Sender<MoveHeadFeedback>,
) -> Outcome<MoveHeadResult> {
    let fail = |reason: String, pose: Option<(f64, f64)>| {
        let (pan_rad, tilt_rad) = pose.unwrap_or_default();
        (GoalEndStatus::Aborted, MoveHeadResult { success: false, reason, pan_rad, tilt_rad })
    };
    let claim = match shared.claim(Resource::Head, "a head motion") {
        Ok(c) => c,
        Err(busy) => return fail(busy, None),
    };
    let head_goal = HeadGoal { relative: goal.relative, pan_deg: goal.pan_deg, tilt_deg: goal.tilt_deg };
    let planned = plan_blocking(&shared, move |_, p| {
        let current = p.snapshot.joints.head()?;
        plan_head_goal(&p.arms.head, &current, &head_goal, &p.params)
    })
    .await;
    let ((traj, target), _) = match planned {
        Ok(x) => x,
        Err(e) => {
            tracing::info!(reason = %e, "head motion refused");
            return fail(e.to_string(), None);
        }
    };
    let run = execute(&shared, &traj, &[], &mut cancel, |_, progress| {
        send(&feedback, MoveHeadFeedback { progress });
        async {}
    })
    .await;
    let now = shared.joints().head().ok().map(|h| (h.pan_rad, h.tilt_rad));
    drop(claim);
    let (pan_rad, tilt_rad) = now.unwrap_or((target.pan_rad, target.tilt_rad));
    match run {
        Ok(MotionEnd::Done) => {
            (GoalEndStatus::Succeeded, MoveHeadResult { success: true, reason: String::new(), pan_rad, tilt_rad })
        }
        Ok(MotionEnd::Cancelled { .. }) => (
            GoalEndStatus::Canceled,
            MoveHeadResult { success: false, reason: "cancelled; the head holds where it is".into(), pan_rad, tilt_rad },
        ),
        Err(e) => fail(e.to_string(), Some((pan_rad, tilt_rad))),
    }
}

