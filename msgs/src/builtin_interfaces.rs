//! builtin_interfaces: the over-the-wire `Time` and `Duration`.

use serde::{Deserialize, Serialize};

use crate::ros_message;

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// Splits nanoseconds into (sec, nanosec) with `nanosec` in [0, 1e9), saturating at the i32 range
/// of `sec` instead of wrapping.
fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    let nanosec = nanos.rem_euclid(NANOS_PER_SEC);
    if sec > i64::from(i32::MAX) {
        (i32::MAX, (NANOS_PER_SEC - 1) as u32)
    } else if sec < i64::from(i32::MIN) {
        (i32::MIN, 0)
    } else {
        (sec as i32, nanosec as u32)
    }
}

fn join_nanos(sec: i32, nanosec: u32) -> i64 {
    i64::from(sec) * NANOS_PER_SEC + i64::from(nanosec)
}

/// A point in ROS time (seconds and nanoseconds since the epoch of the clock in use).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    pub const ZERO: Time = Time { sec: 0, nanosec: 0 };

    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Time { sec, nanosec }
    }

    pub fn to_nanos(&self) -> i64 {
        join_nanos(self.sec, self.nanosec)
    }

    /// From seconds as a float; rounds to the nearest nanosecond.
    pub fn from_secs_f64(secs: f64) -> Self {
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

impl From<ros2_client::ROSTime> for Time {
    fn from(t: ros2_client::ROSTime) -> Self {
        Time::from_nanos(t.to_nanos())
    }
}

impl From<Time> for ros2_client::ROSTime {
    fn from(t: Time) -> Self {
        ros2_client::ROSTime::from_nanos(t.to_nanos())
    }
}

impl From<ros2_client::builtin_interfaces::Time> for Time {
    fn from(t: ros2_client::builtin_interfaces::Time) -> Self {
        Time::from_nanos(t.to_nanos())
    }
}

impl From<Time> for ros2_client::builtin_interfaces::Time {
    fn from(t: Time) -> Self {
        ros2_client::builtin_interfaces::Time::from_nanos(t.to_nanos())
    }
}

/// A signed span of ROS time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Duration {
    pub const ZERO: Duration = Duration { sec: 0, nanosec: 0 };

    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Duration { sec, nanosec }
    }

    pub fn to_nanos(&self) -> i64 {
        join_nanos(self.sec, self.nanosec)
    }

    /// From seconds as a float; rounds to the nearest nanosecond.
    pub fn from_secs_f64(secs: f64) -> Self {
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

impl From<std::time::Duration> for Duration {
    /// Saturates at the largest representable duration.
    fn from(d: std::time::Duration) -> Self {
        Duration::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
    }
}

ros_message! {
    Time => "builtin_interfaces/msg/Time",
    Duration => "builtin_interfaces/msg/Duration",
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_nanos_keep_nanosec_in_range() {
        let t = Time::from_nanos(-1);
        assert_eq!((t.sec, t.nanosec), (-1, 999_999_999));
        assert_eq!(t.to_nanos(), -1);
    }

    #[test]
    fn out_of_range_saturates() {
        assert_eq!(Time::from_nanos(i64::MAX).sec, i32::MAX);
        assert_eq!(Time::from_nanos(i64::MIN).sec, i32::MIN);
    }

    #[test]
    fn seconds_round_trip() {
        let d = Duration::from_secs_f64(1.25);
        assert_eq!((d.sec, d.nanosec), (1, 250_000_000));
        assert!((d.as_secs_f64() - 1.25).abs() < 1e-12);
    }

    #[test]
    fn converts_with_ros2_client_time() {
        let ours = Time { sec: 12, nanosec: 34 };
        let theirs: ros2_client::builtin_interfaces::Time = ours.into();
        assert_eq!(theirs.to_nanos(), 12_000_000_034);
        assert_eq!(Time::from(theirs), ours);
    }
}
