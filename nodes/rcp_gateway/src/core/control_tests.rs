//! Per-command control (issue 16, item 2): `STOP <id>`, `QUERY QUEUE` and client tags, through the whole core.

use std::time::Duration;

use rcp_protocol::{CommandId, KoCode, ReplyBody};

use super::tests::{config, ko_code, replies, requests, result, texts, Harness};
use super::*;
use crate::robot::{ParamValue, RobotError, RobotEvent};

fn queue(h: &mut Harness, s: SessionId) -> String {
    result(&h.line(s, "QUERY QUEUE"), s)
}

#[test]
fn stop_of_the_middle_of_three_queued_motions_lets_the_others_run() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 2 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let head = replies(&h.line(s, "MOVE HEAD LEFT 10 DEGREES"), s)[0].0;
    assert_eq!(queue(&mut h, s), format!("QUEUE [{walk}:STARTED, {turn}:QUEUED, {head}:QUEUED]"));

    let out = h.line(s, &format!("STOP {turn}"));
    let stop = CommandId(head.0 + 2);
    assert_eq!(replies(&out, s), vec![(turn, ReplyBody::InterruptedBy(stop)), (stop, ReplyBody::Completed(None))]);
    assert!(requests(&out).is_empty(), "the walk goes on, and the robot is not stopped: {out:?}");
    assert_eq!(queue(&mut h, s), format!("QUEUE [{walk}:STARTED, {head}:QUEUED]"));
    // The walk ends as it would have; the head motion after it starts.
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Completed(None))]);
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == head));
}

#[test]
fn stop_of_the_running_motion_cancels_it_alone_and_answers_once_it_has_ended() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let head = replies(&h.line(s, "COMBINE MOVE HEAD UP 5 DEGREES"), s);
    assert!(head.is_empty(), "COMBINE answers when accepted: {head:?}");
    let head = CommandId(turn.0 + 1);
    h.robot(RobotReply::MotionAccepted { id: head });

    let stop = CommandId(head.0 + 1);
    let out = h.line(s, &format!("DIRECT STOP {walk}"));
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }], "only the walk is cancelled");
    assert!(replies(&out, s).is_empty(), "answered once the walk has ended: {out:?}");
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    let answered = replies(&out, s);
    assert_eq!(answered[..2], [(walk, ReplyBody::InterruptedBy(stop)), (stop, ReplyBody::Completed(None))]);
    // The queue goes on behind the stopped walk (no halt: it was stopped, not failed), beside the head motion.
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == turn), "{out:?}");
    assert_eq!(queue(&mut h, s), format!("QUEUE [{head}:STARTED, {turn}:STARTED]"));
}

#[test]
fn stop_of_a_command_that_is_not_there_is_refused_and_a_query_in_flight_is_ended() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    assert_eq!(ko_code(&h.line(s, "STOP 999"), s), KoCode::NotWaiting);
    assert_eq!(queue(&mut h, s), "QUEUE []");
    // A query waiting on a node: it ends now, and the node's late answer is dropped.
    let out = h.line(s, "QUERY PARAM step_length #q");
    let query = match requests(&out).as_slice() {
        [RobotRequest::GetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    let out = h.line(s, &format!("STOP {query} #s"));
    let stop = CommandId(query.0 + 1);
    assert_eq!(texts(&out, s), [format!("OK COMMAND {query} INTERRUPTEDBY {stop} #q"), format!("OK COMMAND {stop} COMPLETED #s")]);
    assert!(h.robot(RobotReply::Param { id: query, result: Ok(ParamValue::Float(0.05)) }).is_empty());
    // A change already sent cannot be taken back.
    let out = h.line(s, "SET step_length 0.04");
    let set = match requests(&out).as_slice() {
        [RobotRequest::SetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    let out = h.line(s, &format!("STOP {set} #s2"));
    let text = &texts(&out, s)[0];
    assert!(text.starts_with(&format!("KO COMMAND {} NOT_WAITING", set.0 + 1)) && text.ends_with("its answer follows #s2"), "{text}");
    // An observer may query the queue, not stop.
    let o = h.connected("observer");
    assert_eq!(queue(&mut h, o), "QUEUE []");
    assert_eq!(ko_code(&h.line(o, "STOP 1"), o), KoCode::Forbidden);
}

#[test]
fn every_reply_to_a_tagged_line_carries_its_tag() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "MOVE WALKING FORWARD 2 STEPS #walk-1");
    let walk = replies(&out, s)[0].0;
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} QUEUED #walk-1")]);
    let out = h.robot(RobotReply::MotionAccepted { id: walk });
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} STARTED #walk-1")]);
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} COMPLETED #walk-1")]);
    // A KO carries it too, a parse error included; an untagged line gets none.
    assert!(texts(&h.line(s, "FLY TO THE MOON #f"), s)[0].ends_with(" #f"));
    assert!(!texts(&h.line(s, "QUERY QUEUE"), s)[0].contains('#'));
    // A malformed tag is a syntax error, not an argument.
    let out = h.line(s, "QUERY POSITION #no.tag");
    assert_eq!(ko_code(&out, s), KoCode::Syntax);
    assert!(texts(&out, s)[0].contains("client tag \"#no.tag\""), "{out:?}");
    // The CONNECT reply of a tagged CONNECT, and its transcript line without the secret.
    let t = h.open();
    let out = h.line(t, "CONNECT operator hoap3 #c");
    let reply = &texts(&out, t)[0];
    assert!(reply.contains("PROFILE operator CONTROL TOKEN ") && reply.ends_with(" #c"), "{out:?}");
    assert!(out.iter().any(|a| matches!(a, Action::Received { text, .. } if text == "CONNECT operator *** #c")), "{out:?}");
}

