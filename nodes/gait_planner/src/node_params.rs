//! The node's ROS 2 parameters: every gait parameter and every navigation parameter under its own
//! name (units in the names, as RCP `SET` sees them), plus how trajectories are streamed.
//!
//! The three groups are separate strict structs; this set joins them into one flat namespace by
//! hand, because serde's `flatten` cannot be combined with `deny_unknown_fields`.

use rcp_common::params::{NodeParams, ParamError};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{Map, Value};

use crate::goto::NavParams;
use crate::params::GaitParams;
use crate::plan::GaitPlanner;
use crate::request::RouteParams;

/// How plans go to the robot and how GOTO re-plans on the way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StreamParams {
    /// A trajectory sent while the robot moves starts this far ahead of the plan time it is sent
    /// at, so that it reaches the robot before its first point is due (a cancel's continuation,
    /// each chunk after the first).
    pub stream_lead_s: f64,
    /// Plans longer than this go out in chunks of about this length (0: each plan whole, the
    /// default: a 40-step walk is about 2.3 MB). A chunk is sent while the previous one still
    /// runs, in double support.
    pub trajectory_chunk_s: f64,
    /// Each chunk runs this much past the time the next one is due; longer than a step period,
    /// so that a double support falls inside it.
    pub chunk_overlap_s: f64,
    /// Time allowed for the robot to acknowledge a trajectory on `/joint_trajectory_status`.
    pub status_timeout_s: f64,
    /// After the planned end, the measured joints must come within this of the plan's last sample.
    pub settle_tolerance_rad: f64,
    /// ... within this much (robot clock) after the planned end.
    pub settle_timeout_s: f64,
    /// Joint states older than this (wall clock) mean the robot is not connected.
    pub joint_state_max_age_s: f64,
    /// GOTO walks are split into legs of at most this many steps; between legs the robot stands
    /// and the route is re-planned when the target has been seen somewhere else.
    pub goto_leg_steps: u32,
    /// A detection must differ from the position a route was planned for by this much to re-plan.
    pub goto_replan_threshold_m: f64,
    /// Routes to an object stop this much inside the approach range (never nearer than the
    /// object's radius plus `min_standoff_m`), so that odometry error keeps the robot in range.
    pub approach_margin_m: f64,
}

impl Default for StreamParams {
    fn default() -> Self {
        Self {
            stream_lead_s: 0.05,
            trajectory_chunk_s: 0.0,
            chunk_overlap_s: 1.0,
            status_timeout_s: 3.0,
            settle_tolerance_rad: 2e-3,
            settle_timeout_s: 2.0,
            joint_state_max_age_s: 1.0,
            goto_leg_steps: 10,
            goto_replan_threshold_m: 0.01,
            approach_margin_m: 0.03,
        }
    }
}

impl StreamParams {
    fn validate(&self) -> Result<(), ParamError> {
        ParamError::check_range("stream_lead_s", self.stream_lead_s, 0.01, 1.0)?;
        if self.trajectory_chunk_s != 0.0 {
            ParamError::check_range("trajectory_chunk_s", self.trajectory_chunk_s, 0.5, 600.0)?;
        }
        ParamError::check_range("chunk_overlap_s", self.chunk_overlap_s, 0.1, 10.0)?;
        ParamError::check_range("status_timeout_s", self.status_timeout_s, 0.1, 60.0)?;
        ParamError::check_range("settle_tolerance_rad", self.settle_tolerance_rad, 1e-5, 0.1)?;
        ParamError::check_range("settle_timeout_s", self.settle_timeout_s, 0.05, 60.0)?;
        ParamError::check_range("joint_state_max_age_s", self.joint_state_max_age_s, 0.01, 60.0)?;
        ParamError::check_range("goto_leg_steps", f64::from(self.goto_leg_steps), 1.0, 500.0)?;
        ParamError::check_range("goto_replan_threshold_m", self.goto_replan_threshold_m, 0.0, 1.0)?;
        ParamError::check_range("approach_margin_m", self.approach_margin_m, 0.0, 0.5)?;
        Ok(())
    }
}

/// Every parameter of `/gait_planner`, one flat namespace.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitNodeParams {
    pub gait: GaitParams,
    pub nav: NavParams,
    pub stream: StreamParams,
}

fn object_of<T: Serialize>(v: &T) -> Result<Map<String, Value>, serde_json::Error> {
    match serde_json::to_value(v)? {
        Value::Object(m) => Ok(m),
        _ => Err(serde_json::Error::custom("a parameter group must be a struct")),
    }
}

