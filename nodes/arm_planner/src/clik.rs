//! Closed-loop inverse kinematics: `q' = J^+ [p'_d + K_P e_P; w_d + K_O e_O]` integrated by Euler steps, with the
//! damped pseudo-inverse, the quaternion error, and joint limits kept by a projected (active-set) step.
//!
//! Each step is computed with the gains already multiplied by the step `dt` (`k dt`, the only quantity the
//! discrete loop's stability depends on: it must lie in `(0, 2)`; `k dt = 1` is dead-beat for the position).
//! The orientation error has norm `sin(theta/2)`, about half the angle, so an orientation `k dt` near 2 is the
//! dead-beat choice there, still inside the stable range.
//!
//! Joint limits: a step that would carry a joint past its limit (shrunk by a margin) moves that joint exactly to
//! the bound and locks it; the step is then solved again for the other joints, with the locked joints' motion
//! taken out of the task error. Every iterate therefore stays inside the limits; nothing is clamped afterwards.
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use crate::chain::{ArmChain, ArmVector, ARM_DOF};
use crate::dls::{dls_solve, DlsConfig};
use crate::error::{ConfigError, IkError};
use crate::task::{task_rows, TaskError, TaskSpace};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClikConfig {
    /// `K_P dt` of the position rows, in (0, 2).
    pub position_gain_dt: f64,
    /// `K_O dt` of the orientation rows, in (0, 2).
    pub orientation_gain_dt: f64,
    /// Iteration budget of one attempt.
    pub max_iterations: usize,
    /// Further attempts from spread-out start postures when the first one fails.
    pub restarts: usize,
    /// Converged when the position error is below this.
    pub position_tolerance_m: f64,
    /// ... and the task's orientation error is below this.
    pub orientation_tolerance_rad: f64,
    /// Joints are kept this far inside their URDF limits.
    pub limit_margin_rad: f64,
    /// Largest change of one joint in one step (keeps far-off starts from overshooting).
    pub max_step_rad: f64,
    /// Damped least squares.
    pub dls: DlsConfig,
}

impl Default for ClikConfig {
    fn default() -> Self {
        Self {
            position_gain_dt: 1.0,
            orientation_gain_dt: 1.8,
            max_iterations: 60,
            restarts: 12,
            position_tolerance_m: 1e-4,
            orientation_tolerance_rad: 1e-3,
            limit_margin_rad: 1e-3,
            max_step_rad: 0.5,
            dls: DlsConfig::default(),
        }
    }
}

impl ClikConfig {
    /// Checks every field against the range the solver needs.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let open_0_2 = |field, value: f64| {
            if value > 0.0 && value < 2.0 {
                Ok(())
            } else {
                Err(ConfigError { field, value, reason: "k dt must lie in (0, 2) for the discrete loop to be stable" })
            }
        };
        open_0_2("position_gain_dt", self.position_gain_dt)?;
        open_0_2("orientation_gain_dt", self.orientation_gain_dt)?;
        let positive = |field, value: f64| {
            if value > 0.0 && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError { field, value, reason: "must be positive" })
            }
        };
        positive("position_tolerance_m", self.position_tolerance_m)?;
        positive("orientation_tolerance_rad", self.orientation_tolerance_rad)?;
        positive("max_step_rad", self.max_step_rad)?;
        positive("dls.singular_value_threshold", self.dls.singular_value_threshold)?;
        positive("dls.max_damping", self.dls.max_damping)?;
        if self.max_iterations == 0 {
            return Err(ConfigError { field: "max_iterations", value: 0.0, reason: "must be at least 1" });
        }
        if !(self.limit_margin_rad >= 0.0 && self.limit_margin_rad < 0.1) {
            return Err(ConfigError {
                field: "limit_margin_rad",
                value: self.limit_margin_rad,
                reason: "must lie in [0, 0.1)",
            });
        }
        Ok(())
    }
}

/// Desired tool velocity for tracking: linear (m/s) and angular (rad/s), in the root frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// `p'_d`.
    pub linear: Vector3<f64>,
    /// `w_d`.
    pub angular: Vector3<f64>,
}

/// A converged solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClikSolution {
    /// Joint positions, inside the limits shrunk by the margin.
    pub q: ArmVector,
    /// Tool pose at `q`.
    pub pose: Isometry3<f64>,
    /// Remaining task error.
    pub error: TaskError,
    /// Iterations over all attempts.
    pub iterations: usize,
    /// Attempts made (1 when the first start posture worked).
    pub attempts: usize,
}

