//! The chair domain: a two-armed PR2 folds or unfolds a folding chair.
//!
//! * Grippers: the scene's two arms (`[[robot.arms]]`, read as `model::arms::Arm`), in the
//!   scene's order (for the PR2: left, right), 7 chain variables each, both chains from the same
//!   base link, the torso joint held at the scene's planning value. The robot state is the 14
//!   arm variables, first arm then second.
//! * Object: the chair's independent variable (`seat_joint`; the leg frame is its mimic).
//!   Candidate chair angles are a discretisation of the joint range plus the goal.
//! * Grasps: the grasp set's poses of the gripper tool frame in a chair link's frame.
//! * A grasp is feasible when IK reaches it ([`reachability`]) and the world state is free of
//!   collisions (parry3d through `model::collision`, the gripper being allowed to touch the link
//!   it holds). Free-arm motion goes through a pre-grasp pose backed off along the gripper's
//!   approach axis ([`reachability`], through [`crate::motion`]); the chair moves only in a closed-chain step
//!   ([`closed_chain`]) while the two grippers hold two links joined by a moving joint.

mod arms;
pub mod closed_chain;
mod collision;
mod escape;
mod failures;
mod held;
pub mod parallel;
pub mod reachability;
mod setup;

use std::collections::HashMap;

use model::collision::CollisionWorld;
use model::{Chain, LinkId};
use nalgebra::Isometry3;
use rand_chacha::ChaCha8Rng;

use crate::domain::{Action, Candidate, Counters, Domain, RequestError};
use crate::plan::{PlanStep, StepKind};
use crate::stance::{Attachment, GraspId, Stance, Switch};
use crate::state::{StateKey, WorldState};
use crate::store::Sample;

pub use crate::motion::{FreePathConfig, MotionCheck};
pub use failures::ChairRequestError;
pub use held::HeldAngle;
pub use setup::{ChairConfig, ChairError, ChairGrasp, ChairSetup, SetupPaths};

use failures::{FailureLog, Why};

/// Number of arms (grippers) of the chair domain.
pub const ARMS: usize = 2;
/// Variables per arm.
pub const ARM_DOF: usize = 7;
/// Width of the robot state (both arms).
pub const ROBOT_DOF: usize = ARMS * ARM_DOF;
const TAG_MOVE_CHAIR: u32 = 0;
/// Heuristic value of a state from which the goal cannot be reached.
pub const UNREACHABLE_H: u32 = 1_000_000;
/// Tolerance on chair angles (rad) for "at the goal" and keys.
pub const ANGLE_EPS: f64 = 1e-6;

/// The chair domain (implements [`Domain`]): the set-up it was built from, the task (goal,
/// candidate angles, which grasps can end a move), and the parts that own their state: the
/// arms ([`arms`]: kinematics, IK caches), the collision checks ([`collision`]: world,
/// scratch, allowances) and the closed-chain sweeps ([`closed_chain`]). The free-arm steps
/// (`reachable` for grasps and releases) are in [`reachability`].
pub struct ChairDomain {
    pub(crate) setup: ChairSetup,
    pub(crate) opts: ChairConfig,
    pub(crate) goal: f64,
    pub(crate) chair_limits: (f64, f64),
    /// Whether the chair joint is continuous (its range is then the request's start to goal).
    pub(crate) chair_continuous: bool,
    pub(crate) chair_var: String,
    /// The arms: kinematics and IK answers.
    pub(crate) arms: arms::Arms,
    /// The collision world and its queries.
    pub(crate) collision: collision::Collisions,
    /// The chair link of each grasp.
    pub(crate) grasp_link: Vec<LinkId>,
    /// Pairs of chair links (rigid groups) whose relative pose a joint changes.
    pub(crate) moving_pairs: Vec<(LinkId, LinkId)>,
    pub(crate) angles: Vec<f64>,
    pub(crate) grasp_ids: Vec<GraspId>,
    /// The closed-chain moves computed so far.
    pub(crate) sweeps: HashMap<closed_chain::SweepKey, closed_chain::Sweep>,
    pub(crate) log: FailureLog,
    /// Per arm and grasp: whether the grasp IK sampler reaches it at the goal angle. A chair
    /// move may end at the goal only with both grasps in this set; the heuristic reads it.
    pub(crate) goal_ok: [Vec<bool>; ARMS],
    /// Per arm: the rigid chair bodies (rigid-root links) holding at least one grasp in
    /// `goal_ok`, so that the heuristic, evaluated for every state the search meets, does not
    /// walk every grasp (2,000 and more in dense sets) each time.
    pub(crate) goal_links: [Vec<LinkId>; ARMS],
    /// Grasp intersection samples computed ahead on worker threads, by (robot state hash, chair
    /// angle key, arm, grasp).
    pub(crate) presampled: HashMap<(u64, u64, usize, GraspId), Vec<Vec<f64>>>,
    /// When the search gives up; sampling loops stop here too.
    pub(crate) deadline: Option<std::time::Instant>,
}

