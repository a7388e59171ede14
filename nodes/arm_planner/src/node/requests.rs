//! The node's requests turned into plans or refusals, sans-IO: strategy listing, grab, drop and head goals
//! checked against what the robot knows (object models, sightings, holdings, joint states) and planned with the
//! library. Every refusal is a [`RequestError`] whose text is what the gateway passes on as the KO reason.
use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, Vector3};
use thiserror::Error;

use crate::chain::{ArmVector, ARM_DOF};
use crate::error::{HeadError, PlanError};
use crate::head::{plan_head, HeadPose, HEAD_PAN, HEAD_TILT};
use crate::hoap3::{HeadLimits, Hoap3Arms, Side};
use crate::node::params::ArmPlannerParams;
use crate::node::world::{
    grasp_point_base, Catalogue, DetectionMemory, HeldObject, HoldError, Holdings,
    ObjectError, Sighting,
};
use crate::selection::{pick, rank_strategies, ArmsState, Strategy};
use crate::trajectory::JointTrajectory;

/// Why a request is refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RequestError {
    /// Unknown, not graspable or not seen.
    #[error(transparent)]
    Object(#[from] ObjectError),
    /// Already held, hand full, not held.
    #[error(transparent)]
    Hold(#[from] HoldError),
    /// No arm can do it (out of reach, joint limits, no convergence, unknown strategy).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The head cannot go there.
    #[error("{joint} to {requested_deg:.1} deg is beyond its limits [{lower_deg:.1}, {upper_deg:.1}] deg")]
    HeadLimit {
        /// Joint.
        joint: String,
        /// Requested angle.
        requested_deg: f64,
        /// Lower URDF limit.
        lower_deg: f64,
        /// Upper URDF limit.
        upper_deg: f64,
    },
    /// NaN or infinity in a request.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// The joint states do not name a joint the motion needs (no `/joint_states` yet, or another robot).
    #[error("no position known for joint {joint} (no /joint_states received yet?)")]
    NoJointState {
        /// Joint.
        joint: String,
    },
    /// A drop's place that the holding arm does not reach from where the robot stands.
    #[error("the place {place} is out of the {arm} arm's reach from here: {reason}")]
    PlaceOutOfReach {
        /// The place, odom frame.
        place: String,
        /// The holding arm.
        arm: &'static str,
        /// Why (the planner's first reason, and where it would be reached from).
        reason: String,
    },
    /// Every strategy that plans uses a hand that is already full.
    #[error("every arm that can reach {object:?} is busy: {reasons}")]
    HandsBusy {
        /// Object.
        object: String,
        /// One reason per hand.
        reasons: String,
    },
    /// The configuration does not fit the robot model.
    #[error("configuration: {reason}")]
    Config {
        /// Why.
        reason: String,
    },
}

impl From<HeadError> for RequestError {
    fn from(e: HeadError) -> Self {
        match e {
            HeadError::BeyondLimit { joint, requested_rad, lower_rad, upper_rad } => Self::HeadLimit {
                joint,
                requested_deg: requested_rad.to_degrees(),
                lower_deg: lower_rad.to_degrees(),
                upper_deg: upper_rad.to_degrees(),
            },
            HeadError::NonFinite { what } => Self::NonFinite { what },
        }
    }
}

/// The latest joint positions by name.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointPositions {
    positions: BTreeMap<String, f64>,
}

impl JointPositions {
    /// Overwrites the positions of the named joints (a `/joint_states` message).
    pub fn update(&mut self, names: &[String], positions: &[f64]) {
        for (n, &p) in names.iter().zip(positions) {
            if p.is_finite() {
                self.positions.insert(n.clone(), p);
            }
        }
    }

    /// The position of `joint`.
    ///
    /// # Errors
    /// [`RequestError::NoJointState`].
    pub fn get(&self, joint: &str) -> Result<f64, RequestError> {
        self.positions.get(joint).copied().ok_or_else(|| RequestError::NoJointState { joint: joint.to_owned() })
    }

