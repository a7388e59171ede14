//! Sessions that survive their connection (issue 16, item 3): `CONNECT ... RESUME <token>`, the lines kept for a
//! dropped session, its control lock during the grace period, and `CONTROL TAKE`.

use std::time::Duration;

use rcp_protocol::{KoCode, ReplyBody};

use super::tests::{config, ko_code, replies, texts, Harness};
use super::*;

/// The token of a CONNECT (or RESUME) reply.
fn token_of(out: &[Action], connection: SessionId) -> String {
    let text = texts(out, connection).into_iter().find(|t| t.contains(" TOKEN ")).unwrap_or_else(|| panic!("no TOKEN in {out:?}"));
    let token = text.split(" TOKEN ").nth(1).and_then(|rest| rest.split(' ').next()).expect("a token after TOKEN");
    assert!(token.len() == 32 && token.bytes().all(|b| b.is_ascii_hexdigit()), "{token}");
    token.to_owned()
}

/// An operator session in control, and its token.
fn controlling(h: &mut Harness) -> (SessionId, String) {
    let s = h.open();
    let token = token_of(&h.line(s, "CONNECT operator hoap3"), s);
    assert_eq!(replies(&h.line(s, "CONTROL BEGIN"), s)[0].1, ReplyBody::Completed(None));
    (s, token)
}

fn drop_connection(h: &mut Harness, connection: SessionId) -> Vec<Action> {
    let mut out = Vec::new();
    h.core.close_session(connection, CloseReason::Dropped, h.now, &mut out);
    out
}

#[test]
fn a_walk_that_ends_while_the_link_is_down_is_answered_on_the_resumed_connection() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    let out = h.line(s, "MOVE WALKING FORWARD 4 STEPS");
    let (walk, _) = replies(&out, s)[0].clone();
    h.robot(RobotReply::MotionAccepted { id: walk });
    let out = drop_connection(&mut h, s);
    assert!(out.contains(&Action::Close { session: s }), "{out:?}");
    // The walk goes on (supervisory control) and the session keeps control: no RELEASED, no cancel.
    assert!(!out.iter().any(|a| matches!(a, Action::Robot(RobotRequest::CancelMotion { .. }))), "{out:?}");
    assert_eq!(h.core.controller(), Some(s));
    assert_eq!(h.core.session_count(), 0, "a detached session has no connection");
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert!(texts(&out, s).is_empty(), "kept, not sent to the closed connection: {out:?}");

    let r = h.open();
    let out = h.line(r, &format!("CONNECT operator hoap3 RESUME {token}"));
    let lines = texts(&out, r);
    assert!(lines[0].starts_with(&format!("OK COMMAND ")) && lines[0].contains(&format!("COMPLETED SESSION {} PROFILE operator CONTROL TOKEN ", s.0)), "{lines:?}");
    assert!(lines[0].ends_with(" RESUMED 1"), "{lines:?}");
    assert_eq!(lines[1], format!("OK COMMAND {walk} COMPLETED"));
    // The token was spent: a new one stands for the session now.
    let fresh = token_of(&out, r);
    assert_ne!(fresh, token);
    // The new connection is the session's: it still holds control and moves the robot.
    assert_eq!(h.core.controller(), Some(s));
    let out = h.line(r, "MOVE TURNING LEFT 10 DEGREES");
    assert_eq!(replies(&out, r)[0].1, ReplyBody::Queued);
    // The transcript keeps neither the secret nor the token of the RESUME.
    assert!(out.iter().all(|a| !matches!(a, Action::Received { text, .. } if text.contains(&token))));
    let resumed = h.line(r, "QUERY QUEUE");
    assert!(!replies(&resumed, r).is_empty());
}

