//! The parser of client lines: text in, a [`Command`] or a [`ParseError`] out, never a panic.

use crate::code::KoCode;
use crate::command::{
    Command, CommandId, DropTarget, Guard, HeadDirection, Motion, StartTime, NotificationKind, NotificationSet, ObjectId, TurnDirection,
    WalkDirection,
};
use crate::tag::ClientTag;
use crate::MAX_LINE_BYTES;

/// Why a line is not a command. Each maps to a [`KoCode`] through [`ParseError::code`]; the `Display` text is the
/// human part of the `KO` line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseError {
    /// Nothing but whitespace.
    #[error("empty line")]
    Empty,
    /// Not UTF-8.
    #[error("line is not UTF-8 (invalid byte at offset {valid_up_to})")]
    NotUtf8 {
        /// Bytes before the first invalid one.
        valid_up_to: usize,
    },
    /// Over [`MAX_LINE_BYTES`].
    #[error("line of {len} bytes is over the limit of {max} bytes")]
    TooLong {
        /// Length seen (at least; the framer stops counting once it is over).
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The first word is no command.
    #[error("unknown command {word:?}")]
    UnknownCommand {
        /// The word.
        word: String,
    },
    /// A line only the robot side sends.
    #[error("{command} is sent by the robot, not by operators; answer it with USE STRATEGY FOR <id> <strategy>")]
    RobotOnly {
        /// Its keywords.
        command: &'static str,
    },
    /// The line stops before a required word.
    #[error("{command}: missing {expected}")]
    Missing {
        /// The command being read.
        command: &'static str,
        /// What should come next.
        expected: &'static str,
    },
    /// A word that does not fit.
    #[error("{command}: expected {expected}, found {found:?}")]
    Unexpected {
        /// The command being read.
        command: &'static str,
        /// What should have come.
        expected: &'static str,
        /// The word that came.
        found: String,
    },
    /// Words after a complete command.
    #[error("{command}: unexpected {found:?} after the end of the command")]
    Trailing {
        /// The command being read.
        command: &'static str,
        /// What follows it.
        found: String,
    },
    /// A number that does not read.
    #[error("{command}: {what} {text:?} is not a number")]
    BadNumber {
        /// The command being read.
        command: &'static str,
        /// Which argument.
        what: &'static str,
        /// Its text.
        text: String,
    },
    /// A number outside its range.
    #[error("{command}: {what} {value} is outside {range}")]
    OutOfRange {
        /// The command being read.
        command: &'static str,
        /// Which argument.
        what: &'static str,
        /// The value read.
        value: f64,
        /// The allowed range in interval notation, e.g. `(0, 360]`.
        range: &'static str,
    },
    /// Not `OBJECT(<id>)` with a valid id.
    #[error("{command}: expected OBJECT(<id>) with an id of letters, digits, '_', '-' or '.', found {found:?}")]
    BadObject {
        /// The command being read.
        command: &'static str,
        /// The text found.
        found: String,
    },
    /// COMBINE of something that is not a motion, or DIRECT/COMBINE inside DIRECT/COMBINE.
    #[error("{outer} cannot wrap {inner}")]
    NotCombinable {
        /// COMBINE or DIRECT.
        outer: &'static str,
        /// The wrapped command's keywords.
        inner: String,
    },
    /// A last word beginning with `#` that is no client tag.
    #[error("{0}")]
    BadTag(#[from] crate::tag::BadTag),
    /// A name outside the notification kinds.
    #[error("{command}: unknown notification kind {word:?} (kinds: ALL, OBJECT, CONTROL, LINK, PROGRESS, FAULT, TIME)")]
    UnknownKind {
        /// The command being read.
        command: &'static str,
        /// The word.
        word: String,
    },
}

impl ParseError {
    /// The `KO` code this error is answered with.
    pub fn code(&self) -> KoCode {
        match self {
            ParseError::Empty => KoCode::EmptyLine,
            ParseError::NotUtf8 { .. } => KoCode::BadEncoding,
            ParseError::TooLong { .. } => KoCode::LineTooLong,
            ParseError::UnknownCommand { .. } | ParseError::RobotOnly { .. } => KoCode::UnknownCommand,
            ParseError::Missing { .. }
            | ParseError::Unexpected { .. }
            | ParseError::Trailing { .. }
            | ParseError::BadObject { .. }
            | ParseError::UnknownKind { .. }
            | ParseError::BadTag(_) => KoCode::Syntax,
            ParseError::BadNumber { .. } | ParseError::OutOfRange { .. } => KoCode::BadNumber,
            ParseError::NotCombinable { .. } => KoCode::NotCombinable,
        }
    }
}

/// Parses one line given as bytes (with or without its LF / CRLF).
pub fn parse_line(line: &[u8]) -> Result<Command, ParseError> {
    let line = strip_terminator(line);
    if line.len() > MAX_LINE_BYTES {
        return Err(ParseError::TooLong { len: line.len(), max: MAX_LINE_BYTES });
    }
    let text = std::str::from_utf8(line).map_err(|e| ParseError::NotUtf8 { valid_up_to: e.valid_up_to() })?;
    parse_str(text)
}

/// Parses one line that may end with a client tag (` #<tag>`, see [`crate::tag`]): the command, and the tag
/// its replies must carry. A line whose tag is malformed is a [`ParseError::BadTag`] with no tag.
pub fn parse_tagged_line(line: &[u8]) -> (Result<Command, ParseError>, Option<ClientTag>) {
    let line = strip_terminator(line);
    if line.len() > MAX_LINE_BYTES {
        return (Err(ParseError::TooLong { len: line.len(), max: MAX_LINE_BYTES }), None);
    }
    match crate::tag::split_tag(line) {
        Ok((body, tag)) => (parse_line(body), tag),
        Err(e) => (Err(e.into()), None),
    }
}

/// Parses one line given as text (with or without its LF / CRLF).
pub fn parse_str(line: &str) -> Result<Command, ParseError> {
    let line = line.strip_suffix('\n').unwrap_or(line);
    let line = line.strip_suffix('\r').unwrap_or(line);
    if line.len() > MAX_LINE_BYTES {
        return Err(ParseError::TooLong { len: line.len(), max: MAX_LINE_BYTES });
    }
    let mut words = Words::new(line);
    let first = words.next().ok_or(ParseError::Empty)?;
    parse_command(first, words, true)
}

fn strip_terminator(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// Splits on ASCII whitespace and keeps the rest of the line available for arguments that contain spaces.
#[derive(Debug, Clone, Copy)]
struct Words<'a> {
    rest: &'a str,
}

impl<'a> Words<'a> {
    fn new(text: &'a str) -> Self {
        Words { rest: text }
    }

    fn next(&mut self) -> Option<&'a str> {
        let trimmed = self.rest.trim_start_matches(is_space);
        if trimmed.is_empty() {
            self.rest = trimmed;
            return None;
        }
        let end = trimmed.find(is_space).unwrap_or(trimmed.len());
        let (word, rest) = trimmed.split_at(end);
        self.rest = rest;
        Some(word)
    }

    /// What is left, without surrounding whitespace; consumes it.
    fn remainder(&mut self) -> &'a str {
        let rest = self.rest.trim_matches(is_space);
        self.rest = "";
        rest
    }

    /// Fails when any word is left.
    fn end(mut self, command: &'static str) -> Result<(), ParseError> {
        match self.remainder() {
            "" => Ok(()),
            found => Err(ParseError::Trailing { command, found: found.to_owned() }),
        }
    }

    fn expect_any(&mut self, command: &'static str, expected: &'static str) -> Result<&'a str, ParseError> {
        self.next().ok_or(ParseError::Missing { command, expected })
    }

    fn expect_keyword(&mut self, command: &'static str, keyword: &'static str) -> Result<(), ParseError> {
        let word = self.expect_any(command, keyword)?;
        if word.eq_ignore_ascii_case(keyword) {
            Ok(())
        } else {
            Err(ParseError::Unexpected { command, expected: keyword, found: word.to_owned() })
        }
    }
}

