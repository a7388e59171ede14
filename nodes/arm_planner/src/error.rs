//! Typed errors of the arm library: every way a request can be refused, with the numbers that explain why.
use thiserror::Error;

/// Why an inverse-kinematics request failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IkError {
    /// The target point is farther from the shoulder than the arm is long.
    #[error("target is {distance_m:.3} m from the {arm} shoulder, {excess_m:.3} m beyond its reach of {reach_m:.3} m")]
    OutOfReach {
        /// Arm asked.
        arm: String,
        /// Distance from the shoulder centre to the target point.
        distance_m: f64,
        /// Arm length (shoulder centre to tool point, fully stretched).
        reach_m: f64,
        /// `distance_m - reach_m`.
        excess_m: f64,
    },
    /// The target is reachable only with a joint outside its limits.
    #[error("target needs {joint} at {required_rad:.3} rad, outside its limits [{lower_rad:.3}, {upper_rad:.3}] rad")]
    JointLimit {
        /// Joint name.
        joint: String,
        /// Position the limit-free solution puts the joint at.
        required_rad: f64,
        /// Lower limit.
        lower_rad: f64,
        /// Upper limit.
        upper_rad: f64,
    },
    /// No start posture led CLIK to the target within the iteration budget.
    #[error("CLIK did not converge in {iterations} iterations: {position_error_m:.4} m and {orientation_error_rad:.4} rad left")]
    NotConverged {
        /// Iterations spent over all attempts.
        iterations: usize,
        /// Best position error reached.
        position_error_m: f64,
        /// Orientation error at that attempt.
        orientation_error_rad: f64,
    },
    /// The target or start posture contains NaN or infinity.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}

/// A configuration value that cannot work.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid {field} = {value}: {reason}")]
pub struct ConfigError {
    /// Field name, as in the config file.
    pub field: &'static str,
    /// Value given.
    pub value: f64,
    /// What it must satisfy.
    pub reason: &'static str,
}

/// Why a head command was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HeadError {
    /// Requested position beyond the URDF limit.
    #[error("{joint} to {requested_rad:.3} rad is beyond its limits [{lower_rad:.3}, {upper_rad:.3}] rad")]
    BeyondLimit {
        /// Joint name.
        joint: String,
        /// Requested position.
        requested_rad: f64,
        /// Lower limit.
        lower_rad: f64,
        /// Upper limit.
        upper_rad: f64,
    },
    /// The command or the current position contains NaN or infinity.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}

/// Why no arm can grasp (or place) at the requested pose.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanError {
    /// Out of reach of both arms; the distances say how far.
    #[error(
        "out of reach of both arms: {left_excess_m:.3} m beyond the left arm, {right_excess_m:.3} m beyond the right arm"
    )]
    OutOfReachOfBothArms {
        /// Distance beyond the left arm's reach (negative: within the sphere, but IK failed).
        left_excess_m: f64,
        /// Same for the right arm.
        right_excess_m: f64,
    },
    /// Every arm and grasp type was tried and none worked; one reason per attempt.
    #[error("no feasible grasp: {}", display_reasons(.reasons))]
    NoFeasibleStrategy {
        /// Strategy name and why it failed.
        reasons: Vec<(String, IkError)>,
    },
    /// A named strategy was requested that does not exist or is not feasible.
    #[error("unknown or infeasible strategy {name:?}; feasible: {feasible:?}")]
    UnknownStrategy {
        /// Requested name.
        name: String,
        /// Names that would work.
        feasible: Vec<String>,
    },
    /// One segment of the motion failed.
    #[error("{phase} phase failed: {source}")]
    Phase {
        /// Phase name (approach, pre_grasp, lift, ...).
        phase: &'static str,
        /// Why.
        source: IkError,
    },
    /// The start posture is not valid.
    #[error("{what} is not finite or has the wrong length")]
    BadInput {
        /// Which input.
        what: &'static str,
    },
}

fn display_reasons(reasons: &[(String, IkError)]) -> String {
    reasons.iter().map(|(n, e)| format!("{n}: {e}")).collect::<Vec<_>>().join("; ")
}
