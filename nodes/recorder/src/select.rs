//! Pure decisions of the recorder: which discovered topics to record, which QoS a reader needs to match a
//! writer, and what a writer's discovery data says about its type. DDS names map to ROS names in
//! `rcp_common::raw` (DDS-internal topics such as `ros_discovery_info` and `DCPS*` have no ROS name, so they are
//! never recorded).

use regex::Regex;
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{QosPolicies, QosPolicyBuilder};

/// A selection regex that does not compile.
#[derive(Debug, thiserror::Error)]
pub enum SelectError {
    #[error("{parameter}: `{pattern}` is not a regex: {source}")]
    BadRegex {
        parameter: &'static str,
        pattern: String,
        #[source]
        source: regex::Error,
    },
}

/// Which topics to record, as `ros2 bag record` takes them: a list and/or a regex to include (both empty:
/// all), a list and/or a regex to exclude. Exclusion wins.
#[derive(Debug, Clone, Default)]
pub struct TopicSelection {
    topics: Vec<String>,
    include: Option<Regex>,
    exclude_topics: Vec<String>,
    exclude: Option<Regex>,
}

impl TopicSelection {
    pub fn new(topics: &[String], include_regex: &str, exclude_topics: &[String], exclude_regex: &str) -> Result<Self, SelectError> {
        let compile = |parameter: &'static str, pattern: &str| -> Result<Option<Regex>, SelectError> {
            if pattern.is_empty() {
                return Ok(None);
            }
            Regex::new(pattern)
                .map(Some)
                .map_err(|source| SelectError::BadRegex { parameter, pattern: pattern.to_owned(), source })
        };
        Ok(Self {
            topics: topics.to_vec(),
            include: compile("include_regex", include_regex)?,
            exclude_topics: exclude_topics.to_vec(),
            exclude: compile("exclude_regex", exclude_regex)?,
        })
    }

    /// Whether the ROS topic `name` is recorded.
    pub fn selects(&self, name: &str) -> bool {
        if self.exclude_topics.iter().any(|t| t == name) || self.exclude.as_ref().is_some_and(|r| r.is_match(name)) {
            return false;
        }
        let listed = self.topics.iter().any(|t| t == name);
        let matched = self.include.as_ref().is_some_and(|r| r.is_match(name));
        (self.topics.is_empty() && self.include.is_none()) || listed || matched
    }
}

/// The `RIHS01_...` type hash rmw (Iron and later) puts in a writer's user data as `typehash=...;`.
pub fn type_hash_from_user_data(user_data: &[u8]) -> Option<String> {
    let text = std::str::from_utf8(user_data).ok()?;
    text.split(';')
        .filter_map(|kv| kv.trim().strip_prefix("typehash="))
        .map(str::trim)
        .find(|h| h.starts_with("RIHS01_") && h.len() > "RIHS01_".len())
        .map(str::to_owned)
}

/// The part of a writer's QoS that decides whether a reader matches it and how a bag replays it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct QosClass {
    pub reliable: bool,
    pub transient_local: bool,
}

impl QosClass {
    /// A writer's class from its discovery data. Missing policies are the DDS defaults for writers:
    /// reliable and volatile.
    pub fn of_writer(reliability: Option<Reliability>, durability: Option<Durability>) -> Self {
        Self {
            reliable: !matches!(reliability, Some(Reliability::BestEffort)),
            // Transient and persistent also serve late joiners: treat them as transient local.
            transient_local: !matches!(durability, None | Some(Durability::Volatile)),
        }
    }

    /// Whether a reader of class `self` matches a writer of class `writer` (DDS request/offered rules:
    /// the reader may ask for less, never for more).
    pub fn matches_writer(self, writer: QosClass) -> bool {
        (!self.reliable || writer.reliable) && (!self.transient_local || writer.transient_local)
    }

    /// The reader QoS of this class with a history `depth`.
    pub fn reader_qos(self, depth: i32) -> QosPolicies {
        let b = QosPolicyBuilder::new().history(History::KeepLast { depth: depth.max(1) });
        let b = if self.reliable { b.reliable(rustdds::Duration::from_millis(100)) } else { b.best_effort() };
        b.durability(if self.transient_local { Durability::TransientLocal } else { Durability::Volatile }).build()
    }

    /// The profile recorded in the bag for a writer of this class (depth is not discovered).
    pub fn recorded_profile(self) -> rcp_bagfile::QosProfile {
        rcp_bagfile::QosProfile {
            reliability: if self.reliable { rcp_bagfile::Reliability::Reliable } else { rcp_bagfile::Reliability::BestEffort },
            durability: if self.transient_local {
                rcp_bagfile::Durability::TransientLocal
            } else {
                rcp_bagfile::Durability::Volatile
            },
            history: rcp_bagfile::History::Unknown,
        }
    }
}

/// The one reader class that matches every writer in `writers` and asks the most of them, as rosbag2
/// adapts its subscription: reliable only if all are, transient local only if all are.
pub fn common_class(writers: impl IntoIterator<Item = QosClass>) -> QosClass {
    writers.into_iter().fold(QosClass { reliable: true, transient_local: true }, |acc, w| QosClass {
        reliable: acc.reliable && w.reliable,
        transient_local: acc.transient_local && w.transient_local,
    })
}

