//! The grammar table against the parser: every form of `grammar::FORMS`, expanded into concrete lines (every
//! keyword alternative, optional words present and absent, lists empty and full, keywords in lower case too),
//! parses to a command of the form's name; leaving out any required word makes it no line of that form; every command the parser can
//! produce has a form.

use rcp_protocol::grammar::{Answers, Form, Slot, Value, FORMS};
use rcp_protocol::{parse_str, Command, CommandId, Motion, NotificationSet, ObjectId};

/// Sample texts for a placeholder, the first the plainest.
fn samples(v: Value) -> &'static [&'static str] {
    match v {
        Value::Profile => &["operator", "observer"],
        Value::Secret => &["hoap3"],
        Value::Resume => &["RESUME 5f3a9c0d", "resume 00ff"],
        Value::Steps => &["1", "40"],
        Value::Degrees => &["90", "12.5"],
        Value::Motion => &["MOVE WALKING FORWARD 2 STEPS", "GRAB OBJECT(antenna)"],
        Value::Command => &["STOP", "QUERY POSITION", "MOVE HEAD UP 5 DEGREES"],
        Value::ParamName => &["step_length"],
        Value::ParamValue => &["0.03"],
        Value::SensorLabel => &["odom", "joint.head_pan"],
        Value::X => &["3.5", "-1"],
        Value::Y => &["0", "-0.25"],
        Value::Confidence => &["0.95", "1"],
        Value::Object => &["OBJECT(antenna)", "object( drop_site )"],
        Value::CommandId => &["21"],
        Value::Strategy => &["left_arm"],
        Value::NotificationKind => &["OBJECT", "progress"],
        Value::Guard => &["UNTIL DETECTED OBJECT(antenna)", "until lost object( rock )"],
        Value::Time => &["1766400060", "1766400060.125"],
        Value::Seconds => &["10", "0.5"],
    }
}

/// The texts one slot may take ("" for a word left out).
fn choices(slot: &Slot) -> Vec<String> {
    match slot {
        Slot::Keyword(words) => {
            let mut c: Vec<String> = words.iter().map(|w| w.to_string()).collect();
            c.push(words[0].to_ascii_lowercase());
            c
        }
        Slot::Value(v) => samples(*v).iter().map(|s| s.to_string()).collect(),
        Slot::Optional(v) => std::iter::once(String::new()).chain(samples(*v).iter().map(|s| s.to_string())).collect(),
        Slot::List { keywords, item } => {
            let s = samples(*item);
            let (a, b) = (s[0], s[s.len() - 1]);
            let mut c = vec![String::new(), a.to_owned(), format!("{a}, {b}"), format!("[{a}, {b}]"), format!("{a} {b}")];
            c.extend(keywords.iter().map(|k| k.to_string()));
            c
        }
    }
}

fn join(words: &[String]) -> String {
    words.iter().filter(|w| !w.is_empty()).cloned().collect::<Vec<_>>().join(" ")
}

/// Every line of the form: the cartesian product of its slots' choices.
fn expand(form: &Form) -> Vec<String> {
    let mut lines: Vec<Vec<String>> = vec![vec![]];
    for slot in form.slots {
        lines = lines.into_iter().flat_map(|l| choices(slot).into_iter().map(move |c| [l.clone(), vec![c]].concat())).collect();
    }
    lines.iter().map(|l| join(l)).collect()
}

fn answers_of(c: &Command) -> Answers {
    match c {
        Command::Motion(_) | Command::Guarded { .. } | Command::Timed { .. } => Answers::Motion,
        Command::Combine(_) | Command::Direct(_) => Answers::AsInner,
        _ => Answers::Immediate,
    }
}

#[test]
fn every_line_of_every_form_parses_to_a_command_of_that_form() {
    let mut total = 0;
    for form in FORMS {
        let lines = expand(form);
        assert!(!lines.is_empty(), "{form}");
        for line in lines.iter().chain(std::iter::once(&form.example.to_owned())) {
            let command = parse_str(line).unwrap_or_else(|e| panic!("{line:?} (form {form}) does not parse: {e}"));
            assert_eq!(command.name(), form.name, "{line:?} (form {form})");
            assert_eq!(answers_of(&command), form.answers, "{line:?} (form {form})");
            total += 1;
        }
    }
    assert!(total > 100, "only {total} lines");
}

