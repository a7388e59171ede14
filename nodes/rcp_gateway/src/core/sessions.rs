//! Sessions and who may do what: greeting, CONNECT with profile and secret, the control lock, subscriptions, idle
//! expiry, and the delivery of every line to a session in the order its replies are due.
//!
//! Limits on sessions that have not authenticated (rules):
//! 1. At most [`GatewayConfig::max_unauthenticated`] (half the slots) at once: a new connection beyond them closes
//!    the oldest unauthenticated session (`KO RCP UNAVAILABLE ...`), so idle sockets never keep an operator out.
//! 2. A session not CONNECTed within `auth_timeout_s` gets `KO RCP NOT_CONNECTED ...` and is closed.
//! 3. The `max_bad_secrets`-th `BAD_SECRET` of a session is followed by `KO RCP BAD_SECRET ...` and the close.
//! 4. At most [`GatewayConfig::max_open_profile_sessions`] (a quarter of the slots) are connected to profiles that
//!    need no secret: one more such CONNECT is `KO ... UNAVAILABLE` and the session stays unauthenticated. With
//!    rule 1, a quarter of the slots is always left to sessions that know a secret.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use rcp_protocol::encode::{self, Greeting, Notification, Reply, ReplyBody};
use rcp_protocol::{ClientTag, CommandId, KoCode, NotificationKind, NotificationSet};

use super::{Action, Certificate, CloseReason, Refusal, SessionId};
use crate::config::GatewayConfig;
use crate::reply_order::ReplyOrder;

/// How a CONNECT that was answered ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Connected {
    /// The session is connected, with the profile's secret.
    Verified,
    /// The session is connected to a profile that needs no secret.
    Open,
    /// `BAD_SECRET` was answered (and the session perhaps closed).
    BadSecret,
}

#[derive(Debug)]
struct Session {
    peer: SocketAddr,
    /// The profile the session's TLS client certificate is mapped to.
    certified: Option<String>,
    bad_secrets: u32,
    profile: Option<String>,
    may_control: bool,
    subscriptions: NotificationSet,
    last_input: Instant,
    /// First answers of untagged lines go out in the order of the lines (a client tells ids apart by it).
    order: ReplyOrder,
    /// The client tags of the session's commands not yet finally answered: every line about one ends with it.
    tags: HashMap<CommandId, ClientTag>,
}

/// Every open session, the control lock, and the only way lines reach a session.
#[derive(Debug)]
pub(super) struct Sessions {
    config: Arc<GatewayConfig>,
    next_session: u64,
    open: BTreeMap<SessionId, Session>,
    lock: Option<SessionId>,
    /// No session goes idle before this (a lower bound, refreshed by [`close_idle`](Self::close_idle)), so the
    /// core's next deadline stays O(1).
    idle_check: Option<Instant>,
    /// Sessions opened and not yet authenticated, oldest first, with their auth deadline (entries of sessions
    /// that authenticated or closed since are skipped when met).
    unauthenticated: VecDeque<(Instant, SessionId)>,
    /// The robot's clock now (ns since the epoch), for the sessions that asked for `SUBSCRIBE TIME`.
    robot_time_ns: Option<i64>,
}

impl Sessions {
    pub(super) fn new(config: Arc<GatewayConfig>) -> Self {
        Sessions {
            config,
            next_session: 1,
            open: BTreeMap::new(),
            lock: None,
            idle_check: None,
            unauthenticated: VecDeque::new(),
            robot_time_ns: None,
        }
    }

    /// The robot's clock now: what lines made from here on are stamped with.
    pub(super) fn set_robot_time(&mut self, ns: Option<i64>) {
        if ns.is_some() {
            self.robot_time_ns = ns;
        }
    }

    /// Where a session connects from.
    pub(super) fn peer(&self, session: SessionId) -> Option<SocketAddr> {
        self.open.get(&session).map(|s| s.peer)
    }

    /// When the oldest unauthenticated session's time is up.
    pub(super) fn auth_check(&self) -> Option<Instant> {
        self.unauthenticated.front().map(|(at, _)| *at)
    }

    fn unauthenticated_count(&mut self) -> usize {
        let open = &self.open;
        self.unauthenticated.retain(|(_, s)| open.get(s).is_some_and(|s| s.profile.is_none()));
        self.unauthenticated.len()
    }

    /// Closes the sessions whose auth deadline has passed (rule 2).
    pub(super) fn close_unauthenticated(&mut self, now: Instant, out: &mut Vec<Action>) {
        while let Some(&(at, session)) = self.unauthenticated.front() {
            if at > now {
                break;
            }
            self.unauthenticated.pop_front();
            if self.open.get(&session).is_some_and(|s| s.profile.is_none()) {
                let text = format!("no CONNECT within {} s; closing", self.config.auth_timeout_s);
                self.refuse_and_close(session, KoCode::NotConnected, text, CloseReason::AuthTimeout, out);
            }
        }
    }

