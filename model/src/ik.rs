//! Inverse kinematics for a serial chain to a 6-D pose target.
//!
//! Levenberg-Marquardt with the error-dependent damping of Sugihara (2011): the step solves
//! `(J'J'^T + λ I) y = e'`, `Δq = J'^T y`, with `λ = ½|e'|² + λ₀`, where `J'` and `e'` weight the
//! orientation rows so that metres and radians compare. Joint limits are respected with an
//! active set: a joint on a limit that the step would push past it is taken out of the
//! Jacobian and the step solved again, so the other joints make up for it (plain clamping would
//! stall there and cost a restart); every step is then clamped. Continuous joints are left free
//! and the result is wrapped to the turn nearest the seed. An attempt that stalls (a limit, a singularity) restarts from a random configuration.
//! The first attempt starts from the seed, so the answer is normally the solution nearest it;
//! when the seed attempt fails, a few extra restarts are spent and the solution nearest the seed
//! among them is returned.
//!
//! Before any iteration, a target that provably has no solution (its wrist point beyond the
//! chain's reach: [`crate::kinematics::ReachBound`]) is refused: random restarts can only fail
//! there, and proving it costs one point transform where the restarts cost hundreds of
//! iterations.
//!
//! The solver allocates only the returned joint vector: its workspace is on the stack, sized by
//! [`MAX_CHAIN_DOF`].

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};
use rand::Rng;
use thiserror::Error;

use crate::math::wrap_angle;

use crate::kinematics::{Chain, MAX_CHAIN_DOF};

/// Tolerances and effort limits of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkConfig {
    /// Largest accepted position error of the tip (m).
    pub position_tolerance: f64,
    /// Largest accepted orientation error of the tip (rad).
    pub orientation_tolerance: f64,
    /// Iterations per attempt before it counts as stalled.
    pub max_iterations: usize,
    /// Random restarts after the attempt from the seed.
    pub max_restarts: usize,
    /// Metres that one radian of orientation error weighs in the step.
    pub orientation_weight: f64,
    /// Damping floor `λ₀`, which keeps the step finite at singularities.
    pub damping: f64,
    /// Largest change of any joint in one step (rad or m).
    pub max_step: f64,
    /// When the seed attempt fails: how many more solutions to look for after the first one,
    /// keeping the one nearest the seed.
    pub extra_solutions: usize,
    /// Distance kept from each limit of a joint that has limits (rad or m): solutions lie in
    /// `[lower + limit_margin, upper - limit_margin]` (the middle of the range if it is
    /// narrower than twice the margin). A planner whose rows are smoothed by the executor
    /// keeps the smoothing room off the limits this way.
    pub limit_margin: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            position_tolerance: 1e-5,
            orientation_tolerance: 1e-4,
            max_iterations: 60,
            max_restarts: 40,
            orientation_weight: 0.25,
            damping: 1e-6,
            max_step: 0.6,
            extra_solutions: 1,
            limit_margin: 0.0,
        }
    }
}

/// A joint vector that reaches the target within tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Chain variables.
    pub q: Vec<f64>,
    /// Remaining position error (m).
    pub position_error: f64,
    /// Remaining orientation error (rad).
    pub orientation_error: f64,
    /// Iterations used over all attempts.
    pub iterations: usize,
    /// Random restarts used.
    pub restarts: usize,
}

/// Why no solution came back.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum IkError {
    /// The seed has the wrong number of values.
    #[error("seed has {got} values, the chain has {expected} variables")]
    SeedLength {
        /// The chain's number of variables.
        expected: usize,
        /// The seed's length.
        got: usize,
    },
    /// The seed contains NaN or infinity.
    #[error("seed value {index} is not finite")]
    NonFiniteSeed {
        /// Index of the bad value.
        index: usize,
    },
    /// The target pose contains NaN or infinity.
    #[error("target pose is not finite")]
    NonFiniteTarget,
    /// The target provably has no solution within the tolerances: its wrist point lies
    /// further from the shoulder than the links between them reach, whatever the joints do
    /// (see [`crate::kinematics::ReachBound`]). No iteration was spent.
    #[error(
        "no solution: the target is out of reach (its wrist point is {distance:.4} m from the \
         shoulder, the arm reaches {reach:.4} m)"
    )]
    OutOfReach {
        /// Distance of the target's wrist point from where the shoulder point can be (m).
        distance: f64,
        /// The most the chain reaches from the shoulder point, with the tolerances (m).
        reach: f64,
    },
    /// Every attempt stalled: the target is probably out of reach.
    #[error(
        "no solution within tolerance after {iterations} iterations and {restarts} restarts \
         (best: {best_position_error:.3e} m, {best_orientation_error:.3e} rad)"
    )]
    NoSolution {
        /// Smallest position error seen.
        best_position_error: f64,
        /// Orientation error of that best attempt.
        best_orientation_error: f64,
        /// Iterations used.
        iterations: usize,
        /// Restarts used.
        restarts: usize,
    },
}

