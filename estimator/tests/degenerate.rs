//! Degenerate input: each case gives a clear error or a flagged estimate, never a panic and
//! never a silently wrong angle.

use estimator::synthetic::{self, ChairState, Noise};
use estimator::{
    Detection, EstimateError, Estimator, EstimatorConfig, Flags, TagRejection, TagStatus,
    Uncertainty, MAX_DETECTIONS,
};
use nalgebra::{Isometry3, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const ANGLE: f64 = 0.9;

fn setup() -> (Estimator, Isometry3<f64>, Vec<Detection>) {
    let geom = synthetic::reference_chair();
    let chair = synthetic::SyntheticChair::reference();
    let est = Estimator::new(geom.clone(), EstimatorConfig::default());
    let cam = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 1.3),
        UnitQuaternion::from_euler_angles(-2.2, 0.0, -std::f64::consts::FRAC_PI_2),
    );
    let state = ChairState {
        base_pose: Isometry3::from_parts(
            Translation3::new(1.0, 0.1, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 2.8),
        ),
        angle: ANGLE,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut dets = Vec::new();
    chair.detections(&state, &cam, &Noise::NONE, &mut rng, &mut dets);
    (est, cam, dets)
}

fn status_of(m: &estimator::Measurement, id: u32) -> Vec<TagStatus> {
    m.tags()
        .iter()
        .filter(|t| t.tag_id == id)
        .map(|t| t.status)
        .collect()
}

#[test]
fn no_seat_tags_uses_the_legs_mimic() {
    let (est, cam, mut dets) = setup();
    let full = est.estimate(&cam, &dets).unwrap();
    dets.retain(|d| !(10..=12).contains(&d.tag_id));
    let m = est.estimate(&cam, &dets).unwrap();
    assert!((m.angle - ANGLE).abs() < 1e-9);
    assert!(m.flags.contains(Flags::PARTIAL_JOINTS));
    assert!(m.quality < full.quality);
    assert_eq!(m.joints().len(), 1);
}

#[test]
fn no_legs_tags_uses_the_seat() {
    let (est, cam, mut dets) = setup();
    dets.retain(|d| d.tag_id < 20);
    let m = est.estimate(&cam, &dets).unwrap();
    assert!((m.angle - ANGLE).abs() < 1e-9);
    assert!(m.flags.contains(Flags::PARTIAL_JOINTS));
}

#[test]
fn no_back_tags_uses_seat_and_legs_and_the_base_from_the_model() {
    // The seat-to-legs rotation (1.8 theta through the mimic) observes the angle; the base
    // comes through the model.
    let (est, cam, mut dets) = setup();
    let full = est.estimate(&cam, &dets).unwrap();
    dets.retain(|d| d.tag_id >= 10);
    let m = est.estimate(&cam, &dets).unwrap();
    assert!((m.angle - ANGLE).abs() < 1e-9, "{}", m.angle);
    assert!(m.flags.contains(Flags::BASE_FROM_MODEL));
    assert!(m.flags.contains(Flags::PARTIAL_JOINTS));
    assert_eq!(m.joints().len(), 1);
    assert!((m.joints()[0].rate - 1.8).abs() < 1e-9);
    assert!(m.base_pose.rotation.angle_to(&full.base_pose.rotation) < 1e-9);
    assert!((m.base_pose.translation.vector - full.base_pose.translation.vector).norm() < 1e-9);
}

#[test]
fn only_back_tags_is_unobservable_and_names_the_links() {
    let (est, cam, mut dets) = setup();
    dets.retain(|d| d.tag_id < 10);
    let e = est.estimate(&cam, &dets).unwrap_err();
    assert_eq!(
        e,
        EstimateError::AngleUnobservable {
            missing: "chair_seat, chair_legs".into()
        }
    );
    assert!(e.to_string().contains("chair_seat"));
}

#[test]
fn non_unit_quaternion_is_rejected_per_tag() {
    let (est, cam, mut dets) = setup();
    dets[3].rotation *= 1.5;
    let m = est.estimate(&cam, &dets).unwrap();
    match status_of(&m, dets[3].tag_id)[0] {
        TagStatus::Rejected(TagRejection::NonUnitQuaternion { norm }) => {
            assert!((norm - 1.5).abs() < 1e-9)
        }
        s => panic!("{s:?}"),
    }
    assert!(m.flags.contains(Flags::INVALID_TAGS));
    assert!((m.angle - ANGLE).abs() < 1e-9);
}

