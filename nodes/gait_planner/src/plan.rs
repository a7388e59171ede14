//! Whole-body gait plans: footsteps, preview-controlled CoM, swing feet and leg IK combined into
//! joint samples at the sample rate, with the pelvis pose of each sample; and the cancel
//! continuation that ends a running plan in double support.

use crate::check::check_samples;
use crate::error::PlanError;
use crate::footsteps::{closing_step, plan_footsteps, Feet, Footstep, Motion};
use crate::geometry::{mean_angle, wrap_angle, FlatPose, Pose2};
use crate::joints::{JointLimits, JointVector, JOINT_COUNT, LEFT_LEG_START, RIGHT_LEG_START};
use crate::leg_ik::{leg_fk, leg_ik, LegGeometry, Side, Transform};
use crate::lipm::time_constant_s;
use crate::params::GaitParams;
use crate::preview::{AxisState, PreviewGains, PreviewWeights};
use crate::swing::{min_jerk, swing_pose};

pub use crate::sample::{Sample, Support};

/// The robot at the start of a plan, in the plan frame (x forward, y left, z up, on the floor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartState {
    pub feet: Feet,
    /// Pelvis (`base_link`) pose; upright.
    pub pelvis: FlatPose,
}

/// Tolerance on sole tilt and height difference for a posture to count as flat double support.
const FLAT_TOLERANCE: f64 = 2e-3;

impl StartState {
    /// Standing at the walking height, feet at the walking spacing, the CoM above their middle.
    /// The plan frame has its origin under the pelvis.
    pub fn nominal(params: &GaitParams) -> Self {
        let cx = params.com_offset_x_m;
        let cy = params.com_offset_y_m;
        let half = params.foot_spacing_m / 2.0;
        StartState {
            feet: Feet { left: Pose2::new(cx, cy + half, 0.0), right: Pose2::new(cx, cy - half, 0.0) },
            pelvis: FlatPose::new(0.0, 0.0, params.pelvis_height_m, 0.0),
        }
    }

    /// The standing posture given by the leg joints of `q` (both soles flat on the floor), in a
    /// plan frame whose origin is on the floor under the pelvis, x along the pelvis heading.
    pub fn from_joints(geometry: &LegGeometry, q: &JointVector) -> Result<Self, PlanError> {
        let leg = |start: usize| -> [f64; 6] {
            let mut l = [0.0; 6];
            l.copy_from_slice(&q[start..start + 6]);
            l
        };
        let left = leg_fk(geometry, Side::Left, &leg(LEFT_LEG_START));
        let right = leg_fk(geometry, Side::Right, &leg(RIGHT_LEG_START));
        for t in [&left, &right] {
            if !t.translation.iter().all(|v| v.is_finite()) {
                return Err(PlanError::BadStart { reason: "joint positions are not finite" });
            }
            // The sole's z axis must be the pelvis's z axis: flat feet under an upright pelvis.
            if (1.0 - t.rotation[(2, 2)]) > FLAT_TOLERANCE * FLAT_TOLERANCE {
                return Err(PlanError::BadStart { reason: "a sole is tilted with respect to the pelvis" });
            }
        }
        if (left.translation.z - right.translation.z).abs() > FLAT_TOLERANCE {
            return Err(PlanError::BadStart { reason: "the soles are at different heights" });
        }
        let height = -0.5 * (left.translation.z + right.translation.z);
        let flat = |t: &Transform| Pose2::new(t.translation.x, t.translation.y, t.rotation[(1, 0)].atan2(t.rotation[(0, 0)]));
        Ok(StartState {
            feet: Feet { left: flat(&left), right: flat(&right) },
            pelvis: FlatPose::new(0.0, 0.0, height, 0.0),
        })
    }
}