impl std::fmt::Debug for ChairDomain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChairDomain")
            .field("goal", &self.goal)
            .field("grasps", &self.setup.grasps.len())
            .field("angles", &self.angles.len())
            .finish()
    }
}

/// The chair domain's name for a kind of step: an object move is `move_chair`, the others
/// keep their generic names.
pub fn step_name(kind: StepKind) -> &'static str {
    match kind {
        StepKind::MoveObject => "move_chair",
        other => other.generic_name(),
    }
}

/// `theta`, or the limit it lies within [`ANGLE_EPS`] of.
fn snap_to_limits(theta: f64, lower: f64, upper: f64) -> f64 {
    if (theta - lower).abs() <= ANGLE_EPS {
        lower
    } else if (theta - upper).abs() <= ANGLE_EPS {
        upper
    } else {
        theta
    }
}

/// Quantised angle key.
pub(crate) fn angle_key(theta: f64) -> u64 {
    (theta / ANGLE_EPS).round() as i64 as u64
}

/// Bit hash of a joint vector.
pub(crate) fn q_hash(q: &[f64]) -> u64 {
    let mut h = crate::store::Fnv::new();
    for v in q {
        h.write_u64(v.to_bits());
    }
    h.finish()
}

impl ChairDomain {
    /// Build the domain for a goal chair angle.
    pub fn new(setup: ChairSetup, opts: ChairConfig, goal: f64) -> Result<ChairDomain, ChairError> {
        if setup.chair.dof() != 1 {
            return Err(ChairError::ChairDof(setup.chair.dof()));
        }
        if setup.grasps.is_empty() {
            return Err(ChairError::NoGrasps);
        }
        if opts.angles < 2
            || opts.chain_step.is_nan()
            || opts.chain_step <= 0.0
            || opts.row_step.is_nan()
            || opts.row_step <= 0.0
            || opts.ik_limit_margin.is_nan()
            || opts.ik_limit_margin < 0.0
            || opts.max_jump.is_nan()
            || opts.max_jump <= 0.0
            || opts.free_path.candidates == 0
        {
            return Err(ChairError::BadOption(
                "need at least 2 angles, positive chain and row steps, a positive jump limit, \
                 a non-negative IK limit margin and at least one RRT candidate"
                    .into(),
            ));
        }
        if setup.arms.len() != ARMS
            || setup.arms.iter().any(|a| a.chain().dof() != ARM_DOF)
            || setup.arms[0].base() != setup.arms[1].base()
        {
            return Err(ChairError::ArmLayout(format!(
                "the setup has {} arms",
                setup.arms.len()
            )));
        }
        for (i, r) in setup.rest.iter().enumerate() {
            if r.len() != ARM_DOF {
                return Err(ChairError::RestLength {
                    arm: setup.arm_name(i).to_string(),
                    got: r.len(),
                });
            }
        }
        let var = &setup.chair.variables()[0];
        // A continuous seat joint has no range of its own: it plans like a revolute joint over
        // the requested angles (set from the start and the goal when a request arrives).
        let chair_continuous = !(var.limits.lower.is_finite() && var.limits.upper.is_finite());
        let goal = if chair_continuous {
            goal
        } else {
            snap_to_limits(goal, var.limits.lower, var.limits.upper)
        };
        let chair_limits = if chair_continuous {
            (goal, goal)
        } else {
            (var.limits.lower, var.limits.upper)
        };
        let chair_var = var.name.clone();
        let mut q_full = setup.base_configuration();
        let arms = arms::Arms::new(&setup, &q_full, &opts)?;
        for (i, arm) in arms.arms.iter().enumerate() {
            arm.chain.check(&setup.rest[i])?;
            arm.chain.insert(&setup.rest[i], &mut q_full);
        }
        let mut grasp_link = Vec::with_capacity(setup.grasps.len());
        for g in &setup.grasps {
            let l = setup
                .chair
                .link_id(&g.link)
                .map_err(|_| ChairError::UnknownGraspLink {
                    grasp: g.name.clone(),
                    link: g.link.clone(),
                })?;
            grasp_link.push(l);
        }
        let moving_pairs = setup.chair.moving_link_pairs();
        let collision = collision::Collisions::new(&setup, &opts, q_full, grasp_link.clone())?;
        let grasp_ids = (0..setup.grasps.len() as GraspId).collect();
        let mut domain = ChairDomain {
            setup,
            opts,
            goal,
            chair_limits,
            chair_continuous,
            chair_var,
            arms,
            collision,
            grasp_link,
            moving_pairs,
            angles: Vec::new(),
            grasp_ids,
            sweeps: HashMap::new(),
            log: FailureLog::default(),
            goal_ok: [Vec::new(), Vec::new()],
            goal_links: [Vec::new(), Vec::new()],
            presampled: HashMap::new(),
            deadline: None,
        };
        domain.rebuild_angles();
        Ok(domain)
    }

