//! The free-arm steps of the chair domain, in one place: sampling a grasp (IK answers from
//! [`super::arms`], checked by [`super::collision`]), the path of a grasp step (retreat,
//! transfer, approach) and of a release step, and the certification of each straight segment
//! of one arm ([`crate::motion`]); with the grasp diagnostics of `msp grasps`.

use model::collision::Part;
use nalgebra::{Isometry3, UnitQuaternion};

use super::arms::grasp_solutions;
use super::collision::{ArmQueries, OwnArmQueries};
use super::failures::{centi, Why};
use super::{angle_key, q_hash, ChairDomain, ARMS, ARM_DOF, ROBOT_DOF};
use crate::domain::Counters;
use crate::motion::{
    densify_into, rrt_connect_best, rrt_connect_best_parallel, segment_certified_at, FreePathConfig,
};
use crate::stance::{GraspId, Stance};
use crate::state::WorldState;
use crate::store::Sample;

/// A waypoint of a free-arm path and the gripper-link contact allowed on the way to it.
type Waypoint = (Vec<f64>, Option<(usize, GraspId)>);

/// Position tolerance for "the gripper is at a grasp pose" (m).
pub(crate) const AT_GRASP_TOL: f64 = 2e-3;
/// How far (m, rad) the tool frame may be from a grasp's approach line and orientation and
/// still be on the approach ([`ChairDomain::approach_at`]). The approach is a straight line in
/// joint space, so the tool bows off the Cartesian line between its ends: up to 2.9 mm and
/// 6.5 mrad on the project's fold (`planner/tests/reuse.rs`).
const APPROACH_LATERAL_TOL: f64 = 5e-3;
const APPROACH_ROTATION_TOL: f64 = 2e-2;

impl ChairDomain {
    /// Target pose of an arm's tool frame, in the torso (chain base) frame, for a grasp at a
    /// chair angle; backed off along the tool x axis by `back` metres.
    pub fn grasp_target(&self, g: GraspId, theta: f64, back: f64) -> Option<Isometry3<f64>> {
        let grasp = self.setup.grasps.get(g as usize)?;
        let link = self.grasp_link(g)?;
        self.arms
            .target(&self.setup.chair, link, &grasp.pose, theta, back)
    }

    /// [`grasp_target`](Self::grasp_target) in the form arm `arm` at joints `q` holds (or
    /// approaches) it: for a half-turn-symmetric grasp, of its two forms the one whose
    /// orientation is nearer the arm's tool frame. A held grasp keeps its form (the hand
    /// cannot turn about the tube it holds), so the closed-chain rows and the pre-grasp follow
    /// the form the grasp step took.
    pub fn grasp_target_near(
        &self,
        g: GraspId,
        theta: f64,
        back: f64,
        arm: usize,
        q: &[f64],
    ) -> Option<Isometry3<f64>> {
        let tool = self.arms.arms.get(arm)?.chain.fk(q).rotation;
        self.grasp_form_near(g, theta, back, &tool).map(|(_, t)| t)
    }

