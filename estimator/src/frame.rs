//! The single-frame estimator: one set of detections → chair angle, base pose, their
//! covariance, and what happened to every tag.
//!
//! Two stages. A closed-form estimate (per-body fused poses, the angle from every measured
//! body pair by quaternion-plane projection, the base from the base body or through the model)
//! starts a joint fit: weighted Gauss-Newton on SE(3) × ℝ (base pose and angle) over every
//! inlier tag, with a Huber loss, whose inverse normal matrix scaled by the residuals is the
//! reported covariance. Tags are gated by a chi-square test on their normalised error with the
//! detection's own uncertainty; when some fail, a consensus over two-tag hypotheses picks the
//! inliers, and a body whose tags agree with each other is re-admitted whenever the chair
//! fitted with it explains them.

use nalgebra::{
    Isometry3, Matrix3, Quaternion, SMatrix, SVector, Translation3, UnitQuaternion, Vector3,
    Vector4,
};
use serde::Serialize;

use model::math::{finite_iso, wrap_angle};

use crate::detection::{length, Detection, Uncertainty};
use crate::error::EstimateError;
use crate::geometry::{ChairGeometry, LinkPair, MAX_LINKS, MAX_PAIRS};

/// Most detections one estimate accepts.
pub const MAX_DETECTIONS: usize = 32;

/// The covariance of an estimate: 7 × 7, parameters in the order angle (rad), base position
/// x y z (m, robot frame), base rotation vector x y z (rad, a small rotation applied on the
/// left of the base orientation, robot-frame axes).
pub type Covariance = SMatrix<f64, 7, 7>;

type Vector7 = SVector<f64, 7>;
type Jacobian = SMatrix<f64, 6, 7>;

/// Median of the chi-square distribution with 6 degrees of freedom (a tag's normalised
/// squared error when its stated uncertainty is right).
const CHI2_6_MEDIAN: f64 = 5.348;

/// Tuning of the single-frame estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorConfig {
    /// Rotation noise (rad, per axis) of a detection with [`Uncertainty::Default`].
    pub default_rot_sigma: f64,
    /// Translation noise (m, per axis) of a detection with [`Uncertainty::Default`].
    pub default_trans_sigma: f64,
    /// A tag whose normalised squared error against the fitted chair (position and rotation
    /// errors divided by the detection's own standard deviations, 6 degrees of freedom) exceeds
    /// this is an outlier. 33.1 is the chi-square 6-dof quantile at 1 − 10⁻⁵. The gate widens
    /// by the frame's robust variance factor when a whole frame is noisier than stated.
    pub gate_chi2: f64,
    /// The same for the two-tag hypotheses of the consensus search, which predict the other
    /// tags less precisely than a fit to all of them.
    pub hypothesis_gate_chi2: f64,
    /// Huber threshold on a tag's normalised error (standard deviations, 6-D norm): beyond it
    /// the tag's weight falls as `k / error`.
    pub huber_k: f64,
    /// Degrees of freedom of the prior on the residual variance factor: the factor that scales
    /// the covariance is `max(1, (χ² + ν₀) / (dof + ν₀))`, so a frame with few residuals leans
    /// on the detections' stated uncertainty, and none claims more precision than it states.
    pub prior_dof: f64,
    /// Most Gauss-Newton iterations of one fit.
    pub max_iterations: usize,
    /// A body-pair measurement whose residual exceeds this (rad) is not used when another
    /// pair is available, and flags the estimate otherwise.
    pub max_joint_residual: f64,
    /// A detection quaternion whose norm differs from 1 by more than this is rejected (within
    /// it, the quaternion is renormalised).
    pub unit_tolerance: f64,
    /// A detection farther than this from the camera (m) is rejected: no fiducial camera sees
    /// a tag there, so the number is a corrupted value.
    pub max_tag_distance: f64,
    /// An angle beyond the joint limits by more than this (rad) is flagged.
    pub limit_tolerance: f64,
    /// Angle standard deviation (rad) at which the frame quality drops to exp(-1/2).
    pub quality_std_ref: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            default_rot_sigma: 0.5_f64.to_radians(),
            default_trans_sigma: 0.002,
            gate_chi2: 33.1,
            hypothesis_gate_chi2: 25.0 * 33.1,
            huber_k: 4.0,
            prior_dof: 6.0,
            max_iterations: 10,
            max_joint_residual: 6.0_f64.to_radians(),
            unit_tolerance: 1e-3,
            max_tag_distance: 20.0,
            limit_tolerance: 5.0_f64.to_radians(),
            quality_std_ref: 2.0_f64.to_radians(),
        }
    }
}

/// Why a detection was not used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum TagRejection {
    /// The id is not a tag of the scene.
    UnknownId,
    /// The id appears more than once in the frame; all its copies are dropped.
    Duplicate,
    /// A translation or quaternion component is NaN or infinite.
    NonFinite,
    /// The quaternion's norm is too far from 1.
    NonUnitQuaternion {
        /// Its norm.
        norm: f64,
    },
    /// The tag is farther from the camera than [`EstimatorConfig::max_tag_distance`].
    TooFar {
        /// Its distance (m).
        distance: f64,
        /// The limit (m).
        max: f64,
    },
    /// The weight or covariance is not positive and finite.
    BadUncertainty,
    /// The tag disagrees with the chair state fitted to the other tags.
    Outlier {
        /// Orientation error (rad) against the fitted chair.
        rot_err: f64,
        /// Position error (m) against the fitted chair.
        trans_err: f64,
        /// Normalised squared error (chi-square, 6 dof) with the detection's own uncertainty.
        chi2: f64,
    },
}

/// What happened to one detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum TagStatus {
    /// Used in the estimate.
    Used {
        /// Orientation error (rad) against the fitted chair.
        rot_err: f64,
        /// Position error (m) against the fitted chair.
        trans_err: f64,
        /// Normalised squared error (chi-square, 6 dof) with the detection's own uncertainty.
        chi2: f64,
    },
    /// Dropped.
    Rejected(TagRejection),
}

