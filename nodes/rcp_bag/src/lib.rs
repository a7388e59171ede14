//! rcp_bag: info, play, sessions and recover on rosbag2 MCAP bags.
//!
//! `main.rs` parses [`Cli`] and calls [`run`]; everything here is callable in-process by tests.
//! Results go to the writer `run` is given (stdout in the binary); long operations print a progress
//! line a second on stderr. A reader that goes away (`rcp_bag info BAG | head -1`) ends the command
//! with an error [`is_broken_pipe`] recognises, never a panic.
//!
//! `play` is safe by default: topics that would move the robot or call its services ([`is_actuation`]) are
//! left out, with one line on stderr naming them, unless `--include-actuation` is given.
pub mod dds;
pub mod pacing;

use std::collections::BTreeSet;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::{Parser, Subcommand};
use rcp_bagfile::{Bag, MessageFilter, TopicInfo};

use crate::pacing::{due_after, next_step, progress_due, Step};

/// Writes a progress or diagnostic line on stderr. Best effort: `eprintln!` would panic when
/// stderr is a closed pipe, and a lost progress line must not stop a play or a recovery.
macro_rules! note {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// Topic and type of the simulated clock `--clock` publishes.
pub const CLOCK_TOPIC: &str = "/clock";
pub const CLOCK_TYPE: &str = "rosgraph_msgs/msg/Clock";
/// Node name shown while playing.
pub const PLAYER_NODE: &str = "/rcp_bag_player";
/// How long the player may sleep before looking at a stop request again.
const MAX_SLEEP: Duration = Duration::from_millis(20);
const PROGRESS_EVERY: Duration = Duration::from_secs(1);

#[derive(Debug, Parser)]
#[command(name = "rcp_bag", about = "info, play, sessions and recover on rosbag2 MCAP bags")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Files, size, duration, start/end, message count, topics (like `ros2 bag info`).
    Info { bag: PathBuf },
    /// RCP sessions in the bag, numbered from 1, with times and profile.
    Sessions {
        bag: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Make a damaged or unfinished bag (a recorder killed hard, a bad disk) readable again.
    ///
    /// Every file without a summary, or with a record that does not read, is rebuilt from every record
    /// that does: a bad chunk is skipped and reading goes on at the next good one. The rebuilt file
    /// takes the original name, so every tool opens the bag as before; the original bytes are kept,
    /// untouched, as `<file>.damaged` (a replaced metadata.yaml as `metadata.yaml.damaged`), never
    /// deleted or overwritten. What could not be read is listed: byte ranges, and messages per topic
    /// where the file says. A bag with nothing wrong is left as it is.
    Recover { bag: PathBuf },
    /// Publish the bag's messages with their original timing.
    Play(PlayArgs),
}

#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {
    pub bag: PathBuf,
    /// Speed factor (2 = twice as fast).
    #[arg(short, long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again at the end, until stopped.
    #[arg(short, long = "loop")]
    pub loop_: bool,
    /// Skip this many seconds from the start of the bag (or of the session).
    #[arg(long, default_value_t = 0.0)]
    pub start_offset: f64,
    /// Only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Publish rosgraph_msgs/Clock on /clock with the bag's time.
    #[arg(long)]
    pub clock: bool,
    /// Only the time range of RCP session N (see `rcp_bag sessions`).
    #[arg(long)]
    pub session: Option<usize>,
    /// DDS domain to play into (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    pub domain: Option<u16>,
    /// Go through the bag with its timing but publish nothing (checks the bag end to end).
    #[arg(long)]
    pub dry_run: bool,
    /// Wait this long after creating the writers before the first message, so subscribers match.
    #[arg(long, default_value_t = 1.5)]
    pub wait_for_subscribers_s: f64,
    /// Also publish the topics that move the robot or call its services (/joint_trajectory, /initialpose,
    /// actions' `_action/` topics, service requests and replies), left out by default: replaying them into a
    /// live domain drives the real robot.
    #[arg(long)]
    pub include_actuation: bool,
}

/// Topics whose messages the robot acts on: a trajectory it executes, a pose fix its estimate takes.
pub const ACTUATION_TOPICS: [&str; 2] = ["/joint_trajectory", "/initialpose"];
/// The type the simulator and a real robot execute, whatever topic it was recorded on.
pub const TRAJECTORY_TYPE: &str = "trajectory_msgs/msg/JointTrajectory";

/// Whether replaying the topic `name` of type `type_name` could move the robot or call one of its services:
/// the [`ACTUATION_TOPICS`], any topic of [`TRAJECTORY_TYPE`], every action's hidden topics (`/x/_action/...`:
/// goals, cancels, results, feedback and status) and every service's (request and reply topics, `rq/`/`rr/`
/// names, rosbag2's `_service_event` topics, any `.../srv/...` type).
pub fn is_actuation(name: &str, type_name: &str) -> bool {
    ACTUATION_TOPICS.contains(&name)
        || type_name == TRAJECTORY_TYPE
        || name.contains("/_action/")
        || name.ends_with("/_service_event")
        || name.starts_with("rq/")
        || name.starts_with("rr/")
        || type_name.contains("/srv/")
}

