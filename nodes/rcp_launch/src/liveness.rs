//! Which silent node is hung, sans-IO: the beats say a node went quiet, the process's CPU time says whether it
//! is still working.
//!
//! A node's beat is written from its own runtime through its DDS stack, so silence has two causes. A node that is
//! stopped, deadlocked or blocked does nothing: killing and restarting it is the cure. A node that works flat out
//! on an overloaded machine may not get its beats out for seconds: the mission drill at 4x on two cores shows the
//! simulator and the recorder silent for over 3 s while they run, their DDS event loops saturated. Killing the
//! simulator then resets the robot's world mid-mission and cures nothing.
//!
//! Rules:
//! 1. A node silent for the liveness timeout is *hung* if its process is stopped (SIGSTOP, a debugger), or if it
//!    used less than [`HUNG_CPU_SHARE`] of one core since its last beat, or if its CPU time cannot be read.
//! 2. Otherwise it is *working*: it is spared, and judged again each further timeout it stays silent, on the CPU
//!    it used over that timeout alone, so a node that stops working while silent is still caught.
//! 3. A beat clears the suspicion; a process that ended is forgotten.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Below this share of one core, a silent process is doing nothing: a stopped one uses none, a deadlocked one
/// only what its DDS threads take to keep the participant alive. A busy simulator takes well above it.
pub const HUNG_CPU_SHARE: f64 = 0.1;

/// What the I/O side read about a process at some instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Probe {
    /// CPU time used so far, user and system.
    pub cpu: Duration,
    /// Stopped by a signal or a tracer.
    pub stopped: bool,
}

/// The verdict on a silent node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Kill it (rule 1). `cpu_share` is what it used while silent, when known.
    Hung { cpu_share: Option<f64> },
    /// Spare it for now (rule 2).
    Working { cpu_share: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    at: Instant,
    cpu: Duration,
}

/// The CPU baselines of the watched processes and the silent ones spared so far, by pid.
#[derive(Debug)]
pub struct HangJudge {
    timeout: Duration,
    /// CPU time at each process's last beat.
    at_beat: BTreeMap<u32, Sample>,
    /// Silent but working: the baseline of the next judgement.
    spared: BTreeMap<u32, Sample>,
}

impl HangJudge {
    pub fn new(timeout: Duration) -> Self {
        Self { timeout, at_beat: BTreeMap::new(), spared: BTreeMap::new() }
    }

    /// `pid` beat at `at`, having used `probe` by then (rule 3).
    pub fn beat(&mut self, pid: u32, at: Instant, probe: Option<Probe>) {
        self.spared.remove(&pid);
        match probe {
            Some(p) => {
                self.at_beat.insert(pid, Sample { at, cpu: p.cpu });
            }
            None => {
                self.at_beat.remove(&pid);
            }
        }
    }

    /// Whether `pid` is spared now, waiting for its next judgement.
    pub fn is_spared(&self, pid: u32) -> bool {
        self.spared.contains_key(&pid)
    }

    /// `pid` has been silent for the timeout, and `probe` is what its process looks like `now` (rules 1, 2).
    pub fn silent(&mut self, pid: u32, now: Instant, probe: Option<Probe>) -> Verdict {
        let base = self.spared.get(&pid).or_else(|| self.at_beat.get(&pid)).copied();
        let verdict = judge(base, now, probe);
        match (verdict, probe) {
            (Verdict::Working { .. }, Some(p)) => {
                self.spared.insert(pid, Sample { at: now, cpu: p.cpu });
            }
            _ => {
                self.spared.remove(&pid);
            }
        }
        verdict
    }

    /// The spared processes due for their next judgement at `now`.
    pub fn due(&self, now: Instant) -> Vec<u32> {
        self.spared.iter().filter(|(_, s)| s.at + self.timeout <= now).map(|(pid, _)| *pid).collect()
    }

    /// When the next spared process is due.
    pub fn next_deadline(&self) -> Option<Instant> {
        self.spared.values().map(|s| s.at + self.timeout).min()
    }

    /// The process ended (rule 3).
    pub fn forget(&mut self, pid: u32) {
        self.at_beat.remove(&pid);
        self.spared.remove(&pid);
    }
}

