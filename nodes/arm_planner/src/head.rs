//! Head pan/tilt trajectories, refused when a target is beyond the URDF limits.
//!
//! Conventions (URDF axes): pan about +z, positive turns the head left; tilt about +y, positive looks down. So
//! RCP's `MOVE HEAD UP n DEGREES` decreases the tilt, `LEFT` increases the pan.
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, HeadError};
use crate::hoap3::HeadLimits;
use crate::trajectory::{intervals, min_jerk, JointTrajectory};

/// `head_pan` joint name.
pub const HEAD_PAN: &str = hoap3_kinematics::names::HEAD_PAN;
/// `head_tilt` joint name.
pub const HEAD_TILT: &str = hoap3_kinematics::names::HEAD_TILT;

/// A relative head command, as RCP's `MOVE HEAD` gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadDirection {
    /// Look up (tilt decreases).
    Up,
    /// Look down (tilt increases).
    Down,
    /// Turn left (pan increases).
    Left,
    /// Turn right (pan decreases).
    Right,
}

/// Pan and tilt, radians.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HeadPose {
    /// `head_pan`.
    pub pan_rad: f64,
    /// `head_tilt`.
    pub tilt_rad: f64,
}

impl HeadPose {
    /// This pose moved by `degrees` in `direction`.
    #[must_use]
    pub fn moved(self, direction: HeadDirection, degrees: f64) -> Self {
        let d = degrees.to_radians();
        match direction {
            HeadDirection::Up => Self { tilt_rad: self.tilt_rad - d, ..self },
            HeadDirection::Down => Self { tilt_rad: self.tilt_rad + d, ..self },
            HeadDirection::Left => Self { pan_rad: self.pan_rad + d, ..self },
            HeadDirection::Right => Self { pan_rad: self.pan_rad - d, ..self },
        }
    }
}

/// Head motion settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadConfig {
    /// Peak joint speed.
    pub max_speed_rad_s: f64,
    /// Shortest move.
    pub min_duration_s: f64,
    /// Sample period.
    pub sample_period_s: f64,
}

impl Default for HeadConfig {
    fn default() -> Self {
        Self { max_speed_rad_s: 1.0, min_duration_s: 0.3, sample_period_s: 0.02 }
    }
}

impl HeadConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// The first non-positive field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, value) in [
            ("max_speed_rad_s", self.max_speed_rad_s),
            ("min_duration_s", self.min_duration_s),
            ("sample_period_s", self.sample_period_s),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(ConfigError { field, value, reason: "must be positive" });
            }
        }
        Ok(())
    }
}

/// A minimum-jerk trajectory of `head_pan` and `head_tilt` from `current` to `target`.
///
/// # Errors
/// [`HeadError::BeyondLimit`] naming the joint when `target` is outside the URDF limits (nothing is clipped:
/// the operator asked for something the head cannot do); [`HeadError::NonFinite`] for NaN input.
pub fn plan_head(
    limits: &HeadLimits,
    current: &HeadPose,
    target: &HeadPose,
    cfg: &HeadConfig,
) -> Result<JointTrajectory, HeadError> {
    if !(current.pan_rad.is_finite() && current.tilt_rad.is_finite()) {
        return Err(HeadError::NonFinite { what: "current head pose" });
    }
    if !(target.pan_rad.is_finite() && target.tilt_rad.is_finite()) {
        return Err(HeadError::NonFinite { what: "head target" });
    }
    for (joint, l, v) in [(HEAD_PAN, limits.pan, target.pan_rad), (HEAD_TILT, limits.tilt, target.tilt_rad)] {
        if !l.contains(v, 0.0) {
            return Err(HeadError::BeyondLimit {
                joint: joint.to_owned(),
                requested_rad: v,
                lower_rad: l.lower_rad,
                upper_rad: l.upper_rad,
            });
        }
    }
    // The current pose may sit a hair outside the limits (sensor noise); the path starts from there anyway and
    // moves monotonically to the target, which is inside.
    let spread = (target.pan_rad - current.pan_rad).abs().max((target.tilt_rad - current.tilt_rad).abs());
    let duration = (1.875 * spread / cfg.max_speed_rad_s).max(cfg.min_duration_s);
    let n = intervals(duration, cfg.sample_period_s);
    let dt = duration / n as f64;
    let mut traj = JointTrajectory::new(vec![HEAD_PAN.to_owned(), HEAD_TILT.to_owned()]);
    traj.push_after(dt, vec![current.pan_rad, current.tilt_rad]);
    for k in 1..=n {
        let s = min_jerk(k as f64 / n as f64);
        traj.push_after(
            dt,
            vec![
                current.pan_rad + (target.pan_rad - current.pan_rad) * s,
                current.tilt_rad + (target.tilt_rad - current.tilt_rad) * s,
            ],
        );
    }
    traj.fill_velocities();
    Ok(traj)
}
