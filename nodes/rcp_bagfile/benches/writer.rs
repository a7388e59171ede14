//! Writer throughput: 100 B and 100 kB messages through `BagWriter` (zstd chunks, one thread),
//! beside the Python `mcap` writer doing the same work in the same run, then the cost of the sync
//! policy (`fsync_interval_ns`: after every chunk, every second of log time, never) on the 100 B
//! case. `cargo bench -p rcp_bagfile`. The bag goes to a temporary folder: on tmpfs a sync costs
//! nothing, so set `TMPDIR` to a folder on the disk that bags go to.
//!
//! Python is looked up as `$RCP_PYTHON`, else `.venv/bin/python` at the repository root; without it
//! only our figures are printed.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use rcp_bagfile::{BagWriter, ChunkCompression, QosProfile, TopicSpec, WriterOptions};

struct Case {
    label: &'static str,
    size: usize,
    count: u64,
}

const CASES: [Case; 2] = [
    Case { label: "100 B", size: 100, count: 1_000_000 },
    Case { label: "100 kB", size: 100_000, count: 10_000 },
];

/// Payloads that compress like real messages (structured, not all zero, not random).
fn payload(size: usize, i: u64) -> Vec<u8> {
    (0..size).map(|k| ((k as u64 * 31 + i) % 251) as u8).collect()
}

fn ours(dir: &Path, case: &Case, compression: ChunkCompression, fsync_interval_ns: u64) -> f64 {
    let bag = dir.join(format!("rust-{}-{:?}-{fsync_interval_ns}", case.size, compression));
    let opts = WriterOptions { compression, fsync_interval_ns, ..WriterOptions::default() };
    let mut w = BagWriter::create(&bag, opts).expect("create");
    let id = w
        .add_topic(TopicSpec {
            name: "/bench".into(),
            type_name: "std_msgs/msg/UInt8MultiArray".into(),
            offered_qos: vec![QosProfile::default()],
            type_hash: None,
            schema_text: Some("uint8[] data\n".into()),
        })
        .expect("topic");
    let data: Vec<Vec<u8>> = (0..16).map(|i| payload(case.size, i)).collect();
    let start = Instant::now();
    for i in 0..case.count {
        let t = 1_000_000_000 + i * 1000;
        w.write(id, t, t, &data[(i % 16) as usize]).expect("write");
    }
    w.finish().expect("finish");
    let secs = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&bag);
    secs
}

const PY: &str = r#"
import sys, time
from mcap.writer import Writer, CompressionType
size, count, path = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
data = [bytes(((k * 31 + i) % 251) for k in range(size)) for i in range(16)]
with open(path, "wb") as f:
    w = Writer(f, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="bench")
    s = w.register_schema(name="std_msgs/msg/UInt8MultiArray", encoding="ros2msg", data=b"uint8[] data\n")
    c = w.register_channel(topic="/bench", message_encoding="cdr", schema_id=s)
    t0 = time.perf_counter()
    for i in range(count):
        t = 1_000_000_000 + i * 1000
        w.add_message(channel_id=c, log_time=t, data=data[i % 16], publish_time=t, sequence=i)
    w.finish()
    print(time.perf_counter() - t0)
"#;

fn python() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("RCP_PYTHON") {
        return Some(PathBuf::from(p));
    }
    // Canonical, so Python finds its pyvenv.cfg even when the checkout is reached through a symlink.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().ok()?;
    let venv = root.join(".venv/bin/python");
    venv.exists().then_some(venv)
}

fn theirs(py: &Path, dir: &Path, case: &Case) -> Option<f64> {
    let out = Command::new(py)
        .arg("-c")
        .arg(PY)
        .arg(case.size.to_string())
        .arg(case.count.to_string())
        .arg(dir.join(format!("py-{}.mcap", case.size)))
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!("python writer failed: {}", String::from_utf8_lossy(&out.stderr));
        return None;
    }
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

fn main() {
    // `cargo test --benches` runs bench binaries with --bench absent; keep that quick.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let py = python();
    println!("{:<8} {:<6} {:>12} {:>10} {:>14} {:>10}", "size", "codec", "msgs/s", "MB/s", "python msgs/s", "ratio");
    for case in &CASES {
        let py_secs = py.as_deref().and_then(|p| theirs(p, tmp.path(), case));
        for codec in [ChunkCompression::Zstd, ChunkCompression::Lz4] {
            let secs = ours(tmp.path(), case, codec, 1_000_000_000);
            let rate = case.count as f64 / secs;
            let mbs = rate * case.size as f64 / 1e6;
            let (py_rate, ratio) = match py_secs {
                Some(s) if codec == ChunkCompression::Zstd => {
                    let r = case.count as f64 / s;
                    (format!("{r:.0}"), format!("{:.1}x", rate / r))
                }
                _ => ("-".to_string(), "-".to_string()),
            };
            println!("{:<8} {:<6} {:>12.0} {:>10.1} {:>14} {:>10}", case.label, format!("{codec:?}"), rate, mbs, py_rate, ratio);
        }
    }
    // 1 M messages of 100 B span 1 s of log time (the writer's clock): "1 s" syncs about twice.
    println!();
    println!("{:<24} {:>12} {:>10}", "sync policy (100 B zstd)", "msgs/s", "vs never");
    let never = CASES[0].count as f64 / ours(tmp.path(), &CASES[0], ChunkCompression::Zstd, u64::MAX);
    for (label, interval) in [("every chunk (0)", 0), ("every 1 s", 1_000_000_000), ("never", u64::MAX)] {
        let rate = if interval == u64::MAX {
            never
        } else {
            CASES[0].count as f64 / ours(tmp.path(), &CASES[0], ChunkCompression::Zstd, interval)
        };
        println!("{label:<24} {rate:>12.0} {:>9.2}x", rate / never);
    }
}
