//! Grasp and drop motions as joint trajectories of one arm and its gripper.
//!
//! Grasp: `approach` (joint-space move to the pre-grasp pose, a little back along the approach axis, opening
//! the gripper on the way), `pre_grasp` (straight line along the approach axis onto the grasp pose, tracked by
//! CLIK), `close` (gripper closes), `lift` (straight up), `retreat` (straight back along the approach axis).
//! Drop: `place` (joint-space move above the place pose, then straight down onto it), `open`, `retreat`.
//!
//! The task is [`TaskSpace::PositionAxis`]: the grasp point's position and the direction of the hand's approach
//! axis (the side the gripper opens to); the rotation about that axis is left to the arm, which has five joints.
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::chain::{ArmChain, ArmVector};
use crate::clik::{project_into_limits, solve, track_step, ClikConfig, Twist};
use crate::error::{ConfigError, IkError, PlanError};
use crate::hoap3::{Hoap3Arm, Side};
use crate::task::{task_error, TaskError, TaskSpace};
use crate::trajectory::{intervals, min_jerk, min_jerk_rate, JointTrajectory};

/// How the hand meets the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspType {
    /// Approach horizontally towards the body's midline, palm facing inward (for an upright object).
    Side,
    /// Approach from above, the approach axis pointing down.
    Top,
}

impl GraspType {
    /// `"side"` or `"top"`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Side => "side",
            Self::Top => "top",
        }
    }
}

/// Motion settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Approach axis of the hand in the tool (grasp) frame: the side the gripper opens to.
    pub approach_axis_tool: [f64; 3],
    /// Side-grasp approach directions tried, as yaws in the root frame for the left arm (mirrored for the right),
    /// most natural first; the feasible one with the highest manipulability wins.
    pub side_approach_yaws_deg: Vec<f64>,
    /// Pre-grasp pose this far back along the approach axis.
    pub approach_distance_m: f64,
    /// Lift after closing.
    pub lift_height_m: f64,
    /// Retreat along the approach axis after lifting (grasp) or after opening (drop).
    pub retreat_distance_m: f64,
    /// Trajectory sample period.
    pub sample_period_s: f64,
    /// Speed of the straight-line segments.
    pub linear_speed_m_s: f64,
    /// Peak joint speed of joint-space moves.
    pub max_joint_speed_rad_s: f64,
    /// Shortest segment.
    pub min_segment_s: f64,
    /// Gripper position when open.
    pub gripper_open_rad: f64,
    /// Gripper position when closed on an object (slightly past 0 to press).
    pub gripper_closed_rad: f64,
    /// Time to open or close the gripper.
    pub gripper_duration_s: f64,
    /// A straight-line segment fails when CLIK lags its path by more than this.
    pub max_tracking_error_m: f64,
    /// Solver settings.
    pub clik: ClikConfig,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            approach_axis_tool: [1.0, 0.0, 0.0],
            side_approach_yaws_deg: vec![-90.0, -120.0, -60.0, -150.0],
            approach_distance_m: 0.04,
            lift_height_m: 0.03,
            retreat_distance_m: 0.04,
            sample_period_s: 0.02,
            linear_speed_m_s: 0.05,
            max_joint_speed_rad_s: 1.0,
            min_segment_s: 0.4,
            gripper_open_rad: 0.8,
            gripper_closed_rad: -0.05,
            gripper_duration_s: 0.6,
            max_tracking_error_m: 0.005,
            clik: ClikConfig::default(),
        }
    }
}

