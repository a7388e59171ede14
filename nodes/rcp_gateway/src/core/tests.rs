//! Unit tests of the sans-IO gateway core: time is an argument, the robot's answers are fed in by hand.
//! One file over 500 lines because every test drives the whole core through the one harness below.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rcp_protocol::encode;
use rcp_protocol::{decode_server_line, CommandId, FrameEvent, KoCode, ReplyBody, ServerLine};

use super::*;
use crate::config::{FailurePolicy, GatewayConfig, StrategyPolicy};
use crate::robot::{MotionFeedback, MotionGoal, ParamValue, PoseEstimate, RobotError, RobotView};

pub(super) struct View {
    pub(super) pose: Option<PoseEstimate>,
    pub(super) time_ns: Option<i64>,
}

impl RobotView for View {
    fn pose_estimate(&self) -> Option<PoseEstimate> {
        self.pose
    }
    fn robot_time_ns(&self) -> Option<i64> {
        self.time_ns
    }
    fn sensor_labels(&self) -> Vec<String> {
        vec!["imu".into(), "l_foot_force".into(), "camera".into()]
    }
    fn sensor_value(&self, label: &str) -> Option<String> {
        match label {
            "imu" => Some("0.00 0.01 9.81".into()),
            "l_foot_force" => Some("12.5".into()),
            _ => None,
        }
    }
}

pub(super) struct Harness {
    pub(super) core: GatewayCore,
    pub(super) now: Instant,
    pub(super) view: View,
}

pub(super) fn config() -> GatewayConfig {
    GatewayConfig { queue_capacity: 3, idle_timeout_s: 60.0, ..GatewayConfig::default() }
}

impl Harness {
    pub(super) fn new(config: GatewayConfig) -> Self {
        Harness {
            core: GatewayCore::new(Arc::new(config)),
            now: Instant::now(),
            view: View { pose: Some(PoseEstimate { x_m: 1.25, y_m: -0.5, confidence: 0.8 }), time_ns: None },
        }
    }

    pub(super) fn open(&mut self) -> SessionId {
        self.open_from("127.0.0.1:50000").0
    }

    /// A new connection from `peer`, and what opening it did.
    pub(super) fn open_from(&mut self, peer: &str) -> (SessionId, Vec<Action>) {
        let mut out = Vec::new();
        let session = self.core.open_session(self.now, peer.parse().expect("peer address"), &mut out);
        let greeting = texts(&out, session);
        assert!(greeting[0].starts_with("OK RCP "), "{greeting:?}");
        (session, out)
    }

    /// A session connected as `profile` (operator with its secret).
    pub(super) fn connected(&mut self, profile: &str) -> SessionId {
        let session = self.open();
        let line = if profile == "operator" { "CONNECT operator hoap3".to_owned() } else { format!("CONNECT {profile}") };
        let out = self.line(session, &line);
        assert!(texts(&out, session)[0].contains("COMPLETED SESSION"), "{out:?}");
        session
    }

    pub(super) fn controlling(&mut self) -> SessionId {
        let session = self.connected("operator");
        let out = self.line(session, "CONTROL BEGIN");
        assert_eq!(replies(&out, session)[0].1, ReplyBody::Completed(None));
        session
    }

    pub(super) fn line(&mut self, session: SessionId, text: &str) -> Vec<Action> {
        let mut out = Vec::new();
        self.core.on_line(session, FrameEvent::Line(text.as_bytes().to_vec()), self.now, &self.view, &mut out);
        out
    }

    pub(super) fn robot(&mut self, reply: RobotReply) -> Vec<Action> {
        let mut out = Vec::new();
        self.core.on_robot(reply, self.now, &self.view, &mut out);
        out
    }

    pub(super) fn event(&mut self, event: RobotEvent) -> Vec<Action> {
        let mut out = Vec::new();
        self.core.on_event(event, &self.view, &mut out);
        out
    }

    pub(super) fn advance(&mut self, by: Duration) -> Vec<Action> {
        self.now += by;
        let mut out = Vec::new();
        self.core.tick(self.now, &mut out);
        out
    }
}

