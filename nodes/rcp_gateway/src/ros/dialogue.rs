//! The dialogue as ROS messages: transcript entries as `rcp_msgs/RcpLine` (with the session's profile, learnt from
//! its accepted CONNECT), robot events and the gateway's own notifications as `rcp_msgs/Notification`. Pure.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::rcp::{Notification, RcpLine};

use crate::robot::RobotEvent;
use crate::transcript::{Direction, TranscriptEntry};

/// Sessions whose profile is remembered; beyond it the oldest are forgotten (a dropped connection leaves no line
/// that says it ended).
const MAX_SESSIONS_TRACKED: usize = 4096;
/// The same notification text for several sessions within this window is published once.
const NOTIFY_DEDUP_WINDOW: Duration = Duration::from_millis(500);
/// Recent notification texts kept for that.
const NOTIFY_DEDUP_DEPTH: usize = 64;

/// A wall-clock time as a ROS time.
pub fn ros_time(t: SystemTime) -> Time {
    let ns = t.duration_since(UNIX_EPOCH).map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)).unwrap_or(0);
    Time::from_nanos(ns)
}

/// Builds `RcpLine`s, remembering each session's profile from its CONNECT and the reply that accepted it.
#[derive(Debug, Default)]
pub struct LineBuilder {
    profiles: BTreeMap<u64, String>,
    /// CONNECTs awaiting their reply: (session, command id) -> profile.
    pending: BTreeMap<(u64, u64), String>,
}

fn first_word_is(text: &str, word: &str) -> bool {
    text.split_whitespace().next().is_some_and(|w| w.eq_ignore_ascii_case(word))
}

impl LineBuilder {
    /// The message for one entry.
    pub fn line(&mut self, entry: &TranscriptEntry) -> RcpLine {
        let command = entry.command.map_or(0, |c| c.0);
        match entry.direction {
            Direction::In => {
                if first_word_is(&entry.text, "CONNECT") {
                    if let Some(profile) = entry.text.split_whitespace().nth(1) {
                        self.pending.insert((entry.session, command), profile.to_ascii_lowercase());
                    }
                }
                if first_word_is(&entry.text, "DISCONNECT") {
                    self.pending.insert((entry.session, command), String::new());
                }
            }
            Direction::Out => {
                if let Some(profile) = self.pending.remove(&(entry.session, command)) {
                    if entry.text.starts_with("OK COMMAND") {
                        if profile.is_empty() {
                            self.profiles.remove(&entry.session);
                        } else {
                            self.profiles.insert(entry.session, profile);
                        }
                    }
                }
            }
        }
        while self.profiles.len() > MAX_SESSIONS_TRACKED {
            self.profiles.pop_first();
        }
        while self.pending.len() > MAX_SESSIONS_TRACKED {
            self.pending.pop_first();
        }
        RcpLine {
            stamp: ros_time(entry.stamp),
            session_id: u32::try_from(entry.session).unwrap_or(u32::MAX),
            direction: match entry.direction {
                Direction::In => RcpLine::DIRECTION_IN,
                Direction::Out => RcpLine::DIRECTION_OUT,
            },
            command_id: command,
            profile: self.profiles.get(&entry.session).cloned().unwrap_or_default(),
            text: entry.text.clone(),
        }
    }
}

/// A robot event as a notification message (published once, whoever is connected).
pub fn event_notification(event: &RobotEvent, stamp: SystemTime) -> Notification {
    let (kind, subject, text) = match event {
        RobotEvent::ObjectDetected { object, x_m, y_m } => {
            ("object_detected", object.as_str().to_owned(), format!("at {x_m:.3} {y_m:.3}"))
        }
        RobotEvent::ObjectLost { object } => ("object_lost", object.as_str().to_owned(), "out of view".to_owned()),
        RobotEvent::Link { status, text } => ("link", status.to_string(), text.clone()),
        RobotEvent::Fault { source, text } => ("fault", source.clone(), text.clone()),
    };
    Notification { stamp: ros_time(stamp), kind: kind.to_owned(), subject, text }
}

/// Picks the gateway's own notifications (control and progress) out of the outgoing lines, once however many
/// sessions receive them. Robot events are published from the events themselves, not from here.
#[derive(Debug, Default)]
pub struct NotificationPicker {
    recent: VecDeque<(SystemTime, String)>,
}

