//! Where "now" comes from: the system clock, `/clock` (simulated time, when the simulator runs faster than
//! real time), or a manual clock in tests. Planners never read a clock themselves; nodes pass `now` in.
//!
//! ros2-client 0.12's own sim-time support subscribes to `/clock` with the wrong type, so it never matches a
//! real `rosgraph_msgs/Clock` publisher; this clock subscribes with the right type.

use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use tokio::sync::watch;

use crate::{CommonError, RosNode, Shutdown};

/// The `/clock` topic and its type.
pub const CLOCK_TOPIC: &str = "/clock";
pub const CLOCK_TYPE: &str = "rosgraph_msgs/msg/Clock";

/// A source of time in nanoseconds since the epoch (or since sim start, for simulated time).
#[derive(Debug, Clone)]
pub enum Clock {
    System,
    /// Latest `/clock` value; 0 until the first message. With it, how fast it runs (see [`Clock::rate`]).
    Sim(watch::Receiver<i64>, Arc<Rate>),
    /// Set by hand (tests, replay).
    Manual(Arc<AtomicI64>),
}

impl Clock {
    /// The node's clock: `/clock` when it was started with `use_sim_time`, the system clock otherwise.
    pub fn for_node(node: &mut RosNode) -> Result<Self, CommonError> {
        if !node.use_sim_time() {
            return Ok(Clock::System);
        }
        let sub = node.subscription_of::<rcp_msgs::rosgraph_msgs::Clock>(CLOCK_TOPIC, CLOCK_TYPE, &crate::qos::sensor(1))?;
        let (tx, rx) = watch::channel(0i64);
        let rate = Arc::new(Rate::default());
        let measured = Arc::clone(&rate);
        tokio::spawn(async move {
            let mut stream = Box::pin(sub.async_stream());
            let mut window = RateWindow::default();
            while let Some(item) = stream.next().await {
                match item {
                    Ok((msg, _)) => {
                        let ns = i64::from(msg.clock.sec) * 1_000_000_000 + i64::from(msg.clock.nanosec);
                        if let Some(r) = window.sample(ns, std::time::Instant::now()) {
                            measured.set(r);
                        }
                        // Time never runs backwards for readers, even if a late sample arrives.
                        tx.send_if_modified(|cur| {
                            if ns > *cur {
                                *cur = ns;
                                true
                            } else {
                                false
                            }
                        });
                    }
                    Err(e) => tracing::warn!(error = ?e, "bad /clock sample"),
                }
                if tx.is_closed() {
                    break;
                }
            }
        });
        Ok(Clock::Sim(rx, rate))
    }

    /// How many seconds of this clock pass in a second of wall time: 1 for the system clock (and a manual one),
    /// the simulation's pace for `/clock` (1 until it has been measured over a second). Leads that must cover a
    /// wall-clock latency (a trajectory reaching the robot before it starts) are scaled by it.
    pub fn rate(&self) -> f64 {
        match self {
            Clock::Sim(_, rate) => rate.get(),
            Clock::System | Clock::Manual(_) => 1.0,
        }
    }

    pub fn manual(start_ns: i64) -> Self {
        Clock::Manual(Arc::new(AtomicI64::new(start_ns)))
    }

    pub fn now_ns(&self) -> i64 {
        match self {
            Clock::System => system_now_ns(),
            Clock::Sim(rx, _) => *rx.borrow(),
            Clock::Manual(v) => v.load(Ordering::SeqCst),
        }
    }

    pub fn now(&self) -> rcp_msgs::builtin_interfaces::Time {
        time_from_ns(self.now_ns())
    }

    /// Advances a manual clock; other clocks ignore it.
    pub fn advance(&self, by: Duration) {
        if let Clock::Manual(v) = self {
            v.fetch_add(by.as_nanos() as i64, Ordering::SeqCst);
        }
    }

    /// Waits until the clock reads at least `t_ns`, or shutdown. Returns false on shutdown.
    pub async fn wait_until_ns(&self, t_ns: i64, shutdown: &Shutdown) -> bool {
        loop {
            let now = self.now_ns();
            if now >= t_ns {
                return true;
            }
            match self {
                Clock::Sim(rx, _) => {
                    let mut rx = rx.clone();
                    tokio::select! {
                        r = rx.wait_for(|v| *v >= t_ns) => if r.is_err() { return false },
                        _ = shutdown.wait() => return false,
                    }
                }
                _ => {
                    let wait = Duration::from_nanos((t_ns - now) as u64).min(Duration::from_millis(50));
                    tokio::select! {
                        _ = tokio::time::sleep(wait) => {}
                        _ = shutdown.wait() => return false,
                    }
                }
            }
        }
    }
}