#[test]
fn the_lock_waits_for_the_dropped_session_and_others_are_told_it_may_resume() {
    let mut h = Harness::new(GatewayConfig { idle_timeout_s: 3600.0, ..config() });
    let (s, _) = controlling(&mut h);
    let other = h.connected("operator");
    let out = drop_connection(&mut h, s);
    assert!(texts(&out, other).is_empty(), "no RELEASED while the session may resume: {out:?}");
    let out = h.line(other, "CONTROL BEGIN");
    assert_eq!(ko_code(&out, other), KoCode::Locked);
    assert!(texts(&out, other)[0].contains("may resume within 300 s (CONTROL TAKE takes it now)"), "{out:?}");
    // Once the grace is over, the lock goes, with the reason the connection ended.
    let out = h.advance(Duration::from_secs(299));
    assert!(texts(&out, other).is_empty(), "{out:?}");
    let out = h.advance(Duration::from_secs(2));
    assert_eq!(texts(&out, other), [format!("NOTIFY CONTROL RELEASED {} DROPPED", s.0)]);
    assert_eq!(h.core.controller(), None);
    assert_eq!(replies(&h.line(other, "CONTROL BEGIN"), other)[0].1, ReplyBody::Completed(None));
}

#[test]
fn a_token_resumes_once_within_its_grace_and_only_for_its_profile() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    drop_connection(&mut h, s);
    // A wrong token, another profile, or a token never given: UNKNOWN_SESSION, and the session still waits.
    let r = h.open();
    assert_eq!(ko_code(&h.line(r, "CONNECT operator hoap3 RESUME 00000000000000000000000000000000"), r), KoCode::UnknownSession);
    assert_eq!(ko_code(&h.line(r, &format!("CONNECT observer RESUME {token}")), r), KoCode::UnknownSession);
    // Without the secret it is no resume at all.
    assert_eq!(ko_code(&h.line(r, &format!("CONNECT operator RESUME {token}")), r), KoCode::BadSecret);
    let out = h.line(r, &format!("CONNECT operator hoap3 RESUME {token}"));
    assert!(texts(&out, r)[0].ends_with(" RESUMED 0"), "{out:?}");
    // Resumed already: the old token opens nothing.
    let q = h.open();
    assert_eq!(ko_code(&h.line(q, &format!("CONNECT operator hoap3 RESUME {token}")), q), KoCode::UnknownSession);

    // Past the grace, the session is gone.
    let fresh = token_of(&out, r);
    drop_connection(&mut h, r);
    h.advance(Duration::from_secs(301));
    let late = h.open();
    let out = h.line(late, &format!("CONNECT operator hoap3 RESUME {fresh}"));
    assert_eq!(ko_code(&out, late), KoCode::UnknownSession);
    assert!(texts(&out, late)[0].contains("its grace of 300 s is over"), "{out:?}");
}

#[test]
fn resuming_from_a_new_socket_while_the_old_one_looks_open_closes_the_old_one() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    let r = h.open();
    let out = h.line(r, &format!("CONNECT operator hoap3 RESUME {token}"));
    assert!(out.contains(&Action::Close { session: s }), "the half-open connection goes: {out:?}");
    assert!(texts(&out, r)[0].ends_with(" RESUMED 0"), "{out:?}");
    // Whatever the old connection still delivers, and its close, are nobody's now.
    assert!(h.line(s, "STOP").is_empty());
    assert!(drop_connection(&mut h, s).is_empty());
    assert_eq!(h.core.controller(), Some(s), "the session, not the connection, holds control");
    let out = h.line(r, "CONTROL END");
    assert_eq!(replies(&out, r)[0].1, ReplyBody::Completed(None));
}

#[test]
fn the_kept_lines_are_bounded_and_the_resume_says_how_many_were_dropped() {
    let mut h = Harness::new(GatewayConfig { resume_buffer_lines: 3, ..config() });
    let (s, token) = controlling(&mut h);
    h.line(s, "SUBSCRIBE OBJECT");
    drop_connection(&mut h, s);
    for i in 0..5 {
        h.event(crate::robot::RobotEvent::ObjectDetected { object: rcp_protocol::ObjectId::new(&format!("rock{i}")).expect("valid name"), x_m: 1.0, y_m: 0.0 });
    }
    let r = h.open();
    let out = h.line(r, &format!("CONNECT operator hoap3 RESUME {token}"));
    let lines = texts(&out, r);
    assert!(lines[0].ends_with(" RESUMED 3 DROPPED 2"), "{lines:?}");
    assert!(lines[1].contains("rock2") && lines[3].contains("rock4"), "the newest are kept: {lines:?}");
}

