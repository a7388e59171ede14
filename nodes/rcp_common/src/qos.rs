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

/// Reliable like [`reliable`], but a full send window drops the sample at once instead of blocking the
/// publisher: for periodic telemetry, where the next sample replaces it. RustDDS holds a reliable writer's
/// window (8192 samples) until every matched reader acknowledges; a subscriber that died without leaving (kill
/// -9) keeps acknowledging nothing until DDS drops it at the end of its lease (50 s), so at 200 Hz the window
/// fills after about 40 s and every publish would then wait its full blocking time, stalling a publisher loop
/// such as the simulator's. [`crate::telemetry::TelemetryPublisher`] also replaces a writer stalled that way.
pub fn telemetry(depth: usize) -> QosProfile {
    reliable(depth).reliability_reliable(WhenFull::Fail)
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
