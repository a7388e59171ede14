//! The robot's dead-man, sans-IO: a trajectory whose sender stops beating is ended by the robot itself.
//!
//! A planner streams a walk as one trajectory (or a few long chunks). Killed mid-walk, it can neither stop
//! nor finish the motion, and without this the robot would play the rest of it unattended: thirty steps that
//! nobody can see or stop through the dead planner. So the simulator watches `/rcp/heartbeat` as the gateway
//! does and, when the participant that sent a running trajectory goes silent for
//! [`heartbeat::LOST_AFTER`](rcp_common::heartbeat::LOST_AFTER), or comes back as a new process, reports that
//! trajectory as an orphan; the node then ends it at the next stable posture ([`crate::world::SimWorld::halt`]).
//!
//! A sender is known by its DDS participant (the GUID prefix of the trajectory's writer, which is the
//! incarnation its beats carry). A sender that never beats (an rclpy script, `ros2 topic pub`) is not watched:
//! its trajectories run as sent, as a ROS user expects of a trajectory topic.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rcp_common::heartbeat::{Liveness, LivenessTracker};
use rcp_msgs::rcp::Heartbeat;

/// A running trajectory whose sender was lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Orphan {
    /// The world's id of the trajectory.
    pub id: u64,
    /// The sender's node name.
    pub node: String,
    /// Why it is an orphan, for the status and the log.
    pub why: String,
}

/// Running trajectories by sender, and the senders' liveness.
#[derive(Debug, Clone, Default)]
pub struct SourceWatch {
    beats: LivenessTracker,
    /// World trajectory id -> the sender's incarnation.
    running: BTreeMap<u64, String>,
}

impl SourceWatch {
    pub fn new(lost_after: Duration) -> Self {
        Self { beats: LivenessTracker::new(lost_after), running: BTreeMap::new() }
    }

    /// Trajectory `id` was accepted from the participant `incarnation`.
    pub fn started(&mut self, id: u64, incarnation: String) {
        self.running.insert(id, incarnation);
    }

    /// Trajectory `id` ended (done, preempted, halted).
    pub fn ended(&mut self, id: u64) {
        self.running.remove(&id);
    }

    /// A beat arrived at `now`. A node that beats with a new incarnation restarted: the trajectories of the old
    /// one are orphans.
    pub fn on_beat(&mut self, beat: &Heartbeat, now: Instant) -> Vec<Orphan> {
        let before = self.beats.incarnation(&beat.node).map(str::to_owned);
        match self.beats.on_beat(beat, now) {
            Some(Liveness::Up { restarted: true, .. }) => match before {
                Some(old) => self.orphans_of(&old, &beat.node, "restarted".to_owned()),
                None => vec![],
            },
            _ => vec![],
        }
    }

    /// Senders silent by `now`: their running trajectories are orphans (each reported once).
    pub fn expire(&mut self, now: Instant) -> Vec<Orphan> {
        let mut orphans = vec![];
        for change in self.beats.expire(now) {
            if let Liveness::Lost { node, incarnation, silent, .. } = change {
                orphans.extend(self.orphans_of(&incarnation, &node, format!("stopped: no heartbeat for {:.1} s", silent.as_secs_f64())));
            }
        }
        orphans
    }

    fn orphans_of(&mut self, incarnation: &str, node: &str, what: String) -> Vec<Orphan> {
        let ids: Vec<u64> = self.running.iter().filter(|(_, inc)| inc.as_str() == incarnation).map(|(id, _)| *id).collect();
        ids.into_iter()
            .map(|id| {
                self.running.remove(&id);
                Orphan { id, node: node.to_owned(), why: format!("its sender {node} {what}") }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beat(node: &str, incarnation: &str) -> Heartbeat {
        Heartbeat { node: node.into(), incarnation: incarnation.into(), pid: 7, period_s: 0.1, ..Default::default() }
    }

    const LOST: Duration = Duration::from_millis(800);

    #[test]
    fn a_silent_sender_orphans_its_trajectories_once_and_no_one_elses() {
        let t0 = Instant::now();
        let mut w = SourceWatch::new(LOST);
        w.on_beat(&beat("/gait_planner", "aa"), t0);
        w.on_beat(&beat("/arm_planner", "bb"), t0);
        w.started(1, "aa".into());
        w.started(2, "bb".into());
        w.started(3, "aa".into());
        w.on_beat(&beat("/arm_planner", "bb"), t0 + Duration::from_millis(700));
        assert!(w.expire(t0 + Duration::from_millis(799)).is_empty());
        let orphans = w.expire(t0 + LOST);
        assert_eq!(orphans.iter().map(|o| o.id).collect::<Vec<_>>(), vec![1, 3]);
        assert_eq!(orphans[0].node, "/gait_planner");
        assert_eq!(orphans[0].why, "its sender /gait_planner stopped: no heartbeat for 0.8 s");
        w.on_beat(&beat("/arm_planner", "bb"), t0 + Duration::from_millis(1400));
        assert!(w.expire(t0 + 2 * LOST).is_empty(), "each silence is reported once; the arm planner's trajectory is not its");
    }

    #[test]
    fn a_sender_back_as_a_new_process_orphans_what_the_old_one_sent() {
        let t0 = Instant::now();
        let mut w = SourceWatch::new(LOST);
        w.on_beat(&beat("/gait_planner", "aa"), t0);
        w.started(1, "aa".into());
        let orphans = w.on_beat(&beat("/gait_planner", "cc"), t0 + Duration::from_millis(300));
        assert_eq!(orphans, vec![Orphan { id: 1, node: "/gait_planner".into(), why: "its sender /gait_planner restarted".into() }]);
        w.started(2, "cc".into());
        assert!(w.on_beat(&beat("/gait_planner", "cc"), t0 + Duration::from_millis(400)).is_empty());
    }

    #[test]
    fn a_sender_that_never_beats_and_an_ended_trajectory_are_not_watched() {
        let t0 = Instant::now();
        let mut w = SourceWatch::new(LOST);
        w.on_beat(&beat("/gait_planner", "aa"), t0);
        w.started(1, "ff".into());
        w.started(2, "aa".into());
        w.ended(2);
        assert!(w.expire(t0 + 10 * LOST).is_empty());
    }
}