/// One step of [`track_step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackStep {
    /// Joint positions after the step.
    pub q: ArmVector,
    /// Task error at the configuration the step started from.
    pub error_before: TaskError,
    /// Joints held at a limit bound during the step.
    pub locked: [bool; ARM_DOF],
}

/// Moves `q` inside the limits shrunk by `margin`.
#[must_use]
pub fn project_into_limits<C: ArmChain + ?Sized>(chain: &C, q: &ArmVector, margin: f64) -> ArmVector {
    let limits = chain.limits();
    ArmVector::from_fn(|i, _| {
        let (lo, hi) = (limits[i].lower_rad + margin, limits[i].upper_rad - margin);
        if lo > hi {
            limits[i].mid()
        } else {
            q[i].clamp(lo, hi)
        }
    })
}

/// One CLIK step from `q`: the joint increment `dt q'`, with feed-forward `twist` (times `dt_s`) and gains
/// `k dt` from `cfg`. When `respect_limits` is false the limits are ignored (used only to tell a joint-limit
/// failure apart from a convergence failure).
fn step<C: ArmChain + ?Sized>(
    chain: &C,
    task: &TaskSpace,
    q: &ArmVector,
    target: &Isometry3<f64>,
    feedforward: Option<(&Twist, f64)>,
    cfg: &ClikConfig,
    respect_limits: bool,
) -> (ArmVector, TaskError, [bool; ARM_DOF]) {
    let (pose, jac) = chain.forward(q);
    let rows = task_rows(task, &pose, &jac, target);
    let n_rows = task.rows();
    let mut e = rows.error;
    for r in 0..n_rows {
        e[r] *= if r < 3 { cfg.position_gain_dt } else { cfg.orientation_gain_dt };
    }
    if let Some((tw, dt)) = feedforward {
        for r in 0..3 {
            e[r] += tw.linear[r] * dt;
        }
        for r in 3..n_rows {
            e[r] += rows.angular_basis[r - 3].dot(&tw.angular) * dt;
        }
    }
    let limits = chain.limits();
    let m = cfg.limit_margin_rad;
    let mut locked = [false; ARM_DOF];
    let mut dq_locked = ArmVector::zeros();
    let mut dq = ArmVector::zeros();
    // At most one pass per joint plus the final one: each extra pass locks at least one more joint.
    for _ in 0..=ARM_DOF {
        let rhs = e - rows.jacobian * dq_locked;
        dq = dls_solve(&rows.jacobian, &rhs, n_rows, &locked, &cfg.dls).dq;
        let biggest = dq.amax();
        if biggest > cfg.max_step_rad {
            dq *= cfg.max_step_rad / biggest;
        }
        for c in 0..ARM_DOF {
            if locked[c] {
                dq[c] = dq_locked[c];
            }
        }
        if !respect_limits {
            break;
        }
        let mut newly_locked = false;
        for c in 0..ARM_DOF {
            if locked[c] {
                continue;
            }
            let (lo, hi) = (limits[c].lower_rad + m, limits[c].upper_rad - m);
            let next = q[c] + dq[c];
            let bound = if next > hi {
                hi
            } else if next < lo {
                lo
            } else {
                continue;
            };
            locked[c] = true;
            dq_locked[c] = bound - q[c];
            newly_locked = true;
        }
        if !newly_locked {
            break;
        }
        dq = dq_locked;
    }
    (dq, rows.measured, locked)
}

/// One tracking step of the CLIK law over a sample period `dt_s`: returns `q + dt q'`, where
/// `q' = J^+ [p'_d + K_P e_P; w_d + K_O e_O]` and `K dt` are the config's gains.
#[must_use]
pub fn track_step<C: ArmChain + ?Sized>(
    chain: &C,
    task: &TaskSpace,
    q: &ArmVector,
    desired: &Isometry3<f64>,
    desired_twist: &Twist,
    dt_s: f64,
    cfg: &ClikConfig,
) -> TrackStep {
    let (dq, error_before, locked) = step(chain, task, q, desired, Some((desired_twist, dt_s)), cfg, true);
    TrackStep { q: q + dq, error_before, locked }
}

fn converged(e: &TaskError, cfg: &ClikConfig) -> bool {
    e.position_m < cfg.position_tolerance_m && e.orientation_rad < cfg.orientation_tolerance_rad
}

/// Result of one attempt from one start posture.
struct Attempt {
    q: ArmVector,
    error: TaskError,
    iterations: usize,
    converged: bool,
}

