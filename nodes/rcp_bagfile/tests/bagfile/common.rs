//! Shared helpers of the bag tests: CDR payloads, topic specs, writing a reference bag.
use std::path::Path;

use rcp_bagfile::{BagWriter, Durability, History, QosProfile, Reliability, TopicId, TopicSpec, WriterOptions};

pub(crate) const STRING_SCHEMA: &str = "string data\n";

/// std_msgs/msg/String in CDR (little endian), encapsulation header included.
pub(crate) fn cdr_string(s: &str) -> Vec<u8> {
    let mut v = vec![0x00, 0x01, 0x00, 0x00];
    v.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
    v.extend_from_slice(s.as_bytes());
    v.push(0);
    while v.len() % 4 != 0 {
        v.push(0);
    }
    v
}

pub(crate) fn volatile() -> QosProfile {
    QosProfile {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::Unknown,
    }
}

pub(crate) fn latched() -> QosProfile {
    QosProfile {
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        history: History::KeepLast { depth: 1 },
    }
}

pub(crate) fn string_topic(name: &str, qos: QosProfile) -> TopicSpec {
    TopicSpec {
        name: name.to_string(),
        type_name: "std_msgs/msg/String".to_string(),
        offered_qos: vec![qos],
        type_hash: Some("RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18".to_string()),
        schema_text: Some(STRING_SCHEMA.to_string()),
    }
}

/// One message as written: (topic, log time, payload).
pub(crate) type Written = (String, u64, Vec<u8>);

/// Writes `n` messages on /chatter (1 ms apart from `t0`), one latched /robot_description first,
/// and returns what was written in order.
pub(crate) fn write_chatter(w: &mut BagWriter, t0: u64, n: u64) -> Vec<Written> {
    let desc = w.add_topic(string_topic("/robot_description", latched())).expect("topic");
    let chatter = w.add_topic(string_topic("/chatter", volatile())).expect("topic");
    let mut out = Vec::new();
    let d = cdr_string("<robot name=\"hoap3\"/>");
    w.write(desc, t0, t0, &d).expect("write");
    out.push(("/robot_description".to_string(), t0, d));
    for i in 0..n {
        let t = t0 + 1_000_000 * (i + 1);
        let data = cdr_string(&format!("hello {i}"));
        w.write(chatter, t, t - 10, &data).expect("write");
        out.push(("/chatter".to_string(), t, data));
    }
    out
}

pub(crate) fn new_writer(dir: &Path, opts: WriterOptions) -> BagWriter {
    BagWriter::create(dir, opts).expect("create bag")
}

#[allow(dead_code)]
pub(crate) fn topic(w: &mut BagWriter, name: &str) -> TopicId {
    w.add_topic(string_topic(name, volatile())).expect("topic")
}
