//! The parser against every command of Table II (plus SUBSCRIBE/UNSUBSCRIBE) and every error it can give.

use rcp_protocol::{
    parse_line, parse_str, Command, CommandId, DropTarget, HeadDirection, KoCode, Motion, NotificationKind, NotificationSet,
    ObjectId, ParseError, TurnDirection, WalkDirection, MAX_LINE_BYTES,
};

fn ok(line: &str) -> Command {
    match parse_str(line) {
        Ok(command) => command,
        Err(e) => panic!("{line:?} should parse, got {e}"),
    }
}

fn err(line: &str) -> ParseError {
    match parse_str(line) {
        Ok(command) => panic!("{line:?} should fail, got {command:?}"),
        Err(e) => e,
    }
}

fn object(name: &str) -> ObjectId {
    ObjectId::new(name).expect("valid test object name")
}

#[test]
fn connection_commands() {
    assert_eq!(ok("CONNECT operator s3cret"), Command::Connect { profile: "operator".into(), secret: Some("s3cret".into()), resume: None });
    assert_eq!(
        ok("CONNECT operator s3cret RESUME 5f3a"),
        Command::Connect { profile: "operator".into(), secret: Some("s3cret".into()), resume: Some("5f3a".into()) }
    );
    assert_eq!(ok("connect observer resume 5f3a"), Command::Connect { profile: "observer".into(), secret: None, resume: Some("5f3a".into()) });
    assert_eq!(err("CONNECT operator RESUME"), ParseError::Missing { command: "CONNECT", expected: "<token> after RESUME" });
    assert_eq!(err("CONNECT operator s3cret RESUME"), ParseError::Missing { command: "CONNECT", expected: "<token> after RESUME" });
    assert_eq!(ok("CONTROL TAKE"), Command::ControlTake);
    assert_eq!(ok("connect Observer"), Command::Connect { profile: "observer".into(), secret: None, resume: None });
    assert_eq!(ok("DISCONNECT"), Command::Disconnect);
    assert_eq!(err("CONNECT"), ParseError::Missing { command: "CONNECT", expected: "<profile>" });
    assert!(matches!(err("CONNECT a b c"), ParseError::Trailing { found, .. } if found == "c"));
    assert!(matches!(err("DISCONNECT now"), ParseError::Trailing { .. }));
}

#[test]
fn control_negotiation() {
    assert_eq!(ok("CONTROL BEGIN"), Command::ControlBegin);
    assert_eq!(ok("control end"), Command::ControlEnd);
    assert!(matches!(err("CONTROL"), ParseError::Missing { .. }));
    assert!(matches!(err("CONTROL START"), ParseError::Unexpected { found, .. } if found == "START"));
    assert!(matches!(err("CONTROL BEGIN NOW"), ParseError::Trailing { .. }));
}

#[test]
fn basic_movement() {
    assert_eq!(
        ok("MOVE WALKING FORWARD 5 STEPS"),
        Command::Motion(Motion::Walk { direction: WalkDirection::Forward, steps: 5 })
    );
    assert_eq!(
        ok("move walking backward 1 steps"),
        Command::Motion(Motion::Walk { direction: WalkDirection::Backward, steps: 1 })
    );
    assert_eq!(
        ok("MOVE TURNING LEFT 90 DEGREES"),
        Command::Motion(Motion::Turn { direction: TurnDirection::Left, degrees: 90.0 })
    );
    assert_eq!(
        ok("MOVE TURNING RIGHT 12.5 DEGREES"),
        Command::Motion(Motion::Turn { direction: TurnDirection::Right, degrees: 12.5 })
    );
    for (word, direction) in [
        ("UP", HeadDirection::Up),
        ("DOWN", HeadDirection::Down),
        ("LEFT", HeadDirection::Left),
        ("RIGHT", HeadDirection::Right),
    ] {
        assert_eq!(
            ok(&format!("MOVE HEAD {word} 10 DEGREES")),
            Command::Motion(Motion::Head { direction, degrees: 10.0 })
        );
    }
    assert_eq!(ok("STOP"), Command::Stop);
    assert!(matches!(err("STOP NOW"), ParseError::Unexpected { command: "STOP", .. }));
}