/// Which of a topic's readers records the samples of a writer. A topic normally has one reader; a
/// publisher discovered later that the first reader cannot match (a volatile `/rosout` writer beside
/// transient-local ones) gets a reader of its own class, and since weaker readers also match stronger
/// writers, each sample is kept by exactly one reader: the one whose class is the writer's own if it
/// exists, else the first reader that matches. A writer not (yet) in discovery goes to the first reader.
pub fn owner_of(readers: &[QosClass], writer: Option<QosClass>) -> Option<usize> {
    let Some(w) = writer else {
        return (!readers.is_empty()).then_some(0);
    };
    readers
        .iter()
        .position(|r| *r == w)
        .or_else(|| readers.iter().position(|r| r.matches_writer(w)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const RE: QosClass = QosClass { reliable: true, transient_local: false };
    const RT: QosClass = QosClass { reliable: true, transient_local: true };
    const BE: QosClass = QosClass { reliable: false, transient_local: false };

    fn sel(topics: &[&str], inc: &str, ex: &[&str], exr: &str) -> TopicSelection {
        let v = |s: &[&str]| s.iter().map(|t| t.to_string()).collect::<Vec<_>>();
        TopicSelection::new(&v(topics), inc, &v(ex), exr).expect("selection")
    }

    #[test]
    fn empty_selection_records_everything() {
        let s = sel(&[], "", &[], "");
        for t in ["/joint_states", "/rosout", "/parameter_events", "/gait_planner/walk/_action/feedback"] {
            assert!(s.selects(t), "{t}");
        }
    }

    #[test]
    fn lists_and_regexes_include_and_exclusion_wins() {
        let s = sel(&["/odom"], "^/tf", &["/tf_static"], "");
        assert!(s.selects("/odom"));
        assert!(s.selects("/tf"));
        assert!(!s.selects("/tf_static"), "excluded by list even though the regex matches");
        assert!(!s.selects("/joint_states"), "neither listed nor matched");
        let s = sel(&[], "", &[], "^/(rosout|parameter_events)$|/_action/");
        assert!(!s.selects("/rosout"));
        assert!(!s.selects("/arm_planner/grab/_action/status"));
        assert!(s.selects("/rosout_agg"));
    }

    #[test]
    fn a_bad_regex_names_its_parameter() {
        let e = TopicSelection::new(&[], "[", &[], "").expect_err("bad regex");
        assert!(e.to_string().starts_with("include_regex"), "{e}");
    }

    #[test]
    fn type_hash_is_read_from_rmw_user_data() {
        let h = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
        assert_eq!(type_hash_from_user_data(format!("typehash={h};").as_bytes()).as_deref(), Some(h));
        assert_eq!(type_hash_from_user_data(format!("foo=1; typehash={h};").as_bytes()).as_deref(), Some(h));
        assert_eq!(type_hash_from_user_data(b""), None);
        assert_eq!(type_hash_from_user_data(b"typehash=;"), None);
        assert_eq!(type_hash_from_user_data(&[0xff, 0xfe]), None);
    }

    #[test]
    fn writer_classes_follow_discovery_with_dds_defaults() {
        let be = Reliability::BestEffort;
        let rel = Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) };
        assert_eq!(QosClass::of_writer(None, None), RE);
        assert_eq!(QosClass::of_writer(Some(be), Some(Durability::Volatile)), BE);
        assert_eq!(QosClass::of_writer(Some(rel), Some(Durability::TransientLocal)), RT);
        assert_eq!(QosClass::of_writer(Some(rel), Some(Durability::Transient)), RT);
    }

    #[test]
    fn readers_ask_no_more_than_the_writers_offer() {
        assert!(RT.matches_writer(RT));
        assert!(RE.matches_writer(RT));
        assert!(BE.matches_writer(RT));
        assert!(!RT.matches_writer(RE), "a transient-local reader does not match a volatile writer");
        assert!(!RE.matches_writer(BE), "a reliable reader does not match a best-effort writer");
        assert_eq!(common_class([RT, RT]), RT);
        assert_eq!(common_class([RT, RE]), RE);
        assert_eq!(common_class([RT, BE]), BE);
        for c in [RT, RE, BE] {
            assert_eq!(common_class([c]), c);
        }
    }

    #[test]
    fn reader_qos_mirrors_the_class() {
        let q = RT.reader_qos(7);
        assert!(matches!(q.reliability(), Some(Reliability::Reliable { .. })));
        assert_eq!(q.durability(), Some(Durability::TransientLocal));
        assert_eq!(q.history(), Some(History::KeepLast { depth: 7 }));
        let q = BE.reader_qos(0);
        assert_eq!(q.reliability(), Some(Reliability::BestEffort));
        assert_eq!(q.durability(), Some(Durability::Volatile));
        assert_eq!(q.history(), Some(History::KeepLast { depth: 1 }));
        let p = RT.recorded_profile();
        assert!(p.is_transient_local());
        assert_eq!(p.reliability, rcp_bagfile::Reliability::Reliable);
        assert_eq!(BE.recorded_profile().reliability, rcp_bagfile::Reliability::BestEffort);
    }

    #[test]
    fn each_sample_is_kept_by_exactly_one_reader() {
        // First reader transient local, then a volatile one for a late volatile writer.
        let readers = [RT, RE];
        assert_eq!(owner_of(&readers, Some(RT)), Some(0));
        assert_eq!(owner_of(&readers, Some(RE)), Some(1));
        assert_eq!(owner_of(&readers, None), Some(0));
        // A best-effort writer no reader matches yet: nobody keeps it (a reader of its class comes next).
        assert_eq!(owner_of(&readers, Some(BE)), None);
        // Only a weaker reader exists: it keeps the stronger writer's samples.
        assert_eq!(owner_of(&[BE], Some(RT)), Some(0));
        assert_eq!(owner_of(&[], None), None);
    }
}
