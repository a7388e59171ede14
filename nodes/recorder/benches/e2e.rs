//! End-to-end benchmark: DDS publishers -> recorder -> MCAP, every message counted in the finished bag.
//!
//! One recorder runs in-process (its `run`, as the binary does) on a private DDS domain; raw RustDDS writers
//! in a second participant publish paced streams, one topic per case, reliable and transient local with a
//! history as deep as the case, so what the recorder misses is its own loss (a reader that falls more than
//! `reader_depth` samples behind loses the oldest). The figure is the highest offered rate recorded without
//! loss, and the mixed load of the target: 1 kHz JointState plus 30 Hz 640x480 RGB images.
//!
//! `cargo bench -p recorder --bench e2e` (domain: `RCP_BENCH_DOMAIN`, default 97; `RCP_BENCH_QUICK=1`
//! shortens every case).

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use rcp_common::{RosNodeBuilder, Shutdown};
use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::sensor_msgs::{Image, JointState};
use rcp_msgs::std_msgs::{Header, String as StringMsg};
use recorder::{RecorderConfig, NODE_NAME};
use rustdds::no_key::{DataWriter, SerializerAdapter};
use rustdds::policy::{Durability, History};
use rustdds::{DomainParticipant, Publisher, QosPolicyBuilder, RepresentationIdentifier, TopicKind};

#[derive(Debug, Clone)]
struct Body(Vec<u8>);

#[derive(Debug)]
struct Raw;

impl SerializerAdapter<Body> for Raw {
    type Error = Infallible;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &Body) -> Result<rustdds::bytes::Bytes, Infallible> {
        Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0))
    }
}

/// One paced stream.
#[derive(Debug, Clone)]
struct Stream {
    topic: String,
    dds_type: &'static str,
    rate_hz: f64,
    count: usize,
    body: Vec<u8>,
}

#[derive(Debug, Default, Clone)]
struct Sent {
    ok: usize,
    failed: usize,
    elapsed_s: f64,
    bytes: usize,
}

fn writer(participant: &DomainParticipant, publisher: &Publisher, s: &Stream) -> anyhow::Result<DataWriter<Body, Raw>> {
    let depth = i32::try_from(s.count).unwrap_or(i32::MAX);
    let qos = QosPolicyBuilder::new()
        .reliable(rustdds::Duration::from_millis(100))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth })
        .build();
    let topic = participant
        .create_topic(format!("rt{}", s.topic), s.dds_type.to_owned(), &qos, TopicKind::NoKey)
        .context("topic")?;
    publisher.create_datawriter_no_key::<Body, Raw>(&topic, Some(qos)).context("writer")
}

/// Publishes `s` paced to absolute deadlines, in 1 ms batches.
fn publish(w: &DataWriter<Body, Raw>, s: &Stream) -> Sent {
    let start = Instant::now();
    let mut sent = Sent::default();
    let period = Duration::from_secs_f64(1.0 / s.rate_hz);
    for i in 0..s.count {
        let due = start + period.mul_f64(i as f64);
        let now = Instant::now();
        if due > now + Duration::from_micros(500) {
            std::thread::sleep(due - now);
        }
        match w.write(Body(s.body.clone()), None) {
            Ok(()) => {
                sent.ok += 1;
                sent.bytes += s.body.len() + 4;
            }
            Err(_) => sent.failed += 1,
        }
    }
    sent.elapsed_s = start.elapsed().as_secs_f64();
    sent
}

