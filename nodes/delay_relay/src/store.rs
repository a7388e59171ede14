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
//!
//! The segment files hold what operators and the robot said, so they live in a private directory: mode 0700,
//! owned by the relay's user, never a symlink (a fixed shared path in /tmp could be taken over or read by
//! another user first). Segments are mode 0600 and named `link-<pid>-<run>-<store>-<n>.seg`; a store that
//! opens the directory removes the segments of runs that are over (a relay killed hard leaves its own behind),
//! and leaves those of relays still running alone.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::os::unix::fs::{DirBuilderExt as _, FileExt, MetadataExt as _, OpenOptionsExt as _, PermissionsExt as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

/// Makes segment file names unique among the links of one process.
static NEXT_STORE_ID: AtomicU64 = AtomicU64::new(0);

/// Mode of the spill directory: the relay's user only.
pub const SPILL_DIR_MODE: u32 = 0o700;
/// Mode of a segment file.
pub const SEGMENT_MODE: u32 = 0o600;

/// Spilling to disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpillConfig {
    /// Directory of the segment files, created mode 0700 if missing (and made 0700 if it is the relay user's
    /// but open to others); `None`: [`default_spill_dir`].
    #[serde(default)]
    pub dir: Option<PathBuf>,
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
                dir: None,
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
    #[error("spill directory {path} is not private: {reason} (set store.spill.dir to a directory of your own)")]
    NotPrivate { path: PathBuf, reason: String },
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
    /// Where segments go, when the config spills.
    spill_dir: PathBuf,
    id: u64,
    usage: StoreUsage,
    segments: BTreeMap<u64, Segment>,
    current: u64,
}

impl Store {
    pub(crate) fn new(config: StoreConfig) -> Result<Self, StoreError> {
        let spill_dir = config.spill.as_ref().and_then(|s| s.dir.clone()).unwrap_or_else(default_spill_dir);
        if config.spill.is_some() {
            open_private_dir(&spill_dir)?;
            let removed = remove_stale_segments(&spill_dir);
            if removed > 0 {
                tracing::info!(dir = %spill_dir.display(), removed, "removed spill segments of earlier runs");
            }
        }
        Ok(Self {
            config,
            spill_dir,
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
            let path = self.spill_dir.join(segment_name(self.id, self.current));
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create_new(true)
                .mode(SEGMENT_MODE)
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

/// The spill directory when the config names none: `<temp dir>/delay_relay-<uid>`, private to the relay's
/// user ([`open_private_dir`]). Not `$XDG_RUNTIME_DIR`: that is a small RAM-backed tmpfs, and the spill is
/// what does not fit in RAM.
pub fn default_spill_dir() -> PathBuf {
    std::env::temp_dir().join(format!("delay_relay-{}", nix::unistd::geteuid()))
}

/// Creates `dir` (and missing parents) mode 0700, or checks the one there: a directory, not a symlink, owned
/// by this process's user, and made 0700 if it was open to others.
pub fn open_private_dir(dir: &Path) -> Result<(), StoreError> {
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(SPILL_DIR_MODE)
        .create(dir)
        .map_err(|source| StoreError::CreateDir { path: dir.to_path_buf(), source })?;
    let not_private = |reason: String| StoreError::NotPrivate { path: dir.to_path_buf(), reason };
    let meta = std::fs::symlink_metadata(dir).map_err(|source| StoreError::CreateDir { path: dir.to_path_buf(), source })?;
    if meta.file_type().is_symlink() {
        return Err(not_private("it is a symlink".into()));
    }
    if !meta.is_dir() {
        return Err(not_private("it is not a directory".into()));
    }
    let me = nix::unistd::geteuid().as_raw();
    if meta.uid() != me {
        return Err(not_private(format!("it belongs to uid {}, not to this user (uid {me})", meta.uid())));
    }
    if meta.mode() & 0o777 != SPILL_DIR_MODE {
        tracing::warn!(dir = %dir.display(), mode = format!("{:o}", meta.mode() & 0o777), "spill directory made private (0700)");
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(SPILL_DIR_MODE))
            .map_err(|source| StoreError::CreateDir { path: dir.to_path_buf(), source })?;
    }
    Ok(())
}

/// This run's tag in segment names: a process id alone names an earlier run again once the id is reused (a
/// relay that is always pid 1 in its container).
fn run_id() -> u64 {
    static RUN: OnceLock<u64> = OnceLock::new();
    *RUN.get_or_init(rand::random)
}

fn segment_name(store: u64, segment: u64) -> String {
    format!("link-{}-{:016x}-{store}-{segment}.seg", std::process::id(), run_id())
}

/// Whether the segment file `name` belongs to a run that is over: one whose process is gone, or an earlier run
/// of this process id. `None`: not a segment name (left alone). Older relays named segments
/// `link-<pid>-<store>-<n>.seg`, without the run.
fn is_stale_segment(name: &str, my_pid: u32, my_run: &str, alive: impl Fn(u32) -> bool) -> Option<bool> {
    let parts: Vec<&str> = name.strip_prefix("link-")?.strip_suffix(".seg")?.split('-').collect();
    let pid: u32 = parts.first()?.parse().ok()?;
    let this_run = match parts.as_slice() {
        [_, run, store, n] if run.len() == 16 && [store, n].iter().all(|p| p.parse::<u64>().is_ok()) => *run == my_run,
        [_, store, n] if [store, n].iter().all(|p| p.parse::<u64>().is_ok()) => false,
        _ => return None,
    };
    Some(if pid == my_pid { !this_run } else { !alive(pid) })
}

/// Whether process `pid` exists (signal 0: the check, nothing sent).
fn process_alive(pid: u32) -> bool {
    let Ok(raw) = i32::try_from(pid) else { return false };
    // EPERM: it exists, as another user's.
    raw > 0 && !matches!(nix::sys::signal::kill(nix::unistd::Pid::from_raw(raw), None), Err(nix::errno::Errno::ESRCH))
}

/// Removes the segments of runs that are over from `dir`; returns how many.
fn remove_stale_segments(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let my_run = format!("{:016x}", run_id());
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if is_stale_segment(name, std::process::id(), &my_run, process_alive) == Some(true)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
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
            spill: Some(SpillConfig { dir: Some(dir.to_path_buf()), max_bytes, segment_bytes }),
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

    fn mode_of(path: &Path) -> u32 {
        std::fs::metadata(path).expect("metadata").permissions().mode() & 0o777
    }

    #[test]
    fn the_spill_directory_and_its_segments_are_private() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("runs").join("spill");
        let mut s = spill_store(&dir, 0, 1 << 20, 1000);
        assert_eq!(mode_of(&dir), 0o700);
        assert!(s.put(b"telemetry").expect("io").is_some());
        let segment = std::fs::read_dir(&dir).expect("dir").next().expect("a segment").expect("entry").path();
        assert_eq!(mode_of(&segment), 0o600);
    }

    #[test]
    fn a_spill_directory_open_to_others_is_made_private() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("spill");
        std::fs::create_dir(&dir).expect("mkdir");
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        spill_store(&dir, 0, 1 << 20, 1000);
        assert_eq!(mode_of(&dir), 0o700);
    }

    #[test]
    fn a_symlinked_or_non_directory_spill_path_is_refused() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let target = tmp.path().join("elsewhere");
        std::fs::create_dir(&target).expect("mkdir");
        let link = tmp.path().join("spill");
        std::os::unix::fs::symlink(&target, &link).expect("symlink");
        let err = open_private_dir(&link).expect_err("a symlink is refused");
        assert!(matches!(err, StoreError::NotPrivate { .. }), "{err}");
        assert!(err.to_string().contains("store.spill.dir"), "{err}");
        let file = tmp.path().join("file");
        std::fs::write(&file, b"").expect("file");
        assert!(open_private_dir(&file).is_err());
    }

