//! Interactive mode: a line editor with history and Tab completion; gateway lines are printed above the input
//! line as they come, so a notification arriving while the operator types does not break what is being typed.
//! `help` is answered by the console itself, from the protocol's grammar table.
//!
//! When the connection drops after a CONNECT was answered, the console reconnects (waits of 0.5 s doubling to
//! 5 s, for as long as the gateway keeps dropped sessions, [`resume::RESUME_FOR`]) and resumes the session
//! ([`crate::resume`]): lines typed meanwhile are refused, not queued, since the operator decides what to send
//! once the session is back.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};

use rustyline::completion::{Completer, Pair};
use rustyline::error::ReadlineError;
use rustyline::highlight::Highlighter;
use rustyline::hint::Hinter;
use rustyline::history::FileHistory;
use rustyline::validate::Validator;
use rustyline::{CompletionType, Editor, ExternalPrinter, Helper};

use crate::complete::{self, Seen};
use crate::conn::{Connection, ServerEvent};
use crate::help::{self, ConsoleLine};
use crate::resume::{self, Resume, Target};
use crate::secret::redact;
use crate::style;
use crate::CliError;

pub const PROMPT: &str = "rcp> ";
/// How long the console waits for the greeting before it shows the prompt.
const GREETING_WAIT: std::time::Duration = std::time::Duration::from_millis(1500);
const HELP: &str = "Type RCP commands (CONNECT operator <secret>, CONTROL BEGIN, MOVE WALKING FORWARD 2 STEPS, ...); \
help: the commands; Tab: complete. Up/down: history (a CONNECT is kept there with its secret as ***). \
/quit or Ctrl-D: leave. Ctrl-C: clear the line.";

/// A gateway line as the console prints it: the resume token stands for the session, so it is not shown (the
/// console keeps it for the resume).
fn shown(line: &str) -> std::borrow::Cow<'_, str> {
    rcp_protocol::redact::redact_token(line)
}

/// The line editor's completion hook, over what the session heard (the printer thread feeds it).
#[derive(Debug)]
struct ConsoleHelper {
    seen: Arc<Mutex<Seen>>,
}

impl Completer for ConsoleHelper {
    type Candidate = Pair;

    fn complete(&self, line: &str, pos: usize, _ctx: &rustyline::Context<'_>) -> rustyline::Result<(usize, Vec<Pair>)> {
        let Ok(seen) = self.seen.lock() else { return Ok((pos, vec![])) };
        let (start, found) = complete::complete(line.get(..pos).unwrap_or(line), &seen);
        Ok((start, found.into_iter().map(|c| Pair { display: c.display, replacement: c.replacement }).collect()))
    }
}

impl Hinter for ConsoleHelper {
    type Hint = String;
}
impl Highlighter for ConsoleHelper {}
impl Validator for ConsoleHelper {}
impl Helper for ConsoleHelper {}

