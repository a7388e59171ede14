//! Is the robot still? From `/joint_states` velocities and the clock, pure: a STOP is confirmed only when every
//! joint has moved slower than a threshold for a while, in samples that keep arriving.
//!
//! Rules:
//! 1. A sample whose largest joint speed is below `threshold_rad_s` starts (or continues) a still spell; any
//!    faster sample ends it.
//! 2. The robot is [`Still`](Verdict::Still) once a spell has lasted `hold` and the newest sample is at most
//!    `stale_after` old; a spell must also contain a sample taken after the question was asked (`since`), so a
//!    stop is never confirmed from the posture the robot had before it.
//! 3. With no sample for `stale_after`, nobody can tell: [`NoData`](Verdict::NoData) (the simulator, the robot
//!    itself, has died or its stream is cut).

use std::time::{Duration, Instant};

/// The answer to "is the robot still?".
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    Still,
    /// Still moving: the fastest joint in the newest sample, rad/s.
    Moving { fastest_rad_s: f64 },
    /// No recent sample.
    NoData,
}

/// The still spell seen in the joint state stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Stillness {
    threshold_rad_s: f64,
    hold: Duration,
    stale_after: Duration,
    last_sample: Option<(Instant, f64)>,
    still_since: Option<Instant>,
}

impl Stillness {
    pub fn new(threshold_rad_s: f64, hold: Duration, stale_after: Duration) -> Self {
        Self { threshold_rad_s, hold, stale_after, last_sample: None, still_since: None }
    }

    /// A joint state sample taken (received) at `at`, with its joints' speeds. Joints without a velocity count
    /// as unknown, not as still: a sample with no velocity at all changes nothing.
    pub fn on_sample(&mut self, at: Instant, velocities_rad_s: impl IntoIterator<Item = f64>) {
        let mut fastest: Option<f64> = None;
        for v in velocities_rad_s {
            let v = if v.is_finite() { v.abs() } else { f64::INFINITY };
            fastest = Some(fastest.map_or(v, |f| f.max(v)));
        }
        let Some(fastest) = fastest else { return };
        self.last_sample = Some((at, fastest));
        if fastest < self.threshold_rad_s {
            self.still_since.get_or_insert(at);
        } else {
            self.still_since = None;
        }
    }

    /// The verdict at `now` for a question asked at `since`.
    pub fn verdict(&self, now: Instant, since: Instant) -> Verdict {
        let Some((last, fastest)) = self.last_sample else { return Verdict::NoData };
        if now.saturating_duration_since(last) > self.stale_after {
            return Verdict::NoData;
        }
        match self.still_since {
            Some(from) if last >= since && last.saturating_duration_since(from) >= self.hold => Verdict::Still,
            _ => Verdict::Moving { fastest_rad_s: fastest },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    fn watch() -> Stillness {
        Stillness::new(0.05, 200 * MS, 500 * MS)
    }

    #[test]
    fn still_after_the_hold_in_fresh_samples_only() {
        let t0 = Instant::now();
        let mut s = watch();
        assert_eq!(s.verdict(t0, t0), Verdict::NoData);
        s.on_sample(t0, [0.3, -0.1]);
        assert_eq!(s.verdict(t0, t0), Verdict::Moving { fastest_rad_s: 0.3 });
        for k in 1..=30 {
            s.on_sample(t0 + k * 10 * MS, [0.01, -0.02]);
        }
        // Still since 10 ms, last sample at 300 ms: 290 ms of stillness.
        assert_eq!(s.verdict(t0 + 300 * MS, t0), Verdict::Still);
        // A question asked after the newest sample waits for the next one.
        assert!(matches!(s.verdict(t0 + 305 * MS, t0 + 301 * MS), Verdict::Moving { .. }));
        // And the stream stopping is no confirmation at all.
        assert_eq!(s.verdict(t0 + 900 * MS, t0), Verdict::NoData);
    }

    #[test]
    fn one_fast_sample_restarts_the_spell() {
        let t0 = Instant::now();
        let mut s = watch();
        s.on_sample(t0, [0.0]);
        s.on_sample(t0 + 150 * MS, [0.2]);
        s.on_sample(t0 + 160 * MS, [0.0]);
        s.on_sample(t0 + 300 * MS, [0.0]);
        assert!(matches!(s.verdict(t0 + 300 * MS, t0), Verdict::Moving { .. }), "only 140 ms still");
        s.on_sample(t0 + 360 * MS, [0.0]);
        assert_eq!(s.verdict(t0 + 360 * MS, t0), Verdict::Still);
    }

    #[test]
    fn samples_without_velocities_or_with_nan_are_not_stillness() {
        let t0 = Instant::now();
        let mut s = watch();
        s.on_sample(t0, std::iter::empty());
        assert_eq!(s.verdict(t0, t0), Verdict::NoData);
        s.on_sample(t0, [f64::NAN]);
        s.on_sample(t0 + 300 * MS, [f64::NAN]);
        assert!(matches!(s.verdict(t0 + 300 * MS, t0), Verdict::Moving { .. }));
    }
}
