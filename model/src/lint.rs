//! Problems in a model that loads but that a user should hear about: collision meshes this
//! crate cannot use, joints that cannot move, mimic joints driven out of their own limits.

use crate::tree::{Geometry, JointKind, RobotModel};

/// How serious a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    /// The model works but something is lost (e.g. a mesh without a collision shape).
    Warning,
    /// Worth knowing, nothing is lost.
    Note,
}

impl Severity {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Warning => "warning",
            Severity::Note => "note",
        }
    }
}

/// One problem found in a loaded model.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// How serious.
    pub severity: Severity,
    /// The link or joint concerned.
    pub subject: String,
    /// What is wrong.
    pub message: String,
}

/// Every problem found in `model`.
pub fn lint(model: &RobotModel) -> Vec<Problem> {
    let mut out = Vec::new();
    for link in model.links() {
        for c in &link.collisions {
            if let Geometry::Mesh { filename } = &c.geometry {
                out.push(Problem {
                    severity: Severity::Warning,
                    subject: link.name.clone(),
                    message: format!(
                        "collision mesh `{filename}` is not loaded; the link has no collision shape \
                         for it (use primitive shapes)"
                    ),
                });
            }
        }
    }
    for j in model.joints() {
        if j.kind == JointKind::Fixed {
            continue;
        }
        if let Some(l) = j.limits {
            if l.velocity == 0.0 && j.mimic.is_none() {
                out.push(Problem {
                    severity: Severity::Warning,
                    subject: j.name.clone(),
                    message: "velocity limit is 0: a time-parameterised path cannot move it".into(),
                });
            }
            if matches!(j.kind, JointKind::Revolute | JointKind::Prismatic) && l.lower == l.upper {
                out.push(Problem {
                    severity: Severity::Warning,
                    subject: j.name.clone(),
                    message: format!(
                        "lower and upper limit are both {}: the joint cannot move",
                        l.lower
                    ),
                });
            }
        }
        if let (Some(m), Some(own)) = (j.mimic, j.limits) {
            if let Some(lead) = model.joints()[m.leader.0].limits {
                let a = m.multiplier * lead.lower + m.offset;
                let b = m.multiplier * lead.upper + m.offset;
                let (lo, hi) = (a.min(b), a.max(b));
                if lo.is_finite()
                    && hi.is_finite()
                    && (lo < own.lower - 1e-9 || hi > own.upper + 1e-9)
                {
                    out.push(Problem {
                        severity: Severity::Note,
                        subject: j.name.clone(),
                        message: format!(
                            "its leader drives it over [{lo:.4}, {hi:.4}], beyond its own limits \
                             [{:.4}, {:.4}]",
                            own.lower, own.upper
                        ),
                    });
                }
            }
        }
    }
    out
}
