//! Type-agnostic samples: a RustDDS deserializer adapter that keeps the CDR bytes as they came.
//!
//! RustDDS strips the 4-byte encapsulation header before a deserializer sees the payload and hands over
//! the encoding id instead; rosbag2 stores messages with that header, so the adapter puts it back.

use std::convert::Infallible;

use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter};
use rustdds::RepresentationIdentifier;

/// A serialized message as a bag stores it: encapsulation header, then the CDR body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr {
    pub bytes: Vec<u8>,
}

/// The encapsulation header of `encoding`: its two id bytes, then two option bytes, zero (no padding
/// announced; readers ignore bytes after the message either way).
pub fn encapsulation_header(encoding: RepresentationIdentifier) -> [u8; 4] {
    let [a, b] = encoding.to_bytes();
    [a, b, 0, 0]
}

/// `body` with the header of `encoding` in front.
pub fn with_header(encoding: RepresentationIdentifier, body: &[u8]) -> RawCdr {
    let mut bytes = Vec::with_capacity(body.len() + 4);
    bytes.extend_from_slice(&encapsulation_header(encoding));
    bytes.extend_from_slice(body);
    RawCdr { bytes }
}

/// Pass-through adapter for no-key readers.
#[derive(Debug, Clone, Copy)]
pub struct RawAdapter;

/// The decoder behind [`RawAdapter`].
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = Infallible;
    type Decoded = RawCdr;

    // Plain CDR in either byte order: what every ROS 2 RMW writes for ROS types.
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = Infallible;

    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawCdr, Infallible> {
        Ok(with_header(encoding, input))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_goes_back_in_front_of_the_body() {
        let body = [5u8, 0, 0, 0, b'h', b'e', b'l', b'l', b'o', 0];
        let s = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_LE).expect("infallible");
        assert_eq!(&s.bytes[..4], &rcp_msgs::cdr::CDR_LE_HEADER);
        assert_eq!(&s.bytes[4..], &body);
        let be = RawDecoder.decode_bytes(&body, RepresentationIdentifier::CDR_BE).expect("infallible");
        assert_eq!(&be.bytes[..4], &rcp_msgs::cdr::CDR_BE_HEADER);
    }

    #[test]
    fn a_recorded_sample_decodes_as_the_message_that_was_sent() {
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
        assert_eq!(recorded.bytes, rcp_msgs::cdr::to_bytes(&line).expect("encode"));
        let back: rcp_msgs::rcp::RcpLine = rcp_msgs::cdr::from_bytes(&recorded.bytes).expect("decode");
        assert_eq!(back, line);
    }

    #[test]
    fn both_byte_orders_are_accepted() {
        let e = RawAdapter::supported_encodings();
        assert!(e.contains(&RepresentationIdentifier::CDR_LE));
        assert!(e.contains(&RepresentationIdentifier::CDR_BE));
    }
}
