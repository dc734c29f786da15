//! The one boundary between nalgebra (f64, used for all kinematics) and parry3d's glam types
//! (f32, used only inside collision queries).

use nalgebra::Isometry3;
use parry3d::math::{Pose, Vector};

/// A nalgebra isometry as a parry pose.
#[inline]
pub fn to_parry_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.coords; // (i, j, k, w)
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        parry3d::math::Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32),
    )
}

/// A nalgebra vector as a parry vector.
#[inline]
pub fn to_parry_vector(v: &nalgebra::Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}
