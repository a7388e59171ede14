//! The relay's writer of one topic on the far side: it never blocks the link thread, and it replaces itself when
//! a dead reader holds its send window.
//!
//! RustDDS keeps a reliable writer's send window (8192 samples) until every matched reliable reader has
//! acknowledged; a reader killed without leaving the graph acknowledges nothing until its participant's lease
//! ends (50 s). A writer that waited for room (the discovered writer's `max_blocking_time`, typically 100 ms)
//! would then hold up the link thread, and so every topic of that direction. This writer takes the mirrored QoS
//! with no blocking time, so a full window fails the write at once, and after
//! [`STALL_AFTER`] of failures only it creates a new writer: the live readers
//! match it within milliseconds, and the dead one can only fill its window again 8192 samples later. The
//! simulator's telemetry does the same (`rcp_common::telemetry`).

use std::time::Instant;

use rcp_common::raw::{RawAdapter, RawSample};
use rcp_common::telemetry::{StallWatch, STALL_AFTER};
use ros2_client::dds::rustdds::{
    self,
    no_key::DataWriter,
    policy::Reliability,
    Publisher, QosPolicies, QosPolicyBuilder, Topic,
};
use tracing::{debug, warn};

/// `qos` with a reliable writer's blocking time set to zero: a full window fails the write instead of waiting.
pub fn never_blocking(qos: &QosPolicies) -> QosPolicies {
    match qos.reliability() {
        Some(Reliability::Reliable { .. }) => qos.modify_by(
            &QosPolicyBuilder::new().reliability(Reliability::Reliable { max_blocking_time: rustdds::Duration::ZERO }).build(),
        ),
        _ => qos.clone(),
    }
}

/// A writer of raw samples on one topic of the destination domain.
pub(crate) struct RelayWriter {
    publisher: Publisher,
    topic: Topic,
    qos: QosPolicies,
    writer: DataWriter<RawSample, RawAdapter>,
    watch: StallWatch,
    epoch: Instant,
    replaced: u64,
}

impl RelayWriter {
    /// A writer on `topic` with `qos` (made [`never_blocking`]).
    pub(crate) fn new(publisher: Publisher, topic: Topic, qos: &QosPolicies) -> Result<Self, rustdds::dds::CreateError> {
        let qos = never_blocking(qos);
        let writer = publisher.create_datawriter_no_key::<RawSample, RawAdapter>(&topic, Some(qos.clone()))?;
        Ok(Self { publisher, topic, qos, writer, watch: StallWatch::new(STALL_AFTER), epoch: Instant::now(), replaced: 0 })
    }

    /// Writes one little-endian CDR body. A failed write (a full window, a reader gone) is counted towards a
    /// replacement, never waited for.
    pub(crate) fn write(&mut self, direction: &str, topic: &str, body: Vec<u8>) {
        let ok = match self.writer.write(RawSample::little_endian(body), None) {
            Ok(()) => true,
            Err(e) => {
                // Once per run of failures, as the telemetry publisher does: at 1 kHz every write fails.
                if !self.watch.failing() {
                    debug!(direction, topic, error = %e, "write failed");
                }
                false
            }
        };
        if !self.watch.record(ok, self.epoch.elapsed().as_secs_f64()) {
            return;
        }
        match self.publisher.create_datawriter_no_key::<RawSample, RawAdapter>(&self.topic, Some(self.qos.clone())) {
            Ok(w) => {
                self.writer = w;
                self.replaced += 1;
                warn!(direction, topic, replaced = self.replaced,
                    "every write failed for {STALL_AFTER:?} (a reader that died without leaving holds the window): writer replaced");
            }
            Err(e) => warn!(direction, topic, error = %e, "stalled writer could not be replaced"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::policy::{Durability, History};

    #[test]
    fn a_reliable_writer_never_blocks_and_keeps_the_rest_of_its_qos() {
        let mirrored = crate::dds::mirrored_qos(
            Some(Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) }),
            Some(Durability::TransientLocal),
            7,
        );
        let w = never_blocking(&mirrored);
        assert_eq!(w.reliability(), Some(Reliability::Reliable { max_blocking_time: rustdds::Duration::ZERO }));
        assert_eq!(w.durability(), Some(Durability::TransientLocal));
        assert_eq!(w.history(), Some(History::KeepLast { depth: 7 }));
    }

    #[test]
    fn a_best_effort_writer_is_left_as_it_is() {
        let mirrored = crate::dds::mirrored_qos(Some(Reliability::BestEffort), None, 3);
        assert_eq!(never_blocking(&mirrored), mirrored);
    }
}
