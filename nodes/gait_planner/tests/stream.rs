//! The streaming timeline without DDS: chunks that cover a plan, delays noted and bounded, the robot's answers
//! classified, and — the reason the streamer exists — a stop continuation the robot accepts wherever the robot
//! really is and however late the message comes. The robot here is the simulator's own trajectory validation
//! (`joint_state_sim::trajectory::ActiveTrajectory::accept`), fed the messages the node would publish.

mod common;

use gait_planner::convert::{self, Window};
use gait_planner::session::Session;
use gait_planner::stream::{locate, stop_join, MeasuredJoints, RobotAnswer, StreamConfig, Streamer, Verdict};
use gait_planner::{GaitPlanner, JointVector, Motion, Plan, Pose2, StartState, JOINT_NAMES};
use joint_state_sim::convert::trajectory_request;
use joint_state_sim::trajectory::{ActiveTrajectory, JointSpec};
use rcp_common::clock::time_from_ns;

const S: i64 = 1_000_000_000;

fn cfg() -> StreamConfig {
    StreamConfig { lead_s: 0.05, chunk_s: 0.0, overlap_s: 1.0, tick_s: 0.02, max_delay_s: 0.5 }
}

fn specs(planner: &GaitPlanner) -> Vec<JointSpec> {
    JOINT_NAMES
        .iter()
        .zip(&planner.limits().joints)
        .map(|(name, l)| JointSpec { name: (*name).to_owned(), lower: l.lower_rad, upper: l.upper_rad, max_velocity: l.velocity_rad_s })
        .collect()
}

/// A walk of `steps` from the walking posture, and its session.
fn walk(planner: &GaitPlanner, steps: u32) -> (Session, Plan) {
    let params = planner.params().clone();
    let posture = planner.plan(&Motion::forward(1, &params), &StartState::nominal(&params), &common::hold()).expect("plan");
    let q = posture.samples[0].positions_rad;
    let start = StartState::from_joints(planner.geometry(), &q).expect("start");
    let primitive = gait_planner::goto::Primitive::Walk { steps, step_length_m: params.step_length_m };
    Session::start(planner, &[primitive], &start, &q, Pose2::default(), 0.0).expect("session")
}

/// The joints the robot has `t_s` into `plan` (it follows the plan's samples; past the end it stands at the last).
fn on_plan(plan: &Plan, t_s: f64) -> JointVector {
    plan.samples[plan.sample_index_at(t_s)].positions_rad
}

/// A streamer whose plan started at node time 0 on the robot.
fn anchored(plan: Plan) -> Streamer {
    let mut streamer = Streamer::new(cfg(), plan);
    let window = streamer.fresh();
    streamer.record("0.000000000".into(), 0, &window);
    streamer.anchor(0, 0);
    streamer
}

#[test]
fn a_stop_is_accepted_wherever_the_robot_is_and_however_late_it_arrives() {
    let planner = common::planner();
    let specs = specs(&planner);
    let (_, plan) = walk(&planner, 6);
    let mut checked = 0;
    // The robot runs `error_s` behind (or ahead of) the node's idea of the plan's time: the anchor is off by
    // a scheduling delay, as under load. The stop then reaches it `delay_s` after it was sent.
    for error_s in [-0.15, -0.05, 0.0, 0.05, 0.15] {
        for delay_s in [0.0, 0.02, 0.1, 0.25, 0.5] {
            let mut now_s = 0.3;
            while now_s < plan.duration_s() - 0.3 {
                let (mut session, first) = walk(&planner, 6);
                let mut streamer = anchored(first);
                let now_ns = (now_s * 1e9) as i64;
                let robot_s = now_s - error_s;
                // The last joint state left the robot 10 ms ago.
                let measured = MeasuredJoints { q: on_plan(&plan, robot_s - 0.01), stamp_ns: now_ns - S / 100 };
                let stop = streamer.stop(&mut session, &planner, now_ns, Some(&measured)).expect("continuation");
                let msg = convert::trajectory(streamer.plan(), &stop.window, time_from_ns(now_ns));
                let arrival_ns = now_ns + (delay_s * 1e9) as i64;
                let current = on_plan(&plan, robot_s + delay_s);
                let taken = ActiveTrajectory::accept(&trajectory_request(&msg), &specs, &current, arrival_ns);
                assert!(
                    taken.is_ok(),
                    "stop at {now_s:.2} s (robot {error_s:+} s off, {delay_s} s late) refused: {:?}",
                    taken.err()
                );
                // It starts from where the robot is (one lead ahead), not from where the node thought it was.
                let from_s = stop.join.sample as f64 * plan.dt_s();
                assert!((from_s - (robot_s + 0.05)).abs() <= 0.05, "joined at {from_s:.3} s, robot at {robot_s:.3} s");
                checked += 1;
                now_s += 0.07;
            }
        }
    }
    assert!(checked > 500, "only {checked} stops checked");
}

