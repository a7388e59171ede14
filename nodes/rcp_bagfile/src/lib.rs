//! rosbag2-compatible MCAP bags: writer, reader, metadata.yaml, recovery of unfinished or damaged files.
//!
//! Layout written (what `ros2 bag info` and the PyPI readers expect): `bags/<UTC start>/metadata.yaml` and `<dir name>_<N>.mcap`,
//! profile `ros2`, `ros2msg` schemas, `cdr` channels with `offered_qos_profiles` and
//! `topic_type_hash` metadata, zstd chunks, summary with statistics, a `rosbag2` metadata record, and
//! RCP session markers (see [`session`]).
pub mod durable;
pub mod error;
pub mod metadata;
pub mod qos;
pub mod reader;
pub mod recover;
pub mod salvage;
pub mod session;
mod stream;
pub mod writer;

pub use error::{BagError, Result};
pub use metadata::BagMetadata;
pub use qos::{Durability, History, QosProfile, Reliability};
pub use reader::{Bag, BagInfo, BagMessage, FileStats, MessageFilter, Messages, TopicInfo, TopicSummary};
pub use recover::{recover_bag, recover_file, FileRecovery, Loss, Progress, RecoverReport, DAMAGED_SUFFIX};
pub use session::{Session, SessionEvent, SessionTracker};
pub use writer::{BagWriter, ChunkCompression, TopicId, TopicSpec, WriterOptions};
