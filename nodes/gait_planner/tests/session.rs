//! A request executed over a fake clock: GOTO primitives chained without a joint jump, feedback
//! counting requested steps, and a cancel that ends the request in double support.

mod common;

use gait_planner::goto::{plan_goto, Corridor, GotoTarget, NavParams, Primitive};
use gait_planner::session::{body_from_pelvis, Session, Tick};
use gait_planner::{Plan, Pose2, StartState, Support};

const TICK_S: f64 = 0.02;

fn corridor() -> Corridor {
    Corridor { x_min_m: -0.5, x_max_m: 4.0, y_min_m: -0.6, y_max_m: 0.6, walls: Vec::new() }
}

/// Runs a session to the end; returns the trajectories sent and the last tick.
fn run(mut session: Session, first: Plan, cancel_at_s: Option<f64>) -> (Vec<Plan>, Tick) {
    let planner = common::planner();
    let mut sent = vec![first];
    let mut now = 0.0;
    let mut last_done = 0;
    loop {
        now += TICK_S;
        if cancel_at_s.is_some_and(|t| (now - t).abs() < TICK_S / 2.0) {
            sent.push(session.cancel(&planner, now).expect("continuation"));
        }
        match session.tick(now) {
            Tick::Running { steps_done, steps_total } => {
                assert!(steps_done >= last_done && steps_done <= steps_total);
                last_done = steps_done;
            }
            Tick::Next { plan, steps_done, .. } => {
                let prev = sent.last().and_then(|p| p.samples.last()).expect("previous plan");
                for (a, b) in plan.samples[0].positions_rad.iter().zip(&prev.positions_rad) {
                    assert!((a - b).abs() < 1e-9, "joint jump between chained plans");
                }
                last_done = steps_done;
                sent.push(*plan);
            }
            done @ Tick::Finished { .. } => return (sent, done),
        }
        assert!(now < 600.0, "session never finished");
    }
}

#[test]
fn a_goto_route_runs_to_its_planned_pose() {
    let planner = common::planner();
    let params = planner.params().clone();
    let pelvis = Pose2::new(0.1, 0.0, 0.0);
    let body = body_from_pelvis(&params, &pelvis);
    let target = GotoTarget::Object { x_m: 1.0, y_m: 0.3, radius_m: 0.03 };
    let route = plan_goto(&body, &target, &corridor(), &[], &NavParams::default(), &params).expect("route");
    let (session, first) =
        Session::start(&planner, &route.primitives, &StartState::nominal(&params), &common::hold(), pelvis, 0.0)
            .expect("all primitives plan");
    let total = session.steps_total();
    let (sent, end) = run(session, first, None);
    assert_eq!(sent.len(), route.primitives.len());
    let Tick::Finished { planned_pose, steps_done, cancelled } = end else { unreachable!() };
    assert!(!cancelled);
    assert_eq!(steps_done, total);
    // The pelvis ends where the route's body pose says, less the CoM offset.
    let expect = gait_planner::session::pelvis_from_body(&params, &route.final_pose);
    assert!(planned_pose.distance_to(&expect) < 3e-3, "{planned_pose:?} vs {expect:?}");
}

#[test]
fn cancel_mid_walk_ends_the_request_in_double_support() {
    let planner = common::planner();
    let params = planner.params().clone();
    let walk = [Primitive::Walk { steps: 8, step_length_m: params.step_length_m }, Primitive::Turn { angle_rad: 1.0 }];
    let (session, first) =
        Session::start(&planner, &walk, &StartState::nominal(&params), &common::hold(), Pose2::default(), 0.0)
            .expect("plans");
    let (sent, end) = run(session, first, Some(2.0));
    let Tick::Finished { planned_pose, steps_done, cancelled } = end else { unreachable!() };
    assert!(cancelled);
    assert!(steps_done > 0 && steps_done < 8, "{steps_done} steps");
    let last = sent.last().and_then(|p| p.samples.last()).expect("samples");
    assert_eq!(last.support, Support::Double);
    // The robot stopped after the steps it counted.
    assert!((planned_pose.x_m - steps_done as f64 * params.step_length_m).abs() < 3e-3, "{planned_pose:?}");
}
