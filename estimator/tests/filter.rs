//! The angle filter over a virtual clock: rate tracking, jump rejection, re-acquisition,
//! staleness.

use estimator::synthetic::{self, ChairState, Noise};
use estimator::{
    AngleFilter, Estimator, EstimatorConfig, FilterConfig, Measurement, UpdateOutcome,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Rig {
    est: Estimator,
    chair: synthetic::SyntheticChair,
    cam: Isometry3<f64>,
    rng: ChaCha8Rng,
    dets: Vec<estimator::Detection>,
}

impl Rig {
    fn new() -> Self {
        Self {
            est: Estimator::new(synthetic::reference_chair(), EstimatorConfig::default()),
            chair: synthetic::SyntheticChair::reference(),
            cam: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 1.3),
                UnitQuaternion::from_euler_angles(-2.2, 0.0, -std::f64::consts::FRAC_PI_2),
            ),
            rng: ChaCha8Rng::seed_from_u64(11),
            dets: Vec::new(),
        }
    }

    fn measure(&mut self, angle: f64) -> Measurement {
        let state = ChairState {
            base_pose: Isometry3::translation(1.0, 0.0, 0.0),
            angle,
        };
        self.chair.detections(
            &state,
            &self.cam,
            &Noise::reference(),
            &mut self.rng,
            &mut self.dets,
        );
        self.est.estimate(&self.cam, &self.dets).unwrap()
    }
}

#[test]
fn tracks_angle_and_rate() {
    let mut rig = Rig::new();
    let mut f = AngleFilter::default();
    let rate = 0.25; // rad/s, ends at 1.34 rad, inside the range
    let dt = 1.0 / 30.0;
    let mut last = None;
    for k in 0..150 {
        let t = k as f64 * dt;
        let m = rig.measure(0.1 + rate * t);
        let out = f.update(t, &m);
        assert!(
            matches!(out, UpdateOutcome::Accepted | UpdateOutcome::Initialised),
            "{out:?}"
        );
        last = Some(t);
    }
    let t = last.unwrap();
    let e = f.estimate(t);
    assert!((e.rate - rate).abs() < 0.1, "rate {}", e.rate);
    assert!(
        (e.angle - (0.1 + rate * t)).abs() < 0.3_f64.to_radians(),
        "angle {}",
        e.angle
    );
    assert!(e.angle_std < 0.5_f64.to_radians());
    assert!(e.confidence > 0.8, "confidence {}", e.confidence);
    assert!(!e.stale);
    // Prediction between frames follows the rate.
    let e2 = f.estimate(t + 0.1);
    assert!((e2.angle - e.angle - rate * 0.1).abs() < 0.01);
}

#[test]
fn jump_is_rejected_and_counted() {
    let mut rig = Rig::new();
    let mut f = AngleFilter::default();
    let dt = 1.0 / 30.0;
    for k in 0..30 {
        let m = rig.measure(0.6);
        f.update(k as f64 * dt, &m);
    }
    // One implausible frame 20 deg away.
    let m = rig.measure(0.6 + 20.0_f64.to_radians());
    assert_eq!(f.update(30.0 * dt, &m), UpdateOutcome::RejectedJump);
    let e = f.estimate(30.0 * dt);
    assert_eq!(e.counters.rejected_jump, 1);
    assert!((e.angle - 0.6).abs() < 0.3_f64.to_radians());
    // The next good frame is accepted and the estimate is unharmed.
    let m = rig.measure(0.6);
    assert_eq!(f.update(31.0 * dt, &m), UpdateOutcome::Accepted);
}

#[test]
fn consistent_jumps_reacquire() {
    // The chair was bumped: the new angle persists, the filter follows after a few frames.
    let mut rig = Rig::new();
    let mut f = AngleFilter::default();
    let dt = 1.0 / 30.0;
    for k in 0..30 {
        let m = rig.measure(0.6);
        f.update(k as f64 * dt, &m);
    }
    let mut outcomes = Vec::new();
    for k in 30..40 {
        let m = rig.measure(1.0);
        outcomes.push(f.update(k as f64 * dt, &m));
    }
    let k = f.config().reacquire_after as usize;
    assert!(outcomes[..k - 1]
        .iter()
        .all(|o| *o == UpdateOutcome::RejectedJump));
    assert_eq!(outcomes[k - 1], UpdateOutcome::Reacquired);
    assert!(outcomes[k..].iter().all(|o| *o == UpdateOutcome::Accepted));
    let e = f.estimate(39.0 * dt);
    assert!((e.angle - 1.0).abs() < 0.5_f64.to_radians());
    assert_eq!(e.counters.reacquisitions, 1);
}

#[test]
fn high_residual_is_rejected() {
    let mut rig = Rig::new();
    let mut f = AngleFilter::new(FilterConfig {
        max_residual: 0.001,
        ..FilterConfig::default()
    });
    let m = rig.measure(0.6);
    assert!(m.residual > 0.001);
    assert_eq!(f.update(0.0, &m), UpdateOutcome::RejectedResidual);
    assert_eq!(f.counters().rejected_residual, 1);
    assert!(f.estimate(0.0).stale);
}

#[test]
fn goes_stale_without_detections() {
    let mut rig = Rig::new();
    let mut f = AngleFilter::default();
    assert!(f.estimate(0.0).stale);
    assert_eq!(f.estimate(0.0).confidence, 0.0);
    for k in 0..10 {
        let m = rig.measure(0.4);
        f.update(k as f64 * 0.033, &m);
    }
    let t_last = 9.0 * 0.033;
    let fresh = f.estimate(t_last);
    let older = f.estimate(t_last + 0.3);
    assert!(!older.stale);
    assert!(older.confidence < fresh.confidence);
    let stale = f.estimate(t_last + 0.6);
    assert!(stale.stale);
    assert_eq!(stale.confidence, 0.0);
    assert!((stale.age - 0.6).abs() < 1e-9);
    // Detections resume: the filter re-initialises from them.
    let m = rig.measure(0.45);
    assert_eq!(f.update(t_last + 2.0, &m), UpdateOutcome::Initialised);
    assert!(!f.estimate(t_last + 2.0).stale);
}

#[test]
fn bad_time_is_rejected() {
    let mut rig = Rig::new();
    let mut f = AngleFilter::default();
    let m = rig.measure(0.4);
    f.update(1.0, &m);
    assert_eq!(f.update(0.5, &m), UpdateOutcome::RejectedTime);
    assert_eq!(f.update(f64::NAN, &m), UpdateOutcome::RejectedTime);
    assert_eq!(f.counters().rejected_time, 2);
    let e = f.estimate(f64::NAN);
    assert!(e.stale && e.confidence == 0.0);
}
