//! The time the link counts in: the wall clock, or the simulation's `/clock` when the system runs in simulated
//! time (`use_sim_time`), so that delays, jitter, bandwidth and outage windows are simulated seconds and a Mars
//! round trip at `--time-scale 20` takes a twentieth of its length in wall time.
//!
//! Link time is a [`Duration`] since the relay started. With the wall clock it is the wall time elapsed. With
//! `/clock` it is the simulated time elapsed, as the samples tell it: it advances by what each sample adds to the
//! one before and stands still between samples (the simulator publishes one per tick). Two things keep it from
//! stalling or running back:
//! - a sample earlier than the one before (a restarted simulator starts its clock again) moves nothing, and the
//!   samples after it count from it;
//! - while no sample comes for [`CLOCK_SILENT`] of wall time (before the simulator is up, or while it is being
//!   restarted), link time follows the wall clock, so what the link holds is still delivered; the samples that
//!   come back count from where it got to.
//!
//! Sans-IO: every reading takes the wall instant it is for; the `/clock` subscription lives in the relay node
//! ([`crate::relay`]) and feeds [`SimClock::observe`].

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long `/clock` may stay silent before link time follows the wall clock.
pub const CLOCK_SILENT: Duration = Duration::from_secs(1);

/// How long a driver sleeps at most, in simulated time, before it reads the clock again: between samples the link
/// cannot know how fast simulated time runs, so it looks again after this much wall time.
pub const SIM_POLL: Duration = Duration::from_millis(1);

/// Where the link's time comes from. Cheap to clone: every clone reads the same clock.
#[derive(Debug, Clone)]
pub enum LinkClock {
    /// Wall time since `epoch`.
    Wall { epoch: Instant },
    /// Simulated time from `/clock`.
    Sim(Arc<SimClock>),
}

impl LinkClock {
    /// The wall clock, counting from `epoch`.
    pub fn wall(epoch: Instant) -> Self {
        LinkClock::Wall { epoch }
    }

    /// A clock that follows `/clock` samples given to the returned [`SimClock`]; it counts from `start`.
    pub fn sim(start: Instant) -> (Self, Arc<SimClock>) {
        let sim = Arc::new(SimClock::new(start));
        (LinkClock::Sim(Arc::clone(&sim)), sim)
    }

    /// Link time at the wall instant `at` (for the simulated clock, `at` is taken as now or later than every
    /// sample seen).
    pub fn at(&self, at: Instant) -> Duration {
        match self {
            LinkClock::Wall { epoch } => at.saturating_duration_since(*epoch),
            LinkClock::Sim(sim) => sim.at(at),
        }
    }

    /// How long to sleep from `now` (wall) before link time may have reached `t`: exact for the wall clock; for
    /// the simulated clock at most [`SIM_POLL`], after which the caller reads the clock again.
    pub fn wait(&self, t: Duration, now: Instant) -> Duration {
        let left = t.saturating_sub(self.at(now));
        match self {
            LinkClock::Wall { .. } => left,
            LinkClock::Sim(_) => left.min(SIM_POLL),
        }
    }

    /// Whether link time is simulated time.
    pub fn is_sim(&self) -> bool {
        matches!(self, LinkClock::Sim(_))
    }
}

/// Link time fed by `/clock` samples.
#[derive(Debug)]
pub struct SimClock {
    state: Mutex<SimState>,
}

#[derive(Debug, Clone, Copy)]
struct SimState {
    /// Link time at `anchor`.
    link: Duration,
    /// The wall instant of the last sample (or of the start, before any).
    anchor: Instant,
    /// The last sample, in simulated time since the Unix epoch.
    last: Option<Duration>,
}

impl SimState {
    /// Link time at `at`: `link`, or, once no sample has come for [`CLOCK_SILENT`], the wall time since then too.
    fn at(&self, at: Instant) -> Duration {
        let silent = at.saturating_duration_since(self.anchor);
        self.link + silent.saturating_sub(CLOCK_SILENT)
    }
}

impl SimClock {
    fn new(start: Instant) -> Self {
        SimClock { state: Mutex::new(SimState { link: Duration::ZERO, anchor: start, last: None }) }
    }

    /// Link time at the wall instant `at`.
    pub fn at(&self, at: Instant) -> Duration {
        self.state.lock().map(|s| s.at(at)).unwrap_or_default()
    }