fn attempt<C: ArmChain + ?Sized>(
    chain: &C,
    task: &TaskSpace,
    target: &Isometry3<f64>,
    seed: ArmVector,
    cfg: &ClikConfig,
    respect_limits: bool,
) -> Attempt {
    let mut q = seed;
    let mut best = f64::INFINITY;
    let mut since_best = 0;
    for it in 0..cfg.max_iterations {
        let (dq, error, _) = step(chain, task, &q, target, None, cfg, respect_limits);
        if converged(&error, cfg) {
            return Attempt { q, error, iterations: it, converged: true };
        }
        // Give up on a start posture that has stopped making progress (a local minimum at a limit, or a
        // singular pose): another start posture is cheaper than the rest of the budget.
        let score = error.position_m + error.orientation_rad * 0.1;
        if score < best * 0.99 {
            best = score;
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= 8 {
                return Attempt { q, error, iterations: it + 1, converged: false };
            }
        }
        q += dq;
    }
    let error = crate::task::task_error(task, &chain.forward(&q).0, target);
    Attempt { q, error, iterations: cfg.max_iterations, converged: converged(&error, cfg) }
}

/// Start postures after the caller's own: a Halton sequence over the joint box, the same on every call so
/// that solves are reproducible.
fn restart_seed<C: ArmChain + ?Sized>(chain: &C, k: usize, margin: f64) -> ArmVector {
    const BASES: [usize; ARM_DOF] = [2, 3, 5, 7, 11];
    let limits = chain.limits();
    ArmVector::from_fn(|i, _| {
        let (mut f, mut r, mut n) = (1.0, 0.0, k + 1);
        while n > 0 {
            f /= BASES[i] as f64;
            r += f * (n % BASES[i]) as f64;
            n /= BASES[i];
        }
        let (lo, hi) = (limits[i].lower_rad + margin, limits[i].upper_rad - margin);
        lo + (hi - lo) * r
    })
}

/// Whether the tool point can be that far from the shoulder at all.
///
/// # Errors
/// [`IkError::OutOfReach`] with the distance and the excess.
pub fn check_reach<C: ArmChain + ?Sized>(chain: &C, arm: &str, point: &Vector3<f64>) -> Result<(), IkError> {
    let distance_m = (point - chain.shoulder()).norm();
    let reach_m = chain.reach_m();
    if distance_m > reach_m {
        return Err(IkError::OutOfReach { arm: arm.to_owned(), distance_m, reach_m, excess_m: distance_m - reach_m });
    }
    Ok(())
}