    /// The form of grasp `g` (its pose in its link's frame) whose tool target at chair angle
    /// `theta`, backed off by `back`, is nearest in orientation to `tool`, with that target:
    /// [`grasp_target_near`](Self::grasp_target_near) for a tool frame already computed.
    pub(crate) fn grasp_form_near(
        &self,
        g: GraspId,
        theta: f64,
        back: f64,
        tool: &UnitQuaternion<f64>,
    ) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        let grasp = self.setup.grasps.get(g as usize)?;
        let link = self.grasp_link(g)?;
        grasp
            .poses()
            .filter_map(|p| {
                let t = self.arms.target(&self.setup.chair, link, &p, theta, back)?;
                Some((p, t))
            })
            .min_by(|a, b| {
                a.1.rotation
                    .angle_to(tool)
                    .total_cmp(&b.1.rotation.angle_to(tool))
            })
    }

    /// Whether grasp `g` has a second form (half-turn symmetric).
    pub(crate) fn grasp_half_turn(&self, g: GraspId) -> bool {
        self.setup
            .grasps
            .get(g as usize)
            .is_some_and(|x| x.turned.is_some())
    }

    /// The counted collision query of a world state: the first colliding pair, if any.
    pub(crate) fn collides(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
        counters: &mut Counters,
    ) -> Option<(Part, Part)> {
        self.collision
            .first_collision(robot, theta, stance, extra, None, counters)
    }

    /// IK solutions of one arm for one grasp at one chair angle, cached. The first attempt is
    /// seeded from the rest posture, further ones from random restarts; solutions closer than
    /// 0.3 rad to one already kept are dropped. Collisions are not checked here.
    pub(crate) fn grasp_ik(
        &mut self,
        arm: usize,
        g: GraspId,
        theta: f64,
        counters: &mut Counters,
    ) -> Vec<Vec<f64>> {
        if let Some(s) = self.arms.cached_ik(arm, g, theta) {
            counters.ik_cache_hits += 1;
            return s.clone();
        }
        if self.past_deadline() {
            // not cached: the search stops at its next check of the limit
            return Vec::new();
        }
        let target = self.grasp_target(g, theta, 0.0);
        let sols = self.arms.solve_and_cache(
            arm,
            g,
            theta,
            target,
            &self.setup.rest[arm],
            self.opts.ik_solutions,
            counters,
        );
        if sols.is_empty() {
            self.note_failure(Why::Unreachable {
                arm,
                grasp: g,
                angle: centi(theta),
            });
        }
        sols
    }

    pub(crate) fn grasp_name_of(&self, g: GraspId) -> String {
        self.setup
            .grasps
            .get(g as usize)
            .map_or_else(|| format!("#{g}"), |x| x.name.clone())
    }

    /// The pre-grasp posture (backed off by the approach distance) for a grasp posture,
    /// seeded from it; cached.
    pub(crate) fn pregrasp(
        &mut self,
        arm: usize,
        g: GraspId,
        theta: f64,
        q_grasp: &[f64],
        counters: &mut Counters,
    ) -> Option<Vec<f64>> {
        let target = self.grasp_target_near(g, theta, self.opts.approach, arm, q_grasp);
        self.arms.pregrasp(arm, g, theta, target, q_grasp, counters)
    }

    /// Sample world states in the intersection of `from.stance` and `to` (arm `arm` takes grasp
    /// `g`): IK solutions of the arm, the other arm where it is, collision-free with the new
    /// grasp allowed to touch, and with a reachable pre-grasp posture.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn sample_grasp(
        &mut self,
        from: &WorldState,
        arm: usize,
        g: GraspId,
        to: &Stance,
        max: usize,
        counters: &mut Counters,
        out: &mut Vec<Sample>,
    ) {
        let theta = from.object[0];
        let pkey = (q_hash(&from.robot), angle_key(theta), arm, g);
        if let Some(samples) = self.presampled.remove(&pkey) {
            for robot in samples.into_iter().take(max) {
                counters.samples_drawn += 1;
                out.push(Sample {
                    object: vec![theta],
                    robot,
                });
            }
            return;
        }
        let sols = self.grasp_ik(arm, g, theta, counters);
        let half_turn = self.grasp_half_turn(g);
        let mut kept = 0;
        for q in sols {
            if kept >= max {
                break;
            }
            // the first form of the solution that is free of collisions
            let mut free = None;
            let mut contact = None;
            for robot in grasp_solutions(&self.arms.arms, &from.robot, arm, &q, half_turn) {
                match self.collides(&robot, theta, to, None, counters) {
                    None => {
                        free = Some(robot);
                        break;
                    }
                    Some(parts) => contact = contact.or(Some(parts)),
                }
            }
            let Some(robot) = free else {
                if let Some(parts) = contact {
                    self.note_failure(Why::GraspCollides {
                        arm,
                        grasp: g,
                        angle: centi(theta),
                        parts,
                    });
                }
                continue;
            };
            counters.samples_drawn += 1;
            out.push(Sample {
                object: vec![theta],
                robot,
            });
            kept += 1;
        }
    }

    /// The grasp whose approach the arm's tool frame is on, if any: at the grasp pose or
    /// backed off from it along the approach axis by less than the approach distance (short of
    /// the pre-grasp pose by 2 mm, where no retreat is needed), within 5 mm of that line and
    /// 0.02 rad of the grasp's orientation (of the nearest such grasp).
    /// The arm has just released that grasp, or was stopped while approaching or leaving it;
    /// its open fingers may touch the grasp's link there, as on the approach, and a grasp step
    /// from here first retreats along the line.
    pub(crate) fn approach_at(&self, arm: usize, q: &[f64], theta: f64) -> Option<GraspId> {
        let tool = self.arms.arms.get(arm)?.chain.fk(q);
        let p = tool.translation.vector;
        (0..self.setup.grasps.len() as GraspId)
            .filter_map(|g| {
                let (_, t) = self.grasp_form_near(g, theta, 0.0, &tool.rotation)?;
                if t.rotation.angle_to(&tool.rotation) >= APPROACH_ROTATION_TOL {
                    return None;
                }
                let x = t.rotation * nalgebra::Vector3::x();
                let d = p - t.translation.vector;
                let back = -d.dot(&x);
                let lateral = (d + back * x).norm();
                let on_line = back > -AT_GRASP_TOL && back < self.opts.approach - AT_GRASP_TOL;
                (on_line && lateral < APPROACH_LATERAL_TOL).then_some((g, lateral))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(g, _)| g)
    }

    /// The path of a grasp step (with `check_transfer`, fully checked; without, the transfer
    /// from the retreat to the pre-grasp posture is left for [`crate::Domain::finalize_step`]):
    /// the free arm backs off from the grasp it is at (if any), moves
    /// to the pre-grasp posture of the new grasp (straight line, RRT-Connect when blocked), and
    /// approaches. Rows are the 14 arm values plus the chair angle.
    pub(crate) fn grasp_path(
        &mut self,
        from: &WorldState,
        arm: usize,
        g: GraspId,
        to: &WorldState,
        check_transfer: bool,
        counters: &mut Counters,
    ) -> Option<Vec<Vec<f64>>> {
        let theta = from.object[0];
        let other = 1 - arm;
        let (o0, o1) = (other * ARM_DOF, (other + 1) * ARM_DOF);
        if from.robot[o0..o1] != to.robot[o0..o1] {
            return None;
        }
        let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
        let q_start = from.robot[a0..a1].to_vec();
        let q_goal = to.robot[a0..a1].to_vec();
        let res = self.opts.free_path.resolution;
        let stance = from.stance;
        let mut waypoints: Vec<Waypoint> = vec![(q_start.clone(), None)];
        // retreat from a grasp just released, or from one the arm was stopped approaching
        let mut transfer_from = q_start.clone();
        if let Some(d) = self.approach_at(arm, &q_start, theta) {
            let q_ret = self.pregrasp(arm, d, theta, &q_start, counters)?;
            if !self.arm_segment_free(from, arm, &q_start, &q_ret, Some((arm, d)), counters) {
                self.note_failure(Why::RetreatCollides { grasp: d });
                return None;
            }
            waypoints.push((q_ret.clone(), Some((arm, d))));
            transfer_from = q_ret;
        }
        let q_pre = match self.pregrasp(arm, g, theta, &q_goal, counters) {
            Some(q) => q,
            None => {
                self.note_failure(Why::NoPregrasp { grasp: g });
                return None;
            }
        };
        // approach segment (the gripper may touch the link it is about to hold)
        let mut probe = from.robot.clone();
        probe[a0..a1].copy_from_slice(&q_pre);
        if self
            .collides(&probe, theta, &stance, None, counters)
            .is_some()
        {
            self.note_failure(Why::PregraspCollides { grasp: g });
            return None;
        }
        if check_transfer
            && !self.arm_segment_free(from, arm, &q_pre, &q_goal, Some((arm, g)), counters)
        {
            self.note_failure(Why::ApproachCollides { grasp: g });
            return None;
        }
        // transfer (unchecked when the check is deferred to `finalize_step`)
        if !check_transfer
            || self.arm_segment_free(from, arm, &transfer_from, &q_pre, None, counters)
        {
            waypoints.push((q_pre.clone(), None));
        } else {
            counters.rrt_calls += 1;
            let seed = q_hash(&transfer_from) ^ q_hash(&q_pre);
            let a = &self.arms.arms[arm];
            let (mut lower, mut upper) = (a.lower.clone(), a.upper.clone());
            // a continuous joint is sampled over the turn centred between the two ends (both
            // on the turn nearest the arm's start, so at most half a turn apart)
            for (i, &c) in a.chain.continuous().iter().enumerate() {
                if c {
                    let mid = 0.5 * (transfer_from[i] + q_pre[i]);
                    lower[i] = mid - std::f64::consts::PI;
                    upper[i] = mid + std::f64::consts::PI;
                }
            }
            let cfg = self.opts.free_path;
            let base = from.clone();
            let mut rrt_counters = Counters::default();
            let deadline = self.deadline;
            let past = || deadline.is_some_and(|d| std::time::Instant::now() >= d);
            // the candidates on `threads` workers, or on this one: the same path either way
            let threads = self.opts.threads.min(cfg.candidates).max(1);
            let path = if threads > 1 {
                let workers = self
                    .collision
                    .arm_workers(threads, theta, &from.stance, None);
                let mut worker_counters = vec![Counters::default(); threads];
                let mut checks: Vec<_> = workers
                    .into_iter()
                    .zip(worker_counters.iter_mut())
                    .map(|(mut queries, counters)| {
                        let robot = &base.robot;
                        move |a: &[f64], b: &[f64]| {
                            !past()
                                && certify_arm_segment(
                                    &mut queries,
                                    robot,
                                    arm,
                                    a,
                                    b,
                                    &cfg,
                                    counters,
                                )
                        }
                    })
                    .collect();
                let path = rrt_connect_best_parallel(
                    &transfer_from,
                    &q_pre,
                    &lower,
                    &upper,
                    &cfg,
                    seed,
                    &mut checks,
                    &past,
                );
                drop(checks);
                for c in &worker_counters {
                    rrt_counters.add(c);
                }
                path
            } else {
                let mut free = |a: &[f64], b: &[f64]| {
                    self.arm_segment_free(&base, arm, a, b, None, &mut rrt_counters)
                };
                rrt_connect_best(
                    &transfer_from,
                    &q_pre,
                    &lower,
                    &upper,
                    &cfg,
                    seed,
                    &mut free,
                    &past,
                )
            };
            let count = rrt_counters.collision_queries;
            counters.collision_queries += count;
            let Some(path) = path else {
                self.note_failure(Why::NoFreePath { grasp: g });
                return None;
            };
            for w in path.into_iter().skip(1) {
                waypoints.push((w, None));
            }
        }
        waypoints.push((q_goal, Some((arm, g))));
        // densify into rows
        let mut arm_rows: Vec<Vec<f64>> = vec![q_start];
        for w in waypoints.windows(2) {
            densify_into(&w[0].0, &w[1].0, res, &mut arm_rows);
        }
        let rows = arm_rows
            .into_iter()
            .map(|q| {
                let mut r = from.robot.clone();
                r[a0..a1].copy_from_slice(&q);
                r.push(theta);
                r
            })
            .collect();
        Some(rows)
    }

    /// Whether arm `arm` can move in a straight joint line from `a` to `b` (the rest of the
    /// state as in `base`), certified by conservative advancement (the motion guarantee of
    /// [`crate::motion`]).
    pub(crate) fn arm_segment_free(
        &mut self,
        base: &WorldState,
        arm: usize,
        a: &[f64],
        b: &[f64],
        extra: Option<(usize, GraspId)>,
        counters: &mut Counters,
    ) -> bool {
        let cfg = self.opts.free_path;
        self.arm_segment_free_with(base, arm, a, b, extra, &cfg, counters)
    }

    /// [`ChairDomain::arm_segment_free`] with the motion checks of `cfg` (an escape certifies
    /// with a finer least step).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn arm_segment_free_with(
        &mut self,
        base: &WorldState,
        arm: usize,
        a: &[f64],
        b: &[f64],
        extra: Option<(usize, GraspId)>,
        cfg: &FreePathConfig,
        counters: &mut Counters,
    ) -> bool {
        if self.past_deadline() {
            return false;
        }
        let mut queries = OwnArmQueries {
            collisions: &mut self.collision,
            theta: base.object[0],
            stance: base.stance,
            extra,
        };
        certify_arm_segment(&mut queries, &base.robot, arm, a, b, cfg, counters)
    }
}

