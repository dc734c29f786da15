//! Camera and estimator messages: [`TagDetections`] (sim/camera → estimator) and
//! [`ChairEstimate`] (estimator → executor, planner).

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::capacity::MAX_TAGS_PER_FRAME;
use crate::check;
use crate::error::{Field, MessageError};
use crate::message::{impl_default, impl_message, used_slices, Header};
use crate::names::Topic;

/// One detected tag: its pose in the camera (optical) frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.TagDetection.v2")]
pub struct TagDetection {
    /// Tag id (the scene file's tag ids).
    pub tag_id: u32,
    /// 1 when `weight` is set, 0 when the receiver should use its default weight.
    pub has_weight: u8,
    /// Zero; explicit padding.
    pub reserved: [u8; 3],
    /// Tag origin in the camera frame (m).
    pub position: [f64; 3],
    /// Tag orientation in the camera frame, unit quaternion `[w, x, y, z]`.
    pub orientation: [f64; 4],
    /// Relative weight (> 0) when `has_weight == 1`, e.g. from the detector's decision margin.
    pub weight: f64,
}

impl TagDetection {
    /// A detection without a weight.
    pub const fn new(tag_id: u32, position: [f64; 3], orientation_wxyz: [f64; 4]) -> Self {
        Self {
            tag_id,
            has_weight: 0,
            reserved: [0; 3],
            position,
            orientation: orientation_wxyz,
            weight: 0.0,
        }
    }

    /// The same detection with a weight.
    pub const fn with_weight(mut self, weight: f64) -> Self {
        self.has_weight = 1;
        self.weight = weight;
        self
    }

    /// The weight, if set.
    pub fn weight(&self) -> Option<f64> {
        (self.has_weight == 1).then_some(self.weight)
    }

    fn check(&self, ctx: &'static str, i: usize) -> Result<(), MessageError> {
        check::finite_all(
            Field::new(ctx, "detections[].position[]").at(i),
            &self.position,
        )?;
        check::unit_quaternion(
            Field::new(ctx, "detections[].orientation[]").at(i),
            &self.orientation,
        )?;
        check::flag(
            Field::new(ctx, "detections[].has_weight").at(i),
            self.has_weight,
        )?;
        if self.has_weight == 1 {
            check::range(
                Field::new(ctx, "detections[].weight").at(i),
                self.weight,
                f64::MIN_POSITIVE,
                f64::MAX,
            )?;
        }
        Ok(())
    }
}

/// The tags detected in one camera frame. Published by `sim` (or a camera driver) at camera
/// rate; received by `estimator`. `header.stamp` is the image's capture time.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.TagDetections.v2")]
pub struct TagDetections {
    /// Schema version, sequence, capture time.
    pub header: Header,
    /// Which camera (0 for the only one).
    pub camera_id: u32,
    /// Number of used entries in `detections` (at most [`MAX_TAGS_PER_FRAME`]).
    pub count: u32,
    /// The detections; entries at `count` and above are ignored.
    pub detections: [TagDetection; MAX_TAGS_PER_FRAME],
}

impl_message!(TagDetections, Topic::TagDetections);
impl_default!(TagDetections);
used_slices! {
    TagDetections, count <= MAX_TAGS_PER_FRAME;
    /// The used detections.
    detections: TagDetection;
}

impl TagDetections {
    /// An empty frame captured at `stamp` by camera `camera_id`.
    pub fn new(stamp: f64, camera_id: u32) -> Self {
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.camera_id = camera_id;
        m
    }

    /// A frame holding `detections`; fails if there are more than [`MAX_TAGS_PER_FRAME`].
    pub fn from_slice(
        stamp: f64,
        camera_id: u32,
        detections: &[TagDetection],
    ) -> Result<Self, MessageError> {
        let mut m = Self::new(stamp, camera_id);
        for d in detections {
            m.push(*d)?;
        }
        Ok(m)
    }

