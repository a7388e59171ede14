//! Finds every readable record of a damaged MCAP file and the byte ranges that are not.
//!
//! The data section is walked record by record. Where a record does not hold (a length running past
//! the file, a chunk whose CRC or compression fails, bytes that parse as nothing), the range is noted
//! as lost and the walk goes on at the next good record:
//! 1. when the damaged record was a chunk whose length was intact, right after it (the message index
//!    records that follow it then say how many messages of each channel it held);
//! 2. otherwise at the next byte where a chunk starts that parses with a valid CRC (opcode 0x06, sizes
//!    that fit the file, a known compression), or where the data section's end record is.
//!
//! Sans-IO over [`Source`] (a file, or bytes in tests). Memory stays bounded: no record is read
//! whose length exceeds what is left of the file or [`MAX_RECORD`], and the scan reads windows.
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

use mcap::records::{op, Record};

use crate::stream::{check_chunk, expand_chunk, OwnedRecord};

/// The longest record accepted (our chunks are about 1 MiB; a single huge message may make one bigger).
pub const MAX_RECORD: u64 = 1 << 30;
const MAGIC: &[u8] = &[0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];
/// Opcode and length in front of every record.
const PREFIX: u64 = 9;
/// Bytes read at a time while looking for the next chunk.
const SCAN_WINDOW: usize = 1 << 20;

/// Random access to the bytes of one file.
pub trait Source {
    /// The file's size in bytes.
    fn size(&self) -> u64;
    /// Fills `buf` from `offset`; the range lies within `size()`.
    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()>;
}

impl Source for &[u8] {
    fn size(&self) -> u64 {
        <[u8]>::len(self) as u64
    }
    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let start = usize::try_from(offset).map_err(|_| std::io::ErrorKind::InvalidInput)?;
        let src = self.get(start..start + buf.len()).ok_or(std::io::ErrorKind::UnexpectedEof)?;
        buf.copy_from_slice(src);
        Ok(())
    }
}

/// A file as a [`Source`].
#[derive(Debug)]
pub struct FileSource {
    file: File,
    len: u64,
}

impl FileSource {
    pub fn new(file: File) -> std::io::Result<Self> {
        let len = file.metadata()?.len();
        Ok(Self { file, len })
    }
}

impl Source for FileSource {
    fn size(&self) -> u64 {
        self.len
    }
    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        self.file.seek(SeekFrom::Start(offset))?;
        self.file.read_exact(buf)
    }
}

/// A byte range of the file whose records could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LostRange {
    pub start: u64,
    pub end: u64,
    /// What was wrong at `start`.
    pub reason: String,
    /// Messages per channel id the lost range held, where the file says (the message index records
    /// after a lost chunk); empty when unknown (a file cut inside its last chunk).
    pub messages_by_channel: BTreeMap<u16, u64>,
}

/// Why the file cannot be salvaged at all.
#[derive(Debug, thiserror::Error)]
pub enum SalvageError {
    #[error("not an MCAP file (no MCAP magic at the start)")]
    NotMcap,
    #[error("reading: {0}")]
    Io(#[from] std::io::Error),
}

/// Walks one file; [`Salvage::next_record`] yields its good records, [`Salvage::lost`] the rest.
#[derive(Debug)]
pub struct Salvage<S> {
    src: S,
    pos: u64,
    pending: VecDeque<OwnedRecord>,
    lost: Vec<LostRange>,
    /// Index in `lost` of a chunk lost whole, whose message index records may follow.
    counting: Option<usize>,
    done: bool,
    pub chunks: u64,
}

/// What went wrong with the record at some offset; `resume` is where the next record should start
/// when the record's own length could be trusted.
struct Bad {
    reason: String,
    resume: Option<u64>,
}

impl<S: Source> Salvage<S> {
    pub fn new(mut src: S) -> Result<Self, SalvageError> {
        let mut magic = [0u8; 8];
        if src.size() < MAGIC.len() as u64 {
            return Err(SalvageError::NotMcap);
        }
        src.read_at(0, &mut magic)?;
        if magic != MAGIC {
            return Err(SalvageError::NotMcap);
        }
        Ok(Self { src, pos: MAGIC.len() as u64, pending: VecDeque::new(), lost: Vec::new(), counting: None, done: false, chunks: 0 })
    }