impl GraspConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.clik.validate()?;
        let axis = Vector3::from(self.approach_axis_tool);
        if !(axis.norm() > 0.5 && axis.norm().is_finite()) {
            return Err(ConfigError { field: "approach_axis_tool", value: axis.norm(), reason: "must be a unit vector" });
        }
        if self.side_approach_yaws_deg.is_empty() || !self.side_approach_yaws_deg.iter().all(|y| y.is_finite()) {
            return Err(ConfigError {
                field: "side_approach_yaws_deg",
                value: self.side_approach_yaws_deg.len() as f64,
                reason: "needs at least one finite yaw",
            });
        }
        for (field, value) in [
            ("approach_distance_m", self.approach_distance_m),
            ("lift_height_m", self.lift_height_m),
            ("retreat_distance_m", self.retreat_distance_m),
        ] {
            if !(0.0..0.2).contains(&value) {
                return Err(ConfigError { field, value, reason: "must lie in [0, 0.2)" });
            }
        }
        for (field, value) in [
            ("sample_period_s", self.sample_period_s),
            ("linear_speed_m_s", self.linear_speed_m_s),
            ("max_joint_speed_rad_s", self.max_joint_speed_rad_s),
            ("min_segment_s", self.min_segment_s),
            ("gripper_duration_s", self.gripper_duration_s),
            ("max_tracking_error_m", self.max_tracking_error_m),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(ConfigError { field, value, reason: "must be positive" });
            }
        }
        Ok(())
    }

    /// Gripper open/closed inside the arm's gripper limits.
    ///
    /// # Errors
    /// When a gripper position is beyond the URDF limits.
    pub fn validate_for(&self, arm: &Hoap3Arm) -> Result<(), ConfigError> {
        for (field, value) in [("gripper_open_rad", self.gripper_open_rad), ("gripper_closed_rad", self.gripper_closed_rad)]
        {
            if !arm.gripper_limit.contains(value, 0.0) {
                return Err(ConfigError { field, value, reason: "outside the gripper's URDF limits" });
            }
        }
        Ok(())
    }

    /// The task the grasp motions track.
    #[must_use]
    pub fn task(&self) -> TaskSpace {
        TaskSpace::PositionAxis { tool_axis: Unit::new_normalize(Vector3::from(self.approach_axis_tool)) }
    }
}

/// Time span of one named phase inside a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseSpan {
    /// `approach`, `pre_grasp`, `close`, `lift`, `retreat`, `place` or `open`.
    pub name: &'static str,
    /// Start, seconds from the trajectory start.
    pub start_s: f64,
    /// End.
    pub end_s: f64,
}

/// A planned grasp or drop.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionPlan {
    /// Five arm joints then the gripper.
    pub trajectory: JointTrajectory,
    /// Phases, in order, covering the trajectory.
    pub phases: Vec<PhaseSpan>,
    /// Arm posture at the grasp (or place) pose.
    pub contact_q: ArmVector,
    /// Pose error achieved there (position, approach-axis angle).
    pub contact_error: TaskError,
    /// Tool pose at the contact posture (root frame).
    pub contact_pose: Isometry3<f64>,
    /// Arm posture at the end.
    pub final_q: ArmVector,
    /// Gripper position at the end.
    pub final_gripper_rad: f64,
}

impl MotionPlan {
    /// The span of phase `name`, if the plan has it.
    #[must_use]
    pub fn phase(&self, name: &str) -> Option<&PhaseSpan> {
        self.phases.iter().find(|p| p.name == name)
    }
}

/// Candidate approach directions (unit, root frame) of `grasp` with the arm on `side`, most natural first.
///
/// HOAP-3's elbow bends one way only (forward, negative) and its wrist turns at most 60 degrees, so with the
/// gripper opening towards the hand's +x the side grasps that solve in front of the chest have the palm facing
/// the body's midline and somewhat backwards: for the left arm, horizontal directions at the yaws listed in
/// [`GraspConfig::side_approach_yaws_deg`] (-90 degrees is straight inward, along -y); the right arm mirrors them.
/// A top grasp (approach straight down) is offered for completeness; in front of the robot it rarely solves.
#[must_use]
pub fn approach_directions(grasp: GraspType, side: Side, cfg: &GraspConfig) -> Vec<Vector3<f64>> {
    match grasp {
        GraspType::Top => vec![-Vector3::z()],
        GraspType::Side => {
            let mirror = if side == Side::Left { 1.0 } else { -1.0 };
            cfg.side_approach_yaws_deg
                .iter()
                .map(|yaw| {
                    let y = (mirror * yaw).to_radians();
                    Vector3::new(y.cos(), y.sin(), 0.0)
                })
                .collect()
        }
    }
}

