//! Binary entry point of `rcp_bag`: parses arguments and calls [`rcp_bag::run`].
use std::io::IsTerminal as _;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::Context as _;
use clap::Parser;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour only on a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::stderr().is_terminal())
        // Its own report of a failed log write goes through `eprintln!`, which panics on a closed stderr.
        .log_internal_errors(false)
        // The nodes' filter: the DDS stack (chatty at info while `play` runs) only when it errs, unless named.
        .with_env_filter(rcp_common::logging::filter_for(std::env::var("RUST_LOG").ok().as_deref()))
        .init();
    rcp_common::process::exit_code(run_main())
}

fn run_main() -> anyhow::Result<()> {
    let cli = rcp_bag::Cli::parse();
    match register_signals().and_then(|stop| rcp_bag::run(cli, stop, &mut std::io::stdout().lock())) {
        // `rcp_bag info BAG | head -1`: the reader took what it wanted and left, which is no failure
        // (as ripgrep and friends treat it).
        Err(e) if rcp_bag::is_broken_pipe(&e) => Ok(()),
        result => result,
    }
}

/// SIGINT and SIGTERM set the flag that ends playback.
fn register_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handlers")?;
    }
    Ok(stop)
}
