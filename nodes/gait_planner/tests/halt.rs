//! A walk the robot ended by itself: the simulator's dead-man (`joint_state_sim::world::SimWorld::halt`) stops
//! a walk whose planner died, wherever the walk is. The next planner starts from the joints the robot stands in,
//! so every such halt must leave a posture a walk and a turn can be planned from.

mod common;

use gait_planner::convert::{self, Window};
use gait_planner::{JointVector, Motion, StartState, JOINT_NAMES};
use hoap3_kinematics::Robot;
use joint_state_sim::convert::trajectory_request;
use joint_state_sim::trajectory::{PointRequest, TrajectoryRequest};
use joint_state_sim::world::{CameraModel, DriftModel, SimWorld};
use rcp_common::clock::time_from_ns;
use rcp_common::Scenario;

const MS: i64 = 1_000_000;

fn world() -> SimWorld {
    let drift = DriftModel { scale_error: 0.0, yaw_drift_rad_per_m: 0.0, sigma_per_m: 0.05, sigma_initial_m: 0.01 };
    let camera = CameraModel { hfov_rad: 1.0, vfov_rad: 0.8, range_m: 1.5, width_px: 32, height_px: 24 };
    SimWorld::new(Robot::hoap3().expect("model"), &Scenario::lunar().expect("scenario"), drift, camera, 0.04, 0).expect("world")
}

fn run_to(w: &mut SimWorld, until_ns: i64) {
    let mut t = w.now_ns();
    while t < until_ns {
        t += 5 * MS;
        w.step(t);
    }
}

/// The planner's joints of the robot's posture.
fn measured(w: &SimWorld) -> JointVector {
    let mut q = [0.0; JOINT_NAMES.len()];
    for (k, name) in JOINT_NAMES.iter().enumerate() {
        q[k] = w.positions()[w.robot().joint_index(name).expect("joint").get()];
    }
    q
}

#[test]
fn a_walk_the_robot_halted_anywhere_is_walked_on_from_where_it_stands() {
    let planner = common::planner();
    let params = planner.params().clone();
    let posture = planner.plan(&Motion::forward(1, &params), &StartState::nominal(&params), &common::hold()).expect("plan");
    let q0 = posture.samples[0].positions_rad;
    let start = StartState::from_joints(planner.geometry(), &q0).expect("start");
    let walk = planner.plan(&Motion::forward(6, &params), &start, &q0).expect("walk");
    let mut failures = vec![];
    let mut halts = 0;
    let mut halt_s = 0.2;
    while halt_s < walk.duration_s() {
        let mut w = world();
        // Stand in the walking posture first, as after any earlier motion.
        let stand = TrajectoryRequest {
            joint_names: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
            points: vec![PointRequest { time_from_start_s: 3.0, positions: q0.to_vec(), velocities: vec![] }],
            start_ns: None,
        };
        w.command(&stand).expect("accepted");
        run_to(&mut w, 3_100 * MS);
        let t0 = w.now_ns();
        let window = Window { plan_time_at_stamp_s: 0.0, from_s: 0.0, to_s: f64::INFINITY };
        let msg = convert::trajectory(&walk, &window, time_from_ns(t0));
        let id = w.command(&trajectory_request(&msg)).expect("accepted").0.expect("not empty");
        run_to(&mut w, t0 + (halt_s * 1e9) as i64);
        if let Some(halt) = w.halt(id, 2.0) {
            halts += 1;
            assert!(halt.stable, "no stance within 2 s of {halt_s:.2} s");
            run_to(&mut w, halt.at_ns + 100 * MS);
            assert!(!w.is_moving());
            let q = measured(&w);
            match StartState::from_joints(planner.geometry(), &q) {
                Err(e) => failures.push(format!("halted at {halt_s:.2} s: {e}")),
                Ok(start) => {
                    for motion in [Motion::turn_degrees(5.0), Motion::forward(2, &params), Motion::backward(1, &params)] {
                        if let Err(e) = planner.plan(&motion, &start, &q) {
                            failures.push(format!("halted at {halt_s:.2} s: {motion:?}: {e}"));
                        }
                    }
                }
            }
        }
        halt_s += 0.11;
    }
    assert!(halts > 30, "only {halts} halts");
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}