/// A pose at `point` whose tool `tool_axis` points along `direction` (the rest of the rotation is the smallest
/// rotation doing that; the task ignores it).
#[must_use]
pub fn axis_target(point: &Vector3<f64>, tool_axis: &Vector3<f64>, direction: &Vector3<f64>) -> Isometry3<f64> {
    let rotation = UnitQuaternion::rotation_between(tool_axis, direction).unwrap_or_else(|| {
        let (u, _) = crate::task::perpendicular_pair(tool_axis);
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(u), std::f64::consts::PI)
    });
    Isometry3::from_parts(Translation3::from(*point), rotation)
}

/// Builds a trajectory segment by segment.
struct Builder<'a> {
    arm: &'a Hoap3Arm,
    cfg: &'a GraspConfig,
    task: TaskSpace,
    trajectory: JointTrajectory,
    phases: Vec<PhaseSpan>,
    q: ArmVector,
    gripper: f64,
}

impl<'a> Builder<'a> {
    fn new(arm: &'a Hoap3Arm, cfg: &'a GraspConfig, q: ArmVector, gripper: f64) -> Self {
        let mut names: Vec<String> = arm.chain.joint_names().iter().map(|s| (*s).to_owned()).collect();
        names.push(arm.gripper_joint.clone());
        let mut b =
            Self { arm, cfg, task: cfg.task(), trajectory: JointTrajectory::new(names), phases: Vec::new(), q, gripper };
        b.push();
        b
    }

    fn push(&mut self) {
        let mut p: Vec<f64> = self.q.iter().copied().collect();
        p.push(self.gripper);
        self.trajectory.push_after(self.cfg.sample_period_s, p);
    }

    fn phase(&mut self, name: &'static str, start_s: f64) {
        self.phases.push(PhaseSpan { name, start_s, end_s: self.trajectory.duration_s() });
    }

    /// Joint-space minimum-jerk move to `q_to` with the gripper going to `g_to`. Inside the joint box all the
    /// way, since both ends are and the box is convex.
    fn joint_move(&mut self, q_to: &ArmVector, g_to: f64) {
        let (q0, g0) = (self.q, self.gripper);
        let spread = (q_to - q0).amax().max((g_to - g0).abs());
        // Peak speed of a minimum-jerk move is 1.875 times the mean.
        let duration = (1.875 * spread / self.cfg.max_joint_speed_rad_s).max(self.cfg.min_segment_s);
        let n = intervals(duration, self.cfg.sample_period_s);
        for k in 1..=n {
            let s = min_jerk(k as f64 / n as f64);
            self.q = q0 + (q_to - q0) * s;
            self.gripper = g0 + (g_to - g0) * s;
            self.push();
        }
    }

    fn gripper_move(&mut self, g_to: f64) {
        let g0 = self.gripper;
        let n = intervals(self.cfg.gripper_duration_s, self.cfg.sample_period_s);
        for k in 1..=n {
            self.gripper = g0 + (g_to - g0) * min_jerk(k as f64 / n as f64);
            self.push();
        }
    }

    /// Straight line of the tool point from `from` to `to` (same approach axis), tracked by CLIK with
    /// feed-forward velocity, then settled onto `to`.
    fn line(&mut self, from: &Isometry3<f64>, to: &Isometry3<f64>) -> Result<(), IkError> {
        let delta = to.translation.vector - from.translation.vector;
        let duration = (delta.norm() / self.cfg.linear_speed_m_s).max(self.cfg.min_segment_s);
        let n = intervals(duration, self.cfg.sample_period_s);
        let dt = duration / n as f64;
        for k in 1..=n {
            let tau = k as f64 / n as f64;
            let desired = Isometry3::from_parts(
                Translation3::from(from.translation.vector + delta * min_jerk(tau)),
                to.rotation,
            );
            let twist = Twist { linear: delta * (min_jerk_rate(tau) / duration), angular: Vector3::zeros() };
            let step = track_step(&self.arm.chain, &self.task, &self.q, &desired, &twist, dt, &self.cfg.clik);
            if step.error_before.position_m > self.cfg.max_tracking_error_m {
                return Err(IkError::NotConverged {
                    iterations: k,
                    position_error_m: step.error_before.position_m,
                    orientation_error_rad: step.error_before.orientation_rad,
                });
            }
            self.q = step.q;
            self.push();
        }
        // Tracking leaves a small lag at the end; settle on the exact pose from where the arm is, so the last
        // sample is the converged posture and stays continuous with the path.
        let settle = ClikConfig { restarts: 0, ..self.cfg.clik };
        let sol = solve(&self.arm.chain, self.arm.side.as_str(), &self.task, to, &self.q, &settle)?;
        self.q = sol.q;
        self.push();
        Ok(())
    }

