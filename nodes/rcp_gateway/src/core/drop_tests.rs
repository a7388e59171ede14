//! DROP with a target (issue 16, item 7): the robot says how its arm can put the object there from where it
//! stands; out of reach, the DROP walks (once) to the stance the robot names and asks again; then the strategy
//! dialogue as for a GRAB, the goal carrying the place and the way chosen.

use rcp_protocol::{DropTarget, Motion, ObjectId};

use super::tests::{config, ko_code, replies, requests, result, started_goal, texts, Harness};
use super::*;
use crate::robot::{DropOffer, Strategy};

fn offered() -> Vec<Strategy> {
    vec![Strategy::new("right_arm_inward_90", 0.001913), Strategy::new("right_arm_inward_60", 0.001204)]
}

#[test]
fn a_drop_at_a_reachable_point_asks_which_way_and_goes_where_the_robot_planned() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "DROP OBJECT(antenna) AT 2.5 -0.3");
    let drop = replies(&out, s)[0].0;
    let asked = requests(&out);
    let want = DropTarget::At { x_m: 2.5, y_m: -0.3 };
    assert!(
        matches!(asked.as_slice(), [RobotRequest::ListDropStrategies { object, target, .. }] if object.as_str() == "antenna" && *target == want),
        "{asked:?}"
    );
    let out = h.robot(RobotReply::DropStrategies { id: drop, result: Ok(DropOffer::Here { strategies: offered(), place: [2.5, -0.3, 0.0] }) });
    assert_eq!(texts(&out, s), vec![format!("SELECT STRATEGY FOR {drop} [right_arm_inward_90, right_arm_inward_60]")]);
    assert!(requests(&out).is_empty(), "nothing moves before the choice");
    // The scores are there to decide by.
    let scores = result(&h.line(s, &format!("QUERY STRATEGY {drop}")), s);
    assert_eq!(scores, format!("STRATEGIES FOR {drop} [right_arm_inward_90:0.001913, right_arm_inward_60:0.001204]"));
    let out = h.line(s, &format!("USE STRATEGY FOR {drop} right_arm_inward_60"));
    let goal = started_goal(&out);
    assert_eq!(goal.id, drop);
    assert_eq!(goal.strategy.as_deref(), Some("right_arm_inward_60"));
    assert_eq!(goal.place, Some([2.5, -0.3, 0.0]));
    assert!(matches!(goal.motion, Motion::Drop { .. }));
    let out = h.robot(RobotReply::MotionAccepted { id: drop });
    assert_eq!(replies(&out, s), vec![(drop, ReplyBody::Started)]);
    let out = h.robot(RobotReply::MotionFinished { id: drop, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(drop, ReplyBody::Completed(None))]);
}

