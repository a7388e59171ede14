//! The DDS side of the recorder: discovery polling, one raw-CDR reader per topic (more when publishers of
//! a topic need readers of different QoS), samples stamped and queued for the file side.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, RwLock};
use std::time::{SystemTime, UNIX_EPOCH};

use futures::{FutureExt, StreamExt};
use rcp_bagfile::TopicSpec;
use rustdds::{DomainParticipant, RTPSEntity, Subscriber, TopicKind, GUID};
use tokio::sync::mpsc;
use tracing::{debug, info, warn};

use rcp_common::raw::{ros_topic_name, ros_type_name, RawAdapter, RawSample};
use crate::recording::{Event, TopicIndex};
use crate::select::{common_class, owner_of, type_hash_from_user_data, QosClass, TopicSelection};

/// A reader that could not be created.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    #[error("creating {what} for {topic}: {source}")]
    Create {
        what: &'static str,
        topic: String,
        #[source]
        source: rustdds::dds::CreateError,
    },
}

/// Nanoseconds since the Unix epoch of the system clock (0 if the clock is before 1970).
pub fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// An RTPS timestamp (32.32 fixed point seconds since the epoch) in nanoseconds.
pub fn rtps_time_ns(ts: rustdds::Timestamp) -> u64 {
    let ticks = ts.to_ticks();
    let secs = ticks >> 32;
    let frac = ticks & 0xFFFF_FFFF;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

/// Which reader of a topic keeps which writer's samples (see [`owner_of`]).
#[derive(Debug, Default)]
struct Ownership {
    readers: Vec<QosClass>,
    writers: HashMap<GUID, QosClass>,
}

#[derive(Debug)]
struct Recorded {
    index: TopicIndex,
    type_name: String,
    dds_type: String,
    ownership: Arc<RwLock<Ownership>>,
    type_conflict_warned: bool,
}

/// Everything the reader tasks share.
#[derive(Debug, Clone)]
struct ReaderContext {
    tx: mpsc::Sender<Event>,
    own: GUID,
    shutdown: rcp_common::Shutdown,
}

/// A sample as the file side takes it, or `None` for one that is not recorded (the recorder's own, a
/// writer another reader of the topic keeps, a read error).
fn to_event(
    next: Result<rustdds::no_key::DataSample<RawSample>, rustdds::dds::ReadError>,
    ctx: &ReaderContext,
    ownership: &RwLock<Ownership>,
    reader_no: usize,
    index: TopicIndex,
    topic_name: &str,
) -> Option<Event> {
    let s = match next {
        Ok(s) => s,
        Err(e) => {
            debug!(topic = %topic_name, error = %e, "read failed");
            return None;
        }
    };
    let log_time_ns = now_ns();
    let info = s.sample_info();
    let writer = info.writer_guid();
    if writer.prefix == ctx.own.prefix {
        return None;
    }
    let keep = {
        let own = ownership.read().unwrap_or_else(|p| p.into_inner());
        own.readers.len() == 1 || owner_of(&own.readers, own.writers.get(&writer).copied()) == Some(reader_no)
    };
    if !keep {
        return None;
    }
    let publish_time_ns = info.source_timestamp().map_or(log_time_ns, rtps_time_ns);
    Some(Event::Sample { topic: index, log_time_ns, publish_time_ns, data: s.into_value().to_serialized() })
}

/// Finds topics and keeps one reader per topic and QoS class.
pub(crate) struct Discovery {
    participant: DomainParticipant,
    subscriber: Subscriber,
    depth: i32,
    ctx: ReaderContext,
    topics: BTreeMap<String, Recorded>,
    skipped_types: BTreeMap<String, String>,
    readers: Vec<tokio::task::JoinHandle<()>>,
}

impl std::fmt::Debug for Discovery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Discovery").field("topics", &self.topics.keys().collect::<Vec<_>>()).finish_non_exhaustive()
    }
}