/// Whether arm `arm` can move in a straight joint line from `a` to `b`, the other arm and the
/// chair as in `robot` (14 arm values), by `queries` (the domain's own or a worker's): a few
/// coarse points first, then conservative advancement along the segment.
fn certify_arm_segment(
    queries: &mut impl ArmQueries,
    robot: &[f64],
    arm: usize,
    a: &[f64],
    b: &[f64],
    cfg: &FreePathConfig,
    counters: &mut Counters,
) -> bool {
    let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
    let mut full = robot.to_vec();
    let mut buf = vec![0.0; ARM_DOF];
    // Fail fast: a blocked segment usually shows at one of a few coarse points (checked in
    // bisection order); only a segment that passes them is certified step by step.
    let coarse = cfg.resolution * 5.0;
    let mut free = |q: &[f64]| {
        full[a0..a1].copy_from_slice(q);
        queries.free_moving(&full, arm, counters)
    };
    if !crate::motion::segment_free(a, b, coarse, &mut buf, &mut free) {
        return false;
    }
    let collisions = queries.collisions();
    let total = collisions.motion_bound(a0..a1, a, b);
    // the approach bounds of this arm's pairs over the segment (the other arm stands still)
    let mut ra = robot.to_vec();
    let mut rb = robot.to_vec();
    ra[a0..a1].copy_from_slice(a);
    rb[a0..a1].copy_from_slice(b);
    let mut speeds = collisions.row_speeds(arm, &ra, &rb);
    // The ends of a segment are checked in full where they are reached; between them only
    // this arm moves, so only its pairs can change.
    let mut advance = |q: &[f64], at: f64, max_t: f64| {
        full[a0..a1].copy_from_slice(q);
        queries.advance(&full, arm, &mut speeds, at, max_t, counters)
    };
    segment_certified_at(a, b, &cfg.motion, total, &mut buf, &mut advance).is_some()
}

