//! The ROS 2 parameters of `/delay_relay` and how each one changes a direction's link settings.
//!
//! Per direction (`uplink_` / `downlink_` prefix):
//! - `*_delay_s` (double), `*_jitter_s` (double), `*_loss` (double, 0..=1),
//! - `*_bandwidth_bps` (integer, bytes per second, 0: unlimited),
//! - `*_outage_windows` (double array of triples `start_s, duration_s, period_s`, seconds since
//!   the relay started; `period_s` 0 means the window happens once).
//!
//! Pure functions, so the validator (which answers the caller) and the change action (which
//! applies the change) agree by construction.

use ros2_client::parameters::ParameterValue;

use crate::link::{LinkParams, OutageWindow, ParamError};

/// One direction of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Ground to robot.
    Uplink,
    /// Robot to ground.
    Downlink,
}

impl Direction {
    pub const BOTH: [Direction; 2] = [Direction::Uplink, Direction::Downlink];

    pub fn name(self) -> &'static str {
        match self {
            Direction::Uplink => "uplink",
            Direction::Downlink => "downlink",
        }
    }
}

/// Which field of the link settings a parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Field {
    Delay,
    Jitter,
    Loss,
    Bandwidth,
    Outages,
}

const FIELDS: [(&str, Field); 5] = [
    ("delay_s", Field::Delay),
    ("jitter_s", Field::Jitter),
    ("loss", Field::Loss),
    ("bandwidth_bps", Field::Bandwidth),
    ("outage_windows", Field::Outages),
];

/// A parameter change that is refused; its text reaches the caller of `set_parameters`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamChangeError {
    #[error("{name} is not a parameter of /delay_relay")]
    Unknown { name: String },
    #[error("{name} must be a {expected}")]
    WrongType { name: String, expected: &'static str },
    #[error("{name}: outage windows are triples (start_s, duration_s, period_s), got {len} numbers")]
    NotTriples { name: String, len: usize },
    #[error("{name}: {source}")]
    Invalid { name: String, source: ParamError },
}

/// Every parameter with its value for the given settings, to declare at node creation.
pub fn declarations(uplink: &LinkParams, downlink: &LinkParams) -> Vec<(String, ParameterValue)> {
    let mut out = Vec::new();
    for (d, p) in [(Direction::Uplink, uplink), (Direction::Downlink, downlink)] {
        for (suffix, field) in FIELDS {
            out.push((format!("{}_{suffix}", d.name()), value_of(p, field)));
        }
    }
    out
}

fn value_of(p: &LinkParams, field: Field) -> ParameterValue {
    match field {
        Field::Delay => ParameterValue::Double(p.delay_s),
        Field::Jitter => ParameterValue::Double(p.jitter_s),
        Field::Loss => ParameterValue::Double(p.loss),
        Field::Bandwidth => ParameterValue::Integer(i64::try_from(p.bandwidth_bps).unwrap_or(i64::MAX)),
        Field::Outages => ParameterValue::DoubleArray(
            p.outages.iter().flat_map(|w| [w.start_s, w.duration_s, w.period_s.unwrap_or(0.0)]).collect(),
        ),
    }
}

/// The direction `name` belongs to, and `current` with the change applied (validated).
pub fn apply(
    name: &str,
    value: &ParameterValue,
    uplink: &LinkParams,
    downlink: &LinkParams,
) -> Result<(Direction, LinkParams), ParamChangeError> {
    let unknown = || ParamChangeError::Unknown { name: name.to_owned() };
    let (direction, suffix) = Direction::BOTH
        .iter()
        .find_map(|d| name.strip_prefix(d.name()).and_then(|s| s.strip_prefix('_')).map(|s| (*d, s)))
        .ok_or_else(unknown)?;
    let field = FIELDS.iter().find(|(s, _)| *s == suffix).map(|(_, f)| *f).ok_or_else(unknown)?;
    let mut p = match direction {
        Direction::Uplink => uplink.clone(),
        Direction::Downlink => downlink.clone(),
    };
    let wrong = |expected| ParamChangeError::WrongType { name: name.to_owned(), expected };
    match (field, value) {
        (Field::Delay, v) => p.delay_s = number(v).ok_or_else(|| wrong("double"))?,
        (Field::Jitter, v) => p.jitter_s = number(v).ok_or_else(|| wrong("double"))?,
        (Field::Loss, v) => p.loss = number(v).ok_or_else(|| wrong("double"))?,
        (Field::Bandwidth, ParameterValue::Integer(i)) => {
            p.bandwidth_bps = u64::try_from(*i).map_err(|_| ParamChangeError::Invalid {
                name: name.to_owned(),
                source: ParamError::NotNonNegative { name: "bandwidth_bps", value: *i as f64 },
            })?;
        }
        (Field::Bandwidth, _) => return Err(wrong("integer")),
        (Field::Outages, ParameterValue::DoubleArray(v)) => {
            if v.len() % 3 != 0 {
                return Err(ParamChangeError::NotTriples { name: name.to_owned(), len: v.len() });
            }
            p.outages = v
                .chunks_exact(3)
                .map(|t| OutageWindow { start_s: t[0], duration_s: t[1], period_s: (t[2] != 0.0).then_some(t[2]) })
                .collect();
        }
        (Field::Outages, _) => return Err(wrong("double array")),
    }
    p.validate().map_err(|source| ParamChangeError::Invalid { name: name.to_owned(), source })?;
    Ok((direction, p))
}

