//! Corrupt or foreign input gives typed errors, never a panic.
use proptest::prelude::*;
use rcp_bagfile::{recover_bag, Bag, BagError, FileStats, MessageFilter, WriterOptions};

use crate::common::*;

/// Runs every reading entry point over a directory holding `bytes` as its only MCAP file.
fn read_everything(bytes: &[u8]) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    std::fs::create_dir(&dir).expect("dir");
    std::fs::write(dir.join("bag_0.mcap"), bytes).expect("write");
    let _ = FileStats::read(&dir.join("bag_0.mcap"));
    if let Ok(bag) = Bag::open(&dir) {
        let _ = bag.info();
        let _ = bag.sessions();
        if let Ok(msgs) = bag.messages(MessageFilter::default()) {
            for m in msgs.take(100_000) {
                let _ = m;
            }
        }
    }
    let _ = recover_bag(&dir, &mut |_| {});
}

fn valid_file() -> Vec<u8> {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("v");
    let mut w = new_writer(&dir, WriterOptions { chunk_size_bytes: 512, ..WriterOptions::default() });
    write_chatter(&mut w, 1_000, 200);
    w.session_event(rcp_bagfile::SessionEvent::Begin { session_id: 1, profile: "p".into(), time_ns: 5 }).expect("s");
    w.finish().expect("finish");
    std::fs::read(dir.join("v_0.mcap")).expect("read")
}

#[test]
fn garbage_is_not_a_bag() {
    let tmp = tempfile::tempdir().expect("tmp");
    let f = tmp.path().join("x_0.mcap");
    std::fs::write(&f, b"definitely not an mcap file, just text").expect("write");
    let err = FileStats::read(&f).expect_err("garbage");
    assert!(matches!(err, BagError::Mcap { .. }), "{err}");
    assert!(matches!(Bag::open(&tmp.path().join("missing")), Err(BagError::NotABag { .. })));
}

#[test]
fn a_bad_metadata_yaml_is_named() {
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::write(tmp.path().join("metadata.yaml"), "rosbag2_bagfile_information: {version: }").expect("write");
    assert!(matches!(Bag::open(tmp.path()), Err(BagError::Metadata { .. })));
}

#[test]
fn a_non_ros2_profile_is_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let f = tmp.path().join("other.mcap");
    let mut w = mcap::WriteOptions::new().profile("ros1").create(std::io::BufWriter::new(std::fs::File::create(&f).expect("f"))).expect("w");
    w.finish().expect("finish");
    drop(w);
    assert!(matches!(FileStats::read(&f), Err(BagError::WrongProfile { .. })));
}

#[test]
fn a_flipped_chunk_byte_is_a_crc_error() {
    let mut file = valid_file();
    let summary = mcap::Summary::read(&file).expect("summary").expect("some");
    let ci = &summary.chunk_indexes[1];
    let at = (ci.chunk_start_offset + ci.chunk_length - 4) as usize;
    file[at] ^= 0xff;
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::write(tmp.path().join("b_0.mcap"), &file).expect("write");
    let r: Result<Vec<_>, _> = Bag::open(tmp.path()).expect("open").messages(MessageFilter::default()).expect("m").collect();
    assert!(matches!(r, Err(BagError::Mcap { .. })), "{r:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        read_everything(&bytes);
        let mut with_magic = vec![0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];
        with_magic.extend_from_slice(&bytes);
        read_everything(&with_magic);
    }

    #[test]
    fn damaged_valid_files_never_panic(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let mut file = valid_file();
        for (i, b) in flips {
            let at = i.index(file.len());
            file[at] ^= b | 1;
        }
        read_everything(&file);
    }
}

/// Offsets of the records with `opcode` in the summary section of a finished file.
fn summary_records(file: &[u8], opcode: u8) -> Vec<usize> {
    let footer = file.len() - 8 - 29;
    let start = u64::from_le_bytes(file[footer + 9..footer + 17].try_into().expect("8 bytes")) as usize;
    let mut out = Vec::new();
    let mut pos = start;
    while pos + 9 <= footer {
        let len = u64::from_le_bytes(file[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        if file[pos] == opcode {
            out.push(pos);
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn issue_19_a_crafted_metadata_index_length_is_an_error_not_an_allocation() {
    let mut file = valid_file();
    let indexes = summary_records(&file, 0x0d);
    assert!(!indexes.is_empty());
    for pos in indexes {
        // Metadata index: offset u64, then length u64. 2^62 bytes would abort the process if allocated.
        file[pos + 17..pos + 25].copy_from_slice(&(1u64 << 62).to_le_bytes());
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let f = tmp.path().join("b_0.mcap");
    std::fs::write(&f, &file).expect("write");
    let err = FileStats::read(&f).expect_err("crafted length");
    assert!(matches!(err, BagError::LengthBeyondFile { len, .. } if len == 1 << 62), "{err}");
    assert!(err.to_string().contains("metadata index"), "{err}");
}

#[test]
fn issue_19_a_chunk_claiming_far_more_than_it_can_hold_is_refused() {
    let mut file = valid_file();
    let summary = mcap::Summary::read(&file).expect("summary").expect("some");
    let pos = summary.chunk_indexes[0].chunk_start_offset as usize;
    // Chunk: opcode, length, start time, end time, then the uncompressed size: a gigabyte in a few bytes.
    file[pos + 25..pos + 33].copy_from_slice(&((1u64 << 30) - 1).to_le_bytes());
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::write(tmp.path().join("b_0.mcap"), &file).expect("write");
    let r: Result<Vec<_>, _> = Bag::open(tmp.path()).expect("open").messages(MessageFilter::default()).expect("m").collect();
    assert!(matches!(r, Err(BagError::Mcap { source: mcap::McapError::ChunkTooLarge(_), .. })), "{r:?}");
}

#[test]
fn issue_19_an_oversized_metadata_yaml_is_refused_by_its_size() {
    let tmp = tempfile::tempdir().expect("tmp");
    let f = std::fs::File::create(tmp.path().join("metadata.yaml")).expect("create");
    f.set_len(rcp_bagfile::metadata::MAX_METADATA_BYTES + 1).expect("sparse");
    let err = Bag::open(tmp.path()).expect_err("too large");
    assert!(matches!(err, BagError::MetadataTooLarge { .. }), "{err}");
}
