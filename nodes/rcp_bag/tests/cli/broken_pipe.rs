//! Every subcommand ends quietly when its reader goes away (`rcp_bag info BAG | head -1`): exit
//! status 0, no panic, no error report.
use crate::common::{chatter_bag, rcp_bag, run_into_closed_pipe};

/// Checks a command writes something on stdout when read, then that it ends quietly when not.
fn assert_quiet_on_closed_stdout(args: &[&str]) {
    let read = rcp_bag(args).output().expect("rcp_bag ran");
    assert!(read.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&read.stderr));
    assert!(!read.stdout.is_empty(), "{args:?} writes nothing on stdout: the closed pipe would test nothing");

    let closed = run_into_closed_pipe(rcp_bag(args), false);
    let stderr = String::from_utf8_lossy(&closed.stderr);
    assert!(closed.status.success(), "{args:?} into a closed pipe ended with {}: {stderr}", closed.status);
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    // Errors are reported as one `rcp_bag: error: ...` line (rcp_common::process::exit_code).
    assert!(!stderr.contains("error"), "{args:?} reported an error: {stderr}");
}

#[test]
fn info_into_a_closed_pipe_ends_quietly() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = chatter_bag(tmp.path(), 20);
    assert_quiet_on_closed_stdout(&["info", &bag.to_string_lossy()]);
}

#[test]
fn sessions_into_a_closed_pipe_end_quietly() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = chatter_bag(tmp.path(), 20);
    assert_quiet_on_closed_stdout(&["sessions", &bag.to_string_lossy()]);
    assert_quiet_on_closed_stdout(&["sessions", "--json", &bag.to_string_lossy()]);
}

#[test]
fn recover_into_a_closed_pipe_ends_quietly() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = chatter_bag(tmp.path(), 20);
    assert_quiet_on_closed_stdout(&["recover", &bag.to_string_lossy()]);
}

#[test]
fn dry_run_with_stdout_and_stderr_closed_ends_quietly() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = chatter_bag(tmp.path(), 20);
    let args = ["play", "--dry-run", "--rate", "100", &bag.to_string_lossy()];
    // Progress and the final count go to stderr; with stderr closed too, nothing may panic.
    let closed = run_into_closed_pipe(rcp_bag(&args), true);
    assert!(closed.status.success(), "{args:?} with closed outputs ended with {}", closed.status);
}

#[test]
fn a_real_error_still_fails_into_a_closed_pipe() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let missing = tmp.path().join("no_such_bag");
    // Only a closed pipe is forgiven: a missing bag is still an error, with its report.
    let out = run_into_closed_pipe(rcp_bag(&["info", &missing.to_string_lossy()]), false);
    assert!(!out.status.success(), "info of a missing bag succeeded");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("rcp_bag: error:") && stderr.contains("no_such_bag"), "no error report: {stderr}");
}
