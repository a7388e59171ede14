//! The grammar of client lines as data: every command form, word by word, with its placeholders typed and a
//! one-line description. Clients build their help and completion from [`FORMS`]; the parser's tests expand every
//! form into concrete lines and parse them (and every form with a required word left out, which must not parse as
//! that form), so
//! the table cannot drift from [`crate::parse_str`].

use std::fmt;

/// What a placeholder stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Value {
    /// A profile of the gateway config (`operator`, `observer`).
    Profile,
    /// The profile's secret.
    Secret,
    /// `RESUME <token>`: the token of a dropped session to re-attach to.
    Resume,
    /// A whole number of steps, at least 1.
    Steps,
    /// An angle in degrees.
    Degrees,
    /// A motion command (MOVE, GOTO, GRAB, DROP).
    Motion,
    /// Any command.
    Command,
    /// A parameter of the gateway's name map (`step_length`).
    ParamName,
    /// A parameter value: the rest of the line.
    ParamValue,
    /// A sensor label (`odom`, `joint.head_pan`).
    SensorLabel,
    /// Metres forward along the corridor.
    X,
    /// Metres to the left.
    Y,
    /// A confidence in [0, 1].
    Confidence,
    /// `OBJECT(<id>)`, a scenario object.
    Object,
    /// A command id the gateway gave.
    CommandId,
    /// A grasp strategy the gateway offered (`left_arm`).
    Strategy,
    /// A notification kind (`OBJECT`, `PROGRESS`).
    NotificationKind,
    /// A motion's guard: `UNTIL DETECTED|LOST OBJECT(<id>)`.
    Guard,
    /// A robot time, seconds since the Unix epoch.
    Time,
    /// A number of seconds.
    Seconds,
}

impl Value {
    /// How the placeholder is written in the syntax.
    pub fn placeholder(self) -> &'static str {
        match self {
            Value::Profile => "<profile>",
            Value::Secret => "<secret>",
            Value::Resume => "RESUME <token>",
            Value::Steps => "<n>",
            Value::Degrees => "<degrees>",
            Value::Motion => "<motion>",
            Value::Command => "<command>",
            Value::ParamName => "<name>",
            Value::ParamValue => "<value>",
            Value::SensorLabel => "<label>",
            Value::X => "<x>",
            Value::Y => "<y>",
            Value::Confidence => "<confidence>",
            Value::Object => "OBJECT(<id>)",
            Value::CommandId => "<cmd_id>",
            Value::Strategy => "<strategy>",
            Value::NotificationKind => "<kind>",
            Value::Guard => "UNTIL DETECTED|LOST OBJECT(<id>)",
            Value::Time => "<t>",
            Value::Seconds => "<s>",
        }
    }
}

/// One position in a form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// One of these keywords (any case on the wire).
    Keyword(&'static [&'static str]),
    /// One value.
    Value(Value),
    /// A value that may be left out.
    Optional(Value),
    /// Any number of items, none included, separated by commas or blanks, brackets around them optional; or one of
    /// the keywords instead (`SUBSCRIBE ALL`).
    List {
        /// Words that may stand for the whole list.
        keywords: &'static [&'static str],
        /// What each item is.
        item: Value,
    },
}

impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Slot::Keyword(words) => f.write_str(&words.join("|")),
            Slot::Value(v) => f.write_str(v.placeholder()),
            Slot::Optional(v) => write!(f, "[{}]", v.placeholder()),
            Slot::List { keywords, item } => {
                f.write_str("[")?;
                for k in *keywords {
                    write!(f, "{k} | ")?;
                }
                write!(f, "{}, ...]", item.placeholder())
            }
        }
    }
}

/// How the gateway answers a form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answers {
    /// One line, `OK COMMAND <id> COMPLETED [<result>]` or a KO.
    Immediate,
    /// `QUEUED`, `STARTED`, then `COMPLETED`, a KO or `INTERRUPTEDBY` (DIRECT and COMBINE motions skip `QUEUED`).
    Motion,
    /// As the command it carries.
    AsInner,
}

/// One command form: its words, what it does, an example line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Form {
    /// The command's keywords as [`crate::Command::name`] gives them (`MOVE WALKING`, `QUERY PARAM`).
    pub name: &'static str,
    /// The words, in order.
    pub slots: &'static [Slot],
    /// How it is answered.
    pub answers: Answers,
    /// What it does, in one line.
    pub summary: &'static str,
    /// A line of this form.
    pub example: &'static str,
}

