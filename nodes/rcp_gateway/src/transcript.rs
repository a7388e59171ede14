//! The transcript hook: every line in and out of the gateway, with its session, direction and command id, for the
//! ROS side to publish on `/rcp/transcript`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::SystemTime;

use rcp_protocol::CommandId;
use tokio::sync::mpsc;

/// Which way a line went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Client to gateway.
    In,
    /// Gateway to client.
    Out,
}

/// One line of the dialogue.
#[derive(Debug, Clone, PartialEq)]
pub struct TranscriptEntry {
    /// The session (the gateway's own numbering, from 1).
    pub session: u64,
    /// Which way.
    pub direction: Direction,
    /// The command the line belongs to: the id given to an incoming line, or the command a reply, strategy request
    /// or progress notification is about; `None` for the greeting and other notifications.
    pub command: Option<CommandId>,
    /// The line without its terminator; CONNECT secrets are replaced by `***`.
    pub text: String,
    /// Wall-clock time the gateway handled it.
    pub stamp: SystemTime,
}

/// Receives every transcript entry. Called from the gateway's state task, so it must not block: hand the entry to
/// a bounded queue and drop when it is full.
pub trait TranscriptSink: Send + Sync + 'static {
    /// One entry.
    fn record(&self, entry: TranscriptEntry);
}

/// Discards the transcript.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTranscript;

impl TranscriptSink for NoTranscript {
    fn record(&self, _entry: TranscriptEntry) {}
}

/// Forwards entries into a bounded channel; entries that find it full are counted and dropped, so a slow consumer
/// (the ROS publisher) never slows the operators.
#[derive(Debug)]
pub struct ChannelTranscript {
    sender: mpsc::Sender<TranscriptEntry>,
    dropped: AtomicU64,
}

impl ChannelTranscript {
    /// A sink and the receiver of its entries.
    pub fn new(capacity: usize) -> (Self, mpsc::Receiver<TranscriptEntry>) {
        let (sender, receiver) = mpsc::channel(capacity.max(1));
        (ChannelTranscript { sender, dropped: AtomicU64::new(0) }, receiver)
    }

    /// Entries dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl TranscriptSink for ChannelTranscript {
    fn record(&self, entry: TranscriptEntry) {
        if self.sender.try_send(entry).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl<T: TranscriptSink> TranscriptSink for std::sync::Arc<T> {
    fn record(&self, entry: TranscriptEntry) {
        (**self).record(entry);
    }
}