pub(super) fn texts(out: &[Action], session: SessionId) -> Vec<String> {
    out.iter()
        .filter_map(|a| match a {
            Action::Send { session: s, text, .. } if *s == session => Some(text.clone()),
            _ => None,
        })
        .collect()
}

pub(super) fn replies(out: &[Action], session: SessionId) -> Vec<(CommandId, ReplyBody)> {
    texts(out, session)
        .iter()
        .filter_map(|t| match decode_server_line(t) {
            Ok(ServerLine::Reply(r)) => Some((r.id, r.body)),
            _ => None,
        })
        .collect()
}

/// The result text of the one reply in `out` to `session` (`COMPLETED <result>`); anything else fails the test.
pub(super) fn result(out: &[Action], session: SessionId) -> String {
    match replies(out, session).as_slice() {
        [(_, ReplyBody::Completed(Some(result)))] => result.clone(),
        other => panic!("not one result: {other:?}"),
    }
}

pub(super) fn ko_code(out: &[Action], session: SessionId) -> KoCode {
    match replies(out, session).as_slice() {
        [(_, ReplyBody::Ko { code, .. })] => *code,
        other => panic!("expected one KO, got {other:?}"),
    }
}

pub(super) fn requests(out: &[Action]) -> Vec<RobotRequest> {
    out.iter()
        .filter_map(|a| match a {
            Action::Robot(r) => Some(r.clone()),
            _ => None,
        })
        .collect()
}

pub(super) fn started_goal(out: &[Action]) -> MotionGoal {
    match requests(out).as_slice() {
        [RobotRequest::StartMotion(goal)] => goal.clone(),
        other => panic!("expected one StartMotion, got {other:?}"),
    }
}

#[test]
fn ids_are_unique_across_sessions_and_every_line_is_answered() {
    let mut h = Harness::new(config());
    let a = h.open();
    let b = h.open();
    let mut seen = Vec::new();
    for (session, line) in [(a, "QUERY POSITION"), (b, "FLY"), (a, ""), (b, "CONNECT observer"), (a, "CONNECT operator hoap3")] {
        let out = h.line(session, line);
        let answered = replies(&out, session);
        assert_eq!(answered.len(), 1, "{line:?} -> {out:?}");
        seen.push(answered[0].0);
    }
    let mut sorted = seen.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), seen.len(), "ids repeat: {seen:?}");
    let mut out = Vec::new();
    h.core.on_line(a, FrameEvent::Overlong { len: 2000 }, h.now, &h.view, &mut out);
    assert_eq!(ko_code(&out, a), KoCode::LineTooLong);
}

#[test]
fn connect_profiles_and_secrets() {
    let mut h = Harness::new(config());
    let s = h.open();
    assert_eq!(ko_code(&h.line(s, "QUERY POSITION"), s), KoCode::NotConnected);
    assert_eq!(ko_code(&h.line(s, "CONNECT pilot"), s), KoCode::UnknownProfile);
    assert_eq!(ko_code(&h.line(s, "CONNECT operator"), s), KoCode::BadSecret);
    assert_eq!(ko_code(&h.line(s, "CONNECT operator wrong"), s), KoCode::BadSecret);
    let out = h.line(s, "CONNECT operator hoap3");
    let ReplyBody::Completed(Some(result)) = &replies(&out, s)[0].1 else { panic!("{out:?}") };
    let token = result.strip_prefix(&format!("SESSION {} PROFILE operator CONTROL TOKEN ", s.0)).expect(result);
    assert!(token.len() == 32 && token.bytes().all(|b| b.is_ascii_hexdigit()), "{token}");
    // The secret never reaches the transcript.
    assert!(out.iter().any(|a| matches!(a, Action::Received { text, .. } if text == "CONNECT operator ***")));
    assert!(!format!("{out:?}").contains("hoap3"));
    assert_eq!(ko_code(&h.line(s, "CONNECT observer"), s), KoCode::AlreadyConnected);
    let out = h.line(s, "DISCONNECT");
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(None));
    assert!(out.contains(&Action::Close { session: s }));
    assert_eq!(h.core.session_count(), 0);
}

