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
}
