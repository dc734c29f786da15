//! The chair domain's collision checks: the planner's collision world (robot, chair, floor),
//! its scratch space, the pairs each kind of motion can change, the allowances of each stance
//! (the scene's one definition of a hand, through `model::arms::grasp_allowances`), and the
//! counted queries the domain makes: is a world state free, and how far may a motion advance
//! from one (conservative advancement, [`crate::motion`]).

use std::collections::HashMap;

use model::collision::{
    Allowances, CollisionScratch, CollisionWorld, MovingParts, PairSpeeds, Part,
};
use model::LinkId;

use super::{ChairConfig, ChairError, ChairSetup, ARMS, ARM_DOF, ROBOT_DOF};
use crate::domain::Counters;
use crate::stance::{GraspId, Stance};

/// Which gripper may touch which grasp's link: the holding grippers of a stance and at most
/// one gripper-grasp contact more (an approach or retreat in progress).
type AllowanceKey = [Option<(usize, GraspId)>; 3];

/// The collision world and what the domain keeps to query it.
pub(crate) struct Collisions {
    pub(crate) world: CollisionWorld,
    scratch: CollisionScratch,
    /// The scene's arms (their chains fill in `q_full`, their hands are allowed to touch what
    /// they hold).
    arms: [model::arms::Arm; ARMS],
    /// The chair link of each grasp.
    grasp_link: Vec<LinkId>,
    /// The fingers' opening while each grasp is held (m; `None`: open).
    grasp_opening: Vec<Option<f64>>,
    /// Per arm: the pairs whose distance changes when only that arm moves (paths of one arm);
    /// at index [`ARMS`], those that change when both arms and the chair move (closed chain).
    arm_pairs: [MovingParts; ARMS + 1],
    /// The robot's full joint vector (torso at its planning value), arm values filled in per
    /// query.
    q_full: Vec<f64>,
    allowance_cache: HashMap<AllowanceKey, Allowances>,
    /// Per row column (14 arm values, the chair angle): metres any point of any link (robot or
    /// chair) may move per unit change ([`model::motion::MotionBound`]).
    pub(crate) weights: Vec<f64>,
    /// Clearance every certified motion keeps (m).
    margin: f64,
    /// The closest pair of the last advancement query and its distance (for failure reports).
    pub(crate) closest: Option<(Part, Part, f64)>,
    /// While an escape from a start in contact is certified ([`Collisions::set_escape`]): the
    /// allowances of that start's stance plus its contact pairs, used by every query in place
    /// of the stance's.
    escape: Option<Allowances>,
}

impl Collisions {
    /// The collision world of `setup` with the robot at `q_full` (arm values are filled in per
    /// query) and the grasps on `grasp_link`.
    pub(crate) fn new(
        setup: &ChairSetup,
        opts: &ChairConfig,
        q_full: Vec<f64>,
        grasp_link: Vec<LinkId>,
    ) -> Result<Collisions, ChairError> {
        let grasp_opening = setup.grasps.iter().map(|g| g.opening).collect();
        let world = setup.collision_world(opts.acm_samples)?;
        let scratch = world.scratch();
        let arms = [setup.arms[0].clone(), setup.arms[1].clone()];
        // The pairs each kind of motion can change: one arm's variables, or both arms' and the
        // chair's.
        let arm_vars = |i: usize| arms[i].joint_variables().to_vec();
        let both: Vec<usize> = arm_vars(0).into_iter().chain(arm_vars(1)).collect();
        let chair_vars = [0usize];
        let arm_pairs = [
            world.motion_pairs(&arm_vars(0), &[]),
            world.motion_pairs(&arm_vars(1), &[]),
            world.motion_pairs(&both, &chair_vars),
        ];
        let robot_bound = model::motion::MotionBound::new(&setup.robot);
        let chair_bound = model::motion::MotionBound::new(&setup.chair);
        let mut weights = Vec::with_capacity(ROBOT_DOF + 1);
        for arm in &arms {
            for &v in arm.joint_variables() {
                weights.push(robot_bound.per_variable()[v]);
            }
        }
        weights.push(chair_bound.per_variable()[0]);
        Ok(Collisions {
            world,
            scratch,
            arms,
            grasp_link,
            grasp_opening,
            arm_pairs,
            q_full,
            allowance_cache: HashMap::new(),
            weights,
            margin: opts.free_path.motion.margin,
            closest: None,
            escape: None,
        })
    }

