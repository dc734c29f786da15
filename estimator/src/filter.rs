//! Filtering over time: the chair angle and its rate, outlier rejection, confidence and
//! staleness. Time is always passed in (seconds on any monotonic clock); the filter never
//! reads a clock.

use nalgebra::{Isometry3, Matrix2, Vector2};
use serde::Serialize;

use crate::frame::{Flags, Measurement};

/// Tuning of the [`AngleFilter`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FilterConfig {
    /// White-noise angular acceleration (rad/s^2, standard deviation density) of the
    /// constant-rate model.
    pub accel_sigma: f64,
    /// Innovation gate in standard deviations: a measurement further than this from the
    /// prediction is rejected as a jump.
    pub gate_sigmas: f64,
    /// Measurements with a residual above this (rad) are rejected.
    pub max_residual: f64,
    /// Measurements with a quality below this are rejected.
    pub min_quality: f64,
    /// Floor on a measurement's standard deviation (rad), for robustness to over-confident
    /// measurements.
    pub min_measurement_std: f64,
    /// The estimate is stale when no measurement was accepted for this long (s).
    pub stale_after: f64,
    /// After this many consecutive jump rejections that agree with one another, the filter
    /// accepts that the chair really moved and re-initialises on them.
    pub reacquire_after: u32,
    /// Initial standard deviation of the rate (rad/s).
    pub initial_rate_std: f64,
    /// Posterior angle standard deviation (rad) at which the confidence drops to exp(-1/2).
    pub confidence_std_ref: f64,
    /// Still-chair hypothesis: a measurement further than this many standard deviations
    /// (its own and the still mean's) from the still mean ends the still window.
    pub still_gate_sigmas: f64,
    /// Still-chair hypothesis: measurements in the still window before its mean is published
    /// (0: never; the constant-rate estimate always is).
    pub still_min_frames: u32,
    /// Still-chair hypothesis: time constant (s) of the window's exponential forgetting, so that
    /// a chair creeping too slowly for the gate is followed within about this lag.
    pub still_window_s: f64,
    /// Still-chair hypothesis: the still mean is published only while the constant-rate
    /// model's rate is within this many of its standard deviations of zero.
    pub still_rate_sigmas: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            accel_sigma: 0.2,
            gate_sigmas: 5.0,
            max_residual: 6.0_f64.to_radians(),
            min_quality: 0.05,
            min_measurement_std: 0.1_f64.to_radians(),
            stale_after: 0.5,
            reacquire_after: 5,
            initial_rate_std: 1.0,
            confidence_std_ref: 2.0_f64.to_radians(),
            still_gate_sigmas: 3.0,
            still_min_frames: 5,
            still_window_s: 1.0,
            still_rate_sigmas: 3.0,
        }
    }
}

/// What the filter did with a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum UpdateOutcome {
    /// Used to initialise the filter.
    Initialised,
    /// Fused.
    Accepted,
    /// Fused after a re-initialisation (the chair moved and stayed there).
    Reacquired,
    /// Rejected: residual too high or quality too low.
    RejectedResidual,
    /// Rejected: too far from the prediction.
    RejectedJump,
    /// Rejected: time stamp not finite or earlier than the last accepted one.
    RejectedTime,
}

/// Counters of the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FilterCounters {
    /// Measurements fused (including initialisations).
    pub accepted: u64,
    /// Rejected for residual or quality.
    pub rejected_residual: u64,
    /// Rejected as jumps.
    pub rejected_jump: u64,
    /// Rejected for their time stamp.
    pub rejected_time: u64,
    /// Frames whose single-frame estimate failed (reported via [`AngleFilter::record_failure`]).
    pub failures: u64,
    /// Re-initialisations after consistent jumps.
    pub reacquisitions: u64,
}

/// The filtered chair estimate, what the estimator process publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChairEstimate {
    /// Time the estimate refers to (s).
    pub time: f64,
    /// Chair angle (rad), predicted to `time`.
    pub angle: f64,
    /// Angle rate (rad/s).
    pub rate: f64,
    /// Posterior standard deviation of the angle (rad).
    pub angle_std: f64,
    /// Whether `angle` is the still-chair mean (rate 0) rather than the constant-rate
    /// estimate (see [`AngleFilter`]).
    pub still: bool,
    /// Base link pose in the robot frame (from the last accepted measurement).
    pub base_pose: Isometry3<f64>,
    /// Residual of the last accepted measurement (rad).
    pub residual: f64,
    /// Flags of the last accepted measurement.
    pub flags: Flags,
    /// Confidence in [0, 1]; 0 when stale or never initialised.
    pub confidence: f64,
    /// True when no measurement was accepted for [`FilterConfig::stale_after`] (or ever).
    pub stale: bool,
    /// Seconds since the last accepted measurement (infinite if none).
    pub age: f64,
    /// Counters.
    pub counters: FilterCounters,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    time: f64,
    angle: f64,
    std: f64,
}