    /// A `/clock` sample (`sim`, simulated time since the Unix epoch) received at the wall instant `at`.
    pub fn observe(&self, sim: Duration, at: Instant) {
        let Ok(mut s) = self.state.lock() else { return };
        let silent = at.saturating_duration_since(s.anchor) > CLOCK_SILENT;
        let link = match s.last {
            // The ordinary case: what the simulation advanced since the last sample.
            Some(last) if !silent && sim >= last => s.link + (sim - last),
            // The first sample, a simulator restarted (its clock begins again), or samples back after a silence
            // the wall clock covered: nothing to add, count from here.
            _ => s.at(at),
        };
        *s = SimState { link, anchor: at, last: Some(sim) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn the_wall_clock_counts_from_its_epoch_and_waits_exactly() {
        let t0 = Instant::now();
        let c = LinkClock::wall(t0);
        assert_eq!(c.at(t0 + ms(250)), ms(250));
        assert_eq!(c.wait(ms(1000), t0 + ms(250)), ms(750));
        assert_eq!(c.wait(ms(100), t0 + ms(250)), Duration::ZERO);
        assert!(!c.is_sim());
    }

    #[test]
    fn simulated_time_advances_by_what_each_sample_adds() {
        let t0 = Instant::now();
        let (c, sim) = LinkClock::sim(t0);
        let epoch_s = Duration::from_secs(1_800_000_000);
        // The first sample starts the count; at 20x, 50 ms of wall time are 1 s of simulated time.
        sim.observe(epoch_s, t0 + ms(10));
        assert_eq!(c.at(t0 + ms(10)), Duration::ZERO);
        for k in 1..=20u64 {
            sim.observe(epoch_s + ms(50 * k), t0 + ms(10) + Duration::from_micros(2500 * k));
        }
        assert_eq!(c.at(t0 + ms(60)), ms(1000));
        // Between samples it stands still, and a driver looks again after SIM_POLL at most.
        assert_eq!(c.at(t0 + ms(300)), ms(1000));
        assert_eq!(c.wait(ms(30_000), t0 + ms(60)), SIM_POLL);
        assert_eq!(c.wait(ms(900), t0 + ms(60)), Duration::ZERO);
        assert!(c.is_sim());
    }

    #[test]
    fn a_restarted_simulator_neither_turns_time_back_nor_stalls_it() {
        let t0 = Instant::now();
        let (c, sim) = LinkClock::sim(t0);
        let s = Duration::from_secs(1_800_000_000);
        sim.observe(s, t0);
        sim.observe(s + Duration::from_secs(100), t0 + ms(500));
        assert_eq!(c.at(t0 + ms(500)), Duration::from_secs(100));
        // The new simulator's clock starts far behind the old one's: link time stays, then counts on from it.
        sim.observe(s + Duration::from_secs(5), t0 + ms(600));
        assert_eq!(c.at(t0 + ms(600)), Duration::from_secs(100));
        sim.observe(s + Duration::from_secs(7), t0 + ms(700));
        assert_eq!(c.at(t0 + ms(700)), Duration::from_secs(102));
    }

    #[test]
    fn while_clock_is_silent_link_time_follows_the_wall() {
        let t0 = Instant::now();
        let (c, sim) = LinkClock::sim(t0);
        // Before any sample: still for CLOCK_SILENT, then wall time.
        assert_eq!(c.at(t0 + ms(900)), Duration::ZERO);
        assert_eq!(c.at(t0 + CLOCK_SILENT + ms(300)), ms(300));
        let s = Duration::from_secs(1_800_000_000);
        // The first sample then counts from where the wall clock got to.
        sim.observe(s, t0 + CLOCK_SILENT + ms(300));
        assert_eq!(c.at(t0 + CLOCK_SILENT + ms(300)), ms(300));
        sim.observe(s + ms(40), t0 + CLOCK_SILENT + ms(302));
        assert_eq!(c.at(t0 + CLOCK_SILENT + ms(302)), ms(340));
        // A simulator that stops: time stands for CLOCK_SILENT, then goes on at the wall's pace, and the next
        // sample adds nothing the wall clock already counted.
        let stopped = t0 + CLOCK_SILENT + ms(302);
        assert_eq!(c.at(stopped + CLOCK_SILENT + ms(500)), ms(840));
        sim.observe(s + Duration::from_secs(60), stopped + CLOCK_SILENT + ms(500));
        assert_eq!(c.at(stopped + CLOCK_SILENT + ms(500)), ms(840));
        sim.observe(s + Duration::from_secs(61), stopped + CLOCK_SILENT + ms(550));
        assert_eq!(c.at(stopped + CLOCK_SILENT + ms(550)), ms(1840));
    }
}
