//! The robot and object model of the multi-step manipulation planner.
//!
//! Everything downstream (planner, estimator, simulator, executor) stands on this crate: a
//! URDF loaded with urdf-rs into a kinematic tree ([`RobotModel`]: fixed, revolute, continuous,
//! prismatic and mimic joints with their limits), forward kinematics of any link, serial
//! [`Chain`]s with geometric Jacobians, inverse kinematics ([`ik::IkSolver`]), collision
//! geometry and whole-world-state queries with an allowed-collision matrix that skips only pairs
//! that provably cannot touch, clearance and conservative-advancement queries
//! ([`collision::CollisionWorld`]), conservative bounds on link motion from the kinematic tree
//! ([`motion`]), grasp sets ([`grasps`]) and scene files ([`scene`]).
//!
//! Kinematics use nalgebra `f64` types throughout; parry3d's `f32` glam types appear only
//! inside [`collision`] and its narrow phase (`distance`: GJK in double precision over parry's
//! support maps, returning a proven lower bound), converted at one boundary ([`convert`]).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod arms;
pub mod collision;
pub mod convert;
mod distance;
pub mod error;
pub mod grasps;
pub mod ik;
pub mod kinematics;
pub mod lint;
pub mod math;
pub mod motion;
pub mod ranges;
pub mod scene;
pub mod tree;

pub use arms::{Arm, ArmError, ArmSpec};
pub use error::ModelError;
pub use kinematics::{Chain, MAX_CHAIN_DOF};
pub use tree::{
    pose_from_xyz_rpy, CollisionElement, Geometry, Joint, JointId, JointKind, JointLimits, Link,
    LinkId, Mimic, RobotModel, Variable,
};
