//! When the relay's writer of one topic prepares a second writer, switches to it and drops the first, so that a
//! reader that died without leaving costs the live readers of the topic nothing.
//!
//! RustDDS keeps a reliable writer's samples until every matched reliable reader has acknowledged them, at most a
//! send window of 8192; a reader killed without leaving the graph (SIGKILL, a crash) stays matched until its
//! participant's lease ends (50 s for RustDDS, 20 s for Fast DDS) and acknowledges nothing, so the window fills and
//! every write is refused, for every reader. A new writer starts with an empty window, but the live readers take
//! its samples only once they have discovered it, so it has to exist before it is needed. Sans-IO: the writer
//! ([`crate::writer`]) reports what happened and when; this model says what to do.
//!
//! Rules:
//! 1. An acknowledgement probe runs on the active writer: started by a write, it ends once every matched reliable
//!    reader has acknowledged everything written up to its start. The next write starts the next probe.
//! 2. A probe still running after `dead_reader_timeout` means some reader has acknowledged nothing for that long: a
//!    standby writer is created at once, so that the live readers have discovered it long before the window is
//!    full (8192 samples are 8 s at 1 kHz, and a live reader acknowledges within milliseconds). A reader that is
//!    only slow costs an idle writer, nothing else.
//! 3. A probe that ends while there is a standby means every reader acknowledges again (the dead reader's lease
//!    ended, or a slow one caught up): the standby is dropped.
//! 4. A refused write (the window is full) switches to the standby, or to a fresh writer if there is none, and the
//!    refused sample goes there: with a standby the live readers lose nothing; with a fresh writer they miss what
//!    it writes before they have discovered it. The new writer's probe starts with its first write.
//! 5. The writer switched away from is kept for `retire_after`, so that what it still holds reaches the live
//!    readers (samples not sent yet, repairs), then dropped: a dead reader holds at most one window per writer.
//! 6. When a writer cannot be created, none is asked for again before `dead_reader_timeout` has passed; refused
//!    samples are dropped meanwhile.

use std::time::Duration;

/// How long the writer switched away from is kept (rule 5).
pub const RETIRE_AFTER: Duration = Duration::from_secs(2);

/// Something the writer has to do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Start an acknowledgement probe on the active writer (rule 1).
    StartProbe,
    /// Create a standby writer (rule 2).
    CreateStandby,
    /// Drop the standby writer (rule 3).
    DropStandby,
    /// Drop the writer switched away from (rule 5).
    DropRetired,
}

/// Where a sample the active writer refused goes (rule 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switch {
    /// To the standby, which becomes the active writer.
    ToStandby,
    /// To a writer created now, which becomes the active writer.
    ToFresh,
    /// Nowhere: a writer could not be created a moment ago (rule 6).
    Drop,
}

/// The state of one topic's writers.
#[derive(Debug, Clone)]
pub struct Handover {
    dead_reader_timeout: Duration,
    retire_after: Duration,
    /// When the running probe started.
    probe_since: Option<Duration>,
    standby: bool,
    retired_since: Option<Duration>,
    /// No writer is asked for before this (rule 6).
    quiet_until: Option<Duration>,
}

impl Handover {
    /// A topic with one active writer and nothing else; times are on the caller's monotonic clock.
    pub fn new(dead_reader_timeout: Duration, retire_after: Duration) -> Self {
        Self {
            dead_reader_timeout,
            retire_after,
            probe_since: None,
            standby: false,
            retired_since: None,
            quiet_until: None,
        }
    }

    /// The active writer took a sample at `now`.
    pub fn written(&mut self, now: Duration) -> Option<Action> {
        if self.probe_since.is_some() {
            return None;
        }
        self.probe_since = Some(now);
        Some(Action::StartProbe)
    }

    /// The running probe ended: every reader has acknowledged what it waited for.
    pub fn acknowledged(&mut self) -> Option<Action> {
        self.probe_since = None;
        if !self.standby {
            return None;
        }
        self.standby = false;
        Some(Action::DropStandby)
    }

    /// The next thing due at `now`, if any; call until it answers `None`.
    pub fn due(&mut self, now: Duration) -> Option<Action> {
        if self.retired_since.is_some_and(|t| now >= t + self.retire_after) {
            self.retired_since = None;
            return Some(Action::DropRetired);
        }
        let unacknowledged = self.probe_since.is_some_and(|t| now >= t + self.dead_reader_timeout);
        if unacknowledged && !self.standby && !self.quiet(now) {
            self.standby = true;
            return Some(Action::CreateStandby);
        }
        None
    }

    /// The active writer refused a sample at `now` (its window is full). The caller then reports
    /// [`Handover::switched`] or [`Handover::create_failed`].
    pub fn refused(&mut self, now: Duration) -> Switch {
        if self.standby {
            Switch::ToStandby
        } else if self.quiet(now) {
            Switch::Drop
        } else {
            Switch::ToFresh
        }
    }

    /// The caller switched writers at `now`: the old one retires, the new one has no probe yet (an older retired
    /// writer, if the caller still had one, goes now).
    pub fn switched(&mut self, now: Duration) {
        self.standby = false;
        self.probe_since = None;
        self.retired_since = Some(now);
    }

