//! Closed-chain steps: the chair joint moves while both grippers hold it.
//!
//! The chair angle is interpolated on a grid anchored at the start angle (step
//! [`super::ChairConfig::chain_step`]); at each point IK is solved for both arms, each seeded by
//! the previous point's solution, a point whose joints jump more than
//! [`super::ChairConfig::max_jump`] from the previous one is rejected (the arm would have to
//! flip branches, which the chair, held in both hands, does not allow), and the whole world state
//! is checked for collisions.
//!
//! Every move from one start state in one direction shares the same grid points, so they are
//! computed once per (stance, start, direction) as a *sweep* that is extended on demand; a move
//! to a target beyond the point where the sweep failed fails at once.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::failures::{centi, Why};
use super::{angle_key, q_hash, ChairDomain, ARMS, ARM_DOF, ROBOT_DOF};
use crate::domain::Counters;
use crate::stance::Stance;
use crate::state::WorldState;

/// Identity of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SweepKey {
    stance: Stance,
    start: u64,
    up: bool,
    robot: u64,
}

/// The grid points computed so far from one start in one direction.
#[derive(Clone, Debug, Default)]
pub struct Sweep {
    rows: Vec<Vec<f64>>,
    failed: Option<(usize, Why)>,
}

impl ChairDomain {
    /// Solve one closed-chain point at `theta`, seeded by `prev` (14 arm values, the previous
    /// point at `prev_theta`). Returns the row (14 arm values and the angle) or why it failed.
    fn chain_point(
        &mut self,
        stance: &Stance,
        prev: &[f64],
        prev_theta: f64,
        theta: f64,
        counters: &mut Counters,
    ) -> Result<Vec<f64>, Why> {
        let row = self.chain_row(stance, prev, theta, false, counters)?;
        // The motion from the previous point (both arms and the chair move together) is
        // certified here only without lazy checks; otherwise once the step lies on a plan
        // ([`Self::dense_chain_path`], which certifies the executed rows either way).
        if !self.opts.lazy_paths {
            let mut from_row = prev[..ROBOT_DOF].to_vec();
            from_row.push(prev_theta);
            self.chain_motion(stance, &from_row, &row, counters)?;
        }
        Ok(row)
    }

    /// The closed-chain row at `theta`: IK for both arms seeded by `seed` (14 arm values), no
    /// joint more than the jump limit from the seed (a larger change is a flip of the arm's
    /// branch, which the chair, held in both hands, does not allow), and the world state free
    /// of collisions. No motion is certified here.
    fn chain_row(
        &mut self,
        stance: &Stance,
        seed: &[f64],
        theta: f64,
        fine: bool,
        counters: &mut Counters,
    ) -> Result<Vec<f64>, Why> {
        let mut row = Vec::with_capacity(ROBOT_DOF + 1);
        let mut rng = ChaCha8Rng::seed_from_u64(angle_key(theta));
        for arm in 0..ARMS {
            let Some(g) = stance.get(arm).grasp() else {
                return Err(Why::ArmHoldsNothing { arm });
            };
            let seed = &seed[arm * ARM_DOF..(arm + 1) * ARM_DOF];
            // the form of the grasp the arm holds (the seed is where it holds it)
            let target = self
                .grasp_target_near(g, theta, 0.0, arm, seed)
                .ok_or(Why::NoTarget { grasp: g })?;
            counters.ik_calls += 1;
            let a = &self.arms.arms[arm];
            let ik = if fine { &a.row_ik } else { &a.track_ik };
            let sol = ik
                .solve(&target, seed, &mut rng)
                .map_err(|_| Why::LosesGrasp {
                    arm,
                    grasp: g,
                    angle: centi(theta),
                })?;
            let jump = sol
                .q
                .iter()
                .zip(seed)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            if jump > self.opts.max_jump {
                return Err(Why::Jumps {
                    arm,
                    grasp: g,
                    jump: centi(jump),
                    angle: centi(theta),
                });
            }
            row.extend_from_slice(&sol.q);
        }
        if let Some((a, b)) = self.collides(&row, theta, stance, None, counters) {
            return Err(Why::ChainCollides {
                parts: (a, b),
                angle: centi(theta),
            });
        }
        row.push(theta);
        Ok(row)
    }

