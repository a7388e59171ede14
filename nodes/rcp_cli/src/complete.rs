//! Tab completion for the console, sans-IO: the words typed so far are matched against the protocol's own
//! grammar table (`rcp_protocol::grammar::FORMS`), and the next word is offered from the keywords the grammar
//! allows there, or from what this session has heard: object ids (from any `OBJECT(<id>)` or `object.<id>` in a
//! gateway line), the strategies a `SELECT STRATEGY` offered and the GRABs still waiting for one, the profiles the
//! greeting lists, the sensor labels and parameter names the answers named.

use std::collections::BTreeMap;

use rcp_protocol::grammar::{self, Answers, Slot, Value, FORMS};
use rcp_protocol::{decode_server_line, NotificationKind, ReplyBody, ServerLine};

/// What the session has heard so far that completion may offer.
#[derive(Debug, Clone, Default)]
pub struct Seen {
    objects: Vec<String>,
    strategies: Vec<String>,
    /// GRABs waiting for a choice, with what they were offered.
    offers: BTreeMap<u64, Vec<String>>,
    /// Commands queued or running (for `STOP <cmd_id>`).
    running: std::collections::BTreeSet<u64>,
    profiles: Vec<String>,
    labels: Vec<String>,
    params: Vec<String>,
}

fn remember(list: &mut Vec<String>, item: &str) {
    if !item.is_empty() && !list.iter().any(|i| i == item) {
        list.push(item.to_owned());
    }
}

/// The items of a `[a, b, c]` list at the start of `text`.
fn bracketed(text: &str) -> Vec<&str> {
    let Some(inner) = text.strip_prefix('[').and_then(|t| t.split(']').next()) else { return vec![] };
    inner.split(',').map(str::trim).filter(|s| !s.is_empty()).collect()
}

fn is_id_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')
}

impl Seen {
    pub fn new() -> Self {
        Self::default()
    }

    /// Learns from one gateway line.
    pub fn observe(&mut self, line: &str) {
        for (i, _) in line.match_indices("OBJECT(") {
            let rest = &line[i + "OBJECT(".len()..];
            if let Some(end) = rest.find(')') {
                let id = rest[..end].trim();
                if id.chars().all(is_id_char) {
                    remember(&mut self.objects, id);
                }
            }
        }
        for word in line.split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']' || c == ';') {
            if let Some(id) = word.strip_prefix("object.") {
                if id.chars().all(is_id_char) {
                    remember(&mut self.objects, id);
                }
            }
        }
        match decode_server_line(line) {
            Ok(ServerLine::Greeting(g)) => {
                if let Some((_, list)) = g.text.rsplit_once("profiles ") {
                    for p in list.split(',').map(str::trim) {
                        remember(&mut self.profiles, p);
                    }
                }
            }
            Ok(ServerLine::SelectStrategy(s)) => {
                for name in &s.strategies {
                    remember(&mut self.strategies, name);
                }
                self.offers.insert(s.command.0, s.strategies);
            }
            Ok(ServerLine::Reply(r)) => match r.body {
                ReplyBody::Queued => {
                    self.running.insert(r.id.0);
                }
                ReplyBody::Started => {
                    self.offers.remove(&r.id.0);
                    self.running.insert(r.id.0);
                }
                ReplyBody::Completed(Some(result)) => {
                    self.offers.remove(&r.id.0);
                    self.running.remove(&r.id.0);
                    if let Some(list) = result.strip_prefix("SENSORS ") {
                        for l in bracketed(list) {
                            remember(&mut self.labels, l);
                        }
                    } else if let Some(list) = result.strip_prefix("PARAMS ") {
                        for p in bracketed(list) {
                            remember(&mut self.params, p);
                        }
                    } else if let Some(rest) = result.strip_prefix("PARAM ") {
                        remember(&mut self.params, rest.split_whitespace().next().unwrap_or(""));
                    }
                }
                // The end: the command no longer runs, a GRAB no longer waits.
                _ => {
                    self.offers.remove(&r.id.0);
                    self.running.remove(&r.id.0);
                }
            },
            _ => {}
        }
    }

    /// Object ids seen, first seen first.
    pub fn objects(&self) -> &[String] {
        &self.objects
    }
}

/// One completion: what to list, and what replaces the word being typed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Candidate {
    pub display: String,
    pub replacement: String,
}

