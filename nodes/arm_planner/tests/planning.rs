//! Strategy ranking, grasp and drop trajectories and head commands on the HOAP-3 model.
mod common;

use arm_planner::grasp::{plan_drop, plan_grasp, GraspConfig, GraspType};
use arm_planner::head::{plan_head, HeadConfig, HeadDirection, HeadPose};
use arm_planner::hoap3::Side;
use arm_planner::manipulability::manipulability;
use arm_planner::selection::{pick, rank_strategies, ArmsState};
use arm_planner::{ArmChain, HeadError, JointTrajectory, PlanError};
use nalgebra::Vector3;

/// Straight ahead of the chest, between the hands: both arms can grasp it.
const BOTH_ARMS: [f64; 3] = [0.09, 0.0, 0.09];
/// Far out on the left: only the left arm reaches.
const LEFT_ONLY: [f64; 3] = [0.06, 0.24, 0.06];

fn assert_within_limits(arm: &arm_planner::Hoap3Arm, traj: &JointTrajectory) {
    let limits = arm.chain.limits();
    assert_eq!(traj.joint_names.len(), 6);
    let mut last_t = -1.0;
    for p in &traj.points {
        assert!(p.time_from_start_s > last_t, "time must increase");
        last_t = p.time_from_start_s;
        for (i, l) in limits.iter().enumerate() {
            assert!(l.contains(p.positions[i], 0.0), "{} at {} outside {l:?}", traj.joint_names[i], p.positions[i]);
        }
        assert!(arm.gripper_limit.contains(p.positions[5], 0.0), "gripper at {}", p.positions[5]);
        assert_eq!(p.velocities.len(), 6);
    }
}

#[test]
fn both_arms_feasible_are_ranked_by_manipulability_best_first() {
    let arms = common::arms();
    let cfg = GraspConfig::default();
    let object = Vector3::from(BOTH_ARMS);
    let ranked = rank_strategies(&arms, &object, &ArmsState::zero(), &[GraspType::Side], &cfg).expect("feasible");
    let names: Vec<&str> = ranked.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(ranked.len(), 2, "{names:?}");
    assert!(names.contains(&"left_arm") && names.contains(&"right_arm"));
    for s in &ranked {
        // The score is the manipulability at the planned contact posture, recomputed independently here.
        let w = manipulability(&arms.arm(s.side).chain, &s.plan.contact_q, &cfg.task());
        assert!((w - s.manipulability).abs() < 1e-12);
        assert!(s.plan.contact_error.position_m < 1e-3);
    }
    assert!(ranked[0].manipulability >= ranked[1].manipulability);
    assert_eq!(pick(&ranked, None).expect("best").name, ranked[0].name);
    assert_eq!(pick(&ranked, Some("RIGHT_ARM")).expect("named").side, Side::Right);
    assert!(matches!(pick(&ranked, Some("third_arm")), Err(PlanError::UnknownStrategy { .. })));
}

#[test]
fn only_the_arm_that_reaches_is_offered() {
    let arms = common::arms();
    let cfg = GraspConfig::default();
    let ranked = rank_strategies(&arms, &Vector3::from(LEFT_ONLY), &ArmsState::zero(), &[GraspType::Side], &cfg)
        .expect("left arm reaches");
    assert_eq!(ranked.len(), 1);
    assert_eq!(ranked[0].name, "left_arm");
    // Mirrored: the right arm alone.
    let mirrored = Vector3::new(LEFT_ONLY[0], -LEFT_ONLY[1], LEFT_ONLY[2]);
    let ranked = rank_strategies(&arms, &mirrored, &ArmsState::zero(), &[GraspType::Side], &cfg).expect("right");
    assert_eq!(ranked.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["right_arm"]);
}

#[test]
fn several_grasp_types_get_suffixed_names() {
    let arms = common::arms();
    let cfg = GraspConfig::default();
    let r = rank_strategies(&arms, &Vector3::from(BOTH_ARMS), &ArmsState::zero(), &[GraspType::Side, GraspType::Top], &cfg)
        .expect("feasible");
    assert!(r.iter().all(|s| s.name.ends_with("_side") || s.name.ends_with("_top")));
}

#[test]
fn out_of_reach_of_both_arms_says_how_far() {
    let arms = common::arms();
    let object = Vector3::new(0.6, 0.0, 0.0);
    match rank_strategies(&arms, &object, &ArmsState::zero(), &[GraspType::Side], &GraspConfig::default()) {
        Err(PlanError::OutOfReachOfBothArms { left_excess_m, right_excess_m }) => {
            let expected = (object - arms.left.chain.shoulder()).norm() - arms.left.chain.reach_m();
            assert!((left_excess_m - expected).abs() < 1e-12 && left_excess_m > 0.3);
            assert!(right_excess_m > 0.3);
            let text = PlanError::OutOfReachOfBothArms { left_excess_m, right_excess_m }.to_string();
            assert!(text.contains(&format!("{left_excess_m:.3}")), "{text}");
        }
        other => panic!("expected OutOfReachOfBothArms, got {other:?}"),
    }
}

