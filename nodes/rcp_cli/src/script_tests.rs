//! The script runner's rules, line by line, without a socket or a clock.

use super::*;

fn s(secs: f64) -> Duration {
    Duration::from_secs_f64(secs)
}

fn opts() -> ScriptOptions {
    ScriptOptions { strategy: StrategyPolicy::Best, keep_going: false, silence_limit: s(30.0) }
}

fn runner(script: &str, opts: ScriptOptions) -> ScriptRunner {
    ScriptRunner::new(read_script(script).expect("script"), opts, s(0.0))
}

fn sends(actions: &[Action]) -> Vec<std::borrow::Cow<'_, str>> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Send(l) => Some(crate::track::shown(l)),
            Action::Ask { .. } => None,
        })
        .collect()
}

#[test]
fn scripts_skip_comments_and_blanks_and_mark_background_lines() {
    let lines = read_script("# the task\n\n  MOVE HEAD DOWN 14 DEGREES &\nGOTO OBJECT(antenna)\r\n\tQUERY POSITION\t&\n").expect("script");
    assert_eq!(
        lines,
        vec![
            ScriptLine { number: Some(3), text: "MOVE HEAD DOWN 14 DEGREES".into(), background: true },
            ScriptLine { number: Some(4), text: "GOTO OBJECT(antenna)".into(), background: false },
            ScriptLine { number: Some(5), text: "QUERY POSITION".into(), background: true },
        ]
    );
    assert_eq!(read_script("# nothing\n\n"), Err(ScriptError::Empty));
}

#[test]
fn a_line_that_does_not_parse_refuses_the_script_before_anything_is_sent() {
    let e = read_script("QUERY POSITION\nMOVE WALKING FORWARD 0 STEPS\nFLY &\nCONNECT operator hunter2 extra\n").expect_err("bad lines");
    assert!(matches!(e, ScriptError::Syntax { number: 2, more: 2, .. }), "{e:?}");
    let text = e.to_string();
    assert!(text.starts_with("line 2: \"MOVE WALKING FORWARD 0 STEPS\" is no RCP command: MOVE: step count"), "{text}");
    assert!(text.ends_with("(and 2 more lines that do not parse)"), "{text}");
    // A CONNECT is never quoted with its words.
    let e = read_script("CONNECT operator hunter2 extra\n").expect_err("bad connect").to_string();
    assert!(!e.contains("hunter2") && !e.contains("extra"), "{e}");
    // `&` glued to a word is no background mark.
    assert!(read_script("QUERY POSITION&\n").is_err());
}

#[test]
fn each_line_waits_for_the_end_of_the_one_before() {
    let mut r = runner("MOVE WALKING FORWARD 2 STEPS\nQUERY POSITION\n", opts());
    assert_eq!(sends(&r.start(s(0.0))), ["MOVE WALKING FORWARD 2 STEPS"]);
    assert!(r.on_line("OK RCP 1.0 rcp_gateway ready, session 1", s(0.1)).is_empty());
    assert!(r.on_line("OK COMMAND 5 QUEUED", s(0.2)).is_empty());
    assert!(r.on_line("OK COMMAND 5 STARTED", s(0.3)).is_empty());
    assert!(r.on_line("NOTIFY PROGRESS 5 0.50 step 1 of 2", s(1.0)).is_empty());
    assert!(!r.is_done());
    assert_eq!(sends(&r.on_line("OK COMMAND 5 COMPLETED AT 0.1 0 0", s(2.0))), ["QUERY POSITION"]);
    assert!(!r.is_done());
    r.on_line("OK COMMAND 6 COMPLETED POSITION 0.100 0.000 0.950", s(2.1));
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Completed);
    assert_eq!(r.stop(), None);
    let summary = r.summary(s(3.0));
    assert_eq!(summary.rows.iter().map(|r| (r.id, r.outcome.as_str(), r.duration)).collect::<Vec<_>>(), vec![
        (Some(5), "COMPLETED", Some(s(2.0))),
        (Some(6), "COMPLETED", Some(s(0.1))),
    ]);
}

