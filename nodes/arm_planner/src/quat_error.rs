//! Unit-quaternion orientation error of CLIK (Chiaverini & Siciliano), with the sign flip that keeps the shorter way round.
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Returns the desired quaternion with its sign chosen so that it lies in the same hemisphere as `current`.
///
/// `q` and `-q` are the same rotation, but the error formula below sees them as a rotation by `theta` or by
/// `2 pi - theta`: without the flip the loop would turn the long way round whenever `<Q_d, Q_e> < 0`.
#[must_use]
pub fn same_hemisphere(desired: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Quaternion<f64> {
    let d = *desired.quaternion();
    if d.dot(current.quaternion()) < 0.0 {
        -d
    } else {
        d
    }
}

/// Orientation error `e_O = eta_e eps_d - eta_d eps_e - S(eps_d) eps_e`, the vector part of `Q_d Q_e^-1`,
/// expressed in the frame both quaternions are given in (the world-aligned frame of the Jacobian).
///
/// Its norm is `sin(theta / 2)` for an error rotation by `theta`, and after the sign flip `theta <= pi`.
#[must_use]
pub fn orientation_error(desired: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Vector3<f64> {
    let d = same_hemisphere(desired, current);
    let e = current.quaternion();
    let (eta_d, eps_d) = (d.w, d.imag());
    let (eta_e, eps_e) = (e.w, e.imag());
    eps_d * eta_e - eps_e * eta_d - eps_d.cross(&eps_e)
}

/// Angle in radians (in `[0, pi]`) of the rotation taking `current` onto `desired`.
#[must_use]
pub fn angle_between(desired: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> f64 {
    desired.angle_to(current)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_matches_the_vector_part_of_the_relative_quaternion() {
        let d = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let e = UnitQuaternion::from_euler_angles(-0.1, 0.4, 0.2);
        let rel = d * e.inverse();
        let expected = if rel.w < 0.0 { -rel.imag() } else { rel.imag() };
        assert!((orientation_error(&d, &e) - expected).norm() < 1e-12);
    }

    #[test]
    fn error_is_zero_at_the_target_and_sized_by_half_the_angle() {
        let e = UnitQuaternion::from_euler_angles(0.5, 0.1, -0.7);
        assert!(orientation_error(&e, &e).norm() < 1e-15);
        let d = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.8) * e;
        let err = orientation_error(&d, &e);
        assert!((err.norm() - (0.4f64).sin()).abs() < 1e-12);
        // The error points along the world axis of the missing rotation.
        assert!((err.normalize() - Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn sign_flipped_desired_quaternion_gives_the_same_short_way_error() {
        let e = UnitQuaternion::from_euler_angles(0.2, 0.3, 0.4);
        let d = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.6) * e;
        let flipped = UnitQuaternion::new_unchecked(-*d.quaternion());
        assert!(flipped.quaternion().dot(e.quaternion()) < 0.0, "the test must exercise the flip");
        let a = orientation_error(&d, &e);
        let b = orientation_error(&flipped, &e);
        assert!((a - b).norm() < 1e-12);
        // Without the flip the error would point the other way (the long way round, 2 pi - 0.6).
        let q = flipped.quaternion();
        let naive = q.imag() * e.w - e.imag() * q.w - q.imag().cross(&e.imag());
        assert!(naive.dot(&a) < 0.0);
    }
}
