//! `rcp_bag play` leaves out what would move the robot unless told to publish it, and says so.
use rcp_bagfile::{BagWriter, Durability, History, WriterOptions};

use crate::common::{cdr_string, rcp_bag, string_topic, T0_NS};

/// A bag with /chatter, /joint_trajectory, /initialpose and an action's feedback, `n` messages each.
fn mixed_bag(parent: &std::path::Path, n: u64) -> std::path::PathBuf {
    let dir = parent.join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("bag created");
    let mut ids = vec![];
    for (name, type_name) in [
        ("/chatter", "std_msgs/msg/String"),
        ("/joint_trajectory", "trajectory_msgs/msg/JointTrajectory"),
        ("/initialpose", "geometry_msgs/msg/PoseWithCovarianceStamped"),
        ("/gait_planner/walk/_action/feedback", "rcp_msgs/action/Walk_FeedbackMessage"),
    ] {
        let mut spec = string_topic(name, Durability::Volatile, History::Unknown);
        spec.type_name = type_name.to_string();
        spec.schema_text = None;
        ids.push(w.add_topic(spec).expect("topic added"));
    }
    for i in 0..n {
        for (k, id) in ids.iter().enumerate() {
            let t = T0_NS + 1_000_000 * i + k as u64;
            w.write(*id, t, t, &cdr_string("payload")).expect("message written");
        }
    }
    w.finish().expect("bag finished");
    dir
}

fn dry_run(bag: &std::path::Path, extra: &[&str]) -> (String, String) {
    let bag = bag.to_string_lossy();
    let mut args = vec!["play", "--dry-run", bag.as_ref()];
    args.extend_from_slice(extra);
    let out = rcp_bag(&args).output().expect("rcp_bag ran");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    let count = stderr.lines().find(|l| l.starts_with("dry run:")).unwrap_or_else(|| panic!("no count in {stderr}"));
    (count.to_owned(), stderr)
}

#[test]
fn play_leaves_actuation_topics_out_and_names_them() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = mixed_bag(tmp.path(), 5);
    let (count, stderr) = dry_run(&bag, &[]);
    assert_eq!(count, "dry run: 5 messages", "{stderr}");
    let note: Vec<&str> = stderr.lines().filter(|l| l.contains("leaving out actuation topics")).collect();
    assert_eq!(note.len(), 1, "{stderr}");
    for topic in ["/joint_trajectory", "/initialpose", "/gait_planner/walk/_action/feedback", "--include-actuation"] {
        assert!(note[0].contains(topic), "{topic} not named: {}", note[0]);
    }
    assert!(!note[0].contains("/chatter"), "{}", note[0]);
}

#[test]
fn play_with_include_actuation_publishes_everything() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = mixed_bag(tmp.path(), 5);
    let (count, stderr) = dry_run(&bag, &["--include-actuation"]);
    assert_eq!(count, "dry run: 20 messages", "{stderr}");
    assert!(!stderr.contains("leaving out"), "{stderr}");
}

#[test]
fn a_listed_actuation_topic_is_still_left_out_without_the_flag() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let bag = mixed_bag(tmp.path(), 5);
    let (count, stderr) = dry_run(&bag, &["--topics", "/joint_trajectory", "/chatter"]);
    assert_eq!(count, "dry run: 5 messages", "{stderr}");
    assert!(stderr.contains("leaving out actuation topics (replaying them would move the robot): /joint_trajectory;"), "{stderr}");
    let (count, _) = dry_run(&bag, &["--include-actuation", "--topics", "/joint_trajectory", "/chatter"]);
    assert_eq!(count, "dry run: 10 messages");
}