/// Runs the console until the operator leaves, or the connection ends with no session to resume (or its resume
/// fails for [`resume::RESUME_FOR`]). `events` is the connection's; `tx` feeds it, for the connections that replace it.
pub fn run(
    conn: Connection,
    target: Target,
    tx: mpsc::Sender<ServerEvent>,
    events: mpsc::Receiver<ServerEvent>,
    first_lines: &[String],
    colour: bool,
    history: Option<std::path::PathBuf>,
) -> Result<(), CliError> {
    let config = rustyline::Config::builder()
        .auto_add_history(false)
        .completion_type(CompletionType::List)
        .max_history_size(1000)
        .map_err(|e| CliError::Terminal { reason: e.to_string() })?
        .build();
    let mut rl: Editor<ConsoleHelper, FileHistory> = Editor::with_config(config).map_err(|e| CliError::Terminal { reason: e.to_string() })?;
    let seen = Arc::new(Mutex::new(Seen::new()));
    rl.set_helper(Some(ConsoleHelper { seen: seen.clone() }));
    let resume = Arc::new(Mutex::new(Resume::new()));
    let heard = resume.clone();
    let hear = move |line: &str| {
        if let Ok(mut s) = seen.lock() {
            s.observe(line);
        }
        if let Ok(mut r) = heard.lock() {
            r.received(line);
        }
    };
    if let Some(h) = &history {
        let _ = rl.load_history(h);
        forget_secrets(&mut rl);
    }
    // The greeting comes at once on connect: print it (and whatever came with it) before the line editor starts,
    // since a line handed to the external printer before the first prompt was seen to vanish now and then (the
    // prompt's first draw clears its row: see `print_line`).
    // Through a delayed link it may come later, and then goes through the printer like every other line.
    match events.recv_timeout(GREETING_WAIT) {
        Ok(ServerEvent::Line(line)) => {
            hear(&line);
            println!("{}", style::render(&style::sanitise(&shown(&line)), colour));
        }
        Ok(ServerEvent::Overlong) => println!("(a gateway line too long to show was dropped)"),
        Ok(ServerEvent::Closed(reason)) => {
            let why = reason.unwrap_or_else(|| "closed by the gateway".into());
            println!("{}", style::render(&format!("KO connection ended: {why}"), colour));
            return Ok(());
        }
        Err(_) => {}
    }
    let mut printer = rl.create_external_printer().map_err(|e| CliError::Terminal { reason: e.to_string() })?;
    let closed = Arc::new(AtomicBool::new(false));
    let closed_flag = closed.clone();
    let leaving = Arc::new(AtomicBool::new(false));
    let left = leaving.clone();
    // `None` while a dropped connection is being replaced.
    let conn = Arc::new(Mutex::new(Some(conn)));
    let reconnect = Reconnect { target, tx, conn: conn.clone(), resume: resume.clone() };
    std::thread::Builder::new()
        .name("rcp-printer".into())
        .spawn(move || {
            for ev in events {
                let text = match ev {
                    ServerEvent::Line(line) => {
                        hear(&line);
                        let mut text = style::render(&style::sanitise(&shown(&line)), colour);
                        if let Ok(rcp_protocol::ServerLine::SelectStrategy(s)) = rcp_protocol::decode_server_line(&line) {
                            if let Some(best) = s.strategies.first() {
                                text.push_str(&format!("\n  answer with: USE STRATEGY FOR {} {best}", s.command.0));
                            }
                        }
                        text
                    }
                    ServerEvent::Overlong => "(a gateway line too long to show was dropped)".to_owned(),
                    ServerEvent::Closed(reason) => {
                        if left.load(Ordering::SeqCst) {
                            return;
                        }
                        let why = reason.unwrap_or_else(|| "closed by the gateway".into());
                        let mut say = |text: String| {
                            let _ = print_line(&mut printer, style::render(&text, colour));
                        };
                        if reconnect.resume(&why, &left, &mut say) {
                            continue;
                        }
                        closed_flag.store(true, Ordering::SeqCst);
                        say(format!("KO connection ended: {why}; press Enter to leave"));
                        return;
                    }
                };
                if print_line(&mut printer, text).is_err() {
                    return;
                }
            }
        })
        .map_err(|e| CliError::Terminal { reason: e.to_string() })?;
    println!("{HELP}");
    let send = |line: &str| -> Result<(), CliError> {
        if let Ok(mut r) = resume.lock() {
            r.sent(line);
        }
        match conn.lock().ok().as_mut().and_then(|c| c.as_mut()) {
            Some(c) => c.send_line(line).map_err(CliError::from),
            None => {
                println!("{}", style::render(&format!("KO not connected (resuming the session): {} not sent", redact(line)), colour));
                Ok(())
            }
        }
    };
    for l in first_lines {
        send(l)?;
    }
    loop {
        if closed.load(Ordering::SeqCst) {
            break;
        }
        match rl.readline(PROMPT) {
            Ok(line) => {
                if closed.load(Ordering::SeqCst) {
                    break;
                }
                let line = line.trim_end();
                if line.trim().is_empty() {
                    continue;
                }
                match help::console_line(line) {
                    ConsoleLine::Quit => break,
                    ConsoleLine::Help(words) => {
                        let _ = rl.add_history_entry(line);
                        print!("{}", help::help(&words));
                        continue;
                    }
                    ConsoleLine::Send => {}
                }
                // The line goes out as typed; the history keeps it without its secret.
                let _ = rl.add_history_entry(redact(line).as_ref());
                if let Err(e) = send(line) {
                    // The connection just dropped: the printer reconnects, or says it ended.
                    println!("{}", style::render(&format!("KO {e}: {} not sent", redact(line)), colour));
                }
            }
            Err(ReadlineError::Interrupted) => continue,
            Err(ReadlineError::Eof) => break,
            Err(e) => return Err(CliError::Terminal { reason: e.to_string() }),
        }
    }
    if let Some(h) = &history {
        let _ = rl.save_history(h);
    }
    leaving.store(true, Ordering::SeqCst);
    if let Some(c) = conn.lock().ok().as_ref().and_then(|c| c.as_ref()) {
        c.close();
    }
    Ok(())
}

/// Prints one line above the prompt. The line ends with its newline here: while the editor is between two
/// prompts the printer writes straight to the terminal, and the next prompt starts by clearing its row, which
/// erased a line left without one (the editor adds the newline only to what it prints itself, during a prompt).
fn print_line(printer: &mut impl ExternalPrinter, mut text: String) -> rustyline::Result<()> {
    if !text.ends_with('\n') {
        text.push('\n');
    }
    printer.print(text)
}

/// Replaces a dropped connection and resumes the session on it.
struct Reconnect {
    target: Target,
    tx: mpsc::Sender<ServerEvent>,
    conn: Arc<Mutex<Option<Connection>>>,
    resume: Arc<Mutex<Resume>>,
}

impl Reconnect {
    /// After the connection ended (`why`): reconnects and sends the resume, unless there is no session to resume,
    /// the operator leaves, or [`resume::RESUME_FOR`] passes. True once the resume is sent (its answer comes as a
    /// line).
    fn resume(&self, why: &str, leaving: &AtomicBool, say: &mut impl FnMut(String)) -> bool {
        let Some(line) = self.resume.lock().ok().and_then(|r| r.line()) else { return false };
        if let Ok(mut c) = self.conn.lock() {
            *c = None;
        }
        say(format!("KO connection ended: {why}; resuming the session (lines typed meanwhile are not sent)"));
        let Some(c) = resume::reconnect(&self.target, &line, &self.tx, || leaving.load(Ordering::SeqCst), say) else { return false };
        if let Ok(mut slot) = self.conn.lock() {
            *slot = Some(c);
        }
        true
    }
}

/// Redacts the entries a history file brought in: one written before `rcp` redacted its entries may hold
/// CONNECT lines with their secrets, and it is saved again on leaving.
fn forget_secrets(rl: &mut Editor<ConsoleHelper, FileHistory>) {
    let entries: Vec<String> = rl.history().iter().cloned().collect();
    if entries.iter().all(|e| matches!(redact(e), std::borrow::Cow::Borrowed(_))) {
        return;
    }
    if rl.clear_history().is_ok() {
        for e in &entries {
            let _ = rl.add_history_entry(redact(e).as_ref());
        }
    }
}
