//! The gateway's sans-IO state machine: sessions, the control lock, the robot-side queue, STOP / DIRECT / COMBINE,
//! the strategy dialogue, parameters, queries and notifications. Lines, robot replies and "now" go in; lines to
//! send, sessions to close and robot requests come out. The socket, the robot and the clock are the server's.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rcp_protocol::encode::{self, Greeting, Notification, Reply, ReplyBody, SelectStrategy};
use rcp_protocol::{parse_line, BodyPart, Command, CommandId, FrameEvent, KoCode, Motion, NotificationSet, ObjectId};

use crate::config::{FailurePolicy, GatewayConfig, ParamSpec, StrategyPolicy};
use crate::robot::{
    MotionFeedback, MotionGoal, MotionOutcome, ParamKind, ParamTarget, ParamValue, PoseEstimate, RobotError,
    RobotEvent, RobotView,
};

/// A session's number, from 1, never reused during one gateway run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SessionId(pub u64);

/// Why a session ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloseReason {
    /// The client sent DISCONNECT.
    Disconnect,
    /// The connection ended (EOF or error).
    Dropped,
    /// Nothing arrived for the idle timeout.
    IdleTimeout,
    /// The client did not read and its output queue overflowed.
    Overflow,
    /// The gateway is stopping.
    Shutdown,
}

impl CloseReason {
    fn word(self) -> &'static str {
        match self {
            CloseReason::Disconnect => "DISCONNECT",
            CloseReason::Dropped => "DROPPED",
            CloseReason::IdleTimeout => "IDLE_TIMEOUT",
            CloseReason::Overflow => "OVERFLOW",
            CloseReason::Shutdown => "SHUTDOWN",
        }
    }
}

/// What the core asks the robot to do; the answer comes back as a [`RobotReply`] with the same id.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotRequest {
    /// Send a goal; answer with `MotionAccepted` then `MotionFinished`, or `MotionFinished` alone when refused.
    StartMotion(MotionGoal),
    /// Cancel the goal of this command; its `MotionFinished` still follows.
    CancelMotion {
        /// The motion.
        id: CommandId,
    },
    /// List grab strategies; answer with `Strategies`.
    ListStrategies {
        /// The GRAB.
        id: CommandId,
        /// Its object.
        object: ObjectId,
    },
    /// Read a parameter; answer with `Param`.
    GetParam {
        /// The QUERY PARAM.
        id: CommandId,
        /// Where.
        target: ParamTarget,
    },
    /// Write a parameter; answer with `ParamSet`.
    SetParam {
        /// The SET.
        id: CommandId,
        /// Where.
        target: ParamTarget,
        /// Typed value.
        value: ParamValue,
    },
    /// Stop every motion of the robot, whoever started it, and confirm it stands still; answer with
    /// `RobotStopped`.
    StopRobot {
        /// The STOP.
        id: CommandId,
    },
    /// Apply a position fix; answer with `PoseSet`.
    SetPose {
        /// The POSITION.
        id: CommandId,
        /// The fix.
        fix: PoseEstimate,
    },
}

/// The robot's answer to a [`RobotRequest`].
#[derive(Debug, Clone, PartialEq)]
pub enum RobotReply {
    /// The planner accepted the goal: the motion runs.
    MotionAccepted {
        /// The motion.
        id: CommandId,
    },
    /// Progress of a running motion.
    MotionFeedback {
        /// The motion.
        id: CommandId,
        /// What it reported.
        feedback: MotionFeedback,
    },
    /// The motion ended (or was never accepted).
    MotionFinished {
        /// The motion.
        id: CommandId,
        /// How.
        outcome: MotionOutcome,
    },
    /// Feasible grab strategies, best first.
    Strategies {
        /// The GRAB.
        id: CommandId,
        /// The list or why there is none.
        result: Result<Vec<String>, RobotError>,
    },
    /// A parameter's value.
    Param {
        /// The QUERY PARAM.
        id: CommandId,
        /// The value.
        result: Result<ParamValue, RobotError>,
    },
    /// A parameter write ended.
    ParamSet {
        /// The SET.
        id: CommandId,
        /// How.
        result: Result<(), RobotError>,
    },
    /// Every motion of the robot was stopped and it stands still, or why that could not be confirmed.
    RobotStopped {
        /// The STOP.
        id: CommandId,
        /// How.
        result: Result<(), RobotError>,
    },
    /// A position fix was applied.
    PoseSet {
        /// The POSITION.
        id: CommandId,
        /// How.
        result: Result<(), RobotError>,
    },
}

/// What the server must do after a call into the core.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Queue a line for a session (and record it in the transcript as outgoing).
    Send {
        /// To whom.
        session: SessionId,
        /// The command it is about, for the transcript.
        command: Option<CommandId>,
        /// The line without its terminator.
        text: String,
    },
    /// Record an incoming line in the transcript (already redacted).
    Received {
        /// From whom.
        session: SessionId,
        /// The id it was given.
        command: CommandId,
        /// The line as text.
        text: String,
    },
    /// Flush what was queued for the session, then close it.
    Close {
        /// Which.
        session: SessionId,
    },
    /// Ask the robot.
    Robot(RobotRequest),
}

