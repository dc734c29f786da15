//! The simulated camera: the scene's AR tags as a detector would report them.
//!
//! A tag is reported when it lies in front of the camera, faces it (its outward normal within
//! [`CameraConfig::max_view_angle`] of the line of sight), when the scene gives intrinsics,
//! projects inside the image, and no link of the robot or of the chair is in the line of sight
//! to its centre ([`CameraConfig::occlusion`], against the collision shapes). Its pose gets
//! independent Gaussian noise (a rotation vector in the tag frame, a translation in the camera
//! frame) and each tag drops out with a probability.
//!
//! This generator shares no code with the estimator: it computes tag poses from `model`'s
//! forward kinematics of the chair URDF, so the estimator's own geometry is checked against it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::Deserialize;

use model::scene::{Intrinsics, TagPlacement};
use model::LinkId;

/// Camera noise and visibility settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Frames per second.
    pub rate_hz: f64,
    /// Standard deviation of each rotation-vector component of a tag's pose error (rad).
    pub rot_sigma: f64,
    /// Standard deviation of each position component of a tag's pose error (m).
    pub trans_sigma: f64,
    /// Probability that a visible tag is missing from a frame.
    pub dropout: f64,
    /// Largest angle between a tag's outward normal and the direction to the camera (rad).
    pub max_view_angle: f64,
    /// Closest distance along the optical axis at which a tag is detected (m).
    pub min_depth: f64,
    /// Whether the robot's and the chair's links hide the tags behind them (the line of sight
    /// from the camera to a tag's centre against the collision shapes, the camera's own link
    /// and the tag's own link left out).
    pub occlusion: bool,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            rate_hz: 30.0,
            rot_sigma: 0.5_f64.to_radians(),
            trans_sigma: 0.002,
            dropout: 0.05,
            max_view_angle: 75_f64.to_radians(),
            min_depth: 0.1,
            occlusion: true,
        }
    }
}

/// A tag resolved against the chair model.
#[derive(Debug, Clone)]
pub(crate) struct CameraTag {
    pub id: u32,
    pub link: LinkId,
    pub pose: Isometry3<f64>,
}

impl CameraTag {
    pub fn resolve(
        tag: &TagPlacement,
        chair: &model::RobotModel,
    ) -> Result<Self, model::ModelError> {
        Ok(CameraTag {
            id: tag.id,
            link: chair.link_id(&tag.link)?,
            pose: tag.pose,
        })
    }
}

/// A standard normal sample (Box-Muller).
fn gaussian<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn gaussian3<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * sigma
}

/// Whether a tag at `in_camera` (its pose in the optical frame: z forward) is seen.
pub(crate) fn visible(
    in_camera: &Isometry3<f64>,
    config: &CameraConfig,
    intrinsics: Option<&Intrinsics>,
) -> bool {
    let p = in_camera.translation.vector;
    if p.z < config.min_depth {
        return false;
    }
    let normal = in_camera.rotation * Vector3::z();
    let to_camera = -p / p.norm();
    if normal.dot(&to_camera) < config.max_view_angle.cos() {
        return false;
    }
    match intrinsics {
        None => true,
        Some(k) => {
            let u = k.fx * p.x / p.z + k.cx;
            let v = k.fy * p.y / p.z + k.cy;
            (0.0..k.width as f64).contains(&u) && (0.0..k.height as f64).contains(&v)
        }
    }
}

/// `in_camera` with the configured noise applied.
pub(crate) fn perturb<R: Rng + ?Sized>(
    in_camera: &Isometry3<f64>,
    config: &CameraConfig,
    rng: &mut R,
) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_scaled_axis(gaussian3(rng, config.rot_sigma));
    let shift = Translation3::from(gaussian3(rng, config.trans_sigma));
    shift * in_camera * rot
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_tag_facing_the_camera_in_front_is_seen_one_facing_away_is_not() {
        let c = CameraConfig::default();
        // In front, normal pointing back at the camera (tag z = -camera z).
        let facing = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        assert!(visible(&facing, &c, None));
        let away = Isometry3::translation(0.0, 0.0, 1.0);
        assert!(!visible(&away, &c, None));
        let behind = Isometry3::from_parts(Translation3::new(0.0, 0.0, -1.0), facing.rotation);
        assert!(!visible(&behind, &c, None));
        let k = Intrinsics {
            fx: 320.0,
            fy: 320.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
        };
        // 56 degrees off the axis: faces the camera well enough, but outside a 90-degree image.
        let aside = Isometry3::from_parts(Translation3::new(1.5, 0.0, 1.0), facing.rotation);
        assert!(visible(&aside, &c, None));
        assert!(!visible(&aside, &c, Some(&k)));
    }

    #[test]
    fn noise_has_the_configured_spread() {
        let c = CameraConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let n = 4000;
        let mut sq = 0.0;
        for _ in 0..n {
            let p = perturb(&Isometry3::identity(), &c, &mut rng);
            sq += p.translation.vector.norm_squared();
        }
        let rms_axis = (sq / (3.0 * n as f64)).sqrt();
        assert!(
            (rms_axis - c.trans_sigma).abs() < 0.1 * c.trans_sigma,
            "{rms_axis}"
        );
    }
}
