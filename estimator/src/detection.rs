//! Tag detections: the estimator's input.

use nalgebra::{Isometry3, Matrix6, Quaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Length of a vector without overflow for huge components (`norm` of `[1e300, 0, 0]` is
/// infinite; this is 1e300).
pub fn length(v: &Vector3<f64>) -> f64 {
    let m = v.amax();
    if m == 0.0 || !m.is_finite() {
        m
    } else {
        m * (v / m).norm()
    }
}

/// Uncertainty attached to one detection.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Uncertainty {
    /// Use the estimator's default noise levels ([`crate::EstimatorConfig::default_rot_sigma`],
    /// [`crate::EstimatorConfig::default_trans_sigma`]).
    #[default]
    Default,
    /// A relative weight (> 0): the default variances are divided by it.
    Weight(f64),
    /// Per-axis variances (isotropic): translation (m^2) and rotation vector (rad^2). Made
    /// from a full covariance by [`Uncertainty::from_covariance`].
    Variances {
        /// Translation variance per axis (m^2).
        translation: f64,
        /// Rotation variance per axis (rad^2).
        rotation: f64,
    },
}

impl Uncertainty {
    /// From a 6x6 pose covariance in the camera frame, ROS order: translation (x, y, z)
    /// then rotation vector (rx, ry, rz). Only the mean diagonal of each 3x3 block is kept
    /// (isotropic approximation); a NaN or non-positive result is rejected by the estimator.
    pub fn from_covariance(c: &Matrix6<f64>) -> Self {
        Uncertainty::Variances {
            translation: (c[(0, 0)] + c[(1, 1)] + c[(2, 2)]) / 3.0,
            rotation: (c[(3, 3)] + c[(4, 4)] + c[(5, 5)]) / 3.0,
        }
    }
}

/// One tag detection: the tag's pose in the camera (optical) frame.
///
/// The rotation is kept as a raw quaternion so that a detector's output can be passed as is
/// and validated by the estimator (non-unit and NaN quaternions are rejected per tag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Tag id.
    pub tag_id: u32,
    /// Tag origin in the camera frame (m).
    pub translation: Vector3<f64>,
    /// Tag orientation in the camera frame; should be a unit quaternion.
    pub rotation: Quaternion<f64>,
    /// Its uncertainty.
    pub uncertainty: Uncertainty,
}

impl Detection {
    /// A detection from an isometry (tag in camera frame) with the default uncertainty.
    pub fn from_pose(tag_id: u32, pose: &Isometry3<f64>) -> Self {
        Self {
            tag_id,
            translation: pose.translation.vector,
            rotation: *pose.rotation.quaternion(),
            uncertainty: Uncertainty::Default,
        }
    }
}

/// The JSON form of one detection (see `docs/ESTIMATOR.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectionJson {
    /// Tag id.
    pub id: u32,
    /// Tag origin in the camera frame, metres.
    pub translation: [f64; 3],
    /// Tag orientation in the camera frame, quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
    /// Optional relative weight (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
    /// Optional 6x6 covariance, row-major, ROS order (x y z rx ry rz). Wins over `weight`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<f64>>,
}

/// A pose in JSON: translation and quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseJson {
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
}

impl PoseJson {
    /// From an isometry.
    pub fn from_isometry(p: &Isometry3<f64>) -> Self {
        let q = p.rotation.coords;
        Self {
            translation: [p.translation.x, p.translation.y, p.translation.z],
            rotation_xyzw: [q.x, q.y, q.z, q.w],
        }
    }

