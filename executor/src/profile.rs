//! Jerk-limited one-dimensional profiles with `rsruckig` (pure Rust, `Ruckig<1>` on the stack,
//! allocation-free once built): the executor times every motion as a profile on one path
//! parameter (the position along a straight segment, the parameter of a corner blend, or the
//! chair angle), so that all joints stay on their path, and stops with a profile on the same
//! parameter. [`velocity_change_distance`] and [`stop_speed`] are the closed forms the free-arm
//! path uses to choose its corner speeds before it asks ruckig for the profiles.

use rsruckig::prelude::*;

/// A profile that could not be computed (the input was rejected; it was checked beforehand, so
/// this means a bug or a degenerate value).
#[derive(Debug, thiserror::Error, Clone, Copy, PartialEq, Eq)]
#[error("ruckig could not compute the profile ({0})")]
pub struct ProfileError(pub &'static str);

/// A computed profile: evaluate it with [`Profile::at`].
#[derive(Clone, Debug)]
pub struct Profile {
    traj: Trajectory<1>,
}

/// Position, velocity, acceleration and jerk of a profile at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Position.
    pub p: f64,
    /// Velocity.
    pub v: f64,
    /// Acceleration.
    pub a: f64,
    /// Jerk.
    pub j: f64,
}

impl Default for Profile {
    fn default() -> Self {
        Profile {
            traj: Trajectory::new(None),
        }
    }
}

impl Profile {
    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.traj.get_duration()
    }

    /// Lowest and highest position the profile passes through (exact: from its constant-jerk
    /// phases, not sampled).
    pub fn extrema(&mut self) -> (f64, f64) {
        let b = self.traj.get_position_extrema()[0];
        (b.min, b.max)
    }

    /// The profile's constant-jerk phases in time order, as `f(duration, position, velocity,
    /// acceleration, jerk)` at each phase's start: the brake phases ruckig puts first when the
    /// start lies outside the limits (an acceleration above the limit is brought back at the
    /// jerk limit), then its seven phases, those of zero duration left out. Past the last the
    /// profile rests at its final state (zero acceleration for every profile built here), as
    /// [`Profile::at`] evaluates it.
    pub fn phases(&self, mut f: impl FnMut(f64, f64, f64, f64, f64)) {
        let p = &self.traj.profiles[0][0];
        if p.brake.duration > 0.0 {
            for i in 0..2 {
                if p.brake.t[i] > 0.0 {
                    f(
                        p.brake.t[i],
                        p.brake.p[i],
                        p.brake.v[i],
                        p.brake.a[i],
                        p.brake.j[i],
                    );
                }
            }
        }
        for i in 0..7 {
            if p.t[i] > 0.0 {
                f(p.t[i], p.p[i], p.v[i], p.a[i], p.j[i]);
            }
        }
    }

    /// The state at time `t` (clamped to `[0, duration]`; past the end the profile rests).
    pub fn at(&self, t: f64) -> Sample {
        let t = t.clamp(0.0, self.duration());
        let mut p = DataArrayOrVec::<f64, 1>::Stack([0.0]);
        let mut v = DataArrayOrVec::<f64, 1>::Stack([0.0]);
        let mut a = DataArrayOrVec::<f64, 1>::Stack([0.0]);
        let mut j = DataArrayOrVec::<f64, 1>::Stack([0.0]);
        let mut section = None;
        self.traj.at_time(
            t,
            &mut Some(&mut p),
            &mut Some(&mut v),
            &mut Some(&mut a),
            &mut Some(&mut j),
            &mut section,
        );
        Sample {
            p: p[0],
            v: v[0],
            a: a[0],
            j: j[0],
        }
    }
}

/// The profile generator (one per executor; its buffers are allocated once, in [`Self::new`]).
pub struct Generator {
    otg: Ruckig<1, ThrowErrorHandler>,
    input: InputParameter<1>,
}

impl std::fmt::Debug for Generator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Generator").finish_non_exhaustive()
    }
}

impl Default for Generator {
    fn default() -> Self {
        Self::new()
    }
}

