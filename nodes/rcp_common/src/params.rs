//! Node parameters: a typed struct per node, overridden from the node's section of a ROS 2 params-style YAML
//! file, declared as real ROS 2 parameters (get/set/list/describe over the parameter services) and kept in sync
//! with the struct when a ROS tool changes one.
//!
//! The struct is the single source of truth for names, types and defaults: its fields (nested structs become
//! dotted names, as in ROS) are flattened into ROS parameters, and every change is validated by rebuilding the
//! whole struct, so a value of the wrong type or out of range is refused with a reason the caller sees.

use std::collections::BTreeMap;
use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use ros2_client::ParameterValue;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};
use tokio::sync::watch;

/// A node's parameter set. Field names carry units (`step_length_m`); `#[serde(deny_unknown_fields)]` on the
/// struct makes an unknown key in a params file an error.
pub trait NodeParams: Serialize + DeserializeOwned + Default + Clone + Debug + Send + Sync + 'static {
    /// Ranges and cross-field rules that the types alone do not express.
    fn validate(&self) -> Result<(), ParamError> {
        Ok(())
    }
}

/// Why a parameter set or a single parameter was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter {name}: {reason}")]
    Invalid { name: String, reason: String },
    #[error("parameter {name} must be in [{min}, {max}], got {value}")]
    OutOfRange { name: String, value: f64, min: f64, max: f64 },
    #[error("parameters do not fit the node's parameter set: {reason}")]
    Shape { reason: String },
    #[error("parameter {name} has a value ROS 2 cannot hold: {reason}")]
    Unsupported { name: String, reason: String },
    #[error("no parameter named {name}")]
    Unknown { name: String },
}

impl ParamError {
    /// Checks `min <= value <= max` for the parameter `name`.
    pub fn check_range(name: &str, value: f64, min: f64, max: f64) -> Result<(), ParamError> {
        if value.is_finite() && value >= min && value <= max {
            Ok(())
        } else {
            Err(ParamError::OutOfRange { name: name.to_owned(), value, min, max })
        }
    }
}

/// The built-in parameter every ROS 2 node has; ros2-client declares it itself.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// A parsed ROS 2 params file (`<node>: {ros__parameters: {...}}`, with `/**` for every node).
#[derive(Debug, Clone, Default)]
pub struct ParamsFile {
    path: PathBuf,
    sections: BTreeMap<String, Map<String, Value>>,
}