/// A checked whole-body plan.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Parameters it was made with.
    pub params: GaitParams,
    pub start: StartState,
    /// Footsteps in order, the closing step last.
    pub footsteps: Vec<Footstep>,
    /// Number of footsteps the request asked for (without the closing step).
    pub requested_steps: usize,
    pub samples: Vec<Sample>,
    /// Values the non-leg joints are held at.
    pub hold: JointVector,
    /// Index of `samples[0]` on the timeline that began at `start` (non-zero for a continuation).
    pub timeline_offset: usize,
    axes: Vec<[AxisState; 2]>,
    timeline: Timeline,
    start_zmp: StartZmp,
}

impl Plan {
    pub fn dt_s(&self) -> f64 {
        self.params.dt_s()
    }

    pub fn duration_s(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.time_s)
    }

    /// Feet after the last step.
    pub fn final_feet(&self) -> Feet {
        let mut feet = self.start.feet;
        for s in &self.footsteps {
            feet.set(s.side, s.pose);
        }
        feet
    }

    /// Pelvis pose at the last sample.
    pub fn final_pelvis(&self) -> Option<FlatPose> {
        self.samples.last().map(|s| s.pelvis)
    }

    /// Body frame (between the feet) displacement from the start to the end of the plan, in the
    /// start body frame: the odometry of the plan.
    pub fn odometry(&self) -> Pose2 {
        self.start.feet.centre().relative(&self.final_feet().centre())
    }

    /// Index of the sample due `elapsed_s` after the plan started (the last one past its end):
    /// what a cancel at that moment continues from.
    pub fn sample_index_at(&self, elapsed_s: f64) -> usize {
        let last = self.samples.len().saturating_sub(1);
        if elapsed_s.is_nan() || elapsed_s <= 0.0 {
            return 0;
        }
        ((elapsed_s / self.dt_s()).round() as usize).min(last)
    }

    /// Pelvis displacement from the plan's start to its end, in the start pelvis frame: add it to
    /// the estimated pose at the start to get the pose the plan ends at.
    pub fn pelvis_displacement(&self) -> Pose2 {
        let end = self.final_pelvis().unwrap_or(self.start.pelvis);
        self.start.pelvis.to_pose2().relative(&end.to_pose2())
    }

    /// The state the plan ends in, as the start of the next plan (its frame under the final
    /// pelvis): a plan made from it begins exactly where this one stops.
    pub fn end_state(&self) -> StartState {
        let pelvis = self.final_pelvis().unwrap_or(self.start.pelvis);
        let frame = pelvis.to_pose2();
        let feet = self.final_feet();
        StartState {
            feet: Feet { left: frame.relative(&feet.left), right: frame.relative(&feet.right) },
            pelvis: FlatPose::new(0.0, 0.0, pelvis.z_m, 0.0),
        }
    }
}

/// Part of the starting double support during which the ZMP reference stays under the CoM.
const START_HOLD_FRACTION: f64 = 0.6;

/// Samples between the tries of [`GaitPlanner::cancel_nearest`] (20 ms at 200 Hz).
pub const CANCEL_SEARCH_STRIDE: usize = 4;

/// `cont`, a continuation of `plan` from its sample `later`, preceded by `plan`'s samples from `sample` on.
fn prefixed(plan: &Plan, sample: usize, later: usize, cont: Plan) -> Plan {
    let dt = plan.dt_s();
    let shift = (later - sample) as f64 * dt;
    let t0 = plan.samples[sample].time_s;
    let mut samples: Vec<Sample> = plan.samples[sample..later]
        .iter()
        .map(|s| Sample { time_s: s.time_s - t0, ..s.clone() })
        .collect();
    samples.extend(cont.samples.into_iter().map(|s| Sample { time_s: s.time_s + shift, ..s }));
    let mut axes = plan.axes[sample..later].to_vec();
    axes.extend(cont.axes);
    Plan { samples, axes, timeline_offset: plan.timeline_offset + sample, ..cont }
}

/// Sample counts of the phases.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Timeline {
    start: usize,
    single: usize,
    double: usize,
    end: usize,
    steps: usize,
}