    fn finish(mut self, contact_q: ArmVector, contact_target: &Isometry3<f64>) -> MotionPlan {
        self.trajectory.fill_velocities();
        let contact_pose = self.arm.chain.forward(&contact_q).0;
        MotionPlan {
            contact_error: task_error(&self.task, &contact_pose, contact_target),
            contact_pose,
            contact_q,
            final_q: self.q,
            final_gripper_rad: self.gripper,
            trajectory: self.trajectory,
            phases: self.phases,
        }
    }
}

fn check_start(q: &ArmVector, gripper_rad: f64) -> Result<(), PlanError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(PlanError::BadInput { what: "arm posture" });
    }
    if !gripper_rad.is_finite() {
        return Err(PlanError::BadInput { what: "gripper position" });
    }
    Ok(())
}

fn phase_err(phase: &'static str) -> impl FnOnce(IkError) -> PlanError {
    move |source| PlanError::Phase { phase, source }
}

/// Plans a grasp of the grasp point `object` (root frame) with `arm`, from posture `q_start` and gripper
/// position `gripper_rad`.
///
/// # Errors
/// [`PlanError::Phase`] naming the phase that failed and why (out of reach, joint limit, no convergence);
/// [`PlanError::BadInput`] for non-finite input.
pub fn plan_grasp(
    arm: &Hoap3Arm,
    grasp: GraspType,
    object: &Vector3<f64>,
    q_start: &ArmVector,
    gripper_rad: f64,
    cfg: &GraspConfig,
) -> Result<MotionPlan, PlanError> {
    best_over_directions(arm, grasp, cfg, |a| plan_grasp_along(arm, &a, object, q_start, gripper_rad, cfg))
}

/// Tries every candidate direction, keeps the feasible plan with the highest manipulability at contact, or the
/// first direction's error when none works.
fn best_over_directions(
    arm: &Hoap3Arm,
    grasp: GraspType,
    cfg: &GraspConfig,
    mut plan: impl FnMut(Vector3<f64>) -> Result<MotionPlan, PlanError>,
) -> Result<MotionPlan, PlanError> {
    let task = cfg.task();
    let mut best: Option<(f64, MotionPlan)> = None;
    let mut first_error = None;
    for a in approach_directions(grasp, arm.side, cfg) {
        match plan(a) {
            Ok(p) => {
                let w = crate::manipulability::manipulability(&arm.chain, &p.contact_q, &task);
                if best.as_ref().is_none_or(|(bw, _)| w > *bw) {
                    best = Some((w, p));
                }
            }
            Err(e) => {
                if first_error.is_none() {
                    first_error = Some(e);
                }
            }
        }
    }
    match (best, first_error) {
        (Some((_, p)), _) => Ok(p),
        (None, Some(e)) => Err(e),
        (None, None) => Err(PlanError::BadInput { what: "approach directions" }),
    }
}