fn is_space(c: char) -> bool {
    c.is_ascii_whitespace()
}

fn is(word: &str, keyword: &str) -> bool {
    word.eq_ignore_ascii_case(keyword)
}

fn parse_command(first: &str, mut words: Words<'_>, top_level: bool) -> Result<Command, ParseError> {
    let upper = first.to_ascii_uppercase();
    match upper.as_str() {
        "CONNECT" => {
            let profile = words.expect_any("CONNECT", "<profile>")?.to_ascii_lowercase();
            let mut secret = words.next().map(str::to_owned);
            // `RESUME <token>` after the profile or after its secret (so no secret is the word RESUME).
            let mut resume = None;
            if secret.as_deref().is_some_and(|w| is(w, "RESUME")) {
                match words.next() {
                    Some(token) => {
                        secret = None;
                        resume = Some(token.to_owned());
                    }
                    None => return Err(ParseError::Missing { command: "CONNECT", expected: "<token> after RESUME" }),
                }
            } else if let Some(word) = words.next() {
                if !is(word, "RESUME") {
                    return Err(ParseError::Trailing { command: "CONNECT", found: word.into() });
                }
                let token = words.expect_any("CONNECT", "<token> after RESUME")?;
                resume = Some(token.to_owned());
            }
            words.end("CONNECT")?;
            Ok(Command::Connect { profile, secret, resume })
        }
        "DISCONNECT" => words.end("DISCONNECT").map(|()| Command::Disconnect),
        "CONTROL" => {
            let word = words.expect_any("CONTROL", "BEGIN, TAKE or END")?;
            let command = if is(word, "BEGIN") {
                Command::ControlBegin
            } else if is(word, "TAKE") {
                Command::ControlTake
            } else if is(word, "END") {
                Command::ControlEnd
            } else {
                return Err(ParseError::Unexpected { command: "CONTROL", expected: "BEGIN, TAKE or END", found: word.into() });
            };
            words.end("CONTROL")?;
            Ok(command)
        }
        "MOVE" | "GOTO" | "GRAB" | "DROP" => {
            let (body, guard) = split_guard(words.remainder())?;
            let motion = parse_motion(&upper, Words::new(body))?;
            Ok(match guard {
                Some(guard) => Command::Guarded { motion, guard },
                None => Command::Motion(motion),
            })
        }
        "STOP" => match words.next() {
            None => Ok(Command::Stop),
            Some(id_text) => {
                let command = id_text.parse::<u64>().map(CommandId).map_err(|_| ParseError::Unexpected {
                    command: "STOP",
                    expected: "the end of the line or a command id",
                    found: id_text.to_owned(),
                })?;
                words.end("STOP")?;
                Ok(Command::StopOne { command })
            }
        },
        "COMBINE" | "DIRECT" => {
            let outer: &'static str = if upper == "COMBINE" { "COMBINE" } else { "DIRECT" };
            let inner_first = words.expect_any(outer, "<command>")?;
            if !top_level || is(inner_first, "COMBINE") || is(inner_first, "DIRECT") {
                // Refused before recursing, so nesting depth (and stack use) stays at one level.
                return Err(ParseError::NotCombinable { outer, inner: inner_first.to_ascii_uppercase() });
            }
            let inner = parse_command(inner_first, words, false)?;
            if outer == "COMBINE" {
                if !matches!(inner, Command::Motion(_) | Command::Guarded { .. }) {
                    return Err(ParseError::NotCombinable { outer, inner: inner.name().to_owned() });
                }
                Ok(Command::Combine(Box::new(inner)))
            } else {
                Ok(Command::Direct(Box::new(inner)))
            }
        }
        "QUERY" => parse_query(words),
        "SET" => {
            let name = parse_name(words.expect_any("SET", "<parameter_name>")?, "SET")?;
            let value = words.remainder();
            if value.is_empty() {
                return Err(ParseError::Missing { command: "SET", expected: "<parameter_value>" });
            }
            Ok(Command::Set { name, value: value.to_owned() })
        }
        "POSITION" => {
            let x_m = parse_number(words.expect_any("POSITION", "<x>")?, "POSITION", "x")?;
            let y_m = parse_number(words.expect_any("POSITION", "<y>")?, "POSITION", "y")?;
            let confidence = parse_number(words.expect_any("POSITION", "<confidence>")?, "POSITION", "confidence")?;
            check_range("POSITION", "confidence", confidence, (0.0..=1.0).contains(&confidence), "[0, 1]")?;
            words.end("POSITION")?;
            Ok(Command::Position { x_m, y_m, confidence })
        }
        "AT" | "AFTER" => {
            let outer: &'static str = if upper == "AT" { "AT" } else { "AFTER" };
            let value = parse_number(words.expect_any(outer, if outer == "AT" { "<t>" } else { "<s>" })?, outer, "time")?;
            let when = if outer == "AT" {
                check_range("AT", "time", value, value >= 0.0, "[0, inf)")?;
                StartTime::At(value)
            } else {
                words.expect_keyword("AFTER", "SECONDS")?;
                check_range("AFTER", "seconds", value, value >= 0.0, "[0, inf)")?;
                StartTime::After(value)
            };
            let inner_first = words.expect_any(outer, "<motion>")?;
            if !top_level {
                return Err(ParseError::NotCombinable { outer, inner: inner_first.to_ascii_uppercase() });
            }
            let inner = parse_command(inner_first, words, false)?;
            if !matches!(inner, Command::Motion(_) | Command::Guarded { .. }) {
                return Err(ParseError::NotCombinable { outer, inner: inner.name().to_owned() });
            }
            Ok(Command::Timed { when, inner: Box::new(inner) })
        }
        "USE" => {
            words.expect_keyword("USE STRATEGY", "STRATEGY")?;
            words.expect_keyword("USE STRATEGY", "FOR")?;
            let command = parse_command_id(words.expect_any("USE STRATEGY", "<cmd_id>")?, "USE STRATEGY")?;
            let strategy = words.expect_any("USE STRATEGY", "<strategy>")?.to_owned();
            words.end("USE STRATEGY")?;
            Ok(Command::UseStrategy { command, strategy })
        }
        "SUBSCRIBE" => Ok(Command::Subscribe { kinds: parse_kinds(words.remainder(), "SUBSCRIBE")? }),
        "UNSUBSCRIBE" => Ok(Command::Unsubscribe { kinds: parse_kinds(words.remainder(), "UNSUBSCRIBE")? }),
        "SELECT" => Err(ParseError::RobotOnly { command: "SELECT STRATEGY" }),
        _ => Err(ParseError::UnknownCommand { word: first.to_owned() }),
    }
}

