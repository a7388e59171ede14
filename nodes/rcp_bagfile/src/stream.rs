//! Streams the records of one MCAP file from disk, whole chunks only, with bounded memory.
//!
//! Chunks are taken whole (never a half-written one), decompressed and CRC-checked, then their records
//! are handed out one by one. So after a hard kill the reader yields exactly the chunks that were
//! completely written, then reports [`BagError::Truncated`]. Reads are capped by the bytes left in
//! the file, so a corrupt length field cannot make us allocate more than the file holds.
use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{io_err, BagError, Result};

const READ_STEP: usize = 1024 * 1024;

/// One record of the data section, chunks already opened.
pub(crate) type OwnedRecord = Record<'static>;

pub(crate) struct RecordStream {
    path: PathBuf,
    file: BufReader<File>,
    file_len: u64,
    fed: u64,
    reader: LinearReader,
    pending: VecDeque<OwnedRecord>,
    /// Set once the data section ended (DataEnd seen) or an error was reported.
    done: bool,
    /// Bytes of the file known to hold complete records (end of the last whole record or chunk).
    pub(crate) good_bytes_hint: u64,
    pub(crate) chunks: u64,
    /// When false, chunks are skipped unopened (for a quick look at channels and metadata records).
    pub(crate) expand_chunks: bool,
    /// The last chunk record as read, opcode and length included.
    last_raw: Vec<u8>,
}

impl std::fmt::Debug for RecordStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordStream").field("path", &self.path).finish_non_exhaustive()
    }
}

impl RecordStream {
    pub(crate) fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(io_err(path))?;
        let file_len = file.metadata().map_err(io_err(path))?.len();
        let opts = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_end_magic(false)
            .with_record_length_limit(usize::try_from(file_len).unwrap_or(usize::MAX));
        Ok(Self {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(256 * 1024, file),
            file_len,
            fed: 0,
            reader: LinearReader::new_with_options(opts),
            pending: VecDeque::new(),
            done: false,
            good_bytes_hint: 0,
            chunks: 0,
            expand_chunks: true,
            last_raw: Vec::new(),
        })
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    fn mcap_err(&self, source: mcap::McapError) -> BagError {
        match source {
            // A record longer than the file is one still being written: the MCAP writer puts a
            // placeholder length (u64::MAX) on the open chunk and fixes it when the chunk ends.
            mcap::McapError::UnexpectedEof => BagError::Truncated {
                path: self.path.clone(),
                offset: self.file_len,
            },
            mcap::McapError::RecordTooLarge { len, .. } if len > self.file_len => BagError::Truncated {
                path: self.path.clone(),
                offset: self.good_bytes_hint,
            },
            source => BagError::Mcap {
                path: self.path.clone(),
                offset: self.fed,
                source,
            },
        }
    }

    /// The next record, `None` at the end of the data section.
    pub(crate) fn next_record(&mut self) -> Option<Result<OwnedRecord>> {
        loop {
            if let Some(r) = self.pending.pop_front() {
                return Some(Ok(r));
            }
            if self.done {
                return None;
            }
            match self.next_file_record() {
                Ok(Some(Record::Chunk { .. })) if !self.expand_chunks => self.chunks += 1,
                Ok(Some(Record::Chunk { header, data })) => {
                    let expanded = check_chunk(&header, data.len())
                        .and_then(|limit| expand_chunk(&self.last_raw, limit))
                        .map_err(|e| self.mcap_err(e));
                    match expanded {
                        Ok(records) => {
                            self.chunks += 1;
                            self.pending.extend(records);
                        }
                        Err(e) => {
                            self.done = true;
                            return Some(Err(e));
                        }
                    }
                }
                Ok(Some(Record::DataEnd(_))) | Ok(None) => {
                    self.done = true;
                    return None;
                }
                Ok(Some(r)) => return Some(Ok(r)),
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }

    fn next_file_record(&mut self) -> Result<Option<OwnedRecord>> {
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(None),
                Some(Err(e)) => return Err(self.mcap_err(e)),
                Some(Ok(ev)) => ev,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let left = self.file_len.saturating_sub(self.fed);
                    let n = need.min(READ_STEP).min(usize::try_from(left).unwrap_or(usize::MAX));
                    let buf = self.reader.insert(n);
                    let got = read_fully(&mut self.file, buf).map_err(io_err(&self.path))?;
                    self.fed += got as u64;
                    self.reader.notify_read(got);
                }
                LinearReadEvent::Record { data, opcode } => {
                    if opcode == mcap::records::op::CHUNK {
                        // Kept raw: the chunk is re-read by a reader of its own, which bounds the
                        // records inside it (see `expand_chunk`).
                        self.last_raw.clear();
                        self.last_raw.push(opcode);
                        self.last_raw.extend_from_slice(&(data.len() as u64).to_le_bytes());
                        self.last_raw.extend_from_slice(data);
                    }
                    let rec = mcap::parse_record(opcode, data).map(Record::into_owned);
                    // Everything fed so far minus what the reader still buffers is not exposed; the
                    // position after a whole record is a good enough hint for error messages.
                    self.good_bytes_hint = self.fed;
                    return rec.map(Some).map_err(|e| self.mcap_err(e));
                }
            }
        }
    }
}

