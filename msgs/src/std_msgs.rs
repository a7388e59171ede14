//! std_msgs: `Header`, `String`, `Empty`.

use serde::de::{Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde::ser::{SerializeStruct, Serializer};
use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::ros_message;

#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: std::string::String,
}

/// `std_msgs/msg/String` (named after the ROS type; `std::string::String` is the Rust string).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct String {
    pub data: std::string::String,
}

/// `std_msgs/msg/Empty`. An empty ROS structure still goes over the wire as one `uint8`
/// (`structure_needs_at_least_one_member`, always 0), so this writes that byte and skips it on read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Empty;

const EMPTY_MEMBER: &str = "structure_needs_at_least_one_member";

impl Serialize for Empty {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut s = serializer.serialize_struct("Empty", 1)?;
        s.serialize_field(EMPTY_MEMBER, &0u8)?;
        s.end()
    }
}

impl<'de> Deserialize<'de> for Empty {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct EmptyVisitor;
        impl<'de> Visitor<'de> for EmptyVisitor {
            type Value = Empty;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an empty structure with its placeholder byte")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Empty, A::Error> {
                // The placeholder's value carries no meaning; read it to stay aligned.
                let _: Option<u8> = seq.next_element()?;
                Ok(Empty)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Empty, A::Error> {
                while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
                Ok(Empty)
            }
        }
        deserializer.deserialize_struct("Empty", &[EMPTY_MEMBER], EmptyVisitor)
    }
}

ros_message! {
    Header => "std_msgs/msg/Header",
    String => "std_msgs/msg/String",
    Empty => "std_msgs/msg/Empty",
}
