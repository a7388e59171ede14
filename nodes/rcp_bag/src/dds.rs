//! The player's DDS side: one raw-CDR data writer per topic, with the recorded QoS, on the target
//! domain. The bytes in the bag are published unchanged (pass-through serializer adapter).
use std::collections::HashMap;

use anyhow::{bail, Context as _, Result};
use rcp_bagfile::{Durability, History, Reliability, TopicInfo};
use rustdds::no_key::{DataWriter, SerializerAdapter};
use rustdds::policy;
use rustdds::{DomainParticipant, QosPolicyBuilder, RepresentationIdentifier, TopicKind};

/// A message body as it goes on the wire (CDR after the 4-byte encapsulation header).
#[derive(Debug, Clone)]
pub struct RawCdr(pub Vec<u8>);

/// Hands the bytes to RustDDS unchanged; RustDDS writes the CDR_LE encapsulation header itself.
#[derive(Debug)]
pub struct PassThrough;

impl SerializerAdapter<RawCdr> for PassThrough {
    type Error = std::convert::Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<rustdds::bytes::Bytes, Self::Error> {
        Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0))
    }
}

/// `pkg/msg/Type` -> `pkg::msg::dds_::Type_`, the DDS type name rmw uses.
pub fn dds_type_name(ros: &str) -> String {
    let parts: Vec<&str> = ros.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        _ => ros.to_string(),
    }
}

/// `/a/b` -> `rt/a/b`.
pub fn dds_topic_name(ros: &str) -> String {
    format!("rt{}", if ros.starts_with('/') { ros.to_string() } else { format!("/{ros}") })
}

/// Publishes recorded messages on a domain.
pub struct DdsSink {
    participant: DomainParticipant,
    publisher: rustdds::Publisher,
    writers: HashMap<String, DataWriter<RawCdr, PassThrough>>,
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
        Ok(Self {
            participant,
            publisher,
            writers: HashMap::new(),
        })
    }

    /// Creates the writer of a topic ahead of time, so subscribers can match before playback starts.
    pub fn prepare(&mut self, topic: &TopicInfo) -> Result<()> {
        if self.writers.contains_key(&topic.name) {
            return Ok(());
        }
        let recorded = topic.qos_profiles();
        let reliable = recorded.iter().all(|q| q.reliability == Reliability::Reliable);
        let latched = recorded.iter().any(|q| q.durability == Durability::TransientLocal);
        let depth = recorded
            .iter()
            .filter_map(|q| match q.history {
                History::KeepLast { depth } if depth > 0 => i32::try_from(depth).ok(),
                _ => None,
            })
            .max()
            .unwrap_or(if latched { 1 } else { 100 });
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
            .create_datawriter_no_key::<RawCdr, PassThrough>(&dds_topic, Some(qos))
            .with_context(|| format!("creating a writer for {}", topic.name))?;
        self.writers.insert(topic.name.clone(), writer);
        Ok(())
    }
}

impl crate::Sink for DdsSink {
    fn publish(&mut self, topic: &TopicInfo, data: &[u8]) -> Result<()> {
        self.prepare(topic)?;
        // The bag holds the encapsulation header; RustDDS writes its own, always little endian.
        let Some((header, body)) = data.split_first_chunk::<4>() else {
            bail!("{}: message shorter than a CDR header", topic.name);
        };
        if header[1] != 0x01 {
            bail!("{}: only little-endian CDR can be replayed (header {header:02x?})", topic.name);
        }
        let Some(w) = self.writers.get(&topic.name) else {
            bail!("{}: no writer", topic.name);
        };
        // A full reliable window drops this sample with an error rather than blocking playback.
        if let Err(e) = w.write(RawCdr(body.to_vec()), None) {
            tracing::warn!(topic = %topic.name, error = %e, "publish failed");
        }
        Ok(())
    }
}
