//! Unit tests of the core's per-connection limits (issue 15): the auth deadline, the unauthenticated half of the
//! slots, bad secrets by session and by peer address, commands in flight, and STOP beside a flood. Same harness
//! as `tests.rs`: time is an argument, the robot's answers are fed in by hand.

use std::time::Duration;

use rcp_protocol::{CommandId, KoCode, ReplyBody};

use super::tests::{config, ko_code, replies, requests, texts, Harness};
use super::{Action, RobotReply, RobotRequest, SessionId};
use crate::config::GatewayConfig;
use crate::robot::ParamValue;

fn closed(out: &[Action], session: SessionId) -> bool {
    out.iter().any(|a| matches!(a, Action::Close { session: s } if *s == session))
}

fn limits() -> GatewayConfig {
    GatewayConfig { max_sessions: 8, auth_timeout_s: 10.0, max_inflight: 2, ..config() }
}

#[test]
fn a_session_that_does_not_connect_in_time_is_told_and_closed() {
    let mut h = Harness::new(limits());
    let idle = h.open();
    let operator = h.open();
    h.now += Duration::from_secs(4);
    let later = h.open();
    assert!(h.line(operator, "CONNECT operator hoap3").iter().any(|a| matches!(a, Action::Send { .. })));
    assert_eq!(h.core.next_deadline(), Some(h.now + Duration::from_secs(6)), "the oldest session's deadline");
    let out = h.advance(Duration::from_secs(6));
    assert_eq!(texts(&out, idle), ["KO RCP NOT_CONNECTED no CONNECT within 10 s; closing"]);
    assert!(closed(&out, idle));
    assert!(!closed(&out, operator), "an authenticated session has no deadline");
    assert!(!closed(&out, later), "a later session has its own deadline");
    let out = h.advance(Duration::from_secs(4));
    assert!(closed(&out, later));
    assert_eq!(h.core.session_count(), 1);
}

#[test]
fn unauthenticated_sessions_hold_at_most_half_the_slots_and_the_oldest_makes_room() {
    let mut h = Harness::new(limits());
    let idle: Vec<SessionId> = (0..4).map(|_| h.open()).collect();
    // A fifth unauthenticated connection: the oldest idle one goes, so an operator always gets in.
    let (operator, out) = h.open_from("192.0.2.1:4000");
    assert_eq!(texts(&out, idle[0]), ["KO RCP UNAVAILABLE 4 connections are waiting for CONNECT; the oldest is closed"]);
    assert!(closed(&out, idle[0]) && idle[1..].iter().all(|s| !closed(&out, *s)));
    let out = h.line(operator, "CONNECT operator hoap3");
    assert!(texts(&out, operator)[0].contains("COMPLETED SESSION"));
    // Authenticated sessions do not count against the half.
    let (_, out) = h.open_from("192.0.2.2:4000");
    assert!(!out.iter().any(|a| matches!(a, Action::Close { .. })), "4 waiting, one authenticated: room for one more");
    assert_eq!(h.core.session_count(), 5);
}

#[test]
fn the_third_bad_secret_closes_the_session() {
    let mut h = Harness::new(limits());
    let s = h.open();
    for n in 1..=3 {
        let out = h.line(s, "CONNECT operator guess");
        assert_eq!(replies(&out, s)[0].1, ReplyBody::Ko { code: KoCode::BadSecret, text: "profile operator needs its secret: CONNECT operator <secret>".into() });
        if n < 3 {
            assert!(!closed(&out, s), "after {n}");
        } else {
            assert_eq!(texts(&out, s)[1], "KO RCP BAD_SECRET 3 wrong secrets; closing");
            assert!(closed(&out, s));
        }
    }
    // Unknown profiles and a second CONNECT are other mistakes: they do not count.
    let s = h.open_from("192.0.2.9:1").0;
    for _ in 0..5 {
        assert_eq!(ko_code(&h.line(s, "CONNECT nobody x"), s), KoCode::UnknownProfile);
    }
}

