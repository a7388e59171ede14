//! The edge of `rcp --script`: reads the script, connects, runs [`script::ScriptRunner`] over the connection, prints every
//! line sent (`> ...`) and received, asks the operator on the terminal when the strategy policy is `ask`, and
//! prints the summary table (stderr) at the end.

use std::collections::VecDeque;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Instant;

use crate::conn::{Connection, ServerEvent};
use crate::resume::{self, Resume};
use crate::script::{self, Action, ScriptLine, ScriptOptions, ScriptOutcome, ScriptRunner};
use crate::secret::redact;
use crate::{style, CliError};

/// Where the script comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScriptSource {
    File(PathBuf),
    /// `--script -`: read to its end before the first line is sent.
    Stdin,
}

impl ScriptSource {
    pub fn from_arg(arg: &str) -> Self {
        if arg == "-" {
            ScriptSource::Stdin
        } else {
            ScriptSource::File(PathBuf::from(arg))
        }
    }

    fn name(&self) -> String {
        match self {
            ScriptSource::File(p) => p.display().to_string(),
            ScriptSource::Stdin => "stdin".to_owned(),
        }
    }

    /// The script's lines, checked.
    pub fn read(&self) -> Result<Vec<ScriptLine>, CliError> {
        let text = match self {
            ScriptSource::File(p) => std::fs::read_to_string(p),
            ScriptSource::Stdin => std::io::read_to_string(std::io::stdin()),
        }
        .map_err(|source| CliError::ScriptRead { name: self.name(), source })?;
        script::read_script(&text).map_err(|source| CliError::Script { name: self.name(), source })
    }
}

#[derive(Debug, Clone)]
pub struct ScriptConfig {
    pub source: ScriptSource,
    pub options: ScriptOptions,
}

/// What the loop waits on.
#[derive(Debug)]
pub enum ScriptEvent {
    Server(ServerEvent),
    /// The operator's answer to a strategy question (`None`: the terminal ended).
    Choice { command: u64, answer: Option<String> },
}

impl From<ServerEvent> for ScriptEvent {
    fn from(e: ServerEvent) -> Self {
        ScriptEvent::Server(e)
    }
}

/// The terminal for `--strategy ask`, opened before connecting so a missing one is said at once.
#[derive(Debug)]
pub struct Terminal {
    tty: std::fs::File,
}

impl Terminal {
    pub fn open() -> Result<Self, CliError> {
        let tty = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open("/dev/tty")
            .map_err(|source| CliError::NoTerminal { source })?;
        Ok(Terminal { tty })
    }

    /// Asks, and reads the answer on its own thread so gateway lines keep printing meanwhile.
    fn ask(&self, command: u64, offered: &[String], events: &mpsc::Sender<ScriptEvent>) -> Result<(), CliError> {
        let list: Vec<String> = offered.iter().enumerate().map(|(i, s)| format!("{} {s}", i + 1)).collect();
        let best = offered.first().map(String::as_str).unwrap_or("");
        let mut out = &self.tty;
        write!(out, "GRAB {command} asks for a strategy: {} (best first); name or number, Enter for {best}: ", list.join(", "))
            .and_then(|()| out.flush())
            .map_err(|source| CliError::Output { source })?;
        let tty = self.tty.try_clone().map_err(|source| CliError::NoTerminal { source })?;
        let events = events.clone();
        std::thread::Builder::new()
            .name("rcp-choice".into())
            .spawn(move || {
                let mut line = String::new();
                let answer = match std::io::BufReader::new(tty).read_line(&mut line) {
                    Ok(0) | Err(_) => None,
                    Ok(_) => Some(line),
                };
                let _ = events.send(ScriptEvent::Choice { command, answer });
            })
            .map(|_| ())
            .map_err(|e| CliError::Terminal { reason: e.to_string() })
    }
}

/// The tag of the resume line: not one of the tracker's (`_<n>`), so no script line has it.
const RESUME_TAG: &str = "resume";

