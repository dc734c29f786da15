//! Synthetic detections from a known chair state, for tests, benchmarks and the simulator.
//!
//! The generator shares nothing with what it checks but the chair's URDF: it places the tags
//! with `model`'s forward kinematics of the URDF links they are fixed to ([`SyntheticChair`]),
//! not through the estimator's [`ChairGeometry`] (its bodies, folded tag poses and
//! derivatives), and draws its own noise.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use model::{LinkId, RobotModel};

use crate::detection::{Detection, Uncertainty};
use crate::geometry::{ChairGeometry, TagSpec};

/// Detection noise, applied independently to every tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation (rad) of each component of the rotation-vector error, applied in
    /// the tag frame.
    pub rot_sigma: f64,
    /// Standard deviation (m) of each component of the position error, in the camera frame.
    pub trans_sigma: f64,
    /// Whether each detection states these variances as its own uncertainty (a detector that
    /// reports its covariance); otherwise detections carry [`Uncertainty::Default`].
    pub stated: bool,
}

impl Noise {
    /// No noise.
    pub const NONE: Noise = Noise {
        rot_sigma: 0.0,
        trans_sigma: 0.0,
        stated: false,
    };

    /// The issue's reference noise: 0.5 deg and 2 mm per axis (the estimator's default
    /// uncertainty, so not stated per detection).
    pub fn reference() -> Self {
        Self {
            rot_sigma: 0.5_f64.to_radians(),
            trans_sigma: 0.002,
            stated: false,
        }
    }

    /// Noise of `rot_deg` degrees and `trans_mm` millimetres per axis, stated by each detection.
    pub fn stated(rot_deg: f64, trans_mm: f64) -> Self {
        Self {
            rot_sigma: rot_deg.to_radians(),
            trans_sigma: trans_mm * 1e-3,
            stated: true,
        }
    }

    /// The noise levels that the benchmark and the calibration tests measure: 0.5 deg / 2 mm
    /// (the reference), 1 deg / 3 mm and 2 deg / 5 mm per axis, each stated per detection.
    pub fn levels() -> [Noise; 3] {
        [
            Noise::stated(0.5, 2.0),
            Noise::stated(1.0, 3.0),
            Noise::stated(2.0, 5.0),
        ]
    }

    fn uncertainty(&self) -> Uncertainty {
        if self.stated && self.rot_sigma > 0.0 && self.trans_sigma > 0.0 {
            Uncertainty::Variances {
                translation: self.trans_sigma * self.trans_sigma,
                rotation: self.rot_sigma * self.rot_sigma,
            }
        } else {
            Uncertainty::Default
        }
    }
}

/// A chair state: base pose in the robot frame and chair angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChairState {
    /// Base link pose in the robot frame.
    pub base_pose: Isometry3<f64>,
    /// Chair angle (rad).
    pub angle: f64,
}

/// A standard normal sample (Box–Muller).
pub fn gaussian<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniformly distributed random rotation.
pub fn random_rotation<R: Rng + ?Sized>(rng: &mut R) -> UnitQuaternion<f64> {
    let q = nalgebra::Quaternion::new(gaussian(rng), gaussian(rng), gaussian(rng), gaussian(rng));
    UnitQuaternion::try_new(q, 1e-9).unwrap_or_else(UnitQuaternion::identity)
}

/// A random rotation of exactly `angle` rad about a uniformly random axis.
pub fn random_rotation_by<R: Rng + ?Sized>(rng: &mut R, angle: f64) -> UnitQuaternion<f64> {
    let v = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng));
    match nalgebra::Unit::try_new(v, 1e-9) {
        Some(axis) => UnitQuaternion::from_axis_angle(&axis, angle),
        None => UnitQuaternion::identity(),
    }
}

/// Applies `noise` to a tag pose in the camera frame.
pub fn perturb<R: Rng + ?Sized>(
    pose: &Isometry3<f64>,
    noise: &Noise,
    rng: &mut R,
) -> Isometry3<f64> {
    let rv = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * noise.rot_sigma;
    let tv = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * noise.trans_sigma;
    Translation3::from(tv) * pose * UnitQuaternion::from_scaled_axis(rv)
}

/// The chair as the generator sees it: the URDF model and each tag on the URDF link it is
/// fixed to.
#[derive(Debug, Clone)]
pub struct SyntheticChair {
    model: RobotModel,
    /// (id, link, pose of the tag in that link's frame).
    tags: Vec<(u32, LinkId, Isometry3<f64>)>,
    lower: f64,
    upper: f64,
}

