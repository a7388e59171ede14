//! RCP motions as the planners' action goals, and the planners' feedback and results as the gateway's progress
//! and outcomes. Pure conversions, one trait implementation per action.

use rcp_msgs::rcp::{
    DropAction, DropGoal, GoToAction, GoToGoal, GrabAction, GrabGoal, MoveHeadAction, MoveHeadGoal, TurnAction, TurnGoal,
    WalkAction, WalkGoal,
};
use rcp_msgs::geometry_msgs::Point;
use rcp_msgs::RosAction;
use rcp_protocol::command::{HeadDirection, TurnDirection, WalkDirection};
use rcp_protocol::Motion;

use super::names;
use crate::robot::MotionGoal;

/// The goal of one of the six actions.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionGoal {
    Walk(WalkGoal),
    Turn(TurnGoal),
    GoTo(GoToGoal),
    Grab(GrabGoal),
    Drop(DropGoal),
    MoveHead(MoveHeadGoal),
}

impl ActionGoal {
    /// The goal for an RCP motion (scenario frame = odom frame, so points pass unchanged).
    pub fn from_motion(goal: &MotionGoal) -> Self {
        match &goal.motion {
            Motion::Walk { direction, steps } => {
                let steps = i32::try_from(*steps).unwrap_or(i32::MAX);
                ActionGoal::Walk(WalkGoal { steps: if *direction == WalkDirection::Backward { -steps } else { steps } })
            }
            Motion::Turn { direction, degrees } => ActionGoal::Turn(TurnGoal {
                angle_deg: if *direction == TurnDirection::Right { -degrees } else { *degrees },
            }),
            Motion::Head { direction, degrees } => {
                // The action's tilt is positive down (rotation about +y), its pan positive left.
                let (pan_deg, tilt_deg) = match direction {
                    HeadDirection::Up => (0.0, -degrees),
                    HeadDirection::Down => (0.0, *degrees),
                    HeadDirection::Left => (*degrees, 0.0),
                    HeadDirection::Right => (-degrees, 0.0),
                };
                ActionGoal::MoveHead(MoveHeadGoal { relative: true, pan_deg, tilt_deg })
            }
            Motion::GotoObject { object } => {
                ActionGoal::GoTo(GoToGoal { object_id: object.as_str().to_owned(), x_m: 0.0, y_m: 0.0 })
            }
            Motion::GotoPoint { x_m, y_m } => ActionGoal::GoTo(GoToGoal { object_id: String::new(), x_m: *x_m, y_m: *y_m }),
            Motion::Grab { object } => ActionGoal::Grab(GrabGoal {
                object_id: object.as_str().to_owned(),
                strategy: goal.strategy.clone().unwrap_or_default(),
            }),
            Motion::Drop { object, .. } => ActionGoal::Drop(DropGoal {
                object_id: object.as_str().to_owned(),
                use_place_position: goal.place.is_some(),
                place_position: goal.place.map(|[x, y, z]| Point { x, y, z }).unwrap_or_default(),
                strategy: goal.strategy.clone().unwrap_or_default(),
            }),
        }
    }

    /// The action's name.
    pub fn action_name(&self) -> &'static str {
        match self {
            ActionGoal::Walk(_) => names::WALK,
            ActionGoal::Turn(_) => names::TURN,
            ActionGoal::GoTo(_) => names::GOTO,
            ActionGoal::Grab(_) => names::GRAB,
            ActionGoal::Drop(_) => names::DROP,
            ActionGoal::MoveHead(_) => names::MOVE_HEAD,
        }
    }
}

/// How a result reads: whether the planner says it succeeded, its reason, and the text for COMPLETED.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultSummary {
    pub success: bool,
    pub reason: String,
    pub completed: Option<String>,
}

/// What the gateway needs to know of an action beyond its types.
pub trait MotionAction: RosAction {
    /// Progress 0..1 and its words.
    fn progress(feedback: &Self::Feedback) -> (f64, String);
    /// The result's meaning.
    fn summary(result: &Self::Result) -> ResultSummary;
}

