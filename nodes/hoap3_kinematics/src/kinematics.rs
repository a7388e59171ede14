//! Forward kinematics, frame Jacobians and the centre of mass, on the tree order precomputed by the model.
//!
//! Everything is expressed in the root frame (`base_link`). The `_into` and `_from_poses` variants write into
//! buffers the caller keeps, so a control loop allocates nothing after its first call.

use std::ops::Index;

use nalgebra::{Isometry3, Matrix3xX, Matrix6xX, Point3, Quaternion, UnitQuaternion, Vector3};

use crate::error::KinematicsError;
use crate::model::{world_com, Body, FrameIndex, JointAxis, Robot};

/// The pose of every frame in the root frame, indexed by [`FrameIndex`].
#[derive(Debug, Clone, PartialEq)]
pub struct FramePoses {
    poses: Vec<Isometry3<f64>>,
}

impl FramePoses {
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The pose of `frame`; `None` if the index comes from a larger model.
    pub fn get(&self, frame: FrameIndex) -> Option<&Isometry3<f64>> {
        self.poses.get(frame.get())
    }

    /// Poses in frame order (`as_slice()[i]` is the pose of `FrameIndex` i).
    pub fn as_slice(&self) -> &[Isometry3<f64>] {
        &self.poses
    }
}

/// Panics when `frame` comes from another, larger model, like slice indexing.
impl Index<FrameIndex> for FramePoses {
    type Output = Isometry3<f64>;
    fn index(&self, frame: FrameIndex) -> &Isometry3<f64> {
        &self.poses[frame.get()]
    }
}

/// The pose of `body` at configuration `q` (whose length the caller has checked), given its parent's pose.
#[inline(always)]
fn compose(parent: &Isometry3<f64>, body: &Body, q: &[f64]) -> Isometry3<f64> {
    let translation = parent.translation.vector + parent.rotation * body.origin_translation;
    let mut rotation = match &body.origin_rotation {
        None => parent.rotation,
        Some(r) => parent.rotation * r,
    };
    if let Some((qi, axis)) = body.joint {
        rotation = rotate_about(rotation, axis, q[qi]);
    }
    Isometry3::from_parts(translation.into(), rotation)
}

/// `r * (rotation of angle about axis)`; for an aligned axis the product with the elementary quaternion
/// (cos, sin along one axis) keeps only its non-zero terms, which gives the same numbers as the full product.
#[inline(always)]
fn rotate_about(r: UnitQuaternion<f64>, axis: JointAxis, angle: f64) -> UnitQuaternion<f64> {
    let (w, x, y, z) = (r.w, r.i, r.j, r.k);
    let product = match axis {
        JointAxis::X(sign) => {
            let (s, c) = (0.5 * sign * angle).sin_cos();
            Quaternion::new(w * c - x * s, w * s + x * c, y * c + z * s, z * c - y * s)
        }
        JointAxis::Y(sign) => {
            let (s, c) = (0.5 * sign * angle).sin_cos();
            Quaternion::new(w * c - y * s, x * c - z * s, w * s + y * c, x * s + z * c)
        }
        JointAxis::Z(sign) => {
            let (s, c) = (0.5 * sign * angle).sin_cos();
            Quaternion::new(w * c - z * s, x * c + y * s, y * c - x * s, w * s + z * c)
        }
        JointAxis::General(a) => return r * UnitQuaternion::from_axis_angle(&a, angle),
    };
    UnitQuaternion::new_unchecked(product)
}

/// The joint axis in the root frame, for a joint frame of rotation `r`: a column of r's matrix when aligned.
#[inline(always)]
fn world_axis(r: &UnitQuaternion<f64>, axis: JointAxis) -> Vector3<f64> {
    let (w, x, y, z) = (r.w, r.i, r.j, r.k);
    match axis {
        JointAxis::X(sign) => {
            Vector3::new(
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y + w * z),
                2.0 * (x * z - w * y),
            ) * sign
        }
        JointAxis::Y(sign) => {
            Vector3::new(
                2.0 * (x * y - w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z + w * x),
            ) * sign
        }
        JointAxis::Z(sign) => {
            Vector3::new(
                2.0 * (x * z + w * y),
                2.0 * (y * z - w * x),
                1.0 - 2.0 * (x * x + y * y),
            ) * sign
        }
        JointAxis::General(a) => r * a.into_inner(),
    }
}

