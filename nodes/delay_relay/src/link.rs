//! Sans-IO model of one direction of the space link: delay, jitter, loss, bandwidth and outages.
//!
//! Time is a [`Duration`] since the relay's epoch, passed in by the caller; the model never reads a
//! clock and never sleeps, so every release time it computes can be checked exactly in a test.
//!
//! What happens to a message submitted at `now` (all decided at submit time, so a later parameter
//! change applies only to messages sent after it):
//! 1. loss: dropped with probability `loss` (seeded RNG);
//! 2. transmission starts when the transmitter is free (bandwidth queue) and the link is up: a
//!    message submitted during an outage, or whose serialisation would overlap one, waits until
//!    the outage ends (store and forward: outages delay, they never lose);
//! 3. serialisation takes `len / bandwidth_bps`;
//! 4. propagation takes `delay_s` plus a uniform jitter in `[-jitter_s, +jitter_s]` (never below 0);
//! 5. the release time is raised to the topic's previous release time, so neither jitter nor a
//!    shorter delay set mid-stream ever reorders a topic.

use std::collections::{BinaryHeap, HashMap};
use std::time::Duration;

use rand::rngs::StdRng;
use rand::{Rng, RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::store::{Loc, Store, StoreConfig, StoreError};

/// At most this many outage windows are skipped for one message; beyond it the link is taken
/// to be down for good (overlapping periodic windows can cover every instant).
const MAX_OUTAGE_SKIPS: usize = 10_000;

/// A topic, as a small id the caller maps to a name (the model needs only equality).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicId(pub u32);

/// One scheduled loss of signal: `[start_s, start_s + duration_s)` seconds since the relay's
/// epoch, repeated every `period_s` when that is set (planet rotation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageWindow {
    pub start_s: f64,
    pub duration_s: f64,
    #[serde(default)]
    pub period_s: Option<f64>,
}

/// The settings of one direction of the link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkParams {
    /// One-way propagation delay.
    pub delay_s: f64,
    /// Half-width of the uniform jitter added to the delay.
    pub jitter_s: f64,
    /// Probability that a message is lost, 0..=1.
    pub loss: f64,
    /// Bytes per second the link can carry; 0 means unlimited.
    pub bandwidth_bps: u64,
    /// Scheduled outages.
    pub outages: Vec<OutageWindow>,
}

impl Default for LinkParams {
    fn default() -> Self {
        Self { delay_s: 0.0, jitter_s: 0.0, loss: 0.0, bandwidth_bps: 0, outages: Vec::new() }
    }
}

/// A link parameter that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{name} must be a finite number >= 0, got {value}")]
    NotNonNegative { name: &'static str, value: f64 },
    #[error("loss must be within 0..=1, got {value}")]
    LossOutOfRange { value: f64 },
    #[error("outage window {index}: duration_s must be > 0 and finite, got {duration_s}")]
    BadOutageDuration { index: usize, duration_s: f64 },
    #[error("outage window {index}: period_s {period_s} must be longer than duration_s {duration_s}")]
    BadOutagePeriod { index: usize, period_s: f64, duration_s: f64 },
}

fn non_negative(name: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::NotNonNegative { name, value })
    }
}

