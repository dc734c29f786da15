//! The chair as the estimator sees it, built on `model`'s kinematic tree: the rigid bodies of
//! the chair (links joined by fixed joints count as one body), how each moves with the one
//! chair angle, the tags fixed on them, and which pairs of bodies measure the angle in closed
//! form.
//!
//! Everything kinematic comes from [`RobotModel`]: fixed joints are folded by
//! [`RobotModel::rigid_root`], mimic joints by [`RobotModel::joint_value`], link poses by
//! [`RobotModel::link_poses_into`]. This module only indexes the result for the estimator
//! (fixed arrays, no allocation per estimate) and adds the first derivative of each body's pose
//! with respect to the angle, which the joint fit needs.

use std::path::Path;

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

use model::math::finite_iso;
use model::{JointId, JointKind, LinkId, RobotModel};

use crate::error::GeometryError;

/// Most rigid bodies (links after folding fixed joints) a chair may have.
pub const MAX_LINKS: usize = 8;
/// Most URDF links a chair description may have.
pub const MAX_MODEL_LINKS: usize = 32;
/// Most tags a chair may carry.
pub const MAX_SCENE_TAGS: usize = 64;
/// Most body pairs (every pair of bodies that carry tags).
pub const MAX_PAIRS: usize = MAX_LINKS * (MAX_LINKS - 1) / 2;

/// A tag placement: which link carries the tag and where. The scene file's own type, so that
/// `scene.tags` feeds the estimator as it is.
pub type TagSpec = model::scene::TagPlacement;

/// A rigid body of the chair: a link whose own joint moves (or the root), with every link fixed
/// to it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairLink {
    /// Name of the body's link in the URDF.
    pub name: String,
    /// That link in the model.
    pub link: LinkId,
    /// Index of the parent body in [`ChairGeometry::links`]; `None` for the base body.
    pub parent: Option<usize>,
    /// Name of the joint that moves it (empty for the base).
    pub joint: String,
    /// `joint value = multiplier * chair angle + offset` (1 and 0 for the independent joint;
    /// 0 and 0 for the base).
    pub multiplier: f64,
    /// See `multiplier`.
    pub offset: f64,
}

/// A tag as the estimator uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagGeometry {
    /// Tag id.
    pub id: u32,
    /// Index of its body in [`ChairGeometry::links`].
    pub link: usize,
    /// Pose of the tag in that body's frame (fixed joints folded in).
    pub pose: Isometry3<f64>,
    /// Pose of the body in the tag frame (inverse of `pose`), precomputed.
    pub pose_inv: Isometry3<f64>,
    /// Edge length (m).
    pub size: f64,
}

/// Two bodies whose relative rotation is a rotation about one fixed axis at a rate
/// proportional to the chair angle: `R_a⁻¹ · R_b = rotation · Rot(axis, rate · angle)`. Such a
/// pair measures the angle in closed form (quaternion-plane projection): back–seat,
/// back–legs and seat–legs (through the mimic) on the project's chair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPair {
    /// First body (index into [`ChairGeometry::links`]).
    pub a: usize,
    /// Second body.
    pub b: usize,
    /// Relative rotation at angle 0.
    pub rotation: UnitQuaternion<f64>,
    /// Axis of the relative rotation, in the frame of `a` after `rotation`.
    pub axis: Unit<Vector3<f64>>,
    /// Radians of relative rotation per radian of chair angle (> 0).
    pub rate: f64,
}

/// The geometry of the independent chair joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointGeometry {
    /// Joint name.
    pub name: String,
    /// Parent link name.
    pub parent_link: String,
    /// Child link name.
    pub child_link: String,
    /// Joint origin in the parent frame.
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit (rad).
    pub lower: f64,
    /// Upper limit (rad).
    pub upper: f64,
}

