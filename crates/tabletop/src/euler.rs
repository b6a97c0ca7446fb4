//! CALVIN's (PyBullet's) Euler convention and the wrapped angle difference its relative actions use.
//!
//! PyBullet's `getEulerFromQuaternion` returns (roll, pitch, yaw) with R = Rz(yaw)·Ry(pitch)·Rx(roll)
//! (extrinsic x-y-z), the same convention as nalgebra's `from_euler_angles` / `euler_angles`.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// (roll, pitch, yaw) of `q` in CALVIN's convention.
pub fn euler_from_quaternion(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// The rotation with CALVIN Euler angles `e` = (roll, pitch, yaw).
pub fn quaternion_from_euler(e: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(e.x, e.y, e.z)
}

/// (roll, pitch, yaw) of a rotation matrix in CALVIN's convention.
pub fn euler_from_rotation(r: &Rotation3<f64>) -> Vector3<f64> {
    let (a, b, c) = r.euler_angles();
    Vector3::new(a, b, c)
}

/// `a` wrapped into [-π, π).
pub fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// The wrapped difference `b - a` per component, as CALVIN's relative orientation actions use
/// (roll sits near ±π with the gripper down, so a plain difference would jump by 2π).
pub fn wrapped_difference(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(wrap_angle(b.x - a.x), wrap_angle(b.y - a.y), wrap_angle(b.z - a.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_convention_is_extrinsic_xyz() {
        let e = Vector3::new(0.3, -0.2, 1.1);
        let direct = Rotation3::from_axis_angle(&Vector3::z_axis(), e.z)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), e.y)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), e.x);
        let q = quaternion_from_euler(&e);
        assert!((q.to_rotation_matrix().matrix() - direct.matrix()).norm() < 1e-12);
        assert!((euler_from_quaternion(&q) - e).norm() < 1e-12);
    }

    #[test]
    fn wrapping_crosses_pi_the_short_way() {
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        let d = wrapped_difference(&Vector3::new(3.1, 0.0, 0.0), &Vector3::new(-3.1, 0.0, 0.0));
        assert!((d.x - (2.0 * PI - 6.2)).abs() < 1e-12);
    }
}