/// The largest chunk we agree to decompress. The chunk header's sizes are untrusted, and the
/// decompressor allocates the uncompressed size up front; our own chunks are about 1 MiB (more only
/// for single messages larger than that).
const MAX_UNCOMPRESSED_CHUNK: u64 = 1 << 30;

/// However well data compresses, a chunk's claimed uncompressed size beyond this many times its
/// compressed size (plus [`MIN_RATIO_ALLOWANCE`]) is taken for a damaged or crafted header, so that a
/// few bytes of file cannot make the decompressor allocate a gigabyte.
const MAX_COMPRESSION_RATIO: u64 = 1024;
const MIN_RATIO_ALLOWANCE: u64 = 16 * 1024 * 1024;

/// Checks a chunk's claimed sizes; gives the record length limit to read its contents with.
pub(crate) fn check_chunk(header: &mcap::records::ChunkHeader, data_len: usize) -> mcap::McapResult<usize> {
    let ratio_limit = (data_len as u64).saturating_mul(MAX_COMPRESSION_RATIO).saturating_add(MIN_RATIO_ALLOWANCE);
    let too_big = header.uncompressed_size > MAX_UNCOMPRESSED_CHUNK
        || header.uncompressed_size > ratio_limit
        || header.compressed_size > data_len as u64
        || (header.compression.is_empty() && header.uncompressed_size != header.compressed_size);
    if too_big {
        return Err(mcap::McapError::ChunkTooLarge(header.uncompressed_size));
    }
    Ok(usize::try_from(header.uncompressed_size.max(data_len as u64)).unwrap_or(usize::MAX))
}

/// Decompresses one whole chunk record (`raw`: opcode, length, body) and parses the records in it.
/// A reader of its own with a record length limit, because `mcap::read::ChunkReader` trusts the
/// lengths of the records inside the chunk and would try to allocate whatever a corrupt one says.
pub(crate) fn expand_chunk(raw: &[u8], limit: usize) -> mcap::McapResult<Vec<OwnedRecord>> {
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(limit.max(raw.len()));
    let mut reader = LinearReader::new_with_options(opts);
    reader.insert(raw.len()).copy_from_slice(raw);
    reader.notify_read(raw.len());
    let mut fed_eof = false;
    let mut out = Vec::new();
    while let Some(ev) = reader.next_event() {
        match ev? {
            LinearReadEvent::ReadRequest(_) if fed_eof => return Err(mcap::McapError::UnexpectedEoc),
            LinearReadEvent::ReadRequest(_) => {
                fed_eof = true;
                reader.notify_read(0);
            }
            LinearReadEvent::Record { data, opcode } => out.push(mcap::parse_record(opcode, data)?.into_owned()),
        }
    }
    Ok(out)
}

fn read_fully(file: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut total = 0;
    while total < buf.len() {
        match file.read(&mut buf[total..]) {
            Ok(0) => break,
            Ok(n) => total += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(total)
}
