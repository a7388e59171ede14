//! One session on the robot: the I/O around [`Streamer`]. Ticks on the node clock, publishes the trajectories
//! the streamer says, feeds it the robot's statuses, turns a cancel into a stop continuation, and confirms the
//! end with the measured joints.

use std::time::{Duration, Instant};

use rcp_common::clock::{ns_from_time, time_from_ns};
use rcp_common::heartbeat::{self, Dependency, Peers};
use rcp_msgs::rcp::TrajectoryStatus;
use rcp_msgs::trajectory_msgs::JointTrajectory;
use tokio::sync::{broadcast, mpsc, watch};

use super::actions::Progress;
use super::execute::remaining_m;
use super::state::{lock, Shared};
use super::GoalFailure;
use crate::convert::{self, Window};
use crate::node_params::GaitNodeParams;
use crate::plan::{GaitPlanner, Plan};
use crate::request::Route;
use crate::session::{Session, Tick};
use crate::stream::{RobotAnswer, StreamConfig, Streamer, Verdict};

/// Progress is checked this often (node clock).
pub(super) const TICK: Duration = Duration::from_millis(20);
/// Feedback goes out at least this often while steps are not changing (node clock).
const FEEDBACK_PERIOD_S: f64 = 0.25;
/// A node clock that has not moved for this long (wall time) means the robot's clock stopped.
const CLOCK_STALL: Duration = Duration::from_secs(5);
/// Largest delivery delay believed (robot clock); more means the clocks differ.
const MAX_DELAY_S: f64 = 0.5;
/// How long a hold of the measured posture takes to reach it: a few simulator ticks, so the move back to where the
/// joints were a moment ago stays far below their speed limits.
const HOLD_S: f64 = 0.1;

/// How a session ended.
pub(super) enum SessionEnd {
    /// `steps_done` counts every session of the route.
    Finished { cancelled: bool, note: String, steps_done: usize },
    /// Stopped between two primitives to re-plan; `steps_done` counts every session so far.
    Replan { steps_done: usize },
}

pub(super) struct Drive<'a> {
    shared: &'a Shared,
    params: &'a GaitNodeParams,
    planner: &'a GaitPlanner,
    session: Session,
    streamer: Streamer,
    status: broadcast::Receiver<TrajectoryStatus>,
    peers: watch::Receiver<Peers>,
    /// The process executing the session's trajectories, as it beat when the session started.
    executor: Option<Dependency>,
    /// Requested steps done by the route's earlier sessions.
    steps_before: usize,
    /// Set when a cancel could not be planned: the motion runs to its end and says so.
    note: String,
}

impl<'a> Drive<'a> {
    pub(super) fn new(
        shared: &'a Shared,
        params: &'a GaitNodeParams,
        planner: &'a GaitPlanner,
        session: Session,
        first: Plan,
        steps_before: usize,
    ) -> Self {
        let s = &params.stream;
        let cfg = StreamConfig {
            // The lead covers a wall-clock latency: in simulated time it is that many wall seconds.
            lead_s: s.stream_lead_s * shared.clock.rate().max(1.0),
            chunk_s: s.trajectory_chunk_s,
            overlap_s: s.chunk_overlap_s,
            tick_s: TICK.as_secs_f64(),
            max_delay_s: MAX_DELAY_S,
        };
        Drive {
            shared,
            params,
            planner,
            session,
            streamer: Streamer::new(cfg, first),
            status: shared.status.subscribe(),
            peers: shared.peers.clone(),
            executor: None,
            steps_before,
            note: String::new(),
        }
    }

    /// Publishes `window` of the current plan now; returns the trajectory's id and stamp.
    fn send(&mut self, window: &Window) -> (String, i64) {
        let stamp_ns = self.shared.clock.now_ns();
        let id = self.publish_window(window, stamp_ns);
        self.streamer.record(id.clone(), stamp_ns, window);
        (id, stamp_ns)
    }

