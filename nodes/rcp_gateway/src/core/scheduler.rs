//! The motion scheduler: the robot-side queue, DIRECT and COMBINE, STOP, and what a motion's end sets going.
//!
//! Its rules:
//! 1. A queued motion starts once no queued or DIRECT motion runs, no DIRECT motion waits, and its body parts
//!    are free; queued motions thus run one at a time, in order.
//! 2. COMBINE starts at once beside whatever runs, and is refused when a body part it needs is busy.
//! 3. DIRECT interrupts the running and waiting DIRECT motions that share a body part with it, and starts once
//!    those have ended; the queue waits behind it.
//! 4. STOP (and DIRECT STOP) interrupts everything: the queue and the waiting DIRECT motions end at once, running
//!    motions are cancelled and answered when they end, and the robot is told to stop whatever it executes. The
//!    STOP is answered once all of them have ended and the robot confirmed it stands still.
//! 5. A queued motion that failed without being interrupted halts the queue behind it under `on_failure: halt`.
//! 6. A guarded motion (`... UNTIL DETECTED|LOST OBJECT(<id>)`) is cancelled once its guard holds, from the
//!    detection events, and completes `AT <x> <y> <yaw> <guard>`; one whose guard holds when it would start
//!    completes at once without moving.
//! 7. A time-tagged motion (`AT <t>`, `AFTER <s> SECONDS`) waits at the queue's head until the robot's clock reaches
//!    its time; the motions queued behind it wait with it.
//! 8. STOP <id> ends that one command: a waiting one at once, a running one at its nearest stable posture (the
//!    STOP is answered once it has ended). Nothing else is touched, and the queue goes on behind it.
//! 9. While the ground is silent (the robot side's link state is down), `on_link_loss` decides: `continue` changes
//!    nothing; `finish_current` starts no queued motion until the link is back (what runs ends as usual); `hold`
//!    also stops the running motions at their nearest stable posture, answered `KO ... LINK_LOST`, which never
//!    halts the queue. DIRECT and COMBINE, which only a robot-side operator can send then, start as always.
//! 10. A DROP with a target (`AT <x> <y>`, `ON OBJECT(<id>)`) first asks the robot how its arm can put the object
//!     there from where it stands. Out of reach, it walks (as a GOTO, within the same command, `STARTED` once) to
//!     the stance the robot names, and asks again; still out of reach then, it is refused. Then the strategy
//!     dialogue, as for a GRAB.
//!
//! The strategy dialogue of GRAB and DROP is a phase of a running motion: see [`strategy`]; guards are [`guards`].

mod guards;
mod strategy;
#[cfg(test)]
pub(in crate::core) use strategy::OFFERS_KEPT;

use std::collections::{BTreeSet, VecDeque};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rcp_protocol::encode::{Notification, QueueState, Reply, ReplyBody};
use rcp_protocol::{BodyPart, CommandId, Guard, KoCode, Motion, ObjectId};

use super::sessions::Sessions;
use super::{ko_body, Action, Refusal, RobotRequest, SessionId};
use crate::config::{FailurePolicy, GatewayConfig, LinkLossPolicy};
use crate::robot::{MotionFeedback, MotionGoal, MotionOutcome, RobotError, RobotView, Strategy};
use guards::{guard_holds, At};

/// Which command started a motion, which decides what it waits for and what its failure ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Queue,
    Direct,
    Combine,
}

/// What ended a running motion before it could end by itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Interruption {
    /// STOP, STOP <id> or a DIRECT motion: answered `INTERRUPTEDBY <id>`.
    By(CommandId),
    /// The ground went silent under `on_link_loss: hold`.
    LinkLoss,
}

impl Interruption {
    fn body(self) -> ReplyBody {
        match self {
            Interruption::By(id) => ReplyBody::InterruptedBy(id),
            Interruption::LinkLoss => ReplyBody::Ko {
                code: KoCode::LinkLost,
                text: "stopped at a stable posture: the ground went silent (on_link_loss: hold); send it again once the \
                       link is back"
                    .to_owned(),
            },
        }
    }
}

/// A motion not started yet.
#[derive(Debug)]
struct Pending {
    id: CommandId,
    session: SessionId,
    motion: Motion,
    guard: Option<Guard>,
    /// `AT` / `AFTER`: the robot time (ns since the epoch) before which it may not start.
    not_before_ns: Option<i64>,
}