    /// A `KO RCP <code> <text>` line, then the close.
    fn refuse_and_close(&mut self, session: SessionId, code: KoCode, text: String, reason: CloseReason, out: &mut Vec<Action>) {
        self.send(out, session, None, encode::Refusal { code, text }.to_string());
        self.close(session, reason, out);
    }

    /// A `BAD_SECRET` answer for `id`; the session's last one closes it (rule 3).
    pub(super) fn bad_secret(&mut self, session: SessionId, id: CommandId, text: String, out: &mut Vec<Action>) {
        self.reply(out, session, Reply::ko(id, KoCode::BadSecret, text));
        let Some(state) = self.open.get_mut(&session) else { return };
        state.bad_secrets += 1;
        if state.bad_secrets >= self.config.max_bad_secrets {
            let text = format!("{} wrong secrets; closing", state.bad_secrets);
            self.refuse_and_close(session, KoCode::BadSecret, text, CloseReason::BadSecrets, out);
        }
    }

    pub(super) fn len(&self) -> usize {
        self.open.len()
    }

    pub(super) fn controller(&self) -> Option<SessionId> {
        self.lock
    }

    pub(super) fn contains(&self, session: SessionId) -> bool {
        self.open.contains_key(&session)
    }

    /// When the next session may go idle.
    pub(super) fn idle_check(&self) -> Option<Instant> {
        self.idle_check
    }

    /// A new connection from `peer`: gives it an id and sends the greeting; beyond the unauthenticated half of
    /// the slots, the oldest unauthenticated session makes room (rule 1).
    pub(super) fn open(&mut self, now: Instant, peer: SocketAddr, certificate: Option<Certificate>, out: &mut Vec<Action>) -> SessionId {
        while self.unauthenticated_count() >= self.config.max_unauthenticated() {
            let Some((_, oldest)) = self.unauthenticated.pop_front() else { break };
            let text = format!("{} connections are waiting for CONNECT; the oldest is closed", self.config.max_unauthenticated());
            self.refuse_and_close(oldest, KoCode::Unavailable, text, CloseReason::Evicted, out);
        }
        let session = SessionId(self.next_session);
        self.next_session += 1;
        let subscriptions = self.config.default_subscription_set();
        let certified = certificate.as_ref().and_then(|c| c.profile.clone());
        let state = Session {
            peer,
            certified: certified.clone(),
            bad_secrets: 0,
            profile: None,
            may_control: false,
            subscriptions,
            last_input: now,
            order: Default::default(),
            tags: HashMap::new(),
        };
        self.open.insert(session, state);
        self.unauthenticated.push_back((now + self.config.auth_timeout(), session));
        // The transcript (and so the bag) says where each session came from.
        out.push(Action::Opened { session, peer, subject: certificate.map(|c| c.subject) });
        let deadline = now + self.config.idle_timeout();
        self.idle_check = Some(self.idle_check.map_or(deadline, |d| d.min(deadline)));
        let profiles: Vec<&str> = self.config.profiles.keys().map(String::as_str).collect();
        let mut text = format!("rcp_gateway ready, session {}; CONNECT <profile> [<secret>], profiles {}", session.0, profiles.join(", "));
        if let Some(profile) = &certified {
            text.push_str(&format!("; your certificate is profile {profile}: CONNECT {profile}"));
        }
        let greeting = Greeting { version: rcp_protocol::PROTOCOL_VERSION.into(), text };
        self.send(out, session, None, greeting.to_string());
        session
    }

    /// A line arrived from `session` and was given `id`: the session is not idle, and `id`'s first answer is due
    /// after those of the lines before it, unless the line is tagged: a tagged command's lines carry its tag and
    /// go out at once (the client pairs them by tag).
    pub(super) fn received(&mut self, session: SessionId, id: CommandId, tag: Option<ClientTag>, now: Instant) {
        if let Some(state) = self.open.get_mut(&session) {
            state.last_input = now;
            match tag {
                Some(tag) => {
                    state.tags.insert(id, tag);
                }
                None => state.order.received(id),
            }
        }
    }

    /// Ends a session: tells it why when the gateway ends it, releases the lock it held, and asks the server to
    /// close it.
    pub(super) fn close(&mut self, session: SessionId, reason: CloseReason, out: &mut Vec<Action>) {
        let told = match reason {
            CloseReason::Shutdown => Some("gateway shutting down"),
            CloseReason::IdleTimeout => Some("idle timeout"),
            CloseReason::Revoked => Some("certificate revoked"),
            _ => None,
        };
        if let Some(reason) = told {
            self.send(out, session, None, Notification::SessionClosing { reason: reason.into() }.to_string());
        }
        if self.open.remove(&session).is_none() {
            return;
        }
        if self.lock == Some(session) {
            self.release(session, reason.word(), out);
        }
        out.push(Action::Close { session });
    }