/// An inverse-kinematics solver for one chain.
#[derive(Clone, Debug)]
pub struct IkSolver {
    chain: Chain,
    config: IkConfig,
}

/// Position and orientation error of `current` against `target`, both in the chain base frame.
#[inline]
pub fn pose_error(
    target: &Isometry3<f64>,
    current: &Isometry3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let ep = target.translation.vector - current.translation.vector;
    let er = (target.rotation * current.rotation.inverse()).scaled_axis();
    (ep, er)
}

struct Attempt {
    converged: bool,
    iterations: usize,
    position_error: f64,
    orientation_error: f64,
}

impl IkSolver {
    /// A solver for `chain` with `config`.
    pub fn new(chain: Chain, config: IkConfig) -> Self {
        IkSolver { chain, config }
    }

    /// The chain it solves for.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Its configuration.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }

    /// Joint-space distance between two chain vectors, with continuous joints compared the
    /// short way round.
    pub fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(self.chain.continuous())
            .map(|((x, y), &c)| {
                let d = if c { wrap_angle(x - y) } else { x - y };
                d * d
            })
            .sum::<f64>()
            .sqrt()
    }

    /// The limits solutions keep to, per chain variable: the chain's, each moved inwards by
    /// [`IkConfig::limit_margin`] (to the middle where the range is narrower than that).
    fn limits(&self) -> [(f64, f64); MAX_CHAIN_DOF] {
        let m = self.config.limit_margin;
        let mut out = [(0.0, 0.0); MAX_CHAIN_DOF];
        for (o, l) in out.iter_mut().zip(self.chain.limits()) {
            *o = if l.upper - l.lower > 2.0 * m {
                (l.lower + m, l.upper - m)
            } else {
                let mid = 0.5 * (l.lower + l.upper);
                (mid, mid)
            };
        }
        out
    }

    /// One damped least-squares descent from `q` (updated in place).
    fn descend(&self, target: &Isometry3<f64>, q: &mut [f64]) -> Attempt {
        let n = self.chain.dof();
        let cfg = &self.config;
        let w = cfg.orientation_weight;
        let mut cols = [Vector6::zeros(); MAX_CHAIN_DOF];
        let limits = self.limits();
        let continuous = self.chain.continuous();
        let mut best_e = f64::INFINITY;
        let mut since_best = 0usize;
        let mut ep_norm = f64::INFINITY;
        let mut er_norm = f64::INFINITY;
        let mut used = 0;
        for it in 0..cfg.max_iterations {
            used = it + 1;
            let pose = self.chain.fk_jacobian_into(q, &mut cols);
            let (ep, er) = pose_error(target, &pose);
            ep_norm = ep.norm();
            er_norm = er.norm();
            if ep_norm <= cfg.position_tolerance && er_norm <= cfg.orientation_tolerance {
                return Attempt {
                    converged: true,
                    iterations: it,
                    position_error: ep_norm,
                    orientation_error: er_norm,
                };
            }
            let e = Vector6::new(ep.x, ep.y, ep.z, w * er.x, w * er.y, w * er.z);
            let energy = 0.5 * e.norm_squared();
            if energy < best_e * 0.999 {
                best_e = energy;
                since_best = 0;
            } else {
                since_best += 1;
                if since_best >= 8 {
                    break;
                }
            }
            for c in cols.iter_mut().take(n) {
                c.fixed_rows_mut::<3>(3).scale_mut(w);
            }
            // Solve; a joint that sits on a limit and would be pushed past it is taken out of
            // the Jacobian and the step solved again, so the other joints make up for it
            // instead of the clamp eating the step (active-set handling of the limits).
            let mut dq = [0.0; MAX_CHAIN_DOF];
            let mut blocked = [false; MAX_CHAIN_DOF];
            let mut solved = false;
            for _pass in 0..2 {
                let mut a = Matrix6::identity() * (energy + cfg.damping);
                for (c, _) in cols.iter().take(n).zip(&blocked).filter(|(_, b)| !**b) {
                    a.ger(1.0, c, c, 1.0);
                }
                let Some(chol) = a.cholesky() else { break };
                let y = chol.solve(&e);
                let mut newly_blocked = false;
                for i in 0..n {
                    dq[i] = if blocked[i] { 0.0 } else { cols[i].dot(&y) };
                    if !continuous[i]
                        && ((q[i] <= limits[i].0 && dq[i] < 0.0)
                            || (q[i] >= limits[i].1 && dq[i] > 0.0))
                    {
                        blocked[i] = true;
                        newly_blocked = true;
                    }
                }
                solved = true;
                if !newly_blocked {
                    break;
                }
            }
            if !solved {
                break;
            }
            let mut largest = 0.0f64;
            for d in dq.iter().take(n) {
                largest = largest.max(d.abs());
            }
            let scale = if largest > cfg.max_step {
                cfg.max_step / largest
            } else {
                1.0
            };
            for i in 0..n {
                let v = q[i] + scale * dq[i];
                q[i] = if continuous[i] {
                    v
                } else {
                    v.clamp(limits[i].0, limits[i].1)
                };
            }
        }
        // Final check after the last step.
        let pose = self.chain.fk(q);
        let (ep, er) = pose_error(target, &pose);
        let (p, r) = (ep.norm(), er.norm());
        if p <= cfg.position_tolerance && r <= cfg.orientation_tolerance {
            ep_norm = p;
            er_norm = r;
            return Attempt {
                converged: true,
                iterations: used,
                position_error: ep_norm,
                orientation_error: er_norm,
            };
        }
        Attempt {
            converged: false,
            iterations: used,
            position_error: ep_norm.min(p),
            orientation_error: er_norm.min(r),
        }
    }

    /// Solves for chain variables that put the tip at `target` (in the chain's base frame),
    /// starting from `seed` (clamped into the limits). Deterministic for a given `rng` state.
    pub fn solve(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        rng: &mut impl Rng,
    ) -> Result<IkSolution, IkError> {
        let n = self.chain.dof();
        if seed.len() != n {
            return Err(IkError::SeedLength {
                expected: n,
                got: seed.len(),
            });
        }
        if let Some(index) = seed.iter().position(|v| !v.is_finite()) {
            return Err(IkError::NonFiniteSeed { index });
        }
        let t = target.translation.vector;
        let r = target.rotation.coords;
        if !t.iter().chain(r.iter()).all(|v| v.is_finite()) {
            return Err(IkError::NonFiniteTarget);
        }
        if let Some(bound) = self.chain.reach_bound() {
            // An accepted pose is within the position tolerance and turned by at most the
            // orientation tolerance, which moves the wrist point by at most that angle times
            // its distance from the tip; 1e-9 m covers the rounding of the transforms.
            let reach = bound.reach()
                + self.config.position_tolerance
                + self.config.orientation_tolerance * bound.wrist_in_tip().norm()
                + 1e-9;
            let distance = bound.wrist_distance(target);
            if distance > reach {
                return Err(IkError::OutOfReach { distance, reach });
            }
        }
        let limits = self.limits();
        let mut seed_clamped = [0.0; MAX_CHAIN_DOF];
        for i in 0..n {
            seed_clamped[i] = if self.chain.continuous()[i] {
                seed[i]
            } else {
                seed[i].clamp(limits[i].0, limits[i].1)
            };
        }
        let seed = &seed_clamped[..n];

        let mut q = [0.0; MAX_CHAIN_DOF];
        q[..n].copy_from_slice(seed);
        let mut iterations = 0;
        let mut best_p = f64::INFINITY;
        let mut best_r = f64::INFINITY;
        let mut found: Option<([f64; MAX_CHAIN_DOF], f64, f64, f64)> = None;
        let mut extra_left = self.config.extra_solutions;
        let mut restarts = 0;
        for attempt in 0..=self.config.max_restarts {
            if attempt > 0 {
                restarts = attempt;
                self.chain.random_configuration_into(rng, &mut q[..n]);
            }
            let a = self.descend(target, &mut q[..n]);
            iterations += a.iterations;
            if a.position_error < best_p {
                best_p = a.position_error;
                best_r = a.orientation_error;
            }
            if a.converged {
                self.chain.nearest_turns(&mut q[..n], seed);
                let d = self.distance(&q[..n], seed);
                if found.as_ref().is_none_or(|f| d < f.3) {
                    found = Some((q, a.position_error, a.orientation_error, d));
                }
                if attempt == 0 || extra_left == 0 {
                    break;
                }
                extra_left -= 1;
            }
        }
        match found {
            Some((q, position_error, orientation_error, _)) => Ok(IkSolution {
                q: q[..n].to_vec(),
                position_error,
                orientation_error,
                iterations,
                restarts,
            }),
            None => Err(IkError::NoSolution {
                best_position_error: best_p,
                best_orientation_error: best_r,
                iterations,
                restarts,
            }),
        }
    }
}