#[test]
fn further_bad_secrets_from_the_same_address_are_answered_later_doubling() {
    let mut h = Harness::new(GatewayConfig { bad_secret_delay_s: 1.0, bad_secret_max_delay_s: 3.0, ..limits() });
    let first = h.open_from("192.0.2.7:1000").0;
    for _ in 0..3 {
        h.line(first, "CONNECT operator guess");
    }
    // A new connection from the same address, another port: its CONNECT is held for 1 s.
    let s = h.open_from("192.0.2.7:1001").0;
    let out = h.line(s, "CONNECT operator guess");
    assert!(replies(&out, s).is_empty(), "held: {out:?}");
    assert_eq!(h.core.next_deadline(), Some(h.now + Duration::from_secs(1)));
    // One held CONNECT per session: the next is BUSY, answered after the held one (answers keep the lines' order).
    assert!(replies(&h.line(s, "CONNECT operator again"), s).is_empty());
    assert!(replies(&h.advance(Duration::from_millis(999)), s).is_empty());
    let out = h.advance(Duration::from_millis(1));
    let got = replies(&out, s);
    assert_eq!(got[0].1, ReplyBody::Ko { code: KoCode::BadSecret, text: "profile operator needs its secret: CONNECT operator <secret>".into() });
    assert!(matches!(&got[1].1, ReplyBody::Ko { code: KoCode::Busy, .. }), "{got:?}");
    // The next one waits twice as long; another address is not held at all, and a session without a secret is
    // not either.
    h.line(s, "CONNECT operator guess");
    assert!(replies(&h.advance(Duration::from_millis(1999)), s).is_empty());
    assert_eq!(replies(&h.advance(Duration::from_millis(1)), s).len(), 1, "after 2 s");
    let other = h.open_from("198.51.100.1:1").0;
    assert_eq!(ko_code(&h.line(other, "CONNECT operator guess"), other), KoCode::BadSecret);
    let observer = h.open_from("192.0.2.7:1002").0;
    assert!(texts(&h.line(observer, "CONNECT observer"), observer)[0].contains("COMPLETED SESSION"));
    // The right secret waits its turn (the cap, 3 s), then is accepted and forgives the address.
    let s = h.open_from("192.0.2.7:1003").0;
    assert!(replies(&h.line(s, "CONNECT operator hoap3"), s).is_empty());
    let out = h.advance(Duration::from_secs(3));
    assert!(texts(&out, s)[0].contains("COMPLETED SESSION"), "{out:?}");
    let s = h.open_from("192.0.2.7:1004").0;
    assert_eq!(ko_code(&h.line(s, "CONNECT operator guess"), s), KoCode::BadSecret, "answered at once again");
}