/// A value of a params file (`delay_relay: {ros__parameters: {uplink_delay_s: 3.0}}`) as a ROS 2
/// parameter value: numbers stay integers when written as integers, lists of numbers become
/// double arrays.
pub fn from_json(value: &serde_json::Value) -> Option<ParameterValue> {
    use serde_json::Value;
    match value {
        Value::Bool(b) => Some(ParameterValue::Boolean(*b)),
        Value::Number(n) => n.as_i64().map(ParameterValue::Integer).or_else(|| n.as_f64().map(ParameterValue::Double)),
        Value::String(s) => Some(ParameterValue::String(s.clone())),
        Value::Array(a) => a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>().map(ParameterValue::DoubleArray),
        Value::Null | Value::Object(_) => None,
    }
}

/// Applies every parameter of a params-file section to both directions; the first bad one is the error.
pub fn overlay(
    section: &serde_json::Map<String, serde_json::Value>,
    uplink: &mut LinkParams,
    downlink: &mut LinkParams,
) -> Result<(), ParamChangeError> {
    for (name, value) in section {
        if name == "use_sim_time" {
            // The link runs on wall time: a light-time delay is physical, not simulated.
            continue;
        }
        let v = from_json(value).ok_or_else(|| ParamChangeError::WrongType { name: name.clone(), expected: "number or list of numbers" })?;
        let (direction, p) = apply(name, &v, uplink, downlink)?;
        match direction {
            Direction::Uplink => *uplink = p,
            Direction::Downlink => *downlink = p,
        }
    }
    Ok(())
}

/// A double, or an integer written without a decimal point (`ros2 param set ... 3`).
fn number(v: &ParameterValue) -> Option<f64> {
    match v {
        ParameterValue::Double(d) => Some(*d),
        ParameterValue::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_declared_parameter_applies_back_unchanged() {
        let up = LinkParams {
            delay_s: 2.5,
            bandwidth_bps: 1000,
            outages: vec![OutageWindow { start_s: 1.0, duration_s: 2.0, period_s: Some(10.0) }],
            ..Default::default()
        };
        let down = LinkParams { loss: 0.1, jitter_s: 0.01, ..Default::default() };
        let decl = declarations(&up, &down);
        assert_eq!(decl.len(), 10);
        for (name, value) in &decl {
            let (d, p) = apply(name, value, &up, &down).expect("declared value applies");
            assert_eq!(&p, if d == Direction::Uplink { &up } else { &down }, "{name}");
        }
    }

    #[test]
    fn params_file_section_overlays_both_directions() {
        let section: serde_json::Map<String, serde_json::Value> = serde_json::from_str(
            r#"{"use_sim_time": false, "uplink_delay_s": 3, "downlink_loss": 0.25, "downlink_outage_windows": [10, 5, 0]}"#,
        )
        .expect("json");
        let (mut up, mut down) = (LinkParams::default(), LinkParams::default());
        overlay(&section, &mut up, &mut down).expect("valid section");
        assert_eq!((up.delay_s, down.loss), (3.0, 0.25));
        assert_eq!(down.outages, vec![OutageWindow { start_s: 10.0, duration_s: 5.0, period_s: None }]);
        let bad: serde_json::Map<String, serde_json::Value> = serde_json::from_str(r#"{"uplink_delay": 3}"#).expect("json");
        assert!(matches!(overlay(&bad, &mut up, &mut down), Err(ParamChangeError::Unknown { .. })));
    }

    #[test]
    fn changes_and_refusals() {
        let base = LinkParams::default();
        let (d, p) = apply("downlink_delay_s", &ParameterValue::Double(600.0), &base, &base).expect("ok");
        assert_eq!((d, p.delay_s), (Direction::Downlink, 600.0));
        let (_, p) = apply("uplink_delay_s", &ParameterValue::Integer(3), &base, &base).expect("integer accepted");
        assert_eq!(p.delay_s, 3.0);
        let w = ParameterValue::DoubleArray(vec![5.0, 1.0, 0.0]);
        let (_, p) = apply("uplink_outage_windows", &w, &base, &base).expect("ok");
        assert_eq!(p.outages, vec![OutageWindow { start_s: 5.0, duration_s: 1.0, period_s: None }]);
        let err = |n: &str, v: ParameterValue| apply(n, &v, &base, &base).expect_err("refused");
        assert!(matches!(err("uplink_loss", ParameterValue::Double(1.5)), ParamChangeError::Invalid { .. }));
        assert!(matches!(err("uplink_delay_s", ParameterValue::String("x".into())), ParamChangeError::WrongType { .. }));
        assert!(matches!(err("sideways_delay_s", ParameterValue::Double(1.0)), ParamChangeError::Unknown { .. }));
        assert!(matches!(err("uplink_speed", ParameterValue::Double(1.0)), ParamChangeError::Unknown { .. }));
        assert!(matches!(err("uplink_bandwidth_bps", ParameterValue::Integer(-1)), ParamChangeError::Invalid { .. }));
        assert!(matches!(
            err("downlink_outage_windows", ParameterValue::DoubleArray(vec![1.0, 2.0])),
            ParamChangeError::NotTriples { len: 2, .. }
        ));
    }
}
