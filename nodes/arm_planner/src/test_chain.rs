//! A HOAP-3-like arm built from the published dimensions, for unit tests that must not depend on the URDF.
use nalgebra::Vector3;

use crate::chain::{offset, JointLimit, SerialChain, SerialJoint};

fn joint(name: &str, origin: nalgebra::Isometry3<f64>, axis: Vector3<f64>, lo_deg: f64, hi_deg: f64) -> SerialJoint {
    SerialJoint {
        name: name.to_owned(),
        origin,
        axis: nalgebra::Unit::new_normalize(axis),
        limit: JointLimit { lower_rad: lo_deg.to_radians(), upper_rad: hi_deg.to_radians() },
    }
}

/// `side` is +1 for the left arm, -1 for the right one; root frame is the pelvis at zero waist pitch.
pub(crate) fn hoap3_like_arm(side: f64) -> SerialChain {
    let p = if side > 0.0 { "l" } else { "r" };
    let (roll_lo, roll_hi) = if side > 0.0 { (0.0, 90.0) } else { (-90.0, 0.0) };
    let wrist = if side > 0.0 { 90.0 } else { 60.0 };
    SerialChain::new(
        [
            joint(&format!("{p}_shoulder_pitch"), offset(-0.035, side * 0.111, 0.125), Vector3::y(), -90.0, 140.0),
            joint(&format!("{p}_shoulder_roll"), offset(0.0, 0.0, 0.0), Vector3::x(), roll_lo, roll_hi),
            joint(&format!("{p}_shoulder_yaw"), offset(0.0, 0.0, 0.0), Vector3::z(), -90.0, 90.0),
            joint(&format!("{p}_elbow"), offset(0.0, 0.0, -0.111), Vector3::y(), -115.0, 0.0),
            joint(&format!("{p}_wrist"), offset(0.0, 0.0, -0.048), Vector3::z(), -wrist, wrist),
        ],
        offset(0.0, 0.0, -0.123),
    )
}
