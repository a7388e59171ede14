//! The `rcp` binary against a small in-test TCP server that plays gateway lines: batch mode waits for every
//! command's final reply, answers strategy choices when asked, reports open commands, KOs and lost
//! connections in its exit status; `--script` waits for each motion unless its line ends with ` &`, stops at the
//! first KO, answers strategy requests by its policy and ends with a summary; and, in a real terminal (tmux),
//! notifications print above the line being typed without breaking it, history recalls earlier lines, `help`
//! answers from the grammar table without sending anything, Tab completes keywords, the object ids and
//! strategies heard, and a script asks the operator for a strategy.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_rcp");
const GREETING: &str = "OK RCP 1.0 rcp_gateway ready, session 1; CONNECT <profile> [<secret>], profiles observer, operator";

/// What the fake gateway does in answer to a line.
enum Step {
    Line(String),
    Pause(Duration),
    Close,
}

fn line(s: impl Into<String>) -> Step {
    Step::Line(s.into())
}

/// A gateway that numbers lines from `first_id` and answers each through `script(line, id)`. The lines it
/// received come out of the returned channel.
fn fake_gateway(first_id: u64, script: impl Fn(&str, u64) -> Vec<Step> + Send + 'static) -> (String, mpsc::Receiver<String>) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr").to_string();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let Ok((stream, _)) = listener.accept() else { return };
        serve(stream, first_id, &script, &tx);
    });
    (addr, rx)
}

/// Like the real gateway, the first answer to a line goes out before the next line is read, and what comes
/// after a pause (a motion running) does not hold up the answers to later lines.
fn serve(stream: TcpStream, first_id: u64, script: &dyn Fn(&str, u64) -> Vec<Step>, tx: &mpsc::Sender<String>) {
    let out = std::sync::Arc::new(std::sync::Mutex::new(stream.try_clone().expect("clone")));
    let write = |out: &std::sync::Mutex<TcpStream>, step: Step| -> bool {
        let Ok(mut o) = out.lock() else { return false };
        match step {
            Step::Line(s) => writeln!(o, "{s}").is_ok(),
            Step::Pause(d) => {
                drop(o);
                std::thread::sleep(d);
                true
            }
            Step::Close => {
                let _ = o.shutdown(std::net::Shutdown::Both);
                false
            }
        }
    };
    if !write(&out, line(GREETING)) {
        return;
    }
    for (l, id) in BufReader::new(stream).lines().zip(first_id..) {
        let Ok(l) = l else { return };
        // As the gateway does: a client tag is no part of the command, and every line about it repeats it.
        let (l, tag) = rcp_protocol::split_reply_tag(&l);
        let l = l.to_owned();
        let _ = tx.send(l.clone());
        let with_tag = |step: Step| match (step, tag) {
            (Step::Line(text), Some(tag)) => Step::Line(format!("{text} #{tag}")),
            (step, _) => step,
        };
        let mut steps = script(&l, id).into_iter().map(with_tag);
        let mut later = vec![];
        for step in steps.by_ref() {
            if matches!(step, Step::Pause(_)) {
                later.push(step);
                break;
            }
            if !write(&out, step) {
                return;
            }
        }
        later.extend(steps);
        if !later.is_empty() {
            let out = out.clone();
            std::thread::spawn(move || {
                for step in later {
                    if !write(&out, step) {
                        return;
                    }
                }
            });
        }
    }
}

/// The ordinary robot: immediate commands complete, motions go QUEUED, STARTED, COMPLETED a little later.
fn robot(l: &str, id: u64) -> Vec<Step> {
    let u = l.to_ascii_uppercase();
    if u.starts_with("MOVE") {
        vec![
            line(format!("OK COMMAND {id} QUEUED")),
            Step::Pause(Duration::from_millis(200)),
            line(format!("OK COMMAND {id} STARTED")),
            line(format!("NOTIFY PROGRESS {id} 0.50 step 1 of 2")),
            Step::Pause(Duration::from_millis(200)),
            line(format!("OK COMMAND {id} COMPLETED")),
        ]
    } else if u.starts_with("QUERY POSITION") {
        vec![line(format!("OK COMMAND {id} COMPLETED POSITION 1.000 0.000 0.900"))]
    } else if u.starts_with("CONNECT") || u.starts_with("CONTROL") {
        vec![line(format!("OK COMMAND {id} COMPLETED"))]
    } else {
        vec![line(format!("KO COMMAND {id} UNKNOWN_COMMAND {l} is no command"))]
    }
}

