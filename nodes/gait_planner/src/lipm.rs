//! Closed-form 3D linear inverted pendulum (Kajita 2001): the analytic check of the preview-controlled CoM.

/// Standard gravity (m/s^2), used by the pendulum and by the cart-table ZMP.
pub const GRAVITY_M_S2: f64 = 9.81;

/// Pendulum time constant `T_c = sqrt(z_c / g)` (seconds).
pub fn time_constant_s(com_height_m: f64) -> f64 {
    (com_height_m / GRAVITY_M_S2).sqrt()
}

/// Position and velocity along one axis after `t_s` with the ZMP fixed at `zmp_m`.
pub fn evolve(x0_m: f64, v0_m_s: f64, zmp_m: f64, t_s: f64, tc_s: f64) -> (f64, f64) {
    let c = (t_s / tc_s).cosh();
    let s = (t_s / tc_s).sinh();
    let x = (x0_m - zmp_m) * c + tc_s * v0_m_s * s + zmp_m;
    let v = (x0_m - zmp_m) / tc_s * s + v0_m_s * c;
    (x, v)
}

/// End state of the symmetric walking primitive of one support phase, relative to the support foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkPrimitive {
    pub x_bar_m: f64,
    pub y_bar_m: f64,
    pub vx_bar_m_s: f64,
    pub vy_bar_m_s: f64,
}

/// Walking primitive for the next step `(s_x, s_y)`: the CoM ends the support phase at
/// `(s_x/2, s_y/2)` from the support foot with the velocity returned here, and (by symmetry)
/// starts it at `(-s_x/2, s_y/2)` with velocity `(vx_bar, -vy_bar)`.
pub fn walk_primitive(step_x_m: f64, step_y_m: f64, support_s: f64, tc_s: f64) -> WalkPrimitive {
    let c = (support_s / tc_s).cosh();
    let s = (support_s / tc_s).sinh();
    let x_bar = step_x_m / 2.0;
    let y_bar = step_y_m / 2.0;
    WalkPrimitive {
        x_bar_m: x_bar,
        y_bar_m: y_bar,
        vx_bar_m_s: x_bar * (c + 1.0) / (tc_s * s),
        vy_bar_m_s: y_bar * (c - 1.0) / (tc_s * s),
    }
}

/// Weights of the modified foot placement cost `a (x_d - x_f)^2 + b (v_d - v_f)^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementWeights {
    pub position: f64,
    pub velocity: f64,
}

impl Default for PlacementWeights {
    /// The values of Kajita 2001 (a = 10, b = 1).
    fn default() -> Self {
        Self { position: 10.0, velocity: 1.0 }
    }
}

/// Modified foot placement: the ZMP `p*` for the coming support phase that brings the state
/// `(x_i, v_i)` closest to the target `(x_d, v_d)` at its end, in the weighted sense.
pub fn modified_foot_placement(
    x_d_m: f64,
    v_d_m_s: f64,
    x_i_m: f64,
    v_i_m_s: f64,
    support_s: f64,
    tc_s: f64,
    weights: PlacementWeights,
) -> f64 {
    let c = (support_s / tc_s).cosh();
    let s = (support_s / tc_s).sinh();
    let (a, b) = (weights.position, weights.velocity);
    let d = a * (c - 1.0).powi(2) + b * (s / tc_s).powi(2);
    -a * (c - 1.0) / d * (x_d_m - c * x_i_m - tc_s * s * v_i_m_s)
        - b * s / (tc_s * d) * (v_d_m_s - s / tc_s * x_i_m - c * v_i_m_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Regression numbers of algorithms.md section 1 (z_c = 0.8, T_sup = 0.8, s = (0.3, 0.2)).
    const Z_C: f64 = 0.8;
    const T_SUP: f64 = 0.8;

    #[test]
    fn walking_primitive_matches_the_reference_numbers() {
        let tc = time_constant_s(Z_C);
        let left = walk_primitive(0.3, 0.2, T_SUP, tc);
        assert!((left.x_bar_m - 0.15).abs() < 1e-12);
        assert!((left.vx_bar_m_s - 0.593184).abs() < 5e-6, "vbar_x {}", left.vx_bar_m_s);
        assert!((left.vy_bar_m_s.abs() - 0.310085).abs() < 5e-6, "vbar_y {}", left.vy_bar_m_s);
        // The other foot's primitive mirrors y.
        let right = walk_primitive(0.3, -0.2, T_SUP, tc);
        assert!((right.vy_bar_m_s + left.vy_bar_m_s).abs() < 1e-12);
        assert!(left.vy_bar_m_s > 0.0 && right.vy_bar_m_s < 0.0);
    }

    #[test]
    fn primitive_is_a_true_pendulum_solution() {
        // Starting at (-xbar, ybar) with (vbar_x, -vbar_y), the closed form must end the support
        // phase exactly at (xbar, ybar) with (vbar_x, vbar_y).
        let tc = time_constant_s(Z_C);
        let p = walk_primitive(0.3, 0.2, T_SUP, tc);
        let (x, vx) = evolve(-p.x_bar_m, p.vx_bar_m_s, 0.0, T_SUP, tc);
        let (y, vy) = evolve(p.y_bar_m, -p.vy_bar_m_s, 0.0, T_SUP, tc);
        assert!((x - p.x_bar_m).abs() < 1e-9 && (vx - p.vx_bar_m_s).abs() < 1e-9);
        assert!((y - p.y_bar_m).abs() < 1e-9 && (vy - p.vy_bar_m_s).abs() < 1e-9);
    }

    #[test]
    fn modified_foot_placement_matches_the_reference_number() {
        let tc = time_constant_s(Z_C);
        let p = modified_foot_placement(0.2, 0.25, 0.0, 0.5, T_SUP, tc, PlacementWeights::default());
        assert!((p - 0.134583).abs() < 5e-6, "p* {p}");
    }

    #[test]
    fn modified_foot_placement_is_the_cost_minimum() {
        let tc = time_constant_s(Z_C);
        let w = PlacementWeights::default();
        let cost = |p: f64| {
            let (x, v) = evolve(0.0, 0.5, p, T_SUP, tc);
            w.position * (0.2 - x).powi(2) + w.velocity * (0.25 - v).powi(2)
        };
        let p = modified_foot_placement(0.2, 0.25, 0.0, 0.5, T_SUP, tc, w);
        assert!(cost(p) < cost(p + 1e-4) && cost(p) < cost(p - 1e-4));
    }
}
