//! Encoders of every line the robot side sends: replies, the greeting, strategy requests and notifications.
//!
//! Each type's `Display` prints the line without its terminator; [`line`] appends the LF. Free text is made
//! single-line (CR and LF become spaces) and single words have their whitespace replaced by `_`, so no value can
//! break the framing or be read as another line.

use std::fmt;

use crate::code::KoCode;
use crate::command::{CommandId, NotificationKind, ObjectId};

/// The text with its terminator, ready for the socket.
pub fn line(item: &impl fmt::Display) -> String {
    format!("{item}\n")
}

/// What a reply says about its command.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplyBody {
    /// A motion entered the queue.
    Queued,
    /// A motion began executing.
    Started,
    /// The command finished; immediate commands carry their result here.
    Completed(Option<String>),
    /// The command was ended by another (a STOP, or a DIRECT motion that needed the same body parts).
    InterruptedBy(CommandId),
    /// The command failed.
    Ko {
        /// Why, for programs.
        code: KoCode,
        /// Why, for people.
        text: String,
    },
}

/// `OK COMMAND <id> ...` or `KO COMMAND <id> <CODE> <text>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// The command replied to.
    pub id: CommandId,
    /// What happened to it.
    pub body: ReplyBody,
}

impl Reply {
    /// A `KO` reply.
    pub fn ko(id: CommandId, code: KoCode, text: impl Into<String>) -> Self {
        Reply { id, body: ReplyBody::Ko { code, text: text.into() } }
    }

    /// An immediate command's `COMPLETED`, with an optional result.
    pub fn completed(id: CommandId, result: Option<String>) -> Self {
        Reply { id, body: ReplyBody::Completed(result) }
    }
}

impl fmt::Display for Reply {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let id = self.id;
        match &self.body {
            ReplyBody::Queued => write!(f, "OK COMMAND {id} QUEUED"),
            ReplyBody::Started => write!(f, "OK COMMAND {id} STARTED"),
            ReplyBody::Completed(None) => write!(f, "OK COMMAND {id} COMPLETED"),
            ReplyBody::Completed(Some(result)) => write!(f, "OK COMMAND {id} COMPLETED {}", Text(result)),
            ReplyBody::InterruptedBy(by) => write!(f, "OK COMMAND {id} INTERRUPTEDBY {by}"),
            ReplyBody::Ko { code, text } => write!(f, "KO COMMAND {id} {code} {}", Text(text)),
        }
    }
}

/// `OK RCP <version> <text>`: the first line of every accepted connection.
#[derive(Debug, Clone, PartialEq)]
pub struct Greeting {
    /// Protocol version, [`crate::PROTOCOL_VERSION`].
    pub version: String,
    /// Free text, e.g. the gateway's name and the profiles to CONNECT with.
    pub text: String,
}

impl fmt::Display for Greeting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "OK RCP {} {}", Word(&self.version), Text(&self.text))
    }
}

/// `KO RCP <CODE> <text>`: sent instead of the greeting when a connection is refused (e.g. too many sessions),
/// after which the gateway closes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// Why, for programs.
    pub code: KoCode,
    /// Why, for people.
    pub text: String,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "KO RCP {} {}", self.code, Text(&self.text))
    }
}

/// Session-limit refusals use this code.
impl Refusal {
    /// The gateway already serves its maximum number of sessions.
    pub fn too_many_sessions(max: usize) -> Self {
        Refusal { code: KoCode::Unavailable, text: format!("the gateway already serves its maximum of {max} sessions") }
    }
}

/// `SELECT STRATEGY FOR <cmd_id> [<s1>, ..., <sn>]`, best strategy first.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectStrategy {
    /// The GRAB asking.
    pub command: CommandId,
    /// Strategy names, best first.
    pub strategies: Vec<String>,
}

impl fmt::Display for SelectStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "SELECT STRATEGY FOR {} [{}]", self.command, join_list(self.strategies.iter().map(String::as_str)))
    }
}

/// The space link's state as notifications report it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkStatus {
    /// Passing traffic.
    Up,
    /// Passing traffic with loss or more delay than configured.
    Degraded,
    /// In an outage.
    Down,
}

impl fmt::Display for LinkStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LinkStatus::Up => "UP",
            LinkStatus::Degraded => "DEGRADED",
            LinkStatus::Down => "DOWN",
        })
    }
}

