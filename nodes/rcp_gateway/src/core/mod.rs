//! The gateway's sans-IO state machine: sessions, the control lock, the robot-side queue, STOP / DIRECT / COMBINE,
//! the strategy dialogue, parameters, queries and notifications. Lines, robot replies and "now" go in; lines to
//! send, sessions to close and robot requests come out. The socket, the robot and the clock are the server's.
//!
//! [`GatewayCore`] reads each line and hands the command to the part that owns it:
//! - [`contract`]: the values exchanged with the shell ([`Action`], [`RobotRequest`], [`RobotReply`]);
//! - `sessions`: CONNECT and profiles, the control lock, subscriptions, idle expiry, resumption, and the delivery
//!   of every line;
//! - `scheduler`: the queue, DIRECT, COMBINE and STOP, and GRAB's strategy dialogue (`scheduler::strategy`);
//! - `params`: QUERY PARAM and SET through the name map;
//! - `queries`: QUERY SENSOR, QUERY POSITION and POSITION.

mod contract;
mod params;
mod queries;
mod scheduler;
mod sessions;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rcp_protocol::encode::{LinkStatus, Notification, Reply, ReplyBody};
use rcp_protocol::{parse_tagged_line, Command, CommandId, FrameEvent, KoCode};
use tracing::warn;

pub use contract::{Action, Certificate, CloseReason, RobotReply, RobotRequest, SessionId};

use crate::config::GatewayConfig;
use crate::limits::PeerPenalties;
use crate::robot::{ParamKind, ParamValue, PoseEstimate, RobotError, RobotEvent, RobotView};
use scheduler::Scheduler;
use sessions::{Connected, Sessions};

/// Why a command is answered `KO` at once, before anything else happens: the code and the text after it.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Refusal {
    code: KoCode,
    text: String,
}

impl Refusal {
    fn new(code: KoCode, text: impl Into<String>) -> Self {
        Refusal { code, text: text.into() }
    }
}

/// A one-shot robot request whose answer is still to come, and what its reply needs then.
#[derive(Debug)]
enum PendingOp {
    GetParam { session: SessionId, name: String, kind: ParamKind },
    SetParam { session: SessionId, name: String, value: ParamValue },
    SetPose { session: SessionId, fused: PoseEstimate },
}

impl PendingOp {
    fn session(&self) -> SessionId {
        match self {
            PendingOp::GetParam { session, .. } | PendingOp::SetParam { session, .. } | PendingOp::SetPose { session, .. } => *session,
        }
    }
}

/// A CONNECT with a secret from a penalised peer address, checked when it is due.
#[derive(Debug)]
struct DelayedConnect {
    due: Instant,
    session: SessionId,
    id: CommandId,
    profile: String,
    secret: Option<String>,
    resume: Option<String>,
}

/// The gateway's state. Every method appends what must happen to `out`, in order.
#[derive(Debug)]
pub struct GatewayCore {
    config: Arc<GatewayConfig>,
    next_command: u64,
    sessions: Sessions,
    scheduler: Scheduler,
    ops: HashMap<CommandId, PendingOp>,
    /// Entries of `ops` by session, for `max_inflight`.
    inflight: HashMap<SessionId, usize>,
    penalties: PeerPenalties,
    delayed: Vec<DelayedConnect>,
    shutting_down: bool,
    /// When to look again whether the robot should ask for a fix (`queries`), while a session holds control.
    position_check_due: Option<Instant>,
    /// When the robot last asked for one.
    position_asked: Option<Instant>,
}

impl GatewayCore {
    /// A core with no session.
    pub fn new(config: Arc<GatewayConfig>) -> Self {
        let penalties = PeerPenalties::new(
            config.max_bad_secrets,
            Duration::from_secs_f64(config.bad_secret_delay_s.max(0.0)),
            Duration::from_secs_f64(config.bad_secret_max_delay_s.max(0.0)),
        );
        GatewayCore {
            sessions: Sessions::new(config.clone()),
            scheduler: Scheduler::new(config.clone()),
            config,
            next_command: 1,
            ops: HashMap::new(),
            inflight: HashMap::new(),
            penalties,
            delayed: Vec::new(),
            shutting_down: false,
            position_check_due: None,
            position_asked: None,
        }
    }