const _: () = assert!(ROBOT_DOF == ARMS * ARM_DOF);

impl ChairDomain {
    /// A one-character verdict on whether an arm can hold a grasp at a chair angle with the
    /// other arm at rest: `.` feasible, `I` no IK solution, `C` every IK solution collides, `P`
    /// no collision-free pre-grasp (diagnostics for reports).
    pub fn grasp_report(&mut self, arm: usize, g: GraspId, theta: f64) -> char {
        let mut counters = Counters::default();
        let sols = self.grasp_ik(arm, g, theta, &mut counters);
        if sols.is_empty() {
            return 'I';
        }
        let start = self.start_at_rest(theta);
        let Ok(to) = start
            .stance
            .with(arm, crate::stance::Attachment::Holding(g))
        else {
            return '?';
        };
        let mut any_free = false;
        let half_turn = self.grasp_half_turn(g);
        // every form of every solution, as the sampler tries them
        for q in sols {
            for mut robot in grasp_solutions(&self.arms.arms, &start.robot, arm, &q, half_turn) {
                if self
                    .collides(&robot, theta, &to, None, &mut counters)
                    .is_some()
                {
                    continue;
                }
                any_free = true;
                let q = robot[arm * ARM_DOF..(arm + 1) * ARM_DOF].to_vec();
                if let Some(p) = self.pregrasp(arm, g, theta, &q, &mut counters) {
                    robot[arm * ARM_DOF..(arm + 1) * ARM_DOF].copy_from_slice(&p);
                    if self
                        .collides(&robot, theta, &start.stance, None, &mut counters)
                        .is_none()
                    {
                        return '.';
                    }
                }
            }
        }
        if any_free {
            'P'
        } else {
            'C'
        }
    }
}

