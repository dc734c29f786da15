//! The chair estimator: the folding chair's base pose and joint angle from fiducial-tag
//! detections.
//!
//! Where it sits in the pipeline:
//!
//! ```text
//! tag detections (camera / sim) ──▶ estimator ──▶ ChairEstimate ──▶ executor, planner
//! ```
//!
//! - [`ChairGeometry`] describes the chair on `model`'s kinematic tree of the chair URDF: its
//!   rigid bodies, the one independent revolute joint (the chair angle), mimic joints that
//!   follow it, the tags' placements, and the body pairs that measure the angle in closed form.
//! - [`Estimator::estimate`] turns one frame of detections into a [`Measurement`]: a
//!   closed-form start (per-body fused poses, the relative rotation of each body pair
//!   projected in quaternion space onto the rotations about its axis, [`project_onto_axis`]),
//!   then a robust joint fit of angle and base pose to every inlier tag whose inverse normal
//!   matrix gives the [`Covariance`]; chi-square gates with each detection's own uncertainty,
//!   per-tag outcomes and flags. Invalid, unknown, duplicated and outlying detections are
//!   rejected per tag. The call does not allocate.
//! - [`AngleFilter`] filters the angle and its rate over time (constant-rate Kalman filter
//!   with gating), counts rejections, and produces the published [`ChairEstimate`] with a
//!   confidence; it goes stale when measurements stop. Time is passed in.
//! - [`synthetic`] makes detections from a known chair state with noise, for tests,
//!   benchmarks and the simulator, through `model`'s forward kinematics (not this crate's).
//! - [`ipc`] converts the wire messages (`TagDetections` in, `ChairEstimate` out) and
//!   [`node`] is the `estimator` process loop over iceoryx2 (a `WaitSet` on the frames).
//! - [`offline`] runs the estimator and the filter over an observations file and scores it
//!   against the truth it may carry.
//!
//! The method and formats are documented in `docs/ESTIMATOR.md`.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod detection;
pub mod error;
pub mod filter;
pub mod frame;
pub mod geometry;
pub mod ipc;
pub mod node;
pub mod offline;
pub mod synthetic;

pub use detection::{Detection, Uncertainty};
pub use error::{EstimateError, GeometryError};
pub use filter::{AngleFilter, ChairEstimate, FilterConfig, FilterCounters, UpdateOutcome};
pub use frame::{
    project_onto_axis, Covariance, Estimator, EstimatorConfig, Flags, JointMeasurement,
    Measurement, TagOutcome, TagRejection, TagStatus, MAX_DETECTIONS,
};
pub use geometry::{
    BodyMotion, ChairGeometry, ChairLink, JointGeometry, LinkPair, TagGeometry, TagSpec, MAX_LINKS,
};
