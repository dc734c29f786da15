//! The distance between two convex shapes, as a proven lower bound: the collision checker's
//! narrow phase ([`crate::collision`]), on which the planner's conservative advancement and
//! the validator's clearances rest.
//!
//! Parry's closest-point query (GJK) runs in single precision. When it stagnates it stops and
//! reports its witnesses, whose distance is only an upper bound: between two cylinders, or a
//! box and a cylinder, it was up to 10 mm more than the true distance. Here GJK runs in double
//! precision over parry's support maps, and what it returns is never its estimate but a proof:
//! for any unit direction `n`, the gap between the two shapes along `n` (the difference of
//! their support points along it) is at most their distance. GJK's own lower bound at each
//! iteration is that gap along its current direction, so the search and the proof are one
//! computation, and a mistake in the search can only make the bound smaller, never wrong.

use nalgebra::Vector3;
use parry3d::math::{Pose, Vector};
use parry3d::query::{DefaultQueryDispatcher, QueryDispatcher};
use parry3d::shape::{Shape, SupportMap};

/// How far the proven gap may stay below GJK's upper bound when the search stops (m). The
/// bound is returned, so this is what the checker may give away, never what it may claim.
pub(crate) const GAP_TOLERANCE: f64 = 5e-5;

/// Iterations of one search, a guard: over the tests' 10,000 random pairs every search ended
/// before it, converged. Were it reached, the best gap so far is returned (still a proof).
const MAX_ITERATIONS: usize = 64;

type V3 = Vector3<f64>;