    /// Commands of `session` waiting on the robot.
    pub fn inflight(&self, session: SessionId) -> usize {
        self.inflight.get(&session).copied().unwrap_or(0)
    }

    /// Registers a one-shot robot request of `op`'s session, unless it already has `max_inflight` of them.
    fn begin_op(&mut self, id: CommandId, op: PendingOp) -> Result<(), Refusal> {
        let count = self.inflight.entry(op.session()).or_default();
        if *count >= self.config.max_inflight {
            let text = format!("{} commands of this session wait on the robot; send it again once some are answered", *count);
            return Err(Refusal::new(KoCode::Busy, text));
        }
        *count += 1;
        self.ops.insert(id, op);
        Ok(())
    }

    /// The robot answered `id`: its op, no longer in flight.
    fn end_op(&mut self, id: CommandId) -> Option<PendingOp> {
        let op = self.ops.remove(&id)?;
        let session = op.session();
        if let Some(count) = self.inflight.get_mut(&session) {
            *count = count.saturating_sub(1);
            if *count == 0 {
                self.inflight.remove(&session);
            }
        }
        Some(op)
    }

    /// Sessions open now.
    pub fn session_count(&self) -> usize {
        self.sessions.len()
    }

    /// The session holding the control lock.
    pub fn controller(&self) -> Option<SessionId> {
        self.sessions.controller()
    }

    /// Motions waiting in the queue.
    pub fn queued(&self) -> usize {
        self.scheduler.queued()
    }

    /// A new connection from `peer`: gives it an id and sends the greeting (and may close the oldest session
    /// still waiting for CONNECT, see `sessions`).
    pub fn open_session(&mut self, now: Instant, peer: SocketAddr, out: &mut Vec<Action>) -> SessionId {
        self.sessions.open(now, peer, None, out)
    }

    /// A new TLS connection whose client certificate was verified: as [`open_session`](Self::open_session), and
    /// a certificate mapped to a profile makes `CONNECT <profile>` need no secret.
    pub fn open_certified_session(
        &mut self,
        now: Instant,
        peer: SocketAddr,
        certificate: Certificate,
        out: &mut Vec<Action>,
    ) -> SessionId {
        self.sessions.open(now, peer, Some(certificate), out)
    }

    /// The robot's clock now (ns since the epoch; `None`: not known), for `SUBSCRIBE TIME`. The entry points that
    /// are given the robot's view read it themselves.
    pub fn set_robot_time(&mut self, ns: Option<i64>) {
        self.sessions.set_robot_time(ns);
        self.scheduler.set_time(ns, None);
    }

    /// Where the robot is and its clock, for what the robot's answers and events set going.
    fn observe(&mut self, view: &dyn RobotView) {
        self.scheduler.robot_at(view);
        self.sessions.set_robot_time(view.robot_time_ns());
    }