/// One detection's outcome, in input order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TagOutcome {
    /// The detection's tag id.
    pub tag_id: u32,
    /// Index of the body carrying it, if the id is known.
    pub link: Option<usize>,
    /// Used or rejected, and why.
    pub status: TagStatus,
}

/// Bit set of conditions that lower an estimate's quality.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Flags(pub u32);

impl Flags {
    /// The base link has no usable tag: its pose comes through the chair model from other links.
    pub const BASE_FROM_MODEL: Flags = Flags(1 << 0);
    /// Only some of the possible body-pair measurements could be made.
    pub const PARTIAL_JOINTS: Flags = Flags(1 << 1);
    /// Some detections had an unknown id.
    pub const UNKNOWN_TAGS: Flags = Flags(1 << 2);
    /// Some ids were detected more than once.
    pub const DUPLICATE_TAGS: Flags = Flags(1 << 3);
    /// Some detections were NaN, non-unit, too far or had a bad uncertainty.
    pub const INVALID_TAGS: Flags = Flags(1 << 4);
    /// Some detections were rejected as outliers.
    pub const OUTLIERS: Flags = Flags(1 << 5);
    /// The residual of every body-pair measurement exceeds the limit.
    pub const HIGH_RESIDUAL: Flags = Flags(1 << 6);
    /// The angle is outside the joint limits (beyond the tolerance).
    pub const OUT_OF_RANGE: Flags = Flags(1 << 7);
    /// Some link has a single usable tag (no cross-check within the link).
    pub const SINGLE_TAG_LINK: Flags = Flags(1 << 8);

    const NAMES: [(Flags, &'static str); 9] = [
        (Self::BASE_FROM_MODEL, "base_from_model"),
        (Self::PARTIAL_JOINTS, "partial_joints"),
        (Self::UNKNOWN_TAGS, "unknown_tags"),
        (Self::DUPLICATE_TAGS, "duplicate_tags"),
        (Self::INVALID_TAGS, "invalid_tags"),
        (Self::OUTLIERS, "outliers"),
        (Self::HIGH_RESIDUAL, "high_residual"),
        (Self::OUT_OF_RANGE, "out_of_range"),
        (Self::SINGLE_TAG_LINK, "single_tag_link"),
    ];

    /// Whether all bits of `other` are set.
    pub fn contains(self, other: Flags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the bits of `other`.
    pub fn insert(&mut self, other: Flags) {
        self.0 |= other.0;
    }

    /// Whether no bit is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Names of the set bits.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .into_iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| n)
    }
}

/// One closed-form measurement of the chair angle from a pair of bodies joined through the
/// chair's joints (see [`LinkPair`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointMeasurement {
    /// The two bodies (indices into [`ChairGeometry::links`]).
    pub links: [usize; 2],
    /// Radians of relative rotation per radian of chair angle.
    pub rate: f64,
    /// The chair angle it implies (rad).
    pub angle: f64,
    /// Standard deviation of `angle` (rad) from the tags' stated noise.
    pub angle_std: f64,
    /// Angle (rad) between the measured relative rotation and the nearest rotation about the
    /// pair's axis.
    pub residual: f64,
    /// Whether it entered the initial angle.
    pub used: bool,
}

const EMPTY_JOINT: JointMeasurement = JointMeasurement {
    links: [0, 0],
    rate: 0.0,
    angle: 0.0,
    angle_std: 0.0,
    residual: 0.0,
    used: false,
};

/// The result of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Chair angle (rad), from the joint fit.
    pub angle: f64,
    /// Its standard deviation (rad): `sqrt` of the covariance's first diagonal entry.
    pub angle_std: f64,
    /// The closed-form (quaternion-projection) angle that started the fit (rad): a diagnostic.
    pub angle_initial: f64,
    /// Residual (rad) of the closed-form angle: weighted mean of the used pair measurements'.
    pub residual: f64,
    /// Pose of the base link in the robot frame.
    pub base_pose: Isometry3<f64>,
    /// Standard deviation (m) of the base position along the robot frame's x, y, z.
    pub base_position_std: Vector3<f64>,
    /// Standard deviation (rad) of the base orientation about the robot frame's x, y, z.
    pub base_rotation_std: Vector3<f64>,
    /// Covariance of (angle, base position, base rotation); see [`Covariance`].
    pub covariance: Covariance,
    /// Square roots of the residual variance factors that scaled the covariance: position,
    /// rotation (1 when the residuals match the stated uncertainty).
    pub noise_scale: [f64; 2],
    /// Gauss-Newton iterations of the final fit.
    pub iterations: usize,
    /// Conditions that lowered the quality.
    pub flags: Flags,
    /// Frame quality in [0, 1].
    pub quality: f64,
    joints: [JointMeasurement; MAX_PAIRS],
    n_joints: usize,
    tags: [TagOutcome; MAX_DETECTIONS],
    n_tags: usize,
}

impl Measurement {
    /// Outcome of each detection, in input order.
    pub fn tags(&self) -> &[TagOutcome] {
        &self.tags[..self.n_tags]
    }

    /// The closed-form body-pair measurements made.
    pub fn joints(&self) -> &[JointMeasurement] {
        &self.joints[..self.n_joints]
    }

    /// Number of detections used.
    pub fn used_count(&self) -> usize {
        self.tags()
            .iter()
            .filter(|t| matches!(t.status, TagStatus::Used { .. }))
            .count()
    }

    /// Number of detections rejected.
    pub fn rejected_count(&self) -> usize {
        self.n_tags - self.used_count()
    }
}

#[derive(Debug, Clone, Copy)]
struct Obs {
    /// Index into the detections / outcomes.
    det: usize,
    /// Tag index in the geometry.
    tag: usize,
    link: usize,
    /// Tag pose in the robot frame.
    meas: Isometry3<f64>,
    /// Link pose in the robot frame implied by this tag alone.
    link_pose: Isometry3<f64>,
    w_rot: f64,
    w_trans: f64,
}

