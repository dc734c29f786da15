//! The robot and object model of the multi-step manipulation planner.
//!
//! Everything downstream (planner, estimator, simulator, executor) stands on this crate:
//! URDF loading into a kinematic tree, forward kinematics, Jacobians, inverse kinematics,
//! collision geometry and queries, grasp sets and scene files.

pub mod grasps;
pub mod scene;
