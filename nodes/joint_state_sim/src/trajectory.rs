//! Joint trajectories as the simulator executes them: validation against the robot's joints and limits
//! (a bad trajectory is rejected with its reason, never clamped), and interpolation in time.
//!
//! Semantics follow ros2_control's joint_trajectory_controller with partial goals allowed: a new trajectory
//! takes the joints it names from the running ones at its start time; joints it does not name keep their
//! current motion or hold (so the head can move while the legs walk); an empty trajectory means "hold still
//! now". Points carry positions and, optionally, velocities: with velocities the segments are cubic
//! Hermite splines, without them linear.

use std::collections::BTreeMap;

/// Limits of one joint as the simulator enforces them.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSpec {
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    pub max_velocity: f64,
}

/// A trajectory as received, independent of the ROS message type.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrajectoryRequest {
    pub joint_names: Vec<String>,
    pub points: Vec<PointRequest>,
    /// Absolute start (ns, sim clock); `None` or zero means "now".
    pub start_ns: Option<i64>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointRequest {
    pub time_from_start_s: f64,
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
}

/// Why a trajectory was refused. The text is what the status topic and the log say.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("unknown joint {joint:?}")]
    UnknownJoint { joint: String },
    #[error("joint {joint:?} is named twice")]
    DuplicateJoint { joint: String },
    #[error("point {point} has {got} positions for {expected} joints")]
    PositionCount { point: usize, expected: usize, got: usize },
    #[error("point {point} has {got} velocities for {expected} joints (give all or none)")]
    VelocityCount { point: usize, expected: usize, got: usize },
    #[error("point {point}: time_from_start {time_s:.6} s does not increase (previous {previous_s:.6} s)")]
    NonIncreasingTime { point: usize, time_s: f64, previous_s: f64 },
    #[error("point {point}: joint {joint:?} has a non-finite value")]
    NotFinite { point: usize, joint: String },
    #[error("point {point}: joint {joint:?} at {position:.4} rad is outside its limits [{lower:.4}, {upper:.4}]")]
    JointLimit { point: usize, joint: String, position: f64, lower: f64, upper: f64 },
    #[error("point {point}: joint {joint:?} would move at {velocity:.3} rad/s, above its limit {limit:.3} rad/s")]
    VelocityLimit { point: usize, joint: String, velocity: f64, limit: f64 },
    #[error("joint names given but no joints")]
    NoJoints,
}

/// Tolerance on velocity checks: sampling a limit-speed motion at 200 Hz rounds up by a little.
const VELOCITY_TOLERANCE: f64 = 1.05;

/// A validated trajectory, ready to be sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveTrajectory {
    pub start_ns: i64,
    /// Indices (into the robot's joint table) of the joints it drives.
    pub joints: Vec<usize>,
    /// Knot 0 is the state when the trajectory was accepted (at t = 0), then the request's points.
    times_s: Vec<f64>,
    positions: Vec<Vec<f64>>,
    velocities: Option<Vec<Vec<f64>>>,
}

