//! Grasping-arm selection: one named strategy per feasible arm (and grasp type), scored by manipulability at
//! the grasp posture, best first.
//!
//! Feasible means: the grasp point is within the arm's length from its shoulder, and the whole grasp motion
//! plans with every joint inside its limits and CLIK converging. The score is Yoshikawa's `w` over the grasp
//! task (position plus approach axis, 5 rows; see [`crate::manipulability`]).
use nalgebra::Vector3;

use crate::chain::{ArmChain, ArmVector};
use crate::clik::check_reach;
use crate::error::PlanError;
use crate::grasp::{plan_grasp, GraspConfig, GraspType, MotionPlan};
use crate::hoap3::{Hoap3Arms, Side};
use crate::manipulability::manipulability;

/// One way to grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct Strategy {
    /// `left_arm` / `right_arm`, with `_side` / `_top` appended when more than one grasp type is offered.
    pub name: String,
    /// Arm.
    pub side: Side,
    /// Grasp type.
    pub grasp: GraspType,
    /// Manipulability at the grasp posture (the score; higher is better).
    pub manipulability: f64,
    /// The planned motion.
    pub plan: MotionPlan,
}

/// Where the arms are now: posture and gripper of each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmsState {
    /// Left arm joints, chain order.
    pub left_q: ArmVector,
    /// Left gripper.
    pub left_gripper_rad: f64,
    /// Right arm joints.
    pub right_q: ArmVector,
    /// Right gripper.
    pub right_gripper_rad: f64,
}

impl ArmsState {
    /// Everything at zero (arms hanging, grippers closed).
    #[must_use]
    pub fn zero() -> Self {
        Self { left_q: ArmVector::zeros(), left_gripper_rad: 0.0, right_q: ArmVector::zeros(), right_gripper_rad: 0.0 }
    }

    /// Posture and gripper of one arm.
    #[must_use]
    pub fn of(&self, side: Side) -> (ArmVector, f64) {
        match side {
            Side::Left => (self.left_q, self.left_gripper_rad),
            Side::Right => (self.right_q, self.right_gripper_rad),
        }
    }
}

/// Strategy name for `side` and `grasp`; the grasp type is named only when several are offered.
#[must_use]
pub fn strategy_name(side: Side, grasp: GraspType, several_grasp_types: bool) -> String {
    if several_grasp_types {
        format!("{}_arm_{}", side.as_str(), grasp.as_str())
    } else {
        format!("{}_arm", side.as_str())
    }
}

/// Every feasible strategy for grasping the point `object` (root frame), best (highest manipulability) first.
///
/// # Errors
/// [`PlanError::OutOfReachOfBothArms`] when the point is beyond both arms' length (with how far);
/// [`PlanError::NoFeasibleStrategy`] with one reason per strategy when none plans.
pub fn rank_strategies(
    arms: &Hoap3Arms,
    object: &Vector3<f64>,
    state: &ArmsState,
    grasp_types: &[GraspType],
    cfg: &GraspConfig,
) -> Result<Vec<Strategy>, PlanError> {
    let several = grasp_types.len() > 1;
    let mut excess = [0.0; 2];
    let mut out_of_reach = [false; 2];
    let mut reasons = Vec::new();
    let mut strategies = Vec::new();
    for (k, side) in Side::BOTH.into_iter().enumerate() {
        let arm = arms.arm(side);
        excess[k] = (object - arm.chain.shoulder()).norm() - arm.chain.reach_m();
        if let Err(e) = check_reach(&arm.chain, side.as_str(), object) {
            out_of_reach[k] = true;
            for &g in grasp_types {
                reasons.push((strategy_name(side, g, several), e.clone()));
            }
            continue;
        }
        let (q, gripper) = state.of(side);
        for &grasp in grasp_types {
            let name = strategy_name(side, grasp, several);
            match plan_grasp(arm, grasp, object, &q, gripper, cfg) {
                Ok(plan) => {
                    let w = manipulability(&arm.chain, &plan.contact_q, &cfg.task());
                    strategies.push(Strategy { name, side, grasp, manipulability: w, plan });
                }
                Err(PlanError::Phase { source, .. }) => reasons.push((name, source)),
                Err(other) => return Err(other),
            }
        }
    }
    if out_of_reach.iter().all(|&o| o) {
        return Err(PlanError::OutOfReachOfBothArms { left_excess_m: excess[0], right_excess_m: excess[1] });
    }
    if strategies.is_empty() {
        return Err(PlanError::NoFeasibleStrategy { reasons });
    }
    strategies.sort_by(|a, b| b.manipulability.total_cmp(&a.manipulability));
    Ok(strategies)
}

/// The strategy named `name` among `strategies`, or the best one when `name` is `None`.
///
/// # Errors
/// [`PlanError::UnknownStrategy`] listing the feasible names.
pub fn pick<'a>(strategies: &'a [Strategy], name: Option<&str>) -> Result<&'a Strategy, PlanError> {
    let found = match name {
        None => strategies.first(),
        Some(n) => strategies.iter().find(|s| s.name.eq_ignore_ascii_case(n)),
    };
    found.ok_or_else(|| PlanError::UnknownStrategy {
        name: name.unwrap_or("").to_owned(),
        feasible: strategies.iter().map(|s| s.name.clone()).collect(),
    })
}

/// How far the point is beyond the nearer arm's reach (negative when within reach of some arm).
#[must_use]
pub fn reach_excess_m(arms: &Hoap3Arms, object: &Vector3<f64>) -> f64 {
    Side::BOTH
        .iter()
        .map(|&s| (object - arms.arm(s).chain.shoulder()).norm() - arms.arm(s).chain.reach_m())
        .fold(f64::INFINITY, f64::min)
}

