//! Runs one planned motion on the simulator: publishes it on `/joint_trajectory` stamped with the node's clock,
//! follows it by time and `/joint_states` (with feedback), ends it on the simulator's REJECTED or PREEMPTED
//! status, and on cancel brings the joints to rest where they are.
use std::future::Future;
use std::time::Duration;

use rcp_common::heartbeat;
use rcp_msgs::rcp::TrajectoryStatus;
use thiserror::Error;
use tokio::sync::{broadcast, watch};

use crate::grasp::PhaseSpan;
use crate::node::motion::{arrived, final_positions, hold, phase_at, progress, to_ros, trajectory_id, worst_deviation, Deviation};
use crate::node::requests::RequestError;
use crate::node::state::Shared;
use crate::trajectory::JointTrajectory;

/// How a motion that did not fail ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionEnd {
    /// Final posture reached.
    Done,
    /// Cancelled this far (seconds from the start) into the motion; the joints were brought to rest.
    Cancelled {
        /// Time into the motion.
        at_s: f64,
    },
}

/// Why a motion failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MotionError {
    /// The simulator refused the trajectory.
    #[error("the simulator rejected the trajectory: {reason}")]
    Rejected {
        /// Its reason.
        reason: String,
    },
    /// Another trajectory took the joints.
    #[error("the motion was preempted: {reason}")]
    Preempted {
        /// The simulator's reason.
        reason: String,
    },
    /// The simulator ended the motion itself.
    #[error("the robot ended the motion itself: {reason}")]
    Halted {
        /// The simulator's reason.
        reason: String,
    },
    /// The joints did not get there in time.
    #[error(
        "final posture not reached {timeout_s:.1} s after the planned end: {} at {:.3} rad, expected {:.3} rad",
        .worst.joint, .worst.actual_rad, .worst.target_rad
    )]
    NotReached {
        /// Worst joint.
        worst: Deviation,
        /// Grace period that passed.
        timeout_s: f64,
    },
    /// A joint state went missing.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// `/joint_trajectory` could not be written.
    #[error("cannot publish /joint_trajectory: {reason}")]
    Publish {
        /// DDS error.
        reason: String,
    },
    /// The process executing the trajectory died or restarted.
    #[error("the robot ({node}) {gone}; the motion was given up")]
    ExecutorGone {
        /// Its node name.
        node: String,
        /// Why it is gone.
        gone: String,
    },
    /// The node is shutting down.
    #[error("the arm planner is shutting down")]
    Shutdown,
}

/// Resolves when `cancel` reads true; never when its sender is gone (nobody can cancel any more).
async fn cancelled(cancel: &mut watch::Receiver<bool>) {
    if cancel.wait_for(|c| *c).await.is_err() {
        futures::future::pending::<()>().await;
    }
}

