//! The precise driver of a [`Link`]: one OS thread per direction that sleeps to absolute deadlines.
//!
//! A tokio timer has a 1 ms tick and about 1 ms p99 jitter, which is the whole error budget of the
//! relay; a thread blocked in `recv_timeout` until the next release wakes within tens of
//! microseconds. Submissions carry the instant they were received, so time spent in the channel
//! is part of the delay, not added to it. In simulated time ([`LinkClock::Sim`]) the thread reads the
//! clock again every [`crate::clock::SIM_POLL`] while it holds anything.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::RngCore;

use crate::clock::LinkClock;
use crate::link::{Delivery, Link, LinkParams, LinkStats, ParamError, TopicId};

/// Where delivered messages of one topic go (a DDS writer, a test's recorder).
pub type Sink = Box<dyn FnMut(Delivery) + Send>;

/// Bound of the channel into the link thread; a burst beyond it is dropped and counted.
pub const DEFAULT_CHANNEL_CAPACITY: usize = 8192;

/// How long the thread sleeps when nothing is held (it wakes at once on a new command).
const IDLE_WAIT: Duration = Duration::from_secs(3600);

enum Command {
    Submit { at: Instant, topic: TopicId, bytes: Vec<u8> },
    Route { topic: TopicId, sink: Sink },
    SetParams { params: LinkParams, reply: mpsc::Sender<Result<(), ParamError>> },
    Stop,
}

/// A message the link thread could not accept.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SubmitError {
    #[error("the link's input queue is full")]
    Full,
    #[error("the link thread has stopped")]
    Stopped,
}

/// The caller's side of a running link; cheap to clone.
#[derive(Debug, Clone)]
pub struct LinkHandle {
    tx: SyncSender<Command>,
    clock: LinkClock,
    shared: Arc<Shared>,
}

#[derive(Debug, Default)]
struct Shared {
    stats: Mutex<LinkStats>,
    queue_full: AtomicU64,
    unrouted: AtomicU64,
}

/// Counters of a running link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunnerStats {
    pub link: LinkStats,
    /// Dropped because the input channel was full.
    pub queue_full: u64,
    /// Delivered for a topic nobody had routed.
    pub unrouted: u64,
}

impl LinkHandle {
    /// The clock the link's time counts in.
    pub fn clock(&self) -> &LinkClock {
        &self.clock
    }

    /// The link's time now.
    pub fn now(&self) -> Duration {
        self.clock.at(Instant::now())
    }

    /// Submits a message received now.
    pub fn submit(&self, topic: TopicId, bytes: Vec<u8>) -> Result<(), SubmitError> {
        self.submit_at(Instant::now(), topic, bytes)
    }

    /// Submits a message received at `at` (its delay counts from then).
    pub fn submit_at(&self, at: Instant, topic: TopicId, bytes: Vec<u8>) -> Result<(), SubmitError> {
        match self.tx.try_send(Command::Submit { at, topic, bytes }) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.shared.queue_full.fetch_add(1, Ordering::Relaxed);
                Err(SubmitError::Full)
            }
            Err(TrySendError::Disconnected(_)) => Err(SubmitError::Stopped),
        }
    }

    /// Sends deliveries of `topic` to `sink` from now on (register before the first submit).
    pub fn route(&self, topic: TopicId, sink: Sink) -> Result<(), SubmitError> {
        self.tx.send(Command::Route { topic, sink }).map_err(|_| SubmitError::Stopped)
    }

    /// Changes the settings for messages submitted after this call; waits for the thread's answer.
    pub fn set_params(&self, params: LinkParams) -> Result<(), SetParamsError> {
        let (reply, answer) = mpsc::channel();
        self.tx.send(Command::SetParams { params, reply }).map_err(|_| SetParamsError::Stopped)?;
        answer.recv().map_err(|_| SetParamsError::Stopped)?.map_err(|source| SetParamsError::Invalid { source })
    }

    pub fn stats(&self) -> RunnerStats {
        let link = self.shared.stats.lock().map(|s| *s).unwrap_or_default();
        RunnerStats {
            link,
            queue_full: self.shared.queue_full.load(Ordering::Relaxed),
            unrouted: self.shared.unrouted.load(Ordering::Relaxed),
        }
    }

    /// Asks the thread to stop; held messages are discarded.
    pub fn stop(&self) {
        let _ = self.tx.send(Command::Stop);
    }
}

/// A parameter change the link refused.
#[derive(Debug, thiserror::Error)]
pub enum SetParamsError {
    #[error("{source}")]
    Invalid { source: ParamError },
    #[error("the link thread has stopped")]
    Stopped,
}

