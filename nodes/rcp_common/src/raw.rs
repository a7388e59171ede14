//! Type-agnostic DDS samples: the CDR bytes of any ROS message, read and written without knowing its type, and
//! the names rmw gives ROS topics and types on DDS. The recorder, the delay relay and `rcp_bag play` use them.
//!
//! RustDDS strips the 4-byte encapsulation header before a deserializer sees the payload and hands over its
//! encoding instead; a serializer's output gets the header of the adapter's one output encoding. rosbag2 stores
//! a message with its header, so [`RawSample::to_serialized`] puts it back and [`RawSample::from_serialized`]
//! takes it off again.

use std::convert::Infallible;

use rustdds::bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier;

/// DDS topic names of ROS topics carry this prefix (services use `rq/` and `rr/`).
pub const ROS_TOPIC_PREFIX: &str = "rt/";

/// The ROS name of a DDS topic name (`rt/joint_states` -> `/joint_states`), or `None` for a topic that is not a
/// ROS topic (services, DDS-internal topics).
pub fn ros_topic_name(dds_name: &str) -> Option<String> {
    dds_name.strip_prefix(ROS_TOPIC_PREFIX).filter(|rest| !rest.is_empty()).map(|rest| format!("/{rest}"))
}

/// The DDS name of a ROS topic (`/a/b` or `a/b` -> `rt/a/b`).
pub fn dds_topic_name(ros: &str) -> String {
    format!("{}{}", ROS_TOPIC_PREFIX, ros.strip_prefix('/').unwrap_or(ros))
}

/// The ROS type name of a DDS type name as rmw writes it (`sensor_msgs::msg::dds_::JointState_` ->
/// `sensor_msgs/msg/JointState`), or `None` when it does not have that form.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => {
            let name = name.strip_suffix('_')?;
            let word = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            (word(pkg) && word(kind) && word(name)).then(|| format!("{pkg}/{kind}/{name}"))
        }
        _ => None,
    }
}

/// The DDS type name rmw uses for a ROS type (`pkg/msg/Type` -> `pkg::msg::dds_::Type_`); any other form is
/// kept as it is.
pub fn dds_type_name(ros: &str) -> String {
    let parts: Vec<&str> = ros.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        _ => ros.to_string(),
    }
}

/// The encapsulation header of `encoding`: its two id bytes, then two option bytes, zero (no padding announced;
/// readers ignore bytes after the message either way).
pub fn encapsulation_header(encoding: RepresentationIdentifier) -> [u8; 4] {
    let [a, b] = encoding.to_bytes();
    [a, b, 0, 0]
}

/// Serialized bytes that are not a CDR sample.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RawError {
    #[error("{0} bytes is shorter than a CDR encapsulation header")]
    Short(usize),
    #[error("encapsulation {0:02x?} is not plain CDR (little or big endian)")]
    Encoding([u8; 2]),
}

/// One sample as it travels: its CDR encoding and the body after the encapsulation header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample {
    pub encoding: RepresentationIdentifier,
    pub body: Bytes,
}

impl RawSample {
    /// A little-endian CDR body, the only encoding [`RawAdapter`] writes.
    pub fn little_endian(body: impl Into<Bytes>) -> Self {
        Self { encoding: RepresentationIdentifier::CDR_LE, body: body.into() }
    }

    /// Whether a [`RawAdapter`] writer can publish it as it is: it announces every sample as little endian.
    pub fn is_little_endian(&self) -> bool {
        self.encoding == RepresentationIdentifier::CDR_LE
    }

    /// Header and body, as a bag stores a message.
    pub fn to_serialized(&self) -> Vec<u8> {
        let mut bytes = Vec::with_capacity(self.body.len() + 4);
        bytes.extend_from_slice(&encapsulation_header(self.encoding));
        bytes.extend_from_slice(&self.body);
        bytes
    }

    /// A stored message (header and body) taken apart.
    ///
    /// # Errors
    /// When the bytes are too short for a header or the header is not plain CDR.
    pub fn from_serialized(bytes: &[u8]) -> Result<Self, RawError> {
        let Some((header, body)) = bytes.split_first_chunk::<4>() else {
            return Err(RawError::Short(bytes.len()));
        };
        let id = [header[0], header[1]];
        let encoding = RepresentationIdentifier::from_bytes(&id).map_err(|_| RawError::Encoding(id))?;
        if !RawAdapter::supported_encodings().contains(&encoding) {
            return Err(RawError::Encoding(id));
        }
        Ok(Self { encoding, body: Bytes::copy_from_slice(body) })
    }
}

/// Pass-through adapter for no-key readers and writers of any type. It reads plain CDR in either byte order,
/// what every ROS 2 RMW writes for ROS types, and writes the body as it is under the little-endian header:
/// check [`RawSample::is_little_endian`] before writing a sample that was read.
#[derive(Debug, Clone, Copy)]
pub struct RawAdapter;

/// The decoder behind [`RawAdapter`].
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

