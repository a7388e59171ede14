//! The supervision policy, sans-IO: which node to (re)start when, which to give up, given exits and the clock.
//!
//! Rules, with `now` always passed in (seconds on the supervisor's clock):
//! 1. A node that ends while the launcher runs is restarted, whatever its exit status: a crash, a kill, and an
//!    exit 0 nobody asked for alike (systemd's `Restart=always`). Only the launcher's own shutdown ends nodes for
//!    good, and during it nothing is restarted.
//! 2. The restart comes after a backoff that doubles on each quick failure, from `initial` up to `max`, and is
//!    back to `initial` once the node has stayed up for [`HEALTHY_AFTER`].
//! 3. A node that was restarted `max_restarts` times within the last `restart_window` and ends again is given
//!    up: it stays down ([`NodeState::GivenUp`]), and the I/O side says so loudly.
//! 4. A running node the I/O side finds hung (no heartbeat for the liveness timeout) is to be killed
//!    ([`Supervisor::hung`]); its exit is then an exit like any other, so its restart backs off and counts
//!    towards `max_restarts` as a crash does.
//! 5. At launch the nodes start one at a time, in their configured order: the next starts once the one before
//!    says it is up (on the DDS graph) or after `start_wait`, whichever comes first. That keeps each burst of
//!    discovery small (a Fast DDS peer already running misses fewer nodes: README, "Looking at it from ROS 2");
//!    a node that is slow to come up delays the rest by at most `start_wait`. A zero `start_wait` starts them
//!    all at once.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use rcp_common::scenario::Launch;

/// A node that stays up this long is considered healthy again: its next crash restarts it after `initial`. A
/// node that fails of its own set-up (a bad config, a port in use) fails within a second or two of its start,
/// and its restarts double; one killed after serving for a while (an operator's `kill`, the liveness watch, an
/// out-of-memory kill) is back as fast as the first time, so a robot whose planner dies twice in a minute is not
/// left waiting seconds more each time. A node that dies over and over anyway is given up by rule 3.
pub const HEALTHY_AFTER: Duration = Duration::from_secs(5);

/// The supervisor's settings (the scenario's `launch:` section), each checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    pub initial_backoff: Duration,
    pub max_backoff: Duration,
    pub start_wait: Duration,
    pub max_restarts: u32,
    pub restart_window: Duration,
    pub liveness_timeout: Duration,
}

/// A supervisor setting that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("launch.{setting} {rule}, got {value}")]
pub struct PolicyError {
    pub setting: &'static str,
    pub rule: String,
    pub value: String,
}

impl Policy {
    /// The settings of `launch`, or the first one that is out of its range (a zero or negative backoff, a zero
    /// `max_restarts`, a value too large for a duration...).
    pub fn from_launch(launch: &Launch) -> Result<Self, PolicyError> {
        let initial_backoff = seconds("restart_initial_backoff_s", launch.restart_initial_backoff_s, false)?;
        let max_backoff = seconds("restart_max_backoff_s", launch.restart_max_backoff_s, false)?;
        if max_backoff < initial_backoff {
            return Err(PolicyError {
                setting: "restart_max_backoff_s",
                rule: format!("must be at least restart_initial_backoff_s ({} s)", launch.restart_initial_backoff_s),
                value: launch.restart_max_backoff_s.to_string(),
            });
        }
        if launch.max_restarts == 0 {
            return Err(PolicyError { setting: "max_restarts", rule: "must be at least 1".into(), value: "0".into() });
        }
        Ok(Self {
            initial_backoff,
            max_backoff,
            start_wait: seconds("start_wait_s", launch.start_wait_s, true)?,
            max_restarts: launch.max_restarts,
            restart_window: seconds("restart_window_s", launch.restart_window_s, false)?,
            liveness_timeout: seconds("liveness_timeout_s", launch.liveness_timeout_s, false)?,
        })
    }
}

fn seconds(setting: &'static str, value: f64, zero_allowed: bool) -> Result<Duration, PolicyError> {
    let err = |rule: &str| PolicyError { setting, rule: rule.to_owned(), value: value.to_string() };
    if !value.is_finite() || value < 0.0 || (value == 0.0 && !zero_allowed) {
        return Err(err(if zero_allowed { "must be 0 or more seconds" } else { "must be more than 0 seconds" }));
    }
    Duration::try_from_secs_f64(value).map_err(|_| err("is too large for a duration"))
}