impl Robot {
    /// Poses of every frame sized for this model (all identity), to pass to [`Robot::forward_kinematics_into`].
    pub fn new_frame_poses(&self) -> FramePoses {
        FramePoses {
            poses: vec![Isometry3::identity(); self.bodies.len()],
        }
    }

    /// Poses of every frame at configuration `q` (one value per joint, in configuration order).
    pub fn forward_kinematics(&self, q: &[f64]) -> Result<FramePoses, KinematicsError> {
        let mut poses = self.new_frame_poses();
        self.forward_kinematics_into(q, &mut poses)?;
        Ok(poses)
    }

    /// Like [`Robot::forward_kinematics`], into `poses` (resized on first use, then reused without allocating).
    pub fn forward_kinematics_into(
        &self,
        q: &[f64],
        poses: &mut FramePoses,
    ) -> Result<(), KinematicsError> {
        self.check_len(q)?;
        let out = &mut poses.poses;
        out.resize(self.bodies.len(), Isometry3::identity());
        // Tree order puts every parent before its children; body 0 is the root.
        out[0] = Isometry3::identity();
        for (i, body) in self.bodies.iter().enumerate().skip(1) {
            out[i] = compose(&out[body.parent], body, q);
        }
        Ok(())
    }

    /// Pose of one frame at `q`, composing only the joints on its path from the root.
    pub fn frame_pose(
        &self,
        q: &[f64],
        frame: FrameIndex,
    ) -> Result<Isometry3<f64>, KinematicsError> {
        self.check_len(q)?;
        self.check_frame(frame)?;
        let mut pose = Isometry3::identity();
        for &b in &self.paths[frame.get()] {
            pose = compose(&pose, &self.bodies[b], q);
        }
        Ok(pose)
    }

    /// The 6xN Jacobian of `frame` at `q`, rows (linear velocity of the frame origin, angular velocity), both in
    /// the root frame: Pinocchio's `LOCAL_WORLD_ALIGNED`. Columns of joints that do not move the frame are zero.
    pub fn frame_jacobian(
        &self,
        q: &[f64],
        frame: FrameIndex,
    ) -> Result<Matrix6xX<f64>, KinematicsError> {
        let mut jacobian = Matrix6xX::zeros(self.dof());
        self.frame_jacobian_into(q, frame, &mut jacobian)?;
        Ok(jacobian)
    }

    /// Like [`Robot::frame_jacobian`], into `jacobian` (resized if it is not 6xN, then reused).
    pub fn frame_jacobian_into(
        &self,
        q: &[f64],
        frame: FrameIndex,
        jacobian: &mut Matrix6xX<f64>,
    ) -> Result<(), KinematicsError> {
        self.check_len(q)?;
        self.check_frame(frame)?;
        prepare(jacobian, self.dof());
        // One pass down the path: each joint's column first holds its origin (rows 0..3) and world axis
        // (rows 3..6); once the frame origin is known the linear rows become axis x (frame - joint origin).
        let mut pose = Isometry3::identity();
        for &b in &self.paths[frame.get()] {
            let body = &self.bodies[b];
            pose = compose(&pose, body, q);
            if let Some((qi, axis)) = body.joint {
                // The joint frame is the child frame; rotating about the axis moves neither origin nor axis.
                let z = world_axis(&pose.rotation, axis);
                let p = pose.translation.vector;
                jacobian.fixed_view_mut::<3, 1>(0, qi).copy_from(&p);
                jacobian.fixed_view_mut::<3, 1>(3, qi).copy_from(&z);
            }
        }
        let p_frame = pose.translation.vector;
        for j in &self.chains[frame.get()] {
            let qi = j.get();
            let p = jacobian.fixed_view::<3, 1>(0, qi).into_owned();
            let z = jacobian.fixed_view::<3, 1>(3, qi).into_owned();
            jacobian
                .fixed_view_mut::<3, 1>(0, qi)
                .copy_from(&z.cross(&(p_frame - p)));
        }
        Ok(())
    }

