//! The robot's arms, described once: which chain each arm is, which links are its hand, which
//! joint is its gripper and what its open and closed values are.
//!
//! Everything that needs to know "the left arm" (the planner's IK and grasp allowances, the
//! validator, the executor's joint ids, the simulator's grippers) reads an [`Arm`] resolved from
//! an [`ArmSpec`] of the scene file (`[[robot.arms]]`), so no library names a robot's links.
//!
//! The hand is one definition: the hand's root link and every link below it in the tree (for the
//! PR2, the palm, the tool frame and the four finger links).

use serde::Deserialize;
use thiserror::Error;

use crate::collision::{Allowances, Part};
use crate::kinematics::Chain;
use crate::tree::{JointKind, LinkId, RobotModel};
use crate::ModelError;

/// One arm as the scene file writes it (`[[robot.arms]]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// The arm's name, used in plans and on the command line (`left`, `right`).
    pub name: String,
    /// The link the arm's chain starts from (for IK targets and closed-chain steps).
    pub base: String,
    /// The tool frame at the end of the chain: grasp poses are poses of this link.
    pub tip: String,
    /// The hand's root link: it and every link below it are the hand (the links that may touch
    /// a grasped link).
    pub hand: String,
    /// The gripper's driving joint (a variable of the robot; its mimic followers move with it).
    pub gripper_joint: String,
    /// The gripper joint's value when fully open.
    pub gripper_open: f64,
    /// The gripper joint's value when fully closed on nothing.
    pub gripper_closed: f64,
    /// The distance between the fingers (m) when fully open; the opening of a gripper command
    /// maps linearly from `gripper_closed` (0 m) to `gripper_open` (this value).
    pub max_opening: f64,
}