impl NotificationPicker {
    pub fn pick(&mut self, entry: &TranscriptEntry) -> Option<Notification> {
        if entry.direction != Direction::Out {
            return None;
        }
        let mut words = entry.text.split_whitespace();
        if words.next() != Some("NOTIFY") {
            return None;
        }
        let kind = words.next()?;
        let (kind, subject) = match kind {
            "CONTROL" => ("control", words.next().unwrap_or_default().to_ascii_lowercase()),
            "PROGRESS" => ("progress", words.next().unwrap_or_default().to_owned()),
            _ => return None,
        };
        while self.recent.front().is_some_and(|(t, _)| {
            entry.stamp.duration_since(*t).is_ok_and(|age| age > NOTIFY_DEDUP_WINDOW)
        }) {
            self.recent.pop_front();
        }
        if self.recent.iter().any(|(_, text)| *text == entry.text) {
            return None;
        }
        if self.recent.len() >= NOTIFY_DEDUP_DEPTH {
            self.recent.pop_front();
        }
        self.recent.push_back((entry.stamp, entry.text.clone()));
        Some(Notification { stamp: ros_time(entry.stamp), kind: kind.to_owned(), subject, text: entry.text.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_protocol::encode::LinkStatus;
    use rcp_protocol::{CommandId, ObjectId};

    fn entry(session: u64, direction: Direction, command: Option<u64>, text: &str) -> TranscriptEntry {
        TranscriptEntry { session, direction, command: command.map(CommandId), text: text.into(), stamp: SystemTime::now() }
    }

    #[test]
    fn the_profile_is_known_from_the_accepted_connect_until_disconnect() {
        let mut b = LineBuilder::default();
        let greeting = b.line(&entry(1, Direction::Out, None, "OK RCP 1.0 rcp_gateway ready, session 1"));
        assert_eq!((greeting.profile.as_str(), greeting.command_id, greeting.direction), ("", 0, RcpLine::DIRECTION_OUT));
        b.line(&entry(1, Direction::In, Some(1), "CONNECT operator ***"));
        assert_eq!(b.line(&entry(1, Direction::Out, Some(1), "KO COMMAND 1 BAD_SECRET ...")).profile, "");
        let connect = b.line(&entry(1, Direction::In, Some(2), "connect Operator ***"));
        assert_eq!((connect.direction, connect.command_id, connect.session_id), (RcpLine::DIRECTION_IN, 2, 1));
        let accepted = b.line(&entry(1, Direction::Out, Some(2), "OK COMMAND 2 COMPLETED SESSION 1 PROFILE operator CONTROL"));
        assert_eq!(accepted.profile, "operator");
        assert_eq!(b.line(&entry(2, Direction::In, Some(3), "QUERY POSITION")).profile, "", "another session");
        assert_eq!(b.line(&entry(1, Direction::In, Some(4), "DISCONNECT")).profile, "operator");
        b.line(&entry(1, Direction::Out, Some(4), "OK COMMAND 4 COMPLETED"));
        assert_eq!(b.line(&entry(1, Direction::Out, None, "NOTIFY SESSION CLOSING disconnect")).profile, "");
    }

    #[test]
    fn a_notification_to_many_sessions_is_published_once() {
        let mut p = NotificationPicker::default();
        let taken = entry(2, Direction::Out, None, "NOTIFY CONTROL TAKEN 1 operator");
        let n = p.pick(&taken).expect("control notification");
        assert_eq!((n.kind.as_str(), n.subject.as_str()), ("control", "taken"));
        assert_eq!(p.pick(&entry(3, Direction::Out, None, "NOTIFY CONTROL TAKEN 1 operator")), None);
        let progress = p.pick(&entry(1, Direction::Out, Some(7), "NOTIFY PROGRESS 7 0.50 step 2 of 4")).expect("progress");
        assert_eq!((progress.kind.as_str(), progress.subject.as_str()), ("progress", "7"));
        assert_eq!(p.pick(&entry(1, Direction::Out, None, "NOTIFY OBJECT LOST OBJECT(antenna)")), None, "robot events come from the events");
        assert_eq!(p.pick(&entry(1, Direction::In, Some(8), "NOTIFY CONTROL TAKEN 1 operator")), None);
        let mut later = taken.clone();
        later.stamp += Duration::from_secs(2);
        assert!(p.pick(&later).is_some(), "the same event again later is a new one");
    }

    #[test]
    fn robot_events_become_notifications() {
        let t = SystemTime::now();
        let object = ObjectId::new("antenna").expect("valid");
        let n = event_notification(&RobotEvent::ObjectDetected { object: object.clone(), x_m: 2.2, y_m: 0.1 }, t);
        assert_eq!((n.kind.as_str(), n.subject.as_str(), n.text.as_str()), ("object_detected", "antenna", "at 2.200 0.100"));
        assert_eq!(event_notification(&RobotEvent::ObjectLost { object }, t).kind, "object_lost");
        let n = event_notification(&RobotEvent::Link { status: LinkStatus::Down, text: "outage".into() }, t);
        assert_eq!((n.kind.as_str(), n.subject.as_str()), ("link", LinkStatus::Down.to_string().as_str()));
        let n = event_notification(&RobotEvent::Fault { source: "/gait_planner".into(), text: "left".into() }, t);
        assert_eq!((n.kind.as_str(), n.subject.as_str(), n.text.as_str()), ("fault", "/gait_planner", "left"));
        assert_eq!(n.stamp, ros_time(t));
        assert!(n.stamp.to_nanos() > 0);
    }
}
