//! The QoS profiles the system uses, named once.

use ros2_client::qos::{Durability, History, QosProfile, WhenFull};
use std::time::Duration;

/// Reliable, volatile, keep last `depth`: commands, status, telemetry that must not be lost.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Reliable and transient local ("latched"): `/robot_description`, `/tf_static`.
pub fn latched() -> QosProfile {
    reliable(1).durability(Durability::TransientLocal)
}

/// Best effort, keep last `depth`: high-rate sensor data where the newest sample matters (REP 2003 sensor QoS).
pub fn sensor(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}
