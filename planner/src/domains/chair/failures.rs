//! Why the chair domain refused a request ([`ChairRequestError`]) and why its checks failed
//! during a search ([`Why`], counted in a [`FailureLog`]).
//!
//! The search's inner loop only records a [`Why`] (indices, a part pair, angles in
//! hundredths of a radian); nothing is formatted until the failure is explained
//! ([`crate::Domain::explain_failure`]), with the arm, grasp and part names.

use std::collections::HashMap;

use model::collision::Part;

use super::ChairDomain;
use crate::stance::GraspId;

/// Why the chair domain refuses a request (an invalid start or goal, or a goal no grasp pair
/// can hold).
#[derive(Debug, thiserror::Error)]
pub enum ChairRequestError {
    /// A continuous chair joint needs finite start and goal angles to set its range.
    #[error("start and goal chair angles must be finite")]
    NonFiniteAngles,
    /// The goal is outside the chair joint's range.
    #[error("goal chair angle {goal} rad is outside the {joint} range [{lower}, {upper}]")]
    GoalOutOfRange {
        /// The goal (rad).
        goal: f64,
        /// The chair joint.
        joint: String,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// The start state is not as wide as the domain's states.
    #[error("start state must have {robot} arm values, 1 chair value and {grippers} grippers")]
    StartShape {
        /// Arm values expected.
        robot: usize,
        /// Grippers expected.
        grippers: usize,
    },
    /// The start chair angle is outside the chair joint's range.
    #[error("start chair angle {angle} rad is outside the {joint} range [{lower}, {upper}]")]
    StartOutOfRange {
        /// The start angle (rad).
        angle: f64,
        /// The chair joint.
        joint: String,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// An arm's start posture is off its joint limits.
    #[error("start posture of the {arm} arm: {source}")]
    StartPosture {
        /// The arm.
        arm: String,
        /// What the model said.
        #[source]
        source: model::ModelError,
    },
    /// The start stance holds a grasp the grasp set does not have.
    #[error("start stance: the {arm} arm holds unknown grasp {grasp}")]
    UnknownStartGrasp {
        /// The arm.
        arm: String,
        /// The grasp index.
        grasp: GraspId,
    },
    /// The start state collides.
    #[error("start state is in collision: {first} with {second}")]
    StartInCollision {
        /// One part.
        first: String,
        /// The other.
        second: String,
    },
    /// A free arm starts closer to the chair than the motion margin: no motion from there can
    /// be certified (a chair knocked against the arm, short of touching it).
    #[error("start state has {first} {distance_mm:.1} mm from {second}, within the {margin_mm:.1} mm every certified motion keeps")]
    StartNearChair {
        /// The arm's part.
        first: String,
        /// The chair's part.
        second: String,
        /// Their distance (mm).
        distance_mm: f64,
        /// The motion margin (mm).
        margin_mm: f64,
    },
    /// No pair of grasps on two links a moving joint joins is reachable at the goal.
    #[error("no pair of grasps on two links joined by a moving joint can be held by the two arms at the goal angle {goal:.3} rad (IK): the grasp set cannot do it")]
    NoGoalGrasps {
        /// The goal (rad).
        goal: f64,
    },
}

/// An angle in hundredths of a radian (the resolution failures are told apart at).
pub(crate) fn centi(angle: f64) -> i64 {
    (angle * 100.0).round() as i64
}

/// Why a check of the chair domain failed (a key of the failure log).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Why {
    /// IK finds no solution of an arm for a grasp at an angle (centi-rad).
    Unreachable {
        arm: usize,
        grasp: GraspId,
        angle: i64,
    },
    /// Every IK solution of a grasp collides.
    GraspCollides {
        arm: usize,
        grasp: GraspId,
        angle: i64,
        parts: (Part, Part),
    },
    /// Backing off from a grasp collides.
    RetreatCollides { grasp: GraspId },
    /// No pre-grasp posture for a grasp.
    NoPregrasp { grasp: GraspId },
    /// The pre-grasp posture collides.
    PregraspCollides { grasp: GraspId },
    /// The approach to a grasp collides.
    ApproachCollides { grasp: GraspId },
    /// RRT-Connect found no path to a grasp's pre-grasp posture.
    NoFreePath { grasp: GraspId },
    /// No retreat posture after a grasp.
    NoRetreat { grasp: GraspId },
    /// The retreat posture after a grasp collides.
    RetreatPostureCollides { grasp: GraspId },
    /// A closed-chain move with an arm that holds nothing.
    ArmHoldsNothing { arm: usize },
    /// A grasp without a target pose (its link has no pose).
    NoTarget { grasp: GraspId },
    /// Tracking IK loses a grasp along a closed-chain move.
    LosesGrasp {
        arm: usize,
        grasp: GraspId,
        angle: i64,
    },
    /// Tracking IK would jump (centi-rad) along a closed-chain move.
    Jumps {
        arm: usize,
        grasp: GraspId,
        jump: i64,
        angle: i64,
    },
    /// A closed-chain point collides.
    ChainCollides { parts: (Part, Part), angle: i64 },
    /// The motion between two closed-chain points cannot be certified; the closest pair and
    /// its distance in tenths of a millimetre.
    ChainMotion {
        from: i64,
        to: i64,
        closest: Option<(Part, Part, i64)>,
    },
}

/// Why closed-chain and grasp checks failed, for the failure report.
#[derive(Clone, Debug, Default)]
pub(crate) struct FailureLog {
    /// Counts by reason.
    pub(crate) reasons: HashMap<Why, u64>,
    /// Closest approach of the chair to the goal along any closed-chain move, and what stopped
    /// it there.
    pub(crate) best: Option<(f64, f64, Why)>,
}

impl FailureLog {
    /// Counts one failure.
    pub(crate) fn note(&mut self, why: Why) {
        *self.reasons.entry(why).or_default() += 1;
    }
}

impl ChairDomain {
    /// The text of a failure reason, with the arm, grasp and part names.
    pub(crate) fn describe(&self, why: &Why) -> String {
        let arm = |a: usize| self.setup.arm_name(a);
        let grasp = |g: GraspId| self.grasp_name_of(g);
        let part = |p: Part| self.collision.world.part_name(p);
        let rad = |c: i64| format!("{:.2}", c as f64 / 100.0);
        match *why {
            Why::Unreachable {
                arm: a,
                grasp: g,
                angle,
            } => format!(
                "IK: the {} arm cannot reach grasp {} at {} rad",
                arm(a),
                grasp(g),
                rad(angle)
            ),
            Why::GraspCollides {
                arm: a,
                grasp: g,
                angle,
                parts: (p, q),
            } => format!(
                "collision: grasp {} by the {} arm at {} rad hits {} with {}",
                grasp(g),
                arm(a),
                rad(angle),
                part(p),
                part(q)
            ),
            Why::RetreatCollides { grasp: g } => {
                format!("retreat from grasp {} collides", grasp(g))
            }
            Why::NoPregrasp { grasp: g } => {
                format!("IK: no pre-grasp posture for grasp {}", grasp(g))
            }
            Why::PregraspCollides { grasp: g } => {
                format!("pre-grasp posture of grasp {} collides", grasp(g))
            }
            Why::ApproachCollides { grasp: g } => {
                format!("approach to grasp {} collides", grasp(g))
            }
            Why::NoFreePath { grasp: g } => {
                format!("RRT-Connect found no free path to grasp {}", grasp(g))
            }
            Why::NoRetreat { grasp: g } => {
                format!("IK: no retreat posture from grasp {}", grasp(g))
            }
            Why::RetreatPostureCollides { grasp: g } => {
                format!("retreat posture from grasp {} collides", grasp(g))
            }
            Why::ArmHoldsNothing { arm: a } => format!("the {} arm holds nothing", arm(a)),
            Why::NoTarget { grasp: g } => format!("no target for grasp {g}"),
            Why::LosesGrasp {
                arm: a,
                grasp: g,
                angle,
            } => format!(
                "IK: the {} arm loses grasp {} at {} rad",
                arm(a),
                grasp(g),
                rad(angle)
            ),
            Why::Jumps {
                arm: a,
                grasp: g,
                jump,
                angle,
            } => format!(
                "IK: the {} arm would jump {} rad holding grasp {} at {} rad",
                arm(a),
                rad(jump),
                grasp(g),
                rad(angle)
            ),
            Why::ChainCollides {
                parts: (p, q),
                angle,
            } => format!(
                "collision: {} with {} at {} rad",
                part(p),
                part(q),
                rad(angle)
            ),
            Why::ChainMotion { from, to, closest } => {
                let close = match closest {
                    Some((p, q, tenth_mm)) => format!(
                        "{} is {:.1} mm from {}",
                        part(p),
                        tenth_mm as f64 / 10.0,
                        part(q)
                    ),
                    None => "no close pair".into(),
                };
                format!(
                    "collision: the motion from {} to {} rad cannot be certified ({close})",
                    rad(from),
                    rad(to)
                )
            }
        }
    }
}