impl fmt::Display for Form {
    /// The syntax, e.g. `MOVE WALKING FORWARD|BACKWARD <n> STEPS`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, slot) in self.slots.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            slot.fmt(f)?;
        }
        Ok(())
    }
}

impl Form {
    /// Whether `words` (any case) name this form or a group it is in: `GOTO`, `move walking`, `QUERY`.
    pub fn is_named_by(&self, words: &[&str]) -> bool {
        let name: Vec<&str> = self.name.split(' ').collect();
        !words.is_empty() && words.len() <= name.len() && words.iter().zip(&name).all(|(w, n)| w.eq_ignore_ascii_case(n))
    }
}

const fn kw(words: &'static [&'static str]) -> Slot {
    Slot::Keyword(words)
}

/// Every form a client may send (the paper's Table II and the notification selection), in the order of
/// `docs/rcp-protocol.md`. `SELECT STRATEGY` is not here: only the robot sends it.
pub const FORMS: &[Form] = &[
    Form {
        name: "CONNECT",
        slots: &[kw(&["CONNECT"]), Slot::Value(Value::Profile), Slot::Optional(Value::Secret), Slot::Optional(Value::Resume)],
        answers: Answers::Immediate,
        summary: "open the session with a profile (and its secret, if it has one); RESUME re-attaches a dropped session",
        example: "CONNECT operator hoap3",
    },
    Form {
        name: "DISCONNECT",
        slots: &[kw(&["DISCONNECT"])],
        answers: Answers::Immediate,
        summary: "end the session: answered, then the connection is closed and control released",
        example: "DISCONNECT",
    },
    Form {
        name: "CONTROL BEGIN",
        slots: &[kw(&["CONTROL"]), kw(&["BEGIN"])],
        answers: Answers::Immediate,
        summary: "take the exclusive control lock (needed for motions, SET, POSITION, USE STRATEGY)",
        example: "CONTROL BEGIN",
    },
    Form {
        name: "CONTROL TAKE",
        slots: &[kw(&["CONTROL"]), kw(&["TAKE"])],
        answers: Answers::Immediate,
        summary: "take the control lock from whoever holds it (profiles with may_take_control)",
        example: "CONTROL TAKE",
    },
    Form {
        name: "CONTROL END",
        slots: &[kw(&["CONTROL"]), kw(&["END"])],
        answers: Answers::Immediate,
        summary: "release the control lock; queued motions go on",
        example: "CONTROL END",
    },
    Form {
        name: "MOVE WALKING",
        slots: &[kw(&["MOVE"]), kw(&["WALKING"]), kw(&["FORWARD", "BACKWARD"]), Slot::Value(Value::Steps), kw(&["STEPS"]), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "walk n steps (n >= 1) forward or backward",
        example: "MOVE WALKING FORWARD 4 STEPS",
    },
    Form {
        name: "MOVE TURNING",
        slots: &[kw(&["MOVE"]), kw(&["TURNING"]), kw(&["LEFT", "RIGHT"]), Slot::Value(Value::Degrees), kw(&["DEGREES"]), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "turn on the spot, 0 < degrees <= 360; left is counter-clockwise seen from above",
        example: "MOVE TURNING LEFT 90 DEGREES",
    },
    Form {
        name: "MOVE HEAD",
        slots: &[kw(&["MOVE"]), kw(&["HEAD"]), kw(&["UP", "DOWN", "LEFT", "RIGHT"]), Slot::Value(Value::Degrees), kw(&["DEGREES"]), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "tilt or pan the head by 0 < degrees <= 180, relative to where it is",
        example: "MOVE HEAD DOWN 14 DEGREES",
    },
    Form {
        name: "STOP",
        slots: &[kw(&["STOP"]), Slot::Optional(Value::CommandId)],
        answers: Answers::Immediate,
        summary: "stop every motion at the nearest stable posture and clear the queue, answered once the robot is still; with an id, end that one command and let the rest go on",
        example: "STOP",
    },
    Form {
        name: "AT",
        slots: &[kw(&["AT"]), Slot::Value(Value::Time), Slot::Value(Value::Motion)],
        answers: Answers::Motion,
        summary: "queue a motion that starts no earlier than robot time t (seconds since the epoch, as SUBSCRIBE TIME stamps)",
        example: "AT 1766400060 MOVE HEAD LEFT 30 DEGREES",
    },
    Form {
        name: "AFTER",
        slots: &[kw(&["AFTER"]), Slot::Value(Value::Seconds), kw(&["SECONDS"]), Slot::Value(Value::Motion)],
        answers: Answers::Motion,
        summary: "queue a motion that starts no earlier than s seconds of robot time after the gateway read the line",
        example: "AFTER 10 SECONDS MOVE WALKING FORWARD 4 STEPS",
    },
    Form {
        name: "COMBINE",
        slots: &[kw(&["COMBINE"]), Slot::Value(Value::Motion)],
        answers: Answers::AsInner,
        summary: "start a motion now, alongside what runs, when their body parts are disjoint",
        example: "COMBINE MOVE HEAD LEFT 30 DEGREES",
    },
    Form {
        name: "DIRECT",
        slots: &[kw(&["DIRECT"]), Slot::Value(Value::Command)],
        answers: Answers::AsInner,
        summary: "bypass the queue: a motion interrupts the running ones that share its body parts",
        example: "DIRECT STOP",
    },
    Form {
        name: "QUERY PARAM",
        slots: &[kw(&["QUERY"]), kw(&["PARAM"]), Slot::Optional(Value::ParamName)],
        answers: Answers::Immediate,
        summary: "a robot parameter's value (PARAM <name> <value>); with no name, the list of names",
        example: "QUERY PARAM step_length",
    },
    Form {
        name: "SET",
        slots: &[kw(&["SET"]), Slot::Value(Value::ParamName), Slot::Value(Value::ParamValue)],
        answers: Answers::Immediate,
        summary: "set a robot parameter (a real ROS 2 parameter of the node that owns it)",
        example: "SET step_length 0.03",
    },
    Form {
        name: "QUERY SENSOR",
        slots: &[kw(&["QUERY"]), kw(&["SENSOR"]), Slot::List { keywords: &[], item: Value::SensorLabel }],
        answers: Answers::Immediate,
        summary: "read sensors, in the order asked; with no label, the list of labels",
        example: "QUERY SENSOR [odom, joint.head_pan]",
    },
    Form {
        name: "QUERY POSITION",
        slots: &[kw(&["QUERY"]), kw(&["POSITION"])],
        answers: Answers::Immediate,
        summary: "the robot's position estimate: POSITION <x> <y> <confidence> (metres, 0..1)",
        example: "QUERY POSITION",
    },
    Form {
        name: "QUERY QUEUE",
        slots: &[kw(&["QUERY"]), kw(&["QUEUE"])],
        answers: Answers::Immediate,
        summary: "the motions running and waiting: QUEUE [<id>:STARTED|QUEUED, ...], running first, then in the order they start",
        example: "QUERY QUEUE",
    },
    Form {
        name: "QUERY STRATEGY",
        slots: &[kw(&["QUERY"]), kw(&["STRATEGY"]), Slot::Value(Value::CommandId)],
        answers: Answers::Immediate,
        summary: "the strategies the robot offered a GRAB or DROP, with their scores (manipulability, higher is better), best first",
        example: "QUERY STRATEGY 14",
    },
    Form {
        name: "POSITION",
        slots: &[kw(&["POSITION"]), Slot::Value(Value::X), Slot::Value(Value::Y), Slot::Value(Value::Confidence)],
        answers: Answers::Immediate,
        summary: "fix the robot's position estimate (metres in the scenario frame, confidence 0..1)",
        example: "POSITION 3.5 0 0.95",
    },
    Form {
        name: "GOTO",
        slots: &[kw(&["GOTO"]), Slot::Value(Value::Object), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "walk to within approach_range of an object",
        example: "GOTO OBJECT(antenna)",
    },
    Form {
        name: "GOTO",
        slots: &[kw(&["GOTO"]), Slot::Value(Value::X), Slot::Value(Value::Y), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "walk to a point (metres: x forward along the corridor, y to the left)",
        example: "GOTO 1.5 -0.2",
    },
    Form {
        name: "GRAB",
        slots: &[kw(&["GRAB"]), Slot::Value(Value::Object), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "grasp an object; when both arms reach, the robot asks SELECT STRATEGY FOR <id> [...] first",
        example: "GRAB OBJECT(antenna)",
    },
    Form {
        name: "DROP",
        slots: &[kw(&["DROP"]), Slot::Value(Value::Object), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "put down an object held, below the hand",
        example: "DROP OBJECT(antenna)",
    },
    Form {
        name: "DROP",
        slots: &[
            kw(&["DROP"]),
            Slot::Value(Value::Object),
            kw(&["AT"]),
            Slot::Value(Value::X),
            Slot::Value(Value::Y),
            Slot::Optional(Value::Guard),
        ],
        answers: Answers::Motion,
        summary: "put an object held down on the floor at a point, walking only if the arm cannot reach it; SELECT STRATEGY when several ways place it",
        example: "DROP OBJECT(antenna) AT 2.5 -0.3",
    },
    Form {
        name: "DROP",
        slots: &[kw(&["DROP"]), Slot::Value(Value::Object), kw(&["ON"]), Slot::Value(Value::Object), Slot::Optional(Value::Guard)],
        answers: Answers::Motion,
        summary: "put an object held down on top of another, walking only if the arm cannot reach it; SELECT STRATEGY when several ways place it",
        example: "DROP OBJECT(antenna) ON OBJECT(drop_site)",
    },
    Form {
        name: "USE STRATEGY",
        slots: &[kw(&["USE"]), kw(&["STRATEGY"]), kw(&["FOR"]), Slot::Value(Value::CommandId), Slot::Value(Value::Strategy)],
        answers: Answers::Immediate,
        summary: "answer the robot's SELECT STRATEGY for a GRAB or DROP with one of the strategies it offered",
        example: "USE STRATEGY FOR 21 left_arm",
    },
    Form {
        name: "SUBSCRIBE",
        slots: &[kw(&["SUBSCRIBE"]), Slot::List { keywords: &["ALL"], item: Value::NotificationKind }],
        answers: Answers::Immediate,
        summary: "receive these notification kinds too (OBJECT, CONTROL, LINK, PROGRESS, FAULT); alone: the current set",
        example: "SUBSCRIBE OBJECT, PROGRESS",
    },
    Form {
        name: "UNSUBSCRIBE",
        slots: &[kw(&["UNSUBSCRIBE"]), Slot::List { keywords: &["ALL"], item: Value::NotificationKind }],
        answers: Answers::Immediate,
        summary: "stop receiving these notification kinds",
        example: "UNSUBSCRIBE ALL",
    },
];

/// The forms `words` name (see [`Form::is_named_by`]), in table order.
pub fn forms_named(words: &[&str]) -> Vec<&'static Form> {
    FORMS.iter().filter(|f| f.is_named_by(words)).collect()
}

/// The first word of every command, each once, in table order.
pub fn command_words() -> Vec<&'static str> {
    let mut words: Vec<&'static str> = Vec::new();
    for form in FORMS {
        if let Some(Slot::Keyword(first)) = form.slots.first() {
            for w in *first {
                if !words.contains(w) {
                    words.push(w);
                }
            }
        }
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forms_print_as_the_protocol_reference_writes_them() {
        let shown: Vec<String> = FORMS.iter().map(|f| f.to_string()).collect();
        for expected in [
            "CONNECT <profile> [<secret>] [RESUME <token>]",
            "MOVE WALKING FORWARD|BACKWARD <n> STEPS [UNTIL DETECTED|LOST OBJECT(<id>)]",
            "QUERY SENSOR [<label>, ...]",
            "GOTO OBJECT(<id>) [UNTIL DETECTED|LOST OBJECT(<id>)]",
            "USE STRATEGY FOR <cmd_id> <strategy>",
            "SUBSCRIBE [ALL | <kind>, ...]",
        ] {
            assert!(shown.iter().any(|s| s == expected), "{expected} not in {shown:?}");
        }
    }

    #[test]
    fn forms_are_found_by_their_leading_words_in_any_case() {
        let names = |words: &[&str]| forms_named(words).iter().map(|f| f.to_string()).collect::<Vec<_>>();
        assert_eq!(names(&["goto"]), vec!["GOTO OBJECT(<id>) [UNTIL DETECTED|LOST OBJECT(<id>)]", "GOTO <x> <y> [UNTIL DETECTED|LOST OBJECT(<id>)]"]);
        assert_eq!(names(&["MOVE"]).len(), 3);
        assert_eq!(names(&["move", "head"]), vec!["MOVE HEAD UP|DOWN|LEFT|RIGHT <degrees> DEGREES [UNTIL DETECTED|LOST OBJECT(<id>)]"]);
        assert_eq!(names(&["QUERY"]).len(), 5);
        assert!(names(&["FLY"]).is_empty() && names(&[]).is_empty());
        assert!(names(&["MOVE", "WALKING", "FORWARD"]).is_empty());
        assert_eq!(command_words()[..4], ["CONNECT", "DISCONNECT", "CONTROL", "MOVE"]);
        assert!(!command_words().contains(&"SELECT"));
    }
}
