//! CLIK on the HOAP-3 arms from the URDF: the chains agree with the model, random reachable targets converge.
mod common;

use arm_planner::clik::{solve, ClikConfig};
use arm_planner::hoap3::Side;
use arm_planner::{ArmChain, ArmVector, IkError, TaskSpace};
use hoap3_kinematics::{names, Robot};
use nalgebra::{Unit, UnitQuaternion, Vector3};

#[test]
fn serial_chains_match_the_tree_model_in_pose_and_jacobian() {
    let robot = Robot::hoap3().expect("model");
    let mut rng = common::rng(1);
    for waist in [0.0, 0.3] {
        let arms = arm_planner::Hoap3Arms::from_robot(&robot, waist).expect("arms");
        for side in Side::BOTH {
            let arm = arms.arm(side);
            let tool = robot.frame_index(side.tool_frame()).expect("tool frame");
            let idx = robot.joint_indices(&side.arm_joints()).expect("arm joints");
            for _ in 0..50 {
                let q = common::random_q(&arm.chain, &mut rng, 0.0);
                let mut full = robot.zero_configuration();
                full[robot.joint_index(names::WAIST_PITCH).expect("waist").get()] = waist;
                for (k, j) in idx.iter().enumerate() {
                    full[j.get()] = q[k];
                }
                let (pose, jac) = arm.chain.forward(&q);
                let expected = robot.frame_pose(&full, tool).expect("pose");
                assert!((pose.translation.vector - expected.translation.vector).norm() < 1e-12);
                assert!(pose.rotation.angle_to(&expected.rotation) < 1e-12);
                let full_jac = robot.frame_jacobian(&full, tool).expect("jacobian");
                for (k, j) in idx.iter().enumerate() {
                    assert!((jac.column(k) - full_jac.column(j.get())).norm() < 1e-12, "{side:?} column {k}");
                }
            }
        }
    }
}

fn grasp_task() -> TaskSpace {
    TaskSpace::PositionAxis { tool_axis: Unit::new_normalize(Vector3::x()) }
}

#[test]
fn random_reachable_targets_converge_under_1mm_and_1deg() {
    let arms = common::arms();
    let cfg = ClikConfig::default();
    let mut rng = common::rng(2);
    let budget = cfg.max_iterations * (cfg.restarts + 1);
    for task in [grasp_task(), TaskSpace::Pose] {
        let mut failures = 0;
        let n = 500;
        for side in Side::BOTH {
            let chain = &arms.arm(side).chain;
            for _ in 0..n {
                let q_true = common::random_q(chain, &mut rng, cfg.limit_margin_rad);
                let target = chain.forward(&q_true).0;
                // Start from the hanging posture, as the robot does.
                match solve(chain, side.as_str(), &task, &target, &ArmVector::zeros(), &cfg) {
                    Ok(sol) => {
                        assert!(sol.error.position_m < 1e-3, "{:?}", sol.error);
                        assert!(sol.error.orientation_rad < 1f64.to_radians(), "{:?}", sol.error);
                        assert!(sol.iterations <= budget);
                        for (i, l) in chain.limits().iter().enumerate() {
                            assert!(l.contains(sol.q[i], 0.0));
                        }
                        // The achieved pose is what FK says, not just what the solver believes.
                        let fk = chain.forward(&sol.q).0;
                        assert!((fk.translation.vector - target.translation.vector).norm() < 1e-3);
                    }
                    Err(e) => {
                        eprintln!("{task:?} {side:?}: {e}");
                        failures += 1;
                    }
                }
            }
        }
        let rate = 1.0 - f64::from(failures) / f64::from(2 * n);
        eprintln!("{task:?}: success {:.2} %", rate * 100.0);
        assert!(rate >= 0.995, "{task:?}: success rate {rate}");
    }
}

#[test]
fn sign_flipped_target_quaternion_converges_the_short_way() {
    let arms = common::arms();
    let chain = &arms.left.chain;
    let cfg = ClikConfig {
        restarts: 0,
        position_tolerance_m: 1e-8,
        orientation_tolerance_rad: 1e-8,
        ..ClikConfig::default()
    };
    let q_start = ArmVector::new(-0.8, 0.3, 0.2, -1.0, 0.1);
    let q_true = ArmVector::new(-0.9, 0.35, 0.3, -1.1, 0.3);
    let target = chain.forward(&q_true).0;
    let mut flipped = target;
    flipped.rotation = UnitQuaternion::new_unchecked(-*target.rotation.quaternion());
    let start_rot = chain.forward(&q_start).0.rotation;
    assert!(flipped.rotation.quaternion().dot(start_rot.quaternion()) < 0.0, "the case must need the flip");
    let a = solve(chain, "left", &TaskSpace::Pose, &target, &q_start, &cfg).expect("plain");
    let b = solve(chain, "left", &TaskSpace::Pose, &flipped, &q_start, &cfg).expect("flipped");
    assert!((a.q - b.q).norm() < 1e-6, "same solution either sign");
    assert!((b.q - q_true).norm() < 1e-5, "{:?} vs {q_true:?}", b.q);
    // Short way: about as many iterations as the unflipped target.
    assert_eq!(a.iterations, b.iterations);
}

#[test]
fn out_of_reach_reports_the_distance() {
    let arms = common::arms();
    let chain = &arms.right.chain;
    let target = nalgebra::Isometry3::translation(0.6, -0.1, 0.0);
    match solve(chain, "right", &grasp_task(), &target, &ArmVector::zeros(), &ClikConfig::default()) {
        Err(IkError::OutOfReach { distance_m, reach_m, excess_m, arm }) => {
            assert_eq!(arm, "right");
            let d = (target.translation.vector - chain.shoulder()).norm();
            assert!((distance_m - d).abs() < 1e-12);
            assert!((reach_m - 0.282).abs() < 1e-9, "upper arm 0.111 + elbow to grasp 0.171: {reach_m}");
            assert!((excess_m - (d - reach_m)).abs() < 1e-12);
        }
        other => panic!("expected OutOfReach, got {other:?}"),
    }
}