/// Plans a grasp of `object` with the hand approaching along the unit direction `a` (root frame).
///
/// # Errors
/// As [`plan_grasp`].
pub fn plan_grasp_along(
    arm: &Hoap3Arm,
    a: &Vector3<f64>,
    object: &Vector3<f64>,
    q_start: &ArmVector,
    gripper_rad: f64,
    cfg: &GraspConfig,
) -> Result<MotionPlan, PlanError> {
    check_start(q_start, gripper_rad)?;
    let task = cfg.task();
    let tool_axis = Vector3::from(cfg.approach_axis_tool).normalize();
    let a = a.normalize();
    let grasp_pose = axis_target(object, &tool_axis, &a);
    let pre_pose = axis_target(&(object - a * cfg.approach_distance_m), &tool_axis, &a);
    let side = arm.side.as_str();
    // Solve the grasp pose first (it is what must be reachable), then the pre-grasp from there, so that both lie on
    // the same branch of the arm's solutions and the straight line between them is short in joint space.
    let contact = solve(&arm.chain, side, &task, &grasp_pose, q_start, &cfg.clik).map_err(phase_err("pre_grasp"))?;
    let pre = solve(&arm.chain, side, &task, &pre_pose, &contact.q, &cfg.clik).map_err(phase_err("approach"))?;
    let start = project_into_limits(&arm.chain, q_start, 0.0);
    let mut b = Builder::new(arm, cfg, start, gripper_rad);

    let t = b.trajectory.duration_s();
    b.joint_move(&pre.q, cfg.gripper_open_rad);
    b.phase("approach", t);

    let t = b.trajectory.duration_s();
    b.line(&pre_pose, &grasp_pose).map_err(phase_err("pre_grasp"))?;
    b.phase("pre_grasp", t);
    let contact_q = b.q;

    let t = b.trajectory.duration_s();
    b.gripper_move(cfg.gripper_closed_rad);
    b.phase("close", t);

    let t = b.trajectory.duration_s();
    let lifted = Isometry3::from_parts(
        Translation3::from(object + Vector3::z() * cfg.lift_height_m),
        grasp_pose.rotation,
    );
    b.line(&grasp_pose, &lifted).map_err(phase_err("lift"))?;
    b.phase("lift", t);

    let t = b.trajectory.duration_s();
    let back = Isometry3::from_parts(
        Translation3::from(lifted.translation.vector - a * cfg.retreat_distance_m),
        grasp_pose.rotation,
    );
    b.line(&lifted, &back).map_err(phase_err("retreat"))?;
    b.phase("retreat", t);
    Ok(b.finish(contact_q, &grasp_pose))
}

/// Plans a drop: the grasp point to `place` (root frame) with the approach axis as for `grasp`, open, retreat.
///
/// # Errors
/// As [`plan_grasp`].
pub fn plan_drop(
    arm: &Hoap3Arm,
    grasp: GraspType,
    place: &Vector3<f64>,
    q_start: &ArmVector,
    gripper_rad: f64,
    cfg: &GraspConfig,
) -> Result<MotionPlan, PlanError> {
    best_over_directions(arm, grasp, cfg, |a| plan_drop_along(arm, &a, place, q_start, gripper_rad, cfg))
}

/// Plans a drop at `place` with the approach axis along the unit direction `a` (root frame).
///
/// # Errors
/// As [`plan_grasp`].
pub fn plan_drop_along(
    arm: &Hoap3Arm,
    a: &Vector3<f64>,
    place: &Vector3<f64>,
    q_start: &ArmVector,
    gripper_rad: f64,
    cfg: &GraspConfig,
) -> Result<MotionPlan, PlanError> {
    check_start(q_start, gripper_rad)?;
    let task = cfg.task();
    let tool_axis = Vector3::from(cfg.approach_axis_tool).normalize();
    let a = a.normalize();
    let place_pose = axis_target(place, &tool_axis, &a);
    let above_pose = axis_target(&(place + Vector3::z() * cfg.lift_height_m), &tool_axis, &a);
    let side = arm.side.as_str();
    let contact = solve(&arm.chain, side, &task, &place_pose, q_start, &cfg.clik).map_err(phase_err("place"))?;
    let above = solve(&arm.chain, side, &task, &above_pose, &contact.q, &cfg.clik).map_err(phase_err("place"))?;
    let start = project_into_limits(&arm.chain, q_start, 0.0);
    let mut b = Builder::new(arm, cfg, start, gripper_rad);

    let t = b.trajectory.duration_s();
    b.joint_move(&above.q, gripper_rad);
    b.line(&above_pose, &place_pose).map_err(phase_err("place"))?;
    b.phase("place", t);
    let contact_q = b.q;

    let t = b.trajectory.duration_s();
    b.gripper_move(cfg.gripper_open_rad);
    b.phase("open", t);

    let t = b.trajectory.duration_s();
    let back = Isometry3::from_parts(Translation3::from(place - a * cfg.retreat_distance_m), place_pose.rotation);
    b.line(&place_pose, &back).map_err(phase_err("retreat"))?;
    b.phase("retreat", t);
    Ok(b.finish(contact_q, &place_pose))
}