#[derive(Debug)]
struct Session {
    profile: Option<String>,
    may_control: bool,
    subscriptions: NotificationSet,
    last_input: Instant,
    /// First answers go out in the order of the lines (a client tells ids apart by it).
    order: crate::reply_order::ReplyOrder,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Queue,
    Direct,
    Combine,
}

#[derive(Debug)]
struct Pending {
    id: CommandId,
    session: SessionId,
    motion: Motion,
}

#[derive(Debug)]
enum Phase {
    /// GRAB: waiting for the strategy list.
    ListingStrategies,
    /// GRAB: SELECT STRATEGY sent, waiting for USE STRATEGY.
    Choosing { strategies: Vec<String>, deadline: Instant },
    /// Goal sent, not yet accepted.
    Starting,
    /// Accepted and running.
    Active,
}

#[derive(Debug)]
struct Running {
    id: CommandId,
    session: SessionId,
    motion: Motion,
    origin: Origin,
    phase: Phase,
    interrupted_by: Option<CommandId>,
    cancel_sent: bool,
    last_progress: Option<Instant>,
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

#[derive(Debug)]
enum PendingOp {
    GetParam { session: SessionId, name: String, kind: ParamKind },
    SetParam { session: SessionId, name: String, value: ParamValue },
    SetPose { session: SessionId },
}

type Ko = (KoCode, String);

/// The gateway's state. Every method appends what must happen to `out`, in order.
#[derive(Debug)]
pub struct GatewayCore {
    config: Arc<GatewayConfig>,
    next_command: u64,
    next_session: u64,
    sessions: BTreeMap<SessionId, Session>,
    lock: Option<SessionId>,
    queue: VecDeque<Pending>,
    direct: Vec<Pending>,
    running: Vec<Running>,
    stops: Vec<PendingStop>,
    ops: HashMap<CommandId, PendingOp>,
    /// No session goes idle before this (a lower bound, refreshed by `tick`), so `next_deadline` stays O(1).
    idle_check: Option<Instant>,
    shutting_down: bool,
}

impl GatewayCore {
    /// A core with no session.
    pub fn new(config: Arc<GatewayConfig>) -> Self {
        GatewayCore {
            config,
            next_command: 1,
            next_session: 1,
            sessions: BTreeMap::new(),
            lock: None,
            queue: VecDeque::new(),
            direct: Vec::new(),
            running: Vec::new(),
            stops: Vec::new(),
            ops: HashMap::new(),
            idle_check: None,
            shutting_down: false,
        }
    }

    /// Sessions open now.
    pub fn session_count(&self) -> usize {
        self.sessions.len()
    }

    /// The session holding the control lock.
    pub fn controller(&self) -> Option<SessionId> {
        self.lock
    }

    /// Motions waiting in the queue.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// A new connection: gives it an id and sends the greeting.
    pub fn open_session(&mut self, now: Instant, out: &mut Vec<Action>) -> SessionId {
        let session = SessionId(self.next_session);
        self.next_session += 1;
        let subscriptions = self.config.default_subscription_set();
        self.sessions.insert(session, Session { profile: None, may_control: false, subscriptions, last_input: now, order: Default::default() });
        let deadline = now + self.config.idle_timeout();
        self.idle_check = Some(self.idle_check.map_or(deadline, |d| d.min(deadline)));
        let profiles: Vec<&str> = self.config.profiles.keys().map(String::as_str).collect();
        let greeting = Greeting {
            version: rcp_protocol::PROTOCOL_VERSION.into(),
            text: format!("rcp_gateway ready, session {}; CONNECT <profile> [<secret>], profiles {}", session.0, profiles.join(", ")),
        };
        self.send(out, session, None, greeting.to_string());
        session
    }

    /// One framed line (or overlong report) from a session.
    pub fn on_line(&mut self, session: SessionId, event: FrameEvent, now: Instant, view: &dyn RobotView, out: &mut Vec<Action>) {
        let Some(state) = self.sessions.get_mut(&session) else { return };
        state.last_input = now;
        let id = CommandId(self.next_command);
        self.next_command += 1;
        state.order.received(id);
        let bytes = match event {
            FrameEvent::Overlong { len } => {
                out.push(Action::Received { session, command: id, text: format!("<line of {len}+ bytes discarded>") });
                let text = format!("line over {} bytes, discarded up to its newline", self.config.max_line_bytes);
                self.reply(out, session, Reply::ko(id, KoCode::LineTooLong, text));
                return;
            }
            FrameEvent::Line(bytes) => bytes,
        };
        let parsed = if bytes.len() > self.config.max_line_bytes {
            Err(rcp_protocol::ParseError::TooLong { len: bytes.len(), max: self.config.max_line_bytes })
        } else {
            parse_line(&bytes)
        };
        let text = match &parsed {
            // A secret must not reach the transcript (and through it, bags).
            Ok(Command::Connect { profile, secret: Some(_) }) => format!("CONNECT {profile} ***"),
            _ => String::from_utf8_lossy(&bytes).into_owned(),
        };
        out.push(Action::Received { session, command: id, text });
        if self.shutting_down {
            self.reply(out, session, Reply::ko(id, KoCode::ShuttingDown, "the gateway is shutting down"));
            return;
        }
        match parsed {
            Err(e) => self.reply(out, session, Reply::ko(id, e.code(), e.to_string())),
            Ok(command) => {
                if let Err((code, text)) = self.execute(session, id, command, now, view, out) {
                    self.reply(out, session, Reply::ko(id, code, text));
                }
            }
        }
    }