    /// Positions of `joints`, in that order.
    ///
    /// # Errors
    /// [`RequestError::NoJointState`] for the first one missing.
    pub fn of(&self, joints: &[String]) -> Result<Vec<f64>, RequestError> {
        joints.iter().map(|j| self.get(j)).collect()
    }

    /// Arm postures and grippers.
    ///
    /// # Errors
    /// [`RequestError::NoJointState`].
    pub fn arms_state(&self) -> Result<ArmsState, RequestError> {
        let arm = |side: Side| -> Result<(ArmVector, f64), RequestError> {
            let names = side.arm_joints();
            let mut q = ArmVector::zeros();
            for (i, n) in names.iter().enumerate().take(ARM_DOF) {
                q[i] = self.get(n)?;
            }
            Ok((q, self.get(side.gripper_joint())?))
        };
        let (left_q, left_gripper_rad) = arm(Side::Left)?;
        let (right_q, right_gripper_rad) = arm(Side::Right)?;
        Ok(ArmsState { left_q, left_gripper_rad, right_q, right_gripper_rad })
    }

    /// Head pan and tilt.
    ///
    /// # Errors
    /// [`RequestError::NoJointState`].
    pub fn head(&self) -> Result<HeadPose, RequestError> {
        Ok(HeadPose { pan_rad: self.get(HEAD_PAN)?, tilt_rad: self.get(HEAD_TILT)? })
    }
}

/// Everything a request is planned against, borrowed from the node's state at one instant.
#[derive(Debug, Clone, Copy)]
pub struct PlanContext<'a> {
    /// Arm chains at the current waist pitch.
    pub arms: &'a Hoap3Arms,
    /// Parameters in force.
    pub params: &'a ArmPlannerParams,
    /// Object models.
    pub catalogue: &'a Catalogue,
    /// Latest sightings.
    pub memory: &'a DetectionMemory,
    /// What the hands hold.
    pub holdings: &'a Holdings,
    /// `/odom` pose of `base_link` (none before the first message).
    pub odom: Option<&'a Isometry3<f64>>,
    /// Latest joint positions.
    pub joints: &'a JointPositions,
}

/// The feasible strategies for `object_id`, best first, and where the robot believes the grasp point is.
#[derive(Debug, Clone, PartialEq)]
pub struct StrategyList {
    /// Best first; only arms whose hand is free.
    pub strategies: Vec<Strategy>,
    /// Grasp point in `base_link`.
    pub grasp_point_base: Point3<f64>,
    /// The sighting it comes from.
    pub sighting: Sighting,
}

/// Lists the strategies able to grasp `object_id` now.
///
/// # Errors
/// Unknown, not graspable, not seen, already held, out of reach (with how far), every able hand full.
pub fn list_strategies(ctx: &PlanContext<'_>, object_id: &str) -> Result<StrategyList, RequestError> {
    let model = ctx.catalogue.graspable(object_id)?;
    ctx.holdings.check_grab(object_id)?;
    let (point, sighting) = grasp_point_base(ctx.memory, model, ctx.odom)?;
    let state = ctx.joints.arms_state()?;
    for side in Side::BOTH {
        ctx.params.grasp.validate_for(ctx.arms.arm(side)).map_err(|e| RequestError::Config { reason: e.to_string() })?;
    }
    let ranked = rank_strategies(ctx.arms, &point.coords, &state, &ctx.params.grasp_types, &ctx.params.grasp)?;
    let (free, busy): (Vec<Strategy>, Vec<Strategy>) =
        ranked.into_iter().partition(|s| ctx.holdings.hand_busy(s.side).is_none());
    if free.is_empty() {
        let reasons = busy
            .iter()
            .filter_map(|s| ctx.holdings.hand_busy(s.side).map(|e| e.to_string()))
            .collect::<Vec<_>>()
            .join("; ");
        return Err(RequestError::HandsBusy { object: object_id.to_owned(), reasons });
    }
    Ok(StrategyList { strategies: free, grasp_point_base: point, sighting })
}