    /// Certifies the motion between two consecutive closed-chain rows, or says why not.
    fn chain_motion(
        &mut self,
        stance: &Stance,
        a: &[f64],
        b: &[f64],
        counters: &mut Counters,
    ) -> Result<(), Why> {
        if self.chain_segment_free(stance, a, b, counters) {
            Ok(())
        } else {
            Err(Why::ChainMotion {
                from: centi(a[ROBOT_DOF]),
                to: centi(b[ROBOT_DOF]),
                // the distance in tenths of a millimetre
                closest: self
                    .collision
                    .closest
                    .map(|(p, q, d)| (p, q, (d * 1e4).round() as i64)),
            })
        }
    }

    /// The rows a closed-chain step of a found plan is executed along: the grid rows of `path`
    /// (which starts at `from`) with rows inserted so that no two consecutive rows are more
    /// than [`super::ChairConfig::row_step`] apart in the chair angle, each solved like a grid
    /// point (IK for both arms, to the tight tolerance of `row_ik`, the jump limit, a collision
    /// check) but seeded at its fraction of a Catmull-Rom curve through the neighbouring grid
    /// rows; then every row but the ends smoothed ([`Self::smooth_rows`]), and the motion
    /// between every two consecutive rows certified. The grid row after an inserted one must be
    /// within the jump limit of it too. When a row or a motion fails,
    /// the sweep the step came from is cut at the grid row after it, so that no other move
    /// through it is proposed again, and `None` is returned.
    pub(crate) fn dense_chain_path(
        &mut self,
        from: &WorldState,
        path: &[Vec<f64>],
        counters: &mut Counters,
    ) -> Option<Vec<Vec<f64>>> {
        let mut rows: Vec<Vec<f64>> = path.first().cloned().into_iter().collect();
        // the grid row each row leads to (where a failure cuts the sweep)
        let mut grid_of: Vec<usize> = vec![0];
        for i in 1..path.len() {
            let (t0, t1) = (path[i - 1][ROBOT_DOF], path[i][ROBOT_DOF]);
            let m = ((t1 - t0).abs() / self.opts.row_step - 1e-9)
                .ceil()
                .max(1.0) as usize;
            for k in 1..=m {
                let prev = rows[rows.len() - 1].clone();
                let next = if k == m {
                    for arm in 0..ARMS {
                        let jump = (arm * ARM_DOF..(arm + 1) * ARM_DOF)
                            .map(|j| (path[i][j] - prev[j]).abs())
                            .fold(0.0, f64::max);
                        if jump > self.opts.max_jump {
                            let why = match from.stance.get(arm).grasp() {
                                Some(grasp) => Why::Jumps {
                                    arm,
                                    grasp,
                                    jump: centi(jump),
                                    angle: centi(t1),
                                },
                                None => Why::ArmHoldsNothing { arm },
                            };
                            return self.cut_sweep(from, path, i, why);
                        }
                    }
                    path[i].clone()
                } else {
                    // seeded on a Catmull-Rom curve through the neighbouring grid rows (C1
                    // across them), so that the arms' self-motion (7 joints for a 6-d grasp)
                    // follows the grid rows' and the joint path stays smooth: seeded by the
                    // row before, it drifts and kinks at the next grid row; seeded on the
                    // chord, it kinks at every grid row
                    let f = k as f64 / m as f64;
                    let theta = t0 + (t1 - t0) * f;
                    let (pa, pb) = (&path[i - 1], &path[i]);
                    let p0 = if i >= 2 { &path[i - 2] } else { pa };
                    let p3 = path.get(i + 1).unwrap_or(pb);
                    let (f2, f3) = (f * f, f * f * f);
                    let seed: Vec<f64> = (0..ROBOT_DOF)
                        .map(|j| {
                            0.5 * (2.0 * pa[j]
                                + (pb[j] - p0[j]) * f
                                + (2.0 * p0[j] - 5.0 * pa[j] + 4.0 * pb[j] - p3[j]) * f2
                                + (3.0 * pa[j] - p0[j] - 3.0 * pb[j] + p3[j]) * f3)
                        })
                        .collect();
                    match self.chain_row(&from.stance, &seed, theta, true, counters) {
                        Ok(r) => r,
                        Err(why) => return self.cut_sweep(from, path, i, why),
                    }
                };
                rows.push(next);
                grid_of.push(i);
            }
        }
        self.smooth_rows(&from.stance, &mut rows, counters);
        for r in 1..rows.len() {
            let (prev, next) = (&rows[r - 1], &rows[r]);
            if let Err(why) = self.chain_motion(&from.stance, prev, next, counters) {
                return self.cut_sweep(from, path, grid_of[r], why);
            }
        }
        Some(rows)
    }