    /// The connection of a session ended, or the server dropped it.
    pub fn close_session(&mut self, session: SessionId, reason: CloseReason, out: &mut Vec<Action>) {
        if reason == CloseReason::IdleTimeout || reason == CloseReason::Shutdown {
            let reason = if reason == CloseReason::Shutdown { "gateway shutting down" } else { "idle timeout" };
            self.send(out, session, None, Notification::SessionClosing { reason: reason.into() }.to_string());
        }
        if self.sessions.remove(&session).is_none() {
            return;
        }
        if self.lock == Some(session) {
            self.release(session, reason.word(), out);
        }
        out.push(Action::Close { session });
    }

    /// An answer from the robot.
    pub fn on_robot(&mut self, reply: RobotReply, now: Instant, out: &mut Vec<Action>) {
        match reply {
            RobotReply::MotionAccepted { id } => {
                if let Some(r) = self.running.iter_mut().find(|r| r.id == id) {
                    r.phase = Phase::Active;
                    let session = r.session;
                    self.reply(out, session, Reply { id, body: ReplyBody::Started });
                }
            }
            RobotReply::MotionFeedback { id, feedback } => {
                let interval = Duration::from_secs_f64(self.config.progress_interval_s.max(0.0));
                let Some(r) = self.running.iter_mut().find(|r| r.id == id) else { return };
                if r.last_progress.is_some_and(|last| now.duration_since(last) < interval) {
                    return;
                }
                r.last_progress = Some(now);
                let notification = Notification::Progress { command: id, fraction: feedback.fraction, text: feedback.text };
                self.notify(out, None, Some(id), &notification);
            }
            RobotReply::MotionFinished { id, outcome } => {
                let Some(index) = self.running.iter().position(|r| r.id == id) else { return };
                let r = self.running.remove(index);
                let failed = outcome.is_err() && r.interrupted_by.is_none();
                let body = match (outcome, r.interrupted_by) {
                    (Ok(result), _) => ReplyBody::Completed(result),
                    (Err(_), Some(by)) => ReplyBody::InterruptedBy(by),
                    (Err(e), None) => ko_body(&e),
                };
                self.reply(out, r.session, Reply { id, body });
                if failed {
                    self.failed(&r, out);
                }
                self.ended(id, out);
                self.pump(now, out);
            }
            RobotReply::Strategies { id, result } => self.on_strategies(id, result, now, out),
            RobotReply::Param { id, result } => {
                let Some(PendingOp::GetParam { session, name, kind }) = self.ops.remove(&id) else { return };
                let reply = match result {
                    Ok(value) if value.kind() == kind => {
                        Reply::completed(id, Some(encode::param_result(&name, &value.to_string())))
                    }
                    Ok(value) => Reply::ko(
                        id,
                        KoCode::BadValue,
                        format!("{name}: the node holds a {} where the name map says {kind}", value.kind()),
                    ),
                    Err(e) => Reply { id, body: ko_body(&e) },
                };
                self.reply(out, session, reply);
            }
            RobotReply::ParamSet { id, result } => {
                let Some(PendingOp::SetParam { session, name, value }) = self.ops.remove(&id) else { return };
                let reply = match result {
                    Ok(()) => Reply::completed(id, Some(encode::param_result(&name, &value.to_string()))),
                    Err(e) => Reply { id, body: ko_body(&e) },
                };
                self.reply(out, session, reply);
            }
            RobotReply::RobotStopped { id, result } => {
                if let Some(stop) = self.stops.iter_mut().find(|s| s.id == id) {
                    stop.robot = Some(result);
                }
                self.answer_stops(out);
            }
            RobotReply::PoseSet { id, result } => {
                let Some(PendingOp::SetPose { session }) = self.ops.remove(&id) else { return };
                let reply = match result {
                    Ok(()) => Reply::completed(id, None),
                    Err(e) => Reply { id, body: ko_body(&e) },
                };
                self.reply(out, session, reply);
            }
        }
    }

