//! `recover`: makes every file of a bag readable by every reader again and rebuilds metadata.yaml,
//! never deleting or overwriting what was there.
//!
//! A file is rebuilt when it has no summary (a recorder killed hard) or when a walk through its data
//! finds a damaged record (see [`crate::salvage`]: a bad chunk is skipped, the walk goes on at the
//! next good one). The rebuilt file takes the original name, so the bag opens as before in every
//! tool; the original bytes stay, untouched, under `<name>.damaged` (a hard link made before the
//! rebuilt file is renamed into place). A metadata.yaml that the rebuilt one replaces is kept as
//! `metadata.yaml.damaged` the same way. What could not be read is reported as byte ranges with
//! message counts per topic where the file says them.
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{Metadata, Record};
use tracing::{info, warn};

use crate::durable::{keep_aside, sync_dir};
use crate::error::{io_err, BagError, Result};
use crate::metadata::{BagMetadata, FileMetadata, Nanoseconds, SinceEpoch, TopicMetadata, TopicWithMessageCount, METADATA_FILE, ROSBAG2_RECORD, SERIALIZED_METADATA_KEY};
use crate::reader::{has_summary, summary_definitions, Bag, FileStats};
use crate::salvage::{FileSource, Salvage, SalvageError};
use crate::session::{sessions_from_events, SessionEvent, SESSIONS_CUSTOM_DATA_KEY};
use crate::writer::{bag_metadata, PROFILE};

/// Suffix of the name the original of a rebuilt file (or a replaced metadata.yaml) is kept under.
pub const DAMAGED_SUFFIX: &str = "damaged";

/// A byte range of a file that could not be read, and what it held where the file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Loss {
    pub start: u64,
    pub end: u64,
    pub reason: String,
    /// Messages lost per topic (`channel <id>` when the channel's definition was lost too); empty
    /// when the file does not say (a file cut inside its last chunk).
    pub messages_by_topic: BTreeMap<String, u64>,
}

/// How one file came out of recovery.
#[derive(Debug)]
pub enum FileRecovery {
    /// It had a summary and every record of it read: left untouched.
    Complete { path: PathBuf },
    /// Rebuilt under its own name from every record that reads; the original kept as `kept_as`.
    Rebuilt {
        path: PathBuf,
        kept_as: PathBuf,
        messages: u64,
        chunks: u64,
        lost: Vec<Loss>,
        /// Messages that read but whose channel was defined only in a lost range, per channel id.
        without_channel: BTreeMap<u16, u64>,
    },
}

/// Result of [`recover_bag`].
#[derive(Debug)]
pub struct RecoverReport {
    pub files: Vec<FileRecovery>,
    pub metadata: BagMetadata,
    /// Where the metadata.yaml the rebuilt one replaced was kept (`None`: there was none, or it was
    /// the same).
    pub metadata_kept_as: Option<PathBuf>,
}

/// Progress of a long operation: bytes of `file` done out of `total`.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    pub file: &'a Path,
    pub done_bytes: u64,
    pub total_bytes: u64,
}

/// Recovers every file of the bag directory that needs it, then rebuilds metadata.yaml.
pub fn recover_bag(dir: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<RecoverReport> {
    let bag = Bag::open(dir)?;
    let mut files = Vec::new();
    for p in &bag.files {
        if needs_rebuild(p, progress)? {
            files.push(recover_file(p, progress)?);
        } else {
            files.push(FileRecovery::Complete { path: p.clone() });
        }
    }
    let ros_distro = bag.metadata.as_ref().map_or_else(|| "jazzy".to_string(), |m| m.ros_distro.clone());
    let metadata = rebuild_metadata(&bag.dir, &ros_distro)?;
    let old_path = bag.dir.join(METADATA_FILE);
    let metadata_kept_as = match std::fs::read(&old_path) {
        Ok(old) if old != metadata.to_yaml().as_bytes() => Some(keep_aside(&old_path, DAMAGED_SUFFIX)?),
        Ok(_) => None,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io_err(&old_path)(e)),
    };
    metadata.write(&bag.dir)?;
    info!(dir = %bag.dir.display(), messages = metadata.message_count, "metadata.yaml rebuilt");
    Ok(RecoverReport { files, metadata, metadata_kept_as })
}