    /// Smooths the arms' self-motion along closed-chain rows: `ChairConfig::row_smoothing`
    /// passes in which every row but the first and the last (the step's start and end states)
    /// is solved again (tight IK, jump limit, collision check) from the mean of its two
    /// neighbours of the pass before. The IK puts the mean back on the grasp constraint, so a
    /// pass halves a kink that repeats every 4 rows (the grid rows, solved from the grid row
    /// before, against the rows between, seeded on the curve through them) and keeps what the
    /// closed chain itself bends. A row whose new solution fails a check keeps its old one.
    fn smooth_rows(&mut self, stance: &Stance, rows: &mut [Vec<f64>], counters: &mut Counters) {
        let n = rows.len();
        if n < 3 {
            return;
        }
        let mut before: Vec<Vec<f64>> = rows.to_vec();
        for _ in 0..self.opts.row_smoothing {
            before.clone_from_slice(rows);
            for r in 1..n - 1 {
                let seed: Vec<f64> = (0..ROBOT_DOF)
                    .map(|j| 0.5 * (before[r - 1][j] + before[r + 1][j]))
                    .collect();
                let theta = before[r][ROBOT_DOF];
                if let Ok(row) = self.chain_row(stance, &seed, theta, true, counters) {
                    rows[r] = row;
                }
            }
        }
    }

    /// Cuts the sweep that closed-chain `path` (from `from`) came from at its grid row `i`, and
    /// logs `why`; `None`, for the caller to return.
    fn cut_sweep(
        &mut self,
        from: &WorldState,
        path: &[Vec<f64>],
        i: usize,
        why: Why,
    ) -> Option<Vec<Vec<f64>>> {
        let theta0 = from.object[0];
        let key = SweepKey {
            stance: from.stance,
            start: angle_key(theta0),
            up: path[i][ROBOT_DOF] > theta0,
            robot: q_hash(&from.robot),
        };
        // rows 1..=k of the path are the sweep's grid points 1..=k (the last row is the target,
        // which is not a grid point unless it falls on one)
        if let Some(sweep) = self.sweeps.get_mut(&key) {
            if i <= sweep.rows.len() && sweep.rows[i - 1] == path[i] {
                sweep.rows.truncate(i - 1);
                sweep.failed = Some((i, why));
            }
        }
        self.note_failure(why);
        None
    }

    /// Whether the straight segment between two closed-chain rows (14 arm values and the chair
    /// angle) is certified free by conservative advancement over every pair (the motion
    /// guarantee of [`crate::motion`]).
    fn chain_segment_free(
        &mut self,
        stance: &Stance,
        a: &[f64],
        b: &[f64],
        counters: &mut Counters,
    ) -> bool {
        let check = self.opts.free_path.motion;
        let total = self.collision.motion_bound(0..ROBOT_DOF + 1, a, b);
        let mut speeds = self.collision.row_speeds(ARMS, a, b);
        let mut buf = vec![0.0; ROBOT_DOF + 1];
        // every pair whose distance the motion changes (the rest was checked at the ends)
        let mut advance = |q: &[f64], at: f64, max_t: f64| {
            self.collision.advance(
                &q[..ROBOT_DOF],
                q[ROBOT_DOF],
                stance,
                None,
                ARMS,
                &mut speeds,
                at,
                max_t,
                counters,
            )
        };
        crate::motion::segment_certified_at(a, b, &check, total, &mut buf, &mut advance).is_some()
    }

