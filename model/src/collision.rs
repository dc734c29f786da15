//! Collision geometry and queries for a whole world state: the robot's links against each
//! other, against the object's links (the chair) and against the floor.
//!
//! Shapes come from the URDF collision elements (boxes, cylinders, capsules, spheres) as parry3d
//! shapes. A pair is skipped only when it provably cannot touch (sampling can show that a pair
//! *can* touch, never that it cannot): links joined by a joint (skipping links without
//! geometry), links joined by fixed joints alone, and links whose shapes, swept about the joints
//! between them over the joint limits, never meet ([`crate::motion`]); a link that provably stays
//! above the floor is not checked against it. Pairs in contact in every random sample are
//! allowed too, but reported (`AllowReason::Always`) so that a user sees them. Robot-object
//! pairs are never disabled: those are what planning must check. Instead each query may carry
//! [`Allowances`], e.g. the fingers of a gripper may touch the chair link they hold.
//!
//! Besides the yes/no query, [`CollisionWorld::clearance`] gives the distance between the
//! closest checked parts (capped), which the planner's conservative advancement uses to
//! certify the motion between two checked states.

use std::collections::HashMap;

use nalgebra::Isometry3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Rot3, Vector};
use parry3d::query::{DefaultQueryDispatcher, QueryDispatcher, Ray};
use parry3d::shape::SharedShape;
use rand::SeedableRng;

use crate::convert::to_parry_pose;
use crate::distance::certified_distance;
use crate::error::ModelError;
use crate::tree::{Geometry, JointId, LinkId, RobotModel};

/// Something that can collide: a robot link, an object link, or the floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Part {
    /// A link of the robot.
    Robot(LinkId),
    /// A link of the object (the chair).
    Object(LinkId),
    /// The floor plane `z = 0` of the world frame.
    Floor,
}

/// Why a pair of parts is not checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AllowReason {
    /// Same kinematic joint connects them (possibly through links without geometry).
    Adjacent,
    /// Joined by fixed joints only: their relative pose never changes.
    Rigid,
    /// Provably apart: their shapes, swept about the joints between each and their common
    /// ancestor over the joint limits, never meet (see [`crate::motion`]).
    Apart,
    /// In contact in every random sample: allowed, and listed by `msp urdf check` (sampling
    /// cannot prove it, so a user must see these pairs).
    Always,
    /// Allowed by hand.
    User,
}

impl AllowReason {
    /// Short name, as in an SRDF's `reason` attribute.
    pub fn as_str(self) -> &'static str {
        match self {
            AllowReason::Adjacent => "adjacent",
            AllowReason::Rigid => "rigid",
            AllowReason::Apart => "apart",
            AllowReason::Always => "always",
            AllowReason::User => "user",
        }
    }
}

/// The clearance of a world state: the smallest distance between two checked parts, capped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// The smallest distance (m), at most the query's cap; 0 when two parts touch.
    pub distance: f64,
    /// The pair at that distance (`None` when every pair is at least the cap apart).
    pub pair: Option<(Part, Part)>,
}

impl Clearance {
    /// Whether two parts touch.
    pub fn touching(&self) -> bool {
        self.distance <= 0.0
    }
}

/// Distance by which a distance the checker computes may exceed the true one (m). The narrow
/// phase returns a proven gap (`distance::certified_distance`), so this covers only the
/// single-precision rounding of the poses and support points it is computed from. Clearances
/// are reported this much smaller, so that the checker can only be more careful than the
/// geometry.
pub const DISTANCE_SLACK: f64 = 1e-4;

/// Extra pairs that one query may ignore (per-grasp allowances), and pairs that conservative
/// advancement ([`CollisionWorld::advance`]) lets come closer than its margin, each down to a
/// floor of its own (an escape from a start where the pair is already within the margin).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Allowances {
    pairs: Vec<(Part, Part)>,
    floors: Vec<((Part, Part), f64)>,
}

impl Allowances {
    /// No extra allowances.
    pub fn none() -> Self {
        Self::default()
    }

    /// Allows `a` and `b` to touch.
    pub fn allow(&mut self, a: Part, b: Part) -> &mut Self {
        self.pairs.push(if a <= b { (a, b) } else { (b, a) });
        self
    }

    /// Whether `a` and `b` may touch.
    #[inline]
    pub fn allows(&self, a: Part, b: Part) -> bool {
        let key = if a <= b { (a, b) } else { (b, a) };
        self.pairs.contains(&key)
    }

    /// Whether no extra pair may touch (floors aside: a pair with a floor may not touch).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Lets conservative advancement bring `a` and `b` as close as `floor` (m) instead of its
    /// margin, where `floor` is the smaller; they still may not touch. A later floor for the
    /// same pair replaces the earlier.
    pub fn allow_down_to(&mut self, a: Part, b: Part, floor: f64) -> &mut Self {
        let key = if a <= b { (a, b) } else { (b, a) };
        self.floors.retain(|(k, _)| *k != key);
        self.floors.push((key, floor));
        self
    }

    /// The floor [`allow_down_to`](Self::allow_down_to) set for `a` and `b`, if any.
    pub fn floor(&self, a: Part, b: Part) -> Option<f64> {
        let key = if a <= b { (a, b) } else { (b, a) };
        self.floors.iter().find(|(k, _)| *k == key).map(|&(_, f)| f)
    }

    /// Whether any pair has a floor of its own.
    pub fn has_floors(&self) -> bool {
        !self.floors.is_empty()
    }
}

#[derive(Clone)]
struct Body {
    group: usize,
    local: Pose,
    shape: SharedShape,
    /// A capsule that contains the shape, in the shape's frame: a cheap conservative test
    /// between the AABB test and the exact narrow phase.
    bound: BoundingCapsule,
    /// For cylinders, (half height, radius): their AABB has a closed form, which parry
    /// computes through six support-map queries instead.
    cylinder: Option<(f32, f32)>,
}

/// A segment with a radius, containing a shape.
#[derive(Clone, Copy, Debug)]
struct BoundingCapsule {
    a: Vector,
    b: Vector,
    radius: f32,
}

impl BoundingCapsule {
    /// The tightest capsule along the shape's longest axis (exact for capsules and balls).
    fn of(geometry: &Geometry) -> Self {
        match geometry {
            Geometry::Box { size } => {
                let h = [
                    size.x as f32 / 2.0,
                    size.y as f32 / 2.0,
                    size.z as f32 / 2.0,
                ];
                let long = (0..3).fold(0, |m, i| if h[i] > h[m] { i } else { m });
                let mut a = Vector::ZERO;
                a[long] = h[long];
                let r2: f32 = (0..3).filter(|&i| i != long).map(|i| h[i] * h[i]).sum();
                BoundingCapsule {
                    a,
                    b: -a,
                    radius: r2.sqrt(),
                }
            }
            // Parry's cylinder lies along y (the body's local pose turns it onto URDF's z).
            Geometry::Cylinder { radius, length } => {
                let a = Vector::new(0.0, *length as f32 / 2.0, 0.0);
                BoundingCapsule {
                    a,
                    b: -a,
                    radius: *radius as f32,
                }
            }
            Geometry::Capsule { radius, length } => {
                let a = Vector::new(0.0, 0.0, *length as f32 / 2.0);
                BoundingCapsule {
                    a,
                    b: -a,
                    radius: *radius as f32,
                }
            }
            Geometry::Sphere { radius } => BoundingCapsule {
                a: Vector::ZERO,
                b: Vector::ZERO,
                radius: *radius as f32,
            },
            Geometry::Mesh { .. } => BoundingCapsule {
                a: Vector::ZERO,
                b: Vector::ZERO,
                radius: f32::INFINITY,
            },
        }
    }
}

/// Exact AABB of a parry cylinder (axis along its local y) at `pose`: along each world axis
/// `k` the half extent is `h |u_k| + r sqrt(1 - u_k²)` for the axis direction `u`.
#[inline]
fn cylinder_aabb(pose: &Pose, half_height: f32, radius: f32) -> Aabb {
    let u = pose.rotation * Vector::Y;
    let ext = |c: f32| half_height * c.abs() + radius * (1.0 - c * c).max(0.0).sqrt();
    let half = Vector::new(ext(u.x), ext(u.y), ext(u.z));
    Aabb::new(pose.translation - half, pose.translation + half)
}

/// Squared distance between segments `p1 q1` and `p2 q2` (Ericson, Real-Time Collision
/// Detection, 5.1.9).
#[inline]
fn segment_distance_squared(p1: Vector, q1: Vector, p2: Vector, q2: Vector) -> f32 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(d1);
    let e = d2.dot(d2);
    let f = d2.dot(r);
    const EPS: f32 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let c1 = p1 + d1 * s;
    let c2 = p2 + d2 * t;
    (c1 - c2).length_squared()
}

/// Buffers for one query at a time; make one per thread with [`CollisionWorld::scratch`].
#[derive(Clone, Debug)]
pub struct CollisionScratch {
    robot_poses: Vec<Isometry3<f64>>,
    object_poses: Vec<Isometry3<f64>>,
    body_poses: Vec<Pose>,
    aabbs: Vec<Aabb>,
    /// World end points of each body's bounding capsule.
    segments: Vec<(Vector, Vector)>,
    /// What the buffers hold: the world (its [`CollisionWorld::placement_id`]) and the joint
    /// vectors last placed, so that a motion of a few joints re-places only what they move.
    placed: Option<(u64, Vec<f64>, Vec<f64>)>,
}