#[test]
fn a_background_line_is_not_waited_for_but_the_end_waits_for_it() {
    let mut r = runner("MOVE WALKING FORWARD 20 STEPS &\nQUERY POSITION\nMOVE HEAD LEFT 10 DEGREES\n", opts());
    assert_eq!(sends(&r.start(s(0.0))), ["MOVE WALKING FORWARD 20 STEPS", "QUERY POSITION"]);
    r.on_line("OK COMMAND 1 QUEUED", s(0.1));
    assert_eq!(sends(&r.on_line("OK COMMAND 2 COMPLETED POSITION 0.000 0.000 1.000", s(0.2))), ["MOVE HEAD LEFT 10 DEGREES"]);
    r.on_line("OK COMMAND 3 QUEUED", s(0.3));
    r.on_line("OK COMMAND 1 STARTED", s(0.4));
    r.on_line("OK COMMAND 3 STARTED", s(0.5));
    r.on_line("OK COMMAND 3 COMPLETED HEAD 10.0 0.0", s(1.0));
    assert!(!r.is_done(), "the walk is still open");
    r.on_line("OK COMMAND 1 COMPLETED AT 1.0 0 0", s(9.0));
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Completed);
}

#[test]
fn the_first_ko_stops_the_script_unless_keep_going() {
    let script = "GOTO OBJECT(rover)\nQUERY POSITION\nMOVE HEAD UP 5 DEGREES\n";
    let mut r = runner(script, opts());
    r.start(s(0.0));
    r.on_line("OK COMMAND 7 QUEUED", s(0.1));
    assert!(r.on_line("KO COMMAND 7 REJECTED unknown object \"rover\"", s(0.5)).is_empty());
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Failed);
    let stop = r.stop().expect("stopped").to_string();
    assert_eq!(stop, "stopped at line 1 (GOTO OBJECT(rover)): KO COMMAND 7 REJECTED unknown object \"rover\"");
    let rows = r.summary(s(1.0)).rows;
    assert_eq!(rows.iter().map(|r| (r.line, r.outcome.as_str())).collect::<Vec<_>>(), vec![
        (Some(1), "KO REJECTED"),
        (Some(2), "not sent"),
        (Some(3), "not sent"),
    ]);

    let mut r = runner(script, ScriptOptions { keep_going: true, ..opts() });
    r.start(s(0.0));
    assert_eq!(sends(&r.on_line("KO COMMAND 7 REJECTED unknown object", s(0.5))), ["QUERY POSITION"]);
    assert_eq!(sends(&r.on_line("OK COMMAND 8 COMPLETED POSITION 0 0 1", s(0.6))), ["MOVE HEAD UP 5 DEGREES"]);
    r.on_line("OK COMMAND 9 QUEUED", s(0.7));
    r.on_line("OK COMMAND 9 COMPLETED", s(0.8));
    assert!(r.is_done() && r.stop().is_none());
    assert_eq!(r.outcome(), ScriptOutcome::Failed, "a KO is still a failure");
}

#[test]
fn after_a_stop_the_commands_already_sent_are_still_awaited() {
    let mut r = runner("MOVE WALKING FORWARD 9 STEPS &\nQUERY PARAM nope\nQUERY POSITION\n", opts());
    assert_eq!(sends(&r.start(s(0.0))).len(), 2);
    r.on_line("OK COMMAND 1 QUEUED", s(0.1));
    assert!(r.on_line("KO COMMAND 2 UNKNOWN_PARAM nope is no parameter", s(0.2)).is_empty());
    assert!(!r.is_done(), "the walk runs on");
    r.on_line("OK COMMAND 1 COMPLETED", s(5.0));
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Failed);
    assert_eq!(r.summary(s(5.0)).rows[2].outcome, "not sent");
}

#[test]
fn strategy_requests_are_answered_by_the_policy() {
    let grab = "GRAB OBJECT(antenna)\nQUERY POSITION\n";
    let select = "SELECT STRATEGY FOR 21 [right_arm, left_arm]";
    // best
    let mut r = runner(grab, opts());
    r.start(s(0.0));
    r.on_line("OK COMMAND 21 QUEUED", s(0.1));
    assert_eq!(sends(&r.on_line(select, s(0.2))), ["USE STRATEGY FOR 21 right_arm"]);
    assert!(r.on_line("OK COMMAND 22 COMPLETED", s(0.3)).is_empty(), "the GRAB is still waited for");
    r.on_line("OK COMMAND 21 STARTED", s(0.3));
    assert_eq!(sends(&r.on_line("OK COMMAND 21 COMPLETED ARM right STRATEGY right_arm", s(4.0))), ["QUERY POSITION"]);
    r.on_line("OK COMMAND 23 COMPLETED POSITION 0 0 1", s(4.1));
    assert_eq!(r.outcome(), ScriptOutcome::Completed);
    let rows = r.summary(s(5.0)).rows;
    assert_eq!((rows[1].line, rows[1].command.as_str()), (None, "USE STRATEGY FOR 21 right_arm"));
    // a name that is offered
    let mut r = runner(grab, ScriptOptions { strategy: StrategyPolicy::Named("left_arm".into()), ..opts() });
    r.start(s(0.0));
    assert_eq!(sends(&r.on_line(select, s(0.2))), ["USE STRATEGY FOR 21 left_arm"]);
    // a name that is not: the GRAB is stopped, and the script
    let mut r = runner(grab, ScriptOptions { strategy: StrategyPolicy::Named("both_arms".into()), ..opts() });
    r.start(s(0.0));
    r.on_line("OK COMMAND 21 QUEUED", s(0.1));
    assert_eq!(sends(&r.on_line(select, s(0.2))), ["STOP"]);
    // The GRAB's INTERRUPTEDBY names the STOP before the STOP's own answer gives it its id.
    assert!(r.on_line("OK COMMAND 21 INTERRUPTEDBY 22", s(0.3)).is_empty());
    r.on_line("OK COMMAND 22 COMPLETED", s(1.0));
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Failed);
    assert_eq!(r.stop().expect("stop").to_string(), "stopped: GRAB 21 was offered [right_arm, left_arm], not both_arms; it was sent STOP");
}