/// Solves for joint positions putting the tool on `target` in the sense of `task`, starting at `seed` (usually the
/// current posture), then from spread-out start postures. The result is always inside the limits.
///
/// # Errors
/// [`IkError::OutOfReach`] before any iteration when the point is beyond the arm's length;
/// [`IkError::JointLimit`] when only a configuration outside the limits reaches the target;
/// [`IkError::NotConverged`] otherwise; [`IkError::NonFinite`] for NaN input.
pub fn solve<C: ArmChain + ?Sized>(
    chain: &C,
    arm: &str,
    task: &TaskSpace,
    target: &Isometry3<f64>,
    seed: &ArmVector,
    cfg: &ClikConfig,
) -> Result<ClikSolution, IkError> {
    if !target.translation.vector.iter().chain(target.rotation.coords.iter()).all(|v| v.is_finite()) {
        return Err(IkError::NonFinite { what: "target pose" });
    }
    if !seed.iter().all(|v| v.is_finite()) {
        return Err(IkError::NonFinite { what: "start posture" });
    }
    check_reach(chain, arm, &target.translation.vector)?;
    let margin = cfg.limit_margin_rad;
    let mut iterations = 0;
    let mut best: Option<Attempt> = None;
    for k in 0..=cfg.restarts {
        let start = if k == 0 { project_into_limits(chain, seed, margin) } else { restart_seed(chain, k - 1, margin) };
        let a = attempt(chain, task, target, start, cfg, true);
        iterations += a.iterations;
        if a.converged {
            let pose = chain.forward(&a.q).0;
            return Ok(ClikSolution { q: a.q, pose, error: a.error, iterations, attempts: k + 1 });
        }
        if best.as_ref().is_none_or(|b| a.error.position_m < b.error.position_m) {
            best = Some(a);
        }
    }
    // Tell "needs a joint beyond its limit" from "did not converge": solve again with the limits ignored.
    for k in 0..=cfg.restarts.min(3) {
        let start = if k == 0 { project_into_limits(chain, seed, margin) } else { restart_seed(chain, k - 1, margin) };
        let a = attempt(chain, task, target, start, cfg, false);
        if a.converged {
            let limits = chain.limits();
            let names = chain.joint_names();
            let worst = (0..ARM_DOF)
                .map(|i| {
                    let over = (limits[i].lower_rad - a.q[i]).max(a.q[i] - limits[i].upper_rad);
                    (i, over)
                })
                .max_by(|x, y| x.1.total_cmp(&y.1));
            if let Some((i, over)) = worst {
                if over > -margin {
                    return Err(IkError::JointLimit {
                        joint: names[i].to_owned(),
                        required_rad: a.q[i],
                        lower_rad: limits[i].lower_rad,
                        upper_rad: limits[i].upper_rad,
                    });
                }
            }
        }
    }
    let (position_error_m, orientation_error_rad) =
        best.map_or((f64::NAN, f64::NAN), |b| (b.error.position_m, b.error.orientation_rad));
    Err(IkError::NotConverged { iterations, position_error_m, orientation_error_rad })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_chain::hoap3_like_arm;
    use nalgebra::Unit;

    #[test]
    fn default_config_is_valid_and_bad_gains_are_refused() {
        ClikConfig::default().validate().expect("default config");
        let bad = ClikConfig { position_gain_dt: 2.0, ..ClikConfig::default() };
        assert_eq!(bad.validate().map_err(|e| e.field), Err("position_gain_dt"));
        let bad = ClikConfig { orientation_gain_dt: 0.0, ..ClikConfig::default() };
        assert_eq!(bad.validate().map_err(|e| e.field), Err("orientation_gain_dt"));
    }

    #[test]
    fn converges_on_a_target_from_forward_kinematics() {
        let chain = hoap3_like_arm(1.0);
        let q_true = ArmVector::new(-0.7, 0.4, 0.3, -1.0, 0.5);
        let target = chain.forward(&q_true).0;
        let cfg = ClikConfig::default();
        for task in [TaskSpace::Pose, TaskSpace::PositionAxis { tool_axis: Unit::new_normalize(Vector3::x()) }] {
            let sol = solve(&chain, "left", &task, &target, &ArmVector::zeros(), &cfg).expect("reachable");
            assert!(sol.error.position_m < 1e-4 && sol.error.orientation_rad < 1e-3, "{task:?}: {:?}", sol.error);
        }
    }

    #[test]
    fn far_target_is_out_of_reach_with_the_distance() {
        let chain = hoap3_like_arm(1.0);
        let target = Isometry3::translation(0.5, 0.111, 0.1);
        let err = solve(&chain, "left", &TaskSpace::Position, &target, &ArmVector::zeros(), &ClikConfig::default());
        match err {
            Err(IkError::OutOfReach { distance_m, reach_m, excess_m, .. }) => {
                assert!((distance_m - reach_m - excess_m).abs() < 1e-12 && excess_m > 0.0);
            }
            other => panic!("expected OutOfReach, got {other:?}"),
        }
    }

    #[test]
    fn target_behind_the_limits_is_a_joint_limit_error() {
        // The left arm cannot bring its hand across to the right of the body (shoulder roll >= 0), but the point is
        // well within the length of the arm.
        let chain = hoap3_like_arm(1.0);
        let mut q = ArmVector::new(0.0, -0.6, 0.0, 0.0, 0.0);
        let target = {
            // Forward kinematics ignores limits: this is where the hand would be with the roll at -0.6 rad.
            q[1] = -0.6;
            chain.forward(&q).0
        };
        let err = solve(&chain, "left", &TaskSpace::Position, &target, &ArmVector::zeros(), &ClikConfig::default());
        match err {
            Err(IkError::JointLimit { joint, required_rad, lower_rad, .. }) => {
                assert_eq!(joint, "l_shoulder_roll");
                assert!(required_rad < lower_rad);
            }
            other => panic!("expected JointLimit, got {other:?}"),
        }
    }

    #[test]
    fn iterates_stay_inside_limits_while_tracking() {
        let chain = hoap3_like_arm(-1.0);
        let cfg = ClikConfig::default();
        let mut q = project_into_limits(&chain, &ArmVector::zeros(), cfg.limit_margin_rad);
        // Pull the hand towards a point it cannot reach without breaking limits; the iterates must stay inside.
        let target = Isometry3::translation(0.0, 0.2, -0.05);
        for _ in 0..100 {
            q = track_step(&chain, &TaskSpace::Position, &q, &target, &Twist::default(), 0.01, &cfg).q;
            for (i, l) in chain.limits().iter().enumerate() {
                assert!(l.contains(q[i], 0.0), "joint {i} at {} outside {l:?}", q[i]);
            }
        }
    }
}