#[test]
fn grasp_and_drop_trajectories_stay_inside_joint_limits_and_end_where_asked() {
    let arms = common::arms();
    let cfg = GraspConfig::default();
    let mut rng = common::rng(5);
    let mut planned = 0;
    for (object, side) in [(BOTH_ARMS, Side::Left), (BOTH_ARMS, Side::Right), (LEFT_ONLY, Side::Left)] {
        let arm = arms.arm(side);
        let object = Vector3::from(object);
        // From the hanging posture and from random in-limit start postures.
        let starts = std::iter::once(arm_planner::ArmVector::zeros())
            .chain((0..5).map(|_| common::random_q(&arm.chain, &mut rng, 0.0)));
        for q0 in starts {
            let Ok(plan) = plan_grasp(arm, GraspType::Side, &object, &q0, 0.0, &cfg) else { continue };
            planned += 1;
            assert_within_limits(arm, &plan.trajectory);
            let names: Vec<&str> = plan.phases.iter().map(|p| p.name).collect();
            assert_eq!(names, ["approach", "pre_grasp", "close", "lift", "retreat"]);
            // The hand is on the object with the gripper open when the close phase starts, and closed after it.
            let close = plan.phase("close").expect("close phase");
            let at = |t: f64| plan.trajectory.points.iter().find(|p| (p.time_from_start_s - t).abs() < 1e-9).expect("sample");
            assert!((at(close.start_s).positions[5] - cfg.gripper_open_rad).abs() < 1e-12);
            assert!((at(close.end_s).positions[5] - cfg.gripper_closed_rad).abs() < 1e-12);
            let q_contact = arm_planner::ArmVector::from_iterator(at(close.start_s).positions[..5].iter().copied());
            let p_contact = arm.chain.forward(&q_contact).0.translation.vector;
            assert!((p_contact - object).norm() < 1e-3, "{}", (p_contact - object).norm());
            // Lifted by the configured height, then retreated.
            let lift_end = arm_planner::ArmVector::from_iterator(at(plan.phase("lift").expect("lift").end_s).positions[..5].iter().copied());
            let p_lift = arm.chain.forward(&lift_end).0.translation.vector;
            assert!((p_lift - object - Vector3::z() * cfg.lift_height_m).norm() < 1e-3);
            // Drop it back where it was, from the end of the grasp.
            let drop = plan_drop(arm, GraspType::Side, &object, &plan.final_q, plan.final_gripper_rad, &cfg).expect("drop");
            assert_within_limits(arm, &drop.trajectory);
            assert_eq!(drop.phases.iter().map(|p| p.name).collect::<Vec<_>>(), ["place", "open", "retreat"]);
            assert!((arm.chain.forward(&drop.contact_q).0.translation.vector - object).norm() < 1e-3);
            assert!((drop.final_gripper_rad - cfg.gripper_open_rad).abs() < 1e-12);
        }
    }
    assert!(planned >= 3, "only {planned} grasps planned");
}

#[test]
fn head_moves_within_limits_and_refuses_beyond() {
    let arms = common::arms();
    let cfg = HeadConfig::default();
    let start = HeadPose::default();
    let target = start.moved(HeadDirection::Left, 30.0).moved(HeadDirection::Up, 20.0);
    assert!((target.pan_rad - 30f64.to_radians()).abs() < 1e-12 && (target.tilt_rad + 20f64.to_radians()).abs() < 1e-12);
    let traj = plan_head(&arms.head, &start, &target, &cfg).expect("within limits");
    assert_eq!(traj.joint_names, ["head_pan", "head_tilt"]);
    let last = traj.points.last().expect("points");
    assert!((last.positions[0] - target.pan_rad).abs() < 1e-12 && (last.positions[1] - target.tilt_rad).abs() < 1e-12);
    for p in &traj.points {
        assert!(arms.head.pan.contains(p.positions[0], 0.0) && arms.head.tilt.contains(p.positions[1], 0.0));
    }
    // Peak speed stays under the configured maximum.
    for w in traj.points.windows(2) {
        let dt = w[1].time_from_start_s - w[0].time_from_start_s;
        assert!((w[1].positions[0] - w[0].positions[0]).abs() / dt <= cfg.max_speed_rad_s * 1.01);
    }
    let too_far = start.moved(HeadDirection::Down, 40.0);
    match plan_head(&arms.head, &start, &too_far, &cfg) {
        Err(HeadError::BeyondLimit { joint, requested_rad, upper_rad, .. }) => {
            assert_eq!(joint, "head_tilt");
            assert!(requested_rad > upper_rad);
        }
        other => panic!("expected BeyondLimit, got {other:?}"),
    }
    let nan = HeadPose { pan_rad: f64::NAN, tilt_rad: 0.0 };
    assert!(matches!(plan_head(&arms.head, &start, &nan, &cfg), Err(HeadError::NonFinite { .. })));
}

#[test]
fn shipped_defaults_validate_against_the_model() {
    let arms = common::arms();
    let cfg = GraspConfig::default();
    cfg.validate().expect("grasp config");
    cfg.validate_for(&arms.left).expect("left gripper");
    cfg.validate_for(&arms.right).expect("right gripper");
    HeadConfig::default().validate().expect("head config");
    let bad = GraspConfig { gripper_open_rad: 2.0, ..GraspConfig::default() };
    assert_eq!(bad.validate_for(&arms.left).map_err(|e| e.field), Err("gripper_open_rad"));
}