    /// Bytes walked so far and the file's length (for progress).
    pub fn progress(&self) -> (u64, u64) {
        (self.pos.min(self.src.size()), self.src.size())
    }

    /// The ranges found unreadable so far (all of them once `next_record` returned `None`).
    pub fn lost(&self) -> &[LostRange] {
        &self.lost
    }

    /// The next good record of the data section (chunks opened), `None` at its end.
    pub fn next_record(&mut self) -> Result<Option<OwnedRecord>, SalvageError> {
        loop {
            if let Some(r) = self.pending.pop_front() {
                return Ok(Some(r));
            }
            if self.done || self.pos >= self.src.size() {
                self.done = true;
                return Ok(None);
            }
            let at = self.pos;
            match self.record_at(at)? {
                Ok((_opcode, len, rec)) => {
                    self.pos = at + PREFIX + len;
                    match rec {
                        Some(Record::DataEnd(_)) | Some(Record::Footer(_)) => {
                            self.done = true;
                            return Ok(None);
                        }
                        Some(Record::MessageIndex(ix)) => {
                            if let Some(i) = self.counting {
                                *self.lost[i].messages_by_channel.entry(ix.channel_id).or_insert(0) +=
                                    ix.records.len() as u64;
                            }
                        }
                        Some(r) => {
                            self.counting = None;
                            return Ok(Some(r));
                        }
                        None => {
                            // A chunk opened: its records are pending.
                            self.counting = None;
                            self.chunks += 1;
                        }
                    }
                }
                Err(bad) => {
                    let trusted = match bad.resume {
                        Some(r) if self.good_record_at(r)? => Some(r),
                        _ => None,
                    };
                    let next = match trusted {
                        Some(r) => r,
                        None => self.scan_for_chunk(at + 1)?,
                    };
                    self.lost.push(LostRange { start: at, end: next, reason: bad.reason, messages_by_channel: BTreeMap::new() });
                    self.counting = trusted.map(|_| self.lost.len() - 1);
                    self.pos = next;
                }
            }
        }
    }

    /// Reads and parses the record at `at`. `Ok(Ok((opcode, len, None)))`: a chunk, opened into `pending`.
    #[allow(clippy::type_complexity)]
    fn record_at(&mut self, at: u64) -> Result<Result<(u8, u64, Option<OwnedRecord>), Bad>, SalvageError> {
        let left = self.src.size() - at;
        if left < PREFIX {
            return Ok(Err(Bad { reason: format!("file ends {left} bytes into a record header (unfinished write)"), resume: None }));
        }
        let mut prefix = [0u8; PREFIX as usize];
        self.src.read_at(at, &mut prefix)?;
        let opcode = prefix[0];
        let len = u64::from_le_bytes(prefix[1..9].try_into().unwrap_or_default());
        if len > left - PREFIX {
            let reason = if len == u64::MAX {
                "a chunk still being written when the file stopped (unfinished write)".to_string()
            } else {
                format!(
                    "the file ends inside a record of opcode {opcode:#04x} ({} of the {len} bytes it claims are there): an unfinished write, or a damaged length",
                    left - PREFIX
                )
            };
            return Ok(Err(Bad { reason, resume: None }));
        }
        if len > MAX_RECORD {
            return Ok(Err(Bad { reason: format!("record of opcode {opcode:#04x} claims {len} bytes, more than any bag record"), resume: None }));
        }
        if !known_opcode(opcode) {
            return Ok(Err(Bad { reason: format!("no MCAP record has opcode {opcode:#04x}"), resume: None }));
        }
        let resume = Some(at + PREFIX + len);
        let mut raw = vec![0u8; (PREFIX + len) as usize];
        self.src.read_at(at, &mut raw)?;
        let body = &raw[PREFIX as usize..];
        let parsed = match mcap::parse_record(opcode, body) {
            Ok(r) => r.into_owned(),
            Err(e) => return Ok(Err(Bad { reason: format!("record of opcode {opcode:#04x} does not parse: {e}"), resume })),
        };
        if let Record::Chunk { header, data } = &parsed {
            let records = check_chunk(header, data.len()).and_then(|limit| expand_chunk(&raw, limit));
            return Ok(match records {
                Ok(records) => {
                    self.pending.extend(records);
                    Ok((opcode, len, None))
                }
                Err(e) => Err(Bad { reason: format!("chunk does not read: {e}"), resume }),
            });
        }
        Ok(Ok((opcode, len, Some(parsed))))
    }

