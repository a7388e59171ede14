//! Safety checks run on every sample before a plan may move the robot: joint positions and
//! velocities within the limits, and the cart-table ZMP inside the support polygon.

use crate::error::PlanError;
use crate::geometry::{convex_hull, signed_distance_inside, sole_corners};
use crate::joints::{JointLimits, JOINT_NAMES};
use crate::leg_ik::LegGeometry;
use crate::params::GaitParams;
use crate::sample::{Sample, Support};

/// Support polygon of a sample, counter-clockwise: the stance sole in single support, the hull
/// of both soles in double support.
pub fn support_polygon(sample: &Sample, geometry: &LegGeometry) -> Vec<[f64; 2]> {
    let (hl, hw) = (geometry.sole_half_length_m, geometry.sole_half_width_m);
    let left = sole_corners(&sample.left_sole.to_pose2(), hl, hw);
    let right = sole_corners(&sample.right_sole.to_pose2(), hl, hw);
    match sample.support {
        Support::Left => left.to_vec(),
        Support::Right => right.to_vec(),
        Support::Double => {
            let mut pts = left.to_vec();
            pts.extend_from_slice(&right);
            convex_hull(&pts)
        }
    }
}

/// Distance of the sample's ZMP inside its support polygon (negative outside).
pub fn zmp_clearance_m(sample: &Sample, geometry: &LegGeometry) -> f64 {
    signed_distance_inside(&support_polygon(sample, geometry), sample.zmp_m)
}

/// Every check on every sample of a plan made with `p`; the first violation is returned.
pub fn check_samples(samples: &[Sample], p: &GaitParams, limits: &JointLimits, geometry: &LegGeometry) -> Result<(), PlanError> {
    let dt = p.dt_s();
    let margin = p.joint_limit_margin_rad;
    let mut previous: Option<&Sample> = None;
    // The polygon only changes when a foot moves or the support changes: reuse it meanwhile.
    let mut polygon: Vec<[f64; 2]> = Vec::new();
    let mut polygon_key = None;
    let start = samples.first().map(|s| s.positions_rad);
    for (i, s) in samples.iter().enumerate() {
        for (j, (&q, lim)) in s.positions_rad.iter().zip(&limits.joints).enumerate() {
            // A joint the plan leaves where it is (the head looking down at its limit, say) need only be within
            // the limits; the margin is for the joints the plan moves.
            let still = start.is_some_and(|s0| q == s0[j]);
            let m = if still { 0.0 } else { margin };
            let (lo, hi) = (lim.lower_rad + m, lim.upper_rad - m);
            // The negated comparison also rejects NaN.
            if !(q >= lo && q <= hi) {
                return Err(PlanError::JointPosition {
                    joint: JOINT_NAMES[j],
                    sample: i,
                    value_rad: q,
                    lower_rad: lo,
                    upper_rad: hi,
                });
            }
            if let Some(prev) = previous {
                let v = (q - prev.positions_rad[j]) / dt;
                let limit = lim.velocity_rad_s * p.velocity_limit_fraction;
                if v.abs() > limit {
                    return Err(PlanError::JointVelocity { joint: JOINT_NAMES[j], sample: i, value_rad_s: v, limit_rad_s: limit });
                }
            }
        }
        let key = Some((s.support, s.left_sole, s.right_sole));
        if key != polygon_key {
            polygon = support_polygon(s, geometry);
            polygon_key = key;
        }
        let clearance = signed_distance_inside(&polygon, s.zmp_m);
        // NaN clearance (a NaN ZMP) must fail too.
        if clearance.is_nan() || clearance < p.zmp_margin_m {
            return Err(PlanError::ZmpOutsideSupport {
                sample: i,
                x_m: s.zmp_m[0],
                y_m: s.zmp_m[1],
                outside_m: p.zmp_margin_m - clearance,
                support: s.support,
            });
        }
        previous = Some(s);
    }
    Ok(())
}