#[test]
fn a_motion_may_end_with_a_guard() {
    use rcp_protocol::{Guard, WalkDirection};
    let antenna = ObjectId::new("antenna").expect("id");
    let walk = Motion::Walk { direction: WalkDirection::Forward, steps: 60 };
    assert_eq!(
        ok("MOVE WALKING FORWARD 60 STEPS UNTIL DETECTED OBJECT(antenna)"),
        Command::Guarded { motion: walk.clone(), guard: Guard::Detected(antenna.clone()) }
    );
    assert_eq!(
        ok("goto 1 2 until lost object( antenna )"),
        Command::Guarded { motion: Motion::GotoPoint { x_m: 1.0, y_m: 2.0 }, guard: Guard::Lost(antenna.clone()) }
    );
    let combined = ok("COMBINE MOVE HEAD LEFT 40 DEGREES UNTIL DETECTED OBJECT(antenna)");
    assert!(matches!(combined, Command::Combine(inner) if matches!(*inner, Command::Guarded { .. })));
    assert_eq!(Guard::Detected(antenna).to_string(), "UNTIL DETECTED OBJECT(antenna)");
    assert!(matches!(err("MOVE WALKING FORWARD 6 STEPS UNTIL"), ParseError::Missing { command: "UNTIL", .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 6 STEPS UNTIL SEEN OBJECT(antenna)"), ParseError::Unexpected { command: "UNTIL", .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 6 STEPS UNTIL DETECTED antenna"), ParseError::BadObject { .. }));
    assert!(matches!(err("MOVE WALKING FORWARD UNTIL DETECTED OBJECT(antenna)"), ParseError::Missing { .. } | ParseError::BadNumber { .. }));
}

#[test]
fn time_tagged_motions() {
    use rcp_protocol::StartTime;
    let head = Command::Motion(Motion::Head { direction: HeadDirection::Left, degrees: 30.0 });
    assert_eq!(ok("AT 1766400060.5 MOVE HEAD LEFT 30 DEGREES"), Command::Timed { when: StartTime::At(1766400060.5), inner: Box::new(head.clone()) });
    assert_eq!(ok("after 10 seconds move head left 30 degrees"), Command::Timed { when: StartTime::After(10.0), inner: Box::new(head) });
    assert!(matches!(
        ok("AFTER 2 SECONDS MOVE WALKING FORWARD 3 STEPS UNTIL DETECTED OBJECT(antenna)"),
        Command::Timed { inner, .. } if matches!(*inner, Command::Guarded { .. })
    ));
    assert!(matches!(err("AT 5 QUERY POSITION"), ParseError::NotCombinable { outer: "AT", .. }));
    assert!(matches!(err("AT 5 DIRECT STOP"), ParseError::NotCombinable { .. }));
    assert!(matches!(err("DIRECT AT 5 MOVE HEAD UP 5 DEGREES"), ParseError::NotCombinable { .. }));
    assert!(matches!(err("AFTER 5 MOVE HEAD UP 5 DEGREES"), ParseError::Unexpected { .. }));
    assert!(matches!(err("AFTER -1 SECONDS MOVE HEAD UP 5 DEGREES"), ParseError::OutOfRange { .. }));
}

#[test]
fn stop_of_one_command_and_the_queue_query() {
    assert_eq!(ok("STOP 17"), Command::StopOne { command: rcp_protocol::CommandId(17) });
    assert_eq!(ok("direct stop 17"), Command::Direct(Box::new(Command::StopOne { command: rcp_protocol::CommandId(17) })));
    assert!(matches!(err("STOP 17 18"), ParseError::Trailing { command: "STOP", .. }));
    assert!(matches!(err("STOP -1"), ParseError::Unexpected { command: "STOP", .. }));
    assert_eq!(ok("QUERY QUEUE"), Command::QueryQueue);
    assert!(matches!(err("QUERY QUEUE NOW"), ParseError::Trailing { .. }));
    assert_eq!(ok("query strategy 14"), Command::QueryStrategy { command: rcp_protocol::CommandId(14) });
    assert!(matches!(err("QUERY STRATEGY"), ParseError::Missing { .. } | ParseError::Unexpected { .. }));
    assert!(matches!(err("QUERY STRATEGY left_arm"), ParseError::BadNumber { command: "QUERY STRATEGY", .. }));
    assert!(matches!(err("QUERY STRATEGY 14 15"), ParseError::Trailing { command: "QUERY STRATEGY", .. }));
}

