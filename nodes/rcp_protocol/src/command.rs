//! The typed commands of RCP (the paper's Table II plus the notification selection), one variant per command.

use std::fmt;

/// The id the gateway gives every line a client sends, unique across all sessions of one gateway run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CommandId(pub u64);

impl fmt::Display for CommandId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// A scenario object's name, as in `OBJECT(antenna)`: ASCII letters, digits, `_`, `-` and `.`, case kept.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectId(String);

impl ObjectId {
    /// Checks the name's characters; `None` when it is empty or has a character outside the set.
    pub fn new(name: &str) -> Option<Self> {
        let valid = !name.is_empty()
            && name.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
        valid.then(|| ObjectId(name.to_owned()))
    }

    /// The name without the `OBJECT(...)` around it.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for ObjectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "OBJECT({})", self.0)
    }
}

/// `MOVE WALKING FORWARD|BACKWARD`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WalkDirection {
    /// Along the robot's +x.
    Forward,
    /// Along the robot's -x.
    Backward,
}

/// `MOVE TURNING LEFT|RIGHT`: left is counter-clockwise seen from above (+z, REP 103).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TurnDirection {
    /// Counter-clockwise seen from above.
    Left,
    /// Clockwise seen from above.
    Right,
}

/// `MOVE HEAD UP|DOWN|LEFT|RIGHT`: tilt for up/down, pan for left/right, relative to the current posture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HeadDirection {
    /// Tilt upward.
    Up,
    /// Tilt downward.
    Down,
    /// Pan to the left.
    Left,
    /// Pan to the right.
    Right,
}

/// The parts of the body a motion occupies; COMBINE needs the parts of both motions to be disjoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BodyPart {
    /// Legs and balance: walking, turning, GOTO, and grasping (which needs a still, balanced stance).
    Legs,
    /// Arms and grippers.
    Arms,
    /// Head pan and tilt.
    Head,
}

impl fmt::Display for BodyPart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BodyPart::Legs => "legs",
            BodyPart::Arms => "arms",
            BodyPart::Head => "head",
        })
    }
}

/// A command that moves the robot: queued, and answered QUEUED, STARTED, then COMPLETED, KO or INTERRUPTEDBY.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// `MOVE WALKING FORWARD|BACKWARD <n> STEPS`.
    Walk {
        /// Which way.
        direction: WalkDirection,
        /// Number of steps, at least 1.
        steps: u32,
    },
    /// `MOVE TURNING LEFT|RIGHT <n> DEGREES`.
    Turn {
        /// Which way.
        direction: TurnDirection,
        /// Angle, in (0, 360] degrees.
        degrees: f64,
    },
    /// `MOVE HEAD UP|DOWN|LEFT|RIGHT <n> DEGREES`.
    Head {
        /// Which way.
        direction: HeadDirection,
        /// Angle, in (0, 180] degrees.
        degrees: f64,
    },
    /// `GOTO OBJECT(<id>)`: walk to within the approach range of the object.
    GotoObject {
        /// Target object.
        object: ObjectId,
    },
    /// `GOTO <x> <y>`: walk to the point, metres in the scenario frame.
    GotoPoint {
        /// Forward along the corridor, metres.
        x_m: f64,
        /// To the left, metres.
        y_m: f64,
    },
    /// `GRAB OBJECT(<id>)`.
    Grab {
        /// Object to grasp.
        object: ObjectId,
    },
    /// `DROP OBJECT(<id>) [AT <x> <y> | ON OBJECT(<id>)]`.
    Drop {
        /// Object to release.
        object: ObjectId,
        /// Where to put it; none: below the hand, where it is.
        target: Option<DropTarget>,
    },
}

/// Where a DROP puts the object down.
#[derive(Debug, Clone, PartialEq)]
pub enum DropTarget {
    /// `AT <x> <y>`: on the floor at the point, metres in the scenario frame.
    At {
        /// Forward along the corridor, metres.
        x_m: f64,
        /// To the left, metres.
        y_m: f64,
    },
    /// `ON OBJECT(<id>)`: on top of the object, where the robot saw it.
    On(ObjectId),
}

impl std::fmt::Display for DropTarget {
    /// As the line writes it: `AT 2.5 -0.3`, `ON OBJECT(drop_site)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DropTarget::At { x_m, y_m } => write!(f, "AT {x_m} {y_m}"),
            DropTarget::On(object) => write!(f, "ON {object}"),
        }
    }
}

impl Motion {
    /// The body parts the motion occupies while it runs.
    pub fn body_parts(&self) -> &'static [BodyPart] {
        match self {
            Motion::Walk { .. } | Motion::Turn { .. } | Motion::GotoObject { .. } | Motion::GotoPoint { .. } => {
                &[BodyPart::Legs]
            }
            Motion::Head { .. } => &[BodyPart::Head],
            // Grasping shifts the centre of mass: the stance must stay still while the arm moves.
            Motion::Grab { .. } | Motion::Drop { .. } => &[BodyPart::Arms, BodyPart::Legs],
        }
    }

    /// A short name for replies and logs, e.g. `MOVE WALKING`.
    pub fn name(&self) -> &'static str {
        match self {
            Motion::Walk { .. } => "MOVE WALKING",
            Motion::Turn { .. } => "MOVE TURNING",
            Motion::Head { .. } => "MOVE HEAD",
            Motion::GotoObject { .. } | Motion::GotoPoint { .. } => "GOTO",
            Motion::Grab { .. } => "GRAB",
            Motion::Drop { .. } => "DROP",
        }
    }
}