impl LinkParams {
    /// Checks every field; the model only ever holds validated parameters.
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative("delay_s", self.delay_s)?;
        non_negative("jitter_s", self.jitter_s)?;
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(ParamError::LossOutOfRange { value: self.loss });
        }
        for (index, w) in self.outages.iter().enumerate() {
            non_negative("outage start_s", w.start_s)?;
            if !(w.duration_s.is_finite() && w.duration_s > 0.0) {
                return Err(ParamError::BadOutageDuration { index, duration_s: w.duration_s });
            }
            if let Some(period_s) = w.period_s {
                if !(period_s.is_finite() && period_s > w.duration_s) {
                    return Err(ParamError::BadOutagePeriod { index, period_s, duration_s: w.duration_s });
                }
            }
        }
        Ok(())
    }

    /// Whether the link is down at `t`.
    pub fn in_outage(&self, t: Duration) -> bool {
        self.first_outage_overlapping(t, t + Duration::from_nanos(1)).is_some()
    }

    /// The end of the earliest-starting outage occurrence that overlaps `[a, b)`.
    fn first_outage_overlapping(&self, a: Duration, b: Duration) -> Option<Duration> {
        let mut best: Option<(Duration, Duration)> = None;
        let (a_s, b_s) = (a.as_secs_f64(), b.as_secs_f64());
        for w in &self.outages {
            let occurrence = |n: f64| {
                let start = w.start_s + n * w.period_s.unwrap_or(0.0);
                (start, start + w.duration_s)
            };
            let candidates: Vec<(f64, f64)> = match w.period_s {
                None => vec![occurrence(0.0)],
                Some(p) => {
                    // Occurrences that may overlap [a, b): from the one in progress at `a` on.
                    let first = ((a_s - w.start_s - w.duration_s) / p).ceil().max(0.0);
                    let mut v = Vec::new();
                    let mut n = first;
                    loop {
                        let (s, e) = occurrence(n);
                        if s >= b_s || v.len() > 1_000 {
                            break;
                        }
                        v.push((s, e));
                        n += 1.0;
                    }
                    v
                }
            };
            for (s, e) in candidates {
                if s < b_s && e > a_s {
                    let (s, e) = (Duration::from_secs_f64(s), Duration::from_secs_f64(e));
                    if best.is_none_or(|(bs, _)| s < bs) {
                        best = Some((s, e));
                    }
                }
            }
        }
        best.map(|(_, e)| e)
    }
}

/// Why a message will never be released.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// The configured loss probability dropped it.
    Loss,
    /// The store's byte or message bound was reached.
    Overflow,
    /// Outage windows cover every instant from now on.
    NeverUp,
    /// The spill file could not be written.
    SpillFailed,
}

/// The fate of a submitted message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Submitted {
    /// It will be released at this time.
    Scheduled { release_at: Duration },
    Dropped(DropReason),
}

/// A message whose release time has come.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Delivery {
    pub topic: TopicId,
    pub submitted_at: Duration,
    pub release_at: Duration,
    pub bytes: Vec<u8>,
}

/// Counters of one direction, for `/link_state` and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub submitted: u64,
    pub delivered: u64,
    pub lost: u64,
    pub overflow_dropped: u64,
    pub never_up_dropped: u64,
    pub spill_failures: u64,
    pub read_failures: u64,
    pub held_messages: u64,
    pub held_bytes: u64,
    pub memory_payload_bytes: u64,
    pub spilled_bytes: u64,
}

#[derive(Debug)]
struct Held {
    release_at: Duration,
    seq: u64,
    topic: TopicId,
    submitted_at: Duration,
    loc: Loc,
}

impl PartialEq for Held {
    fn eq(&self, other: &Self) -> bool {
        (self.release_at, self.seq) == (other.release_at, other.seq)
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Held {
    // Reversed, so the std max-heap pops the earliest release first; ties go in submit order.
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (other.release_at, other.seq).cmp(&(self.release_at, self.seq))
    }
}

/// One direction of the link.
#[derive(Debug)]
pub struct Link<R: RngCore = StdRng> {
    params: LinkParams,
    rng: R,
    store: Store,
    heap: BinaryHeap<Held>,
    last_release: HashMap<TopicId, Duration>,
    tx_free_at: Duration,
    seq: u64,
    stats: LinkStats,
}

impl Link<StdRng> {
    /// A link with a seeded RNG: the same seed and inputs give the same losses and jitter.
    pub fn new(params: LinkParams, store: StoreConfig, seed: u64) -> Result<Self, LinkError> {
        Self::with_rng(params, store, StdRng::seed_from_u64(seed))
    }
}

/// A link that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("bad link parameters: {source}")]
    Params {
        #[from]
        source: ParamError,
    },
    #[error("payload store: {source}")]
    Store {
        #[from]
        source: StoreError,
    },
}