    /// Closes every session, for shutdown.
    pub(super) fn close_all(&mut self, reason: CloseReason, out: &mut Vec<Action>) {
        let sessions: Vec<SessionId> = self.open.keys().copied().collect();
        for session in sessions {
            self.close(session, reason, out);
        }
    }

    /// Closes the sessions that sent nothing for the idle timeout, once the earliest of them may be due.
    pub(super) fn close_idle(&mut self, now: Instant, out: &mut Vec<Action>) {
        if self.idle_check.is_none_or(|at| at > now) {
            return;
        }
        let idle = self.config.idle_timeout();
        let expired: Vec<SessionId> =
            self.open.iter().filter(|(_, s)| now.duration_since(s.last_input) >= idle).map(|(id, _)| *id).collect();
        for session in expired {
            self.close(session, CloseReason::IdleTimeout, out);
        }
        self.idle_check = self.open.values().map(|s| s.last_input + idle).min();
    }

    fn needs_no_secret(&self, profile: &str) -> bool {
        self.config.profiles.get(profile).is_some_and(|p| p.secret.is_none())
    }

    pub(super) fn is_connected(&self, session: SessionId) -> bool {
        self.open.get(&session).is_some_and(|s| s.profile.is_some())
    }

    /// CONNECT: a known profile, with its secret when it has one, once per session.
    pub(super) fn connect(
        &mut self,
        session: SessionId,
        id: CommandId,
        profile: &str,
        secret: Option<&str>,
        out: &mut Vec<Action>,
    ) -> Result<Connected, Refusal> {
        let Some(state) = self.open.get(&session) else { return Ok(Connected::BadSecret) };
        if let Some(current) = &state.profile {
            return Err(Refusal::new(KoCode::AlreadyConnected, format!("already connected as {current}; DISCONNECT first")));
        }
        let Some(config) = self.config.profiles.get(profile) else {
            let names: Vec<&str> = self.config.profiles.keys().map(String::as_str).collect();
            return Err(Refusal::new(KoCode::UnknownProfile, format!("no profile {profile:?}; profiles: {}", names.join(", "))));
        };
        // A certificate the config maps to this profile stands for its secret.
        let certified = secret.is_none() && state.certified.as_deref() == Some(profile);
        if let Some(expected) = config.secret.as_ref().filter(|_| !certified) {
            if !secret.is_some_and(|given| same_secret(given, expected)) {
                let text = format!("profile {profile} needs its secret: CONNECT {profile} <secret>");
                self.bad_secret(session, id, text, out);
                return Ok(Connected::BadSecret);
            }
        }
        if config.secret.is_none() && !certified {
            let max = self.config.max_open_profile_sessions();
            let open = self
                .open
                .values()
                .filter(|s| s.certified != s.profile && s.profile.as_ref().is_some_and(|p| self.needs_no_secret(p)))
                .count();
            if open >= max {
                return Err(Refusal::new(
                    KoCode::Unavailable,
                    format!("{open} sessions of profiles without a secret are connected, the most there may be; try later or use a profile with its secret"),
                ));
            }
        }
        let may_control = config.may_control;
        let connected = if config.secret.is_some() || certified { Connected::Verified } else { Connected::Open };
        if let Some(state) = self.open.get_mut(&session) {
            state.profile = Some(profile.to_owned());
            state.may_control = may_control;
        }
        let role = if may_control { "CONTROL" } else { "QUERY" };
        self.reply(out, session, Reply::completed(id, Some(format!("SESSION {} PROFILE {profile} {role}", session.0))));
        Ok(connected)
    }

    /// CONTROL BEGIN: takes the lock when nobody holds it, and tells the others.
    pub(super) fn control_begin(&mut self, session: SessionId, id: CommandId, out: &mut Vec<Action>) -> Result<(), Refusal> {
        self.may_control(session)?;
        match self.lock {
            Some(holder) if holder != session => {
                return Err(Refusal::new(KoCode::Locked, format!("session {} holds control", holder.0)));
            }
            Some(_) => self.reply(out, session, Reply::completed(id, Some("already in control".into()))),
            None => {
                self.lock = Some(session);
                self.reply(out, session, Reply::completed(id, None));
                let profile = self.open.get(&session).and_then(|s| s.profile.clone()).unwrap_or_default();
                let taken = Notification::ControlTaken { session: session.0, profile };
                self.notify(out, Some(session), None, &taken);
            }
        }
        Ok(())
    }

