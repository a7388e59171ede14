//! Where held payloads live: in RAM up to a byte budget, then in append-only segment files on disk.
//!
//! The bound is explicit: at most `memory_bytes` of payload in RAM, at most `max_messages` index
//! entries (about 80 B each, the heap rounding its capacity up to a power of two), at most
//! `spill.max_bytes` on disk. So RAM <= memory_bytes + 80 B x next_power_of_two(max_messages):
//! with the defaults 64 MiB + 168 MiB. A message that fits none of them
//! is refused and counted by the link as an overflow drop. A 20-minute delay at full telemetry rate
//! (1 kHz x 1 kB) holds 1.2 GB in 1.2 M messages: the default budgets keep 64 MiB of it in RAM and
//! the rest on disk. A segment file is deleted as soon as every message in it was taken, so disk use follows
//! what is in flight, not what ever passed.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

/// Makes segment file names unique among the links of one process.
static NEXT_STORE_ID: AtomicU64 = AtomicU64::new(0);

/// Spilling to disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpillConfig {
    /// Directory of the segment files (created if missing).
    pub dir: PathBuf,
    /// Bytes on disk at most, all segments of one direction together.
    pub max_bytes: u64,
    /// A new segment file is started once the current one holds this many bytes.
    pub segment_bytes: u64,
}

/// Bounds of one direction's store.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoreConfig {
    /// Payload bytes kept in RAM at most.
    pub memory_bytes: u64,
    /// Messages held at most (each costs one index entry in RAM).
    pub max_messages: usize,
    /// Where payloads go once `memory_bytes` is used; `None`: refused instead.
    #[serde(default)]
    pub spill: Option<SpillConfig>,
}

impl StoreConfig {
    pub fn memory_only(memory_bytes: u64, max_messages: usize) -> Self {
        Self { memory_bytes, max_messages, spill: None }
    }
}

impl Default for StoreConfig {
    fn default() -> Self {
        Self {
            memory_bytes: 64 << 20,
            max_messages: 2_000_000,
            spill: Some(SpillConfig {
                dir: std::env::temp_dir().join("delay_relay"),
                max_bytes: 8 << 30,
                segment_bytes: 64 << 20,
            }),
        }
    }
}

/// A store operation that failed on disk.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("creating spill directory {path}: {source}")]
    CreateDir { path: PathBuf, source: std::io::Error },
    #[error("spill segment {path}: {source}")]
    Segment { path: PathBuf, source: std::io::Error },
    #[error("message of {len} bytes is larger than a spill location can address")]
    TooLarge { len: usize },
}

/// Where one held payload is.
#[derive(Debug)]
pub(crate) enum Loc {
    Memory(Vec<u8>),
    Disk { segment: u64, offset: u64, len: u32 },
}

#[derive(Debug)]
struct Segment {
    file: File,
    path: PathBuf,
    written: u64,
    live: u64,
}

/// What the store holds now.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StoreUsage {
    pub messages: u64,
    pub memory_bytes: u64,
    /// Bytes of the segment files on disk (including taken messages in not yet deleted segments).
    pub spilled_bytes: u64,
}

#[derive(Debug)]
pub(crate) struct Store {
    config: StoreConfig,
    id: u64,
    usage: StoreUsage,
    segments: BTreeMap<u64, Segment>,
    current: u64,
}

impl Store {
    pub(crate) fn new(config: StoreConfig) -> Result<Self, StoreError> {
        if let Some(spill) = &config.spill {
            std::fs::create_dir_all(&spill.dir)
                .map_err(|source| StoreError::CreateDir { path: spill.dir.clone(), source })?;
        }
        Ok(Self {
            config,
            id: NEXT_STORE_ID.fetch_add(1, Ordering::Relaxed),
            usage: StoreUsage::default(),
            segments: BTreeMap::new(),
            current: 0,
        })
    }

    pub(crate) fn usage(&self) -> StoreUsage {
        self.usage
    }

    /// Keeps `bytes`; `Ok(None)` when every bound is reached.
    pub(crate) fn put(&mut self, bytes: &[u8]) -> Result<Option<Loc>, StoreError> {
        if self.usage.messages >= self.config.max_messages as u64 {
            return Ok(None);
        }
        let len = bytes.len() as u64;
        if self.usage.memory_bytes + len <= self.config.memory_bytes {
            self.usage.memory_bytes += len;
            self.usage.messages += 1;
            return Ok(Some(Loc::Memory(bytes.to_vec())));
        }
        let Some(spill) = self.config.spill.clone() else { return Ok(None) };
        if self.usage.spilled_bytes + len > spill.max_bytes {
            return Ok(None);
        }
        let len32 = u32::try_from(bytes.len()).map_err(|_| StoreError::TooLarge { len: bytes.len() })?;
        let needs_new = self.segments.get(&self.current).is_none_or(|s| s.written >= spill.segment_bytes);
        if needs_new {
            self.current += 1;
            let path = spill.dir.join(format!("link-{}-{}-{}.seg", std::process::id(), self.id, self.current));
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .open(&path)
                .map_err(|source| StoreError::Segment { path: path.clone(), source })?;
            self.segments.insert(self.current, Segment { file, path, written: 0, live: 0 });
        }
        let segment = self.current;
        let Some(seg) = self.segments.get_mut(&segment) else { return Ok(None) };
        let offset = seg.written;
        seg.file
            .write_all_at(bytes, offset)
            .map_err(|source| StoreError::Segment { path: seg.path.clone(), source })?;
        seg.written += len;
        seg.live += 1;
        self.usage.spilled_bytes += len;
        self.usage.messages += 1;
        Ok(Some(Loc::Disk { segment, offset, len: len32 }))
    }