/// ZMP reference of the starting double support.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StartZmp {
    /// Held under the CoM, then shifted over the first stance foot (or the feet centre).
    Hold,
    /// From `point` at timeline sample `sample` to the target: a cancel before the first step,
    /// starting at the capture point so that the CoM comes to rest without a ZMP spike.
    From { point: [f64; 2], sample: usize },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Start { frac: f64 },
    Single { step: usize, s: f64 },
    Double { after: usize, frac: f64 },
    End,
}

impl Timeline {
    fn new(params: &GaitParams, steps: usize) -> Self {
        Timeline {
            start: params.start_samples(),
            single: params.single_support_samples(),
            double: params.double_support_samples(),
            end: params.end_samples(),
            steps,
        }
    }

    /// Samples `0..len()`; the last one ends the final double support.
    fn len(&self) -> usize {
        self.start + self.steps * (self.single + self.double) + self.end + 1
    }

    fn phase(&self, k: usize) -> Phase {
        if k < self.start {
            return Phase::Start { frac: k as f64 / self.start as f64 };
        }
        let j = k - self.start;
        let period = self.single + self.double;
        let step = j / period;
        if step >= self.steps {
            return Phase::End;
        }
        let within = j % period;
        if within < self.single {
            Phase::Single { step, s: within as f64 / self.single as f64 }
        } else {
            Phase::Double { after: step, frac: (within - self.single + 1) as f64 / self.double as f64 }
        }
    }
}

/// Footsteps with the feet before each, and the stance sole of each step.
struct StepSequence {
    steps: Vec<Footstep>,
    /// `before[i]`: feet before step i; `before[steps.len()]`: final feet.
    before: Vec<Feet>,
}

impl StepSequence {
    fn new(start: Feet, steps: Vec<Footstep>) -> Self {
        let mut before = Vec::with_capacity(steps.len() + 1);
        let mut feet = start;
        before.push(feet);
        for s in &steps {
            feet.set(s.side, s.pose);
            before.push(feet);
        }
        StepSequence { steps, before }
    }

    fn stance(&self, i: usize) -> Pose2 {
        self.before[i].get(self.steps[i].side.other())
    }

    fn final_feet(&self) -> Feet {
        self.before[self.steps.len()]
    }
}