    /// CONTROL END: gives the lock back.
    pub(super) fn control_end(&mut self, session: SessionId, id: CommandId, out: &mut Vec<Action>) -> Result<(), Refusal> {
        if self.lock != Some(session) {
            return Err(Refusal::new(KoCode::NotInControl, "this session does not hold control"));
        }
        self.release(session, "CONTROL_END", out);
        self.reply(out, session, Reply::completed(id, None));
        Ok(())
    }

    fn release(&mut self, session: SessionId, reason: &str, out: &mut Vec<Action>) {
        self.lock = None;
        let released = Notification::ControlReleased { session: session.0, reason: reason.into() };
        self.notify(out, Some(session), None, &released);
    }

    /// The session's profile may control (STOP needs no more than this).
    pub(super) fn may_control(&self, session: SessionId) -> Result<(), Refusal> {
        match self.open.get(&session) {
            Some(s) if s.may_control => Ok(()),
            Some(s) => Err(Refusal::new(
                KoCode::Forbidden,
                format!("profile {} may only query", s.profile.as_deref().unwrap_or("-")),
            )),
            None => Err(Refusal::new(KoCode::NotConnected, "session closed")),
        }
    }

    /// The session may control and holds the lock (every command that moves or changes the robot).
    pub(super) fn in_control(&self, session: SessionId) -> Result<(), Refusal> {
        self.may_control(session)?;
        match self.lock {
            Some(holder) if holder == session => Ok(()),
            Some(holder) => Err(Refusal::new(KoCode::Locked, format!("session {} holds control", holder.0))),
            None => Err(Refusal::new(KoCode::NotInControl, "CONTROL BEGIN first")),
        }
    }

    /// SUBSCRIBE / UNSUBSCRIBE: changes the kinds of notification the session receives and says which it has.
    pub(super) fn change_subscriptions(
        &mut self,
        session: SessionId,
        id: CommandId,
        change: impl FnOnce(NotificationSet) -> NotificationSet,
        out: &mut Vec<Action>,
    ) {
        let Some(state) = self.open.get_mut(&session) else { return };
        state.subscriptions = change(state.subscriptions);
        let current = state.subscriptions;
        self.reply(out, session, Reply::completed(id, Some(format!("SUBSCRIBED {current}"))));
    }

    /// Sends `notification` to every connected session that chose its kind, except `except`.
    pub(super) fn notify(
        &mut self,
        out: &mut Vec<Action>,
        except: Option<SessionId>,
        command: Option<CommandId>,
        notification: &Notification,
    ) {
        let kind = notification.kind();
        let text = notification.to_string();
        for (session, state) in &mut self.open {
            let wanted = state.profile.is_some() && kind.is_none_or(|k| state.subscriptions.contains(k));
            if wanted && Some(*session) != except {
                let text = stamped(state, self.robot_time_ns, tagged(state, command, text.clone()));
                for (command, text) in state.order.deliver(command, text) {
                    out.push(Action::Send { session: *session, command, text });
                }
            }
        }
    }

    pub(super) fn reply(&mut self, out: &mut Vec<Action>, session: SessionId, reply: Reply) {
        let last = matches!(reply.body, ReplyBody::Completed(_) | ReplyBody::Ko { .. } | ReplyBody::InterruptedBy(_));
        self.send(out, session, Some(reply.id), reply.to_string());
        if last {
            // Nothing more is said about the command: its tag is done with.
            if let Some(state) = self.open.get_mut(&session) {
                state.tags.remove(&reply.id);
            }
        }
    }

    pub(super) fn send(&mut self, out: &mut Vec<Action>, session: SessionId, command: Option<CommandId>, text: String) {
        // Replies to a closed session go nowhere: its motions still run and end (supervisory control).
        if let Some(state) = self.open.get_mut(&session) {
            let text = stamped(state, self.robot_time_ns, tagged(state, command, text));
            for (command, text) in state.order.deliver(command, text) {
                out.push(Action::Send { session, command, text });
            }
        }
    }

}

/// `text` with ` @<robot seconds>.<ms>` at its end, when the session asked for `SUBSCRIBE TIME` and the robot's
/// clock is known.
fn stamped(state: &Session, robot_time_ns: Option<i64>, text: String) -> String {
    match robot_time_ns.filter(|_| state.subscriptions.contains(NotificationKind::Time)) {
        Some(ns) => format!("{text} @{}.{:03}", ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000) / 1_000_000),
        None => text,
    }
}

/// `text` with the session's tag for `command` at its end, when the client tagged that command.
fn tagged(state: &Session, command: Option<CommandId>, text: String) -> String {
    match command.and_then(|id| state.tags.get(&id)) {
        Some(tag) => format!("{text} {tag}"),
        None => text,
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