    /// Publishes `window` of the current plan stamped `stamp_ns`; returns the trajectory's id.
    fn publish_window(&self, window: &Window, stamp_ns: i64) -> String {
        let msg = convert::trajectory(self.streamer.plan(), window, time_from_ns(stamp_ns));
        let id = convert::trajectory_id(&msg.header.stamp);
        tracing::debug!(trajectory = %id, points = msg.points.len(), from_s = window.from_s, "trajectory sent");
        self.shared.publish(msg);
        id
    }

    /// Sends the current plan from its start, the robot standing at its first sample, and anchors the plan's
    /// timeline where the robot acknowledged it. A cancel while the robot has not acknowledged it yet (a busy
    /// or a dead simulator) holds the robot where it stands and ends the wait: `Ok(Some(note))`.
    /// The executor gone meanwhile (dead, or restarted and so without the trajectory) fails the motion at once.
    async fn send_fresh(&mut self, cancel: &mut watch::Receiver<bool>) -> Result<Option<String>, GoalFailure> {
        self.executor = self.shared.executor();
        let window = self.streamer.fresh();
        let (id, stamp_ns) = self.send(&window);
        let timeout_s = self.params.stream.status_timeout_s;
        let (status, peers, executor) = (&mut self.status, &mut self.peers, &self.executor);
        let ack = tokio::time::timeout(Duration::from_secs_f64(timeout_s), async {
            loop {
                let received = tokio::select! {
                    gone = executor_gone(peers, executor) => return Err(gone),
                    st = status.recv() => st,
                    changed = cancel.changed() => {
                        if changed.is_err() || *cancel.borrow() {
                            return Ok(None);
                        }
                        continue;
                    }
                };
                match received {
                    Ok(st) if st.trajectory_id == id => match st.state {
                        TrajectoryStatus::ACCEPTED => return Ok(Some(ns_from_time(&st.header.stamp))),
                        TrajectoryStatus::REJECTED => {
                            return Err(GoalFailure::TrajectoryRejected { id: id.clone(), reason: st.reason })
                        }
                        _ => {}
                    },
                    Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => return Err(GoalFailure::ShuttingDown),
                }
            }
        })
        .await
        .map_err(|_| GoalFailure::NoAcknowledgement { id: id.clone(), timeout_s })??;
        // The node's first motion learns who executes it from the answer to its trajectory.
        if self.executor.is_none() {
            self.executor = self.shared.executor();
        }
        let Some(ack) = ack else {
            self.hold_where_measured();
            return Ok(Some(format!("cancelled before the robot acknowledged trajectory {id}: held where it stood")));
        };
        self.streamer.anchor(stamp_ns, ack);
        Ok(None)
    }

    fn progress(&self, steps_done: usize, route: &Route) -> Progress {
        Progress {
            steps_done: self.steps_before + steps_done,
            steps_total: self.steps_before + self.session.steps_total(),
            distance_remaining_m: remaining_m(self.shared, self.params, route),
        }
    }

    /// Whether the target has been seen away from where the route was planned to.
    fn target_moved(&self, route: &Route) -> bool {
        let Some(t) = &route.target else { return false };
        let Some(o) = &t.object else { return false };
        let knowledge = lock(&self.shared.knowledge);
        knowledge
            .object(&o.id)
            .is_some_and(|now| (now.x_m - t.x_m).hypot(now.y_m - t.y_m) > self.params.stream.goto_replan_threshold_m)
    }

    /// Stops at the nearest stable posture from where the joints are: the continuation replaces the running
    /// trajectory. A robot that is not on the plan (restarted, or moved by someone else) has nothing of this
    /// motion to stop: the note returned says so, the goal ends cancelled at once and the planner is free for
    /// the next.
    fn stop(&mut self) -> Option<String> {
        let now_ns = self.shared.clock.now_ns();
        let measured = (*self.shared.joints.borrow()).map(|m| m.joints);
        if let Some(distance_rad) = measured.as_ref().and_then(|m| self.streamer.off_plan(m)) {
            tracing::warn!(distance_rad, "cancel: the robot is not on the plan, nothing to stop");
            return Some(format!(
                "the robot is not executing the motion (its joints are {distance_rad:.2} rad from every posture of the plan): nothing to stop"
            ));
        }
        match self.streamer.stop(&mut self.session, self.planner, now_ns, measured.as_ref()) {
            Ok(stop) => {
                let id = self.publish_window(&stop.window, now_ns);
                self.streamer.record_stop(id, now_ns, &stop.window);
                tracing::info!(
                    duration_s = self.streamer.plan().duration_s(),
                    from_sample = stop.join.sample,
                    first_point_s = stop.join.first_point_s,
                    "stopping: continuation to double support sent"
                );
            }
            Err(e) => {
                tracing::warn!(error = %e, "no stop continuation: the motion runs to its planned end");
                self.note = format!("cancel could not be planned ({e}); the motion ran to its end");
            }
        }
        None
    }