    fn rebuild_angles(&mut self) {
        let (lo, hi) = self.chair_limits;
        let n = self.opts.angles.max(2);
        let mut a: Vec<f64> = (0..n)
            .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
            .collect();
        if self.goal >= lo - ANGLE_EPS && self.goal <= hi + ANGLE_EPS {
            a.push(self.goal);
        }
        a.sort_by(f64::total_cmp);
        a.dedup_by(|x, y| (*x - *y).abs() < ANGLE_EPS);
        self.angles = a;
    }

    /// The chair angle as the planner takes it: within [`ANGLE_EPS`] of a joint limit is the
    /// limit.
    pub fn snap_angle(&self, theta: f64) -> f64 {
        if self.chair_continuous {
            theta
        } else {
            let l = self.setup.chair.variables()[0].limits;
            snap_to_limits(theta, l.lower, l.upper)
        }
    }

    /// Set a new goal angle (the caches stay valid).
    pub fn set_goal(&mut self, goal: f64) {
        let goal = self.snap_angle(goal);
        self.goal = goal;
        self.log = FailureLog::default();
        self.rebuild_angles();
    }

    /// Move the chair (a fresh estimate of its base pose, in the robot's root frame). Every
    /// cache that depends on where the chair is (IK, pre-grasps, closed-chain sweeps) is
    /// cleared.
    pub fn set_chair_pose(&mut self, chair_pose: Isometry3<f64>) {
        self.arms
            .set_chair_pose(&self.setup.chair_pose, &chair_pose);
        self.setup.chair_pose = chair_pose;
        self.collision
            .world
            .set_object_pose(self.setup.robot_base * chair_pose);
        self.sweeps.clear();
        self.presampled.clear();
    }

    /// Whether the search's deadline has passed (sampling loops check it).
    pub(crate) fn past_deadline(&self) -> bool {
        self.deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
    }

    /// The motion guarantee of every path this domain makes: no point of any robot or chair
    /// link moves more than this between two checked states (m).
    pub fn motion_bound(&self) -> f64 {
        self.opts.free_path.motion.max_step
    }

