//! One page's RCP session, sans-IO: what the page asks, what the TCP connection reports and when a retry is
//! due go in; what to do with the socket and what to tell the page come out. The driver in `server.rs` owns the
//! socket and the timer; this state machine owns the decisions, so reconnecting after a gateway restart or a
//! link outage, and the state of every command, are tested without any socket.
//!
//! Reconnecting resumes: the token of the CONNECT answer is kept, and the next connection sends
//! `CONNECT <profile> [<secret>] RESUME <token>`, so the gateway session (its control lock, its commands, the
//! lines it missed) goes on and open commands stay open. Only when the gateway no longer knows the session
//! (`UNKNOWN_SESSION`: restarted, or the grace period is over) are they marked lost and a new session opened.

use std::time::Duration;

use rcp_cli::track::{CommandState, CommandTracker};
use rcp_protocol::{decode_server_line, KoCode, Reply, ReplyBody, ServerLine};

use crate::protocol::{ClientMsg, LinkPhase, ServerMsg};

/// First wait before reconnecting; it doubles on each failure up to [`RETRY_MAX`].
pub const RETRY_FIRST: Duration = Duration::from_millis(500);
pub const RETRY_MAX: Duration = Duration::from_secs(5);

/// Where and how to connect.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    pub addr: String,
    pub profile: String,
    pub secret: Option<String>,
    pub control: bool,
}

/// What happened.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Page(ClientMsg),
    /// The TCP connection is open.
    TcpUp,
    TcpLine(String),
    /// It closed or failed (or could not be opened).
    TcpDown(String),
    /// The retry timer fired.
    RetryDue,
}

/// What to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Open(String),
    Send(String),
    Close,
    /// Fire [`Input::RetryDue`] after this long (replacing any earlier timer).
    RetryAfter(Duration),
    CancelRetry,
    ToPage(ServerMsg),
}

#[derive(Debug)]
pub struct Session {
    /// The only addresses this session may connect to: the gateway addresses of the HMI's config.
    gateways: Vec<String>,
    /// The operator secret the HMI holds, sent when the page gives none.
    held_secret: Option<String>,
    target: Option<Target>,
    phase: LinkPhase,
    tracker: CommandTracker,
    /// Failed attempts in a row.
    failures: u32,
    detail: String,
    /// The token of the gateway session, from its CONNECT answer: a new connection resumes it.
    token: Option<String>,
    /// The tracker index of the `CONNECT ... RESUME` in flight.
    resuming: Option<usize>,
    /// Counts the trackers: command indices are per tracker, so the page keys its rows by both.
    generation: u32,
}

impl Session {
    /// A session that may connect to `gateways` only; `held_secret` stands in for a secret the page leaves out.
    pub fn new(gateways: Vec<String>, held_secret: Option<String>) -> Self {
        Self {
            gateways,
            held_secret,
            target: None, phase: LinkPhase::Disconnected,
            tracker: CommandTracker::new(),
            failures: 0,
            detail: String::new(),
            token: None,
            resuming: None,
            generation: 0,
        }
    }

    pub fn phase(&self) -> LinkPhase {
        self.phase
    }

    pub fn tracker(&self) -> &CommandTracker {
        &self.tracker
    }

