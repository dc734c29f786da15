//! Jerk-limited one-dimensional profiles with `rsruckig` (pure Rust, `Ruckig<1>` on the stack,
//! allocation-free once built): the executor times every motion as a profile on one path
//! parameter (the position along a straight segment, or the chair angle), so that all joints stay
//! on their path, and stops with a profile on the same parameter.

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
}
