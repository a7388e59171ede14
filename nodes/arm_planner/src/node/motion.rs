//! Planned motions as `trajectory_msgs/JointTrajectory` messages, and the pure checks the executor makes while
//! one runs: which phase it is in, how far along, whether the joints have arrived.
use rcp_common::clock::time_from_ns;
use rcp_msgs::builtin_interfaces::Duration;
use rcp_msgs::std_msgs::Header;
use rcp_msgs::trajectory_msgs::{JointTrajectory as RosTrajectory, JointTrajectoryPoint};

use crate::grasp::PhaseSpan;
use crate::node::requests::{JointPositions, RequestError};
use crate::trajectory::JointTrajectory;

/// The id `/joint_trajectory_status` gives a trajectory: its header stamp, as the simulator formats it.
pub use rcp_common::clock::stamp_id as trajectory_id;

fn duration(s: f64) -> Duration {
    let ns = (s.max(0.0) * 1e9).round() as i64;
    let t = time_from_ns(ns);
    Duration { sec: t.sec, nanosec: t.nanosec }
}

/// The message for `traj`, to start at `start_ns` (node clock; the stamp is also its id).
#[must_use]
pub fn to_ros(traj: &JointTrajectory, start_ns: i64) -> RosTrajectory {
    RosTrajectory {
        header: Header { stamp: time_from_ns(start_ns), frame_id: String::new() },
        joint_names: traj.joint_names.clone(),
        points: traj
            .points
            .iter()
            .map(|p| JointTrajectoryPoint {
                positions: p.positions.clone(),
                velocities: p.velocities.clone(),
                accelerations: vec![],
                effort: vec![],
                time_from_start: duration(p.time_from_start_s),
            })
            .collect(),
    }
}

/// A trajectory that brings `joints` to rest at `positions` within `hold_time_s`: what a cancel sends. (An
/// empty trajectory would stop every joint of the robot, the legs included.)
#[must_use]
pub fn hold(joints: &[String], positions: &[f64], hold_time_s: f64, start_ns: i64) -> RosTrajectory {
    RosTrajectory {
        header: Header { stamp: time_from_ns(start_ns), frame_id: String::new() },
        joint_names: joints.to_vec(),
        points: vec![JointTrajectoryPoint {
            positions: positions.to_vec(),
            velocities: vec![0.0; positions.len()],
            accelerations: vec![],
            effort: vec![],
            time_from_start: duration(hold_time_s),
        }],
    }
}

/// The phase running at `t_s` from the start (the last one once past the end; `"moving"` for a plan without
/// phases, such as a head motion).
#[must_use]
pub fn phase_at(phases: &[PhaseSpan], t_s: f64) -> &'static str {
    phases
        .iter()
        .find(|p| t_s < p.end_s)
        .or_else(|| phases.last())
        .map_or("moving", |p| p.name)
}

/// Fraction of `duration_s` done at `t_s`, in 0..=1.
#[must_use]
pub fn progress(t_s: f64, duration_s: f64) -> f32 {
    if duration_s <= 0.0 {
        return 1.0;
    }
    (t_s / duration_s).clamp(0.0, 1.0) as f32
}

/// The last point's positions.
#[must_use]
pub fn final_positions(traj: &JointTrajectory) -> Vec<f64> {
    traj.points.last().map(|p| p.positions.clone()).unwrap_or_default()
}

/// The joint farthest from its target.
#[derive(Debug, Clone, PartialEq)]
pub struct Deviation {
    /// Joint.
    pub joint: String,
    /// Where it is.
    pub actual_rad: f64,
    /// Where it should be.
    pub target_rad: f64,
}

impl Deviation {
    /// `|actual - target|`.
    #[must_use]
    pub fn error_rad(&self) -> f64 {
        (self.actual_rad - self.target_rad).abs()
    }
}

/// The worst joint of `joints` against `targets`.
///
/// # Errors
/// [`RequestError::NoJointState`] when a joint has no known position.
pub fn worst_deviation(joints: &[String], targets: &[f64], now: &JointPositions) -> Result<Option<Deviation>, RequestError> {
    let mut worst: Option<Deviation> = None;
    for (j, &target) in joints.iter().zip(targets) {
        let actual = now.get(j)?;
        let d = Deviation { joint: j.clone(), actual_rad: actual, target_rad: target };
        if worst.as_ref().is_none_or(|w| d.error_rad() > w.error_rad()) {
            worst = Some(d);
        }
    }
    Ok(worst)
}

/// Whether every joint is within `tolerance_rad` of its target.
///
/// # Errors
/// As [`worst_deviation`].
pub fn arrived(joints: &[String], targets: &[f64], now: &JointPositions, tolerance_rad: f64) -> Result<bool, RequestError> {
    Ok(worst_deviation(joints, targets, now)?.is_none_or(|d| d.error_rad() <= tolerance_rad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::head::{plan_head, HeadConfig, HeadPose};
    use crate::hoap3::Hoap3Arms;

    #[test]
    fn messages_carry_the_plan_and_the_start_stamp_is_the_id() {
        let arms = Hoap3Arms::hoap3().expect("model");
        let traj = plan_head(&arms.head, &HeadPose::default(), &HeadPose { pan_rad: 0.5, tilt_rad: -0.2 }, &HeadConfig::default())
            .expect("plans");
        let msg = to_ros(&traj, 1_700_000_000_250_000_000);
        assert_eq!(trajectory_id(&msg.header.stamp), "1700000000.250000000");
        assert_eq!(msg.points.len(), traj.points.len());
        let last = msg.points.last().expect("points");
        let t = f64::from(last.time_from_start.sec) + f64::from(last.time_from_start.nanosec) * 1e-9;
        assert!((t - traj.duration_s()).abs() < 1e-9);
        assert_eq!(final_positions(&traj), vec![0.5, -0.2]);
        let h = hold(&msg.joint_names, &[0.1, 0.2], 0.1, 5);
        assert_eq!(h.points.len(), 1);
        assert_eq!(h.points[0].time_from_start, Duration { sec: 0, nanosec: 100_000_000 });
    }

    #[test]
    fn phases_and_progress_follow_time() {
        let phases = [
            PhaseSpan { name: "approach", start_s: 0.0, end_s: 1.0 },
            PhaseSpan { name: "close", start_s: 1.0, end_s: 1.5 },
        ];
        assert_eq!(phase_at(&phases, 0.2), "approach");
        assert_eq!(phase_at(&phases, 1.2), "close");
        assert_eq!(phase_at(&phases, 9.0), "close");
        assert_eq!(phase_at(&[], 0.3), "moving");
        assert_eq!(progress(0.75, 1.5), 0.5);
        assert_eq!(progress(-1.0, 1.5), 0.0);
        assert_eq!(progress(3.0, 1.5), 1.0);
    }

    #[test]
    fn arrival_names_the_worst_joint() {
        let mut now = JointPositions::default();
        let names = vec!["a".to_owned(), "b".to_owned()];
        now.update(&names, &[0.1, 0.5]);
        assert!(arrived(&names, &[0.1, 0.505], &now, 0.01).expect("known"));
        assert!(!arrived(&names, &[0.1, 0.6], &now, 0.01).expect("known"));
        let w = worst_deviation(&names, &[0.12, 0.6], &now).expect("known").expect("some");
        assert_eq!(w.joint, "b");
        assert!(arrived(&["c".to_owned()], &[0.0], &now, 0.01).is_err());
    }
}