    /// How far any point of the chair can move per radian of the chair angle (m/rad): for
    /// every chair link, the sum over the joints between it and the chair's root that the
    /// angle drives (a mimic by its multiplier) of the joint's reach
    /// (`model::motion::MotionBound`); the largest over the links. Links on separate branches
    /// (the seat and the leg frame both hang from the back) are not summed, so this is
    /// tighter than the bound per variable the motion checks use.
    pub fn chair_point_bound(&self) -> f64 {
        let chair = &self.setup.chair;
        let bound = model::motion::MotionBound::new(chair);
        let joints = chair.joints();
        let gain = |k: usize| -> f64 {
            let j = &joints[k];
            let driven = match (j.variable, j.mimic) {
                (Some(0), _) => Some(1.0),
                (None, Some(m)) => (joints[m.leader.0].variable == Some(0)).then_some(m.multiplier),
                _ => None,
            };
            driven.map_or(0.0, |m| {
                if j.kind == model::JointKind::Prismatic {
                    m.abs()
                } else {
                    bound.reach(k) * m.abs()
                }
            })
        };
        let mut best = 0.0f64;
        for link in 0..chair.links().len() {
            let mut at = LinkId(link);
            let mut sum = 0.0;
            // walk up to the root (a tree: one parent joint per link, at most one per joint)
            for _ in 0..joints.len() {
                let Some(k) = joints.iter().position(|j| j.child == at) else {
                    break;
                };
                sum += gain(k);
                at = joints[k].parent;
            }
            best = best.max(sum);
        }
        best
    }

    /// The goal angle.
    pub fn goal(&self) -> f64 {
        self.goal
    }

    /// The candidate chair angles.
    pub fn angles(&self) -> &[f64] {
        &self.angles
    }

    /// The chair joint's limits.
    pub fn chair_limits(&self) -> (f64, f64) {
        self.chair_limits
    }

    /// The setup the domain was built from.
    pub fn setup(&self) -> &ChairSetup {
        &self.setup
    }

    /// The options.
    pub fn options(&self) -> &ChairConfig {
        &self.opts
    }

    /// The collision world (robot, chair, floor) the domain checks against.
    pub fn collision_world(&self) -> &CollisionWorld {
        &self.collision.world
    }

    /// The chain of one arm (0 = left, 1 = right).
    pub fn arm_chain(&self, arm: usize) -> Option<&Chain> {
        self.arms.arms.get(arm).map(|a| &a.chain)
    }

    /// The hand links of one arm (allowed to touch the chair link it holds).
    pub fn gripper_links(&self, arm: usize) -> &[LinkId] {
        self.arms
            .arms
            .get(arm)
            .map_or(&[][..], |a| a.spec.hand_links())
    }

    /// The chair link of a grasp.
    pub fn grasp_link(&self, g: GraspId) -> Option<LinkId> {
        self.grasp_link.get(g as usize).copied()
    }

    /// Start state: the chair at `theta` (snapped to a limit within [`ANGLE_EPS`]), both arms
    /// at rest, both grippers free.
    pub fn start_at_rest(&self, theta: f64) -> WorldState {
        let theta = self.snap_angle(theta);
        let mut robot = Vec::with_capacity(ROBOT_DOF);
        for r in &self.setup.rest {
            robot.extend_from_slice(r);
        }
        WorldState {
            stance: Stance::free::<ARMS>(),
            object: vec![theta],
            robot,
        }
    }

    /// Whether two grasps may move the chair together (their links are joined by a moving
    /// joint).
    pub fn is_closed_chain_pair(&self, a: GraspId, b: GraspId) -> bool {
        let (Some(la), Some(lb)) = (self.grasp_link(a), self.grasp_link(b)) else {
            return false;
        };
        let (la, lb) = (
            self.setup.chair.rigid_root(la),
            self.setup.chair.rigid_root(lb),
        );
        let key = (la.min(lb), la.max(lb));
        la != lb && self.moving_pairs.contains(&key)
    }

