//! Whole plans: checks over forward, backward and turning walks, odometry as the simulator
//! would integrate it, cancel continuations, and rejected requests.

mod common;

use common::{hold, nominal_start, pinned_run, planner, soles_in_pelvis, yaw_of};
use gait_planner::check::zmp_clearance_m;
use gait_planner::geometry::wrap_angle;
use gait_planner::leg_ik::Transform;
use gait_planner::{
    GaitParams, GaitPlanner, JointLimits, LegGeometry, Motion, ParamError, Plan, PlanError, StartState, Support,
    JOINT_NAMES,
};

/// Tolerance on odometry after a plan: the pelvis settles over the feet within this distance.
const PELVIS_TOLERANCE_M: f64 = 2e-3;
const YAW_TOLERANCE_RAD: f64 = 1e-3;

fn plan(motion: Motion) -> Plan {
    planner().plan(&motion, &nominal_start(), &hold()).expect("plan passes its checks")
}

/// Independent look at a plan: stance soles do not move in the world, every sample's ZMP is
/// inside the support polygon with the margin, and both feet are on the floor at the end.
fn assert_sound(plan: &Plan) {
    let g = LegGeometry::hoap3();
    let p = &plan.params;
    for (i, s) in plan.samples.iter().enumerate() {
        let c = zmp_clearance_m(s, &g);
        assert!(c >= p.zmp_margin_m, "sample {i}: ZMP clearance {c}");
        // The joint angles reproduce the planned soles from the planned pelvis exactly.
        let pelvis = Transform::from_flat(&s.pelvis);
        let (l, r) = soles_in_pelvis(&g, &s.positions_rad);
        for (fk, planned) in [(pelvis.compose(&l), s.left_sole), (pelvis.compose(&r), s.right_sole)] {
            let d = (fk.translation - Transform::from_flat(&planned).translation).norm();
            assert!(d < 1e-9, "sample {i}: FK of IK off by {d} m");
            assert!((1.0 - fk.rotation[(2, 2)]).abs() < 1e-12, "sample {i}: sole not flat");
        }
    }
    let last = plan.samples.last().expect("samples");
    assert_eq!(last.support, Support::Double);
    assert_eq!(last.left_sole.z_m, 0.0);
    assert_eq!(last.right_sole.z_m, 0.0);
    let speed = last.com_velocity_m_s[0].hypot(last.com_velocity_m_s[1]);
    assert!(speed < 2e-3, "CoM still moving at {speed} m/s at the end");
}

/// The pelvis pose at the end of a plan as the simulator sees it, relative to the start.
fn simulated_end(plan: &Plan) -> (f64, f64, f64) {
    let g = LegGeometry::hoap3();
    let run = pinned_run(&g, plan, Transform::from_flat(&plan.start.pelvis));
    let end = run.pelvis.last().expect("samples");
    (end.translation.x, end.translation.y, yaw_of(end))
}

#[test]
fn forward_ten_steps_moves_ten_step_lengths() {
    let params = GaitParams::default();
    let plan = plan(Motion::forward(10, &params));
    assert_sound(&plan);
    assert_eq!(plan.requested_steps, 10);
    assert_eq!(plan.footsteps.len(), 11);
    let odo = plan.odometry();
    assert!((odo.x_m - 10.0 * params.step_length_m).abs() < 1e-9 && odo.y_m.abs() < 1e-9);
    let (x, y, yaw) = simulated_end(&plan);
    assert!((x - 10.0 * params.step_length_m).abs() < PELVIS_TOLERANCE_M, "x {x}");
    assert!(y.abs() < PELVIS_TOLERANCE_M && yaw.abs() < YAW_TOLERANCE_RAD, "y {y} yaw {yaw}");
}

#[test]
fn backward_five_steps() {
    let params = GaitParams::default();
    let plan = plan(Motion::backward(5, &params));
    assert_sound(&plan);
    let (x, y, _) = simulated_end(&plan);
    assert!((x + 5.0 * params.step_length_m).abs() < PELVIS_TOLERANCE_M, "x {x}");
    assert!(y.abs() < PELVIS_TOLERANCE_M);
}

#[test]
fn turns_of_ninety_degrees_left_and_right() {
    for degrees in [90.0f64, -90.0, 180.0, 15.0] {
        let plan = plan(Motion::turn_degrees(degrees));
        assert_sound(&plan);
        let cap = plan.params.max_turn_per_step_rad;
        assert_eq!(plan.requested_steps, (degrees.abs().to_radians() / cap).ceil() as usize);
        let (x, y, yaw) = simulated_end(&plan);
        assert!(wrap_angle(yaw - degrees.to_radians()).abs() < YAW_TOLERANCE_RAD, "{degrees}: yaw {yaw}");
        // The turn is about the CoM, above the feet centre: the pelvis, offset from the CoM,
        // swings round it.
        let centre = plan.final_feet().centre();
        assert!(centre.distance_to(&plan.start.feet.centre()) < 1e-9, "{degrees}: feet centre moved");
        let p = &plan.params;
        let expected = centre.transform_point([-p.com_offset_x_m, -p.com_offset_y_m]);
        assert!((x - expected[0]).hypot(y - expected[1]) < PELVIS_TOLERANCE_M, "{degrees}: pelvis at ({x}, {y})");
    }
}