    /// To an isometry; `None` if not finite or the quaternion is not unit (see
    /// [`Self::check`]).
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        self.check(f64::INFINITY).ok()
    }

    /// To an isometry, or what is wrong with it: a NaN or infinite component, a quaternion
    /// whose norm is off 1 by more than [`model::math::UNIT_QUATERNION_TOLERANCE`] (within it
    /// the quaternion is renormalised), or a translation longer than `max_distance` (m).
    pub fn check(&self, max_distance: f64) -> Result<Isometry3<f64>, PoseProblem> {
        let [x, y, z, w] = self.rotation_xyzw;
        let q = Quaternion::new(w, x, y, z);
        let t = Vector3::from(self.translation);
        if !q.coords.iter().chain(t.iter()).all(|v| v.is_finite()) {
            return Err(PoseProblem::NonFinite);
        }
        let norm = q.norm();
        if (norm - 1.0).abs() > model::math::UNIT_QUATERNION_TOLERANCE {
            return Err(PoseProblem::NonUnitQuaternion { norm });
        }
        let distance = length(&t);
        if distance > max_distance {
            return Err(PoseProblem::TooFar {
                distance,
                max: max_distance,
            });
        }
        Ok(Isometry3::from_parts(
            t.into(),
            nalgebra::UnitQuaternion::from_quaternion(q),
        ))
    }
}

/// What is wrong with a [`PoseJson`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PoseProblem {
    /// A component is NaN or infinite.
    #[error("a component is not finite")]
    NonFinite,
    /// The quaternion is not of unit norm.
    #[error("its quaternion has norm {norm:.6}, not 1 (tolerance 1e-6)")]
    NonUnitQuaternion {
        /// The norm.
        norm: f64,
    },
    /// The translation is outside the physical range.
    #[error("its translation is {} m long, outside the physical range [0, {max}] m", crate::offline::fmt_num(*distance))]
    TooFar {
        /// Its length (m).
        distance: f64,
        /// The limit (m).
        max: f64,
    },
}

/// A JSON observations file: one or more frames of detections (see `docs/ESTIMATOR.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationsJson {
    /// Format version, currently 1.
    pub version: u32,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Camera pose in the robot frame; if absent the consumer uses the scene's camera pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_pose: Option<PoseJson>,
    /// The frames in time order.
    pub frames: Vec<FrameJson>,
    /// The chair state the file was generated from, if synthetic (for checking).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthJson>,
}

/// One frame of detections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameJson {
    /// Time stamp, seconds.
    pub time: f64,
    /// Camera pose for this frame (robot frame); overrides the file-level one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_pose: Option<PoseJson>,
    /// Detections.
    pub detections: Vec<DetectionJson>,
    /// The true chair state of this frame, if known; overrides the file-level one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthJson>,
}

/// The true chair state of a frame or a file (synthetic or measured by other means), so that
/// the estimates can be scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthJson {
    /// Chair angle (rad).
    pub angle: f64,
    /// Base link pose in the robot frame.
    pub base_pose: PoseJson,
}

impl DetectionJson {
    /// Converts to a [`Detection`] without validating (the estimator validates). A covariance
    /// of the wrong length becomes a NaN covariance, which the estimator rejects.
    pub fn to_detection(&self) -> Detection {
        let [x, y, z, w] = self.rotation_xyzw;
        let uncertainty = match (&self.covariance, self.weight) {
            (Some(c), _) => {
                if c.len() == 36 {
                    Uncertainty::from_covariance(&Matrix6::from_row_slice(c))
                } else {
                    Uncertainty::Variances {
                        translation: f64::NAN,
                        rotation: f64::NAN,
                    }
                }
            }
            (None, Some(w)) => Uncertainty::Weight(w),
            (None, None) => Uncertainty::Default,
        };
        Detection {
            tag_id: self.id,
            translation: Vector3::from(self.translation),
            rotation: Quaternion::new(w, x, y, z),
            uncertainty,
        }
    }

    /// From a [`Detection`].
    pub fn from_detection(d: &Detection) -> Self {
        let (weight, covariance) = match d.uncertainty {
            Uncertainty::Default => (None, None),
            Uncertainty::Weight(w) => (Some(w), None),
            Uncertainty::Variances {
                translation,
                rotation,
            } => {
                let d = [
                    translation,
                    translation,
                    translation,
                    rotation,
                    rotation,
                    rotation,
                ];
                let c = Matrix6::from_diagonal(&nalgebra::Vector6::from_row_slice(&d));
                (None, Some(c.iter().copied().collect()))
            }
        };
        Self {
            id: d.tag_id,
            translation: [d.translation.x, d.translation.y, d.translation.z],
            rotation_xyzw: [d.rotation.i, d.rotation.j, d.rotation.k, d.rotation.w],
            weight,
            covariance,
        }
    }
}