impl DeserializerAdapter<RawSample> for RawAdapter {
    type Error = Infallible;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawSample> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawSample, Infallible> {
        Ok(RawSample { encoding, body: Bytes::copy_from_slice(input) })
    }
}

impl SerializerAdapter<RawSample> for RawAdapter {
    type Error = Infallible;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawSample) -> Result<Bytes, Infallible> {
        Ok(value.body.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_and_dds_topic_names() {
        assert_eq!(ros_topic_name("rt/joint_states").as_deref(), Some("/joint_states"));
        assert_eq!(ros_topic_name("rt/rcp/transcript").as_deref(), Some("/rcp/transcript"));
        assert_eq!(ros_topic_name("rq/arm_planner/list_grab_strategiesRequest"), None);
        assert_eq!(ros_topic_name("ros_discovery_info"), None);
        assert_eq!(ros_topic_name("DCPSParticipant"), None);
        assert_eq!(ros_topic_name("rt/"), None);
        assert_eq!(dds_topic_name("/rcp/transcript"), "rt/rcp/transcript");
        assert_eq!(dds_topic_name("clock"), "rt/clock");
        assert_eq!(ros_topic_name(&dds_topic_name("/a/b")).as_deref(), Some("/a/b"));
    }

    #[test]
    fn ros_and_dds_type_names() {
        assert_eq!(ros_type_name("sensor_msgs::msg::dds_::JointState_").as_deref(), Some("sensor_msgs/msg/JointState"));
        assert_eq!(ros_type_name("rcp_msgs::action::dds_::Walk_FeedbackMessage_").as_deref(), Some("rcp_msgs/action/Walk_FeedbackMessage"));
        assert_eq!(ros_type_name("std_msgs/msg/String"), None);
        assert_eq!(ros_type_name("a::msg::dds_::T"), None, "no trailing underscore");
        assert_eq!(ros_type_name("a b::msg::dds_::T_"), None);
        assert_eq!(dds_type_name("sensor_msgs/msg/JointState"), "sensor_msgs::msg::dds_::JointState_");
        assert_eq!(dds_type_name("odd"), "odd");
        assert_eq!(ros_type_name(&dds_type_name("rcp_msgs/msg/RcpLine")).as_deref(), Some("rcp_msgs/msg/RcpLine"));
    }

    #[test]
    fn the_header_goes_back_in_front_of_the_body() {
        let body = [5u8, 0, 0, 0, b'h', b'e', b'l', b'l', b'o', 0];
        let s = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_LE).expect("infallible");
        assert_eq!(&s.to_serialized()[..4], &rcp_msgs::cdr::CDR_LE_HEADER);
        assert_eq!(&s.to_serialized()[4..], &body);
        let be = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_BE).expect("infallible");
        assert_eq!(&be.to_serialized()[..4], &rcp_msgs::cdr::CDR_BE_HEADER);
        assert!(!be.is_little_endian());
    }

    #[test]
    fn a_recorded_sample_decodes_as_the_message_that_was_sent_and_is_written_back_unchanged() {
        let line = rcp_msgs::rcp::RcpLine {
            session_id: 3,
            direction: rcp_msgs::rcp::RcpLine::DIRECTION_IN,
            command_id: 12,
            profile: "operator".into(),
            text: "CONNECT operator".into(),
            ..Default::default()
        };
        // What RustDDS hands the adapter: the body without header.
        let body = rcp_msgs::cdr::to_body(&line).expect("encode");
        let recorded = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_LE).expect("infallible");
        let stored = recorded.to_serialized();
        assert_eq!(stored, rcp_msgs::cdr::to_bytes(&line).expect("encode"));
        let back: rcp_msgs::rcp::RcpLine = rcp_msgs::cdr::from_bytes(&stored).expect("decode");
        assert_eq!(back, line);
        // Played back: the writer gets the body, and RustDDS puts the little-endian header in front.
        let replayed = RawSample::from_serialized(&stored).expect("plain CDR");
        assert_eq!(replayed, recorded);
        assert_eq!(&RawAdapter::to_bytes(&replayed).expect("infallible")[..], &body[..]);
        assert_eq!(RawAdapter::output_encoding(), RepresentationIdentifier::CDR_LE);
    }

    #[test]
    fn stored_bytes_that_are_not_cdr_are_refused() {
        assert_eq!(RawSample::from_serialized(&[0, 1]), Err(RawError::Short(2)));
        assert_eq!(RawSample::from_serialized(&[0, 0x11, 0, 0, 1]), Err(RawError::Encoding([0, 0x11])));
        assert!(RawSample::from_serialized(&[0, 0, 0, 0]).expect("empty big-endian body").body.is_empty());
    }

    #[test]
    fn both_byte_orders_are_read() {
        let e = RawAdapter::supported_encodings();
        assert!(e.contains(&RepresentationIdentifier::CDR_LE));
        assert!(e.contains(&RepresentationIdentifier::CDR_BE));
    }
}