    /// Appends a detection; fails when the frame is full.
    pub fn push(&mut self, detection: TagDetection) -> Result<(), MessageError> {
        let n = self.detections().len();
        if n >= MAX_TAGS_PER_FRAME {
            return Err(MessageError::CountAboveCapacity {
                field: Field::new("TagDetections", "count"),
                count: n as u64 + 1,
                capacity: MAX_TAGS_PER_FRAME as u64,
            });
        }
        self.detections[n] = detection;
        self.count = n as u32 + 1;
        Ok(())
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        let n = check::count(Field::new(ctx, "count"), self.count, MAX_TAGS_PER_FRAME)?;
        for (i, d) in self.detections[..n].iter().enumerate() {
            d.check(ctx, i)?;
        }
        Ok(())
    }
}

/// The filtered chair state. Published by `estimator` (at camera rate, or on a timer when no
/// frames arrive so that staleness shows); received by `executor` and `planner`.
/// `header.stamp` is the time the estimate refers to.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.ChairEstimate.v2")]
pub struct ChairEstimate {
    /// Schema version, sequence, estimate time.
    pub header: Header,
    /// Chair base link position in the robot frame (m).
    pub base_position: [f64; 3],
    /// Chair base link orientation in the robot frame, unit quaternion `[w, x, y, z]`
    /// (identity when never estimated).
    pub base_orientation: [f64; 4],
    /// Chair joint angle (rad).
    pub angle: f64,
    /// Chair joint angle rate (rad/s).
    pub angle_rate: f64,
    /// Posterior standard deviation of the angle (rad, >= 0).
    pub angle_std: f64,
    /// Residual of the last accepted measurement (rad, >= 0).
    pub residual: f64,
    /// Confidence in `[0, 1]`; 0 when stale or never initialised.
    pub confidence: f64,
    /// Seconds since the last accepted measurement (>= 0; `+inf` if none yet).
    pub age: f64,
    /// Estimator flags of the last accepted measurement (bit meanings: `estimator` crate).
    pub flags: u32,
    /// Tags used in the last accepted measurement.
    pub tags_used: u32,
    /// Tags rejected (outliers, bad quaternions, unknown ids) in the last frame.
    pub tags_rejected: u32,
    /// 1 when no measurement was accepted recently (or ever), else 0.
    pub stale: u8,
    /// Zero; explicit padding.
    pub reserved: [u8; 3],
}

impl_message!(ChairEstimate, Topic::ChairEstimate);

impl Default for ChairEstimate {
    /// Never estimated: identity base pose, angle 0, confidence 0, age `+inf`, stale.
    fn default() -> Self {
        let mut m: Self = crate::message::empty();
        m.base_orientation = [1.0, 0.0, 0.0, 0.0];
        m.age = f64::INFINITY;
        m.stale = 1;
        m
    }
}

impl ChairEstimate {
    /// Whether the estimator flagged the estimate stale.
    pub fn is_stale(&self) -> bool {
        self.stale != 0
    }

    pub(crate) fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        check::finite_all(Field::new(ctx, "base_position[]"), &self.base_position)?;
        check::unit_quaternion(
            Field::new(ctx, "base_orientation[]"),
            &self.base_orientation,
        )?;
        check::finite(Field::new(ctx, "angle"), self.angle)?;
        check::finite(Field::new(ctx, "angle_rate"), self.angle_rate)?;
        check::range(Field::new(ctx, "angle_std"), self.angle_std, 0.0, f64::MAX)?;
        check::range(Field::new(ctx, "residual"), self.residual, 0.0, f64::MAX)?;
        check::range(Field::new(ctx, "confidence"), self.confidence, 0.0, 1.0)?;
        check::range_inf(Field::new(ctx, "age"), self.age, 0.0, f64::INFINITY)?;
        check::flag(Field::new(ctx, "stale"), self.stale)?;
        Ok(())
    }
}
