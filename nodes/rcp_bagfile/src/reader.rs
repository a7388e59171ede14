//! Reading bags: per-file statistics (from the summary when there is one, by a scan when not), `info`,
//! the session list, and messages of all files merged in log-time order with topic and time filters.
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap, HashMap, HashSet};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::Record;
use tracing::warn;

use crate::error::{io_err, BagError, Result};
use crate::metadata::{BagMetadata, METADATA_FILE};
use crate::qos::{parse_qos_profiles, QosProfile};
use crate::session::{sessions_from_events, Session, SessionEvent, SESSION_RECORD};
use crate::stream::RecordStream;
use crate::writer::{PROFILE, QOS_KEY, TYPE_HASH_KEY};

const MAGIC: &[u8] = &[0x89, b'M', b'C', b'A', b'P', 0x30, b'\r', b'\n'];
/// Footer record: opcode, length, summary start, summary offset start, CRC.
const FOOTER_LEN: u64 = 1 + 8 + 8 + 8 + 4;

/// A topic as a file's channel record describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub message_encoding: String,
    /// `offered_qos_profiles` text ("" when the channel has none).
    pub qos_yaml: String,
    pub type_hash: String,
    /// Some recorded publisher was transient local (its messages are repeated at each split).
    pub transient_local: bool,
}

impl TopicInfo {
    pub fn qos_profiles(&self) -> Vec<QosProfile> {
        parse_qos_profiles(&self.qos_yaml)
    }
}

/// What one MCAP file holds.
#[derive(Debug)]
pub struct FileStats {
    pub path: PathBuf,
    pub size_bytes: u64,
    /// The file has a summary with statistics (it was finished or recovered).
    pub complete: bool,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub message_count: u64,
    pub chunk_count: u64,
    /// By channel id.
    pub topics: BTreeMap<u16, TopicInfo>,
    pub counts: BTreeMap<u16, u64>,
    pub session_events: Vec<SessionEvent>,
    /// Why a scan stopped early (truncation or corruption); what came before it is still counted.
    pub problem: Option<BagError>,
}

impl FileStats {
    /// Statistics of a file: from its summary when present, else by reading it through.
    pub fn read(path: &Path) -> Result<Self> {
        match read_summary(path)? {
            Some(s) => Ok(s),
            None => Self::scan(path, true),
        }
    }

    /// Reads the file record by record. `expand_chunks: false` skips message data (enough for
    /// channels and session records, which live outside chunks too).
    pub fn scan(path: &Path, expand_chunks: bool) -> Result<Self> {
        let size_bytes = std::fs::metadata(path).map_err(io_err(path))?.len();
        let mut stream = RecordStream::open(path)?;
        stream.expand_chunks = expand_chunks;
        let mut s = FileStats {
            path: path.to_path_buf(),
            size_bytes,
            complete: false,
            start_ns: None,
            end_ns: None,
            message_count: 0,
            chunk_count: 0,
            topics: BTreeMap::new(),
            counts: BTreeMap::new(),
            session_events: Vec::new(),
            problem: None,
        };
        let mut schemas: HashMap<u16, String> = HashMap::new();
        while let Some(rec) = stream.next_record() {
            match rec {
                Ok(Record::Header(h)) => check_profile(path, &h.profile)?,
                Ok(Record::Schema { header, .. }) => {
                    schemas.insert(header.id, header.name);
                }
                Ok(Record::Channel(c)) => {
                    let t = topic_info(&c, &schemas);
                    s.topics.insert(c.id, t);
                }
                Ok(Record::Message { header, .. }) => {
                    s.message_count += 1;
                    *s.counts.entry(header.channel_id).or_insert(0) += 1;
                    s.start_ns = Some(s.start_ns.map_or(header.log_time, |t| t.min(header.log_time)));
                    s.end_ns = Some(s.end_ns.map_or(header.log_time, |t| t.max(header.log_time)));
                }
                Ok(Record::Metadata(m)) if m.name == SESSION_RECORD => {
                    s.session_events.push(parse_session(path, &m.metadata)?);
                }
                Ok(_) => {}
                // Not even a header: this is no MCAP file, rather than a damaged one.
                Err(e) if stream.good_bytes_hint == 0 => return Err(e),
                Err(e) => {
                    s.problem = Some(e);
                    break;
                }
            }
        }
        s.chunk_count = stream.chunks;
        Ok(s)
    }
}