/// The word being typed in `before_cursor` (from its byte offset) and what may complete it.
pub fn complete(before_cursor: &str, seen: &Seen) -> (usize, Vec<Candidate>) {
    let start = before_cursor.rfind(|c: char| c.is_ascii_whitespace()).map_or(0, |i| i + 1);
    let partial = &before_cursor[start..];
    let words: Vec<&str> = before_cursor[..start].split_ascii_whitespace().collect();
    let mut out: Vec<Candidate> = Vec::new();
    for option in next_words(&words, seen) {
        if matches(&option.display, partial) && !out.iter().any(|c| c.display == option.display) {
            out.push(option);
        }
    }
    (start, out)
}

fn matches(candidate: &str, partial: &str) -> bool {
    let c = candidate.to_ascii_uppercase();
    let p = partial.to_ascii_uppercase();
    // `an` completes `OBJECT(antenna)` too: the id is what the operator has in mind.
    c.starts_with(&p) || c.strip_prefix("OBJECT(").is_some_and(|id| id.starts_with(&p))
}

fn keyword(word: &str) -> Candidate {
    Candidate { display: word.to_owned(), replacement: format!("{word} ") }
}

fn value(text: &str) -> Candidate {
    Candidate { display: text.to_owned(), replacement: format!("{text} ") }
}

/// Everything the grammar allows after `words`.
fn next_words(words: &[&str], seen: &Seen) -> Vec<Candidate> {
    if words.first().is_some_and(|w| w.eq_ignore_ascii_case("help")) {
        return help_words(&words[1..]);
    }
    let mut out = Vec::new();
    if words.is_empty() {
        out.extend(grammar::command_words().into_iter().map(keyword));
        out.push(keyword("help"));
        return out;
    }
    for form in FORMS {
        after_form(form.slots, words, seen, &mut out);
    }
    out
}

/// `help` completes with command words, `help MOVE` with the next word of the MOVE forms' names.
fn help_words(words: &[&str]) -> Vec<Candidate> {
    let mut out = Vec::new();
    for form in FORMS {
        let name: Vec<&str> = form.name.split(' ').collect();
        if words.len() < name.len() && words.iter().zip(&name).all(|(w, n)| w.eq_ignore_ascii_case(n)) {
            out.push(keyword(name[words.len()]));
        }
    }
    out
}

/// Adds the candidates for the word after `words`, read against `slots`.
fn after_form(slots: &[Slot], words: &[&str], seen: &Seen, out: &mut Vec<Candidate>) {
    // The slot positions the words so far may have reached (optional and list slots can be passed over).
    let mut states: Vec<usize> = vec![0];
    for (n, word) in words.iter().enumerate() {
        let mut next = Vec::new();
        for s in skip_optional(slots, &states) {
            let Some(slot) = slots.get(s) else { continue };
            match slot {
                Slot::Keyword(kws) if kws.iter().any(|k| k.eq_ignore_ascii_case(word)) => next.push(s + 1),
                Slot::Keyword(_) => {}
                // COMBINE / DIRECT: the rest of the line is a command of its own.
                Slot::Value(v @ (Value::Motion | Value::Command)) => {
                    let inner = &words[n..];
                    for form in FORMS {
                        if *v == Value::Command || plain_motion(form) {
                            after_form(form.slots, inner, seen, out);
                        }
                    }
                }
                // SET's value is the rest of the line: nothing to offer after it.
                Slot::Value(Value::ParamValue) => {}
                Slot::Value(_) | Slot::Optional(_) => next.push(s + 1),
                Slot::List { .. } => next.push(s),
            }
        }
        next.sort_unstable();
        next.dedup();
        if next.is_empty() {
            return;
        }
        states = next;
    }
    let previous = words.last().copied();
    for s in skip_optional(slots, &states) {
        match slots.get(s) {
            Some(Slot::Keyword(kws)) => out.extend(kws.iter().map(|k| keyword(k))),
            Some(Slot::Value(Value::Motion)) => {
                out.extend(FORMS.iter().filter(|f| plain_motion(f)).filter_map(|f| first_word(f.slots)).map(keyword));
            }
            Some(Slot::Value(Value::Command)) => out.extend(grammar::command_words().into_iter().map(keyword)),
            Some(Slot::Value(v) | Slot::Optional(v)) => out.extend(values(*v, previous, seen)),
            Some(Slot::List { keywords, item }) => {
                out.extend(keywords.iter().map(|k| keyword(k)));
                out.extend(values(*item, previous, seen));
            }
            None => {}
        }
    }
}

fn first_word(slots: &[Slot]) -> Option<&'static str> {
    match slots.first() {
        Some(Slot::Keyword(kws)) => kws.first().copied(),
        _ => None,
    }
}