impl ParamsFile {
    pub fn load(path: &Path) -> Result<Self, crate::CommonError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| crate::CommonError::Read { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    /// Parses params-file text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, crate::CommonError> {
        let err = |reason: String| crate::CommonError::Config { path: path.to_owned(), reason };
        let doc: Value = serde_yaml::from_str(text).map_err(|e| err(e.to_string()))?;
        let mut sections = BTreeMap::new();
        let Value::Object(top) = doc else {
            return Err(err("expected a mapping of node names to {ros__parameters: ...}".into()));
        };
        for (node, body) in top {
            let Value::Object(mut body) = body else {
                return Err(err(format!("section {node:?} is not a mapping")));
            };
            let params = body.remove("ros__parameters").unwrap_or(Value::Object(Map::new()));
            if let Some(extra) = body.keys().next() {
                return Err(err(format!("section {node:?}: unknown key {extra:?} (expected ros__parameters)")));
            }
            let Value::Object(params) = params else {
                return Err(err(format!("section {node:?}: ros__parameters is not a mapping")));
            };
            sections.insert(node.trim_start_matches('/').to_owned(), expand_dotted(params));
        }
        Ok(Self { path: path.to_owned(), sections })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The parameters for `node` (its base name): the `/**` section overlaid by the node's own.
    pub fn section(&self, node: &str) -> Map<String, Value> {
        let mut merged = self.sections.get("**").cloned().unwrap_or_default();
        if let Some(own) = self.sections.get(node.trim_start_matches('/')) {
            deep_merge(&mut merged, own);
        }
        merged
    }

    /// Builds the node's parameter struct: defaults, then this file's values. Unknown keys are errors.
    pub fn resolve<P: NodeParams>(&self, node: &str) -> Result<(P, bool), crate::CommonError> {
        let mut section = self.section(node);
        let use_sim_time = match section.remove(USE_SIM_TIME) {
            None => false,
            Some(Value::Bool(b)) => b,
            Some(other) => {
                return Err(crate::CommonError::Config {
                    path: self.path.clone(),
                    reason: format!("{node}: use_sim_time must be a boolean, got {other}"),
                })
            }
        };
        let params = overlay::<P>(&section).map_err(|e| crate::CommonError::Config {
            path: self.path.clone(),
            reason: format!("{node}: {e}"),
        })?;
        Ok((params, use_sim_time))
    }
}

/// Defaults of `P` overlaid with `values` (nested mappings), then validated.
pub fn overlay<P: NodeParams>(values: &Map<String, Value>) -> Result<P, ParamError> {
    let mut base = match serde_json::to_value(P::default()) {
        Ok(Value::Object(m)) => m,
        Ok(_) => return Err(ParamError::Shape { reason: "a parameter set must be a struct".into() }),
        Err(e) => return Err(ParamError::Shape { reason: e.to_string() }),
    };
    deep_merge(&mut base, values);
    let p: P = serde_json::from_value(Value::Object(base)).map_err(|e| ParamError::Shape { reason: e.to_string() })?;
    p.validate()?;
    Ok(p)
}

/// `a.b: 1` in a params file means the same as `a: {b: 1}`.
fn expand_dotted(map: Map<String, Value>) -> Map<String, Value> {
    let mut out = Map::new();
    for (k, v) in map {
        let v = match v {
            Value::Object(inner) => Value::Object(expand_dotted(inner)),
            other => other,
        };
        let mut parts: Vec<&str> = k.split('.').collect();
        let last = parts.pop().unwrap_or_default().to_owned();
        let mut cursor = &mut out;
        for p in parts {
            let entry = cursor.entry(p.to_owned()).or_insert_with(|| Value::Object(Map::new()));
            if !entry.is_object() {
                *entry = Value::Object(Map::new());
            }
            cursor = match entry {
                Value::Object(m) => m,
                _ => unreachable!("just made an object"),
            };
        }
        match (cursor.get_mut(&last), v) {
            (Some(Value::Object(existing)), Value::Object(new)) => deep_merge(existing, &new),
            (_, v) => {
                cursor.insert(last, v);
            }
        }
    }
    out
}

fn deep_merge(base: &mut Map<String, Value>, over: &Map<String, Value>) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(Value::Object(b)), Value::Object(o)) => deep_merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Flattens a parameter struct into ROS 2 parameters (dotted names for nested structs).
pub fn flatten<P: Serialize>(params: &P) -> Result<BTreeMap<String, ParameterValue>, ParamError> {
    let value = serde_json::to_value(params).map_err(|e| ParamError::Shape { reason: e.to_string() })?;
    let Value::Object(map) = value else {
        return Err(ParamError::Shape { reason: "a parameter set must be a struct".into() });
    };
    let mut out = BTreeMap::new();
    flatten_into("", &map, &mut out)?;
    Ok(out)
}

fn flatten_into(prefix: &str, map: &Map<String, Value>, out: &mut BTreeMap<String, ParameterValue>) -> Result<(), ParamError> {
    for (k, v) in map {
        let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            Value::Object(inner) => flatten_into(&name, inner, out)?,
            other => {
                let pv = to_parameter(&name, other)?;
                out.insert(name, pv);
            }
        }
    }
    Ok(())
}

fn to_parameter(name: &str, v: &Value) -> Result<ParameterValue, ParamError> {
    let unsupported = |reason: &str| ParamError::Unsupported { name: name.to_owned(), reason: reason.to_owned() };
    Ok(match v {
        Value::Null => ParameterValue::NotSet,
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_f64() => ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN)),
        Value::Number(n) => ParameterValue::Integer(n.as_i64().ok_or_else(|| unsupported("integer beyond i64"))?),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Array(items) if items.is_empty() => ParameterValue::StringArray(vec![]),
        Value::Array(items) => {
            if items.iter().all(Value::is_boolean) {
                ParameterValue::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
            } else if items.iter().all(|i| i.is_i64()) {
                ParameterValue::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
            } else if items.iter().all(Value::is_number) {
                ParameterValue::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
            } else if items.iter().all(Value::is_string) {
                ParameterValue::StringArray(items.iter().filter_map(|s| s.as_str().map(str::to_owned)).collect())
            } else {
                return Err(unsupported("arrays must hold one scalar type"));
            }
        }
        Value::Object(_) => return Err(unsupported("nested value where a scalar was expected")),
    })
}