    /// An unsolicited robot event: becomes a notification for the sessions that chose its kind.
    pub fn on_event(&mut self, event: RobotEvent, out: &mut Vec<Action>) {
        let notification = match event {
            RobotEvent::ObjectDetected { object, x_m, y_m } => Notification::ObjectDetected { object, x_m, y_m },
            RobotEvent::ObjectLost { object } => Notification::ObjectLost { object },
            RobotEvent::Link { status, text } => Notification::Link { status, text },
            RobotEvent::Fault { source, text } => Notification::Fault { source, text },
        };
        self.notify(out, None, None, &notification);
    }

    /// Handles what is due at `now`: idle sessions, strategy dialogues that timed out.
    pub fn tick(&mut self, now: Instant, out: &mut Vec<Action>) {
        if self.idle_check.is_some_and(|at| at <= now) {
            let idle = self.config.idle_timeout();
            let expired: Vec<SessionId> = self
                .sessions
                .iter()
                .filter(|(_, s)| now.duration_since(s.last_input) >= idle)
                .map(|(id, _)| *id)
                .collect();
            for session in expired {
                self.close_session(session, CloseReason::IdleTimeout, out);
            }
            self.idle_check = self.sessions.values().map(|s| s.last_input + idle).min();
        }
        let timed_out: Vec<CommandId> = self
            .running
            .iter()
            .filter(|r| matches!(r.phase, Phase::Choosing { deadline, .. } if deadline <= now))
            .map(|r| r.id)
            .collect();
        for id in timed_out {
            let Some(index) = self.running.iter().position(|r| r.id == id) else { continue };
            match self.config.strategy.on_timeout {
                StrategyPolicy::TakeBest => {
                    let r = &mut self.running[index];
                    let Phase::Choosing { strategies, .. } = &r.phase else { continue };
                    let best = strategies.first().cloned();
                    r.phase = Phase::Starting;
                    let goal = MotionGoal { id, motion: r.motion.clone(), strategy: best };
                    out.push(Action::Robot(RobotRequest::StartMotion(goal)));
                }
                StrategyPolicy::Fail => {
                    let r = self.running.remove(index);
                    let text = format!("no USE STRATEGY FOR {id} within {} s", self.config.strategy.timeout_s);
                    self.reply(out, r.session, Reply::ko(id, KoCode::StrategyTimeout, text));
                    self.failed(&r, out);
                    self.ended(id, out);
                }
            }
        }
        self.pump(now, out);
    }