    /// The writer asked for (a standby or a fresh one) could not be created at `now`.
    pub fn create_failed(&mut self, now: Duration) {
        self.standby = false;
        self.quiet_until = Some(now + self.dead_reader_timeout);
    }

    /// Whether a standby writer exists.
    pub fn has_standby(&self) -> bool {
        self.standby
    }

    fn quiet(&self, now: Duration) -> bool {
        self.quiet_until.is_some_and(|t| now < t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMEOUT: Duration = Duration::from_millis(500);

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    fn handover() -> Handover {
        Handover::new(TIMEOUT, RETIRE_AFTER)
    }

    fn drain(h: &mut Handover, now: Duration) -> Vec<Action> {
        std::iter::from_fn(|| h.due(now)).collect()
    }

    #[test]
    fn readers_that_acknowledge_cost_nothing_but_probes() {
        let mut h = handover();
        for i in 0..10_000 {
            let now = ms(i);
            assert_eq!(drain(&mut h, now), []);
            // Every write starts a probe once the one before has ended (rule 1).
            assert_eq!(h.written(now), (i % 3 == 0).then_some(Action::StartProbe));
            if i % 3 == 2 {
                assert_eq!(h.acknowledged(), None);
            }
        }
        assert!(!h.has_standby());
    }

    #[test]
    fn a_reader_silent_for_the_timeout_gets_a_standby_ready_before_the_window_is_full() {
        let mut h = handover();
        assert_eq!(h.written(ms(0)), Some(Action::StartProbe));
        for t in 1..500 {
            assert_eq!(h.written(ms(t)), None);
            assert_eq!(drain(&mut h, ms(t)), []);
        }
        // Rule 2: once, at the timeout.
        assert_eq!(drain(&mut h, ms(500)), [Action::CreateStandby]);
        assert_eq!(drain(&mut h, ms(600)), []);
        assert!(h.has_standby());
        // Rule 4: the full window switches to it; the new writer is probed from its first write.
        assert_eq!(h.refused(ms(8192)), Switch::ToStandby);
        h.switched(ms(8192));
        assert!(!h.has_standby());
        assert_eq!(h.written(ms(8192)), Some(Action::StartProbe));
        // Rule 5: the old writer goes after RETIRE_AFTER; the dead reader is matched to the new one too, and
        // rule 2 prepares the next standby at the timeout.
        assert_eq!(drain(&mut h, ms(8192 + 499)), []);
        assert_eq!(drain(&mut h, ms(8192 + 500)), [Action::CreateStandby]);
        assert_eq!(drain(&mut h, ms(8192 + 1999)), []);
        assert_eq!(drain(&mut h, ms(8192 + 2000)), [Action::DropRetired]);
        assert_eq!(drain(&mut h, ms(20_000)), []);
    }

    #[test]
    fn the_standby_goes_once_every_reader_acknowledges_again() {
        let mut h = handover();
        h.written(ms(0));
        assert_eq!(drain(&mut h, ms(700)), [Action::CreateStandby]);
        // Rule 3: the lease of the dead reader ended, or a slow one caught up.
        assert_eq!(h.acknowledged(), Some(Action::DropStandby));
        assert!(!h.has_standby());
        assert_eq!(h.written(ms(800)), Some(Action::StartProbe));
        assert_eq!(h.acknowledged(), None);
    }

    #[test]
    fn a_window_full_before_the_timeout_switches_to_a_fresh_writer() {
        let mut h = handover();
        h.written(ms(0));
        assert_eq!(h.refused(ms(100)), Switch::ToFresh);
        h.switched(ms(100));
        assert_eq!(h.written(ms(100)), Some(Action::StartProbe));
        assert_eq!(drain(&mut h, ms(600)), [Action::CreateStandby]);
    }

    #[test]
    fn a_writer_that_cannot_be_created_is_not_asked_for_again_before_the_timeout() {
        let mut h = handover();
        h.written(ms(0));
        assert_eq!(drain(&mut h, ms(500)), [Action::CreateStandby]);
        h.create_failed(ms(500));
        assert!(!h.has_standby());
        // Rule 6: neither a standby nor a fresh writer for a timeout; refused samples are dropped.
        assert_eq!(drain(&mut h, ms(999)), []);
        assert_eq!(h.refused(ms(999)), Switch::Drop);
        assert_eq!(drain(&mut h, ms(1000)), [Action::CreateStandby]);
        h.create_failed(ms(1000));
        assert_eq!(h.refused(ms(1500)), Switch::ToFresh);
    }

    #[test]
    fn a_second_switch_before_the_first_writer_retired_restarts_the_retirement() {
        let mut h = handover();
        h.written(ms(0));
        h.refused(ms(100));
        h.switched(ms(100));
        h.written(ms(100));
        h.refused(ms(1100));
        h.switched(ms(1100));
        assert_eq!(drain(&mut h, ms(2100)), []);
        assert_eq!(drain(&mut h, ms(3100)), [Action::DropRetired]);
    }
}
