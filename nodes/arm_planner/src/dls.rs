//! Damped least-squares pseudo-inverse whose damping is raised only when the smallest singular value of the task
//! Jacobian falls below a threshold, so that away from singularities the solve is the exact pseudo-inverse.
use nalgebra::{Cholesky, Const, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::chain::ARM_DOF;

/// Task Jacobian: up to six task rows over the arm joints; rows past the task's rank are zero.
pub type TaskJacobian = SMatrix<f64, 6, ARM_DOF>;
/// Task-space vector matching [`TaskJacobian`]'s rows.
pub type TaskVector = SVector<f64, 6>;

/// When and how much to damp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DlsConfig {
    /// Damping starts when the smallest relevant singular value drops below this.
    pub singular_value_threshold: f64,
    /// Damping factor lambda reached at a singular value of zero.
    pub max_damping: f64,
}

impl Default for DlsConfig {
    fn default() -> Self {
        Self { singular_value_threshold: 5e-4, max_damping: 2e-3 }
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

/// Smallest eigenvalue of the symmetric positive semi-definite `g`, estimated by inverse iteration on its
/// Cholesky factor (0 when `g` is singular). Inverse iteration converges fastest exactly when the smallest
/// eigenvalue is well apart from the others, i.e. near a singularity, where the estimate matters; elsewhere it
/// may come out a little high, which only matters when it is already close to the threshold.
fn smallest_eigenvalue<const N: usize>(chol: Option<&Cholesky<f64, Const<N>>>, g: &SMatrix<f64, N, N>) -> f64 {
    let Some(chol) = chol else { return 0.0 };
    // A start vector with no special structure, so it is never orthogonal to the sought eigenvector in practice.
    let mut x = SVector::<f64, N>::from_fn(|i, _| 1.0 - 0.37 * i as f64);
    x.normalize_mut();
    for _ in 0..4 {
        let y = chol.solve(&x);
        let n = y.norm();
        if !(n.is_finite() && n > 0.0) {
            return 0.0;
        }
        x = y / n;
    }
    // Rayleigh quotient of the converged direction.
    x.dot(&(g * x)).max(0.0)
}

/// Solves `(g + lambda^2 I) x = rhs` with the damping chosen from `g`'s smallest eigenvalue (`sigma_min^2`).
fn damped_spd_solve<const N: usize>(
    g: &SMatrix<f64, N, N>,
    rhs: &SVector<f64, N>,
    cfg: &DlsConfig,
) -> (SVector<f64, N>, f64, f64) {
    let chol = Cholesky::new(*g);
    let sigma_min = smallest_eigenvalue(chol.as_ref(), g).sqrt();
    let damping = damping_for(sigma_min, cfg);
    let x = match (damping > 0.0, chol) {
        (false, Some(c)) => c.solve(rhs),
        _ => {
            let damped = g + SMatrix::<f64, N, N>::identity() * (damping * damping).max(f64::EPSILON);
            Cholesky::new(damped).map_or_else(SVector::zeros, |c| c.solve(rhs))
        }
    };
    (x, sigma_min, damping)
}

/// Solves `dq = J* e` with `J* = J^T (J J^T + lambda^2 I)^-1` (equivalently `(J^T J + lambda^2 I)^-1 J^T`).
///
/// Only the first `rows` rows of `j` and `e` are the task; columns flagged in `locked` are joints that must not
/// move (their `dq` is 0). The normal equations are solved by Cholesky in whichever space is smaller (joint space
/// when the task has at least as many rows as free joints, task space otherwise), and the smallest singular
/// value is `sqrt` of the smallest eigenvalue of that Gram matrix: the same numbers as the SVD gives, at a
/// fraction of its cost (see [`dls_solve_svd`], which the tests compare against).
#[must_use]
pub fn dls_solve(j: &TaskJacobian, e: &TaskVector, rows: usize, locked: &[bool; ARM_DOF], cfg: &DlsConfig) -> DlsSolution {
    let rows = rows.min(6);
    let free = locked.iter().filter(|l| !**l).count();
    let mut jf = *j;
    let mut ef = *e;
    for r in rows..6 {
        jf.row_mut(r).fill(0.0);
        ef[r] = 0.0;
    }
    for (c, &l) in locked.iter().enumerate() {
        if l {
            jf.column_mut(c).fill(0.0);
        }
    }
    if free == 0 || rows == 0 {
        return DlsSolution { dq: SVector::zeros(), sigma_min: 0.0, damping: 0.0 };
    }
    if rows >= free {
        let mut g: SMatrix<f64, ARM_DOF, ARM_DOF> = jf.transpose() * jf;
        // A locked joint gets an identity row: decoupled, with a zero right-hand side, so its dq is 0. Its
        // eigenvalue 1 is far above any threshold and never taken for the smallest.
        for (c, &l) in locked.iter().enumerate() {
            if l {
                g[(c, c)] = 1.0;
            }
        }
        let (dq, sigma_min, damping) = damped_spd_solve(&g, &(jf.transpose() * ef), cfg);
        DlsSolution { dq, sigma_min, damping }
    } else {
        let mut g: SMatrix<f64, 6, 6> = jf * jf.transpose();
        for r in rows..6 {
            g[(r, r)] = 1.0;
        }
        let (y, sigma_min, damping) = damped_spd_solve(&g, &ef, cfg);
        DlsSolution { dq: jf.transpose() * y, sigma_min, damping }
    }
}

/// Reference implementation of [`dls_solve`] through the SVD (slower; kept to check the fast one against).
#[must_use]
pub fn dls_solve_svd(j: &TaskJacobian, e: &TaskVector, rows: usize, locked: &[bool; ARM_DOF], cfg: &DlsConfig) -> DlsSolution {
    let mut jf = *j;
    let mut ef = *e;
    for r in rows.min(6)..6 {
        jf.row_mut(r).fill(0.0);
        ef[r] = 0.0;
    }
    for (c, &l) in locked.iter().enumerate() {
        if l {
            jf.column_mut(c).fill(0.0);
        }
    }
    let rank = rows.min(locked.iter().filter(|l| !**l).count());
    let svd = jf.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return DlsSolution { dq: SVector::zeros(), sigma_min: 0.0, damping: cfg.max_damping };
    };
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
        dq += v_t.row(i).transpose() * (s / denom * u.column(i).dot(&ef));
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
        let sol = dls_solve(&j, &e, 5, &[false; 5], &DlsConfig::default());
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
        let sol = dls_solve(&j, &e, 5, &[false; 5], &cfg);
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
        let sol = dls_solve(&j, &e, 3, &[false; 5], &DlsConfig::default());
        assert!((j * sol.dq - e).norm() < 1e-10);
        let jr = j.fixed_rows::<3>(0).into_owned();
        let min_norm = jr.transpose() * (jr * jr.transpose()).try_inverse().expect("full row rank") * e.fixed_rows::<3>(0);
        assert!((sol.dq - min_norm).norm() < 1e-10);
    }

