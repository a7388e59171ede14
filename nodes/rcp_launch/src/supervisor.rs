//! The supervision policy, sans-IO: which node to (re)start when, given exits and the clock.
//!
//! A node that exits while the launcher is running is restarted after a backoff that doubles on each quick
//! failure (from `initial` up to `max`) and resets once the node has stayed up for [`HEALTHY_AFTER`]. During
//! shutdown nothing is restarted.
//!
//! At launch the nodes start one at a time, in their configured order: the next starts once the one before
//! says it is up (on the DDS graph) or after `start_wait`, whichever comes first. That keeps each burst of
//! discovery small (a Fast DDS peer already running misses fewer nodes: README, "Looking at it from ROS 2"); a
//! node that is slow to come up delays the rest by at most `start_wait`. A zero `start_wait` starts them all at once.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

/// A node that stays up this long is considered healthy again: its next crash restarts it after `initial`.
pub const HEALTHY_AFTER: Duration = Duration::from_secs(30);

#[derive(Debug, Clone, PartialEq)]
pub enum NodeState {
    /// Waiting, at launch, for the node before it to come up.
    Queued,
    /// Waiting to be started at `at` (seconds on the supervisor's clock).
    Pending { at: f64 },
    Running { since: f64 },
    /// Exited during shutdown, or gave up.
    Stopped,
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    state: NodeState,
    backoff_s: f64,
    restarts: u32,
}

/// What the I/O side should do now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    Start(String),
}

#[derive(Debug)]
pub struct Supervisor {
    initial_s: f64,
    max_s: f64,
    nodes: BTreeMap<String, Entry>,
    stopping: bool,
    /// Launch order of the nodes not started yet.
    startup: VecDeque<String>,
    /// The node the launch waits for, and until when.
    awaiting: Option<(String, f64)>,
    start_wait_s: f64,
}

impl Supervisor {
    /// The nodes in `names` are due to start in that order, each once the one before is up or `start_wait`
    /// after it started (all at once for a zero `start_wait`).
    pub fn new(
        names: impl IntoIterator<Item = String>,
        initial: Duration,
        max: Duration,
        start_wait: Duration,
        now_s: f64,
    ) -> Self {
        let initial_s = initial.as_secs_f64();
        let start_wait_s = start_wait.as_secs_f64();
        let order: Vec<String> = names.into_iter().collect();
        let state = if start_wait_s > 0.0 { NodeState::Queued } else { NodeState::Pending { at: now_s } };
        let nodes = order
            .iter()
            .map(|n| (n.clone(), Entry { state: state.clone(), backoff_s: initial_s, restarts: 0 }))
            .collect();
        let startup = if start_wait_s > 0.0 { order.into() } else { VecDeque::new() };
        Self { initial_s, max_s: max.as_secs_f64().max(initial_s), nodes, stopping: false, startup, awaiting: None, start_wait_s }
    }

    /// Nodes due to start now; they are marked running.
    pub fn poll(&mut self, now_s: f64) -> Vec<Action> {
        if self.stopping {
            return vec![];
        }
        let mut out = vec![];
        for (name, e) in &mut self.nodes {
            if let NodeState::Pending { at } = e.state {
                if at <= now_s {
                    e.state = NodeState::Running { since: now_s };
                    out.push(Action::Start(name.clone()));
                }
            }
        }
        if self.awaiting.as_ref().is_some_and(|(_, until)| *until <= now_s) {
            self.awaiting = None;
        }
        if self.awaiting.is_none() {
            while let Some(name) = self.startup.pop_front() {
                let Some(e) = self.nodes.get_mut(&name) else { continue };
                if e.state != NodeState::Queued {
                    continue;
                }
                e.state = NodeState::Running { since: now_s };
                out.push(Action::Start(name.clone()));
                self.awaiting = Some((name, now_s + self.start_wait_s));
                break;
            }
        }
        out
    }

    /// `name` said it is up: the launch goes on with the next node.
    pub fn ready(&mut self, name: &str) {
        if self.awaiting.as_ref().is_some_and(|(n, _)| n == name) {
            self.awaiting = None;
        }
    }

    /// Whether a `poll` now could start a node of the launch sequence.
    pub fn launch_can_proceed(&self) -> bool {
        !self.stopping && !self.startup.is_empty() && self.awaiting.is_none()
    }

    /// The earliest pending start, for the I/O loop's timer.
    pub fn next_deadline(&self) -> Option<f64> {
        if self.stopping {
            return None;
        }
        let launch = if self.startup.is_empty() { None } else { self.awaiting.as_ref().map(|(_, until)| *until) };
        self.nodes
            .values()
            .filter_map(|e| match e.state {
                NodeState::Pending { at } => Some(at),
                _ => None,
            })
            .chain(launch)
            .min_by(|a, b| a.total_cmp(b))
    }

    /// A node's process ended; returns the delay before its restart (None during shutdown).
    pub fn exited(&mut self, name: &str, now_s: f64) -> Option<f64> {
        let stopping = self.stopping;
        let (initial, max) = (self.initial_s, self.max_s);
        if self.awaiting.as_ref().is_some_and(|(n, _)| n == name) {
            self.awaiting = None;
        }
        let e = self.nodes.get_mut(name)?;
        if stopping {
            e.state = NodeState::Stopped;
            return None;
        }
        let ran_for = match e.state {
            NodeState::Running { since } => now_s - since,
            _ => 0.0,
        };
        if ran_for >= HEALTHY_AFTER.as_secs_f64() {
            e.backoff_s = initial;
        }
        let delay = e.backoff_s;
        e.backoff_s = (e.backoff_s * 2.0).min(max);
        e.restarts += 1;
        e.state = NodeState::Pending { at: now_s + delay };
        Some(delay)
    }

