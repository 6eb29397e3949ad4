//! The one math boundary of the crate: conversions between the crate's nalgebra `f64`
//! types and rapier/parry's glam types (`DVec3`, `DQuat`, `DPose3`, `DMat3`).
//!
//! Nothing outside `src/sim/` sees a glam type; inside `src/sim/` every conversion goes
//! through these functions.

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Matrix, Pose, Rotation, Vector};

/// nalgebra vector to glam.
#[inline]
pub(crate) fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// glam vector to nalgebra.
#[inline]
pub(crate) fn from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra unit quaternion to glam.
#[inline]
pub(crate) fn rot_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

/// glam quaternion to a nalgebra unit quaternion (renormalised).
#[inline]
pub(crate) fn rot_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// nalgebra isometry to a glam pose.
#[inline]
pub(crate) fn pose_to_glam(x: &Isometry3<f64>) -> Pose {
    Pose::from_parts(to_glam(&x.translation.vector), rot_to_glam(&x.rotation))
}

/// glam pose to a nalgebra isometry.
#[inline]
pub(crate) fn pose_from_glam(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(from_glam(p.translation)),
        rot_from_glam(p.rotation),
    )
}

/// nalgebra 3×3 matrix to glam (column-major on both sides).
#[inline]
pub(crate) fn mat_to_glam(m: &Matrix3<f64>) -> Matrix {
    Matrix::from_cols(
        Vector::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        Vector::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        Vector::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let x = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let y = pose_from_glam(&pose_to_glam(&x));
        assert!((x.translation.vector - y.translation.vector).norm() < 1e-15);
        assert!(x.rotation.angle_to(&y.rotation) < 1e-12);
        let p = Vector3::new(0.5, 0.25, -1.0);
        let a = x * nalgebra::Point3::from(p);
        let b = pose_to_glam(&x).transform_point(to_glam(&p));
        assert!((a.coords - from_glam(b)).norm() < 1e-14);
        let m = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
        let g = mat_to_glam(&m);
        let v = Vector3::new(0.3, -0.7, 1.3);
        assert!((m * v - from_glam(g * to_glam(&v))).norm() < 1e-14);
    }
}
