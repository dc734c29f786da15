//! The executor of the multi-step manipulation planner (filled by a later issue).
//!
//! Its place in the pipeline: it receives a `Plan` from the planner, time-parameterises each
//! step with Ruckig (jerk-limited), streams joint and gripper commands to the robot (or the
//! simulator) from a fixed-rate loop, monitors divergence (tracking error, chair estimate
//! against the chair state the plan expects, failed grasps), and on divergence stops the arms
//! and asks the planner for a new plan from the fresh chair estimate.
//!
//! Nothing is implemented here yet: the crate exists so that the workspace has the layout of
//! `docs/ARCHITECTURE.md`. The planner's `Plan` type already carries everything the executor
//! will need (every step's full joint path for both arms and the chair angle along it).