    /// A node that ended on purpose: it stays down.
    pub fn mark_stopped(&mut self, name: &str) {
        if let Some(e) = self.nodes.get_mut(name) {
            e.state = NodeState::Stopped;
        }
    }

    pub fn begin_shutdown(&mut self) {
        self.stopping = true;
        for e in self.nodes.values_mut() {
            if matches!(e.state, NodeState::Pending { .. } | NodeState::Queued) {
                e.state = NodeState::Stopped;
            }
        }
    }

    pub fn is_stopping(&self) -> bool {
        self.stopping
    }

    pub fn restarts(&self, name: &str) -> u32 {
        self.nodes.get(name).map(|e| e.restarts).unwrap_or(0)
    }

    pub fn state(&self, name: &str) -> Option<&NodeState> {
        self.nodes.get(name).map(|e| &e.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup() -> Supervisor {
        Supervisor::new(["a".to_string(), "b".to_string()], Duration::from_millis(500), Duration::from_secs(4), Duration::ZERO, 0.0)
    }

    fn sequenced(names: &[&str]) -> Supervisor {
        let names = names.iter().map(|n| n.to_string());
        Supervisor::new(names, Duration::from_millis(500), Duration::from_secs(4), Duration::from_secs(10), 0.0)
    }

    fn start(name: &str) -> Action {
        Action::Start(name.into())
    }

    #[test]
    fn with_no_start_wait_everything_starts_at_once() {
        let mut s = sup();
        assert_eq!(s.poll(0.0), vec![start("a"), start("b")]);
        assert_eq!(s.poll(1.0), vec![]);
    }

    #[test]
    fn at_launch_each_node_waits_for_the_one_before_in_the_configured_order() {
        let mut s = sequenced(&["sim", "gait", "arm"]);
        assert_eq!(s.poll(0.0), vec![start("sim")]);
        assert_eq!(s.state("gait"), Some(&NodeState::Queued));
        assert_eq!(s.poll(1.0), vec![]);
        assert!(!s.launch_can_proceed());
        // Another node's "up" does not count.
        s.ready("arm");
        assert_eq!(s.poll(1.1), vec![]);
        s.ready("sim");
        assert!(s.launch_can_proceed());
        assert_eq!(s.poll(1.2), vec![start("gait")]);
        // No word from it: the next starts start_wait later.
        assert_eq!(s.next_deadline(), Some(11.2));
        assert_eq!(s.poll(11.1), vec![]);
        assert_eq!(s.poll(11.2), vec![start("arm")]);
        assert_eq!(s.next_deadline(), None);
        assert!(!s.launch_can_proceed());
    }

    #[test]
    fn a_node_that_dies_while_awaited_lets_the_launch_go_on_and_is_restarted() {
        let mut s = sequenced(&["sim", "gait"]);
        assert_eq!(s.poll(0.0), vec![start("sim")]);
        assert_eq!(s.exited("sim", 0.2), Some(0.5));
        assert_eq!(s.poll(0.3), vec![start("gait")]);
        assert_eq!(s.poll(0.7), vec![start("sim")]);
    }

    #[test]
    fn shutdown_during_the_launch_starts_nothing_more() {
        let mut s = sequenced(&["sim", "gait"]);
        s.poll(0.0);
        s.begin_shutdown();
        s.ready("sim");
        assert_eq!(s.poll(20.0), vec![]);
        assert_eq!(s.state("gait"), Some(&NodeState::Stopped));
    }

    #[test]
    fn quick_crashes_back_off_exponentially_up_to_the_cap() {
        let mut s = sup();
        s.poll(0.0);
        let mut t = 0.0;
        let mut delays = vec![];
        for _ in 0..6 {
            t += 0.1;
            let d = s.exited("a", t).expect("restart planned");
            delays.push(d);
            assert_eq!(s.poll(t + d - 0.01), vec![]);
            t += d;
            assert_eq!(s.poll(t), vec![Action::Start("a".into())]);
        }
        assert_eq!(delays, vec![0.5, 1.0, 2.0, 4.0, 4.0, 4.0]);
        assert_eq!(s.restarts("a"), 6);
    }

    #[test]
    fn a_healthy_run_resets_the_backoff() {
        let mut s = sup();
        s.poll(0.0);
        assert_eq!(s.exited("a", 1.0), Some(0.5));
        s.poll(1.5);
        assert_eq!(s.exited("a", 2.0), Some(1.0));
        s.poll(3.0);
        assert_eq!(s.exited("a", 3.0 + 31.0), Some(0.5));
    }

    #[test]
    fn nothing_restarts_during_shutdown() {
        let mut s = sup();
        s.poll(0.0);
        assert_eq!(s.exited("a", 1.0), Some(0.5));
        s.begin_shutdown();
        assert_eq!(s.poll(5.0), vec![]);
        assert_eq!(s.exited("b", 5.0), None);
        assert_eq!(s.state("b"), Some(&NodeState::Stopped));
        assert_eq!(s.next_deadline(), None);
    }
}