impl ActiveTrajectory {
    /// Validates `req` against `specs`, starting from the current positions `current` (one per spec) at `now_ns`.
    /// `Ok(None)` is an empty trajectory: hold still.
    pub fn accept(req: &TrajectoryRequest, specs: &[JointSpec], current: &[f64], now_ns: i64) -> Result<Option<Self>, Rejection> {
        if req.points.is_empty() {
            return Ok(None);
        }
        if req.joint_names.is_empty() {
            return Err(Rejection::NoJoints);
        }
        let index: BTreeMap<&str, usize> = specs.iter().enumerate().map(|(i, s)| (s.name.as_str(), i)).collect();
        let mut joints = Vec::with_capacity(req.joint_names.len());
        for name in &req.joint_names {
            let i = *index.get(name.as_str()).ok_or_else(|| Rejection::UnknownJoint { joint: name.clone() })?;
            if joints.contains(&i) {
                return Err(Rejection::DuplicateJoint { joint: name.clone() });
            }
            joints.push(i);
        }
        let n = joints.len();
        let with_velocities = req.points.iter().all(|p| !p.velocities.is_empty());
        let start: Vec<f64> = joints.iter().map(|&i| current[i]).collect();
        let mut times_s = vec![0.0];
        let mut positions = vec![start];
        let mut velocities = vec![vec![0.0; n]];
        for (k, p) in req.points.iter().enumerate() {
            if p.positions.len() != n {
                return Err(Rejection::PositionCount { point: k, expected: n, got: p.positions.len() });
            }
            if !p.velocities.is_empty() && p.velocities.len() != n {
                return Err(Rejection::VelocityCount { point: k, expected: n, got: p.velocities.len() });
            }
            let previous_s = *times_s.last().unwrap_or(&0.0);
            let t = p.time_from_start_s;
            // The first point may sit at t = 0 only when it is where the joints already are.
            let first_at_zero = k == 0 && t == 0.0;
            if !t.is_finite() || (t <= previous_s && !first_at_zero) {
                return Err(Rejection::NonIncreasingTime { point: k, time_s: t, previous_s });
            }
            for (j, &q) in p.positions.iter().enumerate() {
                let spec = &specs[joints[j]];
                let v = p.velocities.get(j).copied().unwrap_or(0.0);
                if !q.is_finite() || !v.is_finite() {
                    return Err(Rejection::NotFinite { point: k, joint: spec.name.clone() });
                }
                if q < spec.lower || q > spec.upper {
                    return Err(Rejection::JointLimit { point: k, joint: spec.name.clone(), position: q, lower: spec.lower, upper: spec.upper });
                }
                let prev_q = positions.last().map(|v| v[j]).unwrap_or(q);
                let dt = t - previous_s;
                let velocity = if dt > 0.0 { (q - prev_q).abs() / dt } else if (q - prev_q).abs() > 1e-3 { f64::INFINITY } else { 0.0 };
                let limit = spec.max_velocity;
                if velocity > limit * VELOCITY_TOLERANCE || v.abs() > limit * VELOCITY_TOLERANCE {
                    return Err(Rejection::VelocityLimit { point: k, joint: spec.name.clone(), velocity: velocity.max(v.abs()), limit });
                }
            }
            if first_at_zero {
                // Replace knot 0 by the (equal within 1 mrad) requested start.
                positions[0] = p.positions.clone();
                if with_velocities {
                    velocities[0] = p.velocities.clone();
                }
                continue;
            }
            times_s.push(t);
            positions.push(p.positions.clone());
            velocities.push(if with_velocities { p.velocities.clone() } else { vec![0.0; n] });
        }
        let start_ns = match req.start_ns {
            Some(s) if s > 0 => s.max(now_ns),
            _ => now_ns,
        };
        Ok(Some(Self { start_ns, joints, times_s, positions, velocities: with_velocities.then_some(velocities) }))
    }

    /// The same trajectory without the joints in `taken` (another trajectory drives them now); `None` when no
    /// joint is left.
    pub fn without_joints(mut self, taken: &[usize]) -> Option<Self> {
        let keep: Vec<usize> = (0..self.joints.len()).filter(|&k| !taken.contains(&self.joints[k])).collect();
        if keep.is_empty() {
            return None;
        }
        let pick = |v: &Vec<f64>| keep.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        self.positions = self.positions.iter().map(pick).collect();
        if let Some(vel) = &self.velocities {
            self.velocities = Some(vel.iter().map(pick).collect());
        }
        self.joints = keep.iter().map(|&k| self.joints[k]).collect();
        Some(self)
    }

    /// Ends the trajectory at `t_ns`: the joints come to rest where the trajectory has them then (the knots
    /// before stay as they were). At or before the start, the trajectory holds its first knot.
    pub fn end_at(&mut self, t_ns: i64) {
        let t = ((t_ns - self.start_ns) as f64 * 1e-9).max(0.0);
        if t >= self.duration_s() {
            return;
        }
        let mut here = vec![0.0; self.joints.len()];
        self.sample(t_ns.max(self.start_ns), &mut here);
        let keep = self.times_s.iter().take_while(|&&k| k < t).count().max(1);
        self.times_s.truncate(keep);
        self.positions.truncate(keep);
        if let Some(v) = &mut self.velocities {
            v.truncate(keep);
        }
        if t > self.times_s[keep - 1] {
            self.times_s.push(t);
            self.positions.push(here);
            if let Some(v) = &mut self.velocities {
                v.push(vec![0.0; self.joints.len()]);
            }
        } else {
            // At the start: hold the first knot.
            self.positions[0] = here;
            if let Some(v) = &mut self.velocities {
                v[0].iter_mut().for_each(|x| *x = 0.0);
            }
        }
    }

