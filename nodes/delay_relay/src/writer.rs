//! The relay's writer of one topic on the far side: it never blocks the link thread, and a reader that died
//! without leaving costs the live readers nothing.
//!
//! The writer takes the mirrored QoS with no blocking time ([`never_blocking`]): a writer that waited for room
//! in its send window (the discovered writer's `max_blocking_time`, typically 100 ms) would hold up the link
//! thread, and so every topic of that direction. A dead reader fills that window (RustDDS keeps 8192 samples until
//! every matched reliable reader has acknowledged them, and a reader killed with SIGKILL stays matched until its
//! participant's lease ends), so the writer watches the acknowledgements and switches to a second writer before the
//! live readers would miss anything: the rules are in [`crate::handover`], which this module carries out. RustDDS
//! offers no view of which reader acknowledges what (`get_matched_subscriptions` is a placeholder that panics), only
//! whether all of them have acknowledged everything written so far; that is the probe.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use rcp_common::raw::{RawAdapter, RawSample};
use ros2_client::dds::rustdds::{
    self,
    dds::WriteError,
    no_key::DataWriter,
    policy::Reliability,
    Publisher, QosPolicies, QosPolicyBuilder, Topic,
};
use tracing::{debug, warn};

use crate::handover::{Action, Handover, Switch, RETIRE_AFTER};

/// `qos` with a reliable writer's blocking time set to zero: a full window fails the write instead of waiting.
pub fn never_blocking(qos: &QosPolicies) -> QosPolicies {
    match qos.reliability() {
        Some(Reliability::Reliable { .. }) => qos.modify_by(
            &QosPolicyBuilder::new().reliability(Reliability::Reliable { max_blocking_time: rustdds::Duration::ZERO }).build(),
        ),
        _ => qos.clone(),
    }
}

type Writer = DataWriter<RawSample, RawAdapter>;

/// Ends once every matched reliable reader has acknowledged what the writer had written when it started.
type Probe = Pin<Box<dyn Future<Output = ()> + Send>>;

fn probe(writer: &Arc<Writer>) -> Probe {
    let writer = Arc::clone(writer);
    Box::pin(async move {
        let _ = writer.async_wait_for_acknowledgments().await;
    })
}

/// Where a relay writer writes and what it is called in the log.
#[derive(Debug, Clone)]
pub(crate) struct WriterSpec {
    pub direction: &'static str,
    pub topic_name: String,
    pub publisher: Publisher,
    pub topic: Topic,
    pub qos: QosPolicies,
    /// A reader that has acknowledged nothing for this long is taken for dead ([`crate::handover`], rule 2).
    pub dead_reader_timeout: Duration,
}

/// A writer of raw samples on one topic of the destination domain.
pub(crate) struct RelayWriter {
    spec: WriterSpec,
    reliable: bool,
    active: Arc<Writer>,
    standby: Option<Writer>,
    retired: Option<Arc<Writer>>,
    probe: Option<Probe>,
    handover: Handover,
    epoch: Instant,
    switches: u64,
    dropped: u64,
}

impl RelayWriter {
    /// A writer on `spec.topic` with `spec.qos` (made [`never_blocking`]).
    pub(crate) fn new(mut spec: WriterSpec) -> Result<Self, rustdds::dds::CreateError> {
        spec.qos = never_blocking(&spec.qos);
        let reliable = matches!(spec.qos.reliability(), Some(Reliability::Reliable { .. }));
        let active = Arc::new(create(&spec)?);
        let handover = Handover::new(spec.dead_reader_timeout, RETIRE_AFTER);
        Ok(Self {
            spec,
            reliable,
            active,
            standby: None,
            retired: None,
            probe: None,
            handover,
            epoch: Instant::now(),
            switches: 0,
            dropped: 0,
        })
    }