fn run_batch(addr: &str, extra: &[&str], input: &str) -> (i32, String, String) {
    let mut child = Command::new(BIN)
        .arg(addr)
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rcp starts");
    // rcp may end before reading its input (a refused connection): a closed pipe is no test failure.
    match child.stdin.take().expect("stdin").write_all(input.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => panic!("input not written: {e}"),
        _ => {}
    }
    let out = wait_output(child, Duration::from_secs(20));
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn wait_output(child: std::process::Child, limit: Duration) -> std::process::Output {
    let id = child.id();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(limit) {
        Ok(out) => out.expect("rcp output"),
        Err(_) => {
            let _ = Command::new("kill").arg(id.to_string()).status();
            panic!("rcp did not finish within {limit:?}");
        }
    }
}

fn received(rx: &mpsc::Receiver<String>) -> Vec<String> {
    rx.try_iter().collect()
}

#[test]
fn batch_sends_the_script_and_waits_for_every_final_reply() {
    let (addr, rx) = fake_gateway(5, robot);
    let script = "# a comment is not sent\nCONNECT operator hoap3\n\nMOVE WALKING FORWARD 2 STEPS\nQUERY POSITION\n";
    let (code, out, err) = run_batch(&addr, &[], script);
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines,
        vec![
            GREETING,
            "OK COMMAND 5 COMPLETED",
            "OK COMMAND 6 QUEUED",
            "OK COMMAND 7 COMPLETED POSITION 1.000 0.000 0.900",
            "OK COMMAND 6 STARTED",
            "NOTIFY PROGRESS 6 0.50 step 1 of 2",
            "OK COMMAND 6 COMPLETED",
        ],
        "{out}"
    );
    assert_eq!(received(&rx), vec!["CONNECT operator hoap3", "MOVE WALKING FORWARD 2 STEPS", "QUERY POSITION"]);
    // No colour codes when stdout is not a terminal.
    assert!(!out.contains('\x1b'));
}

#[test]
fn batch_answers_the_strategy_choice_when_asked_to() {
    let (addr, rx) = fake_gateway(20, |l, id| {
        if l.starts_with("GRAB") {
            vec![line(format!("OK COMMAND {id} QUEUED")), line(format!("SELECT STRATEGY FOR {id} [right_arm, left_arm]"))]
        } else if l == "USE STRATEGY FOR 22 right_arm" {
            vec![line(format!("OK COMMAND {id} COMPLETED")), line("OK COMMAND 22 STARTED"), line("OK COMMAND 22 COMPLETED")]
        } else {
            robot(l, id)
        }
    });
    let (code, out, err) = run_batch(&addr, &["--profile", "operator", "--secret", "hoap3", "--control", "--auto-strategy", "--echo"], "GRAB OBJECT(antenna)\n");
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    assert_eq!(received(&rx), vec!["CONNECT operator hoap3", "CONTROL BEGIN", "GRAB OBJECT(antenna)", "USE STRATEGY FOR 22 right_arm"]);
    assert!(out.contains("> USE STRATEGY FOR 22 right_arm") && out.ends_with("OK COMMAND 22 COMPLETED\n"), "{out}");
}

#[test]
fn batch_takes_the_secret_from_a_file_and_never_echoes_it() {
    let (addr, rx) = fake_gateway(1, robot);
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("secret");
    std::fs::write(&file, "  moon-dust \nnot this line\n").expect("secret file");
    let file = file.to_string_lossy().into_owned();
    let (code, out, err) = run_batch(&addr, &["--profile", "operator", "--secret-file", &file, "--echo"], "connect  operator moon-dust RESUME 0a1b\n");
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    assert_eq!(received(&rx), vec!["CONNECT operator moon-dust", "connect  operator moon-dust RESUME 0a1b"]);
    assert!(out.contains("> CONNECT operator ***\n") && out.contains("> connect operator *** RESUME ***\n"), "{out}");
    assert!(!out.contains("moon-dust") && !out.contains("0a1b") && !err.contains("moon-dust"), "{out}{err}");
    // An empty or missing file stops the client before it connects, naming the file.
    std::fs::write(dir.path().join("empty"), "\n").expect("empty file");
    for bad in [dir.path().join("empty"), dir.path().join("missing")] {
        let (code, _, err) = run_batch(&addr, &["--profile", "operator", "--secret-file", &bad.to_string_lossy()], "");
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(&*bad.to_string_lossy()), "{err}");
    }
}