#[test]
fn commands_waiting_on_the_robot_are_bounded_per_session_and_stop_is_never_busy() {
    let mut h = Harness::new(limits());
    let observer = h.connected("observer");
    let operator = h.controlling();
    let out1 = h.line(observer, "QUERY PARAM step_length");
    let out2 = h.line(observer, "QUERY PARAM step_length");
    let ids: Vec<CommandId> = requests(&[out1, out2].concat())
        .into_iter()
        .map(|r| match r {
            RobotRequest::GetParam { id, .. } => id,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(h.core.inflight(observer), 2);
    // The third waits behind the first two's answers (reply order), then is BUSY; nothing more goes to the robot.
    let out = h.line(observer, "QUERY PARAM step_length");
    assert!(requests(&out).is_empty());
    // Another session has its own budget; STOP is never counted nor refused.
    assert_eq!(requests(&h.line(operator, "SET step_length 0.03")).len(), 1);
    let out = h.line(operator, "DIRECT STOP");
    assert!(matches!(requests(&out)[..], [RobotRequest::StopRobot { .. }]), "{out:?}");
    let out = h.robot(RobotReply::Param { id: ids[0], result: Ok(ParamValue::Float(0.03)) });
    let got = replies(&out, observer);
    assert_eq!(got.len(), 1, "{got:?}");
    let out = h.robot(RobotReply::Param { id: ids[1], result: Ok(ParamValue::Float(0.03)) });
    let got = replies(&out, observer);
    assert!(matches!(&got[1].1, ReplyBody::Ko { code: KoCode::Busy, .. }), "{got:?}");
    assert_eq!(h.core.inflight(observer), 0);
    let out = h.line(observer, "QUERY PARAM step_length");
    assert_eq!(requests(&out).len(), 1, "room again once answered");
}

#[test]
fn every_connect_is_redacted_in_the_transcript_and_each_session_says_where_it_came_from() {
    let mut h = Harness::new(limits());
    let (s, out) = h.open_from("192.0.2.5:40312");
    assert!(matches!(out[0], Action::Opened { session, peer, subject: None } if session == s && peer.to_string() == "192.0.2.5:40312"));
    for (typed, recorded) in [
        ("connect   operator hoap3", "connect operator ***"),
        ("CONECT operator hoap3", "CONECT operator ***"),
        ("CONNECT operator hoap3 RESUME 0af3", "CONNECT operator *** RESUME ***"),
        ("CONNECT operator hoap3 extra", "CONNECT operator *** ***"),
    ] {
        let out = h.line(s, typed);
        let text = out.iter().find_map(|a| match a {
            Action::Received { text, .. } => Some(text.clone()),
            _ => None,
        });
        assert_eq!(text.as_deref(), Some(recorded), "{typed:?}");
        // Nor does the answer quote it (a parse error names the words it stumbled on).
        assert!(texts(&out, s).iter().all(|t| !t.contains("hoap3") && !t.contains("0af3")), "{typed:?}: {out:?}");
    }
}

#[test]
fn sessions_without_a_secret_hold_at_most_a_quarter_of_the_slots_so_an_operator_always_gets_in() {
    // Eight slots: at most two observers (no secret), at most four waiting for CONNECT.
    let mut h = Harness::new(limits());
    let observers: Vec<SessionId> = (0..3).map(|_| h.open()).collect();
    for s in &observers[..2] {
        assert!(texts(&h.line(*s, "CONNECT observer"), *s)[0].contains("COMPLETED SESSION"));
    }
    let out = h.line(observers[2], "CONNECT observer");
    assert_eq!(ko_code(&out, observers[2]), KoCode::Unavailable);
    assert!(texts(&out, observers[2])[0].contains("sessions of profiles without a secret"), "{:?}", texts(&out, observers[2]));
    assert!(!h.core.sessions.is_connected(observers[2]), "refused: still waiting for CONNECT, so rule 1 may close it");
    // Two more waiting for CONNECT and the operator's own: 2 observers + 4 waiting of 8 slots.
    let _waiting: Vec<SessionId> = (0..2).map(|_| h.open()).collect();
    let operator = h.open();
    assert_eq!(h.core.session_count(), 6);
    assert!(texts(&h.line(operator, "CONNECT operator hoap3"), operator)[0].contains("COMPLETED SESSION"));
    // An observer that leaves makes room for the next.
    h.line(observers[0], "DISCONNECT");
    assert!(texts(&h.line(observers[2], "CONNECT observer"), observers[2])[0].contains("COMPLETED SESSION"));
}

fn certified(h: &mut Harness, subject: &str, profile: Option<&str>) -> (SessionId, Vec<Action>) {
    let mut out = Vec::new();
    let certificate = super::Certificate { subject: subject.into(), profile: profile.map(str::to_owned) };
    let session = h.core.open_certified_session(h.now, "192.0.2.9:50001".parse().expect("peer"), certificate, &mut out);
    (session, out)
}

#[test]
fn a_certificate_mapped_to_a_profile_stands_for_its_secret_and_nothing_more() {
    let mut h = Harness::new(limits());
    let (s, out) = certified(&mut h, "CN=alice,O=Ground", Some("operator"));
    assert!(
        matches!(&out[0], Action::Opened { session, subject: Some(subject), .. } if *session == s && subject == "CN=alice,O=Ground"),
        "{out:?}"
    );
    let greeting = texts(&out, s);
    assert!(greeting[0].ends_with("; your certificate is profile operator: CONNECT operator"), "{greeting:?}");
    assert!(texts(&h.line(s, "CONNECT operator"), s)[0].starts_with("OK COMMAND 1 COMPLETED SESSION 1 PROFILE operator CONTROL TOKEN "));
    // A certificate mapped to the observer profile gives no way into the operator's without its secret.
    let (o, _) = certified(&mut h, "CN=bob", Some("observer"));
    let got = replies(&h.line(o, "CONNECT operator"), o);
    assert!(matches!(&got[0].1, ReplyBody::Ko { code: KoCode::BadSecret, .. }), "{got:?}");
    assert!(texts(&h.line(o, "CONNECT operator hoap3"), o)[0].contains("COMPLETED SESSION"), "the secret still works");
    // A verified certificate that maps to nothing: CONNECT as on the plain port.
    let (n, out) = certified(&mut h, "CN=carol", None);
    assert!(!texts(&out, n)[0].contains("your certificate"));
    let got = replies(&h.line(n, "CONNECT operator"), n);
    assert!(matches!(&got[0].1, ReplyBody::Ko { code: KoCode::BadSecret, .. }), "{got:?}");
}

#[test]
fn a_session_whose_certificate_is_revoked_is_told_and_loses_control() {
    let mut h = Harness::new(limits());
    let (s, _) = certified(&mut h, "CN=alice", Some("operator"));
    h.line(s, "CONNECT operator");
    h.line(s, "CONTROL BEGIN");
    let watcher = h.connected("observer");
    h.line(watcher, "SUBSCRIBE CONTROL");
    let mut out = Vec::new();
    h.core.close_session(s, super::CloseReason::Revoked, h.now, &mut out);
    assert_eq!(texts(&out, s), ["NOTIFY SESSION CLOSING certificate revoked"]);
    assert!(closed(&out, s));
    assert!(texts(&out, watcher).iter().any(|t| t.contains("CONTROL RELEASED") && t.contains("REVOKED")), "{out:?}");
}
