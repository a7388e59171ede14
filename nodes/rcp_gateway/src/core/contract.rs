//! The contract between the core and its shell: the ids and reasons it speaks of, what it asks the robot, what the
//! robot answers, and the actions the shell carries out. Everything that crosses between [`GatewayCore`] and the
//! server is one of these values.
//!
//! [`GatewayCore`]: super::GatewayCore

use std::net::SocketAddr;

use rcp_protocol::{CommandId, DropTarget, ObjectId};

use crate::robot::{
    DropOffer, MotionFeedback, MotionGoal, MotionOutcome, ParamTarget, ParamValue, PoseEstimate, RobotError, Strategy,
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
    /// No CONNECT within `auth_timeout_s`.
    AuthTimeout,
    /// `max_bad_secrets` wrong secrets.
    BadSecrets,
    /// Closed to make room for a newer unauthenticated connection.
    Evicted,
    /// Its TLS client certificate was revoked (a new CRL) while it was open.
    Revoked,
}

/// A TLS client's certificate, verified against the client CA during the handshake.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Certificate {
    /// Its subject, RFC 2253 as openssl prints it.
    pub subject: String,
    /// The profile the config maps the subject to: `CONNECT <profile>` needs no secret then.
    pub profile: Option<String>,
}

impl CloseReason {
    /// How the `CONTROL RELEASED` notification names it.
    pub(super) fn word(self) -> &'static str {
        match self {
            CloseReason::Disconnect => "DISCONNECT",
            CloseReason::Dropped => "DROPPED",
            CloseReason::IdleTimeout => "IDLE_TIMEOUT",
            CloseReason::Overflow => "OVERFLOW",
            CloseReason::Shutdown => "SHUTDOWN",
            CloseReason::AuthTimeout => "AUTH_TIMEOUT",
            CloseReason::BadSecrets => "BAD_SECRETS",
            CloseReason::Evicted => "EVICTED",
            CloseReason::Revoked => "REVOKED",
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
    /// List the ways to put a held object down at a target; answer with `DropStrategies`.
    ListDropStrategies {
        /// The DROP.
        id: CommandId,
        /// The object held.
        object: ObjectId,
        /// Where it is to go.
        target: DropTarget,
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
        /// The list, with scores, or why there is none.
        result: Result<Vec<Strategy>, RobotError>,
    },
    /// The ways to put an object down from here, or where to stand first.
    DropStrategies {
        /// The DROP.
        id: CommandId,
        /// The offer, or why there is none.
        result: Result<DropOffer, RobotError>,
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
    /// A session opened: record where it connects from (the transcript's first entry of the session).
    Opened {
        /// Which.
        session: SessionId,
        /// Its peer address.
        peer: SocketAddr,
        /// The subject of its TLS client certificate, if it has one.
        subject: Option<String>,
    },
    /// Flush what was queued for the session, then close it.
    Close {
        /// Which.
        session: SessionId,
    },
    /// Ask the robot.
    Robot(RobotRequest),
}