/// `NOTIFY <KIND> ...`: unsolicited lines. They begin with `NOTIFY`, never `OK`/`KO`, so they cannot be taken for a
/// reply.
#[derive(Debug, Clone, PartialEq)]
pub enum Notification {
    /// `NOTIFY OBJECT DETECTED OBJECT(<id>) <x> <y>`.
    ObjectDetected {
        /// Which object.
        object: ObjectId,
        /// Scenario frame, metres.
        x_m: f64,
        /// Scenario frame, metres.
        y_m: f64,
    },
    /// `NOTIFY OBJECT LOST OBJECT(<id>)`.
    ObjectLost {
        /// Which object.
        object: ObjectId,
    },
    /// `NOTIFY CONTROL TAKEN <session> <profile>`.
    ControlTaken {
        /// The session that holds control now.
        session: u64,
        /// Its profile.
        profile: String,
    },
    /// `NOTIFY CONTROL TAKEN BY <session> <profile>`, to the session that held control when another took it with
    /// `CONTROL TAKE`.
    ControlTakenBy {
        /// The session that holds control now.
        session: u64,
        /// Its profile.
        profile: String,
    },
    /// `NOTIFY CONTROL RELEASED <session> <reason>`, reason one of `CONTROL_END`, `DISCONNECT`, `IDLE_TIMEOUT`,
    /// `DROPPED`.
    ControlReleased {
        /// The session that held control.
        session: u64,
        /// Why it ended.
        reason: String,
    },
    /// `NOTIFY LINK <UP|DEGRADED|DOWN> <text>`.
    Link {
        /// State.
        status: LinkStatus,
        /// Details (delays, loss).
        text: String,
    },
    /// `NOTIFY PROGRESS <cmd_id> <fraction> <text>`, fraction 0.00..1.00.
    Progress {
        /// The motion.
        command: CommandId,
        /// Done so far, 0..1.
        fraction: f64,
        /// The planner's words, e.g. `step 3 of 8`.
        text: String,
    },
    /// `NOTIFY FAULT <source> <text>`.
    Fault {
        /// Node or device, one word.
        source: String,
        /// What went wrong.
        text: String,
    },
    /// `NOTIFY SESSION CLOSING <reason>`: sent to the session itself before the gateway closes it; never filtered.
    SessionClosing {
        /// Why, e.g. `idle timeout`.
        reason: String,
    },
}

impl Notification {
    /// The kind a client selects it by; `None` for lines every session receives.
    pub fn kind(&self) -> Option<NotificationKind> {
        match self {
            Notification::ObjectDetected { .. } | Notification::ObjectLost { .. } => Some(NotificationKind::Object),
            Notification::ControlTaken { .. } | Notification::ControlTakenBy { .. } | Notification::ControlReleased { .. } => {
                Some(NotificationKind::Control)
            }
            Notification::Link { .. } => Some(NotificationKind::Link),
            Notification::Progress { .. } => Some(NotificationKind::Progress),
            Notification::Fault { .. } => Some(NotificationKind::Fault),
            Notification::SessionClosing { .. } => None,
        }
    }
}

impl fmt::Display for Notification {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Notification::ObjectDetected { object, x_m, y_m } => {
                write!(f, "NOTIFY OBJECT DETECTED {object} {x_m:.3} {y_m:.3}")
            }
            Notification::ObjectLost { object } => write!(f, "NOTIFY OBJECT LOST {object}"),
            Notification::ControlTaken { session, profile } => {
                write!(f, "NOTIFY CONTROL TAKEN {session} {}", Word(profile))
            }
            Notification::ControlTakenBy { session, profile } => {
                write!(f, "NOTIFY CONTROL TAKEN BY {session} {}", Word(profile))
            }
            Notification::ControlReleased { session, reason } => {
                write!(f, "NOTIFY CONTROL RELEASED {session} {}", Word(reason))
            }
            Notification::Link { status, text } => write!(f, "NOTIFY LINK {status} {}", Text(text)),
            Notification::Progress { command, fraction, text } => {
                write!(f, "NOTIFY PROGRESS {command} {:.2} {}", fraction.clamp(0.0, 1.0), Text(text))
            }
            Notification::Fault { source, text } => write!(f, "NOTIFY FAULT {} {}", Word(source), Text(text)),
            Notification::SessionClosing { reason } => write!(f, "NOTIFY SESSION CLOSING {}", Text(reason)),
        }
    }
}

/// QUERY POSITION's result: `POSITION <x> <y> <confidence>`, millimetre resolution.
pub fn position_result(x_m: f64, y_m: f64, confidence: f64) -> String {
    format!("POSITION {x_m:.3} {y_m:.3} {:.3}", confidence.clamp(0.0, 1.0))
}