/// Why an [`ArmSpec`] does not fit the robot it is resolved against.
#[derive(Debug, Error)]
pub enum ArmError {
    /// A link or joint named by the spec is not in the robot, or the chain cannot be cut.
    #[error("arm `{arm}`: {source}")]
    Model {
        /// The arm.
        arm: String,
        /// What the model said.
        #[source]
        source: ModelError,
    },
    /// The tip is not below the hand's root, or the hand is not below the chain's base.
    #[error("arm `{arm}`: {what}")]
    Layout {
        /// The arm.
        arm: String,
        /// What is wrong, naming the links.
        what: String,
    },
    /// The gripper values are not finite, outside the gripper joint's limits, or equal.
    #[error("arm `{arm}`: gripper joint `{joint}`: {what}")]
    Gripper {
        /// The arm.
        arm: String,
        /// The gripper joint.
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// Two arms share a name or a joint.
    #[error("arms `{first}` and `{second}` {what}")]
    Overlap {
        /// The first arm.
        first: String,
        /// The second arm.
        second: String,
        /// What they share.
        what: String,
    },
}

/// An [`ArmSpec`] resolved against a robot: its chain, hand links and gripper variable.
#[derive(Debug, Clone)]
pub struct Arm {
    spec: ArmSpec,
    chain: Chain,
    hand_links: Vec<LinkId>,
    base: LinkId,
    tip: LinkId,
    shoulder: LinkId,
    gripper_variable: usize,
}

impl ArmSpec {
    /// Resolves the spec against `robot`, checking every name and value it gives.
    pub fn resolve(&self, robot: &RobotModel) -> Result<Arm, ArmError> {
        let model = |source| ArmError::Model {
            arm: self.name.clone(),
            source,
        };
        let chain = robot.chain(&self.base, &self.tip).map_err(model)?;
        let tip = robot.link_id(&self.tip).map_err(model)?;
        let hand = robot.link_id(&self.hand).map_err(model)?;
        let hand_links = robot.subtree(hand);
        if !hand_links.contains(&tip) {
            return Err(ArmError::Layout {
                arm: self.name.clone(),
                what: format!("tip `{}` is not part of hand `{}`", self.tip, self.hand),
            });
        }
        let base = robot.link_id(&self.base).map_err(model)?;
        if hand_links.contains(&base) {
            return Err(ArmError::Layout {
                arm: self.name.clone(),
                what: format!("base `{}` lies inside hand `{}`", self.base, self.hand),
            });
        }
        let gripper_variable = robot.variable_index(&self.gripper_joint).map_err(model)?;
        let joint = robot.joint_by_name(&self.gripper_joint).map_err(model)?;
        let gripper = |what: String| ArmError::Gripper {
            arm: self.name.clone(),
            joint: self.gripper_joint.clone(),
            what,
        };
        if joint.kind == JointKind::Fixed {
            return Err(gripper("is fixed".into()));
        }
        let limits = robot.variables()[gripper_variable].limits;
        for (what, v) in [("open", self.gripper_open), ("closed", self.gripper_closed)] {
            if !v.is_finite() || !limits.contains(v, 1e-9) {
                return Err(gripper(format!(
                    "{what} value {v} is outside its limits [{}, {}]",
                    limits.lower, limits.upper
                )));
            }
        }
        if self.gripper_open == self.gripper_closed {
            return Err(gripper("open and closed values are equal".into()));
        }
        if !(self.max_opening.is_finite() && self.max_opening > 0.0 && self.max_opening < 1.0) {
            return Err(gripper(format!(
                "max_opening {} m is outside (0, 1) m",
                self.max_opening
            )));
        }
        if chain.variable_indices().contains(&gripper_variable) {
            return Err(gripper("is one of the arm's chain joints".into()));
        }
        // The shoulder: the link the chain's first moving joint carries (a point that joint's
        // motion does not move, for a cheap reach test from the base).
        let path = robot.path(base, tip).map_err(model)?;
        let shoulder = path
            .iter()
            .map(|j| &robot.joints()[j.0])
            .find(|j| j.kind != JointKind::Fixed)
            .map(|j| j.child)
            .ok_or_else(|| ArmError::Layout {
                arm: self.name.clone(),
                what: format!(
                    "no moving joint between base `{}` and tip `{}`",
                    self.base, self.tip
                ),
            })?;
        Ok(Arm {
            spec: self.clone(),
            chain,
            hand_links,
            base,
            tip,
            shoulder,
            gripper_variable,
        })
    }
}

/// Resolves every arm of a robot, checking that no two share a name or a joint.
pub fn resolve_arms(specs: &[ArmSpec], robot: &RobotModel) -> Result<Vec<Arm>, ArmError> {
    let arms = specs
        .iter()
        .map(|s| s.resolve(robot))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, a) in arms.iter().enumerate() {
        for b in &arms[i + 1..] {
            let overlap = |what: String| ArmError::Overlap {
                first: a.name().to_string(),
                second: b.name().to_string(),
                what,
            };
            if a.name() == b.name() {
                return Err(overlap("have the same name".into()));
            }
            if let Some(v) = a
                .joint_variables()
                .iter()
                .find(|v| b.joint_variables().contains(v))
            {
                return Err(overlap(format!(
                    "share joint `{}`",
                    robot.variables()[*v].name
                )));
            }
            if a.gripper_variable == b.gripper_variable {
                return Err(overlap(format!(
                    "share gripper joint `{}`",
                    a.spec.gripper_joint
                )));
            }
        }
    }
    Ok(arms)
}

impl Arm {
    /// The arm's name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// The spec it was resolved from.
    pub fn spec(&self) -> &ArmSpec {
        &self.spec
    }

    /// The serial chain from the base to the tool frame.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The tool frame link.
    pub fn tip(&self) -> LinkId {
        self.tip
    }

    /// The chain's base link (IK targets are poses in its frame).
    pub fn base(&self) -> LinkId {
        self.base
    }

    /// The link the chain's first moving joint carries (for the PR2, the shoulder pan link):
    /// its origin stays put whatever that joint does, so reach is measured from it.
    pub fn shoulder(&self) -> LinkId {
        self.shoulder
    }

    /// The hand's links: its root and every link below it.
    pub fn hand_links(&self) -> &[LinkId] {
        &self.hand_links
    }

    /// Whether `link` is part of the hand.
    pub fn is_hand_link(&self, link: LinkId) -> bool {
        self.hand_links.contains(&link)
    }

    /// Lets the hand touch `object_link` (an object link it holds, or is approaching or
    /// leaving): every hand link against it.
    pub fn allow_hand_contact(&self, object_link: LinkId, allow: &mut Allowances) {
        for &l in &self.hand_links {
            allow.allow(Part::Robot(l), Part::Object(object_link));
        }
    }

