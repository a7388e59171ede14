//! The arm planner node's ROS 2 parameters: the library's grasp and head configs (nested, so their fields become
//! dotted parameter names such as `grasp.clik.max_iterations`) plus how the node drives the simulator.
use rcp_common::params::{NodeParams, ParamError};
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::grasp::{GraspConfig, GraspType};
use crate::head::HeadConfig;

/// Parameters of `/arm_planner`. Motion settings apply to the next request; `urdf_path` at start only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmPlannerParams {
    /// Grasp types offered as strategies (`side`, `top`); with more than one, strategy names carry the type.
    pub grasp_types: Vec<GraspType>,
    /// Grasp and drop motions, and the CLIK solver.
    pub grasp: GraspConfig,
    /// Head motions.
    pub head: HeadConfig,
    /// A trajectory is stamped to start this long after it is sent (in wall time: scaled by the simulated clock's
    /// pace), so it arrives before it begins.
    pub trajectory_lead_s: f64,
    /// A motion is complete when every joint it drives is within this of its final position.
    pub completion_tolerance_rad: f64,
    /// A motion that has not reached its final posture this long after its planned end, in the robot's time and in
    /// wall time both, has failed.
    pub completion_timeout_s: f64,
    /// Action feedback rate.
    pub feedback_rate_hz: f64,
    /// On cancel, the joints are brought to rest at their current positions within this time.
    pub hold_time_s: f64,
    /// Use the simulator's ground truth (`/sim/object_poses`, `/sim/ground_truth`) to confirm grasps and
    /// releases and to log the achieved errors; without it the plan alone decides.
    pub use_sim_truth: bool,
    /// With `use_sim_truth`: a grasp counts when the object moved at least this fraction of the hand's motion
    /// after the gripper closed.
    pub truth_follow_fraction: f64,
    /// Corrections of the place point so that the object's base (not the hand) lands where asked.
    pub place_iterations: i64,
    /// URDF file; empty: the embedded config/hoap3.urdf.
    pub urdf_path: String,
}

impl Default for ArmPlannerParams {
    fn default() -> Self {
        Self {
            grasp_types: vec![GraspType::Side],
            grasp: GraspConfig::default(),
            head: HeadConfig::default(),
            trajectory_lead_s: 0.1,
            completion_tolerance_rad: 0.01,
            completion_timeout_s: 2.0,
            feedback_rate_hz: 10.0,
            hold_time_s: 0.1,
            use_sim_truth: true,
            truth_follow_fraction: 0.5,
            place_iterations: 3,
            urdf_path: String::new(),
        }
    }
}

fn config_error(prefix: &str, e: &ConfigError) -> ParamError {
    ParamError::Invalid { name: format!("{prefix}.{}", e.field), reason: format!("{} (got {})", e.reason, e.value) }
}

impl NodeParams for ArmPlannerParams {
    fn validate(&self) -> Result<(), ParamError> {
        if self.grasp_types.is_empty() {
            return Err(ParamError::Invalid { name: "grasp_types".into(), reason: "needs at least one grasp type".into() });
        }
        self.grasp.validate().map_err(|e| {
            // The solver's fields live one level deeper; name them where they are.
            const CLIK_FIELDS: [&str; 9] = [
                "position_gain_dt",
                "orientation_gain_dt",
                "position_tolerance_m",
                "orientation_tolerance_rad",
                "max_step_rad",
                "dls.singular_value_threshold",
                "dls.max_damping",
                "max_iterations",
                "limit_margin_rad",
            ];
            let prefix = if CLIK_FIELDS.contains(&e.field) {
                "grasp.clik"
            } else {
                "grasp"
            };
            config_error(prefix, &e)
        })?;
        self.head.validate().map_err(|e| config_error("head", &e))?;
        ParamError::check_range("trajectory_lead_s", self.trajectory_lead_s, 0.0, 2.0)?;
        ParamError::check_range("completion_tolerance_rad", self.completion_tolerance_rad, 1e-4, 0.5)?;
        ParamError::check_range("completion_timeout_s", self.completion_timeout_s, 0.1, 60.0)?;
        ParamError::check_range("feedback_rate_hz", self.feedback_rate_hz, 0.5, 100.0)?;
        ParamError::check_range("hold_time_s", self.hold_time_s, 0.01, 2.0)?;
        ParamError::check_range("truth_follow_fraction", self.truth_follow_fraction, 0.0, 1.0)?;
        ParamError::check_range("place_iterations", self.place_iterations as f64, 0.0, 10.0)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_common::params::{flatten, unflatten};
    use rcp_common::ros2_client::ParameterValue;

    #[test]
    fn every_field_is_a_ros_parameter_and_round_trips() {
        let p = ArmPlannerParams::default();
        p.validate().expect("defaults are valid");
        let flat = flatten(&p).expect("flattens");
        assert_eq!(flat.get("grasp_types"), Some(&ParameterValue::StringArray(vec!["side".into()])));
        assert_eq!(flat.get("grasp.clik.max_iterations"), Some(&ParameterValue::Integer(60)));
        assert_eq!(flat.get("grasp.clik.dls.max_damping"), Some(&ParameterValue::Double(2e-3)));
        assert_eq!(flat.get("head.max_speed_rad_s"), Some(&ParameterValue::Double(1.0)));
        assert!(matches!(flat.get("grasp.approach_axis_tool"), Some(ParameterValue::DoubleArray(v)) if v.len() == 3));
        assert_eq!(unflatten::<ArmPlannerParams>(&flat).expect("unflattens"), p);
    }

    #[test]
    fn bad_values_are_refused_naming_the_parameter() {
        let mut flat = flatten(&ArmPlannerParams::default()).expect("flattens");
        flat.insert("grasp.clik.position_gain_dt".into(), ParameterValue::Double(2.5));
        let e = unflatten::<ArmPlannerParams>(&flat).expect_err("unstable gain accepted");
        assert!(e.to_string().contains("grasp.clik.position_gain_dt"), "{e}");
        let mut flat = flatten(&ArmPlannerParams::default()).expect("flattens");
        flat.insert("grasp_types".into(), ParameterValue::StringArray(vec!["diagonal".into()]));
        assert!(unflatten::<ArmPlannerParams>(&flat).is_err());
        let mut flat = flatten(&ArmPlannerParams::default()).expect("flattens");
        flat.insert("head.min_duration_s".into(), ParameterValue::Double(0.0));
        let e = unflatten::<ArmPlannerParams>(&flat).expect_err("zero duration accepted");
        assert!(e.to_string().contains("head.min_duration_s"), "{e}");
    }
}
