//! Gait parameters with units in their names, their defaults for HOAP-3 and their valid ranges.

use serde::{Deserialize, Serialize};

/// Tunable gait parameters. Every field is a ROS parameter of the node under the same name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitParams {
    /// Forward (or backward) advance of the body per step.
    pub step_length_m: f64,
    /// Largest step length a walk request may ask for.
    pub max_step_length_m: f64,
    /// Apex of the swing foot above the floor.
    pub step_height_m: f64,
    /// One step: single support followed by double support.
    pub step_period_s: f64,
    /// Fraction of the step period spent in double support.
    pub double_support_ratio: f64,
    /// Height of the CoM plane of the cart-table / LIPM model above the floor.
    pub com_height_m: f64,
    /// Waist joint (`base_link` origin) above the floor while walking; below the straight-leg
    /// height so that the knees stay bent, away from the IK singularity.
    pub pelvis_height_m: f64,
    /// Lateral distance between the sole centres while walking.
    pub foot_spacing_m: f64,
    /// Largest change of heading per step (hip-yaw limits); a turn by A takes ceil(A / cap) steps.
    pub max_turn_per_step_rad: f64,
    /// Largest turn one request may ask for.
    pub max_turn_rad: f64,
    /// Largest number of steps one walk request may ask for.
    pub max_steps: u32,
    /// ZMP preview horizon.
    pub preview_horizon_s: f64,
    /// Input weight R of the preview cost (Q_e = 1, Q_x = 0).
    pub preview_input_weight: f64,
    /// Rate of the planned samples, also the preview control period.
    pub sample_rate_hz: f64,
    /// Double support before the first step, while the CoM shifts over the first stance foot.
    pub start_double_support_s: f64,
    /// Double support after the last step, while the CoM settles between the feet.
    pub end_double_support_s: f64,
    /// Distance the ZMP must keep from the edge of the support polygon.
    pub zmp_margin_m: f64,
    /// Distance every joint must keep from its position limits.
    pub joint_limit_margin_rad: f64,
    /// Fraction of each joint's velocity limit a plan may use.
    pub velocity_limit_fraction: f64,
    /// CoM position relative to the waist joint in the pelvis frame (forward, left).
    pub com_offset_x_m: f64,
    pub com_offset_y_m: f64,
}

impl Default for GaitParams {
    fn default() -> Self {
        Self {
            step_length_m: 0.05,
            max_step_length_m: 0.08,
            step_height_m: 0.04,
            step_period_s: 0.6,
            double_support_ratio: 0.2,
            com_height_m: 0.26,
            pelvis_height_m: 0.265,
            foot_spacing_m: 0.11,
            max_turn_per_step_rad: 0.17,
            max_turn_rad: std::f64::consts::PI,
            max_steps: 40,
            preview_horizon_s: 1.0,
            preview_input_weight: 1e-6,
            sample_rate_hz: 200.0,
            start_double_support_s: 0.5,
            end_double_support_s: 0.8,
            zmp_margin_m: 0.01,
            joint_limit_margin_rad: 0.01,
            velocity_limit_fraction: 0.9,
            com_offset_x_m: -0.022,
            com_offset_y_m: 0.0,
        }
    }
}