impl Discovery {
    pub(crate) fn new(
        participant: DomainParticipant,
        depth: i32,
        tx: mpsc::Sender<Event>,
        shutdown: rcp_common::Shutdown,
    ) -> Result<Self, DdsError> {
        let subscriber = participant
            .create_subscriber(&rustdds::QosPolicyBuilder::new().build())
            .map_err(|source| DdsError::Create { what: "subscriber", topic: String::new(), source })?;
        let own = participant.guid();
        Ok(Self {
            participant,
            subscriber,
            depth,
            ctx: ReaderContext { tx, own, shutdown },
            topics: BTreeMap::new(),
            skipped_types: BTreeMap::new(),
            readers: Vec::new(),
        })
    }

    /// Topics recorded so far.
    pub(crate) fn topic_count(&self) -> usize {
        self.topics.len()
    }

    /// Looks at discovery once: new topics get registered and a reader; writers that the topic's
    /// readers cannot match get a reader of their own class. Returns how many topics are new.
    pub(crate) async fn scan(&mut self, selection: &TopicSelection) -> usize {
        let mut by_topic: BTreeMap<String, Vec<rustdds::discovery::DiscoveredWriterData>> = BTreeMap::new();
        for w in self.participant.discovered_writers() {
            let t = &w.publication_topic_data;
            if t.key.prefix == self.ctx.own.prefix {
                continue;
            }
            let Some(name) = ros_topic_name(&t.topic_name) else { continue };
            if !selection.selects(&name) && !self.topics.contains_key(&name) {
                continue;
            }
            by_topic.entry(name).or_default().push(w);
        }
        let mut new_topics = 0;
        for (name, writers) in by_topic {
            if self.topics.contains_key(&name) {
                self.update(&name, &writers);
            } else if self.add(&name, &writers).await {
                new_topics += 1;
            }
        }
        new_topics
    }

    async fn add(&mut self, name: &str, writers: &[rustdds::discovery::DiscoveredWriterData]) -> bool {
        let dds_type = &writers[0].publication_topic_data.type_name;
        let Some(type_name) = ros_type_name(dds_type) else {
            if self.skipped_types.insert(name.to_owned(), dds_type.clone()).is_none() {
                warn!(topic = %name, dds_type = %dds_type, "type name is not of the ROS form pkg::msg::dds_::Type_: not recorded");
            }
            return false;
        };
        // Publishers of another type on the same topic are left out (a bag channel has one type).
        let same_type: Vec<_> = writers.iter().filter(|w| &w.publication_topic_data.type_name == dds_type).collect();
        let classes: Vec<QosClass> = same_type
            .iter()
            .map(|w| QosClass::of_writer(w.publication_topic_data.reliability, w.publication_topic_data.durability))
            .collect();
        let type_hash = same_type
            .iter()
            .find_map(|w| type_hash_from_user_data(&w.user_data))
            .or_else(|| rcp_msgs::type_hash(&type_name).ok());
        let spec = TopicSpec {
            name: name.to_owned(),
            type_name: type_name.clone(),
            offered_qos: classes.iter().map(|c| c.recorded_profile()).collect(),
            type_hash,
            schema_text: rcp_msgs::schema_text(&type_name).ok(),
        };
        let index = TopicIndex::try_from(self.topics.len()).unwrap_or(TopicIndex::MAX);
        // The file side must know the topic before the first sample: same queue, sent first.
        if self.ctx.tx.send(Event::Topic(spec)).await.is_err() {
            return false;
        }
        let ownership = Arc::new(RwLock::new(Ownership {
            readers: Vec::new(),
            writers: same_type.iter().zip(&classes).map(|(w, c)| (w.publication_topic_data.key, *c)).collect(),
        }));
        let class = common_class(classes.iter().copied());
        self.topics.insert(
            name.to_owned(),
            Recorded { index, type_name, dds_type: dds_type.clone(), ownership: ownership.clone(), type_conflict_warned: false },
        );
        match self.spawn_reader(name, dds_type, index, class, &ownership) {
            Ok(()) => info!(topic = %name, dds_type = %dds_type, reliable = class.reliable, transient_local = class.transient_local, publishers = same_type.len(), "subscribed"),
            Err(e) => warn!(topic = %name, error = %e, "cannot subscribe"),
        }
        true
    }