    /// Handles one input; `now_ms` stamps the log lines (ms since the Unix epoch).
    pub fn handle(&mut self, input: Input, now_ms: u64) -> Vec<Action> {
        let mut out = vec![];
        match input {
            Input::Page(ClientMsg::Connect { addr, profile, secret, control }) => {
                if profile.split_whitespace().count() != 1 || secret.as_deref().is_some_and(|s| s.split_whitespace().count() > 1) {
                    out.push(error("profile and secret are single words"));
                    return out;
                }
                // The page offers the configured addresses only; anything else is a page that was tampered with
                // or another program using the HMI to reach hosts the operator never configured.
                if !self.gateways.contains(&addr) {
                    out.push(error(&format!(
                        "refused: {addr} is not a gateway address of this HMI; it connects only to {} (gateway and \
                         gateway_direct in its config)",
                        self.gateways.join(" and ")
                    )));
                    return out;
                }
                if self.phase != LinkPhase::Disconnected {
                    self.lose_open_commands(&mut out, "connection replaced");
                    out.push(Action::Close);
                }
                let secret = secret.filter(|s| !s.trim().is_empty()).or_else(|| self.held_secret.clone());
                self.target = Some(Target { addr: addr.clone(), profile, secret, control });
                self.token = None;
                self.failures = 0;
                self.phase = LinkPhase::Connecting;
                self.detail.clear();
                out.push(Action::CancelRetry);
                out.push(Action::Open(addr));
                out.push(self.link_msg());
            }
            Input::Page(ClientMsg::Disconnect) => {
                let was = self.phase;
                self.target = None;
                self.token = None;
                out.push(Action::CancelRetry);
                if was == LinkPhase::Connected {
                    self.send("DISCONNECT", now_ms, &mut out);
                }
                if was != LinkPhase::Disconnected {
                    self.lose_open_commands(&mut out, "disconnected");
                    out.push(Action::Close);
                }
                self.phase = LinkPhase::Disconnected;
                self.detail = "disconnected by the operator".into();
                out.push(self.link_msg());
            }
            Input::Page(ClientMsg::Line { text }) => {
                let text = text.trim_end_matches(['\r', '\n']).to_owned();
                if text.contains(['\r', '\n']) || text.len() > rcp_protocol::MAX_LINE_BYTES {
                    out.push(error("one RCP line at a time, at most 1024 bytes"));
                } else if self.phase != LinkPhase::Connected {
                    out.push(error(&format!("not connected: {text:?} was not sent")));
                } else {
                    self.send(&text, now_ms, &mut out);
                }
            }
            Input::TcpUp => {
                if self.phase != LinkPhase::Connecting {
                    // A connection the page no longer wants.
                    out.push(Action::Close);
                    return out;
                }
                self.phase = LinkPhase::Connected;
                self.failures = 0;
                self.detail.clear();
                match self.token.clone() {
                    // The same gateway session goes on: its commands and their ids too.
                    Some(token) => {
                        out.push(self.link_msg());
                        let resume = format!("{} RESUME {token}", self.connect_line());
                        self.resuming = Some(self.send(&resume, now_ms, &mut out));
                    }
                    None => self.open_session(now_ms, &mut out),
                }
            }
            Input::TcpLine(line) => {
                if self.phase != LinkPhase::Connected {
                    return out;
                }
                if let Some(token) = rcp_cli::track::session_token(&line) {
                    self.token = Some(token);
                }
                // The token stands for the session: the page (and its log) does not need it.
                let shown = rcp_protocol::redact::redact_token(&rcp_cli::track::shown(&line)).into_owned();
                out.push(Action::ToPage(ServerMsg::Rcp { dir: "in", text: shown, index: None, t_ms: now_ms }));
                if self.resume_refused(&line, now_ms, &mut out) {
                    return out;
                }
                if let Some(u) = self.tracker.received(&line) {
                    if let Some(c) = self.tracker.commands().get(u.index) {
                        out.push(cmd_msg(u.index, Some(u.id).filter(|&id| id != 0), &mask_secret(&c.text), &u.state));
                    }
                    if self.resuming == Some(u.index) && u.state.is_final() {
                        self.resuming = None;
                    }
                }
            }
            Input::TcpDown(reason) => {
                if self.phase == LinkPhase::Disconnected {
                    return out;
                }
                self.resuming = None;
                if self.token.is_some() && self.target.is_some() {
                    // Kept open: the resumed session answers them.
                    self.detail = format!("{reason}; the session resumes on reconnecting");
                } else {
                    self.lose_open_commands(&mut out, &reason);
                    self.detail = reason;
                }
                if self.target.is_some() {
                    self.failures = self.failures.saturating_add(1);
                    self.phase = LinkPhase::Reconnecting;
                    out.push(Action::RetryAfter(retry_delay(self.failures)));
                } else {
                    self.phase = LinkPhase::Disconnected;
                }
                out.push(self.link_msg());
            }
            Input::RetryDue => {
                if let (LinkPhase::Reconnecting, Some(t)) = (self.phase, &self.target) {
                    self.phase = LinkPhase::Connecting;
                    out.push(Action::Open(t.addr.clone()));
                    out.push(self.link_msg());
                }
            }
        }
        out
    }

