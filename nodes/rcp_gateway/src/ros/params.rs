//! Parameter values between the gateway and the rcl_interfaces parameter services, and what a node's answer means
//! for the operator. Pure conversions.

use ros2_client::parameters::raw;
use ros2_client::ParameterValue as RosValue;

use crate::robot::{ParamKind, ParamTarget, ParamValue, RobotError};

/// The ROS value of a gateway value.
pub fn to_ros(value: &ParamValue) -> RosValue {
    match value {
        ParamValue::Float(v) => RosValue::Double(*v),
        ParamValue::Integer(v) => RosValue::Integer(*v),
        ParamValue::Bool(v) => RosValue::Boolean(*v),
        ParamValue::String(v) => RosValue::String(v.clone()),
    }
}

fn type_name(value: &RosValue) -> &'static str {
    match value {
        RosValue::NotSet => "nothing",
        RosValue::Boolean(_) => "a bool",
        RosValue::Integer(_) => "an integer",
        RosValue::Double(_) => "a double",
        RosValue::String(_) => "a string",
        RosValue::ByteArray(_) => "a byte array",
        RosValue::BooleanArray(_) => "a bool array",
        RosValue::IntegerArray(_) => "an integer array",
        RosValue::DoubleArray(_) => "a double array",
        RosValue::StringArray(_) => "a string array",
    }
}

/// A gateway value from what `get_parameters` answered. An undeclared parameter (NOT_SET) or an array, which RCP
/// has no syntax for, is the node refusing the name.
pub fn from_ros(target: &ParamTarget, value: RosValue) -> Result<ParamValue, RobotError> {
    let refused = |reason: String| RobotError::ParamRefused {
        node: target.node.clone(),
        parameter: target.parameter.clone(),
        reason,
    };
    Ok(match value {
        RosValue::Double(v) => ParamValue::Float(v),
        RosValue::Integer(v) => ParamValue::Integer(v),
        RosValue::Boolean(v) => ParamValue::Bool(v),
        RosValue::String(v) => ParamValue::String(v),
        RosValue::NotSet => return Err(refused("no such parameter is declared".into())),
        other => return Err(refused(format!("it holds {}, which RCP cannot carry", type_name(&other)))),
    })
}

/// The kind of a ROS value, when RCP has one.
pub fn kind_of(value: &RosValue) -> Option<ParamKind> {
    match value {
        RosValue::Double(_) => Some(ParamKind::Float),
        RosValue::Integer(_) => Some(ParamKind::Integer),
        RosValue::Boolean(_) => Some(ParamKind::Bool),
        RosValue::String(_) => Some(ParamKind::String),
        _ => None,
    }
}

/// The `get_parameters` answer for one name.
pub fn get_response(target: &ParamTarget, values: Vec<raw::ParameterValue>) -> Result<ParamValue, RobotError> {
    match values.into_iter().next() {
        Some(v) => from_ros(target, RosValue::from(v)),
        None => Err(RobotError::ParamRefused {
            node: target.node.clone(),
            parameter: target.parameter.clone(),
            reason: "the node answered without a value".into(),
        }),
    }
}

/// The `set_parameters` answer for one value. `current` is the node's value, read after a refusal, to tell a
/// wrong type (the name map disagrees with the node) from a refused value.
pub fn set_response(
    target: &ParamTarget,
    sent: &ParamValue,
    results: &[raw::SetParametersResult],
    current: Option<&RosValue>,
) -> Result<(), RobotError> {
    let Some(result) = results.first() else {
        return Err(RobotError::ParamRefused {
            node: target.node.clone(),
            parameter: target.parameter.clone(),
            reason: "the node answered without a result".into(),
        });
    };
    if result.successful {
        return Ok(());
    }
    if let Some(found) = current.and_then(kind_of) {
        if found != sent.kind() {
            return Err(RobotError::ParamType {
                node: target.node.clone(),
                parameter: target.parameter.clone(),
                expected: sent.kind(),
                found,
            });
        }
    }
    Err(RobotError::ParamRefused {
        node: target.node.clone(),
        parameter: target.parameter.clone(),
        reason: if result.reason.is_empty() { "refused without a reason".into() } else { result.reason.clone() },
    })
}

/// The request of `set_parameters` for one value.
pub fn set_request(target: &ParamTarget, value: &ParamValue) -> Vec<raw::Parameter> {
    vec![raw::Parameter::from(ros2_client::Parameter { name: target.parameter.clone(), value: to_ros(value) })]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target() -> ParamTarget {
        ParamTarget { node: "/joint_state_sim".into(), parameter: "camera_range_m".into() }
    }

    #[test]
    fn scalar_values_round_trip_through_the_wire_form() {
        for v in [ParamValue::Float(1.5), ParamValue::Integer(-3), ParamValue::Bool(true), ParamValue::String("x y".into())] {
            let wire = raw::ParameterValue::from(to_ros(&v));
            assert_eq!(get_response(&target(), vec![wire]).expect("scalar"), v);
        }
    }

    #[test]
    fn undeclared_and_array_parameters_are_refused_with_the_reason() {
        let e = get_response(&target(), vec![raw::ParameterValue::from(RosValue::NotSet)]).expect_err("not set");
        assert!(matches!(&e, RobotError::ParamRefused { node, reason, .. } if node == "/joint_state_sim" && reason.contains("declared")), "{e}");
        let e = from_ros(&target(), RosValue::DoubleArray(vec![1.0])).expect_err("array");
        assert!(e.to_string().contains("double array"), "{e}");
        assert!(get_response(&target(), vec![]).is_err());
    }

    #[test]
    fn a_refusal_is_a_type_error_when_the_node_holds_another_type() {
        let ok = raw::SetParametersResult { successful: true, reason: String::new() };
        assert_eq!(set_response(&target(), &ParamValue::Float(2.0), &[ok], None), Ok(()));
        let no = raw::SetParametersResult { successful: false, reason: "camera_range_m must be in [0.1, 100], got 500".into() };
        let e = set_response(&target(), &ParamValue::Float(500.0), std::slice::from_ref(&no), Some(&RosValue::Double(1.5)));
        assert_eq!(
            e,
            Err(RobotError::ParamRefused {
                node: "/joint_state_sim".into(),
                parameter: "camera_range_m".into(),
                reason: "camera_range_m must be in [0.1, 100], got 500".into()
            })
        );
        let e = set_response(&target(), &ParamValue::Float(5.0), std::slice::from_ref(&no), Some(&RosValue::Integer(320)));
        assert!(matches!(e, Err(RobotError::ParamType { expected: ParamKind::Float, found: ParamKind::Integer, .. })), "{e:?}");
        let e = set_response(&target(), &ParamValue::Float(5.0), &[], None);
        assert!(matches!(e, Err(RobotError::ParamRefused { .. })));
        let request = set_request(&target(), &ParamValue::Integer(7));
        assert_eq!(request[0].name, "camera_range_m");
        assert_eq!(request[0].value.ptype, raw::ParameterType::INTEGER);
        assert_eq!(request[0].value.int_value, 7);
    }
}
