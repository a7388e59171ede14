//! The DDS side: raw CDR forwarded between the robot's domain and the ground's, through the link.
//!
//! The relay never decodes a sample: a no-key reader with a pass-through adapter (`rcp_common::raw`)
//! hands over the CDR body, and a writer with the same adapter ([`crate::writer`], which never blocks
//! the link thread) puts it back on the other domain under the same topic and type name, so any type
//! crosses, including ones the project has no struct for.
//! Topics are found by scanning discovered writers; QoS (reliability, durability) is mirrored from
//! the first writer seen on a topic, with a configured history depth (discovery does not carry it).
//! Writers of the relay's own participants are never relayed back, which is what keeps a topic
//! carried both ways from echoing.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use futures::StreamExt;
use regex::Regex;
use rcp_common::raw::{ros_topic_name, RawAdapter, RawSample};
use ros2_client::dds::rustdds::{
    self,
    policy::{Durability, History, Reliability},
    DomainParticipant, Publisher, QosPolicies, QosPolicyBuilder, RTPSEntity,
    Subscriber, TopicKind, GUID,
};
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};

use crate::link::TopicId;
use crate::runner::LinkHandle;
use crate::writer::{RelayWriter, WriterSpec};

/// Reliability assumed when discovery leaves it out (the DDS default for writers).
const DEFAULT_RELIABILITY: Reliability =
    Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) };

/// A relay endpoint that could not be created.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    #[error("creating {what} for {topic}: {source}")]
    Create { what: &'static str, topic: String, source: rustdds::dds::CreateError },
    #[error("the link thread has stopped")]
    LinkStopped,
}

/// The QoS the relay uses for a topic, mirrored from a discovered writer.
pub fn mirrored_qos(reliability: Option<Reliability>, durability: Option<Durability>, depth: usize) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(reliability.unwrap_or(DEFAULT_RELIABILITY))
        .durability(durability.unwrap_or(Durability::Volatile))
        .history(History::KeepLast { depth: i32::try_from(depth).unwrap_or(i32::MAX) })
        .build()
}

/// Whether an endpoint belongs to one of the relay's own participants.
fn is_own(own: &[GUID; 2], endpoint: GUID) -> bool {
    own.iter().any(|p| p.prefix == endpoint.prefix)
}

/// One direction of the DDS relay: readers on `src`, writers on `dst`, the link in between.
pub(crate) struct Bridge {
    name: &'static str,
    src: DomainParticipant,
    dst: DomainParticipant,
    src_sub: Subscriber,
    dst_pub: Publisher,
    patterns: Vec<Regex>,
    link: LinkHandle,
    depth: usize,
    dead_reader_timeout: Duration,
    own: [GUID; 2],
    relayed: HashMap<String, TopicId>,
    next_id: u32,
    shutdown: CancellationToken,
    readers: Vec<tokio::task::JoinHandle<()>>,
}

impl std::fmt::Debug for Bridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge").field("name", &self.name).field("relayed", &self.relayed).finish_non_exhaustive()
    }
}

/// What a bridge is given.
pub(crate) struct BridgeSpec {
    pub name: &'static str,
    pub src: DomainParticipant,
    pub dst: DomainParticipant,
    pub patterns: Vec<Regex>,
    pub link: LinkHandle,
    pub depth: usize,
    pub dead_reader_timeout: Duration,
}

impl Bridge {
    pub(crate) fn new(spec: BridgeSpec, shutdown: CancellationToken) -> Result<Self, DdsError> {
        let qos = QosPolicyBuilder::new().build();
        let create = |what, source| DdsError::Create { what, topic: String::new(), source };
        let src_sub = spec.src.create_subscriber(&qos).map_err(|e| create("subscriber", e))?;
        let dst_pub = spec.dst.create_publisher(&qos).map_err(|e| create("publisher", e))?;
        let own = [spec.src.guid(), spec.dst.guid()];
        Ok(Self {
            name: spec.name,
            src: spec.src,
            dst: spec.dst,
            src_sub,
            dst_pub,
            patterns: spec.patterns,
            link: spec.link,
            depth: spec.depth,
            dead_reader_timeout: spec.dead_reader_timeout,
            own,
            relayed: HashMap::new(),
            next_id: 0,
            shutdown,
            readers: Vec::new(),
        })
    }

