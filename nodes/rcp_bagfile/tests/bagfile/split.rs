//! Splitting by size and duration; transient-local topics and open sessions repeated in each file.
use rcp_bagfile::{Bag, FileStats, MessageFilter, SessionEvent, WriterOptions};

use crate::common::*;

fn small_files() -> WriterOptions {
    WriterOptions {
        split_max_bytes: Some(8 * 1024),
        chunk_size_bytes: 2 * 1024,
        ..WriterOptions::default()
    }
}

#[test]
fn size_split_makes_numbered_files_and_loses_or_doubles_nothing() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, small_files());
    let written = write_chatter(&mut w, 1_000_000_000, 3000);
    let meta = w.finish().expect("finish");
    let bag = Bag::open(&dir).expect("open");
    assert!(bag.files.len() >= 3, "{} files", bag.files.len());
    for (i, f) in bag.files.iter().enumerate() {
        assert_eq!(f.file_name().and_then(|n| n.to_str()), Some(format!("bag_{i}.mcap").as_str()));
    }
    assert_eq!(meta.relative_file_paths.len(), bag.files.len());
    let got: Vec<(String, u64, Vec<u8>)> = bag
        .messages(MessageFilter::default())
        .expect("messages")
        .map(|m| m.expect("message"))
        .map(|m| (m.topic.name.clone(), m.log_time_ns, m.data))
        .collect();
    assert_eq!(got, written, "merged reading yields every message once, repeats dropped");
    // Every file but the first begins with the repeated latched message.
    for f in &bag.files[1..] {
        let s = FileStats::read(f).expect("stats");
        let desc = s.topics.iter().find(|(_, t)| t.name == "/robot_description").map(|(id, _)| *id).expect("channel");
        assert_eq!(s.counts.get(&desc), Some(&1), "{}", f.display());
    }
    // metadata.yaml counts what is in the files, repeats included (as rosbag2 does).
    let total: u64 = meta.files.iter().map(|f| f.message_count).sum();
    assert_eq!(meta.message_count, total);
    assert_eq!(total, written.len() as u64 + bag.files.len() as u64 - 1);
    let per_topic: u64 = meta.topics_with_message_count.iter().map(|t| t.message_count).sum();
    assert_eq!(per_topic, total, "per-topic counts add up to the files' counts");
}

#[test]
fn duration_split_cuts_at_the_limit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let opts = WriterOptions {
        split_max_duration_ns: Some(100_000_000),
        ..WriterOptions::default()
    };
    let mut w = new_writer(&dir, opts);
    let id = topic(&mut w, "/chatter");
    for i in 0..1000u64 {
        let t = 5_000_000_000 + i * 1_000_000; // 1 s of data at 1 kHz
        w.write(id, t, t, &cdr_string("x")).expect("write");
    }
    let meta = w.finish().expect("finish");
    assert_eq!(meta.files.len(), 10);
    for f in &meta.files {
        assert!(f.duration.nanoseconds < 100_000_000, "{f:?}");
        assert_eq!(f.message_count, 100);
    }
}

#[test]
fn open_sessions_survive_a_split() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, small_files());
    w.session_event(SessionEvent::Begin { session_id: 1, profile: "operator".into(), time_ns: 999_000_000 })
        .expect("begin");
    write_chatter(&mut w, 1_000_000_000, 3000);
    w.finish().expect("finish");
    let bag = Bag::open(&dir).expect("open");
    let last = bag.files.last().expect("files");
    let s = FileStats::read(last).expect("stats");
    assert_eq!(s.session_events.len(), 1, "the last file alone still knows the session");
    let sessions = bag.sessions().expect("sessions");
    assert_eq!(sessions.len(), 1);
    assert_eq!(sessions[0].start_ns, 999_000_000);
}
