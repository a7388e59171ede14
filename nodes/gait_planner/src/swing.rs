//! Swing-foot trajectory: lift and land with zero velocity and acceleration, heading interpolated.

use crate::geometry::{wrap_angle, FlatPose, Pose2};

/// Minimum-jerk blend 0 -> 1 (zero velocity and acceleration at both ends).
pub fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// Height profile `64 s^3 (1 - s)^3`: peaks at 1 at mid-swing, and leaves and meets the floor
/// with zero velocity and acceleration, so the sole lands flat without impact.
pub fn lift_profile(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    let u = s * (1.0 - s);
    64.0 * u * u * u
}

/// Part of the swing at each end during which the sole only rises (or only descends): it leaves
/// and meets the floor vertically instead of dragging along it. At this phase the sole is
/// `64 * 0.12^3 * 0.88^3` = 7.5 % of the apex up (3 mm at 0.04 m), clear of a floor that a real
/// sole would scuff and of the 2 mm contact threshold the simulator pins a support foot by.
pub const VERTICAL_PHASE: f64 = 0.12;

/// Sole pose at swing phase `s` in [0, 1] moving from `from` to `to` with apex `height_m`.
pub fn swing_pose(from: &Pose2, to: &Pose2, height_m: f64, s: f64) -> FlatPose {
    let b = min_jerk((s - VERTICAL_PHASE) / (1.0 - 2.0 * VERTICAL_PHASE));
    FlatPose {
        x_m: from.x_m + (to.x_m - from.x_m) * b,
        y_m: from.y_m + (to.y_m - from.y_m) * b,
        z_m: height_m * lift_profile(s),
        yaw_rad: wrap_angle(from.yaw_rad + wrap_angle(to.yaw_rad - from.yaw_rad) * b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swing_starts_and_ends_on_the_floor_and_peaks_at_the_height() {
        let a = Pose2::new(0.0, 0.055, 0.0);
        let b = Pose2::new(0.1, 0.06, 0.3);
        let start = swing_pose(&a, &b, 0.04, 0.0);
        let end = swing_pose(&a, &b, 0.04, 1.0);
        let mid = swing_pose(&a, &b, 0.04, 0.5);
        assert_eq!((start.x_m, start.z_m, start.yaw_rad), (0.0, 0.0, 0.0));
        assert!((end.x_m - 0.1).abs() < 1e-12 && end.z_m == 0.0 && (end.yaw_rad - 0.3).abs() < 1e-12);
        assert!((mid.z_m - 0.04).abs() < 1e-12 && (mid.yaw_rad - 0.15).abs() < 1e-12);
    }

    #[test]
    fn the_sole_moves_along_the_floor_only_when_clear_of_it() {
        let a = Pose2::new(0.0, 0.055, 0.0);
        let b = Pose2::new(0.1, 0.06, 0.3);
        for i in 0..=1000 {
            let p = swing_pose(&a, &b, 0.04, f64::from(i) / 1000.0);
            let moved = p.x_m.abs() > 1e-12 && (p.x_m - 0.1).abs() > 1e-12;
            assert!(!moved || p.z_m > 0.0029, "sole {:.4} m up while moving along at x = {:.4}", p.z_m, p.x_m);
        }
    }

    #[test]
    fn lift_and_land_are_smooth() {
        // Finite-difference velocity near the ends vanishes as the step shrinks (order s^2).
        let h = 1e-4;
        assert!(lift_profile(h) / h < 1e-5);
        assert!(lift_profile(1.0 - h) / h < 1e-5);
        assert!((min_jerk(h) / h) < 1e-5);
    }

    #[test]
    fn heading_takes_the_short_way_across_pi() {
        let a = Pose2::new(0.0, 0.0, 3.0);
        let b = Pose2::new(0.0, 0.0, -3.0);
        let mid = swing_pose(&a, &b, 0.04, 0.5);
        assert!(mid.yaw_rad.abs() > 3.0, "{}", mid.yaw_rad);
    }
}