fn parse_move(mut words: Words<'_>) -> Result<Motion, ParseError> {
    const C: &str = "MOVE";
    let kind = words.expect_any(C, "WALKING, TURNING or HEAD")?;
    let motion = if is(kind, "WALKING") {
        let dir = words.expect_any(C, "FORWARD or BACKWARD")?;
        let direction = if is(dir, "FORWARD") {
            WalkDirection::Forward
        } else if is(dir, "BACKWARD") {
            WalkDirection::Backward
        } else {
            return Err(ParseError::Unexpected { command: C, expected: "FORWARD or BACKWARD", found: dir.into() });
        };
        let count = words.expect_any(C, "<count>")?;
        let steps = parse_count(count)?;
        words.expect_keyword(C, "STEPS")?;
        Motion::Walk { direction, steps }
    } else if is(kind, "TURNING") {
        let dir = words.expect_any(C, "LEFT or RIGHT")?;
        let direction = if is(dir, "LEFT") {
            TurnDirection::Left
        } else if is(dir, "RIGHT") {
            TurnDirection::Right
        } else {
            return Err(ParseError::Unexpected { command: C, expected: "LEFT or RIGHT", found: dir.into() });
        };
        let degrees = parse_number(words.expect_any(C, "<count>")?, C, "angle")?;
        check_range(C, "angle", degrees, degrees > 0.0 && degrees <= 360.0, "(0, 360]")?;
        words.expect_keyword(C, "DEGREES")?;
        Motion::Turn { direction, degrees }
    } else if is(kind, "HEAD") {
        let dir = words.expect_any(C, "UP, DOWN, LEFT or RIGHT")?;
        let direction = match dir.to_ascii_uppercase().as_str() {
            "UP" => HeadDirection::Up,
            "DOWN" => HeadDirection::Down,
            "LEFT" => HeadDirection::Left,
            "RIGHT" => HeadDirection::Right,
            _ => {
                return Err(ParseError::Unexpected {
                    command: C,
                    expected: "UP, DOWN, LEFT or RIGHT",
                    found: dir.into(),
                })
            }
        };
        let degrees = parse_number(words.expect_any(C, "<count>")?, C, "angle")?;
        check_range(C, "angle", degrees, degrees > 0.0 && degrees <= 180.0, "(0, 180]")?;
        words.expect_keyword(C, "DEGREES")?;
        Motion::Head { direction, degrees }
    } else {
        return Err(ParseError::Unexpected { command: C, expected: "WALKING, TURNING or HEAD", found: kind.into() });
    };
    words.end(C)?;
    Ok(motion)
}

