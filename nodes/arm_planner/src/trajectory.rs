//! Joint trajectories as the planner emits them (arm joints plus gripper), and the time scalings they are built
//! from. Positions only are planned; velocities are differentiated from them at the end.
use serde::Serialize;

/// One sample of a joint trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoryPoint {
    /// Time since the trajectory's start, seconds.
    pub time_from_start_s: f64,
    /// One position per joint name, radians.
    pub positions: Vec<f64>,
    /// One velocity per joint name, rad/s.
    pub velocities: Vec<f64>,
}

/// A time-stamped joint trajectory (the shape of `trajectory_msgs/JointTrajectory`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointTrajectory {
    /// Joint names, in the order of every point's positions.
    pub joint_names: Vec<String>,
    /// Samples, strictly increasing in time; the first at 0.
    pub points: Vec<TrajectoryPoint>,
}

impl JointTrajectory {
    /// An empty trajectory over `joint_names`.
    #[must_use]
    pub fn new(joint_names: Vec<String>) -> Self {
        Self { joint_names, points: Vec::new() }
    }

    /// Duration, seconds (0 when empty).
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.time_from_start_s)
    }

    /// Appends a sample `dt_s` after the last one (at 0 for the first), velocities filled in later.
    pub(crate) fn push_after(&mut self, dt_s: f64, positions: Vec<f64>) {
        let t = if self.points.is_empty() { 0.0 } else { self.duration_s() + dt_s };
        self.points.push(TrajectoryPoint { time_from_start_s: t, positions, velocities: Vec::new() });
    }

    /// Fills velocities by central differences (one-sided at the ends; zero at both ends, where the motion
    /// starts and stops at rest).
    pub(crate) fn fill_velocities(&mut self) {
        let n = self.points.len();
        let dof = self.joint_names.len();
        let vel: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                if i == 0 || i + 1 == n {
                    return vec![0.0; dof];
                }
                let (a, b) = (&self.points[i - 1], &self.points[i + 1]);
                let dt = b.time_from_start_s - a.time_from_start_s;
                (0..dof).map(|j| (b.positions[j] - a.positions[j]) / dt).collect()
            })
            .collect();
        for (p, v) in self.points.iter_mut().zip(vel) {
            p.velocities = v;
        }
    }
}

/// Minimum-jerk time scaling: `s(0) = 0`, `s(1) = 1`, zero velocity and acceleration at both ends.
#[must_use]
pub fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Derivative of [`min_jerk`] with respect to `tau`.
#[must_use]
pub fn min_jerk_rate(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    30.0 * t * t * (1.0 - t) * (1.0 - t)
}

/// Sample count covering `duration_s` at `period_s` (at least one interval).
#[must_use]
pub(crate) fn intervals(duration_s: f64, period_s: f64) -> usize {
    ((duration_s / period_s).ceil() as usize).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_starts_and_ends_at_rest() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert!((min_jerk(1.0) - 1.0).abs() < 1e-15);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-15);
        assert_eq!(min_jerk_rate(0.0), 0.0);
        assert_eq!(min_jerk_rate(1.0), 0.0);
        let h = 1e-6;
        assert!(((min_jerk(0.3 + h) - min_jerk(0.3 - h)) / (2.0 * h) - min_jerk_rate(0.3)).abs() < 1e-6);
    }
}