/// The robot's own question for a fix, to the controlling session: `QUERY POSITION <x> <y> <confidence>`, its
/// estimate now. It has no id: the answer is the operator's `POSITION` command, which the robot numbers as any.
pub fn position_query(x_m: f64, y_m: f64, confidence: f64) -> String {
    format!("QUERY {}", position_result(x_m, y_m, confidence))
}

/// QUERY PARAM's result: `PARAM <name> <value>`.
pub fn param_result(name: &str, value: &str) -> String {
    format!("PARAM {} {}", Word(name), Text(value))
}

/// QUERY PARAM without a name: `PARAMS [<name>, ...]`.
pub fn param_list_result<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    list_result("PARAMS", names)
}

/// QUERY SENSOR without labels: `SENSORS [<label>, ...]`.
pub fn sensor_list_result<'a>(labels: impl IntoIterator<Item = &'a str>) -> String {
    list_result("SENSORS", labels)
}

/// QUERY SENSOR with labels: `SENSOR <label> <value>; SENSOR <label> <value>` in the order asked.
pub fn sensor_values_result<'a>(readings: impl IntoIterator<Item = (&'a str, &'a str)>) -> String {
    let mut out = String::new();
    for (i, (label, value)) in readings.into_iter().enumerate() {
        if i > 0 {
            out.push_str("; ");
        }
        // ';' separates readings, so a value may not contain one.
        let value = value.replace(';', ",");
        out.push_str(&format!("SENSOR {} {}", Word(label), Text(&value)));
    }
    out
}

/// Where a motion of QUERY QUEUE's answer stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueueState {
    /// Running (its goal sent, or a GRAB in its strategy dialogue).
    Started,
    /// Waiting to start.
    Queued,
}

impl QueueState {
    /// `STARTED` or `QUEUED`.
    pub fn as_str(self) -> &'static str {
        match self {
            QueueState::Started => "STARTED",
            QueueState::Queued => "QUEUED",
        }
    }
}

/// QUERY QUEUE's result: `QUEUE [<id>:<STATE>, ...]`, running first, then waiting in the order they will start;
/// `QUEUE []` when idle.
pub fn queue_result(entries: impl IntoIterator<Item = (CommandId, QueueState)>) -> String {
    let items: Vec<String> = entries.into_iter().map(|(id, state)| format!("{id}:{}", state.as_str())).collect();
    list_result("QUEUE", items.iter().map(String::as_str))
}

/// QUERY STRATEGY's result: `STRATEGIES FOR <id> [<strategy>:<score>, ...]`, best first, each score with four
/// significant digits (manipulability is small: 0.001234).
pub fn strategies_result<'a>(command: CommandId, offered: impl IntoIterator<Item = (&'a str, f64)>) -> String {
    let items: Vec<String> = offered.into_iter().map(|(name, score)| format!("{name}:{}", significant(score, 4))).collect();
    list_result(&format!("STRATEGIES FOR {command}"), items.iter().map(String::as_str))
}

/// `v` with `digits` significant digits, in plain decimal notation; not finite: `nan`.
fn significant(v: f64, digits: i32) -> String {
    if !v.is_finite() {
        return "nan".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = usize::try_from((digits - 1 - magnitude).clamp(0, 12)).unwrap_or(0);
    format!("{v:.decimals$}")
}

fn list_result<'a>(head: &str, items: impl IntoIterator<Item = &'a str>) -> String {
    format!("{head} [{}]", join_list(items))
}

/// `a, b, c`: inside a list, commas and brackets are separators, so items have them (and whitespace) replaced.
fn join_list<'a>(items: impl IntoIterator<Item = &'a str>) -> String {
    let mut out = String::new();
    for (i, item) in items.into_iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.extend(item.chars().map(|c| if c.is_whitespace() || matches!(c, ',' | '[' | ']') { '_' } else { c }));
    }
    out
}

/// Free text on one line.
struct Text<'a>(&'a str);

impl fmt::Display for Text<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = self.0.trim();
        if text.contains(['\r', '\n']) {
            f.write_str(&text.replace(['\r', '\n'], " "))
        } else {
            f.write_str(text)
        }
    }
}

/// One word: whitespace becomes `_`, an empty word `-`.
struct Word<'a>(&'a str);

impl fmt::Display for Word<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("-");
        }
        if self.0.contains(char::is_whitespace) {
            f.write_str(&self.0.replace(char::is_whitespace, "_"))
        } else {
            f.write_str(self.0)
        }
    }
}