fn parse_count(text: &str) -> Result<u32, ParseError> {
    let steps = if text.bytes().all(|b| b.is_ascii_digit()) { text.parse::<u32>().ok() } else { None };
    let steps =
        steps.ok_or_else(|| ParseError::BadNumber { command: "MOVE", what: "step count", text: text.to_owned() })?;
    if steps == 0 {
        return Err(ParseError::OutOfRange { command: "MOVE", what: "step count", value: 0.0, range: "[1, 4294967295]" });
    }
    Ok(steps)
}

/// A command id the gateway gave (`USE STRATEGY FOR <cmd_id>`, `STOP <cmd_id>`).
fn parse_command_id(text: &str, command: &'static str) -> Result<CommandId, ParseError> {
    text.parse::<u64>().map(CommandId).map_err(|_| ParseError::BadNumber { command, what: "command id", text: text.to_owned() })
}

/// A motion, its first word (upper case) already read; any guard already split off.
fn parse_motion(first: &str, mut words: Words<'_>) -> Result<Motion, ParseError> {
    match first {
        "MOVE" => parse_move(words),
        "GOTO" => {
            let rest = words.remainder();
            if rest.is_empty() {
                return Err(ParseError::Missing { command: "GOTO", expected: "OBJECT(<id>) or <x> <y>" });
            }
            if starts_with_ignore_case(rest, "OBJECT") {
                let object = parse_object(rest, "GOTO")?;
                return Ok(Motion::GotoObject { object });
            }
            let mut coords = Words::new(rest);
            let x_m = parse_number(coords.expect_any("GOTO", "<x>")?, "GOTO", "x")?;
            let y_m = parse_number(coords.expect_any("GOTO", "<y>")?, "GOTO", "y")?;
            coords.end("GOTO")?;
            Ok(Motion::GotoPoint { x_m, y_m })
        }
        "GRAB" => Ok(Motion::Grab { object: parse_object(words.remainder(), "GRAB")? }),
        "DROP" => parse_drop(words.remainder()),
        _ => Err(ParseError::UnknownCommand { word: first.to_owned() }),
    }
}