    /// The earliest time [`tick`](Self::tick) has something to do.
    pub fn next_deadline(&self) -> Option<Instant> {
        let choosing = self
            .running
            .iter()
            .filter_map(|r| match r.phase {
                Phase::Choosing { deadline, .. } => Some(deadline),
                _ => None,
            })
            .min();
        match (choosing, self.idle_check) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Stops everything for shutdown: queued motions are refused, running ones cancelled, sessions told and closed.
    pub fn shutdown(&mut self, out: &mut Vec<Action>) {
        self.shutting_down = true;
        for pending in std::mem::take(&mut self.queue).into_iter().chain(std::mem::take(&mut self.direct)) {
            self.reply(out, pending.session, Reply::ko(pending.id, KoCode::ShuttingDown, "the gateway is shutting down"));
        }
        for r in &mut self.running {
            if !r.cancel_sent && matches!(r.phase, Phase::Starting | Phase::Active) {
                r.cancel_sent = true;
                out.push(Action::Robot(RobotRequest::CancelMotion { id: r.id }));
            }
        }
        let sessions: Vec<SessionId> = self.sessions.keys().copied().collect();
        for session in sessions {
            self.close_session(session, CloseReason::Shutdown, out);
        }
    }

    fn execute(
        &mut self,
        session: SessionId,
        id: CommandId,
        command: Command,
        now: Instant,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Ko> {
        let connected = self.sessions.get(&session).is_some_and(|s| s.profile.is_some());
        match command {
            Command::Connect { profile, secret } => return self.connect(session, id, &profile, secret.as_deref(), out),
            Command::Disconnect => {
                self.reply(out, session, Reply::completed(id, None));
                self.close_session(session, CloseReason::Disconnect, out);
                return Ok(());
            }
            _ if !connected => {
                return Err((KoCode::NotConnected, "CONNECT <profile> [<secret>] first".into()));
            }
            Command::ControlBegin => {
                self.may_control(session)?;
                match self.lock {
                    Some(holder) if holder != session => {
                        return Err((KoCode::Locked, format!("session {} holds control", holder.0)));
                    }
                    Some(_) => self.reply(out, session, Reply::completed(id, Some("already in control".into()))),
                    None => {
                        self.lock = Some(session);
                        self.reply(out, session, Reply::completed(id, None));
                        let profile = self.sessions.get(&session).and_then(|s| s.profile.clone()).unwrap_or_default();
                        let taken = Notification::ControlTaken { session: session.0, profile };
                        self.notify(out, Some(session), None, &taken);
                    }
                }
            }
            Command::ControlEnd => {
                if self.lock != Some(session) {
                    return Err((KoCode::NotInControl, "this session does not hold control".into()));
                }
                self.release(session, "CONTROL_END", out);
                self.reply(out, session, Reply::completed(id, None));
            }
            Command::Motion(motion) => {
                self.in_control(session)?;
                if self.queue.len() >= self.config.queue_capacity {
                    return Err((KoCode::QueueFull, format!("the queue holds its maximum of {} motions", self.config.queue_capacity)));
                }
                self.queue.push_back(Pending { id, session, motion });
                self.reply(out, session, Reply { id, body: ReplyBody::Queued });
                self.pump(now, out);
            }
            Command::Stop => {
                self.may_control(session)?;
                self.stop(session, id, out);
                self.pump(now, out);
            }
            Command::Combine(inner) => {
                let Command::Motion(motion) = *inner else {
                    return Err((KoCode::NotCombinable, "COMBINE wraps a motion".into()));
                };
                self.in_control(session)?;
                let busy = self.running.iter().map(|r| (r.id, &r.motion)).chain(self.direct.iter().map(|p| (p.id, &p.motion)));
                for (other, other_motion) in busy {
                    if let Some(part) = shared_part(&motion, other_motion) {
                        return Err((
                            KoCode::BodyBusy,
                            format!("{} needs the {part}, used by {} (command {other})", motion.name(), other_motion.name()),
                        ));
                    }
                }
                self.begin(Pending { id, session, motion }, Origin::Combine, now, out);
            }
            Command::Direct(inner) => match *inner {
                Command::Motion(motion) => {
                    self.in_control(session)?;
                    self.preempt(id, &motion, out);
                    self.direct.push(Pending { id, session, motion });
                    self.pump(now, out);
                }
                Command::Direct(_) | Command::Combine(_) => {
                    return Err((KoCode::NotCombinable, "DIRECT wraps one plain command".into()));
                }
                // DIRECT of anything else is the command itself: only motions wait in the queue.
                other => return self.execute(session, id, other, now, view, out),
            },
            Command::QueryParam { name: None } => {
                let names = self.config.params.keys().map(String::as_str);
                self.reply(out, session, Reply::completed(id, Some(encode::param_list_result(names))));
            }
            Command::QueryParam { name: Some(name) } => {
                let spec = self.param(&name)?;
                let (target, kind) = (spec.target(), spec.kind);
                self.ops.insert(id, PendingOp::GetParam { session, name, kind });
                out.push(Action::Robot(RobotRequest::GetParam { id, target }));
            }
            Command::Set { name, value } => {
                self.in_control(session)?;
                let spec = self.param(&name)?;
                let value = typed_value(&name, spec, &value)?;
                let target = spec.target();
                self.ops.insert(id, PendingOp::SetParam { session, name, value: value.clone() });
                out.push(Action::Robot(RobotRequest::SetParam { id, target, value }));
            }
            Command::QuerySensor { labels } => {
                let known = view.sensor_labels();
                if labels.is_empty() {
                    let result = encode::sensor_list_result(known.iter().map(String::as_str));
                    self.reply(out, session, Reply::completed(id, Some(result)));
                    return Ok(());
                }
                let mut readings = Vec::with_capacity(labels.len());
                for label in &labels {
                    let Some(name) = known.iter().find(|k| k.eq_ignore_ascii_case(label)) else {
                        return Err((KoCode::UnknownSensor, format!("no sensor {label:?}; QUERY SENSOR lists them")));
                    };
                    let value = view
                        .sensor_value(name)
                        .ok_or_else(|| (KoCode::NoData, format!("no sample of {name} yet")))?;
                    readings.push((name.clone(), value));
                }
                let result = encode::sensor_values_result(readings.iter().map(|(l, v)| (l.as_str(), v.as_str())));
                self.reply(out, session, Reply::completed(id, Some(result)));
            }
            Command::QueryPosition => {
                let pose = view.pose_estimate().ok_or((KoCode::NoData, "no position estimate yet".to_owned()))?;
                let result = encode::position_result(pose.x_m, pose.y_m, pose.confidence);
                self.reply(out, session, Reply::completed(id, Some(result)));
            }
            Command::Position { x_m, y_m, confidence } => {
                self.in_control(session)?;
                self.ops.insert(id, PendingOp::SetPose { session });
                out.push(Action::Robot(RobotRequest::SetPose { id, fix: PoseEstimate { x_m, y_m, confidence } }));
            }
            Command::UseStrategy { command, strategy } => {
                self.in_control(session)?;
                let Some(r) = self.running.iter_mut().find(|r| r.id == command && matches!(r.phase, Phase::Choosing { .. })) else {
                    return Err((KoCode::NotWaiting, format!("command {command} is not waiting for a strategy")));
                };
                let Phase::Choosing { strategies, .. } = &r.phase else { return Ok(()) };
                let Some(chosen) = strategies.iter().find(|s| s.eq_ignore_ascii_case(&strategy)).cloned() else {
                    return Err((
                        KoCode::UnknownStrategy,
                        format!("{strategy:?} was not offered; offered [{}]", strategies.join(", ")),
                    ));
                };
                r.phase = Phase::Starting;
                let goal = MotionGoal { id: command, motion: r.motion.clone(), strategy: Some(chosen) };
                self.reply(out, session, Reply::completed(id, None));
                out.push(Action::Robot(RobotRequest::StartMotion(goal)));
            }
            Command::Subscribe { kinds } | Command::Unsubscribe { kinds } if kinds.is_empty() => {
                let current = self.sessions.get(&session).map(|s| s.subscriptions).unwrap_or_default();
                self.reply(out, session, Reply::completed(id, Some(format!("SUBSCRIBED {current}"))));
            }
            Command::Subscribe { kinds } => self.change_subscriptions(session, id, |s| s.union(kinds), out),
            Command::Unsubscribe { kinds } => self.change_subscriptions(session, id, |s| s.difference(kinds), out),
        }
        Ok(())
    }

    fn connect(&mut self, session: SessionId, id: CommandId, profile: &str, secret: Option<&str>, out: &mut Vec<Action>) -> Result<(), Ko> {
        let Some(state) = self.sessions.get(&session) else { return Ok(()) };
        if let Some(current) = &state.profile {
            return Err((KoCode::AlreadyConnected, format!("already connected as {current}; DISCONNECT first")));
        }
        let Some(config) = self.config.profiles.get(profile) else {
            let names: Vec<&str> = self.config.profiles.keys().map(String::as_str).collect();
            return Err((KoCode::UnknownProfile, format!("no profile {profile:?}; profiles: {}", names.join(", "))));
        };
        if let Some(expected) = &config.secret {
            if !secret.is_some_and(|given| same_secret(given, expected)) {
                return Err((KoCode::BadSecret, format!("profile {profile} needs its secret: CONNECT {profile} <secret>")));
            }
        }
        let may_control = config.may_control;
        if let Some(state) = self.sessions.get_mut(&session) {
            state.profile = Some(profile.to_owned());
            state.may_control = may_control;
        }
        let role = if may_control { "CONTROL" } else { "QUERY" };
        self.reply(out, session, Reply::completed(id, Some(format!("SESSION {} PROFILE {profile} {role}", session.0))));
        Ok(())
    }

    fn change_subscriptions(&mut self, session: SessionId, id: CommandId, change: impl FnOnce(NotificationSet) -> NotificationSet, out: &mut Vec<Action>) {
        let Some(state) = self.sessions.get_mut(&session) else { return };
        state.subscriptions = change(state.subscriptions);
        let current = state.subscriptions;
        self.reply(out, session, Reply::completed(id, Some(format!("SUBSCRIBED {current}"))));
    }

    fn may_control(&self, session: SessionId) -> Result<(), Ko> {
        match self.sessions.get(&session) {
            Some(s) if s.may_control => Ok(()),
            Some(s) => Err((
                KoCode::Forbidden,
                format!("profile {} may only query", s.profile.as_deref().unwrap_or("-")),
            )),
            None => Err((KoCode::NotConnected, "session closed".into())),
        }
    }

    fn in_control(&self, session: SessionId) -> Result<(), Ko> {
        self.may_control(session)?;
        match self.lock {
            Some(holder) if holder == session => Ok(()),
            Some(holder) => Err((KoCode::Locked, format!("session {} holds control", holder.0))),
            None => Err((KoCode::NotInControl, "CONTROL BEGIN first".into())),
        }
    }

    fn param(&self, name: &str) -> Result<&ParamSpec, Ko> {
        self.config
            .params
            .get(name)
            .ok_or_else(|| (KoCode::UnknownParam, format!("no parameter {name:?}; QUERY PARAM lists them")))
    }

    fn release(&mut self, session: SessionId, reason: &str, out: &mut Vec<Action>) {
        self.lock = None;
        let released = Notification::ControlReleased { session: session.0, reason: reason.into() };
        self.notify(out, Some(session), None, &released);
    }

    /// Starts whatever may start: pending DIRECT motions whose body parts are free, then the queue's head once no
    /// queued or direct motion runs and its body parts are free.
    fn pump(&mut self, now: Instant, out: &mut Vec<Action>) {
        let mut index = 0;
        while index < self.direct.len() {
            if self.running.iter().any(|r| shared_part(&self.direct[index].motion, &r.motion).is_some()) {
                index += 1;
            } else {
                let pending = self.direct.remove(index);
                self.begin(pending, Origin::Direct, now, out);
            }
        }
        if !self.direct.is_empty() || self.running.iter().any(|r| r.origin != Origin::Combine) {
            return;
        }
        let Some(head) = self.queue.front() else { return };
        if self.running.iter().any(|r| shared_part(&head.motion, &r.motion).is_some()) {
            return;
        }
        if let Some(pending) = self.queue.pop_front() {
            self.begin(pending, Origin::Queue, now, out);
        }
    }

    fn begin(&mut self, pending: Pending, origin: Origin, _now: Instant, out: &mut Vec<Action>) {
        let Pending { id, session, motion } = pending;
        let phase = if matches!(motion, Motion::Grab { .. }) {
            if let Motion::Grab { object } = &motion {
                out.push(Action::Robot(RobotRequest::ListStrategies { id, object: object.clone() }));
            }
            Phase::ListingStrategies
        } else {
            out.push(Action::Robot(RobotRequest::StartMotion(MotionGoal { id, motion: motion.clone(), strategy: None })));
            Phase::Starting
        };
        self.running.push(Running {
            id,
            session,
            motion,
            origin,
            phase,
            interrupted_by: None,
            cancel_sent: false,
            last_progress: None,
        });
    }

    fn on_strategies(&mut self, id: CommandId, result: Result<Vec<String>, RobotError>, now: Instant, out: &mut Vec<Action>) {
        let Some(index) = self
            .running
            .iter()
            .position(|r| r.id == id && matches!(r.phase, Phase::ListingStrategies))
        else {
            return;
        };
        let r = &mut self.running[index];
        let failure = match (r.interrupted_by, result) {
            (Some(by), _) => Some(ReplyBody::InterruptedBy(by)),
            (None, Err(e)) => Some(ko_body(&e)),
            (None, Ok(list)) if list.is_empty() => Some(ReplyBody::Ko {
                code: KoCode::NoStrategy,
                text: format!("no feasible grasp of {}", object_of(&r.motion)),
            }),
            (None, Ok(mut list)) if list.len() == 1 => {
                r.phase = Phase::Starting;
                let goal = MotionGoal { id, motion: r.motion.clone(), strategy: list.pop() };
                out.push(Action::Robot(RobotRequest::StartMotion(goal)));
                None
            }
            (None, Ok(list)) => {
                let deadline = now + Duration::from_secs_f64(self.config.strategy.timeout_s.max(0.0));
                let select = SelectStrategy { command: id, strategies: list.clone() };
                r.phase = Phase::Choosing { strategies: list, deadline };
                let session = r.session;
                self.send(out, session, Some(id), select.to_string());
                None
            }
        };
        if let Some(body) = failure {
            let r = self.running.remove(index);
            let failed = !matches!(body, ReplyBody::InterruptedBy(_));
            self.reply(out, r.session, Reply { id, body });
            if failed {
                self.failed(&r, out);
            }
            self.ended(id, out);
            self.pump(now, out);
        }
    }

    /// STOP / DIRECT STOP: everything queued ends now, everything running is cancelled and answered when it ends,
    /// and the robot is told to stop whatever it executes, including motions this gateway never started (a
    /// predecessor's, or a planner's own). The STOP completes once nothing it ended is still running and the
    /// robot has confirmed that it stands still; when it cannot confirm that, the STOP is answered with the KO.
    fn stop(&mut self, session: SessionId, stop: CommandId, out: &mut Vec<Action>) {
        for pending in std::mem::take(&mut self.queue).into_iter().chain(std::mem::take(&mut self.direct)) {
            self.reply(out, pending.session, Reply { id: pending.id, body: ReplyBody::InterruptedBy(stop) });
        }
        let ids: Vec<CommandId> = self.running.iter().map(|r| r.id).collect();
        let waiting = self.interrupt(&ids, stop, out);
        out.push(Action::Robot(RobotRequest::StopRobot { id: stop }));
        self.stops.push(PendingStop { id: stop, session, waiting, robot: None });
    }

    /// A motion that was not stopped failed: with `on_failure: halt` the queue behind it is refused, so nothing
    /// that depended on it runs (a GRAB after its GOTO). Only a queued motion halts the queue: DIRECT and COMBINE
    /// motions were never part of its order.
    fn failed(&mut self, motion: &Running, out: &mut Vec<Action>) {
        if motion.origin != Origin::Queue || self.config.on_failure != FailurePolicy::Halt {
            return;
        }
        let failed = motion.id;
        for pending in std::mem::take(&mut self.queue) {
            self.reply(out, pending.session, Reply::ko(pending.id, KoCode::Aborted, format!("after {failed} failed")));
        }
    }

    /// A DIRECT motion ends the running and pending-direct motions that need its body parts.
    fn preempt(&mut self, by: CommandId, motion: &Motion, out: &mut Vec<Action>) {
        let mut index = 0;
        while index < self.direct.len() {
            if shared_part(motion, &self.direct[index].motion).is_some() {
                let pending = self.direct.remove(index);
                self.reply(out, pending.session, Reply { id: pending.id, body: ReplyBody::InterruptedBy(by) });
            } else {
                index += 1;
            }
        }
        let ids: Vec<CommandId> =
            self.running.iter().filter(|r| shared_part(motion, &r.motion).is_some()).map(|r| r.id).collect();
        self.interrupt(&ids, by, out);
    }

    /// Marks running motions as interrupted and cancels them; returns those whose end is still to come.
    fn interrupt(&mut self, ids: &[CommandId], by: CommandId, out: &mut Vec<Action>) -> Vec<CommandId> {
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
                self.reply(out, r.session, Reply { id, body: ReplyBody::InterruptedBy(by) });
                self.ended(id, out);
            }
        }
        waiting
    }