    fn update(&mut self, name: &str, writers: &[rustdds::discovery::DiscoveredWriterData]) {
        let Some(rec) = self.topics.get_mut(name) else { return };
        let dds_type = rec.dds_type.clone();
        let mut need: Vec<QosClass> = Vec::new();
        {
            let mut own = rec.ownership.write().unwrap_or_else(|p| p.into_inner());
            for w in writers {
                let t = &w.publication_topic_data;
                if t.type_name != dds_type {
                    if !rec.type_conflict_warned {
                        rec.type_conflict_warned = true;
                        warn!(topic = %name, recorded = %rec.type_name, other = %t.type_name, "publisher of another type on a recorded topic: its samples are not recorded");
                    }
                    continue;
                }
                if own.writers.contains_key(&t.key) {
                    continue;
                }
                let class = QosClass::of_writer(t.reliability, t.durability);
                own.writers.insert(t.key, class);
                if !own.readers.iter().any(|r| r.matches_writer(class)) && !need.contains(&class) {
                    need.push(class);
                }
            }
        }
        let (index, ownership) = (rec.index, rec.ownership.clone());
        for class in need {
            match self.spawn_reader(name, &dds_type, index, class, &ownership) {
                Ok(()) => info!(topic = %name, reliable = class.reliable, transient_local = class.transient_local, "publisher the first reader cannot match: second reader"),
                Err(e) => warn!(topic = %name, error = %e, "cannot subscribe"),
            }
        }
    }

    fn spawn_reader(
        &mut self,
        name: &str,
        dds_type: &str,
        index: TopicIndex,
        class: QosClass,
        ownership: &Arc<RwLock<Ownership>>,
    ) -> Result<(), DdsError> {
        let err = |what, source| DdsError::Create { what, topic: name.to_owned(), source };
        let qos = class.reader_qos(self.depth);
        let dds_topic = format!("rt{name}");
        let topic = self
            .participant
            .create_topic(dds_topic, dds_type.to_owned(), &qos, TopicKind::NoKey)
            .map_err(|e| err("topic", e))?;
        let reader = self
            .subscriber
            .create_datareader_no_key::<RawSample, RawAdapter>(&topic, Some(qos))
            .map_err(|e| err("reader", e))?;
        let reader_no = {
            let mut own = ownership.write().unwrap_or_else(|p| p.into_inner());
            own.readers.push(class);
            own.readers.len() - 1
        };
        let ctx = self.ctx.clone();
        let ownership = ownership.clone();
        let topic_name = name.to_owned();
        self.readers.push(tokio::spawn(async move {
            let stop = ctx.shutdown.wait();
            tokio::pin!(stop);
            let mut samples = reader.async_sample_stream();
            loop {
                let next = tokio::select! {
                    () = &mut stop => break,
                    s = samples.next() => s,
                };
                let Some(next) = next else { return };
                let Some(event) = to_event(next, &ctx, &ownership, reader_no, index, &topic_name) else { continue };
                // A full queue makes this reader wait (and DDS flow control slow reliable writers) rather
                // than drop: the file side is the bottleneck then.
                if ctx.tx.send(event).await.is_err() {
                    return;
                }
            }
            // What the reader already holds (acknowledged to the writers) still goes into the bag.
            while let Some(Some(next)) = samples.next().now_or_never() {
                if let Some(event) = to_event(next, &ctx, &ownership, reader_no, index, &topic_name) {
                    if ctx.tx.send(event).await.is_err() {
                        return;
                    }
                }
            }
        }));
        Ok(())
    }

    /// Waits for every reader task to end (after shutdown), so no sample is queued after the file closes.
    pub(crate) async fn join(mut self) {
        for r in self.readers.drain(..) {
            let _ = r.await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rtps_timestamps_convert_to_nanoseconds() {
        let t = rustdds::Timestamp::from_ticks((1_700_000_000u64 << 32) | (1u64 << 31));
        assert_eq!(rtps_time_ns(t), 1_700_000_000_500_000_000);
        assert_eq!(rtps_time_ns(rustdds::Timestamp::ZERO), 0);
        let now = now_ns();
        let rt = rtps_time_ns(rustdds::Timestamp::now());
        assert!(rt.abs_diff(now) < 1_000_000_000, "RustDDS and the system clock agree: {rt} vs {now}");
    }
}