/// Why a [`SyntheticChair`] cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SyntheticChairError {
    /// The chair does not have exactly one joint variable.
    #[error("the chair must have exactly one joint variable, found {0}")]
    JointCount(usize),
    /// A tag names a link the chair does not have.
    #[error("tag {0}: {1}")]
    TagLink(u32, model::ModelError),
}

impl SyntheticChair {
    /// The generator for a chair model with one joint variable and these tags.
    pub fn new(model: &RobotModel, tags: &[TagSpec]) -> Result<Self, SyntheticChairError> {
        if model.dof() != 1 {
            return Err(SyntheticChairError::JointCount(model.dof()));
        }
        let limits = model.variables()[0].limits;
        let (lower, upper) = if limits.lower.is_finite() && limits.upper.is_finite() {
            (limits.lower, limits.upper)
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        let tags = tags
            .iter()
            .map(|t| {
                model
                    .link_id(&t.link)
                    .map(|l| (t.id, l, t.pose))
                    .map_err(|e| SyntheticChairError::TagLink(t.id, e))
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            model: model.clone(),
            tags,
            lower,
            upper,
        })
    }

    /// The generator for the same chair and tags as an estimator geometry.
    pub fn for_geometry(
        geom: &ChairGeometry,
        tags: &[TagSpec],
    ) -> Result<Self, SyntheticChairError> {
        Self::new(geom.model(), tags)
    }

    /// The built-in reference chair ([`REFERENCE_CHAIR_URDF`], [`reference_tags`]).
    pub fn reference() -> Self {
        let model = match RobotModel::from_urdf_str(REFERENCE_CHAIR_URDF) {
            Ok(m) => m,
            // The literal is valid; a failure here is a bug in this crate.
            Err(e) => panic!("reference chair URDF is invalid: {e}"),
        };
        match Self::new(&model, &reference_tags()) {
            Ok(c) => c,
            Err(e) => panic!("reference chair tags are invalid: {e}"),
        }
    }

    /// Number of tags.
    pub fn tag_count(&self) -> usize {
        self.tags.len()
    }

    /// The tag ids, in placement order.
    pub fn tag_ids(&self) -> impl Iterator<Item = u32> + '_ {
        self.tags.iter().map(|t| t.0)
    }

    /// Name of the URDF link carrying tag `id`.
    pub fn tag_link(&self, id: u32) -> Option<&str> {
        self.tags
            .iter()
            .find(|t| t.0 == id)
            .map(|t| self.model.link_name(self.model.rigid_root(t.1)))
    }

    /// The joint range of the chair angle (a continuous joint: one turn).
    pub fn range(&self) -> (f64, f64) {
        (self.lower, self.upper)
    }

    /// The noise-free pose of every tag in the camera frame, in placement order.
    pub fn true_tags_in_camera(
        &self,
        state: &ChairState,
        camera_pose: &Isometry3<f64>,
    ) -> Vec<(u32, Isometry3<f64>)> {
        let poses = self.model.link_poses(&[state.angle]);
        let to_cam = camera_pose.inverse() * state.base_pose;
        self.tags
            .iter()
            .map(|(id, l, p)| (*id, to_cam * poses[l.0] * p))
            .collect()
    }

    /// Detections of every tag (one per tag, in placement order) with noise, appended to `out`
    /// (cleared first).
    pub fn detections<R: Rng + ?Sized>(
        &self,
        state: &ChairState,
        camera_pose: &Isometry3<f64>,
        noise: &Noise,
        rng: &mut R,
        out: &mut Vec<Detection>,
    ) {
        out.clear();
        for (id, pose) in self.true_tags_in_camera(state, camera_pose) {
            let p = perturb(&pose, noise, rng);
            out.push(Detection {
                uncertainty: noise.uncertainty(),
                ..Detection::from_pose(id, &p)
            });
        }
    }

