//! Every message type against its definition: CDR round trips, field order, type names,
//! constants, schema texts, and a byte-exact CDR layout worked out by hand.

use std::collections::BTreeSet;

use rcp_msgs::cdr;
use rcp_msgs::geometry_msgs::Quaternion;
use rcp_msgs::rcl_interfaces::Log;
use rcp_msgs::rcp::{self, RcpLine, TrajectoryStatus};
use rcp_msgs::sample::{sample, serde_fields};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::std_msgs::{Empty, Header};
use rcp_msgs::{action_msgs::GoalStatus, builtin_interfaces::Time};
use rcp_msgs::{definition, fields, known_types, schema_text, RosAction, RosMessage, RosService, SchemaError};

/// Runs `check::<T>()` for every message type and returns the type names checked.
macro_rules! all_types {
    ($($ty:ty),* $(,)?) => {
        fn for_all(check: &mut dyn FnMut(&'static str, &mut dyn FnMut() -> Result<(), String>)) {
            $( check(<$ty as RosMessage>::TYPE_NAME, &mut || check_type::<$ty>()); )*
        }
    };
}
rcp_msgs::for_each_message_type!(all_types);

/// A `.msg` field type as the serde data model can show it: bounds dropped (CDR does not carry
/// them), `byte` as `uint8`, every nested message as `struct`.
fn serde_shape(field_type: &str) -> String {
    let (base, array) = match field_type.find('[') {
        Some(i) => (&field_type[..i], &field_type[i..]),
        None => (field_type, ""),
    };
    let array = if array.starts_with("[<=") { "[]" } else { array };
    let base = base.split("<=").next().unwrap_or(base);
    let primitives = [
        "bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32", "float64",
        "string",
    ];
    let base = match base {
        "byte" | "char" => "uint8",
        b if primitives.contains(&b) => b,
        _ => "struct",
    };
    format!("{base}{array}")
}

fn check_type<T: RosMessage>() -> Result<(), String> {
    let name = T::TYPE_NAME;
    let a: T = sample(1).map_err(|e| format!("{name}: {e}"))?;
    let b: T = sample(2).map_err(|e| format!("{name}: {e}"))?;
    // Only a type without data (std_msgs/Empty) has a single value.
    if std::mem::size_of::<T>() > 0 && (a == b || a == T::default()) {
        return Err(format!("{name}: samples are not distinct"));
    }
    for value in [a, b, T::default()] {
        let bytes = cdr::to_bytes(&value).map_err(|e| format!("{name}: {e}"))?;
        let back: T = cdr::from_bytes(&bytes).map_err(|e| format!("{name}: {e}"))?;
        if back != value {
            return Err(format!("{name}: CDR round trip changed {value:?} into {back:?}"));
        }
    }

    let text = definition(name).ok_or_else(|| format!("{name}: no definition"))?;
    let msg_fields: Vec<(&str, String)> = fields(name, text)
        .map_err(|e| e.to_string())?
        .iter()
        .map(|f| (f.name, serde_shape(f.field_type)))
        .collect();
    let rust_fields = serde_fields::<T>().map_err(|e| format!("{name}: {e}"))?;
    // An empty ROS structure is sent as one placeholder byte, which the Rust type writes itself.
    let expected = if msg_fields.is_empty() {
        vec![("structure_needs_at_least_one_member", "uint8".to_owned())]
    } else {
        msg_fields
    };
    if rust_fields != expected {
        return Err(format!("{name}: Rust fields {rust_fields:?} differ from the definition's {expected:?}"));
    }
    schema_text(name).map_err(|e| format!("{name}: {e}"))?;
    Ok(())
}

#[test]
fn every_type_round_trips_and_mirrors_its_definition() {
    let mut failures = Vec::new();
    let mut count = 0;
    for_all(&mut |_, check| {
        count += 1;
        if let Err(e) = check() {
            failures.push(e);
        }
    });
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(count > 50, "only {count} types checked");
}

#[test]
fn every_definition_has_a_rust_type_and_back() {
    let mut rust: BTreeSet<&str> = BTreeSet::new();
    for_all(&mut |name, _| {
        assert!(rust.insert(name), "{name} listed twice");
    });
    let defined: BTreeSet<&str> = known_types().collect();
    assert_eq!(rust, defined);
}

#[test]
fn every_known_type_has_a_schema() {
    for name in known_types() {
        let schema = schema_text(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(schema.starts_with(definition(name).unwrap_or_default()));
    }
}

#[test]
fn action_and_service_parts_carry_their_names() {
    fn check_action<A: RosAction>() {
        assert_eq!(A::Goal::TYPE_NAME, format!("{}_Goal", A::TYPE_NAME));
        assert_eq!(A::Result::TYPE_NAME, format!("{}_Result", A::TYPE_NAME));
        assert_eq!(A::Feedback::TYPE_NAME, format!("{}_Feedback", A::TYPE_NAME));
        let ros_name = rcp_msgs::ros::action_type_name::<A>();
        assert_eq!(format!("{}/action/{}", ros_name.package_name(), ros_name.type_name()), A::TYPE_NAME);
    }
    check_action::<rcp::WalkAction>();
    check_action::<rcp::TurnAction>();
    check_action::<rcp::GoToAction>();
    check_action::<rcp::GrabAction>();
    check_action::<rcp::DropAction>();
    check_action::<rcp::MoveHeadAction>();
    type S = rcp::ListGrabStrategiesService;
    assert_eq!(<S as RosService>::Request::TYPE_NAME, format!("{}_Request", S::TYPE_NAME));
    assert_eq!(<S as RosService>::Response::TYPE_NAME, format!("{}_Response", S::TYPE_NAME));
    let topic_type = rcp_msgs::ros::message_type_name::<JointState>();
    assert_eq!(topic_type.dds_msg_type(), "sensor_msgs::msg::dds_::JointState_");
}

/// `NAME=VALUE` constants of a definition, as (name, value) text.
fn constants(type_name: &str) -> Vec<(String, String)> {
    let text = definition(type_name).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let l = l.split('#').next()?.trim();
            let (_ty, rest) = l.split_once(char::is_whitespace)?;
            let (name, value) = rest.split_once('=')?;
            Some((name.trim().to_owned(), value.trim().to_owned()))
        })
        .collect()
}