    /// One framed line (or overlong report) from a connection: its session's, or nobody's once the session moved
    /// to another connection (`sessions`, on resuming).
    pub fn on_line(&mut self, connection: SessionId, event: FrameEvent, now: Instant, view: &dyn RobotView, out: &mut Vec<Action>) {
        let Some(session) = self.sessions.session_of(connection) else { return };
        self.sessions.set_robot_time(view.robot_time_ns());
        self.scheduler.set_time(None, Some(now));
        let id = CommandId(self.next_command);
        self.next_command += 1;
        let bytes = match event {
            FrameEvent::Overlong { len } => {
                self.sessions.received(session, id, None, now);
                out.push(Action::Received { session: connection, command: id, text: format!("<line of {len}+ bytes discarded>") });
                let text = format!("line over {} bytes, discarded up to its newline", self.config.max_line_bytes);
                self.sessions.reply(out, session, Reply::ko(id, KoCode::LineTooLong, text));
                return;
            }
            FrameEvent::Line(bytes) => bytes,
        };
        let (parsed, tag) = if bytes.len() > self.config.max_line_bytes {
            (Err(rcp_protocol::ParseError::TooLong { len: bytes.len(), max: self.config.max_line_bytes }), None)
        } else {
            parse_tagged_line(&bytes)
        };
        self.sessions.received(session, id, tag, now);
        // A secret must not reach the transcript (and through it, bags), however the CONNECT was typed.
        let (text, connect_like) = match rcp_protocol::redact(&String::from_utf8_lossy(&bytes)) {
            std::borrow::Cow::Borrowed(line) => (line.to_owned(), false),
            std::borrow::Cow::Owned(redacted) => (redacted, true),
        };
        out.push(Action::Received { session: connection, command: id, text });
        if self.shutting_down {
            self.sessions.reply(out, session, Reply::ko(id, KoCode::ShuttingDown, "the gateway is shutting down"));
            return;
        }
        match parsed {
            // A parse error quotes the words it stumbled on, which in a CONNECT may be the secret: not echoed.
            Err(e) if connect_like => {
                let text = "CONNECT <profile> [<secret>]: the line does not follow the grammar";
                self.sessions.reply(out, session, Reply::ko(id, e.code(), text));
            }
            Err(e) => self.sessions.reply(out, session, Reply::ko(id, e.code(), e.to_string())),
            Ok(command) => {
                if let Err(Refusal { code, text }) = self.execute(session, id, command, now, view, out) {
                    self.sessions.reply(out, session, Reply::ko(id, code, text));
                }
            }
        }
        // A session that took control: the robot looks at its estimate's confidence from now on.
        if self.position_check_due.is_none() && self.sessions.controller().is_some() {
            self.position_check_due = Some(now);
        }
    }

    /// A connection ended, or the server dropped it: a connected session is kept for `resume_grace_s` (see
    /// `sessions`), unless its certificate was revoked. A connection whose session moved on changes nothing.
    pub fn close_session(&mut self, connection: SessionId, reason: CloseReason, now: Instant, out: &mut Vec<Action>) {
        let Some(session) = self.sessions.session_of(connection) else { return };
        match reason {
            CloseReason::Dropped | CloseReason::Overflow => self.sessions.connection_lost(session, reason, now, out),
            _ => self.sessions.close(session, reason, out),
        }
    }

    /// An answer from the robot (`view`: where the robot is now, for what a guarded motion's end reports).
    pub fn on_robot(&mut self, reply: RobotReply, now: Instant, view: &dyn RobotView, out: &mut Vec<Action>) {
        self.observe(view);
        let (scheduler, sessions) = (&mut self.scheduler, &mut self.sessions);
        match reply {
            RobotReply::MotionAccepted { id } => scheduler.on_accepted(id, sessions, out),
            RobotReply::MotionFeedback { id, feedback } => scheduler.on_feedback(id, feedback, now, sessions, out),
            RobotReply::MotionFinished { id, outcome } => scheduler.on_finished(id, outcome, sessions, out),
            RobotReply::Strategies { id, result } => scheduler.on_strategies(id, result, now, sessions, out),
            RobotReply::DropStrategies { id, result } => scheduler.on_drop_strategies(id, result, now, sessions, out),
            RobotReply::RobotStopped { id, result } => scheduler.on_robot_stopped(id, result, sessions, out),
            RobotReply::Param { id, result } => self.on_param(id, result, out),
            RobotReply::ParamSet { id, result } => self.on_param_set(id, result, out),
            RobotReply::PoseSet { id, result } => self.on_pose_set(id, result, out),
        }
    }

    /// An unsolicited robot event: becomes a notification for the sessions that chose its kind; an object
    /// coming into view or leaving it may end guarded motions (`view`: where the robot is now), and the link going
    /// down or coming back applies `on_link_loss`.
    pub fn on_event(&mut self, event: RobotEvent, view: &dyn RobotView, out: &mut Vec<Action>) {
        self.observe(view);
        match &event {
            RobotEvent::ObjectDetected { object, .. } => self.scheduler.seen(object, true, &mut self.sessions, out),
            RobotEvent::ObjectLost { object } => self.scheduler.seen(object, false, &mut self.sessions, out),
            RobotEvent::Link { .. } | RobotEvent::Fault { .. } => {}
        }
        let notification = match event {
            RobotEvent::ObjectDetected { object, x_m, y_m } => Notification::ObjectDetected { object, x_m, y_m },
            RobotEvent::ObjectLost { object } => Notification::ObjectLost { object },
            RobotEvent::Link { status, text } => {
                // `on_link_loss` (scheduler rule 9); the notification says what the robot does about it.
                let up = status != LinkStatus::Down;
                let text = match self.scheduler.link_changed(up, &mut self.sessions, out) {
                    Some(policy) => format!("{text}; {policy}"),
                    None => text,
                };
                Notification::Link { status, text }
            }
            RobotEvent::Fault { source, text } => Notification::Fault { source, text },
        };
        self.sessions.notify(out, None, None, &notification);
    }

