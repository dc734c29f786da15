//! The single-frame estimator: one set of detections → chair angle, base pose, residual.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3, Vector4};
use serde::Serialize;

use crate::detection::{Detection, Uncertainty};
use crate::error::EstimateError;
use crate::geometry::{ChairGeometry, MAX_LINKS};

/// Most detections one estimate accepts.
pub const MAX_DETECTIONS: usize = 32;

/// Tuning of the single-frame estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatorConfig {
    /// Rotation noise (rad, per axis) of a detection with [`Uncertainty::Default`].
    pub default_rot_sigma: f64,
    /// Translation noise (m, per axis) of a detection with [`Uncertainty::Default`].
    pub default_trans_sigma: f64,
    /// A tag whose measured orientation differs from the fitted chair's by more than this
    /// (rad) is an outlier.
    pub tag_rot_gate: f64,
    /// A tag whose measured position differs from the fitted chair's by more than this (m)
    /// is an outlier.
    pub tag_trans_gate: f64,
    /// A joint measurement whose residual exceeds this (rad) is not used when another joint
    /// measurement is available, and flags the estimate otherwise.
    pub max_joint_residual: f64,
    /// A detection quaternion whose norm differs from 1 by more than this is rejected (within
    /// it, the quaternion is renormalised).
    pub unit_tolerance: f64,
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
            tag_rot_gate: 6.0_f64.to_radians(),
            tag_trans_gate: 0.03,
            max_joint_residual: 6.0_f64.to_radians(),
            unit_tolerance: 1e-3,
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
    /// The weight or covariance is not positive and finite.
    BadUncertainty,
    /// The tag disagrees with the chair state fitted to the other tags.
    Outlier {
        /// Orientation error (rad) against the fitted chair.
        rot_err: f64,
        /// Position error (m) against the fitted chair.
        trans_err: f64,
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
    },
    /// Dropped.
    Rejected(TagRejection),
}

/// One detection's outcome, in input order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TagOutcome {
    /// The detection's tag id.
    pub tag_id: u32,
    /// Index of the link carrying it, if the id is known.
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
    /// Only one of several possible joint measurements could be made.
    pub const PARTIAL_JOINTS: Flags = Flags(1 << 1);
    /// Some detections had an unknown id.
    pub const UNKNOWN_TAGS: Flags = Flags(1 << 2);
    /// Some ids were detected more than once.
    pub const DUPLICATE_TAGS: Flags = Flags(1 << 3);
    /// Some detections were NaN, non-unit or had a bad uncertainty.
    pub const INVALID_TAGS: Flags = Flags(1 << 4);
    /// Some detections were rejected as outliers.
    pub const OUTLIERS: Flags = Flags(1 << 5);
    /// The residual of every joint measurement exceeds the limit.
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

/// One measurement of the chair angle from the pair of links a joint connects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointMeasurement {
    /// Index of the child link of the joint (in [`ChairGeometry::links`]).
    pub link: usize,
    /// The chair angle it implies (rad), after undoing a mimic multiplier/offset.
    pub angle: f64,
    /// Standard deviation of `angle` (rad) from the tags' noise.
    pub angle_std: f64,
    /// Angle (rad) between the measured relative rotation and the nearest rotation about the
    /// joint axis.
    pub residual: f64,
    /// Whether it entered the fused angle.
    pub used: bool,
}

/// The result of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Chair angle (rad).
    pub angle: f64,
    /// Its standard deviation (rad) from the tags' noise.
    pub angle_std: f64,
    /// Residual (rad) of the fused angle: weighted mean of the used joint measurements'.
    pub residual: f64,
    /// Pose of the base link in the robot frame.
    pub base_pose: Isometry3<f64>,
    /// Conditions that lowered the quality.
    pub flags: Flags,
    /// Frame quality in [0, 1].
    pub quality: f64,
    joints: [JointMeasurement; MAX_LINKS],
    n_joints: usize,
    tags: [TagOutcome; MAX_DETECTIONS],
    n_tags: usize,
}