/// A parameter outside its valid range, or two parameters that do not fit together.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter {name} = {value} is outside {min}..={max}")]
    OutOfRange { name: &'static str, value: f64, min: f64, max: f64 },
    #[error("parameter {name} = {value} must not exceed {limit_name} = {limit}")]
    Exceeds { name: &'static str, value: f64, limit_name: &'static str, limit: f64 },
    #[error("parameter {name} gives a phase of {samples} samples; at least {min_samples} needed")]
    TooFewSamples { name: &'static str, samples: usize, min_samples: usize },
    #[error("unknown parameter {name}")]
    Unknown { name: String },
}

/// Valid range of each parameter, by name: `(name, min, max)`.
pub const RANGES: &[(&str, f64, f64)] = &[
    ("step_length_m", 0.005, 0.10),
    ("max_step_length_m", 0.005, 0.10),
    ("step_height_m", 0.005, 0.08),
    ("step_period_s", 0.2, 3.0),
    ("double_support_ratio", 0.05, 0.6),
    ("com_height_m", 0.1, 0.4),
    ("pelvis_height_m", 0.22, 0.30),
    ("foot_spacing_m", 0.08, 0.16),
    ("max_turn_per_step_rad", 0.01, 0.35),
    ("max_turn_rad", 0.01, std::f64::consts::TAU),
    ("max_steps", 1.0, 500.0),
    ("preview_horizon_s", 0.3, 3.0),
    ("preview_input_weight", 1e-10, 1e-2),
    ("sample_rate_hz", 50.0, 1000.0),
    ("start_double_support_s", 0.1, 5.0),
    ("end_double_support_s", 0.1, 5.0),
    ("zmp_margin_m", 0.0, 0.03),
    ("joint_limit_margin_rad", 0.0, 0.2),
    ("velocity_limit_fraction", 0.05, 1.0),
    ("com_offset_x_m", -0.05, 0.05),
    ("com_offset_y_m", -0.05, 0.05),
];

impl GaitParams {
    /// Value of a parameter by name (the ROS parameter / RCP `QUERY PARAM` view).
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "step_length_m" => self.step_length_m,
            "max_step_length_m" => self.max_step_length_m,
            "step_height_m" => self.step_height_m,
            "step_period_s" => self.step_period_s,
            "double_support_ratio" => self.double_support_ratio,
            "com_height_m" => self.com_height_m,
            "pelvis_height_m" => self.pelvis_height_m,
            "foot_spacing_m" => self.foot_spacing_m,
            "max_turn_per_step_rad" => self.max_turn_per_step_rad,
            "max_turn_rad" => self.max_turn_rad,
            "max_steps" => f64::from(self.max_steps),
            "preview_horizon_s" => self.preview_horizon_s,
            "preview_input_weight" => self.preview_input_weight,
            "sample_rate_hz" => self.sample_rate_hz,
            "start_double_support_s" => self.start_double_support_s,
            "end_double_support_s" => self.end_double_support_s,
            "zmp_margin_m" => self.zmp_margin_m,
            "joint_limit_margin_rad" => self.joint_limit_margin_rad,
            "velocity_limit_fraction" => self.velocity_limit_fraction,
            "com_offset_x_m" => self.com_offset_x_m,
            "com_offset_y_m" => self.com_offset_y_m,
            _ => return None,
        })
    }

    /// A copy with one parameter changed, validated as a whole (the RCP `SET` path): on error
    /// `self` is unchanged.
    pub fn with(&self, name: &str, value: f64) -> Result<GaitParams, ParamError> {
        let mut p = self.clone();
        let slot = match name {
            "step_length_m" => &mut p.step_length_m,
            "max_step_length_m" => &mut p.max_step_length_m,
            "step_height_m" => &mut p.step_height_m,
            "step_period_s" => &mut p.step_period_s,
            "double_support_ratio" => &mut p.double_support_ratio,
            "com_height_m" => &mut p.com_height_m,
            "pelvis_height_m" => &mut p.pelvis_height_m,
            "foot_spacing_m" => &mut p.foot_spacing_m,
            "max_turn_per_step_rad" => &mut p.max_turn_per_step_rad,
            "max_turn_rad" => &mut p.max_turn_rad,
            "max_steps" => {
                if !(1.0..=500.0).contains(&value) || value.fract() != 0.0 {
                    return Err(ParamError::OutOfRange { name: "max_steps", value, min: 1.0, max: 500.0 });
                }
                p.max_steps = value as u32;
                p.validate()?;
                return Ok(p);
            }
            "preview_horizon_s" => &mut p.preview_horizon_s,
            "preview_input_weight" => &mut p.preview_input_weight,
            "sample_rate_hz" => &mut p.sample_rate_hz,
            "start_double_support_s" => &mut p.start_double_support_s,
            "end_double_support_s" => &mut p.end_double_support_s,
            "zmp_margin_m" => &mut p.zmp_margin_m,
            "joint_limit_margin_rad" => &mut p.joint_limit_margin_rad,
            "velocity_limit_fraction" => &mut p.velocity_limit_fraction,
            "com_offset_x_m" => &mut p.com_offset_x_m,
            "com_offset_y_m" => &mut p.com_offset_y_m,
            _ => return Err(ParamError::Unknown { name: name.to_string() }),
        };
        *slot = value;
        p.validate()?;
        Ok(p)
    }

    /// Check every range and the relations between parameters.
    pub fn validate(&self) -> Result<(), ParamError> {
        for &(name, min, max) in RANGES {
            let value = self.get(name).unwrap_or(f64::NAN);
            // NaN fails the range test, so a NaN parameter is rejected too.
            if !(value >= min && value <= max) {
                return Err(ParamError::OutOfRange { name, value, min, max });
            }
        }
        if self.step_length_m > self.max_step_length_m {
            return Err(ParamError::Exceeds {
                name: "step_length_m",
                value: self.step_length_m,
                limit_name: "max_step_length_m",
                limit: self.max_step_length_m,
            });
        }
        if self.com_height_m > self.pelvis_height_m + 0.2 {
            return Err(ParamError::Exceeds {
                name: "com_height_m",
                value: self.com_height_m,
                limit_name: "pelvis_height_m + 0.2",
                limit: self.pelvis_height_m + 0.2,
            });
        }
        for (name, samples, min_samples) in [
            ("double_support_ratio", self.double_support_samples(), 2),
            ("step_period_s", self.single_support_samples(), 10),
            ("start_double_support_s", self.start_samples(), 2),
            ("end_double_support_s", self.end_samples(), 2),
        ] {
            if samples < min_samples {
                return Err(ParamError::TooFewSamples { name, samples, min_samples });
            }
        }
        Ok(())
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.sample_rate_hz
    }

    fn samples(&self, seconds: f64) -> usize {
        (seconds * self.sample_rate_hz).round().max(0.0) as usize
    }

    /// Samples of single support per step.
    pub fn single_support_samples(&self) -> usize {
        self.samples(self.step_period_s * (1.0 - self.double_support_ratio))
    }

    /// Samples of double support per step.
    pub fn double_support_samples(&self) -> usize {
        self.samples(self.step_period_s * self.double_support_ratio)
    }

    pub fn start_samples(&self) -> usize {
        self.samples(self.start_double_support_s)
    }

    pub fn end_samples(&self) -> usize {
        self.samples(self.end_double_support_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_follow_the_reference() {
        let p = GaitParams::default();
        p.validate().expect("defaults valid");
        assert_eq!(p.step_length_m, 0.05);
        assert_eq!(p.step_height_m, 0.04);
        let single_s = p.step_period_s * (1.0 - p.double_support_ratio);
        assert!((0.3..=0.5).contains(&single_s), "single support {single_s} s");
    }

    #[test]
    fn every_range_has_a_getter() {
        let p = GaitParams::default();
        for (name, _, _) in RANGES {
            assert!(p.get(name).is_some(), "{name}");
            assert!(p.with(name, p.get(name).unwrap_or(0.0)).is_ok(), "{name}");
        }
    }

    #[test]
    fn out_of_range_values_are_rejected_by_name() {
        let p = GaitParams::default();
        assert!(matches!(
            p.with("step_height_m", 0.5),
            Err(ParamError::OutOfRange { name: "step_height_m", .. })
        ));
        assert!(matches!(p.with("com_height_m", f64::NAN), Err(ParamError::OutOfRange { name: "com_height_m", .. })));
        assert!(matches!(p.with("max_steps", 2.5), Err(ParamError::OutOfRange { name: "max_steps", .. })));
        assert!(matches!(p.with("step_length_m", 0.09), Err(ParamError::Exceeds { name: "step_length_m", .. })));
        assert!(matches!(p.with("no_such", 1.0), Err(ParamError::Unknown { .. })));
    }

    #[test]
    fn strict_yaml_rejects_unknown_fields() {
        let ok: GaitParams = serde_yaml::from_str("step_length_m: 0.04\n").expect("parses");
        assert_eq!(ok.step_length_m, 0.04);
        assert_eq!(ok.step_height_m, GaitParams::default().step_height_m);
        assert!(serde_yaml::from_str::<GaitParams>("step_lenght_m: 0.04\n").is_err());
    }
}