/// Every body's pose in the base frame at one angle, and its velocity per unit of angle.
#[derive(Debug, Clone, Copy)]
pub struct BodyMotion {
    /// Pose of each body in the base frame.
    pub poses: [Isometry3<f64>; MAX_LINKS],
    /// Angular velocity of each body per unit chair angle (base frame).
    pub omega: [Vector3<f64>; MAX_LINKS],
    /// Linear velocity per unit chair angle of the base-frame point at the origin, so that a
    /// point `x` (base frame) of body `b` moves at `omega[b] × x + v0[b]`.
    pub v0: [Vector3<f64>; MAX_LINKS],
}

/// The chair's bodies, joints and tags: everything the estimator needs to know about it.
#[derive(Debug, Clone)]
pub struct ChairGeometry {
    model: RobotModel,
    links: Vec<ChairLink>,
    /// Index of the body of every model link.
    body_of: Vec<usize>,
    /// Moving joints between the root and each body, with their rate per unit chair angle.
    paths: Vec<Vec<(JointId, f64)>>,
    tags: Vec<TagGeometry>,
    /// (id, index into tags), sorted by id.
    by_id: Vec<(u32, usize)>,
    joint: JointGeometry,
    pairs: Vec<LinkPair>,
}

impl ChairGeometry {
    /// The chair geometry from a loaded chair model (its root link is the base link) and the
    /// tag placements. The model must have exactly one independent variable, a revolute (or
    /// continuous) joint: the chair angle; mimic joints follow it; prismatic joints are not
    /// supported.
    pub fn from_model(model: &RobotModel, tags: &[TagSpec]) -> Result<Self, GeometryError> {
        for j in model.joints() {
            if j.kind == JointKind::Prismatic {
                return Err(GeometryError::UnsupportedJoint {
                    joint: j.name.clone(),
                    kind: j.kind.as_str().to_string(),
                });
            }
        }
        if model.dof() != 1 {
            return Err(GeometryError::IndependentJointCount(model.dof()));
        }
        if model.links().len() > MAX_MODEL_LINKS {
            return Err(GeometryError::Capacity {
                what: "links in the chair description",
                count: model.links().len(),
                max: MAX_MODEL_LINKS,
            });
        }
        let var = &model.variables()[0];
        let ind = &model.joints()[var.joint.0];
        let (lower, upper) =
            if var.continuous || !(var.limits.lower.is_finite() && var.limits.upper.is_finite()) {
                (-std::f64::consts::PI, std::f64::consts::PI)
            } else {
                (var.limits.lower, var.limits.upper)
            };
        let joint = JointGeometry {
            name: ind.name.clone(),
            parent_link: model.link_name(ind.parent).to_string(),
            child_link: model.link_name(ind.child).to_string(),
            origin: ind.origin,
            axis: ind.axis,
            lower,
            upper,
        };

        // Bodies: the root, then the child of every moving joint in tree order.
        let root = model.root_link();
        let mut links = vec![ChairLink {
            name: model.link_name(root).to_string(),
            link: root,
            parent: None,
            joint: String::new(),
            multiplier: 0.0,
            offset: 0.0,
        }];
        // In the URDF's joint order, so that reports list the links as the file does.
        for j in model.joints() {
            if j.kind == JointKind::Fixed {
                continue;
            }
            let (multiplier, offset) = match (j.variable, j.mimic) {
                (Some(_), _) => (1.0, 0.0),
                (None, Some(m)) => (m.multiplier, m.offset),
                // A moving joint is either a variable or a mimic follower in `model`.
                (None, None) => (0.0, 0.0),
            };
            if links.len() >= MAX_LINKS {
                return Err(GeometryError::Capacity {
                    what: "moving chair links",
                    count: links.len() + 1,
                    max: MAX_LINKS,
                });
            }
            links.push(ChairLink {
                name: model.link_name(j.child).to_string(),
                link: j.child,
                parent: None,
                joint: j.name.clone(),
                multiplier,
                offset,
            });
        }
        for i in 1..links.len() {
            let parent_joint = model.links()[links[i].link.0].parent_joint;
            if let Some(jid) = parent_joint {
                let parent_body = model.rigid_root(model.joints()[jid.0].parent);
                links[i].parent = links.iter().position(|l| l.link == parent_body);
            }
        }
        let body_of: Vec<usize> = (0..model.links().len())
            .map(|l| {
                let rr = model.rigid_root(LinkId(l));
                links.iter().position(|b| b.link == rr).unwrap_or(0)
            })
            .collect();
        let mut paths = Vec::with_capacity(links.len());
        for b in &links {
            let path = model.path(root, b.link)?;
            paths.push(
                path.into_iter()
                    .filter(|j| model.joints()[j.0].kind != JointKind::Fixed)
                    .map(|j| {
                        let jt = &model.joints()[j.0];
                        let rate = match (jt.variable, jt.mimic) {
                            (Some(_), _) => 1.0,
                            (None, Some(m)) => m.multiplier,
                            (None, None) => 0.0,
                        };
                        (j, rate)
                    })
                    .collect(),
            );
        }

        if tags.len() > MAX_SCENE_TAGS {
            return Err(GeometryError::Capacity {
                what: "tags on the chair",
                count: tags.len(),
                max: MAX_SCENE_TAGS,
            });
        }
        // Fixed offsets of every link in its body's frame, from the model's forward kinematics.
        let at_zero = model.link_poses(&[0.0]);
        let mut out_tags = Vec::with_capacity(tags.len());
        for t in tags {
            let Ok(l) = model.link_id(&t.link) else {
                return Err(GeometryError::UnknownTagLink {
                    tag: t.id,
                    link: t.link.clone(),
                });
            };
            if !(finite_iso(&t.pose) && t.size.is_finite() && t.size > 0.0) {
                return Err(GeometryError::NonFinite {
                    what: format!("pose or size of tag {}", t.id),
                });
            }
            let body = body_of[l.0];
            let pose = at_zero[links[body].link.0].inverse() * at_zero[l.0] * t.pose;
            out_tags.push(TagGeometry {
                id: t.id,
                link: body,
                pose,
                pose_inv: pose.inverse(),
                size: t.size,
            });
        }
        let mut by_id: Vec<(u32, usize)> = out_tags
            .iter()
            .enumerate()
            .map(|(i, t)| (t.id, i))
            .collect();
        by_id.sort_unstable();
        if let Some(w) = by_id.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(GeometryError::DuplicateTagId(w[0].0));
        }
        let mut geom = Self {
            model: model.clone(),
            links,
            body_of,
            paths,
            tags: out_tags,
            by_id,
            joint,
            pairs: Vec::new(),
        };
        geom.pairs = geom.find_pairs();
        Ok(geom)
    }

    /// [`Self::from_model`] from a chair URDF file.
    pub fn from_urdf_file(path: impl AsRef<Path>, tags: &[TagSpec]) -> Result<Self, GeometryError> {
        Self::from_model(&RobotModel::from_urdf_file(path.as_ref())?, tags)
    }

    /// [`Self::from_model`] from chair URDF text.
    pub fn from_urdf_str(text: &str, tags: &[TagSpec]) -> Result<Self, GeometryError> {
        Self::from_model(&RobotModel::from_urdf_str(text)?, tags)
    }

    /// Pairs of tag-carrying bodies whose relative rotation is one axis at a rate proportional
    /// to the angle (checked numerically on the model's forward kinematics at four angles).
    fn find_pairs(&self) -> Vec<LinkPair> {
        let has_tags = |l: usize| self.tags.iter().any(|t| t.link == l);
        let rel = |a: usize, b: usize, angle: f64| {
            let p = self.link_poses(angle);
            p[a].rotation.inverse() * p[b].rotation
        };
        let mut out = Vec::new();
        for a in 0..self.links.len() {
            for b in a + 1..self.links.len() {
                if !(has_tags(a) && has_tags(b)) {
                    continue;
                }
                let m = rel(a, b, 0.0);
                let probe = 0.1;
                let s = (m.inverse() * rel(a, b, probe)).scaled_axis();
                let Some(axis) = Unit::try_new(s, 1e-12) else {
                    continue;
                };
                let rate = s.norm() / probe;
                let single_axis = [0.37, -1.3, 2.1].iter().all(|&x| {
                    let predicted = UnitQuaternion::from_axis_angle(&axis, rate * x);
                    (m.inverse() * rel(a, b, x)).angle_to(&predicted) < 1e-9
                });
                if single_axis {
                    out.push(LinkPair {
                        a,
                        b,
                        rotation: m,
                        axis,
                        rate,
                    });
                }
            }
        }
        out
    }

    /// The chair model the geometry is built on.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The bodies; index 0 is the base body.
    pub fn links(&self) -> &[ChairLink] {
        &self.links
    }

    /// The tags.
    pub fn tags(&self) -> &[TagGeometry] {
        &self.tags
    }

    /// The body pairs that measure the angle in closed form.
    pub fn pairs(&self) -> &[LinkPair] {
        &self.pairs
    }

    /// The chair's independent joint.
    pub fn joint(&self) -> &JointGeometry {
        &self.joint
    }

    /// Name of the base link.
    pub fn base_link(&self) -> &str {
        &self.links[0].name
    }

    /// Index into [`Self::tags`] of the tag with this id.
    pub fn tag_index(&self, id: u32) -> Option<usize> {
        self.by_id
            .binary_search_by_key(&id, |(i, _)| *i)
            .ok()
            .map(|k| self.by_id[k].1)
    }

    /// Index into [`Self::links`] of the body that carries model link `link`.
    pub fn body_of(&self, link: LinkId) -> Option<usize> {
        self.body_of.get(link.0).copied()
    }

    /// Poses in the base frame of every body at `angle` (entries past the body count are
    /// the identity), from the model's forward kinematics. Allocation-free.
    pub fn link_poses(&self, angle: f64) -> [Isometry3<f64>; MAX_LINKS] {
        let mut all = [Isometry3::identity(); MAX_MODEL_LINKS];
        let n = self.model.links().len();
        self.model.link_poses_into(&[angle], &mut all[..n]);
        let mut out = [Isometry3::identity(); MAX_LINKS];
        for (o, b) in out.iter_mut().zip(&self.links) {
            *o = all[b.link.0];
        }
        out
    }

    /// Body poses at `angle` and their velocity per unit angle (see [`BodyMotion`]).
    /// Allocation-free.
    pub fn body_motion(&self, angle: f64) -> BodyMotion {
        let mut all = [Isometry3::identity(); MAX_MODEL_LINKS];
        let n = self.model.links().len();
        self.model.link_poses_into(&[angle], &mut all[..n]);
        let mut m = BodyMotion {
            poses: [Isometry3::identity(); MAX_LINKS],
            omega: [Vector3::zeros(); MAX_LINKS],
            v0: [Vector3::zeros(); MAX_LINKS],
        };
        for (i, b) in self.links.iter().enumerate() {
            m.poses[i] = all[b.link.0];
            for &(jid, rate) in &self.paths[i] {
                let j = &self.model.joints()[jid.0];
                let frame = all[j.parent.0] * j.origin;
                let axis = frame.rotation * j.axis.into_inner();
                m.omega[i] += axis * rate;
                m.v0[i] -= axis.cross(&frame.translation.vector) * rate;
            }
        }
        m
    }

    /// Pose of body `link` in the base frame at chair angle `angle`.
    pub fn link_in_base(&self, link: usize, angle: f64) -> Isometry3<f64> {
        self.link_poses(angle)[link]
    }

    /// Pose in the robot frame of tag `tag` (index) for a chair at `base_pose` and `angle`.
    pub fn tag_in_robot(
        &self,
        tag: usize,
        base_pose: &Isometry3<f64>,
        angle: f64,
    ) -> Isometry3<f64> {
        let t = &self.tags[tag];
        base_pose * self.link_in_base(t.link, angle) * t.pose
    }
}