    #[test]
    fn the_default_spill_directory_is_per_user_not_shared() {
        let dir = default_spill_dir();
        assert_eq!(dir.parent(), Some(std::env::temp_dir().as_path()));
        assert_eq!(dir.file_name().and_then(|n| n.to_str()), Some(format!("delay_relay-{}", nix::unistd::geteuid())).as_deref());
        assert_eq!(StoreConfig::default().spill.and_then(|s| s.dir), None);
    }

    #[test]
    fn stale_segment_names_are_those_of_runs_that_are_over() {
        let run = "00000000000000ab";
        let alive = |pid: u32| pid == 77;
        // This run's own segments, and those of a live process, are kept.
        assert_eq!(is_stale_segment("link-10-00000000000000ab-0-1.seg", 10, run, alive), Some(false));
        assert_eq!(is_stale_segment("link-77-00000000000000cd-0-1.seg", 10, run, alive), Some(false));
        // An earlier run under the same pid, a gone process, and the older naming are removed.
        assert_eq!(is_stale_segment("link-10-00000000000000cd-0-1.seg", 10, run, alive), Some(true));
        assert_eq!(is_stale_segment("link-55-00000000000000cd-3-9.seg", 10, run, alive), Some(true));
        assert_eq!(is_stale_segment("link-55-3-9.seg", 10, run, alive), Some(true));
        assert_eq!(is_stale_segment("link-10-3-9.seg", 10, run, alive), Some(true));
        assert_eq!(is_stale_segment("link-77-3-9.seg", 10, run, alive), Some(false));
        // Anything else in the directory is not the store's.
        for other in ["notes.txt", "link-x-1-2.seg", "link-10-00000000000000ab-0-1.seg.bak", "link-.seg", "link-10.seg"] {
            assert_eq!(is_stale_segment(other, 10, run, alive), None, "{other}");
        }
    }

    #[test]
    fn opening_the_store_removes_the_segments_of_earlier_runs_only() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let dir = tmp.path().join("spill");
        // A live store of this run, with a segment on disk.
        let mut live = spill_store(&dir, 0, 1 << 20, 1000);
        assert!(live.put(b"in flight").expect("io").is_some());
        let live_segment = std::fs::read_dir(&dir).expect("dir").next().expect("segment").expect("entry").path();
        // A process that has ended: its pid names a run that is over.
        let mut child = std::process::Command::new("true").spawn().expect("spawn true");
        let gone = child.id();
        child.wait().expect("wait");
        let parent = std::os::unix::process::parent_id();
        let me = std::process::id();
        let stale = [
            format!("link-{gone}-0123456789abcdef-0-1.seg"),
            format!("link-{gone}-4-2.seg"),
            format!("link-{me}-{:016x}-0-1.seg", run_id() ^ 1),
        ];
        let kept = [format!("link-{parent}-0123456789abcdef-0-1.seg"), "operator-notes.txt".to_string()];
        for name in stale.iter().chain(&kept) {
            std::fs::write(dir.join(name), b"old payload").expect("file");
        }
        let _second = spill_store(&dir, 0, 1 << 20, 1000);
        for name in &stale {
            assert!(!dir.join(name).exists(), "{name} was not cleaned");
        }
        for name in &kept {
            assert!(dir.join(name).exists(), "{name} was removed");
        }
        assert!(live_segment.exists(), "a live store's segment was removed");
        assert!(live.put(b"more").expect("io").is_some());
    }
}
