//! The typed reasons a gait request is rejected, each naming what failed and where.

use crate::leg_ik::IkError;
use crate::params::ParamError;
use crate::sample::Support;
use crate::preview::PreviewError;

/// Why a plan (or a cancel continuation) was refused. Nothing is sent to the robot in that case.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error(transparent)]
    Preview(#[from] PreviewError),
    #[error("a walk needs at least one step")]
    ZeroSteps,
    #[error("{requested} steps requested, at most {max} allowed")]
    TooManySteps { requested: u32, max: u32 },
    #[error("step length {value_m} m is outside 0 < |length| <= {max_m} m")]
    StepLength { value_m: f64, max_m: f64 },
    #[error("turn of {value_rad} rad is outside 0 < |angle| <= {max_rad} rad")]
    TurnAngle { value_rad: f64, max_rad: f64 },
    #[error("footstep {step} ({side} foot) would cross or touch the other foot (lateral gap {gap_m:.4} m)")]
    FootstepsCross { step: usize, side: &'static str, gap_m: f64 },
    #[error("start posture is not a flat double support: {reason}")]
    BadStart { reason: &'static str },
    #[error("no leg solution at sample {sample}: {source}")]
    Ik { sample: usize, source: IkError },
    #[error("joint {joint} at sample {sample}: {value_rad:.4} rad outside {lower_rad:.4}..{upper_rad:.4} rad (limits less margin)")]
    JointPosition { joint: &'static str, sample: usize, value_rad: f64, lower_rad: f64, upper_rad: f64 },
    #[error("joint {joint} at sample {sample}: velocity {value_rad_s:.3} rad/s above {limit_rad_s:.3} rad/s")]
    JointVelocity { joint: &'static str, sample: usize, value_rad_s: f64, limit_rad_s: f64 },
    #[error("ZMP at sample {sample} ({x_m:.4}, {y_m:.4}) m is {outside_m:.4} m too near or past the edge of the {support:?} support polygon")]
    ZmpOutsideSupport { sample: usize, x_m: f64, y_m: f64, outside_m: f64, support: Support },
    #[error("sample index {sample} is past the end of a plan of {len} samples")]
    SampleOutOfRange { sample: usize, len: usize },
}
