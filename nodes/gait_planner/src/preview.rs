//! ZMP preview control on the cart-table model (Kajita 2003): gains from the discrete Riccati
//! equation of the integrator-augmented system, and the tracking run over a ZMP reference.

use nalgebra::{Matrix1, Matrix3, Matrix4, RowVector4, Vector3, Vector4};

use crate::lipm::GRAVITY_M_S2;

/// Weights of the preview cost `sum Q_e e^2 + dx' Q_x dx + R du^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewWeights {
    pub q_e: f64,
    pub q_x: f64,
    pub r: f64,
}

impl Default for PreviewWeights {
    /// Kajita 2003: Q_e = 1, Q_x = 0, R = 1e-6.
    fn default() -> Self {
        Self { q_e: 1.0, q_x: 0.0, r: 1e-6 }
    }
}

/// Failure to compute preview gains.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreviewError {
    #[error("Riccati iteration did not converge in {iterations} iterations (last relative change {change})")]
    NoConvergence { iterations: usize, change: f64 },
    #[error("preview setting {name} = {value} is not usable (must be finite and positive)")]
    BadSetting { name: &'static str, value: f64 },
}

/// Gains of the preview controller for one sampling period and CoM height.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewGains {
    pub dt_s: f64,
    pub com_height_m: f64,
    /// Integral-of-error gain `G_i`.
    pub g_i: f64,
    /// State feedback `G_x` on `[x, x', x'']`.
    pub g_x: [f64; 3],
    /// Preview gains `G_p(j)`, `j = 1..=N`.
    pub g_p: Vec<f64>,
    a: Matrix3<f64>,
    b: Vector3<f64>,
    c: [f64; 3],
}

/// State of one horizontal axis of the cart: position, velocity, acceleration, and the running
/// sum of ZMP tracking errors that the integral action needs to resume a run from any sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisState {
    pub x_m: f64,
    pub v_m_s: f64,
    pub a_m_s2: f64,
    pub error_sum_m: f64,
}

impl AxisState {
    /// At rest at `x_m`.
    pub fn at_rest(x_m: f64) -> Self {
        Self { x_m, ..Self::default() }
    }

    /// Cart-table ZMP `x - z_c/g x''`.
    pub fn zmp_m(&self, com_height_m: f64) -> f64 {
        self.x_m - com_height_m / GRAVITY_M_S2 * self.a_m_s2
    }
}

const MAX_RICCATI_ITERATIONS: usize = 200_000;
const RICCATI_TOLERANCE: f64 = 1e-11;

