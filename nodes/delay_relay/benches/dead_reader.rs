//! Benchmark of what a reliable reader killed on the far side costs the live readers of the same topic.
//!
//! The relay (in this process) carries a stream from the robot domain to the ground domain, where two readers
//! take it reliably: a live one in this process and one in a child process (this binary again), which is then
//! killed with SIGKILL. The dead reader stays matched until its participant's lease ends (50 s for RustDDS) and
//! acknowledges nothing. Every sample carries its sequence number, so the live reader's losses are counted
//! exactly: missing samples, the longest run of them in milliseconds of the stream, and the longest wait between
//! two arrivals (a stall that was later repaired shows there, not as a loss).
//!
//! `cargo bench -p delay_relay --bench dead_reader` (env: `BENCH_SECONDS`, default 26, how long the stream runs
//! after the kill: three fills of the dead reader's 8192-sample window at 1 kHz; `BENCH_RATE_HZ`, default 1000;
//! `BENCH_DEAD_READER_TIMEOUT_S`, default the relay's; a timeout longer than the window takes to fill measures the
//! switch to a fresh writer, which the live readers have not discovered yet; `RUST_LOG`, default `warn`, for the
//! relay's own lines).

#[path = "common/pacing.rs"]
mod pacing;
use pacing::sleep_until;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use delay_relay::config::{Config, DirectionConfig, RcpPortConfig};
use delay_relay::StoreConfig;
use futures::StreamExt;
use rcp_common::raw::{RawAdapter, RawSample};
use ros2_client::dds::rustdds::{
    self,
    policy::{Durability, History, Reliability},
    DomainParticipant, QosPolicies, QosPolicyBuilder, Topic, TopicKind,
};
use tokio_util::sync::CancellationToken;

const TOPIC: &str = "rt/bench/dead_reader";
const TYPE_NAME: &str = "std_msgs::msg::dds_::UInt8MultiArray_";
const SAMPLE_BYTES: usize = 100;
const DELAY_S: f64 = 0.1;
const RELAY_QOS_DEPTH: usize = 1000;
/// The child's role, and the word it prints once it has read a sample (so it is matched and acknowledging).
const CHILD_ARG: &str = "--dead-reader-child";
const CHILD_READY: &str = "reading";

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Whether no participant on this machine holds the domain's well-known RTPS ports.
fn domain_free(domain: u16) -> bool {
    let base = 7400 + 250 * u32::from(domain);
    [base, base + 1, base + 10, base + 11, base + 12, base + 13]
        .iter()
        .all(|&p| u16::try_from(p).is_ok_and(|p| UdpSocket::bind(("0.0.0.0", p)).is_ok()))
}

/// Two free domains in 1..=101 (the range whose ports stay out of Linux's ephemeral range).
fn free_domains() -> (u16, u16) {
    let start = u16::try_from(std::process::id() % 101).unwrap_or(0);
    let mut free = (0..101u16).map(|i| 1 + (start + i) % 101).filter(|&d| domain_free(d));
    match (free.next(), free.next()) {
        (Some(a), Some(b)) => (a, b),
        _ => panic!("fewer than two free DDS domains on this machine"),
    }
}

fn stream_qos(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(100) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
        .build()
}

fn topic(participant: &DomainParticipant, qos: &QosPolicies) -> Topic {
    participant.create_topic(TOPIC.to_owned(), TYPE_NAME.to_owned(), qos, TopicKind::NoKey).expect("topic")
}

fn seq_of(sample: &RawSample) -> Option<u64> {
    sample.body.get(..8).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes)
}

/// The child: one reliable reader on the ground domain that reads until it is killed.
fn child(domain: u16) {
    let participant = DomainParticipant::new(domain).expect("participant");
    let qos = stream_qos(10);
    let subscriber = participant.create_subscriber(&qos).expect("subscriber");
    let mut reader = subscriber
        .create_datareader_no_key::<RawSample, RawAdapter>(&topic(&participant, &qos), Some(qos.clone()))
        .expect("reader");
    let mut told = false;
    loop {
        match reader.take_next_sample() {
            Ok(Some(_)) => {
                if !told {
                    println!("{CHILD_READY}");
                    told = true;
                }
            }
            _ => std::thread::sleep(Duration::from_micros(500)),
        }
    }
}

