//! The file side of the recorder: one bag, fed events in arrival order (new topics, samples, clock ticks)
//! by a single thread, so the DDS side never waits on the disk except when the queue between them is full.
//!
//! Samples of the transcript topic are also decoded to mark RCP sessions. No clock is read here: every
//! event carries its time.

use std::path::{Path, PathBuf};

use rcp_bagfile::{BagError, BagMetadata, BagWriter, SessionTracker, TopicId, TopicSpec, WriterOptions};
use rcp_msgs::rcp::RcpLine;
use tracing::{info, warn};

/// The topic whose lines mark RCP sessions: the gateway publishes every RCP line on it (README, "Looking at it
/// from ROS 2").
pub const TRANSCRIPT_TOPIC: &str = "/rcp/transcript";

/// Index of a topic in the order the DDS side registered it.
pub type TopicIndex = u32;

/// What the DDS side hands the file side.
#[derive(Debug)]
pub enum Event {
    /// A topic to record; its index is the number of topics registered before it.
    Topic(TopicSpec),
    Sample { topic: TopicIndex, log_time_ns: u64, publish_time_ns: u64, data: Vec<u8> },
    /// Time passes with or without messages: flushes the open chunk when it is due.
    Tick { now_ns: u64 },
}

/// Counters reported at the end.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingStats {
    pub messages: u64,
    pub bytes: u64,
    pub sessions_marked: u64,
    pub undecodable_transcript_lines: u64,
}

/// A bag being written.
#[derive(Debug)]
pub struct Recording {
    writer: BagWriter,
    ids: Vec<TopicId>,
    transcript: Option<TopicIndex>,
    tracker: SessionTracker,
    stats: RecordingStats,
}

impl Recording {
    /// Creates `<parent>/<UTC start>/` and its first file; `<UTC start>-1/`, ... when a bag of the same
    /// second exists (a recorder restarted at once after a crash).
    pub fn create_in(parent: &Path, start_ns: u64, opts: WriterOptions) -> Result<Self, BagError> {
        let name = rcp_bagfile::writer::bag_dir_name(start_ns);
        let mut attempt = 0u32;
        let writer = loop {
            let dir = if attempt == 0 { parent.join(&name) } else { parent.join(format!("{name}-{attempt}")) };
            match BagWriter::create(&dir, opts.clone()) {
                Err(BagError::AlreadyExists { .. }) if attempt < 100 => attempt += 1,
                other => break other?,
            }
        };
        // Marked open until finished: a recorder killed before that leaves the mark, and the next one
        // recovers the bag (see [`crate::leftover`]).
        crate::leftover::mark_open(writer.dir())?;
        info!(dir = %writer.dir().display(), "recording");
        Ok(Self::with_writer(writer))
    }

    pub fn with_writer(writer: BagWriter) -> Self {
        Self { writer, ids: Vec::new(), transcript: None, tracker: SessionTracker::new(), stats: RecordingStats::default() }
    }

    pub fn dir(&self) -> PathBuf {
        self.writer.dir().to_owned()
    }

    pub fn stats(&self) -> &RecordingStats {
        &self.stats
    }