impl PreviewGains {
    /// Gains for sampling period `dt_s`, CoM height `com_height_m` and `horizon_s` of preview.
    pub fn new(dt_s: f64, com_height_m: f64, horizon_s: f64, weights: PreviewWeights) -> Result<Self, PreviewError> {
        for (name, value) in
            [("dt_s", dt_s), ("com_height_m", com_height_m), ("horizon_s", horizon_s), ("r", weights.r)]
        {
            if !(value.is_finite() && value > 0.0) {
                return Err(PreviewError::BadSetting { name, value });
            }
        }
        let t = dt_s;
        let a = Matrix3::new(1.0, t, t * t / 2.0, 0.0, 1.0, t, 0.0, 0.0, 1.0);
        let b = Vector3::new(t * t * t / 6.0, t * t / 2.0, t);
        let c = [1.0, 0.0, -com_height_m / GRAVITY_M_S2];
        let c_row = nalgebra::RowVector3::new(c[0], c[1], c[2]);

        // Augmented system on [e_k; dx_k] (Katayama 1985), which puts an integrator on the error.
        let ca = c_row * a;
        let cb = (c_row * b)[0];
        let mut at = Matrix4::zeros();
        at[(0, 0)] = 1.0;
        for j in 0..3 {
            at[(0, j + 1)] = ca[j];
            for i in 0..3 {
                at[(i + 1, j + 1)] = a[(i, j)];
            }
        }
        let bt = Vector4::new(cb, b[0], b[1], b[2]);
        let mut q = Matrix4::zeros();
        q[(0, 0)] = weights.q_e;
        for i in 1..4 {
            q[(i, i)] = weights.q_x;
        }
        let r = Matrix1::new(weights.r);

        let mut p = q;
        let mut converged = false;
        let mut change = f64::INFINITY;
        let mut iterations = 0;
        while iterations < MAX_RICCATI_ITERATIONS {
            iterations += 1;
            let pb = p * bt;
            let s = r + bt.transpose() * pb;
            let k = (pb.transpose() * at) / s[0];
            let next = at.transpose() * p * at - at.transpose() * pb * k + q;
            change = (next - p).norm() / next.norm().max(f64::MIN_POSITIVE);
            p = next;
            if change < RICCATI_TOLERANCE {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(PreviewError::NoConvergence { iterations, change });
        }

        let denom = (r + bt.transpose() * p * bt)[0];
        let k: RowVector4<f64> = (bt.transpose() * p * at) / denom;
        let g_i = k[0];
        let g_x = [k[1], k[2], k[3]];
        let ac = at - bt * k;
        let n = (horizon_s / dt_s).round().max(1.0) as usize;
        let mut g_p = Vec::with_capacity(n);
        g_p.push(-g_i);
        let i_tilde = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let mut x = -ac.transpose() * p * i_tilde;
        for _ in 1..n {
            g_p.push((bt.transpose() * x)[0] / denom);
            x = ac.transpose() * x;
        }
        Ok(Self { dt_s, com_height_m, g_i, g_x, g_p, a, b, c })
    }

    /// Number of preview samples `N`.
    pub fn horizon_samples(&self) -> usize {
        self.g_p.len()
    }

    /// Jerk input for state `s` at sample `k` given the reference from `k+1` on (`future`, at least
    /// `N` values). `s.error_sum_m` must already include the error of sample `k`.
    fn input(&self, s: &AxisState, future: &[f64]) -> f64 {
        let preview: f64 = self.g_p.iter().zip(future).map(|(g, p)| g * p).sum();
        -self.g_i * s.error_sum_m - (self.g_x[0] * s.x_m + self.g_x[1] * s.v_m_s + self.g_x[2] * s.a_m_s2) - preview
    }

    /// Run the controller over `samples` samples from `initial`, the state at sample `start` of
    /// `zmp_ref` (its error sum already counting sample `start`; zero for a cart at rest on its
    /// reference). `zmp_ref` must hold `start + samples + N` values, the tail padded with the
    /// final value. Returns the states at samples `start .. start + samples`.
    pub fn track(&self, initial: AxisState, zmp_ref: &[f64], start: usize, samples: usize) -> Vec<AxisState> {
        let n = self.horizon_samples();
        let mut out = Vec::with_capacity(samples);
        if zmp_ref.len() < start + samples + n {
            return out;
        }
        let mut s = initial;
        for k in start..start + samples {
            out.push(s);
            let u = self.input(&s, &zmp_ref[k + 1..k + 1 + n]);
            let state = self.a * Vector3::new(s.x_m, s.v_m_s, s.a_m_s2) + self.b * u;
            let zmp = self.c[0] * state[0] + self.c[1] * state[1] + self.c[2] * state[2];
            s = AxisState {
                x_m: state[0],
                v_m_s: state[1],
                a_m_s2: state[2],
                error_sum_m: s.error_sum_m + zmp - zmp_ref[k + 1],
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preview_gain_decays_within_the_horizon() {
        // algorithms.md: for z_c = 0.21 the preview gain decays to under 1 % by 0.8 s.
        let g = PreviewGains::new(0.005, 0.21, 1.6, PreviewWeights::default()).expect("gains");
        let first = g.g_p[0].abs();
        let at_08 = g.g_p[(0.8 / 0.005) as usize - 1].abs();
        assert!(at_08 < 0.01 * first, "G_p(0.8 s) = {at_08}, G_p(1) = {first}");
        assert!(g.g_i > 0.0, "integral gain {}", g.g_i);
    }

    #[test]
    fn tracks_a_step_in_the_zmp_reference() {
        let dt = 0.005;
        let g = PreviewGains::new(dt, 0.21, 1.0, PreviewWeights::default()).expect("gains");
        let n = g.horizon_samples();
        let len = 600;
        let mut zmp: Vec<f64> = (0..len + n).map(|k| if k < 200 { 0.0 } else { 0.05 }).collect();
        zmp.resize(len + n, 0.05);
        let states = g.track(AxisState::at_rest(0.0), &zmp, 0, len);
        let last = states[len - 1];
        assert!((last.x_m - 0.05).abs() < 1e-4, "CoM ends at {}", last.x_m);
        assert!(last.v_m_s.abs() < 1e-3);
        // The CoM starts moving before the ZMP step: that is what preview buys.
        assert!(states[190].x_m > 1e-4, "no anticipation: {}", states[190].x_m);
        // The ZMP follows the reference closely away from the step.
        for (k, s) in states.iter().enumerate().skip(300) {
            assert!((s.zmp_m(0.21) - zmp[k]).abs() < 2e-3, "sample {k}: zmp {}", s.zmp_m(0.21));
        }
    }

    #[test]
    fn resuming_from_a_stored_state_reproduces_the_run() {
        let g = PreviewGains::new(0.005, 0.21, 1.0, PreviewWeights::default()).expect("gains");
        let n = g.horizon_samples();
        let zmp: Vec<f64> = (0..400 + n).map(|k| 0.03 * ((k as f64) * 0.02).sin()).collect();
        let full = g.track(AxisState::at_rest(0.0), &zmp, 0, 400);
        let resumed = g.track(full[150], &zmp, 150, 250);
        for (a, b) in full[150..].iter().zip(&resumed) {
            assert!((a.x_m - b.x_m).abs() < 1e-12 && (a.error_sum_m - b.error_sum_m).abs() < 1e-12);
        }
    }

    #[test]
    fn rejects_bad_settings() {
        assert!(matches!(
            PreviewGains::new(0.0, 0.21, 1.0, PreviewWeights::default()),
            Err(PreviewError::BadSetting { name: "dt_s", .. })
        ));
    }
}