    /// Gives back a payload and frees its place.
    pub(crate) fn take(&mut self, loc: Loc) -> Result<Vec<u8>, StoreError> {
        self.usage.messages = self.usage.messages.saturating_sub(1);
        match loc {
            Loc::Memory(bytes) => {
                self.usage.memory_bytes -= bytes.len() as u64;
                Ok(bytes)
            }
            Loc::Disk { segment, offset, len } => {
                let Some(seg) = self.segments.get_mut(&segment) else {
                    return Err(StoreError::Segment {
                        path: PathBuf::from(format!("segment {segment}")),
                        source: std::io::Error::from(std::io::ErrorKind::NotFound),
                    });
                };
                let mut buf = vec![0u8; len as usize];
                let read = seg.file.read_exact_at(&mut buf, offset);
                seg.live -= 1;
                if seg.live == 0 {
                    self.release_segment(segment);
                }
                read.map_err(|source| StoreError::Segment { path: self.segment_path(segment), source })?;
                Ok(buf)
            }
        }
    }

    fn segment_path(&self, segment: u64) -> PathBuf {
        self.segments.get(&segment).map_or_else(|| PathBuf::from(format!("segment {segment}")), |s| s.path.clone())
    }

    /// An empty segment gives its disk space back: the current one is truncated and reused,
    /// an older one deleted.
    fn release_segment(&mut self, segment: u64) {
        if segment == self.current {
            if let Some(seg) = self.segments.get_mut(&segment) {
                if seg.file.set_len(0).is_ok() {
                    self.usage.spilled_bytes -= seg.written;
                    seg.written = 0;
                }
            }
        } else if let Some(seg) = self.segments.remove(&segment) {
            self.usage.spilled_bytes -= seg.written;
            remove_quietly(&seg.path);
        }
    }
}

fn remove_quietly(path: &Path) {
    // A segment that cannot be removed only costs disk space until the directory is cleaned.
    let _ = std::fs::remove_file(path);
}

impl Drop for Store {
    fn drop(&mut self) {
        for seg in self.segments.values() {
            remove_quietly(&seg.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spill_store(dir: &Path, memory_bytes: u64, max_bytes: u64, segment_bytes: u64) -> Store {
        Store::new(StoreConfig {
            memory_bytes,
            max_messages: 1_000_000,
            spill: Some(SpillConfig { dir: dir.to_path_buf(), max_bytes, segment_bytes }),
        })
        .expect("store")
    }

    fn files_in(dir: &Path) -> usize {
        std::fs::read_dir(dir).map(|d| d.count()).unwrap_or(0)
    }

    #[test]
    fn spills_beyond_memory_and_reads_back_exactly() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut s = spill_store(dir.path(), 100, 1 << 20, 256);
        let payloads: Vec<Vec<u8>> = (0..50u8).map(|i| vec![i; 40]).collect();
        let locs: Vec<Loc> = payloads.iter().map(|p| s.put(p).expect("io").expect("room")).collect();
        // 2 x 40 B fit in 100 B of RAM, the rest went to disk in 256 B segments.
        assert_eq!(s.usage().memory_bytes, 80);
        assert_eq!(s.usage().spilled_bytes, 48 * 40);
        assert!(files_in(dir.path()) >= 7);
        for (loc, p) in locs.into_iter().zip(&payloads) {
            assert_eq!(&s.take(loc).expect("read back"), p);
        }
        assert_eq!(s.usage(), StoreUsage::default());
        // Emptied segments are gone; the current one is truncated.
        assert_eq!(files_in(dir.path()), 1);
        drop(s);
        assert_eq!(files_in(dir.path()), 0);
    }

    #[test]
    fn refuses_beyond_every_bound() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut s = spill_store(dir.path(), 10, 25, 1000);
        assert!(s.put(&[1; 10]).expect("io").is_some()); // RAM
        assert!(s.put(&[2; 20]).expect("io").is_some()); // disk
        assert!(s.put(&[3; 10]).expect("io").is_none()); // disk would pass 25 B
        let mut m = Store::new(StoreConfig::memory_only(100, 2)).expect("store");
        assert!(m.put(b"a").expect("io").is_some());
        assert!(m.put(b"b").expect("io").is_some());
        assert!(m.put(b"c").expect("io").is_none()); // message bound
    }
}
