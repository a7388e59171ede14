//! What the robot end knows of the ground. The robot cannot see the link's contact plan: it knows the ground is
//! there only while something arrives from it. So the relay's ground end sends a keepalive through the uplink every
//! `keepalive_s` (through the same delays, losses and outages as everything else), and the robot end takes the
//! ground for silent once nothing has arrived for `link_timeout_s`. That is what `/link_state` says on the robot
//! domain, and what the gateway's `on_link_loss` acts on; the ground domain's `/link_state` keeps the contact plan
//! (a ground station knows its scheduled passes).

use std::time::Duration;

use crate::link::TopicId;

/// The uplink topic the keepalives travel as; the bridges number real topics from 0, so it is never one of theirs.
pub const KEEPALIVE_TOPIC: TopicId = TopicId(u32::MAX);

/// The two settings: how often the ground speaks, and how long a silence the robot end tolerates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keepalive {
    pub interval: Duration,
    pub timeout: Duration,
}

impl Keepalive {
    /// Whether the robot end has heard the ground recently enough at `now`: `last_heard` is when the last keepalive
    /// arrived (`None`: none yet, and the silence counts from the relay's start, time zero, so a link that has
    /// simply not had the time to deliver one is not lost).
    pub fn hears(&self, last_heard: Option<Duration>, now: Duration) -> bool {
        self.silence(last_heard, now) < self.timeout
    }

    /// Whether the next keepalive is due at `now`, the last one having gone at `last_sent` (`None`: none yet).
    pub fn due(&self, last_sent: Option<Duration>, now: Duration) -> bool {
        last_sent.is_none_or(|t| now >= t + self.interval)
    }

    /// How long the ground has been silent at `now`, for the text of `/link_state`'s consumers and the logs.
    pub fn silence(&self, last_heard: Option<Duration>, now: Duration) -> Duration {
        now.saturating_sub(last_heard.unwrap_or(Duration::ZERO))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Link, LinkParams, OutageWindow};
    use crate::store::StoreConfig;

    const K: Keepalive = Keepalive { interval: Duration::from_secs(1), timeout: Duration::from_secs(5) };

    fn s(x: f64) -> Duration {
        Duration::from_secs_f64(x)
    }

    #[test]
    fn a_silence_shorter_than_the_timeout_is_no_loss() {
        assert!(K.hears(None, s(4.9)), "nothing yet, but the link has not had 5 s");
        assert!(!K.hears(None, s(5.0)));
        assert!(K.hears(Some(s(10.0)), s(14.9)));
        assert!(!K.hears(Some(s(10.0)), s(15.0)));
        assert_eq!(K.silence(Some(s(10.0)), s(12.5)), s(2.5));
    }

    /// The keepalives through a real [`Link`] with a 3 s delay and an outage from 20 s to 40 s, stepped in 100 ms:
    /// the robot end hears the ground until the outage has lasted the timeout, and again once the first keepalive
    /// sent after it (held ones are released at its end) has crossed.
    #[test]
    fn the_robot_end_loses_the_ground_timeout_after_an_outage_starts_and_hears_it_after_it() {
        let params = LinkParams {
            delay_s: 3.0,
            outages: vec![OutageWindow { start_s: 20.0, duration_s: 20.0, period_s: None }],
            ..LinkParams::default()
        };
        let mut link = Link::new(params, StoreConfig::memory_only(1 << 20, 10_000), 7).expect("link");
        let (mut last_sent, mut last_heard) = (None::<Duration>, None);
        let mut lost_at = None;
        let mut back_at = None;
        for step in 0..=600 {
            let now = Duration::from_millis(100 * step);
            if K.due(last_sent, now) {
                link.submit(now, KEEPALIVE_TOPIC, &[]);
                last_sent = Some(now);
            }
            for d in link.poll_due(now) {
                assert_eq!(d.topic, KEEPALIVE_TOPIC);
                last_heard = Some(d.release_at);
            }
            match (K.hears(last_heard, now), lost_at) {
                (false, None) => lost_at = Some(now),
                (true, Some(_)) if back_at.is_none() => back_at = Some(now),
                _ => {}
            }
        }
        let (lost_at, back_at) = (lost_at.expect("lost"), back_at.expect("heard again"));
        // The last keepalive before the outage left at 19 s and arrived at 22 s: silent from there for 5 s.
        assert!(lost_at >= s(26.9) && lost_at <= s(27.1), "lost at {lost_at:?}");
        // Held ones leave when the outage ends at 40 s and arrive 3 s later.
        assert!(back_at >= s(43.0) && back_at <= s(43.2), "back at {back_at:?}");
    }
}
