//! Writes a bag of every kind of topic the system records (standard and project types, every
//! action's feedback and status, latched topics, RCP sessions, a type without known definition), for
//! the interop tests and for trying `rcp_bag`. Every topic of a known type carries its type hash, as
//! the recorder writes it, so readers that verify hashes check each one. Prints, as JSON on stdout, how many messages it wrote per topic.
//!
//! usage: sample_bag <bag dir> [messages per topic] [split bytes]
use std::collections::BTreeMap;
use std::path::PathBuf;

use rcp_bagfile::{BagWriter, Durability, History, QosProfile, Reliability, SessionEvent, TopicSpec, WriterOptions};
use rcp_msgs::rcp::FeedbackMessage;
use rcp_msgs::{action_msgs, geometry_msgs, nav_msgs, rcp, sensor_msgs, std_msgs, tf2_msgs, trajectory_msgs, RosMessage};

fn qos(latched: bool) -> Vec<QosProfile> {
    vec![QosProfile {
        reliability: Reliability::Reliable,
        durability: if latched { Durability::TransientLocal } else { Durability::Volatile },
        history: if latched { History::KeepLast { depth: 1 } } else { History::Unknown },
    }]
}

fn spec<T: RosMessage>(topic: &str, latched: bool) -> TopicSpec {
    TopicSpec {
        name: topic.into(),
        type_name: T::TYPE_NAME.into(),
        offered_qos: qos(latched),
        type_hash: rcp_msgs::type_hash(T::TYPE_NAME).ok(),
        schema_text: rcp_msgs::schema_text(T::TYPE_NAME).ok(),
    }
}