    /// Like [`Robot::frame_jacobian_into`], from poses already computed by [`Robot::forward_kinematics_into`]
    /// at the same configuration (no kinematics redone).
    pub fn frame_jacobian_from_poses(
        &self,
        poses: &FramePoses,
        frame: FrameIndex,
        jacobian: &mut Matrix6xX<f64>,
    ) -> Result<(), KinematicsError> {
        self.check_poses(poses)?;
        self.check_frame(frame)?;
        prepare(jacobian, self.dof());
        let p_frame = poses.poses[frame.get()].translation.vector;
        for j in &self.chains[frame.get()] {
            let b = self.joints[j.get()].frame.get();
            let pose = &poses.poses[b];
            let z = self.world_axis_of(b, pose);
            let lever = p_frame - pose.translation.vector;
            jacobian
                .fixed_view_mut::<3, 1>(0, j.get())
                .copy_from(&z.cross(&lever));
            jacobian.fixed_view_mut::<3, 1>(3, j.get()).copy_from(&z);
        }
        Ok(())
    }

    /// Whole-body centre of mass in the root frame at `q`.
    pub fn center_of_mass(&self, q: &[f64]) -> Result<Point3<f64>, KinematicsError> {
        let poses = self.forward_kinematics(q)?;
        self.center_of_mass_from_poses(&poses)
    }

    /// Whole-body centre of mass from poses computed by [`Robot::forward_kinematics_into`].
    pub fn center_of_mass_from_poses(
        &self,
        poses: &FramePoses,
    ) -> Result<Point3<f64>, KinematicsError> {
        self.check_poses(poses)?;
        if self.total_mass_kg <= 0.0 {
            return Err(KinematicsError::NoMass);
        }
        let mut moment = Vector3::zeros();
        for (frame, pose) in self.frames.iter().zip(&poses.poses) {
            if frame.mass_kg > 0.0 {
                moment += world_com(pose, &frame.com_local).coords * frame.mass_kg;
            }
        }
        Ok(Point3::from(moment / self.total_mass_kg))
    }

    /// The 3xN Jacobian of the whole-body centre of mass (root frame), from poses computed by
    /// [`Robot::forward_kinematics_into`].
    pub fn center_of_mass_jacobian_from_poses(
        &self,
        poses: &FramePoses,
    ) -> Result<Matrix3xX<f64>, KinematicsError> {
        self.check_poses(poses)?;
        if self.total_mass_kg <= 0.0 {
            return Err(KinematicsError::NoMass);
        }
        // Mass and first moment of every subtree, accumulated leaves first (children follow parents).
        let n = self.bodies.len();
        let mut subtree_mass = vec![0.0; n];
        let mut subtree_moment = vec![Vector3::zeros(); n];
        for i in (0..n).rev() {
            let frame = &self.frames[i];
            subtree_mass[i] += frame.mass_kg;
            subtree_moment[i] +=
                world_com(&poses.poses[i], &frame.com_local).coords * frame.mass_kg;
            if i > 0 {
                let parent = self.bodies[i].parent;
                subtree_mass[parent] += subtree_mass[i];
                let moment = subtree_moment[i];
                subtree_moment[parent] += moment;
            }
        }
        let mut jacobian = Matrix3xX::zeros(self.dof());
        for (qi, joint) in self.joints.iter().enumerate() {
            let b = joint.frame.get();
            let pose = &poses.poses[b];
            let z = self.world_axis_of(b, pose);
            let lever = subtree_moment[b] - pose.translation.vector * subtree_mass[b];
            jacobian.set_column(qi, &(z.cross(&lever) / self.total_mass_kg));
        }
        Ok(jacobian)
    }

    /// World axis of the joint moving body `b` (which has one), given the body's pose.
    fn world_axis_of(&self, b: usize, pose: &Isometry3<f64>) -> Vector3<f64> {
        match self.bodies[b].joint {
            Some((_, axis)) => world_axis(&pose.rotation, axis),
            None => Vector3::zeros(),
        }
    }

    fn check_poses(&self, poses: &FramePoses) -> Result<(), KinematicsError> {
        if poses.poses.len() == self.bodies.len() {
            Ok(())
        } else {
            Err(KinematicsError::PosesLength {
                expected: self.bodies.len(),
                actual: poses.poses.len(),
            })
        }
    }
}

fn prepare(jacobian: &mut Matrix6xX<f64>, dof: usize) {
    if jacobian.ncols() == dof {
        // A slice fill is a memset; nalgebra's element-wise fill is several times slower here.
        jacobian.as_mut_slice().fill(0.0);
    } else {
        *jacobian = Matrix6xX::zeros(dof);
    }
}