fn lerp2(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

fn xy(p: &Pose2) -> [f64; 2] {
    [p.x_m, p.y_m]
}

/// The planner: parameters, robot geometry and limits, and the preview gains computed once.
#[derive(Debug, Clone)]
pub struct GaitPlanner {
    params: GaitParams,
    geometry: LegGeometry,
    limits: JointLimits,
    gains: PreviewGains,
}

impl GaitPlanner {
    /// Validate `params` and compute the preview gains (a few milliseconds: do it once per
    /// parameter change, not per request).
    pub fn new(params: GaitParams, geometry: LegGeometry, limits: JointLimits) -> Result<Self, PlanError> {
        params.validate()?;
        let gains = PreviewGains::new(
            params.dt_s(),
            params.com_height_m,
            params.preview_horizon_s,
            PreviewWeights { r: params.preview_input_weight, ..PreviewWeights::default() },
        )?;
        Ok(Self { params, geometry, limits, gains })
    }

    /// HOAP-3 geometry and limits from the reference figures.
    pub fn hoap3(params: GaitParams) -> Result<Self, PlanError> {
        Self::new(params, LegGeometry::hoap3(), JointLimits::hoap3_reference())
    }

    pub fn params(&self) -> &GaitParams {
        &self.params
    }

    pub fn geometry(&self) -> &LegGeometry {
        &self.geometry
    }

    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    pub fn gains(&self) -> &PreviewGains {
        &self.gains
    }

    /// Plan `motion` from `start`, non-leg joints held at `hold`, and check every sample
    /// (joint positions and velocities, ZMP in the support polygon).
    pub fn plan(&self, motion: &Motion, start: &StartState, hold: &JointVector) -> Result<Plan, PlanError> {
        let plan = self.plan_unchecked(motion, start, hold)?;
        check_samples(&plan.samples, &plan.params, &self.limits, &self.geometry)?;
        Ok(plan)
    }

    /// As [`GaitPlanner::plan`] without the limit and ZMP checks (IK failures still fail).
    pub fn plan_unchecked(&self, motion: &Motion, start: &StartState, hold: &JointVector) -> Result<Plan, PlanError> {
        let footsteps = plan_footsteps(&self.params, &self.geometry, motion, &start.feet)?;
        let requested = footsteps.len().saturating_sub(1);
        let com0 = self.com_of_pelvis(&start.pelvis);
        let initial = [AxisState::at_rest(com0[0]), AxisState::at_rest(com0[1])];
        let timeline = Timeline::new(&self.params, footsteps.len());
        self.generate(start, footsteps, requested, hold, 0, initial, timeline, StartZmp::Hold)
    }

    /// The shortest checked continuation of `plan` from its sample `sample` that ends in double
    /// support: the swing in progress is finished, the other foot brought beside it, and the CoM
    /// settled between the feet. Its first sample is `plan.samples[sample]`, at time 0.
    pub fn cancel(&self, plan: &Plan, sample: usize) -> Result<Plan, PlanError> {
        if sample >= plan.samples.len() {
            return Err(PlanError::SampleOutOfRange { sample, len: plan.samples.len() });
        }
        // A plan made before a parameter change continues with its own parameters, so that the
        // timeline and the CoM state stay consistent.
        let own;
        let planner = if plan.params == self.params {
            self
        } else {
            own = GaitPlanner::new(plan.params.clone(), self.geometry, self.limits.clone())?;
            &own
        };
        let k = plan.timeline_offset + sample;
        let state = plan.axes[sample];
        let (steps, timeline, start_zmp) = match plan.timeline.phase(k) {
            Phase::Start { .. } => {
                // No foot has moved: settle back between the feet, the ZMP leaving from the
                // capture point of the CoM's current motion.
                let tc = time_constant_s(plan.params.com_height_m);
                let point = [state[0].x_m + tc * state[0].v_m_s, state[1].x_m + tc * state[1].v_m_s];
                let timeline = Timeline { start: k + plan.params.start_samples(), steps: 0, ..plan.timeline };
                (Vec::new(), timeline, StartZmp::From { point, sample: k })
            }
            Phase::Single { step, .. } | Phase::Double { after: step, .. } => {
                let mut steps: Vec<Footstep> = plan.footsteps[..=step].to_vec();
                if step + 1 < plan.footsteps.len() {
                    steps.push(closing_step(&plan.footsteps[step], plan.params.foot_spacing_m));
                }
                let timeline = Timeline { steps: steps.len(), ..plan.timeline };
                (steps, timeline, plan.start_zmp)
            }
            Phase::End => (plan.footsteps.clone(), plan.timeline, plan.start_zmp),
        };
        let cont =
            planner.generate(&plan.start, steps, plan.requested_steps, &plan.hold, k, state, timeline, start_zmp)?;
        check_samples(&cont.samples, &cont.params, &planner.limits, &planner.geometry)?;
        Ok(cont)
    }

    /// [`GaitPlanner::cancel`] from `sample`, or, when no checked continuation leaves from there, from the first
    /// later sample (up to `max_later_s` later, tried every [`CANCEL_SEARCH_STRIDE`] samples) from which one does:
    /// the plan's own samples fill the time in between, so the result still starts at `plan.samples[sample]`.
    /// (Before the first step, a cancel while the CoM shifts fastest cannot settle it back between the feet
    /// without throwing the ZMP off them; a few tenths of a second later it can.) The error is the one of
    /// `sample` when none is found.
    pub fn cancel_nearest(&self, plan: &Plan, sample: usize, max_later_s: f64) -> Result<Plan, PlanError> {
        let first = match self.cancel(plan, sample) {
            Ok(cont) => return Ok(cont),
            Err(e) => e,
        };
        let last = (sample + (max_later_s / plan.dt_s()).round() as usize).min(plan.samples.len().saturating_sub(1));
        for later in (sample + 1..=last).step_by(CANCEL_SEARCH_STRIDE) {
            if let Ok(cont) = self.cancel(plan, later) {
                return Ok(prefixed(plan, sample, later, cont));
            }
        }
        Err(first)
    }

    fn com_of_pelvis(&self, pelvis: &FlatPose) -> [f64; 2] {
        let p = pelvis.to_pose2().transform_point([self.params.com_offset_x_m, self.params.com_offset_y_m]);
        [p[0], p[1]]
    }

    fn pelvis_of_com(&self, com: [f64; 2], yaw_rad: f64, z_m: f64) -> FlatPose {
        let (s, c) = yaw_rad.sin_cos();
        let (ox, oy) = (self.params.com_offset_x_m, self.params.com_offset_y_m);
        FlatPose::new(com[0] - (c * ox - s * oy), com[1] - (s * ox + c * oy), z_m, yaw_rad)
    }

    /// Samples from timeline index `first` to the end, the CoM starting from `initial` there.
    #[allow(clippy::too_many_arguments)]
    fn generate(
        &self,
        start: &StartState,
        footsteps: Vec<Footstep>,
        requested_steps: usize,
        hold: &JointVector,
        first: usize,
        initial: [AxisState; 2],
        timeline: Timeline,
        start_zmp: StartZmp,
    ) -> Result<Plan, PlanError> {
        let p = &self.params;
        let total = timeline.len();
        let seq = StepSequence::new(start.feet, footsteps);
        let com0 = self.com_of_pelvis(&start.pelvis);
        let final_centre = xy(&seq.final_feet().centre());
        let n = self.gains.horizon_samples();

        // ZMP reference over the whole timeline plus the preview tail.
        let mut zx = Vec::with_capacity(total + n);
        let mut zy = Vec::with_capacity(total + n);
        for k in 0..total {
            let z = match timeline.phase(k) {
                Phase::Start { frac } => {
                    // Hold, then shift smoothly: the preview controller has to move the CoM
                    // before the ZMP can follow, and a reference that leaves at once makes it
                    // throw the ZMP the other way, out of the support polygon.
                    let target = if seq.steps.is_empty() { final_centre } else { xy(&seq.stance(0)) };
                    match start_zmp {
                        StartZmp::Hold => {
                            lerp2(com0, target, min_jerk((frac - START_HOLD_FRACTION) / (1.0 - START_HOLD_FRACTION)))
                        }
                        StartZmp::From { point, sample } => {
                            // The same hold first, at the capture point: the CoM, still moving, comes
                            // to rest over it before the reference leads it back. A reference that
                            // turns back at once threw the ZMP off the feet when the cancel came
                            // while the CoM shifted fastest.
                            let span = timeline.start.saturating_sub(sample).max(1) as f64;
                            let f = (k as f64 - sample as f64) / span;
                            lerp2(point, target, min_jerk((f - START_HOLD_FRACTION) / (1.0 - START_HOLD_FRACTION)))
                        }
                    }
                }
                Phase::Single { step, .. } => xy(&seq.stance(step)),
                Phase::Double { after, frac } => {
                    let to = if after + 1 < seq.steps.len() { xy(&seq.stance(after + 1)) } else { final_centre };
                    lerp2(xy(&seq.stance(after)), to, frac)
                }
                Phase::End => final_centre,
            };
            zx.push(z[0]);
            zy.push(z[1]);
        }
        zx.resize(total + n, final_centre[0]);
        zy.resize(total + n, final_centre[1]);

        let count = total.saturating_sub(first);
        let ax = self.gains.track(initial[0], &zx, first, count);
        let ay = self.gains.track(initial[1], &zy, first, count);

        let dt = p.dt_s();
        let mut samples = Vec::with_capacity(count);
        let mut axes = Vec::with_capacity(count);
        for (i, (sx, sy)) in ax.iter().zip(&ay).enumerate() {
            let k = first + i;
            let phase = timeline.phase(k);
            let (feet, swing, support, steps_done) = match phase {
                Phase::Start { .. } => (seq.before[0], None, Support::Double, 0),
                Phase::Single { step, s } => {
                    let fs = seq.steps[step];
                    let from = seq.before[step].get(fs.side);
                    let support = match fs.side {
                        Side::Left => Support::Right,
                        Side::Right => Support::Left,
                    };
                    (seq.before[step], Some((fs.side, swing_pose(&from, &fs.pose, p.step_height_m, s))), support, step)
                }
                Phase::Double { after, .. } => (seq.before[after + 1], None, Support::Double, after + 1),
                Phase::End => (seq.final_feet(), None, Support::Double, seq.steps.len()),
            };
            let mut left = FlatPose::from_pose2(&feet.left, 0.0);
            let mut right = FlatPose::from_pose2(&feet.right, 0.0);
            if let Some((side, pose)) = swing {
                match side {
                    Side::Left => left = pose,
                    Side::Right => right = pose,
                }
            }
            let feet_yaw = mean_angle(left.yaw_rad, right.yaw_rad);
            // The pelvis settles from its start height and heading to the walking ones over the
            // first start_double_support_s, whatever the phases (a cancel may stretch them).
            let b = min_jerk(k as f64 / p.start_samples().max(1) as f64);
            let yaw = wrap_angle(start.pelvis.yaw_rad + wrap_angle(feet_yaw - start.pelvis.yaw_rad) * b);
            let z = start.pelvis.z_m + (p.pelvis_height_m - start.pelvis.z_m) * b;
            let pelvis = self.pelvis_of_com([sx.x_m, sy.x_m], yaw, z);
            let pelvis_t = Transform::from_flat(&pelvis);
            let ql = leg_ik(&self.geometry, Side::Left, &pelvis_t, &Transform::from_flat(&left))
                .map_err(|source| PlanError::Ik { sample: i, source })?;
            let qr = leg_ik(&self.geometry, Side::Right, &pelvis_t, &Transform::from_flat(&right))
                .map_err(|source| PlanError::Ik { sample: i, source })?;
            let mut q = *hold;
            q[LEFT_LEG_START..LEFT_LEG_START + 6].copy_from_slice(&ql);
            q[RIGHT_LEG_START..RIGHT_LEG_START + 6].copy_from_slice(&qr);
            samples.push(Sample {
                time_s: i as f64 * dt,
                positions_rad: q,
                velocities_rad_s: [0.0; JOINT_COUNT],
                pelvis,
                left_sole: left,
                right_sole: right,
                com_m: [sx.x_m, sy.x_m, p.com_height_m],
                com_velocity_m_s: [sx.v_m_s, sy.v_m_s],
                zmp_m: [sx.zmp_m(p.com_height_m), sy.zmp_m(p.com_height_m)],
                zmp_ref_m: [zx[k], zy[k]],
                support,
                steps_done,
            });
            axes.push([*sx, *sy]);
        }
        fill_velocities(&mut samples, dt);
        Ok(Plan {
            params: p.clone(),
            start: *start,
            footsteps: seq.steps,
            requested_steps,
            samples,
            hold: *hold,
            timeline_offset: first,
            axes,
            timeline,
            start_zmp,
        })
    }
}

fn fill_velocities(samples: &mut [Sample], dt: f64) {
    let n = samples.len();
    if n < 2 {
        return;
    }
    for i in 0..n {
        let (a, b, span) = match i {
            0 => (0, 1, dt),
            _ if i == n - 1 => (n - 2, n - 1, dt),
            _ => (i - 1, i + 1, 2.0 * dt),
        };
        let mut v = [0.0; JOINT_COUNT];
        for (j, vj) in v.iter_mut().enumerate() {
            *vj = (samples[b].positions_rad[j] - samples[a].positions_rad[j]) / span;
        }
        samples[i].velocities_rad_s = v;
    }
}
