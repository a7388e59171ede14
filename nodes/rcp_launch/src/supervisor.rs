//! The supervision policy, sans-IO: which node to (re)start when, given exits and the clock.
//!
//! A node that exits while the launcher is running is restarted after a backoff that doubles on each quick
//! failure (from `initial` up to `max`) and resets once the node has stayed up for [`HEALTHY_AFTER`]. During
//! shutdown nothing is restarted.

use std::collections::BTreeMap;
use std::time::Duration;

/// A node that stays up this long is considered healthy again: its next crash restarts it after `initial`.
pub const HEALTHY_AFTER: Duration = Duration::from_secs(30);

#[derive(Debug, Clone, PartialEq)]
pub enum NodeState {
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
}

impl Supervisor {
    /// Every node in `names` is due to start at once.
    pub fn new(names: impl IntoIterator<Item = String>, initial: Duration, max: Duration, now_s: f64) -> Self {
        let initial_s = initial.as_secs_f64();
        let nodes = names
            .into_iter()
            .map(|n| (n, Entry { state: NodeState::Pending { at: now_s }, backoff_s: initial_s, restarts: 0 }))
            .collect();
        Self { initial_s, max_s: max.as_secs_f64().max(initial_s), nodes, stopping: false }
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
        out
    }

    /// The earliest pending start, for the I/O loop's timer.
    pub fn next_deadline(&self) -> Option<f64> {
        if self.stopping {
            return None;
        }
        self.nodes
            .values()
            .filter_map(|e| match e.state {
                NodeState::Pending { at } => Some(at),
                _ => None,
            })
            .min_by(|a, b| a.total_cmp(b))
    }

    /// A node's process ended; returns the delay before its restart (None during shutdown).
    pub fn exited(&mut self, name: &str, now_s: f64) -> Option<f64> {
        let stopping = self.stopping;
        let (initial, max) = (self.initial_s, self.max_s);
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
            if matches!(e.state, NodeState::Pending { .. }) {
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
        Supervisor::new(["a".to_string(), "b".to_string()], Duration::from_millis(500), Duration::from_secs(4), 0.0)
    }

    #[test]
    fn everything_starts_at_once() {
        let mut s = sup();
        assert_eq!(s.poll(0.0), vec![Action::Start("a".into()), Action::Start("b".into())]);
        assert_eq!(s.poll(1.0), vec![]);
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