impl<R: RngCore> Link<R> {
    /// A link drawing losses and jitter from `rng` (tests inject their own).
    pub fn with_rng(params: LinkParams, store: StoreConfig, rng: R) -> Result<Self, LinkError> {
        params.validate()?;
        Ok(Self {
            params,
            rng,
            store: Store::new(store)?,
            heap: BinaryHeap::new(),
            last_release: HashMap::new(),
            tx_free_at: Duration::ZERO,
            seq: 0,
            stats: LinkStats::default(),
        })
    }

    pub fn params(&self) -> &LinkParams {
        &self.params
    }

    /// New settings for messages submitted from now on; held messages keep their release times.
    pub fn set_params(&mut self, params: LinkParams) -> Result<(), ParamError> {
        params.validate()?;
        self.params = params;
        Ok(())
    }

    pub fn stats(&self) -> LinkStats {
        let s = self.store.usage();
        LinkStats {
            held_messages: self.heap.len() as u64,
            held_bytes: s.memory_bytes + s.spilled_bytes,
            memory_payload_bytes: s.memory_bytes,
            spilled_bytes: s.spilled_bytes,
            ..self.stats
        }
    }

    /// Bytes of RAM the held messages cost: payloads kept in memory plus the index.
    pub fn memory_bytes(&self) -> u64 {
        self.store.usage().memory_bytes + (self.heap.capacity() * std::mem::size_of::<Held>()) as u64
    }

    /// The earliest release time of a held message.
    pub fn next_deadline(&self) -> Option<Duration> {
        self.heap.peek().map(|h| h.release_at)
    }

    /// Accepts a message at `now` and says when it will be released, or why never.
    pub fn submit(&mut self, now: Duration, topic: TopicId, bytes: &[u8]) -> Submitted {
        self.stats.submitted += 1;
        if self.params.loss > 0.0 && self.rng.random::<f64>() < self.params.loss {
            self.stats.lost += 1;
            return Submitted::Dropped(DropReason::Loss);
        }
        let Some(release_at) = self.release_time(now, topic, bytes.len()) else {
            self.stats.never_up_dropped += 1;
            return Submitted::Dropped(DropReason::NeverUp);
        };
        let loc = match self.store.put(bytes) {
            Ok(Some(loc)) => loc,
            Ok(None) => {
                self.stats.overflow_dropped += 1;
                return Submitted::Dropped(DropReason::Overflow);
            }
            Err(_) => {
                self.stats.spill_failures += 1;
                return Submitted::Dropped(DropReason::SpillFailed);
            }
        };
        // Only a message that is really held moves the transmitter and the topic's order.
        self.commit_schedule(topic, bytes.len(), release_at);
        self.seq += 1;
        self.heap.push(Held { release_at: release_at.release, seq: self.seq, topic, submitted_at: now, loc });
        Submitted::Scheduled { release_at: release_at.release }
    }

    /// Takes every message whose release time is at or before `now`, in release order.
    pub fn poll_due(&mut self, now: Duration) -> Vec<Delivery> {
        let mut out = Vec::new();
        while self.heap.peek().is_some_and(|h| h.release_at <= now) {
            let Some(h) = self.heap.pop() else { break };
            match self.store.take(h.loc) {
                Ok(bytes) => {
                    self.stats.delivered += 1;
                    out.push(Delivery { topic: h.topic, submitted_at: h.submitted_at, release_at: h.release_at, bytes });
                }
                Err(_) => self.stats.read_failures += 1,
            }
        }
        out
    }