impl Generator {
    /// A generator (offline calculation: the profiles are evaluated at any time).
    pub fn new() -> Self {
        Generator {
            otg: Ruckig::new(None, 0.001),
            input: InputParameter::new(None),
        }
    }

    fn limits(&mut self, v: f64, a: f64, j: f64) -> Result<(), ProfileError> {
        if !(v > 0.0 && a > 0.0 && j > 0.0 && v.is_finite() && a.is_finite() && j.is_finite()) {
            return Err(ProfileError("limits must be positive and finite"));
        }
        self.input.max_velocity[0] = v;
        self.input.max_acceleration[0] = a;
        self.input.max_jerk[0] = j;
        Ok(())
    }

    /// Time-optimal rest-to-rest profile from 0 to `length` (> 0) within the limits.
    pub fn rest_to_rest(
        &mut self,
        length: f64,
        v: f64,
        a: f64,
        j: f64,
        out: &mut Profile,
    ) -> Result<f64, ProfileError> {
        if !(length.is_finite() && length >= 0.0) {
            return Err(ProfileError("length must be finite and not negative"));
        }
        self.limits(v, a, j)?;
        self.input.control_interface = ControlInterface::Position;
        self.input.current_position[0] = 0.0;
        self.input.current_velocity[0] = 0.0;
        self.input.current_acceleration[0] = 0.0;
        self.input.target_position[0] = length;
        self.input.target_velocity[0] = 0.0;
        self.input.target_acceleration[0] = 0.0;
        self.calculate(out)
    }

    /// Time-optimal profile from position 0 at velocity `v0` to position `length` at velocity
    /// `v1` (both within `[0, v]`), at zero acceleration at both ends, within the limits.
    pub fn state_to_state(
        &mut self,
        length: f64,
        (v0, v1): (f64, f64),
        (v, a, j): (f64, f64, f64),
        out: &mut Profile,
    ) -> Result<f64, ProfileError> {
        if !(length.is_finite() && length >= 0.0) {
            return Err(ProfileError("length must be finite and not negative"));
        }
        self.limits(v, a, j)?;
        if !((0.0..=v).contains(&v0) && (0.0..=v).contains(&v1)) {
            return Err(ProfileError(
                "boundary velocities must lie in [0, max velocity]",
            ));
        }
        self.input.control_interface = ControlInterface::Position;
        self.input.current_position[0] = 0.0;
        self.input.current_velocity[0] = v0;
        self.input.current_acceleration[0] = 0.0;
        self.input.target_position[0] = length;
        self.input.target_velocity[0] = v1;
        self.input.target_acceleration[0] = 0.0;
        self.calculate(out)
    }

    /// The time-optimal stop to zero velocity and acceleration from state `(p, v, a)`, within
    /// the limits (velocity control interface: the position ends wherever the stop takes it).
    pub fn stop(
        &mut self,
        p: f64,
        v: f64,
        a: f64,
        (vmax, amax, jmax): (f64, f64, f64),
        out: &mut Profile,
    ) -> Result<f64, ProfileError> {
        self.limits(vmax, amax, jmax)?;
        self.input.control_interface = ControlInterface::Velocity;
        self.input.current_position[0] = p;
        self.input.current_velocity[0] = v;
        self.input.current_acceleration[0] = a;
        self.input.target_position[0] = p;
        self.input.target_velocity[0] = 0.0;
        self.input.target_acceleration[0] = 0.0;
        self.calculate(out)
    }

    fn calculate(&mut self, out: &mut Profile) -> Result<f64, ProfileError> {
        match self.otg.calculate(&self.input, &mut out.traj) {
            Ok(RuckigResult::Working | RuckigResult::Finished) => Ok(out.duration()),
            Ok(_) => Err(ProfileError("calculation failed")),
            Err(_) => Err(ProfileError("input rejected")),
        }
    }
}

/// Time of the fastest change of velocity by `dv` (>= 0) from zero acceleration to zero
/// acceleration within acceleration `a` and jerk `j`.
fn velocity_change_time(dv: f64, a: f64, j: f64) -> f64 {
    if dv >= a * a / j {
        dv / a + a / j
    } else {
        2.0 * (dv / j).sqrt()
    }
}