impl ChairDomain {
    /// For diagnostics: the colliding pairs of each IK solution of an arm holding a grasp at a
    /// chair angle (the other arm at rest), each form of a half-turn-symmetric grasp in the
    /// order the sampler tries them; empty when IK finds no solution.
    pub fn grasp_contacts(&mut self, arm: usize, g: GraspId, theta: f64) -> Vec<Vec<String>> {
        let mut counters = Counters::default();
        let sols = self.grasp_ik(arm, g, theta, &mut counters);
        let start = self.start_at_rest(theta);
        let Ok(stance) = start
            .stance
            .with(arm, crate::stance::Attachment::Holding(g))
        else {
            return Vec::new();
        };
        let half_turn = self.grasp_half_turn(g);
        let mut out = Vec::new();
        for q in sols {
            for robot in grasp_solutions(&self.arms.arms, &start.robot, arm, &q, half_turn) {
                out.push(self.collision.contacts(&robot, theta, &stance));
            }
        }
        out
    }
}

impl ChairDomain {
    /// The robot state after arm `arm` lets go of grasp `g`: opened and backed off to the
    /// pre-grasp pose (IK seeded from the grasp posture), collision-free in the stance `to`.
    pub(crate) fn release_sample(
        &mut self,
        from: &WorldState,
        arm: usize,
        g: GraspId,
        to: &Stance,
        counters: &mut Counters,
    ) -> Option<Vec<f64>> {
        let theta = from.object[0];
        let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
        let q_grasp = from.robot[a0..a1].to_vec();
        let Some(q_ret) = self.pregrasp(arm, g, theta, &q_grasp, counters) else {
            self.note_failure(Why::NoRetreat { grasp: g });
            return None;
        };
        let mut robot = from.robot.clone();
        robot[a0..a1].copy_from_slice(&q_ret);
        if self.collides(&robot, theta, to, None, counters).is_some() {
            self.note_failure(Why::RetreatPostureCollides { grasp: g });
            return None;
        }
        Some(robot)
    }