/// Waits until the recorder's reader of `topic` is in discovery (the writer matches it then).
fn wait_matched(participant: &DomainParticipant, topic: &str) -> anyhow::Result<()> {
    let dds_topic = format!("rt{topic}");
    let t = Instant::now();
    while !participant.discovered_readers().iter().any(|r| r.subscription_topic_data.topic_name() == &dds_topic) {
        if t.elapsed() > Duration::from_secs(20) {
            bail!("the recorder never subscribed to {topic}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

fn string_body(len: usize) -> anyhow::Result<Vec<u8>> {
    // A std_msgs/String whose CDR body is `len` bytes: 4 length bytes, text, NUL.
    let msg = StringMsg { data: "x".repeat(len.saturating_sub(5)) };
    Ok(rcp_msgs::cdr::to_body(&msg)?)
}

fn joint_state_body() -> anyhow::Result<Vec<u8>> {
    let n = 28;
    let msg = JointState {
        header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: String::new() },
        name: (0..n).map(|i| format!("joint_{i:02}")).collect(),
        position: vec![0.1; n],
        velocity: vec![0.0; n],
        effort: vec![0.0; n],
    };
    Ok(rcp_msgs::cdr::to_body(&msg)?)
}

fn image_body() -> anyhow::Result<Vec<u8>> {
    let (w, h) = (640u32, 480u32);
    let msg = Image {
        header: Header::default(),
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data: (0..w * h * 3).map(|i| (i % 251) as u8).collect(),
    };
    Ok(rcp_msgs::cdr::to_body(&msg)?)
}

fn main() -> anyhow::Result<()> {
    rcp_common::logging::init();
    let domain: u16 = std::env::var("RCP_BENCH_DOMAIN").ok().and_then(|v| v.parse().ok()).unwrap_or(97);
    let quick = std::env::var("RCP_BENCH_QUICK").is_ok_and(|v| v == "1");
    let secs = if quick { 1.0 } else { 3.0 };
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let out = tempfile::tempdir()?;
    let shutdown = Shutdown::new();
    let config = RecorderConfig {
        node: RosNodeBuilder::new(NODE_NAME).domain(domain).rosout(false),
        base_dir: out.path().to_owned(),
        output_dir: Some(out.path().to_owned()),
    };
    let recording = runtime.spawn(recorder::run(config, shutdown.clone()));

    let participant = DomainParticipant::new(domain).context("participant")?;
    let publisher = participant.create_publisher(&QosPolicyBuilder::new().build())?;
    let small = string_body(100)?;

    // Paced single streams of 100-byte messages, rising rate, one after another.
    let mut cases: Vec<Vec<Stream>> = [1_000.0, 5_000.0, 10_000.0, 20_000.0, 40_000.0, 80_000.0]
        .iter()
        .map(|&rate| {
            vec![Stream {
                topic: format!("/bench/small_{}", rate as u64),
                dds_type: "std_msgs::msg::dds_::String_",
                rate_hz: rate,
                count: (rate * secs) as usize,
                body: small.clone(),
            }]
        })
        .collect();
    // The target load: 1 kHz JointState and 30 Hz 640x480 RGB images at once.
    let mixed_s = if quick { 2.0 } else { 10.0 };
    cases.push(vec![
        Stream {
            topic: "/bench/joint_states".into(),
            dds_type: "sensor_msgs::msg::dds_::JointState_",
            rate_hz: 1000.0,
            count: (1000.0 * mixed_s) as usize,
            body: joint_state_body()?,
        },
        Stream {
            topic: "/bench/image".into(),
            dds_type: "sensor_msgs::msg::dds_::Image_",
            rate_hz: 30.0,
            count: (30.0 * mixed_s) as usize,
            body: image_body()?,
        },
    ]);

    let mut results: Vec<(Stream, Sent)> = Vec::new();
    for case in &cases {
        let writers: Vec<_> = case.iter().map(|s| writer(&participant, &publisher, s)).collect::<Result<_, _>>()?;
        for s in case {
            wait_matched(&participant, &s.topic)?;
        }
        let sent: Vec<Sent> = std::thread::scope(|scope| {
            let handles: Vec<_> = writers.iter().zip(case).map(|(w, s)| scope.spawn(move || publish(w, s))).collect();
            handles.into_iter().map(|h| h.join().unwrap_or_default()).collect()
        });
        for w in &writers {
            let _ = w.wait_for_acknowledgments(Duration::from_secs(30));
        }
        results.extend(case.iter().cloned().zip(sent));
    }

    shutdown.trigger();
    let report = runtime.block_on(recording)??;
    let recorded: BTreeMap<String, u64> = report
        .metadata
        .topics_with_message_count
        .iter()
        .map(|t| (t.topic_metadata.name.clone(), t.message_count))
        .collect();

    println!("End-to-end DDS -> recorder -> MCAP (RustDDS writers, recorder in-process, domain {domain})");
    println!("{:<24} {:>10} {:>10} {:>10} {:>10} {:>10} {:>8}", "topic", "offered/s", "sent", "achieved/s", "MB/s", "recorded", "lost");
    let mut best_no_loss = 0.0f64;
    for (s, sent) in &results {
        let got = recorded.get(&s.topic).copied().unwrap_or(0) as usize;
        let lost = sent.ok.saturating_sub(got);
        let achieved = sent.ok as f64 / sent.elapsed_s.max(1e-9);
        println!(
            "{:<24} {:>10.0} {:>10} {:>10.0} {:>10.1} {:>10} {:>8}",
            s.topic,
            s.rate_hz,
            sent.ok,
            achieved,
            sent.bytes as f64 / sent.elapsed_s.max(1e-9) / 1e6,
            got,
            lost
        );
        if lost == 0 && s.topic.starts_with("/bench/small_") {
            best_no_loss = best_no_loss.max(achieved);
        }
        if sent.failed > 0 {
            println!("  ({} writes refused by the DDS writer)", sent.failed);
        }
    }
    println!("highest 100 B rate recorded without loss: {best_no_loss:.0} msg/s");
    println!("bag: {} ({} messages, {} bytes)", report.dir.display(), report.stats.messages, report.stats.bytes);
    Ok(())
}