impl Measurement {
    /// Outcome of each detection, in input order.
    pub fn tags(&self) -> &[TagOutcome] {
        &self.tags[..self.n_tags]
    }

    /// The joint measurements made.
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

#[derive(Debug, Clone, Copy)]
struct Fit {
    angle: f64,
    angle_std: f64,
    residual: f64,
    base_pose: Isometry3<f64>,
    flags: Flags,
    joints: [JointMeasurement; MAX_LINKS],
    n_joints: usize,
}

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

fn wrap(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
        && (p.rotation.coords.norm() - 1.0).abs() < 1e-6
}

/// Chair angle implied by a joint angle of link `motion`.
fn chair_angle(geom: &ChairGeometry, link: usize, joint_angle: f64) -> Option<(f64, f64)> {
    let m = geom.links()[link].motion?;
    if m.multiplier.abs() < 1e-9 {
        return None;
    }
    Some((wrap(joint_angle - m.offset) / m.multiplier, m.multiplier))
}

/// The single-frame estimator: holds the chair geometry and the configuration; `estimate` is
/// allocation-free.
#[derive(Debug, Clone)]
pub struct Estimator {
    geom: ChairGeometry,
    config: EstimatorConfig,
    /// Number of links that can measure the angle (moving links whose parent may carry tags).
    n_angle_links: usize,
}

impl Estimator {
    /// An estimator for this chair.
    pub fn new(geom: ChairGeometry, config: EstimatorConfig) -> Self {
        let has_tags = |l: usize| geom.tags().iter().any(|t| t.link == l);
        let n_angle_links = (1..geom.links().len())
            .filter(|&l| {
                let link = &geom.links()[l];
                has_tags(l)
                    && link.parent.is_some_and(has_tags)
                    && link.motion.is_some_and(|m| m.multiplier.abs() > 1e-9)
            })
            .count();
        Self {
            geom,
            config,
            n_angle_links,
        }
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
        let cfg = &self.config;
        let mut flags = Flags::default();
        let pending = TagStatus::Used {
            rot_err: 0.0,
            trans_err: 0.0,
        };
        let mut outcomes = [TagOutcome {
            tag_id: 0,
            link: None,
            status: pending,
        }; MAX_DETECTIONS];
        let empty = Obs {
            det: 0,
            tag: 0,
            link: 0,
            meas: Isometry3::identity(),
            link_pose: Isometry3::identity(),
            w_rot: 0.0,
            w_trans: 0.0,
        };
        let mut obs = [empty; MAX_DETECTIONS];
        let mut n_obs = 0;
        let var_r0 = cfg.default_rot_sigma * cfg.default_rot_sigma;
        let var_t0 = cfg.default_trans_sigma * cfg.default_trans_sigma;

        // 1. Validate and move to the robot frame.
        for (i, d) in detections.iter().enumerate() {
            outcomes[i].tag_id = d.tag_id;
            let tag = self.geom.tag_index(d.tag_id);
            outcomes[i].link = tag.map(|t| self.geom.tags()[t].link);
            let reject = |r| TagStatus::Rejected(r);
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
        let n_det = detections.len();
        let obs = &obs[..n_obs];
        if obs.is_empty() {
            return Err(EstimateError::NoUsableDetections { detections: n_det });
        }

        // 2. Fit to all, check every tag against the fit.
        let mut inlier = [true; MAX_DETECTIONS];
        let mut fit = self.fit(obs, &inlier[..n_obs])?;
        let mut errs = [(0.0, 0.0); MAX_DETECTIONS];
        let mut all_in = self.score(obs, &fit, &mut errs);
        if all_in < n_obs || fit.flags.contains(Flags::HIGH_RESIDUAL) {
            // 3. Consensus: hypotheses from pairs of tags across each joint.
            let best = self.consensus(obs);
            let Some((best_fit, count)) = best else {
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
            fit = best_fit;
            // Refine twice: fit to the inliers, re-score (which may re-admit tags).
            for _ in 0..2 {
                self.score(obs, &fit, &mut errs);
                for (k, e) in errs[..n_obs].iter().enumerate() {
                    inlier[k] = e.0 <= cfg.tag_rot_gate && e.1 <= cfg.tag_trans_gate;
                }
                fit = self.fit(obs, &inlier[..n_obs])?;
            }
            all_in = self.score(obs, &fit, &mut errs);
            if all_in < 2 {
                return Err(EstimateError::NoConsensus {
                    inliers: all_in,
                    usable: n_obs,
                });
            }
            for (k, e) in errs[..n_obs].iter().enumerate() {
                inlier[k] = e.0 <= cfg.tag_rot_gate && e.1 <= cfg.tag_trans_gate;
            }
        }
        for (k, o) in obs.iter().enumerate() {
            let (rot_err, trans_err) = errs[k];
            outcomes[o.det].status = if inlier[k] {
                TagStatus::Used { rot_err, trans_err }
            } else {
                flags.insert(Flags::OUTLIERS);
                TagStatus::Rejected(TagRejection::Outlier { rot_err, trans_err })
            };
        }
        flags.insert(fit.flags);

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
        if fit.angle < j.lower - cfg.limit_tolerance || fit.angle > j.upper + cfg.limit_tolerance {
            flags.insert(Flags::OUT_OF_RANGE);
        }

        let mut quality = (-0.5 * (fit.angle_std / cfg.quality_std_ref).powi(2)).exp()
            * (-0.5 * (fit.residual / cfg.max_joint_residual).powi(2)).exp();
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

        Ok(Measurement {
            angle: fit.angle,
            angle_std: fit.angle_std,
            residual: fit.residual,
            base_pose: fit.base_pose,
            flags,
            quality,
            joints: fit.joints,
            n_joints: fit.n_joints,
            tags: outcomes,
            n_tags: n_det,
        })
    }

    /// Tag errors against a fit; returns the number within the gates.
    fn score(&self, obs: &[Obs], fit: &Fit, errs: &mut [(f64, f64); MAX_DETECTIONS]) -> usize {
        let links = self.geom.all_links_in_base(fit.angle);
        let mut n = 0;
        for (k, o) in obs.iter().enumerate() {
            let pred = fit.base_pose * links[o.link] * self.geom.tags()[o.tag].pose;
            let rot_err = pred.rotation.angle_to(&o.meas.rotation);
            let trans_err = (pred.translation.vector - o.meas.translation.vector).norm();
            errs[k] = (rot_err, trans_err);
            if rot_err <= self.config.tag_rot_gate && trans_err <= self.config.tag_trans_gate {
                n += 1;
            }
        }
        n
    }

    /// Best hypothesis from tag pairs across a joint: (fit, inlier count).
    fn consensus(&self, obs: &[Obs]) -> Option<(Fit, usize)> {
        let cfg = &self.config;
        let mut best: Option<(Fit, usize, f64)> = None;
        let mut errs = [(0.0, 0.0); MAX_DETECTIONS];
        for b in obs {
            let link = &self.geom.links()[b.link];
            let (Some(p), Some(m)) = (link.parent, link.motion) else {
                continue;
            };
            for a in obs.iter().filter(|a| a.link == p) {
                let rel = link.origin.rotation.inverse()
                    * a.link_pose.rotation.inverse()
                    * b.link_pose.rotation;
                let (phi, residual) = project_onto_axis(&rel, &m.axis);
                if residual > cfg.max_joint_residual {
                    continue;
                }
                let Some((angle, _)) = chair_angle(&self.geom, b.link, phi) else {
                    continue;
                };
                let base_pose = a.link_pose * self.geom.link_in_base(p, angle).inverse();
                let hyp = Fit {
                    angle,
                    angle_std: 0.0,
                    residual,
                    base_pose,
                    flags: Flags::default(),
                    joints: [JointMeasurement {
                        link: 0,
                        angle: 0.0,
                        angle_std: 0.0,
                        residual: 0.0,
                        used: false,
                    }; MAX_LINKS],
                    n_joints: 0,
                };
                let count = self.score(obs, &hyp, &mut errs);
                let cost: f64 = errs[..obs.len()]
                    .iter()
                    .filter(|e| e.0 <= cfg.tag_rot_gate && e.1 <= cfg.tag_trans_gate)
                    .map(|e| (e.0 / cfg.tag_rot_gate).powi(2) + (e.1 / cfg.tag_trans_gate).powi(2))
                    .sum();
                let better = match &best {
                    None => true,
                    Some((_, c, k)) => count > *c || (count == *c && cost < *k),
                };
                if better {
                    best = Some((hyp, count, cost));
                }
            }
        }
        best.map(|(f, c, _)| (f, c))
    }

    /// Least-squares-style fit to the inlier observations.
    fn fit(&self, obs: &[Obs], inlier: &[bool]) -> Result<Fit, EstimateError> {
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

        // Joint measurements.
        let mut joints = [JointMeasurement {
            link: 0,
            angle: 0.0,
            angle_std: 0.0,
            residual: 0.0,
            used: false,
        }; MAX_LINKS];
        let mut n_joints = 0;
        for l in 1..nl {
            let link = &self.geom.links()[l];
            let (Some(p), Some(m)) = (link.parent, link.motion) else {
                continue;
            };
            let (Some(pp), Some(pc)) = (poses[p], poses[l]) else {
                continue;
            };
            let rel = link.origin.rotation.inverse() * pp.rotation.inverse() * pc.rotation;
            let (phi, residual) = project_onto_axis(&rel, &m.axis);
            let Some((angle, mult)) = chair_angle(&self.geom, l, phi) else {
                continue;
            };
            let var = (1.0 / acc[p].w_rot + 1.0 / acc[l].w_rot) / (mult * mult);
            joints[n_joints] = JointMeasurement {
                link: l,
                angle,
                angle_std: var.sqrt(),
                residual,
                used: false,
            };
            n_joints += 1;
        }
        if n_joints == 0 {
            let mut missing = String::new();
            for (pose, link) in poses.iter().zip(self.geom.links()) {
                if pose.is_none() {
                    if !missing.is_empty() {
                        missing.push_str(", ");
                    }
                    missing.push_str(&link.name);
                }
            }
            return Err(EstimateError::AngleUnobservable { missing });
        }
        let mut flags = Flags::default();
        let any_ok = joints[..n_joints]
            .iter()
            .any(|j| j.residual <= cfg.max_joint_residual);
        if !any_ok {
            flags.insert(Flags::HIGH_RESIDUAL);
        }
        // Fuse: inverse-variance weighted, around the first measurement to avoid wrap issues.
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
            swa += w * wrap(j.angle - reference);
            swr += w * j.residual;
        }
        if used < self.n_angle_links {
            flags.insert(Flags::PARTIAL_JOINTS);
        }
        let angle = reference + swa / sw;
        let angle_std = (1.0 / sw).sqrt();
        let residual = swr / sw;

        // Base pose: from the base link's tags, else through the model from the other links.
        let base_pose = match poses[0] {
            Some(p) => p,
            None => {
                flags.insert(Flags::BASE_FROM_MODEL);
                let links = self.geom.all_links_in_base(angle);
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
                b.pose().ok_or_else(|| EstimateError::AngleUnobservable {
                    missing: self.geom.base_link().to_string(),
                })?
            }
        };
        Ok(Fit {
            angle,
            angle_std,
            residual,
            base_pose,
            flags,
            joints,
            n_joints,
        })
    }
}
