//! The one error type of the crate: every way a bag can fail to be written, read or recovered.
use std::path::PathBuf;

/// What went wrong with a bag. Corrupt or truncated input always ends up here, never in a panic.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a bag (no metadata.yaml and no .mcap file)")]
    NotABag { path: PathBuf },
    #[error("{path}: bag directory already exists")]
    AlreadyExists { path: PathBuf },
    #[error("{path}: invalid metadata.yaml: {source}")]
    Metadata {
        path: PathBuf,
        #[source]
        source: serde_yaml::Error,
    },
    #[error("{path}: MCAP error at byte {offset}: {source}")]
    Mcap {
        path: PathBuf,
        offset: u64,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path}: file ends at byte {offset} in the middle of a record (unfinished recording? try `rcp_bag recover`)")]
    Truncated { path: PathBuf, offset: u64 },
    #[error("{path}: {what} at byte {offset} claims {len} bytes, beyond the file's {file_len} (a damaged or crafted file; try `rcp_bag recover`)")]
    LengthBeyondFile { path: PathBuf, what: &'static str, offset: u64, len: u64, file_len: u64 },
    #[error("{path}: {len} bytes, more than the {limit} a metadata.yaml may have")]
    MetadataTooLarge { path: PathBuf, len: u64, limit: u64 },
    #[error("{path}: MCAP profile is `{profile}`, expected `ros2`")]
    WrongProfile { path: PathBuf, profile: String },
    #[error("{path}: message on channel {channel} that no channel record declared")]
    UnknownChannel { path: PathBuf, channel: u16 },
    #[error("topic id {topic} was not returned by add_topic")]
    UnknownTopic { topic: usize },
    #[error("topic `{topic}` added twice with different types (`{first}` then `{second}`)")]
    ConflictingTopic {
        topic: String,
        first: String,
        second: String,
    },
    #[error("writing to MCAP file {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("the bag writer failed earlier and cannot write any more")]
    WriterFailed,
    #[error("invalid session record in {path}: {reason}")]
    BadSessionRecord { path: PathBuf, reason: String },
}

/// Result with [`BagError`].
pub type Result<T, E = BagError> = std::result::Result<T, E>;

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BagError {
    let path = path.into();
    move |source| BagError::Io { path, source }
}