fn check_profile(path: &Path, profile: &str) -> Result<()> {
    if profile == PROFILE {
        Ok(())
    } else {
        Err(BagError::WrongProfile {
            path: path.to_path_buf(),
            profile: profile.to_string(),
        })
    }
}

fn parse_session(path: &Path, m: &BTreeMap<String, String>) -> Result<SessionEvent> {
    SessionEvent::from_record(m).map_err(|reason| BagError::BadSessionRecord {
        path: path.to_path_buf(),
        reason,
    })
}

pub(crate) fn topic_info(c: &mcap::records::Channel, schemas: &HashMap<u16, String>) -> TopicInfo {
    let qos_yaml = c.metadata.get(QOS_KEY).cloned().unwrap_or_default();
    TopicInfo {
        name: c.topic.clone(),
        type_name: schemas.get(&c.schema_id).cloned().unwrap_or_default(),
        message_encoding: c.message_encoding.clone(),
        transient_local: parse_qos_profiles(&qos_yaml).iter().any(QosProfile::is_transient_local),
        qos_yaml,
        type_hash: c.metadata.get(TYPE_HASH_KEY).cloned().unwrap_or_default(),
    }
}

/// Reads `len` bytes at `offset`, `what` naming them in the error. Every offset and length read
/// from the file itself comes through here, and is checked against the file's size before anything
/// is allocated: a damaged or crafted length is an error, never a huge allocation.
fn read_at(file: &mut File, path: &Path, what: &'static str, offset: u64, len: u64) -> Result<Vec<u8>> {
    let file_len = file.metadata().map_err(io_err(path))?.len();
    if offset.checked_add(len).is_none_or(|end| end > file_len) {
        return Err(BagError::LengthBeyondFile { path: path.into(), what, offset, len, file_len });
    }
    let mut buf = vec![0; usize::try_from(len).map_err(|_| BagError::Truncated { path: path.into(), offset })?];
    file.seek(SeekFrom::Start(offset)).map_err(io_err(path))?;
    file.read_exact(&mut buf).map_err(io_err(path))?;
    Ok(buf)
}

/// Parses consecutive `opcode, length, body` records of a buffer (the summary section).
fn records_of(path: &Path, base: u64, mut buf: &[u8]) -> Result<Vec<Record<'static>>> {
    let mut out = Vec::new();
    let mut offset = base;
    while !buf.is_empty() {
        let bad = |offset| BagError::Truncated { path: path.into(), offset };
        if buf.len() < 9 {
            return Err(bad(offset));
        }
        let opcode = buf[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&buf[1..9]);
        let len = u64::from_le_bytes(len_bytes);
        let body_len = usize::try_from(len).map_err(|_| bad(offset))?;
        let body = buf.get(9..9usize.saturating_add(body_len)).ok_or_else(|| bad(offset))?;
        let rec = mcap::parse_record(opcode, body).map_err(|source| BagError::Mcap {
            path: path.into(),
            offset,
            source,
        })?;
        out.push(rec.into_owned());
        buf = &buf[9 + body_len..];
        offset += 9 + len;
    }
    Ok(out)
}

/// Whether the file ends in a summary with statistics (it was finished, or recovered).
pub(crate) fn has_summary(path: &Path) -> Result<bool> {
    Ok(read_summary(path)?.is_some())
}

