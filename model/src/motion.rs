//! Conservative bounds on how far the links of a kinematic tree move, used to certify the
//! motion *between* two checked states (the bound OMPL's discrete motion validator leaves to
//! its user) and to prove that a pair of links can never meet (the allowed-collision matrix).
//!
//! Where it sits: `model::collision` reads the reach bounds to skip pairs that cannot touch
//! within the joint limits; the planner and its validator read [`MotionBound`] to step along
//! joint-space segments so that no point of any link travels further than the clearance
//! allows.
//!
//! Both bounds come from one recursion over the tree, from the leaves up: the *reach* of a
//! joint is the radius of a ball about the joint's origin that contains every collision shape
//! of every link below it, in every configuration within the joint limits. A point at distance
//! `r` from a revolute axis moves at `r |dq|`, and its distance from the axis is at most its
//! distance from the joint's origin, so over a straight joint-space segment the point moves at
//! most `sum_j |dq_j| reach_j` (prismatic joints move it `|dq_j|`). Mimic followers count with
//! `|multiplier|` towards their leader's variable.

use nalgebra::{Isometry3, Point3};

use crate::tree::{Geometry, JointKind, LinkId, RobotModel};

/// Radius of a ball about the shape's own origin that contains the shape.
pub fn geometry_radius(g: &Geometry) -> f64 {
    match g {
        Geometry::Box { size } => size.norm() / 2.0,
        Geometry::Cylinder { radius, length } => (radius * radius + length * length / 4.0).sqrt(),
        Geometry::Capsule { radius, length } => radius + length / 2.0,
        Geometry::Sphere { radius } => *radius,
        // A mesh has no shape in this model (it is not collided); it does not add reach.
        Geometry::Mesh { .. } => 0.0,
    }
}

/// A ball: centre and radius, in some link's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// Centre.
    pub center: Point3<f64>,
    /// Radius (m); negative for an empty set (a link without shapes).
    pub radius: f64,
}

impl Ball {
    /// The empty set.
    pub const EMPTY: Ball = Ball {
        center: Point3::new(0.0, 0.0, 0.0),
        radius: -1.0,
    };

    /// Whether the ball holds nothing.
    pub fn is_empty(&self) -> bool {
        self.radius < 0.0
    }

    /// The smallest ball about `center` containing this one.
    fn about(&self, center: &Point3<f64>) -> f64 {
        if self.is_empty() {
            -1.0
        } else {
            (self.center - center).norm() + self.radius
        }
    }

    /// A ball containing both (not the smallest, but never smaller than either).
    fn union(&self, o: &Ball) -> Ball {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        let d = (o.center - self.center).norm();
        if d + o.radius <= self.radius {
            return *self;
        }
        if d + self.radius <= o.radius {
            return *o;
        }
        let radius = (d + self.radius + o.radius) / 2.0;
        let dir = (o.center - self.center) / d;
        Ball {
            center: self.center + dir * (radius - self.radius),
            radius,
        }
    }
}

/// The ball containing a link's own collision shapes, in the link frame.
pub fn link_ball(model: &RobotModel, link: LinkId) -> Ball {
    let mut b = Ball::EMPTY;
    for c in &model.links()[link.0].collisions {
        if matches!(c.geometry, Geometry::Mesh { .. }) {
            continue;
        }
        b = b.union(&Ball {
            center: Point3::from(c.origin.translation.vector),
            radius: geometry_radius(&c.geometry),
        });
    }
    b
}

/// The range of values a joint takes within its leader's limits (continuous: `None`).
fn joint_range(model: &RobotModel, j: usize) -> Option<(f64, f64)> {
    let joint = &model.joints()[j];
    let (v, m, o) = match (joint.variable, joint.mimic) {
        (Some(v), _) => (v, 1.0, 0.0),
        (None, Some(mm)) => (
            model.joints()[mm.leader.0].variable?,
            mm.multiplier,
            mm.offset,
        ),
        (None, None) => return Some((0.0, 0.0)),
    };
    let var = &model.variables()[v];
    if var.continuous || !var.limits.lower.is_finite() || !var.limits.upper.is_finite() {
        return None;
    }
    let (a, b) = (m * var.limits.lower + o, m * var.limits.upper + o);
    Some((a.min(b), a.max(b)))
}

/// A ball, in the joint's parent frame, containing `ball` (given in the joint's child frame)
/// for every value of the joint within its range.
pub fn swept_ball(model: &RobotModel, joint: usize, ball: &Ball) -> Ball {
    if ball.is_empty() {
        return *ball;
    }
    let j = &model.joints()[joint];
    let moved = |value: f64| j.transform(value) * ball.center;
    match j.kind {
        JointKind::Fixed => Ball {
            center: j.origin * ball.center,
            radius: ball.radius,
        },
        JointKind::Prismatic => {
            let (lo, hi) = joint_range(model, joint).unwrap_or((0.0, 0.0));
            let (a, b) = (moved(lo), moved(hi));
            Ball {
                center: nalgebra::center(&a, &b),
                radius: ball.radius + (b - a).norm() / 2.0,
            }
        }
        JointKind::Revolute | JointKind::Continuous => {
            // The centre moves on a circle about the axis; its arc over the range fits in the
            // ball on the chord's midpoint (arcs up to half a turn) or about the circle's
            // centre (longer arcs).
            let axis = j.axis.into_inner();
            let p = ball.center.coords;
            let on_axis = axis * axis.dot(&p);
            let rho = (p - on_axis).norm();
            let span = joint_range(model, joint).map_or(f64::INFINITY, |(lo, hi)| hi - lo);
            if span >= std::f64::consts::PI {
                Ball {
                    center: j.origin * Point3::from(on_axis),
                    radius: ball.radius + rho,
                }
            } else {
                let (lo, hi) = joint_range(model, joint).unwrap_or((0.0, 0.0));
                let (a, b) = (moved(lo), moved(hi));
                Ball {
                    center: nalgebra::center(&a, &b),
                    radius: ball.radius + rho * (span / 2.0).sin(),
                }
            }
        }
    }
}

