//! Error types of the estimator.

use thiserror::Error;

/// Errors while building a [`crate::ChairGeometry`] from a chair description and tag placements.
#[derive(Debug, Error, Clone, PartialEq)]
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
    /// A joint names a parent link that is neither the base nor the child of another joint.
    #[error("joint `{joint}`: parent link `{parent}` is not connected to the base link `{base}`")]
    Disconnected {
        /// The joint name.
        joint: String,
        /// Its parent link.
        parent: String,
        /// The base link of the chair.
        base: String,
    },
    /// Two joints have the same child link.
    #[error("link `{0}` is the child of more than one joint")]
    DuplicateChild(String),
    /// The chair must have exactly one independent revolute joint (the chair angle).
    #[error("the chair must have exactly one independent revolute joint, found {0}")]
    IndependentJointCount(usize),
    /// A mimic joint follows a joint other than the chair's independent joint.
    #[error(
        "mimic joint `{joint}` follows `{leader}`, which is not the chair's independent joint"
    )]
    BadMimicLeader {
        /// The mimic joint.
        joint: String,
        /// The joint it follows.
        leader: String,
    },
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
    /// A pose, axis or limit is NaN or infinite, or an axis is zero.
    #[error("{what}: not finite or degenerate")]
    NonFinite {
        /// Which value.
        what: String,
    },
    /// The chair model could not be read or queried.
    #[error("chair model: {0}")]
    Model(String),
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