    /// Writes one little-endian CDR body, never waiting: a full window switches writers, and the sample goes to
    /// the new one.
    pub(crate) fn write(&mut self, body: Vec<u8>) {
        let sample = RawSample::little_endian(body);
        if !self.reliable {
            // A best-effort writer is never refused for want of acknowledgements.
            if let Err(e) = self.active.write(sample, None) {
                debug!(direction = self.spec.direction, topic = %self.spec.topic_name, error = %e, "write failed");
            }
            return;
        }
        let now = self.epoch.elapsed();
        if self.probe_ended() {
            self.probe = None;
            if let Some(action) = self.handover.acknowledged() {
                self.carry_out(action, now);
            }
        }
        while let Some(action) = self.handover.due(now) {
            self.carry_out(action, now);
        }
        match self.active.write(sample, None) {
            Ok(()) => self.written(now),
            Err(WriteError::WouldBlock { data }) => self.switch(data, now),
            Err(e) => {
                self.dropped += 1;
                debug!(direction = self.spec.direction, topic = %self.spec.topic_name, error = %e, "write failed");
            }
        }
    }

    fn written(&mut self, now: Duration) {
        if let Some(action) = self.handover.written(now) {
            self.carry_out(action, now);
        }
    }

    fn probe_ended(&mut self) -> bool {
        let Some(p) = self.probe.as_mut() else { return false };
        // Polled at each write: nothing needs waking, the next write looks again.
        matches!(p.as_mut().poll(&mut Context::from_waker(Waker::noop())), Poll::Ready(()))
    }

    fn carry_out(&mut self, action: Action, now: Duration) {
        let (direction, topic) = (self.spec.direction, &self.spec.topic_name);
        match action {
            Action::StartProbe => self.probe = Some(probe(&self.active)),
            Action::CreateStandby => match create(&self.spec) {
                Ok(w) => {
                    self.standby = Some(w);
                    // Debug only: a loaded machine's live readers miss the timeout now and then, and it costs nothing.
                    debug!(direction, topic = %topic, timeout_s = self.spec.dead_reader_timeout.as_secs_f64(),
                        "a reader has acknowledged nothing for the dead-reader timeout: standby writer ready");
                }
                Err(e) => {
                    self.handover.create_failed(now);
                    warn!(direction, topic = %topic, error = %e, "standby writer could not be created");
                }
            },
            Action::DropStandby => {
                self.standby = None;
                debug!(direction, topic = %topic, "every reader acknowledges again: standby writer dropped");
            }
            Action::DropRetired => self.retired = None,
        }
    }

    /// The active writer's window is full: `sample` goes to the standby, else to a fresh writer.
    fn switch(&mut self, sample: RawSample, now: Duration) {
        let (direction, topic) = (self.spec.direction, &self.spec.topic_name);
        let plan = self.handover.refused(now);
        let next = match plan {
            Switch::ToStandby => self.standby.take().map(Ok),
            Switch::ToFresh => Some(create(&self.spec)),
            Switch::Drop => None,
        };
        let next = match next {
            Some(Ok(w)) => Arc::new(w),
            Some(Err(e)) => {
                self.handover.create_failed(now);
                self.dropped += 1;
                warn!(direction, topic = %topic, error = %e, "send window full and no writer to switch to: sample dropped");
                return;
            }
            None => {
                self.dropped += 1;
                return;
            }
        };
        self.retired = Some(std::mem::replace(&mut self.active, next));
        self.probe = None;
        self.handover.switched(now);
        self.switches += 1;
        warn!(direction, topic = %topic, switches = self.switches, dropped = self.dropped, standby = (plan == Switch::ToStandby),
            "send window full (a reader that died without leaving holds it): switched writers");
        match self.active.write(sample, None) {
            Ok(()) => self.written(now),
            Err(e) => {
                self.dropped += 1;
                debug!(direction, topic = %topic, error = %e, "write on the new writer failed");
            }
        }
    }
}

fn create(spec: &WriterSpec) -> Result<Writer, rustdds::dds::CreateError> {
    spec.publisher.create_datawriter_no_key::<RawSample, RawAdapter>(&spec.topic, Some(spec.qos.clone()))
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
