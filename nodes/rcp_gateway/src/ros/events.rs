//! Robot data turned into the changes the gateway notifies: objects coming into and out of view (with a hold-off so
//! one missed camera frame does not flap), link state changes, rejected trajectories and nodes leaving the graph.
//! Pure: each tracker takes the time as an argument.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rcp_msgs::rcp::{LinkState, ObjectDetections, TrajectoryStatus};
use rcp_protocol::encode::LinkStatus;
use rcp_protocol::ObjectId;

use crate::robot::RobotEvent;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Tracked {
    visible: bool,
    last_seen: Instant,
}

/// Turns camera frames into `ObjectDetected` / `ObjectLost`: an object is detected on its first frame, and lost
/// once it has been missing for `hold_off`.
#[derive(Debug, Clone)]
pub struct DetectionTracker {
    hold_off: Duration,
    objects: BTreeMap<String, Tracked>,
}

impl DetectionTracker {
    pub fn new(hold_off: Duration) -> Self {
        DetectionTracker { hold_off, objects: BTreeMap::new() }
    }

    /// One camera frame at `now`: the changes it brings, detections first.
    pub fn on_frame(&mut self, now: Instant, frame: &ObjectDetections) -> Vec<RobotEvent> {
        let mut events = Vec::new();
        for d in frame.detections.iter().filter(|d| d.visible) {
            // An id RCP cannot write (`OBJECT(...)` allows letters, digits, `_ - .`) cannot be notified.
            let Some(object) = ObjectId::new(&d.object_id) else { continue };
            let entry = self.objects.entry(d.object_id.clone()).or_insert(Tracked { visible: false, last_seen: now });
            entry.last_seen = now;
            if !entry.visible {
                entry.visible = true;
                events.push(RobotEvent::ObjectDetected { object, x_m: d.position.x, y_m: d.position.y });
            }
        }
        events.extend(self.expire(now));
        events
    }

    /// Objects missing for the hold-off at `now` are lost (also called without frames, so a camera that stops
    /// altogether still ends its detections).
    pub fn expire(&mut self, now: Instant) -> Vec<RobotEvent> {
        let mut events = Vec::new();
        for (id, t) in &mut self.objects {
            if t.visible && now.saturating_duration_since(t.last_seen) >= self.hold_off {
                t.visible = false;
                if let Some(object) = ObjectId::new(id) {
                    events.push(RobotEvent::ObjectLost { object });
                }
            }
        }
        events
    }

    /// Objects in view now.
    pub fn visible(&self) -> impl Iterator<Item = &str> {
        self.objects.iter().filter(|(_, t)| t.visible).map(|(id, _)| id.as_str())
    }
}

/// Turns `/link_state` samples into `Link` events on a change of state. DEGRADED: up, but a message was dropped
/// within the last `degraded_for`. DOWN too when the samples stop for `stale_after` once one came: the relay is
/// gone or hangs, and whatever it said last no longer holds (a system run without a relay, which never sent one,
/// has no link to lose).
#[derive(Debug, Clone)]
pub struct LinkTracker {
    degraded_for: Duration,
    /// `None`: a silent relay is not looked at.
    stale_after: Option<Duration>,
    status: Option<LinkStatus>,
    dropped: Option<u64>,
    last_drop: Option<Instant>,
    last_sample: Option<Instant>,
    /// The last state came from silence, not from a sample.
    stale: bool,
}

impl LinkTracker {
    pub fn new(degraded_for: Duration, stale_after: Option<Duration>) -> Self {
        LinkTracker { degraded_for, stale_after, status: None, dropped: None, last_drop: None, last_sample: None, stale: false }
    }

    /// One sample at `now`: an event when the state differs from the last one (the first sample always tells).
    pub fn on_state(&mut self, now: Instant, msg: &LinkState) -> Option<RobotEvent> {
        if self.dropped.is_some_and(|before| msg.dropped > before) {
            self.last_drop = Some(now);
        }
        self.dropped = Some(msg.dropped);
        self.last_sample = Some(now);
        if std::mem::take(&mut self.stale) {
            // Back from silence: the sample tells, whatever the state before it.
            self.status = None;
        }
        self.evaluate(now, msg)
    }

    /// The time is `now` and no sample may have come: DOWN once the last one is `stale_after` old.
    pub fn on_silence(&mut self, now: Instant) -> Option<RobotEvent> {
        let (Some(after), Some(last)) = (self.stale_after, self.last_sample) else { return None };
        let silent = now.saturating_duration_since(last);
        if self.stale || silent < after {
            return None;
        }
        self.stale = true;
        self.status = Some(LinkStatus::Down);
        let text = format!("no /link_state from the relay for {:.1} s: the relay is gone or hangs, the ground cannot be heard", silent.as_secs_f64());
        Some(RobotEvent::Link { status: LinkStatus::Down, text })
    }

