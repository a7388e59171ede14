//! Batch mode, for scripts and tests: lines from the input go to the gateway, every gateway line goes to the
//! output, and the run ends when the input is over and every command sent has its final reply (or the wait is
//! up). Blank lines and lines starting with `#` are not sent, so a script can be commented.

use std::io::{BufRead, Write};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::conn::{Connection, ServerEvent};
use crate::style;
use crate::track::{CommandState, CommandTracker};
use crate::CliError;

/// How the batch run behaves.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// After the input ends, how long to wait for the open commands' final replies.
    pub wait: Duration,
    /// Answer `SELECT STRATEGY` with the first (best) strategy offered.
    pub auto_strategy: bool,
    /// Also print each line sent, prefixed `> `.
    pub echo: bool,
    pub colour: bool,
}

/// How the run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchOutcome {
    /// Every line sent had its final reply.
    pub all_final: bool,
    /// Some command was answered KO.
    pub any_ko: bool,
    /// The gateway closed the connection (or it broke) before the end.
    pub closed: Option<String>,
    pub tracker_open: usize,
    /// The input was read to its end: with `closed` and not this, lines were never sent.
    pub input_ended: bool,
}

/// Events of the batch loop.
#[derive(Debug)]
pub enum BatchEvent {
    Server(ServerEvent),
    Input(String),
    InputEnd,
}

impl From<ServerEvent> for BatchEvent {
    fn from(e: ServerEvent) -> Self {
        BatchEvent::Server(e)
    }
}

/// Reads `input` on its own thread into `events`.
pub fn spawn_input<R: BufRead + Send + 'static>(input: R, events: mpsc::Sender<BatchEvent>) {
    let _ = std::thread::Builder::new().name("rcp-input".into()).spawn(move || {
        for line in input.lines() {
            match line {
                Ok(l) => {
                    if events.send(BatchEvent::Input(l)).is_err() {
                        return;
                    }
                }
                Err(_) => break,
            }
        }
        let _ = events.send(BatchEvent::InputEnd);
    });
}

/// Runs until the input is over and every command is answered, the wait is up, or the connection ends.
pub fn run(conn: &mut Connection, events: &mpsc::Receiver<BatchEvent>, first_lines: &[String], out: &mut impl Write, opts: &BatchOptions) -> Result<BatchOutcome, CliError> {
    let mut tracker = CommandTracker::new();
    let mut any_ko = false;
    let mut input_over_at: Option<Instant> = None;
    let mut closed = None;
    let send = |conn: &mut Connection, tracker: &mut CommandTracker, out: &mut dyn Write, line: &str| -> Result<(), CliError> {
        let (_, wire) = tracker.tagged(line);
        conn.send_line(&wire)?;
        if opts.echo {
            writeln!(out, "> {}", crate::secret::redact(line)).map_err(|source| CliError::Output { source })?;
        }
        Ok(())
    };
    for l in first_lines {
        send(conn, &mut tracker, out, l)?;
    }
    loop {
        if let Some(t) = input_over_at {
            if tracker.all_final() || t.elapsed() >= opts.wait {
                break;
            }
        }
        let ev = match input_over_at {
            Some(t) => match events.recv_timeout(opts.wait.saturating_sub(t.elapsed())) {
                Ok(ev) => ev,
                Err(mpsc::RecvTimeoutError::Timeout) => continue,
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            },
            None => match events.recv() {
                Ok(ev) => ev,
                Err(_) => break,
            },
        };
        match ev {
            BatchEvent::Input(line) => {
                let line = line.trim_end_matches('\r');
                if line.trim().is_empty() || line.trim_start().starts_with('#') {
                    continue;
                }
                send(conn, &mut tracker, out, line)?;
            }
            BatchEvent::InputEnd => input_over_at = Some(Instant::now()),
            BatchEvent::Server(ServerEvent::Line(line)) => {
                writeln!(out, "{}", style::render(&style::sanitise(&crate::track::shown(&line)), opts.colour)).map_err(|source| CliError::Output { source })?;
                let _ = out.flush();
                if let Some(update) = tracker.received(&line) {
                    match update.state {
                        CommandState::Failed { .. } => any_ko = true,
                        CommandState::ChoosingStrategy(ref list) if opts.auto_strategy => {
                            if let Some(best) = list.first() {
                                send(conn, &mut tracker, out, &format!("USE STRATEGY FOR {} {best}", update.id))?;
                            }
                        }
                        _ => {}
                    }
                }
            }
            BatchEvent::Server(ServerEvent::Overlong) => {
                writeln!(out, "(a gateway line over {} bytes was dropped)", crate::conn::MAX_SERVER_LINE_BYTES).map_err(|source| CliError::Output { source })?;
            }
            BatchEvent::Server(ServerEvent::Closed(reason)) => {
                closed = Some(reason.unwrap_or_else(|| "closed by the gateway".into()));
                break;
            }
        }
    }
    let _ = out.flush();
    Ok(BatchOutcome {
        all_final: tracker.all_final(),
        any_ko,
        closed,
        tracker_open: tracker.open().count(),
        input_ended: input_over_at.is_some(),
    })
}