/// The records of the summary section; `None` when the file has no footer pointing at one.
fn summary_section(file: &mut File, path: &Path) -> Result<Option<Vec<Record<'static>>>> {
    let size = file.metadata().map_err(io_err(path))?.len();
    let magic_len = MAGIC.len() as u64;
    if size < 2 * magic_len + FOOTER_LEN {
        return Ok(None);
    }
    let head = read_at(file, path, "the magic", 0, magic_len)?;
    if head != MAGIC {
        return Err(BagError::Mcap {
            path: path.into(),
            offset: 0,
            source: mcap::McapError::BadMagic,
        });
    }
    let tail = read_at(file, path, "the footer", size - magic_len - FOOTER_LEN, magic_len + FOOTER_LEN)?;
    let footer_ok = tail[0] == 0x02 && tail[1..9] == 20u64.to_le_bytes() && tail[FOOTER_LEN as usize..] == *MAGIC;
    if !footer_ok {
        return Ok(None);
    }
    let mut start = [0u8; 8];
    start.copy_from_slice(&tail[9..17]);
    let summary_start = u64::from_le_bytes(start);
    let footer_start = size - magic_len - FOOTER_LEN;
    if summary_start == 0 || summary_start < magic_len || summary_start > footer_start {
        return Ok(None);
    }
    let buf = read_at(file, path, "the summary section", summary_start, footer_start - summary_start)?;
    records_of(path, summary_start, &buf).map(Some)
}

/// The schema and channel records of a file's summary section, when it has a readable one: what
/// `recover` needs for messages whose channel was defined in a lost chunk.
pub(crate) fn summary_definitions(path: &Path) -> Option<Vec<Record<'static>>> {
    let mut file = File::open(path).ok()?;
    let records = summary_section(&mut file, path).ok()??;
    Some(records.into_iter().filter(|r| matches!(r, Record::Schema { .. } | Record::Channel(_))).collect())
}

/// Statistics from the summary section; `None` when the file has no (usable) summary.
fn read_summary(path: &Path) -> Result<Option<FileStats>> {
    let mut file = File::open(path).map_err(io_err(path))?;
    let size = file.metadata().map_err(io_err(path))?.len();
    let magic_len = MAGIC.len() as u64;
    let Some(records) = summary_section(&mut file, path)? else {
        return Ok(None);
    };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels = Vec::new();
    let mut stats = None;
    let mut meta_index = Vec::new();
    for r in records {
        match r {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => channels.push(c),
            Record::Statistics(s) => stats = Some(s),
            Record::MetadataIndex(m) if m.name == SESSION_RECORD => meta_index.push(m),
            _ => {}
        }
    }
    let Some(st) = stats else {
        return Ok(None);
    };
    // The header's profile, without reading the data section.
    let header = read_at(&mut file, path, "the header record", magic_len, 9.min(size))?;
    let mut hl = [0u8; 8];
    hl.copy_from_slice(&header[1..9]);
    let header_len = u64::from_le_bytes(hl).min(size);
    let body = read_at(&mut file, path, "the header record", magic_len + 9, header_len)?;
    match mcap::parse_record(header[0], &body) {
        Ok(Record::Header(h)) => check_profile(path, &h.profile)?,
        Ok(_) | Err(_) => {
            return Err(BagError::Mcap {
                path: path.into(),
                offset: magic_len,
                source: mcap::McapError::BadMagic,
            })
        }
    }
    let mut session_events = Vec::new();
    for m in meta_index {
        let rec = read_at(&mut file, path, "a metadata index entry", m.offset, m.length)?;
        for r in records_of(path, m.offset, &rec)? {
            if let Record::Metadata(md) = r {
                session_events.push(parse_session(path, &md.metadata)?);
            }
        }
    }
    let topics = channels.iter().map(|c| (c.id, topic_info(c, &schemas))).collect();
    let has = st.message_count > 0;
    Ok(Some(FileStats {
        path: path.to_path_buf(),
        size_bytes: size,
        complete: true,
        start_ns: has.then_some(st.message_start_time),
        end_ns: has.then_some(st.message_end_time),
        message_count: st.message_count,
        chunk_count: u64::from(st.chunk_count),
        topics,
        counts: st.channel_message_counts,
        session_events,
        problem: None,
    }))
}

/// Per-topic line of `info`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub message_count: u64,
    pub qos_yaml: String,
}

