//! Benchmark of the space link: delay accuracy through the real scheduler thread, throughput,
//! memory at a 10-minute delay, and whether `tc netem` is available here to compare against.
//!
//! `cargo bench -p delay_relay --bench link_bench` (env: `BENCH_SECONDS`, default 10, the length of
//! the 1 kHz accuracy run; `BENCH_DELAY_S`, default 0.25).

#[path = "common/pacing.rs"]
mod pacing;
use pacing::sleep_until;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use delay_relay::runner::{self, LinkHandle};
use delay_relay::{Link, LinkParams, SpillConfig, StoreConfig, TopicId};

const MESSAGE_BYTES: usize = 1000;
const RATE_HZ: u64 = 1000;

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn spawn_link(params: LinkParams, store: StoreConfig, capacity: usize) -> (LinkHandle, std::thread::JoinHandle<()>) {
    let link = Link::new(params, store, 42).expect("valid link");
    runner::spawn("bench", link, delay_relay::clock::LinkClock::wall(Instant::now()), capacity).expect("link thread")
}


fn accuracy(seconds: f64, delay_s: f64) {
    let (h, join) = spawn_link(
        LinkParams { delay_s, ..LinkParams::default() },
        StoreConfig::memory_only(1 << 30, 10_000_000),
        runner::DEFAULT_CHANNEL_CAPACITY,
    );
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    h.route(TopicId(1), Box::new(move |d| drop(tx.send((Instant::now(), d.bytes))))).expect("route");
    let n = (seconds * RATE_HZ as f64) as u64;
    let start = Instant::now() + Duration::from_millis(10);
    let mut sent_at = Vec::with_capacity(n as usize);
    let payload = vec![0xA5u8; MESSAGE_BYTES];
    for i in 0..n {
        let due = start + Duration::from_micros(i * 1_000_000 / RATE_HZ);
        sleep_until(due);
        let at = Instant::now();
        let mut p = payload.clone();
        p[..8].copy_from_slice(&i.to_le_bytes());
        sent_at.push(at);
        h.submit_at(at, TopicId(1), p).expect("submit");
    }
    let mut errors_us = Vec::with_capacity(n as usize);
    let mut in_order = true;
    let mut last = None;
    for _ in 0..n {
        let (got, bytes) = rx.recv_timeout(Duration::from_secs_f64(delay_s + 10.0)).expect("every message delivered");
        let i = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        in_order &= last.is_none_or(|l| i == l + 1);
        last = Some(i);
        let actual = got - sent_at[i as usize];
        errors_us.push((actual.as_secs_f64() - delay_s).abs() * 1e6);
    }
    errors_us.sort_by(f64::total_cmp);
    println!(
        "delay accuracy, {n} x {MESSAGE_BYTES} B at {RATE_HZ} Hz, delay {delay_s} s, real thread and timer: \
         |actual - configured| p50 {:.1} us, p99 {:.1} us, max {:.1} us; order kept: {in_order}",
        percentile(&errors_us, 0.5),
        percentile(&errors_us, 0.99),
        errors_us.last().copied().unwrap_or(f64::NAN)
    );
    h.stop();
    let _ = join.join();
}

fn throughput_model() {
    let mut link = Link::new(LinkParams { delay_s: 1.0, ..LinkParams::default() }, StoreConfig::memory_only(1 << 30, 10_000_000), 1)
        .expect("link");
    let payload = vec![0u8; MESSAGE_BYTES];
    let n: u64 = 1_000_000;
    let t = Instant::now();
    let mut delivered = 0usize;
    for i in 0..n {
        let now = Duration::from_micros(i);
        link.submit(now, TopicId((i % 8) as u32), &payload);
        if i % 1000 == 0 {
            delivered += link.poll_due(now).len();
        }
    }
    delivered += link.poll_due(Duration::from_secs(3600)).len();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "throughput, model alone (submit + poll, 1 kB, 8 topics): {:.0} msg/s ({:.0} MB/s), {delivered} delivered",
        n as f64 / dt,
        n as f64 * MESSAGE_BYTES as f64 / dt / 1e6
    );
}