/// The topics a play publishes: those of the bag that `requested` names (all when it is empty), less the
/// actuation topics unless `include_actuation`. Returns the topic filter (`None`: every topic) and the names
/// left out as actuation, sorted.
pub fn play_topics<'a>(
    bag_topics: impl IntoIterator<Item = (&'a str, &'a str)>,
    requested: &[String],
    include_actuation: bool,
) -> (Option<BTreeSet<String>>, Vec<String>) {
    let requested: Option<BTreeSet<&str>> = (!requested.is_empty()).then(|| requested.iter().map(String::as_str).collect());
    let mut kept = BTreeSet::new();
    let mut left_out = BTreeSet::new();
    for (name, type_name) in bag_topics {
        if requested.as_ref().is_some_and(|r| !r.contains(name)) {
            continue;
        }
        if !include_actuation && is_actuation(name, type_name) {
            left_out.insert(name.to_owned());
        } else {
            kept.insert(name.to_owned());
        }
    }
    // Without a request and with nothing left out, no filter at all: the reader then skips no channel lookup.
    let filter = match (requested, left_out.is_empty()) {
        (None, true) => None,
        (Some(r), true) => Some(r.into_iter().map(str::to_owned).collect()),
        (_, false) => Some(kept),
    };
    (filter, left_out.into_iter().collect())
}

/// The line `play` prints when it leaves topics out.
pub fn left_out_line(left_out: &[String]) -> String {
    format!(
        "play: leaving out actuation topics (replaying them would move the robot): {}; --include-actuation publishes them",
        left_out.join(", ")
    )
}

/// Where played messages go.
pub trait Sink {
    fn publish(&mut self, topic: &TopicInfo, data: &[u8]) -> Result<()>;
}

/// Counts what would have been published.
#[derive(Debug, Default)]
pub struct CountingSink {
    pub count: u64,
}

impl Sink for CountingSink {
    fn publish(&mut self, _topic: &TopicInfo, _data: &[u8]) -> Result<()> {
        self.count += 1;
        Ok(())
    }
}

/// Runs one command, writing its results to `out`. `stop` ends playback (set from SIGINT/SIGTERM
/// by `main`).
pub fn run(cli: Cli, stop: Arc<AtomicBool>, out: &mut dyn Write) -> Result<()> {
    match cli.command {
        Command::Info { bag } => {
            let info = Bag::open(&bag)?.info().with_context(|| format!("reading {}", bag.display()))?;
            write!(out, "{info}")?;
        }
        Command::Sessions { bag, json } => sessions(&bag, json, out)?,
        Command::Recover { bag } => recover(&bag, out)?,
        Command::Play(args) => play(&args, &stop)?,
    }
    // A buffered writer's last bytes may fail only here; flushing on drop would lose that error.
    out.flush()?;
    Ok(())
}