/// What `rcp_bag info` prints.
#[derive(Debug)]
pub struct BagInfo {
    pub dir: PathBuf,
    pub files: Vec<FileStats>,
    pub size_bytes: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub message_count: u64,
    pub topics: Vec<TopicSummary>,
    pub sessions: Vec<Session>,
}

impl BagInfo {
    pub fn duration_ns(&self) -> u64 {
        match (self.start_ns, self.end_ns) {
            (Some(s), Some(e)) => e.saturating_sub(s),
            _ => 0,
        }
    }
}

fn fmt_time(ns: u64) -> String {
    let secs = i64::try_from(ns / 1_000_000_000).unwrap_or(i64::MAX);
    let nanos = u32::try_from(ns % 1_000_000_000).unwrap_or(0);
    match chrono::DateTime::from_timestamp(secs, nanos) {
        Some(t) => format!("{} ({}.{:09})", t.format("%Y-%m-%d %H:%M:%S%.3f UTC"), secs, nanos),
        None => ns.to_string(),
    }
}

fn fmt_size(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1024.0 * 1024.0 * 1024.0 {
        format!("{:.1} GiB", b / (1024.0 * 1024.0 * 1024.0))
    } else if b >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / (1024.0 * 1024.0))
    } else if b >= 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else {
        format!("{bytes} B")
    }
}

impl std::fmt::Display for BagInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "Files:             {}", self.files.first().map_or(String::new(), |x| file_name(&x.path)))?;
        for x in self.files.iter().skip(1) {
            writeln!(f, "                   {}", file_name(&x.path))?;
        }
        writeln!(f, "Bag size:          {}", fmt_size(self.size_bytes))?;
        writeln!(f, "Storage id:        mcap")?;
        writeln!(f, "Duration:          {:.9}s", self.duration_ns() as f64 / 1e9)?;
        if let (Some(s), Some(e)) = (self.start_ns, self.end_ns) {
            writeln!(f, "Start:             {}", fmt_time(s))?;
            writeln!(f, "End:               {}", fmt_time(e))?;
        }
        writeln!(f, "Messages:          {}", self.message_count)?;
        for (i, t) in self.topics.iter().enumerate() {
            let label = if i == 0 { "Topic information: " } else { "                   " };
            writeln!(
                f,
                "{label}Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
                t.name, t.type_name, t.message_count, t.serialization_format
            )?;
        }
        if self.topics.is_empty() {
            writeln!(f, "Topic information: ")?;
        }
        writeln!(f, "RCP sessions:      {}", self.sessions.len())?;
        for x in &self.files {
            if let Some(p) = &x.problem {
                writeln!(f, "Warning:           {p}")?;
            } else if !x.complete {
                writeln!(f, "Warning:           {} has no summary (unfinished); run `rcp_bag recover`", file_name(&x.path))?;
            }
        }
        Ok(())
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// The split index of `name_N.mcap`, for ordering files without metadata.yaml.
fn split_index(p: &Path) -> u64 {
    p.file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.rsplit('_').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(u64::MAX)
}

/// A bag: a rosbag2 directory (with or without metadata.yaml), or a single `.mcap` file.
#[derive(Debug, Clone)]
pub struct Bag {
    pub dir: PathBuf,
    pub metadata: Option<BagMetadata>,
    pub files: Vec<PathBuf>,
}

impl Bag {
    pub fn open(path: &Path) -> Result<Self> {
        if path.is_file() {
            let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
            return Ok(Self {
                dir,
                metadata: None,
                files: vec![path.to_path_buf()],
            });
        }
        if !path.is_dir() {
            return Err(BagError::NotABag { path: path.to_path_buf() });
        }
        let metadata = if path.join(METADATA_FILE).exists() {
            Some(BagMetadata::read(path)?)
        } else {
            None
        };
        let files = Self::mcap_files(path, metadata.as_ref())?;
        if files.is_empty() {
            return Err(BagError::NotABag { path: path.to_path_buf() });
        }
        Ok(Self {
            dir: path.to_path_buf(),
            metadata,
            files,
        })
    }

