//! The player's DDS side: one raw-CDR data writer per topic, with the recorded QoS, on the target
//! domain. The bytes in the bag are published unchanged (`rcp_common::raw`'s pass-through adapter).
use std::collections::HashMap;

use anyhow::{bail, Context as _, Result};
use rcp_bagfile::{Durability, History, QosProfile, Reliability, TopicInfo};
use rcp_common::raw::{dds_topic_name, dds_type_name, RawAdapter, RawSample};
use rustdds::no_key::DataWriter;
use rustdds::policy;
use rustdds::{DomainParticipant, QosPolicyBuilder, TopicKind};

/// The most samples a transient-local writer keeps for late joiners: every recorded sample of a
/// latched topic up to this, so a topic latched at a high rate cannot hold the whole bag in memory.
/// (rcl keeps as many on `/rosout`.)
pub const MAX_LATCHED_DEPTH: i32 = 1000;
/// History of a volatile writer whose publishers' depth discovery did not report.
pub const VOLATILE_DEFAULT_DEPTH: i32 = 100;

/// The history depth of a player writer. A transient-local topic keeps every sample recorded on it
/// (up to [`MAX_LATCHED_DEPTH`]), recorded depth or not: the bag merges all its publishers into one
/// writer, and a late joiner must see each of theirs (every static transform broadcaster's
/// `/tf_static`), not only the last one played. A volatile topic keeps the deepest recorded depth.
pub fn history_depth(recorded: &[QosProfile], latched: bool, recorded_messages: u64) -> i32 {
    let recorded_depth = recorded
        .iter()
        .filter_map(|q| match q.history {
            History::KeepLast { depth } if depth > 0 => i32::try_from(depth).ok(),
            _ => None,
        })
        .max();
    if latched {
        let every = i32::try_from(recorded_messages).unwrap_or(i32::MAX);
        return every.max(recorded_depth.unwrap_or(1)).clamp(1, MAX_LATCHED_DEPTH);
    }
    recorded_depth.unwrap_or(VOLATILE_DEFAULT_DEPTH)
}

/// Publishes recorded messages on a domain.
///
/// Fields drop in the order written: the writers go while the participant still runs, as RustDDS needs (a
/// writer dropped after it logs `Cannot remove Writer` at ERROR).
pub struct DdsSink {
    writers: HashMap<String, DataWriter<RawSample, RawAdapter>>,
    publisher: rustdds::Publisher,
    participant: DomainParticipant,
}

impl std::fmt::Debug for DdsSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DdsSink").field("topics", &self.writers.len()).finish_non_exhaustive()
    }
}

impl DdsSink {
    pub fn new(domain: u16) -> Result<Self> {
        let participant = DomainParticipant::new(domain).with_context(|| format!("joining DDS domain {domain}"))?;
        let publisher = participant
            .create_publisher(&QosPolicyBuilder::new().build())
            .context("creating the DDS publisher")?;
        Ok(Self { writers: HashMap::new(), publisher, participant })
    }

    /// Creates the writer of a topic ahead of time, so subscribers can match before playback starts.
    /// `recorded_messages`: how many messages the bag holds on the topic (sizes a latched history).
    pub fn prepare(&mut self, topic: &TopicInfo, recorded_messages: u64) -> Result<()> {
        if self.writers.contains_key(&topic.name) {
            return Ok(());
        }
        let recorded = topic.qos_profiles();
        let reliable = recorded.iter().all(|q| q.reliability == Reliability::Reliable);
        let latched = recorded.iter().any(|q| q.durability == Durability::TransientLocal);
        let depth = history_depth(&recorded, latched, recorded_messages);
        let mut qos = QosPolicyBuilder::new().history(policy::History::KeepLast { depth });
        qos = if reliable {
            qos.reliable(rustdds::Duration::from_millis(100))
        } else {
            qos.best_effort()
        };
        qos = qos.durability(if latched {
            policy::Durability::TransientLocal
        } else {
            policy::Durability::Volatile
        });
        let qos = qos.build();
        let dds_topic = self
            .participant
            .create_topic(
                dds_topic_name(&topic.name),
                dds_type_name(&topic.type_name),
                &qos,
                TopicKind::NoKey,
            )
            .with_context(|| format!("creating DDS topic for {}", topic.name))?;
        let writer = self
            .publisher
            .create_datawriter_no_key::<RawSample, RawAdapter>(&dds_topic, Some(qos))
            .with_context(|| format!("creating a writer for {}", topic.name))?;
        self.writers.insert(topic.name.clone(), writer);
        Ok(())
    }
}

impl crate::Sink for DdsSink {
    fn publish(&mut self, topic: &TopicInfo, data: &[u8]) -> Result<()> {
        // Topics of the bag are prepared with their counts before playback; this is /clock.
        self.prepare(topic, 0)?;
        // The bag holds the encapsulation header; RustDDS writes its own, always little endian.
        let sample = RawSample::from_serialized(data).map_err(|e| anyhow::anyhow!("{}: {e}", topic.name))?;
        if !sample.is_little_endian() {
            bail!("{}: only little-endian CDR can be replayed (this message is big endian)", topic.name);
        }
        let Some(w) = self.writers.get(&topic.name) else {
            bail!("{}: no writer", topic.name);
        };
        // A full reliable window drops this sample with an error rather than blocking playback.
        if let Err(e) = w.write(sample, None) {
            tracing::warn!(topic = %topic.name, error = %e, "publish failed");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile(durability: Durability, history: History) -> QosProfile {
        QosProfile { reliability: Reliability::Reliable, durability, history }
    }

    #[test]
    fn a_latched_topic_keeps_every_recorded_sample() {
        let unknown = [profile(Durability::TransientLocal, History::Unknown)];
        assert_eq!(history_depth(&unknown, true, 7), 7);
        // A recorded depth of 1 per publisher still keeps the samples of every publisher.
        let depth_one = [profile(Durability::TransientLocal, History::KeepLast { depth: 1 })];
        assert_eq!(history_depth(&depth_one, true, 3), 3);
        // A deeper recorded history is kept even when the bag holds fewer samples (a played window).
        let deep = [profile(Durability::TransientLocal, History::KeepLast { depth: 20 })];
        assert_eq!(history_depth(&deep, true, 3), 20);
    }

    #[test]
    fn a_latched_depth_is_capped_and_never_zero() {
        let unknown = [profile(Durability::TransientLocal, History::Unknown)];
        assert_eq!(history_depth(&unknown, true, 5_000_000), MAX_LATCHED_DEPTH);
        assert_eq!(history_depth(&unknown, true, u64::MAX), MAX_LATCHED_DEPTH);
        assert_eq!(history_depth(&unknown, true, 0), 1);
    }

    #[test]
    fn a_volatile_topic_keeps_its_recorded_depth_or_the_default() {
        let unknown = [profile(Durability::Volatile, History::Unknown)];
        assert_eq!(history_depth(&unknown, false, 50_000), VOLATILE_DEFAULT_DEPTH);
        let known = [
            profile(Durability::Volatile, History::KeepLast { depth: 5 }),
            profile(Durability::Volatile, History::KeepLast { depth: 12 }),
        ];
        assert_eq!(history_depth(&known, false, 50_000), 12);
    }
}
