//! Periodic telemetry publishers that recover from a send window held by a dead subscriber.
//!
//! RustDDS keeps a reliable writer's send window (8192 samples) until every matched reliable reader has
//! acknowledged. A subscriber killed without leaving the graph acknowledges nothing until DDS drops its
//! participant at the end of its lease (50 s): once the window is full, every publish fails for every
//! subscriber, the live ones too (README, Known issues). A [`TelemetryPublisher`] publishes with
//! [`qos::telemetry`] (a full window fails at once instead of blocking) and, when every
//! publish has failed for [`STALL_AFTER`], replaces its writer with a new one: the new writer starts with an
//! empty window, the live subscribers match it within milliseconds, and the dead one can only fill it again
//! (8192 samples later) until its lease ends.
//!
//! The decision is [`StallWatch`], sans-IO.

use std::time::{Duration, Instant};

use ros2_client::qos::QosProfile;
use ros2_client::Publisher;

use crate::{qos, CommonError, RosNode};

/// Publishing has failed this long without a success: the writer is replaced.
pub const STALL_AFTER: Duration = Duration::from_secs(1);

/// Tells when a writer whose publishes keep failing has been stalled long enough to be replaced.
#[derive(Debug, Clone)]
pub struct StallWatch {
    after_s: f64,
    failing_since_s: Option<f64>,
}

impl StallWatch {
    /// A watch that calls for a replacement after `after` of failures only.
    #[must_use]
    pub fn new(after: Duration) -> Self {
        Self { after_s: after.as_secs_f64(), failing_since_s: None }
    }

    /// Records the outcome of one publish at `now_s` (seconds on any monotonic clock); true when the writer
    /// should be replaced now (the watch then starts over).
    pub fn record(&mut self, ok: bool, now_s: f64) -> bool {
        if ok {
            self.failing_since_s = None;
            return false;
        }
        let since = *self.failing_since_s.get_or_insert(now_s);
        if now_s - since >= self.after_s {
            self.failing_since_s = None;
            return true;
        }
        false
    }

    /// Whether the last publish failed.
    #[must_use]
    pub fn failing(&self) -> bool {
        self.failing_since_s.is_some()
    }
}

/// A publisher of periodic telemetry on one topic: see the module documentation.
pub struct TelemetryPublisher<T: rcp_msgs::RosMessage> {
    topic: String,
    qos: QosProfile,
    publisher: Publisher<T>,
    watch: StallWatch,
    epoch: Instant,
    replaced: u64,
    dropped: u64,
}

impl<T: rcp_msgs::RosMessage> std::fmt::Debug for TelemetryPublisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TelemetryPublisher")
            .field("topic", &self.topic)
            .field("replaced", &self.replaced)
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

impl<T: rcp_msgs::RosMessage + serde::Serialize> TelemetryPublisher<T> {
    /// A publisher on `topic`, reliable, keep last `depth`.
    ///
    /// # Errors
    /// When the topic or the writer cannot be created.
    pub fn new(node: &mut RosNode, topic: &str, depth: usize) -> Result<Self, CommonError> {
        let qos = qos::telemetry(depth);
        let publisher = node.publisher::<T>(topic, &qos)?;
        Ok(Self {
            topic: topic.to_owned(),
            qos,
            publisher,
            watch: StallWatch::new(STALL_AFTER),
            epoch: Instant::now(),
            replaced: 0,
            dropped: 0,
        })
    }

    /// Publishes `msg`; a sample that cannot be sent is dropped (the next one replaces it), and a writer
    /// stalled for [`STALL_AFTER`] is replaced.
    pub fn publish(&mut self, node: &mut RosNode, msg: T) {
        let result = self.publisher.publish(msg);
        let ok = result.is_ok();
        if let Err(e) = result {
            self.dropped += 1;
            if !self.watch.failing() {
                tracing::debug!(topic = %self.topic, error = ?e, "publish failed");
            }
        }
        if self.watch.record(ok, self.epoch.elapsed().as_secs_f64()) {
            match node.publisher::<T>(&self.topic, &self.qos) {
                Ok(p) => {
                    self.publisher = p;
                    self.replaced += 1;
                    tracing::warn!(
                        topic = %self.topic, dropped = self.dropped, replaced = self.replaced,
                        "every publish failed for {} s (a subscriber that stopped acknowledging, e.g. a killed \
                         node, holds the send window until DDS drops it): writer replaced",
                        STALL_AFTER.as_secs_f64()
                    );
                }
                Err(e) => tracing::warn!(topic = %self.topic, error = %e, "stalled writer not replaced"),
            }
        }
    }

    /// How many times the writer was replaced.
    #[must_use]
    pub fn replaced(&self) -> u64 {
        self.replaced
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_writer_is_replaced_only_after_failing_without_a_break_for_the_whole_time() {
        let mut w = StallWatch::new(Duration::from_secs(1));
        assert!(!w.record(true, 0.0));
        assert!(!w.record(false, 0.1));
        assert!(!w.record(false, 0.9));
        // A success in between starts the count again.
        assert!(!w.record(true, 1.0));
        assert!(!w.failing());
        assert!(!w.record(false, 1.5));
        assert!(!w.record(false, 2.4));
        assert!(w.record(false, 2.5));
        // After a replacement the watch starts over.
        assert!(!w.failing());
        assert!(!w.record(false, 2.6));
        assert!(w.record(false, 3.6));
    }
}
