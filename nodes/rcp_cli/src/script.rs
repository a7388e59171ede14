//! The mission-script runner, sans-IO: script lines and gateway lines in, the lines to send and the questions
//! to ask out, time given as an argument. The shell (`script_shell.rs`) owns the socket, the terminal and the
//! clock.
//!
//! Rules:
//! 1. A script is RCP lines; blank lines and lines starting with `#` are skipped, every other line must parse
//!    (checked before anything is sent, so a typo on line 40 does not stop the robot half way).
//! 2. Each line is sent once the one before it has its final answer (a motion's COMPLETED, KO or INTERRUPTEDBY; an
//!    immediate command's answer). A line ending in ` &` is sent and not waited for: the next follows at once.
//! 3. The first KO stops the script: no further line is sent (unless `keep_going`). So does a command of the
//!    script interrupted by a command of another session (an operator's STOP).
//! 4. A `SELECT STRATEGY` is answered by the policy: the best (first) strategy, a named one, or the operator's
//!    choice. A GRAB not offered the named strategy is stopped (`STOP`), and the script with it.
//! 5. Once nothing more is to be sent, the run ends when every command sent has its final answer; while any is
//!    open, a gateway silent for `silence_limit` ends it too.

use std::fmt;
use std::time::Duration;

use crate::secret::redact;
use crate::track::{CommandState, CommandTracker};

/// One line to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptLine {
    /// Its line number in the script, from 1 (`None`: a line of the command line, `--profile` / `--control`).
    pub number: Option<usize>,
    /// The RCP line, without the ` &`.
    pub text: String,
    /// Ended with ` &`: not waited for.
    pub background: bool,
}

impl ScriptLine {
    /// A line the runner sends first (CONNECT, CONTROL BEGIN). It is not waited for: over a link with minutes of
    /// delay, waiting for the CONNECT's answer before sending the script costs a whole round trip. A refused
    /// CONNECT stops the script all the same (rule 3: its KO comes before the answers to the lines after it, which
    /// the gateway refuses, unconnected).
    pub fn preamble(text: &str) -> Self {
        ScriptLine { number: None, text: text.to_owned(), background: true }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScriptError {
    /// A line that is no RCP command (the first of them; `more` others follow it).
    #[error("line {number}: {what}{}", if *more > 0 { format!(" (and {more} more lines that do not parse)") } else { String::new() })]
    Syntax { number: usize, what: String, more: usize },
    #[error("the script has no command to send")]
    Empty,
}

/// Reads a script's text (rule 1).
pub fn read_script(text: &str) -> Result<Vec<ScriptLine>, ScriptError> {
    let mut lines = Vec::new();
    let mut bad: Vec<(usize, String)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let raw = raw.trim();
        if raw.is_empty() || raw.starts_with('#') {
            continue;
        }
        let (text, background) = match raw.strip_suffix('&') {
            Some(rest) if rest.ends_with(|c: char| c.is_ascii_whitespace()) => (rest.trim_end(), true),
            _ => (raw, false),
        };
        if let Err(e) = rcp_protocol::parse_str(text) {
            // A CONNECT line is not quoted: it may hold a secret.
            let what = match redact(text) {
                std::borrow::Cow::Borrowed(t) => format!("{t:?} is no RCP command: {e}"),
                std::borrow::Cow::Owned(t) => format!("{t:?} does not parse"),
            };
            bad.push((i + 1, what));
        }
        lines.push(ScriptLine { number: Some(i + 1), text: text.to_owned(), background });
    }
    if let Some((number, what)) = bad.first().cloned() {
        return Err(ScriptError::Syntax { number, what, more: bad.len() - 1 });
    }
    if lines.is_empty() {
        return Err(ScriptError::Empty);
    }
    Ok(lines)
}

/// How a `SELECT STRATEGY` is answered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StrategyPolicy {
    /// The first strategy offered (the robot's best).
    Best,
    /// Ask the operator.
    Ask,
    /// This one, when offered.
    Named(String),
}

impl StrategyPolicy {
    /// `best`, `ask`, or any other word as a strategy's name.
    pub fn from_arg(arg: &str) -> Self {
        match arg {
            "best" => StrategyPolicy::Best,
            "ask" => StrategyPolicy::Ask,
            name => StrategyPolicy::Named(name.to_owned()),
        }
    }
}

#[derive(Debug, Clone)]
pub struct ScriptOptions {
    pub strategy: StrategyPolicy,
    /// Go on after a KO (rule 3).
    pub keep_going: bool,
    /// Rule 5.
    pub silence_limit: Duration,
}