    #[test]
    fn fast_solve_agrees_with_the_svd_reference() {
        let cfg = DlsConfig::default();
        let base = well_conditioned();
        let e = TaskVector::new(0.1, -0.2, 0.3, 0.05, -0.4, 0.2);
        let mut near_singular = base;
        let row = near_singular.row(0).into_owned();
        near_singular.set_row(2, &(row + nalgebra::RowSVector::<f64, 5>::repeat(2e-3)));
        let mut six = base;
        six.set_row(5, &nalgebra::RowSVector::<f64, 5>::new(0.3, -0.1, 0.2, 0.5, 0.4));
        for (j, rows) in [(base, 5), (base, 3), (near_singular, 5), (near_singular, 3), (six, 6)] {
            for locked in [[false; 5], [false, true, false, false, false], [true, false, false, true, false]] {
                let a = dls_solve(&j, &e, rows, &locked, &cfg);
                let b = dls_solve_svd(&j, &e, rows, &locked, &cfg);
                // Exact where damping decisions are made (small sigma), within a few per cent elsewhere.
                if b.sigma_min < 0.1 {
                    assert!((a.sigma_min - b.sigma_min).abs() < 1e-6 * b.sigma_min.max(1e-3), "{rows} {locked:?}: {a:?} {b:?}");
                } else {
                    assert!(a.sigma_min > 0.1 && a.damping == 0.0, "{rows} {locked:?}: {a:?} {b:?}");
                }
                assert!((a.dq - b.dq).norm() < 1e-6 * b.dq.norm().max(1e-3), "{rows} {locked:?}: {a:?} {b:?}");
                for (c, &l) in locked.iter().enumerate() {
                    if l {
                        assert_eq!(a.dq[c], 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn damping_schedule_is_continuous_at_the_threshold() {
        let cfg = DlsConfig::default();
        assert_eq!(damping_for(cfg.singular_value_threshold, &cfg), 0.0);
        assert!(damping_for(cfg.singular_value_threshold * 0.999, &cfg) < 0.1 * cfg.max_damping);
        assert!((damping_for(0.0, &cfg) - cfg.max_damping).abs() < 1e-15);
    }
}