/// A ROS 2 parameter value as JSON, for rebuilding the struct.
pub fn parameter_to_json(v: &ParameterValue) -> Value {
    match v {
        ParameterValue::NotSet => Value::Null,
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::from(*i),
        ParameterValue::Double(d) => Value::from(*d),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::ByteArray(b) => Value::from(b.clone()),
        ParameterValue::BooleanArray(b) => Value::from(b.clone()),
        ParameterValue::IntegerArray(i) => Value::from(i.clone()),
        ParameterValue::DoubleArray(d) => Value::from(d.clone()),
        ParameterValue::StringArray(s) => Value::from(s.clone()),
    }
}

/// Rebuilds the struct from flattened parameters.
pub fn unflatten<P: NodeParams>(flat: &BTreeMap<String, ParameterValue>) -> Result<P, ParamError> {
    let mut root = Map::new();
    for (name, v) in flat {
        let mut parts: Vec<&str> = name.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        let mut cursor = &mut root;
        for p in parts {
            let entry = cursor.entry(p.to_owned()).or_insert_with(|| Value::Object(Map::new()));
            cursor = match entry {
                Value::Object(m) => m,
                _ => return Err(ParamError::Shape { reason: format!("{name} collides with a scalar") }),
            };
        }
        cursor.insert(last.to_owned(), parameter_to_json(v));
    }
    overlay::<P>(&root)
}

/// The live parameter set of a node: the current struct, and a way to be told of changes.
#[derive(Debug, Clone)]
pub struct ParamHandle<P: NodeParams> {
    state: Arc<ParamState<P>>,
}

#[derive(Debug)]
struct ParamState<P: NodeParams> {
    flat: Mutex<BTreeMap<String, ParameterValue>>,
    tx: watch::Sender<P>,
}

impl<P: NodeParams> ParamHandle<P> {
    /// A handle holding `initial`, not yet bound to a node.
    pub fn new(initial: P) -> Result<Self, ParamError> {
        initial.validate()?;
        let flat = flatten(&initial)?;
        let (tx, _) = watch::channel(initial);
        Ok(Self { state: Arc::new(ParamState { flat: Mutex::new(flat), tx }) })
    }

    /// The current parameter set.
    pub fn current(&self) -> P {
        self.state.tx.borrow().clone()
    }

    /// A receiver that sees every accepted change.
    pub fn subscribe(&self) -> watch::Receiver<P> {
        self.state.tx.subscribe()
    }

    /// The flattened ROS 2 parameters, as declared on the node.
    pub fn declared(&self) -> BTreeMap<String, ParameterValue> {
        self.lock_flat().clone()
    }

    /// The struct that would result from setting `name` to `value`, without applying it.
    pub fn check(&self, name: &str, value: &ParameterValue) -> Result<P, ParamError> {
        let mut flat = self.lock_flat().clone();
        match flat.get_mut(name) {
            Some(slot) => *slot = value.clone(),
            None => return Err(ParamError::Unknown { name: name.to_owned() }),
        }
        unflatten::<P>(&flat).map_err(|e| match e {
            ParamError::Shape { reason } => ParamError::Invalid { name: name.to_owned(), reason },
            other => other,
        })
    }

    /// Applies a change that [`ParamHandle::check`] accepted (the node calls this from its set action).
    pub fn apply(&self, name: &str, value: &ParameterValue) -> Result<(), ParamError> {
        let next = self.check(name, value)?;
        self.lock_flat().insert(name.to_owned(), value.clone());
        self.state.tx.send_replace(next);
        Ok(())
    }