    /// The files metadata.yaml lists, plus any `.mcap` in the directory it does not (a crash between
    /// opening a split file and rewriting metadata.yaml), in split order.
    fn mcap_files(dir: &Path, metadata: Option<&BagMetadata>) -> Result<Vec<PathBuf>> {
        let mut set: BTreeSet<PathBuf> = BTreeSet::new();
        if let Some(m) = metadata {
            for f in &m.relative_file_paths {
                let p = dir.join(f);
                if !p.exists() {
                    return Err(BagError::Io {
                        path: p,
                        source: std::io::Error::new(std::io::ErrorKind::NotFound, "listed in metadata.yaml but missing"),
                    });
                }
                set.insert(p);
            }
        }
        for e in std::fs::read_dir(dir).map_err(io_err(dir))? {
            let p = e.map_err(io_err(dir))?.path();
            if p.extension().is_some_and(|x| x == "mcap") {
                set.insert(p);
            }
        }
        let mut v: Vec<PathBuf> = set.into_iter().collect();
        v.sort_by_key(|p| (split_index(p), p.clone()));
        Ok(v)
    }

    pub fn file_stats(&self) -> Result<Vec<FileStats>> {
        self.files.iter().map(|p| FileStats::read(p)).collect()
    }

    /// Like `ros2 bag info`. Topics in first-seen order; counts summed over files.
    pub fn info(&self) -> Result<BagInfo> {
        let files = self.file_stats()?;
        let mut topics: Vec<TopicSummary> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for f in &files {
            for (id, t) in &f.topics {
                let i = *index.entry(t.name.clone()).or_insert_with(|| {
                    topics.push(TopicSummary {
                        name: t.name.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: t.message_encoding.clone(),
                        message_count: 0,
                        qos_yaml: t.qos_yaml.clone(),
                    });
                    topics.len() - 1
                });
                topics[i].message_count += f.counts.get(id).copied().unwrap_or(0);
            }
        }
        let events: Vec<SessionEvent> = files.iter().flat_map(|f| f.session_events.iter().cloned()).collect();
        Ok(BagInfo {
            dir: self.dir.clone(),
            size_bytes: files.iter().map(|f| f.size_bytes).sum(),
            start_ns: files.iter().filter_map(|f| f.start_ns).min(),
            end_ns: files.iter().filter_map(|f| f.end_ns).max(),
            message_count: files.iter().map(|f| f.message_count).sum(),
            sessions: sessions_from_events(&events),
            topics,
            files,
        })
    }

    /// RCP sessions, ordered by start. Reads only summaries and metadata records.
    pub fn sessions(&self) -> Result<Vec<Session>> {
        let mut events = Vec::new();
        for p in &self.files {
            let stats = match read_summary(p)? {
                Some(s) => s,
                None => FileStats::scan(p, false)?,
            };
            events.extend(stats.session_events);
        }
        Ok(sessions_from_events(&events))
    }

    /// Messages of all files in log-time order.
    pub fn messages(&self, filter: MessageFilter) -> Result<Messages> {
        let mut sources = Vec::new();
        for (i, p) in self.files.iter().enumerate() {
            sources.push(Some(FileSource {
                stream: RecordStream::open(p)?,
                schemas: HashMap::new(),
                channels: HashMap::new(),
                index: i,
            }));
        }
        let mut m = Messages {
            heads: vec![None; sources.len()],
            sources,
            heap: BinaryHeap::new(),
            seen_latched: HashSet::new(),
            order: 0,
            filter,
            pending_error: None,
        };
        for i in 0..m.sources.len() {
            m.refill(i);
        }
        Ok(m)
    }
}

/// Which messages [`Bag::messages`] yields.
#[derive(Debug, Clone, Default)]
pub struct MessageFilter {
    /// Only these topics (all when `None`).
    pub topics: Option<BTreeSet<String>>,
    /// Log time at or after this.
    pub start_ns: Option<u64>,
    /// Log time before this.
    pub end_ns: Option<u64>,
    /// A file that ends mid-record (a crashed recording) ends quietly, with a warning, instead of
    /// yielding [`BagError::Truncated`].
    pub tolerate_truncation: bool,
}

