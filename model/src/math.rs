//! Small numeric helpers that several crates need the same way (the inverse kinematics here,
//! the estimator downstream): one definition each, so that "finite pose" and "angle wrapped
//! into one turn" mean the same thing everywhere.

use nalgebra::Isometry3;

/// Tolerance on the norm of a pose's quaternion for [`finite_iso`].
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// Whether a pose is usable: every translation and quaternion component finite and the
/// quaternion of unit norm (within [`UNIT_QUATERNION_TOLERANCE`]).
pub fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
        && (p.rotation.coords.norm() - 1.0).abs() < UNIT_QUATERNION_TOLERANCE
}

/// An angle (rad) wrapped into `(-π, π]`: the same direction, the short way round.
pub fn wrap_angle(a: f64) -> f64 {
    // The inverse kinematics' original formula, kept bit for bit: plans depend on its rounding.
    let two_pi = std::f64::consts::TAU;
    let mut r = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI {
        r += two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_keeps_one_turn() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn finite_iso_rejects_nan_and_non_unit() {
        let mut p = Isometry3::translation(1.0, 2.0, 3.0);
        assert!(finite_iso(&p));
        p.translation.x = f64::INFINITY;
        assert!(!finite_iso(&p));
        let mut q = Isometry3::identity();
        q.rotation = nalgebra::Unit::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0));
        assert!(!finite_iso(&q));
    }
}
