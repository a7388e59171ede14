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
//! [`Liveness`] changes out), used by the gateway, the launcher and the simulator. [`Peers`] is what a node that
//! depends on others keeps of the changes (the gateway on the planners and the simulator, the planners on the
//! simulator), and [`watch`] the loop that feeds it from the topic.

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::rcp::Heartbeat;
use futures::StreamExt;
use ros2_client::{Publisher, Subscription};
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

/// What a watcher knows of one node that beats.
#[derive(Debug, Clone, PartialEq)]
pub struct Peer {
    pub alive: bool,
    pub incarnation: String,
    pub pid: u32,
    /// Since when it is silent, when it is not alive.
    pub silent_since: Option<Instant>,
}

/// Why a node that a task started with is gone.
#[derive(Debug, Clone, PartialEq)]
pub enum Gone {
    /// No beat for `silent_s`: dead or hung.
    Silent { silent_s: f64 },
    /// Beating as a new process (pid `pid`), which knows nothing of what the old one was doing.
    Restarted { pid: u32 },
}

impl std::fmt::Display for Gone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Gone::Silent { silent_s } => write!(f, "stopped: no heartbeat for {silent_s:.1} s (the node died or hangs)"),
            Gone::Restarted { pid } => write!(f, "restarted (pid {pid})"),
        }
    }
}

/// Every node that beats, by fully qualified name, as the [`Liveness`] changes say.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Peers(BTreeMap<String, Peer>);

impl Peers {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes a change from the tracker, seen at `now`.
    pub fn apply(&mut self, change: &Liveness, now: Instant) {
        match change {
            Liveness::Up { node, incarnation, pid, .. } => {
                self.0.insert(node.clone(), Peer { alive: true, incarnation: incarnation.clone(), pid: *pid, silent_since: None });
            }
            Liveness::Lost { node, incarnation, pid, silent } => {
                let silent_since = Some(now.checked_sub(*silent).unwrap_or(now));
                self.0.insert(node.clone(), Peer { alive: false, incarnation: incarnation.clone(), pid: *pid, silent_since });
            }
        }
    }

    pub fn get(&self, node: &str) -> Option<&Peer> {
        self.0.get(node)
    }

    /// The node beating with `incarnation`, if one does.
    pub fn node_of(&self, incarnation: &str) -> Option<&str> {
        self.0.iter().find(|(_, p)| p.incarnation == incarnation).map(|(n, _)| n.as_str())
    }

    /// Whether `node`, as it beat with `incarnation` when a task started, is gone by `now`: silent, or replaced
    /// by a new process. A node never seen is not gone (it may not beat at all).
    pub fn gone(&self, node: &str, incarnation: &str, now: Instant) -> Option<Gone> {
        let peer = self.0.get(node)?;
        if !peer.alive {
            let silent_s = peer.silent_since.map_or(0.0, |since| now.saturating_duration_since(since).as_secs_f64());
            Some(Gone::Silent { silent_s })
        } else {
            (peer.incarnation != incarnation).then_some(Gone::Restarted { pid: peer.pid })
        }
    }

    #[cfg(test)]
    fn insert(&mut self, node: &str, peer: Peer) {
        self.0.insert(node.to_owned(), peer);
    }
}

/// The process a node's requests depend on (a planner's trajectories on the simulator that executes them), as it
/// beat when a request was sent: the request cannot end well once that process is [`Gone`].
#[derive(Debug, Clone, PartialEq)]
pub struct Dependency {
    pub node: String,
    pub incarnation: String,
}

impl Dependency {
    /// `node` as it beats now (a silent one too: a request sent to it then fails at once); `None` for a node
    /// never seen beating.
    pub fn of(peers: &Peers, node: &str) -> Option<Self> {
        peers.get(node).map(|p| Self { node: node.to_owned(), incarnation: p.incarnation.clone() })
    }
}

/// Resolves, with why, when `dependency` is gone: silent for the loss time, or beating as a new process that
/// knows nothing of the request. Never, without a dependency or once the watch's sender is gone.
pub async fn gone(peers: &mut tokio::sync::watch::Receiver<Peers>, dependency: &Option<Dependency>) -> Gone {
    let Some(d) = dependency else { return std::future::pending().await };
    loop {
        if let Some(gone) = peers.borrow_and_update().gone(&d.node, &d.incarnation, Instant::now()) {
            return gone;
        }
        if peers.changed().await.is_err() {
            return std::future::pending().await;
        }
    }
}

/// Reads `sub` (the [`TOPIC`]) into `tracker` until `stop` completes or the subscription ends, and hands each
/// change to `on_change` with the time it was seen: beats as they come, losses when their silence ends.
pub async fn watch(
    sub: Subscription<Heartbeat>,
    mut tracker: LivenessTracker,
    stop: impl std::future::Future<Output = ()>,
    mut on_change: impl FnMut(Liveness, Instant),
) {
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    futures::pin_mut!(stop);
    loop {
        // Wakes at the next possible loss, and at least every beat period (beats may start any time).
        let next = tracker.next_deadline().map_or(PERIOD, |at| at.saturating_duration_since(Instant::now()));
        let changes = tokio::select! {
            () = &mut stop => return,
            () = tokio::time::sleep(next.min(PERIOD)) => tracker.expire(Instant::now()),
            item = stream.next() => match item {
                Some(Ok((beat, _info))) => tracker.on_beat(&beat, Instant::now()).into_iter().collect(),
                Some(Err(e)) => {
                    tracing::debug!(error = ?e, "undecodable heartbeat");
                    continue;
                }
                None => return,
            },
        };
        let now = Instant::now();
        for change in changes {
            on_change(change, now);
        }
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
    #[test]
    fn a_task_depends_on_the_incarnations_it_started_with() {
        let t0 = Instant::now();
        let mut peers = Peers::new();
        peers.apply(&Liveness::Up { node: "/joint_state_sim".into(), incarnation: "s".into(), pid: 9, restarted: false }, t0);
        assert_eq!(peers.node_of("s"), Some("/joint_state_sim"));
        assert_eq!(peers.gone("/joint_state_sim", "s", t0), None);
        // Silent for 0.8 s when called lost, 0.2 s later: gone for a second.
        let silent = Duration::from_millis(800);
        peers.apply(&Liveness::Lost { node: "/joint_state_sim".into(), incarnation: "s".into(), pid: 9, silent }, t0 + silent);
        let gone = peers.gone("/joint_state_sim", "s", t0 + Duration::from_secs(1));
        assert!(matches!(gone, Some(Gone::Silent { silent_s }) if (silent_s - 1.0).abs() < 1e-9), "{gone:?}");
        // Back as a new process: gone all the same, the new pid named.
        peers.insert("/joint_state_sim", Peer { alive: true, incarnation: "t".into(), pid: 10, silent_since: None });
        assert_eq!(peers.gone("/joint_state_sim", "s", t0), Some(Gone::Restarted { pid: 10 }));
        assert_eq!(peers.gone("/joint_state_sim", "t", t0), None);
        // A node never seen is not waited on.
        assert_eq!(peers.gone("/other", "x", t0), None);
    }
}