    /// A motion has ended: STOPs waiting only for it may be answered.
    fn ended(&mut self, id: CommandId, out: &mut Vec<Action>) {
        for stop in &mut self.stops {
            stop.waiting.retain(|w| *w != id);
        }
        self.answer_stops(out);
    }

    /// Answers the STOPs whose motions have all ended and whose robot stop has been confirmed (or refused).
    fn answer_stops(&mut self, out: &mut Vec<Action>) {
        let (done, pending): (Vec<PendingStop>, Vec<PendingStop>) =
            std::mem::take(&mut self.stops).into_iter().partition(|s| s.waiting.is_empty() && s.robot.is_some());
        self.stops = pending;
        for stop in done {
            let body = match stop.robot {
                Some(Err(e)) => ko_body(&e),
                _ => ReplyBody::Completed(None),
            };
            self.reply(out, stop.session, Reply { id: stop.id, body });
        }
    }

    fn notify(&mut self, out: &mut Vec<Action>, except: Option<SessionId>, command: Option<CommandId>, notification: &Notification) {
        let kind = notification.kind();
        let text = notification.to_string();
        for (session, state) in &mut self.sessions {
            let wanted = state.profile.is_some() && kind.is_none_or(|k| state.subscriptions.contains(k));
            if wanted && Some(*session) != except {
                for (command, text) in state.order.deliver(command, text.clone()) {
                    out.push(Action::Send { session: *session, command, text });
                }
            }
        }
    }