fn spawn_child(domain: u16) -> (Child, mpsc::Receiver<String>) {
    let mut child = Command::new(std::env::current_exe().expect("own path"))
        .args([CHILD_ARG, &domain.to_string()])
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .expect("child reader");
    let stdout = child.stdout.take().expect("child stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    (child, rx)
}

/// Kills the child if it still runs (a failed bench must not leave it behind).
struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn relay_config(robot: u16, ground: u16) -> Config {
    let defaults = Config::default();
    Config {
        dead_reader_timeout_s: env_f64("BENCH_DEAD_READER_TIMEOUT_S", defaults.dead_reader_timeout_s),
        robot_domain_id: Some(robot),
        ground_domain_id: Some(ground),
        uplink: DirectionConfig::default(),
        downlink: DirectionConfig { delay_s: DELAY_S, topics: vec!["/bench/dead_reader".into()], ..Default::default() },
        rcp: RcpPortConfig { enabled: false, ..Default::default() },
        store: StoreConfig::memory_only(256 << 20, 1_000_000),
        // The relay's reader keeps the last `qos_depth` samples its task has not taken yet: at 1 kHz the default
        // 10 is a 10 ms stall of that task under load, a loss that has nothing to do with the dead reader.
        qos_depth: RELAY_QOS_DEPTH,
        discovery_interval_s: 0.1,
        rng_seed: Some(1),
        ..defaults
    }
}


/// The robot side's stream: sample `i` carries `i` and was written at `sent_at[i]`.
struct Stream {
    writer: rustdds::no_key::DataWriter<RawSample, RawAdapter>,
    period: Duration,
    sent_at: Vec<Instant>,
}

impl Stream {
    /// Writes at the stream's rate until `done()`.
    fn run_until(&mut self, mut done: impl FnMut() -> bool) {
        let mut due = Instant::now();
        while !done() {
            sleep_until(due);
            due += self.period;
            let mut body = vec![0u8; SAMPLE_BYTES];
            body[..8].copy_from_slice(&(self.sent_at.len() as u64).to_le_bytes());
            self.sent_at.push(Instant::now());
            if self.writer.write(RawSample::little_endian(body), None).is_err() {
                eprintln!("the bench's own writer refused a sample");
            }
        }
    }
}

/// Runs of consecutive sequence numbers in `first..=last` that never arrived.
fn missing_runs(arrived: &BTreeMap<u64, Instant>, first: u64, last: u64) -> Vec<(u64, u64)> {
    let mut runs = Vec::new();
    let mut start = None;
    for s in first..=last {
        match (arrived.contains_key(&s), start) {
            (false, None) => start = Some(s),
            (true, Some(a)) => {
                runs.push((a, s - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(a) = start {
        runs.push((a, last));
    }
    runs
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == CHILD_ARG) {
        child(args.get(i + 1).and_then(|d| d.parse().ok()).expect("domain after --dead-reader-child"));
        return;
    }
    // `cargo test --benches` runs this with `--bench`-less arguments; measure only when benched.
    if args.iter().any(|a| a == "--list" || a == "--test") {
        return;
    }
    if std::env::var_os("RUST_LOG").is_none() {
        std::env::set_var("RUST_LOG", "warn");
    }
    rcp_common::logging::init();
    let after_kill_s = env_f64("BENCH_SECONDS", 26.0);
    let rate_hz = env_f64("BENCH_RATE_HZ", 1000.0);
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let (robot, ground) = free_domains();

    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    let shutdown = CancellationToken::new();
    let relay = runtime.spawn(delay_relay::run(relay_config(robot, ground), shutdown.clone()));

    // The live reader on the ground.
    let ground_dp = DomainParticipant::new(ground).expect("ground participant");
    let reader_qos = stream_qos(100_000);
    let reader = ground_dp
        .create_subscriber(&reader_qos)
        .expect("subscriber")
        .create_datareader_no_key::<RawSample, RawAdapter>(&topic(&ground_dp, &reader_qos), Some(reader_qos.clone()))
        .expect("live reader");
    let arrived: Arc<Mutex<BTreeMap<u64, Instant>>> = Arc::default();
    let recorder = {
        let arrived = Arc::clone(&arrived);
        let stop = shutdown.clone();
        runtime.spawn(async move {
            let mut samples = reader.async_sample_stream();
            loop {
                let next = tokio::select! {
                    () = stop.cancelled() => break,
                    s = samples.next() => s,
                };
                match next {
                    Some(Ok(s)) => {
                        if let Some(seq) = seq_of(&s.into_value()) {
                            if let Ok(mut a) = arrived.lock() {
                                a.entry(seq).or_insert_with(Instant::now);
                            }
                        }
                    }
                    Some(Err(_)) => {}
                    None => break,
                }
            }
        })
    };
    let (dead, child_lines) = spawn_child(ground);
    let mut dead = KillOnDrop(dead);

    // The stream on the robot side.
    let robot_dp = DomainParticipant::new(robot).expect("robot participant");
    let writer_qos = stream_qos(1000);
    let writer = robot_dp
        .create_publisher(&writer_qos)
        .expect("publisher")
        .create_datawriter_no_key::<RawSample, RawAdapter>(&topic(&robot_dp, &writer_qos), Some(writer_qos.clone()))
        .expect("writer");
    let mut stream = Stream { writer, period, sent_at: Vec::new() };

    // Discovery: both readers get samples.
    let t0 = Instant::now();
    let mut child_ready = false;
    stream.run_until(|| {
        assert!(t0.elapsed() < Duration::from_secs(30), "the stream did not reach both ground readers within 30 s");
        child_ready |= child_lines.try_recv().is_ok_and(|l| l == CHILD_READY);
        child_ready && arrived.lock().is_ok_and(|a| !a.is_empty())
    });
    // Two seconds at full rate with both readers alive, then the kill.
    let steady = Instant::now() + Duration::from_secs(2);
    stream.run_until(|| Instant::now() >= steady);
    let _ = dead.0.kill();
    let _ = dead.0.wait();
    let killed_at = Instant::now();
    let first_after_kill = stream.sent_at.len() as u64;
    let end = killed_at + Duration::from_secs_f64(after_kill_s);
    stream.run_until(|| Instant::now() >= end);
    let sent_at = stream.sent_at;
    let last = sent_at.len() as u64 - 1;
    // The tail: everything sent is due one delay later; repairs get two seconds more.
    let deadline = Instant::now() + Duration::from_secs_f64(DELAY_S + 2.0);
    while Instant::now() < deadline && !arrived.lock().is_ok_and(|a| a.contains_key(&last)) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));

    let arrived = arrived.lock().map(|a| a.clone()).unwrap_or_default();
    let after: Vec<Instant> = arrived.range(first_after_kill..=last).map(|(_, t)| *t).collect();
    let runs = missing_runs(&arrived, first_after_kill, last);
    let missing: u64 = runs.iter().map(|(a, b)| b - a + 1).sum();
    // A run's length in stream time: from the last sample before it to the first after it, less one period.
    let run_ms = |&(a, b): &(u64, u64)| {
        let before = sent_at[a.saturating_sub(1) as usize];
        let next = sent_at.get(b as usize + 1).copied().unwrap_or(sent_at[b as usize]);
        (next - before).saturating_sub(period).as_secs_f64() * 1e3
    };
    let longest = runs.iter().map(run_ms).fold(0.0, f64::max);
    let mut arrivals = after.clone();
    arrivals.sort();
    let longest_wait = arrivals.windows(2).map(|w| w[1] - w[0]).max().unwrap_or_default();
    println!(
        "dead reliable reader on the ground, {rate_hz:.0} Hz x {SAMPLE_BYTES} B through the relay (delay {DELAY_S} s, \
         depth {RELAY_QOS_DEPTH}, dead-reader timeout {} s), {after_kill_s} s after the SIGKILL: the live reader got {} of {}, {missing} missing ({:.0} ms of the stream) \
         in {} run(s), longest {longest:.0} ms; longest wait between two arrivals {:.0} ms",
        relay_config(robot, ground).dead_reader_timeout_s,
        after.len(),
        last + 1 - first_after_kill,
        missing as f64 * period.as_secs_f64() * 1e3,
        runs.len(),
        longest_wait.as_secs_f64() * 1e3,
    );
    for run in &runs {
        let at = sent_at[run.0 as usize].saturating_duration_since(killed_at).as_secs_f64();
        println!("  missing run: {} samples sent {at:.2} s after the kill, {:.0} ms", run.1 - run.0 + 1, run_ms(run));
    }
    shutdown.cancel();
    runtime.block_on(async {
        let _ = tokio::time::timeout(Duration::from_secs(10), recorder).await;
        match tokio::time::timeout(Duration::from_secs(15), relay).await {
            Ok(Ok(Ok(()))) => {}
            other => eprintln!("the relay did not stop cleanly: {other:?}"),
        }
    });
}
