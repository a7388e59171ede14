//! The process around a node: how it ends when its supervisor dies, and how an expected error is reported.
//!
//! A node started by `rcp_launch` must never outlive it: a supervisor killed with `kill -9` cannot stop its
//! children, and orphaned nodes would keep the robot's ports (4747, 4748, 8047) and DDS endpoints. The launcher
//! puts its pid in [`SUPERVISOR_PID_VAR`]; [`end_with_supervisor`] then asks the kernel for a SIGTERM when the
//! parent dies (`PR_SET_PDEATHSIG`), so the node's own clean shutdown runs (the recorder closes its bag), and
//! a watchdog thread ends the process outright [`ORPHAN_GRACE`] after the parent is gone, in case that shutdown
//! hangs or the signal was lost.

use std::process::ExitCode;
use std::time::Duration;

/// The environment variable through which `rcp_launch` tells its children its pid.
pub const SUPERVISOR_PID_VAR: &str = "RCP_SUPERVISOR_PID";
/// How long an orphaned node is given for its clean shutdown before it is ended.
pub const ORPHAN_GRACE: Duration = Duration::from_millis(1500);
/// How often the watchdog looks at the parent.
const WATCH_PERIOD: Duration = Duration::from_millis(100);

/// When started by a supervisor (see the module doc), ends this process soon after the supervisor does. Without
/// [`SUPERVISOR_PID_VAR`] (a node started by hand) it does nothing.
pub fn end_with_supervisor() {
    let Some(supervisor) = std::env::var(SUPERVISOR_PID_VAR).ok().and_then(|v| v.parse::<i32>().ok()) else {
        return;
    };
    let supervisor = nix::unistd::Pid::from_raw(supervisor);
    if let Err(e) = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM) {
        tracing::warn!(error = %e, "cannot ask for a signal at the supervisor's death; the watchdog alone will end the node");
    }
    // The supervisor may have died before the request above took effect: then the parent is already another.
    let spawned = std::thread::Builder::new().name("supervisor-watch".into()).spawn(move || loop {
        if nix::unistd::getppid() != supervisor {
            tracing::error!(supervisor = supervisor.as_raw(), "the supervisor is gone; ending");
            let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGTERM);
            std::thread::sleep(ORPHAN_GRACE);
            std::process::exit(3);
        }
        std::thread::sleep(WATCH_PERIOD);
    });
    if let Err(e) = spawned {
        tracing::warn!(error = %e, "cannot start the supervisor watchdog");
    }
}

/// The error and its causes on one line: `cannot listen on 127.0.0.1:4747: Address in use (os error 98)`.
pub fn one_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        // `#[error("...: {0}")]` wrappers already print their source; do not say it twice.
        if !text.ends_with(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    text
}

/// A binary's exit: success, or one line on stderr naming what failed and exit status 1. Never a backtrace for
/// an expected error, whatever `RUST_BACKTRACE` says (panics keep theirs).
pub fn exit_code<E>(result: Result<(), E>) -> ExitCode
where
    E: AsRef<dyn std::error::Error + Send + Sync + 'static>,
{
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let program = std::env::args().next().map(|p| {
                std::path::Path::new(&p).file_name().map_or(p.clone(), |f| f.to_string_lossy().into_owned())
            });
            let hint = hint(e.as_ref()).map(|h| format!(" ({h})")).unwrap_or_default();
            eprintln!("{}: error: {}{hint}", program.as_deref().unwrap_or("rcp"), one_line(e.as_ref()));
            ExitCode::FAILURE
        }
    }
}

/// What to do about an error whose cause is a common operating-system refusal, if it is one.
pub fn hint(error: &(dyn std::error::Error + 'static)) -> Option<&'static str> {
    use std::io::ErrorKind;
    let mut cause = Some(error);
    while let Some(e) = cause {
        if let Some(io) = e.downcast_ref::<std::io::Error>() {
            return match io.kind() {
                ErrorKind::AddrInUse => {
                    Some("another process holds that port: stop it (is an earlier rcp_launch still running?) or choose another address")
                }
                ErrorKind::AddrNotAvailable => Some("that address is not one of this machine's: check the listen address"),
                ErrorKind::PermissionDenied => Some("permission denied: check the file's or the port's permissions"),
                ErrorKind::NotFound => Some("check the path"),
                _ => None,
            };
        }
        cause = e.source();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot listen on 127.0.0.1:4747")]
    struct Bind {
        #[source]
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("starting the gateway: {0}")]
    struct Repeats(#[source] Bind);

    #[test]
    fn causes_are_joined_on_one_line_and_said_once() {
        let bind = Bind { source: std::io::Error::new(std::io::ErrorKind::AddrInUse, "Address in use") };
        assert_eq!(one_line(&bind), "cannot listen on 127.0.0.1:4747: Address in use");
        let wrapped = Repeats(Bind { source: std::io::Error::new(std::io::ErrorKind::AddrInUse, "Address in use") });
        assert_eq!(one_line(&wrapped), "starting the gateway: cannot listen on 127.0.0.1:4747: Address in use");
    }

    #[test]
    fn a_port_in_use_says_what_to_do() {
        let wrapped = Repeats(Bind { source: std::io::Error::new(std::io::ErrorKind::AddrInUse, "Address in use") });
        assert!(hint(&wrapped).is_some_and(|h| h.contains("another process holds that port")));
        let other = Bind { source: std::io::Error::other("boom") };
        assert_eq!(hint(&other), None);
    }
}