    fn closed_chain_stance(&self, s: &Stance) -> bool {
        match (s.get(0).grasp(), s.get(1).grasp()) {
            (Some(a), Some(b)) => self.is_closed_chain_pair(a, b),
            _ => false,
        }
    }

    /// Counts a failed check (formatted only if the failure is explained).
    pub(crate) fn note_failure(&mut self, why: Why) {
        self.log.note(why);
    }

    pub(crate) fn make_step(
        &self,
        kind: StepKind,
        gripper: Option<usize>,
        grasp: Option<GraspId>,
        from: f64,
        to: f64,
        path: Vec<Vec<f64>>,
    ) -> PlanStep {
        PlanStep::new(
            kind,
            gripper.map(|g| (g, self.setup.arm_name(g).to_string())),
            grasp.map(|g| (g, self.grasp_name(g))),
            vec![from],
            vec![to],
            path,
        )
    }
}

impl ChairDomain {
    fn check_start(&mut self, start: &WorldState) -> Result<(), ChairRequestError> {
        self.log = FailureLog::default();
        if self.chair_continuous {
            let theta = start.object.first().copied().unwrap_or(self.goal);
            if !theta.is_finite() || !self.goal.is_finite() {
                return Err(ChairRequestError::NonFiniteAngles);
            }
            self.chair_limits = (theta.min(self.goal), theta.max(self.goal));
        }
        self.rebuild_angles();
        let (lo, hi) = self.chair_limits;
        if !self.goal.is_finite() || self.goal < lo - ANGLE_EPS || self.goal > hi + ANGLE_EPS {
            return Err(ChairRequestError::GoalOutOfRange {
                goal: self.goal,
                joint: self.chair_var.clone(),
                lower: lo,
                upper: hi,
            });
        }
        if start.robot.len() != ROBOT_DOF
            || start.object.len() != 1
            || start.stance.grippers() != ARMS
        {
            return Err(ChairRequestError::StartShape {
                robot: ROBOT_DOF,
                grippers: ARMS,
            });
        }
        let theta = start.object[0];
        if !theta.is_finite() || theta < lo - ANGLE_EPS || theta > hi + ANGLE_EPS {
            return Err(ChairRequestError::StartOutOfRange {
                angle: theta,
                joint: self.chair_var.clone(),
                lower: lo,
                upper: hi,
            });
        }
        for (i, arm) in self.arms.arms.iter().enumerate() {
            let q = &start.robot[i * ARM_DOF..(i + 1) * ARM_DOF];
            arm.chain
                .check(q)
                .map_err(|source| ChairRequestError::StartPosture {
                    arm: arm.spec.name().to_string(),
                    source,
                })?;
        }
        for (i, g) in start.stance.held() {
            if g as usize >= self.setup.grasps.len() {
                return Err(ChairRequestError::UnknownStartGrasp {
                    arm: self.setup.arm_name(i).to_string(),
                    grasp: g,
                });
            }
        }
        let mut counters = Counters::default();
        let approaching = self.start_approach(start);
        if let Some((a, b)) = self.collides(
            &start.robot,
            theta,
            &start.stance,
            approaching,
            &mut counters,
        ) {
            return Err(ChairRequestError::StartInCollision {
                first: self.collision.world.part_name(a),
                second: self.collision.world.part_name(b),
            });
        }
        // a free arm closer to the chair than the margin cannot leave by a certified motion
        // (a knock short of touching it); the escape (`Domain::escape`) takes it out
        if let Some((arm, chair, d)) = self.free_arm_near_chair(start, approaching).first() {
            return Err(ChairRequestError::StartNearChair {
                first: self.collision.world.part_name(*arm),
                second: self.collision.world.part_name(*chair),
                distance_mm: d * 1e3,
                margin_mm: self.collision.margin() * 1e3,
            });
        }
        Ok(())
    }

