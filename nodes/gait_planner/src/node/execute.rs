//! A motion from its accepted goal to its outcome: the route's sessions one after the other (a GOTO re-plans
//! between primitives when its target was seen elsewhere), each driven on the robot by [`Drive`].

use tokio::sync::{mpsc, watch};

use super::actions::{Outcome, Progress};
use super::drive::{Drive, SessionEnd};
use super::state::{lock, start_session, PreparedMotion, Shared};
use super::GoalFailure;
use crate::knowledge::Knowledge;
use crate::node_params::GaitNodeParams;
use crate::plan::{GaitPlanner, Plan};
use crate::request::{self, range_and_bearing, Route};
use crate::session::{body_from_pelvis, Session};

/// How a motion that did not fail ended.
enum Ended {
    /// At the end of its route; `note` says anything the operator should know.
    Completed { note: String },
    /// Stopped at the nearest stable posture by a cancel.
    Cancelled { note: String },
}

/// Runs a motion to its end and says how it ended.
pub(super) async fn execute(
    shared: &Shared,
    motion: PreparedMotion,
    mut cancel: watch::Receiver<bool>,
    progress: mpsc::Sender<Progress>,
) -> Outcome {
    let PreparedMotion { params, planner, mut route, mut session } = motion;
    let mut steps_before = 0usize;
    let outcome = loop {
        let Some((s, first)) = session.take() else {
            break Ok(Ended::Completed { note: String::new() });
        };
        let mut drive = Drive::new(shared, &params, &planner, s, first, steps_before);
        match drive.run(&route, &mut cancel, &progress).await {
            Ok(SessionEnd::Finished { cancelled, note, steps_done }) => {
                if cancelled {
                    break Ok(Ended::Cancelled { note });
                }
                let distance_remaining_m = remaining_m(shared, &params, &route);
                let _ = progress.try_send(Progress { steps_done, steps_total: steps_done, distance_remaining_m });
                break Ok(Ended::Completed { note });
            }
            Ok(SessionEnd::Replan { steps_done }) => {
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
        Ok(Ended::Cancelled { note }) => {
            Outcome { success: false, cancelled: true, reason: format!("cancelled: {note}"), pose, distance_to_target_m }
        }
        Ok(Ended::Completed { note }) => {
            let reason = match &route.target {
                Some(t) => format!("reached {}{}", t.describe(), if note.is_empty() { String::new() } else { format!("; {note}") }),
                None => note,
            };
            Outcome { success: true, cancelled: false, reason, pose, distance_to_target_m }
        }
        Err(e) => Outcome { success: false, cancelled: false, reason: e.reason(), pose, distance_to_target_m },
    }
}

/// GOTO feedback: from the estimated body pose to where the route stops (for an object, the approach distance
/// from it as known now); 0 for walks and turns.
pub(super) fn remaining_m(shared: &Shared, params: &GaitNodeParams, route: &Route) -> f64 {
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
fn replan(
    shared: &Shared,
    params: &GaitNodeParams,
    planner: &GaitPlanner,
    route: &Route,
) -> Result<(Route, Option<(Session, Plan)>), GoalFailure> {
    let q = shared.measured()?.q;
    let pelvis = shared.pelvis_pose()?;
    let body = body_from_pelvis(&params.gait, &pelvis);
    let knowledge = lock(&shared.knowledge);
    let target = match route.target.as_ref() {
        Some(t) => updated_target(t, &knowledge),
        None => return Ok((route.clone(), None)),
    };
    let next = request::route_to(target, &body, &knowledge, &params.route())?;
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
