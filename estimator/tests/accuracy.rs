//! Accuracy over random chair states with the reference noise.

use estimator::synthetic::{self, ChairState, Noise};
use estimator::{Estimator, EstimatorConfig, Flags, TagRejection, TagStatus};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn camera() -> Isometry3<f64> {
    // Head camera roughly 1.3 m up, looking forward and down.
    Isometry3::from_parts(
        Translation3::new(0.05, 0.0, 1.3),
        UnitQuaternion::from_euler_angles(-2.2, 0.0, -std::f64::consts::FRAC_PI_2),
    )
}

struct Stats {
    rms_deg: f64,
    max_deg: f64,
    base_rot_max_deg: f64,
    base_trans_max: f64,
}

fn run(seed: u64, outliers: bool) -> Stats {
    let geom = synthetic::reference_chair();
    let chair = synthetic::SyntheticChair::reference();
    let est = Estimator::new(geom.clone(), EstimatorConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dets = Vec::new();
    let (mut sq, mut max, mut brm, mut btm) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let n = 1000;
    for _ in 0..n {
        let state = chair.random_state(&mut rng);
        let cam = camera();
        chair.detections(&state, &cam, &Noise::reference(), &mut rng, &mut dets);
        let bad = if outliers {
            chair.one_outlier_per_link(&mut dets, &mut rng)
        } else {
            Vec::new()
        };
        let m = est.estimate(&cam, &dets).expect("estimate");
        let e = (m.angle - state.angle).to_degrees();
        sq += e * e;
        max = max.max(e.abs());
        brm = brm.max(
            m.base_pose
                .rotation
                .angle_to(&state.base_pose.rotation)
                .to_degrees(),
        );
        btm = btm.max((m.base_pose.translation.vector - state.base_pose.translation.vector).norm());
        if outliers {
            for t in m.tags() {
                let is_bad = bad.contains(&t.tag_id);
                let rejected =
                    matches!(t.status, TagStatus::Rejected(TagRejection::Outlier { .. }));
                assert_eq!(is_bad, rejected, "tag {} status {:?}", t.tag_id, t.status);
            }
            assert!(m.flags.contains(Flags::OUTLIERS));
        } else {
            assert_eq!(m.used_count(), dets.len(), "{:?}", m.tags());
        }
    }
    Stats {
        rms_deg: (sq / n as f64).sqrt(),
        max_deg: max,
        base_rot_max_deg: brm,
        base_trans_max: btm,
    }
}

#[test]
fn noise_free_is_exact() {
    let geom = synthetic::reference_chair();
    let chair = synthetic::SyntheticChair::reference();
    let est = Estimator::new(geom.clone(), EstimatorConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut dets = Vec::new();
    for _ in 0..100 {
        let state = chair.random_state(&mut rng);
        chair.detections(&state, &camera(), &Noise::NONE, &mut rng, &mut dets);
        let m = est.estimate(&camera(), &dets).unwrap();
        assert!((m.angle - state.angle).abs() < 1e-9);
        assert!(m.residual < 1e-7);
        assert!(m.base_pose.rotation.angle_to(&state.base_pose.rotation) < 1e-9);
        assert!(
            (m.base_pose.translation.vector - state.base_pose.translation.vector).norm() < 1e-9
        );
        assert!(m.flags.is_empty(), "{:?}", m.flags);
        // back-seat, back-legs and seat-legs (through the mimic)
        assert_eq!(m.joints().len(), 3);
    }
}

#[test]
fn reference_noise_1000_states() {
    let s = run(42, false);
    eprintln!(
        "clean: rms {:.3} deg, max {:.3} deg, base rot max {:.3} deg, base trans max {:.4} m",
        s.rms_deg, s.max_deg, s.base_rot_max_deg, s.base_trans_max
    );
    assert!(s.rms_deg <= 0.5, "rms {}", s.rms_deg);
    assert!(s.max_deg <= 2.0, "max {}", s.max_deg);
    assert!(s.base_trans_max < 0.02);
    assert!(s.base_rot_max_deg < 2.0);
}

#[test]
fn one_outlier_per_link_1000_states() {
    let s = run(7, true);
    eprintln!(
        "outliers: rms {:.3} deg, max {:.3} deg, base rot max {:.3} deg, base trans max {:.4} m",
        s.rms_deg, s.max_deg, s.base_rot_max_deg, s.base_trans_max
    );
    assert!(s.rms_deg <= 0.5, "rms {}", s.rms_deg);
    assert!(s.max_deg <= 2.0, "max {}", s.max_deg);
    assert!(s.base_trans_max < 0.025);
}

#[test]
fn state_is_unchanged_by_camera_pose() {
    // The same tags seen from two camera poses give the same estimate (no noise).
    let geom = synthetic::reference_chair();
    let chair = synthetic::SyntheticChair::reference();
    let est = Estimator::new(geom.clone(), EstimatorConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let state = ChairState {
        base_pose: Isometry3::translation(1.0, 0.2, 0.0),
        angle: 0.7,
    };
    let mut dets = Vec::new();
    for _ in 0..10 {
        let cam = Isometry3::from_parts(
            Translation3::new(rng.random(), rng.random(), 1.0 + rng.random::<f64>()),
            synthetic::random_rotation(&mut rng),
        );
        chair.detections(&state, &cam, &Noise::NONE, &mut rng, &mut dets);
        let m = est.estimate(&cam, &dets).unwrap();
        assert!((m.angle - 0.7).abs() < 1e-9);
    }
}