/// Connects to `addr`, runs the script to its end and returns how it ended. The transcript goes to stdout, the
/// summary and the reason of a stop to stderr. A connection that drops is replaced and the session resumed
/// ([`resume`]); the script stops as on any lost connection when that fails.
pub fn run(
    addr: &str,
    connect_timeout: std::time::Duration,
    tls: Option<&crate::conn::TlsOptions>,
    lines: Vec<ScriptLine>,
    opts: ScriptOptions,
    terminal: Option<&Terminal>,
    colour: bool,
) -> Result<ScriptOutcome, CliError> {
    let (events_tx, events) = mpsc::channel::<ScriptEvent>();
    let mut conn = Connection::open_with(addr, connect_timeout, tls, events_tx.clone())?;
    // A dropped connection is replaced and the session resumed; the resume line carries a tag of its own, which
    // no script line has, so the runner's tracker leaves its answer alone.
    let target = resume::Target { addr: addr.to_owned(), timeout: connect_timeout, tls: tls.cloned() };
    let mut session = Resume::new();
    let mut resuming = false;
    let mut out = std::io::stdout().lock();
    let t0 = Instant::now();
    let mut runner = ScriptRunner::new(lines, opts, t0.elapsed());
    let mut actions: VecDeque<Action> = runner.start(t0.elapsed()).into();
    loop {
        while let Some(action) = actions.pop_front() {
            match action {
                Action::Send(line) => {
                    session.sent(&line);
                    conn.send_line(&line)?;
                    writeln!(out, "{}", style::render(&format!("> {}", redact(&crate::track::shown(&line))), colour)).map_err(|source| CliError::Output { source })?;
                }
                Action::Ask { command, offered } => match terminal {
                    Some(t) => t.ask(command, &offered, &events_tx)?,
                    // Only the `ask` policy asks, and it opened the terminal before connecting; take the best.
                    None => actions.extend(runner.choose(command, "", t0.elapsed())),
                },
            }
        }
        let _ = out.flush();
        if runner.is_done() {
            break;
        }
        let event = match runner.next_deadline() {
            Some(deadline) => match events.recv_timeout(deadline.saturating_sub(t0.elapsed())) {
                Ok(ev) => ev,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    runner.on_tick(t0.elapsed());
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            },
            None => match events.recv() {
                Ok(ev) => ev,
                Err(_) => break,
            },
        };
        match event {
            ScriptEvent::Server(ServerEvent::Line(line)) => {
                let shown = rcp_protocol::redact::redact_token(&crate::track::shown(&line)).into_owned();
                writeln!(out, "{}", style::render(&style::sanitise(&shown), colour)).map_err(|source| CliError::Output { source })?;
                session.received(&line);
                let (body, tag) = rcp_protocol::split_reply_tag(&line);
                if resuming && tag == Some(RESUME_TAG) {
                    resuming = false;
                    if body.starts_with("KO ") {
                        runner.on_closed(&format!("the session could not be resumed: {body}"));
                    }
                    continue;
                }
                actions.extend(runner.on_line(&line, t0.elapsed()));
            }
            ScriptEvent::Server(ServerEvent::Overlong) => {
                writeln!(out, "(a gateway line over {} bytes was dropped)", crate::conn::MAX_SERVER_LINE_BYTES)
                    .map_err(|source| CliError::Output { source })?;
            }
            ScriptEvent::Server(ServerEvent::Closed(reason)) => {
                let why = reason.unwrap_or_else(|| "closed by the gateway".into());
                let resumed = match session.line().filter(|_| !runner.is_done()) {
                    Some(line) => {
                        writeln!(out, "{}", style::render(&format!("KO connection ended: {why}; resuming the session"), colour))
                            .map_err(|source| CliError::Output { source })?;
                        let mut say = |text: String| {
                            let _ = writeln!(out, "{text}");
                        };
                        resume::reconnect(&target, &format!("{line} #{RESUME_TAG}"), &events_tx, || false, &mut say)
                    }
                    None => None,
                };
                match resumed {
                    Some(c) => {
                        conn = c;
                        resuming = true;
                    }
                    None => runner.on_closed(&why),
                }
            }
            ScriptEvent::Choice { command, answer } => {
                actions.extend(runner.choose(command, answer.as_deref().unwrap_or(""), t0.elapsed()));
            }
        }
    }
    let _ = out.flush();
    conn.close();
    let mut err = std::io::stderr().lock();
    write!(err, "\n{}", runner.summary(t0.elapsed())).map_err(|source| CliError::Output { source })?;
    if let Some(stop) = runner.stop() {
        writeln!(err, "rcp: {stop}").map_err(|source| CliError::Output { source })?;
    }
    Ok(runner.outcome())
}