fn steps_progress(done: i32, total: i32) -> (f64, String) {
    let fraction = if total > 0 { (f64::from(done) / f64::from(total)).clamp(0.0, 1.0) } else { 0.0 };
    (fraction, format!("step {done} of {total}"))
}

fn pose_text(x_m: f64, y_m: f64, yaw_rad: f64) -> Option<String> {
    Some(format!("AT {x_m:.3} {y_m:.3} {:.1}", yaw_rad.to_degrees()))
}

fn phase_progress(phase: &str, progress: f32) -> (f64, String) {
    let fraction = f64::from(progress);
    (if fraction.is_finite() { fraction.clamp(0.0, 1.0) } else { 0.0 }, phase.to_owned())
}

impl MotionAction for WalkAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        steps_progress(f.steps_done, f.steps_total)
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary { success: r.success, reason: r.reason.clone(), completed: pose_text(r.x_m, r.y_m, r.yaw_rad) }
    }
}

impl MotionAction for TurnAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        steps_progress(f.steps_done, f.steps_total)
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary { success: r.success, reason: r.reason.clone(), completed: pose_text(r.x_m, r.y_m, r.yaw_rad) }
    }
}

impl MotionAction for GoToAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        let (fraction, text) = steps_progress(f.steps_done, f.steps_total);
        (fraction, format!("{text}, {:.2} m to go", f.distance_remaining_m))
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary { success: r.success, reason: r.reason.clone(), completed: pose_text(r.x_m, r.y_m, r.yaw_rad) }
    }
}

impl MotionAction for GrabAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        phase_progress(&f.phase, f.progress)
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary {
            success: r.success,
            reason: r.reason.clone(),
            completed: Some(format!("ARM {} STRATEGY {}", or_dash(&r.arm), or_dash(&r.strategy))),
        }
    }
}

impl MotionAction for DropAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        phase_progress(&f.phase, f.progress)
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary { success: r.success, reason: r.reason.clone(), completed: Some(format!("ARM {}", or_dash(&r.arm))) }
    }
}

impl MotionAction for MoveHeadAction {
    fn progress(f: &Self::Feedback) -> (f64, String) {
        phase_progress("moving", f.progress)
    }
    fn summary(r: &Self::Result) -> ResultSummary {
        ResultSummary {
            success: r.success,
            reason: r.reason.clone(),
            completed: Some(format!("HEAD {:.1} {:.1}", r.pan_rad.to_degrees(), r.tilt_rad.to_degrees())),
        }
    }
}