    fn reply(&mut self, out: &mut Vec<Action>, session: SessionId, reply: Reply) {
        self.send(out, session, Some(reply.id), reply.to_string());
    }

    fn send(&mut self, out: &mut Vec<Action>, session: SessionId, command: Option<CommandId>, text: String) {
        // Replies to a closed session go nowhere: its motions still run and end (supervisory control).
        if let Some(state) = self.sessions.get_mut(&session) {
            for (command, text) in state.order.deliver(command, text) {
                out.push(Action::Send { session, command, text });
            }
        }
    }
}

fn ko_body(error: &RobotError) -> ReplyBody {
    let code = match error {
        RobotError::Rejected { .. } => KoCode::Rejected,
        RobotError::Failed { .. } | RobotError::Cancelled => KoCode::Failed,
        RobotError::Unavailable { .. } | RobotError::Silent { .. } | RobotError::Lost { .. } | RobotError::NotStill { .. } => {
            KoCode::Unavailable
        }
        RobotError::ParamRefused { .. } | RobotError::ParamType { .. } => KoCode::BadValue,
    };
    ReplyBody::Ko { code, text: error.to_string() }
}

fn shared_part(a: &Motion, b: &Motion) -> Option<BodyPart> {
    a.body_parts().iter().copied().find(|part| b.body_parts().contains(part))
}

fn object_of(motion: &Motion) -> String {
    match motion {
        Motion::Grab { object } | Motion::Drop { object } | Motion::GotoObject { object } => object.to_string(),
        other => other.name().to_owned(),
    }
}

/// Compares without stopping at the first difference, so timing does not reveal how much of a guess was right.
fn same_secret(given: &str, expected: &str) -> bool {
    let (a, b) = (given.as_bytes(), expected.as_bytes());
    let mut diff = u8::from(a.len() != b.len());
    for (x, y) in a.iter().zip(b) {
        diff |= x ^ y;
    }
    diff == 0
}

/// SET's text as the name map's type, within its range.
fn typed_value(name: &str, spec: &ParamSpec, text: &str) -> Result<ParamValue, Ko> {
    let wrong = || (KoCode::BadValue, format!("{name} takes a {} value, not {text:?}", spec.kind));
    let value = match spec.kind {
        ParamKind::Float => ParamValue::Float(text.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(wrong)?),
        ParamKind::Integer => ParamValue::Integer(text.parse::<i64>().map_err(|_| wrong())?),
        ParamKind::Bool => match text.to_ascii_lowercase().as_str() {
            "true" | "on" | "1" => ParamValue::Bool(true),
            "false" | "off" | "0" => ParamValue::Bool(false),
            _ => return Err(wrong()),
        },
        ParamKind::String => ParamValue::String(text.to_owned()),
    };
    let number = match value {
        ParamValue::Float(v) => Some(v),
        // Integers in the map's range are far below 2^53, so the conversion is exact where it matters.
        ParamValue::Integer(v) => Some(v as f64),
        _ => None,
    };
    if let Some(v) = number {
        let below = spec.min.is_some_and(|min| v < min);
        let above = spec.max.is_some_and(|max| v > max);
        if below || above {
            let show = |b: Option<f64>| b.map_or("-".to_owned(), |b| b.to_string());
            return Err((KoCode::OutOfRange, format!("{name} {v} is outside [{}, {}]", show(spec.min), show(spec.max))));
        }
    }
    Ok(value)
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
