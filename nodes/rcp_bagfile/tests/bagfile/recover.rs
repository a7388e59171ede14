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