#[test]
fn a_client_tag_is_split_off_before_the_command_is_read() {
    use rcp_protocol::parse_tagged_line;
    let (command, tag) = parse_tagged_line(b"MOVE WALKING FORWARD 3 STEPS #w1\r\n");
    assert_eq!(command, Ok(Command::Motion(Motion::Walk { direction: rcp_protocol::WalkDirection::Forward, steps: 3 })));
    assert_eq!(tag.as_ref().map(|t| t.as_str()), Some("w1"));
    // A bad command keeps its tag, so that its KO carries it.
    let (command, tag) = parse_tagged_line(b"FLY #f");
    assert!(matches!(command, Err(ParseError::UnknownCommand { .. })));
    assert_eq!(tag.map(|t| t.to_string()), Some("#f".into()));
    // A malformed tag is a syntax error, never an argument.
    let (command, tag) = parse_tagged_line(b"STOP #no.tag");
    assert_eq!(command.map_err(|e| e.code()), Err(rcp_protocol::KoCode::Syntax));
    assert_eq!(tag, None);
    // Without a tag, the line parses as parse_line reads it.
    assert_eq!(parse_tagged_line(b"STOP"), (Ok(Command::Stop), None));
}

#[test]
fn movement_errors() {
    assert!(matches!(err("MOVE"), ParseError::Missing { .. }));
    assert!(matches!(err("MOVE BOWING DOWN 1 TIMES"), ParseError::Unexpected { found, .. } if found == "BOWING"));
    assert!(matches!(err("MOVE WALKING SIDEWAYS 2 STEPS"), ParseError::Unexpected { .. }));
    assert!(matches!(err("MOVE WALKING FORWARD"), ParseError::Missing { expected: "<count>", .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 2"), ParseError::Missing { expected: "STEPS", .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 2 METRES"), ParseError::Unexpected { expected: "STEPS", .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 2.5 STEPS"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE WALKING FORWARD -2 STEPS"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 99999999999 STEPS"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE WALKING FORWARD 0 STEPS"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("MOVE TURNING LEFT 0 DEGREES"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("MOVE TURNING LEFT 361 DEGREES"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("MOVE TURNING UP 10 DEGREES"), ParseError::Unexpected { .. }));
    assert!(matches!(err("MOVE TURNING LEFT 1e2 DEGREES"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE TURNING LEFT nan DEGREES"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE TURNING LEFT inf DEGREES"), ParseError::BadNumber { .. }));
    assert!(matches!(err("MOVE HEAD UP 181 DEGREES"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("MOVE HEAD FORWARD 10 DEGREES"), ParseError::Unexpected { .. }));
    assert!(matches!(err("MOVE HEAD UP 10 DEGREES PLEASE"), ParseError::Trailing { .. }));
}

#[test]
fn combine_and_direct() {
    let walk = Command::Motion(Motion::Walk { direction: WalkDirection::Forward, steps: 3 });
    assert_eq!(ok("DIRECT STOP"), Command::Direct(Box::new(Command::Stop)));
    assert_eq!(ok("direct move walking forward 3 steps"), Command::Direct(Box::new(walk)));
    assert_eq!(ok("DIRECT QUERY POSITION"), Command::Direct(Box::new(Command::QueryPosition)));
    assert_eq!(
        ok("COMBINE MOVE HEAD LEFT 30 DEGREES"),
        Command::Combine(Box::new(Command::Motion(Motion::Head { direction: HeadDirection::Left, degrees: 30.0 })))
    );
    assert_eq!(ok("COMBINE GRAB OBJECT(rock)"), Command::Combine(Box::new(Command::Motion(Motion::Grab { object: object("rock") }))));
    assert!(matches!(err("DIRECT"), ParseError::Missing { command: "DIRECT", .. }));
    assert!(matches!(err("COMBINE"), ParseError::Missing { command: "COMBINE", .. }));
    assert!(matches!(err("COMBINE STOP"), ParseError::NotCombinable { outer: "COMBINE", .. }));
    assert!(matches!(err("COMBINE QUERY POSITION"), ParseError::NotCombinable { .. }));
    assert!(matches!(err("DIRECT DIRECT STOP"), ParseError::NotCombinable { outer: "DIRECT", .. }));
    assert!(matches!(err("DIRECT COMBINE MOVE HEAD UP 1 DEGREES"), ParseError::NotCombinable { .. }));
    assert!(matches!(err("COMBINE DIRECT MOVE HEAD UP 1 DEGREES"), ParseError::NotCombinable { .. }));
    // The inner command's own error comes through.
    assert!(matches!(err("DIRECT MOVE WALKING FORWARD 0 STEPS"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("DIRECT FLY"), ParseError::UnknownCommand { word } if word == "FLY"));
}

#[test]
fn configuration() {
    assert_eq!(ok("QUERY PARAM step_length"), Command::QueryParam { name: Some("step_length".into()) });
    assert_eq!(ok("query param Step_Length"), Command::QueryParam { name: Some("step_length".into()) });
    assert_eq!(ok("QUERY PARAM"), Command::QueryParam { name: None });
    assert_eq!(ok("SET step_length 0.04"), Command::Set { name: "step_length".into(), value: "0.04".into() });
    assert_eq!(ok("SET mode slow and careful"), Command::Set { name: "mode".into(), value: "slow and careful".into() });
    assert!(matches!(err("SET"), ParseError::Missing { expected: "<parameter_name>", .. }));
    assert!(matches!(err("SET step_length"), ParseError::Missing { expected: "<parameter_value>", .. }));
    assert!(matches!(err("SET step-length 1"), ParseError::Unexpected { .. }));
    assert!(matches!(err("QUERY PARAM a b"), ParseError::Trailing { .. }));
    assert!(matches!(err("QUERY"), ParseError::Missing { .. }));
    assert!(matches!(err("QUERY WEATHER"), ParseError::Unexpected { .. }));
}

#[test]
fn sensor_reading() {
    assert_eq!(ok("QUERY SENSOR"), Command::QuerySensor { labels: vec![] });
    let both = Command::QuerySensor { labels: vec!["imu".into(), "l_foot_force".into()] };
    assert_eq!(ok("QUERY SENSOR [imu, l_foot_force]"), both);
    assert_eq!(ok("QUERY SENSOR imu,l_foot_force"), both);
    assert_eq!(ok("query sensor imu l_foot_force"), both);
    assert_eq!(ok("QUERY SENSOR []"), Command::QuerySensor { labels: vec![] });
    assert!(matches!(err("QUERY SENSOR [imu"), ParseError::Missing { expected: "closing ']'", .. }));
    assert!(matches!(err("QUERY SENSOR imu]"), ParseError::Unexpected { .. }));
}

#[test]
fn positioning() {
    assert_eq!(ok("QUERY POSITION"), Command::QueryPosition);
    assert_eq!(ok("POSITION 1.5 -0.25 0.9"), Command::Position { x_m: 1.5, y_m: -0.25, confidence: 0.9 });
    assert_eq!(ok("position +2 0 1"), Command::Position { x_m: 2.0, y_m: 0.0, confidence: 1.0 });
    assert!(matches!(err("QUERY POSITION NOW"), ParseError::Trailing { .. }));
    assert!(matches!(err("POSITION 1 2"), ParseError::Missing { expected: "<confidence>", .. }));
    assert!(matches!(err("POSITION 1 2 1.5"), ParseError::OutOfRange { what: "confidence", .. }));
    assert!(matches!(err("POSITION 1 2 -0.1"), ParseError::OutOfRange { .. }));
    assert!(matches!(err("POSITION x 2 0.5"), ParseError::BadNumber { what: "x", .. }));
    assert!(matches!(err("POSITION 1..2 2 0.5"), ParseError::BadNumber { .. }));
    assert!(matches!(err("POSITION 1 2 0.5 3"), ParseError::Trailing { .. }));
}

#[test]
fn goal_setting() {
    assert_eq!(ok("GOTO OBJECT(antenna)"), Command::Motion(Motion::GotoObject { object: object("antenna") }));
    assert_eq!(ok("goto object( antenna )"), Command::Motion(Motion::GotoObject { object: object("antenna") }));
    assert_eq!(ok("GOTO OBJECT (rock-2)"), Command::Motion(Motion::GotoObject { object: object("rock-2") }));
    assert_eq!(ok("GOTO 3.5 -1"), Command::Motion(Motion::GotoPoint { x_m: 3.5, y_m: -1.0 }));
    assert!(matches!(err("GOTO"), ParseError::Missing { .. }));
    assert!(matches!(err("GOTO 3.5"), ParseError::Missing { expected: "<y>", .. }));
    assert!(matches!(err("GOTO 1 2 3"), ParseError::Trailing { .. }));
    assert!(matches!(err("GOTO OBJECT(antenna"), ParseError::BadObject { .. }));
    assert!(matches!(err("GOTO OBJECT()"), ParseError::BadObject { .. }));
    assert!(matches!(err("GOTO OBJECT(a b)"), ParseError::BadObject { .. }));
    assert!(matches!(err("GOTO OBJECTantenna"), ParseError::BadObject { .. }));
    assert!(matches!(err("GOTO OBJECT(antenna) now"), ParseError::Trailing { .. }));
    assert!(matches!(err("GOTO north east"), ParseError::BadNumber { .. }));
}

#[test]
fn object_grabbing() {
    assert_eq!(ok("GRAB OBJECT(antenna)"), Command::Motion(Motion::Grab { object: object("antenna") }));
    assert_eq!(ok("drop object(antenna)"), Command::Motion(Motion::Drop { object: object("antenna"), target: None }));
    // Object names keep their case: they are names, not keywords.
    assert_eq!(ok("GRAB OBJECT(Rock_1)"), Command::Motion(Motion::Grab { object: object("Rock_1") }));
    assert!(matches!(err("GRAB"), ParseError::Missing { .. }));
    assert!(matches!(err("GRAB antenna"), ParseError::BadObject { .. }));
    assert!(matches!(err("DROP OBJECT(é)"), ParseError::BadObject { .. }));
}

#[test]
fn dropping_at_a_point_or_on_an_object() {
    let drop = |target| Command::Motion(Motion::Drop { object: object("antenna"), target: Some(target) });
    assert_eq!(ok("DROP OBJECT(antenna) AT 2.5 -0.3"), drop(DropTarget::At { x_m: 2.5, y_m: -0.3 }));
    assert_eq!(ok("drop object( antenna ) on object(drop_site)"), drop(DropTarget::On(object("drop_site"))));
    assert_eq!(
        ok("DROP OBJECT(antenna) ON OBJECT(drop_site) UNTIL LOST OBJECT(antenna)"),
        Command::Guarded {
            motion: Motion::Drop { object: object("antenna"), target: Some(DropTarget::On(object("drop_site"))) },
            guard: rcp_protocol::Guard::Lost(object("antenna")),
        }
    );
    // Each word that is missing, wrong or left over is named.
    assert!(matches!(err("DROP OBJECT(antenna) AT 2.5"), ParseError::Missing { expected: "<y>", .. }));
    assert!(matches!(err("DROP OBJECT(antenna) AT x 1"), ParseError::BadNumber { what: "x", .. }));
    assert!(matches!(err("DROP OBJECT(antenna) AT 1 2 3"), ParseError::Trailing { .. }));
    assert!(matches!(err("DROP OBJECT(antenna) ON"), ParseError::Missing { .. }));
    assert!(matches!(err("DROP OBJECT(antenna) ON drop_site"), ParseError::BadObject { .. }));
    assert!(matches!(err("DROP OBJECT(antenna) ON OBJECT(drop_site) now"), ParseError::Trailing { .. }));
    assert!(matches!(err("DROP OBJECT(antenna) INTO OBJECT(box)"), ParseError::Unexpected { expected, .. } if expected.contains("AT")));
    assert!(matches!(err("DROP OBJECT(antenna) 2.5 -0.3"), ParseError::Unexpected { .. }));
    // The target reads back as the line wrote it.
    assert_eq!(DropTarget::At { x_m: 2.5, y_m: -0.3 }.to_string(), "AT 2.5 -0.3");
    assert_eq!(DropTarget::On(object("drop_site")).to_string(), "ON OBJECT(drop_site)");
}

#[test]
fn strategy_selection() {
    assert_eq!(
        ok("USE STRATEGY FOR 42 right_arm"),
        Command::UseStrategy { command: CommandId(42), strategy: "right_arm".into() }
    );
    assert!(matches!(err("USE"), ParseError::Missing { .. }));
    assert!(matches!(err("USE STRATEGY 42 right_arm"), ParseError::Unexpected { expected: "FOR", .. }));
    assert!(matches!(err("USE STRATEGY FOR x right_arm"), ParseError::BadNumber { .. }));
    assert!(matches!(err("USE STRATEGY FOR 42"), ParseError::Missing { expected: "<strategy>", .. }));
    assert!(matches!(err("USE STRATEGY FOR 42 a b"), ParseError::Trailing { .. }));
    assert_eq!(err("SELECT STRATEGY FOR 1 [a, b]"), ParseError::RobotOnly { command: "SELECT STRATEGY" });
}

#[test]
fn notification_selection() {
    let set: NotificationSet = [NotificationKind::Object, NotificationKind::Fault].into_iter().collect();
    assert_eq!(ok("SUBSCRIBE OBJECT, FAULT"), Command::Subscribe { kinds: set });
    assert_eq!(ok("subscribe [object fault]"), Command::Subscribe { kinds: set });
    assert_eq!(ok("SUBSCRIBE ALL"), Command::Subscribe { kinds: NotificationSet::all() });
    assert_eq!(ok("SUBSCRIBE"), Command::Subscribe { kinds: NotificationSet::EMPTY });
    assert_eq!(ok("UNSUBSCRIBE progress"), Command::Unsubscribe { kinds: [NotificationKind::Progress].into_iter().collect() });
    assert!(matches!(err("SUBSCRIBE WEATHER"), ParseError::UnknownKind { word, .. } if word == "WEATHER"));
}

#[test]
fn framing_level_errors() {
    assert_eq!(err(""), ParseError::Empty);
    assert_eq!(err("   \t "), ParseError::Empty);
    assert_eq!(parse_line(b"\xff\xfeSTOP"), Err(ParseError::NotUtf8 { valid_up_to: 0 }));
    assert_eq!(parse_line(b"STOP\r\n"), Ok(Command::Stop));
    assert_eq!(parse_str("  STOP  \r\n"), Ok(Command::Stop));
    let long = format!("SET a {}", "x".repeat(MAX_LINE_BYTES));
    assert!(matches!(parse_str(&long), Err(ParseError::TooLong { .. })));
    let at_limit = format!("SET a {}", "x".repeat(MAX_LINE_BYTES - 6));
    assert!(parse_str(&at_limit).is_ok());
    assert!(matches!(err("FLY TO THE MOON"), ParseError::UnknownCommand { word } if word == "FLY"));
}

#[test]
fn every_error_maps_to_its_code() {
    let cases = [
        ("", KoCode::EmptyLine),
        ("FLY", KoCode::UnknownCommand),
        ("SELECT STRATEGY FOR 1 [a]", KoCode::UnknownCommand),
        ("CONNECT", KoCode::Syntax),
        ("CONTROL START", KoCode::Syntax),
        ("STOP NOW", KoCode::Syntax),
        ("GRAB rock", KoCode::Syntax),
        ("SUBSCRIBE RAIN", KoCode::Syntax),
        ("GOTO x 1", KoCode::BadNumber),
        ("POSITION 0 0 2", KoCode::BadNumber),
        ("COMBINE STOP", KoCode::NotCombinable),
    ];
    for (line, code) in cases {
        assert_eq!(err(line).code(), code, "{line:?}");
    }
    assert_eq!(parse_line(b"\xc3").map_err(|e| e.code()), Err(KoCode::BadEncoding));
    let long = "Q".repeat(MAX_LINE_BYTES + 1);
    assert_eq!(parse_str(&long).map_err(|e| e.code()), Err(KoCode::LineTooLong));
}

#[test]
fn error_texts_name_the_problem() {
    assert_eq!(err("MOVE WALKING FORWARD 2 METRES").to_string(), "MOVE: expected STEPS, found \"METRES\"");
    assert_eq!(err("POSITION 0 0 2").to_string(), "POSITION: confidence 2 is outside [0, 1]");
    assert_eq!(err("COMBINE STOP").to_string(), "COMBINE cannot wrap STOP");
}