    /// The robot's full joint vector as the last query left it (a template for workers).
    pub(crate) fn q_full(&self) -> &[f64] {
        &self.q_full
    }

    /// Puts the 14 arm values of `robot` into the full joint vector, and each gripper's
    /// fingers where `stance` has them ([`Collisions::set_grippers`]).
    fn set_arms(&mut self, robot: &[f64], stance: &Stance) {
        // taken out for the call and put back: a move, no copy
        let mut q = std::mem::take(&mut self.q_full);
        self.fill(robot, stance, &mut q);
        self.q_full = q;
    }

    /// Puts the 14 arm values of `robot` and the fingers of `stance` into the full joint vector
    /// `q` (this domain's or a worker's).
    fn fill(&self, robot: &[f64], stance: &Stance, q: &mut [f64]) {
        for (i, arm) in self.arms.iter().enumerate() {
            arm.chain()
                .insert(&robot[i * ARM_DOF..(i + 1) * ARM_DOF], q);
        }
        self.set_grippers(stance, q);
    }

    /// Sets each gripper's joint in the full joint vector `q` to where the executor has its
    /// fingers in `stance`: a holding gripper closed on its grasp (the grasp's opening), a free
    /// one open (the arm's largest opening), as it approaches, leaves and travels. Before
    /// 2026-12-25 the fingers stayed at the base configuration's value (closed), so open
    /// fingers were never checked: a simulated arm with contacts found a free-arm path of the
    /// fold whose open left finger went through the seat.
    pub(crate) fn set_grippers(&self, stance: &Stance, q: &mut [f64]) {
        for (i, arm) in self.arms.iter().enumerate() {
            let opening = stance
                .get(i)
                .grasp()
                .and_then(|g| self.grasp_opening.get(g as usize).copied().flatten())
                .unwrap_or(arm.spec().max_opening);
            q[arm.gripper_variable()] = arm.gripper_value(opening);
        }
    }

    /// The key of the allowances of `stance` plus `extra`.
    fn allowance_key(stance: &Stance, extra: Option<(usize, GraspId)>) -> AllowanceKey {
        [
            stance.get(0).grasp().map(|g| (0, g)),
            stance.get(1).grasp().map(|g| (1, g)),
            extra,
        ]
    }