#[test]
fn observer_may_only_query() {
    let mut h = Harness::new(config());
    let s = h.connected("observer");
    for line in ["CONTROL BEGIN", "MOVE WALKING FORWARD 1 STEPS", "STOP", "SET step_length 0.03", "POSITION 0 0 1", "DIRECT STOP", "COMBINE MOVE HEAD UP 5 DEGREES"] {
        assert_eq!(ko_code(&h.line(s, line), s), KoCode::Forbidden, "{line}");
    }
    let out = h.line(s, "QUERY POSITION");
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some("POSITION 1.250 -0.500 0.800".into())));
}

#[test]
fn control_lock_is_exclusive_and_released_on_end_and_close() {
    // Without a resume grace, a dropped connection ends its session at once (resume_tests: with one).
    let mut h = Harness::new(GatewayConfig { resume_grace_s: 0.0, ..config() });
    let a = h.controlling();
    let b = h.connected("operator");
    let out = h.line(b, "CONTROL BEGIN");
    assert_eq!(ko_code(&out, b), KoCode::Locked);
    assert_eq!(ko_code(&h.line(b, "MOVE WALKING FORWARD 1 STEPS"), b), KoCode::Locked);
    assert_eq!(ko_code(&h.line(b, "SET step_length 0.03"), b), KoCode::Locked);
    assert_eq!(ko_code(&h.line(b, "CONTROL END"), b), KoCode::NotInControl);
    let out = h.line(a, "CONTROL END");
    assert_eq!(replies(&out, a)[0].1, ReplyBody::Completed(None));
    assert_eq!(texts(&out, b), vec![format!("NOTIFY CONTROL RELEASED {} CONTROL_END", a.0)]);
    let out = h.line(b, "CONTROL BEGIN");
    assert_eq!(texts(&out, a), vec![format!("NOTIFY CONTROL TAKEN {} operator", b.0)]);
    assert_eq!(h.core.controller(), Some(b));
    let mut out = Vec::new();
    h.core.close_session(b, CloseReason::Dropped, h.now, &mut out);
    assert_eq!(h.core.controller(), None);
    assert_eq!(texts(&out, a), vec![format!("NOTIFY CONTROL RELEASED {} DROPPED", b.0)]);
    // Without the lock, motions say so.
    assert_eq!(ko_code(&h.line(a, "MOVE WALKING FORWARD 1 STEPS"), a), KoCode::NotInControl);
}

#[test]
fn queued_motions_run_in_order_and_the_queue_is_bounded() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "MOVE WALKING FORWARD 2 STEPS");
    let (walk, body) = replies(&out, s)[0].clone();
    assert_eq!(body, ReplyBody::Queued);
    assert_eq!(started_goal(&out).id, walk);
    let turn_out = h.line(s, "MOVE TURNING LEFT 90 DEGREES");
    let turn = replies(&turn_out, s)[0].0;
    assert!(requests(&turn_out).is_empty(), "the turn waits for the walk");
    h.line(s, "GOTO 1 2");
    h.line(s, "GOTO OBJECT(antenna)");
    assert_eq!(h.core.queued(), 3);
    assert_eq!(ko_code(&h.line(s, "MOVE WALKING FORWARD 1 STEPS"), s), KoCode::QueueFull);
    let out = h.robot(RobotReply::MotionAccepted { id: walk });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Started)]);
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Completed(None))]);
    assert_eq!(started_goal(&out).id, turn);
    let out = h.robot(RobotReply::MotionFinished {
        id: turn,
        outcome: Err(RobotError::Failed { planner: "/gait_planner".into(), reason: "fell".into() }),
    });
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Ko { code: KoCode::Failed, text: "/gait_planner failed: fell".into() });
}