/// The kinds of notification a client may select with SUBSCRIBE / UNSUBSCRIBE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NotificationKind {
    /// An object was detected or lost.
    Object,
    /// Another session took or released the control lock.
    Control,
    /// The space link changed state.
    Link,
    /// Progress of a long motion.
    Progress,
    /// A fault on the robot side.
    Fault,
    /// Not a notification: every line the robot side sends to the session ends with ` @<robot time>`. Asked for
    /// by name (`SUBSCRIBE ALL` leaves it out; `UNSUBSCRIBE ALL` takes it away too).
    Time,
}

impl NotificationKind {
    /// Every kind, in the order replies list them.
    pub const ALL: [NotificationKind; 6] = [
        NotificationKind::Object,
        NotificationKind::Control,
        NotificationKind::Link,
        NotificationKind::Progress,
        NotificationKind::Fault,
        NotificationKind::Time,
    ];

    /// The keyword on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            NotificationKind::Object => "OBJECT",
            NotificationKind::Control => "CONTROL",
            NotificationKind::Link => "LINK",
            NotificationKind::Progress => "PROGRESS",
            NotificationKind::Fault => "FAULT",
            NotificationKind::Time => "TIME",
        }
    }

    /// Reads the keyword, ignoring case.
    pub fn from_keyword(word: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str().eq_ignore_ascii_case(word))
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }
}

/// A set of [`NotificationKind`]s, e.g. what one session receives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct NotificationSet(u8);

impl NotificationSet {
    /// No kind.
    pub const EMPTY: NotificationSet = NotificationSet(0);

    /// Every kind of notification (what `SUBSCRIBE ALL` adds): all but [`NotificationKind::Time`].
    pub fn all() -> Self {
        NotificationKind::ALL.into_iter().filter(|k| *k != NotificationKind::Time).collect()
    }

    /// Whether `kind` is in the set.
    pub fn contains(self, kind: NotificationKind) -> bool {
        self.0 & kind.bit() != 0
    }

    /// Adds `kind`.
    pub fn insert(&mut self, kind: NotificationKind) {
        self.0 |= kind.bit();
    }

    /// Both sets together.
    pub fn union(self, other: Self) -> Self {
        NotificationSet(self.0 | other.0)
    }

    /// This set without the kinds of `other`.
    pub fn difference(self, other: Self) -> Self {
        NotificationSet(self.0 & !other.0)
    }

    /// Whether the set has no kind.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The kinds, in [`NotificationKind::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = NotificationKind> {
        NotificationKind::ALL.into_iter().filter(move |k| self.contains(*k))
    }
}

impl FromIterator<NotificationKind> for NotificationSet {
    fn from_iter<I: IntoIterator<Item = NotificationKind>>(iter: I) -> Self {
        let mut set = NotificationSet::EMPTY;
        for kind in iter {
            set.insert(kind);
        }
        set
    }
}

impl fmt::Display for NotificationSet {
    /// `[CONTROL, FAULT]`, the same bracketed list as SELECT STRATEGY uses.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("[")?;
        for (i, kind) in self.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(kind.as_str())?;
        }
        f.write_str("]")
    }
}

/// What ends a guarded motion early, evaluated on the robot's side (no round trip): `UNTIL DETECTED OBJECT(<id>)`
/// or `UNTIL LOST OBJECT(<id>)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Guard {
    /// The object comes into the camera's view (or is in view when the motion starts).
    Detected(ObjectId),
    /// The object leaves the camera's view (or is out of view when the motion starts).
    Lost(ObjectId),
}

impl Guard {
    /// The object the guard watches.
    pub fn object(&self) -> &ObjectId {
        match self {
            Guard::Detected(o) | Guard::Lost(o) => o,
        }
    }
}

impl fmt::Display for Guard {
    /// `UNTIL DETECTED OBJECT(antenna)`, as written and as the COMPLETED line names it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Guard::Detected(o) => write!(f, "UNTIL DETECTED OBJECT({})", o.as_str()),
            Guard::Lost(o) => write!(f, "UNTIL LOST OBJECT({})", o.as_str()),
        }
    }
}

/// When a time-tagged motion may start, by the robot's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartTime {
    /// `AT <t>`: no earlier than robot time t, seconds since the Unix epoch.
    At(f64),
    /// `AFTER <s> SECONDS`: no earlier than s seconds after the gateway read the line.
    After(f64),
}

