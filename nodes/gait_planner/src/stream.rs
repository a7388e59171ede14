//! The streaming timeline of one motion, sans-IO: which samples of a plan go to the robot in which trajectory
//! message, where the plan's time sits on the node clock, and how a stop joins the motion the robot is executing.
//! The node ([`crate::run`]) publishes what this says and feeds it the robot's answers; nothing here reads a
//! clock or a socket, so every rule is tested with plain numbers (`tests/stream.rs`).
//!
//! Timing. The robot starts a trajectory when it receives it, not at its stamp (a stamp in the past is "now",
//! as in the simulator's `ActiveTrajectory::accept`), and joins its first point from wherever its joints are,
//! by a straight segment that must stay within every joint's speed limit. So:
//! - a plan sent while the robot stands starts at its second sample, and the time the robot acknowledged it
//!   (the stamp of the `ACCEPTED` status) anchors the plan's timeline on the node clock ([`Streamer::anchor`]);
//! - a chunk sent while the robot moves begins [`Streamer::lead_s`] ahead of the plan time it is sent at: the
//!   robot closes that short gap at about the plan's own speed, whatever the delivery delay;
//! - a stop continuation starts where the *measured* joints say the robot is, one lead ahead, and gives the
//!   robot long enough to reach its first point at half its speed limits even if the message arrives
//!   [`StreamConfig::max_delay_s`] late ([`stop_join`]). A continuation planned from the node's idea of the
//!   robot's time alone was refused by the robot whenever that idea was a little off while a knee swung fast:
//!   the refused stop left the robot held mid-step.

use std::collections::BTreeMap;

use crate::convert::Window;
use crate::error::PlanError;
use crate::joints::{JointLimits, JointVector};
use crate::plan::{GaitPlanner, Plan, Support};
use crate::session::Session;

/// Fraction of a joint's speed limit the straight join to a stop's first point may use.
const JOIN_SPEED_FRACTION: f64 = 0.5;
/// How far (plan time) around the expected time the measured joints are looked for on the plan.
const LOCATE_WINDOW_S: f64 = 0.5;
/// Measured joints farther than this (norm over the joints) from every sample of the plan are not on it: the
/// robot is not executing the motion (it was restarted, or halted it and something else moved it since).
pub const OFF_PLAN_RAD: f64 = 0.2;
/// Samples whose distance to the measured joints is within this of the best are ties; the one nearest the
/// expected time wins (a robot standing still matches many samples).
const LOCATE_TIE_RAD: f64 = 1e-3;

/// How trajectories are streamed (from the node's `stream` parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamConfig {
    /// Least lead of a trajectory sent during motion over the plan time it is sent at.
    pub lead_s: f64,
    /// Plan time per trajectory message; 0 sends a plan whole.
    pub chunk_s: f64,
    /// Each chunk also carries this much of the next one, and the next goes out within it.
    pub overlap_s: f64,
    /// How often the node ticks the streamer.
    pub tick_s: f64,
    /// Largest delivery delay believed (robot clock); more means the clocks differ.
    pub max_delay_s: f64,
}

/// What the robot said of a trajectory on `/joint_trajectory_status`.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotAnswer {
    /// Taken at `at_ns` (robot clock).
    Accepted { at_ns: i64 },
    Rejected { reason: String },
    /// Replaced by the trajectory the reason names (`replaced by <id>`), or by someone else's.
    Preempted { reason: String },
    /// Ended by the robot itself, which stands where the reason says.
    Aborted { reason: String },
    /// Anything else (executing, done): nothing to do.
    Other,
}

/// What an answer means for the motion.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Not one of this motion's trajectories.
    NotMine,
    /// Expected; the motion goes on.
    Fine,
    /// The robot refused the stop continuation: hold where the joints are, the motion failed.
    StopRefused { reason: String },
    /// The robot refused a trajectory of the motion.
    Rejected { reason: String },
    /// Another controller's trajectory replaced this motion's.
    Preempted { reason: String },
    /// The robot ended the motion itself.
    Aborted { reason: String },
}

