//! Guarded motions (rule 6): the objects in view, from the detection events; a running motion whose guard now
//! holds is cancelled and completes `AT <x> <y> <yaw> <guard>`, from the robot's estimate.

use std::collections::BTreeSet;

use rcp_protocol::encode::{Reply, ReplyBody};
use rcp_protocol::{Guard, ObjectId};

use super::{Phase, Running, Scheduler};
use crate::core::sessions::Sessions;
use crate::core::{Action, RobotRequest};

/// The robot's estimated pose, as a guarded motion's `COMPLETED AT <x> <y> <yaw>` gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct At {
    pub(super) x_m: f64,
    pub(super) y_m: f64,
    pub(super) yaw_deg: f64,
}

impl Scheduler {
    /// An object came into view (`in_view`) or left it: the running motions whose guard now holds are cancelled
    /// (they stop at the nearest stable posture) and complete naming the guard; one still choosing its strategy
    /// ends at once.
    pub(in crate::core) fn seen(&mut self, object: &ObjectId, in_view: bool, sessions: &mut Sessions, out: &mut Vec<Action>) {
        if in_view {
            self.visible.insert(object.clone());
        } else {
            self.visible.remove(object);
        }
        let mut ended_now = Vec::new();
        for r in &mut self.running {
            let holds = r.guard.as_ref().is_some_and(|g| g.object() == object && guard_holds(g, &self.visible));
            if !holds || r.guard_fired || r.interrupted_by.is_some() {
                continue;
            }
            r.guard_fired = true;
            match r.phase {
                Phase::Starting | Phase::Active => {
                    if !r.cancel_sent {
                        r.cancel_sent = true;
                        out.push(Action::Robot(RobotRequest::CancelMotion { id: r.id }));
                    }
                }
                // Not moving yet: nothing to stop.
                Phase::Choosing { .. } | Phase::ListingStrategies => ended_now.push(r.id),
            }
        }
        for id in ended_now {
            if let Some(index) = self.running.iter().position(|r| r.id == id) {
                let r = self.running.remove(index);
                let body = self.guard_completion(&r);
                sessions.reply(out, r.session, Reply { id, body });
                self.ended(id, sessions, out);
            }
        }
        self.pump(sessions, out);
    }

    /// `COMPLETED AT <x> <y> <yaw> UNTIL ...` of a motion whose guard held.
    pub(super) fn guard_completion(&self, r: &Running) -> ReplyBody {
        let guard = r.guard.as_ref().map(ToString::to_string).unwrap_or_default();
        let result = match self.at {
            Some(At { x_m, y_m, yaw_deg }) => format!("AT {x_m:.3} {y_m:.3} {yaw_deg:.1} {guard}"),
            None => guard,
        };
        ReplyBody::Completed(Some(result))
    }
}

/// Whether the guard holds with `visible` in view.
pub(super) fn guard_holds(guard: &Guard, visible: &BTreeSet<ObjectId>) -> bool {
    match guard {
        Guard::Detected(object) => visible.contains(object),
        Guard::Lost(object) => !visible.contains(object),
    }
}