#[test]
fn feet_never_cross_and_left_stays_left() {
    for motion in [Motion::turn_degrees(90.0), Motion::turn_degrees(-90.0), Motion::forward(4, &GaitParams::default())] {
        let plan = plan(motion);
        for s in &plan.samples {
            let right = s.right_sole.to_pose2();
            let left_in_right = right.inverse_transform_point([s.left_sole.x_m, s.left_sole.y_m]);
            assert!(left_in_right[1] > 0.08, "left foot only {} m left of the right one", left_in_right[1]);
        }
    }
}

#[test]
fn joint_samples_respect_limits_and_velocities() {
    let limits = JointLimits::hoap3_reference();
    for motion in [Motion::forward(10, &GaitParams::default()), Motion::turn_degrees(90.0)] {
        let plan = plan(motion);
        let dt = plan.dt_s();
        let mut worst_speed: f64 = 0.0;
        for pair in plan.samples.windows(2) {
            for (j, name) in JOINT_NAMES.iter().enumerate() {
                let q = pair[1].positions_rad[j];
                assert!(q > limits.joints[j].lower_rad && q < limits.joints[j].upper_rad, "{name}");
                worst_speed = worst_speed.max(((q - pair[0].positions_rad[j]) / dt).abs());
            }
        }
        assert!(worst_speed < limits.joints[0].velocity_rad_s, "peak joint speed {worst_speed}");
        // Non-leg joints are held where they were asked to be.
        for s in &plan.samples {
            assert_eq!(&s.positions_rad[12..], &hold()[12..]);
        }
    }
}

#[test]
fn samples_are_at_the_sample_rate() {
    let params = GaitParams { sample_rate_hz: 100.0, ..GaitParams::default() };
    let planner = GaitPlanner::hoap3(params.clone()).expect("planner");
    let plan = planner.plan(&Motion::forward(2, &params), &StartState::nominal(&params), &hold()).expect("plan");
    for (i, s) in plan.samples.iter().enumerate() {
        assert!((s.time_s - i as f64 / 100.0).abs() < 1e-12);
    }
}