/// Whether the command failed only because the reader of its output went away (a closed pipe):
/// the reader has all it wanted, so the binary ends quietly instead of reporting an error.
pub fn is_broken_pipe(error: &anyhow::Error) -> bool {
    error
        .chain()
        .any(|e| e.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
}


fn sessions(bag: &std::path::Path, json: bool, out: &mut dyn Write) -> Result<()> {
    let s = Bag::open(bag)?.sessions()?;
    if json {
        let v: Vec<_> = s
            .iter()
            .enumerate()
            .map(|(i, s)| {
                serde_json::json!({"index": i + 1, "session_id": s.session_id, "profile": s.profile,
                    "start_ns": s.start_ns, "end_ns": s.end_ns})
            })
            .collect();
        writeln!(out, "{}", serde_json::Value::Array(v))?;
        return Ok(());
    }
    writeln!(out, "{:>3}  {:>10}  {:<16} {:>20}  {:>12}", "N", "session id", "profile", "start (s)", "duration (s)")?;
    for (i, s) in s.iter().enumerate() {
        let dur = s.end_ns.map_or("open".to_string(), |e| format!("{:.3}", e.saturating_sub(s.start_ns) as f64 / 1e9));
        writeln!(out, "{:>3}  {:>10}  {:<16} {:>20.3}  {:>12}", i + 1, s.session_id, s.profile, s.start_ns as f64 / 1e9, dur)?;
    }
    Ok(())
}

fn recover(bag: &std::path::Path, out: &mut dyn Write) -> Result<()> {
    let mut last = Instant::now();
    let report = rcp_bagfile::recover_bag(bag, &mut |p| {
        if progress_due(Duration::ZERO, last.elapsed(), PROGRESS_EVERY) || p.done_bytes == p.total_bytes {
            last = Instant::now();
            note!("recover: {} {:.0}%", p.file.display(), 100.0 * p.done_bytes as f64 / p.total_bytes.max(1) as f64);
        }
    })?;
    for f in &report.files {
        match f {
            rcp_bagfile::FileRecovery::Complete { path } => note!("{}: complete, untouched", path.display()),
            rcp_bagfile::FileRecovery::Rebuilt { path, kept_as, messages, chunks, lost, without_channel } => {
                note!("{}: rebuilt, {messages} messages in {chunks} chunks; original kept as {}", path.display(), kept_as.display());
                for l in lost {
                    let counts = if l.messages_by_topic.is_empty() {
                        "messages unknown".to_string()
                    } else {
                        let per_topic: Vec<String> = l.messages_by_topic.iter().map(|(t, n)| format!("{t}: {n}")).collect();
                        format!("{} messages ({})", l.messages_by_topic.values().sum::<u64>(), per_topic.join(", "))
                    };
                    note!("  lost bytes {}..{} ({} bytes, {counts}): {}", l.start, l.end, l.end - l.start, l.reason);
                }
                for (channel, n) in without_channel {
                    note!("  lost {n} messages of channel {channel}, whose definition was in a lost range");
                }
            }
        }
    }
    if let Some(kept) = &report.metadata_kept_as {
        note!("previous metadata.yaml kept as {}", kept.display());
    }
    writeln!(out, "{} messages, metadata.yaml rebuilt", report.metadata.message_count)?;
    Ok(())
}

/// The log-time window and timing origin of a play.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub origin_ns: u64,
    pub end_ns: Option<u64>,
}

/// Works out which part of the bag to play. Pure apart from reading the bag's summary.
pub fn play_window(bag: &Bag, args: &PlayArgs) -> Result<Window> {
    let info = bag.info()?;
    let (mut start, mut end) = (info.start_ns.unwrap_or(0), None);
    if let Some(n) = args.session {
        let sessions = bag.sessions()?;
        let Some(s) = n.checked_sub(1).and_then(|i| sessions.get(i)) else {
            bail!("no session {n}: the bag has {} (see `rcp_bag sessions`)", sessions.len());
        };
        start = s.start_ns;
        end = Some(s.end_ns.map_or(info.end_ns.unwrap_or(u64::MAX), |e| e) + 1);
    }
    if !(args.start_offset.is_finite() && args.start_offset >= 0.0) {
        bail!("--start-offset must be a non-negative number of seconds");
    }
    Ok(Window { origin_ns: start + (args.start_offset * 1e9) as u64, end_ns: end })
}

fn clock_cdr(ns: u64) -> Vec<u8> {
    let mut v = vec![0x00, 0x01, 0x00, 0x00];
    v.extend_from_slice(&i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX).to_le_bytes());
    v.extend_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    v
}

fn play(args: &PlayArgs, stop: &AtomicBool) -> Result<()> {
    let bag = Bag::open(&args.bag)?;
    if args.rate <= 0.0 || !args.rate.is_finite() {
        bail!("--rate must be positive");
    }
    let window = play_window(&bag, args)?;
    let bag_topics = bag.info()?.topics;
    let (topics, left_out) = play_topics(
        bag_topics.iter().map(|t| (t.name.as_str(), t.type_name.as_str())),
        &args.topics,
        args.include_actuation,
    );
    if !left_out.is_empty() {
        note!("{}", left_out_line(&left_out));
    }
    if args.dry_run {
        let mut sink = CountingSink::default();
        play_once(&bag, args, window, topics.clone(), &mut sink, stop)?;
        note!("dry run: {} messages", sink.count);
        return Ok(());
    }
    let domain = match args.domain {
        Some(d) => d,
        None => std::env::var("ROS_DOMAIN_ID").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(0),
    };
    let mut sink = dds::DdsSink::new(domain)?;
    for t in bag_topics {
        if topics.as_ref().is_none_or(|s| s.contains(&t.name)) {
            let info = TopicInfo {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                message_encoding: t.serialization_format.clone(),
                transient_local: false,
                qos_yaml: t.qos_yaml.clone(),
                type_hash: String::new(),
            };
            sink.prepare(&info, t.message_count)?;
        }
    }
    tracing::info!(node = PLAYER_NODE, domain, "writers created; waiting for subscribers to match");
    let wait = Duration::from_secs_f64(args.wait_for_subscribers_s.max(0.0));
    let t = Instant::now();
    while t.elapsed() < wait && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(MAX_SLEEP);
    }
    loop {
        play_once(&bag, args, window, topics.clone(), &mut sink, stop)?;
        if !args.loop_ || stop.load(Ordering::Relaxed) {
            return Ok(());
        }
    }
}

