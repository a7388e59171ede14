//! The arm abstraction the solver works on (forward kinematics, Jacobian, limits) and a serial-chain
//! implementation built from joint origins and axes, as read from a URDF.
use nalgebra::{Isometry3, SMatrix, SVector, Translation3, Unit, UnitQuaternion, Vector3};

/// Joints of one HOAP-3 arm (shoulder pitch, roll, yaw, elbow, wrist); the gripper is not part of the chain.
pub const ARM_DOF: usize = 5;
/// Arm joint positions, radians, in chain order.
pub type ArmVector = SVector<f64, ARM_DOF>;
/// Tool-frame Jacobian, LOCAL_WORLD_ALIGNED: rows 0..3 linear velocity of the tool point, rows 3..6 angular
/// velocity, both in the chain's root frame.
pub type ArmJacobian = SMatrix<f64, 6, ARM_DOF>;

/// Position range of one joint, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lower bound.
    pub lower_rad: f64,
    /// Upper bound.
    pub upper_rad: f64,
}

impl JointLimit {
    /// Whether `q` lies inside the range shrunk by `margin` on both sides.
    #[must_use]
    pub fn contains(&self, q: f64, margin: f64) -> bool {
        q >= self.lower_rad + margin && q <= self.upper_rad - margin
    }

    /// Middle of the range.
    #[must_use]
    pub fn mid(&self) -> f64 {
        0.5 * (self.lower_rad + self.upper_rad)
    }
}

/// What CLIK needs from an arm: forward kinematics of the tool frame with its Jacobian, the joint limits, and
/// the geometry of the quick reachability test.
pub trait ArmChain {
    /// Joint names, in chain order.
    fn joint_names(&self) -> [&str; ARM_DOF];
    /// Joint limits, in chain order.
    fn limits(&self) -> &[JointLimit; ARM_DOF];
    /// Tool pose in the root frame and its LOCAL_WORLD_ALIGNED Jacobian at `q`.
    fn forward(&self, q: &ArmVector) -> (Isometry3<f64>, ArmJacobian);
    /// Shoulder centre in the root frame (the point the arm's reach is measured from).
    fn shoulder(&self) -> Vector3<f64>;
    /// Largest distance from [`ArmChain::shoulder`] the tool point can have.
    fn reach_m(&self) -> f64;
}

/// One revolute joint of a [`SerialChain`].
#[derive(Debug, Clone, PartialEq)]
pub struct SerialJoint {
    /// Joint name.
    pub name: String,
    /// Pose of the joint frame in the previous joint's frame (for the first joint: in the root frame) at q = 0,
    /// the URDF `<origin>` chained through any fixed joints in between.
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position range.
    pub limit: JointLimit,
}

/// A five-joint serial chain with a fixed tool frame after the last joint.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    joints: [SerialJoint; ARM_DOF],
    limits: [JointLimit; ARM_DOF],
    tool: Isometry3<f64>,
    shoulder: Vector3<f64>,
    reach_m: f64,
}

impl SerialChain {
    /// Builds the chain; `tool` is the tool frame in the last joint's frame.
    #[must_use]
    pub fn new(joints: [SerialJoint; ARM_DOF], tool: Isometry3<f64>) -> Self {
        let limits = std::array::from_fn(|i| joints[i].limit);
        let shoulder = joints[0].origin.translation.vector;
        // Every joint frame origin after the first is at a fixed distance from the previous one whatever q is,
        // so the sum of those distances bounds how far the tool point can get from the shoulder.
        let reach_m = joints[1..].iter().map(|j| j.origin.translation.vector.norm()).sum::<f64>()
            + tool.translation.vector.norm();
        Self { joints, limits, tool, shoulder, reach_m }
    }

    /// The joints, in chain order.
    #[must_use]
    pub fn joints(&self) -> &[SerialJoint; ARM_DOF] {
        &self.joints
    }

    /// The tool frame in the last joint's frame.
    #[must_use]
    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// Poses of each joint frame (after its rotation) and of the tool, in the root frame.
    #[must_use]
    pub fn joint_frames(&self, q: &ArmVector) -> [Isometry3<f64>; ARM_DOF] {
        let mut t = Isometry3::identity();
        std::array::from_fn(|i| {
            let j = &self.joints[i];
            t = t * j.origin * UnitQuaternion::from_axis_angle(&j.axis, q[i]);
            t
        })
    }
}

impl ArmChain for SerialChain {
    fn joint_names(&self) -> [&str; ARM_DOF] {
        std::array::from_fn(|i| self.joints[i].name.as_str())
    }

    fn limits(&self) -> &[JointLimit; ARM_DOF] {
        &self.limits
    }

    fn forward(&self, q: &ArmVector) -> (Isometry3<f64>, ArmJacobian) {
        let mut t = Isometry3::identity();
        let mut points = [Vector3::zeros(); ARM_DOF];
        let mut axes = [Vector3::zeros(); ARM_DOF];
        for (i, j) in self.joints.iter().enumerate() {
            t *= j.origin;
            points[i] = t.translation.vector;
            axes[i] = t.rotation * j.axis.into_inner();
            t *= UnitQuaternion::from_axis_angle(&j.axis, q[i]);
        }
        let tool = t * self.tool;
        let p = tool.translation.vector;
        let mut jac = ArmJacobian::zeros();
        for i in 0..ARM_DOF {
            let lin = axes[i].cross(&(p - points[i]));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&axes[i]);
        }
        (tool, jac)
    }

    fn shoulder(&self) -> Vector3<f64> {
        self.shoulder
    }

    fn reach_m(&self) -> f64 {
        self.reach_m
    }
}

/// Shorthand for an origin at `xyz` with no rotation.
#[must_use]
pub fn offset(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_chain::hoap3_like_arm;

    #[test]
    fn jacobian_matches_finite_differences_of_forward_kinematics() {
        let chain = hoap3_like_arm(1.0);
        let q = ArmVector::new(-0.4, 0.3, 0.5, -0.9, 0.2);
        let (t0, jac) = chain.forward(&q);
        let h = 1e-7;
        for i in 0..ARM_DOF {
            let mut qh = q;
            qh[i] += h;
            let (t1, _) = chain.forward(&qh);
            let lin = (t1.translation.vector - t0.translation.vector) / h;
            let rot = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
            assert!((lin - jac.fixed_view::<3, 1>(0, i)).norm() < 1e-5, "linear column {i}");
            assert!((rot - jac.fixed_view::<3, 1>(3, i)).norm() < 1e-5, "angular column {i}");
        }
    }

    #[test]
    fn tool_never_leaves_the_reach_sphere() {
        let chain = hoap3_like_arm(1.0);
        for k in 0..200 {
            let s = f64::from(k);
            let q = ArmVector::from_fn(|i, _| {
                let l = chain.limits()[i];
                l.lower_rad + (l.upper_rad - l.lower_rad) * (0.5 + 0.5 * (s * 1.7 + i as f64 * 2.3).sin())
            });
            let (t, _) = chain.forward(&q);
            assert!((t.translation.vector - chain.shoulder()).norm() <= chain.reach_m() + 1e-12);
        }
    }
}
