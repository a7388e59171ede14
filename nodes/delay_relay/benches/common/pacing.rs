//! Pacing shared by the relay benchmarks: the sender must be punctual for a measurement to be about the relay,
//! not about the sender.

use std::time::{Duration, Instant};

/// Sleeps to an absolute deadline: coarse sleep, then a short spin.
pub(crate) fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > Duration::from_micros(200) {
            std::thread::sleep(left - Duration::from_micros(150));
        } else {
            std::hint::spin_loop();
        }
    }
}