/// The still-chair hypothesis: the measurements since the chair last moved, as a weighted
/// mean with exponential forgetting. Weights are `λ_i / σ_i²` (`λ_i` the forgetting factor of
/// measurement `i`), so the mean's variance is `Σ λ_i² / σ_i² / (Σ λ_i / σ_i²)²`.
#[derive(Debug, Clone, Copy, Default)]
struct Still {
    /// `Σ λ_i / σ_i²`.
    weight: f64,
    /// `Σ λ_i² / σ_i²`.
    weight_sq: f64,
    /// `Σ λ_i a_i / σ_i²`.
    weighted_angle: f64,
    /// Measurements in the window.
    frames: u32,
    /// Time of the window's last measurement (s).
    t: f64,
}

impl Still {
    fn restart(&mut self, time: f64, angle: f64, std: f64) {
        let w = 1.0 / (std * std);
        *self = Still {
            weight: w,
            weight_sq: w,
            weighted_angle: w * angle,
            frames: 1,
            t: time,
        };
    }

    fn mean(&self) -> f64 {
        self.weighted_angle / self.weight
    }

    fn mean_std(&self) -> f64 {
        self.weight_sq.sqrt() / self.weight
    }

    /// Adds an accepted measurement, or starts the window again from it when it is not
    /// consistent with a chair that kept still.
    fn observe(&mut self, time: f64, angle: f64, std: f64, cfg: &FilterConfig) {
        if self.frames == 0 {
            self.restart(time, angle, std);
            return;
        }
        let nu = angle - self.mean();
        let var = std * std + self.mean_std().powi(2);
        if nu * nu > cfg.still_gate_sigmas * cfg.still_gate_sigmas * var {
            self.restart(time, angle, std);
            return;
        }
        let f = (-(time - self.t).max(0.0) / cfg.still_window_s.max(f64::MIN_POSITIVE)).exp();
        let w = 1.0 / (std * std);
        self.weight = self.weight * f + w;
        self.weight_sq = self.weight_sq * f * f + w;
        self.weighted_angle = self.weighted_angle * f + w * angle;
        self.frames = self.frames.saturating_add(1);
        self.t = time;
    }
}

/// Kalman filter on the chair angle with two hypotheses, gating and re-acquisition.
///
/// A constant-rate model follows a moving chair. Beside it, a still-chair hypothesis averages
/// the measurements since the chair last moved ([`Still`]): a chair nobody holds stands still
/// between a bump and the next grasp, and there the constant-rate model, whose process noise
/// must let it follow a chair step, barely averages (its gain stays near one half at 30 Hz).
/// The still mean is published once the window holds [`FilterConfig::still_min_frames`]
/// measurements and the constant-rate rate is not significant; a measurement outside
/// [`FilterConfig::still_gate_sigmas`] of the mean, a re-initialisation or a re-acquisition
/// starts the window again. This is a hard-switching form of an interacting multiple-model
/// filter (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
/// Navigation*, ch. 11).
#[derive(Debug, Clone)]
pub struct AngleFilter {
    config: FilterConfig,
    /// [angle, rate].
    x: Vector2<f64>,
    p: Matrix2<f64>,
    /// Time of `x` (last accepted measurement).
    t: f64,
    initialised: bool,
    base_pose: Isometry3<f64>,
    residual: f64,
    flags: Flags,
    quality: f64,
    /// Exponential average of accept (1) / reject (0).
    acceptance: f64,
    pending: [Pending; 16],
    n_pending: usize,
    still: Still,
    counters: FilterCounters,
}

