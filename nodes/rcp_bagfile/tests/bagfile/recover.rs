//! A recorder killed hard: flushed data stays readable, and recover rebuilds summary and metadata.yaml.
use std::collections::BTreeSet;
use std::path::Path;

use proptest::prelude::*;
use rcp_bagfile::{recover_bag, Bag, BagError, FileStats, MessageFilter, WriterOptions};

use crate::common::*;

/// Writes a bag of `n` chatter messages with a flush every `per_chunk`, never finished (as after
/// `kill -9`: the writer is leaked, so its buffers and summary never reach the file).
fn crashed_bag(dir: &Path, n: u64, per_chunk: u64) -> Vec<u64> {
    let mut w = new_writer(dir, WriterOptions::default());
    let id = topic(&mut w, "/chatter");
    let mut times = Vec::new();
    // A fake clock that jumps a full flush interval at each explicit tick.
    let mut now = 1_000_000_000;
    for i in 0..n {
        let t = 1_000_000_000 + i * 1_000_000;
        w.write(id, t, t, &cdr_string(&format!("m{i}"))).expect("write");
        times.push(t);
        if (i + 1) % per_chunk == 0 {
            now += 1_000_000_000;
            w.tick(now).expect("flush");
        }
    }
    std::mem::forget(w);
    times
}

fn log_times(dir: &Path) -> Vec<u64> {
    Bag::open(dir)
        .expect("open")
        .messages(MessageFilter::default())
        .expect("messages")
        .map(|m| m.expect("message").log_time_ns)
        .collect()
}

#[test]
fn flushed_chunks_of_a_killed_recorder_are_readable_and_recover_makes_the_bag_whole() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let times = crashed_bag(&dir, 1050, 100);
    // Before recovery: the file has no summary; a tolerant reader still gets every flushed chunk.
    let stats = FileStats::read(&dir.join("bag_0.mcap")).expect("scan");
    assert!(!stats.complete);
    assert_eq!(stats.message_count, 1000);
    let strict: Result<Vec<_>, _> = Bag::open(&dir).expect("open").messages(MessageFilter::default()).expect("m").collect();
    assert!(matches!(strict, Err(BagError::Truncated { .. })), "{strict:?}");
    let tolerant = MessageFilter { tolerate_truncation: true, ..MessageFilter::default() };
    assert_eq!(Bag::open(&dir).expect("open").messages(tolerant).expect("m").count(), 1000);

    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    assert_eq!(report.metadata.message_count, 1000);
    let info = Bag::open(&dir).expect("open").info().expect("info");
    assert!(info.files.iter().all(|f| f.complete && f.problem.is_none()));
    assert_eq!(log_times(&dir), times[..1000].to_vec());
    // A second recover finds nothing to do.
    let again = recover_bag(&dir, &mut |_| {}).expect("recover again");
    assert!(matches!(again.files[0], rcp_bagfile::FileRecovery::Complete { .. }));
}