impl Obs {
    /// A placeholder for the fixed arrays (overwritten before use).
    fn empty() -> Obs {
        Obs {
            det: 0,
            tag: 0,
            link: 0,
            meas: Isometry3::identity(),
            link_pose: Isometry3::identity(),
            w_rot: 0.0,
            w_trans: 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct LinkAcc {
    q: Vector4<f64>,
    q_ref: Vector4<f64>,
    /// Weighted sum of tag positions in the robot frame.
    t: Vector3<f64>,
    /// Weighted sum of tag positions in the link frame.
    t_link: Vector3<f64>,
    w_rot: f64,
    w_trans: f64,
    count: usize,
}

impl LinkAcc {
    const EMPTY: LinkAcc = LinkAcc {
        q: Vector4::new(0.0, 0.0, 0.0, 0.0),
        q_ref: Vector4::new(0.0, 0.0, 0.0, 0.0),
        t: Vector3::new(0.0, 0.0, 0.0),
        t_link: Vector3::new(0.0, 0.0, 0.0),
        w_rot: 0.0,
        w_trans: 0.0,
        count: 0,
    };

    /// Adds one tag: the link rotation it implies, its position in the robot frame and in
    /// the link frame.
    fn add(
        &mut self,
        rotation: &UnitQuaternion<f64>,
        pos: &Vector3<f64>,
        pos_in_link: &Vector3<f64>,
        w_rot: f64,
        w_trans: f64,
    ) {
        let mut c = rotation.coords;
        if self.count == 0 {
            self.q_ref = c;
        } else if c.dot(&self.q_ref) < 0.0 {
            c = -c;
        }
        self.q += c * w_rot;
        self.t += pos * w_trans;
        self.t_link += pos_in_link * w_trans;
        self.w_rot += w_rot;
        self.w_trans += w_trans;
        self.count += 1;
    }

    fn pose(&self) -> Option<Isometry3<f64>> {
        if self.count == 0 {
            return None;
        }
        let q = UnitQuaternion::try_new(Quaternion::from(self.q), 1e-12)?;
        // Link origin: weighted mean tag position minus the rotated weighted mean offset of the
        // tags in the link, i.e. the weighted least-squares origin for the fused rotation.
        let t = (self.t - q * self.t_link) / self.w_trans;
        Some(Isometry3::from_parts(Translation3::from(t), q))
    }
}

/// The closed-form estimate that starts the joint fit.
#[derive(Debug, Clone, Copy)]
struct Initial {
    angle: f64,
    residual: f64,
    base_pose: Isometry3<f64>,
    flags: Flags,
    joints: [JointMeasurement; MAX_PAIRS],
    n_joints: usize,
}

/// The result of the joint fit.
#[derive(Debug, Clone, Copy)]
struct Solution {
    angle: f64,
    base_pose: Isometry3<f64>,
    covariance: Covariance,
    noise_scale: [f64; 2],
    iterations: usize,
}

/// Per-tag errors against a chair state: (rotation error rad, position error m, chi-square).
type Errors = [(f64, f64, f64); MAX_DETECTIONS];

/// Projects a rotation onto the rotations about `axis`: returns (angle, residual).
///
/// Rotations about a unit axis `a` are the unit quaternions `(cos θ/2, sin θ/2 · a)`, i.e. the
/// unit circle of the plane spanned by `(1, 0)` and `(0, a)` in quaternion space. The
/// orthogonal projection of `q = (w, v)` onto it is `(w, (v·a) a)`; renormalised it gives
/// `θ = 2 atan2(v·a, w)`. The residual is the angle between `q` and that plane,
/// `2 atan2(|v − (v·a) a|, |(w, v·a)|)`: the rotation angle of the smallest correction that
/// makes the measured rotation a rotation about `a`.
pub fn project_onto_axis(q: &UnitQuaternion<f64>, axis: &Vector3<f64>) -> (f64, f64) {
    let w = q.w;
    let v = q.imag();
    let s = v.dot(axis);
    let perp = (v - axis * s).norm();
    let in_plane = w.hypot(s);
    let (w, s) = if w < 0.0 { (-w, -s) } else { (w, s) };
    let angle = 2.0 * s.atan2(w);
    let residual = 2.0 * perp.atan2(in_plane);
    (angle, residual)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The single-frame estimator: holds the chair geometry and the configuration; `estimate` is
/// allocation-free.
#[derive(Debug, Clone)]
pub struct Estimator {
    geom: ChairGeometry,
    config: EstimatorConfig,
}

impl Estimator {
    /// An estimator for this chair.
    pub fn new(geom: ChairGeometry, config: EstimatorConfig) -> Self {
        Self { geom, config }
    }

    /// The chair geometry.
    pub fn geometry(&self) -> &ChairGeometry {
        &self.geom
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Estimates the chair from one frame of detections.
    ///
    /// `camera_pose` is the camera (optical) frame in the robot frame; detections are tag
    /// poses in the camera frame. Invalid, unknown, duplicated and outlying detections are
    /// rejected and reported per tag; an error is returned only if no trustworthy estimate
    /// remains.
    pub fn estimate(
        &self,
        camera_pose: &Isometry3<f64>,
        detections: &[Detection],
    ) -> Result<Measurement, EstimateError> {
        if !finite_iso(camera_pose) {
            return Err(EstimateError::InvalidCameraPose);
        }
        if detections.len() > MAX_DETECTIONS {
            return Err(EstimateError::TooManyDetections {
                count: detections.len(),
                max: MAX_DETECTIONS,
            });
        }
        let mut flags = Flags::default();
        let mut outcomes = [TagOutcome {
            tag_id: 0,
            link: None,
            status: TagStatus::Used {
                rot_err: 0.0,
                trans_err: 0.0,
                chi2: 0.0,
            },
        }; MAX_DETECTIONS];
        let mut obs = [Obs::empty(); MAX_DETECTIONS];
        let n_obs = self.validate(camera_pose, detections, &mut outcomes, &mut obs, &mut flags);
        let n_det = detections.len();
        let obs = &obs[..n_obs];
        if obs.is_empty() {
            return Err(EstimateError::NoUsableDetections { detections: n_det });
        }

        // Closed form on every tag, joint fit, chi-square gate.
        let cfg = &self.config;
        let mut inlier = [true; MAX_DETECTIONS];
        let mut errs: Errors = [(0.0, 0.0, 0.0); MAX_DETECTIONS];
        let mut init = self.initial(obs, &inlier[..n_obs])?;
        let mut sol = self.refine(obs, &inlier[..n_obs], init.angle, &init.base_pose);
        let mut all_in = match &sol {
            Some(s) => self.gate(
                obs,
                s.angle,
                &s.base_pose,
                cfg.gate_chi2,
                &mut errs,
                &mut inlier,
            ),
            None => 0,
        };
        if all_in < n_obs || init.flags.contains(Flags::HIGH_RESIDUAL) {
            // Consensus: the two-tag hypothesis that most tags agree with, then fit and gate.
            let Some((angle, base, count)) = self.consensus(obs) else {
                return Err(EstimateError::NoConsensus {
                    inliers: 1,
                    usable: n_obs,
                });
            };
            if count < 2 {
                return Err(EstimateError::NoConsensus {
                    inliers: count,
                    usable: n_obs,
                });
            }
            self.gate(
                obs,
                angle,
                &base,
                cfg.hypothesis_gate_chi2,
                &mut errs,
                &mut inlier,
            );
            sol = self.refine(obs, &inlier[..n_obs], angle, &base);
            for _ in 0..2 {
                let Some(s) = sol else { break };
                self.gate(
                    obs,
                    s.angle,
                    &s.base_pose,
                    cfg.gate_chi2,
                    &mut errs,
                    &mut inlier,
                );
                sol = self.refine(obs, &inlier[..n_obs], s.angle, &s.base_pose);
            }
            let start = sol.map(|s| (s.angle, s.base_pose)).unwrap_or((angle, base));
            sol = self.readmit_links(obs, &mut inlier, &mut errs, start, sol);
            all_in = inlier[..n_obs].iter().filter(|i| **i).count();
            if all_in < 2 {
                return Err(EstimateError::NoConsensus {
                    inliers: all_in,
                    usable: n_obs,
                });
            }
            init = self.initial(obs, &inlier[..n_obs])?;
        }
        let Some(sol) = sol else {
            return Err(self.unobservable(obs, &inlier[..n_obs]));
        };
        self.errors(obs, sol.angle, &sol.base_pose, &mut errs);
        for (k, o) in obs.iter().enumerate() {
            let (rot_err, trans_err, chi2) = errs[k];
            outcomes[o.det].status = if inlier[k] {
                TagStatus::Used {
                    rot_err,
                    trans_err,
                    chi2,
                }
            } else {
                flags.insert(Flags::OUTLIERS);
                TagStatus::Rejected(TagRejection::Outlier {
                    rot_err,
                    trans_err,
                    chi2,
                })
            };
        }
        flags.insert(init.flags);

        // Flags that depend on the final inlier set.
        let mut per_link = [0usize; MAX_LINKS];
        for (k, o) in obs.iter().enumerate() {
            if inlier[k] {
                per_link[o.link] += 1;
            }
        }
        if per_link[..self.geom.links().len()].contains(&1) {
            flags.insert(Flags::SINGLE_TAG_LINK);
        }
        let j = self.geom.joint();
        if sol.angle < j.lower - cfg.limit_tolerance || sol.angle > j.upper + cfg.limit_tolerance {
            flags.insert(Flags::OUT_OF_RANGE);
        }
        let angle_std = sol.covariance[(0, 0)].sqrt();
        let mut quality = (-0.5 * (angle_std / cfg.quality_std_ref).powi(2)).exp()
            * (-0.5 * (init.residual / cfg.max_joint_residual).powi(2)).exp();
        for (f, factor) in [
            (Flags::BASE_FROM_MODEL, 0.7),
            (Flags::PARTIAL_JOINTS, 0.9),
            (Flags::UNKNOWN_TAGS, 0.95),
            (Flags::DUPLICATE_TAGS, 0.9),
            (Flags::INVALID_TAGS, 0.9),
            (Flags::OUTLIERS, 0.9),
            (Flags::HIGH_RESIDUAL, 0.3),
            (Flags::OUT_OF_RANGE, 0.3),
            (Flags::SINGLE_TAG_LINK, 0.9),
        ] {
            if flags.contains(f) {
                quality *= factor;
            }
        }
        let c = &sol.covariance;
        Ok(Measurement {
            angle: sol.angle,
            angle_std,
            angle_initial: init.angle,
            residual: init.residual,
            base_pose: sol.base_pose,
            base_position_std: Vector3::new(c[(1, 1)], c[(2, 2)], c[(3, 3)]).map(f64::sqrt),
            base_rotation_std: Vector3::new(c[(4, 4)], c[(5, 5)], c[(6, 6)]).map(f64::sqrt),
            covariance: sol.covariance,
            noise_scale: sol.noise_scale,
            iterations: sol.iterations,
            flags,
            quality,
            joints: init.joints,
            n_joints: init.n_joints,
            tags: outcomes,
            n_tags: n_det,
        })
    }

    /// Validates every detection and moves the good ones to the robot frame; returns their
    /// number.
    fn validate(
        &self,
        camera_pose: &Isometry3<f64>,
        detections: &[Detection],
        outcomes: &mut [TagOutcome; MAX_DETECTIONS],
        obs: &mut [Obs; MAX_DETECTIONS],
        flags: &mut Flags,
    ) -> usize {
        let cfg = &self.config;
        let var_r0 = cfg.default_rot_sigma * cfg.default_rot_sigma;
        let var_t0 = cfg.default_trans_sigma * cfg.default_trans_sigma;
        let mut n_obs = 0;
        for (i, d) in detections.iter().enumerate() {
            outcomes[i].tag_id = d.tag_id;
            let tag = self.geom.tag_index(d.tag_id);
            outcomes[i].link = tag.map(|t| self.geom.tags()[t].link);
            let reject = TagStatus::Rejected;
            let finite = d
                .rotation
                .coords
                .iter()
                .chain(d.translation.iter())
                .all(|v| v.is_finite());
            let Some(tag) = tag else {
                outcomes[i].status = reject(TagRejection::UnknownId);
                flags.insert(Flags::UNKNOWN_TAGS);
                continue;
            };
            if !finite {
                outcomes[i].status = reject(TagRejection::NonFinite);
                flags.insert(Flags::INVALID_TAGS);
                continue;
            }
            let norm = d.rotation.norm();
            if (norm - 1.0).abs() > cfg.unit_tolerance {
                outcomes[i].status = reject(TagRejection::NonUnitQuaternion { norm });
                flags.insert(Flags::INVALID_TAGS);
                continue;
            }
            let distance = length(&d.translation);
            if distance > cfg.max_tag_distance {
                outcomes[i].status = reject(TagRejection::TooFar {
                    distance,
                    max: cfg.max_tag_distance,
                });
                flags.insert(Flags::INVALID_TAGS);
                continue;
            }
            let (var_r, var_t) = match d.uncertainty {
                Uncertainty::Default => (var_r0, var_t0),
                Uncertainty::Weight(w) => (var_r0 / w, var_t0 / w),
                Uncertainty::Variances {
                    translation,
                    rotation,
                } => (rotation, translation),
            };
            if !(var_r.is_finite() && var_t.is_finite() && var_r > 0.0 && var_t > 0.0) {
                outcomes[i].status = reject(TagRejection::BadUncertainty);
                flags.insert(Flags::INVALID_TAGS);
                continue;
            }
            if let Some(j) = obs[..n_obs].iter().position(|o| o.tag == tag) {
                // Duplicate: drop this one and the earlier copy.
                outcomes[obs[j].det].status = reject(TagRejection::Duplicate);
                outcomes[i].status = reject(TagRejection::Duplicate);
                obs.copy_within(j + 1..n_obs, j);
                n_obs -= 1;
                flags.insert(Flags::DUPLICATE_TAGS);
                continue;
            }
            if outcomes[..i]
                .iter()
                .any(|o| o.tag_id == d.tag_id && o.status == reject(TagRejection::Duplicate))
            {
                // Third or later copy.
                outcomes[i].status = reject(TagRejection::Duplicate);
                continue;
            }
            let q = UnitQuaternion::new_normalize(d.rotation);
            let meas = camera_pose * Isometry3::from_parts(Translation3::from(d.translation), q);
            let g = &self.geom.tags()[tag];
            obs[n_obs] = Obs {
                det: i,
                tag,
                link: g.link,
                meas,
                link_pose: meas * g.pose_inv,
                w_rot: 1.0 / var_r,
                w_trans: 1.0 / var_t,
            };
            n_obs += 1;
        }
        n_obs
    }

    /// The error of `AngleUnobservable` for an inlier set: the bodies without inlier tags.
    fn unobservable(&self, obs: &[Obs], inlier: &[bool]) -> EstimateError {
        let mut missing = String::new();
        for (l, link) in self.geom.links().iter().enumerate() {
            if !obs.iter().zip(inlier).any(|(o, i)| *i && o.link == l) {
                if !missing.is_empty() {
                    missing.push_str(", ");
                }
                missing.push_str(&link.name);
            }
        }
        EstimateError::AngleUnobservable { missing }
    }

    /// Per-tag errors against a chair state (rotation rad, position m, chi-square with the
    /// detection's own uncertainty).
    fn errors(&self, obs: &[Obs], angle: f64, base: &Isometry3<f64>, errs: &mut Errors) {
        let links = self.geom.link_poses(angle);
        for (k, o) in obs.iter().enumerate() {
            let pred = base * links[o.link] * self.geom.tags()[o.tag].pose;
            let rot_err = pred.rotation.angle_to(&o.meas.rotation);
            let trans_err = (pred.translation.vector - o.meas.translation.vector).norm();
            let chi2 = rot_err * rot_err * o.w_rot + trans_err * trans_err * o.w_trans;
            errs[k] = (
                rot_err,
                trans_err,
                if chi2.is_finite() { chi2 } else { f64::MAX },
            );
        }
    }

    /// The frame's robust variance factor (≥ 1): the median normalised squared error over the
    /// median of its distribution, so the gate widens when a whole frame is noisier than its
    /// detections say (a few outliers do not move the median).
    fn gate_scale(&self, errs: &Errors, n: usize, within: Option<&[bool]>) -> f64 {
        let mut v = [0.0; MAX_DETECTIONS];
        let mut m = 0;
        for k in 0..n {
            if within.is_none_or(|w| w[k]) {
                v[m] = errs[k].2;
                m += 1;
            }
        }
        if m < 3 {
            return 1.0;
        }
        v[..m].sort_unstable_by(f64::total_cmp);
        (v[m / 2] / CHI2_6_MEDIAN).max(1.0)
    }

    /// Marks as inliers the tags whose chi-square is within `gate` (times the frame's robust
    /// variance factor); returns their number.
    fn gate(
        &self,
        obs: &[Obs],
        angle: f64,
        base: &Isometry3<f64>,
        gate: f64,
        errs: &mut Errors,
        inlier: &mut [bool; MAX_DETECTIONS],
    ) -> usize {
        self.errors(obs, angle, base, errs);
        let scale = self.gate_scale(errs, obs.len(), None);
        let mut n = 0;
        for k in 0..obs.len() {
            inlier[k] = errs[k].2 <= gate * scale;
            n += usize::from(inlier[k]);
        }
        n
    }

    /// Re-admits every body that has usable tags but no inlier when its tags agree with each
    /// other and the chair fitted with them explains each of them within the gate. So
    /// consensus cannot discard a whole link whose tags are consistent with the chair model
    /// (it still discards one that is not, e.g. a link rotated off its joint axis).
    fn readmit_links(
        &self,
        obs: &[Obs],
        inlier: &mut [bool; MAX_DETECTIONS],
        errs: &mut Errors,
        start: (f64, Isometry3<f64>),
        mut sol: Option<Solution>,
    ) -> Option<Solution> {
        let n = obs.len();
        let cfg = &self.config;
        for l in 0..self.geom.links().len() {
            let has_obs = obs.iter().any(|o| o.link == l);
            let has_inlier = obs
                .iter()
                .zip(inlier.iter())
                .any(|(o, i)| *i && o.link == l);
            if !has_obs || has_inlier || !self.link_self_consistent(obs, l) {
                continue;
            }
            let mut trial = *inlier;
            for (k, o) in obs.iter().enumerate() {
                if o.link == l {
                    trial[k] = true;
                }
            }
            let (a0, b0) = sol.map(|s| (s.angle, s.base_pose)).unwrap_or(start);
            let Some(s) = self.refine(obs, &trial[..n], a0, &b0) else {
                continue;
            };
            let mut e: Errors = [(0.0, 0.0, 0.0); MAX_DETECTIONS];
            self.errors(obs, s.angle, &s.base_pose, &mut e);
            let scale = self.gate_scale(&e, n, Some(&trial[..n]));
            if (0..n).all(|k| !trial[k] || e[k].2 <= cfg.gate_chi2 * scale) {
                *inlier = trial;
                *errs = e;
                sol = Some(s);
            }
        }
        sol
    }

    /// Whether the usable tags of body `l` agree with each other: each within the gate of the
    /// body pose fused from all of them.
    fn link_self_consistent(&self, obs: &[Obs], l: usize) -> bool {
        let mut acc = LinkAcc::EMPTY;
        for o in obs.iter().filter(|o| o.link == l) {
            let p_link = &self.geom.tags()[o.tag].pose.translation.vector;
            acc.add(
                &o.link_pose.rotation,
                &o.meas.translation.vector,
                p_link,
                o.w_rot,
                o.w_trans,
            );
        }
        let Some(pose) = acc.pose() else {
            return false;
        };
        obs.iter().filter(|o| o.link == l).all(|o| {
            let pred = pose * self.geom.tags()[o.tag].pose;
            let r = pred.rotation.angle_to(&o.meas.rotation);
            let t = (pred.translation.vector - o.meas.translation.vector).norm();
            r * r * o.w_rot + t * t * o.w_trans <= self.config.gate_chi2
        })
    }

    /// The chair angle implied by a pair's measured relative rotation angle `phi`: of the
    /// solutions `(phi + 2πn) / rate`, the one nearest the middle of the joint range.
    fn pair_angle(&self, pair: &LinkPair, phi: f64) -> f64 {
        let j = self.geom.joint();
        let mid = 0.5 * (j.lower + j.upper);
        let turn = std::f64::consts::TAU / pair.rate;
        let a = phi / pair.rate;
        a + ((mid - a) / turn).round() * turn
    }

    /// Best hypothesis from pairs of tags on two bodies of a [`LinkPair`]: (angle, base pose,
    /// number of tags within the hypothesis gate). Ties go to the smaller truncated cost.
    fn consensus(&self, obs: &[Obs]) -> Option<(f64, Isometry3<f64>, usize)> {
        let gate = self.config.hypothesis_gate_chi2;
        let mut best: Option<(f64, Isometry3<f64>, usize, f64)> = None;
        let mut errs: Errors = [(0.0, 0.0, 0.0); MAX_DETECTIONS];
        for pair in self.geom.pairs() {
            for a in obs.iter().filter(|o| o.link == pair.a) {
                for b in obs.iter().filter(|o| o.link == pair.b) {
                    let rel = pair.rotation.inverse()
                        * a.link_pose.rotation.inverse()
                        * b.link_pose.rotation;
                    let (phi, _) = project_onto_axis(&rel, &pair.axis);
                    let angle = self.pair_angle(pair, phi);
                    let base = a.link_pose * self.geom.link_in_base(pair.a, angle).inverse();
                    self.errors(obs, angle, &base, &mut errs);
                    let mut count = 0;
                    let mut cost = 0.0;
                    for e in &errs[..obs.len()] {
                        if e.2 <= gate {
                            count += 1;
                        }
                        cost += e.2.min(gate);
                    }
                    let better = match &best {
                        None => true,
                        Some((_, _, c, k)) => count > *c || (count == *c && cost < *k),
                    };
                    if better {
                        best = Some((angle, base, count, cost));
                    }
                }
            }
        }
        best.map(|(a, b, c, _)| (a, b, c))
    }

    /// The closed-form estimate from the inlier tags: per-body fused poses, the angle from
    /// every measured body pair (quaternion-plane projection), fused by inverse variance, and
    /// the base pose from the base body or through the model from the others.
    fn initial(&self, obs: &[Obs], inlier: &[bool]) -> Result<Initial, EstimateError> {
        let cfg = &self.config;
        let nl = self.geom.links().len();
        let mut acc = [LinkAcc::EMPTY; MAX_LINKS];
        for (o, _) in obs.iter().zip(inlier).filter(|(_, i)| **i) {
            let p_link = &self.geom.tags()[o.tag].pose.translation.vector;
            acc[o.link].add(
                &o.link_pose.rotation,
                &o.meas.translation.vector,
                p_link,
                o.w_rot,
                o.w_trans,
            );
        }
        let mut poses = [None; MAX_LINKS];
        for l in 0..nl {
            poses[l] = acc[l].pose();
        }

        let mut joints = [EMPTY_JOINT; MAX_PAIRS];
        let mut n_joints = 0;
        for pair in self.geom.pairs() {
            let (Some(pa), Some(pb)) = (poses[pair.a], poses[pair.b]) else {
                continue;
            };
            let rel = pair.rotation.inverse() * pa.rotation.inverse() * pb.rotation;
            let (phi, residual) = project_onto_axis(&rel, &pair.axis);
            let var = (1.0 / acc[pair.a].w_rot + 1.0 / acc[pair.b].w_rot) / (pair.rate * pair.rate);
            joints[n_joints] = JointMeasurement {
                links: [pair.a, pair.b],
                rate: pair.rate,
                angle: self.pair_angle(pair, phi),
                angle_std: var.sqrt(),
                residual,
                used: false,
            };
            n_joints += 1;
        }
        if n_joints == 0 {
            return Err(self.unobservable(obs, inlier));
        }
        let mut flags = Flags::default();
        let any_ok = joints[..n_joints]
            .iter()
            .any(|j| j.residual <= cfg.max_joint_residual);
        if !any_ok {
            flags.insert(Flags::HIGH_RESIDUAL);
        }
        // Fuse: inverse-variance weighted, around the first measurement to avoid wrap issues.
        // (The pairs share bodies, so this is a starting value; the fit gives the variance.)
        let reference = joints[0].angle;
        let (mut sw, mut swa, mut swr) = (0.0, 0.0, 0.0);
        let mut used = 0;
        for j in joints[..n_joints].iter_mut() {
            if any_ok && j.residual > cfg.max_joint_residual {
                continue;
            }
            j.used = true;
            used += 1;
            let w = 1.0 / (j.angle_std * j.angle_std);
            sw += w;
            swa += w * wrap_angle(j.angle - reference);
            swr += w * j.residual;
        }
        let possible = self
            .geom
            .pairs()
            .iter()
            .filter(|p| obs.iter().any(|o| o.link == p.a) && obs.iter().any(|o| o.link == p.b))
            .count()
            .max(1);
        if used < self.geom.pairs().len() || used < possible {
            flags.insert(Flags::PARTIAL_JOINTS);
        }
        let angle = reference + swa / sw;
        let residual = swr / sw;

        let base_pose = match poses[0] {
            Some(p) => p,
            None => {
                flags.insert(Flags::BASE_FROM_MODEL);
                let links = self.geom.link_poses(angle);
                let mut b = LinkAcc::EMPTY;
                for l in 1..nl {
                    if let Some(p) = poses[l] {
                        let bp = p * links[l].inverse();
                        b.add(
                            &bp.rotation,
                            &bp.translation.vector,
                            &Vector3::zeros(),
                            acc[l].w_rot,
                            acc[l].w_trans,
                        );
                    }
                }
                b.pose().ok_or_else(|| self.unobservable(obs, inlier))?
            }
        };
        Ok(Initial {
            angle,
            residual,
            base_pose,
            flags,
            joints,
            n_joints,
        })
    }

    /// One tag's residual (position, rotation vector; robot frame) and its Jacobian with
    /// respect to (angle, base translation, base rotation on the left).
    fn residual(
        &self,
        o: &Obs,
        base: &Isometry3<f64>,
        motion: &crate::geometry::BodyMotion,
    ) -> (Vector3<f64>, Vector3<f64>, Jacobian) {
        let tag = &self.geom.tags()[o.tag];
        let in_base = motion.poses[o.link] * tag.pose;
        let s = in_base.translation.vector;
        let rs = base.rotation * s;
        let p_pred = base.translation.vector + rs;
        let r_pred = base.rotation * in_base.rotation;
        let r_p = p_pred - o.meas.translation.vector;
        let r_r = (r_pred * o.meas.rotation.inverse()).scaled_axis();
        let omega = motion.omega[o.link];
        let dp_dangle = base.rotation * (omega.cross(&s) + motion.v0[o.link]);
        let dr_dangle = base.rotation * omega;
        let mut j = Jacobian::zeros();
        j.fixed_view_mut::<3, 1>(0, 0).copy_from(&dp_dangle);
        j.fixed_view_mut::<3, 3>(0, 1)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 4).copy_from(&(-skew(&rs)));
        j.fixed_view_mut::<3, 1>(3, 0).copy_from(&dr_dangle);
        j.fixed_view_mut::<3, 3>(3, 4)
            .copy_from(&Matrix3::identity());
        (r_p, r_r, j)
    }

    /// The joint fit: robust (Huber) weighted Gauss-Newton on (angle, base pose) over the
    /// inlier tags from `(angle, base)`. `None` when the inliers do not determine the state
    /// (the normal matrix is singular: the angle is unobservable from them).
    fn refine(
        &self,
        obs: &[Obs],
        inlier: &[bool],
        angle: f64,
        base: &Isometry3<f64>,
    ) -> Option<Solution> {
        let cfg = &self.config;
        let n = inlier.iter().filter(|i| **i).count();
        let mut bodies = [false; MAX_LINKS];
        for (o, _) in obs.iter().zip(inlier).filter(|(_, i)| **i) {
            bodies[o.link] = true;
        }
        if bodies.iter().filter(|b| **b).count() < 2 {
            return None;
        }
        let (mut angle, mut base) = (angle, *base);
        let mut iterations = 0;
        // The weighted normal equations at a state, the position and rotation parts of the
        // normal matrix apart (so the covariance can scale them by their own variance factors),
        // and the two Huber-weighted chi-square sums.
        let normal = |angle: f64, base: &Isometry3<f64>| {
            let motion = self.geom.body_motion(angle);
            let mut h_p = SMatrix::<f64, 7, 7>::zeros();
            let mut h_r = SMatrix::<f64, 7, 7>::zeros();
            let mut g = Vector7::zeros();
            let (mut chi_p, mut chi_r) = (0.0, 0.0);
            for (o, _) in obs.iter().zip(inlier).filter(|(_, i)| **i) {
                let (r_p, r_r, j) = self.residual(o, base, &motion);
                let (cp, cr) = (r_p.norm_squared() * o.w_trans, r_r.norm_squared() * o.w_rot);
                let d = (cp + cr).sqrt();
                let rho = if d <= cfg.huber_k {
                    1.0
                } else {
                    cfg.huber_k / d
                };
                chi_p += rho * cp;
                chi_r += rho * cr;
                let wp = rho * o.w_trans;
                let wr = rho * o.w_rot;
                let jp = j.fixed_rows::<3>(0);
                let jr = j.fixed_rows::<3>(3);
                h_p += jp.transpose() * jp * wp;
                h_r += jr.transpose() * jr * wr;
                g += jp.transpose() * r_p * wp + jr.transpose() * r_r * wr;
            }
            (h_p, h_r, g, chi_p, chi_r)
        };
        let (mut h_p, mut h_r, mut g, mut chi_p, mut chi_r) = normal(angle, &base);
        loop {
            iterations += 1;
            let h = h_p + h_r;
            let damped = h + SMatrix::<f64, 7, 7>::identity() * (1e-12 * h.trace());
            let step = -damped.cholesky()?.solve(&g);
            if !step.iter().all(|v| v.is_finite()) {
                return None;
            }
            // Keep steps within the linearisation's reach (a trust region of 0.3 rad).
            let big = step[0].abs().max(step.fixed_rows::<3>(4).norm());
            let step = if big > 0.3 { step * (0.3 / big) } else { step };
            angle += step[0];
            base = Isometry3::from_parts(
                Translation3::from(base.translation.vector + step.fixed_rows::<3>(1)),
                UnitQuaternion::from_scaled_axis(step.fixed_rows::<3>(4).into_owned())
                    * base.rotation,
            );
            // Converged when the step is far below any standard deviation (1e-9 rad or m):
            // the normal matrix of this iteration then serves for the covariance.
            let converged = step[0].abs() < 1e-9
                && step.fixed_rows::<3>(1).norm() < 1e-9
                && step.fixed_rows::<3>(4).norm() < 1e-9;
            if converged || iterations >= cfg.max_iterations {
                break;
            }
            (h_p, h_r, g, chi_p, chi_r) = normal(angle, &base);
        }
        // Covariance: the inverse normal matrix with the weights divided by the residual
        // variance factors (position and rotation apart, each shrunk towards 1 by the prior).
        let dof = (3 * n) as f64 - 3.5;
        // Never below 1: a frame whose residuals happen to be small does not claim more
        // precision than its detections state.
        let factor = |chi: f64| ((chi + cfg.prior_dof) / (dof.max(0.0) + cfg.prior_dof)).max(1.0);
        let scale = [factor(chi_p), factor(chi_r)];
        let covariance = (h_p / scale[0] + h_r / scale[1]).cholesky()?.inverse();
        if !angle.is_finite() || !covariance.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Solution {
            angle,
            base_pose: base,
            covariance,
            noise_scale: [scale[0].sqrt(), scale[1].sqrt()],
            iterations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{reference_chair, ChairState, Noise, SyntheticChair};
    use rand::SeedableRng;

    /// Observations of the reference chair; with `seat_off_axis` the seat's tags all agree with
    /// each other but their link is turned 20 deg about x (off its joint axis).
    fn setup(seat_off_axis: bool) -> (Estimator, [Obs; MAX_DETECTIONS], usize, ChairState) {
        let est = Estimator::new(reference_chair(), EstimatorConfig::default());
        let chair = SyntheticChair::reference();
        let cam = Isometry3::translation(0.0, 0.0, 1.3);
        let state = ChairState {
            base_pose: Isometry3::translation(1.0, 0.1, 0.0),
            angle: 0.8,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut dets = Vec::new();
        chair.detections(&state, &cam, &Noise::reference(), &mut rng, &mut dets);
        if seat_off_axis {
            let off = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 20f64.to_radians());
            for d in dets.iter_mut().filter(|d| (10..=12).contains(&d.tag_id)) {
                let p = cam
                    * Isometry3::from_parts(
                        d.translation.into(),
                        UnitQuaternion::new_normalize(d.rotation),
                    );
                let p = cam.inverse() * Isometry3::from_parts(p.translation, off * p.rotation);
                *d = Detection::from_pose(d.tag_id, &p);
            }
        }
        let mut outcomes = [TagOutcome {
            tag_id: 0,
            link: None,
            status: TagStatus::Rejected(TagRejection::UnknownId),
        }; MAX_DETECTIONS];
        let mut obs = [Obs::empty(); MAX_DETECTIONS];
        let mut flags = Flags::default();
        let n = est.validate(&cam, &dets, &mut outcomes, &mut obs, &mut flags);
        (est, obs, n, state)
    }

    /// Runs the re-admission with the seat's tags excluded; returns whether they are back.
    fn seat_readmitted(seat_off_axis: bool) -> bool {
        let (est, obs, n, state) = setup(seat_off_axis);
        let obs = &obs[..n];
        let seat = est
            .geometry()
            .links()
            .iter()
            .position(|l| l.name == "chair_seat")
            .unwrap();
        let mut inlier = [false; MAX_DETECTIONS];
        for (k, o) in obs.iter().enumerate() {
            inlier[k] = o.link != seat;
        }
        let sol = est.refine(obs, &inlier[..n], state.angle, &state.base_pose);
        assert!(sol.is_some(), "back and legs observe the angle");
        let mut errs: Errors = [(0.0, 0.0, 0.0); MAX_DETECTIONS];
        let start = (state.angle, state.base_pose);
        est.readmit_links(obs, &mut inlier, &mut errs, start, sol);
        let back: Vec<bool> = obs
            .iter()
            .zip(&inlier)
            .filter(|(o, _)| o.link == seat)
            .map(|(_, i)| *i)
            .collect();
        assert_eq!(back.len(), 3);
        back.iter().all(|b| *b)
    }

    #[test]
    fn a_consistent_link_dropped_by_consensus_is_readmitted() {
        assert!(seat_readmitted(false));
    }

    #[test]
    fn a_link_off_its_joint_axis_is_not_readmitted() {
        assert!(!seat_readmitted(true));
    }
}