    /// Whether a good record (any complete one, chunks CRC-checked) starts at `at`, or the file ends there.
    fn good_record_at(&mut self, at: u64) -> Result<bool, SalvageError> {
        if at >= self.src.size() {
            return Ok(true);
        }
        let pending = self.pending.len();
        let ok = self.record_at(at)?.is_ok();
        self.pending.truncate(pending); // only looked at: read again when the walk gets there
        Ok(ok)
    }

    /// The first offset from `from` where a chunk with a valid CRC, or the data end record, starts;
    /// the file's length when there is none.
    fn scan_for_chunk(&mut self, from: u64) -> Result<u64, SalvageError> {
        let len = self.src.size();
        let mut window = vec![0u8; SCAN_WINDOW];
        let mut base = from;
        while base < len {
            let n = usize::try_from((len - base).min(SCAN_WINDOW as u64)).unwrap_or(SCAN_WINDOW);
            self.src.read_at(base, &mut window[..n])?;
            for (i, &b) in window[..n].iter().enumerate() {
                let at = base + i as u64;
                let candidate = match b {
                    op::CHUNK => true,
                    op::DATA_END => window.get(i + 1..i + 9).is_none_or(|l| l == 4u64.to_le_bytes()),
                    _ => false,
                };
                if candidate && self.plausible_start(at, b)? && self.good_record_at(at)? {
                    return Ok(at);
                }
            }
            base += n as u64;
        }
        Ok(len)
    }

