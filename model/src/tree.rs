//! The kinematic tree: links and joints loaded from a URDF with urdf-rs, checked for the
//! problems a hand-written or generated file tends to have, and ordered so that forward
//! kinematics is one pass from the root.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::ModelError;

/// Index of a link in a [`RobotModel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub usize);

/// Index of a joint in a [`RobotModel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub usize);

/// The joint types the model supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
}

impl JointKind {
    /// The URDF spelling of the type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }
}

/// Position and velocity limits of a joint, as in the URDF `<limit>` element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position (rad or m); `-inf` for continuous joints.
    pub lower: f64,
    /// Highest position (rad or m); `+inf` for continuous joints.
    pub upper: f64,
    /// Highest speed (rad/s or m/s).
    pub velocity: f64,
    /// Highest effort (N·m or N).
    pub effort: f64,
}

impl JointLimits {
    /// Whether `value` lies within `[lower, upper]`, allowing `tolerance` either side.
    pub fn contains(&self, value: f64, tolerance: f64) -> bool {
        value >= self.lower - tolerance && value <= self.upper + tolerance
    }
}

/// A joint that copies another: `value = multiplier * leader + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mimic {
    /// The joint it follows (never itself a mimic after loading: chains are resolved).
    pub leader: JointId,
    /// Gain applied to the leader's value.
    pub multiplier: f64,
    /// Offset added after the gain.
    pub offset: f64,
}

/// One joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Its name in the URDF.
    pub name: String,
    /// Its type.
    pub kind: JointKind,
    /// The link it hangs from.
    pub parent: LinkId,
    /// The link it moves.
    pub child: LinkId,
    /// The joint frame in the parent link's frame.
    pub origin: Isometry3<f64>,
    /// Rotation or translation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Limits; `None` for fixed joints.
    pub limits: Option<JointLimits>,
    /// Set when this joint follows another.
    pub mimic: Option<Mimic>,
    /// Index of its independent variable, `None` for fixed and mimic joints.
    pub variable: Option<usize>,
}

impl Joint {
    /// The child's pose in the joint frame for joint value `value`.
    #[inline]
    pub fn motion(&self, value: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, value),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * value),
                UnitQuaternion::identity(),
            ),
        }
    }

    /// The child's pose in the parent link's frame for joint value `value`.
    #[inline]
    pub fn transform(&self, value: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => self.origin,
            _ => self.origin * self.motion(value),
        }
    }
}

/// One collision element of a link: a primitive shape at a pose in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Axis-aligned box with full side lengths.
    Box {
        /// Side lengths along x, y, z.
        size: Vector3<f64>,
    },
    /// Cylinder along the local z axis (URDF convention).
    Cylinder {
        /// Radius.
        radius: f64,
        /// Full length.
        length: f64,
    },
    /// Capsule along the local z axis; `length` is that of the cylindrical part.
    Capsule {
        /// Radius.
        radius: f64,
        /// Length between the two hemisphere centres.
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A mesh file, which this model keeps by name but cannot collide (no mesh loading).
    Mesh {
        /// The file as written in the URDF.
        filename: String,
    },
}

/// A shape placed in a link's frame.
#[derive(Clone, Debug)]
pub struct CollisionElement {
    /// Pose of the shape in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
}

/// One link of the tree.
#[derive(Clone, Debug)]
pub struct Link {
    /// Its name in the URDF.
    pub name: String,
    /// The joint that moves it, `None` for the root.
    pub parent_joint: Option<JointId>,
    /// Its collision elements.
    pub collisions: Vec<CollisionElement>,
}

/// An independent joint variable: a non-fixed joint that is not a mimic follower.
#[derive(Clone, Debug)]
pub struct Variable {
    /// The joint's name.
    pub name: String,
    /// The joint.
    pub joint: JointId,
    /// Its limits (`±inf` for continuous joints).
    pub limits: JointLimits,
    /// Whether it wraps around (continuous joint).
    pub continuous: bool,
}

/// A kinematic tree loaded from a URDF.
///
/// The joint values of a model are its *variables*: one per non-fixed joint that is not a mimic
/// follower, in the order of the URDF file. Mimic followers are computed from their leaders.
#[derive(Clone, Debug)]
pub struct RobotModel {
    name: String,
    links: Vec<Link>,
    joints: Vec<Joint>,
    variables: Vec<Variable>,
    /// Joints in an order where every joint's parent link is placed before it.
    order: Vec<JointId>,
    root: LinkId,
    link_index: HashMap<String, LinkId>,
    joint_index: HashMap<String, JointId>,
}

