//! Offered QoS profiles as rosbag2 stores them: YAML text in channel metadata and in metadata.yaml.
//!
//! rosbag2 (Jazzy on) writes one list entry per publisher, with string enums and "infinite" durations
//! as 9223372036 s 854775807 ns. Readers such as `rosbags` accept both that and Humble's integer enums,
//! so we write the Jazzy form and read both.

/// Reliability of a publisher, as discovery reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    Reliable,
    BestEffort,
}

/// Durability of a publisher. Transient local is what makes /tf_static and /robot_description latch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Durability {
    Volatile,
    TransientLocal,
}

/// History setting. Discovery does not carry the writer's depth, so recorded profiles say `Unknown`
/// (rosbag2 does the same); a player picks its own depth then.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum History {
    KeepLast { depth: u32 },
    KeepAll,
    Unknown,
}

/// The part of a ROS 2 QoS profile that matters for recording and replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QosProfile {
    pub reliability: Reliability,
    pub durability: Durability,
    pub history: History,
}

impl Default for QosProfile {
    fn default() -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            history: History::Unknown,
        }
    }
}

impl QosProfile {
    pub fn is_transient_local(&self) -> bool {
        self.durability == Durability::TransientLocal
    }
}

/// rmw's "infinite" duration as rosbag2 Jazzy prints it.
const INFINITE_SEC: u64 = 9_223_372_036;
const INFINITE_NSEC: u64 = 854_775_807;

/// Renders profiles the way rosbag2 writes `offered_qos_profiles` (a YAML list, as text).
pub fn qos_profiles_yaml(profiles: &[QosProfile]) -> String {
    use std::fmt::Write;
    if profiles.is_empty() {
        return "[]".to_string();
    }
    let mut out = String::new();
    for (i, p) in profiles.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let (history, depth) = match p.history {
            History::KeepLast { depth } => ("keep_last", depth),
            History::KeepAll => ("keep_all", 0),
            History::Unknown => ("unknown", 0),
        };
        let reliability = match p.reliability {
            Reliability::Reliable => "reliable",
            Reliability::BestEffort => "best_effort",
        };
        let durability = match p.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let inf = format!("\n    sec: {INFINITE_SEC}\n    nsec: {INFINITE_NSEC}");
        // Writing into a String cannot fail.
        let _ = write!(
            out,
            "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  durability: {durability}\n  \
             deadline:{inf}\n  lifespan:{inf}\n  liveliness: automatic\n  liveliness_lease_duration:{inf}\n  \
             avoid_ros_namespace_conventions: false"
        );
    }
    out
}

/// Parses `offered_qos_profiles` text (Jazzy string enums or Humble integers). Unknown or missing
/// fields fall back to the defaults rather than failing: the profile only guides replay.
pub fn parse_qos_profiles(text: &str) -> Vec<QosProfile> {
    let Ok(value) = serde_yaml::from_str::<serde_yaml::Value>(text) else {
        return Vec::new();
    };
    let Some(items) = value.as_sequence() else {
        return Vec::new();
    };
    items.iter().map(parse_one).collect()
}

fn parse_one(item: &serde_yaml::Value) -> QosProfile {
    let field = |name: &str| -> Option<String> {
        let v = item.get(name)?;
        v.as_str()
            .map(str::to_ascii_lowercase)
            .or_else(|| v.as_u64().map(|n| n.to_string()))
    };
    let reliability = match field("reliability").as_deref() {
        Some("best_effort") | Some("2") => Reliability::BestEffort,
        _ => Reliability::Reliable,
    };
    let durability = match field("durability").as_deref() {
        Some("transient_local") | Some("1") => Durability::TransientLocal,
        _ => Durability::Volatile,
    };
    let depth = item
        .get("depth")
        .and_then(serde_yaml::Value::as_u64)
        .and_then(|d| u32::try_from(d).ok())
        .unwrap_or(0);
    let history = match field("history").as_deref() {
        Some("keep_last") | Some("1") => History::KeepLast { depth },
        Some("keep_all") | Some("2") => History::KeepAll,
        _ => History::Unknown,
    };
    QosProfile {
        reliability,
        durability,
        history,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_round_trip_keeps_every_setting() {
        let profiles = vec![
            QosProfile {
                reliability: Reliability::BestEffort,
                durability: Durability::Volatile,
                history: History::KeepLast { depth: 7 },
            },
            QosProfile {
                reliability: Reliability::Reliable,
                durability: Durability::TransientLocal,
                history: History::Unknown,
            },
        ];
        let text = qos_profiles_yaml(&profiles);
        assert_eq!(parse_qos_profiles(&text), profiles);
    }

    #[test]
    fn humble_integer_enums_are_understood() {
        let text = "- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n";
        let p = parse_qos_profiles(text);
        assert_eq!(
            p,
            vec![QosProfile {
                reliability: Reliability::BestEffort,
                durability: Durability::TransientLocal,
                history: History::KeepLast { depth: 5 },
            }]
        );
    }

    #[test]
    fn garbage_gives_no_profiles_not_a_panic() {
        assert!(parse_qos_profiles(": : [").is_empty());
        assert!(parse_qos_profiles("42").is_empty());
    }
}