#[test]
fn leaving_out_a_required_word_of_any_form_makes_it_no_line_of_that_form() {
    for form in FORMS {
        for drop in 0..form.slots.len() {
            if !matches!(form.slots[drop], Slot::Keyword(_) | Slot::Value(_)) {
                continue;
            }
            // Optional words before the gap present, after it absent: an optional word never fills the gap.
            let words: Vec<String> = form
                .slots
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != drop)
                .map(|(i, slot)| match slot {
                    Slot::Optional(v) if i < drop => samples(*v)[0].to_owned(),
                    Slot::Optional(_) | Slot::List { .. } => String::new(),
                    other => choices(other).swap_remove(0),
                })
                .collect();
            let line = join(&words);
            // Without COMBINE the rest is a motion of its own: a line of another form is as good as a refusal.
            if let Ok(c) = parse_str(&line) {
                assert_ne!(c.name(), form.name, "{line:?} (form {form} without word {}) parses as that form", drop + 1);
            }
        }
    }
}

/// A distinct number per command variant. No wildcard: a new variant fails to compile here until it is given a
/// number, and the test below then wants a form for it.
fn variant(c: &Command) -> usize {
    match c {
        Command::Connect { .. } => 0,
        Command::Disconnect => 1,
        Command::ControlBegin => 2,
        Command::ControlEnd => 3,
        Command::ControlTake => 26,
        Command::Motion(Motion::Walk { .. }) => 4,
        Command::Motion(Motion::Turn { .. }) => 5,
        Command::Motion(Motion::Head { .. }) => 6,
        Command::Motion(Motion::GotoObject { .. }) => 7,
        Command::Motion(Motion::GotoPoint { .. }) => 8,
        Command::Motion(Motion::Grab { .. }) => 9,
        Command::Motion(Motion::Drop { .. }) => 10,
        Command::Stop => 11,
        Command::StopOne { .. } => 22,
        Command::QueryQueue => 23,
        Command::QueryStrategy { .. } => 27,
        Command::Guarded { .. } => 24,
        Command::Timed { .. } => 25,
        Command::Combine(_) => 12,
        Command::Direct(_) => 13,
        Command::QueryParam { .. } => 14,
        Command::Set { .. } => 15,
        Command::QuerySensor { .. } => 16,
        Command::QueryPosition => 17,
        Command::Position { .. } => 18,
        Command::UseStrategy { .. } => 19,
        Command::Subscribe { .. } => 20,
        Command::Unsubscribe { .. } => 21,
    }
}
const VARIANTS: usize = 28;

#[test]
fn every_command_the_parser_knows_has_a_form() {
    let mut seen = [false; VARIANTS];
    for form in FORMS {
        for line in expand(form) {
            if let Ok(c) = parse_str(&line) {
                seen[variant(&c)] = true;
            }
        }
    }
    let object = ObjectId::new("antenna").expect("id");
    let every = [
        Command::Connect { profile: "operator".into(), secret: None, resume: None },
        Command::Disconnect,
        Command::ControlBegin,
        Command::ControlTake,
        Command::ControlEnd,
        Command::Motion(Motion::Walk { direction: rcp_protocol::WalkDirection::Forward, steps: 1 }),
        Command::Motion(Motion::Turn { direction: rcp_protocol::TurnDirection::Left, degrees: 1.0 }),
        Command::Motion(Motion::Head { direction: rcp_protocol::HeadDirection::Up, degrees: 1.0 }),
        Command::Motion(Motion::GotoObject { object: object.clone() }),
        Command::Motion(Motion::GotoPoint { x_m: 0.0, y_m: 0.0 }),
        Command::Motion(Motion::Grab { object: object.clone() }),
        Command::Motion(Motion::Drop { object: object.clone(), target: None }),
        Command::Guarded { motion: Motion::GotoPoint { x_m: 0.0, y_m: 0.0 }, guard: rcp_protocol::Guard::Lost(object) },
        Command::Stop,
        Command::Timed {
            when: rcp_protocol::StartTime::After(1.0),
            inner: Box::new(Command::Motion(Motion::GotoPoint { x_m: 0.0, y_m: 0.0 })),
        },
        Command::StopOne { command: rcp_protocol::CommandId(7) },
        Command::QueryQueue,
        Command::QueryStrategy { command: CommandId(14) },
        Command::Combine(Box::new(Command::Stop)),
        Command::Direct(Box::new(Command::Stop)),
        Command::QueryParam { name: None },
        Command::Set { name: "a".into(), value: "1".into() },
        Command::QuerySensor { labels: vec![] },
        Command::QueryPosition,
        Command::Position { x_m: 0.0, y_m: 0.0, confidence: 1.0 },
        Command::UseStrategy { command: CommandId(1), strategy: "a".into() },
        Command::Subscribe { kinds: NotificationSet::EMPTY },
        Command::Unsubscribe { kinds: NotificationSet::EMPTY },
    ];
    let mut listed = [false; VARIANTS];
    for c in &every {
        listed[variant(c)] = true;
    }
    assert!(listed.iter().all(|l| *l), "the list above misses a variant: {listed:?}");
    for c in &every {
        assert!(seen[variant(c)], "no form of the table parses to {}: add one to rcp_protocol::grammar::FORMS", c.name());
    }
}
