//! The simulated world without ROS: the support foot carries the base, the camera sees what is in front of
//! it, a closing hand holds what it closes on, and an operator's fix resets the estimate.

use hoap3_kinematics::Robot;
use joint_state_sim::trajectory::{PointRequest, TrajectoryRequest};
use joint_state_sim::world::{CameraModel, DriftModel, SimEvent, SimWorld};
use rcp_common::Scenario;

const MS: i64 = 1_000_000;

fn drift() -> DriftModel {
    DriftModel { scale_error: 0.0, yaw_drift_rad_per_m: 0.0, sigma_per_m: 0.05, sigma_initial_m: 0.01 }
}

fn camera() -> CameraModel {
    CameraModel { hfov_rad: 60f64.to_radians(), vfov_rad: 45f64.to_radians(), range_m: 1.5, width_px: 320, height_px: 240 }
}

fn world_with(scenario: &Scenario) -> SimWorld {
    SimWorld::new(Robot::hoap3().expect("model"), scenario, drift(), camera(), 0.04, 0).expect("world")
}

fn run_to(w: &mut SimWorld, until_ns: i64) -> Vec<SimEvent> {
    let mut events = vec![];
    let mut t = w.now_ns();
    while t < until_ns {
        t += 5 * MS;
        events.extend(w.step(t));
    }
    events
}

fn move_joints(w: &mut SimWorld, names: &[&str], positions: &[f64], duration_s: f64) {
    let req = TrajectoryRequest {
        joint_names: names.iter().map(|s| s.to_string()).collect(),
        points: vec![PointRequest { time_from_start_s: duration_s, positions: positions.to_vec(), velocities: vec![] }],
        start_ns: None,
    };
    w.command(&req).expect("trajectory accepted");
    let end = w.now_ns() + (duration_s * 1e9) as i64 + 10 * MS;
    run_to(w, end);
}

fn sole_z(w: &SimWorld, frame: &str) -> f64 {
    let f = w.robot().frame_index(frame).expect("frame");
    (w.base_truth() * w.frame_poses()[f]).translation.z
}

#[test]
fn standing_robot_has_both_soles_on_the_floor() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 100 * MS);
    assert!(sole_z(&w, "l_sole").abs() < 1e-9 && sole_z(&w, "r_sole").abs() < 1e-9);
    assert!(w.base_truth().translation.z > 0.25);
}

#[test]
fn bending_the_knees_lowers_the_base_and_keeps_the_feet() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    let z0 = w.base_truth().translation.z;
    let legs = ["l_hip_pitch", "l_knee", "l_ankle_pitch", "r_hip_pitch", "r_knee", "r_ankle_pitch"];
    move_joints(&mut w, &legs, &[-0.3, 0.6, -0.3, -0.3, 0.6, -0.3], 1.0);
    // Thigh and shin at 0.3 rad from vertical: 2 x 0.105 x (1 - cos 0.3) = 9.4 mm lower.
    let drop = z0 - w.base_truth().translation.z;
    assert!((drop - 2.0 * 0.105 * (1.0 - 0.3f64.cos())).abs() < 1e-6, "base went down by {drop}");
    assert!(sole_z(&w, "l_sole").abs() < 1e-6 && sole_z(&w, "r_sole").abs() < 1e-6);
    // Base stays above the feet (symmetric bend): x unchanged within a millimetre.
    assert!(w.base_truth().translation.x.abs() < 1e-3);
}

#[test]
fn lifting_a_foot_shifts_support_to_the_other() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    // Lift the left foot by bending its knee: the right foot must carry the robot.
    move_joints(&mut w, &["l_hip_pitch", "l_knee", "l_ankle_pitch"], &[-0.4, 0.8, -0.4], 1.0);
    assert_eq!(w.support().name(), "right");
    assert!(sole_z(&w, "r_sole").abs() < 1e-6);
    assert!(sole_z(&w, "l_sole") > 0.01);
}

fn scenario_with_object_at(x: f64, y: f64, z_grasp: f64) -> Scenario {
    let mut s = Scenario::lunar().expect("scenario");
    let o = s.world.objects.iter_mut().find(|o| o.id == "antenna").expect("antenna");
    o.position_m = [x, y, 0.0];
    o.grasp_height_m = z_grasp;
    s
}

#[test]
fn the_camera_sees_what_is_in_front_and_not_behind_the_head() {
    let mut w = world_with(&scenario_with_object_at(1.0, 0.0, 0.3));
    run_to(&mut w, 10 * MS);
    let d = w.detections();
    let a = d.iter().find(|d| d.object_id == "antenna").expect("antenna in view");
    assert!((a.distance_m - 1.0).abs() < 0.05, "{a:?}");
    assert!(a.bearing_rad.abs() < 0.05);
    // Straight ahead: the box is centred horizontally.
    let centre_u = a.bbox[0] + a.bbox[2] / 2;
    assert!((150..=170).contains(&centre_u), "{a:?}");
    // The far drop site is out of range.
    assert!(d.iter().all(|d| d.object_id != "drop_site"));
    // Pan the head away: gone.
    move_joints(&mut w, &["head_pan"], &[1.0], 0.5);
    assert!(w.detections().iter().all(|d| d.object_id != "antenna"));
}