/// Pose from URDF `xyz` and `rpy` (fixed-axis roll, pitch, yaw: `R = Rz(y) Ry(p) Rx(r)`).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A value drawn uniformly within a variable's limits; a continuous joint over one turn.
pub fn sample_variable(limits: &JointLimits, continuous: bool, rng: &mut impl rand::Rng) -> f64 {
    if continuous {
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
    } else if limits.upper > limits.lower {
        rng.random_range(limits.lower..=limits.upper)
    } else {
        limits.lower
    }
}

/// Deepest element nesting accepted in URDF text. A URDF nests about six levels
/// (`robot/link/collision/geometry/box`); urdf-rs's XML parser recurses once per level, so a
/// hostile document some thousands of levels deep would overflow the stack.
pub const MAX_URDF_DEPTH: usize = 64;

/// The line at which the element nesting of XML `text` first goes deeper than `limit`, if it
/// does. A linear scan that only counts tags (comments, CDATA, declarations and quoted
/// attribute values skipped): it decides nothing else about the document, which the parser
/// checks afterwards.
fn xml_too_deep(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let line_at = |i: usize| 1 + b[..i].iter().filter(|&&c| c == b'\n').count();
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<!") || rest.starts_with(b"<?") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // An opening tag: find its end outside quoted attribute values.
            let start = i;
            let mut quote = None;
            i += 1;
            while i < b.len() {
                match (quote, b[i]) {
                    (Some(q), c) if c == q => quote = None,
                    (None, c @ (b'"' | b'\'')) => quote = Some(c),
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            if i >= b.len() || b[i - 1] != b'/' {
                depth += 1;
                if depth > limit {
                    return Some(line_at(start));
                }
            }
            i += 1;
        }
    }
    None
}

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl RobotModel {
    /// Loads a model from a URDF file; an error in its content names the file
    /// ([`ModelError::InFile`]).
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_urdf_str(&text).map_err(|e| ModelError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// Loads a model from URDF text. Elements that ordinary URDF parsers ignore (gazebo,
    /// transmission) are ignored; meshes are kept by name but have no collision shape. Text
    /// that nests elements deeper than [`MAX_URDF_DEPTH`] is refused before it is parsed.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        if let Some(line) = xml_too_deep(text, MAX_URDF_DEPTH) {
            return Err(ModelError::TooDeep {
                limit: MAX_URDF_DEPTH,
                line,
            });
        }
        let robot =
            urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
        Self::from_urdf(&robot)
    }

    /// Builds a model from a parsed urdf-rs robot, checking it for every structural problem.
    pub fn from_urdf(robot: &urdf_rs::Robot) -> Result<Self, ModelError> {
        if robot.links.is_empty() {
            return Err(ModelError::NoLinks);
        }
        let mut link_index = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            if link_index
                .insert(l.name.clone(), LinkId(links.len()))
                .is_some()
            {
                return Err(ModelError::DuplicateLink(l.name.clone()));
            }
            let mut collisions = Vec::new();
            for c in &l.collision {
                let (xyz, rpy) = (c.origin.xyz.0, c.origin.rpy.0);
                if !finite3(xyz) || !finite3(rpy) {
                    return Err(ModelError::BadGeometry {
                        link: l.name.clone(),
                        reason: "collision origin is not finite".into(),
                    });
                }
                collisions.push(CollisionElement {
                    origin: pose_from_xyz_rpy(xyz, rpy),
                    geometry: geometry_from_urdf(&l.name, &c.geometry)?,
                });
            }
            links.push(Link {
                name: l.name.clone(),
                parent_joint: None,
                collisions,
            });
        }

        let mut joint_index = HashMap::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            let id = JointId(joints.len());
            if joint_index.insert(j.name.clone(), id).is_some() {
                return Err(ModelError::DuplicateJoint(j.name.clone()));
            }
            let kind = match &j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                other => {
                    return Err(ModelError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            let find = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| ModelError::MissingLink {
                        joint: j.name.clone(),
                        link: name.to_string(),
                    })
            };
            let parent = find(&j.parent.link)?;
            let child = find(&j.child.link)?;
            let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
            if !finite3(xyz) || !finite3(rpy) {
                return Err(ModelError::NonFinite {
                    joint: j.name.clone(),
                    what: "origin".into(),
                });
            }
            let axis_raw = Vector3::from(j.axis.xyz.0);
            if !axis_raw.iter().all(|x| x.is_finite()) {
                return Err(ModelError::NonFinite {
                    joint: j.name.clone(),
                    what: "axis".into(),
                });
            }
            let axis = if kind == JointKind::Fixed {
                Unit::try_new(axis_raw, 1e-12).unwrap_or(Vector3::x_axis())
            } else {
                Unit::try_new(axis_raw, 1e-12)
                    .ok_or_else(|| ModelError::ZeroAxis(j.name.clone()))?
            };
            let limits = match kind {
                JointKind::Fixed => None,
                JointKind::Continuous => Some(JointLimits {
                    lower: f64::NEG_INFINITY,
                    upper: f64::INFINITY,
                    velocity: j.limit.velocity,
                    effort: j.limit.effort,
                }),
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lower, upper) = (j.limit.lower, j.limit.upper);
                    // urdf-rs fills a missing <limit> with zeros; no real joint has a zero
                    // range, zero speed and zero effort at once.
                    if lower == 0.0
                        && upper == 0.0
                        && j.limit.velocity == 0.0
                        && j.limit.effort == 0.0
                    {
                        return Err(ModelError::MissingLimits(
                            j.name.clone(),
                            kind.as_str().to_string(),
                        ));
                    }
                    if !lower.is_finite() || !upper.is_finite() {
                        return Err(ModelError::NonFinite {
                            joint: j.name.clone(),
                            what: "limit".into(),
                        });
                    }
                    if lower > upper {
                        return Err(ModelError::InvertedLimits {
                            joint: j.name.clone(),
                            lower,
                            upper,
                        });
                    }
                    Some(JointLimits {
                        lower,
                        upper,
                        velocity: j.limit.velocity,
                        effort: j.limit.effort,
                    })
                }
            };
            if let Some(l) = &limits {
                if !l.velocity.is_finite() || l.velocity < 0.0 {
                    return Err(ModelError::NonFinite {
                        joint: j.name.clone(),
                        what: "velocity limit".into(),
                    });
                }
            }
            if let Some(first) = links[child.0].parent_joint {
                return Err(ModelError::TwoParents {
                    link: links[child.0].name.clone(),
                    first: robot.joints[first.0].name.clone(),
                    second: j.name.clone(),
                });
            }
            links[child.0].parent_joint = Some(id);
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: pose_from_xyz_rpy(xyz, rpy),
                axis,
                limits,
                mimic: None,
                variable: None,
            });
        }

        // Mimic joints: resolve chains of mimics down to an independent leader.
        for (i, j) in robot.joints.iter().enumerate() {
            let Some(m) = &j.mimic else { continue };
            let multiplier = m.multiplier.unwrap_or(1.0);
            let offset = m.offset.unwrap_or(0.0);
            if !multiplier.is_finite() || !offset.is_finite() {
                return Err(ModelError::BadMimic {
                    joint: j.name.clone(),
                    reason: "multiplier or offset is not finite".into(),
                });
            }
            if joints[i].kind == JointKind::Fixed {
                return Err(ModelError::BadMimic {
                    joint: j.name.clone(),
                    reason: "a fixed joint cannot mimic".into(),
                });
            }
            let leader = *joint_index
                .get(&m.joint)
                .ok_or_else(|| ModelError::BadMimic {
                    joint: j.name.clone(),
                    reason: format!("leader joint `{}` does not exist", m.joint),
                })?;
            joints[i].mimic = Some(Mimic {
                leader,
                multiplier,
                offset,
            });
        }
        for i in 0..joints.len() {
            let Some(mut m) = joints[i].mimic else {
                continue;
            };
            let mut hops = 0;
            while let Some(next) = joints[m.leader.0].mimic {
                hops += 1;
                if hops > joints.len() {
                    return Err(ModelError::BadMimic {
                        joint: joints[i].name.clone(),
                        reason: "mimic joints lead back to themselves".into(),
                    });
                }
                m = Mimic {
                    leader: next.leader,
                    multiplier: m.multiplier * next.multiplier,
                    offset: m.multiplier * next.offset + m.offset,
                };
            }
            if m.leader.0 == i || joints[m.leader.0].kind == JointKind::Fixed {
                return Err(ModelError::BadMimic {
                    joint: joints[i].name.clone(),
                    reason: format!("leader `{}` is fixed or itself", joints[m.leader.0].name),
                });
            }
            joints[i].mimic = Some(m);
        }

        // Variables, in file order.
        let mut variables = Vec::new();
        for (i, j) in joints.iter_mut().enumerate() {
            if j.kind != JointKind::Fixed && j.mimic.is_none() {
                j.variable = Some(variables.len());
                variables.push(Variable {
                    name: j.name.clone(),
                    joint: JointId(i),
                    limits: j.limits.unwrap_or(JointLimits {
                        lower: 0.0,
                        upper: 0.0,
                        velocity: 0.0,
                        effort: 0.0,
                    }),
                    continuous: j.kind == JointKind::Continuous,
                });
            }
        }

        // A mimic follower's own limits bound its leader: the leader may only take values whose
        // image stays within the follower's range.
        for j in joints.iter() {
            let (Some(m), Some(fl)) = (j.mimic, j.limits) else {
                continue;
            };
            if j.kind == JointKind::Continuous || m.multiplier == 0.0 {
                continue;
            }
            let Some(v) = joints[m.leader.0].variable else {
                continue;
            };
            let (a, b) = (
                (fl.lower - m.offset) / m.multiplier,
                (fl.upper - m.offset) / m.multiplier,
            );
            let lim = &mut variables[v].limits;
            lim.lower = lim.lower.max(a.min(b));
            lim.upper = lim.upper.min(a.max(b));
            if lim.lower > lim.upper {
                return Err(ModelError::BadMimic {
                    joint: j.name.clone(),
                    reason: format!(
                        "its limits [{}, {}] leave no value of its leader `{}` within the leader's own limits",
                        fl.lower, fl.upper, variables[v].name
                    ),
                });
            }
            if lim.lower.is_finite() && lim.upper.is_finite() {
                // a continuous leader bounded by its follower is a revolute joint in effect
                variables[v].continuous = false;
            }
        }

        // Exactly one root, and every link reachable from it.
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| links[i].parent_joint.is_none())
            .collect();
        if roots.len() > 1 {
            return Err(ModelError::MultipleRoots {
                count: roots.len(),
                names: roots
                    .iter()
                    .map(|&i| links[i].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let Some(&root) = roots.first() else {
            return Err(ModelError::Cycle(
                links
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            ));
        };
        let mut children: Vec<Vec<JointId>> = vec![Vec::new(); links.len()];
        for (i, j) in joints.iter().enumerate() {
            children[j.parent.0].push(JointId(i));
        }
        let mut order = Vec::with_capacity(joints.len());
        let mut seen = vec![false; links.len()];
        let mut stack = vec![root];
        seen[root] = true;
        while let Some(l) = stack.pop() {
            for &jid in children[l].iter().rev() {
                let c = joints[jid.0].child.0;
                if !seen[c] {
                    seen[c] = true;
                    order.push(jid);
                    stack.push(c);
                }
            }
        }
        if order.len() != joints.len() {
            let lost: Vec<&str> = (0..links.len())
                .filter(|&i| !seen[i])
                .map(|i| links[i].name.as_str())
                .collect();
            return Err(ModelError::Cycle(lost.join(", ")));
        }

        Ok(RobotModel {
            name: robot.name.clone(),
            links,
            joints,
            variables,
            order,
            root: LinkId(root),
            link_index,
            joint_index,
        })
    }

    /// The robot's name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The root link.
    pub fn root_link(&self) -> LinkId {
        self.root
    }

    /// All links, indexed by [`LinkId`].
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// All joints, indexed by [`JointId`].
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Joints in tree order (every joint after the joint of its parent link).
    pub fn joint_order(&self) -> &[JointId] {
        &self.order
    }

    /// The independent variables, in the order joint vectors use.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Number of independent variables.
    pub fn dof(&self) -> usize {
        self.variables.len()
    }

    /// The variables' names, in joint-vector order.
    pub fn variable_names(&self) -> Vec<&str> {
        self.variables.iter().map(|v| v.name.as_str()).collect()
    }

    /// The variables' limits, in joint-vector order.
    pub fn variable_limits(&self) -> Vec<JointLimits> {
        self.variables.iter().map(|v| v.limits).collect()
    }

    /// The link with this name.
    pub fn link_id(&self, name: &str) -> Result<LinkId, ModelError> {
        self.link_index
            .get(name)
            .copied()
            .ok_or_else(|| ModelError::UnknownLink(name.to_string()))
    }

    /// The name of a link.
    pub fn link_name(&self, id: LinkId) -> &str {
        &self.links[id.0].name
    }

    /// The joint with this name.
    pub fn joint_id(&self, name: &str) -> Result<JointId, ModelError> {
        self.joint_index
            .get(name)
            .copied()
            .ok_or_else(|| ModelError::UnknownJoint(name.to_string()))
    }

    /// The joint with this name.
    pub fn joint_by_name(&self, name: &str) -> Result<&Joint, ModelError> {
        Ok(&self.joints[self.joint_id(name)?.0])
    }

    /// The joint-vector index of the named joint's variable.
    pub fn variable_index(&self, joint_name: &str) -> Result<usize, ModelError> {
        self.joint_by_name(joint_name)?
            .variable
            .ok_or_else(|| ModelError::NotAVariable(joint_name.to_string()))
    }

    /// The value of `joint` given the variables `q` (mimic followers computed from leaders).
    #[inline]
    pub fn joint_value(&self, joint: &Joint, q: &[f64]) -> f64 {
        if let Some(v) = joint.variable {
            q[v]
        } else if let Some(m) = joint.mimic {
            let leader = &self.joints[m.leader.0];
            leader
                .variable
                .map_or(0.0, |v| m.multiplier * q[v] + m.offset)
        } else {
            0.0
        }
    }

    /// A joint vector with every variable at 0, moved into its limits where 0 is outside them.
    pub fn zero_configuration(&self) -> Vec<f64> {
        self.variables
            .iter()
            .map(|v| 0.0f64.clamp(v.limits.lower, v.limits.upper))
            .collect()
    }

    /// A joint vector drawn uniformly within the limits (continuous joints over one turn).
    pub fn random_configuration(&self, rng: &mut impl rand::Rng) -> Vec<f64> {
        self.variables
            .iter()
            .map(|v| sample_variable(&v.limits, v.continuous, rng))
            .collect()
    }

    /// Builds a joint vector from `name = value` pairs; unnamed variables are 0 (or the nearest
    /// limit). Unknown names, fixed or mimic joints, and NaN values are errors.
    pub fn configuration_from_named<'a>(
        &self,
        values: impl IntoIterator<Item = (&'a str, f64)>,
    ) -> Result<Vec<f64>, ModelError> {
        let mut q = self.zero_configuration();
        for (name, value) in values {
            let i = self.variable_index(name)?;
            if !value.is_finite() {
                return Err(ModelError::NonFiniteValue {
                    joint: name.to_string(),
                    value,
                });
            }
            q[i] = value;
        }
        Ok(q)
    }

    /// Checks a joint vector: its length, that every value is finite, and within limits
    /// (with a tolerance of 1e-9 for values that a solver clamped).
    pub fn check_configuration(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.dof() {
            return Err(ModelError::WrongLength {
                expected: self.dof(),
                got: q.len(),
            });
        }
        for (v, &value) in self.variables.iter().zip(q) {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteValue {
                    joint: v.name.clone(),
                    value,
                });
            }
            if !v.limits.contains(value, 1e-9) {
                return Err(ModelError::OutOfLimits {
                    joint: v.name.clone(),
                    value,
                    lower: v.limits.lower,
                    upper: v.limits.upper,
                });
            }
        }
        Ok(())
    }

    /// Pose of every link relative to the root, written into `out` (indexed by [`LinkId`]).
    /// Allocation-free; `q` must have [`dof`](Self::dof) entries and `out` one per link.
    pub fn link_poses_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        debug_assert_eq!(q.len(), self.dof());
        debug_assert_eq!(out.len(), self.links.len());
        out[self.root.0] = Isometry3::identity();
        for &jid in &self.order {
            let j = &self.joints[jid.0];
            let value = self.joint_value(j, q);
            out[j.child.0] = out[j.parent.0] * j.transform(value);
        }
    }

    /// Pose of every link relative to the root, indexed by [`LinkId`].
    pub fn link_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut out = vec![Isometry3::identity(); self.links.len()];
        self.link_poses_into(q, &mut out);
        out
    }

    /// Pose of one link relative to the root, after checking `q`.
    pub fn link_pose(&self, q: &[f64], link: LinkId) -> Result<Isometry3<f64>, ModelError> {
        self.check_configuration(q)?;
        let mut pose = Isometry3::identity();
        let mut l = link;
        while let Some(jid) = self.links[l.0].parent_joint {
            let j = &self.joints[jid.0];
            pose = j.transform(self.joint_value(j, q)) * pose;
            l = j.parent;
        }
        Ok(pose)
    }

    /// The joints from `base` down to `tip`, in order from base to tip; an error when `base`
    /// is not an ancestor of `tip` (or equal to it).
    pub fn path(&self, base: LinkId, tip: LinkId) -> Result<Vec<JointId>, ModelError> {
        let mut path = Vec::new();
        let mut l = tip;
        while l != base {
            match self.links[l.0].parent_joint {
                Some(jid) => {
                    path.push(jid);
                    l = self.joints[jid.0].parent;
                }
                None => {
                    return Err(ModelError::NoChain {
                        base: self.link_name(base).to_string(),
                        tip: self.link_name(tip).to_string(),
                    })
                }
            }
        }
        path.reverse();
        Ok(path)
    }

    /// `link` and every link below it in the tree (e.g. a palm and its fingers).
    pub fn subtree(&self, link: LinkId) -> Vec<LinkId> {
        let mut out = vec![link];
        let mut i = 0;
        while i < out.len() {
            let parent = out[i];
            out.extend(
                self.joints
                    .iter()
                    .filter(|j| j.parent == parent)
                    .map(|j| j.child),
            );
            i += 1;
        }
        out
    }

    /// The link that `link` is rigidly attached to: climbing fixed joints up to the first link
    /// whose own joint moves (or the root).
    pub fn rigid_root(&self, link: LinkId) -> LinkId {
        let mut l = link;
        while let Some(j) = self.links[l.0].parent_joint {
            let joint = &self.joints[j.0];
            if joint.kind != JointKind::Fixed {
                break;
            }
            l = joint.parent;
        }
        l
    }

    /// For every moving joint, the pair of rigid bodies (their [`rigid_root`](Self::rigid_root)
    /// links, smaller id first) whose relative pose it changes.
    pub fn moving_link_pairs(&self) -> Vec<(LinkId, LinkId)> {
        let mut out: Vec<(LinkId, LinkId)> = self
            .joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed)
            .map(|j| {
                let (a, b) = (self.rigid_root(j.parent), self.rigid_root(j.child));
                (a.min(b), a.max(b))
            })
            .collect();
        out.dedup();
        out
    }

    /// Whether two links are joined directly by a joint.
    pub fn adjacent(&self, a: LinkId, b: LinkId) -> bool {
        let parent_of = |l: LinkId| {
            self.links[l.0]
                .parent_joint
                .map(|j| self.joints[j.0].parent)
        };
        parent_of(a) == Some(b) || parent_of(b) == Some(a)
    }
}

fn geometry_from_urdf(link: &str, g: &urdf_rs::Geometry) -> Result<Geometry, ModelError> {
    let bad = |reason: &str| ModelError::BadGeometry {
        link: link.to_string(),
        reason: reason.to_string(),
    };
    let positive = |x: f64| x.is_finite() && x > 0.0;
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            if !size.0.iter().all(|&x| positive(x)) {
                return Err(bad("box size must be three positive numbers"));
            }
            Geometry::Box {
                size: Vector3::from(size.0),
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            if !positive(*radius) || !positive(*length) {
                return Err(bad("cylinder radius and length must be positive"));
            }
            Geometry::Cylinder {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            if !(positive(*radius) && length.is_finite() && *length >= 0.0) {
                return Err(bad(
                    "capsule radius must be positive and length non-negative",
                ));
            }
            Geometry::Capsule {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Sphere { radius } => {
            if !positive(*radius) {
                return Err(bad("sphere radius must be positive"));
            }
            Geometry::Sphere { radius: *radius }
        }
        urdf_rs::Geometry::Mesh { filename, .. } => Geometry::Mesh {
            filename: filename.clone(),
        },
    })
}