/// Summary of an allowed-collision computation: pairs of parts (links, the floor) per reason.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AcmSummary {
    /// Pairs allowed because they are adjacent.
    pub adjacent: usize,
    /// Pairs allowed because fixed joints alone join them.
    pub rigid: usize,
    /// Pairs allowed because they provably cannot meet within the joint limits.
    pub apart: usize,
    /// Pairs allowed because they touched in every random sample.
    pub always: usize,
    /// Pairs of parts with shapes still checked.
    pub checked_parts: usize,
    /// Shape pairs still checked.
    pub checked: usize,
    /// Samples used for the always-in-contact test.
    pub samples: usize,
}

/// The robot, an optional object, and the floor, with their collision shapes.
#[derive(Clone)]
pub struct CollisionWorld {
    robot: RobotModel,
    robot_base: Isometry3<f64>,
    object: Option<(RobotModel, Isometry3<f64>)>,
    floor: bool,
    bodies: Vec<Body>,
    n_groups: usize,
    acm: Vec<Option<AllowReason>>,
    /// Body pairs checked by a query (groups differ and are not allowed).
    pairs: Vec<(u16, u16)>,
    /// Bumped whenever `pairs` is rebuilt, so a [`MovingParts`] made earlier is not trusted.
    generation: u64,
    /// Unique to this world and its object pose (a fresh one from [`next_placement_id`] when
    /// the object moves), so that a scratch placed in another world is placed again in full.
    placement_id: u64,
    skipped_meshes: Vec<String>,
}

/// A fresh placement id (see `CollisionWorld::placement_id`).
fn next_placement_id() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// The pairs that can change when only some parts move (e.g. one arm along a path whose ends
/// are known to be free): each pair with at least one moving part. Made by
/// [`CollisionWorld::moving_parts`] and valid for that world's allowed-collision matrix.
#[derive(Clone, Debug)]
pub struct MovingParts {
    pairs: Vec<(u16, u16)>,
    generation: u64,
    /// Per pair: the (model, variable, gain) terms of the bound on how fast the pair's two
    /// shapes approach each other (empty when unknown: [`CollisionWorld::moving_parts`]).
    gains: Vec<Vec<(bool, usize, f64)>>,
    /// What the motion moves (`None` when unknown: [`CollisionWorld::moving_parts`]).
    placement: Option<MovedPlacement>,
}

/// What a motion of some variables moves: the rest of a placed world stays where it is.
#[derive(Clone, Debug)]
struct MovedPlacement {
    /// Per robot and object variable: whether the motion moves it.
    robot_vars: Vec<bool>,
    object_vars: Vec<bool>,
    /// Joints of the robot and of the object, in tree order, whose child link moves.
    robot_joints: Vec<JointId>,
    object_joints: Vec<JointId>,
    /// Bodies on links that move.
    bodies: Vec<u16>,
}

/// Per pair of a [`MovingParts`], the bound on how far the two shapes approach each other over
/// one straight joint-space segment (m), and what [`CollisionWorld::advance`] has learnt of the
/// pair's distance along that segment. Made by [`CollisionWorld::pair_speeds`] for one segment;
/// use it for states on that segment only.
#[derive(Clone, Debug, Default)]
pub struct PairSpeeds {
    speeds: Vec<f64>,
    /// Per pair: a lower bound on its distance (m) at the segment parameter beside it. Along
    /// the segment the pair closes at most `speed` per unit of the parameter, so at parameter
    /// `t` its distance is at least `bound - speed |t - at|` (conservative advancement per
    /// pair: a pair far away is not measured again until the motion could have closed its gap).
    known: Vec<(f64, f64)>,
}

/// What the broad phase learns of a pair's distance.
#[derive(Clone, Copy, Debug)]
enum PairDistance {
    /// The distance (from parry's narrow phase).
    Exact(f32),
    /// At least this far apart (the bounding volumes' separation), and at least the query's
    /// limit.
    AtLeast(f32),
}

/// What one step of conservative advancement may do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advance {
    /// Fraction of the segment the state may advance with every pair keeping the margin
    /// (at most the query's `max_t`); `None` when a pair is within the margin now.
    pub t: Option<f64>,
    /// The pair that limits the step (or is within the margin), with its distance (m).
    pub limit: Option<(Part, Part, f64)>,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("robot", &self.robot.name())
            .field("bodies", &self.bodies.len())
            .field("pairs", &self.pairs.len())
            .finish()
    }
}

fn shapes_of(
    model: &RobotModel,
    group_offset: usize,
    bodies: &mut Vec<Body>,
    skipped: &mut Vec<String>,
) -> Result<(), ModelError> {
    // Parry's cylinders and capsules lie along y; URDF's along z.
    let z_from_y = Pose::from_parts(
        Vector::ZERO,
        Rot3::from_rotation_x(std::f32::consts::FRAC_PI_2),
    );
    for (i, link) in model.links().iter().enumerate() {
        for c in &link.collisions {
            let local = to_parry_pose(&c.origin);
            let (shape, local) = match &c.geometry {
                Geometry::Box { size } => (
                    SharedShape::cuboid(
                        (size.x / 2.0) as f32,
                        (size.y / 2.0) as f32,
                        (size.z / 2.0) as f32,
                    ),
                    local,
                ),
                Geometry::Cylinder { radius, length } => (
                    SharedShape::cylinder((length / 2.0) as f32, *radius as f32),
                    local * z_from_y,
                ),
                Geometry::Capsule { radius, length } => (
                    SharedShape::capsule_z((length / 2.0) as f32, *radius as f32),
                    local,
                ),
                Geometry::Sphere { radius } => (SharedShape::ball(*radius as f32), local),
                Geometry::Mesh { filename } => {
                    skipped.push(format!("{}: mesh {filename}", link.name));
                    continue;
                }
            };
            bodies.push(Body {
                group: group_offset + i,
                local,
                shape,
                bound: BoundingCapsule::of(&c.geometry),
                cylinder: match &c.geometry {
                    Geometry::Cylinder { radius, length } => {
                        Some(((length / 2.0) as f32, *radius as f32))
                    }
                    _ => None,
                },
            });
        }
    }
    if bodies.len() > u16::MAX as usize {
        return Err(ModelError::BadGeometry {
            link: model.name().to_string(),
            reason: "too many collision shapes".into(),
        });
    }
    Ok(())
}

impl CollisionWorld {
    /// A world of `robot` with its root at `robot_base`, optionally an `object` at a pose, and
    /// optionally the floor. Every pair is checked until [`compute_allowed_collisions`] or
    /// [`allow`] says otherwise, except links joined by a joint.
    ///
    /// [`compute_allowed_collisions`]: Self::compute_allowed_collisions
    /// [`allow`]: Self::allow
    pub fn new(
        robot: RobotModel,
        robot_base: Isometry3<f64>,
        object: Option<(RobotModel, Isometry3<f64>)>,
        floor: bool,
    ) -> Result<Self, ModelError> {
        let mut bodies = Vec::new();
        let mut skipped = Vec::new();
        shapes_of(&robot, 0, &mut bodies, &mut skipped)?;
        let nr = robot.links().len();
        let no = object.as_ref().map_or(0, |(m, _)| m.links().len());
        if let Some((m, _)) = &object {
            shapes_of(m, nr, &mut bodies, &mut skipped)?;
        }
        let n_groups = nr + no + 1;
        if floor {
            bodies.push(Body {
                group: n_groups - 1,
                // The half-space below z = 0 (exact against every convex shape; a large box
                // would make GJK's tolerances grow with its size).
                local: Pose::IDENTITY,
                shape: SharedShape::halfspace(Vector::Z),
                // No finite capsule bounds a half-space; its AABB test is exact.
                bound: BoundingCapsule {
                    a: Vector::ZERO,
                    b: Vector::ZERO,
                    radius: f32::INFINITY,
                },
                cylinder: None,
            });
        }
        let mut world = CollisionWorld {
            robot,
            robot_base,
            object,
            floor,
            bodies,
            n_groups,
            acm: vec![None; n_groups * n_groups],
            pairs: Vec::new(),
            generation: 0,
            placement_id: next_placement_id(),
            skipped_meshes: skipped,
        };
        world.mark_adjacent();
        world.rebuild_pairs();
        Ok(world)
    }

    /// The robot model.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// The object model and its pose, if any.
    pub fn object(&self) -> Option<&(RobotModel, Isometry3<f64>)> {
        self.object.as_ref()
    }

    /// Moves the object (e.g. to a fresh chair estimate).
    pub fn set_object_pose(&mut self, pose: Isometry3<f64>) {
        if let Some((_, p)) = &mut self.object {
            *p = pose;
        }
        self.placement_id = next_placement_id();
    }

    /// Collision elements that were meshes and have no shape here.
    pub fn skipped_meshes(&self) -> &[String] {
        &self.skipped_meshes
    }

    /// Number of shapes.
    pub fn body_count(&self) -> usize {
        self.bodies.len()
    }

    /// Number of shape pairs a query checks.
    pub fn checked_pair_count(&self) -> usize {
        self.pairs.len()
    }

    fn group(&self, p: Part) -> usize {
        let nr = self.robot.links().len();
        match p {
            Part::Robot(l) => l.0,
            Part::Object(l) => nr + l.0,
            Part::Floor => self.n_groups - 1,
        }
    }

    fn part(&self, g: usize) -> Part {
        let nr = self.robot.links().len();
        if g < nr {
            Part::Robot(LinkId(g))
        } else if g + 1 < self.n_groups {
            Part::Object(LinkId(g - nr))
        } else {
            Part::Floor
        }
    }

    /// A readable name: `robot/<link>`, `object/<link>` or `floor`.
    pub fn part_name(&self, p: Part) -> String {
        match p {
            Part::Robot(l) => format!("robot/{}", self.robot.link_name(l)),
            Part::Object(l) => match &self.object {
                Some((m, _)) => format!("object/{}", m.link_name(l)),
                None => format!("object/#{}", l.0),
            },
            Part::Floor => "floor".to_string(),
        }
    }