#[derive(Debug)]
enum Phase {
    /// GRAB, DROP with a target: waiting for the strategy list.
    ListingStrategies,
    /// GRAB, DROP with a target: SELECT STRATEGY sent, waiting for USE STRATEGY.
    Choosing { strategies: Vec<String>, deadline: Instant },
    /// Goal sent, not yet accepted.
    Starting,
    /// Accepted and running.
    Active,
}

/// A motion started and not ended yet.
#[derive(Debug)]
struct Running {
    id: CommandId,
    session: SessionId,
    motion: Motion,
    origin: Origin,
    phase: Phase,
    interrupted_by: Option<Interruption>,
    cancel_sent: bool,
    last_progress: Option<Instant>,
    guard: Option<Guard>,
    /// The guard held: the motion was cancelled for it, and completes naming it.
    guard_fired: bool,
    /// `STARTED` has been sent (a DROP that walks first starts once, with its walk).
    started: bool,
    /// DROP with a target: the walk to where the arm reaches.
    approach: Approach,
    /// DROP with a target: where the robot planned to put the object.
    place: Option<[f64; 3]>,
}

/// A DROP's walk to where its arm reaches the place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Approach {
    /// None yet.
    None,
    /// The goal in flight is the walk.
    Walking,
    /// Walked once: the robot does not walk again for the same DROP.
    Walked,
}

impl Running {
    /// The goal that starts this motion with `strategy`.
    fn goal(&self, strategy: Option<String>) -> MotionGoal {
        MotionGoal { id: self.id, motion: self.motion.clone(), strategy, place: self.place }
    }
}

/// A STOP that is answered once every motion it ended has ended and the robot has confirmed it is still.
#[derive(Debug)]
struct PendingStop {
    id: CommandId,
    session: SessionId,
    waiting: Vec<CommandId>,
    /// The robot's answer to [`RobotRequest::StopRobot`], once it came.
    robot: Option<Result<(), RobotError>>,
}

/// Every motion the gateway knows of, from MOVE (or DIRECT, COMBINE) to its end.
#[derive(Debug)]
pub(super) struct Scheduler {
    config: Arc<GatewayConfig>,
    queue: VecDeque<Pending>,
    direct: Vec<Pending>,
    running: Vec<Running>,
    stops: Vec<PendingStop>,
    /// The objects in the camera's view now, from the detection events.
    visible: BTreeSet<ObjectId>,
    /// Where the robot was at the last event: what a guarded motion's end reports.
    at: Option<At>,
    /// The robot's clock at the last event (ns since the epoch), for time-tagged motions.
    robot_time_ns: Option<i64>,
    /// When the core last handed in "now": a time-tagged motion at the queue's head is looked at again
    /// [`TIMED_POLL`] after it (robot time may run faster than the wall, so no exact deadline is known).
    last_now: Option<Instant>,
    /// The ground is silent and `on_link_loss` holds the queue (rule 9).
    link_hold: bool,
    /// What the robot offered the latest GRABs (QUERY STRATEGY), oldest first.
    offers: VecDeque<(CommandId, Vec<Strategy>)>,
}

/// How often a time-tagged motion waiting at the queue's head is looked at.
const TIMED_POLL: Duration = Duration::from_millis(20);

impl Scheduler {
    pub(super) fn new(config: Arc<GatewayConfig>) -> Self {
        Scheduler {
            config,
            queue: VecDeque::new(),
            direct: Vec::new(),
            running: Vec::new(),
            stops: Vec::new(),
            visible: BTreeSet::new(),
            at: None,
            robot_time_ns: None,
            last_now: None,
            link_hold: false,
            offers: VecDeque::new(),
        }
    }

    /// The robot's clock now, and the gateway's: a time-tagged motion may become due.
    pub(super) fn set_time(&mut self, robot_time_ns: Option<i64>, now: Option<Instant>) {
        if robot_time_ns.is_some() {
            self.robot_time_ns = robot_time_ns;
        }
        if now.is_some() {
            self.last_now = now;
        }
    }

