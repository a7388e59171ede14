//! Write a bag, read it back: info, metadata.yaml, messages, sessions.
use std::collections::BTreeSet;

use rcp_bagfile::metadata::BagMetadata;
use rcp_bagfile::{Bag, MessageFilter, SessionEvent, TopicSpec, WriterOptions};

use crate::common::*;

#[test]
fn messages_come_back_in_order_with_their_times_and_bytes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions::default());
    let written = write_chatter(&mut w, 1_700_000_000_000_000_000, 500);
    let meta = w.finish().expect("finish");
    assert_eq!(meta.message_count, written.len() as u64);

    let bag = Bag::open(&dir).expect("open");
    let got: Vec<_> = bag
        .messages(MessageFilter::default())
        .expect("messages")
        .map(|m| m.expect("message"))
        .collect();
    assert_eq!(got.len(), written.len());
    for (g, (topic, t, data)) in got.iter().zip(&written) {
        assert_eq!(&g.topic.name, topic);
        assert_eq!(g.log_time_ns, *t);
        assert_eq!(&g.data, data);
        assert_eq!(g.topic.type_name, "std_msgs/msg/String");
    }
    let chatter: Vec<_> = got.iter().filter(|m| m.topic.name == "/chatter").collect();
    assert!(chatter.windows(2).all(|p| p[1].sequence == p[0].sequence + 1), "sequence counts per topic");
    assert_eq!(chatter[0].publish_time_ns, chatter[0].log_time_ns - 10);
}

#[test]
fn info_and_metadata_yaml_agree_with_what_was_written() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions::default());
    let t0 = 1_700_000_000_000_000_000;
    let written = write_chatter(&mut w, t0, 100);
    w.finish().expect("finish");

    let info = Bag::open(&dir).expect("open").info().expect("info");
    assert_eq!(info.message_count, 101);
    assert_eq!(info.start_ns, Some(t0));
    assert_eq!(info.end_ns, Some(written.last().expect("some").1));
    assert!(info.files.iter().all(|f| f.complete));
    let chatter = info.topics.iter().find(|t| t.name == "/chatter").expect("chatter listed");
    assert_eq!(chatter.message_count, 100);
    assert_eq!(chatter.serialization_format, "cdr");
    let text = info.to_string();
    assert!(text.contains("Topic: /chatter | Type: std_msgs/msg/String | Count: 100 | Serialization Format: cdr"), "{text}");

    let m = BagMetadata::read(&dir).expect("metadata.yaml");
    assert_eq!(m.version, 9);
    assert_eq!(m.storage_identifier, "mcap");
    assert_eq!(m.message_count, 101);
    assert_eq!(m.starting_time.nanoseconds_since_epoch, t0);
    assert_eq!(m.duration.nanoseconds, 100_000_000);
    assert_eq!(m.relative_file_paths, vec!["bag_0.mcap".to_string()]);
    let desc = m
        .topics_with_message_count
        .iter()
        .find(|t| t.topic_metadata.name == "/robot_description")
        .expect("listed");
    assert!(desc.topic_metadata.offered_qos_profiles.contains("durability: transient_local"));
    assert!(desc.topic_metadata.type_description_hash.starts_with("RIHS01_"));
}

#[test]
fn topic_and_time_filters_select_exactly_the_matching_messages() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions::default());
    let t0 = 1_000_000_000;
    let written = write_chatter(&mut w, t0, 50);
    w.finish().expect("finish");
    let (start, end) = (t0 + 10_000_000, t0 + 20_000_000);
    let filter = MessageFilter {
        topics: Some(BTreeSet::from(["/chatter".to_string()])),
        start_ns: Some(start),
        end_ns: Some(end),
        tolerate_truncation: false,
    };
    let got: Vec<u64> = Bag::open(&dir)
        .expect("open")
        .messages(filter)
        .expect("messages")
        .map(|m| m.expect("message").log_time_ns)
        .collect();
    let want: Vec<u64> = written
        .iter()
        .filter(|(topic, t, _)| topic == "/chatter" && *t >= start && *t < end)
        .map(|(_, t, _)| *t)
        .collect();
    assert_eq!(got, want);
    assert_eq!(got.len(), 10);
}

#[test]
fn sessions_are_listed_with_times_and_profile_and_kept_in_custom_data() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions::default());
    write_chatter(&mut w, 1_000, 10);
    w.session_event(SessionEvent::Begin { session_id: 7, profile: "supervisor".into(), time_ns: 2_000 })
        .expect("begin");
    w.session_event(SessionEvent::End { session_id: 7, time_ns: 5_000 }).expect("end");
    w.session_event(SessionEvent::Begin { session_id: 8, profile: "operator".into(), time_ns: 6_000 })
        .expect("begin");
    let meta = w.finish().expect("finish");
    let s = Bag::open(&dir).expect("open").sessions().expect("sessions");
    assert_eq!(s.len(), 2);
    assert_eq!((s[0].session_id, s[0].profile.as_str(), s[0].start_ns, s[0].end_ns), (7, "supervisor", 2_000, Some(5_000)));
    assert_eq!((s[1].session_id, s[1].end_ns), (8, None));
    let custom = meta.custom_data.get("rcp_sessions").expect("custom data");
    assert!(custom.contains("supervisor") && custom.contains("operator"), "{custom}");
}

#[test]
fn unknown_types_are_recorded_with_an_empty_schema() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions::default());
    let id = w
        .add_topic(TopicSpec {
            name: "/odd".into(),
            type_name: "odd_msgs/msg/Thing".into(),
            offered_qos: vec![volatile()],
            type_hash: None,
            schema_text: None,
        })
        .expect("topic");
    w.write(id, 10, 10, &[0, 1, 0, 0, 42, 0, 0, 0]).expect("write");
    w.finish().expect("finish");
    let info = Bag::open(&dir).expect("open").info().expect("info");
    assert_eq!(info.topics[0].type_name, "odd_msgs/msg/Thing");
    assert_eq!(info.topics[0].message_count, 1);
}

#[test]
fn a_topic_name_with_two_types_is_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let mut w = new_writer(&tmp.path().join("bag"), WriterOptions::default());
    w.add_topic(string_topic("/a", volatile())).expect("first");
    let mut other = string_topic("/a", volatile());
    other.type_name = "std_msgs/msg/Int32".into();
    assert!(matches!(w.add_topic(other), Err(rcp_bagfile::BagError::ConflictingTopic { .. })));
    assert_eq!(w.add_topic(string_topic("/a", volatile())).expect("same again"), w.topic_id("/a").expect("known"));
}

#[test]
fn an_existing_bag_directory_is_never_overwritten() {
    let tmp = tempfile::tempdir().expect("tmp");
    assert!(matches!(
        rcp_bagfile::BagWriter::create(tmp.path(), WriterOptions::default()),
        Err(rcp_bagfile::BagError::AlreadyExists { .. })
    ));
}
