//! Every message capacity of the system, in one place.
//!
//! Project rule: *message capacities come from `ipc_types`*. Other crates size their buffers
//! from these constants instead of repeating numbers. Changing any of them changes the memory
//! layout of the messages, so it must come with a bump of [`crate::SCHEMA_VERSION`].

/// Largest number of robot joints in a [`crate::JointState`] / [`crate::JointCommand`].
///
/// The PR2 as modelled here uses 15 (two 7-DOF arms and the torso); 32 leaves room for the
/// head, the grippers' joints or another robot without a schema change.
pub const MAX_JOINTS: usize = 32;

/// Largest number of tag detections in one camera frame ([`crate::TagDetections`]).
pub const MAX_TAGS_PER_FRAME: usize = 32;

/// Largest number of grippers in [`crate::GripperCommand`] / [`crate::GripperState`] and in a
/// [`crate::PlanRequest`]'s stance (the PR2 has 2).
pub const MAX_GRIPPERS: usize = 4;

/// Largest number of steps in one [`crate::Plan`].
pub const MAX_PLAN_STEPS: usize = 64;

/// Largest number of path points (rows), summed over all steps of one [`crate::Plan`].
///
/// The planner densifies free paths at about 0.02 rad, so a fold of a dozen steps uses a
/// few hundred to a couple of thousand points; a planner with more must decimate or fail.
pub const MAX_PLAN_POINTS: usize = 4096;

/// Largest number of robot joints a [`crate::Plan`] row carries.
pub const MAX_PLANNED_JOINTS: usize = MAX_JOINTS;

/// Values per [`crate::Plan`] row: the planned joints then the chair angle.
pub const PLAN_ROW_LEN: usize = MAX_PLANNED_JOINTS + 1;

/// Longest instance prefix accepted by [`crate::ServiceNames::new`]. Not a message capacity:
/// it is defined with the service names it depends on ([`crate::names`]) and re-exported here
/// so existing users keep finding it.
pub use crate::names::MAX_INSTANCE_PREFIX_LEN;

/// Tolerance on the norm of a quaternion received in a message: `| |q| - 1 | <= 1e-3`.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;