    /// The goal ends cancelled now, `note` saying why nothing was left to stop.
    fn cancelled_now(&self, note: String) -> SessionEnd {
        SessionEnd::Finished { cancelled: true, note, steps_done: self.steps_before }
    }

    /// Waits until the measured joints are at the plan's last sample.
    async fn settle(&self) -> Result<(), GoalFailure> {
        let Some(last) = self.streamer.plan().samples.last() else { return Ok(()) };
        let target = last.positions_rad;
        let tol = self.params.stream.settle_tolerance_rad;
        let timeout_s = self.params.stream.settle_timeout_s;
        let mut joints = self.shared.joints.clone();
        let mut peers = self.peers.clone();
        let since = Instant::now();
        let mut worst = (f64::INFINITY, "");
        let reached = tokio::time::timeout(Duration::from_secs_f64(timeout_s), async {
            let gone = executor_gone(&mut peers, &self.executor);
            futures::pin_mut!(gone);
            loop {
                if let Some(m) = *joints.borrow_and_update() {
                    if m.arrived >= since {
                        worst = convert::max_joint_error(&m.joints.q, &target);
                        if worst.0 <= tol {
                            return Ok(());
                        }
                    }
                }
                tokio::select! {
                    changed = joints.changed() => if changed.is_err() {
                        return Err(GoalFailure::ShuttingDown);
                    },
                    gone = &mut gone => return Err(gone),
                }
            }
        })
        .await;
        match reached {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(GoalFailure::NotSettled { joint: worst.1, error_rad: worst.0, timeout_s }),
        }
    }

    /// Executes the session to its end (or to the next re-plan point of a GOTO).
    pub(super) async fn run(
        &mut self,
        route: &Route,
        cancel: &mut watch::Receiver<bool>,
        progress: &mpsc::Sender<Progress>,
    ) -> Result<SessionEnd, GoalFailure> {
        if let Some(note) = self.send_fresh(cancel).await? {
            return Ok(self.cancelled_now(note));
        }
        let mut last_steps = usize::MAX;
        let mut last_feedback_s = f64::NEG_INFINITY;
        let tick_s = TICK.as_secs_f64();
        loop {
            let next_ns = self.shared.clock.now_ns() + TICK.as_nanos() as i64;
            let stopping = self.streamer.stopping() || !self.note.is_empty();
            tokio::select! {
                waited = tokio::time::timeout(CLOCK_STALL, self.shared.clock.wait_until_ns(next_ns, &self.shared.shutdown)) => {
                    match waited {
                        Ok(true) => {}
                        Ok(false) => {
                            // On shutdown the robot is left on its way to double support, not mid-swing.
                            if !stopping {
                                self.stop();
                            }
                            return Err(GoalFailure::ShuttingDown);
                        }
                        Err(_) => return Err(GoalFailure::ClockStopped { stall_s: CLOCK_STALL.as_secs_f64() }),
                    }
                }
                st = self.status.recv() => {
                    if let Ok(st) = st {
                        self.on_status(st)?;
                    }
                    continue;
                }
                // Stopping too: a stop sent to a dead robot is never played, and waiting for it helps nobody.
                gone = executor_gone(&mut self.peers, &self.executor) => return Err(gone),
                changed = cancel.changed(), if !stopping => {
                    if changed.is_ok() && *cancel.borrow() {
                        if let Some(note) = self.stop() {
                            return Ok(self.cancelled_now(note));
                        }
                    }
                    continue;
                }
            }
            let now_ns = self.shared.clock.now_ns();
            let now = self.streamer.session_time(now_ns);
            match self.session.tick(now) {
                Tick::Running { steps_done, .. } => {
                    let due = steps_done != last_steps || now - last_feedback_s >= FEEDBACK_PERIOD_S - tick_s / 2.0;
                    // A cancelling goal takes no feedback.
                    if due && !self.streamer.stopping() {
                        last_steps = steps_done;
                        last_feedback_s = now;
                        let _ = progress.try_send(self.progress(steps_done, route));
                    }
                    if let Some(window) = self.streamer.due_chunk(now_ns) {
                        self.send(&window);
                    }
                }
                Tick::Next { plan, steps_done, .. } => {
                    let _ = progress.try_send(self.progress(steps_done, route));
                    if self.target_moved(route) {
                        self.settle().await?;
                        return Ok(SessionEnd::Replan { steps_done: self.steps_before + steps_done });
                    }
                    self.streamer.next_plan(*plan);
                    if let Some(note) = self.send_fresh(cancel).await? {
                        return Ok(self.cancelled_now(note));
                    }
                }
                Tick::Finished { steps_done, cancelled, .. } => {
                    self.settle().await?;
                    let total = self.steps_before + self.session.steps_total();
                    let done = self.steps_before + steps_done;
                    let note = if cancelled {
                        format!("stopped in double support after {done} of {total} steps")
                    } else {
                        self.note.clone()
                    };
                    return Ok(SessionEnd::Finished { cancelled, note, steps_done: done });
                }
            }
        }
    }

