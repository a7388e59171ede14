//! The bag writer: rosbag2-layout directory, MCAP files split by size or duration, chunks flushed on a
//! time budget and synced to disk on another, transient-local topics repeated at the start of every
//! split file, session markers.
//!
//! Durability, in order: a chunk is closed and handed to the OS once it holds `chunk_size_bytes` or
//! once data waited `flush_interval_ns` (what a `kill -9` can lose); closed chunks are synced to the
//! disk (`sync_data`) at least every `fsync_interval_ns`, after every chunk when it is 0 (what a power
//! cut or kernel crash can lose, plus the open chunk); a new file's directory entry and every
//! metadata.yaml are synced too (see [`crate::durable`]).
//!
//! Time is an argument everywhere (`log_time_ns` of messages, `now_ns` of [`BagWriter::tick`]), so
//! flushing, syncing and splitting are testable without a clock. The decisions themselves are pure
//! functions ([`split_due`], [`flush_due`], [`sync_due`]).
use std::collections::{BTreeMap, HashSet, VecDeque};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mcap::records::{MessageHeader, Metadata};
use tracing::{info, warn};

use crate::error::{io_err, BagError, Result};
use crate::metadata::{
    BagMetadata, FileMetadata, Nanoseconds, SinceEpoch, TopicMetadata, TopicWithMessageCount, METADATA_VERSION,
    ROSBAG2_RECORD, SERIALIZED_METADATA_KEY,
};
use crate::qos::{qos_profiles_yaml, History, QosProfile};
use crate::session::{sessions_from_events, SessionEvent, SESSIONS_CUSTOM_DATA_KEY, SESSION_RECORD};

/// MCAP header profile of ROS 2 bags.
pub const PROFILE: &str = "ros2";
/// Schema encoding of `.msg` definition texts.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding and rosbag2 serialization format.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Channel metadata keys rosbag2 writes.
pub const QOS_KEY: &str = "offered_qos_profiles";
pub const TYPE_HASH_KEY: &str = "topic_type_hash";
const LIBRARY: &str = concat!("rcp_bagfile ", env!("CARGO_PKG_VERSION"));

/// Chunk compression. MCAP chunk compression, not rosbag2's per-message or per-file compression, so
/// metadata.yaml says `compression_format: ""` and every reader decompresses transparently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    Zstd,
    Lz4,
    None,
}

/// How the writer lays out the bag.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Start a new file once the current one holds this many bytes.
    pub split_max_bytes: Option<u64>,
    /// Start a new file once the current one spans this much log time.
    pub split_max_duration_ns: Option<u64>,
    /// Uncompressed bytes per chunk before it is closed anyway.
    pub chunk_size_bytes: u64,
    /// The longest time data may sit in an unflushed chunk: what a hard kill can lose.
    pub flush_interval_ns: u64,
    /// The longest time a closed chunk may stay unsynced to the disk (0: sync after every chunk): what
    /// a power cut can lose on top of the open chunk.
    pub fsync_interval_ns: u64,
    pub compression: ChunkCompression,
    /// `ros_distro` in metadata.yaml.
    pub ros_distro: String,
    /// Messages kept per transient-local topic to repeat at each split when its depth is unknown.
    pub transient_local_default_depth: usize,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            split_max_bytes: None,
            split_max_duration_ns: None,
            chunk_size_bytes: 1024 * 1024,
            flush_interval_ns: 1_000_000_000,
            fsync_interval_ns: 1_000_000_000,
            compression: ChunkCompression::Zstd,
            ros_distro: "jazzy".to_string(),
            transient_local_default_depth: 1,
        }
    }
}

/// What the writer needs to know about a topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    pub name: String,
    /// ROS type name, `pkg/msg/Type`.
    pub type_name: String,
    /// One entry per publisher, as discovered.
    pub offered_qos: Vec<QosProfile>,
    /// `RIHS01_...` when known (from the writer's user data).
    pub type_hash: Option<String>,
    /// The rosbag2 schema text (the type's .msg, then its dependencies). `None`: unknown type,
    /// recorded with an empty schema.
    pub schema_text: Option<String>,
}

/// Handle of a topic added to a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicId(usize);

/// Should the current file be closed before writing a message at `log_time_ns`? Pure.
pub fn split_due(opts: &WriterOptions, file_bytes: u64, file_start_ns: Option<u64>, log_time_ns: u64) -> bool {
    let Some(start) = file_start_ns else {
        return false; // never split an empty file: it would split forever
    };
    let by_size = opts.split_max_bytes.is_some_and(|max| file_bytes >= max);
    let by_time = opts
        .split_max_duration_ns
        .is_some_and(|max| log_time_ns.saturating_sub(start) >= max);
    by_size || by_time
}

