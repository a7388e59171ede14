//! Conversions at the node's edge: ROS messages to the planner's types (joint vectors, planar
//! poses) and plan samples to `JointTrajectory` messages. No I/O here.

use rcp_msgs::builtin_interfaces::{Duration, Time};
use rcp_msgs::geometry_msgs::Quaternion;
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::std_msgs::Header;
use rcp_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};

use crate::geometry::Pose2;
use crate::joints::{joint_index, JointVector, JOINT_COUNT, JOINT_NAMES};
use crate::plan::Plan;

/// A joint state that does not give every joint the planner drives.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointStateError {
    #[error("joint state has {names} names but {positions} positions")]
    Shape { names: usize, positions: usize },
    #[error("joint state lacks joint {joint}")]
    Missing { joint: &'static str },
    #[error("joint state gives a non-finite position for {joint}")]
    NotFinite { joint: &'static str },
}

/// The 28 canonical joints from a `JointState` in any order (extra joints are ignored).
pub fn joint_vector(msg: &JointState) -> Result<JointVector, JointStateError> {
    if msg.name.len() != msg.position.len() {
        return Err(JointStateError::Shape { names: msg.name.len(), positions: msg.position.len() });
    }
    let mut q = [f64::NAN; JOINT_COUNT];
    for (name, &p) in msg.name.iter().zip(&msg.position) {
        if let Some(i) = joint_index(name) {
            q[i] = p;
        }
    }
    for (i, v) in q.iter().enumerate() {
        if v.is_nan() {
            return Err(JointStateError::Missing { joint: JOINT_NAMES[i] });
        }
        if !v.is_finite() {
            return Err(JointStateError::NotFinite { joint: JOINT_NAMES[i] });
        }
    }
    Ok(q)
}

/// Yaw of a ROS quaternion; a zero quaternion (as some tools send) counts as identity.
pub fn yaw(q: &Quaternion) -> f64 {
    let n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    if n2 < 1e-18 {
        return 0.0;
    }
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)
}

/// The planar pose of `base_link` in `odom` that an odometry message reports.
pub fn odom_pose(msg: &Odometry) -> Pose2 {
    let p = &msg.pose.pose;
    Pose2::new(p.position.x, p.position.y, yaw(&p.orientation))
}

pub fn duration_from_s(s: f64) -> Duration {
    let ns = (s.max(0.0) * 1e9).round() as i64;
    Duration { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 }
}

/// The id the simulator gives a trajectory in `/joint_trajectory_status`: its header stamp.
pub use rcp_common::clock::stamp_id as trajectory_id;

/// Which samples of a plan one trajectory message carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Plan time at the message's stamp: a sample at plan time `t` goes at `t - plan_time_at_stamp_s`.
    pub plan_time_at_stamp_s: f64,
    /// First plan time to send (inclusive); its point must come strictly after the stamp unless
    /// it is where the joints already are.
    pub from_s: f64,
    /// Last plan time to send (inclusive); past the plan's end means up to the end.
    pub to_s: f64,
}

/// A whole-body trajectory of the samples of `plan` in `window`, stamped `stamp`, every joint
/// with positions and velocities. Empty `points` when the window holds no sample.
pub fn trajectory(plan: &Plan, window: &Window, stamp: Time) -> JointTrajectory {
    let eps = 1e-9;
    let points = plan
        .samples
        .iter()
        .filter(|s| s.time_s >= window.from_s - eps && s.time_s <= window.to_s + eps)
        .map(|s| JointTrajectoryPoint {
            positions: s.positions_rad.to_vec(),
            velocities: s.velocities_rad_s.to_vec(),
            accelerations: vec![],
            effort: vec![],
            time_from_start: duration_from_s(s.time_s - window.plan_time_at_stamp_s),
        })
        .collect();
    JointTrajectory {
        header: Header { stamp, frame_id: String::new() },
        joint_names: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
        points,
    }
}

/// A trajectory that brings every joint to `q` within `after_s` and keeps it there: a stop whose continuation
/// could not be used.
pub fn hold(q: &JointVector, after_s: f64, stamp: Time) -> JointTrajectory {
    JointTrajectory {
        header: Header { stamp, frame_id: String::new() },
        joint_names: JOINT_NAMES.iter().map(|n| (*n).to_owned()).collect(),
        points: vec![JointTrajectoryPoint {
            positions: q.to_vec(),
            velocities: vec![0.0; JOINT_COUNT],
            accelerations: vec![],
            effort: vec![],
            time_from_start: duration_from_s(after_s),
        }],
    }
}