/// Whether a file must be rebuilt: it has no usable summary, or some record of its data does not read.
fn needs_rebuild(path: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<bool> {
    match has_summary(path) {
        Ok(true) => {}
        Ok(false) => return Ok(true),
        Err(e @ BagError::WrongProfile { .. }) => return Err(e),
        Err(e @ BagError::Io { .. }) => return Err(e),
        Err(_) => return Ok(true),
    }
    let mut salvage = open_salvage(path)?;
    let mut last_report = 0;
    while let Some(rec) = salvage.next_record().map_err(|e| salvage_err(path, e))? {
        if let Record::Header(h) = &rec {
            if h.profile != PROFILE {
                return Err(BagError::WrongProfile { path: path.to_path_buf(), profile: h.profile.clone() });
            }
        }
        report(path, &salvage, &mut last_report, progress);
    }
    Ok(!salvage.lost().is_empty())
}

fn open_salvage(path: &Path) -> Result<Salvage<FileSource>> {
    let file = File::open(path).map_err(io_err(path))?;
    let src = FileSource::new(file).map_err(io_err(path))?;
    Salvage::new(src).map_err(|e| salvage_err(path, e))
}

fn salvage_err(path: &Path, e: SalvageError) -> BagError {
    match e {
        SalvageError::NotMcap => BagError::Mcap { path: path.to_path_buf(), offset: 0, source: mcap::McapError::BadMagic },
        SalvageError::Io(source) => BagError::Io { path: path.to_path_buf(), source },
    }
}

fn report<S: crate::salvage::Source>(path: &Path, s: &Salvage<S>, last: &mut u64, progress: &mut dyn FnMut(Progress<'_>)) {
    let (done, total) = s.progress();
    if done >= *last + 64 * 1024 * 1024 || done == total {
        *last = done;
        progress(Progress { file: path, done_bytes: done, total_bytes: total });
    }
}

/// metadata.yaml as the bag's files say it should be (all files must have summaries, or be scanned).
pub fn rebuild_metadata(dir: &Path, ros_distro: &str) -> Result<BagMetadata> {
    let bag = Bag::open(dir)?;
    let stats = bag.file_stats()?;
    let mut topics: Vec<TopicWithMessageCount> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut events: Vec<SessionEvent> = Vec::new();
    let mut files = Vec::new();
    for s in &stats {
        for (id, t) in &s.topics {
            let i = *index.entry(t.name.clone()).or_insert_with(|| {
                topics.push(TopicWithMessageCount {
                    topic_metadata: TopicMetadata {
                        name: t.name.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: t.message_encoding.clone(),
                        offered_qos_profiles: t.qos_yaml.clone(),
                        type_description_hash: t.type_hash.clone(),
                    },
                    message_count: 0,
                });
                topics.len() - 1
            });
            topics[i].message_count += s.counts.get(id).copied().unwrap_or(0);
        }
        events.extend(s.session_events.iter().cloned());
        files.push(file_metadata(s));
    }
    let mut custom = BTreeMap::new();
    let sessions = sessions_from_events(&events);
    if !sessions.is_empty() {
        custom.insert(SESSIONS_CUSTOM_DATA_KEY.to_string(), serde_yaml::to_string(&sessions).unwrap_or_default());
    }
    Ok(bag_metadata(files, topics, custom, ros_distro))
}

fn file_metadata(s: &FileStats) -> FileMetadata {
    let start = s.start_ns.unwrap_or(0);
    FileMetadata {
        path: s.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        starting_time: SinceEpoch { nanoseconds_since_epoch: start },
        duration: Nanoseconds {
            nanoseconds: s.end_ns.unwrap_or(start).saturating_sub(start),
        },
        message_count: s.message_count,
    }
}

/// Rebuilds one file from every record of it that reads, with a summary, under its own name; the
/// original is kept as `<name>.damaged` first. The rebuilt file is synced before it is renamed into
/// place, and the directory after.
pub fn recover_file(path: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<FileRecovery> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(crate::durable::unique_temp_name(&format!("{name}.recovering")));
    let rebuilt = match rewrite(path, &tmp, progress) {
        Ok(r) => r,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    let kept_as = match keep_aside(path, DAMAGED_SUFFIX) {
        Ok(k) => k,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        sync_dir(dir)?;
    }
    let Rewritten { messages, chunks, lost, without_channel } = rebuilt;
    for l in &lost {
        warn!(file = %path.display(), start = l.start, end = l.end, reason = %l.reason, messages = ?l.messages_by_topic, "unreadable bytes skipped");
    }
    info!(file = %path.display(), kept_as = %kept_as.display(), messages, chunks, "file rebuilt");
    Ok(FileRecovery::Rebuilt { path: path.to_path_buf(), kept_as, messages, chunks, lost, without_channel })
}

/// Schemas (name, encoding, text) and channels by id, from a file's summary section.
#[derive(Default)]
struct Definitions {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, mcap::records::Channel>,
}

impl Definitions {
    fn of(path: &Path) -> Self {
        let mut d = Self::default();
        for r in summary_definitions(path).unwrap_or_default() {
            match r {
                Record::Schema { header, data } => {
                    d.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                Record::Channel(c) => {
                    d.channels.insert(c.id, c);
                }
                _ => {}
            }
        }
        d
    }
}

struct Rewritten {
    messages: u64,
    chunks: u64,
    lost: Vec<Loss>,
    without_channel: BTreeMap<u16, u64>,
}

fn rewrite(path: &Path, tmp: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<Rewritten> {
    let mut salvage = open_salvage(path)?;
    let out = File::create(tmp).map_err(io_err(tmp))?;
    let wrap = |source| BagError::Write { path: tmp.to_path_buf(), source };
    let mut w = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(concat!("rcp_bagfile ", env!("CARGO_PKG_VERSION"), " (recovered)"))
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::with_capacity(256 * 1024, out))
        .map_err(wrap)?;
    let mut messages = 0u64;
    let mut topics: HashMap<u16, String> = HashMap::new();
    let mut schema_ids: HashSet<u16> = HashSet::new();
    // The summary's schemas and channels, read when a message's channel was defined in a lost chunk.
    let mut summary: Option<Definitions> = None;
    let mut without_channel: BTreeMap<u16, u64> = BTreeMap::new();
    let mut last_report = 0u64;
    let (mut start, mut end) = (u64::MAX, 0u64);
    while let Some(rec) = salvage.next_record().map_err(|e| salvage_err(path, e))? {
        report(path, &salvage, &mut last_report, progress);
        match rec {
            Record::Header(h) if h.profile != PROFILE => {
                return Err(BagError::WrongProfile { path: path.to_path_buf(), profile: h.profile });
            }
            // Seen again when the walk runs on into a summary section (a damaged data end record).
            Record::Schema { header, .. } if schema_ids.contains(&header.id) => {}
            Record::Channel(c) if topics.contains_key(&c.id) => {}
            Record::Schema { header, data } if header.id != 0 => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data).map_err(wrap)?;
                schema_ids.insert(header.id);
            }
            Record::Channel(c) => {
                w.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(wrap)?;
                topics.insert(c.id, c.topic.clone());
            }
            Record::Message { header, data } => {
                if !topics.contains_key(&header.channel_id) {
                    let defs = summary.get_or_insert_with(|| Definitions::of(path));
                    match defs.channels.get(&header.channel_id) {
                        Some(c) => {
                            if c.schema_id != 0 && schema_ids.insert(c.schema_id) {
                                let Some((name, encoding, data)) = defs.schemas.get(&c.schema_id) else {
                                    *without_channel.entry(header.channel_id).or_insert(0) += 1;
                                    continue;
                                };
                                w.add_schema_with_id(c.schema_id, name, encoding, data).map_err(wrap)?;
                            }
                            w.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)
                                .map_err(wrap)?;
                            topics.insert(c.id, c.topic.clone());
                        }
                        None => {
                            *without_channel.entry(header.channel_id).or_insert(0) += 1;
                            continue;
                        }
                    }
                }
                w.write_to_known_channel(&header, &data).map_err(wrap)?;
                messages += 1;
                start = start.min(header.log_time);
                end = end.max(header.log_time);
            }
            Record::Metadata(m) if m.name != ROSBAG2_RECORD => w.write_metadata(&m).map_err(wrap)?,
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(wrap)?,
            _ => {}
        }
    }
    let chunks = salvage.chunks;
    let topic_of = |id: &u16| topics.get(id).cloned().unwrap_or_else(|| format!("channel {id}"));
    let lost = salvage
        .lost()
        .iter()
        .map(|l| Loss {
            start: l.start,
            end: l.end,
            reason: l.reason.clone(),
            messages_by_topic: l.messages_by_channel.iter().fold(BTreeMap::new(), |mut m, (id, n)| {
                *m.entry(topic_of(id)).or_insert(0) += n;
                m
            }),
        })
        .collect();
    // The file's own view of itself; recover_bag writes the bag-wide metadata.yaml afterwards.
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let file_meta = FileMetadata {
        path: name,
        starting_time: SinceEpoch { nanoseconds_since_epoch: if messages > 0 { start } else { 0 } },
        duration: Nanoseconds { nanoseconds: if messages > 0 { end - start } else { 0 } },
        message_count: messages,
    };
    let meta = bag_metadata(vec![file_meta], Vec::new(), BTreeMap::new(), "");
    w.write_metadata(&Metadata {
        name: ROSBAG2_RECORD.to_string(),
        metadata: BTreeMap::from([(SERIALIZED_METADATA_KEY.to_string(), meta.to_yaml())]),
    })
    .map_err(wrap)?;
    w.finish().map_err(wrap)?;
    let file = w
        .into_inner()
        .into_inner()
        .map_err(|e| BagError::Io { path: tmp.to_path_buf(), source: e.into_error() })?;
    file.sync_all().map_err(io_err(tmp))?;
    Ok(Rewritten { messages, chunks, lost, without_channel })
}
