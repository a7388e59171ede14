//! Shared helpers of the gait planner tests: planners, plans, and a simulator-like odometry that
//! pins the stance foot and moves the pelvis by the joint angles alone.
#![allow(dead_code, unreachable_pub)]

use gait_planner::leg_ik::{leg_fk, Transform};
use gait_planner::{GaitParams, GaitPlanner, LegGeometry, Plan, Side, StartState, Support, JOINT_COUNT};

pub fn planner() -> GaitPlanner {
    GaitPlanner::hoap3(GaitParams::default()).expect("default planner")
}

pub fn hold() -> [f64; JOINT_COUNT] {
    let mut q = [0.0; JOINT_COUNT];
    // Arms slightly away from the body: every non-leg joint inside its limits with margin.
    q[13] = 0.0; // l_shoulder_pitch
    q[14] = 0.1; // l_shoulder_roll (0..90 deg)
    q[16] = -0.2; // l_elbow (-115..0)
    q[20] = -0.1; // r_shoulder_roll (-90..0)
    q[22] = -0.2; // r_elbow
    q[12] = 0.05; // waist_pitch (0..35)
    q
}

pub fn nominal_start() -> StartState {
    StartState::nominal(&GaitParams::default())
}

fn leg(q: &[f64; JOINT_COUNT], start: usize) -> [f64; 6] {
    let mut l = [0.0; 6];
    l.copy_from_slice(&q[start..start + 6]);
    l
}

/// Sole poses in the pelvis frame from the joint angles of a sample.
pub fn soles_in_pelvis(geometry: &LegGeometry, q: &[f64; JOINT_COUNT]) -> (Transform, Transform) {
    (leg_fk(geometry, Side::Left, &leg(q, 0)), leg_fk(geometry, Side::Right, &leg(q, 6)))
}

/// World poses of the pelvis and both soles over a plan, found the way the simulator finds
/// them: the pelvis starts at the plan's start pose, and at each sample the foot that carries
/// the robot stays where it is while the joints move everything else.
pub struct PinnedRun {
    pub pelvis: Vec<Transform>,
    pub left: Vec<Transform>,
    pub right: Vec<Transform>,
}

pub fn pinned_run(geometry: &LegGeometry, plan: &Plan, initial_pelvis: Transform) -> PinnedRun {
    let mut out = PinnedRun { pelvis: Vec::new(), left: Vec::new(), right: Vec::new() };
    let Some(first) = plan.samples.first() else { return out };
    let (l0, r0) = soles_in_pelvis(geometry, &first.positions_rad);
    let mut left_w = initial_pelvis.compose(&l0);
    let mut right_w = initial_pelvis.compose(&r0);
    let mut pinned = Side::Left;
    for s in &plan.samples {
        let (l, r) = soles_in_pelvis(geometry, &s.positions_rad);
        pinned = match s.support {
            Support::Left => Side::Left,
            Support::Right => Side::Right,
            Support::Double => pinned,
        };
        let pelvis_w = match pinned {
            Side::Left => left_w.compose(&l.inverse()),
            Side::Right => right_w.compose(&r.inverse()),
        };
        left_w = pelvis_w.compose(&l);
        right_w = pelvis_w.compose(&r);
        out.pelvis.push(pelvis_w);
        out.left.push(left_w);
        out.right.push(right_w);
    }
    out
}

pub fn yaw_of(t: &Transform) -> f64 {
    t.rotation[(1, 0)].atan2(t.rotation[(0, 0)])
}