/// Largest joint difference between a measured vector and a planned one, and the joint.
pub fn max_joint_error(measured: &JointVector, planned: &JointVector) -> (f64, &'static str) {
    measured.iter().zip(planned).enumerate().fold((0.0, JOINT_NAMES[0]), |(best, name), (i, (a, b))| {
        let e = (a - b).abs();
        if e > best {
            (e, JOINT_NAMES[i])
        } else {
            (best, name)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hold_names_every_joint_once_and_reaches_the_posture_at_rest() {
        let q = [0.1; JOINT_COUNT];
        let msg = hold(&q, 0.1, Time { sec: 5, nanosec: 7 });
        assert_eq!(msg.joint_names.len(), JOINT_COUNT);
        assert_eq!(msg.points.len(), 1);
        assert_eq!(msg.points[0].positions, q.to_vec());
        assert!(msg.points[0].velocities.iter().all(|v| *v == 0.0));
        assert_eq!(msg.points[0].time_from_start, duration_from_s(0.1));
        assert_eq!(trajectory_id(&msg.header.stamp), "5.000000007");
    }
    use crate::{GaitParams, GaitPlanner, Motion, StartState};

    fn state(names: &[&str], positions: &[f64]) -> JointState {
        JointState {
            name: names.iter().map(|s| (*s).to_owned()).collect(),
            position: positions.to_vec(),
            ..JointState::default()
        }
    }

    #[test]
    fn joint_states_in_any_order_map_to_the_canonical_vector() {
        let mut names: Vec<&str> = JOINT_NAMES.to_vec();
        names.reverse();
        names.push("some_other_joint");
        let positions: Vec<f64> = (0..names.len()).map(|i| i as f64 * 0.01).collect();
        let q = joint_vector(&state(&names, &positions)).expect("complete");
        // JOINT_NAMES[0] was sent last of the 28.
        assert!((q[0] - 0.27).abs() < 1e-12 && (q[27] - 0.0).abs() < 1e-12);
        let missing = joint_vector(&state(&names[1..], &positions[1..]));
        assert_eq!(missing, Err(JointStateError::Missing { joint: "head_roll" }));
        assert!(matches!(joint_vector(&state(&names, &positions[1..])), Err(JointStateError::Shape { .. })));
    }

    #[test]
    fn yaw_of_quaternions() {
        for a in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let q = Quaternion { x: 0.0, y: 0.0, z: (a / 2.0f64).sin(), w: (a / 2.0f64).cos() };
            assert!((yaw(&q) - a).abs() < 1e-12, "{a}");
        }
        assert_eq!(yaw(&Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }), 0.0);
    }

    #[test]
    fn a_window_re_times_its_samples_from_the_stamp() {
        let params = GaitParams::default();
        let planner = GaitPlanner::hoap3(params.clone()).expect("planner");
        // Arms a little away from the body: inside the reference limits with their margin.
        let mut hold = [0.0; JOINT_COUNT];
        (hold[12], hold[14], hold[16], hold[20], hold[22]) = (0.05, 0.1, -0.2, -0.1, -0.2);
        let plan = planner.plan(&Motion::forward(2, &params), &StartState::nominal(&params), &hold).expect("plan");
        let w = Window { plan_time_at_stamp_s: 1.0, from_s: 1.05, to_s: 2.0 };
        let t = trajectory(&plan, &w, Time { sec: 5, nanosec: 7 });
        assert_eq!(t.joint_names.len(), JOINT_COUNT);
        // 1.05 ..= 2.0 at 200 Hz.
        assert_eq!(t.points.len(), 191);
        let first = &t.points[0];
        assert_eq!((first.time_from_start.sec, first.time_from_start.nanosec), (0, 50_000_000));
        let k = plan.sample_index_at(1.05);
        assert_eq!(first.positions, plan.samples[k].positions_rad.to_vec());
        assert_eq!(first.velocities.len(), JOINT_COUNT);
        let last = t.points.last().expect("points");
        assert_eq!((last.time_from_start.sec, last.time_from_start.nanosec), (1, 0));
        assert_eq!(trajectory_id(&t.header.stamp), "5.000000007");
        let beyond = Window { plan_time_at_stamp_s: 0.0, from_s: plan.duration_s() + 1.0, to_s: f64::INFINITY };
        assert!(trajectory(&plan, &beyond, Time::default()).points.is_empty());
    }
}