    /// Handles what is due at `now`: idle and unauthenticated sessions, held CONNECTs, strategy dialogues that
    /// timed out.
    pub fn tick(&mut self, now: Instant, out: &mut Vec<Action>) {
        self.scheduler.set_time(None, Some(now));
        self.sessions.close_idle(now, out);
        self.sessions.close_unauthenticated(now, out);
        self.sessions.expire_detached(now, out);
        if self.delayed.iter().any(|d| d.due <= now) {
            let (due, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.delayed).into_iter().partition(|d| d.due <= now);
            self.delayed = later;
            for d in due {
                if self.sessions.contains(d.session) {
                    let (profile, secret, resume) = (&d.profile, d.secret.as_deref(), d.resume.as_deref());
                    if let Err(Refusal { code, text }) = self.check_secret(d.session, d.id, profile, secret, resume, now, out) {
                        self.sessions.reply(out, d.session, Reply::ko(d.id, code, text));
                    }
                }
            }
        }
        self.scheduler.expire_choices(now, &mut self.sessions, out);
        self.scheduler.pump(&mut self.sessions, out);
    }

    /// The earliest time [`tick`](Self::tick) has something to do.
    pub fn next_deadline(&self) -> Option<Instant> {
        let delayed = self.delayed.iter().map(|d| d.due).min();
        let timed = self.scheduler.next_timed_check();
        let sessions = [self.sessions.idle_check(), self.sessions.auth_check(), self.sessions.resume_check()];
        [self.scheduler.next_choice_deadline(), delayed, timed, self.position_check_due]
            .into_iter()
            .chain(sessions)
            .flatten()
            .min()
    }

    /// CONNECT: a secret from a peer address with too many bad secrets waits its delay first (`limits`, rule 2);
    /// a session has at most one CONNECT waiting.
    fn connect(
        &mut self,
        session: SessionId,
        id: CommandId,
        profile: String,
        secret: Option<String>,
        resume: Option<String>,
        now: Instant,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let Some(peer) = self.sessions.peer(session) else { return Ok(()) };
        if secret.is_some() && !self.sessions.is_connected(session) {
            if self.delayed.iter().any(|d| d.session == session) {
                return Err(Refusal::new(KoCode::Busy, "a CONNECT of this session is already waiting"));
            }
            if let Some(due) = self.penalties.admit(peer.ip(), now) {
                let delay_s = due.saturating_duration_since(now).as_secs_f64();
                warn!(%peer, session = session.0, delay_s, "CONNECT from an address with bad secrets; answered after a delay");
                self.delayed.push(DelayedConnect { due, session, id, profile, secret, resume });
                return Ok(());
            }
        }
        self.check_secret(session, id, &profile, secret.as_deref(), resume.as_deref(), now, out)
    }

    fn check_secret(
        &mut self,
        session: SessionId,
        id: CommandId,
        profile: &str,
        secret: Option<&str>,
        resume: Option<&str>,
        now: Instant,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let Some(peer) = self.sessions.peer(session) else { return Ok(()) };
        match self.sessions.connect(session, id, profile, secret, resume, now, out)? {
            Connected::Verified => self.penalties.succeeded(peer.ip()),
            Connected::Open => {}
            Connected::BadSecret => {
                let failures = self.penalties.failed(peer.ip(), now);
                if failures >= self.config.max_bad_secrets {
                    warn!(%peer, session = session.0, failures, "wrong secret");
                }
            }
        }
        Ok(())
    }

    /// Stops everything for shutdown: queued motions are refused, running ones cancelled, sessions told and closed.
    pub fn shutdown(&mut self, out: &mut Vec<Action>) {
        self.shutting_down = true;
        self.scheduler.shutdown(&mut self.sessions, out);
        self.sessions.close_all(CloseReason::Shutdown, out);
    }