/// Starts the thread that owns `link`; it ends on [`LinkHandle::stop`] or when every handle is dropped.
pub fn spawn<R: RngCore + Send + 'static>(
    name: &str,
    link: Link<R>,
    clock: LinkClock,
    channel_capacity: usize,
) -> std::io::Result<(LinkHandle, JoinHandle<()>)> {
    let (tx, rx) = mpsc::sync_channel(channel_capacity);
    let shared = Arc::new(Shared::default());
    let handle = LinkHandle { tx, clock: clock.clone(), shared: Arc::clone(&shared) };
    let join = std::thread::Builder::new()
        .name(format!("link-{name}"))
        .spawn(move || run_thread(link, &clock, &rx, &shared))?;
    Ok((handle, join))
}

fn run_thread<R: RngCore>(mut link: Link<R>, clock: &LinkClock, rx: &Receiver<Command>, shared: &Shared) {
    let mut sinks: HashMap<TopicId, Sink> = HashMap::new();
    loop {
        let wait = link.next_deadline().map_or(IDLE_WAIT, |d| clock.wait(d, Instant::now()));
        match rx.recv_timeout(wait) {
            Ok(Command::Submit { at, topic, bytes }) => {
                link.submit(clock.at(at), topic, &bytes);
            }
            Ok(Command::Route { topic, sink }) => {
                sinks.insert(topic, sink);
            }
            Ok(Command::SetParams { params, reply }) => {
                let _ = reply.send(link.set_params(params));
            }
            Ok(Command::Stop) | Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => {}
        }
        for d in link.poll_due(clock.at(Instant::now())) {
            match sinks.get_mut(&d.topic) {
                Some(sink) => sink(d),
                None => {
                    shared.unrouted.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        if let Ok(mut s) = shared.stats.lock() {
            *s = link.stats();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::StoreConfig;

    #[test]
    fn delivers_after_the_delay_in_real_time() {
        let link = Link::new(
            LinkParams { delay_s: 0.05, ..Default::default() },
            StoreConfig::memory_only(1 << 20, 1000),
            1,
        )
        .expect("link");
        let (h, join) = spawn("test", link, LinkClock::wall(Instant::now()), 16).expect("thread");
        let (tx, rx) = mpsc::channel();
        h.route(TopicId(0), Box::new(move |d| drop(tx.send((Instant::now(), d))))).expect("route");
        let sent = Instant::now();
        h.submit_at(sent, TopicId(0), b"ping".to_vec()).expect("submit");
        let (at, d) = rx.recv_timeout(Duration::from_secs(5)).expect("delivery within 5 s");
        assert_eq!(d.bytes, b"ping");
        let latency = at - sent;
        assert!(latency >= Duration::from_millis(50), "early: {latency:?}");
        assert!(latency < Duration::from_millis(80), "late: {latency:?}");
        assert!(h.set_params(LinkParams { loss: 3.0, ..Default::default() }).is_err());
        assert_eq!(h.stats().link.delivered, 1);
        h.stop();
        join.join().expect("thread ends");
    }

    #[test]
    fn in_simulated_time_delivers_when_the_clock_has_advanced_by_the_delay() {
        // An hour of delay: what the wall clock could add while the test thread is descheduled is nothing to it.
        let link = Link::new(
            LinkParams { delay_s: 3600.0, ..Default::default() },
            StoreConfig::memory_only(1 << 20, 1000),
            1,
        )
        .expect("link");
        let start = Instant::now();
        let (clock, sim) = LinkClock::sim(start);
        let epoch_s = Duration::from_secs(1_800_000_000);
        sim.observe(epoch_s, Instant::now());
        let (h, join) = spawn("test", link, clock, 16).expect("thread");
        let (tx, rx) = mpsc::channel();
        h.route(TopicId(0), Box::new(move |d| drop(tx.send(d)))).expect("route");
        h.submit(TopicId(0), b"ping".to_vec()).expect("submit");
        // The thread reads the clock when it takes the message: wait until it has (it answers a change in order).
        h.set_params(LinkParams { delay_s: 3600.0, ..Default::default() }).expect("same settings");
        // Half the delay in simulated time: still held.
        sim.observe(epoch_s + Duration::from_secs(1800), Instant::now());
        assert!(rx.recv_timeout(Duration::from_millis(200)).is_err(), "delivered after half the delay");
        // The rest of it: out within a few polls.
        sim.observe(epoch_s + Duration::from_secs(3601), Instant::now());
        let d = rx.recv_timeout(Duration::from_secs(5)).expect("delivered once the delay passed in simulated time");
        assert_eq!(d.bytes, b"ping");
        assert!(d.release_at >= Duration::from_secs(3600), "{:?}", d.release_at);
        assert!(h.now() >= Duration::from_secs(3601));
        h.stop();
        join.join().expect("thread ends");
    }
}