    fn release_time(&mut self, now: Duration, topic: TopicId, len: usize) -> Option<Schedule> {
        let serialise = if self.params.bandwidth_bps == 0 {
            Duration::ZERO
        } else {
            Duration::from_secs_f64(len as f64 / self.params.bandwidth_bps as f64)
        };
        let mut tx_start = now.max(self.tx_free_at);
        let mut skips = 0;
        // The serialisation of a zero-length message still needs the link up at its start.
        let probe = serialise.max(Duration::from_nanos(1));
        while let Some(end) = self.params.first_outage_overlapping(tx_start, tx_start + probe) {
            tx_start = end;
            skips += 1;
            if skips > MAX_OUTAGE_SKIPS {
                return None;
            }
        }
        let tx_end = tx_start + serialise;
        let mut latency_s = self.params.delay_s;
        if self.params.jitter_s > 0.0 {
            latency_s += self.rng.random_range(-self.params.jitter_s..=self.params.jitter_s);
        }
        let computed = tx_end + Duration::from_secs_f64(latency_s.max(0.0));
        let release = self.last_release.get(&topic).map_or(computed, |&prev| computed.max(prev));
        Some(Schedule { tx_end, release })
    }

    fn commit_schedule(&mut self, topic: TopicId, _len: usize, s: Schedule) {
        self.tx_free_at = s.tx_end;
        self.last_release.insert(topic, s.release);
    }
}

#[derive(Debug, Clone, Copy)]
struct Schedule {
    tx_end: Duration,
    release: Duration,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    fn link(params: LinkParams) -> Link {
        Link::new(params, StoreConfig::memory_only(1 << 20, 100_000), 7).expect("valid link")
    }

    const T: TopicId = TopicId(1);

    #[test]
    fn releases_exactly_after_the_delay() {
        let mut l = link(LinkParams { delay_s: 2.0, ..Default::default() });
        assert_eq!(l.submit(ms(100), T, b"a"), Submitted::Scheduled { release_at: ms(2100) });
        assert_eq!(l.submit(ms(150), T, b"b"), Submitted::Scheduled { release_at: ms(2150) });
        assert_eq!(l.next_deadline(), Some(ms(2100)));
        assert!(l.poll_due(ms(2099)).is_empty());
        let due = l.poll_due(ms(2100));
        assert_eq!(due.len(), 1);
        assert_eq!((due[0].bytes.as_slice(), due[0].release_at, due[0].submitted_at), (&b"a"[..], ms(2100), ms(100)));
        assert_eq!(l.next_deadline(), Some(ms(2150)));
        assert_eq!(l.poll_due(ms(5000))[0].bytes, b"b");
        assert_eq!(l.next_deadline(), None);
    }

    #[test]
    fn twenty_minute_delay_is_exact() {
        let mut l = link(LinkParams { delay_s: 1200.0, ..Default::default() });
        assert_eq!(l.submit(ms(5), T, b"x"), Submitted::Scheduled { release_at: ms(1_200_005) });
        assert!(l.poll_due(ms(1_200_004)).is_empty());
        assert_eq!(l.poll_due(ms(1_200_005)).len(), 1);
    }

    #[test]
    fn bandwidth_queues_serialisation() {
        // 1000 B/s: a 500 B message takes 0.5 s on the wire; the next waits for the transmitter.
        let mut l = link(LinkParams { delay_s: 1.0, bandwidth_bps: 1000, ..Default::default() });
        let big = vec![0u8; 500];
        assert_eq!(l.submit(ms(0), T, &big), Submitted::Scheduled { release_at: ms(1500) });
        assert_eq!(l.submit(ms(0), TopicId(2), &big), Submitted::Scheduled { release_at: ms(2000) });
        assert_eq!(l.submit(ms(3000), T, &big), Submitted::Scheduled { release_at: ms(4500) });
    }