#[test]
fn stop_interrupts_the_running_motion_and_clears_the_queue() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let q1 = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let q2 = replies(&h.line(s, "GOTO 3 0"), s)[0].0;
    let out = h.line(s, "DIRECT STOP");
    let stop = CommandId(q2.0 + 1);
    assert_eq!(replies(&out, s), vec![(q1, ReplyBody::InterruptedBy(stop)), (q2, ReplyBody::InterruptedBy(stop))]);
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }, RobotRequest::StopRobot { id: stop }]);
    assert_eq!(h.core.queued(), 0);
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::InterruptedBy(stop))], "the STOP waits for the robot to be still");
    let out = h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) });
    assert_eq!(replies(&out, s), vec![(stop, ReplyBody::Completed(None))]);
    // Nothing running here: plain STOP is the same command, and still stops whatever the robot executes.
    let out = h.line(s, "STOP");
    let stop = CommandId(stop.0 + 1);
    assert_eq!(requests(&out), vec![RobotRequest::StopRobot { id: stop }]);
    assert!(replies(&out, s).is_empty());
    let out = h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) });
    assert_eq!(replies(&out, s), vec![(stop, ReplyBody::Completed(None))]);
}

#[test]
fn stop_stops_motions_this_gateway_never_started_and_says_when_it_cannot_confirm() {
    // A gateway that just restarted knows of no motion, but its predecessor's walk may still run.
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "DIRECT STOP");
    let stop = match requests(&out).as_slice() {
        [RobotRequest::StopRobot { id }] => *id,
        other => panic!("expected one StopRobot, got {other:?}"),
    };
    let reason = "no /joint_states for 1.0 s".to_owned();
    let out = h.robot(RobotReply::RobotStopped { id: stop, result: Err(RobotError::NotStill { reason }) });
    assert_eq!(ko_code(&out, s), KoCode::Unavailable);
    assert!(texts(&out, s)[0].contains("cannot confirm the robot is still"), "{out:?}");
    // The robot answering before the motions have ended: the STOP still waits for them.
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let stop = CommandId(walk.0 + 1);
    h.line(s, "STOP");
    assert!(replies(&h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) }), s).is_empty());
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::InterruptedBy(stop)), (stop, ReplyBody::Completed(None))]);
}

#[test]
fn a_failed_queued_motion_aborts_the_queue_behind_it_unless_told_to_continue() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let goto = replies(&h.line(s, "GOTO OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: goto });
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let failure = RobotError::Failed { planner: "/gait_planner/goto".into(), reason: "route blocked".into() };
    let out = h.robot(RobotReply::MotionFinished { id: goto, outcome: Err(failure.clone()) });
    let got = replies(&out, s);
    assert!(matches!(got[0], (id, ReplyBody::Ko { code: KoCode::Failed, .. }) if id == goto), "{got:?}");
    let aborted = |id| (id, ReplyBody::Ko { code: KoCode::Aborted, text: format!("after {goto} failed") });
    assert_eq!(got[1..], [aborted(grab), aborted(turn)]);
    assert!(requests(&out).is_empty(), "nothing after the failed GOTO starts: {out:?}");
    assert!(texts(&out, s)[1].starts_with(&format!("KO COMMAND {grab} ABORTED after {goto} failed")), "{out:?}");
    assert_eq!(h.core.queued(), 0);

    let mut h = Harness::new(GatewayConfig { on_failure: FailurePolicy::Continue, ..config() });
    let s = h.controlling();
    let goto = replies(&h.line(s, "GOTO OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: goto });
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let out = h.robot(RobotReply::MotionFinished { id: goto, outcome: Err(failure) });
    assert_eq!(started_goal(&out).id, turn, "with on_failure: continue the next motion runs");
}

#[test]
fn a_grab_without_strategy_halts_the_queue_but_an_interrupted_motion_does_not() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    let out = h.robot(RobotReply::Strategies { id: grab, result: Ok(vec![]) });
    let got = replies(&out, s);
    assert!(matches!(got[0].1, ReplyBody::Ko { code: KoCode::NoStrategy, .. }), "{got:?}");
    assert_eq!(got[1], (turn, ReplyBody::Ko { code: KoCode::Aborted, text: format!("after {grab} failed") }));
    // A DIRECT walk that preempts a queued one: the preempted walk was stopped, not failed.
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let next = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    h.line(s, "DIRECT MOVE WALKING BACKWARD 1 STEPS");
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert!(replies(&out, s).iter().all(|(id, _)| *id != next), "the queue goes on after an interruption: {out:?}");
    assert_eq!(h.core.queued(), 1);
}

#[test]
fn any_operator_may_stop_even_without_the_lock() {
    let mut h = Harness::new(config());
    let a = h.controlling();
    let b = h.connected("operator");
    let walk = replies(&h.line(a, "MOVE WALKING FORWARD 9 STEPS"), a)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let out = h.line(b, "STOP");
    let stop = CommandId(walk.0 + 1);
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }, RobotRequest::StopRobot { id: stop }]);
    h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) });
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, a), vec![(walk, ReplyBody::InterruptedBy(stop))]);
    assert_eq!(replies(&out, b), vec![(stop, ReplyBody::Completed(None))]);
}