    /// One parsed command, to the part that owns it, after the checks of who may send it.
    fn execute(
        &mut self,
        session: SessionId,
        id: CommandId,
        command: Command,
        now: Instant,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let sessions = &mut self.sessions;
        match command {
            Command::Connect { profile, secret, resume } => self.connect(session, id, profile, secret, resume, now, out),
            Command::Disconnect => {
                sessions.reply(out, session, Reply::completed(id, None));
                sessions.close(session, CloseReason::Disconnect, out);
                Ok(())
            }
            _ if !sessions.is_connected(session) => Err(Refusal::new(KoCode::NotConnected, "CONNECT <profile> [<secret>] first")),
            Command::ControlBegin => sessions.control_begin(session, id, out),
            Command::ControlTake => sessions.control_take(session, id, out),
            Command::ControlEnd => sessions.control_end(session, id, out),
            Command::Motion(motion) => self.queue_motion(session, id, motion, None, None, view, out),
            Command::Guarded { motion, guard } => self.queue_motion(session, id, motion, Some(guard), None, view, out),
            Command::Timed { when, inner } => {
                sessions.in_control(session)?;
                let Some(now_ns) = view.robot_time_ns() else {
                    return Err(Refusal::new(KoCode::NoData, "the robot's clock is not known yet (no /clock sample)"));
                };
                let not_before_ns = match when {
                    rcp_protocol::StartTime::At(t) => (t * 1e9) as i64,
                    rcp_protocol::StartTime::After(s) => now_ns.saturating_add((s * 1e9) as i64),
                };
                let Ok((motion, guard)) = inner.into_motion() else {
                    return Err(Refusal::new(KoCode::NotCombinable, "AT and AFTER carry a motion"));
                };
                self.queue_motion(session, id, motion, guard, Some(not_before_ns), view, out)
            }
            Command::Stop => {
                sessions.may_control(session)?;
                self.scheduler.stop(session, id, sessions, out);
                Ok(())
            }
            Command::StopOne { command } => {
                sessions.may_control(session)?;
                self.stop_one(session, id, command, out)
            }
            Command::QueryQueue => {
                let result = rcp_protocol::encode::queue_result(self.scheduler.entries());
                self.sessions.reply(out, session, Reply::completed(id, Some(result)));
                Ok(())
            }
            Command::QueryStrategy { command } => {
                let result = self.scheduler.query_strategy(command)?;
                self.sessions.reply(out, session, Reply::completed(id, Some(result)));
                Ok(())
            }
            Command::Combine(inner) => {
                let Ok((motion, guard)) = inner.into_motion() else {
                    return Err(Refusal::new(KoCode::NotCombinable, "COMBINE wraps a motion"));
                };
                sessions.in_control(session)?;
                self.scheduler.robot_at(view);
                self.scheduler.combine(session, id, motion, guard, sessions, out)
            }
            Command::Direct(inner) => self.direct(session, id, *inner, now, view, out),
            Command::QueryParam { name: None } => {
                self.list_params(session, id, out);
                Ok(())
            }
            Command::QueryParam { name: Some(name) } => self.query_param(session, id, name, out),
            Command::Set { name, value } => {
                sessions.in_control(session)?;
                self.set_param(session, id, name, &value, out)
            }
            Command::QuerySensor { labels } => self.query_sensors(session, id, &labels, view, out),
            Command::QueryPosition => self.query_position(session, id, view, out),
            Command::Position { x_m, y_m, confidence } => {
                sessions.in_control(session)?;
                self.fix_position(session, id, PoseEstimate { x_m, y_m, confidence }, view, out)
            }
            Command::UseStrategy { command, strategy } => {
                sessions.in_control(session)?;
                self.scheduler.use_strategy(session, id, command, &strategy, sessions, out)
            }
            Command::Subscribe { kinds } | Command::Unsubscribe { kinds } if kinds.is_empty() => {
                sessions.change_subscriptions(session, id, |current| current, out);
                Ok(())
            }
            Command::Subscribe { kinds } => {
                sessions.change_subscriptions(session, id, |s| s.union(kinds), out);
                Ok(())
            }
            Command::Unsubscribe { kinds } => {
                sessions.change_subscriptions(session, id, |s| s.difference(kinds), out);
                Ok(())
            }
        }
    }