    /// The allowance of one grasp: every robot link from `hand` down (the palm and its fingers)
    /// may touch the object link it holds.
    pub fn grasp_allowances(&self, hand: LinkId, held: LinkId, allow: &mut Allowances) {
        for l in self.robot.subtree(hand) {
            allow.allow(Part::Robot(l), Part::Object(held));
        }
    }

    /// Why the pair is not checked, or `None` when it is.
    pub fn allowed(&self, a: Part, b: Part) -> Option<AllowReason> {
        self.acm[self.group(a) * self.n_groups + self.group(b)]
    }

    /// Stops checking a pair.
    pub fn allow(&mut self, a: Part, b: Part, reason: AllowReason) {
        self.set_allowed(self.group(a), self.group(b), Some(reason));
        self.rebuild_pairs();
    }

    /// Stops checking several pairs at once (one rebuild of the pair list).
    pub fn allow_all(&mut self, pairs: &[(Part, Part)], reason: AllowReason) {
        for &(a, b) in pairs {
            self.set_allowed(self.group(a), self.group(b), Some(reason));
        }
        self.rebuild_pairs();
    }

    fn set_allowed(&mut self, ga: usize, gb: usize, reason: Option<AllowReason>) {
        self.acm[ga * self.n_groups + gb] = reason;
        self.acm[gb * self.n_groups + ga] = reason;
    }

    fn has_geometry(&self, g: usize) -> bool {
        self.bodies.iter().any(|b| b.group == g)
    }

    fn mark_adjacent(&mut self) {
        let nr = self.robot.links().len();
        let mut marks = Vec::new();
        let mut collect = |model: &RobotModel, offset: usize, world: &CollisionWorld| {
            for (i, link) in model.links().iter().enumerate() {
                if !world.has_geometry(offset + i) || link.parent_joint.is_none() {
                    continue;
                }
                // Walk up through links without geometry to the first one that has some.
                let mut l = LinkId(i);
                while let Some(j) = model.links()[l.0].parent_joint {
                    l = model.joints()[j.0].parent;
                    if world.has_geometry(offset + l.0) {
                        marks.push((offset + i, offset + l.0));
                        break;
                    }
                }
            }
        };
        collect(&self.robot, 0, self);
        if let Some((m, _)) = &self.object {
            collect(m, nr, self);
        }
        for (a, b) in marks {
            self.set_allowed(a, b, Some(AllowReason::Adjacent));
        }
    }

    fn rebuild_pairs(&mut self) {
        self.generation += 1;
        self.pairs.clear();
        for i in 0..self.bodies.len() {
            for j in (i + 1)..self.bodies.len() {
                let (gi, gj) = (self.bodies[i].group, self.bodies[j].group);
                if gi != gj && self.acm[gi * self.n_groups + gj].is_none() {
                    self.pairs.push((i as u16, j as u16));
                }
            }
        }
    }

