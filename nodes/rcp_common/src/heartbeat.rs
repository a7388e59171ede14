//! Liveness: every node beats on `/rcp/heartbeat`, and [`LivenessTracker`] tells, from the beats and the clock,
//! which nodes are alive, which were lost and which came back as a new process.
//!
//! DDS notices a participant that died without leaving (kill -9, a power cut) only when its lease runs out, about
//! a minute in RustDDS; an operator must learn of it within a second. So each node publishes a small
//! [`Heartbeat`] every [`PERIOD`] from its own runtime, carrying its name, pid and *incarnation* (the DDS
//! participant's GUID prefix, new at every start). A watcher calls a node lost after [`LOST_AFTER`] without a
//! beat, and restarted when a beat comes with another incarnation: the restarted node's endpoints are new DDS
//! entities, while the dead one's stay in the discovery tables until its lease ends.
//!
//! The publisher is started by [`crate::RosNode`] for every node; the tracker is pure (beats and time in,
//! [`Liveness`] changes out), used by the gateway and the launcher.

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::rcp::Heartbeat;
use ros2_client::Publisher;
use rustdds::RTPSEntity;

/// The topic every node beats on.
pub const TOPIC: &str = "/rcp/heartbeat";
/// Where a supervisor reports what the nodes' beats cannot: a node it gave up restarting, one it killed for
/// hanging (`rcp_msgs/msg/Notification`, kind `fault`, subject the node). The gateway passes each one to the
/// operators as `NOTIFY FAULT`.
pub const FAULTS_TOPIC: &str = "/rcp/faults";
/// Time between two beats of a node.
pub const PERIOD: Duration = Duration::from_millis(100);
/// A node silent this long is lost: eight beats missed, so a loaded two-core machine's scheduling stalls (half a
/// second was seen while the simulator and a build shared the cores) do not count, and the fault still reaches
/// the operator within a second.
pub const LOST_AFTER: Duration = Duration::from_millis(800);

/// Best effort: a late beat is worth nothing, and a reliable writer would keep a dead watcher's window full. The
/// depth is for the readers: the topic has no key, so every node's beats share one history, and with a depth of
/// one a beat from one node would replace another's that the watcher had not yet taken.
pub fn qos() -> ros2_client::qos::QosProfile {
    crate::qos::sensor(64)
}

/// The incarnation of a participant: its GUID prefix in hex.
pub fn incarnation_of(context: &ros2_client::Context) -> String {
    format!("{:?}", context.domain_participant().guid().prefix)
}

/// The incarnation of the participant that wrote a sample (from its writer's GID in the sample's info), for
/// matching a message to the beats of its sender.
pub fn incarnation_of_writer(gid: ros2_client::Gid) -> String {
    format!("{:?}", rustdds::GUID::from(gid).prefix)
}

/// Beats every [`PERIOD`] until the task is aborted. The beat is written from the node's own tokio runtime, so a
/// node whose runtime hangs stops beating too.
pub fn spawn(publisher: Publisher<Heartbeat>, node: String, incarnation: String) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut failed = false;
        for seq in 0u64.. {
            tick.tick().await;
            let beat = Heartbeat {
                stamp: wall_time(SystemTime::now()),
                node: node.clone(),
                pid: std::process::id(),
                incarnation: incarnation.clone(),
                period_s: PERIOD.as_secs_f64(),
                seq,
            };
            match publisher.publish(beat) {
                Ok(()) => failed = false,
                // Logged once per run of failures: best effort writes fail only when the DDS layer is jammed.
                Err(e) if !failed => {
                    failed = true;
                    tracing::debug!(error = ?e, "heartbeat not written");
                }
                Err(_) => {}
            }
        }
    })
}

fn wall_time(t: SystemTime) -> Time {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    Time { sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX), nanosec: d.subsec_nanos() }
}

/// A change in a watched node's liveness.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Liveness {
    /// The first beat of an incarnation: the node started, or came back after being lost, or restarted so fast
    /// that no beat was missed (`restarted` is then true and the previous incarnation is gone).
    Up {
        node: String,
        incarnation: String,
        pid: u32,
        /// Another incarnation of the node was seen before.
        restarted: bool,
    },
    /// No beat for [`LivenessTracker::lost_after`].
    Lost { node: String, incarnation: String, pid: u32, silent: Duration },
}

#[derive(Debug, Clone)]
struct Seen {
    incarnation: String,
    pid: u32,
    last: Instant,
    alive: bool,
}

/// Which nodes beat, from their beats and the clock. Pure: the caller feeds beats with their arrival time and
/// calls [`expire`](Self::expire) at least every [`next_deadline`](Self::next_deadline).
#[derive(Debug, Clone)]
pub struct LivenessTracker {
    lost_after: Duration,
    nodes: BTreeMap<String, Seen>,
}

impl Default for LivenessTracker {
    fn default() -> Self {
        Self::new(LOST_AFTER)
    }
}

impl LivenessTracker {
    pub fn new(lost_after: Duration) -> Self {
        Self { lost_after, nodes: BTreeMap::new() }
    }

    pub fn lost_after(&self) -> Duration {
        self.lost_after
    }