/// A grab ready to execute.
#[derive(Debug, Clone, PartialEq)]
pub struct GrabPlan {
    /// The strategy chosen (with its motion).
    pub strategy: Strategy,
    /// Where the robot believes the grasp point is (`base_link`).
    pub grasp_point_base: Point3<f64>,
    /// The object as it will sit in the hand, for the bookkeeping once the grasp is done.
    pub held: HeldObject,
}

/// Plans a grab of `object_id` with the named strategy (`None`: the best).
///
/// # Errors
/// As [`list_strategies`], plus an unknown or infeasible strategy name (listing the feasible ones).
pub fn plan_grab(ctx: &PlanContext<'_>, object_id: &str, strategy: Option<&str>) -> Result<GrabPlan, RequestError> {
    let model = ctx.catalogue.graspable(object_id)?;
    let list = list_strategies(ctx, object_id)?;
    let chosen = pick(&list.strategies, strategy)?.clone();
    // The object stands upright (odom z) with its grasp point at the contact: its base is grasp_height below.
    let up = up_in_base(ctx.odom);
    let base_point = list.grasp_point_base - up * model.grasp_height_m;
    let base_pose = Isometry3::from_parts(base_point.coords.into(), ctx.odom.map_or_else(nalgebra::UnitQuaternion::identity, |o| o.rotation.inverse()));
    let held = HeldObject {
        object_id: object_id.to_owned(),
        side: chosen.side,
        grasp: chosen.grasp,
        strategy: chosen.name.clone(),
        base_in_tool: chosen.plan.contact_pose.inverse() * base_pose,
        contact_base: list.grasp_point_base,
    };
    Ok(GrabPlan { strategy: chosen, grasp_point_base: list.grasp_point_base, held })
}

/// The odom frame's up axis in `base_link` (plain z before any odometry).
fn up_in_base(odom: Option<&Isometry3<f64>>) -> Vector3<f64> {
    odom.map_or_else(Vector3::z, |o| o.rotation.inverse() * Vector3::z())
}

/// A head goal as the action gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadGoal {
    /// Add to the current angles.
    pub relative: bool,
    /// Pan, degrees, positive left.
    pub pan_deg: f64,
    /// Tilt, degrees, positive down.
    pub tilt_deg: f64,
}