/// Where a stop joins the running plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopJoin {
    /// The plan sample the continuation starts from.
    pub sample: usize,
    /// Time from the robot taking the continuation to its first point.
    pub first_point_s: f64,
}

/// The robot's joints as last measured, and when (robot clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredJoints {
    pub q: JointVector,
    pub stamp_ns: i64,
}

/// A stop continuation to send.
#[derive(Debug, Clone, PartialEq)]
pub struct StopSend {
    pub window: Window,
    pub join: StopJoin,
}

/// One session's plans on the robot: the plan being streamed and how its timeline maps to the node clock.
#[derive(Debug, Clone)]
pub struct Streamer {
    cfg: StreamConfig,
    plan: Plan,
    /// Session time at which `plan` starts.
    plan_start_s: f64,
    /// Node time minus session time.
    offset_s: f64,
    /// Plan time up to which points have been sent.
    sent_until_s: f64,
    /// Latest delay between a trajectory's stamp and the robot taking it (robot clock), bounded.
    delay_s: f64,
    /// Trajectories sent for this motion: id -> stamp (ns).
    sent: BTreeMap<String, i64>,
    /// The trajectory that brings the robot to a stop, once sent.
    stop: Option<String>,
}

impl Streamer {
    pub fn new(cfg: StreamConfig, first: Plan) -> Self {
        Streamer {
            cfg,
            plan: first,
            plan_start_s: 0.0,
            offset_s: 0.0,
            sent_until_s: 0.0,
            delay_s: 0.0,
            sent: BTreeMap::new(),
            stop: None,
        }
    }

    /// The plan being streamed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Session time at node time `now_ns`.
    pub fn session_time(&self, now_ns: i64) -> f64 {
        now_ns as f64 * 1e-9 - self.offset_s
    }

    /// Time since the current plan started, at node time `now_ns`.
    pub fn plan_elapsed(&self, now_ns: i64) -> f64 {
        self.session_time(now_ns) - self.plan_start_s
    }

    /// The delivery delay last seen.
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Whether a stop continuation has been sent.
    pub fn stopping(&self) -> bool {
        self.stop.is_some()
    }

    /// How far ahead of the plan time it is sent at a trajectory sent during motion starts: at least twice the
    /// delivery delay last seen, so that the robot, which joins the trajectory from where it is when it takes
    /// it, never has to go back along the plan.
    pub fn lead_s(&self) -> f64 {
        self.cfg.lead_s.max(2.0 * self.delay_s + self.cfg.tick_s)
    }

    fn chunk_end(&self, from_s: f64) -> f64 {
        if self.cfg.chunk_s > 0.0 {
            from_s + self.cfg.chunk_s + self.cfg.overlap_s
        } else {
            f64::INFINITY
        }
    }

    /// The first message of the current plan, the robot standing at its first sample: from its second sample.
    pub fn fresh(&self) -> Window {
        let from_s = self.plan.dt_s();
        Window { plan_time_at_stamp_s: 0.0, from_s, to_s: self.chunk_end(from_s) }
    }

    /// Notes that `window` of the current plan went out as trajectory `id` stamped `stamp_ns`.
    pub fn record(&mut self, id: String, stamp_ns: i64, window: &Window) {
        self.sent.insert(id, stamp_ns);
        self.sent_until_s = window.to_s.min(self.plan.duration_s());
    }

    /// Notes a trajectory of this motion that carries no plan samples (a hold).
    pub fn record_other(&mut self, id: String, stamp_ns: i64) {
        self.sent.insert(id, stamp_ns);
    }

