//! Conversions between ROS messages and the simulator's own types, at the edge.

use hoap3_kinematics::nalgebra::{Isometry3, UnitQuaternion};
use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::geometry_msgs::{Point, Pose, Quaternion, Transform, TransformStamped, Vector3};
use rcp_msgs::std_msgs::Header;
use rcp_msgs::trajectory_msgs::JointTrajectory;

use crate::trajectory::{PointRequest, TrajectoryRequest};

pub fn header(stamp: Time, frame: &str) -> Header {
    Header { stamp, frame_id: frame.to_owned() }
}

pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation;
    let q = iso.rotation.quaternion();
    Pose { position: Point { x: t.x, y: t.y, z: t.z }, orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } }
}

pub fn transform(stamp: Time, parent: &str, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
    let t = iso.translation;
    let q = iso.rotation.quaternion();
    TransformStamped {
        header: header(stamp, parent),
        child_frame_id: child.to_owned(),
        transform: Transform { translation: Vector3 { x: t.x, y: t.y, z: t.z }, rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } },
    }
}

/// Yaw of a ROS quaternion (a zero quaternion, as some tools send, counts as identity).
pub fn yaw(q: &Quaternion) -> f64 {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if n < 1e-9 {
        return 0.0;
    }
    let uq = UnitQuaternion::from_quaternion(hoap3_kinematics::nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
    uq.euler_angles().2
}

/// The stamp a trajectory is known by in `/joint_trajectory_status`.
pub fn trajectory_id(t: &JointTrajectory) -> String {
    rcp_common::clock::stamp_id(&t.header.stamp)
}

pub fn trajectory_request(t: &JointTrajectory) -> TrajectoryRequest {
    let stamp = rcp_common::clock::ns_from_time(&t.header.stamp);
    TrajectoryRequest {
        joint_names: t.joint_names.clone(),
        points: t
            .points
            .iter()
            .map(|p| PointRequest {
                time_from_start_s: f64::from(p.time_from_start.sec) + f64::from(p.time_from_start.nanosec) * 1e-9,
                positions: p.positions.clone(),
                velocities: p.velocities.clone(),
            })
            .collect(),
        start_ns: (stamp > 0).then_some(stamp),
    }
}
