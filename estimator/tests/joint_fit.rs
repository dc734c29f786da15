//! The joint fit of angle and base pose on the project's chair and scene tags, against the
//! independent generator (`model`'s forward kinematics of the URDF, its own noise): precision
//! at the reference noise, robustness at 2 deg / 5 mm, the back hidden, and calibrated
//! standard deviations.

use std::path::PathBuf;

use estimator::synthetic::{ChairState, Noise, SyntheticChair};
use estimator::{project_onto_axis, ChairGeometry, Estimator, EstimatorConfig, TagSpec};
use model::scene::Scene;
use model::RobotModel;
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

struct Rig {
    est: Estimator,
    chair: SyntheticChair,
    camera: Isometry3<f64>,
}

fn rig() -> Rig {
    let root = assets().join("..");
    let scene = Scene::from_file(assets().join("scene.toml")).unwrap();
    let tags: Vec<TagSpec> = scene.tags.clone();
    let urdf = root.join(&scene.chair.urdf);
    let chair_model = RobotModel::from_urdf_file(&urdf).unwrap();
    let robot = RobotModel::from_urdf_file(root.join(&scene.robot.urdf)).unwrap();
    Rig {
        est: Estimator::new(
            ChairGeometry::from_model(&chair_model, &tags).unwrap(),
            EstimatorConfig::default(),
        ),
        chair: SyntheticChair::new(&chair_model, &tags).unwrap(),
        camera: scene.camera_pose_at_rest(&robot).unwrap(),
    }
}

#[derive(Debug, Default)]
struct Stats {
    n: usize,
    failures: usize,
    angle_sq: f64,
    angle_max: f64,
    std_sq: f64,
    sigma_max: f64,
    base_sq: f64,
    base_max: f64,
    yaw_sq: f64,
}

impl Stats {
    fn angle_rms(&self) -> f64 {
        (self.angle_sq / self.n as f64).sqrt().to_degrees()
    }
    fn std_rms(&self) -> f64 {
        (self.std_sq / self.n as f64).sqrt().to_degrees()
    }
    fn base_rms_mm(&self) -> f64 {
        (self.base_sq / self.n as f64).sqrt() * 1e3
    }
    fn yaw_rms(&self) -> f64 {
        (self.yaw_sq / self.n as f64).sqrt().to_degrees()
    }
}

/// Runs `frames` random states; `keep` selects the visible tags; with `outliers` one tag per
/// link is a gross outlier, which must be the ones rejected.
fn run(
    r: &Rig,
    noise: Noise,
    frames: usize,
    outliers: bool,
    keep: impl Fn(u32) -> bool,
    seed: u64,
) -> Stats {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dets = Vec::new();
    let mut s = Stats::default();
    for _ in 0..frames {
        let state: ChairState = r.chair.random_state(&mut rng);
        r.chair
            .detections(&state, &r.camera, &noise, &mut rng, &mut dets);
        dets.retain(|d| keep(d.tag_id));
        let bad = if outliers {
            r.chair.one_outlier_per_link(&mut dets, &mut rng)
        } else {
            Vec::new()
        };
        let m = match r.est.estimate(&r.camera, &dets) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("failure: {e}");
                s.failures += 1;
                continue;
            }
        };
        for t in m.tags() {
            if bad.contains(&t.tag_id) {
                assert!(
                    matches!(t.status, estimator::TagStatus::Rejected(_)),
                    "outlier {} used",
                    t.tag_id
                );
            }
        }
        let e = m.angle - state.angle;
        s.n += 1;
        s.angle_sq += e * e;
        s.angle_max = s.angle_max.max(e.abs());
        s.std_sq += m.angle_std * m.angle_std;
        s.sigma_max = s.sigma_max.max(e.abs() / m.angle_std);
        let d = (m.base_pose.translation.vector - state.base_pose.translation.vector).norm();
        s.base_sq += d * d;
        s.base_max = s.base_max.max(d);
        let rot = m.base_pose.rotation * state.base_pose.rotation.inverse();
        let (yaw, _) = project_onto_axis(&rot, &Vector3::z());
        s.yaw_sq += yaw * yaw;
    }
    s
}

fn all(_: u32) -> bool {
    true
}

/// The bounds at the reference noise: angle RMS <= 0.2 deg, base position RMS <= 3 mm
/// and max <= 8 mm, yaw RMS <= 0.2 deg.
fn check_precision(outliers: bool, seed: u64) {
    let r = rig();
    let s = run(&r, Noise::reference(), 1000, outliers, all, seed);
    eprintln!(
        "outliers {outliers}: {s:?} angle rms {:.3} base rms {:.2} yaw {:.3}",
        s.angle_rms(),
        s.base_rms_mm(),
        s.yaw_rms()
    );
    assert_eq!(s.failures, 0);
    assert!(s.angle_rms() <= 0.2, "angle rms {:.3} deg", s.angle_rms());
    assert!(s.base_rms_mm() <= 3.0, "base rms {:.2} mm", s.base_rms_mm());
    assert!(
        s.base_max * 1e3 <= 8.0,
        "base max {:.2} mm",
        s.base_max * 1e3
    );
    assert!(s.yaw_rms() <= 0.2, "yaw rms {:.3} deg", s.yaw_rms());
}

#[test]
fn reference_noise_precision() {
    check_precision(false, 1);
}

#[test]
fn reference_noise_precision_with_one_outlier_per_link() {
    check_precision(true, 2);
}

#[test]
fn high_noise_stays_within_four_reported_sigmas_and_never_unobservable() {
    let r = rig();
    for outliers in [false, true] {
        let s = run(&r, Noise::stated(2.0, 5.0), 2000, outliers, all, 3);
        eprintln!("outliers {outliers}: {s:?}");
        assert_eq!(s.failures, 0, "false failures with every tag visible");
        assert!(
            s.sigma_max <= 4.0,
            "a frame is off by {:.2} sigma",
            s.sigma_max
        );
    }
}

#[test]
fn back_hidden_angle_from_seat_and_legs() {
    let r = rig();
    let s = run(&r, Noise::reference(), 1000, false, |id| id >= 10, 4);
    eprintln!("{s:?} angle rms {:.3}", s.angle_rms());
    assert_eq!(s.failures, 0);
    assert!(s.angle_rms() <= 0.3, "angle rms {:.3} deg", s.angle_rms());
}

#[test]
fn reported_angle_std_is_calibrated() {
    let r = rig();
    for (k, noise) in Noise::levels().into_iter().enumerate() {
        let s = run(&r, noise, 1000, false, all, 10 + k as u64);
        let ratio = s.std_rms() / s.angle_rms();
        eprintln!(
            "noise {:.1} deg: rms {:.3} deg, reported {:.3} deg, ratio {ratio:.3}",
            noise.rot_sigma.to_degrees(),
            s.angle_rms(),
            s.std_rms()
        );
        assert!((ratio - 1.0).abs() <= 0.25, "ratio {ratio}");
    }
}