    /// The answer to the `CONNECT ... RESUME` in flight, when it is a KO: the session is gone (the gateway
    /// restarted, or the grace period is over), and with it its commands; on `UNKNOWN_SESSION` a new session is
    /// opened. Read by its tag before the tracker sees it: a restarted gateway numbers its commands from 1
    /// again, and the tracker would take the KO for the answer of an earlier line with that id.
    fn resume_refused(&mut self, line: &str, now_ms: u64, out: &mut Vec<Action>) -> bool {
        let Some(index) = self.resuming else { return false };
        let Some(c) = self.tracker.commands().get(index) else { return false };
        let (_, tag) = rcp_protocol::split_reply_tag(line);
        if tag.is_none() || tag != c.tag.as_deref() {
            return false;
        }
        let Ok(ServerLine::Reply(Reply { id, body: ReplyBody::Ko { code, text } })) = decode_server_line(line) else {
            return false;
        };
        let (shown, failed) = (mask_secret(&c.text), CommandState::Failed { code: code.to_string(), text });
        let id = Some(id.0);
        self.resuming = None;
        self.token = None;
        if code != KoCode::UnknownSession {
            out.push(cmd_msg(index, id, &shown, &failed));
            return true;
        }
        // The page still shows the old list until the link message of the new session: the resume line is
        // marked after the lost ones, which it is not.
        self.lose_open_commands(out, "the gateway no longer knows the session");
        out.push(cmd_msg(index, id, &shown, &failed));
        self.detail = "the session was not resumed: a new one is opened".into();
        self.open_session(now_ms, out);
        true
    }

    /// `CONNECT <profile> [<secret>]` for the target.
    fn connect_line(&self) -> String {
        match &self.target {
            Some(Target { profile, secret: Some(s), .. }) => format!("CONNECT {profile} {s}"),
            Some(Target { profile, secret: None, .. }) => format!("CONNECT {profile}"),
            None => String::new(),
        }
    }

    /// A new gateway session on this connection: CONNECT, and CONTROL BEGIN when asked. Commands start afresh
    /// (the page learns it from the link message first).
    fn open_session(&mut self, now_ms: u64, out: &mut Vec<Action>) {
        self.fresh_tracker();
        out.push(self.link_msg());
        let Some(control) = self.target.as_ref().map(|t| t.control) else { return };
        let connect = self.connect_line();
        self.send(&connect, now_ms, out);
        if control {
            self.send("CONTROL BEGIN", now_ms, out);
        }
    }

    fn send(&mut self, text: &str, now_ms: u64, out: &mut Vec<Action>) -> usize {
        let (index, wire) = self.tracker.tagged(text);
        out.push(Action::Send(wire));
        // The secret is the operator's; the log shows it masked, as the gateway's transcript does.
        let shown = mask_secret(text);
        out.push(Action::ToPage(ServerMsg::Rcp { dir: "out", text: shown.clone(), index: Some(index), t_ms: now_ms }));
        out.push(cmd_msg(index, None, &shown, &CommandState::Sent));
        index
    }