    /// The robot variables of the arm's chain, base to tip.
    pub fn joint_variables(&self) -> &[usize] {
        self.chain.variable_indices()
    }

    /// The robot variable of the gripper joint.
    pub fn gripper_variable(&self) -> usize {
        self.gripper_variable
    }

    /// The gripper joint value for a finger opening (m), clamped to the gripper's range.
    pub fn gripper_value(&self, opening: f64) -> f64 {
        let s = (opening / self.spec.max_opening).clamp(0.0, 1.0);
        self.spec.gripper_closed + s * (self.spec.gripper_open - self.spec.gripper_closed)
    }

    /// The finger opening (m) for a gripper joint value.
    pub fn opening(&self, gripper_value: f64) -> f64 {
        let s = (gripper_value - self.spec.gripper_closed)
            / (self.spec.gripper_open - self.spec.gripper_closed);
        s.clamp(0.0, 1.0) * self.spec.max_opening
    }
}

/// The allowances of a set of grasps: each arm's hand may touch the object link it holds (the
/// one place that says which robot links may touch a held link).
pub fn grasp_allowances<'a>(holds: impl IntoIterator<Item = (&'a Arm, LinkId)>) -> Allowances {
    let mut allow = Allowances::none();
    for (arm, link) in holds {
        arm.allow_hand_contact(link, &mut allow);
    }
    allow
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pr2() -> RobotModel {
        let path = format!("{}/../assets/pr2.urdf", env!("CARGO_MANIFEST_DIR"));
        RobotModel::from_urdf_file(path).expect("the project's PR2 loads")
    }

    fn left() -> ArmSpec {
        ArmSpec {
            name: "left".into(),
            base: "torso_lift_link".into(),
            tip: "l_gripper_tool_frame".into(),
            hand: "l_gripper_palm_link".into(),
            gripper_joint: "l_gripper_l_finger_joint".into(),
            gripper_open: 0.548,
            gripper_closed: 0.0,
            max_opening: 0.09,
        }
    }

    #[test]
    fn resolves_chain_hand_and_gripper() {
        let robot = pr2();
        let arm = left().resolve(&robot).unwrap();
        assert_eq!(arm.chain().dof(), 7);
        let names: Vec<&str> = arm
            .hand_links()
            .iter()
            .map(|l| robot.link_name(*l))
            .collect();
        assert_eq!(
            names.len(),
            6,
            "palm, tool frame, four finger links: {names:?}"
        );
        assert!(names.iter().all(|n| n.starts_with("l_gripper")));
        assert_eq!(
            robot.variables()[arm.gripper_variable()].name,
            "l_gripper_l_finger_joint"
        );
        assert_eq!(robot.link_name(arm.shoulder()), "l_shoulder_pan_link");
        assert_eq!(robot.link_name(arm.base()), "torso_lift_link");
        assert!((arm.opening(arm.gripper_value(0.03)) - 0.03).abs() < 1e-12);
        assert_eq!(arm.gripper_value(1.0), 0.548);
        let allow = grasp_allowances([(&arm, LinkId(0))]);
        for &l in arm.hand_links() {
            assert!(allow.allows(Part::Object(LinkId(0)), Part::Robot(l)));
        }
        assert!(!allow.allows(Part::Object(LinkId(0)), Part::Robot(arm.base())));
    }

    #[test]
    fn bad_specs_name_the_problem() {
        let robot = pr2();
        let mut s = left();
        s.tip = "nope".into();
        assert!(s.resolve(&robot).unwrap_err().to_string().contains("nope"));
        let mut s = left();
        s.hand = "r_gripper_palm_link".into();
        assert!(s
            .resolve(&robot)
            .unwrap_err()
            .to_string()
            .contains("not part of hand"));
        let mut s = left();
        s.gripper_open = 2.0;
        assert!(s
            .resolve(&robot)
            .unwrap_err()
            .to_string()
            .contains("outside"));
        let mut s = left();
        s.max_opening = 1e300;
        assert!(s
            .resolve(&robot)
            .unwrap_err()
            .to_string()
            .contains("max_opening"));
        let twice = [left(), left()];
        let e = resolve_arms(&twice, &robot).unwrap_err().to_string();
        assert!(e.contains("same name"), "{e}");
    }
}