/// Plans a head goal from the current head pose.
///
/// # Errors
/// [`RequestError::HeadLimit`] naming the joint and its limits in degrees; [`RequestError::NonFinite`].
pub fn plan_head_goal(
    limits: &HeadLimits,
    current: &HeadPose,
    goal: &HeadGoal,
    params: &ArmPlannerParams,
) -> Result<(JointTrajectory, HeadPose), RequestError> {
    if !(goal.pan_deg.is_finite() && goal.tilt_deg.is_finite()) {
        return Err(RequestError::NonFinite { what: "head goal" });
    }
    let target = if goal.relative {
        HeadPose { pan_rad: current.pan_rad + goal.pan_deg.to_radians(), tilt_rad: current.tilt_rad + goal.tilt_deg.to_radians() }
    } else {
        HeadPose { pan_rad: goal.pan_deg.to_radians(), tilt_rad: goal.tilt_deg.to_radians() }
    };
    Ok((plan_head(limits, current, &target, &params.head)?, target))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::GraspType;
    use crate::node::test_fixture::fixture;

    #[test]
    fn both_arms_case_lists_two_strategies_best_first() {
        let f = fixture([0.09, 0.0, 0.09]);
        let list = list_strategies(&f.ctx(), "antenna").expect("both reach");
        let names: Vec<&str> = list.strategies.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(list.strategies[0].manipulability >= list.strategies[1].manipulability);
        assert!((list.grasp_point_base - Point3::new(0.09, 0.0, 0.09)).norm() < 1e-9);
    }

    #[test]
    fn a_full_hand_is_not_offered_and_an_unreachable_object_says_how_far() {
        let mut f = fixture([0.09, 0.0, 0.09]);
        let other = HeldObject {
            object_id: "rock".into(),
            side: Side::Left,
            grasp: GraspType::Side,
            strategy: "left_arm".into(),
            base_in_tool: Isometry3::identity(),
            contact_base: Point3::origin(),
        };
        f.holdings.grasped(other).expect("free");
        let list = list_strategies(&f.ctx(), "antenna").expect("right arm reaches");
        assert_eq!(list.strategies.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), vec!["right_arm"]);
        let e = plan_grab(&f.ctx(), "antenna", Some("left_arm")).expect_err("full hand used");
        assert!(e.to_string().contains("right_arm"), "{e}");

        let far = fixture([0.8, 0.0, 0.0]);
        let e = list_strategies(&far.ctx(), "antenna").expect_err("far object reached");
        assert!(matches!(e, RequestError::Plan(PlanError::OutOfReachOfBothArms { .. })), "{e}");
        assert!(e.to_string().contains("beyond the left arm"), "{e}");
    }

    #[test]
    fn a_grab_leaves_the_objects_base_the_grasp_height_below_the_hand() {
        let mut f = fixture([0.09, 0.0, 0.09]);
        let grab = plan_grab(&f.ctx(), "antenna", None).expect("plans");
        assert!(grab.strategy.plan.contact_error.position_m < 1e-3);
        let base_at_contact = grab.strategy.plan.contact_pose * grab.held.base_in_tool;
        assert!((base_at_contact.translation.vector - Vector3::new(0.09, 0.0, 0.09 - 0.36)).norm() < 1e-9);
        f.holdings.grasped(grab.held.clone()).expect("free hand");
        // Held already: a second grab is refused.
        assert!(matches!(list_strategies(&f.ctx(), "antenna"), Err(RequestError::Hold(HoldError::AlreadyHeld { .. }))));
    }

    #[test]
    fn head_goals_absolute_relative_and_beyond_limits() {
        let arms = Hoap3Arms::hoap3().expect("model");
        let p = ArmPlannerParams::default();
        let current = HeadPose { pan_rad: 0.2, tilt_rad: 0.0 };
        let (traj, target) =
            plan_head_goal(&arms.head, &current, &HeadGoal { relative: true, pan_deg: 10.0, tilt_deg: -20.0 }, &p)
                .expect("within limits");
        assert!((target.pan_rad - (0.2 + 10f64.to_radians())).abs() < 1e-12);
        assert!((target.tilt_rad + 20f64.to_radians()).abs() < 1e-12);
        assert_eq!(traj.joint_names, vec![HEAD_PAN.to_owned(), HEAD_TILT.to_owned()]);
        let (_, target) =
            plan_head_goal(&arms.head, &current, &HeadGoal { relative: false, pan_deg: -30.0, tilt_deg: 10.0 }, &p)
                .expect("within limits");
        assert!((target.pan_rad + 30f64.to_radians()).abs() < 1e-12);
        // Tilt's URDF limits are -45..15 degrees: 30 down is refused with the limit in degrees.
        let e = plan_head_goal(&arms.head, &current, &HeadGoal { relative: false, pan_deg: 0.0, tilt_deg: 30.0 }, &p)
            .expect_err("beyond limit accepted");
        assert!(matches!(&e, RequestError::HeadLimit { joint, .. } if joint == HEAD_TILT), "{e}");
        assert!(e.to_string().contains("15.0] deg"), "{e}");
        // Relative moves add up: 0.2 rad + 55 degrees is beyond the 60-degree pan limit.
        let e = plan_head_goal(&arms.head, &current, &HeadGoal { relative: true, pan_deg: 55.0, tilt_deg: 0.0 }, &p)
            .expect_err("beyond limit accepted");
        assert!(e.to_string().contains("head_pan") && e.to_string().contains("60.0] deg"), "{e}");
        assert!(matches!(
            plan_head_goal(&arms.head, &current, &HeadGoal { relative: true, pan_deg: f64::NAN, tilt_deg: 0.0 }, &p),
            Err(RequestError::NonFinite { .. })
        ));
    }

    #[test]
    fn missing_joint_states_are_a_reason_not_a_panic() {
        let mut f = fixture([0.09, 0.0, 0.09]);
        f.joints = JointPositions::default();
        let e = list_strategies(&f.ctx(), "antenna").expect_err("planned without joints");
        assert!(matches!(e, RequestError::NoJointState { .. }), "{e}");
    }
}