#[test]
fn rust_constants_equal_the_definitions() {
    let pairs = |v: &[(&str, i64)]| v.iter().map(|(n, x)| (n.to_string(), x.to_string())).collect::<Vec<_>>();
    assert_eq!(
        constants(RcpLine::TYPE_NAME),
        pairs(&[("DIRECTION_IN", RcpLine::DIRECTION_IN.into()), ("DIRECTION_OUT", RcpLine::DIRECTION_OUT.into())])
    );
    assert_eq!(
        constants(TrajectoryStatus::TYPE_NAME),
        pairs(&[
            ("ACCEPTED", TrajectoryStatus::ACCEPTED.into()),
            ("REJECTED", TrajectoryStatus::REJECTED.into()),
            ("EXECUTING", TrajectoryStatus::EXECUTING.into()),
            ("SUCCEEDED", TrajectoryStatus::SUCCEEDED.into()),
            ("PREEMPTED", TrajectoryStatus::PREEMPTED.into()),
            ("ABORTED", TrajectoryStatus::ABORTED.into()),
        ])
    );
    assert_eq!(
        constants(GoalStatus::TYPE_NAME),
        pairs(&[
            ("STATUS_UNKNOWN", GoalStatus::STATUS_UNKNOWN.into()),
            ("STATUS_ACCEPTED", GoalStatus::STATUS_ACCEPTED.into()),
            ("STATUS_EXECUTING", GoalStatus::STATUS_EXECUTING.into()),
            ("STATUS_CANCELING", GoalStatus::STATUS_CANCELING.into()),
            ("STATUS_SUCCEEDED", GoalStatus::STATUS_SUCCEEDED.into()),
            ("STATUS_CANCELED", GoalStatus::STATUS_CANCELED.into()),
            ("STATUS_ABORTED", GoalStatus::STATUS_ABORTED.into()),
        ])
    );    assert_eq!(
        constants(Log::TYPE_NAME),
        pairs(&[
            ("DEBUG", Log::DEBUG.into()),
            ("INFO", Log::INFO.into()),
            ("WARN", Log::WARN.into()),
            ("ERROR", Log::ERROR.into()),
            ("FATAL", Log::FATAL.into()),
        ])
    );
}

