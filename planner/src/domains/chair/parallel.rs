//! Parallel sampling of stance intersections.
//!
//! When an eager search (BFS) expands a state, every grasp switch it is about to check needs
//! its intersection sampled: IK of the arm for the grasp at the current chair angle, and a
//! collision query per solution with the other arm where it is. These are independent, so with
//! [`super::ChairConfig::threads`] above one they are computed ahead
//! ([`crate::Domain::prepare`]) on scoped worker threads (crossbeam), each with its own
//! collision scratch, and kept until the search asks for them. A* checks successors one at a
//! time and does not use it. The IK and collision queries are
//! pure functions of their inputs, so the samples (and therefore the plans) are the same as on
//! one thread.

use model::collision::Allowances;
use nalgebra::Isometry3;

use super::arms::{grasp_solutions, ik_seed_key, solve_grasp_ik};
use super::failures::{centi, Why};
use super::{angle_key, q_hash, ChairDomain, ARMS, ARM_DOF};
use crate::domain::{Action, Candidate, Counters};
use crate::stance::{GraspId, Switch};
use crate::state::WorldState;

struct Job {
    arm: usize,
    grasp: GraspId,
    target: Option<Isometry3<f64>>,
    cached: Option<Vec<Vec<f64>>>,
    allow: Allowances,
    /// The stance the intersection is sampled in (where its grippers' fingers are).
    stance: crate::stance::Stance,
    /// Whether the grasp has a second form (half-turn symmetric).
    half_turn: bool,
}

struct Done {
    sols: Vec<Vec<f64>>,
    samples: Vec<Vec<f64>>,
    ik_calls: u64,
    collision_queries: u64,
}

impl ChairDomain {
    /// Sample ahead, in parallel, the intersections of the grasp switches among `cands`.
    pub(crate) fn presample(
        &mut self,
        s: &WorldState,
        cands: &[Candidate],
        counters: &mut Counters,
    ) {
        let theta = s.object[0];
        let akey = angle_key(theta);
        let rkey = q_hash(&s.robot);
        let mut jobs = Vec::new();
        for c in cands {
            let Action::Switch(Switch::Grasp { gripper, grasp }) = c.action else {
                continue;
            };
            if self.presampled.contains_key(&(rkey, akey, gripper, grasp)) {
                continue;
            }
            let allow = self.collision.allowances(&c.predicted.stance, None).clone();
            jobs.push(Job {
                arm: gripper,
                grasp,
                target: self.grasp_target(grasp, theta, 0.0),
                cached: self.arms.cached_ik(gripper, grasp, theta).cloned(),
                allow,
                stance: c.predicted.stance,
                half_turn: self.grasp_half_turn(grasp),
            });
        }
        if jobs.len() < 4 {
            // not worth starting threads: sample on demand
            return;
        }
        let threads = self.opts.threads.min(jobs.len()).max(1);
        let chunk = jobs.len().div_ceil(threads);
        let (arms, world, rest, n) = (
            &self.arms.arms,
            &self.collision.world,
            &self.setup.rest,
            self.opts.ik_solutions,
        );
        let q_template = self.collision.q_full();
        let collision = &self.collision;
        let done: Vec<Done> = crossbeam::thread::scope(|scope| {
            let handles: Vec<_> = jobs
                .chunks(chunk)
                .map(|part| {
                    scope.spawn(move |_| {
                        let mut scratch = world.scratch();
                        let mut q_full = q_template.to_vec();
                        part.iter()
                            .map(|j| {
                                let mut answer = Done {
                                    sols: Vec::new(),
                                    samples: Vec::new(),
                                    ik_calls: 0,
                                    collision_queries: 0,
                                };
                                answer.sols = match (&j.cached, &j.target) {
                                    (Some(c), _) => c.clone(),
                                    (None, Some(t)) => solve_grasp_ik(
                                        &arms[j.arm],
                                        t,
                                        &rest[j.arm],
                                        n,
                                        ik_seed_key(j.arm, j.grasp, akey),
                                        &mut answer.ik_calls,
                                    ),
                                    (None, None) => Vec::new(),
                                };
                                collision.set_grippers(&j.stance, &mut q_full);
                                for q in &answer.sols {
                                    // the first form of the solution free of collisions
                                    for robot in
                                        grasp_solutions(arms, &s.robot, j.arm, q, j.half_turn)
                                    {
                                        for (i, a) in arms.iter().enumerate().take(ARMS) {
                                            a.chain.insert(
                                                &robot[i * ARM_DOF..(i + 1) * ARM_DOF],
                                                &mut q_full,
                                            );
                                        }
                                        answer.collision_queries += 1;
                                        if let Ok(None) = world.first_collision(
                                            &mut scratch,
                                            &q_full,
                                            &[theta],
                                            &j.allow,
                                        ) {
                                            answer.samples.push(robot);
                                            break;
                                        }
                                    }
                                }
                                answer
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_default())
                .collect()
        })
        .unwrap_or_default();
        if done.len() != jobs.len() {
            // a worker failed: fall back to sampling on demand
            return;
        }
        for (job, result) in jobs.iter().zip(done) {
            counters.ik_calls += result.ik_calls;
            counters.collision_queries += result.collision_queries;
            if job.cached.is_none() {
                if result.sols.is_empty() {
                    self.note_failure(Why::Unreachable {
                        arm: job.arm,
                        grasp: job.grasp,
                        angle: centi(theta),
                    });
                }
                self.arms
                    .ik_cache
                    .insert((job.arm, job.grasp, akey), result.sols);
            }
            self.presampled
                .insert((rkey, akey, job.arm, job.grasp), result.samples);
        }
    }
}