    fn lock_flat(&self) -> std::sync::MutexGuard<'_, BTreeMap<String, ParameterValue>> {
        // A poisoned lock only means another thread panicked mid-update of a plain map; the map is still whole.
        self.state.flat.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The parameter set as a ROS 2 params file section (what `--print-params` shows).
pub fn to_params_yaml<P: Serialize>(node: &str, params: &P) -> String {
    let mut section = Map::new();
    section.insert("ros__parameters".into(), serde_json::to_value(params).unwrap_or(Value::Null));
    let mut top = Map::new();
    top.insert(node.to_owned(), Value::Object(section));
    serde_yaml::to_string(&Value::Object(top)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Gait {
        step_length_m: f64,
        max_steps: i64,
        name: String,
        limits: Limits,
    }
    #[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Limits {
        margin_rad: f64,
        joints: Vec<String>,
    }
    impl Default for Gait {
        fn default() -> Self {
            Self { step_length_m: 0.05, max_steps: 50, name: "g".into(), limits: Limits::default() }
        }
    }
    impl Default for Limits {
        fn default() -> Self {
            Self { margin_rad: 0.01, joints: vec!["a".into()] }
        }
    }
    impl NodeParams for Gait {
        fn validate(&self) -> Result<(), ParamError> {
            ParamError::check_range("step_length_m", self.step_length_m, 0.0, 0.1)
        }
    }

    const FILE: &str = "
/**:
  ros__parameters:
    use_sim_time: true
/gait_planner:
  ros__parameters:
    step_length_m: 0.04
    limits.margin_rad: 0.02
other:
  ros__parameters:
    step_length_m: 0.09
";

    #[test]
    fn file_section_overrides_defaults_and_wildcard_applies() {
        let f = ParamsFile::parse(FILE, Path::new("t.yaml")).expect("parses");
        let (p, sim) = f.resolve::<Gait>("gait_planner").expect("resolves");
        assert!(sim);
        assert_eq!(p.step_length_m, 0.04);
        assert_eq!(p.limits.margin_rad, 0.02);
        assert_eq!(p.max_steps, 50);
        let (q, _) = f.resolve::<Gait>("other").expect("resolves");
        assert_eq!(q.step_length_m, 0.09);
    }

    #[test]
    fn unknown_keys_and_bad_types_name_the_file_and_problem() {
        let bad = "gait_planner:\n  ros__parameters:\n    step_lenght_m: 0.04\n";
        let e = ParamsFile::parse(bad, Path::new("p.yaml")).expect("parses").resolve::<Gait>("gait_planner");
        let msg = e.expect_err("unknown key accepted").to_string();
        assert!(msg.contains("p.yaml") && msg.contains("step_lenght_m"), "{msg}");
        let bad = "gait_planner:\n  ros__parameters:\n    max_steps: many\n";
        let e = ParamsFile::parse(bad, Path::new("p.yaml")).expect("parses").resolve::<Gait>("gait_planner");
        assert!(e.is_err());
        let bad = "gait_planner:\n  params: {}\n";
        assert!(ParamsFile::parse(bad, Path::new("p.yaml")).is_err());
        let bad = "gait_planner:\n  ros__parameters:\n    step_length_m: 0.5\n";
        let e = ParamsFile::parse(bad, Path::new("p.yaml")).expect("parses").resolve::<Gait>("gait_planner");
        assert!(e.expect_err("out of range accepted").to_string().contains("[0, 0.1]"));
    }

    #[test]
    fn flatten_and_unflatten_round_trip() {
        let g = Gait::default();
        let flat = flatten(&g).expect("flattens");
        assert_eq!(flat.get("step_length_m"), Some(&ParameterValue::Double(0.05)));
        assert_eq!(flat.get("max_steps"), Some(&ParameterValue::Integer(50)));
        assert_eq!(flat.get("limits.joints"), Some(&ParameterValue::StringArray(vec!["a".into()])));
        assert_eq!(unflatten::<Gait>(&flat).expect("unflattens"), g);
    }

    #[test]
    fn handle_checks_and_applies_changes() {
        let h = ParamHandle::new(Gait::default()).expect("valid");
        let mut rx = h.subscribe();
        assert!(h.check("step_length_m", &ParameterValue::Double(0.5)).is_err());
        assert!(h.check("step_length_m", &ParameterValue::String("x".into())).is_err());
        assert!(matches!(h.check("nope", &ParameterValue::Double(0.1)), Err(ParamError::Unknown { .. })));
        h.apply("step_length_m", &ParameterValue::Double(0.03)).expect("in range");
        assert!(rx.has_changed().unwrap_or(false));
        assert_eq!(rx.borrow_and_update().step_length_m, 0.03);
        assert_eq!(h.current().step_length_m, 0.03);
    }
}