/// The states themselves and every state reachable from them by passing over optional and list slots.
fn skip_optional(slots: &[Slot], states: &[usize]) -> Vec<usize> {
    let mut all = Vec::new();
    for &s in states {
        let mut s = s;
        loop {
            if !all.contains(&s) {
                all.push(s);
            }
            match slots.get(s) {
                Some(Slot::Optional(_) | Slot::List { .. }) => s += 1,
                _ => break,
            }
        }
    }
    all
}

/// A motion's own form, not one that carries a motion (`AT`, `AFTER`): what may follow COMBINE, AT or AFTER.
fn plain_motion(form: &grammar::Form) -> bool {
    form.answers == Answers::Motion && !form.slots.contains(&Slot::Value(Value::Motion))
}

/// The values heard so far for a placeholder (`previous`: the word before it, the command id for a strategy).
fn values(v: Value, previous: Option<&str>, seen: &Seen) -> Vec<Candidate> {
    match v {
        Value::Object => seen.objects.iter().map(|id| Candidate { display: format!("OBJECT({id})"), replacement: format!("OBJECT({id})") }).collect(),
        // `STOP <cmd_id>`: what runs or waits; `USE STRATEGY FOR <cmd_id>` and `QUERY STRATEGY <cmd_id>`: the GRABs
        // asking.
        Value::CommandId if previous.is_some_and(|p| p.eq_ignore_ascii_case("STOP")) => {
            seen.running.iter().map(|id| value(&id.to_string())).collect()
        }
        Value::CommandId => seen.offers.keys().map(|id| value(&id.to_string())).collect(),
        Value::Strategy => {
            let offered = previous.and_then(|p| p.parse::<u64>().ok()).and_then(|id| seen.offers.get(&id));
            offered.unwrap_or(&seen.strategies).iter().map(|s| value(s)).collect()
        }
        Value::Guard => seen
            .objects
            .iter()
            .flat_map(|id| ["DETECTED", "LOST"].map(|kind| value(&format!("UNTIL {kind} OBJECT({id})"))))
            .collect(),
        Value::Profile => seen.profiles.iter().map(|p| value(p)).collect(),
        Value::NotificationKind => NotificationKind::ALL.iter().map(|k| value(k.as_str())).collect(),
        Value::SensorLabel => seen.labels.iter().map(|l| value(l)).collect(),
        Value::ParamName => seen.params.iter().map(|p| value(p)).collect(),
        _ => vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shown(before: &str, seen: &Seen) -> Vec<String> {
        complete(before, seen).1.into_iter().map(|c| c.display).collect()
    }

    fn heard(lines: &[&str]) -> Seen {
        let mut s = Seen::new();
        for l in lines {
            s.observe(l);
        }
        s
    }

    #[test]
    fn keywords_come_from_the_grammar_at_every_position() {
        let s = Seen::new();
        let first = shown("", &s);
        assert!(["CONNECT", "MOVE", "GOTO", "GRAB", "USE", "SUBSCRIBE", "help"].iter().all(|w| first.contains(&w.to_string())), "{first:?}");
        assert!(!first.contains(&"SELECT".to_string()));
        assert_eq!(shown("gr", &s), vec!["GRAB"]);
        assert_eq!(complete("gr", &s), (0, vec![Candidate { display: "GRAB".into(), replacement: "GRAB ".into() }]));
        assert_eq!(shown("MOVE ", &s), vec!["WALKING", "TURNING", "HEAD"]);
        assert_eq!(shown("move walking ", &s), vec!["FORWARD", "BACKWARD"]);
        assert_eq!(shown("MOVE HEAD ", &s), vec!["UP", "DOWN", "LEFT", "RIGHT"]);
        assert_eq!(shown("MOVE WALKING FORWARD 3 ", &s), vec!["STEPS"]);
        assert_eq!(shown("MOVE TURNING LEFT 30 D", &s), vec!["DEGREES"]);
        assert_eq!(shown("QUERY ", &s), vec!["PARAM", "SENSOR", "POSITION", "QUEUE", "STRATEGY"]);
        assert_eq!(shown("CONTROL ", &s), vec!["BEGIN", "TAKE", "END"]);
        assert_eq!(shown("USE ", &s), vec!["STRATEGY"]);
        assert_eq!(shown("USE STRATEGY ", &s), vec!["FOR"]);
        // A nested command after COMBINE (motions only) and DIRECT.
        assert_eq!(shown("COMBINE ", &s), vec!["MOVE", "GOTO", "GRAB", "DROP"]);
        assert_eq!(shown("COMBINE MOVE H", &s), vec!["HEAD"]);
        assert!(shown("DIRECT ", &s).contains(&"STOP".to_string()));
        assert_eq!(shown("DIRECT QUERY P", &s), vec!["PARAM", "POSITION"]);
        assert_eq!(shown("SUBSCRIBE ", &s), vec!["ALL", "OBJECT", "CONTROL", "LINK", "PROGRESS", "FAULT", "TIME"]);
        assert_eq!(shown("SUBSCRIBE OBJECT, P", &s), vec!["PROGRESS"]);
        // Nothing after a complete command, nothing for a word the grammar does not know.
        assert!(shown("STOP ", &s).is_empty());
        assert!(shown("FLY ", &s).is_empty());
        assert!(shown("MOVE WALKING FORWARD 3 STEPS ", &s).is_empty());
        // help completes command names.
        assert_eq!(shown("help G", &s), vec!["GOTO", "GRAB"]);
        assert_eq!(shown("help MOVE ", &s), vec!["WALKING", "TURNING", "HEAD"]);
    }

    #[test]
    fn objects_strategies_and_profiles_come_from_what_the_gateway_said() {
        let mut s = heard(&[
            "OK RCP 1.0 rcp_gateway ready, session 3; CONNECT <profile> [<secret>], profiles observer, operator",
            "NOTIFY OBJECT DETECTED OBJECT(antenna) 2.216 0.170",
            "OK COMMAND 4 COMPLETED SENSOR object.drop_site VISIBLE 2.6 -0.35 1.2 -20",
        ]);
        assert_eq!(s.objects(), ["antenna", "drop_site"]);
        assert_eq!(shown("CONNECT ", &s), vec!["observer", "operator"]);
        assert_eq!(shown("GRAB ", &s), vec!["OBJECT(antenna)", "OBJECT(drop_site)"]);
        assert_eq!(complete("GRAB OBJECT(an", &s), (5, vec![Candidate { display: "OBJECT(antenna)".into(), replacement: "OBJECT(antenna)".into() }]));
        assert_eq!(shown("GOTO dr", &s), vec!["OBJECT(drop_site)"]);
        assert_eq!(shown("COMBINE GOTO ", &s), vec!["OBJECT(antenna)", "OBJECT(drop_site)"]);
        // No offer yet: no id, no strategy.
        assert!(shown("USE STRATEGY FOR ", &s).is_empty());
        s.observe("OK COMMAND 14 QUEUED");
        s.observe("SELECT STRATEGY FOR 14 [left_arm, right_arm]");
        assert_eq!(shown("USE STRATEGY FOR ", &s), vec!["14"]);
        assert_eq!(shown("USE STRATEGY FOR 14 ", &s), vec!["left_arm", "right_arm"]);
        assert_eq!(shown("use strategy for 14 r", &s), vec!["right_arm"]);
        assert_eq!(shown("QUERY STRATEGY ", &s), vec!["14"], "the GRABs asking, whose scores the operator may want");
        s.observe("OK COMMAND 15 COMPLETED");
        assert_eq!(shown("USE STRATEGY FOR ", &s), vec!["14"], "another command's answer keeps the offer");
        s.observe("OK COMMAND 14 STARTED");
        assert!(shown("USE STRATEGY FOR ", &s).is_empty(), "the GRAB started: no longer waiting");
        // Names once offered are still offered for a command the console did not see asking.
        assert_eq!(shown("USE STRATEGY FOR 30 ", &s), vec!["left_arm", "right_arm"]);
        // STOP <cmd_id> offers what runs or waits, tagged or not.
        s.observe("OK COMMAND 16 QUEUED #_3");
        assert_eq!(shown("STOP ", &s), vec!["14", "16"]);
        s.observe("OK COMMAND 14 INTERRUPTEDBY 17");
        assert_eq!(shown("DIRECT STOP ", &s), vec!["16"]);
    }

    #[test]
    fn labels_and_parameter_names_come_from_answers() {
        let s = heard(&[
            "OK COMMAND 5 COMPLETED SENSORS [odom, imu, joint.head_pan]",
            "OK COMMAND 6 COMPLETED PARAMS [step_length, step_height]",
            "OK COMMAND 7 COMPLETED PARAM camera_range 5",
        ]);
        assert_eq!(shown("QUERY SENSOR ", &s), vec!["odom", "imu", "joint.head_pan"]);
        assert_eq!(shown("QUERY SENSOR odom, j", &s), vec!["joint.head_pan"]);
        assert_eq!(shown("QUERY PARAM step_", &s), vec!["step_length", "step_height"]);
        assert_eq!(shown("SET c", &s), vec!["camera_range"]);
        assert!(shown("SET step_length ", &s).is_empty());
    }
}