    /// Waits until every reader task has ended (after shutdown), so readers go before their participant.
    pub(crate) async fn join_readers(&mut self) {
        for r in self.readers.drain(..) {
            let _ = r.await;
        }
    }

    /// Topics relayed so far (ROS names).
    pub(crate) fn relayed(&self) -> impl Iterator<Item = &str> {
        self.relayed.keys().map(String::as_str)
    }

    /// Starts relaying every newly discovered writer's topic that the patterns select.
    pub(crate) fn scan(&mut self) {
        for w in self.src.discovered_writers() {
            let t = &w.publication_topic_data;
            if is_own(&self.own, t.key) {
                continue;
            }
            let Some(name) = ros_topic_name(&t.topic_name) else { continue };
            if self.relayed.contains_key(&name) || !self.patterns.iter().any(|p| p.is_match(&name)) {
                continue;
            }
            let qos = mirrored_qos(t.reliability, t.durability, self.depth);
            match self.relay(&t.topic_name, &t.type_name, &qos) {
                Ok(id) => {
                    info!(direction = self.name, topic = %name, type_name = %t.type_name,
                        reliability = ?t.reliability, durability = ?t.durability, "relaying");
                    self.relayed.insert(name, id);
                }
                Err(e) => warn!(direction = self.name, topic = %name, error = %e, "cannot relay"),
            }
        }
    }

    fn relay(&mut self, dds_topic: &str, type_name: &str, qos: &QosPolicies) -> Result<TopicId, DdsError> {
        let err = |what, source| DdsError::Create { what, topic: dds_topic.to_owned(), source };
        let src_topic = self
            .src
            .create_topic(dds_topic.to_owned(), type_name.to_owned(), qos, TopicKind::NoKey)
            .map_err(|e| err("source topic", e))?;
        let dst_topic = self
            .dst
            .create_topic(dds_topic.to_owned(), type_name.to_owned(), qos, TopicKind::NoKey)
            .map_err(|e| err("destination topic", e))?;
        let mut writer = RelayWriter::new(WriterSpec {
            direction: self.name,
            topic_name: dds_topic.to_owned(),
            publisher: self.dst_pub.clone(),
            topic: dst_topic,
            qos: qos.clone(),
            dead_reader_timeout: self.dead_reader_timeout,
        })
        .map_err(|e| err("writer", e))?;
        let reader = self
            .src_sub
            .create_datareader_no_key::<RawSample, RawAdapter>(&src_topic, Some(qos.clone()))
            .map_err(|e| err("reader", e))?;
        self.next_id += 1;
        let id = TopicId(self.next_id);
        self.link.route(id, Box::new(move |d| writer.write(d.bytes))).map_err(|_| DdsError::LinkStopped)?;
        let direction = self.name;
        let link = self.link.clone();
        let own = self.own;
        let shutdown = self.shutdown.clone();
        let topic_name = dds_topic.to_owned();
        self.readers.push(tokio::spawn(async move {
            let mut samples = reader.async_sample_stream();
            loop {
                let next = tokio::select! {
                    () = shutdown.cancelled() => break,
                    s = samples.next() => s,
                };
                match next {
                    Some(Ok(s)) => {
                        let at = Instant::now();
                        if is_own(&own, s.sample_info().writer_guid()) {
                            continue;
                        }
                        let sample = s.into_value();
                        // The writer on the other side announces every sample as little endian, what every
                        // ROS 2 RMW on the platforms in use writes.
                        if !sample.is_little_endian() {
                            debug!(direction, topic = %topic_name, "big-endian sample not relayed");
                            continue;
                        }
                        if link.submit_at(at, id, sample.body.to_vec()).is_err() {
                            debug!(direction, topic = %topic_name, "link input full: sample dropped");
                        }
                    }
                    Some(Err(e)) => debug!(direction, topic = %topic_name, error = %e, "read failed"),
                    None => break,
                }
            }
        }));
        Ok(id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_mirrors_the_writer() {
        let q = mirrored_qos(Some(Reliability::BestEffort), Some(Durability::TransientLocal), 7);
        assert_eq!(q.reliability(), Some(Reliability::BestEffort));
        assert_eq!(q.durability(), Some(Durability::TransientLocal));
        assert_eq!(q.history(), Some(History::KeepLast { depth: 7 }));
        let d = mirrored_qos(None, None, 10);
        assert!(matches!(d.reliability(), Some(Reliability::Reliable { .. })));
        assert_eq!(d.durability(), Some(Durability::Volatile));
    }
}