    /// STOP <id>: a motion is the scheduler's to end; a query still waiting on the robot is answered
    /// `INTERRUPTEDBY` now and its late answer dropped; a change already sent (SET, POSITION) cannot be taken back
    /// and is refused.
    fn stop_one(&mut self, session: SessionId, stop: CommandId, target: CommandId, out: &mut Vec<Action>) -> Result<(), Refusal> {
        if self.scheduler.stop_one(stop, session, target, &mut self.sessions, out) {
            return Ok(());
        }
        match self.ops.get(&target) {
            Some(PendingOp::SetParam { .. } | PendingOp::SetPose { .. }) => {
                let text = format!("command {target} is a change already sent to the robot, which may have made it; its answer follows");
                return Err(Refusal::new(KoCode::NotWaiting, text));
            }
            Some(PendingOp::GetParam { .. }) | None => {}
        }
        if let Some(op) = self.end_op(target) {
            self.sessions.reply(out, op.session(), Reply { id: target, body: ReplyBody::InterruptedBy(stop) });
            self.sessions.reply(out, session, Reply::completed(stop, None));
            return Ok(());
        }
        if let Some(at) = self.delayed.iter().position(|d| d.id == target) {
            let connect = self.delayed.remove(at);
            self.sessions.reply(out, connect.session, Reply { id: target, body: ReplyBody::InterruptedBy(stop) });
            self.sessions.reply(out, session, Reply::completed(stop, None));
            return Ok(());
        }
        let text = format!("command {target} is neither waiting nor running: it has ended, or there never was one");
        Err(Refusal::new(KoCode::NotWaiting, text))
    }

    /// DIRECT: a motion preempts what needs its body parts; any other plain command is the command itself, since
    /// only motions wait in the queue.
    fn direct(
        &mut self,
        session: SessionId,
        id: CommandId,
        inner: Command,
        now: Instant,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        match inner.into_motion() {
            Ok((motion, guard)) => {
                self.sessions.in_control(session)?;
                self.scheduler.robot_at(view);
                self.scheduler.direct(session, id, motion, guard, &mut self.sessions, out);
                Ok(())
            }
            Err(Command::Direct(_) | Command::Combine(_)) => {
                Err(Refusal::new(KoCode::NotCombinable, "DIRECT wraps one plain command"))
            }
            Err(other) => self.execute(session, id, other, now, view, out),
        }
    }

    /// A motion (plain, guarded, time-tagged) into the queue, from the session holding control.
    fn queue_motion(
        &mut self,
        session: SessionId,
        id: CommandId,
        motion: rcp_protocol::Motion,
        guard: Option<rcp_protocol::Guard>,
        not_before_ns: Option<i64>,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        self.sessions.in_control(session)?;
        self.scheduler.robot_at(view);
        self.scheduler.enqueue(session, id, motion, guard, not_before_ns, &mut self.sessions, out)
    }
}

/// The KO a robot error is answered with: its code by kind, its text as the robot side worded it.
fn ko_body(error: &RobotError) -> ReplyBody {
    let code = match error {
        RobotError::Rejected { .. } => KoCode::Rejected,
        RobotError::Failed { .. } | RobotError::Middleware { .. } | RobotError::Cancelled => KoCode::Failed,
        RobotError::Unavailable { .. }
        | RobotError::Silent { .. }
        | RobotError::Lost { .. }
        | RobotError::Restarted { .. }
        | RobotError::NotRunning { .. }
        | RobotError::NotStill { .. } => {
            KoCode::Unavailable
        }
        RobotError::ParamRefused { .. } | RobotError::ParamType { .. } => KoCode::BadValue,
    };
    ReplyBody::Ko { code, text: error.to_string() }
}

#[cfg(test)]
mod control_tests;
#[cfg(test)]
mod drop_tests;
#[cfg(test)]
mod limit_tests;
#[cfg(test)]
mod link_loss_tests;
#[cfg(test)]
mod position_query_tests;
#[cfg(test)]
mod resume_tests;
#[cfg(test)]
mod strategy_query_tests;
#[cfg(test)]
mod tests;