    /// The first part that the straight segment from `from` to `to` (points in the world
    /// frame) passes through at the state (`robot_q`, `object_q`), leaving out the parts
    /// `skip` names; `None` when nothing blocks it. A line-of-sight query: whether a camera
    /// sees a marker past the robot's and the object's links and the floor (a segment that
    /// starts inside a shape is blocked by it, so the camera's own link is one to skip).
    pub fn segment_blocked(
        &self,
        s: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        from: &nalgebra::Point3<f64>,
        to: &nalgebra::Point3<f64>,
        skip: &dyn Fn(Part) -> bool,
    ) -> Option<Part> {
        let d = to - from;
        let len = d.norm();
        if !(len.is_finite() && len > 0.0) {
            return None;
        }
        // several lines of sight from one state (a camera frame's tags) place it once
        let same = |placed: &[f64], q: &[f64]| {
            placed.len() == q.len()
                && placed
                    .iter()
                    .zip(q)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        let holds = s.placed.as_ref().is_some_and(|(id, rq, oq)| {
            *id == self.placement_id && same(rq, robot_q) && same(oq, object_q)
        });
        if !holds {
            self.place(s, robot_q, object_q);
        }
        let dir = d / len;
        let ray = Ray::new(
            Vector::new(from.x as f32, from.y as f32, from.z as f32),
            Vector::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        self.bodies.iter().enumerate().find_map(|(k, b)| {
            let part = self.part(b.group);
            if skip(part) {
                return None;
            }
            b.shape
                .cast_ray(&s.body_poses[k], &ray, len as f32, true)
                .map(|_| part)
        })
    }

    /// Buffers for queries against this world.
    pub fn scratch(&self) -> CollisionScratch {
        CollisionScratch {
            robot_poses: vec![Isometry3::identity(); self.robot.links().len()],
            object_poses: vec![
                Isometry3::identity();
                self.object.as_ref().map_or(0, |(m, _)| m.links().len())
            ],
            body_poses: vec![Pose::IDENTITY; self.bodies.len()],
            aabbs: vec![Aabb::new_invalid(); self.bodies.len()],
            segments: vec![(Vector::ZERO, Vector::ZERO); self.bodies.len()],
            placed: None,
        }
    }

    fn place(&self, s: &mut CollisionScratch, robot_q: &[f64], object_q: &[f64]) {
        self.robot.link_poses_into(robot_q, &mut s.robot_poses);
        for p in s.robot_poses.iter_mut() {
            *p = self.robot_base * *p;
        }
        if let Some((m, pose)) = &self.object {
            m.link_poses_into(object_q, &mut s.object_poses);
            for p in s.object_poses.iter_mut() {
                *p = pose * *p;
            }
        }
        for k in 0..self.bodies.len() {
            self.place_body(s, k);
        }
        match &mut s.placed {
            Some((id, rq, oq)) if rq.len() == robot_q.len() && oq.len() == object_q.len() => {
                *id = self.placement_id;
                rq.copy_from_slice(robot_q);
                oq.copy_from_slice(object_q);
            }
            _ => s.placed = Some((self.placement_id, robot_q.to_vec(), object_q.to_vec())),
        }
    }

    /// Places the world state (`robot_q`, `object_q`) when only the variables of `moved` may
    /// differ from what `s` holds: only the links and bodies they move are placed again (the
    /// others keep poses computed from the same values). Otherwise places everything.
    fn place_moved(
        &self,
        s: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        moved: Option<&MovedPlacement>,
    ) {
        let same_rest = |placed: &[f64], q: &[f64], vars: &[bool]| {
            placed.len() == q.len()
                && vars.len() == q.len()
                && placed
                    .iter()
                    .zip(q)
                    .zip(vars)
                    .all(|((p, v), &moves)| moves || p.to_bits() == v.to_bits())
        };
        let Some(m) = moved.filter(|m| {
            s.placed.as_ref().is_some_and(|(id, rq, oq)| {
                *id == self.placement_id
                    && same_rest(rq, robot_q, &m.robot_vars)
                    && same_rest(oq, object_q, &m.object_vars)
            })
        }) else {
            self.place(s, robot_q, object_q);
            return;
        };
        // a child's world pose is its parent's times the joint: the parents not moved are
        // where the last placement put them
        for &jid in &m.robot_joints {
            let j = &self.robot.joints()[jid.0];
            let t = j.transform(self.robot.joint_value(j, robot_q));
            s.robot_poses[j.child.0] = s.robot_poses[j.parent.0] * t;
        }
        if let Some((model, _)) = &self.object {
            for &jid in &m.object_joints {
                let j = &model.joints()[jid.0];
                let t = j.transform(model.joint_value(j, object_q));
                s.object_poses[j.child.0] = s.object_poses[j.parent.0] * t;
            }
        }
        for &k in &m.bodies {
            self.place_body(s, k as usize);
        }
        if let Some((_, rq, oq)) = &mut s.placed {
            rq.copy_from_slice(robot_q);
            oq.copy_from_slice(object_q);
        }
    }

    /// Places body `k` on its link's pose in `s`: its pose, AABB and bounding capsule.
    #[inline]
    fn place_body(&self, s: &mut CollisionScratch, k: usize) {
        let b = &self.bodies[k];
        let nr = s.robot_poses.len();
        let link_pose = if b.group < nr {
            to_parry_pose(&s.robot_poses[b.group])
        } else if b.group - nr < s.object_poses.len() {
            to_parry_pose(&s.object_poses[b.group - nr])
        } else {
            Pose::IDENTITY
        };
        let world = link_pose * b.local;
        s.body_poses[k] = world;
        s.aabbs[k] = if b.group == self.n_groups - 1 {
            const FAR: f32 = 1.0e6;
            Aabb::new(Vector::new(-FAR, -FAR, -FAR), Vector::new(FAR, FAR, 0.0))
        } else {
            match b.cylinder {
                Some((half_height, radius)) => cylinder_aabb(&world, half_height, radius),
                None => b.shape.compute_aabb(&world),
            }
        };
        s.segments[k] = (world * b.bound.a, world * b.bound.b);
    }

    #[inline]
    fn pair_collides(&self, s: &CollisionScratch, i: usize, j: usize) -> bool {
        if !s.aabbs[i].intersects(&s.aabbs[j]) {
            return false;
        }
        let (bi, bj) = (&self.bodies[i].bound, &self.bodies[j].bound);
        let reach = bi.radius + bj.radius;
        if reach.is_finite() {
            let (p1, q1) = s.segments[i];
            let (p2, q2) = s.segments[j];
            if segment_distance_squared(p1, q1, p2, q2) > reach * reach {
                return false;
            }
        }
        let pos12 = s.body_poses[i].inv_mul(&s.body_poses[j]);
        DefaultQueryDispatcher
            .intersection_test(&pos12, &*self.bodies[i].shape.0, &*self.bodies[j].shape.0)
            .map(|r| r.intersecting)
            // Every primitive pair is supported; count an unsupported one as a contact so that
            // a gap in the checker can only make the planner more careful.
            .unwrap_or(true)
    }

    fn check_lengths(&self, robot_q: &[f64], object_q: &[f64]) -> Result<(), ModelError> {
        if robot_q.len() != self.robot.dof() {
            return Err(ModelError::WrongLength {
                expected: self.robot.dof(),
                got: robot_q.len(),
            });
        }
        let no = self.object.as_ref().map_or(0, |(m, _)| m.dof());
        if object_q.len() != no {
            return Err(ModelError::WrongLength {
                expected: no,
                got: object_q.len(),
            });
        }
        Ok(())
    }

    /// The first colliding pair of the world state (`robot_q`, `object_q`), or `None` when it is
    /// collision-free. Allocation-free given a scratch from [`scratch`](Self::scratch).
    pub fn first_collision(
        &self,
        scratch: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
    ) -> Result<Option<(Part, Part)>, ModelError> {
        self.check_lengths(robot_q, object_q)?;
        self.place(scratch, robot_q, object_q);
        Ok(self.first_hit(scratch, &self.pairs, allow))
    }

    /// The pairs to check when only `moving` parts move: every checked pair with at least one
    /// of them.
    pub fn moving_parts(&self, moving: &[Part]) -> MovingParts {
        let groups: Vec<usize> = moving.iter().map(|&p| self.group(p)).collect();
        let pairs = self
            .pairs
            .iter()
            .copied()
            .filter(|&(i, j)| {
                groups.contains(&self.bodies[i as usize].group)
                    || groups.contains(&self.bodies[j as usize].group)
            })
            .collect();
        MovingParts {
            pairs,
            generation: self.generation,
            gains: Vec::new(),
            placement: None,
        }
    }

    /// The pairs whose relative pose can change when only the given variables move (indices
    /// into the robot's and the object's joint vectors): parts joined through joints driven by
    /// other variables (fixed joints, a gripper held open, the torso), and the two roots and
    /// the floor, move as one body, and a pair inside one body keeps its distance. Used with
    /// [`clearance`](Self::clearance) along a motion whose ends were checked in full.
    pub fn motion_pairs(&self, robot_vars: &[usize], object_vars: &[usize]) -> MovingParts {
        let mut cluster: Vec<usize> = (0..self.n_groups).collect();
        fn find(c: &mut [usize], mut x: usize) -> usize {
            while c[x] != x {
                c[x] = c[c[x]];
                x = c[x];
            }
            x
        }
        fn union(c: &mut [usize], a: usize, b: usize) {
            let (ra, rb) = (find(c, a), find(c, b));
            if ra != rb {
                c[ra] = rb;
            }
        }
        let nr = self.robot.links().len();
        let merge = |model: &RobotModel, offset: usize, moving: &[usize], c: &mut [usize]| {
            for j in model.joints() {
                let var = match (j.variable, j.mimic) {
                    (Some(v), _) => Some(v),
                    (None, Some(m)) => model.joints()[m.leader.0].variable,
                    _ => None,
                };
                if !var.is_some_and(|v| moving.contains(&v)) {
                    union(c, offset + j.parent.0, offset + j.child.0);
                }
            }
            union(c, offset + model.root_link().0, self.n_groups - 1);
        };
        merge(&self.robot, 0, robot_vars, &mut cluster);
        if let Some((m, _)) = &self.object {
            merge(m, nr, object_vars, &mut cluster);
        }
        let pairs = self
            .pairs
            .iter()
            .copied()
            .filter(|&(i, j)| {
                let (gi, gj) = (self.bodies[i as usize].group, self.bodies[j as usize].group);
                find(&mut cluster, gi) != find(&mut cluster, gj)
            })
            .collect::<Vec<_>>();
        let rb = crate::motion::MotionBound::new(&self.robot);
        let ob = self
            .object
            .as_ref()
            .map(|(m, _)| crate::motion::MotionBound::new(m));
        let gains = pairs
            .iter()
            .map(|&(i, j)| self.pair_gains(i, j, &rb, ob.as_ref()))
            .collect();
        // What moves: links below a joint driven by a moving variable (a mimic by its leader's).
        let moved = |model: &RobotModel, vars: &[usize]| {
            let mut link_moves = vec![false; model.links().len()];
            let mut joints = Vec::new();
            for &jid in model.joint_order() {
                let j = &model.joints()[jid.0];
                let var = match (j.variable, j.mimic) {
                    (Some(v), _) => Some(v),
                    (None, Some(m)) => model.joints()[m.leader.0].variable,
                    _ => None,
                };
                if link_moves[j.parent.0] || var.is_some_and(|v| vars.contains(&v)) {
                    link_moves[j.child.0] = true;
                    joints.push(jid);
                }
            }
            let var_moves = (0..model.dof()).map(|v| vars.contains(&v)).collect();
            (link_moves, joints, var_moves)
        };
        let (robot_links, robot_joints, robot_vars) = moved(&self.robot, robot_vars);
        let (object_links, object_joints, object_vars) = match &self.object {
            Some((m, _)) => moved(m, object_vars),
            None => (Vec::new(), Vec::new(), Vec::new()),
        };
        let bodies = (0..self.bodies.len())
            .filter(|&k| {
                let g = self.bodies[k].group;
                if g < nr {
                    robot_links[g]
                } else {
                    object_links.get(g - nr).copied().unwrap_or(false)
                }
            })
            .map(|k| k as u16)
            .collect();
        MovingParts {
            pairs,
            generation: self.generation,
            gains,
            placement: Some(MovedPlacement {
                robot_vars,
                object_vars,
                robot_joints,
                object_joints,
                bodies,
            }),
        }
    }

    /// The terms of a pair's approach bound: in the frame of the two links' common ancestor
    /// (the world for parts of different models or the floor), each point moves at most
    /// `sum |dq_j| reach_j` over the joints between that frame and its link, so the two
    /// approach at most the sum of both sides' terms.
    fn pair_gains(
        &self,
        i: u16,
        j: u16,
        rb: &crate::motion::MotionBound,
        ob: Option<&crate::motion::MotionBound>,
    ) -> Vec<(bool, usize, f64)> {
        let (pa, pb) = (
            self.part(self.bodies[i as usize].group),
            self.part(self.bodies[j as usize].group),
        );
        let mut out = Vec::new();
        let mut side = |model: &RobotModel,
                        bound: &crate::motion::MotionBound,
                        object: bool,
                        link: LinkId,
                        top: LinkId| {
            let mut l = link;
            while l != top {
                let Some(jid) = model.links()[l.0].parent_joint else {
                    break;
                };
                let jt = &model.joints()[jid.0];
                let gain = if jt.kind == crate::tree::JointKind::Prismatic {
                    1.0
                } else {
                    bound.reach(jid.0)
                };
                let var = match (jt.variable, jt.mimic) {
                    (Some(v), _) => Some((v, gain)),
                    (None, Some(m)) => model.joints()[m.leader.0]
                        .variable
                        .map(|v| (v, gain * m.multiplier.abs())),
                    _ => None,
                };
                if let Some((v, g)) = var {
                    out.push((object, v, g));
                }
                l = jt.parent;
            }
        };
        match (pa, pb) {
            (Part::Robot(a), Part::Robot(b)) => {
                let c = crate::motion::common_ancestor(&self.robot, a, b);
                side(&self.robot, rb, false, a, c);
                side(&self.robot, rb, false, b, c);
            }
            (Part::Object(a), Part::Object(b)) => {
                if let (Some((m, _)), Some(ob)) = (&self.object, ob) {
                    let c = crate::motion::common_ancestor(m, a, b);
                    side(m, ob, true, a, c);
                    side(m, ob, true, b, c);
                }
            }
            _ => {
                for p in [pa, pb] {
                    match p {
                        Part::Robot(a) => side(&self.robot, rb, false, a, self.robot.root_link()),
                        Part::Object(a) => {
                            if let (Some((m, _)), Some(ob)) = (&self.object, ob) {
                                side(m, ob, true, a, m.root_link());
                            }
                        }
                        Part::Floor => {}
                    }
                }
            }
        }
        out
    }

    /// The approach bound of every pair of `moving` over a straight segment whose variables
    /// change by `dq_robot` and `dq_object` (whole-model vectors of differences).
    pub fn pair_speeds(
        &self,
        moving: &MovingParts,
        dq_robot: &[f64],
        dq_object: &[f64],
    ) -> PairSpeeds {
        let speeds: Vec<f64> = moving
            .gains
            .iter()
            .map(|terms| {
                terms
                    .iter()
                    .map(|&(object, v, g)| {
                        let d = if object {
                            dq_object.get(v)
                        } else {
                            dq_robot.get(v)
                        };
                        g * d.copied().unwrap_or(f64::INFINITY).abs()
                    })
                    .sum()
            })
            .collect();
        PairSpeeds {
            known: vec![(f64::NEG_INFINITY, 0.0); speeds.len()],
            speeds,
        }
    }

    /// One step of conservative advancement at the world state (`robot_q`, `object_q`), which
    /// lies at parameter `at` of a segment whose pairs approach at most `speeds` (from
    /// [`pair_speeds`](Self::pair_speeds) for `moving`, for this segment): the largest fraction
    /// `t <= max_t` of the segment over which every pair of `moving` that `allow` does not
    /// excuse keeps a distance of at least `margin`. Pairs that do not approach are skipped, and
    /// so is a pair whose distance, measured (or bounded by its bounding volumes) at an earlier
    /// state of the segment, is still provably enough: what `speeds` records of it minus how
    /// far the motion since could have closed it. A pair `allow` gives a floor
    /// ([`Allowances::allow_down_to`]) keeps that floor instead, where it is below `margin`.
    /// The world is placed only when some pair needs a query. A `moving` without approach
    /// terms, or made before the allowed pairs last changed, is an error of the caller and
    /// gives `t: None`.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &self,
        scratch: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
        moving: &MovingParts,
        speeds: &mut PairSpeeds,
        at: f64,
        margin: f64,
        max_t: f64,
    ) -> Result<Advance, ModelError> {
        self.check_lengths(robot_q, object_q)?;
        if moving.generation != self.generation
            || speeds.speeds.len() != moving.pairs.len()
            || speeds.known.len() != moving.pairs.len()
        {
            return Ok(Advance {
                t: None,
                limit: None,
            });
        }
        let mut placed = false;
        let mut t = max_t;
        let mut limit = None;
        for (k, &(i, j)) in moving.pairs.iter().enumerate() {
            let speed = speeds.speeds[k];
            if speed <= 0.0 {
                continue;
            }
            let margin = if allow.has_floors() {
                let (a, b) = (
                    self.part(self.bodies[i as usize].group),
                    self.part(self.bodies[j as usize].group),
                );
                allow.floor(a, b).map_or(margin, |f| f.min(margin))
            } else {
                margin
            };
            let need = margin + speed * t;
            let (bound, bound_at) = speeds.known[k];
            if bound - speed * (at - bound_at).abs() >= need {
                continue;
            }
            if !placed {
                self.place_moved(scratch, robot_q, object_q, moving.placement.as_ref());
                placed = true;
            }
            let limit_f32 = (need + DISTANCE_SLACK) as f32;
            let d = match self.pair_distance(scratch, i as usize, j as usize, limit_f32) {
                PairDistance::AtLeast(lb) => {
                    // never below `need`, which the query proved (f32 rounding of the limit
                    // is far inside the slack)
                    speeds.known[k] = ((lb as f64 - DISTANCE_SLACK).max(need), at);
                    continue;
                }
                PairDistance::Exact(d) => d as f64 - DISTANCE_SLACK,
            };
            speeds.known[k] = (d, at);
            if d >= need {
                continue;
            }
            let (a, b) = (
                self.part(self.bodies[i as usize].group),
                self.part(self.bodies[j as usize].group),
            );
            if !allow.is_empty() && allow.allows(a, b) {
                continue;
            }
            limit = Some((a, b, d.max(0.0)));
            if d <= margin {
                return Ok(Advance { t: None, limit });
            }
            t = (d - margin) / speed;
        }
        Ok(Advance { t: Some(t), limit })
    }

    /// Like [`first_collision`](Self::first_collision), but checks only the pairs that
    /// involve a moving part. The caller vouches that the other parts, as placed in this
    /// state, are free of each other (they are where a full check found them free). A
    /// `moving` made before the allowed pairs last changed is ignored: the query then checks
    /// every pair.
    pub fn first_collision_moving(
        &self,
        scratch: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
        moving: &MovingParts,
    ) -> Result<Option<(Part, Part)>, ModelError> {
        if moving.generation != self.generation {
            return self.first_collision(scratch, robot_q, object_q, allow);
        }
        self.check_lengths(robot_q, object_q)?;
        self.place_moved(scratch, robot_q, object_q, moving.placement.as_ref());
        Ok(self.first_hit(scratch, &moving.pairs, allow))
    }

    fn first_hit(
        &self,
        scratch: &CollisionScratch,
        pairs: &[(u16, u16)],
        allow: &Allowances,
    ) -> Option<(Part, Part)> {
        for &(i, j) in pairs {
            let (i, j) = (i as usize, j as usize);
            if self.pair_collides(scratch, i, j) {
                let (a, b) = (
                    self.part(self.bodies[i].group),
                    self.part(self.bodies[j].group),
                );
                if allow.is_empty() || !allow.allows(a, b) {
                    return Some((a, b));
                }
            }
        }
        None
    }

    /// Whether the world state collides.
    pub fn in_collision(
        &self,
        scratch: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
    ) -> Result<bool, ModelError> {
        Ok(self
            .first_collision(scratch, robot_q, object_q, allow)?
            .is_some())
    }

    /// Every colliding pair of parts (each pair once), for reports.
    pub fn contacts(
        &self,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
    ) -> Result<Vec<(Part, Part)>, ModelError> {
        self.check_lengths(robot_q, object_q)?;
        let mut s = self.scratch();
        self.place(&mut s, robot_q, object_q);
        let mut out: Vec<(Part, Part)> = Vec::new();
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            if self.pair_collides(&s, i, j) {
                let (a, b) = (
                    self.part(self.bodies[i].group),
                    self.part(self.bodies[j].group),
                );
                if !allow.allows(a, b) && !out.contains(&(a, b)) {
                    out.push((a, b));
                }
            }
        }
        Ok(out)
    }

