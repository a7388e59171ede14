//! Sessions and who may do what: greeting, CONNECT with profile and secret, the control lock, subscriptions, idle
//! expiry, resumption, and the delivery of every line to a session in the order its replies are due.
//!
//! Sessions and connections: a session is first served on the connection it was opened on (same id). When the
//! connection of a connected session ends without DISCONNECT, the session is *detached*: it keeps its lock,
//! subscriptions and commands for `resume_grace_s`, and the lines addressed to it are kept (at most
//! `resume_buffer_lines`, the oldest dropped first). `CONNECT <profile> [<secret>] RESUME <token>` on a new
//! connection re-attaches it: the new connection's lines are the session's from then on, and the kept lines
//! follow the reply. A session is resumed from a connection that is still open too (a half-open socket the
//! gateway has not noticed yet): that connection is closed. A connection whose session moved on is ignored.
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
use rand::RngCore as _;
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

/// A connected session whose connection is gone, kept for `CONNECT ... RESUME <token>`.
#[derive(Debug)]
struct Detached {
    /// When its grace period ends.
    until: Instant,
    /// The lines addressed to it since, oldest first, with the command each is about (for the transcript).
    missed: VecDeque<(Option<CommandId>, String)>,
    /// Lines dropped from the front of `missed` to keep it within `resume_buffer_lines`.
    dropped: u64,
    /// How its connection ended: the `CONTROL RELEASED` reason if the grace period runs out.
    reason: CloseReason,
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
    /// The connection (the server's id for it) the session's lines go to: its own at first, the one it resumed
    /// on later; `None` while detached.
    connection: Option<SessionId>,
    /// Set while the session waits to be resumed.
    detached: Option<Detached>,
    /// What `RESUME` must give, once connected (a new one at each resume).
    token: Option<String>,
}

