//! Analytic 6-DOF leg inverse kinematics (Kajita, "Introduction to Humanoid Robotics") for the
//! HOAP-3 chain hip yaw (z), hip roll (x), hip pitch (y), knee (y), ankle pitch (y), ankle roll (x),
//! and the matching forward kinematics used to read a standing posture.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Vector3};

use crate::geometry::FlatPose;

/// Left or right leg / foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// +1 for left, -1 for right: the sign of y offsets that mirror between the legs.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// Leg and sole geometry. Offsets are given for the left leg; the right leg mirrors y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Hip joint centre (where the three hip axes meet) from the waist joint (`base_link` origin).
    pub hip_offset_m: [f64; 3],
    /// Hip pitch axis to knee axis.
    pub thigh_m: f64,
    /// Knee axis to ankle axis.
    pub shin_m: f64,
    /// Sole frame from the ankle joint centre, in the foot frame.
    pub ankle_to_sole_m: [f64; 3],
    /// Half of the sole's length (x) and width (y), about the sole frame.
    pub sole_half_length_m: f64,
    pub sole_half_width_m: f64,
}

impl LegGeometry {
    /// The figures of the HOAP-3 reference: hips 0.039 to the side, 0.055 below and 0.035 behind
    /// the waist joint; thigh and shin 0.105; sole (0.014, 0.005 outwards, -0.040) from the ankle;
    /// sole 0.108 x 0.073.
    pub const fn hoap3() -> Self {
        Self {
            hip_offset_m: [-0.035, 0.039, -0.055],
            thigh_m: 0.105,
            shin_m: 0.105,
            ankle_to_sole_m: [0.014, 0.005, -0.040],
            sole_half_length_m: 0.054,
            sole_half_width_m: 0.0365,
        }
    }

    pub fn hip_offset(&self, side: Side) -> Vector3<f64> {
        Vector3::new(self.hip_offset_m[0], side.sign() * self.hip_offset_m[1], self.hip_offset_m[2])
    }

    pub fn ankle_to_sole(&self, side: Side) -> Vector3<f64> {
        Vector3::new(self.ankle_to_sole_m[0], side.sign() * self.ankle_to_sole_m[1], self.ankle_to_sole_m[2])
    }
}

/// A rigid transform as rotation and translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Transform {
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    pub fn from_flat(p: &FlatPose) -> Self {
        Self { rotation: rot_z(p.yaw_rad), translation: Vector3::new(p.x_m, p.y_m, p.z_m) }
    }

    pub fn compose(&self, other: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }

    pub fn inverse(&self) -> Transform {
        let rt = self.rotation.transpose();
        Transform { rotation: rt, translation: -(rt * self.translation) }
    }
}

