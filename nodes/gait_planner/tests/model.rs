//! The planner against the HOAP-3 URDF model: geometry read from it, leg IK inverted by the
//! model's own FK, and whole plans whose joint angles put the model's soles where planned.

mod common;

use gait_planner::leg_ik::{leg_ik, Transform};
use gait_planner::robot_model::{com_in_pelvis, joint_limits, leg_geometry, planner, sole_in_pelvis};
use gait_planner::{GaitParams, LegGeometry, Motion, Side, StartState, JOINT_COUNT};
use hoap3_kinematics::Robot;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn robot() -> Robot {
    Robot::hoap3().expect("HOAP-3 model")
}

#[test]
fn geometry_from_the_model_matches_the_reference_figures() {
    let from_model = leg_geometry(&robot()).expect("analytic chain");
    let reference = LegGeometry::hoap3();
    for (a, b) in from_model.hip_offset_m.iter().zip(&reference.hip_offset_m) {
        assert!((a - b).abs() < 1e-12);
    }
    for (a, b) in from_model.ankle_to_sole_m.iter().zip(&reference.ankle_to_sole_m) {
        assert!((a - b).abs() < 1e-12);
    }
    assert!((from_model.thigh_m - 0.105).abs() < 1e-12 && (from_model.shin_m - 0.105).abs() < 1e-12);
}

#[test]
fn ik_inverts_the_model_fk_over_random_in_limit_postures() {
    let robot = robot();
    let g = leg_geometry(&robot).expect("geometry");
    let limits = joint_limits(&robot).expect("limits");
    let mut rng = StdRng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        let mut q = [0.0; JOINT_COUNT];
        for (j, qj) in q.iter_mut().enumerate() {
            let l = limits.joints[j];
            // Away from the straight knee, where the solution is not unique.
            let lo = if j == 3 || j == 9 { l.lower_rad.max(0.15) } else { l.lower_rad };
            *qj = rng.random_range(lo..l.upper_rad);
        }
        for (side, start) in [(Side::Left, 0), (Side::Right, 6)] {
            let sole = sole_in_pelvis(&robot, &q, side).expect("fk");
            let back = leg_ik(&g, side, &Transform::identity(), &sole).expect("ik");
            for (a, b) in q[start..start + 6].iter().zip(&back) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    assert!(worst < 1e-8, "worst joint error {worst} rad");
}

#[test]
fn plans_put_the_model_soles_where_planned_within_the_model_limits() {
    let robot = robot();
    let params = GaitParams::default();
    let planner = planner(params.clone(), &robot).expect("planner from the model");
    for motion in [Motion::forward(10, &params), Motion::backward(5, &params), Motion::turn_degrees(-90.0)] {
        let plan = planner.plan(&motion, &StartState::nominal(&params), &common::hold()).expect("plan");
        for s in plan.samples.iter().step_by(7) {
            let pelvis_inv = Transform::from_flat(&s.pelvis).inverse();
            for (side, planned) in [(Side::Left, s.left_sole), (Side::Right, s.right_sole)] {
                let want = pelvis_inv.compose(&Transform::from_flat(&planned));
                let got = sole_in_pelvis(&robot, &s.positions_rad, side).expect("fk");
                assert!((got.translation - want.translation).norm() < 1e-9);
                assert!((got.rotation - want.rotation).norm() < 1e-9);
            }
        }
    }
}

#[test]
fn whole_body_com_of_the_walking_posture() {
    let robot = robot();
    let params = GaitParams::default();
    let planner = planner(params.clone(), &robot).expect("planner");
    let plan = planner.plan(&Motion::forward(1, &params), &StartState::nominal(&params), &common::hold()).expect("plan");
    let c = com_in_pelvis(&robot, &plan.samples[0].positions_rad).expect("com");
    println!("CoM in pelvis at the walking posture: {c:?}; above the floor {}", params.pelvis_height_m + c[2]);
    // The model's CoM must be above the support: within the sole length of the feet centre.
    assert!(c[0].abs() < 0.05 && c[1].abs() < 1e-6);
}

/// The ZMP of the model's own whole-body CoM (cart-table with the CoM's real height, from
/// second differences), not the planner's point-mass CoM, inside the support polygon.
#[test]
fn model_com_zmp_stays_inside_the_support() {
    use gait_planner::check::support_polygon;
    use gait_planner::geometry::signed_distance_inside;
    let robot = robot();
    let params = GaitParams::default();
    let planner = planner(params.clone(), &robot).expect("planner");
    for motion in [Motion::forward(10, &params), Motion::turn_degrees(90.0)] {
        let plan = planner.plan(&motion, &StartState::nominal(&params), &common::hold()).expect("plan");
        let com: Vec<[f64; 3]> = plan
            .samples
            .iter()
            .map(|s| {
                let c = com_in_pelvis(&robot, &s.positions_rad).expect("com");
                let p = Transform::from_flat(&s.pelvis);
                let w = p.rotation * hoap3_kinematics::nalgebra::Vector3::new(c[0], c[1], c[2]) + p.translation;
                [w.x, w.y, w.z]
            })
            .collect();
        let dt = plan.dt_s();
        let mut worst_gap: f64 = 0.0;
        let mut worst_clearance = f64::INFINITY;
        for i in 1..com.len() - 1 {
            let s = &plan.samples[i];
            worst_gap = worst_gap.max((com[i][0] - s.com_m[0]).hypot(com[i][1] - s.com_m[1]));
            let acc = |k: usize| (com[i + 1][k] - 2.0 * com[i][k] + com[i - 1][k]) / (dt * dt);
            let zmp = [com[i][0] - com[i][2] / 9.81 * acc(0), com[i][1] - com[i][2] / 9.81 * acc(1)];
            worst_clearance = worst_clearance.min(signed_distance_inside(&support_polygon(s, planner.geometry()), zmp));
        }
        println!("{motion:?}: model CoM off the planned one by up to {worst_gap:.4} m; model ZMP clearance {worst_clearance:.4} m");
        assert!(worst_clearance >= params.zmp_margin_m, "model ZMP only {worst_clearance} m inside the support polygon");
    }
}