fn judge(base: Option<Sample>, now: Instant, probe: Option<Probe>) -> Verdict {
    let Some(probe) = probe else { return Verdict::Hung { cpu_share: None } };
    let Some(base) = base else { return Verdict::Hung { cpu_share: None } };
    let elapsed = now.saturating_duration_since(base.at).as_secs_f64();
    let share = if elapsed > 0.0 { probe.cpu.saturating_sub(base.cpu).as_secs_f64() / elapsed } else { 0.0 };
    if probe.stopped || share < HUNG_CPU_SHARE {
        Verdict::Hung { cpu_share: Some(share) }
    } else {
        Verdict::Working { cpu_share: share }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMEOUT: Duration = Duration::from_secs(3);

    fn probe(cpu_ms: u64) -> Option<Probe> {
        Some(Probe { cpu: Duration::from_millis(cpu_ms), stopped: false })
    }

    fn ms(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    #[test]
    fn a_silent_node_that_used_no_cpu_is_hung() {
        let t0 = Instant::now();
        let mut j = HangJudge::new(TIMEOUT);
        j.beat(7, t0, probe(1000));
        // 3 s of silence, 30 ms of CPU: a deadlocked node's DDS threads.
        let v = j.silent(7, ms(t0, 3000), probe(1030));
        assert!(matches!(v, Verdict::Hung { cpu_share: Some(s) } if (s - 0.01).abs() < 1e-9), "{v:?}");
        assert!(!j.is_spared(7));
    }

    #[test]
    fn a_stopped_process_is_hung_whatever_its_cpu_says() {
        let t0 = Instant::now();
        let mut j = HangJudge::new(TIMEOUT);
        j.beat(7, t0, probe(0));
        let stopped = Some(Probe { cpu: Duration::from_secs(2), stopped: true });
        assert!(matches!(j.silent(7, ms(t0, 3000), stopped), Verdict::Hung { .. }));
    }

    #[test]
    fn without_a_cpu_reading_the_beats_alone_decide() {
        let t0 = Instant::now();
        let mut j = HangJudge::new(TIMEOUT);
        j.beat(7, t0, None);
        assert_eq!(j.silent(7, ms(t0, 3000), probe(5000)), Verdict::Hung { cpu_share: None });
        j.beat(8, t0, probe(0));
        assert_eq!(j.silent(8, ms(t0, 3000), None), Verdict::Hung { cpu_share: None });
    }

    #[test]
    fn a_busy_silent_node_is_spared_then_caught_once_it_stops_working() {
        let t0 = Instant::now();
        let mut j = HangJudge::new(TIMEOUT);
        j.beat(7, t0, probe(0));
        // Half a core while silent: working, its beats stuck behind a saturated DDS stack.
        assert!(matches!(j.silent(7, ms(t0, 3000), probe(1500)), Verdict::Working { cpu_share } if cpu_share == 0.5));
        assert!(j.is_spared(7));
        assert_eq!(j.next_deadline(), Some(ms(t0, 6000)));
        assert!(j.due(ms(t0, 5999)).is_empty());
        assert_eq!(j.due(ms(t0, 6000)), vec![7]);
        // Still busy over the next timeout: spared again.
        assert!(matches!(j.silent(7, ms(t0, 6000), probe(3000)), Verdict::Working { .. }));
        // Then idle over the one after, judged on that timeout alone.
        assert!(matches!(j.silent(7, ms(t0, 9000), probe(3010)), Verdict::Hung { .. }));
        assert!(!j.is_spared(7));
        assert_eq!(j.next_deadline(), None);
    }

    #[test]
    fn a_beat_clears_the_suspicion_and_an_ended_process_is_forgotten() {
        let t0 = Instant::now();
        let mut j = HangJudge::new(TIMEOUT);
        j.beat(7, t0, probe(0));
        j.silent(7, ms(t0, 3000), probe(2000));
        j.beat(7, ms(t0, 3500), probe(2300));
        assert!(!j.is_spared(7));
        assert_eq!(j.next_deadline(), None);
        j.silent(7, ms(t0, 6500), probe(4000));
        j.forget(7);
        assert!(!j.is_spared(7));
        assert_eq!(j.silent(7, ms(t0, 9500), probe(4000)), Verdict::Hung { cpu_share: None });
    }
}