    /// Every pair of parts closer than `distance` (m; touching included), each pair once with
    /// its distance (the smallest over the pair's shapes, less [`DISTANCE_SLACK`], at least
    /// 0): what a motion out of a contact must be let near until it has left.
    pub fn pairs_within(
        &self,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
        distance: f64,
    ) -> Result<Vec<(Part, Part, f64)>, ModelError> {
        self.check_lengths(robot_q, object_q)?;
        let mut s = self.scratch();
        self.place(&mut s, robot_q, object_q);
        let mut out: Vec<(Part, Part, f64)> = Vec::new();
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            // the search may stop once the pair is proven `distance` plus the slack apart, no
            // sooner: a pair between the two is within `distance` once the slack is taken off
            // (as [`Self::clearance`] reports it), and was missed when the search stopped at
            // `distance` itself (a knocked start 2.5 mm from the seat that the validator's
            // clearance refused and its escape pairs did not list)
            let limit = (distance + DISTANCE_SLACK) as f32;
            let d = match self.pair_distance(&s, i, j, limit) {
                PairDistance::Exact(d) => (f64::from(d) - DISTANCE_SLACK).max(0.0),
                PairDistance::AtLeast(_) => continue,
            };
            if d >= distance {
                continue;
            }
            let (a, b) = (
                self.part(self.bodies[i].group),
                self.part(self.bodies[j].group),
            );
            if allow.allows(a, b) {
                continue;
            }
            match out.iter_mut().find(|(x, y, _)| (*x, *y) == (a, b)) {
                Some(e) => e.2 = e.2.min(d),
                None => out.push((a, b, d)),
            }
        }
        Ok(out)
    }

    /// Finds the pairs that need no checking: those that provably cannot touch (fixed to each
    /// other, or apart over the joint limits; a link that provably stays above the floor) and
    /// those in contact in every one of `samples` random world states (robot and object joints
    /// uniform within limits, continuous joints over one turn; deterministic for `seed`), which
    /// are reported as [`AllowReason::Always`]. Pairs between robot and object are left
    /// checked. Pairs already allowed keep their reason.
    pub fn compute_allowed_collisions(&mut self, samples: usize, seed: u64) -> AcmSummary {
        let nr = self.robot.links().len();
        let floor_group = self.n_groups - 1;
        let groups: Vec<usize> = {
            let mut g: Vec<usize> = self.bodies.iter().map(|b| b.group).collect();
            g.sort_unstable();
            g.dedup();
            g
        };
        // Provable categories, per pair of parts with shapes.
        for (x, &ga) in groups.iter().enumerate() {
            for &gb in &groups[x + 1..] {
                if self.acm[ga * self.n_groups + gb].is_some() {
                    continue;
                }
                let reason = match (self.part(ga), self.part(gb)) {
                    (Part::Robot(a), Part::Robot(b)) => self.provable(&self.robot, a, b),
                    (Part::Object(a), Part::Object(b)) => self
                        .object
                        .as_ref()
                        .and_then(|(m, _)| self.provable(m, a, b)),
                    (Part::Robot(a), Part::Floor) | (Part::Floor, Part::Robot(a)) => {
                        if self.robot.rigid_root(a) == self.robot.root_link() {
                            // fixed to the floor: apart now is apart for ever
                            (!self.fixed_pair_touches(ga, gb)).then_some(AllowReason::Rigid)
                        } else {
                            crate::motion::provably_above_floor(&self.robot, a, &self.robot_base)
                                .then_some(AllowReason::Apart)
                        }
                    }
                    (Part::Object(a), Part::Floor) | (Part::Floor, Part::Object(a)) => {
                        self.object.as_ref().and_then(|(m, pose)| {
                            if m.rigid_root(a) == m.root_link() {
                                (!self.fixed_pair_touches(ga, gb)).then_some(AllowReason::Rigid)
                            } else {
                                crate::motion::provably_above_floor(m, a, pose)
                                    .then_some(AllowReason::Apart)
                            }
                        })
                    }
                    _ => None,
                };
                if reason.is_some() {
                    self.set_allowed(ga, gb, reason);
                }
            }
        }
        self.rebuild_pairs();
        // Always in contact: count contacts over the pairs left (robot-object pairs excluded).
        let robot_object = |a: usize, b: usize| {
            let (a, b) = (a.min(b), a.max(b));
            a < nr && b >= nr && b != floor_group
        };
        let candidates: Vec<(usize, usize)> = self
            .pairs
            .iter()
            .map(|&(i, j)| (i as usize, j as usize))
            .filter(|&(i, j)| !robot_object(self.bodies[i].group, self.bodies[j].group))
            .collect();
        // One counter per distinct group pair among the candidates (not a dense n x n table:
        // a URDF of thousands of links would need gigabytes for it).
        let mut pair_slot: HashMap<(usize, usize), usize> = HashMap::new();
        let slots: Vec<usize> = candidates
            .iter()
            .map(|&(i, j)| {
                let (gi, gj) = (self.bodies[i].group, self.bodies[j].group);
                let next = pair_slot.len();
                *pair_slot.entry((gi.min(gj), gi.max(gj))).or_insert(next)
            })
            .collect();
        let mut hits = vec![0usize; pair_slot.len()];
        let mut seen = vec![false; pair_slot.len()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut s = self.scratch();
        for _ in 0..samples {
            let rq = self.robot.random_configuration(&mut rng);
            let oq = self
                .object
                .as_ref()
                .map_or_else(Vec::new, |(m, _)| m.random_configuration(&mut rng));
            self.place(&mut s, &rq, &oq);
            seen.iter_mut().for_each(|v| *v = false);
            for (&(i, j), &slot) in candidates.iter().zip(&slots) {
                if !seen[slot] && self.pair_collides(&s, i, j) {
                    seen[slot] = true;
                    hits[slot] += 1;
                }
            }
        }
        if samples > 0 {
            for (&(a, b), &slot) in &pair_slot {
                if hits[slot] == samples {
                    self.set_allowed(a, b, Some(AllowReason::Always));
                }
            }
        }
        self.rebuild_pairs();
        let mut summary = AcmSummary {
            samples,
            checked: self.pairs.len(),
            ..AcmSummary::default()
        };
        for (x, &a) in groups.iter().enumerate() {
            for &b in &groups[x + 1..] {
                match self.acm[a * self.n_groups + b] {
                    Some(AllowReason::Adjacent) => summary.adjacent += 1,
                    Some(AllowReason::Rigid) => summary.rigid += 1,
                    Some(AllowReason::Apart) => summary.apart += 1,
                    Some(AllowReason::Always) => summary.always += 1,
                    Some(AllowReason::User) => {}
                    None => summary.checked_parts += 1,
                }
            }
        }
        summary
    }

    /// Whether two groups whose relative pose never changes (a root-fixed link and the floor)
    /// touch, placed at any configuration (the zero one).
    fn fixed_pair_touches(&self, ga: usize, gb: usize) -> bool {
        let mut s = self.scratch();
        let rq = self.robot.zero_configuration();
        let oq = self
            .object
            .as_ref()
            .map_or_else(Vec::new, |(m, _)| m.zero_configuration());
        self.place(&mut s, &rq, &oq);
        (0..self.bodies.len()).any(|i| {
            (0..self.bodies.len()).any(|j| {
                self.bodies[i].group == ga
                    && self.bodies[j].group == gb
                    && self.pair_collides(&s, i, j)
            })
        })
    }

    /// Why two links of one model need no checking, if they provably cannot touch.
    fn provable(&self, model: &RobotModel, a: LinkId, b: LinkId) -> Option<AllowReason> {
        if model.rigid_root(a) == model.rigid_root(b) {
            Some(AllowReason::Rigid)
        } else if crate::motion::provably_apart(model, a, b) {
            Some(AllowReason::Apart)
        } else {
            None
        }
    }

    /// The clearance of the world state (`robot_q`, `object_q`): the smallest distance between
    /// two checked parts that `allow` does not excuse, capped at `cap` metres (pairs further
    /// apart than `cap` are not measured exactly), and reduced by [`DISTANCE_SLACK`]. With
    /// `moving`, only the pairs with a moving part (see
    /// [`first_collision_moving`](Self::first_collision_moving)).
    pub fn clearance(
        &self,
        scratch: &mut CollisionScratch,
        robot_q: &[f64],
        object_q: &[f64],
        allow: &Allowances,
        moving: Option<&MovingParts>,
        cap: f64,
    ) -> Result<Clearance, ModelError> {
        self.check_lengths(robot_q, object_q)?;
        self.place(scratch, robot_q, object_q);
        let pairs = match moving {
            Some(m) if m.generation == self.generation => &m.pairs,
            _ => &self.pairs,
        };
        let mut best = Clearance {
            distance: cap,
            pair: None,
        };
        for &(i, j) in pairs {
            let (i, j) = (i as usize, j as usize);
            let limit = (best.distance + DISTANCE_SLACK) as f32;
            let PairDistance::Exact(d) = self.pair_distance(scratch, i, j, limit) else {
                continue;
            };
            let d = (d as f64 - DISTANCE_SLACK).max(0.0);
            if d < best.distance {
                let (a, b) = (
                    self.part(self.bodies[i].group),
                    self.part(self.bodies[j].group),
                );
                if !allow.is_empty() && allow.allows(a, b) {
                    continue;
                }
                best = Clearance {
                    distance: d,
                    pair: Some((a, b)),
                };
                if d <= 0.0 {
                    break;
                }
            }
        }
        Ok(best)
    }

    /// The distance between two placed bodies, or a lower bound on it when the bounding
    /// volumes prove it at least `limit`.
    #[inline]
    fn pair_distance(&self, s: &CollisionScratch, i: usize, j: usize, limit: f32) -> PairDistance {
        let (ai, aj) = (&s.aabbs[i], &s.aabbs[j]);
        // the gap between the boxes bounds the gap between the shapes
        let boxes = (ai.mins - aj.maxs)
            .max(aj.mins - ai.maxs)
            .max(Vector::ZERO)
            .length();
        if !ai.loosened(limit).intersects(aj) {
            return PairDistance::AtLeast(boxes.max(limit));
        }
        let (bi, bj) = (&self.bodies[i].bound, &self.bodies[j].bound);
        let reach = bi.radius + bj.radius + limit;
        let mut capsules = 0.0f32;
        if reach.is_finite() {
            let (p1, q1) = s.segments[i];
            let (p2, q2) = s.segments[j];
            let d2 = segment_distance_squared(p1, q1, p2, q2);
            if d2 >= reach * reach {
                return PairDistance::AtLeast((d2.sqrt() - bi.radius - bj.radius).max(limit));
            }
            capsules = d2.sqrt() - bi.radius - bj.radius;
        }
        let pos12 = s.body_poses[i].inv_mul(&s.body_poses[j]);
        let searched = certified_distance(
            &pos12,
            &*self.bodies[i].shape.0,
            &*self.bodies[j].shape.0,
            limit,
        );
        // each of the three is a proof; the largest is kept, so that the answer does not
        // depend on the limit (the bounding volumes can prove more than a search that
        // converged to within its tolerance: with the limit above them the search ran and its
        // bound was returned, below them theirs, and `pairs_within` and `clearance`, which ask
        // with different limits, disagreed about a pair 30 mm apart)
        PairDistance::Exact(searched.max(boxes).max(capsules))
    }

    /// Every allowed pair with its reason, for reports (like an SRDF's disable_collisions).
    pub fn allowed_pairs(&self) -> Vec<(Part, Part, AllowReason)> {
        let mut out = Vec::new();
        for a in 0..self.n_groups {
            for b in (a + 1)..self.n_groups {
                if let Some(r) = self.acm[a * self.n_groups + b] {
                    out.push((self.part(a), self.part(b), r));
                }
            }
        }
        out
    }

    /// Whether the floor is part of the world.
    pub fn has_floor(&self) -> bool {
        self.floor
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn asset(name: &str) -> String {
        format!("{}/../assets/{name}", env!("CARGO_MANIFEST_DIR"))
    }

    /// The broad phase (AABBs, closed-form cylinder AABBs, bounding capsules) may only skip
    /// pairs that the exact narrow phase would clear: compare with parry on every pair.
    #[test]
    fn broad_phase_never_drops_a_contact() {
        let robot = RobotModel::from_urdf_file(asset("pr2.urdf")).unwrap();
        let chair = RobotModel::from_urdf_file(asset("folding_chair.urdf")).unwrap();
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.7, 0.0, 0.0),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
        );
        let world = CollisionWorld::new(
            robot.clone(),
            Isometry3::identity(),
            Some((chair.clone(), pose)),
            true,
        )
        .unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut s = world.scratch();
        let (mut pairs_touching, mut culled, mut disagreements) = (0usize, 0usize, 0usize);
        for _ in 0..400 {
            let rq = robot.random_configuration(&mut rng);
            let oq = chair.random_configuration(&mut rng);
            world.place(&mut s, &rq, &oq);
            for &(i, j) in &world.pairs {
                let (i, j) = (i as usize, j as usize);
                let exact = DefaultQueryDispatcher
                    .intersection_test(
                        &s.body_poses[i].inv_mul(&s.body_poses[j]),
                        &*world.bodies[i].shape.0,
                        &*world.bodies[j].shape.0,
                    )
                    .map(|r| r.intersecting)
                    .unwrap_or(true);
                let fast = world.pair_collides(&s, i, j);
                if fast != exact {
                    // The broad phase may only disagree by clearing a pair that parry's GJK
                    // reports as touching within its tolerance: the exact contact query must
                    // then find no real penetration.
                    assert!(
                        !fast,
                        "the broad phase reported a contact the narrow phase did not"
                    );
                    let c = parry3d::query::contact(
                        &s.body_poses[i],
                        &*world.bodies[i].shape.0,
                        &s.body_poses[j],
                        &*world.bodies[j].shape.0,
                        0.0,
                    )
                    .ok()
                    .flatten();
                    let depth = c.map_or(0.0, |c| -c.dist);
                    assert!(
                        depth < 2e-3,
                        "pair {} ~ {} penetrates {depth} m but was cleared ({:?} / {:?})",
                        world.part_name(world.part(world.bodies[i].group)),
                        world.part_name(world.part(world.bodies[j].group)),
                        world.bodies[i].shape.shape_type(),
                        world.bodies[j].shape.shape_type(),
                    );
                    disagreements += 1;
                }
                pairs_touching += exact as usize;
                culled += (!fast) as usize;
            }
            // The closed-form cylinder AABB equals parry's own.
            for (k, b) in world
                .bodies
                .iter()
                .enumerate()
                .filter(|(_, b)| b.cylinder.is_some())
            {
                let theirs = b.shape.compute_aabb(&s.body_poses[k]);
                let ours = s.aabbs[k];
                assert!(
                    (ours.mins - theirs.mins).abs().max_element() < 1e-4
                        && (ours.maxs - theirs.maxs).abs().max_element() < 1e-4,
                    "body {k}: {ours:?} vs {theirs:?}"
                );
            }
        }
        assert!(pairs_touching > 0 && culled > 0);
        assert!(
            disagreements * 100 <= pairs_touching,
            "{disagreements} grazing disagreements in {pairs_touching} contacts"
        );
    }

    fn pr2_with_chair() -> (RobotModel, RobotModel, CollisionWorld) {
        let robot = RobotModel::from_urdf_file(asset("pr2.urdf")).unwrap();
        let chair = RobotModel::from_urdf_file(asset("folding_chair.urdf")).unwrap();
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.8, 0.0, 0.0),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
        );
        let mut world = CollisionWorld::new(
            robot.clone(),
            Isometry3::identity(),
            Some((chair.clone(), pose)),
            true,
        )
        .unwrap();
        world.compute_allowed_collisions(0, 1);
        (robot, chair, world)
    }

    /// The checker's distance is never more than the true distance by more than
    /// [`DISTANCE_SLACK`]: for every robot-chair pair of shapes within 5 cm in random states, it
    /// is compared with the distance between two points of the shapes found by alternating
    /// projections (from each point the nearest of the other shape, parry's point projection,
    /// not GJK), which is at least the true distance. Parry's GJK distance was up to 10 mm more
    /// than that (`certified_distance`).
    #[test]
    fn the_distance_is_never_more_than_two_points_of_the_shapes_are_apart() {
        let (robot, chair, world) = pr2_with_chair();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut s = world.scratch();
        let nr = robot.links().len();
        let (mut pairs, mut worst, mut slack_sum) = (0usize, f64::NEG_INFINITY, 0.0f64);
        for _ in 0..3000 {
            let rq = robot.random_configuration(&mut rng);
            let oq = chair.random_configuration(&mut rng);
            world.place(&mut s, &rq, &oq);
            for &(i, j) in &world.pairs {
                let (i, j) = (i as usize, j as usize);
                let (bi, bj) = (&world.bodies[i], &world.bodies[j]);
                // robot against chair (the floor is a half-space, exact already)
                if !(bi.group < nr && bj.group >= nr && bj.group + 1 < world.n_groups) {
                    continue;
                }
                let PairDistance::Exact(d) = world.pair_distance(&s, i, j, 0.05) else {
                    continue;
                };
                if !(d > 0.0 && d < 0.05) {
                    continue;
                }
                let (pi, pj) = (&s.body_poses[i], &s.body_poses[j]);
                let (mut x, mut y) = (pi.translation, pj.translation);
                for _ in 0..300 {
                    y = bj.shape.0.project_point(pj, x, true).point;
                    x = bi.shape.0.project_point(pi, y, true).point;
                }
                let apart = f64::from((y - x).length());
                pairs += 1;
                worst = worst.max(f64::from(d) - apart);
                slack_sum += apart - f64::from(d);
            }
        }
        eprintln!(
            "{pairs} pairs within 5 cm: the distance at most {:.1} um more than two points are \
             apart; on average {:.1} um less",
            worst * 1e6,
            slack_sum / pairs as f64 * 1e6
        );
        assert!(pairs > 1000, "{pairs} pairs within 5 cm");
        assert!(
            worst <= DISTANCE_SLACK,
            "the distance is {worst} m too large"
        );
    }

    /// `pairs_within` and `clearance` agree: over random states, the closest pair a clearance
    /// query reports at distance `d` is among the pairs within `d + 1 um`, and no pair is
    /// within the clearance itself. (A pair between `d` and `d` plus the slack was missed when
    /// `pairs_within` let the distance search stop at `d`.)
    #[test]
    fn the_pairs_within_a_distance_are_the_pairs_the_clearance_sees() {
        let (robot, chair, world) = pr2_with_chair();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let mut s = world.scratch();
        // robot against chair only: random states put the robot's own links through each other
        let mut none = Allowances::none();
        let (nr, nc) = (robot.links().len(), chair.links().len());
        for a in 0..nr {
            none.allow(Part::Robot(LinkId(a)), Part::Floor);
            for b in a + 1..nr {
                none.allow(Part::Robot(LinkId(a)), Part::Robot(LinkId(b)));
            }
        }
        for a in 0..nc {
            none.allow(Part::Object(LinkId(a)), Part::Floor);
            for b in a + 1..nc {
                none.allow(Part::Object(LinkId(a)), Part::Object(LinkId(b)));
            }
        }
        let mut checked = 0;
        for _ in 0..400 {
            let rq = robot.random_configuration(&mut rng);
            let oq = chair.random_configuration(&mut rng);
            let c = world.clearance(&mut s, &rq, &oq, &none, None, 0.2).unwrap();
            let Some(pair) = c.pair else { continue };
            if c.distance <= 0.0 {
                continue;
            }
            checked += 1;
            let within = world
                .pairs_within(&rq, &oq, &none, c.distance + 1e-6)
                .unwrap();
            assert!(
                within
                    .iter()
                    .any(|&(a, b, d)| (a, b) == pair && d <= c.distance + 1e-6),
                "clearance {} m by {pair:?}, pairs within: {within:?}",
                c.distance
            );
            let below = world
                .pairs_within(&rq, &oq, &none, c.distance * 0.999)
                .unwrap();
            assert!(
                below.is_empty(),
                "{below:?} below the clearance {}",
                c.distance
            );
        }
        assert!(checked > 100, "{checked} states with a pair within 20 cm");
    }

    /// A segment through the robot's base is blocked by a robot link; one above the robot, or
    /// one whose blocking part is skipped, is not; the floor and the chair block too.
    #[test]
    fn a_segment_is_blocked_by_the_first_part_it_passes_through() {
        let (robot, _chair, world) = pr2_with_chair();
        let mut s = world.scratch();
        let q = vec![0.0; robot.dof()];
        let p = |x: f64, y: f64, z: f64| nalgebra::Point3::new(x, y, z);
        let none = |_: Part| false;
        let mut blocked = |from, to, skip: &dyn Fn(Part) -> bool| {
            world.segment_blocked(&mut s, &q, &[0.0], &from, &to, skip)
        };
        // through the base (the PR2's base is about 0.65 m square, 0.2 m up)
        let short = blocked(p(-1.0, 0.0, 0.15), p(-0.5, 0.0, 0.15), &none);
        assert_eq!(short, None, "behind the robot, short of it");
        let hit = blocked(p(-1.0, 0.0, 0.15), p(0.0, 0.0, 0.15), &none)
            .expect("the base blocks a segment into it");
        assert!(matches!(hit, Part::Robot(_)), "{}", world.part_name(hit));
        // skipping every robot link, the same segment is free
        let robot_links = |part: Part| matches!(part, Part::Robot(_));
        let skipped = blocked(p(-1.0, 0.0, 0.15), p(0.0, 0.0, 0.15), &robot_links);
        assert_eq!(skipped, None);
        // above everything
        assert_eq!(blocked(p(-1.0, 0.0, 3.0), p(1.0, 0.0, 3.0), &none), None);
        // down through the floor, and into the chair's back in front of the robot
        let floor = blocked(p(2.0, 2.0, 1.0), p(2.0, 2.0, -1.0), &none);
        assert_eq!(floor, Some(Part::Floor));
        let chair = blocked(p(0.8, 0.0, 2.0), p(0.8, 0.0, 0.5), &none)
            .expect("the chair's back top bar is below");
        assert!(
            matches!(chair, Part::Object(_)),
            "{}",
            world.part_name(chair)
        );
        // a degenerate segment is blocked by nothing
        assert_eq!(blocked(p(0.0, 0.0, 0.15), p(0.0, 0.0, 0.15), &none), None);
    }

    /// A scratch that holds a placed state answers from it only for that state: over random
    /// arm postures, a line of sight from the head to the seat gives what a fresh scratch gives
    /// (and is blocked in some postures, free in others).
    #[test]
    fn a_line_of_sight_follows_the_state_it_is_asked_for() {
        let (robot, _chair, world) = pr2_with_chair();
        let (eye, seat) = (
            nalgebra::Point3::new(0.1, 0.0, 1.4),
            nalgebra::Point3::new(0.4, 0.0, 0.45),
        );
        let none = |_: Part| false;
        let mut kept = world.scratch();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut seen, mut hidden) = (0, 0);
        for _ in 0..200 {
            let q = robot.random_configuration(&mut rng);
            let theta = [rng.random_range(0.0..1.5)];
            let reused = world.segment_blocked(&mut kept, &q, &theta, &eye, &seat, &none);
            let again = world.segment_blocked(&mut kept, &q, &theta, &eye, &seat, &none);
            let fresh = world.segment_blocked(&mut world.scratch(), &q, &theta, &eye, &seat, &none);
            assert_eq!(reused, fresh);
            assert_eq!(again, fresh);
            if fresh.is_some() {
                hidden += 1;
            } else {
                seen += 1;
            }
        }
        assert!(seen > 0 && hidden > 0, "seen {seen}, hidden {hidden}");
    }

    /// Re-placing only what a motion moves gives the poses a full placement gives, and a
    /// change of any other variable (or of the object's pose) places everything again.
    #[test]
    fn partial_placement_matches_full_placement() {
        let (robot, chair, mut world) = pr2_with_chair();
        let arm = robot
            .chain("torso_lift_link", "l_gripper_tool_frame")
            .unwrap()
            .variable_indices()
            .to_vec();
        let moving = world.motion_pairs(&arm, &[]);
        let moved = moving.placement.clone().unwrap();
        assert!(!moved.bodies.is_empty() && moved.bodies.len() < world.body_count());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut partial, mut full) = (world.scratch(), world.scratch());
        let compare = |world: &CollisionWorld, a: &CollisionScratch, b: &CollisionScratch| {
            for k in 0..world.body_count() {
                let (pa, pb) = (a.body_poses[k], b.body_poses[k]);
                assert!(
                    (pa.translation - pb.translation).length() < 1e-5,
                    "body {k}"
                );
                for axis in [Vector::X, Vector::Y, Vector::Z] {
                    let turn = (pa.rotation * axis - pb.rotation * axis).length();
                    assert!(turn < 1e-5, "body {k}: axes {turn} apart");
                }
                assert!((a.aabbs[k].mins - b.aabbs[k].mins).abs().max_element() < 1e-5);
                assert!((a.aabbs[k].maxs - b.aabbs[k].maxs).abs().max_element() < 1e-5);
            }
        };
        for round in 0..60 {
            let mut rq = robot.random_configuration(&mut rng);
            let oq = chair.random_configuration(&mut rng);
            world.place(&mut partial, &rq, &oq);
            for &v in &arm {
                rq[v] = robot.random_configuration(&mut rng)[v];
            }
            if round % 3 == 1 {
                // a variable the motion does not move: everything must be placed again
                let torso = robot.variable_index("torso_lift_joint").unwrap();
                rq[torso] += 0.05;
            }
            if round % 5 == 2 {
                let p = world.object().unwrap().1
                    * Isometry3::translation(0.0, 0.1 * round as f64 / 60.0, 0.0);
                world.set_object_pose(p);
            }
            // a static body marked here shows which way the placement went
            let still = (0..world.body_count() as u16)
                .find(|k| !moved.bodies.contains(k))
                .unwrap() as usize;
            let mark = Aabb::new(Vector::splat(7.0), Vector::splat(8.0));
            partial.aabbs[still] = mark;
            world.place_moved(&mut partial, &rq, &oq, Some(&moved));
            let expect_partial = round % 3 != 1 && round % 5 != 2;
            assert_eq!(
                partial.aabbs[still] == mark,
                expect_partial,
                "round {round}"
            );
            world.place(&mut full, &rq, &oq);
            partial.aabbs[still] = full.aabbs[still];
            compare(&world, &partial, &full);
        }
    }

    /// [`pr2_with_chair`], the right arm's variables and the pairs its motion moves.
    fn pr2_right_arm_motion() -> (
        RobotModel,
        RobotModel,
        CollisionWorld,
        Vec<usize>,
        MovingParts,
    ) {
        let (robot, chair, world) = pr2_with_chair();
        let arm = robot
            .chain("torso_lift_link", "r_gripper_tool_frame")
            .unwrap()
            .variable_indices()
            .to_vec();
        let moving = world.motion_pairs(&arm, &[]);
        (robot, chair, world, arm, moving)
    }

    /// Reusing a pair's earlier distance along a segment (minus what the motion since could
    /// close) changes no step of conservative advancement.
    #[test]
    fn advance_with_reuse_takes_the_same_steps() {
        let (robot, chair, world, arm, moving) = pr2_right_arm_motion();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut s = world.scratch();
        let allow = Allowances::none();
        let (mut steps, mut reused_steps) = (0usize, 0usize);
        for _ in 0..40 {
            let a = robot.random_configuration(&mut rng);
            let mut b = a.clone();
            let target = robot.random_configuration(&mut rng);
            for &v in &arm {
                b[v] = a[v] + 0.3 * (target[v] - a[v]);
            }
            let oq = chair.random_configuration(&mut rng);
            let dq: Vec<f64> = a.iter().zip(&b).map(|(x, y)| y - x).collect();
            let mut reused = world.pair_speeds(&moving, &dq, &[0.0]);
            let (mut t, max_t) = (0.0, 0.05);
            let mut q = a.clone();
            while t < 1.0 {
                for (k, v) in q.iter_mut().enumerate() {
                    *v = a[k] + t * dq[k];
                }
                let mut fresh = world.pair_speeds(&moving, &dq, &[0.0]);
                let want = world
                    .advance(
                        &mut s, &q, &oq, &allow, &moving, &mut fresh, t, 0.003, max_t,
                    )
                    .unwrap();
                let got = world
                    .advance(
                        &mut s,
                        &q,
                        &oq,
                        &allow,
                        &moving,
                        &mut reused,
                        t,
                        0.003,
                        max_t,
                    )
                    .unwrap();
                assert_eq!(want.t, got.t, "at t = {t}");
                steps += 1;
                match got.t {
                    Some(dt) if dt > 1e-4 => t += dt,
                    _ => break,
                }
                reused_steps += 1;
            }
        }
        assert!(steps > 40 && reused_steps > 0);
    }

    /// A pair within the margin stops conservative advancement where it is; given a floor
    /// below its distance ([`Allowances::allow_down_to`]) it lets the motion go on, and every
    /// state of the stretch certified then keeps each such pair above its floor and every
    /// other pair above the margin (sampled: this can only show a violation).
    #[test]
    fn a_floor_lets_a_pair_within_the_margin_advance_and_keeps_it_above_the_floor() {
        let (robot, chair, world, arm, moving) = pr2_right_arm_motion();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut s = world.scratch();
        let none = Allowances::none();
        let (margin, room) = (0.02, 0.002);
        let (mut cases, mut advanced, mut samples) = (0, 0, 0);
        for _ in 0..300 {
            // the right arm anywhere, the rest of the robot at zero
            let mut a = robot.zero_configuration();
            let random = robot.random_configuration(&mut rng);
            for &v in &arm {
                a[v] = random[v];
            }
            let oq = chair.random_configuration(&mut rng);
            let target = robot.random_configuration(&mut rng);
            let mut dq = vec![0.0; a.len()];
            for &v in &arm {
                dq[v] = 0.3 * (target[v] - a[v]);
            }
            let at = |t: f64| -> Vec<f64> { a.iter().zip(&dq).map(|(x, d)| x + t * d).collect() };
            // give each pair that stops the motion at the start a floor below its distance
            let mut allow = Allowances::none();
            let first = loop {
                let mut speeds = world.pair_speeds(&moving, &dq, &[0.0]);
                let step = world
                    .advance(
                        &mut s,
                        &a,
                        &oq,
                        &allow,
                        &moving,
                        &mut speeds,
                        0.0,
                        margin,
                        0.05,
                    )
                    .unwrap();
                match (step.t, step.limit) {
                    (None, Some((x, y, d))) if d >= 2.0 * room && allow.floor(x, y).is_none() => {
                        allow.allow_down_to(x, y, d - room);
                    }
                    (t, _) => break t,
                }
            };
            if !allow.has_floors() || first.is_none() {
                continue;
            }
            cases += 1;
            let mut speeds = world.pair_speeds(&moving, &dq, &[0.0]);
            let mut t = 0.0;
            while t < 1.0 {
                let step = world
                    .advance(
                        &mut s,
                        &at(t),
                        &oq,
                        &allow,
                        &moving,
                        &mut speeds,
                        t,
                        margin,
                        0.05,
                    )
                    .unwrap();
                match step.t {
                    Some(dt) if dt > 1e-4 => t = (t + dt).min(1.0),
                    _ => break,
                }
            }
            if t == 0.0 {
                continue;
            }
            advanced += 1;
            let start = world.pairs_within(&a, &oq, &none, margin).unwrap();
            for k in 0..=100 {
                let q = at(t * f64::from(k) / 100.0);
                for (x, y, d) in world.pairs_within(&q, &oq, &none, margin).unwrap() {
                    let floor = allow.floor(x, y).unwrap_or(margin);
                    // a pair within the margin that the motion does not move is as it was
                    let still = start
                        .iter()
                        .any(|p| (p.0, p.1) == (x, y) && (p.2 - d).abs() < 1e-6);
                    assert!(
                        d >= floor - 2.0 * DISTANCE_SLACK || still,
                        "{} / {} at {d} m, below {floor} m",
                        world.part_name(x),
                        world.part_name(y)
                    );
                    samples += 1;
                }
            }
        }
        eprintln!("{cases} blocked starts, {advanced} advanced, {samples} samples");
        assert!(
            cases >= 5 && advanced >= 3,
            "{cases} blocked starts, {advanced} advanced"
        );
        assert!(samples > 0);
    }

    #[test]
    fn segment_distance_matches_simple_cases() {
        let v = |x: f32, y: f32, z: f32| Vector::new(x, y, z);
        // Crossing segments one apart in z.
        let d =
            segment_distance_squared(v(-1., 0., 0.), v(1., 0., 0.), v(0., -1., 1.), v(0., 1., 1.));
        assert!((d - 1.0).abs() < 1e-6);
        // Parallel, offset.
        let d =
            segment_distance_squared(v(0., 0., 0.), v(1., 0., 0.), v(0., 2., 0.), v(1., 2., 0.));
        assert!((d - 4.0).abs() < 1e-6);
        // End to end along a line.
        let d =
            segment_distance_squared(v(0., 0., 0.), v(1., 0., 0.), v(3., 0., 0.), v(4., 0., 0.));
        assert!((d - 4.0).abs() < 1e-6);
        // Points.
        let d =
            segment_distance_squared(v(0., 0., 0.), v(0., 0., 0.), v(0., 3., 4.), v(0., 3., 4.));
        assert!((d - 25.0).abs() < 1e-5);
    }
}