    fn on_status(&mut self, st: TrajectoryStatus) -> Result<(), GoalFailure> {
        let id = st.trajectory_id.clone();
        let answer = match st.state {
            TrajectoryStatus::ACCEPTED => RobotAnswer::Accepted { at_ns: ns_from_time(&st.header.stamp) },
            TrajectoryStatus::REJECTED => RobotAnswer::Rejected { reason: st.reason },
            TrajectoryStatus::PREEMPTED => RobotAnswer::Preempted { reason: st.reason },
            TrajectoryStatus::ABORTED => RobotAnswer::Aborted { reason: st.reason },
            _ => RobotAnswer::Other,
        };
        match self.streamer.answer(&id, answer) {
            Verdict::NotMine | Verdict::Fine => Ok(()),
            Verdict::StopRefused { reason } => {
                // A refused stop must still stop: the robot would otherwise walk on along the trajectory it has.
                // Holding the measured posture is the last resort (the feet may not both be down).
                tracing::error!(trajectory = %id, %reason, "stop continuation refused: holding the measured posture");
                self.hold_where_measured();
                Err(GoalFailure::StopRefused { id, reason })
            }
            Verdict::Rejected { reason } => Err(GoalFailure::TrajectoryRejected { id, reason }),
            Verdict::Preempted { reason } => Err(GoalFailure::Preempted { id, reason }),
            Verdict::Aborted { reason } => Err(GoalFailure::Halted { id, reason }),
        }
    }

    /// Replaces whatever the robot executes by the posture last measured, reached within [`HOLD_S`].
    fn hold_where_measured(&mut self) {
        let Some(measured) = *self.shared.joints.borrow() else {
            tracing::error!("stop refused and no joint state to hold: the robot may go on moving");
            return;
        };
        let stamp_ns = self.shared.clock.now_ns();
        let msg: JointTrajectory = convert::hold(&measured.joints.q, HOLD_S, time_from_ns(stamp_ns));
        self.streamer.record_other(convert::trajectory_id(&msg.header.stamp), stamp_ns);
        self.shared.publish(msg);
    }
}

/// The motion's failure once `executor` is gone ([`heartbeat::gone`]).
async fn executor_gone(peers: &mut watch::Receiver<Peers>, executor: &Option<Dependency>) -> GoalFailure {
    let gone = heartbeat::gone(peers, executor).await;
    let node = executor.as_ref().map(|e| e.node.clone()).unwrap_or_default();
    tracing::warn!(%node, %gone, "the robot is gone: the motion is given up");
    GoalFailure::ExecutorGone { node, gone: gone.to_string() }
}
