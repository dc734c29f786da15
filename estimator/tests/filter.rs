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

/// The estimate's error over `frames` frames of a chair at `angle(t)`, from frame `from` on:
/// (RMS, largest, frames published as still).
fn errors(
    f: &mut AngleFilter,
    rig: &mut Rig,
    angle: &dyn Fn(f64) -> f64,
    frames: usize,
    from: usize,
) -> (f64, f64, usize) {
    let dt = 1.0 / 30.0;
    let (mut sq, mut max, mut still, mut n) = (0.0, 0.0f64, 0, 0);
    for k in 0..frames {
        let t = k as f64 * dt;
        let m = rig.measure(angle(t));
        f.update(t, &m);
        if k >= from {
            let e = f.estimate(t);
            let err = e.angle - angle(t);
            sq += err * err;
            max = max.max(err.abs());
            still += usize::from(e.still);
            n += 1;
        }
    }
    ((sq / n as f64).sqrt(), max, still)
}

/// A chair nobody holds stands still: the still-chair hypothesis averages its frames, where
/// the constant-rate model (whose process noise lets it follow a chair step) barely does. Same
/// frames (same seed) through both; the still mean's reported spread covers its error.
#[test]
fn a_still_chair_is_averaged_over_its_frames() {
    let constant = |_t: f64| 0.6;
    let mut both = AngleFilter::default();
    let (rms, max, still) = errors(&mut both, &mut Rig::new(), &constant, 150, 60);
    let mut rate_only = AngleFilter::new(FilterConfig {
        still_min_frames: 0,
        ..FilterConfig::default()
    });
    let (rms_cv, _, still_cv) = errors(&mut rate_only, &mut Rig::new(), &constant, 150, 60);
    eprintln!(
        "still chair: rms {:.4} deg (rate model only {:.4} deg), max {:.4} deg, {still} of 90 still",
        rms.to_degrees(),
        rms_cv.to_degrees(),
        max.to_degrees()
    );
    assert_eq!(still_cv, 0);
    assert_eq!(
        still, 90,
        "every frame after the first two seconds is still"
    );
    assert!(rms * 3.0 < rms_cv, "rms {rms} against {rms_cv}");
    let e = both.estimate(149.0 / 30.0);
    assert!(e.still && e.rate == 0.0, "{e:?}");
    assert!(
        (e.angle - 0.6).abs() < 4.0 * e.angle_std,
        "error {} against std {}",
        e.angle - 0.6,
        e.angle_std
    );
}

/// A still chair that starts to move (a chair step's jerk-limited start: 1 rad/s² then 0.5
/// rad/s) leaves the still hypothesis within a few frames, and its estimate stays as close as
/// the constant-rate model's own, give or take the still gate.
#[test]
fn a_chair_that_starts_to_move_leaves_the_still_mean() {
    let start = 2.0;
    let angle = move |t: f64| {
        let s = (t - start).max(0.0);
        let (acc, v) = (1.0, 0.5);
        let ramp = v / acc;
        0.3 + if s < ramp {
            0.5 * acc * s * s
        } else {
            0.5 * v * ramp + v * (s - ramp)
        }
    };
    let onset = (start * 30.0) as usize;
    let mut both = AngleFilter::default();
    let mut rig = Rig::new();
    let (_, _, still_before) = errors(&mut both, &mut rig, &angle, onset, 0);
    assert!(still_before > onset - 10, "{still_before} of {onset}");
    let mut rate_only = AngleFilter::new(FilterConfig {
        still_min_frames: 0,
        ..FilterConfig::default()
    });
    let (_, max_cv, _) = errors(&mut rate_only, &mut Rig::new(), &angle, onset + 60, onset);
    let mut both = AngleFilter::default();
    let (_, max, still) = errors(&mut both, &mut Rig::new(), &angle, onset + 60, onset);
    eprintln!(
        "moving chair: max error {:.3} deg (rate model only {:.3} deg), {still} of 60 still",
        max.to_degrees(),
        max_cv.to_degrees()
    );
    assert!(still <= 10, "{still} frames of 60 still while moving");
    assert!(
        max <= max_cv + 0.5_f64.to_radians(),
        "max {max} against {max_cv}"
    );
}