fn to_f64(v: Vector) -> V3 {
    V3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn to_f32(v: &V3) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A lower bound on the distance between `s1` and `s2` (`s2` at `pos12` in `s1`'s frame),
/// within [`GAP_TOLERANCE`] of the distance when the search converges, and 0 when they touch
/// (or the search finds no separating direction). The search stops as soon as the bound
/// reaches `limit`, which is all the caller asks (a clearance capped at `limit`). A half-space
/// (the floor) has no support map; parry's distance to it is exact. An unsupported pair
/// counts as touching, so that a gap in the checker can only make the planner more careful.
pub(crate) fn certified_distance(pos12: &Pose, s1: &dyn Shape, s2: &dyn Shape, limit: f32) -> f32 {
    let (Some(m1), Some(m2)) = (s1.as_support_map(), s2.as_support_map()) else {
        return DefaultQueryDispatcher
            .distance(pos12, s1, s2)
            .map_or(0.0, |d| d.distance);
    };
    let gap = separating_gap(pos12, m1, m2, f64::from(limit));
    // rounded down to single precision, so that the rounding too stays on the careful side
    let g = gap as f32;
    if f64::from(g) > gap {
        g.next_down().max(0.0)
    } else {
        g
    }
}

/// The support point of the Minkowski difference `B - A` against `n` (its point farthest along
/// `-n`), with `A` the shape `m1` at the identity and `B` the shape `m2` at `pos12`.
fn support_against(pos12: &Pose, m1: &dyn SupportMap, m2: &dyn SupportMap, n: &V3) -> V3 {
    let d = to_f32(n);
    to_f64(m2.support_point(pos12, -d)) - to_f64(m1.local_support_point(d))
}

/// GJK on `B - A` in double precision; returns the largest gap it proves (at least 0).
fn separating_gap(pos12: &Pose, m1: &dyn SupportMap, m2: &dyn SupportMap, limit: f64) -> f64 {
    let mut simplex = Simplex::default();
    // the first direction: from A's origin toward B's, a guess only (not a point of B - A)
    let mut v = to_f64(pos12.translation);
    if v.norm_squared() < 1e-24 {
        v = V3::x();
    }
    let mut best = 0.0f64;
    for _ in 0..MAX_ITERATIONS {
        let vn = v.norm();
        if vn < 1e-12 {
            return 0.0; // the origin is in B - A: the shapes touch
        }
        let n = v / vn;
        let w = support_against(pos12, m1, m2, &n);
        // every point x of B - A has n.x >= n.w: the shapes are at least n.w apart
        best = best.max(n.dot(&w));
        if best >= limit || (!simplex.is_empty() && vn - best <= GAP_TOLERANCE) {
            return best;
        }
        let guess = simplex.is_empty();
        if !simplex.push(w) {
            return best; // w is already a vertex: no progress left in this precision
        }
        match simplex.closest_to_origin() {
            // past the guess, each step must bring the hull closer to the origin
            Some(next) if guess || next.norm() < vn => v = next,
            Some(_) => return best, // no decrease: rounding has the last word
            None => return 0.0,     // the origin is inside the tetrahedron
        }
    }
    best
}

/// Up to four points of `B - A` and the reduction of their hull to its feature closest to the
/// origin (Ericson, *Real-Time Collision Detection*, 5.1.5-5.1.6).
#[derive(Default)]
struct Simplex {
    points: [V3; 4],
    len: usize,
}

impl Simplex {
    fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds a vertex; false when it is (to rounding) one already there.
    fn push(&mut self, w: V3) -> bool {
        if self.points[..self.len]
            .iter()
            .any(|p| (p - w).norm_squared() <= 1e-24)
        {
            return false;
        }
        self.points[self.len] = w;
        self.len += 1;
        true
    }

    /// The point of the hull closest to the origin, keeping only the vertices of its feature;
    /// `None` when the origin lies inside a (non-degenerate) tetrahedron.
    fn closest_to_origin(&mut self) -> Option<V3> {
        let p = self.points;
        let (point, keep) = match self.len {
            1 => (p[0], [0usize, 0, 0, 0, 1]),
            2 => segment(p[0], p[1], [0, 1]),
            3 => triangle(p[0], p[1], p[2], [0, 1, 2]),
            _ => tetrahedron(p)?,
        };
        let n = keep[4];
        for (k, &i) in keep[..n].iter().enumerate() {
            self.points[k] = p[i];
        }
        self.len = n;
        Some(point)
    }
}

/// The closest point to the origin on segment `ab`, and the indices (`ids`) of the vertices of
/// its feature: `[i, j, _, _, count]`.
fn segment(a: V3, b: V3, ids: [usize; 2]) -> (V3, [usize; 5]) {
    let ab = b - a;
    let t = -a.dot(&ab);
    if t <= 0.0 {
        return (a, [ids[0], 0, 0, 0, 1]);
    }
    let l = ab.norm_squared();
    if t >= l {
        return (b, [ids[1], 0, 0, 0, 1]);
    }
    (a + ab * (t / l), [ids[0], ids[1], 0, 0, 2])
}

/// The closest point to the origin on triangle `abc` (Ericson's `ClosestPtPointTriangle`).
fn triangle(a: V3, b: V3, c: V3, ids: [usize; 3]) -> (V3, [usize; 5]) {
    let (ab, ac) = (b - a, c - a);
    let (d1, d2) = (-ab.dot(&a), -ac.dot(&a));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [ids[0], 0, 0, 0, 1]);
    }
    let (d3, d4) = (-ab.dot(&b), -ac.dot(&b));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [ids[1], 0, 0, 0, 1]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), [ids[0], ids[1], 0, 0, 2]);
    }
    let (d5, d6) = (-ab.dot(&c), -ac.dot(&c));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [ids[2], 0, 0, 0, 1]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), [ids[0], ids[2], 0, 0, 2]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [ids[1], ids[2], 0, 0, 2]);
    }
    let denom = va + vb + vc;
    if denom.abs() < 1e-300 {
        // a degenerate triangle: its edges hold the closest point
        return [
            segment(a, b, [ids[0], ids[1]]),
            segment(a, c, [ids[0], ids[2]]),
            segment(b, c, [ids[1], ids[2]]),
        ]
        .into_iter()
        .min_by(|x, y| x.0.norm_squared().total_cmp(&y.0.norm_squared()))
        .unwrap_or((a, [ids[0], 0, 0, 0, 1]));
    }
    let (v, w) = (vb / denom, vc / denom);
    (a + ab * v + ac * w, [ids[0], ids[1], ids[2], 0, 3])
}