    /// The robot side's view of the link changed (rule 9): returns what the robot does about it, for the
    /// notification's text, when the policy does anything.
    pub(super) fn link_changed(&mut self, up: bool, sessions: &mut Sessions, out: &mut Vec<Action>) -> Option<String> {
        let policy = self.config.on_link_loss;
        if policy == LinkLossPolicy::Continue {
            return None;
        }
        if up {
            if !std::mem::take(&mut self.link_hold) {
                return None;
            }
            let waiting = self.queue.len();
            self.pump(sessions, out);
            return Some(format!("the queue goes on ({waiting} waiting)"));
        }
        if std::mem::replace(&mut self.link_hold, true) {
            return None;
        }
        let action = match policy {
            LinkLossPolicy::Hold => {
                let ids: Vec<CommandId> = self.running.iter().map(|r| r.id).collect();
                self.interrupt(&ids, Interruption::LinkLoss, sessions, out);
                format!("stopping {} running motion(s) at a stable posture", ids.len())
            }
            _ => {
                let running = self.running.iter().filter(|r| r.origin != Origin::Combine).count();
                format!("{running} running motion(s) may end")
            }
        };
        Some(format!(
            "{action}, {} queued wait for the link (on_link_loss: {})",
            self.queue.len(),
            policy.name()
        ))
    }

    /// When to look again at a time-tagged motion waiting at the queue's head.
    pub(super) fn next_timed_check(&self) -> Option<Instant> {
        let waiting = self.queue.front().is_some_and(|p| p.not_before_ns.is_some());
        waiting.then(|| self.last_now.map(|t| t + TIMED_POLL)).flatten()
    }

    /// Notes where the robot is now (its estimate), for the end of a guarded motion.
    pub(super) fn robot_at(&mut self, view: &dyn RobotView) {
        if let Some(p) = view.pose_estimate() {
            let yaw_deg = view.heading_rad().unwrap_or(0.0).to_degrees();
            self.at = Some(At { x_m: p.x_m, y_m: p.y_m, yaw_deg });
        }
        self.set_time(view.robot_time_ns(), None);
    }

    /// Motions waiting in the queue.
    pub(super) fn queued(&self) -> usize {
        self.queue.len()
    }

    /// A plain motion: into the queue, while it has room.
    pub(super) fn enqueue(
        &mut self,
        session: SessionId,
        id: CommandId,
        motion: Motion,
        guard: Option<Guard>,
        not_before_ns: Option<i64>,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        if self.queue.len() >= self.config.queue_capacity {
            let text = format!("the queue holds its maximum of {} motions", self.config.queue_capacity);
            return Err(Refusal::new(KoCode::QueueFull, text));
        }
        self.queue.push_back(Pending { id, session, motion, guard, not_before_ns });
        sessions.reply(out, session, Reply { id, body: ReplyBody::Queued });
        self.pump(sessions, out);
        Ok(())
    }

    /// COMBINE: starts beside what runs (rule 2).
    pub(super) fn combine(
        &mut self,
        session: SessionId,
        id: CommandId,
        motion: Motion,
        guard: Option<Guard>,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let busy = self.running.iter().map(|r| (r.id, &r.motion)).chain(self.direct.iter().map(|p| (p.id, &p.motion)));
        for (other, other_motion) in busy {
            if let Some(part) = shared_part(&motion, other_motion) {
                let text = format!("{} needs the {part}, used by {} (command {other})", motion.name(), other_motion.name());
                return Err(Refusal::new(KoCode::BodyBusy, text));
            }
        }
        self.begin(Pending { id, session, motion, guard, not_before_ns: None }, Origin::Combine, sessions, out);
        Ok(())
    }

    /// DIRECT of a motion: ends what needs its body parts, then starts (rule 3).
    pub(super) fn direct(
        &mut self,
        session: SessionId,
        id: CommandId,
        motion: Motion,
        guard: Option<Guard>,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        self.preempt(id, &motion, sessions, out);
        self.direct.push(Pending { id, session, motion, guard, not_before_ns: None });
        self.pump(sessions, out);
    }

    /// STOP / DIRECT STOP (rule 4): everything queued ends now, everything running is cancelled and answered when
    /// it ends, and the robot is told to stop whatever it executes, including motions this gateway never started
    /// (a predecessor's, or a planner's own). The STOP completes once nothing it ended is still running and the
    /// robot has confirmed that it stands still; when it cannot confirm that, the STOP is answered with the KO.
    pub(super) fn stop(&mut self, session: SessionId, stop: CommandId, sessions: &mut Sessions, out: &mut Vec<Action>) {
        for pending in std::mem::take(&mut self.queue).into_iter().chain(std::mem::take(&mut self.direct)) {
            sessions.reply(out, pending.session, Reply { id: pending.id, body: ReplyBody::InterruptedBy(stop) });
        }
        let ids: Vec<CommandId> = self.running.iter().map(|r| r.id).collect();
        let waiting = self.interrupt(&ids, Interruption::By(stop), sessions, out);
        out.push(Action::Robot(RobotRequest::StopRobot { id: stop }));
        self.stops.push(PendingStop { id: stop, session, waiting, robot: None });
        self.pump(sessions, out);
    }