#[test]
fn one_step_from_grasp_range_the_camera_still_sees_the_top_of_the_antenna() {
    // The antenna (0.45 m tall, its middle 0.225 m up) 0.25 m ahead, one step before where a grasp works, the
    // head tilted down to its limit (15 degrees): the middle is below the camera's view, the upper part in it,
    // and the detection places the object.
    let mut w = world_with(&scenario_with_object_at(0.25, 0.0, 0.36));
    move_joints(&mut w, &["head_tilt"], &[0.26], 0.5);
    let d = w.detections();
    let a = d.iter().find(|d| d.object_id == "antenna").expect("antenna in view one step before grasp range");
    assert!((a.distance_m - 0.25).abs() < 0.03, "{a:?}");
    assert!((a.position_odom.x - 0.25).abs() < 0.03 && a.position_odom.y.abs() < 0.03, "{a:?}");
    // Seen from above: the box reaches the bottom of the picture.
    assert!(a.bbox[1] + a.bbox[3] >= 239 && a.bbox[3] > 20, "{a:?}");
    // Looking up, it is out of view.
    move_joints(&mut w, &["head_tilt"], &[-0.6], 0.5);
    assert!(w.detections().iter().all(|d| d.object_id != "antenna"), "{:?}", w.detections());
}

#[test]
fn a_closing_hand_holds_the_object_and_opening_puts_it_down() {
    // Put the antenna's grasp point exactly at the left hand at q = 0.
    let probe = world_with(&Scenario::lunar().expect("scenario"));
    let hand = probe.base_truth() * probe.frame_poses()[probe.robot().frame_index("l_grasp").expect("frame")];
    let p = hand.translation;
    let mut w = world_with(&scenario_with_object_at(p.x, p.y, p.z));
    run_to(&mut w, 10 * MS);
    move_joints(&mut w, &["l_gripper"], &[0.8], 0.3);
    let req = TrajectoryRequest {
        joint_names: vec!["l_gripper".into()],
        points: vec![PointRequest { time_from_start_s: 0.3, positions: vec![0.0], velocities: vec![] }],
        start_ns: None,
    };
    w.command(&req).expect("accepted");
    let until = w.now_ns() + 400 * MS;
    let events = run_to(&mut w, until);
    assert!(events.iter().any(|e| matches!(e, SimEvent::Grasped { object, .. } if object == "antenna")), "{events:?}");
    // Raise the arm forward: the antenna follows the hand.
    move_joints(&mut w, &["l_shoulder_pitch"], &[-0.5], 0.5);
    let held = w.objects().iter().find(|o| o.spec.id == "antenna").expect("antenna");
    let hand = w.base_truth() * w.frame_poses()[w.robot().frame_index("l_grasp").expect("frame")];
    assert!((held.grasp_point() - hand.translation.vector).coords.norm() < 1e-6);
    // Open: it is put down on the floor under the hand.
    move_joints(&mut w, &["l_gripper"], &[0.8], 0.3);
    let o = w.objects().iter().find(|o| o.spec.id == "antenna").expect("antenna");
    assert!(o.held.is_none());
    assert!(o.pose.translation.z.abs() < 1e-9);
}

#[test]
fn closing_far_from_anything_holds_nothing() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    move_joints(&mut w, &["r_gripper"], &[0.8], 0.3);
    move_joints(&mut w, &["r_gripper"], &[0.0], 0.3);
    assert!(w.objects().iter().all(|o| o.held.is_none()));
}

#[test]
fn an_operator_fix_resets_estimate_and_uncertainty() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    w.fix_estimate(1.5, -0.2, 0.3, 0.02);
    run_to(&mut w, 10 * MS);
    let e = w.estimate();
    assert!((e.x - 1.5).abs() < 1e-9 && (e.y + 0.2).abs() < 1e-9 && (e.yaw - 0.3).abs() < 1e-9);
    assert!((e.sigma_m - 0.02).abs() < 1e-9);
}

