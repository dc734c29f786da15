//! The chair estimator: the folding chair's base pose and joint angle from fiducial-tag
//! detections.
//!
//! Where it sits in the pipeline:
//!
//! ```text
//! tag detections (camera / sim) ──▶ estimator ──▶ ChairEstimate ──▶ executor, planner
//! ```
//!
//! - [`ChairGeometry`] describes the chair: links, the one independent revolute joint (the
//!   chair angle), mimic joints that follow it, and the tags' placements on the links. It is
//!   built from the chair URDF (through `model`) and the scene's tag placements.
//! - [`Estimator::estimate`] turns one frame of detections into a [`Measurement`]: per link
//!   a fused pose (quaternion averaging with sign alignment, weighted mean translation), the
//!   relative rotation across each joint projected in quaternion space onto the rotations
//!   about the joint axis ([`project_onto_axis`]), the base pose, a residual, per-tag outcomes
//!   and flags. Invalid, unknown, duplicated and outlying detections are rejected per tag.
//!   The call does not allocate.
//! - [`AngleFilter`] filters the angle and its rate over time (constant-rate Kalman filter
//!   with gating), counts rejections, and produces the published [`ChairEstimate`] with a
//!   confidence; it goes stale when measurements stop. Time is passed in.
//! - [`synthetic`] makes detections from a known chair state with noise, for tests,
//!   benchmarks and the simulator.
//!
//! The method and formats are documented in `docs/ESTIMATOR.md`.

pub mod detection;
pub mod error;
pub mod filter;
pub mod frame;
pub mod geometry;
pub mod model_adapter;
pub mod offline;
pub mod synthetic;

pub use detection::{Detection, Uncertainty};
pub use error::{EstimateError, GeometryError};
pub use filter::{AngleFilter, ChairEstimate, FilterConfig, FilterCounters, UpdateOutcome};
pub use frame::{
    project_onto_axis, Estimator, EstimatorConfig, Flags, JointMeasurement, Measurement,
    TagOutcome, TagRejection, TagStatus, MAX_DETECTIONS,
};
pub use geometry::{
    ChairGeometry, ChairJoint, ChairJointKind, ChairLink, JointGeometry, LinkMotion, TagGeometry,
    TagSpec, MAX_LINKS,
};