    fn evaluate(&mut self, now: Instant, msg: &LinkState) -> Option<RobotEvent> {
        let recent_drop = self.last_drop.is_some_and(|t| now.saturating_duration_since(t) < self.degraded_for);
        let status = match (msg.up, recent_drop) {
            (false, _) => LinkStatus::Down,
            (true, true) => LinkStatus::Degraded,
            (true, false) => LinkStatus::Up,
        };
        if self.status == Some(status) {
            return None;
        }
        self.status = Some(status);
        let text = format!(
            "uplink delay {:.1} s, downlink delay {:.1} s, {} queued, {} dropped",
            msg.uplink_delay_s, msg.downlink_delay_s, msg.queued, msg.dropped
        );
        Some(RobotEvent::Link { status, text })
    }
}

/// A rejected joint trajectory is a fault of the robot side (the planner sent what the robot cannot do).
pub fn trajectory_fault(source: &str, msg: &TrajectoryStatus) -> Option<RobotEvent> {
    (msg.state == TrajectoryStatus::REJECTED).then(|| RobotEvent::Fault {
        source: source.to_owned(),
        text: format!(
            "trajectory {} rejected: {}",
            if msg.trajectory_id.is_empty() { "(unnamed)" } else { &msg.trajectory_id },
            if msg.reason.is_empty() { "no reason given" } else { &msg.reason }
        ),
    })
}

/// Watches which nodes are in the ROS graph: a node seen once and then gone is a fault. A node that was never
/// seen (not started yet) is not.
#[derive(Debug, Clone, Default)]
pub struct PresenceTracker {
    present: BTreeMap<String, bool>,
}