    /// Anchors the current plan's timeline where the robot took its fresh message (sent at `stamp_ns`, taken at
    /// `ack_ns`).
    pub fn anchor(&mut self, stamp_ns: i64, ack_ns: i64) {
        self.note_delay(ack_ns, stamp_ns);
        self.offset_s = stamp_ns as f64 * 1e-9 + self.delay_s - self.plan_start_s;
    }

    /// Bounded, in case the robot's clock and this node's are not the same clock.
    fn note_delay(&mut self, ack_ns: i64, stamp_ns: i64) {
        self.delay_s = ((ack_ns - stamp_ns) as f64 * 1e-9).clamp(0.0, self.cfg.max_delay_s);
    }

    /// The next chunk to send at node time `now_ns`, if one is due: within the overlap before the sent points run
    /// out, at a moment whose first point falls in double support (a chunk joins the plan by a short straight
    /// segment, which must not cut a swing), or when the points are about to run out.
    pub fn due_chunk(&self, now_ns: i64) -> Option<Window> {
        if self.sent_until_s >= self.plan.duration_s() {
            return None;
        }
        let elapsed = self.plan_elapsed(now_ns);
        if elapsed < self.sent_until_s - self.cfg.overlap_s {
            return None;
        }
        let lead = self.lead_s();
        let first = self.plan.sample_index_at(elapsed + lead);
        let double = self.plan.samples.get(first).is_some_and(|s| s.support == Support::Double);
        let running_out = elapsed >= self.sent_until_s - 2.0 * lead - self.cfg.tick_s;
        if !(double || running_out) {
            return None;
        }
        let from_s = elapsed + lead;
        Some(Window { plan_time_at_stamp_s: elapsed, from_s, to_s: self.chunk_end(from_s) })
    }

    /// The session moved on to its next plan, which starts on the dot of the current one's end.
    pub fn next_plan(&mut self, plan: Plan) {
        self.plan_start_s += self.plan.duration_s();
        self.plan = plan;
        self.sent_until_s = 0.0;
    }

    /// How far the measured joints are from the plan, when they are on none of its samples (farther than
    /// [`OFF_PLAN_RAD`] from each): there is then nothing of this motion to stop. The whole plan is searched,
    /// not the window around the node's estimate, so a robot lagging behind that estimate is on the plan still.
    pub fn off_plan(&self, measured: &MeasuredJoints) -> Option<f64> {
        let nearest = self.plan.samples.iter().map(|s| distance(&s.positions_rad, &measured.q)).min_by(f64::total_cmp)?;
        (nearest > OFF_PLAN_RAD).then_some(nearest)
    }

    /// Stops at the nearest stable posture from where the robot is: plans the continuation from the sample the
    /// measured joints say the robot is at (or the node's own estimate without a measurement), and makes it the
    /// current plan. The caller sends [`StopSend::window`] of [`Streamer::plan`] stamped `now_ns`, then calls
    /// [`Streamer::record_stop`].
    pub fn stop(
        &mut self,
        session: &mut Session,
        planner: &GaitPlanner,
        now_ns: i64,
        measured: Option<&MeasuredJoints>,
    ) -> Result<StopSend, PlanError> {
        let expected_s = self.plan_elapsed(now_ns);
        let robot_s = match measured {
            Some(m) => {
                let age_s = ((now_ns - m.stamp_ns) as f64 * 1e-9).clamp(0.0, self.cfg.max_delay_s);
                locate(&self.plan, &m.q, expected_s - age_s, LOCATE_WINDOW_S) + age_s
            }
            None => expected_s,
        };
        let lead = self.lead_s();
        let join = stop_join(&self.plan, robot_s, lead, self.cfg.max_delay_s, planner.limits());
        // The robot reaches the continuation's first point about one delivery delay plus the join after now.
        let starts_at_s = self.session_time(now_ns) + self.delay_s + join.first_point_s;
        self.plan = session.cancel_from(planner, join.sample, starts_at_s)?;
        self.plan_start_s = starts_at_s;
        let window = Window { plan_time_at_stamp_s: -join.first_point_s, from_s: 0.0, to_s: self.chunk_end(0.0) };
        self.sent_until_s = 0.0;
        Ok(StopSend { window, join })
    }