    /// The path of a release step: from the grasp posture straight back to the retreat
    /// posture of `to`, the opened gripper allowed to touch the link it leaves.
    pub(crate) fn release_path(
        &mut self,
        from: &WorldState,
        arm: usize,
        g: GraspId,
        to: &WorldState,
        counters: &mut Counters,
    ) -> Option<Vec<Vec<f64>>> {
        let theta = from.object[0];
        let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
        for i in 0..ROBOT_DOF {
            if (i < a0 || i >= a1) && from.robot[i] != to.robot[i] {
                return None;
            }
        }
        let (q0, q1) = (from.robot[a0..a1].to_vec(), to.robot[a0..a1].to_vec());
        // checked in the stance after the release, with the left link allowed
        let base = WorldState {
            stance: to.stance,
            object: from.object.clone(),
            robot: from.robot.clone(),
        };
        if !self.arm_segment_free(&base, arm, &q0, &q1, Some((arm, g)), counters) {
            self.note_failure(Why::RetreatCollides { grasp: g });
            return None;
        }
        let mut arm_rows = vec![q0.clone()];
        densify_into(&q0, &q1, self.opts.free_path.resolution, &mut arm_rows);
        Some(
            arm_rows
                .into_iter()
                .map(|q| {
                    let mut r = from.robot.clone();
                    r[a0..a1].copy_from_slice(&q);
                    r.push(theta);
                    r
                })
                .collect(),
        )
    }
}