fn throughput_thread() {
    let (h, join) = spawn_link(LinkParams::default(), StoreConfig::memory_only(1 << 30, 10_000_000), 1 << 20);
    let (tx, rx) = mpsc::channel::<()>();
    let n: u64 = 500_000;
    let mut count = 0u64;
    h.route(
        TopicId(1),
        Box::new(move |_| {
            count += 1;
            if count == n {
                let _ = tx.send(());
            }
        }),
    )
    .expect("route");
    let payload = vec![0u8; MESSAGE_BYTES];
    let t = Instant::now();
    let mut refused = 0u64;
    for _ in 0..n {
        while h.submit(TopicId(1), payload.clone()).is_err() {
            refused += 1;
            std::thread::yield_now();
        }
    }
    rx.recv_timeout(Duration::from_secs(120)).expect("all delivered");
    let dt = t.elapsed().as_secs_f64();
    println!(
        "throughput, through the link thread (delay 0, 1 kB): {:.0} msg/s ({:.0} MB/s); input queue full {refused} times",
        n as f64 / dt,
        n as f64 * MESSAGE_BYTES as f64 / dt / 1e6
    );
    h.stop();
    let _ = join.join();
}

fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

fn memory_at_ten_minutes() {
    let dir = std::env::temp_dir().join(format!("delay_relay_bench_{}", std::process::id()));
    let store = StoreConfig {
        memory_bytes: 64 << 20,
        max_messages: 4_000_000,
        spill: Some(SpillConfig { dir: Some(dir.clone()), max_bytes: 8 << 30, segment_bytes: 64 << 20 }),
    };
    let before = rss_kib().unwrap_or(0);
    let mut link = Link::new(LinkParams { delay_s: 600.0, ..LinkParams::default() }, store, 1).expect("link");
    let payload = vec![0x5Au8; MESSAGE_BYTES];
    let n = 600 * RATE_HZ;
    let t = Instant::now();
    // Ten minutes of 1 kHz traffic at a 10-minute delay: everything is in flight at the end.
    for i in 0..n {
        link.submit(Duration::from_micros(i * 1000), TopicId(1), &payload);
    }
    let fill = t.elapsed().as_secs_f64();
    let s = link.stats();
    let after = rss_kib().unwrap_or(0);
    println!(
        "memory at a 10-minute delay, 1 kHz x 1 kB (600k messages, {:.0} MB in flight): RSS +{:.1} MiB \
         (payload in RAM {:.1} MiB, index {:.1} MiB, on disk {:.0} MiB); filled in {fill:.1} s; dropped {}",
        (s.held_bytes as f64) / 1e6,
        after.saturating_sub(before) as f64 / 1024.0,
        s.memory_payload_bytes as f64 / 1048576.0,
        (link.memory_bytes() - s.memory_payload_bytes) as f64 / 1048576.0,
        s.spilled_bytes as f64 / 1048576.0,
        s.overflow_dropped + s.spill_failures
    );
    let t = Instant::now();
    let out = link.poll_due(Duration::from_secs(1200)).len();
    println!(
        "  draining all {out} at once (reading the spill back): {:.0} msg/s",
        out as f64 / t.elapsed().as_secs_f64()
    );
    drop(link);
    let _ = std::fs::remove_dir_all(dir);
}

fn netem_probe() {
    let ns = format!("drbench{}", std::process::id());
    let run = |args: &[&str]| std::process::Command::new(args[0]).args(&args[1..]).output();
    let steps: [&[&str]; 3] = [
        &["ip", "netns", "add", &ns],
        &["ip", "-n", &ns, "link", "set", "lo", "up"],
        &["tc", "-n", &ns, "qdisc", "add", "dev", "lo", "root", "netem", "delay", "100ms"],
    ];
    let mut verdict = String::from("available");
    for step in steps {
        match run(step) {
            Ok(o) if o.status.success() => {}
            Ok(o) => {
                verdict = format!("not available: `{}` failed: {}", step.join(" "), String::from_utf8_lossy(&o.stderr).trim());
                break;
            }
            Err(e) => {
                verdict = format!("not available: cannot run `{}`: {e}", step[0]);
                break;
            }
        }
    }
    let _ = run(&["ip", "netns", "del", &ns]);
    println!("tc netem on a network namespace: {verdict}");
}

fn main() {
    // `cargo test --benches` runs this with `--bench`-less arguments; measure only when benched.
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let seconds = env_f64("BENCH_SECONDS", 10.0);
    let delay_s = env_f64("BENCH_DELAY_S", 0.25);
    accuracy(seconds, delay_s);
    throughput_model();
    throughput_thread();
    memory_at_ten_minutes();
    netem_probe();
}