#[test]
fn quaternion_default_is_the_definitions_default() {
    // Quaternion.msg gives defaults `x 0`, `y 0`, `z 0`, `w 1`.
    let defaults: Vec<(String, f64)> = fields(Quaternion::TYPE_NAME, definition(Quaternion::TYPE_NAME).unwrap_or_default())
        .unwrap_or_default()
        .iter()
        .map(|f| {
            let line = definition(Quaternion::TYPE_NAME)
                .unwrap_or_default()
                .lines()
                .find(|l| l.split_whitespace().nth(1) == Some(f.name))
                .unwrap_or_default();
            (f.name.to_owned(), line.split_whitespace().nth(2).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN))
        })
        .collect();
    let q = Quaternion::default();
    assert_eq!(defaults, vec![("x".into(), q.x), ("y".into(), q.y), ("z".into(), q.z), ("w".into(), q.w)]);
}

#[test]
fn joint_state_cdr_is_byte_exact() {
    let msg = JointState {
        header: Header { stamp: Time { sec: 5, nanosec: 7 }, frame_id: "ab".into() },
        name: vec!["j".into()],
        position: vec![1.5],
        velocity: vec![],
        effort: vec![],
    };
    let mut expected = vec![0x00, 0x01, 0x00, 0x00]; // plain CDR, little endian
    expected.extend([5, 0, 0, 0, 7, 0, 0, 0]); // stamp
    expected.extend([3, 0, 0, 0, b'a', b'b', 0]); // frame_id: length with NUL, bytes, NUL
    expected.push(0); // pad to 4 for the sequence length
    expected.extend([1, 0, 0, 0, 2, 0, 0, 0, b'j', 0]); // name: 1 string of length 2
    expected.extend([0, 0]); // pad to 4
    expected.extend([1, 0, 0, 0]); // position: 1 element, ending at body offset 32: 8-aligned, no pad
    expected.extend(1.5f64.to_le_bytes());
    expected.extend([0, 0, 0, 0, 0, 0, 0, 0]); // empty velocity and effort
    assert_eq!(cdr::to_bytes(&msg).ok(), Some(expected));
}

#[test]
fn empty_is_one_zero_byte() {
    assert_eq!(cdr::to_bytes(&Empty).ok(), Some(vec![0, 1, 0, 0, 0]));
    assert_eq!(cdr::from_bytes::<Empty>(&[0, 1, 0, 0, 7]).ok(), Some(Empty));
}

#[test]
fn big_endian_input_decodes() {
    let be = [0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 7];
    assert_eq!(cdr::from_bytes::<Time>(&be).ok(), Some(Time { sec: 5, nanosec: 7 }));
}

#[test]
fn malformed_cdr_is_an_error_not_a_panic() {
    assert!(matches!(cdr::from_bytes::<Time>(&[0, 1]), Err(cdr::CdrError::TooShort { len: 2 })));
    assert!(matches!(
        cdr::from_bytes::<Time>(&[0, 7, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]),
        Err(cdr::CdrError::UnsupportedEncapsulation { .. })
    ));
    // A string length running past the end of the data.
    assert!(cdr::from_bytes::<Header>(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 255, 255, 0, 0]).is_err());
    // Every truncation of a valid message fails cleanly.
    let full = cdr::to_bytes(&sample::<JointState>(3).unwrap_or_default()).unwrap_or_default();
    for len in 0..full.len() - 1 {
        let _ = cdr::from_bytes::<JointState>(&full[..len]);
    }
}

