//! Per-connection limits as pure values over "now": the line rate of one session ([`LineRate`]) and the delay
//! that bad secrets earn a peer address ([`PeerPenalties`]). The server's reader sleeps where [`LineRate`] says;
//! the core holds a penalised CONNECT until [`PeerPenalties`] lets it through.
//!
//! Rules:
//! 1. A session may send `burst` lines at once and `rate_hz` lines a second on average (a token bucket). A line
//!    beyond it is not refused: the reader waits before reading on, so the lines stay in the client's socket.
//! 2. Every `BAD_SECRET` counts against the peer's address (its IP, whatever port it comes from). Once it has
//!    `free` failures, each CONNECT with a secret from it waits: `delay` at the first, doubled at each failure
//!    after, never more than `max_delay`. Attempts of one peer are served one after the other, so parallel
//!    connections do not multiply the guesses, but none waits more than `max_delay` from its arrival.
//! 3. A right secret forgives the peer; a peer with no failure for `10 * max_delay` is forgotten, and at most
//!    [`MAX_PEERS`] are remembered (the oldest failure is forgotten first), so the table stays bounded.

use std::collections::HashMap;
use std::net::IpAddr;
use std::time::{Duration, Instant};

/// Peer addresses whose failures are remembered.
pub const MAX_PEERS: usize = 4096;

/// One session's line budget (rule 1).
#[derive(Debug, Clone)]
pub struct LineRate {
    rate_hz: f64,
    burst: f64,
    tokens: f64,
    at: Instant,
}

impl LineRate {
    /// A full bucket at `now`.
    pub fn new(rate_hz: f64, burst: u32, now: Instant) -> Self {
        let burst = f64::from(burst.max(1));
        LineRate { rate_hz: rate_hz.max(1e-3), burst, tokens: burst, at: now }
    }

    /// Takes one line's token at `now`: `None` when the line may be handled now, or how long to wait first (the
    /// token is then spent already: the caller waits and goes on).
    pub fn take(&mut self, now: Instant) -> Option<Duration> {
        let elapsed = now.saturating_duration_since(self.at).as_secs_f64();
        self.tokens = (self.tokens + elapsed * self.rate_hz).min(self.burst);
        self.at = self.at.max(now);
        self.tokens -= 1.0;
        (self.tokens < 0.0).then(|| Duration::from_secs_f64(-self.tokens / self.rate_hz))
    }
}

#[derive(Debug, Clone)]
struct Peer {
    failures: u32,
    last_failure: Instant,
    /// The next penalised attempt is served no earlier than this.
    next_free: Instant,
}

/// Bad-secret failures by peer address (rules 2 and 3).
#[derive(Debug)]
pub struct PeerPenalties {
    free: u32,
    delay: Duration,
    max_delay: Duration,
    peers: HashMap<IpAddr, Peer>,
}

impl PeerPenalties {
    /// `free` failures before delays start, the first delay and the cap.
    pub fn new(free: u32, delay: Duration, max_delay: Duration) -> Self {
        PeerPenalties { free, delay, max_delay: max_delay.max(delay), peers: HashMap::new() }
    }

    fn forget_after(&self) -> Duration {
        self.max_delay * 10
    }

    /// Failures remembered for `peer` at `now`.
    pub fn failures(&self, peer: IpAddr, now: Instant) -> u32 {
        self.peers
            .get(&peer)
            .filter(|p| now.saturating_duration_since(p.last_failure) < self.forget_after())
            .map_or(0, |p| p.failures)
    }

    /// When a CONNECT with a secret from `peer`, arriving at `now`, may be checked: `None` for at once, or the
    /// time it is due (and the next attempt of that peer then waits behind it).
    pub fn admit(&mut self, peer: IpAddr, now: Instant) -> Option<Instant> {
        let failures = self.failures(peer, now);
        if failures < self.free {
            return None;
        }
        let delay = self.delay_after(failures);
        let max_delay = self.max_delay;
        let p = self.peers.get_mut(&peer)?;
        // No attempt waits longer than the cap, however many queue: behind the delay relay every session comes
        // from the relay's address, and an operator's CONNECT must not wait for an attacker's whole backlog.
        let due = (p.next_free.max(now) + delay).min(now + max_delay);
        p.next_free = due;
        Some(due)
    }

    /// The delay a peer with `failures` failures gets.
    fn delay_after(&self, failures: u32) -> Duration {
        let doublings = failures.saturating_sub(self.free).min(30);
        self.delay.saturating_mul(1 << doublings).min(self.max_delay)
    }