/// What the shell is to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Send this line (and show it as sent).
    Send(String),
    /// Ask the operator which strategy GRAB `command` is to use; the answer goes to [`ScriptRunner::choose`].
    Ask { command: u64, offered: Vec<String> },
}

/// Why the script stopped before its end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stop {
    /// A command of the script was answered KO.
    Failed { line: Option<usize>, text: String, id: u64, code: String, reason: String },
    /// A command of the script was ended by a command this script did not send.
    Interrupted { line: Option<usize>, text: String, id: u64, by: u64 },
    /// The GRAB was not offered the strategy asked for; it was stopped.
    NotOffered { id: u64, wanted: String, offered: Vec<String> },
    /// No gateway line for the silence limit while a command was open.
    Silent { waited: Duration, open: usize },
    /// The connection ended before the script did.
    Closed { reason: String },
}

/// `line 3 (GOTO OBJECT(rover))`, or `CONNECT operator *** (from the command line)` for a `--profile` line.
fn at(line: &Option<usize>, text: &str) -> String {
    let text = redact(text);
    match line {
        Some(n) => format!("line {n} ({text})"),
        None => format!("{text} (from the command line)"),
    }
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stop::Failed { line, text, id, code, reason } => {
                write!(f, "stopped at {}: KO COMMAND {id} {code} {reason}", at(line, text))
            }
            Stop::Interrupted { line, text, id, by } => {
                write!(f, "stopped at {}: OK COMMAND {id} INTERRUPTEDBY {by}, a command of another session", at(line, text))
            }
            Stop::NotOffered { id, wanted, offered } => {
                write!(f, "stopped: GRAB {id} was offered [{}], not {wanted}; it was sent STOP", offered.join(", "))
            }
            Stop::Silent { waited, open } => {
                write!(f, "stopped: no word from the gateway for {:.0} s with {open} command(s) open", waited.as_secs_f64())
            }
            Stop::Closed { reason } => write!(f, "stopped: the connection ended ({reason}) before the script did"),
        }
    }
}

/// How the run ended, for the exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptOutcome {
    /// Every line sent, every command completed.
    Completed,
    /// A KO, a command interrupted by another session, or a strategy not offered.
    Failed,
    /// Commands without their final answer (silence, connection closed).
    Incomplete,
}

#[derive(Debug, Clone)]
struct Sent {
    /// Index into the script's lines; `None` for a line of the runner's own (USE STRATEGY, STOP).
    line: Option<usize>,
    at: Duration,
    ended: Option<Duration>,
}

/// The runner's state.
#[derive(Debug)]
pub struct ScriptRunner {
    lines: Vec<ScriptLine>,
    next: usize,
    opts: ScriptOptions,
    tracker: CommandTracker,
    /// Parallel to the tracker's commands.
    sent: Vec<Sent>,
    /// The tracker index of the command the script waits for (rule 2).
    waiting: Option<usize>,
    /// GRABs waiting for the operator's choice, the one asked first.
    asking: Vec<(u64, Vec<String>)>,
    /// Commands ended `INTERRUPTEDBY` an id not known yet: a STOP of this script whose own answer comes later, or
    /// another session's (rule 3). Lines wait until it is known.
    unresolved: Vec<(usize, u64, u64)>,
    stop: Option<Stop>,
    any_failure: bool,
    closed: bool,
    last_heard: Duration,
}

impl ScriptRunner {
    pub fn new(lines: Vec<ScriptLine>, opts: ScriptOptions, now: Duration) -> Self {
        ScriptRunner {
            lines,
            next: 0,
            opts,
            tracker: CommandTracker::new(),
            sent: Vec::new(),
            waiting: None,
            asking: Vec::new(),
            unresolved: Vec::new(),
            stop: None,
            any_failure: false,
            closed: false,
            last_heard: now,
        }
    }

    /// The first lines to send.
    pub fn start(&mut self, now: Duration) -> Vec<Action> {
        let mut out = Vec::new();
        self.pump(now, &mut out);
        out
    }

    fn send(&mut self, line: Option<usize>, text: String, now: Duration, out: &mut Vec<Action>) -> usize {
        let (index, wire) = self.tracker.tagged(&text);
        self.sent.push(Sent { line, at: now, ended: None });
        out.push(Action::Send(wire));
        index
    }

    /// Sends script lines up to the next one to wait for (rule 2).
    fn pump(&mut self, now: Duration, out: &mut Vec<Action>) {
        while self.stop.is_none()
            && !self.closed
            && self.waiting.is_none()
            && self.unresolved.is_empty()
            && self.next < self.lines.len()
        {
            let i = self.next;
            self.next += 1;
            let (text, background) = (self.lines[i].text.clone(), self.lines[i].background);
            let index = self.send(Some(i), text, now, out);
            if !background {
                self.waiting = Some(index);
            }
        }
    }