#[test]
fn help_says_the_command_line_secret_is_visible_to_other_users() {
    let out = Command::new(BIN).arg("--help").output().expect("rcp --help");
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(help.contains("--secret-file <FILE>"), "{help}");
    let secret = help.split("--secret <SECRET>").nth(1).expect("--secret documented");
    assert!(secret.split("--secret-file").next().is_some_and(|doc| doc.contains("every user of this machine can read")), "{help}");
}

#[test]
fn batch_exit_status_tells_open_commands_and_kos() {
    // A motion that never completes: the wait runs out, status 2.
    let (addr, _rx) = fake_gateway(1, |l, id| if l.starts_with("MOVE") { vec![line(format!("OK COMMAND {id} QUEUED"))] } else { robot(l, id) });
    let t = Instant::now();
    let (code, out, err) = run_batch(&addr, &["--wait-s", "0.5"], "MOVE WALKING FORWARD 9 STEPS\n");
    assert_eq!(code, 2, "{out} {err}");
    assert!(err.contains("1 command(s) without a final reply"), "{err}");
    assert!(t.elapsed() < Duration::from_secs(10));
    // A KO: fine by default, status 3 with --fail-on-ko; colour on request.
    let (addr, _rx) = fake_gateway(1, robot);
    let (code, out, _) = run_batch(&addr, &["--fail-on-ko", "--colour", "always"], "FLY\n");
    assert_eq!(code, 3, "{out}");
    assert!(out.contains("\x1b[1;31mKO COMMAND 1 UNKNOWN_COMMAND FLY is no command\x1b[0m"), "{out:?}");
    let (addr, _rx) = fake_gateway(1, robot);
    assert_eq!(run_batch(&addr, &[], "FLY\n").0, 0);
}

#[test]
fn lost_connection_and_refused_connection_are_reported() {
    let (addr, _rx) = fake_gateway(1, |l, id| if l.starts_with("MOVE") { vec![line(format!("OK COMMAND {id} QUEUED")), Step::Close] } else { robot(l, id) });
    let (code, out, err) = run_batch(&addr, &[], "MOVE WALKING FORWARD 3 STEPS\nQUERY POSITION\n");
    assert_eq!(code, 2, "{out} {err}");
    assert!(err.contains("closed by the gateway"), "{err}");
    let free = TcpListener::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").to_string();
    let (code, _, err) = run_batch(&free, &["--connect-timeout-s", "2"], "QUERY POSITION\n");
    assert_eq!(code, 1);
    assert!(err.contains("cannot connect"), "{err}");
}

// ---- interactive, in a real terminal ----

