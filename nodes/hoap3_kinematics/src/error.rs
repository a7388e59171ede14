//! Typed errors: building a model from URDF text (each names the source and the problem) and using it.

use std::path::PathBuf;

/// Why a URDF could not be turned into a [`crate::Robot`]. `source_name` is the file path, or the name given to
/// [`crate::Robot::from_urdf_str_named`] (`<string>` for [`crate::Robot::from_urdf_str`]).
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{}: cannot read the URDF file: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{source_name}: not a valid URDF document: {message}")]
    Parse {
        source_name: String,
        message: String,
    },

    #[error(
        "{source_name}: joint `{joint}` has type `{joint_type}`, which is not a URDF joint type"
    )]
    UnknownJointType {
        source_name: String,
        joint: String,
        joint_type: String,
    },

    #[error(
        "{source_name}: joint `{joint}` is `{joint_type}`; this model takes revolute joints with limits and fixed joints only"
    )]
    UnsupportedJointType {
        source_name: String,
        joint: String,
        joint_type: &'static str,
    },

    #[error("{source_name}: joint `{joint}` is a mimic joint, which this model does not support")]
    MimicJoint { source_name: String, joint: String },

    #[error("{source_name}: revolute joint `{joint}` has no position limits (`<limit lower=.. upper=..>`)")]
    MissingLimits { source_name: String, joint: String },

    #[error(
        "{source_name}: joint `{joint}` has invalid limits (lower {lower_rad}, upper {upper_rad}, effort {effort}, \
         velocity {velocity_rad_s}): {reason}"
    )]
    InvalidLimits {
        source_name: String,
        joint: String,
        lower_rad: f64,
        upper_rad: f64,
        effort: f64,
        velocity_rad_s: f64,
        reason: &'static str,
    },

    #[error("{source_name}: joint `{joint}` has a zero or non-finite axis {axis:?}")]
    InvalidAxis {
        source_name: String,
        joint: String,
        axis: [f64; 3],
    },

    #[error("{source_name}: joint `{joint}` has a non-finite origin")]
    InvalidOrigin { source_name: String, joint: String },

    #[error("{source_name}: link `{link}` has an invalid inertial: {reason}")]
    InvalidInertial {
        source_name: String,
        link: String,
        reason: &'static str,
    },

    #[error("{source_name}: joint `{joint}` names {role} link `{link}`, which is not declared")]
    MissingLink {
        source_name: String,
        joint: String,
        role: LinkRole,
        link: String,
    },

    #[error("{source_name}: link `{name}` is declared more than once")]
    DuplicateLink { source_name: String, name: String },

    #[error("{source_name}: joint `{name}` is declared more than once")]
    DuplicateJoint { source_name: String, name: String },

    #[error(
        "{source_name}: link `{link}` is the child of both `{first_joint}` and `{second_joint}`"
    )]
    MultipleParents {
        source_name: String,
        link: String,
        first_joint: String,
        second_joint: String,
    },

    #[error("{source_name}: the joints form a cycle through link `{link}`")]
    Cycle { source_name: String, link: String },

    #[error("{source_name}: the model has {} root links ({}); a kinematic tree has exactly one", roots.len(), roots.join(", "))]
    RootCount {
        source_name: String,
        roots: Vec<String>,
    },
}

/// Which end of a joint a [`ModelError::MissingLink`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkRole {
    Parent,
    Child,
}

impl std::fmt::Display for LinkRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LinkRole::Parent => "parent",
            LinkRole::Child => "child",
        })
    }
}

/// Why a query on a built model could not be answered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    #[error("configuration has {actual} values, the model has {expected} joints")]
    ConfigurationLength { expected: usize, actual: usize },

    #[error("frame poses hold {actual} frames, the model has {expected}: they were computed for another model")]
    PosesLength { expected: usize, actual: usize },

    #[error("frame index {index} is out of range (the model has {count} frames)")]
    FrameIndex { index: usize, count: usize },

    #[error("no joint named `{name}`")]
    UnknownJoint { name: String },

    #[error("no link or frame named `{name}`")]
    UnknownFrame { name: String },

    #[error(
        "joint `{joint}` at {position_rad} rad is outside its limits [{lower_rad}, {upper_rad}]"
    )]
    JointLimit {
        joint: String,
        position_rad: f64,
        lower_rad: f64,
        upper_rad: f64,
    },

    #[error("joint `{joint}` has a non-finite position {position_rad}")]
    NonFinite { joint: String, position_rad: f64 },

    #[error("the model has no mass, so it has no centre of mass")]
    NoMass,
}
