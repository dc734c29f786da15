//! The motion guarantee's bound against forward kinematics: along straight joint-space
//! segments, no point of any collision shape travels farther than `MotionBound::segment` says.
//!
//! The planner certifies its motions with this bound and the validator subdivides with it, so
//! a bound that is too small would let both pass a motion that sweeps through an obstacle.
//! Sampling cannot prove the bound; it can catch a bound that is wrong.

use model::motion::{geometry_radius, MotionBound};
use model::RobotModel;
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};

fn asset(name: &str) -> String {
    format!("{}/../assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Points on every collision shape's bounding ball (centre and six poles), in link frames.
fn probe_points(model: &RobotModel) -> Vec<(usize, Point3<f64>)> {
    let mut out = Vec::new();
    for (l, link) in model.links().iter().enumerate() {
        for c in &link.collisions {
            let centre = Point3::from(c.origin.translation.vector);
            let r = geometry_radius(&c.geometry);
            out.push((l, centre));
            for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
                out.push((l, centre + axis * r));
                out.push((l, centre - axis * r));
            }
        }
    }
    out
}

/// Path length of every probe point along the segment a -> b (sum of chords over fine
/// substeps: at most the arc length) never exceeds the bound.
fn check_model(model: &RobotModel, segments: usize, seed: u64) {
    let bound = MotionBound::new(model);
    let probes = probe_points(model);
    assert!(!probes.is_empty());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let limits = model.variable_limits();
    let sub = 40;
    for _ in 0..segments {
        let a = model.random_configuration(&mut rng);
        let mut b = a.clone();
        for (v, lim) in b.iter_mut().zip(&limits) {
            let step: f64 = rng.random_range(-0.3..0.3);
            *v = (*v + step).clamp(lim.lower.max(-1e3), lim.upper.min(1e3));
        }
        let allowed = bound.segment(&a, &b);
        let lerp =
            |t: f64| -> Vec<f64> { a.iter().zip(&b).map(|(x, y)| x + (y - x) * t).collect() };
        let mut travelled = vec![0.0f64; probes.len()];
        let mut prev = model.link_poses(&a);
        for k in 1..=sub {
            let poses = model.link_poses(&lerp(k as f64 / sub as f64));
            for (i, (l, p)) in probes.iter().enumerate() {
                travelled[i] += ((poses[*l] * p) - (prev[*l] * p)).norm();
            }
            prev = poses;
        }
        let worst = travelled.iter().cloned().fold(0.0, f64::max);
        assert!(
            worst <= allowed + 1e-9,
            "a shape point travelled {worst} m, the bound allows {allowed} m"
        );
    }
}

#[test]
fn no_shape_of_the_pr2_travels_farther_than_the_bound() {
    let pr2 = RobotModel::from_urdf_file(asset("pr2.urdf")).unwrap();
    check_model(&pr2, 300, 11);
}

#[test]
fn no_shape_of_the_chair_travels_farther_than_the_bound() {
    let chair = RobotModel::from_urdf_file(asset("folding_chair.urdf")).unwrap();
    check_model(&chair, 300, 12);
}
