//! What a hard kill leaves on disk while the writer runs: chunks closed by size or by the flush budget
//! are in the file (the writer closes chunks itself, so each passes through the sync policy), the
//! open chunk is not, and every sync interval, 0 included, records the same messages.
use std::path::Path;

use rcp_bagfile::{recover_bag, Bag, FileStats, MessageFilter, WriterOptions};

use crate::common::*;

/// Writes `n` 1 ms-spaced messages of about 100 bytes, never ticking the clock forward by itself
/// beyond their log times, then leaks the writer (as `kill -9` would).
fn killed_after(dir: &Path, opts: WriterOptions, n: u64) {
    let mut w = new_writer(dir, opts);
    let id = topic(&mut w, "/chatter");
    for i in 0..n {
        let t = 1_000_000_000 + i * 1_000_000;
        w.write(id, t, t, &cdr_string(&format!("{i:0>96}"))).expect("write");
    }
    std::mem::forget(w);
}

#[test]
fn full_chunks_reach_the_file_without_waiting_for_the_flush_budget() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    // 100 messages in 0.1 s of log time: the 1 s flush budget never runs out, the 4 KiB chunks fill.
    let opts = WriterOptions { chunk_size_bytes: 4096, ..WriterOptions::default() };
    killed_after(&dir, opts, 100);
    let stats = FileStats::scan(&dir.join("bag_0.mcap"), true).expect("scan");
    assert!(!stats.complete);
    assert!(stats.chunk_count >= 2, "chunks closed by size: {}", stats.chunk_count);
    // Only the open chunk is missing: at most one chunk's worth of messages.
    let per_chunk = 4096 / 100 + 1;
    assert!(stats.message_count >= 100 - per_chunk, "{} of 100 on disk", stats.message_count);
}

#[test]
fn the_flush_budget_closes_a_chunk_that_is_not_full() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = new_writer(&dir, WriterOptions { flush_interval_ns: 100_000_000, ..WriterOptions::default() });
    let id = topic(&mut w, "/chatter");
    for i in 0..10u64 {
        let t = 1_000_000_000 + i * 1_000_000;
        w.write(id, t, t, &cdr_string("tiny")).expect("write");
    }
    w.tick(1_000_000_000 + 200_000_000).expect("tick");
    std::mem::forget(w);
    let stats = FileStats::scan(&dir.join("bag_0.mcap"), true).expect("scan");
    assert_eq!(stats.message_count, 10, "everything older than the flush budget is in the file");
}

#[test]
fn every_sync_interval_records_the_same_bag() {
    for fsync_interval_ns in [0, 1_000_000, 1_000_000_000] {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = tmp.path().join("bag");
        let opts = WriterOptions { chunk_size_bytes: 4096, fsync_interval_ns, ..WriterOptions::default() };
        let mut w = new_writer(&dir, opts);
        let written = write_chatter(&mut w, 1_000_000_000, 300);
        w.finish().expect("finish");
        let read: Vec<_> = Bag::open(&dir)
            .expect("open")
            .messages(MessageFilter::default())
            .expect("messages")
            .map(|m| m.expect("message").log_time_ns)
            .collect();
        assert_eq!(read, written.iter().map(|(_, t, _)| *t).collect::<Vec<_>>(), "fsync every {fsync_interval_ns} ns");
    }
}

#[test]
fn a_killed_bag_with_size_closed_chunks_recovers_to_a_prefix() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    killed_after(&dir, WriterOptions { chunk_size_bytes: 4096, fsync_interval_ns: 0, ..WriterOptions::default() }, 500);
    let report = recover_bag(&dir, &mut |_| {}).expect("recover");
    let n = report.metadata.message_count;
    assert!(n >= 500 - (4096 / 100 + 1), "{n} of 500 kept");
    let times: Vec<u64> = Bag::open(&dir)
        .expect("open")
        .messages(MessageFilter::default())
        .expect("messages")
        .map(|m| m.expect("message").log_time_ns)
        .collect();
    assert_eq!(times, (0..n).map(|i| 1_000_000_000 + i * 1_000_000).collect::<Vec<_>>(), "a gapless prefix");
}