impl Serialize for GaitNodeParams {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::Error as _;
        let mut all = Map::new();
        for group in [object_of(&self.gait), object_of(&self.nav), object_of(&self.stream)] {
            all.extend(group.map_err(S::Error::custom)?);
        }
        Value::Object(all).serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for GaitNodeParams {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let all = Map::<String, Value>::deserialize(deserializer)?;
        let defaults = GaitNodeParams::default();
        let names = |v: Result<Map<String, Value>, serde_json::Error>| -> Result<Vec<String>, D::Error> {
            Ok(v.map_err(D::Error::custom)?.keys().cloned().collect())
        };
        let gait_names = names(object_of(&defaults.gait))?;
        let nav_names = names(object_of(&defaults.nav))?;
        let stream_names = names(object_of(&defaults.stream))?;
        let (mut gait, mut nav, mut stream) = (Map::new(), Map::new(), Map::new());
        for (k, v) in all {
            let group = if gait_names.contains(&k) {
                &mut gait
            } else if nav_names.contains(&k) {
                &mut nav
            } else if stream_names.contains(&k) {
                &mut stream
            } else {
                return Err(D::Error::custom(format!("unknown parameter {k:?}")));
            };
            group.insert(k, v);
        }
        Ok(GaitNodeParams {
            gait: serde_json::from_value(Value::Object(gait)).map_err(D::Error::custom)?,
            nav: serde_json::from_value(Value::Object(nav)).map_err(D::Error::custom)?,
            stream: serde_json::from_value(Value::Object(stream)).map_err(D::Error::custom)?,
        })
    }
}

impl GaitNodeParams {
    /// What checking and routing a request need of these parameters.
    pub fn route(&self) -> RouteParams<'_> {
        RouteParams {
            gait: &self.gait,
            nav: &self.nav,
            approach_margin_m: self.stream.approach_margin_m,
            goto_leg_steps: self.stream.goto_leg_steps,
        }
    }
}

impl NodeParams for GaitNodeParams {
    fn validate(&self) -> Result<(), ParamError> {
        let invalid = |name: &str, reason: String| ParamError::Invalid { name: name.to_owned(), reason };
        // Building the planner checks the gait parameters and that the preview gains exist for
        // them, so a value that would only fail at the next goal is refused when it is set.
        GaitPlanner::hoap3(self.gait.clone()).map_err(|e| invalid("gait", e.to_string()))?;
        self.nav.validate().map_err(|e| invalid("navigation", e.to_string()))?;
        self.stream.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_common::params::{flatten, ParamHandle};
    use rcp_common::ros2_client::ParameterValue;

    #[test]
    fn every_field_is_one_flat_parameter_and_round_trips() {
        let p = GaitNodeParams::default();
        let flat = flatten(&p).expect("flattens");
        assert_eq!(flat.get("step_length_m"), Some(&ParameterValue::Double(0.05)));
        assert_eq!(flat.get("max_steps"), Some(&ParameterValue::Integer(40)));
        assert_eq!(flat.get("approach_range_m"), Some(&ParameterValue::Double(0.15)));
        assert_eq!(flat.get("stream_lead_s"), Some(&ParameterValue::Double(0.05)));
        let fields = crate::params::RANGES.len() + 5 + 10;
        assert_eq!(flat.len(), fields, "{:?}", flat.keys().collect::<Vec<_>>());
        let back = rcp_common::params::unflatten::<GaitNodeParams>(&flat).expect("unflattens");
        assert_eq!(back, p);
    }

    #[test]
    fn unknown_names_and_bad_values_are_refused_with_the_reason() {
        let yaml = "step_length_m: 0.04\napproach_range_m: 0.2\n";
        let p: GaitNodeParams = serde_yaml::from_str(yaml).expect("parses");
        assert_eq!((p.gait.step_length_m, p.nav.approach_range_m), (0.04, 0.2));
        assert!(serde_yaml::from_str::<GaitNodeParams>("step_lenght_m: 0.04\n").is_err());

        let h = ParamHandle::new(GaitNodeParams::default()).expect("defaults valid");
        let e = h.check("step_length_m", &ParameterValue::Double(0.09)).expect_err("above max_step_length_m");
        assert!(e.to_string().contains("max_step_length_m"), "{e}");
        let e = h.check("approach_range_m", &ParameterValue::Double(-1.0)).expect_err("negative range");
        assert!(e.to_string().contains("approach_range_m"), "{e}");
        assert!(h.check("stream_lead_s", &ParameterValue::Double(5.0)).is_err());
        assert!(h.check("max_steps", &ParameterValue::Integer(0)).is_err());
        h.apply("step_height_m", &ParameterValue::Double(0.03)).expect("in range");
        assert_eq!(h.current().gait.step_height_m, 0.03);
    }
}