    /// A beat arrived at `now`.
    pub fn on_beat(&mut self, beat: &Heartbeat, now: Instant) -> Option<Liveness> {
        let up = |restarted| Liveness::Up { node: beat.node.clone(), incarnation: beat.incarnation.clone(), pid: beat.pid, restarted };
        match self.nodes.get_mut(&beat.node) {
            Some(seen) if seen.incarnation == beat.incarnation => {
                seen.last = seen.last.max(now);
                if seen.alive {
                    None
                } else {
                    // Silent long enough to be called lost, and then beating again: the same process hung and
                    // recovered.
                    seen.alive = true;
                    Some(up(false))
                }
            }
            Some(seen) => {
                *seen = Seen { incarnation: beat.incarnation.clone(), pid: beat.pid, last: now, alive: true };
                Some(up(true))
            }
            None => {
                self.nodes.insert(beat.node.clone(), Seen { incarnation: beat.incarnation.clone(), pid: beat.pid, last: now, alive: true });
                Some(up(false))
            }
        }
    }

    /// Nodes that went silent by `now`; each is reported once per silence.
    pub fn expire(&mut self, now: Instant) -> Vec<Liveness> {
        let mut lost = Vec::new();
        for (node, seen) in &mut self.nodes {
            let silent = now.saturating_duration_since(seen.last);
            if seen.alive && silent >= self.lost_after {
                seen.alive = false;
                lost.push(Liveness::Lost { node: node.clone(), incarnation: seen.incarnation.clone(), pid: seen.pid, silent });
            }
        }
        lost
    }

    /// When the next node goes silent if no beat comes.
    pub fn next_deadline(&self) -> Option<Instant> {
        self.nodes.values().filter(|s| s.alive).map(|s| s.last + self.lost_after).min()
    }

    /// Whether `node` beats now (as of the last [`expire`](Self::expire)).
    pub fn is_alive(&self, node: &str) -> bool {
        self.nodes.get(node).is_some_and(|s| s.alive)
    }

    /// The incarnation `node` beats with, alive or not.
    pub fn incarnation(&self, node: &str) -> Option<&str> {
        self.nodes.get(node).map(|s| s.incarnation.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beat(node: &str, incarnation: &str) -> Heartbeat {
        Heartbeat { node: node.into(), incarnation: incarnation.into(), pid: 7, period_s: 0.1, ..Default::default() }
    }

    #[test]
    fn a_node_is_up_at_its_first_beat_and_lost_after_the_silence() {
        let t0 = Instant::now();
        let mut t = LivenessTracker::new(Duration::from_millis(500));
        assert!(matches!(t.on_beat(&beat("/gait_planner", "a"), t0), Some(Liveness::Up { restarted: false, .. })));
        assert_eq!(t.on_beat(&beat("/gait_planner", "a"), t0 + Duration::from_millis(100)), None);
        assert_eq!(t.next_deadline(), Some(t0 + Duration::from_millis(600)));
        assert!(t.expire(t0 + Duration::from_millis(599)).is_empty());
        let lost = t.expire(t0 + Duration::from_millis(600));
        assert!(matches!(&lost[..], [Liveness::Lost { node, silent, .. }] if node == "/gait_planner" && *silent == Duration::from_millis(500)));
        assert!(!t.is_alive("/gait_planner"));
        // Reported once per silence.
        assert!(t.expire(t0 + Duration::from_secs(5)).is_empty());
        assert_eq!(t.next_deadline(), None);
    }

    #[test]
    fn a_new_incarnation_is_a_restart_whether_or_not_the_old_one_was_called_lost() {
        let t0 = Instant::now();
        let mut t = LivenessTracker::default();
        t.on_beat(&beat("/arm_planner", "a"), t0);
        // Back within the silence: no Lost in between, but a restart all the same.
        let up = t.on_beat(&beat("/arm_planner", "b"), t0 + Duration::from_millis(200));
        assert!(matches!(up, Some(Liveness::Up { restarted: true, ref incarnation, .. }) if incarnation == "b"));
        assert_eq!(t.incarnation("/arm_planner"), Some("b"));
        t.expire(t0 + Duration::from_secs(2));
        let up = t.on_beat(&beat("/arm_planner", "c"), t0 + Duration::from_secs(3));
        assert!(matches!(up, Some(Liveness::Up { restarted: true, .. })));
    }

    #[test]
    fn a_hung_node_that_beats_again_is_up_without_a_restart() {
        let t0 = Instant::now();
        let mut t = LivenessTracker::default();
        t.on_beat(&beat("/joint_state_sim", "a"), t0);
        assert_eq!(t.expire(t0 + Duration::from_secs(2)).len(), 1);
        let up = t.on_beat(&beat("/joint_state_sim", "a"), t0 + Duration::from_secs(2));
        assert!(matches!(up, Some(Liveness::Up { restarted: false, .. })));
        assert!(t.is_alive("/joint_state_sim"));
    }

    #[test]
    fn a_beat_older_than_the_last_one_does_not_move_the_deadline_back() {
        let t0 = Instant::now() + Duration::from_secs(1);
        let mut t = LivenessTracker::default();
        t.on_beat(&beat("/n", "a"), t0);
        t.on_beat(&beat("/n", "a"), t0 - Duration::from_millis(300));
        assert_eq!(t.next_deadline(), Some(t0 + LOST_AFTER));
    }
}