    fn stop_with(&mut self, stop: Stop) {
        if self.stop.is_none() {
            self.stop = Some(stop);
        }
    }

    fn line_of(&self, index: usize) -> (Option<usize>, String) {
        let number = self.sent[index].line.and_then(|l| self.lines[l].number);
        (number, self.tracker.commands()[index].text.clone())
    }

    /// One line from the gateway.
    pub fn on_line(&mut self, line: &str, now: Duration) -> Vec<Action> {
        self.last_heard = now;
        let mut out = Vec::new();
        let Some(update) = self.tracker.received(line) else { return out };
        if update.state.is_final() {
            self.sent[update.index].ended = Some(now);
            self.asking.retain(|(id, _)| *id != update.id);
            if self.waiting == Some(update.index) {
                self.waiting = None;
            }
        }
        match update.state {
            CommandState::Failed { code, text } => {
                self.any_failure = true;
                if !self.opts.keep_going {
                    let (line, command) = self.line_of(update.index);
                    self.stop_with(Stop::Failed { line, text: command, id: update.id, code, reason: text });
                }
            }
            CommandState::Interrupted { by } => self.unresolved.push((update.index, update.id, by)),
            CommandState::ChoosingStrategy(offered) => self.strategy_asked(update.id, offered, now, &mut out),
            _ => {}
        }
        self.resolve_interrupts();
        self.pump(now, &mut out);
        out
    }

    /// Rule 3 for interruptions: an id of this script's is fine; one that none of its lines still without an id
    /// can have (a STOP or a DIRECT) is another session's.
    fn resolve_interrupts(&mut self) {
        let might_be_ours = self.tracker.commands().iter().any(|c| {
            c.id.is_none()
                && matches!(
                    rcp_protocol::parse_tagged_line(c.text.as_bytes()).0,
                    Ok(rcp_protocol::Command::Stop | rcp_protocol::Command::StopOne { .. } | rcp_protocol::Command::Direct(_))
                )
        });
        for (index, id, by) in std::mem::take(&mut self.unresolved) {
            if self.tracker.by_id(by).is_some() {
                continue;
            }
            if might_be_ours {
                self.unresolved.push((index, id, by));
                continue;
            }
            self.any_failure = true;
            if !self.opts.keep_going {
                let (line, text) = self.line_of(index);
                self.stop_with(Stop::Interrupted { line, text, id, by });
            }
        }
    }

    /// Rule 4.
    fn strategy_asked(&mut self, id: u64, offered: Vec<String>, now: Duration, out: &mut Vec<Action>) {
        match &self.opts.strategy {
            StrategyPolicy::Best => {
                if let Some(best) = offered.first() {
                    self.send(None, format!("USE STRATEGY FOR {id} {best}"), now, out);
                }
            }
            StrategyPolicy::Named(name) if offered.contains(name) => {
                let text = format!("USE STRATEGY FOR {id} {name}");
                self.send(None, text, now, out);
            }
            StrategyPolicy::Named(name) => {
                self.any_failure = true;
                self.stop_with(Stop::NotOffered { id, wanted: name.clone(), offered });
                self.send(None, "STOP".to_owned(), now, out);
            }
            StrategyPolicy::Ask => {
                if self.asking.is_empty() {
                    out.push(Action::Ask { command: id, offered: offered.clone() });
                }
                self.asking.push((id, offered));
            }
        }
    }

    /// The operator's answer to an [`Action::Ask`]: a strategy's name, its number in the list (from 1), or
    /// nothing for the best. Anything else asks again.
    pub fn choose(&mut self, command: u64, answer: &str, now: Duration) -> Vec<Action> {
        let mut out = Vec::new();
        let Some(pos) = self.asking.iter().position(|(id, _)| *id == command) else { return out };
        let offered = self.asking[pos].1.clone();
        let answer = answer.trim();
        let chosen = if answer.is_empty() {
            offered.first().cloned()
        } else if let Some(name) = offered.iter().find(|s| s.as_str() == answer) {
            Some(name.clone())
        } else {
            answer.parse::<usize>().ok().and_then(|n| n.checked_sub(1)).and_then(|i| offered.get(i).cloned())
        };
        match chosen {
            Some(strategy) => {
                self.asking.remove(pos);
                self.send(None, format!("USE STRATEGY FOR {command} {strategy}"), now, &mut out);
                if let Some((next, offered)) = self.asking.first() {
                    out.push(Action::Ask { command: *next, offered: offered.clone() });
                }
            }
            None => out.push(Action::Ask { command, offered }),
        }
        out
    }