#[test]
fn asking_the_operator_takes_a_name_a_number_or_enter_and_asks_again_otherwise() {
    let mut r = runner("GRAB OBJECT(antenna) &\nGRAB OBJECT(rock)\n", ScriptOptions { strategy: StrategyPolicy::Ask, ..opts() });
    r.start(s(0.0));
    let offered = vec!["right_arm".to_string(), "left_arm".to_string()];
    assert_eq!(r.on_line("SELECT STRATEGY FOR 1 [right_arm, left_arm]", s(0.1)), vec![Action::Ask { command: 1, offered: offered.clone() }]);
    assert_eq!(r.next_deadline(), None, "no silence limit while the operator chooses");
    // A second question waits for the first to be answered.
    assert!(r.on_line("SELECT STRATEGY FOR 2 [right_arm, left_arm]", s(0.2)).is_empty());
    assert_eq!(r.choose(1, "both", s(5.0)), vec![Action::Ask { command: 1, offered: offered.clone() }]);
    assert_eq!(r.choose(1, "7", s(5.0)), vec![Action::Ask { command: 1, offered: offered.clone() }]);
    let chosen = r.choose(1, " 2 ", s(6.0));
    assert_eq!(sends(&chosen), ["USE STRATEGY FOR 1 left_arm"]);
    assert_eq!(chosen[1..], [Action::Ask { command: 2, offered: offered.clone() }]);
    assert_eq!(sends(&r.choose(2, "", s(7.0))), ["USE STRATEGY FOR 2 right_arm"]);
    assert!(r.choose(2, "left_arm", s(8.0)).is_empty(), "answered already");
    let mut r = runner("GRAB OBJECT(antenna)\n", ScriptOptions { strategy: StrategyPolicy::Ask, ..opts() });
    r.start(s(0.0));
    r.on_line("SELECT STRATEGY FOR 1 [right_arm, left_arm]", s(0.1));
    assert_eq!(sends(&r.choose(1, "right_arm", s(1.0))), ["USE STRATEGY FOR 1 right_arm"]);
}

#[test]
fn a_stop_from_another_session_stops_the_script_but_the_scripts_own_does_not() {
    let mut r = runner("MOVE WALKING FORWARD 20 STEPS &\nSTOP\nQUERY POSITION\n", opts());
    assert_eq!(sends(&r.start(s(0.0))).len(), 2);
    r.on_line("OK COMMAND 1 QUEUED", s(0.1));
    r.on_line("OK COMMAND 1 INTERRUPTEDBY 2", s(0.5));
    assert_eq!(sends(&r.on_line("OK COMMAND 2 COMPLETED", s(1.0))), ["QUERY POSITION"]);
    r.on_line("OK COMMAND 3 COMPLETED POSITION 0 0 1", s(1.1));
    assert_eq!(r.outcome(), ScriptOutcome::Completed);

    let mut r = runner("MOVE WALKING FORWARD 20 STEPS\nQUERY POSITION\n", opts());
    r.start(s(0.0));
    r.on_line("OK COMMAND 1 QUEUED", s(0.1));
    assert!(r.on_line("OK COMMAND 1 INTERRUPTEDBY 9", s(0.5)).is_empty());
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Failed);
    assert_eq!(
        r.stop().expect("stop").to_string(),
        "stopped at line 1 (MOVE WALKING FORWARD 20 STEPS): OK COMMAND 1 INTERRUPTEDBY 9, a command of another session"
    );
}