impl Session {
    /// Sends a line that is due, or keeps it while the session is detached.
    fn emit(&mut self, session: SessionId, command: Option<CommandId>, text: String, keep: usize, out: &mut Vec<Action>) {
        match (self.connection, &mut self.detached) {
            (Some(connection), _) => out.push(Action::Send { session: connection, command, text }),
            (None, Some(detached)) => {
                if detached.missed.len() >= keep {
                    detached.missed.pop_front();
                    detached.dropped += 1;
                }
                detached.missed.push_back((command, text));
            }
            (None, None) => tracing::debug!(session = session.0, "line for a session without connection dropped"),
        }
    }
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
    /// Connections serving a session they resumed (connection -> session).
    resumed_on: HashMap<SessionId, SessionId>,
    /// No detached session's grace period ends before this (a lower bound, like `idle_check`).
    resume_check: Option<Instant>,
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
            resumed_on: HashMap::new(),
            resume_check: None,
        }
    }

    /// The session a connection's lines belong to: its own, or the one it resumed. `None` for a connection whose
    /// session moved to another connection (its late lines and its close are ignored) or that is closed.
    pub(super) fn session_of(&self, connection: SessionId) -> Option<SessionId> {
        if let Some(session) = self.resumed_on.get(&connection) {
            return Some(*session);
        }
        self.open.get(&connection).filter(|s| s.connection == Some(connection)).map(|_| connection)
    }

    /// When the earliest grace period of a detached session may end.
    pub(super) fn resume_check(&self) -> Option<Instant> {
        self.resume_check
    }

    /// Sessions waiting to be resumed.
    pub(super) fn detached_count(&self) -> usize {
        self.open.values().filter(|s| s.detached.is_some()).count()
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

    /// Sessions with a connection (detached ones are not counted).
    pub(super) fn len(&self) -> usize {
        self.open.values().filter(|s| s.connection.is_some()).count()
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
            connection: Some(session),
            detached: None,
            token: None,
        };
        self.open.insert(session, state);
        self.unauthenticated.push_back((now + self.config.auth_timeout(), session));
        // The transcript (and so the bag) says where each session came from.
        out.push(Action::Opened { session, peer, subject: certificate.map(|c| c.subject) });
        let deadline = now + self.config.idle_timeout();
        self.idle_check = earliest(self.idle_check, deadline);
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
        let Some(state) = self.open.remove(&session) else { return };
        if self.lock == Some(session) {
            self.release(session, reason.word(), out);
        }
        if let Some(connection) = state.connection {
            self.resumed_on.remove(&connection);
            out.push(Action::Close { session: connection });
        }
    }

    /// The connection of `session` ended without DISCONNECT (dropped, idle, not reading). A connected session is
    /// detached for `resume_grace_s`, keeping its lock; any other ends. Beyond `max_sessions` detached sessions,
    /// the one whose grace ends first ends now.
    pub(super) fn connection_lost(&mut self, session: SessionId, reason: CloseReason, now: Instant, out: &mut Vec<Action>) {
        let grace = self.config.resume_grace();
        let resumable = !grace.is_zero() && self.open.get(&session).is_some_and(|s| s.profile.is_some() && s.detached.is_none());
        if !resumable {
            return self.close(session, reason, out);
        }
        if reason == CloseReason::IdleTimeout {
            let text = format!("idle timeout; RESUME within {} s keeps the session", self.config.resume_grace_s);
            self.send(out, session, None, Notification::SessionClosing { reason: text }.to_string());
        }
        let Some(state) = self.open.get_mut(&session) else { return };
        if let Some(connection) = state.connection.take() {
            self.resumed_on.remove(&connection);
            out.push(Action::Close { session: connection });
        }
        let until = now + grace;
        state.detached = Some(Detached { until, missed: VecDeque::new(), dropped: 0, reason });
        self.resume_check = earliest(self.resume_check, until);
        tracing::info!(session = session.0, reason = reason.word(), grace_s = self.config.resume_grace_s, "session detached; it may resume");
        while self.detached_count() > self.config.max_sessions {
            let first = self.open.iter().filter_map(|(id, s)| s.detached.as_ref().map(|d| (d.until, *id))).min();
            let Some((_, oldest)) = first else { break };
            self.end_detached(oldest, out);
        }
    }

    /// Ends the detached sessions whose grace period is over: their lock is released (with the reason their
    /// connection ended) and their kept lines dropped.
    pub(super) fn expire_detached(&mut self, now: Instant, out: &mut Vec<Action>) {
        if self.resume_check.is_none_or(|at| at > now) {
            return;
        }
        let expired: Vec<SessionId> = self
            .open
            .iter()
            .filter(|(_, s)| s.detached.as_ref().is_some_and(|d| d.until <= now))
            .map(|(id, _)| *id)
            .collect();
        for session in expired {
            self.end_detached(session, out);
        }
        self.resume_check = self.first_grace_end();
    }

    /// When the first grace period of a detached session ends.
    fn first_grace_end(&self) -> Option<Instant> {
        self.open.values().filter_map(|s| s.detached.as_ref().map(|d| d.until)).min()
    }

    fn end_detached(&mut self, session: SessionId, out: &mut Vec<Action>) {
        let Some(state) = self.open.remove(&session) else { return };
        let reason = state.detached.as_ref().map_or(CloseReason::Dropped, |d| d.reason);
        let kept = state.detached.as_ref().map_or(0, |d| d.missed.len());
        tracing::info!(session = session.0, lines = kept, "detached session not resumed in time; ended");
        if self.lock == Some(session) {
            self.release(session, reason.word(), out);
        }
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
        let expired: Vec<SessionId> = self
            .open
            .iter()
            .filter(|(_, s)| s.connection.is_some() && now.duration_since(s.last_input) >= idle)
            .map(|(id, _)| *id)
            .collect();
        for session in expired {
            self.connection_lost(session, CloseReason::IdleTimeout, now, out);
        }
        self.idle_check = self.open.values().filter(|s| s.connection.is_some()).map(|s| s.last_input + idle).min();
    }

    fn needs_no_secret(&self, profile: &str) -> bool {
        self.config.profiles.get(profile).is_some_and(|p| p.secret.is_none())
    }

    pub(super) fn is_connected(&self, session: SessionId) -> bool {
        self.open.get(&session).is_some_and(|s| s.profile.is_some())
    }

    /// CONNECT: a known profile, with its secret when it has one, once per session; with `resume`, the session is
    /// the detached (or still attached) one that token was given to, and `session` is only the connection's shell.
    pub(super) fn connect(
        &mut self,
        session: SessionId,
        id: CommandId,
        profile: &str,
        secret: Option<&str>,
        resume: Option<&str>,
        now: Instant,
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
        let connected = if config.secret.is_some() || certified { Connected::Verified } else { Connected::Open };
        if config.secret.is_none() && !certified {
            // Sessions waiting to be resumed hold no connection: they are not counted (until resumed).
            let max = self.config.max_open_profile_sessions();
            let open = self
                .open
                .values()
                .filter(|s| s.connection.is_some() && s.certified != s.profile && s.profile.as_ref().is_some_and(|p| self.needs_no_secret(p)))
                .count();
            if open >= max {
                return Err(Refusal::new(
                    KoCode::Unavailable,
                    format!("{open} sessions of profiles without a secret are connected, the most there may be; try later or use a profile with its secret"),
                ));
            }
        }
        if let Some(token) = resume {
            self.resume(session, id, profile, token, now, out)?;
            return Ok(connected);
        }
        let may_control = config.may_control;
        let token = new_token();
        if let Some(state) = self.open.get_mut(&session) {
            state.profile = Some(profile.to_owned());
            state.may_control = may_control;
            state.token = Some(token.clone());
        }
        let role = if may_control { "CONTROL" } else { "QUERY" };
        let result = format!("SESSION {} PROFILE {profile} {role} TOKEN {token}", session.0);
        self.reply(out, session, Reply::completed(id, Some(result)));
        Ok(connected)
    }

    /// `CONNECT ... RESUME <token>` from the connection of `shell` (authenticated for `profile` already): the
    /// session given that token moves to this connection, with a new token, and its kept lines follow the reply.
    fn resume(&mut self, shell: SessionId, id: CommandId, profile: &str, token: &str, now: Instant, out: &mut Vec<Action>) -> Result<(), Refusal> {
        let target = self
            .open
            .iter()
            .filter(|(other, s)| **other != shell && s.profile.as_deref() == Some(profile))
            .find(|(_, s)| s.token.as_deref().is_some_and(|t| same_secret(token, t)))
            .map(|(other, _)| *other);
        let Some(target) = target else {
            let text = format!(
                "no session of profile {profile} to resume with that token: never given, resumed already, or its grace of {} s is over; CONNECT without RESUME opens a new one",
                self.config.resume_grace_s
            );
            return Err(Refusal::new(KoCode::UnknownSession, text));
        };
        let Some(shell_state) = self.open.get(&shell) else { return Ok(()) };
        let (peer, certified, connection) = (shell_state.peer, shell_state.certified.clone(), shell_state.connection);
        let Some(connection) = connection else { return Ok(()) };
        let token = new_token();
        let Some(state) = self.open.get_mut(&target) else { return Ok(()) };
        // A session still attached (its old socket half-open, not noticed yet) leaves that connection.
        let old = state.connection.replace(connection);
        let detached = state.detached.take();
        state.peer = peer;
        state.certified = certified;
        state.last_input = now;
        state.token = Some(token.clone());
        let role = if state.may_control { "CONTROL" } else { "QUERY" };
        if let Some(old) = old {
            self.resumed_on.remove(&old);
            out.push(Action::Close { session: old });
            tracing::info!(session = target.0, connection = old.0, "session resumed from another connection; the old one is closed");
        }
        self.resumed_on.insert(connection, target);
        let (missed, dropped) = detached.map_or((VecDeque::new(), 0), |d| (d.missed, d.dropped));
        let mut result = format!("SESSION {} PROFILE {profile} {role} TOKEN {token} RESUMED {}", target.0, missed.len());
        if dropped > 0 {
            result.push_str(&format!(" DROPPED {dropped}"));
        }
        // The reply goes out through the shell (it knows the CONNECT's tag and place), which then goes.
        self.reply(out, shell, Reply::completed(id, Some(result)));
        self.open.remove(&shell);
        tracing::info!(session = target.0, connection = connection.0, lines = missed.len(), dropped, "session resumed");
        for (command, text) in missed {
            out.push(Action::Send { session: connection, command, text });
        }
        self.resume_check = self.first_grace_end();
        self.idle_check = earliest(self.idle_check, now + self.config.idle_timeout());
        Ok(())
    }

    /// CONTROL BEGIN: takes the lock when nobody holds it, and tells the others.
    pub(super) fn control_begin(&mut self, session: SessionId, id: CommandId, out: &mut Vec<Action>) -> Result<(), Refusal> {
        self.may_control(session)?;
        match self.lock {
            Some(holder) if holder != session => return Err(self.locked(holder)),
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

    /// CONTROL TAKE: takes the lock whoever holds it (a session waiting to resume included), for profiles that
    /// may; the session that held it is told, whatever it subscribed to (kept for it if it is detached).
    pub(super) fn control_take(&mut self, session: SessionId, id: CommandId, out: &mut Vec<Action>) -> Result<(), Refusal> {
        self.may_control(session)?;
        let profile = self.open.get(&session).and_then(|s| s.profile.clone()).unwrap_or_default();
        if !self.config.profiles.get(&profile).is_some_and(|p| p.may_take_control) {
            return Err(Refusal::new(KoCode::Forbidden, format!("profile {profile} may not take control from another session; CONTROL BEGIN")));
        }
        let Some(holder) = self.lock.filter(|holder| *holder != session) else {
            return self.control_begin(session, id, out);
        };
        self.lock = Some(session);
        tracing::warn!(session = session.0, from = holder.0, "control taken from another session");
        let taken_by = Notification::ControlTakenBy { session: session.0, profile: profile.clone() };
        self.send(out, holder, None, taken_by.to_string());
        self.reply(out, session, Reply::completed(id, Some(format!("TAKEN FROM {}", holder.0))));
        let taken = Notification::ControlTaken { session: session.0, profile };
        self.notify_all_but(out, &[session, holder], None, &taken);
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
            Some(holder) => Err(self.locked(holder)),
            None => Err(Refusal::new(KoCode::NotInControl, "CONTROL BEGIN first")),
        }
    }

    /// `LOCKED`: who holds control, and whether it waits to be resumed.
    fn locked(&self, holder: SessionId) -> Refusal {
        let text = match self.open.get(&holder).and_then(|s| s.detached.as_ref()) {
            Some(_) => format!(
                "session {} holds control; its connection dropped and it may resume within {} s (CONTROL TAKE takes it now)",
                holder.0, self.config.resume_grace_s
            ),
            None => format!("session {} holds control", holder.0),
        };
        Refusal::new(KoCode::Locked, text)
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
        self.notify_all_but(out, except.as_slice(), command, notification);
    }

    fn notify_all_but(&mut self, out: &mut Vec<Action>, except: &[SessionId], command: Option<CommandId>, notification: &Notification) {
        let kind = notification.kind();
        let text = notification.to_string();
        let keep = self.config.resume_buffer_lines;
        for (session, state) in &mut self.open {
            let wanted = state.profile.is_some() && kind.is_none_or(|k| state.subscriptions.contains(k));
            if wanted && !except.contains(session) {
                let text = stamped(state, self.robot_time_ns, tagged(state, command, text.clone()));
                for (command, text) in state.order.deliver(command, text) {
                    state.emit(*session, command, text, keep, out);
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
        // Replies to a closed session go nowhere: its motions still run and end (supervisory control). A detached
        // session keeps them for its resume.
        let keep = self.config.resume_buffer_lines;
        if let Some(state) = self.open.get_mut(&session) {
            let text = stamped(state, self.robot_time_ns, tagged(state, command, text));
            for (command, text) in state.order.deliver(command, text) {
                state.emit(session, command, text, keep, out);
            }
        }
    }

}

/// A lower-bound check time brought forward to `at` when that is earlier.
fn earliest(check: Option<Instant>, at: Instant) -> Option<Instant> {
    Some(check.map_or(at, |c| c.min(at)))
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

/// A resume token: 128 random bits, in hex.
fn new_token() -> String {
    let mut bytes = [0u8; 16];
    rand::rng().fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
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