#[test]
fn nearly_unit_quaternion_is_renormalised() {
    let (est, cam, mut dets) = setup();
    dets[3].rotation *= 1.0 + 1e-4;
    let m = est.estimate(&cam, &dets).unwrap();
    assert_eq!(m.used_count(), dets.len());
    assert!(m.flags.is_empty());
}

#[test]
fn zero_quaternion_is_rejected() {
    let (est, cam, mut dets) = setup();
    dets[0].rotation = Quaternion::new(0.0, 0.0, 0.0, 0.0);
    let m = est.estimate(&cam, &dets).unwrap();
    assert!(matches!(
        status_of(&m, 0)[0],
        TagStatus::Rejected(TagRejection::NonUnitQuaternion { .. })
    ));
}

#[test]
fn nan_is_rejected_per_tag() {
    let (est, cam, mut dets) = setup();
    dets[0].translation.x = f64::NAN;
    dets[4].rotation.w = f64::INFINITY;
    let m = est.estimate(&cam, &dets).unwrap();
    assert_eq!(
        status_of(&m, dets[0].tag_id)[0],
        TagStatus::Rejected(TagRejection::NonFinite)
    );
    assert_eq!(
        status_of(&m, dets[4].tag_id)[0],
        TagStatus::Rejected(TagRejection::NonFinite)
    );
    assert!((m.angle - ANGLE).abs() < 1e-9);
    assert!(m.angle.is_finite() && m.quality.is_finite());
}

#[test]
fn all_nan_is_an_error() {
    let (est, cam, mut dets) = setup();
    for d in &mut dets {
        d.rotation.i = f64::NAN;
    }
    assert_eq!(
        est.estimate(&cam, &dets).unwrap_err(),
        EstimateError::NoUsableDetections { detections: 8 }
    );
}

#[test]
fn nan_camera_pose_is_an_error() {
    let (est, mut cam, dets) = setup();
    cam.translation.y = f64::NAN;
    assert_eq!(
        est.estimate(&cam, &dets).unwrap_err(),
        EstimateError::InvalidCameraPose
    );
}

#[test]
fn unknown_tag_is_rejected_and_flagged() {
    let (est, cam, mut dets) = setup();
    let mut extra = dets[0];
    extra.tag_id = 999;
    dets.push(extra);
    let m = est.estimate(&cam, &dets).unwrap();
    assert_eq!(
        status_of(&m, 999)[0],
        TagStatus::Rejected(TagRejection::UnknownId)
    );
    assert!(m.flags.contains(Flags::UNKNOWN_TAGS));
    assert_eq!(m.used_count(), 8);
}

#[test]
fn duplicated_ids_drop_every_copy() {
    let (est, cam, mut dets) = setup();
    let mut copy = dets[3];
    copy.translation.x += 0.5; // a second, inconsistent detection of tag 10
    dets.push(copy);
    dets.push(copy);
    let m = est.estimate(&cam, &dets).unwrap();
    let s = status_of(&m, 10);
    assert_eq!(s.len(), 3);
    assert!(s
        .iter()
        .all(|s| *s == TagStatus::Rejected(TagRejection::Duplicate)));
    assert!(m.flags.contains(Flags::DUPLICATE_TAGS));
    assert!((m.angle - ANGLE).abs() < 1e-9);
}

#[test]
fn empty_and_too_many() {
    let (est, cam, dets) = setup();
    assert_eq!(
        est.estimate(&cam, &[]).unwrap_err(),
        EstimateError::NoUsableDetections { detections: 0 }
    );
    let many: Vec<Detection> = (0..MAX_DETECTIONS + 1).map(|i| dets[i % 8]).collect();
    assert!(matches!(
        est.estimate(&cam, &many).unwrap_err(),
        EstimateError::TooManyDetections { .. }
    ));
}

#[test]
fn bad_weights_are_rejected() {
    let (est, cam, mut dets) = setup();
    dets[0].uncertainty = Uncertainty::Weight(-1.0);
    dets[1].uncertainty = Uncertainty::Weight(f64::NAN);
    dets[2].uncertainty = Uncertainty::from_covariance(&Matrix6::zeros());
    let m = est.estimate(&cam, &dets).unwrap();
    // All three back tags are rejected, each with its reason; the seat and the legs still
    // give the angle, and the base comes through the model.
    for id in [0, 1, 2] {
        assert_eq!(
            status_of(&m, id),
            vec![TagStatus::Rejected(TagRejection::BadUncertainty)]
        );
    }
    assert!(m.flags.contains(Flags::INVALID_TAGS));
    assert!(m.flags.contains(Flags::BASE_FROM_MODEL));
    assert!((m.angle - ANGLE).abs() < 1e-9);
}

