//! One instant of a plan, as the checks, the streaming and the node read it: a leaf module, so that the
//! planner, its checks and its errors depend on it and not on each other.

use crate::geometry::FlatPose;
use crate::joints::JointVector;

/// What carries the robot at a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Support {
    /// Both soles on the floor.
    Double,
    /// Standing on the left sole, the right one swinging.
    Left,
    /// Standing on the right sole, the left one swinging.
    Right,
}

/// One planned instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time from the start of this plan.
    pub time_s: f64,
    /// All 28 joints, canonical order: legs from IK, the others held.
    pub positions_rad: JointVector,
    /// Central-difference joint velocities (one-sided at the ends).
    pub velocities_rad_s: JointVector,
    /// Pelvis (`base_link`) pose in the plan frame.
    pub pelvis: FlatPose,
    pub left_sole: FlatPose,
    pub right_sole: FlatPose,
    /// Planned CoM (x, y on the model plane; z = `com_height_m`).
    pub com_m: [f64; 3],
    pub com_velocity_m_s: [f64; 2],
    /// Cart-table ZMP of the planned CoM.
    pub zmp_m: [f64; 2],
    /// ZMP reference the preview controller tracks.
    pub zmp_ref_m: [f64; 2],
    pub support: Support,
    /// Footsteps landed so far (the closing step included when it has landed).
    pub steps_done: usize,
}
