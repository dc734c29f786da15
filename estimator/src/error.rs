//! Error types of the estimator.

use thiserror::Error;

/// Errors while building a [`crate::ChairGeometry`] from a chair description and tag placements.
#[derive(Debug, Error)]
pub enum GeometryError {
    /// A tag placement names a link the chair does not have.
    #[error("tag {tag}: link `{link}` is not a link of the chair")]
    UnknownTagLink {
        /// The tag id.
        tag: u32,
        /// The link name given for it.
        link: String,
    },
    /// Two tag placements share one id.
    #[error("tag id {0} is placed twice")]
    DuplicateTagId(u32),
    /// The chair must have exactly one independent joint variable (the chair angle).
    #[error(
        "the chair must have exactly one independent revolute joint, found {0} joint variables"
    )]
    IndependentJointCount(usize),
    /// A joint kind the estimator cannot handle (prismatic, floating, ...).
    #[error("joint `{joint}`: kind {kind} is not supported by the estimator")]
    UnsupportedJoint {
        /// The joint name.
        joint: String,
        /// The kind, as text.
        kind: String,
    },
    /// More tags or links than the fixed capacities allow.
    #[error("{what}: {count} exceeds the capacity {max}")]
    Capacity {
        /// What overflowed.
        what: &'static str,
        /// How many there are.
        count: usize,
        /// The capacity.
        max: usize,
    },
    /// A pose or size is NaN, infinite or degenerate.
    #[error("{what}: not finite or degenerate")]
    NonFinite {
        /// Which value.
        what: String,
    },
    /// The chair model could not be read or queried.
    #[error("chair model: {0}")]
    Model(#[from] model::ModelError),
}

/// Errors of one estimate (one frame of detections). Per-tag problems (unknown id, NaN, ...)
/// are not errors: the tag is rejected and reported in [`crate::Measurement::tags`]; an error
/// is returned only when what remains cannot give a trustworthy estimate.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EstimateError {
    /// The camera pose is NaN, infinite or has a non-unit rotation.
    #[error("camera pose is not finite or its rotation is not a unit quaternion")]
    InvalidCameraPose,
    /// More detections than [`crate::MAX_DETECTIONS`].
    #[error("{count} detections exceed the capacity of {max} per estimate")]
    TooManyDetections {
        /// Number of detections passed in.
        count: usize,
        /// The capacity.
        max: usize,
    },
    /// No detection survived validation.
    #[error("none of the {detections} detections is usable (see the per-tag rejections)")]
    NoUsableDetections {
        /// Number of detections passed in.
        detections: usize,
    },
    /// No pair of links joined by the chair joint (or a mimic of it) has usable tags on both
    /// sides, so the angle cannot be measured.
    #[error("chair angle unobservable: no joint has usable tags on both of its links (links without usable tags: {missing})")]
    AngleUnobservable {
        /// Comma-separated names of the chair links without usable tags.
        missing: String,
    },
    /// The detections disagree so much that no consistent chair state explains two of them.
    #[error(
        "no consistent chair state: the largest agreeing set has {inliers} of {usable} usable tags"
    )]
    NoConsensus {
        /// Size of the best agreeing set.
        inliers: usize,
        /// Number of usable tags.
        usable: usize,
    },
}