#[test]
fn a_tagged_stop_is_answered_before_the_slow_answers_of_its_own_session() {
    // Untagged lines are answered in order; a tagged one is not held behind them (the client pairs by tag).
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "QUERY PARAM step_length");
    let query = match requests(&out).as_slice() {
        [RobotRequest::GetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    let out = h.line(s, "MOVE WALKING FORWARD 2 STEPS #w");
    let walk = CommandId(query.0 + 1);
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} QUEUED #w")], "not held behind the query");
    h.robot(RobotReply::MotionAccepted { id: walk });
    let stop = CommandId(walk.0 + 1);
    h.line(s, "STOP #s");
    h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    let out = h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) });
    assert_eq!(texts(&out, s), [format!("OK COMMAND {stop} COMPLETED #s")]);
    // The query's answer comes when the node answers, untagged.
    let out = h.robot(RobotReply::Param { id: query, result: Ok(ParamValue::Float(0.05)) });
    assert_eq!(texts(&out, s), [format!("OK COMMAND {query} COMPLETED PARAM step_length 0.05")]);
}

fn antenna() -> rcp_protocol::ObjectId {
    rcp_protocol::ObjectId::new("antenna").expect("id")
}

fn seen(object: rcp_protocol::ObjectId) -> RobotEvent {
    RobotEvent::ObjectDetected { object, x_m: 2.2, y_m: 0.1 }
}

#[test]
fn a_guarded_walk_stops_when_the_object_comes_into_view_and_completes_naming_the_guard() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 60 STEPS UNTIL DETECTED OBJECT(antenna) #w"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    // Another object in view is no reason to stop.
    let rock = rcp_protocol::ObjectId::new("rock").expect("id");
    assert!(requests(&h.event(seen(rock))).is_empty());
    // The antenna: the walk is cancelled at once, on the robot's side, and completes where the robot stood.
    let out = h.event(seen(antenna()));
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }]);
    assert!(texts(&out, s).iter().any(|t| t.starts_with("NOTIFY OBJECT DETECTED OBJECT(antenna)")), "{out:?}");
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(texts(&out, s)[0], format!("OK COMMAND {walk} COMPLETED AT 1.250 -0.500 0.0 UNTIL DETECTED OBJECT(antenna) #w"));
    // It did what was asked: the queue goes on.
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == turn), "{out:?}");
}

#[test]
fn a_guard_that_already_holds_ends_the_motion_before_it_moves() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    h.event(seen(antenna()));
    let out = h.line(s, "MOVE WALKING FORWARD 60 STEPS UNTIL DETECTED OBJECT(antenna)");
    let walk = replies(&out, s)[0].0;
    assert_eq!(replies(&out, s)[1], (walk, ReplyBody::Completed(Some("AT 1.250 -0.500 0.0 UNTIL DETECTED OBJECT(antenna)".into()))));
    assert!(requests(&out).is_empty(), "no goal for a motion whose guard holds: {out:?}");
    // UNTIL LOST of an object out of view holds at once too; of one in view, it waits for the object to leave.
    let out = h.line(s, "MOVE HEAD LEFT 30 DEGREES UNTIL LOST OBJECT(rock)");
    assert!(requests(&out).is_empty(), "{out:?}");
    let out = h.line(s, "COMBINE MOVE HEAD LEFT 30 DEGREES UNTIL LOST OBJECT(antenna)");
    let head = match requests(&out).as_slice() {
        [RobotRequest::StartMotion(goal)] => goal.id,
        other => panic!("{other:?}"),
    };
    h.robot(RobotReply::MotionAccepted { id: head });
    let out = h.event(RobotEvent::ObjectLost { object: antenna() });
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: head }]);
    // The motion ending on its own as the cancel went out still names its guard.
    let out = h.robot(RobotReply::MotionFinished { id: head, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(head, ReplyBody::Completed(Some("AT 1.250 -0.500 0.0 UNTIL LOST OBJECT(antenna)".into())))]);
}