/// Should unflushed data be flushed now? Pure.
pub fn flush_due(interval_ns: u64, last_flush_ns: u64, now_ns: u64, dirty: bool) -> bool {
    dirty && now_ns.saturating_sub(last_flush_ns) >= interval_ns
}

/// Should closed chunks be synced to the disk now? Pure. `interval_ns` 0: whenever one is unsynced.
pub fn sync_due(interval_ns: u64, last_sync_ns: u64, now_ns: u64, unsynced: bool) -> bool {
    unsynced && (interval_ns == 0 || now_ns.saturating_sub(last_sync_ns) >= interval_ns)
}

/// Uncompressed bytes a message adds to its chunk: the record's prefix and header, then its data.
const MESSAGE_RECORD_OVERHEAD: u64 = 9 + 2 + 4 + 8 + 8;

/// Directory name of a bag started at `start_ns`: UTC, sortable, no characters a filesystem dislikes.
pub fn bag_dir_name(start_ns: u64) -> String {
    let secs = i64::try_from(start_ns / 1_000_000_000).unwrap_or(i64::MAX);
    match chrono::DateTime::from_timestamp(secs, 0) {
        Some(t) => t.format("%Y-%m-%dT%H-%M-%SZ").to_string(),
        None => format!("bag-{start_ns}"),
    }
}

/// Counts bytes as they go to the file, so splitting by size needs no `stat`.
#[derive(Debug)]
struct CountingWriter<W> {
    inner: W,
    pos: u64,
    high_water: Arc<AtomicU64>,
}

impl<W: Write> Write for CountingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.high_water.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for CountingWriter<W> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(pos)?;
        Ok(self.pos)
    }
}

type McapOut = mcap::Writer<CountingWriter<BufWriter<File>>>;

#[derive(Debug)]
struct TopicState {
    spec: TopicSpec,
    sequence: u32,
    /// Messages in the files, repeats at splits included.
    count: u64,
    /// Last messages of a transient-local topic, repeated at each split.
    latched: VecDeque<Latched>,
    latched_depth: usize,
}

#[derive(Debug, Clone)]
struct Latched {
    log_time: u64,
    publish_time: u64,
    sequence: u32,
    data: Vec<u8>,
}

struct OpenFile {
    name: String,
    path: PathBuf,
    mcap: McapOut,
    bytes: Arc<AtomicU64>,
    /// MCAP channel id by topic index.
    channels: Vec<u16>,
    start_ns: Option<u64>,
    end_ns: u64,
    message_count: u64,
    dirty: bool,
    last_flush_ns: u64,
    /// Uncompressed bytes in the open chunk (chunks are closed here, not by the MCAP writer, so that
    /// every closed chunk passes through the sync policy).
    chunk_bytes: u64,
    /// A second handle of the file, to sync it under the buffered writer.
    sync_handle: File,
    /// Chunks were handed to the OS since the last sync.
    unsynced: bool,
    last_sync_ns: u64,
}

impl std::fmt::Debug for OpenFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenFile")
            .field("path", &self.path)
            .field("message_count", &self.message_count)
            .finish_non_exhaustive()
    }
}

/// Writes one bag. Call [`BagWriter::finish`] at the end to see errors; dropping the writer finishes
/// the bag too, but can only log what goes wrong.
#[derive(Debug)]
pub struct BagWriter {
    dir: PathBuf,
    base_name: String,
    opts: WriterOptions,
    topics: Vec<TopicState>,
    by_name: BTreeMap<String, TopicId>,
    warned_types: HashSet<String>,
    current: Option<OpenFile>,
    finished_files: Vec<FileMetadata>,
    session_events: Vec<SessionEvent>,
    open_sessions: BTreeMap<u32, SessionEvent>,
    failed: bool,
}

impl BagWriter {
    /// Creates `parent/<UTC start>/` and its first file.
    pub fn create_in(parent: &Path, start_ns: u64, opts: WriterOptions) -> Result<Self> {
        Self::create(&parent.join(bag_dir_name(start_ns)), opts)
    }