#[test]
fn without_the_measured_joints_the_stop_joins_the_node_s_estimate() {
    let planner = common::planner();
    let (mut session, first) = walk(&planner, 4);
    let expected = first.sample_index_at(2.0 + 0.05);
    let mut streamer = anchored(first);
    let stop = streamer.stop(&mut session, &planner, 2 * S, None).expect("continuation");
    assert_eq!(stop.join.sample, expected);
    assert_eq!(stop.window.from_s, 0.0);
    assert_eq!(stop.window.plan_time_at_stamp_s, -stop.join.first_point_s);
    assert!(stop.join.first_point_s >= 0.05);
}

#[test]
fn the_join_of_a_robot_standing_at_the_start_is_one_lead() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 4);
    // Before the CoM moves, the join needs no more than the lead.
    let join = stop_join(&plan, 0.0, 0.05, 0.0, planner.limits());
    assert_eq!(join.first_point_s, 0.05);
    assert_eq!(join.sample, plan.sample_index_at(0.05));
}

#[test]
fn locate_finds_the_sample_of_the_measured_joints() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 6);
    for t in [0.8, 1.5, 2.25, 3.0] {
        let found = locate(&plan, &on_plan(&plan, t), t + 0.2, 0.5);
        assert!((found - t).abs() < 1e-9, "joints of {t} s located at {found} s");
    }
    // Outside the window, the nearest inside it.
    let found = locate(&plan, &on_plan(&plan, 3.0), 1.0, 0.5);
    assert!((0.5..=1.5).contains(&found));
}

#[test]
fn chunks_cover_the_plan_without_a_gap_and_start_in_double_support() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 8);
    let duration = plan.duration_s();
    let cfg = StreamConfig { chunk_s: 1.0, overlap_s: 0.5, ..cfg() };
    let mut streamer = Streamer::new(cfg, plan.clone());
    let fresh = streamer.fresh();
    assert_eq!(fresh.from_s, plan.dt_s());
    streamer.record("fresh".into(), 0, &fresh);
    streamer.anchor(0, 0);
    let mut windows: Vec<Window> = vec![fresh];
    let mut now_ns = 0;
    while now_ns < (duration * 1e9) as i64 {
        now_ns += S / 50;
        if let Some(w) = streamer.due_chunk(now_ns) {
            let sent = windows.last().expect("a window");
            assert!(w.from_s <= sent.to_s, "gap between {:?} and {w:?}", sent);
            assert!(w.from_s > w.plan_time_at_stamp_s, "a chunk must start ahead of the plan time it is sent at");
            streamer.record(format!("{now_ns}"), now_ns, &w);
            windows.push(w);
        }
    }
    assert!(windows.len() > 3, "{} windows for {duration} s", windows.len());
    assert!(windows.last().expect("a window").to_s >= duration);
    // Every chunk but the last-moment ones starts in double support (its join cuts no swing).
    let in_double = windows[1..]
        .iter()
        .filter(|w| plan.samples[plan.sample_index_at(w.from_s)].support == gait_planner::Support::Double)
        .count();
    assert!(in_double * 2 >= windows.len() - 1, "{in_double} of {} chunks start in double support", windows.len() - 1);
}