#[test]
fn a_guarded_motion_that_ends_first_or_fails_is_answered_as_any_motion() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 2 STEPS UNTIL DETECTED OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Completed(None))]);
    // Seen after the end: nothing to stop.
    assert!(requests(&h.event(seen(antenna()))).is_empty());
    h.event(RobotEvent::ObjectLost { object: antenna() });
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS UNTIL DETECTED OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let failed = RobotError::Failed { planner: "/gait_planner".into(), reason: "fell".into() };
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(failed) });
    assert_eq!(ko_code(&out, s), KoCode::Failed);
    // A STOP before the guard: interrupted, as any motion.
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS UNTIL DETECTED OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let stop = CommandId(walk.0 + 1);
    h.line(s, &format!("STOP {walk}"));
    h.event(seen(antenna()));
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, s)[0], (walk, ReplyBody::InterruptedBy(stop)));
}

#[test]
fn subscribe_time_ends_every_line_to_the_session_with_the_robots_clock_after_the_tag() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let other = h.connected("observer");
    // The robot's clock not known yet: nothing to stamp with.
    assert_eq!(texts(&h.line(s, "SUBSCRIBE TIME"), s)[0].split(' ').last(), Some("TIME]"));
    h.view.time_ns = Some(1_766_400_000_125_000_000);
    let out = h.line(s, "MOVE WALKING FORWARD 2 STEPS #w");
    let walk = replies(&out, s)[0].0;
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} QUEUED #w @1766400000.125")]);
    // Robot events are stamped with the clock they came at; other sessions get no stamp.
    h.view.time_ns = Some(176_640_000_350_000_000);
    let out = h.event(RobotEvent::ObjectLost { object: antenna() });
    assert!(texts(&out, s)[0].ends_with(" @176640000.350"), "{out:?}");
    let out = h.robot(RobotReply::MotionAccepted { id: walk });
    assert_eq!(texts(&out, s), [format!("OK COMMAND {walk} STARTED #w @176640000.350")]);
    assert!(!texts(&h.line(other, "QUERY QUEUE"), other)[0].contains('@'));
    // SUBSCRIBE ALL does not add it; UNSUBSCRIBE ALL takes it away.
    assert!(!texts(&h.line(other, "SUBSCRIBE ALL"), other)[0].contains("TIME"));
    assert!(texts(&h.line(s, "UNSUBSCRIBE ALL"), s)[0].ends_with("SUBSCRIBED []"));
    assert!(!texts(&h.line(s, "QUERY QUEUE"), s)[0].contains('@'));
}

#[test]
fn a_time_tagged_motion_waits_at_the_head_of_the_queue_for_the_robots_clock() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    assert_eq!(ko_code(&h.line(s, "AFTER 2 SECONDS MOVE HEAD LEFT 10 DEGREES"), s), KoCode::NoData, "no clock yet");
    let t0 = 1_766_400_000_000_000_000i64;
    h.view.time_ns = Some(t0);
    let out = h.line(s, "AFTER 2 SECONDS MOVE HEAD LEFT 10 DEGREES #h");
    let head = replies(&out, s)[0].0;
    assert_eq!(texts(&out, s), [format!("OK COMMAND {head} QUEUED #h")]);
    assert!(requests(&out).is_empty(), "not before its time");
    // The motion queued behind it waits with it.
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 2 STEPS"), s)[0].0;
    assert_eq!(queue(&mut h, s), format!("QUEUE [{head}:QUEUED, {walk}:QUEUED]"));
    assert!(h.core.next_deadline().is_some(), "the core looks again soon");
    // Robot time runs (faster than the wall, when simulated): due at t0 + 2 s, not before.
    h.view.time_ns = Some(t0 + 1_999_000_000);
    h.core.set_robot_time(h.view.time_ns);
    assert!(requests(&h.advance(Duration::from_millis(20))).is_empty());
    h.core.set_robot_time(Some(t0 + 2_000_000_000));
    let out = h.advance(Duration::from_millis(20));
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == head), "{out:?}");
    // AT a time already past starts at once.
    let out = h.line(s, "AT 1766399000 COMBINE MOVE HEAD UP 5 DEGREES");
    assert_eq!(ko_code(&out, s), KoCode::NotCombinable);
    let out = h.robot(RobotReply::MotionFinished { id: head, outcome: Ok(None) });
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == walk), "{out:?}");
    h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    let out = h.line(s, "AT 1766399000 MOVE HEAD UP 5 DEGREES");
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(_)]), "{out:?}");
}