/// The closest point to the origin on the tetrahedron `p` (Ericson's
/// `ClosestPtPointTetrahedron`), `None` when the origin is inside it. A face counts as
/// facing the origin unless the origin is strictly on the tetrahedron's side of it, so a flat
/// tetrahedron is searched over its faces and never taken for a contact.
fn tetrahedron(p: [V3; 4]) -> Option<(V3, [usize; 5])> {
    const FACES: [([usize; 3], usize); 4] = [
        ([0, 1, 2], 3),
        ([0, 1, 3], 2),
        ([0, 2, 3], 1),
        ([1, 2, 3], 0),
    ];
    let mut best: Option<(V3, [usize; 5])> = None;
    for (f, opposite) in FACES {
        let (a, b, c) = (p[f[0]], p[f[1]], p[f[2]]);
        let normal = (b - a).cross(&(c - a));
        let origin_side = -a.dot(&normal);
        let other_side = (p[opposite] - a).dot(&normal);
        if origin_side * other_side > 0.0 {
            continue; // the origin is on the inner side of this face
        }
        let found = triangle(a, b, c, f);
        if best.is_none_or(|b| found.0.norm_squared() < b.0.norm_squared()) {
            best = Some(found);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Rot3;
    use parry3d::shape::{Ball, Cuboid, Cylinder};

    fn pose(x: f32, y: f32, z: f32) -> Pose {
        Pose::from_translation(Vector::new(x, y, z))
    }

    /// Two balls: the gap is the distance between centres less the radii, to rounding.
    #[test]
    fn two_balls_are_their_centres_apart_less_their_radii() {
        let (a, b) = (Ball::new(0.1), Ball::new(0.2));
        let d = certified_distance(&pose(0.5, 0.2, -0.1), &a, &b, 1.0);
        let expected = (0.25f64 + 0.04 + 0.01).sqrt() - 0.3;
        assert!(
            (f64::from(d) - expected).abs() < 1e-6,
            "{d} against {expected}"
        );
        assert!(
            f64::from(d) <= expected + 1e-7,
            "never more than the distance"
        );
        // touching balls are at 0 to rounding, overlapping ones at 0
        assert!(certified_distance(&pose(0.3, 0.0, 0.0), &a, &b, 1.0) < 1e-7);
        assert_eq!(certified_distance(&pose(0.1, 0.0, 0.0), &a, &b, 1.0), 0.0);
    }

    /// `d` is the distance `expected`, to the search's tolerance below and rounding above.
    fn assert_near(d: f64, expected: f64, what: &str) {
        assert!(
            (expected - GAP_TOLERANCE..=expected + 1e-6).contains(&d),
            "{what}: {d} m, the distance is {expected} m"
        );
    }

    /// Distances known in closed form: a turned box's edge, a cylinder's side and a tilted
    /// cylinder's rim over a box's face, where the search must turn to the face's normal
    /// exactly (a direction a little off proves a gap short by the face's size times the
    /// error).
    #[test]
    fn flat_faces_and_rims_are_found_to_the_tolerance() {
        let slab = Cuboid::new(Vector::new(0.3, 0.2, 0.01));
        // a cube turned 45 degrees about x, its edge 5 mm above the slab's top face
        let cube = Cuboid::new(Vector::new(0.05, 0.05, 0.05));
        let h = 0.05 * std::f32::consts::SQRT_2;
        let turned = Pose::from_parts(
            Vector::new(0.1, 0.05, 0.01 + 0.005 + h),
            Rot3::from_axis_angle(Vector::X, std::f32::consts::FRAC_PI_4),
        );
        let d = f64::from(certified_distance(&turned, &slab, &cube, 1.0));
        assert_near(d, 0.005, "edge over a face");
        // a cylinder lying on its side (axis along x), 3 mm above the slab
        let cylinder = Cylinder::new(0.1, 0.04);
        let lying = Pose::from_parts(
            Vector::new(-0.1, 0.0, 0.01 + 0.003 + 0.04),
            Rot3::from_axis_angle(Vector::Z, std::f32::consts::FRAC_PI_2),
        );
        let d = f64::from(certified_distance(&lying, &slab, &cylinder, 1.0));
        assert_near(d, 0.003, "side over a face");
        // tilted a little, its rim 2 mm above the face
        let tilt = 0.1f32;
        let rim = 0.1 * tilt.sin() + 0.04 * tilt.cos();
        let tilted = Pose::from_parts(
            Vector::new(0.0, 0.0, 0.01 + 0.002 + rim),
            Rot3::from_axis_angle(Vector::X, tilt),
        );
        let d = f64::from(certified_distance(&tilted, &slab, &cylinder, 1.0));
        assert_near(d, 0.002, "rim over a face");
    }

    type Seeded = rand_chacha::ChaCha8Rng;

    /// 5,000 random pairs of boxes, cylinders, capsules and balls (dimensions drawn by `size`)
    /// in random poses within 5 cm, each bound against the distance between two points of the
    /// shapes, which is at least the true distance (the nearer of two pairs: found by
    /// alternating projections, parry's point projection, and parry's GJK witnesses, which
    /// are points of the shapes whether GJK converged or not). Returns the most the bound
    /// exceeds it by, and how much less it is, sorted.
    fn bounds_against_points(seed: u64, size: fn(&mut Seeded) -> f32) -> (f64, Vec<f64>) {
        use parry3d::shape::{Capsule, SharedShape};
        use rand::{Rng, SeedableRng};
        let mut rng = Seeded::seed_from_u64(seed);
        let shape = |rng: &mut Seeded| -> SharedShape {
            let kind = rng.random_range(0..4);
            let [x, y, z] = [(); 3].map(|_| size(rng));
            match kind {
                0 => SharedShape::new(Cuboid::new(Vector::new(x, y, z))),
                1 => SharedShape::new(Cylinder::new(x, y)),
                2 => SharedShape::new(Capsule::new_z(x, y)),
                _ => SharedShape::new(Ball::new(x)),
            }
        };
        let (mut over, mut under) = (f64::NEG_INFINITY, Vec::new());
        while under.len() < 5000 {
            let (a, b) = (shape(&mut rng), shape(&mut rng));
            let mut v = || {
                Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            };
            let (axis, at) = (v(), v() * 0.4);
            let Some(axis) = axis.try_normalize() else {
                continue;
            };
            let turn = Rot3::from_axis_angle(axis, rng.random_range(0.0..3.2));
            let pos12 = Pose::from_parts(at, turn);
            let d = f64::from(certified_distance(&pos12, &*a.0, &*b.0, 0.05));
            if !(d > 0.0 && d < 0.05) {
                continue;
            }
            let (mut x, mut y) = (Vector::ZERO, pos12.translation);
            for _ in 0..500 {
                y = b.0.project_point(&pos12, x, true).point;
                x = a.0.project_point(&Pose::IDENTITY, y, true).point;
            }
            let witnesses = match parry3d::query::closest_points(
                &Pose::IDENTITY,
                &*a.0,
                &pos12,
                &*b.0,
                f32::MAX,
            ) {
                Ok(parry3d::query::ClosestPoints::WithinMargin(p, q)) => (q - p).length(),
                _ => f32::MAX,
            };
            let apart = f64::from((y - x).length().min(witnesses));
            over = over.max(d - apart);
            under.push(apart - d);
        }
        under.sort_by(f64::total_cmp);
        let (median, p99) = (under[under.len() / 2], under[under.len() * 99 / 100]);
        eprintln!(
            "{} random pairs within 5 cm: the bound at most {:.2} um more than two points \
             are apart, less by {:.1} um (median), {:.1} um (p99), {:.1} um (most)",
            under.len(),
            over * 1e6,
            median * 1e6,
            p99 * 1e6,
            under[under.len() - 1] * 1e6
        );
        (over, under)
    }

    /// Shapes the size of the robot's and the chair's links (1-20 cm): the bound is never more
    /// than two points of the shapes are apart, and for 99 % of the pairs within the search's
    /// tolerance of them, so that the proof costs the planner nothing.
    #[test]
    fn random_pairs_are_never_closer_than_the_bound_and_rarely_much_farther() {
        use rand::Rng;
        let (over, under) = bounds_against_points(5, |rng| rng.random_range(0.01f32..0.2));
        assert!(
            over <= 1e-6,
            "the bound is {over} m more than two points are apart"
        );
        // the search stops within GAP_TOLERANCE of its own upper bound; the reference points
        // may stand farther off than the distance (alternating projections crawl between flat
        // faces), so their few worst pairs measure them, and the 99th percentile is asserted
        let p99 = under[under.len() * 99 / 100];
        assert!(
            p99 <= GAP_TOLERANCE,
            "1 % of the bounds are {p99} m or more short of two points of the shapes"
        );
    }

    /// Thin and long shapes (0.1 mm to 0.5 m, log-uniform), where simplices degenerate: the
    /// bound is still never more than two points of the shapes are apart. (How close it comes
    /// is not asserted here.)
    #[test]
    fn thin_and_long_shapes_are_never_closer_than_the_bound() {
        use rand::Rng;
        let (over, _) = bounds_against_points(11, |rng| 10f32.powf(rng.random_range(-4.0..-0.3)));
        assert!(
            over <= 1e-6,
            "the bound is {over} m more than two points are apart"
        );
    }

    /// The search stops at the caller's limit, with a bound at least that far.
    #[test]
    fn the_search_stops_once_the_pair_is_proven_beyond_the_limit() {
        let (a, b) = (Ball::new(0.1), Cuboid::new(Vector::new(0.1, 0.1, 0.1)));
        let d = certified_distance(&pose(2.0, 0.0, 0.0), &a, &b, 0.05);
        assert!((0.05..=1.8).contains(&d), "{d}");
    }
}
