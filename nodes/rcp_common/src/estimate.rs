//! Position confidence as RCP speaks of it (0..1), and the position standard deviation ROS messages carry.
//!
//! The simulator reports its dead-reckoning uncertainty as the covariance of `/odom`; the gateway turns it
//! into QUERY POSITION's confidence, and an operator's `POSITION x y confidence` back into the covariance of
//! `/initialpose`. One mapping, kept here so both sides agree: confidence = exp(-sigma / SCALE).

/// The standard deviation (metres) at which confidence is 1/e.
pub const CONFIDENCE_SCALE_M: f64 = 0.25;
/// The uncertainty given to "no idea" (confidence 0).
pub const MAX_SIGMA_M: f64 = 100.0;

/// Confidence in 0..=1 from a position standard deviation in metres.
pub fn confidence_from_sigma(sigma_m: f64) -> f64 {
    if !sigma_m.is_finite() {
        return 0.0;
    }
    (-sigma_m.max(0.0) / CONFIDENCE_SCALE_M).exp()
}

/// Position standard deviation in metres from a confidence in 0..=1.
pub fn sigma_from_confidence(confidence: f64) -> f64 {
    // NaN counts as no confidence at all.
    if confidence.is_nan() || confidence <= 0.0 {
        return MAX_SIGMA_M;
    }
    (-CONFIDENCE_SCALE_M * confidence.min(1.0).ln()).min(MAX_SIGMA_M)
}

/// Position standard deviation from a 6x6 pose covariance (row-major x, y, z, roll, pitch, yaw).
pub fn sigma_from_covariance(cov: &[f64; 36]) -> f64 {
    (cov[0].max(0.0) + cov[7].max(0.0)).sqrt()
}

/// A pose covariance with the given position standard deviation (split over x and y) and yaw deviation.
pub fn covariance_from_sigma(sigma_m: f64, yaw_sigma_rad: f64) -> [f64; 36] {
    let mut c = [0.0; 36];
    let var = sigma_m * sigma_m / 2.0;
    c[0] = var;
    c[7] = var;
    c[14] = 1e-6;
    c[21] = 1e-6;
    c[28] = 1e-6;
    c[35] = yaw_sigma_rad * yaw_sigma_rad;
    c
}

/// Two position estimates of one robot, each `(x, y, confidence)`, fused by inverse variance (each weighted by
/// 1/sigma², sigma from its confidence): the paper's operator and robot "collaborate to improve its accuracy". An
/// exact one (confidence 1) wins outright; the fix wins a tie of two exact ones.
pub fn fuse(estimate: (f64, f64, f64), fix: (f64, f64, f64)) -> (f64, f64, f64) {
    let (sa, sb) = (sigma_from_confidence(estimate.2), sigma_from_confidence(fix.2));
    if sb <= 0.0 {
        return (fix.0, fix.1, 1.0);
    }
    if sa <= 0.0 {
        return (estimate.0, estimate.1, 1.0);
    }
    let (wa, wb) = (1.0 / (sa * sa), 1.0 / (sb * sb));
    let x = (estimate.0 * wa + fix.0 * wb) / (wa + wb);
    let y = (estimate.1 * wa + fix.1 * wb) / (wa + wb);
    (x, y, confidence_from_sigma((wa + wb).recip().sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_and_sigma_are_inverse() {
        for c in [1.0, 0.9, 0.5, 0.1, 0.01] {
            assert!((confidence_from_sigma(sigma_from_confidence(c)) - c).abs() < 1e-12);
        }
        assert_eq!(confidence_from_sigma(0.0), 1.0);
        assert!(confidence_from_sigma(1.0) < confidence_from_sigma(0.5));
        assert_eq!(sigma_from_confidence(0.0), MAX_SIGMA_M);
        assert_eq!(sigma_from_confidence(f64::NAN), MAX_SIGMA_M);
        let cov = covariance_from_sigma(0.3, 0.1);
        assert!((sigma_from_covariance(&cov) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn fusing_weights_each_estimate_by_its_inverse_variance() {
        // Equal confidences: the midpoint, and more confident than either.
        let (x, y, c) = fuse((0.0, 0.0, 0.5), (1.0, 0.4, 0.5));
        assert!((x - 0.5).abs() < 1e-12 && (y - 0.2).abs() < 1e-12 && c > 0.5, "{x} {y} {c}");
        // A sharp fix moves a vague estimate almost all the way; sigma 0.05 against 0.2: weights 16 to 1.
        let (x, _, _) = fuse((0.0, 0.0, confidence_from_sigma(0.2)), (1.0, 0.0, confidence_from_sigma(0.05)));
        assert!((x - 16.0 / 17.0).abs() < 1e-9, "{x}");
        // No confidence in the fix: the estimate stands; an exact fix: the fix.
        assert_eq!(fuse((1.0, 2.0, 0.8), (5.0, 5.0, 0.0)).0.round(), 1.0);
        assert_eq!(fuse((1.0, 2.0, 0.8), (5.0, 5.0, 1.0)), (5.0, 5.0, 1.0));
        assert_eq!(fuse((1.0, 2.0, 1.0), (5.0, 5.0, 0.9)), (1.0, 2.0, 1.0));
    }
}