    /// Notes that the stop continuation went out as trajectory `id` stamped `stamp_ns`.
    pub fn record_stop(&mut self, id: String, stamp_ns: i64, window: &Window) {
        self.record(id.clone(), stamp_ns, window);
        self.stop = Some(id);
    }

    /// What the robot's answer about trajectory `id` means for the motion.
    pub fn answer(&mut self, id: &str, answer: RobotAnswer) -> Verdict {
        let Some(&stamp_ns) = self.sent.get(id) else {
            return Verdict::NotMine;
        };
        match answer {
            RobotAnswer::Accepted { at_ns } => {
                self.note_delay(at_ns, stamp_ns);
                Verdict::Fine
            }
            RobotAnswer::Rejected { reason } if self.stop.as_deref() == Some(id) => Verdict::StopRefused { reason },
            RobotAnswer::Rejected { reason } => Verdict::Rejected { reason },
            RobotAnswer::Preempted { reason } => {
                // Replaced by the next chunk or the stop of this same motion: expected.
                let by_me = reason.strip_prefix("replaced by ").is_some_and(|by| self.sent.contains_key(by));
                if by_me {
                    Verdict::Fine
                } else {
                    Verdict::Preempted { reason }
                }
            }
            RobotAnswer::Aborted { reason } => Verdict::Aborted { reason },
            RobotAnswer::Other => Verdict::Fine,
        }
    }
}

/// The plan time whose sample is nearest the joints `q`, looked for within `window_s` of `expected_s`; among
/// samples as near as the nearest (within [`LOCATE_TIE_RAD`]), the one nearest `expected_s`.
pub fn locate(plan: &Plan, q: &JointVector, expected_s: f64, window_s: f64) -> f64 {
    let lo = plan.sample_index_at(expected_s - window_s);
    let hi = plan.sample_index_at(expected_s + window_s);
    let distances: Vec<(usize, f64)> = (lo..=hi).map(|i| (i, distance(&plan.samples[i].positions_rad, q))).collect();
    let Some(best) = distances.iter().map(|&(_, d)| d).min_by(f64::total_cmp) else {
        return expected_s;
    };
    let expected = plan.sample_index_at(expected_s);
    let chosen = distances
        .iter()
        .filter(|&&(_, d)| d <= best + LOCATE_TIE_RAD)
        .map(|&(i, _)| i)
        .min_by_key(|i| i.abs_diff(expected))
        .unwrap_or(expected);
    chosen as f64 * plan.dt_s()
}

/// Euclidean distance between two postures.
fn distance(a: &JointVector, b: &JointVector) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt()
}

/// Where a stop continuation joins `plan` when the robot is at plan time `robot_s` now: `lead_s` ahead, with a
/// first point far enough in time that the straight join from anywhere the robot may be when the continuation
/// arrives (up to `max_delay_s` later, still on `plan`) stays within [`JOIN_SPEED_FRACTION`] of every joint's
/// speed limit.
pub fn stop_join(plan: &Plan, robot_s: f64, lead_s: f64, max_delay_s: f64, limits: &JointLimits) -> StopJoin {
    let sample = plan.sample_index_at(robot_s + lead_s);
    let target = &plan.samples[sample].positions_rad;
    let (from, to) = (plan.sample_index_at(robot_s), plan.sample_index_at(robot_s + max_delay_s));
    let mut needed_s = lead_s;
    for s in &plan.samples[from..=to] {
        for ((q, t), limit) in s.positions_rad.iter().zip(target).zip(&limits.joints) {
            needed_s = needed_s.max((q - t).abs() / (JOIN_SPEED_FRACTION * limit.velocity_rad_s));
        }
    }
    StopJoin { sample, first_point_s: needed_s }
}