    /// The allowances a query uses: the escape's while one is certified
    /// ([`Collisions::set_escape`]), else those of `stance` and `extra` (made before by
    /// [`Collisions::allowances`]). Over the two fields, so that a query can borrow its scratch
    /// mutably beside them.
    fn in_force<'a>(
        escape: &'a Option<Allowances>,
        cache: &'a HashMap<AllowanceKey, Allowances>,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
    ) -> &'a Allowances {
        match escape {
            Some(e) => e,
            None => &cache[&Self::allowance_key(stance, extra)],
        }
    }

    /// Allowances for a world state: each holding gripper may touch the link it holds, and
    /// optionally one more gripper-link pair (an approach or retreat in progress). Cached.
    pub(crate) fn allowances(
        &mut self,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
    ) -> &Allowances {
        let key = Self::allowance_key(stance, extra);
        if !self.allowance_cache.contains_key(&key) {
            let holds = key
                .iter()
                .flatten()
                .filter_map(|&(arm, g)| Some((&self.arms[arm], *self.grasp_link.get(g as usize)?)));
            let allow = model::arms::grasp_allowances(holds);
            self.allowance_cache.insert(key, allow);
        }
        &self.allowance_cache[&key]
    }

    /// The counted collision query of a world state (14 arm values, chair angle `theta`): the
    /// first colliding pair, if any. With `moving_arm`, only the pairs that arm takes part in
    /// (for states along a path of that arm alone, whose ends were checked in full, so that
    /// every other pair is as it was there).
    pub(crate) fn first_collision(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
        moving_arm: Option<usize>,
        counters: &mut Counters,
    ) -> Option<(Part, Part)> {
        counters.collision_queries += 1;
        self.set_arms(robot, stance);
        self.allowances(stance, extra);
        let allow = Self::in_force(&self.escape, &self.allowance_cache, stance, extra);
        let result = match moving_arm {
            Some(arm) => self.world.first_collision_moving(
                &mut self.scratch,
                &self.q_full,
                &[theta],
                allow,
                &self.arm_pairs[arm],
            ),
            None => self
                .world
                .first_collision(&mut self.scratch, &self.q_full, &[theta], allow),
        };
        hit_or_collision(result)
    }

    /// One counted step of conservative advancement (see
    /// `model::collision::CollisionWorld::advance`) for the motion kind `pairs` (an arm, or
    /// [`ARMS`] for both arms and the chair); `None` when a pair is within the margin.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn advance(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
        pairs: usize,
        speeds: &mut PairSpeeds,
        at: f64,
        max_t: f64,
        counters: &mut Counters,
    ) -> Option<f64> {
        counters.collision_queries += 1;
        self.set_arms(robot, stance);
        self.allowances(stance, extra);
        let allow = Self::in_force(&self.escape, &self.allowance_cache, stance, extra);
        match self.world.advance(
            &mut self.scratch,
            &self.q_full,
            &[theta],
            allow,
            &self.arm_pairs[pairs],
            speeds,
            at,
            self.margin,
            max_t,
        ) {
            Ok(a) => {
                self.closest = a.limit;
                a.t
            }
            // a malformed query can only make the planner more careful
            Err(_) => None,
        }
    }

    /// `n` workers for the queries of one arm's free paths on threads of their own, in the
    /// world state's chair angle `theta` and `stance` (plus `extra`, as every query here; the
    /// escape's allowances while one is certified). Each answers as this domain's own queries
    /// would ([`Collisions::first_collision`] with a moving arm, [`Collisions::advance`]).
    pub(crate) fn arm_workers(
        &mut self,
        n: usize,
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
    ) -> Vec<ArmWorker<'_>> {
        self.allowances(stance, extra);
        let this = &*self;
        let allow = Self::in_force(&this.escape, &this.allowance_cache, stance, extra);
        (0..n)
            .map(|_| ArmWorker {
                collisions: this,
                scratch: this.world.scratch(),
                q_full: this.q_full.clone(),
                allow: allow.clone(),
                stance: *stance,
                theta,
            })
            .collect()
    }

    /// The approach bounds of the pairs of motion kind `pairs` over the segment between two
    /// rows (14 arm values and the chair angle).
    pub(crate) fn row_speeds(&self, pairs: usize, a: &[f64], b: &[f64]) -> PairSpeeds {
        let mut dq = vec![0.0; self.q_full.len()];
        for (i, arm) in self.arms.iter().enumerate() {
            let diff: Vec<f64> = (0..ARM_DOF)
                .map(|k| b[i * ARM_DOF + k] - a[i * ARM_DOF + k])
                .collect();
            arm.chain().insert(&diff, &mut dq);
        }
        let dtheta = match (a.get(ROBOT_DOF), b.get(ROBOT_DOF)) {
            (Some(x), Some(y)) => y - x,
            _ => 0.0,
        };
        self.world
            .pair_speeds(&self.arm_pairs[pairs], &dq, &[dtheta])
    }

    /// Motion bound (m) of the segment between two rows, over the columns `cols`.
    pub(crate) fn motion_bound(&self, cols: std::ops::Range<usize>, a: &[f64], b: &[f64]) -> f64 {
        self.weights[cols]
            .iter()
            .zip(a.iter().zip(b))
            .map(|(w, (p, q))| w * (p - q).abs())
            .sum()
    }

    /// The margin every certified motion keeps (m).
    pub(crate) fn margin(&self) -> f64 {
        self.margin
    }

    /// The pairs of parts in contact in a world state (those its stance and `extra` do not
    /// allow).
    pub(crate) fn contact_pairs(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
    ) -> Vec<(Part, Part)> {
        self.set_arms(robot, stance);
        self.allowances(stance, extra);
        let allow = &self.allowance_cache[&Self::allowance_key(stance, extra)];
        self.world
            .contacts(&self.q_full, &[theta], allow)
            .unwrap_or_default()
    }

    /// The pairs of parts closer than the margin in a world state (touching included), with
    /// their distances, that its stance and `extra` do not allow: what conservative advancement
    /// from it is blocked by.
    pub(crate) fn pairs_within_margin(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
    ) -> Vec<(Part, Part, f64)> {
        self.set_arms(robot, stance);
        self.allowances(stance, extra);
        let allow = &self.allowance_cache[&Self::allowance_key(stance, extra)];
        self.world
            .pairs_within(&self.q_full, &[theta], allow, self.margin)
            .unwrap_or_default()
    }

    /// The counted clearance query of a world state, over the pairs arm `arm` takes part in:
    /// the smallest distance (m) between two such parts its stance and `extra` do not allow to
    /// touch, capped at `cap` (0 on a malformed query: the planner can only become more
    /// careful).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn arm_clearance(
        &mut self,
        robot: &[f64],
        theta: f64,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
        arm: usize,
        cap: f64,
        counters: &mut Counters,
    ) -> f64 {
        counters.collision_queries += 1;
        self.set_arms(robot, stance);
        self.allowances(stance, extra);
        let allow = &self.allowance_cache[&Self::allowance_key(stance, extra)];
        self.world
            .clearance(
                &mut self.scratch,
                &self.q_full,
                &[theta],
                allow,
                Some(&self.arm_pairs[arm]),
                cap,
            )
            .map_or(0.0, |c| c.distance)
    }

    /// From now until [`Collisions::clear_escape`], every query allows what `stance` and
    /// `extra` allow and also `touching` (the contacts of a start an escape leaves), and
    /// conservative advancement lets each of `floors` come as close as its own floor (m)
    /// instead of the margin (the pairs near the start's contacts).
    pub(crate) fn set_escape(
        &mut self,
        stance: &Stance,
        extra: Option<(usize, GraspId)>,
        touching: &[(Part, Part)],
        floors: &[(Part, Part, f64)],
    ) {
        let mut allow = self.allowances(stance, extra).clone();
        for &(a, b) in touching {
            allow.allow(a, b);
        }
        for &(a, b, f) in floors {
            allow.allow_down_to(a, b, f);
        }
        self.escape = Some(allow);
    }

    /// Ends what [`Collisions::set_escape`] began.
    pub(crate) fn clear_escape(&mut self) {
        self.escape = None;
    }

    /// A pair of parts, named (`robot/link / object/link`).
    pub(crate) fn pair_name(&self, a: Part, b: Part) -> String {
        format!("{} / {}", self.world.part_name(a), self.world.part_name(b))
    }

    /// Every pair of parts in contact in a world state, named (diagnostics).
    pub(crate) fn contacts(&mut self, robot: &[f64], theta: f64, stance: &Stance) -> Vec<String> {
        self.contact_pairs(robot, theta, stance, None)
            .iter()
            .map(|&(a, b)| self.pair_name(a, b))
            .collect()
    }
}