    /// The gripper-grasp contact a start may have: a free arm stopped on a grasp's approach
    /// (or just after releasing it) may touch that grasp's link with its open fingers, as on
    /// the approach; its first motion retreats. `start` has the domain's shape.
    pub(crate) fn start_approach(&self, start: &WorldState) -> Option<(usize, GraspId)> {
        let theta = start.object[0];
        (0..ARMS)
            .filter(|&arm| start.stance.get(arm).grasp().is_none())
            .find_map(|arm| {
                let q = &start.robot[arm * ARM_DOF..(arm + 1) * ARM_DOF];
                self.approach_at(arm, q, theta).map(|g| (arm, g))
            })
    }

    /// Compute which grasps the IK sampler reaches at the goal angle, and refuse a goal that
    /// no pair of grasps joined by a moving joint can hold.
    fn check_goal_grasps(&mut self, counters: &mut Counters) -> Result<(), RequestError> {
        let theta = self.goal;
        let n = self.setup.grasps.len();
        for arm in 0..ARMS {
            let mut ok = Vec::with_capacity(n);
            for g in 0..n as GraspId {
                if self.past_deadline() {
                    return Err(RequestError::TimeLimit);
                }
                ok.push(!self.grasp_ik(arm, g, theta, counters).is_empty());
            }
            let mut links: Vec<LinkId> = (0..n as GraspId)
                .filter(|&g| ok[g as usize])
                .filter_map(|g| self.grasp_link(g).map(|l| self.setup.chair.rigid_root(l)))
                .collect();
            links.sort_unstable_by_key(|l| l.0);
            links.dedup();
            self.goal_ok[arm] = ok;
            self.goal_links[arm] = links;
        }
        let start_angle_ok = self.goal_cost(&Stance::free::<ARMS>()).is_some();
        if start_angle_ok {
            Ok(())
        } else {
            Err(RequestError::unreachable(ChairRequestError::NoGoalGrasps {
                goal: theta,
            }))
        }
    }

    /// Fewest grasps and releases that turn `stance` into one that can end a chair move at the
    /// goal: both grippers on grasps reachable at the goal, on two links a moving joint joins.
    /// `None` when no such stance exists.
    pub(crate) fn goal_cost(&self, stance: &Stance) -> Option<u32> {
        let mut best: Option<u32> = None;
        // cost of arm `arm` ending on a goal-feasible grasp on rigid link `l`
        let arm_cost = |arm: usize, l: LinkId| -> Option<u32> {
            let feasible_on = |g: GraspId| {
                self.goal_ok[arm].get(g as usize).copied().unwrap_or(false)
                    && self.grasp_link(g).map(|x| self.setup.chair.rigid_root(x)) == Some(l)
            };
            if !self.goal_links[arm].contains(&l) {
                return None;
            }
            Some(match stance.get(arm).grasp() {
                None => 1,
                Some(g) if feasible_on(g) => 0,
                Some(_) => 2,
            })
        };
        for &(a, b) in &self.moving_pairs {
            for (l0, l1) in [(a, b), (b, a)] {
                if let (Some(c0), Some(c1)) = (arm_cost(0, l0), arm_cost(1, l1)) {
                    let c = c0 + c1;
                    best = Some(best.map_or(c, |x| x.min(c)));
                }
            }
        }
        best
    }
}

impl Domain for ChairDomain {
    fn grippers(&self) -> usize {
        ARMS
    }

    fn gripper_names(&self) -> Vec<String> {
        self.setup
            .arms
            .iter()
            .map(|a| a.name().to_string())
            .collect()
    }

    fn robot_joint_names(&self) -> Vec<String> {
        self.arms
            .arms
            .iter()
            .flat_map(|a| a.chain.variable_names().iter().cloned())
            .collect()
    }

    fn object_joint_names(&self) -> Vec<String> {
        vec![self.chair_var.clone()]
    }

