//! The estimator's boundary with the wire messages of `ipc_types`: a [`TagDetections`] frame
//! becomes the estimator's [`Detection`]s, and the filtered [`ChairEstimate`] becomes the wire
//! [`ipc_types::ChairEstimate`] that the executor and the planner read.
//!
//! Where it sits: the `estimator` process ([`crate::node`]) receives frames from the camera
//! (the simulator), converts them here, runs [`crate::Estimator::estimate`] and
//! [`crate::AngleFilter`], and publishes the conversion of the filter's estimate. Both
//! directions exist for each message so that round trips can be tested; the conversions into
//! the estimator's types do not allocate (the process calls them once per frame).

use ipc_types::{TagDetection, TagDetections};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::detection::{Detection, Uncertainty};
use crate::filter::{ChairEstimate, FilterCounters};
use crate::frame::{Flags, MAX_DETECTIONS};

/// Why an estimator value has no wire form.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WireError {
    /// The wire detection carries a relative weight or nothing; per-axis variances do not fit.
    #[error("tag {tag_id}: per-axis variances have no wire form (only a relative weight)")]
    Variances {
        /// The tag.
        tag_id: u32,
    },
    /// A weight must be positive and finite to be sent.
    #[error("tag {tag_id}: weight {weight} is not a positive finite number")]
    Weight {
        /// The tag.
        tag_id: u32,
        /// The weight.
        weight: f64,
    },
    /// More detections than a frame carries.
    #[error("{count} detections, a frame carries at most {capacity}")]
    TooMany {
        /// How many.
        count: usize,
        /// The capacity.
        capacity: usize,
    },
}

/// One wire detection as the estimator's [`Detection`]. The quaternion is passed as is (the
/// estimator rejects a non-unit one per tag); a weight becomes [`Uncertainty::Weight`].
pub fn detection_from_wire(d: &TagDetection) -> Detection {
    let [w, x, y, z] = d.orientation;
    Detection {
        tag_id: d.tag_id,
        translation: Vector3::from(d.position),
        rotation: Quaternion::new(w, x, y, z),
        uncertainty: match d.weight() {
            Some(weight) => Uncertainty::Weight(weight),
            None => Uncertainty::Default,
        },
    }
}

/// The used detections of a frame written into `out` (which holds [`MAX_DETECTIONS`], at
/// least a frame's capacity); returns how many. Allocation-free.
pub fn detections_from_wire(frame: &TagDetections, out: &mut [Detection; MAX_DETECTIONS]) -> usize {
    let used = frame.detections();
    let n = used.len().min(MAX_DETECTIONS);
    for (o, d) in out.iter_mut().zip(&used[..n]) {
        *o = detection_from_wire(d);
    }
    n
}

/// A detection as a wire detection (for cameras and tests that make [`Detection`]s).
pub fn detection_to_wire(d: &Detection) -> Result<TagDetection, WireError> {
    let q = d.rotation;
    let wire = TagDetection::new(d.tag_id, d.translation.into(), [q.w, q.i, q.j, q.k]);
    match d.uncertainty {
        Uncertainty::Default => Ok(wire),
        Uncertainty::Weight(weight) if weight.is_finite() && weight > 0.0 => {
            Ok(wire.with_weight(weight))
        }
        Uncertainty::Weight(weight) => Err(WireError::Weight {
            tag_id: d.tag_id,
            weight,
        }),
        Uncertainty::Variances { .. } => Err(WireError::Variances { tag_id: d.tag_id }),
    }
}

/// A frame of detections captured at `stamp` as a wire frame.
pub fn frame_to_wire(
    stamp: f64,
    camera_id: u32,
    detections: &[Detection],
) -> Result<TagDetections, WireError> {
    let capacity = ipc_types::capacity::MAX_TAGS_PER_FRAME;
    if detections.len() > capacity {
        return Err(WireError::TooMany {
            count: detections.len(),
            capacity,
        });
    }
    let mut frame = TagDetections::new(stamp, camera_id);
    for d in detections {
        // within capacity (checked above), so `push` cannot fail
        if frame.push(detection_to_wire(d)?).is_err() {
            unreachable!("the count was checked against the capacity");
        }
    }
    Ok(frame)
}

/// The tag counts of the last frame, which the wire estimate carries beside the filter's
/// state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TagCounts {
    /// Tags used in the last accepted measurement.
    pub used: u32,
    /// Tags rejected in the last frame.
    pub rejected: u32,
}

/// The filter's estimate written into a wire estimate (header untouched: the publisher stamps
/// the version and the sequence; `header.stamp` is the estimate's time).
///
/// A filter never initialised has no angle (NaN in the filter's state is possible only before
/// the first measurement): the wire gets angle 0, rate 0 and confidence 0, flagged stale, with
/// an infinite age, as `ChairEstimate::default` has it.
pub fn estimate_to_wire(e: &ChairEstimate, tags: TagCounts, out: &mut ipc_types::ChairEstimate) {
    let finite_or = |v: f64, d: f64| if v.is_finite() { v } else { d };
    out.header.stamp = finite_or(e.time, 0.0);
    let t = e.base_pose.translation.vector;
    let q = e.base_pose.rotation.quaternion();
    let pose_ok = t.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite());
    if pose_ok {
        out.base_position = [t.x, t.y, t.z];
        out.base_orientation = [q.w, q.i, q.j, q.k];
    } else {
        out.base_position = [0.0; 3];
        out.base_orientation = [1.0, 0.0, 0.0, 0.0];
    }
    let known = e.angle.is_finite() && e.rate.is_finite();
    out.angle = if known { e.angle } else { 0.0 };
    out.angle_rate = if known { e.rate } else { 0.0 };
    out.angle_std = if e.angle_std.is_finite() && e.angle_std >= 0.0 {
        e.angle_std
    } else {
        f64::MAX
    };
    out.residual = if e.residual.is_finite() && e.residual >= 0.0 {
        e.residual
    } else {
        0.0
    };
    out.confidence = if known {
        finite_or(e.confidence, 0.0).clamp(0.0, 1.0)
    } else {
        0.0
    };
    out.age = if e.age.is_nan() || e.age < 0.0 {
        f64::INFINITY
    } else {
        e.age
    };
    out.flags = e.flags.0;
    out.tags_used = tags.used;
    out.tags_rejected = tags.rejected;
    out.stale = u8::from(e.stale || !known);
    out.reserved = [0; 3];
}