#[test]
fn combine_runs_alongside_when_body_parts_differ() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let out = h.line(s, "COMBINE MOVE HEAD LEFT 20 DEGREES");
    let head = started_goal(&out).id;
    assert!(replies(&out, s).is_empty(), "COMBINE skips QUEUED");
    // Refused at once, but answered after the head move's first answer: first answers keep the order of lines.
    for line in ["COMBINE MOVE TURNING LEFT 20 DEGREES", "COMBINE GRAB OBJECT(antenna)", "COMBINE MOVE HEAD UP 5 DEGREES"] {
        let out = h.line(s, line);
        assert!(replies(&out, s).is_empty() && requests(&out).is_empty(), "{line}: {out:?}");
    }
    let out = h.robot(RobotReply::MotionAccepted { id: head });
    let answers = replies(&out, s);
    assert_eq!(answers[0], (head, ReplyBody::Started));
    assert_eq!(answers.len(), 4, "{answers:?}");
    assert!(answers[1..].iter().all(|(_, b)| matches!(b, ReplyBody::Ko { code: KoCode::BodyBusy, .. })), "{answers:?}");
    assert!(texts(&out, s)[1].contains("needs the legs, used by MOVE WALKING"), "{out:?}");
    assert!(answers.windows(2).all(|w| w[0].0 < w[1].0), "in the order of the lines: {answers:?}");
    // A queued head move waits for the combined one even after the walk ends.
    let next = replies(&h.line(s, "MOVE HEAD DOWN 5 DEGREES"), s)[0].0;
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert!(requests(&out).is_empty(), "{out:?}");
    let out = h.robot(RobotReply::MotionFinished { id: head, outcome: Ok(None) });
    assert_eq!(started_goal(&out).id, next);
}

#[test]
fn direct_motion_preempts_only_what_shares_its_body_parts() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let queued = replies(&h.line(s, "GOTO 1 1"), s)[0].0;
    let out = h.line(s, "DIRECT MOVE TURNING RIGHT 45 DEGREES");
    let turn = CommandId(queued.0 + 1);
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }]);
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::InterruptedBy(turn))]);
    assert_eq!(started_goal(&out).id, turn);
    // The queue is kept and resumes after the direct motion.
    let out = h.robot(RobotReply::MotionFinished { id: turn, outcome: Ok(None) });
    assert_eq!(started_goal(&out).id, queued);
    // DIRECT of an immediate command is that command.
    let out = h.line(s, "DIRECT QUERY POSITION");
    assert!(matches!(&replies(&out, s)[0].1, ReplyBody::Completed(Some(p)) if p.starts_with("POSITION")));
}

