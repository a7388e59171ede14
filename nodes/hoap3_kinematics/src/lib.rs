//! HOAP-3 robot model from URDF: forward kinematics, frame Jacobians, whole-body centre of mass.
//!
//! ```
//! use hoap3_kinematics::{names, Robot};
//! let robot = Robot::hoap3()?;
//! let sole = robot.frame_index(names::L_SOLE)?;
//! let q = robot.zero_configuration();
//! let pose = robot.frame_pose(&q, sole)?;
//! assert!((pose.translation.z + 0.305).abs() < 1e-12);
//! let jacobian = robot.frame_jacobian(&q, sole)?; // 6 x 28, LOCAL_WORLD_ALIGNED
//! assert_eq!(jacobian.ncols(), names::ALL_JOINTS.len());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod kinematics;
mod model;
pub mod names;

pub use error::{KinematicsError, LinkRole, ModelError};
pub use kinematics::FramePoses;
pub use model::{
    Frame, FrameIndex, Joint, JointIndex, JointLimits, Robot, HOAP3_URDF, HOAP3_URDF_SOURCE,
};
/// The nalgebra version the public types come from, so that callers need not pin their own.
pub use nalgebra;