/// Log times of the messages of every chunk that lies wholly before byte `cut` of a finished file.
fn messages_in_chunks_before(file: &[u8], cut: u64) -> BTreeSet<u64> {
    let summary = mcap::Summary::read(file).expect("summary").expect("has summary");
    let mut out = BTreeSet::new();
    for ci in &summary.chunk_indexes {
        if ci.chunk_start_offset + ci.chunk_length <= cut {
            for m in summary.stream_chunk(file, ci).expect("chunk") {
                out.insert(m.expect("message").log_time);
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn recover_keeps_every_whole_chunk_of_a_file_cut_anywhere(cut_permille in 0u64..1000) {
        let tmp = tempfile::tempdir().expect("tmp");
        let full_dir = tmp.path().join("full");
        let mut w = new_writer(&full_dir, WriterOptions::default());
        let id = topic(&mut w, "/chatter");
        let mut now = 1_000_000_000;
        for i in 0..600u64 {
            let t = 1_000_000_000 + i * 1_000_000;
            w.write(id, t, t, &cdr_string(&format!("m{i}"))).expect("write");
            if (i + 1) % 50 == 0 {
                now += 1_000_000_000;
                w.tick(now).expect("flush");
            }
        }
        w.finish().expect("finish");
        let full = std::fs::read(full_dir.join("full_0.mcap")).expect("read");
        let chunks = mcap::Summary::read(&full).expect("summary").expect("some").chunk_indexes.len();
        prop_assert_eq!(chunks, 12, "one chunk per flush");
        let cut = 8 + (full.len() as u64 - 8) * cut_permille / 1000;
        let want = messages_in_chunks_before(&full, cut);

        let dir = tmp.path().join("cut");
        std::fs::create_dir(&dir).expect("dir");
        std::fs::write(dir.join("cut_0.mcap"), &full[..cut as usize]).expect("write cut");
        match recover_bag(&dir, &mut |_| {}) {
            Ok(report) => {
                let got: BTreeSet<u64> = log_times(&dir).into_iter().collect();
                prop_assert_eq!(&got, &want);
                prop_assert_eq!(report.metadata.message_count, want.len() as u64);
            }
            // Cut inside the header: nothing to recover, and it says so.
            Err(e) => prop_assert!(want.is_empty(), "recover failed with chunks to save: {e}"),
        }
    }
}

/// A finished bag of 600 chatter messages in 12 chunks of 50; returns its file's path.
fn finished_bag(dir: &Path) -> std::path::PathBuf {
    let mut w = new_writer(dir, WriterOptions::default());
    let id = topic(&mut w, "/chatter");
    let mut now = 1_000_000_000;
    for i in 0..600u64 {
        let t = 1_000_000_000 + i * 1_000_000;
        w.write(id, t, t, &cdr_string(&format!("m{i}"))).expect("write");
        if (i + 1) % 50 == 0 {
            now += 1_000_000_000;
            w.tick(now).expect("flush");
        }
    }
    w.finish().expect("finish");
    let name = dir.file_name().expect("name").to_string_lossy().into_owned();
    dir.join(format!("{name}_0.mcap"))
}

#[test]
fn issue_19_a_bad_middle_chunk_is_skipped_the_rest_recovered_and_the_original_kept() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let file = finished_bag(&dir);
    let mut bytes = std::fs::read(&file).expect("read");
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("some");
    let bad = &summary.chunk_indexes[5];
    let (start, end) = (bad.chunk_start_offset, bad.chunk_start_offset + bad.chunk_length);
    let bad_times: BTreeSet<u64> = summary.stream_chunk(&bytes, bad).expect("chunk").map(|m| m.expect("m").log_time).collect();
    let mid = usize::try_from((start + end) / 2).expect("usize");
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0xa5;
    }
    std::fs::write(&file, &bytes).expect("damage");

    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    let rcp_bagfile::FileRecovery::Rebuilt { kept_as, messages, lost, .. } = &report.files[0] else {
        panic!("a file with a bad chunk must be rebuilt: {:?}", report.files);
    };
    // The damaged original is still there, byte for byte, beside the rebuilt file.
    assert_eq!(kept_as, &dir.join("bag_0.mcap.damaged"));
    assert_eq!(std::fs::read(kept_as).expect("kept"), bytes);
    // Every chunk after the bad one is read back; only the bad chunk's 50 messages are missing.
    let want: Vec<u64> = (0..600u64).map(|i| 1_000_000_000 + i * 1_000_000).filter(|t| !bad_times.contains(t)).collect();
    assert_eq!(bad_times.len(), 50);
    assert_eq!(*messages, 550);
    assert_eq!(log_times(&dir), want);
    assert_eq!(report.metadata.message_count, 550);
    // The loss is reported: where, why, and what it held.
    assert_eq!(lost.len(), 1, "{lost:?}");
    assert_eq!((lost[0].start, lost[0].end), (start, end));
    assert_eq!(lost[0].messages_by_topic.get("/chatter"), Some(&50), "{lost:?}");
    assert!(!lost[0].reason.is_empty());
    // metadata.yaml changed (counts): the old one is kept too.
    assert_eq!(report.metadata_kept_as.as_deref(), Some(dir.join("metadata.yaml.damaged").as_path()));
    // The rebuilt bag has nothing wrong any more: a second recover leaves it as it is.
    let again = recover_bag(&dir, &mut |_| {}).expect("again");
    assert!(matches!(again.files[0], rcp_bagfile::FileRecovery::Complete { .. }), "{:?}", again.files);
    assert!(again.metadata_kept_as.is_none());
}

#[test]
fn a_sound_finished_bag_is_left_untouched() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let file = finished_bag(&dir);
    let before = std::fs::read(&file).expect("read");
    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    assert!(matches!(report.files[0], rcp_bagfile::FileRecovery::Complete { .. }));
    assert_eq!(std::fs::read(&file).expect("read"), before);
    let names: BTreeSet<String> =
        std::fs::read_dir(&dir).expect("ls").map(|e| e.expect("e").file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, BTreeSet::from(["bag_0.mcap".to_string(), "metadata.yaml".to_string()]));
}

#[test]
fn a_lost_first_chunk_costs_only_its_messages_when_the_summary_still_defines_the_channels() {
    // The MCAP writer puts a channel's definition in the chunk open when the topic is added: with the first
    // chunk lost, later chunks' messages have no channel in the data section, but the summary has it.
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let file = finished_bag(&dir);
    let mut bytes = std::fs::read(&file).expect("read");
    let summary = mcap::Summary::read(&bytes).expect("summary").expect("some");
    let first = &summary.chunk_indexes[0];
    let mid = usize::try_from(first.chunk_start_offset + first.chunk_length / 2).expect("usize");
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x3c;
    }
    std::fs::write(&file, &bytes).expect("damage");
    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    let rcp_bagfile::FileRecovery::Rebuilt { messages, without_channel, .. } = &report.files[0] else {
        panic!("rebuilt: {:?}", report.files);
    };
    assert!(without_channel.is_empty(), "{without_channel:?}");
    assert_eq!(*messages, 550, "only the first chunk's 50 messages are lost");
    assert_eq!(log_times(&dir).len(), 550);
}

#[test]
fn a_damaged_data_end_record_walks_on_into_the_summary_without_failing() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let file = finished_bag(&dir);
    let mut bytes = std::fs::read(&file).expect("read");
    // The data end record (opcode 0x0f, length 4, CRC) sits right before the summary section.
    let footer = bytes.len() - 8 - 29;
    let summary_start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().expect("8")) as usize;
    let data_end = summary_start - 13;
    assert_eq!(bytes[data_end], 0x0f);
    // A metadata opcode: the 4-byte body does not parse, its length holds, so the walk resumes right
    // after it, in the summary, whose schema and channel records it has seen already.
    bytes[data_end] = 0x0c;
    std::fs::write(&file, &bytes).expect("damage");
    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    assert_eq!(report.metadata.message_count, 600, "every message is still there");
}