fn tmux(args: &[&str]) -> String {
    let out = Command::new("tmux").args(args).output().expect("tmux runs");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Polls the pane until `pred` holds, or fails naming what never showed.
fn wait_pane(session: &str, what: &str, pred: impl Fn(&str) -> bool) -> String {
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        let pane = tmux(&["capture-pane", "-p", "-t", session]);
        if pred(&pane) {
            return pane;
        }
        assert!(Instant::now() < deadline, "never saw {what} in the pane:\n{pane}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn wait_line(rx: &mpsc::Receiver<String>, what: &str) -> String {
    rx.recv_timeout(Duration::from_secs(15)).unwrap_or_else(|_| panic!("the gateway never received {what}"))
}

struct TmuxSession(String);

impl Drop for TmuxSession {
    fn drop(&mut self) {
        let _ = Command::new("tmux").args(["kill-session", "-t", &self.0]).status();
    }
}

#[test]
fn interactive_console_keeps_the_typed_line_when_a_notification_arrives() {
    // Not a skip: tests/run_all.sh installs tmux, so a missing one is a broken set-up, not a pass.
    assert!(Command::new("tmux").arg("-V").output().is_ok(), "tmux is needed for the interactive test (tests/run_all.sh installs it)");
    // The gateway sends a notification on a signal from the test, while the operator is typing.
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr").to_string();
    let (rx_tx, rx) = mpsc::channel::<String>();
    let (notify_tx, notify_rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        let Ok((stream, _)) = listener.accept() else { return };
        let mut out = stream.try_clone().expect("clone");
        let _ = writeln!(out, "{GREETING}");
        let writer = std::thread::spawn({
            let mut out = stream.try_clone().expect("clone");
            move || {
                for n in notify_rx {
                    let _ = writeln!(out, "{n}");
                }
            }
        });
        for (l, id) in BufReader::new(stream).lines().map_while(Result::ok).zip(1..) {
            let _ = rx_tx.send(l.clone());
            for s in robot(&l, id) {
                if let Step::Line(s) = s {
                    let _ = writeln!(out, "{s}");
                }
            }
        }
        drop(writer);
    });
    let dir = tempfile::tempdir().expect("tempdir");
    let history = dir.path().join("history");
    let session = format!("rcp-test-{}", std::process::id());
    let _guard = TmuxSession(session.clone());
    let cmd = format!("{BIN} {addr} --colour never --history {}", history.display());
    tmux(&["new-session", "-d", "-s", &session, "-x", "120", "-y", "30", &cmd]);
    wait_pane(&session, "the greeting", |p| p.contains(GREETING));
    // tmux trims the prompt's trailing space.
    wait_pane(&session, "the prompt", |p| p.lines().any(|l| l.starts_with("rcp>")));

    tmux(&["send-keys", "-t", &session, "-l", "QUERY POS"]);
    wait_pane(&session, "the typed text", |p| p.contains("rcp> QUERY POS"));
    notify_tx.send("NOTIFY LINK DOWN outage window".into()).expect("notify");
    let pane = wait_pane(&session, "the notification", |p| p.contains("NOTIFY LINK DOWN outage window"));
    // The notification is above the prompt, and the half-typed line is still on it, intact.
    let lines: Vec<&str> = pane.lines().filter(|l| !l.trim().is_empty()).collect();
    let notify_at = lines.iter().position(|l| l.contains("NOTIFY LINK DOWN")).expect("notification line");
    let prompt_at = lines.iter().rposition(|l| l.starts_with("rcp> ")).expect("prompt line");
    assert!(notify_at < prompt_at, "{pane}");
    assert_eq!(lines[prompt_at].trim_end(), "rcp> QUERY POS", "{pane}");

    tmux(&["send-keys", "-t", &session, "-l", "ITION"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    assert_eq!(wait_line(&rx, "the completed line"), "QUERY POSITION");
    wait_pane(&session, "the reply", |p| p.contains("OK COMMAND 1 COMPLETED POSITION 1.000 0.000 0.900"));
    // History: Up recalls the last line.
    tmux(&["send-keys", "-t", &session, "Up"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    assert_eq!(wait_line(&rx, "the recalled line"), "QUERY POSITION");
    wait_pane(&session, "the second reply", |p| p.contains("OK COMMAND 2 COMPLETED"));
    tmux(&["send-keys", "-t", &session, "-l", "/quit"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    let deadline = Instant::now() + Duration::from_secs(10);
    while !std::fs::read_to_string(&history).map(|h| h.contains("QUERY POSITION")).unwrap_or(false) {
        assert!(Instant::now() < deadline, "history file never written");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn interactive_console_prompts_for_the_secret_and_keeps_it_out_of_the_history() {
    assert!(Command::new("tmux").arg("-V").output().is_ok(), "tmux is needed for the interactive test (tests/run_all.sh installs it)");
    let (addr, rx) = fake_gateway(1, robot);
    let dir = tempfile::tempdir().expect("tempdir");
    let history = dir.path().join("history");
    // A history written before entries were redacted: its secret goes when the file is saved again.
    std::fs::write(&history, "#V2\nCONNECT operator old-secret\nQUERY POSITION\n").expect("old history");
    let session = format!("rcp-secret-{}", std::process::id());
    let _guard = TmuxSession(session.clone());
    let cmd = format!("{BIN} {addr} --profile operator --colour never --history {}", history.display());
    tmux(&["new-session", "-d", "-s", &session, "-x", "120", "-y", "30", &cmd]);
    wait_pane(&session, "the secret prompt", |p| p.contains("secret for operator (Enter: none):"));
    tmux(&["send-keys", "-t", &session, "-l", "typed-secret"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    assert_eq!(wait_line(&rx, "the CONNECT with the typed secret"), "CONNECT operator typed-secret");
    wait_pane(&session, "the prompt", |p| p.lines().any(|l| l.starts_with("rcp>")));
    tmux(&["send-keys", "-t", &session, "-l", "connect   operator  hunter2 RESUME 0a1b"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    assert_eq!(wait_line(&rx, "the typed CONNECT"), "connect   operator  hunter2 RESUME 0a1b");
    let pane = wait_pane(&session, "the reply", |p| p.contains("OK COMMAND 2 COMPLETED"));
    assert!(!pane.contains("typed-secret"), "the prompt echoed the secret:\n{pane}");
    tmux(&["send-keys", "-t", &session, "-l", "/quit"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    let deadline = Instant::now() + Duration::from_secs(10);
    let saved = loop {
        let h = std::fs::read_to_string(&history).unwrap_or_default();
        if h.contains("hunter2") || h.contains("RESUME") {
            break h;
        }
        assert!(Instant::now() < deadline, "history file never written: {h}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(saved.lines().any(|l| l == "connect operator *** RESUME ***"), "{saved}");
    assert!(saved.lines().any(|l| l == "CONNECT operator ***") && saved.contains("QUERY POSITION"), "{saved}");
    for secret in ["hunter2", "0a1b", "old-secret", "typed-secret"] {
        assert!(!saved.contains(secret), "{secret} in the history: {saved}");
    }
}

// ---- --script ----

fn write_script(dir: &tempfile::TempDir, text: &str) -> String {
    let path = dir.path().join("mission.rcp");
    std::fs::write(&path, text).expect("script");
    path.to_string_lossy().into_owned()
}

/// The index of the first stdout line that `pred` holds for, naming what is missing.
fn position(out: &str, what: &str, pred: impl Fn(&str) -> bool) -> usize {
    out.lines().position(pred).unwrap_or_else(|| panic!("no {what} in\n{out}"))
}

#[test]
fn a_script_waits_for_each_motion_unless_the_line_ends_with_an_ampersand() {
    let (addr, rx) = fake_gateway(1, robot);
    let dir = tempfile::tempdir().expect("tempdir");
    let script = write_script(&dir, "# look, then walk\nMOVE WALKING FORWARD 2 STEPS\nQUERY POSITION\n\nMOVE WALKING FORWARD 3 STEPS &\nQUERY POSITION\n");
    let (code, out, err) = run_batch(&addr, &["--script", &script], "");
    assert_eq!(code, 0, "stdout {out}\nstderr {err}");
    assert_eq!(received(&rx), vec!["MOVE WALKING FORWARD 2 STEPS", "QUERY POSITION", "MOVE WALKING FORWARD 3 STEPS", "QUERY POSITION"]);
    // The first query goes out only after the first walk completed; the second while the second walk runs.
    let first_walk_done = position(&out, "the first walk's end", |l| l == "OK COMMAND 1 COMPLETED");
    let first_query = position(&out, "the first query", |l| l == "> QUERY POSITION");
    assert!(first_walk_done < first_query, "{out}");
    let second_query = out.lines().collect::<Vec<_>>().iter().rposition(|l| *l == "> QUERY POSITION").expect("second query");
    let second_walk_done = position(&out, "the second walk's end", |l| l == "OK COMMAND 3 COMPLETED");
    assert!(second_query < second_walk_done, "the & line was waited for:\n{out}");
    assert!(position(&out, "the second answer", |l| l.starts_with("OK COMMAND 4 COMPLETED POSITION")) < second_walk_done, "{out}");
    // The summary: every command, its outcome and duration, on stderr.
    let table: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(table[0].starts_with("line") && table[0].contains("outcome") && table[0].ends_with("time"), "{err}");
    assert_eq!(table.len(), 5, "{err}");
    assert!(table[1].contains("MOVE WALKING FORWARD 2 STEPS") && table[1].contains("COMPLETED") && table[1].ends_with(" s"), "{err}");
    assert!(table[1].trim_start().starts_with("2 "), "line numbers are the script's: {err}");
}

#[test]
fn a_script_stops_at_the_first_ko_unless_told_to_keep_going() {
    let fails = |l: &str, id: u64| {
        if l.starts_with("GOTO") {
            vec![line(format!("OK COMMAND {id} QUEUED")), Step::Pause(Duration::from_millis(100)), line(format!("KO COMMAND {id} REJECTED unknown object \"rover\""))]
        } else {
            robot(l, id)
        }
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let script = write_script(&dir, "QUERY POSITION\nGOTO OBJECT(rover)\nMOVE WALKING FORWARD 2 STEPS\n");
    let (addr, rx) = fake_gateway(1, fails);
    let (code, out, err) = run_batch(&addr, &["--profile", "operator", "--secret", "hoap3", "--script", &script], "");
    assert_eq!(code, 3, "stdout {out}\nstderr {err}");
    assert_eq!(received(&rx), vec!["CONNECT operator hoap3", "QUERY POSITION", "GOTO OBJECT(rover)"]);
    assert!(out.contains("KO COMMAND 3 REJECTED unknown object \"rover\""), "{out}");
    assert!(out.contains("> CONNECT operator ***") && !out.contains("hoap3") && !err.contains("hoap3"), "{out}{err}");
    assert!(err.contains("rcp: stopped at line 2 (GOTO OBJECT(rover)): KO COMMAND 3 REJECTED"), "{err}");
    let unsent = err.lines().find(|l| l.contains("MOVE WALKING FORWARD 2 STEPS")).expect("the unsent line in the summary");
    assert!(unsent.contains("not sent"), "{err}");

    let (addr, rx) = fake_gateway(1, fails);
    let (code, out, err) = run_batch(&addr, &["--script", &script, "--keep-going"], "");
    assert_eq!(code, 3, "a KO is a failure even when going on: {out}{err}");
    assert_eq!(received(&rx), vec!["QUERY POSITION", "GOTO OBJECT(rover)", "MOVE WALKING FORWARD 2 STEPS"]);
    assert!(!err.contains("not sent") && !err.contains("rcp: stopped"), "{err}");
}

#[test]
fn a_script_from_stdin_answers_the_strategy_request_by_the_policy() {
    let grab = |l: &str, id: u64| {
        if l.starts_with("GRAB") {
            vec![line(format!("OK COMMAND {id} QUEUED")), line(format!("SELECT STRATEGY FOR {id} [right_arm, left_arm]"))]
        } else if l.starts_with("USE STRATEGY FOR 2 ") {
            vec![line(format!("OK COMMAND {id} COMPLETED")), line("OK COMMAND 2 STARTED"), Step::Pause(Duration::from_millis(100)), line("OK COMMAND 2 COMPLETED ARM x")]
        } else {
            robot(l, id)
        }
    };
    for (policy, sent) in [("best", "USE STRATEGY FOR 2 right_arm"), ("left_arm", "USE STRATEGY FOR 2 left_arm")] {
        let (addr, rx) = fake_gateway(1, grab);
        let (code, out, err) = run_batch(&addr, &["--script", "-", "--strategy", policy], "CONTROL BEGIN\nGRAB OBJECT(antenna)\nQUERY POSITION\n");
        assert_eq!(code, 0, "{policy}: stdout {out}\nstderr {err}");
        assert_eq!(received(&rx), vec!["CONTROL BEGIN", "GRAB OBJECT(antenna)", sent, "QUERY POSITION"], "{policy}");
        assert!(position(&out, "the grab's end", |l| l == "OK COMMAND 2 COMPLETED ARM x") < position(&out, "the query", |l| l == "> QUERY POSITION"), "{out}");
    }
    // A strategy that is not offered: the GRAB is stopped, and the script with it.
    let (addr, rx) = fake_gateway(1, move |l, id| if l == "STOP" { vec![line("OK COMMAND 2 INTERRUPTEDBY 3"), line(format!("OK COMMAND {id} COMPLETED"))] } else { grab(l, id) });
    let (code, out, err) = run_batch(&addr, &["--script", "-", "--strategy", "both_arms"], "CONTROL BEGIN\nGRAB OBJECT(antenna)\nQUERY POSITION\n");
    assert_eq!(code, 3, "stdout {out}\nstderr {err}");
    assert_eq!(received(&rx), vec!["CONTROL BEGIN", "GRAB OBJECT(antenna)", "STOP"]);
    assert!(err.contains("offered [right_arm, left_arm], not both_arms"), "{err}");
}

#[test]
fn a_script_that_does_not_parse_sends_nothing() {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr").to_string();
    listener.set_nonblocking(true).expect("nonblocking");
    let (code, out, err) = run_batch(&addr, &["--script", "-"], "QUERY POSITION\nMOVE WALKING FORWARD 2 STEP\n");
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("rcp: error: script stdin, line 2: \"MOVE WALKING FORWARD 2 STEP\" is no RCP command"), "{err}");
    assert!(listener.accept().is_err(), "the script connected although it does not parse");
    let (code, _, err) = run_batch(&addr, &["--script", "/nonexistent/mission.rcp"], "");
    assert_eq!(code, 1);
    assert!(err.starts_with("rcp: error: reading the script /nonexistent/mission.rcp: "), "{err}");
    // The options that only mean something for a script say so.
    let (code, _, err) = run_batch(&addr, &["--keep-going"], "");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--script"), "{err}");
}

/// The gateway of the completion tests: a query brings a notification of the antenna, a GRAB asks for a strategy.
fn grabbing_robot(l: &str, id: u64) -> Vec<Step> {
    if l.starts_with("QUERY POSITION") {
        vec![line(format!("OK COMMAND {id} COMPLETED POSITION 1.000 0.000 0.900")), line("NOTIFY OBJECT DETECTED OBJECT(antenna) 2.216 0.170")]
    } else if l.starts_with("GRAB") {
        vec![line(format!("OK COMMAND {id} QUEUED")), line(format!("SELECT STRATEGY FOR {id} [right_arm, left_arm]"))]
    } else if l.starts_with("USE STRATEGY FOR") {
        let grab = l.split_whitespace().nth(3).unwrap_or("0").to_owned();
        vec![line(format!("OK COMMAND {id} COMPLETED")), line(format!("OK COMMAND {grab} STARTED")), line(format!("OK COMMAND {grab} COMPLETED ARM left"))]
    } else {
        robot(l, id)
    }
}

/// The prompt line of the pane, without tmux's trailing blanks.
fn prompt_line(pane: &str) -> String {
    pane.lines().rev().find(|l| l.starts_with("rcp>")).unwrap_or("").trim_end().to_owned()
}

fn wait_prompt(session: &str, expected: &str) {
    wait_pane(session, &format!("the prompt {expected:?}"), |p| prompt_line(p) == expected);
}

#[test]
fn interactive_console_helps_and_completes_from_the_grammar_and_what_it_heard() {
    assert!(Command::new("tmux").arg("-V").output().is_ok(), "tmux is needed for the interactive test (tests/run_all.sh installs it)");
    let (addr, rx) = fake_gateway(1, grabbing_robot);
    let dir = tempfile::tempdir().expect("tempdir");
    let session = format!("rcp-complete-{}", std::process::id());
    let _guard = TmuxSession(session.clone());
    let cmd = format!("{BIN} {addr} --colour never --history {}", dir.path().join("history").display());
    tmux(&["new-session", "-d", "-s", &session, "-x", "150", "-y", "40", &cmd]);
    wait_prompt(&session, "rcp>");
    let keys = |k: &[&str]| {
        for key in k {
            tmux(&["send-keys", "-t", &session, key]);
        }
    };
    let typed = |text: &str| tmux(&["send-keys", "-t", &session, "-l", text]);

    // help is the console's own, from the grammar table: nothing goes to the gateway.
    typed("help GRAB");
    keys(&["Enter"]);
    let pane = wait_pane(&session, "the help of GRAB", |p| p.contains("e.g. GRAB OBJECT(antenna)"));
    assert!(pane.lines().any(|l| l.trim_end() == "GRAB OBJECT(<id>) [UNTIL DETECTED|LOST OBJECT(<id>)]"), "{pane}");
    assert!(pane.contains("a motion: OK COMMAND <id> QUEUED"), "{pane}");
    typed("help");
    keys(&["Enter"]);
    let pane = wait_pane(&session, "the list of commands", |p| p.contains("USE STRATEGY FOR <cmd_id> <strategy>"));
    assert!(pane.contains("Tab completes"), "{pane}");

    // Keywords complete from the grammar, word by word.
    typed("Q");
    keys(&["Tab"]);
    wait_prompt(&session, "rcp> QUERY");
    typed("POS");
    keys(&["Tab"]);
    wait_prompt(&session, "rcp> QUERY POSITION");
    keys(&["Enter"]);
    assert_eq!(wait_line(&rx, "the first line typed"), "QUERY POSITION", "help went to the gateway");
    wait_pane(&session, "the antenna's notification", |p| p.contains("NOTIFY OBJECT DETECTED OBJECT(antenna)"));

    // The object id heard in the notification completes.
    typed("gr");
    keys(&["Tab"]);
    wait_prompt(&session, "rcp> GRAB");
    typed("an");
    keys(&["Tab"]);
    wait_prompt(&session, "rcp> GRAB OBJECT(antenna)");
    keys(&["Enter"]);
    assert_eq!(wait_line(&rx, "the completed GRAB"), "GRAB OBJECT(antenna)");
    wait_pane(&session, "the strategy request", |p| p.contains("SELECT STRATEGY FOR 2 [right_arm, left_arm]"));

    // USE STRATEGY FOR, the waiting GRAB's id and the strategies it was offered complete.
    for (text, shown) in [("us", "rcp> USE"), ("s", "rcp> USE STRATEGY"), ("f", "rcp> USE STRATEGY FOR"), ("", "rcp> USE STRATEGY FOR 2"), ("l", "rcp> USE STRATEGY FOR 2 left_arm")] {
        if !text.is_empty() {
            typed(text);
        }
        keys(&["Tab"]);
        wait_prompt(&session, shown);
    }
    keys(&["Enter"]);
    assert_eq!(wait_line(&rx, "the completed USE STRATEGY"), "USE STRATEGY FOR 2 left_arm");
    wait_pane(&session, "the grab's end", |p| p.contains("OK COMMAND 2 COMPLETED ARM left"));
    typed("/quit");
    keys(&["Enter"]);
}

#[test]
fn a_script_asks_the_operator_for_the_strategy_on_the_terminal() {
    assert!(Command::new("tmux").arg("-V").output().is_ok(), "tmux is needed for the interactive test (tests/run_all.sh installs it)");
    let (addr, rx) = fake_gateway(1, grabbing_robot);
    let dir = tempfile::tempdir().expect("tempdir");
    let script = write_script(&dir, "GRAB OBJECT(antenna)\nQUERY POSITION\n");
    let session = format!("rcp-ask-{}", std::process::id());
    let _guard = TmuxSession(session.clone());
    // The script comes on stdin, the question goes to the terminal; the shell shows the exit status after.
    let cmd = format!("sh -c '{BIN} {addr} --colour never --script - --strategy ask < {script}; echo EXIT=$?; sleep 60'");
    tmux(&["new-session", "-d", "-s", &session, "-x", "150", "-y", "40", &cmd]);
    let question = "GRAB 1 asks for a strategy: 1 right_arm, 2 left_arm (best first); name or number, Enter for right_arm:";
    wait_pane(&session, "the question", |p| p.contains(question));
    assert_eq!(wait_line(&rx, "the GRAB"), "GRAB OBJECT(antenna)");
    tmux(&["send-keys", "-t", &session, "-l", "both"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    wait_pane(&session, "the question again", |p| p.matches(question).count() == 2);
    tmux(&["send-keys", "-t", &session, "-l", "2"]);
    tmux(&["send-keys", "-t", &session, "Enter"]);
    assert_eq!(wait_line(&rx, "the choice"), "USE STRATEGY FOR 1 left_arm");
    assert_eq!(wait_line(&rx, "the next line"), "QUERY POSITION");
    let pane = wait_pane(&session, "the exit status", |p| p.contains("EXIT="));
    assert!(pane.contains("EXIT=0"), "{pane}");
}

#[test]
fn help_describes_the_script_options_and_the_console() {
    let out = Command::new(BIN).arg("--help").output().expect("rcp --help");
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in ["--script <FILE>", "--keep-going", "--strategy <best|ask|NAME>", "Tab completion", "help <COMMAND>", "ends with \" &\""] {
        assert!(help.contains(needle), "{needle} not in\n{help}");
    }
}