    /// The connection ended.
    pub fn on_closed(&mut self, reason: &str) {
        self.closed = true;
        if !self.all_sent_and_final() {
            self.stop_with(Stop::Closed { reason: reason.to_owned() });
        }
    }

    fn all_sent_and_final(&self) -> bool {
        self.next == self.lines.len() && self.tracker.all_final()
    }

    /// When [`Self::on_tick`] is next due: while commands are open and no question is waiting for the operator.
    pub fn next_deadline(&self) -> Option<Duration> {
        (!self.tracker.all_final() && self.asking.is_empty()).then(|| self.last_heard + self.opts.silence_limit)
    }

    /// Rule 5's silence.
    pub fn on_tick(&mut self, now: Duration) {
        if self.next_deadline().is_some_and(|d| now >= d) {
            let open = self.tracker.open().count();
            self.stop_with(Stop::Silent { waited: now.saturating_sub(self.last_heard), open });
        }
    }

    /// Nothing more will be sent or awaited.
    pub fn is_done(&self) -> bool {
        self.closed
            || matches!(self.stop, Some(Stop::Silent { .. }))
            || ((self.stop.is_some() || self.next == self.lines.len()) && self.tracker.all_final())
    }

    pub fn stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }

    pub fn outcome(&self) -> ScriptOutcome {
        match &self.stop {
            Some(Stop::Silent { .. } | Stop::Closed { .. }) => ScriptOutcome::Incomplete,
            _ if !self.tracker.all_final() => ScriptOutcome::Incomplete,
            _ if self.any_failure || self.stop.is_some() => ScriptOutcome::Failed,
            _ => ScriptOutcome::Completed,
        }
    }

    /// Every command sent, then every script line not sent, with outcomes and durations up to `now`.
    pub fn summary(&self, now: Duration) -> Summary {
        let mut rows: Vec<Row> = self
            .tracker
            .commands()
            .iter()
            .zip(&self.sent)
            .map(|(c, s)| Row {
                line: s.line.and_then(|l| self.lines[l].number),
                id: c.id,
                command: redact(&c.text).into_owned(),
                outcome: outcome_text(&c.state),
                duration: Some(s.ended.unwrap_or(now).saturating_sub(s.at)),
            })
            .collect();
        rows.extend(self.lines[self.next..].iter().map(|l| Row {
            line: l.number,
            id: None,
            command: redact(&l.text).into_owned(),
            outcome: "not sent".to_owned(),
            duration: None,
        }));
        Summary { rows }
    }
}

fn outcome_text(state: &CommandState) -> String {
    match state {
        CommandState::Failed { code, .. } => format!("KO {code}"),
        CommandState::Interrupted { by } => format!("INTERRUPTEDBY {by}"),
        CommandState::Completed(_) => "COMPLETED".to_owned(),
        open => format!("{} (open)", open.word()),
    }
}

/// One row of the summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Row {
    pub line: Option<usize>,
    pub id: Option<u64>,
    pub command: String,
    pub outcome: String,
    /// From sending to the final answer (or to the summary, for a command still open); `None`: not sent.
    pub duration: Option<Duration>,
}

/// The table printed at the end of a script.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Summary {
    pub rows: Vec<Row>,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dash = || "-".to_owned();
        let cells: Vec<[String; 5]> = self
            .rows
            .iter()
            .map(|r| {
                [
                    r.line.map_or_else(dash, |n| n.to_string()),
                    r.id.map_or_else(dash, |n| n.to_string()),
                    r.command.clone(),
                    r.outcome.clone(),
                    r.duration.map_or_else(dash, |d| format!("{:.1} s", d.as_secs_f64())),
                ]
            })
            .collect();
        let head = ["line", "id", "command", "outcome", "time"];
        let mut width = head.map(str::len);
        for row in &cells {
            for (w, c) in width.iter_mut().zip(row) {
                *w = (*w).max(c.chars().count());
            }
        }
        let [w0, w1, w2, w3, w4] = width;
        writeln!(f, "{:>w0$}  {:>w1$}  {:<w2$}  {:<w3$}  {:>w4$}", head[0], head[1], head[2], head[3], head[4])?;
        for [a, b, c, d, e] in &cells {
            writeln!(f, "{a:>w0$}  {b:>w1$}  {c:<w2$}  {d:<w3$}  {e:>w4$}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "script_tests.rs"]
mod tests;