/// A query's answer, a malformed query counted as a collision: the planner can only become
/// more careful.
fn hit_or_collision<E>(result: Result<Option<(Part, Part)>, E>) -> Option<(Part, Part)> {
    result.unwrap_or(Some((Part::Floor, Part::Floor)))
}

/// The two counted queries that certify a straight segment of one arm, the rest of the world
/// state fixed: whether a state is free in the pairs that arm takes part in, and one step of
/// conservative advancement along the segment. [`Collisions`] answers them in its own scratch
/// ([`OwnArmQueries`]); an [`ArmWorker`] on a thread of its own, with the same answers.
pub(crate) trait ArmQueries {
    /// The world the queries are made in (its motion bounds and approach speeds).
    fn collisions(&self) -> &Collisions;
    /// Whether `robot` (14 arm values) is free in the pairs `arm` takes part in.
    fn free_moving(&mut self, robot: &[f64], arm: usize, counters: &mut Counters) -> bool;
    /// One step of conservative advancement of `arm` from `robot` ([`Collisions::advance`]).
    #[allow(clippy::too_many_arguments)]
    fn advance(
        &mut self,
        robot: &[f64],
        arm: usize,
        speeds: &mut PairSpeeds,
        at: f64,
        max_t: f64,
        counters: &mut Counters,
    ) -> Option<f64>;
}