#[test]
fn out_of_reach_it_walks_to_the_stance_once_and_starts_once() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let drop = replies(&h.line(s, "DROP OBJECT(antenna) ON OBJECT(drop_site)"), s)[0].0;
    let far = DropOffer::WalkFirst { stand: [2.35, -0.3], place: [2.45, -0.3, 0.0] };
    let out = h.robot(RobotReply::DropStrategies { id: drop, result: Ok(far.clone()) });
    // The walk is a GOTO to the stance, under the DROP's own id.
    let walk = started_goal(&out);
    assert_eq!((walk.id, &walk.motion), (drop, &Motion::GotoPoint { x_m: 2.35, y_m: -0.3 }));
    let out = h.robot(RobotReply::MotionAccepted { id: drop });
    assert_eq!(replies(&out, s), vec![(drop, ReplyBody::Started)]);
    // The walk's end is not the DROP's: it asks again from where it stands.
    let out = h.robot(RobotReply::MotionFinished { id: drop, outcome: Ok(Some("AT 2.350 -0.300 0.0".into())) });
    assert!(replies(&out, s).is_empty(), "{out:?}");
    let target = DropTarget::On(ObjectId::new("drop_site").expect("id"));
    assert!(matches!(requests(&out).as_slice(), [RobotRequest::ListDropStrategies { target: t, .. }] if *t == target));
    // One way: taken at once; STARTED is not said twice.
    let one = vec![Strategy::new("right_arm_inward_90", 0.0019)];
    let out = h.robot(RobotReply::DropStrategies { id: drop, result: Ok(DropOffer::Here { strategies: one, place: [2.46, -0.3, 0.0] }) });
    let goal = started_goal(&out);
    assert_eq!((goal.strategy.as_deref(), goal.place), (Some("right_arm_inward_90"), Some([2.46, -0.3, 0.0])));
    assert!(replies(&h.robot(RobotReply::MotionAccepted { id: drop }), s).is_empty());
    let out = h.robot(RobotReply::MotionFinished { id: drop, outcome: Ok(None) });
    assert_eq!(replies(&out, s), vec![(drop, ReplyBody::Completed(None))]);

    // Still out of reach after the walk: refused, naming the place, and the robot does not walk again.
    let drop = replies(&h.line(s, "DROP OBJECT(antenna) AT 3 0.5"), s)[0].0;
    h.robot(RobotReply::DropStrategies { id: drop, result: Ok(far.clone()) });
    h.robot(RobotReply::MotionAccepted { id: drop });
    h.robot(RobotReply::MotionFinished { id: drop, outcome: Ok(None) });
    let out = h.robot(RobotReply::DropStrategies { id: drop, result: Ok(far) });
    assert!(requests(&out).is_empty(), "walked twice: {out:?}");
    match replies(&out, s).as_slice() {
        [(id, ReplyBody::Ko { code: KoCode::Rejected, text })] if *id == drop => {
            assert!(text.contains("(2.450, -0.300)") && text.contains("still out of"), "{text}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_failed_walk_or_a_refusal_ends_the_drop_with_its_reason_and_stop_ends_the_walk() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let far = DropOffer::WalkFirst { stand: [1.0, 0.55], place: [1.1, 0.7, 0.0] };
    // The gait planner refuses the walk: that is the DROP's answer.
    let drop = replies(&h.line(s, "DROP OBJECT(antenna) AT 1.1 0.7"), s)[0].0;
    h.robot(RobotReply::DropStrategies { id: drop, result: Ok(far.clone()) });
    let refused = RobotError::Rejected { planner: "/gait_planner/goto".into(), reason: "route leaves the corridor".into() };
    let out = h.robot(RobotReply::MotionFinished { id: drop, outcome: Err(refused) });
    assert_eq!(ko_code(&out, s), KoCode::Rejected);
    // The arm planner refuses (nothing held, say).
    let drop = replies(&h.line(s, "DROP OBJECT(antenna) ON OBJECT(drop_site)"), s)[0].0;
    let not_held = RobotError::Rejected { planner: "/arm_planner/list_drop_strategies".into(), reason: "not held".into() };
    let out = h.robot(RobotReply::DropStrategies { id: drop, result: Err(not_held) });
    assert_eq!(ko_code(&out, s), KoCode::Rejected);
    // STOP during the walk cancels it, and the DROP ends interrupted without asking again.
    let drop = replies(&h.line(s, "DROP OBJECT(antenna) AT 1.1 0.7"), s)[0].0;
    h.robot(RobotReply::DropStrategies { id: drop, result: Ok(far) });
    h.robot(RobotReply::MotionAccepted { id: drop });
    let out = h.line(s, "STOP");
    let stop = CommandId(drop.0 + 1);
    assert!(requests(&out).contains(&RobotRequest::CancelMotion { id: drop }), "{out:?}");
    let out = h.robot(RobotReply::MotionFinished { id: drop, outcome: Err(RobotError::Cancelled) });
    assert_eq!(replies(&out, s), vec![(drop, ReplyBody::InterruptedBy(stop))]);
    assert!(!requests(&out).iter().any(|r| matches!(r, RobotRequest::ListDropStrategies { .. })));
}

#[test]
fn a_plain_drop_keeps_its_old_way_no_dialogue() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "DROP OBJECT(antenna)");
    let goal = started_goal(&out);
    assert_eq!((goal.strategy, goal.place), (None, None));
    assert_eq!(ko_code(&h.line(s, &format!("QUERY STRATEGY {}", goal.id)), s), KoCode::NoData);
}