    /// The knots at or after `t_ns`, each as its time (ns) and the positions of the driven joints.
    pub fn knots_from(&self, t_ns: i64) -> impl Iterator<Item = (i64, &[f64])> + '_ {
        let t = (t_ns - self.start_ns) as f64 * 1e-9;
        self.times_s
            .iter()
            .zip(&self.positions)
            .filter(move |(&k, _)| k >= t)
            .map(|(&k, q)| (self.start_ns + (k * 1e9).round() as i64, q.as_slice()))
    }

    /// Total duration in seconds.
    pub fn duration_s(&self) -> f64 {
        *self.times_s.last().unwrap_or(&0.0)
    }

    pub fn end_ns(&self) -> i64 {
        self.start_ns + (self.duration_s() * 1e9).round() as i64
    }

    /// Positions of the driven joints at `t_ns`, and whether the trajectory has ended.
    pub fn sample(&self, t_ns: i64, out: &mut [f64]) -> bool {
        let t = ((t_ns - self.start_ns) as f64 * 1e-9).max(0.0);
        let last = self.times_s.len() - 1;
        if t >= self.times_s[last] {
            out.copy_from_slice(&self.positions[last]);
            return true;
        }
        // Index of the segment [k, k+1] holding t.
        let k = match self.times_s.binary_search_by(|x| x.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(last - 1),
            Err(i) => i.saturating_sub(1).min(last - 1),
        };
        let (t0, t1) = (self.times_s[k], self.times_s[k + 1]);
        let h = t1 - t0;
        let s = ((t - t0) / h).clamp(0.0, 1.0);
        let (p0, p1) = (&self.positions[k], &self.positions[k + 1]);
        match &self.velocities {
            None => {
                for j in 0..out.len() {
                    out[j] = p0[j] + (p1[j] - p0[j]) * s;
                }
            }
            Some(v) => {
                let (v0, v1) = (&v[k], &v[k + 1]);
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                for j in 0..out.len() {
                    out[j] = h00 * p0[j] + h10 * h * v0[j] + h01 * p1[j] + h11 * h * v1[j];
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs() -> Vec<JointSpec> {
        vec![
            JointSpec { name: "a".into(), lower: -1.0, upper: 1.0, max_velocity: 2.0 },
            JointSpec { name: "b".into(), lower: 0.0, upper: 2.0, max_velocity: 2.0 },
        ]
    }

    fn req(names: &[&str], pts: &[(f64, &[f64])]) -> TrajectoryRequest {
        TrajectoryRequest {
            joint_names: names.iter().map(|s| s.to_string()).collect(),
            points: pts.iter().map(|(t, p)| PointRequest { time_from_start_s: *t, positions: p.to_vec(), velocities: vec![] }).collect(),
            start_ns: None,
        }
    }

    #[test]
    fn linear_interpolation_from_the_current_state() {
        let t = ActiveTrajectory::accept(&req(&["b"], &[(1.0, &[1.0])]), &specs(), &[0.0, 0.0], 1_000).expect("valid").expect("not empty");
        assert_eq!(t.joints, vec![1]);
        let mut out = [0.0];
        assert!(!t.sample(1_000 + 500_000_000, &mut out));
        assert!((out[0] - 0.5).abs() < 1e-12);
        assert!(t.sample(1_000 + 1_000_000_000, &mut out));
        assert_eq!(out[0], 1.0);
    }

    #[test]
    fn hermite_hits_knots_and_velocities() {
        let mut r = req(&["a"], &[(1.0, &[0.5]), (2.0, &[0.0])]);
        r.points[0].velocities = vec![0.0];
        r.points[1].velocities = vec![0.0];
        let t = ActiveTrajectory::accept(&r, &specs(), &[0.0, 0.0], 0).expect("valid").expect("not empty");
        let mut out = [0.0];
        t.sample(1_000_000_000, &mut out);
        assert!((out[0] - 0.5).abs() < 1e-12);
        // Symmetric bump: the midpoint of a 0 -> 0.5 segment with zero end velocities is 0.25.
        t.sample(500_000_000, &mut out);
        assert!((out[0] - 0.25).abs() < 1e-12);
    }

    #[test]
    fn an_ended_trajectory_rests_where_it_was_at_the_end_and_keeps_its_earlier_knots() {
        let r = req(&["a"], &[(1.0, &[0.5]), (2.0, &[1.0]), (3.0, &[0.0])]);
        let mut t = ActiveTrajectory::accept(&r, &specs(), &[0.0, 0.0], 0).expect("valid").expect("not empty");
        t.end_at(1_500_000_000);
        assert_eq!(t.duration_s(), 1.5);
        let mut out = [0.0];
        assert!(!t.sample(1_000_000_000, &mut out));
        assert!((out[0] - 0.5).abs() < 1e-12, "the knot before stays");
        assert!(t.sample(2_500_000_000, &mut out));
        assert!((out[0] - 0.75).abs() < 1e-12, "held where it was at 1.5 s: {}", out[0]);
        // At a knot's own time, and at the start.
        let mut at_knot = ActiveTrajectory::accept(&r, &specs(), &[0.0, 0.0], 0).expect("valid").expect("not empty");
        at_knot.end_at(2_000_000_000);
        assert_eq!(at_knot.knots_from(0).map(|(t, q)| (t, q[0])).collect::<Vec<_>>(), vec![(0, 0.0), (1_000_000_000, 0.5), (2_000_000_000, 1.0)]);
        let mut at_start = ActiveTrajectory::accept(&r, &specs(), &[0.2, 0.0], 0).expect("valid").expect("not empty");
        at_start.end_at(-5);
        assert!(at_start.sample(1, &mut out));
        assert_eq!((at_start.duration_s(), out[0]), (0.0, 0.2));
    }

    #[test]
    fn every_bad_trajectory_is_rejected_with_its_reason() {
        let s = specs();
        let cur = [0.0, 0.0];
        let e = |r: TrajectoryRequest| ActiveTrajectory::accept(&r, &s, &cur, 0).expect_err("accepted a bad trajectory");
        assert!(matches!(e(req(&["zz"], &[(1.0, &[0.0])])), Rejection::UnknownJoint { .. }));
        assert!(matches!(e(req(&["a", "a"], &[(1.0, &[0.0, 0.0])])), Rejection::DuplicateJoint { .. }));
        assert!(matches!(e(req(&["a"], &[(1.0, &[0.0, 0.0])])), Rejection::PositionCount { .. }));
        assert!(matches!(e(req(&["a"], &[(1.0, &[0.1]), (1.0, &[0.2])])), Rejection::NonIncreasingTime { .. }));
        assert!(matches!(e(req(&["a"], &[(1.0, &[0.1]), (0.5, &[0.2])])), Rejection::NonIncreasingTime { .. }));
        assert!(matches!(e(req(&["a"], &[(-1.0, &[0.1])])), Rejection::NonIncreasingTime { .. }));
        assert!(matches!(e(req(&["a"], &[(1.0, &[1.5])])), Rejection::JointLimit { .. }));
        assert!(matches!(e(req(&["a"], &[(0.1, &[0.9])])), Rejection::VelocityLimit { .. }));
        assert!(matches!(e(req(&["a"], &[(0.0, &[0.5])])), Rejection::VelocityLimit { .. }));
        assert!(matches!(e(req(&["a"], &[(1.0, &[f64::NAN])])), Rejection::NotFinite { .. }));
        let msg = e(req(&["a"], &[(1.0, &[1.5])])).to_string();
        assert!(msg.contains("\"a\"") && msg.contains("1.5"), "{msg}");
    }

    #[test]
    fn empty_trajectory_means_hold() {
        let r = TrajectoryRequest { joint_names: vec!["a".into()], points: vec![], start_ns: None };
        assert_eq!(ActiveTrajectory::accept(&r, &specs(), &[0.0, 0.0], 0), Ok(None));
    }
}