    /// Creates the bag directory `dir` (it must not exist yet; its parent is created if needed).
    pub fn create(dir: &Path, opts: WriterOptions) -> Result<Self> {
        if dir.exists() {
            return Err(BagError::AlreadyExists { path: dir.to_path_buf() });
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let base_name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".to_string());
        let mut w = Self {
            dir: dir.to_path_buf(),
            base_name,
            opts,
            topics: Vec::new(),
            by_name: BTreeMap::new(),
            warned_types: HashSet::new(),
            current: None,
            finished_files: Vec::new(),
            session_events: Vec::new(),
            open_sessions: BTreeMap::new(),
            failed: false,
        };
        w.open_next_file()?;
        w.metadata().write(&w.dir)?;
        Ok(w)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Registers a topic (idempotent for the same name and type). A second publisher discovered later
    /// does not change the recorded profile: MCAP channels are immutable.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId> {
        if let Some(&id) = self.by_name.get(&spec.name) {
            let known = &self.topics[id.0].spec;
            if known.type_name != spec.type_name {
                return Err(BagError::ConflictingTopic {
                    topic: spec.name,
                    first: known.type_name.clone(),
                    second: spec.type_name,
                });
            }
            return Ok(id);
        }
        if spec.schema_text.is_none() && self.warned_types.insert(spec.type_name.clone()) {
            warn!(topic = %spec.name, r#type = %spec.type_name, "no definition known for this type: recorded with an empty schema, so readers cannot decode it");
        }
        let latched_depth = if spec.offered_qos.iter().any(QosProfile::is_transient_local) {
            spec.offered_qos
                .iter()
                .filter_map(|q| match q.history {
                    History::KeepLast { depth } if depth > 0 => Some(depth as usize),
                    _ => None,
                })
                .max()
                .unwrap_or(self.opts.transient_local_default_depth)
                .min(1000)
        } else {
            0
        };
        let id = TopicId(self.topics.len());
        self.topics.push(TopicState {
            spec,
            sequence: 0,
            count: 0,
            latched: VecDeque::new(),
            latched_depth,
        });
        self.by_name.insert(self.topics[id.0].spec.name.clone(), id);
        let topic = &self.topics[id.0].spec;
        let file = self.current.as_mut().ok_or(BagError::WriterFailed)?;
        let ch = add_channel(&mut file.mcap, topic).map_err(|source| BagError::Write {
            path: file.path.clone(),
            source,
        });
        match ch {
            Ok(ch) => file.channels.push(ch),
            Err(e) => {
                self.failed = true;
                return Err(e);
            }
        }
        Ok(id)
    }

    pub fn topic_id(&self, name: &str) -> Option<TopicId> {
        self.by_name.get(name).copied()
    }

    /// Writes one message. `log_time_ns` is the receive time; it also serves as "now" for the flush budget.
    pub fn write(&mut self, topic: TopicId, log_time_ns: u64, publish_time_ns: u64, data: &[u8]) -> Result<()> {
        if self.failed {
            return Err(BagError::WriterFailed);
        }
        let t = self.topics.get(topic.0).ok_or(BagError::UnknownTopic { topic: topic.0 })?;
        let sequence = t.sequence;
        let file = self.current.as_ref().ok_or(BagError::WriterFailed)?;
        if split_due(&self.opts, file.bytes.load(Ordering::Relaxed), file.start_ns, log_time_ns) {
            self.guard(|w| w.roll())?;
        }
        self.guard(|w| w.write_to_file(topic, log_time_ns, publish_time_ns, sequence, data))?;
        let t = &mut self.topics[topic.0];
        t.sequence = t.sequence.wrapping_add(1);
        if t.latched_depth > 0 {
            if t.latched.len() == t.latched_depth {
                t.latched.pop_front();
            }
            t.latched.push_back(Latched {
                log_time: log_time_ns,
                publish_time: publish_time_ns,
                sequence,
                data: data.to_vec(),
            });
        }
        self.tick(log_time_ns)
    }

    /// Closes the open chunk when it is full or the flush budget is used up, and syncs closed chunks
    /// to the disk when the sync budget is. Call it at least every `flush_interval_ns` even when no
    /// message arrives.
    pub fn tick(&mut self, now_ns: u64) -> Result<()> {
        if self.failed {
            return Err(BagError::WriterFailed);
        }
        let (interval, chunk_size, fsync) = (self.opts.flush_interval_ns, self.opts.chunk_size_bytes, self.opts.fsync_interval_ns);
        let Some(file) = self.current.as_mut() else {
            return Ok(());
        };
        if file.last_flush_ns == 0 {
            file.last_flush_ns = now_ns;
        }
        let result = (|| -> Result<()> {
            if flush_due(interval, file.last_flush_ns, now_ns, file.dirty) || (file.dirty && file.chunk_bytes >= chunk_size) {
                file.close_chunk(now_ns)?;
            }
            if sync_due(fsync, file.last_sync_ns, now_ns, file.unsynced) {
                file.sync(now_ns)?;
            }
            Ok(())
        })();
        if result.is_err() {
            self.failed = true;
        }
        result
    }

    /// Marks a session boundary; written at once (outside chunks) so a crash keeps it.
    pub fn session_event(&mut self, event: SessionEvent) -> Result<()> {
        if self.failed {
            return Err(BagError::WriterFailed);
        }
        match &event {
            SessionEvent::Begin { session_id, .. } => {
                self.open_sessions.insert(*session_id, event.clone());
            }
            SessionEvent::End { session_id, .. } => {
                self.open_sessions.remove(session_id);
            }
        }
        self.session_events.push(event.clone());
        self.guard(|w| w.write_session_record(&event))
    }

    /// Number of messages written so far (repeats at splits included).
    pub fn message_count(&self) -> u64 {
        self.finished_files.iter().map(|f| f.message_count).sum::<u64>()
            + self.current.as_ref().map_or(0, |f| f.message_count)
    }

    /// Closes the last file with its summary and writes metadata.yaml. Returns the bag's metadata.
    pub fn finish(mut self) -> Result<BagMetadata> {
        if self.failed {
            return Err(BagError::WriterFailed);
        }
        self.guard(|w| w.close_current())?;
        let meta = self.metadata();
        meta.write(&self.dir)?;
        info!(dir = %self.dir.display(), messages = meta.message_count, files = meta.files.len(), "bag finished");
        Ok(meta)
    }

    /// The bag's metadata as of now (files so far, counts so far).
    pub fn metadata(&self) -> BagMetadata {
        let mut files = self.finished_files.clone();
        if let Some(f) = &self.current {
            files.push(file_metadata(f));
        }
        let topics = self
            .topics
            .iter()
            .map(|t| TopicWithMessageCount {
                topic_metadata: topic_metadata(&t.spec),
                message_count: t.count,
            })
            .collect();
        let sessions = sessions_from_events(&self.session_events);
        let mut custom = BTreeMap::new();
        if !sessions.is_empty() {
            custom.insert(
                SESSIONS_CUSTOM_DATA_KEY.to_string(),
                serde_yaml::to_string(&sessions).unwrap_or_default(),
            );
        }
        bag_metadata(files, topics, custom, &self.opts.ros_distro)
    }

    /// Runs `f`; any error poisons the writer (the MCAP writer cannot continue after a failed write).
    fn guard<T>(&mut self, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        let r = f(self);
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    fn write_to_file(&mut self, topic: TopicId, log: u64, publish: u64, sequence: u32, data: &[u8]) -> Result<()> {
        let file = self.current.as_mut().ok_or(BagError::WriterFailed)?;
        let channel_id = *file.channels.get(topic.0).ok_or(BagError::UnknownTopic { topic: topic.0 })?;
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: log,
            publish_time: publish,
        };
        file.mcap
            .write_to_known_channel(&header, data)
            .map_err(|source| BagError::Write {
                path: file.path.clone(),
                source,
            })?;
        file.start_ns = Some(file.start_ns.map_or(log, |s| s.min(log)));
        file.end_ns = file.end_ns.max(log);
        file.message_count += 1;
        file.dirty = true;
        file.chunk_bytes += MESSAGE_RECORD_OVERHEAD + data.len() as u64;
        // Counted per copy in a file (repeats at splits included), so metadata.yaml matches the files.
        self.topics[topic.0].count += 1;
        Ok(())
    }

    fn write_session_record(&mut self, event: &SessionEvent) -> Result<()> {
        let file = self.current.as_mut().ok_or(BagError::WriterFailed)?;
        let record = Metadata {
            name: SESSION_RECORD.to_string(),
            metadata: event.to_record(),
        };
        file.mcap.write_metadata(&record).map_err(|source| BagError::Write {
            path: file.path.clone(),
            source,
        })?;
        // Kept by a hard kill at once, and by a power cut once synced (at the next tick when due).
        let now = file.last_flush_ns;
        file.close_chunk(now)
    }

    fn roll(&mut self) -> Result<()> {
        self.close_current()?;
        self.open_next_file()?;
        // Repeat what a late subscriber of a transient-local topic would have received, with the
        // original times and sequence numbers so readers can tell repeats from new messages.
        let mut repeats: Vec<(TopicId, Latched)> = self
            .topics
            .iter()
            .enumerate()
            .flat_map(|(i, t)| t.latched.iter().map(move |l| (TopicId(i), l.clone())))
            .collect();
        repeats.sort_by_key(|(_, l)| l.log_time);
        for (id, l) in repeats {
            self.write_to_file(id, l.log_time, l.publish_time, l.sequence, &l.data)?;
        }
        let open: Vec<SessionEvent> = self.open_sessions.values().cloned().collect();
        for e in &open {
            self.write_session_record(e)?;
        }
        self.metadata().write(&self.dir)?;
        Ok(())
    }

    fn open_next_file(&mut self) -> Result<()> {
        let index = self.finished_files.len();
        let name = format!("{}_{index}.mcap", self.base_name);
        let path = self.dir.join(&name);
        let file = File::create(&path).map_err(io_err(&path))?;
        let sync_handle = file.try_clone().map_err(io_err(&path))?;
        // The new file's name must survive a power cut as well as its data.
        crate::durable::sync_dir(&self.dir)?;
        let bytes = Arc::new(AtomicU64::new(0));
        let out = CountingWriter {
            inner: BufWriter::with_capacity(256 * 1024, file),
            pos: 0,
            high_water: bytes.clone(),
        };
        let compression = match self.opts.compression {
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
            ChunkCompression::None => None,
        };
        let wrap = |source| BagError::Write {
            path: path.clone(),
            source,
        };
        // Single-threaded compression: on two cores, zstd's worker threads cost more than they save.
        let mut mcap = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(compression)
            .compression_threads(0)
            .chunk_size(None)
            .create(out)
            .map_err(wrap)?;
        let mut channels = Vec::with_capacity(self.topics.len());
        for t in &self.topics {
            channels.push(add_channel(&mut mcap, &t.spec).map_err(wrap)?);
        }
        self.current = Some(OpenFile {
            name,
            path,
            mcap,
            bytes,
            channels,
            start_ns: None,
            end_ns: 0,
            message_count: 0,
            dirty: false,
            last_flush_ns: 0,
            chunk_bytes: 0,
            sync_handle,
            unsynced: false,
            last_sync_ns: 0,
        });
        Ok(())
    }

    fn close_current(&mut self) -> Result<()> {
        let Some(mut file) = self.current.take() else {
            return Ok(());
        };
        // The rosbag2 record carries the bag's metadata as of this file's end, as rosbag2 does.
        let mut meta = self.metadata();
        meta.files.push(file_metadata(&file));
        meta.relative_file_paths.push(file.name.clone());
        let record = Metadata {
            name: ROSBAG2_RECORD.to_string(),
            metadata: BTreeMap::from([(SERIALIZED_METADATA_KEY.to_string(), meta.to_yaml())]),
        };
        let wrap = |source| BagError::Write {
            path: file.path.clone(),
            source,
        };
        file.mcap.write_metadata(&record).map_err(wrap)?;
        file.mcap.finish().map_err(wrap)?;
        let info = file_metadata(&file);
        let counting = file.mcap.into_inner();
        let inner = counting
            .inner
            .into_inner()
            .map_err(|e| BagError::Io {
                path: file.path.clone(),
                source: e.into_error(),
            })?;
        inner.sync_all().map_err(io_err(&file.path))?;
        self.finished_files.push(info);
        Ok(())
    }
}

impl OpenFile {
    /// Ends the open chunk and hands it to the OS: from here a hard kill of the process keeps it.
    fn close_chunk(&mut self, now_ns: u64) -> Result<()> {
        self.mcap.flush().map_err(|source| BagError::Write { path: self.path.clone(), source })?;
        self.last_flush_ns = now_ns;
        self.dirty = false;
        self.chunk_bytes = 0;
        self.unsynced = true;
        Ok(())
    }

    /// Puts every chunk handed to the OS on the disk: from here a power cut keeps them.
    fn sync(&mut self, now_ns: u64) -> Result<()> {
        self.sync_handle.sync_data().map_err(io_err(&self.path))?;
        self.unsynced = false;
        self.last_sync_ns = now_ns;
        Ok(())
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if self.current.is_none() || self.failed {
            return;
        }
        if let Err(e) = self.close_current().and_then(|()| self.metadata().write(&self.dir)) {
            warn!(error = %e, dir = %self.dir.display(), "finishing the bag on drop failed; `rcp_bag recover` can repair it");
        }
    }
}

fn add_channel(mcap: &mut McapOut, spec: &TopicSpec) -> mcap::McapResult<u16> {
    let text = spec.schema_text.as_deref().unwrap_or("");
    let schema = mcap.add_schema(&spec.type_name, SCHEMA_ENCODING, text.as_bytes())?;
    let mut meta = BTreeMap::new();
    meta.insert(QOS_KEY.to_string(), qos_profiles_yaml(&spec.offered_qos));
    if let Some(h) = &spec.type_hash {
        meta.insert(TYPE_HASH_KEY.to_string(), h.clone());
    }
    mcap.add_channel(schema, &spec.name, MESSAGE_ENCODING, &meta)
}

fn file_metadata(f: &OpenFile) -> FileMetadata {
    let start = f.start_ns.unwrap_or(0);
    FileMetadata {
        path: f.name.clone(),
        starting_time: SinceEpoch {
            nanoseconds_since_epoch: start,
        },
        duration: Nanoseconds {
            nanoseconds: f.end_ns.saturating_sub(start),
        },
        message_count: f.message_count,
    }
}

pub(crate) fn topic_metadata(spec: &TopicSpec) -> TopicMetadata {
    TopicMetadata {
        name: spec.name.clone(),
        type_name: spec.type_name.clone(),
        serialization_format: MESSAGE_ENCODING.to_string(),
        offered_qos_profiles: qos_profiles_yaml(&spec.offered_qos),
        type_description_hash: spec.type_hash.clone().unwrap_or_default(),
    }
}

/// Assembles bag metadata from per-file figures (shared by the writer and `recover`).
pub(crate) fn bag_metadata(
    files: Vec<FileMetadata>,
    topics: Vec<TopicWithMessageCount>,
    custom_data: BTreeMap<String, String>,
    ros_distro: &str,
) -> BagMetadata {
    let with_msgs = || files.iter().filter(|f| f.message_count > 0);
    let start = with_msgs().map(|f| f.starting_time.nanoseconds_since_epoch).min().unwrap_or(0);
    let end = with_msgs()
        .map(|f| f.starting_time.nanoseconds_since_epoch + f.duration.nanoseconds)
        .max()
        .unwrap_or(0);
    BagMetadata {
        version: METADATA_VERSION,
        storage_identifier: "mcap".to_string(),
        duration: Nanoseconds {
            nanoseconds: end.saturating_sub(start),
        },
        starting_time: SinceEpoch {
            nanoseconds_since_epoch: start,
        },
        message_count: files.iter().map(|f| f.message_count).sum(),
        topics_with_message_count: topics,
        compression_format: String::new(),
        compression_mode: String::new(),
        relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
        files,
        custom_data,
        ros_distro: ros_distro.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_never_on_an_empty_file_and_on_either_limit() {
        let opts = WriterOptions {
            split_max_bytes: Some(100),
            split_max_duration_ns: Some(10),
            ..WriterOptions::default()
        };
        assert!(!split_due(&opts, 1000, None, 1000));
        assert!(!split_due(&opts, 99, Some(5), 14));
        assert!(split_due(&opts, 100, Some(5), 6));
        assert!(split_due(&opts, 0, Some(5), 15));
        assert!(!split_due(&WriterOptions::default(), u64::MAX, Some(0), u64::MAX));
    }

    #[test]
    fn flush_waits_for_the_interval_and_for_data() {
        assert!(!flush_due(1000, 0, 999, true));
        assert!(flush_due(1000, 0, 1000, true));
        assert!(!flush_due(1000, 0, 5000, false));
        assert!(!flush_due(1000, 5000, 10, true), "a clock step back must not flush every call");
    }

    #[test]
    fn sync_waits_for_its_interval_unless_it_is_zero() {
        assert!(!sync_due(1000, 0, 999, true));
        assert!(sync_due(1000, 0, 1000, true));
        assert!(!sync_due(1000, 0, 5000, false), "nothing to sync");
        assert!(sync_due(0, 5000, 5000, true), "0: after every chunk");
        assert!(!sync_due(0, 0, 5000, false));
    }

    #[test]
    fn dir_name_is_utc() {
        assert_eq!(bag_dir_name(1_700_000_000_123_456_789), "2023-11-14T22-13-20Z");
    }
}