#[test]
fn covariance_weights_the_fusion() {
    let (est, cam, mut dets) = setup();
    // Tag 10 is off by 3 deg about the joint axis but declared very uncertain.
    let axis = nalgebra::Unit::new_normalize(Vector3::new(0.3, 0.5, 0.8));
    let q = UnitQuaternion::new_normalize(dets[3].rotation)
        * UnitQuaternion::from_axis_angle(&axis, 3.0_f64.to_radians());
    dets[3].rotation = *q.quaternion();
    let m_default = est.estimate(&cam, &dets).unwrap();
    dets[3].uncertainty = Uncertainty::from_covariance(&Matrix6::identity());
    let m_weighted = est.estimate(&cam, &dets).unwrap();
    assert!((m_weighted.angle - ANGLE).abs() < (m_default.angle - ANGLE).abs() / 10.0);
}

#[test]
fn a_whole_link_rotated_off_axis_is_caught() {
    // All seat tags agree with one another but their link is 20 deg off the joint's
    // rotations: the seat is rejected, the legs measure the angle, the estimate is flagged.
    let (est, cam, mut dets) = setup();
    let off = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 20.0_f64.to_radians());
    for d in dets.iter_mut().filter(|d| (10..=12).contains(&d.tag_id)) {
        let p = cam
            * Isometry3::from_parts(
                d.translation.into(),
                UnitQuaternion::new_normalize(d.rotation),
            );
        let p = cam.inverse() * Isometry3::from_parts(p.translation, off * p.rotation);
        *d = Detection::from_pose(d.tag_id, &p);
    }
    let m = est.estimate(&cam, &dets).unwrap();
    assert!((m.angle - ANGLE).abs() < 1e-6, "{}", m.angle);
    assert!(m.flags.contains(Flags::OUTLIERS));
    assert!(m.flags.contains(Flags::PARTIAL_JOINTS));
}

#[test]
fn out_of_range_angle_is_flagged() {
    let geom = synthetic::reference_chair();
    let chair = synthetic::SyntheticChair::reference();
    let est = Estimator::new(geom.clone(), EstimatorConfig::default());
    let cam = Isometry3::identity();
    let state = ChairState {
        base_pose: Isometry3::translation(1.0, 0.0, 0.0),
        angle: -0.5,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut dets = Vec::new();
    chair.detections(&state, &cam, &Noise::NONE, &mut rng, &mut dets);
    let m = est.estimate(&cam, &dets).unwrap();
    assert!((m.angle + 0.5).abs() < 1e-9);
    assert!(m.flags.contains(Flags::OUT_OF_RANGE));
    assert!(m.quality < 0.5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    /// Arbitrary numbers, NaN and infinities included: never a panic, and any angle returned
    /// is finite.
    #[test]
    fn garbage_never_panics(
        vals in proptest::collection::vec(
            (0u32..25, proptest::array::uniform7(prop_oneof![
                Just(f64::NAN), Just(f64::INFINITY), -2.0..2.0f64, Just(0.0)
            ]), prop_oneof![Just(None), Just(Some(f64::NAN)), (-1.0..5.0f64).prop_map(Some)]),
            0..40),
        keep_real in proptest::bool::ANY,
    ) {
        let (est, cam, real) = setup();
        let mut dets: Vec<Detection> = if keep_real { real } else { Vec::new() };
        for (id, v, w) in vals {
            dets.push(Detection {
                tag_id: id,
                translation: Vector3::new(v[0], v[1], v[2]),
                rotation: Quaternion::new(v[3], v[4], v[5], v[6]),
                uncertainty: w.map_or(Uncertainty::Default, Uncertainty::Weight),
            });
        }
        if let Ok(m) = est.estimate(&cam, &dets) {
            prop_assert!(m.angle.is_finite());
            prop_assert!(m.quality.is_finite());
            prop_assert!(m.base_pose.translation.vector.iter().all(|v| v.is_finite()));
        }
    }
}