/// One pass over the window with the original timing. Returns the number of messages sent.
pub fn play_once(
    bag: &Bag,
    args: &PlayArgs,
    window: Window,
    topics: Option<BTreeSet<String>>,
    sink: &mut dyn Sink,
    stop: &AtomicBool,
) -> Result<u64> {
    let filter = MessageFilter { topics, start_ns: Some(window.origin_ns), end_ns: window.end_ns, tolerate_truncation: false };
    let clock_topic = TopicInfo {
        name: CLOCK_TOPIC.into(),
        type_name: CLOCK_TYPE.into(),
        message_encoding: "cdr".into(),
        transient_local: false,
        qos_yaml: String::new(),
        type_hash: String::new(),
    };
    let start = Instant::now();
    let mut last_progress = Duration::ZERO;
    let mut sent = 0u64;
    for m in bag.messages(filter)? {
        let m = m?;
        let due = due_after(window.origin_ns, m.log_time_ns, args.rate);
        loop {
            let elapsed = start.elapsed();
            if args.clock {
                let now_ns = window.origin_ns + (elapsed.as_nanos() as f64 * args.rate) as u64;
                sink.publish(&clock_topic, &clock_cdr(now_ns.min(m.log_time_ns)))?;
            }
            match next_step(due, elapsed, MAX_SLEEP, stop.load(Ordering::Relaxed)) {
                Step::Send => break,
                Step::Sleep(d) => std::thread::sleep(d),
                Step::Stop => return Ok(sent),
            }
        }
        sink.publish(&m.topic, &m.data)?;
        sent += 1;
        let now = start.elapsed();
        if progress_due(last_progress, now, PROGRESS_EVERY) {
            last_progress = now;
            note!("play: {sent} messages, bag time +{:.1}s", m.log_time_ns.saturating_sub(window.origin_ns) as f64 / 1e9);
        }
    }
    Ok(sent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actuation_topics_are_the_ones_the_robot_acts_on() {
        for (name, type_name) in [
            ("/joint_trajectory", TRAJECTORY_TYPE),
            ("/initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped"),
            ("/arm/planned", TRAJECTORY_TYPE),
            ("/gait_planner/walk/_action/feedback", "rcp_msgs/action/Walk_FeedbackMessage"),
            ("/gait_planner/walk/_action/status", "action_msgs/msg/GoalStatusArray"),
            ("/gait_planner/walk/_action/send_goal", "rcp_msgs/action/Walk_SendGoal_Request"),
            ("/arm_planner/list_grab_strategies/_service_event", "rcp_msgs/srv/ListGrabStrategies_Event"),
            ("rq/arm_planner/list_grab_strategiesRequest", "rcp_msgs/srv/ListGrabStrategies_Request"),
            ("rr/arm_planner/list_grab_strategiesReply", "rcp_msgs/srv/ListGrabStrategies_Response"),
        ] {
            assert!(is_actuation(name, type_name), "{name} ({type_name})");
        }
        for (name, type_name) in [
            ("/joint_states", "sensor_msgs/msg/JointState"),
            ("/joint_trajectory_status", "rcp_msgs/msg/TrajectoryStatus"),
            ("/tf", "tf2_msgs/msg/TFMessage"),
            ("/rcp/transcript", "rcp_msgs/msg/RcpLine"),
            ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
        ] {
            assert!(!is_actuation(name, type_name), "{name} ({type_name})");
        }
    }

    const BAG: [(&str, &str); 4] = [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/joint_trajectory", TRAJECTORY_TYPE),
        ("/initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
    ];

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn play_leaves_actuation_out_unless_asked() {
        let (filter, left_out) = play_topics(BAG, &[], false);
        assert_eq!(filter, Some(names(&["/joint_states", "/tf"]).into_iter().collect()));
        assert_eq!(left_out, names(&["/initialpose", "/joint_trajectory"]));
        assert_eq!(play_topics(BAG, &[], true), (None, vec![]));
    }

    #[test]
    fn a_requested_actuation_topic_still_needs_the_flag() {
        let asked = names(&["/joint_trajectory", "/tf"]);
        let (filter, left_out) = play_topics(BAG, &asked, false);
        assert_eq!(filter, Some(names(&["/tf"]).into_iter().collect()));
        assert_eq!(left_out, names(&["/joint_trajectory"]));
        let (filter, left_out) = play_topics(BAG, &asked, true);
        assert_eq!(filter, Some(asked.into_iter().collect()));
        assert!(left_out.is_empty());
    }

    #[test]
    fn the_left_out_line_names_the_topics_and_the_flag() {
        let line = left_out_line(&names(&["/initialpose", "/joint_trajectory"]));
        assert!(line.contains("/initialpose, /joint_trajectory"), "{line}");
        assert!(line.contains("--include-actuation"), "{line}");
        assert!(!line.contains('\n'));
    }
}
