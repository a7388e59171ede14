//! Recorder node: records every topic of the robot domain to rosbag2-compatible MCAP, marking RCP sessions.
//!
//! `/recorder` subscribes type-agnostically (raw CDR, `rcp_common::raw`) to every ROS topic discovered on the domain,
//! late ones too, with readers of each publisher's reliability and durability ([`select`]), and writes one
//! bag per run into `<output_dir>/<UTC start>/` through `rcp_bagfile` ([`recording`]): schemas from
//! `rcp_msgs` (an unknown type is recorded with an empty schema and a warning, once), QoS profiles and type
//! hashes in channel metadata, files split at 512 MiB or 10 minutes, chunks flushed at least once a second and
//! synced to disk every `fsync_interval_s`, RCP sessions marked from `/rcp/transcript`. SIGINT/SIGTERM finish
//! the bag (summary and metadata.yaml). A bag a recorder killed hard left open is recovered by the next
//! recorder started on the same folder ([`leftover`]).
//!
//! What is recorded by default: every ROS topic (`rt/` DDS topics), `/rosout` and `/parameter_events`
//! included, as `ros2 bag record --all` does; services (`rq/`, `rr/`) and DDS-internal topics
//! (`ros_discovery_info`, `DCPS*`) never. The recorder's own publishers (its `/rosout` lines and parameter
//! events) are left out, so it never records itself.

pub mod dds;
pub mod leftover;
pub mod params;
pub mod recording;
pub mod select;

use std::path::PathBuf;
use std::time::Duration;

use rcp_bagfile::{BagError, BagMetadata};
use rcp_common::{CommonError, ParamError, RosNodeBuilder, Shutdown};
use tokio::sync::mpsc;
use tracing::{error, info};

pub use params::RecorderParams;
pub use recording::{Event, Recording, RecordingStats, TRANSCRIPT_TOPIC};

/// The ROS node name.
pub const NODE_NAME: &str = "recorder";

/// How often the file side is told the time when no message arrives (a quarter of the longest flush
/// budget, so a quiet bag is still flushed within about a second).
const TICK_PERIOD: Duration = Duration::from_millis(250);

/// The ROS distribution written into metadata.yaml: the one the wire format is built for.
pub const ROS_DISTRO: &str = if cfg!(feature = "humble") {
    "humble"
} else if cfg!(feature = "kilted") {
    "kilted"
} else {
    "jazzy"
};

/// What the recorder needs to run.
#[derive(Debug, Clone)]
pub struct RecorderConfig {
    pub node: RosNodeBuilder,
    /// Where a relative `output_dir` starts from (see [`params::base_dir`]).
    pub base_dir: PathBuf,
    /// Overrides the `output_dir` parameter (the binary's `--output`).
    pub output_dir: Option<PathBuf>,
}

/// What a finished recording produced.
#[derive(Debug, Clone)]
pub struct RecordReport {
    pub dir: PathBuf,
    pub metadata: BagMetadata,
    pub stats: RecordingStats,
    pub topics: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error(transparent)]
    Common(#[from] CommonError),
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("bag: {0}")]
    Bag(#[from] BagError),
    #[error("DDS: {0}")]
    Dds(#[from] dds::DdsError),
    #[error("the bag writer thread panicked")]
    WriterPanicked,
    #[error("starting the bag writer thread: {0}")]
    Thread(#[source] std::io::Error),
}

/// Records until `shutdown`, then finishes the bag and leaves the ROS graph.
pub async fn run(config: RecorderConfig, shutdown: Shutdown) -> Result<RecordReport, RecorderError> {
    let (node, params) = config.node.build::<RecorderParams>()?;
    let p = params.current();
    let opts = p.writer_options(ROS_DISTRO)?;
    let parent = config.output_dir.clone().unwrap_or_else(|| p.output_path(&config.base_dir));
    let recording = Recording::create_in(&parent, dds::now_ns(), opts)?;
    let dir = recording.dir();
    // Bags an earlier recorder left open (killed hard): recovered beside this run, which does not wait.
    let leftovers = leftover::left_open(&parent, &dir);
    if !leftovers.is_empty() {
        std::thread::Builder::new()
            .name("bag-recovery".into())
            .spawn(move || leftover::recover_all(&leftovers))
            .map_err(RecorderError::Thread)?;
    }
    let capacity = usize::try_from(p.queue_capacity).unwrap_or(20_000).max(16);
    let (tx, rx) = mpsc::channel::<Event>(capacity);
    let writer = std::thread::Builder::new()
        .name("bag-writer".into())
        .spawn(move || write_loop(recording, rx))
        .map_err(RecorderError::Thread)?;

    let depth = i32::try_from(p.reader_depth).unwrap_or(1000);
    let mut discovery = dds::Discovery::new(node.context().domain_participant(), depth, tx.clone(), shutdown.clone())?;
    let mut selection = p.selection().unwrap_or_default();
    let mut changes = params.subscribe();
    let mut scan = tokio::time::interval(Duration::from_secs_f64(p.discovery_period_s));
    scan.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut tick = tokio::time::interval(TICK_PERIOD);
    info!(dir = %dir.display(), "recorder up");
    let stop = shutdown.wait();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            _ = scan.tick() => {
                if changes.has_changed().unwrap_or(false) {
                    // Parameters are validated before they are applied, so the selection compiles.
                    selection = changes.borrow_and_update().selection().unwrap_or_default();
                    info!("topic selection changed: applies to topics discovered from now on");
                }
                discovery.scan(&selection).await;
            }
            _ = tick.tick() => {
                // A full queue means messages flow, and each write flushes when due by itself.
                let _ = tx.try_send(Event::Tick { now_ns: dds::now_ns() });
            }
        }
        if writer.is_finished() {
            break; // the file side failed: stop and report why below
        }
    }
    let topics = discovery.topic_count();
    shutdown.trigger(); // reader tasks of an early exit stop too
    discovery.join().await;
    drop(tx);
    let result = tokio::task::spawn_blocking(move || writer.join()).await;
    node.shutdown().await;
    let (metadata, stats) = match result {
        Ok(Ok(r)) => r?,
        _ => return Err(RecorderError::WriterPanicked),
    };
    info!(dir = %dir.display(), messages = stats.messages, bytes = stats.bytes, topics, sessions = stats.sessions_marked, "recording finished");
    Ok(RecordReport { dir, metadata, stats, topics })
}

/// The file side: applies events until every sender is gone, then finishes the bag.
fn write_loop(mut recording: Recording, mut rx: mpsc::Receiver<Event>) -> Result<(BagMetadata, RecordingStats), BagError> {
    while let Some(event) = rx.blocking_recv() {
        if let Err(e) = recording.handle(event) {
            error!(error = %e, "bag write failed: recording stops");
            return Err(e);
        }
    }
    recording.finish()
}