#[test]
fn schema_lists_each_nested_type_once_depth_first() {
    let schema = schema_text("nav_msgs/msg/Odometry").unwrap_or_default();
    let msg_lines: Vec<&str> = schema.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(
        msg_lines,
        [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ]
    );
    let separator = format!("\n{}\nMSG: std_msgs/Header\n", "=".repeat(80));
    assert!(schema.contains(&separator));
    let header_at = schema.find(&separator).unwrap_or_default();
    assert_eq!(&schema[..header_at], definition("nav_msgs/msg/Odometry").unwrap_or_default());
}

#[test]
fn feedback_message_schema_reaches_the_feedback_and_uuid() {
    let schema = schema_text("rcp_msgs/action/Walk_FeedbackMessage").unwrap_or_default();
    let msg_lines: Vec<&str> = schema.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(msg_lines, ["unique_identifier_msgs/UUID", "rcp_msgs/action/Walk_Feedback"]);
    // The field names the action part in full too (issue 19): `rcp_msgs/Walk_Feedback` would be read
    // as `rcp_msgs/msg/Walk_Feedback`, and a reader hashing the text would get another type's hash.
    assert!(schema.starts_with("unique_identifier_msgs/UUID goal_id\nrcp_msgs/action/Walk_Feedback feedback\n"), "{schema}");
    assert_eq!(
        rcp_msgs::dependencies("rcp_msgs/action/Walk_FeedbackMessage"),
        Ok(vec!["unique_identifier_msgs/msg/UUID", "rcp_msgs/action/Walk_Feedback"])
    );
}

#[test]
fn parameter_event_schema_resolves_same_package_names() {
    // `Parameter[]` and `ParameterValue` are written without a package: rcl_interfaces' own types.
    let schema = schema_text("rcl_interfaces/msg/ParameterEvent").unwrap_or_default();
    let msg_lines: Vec<&str> = schema.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(msg_lines, ["builtin_interfaces/Time", "rcl_interfaces/Parameter", "rcl_interfaces/ParameterValue"]);
    let log = schema_text("rcl_interfaces/msg/Log").unwrap_or_default();
    let msg_lines: Vec<&str> = log.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
    assert_eq!(msg_lines, ["builtin_interfaces/Time"]);
}

#[test]
fn unknown_and_malformed_names_are_errors() {
    assert_eq!(
        schema_text("nope_msgs/msg/Nope"),
        Err(SchemaError::UnknownType { type_name: "nope_msgs/msg/Nope".into() })
    );
    assert!(matches!(rcp_msgs::TypeName::parse("a/b/c/d"), Err(SchemaError::BadTypeName { .. })));
    assert!(matches!(rcp_msgs::TypeName::parse("a//c"), Err(SchemaError::BadTypeName { .. })));
    assert_eq!(definition("sensor_msgs/msg/JointStat"), None);
}

#[test]
fn field_parser_reads_bounds_defaults_and_constants() {
    let text = "# c\nint8 A = 3\nstring<=5 s  # bounded\nfloat64[<=3] v\nuint8[16] id\nfloat64 w 1\nstring S=\"x\"\n";
    let parsed = fields("p/msg/T", text).unwrap_or_default();
    let pairs: Vec<(&str, &str)> = parsed.iter().map(|f| (f.field_type, f.name)).collect();
    assert_eq!(pairs, [("string<=5", "s"), ("float64[<=3]", "v"), ("uint8[16]", "id"), ("float64", "w")]);
    assert!(matches!(fields("p/msg/T", "lonely\n"), Err(SchemaError::BadLine { line_number: 1, .. })));
}