/// `DROP OBJECT(<id>) [AT <x> <y> | ON OBJECT(<id>)]`, after the DROP.
fn parse_drop(rest: &str) -> Result<Motion, ParseError> {
    const C: &str = "DROP";
    let (object, after) = split_object(rest, C)?;
    if after.is_empty() {
        return Ok(Motion::Drop { object, target: None });
    }
    let mut words = Words::new(after);
    let word = words.expect_any(C, "AT <x> <y> or ON OBJECT(<id>)")?;
    let target = if is(word, "AT") {
        let x_m = parse_number(words.expect_any("DROP AT", "<x>")?, "DROP AT", "x")?;
        let y_m = parse_number(words.expect_any("DROP AT", "<y>")?, "DROP AT", "y")?;
        words.end("DROP AT")?;
        DropTarget::At { x_m, y_m }
    } else if is(word, "ON") {
        DropTarget::On(parse_object(words.remainder(), "DROP ON")?)
    } else {
        return Err(ParseError::Unexpected { command: C, expected: "AT <x> <y> or ON OBJECT(<id>)", found: word.into() });
    };
    Ok(Motion::Drop { object, target: Some(target) })
}

/// Splits `<motion> UNTIL DETECTED|LOST OBJECT(<id>)` into the motion's words and the guard.
fn split_guard(rest: &str) -> Result<(&str, Option<Guard>), ParseError> {
    let mut at = None;
    let mut offset = 0;
    for word in rest.split(is_space) {
        if word.eq_ignore_ascii_case("UNTIL") {
            at = Some(offset);
            break;
        }
        offset += word.len() + 1;
    }
    let Some(at) = at else { return Ok((rest, None)) };
    let (body, guard) = (&rest[..at], &rest[at + "UNTIL".len()..]);
    let mut words = Words::new(guard);
    let kind = words.expect_any("UNTIL", "DETECTED or LOST")?;
    let object = parse_object(words.remainder(), "UNTIL")?;
    let guard = if is(kind, "DETECTED") {
        Guard::Detected(object)
    } else if is(kind, "LOST") {
        Guard::Lost(object)
    } else {
        return Err(ParseError::Unexpected { command: "UNTIL", expected: "DETECTED or LOST", found: kind.into() });
    };
    Ok((body, Some(guard)))
}

