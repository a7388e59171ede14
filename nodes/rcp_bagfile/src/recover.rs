//! `recover`: turns files a hard kill left without summary into valid, indexed MCAP files (every
//! complete chunk kept) and rebuilds metadata.yaml from what the files really hold.
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{Metadata, Record};
use tracing::info;

use crate::error::{io_err, BagError, Result};
use crate::metadata::{BagMetadata, FileMetadata, Nanoseconds, SinceEpoch, TopicMetadata, TopicWithMessageCount, ROSBAG2_RECORD, SERIALIZED_METADATA_KEY};
use crate::reader::{Bag, FileStats};
use crate::session::{sessions_from_events, SessionEvent, SESSIONS_CUSTOM_DATA_KEY};
use crate::writer::{bag_metadata, PROFILE};

/// How one file came out of recovery.
#[derive(Debug)]
pub enum FileRecovery {
    /// It had a valid summary already: left untouched.
    Complete { path: PathBuf },
    /// Rewritten with a summary. `stopped_at` is the truncation or corruption that ended the scan
    /// (what followed it is lost: at most the chunk being written when the recorder died).
    Rebuilt {
        path: PathBuf,
        messages: u64,
        chunks: u64,
        stopped_at: Option<BagError>,
    },
}

/// Result of [`recover_bag`].
#[derive(Debug)]
pub struct RecoverReport {
    pub files: Vec<FileRecovery>,
    pub metadata: BagMetadata,
}

/// Progress of a long operation: bytes of `file` done out of `total`.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    pub file: &'a Path,
    pub done_bytes: u64,
    pub total_bytes: u64,
}

/// Recovers every file of the bag directory that needs it, then rewrites metadata.yaml.
pub fn recover_bag(dir: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<RecoverReport> {
    let bag = Bag::open(dir)?;
    let mut files = Vec::new();
    for p in &bag.files {
        let stats = FileStats::read(p)?;
        if stats.complete {
            files.push(FileRecovery::Complete { path: p.clone() });
        } else {
            files.push(recover_file(p, progress)?);
        }
    }
    let ros_distro = bag.metadata.as_ref().map_or_else(|| "jazzy".to_string(), |m| m.ros_distro.clone());
    let metadata = rebuild_metadata(dir, &ros_distro)?;
    metadata.write(dir)?;
    info!(dir = %dir.display(), messages = metadata.message_count, "metadata.yaml rebuilt");
    Ok(RecoverReport { files, metadata })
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

/// Rewrites one file from its complete records, with summary, replacing it atomically.
pub fn recover_file(path: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<FileRecovery> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.recovering"));
    let result = rewrite(path, &tmp, progress);
    match result {
        Ok(r) => {
            std::fs::rename(&tmp, path).map_err(io_err(path))?;
            Ok(r)
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

fn rewrite(path: &Path, tmp: &Path, progress: &mut dyn FnMut(Progress<'_>)) -> Result<FileRecovery> {
    let mut stream = crate::stream::RecordStream::open(path)?;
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
    let mut stopped_at = None;
    let mut known_channels = std::collections::HashSet::new();
    let mut last_report = 0u64;
    let (mut start, mut end) = (u64::MAX, 0u64);
    while let Some(rec) = stream.next_record() {
        let (done, total) = stream.progress();
        if done >= last_report + 64 * 1024 * 1024 || done == total {
            last_report = done;
            progress(Progress { file: path, done_bytes: done, total_bytes: total });
        }
        match rec {
            Ok(Record::Header(h)) if h.profile != PROFILE => {
                return Err(BagError::WrongProfile { path: path.to_path_buf(), profile: h.profile });
            }
            Ok(Record::Schema { header, data }) if header.id != 0 => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data).map_err(wrap)?;
            }
            Ok(Record::Channel(c)) => {
                w.add_channel_with_id(c.id, c.schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(wrap)?;
                known_channels.insert(c.id);
            }
            Ok(Record::Message { header, data }) => {
                if !known_channels.contains(&header.channel_id) {
                    stopped_at = Some(BagError::UnknownChannel { path: path.to_path_buf(), channel: header.channel_id });
                    break;
                }
                w.write_to_known_channel(&header, &data).map_err(wrap)?;
                messages += 1;
                start = start.min(header.log_time);
                end = end.max(header.log_time);
            }
            Ok(Record::Metadata(m)) if m.name != ROSBAG2_RECORD => w.write_metadata(&m).map_err(wrap)?,
            Ok(Record::Attachment { header, data, .. }) => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(wrap)?,
            Ok(_) => {}
            Err(e) => {
                stopped_at = Some(e);
                break;
            }
        }
    }
    let chunks = stream.chunks;
    // The file's own view of itself; recover_bag writes the bag-wide metadata.yaml afterwards.
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let file_meta = FileMetadata {
        path: name.clone(),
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
    info!(file = %path.display(), messages, chunks, "file recovered");
    Ok(FileRecovery::Rebuilt { path: path.to_path_buf(), messages, chunks, stopped_at })
}