    /// A random chair state: angle uniform over the joint range, base position uniform in a
    /// box in front of the robot (x 0.6–1.4 m, y ±0.5 m, z ±0.1 m) and a uniformly random
    /// orientation.
    pub fn random_state<R: Rng + ?Sized>(&self, rng: &mut R) -> ChairState {
        let angle = self.lower + (self.upper - self.lower) * rng.random::<f64>();
        let t = Vector3::new(
            rng.random_range(0.6..1.4),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.1..0.1),
        );
        ChairState {
            base_pose: Isometry3::from_parts(t.into(), random_rotation(rng)),
            angle,
        }
    }

    /// Replaces one detection of each link that has any by a gross outlier (rotation 20–180
    /// deg, translation 0–10 cm); returns the ids made outliers.
    pub fn one_outlier_per_link<R: Rng + ?Sized>(
        &self,
        dets: &mut [Detection],
        rng: &mut R,
    ) -> Vec<u32> {
        let mut bad = Vec::new();
        for l in 0..self.model.links().len() {
            let link = LinkId(l);
            if self.model.rigid_root(link) != link {
                continue;
            }
            let idx: Vec<usize> = (0..dets.len())
                .filter(|&i| {
                    self.tags
                        .iter()
                        .any(|t| t.0 == dets[i].tag_id && self.model.rigid_root(t.1) == link)
                })
                .collect();
            if idx.is_empty() {
                continue;
            }
            let k = idx[rng.random_range(0..idx.len())];
            let rot = rng.random_range(20.0_f64..180.0).to_radians();
            let tr = rng.random_range(0.0..0.10);
            make_outlier(&mut dets[k], rot, tr, rng);
            bad.push(dets[k].tag_id);
        }
        bad
    }
}

/// Replaces `d` by a gross outlier: its rotation is turned by `rot_err` rad about a random
/// axis (in the tag frame) and its position moved by `trans_err` m in a random direction.
pub fn make_outlier<R: Rng + ?Sized>(d: &mut Detection, rot_err: f64, trans_err: f64, rng: &mut R) {
    let q = UnitQuaternion::new_normalize(d.rotation) * random_rotation_by(rng, rot_err);
    let dir = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng));
    let dir = dir.try_normalize(1e-9).unwrap_or_else(Vector3::x);
    d.rotation = *q.quaternion();
    d.translation += dir * trans_err;
}

/// A chair-like reference chair for tests and benchmarks that must not depend on the asset
/// files: `chair_back` (base), `chair_seat` on revolute `seat_joint` (axis -y, [0, 1.5] rad),
/// `chair_legs` on `legs_joint`, a mimic of `seat_joint` (multiplier 0.8) attached to the back.
pub const REFERENCE_CHAIR_URDF: &str = r#"<?xml version="1.0"?>
<robot name="reference_chair">
  <link name="chair_back"/>
  <link name="chair_seat"/>
  <link name="chair_legs"/>
  <joint name="seat_joint" type="revolute">
    <parent link="chair_back"/>
    <child link="chair_seat"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.5" velocity="1.0" effort="50"/>
  </joint>
  <joint name="legs_joint" type="revolute">
    <parent link="chair_back"/>
    <child link="chair_legs"/>
    <origin xyz="0.05 0 0.30" rpy="0 0.2 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="1.5" velocity="1.0" effort="50"/>
    <mimic joint="seat_joint" multiplier="0.8" offset="0"/>
  </joint>
</robot>
"#;

/// The reference chair's 8 tags: 3 on the back (ids 0–2), 3 on the seat (10–12), 2 on the
/// legs (20–21).
pub fn reference_tags() -> Vec<TagSpec> {
    let iso = |x: f64, y: f64, z: f64, r: f64, p: f64, yaw: f64| {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(r, p, yaw),
        )
    };
    let fh = std::f64::consts::FRAC_PI_2;
    let tag = |id: u32, link: &str, pose: Isometry3<f64>| TagSpec {
        id,
        link: link.into(),
        pose,
        size: 0.06,
    };
    vec![
        tag(0, "chair_back", iso(-0.02, 0.15, 0.75, 0.0, -fh, 0.0)),
        tag(1, "chair_back", iso(-0.02, -0.15, 0.75, 0.0, -fh, 0.0)),
        tag(2, "chair_back", iso(-0.02, 0.0, 0.55, 0.0, -fh, 0.3)),
        tag(10, "chair_seat", iso(0.25, 0.15, 0.02, 0.0, 0.0, 0.0)),
        tag(11, "chair_seat", iso(0.25, -0.15, 0.02, 0.0, 0.0, 0.5)),
        tag(12, "chair_seat", iso(0.10, 0.0, 0.02, 0.0, 0.0, -0.4)),
        tag(20, "chair_legs", iso(0.0, 0.18, -0.15, fh, 0.0, 0.0)),
        tag(21, "chair_legs", iso(0.0, -0.18, -0.15, -fh, 0.0, 0.0)),
    ]
}

/// The estimator geometry of the reference chair.
pub fn reference_chair() -> ChairGeometry {
    match ChairGeometry::from_urdf_str(REFERENCE_CHAIR_URDF, &reference_tags()) {
        Ok(g) => g,
        // The literal above is valid; a failure here is a bug in this crate.
        Err(e) => panic!("reference chair geometry is invalid: {e}"),
    }
}