fn parse_query(mut words: Words<'_>) -> Result<Command, ParseError> {
    let what = words.expect_any("QUERY", "PARAM, SENSOR, POSITION, QUEUE or STRATEGY")?;
    if is(what, "PARAM") {
        let name = words.next().map(|w| parse_name(w, "QUERY PARAM")).transpose()?;
        words.end("QUERY PARAM")?;
        Ok(Command::QueryParam { name })
    } else if is(what, "SENSOR") {
        Ok(Command::QuerySensor { labels: parse_list(words.remainder(), "QUERY SENSOR")? })
    } else if is(what, "POSITION") {
        words.end("QUERY POSITION")?;
        Ok(Command::QueryPosition)
    } else if is(what, "QUEUE") {
        words.end("QUERY QUEUE")?;
        Ok(Command::QueryQueue)
    } else if is(what, "STRATEGY") {
        let id = words.expect_any("QUERY STRATEGY", "<cmd_id>")?;
        let command = parse_command_id(id, "QUERY STRATEGY")?;
        words.end("QUERY STRATEGY")?;
        Ok(Command::QueryStrategy { command })
    } else {
        Err(ParseError::Unexpected {
            command: "QUERY",
            expected: "PARAM, SENSOR, POSITION, QUEUE or STRATEGY",
            found: what.into(),
        })
    }
}

/// Parameter names: letters, digits, `_` and `.`, lower-cased.
fn parse_name(word: &str, command: &'static str) -> Result<String, ParseError> {
    if word.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'.') {
        Ok(word.to_ascii_lowercase())
    } else {
        Err(ParseError::Unexpected { command, expected: "<parameter_name>", found: word.to_owned() })
    }
}

