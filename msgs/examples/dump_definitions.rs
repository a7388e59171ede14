//! Prints, as JSON, every message type's definition text, rosbag2 schema text, and CDR bytes of a
//! sample value and of the default value, so independent ROS 2 tools (rclpy, rosidl, mcap_ros2)
//! can check them: `cargo run --release -p rcp_msgs --example dump_definitions`.

use std::process::ExitCode;

use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::std_msgs::Header;
use rcp_msgs::{cdr, sample::sample, RosMessage};
use serde_json::{json, Map, Value};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn entry<T: RosMessage>() -> Result<Value, String> {
    let name = T::TYPE_NAME;
    let value: T = sample(7).map_err(|e| format!("{name}: {e}"))?;
    Ok(json!({
        "definition": T::definition().ok_or_else(|| format!("{name}: no definition"))?,
        "schema": T::schema_text().map_err(|e| format!("{name}: {e}"))?,
        "type_hash": T::type_hash().map_err(|e| format!("{name}: {e}"))?,
        "sample": serde_json::to_value(&value).map_err(|e| format!("{name}: {e}"))?,
        "sample_cdr": hex(&cdr::to_bytes(&value).map_err(|e| format!("{name}: {e}"))?),
        "default_cdr": hex(&cdr::to_bytes(&T::default()).map_err(|e| format!("{name}: {e}"))?),
    }))
}

macro_rules! collect_all {
    ($($ty:ty),* $(,)?) => {
        fn collect_all() -> Result<Map<String, Value>, String> {
            let mut types = Map::new();
            $( types.insert(<$ty as RosMessage>::TYPE_NAME.to_owned(), entry::<$ty>()?); )*
            Ok(types)
        }
    };
}
rcp_msgs::for_each_message_type!(collect_all);

/// Messages with chosen values: this JointState's strings and sequences line up so that CDR
/// needs no padding, so its bytes can be compared with another encoder's byte for byte.
fn fixtures() -> Result<Value, String> {
    let joint_state = JointState {
        header: Header { stamp: Time { sec: 12, nanosec: 34 }, frame_id: "odo".into() },
        name: vec!["waist_p".into(), "l_elbow".into()],
        position: vec![0.25, -1.5],
        velocity: vec![],
        effort: vec![3.0],
    };
    Ok(json!({
        JointState::TYPE_NAME: {
            "value": serde_json::to_value(&joint_state).map_err(|e| e.to_string())?,
            "cdr": hex(&cdr::to_bytes(&joint_state).map_err(|e| e.to_string())?),
        }
    }))
}

fn main() -> ExitCode {
    match collect_all().and_then(|types| Ok((types, fixtures()?))) {
        Ok((types, fixtures)) => {
            println!("{}", json!({ "types": types, "fixtures": fixtures }));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("dump_definitions: {e}");
            ExitCode::FAILURE
        }
    }
}