#[test]
fn a_silent_gateway_or_a_closed_connection_ends_the_run_incomplete() {
    let mut r = runner("MOVE WALKING FORWARD 2 STEPS\nQUERY POSITION\n", ScriptOptions { silence_limit: s(10.0), ..opts() });
    r.start(s(0.0));
    r.on_line("OK COMMAND 1 QUEUED", s(1.0));
    assert_eq!(r.next_deadline(), Some(s(11.0)));
    r.on_line("NOTIFY PROGRESS 1 0.50 step 1 of 2", s(5.0));
    assert_eq!(r.next_deadline(), Some(s(15.0)), "any gateway line is news");
    r.on_tick(s(14.9));
    assert!(!r.is_done());
    r.on_tick(s(15.0));
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Incomplete);
    assert_eq!(r.stop().expect("stop").to_string(), "stopped: no word from the gateway for 10 s with 1 command(s) open");
    assert_eq!(r.summary(s(15.0)).rows[0].outcome, "QUEUED (open)");

    let mut r = runner("QUERY POSITION\nDISCONNECT\n", opts());
    r.start(s(0.0));
    r.on_line("OK COMMAND 1 COMPLETED POSITION 0 0 1", s(0.1));
    r.on_line("OK COMMAND 2 COMPLETED", s(0.2));
    r.on_closed("closed by the gateway");
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Completed, "closing after the last DISCONNECT is the end");

    let mut r = runner("MOVE WALKING FORWARD 2 STEPS\nQUERY POSITION\n", opts());
    r.start(s(0.0));
    r.on_closed("closed by the gateway");
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Incomplete);
    assert!(r.stop().expect("stop").to_string().contains("closed by the gateway"));
}

#[test]
fn the_preamble_goes_out_with_the_script_a_refused_connect_stops_it_and_secrets_never_reach_the_summary() {
    let mut lines = vec![ScriptLine::preamble("CONNECT operator hunter2"), ScriptLine::preamble("CONTROL BEGIN")];
    lines.extend(read_script("QUERY POSITION\nMOVE HEAD DOWN 5 DEGREES\n").expect("script"));
    let mut r = ScriptRunner::new(lines, opts(), s(0.0));
    // Not waited for: across minutes of delay the CONNECT's answer would cost a round trip before the first command.
    assert_eq!(sends(&r.start(s(0.0))), ["CONNECT operator hunter2", "CONTROL BEGIN", "QUERY POSITION"]);
    assert!(r.on_line("KO COMMAND 1 BAD_SECRET profile operator needs its secret", s(0.1)).is_empty());
    // The gateway refuses what followed, unconnected; nothing more is sent.
    assert!(r.on_line("KO COMMAND 2 NOT_CONNECTED CONNECT first", s(0.2)).is_empty());
    assert!(r.on_line("KO COMMAND 3 NOT_CONNECTED CONNECT first", s(0.3)).is_empty());
    assert!(r.is_done());
    assert_eq!(r.outcome(), ScriptOutcome::Failed);
    let text = r.summary(s(0.2)).to_string();
    assert!(!text.contains("hunter2") && text.contains("CONNECT operator ***"), "{text}");
    assert_eq!(
        r.stop().expect("stop").to_string(),
        "stopped at CONNECT operator *** (from the command line): KO COMMAND 1 BAD_SECRET profile operator needs its secret"
    );
}

#[test]
fn the_summary_is_a_table_with_a_row_per_command() {
    let summary = Summary {
        rows: vec![
            Row { line: Some(3), id: Some(12), command: "MOVE HEAD DOWN 14 DEGREES".into(), outcome: "COMPLETED".into(), duration: Some(s(1.25)) },
            Row { line: None, id: Some(115), command: "USE STRATEGY FOR 14 left_arm".into(), outcome: "COMPLETED".into(), duration: Some(s(0.0)) },
            Row { line: Some(12), id: None, command: "DROP OBJECT(antenna)".into(), outcome: "not sent".into(), duration: None },
        ],
    };
    assert_eq!(
        summary.to_string(),
        "line   id  command                       outcome     time\n\
         \x20  3   12  MOVE HEAD DOWN 14 DEGREES     COMPLETED  1.2 s\n\
         \x20  -  115  USE STRATEGY FOR 14 left_arm  COMPLETED  0.0 s\n\
         \x20 12    -  DROP OBJECT(antenna)          not sent       -\n"
    );
}