#[test]
fn a_head_trajectory_during_a_leg_motion_leaves_the_legs_moving() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    let legs = TrajectoryRequest {
        joint_names: vec!["l_knee".into(), "r_knee".into(), "head_tilt".into()],
        points: vec![PointRequest { time_from_start_s: 1.0, positions: vec![0.6, 0.6, 0.1], velocities: vec![] }],
        start_ns: None,
    };
    let (walk, _) = w.command(&legs).expect("accepted");
    let until = w.now_ns() + 200 * MS;
    run_to(&mut w, until);
    let head = TrajectoryRequest {
        joint_names: vec!["head_pan".into(), "head_tilt".into()],
        points: vec![PointRequest { time_from_start_s: 0.3, positions: vec![0.4, -0.2], velocities: vec![] }],
        start_ns: None,
    };
    let (_, preempted) = w.command(&head).expect("accepted");
    assert!(preempted.is_empty(), "the leg motion keeps its knees");
    let until = w.now_ns() + 1_200 * MS;
    let events = run_to(&mut w, until);
    assert!(events.iter().any(|e| matches!(e, SimEvent::TrajectoryDone { id } if Some(*id) == walk)));
    let q = |name: &str| w.positions()[w.robot().joint_index(name).expect("joint").get()];
    assert!((q("l_knee") - 0.6).abs() < 1e-9 && (q("r_knee") - 0.6).abs() < 1e-9);
    assert!((q("head_pan") - 0.4).abs() < 1e-9 && (q("head_tilt") + 0.2).abs() < 1e-9);
}


/// Steps the left foot in place twice: up at 0.5 s, down from 1.0 s to 1.2 s (the centre of mass as far from
/// the middle of the feet all along), up at 1.7 s, down at 2.2 s.
fn step_in_place(w: &mut SimWorld) -> u64 {
    let (up, down) = (vec![-0.4, 0.8, -0.4], vec![0.0, 0.0, 0.0]);
    let points = [(0.5, &up), (1.0, &down), (1.1, &down), (1.2, &down), (1.7, &up), (2.2, &down)]
        .into_iter()
        .map(|(t, p)| PointRequest { time_from_start_s: t, positions: p.clone(), velocities: vec![] })
        .collect();
    let req = TrajectoryRequest {
        joint_names: ["l_hip_pitch", "l_knee", "l_ankle_pitch"].map(String::from).to_vec(),
        points,
        start_ns: None,
    };
    w.command(&req).expect("accepted").0.expect("not empty")
}

#[test]
fn a_halted_walk_finishes_the_step_under_way_and_stands_on_both_feet() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    let start = w.now_ns();
    let id = step_in_place(&mut w);
    run_to(&mut w, start + 250 * MS);
    assert!(sole_z(&w, "l_sole") > 0.003, "the foot is up when the halt comes: {}", sole_z(&w, "l_sole"));
    let halt = w.halt(id, 2.0).expect("running");
    assert!(halt.stable);
    assert_eq!(halt.at_ns, start + 1_000 * MS, "in the stance after this step, not the next");
    let events = run_to(&mut w, start + 3_000 * MS);
    assert!(events.iter().any(|e| matches!(e, SimEvent::TrajectoryDone { id: done } if *done == id)));
    assert!(!w.is_moving());
    assert!(sole_z(&w, "l_sole").abs() < 1e-6 && sole_z(&w, "r_sole").abs() < 1e-6);
    let knee = w.positions()[w.robot().joint_index("l_knee").expect("joint").get()];
    assert!(knee.abs() < 1e-9, "the second step was not taken: knee at {knee}");
}

#[test]
fn a_halt_with_no_stance_in_reach_holds_the_joints_where_they_are() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    let start = w.now_ns();
    let id = step_in_place(&mut w);
    run_to(&mut w, start + 250 * MS);
    let held = w.positions().to_vec();
    let halt = w.halt(id, 0.2).expect("running");
    assert_eq!(halt, joint_state_sim::world::Halt { at_ns: start + 250 * MS, stable: false });
    run_to(&mut w, start + 1_000 * MS);
    assert!(!w.is_moving());
    assert!(w.positions().iter().zip(&held).all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn a_halt_while_standing_ends_an_arm_motion_at_once() {
    let mut w = world_with(&Scenario::lunar().expect("scenario"));
    run_to(&mut w, 10 * MS);
    let req = TrajectoryRequest {
        joint_names: vec!["r_shoulder_pitch".into()],
        points: vec![PointRequest { time_from_start_s: 2.0, positions: vec![-1.0], velocities: vec![] }],
        start_ns: None,
    };
    let (id, _) = w.command(&req).expect("accepted");
    let now = w.now_ns() + 500 * MS;
    run_to(&mut w, now);
    let halt = w.halt(id.expect("not empty"), 2.0).expect("running");
    assert_eq!(halt.at_ns, w.now_ns());
    assert!(halt.stable);
    let q = |w: &SimWorld| w.positions()[w.robot().joint_index("r_shoulder_pitch").expect("joint").get()];
    let at_halt = q(&w);
    run_to(&mut w, now + 2_000 * MS);
    assert!((q(&w) - at_halt).abs() < 1e-9 && at_halt < -0.1, "{at_halt}");
    assert_eq!(w.halt(id.expect("not empty"), 2.0), None, "an ended trajectory is not running");
}