#[test]
fn start_from_measured_joints_begins_exactly_there() {
    let nominal = plan(Motion::forward(1, &GaitParams::default()));
    let q = nominal.samples[0].positions_rad;
    let start = StartState::from_joints(&LegGeometry::hoap3(), &q).expect("standing posture");
    let again = planner().plan(&Motion::forward(3, &GaitParams::default()), &start, &hold()).expect("plan");
    for (a, b) in again.samples[0].positions_rad.iter().zip(&q) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn cancel_mid_swing_finishes_the_step_and_ends_in_double_support() {
    let planner = planner();
    let params = planner.params().clone();
    let full = plan(Motion::forward(10, &params));
    // A sample in the middle of the fourth swing.
    let k = full
        .samples
        .iter()
        .position(|s| s.steps_done == 3 && s.support != Support::Double && s.left_sole.z_m.max(s.right_sole.z_m) > 0.02)
        .expect("a mid-swing sample");
    let cont = planner.cancel(&full, k).expect("continuation");
    assert_eq!(cont.samples[0].positions_rad, full.samples[k].positions_rad);
    assert_eq!(cont.samples[0].time_s, 0.0);
    assert!(cont.samples.len() < full.samples.len() - k, "continuation is no shorter than the plan");
    // The swing in progress completes as planned: the same foot lands at the same place.
    assert_eq!(cont.footsteps[3], full.footsteps[3]);
    assert_eq!(cont.footsteps.len(), 5);
    assert_sound(&cont);
    let feet = cont.final_feet();
    let rel = feet.right.relative(&feet.left);
    assert!(rel.x_m.abs() < 1e-9 && (rel.y_m - params.foot_spacing_m).abs() < 1e-9, "feet not together: {rel:?}");
    // The simulated robot stops four step lengths ahead, as the continuation says.
    let g = LegGeometry::hoap3();
    let first = pinned_run(&g, &full, Transform::from_flat(&full.start.pelvis));
    let mut joined = full.clone();
    joined.samples.truncate(k);
    joined.samples.extend(cont.samples.iter().cloned());
    let run = pinned_run(&g, &joined, Transform::from_flat(&full.start.pelvis));
    assert!((run.pelvis[k].translation - first.pelvis[k].translation).norm() < 1e-12);
    let end = run.pelvis.last().expect("samples").translation;
    assert!((end.x - 4.0 * params.step_length_m).abs() < PELVIS_TOLERANCE_M, "stopped at {}", end.x);
}

#[test]
fn cancel_in_double_support_and_before_the_first_step() {
    let planner = planner();
    let full = plan(Motion::forward(6, planner.params()));
    let in_double = full
        .samples
        .iter()
        .position(|s| s.steps_done == 2 && s.support == Support::Double)
        .expect("a double-support sample");
    let cont = planner.cancel(&full, in_double).expect("continuation");
    assert_eq!(cont.footsteps.len(), 3);
    assert_sound(&cont);
    let early = planner.cancel(&full, 10).expect("continuation");
    assert!(early.footsteps.is_empty());
    assert_sound(&early);
    // A continuation can itself be cancelled.
    let again = planner.cancel(&cont, 5).expect("continuation of a continuation");
    assert_eq!(again.samples[0].positions_rad, cont.samples[5].positions_rad);
    assert!(matches!(planner.cancel(&full, full.samples.len()), Err(PlanError::SampleOutOfRange { .. })));
}

#[test]
fn bad_requests_are_rejected_with_reasons() {
    let planner = planner();
    let p = planner.params().clone();
    let start = nominal_start();
    let h = hold();
    assert_eq!(planner.plan(&Motion::forward(0, &p), &start, &h).err(), Some(PlanError::ZeroSteps));
    assert!(matches!(
        planner.plan(&Motion::forward(p.max_steps + 1, &p), &start, &h),
        Err(PlanError::TooManySteps { requested, max }) if requested == p.max_steps + 1 && max == p.max_steps
    ));
    assert!(matches!(
        GaitPlanner::hoap3(GaitParams { step_height_m: 0.3, ..GaitParams::default() }),
        Err(PlanError::Params(ParamError::OutOfRange { name: "step_height_m", .. }))
    ));
    assert!(matches!(
        GaitPlanner::hoap3(GaitParams { sample_rate_hz: 0.0, ..GaitParams::default() }),
        Err(PlanError::Params(ParamError::OutOfRange { name: "sample_rate_hz", .. }))
    ));
}

#[test]
fn a_plan_past_a_joint_limit_is_rejected_naming_the_joint() {
    // Narrow the knees so that the walking posture is outside: the check must refuse the plan.
    let mut limits = JointLimits::hoap3_reference();
    limits.joints[3].upper_rad = 0.5;
    let planner = GaitPlanner::new(GaitParams::default(), LegGeometry::hoap3(), limits).expect("planner");
    let err = planner.plan(&Motion::forward(2, planner.params()), &nominal_start(), &hold()).err();
    assert!(
        matches!(err, Some(PlanError::JointPosition { joint: "l_knee", sample: 0, .. })),
        "{err:?}"
    );
}

#[test]
fn a_joint_the_plan_leaves_at_its_limit_does_not_refuse_the_walk() {
    // The head looking down as far as it goes (head_tilt's upper limit, 15 degrees): the walk leaves it there.
    let planner = GaitPlanner::hoap3(GaitParams::default()).expect("planner");
    let tilt = JOINT_NAMES.iter().position(|n| *n == "head_tilt").expect("head_tilt");
    let mut held = hold();
    held[tilt] = planner.limits().joints[tilt].upper_rad;
    let plan = planner.plan(&Motion::forward(2, planner.params()), &nominal_start(), &held).expect("a walk with the head down");
    assert!(plan.samples.iter().all(|s| s.positions_rad[tilt] == held[tilt]));
}

#[test]
fn a_plan_too_fast_for_the_joints_is_rejected() {
    let mut limits = JointLimits::hoap3_reference();
    for j in &mut limits.joints {
        j.velocity_rad_s = 0.5;
    }
    let planner = GaitPlanner::new(GaitParams::default(), LegGeometry::hoap3(), limits).expect("planner");
    let err = planner.plan(&Motion::forward(2, planner.params()), &nominal_start(), &hold()).err();
    assert!(matches!(err, Some(PlanError::JointVelocity { limit_rad_s, .. }) if limit_rad_s < 0.5), "{err:?}");
}

#[test]
fn a_plan_whose_zmp_leaves_the_sole_is_rejected() {
    // Soles far narrower than the lateral tracking error of single support.
    let geometry = LegGeometry { sole_half_width_m: 0.012, sole_half_length_m: 0.02, ..LegGeometry::hoap3() };
    let planner = GaitPlanner::new(GaitParams::default(), geometry, JointLimits::hoap3_reference()).expect("planner");
    let err = planner.plan(&Motion::forward(3, planner.params()), &nominal_start(), &hold()).err();
    assert!(matches!(err, Some(PlanError::ZmpOutsideSupport { .. })), "{err:?}");
}

#[test]
fn an_unreachable_posture_is_an_ik_error() {
    let params = GaitParams::default();
    let planner = GaitPlanner::hoap3(params.clone()).expect("planner");
    let mut start = StartState::nominal(&params);
    start.pelvis.z_m = 0.5;
    let err = planner.plan(&Motion::forward(1, &params), &start, &hold()).err();
    assert!(matches!(err, Some(PlanError::Ik { sample: 0, .. })), "{err:?}");
}

#[test]
fn a_walk_can_start_from_straight_legs() {
    // The simulator may start with every joint at zero: knees straight, pelvis 0.305 m up.
    let robot = hoap3_kinematics::Robot::hoap3().expect("model");
    let planner = gait_planner::robot_model::planner(GaitParams::default(), &robot).expect("planner");
    let mut q = hold();
    for v in q.iter_mut().take(12) {
        *v = 0.0;
    }
    let start = StartState::from_joints(planner.geometry(), &q).expect("standing");
    assert!((start.pelvis.z_m - 0.305).abs() < 1e-9);
    let plan = planner.plan(&Motion::forward(3, planner.params()), &start, &q).expect("plan from straight legs");
    for (a, b) in plan.samples[0].positions_rad.iter().zip(&q) {
        assert!((a - b).abs() < 1e-9, "first sample {a} instead of the current {b}");
    }
    assert_sound(&plan);
}

#[test]
fn plans_chain_where_the_previous_one_stopped() {
    let planner = planner();
    let first = plan(Motion::forward(3, planner.params()));
    let second = planner.plan(&Motion::turn_degrees(45.0), &first.end_state(), &hold()).expect("second plan");
    let last = first.samples.last().expect("samples");
    for (a, b) in second.samples[0].positions_rad.iter().zip(&last.positions_rad) {
        assert!((a - b).abs() < 1e-9);
    }
    let d = first.pelvis_displacement();
    assert!((d.x_m - 3.0 * planner.params().step_length_m).abs() < PELVIS_TOLERANCE_M && d.yaw_rad.abs() < 1e-9);
    assert_eq!(first.sample_index_at(0.0), 0);
    assert_eq!(first.sample_index_at(0.5), (0.5 / first.dt_s()).round() as usize);
    assert_eq!(first.sample_index_at(1e6), first.samples.len() - 1);
}

#[test]
fn a_cancel_from_any_sample_ends_in_double_support_soon() {
    // Before the first step, while the CoM shifts fastest, no continuation settles it back between the feet
    // from that very sample: the cancel leaves the plan a little later, the plan's own samples in between.
    let planner = planner();
    let full = plan(Motion::forward(4, planner.params()));
    for k in (0..full.samples.len()).step_by(3) {
        let cont = planner.cancel_nearest(&full, k, 0.5).unwrap_or_else(|e| panic!("no cancel from sample {k}: {e}"));
        assert_eq!(cont.samples[0].positions_rad, full.samples[k].positions_rad, "sample {k}");
        assert_eq!(cont.samples.last().map(|s| s.support), Some(Support::Double), "sample {k}");
        assert_sound(&cont);
        // The prefix is the plan itself, on the same clock.
        for (a, b) in cont.samples.iter().zip(&full.samples[k..]).take_while(|(a, b)| a.positions_rad == b.positions_rad) {
            assert!((a.time_s - (b.time_s - full.samples[k].time_s)).abs() < 1e-9);
        }
    }
}

#[test]
fn a_walk_halted_in_any_double_support_can_be_planned_on_from_there() {
    // The robot's dead-man ends a walk whose planner died in the middle of the first double support it reaches
    // (the simulator's `SimWorld::halt`): feet apart, the pelvis between them. The next planner starts from
    // those joints.
    let planner = planner();
    let full = plan(Motion::forward(6, planner.params()));
    let g = LegGeometry::hoap3();
    let double: Vec<usize> = (0..full.samples.len()).filter(|&k| full.samples[k].support == Support::Double).collect();
    let phases = double.chunk_by(|a, b| b - a == 1);
    let middles: Vec<usize> = phases.map(|run| run[run.len() / 2]).collect();
    assert!(middles.len() >= 7, "{middles:?}");
    let mut failures = vec![];
    for (k, s) in middles.into_iter().map(|k| (k, &full.samples[k])) {
        let start = StartState::from_joints(&g, &s.positions_rad).expect("a standing posture");
        for motion in [Motion::turn_degrees(5.0), Motion::forward(1, planner.params())] {
            if let Err(e) = planner.plan(&motion, &start, &hold()) {
                failures.push(format!("sample {k} (steps done {}): {motion:?}: {e}", s.steps_done));
            }
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}