    /// A wrong secret from `peer`; returns its failures so far.
    pub fn failed(&mut self, peer: IpAddr, now: Instant) -> u32 {
        let failures = self.failures(peer, now) + 1;
        if !self.peers.contains_key(&peer) && self.peers.len() >= MAX_PEERS {
            let forget_after = self.forget_after();
            self.peers.retain(|_, p| now.saturating_duration_since(p.last_failure) < forget_after);
            if self.peers.len() >= MAX_PEERS {
                if let Some(oldest) = self.peers.iter().min_by_key(|(_, p)| p.last_failure).map(|(ip, _)| *ip) {
                    self.peers.remove(&oldest);
                }
            }
        }
        let p = self.peers.entry(peer).or_insert(Peer { failures: 0, last_failure: now, next_free: now });
        p.failures = failures;
        p.last_failure = now;
        failures
    }

    /// A right secret from `peer`.
    pub fn succeeded(&mut self, peer: IpAddr) {
        self.peers.remove(&peer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_session_sends_its_burst_at_once_then_at_its_rate() {
        let t0 = Instant::now();
        let mut rate = LineRate::new(100.0, 3, t0);
        assert_eq!((0..3).map(|_| rate.take(t0)).collect::<Vec<_>>(), [None, None, None]);
        let wait = rate.take(t0).expect("the fourth line waits");
        assert!((wait.as_secs_f64() - 0.01).abs() < 1e-9, "{wait:?}");
        // After the wait the bucket is empty again: the next line waits one more interval.
        let wait = rate.take(t0 + wait).expect("still at the rate");
        assert!((wait.as_secs_f64() - 0.01).abs() < 1e-9, "{wait:?}");
        // A quiet second refills the burst, never more.
        let later = t0 + Duration::from_secs(10);
        assert_eq!((0..3).map(|_| rate.take(later)).collect::<Vec<_>>(), [None, None, None]);
        assert!(rate.take(later).is_some());
    }

    #[test]
    fn failures_beyond_the_free_ones_wait_doubling_up_to_the_cap_one_after_the_other() {
        let t0 = Instant::now();
        let peer: IpAddr = "192.0.2.7".parse().expect("ip");
        let other: IpAddr = "192.0.2.8".parse().expect("ip");
        let mut p = PeerPenalties::new(3, ms(1000), ms(4000));
        for n in 1..=3 {
            assert_eq!(p.admit(peer, t0), None, "attempt {n} is free");
            assert_eq!(p.failed(peer, t0), n);
        }
        assert_eq!(p.admit(peer, t0), Some(t0 + ms(1000)));
        // A second connection of the same peer waits behind the first attempt.
        assert_eq!(p.admit(peer, t0), Some(t0 + ms(2000)));
        assert_eq!(p.admit(other, t0), None, "another address is not held up");
        let t1 = t0 + ms(2000);
        p.failed(peer, t1);
        assert_eq!(p.admit(peer, t1), Some(t1 + ms(2000)), "doubled after a fourth failure");
        p.failed(peer, t1);
        p.failed(peer, t1);
        assert_eq!(p.admit(peer, t1 + ms(10_000)), Some(t1 + ms(14_000)), "capped at 4 s");
        // However many wait before it, an attempt is due within the cap of its arrival.
        for _ in 0..5 {
            p.admit(peer, t1 + ms(10_000));
        }
        assert_eq!(p.admit(peer, t1 + ms(10_000)), Some(t1 + ms(14_000)));
        p.succeeded(peer);
        assert_eq!(p.admit(peer, t1), None, "a right secret forgives");
    }

    #[test]
    fn a_quiet_peer_is_forgotten_and_the_table_stays_bounded() {
        let t0 = Instant::now();
        let peer: IpAddr = "192.0.2.7".parse().expect("ip");
        let mut p = PeerPenalties::new(1, ms(100), ms(1000));
        p.failed(peer, t0);
        assert!(p.admit(peer, t0 + ms(500)).is_some());
        assert_eq!(p.admit(peer, t0 + ms(10_000)), None, "no failure for ten caps: forgotten");
        for i in 0..(MAX_PEERS as u32 + 10) {
            p.failed(IpAddr::from(i.to_be_bytes()), t0 + ms(u64::from(i)));
        }
        assert!(p.peers.len() <= MAX_PEERS);
    }
}