impl MessageFilter {
    fn wants_time(&self, t: u64) -> bool {
        self.start_ns.is_none_or(|s| t >= s) && self.end_ns.is_none_or(|e| t < e)
    }
    fn wants_topic(&self, name: &str) -> bool {
        self.topics.as_ref().is_none_or(|set| set.contains(name))
    }
}

/// One recorded message.
#[derive(Debug, Clone)]
pub struct BagMessage {
    pub topic: Arc<TopicInfo>,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    /// The CDR payload, encapsulation header included, as on the wire.
    pub data: Vec<u8>,
}

struct FileSource {
    stream: RecordStream,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, Arc<TopicInfo>>,
    index: usize,
}

impl FileSource {
    fn next_message(&mut self, filter: &MessageFilter) -> Option<Result<BagMessage>> {
        loop {
            match self.stream.next_record()? {
                Err(e) => return Some(Err(e)),
                Ok(Record::Header(h)) => {
                    if let Err(e) = check_profile(self.stream.path(), &h.profile) {
                        return Some(Err(e));
                    }
                }
                Ok(Record::Schema { header, .. }) => {
                    self.schemas.insert(header.id, header.name);
                }
                Ok(Record::Channel(c)) => {
                    let t = Arc::new(topic_info(&c, &self.schemas));
                    self.channels.insert(c.id, t);
                }
                Ok(Record::Message { header, data }) => {
                    let Some(topic) = self.channels.get(&header.channel_id) else {
                        return Some(Err(BagError::UnknownChannel {
                            path: self.stream.path().to_path_buf(),
                            channel: header.channel_id,
                        }));
                    };
                    if !filter.wants_time(header.log_time) || !filter.wants_topic(&topic.name) {
                        continue;
                    }
                    return Some(Ok(BagMessage {
                        topic: topic.clone(),
                        sequence: header.sequence,
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        data: data.into_owned(),
                    }));
                }
                Ok(_) => {}
            }
        }
    }
}

/// Iterator over the messages of a bag, merged across files by log time (ties: file order, then
/// file position). Transient-local messages repeated at the start of a split file are yielded once.
pub struct Messages {
    sources: Vec<Option<FileSource>>,
    heads: Vec<Option<BagMessage>>,
    heap: BinaryHeap<Reverse<(u64, usize, u64)>>,
    seen_latched: HashSet<(String, u32, u64, u64)>,
    order: u64,
    filter: MessageFilter,
    pending_error: Option<BagError>,
}

impl std::fmt::Debug for Messages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages").field("filter", &self.filter).finish_non_exhaustive()
    }
}

impl Messages {
    fn refill(&mut self, i: usize) {
        let Some(src) = self.sources[i].as_mut() else {
            return;
        };
        match src.next_message(&self.filter) {
            Some(Ok(m)) => {
                self.order += 1;
                self.heap.push(Reverse((m.log_time_ns, src.index, self.order)));
                self.heads[i] = Some(m);
            }
            Some(Err(e)) => {
                self.sources[i] = None;
                if self.filter.tolerate_truncation && matches!(e, BagError::Truncated { .. }) {
                    warn!(error = %e, "unfinished file: read up to its last complete chunk");
                } else {
                    self.pending_error = Some(e);
                }
            }
            None => self.sources[i] = None,
        }
    }
}

impl Iterator for Messages {
    type Item = Result<BagMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.pending_error.take() {
                return Some(Err(e));
            }
            let Reverse((_, i, _)) = self.heap.pop()?;
            let msg = self.heads[i].take();
            self.refill(i);
            let Some(msg) = msg else { continue };
            if msg.topic.transient_local {
                let key = (msg.topic.name.clone(), msg.sequence, msg.log_time_ns, msg.publish_time_ns);
                if !self.seen_latched.insert(key) {
                    continue;
                }
            }
            return Some(Ok(msg));
        }
    }
}