    /// The closed-chain path from `from` to chair angle `target`: rows of 14 arm values and the
    /// angle, the first being `from`. `None` (with the reason logged) if infeasible.
    pub(crate) fn closed_chain(
        &mut self,
        from: &WorldState,
        target: f64,
        counters: &mut Counters,
    ) -> Option<Vec<Vec<f64>>> {
        if self.past_deadline() {
            return None;
        }
        let theta0 = from.object[0];
        let dist = (target - theta0).abs();
        if dist < super::ANGLE_EPS {
            return None;
        }
        if (target - self.goal).abs() < super::ANGLE_EPS {
            // A move that ends at the goal must end on grasps the IK sampler reaches there (the
            // set the heuristic reads).
            for arm in 0..ARMS {
                let g = from.stance.get(arm).grasp()?;
                if !self.goal_ok[arm].get(g as usize).copied().unwrap_or(false) {
                    return None;
                }
            }
        }
        let up = target > theta0;
        let dir = if up { 1.0 } else { -1.0 };
        let step = self.opts.chain_step;
        // grid points strictly before the target
        let k_before = ((dist / step) - 1e-9).ceil() as usize - 1;
        let key = SweepKey {
            stance: from.stance,
            start: angle_key(theta0),
            up,
            robot: q_hash(&from.robot),
        };
        let mut sweep = self.sweeps.remove(&key).unwrap_or_default();
        while sweep.rows.len() < k_before && sweep.failed.is_none() {
            let k = sweep.rows.len() + 1;
            let theta = theta0 + dir * step * k as f64;
            let (prev, prev_theta) = sweep.rows.last().map_or((from.robot.clone(), theta0), |r| {
                (r[..ROBOT_DOF].to_vec(), r[ROBOT_DOF])
            });
            match self.chain_point(&from.stance, &prev, prev_theta, theta, counters) {
                Ok(row) => sweep.rows.push(row),
                Err(e) => sweep.failed = Some((k, e)),
            }
        }
        let result = if let Some((k, why)) = sweep.failed.filter(|(k, _)| *k <= k_before) {
            let reached = theta0 + dir * step * (k - 1) as f64;
            self.note_progress(reached, why);
            self.note_failure(why);
            None
        } else {
            let (prev, prev_theta) = if k_before == 0 {
                (from.robot.clone(), theta0)
            } else {
                let r = &sweep.rows[k_before - 1];
                (r[..ROBOT_DOF].to_vec(), r[ROBOT_DOF])
            };
            match self.chain_point(&from.stance, &prev, prev_theta, target, counters) {
                Ok(last) => {
                    let mut first = from.robot.clone();
                    first.push(theta0);
                    let mut rows = Vec::with_capacity(k_before + 2);
                    rows.push(first);
                    rows.extend(sweep.rows[..k_before].iter().cloned());
                    rows.push(last);
                    Some(rows)
                }
                Err(why) => {
                    let reached = if k_before == 0 {
                        theta0
                    } else {
                        sweep.rows[k_before - 1][ROBOT_DOF]
                    };
                    self.note_progress(reached, why);
                    self.note_failure(why);
                    None
                }
            }
        };
        self.sweeps.insert(key, sweep);
        result
    }

    /// Keeps the closed-chain move that stopped closest to the goal, and why it stopped.
    fn note_progress(&mut self, reached: f64, why: Why) {
        let d = (reached - self.goal).abs();
        if self.log.best.as_ref().is_none_or(|b| d < b.0 - 1e-9) {
            self.log.best = Some((d, reached, why));
        }
    }
}