    /// STOP <id> (rule 6): ends one command. Queued or waiting, it is answered `INTERRUPTEDBY` at once; running,
    /// it is cancelled and the STOP is answered once it has ended. Returns `false` when the scheduler does not
    /// hold `target` (the core then looks among its other commands).
    pub(super) fn stop_one(
        &mut self,
        stop: CommandId,
        session: SessionId,
        target: CommandId,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) -> bool {
        let waiting = self.queue.iter().position(|p| p.id == target).and_then(|i| self.queue.remove(i)).or_else(|| {
            let i = self.direct.iter().position(|p| p.id == target)?;
            Some(self.direct.remove(i))
        });
        if let Some(pending) = waiting {
            sessions.reply(out, pending.session, Reply { id: pending.id, body: ReplyBody::InterruptedBy(stop) });
            sessions.reply(out, session, Reply::completed(stop, None));
            self.pump(sessions, out);
            return true;
        }
        if !self.running.iter().any(|r| r.id == target) {
            return false;
        }
        let waiting = self.interrupt(&[target], Interruption::By(stop), sessions, out);
        // No robot-wide stop: the other motions (a COMBINEd head motion, say) go on.
        self.stops.push(PendingStop { id: stop, session, waiting, robot: Some(Ok(())) });
        self.answer_stops(sessions, out);
        self.pump(sessions, out);
        true
    }

    /// QUERY QUEUE: the running motions (in the order they started), then the waiting DIRECT motions, then the
    /// queue in order.
    pub(super) fn entries(&self) -> Vec<(CommandId, QueueState)> {
        let running = self.running.iter().map(|r| (r.id, QueueState::Started));
        let waiting = self.direct.iter().chain(&self.queue).map(|p| (p.id, QueueState::Queued));
        running.chain(waiting).collect()
    }

    /// The planner accepted the goal: the motion has started.
    pub(super) fn on_accepted(&mut self, id: CommandId, sessions: &mut Sessions, out: &mut Vec<Action>) {
        if let Some(r) = self.running.iter_mut().find(|r| r.id == id) {
            r.phase = Phase::Active;
            if !std::mem::replace(&mut r.started, true) {
                sessions.reply(out, r.session, Reply { id, body: ReplyBody::Started });
            }
        }
    }

    /// Progress, passed on at most once per `progress_interval_s` per motion.
    pub(super) fn on_feedback(
        &mut self,
        id: CommandId,
        feedback: MotionFeedback,
        now: Instant,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        let interval = Duration::from_secs_f64(self.config.progress_interval_s.max(0.0));
        let Some(r) = self.running.iter_mut().find(|r| r.id == id) else { return };
        if r.last_progress.is_some_and(|last| now.duration_since(last) < interval) {
            return;
        }
        r.last_progress = Some(now);
        let notification = Notification::Progress { command: id, fraction: feedback.fraction, text: feedback.text };
        sessions.notify(out, None, Some(id), &notification);
    }

    /// The motion ended: answered, a failure may halt the queue (rule 5), STOPs may complete, and whatever waited
    /// for its body parts may start.
    pub(super) fn on_finished(
        &mut self,
        id: CommandId,
        outcome: MotionOutcome,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        let Some(index) = self.running.iter().position(|r| r.id == id) else { return };
        if self.walked_to_drop(index, &outcome, out) {
            return;
        }
        let r = self.running.remove(index);
        // Stopped for its guard (or ending on its own as the cancel went out): it did what was asked.
        let for_guard = r.guard_fired && matches!(outcome, Ok(_) | Err(RobotError::Cancelled));
        let failed = outcome.is_err() && r.interrupted_by.is_none() && !for_guard;
        let body = match (outcome, r.interrupted_by) {
            _ if for_guard => self.guard_completion(&r),
            (Ok(result), _) => ReplyBody::Completed(result),
            (Err(_), Some(by)) => by.body(),
            (Err(e), None) => ko_body(&e),
        };
        sessions.reply(out, r.session, Reply { id, body });
        if failed {
            self.failed(&r, sessions, out);
        }
        self.ended(id, sessions, out);
        self.pump(sessions, out);
    }

