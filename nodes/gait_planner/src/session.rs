//! One motion request executed over time, sans-IO: a walk, a turn or a GOTO route planned whole
//! before anything moves, then advanced by the caller's clock, with feedback, chaining of the
//! primitives' plans and cancel at the nearest stable posture. The node wraps this in actions.

use crate::error::PlanError;
use crate::geometry::Pose2;
use crate::goto::Primitive;
use crate::joints::JointVector;
use crate::params::GaitParams;
use crate::plan::{GaitPlanner, Plan, StartState};

/// Body pose (between the feet, where the CoM rests) of a robot standing with its pelvis at
/// `pelvis`: GOTO routes are planned for the body, odometry reports the pelvis.
pub fn body_from_pelvis(params: &GaitParams, pelvis: &Pose2) -> Pose2 {
    pelvis.compose(&Pose2::new(params.com_offset_x_m, params.com_offset_y_m, 0.0))
}

/// Inverse of [`body_from_pelvis`].
pub fn pelvis_from_body(params: &GaitParams, body: &Pose2) -> Pose2 {
    body.compose(&Pose2::new(-params.com_offset_x_m, -params.com_offset_y_m, 0.0))
}

/// How much later than asked a cancel may leave the plan when it cannot leave it at once
/// ([`GaitPlanner::cancel_nearest`]).
pub const CANCEL_SEARCH_S: f64 = 0.5;

/// What the caller should do after [`Session::tick`].
#[derive(Debug, Clone)]
pub enum Tick {
    /// The current trajectory is still running.
    Running { steps_done: usize, steps_total: usize },
    /// Send this plan now: it starts where the previous one ended.
    Next { plan: Box<Plan>, steps_done: usize, steps_total: usize },
    /// All done; the robot stands in double support at `planned_pose` (pelvis, odom frame).
    Finished { planned_pose: Pose2, steps_done: usize, cancelled: bool },
}

/// A request in execution.
#[derive(Debug, Clone)]
pub struct Session {
    plans: Vec<Plan>,
    current: usize,
    started_at_s: f64,
    /// Requested steps of the plans before `current`.
    steps_before: usize,
    steps_total: usize,
    /// Pelvis pose in odom at the start of plan `current`.
    pose_at_current: Pose2,
    cancelled: bool,
}

impl Session {
    /// Plan every primitive (each from where the previous ends) and check them all; on success
    /// return the session and the first plan to send at `now_s`. `pose` is the pelvis pose in
    /// the odom frame, `start` the posture measured now, `hold` the joint values to keep for the
    /// non-leg joints.
    pub fn start(
        planner: &GaitPlanner,
        primitives: &[Primitive],
        start: &StartState,
        hold: &JointVector,
        pose: Pose2,
        now_s: f64,
    ) -> Result<(Session, Plan), PlanError> {
        if primitives.is_empty() {
            return Err(PlanError::ZeroSteps);
        }
        let mut plans = Vec::with_capacity(primitives.len());
        let mut from = *start;
        for p in primitives {
            let plan = planner.plan(&p.motion(), &from, hold)?;
            from = plan.end_state();
            plans.push(plan);
        }
        let steps_total = plans.iter().map(|p| p.requested_steps).sum();
        let first = plans[0].clone();
        let session = Session {
            plans,
            current: 0,
            started_at_s: now_s,
            steps_before: 0,
            steps_total,
            pose_at_current: pose,
            cancelled: false,
        };
        Ok((session, first))
    }

    pub fn steps_total(&self) -> usize {
        self.steps_total
    }

    /// The plan being executed.
    pub fn current_plan(&self) -> &Plan {
        &self.plans[self.current]
    }

    /// Pelvis pose in odom where the whole request is planned to end.
    pub fn planned_final_pose(&self) -> Pose2 {
        self.plans[self.current..]
            .iter()
            .fold(self.pose_at_current, |pose, p| pose.compose(&p.pelvis_displacement()))
    }

    fn steps_done_at(&self, now_s: f64) -> usize {
        let plan = &self.plans[self.current];
        let i = plan.sample_index_at(now_s - self.started_at_s);
        let done = plan.samples.get(i).map_or(0, |s| s.steps_done).min(plan.requested_steps);
        self.steps_before + done
    }

    /// Advance to `now_s`.
    pub fn tick(&mut self, now_s: f64) -> Tick {
        let plan = &self.plans[self.current];
        if now_s - self.started_at_s < plan.duration_s() {
            return Tick::Running { steps_done: self.steps_done_at(now_s), steps_total: self.steps_total };
        }
        self.steps_before += completed_steps(plan);
        self.pose_at_current = self.pose_at_current.compose(&plan.pelvis_displacement());
        if self.cancelled || self.current + 1 >= self.plans.len() {
            return Tick::Finished {
                planned_pose: self.pose_at_current,
                steps_done: self.steps_before,
                cancelled: self.cancelled,
            };
        }
        self.current += 1;
        // Start the next plan on the dot of the previous one's end, not at this tick's time, so
        // the sample times stay on the trajectory the robot is executing.
        self.started_at_s += self.plans[self.current - 1].duration_s();
        Tick::Next {
            plan: Box::new(self.plans[self.current].clone()),
            steps_done: self.steps_before,
            steps_total: self.steps_total,
        }
    }

    /// Stop at the nearest stable posture: the returned plan replaces the running trajectory at
    /// `now_s`; the rest of the request is dropped. [`Session::tick`] then reports `Finished`
    /// with `cancelled` once it has run.
    pub fn cancel(&mut self, planner: &GaitPlanner, now_s: f64) -> Result<Plan, PlanError> {
        let index = self.plans[self.current].sample_index_at(now_s - self.started_at_s);
        self.cancel_from(planner, index, now_s)
    }

    /// Stop at the nearest stable posture from sample `sample` of the current plan (where the robot
    /// was found to be): the returned plan starts at `starts_at_s`; otherwise as [`Session::cancel`].
    pub fn cancel_from(&mut self, planner: &GaitPlanner, sample: usize, starts_at_s: f64) -> Result<Plan, PlanError> {
        let cont = planner.cancel_nearest(&self.plans[self.current], sample, CANCEL_SEARCH_S)?;
        // The continuation keeps its parent's start, so its displacement and step count are
        // measured from the same origin as the plan it replaces: pose_at_current stays.
        self.plans.truncate(self.current);
        self.plans.push(cont.clone());
        self.started_at_s = starts_at_s;
        self.cancelled = true;
        Ok(cont)
    }
}

/// Requested steps a finished plan has landed: every footstep but the closing one, which is
/// never a requested step (a cancel's continuation ends with one too, unless nothing had moved).
fn completed_steps(plan: &Plan) -> usize {
    plan.requested_steps.min(plan.footsteps.len().saturating_sub(1))
}