/// `[a, b, c]`, `a, b, c` or `a b c`; an empty list is allowed. Items are labels: no brackets or commas inside.
fn parse_list(text: &str, command: &'static str) -> Result<Vec<String>, ParseError> {
    let inner = match text.strip_prefix('[') {
        Some(open) => open
            .strip_suffix(']')
            .ok_or(ParseError::Missing { command, expected: "closing ']'" })?,
        None => text,
    };
    let mut items = Vec::new();
    for item in inner.split(|c: char| c == ',' || is_space(c)).filter(|s| !s.is_empty()) {
        if item.contains(['[', ']']) {
            return Err(ParseError::Unexpected { command, expected: "<label>", found: item.to_owned() });
        }
        items.push(item.to_owned());
    }
    Ok(items)
}

fn parse_kinds(text: &str, command: &'static str) -> Result<NotificationSet, ParseError> {
    let mut set = NotificationSet::EMPTY;
    for word in parse_list(text, command)? {
        if is(&word, "ALL") {
            set = set.union(NotificationSet::all());
            if command == "UNSUBSCRIBE" {
                set.insert(NotificationKind::Time);
            }
        } else {
            set.insert(NotificationKind::from_keyword(&word).ok_or(ParseError::UnknownKind { command, word })?);
        }
    }
    Ok(set)
}

fn starts_with_ignore_case(text: &str, prefix: &str) -> bool {
    text.len() >= prefix.len() && text.as_bytes()[..prefix.len()].eq_ignore_ascii_case(prefix.as_bytes())
}

/// `OBJECT(<id>)`, tolerating spaces around the id and before the parenthesis; nothing may follow.
fn parse_object(text: &str, command: &'static str) -> Result<ObjectId, ParseError> {
    let (object, trailing) = split_object(text, command)?;
    if !trailing.is_empty() {
        return Err(ParseError::Trailing { command, found: trailing.to_owned() });
    }
    Ok(object)
}

/// `OBJECT(<id>)` at the start of `text`, and the words after it (trimmed).
fn split_object<'a>(text: &'a str, command: &'static str) -> Result<(ObjectId, &'a str), ParseError> {
    let bad = || ParseError::BadObject { command, found: text.to_owned() };
    if text.is_empty() {
        return Err(ParseError::Missing { command, expected: "OBJECT(<id>)" });
    }
    if !starts_with_ignore_case(text, "OBJECT") {
        return Err(bad());
    }
    // The prefix is ASCII, so slicing after it stays on a char boundary.
    let after = text["OBJECT".len()..].trim_start_matches(is_space);
    let inside = after.strip_prefix('(').ok_or_else(bad)?;
    let close = inside.find(')').ok_or_else(bad)?;
    let trailing = inside[close + 1..].trim_matches(is_space);
    let object = ObjectId::new(inside[..close].trim_matches(is_space)).ok_or_else(bad)?;
    Ok((object, trailing))
}

/// Decimal numbers only: digits with an optional sign and point. Exponents, `inf` and `NaN` are refused so that
/// what an operator types is what the robot does.
fn parse_number(text: &str, command: &'static str, what: &'static str) -> Result<f64, ParseError> {
    let digits = text.strip_prefix(['+', '-']).unwrap_or(text);
    let mut points = 0;
    let mut has_digit = false;
    for b in digits.bytes() {
        match b {
            b'0'..=b'9' => has_digit = true,
            b'.' => points += 1,
            _ => points = 2,
        }
    }
    let value = if has_digit && points <= 1 { text.parse::<f64>().ok().filter(|v| v.is_finite()) } else { None };
    value.ok_or_else(|| ParseError::BadNumber { command, what, text: text.to_owned() })
}

fn check_range(
    command: &'static str,
    what: &'static str,
    value: f64,
    inside: bool,
    range: &'static str,
) -> Result<(), ParseError> {
    if inside {
        Ok(())
    } else {
        Err(ParseError::OutOfRange { command, what, value, range })
    }
}
