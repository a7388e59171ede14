//! The codes a `KO` line carries: one closed list shared by the parser and the gateway, so clients can switch on them.

use std::fmt;
use std::str::FromStr;

/// Why a command failed; printed as the third word of `KO COMMAND <id> <CODE> <text>`.
///
/// The list is closed so that clients can rely on it; `docs/rcp-protocol.md` explains each code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KoCode {
    /// The line was empty or blank.
    EmptyLine,
    /// The line is not UTF-8 text.
    BadEncoding,
    /// The line was longer than the limit; it was discarded up to its newline.
    LineTooLong,
    /// The first word names no command.
    UnknownCommand,
    /// The command's words or arguments do not follow the grammar.
    Syntax,
    /// A number is malformed or outside its range.
    BadNumber,
    /// COMBINE or DIRECT wraps a command it cannot wrap.
    NotCombinable,
    /// Every command but CONNECT needs a connected session.
    NotConnected,
    /// CONNECT on a session that is already connected.
    AlreadyConnected,
    /// CONNECT names a profile the gateway does not know.
    UnknownProfile,
    /// CONNECT with a missing or wrong secret.
    BadSecret,
    /// The session's profile may not do this (an observer may only query).
    Forbidden,
    /// Another session holds the control lock.
    Locked,
    /// The command needs the control lock and this session does not hold it.
    NotInControl,
    /// The robot-side command queue is full.
    QueueFull,
    /// COMBINE: the command needs a body part that the running motion uses.
    BodyBusy,
    /// The planner refused the goal.
    Rejected,
    /// The planner accepted the goal and then failed; the text is the planner's reason.
    Failed,
    /// The planner or robot service did not answer in time (not running, or unreachable).
    Unavailable,
    /// GRAB: the robot found no feasible strategy.
    NoStrategy,
    /// GRAB: no USE STRATEGY arrived in time and the policy is to fail.
    StrategyTimeout,
    /// USE STRATEGY names a strategy that was not offered.
    UnknownStrategy,
    /// USE STRATEGY names a command that is not waiting for a strategy; STOP <id> names one that is neither waiting
    /// nor running (or a change already sent to the robot).
    NotWaiting,
    /// QUERY PARAM or SET names a parameter not in the name map.
    UnknownParam,
    /// SET with a value of the wrong type for the parameter.
    BadValue,
    /// SET with a value outside the parameter's range.
    OutOfRange,
    /// QUERY SENSOR names a label the robot does not have.
    UnknownSensor,
    /// The robot has no data for the query yet (no pose estimate, no sensor sample; no strategies offered the command).
    NoData,
    /// The gateway is shutting down.
    ShuttingDown,
    /// A queued motion that was not started because a motion before it failed (`on_failure: halt`).
    Aborted,
    /// The session already has its maximum of commands waiting on the robot (`max_inflight`).
    Busy,
    /// `CONNECT ... RESUME <token>` names no session that can be resumed: never issued, resumed already, past its
    /// grace period, or of another profile.
    UnknownSession,
    /// The robot stopped a running motion at a stable posture because the ground went silent
    /// (`on_link_loss: hold`).
    LinkLost,
}

impl KoCode {
    /// Every code, in documentation order.
    pub const ALL: [KoCode; 33] = [
        KoCode::EmptyLine,
        KoCode::BadEncoding,
        KoCode::LineTooLong,
        KoCode::UnknownCommand,
        KoCode::Syntax,
        KoCode::BadNumber,
        KoCode::NotCombinable,
        KoCode::NotConnected,
        KoCode::AlreadyConnected,
        KoCode::UnknownProfile,
        KoCode::BadSecret,
        KoCode::Forbidden,
        KoCode::Locked,
        KoCode::NotInControl,
        KoCode::QueueFull,
        KoCode::BodyBusy,
        KoCode::Rejected,
        KoCode::Failed,
        KoCode::Unavailable,
        KoCode::NoStrategy,
        KoCode::StrategyTimeout,
        KoCode::UnknownStrategy,
        KoCode::NotWaiting,
        KoCode::UnknownParam,
        KoCode::BadValue,
        KoCode::OutOfRange,
        KoCode::UnknownSensor,
        KoCode::NoData,
        KoCode::ShuttingDown,
        KoCode::Aborted,
        KoCode::Busy,
        KoCode::UnknownSession,
        KoCode::LinkLost,
    ];

    /// The word printed on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            KoCode::EmptyLine => "EMPTY_LINE",
            KoCode::BadEncoding => "BAD_ENCODING",
            KoCode::LineTooLong => "LINE_TOO_LONG",
            KoCode::UnknownCommand => "UNKNOWN_COMMAND",
            KoCode::Syntax => "SYNTAX",
            KoCode::BadNumber => "BAD_NUMBER",
            KoCode::NotCombinable => "NOT_COMBINABLE",
            KoCode::NotConnected => "NOT_CONNECTED",
            KoCode::AlreadyConnected => "ALREADY_CONNECTED",
            KoCode::UnknownProfile => "UNKNOWN_PROFILE",
            KoCode::BadSecret => "BAD_SECRET",
            KoCode::Forbidden => "FORBIDDEN",
            KoCode::Locked => "LOCKED",
            KoCode::NotInControl => "NOT_IN_CONTROL",
            KoCode::QueueFull => "QUEUE_FULL",
            KoCode::BodyBusy => "BODY_BUSY",
            KoCode::Rejected => "REJECTED",
            KoCode::Failed => "FAILED",
            KoCode::Unavailable => "UNAVAILABLE",
            KoCode::NoStrategy => "NO_STRATEGY",
            KoCode::StrategyTimeout => "STRATEGY_TIMEOUT",
            KoCode::UnknownStrategy => "UNKNOWN_STRATEGY",
            KoCode::NotWaiting => "NOT_WAITING",
            KoCode::UnknownParam => "UNKNOWN_PARAM",
            KoCode::BadValue => "BAD_VALUE",
            KoCode::OutOfRange => "OUT_OF_RANGE",
            KoCode::UnknownSensor => "UNKNOWN_SENSOR",
            KoCode::NoData => "NO_DATA",
            KoCode::ShuttingDown => "SHUTTING_DOWN",
            KoCode::Aborted => "ABORTED",
            KoCode::Busy => "BUSY",
            KoCode::UnknownSession => "UNKNOWN_SESSION",
            KoCode::LinkLost => "LINK_LOST",
        }
    }
}

impl fmt::Display for KoCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The word is not one of the [`KoCode`]s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown KO code {word:?}")]
pub struct UnknownKoCode {
    /// The word that was read.
    pub word: String,
}

impl FromStr for KoCode {
    type Err = UnknownKoCode;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        KoCode::ALL
            .into_iter()
            .find(|code| code.as_str().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownKoCode { word: s.to_owned() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_reads_back_and_is_unique() {
        for code in KoCode::ALL {
            assert_eq!(code.as_str().parse::<KoCode>(), Ok(code));
            assert_eq!(KoCode::ALL.iter().filter(|c| c.as_str() == code.as_str()).count(), 1);
            assert!(code.as_str().bytes().all(|b| b.is_ascii_uppercase() || b == b'_'));
        }
        assert!("NOPE".parse::<KoCode>().is_err());
    }
}