/// [`ArmQueries`] of a world state's chair angle, stance and `extra`, in the domain's own
/// scratch.
pub(crate) struct OwnArmQueries<'a> {
    /// The domain's collision checks.
    pub(crate) collisions: &'a mut Collisions,
    /// The chair angle.
    pub(crate) theta: f64,
    /// What each gripper holds.
    pub(crate) stance: Stance,
    /// One gripper-link contact more (an approach or retreat in progress).
    pub(crate) extra: Option<(usize, GraspId)>,
}

impl ArmQueries for OwnArmQueries<'_> {
    fn collisions(&self) -> &Collisions {
        self.collisions
    }

    fn free_moving(&mut self, robot: &[f64], arm: usize, counters: &mut Counters) -> bool {
        self.collisions
            .first_collision(
                robot,
                self.theta,
                &self.stance,
                self.extra,
                Some(arm),
                counters,
            )
            .is_none()
    }

    fn advance(
        &mut self,
        robot: &[f64],
        arm: usize,
        speeds: &mut PairSpeeds,
        at: f64,
        max_t: f64,
        counters: &mut Counters,
    ) -> Option<f64> {
        let (theta, stance, extra) = (self.theta, self.stance, self.extra);
        self.collisions.advance(
            robot, theta, &stance, extra, arm, speeds, at, max_t, counters,
        )
    }
}

/// The queries of one arm's free paths on a thread of its own ([`Collisions::arm_workers`]):
/// the domain's world shared, this worker's own scratch, full joint vector and allowances.
pub(crate) struct ArmWorker<'a> {
    collisions: &'a Collisions,
    scratch: CollisionScratch,
    q_full: Vec<f64>,
    allow: Allowances,
    stance: Stance,
    theta: f64,
}

impl ArmQueries for ArmWorker<'_> {
    fn collisions(&self) -> &Collisions {
        self.collisions
    }

    fn free_moving(&mut self, robot: &[f64], arm: usize, counters: &mut Counters) -> bool {
        counters.collision_queries += 1;
        let c = self.collisions;
        c.fill(robot, &self.stance, &mut self.q_full);
        let result = c.world.first_collision_moving(
            &mut self.scratch,
            &self.q_full,
            &[self.theta],
            &self.allow,
            &c.arm_pairs[arm],
        );
        hit_or_collision(result).is_none()
    }

    fn advance(
        &mut self,
        robot: &[f64],
        arm: usize,
        speeds: &mut PairSpeeds,
        at: f64,
        max_t: f64,
        counters: &mut Counters,
    ) -> Option<f64> {
        counters.collision_queries += 1;
        let c = self.collisions;
        c.fill(robot, &self.stance, &mut self.q_full);
        c.world
            .advance(
                &mut self.scratch,
                &self.q_full,
                &[self.theta],
                &self.allow,
                &c.arm_pairs[arm],
                speeds,
                at,
                c.margin,
                max_t,
            )
            .ok()
            .and_then(|a| a.t)
    }
}
