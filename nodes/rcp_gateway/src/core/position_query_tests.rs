//! The robot's side of the positioning dialogue (issue 16, item 6): it asks the controlling session for a fix
//! while its estimate's confidence is low, at most once per interval, and the operator's POSITION answers it.

use std::time::Duration;

use rcp_protocol::ReplyBody;

use super::tests::{config, replies, requests, texts, Harness};
use super::*;
use crate::robot::PoseEstimate;

fn harness() -> Harness {
    Harness::new(GatewayConfig { position_query_interval_s: 30.0, ..config() })
}

fn unsure(h: &mut Harness, confidence: f64) {
    h.view.pose = Some(PoseEstimate { x_m: 1.25, y_m: -0.5, confidence });
}

/// What the robot side does at `h.now + by`, as the server's alarm runs it: the position check, then the tick.
fn after(h: &mut Harness, by: Duration) -> Vec<Action> {
    h.now += by;
    let mut out = Vec::new();
    h.core.check_position(&h.view, h.now, &mut out);
    h.core.tick(h.now, &mut out);
    out
}

#[test]
fn a_low_confidence_makes_the_robot_ask_the_controlling_session_once_per_interval() {
    let mut h = harness();
    let observer = h.connected("observer");
    let s = h.controlling();
    assert_eq!(h.core.position_check_due, Some(h.now), "a check is due once a session holds control");
    assert!(h.core.next_deadline().is_some_and(|d| d <= h.now));
    assert!(texts(&after(&mut h, Duration::ZERO), s).is_empty(), "confidence 0.8 is above 0.5: no question");

    unsure(&mut h, 0.3);
    let out = after(&mut h, Duration::from_secs(1));
    assert_eq!(texts(&out, s), ["QUERY POSITION 1.250 -0.500 0.300"]);
    assert!(texts(&out, observer).is_empty(), "only the controlling session is asked");
    // Not again within the interval, however often the robot looks.
    for _ in 0..29 {
        assert!(texts(&after(&mut h, Duration::from_secs(1)), s).is_empty());
    }
    assert_eq!(texts(&after(&mut h, Duration::from_secs(1)), s), ["QUERY POSITION 1.250 -0.500 0.300"]);

    // The operator's answer is a POSITION like any: fused with the estimate, and the robot takes it.
    let out = h.line(s, "POSITION 1.3 -0.5 0.9");
    let id = match requests(&out).as_slice() {
        [RobotRequest::SetPose { id, fix }] => {
            assert!(fix.confidence > 0.9, "{fix:?}");
            *id
        }
        other => panic!("{other:?}"),
    };
    unsure(&mut h, 0.95);
    let out = h.robot(RobotReply::PoseSet { id, result: Ok(()) });
    // Fused: the surer fix moves the vague estimate (x 1.25) almost all the way to its 1.3.
    assert!(matches!(&replies(&out, s)[0].1, ReplyBody::Completed(Some(r)) if r.starts_with("POSITION 1.300 -0.500 0.9")), "{out:?}");
    assert!(texts(&after(&mut h, Duration::from_secs(40)), s).is_empty(), "sure again: no question");
}

#[test]
fn nobody_in_control_no_question_and_zero_turns_it_off() {
    let mut h = harness();
    unsure(&mut h, 0.1);
    let s = h.connected("operator");
    assert!(texts(&after(&mut h, Duration::from_secs(5)), s).is_empty(), "nobody holds control");
    assert_eq!(h.core.position_check_due, None, "nothing to look at");
    assert!(replies(&h.line(s, "CONTROL BEGIN"), s)[0].1 == ReplyBody::Completed(None));
    assert_eq!(texts(&after(&mut h, Duration::ZERO), s), ["QUERY POSITION 1.250 -0.500 0.100"]);
    // Control ended: the robot stops looking.
    h.line(s, "CONTROL END");
    assert!(texts(&after(&mut h, Duration::from_secs(40)), s).is_empty());
    assert_eq!(h.core.position_check_due, None);

    let mut h = Harness::new(GatewayConfig { position_query_below: 0.0, ..config() });
    unsure(&mut h, 0.0);
    let s = h.controlling();
    assert!(texts(&after(&mut h, Duration::from_secs(5)), s).is_empty(), "0 means never");
}