    /// The connection ended: commands without a final reply will never get one on it.
    fn lose_open_commands(&mut self, out: &mut Vec<Action>, reason: &str) {
        for c in self.tracker.open() {
            out.push(Action::ToPage(ServerMsg::Cmd {
                index: c.index,
                id: c.id,
                text: mask_secret(&c.text),
                state: "LOST".into(),
                detail: format!("connection ended ({reason}) before the final reply; the robot may still run it"),
                choices: vec![],
            }));
        }
        self.fresh_tracker();
    }

    fn fresh_tracker(&mut self) {
        self.tracker = CommandTracker::new();
        self.generation += 1;
    }

    fn link_msg(&self) -> Action {
        let addr = self.target.as_ref().map(|t| t.addr.clone()).unwrap_or_default();
        let (phase, detail, attempt, commands) = (self.phase, self.detail.clone(), self.failures, self.generation);
        Action::ToPage(ServerMsg::Link { phase, addr, detail, attempt, commands })
    }
}

/// Waits 0.5, 1, 2, 4, 5, 5, ... s.
pub fn retry_delay(failures: u32) -> Duration {
    let factor = 1u32 << failures.saturating_sub(1).min(8);
    (RETRY_FIRST * factor).min(RETRY_MAX)
}

fn error(text: &str) -> Action {
    Action::ToPage(ServerMsg::Error { text: text.to_owned() })
}

fn mask_secret(text: &str) -> String {
    let words: Vec<&str> = text.split_whitespace().collect();
    if words.len() >= 3 && words[0].eq_ignore_ascii_case("CONNECT") {
        format!("{} {} ***", words[0], words[1])
    } else {
        text.to_owned()
    }
}