fn payloads<T: RosMessage>(n: u32) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            let m: T = rcp_msgs::sample::sample(i).unwrap_or_default();
            rcp_msgs::cdr::to_bytes(&m).unwrap_or_default()
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().ok_or("usage: sample_bag <bag dir> [messages per topic] [split bytes]")?);
    let n: u32 = args.next().map(|a| a.parse()).transpose()?.unwrap_or(100);
    let split: Option<u64> = args.next().map(|a| a.parse()).transpose()?;
    let opts = WriterOptions {
        split_max_bytes: split,
        chunk_size_bytes: split.map_or(1024 * 1024, |s| (s / 4).max(1024)),
        ..WriterOptions::default()
    };
    let mut w = BagWriter::create(&dir, opts)?;
    let mut topics: Vec<(rcp_bagfile::TopicId, String, Vec<Vec<u8>>)> = Vec::new();
    let mut add = |w: &mut BagWriter, s: TopicSpec, data: Vec<Vec<u8>>| -> Result<(), rcp_bagfile::BagError> {
        let name = s.name.clone();
        topics.push((w.add_topic(s)?, name, data));
        Ok(())
    };
    add(&mut w, spec::<std_msgs::String>("/robot_description", true), payloads::<std_msgs::String>(1))?;
    add(&mut w, spec::<tf2_msgs::TFMessage>("/tf_static", true), payloads::<tf2_msgs::TFMessage>(1))?;
    add(&mut w, spec::<sensor_msgs::JointState>("/joint_states", false), payloads::<sensor_msgs::JointState>(n))?;
    add(&mut w, spec::<tf2_msgs::TFMessage>("/tf", false), payloads::<tf2_msgs::TFMessage>(n))?;
    add(&mut w, spec::<nav_msgs::Odometry>("/odom", false), payloads::<nav_msgs::Odometry>(n))?;
    add(&mut w, spec::<geometry_msgs::PoseStamped>("/sim/ground_truth", false), payloads::<geometry_msgs::PoseStamped>(n))?;
    add(&mut w, spec::<trajectory_msgs::JointTrajectory>("/joint_trajectory", false), payloads::<trajectory_msgs::JointTrajectory>(n / 10 + 1))?;
    // The topics an action server offers that a recorder sees: feedback (types derived from the action)
    // and status, for every action of the project.
    add(&mut w, spec::<FeedbackMessage<rcp::WalkFeedback>>("/gait_planner/walk/_action/feedback", false), payloads::<FeedbackMessage<rcp::WalkFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<FeedbackMessage<rcp::TurnFeedback>>("/gait_planner/turn/_action/feedback", false), payloads::<FeedbackMessage<rcp::TurnFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<FeedbackMessage<rcp::GoToFeedback>>("/gait_planner/goto/_action/feedback", false), payloads::<FeedbackMessage<rcp::GoToFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<FeedbackMessage<rcp::GrabFeedback>>("/arm_planner/grab/_action/feedback", false), payloads::<FeedbackMessage<rcp::GrabFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<FeedbackMessage<rcp::DropFeedback>>("/arm_planner/drop/_action/feedback", false), payloads::<FeedbackMessage<rcp::DropFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<FeedbackMessage<rcp::MoveHeadFeedback>>("/arm_planner/move_head/_action/feedback", false), payloads::<FeedbackMessage<rcp::MoveHeadFeedback>>(n / 10 + 1))?;
    add(&mut w, spec::<action_msgs::GoalStatusArray>("/gait_planner/walk/_action/status", true), payloads::<action_msgs::GoalStatusArray>(2))?;
    let mut unknown = spec::<std_msgs::String>("/unknown_thing", false);
    unknown.type_name = "vendor_msgs/msg/Thing".into();
    unknown.schema_text = None;
    unknown.type_hash = None;
    add(&mut w, unknown, payloads::<std_msgs::String>(3))?;

    let t0: u64 = 1_760_000_000_000_000_000;
    let lines = [(0u8, "CONNECT operator"), (1, "OK COMMAND 1 COMPLETED"), (0, "QUERY POSITION"), (0, "DISCONNECT")];
    let mut transcript = Vec::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut events = Vec::new();
    for (k, (dir_, text)) in lines.iter().enumerate() {
        let line = rcp::RcpLine { session_id: 1, direction: *dir_, command_id: k as u64, profile: "operator".into(), text: (*text).into(), ..Default::default() };
        transcript.push((t0 + (k as u64 + 1) * 50_000_000, rcp_msgs::cdr::to_bytes(&line)?));
    }
    let rcp_topic = w.add_topic(spec::<rcp::RcpLine>("/rcp/transcript", false))?;
    let mut tracker = rcp_bagfile::SessionTracker::new();
    let mut all: Vec<(u64, rcp_bagfile::TopicId, String, Vec<u8>)> = Vec::new();
    for (i, (id, name, data)) in topics.into_iter().enumerate() {
        let len = data.len() as u64;
        for (j, d) in data.into_iter().enumerate() {
            // Spread each topic over one second, offset per topic so times interleave.
            let t = t0 + (j as u64) * 1_000_000_000 / len.max(1) + i as u64 * 1000;
            all.push((t, id, name.clone(), d));
        }
    }
    for (t, d) in transcript {
        all.push((t, rcp_topic, "/rcp/transcript".into(), d));
    }
    all.sort_by_key(|(t, ..)| *t);
    for (t, id, name, d) in all {
        if name == "/rcp/transcript" {
            let line: rcp::RcpLine = rcp_msgs::cdr::from_bytes(&d)?;
            if let Some(e) = tracker.observe(line.session_id, line.direction == rcp::RcpLine::DIRECTION_IN, &line.profile, &line.text, t) {
                events.push(e.clone());
                w.session_event(e)?;
            }
        }
        w.write(id, t, t, &d)?;
        *counts.entry(name).or_insert(0) += 1;
    }
    w.tick(t0 + 2_000_000_000)?;
    w.finish()?;
    let begins = events.iter().filter(|e| matches!(e, SessionEvent::Begin { .. })).count();
    println!("{}", serde_json::json!({ "counts": counts, "sessions": begins }));
    Ok(())
}