#[derive(Debug, Clone, PartialEq)]
pub enum NodeState {
    /// Waiting, at launch, for the node before it to come up.
    Queued,
    /// Waiting to be started at `at` (seconds on the supervisor's clock).
    Pending { at: f64 },
    Running { since: f64 },
    /// Exited during shutdown.
    Stopped,
    /// Restarted too often within the window: left down (rule 3).
    GivenUp,
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    state: NodeState,
    backoff_s: f64,
    /// Every restart so far.
    restarts: u32,
    /// When the restarts of the current window were decided, oldest first.
    recent: VecDeque<f64>,
}

/// What the I/O side should do now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    Start(String),
}

/// What becomes of a node whose process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Exit {
    /// Started again in `delay_s`; `in_window` restarts (this one included) fall within the window.
    Restart { delay_s: f64, in_window: u32 },
    /// Restarted `restarts` times within the last `window_s` and ended again: not restarted (rule 3).
    GiveUp { restarts: u32, window_s: f64 },
    /// Ended during shutdown, or not a node of this supervisor.
    Stopped,
}

#[derive(Debug)]
pub struct Supervisor {
    initial_s: f64,
    max_s: f64,
    max_restarts: u32,
    window_s: f64,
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
    pub fn new(names: impl IntoIterator<Item = String>, policy: &Policy, now_s: f64) -> Self {
        let initial_s = policy.initial_backoff.as_secs_f64();
        let start_wait_s = policy.start_wait.as_secs_f64();
        let order: Vec<String> = names.into_iter().collect();
        let state = if start_wait_s > 0.0 { NodeState::Queued } else { NodeState::Pending { at: now_s } };
        let nodes = order
            .iter()
            .map(|n| (n.clone(), Entry { state: state.clone(), backoff_s: initial_s, restarts: 0, recent: VecDeque::new() }))
            .collect();
        let startup = if start_wait_s > 0.0 { order.into() } else { VecDeque::new() };
        Self {
            initial_s,
            max_s: policy.max_backoff.as_secs_f64().max(initial_s),
            max_restarts: policy.max_restarts,
            window_s: policy.restart_window.as_secs_f64(),
            nodes,
            stopping: false,
            startup,
            awaiting: None,
            start_wait_s,
        }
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

    /// A node's process ended, or could not be started (rules 1 to 3).
    pub fn exited(&mut self, name: &str, now_s: f64) -> Exit {
        let stopping = self.stopping;
        let (initial, max, max_restarts, window) = (self.initial_s, self.max_s, self.max_restarts, self.window_s);
        if self.awaiting.as_ref().is_some_and(|(n, _)| n == name) {
            self.awaiting = None;
        }
        let Some(e) = self.nodes.get_mut(name) else { return Exit::Stopped };
        if stopping {
            e.state = NodeState::Stopped;
            return Exit::Stopped;
        }
        let ran_for = match e.state {
            NodeState::Running { since } => now_s - since,
            _ => 0.0,
        };
        while e.recent.front().is_some_and(|t| *t <= now_s - window) {
            e.recent.pop_front();
        }
        if e.recent.len() >= max_restarts as usize {
            e.state = NodeState::GivenUp;
            return Exit::GiveUp { restarts: max_restarts, window_s: window };
        }
        if ran_for >= HEALTHY_AFTER.as_secs_f64() {
            e.backoff_s = initial;
        }
        let delay = e.backoff_s;
        e.backoff_s = (e.backoff_s * 2.0).min(max);
        e.restarts += 1;
        e.recent.push_back(now_s);
        e.state = NodeState::Pending { at: now_s + delay };
        Exit::Restart { delay_s: delay, in_window: e.recent.len() as u32 }
    }

    /// The I/O side found `name` hung: whether to kill it (rule 4). Never during shutdown, which ends it anyway,
    /// and never a node that is not running.
    pub fn hung(&self, name: &str) -> bool {
        !self.stopping && matches!(self.state(name), Some(NodeState::Running { .. }))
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

    fn policy(start_wait: Duration) -> Policy {
        Policy {
            initial_backoff: Duration::from_millis(500),
            max_backoff: Duration::from_secs(4),
            start_wait,
            max_restarts: 100,
            restart_window: Duration::from_secs(60),
            liveness_timeout: Duration::from_secs(3),
        }
    }

    fn sup() -> Supervisor {
        Supervisor::new(["a".to_string(), "b".to_string()], &policy(Duration::ZERO), 0.0)
    }

    fn limited(max_restarts: u32, window_s: u64) -> Supervisor {
        let p = Policy { max_restarts, restart_window: Duration::from_secs(window_s), ..policy(Duration::ZERO) };
        Supervisor::new(["a".to_string()], &p, 0.0)
    }

    fn sequenced(names: &[&str]) -> Supervisor {
        Supervisor::new(names.iter().map(|n| n.to_string()), &policy(Duration::from_secs(10)), 0.0)
    }

    fn start(name: &str) -> Action {
        Action::Start(name.into())
    }

    fn restart_in(exit: Exit) -> f64 {
        match exit {
            Exit::Restart { delay_s, .. } => delay_s,
            other => panic!("expected a restart, got {other:?}"),
        }
    }

    /// Crashes `name` at `t` and starts it again when due; returns when it runs again.
    fn crash_and_restart(s: &mut Supervisor, name: &str, t: f64) -> f64 {
        let d = restart_in(s.exited(name, t));
        assert_eq!(s.poll(t + d), vec![start(name)]);
        t + d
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
        assert_eq!(s.exited("sim", 0.2), Exit::Restart { delay_s: 0.5, in_window: 1 });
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
            let d = restart_in(s.exited("a", t));
            delays.push(d);
            assert_eq!(s.poll(t + d - 0.01), vec![]);
            t += d;
            assert_eq!(s.poll(t), vec![start("a")]);
        }
        assert_eq!(delays, vec![0.5, 1.0, 2.0, 4.0, 4.0, 4.0]);
        assert_eq!(s.restarts("a"), 6);
    }

    #[test]
    fn a_healthy_run_resets_the_backoff() {
        let mut s = sup();
        s.poll(0.0);
        assert_eq!(restart_in(s.exited("a", 1.0)), 0.5);
        s.poll(1.5);
        assert_eq!(restart_in(s.exited("a", 2.0)), 1.0);
        s.poll(3.0);
        // Up 4.9 s: still a quick failure.
        assert_eq!(restart_in(s.exited("a", 3.0 + 4.9)), 2.0);
        s.poll(10.0);
        assert_eq!(restart_in(s.exited("a", 10.0 + 5.0)), 0.5);
    }

    #[test]
    fn a_node_that_crashes_in_a_loop_is_given_up_after_max_restarts_in_the_window() {
        let mut s = limited(3, 60);
        s.poll(0.0);
        let mut t = 0.0;
        for n in 1..=3 {
            let exit = s.exited("a", t + 0.1);
            assert!(matches!(exit, Exit::Restart { in_window, .. } if in_window == n), "{exit:?}");
            t = s.next_deadline().expect("a restart is due");
            assert_eq!(s.poll(t), vec![start("a")]);
        }
        assert_eq!(s.exited("a", t + 0.1), Exit::GiveUp { restarts: 3, window_s: 60.0 });
        assert_eq!(s.state("a"), Some(&NodeState::GivenUp));
        // Given up for good: no timer, no start, however long we wait.
        assert_eq!(s.next_deadline(), None);
        assert_eq!(s.poll(t + 3600.0), vec![]);
        assert_eq!(s.restarts("a"), 3);
    }

    #[test]
    fn restarts_older_than_the_window_no_longer_count() {
        let mut s = limited(2, 4);
        s.poll(0.0);
        let t = crash_and_restart(&mut s, "a", 1.0);
        crash_and_restart(&mut s, "a", t + 1.0);
        // Two restarts in the window (at 1.0 and 2.5): a third crash now would be given up, but the first has
        // left the window. (Up since 3.5: not yet healthy, so the backoff still doubles.)
        assert_eq!(s.exited("a", 6.0), Exit::Restart { delay_s: 2.0, in_window: 2 });
    }

    #[test]
    fn every_unasked_exit_is_restarted_whatever_its_status() {
        // The policy never sees the status: an exit 0 nobody asked for is a restart like a crash (rule 1).
        let mut s = limited(1, 60);
        s.poll(0.0);
        assert!(matches!(s.exited("a", 1.0), Exit::Restart { .. }));
        s.poll(2.0);
        assert!(matches!(s.exited("a", 3.0), Exit::GiveUp { .. }));
    }

    #[test]
    fn a_hung_node_is_killed_and_its_restart_backs_off_and_counts_like_a_crash() {
        let mut s = limited(2, 60);
        assert!(!s.hung("a"), "not started yet");
        s.poll(0.0);
        assert!(s.hung("a"));
        // The kill's exit: backoff 0.5, then 1.0, then given up.
        assert_eq!(s.exited("a", 5.0), Exit::Restart { delay_s: 0.5, in_window: 1 });
        assert!(!s.hung("a"), "waiting for its restart");
        s.poll(5.5);
        assert!(s.hung("a"));
        assert_eq!(s.exited("a", 9.0), Exit::Restart { delay_s: 1.0, in_window: 2 });
        s.poll(10.0);
        assert!(matches!(s.exited("a", 14.0), Exit::GiveUp { restarts: 2, .. }));
        assert!(!s.hung("a"));
        assert!(!s.hung("unknown"));
    }

    #[test]
    fn nothing_restarts_during_shutdown() {
        let mut s = sup();
        s.poll(0.0);
        assert_eq!(restart_in(s.exited("a", 1.0)), 0.5);
        s.begin_shutdown();
        assert!(!s.hung("b"));
        assert_eq!(s.poll(5.0), vec![]);
        assert_eq!(s.exited("b", 5.0), Exit::Stopped);
        assert_eq!(s.state("b"), Some(&NodeState::Stopped));
        assert_eq!(s.next_deadline(), None);
    }

    fn lunar_launch() -> Launch {
        rcp_common::Scenario::lunar().expect("shipped scenario").launch
    }

    #[test]
    fn the_shipped_settings_make_a_policy() {
        let p = Policy::from_launch(&lunar_launch()).expect("valid");
        assert_eq!(p.max_restarts, 5);
        assert_eq!(p.restart_window, Duration::from_secs(60));
        assert_eq!(p.liveness_timeout, Duration::from_secs(3));
        assert_eq!(p.initial_backoff, Duration::from_millis(500));
    }

    #[test]
    fn a_bad_setting_is_an_error_naming_it_not_a_panic() {
        type Spoil = fn(&mut Launch);
        let cases: [(Spoil, &str); 9] = [
            (|l| l.restart_initial_backoff_s = 0.0, "launch.restart_initial_backoff_s must be more than 0 seconds, got 0"),
            (|l| l.restart_initial_backoff_s = -1.0, "restart_initial_backoff_s"),
            (|l| l.restart_initial_backoff_s = f64::NAN, "restart_initial_backoff_s"),
            (|l| l.restart_max_backoff_s = 0.1, "launch.restart_max_backoff_s must be at least restart_initial_backoff_s (0.5 s), got 0.1"),
            (|l| l.restart_max_backoff_s = 1e300, "launch.restart_max_backoff_s is too large for a duration"),
            (|l| l.max_restarts = 0, "launch.max_restarts must be at least 1, got 0"),
            (|l| l.restart_window_s = 0.0, "restart_window_s"),
            (|l| l.liveness_timeout_s = f64::INFINITY, "liveness_timeout_s"),
            (|l| l.start_wait_s = -0.5, "launch.start_wait_s must be 0 or more seconds, got -0.5"),
        ];
        for (spoil, said) in cases {
            let mut l = lunar_launch();
            spoil(&mut l);
            let e = Policy::from_launch(&l).expect_err(said);
            assert!(e.to_string().contains(said), "{e} does not say {said:?}");
        }
        let mut l = lunar_launch();
        l.start_wait_s = 0.0;
        assert_eq!(Policy::from_launch(&l).expect("no staggering is fine").start_wait, Duration::ZERO);
    }
}