#[test]
fn grab_strategy_dialogue() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "GRAB OBJECT(antenna)");
    let grab = replies(&out, s)[0].0;
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::ListStrategies { object, .. }] if object.as_str() == "antenna"));
    let out = h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["right_arm".into(), "left_arm".into()]) });
    assert_eq!(texts(&out, s), vec![format!("SELECT STRATEGY FOR {grab} [right_arm, left_arm]")]);
    assert_eq!(ko_code(&h.line(s, "USE STRATEGY FOR 999 right_arm"), s), KoCode::NotWaiting);
    assert_eq!(ko_code(&h.line(s, &format!("USE STRATEGY FOR {grab} both_arms")), s), KoCode::UnknownStrategy);
    let out = h.line(s, &format!("USE STRATEGY FOR {grab} LEFT_ARM"));
    assert!(matches!(replies(&out, s)[0].1, ReplyBody::Completed(None)));
    let goal = started_goal(&out);
    assert_eq!((goal.id, goal.strategy.as_deref()), (grab, Some("left_arm")));
}

#[test]
fn grab_strategy_timeout_follows_the_policy() {
    for policy in [StrategyPolicy::TakeBest, StrategyPolicy::Fail] {
        let mut cfg = config();
        cfg.strategy.on_timeout = policy;
        cfg.strategy.timeout_s = 10.0;
        let mut h = Harness::new(cfg);
        let s = h.controlling();
        let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
        h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["right_arm".into(), "left_arm".into()]) });
        assert!(h.advance(Duration::from_secs(9)).is_empty());
        let out = h.advance(Duration::from_secs(1));
        match policy {
            StrategyPolicy::TakeBest => assert_eq!(started_goal(&out).strategy.as_deref(), Some("right_arm")),
            StrategyPolicy::Fail => assert_eq!(ko_code(&out, s), KoCode::StrategyTimeout),
        }
    }
}

#[test]
fn grab_with_one_or_no_strategy() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    let out = h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["right_arm".into()]) });
    assert_eq!(started_goal(&out).strategy.as_deref(), Some("right_arm"));
    h.robot(RobotReply::MotionFinished { id: grab, outcome: Ok(None) });
    let grab = replies(&h.line(s, "GRAB OBJECT(rock)"), s)[0].0;
    let out = h.robot(RobotReply::Strategies { id: grab, result: Ok(vec![]) });
    assert_eq!(ko_code(&out, s), KoCode::NoStrategy);
    let grab = replies(&h.line(s, "GRAB OBJECT(rock)"), s)[0].0;
    let out = h.robot(RobotReply::Strategies {
        id: grab,
        result: Err(RobotError::Unavailable { service: "/arm_planner/list_grab_strategies".into(), timeout_s: 5.0 }),
    });
    assert_eq!(ko_code(&out, s), KoCode::Unavailable);
}

#[test]
fn stop_during_strategy_dialogue_ends_the_grab() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["a".into(), "b".into()]) });
    let out = h.line(s, "STOP");
    let stop = CommandId(grab.0 + 1);
    assert_eq!(replies(&out, s), vec![(grab, ReplyBody::InterruptedBy(stop))]);
    assert_eq!(requests(&out), vec![RobotRequest::StopRobot { id: stop }], "no goal to cancel, but the robot is told");
    let out = h.robot(RobotReply::RobotStopped { id: stop, result: Ok(()) });
    assert_eq!(replies(&out, s), vec![(stop, ReplyBody::Completed(None))]);
}