/// Executes `traj` (phases name its parts for feedback), calling `feedback(phase, progress)` at the feedback rate.
///
/// # Errors
/// [`MotionError`] with the reason the goal fails.
pub async fn execute<F, Fut>(
    shared: &Shared,
    traj: &JointTrajectory,
    phases: &[PhaseSpan],
    cancel: &mut watch::Receiver<bool>,
    mut feedback: F,
) -> Result<MotionEnd, MotionError>
where
    F: FnMut(&'static str, f32) -> Fut,
    Fut: Future<Output = ()>,
{
    let p = shared.params.current();
    let names = traj.joint_names.clone();
    let targets = final_positions(traj);
    // The lead covers a wall-clock latency (DDS, scheduling): in simulated time it is that many wall seconds.
    let start_ns = shared.next_stamp_ns((p.trajectory_lead_s * shared.clock.rate().max(1.0) * 1e9) as i64);
    let msg = to_ros(traj, start_ns);
    let id = trajectory_id(&msg.header.stamp);
    let mut status: broadcast::Receiver<TrajectoryStatus> = shared.status_tx.subscribe();
    let (mut executor, mut peers) = (shared.executor(), shared.peers.subscribe());
    shared.trajectories.async_publish(msg).await.map_err(|e| MotionError::Publish { reason: format!("{e:?}") })?;
    let duration_s = traj.duration_s();
    tracing::info!(trajectory = %id, joints = names.len(), duration_s, "trajectory sent");
    let end_ns = start_ns + (duration_s * 1e9).round() as i64;
    let deadline_ns = end_ns + (p.completion_timeout_s * 1e9).round() as i64;
    // The timeout runs in the robot's time and in wall time both: at 20x simulated time its 2 s are 0.1 s of wall
    // time, less than a loaded machine may take to bring the last joint states, so the motion ends only once both
    // have passed (in real time they are the same).
    let completion_wall = Duration::from_secs_f64(p.completion_timeout_s);
    let mut ended_at: Option<std::time::Instant> = None;
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / p.feedback_rate_hz));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            () = shared.shutdown.wait() => return Err(MotionError::Shutdown),
            // A dead robot plays nothing more: waiting out the planned end and the completion timeout helps nobody.
            gone = heartbeat::gone(&mut peers, &executor) => {
                let node = executor.as_ref().map(|e| e.node.clone()).unwrap_or_default();
                tracing::warn!(%node, %gone, trajectory = %id, "the robot is gone: the motion is given up");
                return Err(MotionError::ExecutorGone { node, gone: gone.to_string() });
            }
            () = cancelled(cancel) => {
                let at_s = (shared.clock.now_ns() - start_ns) as f64 * 1e-9;
                stop_here(shared, &names, p.hold_time_s).await?;
                tracing::info!(trajectory = %id, at_s, "motion cancelled, joints held");
                return Ok(MotionEnd::Cancelled { at_s: at_s.max(0.0) });
            }
            st = status.recv() => match st {
                Ok(s) if s.trajectory_id == id => {
                    // The node's first motion learns who executes it from the answer to its trajectory.
                    if executor.is_none() {
                        executor = shared.executor();
                    }
                    match s.state {
                        TrajectoryStatus::REJECTED => return Err(MotionError::Rejected { reason: s.reason }),
                        TrajectoryStatus::PREEMPTED => return Err(MotionError::Preempted { reason: s.reason }),
                        TrajectoryStatus::ABORTED => return Err(MotionError::Halted { reason: s.reason }),
                        _ => {}
                    }
                }
                Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
                // The status task ended (shutdown): keep following by time and joint states.
                Err(broadcast::error::RecvError::Closed) => status = shared.status_tx.subscribe(),
            },
            _ = ticker.tick() => {
                let now = shared.clock.now_ns();
                let t = (now - start_ns) as f64 * 1e-9;
                feedback(phase_at(phases, t), progress(t, duration_s)).await;
                if now < end_ns {
                    continue;
                }
                let joints = shared.joints();
                if arrived(&names, &targets, &joints, p.completion_tolerance_rad)? {
                    return Ok(MotionEnd::Done);
                }
                let ended_at = *ended_at.get_or_insert_with(std::time::Instant::now);
                if now > deadline_ns && ended_at.elapsed() >= completion_wall {
                    let worst = worst_deviation(&names, &targets, &joints)?.unwrap_or(Deviation {
                        joint: String::new(), actual_rad: f64::NAN, target_rad: f64::NAN,
                    });
                    return Err(MotionError::NotReached { worst, timeout_s: p.completion_timeout_s });
                }
            }
        }
    }
}

/// Replaces the running trajectory on `joints` by one that holds them where they are, and waits for it to end.
async fn stop_here(shared: &Shared, joints: &[String], hold_time_s: f64) -> Result<(), MotionError> {
    let positions = shared.joints().of(joints)?;
    let start_ns = shared.next_stamp_ns(0);
    shared
        .trajectories
        .async_publish(hold(joints, &positions, hold_time_s, start_ns))
        .await
        .map_err(|e| MotionError::Publish { reason: format!("{e:?}") })?;
    let end = start_ns + (hold_time_s * 1e9) as i64;
    if !shared.clock.wait_until_ns(end, &shared.shutdown).await {
        return Err(MotionError::Shutdown);
    }
    Ok(())
}