/// Per-variable bound on how fast any point of any link moves, and the reach of every joint.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionBound {
    /// Per joint: radius of a ball about its origin (in its child frame) containing every
    /// shape below it, over the joint limits.
    reach: Vec<f64>,
    /// Per model variable: metres of travel of any point per unit of the variable.
    per_variable: Vec<f64>,
}

impl MotionBound {
    /// Computes the bounds of `model` from its tree and joint limits.
    pub fn new(model: &RobotModel) -> MotionBound {
        let joints = model.joints();
        let mut reach = vec![0.0f64; joints.len()];
        // Children before parents: the reverse of the tree order.
        for &jid in model.joint_order().iter().rev() {
            let j = &joints[jid.0];
            let child = j.child;
            let mut r = link_ball(model, child).about(&Point3::origin()).max(0.0);
            for (k, c) in joints.iter().enumerate() {
                if c.parent != child {
                    continue;
                }
                // The child joint's origin is fixed in this link's frame; a prismatic child
                // also slides its subtree along its axis.
                let slide = if c.kind == JointKind::Prismatic {
                    joint_range(model, k).map_or(0.0, |(lo, hi)| lo.abs().max(hi.abs()))
                } else {
                    0.0
                };
                r = r.max(c.origin.translation.vector.norm() + slide + reach[k]);
            }
            reach[jid.0] = r;
        }
        let mut per_variable = vec![0.0; model.dof()];
        for (k, j) in joints.iter().enumerate() {
            let gain = if j.kind == JointKind::Prismatic {
                1.0
            } else {
                reach[k]
            };
            match (j.variable, j.mimic) {
                (Some(v), _) => per_variable[v] += gain,
                (None, Some(m)) => {
                    if let Some(v) = joints[m.leader.0].variable {
                        per_variable[v] += gain * m.multiplier.abs();
                    }
                }
                _ => {}
            }
        }
        MotionBound {
            reach,
            per_variable,
        }
    }

    /// Metres of travel of any point of any link per unit change of each variable, in the
    /// model's joint-vector order.
    pub fn per_variable(&self) -> &[f64] {
        &self.per_variable
    }

    /// The reach of a joint (see the module docs).
    pub fn reach(&self, joint: usize) -> f64 {
        self.reach[joint]
    }

    /// Bound on how far any point of any link moves along the straight joint-space segment
    /// from `a` to `b` (whole-model joint vectors).
    pub fn segment(&self, a: &[f64], b: &[f64]) -> f64 {
        self.per_variable
            .iter()
            .zip(a.iter().zip(b))
            .map(|(w, (x, y))| w * (x - y).abs())
            .sum()
    }
}

/// A ball, in the frame of link `ancestor`, that contains every shape of `link` for every
/// configuration within the joint limits; `ancestor` must be an ancestor of `link` (or it).
pub fn ball_in_ancestor(model: &RobotModel, link: LinkId, ancestor: LinkId) -> Ball {
    let mut ball = link_ball(model, link);
    let mut l = link;
    while l != ancestor {
        let Some(j) = model.links()[l.0].parent_joint else {
            break;
        };
        ball = swept_ball(model, j.0, &ball);
        l = model.joints()[j.0].parent;
    }
    ball
}

/// The nearest common ancestor of two links.
pub fn common_ancestor(model: &RobotModel, a: LinkId, b: LinkId) -> LinkId {
    let up = |l: LinkId| {
        model.links()[l.0]
            .parent_joint
            .map(|j| model.joints()[j.0].parent)
    };
    let mut chain_a = vec![a];
    let mut l = a;
    while let Some(p) = up(l) {
        chain_a.push(p);
        l = p;
    }
    let mut l = b;
    loop {
        if chain_a.contains(&l) {
            return l;
        }
        match up(l) {
            Some(p) => l = p,
            None => return model.root_link(),
        }
    }
}

/// Whether the shapes of `a` and `b` provably never meet within the joint limits: their balls,
/// swept about every joint between each link and their common ancestor, are disjoint.
pub fn provably_apart(model: &RobotModel, a: LinkId, b: LinkId) -> bool {
    let c = common_ancestor(model, a, b);
    let (ba, bb) = (ball_in_ancestor(model, a, c), ball_in_ancestor(model, b, c));
    if ba.is_empty() || bb.is_empty() {
        return true;
    }
    (ba.center - bb.center).norm() > ba.radius + bb.radius
}

/// Whether the shapes of `link` provably stay above the plane `z = 0` of the world frame, the
/// model's root being at `base`.
pub fn provably_above_floor(model: &RobotModel, link: LinkId, base: &Isometry3<f64>) -> bool {
    let ball = ball_in_ancestor(model, link, model.root_link());
    if ball.is_empty() {
        return true;
    }
    let c = base * ball.center;
    c.z - ball.radius > 0.0
}