#[test]
fn control_take_moves_the_lock_and_the_dropped_holder_learns_it_on_resuming() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    let other = h.connected("operator");
    let observer = h.connected("observer");
    assert_eq!(ko_code(&h.line(observer, "CONTROL TAKE"), observer), KoCode::Forbidden);
    drop_connection(&mut h, s);
    let out = h.line(other, "CONTROL TAKE");
    assert_eq!(replies(&out, other)[0].1, ReplyBody::Completed(Some(format!("TAKEN FROM {}", s.0))));
    assert_eq!(texts(&out, observer), [format!("NOTIFY CONTROL TAKEN {} operator", other.0)]);
    assert_eq!(h.core.controller(), Some(other));
    let r = h.open();
    let out = h.line(r, &format!("CONNECT operator hoap3 RESUME {token}"));
    let lines = texts(&out, r);
    assert!(lines[0].ends_with(" RESUMED 1"), "{lines:?}");
    assert_eq!(lines[1], format!("NOTIFY CONTROL TAKEN BY {} operator", other.0));
    assert_eq!(ko_code(&h.line(r, "MOVE WALKING FORWARD 1 STEPS"), r), KoCode::Locked);
    // A profile that may not take control, even though it may control, is refused.
    let mut config = config();
    config.profiles.get_mut("operator").expect("operator").may_take_control = false;
    let mut h = Harness::new(config);
    let _holder = h.controlling();
    let b = h.connected("operator");
    assert_eq!(ko_code(&h.line(b, "CONTROL TAKE"), b), KoCode::Forbidden);
    // With nobody in control, CONTROL TAKE is CONTROL BEGIN.
    let mut h = Harness::new(super::tests::config());
    let c = h.connected("operator");
    assert_eq!(replies(&h.line(c, "CONTROL TAKE"), c)[0].1, ReplyBody::Completed(None));
}

#[test]
fn an_idle_session_is_detached_with_a_word_on_how_to_resume() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    let out = h.advance(Duration::from_secs(61));
    assert_eq!(texts(&out, s), ["NOTIFY SESSION CLOSING idle timeout; RESUME within 300 s keeps the session"]);
    assert!(out.contains(&Action::Close { session: s }), "{out:?}");
    assert_eq!(h.core.controller(), Some(s));
    let r = h.open();
    assert!(texts(&h.line(r, &format!("CONNECT operator hoap3 RESUME {token}")), r)[0].contains(" RESUMED "));
}

#[test]
fn disconnect_and_revocation_end_the_session_at_once() {
    let mut h = Harness::new(config());
    let (s, token) = controlling(&mut h);
    h.line(s, "DISCONNECT");
    assert_eq!(h.core.controller(), None);
    let r = h.open();
    assert_eq!(ko_code(&h.line(r, &format!("CONNECT operator hoap3 RESUME {token}")), r), KoCode::UnknownSession);
    let (t, token) = controlling(&mut h);
    let mut out = Vec::new();
    h.core.close_session(t, CloseReason::Revoked, h.now, &mut out);
    assert_eq!(h.core.controller(), None);
    let q = h.open();
    assert_eq!(ko_code(&h.line(q, &format!("CONNECT operator hoap3 RESUME {token}")), q), KoCode::UnknownSession);
}

#[test]
fn a_dropped_observer_frees_its_slot_and_resumes_only_into_a_free_one() {
    // max_sessions 4: one session of a profile without a secret at once.
    let mut h = Harness::new(GatewayConfig { max_sessions: 4, ..config() });
    let o = h.open();
    let token = token_of(&h.line(o, "CONNECT observer"), o);
    drop_connection(&mut h, o);
    let p = h.connected("observer");
    // The slot is taken again: the dropped observer may not come back beyond the limit.
    let r = h.open();
    assert_eq!(ko_code(&h.line(r, &format!("CONNECT observer RESUME {token}")), r), KoCode::Unavailable);
    h.line(p, "DISCONNECT");
    assert!(texts(&h.line(r, &format!("CONNECT observer RESUME {token}")), r)[0].contains(" PROFILE observer QUERY TOKEN "));
}
