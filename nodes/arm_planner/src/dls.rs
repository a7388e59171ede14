//! Damped least-squares pseudo-inverse whose damping is raised only when the smallest singular value of the task
//! Jacobian falls below a threshold, so that away from singularities the solve is the exact pseudo-inverse.
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::chain::ARM_DOF;

/// Task Jacobian: up to six task rows over the arm joints; rows past the task's rank are zero.
pub type TaskJacobian = SMatrix<f64, 6, ARM_DOF>;
/// Task-space vector matching [`TaskJacobian`]'s rows.
pub type TaskVector = SVector<f64, 6>;

/// When and how much to damp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DlsConfig {
    /// Damping starts when the smallest relevant singular value drops below this.
    pub singular_value_threshold: f64,
    /// Damping factor lambda reached at a singular value of zero.
    pub max_damping: f64,
}

impl Default for DlsConfig {
    fn default() -> Self {
        Self { singular_value_threshold: 0.01, max_damping: 0.02 }
    }
}

/// Result of one damped solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsSolution {
    /// `J* e`.
    pub dq: SVector<f64, ARM_DOF>,
    /// Smallest of the `rank` leading singular values.
    pub sigma_min: f64,
    /// The damping factor lambda used (0 away from singularities).
    pub damping: f64,
}

/// Damping factor for a smallest singular value `sigma_min`: zero above the threshold, then rising smoothly
/// (`lambda^2 = (1 - (sigma/eps)^2) lambda_max^2`, Maciejewski's schedule) to `max_damping` at a singularity.
#[must_use]
pub fn damping_for(sigma_min: f64, cfg: &DlsConfig) -> f64 {
    let eps = cfg.singular_value_threshold;
    if sigma_min >= eps || eps <= 0.0 {
        0.0
    } else {
        let r = sigma_min / eps;
        cfg.max_damping * (1.0 - r * r).sqrt()
    }
}

/// Solves `dq = J* e` with `J* = J^T (J J^T + lambda^2 I)^-1`, through the SVD of `J`.
///
/// `rank` is the number of singular values the task can have (`min(task rows, free joints)`): only those count
/// for the singularity test, the others are structurally zero (unused rows, locked joints) and are dropped.
#[must_use]
pub fn dls_solve(j: &TaskJacobian, e: &TaskVector, rank: usize, cfg: &DlsConfig) -> DlsSolution {
    let rank = rank.min(ARM_DOF);
    let svd = j.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        // Both were requested, so this does not happen; a zero step is the safe answer anyway.
        return DlsSolution { dq: SVector::zeros(), sigma_min: 0.0, damping: cfg.max_damping };
    };
    // nalgebra's SVD does not promise an order: pick the `rank` largest explicitly.
    let mut order: [usize; ARM_DOF] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sigma_min = if rank == 0 { 0.0 } else { svd.singular_values[order[rank - 1]] };
    let damping = damping_for(sigma_min, cfg);
    let l2 = damping * damping;
    let mut dq = SVector::<f64, ARM_DOF>::zeros();
    for &i in order.iter().take(rank) {
        let s = svd.singular_values[i];
        let denom = s * s + l2;
        if denom <= f64::EPSILON {
            continue;
        }
        let coeff = s / denom * u.column(i).dot(e);
        dq += v_t.row(i).transpose() * coeff;
    }
    DlsSolution { dq, sigma_min, damping }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    fn well_conditioned() -> TaskJacobian {
        let mut j = TaskJacobian::zeros();
        for r in 0..5 {
            for c in 0..5 {
                j[(r, c)] = if r == c { 1.0 + r as f64 * 0.3 } else { 0.1 * ((r * 7 + c * 3) % 5) as f64 };
            }
        }
        j
    }

    #[test]
    fn away_from_singularities_it_is_the_exact_inverse() {
        let j = well_conditioned();
        let e = TaskVector::new(0.1, -0.2, 0.3, 0.05, -0.4, 0.0);
        let sol = dls_solve(&j, &e, 5, &DlsConfig::default());
        assert_eq!(sol.damping, 0.0);
        let square: SMatrix<f64, 5, 5> = j.fixed_rows::<5>(0).into_owned();
        let expected = square.try_inverse().expect("invertible") * e.fixed_rows::<5>(0);
        assert!((sol.dq - expected).norm() < 1e-10);
    }

    #[test]
    fn near_a_singularity_damping_bounds_the_step() {
        let mut j = well_conditioned();
        // Make two rows almost equal: one singular value close to zero.
        let row = j.row(0).into_owned();
        j.set_row(1, &(row * 1.0 + nalgebra::RowSVector::<f64, 5>::repeat(1e-7)));
        let e = TaskVector::new(0.0, 0.01, 0.0, 0.0, 0.0, 0.0);
        let cfg = DlsConfig::default();
        let sol = dls_solve(&j, &e, 5, &cfg);
        assert!(sol.sigma_min < cfg.singular_value_threshold);
        assert!(sol.damping > 0.0 && sol.damping <= cfg.max_damping);
        // Undamped, the step would be about |e| / sigma_min, i.e. huge; damped it stays below |e| / (2 lambda).
        assert!(sol.dq.norm() <= e.norm() / (2.0 * sol.damping) + 1e-9);
    }

    #[test]
    fn redundant_task_gives_the_minimum_norm_solution() {
        // Three task rows over five joints: the solution must satisfy the rows and lie in the row space.
        let mut j = TaskJacobian::zeros();
        j.fixed_rows_mut::<3>(0).copy_from(&well_conditioned().fixed_rows::<3>(0));
        let e = TaskVector::new(0.2, 0.1, -0.3, 0.0, 0.0, 0.0);
        let sol = dls_solve(&j, &e, 3, &DlsConfig::default());
        assert!((j * sol.dq - e).norm() < 1e-10);
        let jr = j.fixed_rows::<3>(0).into_owned();
        let min_norm = jr.transpose() * (jr * jr.transpose()).try_inverse().expect("full row rank") * e.fixed_rows::<3>(0);
        assert!((sol.dq - min_norm).norm() < 1e-10);
    }

    #[test]
    fn damping_schedule_is_continuous_at_the_threshold() {
        let cfg = DlsConfig::default();
        assert_eq!(damping_for(cfg.singular_value_threshold, &cfg), 0.0);
        assert!(damping_for(cfg.singular_value_threshold * 0.999, &cfg) < 0.1 * cfg.max_damping);
        assert!((damping_for(0.0, &cfg) - cfg.max_damping).abs() < 1e-15);
    }
}
