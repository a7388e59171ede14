//! Binary entry point of `rcp`: parses arguments and calls [`rcp_cli::run`].

use std::io::IsTerminal as _;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use rcp_cli::script::{ScriptOptions, ScriptOutcome, StrategyPolicy};
use rcp_cli::script_shell::{ScriptConfig, ScriptSource};
use rcp_cli::{batch::BatchOptions, Config, Mode, Outcome, DEFAULT_ADDR, DEFAULT_TLS_ADDR, DIRECT_ADDR, DIRECT_TLS_ADDR};

/// Terminal client for the robot's RCP gateway. Interactive on a terminal (history, Tab completion of keywords,
/// object ids and strategies, `help` and `help <COMMAND>`, coloured replies, notifications above the input line);
/// with piped input it sends each line and prints the replies until every command has its final one; with
/// --script it runs a mission script: each line waits for the one before it to end (a motion's COMPLETED or KO)
/// unless that line ends with " &", the first KO stops it, and a summary table ends it.
///
/// Exit status: 0 done, 1 could not connect or run (or the script does not parse), 2 commands still open at the
/// end (the wait ran out, the connection ended, or ended before the input did), 3 a KO with --fail-on-ko, or in a script a KO, a command
/// interrupted by another session, or a strategy not offered.
#[derive(Debug, Parser)]
#[command(name = "rcp", version, about)]
struct Args {
    /// Gateway address host:port. Default: the delayed port through the space link (127.0.0.1:4748; with --tls
    /// the relay's delayed TLS port, 127.0.0.1:4750).
    addr: Option<String>,
    /// Talk to the gateway's own port (127.0.0.1:4747; with --tls 127.0.0.1:4749), without the link delay.
    #[arg(long, conflicts_with = "addr")]
    direct: bool,
    /// Speak TLS, checking the gateway's certificate against --ca.
    #[arg(long, requires = "ca")]
    tls: bool,
    /// The CA that signed the gateway's certificate (PEM).
    #[arg(long, value_name = "FILE", requires = "tls")]
    ca: Option<std::path::PathBuf>,
    /// This operator's certificate (PEM), for a gateway that asks for one; with a certificate the gateway maps to
    /// a profile, CONNECT needs no secret.
    #[arg(long, value_name = "FILE", requires_all = ["tls", "key"])]
    cert: Option<std::path::PathBuf>,
    /// The private key of --cert (PEM).
    #[arg(long, value_name = "FILE", requires = "cert")]
    key: Option<std::path::PathBuf>,
    /// The name the gateway's certificate must carry. Default: the host of the address.
    #[arg(long, value_name = "NAME", requires = "tls")]
    tls_name: Option<String>,
    /// Send CONNECT <PROFILE> [<SECRET>] first. The secret comes from --secret-file, else from a prompt
    /// when stdin is a terminal (Enter: none), else from --secret.
    #[arg(long)]
    profile: Option<String>,
    /// The profile's secret, on the command line: for scripts only, since every user of this machine can read
    /// a command line (ps, /proc). Prefer --secret-file, or the prompt.
    #[arg(long, requires = "profile", conflicts_with = "secret_file")]
    secret: Option<String>,
    /// Read the profile's secret from the first line of FILE (blanks around it trimmed).
    #[arg(long, value_name = "FILE", requires = "profile")]
    secret_file: Option<std::path::PathBuf>,
    /// Send CONTROL BEGIN after CONNECT.
    #[arg(long, requires = "profile")]
    control: bool,
    /// Batch mode even on a terminal.
    #[arg(long, conflicts_with = "interactive")]
    batch: bool,
    /// Interactive mode even without a terminal.
    #[arg(long)]
    interactive: bool,
    /// Run the RCP script FILE ("-": read stdin to its end first): one command a line, "#" comments and blank lines
    /// skipped, every line checked before the first is sent. Each line is sent once the one before it has its
    /// final answer, unless that one ends with " &"; the first KO stops the script (see --keep-going). Every line
    /// sent and received is printed; the summary table (line, id, command, outcome, time) goes to stderr.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["batch", "interactive"])]
    script: Option<String>,
    /// Script: go on after a KO (the exit status still says a command failed).
    #[arg(long, requires = "script")]
    keep_going: bool,
    /// Script: how to answer the robot's SELECT STRATEGY: "best" (the first offered; the default), "ask" (on the
    /// terminal, even with the script on stdin), or a strategy's name (a GRAB not offered it is sent STOP, and
    /// the script stops).
    #[arg(long, value_name = "best|ask|NAME", requires = "script")]
    strategy: Option<String>,
    /// Batch: seconds to wait after the input ends for the open commands' final replies. Script: the longest the
    /// gateway may stay silent while a command is open (raise it for long motions over a slow link).
    #[arg(long, default_value_t = 120.0)]
    wait_s: f64,
    /// Batch: answer SELECT STRATEGY with the best strategy offered.
    #[arg(long)]
    auto_strategy: bool,
    /// Batch: print each line sent, prefixed "> ".
    #[arg(long)]
    echo: bool,
    /// Batch: exit 3 when any command was answered KO.
    #[arg(long)]
    fail_on_ko: bool,
    /// Colour: auto (terminal and no NO_COLOR), always, never.
    #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
    colour: String,
    /// Seconds to wait for the TCP connection.
    #[arg(long, default_value_t = 5.0)]
    connect_timeout_s: f64,
    /// History file (interactive). Default: ~/.rcp_history.
    #[arg(long)]
    history: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    match run_main(Args::parse()) {
        Ok(code) => code,
        // One line, whatever RUST_BACKTRACE says: every error of the client already names its cause.
        Err(e) => {
            eprintln!("rcp: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The exit status of a finished run (see the `Args` doc).
fn run_main(args: Args) -> Result<ExitCode, rcp_cli::CliError> {
    let addr = match (&args.addr, args.direct, args.tls) {
        (Some(addr), _, _) => addr.clone(),
        (None, true, false) => DIRECT_ADDR.to_owned(),
        (None, true, true) => DIRECT_TLS_ADDR.to_owned(),
        (None, false, false) => DEFAULT_ADDR.to_owned(),
        (None, false, true) => DEFAULT_TLS_ADDR.to_owned(),
    };
    let tls = args.ca.clone().filter(|_| args.tls).map(|ca| rcp_cli::conn::TlsOptions {
        files: rcp_tls::ClientFiles { ca, cert: args.cert.clone(), key: args.key.clone() },
        server_name: args.tls_name.clone(),
    });
    let seconds = |s: f64| Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::MAX);
    let secret = match (&args.secret, &args.secret_file, &args.profile) {
        (Some(s), _, _) => Some(s.clone()),
        (None, Some(file), _) => Some(rcp_cli::secret::read_secret_file(file)?),
        // Asked before connecting: a prompt that shows while gateway lines print would be lost among them.
        (None, None, Some(profile)) if std::io::stdin().is_terminal() => rcp_cli::secret::prompt_secret(profile)?,
        _ => None,
    };
    let config = Config {
        addr,
        connect_timeout: seconds(args.connect_timeout_s),
        tls,
        profile: args.profile,
        secret,
        control: args.control,
        mode: if args.batch { Mode::Batch } else if args.interactive { Mode::Interactive } else { Mode::Auto },
        colour: match args.colour.as_str() {
            "always" => Some(true),
            "never" => Some(false),
            _ => None,
        },
        batch: BatchOptions { wait: seconds(args.wait_s), auto_strategy: args.auto_strategy, echo: args.echo, colour: false },
        script: args.script.as_deref().map(|s| ScriptConfig {
            source: ScriptSource::from_arg(s),
            options: ScriptOptions {
                strategy: args.strategy.as_deref().map_or(StrategyPolicy::Best, StrategyPolicy::from_arg),
                keep_going: args.keep_going,
                silence_limit: seconds(args.wait_s),
            },
        }),
        history: args.history.or_else(|| std::env::var_os("HOME").map(|h| std::path::Path::new(&h).join(".rcp_history"))),
    };
    Ok(match rcp_cli::run(config)? {
        Outcome::Done { any_ko } if any_ko && args.fail_on_ko => ExitCode::from(3),
        Outcome::Done { .. } => ExitCode::SUCCESS,
        Outcome::Incomplete { open, closed } => {
            eprintln!("rcp: {open} command(s) without a final reply{}", closed.map(|c| format!(" ({c})")).unwrap_or_default());
            ExitCode::from(2)
        }
        Outcome::Cut { reason } => {
            eprintln!("rcp: the connection ended before the input did: {reason}");
            ExitCode::from(2)
        }
        Outcome::Script(ScriptOutcome::Completed) => ExitCode::SUCCESS,
        Outcome::Script(ScriptOutcome::Failed) => ExitCode::from(3),
        Outcome::Script(ScriptOutcome::Incomplete) => ExitCode::from(2),
    })
}