    /// A DROP's walk to its stance ended well (and nothing stopped it): the DROP asks again how to put the object
    /// down, from where it now stands. Returns whether that is what happened.
    fn walked_to_drop(&mut self, index: usize, outcome: &MotionOutcome, out: &mut Vec<Action>) -> bool {
        let r = &mut self.running[index];
        if r.approach != Approach::Walking || outcome.is_err() || r.interrupted_by.is_some() || r.guard_fired {
            return false;
        }
        let Motion::Drop { object, target: Some(target) } = &r.motion else { return false };
        r.approach = Approach::Walked;
        r.phase = Phase::ListingStrategies;
        r.cancel_sent = false;
        let (id, object, target) = (r.id, object.clone(), target.clone());
        out.push(Action::Robot(RobotRequest::ListDropStrategies { id, object, target }));
        true
    }

    /// The robot's answer to a STOP's request to stop everything.
    pub(super) fn on_robot_stopped(
        &mut self,
        id: CommandId,
        result: Result<(), RobotError>,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) {
        if let Some(stop) = self.stops.iter_mut().find(|s| s.id == id) {
            stop.robot = Some(result);
        }
        self.answer_stops(sessions, out);
    }

    /// For shutdown: what waits is refused, what runs is cancelled (its end goes nowhere).
    pub(super) fn shutdown(&mut self, sessions: &mut Sessions, out: &mut Vec<Action>) {
        for pending in std::mem::take(&mut self.queue).into_iter().chain(std::mem::take(&mut self.direct)) {
            sessions.reply(out, pending.session, Reply::ko(pending.id, KoCode::ShuttingDown, "the gateway is shutting down"));
        }
        for r in &mut self.running {
            if !r.cancel_sent && matches!(r.phase, Phase::Starting | Phase::Active) {
                r.cancel_sent = true;
                out.push(Action::Robot(RobotRequest::CancelMotion { id: r.id }));
            }
        }
    }

    /// Starts whatever may start (rules 1 and 3): pending DIRECT motions whose body parts are free, then the
    /// queue's head once no queued or direct motion runs and its body parts are free (and the next, when a guard
    /// that already held ended it at once).
    pub(super) fn pump(&mut self, sessions: &mut Sessions, out: &mut Vec<Action>) {
        let mut index = 0;
        while index < self.direct.len() {
            if self.running.iter().any(|r| shared_part(&self.direct[index].motion, &r.motion).is_some()) {
                index += 1;
            } else {
                let pending = self.direct.remove(index);
                self.begin(pending, Origin::Direct, sessions, out);
            }
        }
        loop {
            if !self.direct.is_empty() || self.running.iter().any(|r| r.origin != Origin::Combine) {
                return;
            }
            let Some(head) = self.queue.front() else { return };
            if self.link_hold {
                return;
            }
            if self.running.iter().any(|r| shared_part(&head.motion, &r.motion).is_some()) {
                return;
            }
            // AT / AFTER: not before its time by the robot's clock (the queue behind it waits too).
            if head.not_before_ns.is_some_and(|t| self.robot_time_ns.is_none_or(|now| now < t)) {
                return;
            }
            let Some(pending) = self.queue.pop_front() else { return };
            self.begin(pending, Origin::Queue, sessions, out);
        }
    }

    /// A GRAB, or a DROP with a target, first asks for its strategies; every other motion sends its goal. A motion
    /// whose guard already holds (the object it is to walk until seeing is in view) completes at once, without
    /// moving.
    fn begin(&mut self, pending: Pending, origin: Origin, sessions: &mut Sessions, out: &mut Vec<Action>) {
        let Pending { id, session, motion, guard, .. } = pending;
        let mut running = Running {
            id,
            session,
            motion,
            origin,
            phase: Phase::Starting,
            interrupted_by: None,
            cancel_sent: false,
            last_progress: None,
            guard,
            guard_fired: false,
            started: false,
            approach: Approach::None,
            place: None,
        };
        if running.guard.as_ref().is_some_and(|g| guard_holds(g, &self.visible)) {
            running.guard_fired = true;
            let body = self.guard_completion(&running);
            sessions.reply(out, session, Reply { id, body });
            self.ended(id, sessions, out);
            return;
        }
        match &running.motion {
            Motion::Grab { object } => {
                out.push(Action::Robot(RobotRequest::ListStrategies { id, object: object.clone() }));
                running.phase = Phase::ListingStrategies;
            }
            Motion::Drop { object, target: Some(target) } => {
                let (object, target) = (object.clone(), target.clone());
                out.push(Action::Robot(RobotRequest::ListDropStrategies { id, object, target }));
                running.phase = Phase::ListingStrategies;
            }
            _ => out.push(Action::Robot(RobotRequest::StartMotion(running.goal(None)))),
        }
        self.running.push(running);
    }