impl AngleFilter {
    /// A filter with this configuration, not yet initialised.
    pub fn new(config: FilterConfig) -> Self {
        Self {
            config,
            x: Vector2::zeros(),
            p: Matrix2::identity(),
            t: f64::NEG_INFINITY,
            initialised: false,
            base_pose: Isometry3::identity(),
            residual: 0.0,
            flags: Flags::default(),
            quality: 0.0,
            acceptance: 1.0,
            pending: [Pending {
                time: 0.0,
                angle: 0.0,
                std: 0.0,
            }; 16],
            n_pending: 0,
            still: Still::default(),
            counters: FilterCounters::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// The counters.
    pub fn counters(&self) -> FilterCounters {
        self.counters
    }

    /// Forgets the state (keeps the counters).
    pub fn reset(&mut self) {
        let counters = self.counters;
        *self = Self::new(self.config);
        self.counters = counters;
    }

    fn predicted(&self, time: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let dt = (time - self.t).max(0.0);
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q = self.config.accel_sigma * self.config.accel_sigma;
        let qm = Matrix2::new(dt.powi(3) / 3.0, dt.powi(2) / 2.0, dt.powi(2) / 2.0, dt) * q;
        (f * self.x, f * self.p * f.transpose() + qm)
    }

    fn init(&mut self, time: f64, angle: f64, std: f64, rate: f64) {
        self.x = Vector2::new(angle, rate);
        let rs = self.config.initial_rate_std;
        self.p = Matrix2::new(std * std, 0.0, 0.0, rs * rs);
        self.t = time;
        self.initialised = true;
        self.n_pending = 0;
        self.still.restart(time, angle, std);
    }

    fn remember(&mut self, m: &Measurement) {
        self.base_pose = m.base_pose;
        self.residual = m.residual;
        self.flags = m.flags;
        self.quality = m.quality;
    }

    /// Records that the frame at `time` gave no estimate (the single-frame estimator failed).
    pub fn record_failure(&mut self, _time: f64) {
        self.counters.failures += 1;
        self.acceptance *= 0.8;
    }

    /// Feeds one single-frame measurement taken at `time`.
    pub fn update(&mut self, time: f64, m: &Measurement) -> UpdateOutcome {
        let cfg = self.config;
        if !time.is_finite() || (self.initialised && time < self.t) {
            self.counters.rejected_time += 1;
            return UpdateOutcome::RejectedTime;
        }
        if !m.angle.is_finite()
            || !m.angle_std.is_finite()
            || m.residual > cfg.max_residual
            || m.quality < cfg.min_quality
        {
            self.counters.rejected_residual += 1;
            self.acceptance *= 0.8;
            return UpdateOutcome::RejectedResidual;
        }
        let std = m.angle_std.max(cfg.min_measurement_std);
        if !self.initialised || time - self.t > cfg.stale_after {
            // First measurement, or the old state is stale: start over from this one.
            self.init(time, m.angle, std, 0.0);
            self.remember(m);
            self.counters.accepted += 1;
            self.acceptance = 0.8 * self.acceptance + 0.2;
            return UpdateOutcome::Initialised;
        }
        let (x, p) = self.predicted(time);
        let s = p[(0, 0)] + std * std;
        let nu = m.angle - x[0];
        if nu * nu > cfg.gate_sigmas * cfg.gate_sigmas * s {
            self.counters.rejected_jump += 1;
            self.acceptance *= 0.8;
            // Keep consecutive jumps; if they agree with one another, re-acquire.
            if self.n_pending == self.pending.len() {
                self.pending.copy_within(1.., 0);
                self.n_pending -= 1;
            }
            self.pending[self.n_pending] = Pending {
                time,
                angle: m.angle,
                std,
            };
            self.n_pending += 1;
            let k = (cfg.reacquire_after as usize).clamp(1, self.pending.len());
            if self.n_pending >= k {
                let recent = &self.pending[self.n_pending - k..self.n_pending];
                let first = recent[0];
                let last = recent[k - 1];
                let span = last.time - first.time;
                let rate = if span > 0.0 {
                    (last.angle - first.angle) / span
                } else {
                    0.0
                };
                let consistent = recent.iter().all(|r| {
                    let pred = first.angle + rate * (r.time - first.time);
                    (r.angle - pred).abs() <= cfg.gate_sigmas * (r.std + first.std)
                });
                if consistent {
                    self.init(time, last.angle, last.std, rate);
                    self.remember(m);
                    self.counters.reacquisitions += 1;
                    self.counters.accepted += 1;
                    return UpdateOutcome::Reacquired;
                }
            }
            return UpdateOutcome::RejectedJump;
        }
        let kgain = Vector2::new(p[(0, 0)], p[(1, 0)]) / s;
        self.x = x + kgain * nu;
        let i_kh = Matrix2::new(1.0 - kgain[0], 0.0, -kgain[1], 1.0);
        self.p = i_kh * p;
        self.p = (self.p + self.p.transpose()) * 0.5;
        self.t = time;
        self.n_pending = 0;
        self.still.observe(time, m.angle, std, &cfg);
        self.remember(m);
        self.counters.accepted += 1;
        self.acceptance = 0.8 * self.acceptance + 0.2;
        UpdateOutcome::Accepted
    }

    /// The estimate at `time` (prediction from the last accepted measurement).
    pub fn estimate(&self, time: f64) -> ChairEstimate {
        let cfg = &self.config;
        let age = if self.initialised && time.is_finite() {
            (time - self.t).max(0.0)
        } else {
            f64::INFINITY
        };
        let stale = !self.initialised || age > cfg.stale_after;
        let (x, p) = if self.initialised && !stale {
            self.predicted(time)
        } else {
            (self.x, self.p)
        };
        let rate_std = p[(1, 1)].max(0.0).sqrt();
        let still = self.initialised
            && !stale
            && cfg.still_min_frames > 0
            && self.still.frames >= cfg.still_min_frames
            && x[1].abs() <= cfg.still_rate_sigmas * rate_std;
        let (angle, rate, angle_std) = if still {
            (self.still.mean(), 0.0, self.still.mean_std())
        } else {
            (x[0], x[1], p[(0, 0)].max(0.0).sqrt())
        };
        let confidence = if stale {
            0.0
        } else {
            let freshness = 1.0 - age / cfg.stale_after;
            (-0.5 * (angle_std / cfg.confidence_std_ref).powi(2)).exp()
                * freshness
                * self.acceptance.clamp(0.0, 1.0)
                * self.quality.clamp(0.0, 1.0)
        };
        ChairEstimate {
            time,
            angle,
            rate,
            angle_std,
            still,
            base_pose: self.base_pose,
            residual: self.residual,
            flags: self.flags,
            confidence,
            stale,
            age,
            counters: self.counters,
        }
    }
}

impl Default for AngleFilter {
    fn default() -> Self {
        Self::new(FilterConfig::default())
    }
}
