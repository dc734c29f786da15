//! Building a [`ChairGeometry`] from the `model` crate's chair model (the chair URDF) and the
//! scene's tag placements.

use std::path::Path;

use model::{JointKind, RobotModel};

use crate::error::GeometryError;
use crate::geometry::{ChairGeometry, ChairJoint, ChairJointKind, TagSpec};

impl ChairGeometry {
    /// The chair geometry from a loaded chair model (its root link is the base link) and the
    /// tag placements. The model must have exactly one independent revolute (or continuous)
    /// joint; mimic joints must follow it; prismatic joints are not supported.
    pub fn from_model(model: &RobotModel, tags: &[TagSpec]) -> Result<Self, GeometryError> {
        let mut joints = Vec::with_capacity(model.joints().len());
        for j in model.joints() {
            let kind = match (j.kind, &j.mimic) {
                (JointKind::Fixed, _) => ChairJointKind::Fixed,
                (JointKind::Revolute | JointKind::Continuous, Some(m)) => ChairJointKind::Mimic {
                    axis: j.axis,
                    leader: model
                        .joints()
                        .get(m.leader.0)
                        .map(|l| l.name.clone())
                        .unwrap_or_default(),
                    multiplier: m.multiplier,
                    offset: m.offset,
                },
                (JointKind::Revolute | JointKind::Continuous, None) => {
                    let (lower, upper) = match j.limits {
                        Some(l) if l.lower.is_finite() && l.upper.is_finite() => (l.lower, l.upper),
                        _ => (-std::f64::consts::PI, std::f64::consts::PI),
                    };
                    ChairJointKind::Revolute {
                        axis: j.axis,
                        lower,
                        upper,
                    }
                }
                (kind, _) => {
                    return Err(GeometryError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: kind.as_str().to_string(),
                    })
                }
            };
            joints.push(ChairJoint {
                name: j.name.clone(),
                parent: model.link_name(j.parent).to_string(),
                child: model.link_name(j.child).to_string(),
                origin: j.origin,
                kind,
            });
        }
        ChairGeometry::new(model.link_name(model.root_link()), &joints, tags)
    }

    /// [`Self::from_model`] from a chair URDF file.
    pub fn from_urdf_file(path: impl AsRef<Path>, tags: &[TagSpec]) -> Result<Self, GeometryError> {
        let model = RobotModel::from_urdf_file(path.as_ref())
            .map_err(|e| GeometryError::Model(e.to_string()))?;
        Self::from_model(&model, tags)
    }
}