    /// A motion that was not stopped failed: with `on_failure: halt` the queue behind it is refused, so nothing
    /// that depended on it runs (a GRAB after its GOTO). Only a queued motion halts the queue: DIRECT and COMBINE
    /// motions were never part of its order.
    fn failed(&mut self, motion: &Running, sessions: &mut Sessions, out: &mut Vec<Action>) {
        if motion.origin != Origin::Queue || self.config.on_failure != FailurePolicy::Halt {
            return;
        }
        let failed = motion.id;
        for pending in std::mem::take(&mut self.queue) {
            sessions.reply(out, pending.session, Reply::ko(pending.id, KoCode::Aborted, format!("after {failed} failed")));
        }
    }

    /// A DIRECT motion ends the running and pending-direct motions that need its body parts.
    fn preempt(&mut self, by: CommandId, motion: &Motion, sessions: &mut Sessions, out: &mut Vec<Action>) {
        let mut index = 0;
        while index < self.direct.len() {
            if shared_part(motion, &self.direct[index].motion).is_some() {
                let pending = self.direct.remove(index);
                sessions.reply(out, pending.session, Reply { id: pending.id, body: ReplyBody::InterruptedBy(by) });
            } else {
                index += 1;
            }
        }
        let ids: Vec<CommandId> =
            self.running.iter().filter(|r| shared_part(motion, &r.motion).is_some()).map(|r| r.id).collect();
        self.interrupt(&ids, Interruption::By(by), sessions, out);
    }

    /// Marks running motions as interrupted and cancels them; returns those whose end is still to come.
    fn interrupt(
        &mut self,
        ids: &[CommandId],
        by: Interruption,
        sessions: &mut Sessions,
        out: &mut Vec<Action>,
    ) -> Vec<CommandId> {
        let mut waiting = Vec::new();
        let mut ended_now = Vec::new();
        for r in self.running.iter_mut().filter(|r| ids.contains(&r.id)) {
            r.interrupted_by.get_or_insert(by);
            match r.phase {
                Phase::Choosing { .. } => ended_now.push(r.id),
                Phase::ListingStrategies => waiting.push(r.id),
                Phase::Starting | Phase::Active => {
                    if !r.cancel_sent {
                        r.cancel_sent = true;
                        out.push(Action::Robot(RobotRequest::CancelMotion { id: r.id }));
                    }
                    waiting.push(r.id);
                }
            }
        }
        for id in ended_now {
            if let Some(index) = self.running.iter().position(|r| r.id == id) {
                let r = self.running.remove(index);
                let by = r.interrupted_by.unwrap_or(by);
                sessions.reply(out, r.session, Reply { id, body: by.body() });
                self.ended(id, sessions, out);
            }
        }
        waiting
    }

    /// A motion has ended: STOPs waiting only for it may be answered.
    fn ended(&mut self, id: CommandId, sessions: &mut Sessions, out: &mut Vec<Action>) {
        for stop in &mut self.stops {
            stop.waiting.retain(|w| *w != id);
        }
        self.answer_stops(sessions, out);
    }

    /// Answers the STOPs whose motions have all ended and whose robot stop has been confirmed (or refused).
    fn answer_stops(&mut self, sessions: &mut Sessions, out: &mut Vec<Action>) {
        let (done, pending): (Vec<PendingStop>, Vec<PendingStop>) =
            std::mem::take(&mut self.stops).into_iter().partition(|s| s.waiting.is_empty() && s.robot.is_some());
        self.stops = pending;
        for stop in done {
            let body = match stop.robot {
                Some(Err(e)) => ko_body(&e),
                _ => ReplyBody::Completed(None),
            };
            sessions.reply(out, stop.session, Reply { id: stop.id, body });
        }
    }
}

/// The first body part both motions need, if any.
fn shared_part(a: &Motion, b: &Motion) -> Option<BodyPart> {
    a.body_parts().iter().copied().find(|part| b.body_parts().contains(part))
}
