//! Synthetic detections from a known chair state, for tests, benchmarks and the simulator.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use crate::detection::{Detection, Uncertainty};
use crate::geometry::{ChairGeometry, ChairJoint, ChairJointKind, TagSpec};

/// Detection noise, applied independently to every tag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Standard deviation (rad) of each component of the rotation-vector error, applied in
    /// the tag frame.
    pub rot_sigma: f64,
    /// Standard deviation (m) of each component of the position error, in the camera frame.
    pub trans_sigma: f64,
}

impl Noise {
    /// No noise.
    pub const NONE: Noise = Noise {
        rot_sigma: 0.0,
        trans_sigma: 0.0,
    };

    /// The reference noise: 0.5 deg and 2 mm per axis.
    pub fn reference() -> Self {
        Self {
            rot_sigma: 0.5_f64.to_radians(),
            trans_sigma: 0.002,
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

/// The noise-free pose of tag `tag` (index into the geometry) in the camera frame.
pub fn true_tag_in_camera(
    geom: &ChairGeometry,
    state: &ChairState,
    camera_pose: &Isometry3<f64>,
    tag: usize,
) -> Isometry3<f64> {
    camera_pose.inverse() * geom.tag_in_robot(tag, &state.base_pose, state.angle)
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

/// Detections of every tag of the chair (one per tag, in geometry order) with noise, appended
/// to `out` (cleared first).
pub fn detections<R: Rng + ?Sized>(
    geom: &ChairGeometry,
    state: &ChairState,
    camera_pose: &Isometry3<f64>,
    noise: &Noise,
    rng: &mut R,
    out: &mut Vec<Detection>,
) {
    out.clear();
    for (i, t) in geom.tags().iter().enumerate() {
        let p = perturb(&true_tag_in_camera(geom, state, camera_pose, i), noise, rng);
        out.push(Detection {
            uncertainty: Uncertainty::Default,
            ..Detection::from_pose(t.id, &p)
        });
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

/// A random chair state: angle uniform over the joint range, base position uniform in a box in
/// front of the robot (x 0.6–1.4 m, y ±0.5 m, z ±0.1 m) and a uniformly random orientation.
pub fn random_state<R: Rng + ?Sized>(geom: &ChairGeometry, rng: &mut R) -> ChairState {
    let j = geom.joint();
    let angle = j.lower + (j.upper - j.lower) * rng.random::<f64>();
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

/// A chair-like reference geometry for tests and benchmarks that must not depend on the asset
/// files: `chair_back` (base), `chair_seat` on revolute `seat_joint` (axis -y, [0, 1.5] rad),
/// `chair_legs` on `legs_joint`, a mimic of `seat_joint` (multiplier 0.8) attached to the back;
/// 8 tags: 3 on the back (ids 0–2), 3 on the seat (10–12), 2 on the legs (20–21).
pub fn reference_chair() -> ChairGeometry {
    let iso = |x: f64, y: f64, z: f64, r: f64, p: f64, yaw: f64| {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(r, p, yaw),
        )
    };
    let joints = [
        ChairJoint {
            name: "seat_joint".into(),
            parent: "chair_back".into(),
            child: "chair_seat".into(),
            origin: iso(0.0, 0.0, 0.45, 0.0, 0.0, 0.0),
            kind: ChairJointKind::Revolute {
                axis: -Vector3::y_axis(),
                lower: 0.0,
                upper: 1.5,
            },
        },
        ChairJoint {
            name: "legs_joint".into(),
            parent: "chair_back".into(),
            child: "chair_legs".into(),
            origin: iso(0.05, 0.0, 0.30, 0.0, 0.2, 0.0),
            kind: ChairJointKind::Mimic {
                axis: Vector3::y_axis(),
                leader: "seat_joint".into(),
                multiplier: 0.8,
                offset: 0.0,
            },
        },
    ];
    let fh = std::f64::consts::FRAC_PI_2;
    let tag = |id: u32, link: &str, pose: Isometry3<f64>| TagSpec {
        id,
        link: link.into(),
        pose,
        size: 0.06,
    };
    let tags = [
        tag(0, "chair_back", iso(-0.02, 0.15, 0.75, 0.0, -fh, 0.0)),
        tag(1, "chair_back", iso(-0.02, -0.15, 0.75, 0.0, -fh, 0.0)),
        tag(2, "chair_back", iso(-0.02, 0.0, 0.55, 0.0, -fh, 0.3)),
        tag(10, "chair_seat", iso(0.25, 0.15, 0.02, 0.0, 0.0, 0.0)),
        tag(11, "chair_seat", iso(0.25, -0.15, 0.02, 0.0, 0.0, 0.5)),
        tag(12, "chair_seat", iso(0.10, 0.0, 0.02, 0.0, 0.0, -0.4)),
        tag(20, "chair_legs", iso(0.0, 0.18, -0.15, fh, 0.0, 0.0)),
        tag(21, "chair_legs", iso(0.0, -0.18, -0.15, -fh, 0.0, 0.0)),
    ];
    match ChairGeometry::new("chair_back", &joints, &tags) {
        Ok(g) => g,
        // The literal above is valid; a failure here is a bug in this crate.
        Err(e) => panic!("reference chair geometry is invalid: {e}"),
    }
}