/// One parsed client line.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// `CONNECT <profile> [<secret>]`.
    Connect {
        /// Profile name, lower-cased.
        profile: String,
        /// The profile's secret, when the profile needs one.
        secret: Option<String>,
        /// `RESUME <token>`: re-attach to the dropped session the token was given to.
        resume: Option<String>,
    },
    /// `DISCONNECT`: answered, then the session is closed.
    Disconnect,
    /// `CONTROL BEGIN`: take the exclusive control lock.
    ControlBegin,
    /// `CONTROL TAKE`: take the lock from whoever holds it (profiles with `may_take_control`).
    ControlTake,
    /// `CONTROL END`: release it.
    ControlEnd,
    /// `MOVE ...`, `GOTO ...`, `GRAB ...`, `DROP ...`: queued motion.
    Motion(Motion),
    /// `<motion> UNTIL ...`: a motion the robot ends itself once the guard holds.
    Guarded {
        /// The motion.
        motion: Motion,
        /// When it ends early.
        guard: Guard,
    },
    /// `STOP`: ends the running motions at the nearest stable posture and clears the queue. It is never queued.
    Stop,
    /// `STOP <cmd_id>`: ends that one command, queued or running (a running motion at the nearest stable posture);
    /// the rest of the queue goes on.
    StopOne {
        /// The command to end.
        command: CommandId,
    },
    /// `AT <t> <motion>` / `AFTER <s> SECONDS <motion>`: a queued motion that starts no earlier than a robot time.
    Timed {
        /// When it may start.
        when: StartTime,
        /// The motion (plain or guarded).
        inner: Box<Command>,
    },
    /// `COMBINE <motion>`: run now, alongside the running motion, if their body parts are disjoint.
    Combine(Box<Command>),
    /// `DIRECT <command>`: bypass the queue.
    Direct(Box<Command>),
    /// `QUERY PARAM [<name>]`: a parameter's value; with no name, the list of names.
    QueryParam {
        /// Lower-cased name.
        name: Option<String>,
    },
    /// `SET <name> <value>`.
    Set {
        /// Lower-cased name.
        name: String,
        /// The value's text; its type is checked against the name map by the gateway.
        value: String,
    },
    /// `QUERY SENSOR [<label>, ...]`: with no labels, the list of labels.
    QuerySensor {
        /// Labels as given.
        labels: Vec<String>,
    },
    /// `QUERY POSITION`.
    QueryPosition,
    /// `QUERY QUEUE`: the motions running and waiting, `QUEUE [<id>:<STATE>, ...]`.
    QueryQueue,
    /// `QUERY STRATEGY <cmd_id>`: the strategies the robot offered a GRAB, with their scores, best first.
    QueryStrategy {
        /// The GRAB.
        command: CommandId,
    },
    /// `POSITION <x> <y> <confidence>`: the operator's fix of the robot's position.
    Position {
        /// Forward along the corridor, metres.
        x_m: f64,
        /// To the left, metres.
        y_m: f64,
        /// 0..1.
        confidence: f64,
    },
    /// `USE STRATEGY FOR <cmd_id> <strategy>`.
    UseStrategy {
        /// The GRAB that asked.
        command: CommandId,
        /// One of the offered strategies.
        strategy: String,
    },
    /// `SUBSCRIBE [ALL | <kind>, ...]`: add kinds; with none, only report the current set.
    Subscribe {
        /// Kinds to add.
        kinds: NotificationSet,
    },
    /// `UNSUBSCRIBE [ALL | <kind>, ...]`: remove kinds.
    Unsubscribe {
        /// Kinds to remove.
        kinds: NotificationSet,
    },
}

impl Command {
    /// The motion a plain or guarded motion command carries, with its guard; any other command back.
    pub fn into_motion(self) -> Result<(Motion, Option<Guard>), Command> {
        match self {
            Command::Motion(motion) => Ok((motion, None)),
            Command::Guarded { motion, guard } => Ok((motion, Some(guard))),
            other => Err(other),
        }
    }

    /// The command's keywords, for replies and logs, e.g. `CONTROL BEGIN`.
    pub fn name(&self) -> &'static str {
        match self {
            Command::Connect { .. } => "CONNECT",
            Command::Disconnect => "DISCONNECT",
            Command::ControlBegin => "CONTROL BEGIN",
            Command::ControlTake => "CONTROL TAKE",
            Command::ControlEnd => "CONTROL END",
            Command::Motion(motion) | Command::Guarded { motion, .. } => motion.name(),
            Command::Stop | Command::StopOne { .. } => "STOP",
            Command::Timed { when: StartTime::At(_), .. } => "AT",
            Command::Timed { when: StartTime::After(_), .. } => "AFTER",
            Command::Combine(_) => "COMBINE",
            Command::Direct(_) => "DIRECT",
            Command::QueryParam { .. } => "QUERY PARAM",
            Command::Set { .. } => "SET",
            Command::QuerySensor { .. } => "QUERY SENSOR",
            Command::QueryPosition => "QUERY POSITION",
            Command::QueryQueue => "QUERY QUEUE",
            Command::QueryStrategy { .. } => "QUERY STRATEGY",
            Command::Position { .. } => "POSITION",
            Command::UseStrategy { .. } => "USE STRATEGY",
            Command::Subscribe { .. } => "SUBSCRIBE",
            Command::Unsubscribe { .. } => "UNSUBSCRIBE",
        }
    }
}