#[test]
fn a_whole_plan_goes_in_one_message() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 4);
    let mut streamer = Streamer::new(cfg(), plan.clone());
    let fresh = streamer.fresh();
    assert_eq!(fresh.to_s, f64::INFINITY);
    streamer.record("fresh".into(), 0, &fresh);
    streamer.anchor(0, 0);
    assert_eq!(streamer.due_chunk((plan.duration_s() * 0.9 * 1e9) as i64), None);
}

#[test]
fn delays_anchor_the_timeline_and_are_bounded() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 4);
    let mut streamer = Streamer::new(cfg(), plan);
    streamer.record("a".into(), 10 * S, &Window { plan_time_at_stamp_s: 0.0, from_s: 0.0, to_s: 1.0 });
    streamer.anchor(10 * S, 10 * S + S / 10);
    assert!((streamer.delay_s() - 0.1).abs() < 1e-9);
    // The plan started when the robot took it.
    assert!(streamer.plan_elapsed(10 * S + S / 10).abs() < 1e-9);
    assert!((streamer.lead_s() - 0.22).abs() < 1e-9, "lead {}", streamer.lead_s());
    // A robot clock far ahead is not believed.
    assert_eq!(streamer.answer("a", RobotAnswer::Accepted { at_ns: 20 * S }), Verdict::Fine);
    assert_eq!(streamer.delay_s(), 0.5);
    assert_eq!(streamer.answer("a", RobotAnswer::Accepted { at_ns: 9 * S }), Verdict::Fine);
    assert_eq!(streamer.delay_s(), 0.0);
}

#[test]
fn answers_are_classified_by_whose_trajectory_they_concern() {
    let planner = common::planner();
    let (mut session, first) = walk(&planner, 4);
    let mut streamer = anchored(first);
    let own = "0.000000000";
    assert_eq!(streamer.answer("9.000000000", RobotAnswer::Rejected { reason: "x".into() }), Verdict::NotMine);
    assert_eq!(
        streamer.answer(own, RobotAnswer::Rejected { reason: "too fast".into() }),
        Verdict::Rejected { reason: "too fast".into() }
    );
    assert_eq!(
        streamer.answer(own, RobotAnswer::Preempted { reason: "replaced by 7.000000000".into() }),
        Verdict::Preempted { reason: "replaced by 7.000000000".into() }
    );
    let stop = streamer.stop(&mut session, &planner, S, None).expect("continuation");
    streamer.record_stop("1.000000000".into(), S, &stop.window);
    assert_eq!(streamer.answer(own, RobotAnswer::Preempted { reason: "replaced by 1.000000000".into() }), Verdict::Fine);
    assert_eq!(
        streamer.answer("1.000000000", RobotAnswer::Rejected { reason: "limit".into() }),
        Verdict::StopRefused { reason: "limit".into() }
    );
    assert_eq!(streamer.answer("1.000000000", RobotAnswer::Other), Verdict::Fine);
}

#[test]
fn a_robot_anywhere_on_the_plan_is_on_it_and_a_restarted_one_is_not() {
    let planner = common::planner();
    let (_, plan) = walk(&planner, 6);
    let streamer = anchored(plan.clone());
    // On the plan wherever it is, however far from the node's estimate of where it should be.
    for t in [0.0, 0.7, 1.9, 3.3, plan.duration_s()] {
        let measured = MeasuredJoints { q: on_plan(&plan, t), stamp_ns: 0 };
        assert_eq!(streamer.off_plan(&measured), None, "at {t} s");
    }
    // A simulator restarted mid-walk stands in its zero posture: nothing of the walk to stop.
    let restarted = MeasuredJoints { q: [0.0; JOINT_NAMES.len()], stamp_ns: 0 };
    let d = streamer.off_plan(&restarted).expect("off the plan");
    assert!(d > gait_planner::stream::OFF_PLAN_RAD, "{d}");
}