/// The measured pace of a simulated clock (f64 bits; 0: not measured yet, read as 1).
#[derive(Debug, Default)]
pub struct Rate(std::sync::atomic::AtomicU64);

impl Rate {
    fn get(&self) -> f64 {
        let r = f64::from_bits(self.0.load(Ordering::Relaxed));
        if r.is_finite() && r > 0.0 {
            r
        } else {
            1.0
        }
    }

    fn set(&self, r: f64) {
        self.0.store(r.to_bits(), Ordering::Relaxed);
    }
}

/// Measures a clock's pace over windows of [`RATE_WINDOW`] of wall time: simulated time elapsed over wall time.
#[derive(Debug, Default)]
struct RateWindow {
    start: Option<(i64, std::time::Instant)>,
}

/// How long each measurement of a simulated clock's pace lasts.
const RATE_WINDOW: Duration = Duration::from_secs(1);

impl RateWindow {
    /// A sample `ns` of the clock read at `at`: the pace of the window it closes, if it closes one.
    fn sample(&mut self, ns: i64, at: std::time::Instant) -> Option<f64> {
        let Some((ns0, at0)) = self.start else {
            self.start = Some((ns, at));
            return None;
        };
        let wall = at.saturating_duration_since(at0);
        if wall < RATE_WINDOW {
            return None;
        }
        self.start = Some((ns, at));
        // A clock that went back (a restarted simulator) measures nothing this window.
        (ns > ns0).then(|| (ns - ns0) as f64 * 1e-9 / wall.as_secs_f64())
    }
}

pub fn system_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// The id a trajectory is known by on `/joint_trajectory_status`: its header stamp as `sec.nanosec` (nine digits),
/// the same in the simulator that gives it and in the planners that wait for it.
pub fn stamp_id(stamp: &rcp_msgs::builtin_interfaces::Time) -> String {
    format!("{}.{:09}", stamp.sec, stamp.nanosec)
}

pub fn time_from_ns(ns: i64) -> rcp_msgs::builtin_interfaces::Time {
    rcp_msgs::builtin_interfaces::Time {
        sec: ns.div_euclid(1_000_000_000) as i32,
        nanosec: ns.rem_euclid(1_000_000_000) as u32,
    }
}

pub fn ns_from_time(t: &rcp_msgs::builtin_interfaces::Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_conversions_round_trip_including_negative() {
        for ns in [0i64, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789, -1] {
            assert_eq!(ns_from_time(&time_from_ns(ns)), ns);
        }
    }

    #[test]
    fn a_simulated_clocks_pace_is_measured_over_each_second_of_wall_time() {
        let t0 = std::time::Instant::now();
        let mut w = RateWindow::default();
        let s = |secs: f64| (1.8e18 + secs * 1e9) as i64;
        assert_eq!(w.sample(s(0.0), t0), None);
        // 20x: 50 ms of wall time a simulated second.
        assert_eq!(w.sample(s(10.0), t0 + Duration::from_millis(500)), None, "half a window");
        let r = w.sample(s(20.0), t0 + Duration::from_secs(1)).expect("a window closed");
        assert!((r - 20.0).abs() < 1e-9, "{r}");
        // A restarted simulator's clock starts again: no pace from that window.
        assert_eq!(w.sample(s(5.0), t0 + Duration::from_secs(2)), None);
        let r = w.sample(s(9.0), t0 + Duration::from_secs(3)).expect("the next window");
        assert!((r - 4.0).abs() < 1e-9, "{r}");
        let rate = Rate::default();
        assert_eq!(rate.get(), 1.0, "not measured yet");
        rate.set(20.0);
        assert_eq!(rate.get(), 20.0);
        assert_eq!(Clock::System.rate(), 1.0);
    }

    #[tokio::test]
    async fn manual_clock_waits_and_sees_shutdown() {
        let c = Clock::manual(100);
        let s = Shutdown::new();
        assert!(c.wait_until_ns(50, &s).await);
        let c2 = c.clone();
        let waiter = tokio::spawn({
            let s = s.clone();
            async move { c2.wait_until_ns(1_000_000_100, &s).await }
        });
        c.advance(Duration::from_secs(1));
        let reached = tokio::time::timeout(Duration::from_secs(5), waiter).await.expect("never woke").expect("panicked");
        assert!(reached);
        let c3 = c.clone();
        let s2 = s.clone();
        let waiter = tokio::spawn(async move { c3.wait_until_ns(i64::MAX, &s2).await });
        s.trigger();
        assert!(!tokio::time::timeout(Duration::from_secs(5), waiter).await.expect("never woke").expect("panicked"));
    }
}