    #[test]
    fn jitter_never_reorders_a_topic_and_stays_within_bounds() {
        let mut l = link(LinkParams { delay_s: 1.0, jitter_s: 0.5, ..Default::default() });
        let mut prev = Duration::ZERO;
        for i in 0..2000u64 {
            let now = ms(i);
            let Submitted::Scheduled { release_at } = l.submit(now, T, &i.to_le_bytes()) else {
                panic!("no loss configured")
            };
            assert!(release_at >= prev, "reordered at {i}");
            assert!(release_at >= now + ms(500), "released before delay - jitter at {i}");
            prev = release_at;
        }
        let due = l.poll_due(ms(10_000));
        let order: Vec<u64> = due.iter().map(|d| u64::from_le_bytes(d.bytes.as_slice().try_into().expect("8 bytes"))).collect();
        assert_eq!(order, (0..2000).collect::<Vec<_>>());
        // Jitter really moved release times (not all equal to submit + delay).
        assert!(due.iter().any(|d| d.release_at != d.submitted_at + ms(1000)));
    }

    #[test]
    fn jitter_is_independent_across_topics() {
        // Two topics may overtake each other: order is promised within a topic only.
        let mut l = link(LinkParams { delay_s: 1.0, jitter_s: 0.5, ..Default::default() });
        let mut crossed = false;
        for i in 0..200u64 {
            let a = l.submit(ms(i * 2), TopicId(1), b"a");
            let b = l.submit(ms(i * 2 + 1), TopicId(2), b"b");
            if let (Submitted::Scheduled { release_at: ra }, Submitted::Scheduled { release_at: rb }) = (a, b) {
                crossed |= rb < ra;
            }
        }
        assert!(crossed);
    }

    #[test]
    fn loss_rate_matches_probability() {
        let mut l = link(LinkParams { loss: 0.2, ..Default::default() });
        let n = 20_000;
        let lost = (0..n).filter(|&i| l.submit(ms(i), T, b"m") == Submitted::Dropped(DropReason::Loss)).count();
        // Binomial(20000, 0.2): sd = 56.6; 5 sd either side.
        assert!((3717..=4283).contains(&lost), "lost {lost} of {n}");
        assert_eq!(l.stats().lost as usize, lost);
        assert_eq!(l.poll_due(ms(n + 1)).len(), n as usize - lost);
    }