fn or_dash(s: &str) -> &str {
    if s.is_empty() {
        "-"
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_msgs::rcp::{GrabFeedback, GrabResult, WalkFeedback, WalkResult};
    use rcp_protocol::{CommandId, ObjectId};

    fn goal(motion: Motion) -> MotionGoal {
        MotionGoal::plain(CommandId(1), motion)
    }

    #[test]
    fn motions_become_goals_with_the_actions_sign_conventions() {
        let walk = |direction, steps| ActionGoal::from_motion(&goal(Motion::Walk { direction, steps }));
        assert_eq!(walk(WalkDirection::Forward, 2), ActionGoal::Walk(WalkGoal { steps: 2 }));
        assert_eq!(walk(WalkDirection::Backward, 3), ActionGoal::Walk(WalkGoal { steps: -3 }));
        assert_eq!(walk(WalkDirection::Forward, u32::MAX), ActionGoal::Walk(WalkGoal { steps: i32::MAX }));
        let turn = |direction| ActionGoal::from_motion(&goal(Motion::Turn { direction, degrees: 30.0 }));
        assert_eq!(turn(TurnDirection::Left), ActionGoal::Turn(TurnGoal { angle_deg: 30.0 }));
        assert_eq!(turn(TurnDirection::Right), ActionGoal::Turn(TurnGoal { angle_deg: -30.0 }));
        let head = |direction| match ActionGoal::from_motion(&goal(Motion::Head { direction, degrees: 10.0 })) {
            ActionGoal::MoveHead(g) => {
                assert!(g.relative);
                (g.pan_deg, g.tilt_deg)
            }
            other => panic!("{other:?}"),
        };
        assert_eq!(head(HeadDirection::Up), (0.0, -10.0));
        assert_eq!(head(HeadDirection::Down), (0.0, 10.0));
        assert_eq!(head(HeadDirection::Left), (10.0, 0.0));
        assert_eq!(head(HeadDirection::Right), (-10.0, 0.0));
    }

    #[test]
    fn object_goals_carry_the_id_and_grab_its_strategy() {
        let antenna = ObjectId::new("antenna").expect("valid id");
        let g = ActionGoal::from_motion(&goal(Motion::GotoObject { object: antenna.clone() }));
        assert_eq!(g, ActionGoal::GoTo(GoToGoal { object_id: "antenna".into(), x_m: 0.0, y_m: 0.0 }));
        assert_eq!(g.action_name(), "/gait_planner/goto");
        let p = ActionGoal::from_motion(&goal(Motion::GotoPoint { x_m: 2.0, y_m: -0.5 }));
        assert_eq!(p, ActionGoal::GoTo(GoToGoal { object_id: String::new(), x_m: 2.0, y_m: -0.5 }));
        let mut grab = goal(Motion::Grab { object: antenna.clone() });
        assert_eq!(ActionGoal::from_motion(&grab), ActionGoal::Grab(GrabGoal { object_id: "antenna".into(), strategy: String::new() }));
        grab.strategy = Some("left_arm".into());
        let g = ActionGoal::from_motion(&grab);
        assert_eq!(g, ActionGoal::Grab(GrabGoal { object_id: "antenna".into(), strategy: "left_arm".into() }));
        assert_eq!(g.action_name(), "/arm_planner/grab");
        let d = ActionGoal::from_motion(&goal(Motion::Drop { object: antenna.clone(), target: None }));
        assert!(matches!(&d, ActionGoal::Drop(g) if g.object_id == "antenna" && !g.use_place_position && g.strategy.is_empty()));
        assert_eq!(d.action_name(), "/arm_planner/drop");
        // A DROP with a target goes where the robot planned it, the way chosen.
        let target = Some(rcp_protocol::DropTarget::On(ObjectId::new("drop_site").expect("valid id")));
        let mut drop = goal(Motion::Drop { object: antenna, target });
        drop.strategy = Some("right_arm_inward_90".into());
        drop.place = Some([2.5, -0.3, 0.005]);
        let ActionGoal::Drop(g) = ActionGoal::from_motion(&drop) else { panic!("not a drop") };
        assert!(g.use_place_position && g.strategy == "right_arm_inward_90");
        assert_eq!((g.place_position.x, g.place_position.y, g.place_position.z), (2.5, -0.3, 0.005));
    }

    #[test]
    fn feedback_and_results_read_as_progress_and_completion() {
        assert_eq!(WalkAction::progress(&WalkFeedback { steps_done: 1, steps_total: 4 }), (0.25, "step 1 of 4".into()));
        assert_eq!(WalkAction::progress(&WalkFeedback { steps_done: 3, steps_total: 0 }).0, 0.0);
        let (f, text) = GrabAction::progress(&GrabFeedback { phase: "approach".into(), progress: 1.5 });
        assert_eq!((f, text.as_str()), (1.0, "approach"));
        assert_eq!(GrabAction::progress(&GrabFeedback { phase: "lift".into(), progress: f32::NAN }).0, 0.0);
        let s = WalkAction::summary(&WalkResult { success: true, x_m: 0.1, y_m: 0.0, yaw_rad: 0.0, ..Default::default() });
        assert_eq!(s, ResultSummary { success: true, reason: String::new(), completed: Some("AT 0.100 0.000 0.0".into()) });
        let s = GrabAction::summary(&GrabResult { success: false, reason: "out of reach".into(), ..Default::default() });
        assert!(!s.success);
        assert_eq!(s.reason, "out of reach");
    }
}