fn cmd_msg(index: usize, id: Option<u64>, text: &str, state: &CommandState) -> Action {
    let (detail, choices) = match state {
        CommandState::Completed(Some(r)) => (rcp_protocol::redact::redact_token(r).into_owned(), vec![]),
        CommandState::Failed { code, text } => (format!("{code} {text}"), vec![]),
        CommandState::Interrupted { by } => (format!("by command {by}"), vec![]),
        CommandState::ChoosingStrategy(list) => (String::new(), list.clone()),
        _ => (String::new(), vec![]),
    };
    Action::ToPage(ServerMsg::Cmd { index, id, text: text.to_owned(), state: state.word().to_owned(), detail, choices })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session() -> Session {
        Session::new(vec!["127.0.0.1:4748".into(), "127.0.0.1:4747".into()], None)
    }

    fn connect() -> Input {
        Input::Page(ClientMsg::Connect { addr: "127.0.0.1:4748".into(), profile: "operator".into(), secret: Some("hoap3".into()), control: true })
    }

    fn sent(actions: &[Action]) -> Vec<String> {
        actions.iter().filter_map(|a| if let Action::Send(s) = a { Some(rcp_cli::track::shown(s).into_owned()) } else { None }).collect()
    }

    fn page(actions: &[Action]) -> Vec<ServerMsg> {
        actions.iter().filter_map(|a| if let Action::ToPage(m) = a { Some(m.clone()) } else { None }).collect()
    }

    fn states(actions: &[Action]) -> Vec<(usize, String)> {
        page(actions).into_iter().filter_map(|m| if let ServerMsg::Cmd { index, state, .. } = m { Some((index, state)) } else { None }).collect()
    }

    #[test]
    fn connecting_sends_connect_and_control_and_masks_the_secret() {
        let mut s = session();
        let a = s.handle(connect(), 0);
        assert!(a.contains(&Action::Open("127.0.0.1:4748".into())));
        assert!(sent(&a).is_empty(), "nothing is sent before the socket is up");
        let a = s.handle(Input::TcpUp, 1);
        assert_eq!(sent(&a), vec!["CONNECT operator hoap3", "CONTROL BEGIN"]);
        let logged: Vec<String> = page(&a).into_iter().filter_map(|m| if let ServerMsg::Rcp { text, .. } = m { Some(text) } else { None }).collect();
        assert_eq!(logged, vec!["CONNECT operator ***", "CONTROL BEGIN"]);
        assert_eq!(s.phase(), LinkPhase::Connected);
        let a = s.handle(Input::TcpLine("OK RCP 1.0 rcp_gateway ready, session 1".into()), 2);
        assert!(states(&a).is_empty());
        let a = s.handle(Input::TcpLine("OK COMMAND 1 COMPLETED SESSION 1 PROFILE operator CONTROL".into()), 3);
        assert_eq!(states(&a), vec![(0, "COMPLETED".into())]);
        // The secret never reaches the page, in no message.
        assert!(page(&a).iter().all(|m| !serde_json::to_string(m).expect("json").contains("hoap3")), "{a:?}");
    }

    #[test]
    fn every_command_shows_pending_at_once_then_follows_its_replies() {
        let mut s = session();
        s.handle(connect(), 0);
        s.handle(Input::TcpUp, 0);
        let a = s.handle(Input::Page(ClientMsg::Line { text: "MOVE WALKING FORWARD 2 STEPS".into() }), 10);
        assert_eq!(sent(&a), vec!["MOVE WALKING FORWARD 2 STEPS"]);
        assert_eq!(states(&a), vec![(2, "SENT".into())]);
        s.handle(Input::TcpLine("OK COMMAND 1 COMPLETED SESSION 1 PROFILE operator CONTROL".into()), 11);
        s.handle(Input::TcpLine("OK COMMAND 2 COMPLETED".into()), 11);
        assert_eq!(states(&s.handle(Input::TcpLine("OK COMMAND 3 QUEUED".into()), 12)), vec![(2, "QUEUED".into())]);
        let a = s.handle(Input::Page(ClientMsg::Line { text: "GRAB OBJECT(antenna)".into() }), 13);
        assert_eq!(states(&a), vec![(3, "SENT".into())]);
        s.handle(Input::TcpLine("OK COMMAND 4 QUEUED".into()), 14);
        let a = s.handle(Input::TcpLine("SELECT STRATEGY FOR 4 [right_arm, left_arm]".into()), 15);
        let choice = page(&a).into_iter().find_map(|m| if let ServerMsg::Cmd { state, choices, .. } = m { Some((state, choices)) } else { None });
        assert_eq!(choice, Some(("CHOOSING".into(), vec!["right_arm".into(), "left_arm".into()])));
        // Lines that are not one RCP line are refused without touching the socket.
        let a = s.handle(Input::Page(ClientMsg::Line { text: "A\nB".into() }), 16);
        assert!(sent(&a).is_empty() && matches!(page(&a)[..], [ServerMsg::Error { .. }]));
    }

    #[test]
    fn a_lost_connection_marks_open_commands_lost_and_reconnects_with_backoff() {
        let mut s = session();
        s.handle(connect(), 0);
        s.handle(Input::TcpUp, 0);
        s.handle(Input::Page(ClientMsg::Line { text: "MOVE WALKING FORWARD 9 STEPS".into() }), 1);
        let a = s.handle(Input::TcpDown("closed by the gateway".into()), 2);
        let lost: Vec<(usize, String)> = states(&a);
        assert_eq!(lost.len(), 3, "CONNECT, CONTROL BEGIN and the walk had no final reply: {lost:?}");
        assert!(lost.iter().all(|(_, st)| st == "LOST"));
        assert!(a.contains(&Action::RetryAfter(Duration::from_millis(500))));
        assert_eq!(s.phase(), LinkPhase::Reconnecting);
        // The gateway is still down: the waits grow.
        assert_eq!(s.handle(Input::RetryDue, 3), vec![Action::Open("127.0.0.1:4748".into()), Action::ToPage(ServerMsg::Link { phase: LinkPhase::Connecting, addr: "127.0.0.1:4748".into(), detail: "closed by the gateway".into(), attempt: 1, commands: 2 })]);
        let a = s.handle(Input::TcpDown("refused".into()), 4);
        assert!(a.contains(&Action::RetryAfter(Duration::from_secs(1))));
        s.handle(Input::RetryDue, 5);
        // Back: the session is opened again the same way.
        let a = s.handle(Input::TcpUp, 6);
        assert_eq!(sent(&a), vec!["CONNECT operator hoap3", "CONTROL BEGIN"]);
        assert_eq!(s.phase(), LinkPhase::Connected);
        assert_eq!(retry_delay(10), RETRY_MAX);
    }

    const TOKEN: &str = "0123456789abcdef0123456789abcdef";

    /// Connected, answered with a token, and walking.
    fn walking() -> Session {
        let mut s = session();
        s.handle(connect(), 0);
        s.handle(Input::TcpUp, 0);
        s.handle(Input::TcpLine(format!("OK COMMAND 1 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {TOKEN} #_0")), 1);
        s.handle(Input::TcpLine("OK COMMAND 2 COMPLETED #_1".into()), 1);
        s.handle(Input::Page(ClientMsg::Line { text: "MOVE WALKING FORWARD 9 STEPS".into() }), 2);
        assert_eq!(states(&s.handle(Input::TcpLine("OK COMMAND 3 STARTED #_2".into()), 3)), vec![(2, "STARTED".into())]);
        s
    }

    #[test]
    fn a_lost_connection_resumes_the_session_and_its_open_commands_finish() {
        let mut s = walking();
        let a = s.handle(Input::TcpDown("connection reset".into()), 4);
        assert!(states(&a).is_empty(), "nothing is lost while the session may resume: {a:?}");
        assert!(a.contains(&Action::RetryAfter(Duration::from_millis(500))));
        s.handle(Input::RetryDue, 5);
        let a = s.handle(Input::TcpUp, 6);
        assert_eq!(sent(&a), vec![format!("CONNECT operator hoap3 RESUME {TOKEN}")], "no CONTROL BEGIN: the lock is kept");
        // The page keeps the same command list: the walk's row is the one that finishes.
        let lists: Vec<u32> = page(&a).into_iter().filter_map(|m| if let ServerMsg::Link { commands, .. } = m { Some(commands) } else { None }).collect();
        assert_eq!(lists, vec![1]);
        // Neither the secret nor the token reaches the page.
        let json = serde_json::to_string(&page(&a)).expect("json");
        assert!(!json.contains("hoap3") && !json.contains(TOKEN), "{json}");
        let fresh = "fedcba9876543210fedcba9876543210";
        let a = s.handle(Input::TcpLine(format!("OK COMMAND 4 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN {fresh} RESUMED 1 #_3")), 7);
        assert_eq!(states(&a), vec![(3, "COMPLETED".into())]);
        assert!(!serde_json::to_string(&page(&a)).expect("json").contains(fresh));
        // The walk's answer, kept by the gateway while the link was down, finishes the walk.
        assert_eq!(states(&s.handle(Input::TcpLine("OK COMMAND 3 COMPLETED #_2".into()), 8)), vec![(2, "COMPLETED".into())]);
        // The next outage resumes with the new token.
        s.handle(Input::TcpDown("reset".into()), 9);
        s.handle(Input::RetryDue, 10);
        assert_eq!(sent(&s.handle(Input::TcpUp, 11)), vec![format!("CONNECT operator hoap3 RESUME {fresh}")]);
    }

    #[test]
    fn a_session_the_gateway_forgot_is_opened_anew_and_its_commands_are_lost() {
        let mut s = walking();
        s.handle(Input::TcpDown("connection reset".into()), 4);
        s.handle(Input::RetryDue, 5);
        s.handle(Input::TcpUp, 6);
        let a = s.handle(Input::TcpLine("KO COMMAND 1 UNKNOWN_SESSION no session of profile operator to resume with that token #_3".into()), 7);
        assert!(states(&a).contains(&(2, "LOST".into())), "{a:?}");
        // The resume line is the one answered KO; the earlier CONNECT with the id a restarted gateway reuses stays
        // as it was.
        let last_state_of = |i: usize| states(&a).into_iter().filter(|(j, _)| *j == i).last().map(|(_, st)| st);
        assert_eq!(last_state_of(3).as_deref(), Some("KO"), "{a:?}");
        assert!(!states(&a).contains(&(0, "KO".into())), "{a:?}");
        assert_eq!(sent(&a), vec!["CONNECT operator hoap3", "CONTROL BEGIN"]);
        // An operator's own disconnect forgets the token.
        s.handle(Input::Page(ClientMsg::Disconnect), 8);
        s.handle(connect(), 9);
        assert_eq!(sent(&s.handle(Input::TcpUp, 10)), vec!["CONNECT operator hoap3", "CONTROL BEGIN"]);
    }

    #[test]
    fn disconnect_says_goodbye_and_stops_reconnecting() {
        let mut s = session();
        s.handle(connect(), 0);
        s.handle(Input::TcpUp, 0);
        let a = s.handle(Input::Page(ClientMsg::Disconnect), 1);
        assert!(sent(&a).contains(&"DISCONNECT".to_owned()));
        assert!(a.contains(&Action::Close) && a.contains(&Action::CancelRetry));
        assert_eq!(s.phase(), LinkPhase::Disconnected);
        // The close that follows schedules nothing.
        assert!(s.handle(Input::TcpDown("closed".into()), 2).is_empty());
        assert!(s.handle(Input::RetryDue, 3).is_empty());
        let a = s.handle(Input::Page(ClientMsg::Line { text: "QUERY POSITION".into() }), 4);
        assert!(sent(&a).is_empty() && matches!(page(&a)[..], [ServerMsg::Error { .. }]));
    }

    #[test]
    fn only_the_configured_gateways_are_reached() {
        let mut s = session();
        let elsewhere = Input::Page(ClientMsg::Connect { addr: "10.0.0.1:22".into(), profile: "operator".into(), secret: None, control: false });
        let a = s.handle(elsewhere, 0);
        assert!(!a.iter().any(|a| matches!(a, Action::Open(_))), "{a:?}");
        let [ServerMsg::Error { text }] = &page(&a)[..] else { panic!("one error: {a:?}") };
        assert!(text.starts_with("refused: 10.0.0.1:22 is not a gateway address of this HMI; it connects only to 127.0.0.1:4748 and 127.0.0.1:4747"), "{text}");
        assert_eq!(s.phase(), LinkPhase::Disconnected);
        let direct = Input::Page(ClientMsg::Connect { addr: "127.0.0.1:4747".into(), profile: "operator".into(), secret: None, control: false });
        assert!(s.handle(direct, 1).contains(&Action::Open("127.0.0.1:4747".into())));
    }

    #[test]
    fn a_held_secret_stands_in_for_the_one_the_page_leaves_out() {
        let mut s = Session::new(vec!["127.0.0.1:4748".into()], Some("s3cret".into()));
        s.handle(Input::Page(ClientMsg::Connect { addr: "127.0.0.1:4748".into(), profile: "operator".into(), secret: None, control: false }), 0);
        let a = s.handle(Input::TcpUp, 1);
        assert_eq!(sent(&a), vec!["CONNECT operator s3cret"]);
        assert!(page(&a).iter().all(|m| !serde_json::to_string(m).expect("json").contains("s3cret")), "{a:?}");
        // One the page gives wins.
        s.handle(Input::Page(ClientMsg::Connect { addr: "127.0.0.1:4748".into(), profile: "operator".into(), secret: Some("typed".into()), control: false }), 2);
        assert_eq!(sent(&s.handle(Input::TcpUp, 3)), vec!["CONNECT operator typed"]);
    }
}