    #[test]
    fn same_seed_same_losses() {
        let run = || {
            let mut l = link(LinkParams { loss: 0.5, jitter_s: 0.1, delay_s: 1.0, ..Default::default() });
            (0..100).map(|i| l.submit(ms(i), T, b"m")).collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    /// An RNG whose every draw is zero.
    #[derive(Debug)]
    struct ZeroRng;
    impl RngCore for ZeroRng {
        fn next_u32(&mut self) -> u32 {
            0
        }
        fn next_u64(&mut self) -> u64 {
            0
        }
        fn fill_bytes(&mut self, dst: &mut [u8]) {
            dst.fill(0);
        }
    }

    #[test]
    fn injected_rng_decides_loss() {
        // An RNG that always yields zero makes every draw "< loss".
        let mut l = Link::with_rng(
            LinkParams { loss: 0.01, ..Default::default() },
            StoreConfig::memory_only(1 << 20, 100),
            ZeroRng,
        )
        .expect("valid link");
        assert_eq!(l.submit(ms(0), T, b"m"), Submitted::Dropped(DropReason::Loss));
    }

    #[test]
    fn outage_holds_then_releases_everything_in_order() {
        let outage = OutageWindow { start_s: 1.0, duration_s: 5.0, period_s: None };
        let mut l = link(LinkParams { delay_s: 2.0, outages: vec![outage], ..Default::default() });
        // Before the outage: normal. During: transmitted at its end (6 s), in order.
        assert_eq!(l.submit(ms(500), T, b"0"), Submitted::Scheduled { release_at: ms(2500) });
        for i in 1..=4u8 {
            assert_eq!(l.submit(ms(1000 * u64::from(i)), T, &[i]), Submitted::Scheduled { release_at: ms(8000) });
        }
        assert_eq!(l.submit(ms(6500), T, b"5"), Submitted::Scheduled { release_at: ms(8500) });
        assert_eq!(l.poll_due(ms(7999)).len(), 1);
        let held: Vec<u8> = l.poll_due(ms(8000)).iter().map(|d| d.bytes[0]).collect();
        assert_eq!(held, vec![1, 2, 3, 4]);
        assert_eq!(l.poll_due(ms(8500)).len(), 1);
        assert_eq!(l.stats().delivered, 6);
    }

    #[test]
    fn periodic_outages_repeat() {
        let w = OutageWindow { start_s: 10.0, duration_s: 2.0, period_s: Some(60.0) };
        let p = LinkParams { outages: vec![w], ..Default::default() };
        assert!(!p.in_outage(ms(9_999)));
        assert!(p.in_outage(ms(10_000)));
        assert!(p.in_outage(ms(71_500)));
        assert!(!p.in_outage(ms(72_000)));
        assert!(p.in_outage(ms(6_010_000)));
        let mut l = link(p);
        assert_eq!(l.submit(ms(130_500), T, b"x"), Submitted::Scheduled { release_at: ms(132_000) });
    }

    #[test]
    fn serialisation_does_not_overlap_an_outage() {
        // 1 kB at 1000 B/s takes 1 s; an outage at 0.5 s pushes the whole transmission after it.
        let w = OutageWindow { start_s: 0.5, duration_s: 1.0, period_s: None };
        let mut l = link(LinkParams { bandwidth_bps: 1000, outages: vec![w], ..Default::default() });
        assert_eq!(l.submit(ms(0), T, &[0; 1000]), Submitted::Scheduled { release_at: ms(2500) });
    }

    #[test]
    fn parameter_change_applies_to_later_messages_without_reordering() {
        let mut l = link(LinkParams { delay_s: 10.0, ..Default::default() });
        assert_eq!(l.submit(ms(0), T, b"a"), Submitted::Scheduled { release_at: ms(10_000) });
        l.set_params(LinkParams { delay_s: 1.0, ..Default::default() }).expect("valid");
        // Sent after the change: 1 s delay, but not before "a" on the same topic.
        assert_eq!(l.submit(ms(100), T, b"b"), Submitted::Scheduled { release_at: ms(10_000) });
        // Another topic is not held back by "a".
        assert_eq!(l.submit(ms(100), TopicId(2), b"c"), Submitted::Scheduled { release_at: ms(1100) });
        assert_eq!(l.submit(ms(20_000), T, b"d"), Submitted::Scheduled { release_at: ms(21_000) });
        let order: Vec<_> = l.poll_due(ms(30_000)).into_iter().map(|d| d.bytes).collect();
        assert_eq!(order, vec![b"c".to_vec(), b"a".to_vec(), b"b".to_vec(), b"d".to_vec()]);
        // A longer delay set mid-stream holds later messages longer; held ones keep their times.
        assert_eq!(l.submit(ms(30_000), T, b"e"), Submitted::Scheduled { release_at: ms(31_000) });
        l.set_params(LinkParams { delay_s: 5.0, ..Default::default() }).expect("valid");
        assert_eq!(l.submit(ms(30_001), T, b"f"), Submitted::Scheduled { release_at: ms(35_001) });
        assert_eq!(l.next_deadline(), Some(ms(31_000)));
    }

    #[test]
    fn bad_parameters_are_refused_and_old_ones_kept() {
        let mut l = link(LinkParams { delay_s: 1.0, ..Default::default() });
        assert!(matches!(l.set_params(LinkParams { loss: 1.5, ..Default::default() }), Err(ParamError::LossOutOfRange { .. })));
        assert!(l.set_params(LinkParams { delay_s: -1.0, ..Default::default() }).is_err());
        assert!(l.set_params(LinkParams { jitter_s: f64::NAN, ..Default::default() }).is_err());
        let w = OutageWindow { start_s: 0.0, duration_s: 5.0, period_s: Some(5.0) };
        assert!(matches!(
            l.set_params(LinkParams { outages: vec![w], ..Default::default() }),
            Err(ParamError::BadOutagePeriod { .. })
        ));
        assert_eq!(l.params().delay_s, 1.0);
    }

    #[test]
    fn link_always_down_drops_instead_of_spinning() {
        // Two periodic windows that together cover every instant.
        let a = OutageWindow { start_s: 0.0, duration_s: 0.6, period_s: Some(1.0) };
        let b = OutageWindow { start_s: 0.5, duration_s: 0.6, period_s: Some(1.0) };
        let mut l = link(LinkParams { outages: vec![a, b], ..Default::default() });
        assert_eq!(l.submit(ms(0), T, b"x"), Submitted::Dropped(DropReason::NeverUp));
    }

    #[test]
    fn twenty_minute_delay_at_telemetry_rate_stays_within_the_memory_bound() {
        // 1 kHz x 1 kB for 30 s at a 20-minute delay: 30 MB in flight against 256 KiB of RAM and
        // 16 MiB of disk. RAM never passes its budget, what does not fit is dropped and counted,
        // and everything kept comes back byte for byte, in order, after the delay.
        let dir = tempfile::tempdir().expect("tempdir");
        let ram = 256 * 1024;
        let disk = 16 << 20;
        let store = StoreConfig {
            memory_bytes: ram,
            max_messages: 1_000_000,
            spill: Some(crate::store::SpillConfig { dir: Some(dir.path().to_path_buf()), max_bytes: disk, segment_bytes: 1 << 20 }),
        };
        let mut l = Link::new(LinkParams { delay_s: 1200.0, ..Default::default() }, store, 3).expect("link");
        let n = 30_000u64;
        let mut kept = Vec::new();
        for i in 0..n {
            let mut msg = vec![(i % 251) as u8; 1000];
            msg[..8].copy_from_slice(&i.to_le_bytes());
            if let Submitted::Scheduled { .. } = l.submit(ms(i), T, &msg) {
                kept.push(i);
            }
            let s = l.stats();
            assert!(s.memory_payload_bytes <= ram, "RAM payload {} > {ram}", s.memory_payload_bytes);
            assert!(s.spilled_bytes <= disk, "disk {} > {disk}", s.spilled_bytes);
        }
        let s = l.stats();
        let capacity = (ram / 1000 + disk / 1000) as usize;
        assert_eq!(kept.len(), capacity);
        assert_eq!(s.overflow_dropped, n - capacity as u64);
        // Nothing is due before the delay; then all of it, intact and in order.
        assert!(l.poll_due(ms(1_199_999)).is_empty());
        let out = l.poll_due(ms(1_200_000 + n));
        let got: Vec<u64> = out.iter().map(|d| u64::from_le_bytes(d.bytes[..8].try_into().expect("8 bytes"))).collect();
        assert_eq!(got, kept);
        assert!(out.iter().all(|d| d.bytes.len() == 1000 && d.bytes[8..].iter().all(|&b| u64::from(b) == (u64::from_le_bytes(d.bytes[..8].try_into().expect("8")) % 251))));
        assert_eq!(l.stats().spilled_bytes, 0, "spill segments given back");
    }

    #[test]
    fn without_spill_the_byte_bound_drops_and_counts() {
        let mut l = Link::new(LinkParams { delay_s: 1200.0, ..Default::default() }, StoreConfig::memory_only(10_000, 1_000_000), 1)
            .expect("link");
        let results: Vec<_> = (0..50).map(|i| l.submit(ms(i), T, &[0; 1000])).collect();
        assert_eq!(results.iter().filter(|r| matches!(r, Submitted::Scheduled { .. })).count(), 10);
        assert_eq!(l.stats().overflow_dropped, 40);
        assert_eq!(l.stats().memory_payload_bytes, 10_000);
    }

    #[test]
    fn index_entry_fits_the_documented_80_bytes() {
        // The RAM bound in store.rs counts 80 B per held message.
        assert!(std::mem::size_of::<Held>() <= 80, "{} B", std::mem::size_of::<Held>());
    }
}
