//! The chair as the estimator sees it: a small tree of links whose poses relative to the base
//! link are a function of the one chair angle, and the tags fixed on those links.
//!
//! Fixed joints are collapsed at construction: a tag on a link attached by a fixed joint is
//! re-expressed in the frame of the nearest moving (or base) ancestor, so the estimator only
//! deals with the base link and links that rotate with the chair angle.

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};

use crate::error::GeometryError;

/// Most links (after collapsing fixed joints) a chair may have.
pub const MAX_LINKS: usize = 8;
/// Most tags a chair may carry.
pub const MAX_SCENE_TAGS: usize = 64;

/// How a chair joint moves.
#[derive(Debug, Clone, PartialEq)]
pub enum ChairJointKind {
    /// Rigid attachment.
    Fixed,
    /// The chair's independent revolute joint: its angle is the chair angle.
    Revolute {
        /// Rotation axis in the joint frame.
        axis: Unit<Vector3<f64>>,
        /// Lower limit (rad).
        lower: f64,
        /// Upper limit (rad).
        upper: f64,
    },
    /// A revolute joint that follows the independent joint:
    /// `angle = multiplier * chair_angle + offset`.
    Mimic {
        /// Rotation axis in the joint frame.
        axis: Unit<Vector3<f64>>,
        /// Name of the joint it follows (must be the independent joint).
        leader: String,
        /// Mimic multiplier.
        multiplier: f64,
        /// Mimic offset (rad).
        offset: f64,
    },
}

/// One joint of the chair description, as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairJoint {
    /// Joint name.
    pub name: String,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Pose of the joint frame (= child link frame at zero angle) in the parent link frame.
    pub origin: Isometry3<f64>,
    /// Kind and axis.
    pub kind: ChairJointKind,
}

/// A tag placement: which link carries the tag and where. The scene file's own type, so that
/// `scene.tags` feeds the estimator as it is.
pub type TagSpec = model::scene::TagPlacement;

/// How a (collapsed) link moves relative to its parent link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkMotion {
    /// Rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// `joint angle = multiplier * chair angle + offset` (1 and 0 for the independent joint).
    pub multiplier: f64,
    /// See `multiplier`.
    pub offset: f64,
}

/// A link of the collapsed chair tree.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairLink {
    /// Link name (the URDF name of the moving link).
    pub name: String,
    /// Joint name that moves it (empty for the base).
    pub joint: String,
    /// Index of the parent link in [`ChairGeometry::links`]; `None` for the base link.
    pub parent: Option<usize>,
    /// Pose of the joint frame in the parent link frame (fixed joints folded in).
    pub origin: Isometry3<f64>,
    /// Motion about the joint; `None` for the base link.
    pub motion: Option<LinkMotion>,
}

/// A tag as the estimator uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagGeometry {
    /// Tag id.
    pub id: u32,
    /// Index of its link in [`ChairGeometry::links`].
    pub link: usize,
    /// Pose of the tag in that (collapsed) link frame.
    pub pose: Isometry3<f64>,
    /// Pose of the link in the tag frame (inverse of `pose`), precomputed.
    pub pose_inv: Isometry3<f64>,
    /// Edge length (m).
    pub size: f64,
}

/// The geometry of the independent chair joint, as the interface names it.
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

/// The chair's links, joints and tags: everything the estimator needs to know about it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairGeometry {
    links: Vec<ChairLink>,
    tags: Vec<TagGeometry>,
    /// (id, index into tags), sorted by id.
    by_id: Vec<(u32, usize)>,
    joint: JointGeometry,
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
        && (p.rotation.coords.norm() - 1.0).abs() < 1e-6
}