/// Shortest distance over which a monotone motion changes its velocity from `v0 >= 0` to
/// `v1 >= 0` (zero acceleration at both ends) within acceleration `a` and jerk `j`. The fastest
/// change (jerk at its limit, then acceleration, then jerk back) has a velocity curve
/// point-symmetric about its middle, so it covers `(v0 + v1) / 2` times its duration. No
/// forward motion covers less: a detour through a lower speed `m` adds
/// `(v0^2 - m^2) / a + m a / j > 0` (concave in `m`, positive at both ends), a detour through a
/// higher speed adds distance too, and more distance can always be covered by speeding up in
/// between. A state-to-state profile over a length at least this long therefore exists
/// without reversing (the path checks ruckig's answer with [`Profile::extrema`] anyway).
pub fn velocity_change_distance(v0: f64, v1: f64, a: f64, j: f64) -> f64 {
    0.5 * (v0 + v1) * velocity_change_time((v1 - v0).abs(), a, j)
}

/// Highest speed from which the time-optimal stop (at zero acceleration, within acceleration
/// `a` and jerk `j`) comes to rest within `distance` (the inverse of
/// `velocity_change_distance(c, 0, a, j)`).
pub fn stop_speed(distance: f64, a: f64, j: f64) -> f64 {
    if distance.is_nan() || distance <= 0.0 {
        return 0.0;
    }
    // below a^2/j the stop never reaches full deceleration: d = c^(3/2) / sqrt(j)
    let c = (distance * distance * j).cbrt();
    if c < a * a / j {
        return c;
    }
    // else d = c^2 / (2a) + c a / (2j)
    let b = a * a / j;
    0.5 * (-b + (b * b + 8.0 * a * distance).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_to_rest_reaches_the_target_within_limits() {
        let mut g = Generator::new();
        let mut p = Profile::default();
        let d = g.rest_to_rest(1.0, 2.0, 5.0, 50.0, &mut p).unwrap();
        // d >= distance / velocity + velocity / acceleration (trapezoid at least)
        assert!(d >= 1.0 / 2.0 + 2.0 / 5.0 - 1e-9, "{d}");
        let end = p.at(d);
        assert!((end.p - 1.0).abs() < 1e-12 && end.v.abs() < 1e-12);
        for k in 0..=1000 {
            let s = p.at(d * k as f64 / 1000.0);
            assert!(s.v.abs() <= 2.0 + 1e-9 && s.a.abs() <= 5.0 + 1e-9 && s.j.abs() <= 50.0 + 1e-9);
        }
    }

    #[test]
    fn stop_ends_at_rest() {
        let mut g = Generator::new();
        let mut p = Profile::default();
        let d = g.stop(0.3, 1.5, 2.0, (2.0, 5.0, 50.0), &mut p).unwrap();
        let end = p.at(d);
        assert!(end.v.abs() < 1e-12 && end.a.abs() < 1e-12);
        assert!(end.p > 0.3);
    }

    #[test]
    fn the_closed_forms_match_ruckig() {
        let mut g = Generator::new();
        let mut p = Profile::default();
        let (v, a, j) = (3.0, 6.0, 60.0);
        for &(v0, v1) in &[(0.0, 2.0), (0.5, 2.9), (2.5, 0.2), (1.0, 1.05), (0.0, 0.3)] {
            let d = velocity_change_distance(v0, v1, a, j);
            // over that length the profile is the velocity change alone, monotone (a hair
            // longer: at the exact boundary ruckig can miss the profile and return a slower one,
            // which is why the path keeps a margin)
            let d = d * (1.0 + 1e-9);
            let t = g.state_to_state(d, (v0, v1), (v, a, j), &mut p).unwrap();
            let expect = velocity_change_time((v1 - v0).abs(), a, j);
            assert!(
                (t - expect).abs() < 1e-6,
                "{v0} -> {v1}: {t} s, closed form {expect} s"
            );
            let (lo, hi) = p.extrema();
            assert!(lo >= -1e-9 && hi <= d + 1e-9, "{lo} {hi} outside [0, {d}]");
            // longer than that, the time-optimal profile still stays between the ends
            g.state_to_state(1.5 * d, (v0, v1), (v, a, j), &mut p)
                .unwrap();
            let (lo, hi) = p.extrema();
            assert!(
                lo >= -1e-9 && hi <= 1.5 * d + 1e-9,
                "{v0} -> {v1}: [{lo}, {hi}]"
            );
        }
        for &c in &[0.05, 0.3, 1.0, 2.5] {
            let d = velocity_change_distance(c, 0.0, a, j);
            assert!((stop_speed(d, a, j) - c).abs() < 1e-9 * c.max(1.0));
            g.stop(0.0, c, 0.0, (v, a, j), &mut p).unwrap();
            let end = p.at(p.duration()).p;
            assert!(
                (end - d).abs() < 1e-9,
                "stop from {c} covers {end}, closed form {d}"
            );
        }
    }

    /// The phases [`Profile::phases`] lists are the motion [`Profile::at`] evaluates: the
    /// phases' polynomials, integrated from the profile's start, agree with `at` every 0.1 ms
    /// (position, velocity, acceleration, jerk), their durations add up to the profile's,
    /// and each phase starts where the one before ended; for state-to-state profiles, and for
    /// stops from an acceleration above the limit, where ruckig puts a brake phase first.
    #[test]
    fn the_phases_are_the_profile_that_is_evaluated() {
        let mut g = Generator::new();
        let mut p = Profile::default();
        let lim = (1.0, 3.0, 30.0);
        let mut braked = 0;
        for case in 0..8 {
            let x = case as f64;
            if case % 2 == 0 {
                g.state_to_state(0.2 + 0.1 * x, (0.1 * x / 8.0, 0.5), lim, &mut p)
                    .unwrap();
            } else {
                // the acceleration above the limit: a brake phase first
                g.stop(0.0, 0.8, 3.0 + 0.5 * x, lim, &mut p).unwrap();
            }
            let mut phases = Vec::new();
            p.phases(|t, p0, v0, a0, j| phases.push((t, p0, v0, a0, j)));
            if case % 2 == 1 {
                assert!(
                    phases[0].4 < 0.0 && phases[0].3 > lim.1,
                    "no brake: {phases:?}"
                );
                braked += 1;
            }
            let total: f64 = phases.iter().map(|ph| ph.0).sum();
            assert!(
                (total - p.duration()).abs() < 1e-9,
                "{total} against {}",
                p.duration()
            );
            let state = |(t, p0, v0, a0, j): (f64, f64, f64, f64, f64), tau: f64| {
                let tau = tau.min(t);
                (
                    p0 + v0 * tau + 0.5 * a0 * tau * tau + j * tau * tau * tau / 6.0,
                    v0 + a0 * tau + 0.5 * j * tau * tau,
                    a0 + j * tau,
                    j,
                )
            };
            for w in phases.windows(2) {
                let (pe, ve, ae, _) = state(w[0], w[0].0);
                let (_, p1, v1, a1, _) = w[1];
                assert!((pe - p1).abs() < 1e-9 && (ve - v1).abs() < 1e-9 && (ae - a1).abs() < 1e-9);
            }
            let mut start = 0.0;
            for &ph in &phases {
                let mut tau = 0.0;
                while tau < ph.0 {
                    let s = p.at(start + tau);
                    let (q, v, a, j) = state(ph, tau);
                    assert!(
                        (s.p - q).abs() < 1e-9 && (s.v - v).abs() < 1e-9 && (s.a - a).abs() < 1e-9,
                        "case {case} at {}: {s:?} against ({q}, {v}, {a})",
                        start + tau
                    );
                    // (at a phase's first instant `at` may already give the next jerk)
                    if tau > 1e-9 && ph.0 - tau > 1e-9 {
                        assert_eq!(s.j, j, "case {case} at {}", start + tau);
                    }
                    tau += 1e-4;
                }
                start += ph.0;
            }
        }
        assert_eq!(braked, 4);
    }
}