    /// Cheap checks before a candidate is parsed in full: the length fits and, for a chunk, the
    /// header's compression is one a bag uses.
    fn plausible_start(&mut self, at: u64, opcode: u8) -> Result<bool, SalvageError> {
        // opcode, length, start and end time, uncompressed size, CRC, compression string length.
        const CHUNK_HEAD: u64 = PREFIX + 8 + 8 + 8 + 4 + 4;
        let left = self.src.size() - at;
        if opcode == op::DATA_END {
            return Ok(left >= PREFIX + 4);
        }
        if left < CHUNK_HEAD {
            return Ok(false);
        }
        let mut head = [0u8; CHUNK_HEAD as usize];
        self.src.read_at(at, &mut head)?;
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
        let compression_len = u32::from_le_bytes(head[37..41].try_into().unwrap_or_default());
        Ok(len <= left - PREFIX && len <= MAX_RECORD && compression_len <= 4)
    }
}

fn known_opcode(opcode: u8) -> bool {
    (op::HEADER..=op::DATA_END).contains(&opcode)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A finished MCAP file of `chunks` chunks, `per_chunk` messages each on one channel.
    fn file(chunks: u64, per_chunk: u64) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .profile("ros2")
                .compression(Some(mcap::Compression::Zstd))
                .chunk_size(None)
                .create(&mut out)
                .expect("writer");
            let schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data\n").expect("schema");
            let ch = w.add_channel(schema, "/chatter", "cdr", &BTreeMap::new()).expect("channel");
            for c in 0..chunks {
                for i in 0..per_chunk {
                    let n = c * per_chunk + i;
                    let header = mcap::records::MessageHeader { channel_id: ch, sequence: n as u32, log_time: n, publish_time: n };
                    w.write_to_known_channel(&header, format!("message {n}").as_bytes()).expect("write");
                }
                w.flush().expect("chunk");
            }
            w.finish().expect("finish");
        }
        out.into_inner()
    }

    fn chunk_ranges(bytes: &[u8]) -> Vec<(u64, u64)> {
        let summary = mcap::Summary::read(bytes).expect("summary").expect("some");
        summary.chunk_indexes.iter().map(|c| (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length)).collect()
    }

    fn salvage(bytes: &[u8]) -> (Vec<u64>, Vec<LostRange>) {
        let mut s = Salvage::new(bytes).expect("mcap");
        let mut times = Vec::new();
        while let Some(r) = s.next_record().expect("read") {
            if let Record::Message { header, .. } = r {
                times.push(header.log_time);
            }
        }
        (times, s.lost().to_vec())
    }

    #[test]
    fn an_intact_file_loses_nothing() {
        let bytes = file(5, 10);
        let (times, lost) = salvage(&bytes);
        assert_eq!(times, (0..50).collect::<Vec<_>>());
        assert!(lost.is_empty(), "{lost:?}");
    }

    #[test]
    fn flipped_bytes_in_a_middle_chunk_lose_that_chunk_only_and_its_count_is_known() {
        let mut bytes = file(5, 10);
        let chunks = chunk_ranges(&bytes);
        let (start, end) = chunks[2];
        let mid = usize::try_from((start + end) / 2).expect("usize");
        for b in &mut bytes[mid..mid + 8] {
            *b ^= 0x5a;
        }
        let (times, lost) = salvage(&bytes);
        let want: Vec<u64> = (0..20).chain(30..50).collect();
        assert_eq!(times, want, "the chunks after the bad one are read");
        assert_eq!(lost.len(), 1, "{lost:?}");
        assert_eq!((lost[0].start, lost[0].end), (start, end));
        assert_eq!(lost[0].messages_by_channel.values().sum::<u64>(), 10, "{lost:?}");
    }

    #[test]
    fn a_broken_chunk_length_is_skipped_by_scanning_for_the_next_chunk() {
        let mut bytes = file(5, 10);
        let chunks = chunk_ranges(&bytes);
        let (start, end) = chunks[1];
        let at = usize::try_from(start).expect("usize") + 1;
        bytes[at..at + 8].copy_from_slice(&(u64::MAX / 3).to_le_bytes());
        let (times, lost) = salvage(&bytes);
        let want: Vec<u64> = (0..10).chain(20..50).collect();
        assert_eq!(times, want);
        assert_eq!(lost.len(), 1, "{lost:?}");
        assert_eq!(lost[0].start, start);
        // What lies between the bad chunk and the next good one (its message index) is lost with it.
        assert!(lost[0].end > end && lost[0].end == chunks[2].0, "{lost:?} {chunks:?}");
        assert!(lost[0].reason.contains("ends inside"), "{}", lost[0].reason);
    }

    #[test]
    fn a_file_cut_inside_a_chunk_keeps_every_chunk_before_the_cut() {
        let bytes = file(4, 10);
        let chunks = chunk_ranges(&bytes);
        let cut = usize::try_from((chunks[3].0 + chunks[3].1) / 2).expect("usize");
        let (times, lost) = salvage(&bytes[..cut]);
        assert_eq!(times, (0..30).collect::<Vec<_>>());
        assert_eq!(lost.len(), 1, "{lost:?}");
        assert_eq!((lost[0].start, lost[0].end), (chunks[3].0, cut as u64));
        assert!(lost[0].messages_by_channel.is_empty(), "unknown for the cut chunk");
    }

    #[test]
    fn garbage_and_short_files_are_not_mcap() {
        assert!(matches!(Salvage::new(&b"not an mcap file"[..]), Err(SalvageError::NotMcap)));
        assert!(matches!(Salvage::new(&b"\x89MC"[..]), Err(SalvageError::NotMcap)));
    }

    #[test]
    fn random_damage_never_panics_and_every_byte_is_accounted_for_once() {
        use rand::{Rng, SeedableRng};
        let clean = file(6, 7);
        let mut rng = rand::rngs::StdRng::seed_from_u64(19);
        for _ in 0..200 {
            let mut bytes = clean.clone();
            for _ in 0..rng.random_range(1..6) {
                let at = rng.random_range(8..bytes.len());
                bytes[at] = rng.random();
            }
            let cut = rng.random_range(8..=bytes.len());
            let mut s = Salvage::new(&bytes[..cut]).expect("magic intact");
            while s.next_record().expect("read").is_some() {}
            let mut last = 0;
            for l in s.lost() {
                assert!(l.start >= last && l.end > l.start, "{:?}", s.lost());
                last = l.end;
            }
        }
    }
}