#[test]
fn parameters_through_the_name_map() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "QUERY PARAM");
    assert!(matches!(&replies(&out, s)[0].1, ReplyBody::Completed(Some(list)) if list.starts_with("PARAMS [") && list.contains("step_length")));
    assert_eq!(ko_code(&h.line(s, "QUERY PARAM warp_speed"), s), KoCode::UnknownParam);
    assert_eq!(ko_code(&h.line(s, "SET warp_speed 9"), s), KoCode::UnknownParam);
    assert_eq!(ko_code(&h.line(s, "SET step_length fast"), s), KoCode::BadValue);
    assert_eq!(ko_code(&h.line(s, "SET step_length 0.5"), s), KoCode::OutOfRange);
    let out = h.line(s, "SET step_length 0.03");
    let id = CommandId(match requests(&out).as_slice() {
        [RobotRequest::SetParam { id, target, value }] => {
            assert_eq!((target.node.as_str(), target.parameter.as_str()), ("/gait_planner", "step_length_m"));
            assert_eq!(*value, ParamValue::Float(0.03));
            id.0
        }
        other => panic!("{other:?}"),
    });
    let out = h.robot(RobotReply::ParamSet { id, result: Ok(()) });
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some("PARAM step_length 0.03".into())));
    let out = h.line(s, "QUERY PARAM step_length");
    let id = match requests(&out).as_slice() {
        [RobotRequest::GetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    let out = h.robot(RobotReply::Param { id, result: Ok(ParamValue::Float(0.03)) });
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some("PARAM step_length 0.03".into())));
    let out = h.line(s, "SET step_length 0.02");
    let id = match requests(&out).as_slice() {
        [RobotRequest::SetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    let refused = RobotError::ParamRefused { node: "/gait_planner".into(), parameter: "step_length_m".into(), reason: "walking".into() };
    assert_eq!(ko_code(&h.robot(RobotReply::ParamSet { id, result: Err(refused) }), s), KoCode::BadValue);
}

#[test]
fn sensors_and_position() {
    let mut h = Harness::new(config());
    let s = h.connected("observer");
    let out = h.line(s, "QUERY SENSOR");
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some("SENSORS [imu, l_foot_force, camera]".into())));
    let out = h.line(s, "QUERY SENSOR [IMU, l_foot_force]");
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some("SENSOR imu 0.00 0.01 9.81; SENSOR l_foot_force 12.5".into())));
    assert_eq!(ko_code(&h.line(s, "QUERY SENSOR sonar"), s), KoCode::UnknownSensor);
    assert_eq!(ko_code(&h.line(s, "QUERY SENSOR camera"), s), KoCode::NoData);
    h.view.pose = None;
    assert_eq!(ko_code(&h.line(s, "QUERY POSITION"), s), KoCode::NoData);
    let op = h.controlling();
    let out = h.line(op, "POSITION 2 0.5 0.95");
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::SetPose { fix, .. }] if fix.confidence == 0.95));
    // With an estimate, the fix is fused with it by confidence: as sure as the estimate, half way, and surer.
    h.view.pose = Some(PoseEstimate { x_m: 1.25, y_m: -0.5, confidence: 0.8 });
    let out = h.line(op, "POSITION 2 0.5 0.8 #f");
    let (id, fused) = match requests(&out).as_slice() {
        [RobotRequest::SetPose { id, fix }] => (*id, *fix),
        other => panic!("{other:?}"),
    };
    assert!((fused.x_m - 1.625).abs() < 1e-9 && fused.y_m.abs() < 1e-9 && fused.confidence > 0.8, "{fused:?}");
    let out = h.robot(RobotReply::PoseSet { id, result: Ok(()) });
    let answer = encode::position_result(1.625, 0.0, fused.confidence);
    assert_eq!(replies(&out, op), vec![(id, ReplyBody::Completed(Some(answer)))]);
}

#[test]
fn notifications_follow_each_sessions_choice() {
    let mut h = Harness::new(config());
    let a = h.connected("observer");
    let b = h.connected("observer");
    h.line(a, "SUBSCRIBE OBJECT");
    let out = h.line(b, "UNSUBSCRIBE ALL");
    assert_eq!(replies(&out, b)[0].1, ReplyBody::Completed(Some("SUBSCRIBED []".into())));
    let mut out = Vec::new();
    let object = rcp_protocol::ObjectId::new("antenna").expect("valid name");
    h.core.on_event(RobotEvent::ObjectDetected { object, x_m: 3.0, y_m: 0.5 }, &h.view, &mut out);
    h.core.on_event(RobotEvent::Fault { source: "joint_state_sim".into(), text: "l_knee at limit".into() }, &h.view, &mut out);
    assert_eq!(texts(&out, a), vec!["NOTIFY OBJECT DETECTED OBJECT(antenna) 3.000 0.500", "NOTIFY FAULT joint_state_sim l_knee at limit"]);
    assert!(texts(&out, b).is_empty());
    let out = h.line(a, "SUBSCRIBE");
    assert_eq!(replies(&out, a)[0].1, ReplyBody::Completed(Some("SUBSCRIBED [OBJECT, CONTROL, LINK, FAULT]".into())));
}