// Elementary rotations written out: the general axis-angle constructor costs several times more
// and the IK runs twice per sample.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Why a leg pose has no solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("{side} ankle is {distance_m:.4} m from the hip, outside the reachable {min_m:.4}..{max_m:.4} m")]
    OutOfReach { side: &'static str, distance_m: f64, min_m: f64, max_m: f64 },
    #[error("{side} leg target is not a finite pose")]
    NotFinite { side: &'static str },
}

/// Slack allowed on the knee cosine before a target counts as out of reach; it absorbs rounding
/// at a straight knee so that a pose made by FK at q_knee = 0 still solves.
const REACH_SLACK: f64 = 1e-9;

/// Joint angles `[hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]` that put the
/// sole frame at `sole` with the pelvis (`base_link`) at `pelvis`, both in one world frame.
/// The knee solution is the flexed one (`knee >= 0`).
pub fn leg_ik(geom: &LegGeometry, side: Side, pelvis: &Transform, sole: &Transform) -> Result<[f64; 6], IkError> {
    let r7 = sole.rotation;
    let p7 = sole.translation - r7 * geom.ankle_to_sole(side);
    let p1 = pelvis.translation + pelvis.rotation * geom.hip_offset(side);
    let r = r7.transpose() * (p1 - p7);
    let c = r.norm();
    if !c.is_finite() || !pelvis.rotation.iter().all(|v| v.is_finite()) {
        return Err(IkError::NotFinite { side: side.name() });
    }
    let (a, b) = (geom.thigh_m, geom.shin_m);
    let cos_knee = (c * c - a * a - b * b) / (2.0 * a * b);
    if !(-1.0 - REACH_SLACK..=1.0 + REACH_SLACK).contains(&cos_knee) {
        return Err(IkError::OutOfReach { side: side.name(), distance_m: c, min_m: (a - b).abs(), max_m: a + b });
    }
    let q4 = cos_knee.clamp(-1.0, 1.0).acos();
    let alpha = ((a / c) * (PI - q4).sin()).clamp(-1.0, 1.0).asin();
    let sign_z = if r.z >= 0.0 { 1.0 } else { -1.0 };
    let q5 = -r.x.atan2(sign_z * (r.y * r.y + r.z * r.z).sqrt()) - alpha;
    let mut q6 = r.y.atan2(r.z);
    if q6 > FRAC_PI_2 {
        q6 -= PI;
    } else if q6 < -FRAC_PI_2 {
        q6 += PI;
    }
    let rh = pelvis.rotation.transpose() * r7 * rot_x(-q6) * rot_y(-q4 - q5);
    let q1 = (-rh[(0, 1)]).atan2(rh[(1, 1)]);
    let (s1, c1) = q1.sin_cos();
    let q2 = rh[(2, 1)].atan2(-rh[(0, 1)] * s1 + rh[(1, 1)] * c1);
    let q3 = (-rh[(2, 0)]).atan2(rh[(2, 2)]);
    Ok([q1, q2, q3, q4, q5, q6])
}

/// Sole frame in the pelvis (`base_link`) frame for leg joint angles `q` (chain order).
pub fn leg_fk(geom: &LegGeometry, side: Side, q: &[f64; 6]) -> Transform {
    let hip_r = rot_z(q[0]) * rot_x(q[1]) * rot_y(q[2]);
    let knee_p = geom.hip_offset(side) + hip_r * Vector3::new(0.0, 0.0, -geom.thigh_m);
    let knee_r = hip_r * rot_y(q[3]);
    let ankle_p = knee_p + knee_r * Vector3::new(0.0, 0.0, -geom.shin_m);
    let foot_r = knee_r * rot_y(q[4]) * rot_x(q[5]);
    Transform { rotation: foot_r, translation: ankle_p + foot_r * geom.ankle_to_sole(side) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_posture_puts_the_soles_where_the_reference_says() {
        // hoap3.md: at q = 0 the soles are at about (-0.021, +-0.044, -0.305) from the waist joint.
        let g = LegGeometry::hoap3();
        for side in [Side::Left, Side::Right] {
            let t = leg_fk(&g, side, &[0.0; 6]).translation;
            assert!((t.x + 0.021).abs() < 1e-12 && (t.y - side.sign() * 0.044).abs() < 1e-12);
            assert!((t.z + 0.305).abs() < 1e-12);
        }
    }

    #[test]
    fn round_trip_on_a_bent_leg() {
        let g = LegGeometry::hoap3();
        let q = [0.2, 0.1, -0.4, 0.9, -0.3, -0.12];
        for side in [Side::Left, Side::Right] {
            let sole = leg_fk(&g, side, &q);
            let back = leg_ik(&g, side, &Transform::identity(), &sole).expect("solves");
            for (a, b) in q.iter().zip(&back) {
                assert!((a - b).abs() < 1e-9, "{q:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn elementary_rotations_turn_the_right_way() {
        let v = Vector3::new(1.0, 0.0, 0.0);
        assert!((rot_z(FRAC_PI_2) * v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((rot_y(FRAC_PI_2) * v - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((rot_x(FRAC_PI_2) * Vector3::new(0.0, 1.0, 0.0) - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn unreachable_ankle_is_an_error() {
        let g = LegGeometry::hoap3();
        let far = Transform { rotation: Matrix3::identity(), translation: Vector3::new(0.0, 0.04, -0.5) };
        assert!(matches!(leg_ik(&g, Side::Left, &Transform::identity(), &far), Err(IkError::OutOfReach { .. })));
    }
}