    fn step_name(&self, kind: StepKind) -> &'static str {
        step_name(kind)
    }

    fn grasp_name(&self, grasp: GraspId) -> String {
        self.setup
            .grasps
            .get(grasp as usize)
            .map_or_else(|| format!("#{grasp}"), |g| g.name.clone())
    }

    fn check_request(
        &mut self,
        start: &WorldState,
        counters: &mut Counters,
    ) -> Result<(), RequestError> {
        self.check_start(start).map_err(RequestError::invalid)?;
        self.check_goal_grasps(counters)
    }

    fn escape(
        &mut self,
        start: &WorldState,
        counters: &mut Counters,
    ) -> Option<Result<(PlanStep, WorldState), String>> {
        self.escape_step(start, counters)
    }

    fn is_goal(&self, s: &WorldState) -> bool {
        (s.object[0] - self.goal).abs() < ANGLE_EPS
            && (!self.opts.release_at_goal || s.stance.holding_count() == 0)
    }

    fn key(&self, s: &WorldState) -> StateKey {
        StateKey::config(s.stance, angle_key(s.object[0]))
    }

    fn candidates(&mut self, s: &WorldState, out: &mut Vec<Candidate>, _counters: &mut Counters) {
        let theta = s.object[0];
        let okey = angle_key(theta);
        for i in 0..ARMS {
            match s.stance.get(i) {
                Attachment::Free => {
                    let other = s.stance.get(1 - i).grasp();
                    for &g in &self.grasp_ids {
                        if other == Some(g) {
                            continue;
                        }
                        let Ok(to) = s.stance.with(i, Attachment::Holding(g)) else {
                            continue;
                        };
                        out.push(Candidate {
                            action: Action::Switch(Switch::Grasp {
                                gripper: i,
                                grasp: g,
                            }),
                            predicted: StateKey::config(to, okey),
                        });
                    }
                }
                Attachment::Holding(g) => {
                    let Ok(to) = s.stance.with(i, Attachment::Free) else {
                        continue;
                    };
                    out.push(Candidate {
                        action: Action::Switch(Switch::Release {
                            gripper: i,
                            grasp: g,
                        }),
                        predicted: StateKey::config(to, okey),
                    });
                }
            }
        }
        if self.closed_chain_stance(&s.stance) {
            for &a in &self.angles {
                if (a - theta).abs() < ANGLE_EPS {
                    continue;
                }
                out.push(Candidate {
                    action: Action::Move {
                        target_object: vec![a],
                        tag: TAG_MOVE_CHAIR,
                    },
                    predicted: StateKey::config(s.stance, angle_key(a)),
                });
            }
        }
    }

    fn sample_intersection(
        &mut self,
        from: &WorldState,
        switch: Switch,
        to: &Stance,
        max: usize,
        _rng: &mut ChaCha8Rng,
        counters: &mut Counters,
        out: &mut Vec<Sample>,
    ) {
        match switch {
            Switch::Release { gripper, grasp } => {
                // The gripper opens and backs off to the grasp's pre-grasp pose; the chair and
                // the other arm stay where they are.
                if let Some(robot) = self.release_sample(from, gripper, grasp, to, counters) {
                    out.push(Sample {
                        object: from.object.clone(),
                        robot,
                    });
                    counters.samples_drawn += 1;
                }
            }
            Switch::Grasp { gripper, grasp } => {
                self.sample_grasp(from, gripper, grasp, to, max, counters, out);
            }
        }
    }

    fn reachable(
        &mut self,
        from: &WorldState,
        to: &WorldState,
        counters: &mut Counters,
    ) -> Option<PlanStep> {
        let theta = from.object[0];
        if (to.object[0] - theta).abs() > ANGLE_EPS {
            return None;
        }
        match from.stance.switch_to(&to.stance)? {
            Switch::Release { gripper, grasp } => {
                let path = self.release_path(from, gripper, grasp, to, counters)?;
                Some(self.make_step(
                    StepKind::Release,
                    Some(gripper),
                    Some(grasp),
                    theta,
                    theta,
                    path,
                ))
            }
            Switch::Grasp { gripper, grasp } => {
                let eager = !self.opts.lazy_paths;
                let path = self.grasp_path(from, gripper, grasp, to, eager, counters)?;
                Some(self.make_step(
                    StepKind::Grasp,
                    Some(gripper),
                    Some(grasp),
                    theta,
                    theta,
                    path,
                ))
            }
        }
    }

    fn realize_move(
        &mut self,
        from: &WorldState,
        target_object: &[f64],
        tag: u32,
        _rng: &mut ChaCha8Rng,
        counters: &mut Counters,
    ) -> Option<(WorldState, PlanStep)> {
        if tag != TAG_MOVE_CHAIR || !self.closed_chain_stance(&from.stance) {
            return None;
        }
        let target = *target_object.first()?;
        let path = self.closed_chain(from, target, counters)?;
        let last = path.last()?;
        let state = WorldState {
            stance: from.stance,
            object: vec![target],
            robot: last[..ROBOT_DOF].to_vec(),
        };
        let step = self.make_step(
            StepKind::MoveObject,
            None,
            None,
            from.object[0],
            target,
            path,
        );
        Some((state, step))
    }

    fn set_deadline(&mut self, deadline: Option<std::time::Instant>) {
        self.deadline = deadline;
    }

    fn prepare(&mut self, state: &WorldState, checks: &[Candidate], counters: &mut Counters) {
        if self.opts.threads > 1 {
            self.presample(state, checks, counters);
        }
    }

    fn finalize_step(
        &mut self,
        from: &WorldState,
        to: &WorldState,
        step: &mut PlanStep,
        counters: &mut Counters,
    ) -> bool {
        if step.kind == StepKind::MoveObject {
            // the executed rows: the grid rows with rows inserted, every motion certified
            return match self.dense_chain_path(from, &step.path, counters) {
                Some(rows) => {
                    step.path = rows;
                    true
                }
                None => false,
            };
        }
        if !self.opts.lazy_paths {
            return true;
        }
        if step.kind != StepKind::Grasp {
            return true;
        }
        let (Some(arm), Some(g)) = (step.gripper, step.grasp_id) else {
            return false;
        };
        match self.grasp_path(from, arm, g, to, true, counters) {
            Some(path) => {
                step.path = path;
                true
            }
            None => false,
        }
    }

    fn heuristic(&self, key: &StateKey) -> u32 {
        let theta = key.object as i64 as f64 * ANGLE_EPS;
        let releases = if self.opts.release_at_goal {
            key.stance.holding_count() as u32
        } else {
            0
        };
        if (theta - self.goal).abs() < ANGLE_EPS * 2.0 {
            return releases;
        }
        // Grasps and releases to reach a stance that can end a chair move at the goal, the
        // move, then (if required) both releases.
        let final_releases = if self.opts.release_at_goal { 2 } else { 0 };
        match self.goal_cost(&key.stance) {
            Some(c) => c + 1 + final_releases,
            None => UNREACHABLE_H,
        }
    }

    fn explain_failure(&self) -> Option<String> {
        // reasons that read the same are counted together
        let mut counts: HashMap<String, u64> = HashMap::new();
        for (why, n) in &self.log.reasons {
            *counts.entry(self.describe(why)).or_default() += n;
        }
        let mut reasons: Vec<_> = counts.iter().collect();
        reasons.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        let top: Vec<String> = reasons
            .iter()
            .take(4)
            .map(|(r, n)| format!("{r} (x{n})"))
            .collect();
        let best = self.log.best.as_ref().map(|(_, reached, why)| {
            format!(
                "no closed-chain move took the chair closer to the goal {:.3} rad than {:.3} rad: {}",
                self.goal,
                reached,
                self.describe(why)
            )
        });
        match (best, top.is_empty()) {
            (None, true) => Some("no stance that can move the chair was reachable".into()),
            (None, false) => Some(format!("most frequent failures: {}", top.join("; "))),
            (Some(b), true) => Some(b),
            (Some(b), false) => Some(format!("{b}; most frequent failures: {}", top.join("; "))),
        }
    }
}