#[test]
fn progress_is_throttled_per_motion() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    h.line(s, "SUBSCRIBE PROGRESS");
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let feedback = |fraction| RobotReply::MotionFeedback { id: walk, feedback: MotionFeedback { fraction, text: "walking".into() } };
    assert_eq!(texts(&h.robot(feedback(0.1)), s), vec![format!("NOTIFY PROGRESS {walk} 0.10 walking")]);
    assert!(texts(&h.robot(feedback(0.2)), s).is_empty());
    h.now += Duration::from_secs(1);
    assert_eq!(texts(&h.robot(feedback(0.3)), s).len(), 1);
}

#[test]
fn idle_sessions_are_closed_and_lose_control() {
    // With no resume grace (resume_tests: the idle session waits for its resume).
    let mut h = Harness::new(GatewayConfig { resume_grace_s: 0.0, ..config() });
    let a = h.controlling();
    let b = h.connected("observer");
    h.now += Duration::from_secs(30);
    h.line(b, "QUERY POSITION");
    let out = h.advance(Duration::from_secs(30));
    assert_eq!(texts(&out, a), vec!["NOTIFY SESSION CLOSING idle timeout"]);
    assert!(out.contains(&Action::Close { session: a }));
    assert_eq!(texts(&out, b), vec![format!("NOTIFY CONTROL RELEASED {} IDLE_TIMEOUT", a.0)]);
    assert_eq!(h.core.controller(), None);
    assert_eq!(h.core.session_count(), 1);
    let out = h.advance(Duration::from_secs(30));
    assert!(out.contains(&Action::Close { session: b }));
}

#[test]
fn shutdown_cancels_motions_and_closes_everyone() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    let queued = replies(&h.line(s, "MOVE WALKING FORWARD 1 STEPS"), s)[0].0;
    let mut out = Vec::new();
    h.core.shutdown(&mut out);
    assert_eq!(replies(&out, s)[0], (queued, ReplyBody::Ko { code: KoCode::ShuttingDown, text: "the gateway is shutting down".into() }));
    assert_eq!(requests(&out), vec![RobotRequest::CancelMotion { id: walk }]);
    assert!(texts(&out, s).contains(&"NOTIFY SESSION CLOSING gateway shutting down".to_owned()));
    assert!(out.contains(&Action::Close { session: s }));
}

#[test]
fn a_quick_answer_never_overtakes_a_slow_one_sent_before_it() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    // QUERY PARAM needs a round trip to the node; QUERY SENSOR and a motion's QUEUED are answered at once.
    let out = h.line(s, "QUERY PARAM step_length");
    let id = match requests(&out).as_slice() {
        [RobotRequest::GetParam { id, .. }] => *id,
        other => panic!("{other:?}"),
    };
    assert!(replies(&h.line(s, "QUERY SENSOR"), s).is_empty());
    let out = h.line(s, "MOVE WALKING FORWARD 2 STEPS");
    assert!(replies(&out, s).is_empty(), "QUEUED waits for the param answer: {out:?}");
    let walk = started_goal(&out).id;
    assert!(replies(&h.robot(RobotReply::MotionAccepted { id: walk }), s).is_empty());
    let out = h.robot(RobotReply::Param { id, result: Ok(ParamValue::Float(0.05)) });
    let answers = replies(&out, s);
    assert_eq!(answers.iter().map(|(c, _)| c.0).collect::<Vec<_>>(), [id.0, id.0 + 1, walk.0, walk.0], "{answers:?}");
    assert_eq!(answers[0].1, ReplyBody::Completed(Some("PARAM step_length 0.05".into())));
    assert_eq!(answers[2].1, ReplyBody::Queued);
    assert_eq!(answers[3].1, ReplyBody::Started);
    // Once answered, later lines of the walk go out at once.
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Completed(None))]);
}