    /// Applies one event. An error means the bag cannot be written any more.
    pub fn handle(&mut self, event: Event) -> Result<(), BagError> {
        match event {
            Event::Topic(spec) => {
                let index = TopicIndex::try_from(self.ids.len()).unwrap_or(TopicIndex::MAX);
                if spec.name == TRANSCRIPT_TOPIC {
                    self.transcript = Some(index);
                }
                info!(topic = %spec.name, r#type = %spec.type_name, schema = spec.schema_text.is_some(), "recording topic");
                let id = self.writer.add_topic(spec)?;
                self.ids.push(id);
                Ok(())
            }
            Event::Sample { topic, log_time_ns, publish_time_ns, data } => {
                let id = *self.ids.get(topic as usize).ok_or(BagError::UnknownTopic { topic: topic as usize })?;
                self.writer.write(id, log_time_ns, publish_time_ns, &data)?;
                self.stats.messages += 1;
                self.stats.bytes += data.len() as u64;
                if self.transcript == Some(topic) {
                    self.observe_transcript(&data, log_time_ns)?;
                }
                Ok(())
            }
            Event::Tick { now_ns } => self.writer.tick(now_ns),
        }
    }

    fn observe_transcript(&mut self, data: &[u8], log_time_ns: u64) -> Result<(), BagError> {
        let line: RcpLine = match rcp_msgs::cdr::from_bytes(data) {
            Ok(line) => line,
            Err(e) => {
                if self.stats.undecodable_transcript_lines == 0 {
                    warn!(topic = TRANSCRIPT_TOPIC, error = %e, "transcript line does not decode as rcp_msgs/msg/RcpLine: sessions are not marked from it");
                }
                self.stats.undecodable_transcript_lines += 1;
                return Ok(());
            }
        };
        let inbound = line.direction == RcpLine::DIRECTION_IN;
        if let Some(event) = self.tracker.observe(line.session_id, inbound, &line.profile, &line.text, log_time_ns) {
            info!(session = line.session_id, event = ?event, "RCP session boundary");
            self.writer.session_event(event)?;
            self.stats.sessions_marked += 1;
        }
        Ok(())
    }

    /// Closes the last file with its summary, writes metadata.yaml and removes the open mark.
    pub fn finish(self) -> Result<(BagMetadata, RecordingStats), BagError> {
        let stats = self.stats;
        let dir = self.writer.dir().to_owned();
        let meta = self.writer.finish()?;
        crate::leftover::mark_finished(&dir)?;
        Ok((meta, stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_bagfile::{Bag, MessageFilter, QosProfile};

    fn spec(name: &str, type_name: &str) -> TopicSpec {
        TopicSpec {
            name: name.into(),
            type_name: type_name.into(),
            offered_qos: vec![QosProfile::default()],
            type_hash: rcp_msgs::type_hash(type_name).ok(),
            schema_text: rcp_msgs::schema_text(type_name).ok(),
        }
    }

    fn line(session_id: u32, direction: u8, text: &str) -> Vec<u8> {
        let l = RcpLine { session_id, direction, text: text.into(), ..Default::default() };
        rcp_msgs::cdr::to_bytes(&l).expect("encode")
    }

    fn sample(topic: TopicIndex, t: u64, data: Vec<u8>) -> Event {
        Event::Sample { topic, log_time_ns: t, publish_time_ns: t - 1, data }
    }

    #[test]
    fn samples_go_to_their_topics_and_sessions_are_marked_from_the_transcript() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut r = Recording::create_in(dir.path(), 1_700_000_000_000_000_000, WriterOptions::default()).expect("create");
        let t0 = 1_700_000_000_000_000_000u64;
        r.handle(Event::Topic(spec("/chatter", "std_msgs/msg/String"))).expect("topic");
        r.handle(Event::Topic(spec(TRANSCRIPT_TOPIC, "rcp_msgs/msg/RcpLine"))).expect("topic");
        let hello = rcp_msgs::cdr::to_bytes(&rcp_msgs::std_msgs::String { data: "hi".into() }).expect("encode");
        r.handle(sample(0, t0 + 10, hello.clone())).expect("write");
        r.handle(sample(1, t0 + 20, line(7, RcpLine::DIRECTION_OUT, "OK RCP 1.0"))).expect("write");
        r.handle(sample(1, t0 + 30, line(7, RcpLine::DIRECTION_IN, "CONNECT supervisor"))).expect("write");
        r.handle(sample(0, t0 + 40, hello.clone())).expect("write");
        r.handle(sample(1, t0 + 50, line(7, RcpLine::DIRECTION_IN, "DISCONNECT"))).expect("write");
        r.handle(sample(1, t0 + 60, vec![0, 1, 0, 0, 9])).expect("a bad line is recorded, not fatal");
        r.handle(Event::Tick { now_ns: t0 + 2_000_000_000 }).expect("tick");
        let bag_dir = r.dir();
        let (meta, stats) = r.finish().expect("finish");
        assert_eq!(meta.message_count, 6);
        assert_eq!(stats.sessions_marked, 2);
        assert_eq!(stats.undecodable_transcript_lines, 1);

        let bag = Bag::open(&bag_dir).expect("open");
        let sessions = bag.sessions().expect("sessions");
        assert_eq!(sessions.len(), 1);
        assert_eq!(sessions[0].session_id, 7);
        assert_eq!(sessions[0].profile, "supervisor");
        assert_eq!((sessions[0].start_ns, sessions[0].end_ns), (t0 + 30, Some(t0 + 50)));
        let msgs: Vec<_> = bag
            .messages(MessageFilter { topics: Some(["/chatter".to_string()].into()), ..Default::default() })
            .expect("messages")
            .collect::<Result<_, _>>()
            .expect("read");
        assert_eq!(msgs.len(), 2);
        assert_eq!(msgs[0].data, hello);
        assert_eq!(msgs[0].log_time_ns, t0 + 10);
        assert_eq!(msgs[0].publish_time_ns, t0 + 9);
    }

    #[test]
    fn a_second_bag_of_the_same_second_gets_its_own_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let t = 1_700_000_000_000_000_000;
        let a = Recording::create_in(dir.path(), t, WriterOptions::default()).expect("first");
        let b = Recording::create_in(dir.path(), t + 1, WriterOptions::default()).expect("second");
        assert_ne!(a.dir(), b.dir());
        assert!(b.dir().to_string_lossy().ends_with("-1"), "{}", b.dir().display());
        a.finish().expect("finish");
        b.finish().expect("finish");
    }

    #[test]
    fn a_bag_is_marked_open_until_finished() {
        let dir = tempfile::tempdir().expect("tempdir");
        let r = Recording::create_in(dir.path(), 1_700_000_000_000_000_000, WriterOptions::default()).expect("create");
        let bag = r.dir();
        assert!(bag.join(crate::leftover::OPEN_MARKER).exists());
        r.finish().expect("finish");
        assert!(!bag.join(crate::leftover::OPEN_MARKER).exists());
    }

    #[test]
    fn a_sample_of_an_unregistered_topic_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut r = Recording::create_in(dir.path(), 1, WriterOptions::default()).expect("create");
        let e = r.handle(sample(3, 10, vec![0, 1, 0, 0])).expect_err("unknown topic");
        assert!(matches!(e, BagError::UnknownTopic { topic: 3 }), "{e}");
    }
}
