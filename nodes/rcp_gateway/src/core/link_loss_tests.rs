//! The link-loss policy (issue 16, item 5; scheduler rule 9): what the robot does with its motions while the
//! ground is silent, through the whole core.

use rcp_protocol::encode::LinkStatus;
use rcp_protocol::{CommandId, KoCode, ReplyBody};

use super::tests::{config, ko_code, replies, requests, texts, Harness};
use super::*;
use crate::config::LinkLossPolicy;
use crate::robot::{RobotError, RobotEvent};

fn link(status: LinkStatus) -> RobotEvent {
    RobotEvent::Link { status, text: "uplink delay 3.0 s, downlink delay 3.0 s, 0 queued, 0 dropped".into() }
}

/// A walk running and a turn queued behind it, by a controlling session.
fn walk_and_turn(h: &mut Harness) -> (SessionId, CommandId, CommandId) {
    let s = h.controlling();
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 9 STEPS"), s)[0].0;
    h.robot(RobotReply::MotionAccepted { id: walk });
    let turn = replies(&h.line(s, "MOVE TURNING LEFT 10 DEGREES"), s)[0].0;
    (s, walk, turn)
}

fn with(policy: LinkLossPolicy) -> Harness {
    Harness::new(GatewayConfig { on_link_loss: policy, ..config() })
}

#[test]
fn finish_current_lets_the_walk_end_and_holds_the_queue_until_the_link_is_back() {
    let mut h = with(LinkLossPolicy::FinishCurrent);
    let (s, walk, turn) = walk_and_turn(&mut h);
    let out = h.event(link(LinkStatus::Down));
    assert!(requests(&out).is_empty(), "nothing is cancelled: {out:?}");
    let notice = texts(&out, s);
    assert_eq!(notice.len(), 1, "{notice:?}");
    assert!(notice[0].starts_with("NOTIFY LINK DOWN uplink delay 3.0 s"), "{notice:?}");
    assert!(notice[0].ends_with("1 running motion(s) may end, 1 queued wait for the link (on_link_loss: finish_current)"), "{notice:?}");

    // The walk ends as it would have; the turn waits.
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(walk, ReplyBody::Completed(None))]);
    assert!(requests(&out).is_empty(), "the turn waits for the link: {out:?}");
    let out = h.line(s, "QUERY QUEUE");
    assert_eq!(replies(&out, s)[0].1, ReplyBody::Completed(Some(format!("QUEUE [{turn}:QUEUED]"))));
    // A motion sent meanwhile (from the robot side's port) joins the queue and waits too.
    let head = replies(&h.line(s, "MOVE HEAD UP 5 DEGREES"), s);
    assert_eq!(head[0].1, ReplyBody::Queued);
    // A second DOWN sample changes nothing; DEGRADED is a link that carries traffic again.
    assert!(requests(&h.event(link(LinkStatus::Down))).is_empty());
    let out = h.event(link(LinkStatus::Degraded));
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == turn), "{out:?}");
    assert!(texts(&out, s).iter().any(|t| t.starts_with("NOTIFY LINK DEGRADED") && t.ends_with("the queue goes on (2 waiting)")), "{out:?}");
}

#[test]
fn hold_stops_the_running_motions_at_once_and_they_answer_link_lost_without_halting_the_queue() {
    let mut h = with(LinkLossPolicy::Hold);
    let (s, walk, turn) = walk_and_turn(&mut h);
    let head = CommandId(turn.0 + 1);
    assert!(replies(&h.line(s, "COMBINE MOVE HEAD UP 5 DEGREES"), s).is_empty());
    h.robot(RobotReply::MotionAccepted { id: head });

    let out = h.event(link(LinkStatus::Down));
    let mut cancelled = requests(&out);
    cancelled.sort_by_key(|r| format!("{r:?}"));
    assert_eq!(cancelled.len(), 2, "{out:?}");
    assert!(cancelled.contains(&RobotRequest::CancelMotion { id: walk }) && cancelled.contains(&RobotRequest::CancelMotion { id: head }));
    assert!(texts(&out, s)[0].ends_with("stopping 2 running motion(s) at a stable posture, 1 queued wait for the link (on_link_loss: hold)"));

    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Err(RobotError::Cancelled) });
    assert_eq!(ko_code(&out, s), KoCode::LinkLost);
    assert!(texts(&out, s)[0].contains("the ground went silent (on_link_loss: hold)"), "{out:?}");
    assert!(requests(&out).is_empty(), "the turn waits: {out:?}");
    // The head motion ended by itself as the cancel went out: it did what was asked.
    let out = h.robot(RobotReply::MotionFinished { id: head, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(head, ReplyBody::Completed(None))]);

    // Back up: the queue was not aborted by the held walk, and goes on.
    let out = h.event(link(LinkStatus::Up));
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == turn), "{out:?}");
}

#[test]
fn hold_ends_a_grab_waiting_for_its_strategy() {
    let mut h = with(LinkLossPolicy::Hold);
    let s = h.controlling();
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["right_arm".into(), "left_arm".into()]) });
    let out = h.event(link(LinkStatus::Down));
    assert_eq!(ko_code(&out, s), KoCode::LinkLost, "{out:?}");
    assert!(requests(&out).is_empty(), "nothing was moving: {out:?}");
    // Its strategy timeout can no longer start the arm.
    let out = h.advance(std::time::Duration::from_secs(600));
    assert!(requests(&out).is_empty(), "{out:?}");
}

#[test]
fn continue_changes_nothing_and_a_link_that_never_went_down_holds_nothing() {
    let mut h = with(LinkLossPolicy::Continue);
    let (s, walk, turn) = walk_and_turn(&mut h);
    let out = h.event(link(LinkStatus::Down));
    assert_eq!(texts(&out, s), ["NOTIFY LINK DOWN uplink delay 3.0 s, downlink delay 3.0 s, 0 queued, 0 dropped"]);
    let out = h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::StartMotion(goal)] if goal.id == turn), "{out:?}");

    // The default policy: an UP with nothing held says nothing more than the link's state.
    let mut h = Harness::new(config());
    let s = h.controlling();
    assert_eq!(texts(&h.event(link(LinkStatus::Up)), s), ["NOTIFY LINK UP uplink delay 3.0 s, downlink delay 3.0 s, 0 queued, 0 dropped"]);
}
