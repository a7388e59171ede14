//! Replay timing as small pure functions: when each message is due, and how to wait for it so that a
//! stop request is still seen in the middle of a long gap.
use std::time::Duration;

/// When a message recorded at `log_ns` is due, measured from the start of playback, for a bag whose
/// playback starts at `origin_ns` and is played at `rate` (2.0 = twice as fast).
pub fn due_after(origin_ns: u64, log_ns: u64, rate: f64) -> Duration {
    let gap = log_ns.saturating_sub(origin_ns) as f64;
    let rate = if rate.is_finite() && rate > 0.0 { rate } else { 1.0 };
    Duration::from_nanos((gap / rate) as u64)
}

/// What the player does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The message is due: send it.
    Send,
    /// Sleep this long, then ask again.
    Sleep(Duration),
    /// A stop was requested: end playback.
    Stop,
}

/// One decision while waiting for a message due at `due` when `elapsed` has passed. Sleeps are cut to
/// `max_sleep`, so however long the gap in the recording, a stop is noticed within `max_sleep`.
pub fn next_step(due: Duration, elapsed: Duration, max_sleep: Duration, stop_requested: bool) -> Step {
    if stop_requested {
        Step::Stop
    } else if elapsed >= due {
        Step::Send
    } else {
        Step::Sleep((due - elapsed).min(max_sleep))
    }
}

/// Should a progress line be printed now? Once per `every`.
pub fn progress_due(last: Duration, now: Duration, every: Duration) -> bool {
    now.saturating_sub(last) >= every
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn due_times_follow_the_recording_scaled_by_rate() {
        assert_eq!(due_after(1_000, 1_000, 1.0), Duration::ZERO);
        assert_eq!(due_after(0, 2_000_000_000, 1.0), Duration::from_secs(2));
        assert_eq!(due_after(0, 2_000_000_000, 2.0), Duration::from_secs(1));
        assert_eq!(due_after(0, 1_000_000_000, 0.5), Duration::from_secs(2));
        assert_eq!(due_after(5, 1, 1.0), Duration::ZERO, "before the origin is due at once");
        assert_eq!(due_after(0, 1_000, f64::NAN), Duration::from_nanos(1_000), "a bad rate plays at 1x");
    }

    #[test]
    fn a_long_gap_is_waited_in_short_steps_and_a_stop_ends_it() {
        let due = Duration::from_secs(3600);
        let mut elapsed = Duration::ZERO;
        let mut steps = 0;
        loop {
            let stop = elapsed >= Duration::from_millis(250);
            match next_step(due, elapsed, 100 * MS, stop) {
                Step::Sleep(d) => {
                    assert!(d <= 100 * MS);
                    elapsed += d;
                    steps += 1;
                }
                Step::Stop => break,
                Step::Send => panic!("sent an hour early"),
            }
        }
        assert_eq!(steps, 3, "the stop was seen at the first step after it");
    }

    #[test]
    fn the_last_sleep_lands_on_the_due_time() {
        assert_eq!(next_step(10 * MS, 7 * MS, 100 * MS, false), Step::Sleep(3 * MS));
        assert_eq!(next_step(10 * MS, 10 * MS, 100 * MS, false), Step::Send);
    }

    #[test]
    fn progress_once_a_second() {
        let s = Duration::from_secs(1);
        assert!(!progress_due(Duration::ZERO, 999 * MS, s));
        assert!(progress_due(Duration::ZERO, s, s));
    }
}