impl PresenceTracker {
    /// The graph now: whether `node` is in it. An event when it has left.
    pub fn observe(&mut self, node: &str, present: bool) -> Option<RobotEvent> {
        let before = self.present.insert(node.to_owned(), present);
        (before == Some(true) && !present)
            .then(|| RobotEvent::Fault { source: node.to_owned(), text: "left the ROS graph".to_owned() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_msgs::geometry_msgs::Point;
    use rcp_msgs::rcp::ObjectDetection;

    fn frame(ids: &[&str]) -> ObjectDetections {
        ObjectDetections {
            detections: ids
                .iter()
                .map(|id| ObjectDetection {
                    object_id: (*id).into(),
                    visible: true,
                    position: Point { x: 2.2, y: 0.1, z: 0.0 },
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    fn names(events: &[RobotEvent]) -> Vec<String> {
        events
            .iter()
            .map(|e| match e {
                RobotEvent::ObjectDetected { object, .. } => format!("+{}", object.as_str()),
                RobotEvent::ObjectLost { object } => format!("-{}", object.as_str()),
                other => format!("{other:?}"),
            })
            .collect()
    }

    #[test]
    fn one_missed_frame_does_not_flap_and_a_longer_absence_is_a_loss() {
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        let mut t = DetectionTracker::new(Duration::from_millis(300));
        assert_eq!(names(&t.on_frame(ms(0), &frame(&["antenna"]))), ["+antenna"]);
        let first = t.on_frame(ms(0), &frame(&[]));
        assert!(first.is_empty());
        assert!(t.on_frame(ms(100), &frame(&["antenna"])).is_empty(), "seen again within the hold-off: no event");
        assert!(t.on_frame(ms(200), &frame(&[])).is_empty(), "one missed frame");
        assert!(t.on_frame(ms(300), &frame(&[])).is_empty(), "missing 200 ms < 300 ms");
        assert_eq!(names(&t.on_frame(ms(400), &frame(&[]))), ["-antenna"]);
        assert!(t.on_frame(ms(500), &frame(&[])).is_empty(), "lost once");
        assert_eq!(names(&t.on_frame(ms(600), &frame(&["antenna", "drop_site"]))), ["+antenna", "+drop_site"]);
        assert_eq!(t.visible().collect::<Vec<_>>(), ["antenna", "drop_site"]);
    }

    #[test]
    fn a_camera_that_stops_still_loses_its_objects_and_bad_ids_are_skipped() {
        let t0 = Instant::now();
        let mut t = DetectionTracker::new(Duration::from_millis(300));
        let detected = t.on_frame(t0, &frame(&["antenna", "bad id", ""]));
        assert_eq!(names(&detected), ["+antenna"]);
        match &detected[0] {
            RobotEvent::ObjectDetected { x_m, y_m, .. } => assert_eq!((*x_m, *y_m), (2.2, 0.1)),
            other => panic!("{other:?}"),
        }
        assert!(t.expire(t0 + Duration::from_millis(299)).is_empty());
        assert_eq!(names(&t.expire(t0 + Duration::from_millis(300))), ["-antenna"]);
        let mut hidden = frame(&["antenna"]);
        hidden.detections[0].visible = false;
        assert!(t.on_frame(t0 + Duration::from_secs(1), &hidden).is_empty(), "a not-visible entry is no sighting");
    }

    #[test]
    fn link_events_come_on_changes_only() {
        let t0 = Instant::now();
        let s = |n: u64| t0 + Duration::from_secs(n);
        let mut l = LinkTracker::new(Duration::from_secs(5), None);
        let up = LinkState { up: true, uplink_delay_s: 1.3, downlink_delay_s: 1.3, ..Default::default() };
        let Some(RobotEvent::Link { status, text }) = l.on_state(s(0), &up) else { panic!("first sample tells") };
        assert_eq!(status, LinkStatus::Up);
        assert!(text.contains("uplink delay 1.3 s"), "{text}");
        assert_eq!(l.on_state(s(1), &up), None);
        let lossy = LinkState { dropped: 2, ..up.clone() };
        assert!(matches!(l.on_state(s(2), &lossy), Some(RobotEvent::Link { status: LinkStatus::Degraded, .. })));
        assert_eq!(l.on_state(s(3), &lossy), None, "no new drop, still within the window");
        assert!(matches!(l.on_state(s(8), &lossy), Some(RobotEvent::Link { status: LinkStatus::Up, .. })));
        let down = LinkState { up: false, ..lossy };
        assert!(matches!(l.on_state(s(9), &down), Some(RobotEvent::Link { status: LinkStatus::Down, .. })));
        assert_eq!(l.on_silence(s(100)), None, "no staleness check asked for");
    }

    #[test]
    fn a_relay_that_falls_silent_takes_the_link_down_until_it_speaks_again() {
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        let mut l = LinkTracker::new(Duration::from_secs(5), Some(Duration::from_secs(3)));
        assert_eq!(l.on_silence(ms(60_000)), None, "no relay has spoken yet: no link to lose");
        let up = LinkState { up: true, uplink_delay_s: 1.3, downlink_delay_s: 1.3, ..Default::default() };
        assert!(l.on_state(ms(60_000), &up).is_some());
        assert_eq!(l.on_silence(ms(62_999)), None);
        let Some(RobotEvent::Link { status, text }) = l.on_silence(ms(63_000)) else { panic!("stale") };
        assert_eq!(status, LinkStatus::Down);
        assert!(text.contains("no /link_state from the relay for 3.0 s"), "{text}");
        assert_eq!(l.on_silence(ms(70_000)), None, "said once");
        // The relay is back and says the link is up: told, even though its last word before was up too.
        assert!(matches!(l.on_state(ms(71_000), &up), Some(RobotEvent::Link { status: LinkStatus::Up, .. })));
        assert_eq!(l.on_state(ms(72_000), &up), None);
    }

    #[test]
    fn rejected_trajectories_and_departed_nodes_are_faults() {
        let rejected = TrajectoryStatus {
            trajectory_id: "walk-3".into(),
            state: TrajectoryStatus::REJECTED,
            reason: "l_knee outside its limits".into(),
            ..Default::default()
        };
        let Some(RobotEvent::Fault { source, text }) = trajectory_fault("/joint_state_sim", &rejected) else {
            panic!("a rejection is a fault")
        };
        assert_eq!(source, "/joint_state_sim");
        assert_eq!(text, "trajectory walk-3 rejected: l_knee outside its limits");
        let done = TrajectoryStatus { state: TrajectoryStatus::SUCCEEDED, ..rejected };
        assert_eq!(trajectory_fault("/joint_state_sim", &done), None);

        let mut p = PresenceTracker::default();
        assert_eq!(p.observe("/gait_planner", false), None, "never seen: not started yet");
        assert_eq!(p.observe("/gait_planner", true), None);
        assert_eq!(p.observe("/gait_planner", true), None);
        assert!(matches!(p.observe("/gait_planner", false), Some(RobotEvent::Fault { ref source, .. }) if source == "/gait_planner"));
        assert_eq!(p.observe("/gait_planner", false), None, "told once");
    }
}
