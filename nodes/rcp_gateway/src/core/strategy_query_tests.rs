//! QUERY STRATEGY (issue 16, item 7): the strategies the robot offered a GRAB, with their scores, best first, for
//! the operator deciding the strategy dialogue, and after it; a clear KO for a command offered none (yet).

use super::tests::{config, ko_code, replies, result, Harness};
use super::*;
use crate::robot::Strategy;

#[test]
fn the_offered_strategies_come_with_their_scores_during_and_after_the_dialogue() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
    // Before the robot has answered: not yet, and why.
    let out = h.line(s, &format!("QUERY STRATEGY {grab}"));
    assert_eq!(ko_code(&out, s), KoCode::NoData);
    let offered = vec![Strategy::new("right_arm", 0.002_134), Strategy::new("left_arm", 0.001_702)];
    h.robot(RobotReply::Strategies { id: grab, result: Ok(offered) });
    let want = format!("STRATEGIES FOR {grab} [right_arm:0.002134, left_arm:0.001702]");
    assert_eq!(result(&h.line(s, &format!("QUERY STRATEGY {grab}")), s), want);
    // An observer may ask too: it is a query.
    let o = h.connected("observer");
    assert_eq!(result(&h.line(o, &format!("query strategy {grab}")), o), want);
    // After the choice and the GRAB's end, the offer is still known.
    h.line(s, &format!("USE STRATEGY FOR {grab} left_arm"));
    h.robot(RobotReply::MotionFinished { id: grab, outcome: Ok(None) });
    assert_eq!(result(&h.line(s, &format!("QUERY STRATEGY {grab}")), s), want);
}

#[test]
fn a_command_offered_nothing_is_refused_and_only_the_latest_offers_are_kept() {
    let mut h = Harness::new(config());
    let s = h.controlling();
    let out = h.line(s, "QUERY STRATEGY 999");
    assert_eq!(ko_code(&out, s), KoCode::NoData);
    let walk = replies(&h.line(s, "MOVE WALKING FORWARD 2 STEPS"), s)[0].0;
    assert_eq!(ko_code(&h.line(s, &format!("QUERY STRATEGY {walk}")), s), KoCode::NoData);
    h.robot(RobotReply::MotionFinished { id: walk, outcome: Ok(None) });
    // A single strategy is taken at once, and still answers the query; a score the robot did not give is nan.
    let mut grabs = Vec::new();
    for _ in 0..=scheduler::OFFERS_KEPT {
        let grab = replies(&h.line(s, "GRAB OBJECT(antenna)"), s)[0].0;
        h.robot(RobotReply::Strategies { id: grab, result: Ok(vec!["right_arm".into()]) });
        h.robot(RobotReply::MotionFinished { id: grab, outcome: Ok(None) });
        grabs.push(grab);
    }
    let last = grabs[grabs.len() - 1];
    assert_eq!(result(&h.line(s, &format!("QUERY STRATEGY {last}")), s), format!("STRATEGIES FOR {last} [right_arm:nan]"));
    assert_eq!(ko_code(&h.line(s, &format!("QUERY STRATEGY {}", grabs[0])), s), KoCode::NoData, "the oldest offer was let go");
}