impl ChairGeometry {
    /// Builds the geometry from the chair's base link, its joints (any order) and the tags.
    pub fn new(
        base_link: &str,
        joints: &[ChairJoint],
        tags: &[TagSpec],
    ) -> Result<Self, GeometryError> {
        // Independent joint.
        let independent: Vec<&ChairJoint> = joints
            .iter()
            .filter(|j| matches!(j.kind, ChairJointKind::Revolute { .. }))
            .collect();
        if independent.len() != 1 {
            return Err(GeometryError::IndependentJointCount(independent.len()));
        }
        let ind = independent[0];
        for j in joints {
            if !finite_iso(&j.origin) {
                return Err(GeometryError::NonFinite {
                    what: format!("origin of joint `{}`", j.name),
                });
            }
            if joints.iter().filter(|k| k.child == j.child).count() > 1 {
                return Err(GeometryError::DuplicateChild(j.child.clone()));
            }
            let axis_ok = |a: &Unit<Vector3<f64>>| a.iter().all(|v| v.is_finite());
            match &j.kind {
                ChairJointKind::Fixed => {}
                ChairJointKind::Revolute { axis, lower, upper } => {
                    if !axis_ok(axis) || !lower.is_finite() || !upper.is_finite() || lower > upper {
                        return Err(GeometryError::NonFinite {
                            what: format!("axis or limits of joint `{}`", j.name),
                        });
                    }
                }
                ChairJointKind::Mimic {
                    axis,
                    leader,
                    multiplier,
                    offset,
                } => {
                    if leader != &ind.name {
                        return Err(GeometryError::BadMimicLeader {
                            joint: j.name.clone(),
                            leader: leader.clone(),
                        });
                    }
                    if !axis_ok(axis) || !multiplier.is_finite() || !offset.is_finite() {
                        return Err(GeometryError::NonFinite {
                            what: format!("axis or mimic parameters of joint `{}`", j.name),
                        });
                    }
                }
            }
        }
        let (axis, lower, upper) = match ind.kind {
            ChairJointKind::Revolute { axis, lower, upper } => (axis, lower, upper),
            _ => unreachable!("filtered above"),
        };
        let joint = JointGeometry {
            name: ind.name.clone(),
            parent_link: ind.parent.clone(),
            child_link: ind.child.clone(),
            origin: ind.origin,
            axis,
            lower,
            upper,
        };

        // Every URDF link -> (collapsed link index, pose of the URDF link in the collapsed frame).
        let mut urdf_links: Vec<(String, usize, Isometry3<f64>)> =
            vec![(base_link.to_string(), 0, Isometry3::identity())];
        let mut links = vec![ChairLink {
            name: base_link.to_string(),
            joint: String::new(),
            parent: None,
            origin: Isometry3::identity(),
            motion: None,
        }];
        let mut placed = vec![false; joints.len()];
        loop {
            let mut progress = false;
            for (ji, j) in joints.iter().enumerate() {
                if placed[ji] {
                    continue;
                }
                let Some(&(_, pidx, ref pin)) = urdf_links.iter().find(|(n, _, _)| *n == j.parent)
                else {
                    continue;
                };
                let pin = *pin;
                placed[ji] = true;
                progress = true;
                match &j.kind {
                    ChairJointKind::Fixed => {
                        urdf_links.push((j.child.clone(), pidx, pin * j.origin));
                    }
                    ChairJointKind::Revolute { axis, .. } | ChairJointKind::Mimic { axis, .. } => {
                        let (multiplier, offset) = match &j.kind {
                            ChairJointKind::Mimic {
                                multiplier, offset, ..
                            } => (*multiplier, *offset),
                            _ => (1.0, 0.0),
                        };
                        if links.len() >= MAX_LINKS {
                            return Err(GeometryError::Capacity {
                                what: "moving chair links",
                                count: links.len() + 1,
                                max: MAX_LINKS,
                            });
                        }
                        links.push(ChairLink {
                            name: j.child.clone(),
                            joint: j.name.clone(),
                            parent: Some(pidx),
                            origin: pin * j.origin,
                            motion: Some(LinkMotion {
                                axis: *axis,
                                multiplier,
                                offset,
                            }),
                        });
                        urdf_links.push((j.child.clone(), links.len() - 1, Isometry3::identity()));
                    }
                }
            }
            if !progress {
                break;
            }
        }
        if let Some((ji, _)) = placed.iter().enumerate().find(|(_, p)| !**p) {
            return Err(GeometryError::Disconnected {
                joint: joints[ji].name.clone(),
                parent: joints[ji].parent.clone(),
                base: base_link.to_string(),
            });
        }

        if tags.len() > MAX_SCENE_TAGS {
            return Err(GeometryError::Capacity {
                what: "tags on the chair",
                count: tags.len(),
                max: MAX_SCENE_TAGS,
            });
        }
        let mut out_tags = Vec::with_capacity(tags.len());
        for t in tags {
            let Some(&(_, li, ref lin)) = urdf_links.iter().find(|(n, _, _)| *n == t.link) else {
                return Err(GeometryError::UnknownTagLink {
                    tag: t.id,
                    link: t.link.clone(),
                });
            };
            if !finite_iso(&t.pose) {
                return Err(GeometryError::NonFinite {
                    what: format!("pose of tag {}", t.id),
                });
            }
            let pose = lin * t.pose;
            out_tags.push(TagGeometry {
                id: t.id,
                link: li,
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
        Ok(Self {
            links,
            tags: out_tags,
            by_id,
            joint,
        })
    }

    /// The collapsed links; index 0 is the base link.
    pub fn links(&self) -> &[ChairLink] {
        &self.links
    }

    /// The tags.
    pub fn tags(&self) -> &[TagGeometry] {
        &self.tags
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

    /// Pose of link `link` relative to its parent link at chair angle `angle`.
    pub fn link_in_parent(&self, link: usize, angle: f64) -> Isometry3<f64> {
        let l = &self.links[link];
        match l.motion {
            None => Isometry3::identity(),
            Some(m) => {
                let q = UnitQuaternion::from_axis_angle(&m.axis, m.multiplier * angle + m.offset);
                l.origin * Isometry3::from_parts(Default::default(), q)
            }
        }
    }

    /// Pose of link `link` in the base link frame at chair angle `angle`.
    pub fn link_in_base(&self, link: usize, angle: f64) -> Isometry3<f64> {
        let mut pose = Isometry3::identity();
        let mut cur = link;
        // Depth is bounded by MAX_LINKS; the tree was built parent-first so this terminates.
        for _ in 0..MAX_LINKS {
            let Some(p) = self.links[cur].parent else {
                break;
            };
            pose = self.link_in_parent(cur, angle) * pose;
            cur = p;
        }
        pose
    }

    /// Poses in the base frame of all links at `angle`, into a fixed array.
    pub fn all_links_in_base(&self, angle: f64) -> [Isometry3<f64>; MAX_LINKS] {
        let mut out = [Isometry3::identity(); MAX_LINKS];
        // Parents always precede children in `links`.
        for i in 1..self.links.len() {
            if let Some(p) = self.links[i].parent {
                out[i] = out[p] * self.link_in_parent(i, angle);
            }
        }
        out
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
