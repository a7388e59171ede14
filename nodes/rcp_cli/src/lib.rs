//! `rcp`, the operator's terminal client for the Robot Command Protocol: the alternative to telnet, with line
//! editing, history, Tab completion, `help` from the protocol's grammar table, replies coloured by OK/KO and
//! notifications printed above the line being typed; when its input is not a terminal, a batch mode that sends
//! the input's lines and prints every reply until each command has its final one; and `--script`, which runs a
//! mission script line by line ([`script`]: each motion waited for, the first KO stops it, strategy requests
//! answered, a summary table at the end).
//!
//! Nothing `rcp` writes down holds a secret: history entries and echoed lines go through [`secret::redact`].
//!
//! [`run`] is the whole client; [`track::CommandTracker`] (which reply answers which line, and each command's
//! state) is shared with the web HMI.

pub mod batch;
pub mod complete;
pub mod conn;
pub mod help;
pub mod interactive;
pub mod resume;
pub mod script;
pub mod script_shell;
pub mod secret;
pub mod style;
pub mod track;

use std::io::IsTerminal;
use std::sync::mpsc;
use std::time::Duration;

/// The relay's delayed port: the operator feels the link by default.
pub const DEFAULT_ADDR: &str = "127.0.0.1:4748";
/// The gateway's own port (`--direct`).
pub const DIRECT_ADDR: &str = "127.0.0.1:4747";
/// With `--tls`: the relay's delayed TLS port...
pub const DEFAULT_TLS_ADDR: &str = "127.0.0.1:4750";
/// ...and the gateway's own TLS port.
pub const DIRECT_TLS_ADDR: &str = "127.0.0.1:4749";

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Conn(#[from] conn::ConnError),
    #[error(transparent)]
    Secret(#[from] secret::SecretError),
    #[error("terminal: {reason}")]
    Terminal { reason: String },
    #[error("reading the script {name}: {source}")]
    ScriptRead {
        name: String,
        #[source]
        source: std::io::Error,
    },
    #[error("script {name}, {source}")]
    Script {
        name: String,
        #[source]
        source: script::ScriptError,
    },
    #[error("--strategy ask needs a terminal to ask on (/dev/tty: {source}); give --strategy best or a strategy's name")]
    NoTerminal {
        #[source]
        source: std::io::Error,
    },
    #[error("writing the output: {source}")]
    Output {
        #[source]
        source: std::io::Error,
    },
}

/// Interactive console, batch run, or chosen by whether stdin is a terminal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Auto,
    Interactive,
    Batch,
}

/// Everything the client needs.
#[derive(Debug, Clone)]
pub struct Config {
    pub addr: String,
    pub connect_timeout: Duration,
    /// `--tls`: how to speak TLS to the gateway (or the relay's delayed TLS port).
    pub tls: Option<conn::TlsOptions>,
    /// Sent as `CONNECT <profile> [<secret>]` first, when given.
    pub profile: Option<String>,
    pub secret: Option<String>,
    /// Sent `CONTROL BEGIN` after connecting.
    pub control: bool,
    pub mode: Mode,
    /// `None`: colour when stdout is a terminal and `NO_COLOR` is unset.
    pub colour: Option<bool>,
    pub batch: batch::BatchOptions,
    /// `--script`: run it instead of the console or the batch.
    pub script: Option<script_shell::ScriptConfig>,
    pub history: Option<std::path::PathBuf>,
}

/// How a run ended, for the exit status.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The operator left, or a batch finished with every command answered.
    Done { any_ko: bool },
    /// A batch ended with commands still open (wait over, or connection closed).
    Incomplete { open: usize, closed: Option<String> },
    /// The connection ended before the batch's input did (refused by TLS, closed by the gateway): lines were
    /// never sent.
    Cut { reason: String },
    /// How a script ended (its summary and any stop already printed).
    Script(script::ScriptOutcome),
}

impl Config {
    fn first_lines(&self) -> Vec<String> {
        let mut lines = vec![];
        if let Some(p) = &self.profile {
            lines.push(match &self.secret {
                Some(s) => format!("CONNECT {p} {s}"),
                None => format!("CONNECT {p}"),
            });
            if self.control {
                lines.push("CONTROL BEGIN".into());
            }
        }
        lines
    }
}

/// Connects and runs the console, the batch or the script.
pub fn run(config: Config) -> Result<Outcome, CliError> {
    let colour = config.colour.unwrap_or_else(|| std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none());
    if let Some(sc) = &config.script {
        // Read and checked, and the terminal found, before connecting: a typo or a missing terminal moves nothing.
        let mut lines: Vec<script::ScriptLine> = config.first_lines().iter().map(|l| script::ScriptLine::preamble(l)).collect();
        lines.extend(sc.source.read()?);
        let terminal = match sc.options.strategy {
            script::StrategyPolicy::Ask => Some(script_shell::Terminal::open()?),
            _ => None,
        };
        let outcome = script_shell::run(&config.addr, config.connect_timeout, config.tls.as_ref(), lines, sc.options.clone(), terminal.as_ref(), colour)?;
        return Ok(Outcome::Script(outcome));
    }
    let interactive = match config.mode {
        Mode::Interactive => true,
        Mode::Batch => false,
        Mode::Auto => std::io::stdin().is_terminal(),
    };
    if interactive {
        let (tx, rx) = mpsc::channel::<conn::ServerEvent>();
        let c = conn::Connection::open_with(&config.addr, config.connect_timeout, config.tls.as_ref(), tx.clone())?;
        eprintln!("connected to {}", c.peer);
        let target = resume::Target { addr: config.addr.clone(), timeout: config.connect_timeout, tls: config.tls.clone() };
        interactive::run(c, target, tx, rx, &config.first_lines(), colour, config.history.clone())?;
        return Ok(Outcome::Done { any_ko: false });
    }
    let (tx, rx) = mpsc::channel::<batch::BatchEvent>();
    let mut c = conn::Connection::open_with(&config.addr, config.connect_timeout, config.tls.as_ref(), tx.clone())?;
    batch::spawn_input(std::io::BufReader::new(std::io::stdin()), tx);
    let opts = batch::BatchOptions { colour, ..config.batch.clone() };
    let mut out = std::io::stdout().lock();
    let o = batch::run(&mut c, &rx, &config.first_lines(), &mut out, &opts)?;
    c.close();
    Ok(match o.closed {
        Some(reason) if !o.input_ended => Outcome::Cut { reason },
        closed if !o.all_final => Outcome::Incomplete { open: o.tracker_open, closed },
        _ => Outcome::Done { any_ko: o.any_ko },
    })
}