/// A wire estimate as the estimator's [`ChairEstimate`] (the filter's counters and its `still`
/// hypothesis are not on the wire: they come back zero and false) and the tag counts it
/// carries.
pub fn estimate_from_wire(m: &ipc_types::ChairEstimate) -> (ChairEstimate, TagCounts) {
    let [w, x, y, z] = m.base_orientation;
    let base_pose = Isometry3::from_parts(
        Translation3::from(Vector3::from(m.base_position)),
        UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
    );
    (
        ChairEstimate {
            time: m.header.stamp,
            angle: m.angle,
            rate: m.angle_rate,
            angle_std: m.angle_std,
            still: false,
            base_pose,
            residual: m.residual,
            flags: Flags(m.flags),
            confidence: m.confidence,
            stale: m.is_stale(),
            age: m.age,
            counters: FilterCounters::default(),
        },
        TagCounts {
            used: m.tags_used,
            rejected: m.tags_rejected,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detection(id: u32, uncertainty: Uncertainty) -> Detection {
        let rot = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        Detection {
            tag_id: id,
            translation: Vector3::new(0.1, -0.2, 1.3),
            rotation: *rot.quaternion(),
            uncertainty,
        }
    }

    #[test]
    fn detections_round_trip_through_a_wire_frame() {
        let dets = [
            detection(3, Uncertainty::Default),
            detection(7, Uncertainty::Weight(2.5)),
        ];
        let frame = frame_to_wire(1.25, 0, &dets).unwrap();
        frame.validate().unwrap();
        assert_eq!(frame.header.stamp, 1.25);
        let mut out = [detection(0, Uncertainty::Default); MAX_DETECTIONS];
        let n = detections_from_wire(&frame, &mut out);
        assert_eq!(&out[..n], &dets[..]);
    }

    #[test]
    fn what_the_wire_cannot_carry_is_refused() {
        let v = Uncertainty::Variances {
            translation: 1e-4,
            rotation: 1e-3,
        };
        assert_eq!(
            detection_to_wire(&detection(4, v)),
            Err(WireError::Variances { tag_id: 4 })
        );
        assert!(matches!(
            detection_to_wire(&detection(5, Uncertainty::Weight(-1.0))),
            Err(WireError::Weight { tag_id: 5, .. })
        ));
        let many = vec![detection(1, Uncertainty::Default); 33];
        assert!(matches!(
            frame_to_wire(0.0, 0, &many),
            Err(WireError::TooMany { count: 33, .. })
        ));
    }

    fn estimate() -> ChairEstimate {
        ChairEstimate {
            time: 3.5,
            angle: 0.7,
            rate: -0.1,
            angle_std: 0.01,
            still: false,
            base_pose: Isometry3::from_parts(
                Translation3::new(0.8, 0.05, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 3.1),
            ),
            residual: 0.002,
            flags: Flags(Flags::OUTLIERS.0 | Flags::SINGLE_TAG_LINK.0),
            confidence: 0.9,
            stale: false,
            age: 0.03,
            counters: FilterCounters::default(),
        }
    }

    #[test]
    fn an_estimate_round_trips_and_validates() {
        let e = estimate();
        let counts = TagCounts {
            used: 5,
            rejected: 1,
        };
        let mut wire = ipc_types::ChairEstimate::default();
        estimate_to_wire(&e, counts, &mut wire);
        wire.validate().unwrap();
        let (back, c) = estimate_from_wire(&wire);
        assert_eq!(c, counts);
        assert_eq!(back.time, e.time);
        assert_eq!(back.angle, e.angle);
        assert_eq!(back.rate, e.rate);
        assert_eq!(back.angle_std, e.angle_std);
        assert_eq!(back.flags, e.flags);
        assert_eq!(back.confidence, e.confidence);
        assert_eq!(back.stale, e.stale);
        assert_eq!(back.age, e.age);
        assert!(
            (back.base_pose.translation.vector - e.base_pose.translation.vector).norm() < 1e-15
        );
        assert!(back.base_pose.rotation.angle_to(&e.base_pose.rotation) < 1e-12);
    }

    #[test]
    fn a_filter_never_initialised_is_sent_stale_and_valid() {
        let e = crate::AngleFilter::default().estimate(0.5);
        let mut wire = ipc_types::ChairEstimate::default();
        estimate_to_wire(&e, TagCounts::default(), &mut wire);
        wire.validate().unwrap();
        assert!(wire.is_stale());
        assert_eq!(wire.confidence, 0.0);
        assert_eq!(wire.age, f64::INFINITY);
    }
}
