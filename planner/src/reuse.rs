//! Retrieve and repair across requests: the planner process keeps the last plans it answered
//! and answers a replan from one of them when its start lies on it (the experience databases
//! of OMPL's Lightning and Thunder, for the multi-step chair plans of this crate).
//!
//! Where it sits: [`crate::node::Planner`] keeps a [`PlanMemory`]. Every plan a search found
//! is remembered with what it was certified against: the goal (snapped), the generation of the
//! domain's collision world (it changes when the chair's estimated base pose moves beyond the
//! node's tolerance and the domain's chair is moved; the memory is cleared then too) and the
//! stance before each of its steps. A new request first looks for a *join*: a state of a
//! remembered plan
//!
//! * at the start of a step, or, in a grasp step, where its approach begins (the pre-grasp
//!   row), whose stance is the request's stance,
//! * whose chair angle is within [`crate::node::NodeSettings::reuse_angle_tolerance_rad`] of
//!   the request's,
//! * whose holding arms are where the request's holding arms are, within
//!   [`crate::node::NodeSettings::reuse_hold_tolerance_rad`] (joint space, per arm),
//!
//! and connects the request's start to it: each arm that differs moves along a straight joint
//! segment certified by the domain's own motion check (`arm_segment_free`, conservative
//! advancement at the planner's margin), at the joined state's chair angle, every end state
//! checked in full. An arm that is about to grasp gets its connection prepended to the joined
//! grasp step (a grasp step goes from where the arm is to the grasp); the others get a
//! `move_arm` step each. The answer is the connection and the rest of the remembered plan.
//! A start from which no join connects is searched for as before.
//!
//! Why the remembered suffix still holds: each of its steps was certified by the same domain
//! against the same collision world (same generation: the robot, the chair at the same base
//! pose, the floor), with the same motion check and the same goal; the join state is one of
//! its certified states, reached exactly (the connection ends on that row). The one thing that
//! differs is the chair angle the request reports, by at most the angle tolerance; the
//! answered plan states the joined angle as its start (see the tolerance's justification in
//! `docs/PLANNER.md`).

use std::collections::VecDeque;

use crate::chair::{ChairDomain, ARMS, ARM_DOF, ROBOT_DOF};
use crate::domain::{Counters, Domain};
use crate::motion::densify_into;
use crate::plan::{Plan, PlanStep, StepKind};
use crate::stance::{Attachment, GraspId, Stance};
use crate::state::WorldState;

/// Joins tried (cheapest connection first) before a request is searched for instead.
const MAX_JOIN_TRIES: usize = 4;

/// A plan the planner answered, with what it was certified against.
#[derive(Debug, Clone)]
struct StoredPlan {
    /// The goal angle (as the domain snapped it).
    goal: f64,
    /// The generation of the domain's collision world.
    world: u64,
    /// The stance before each step.
    stances: Vec<Stance>,
    plan: Plan,
}

/// Where a request joins a remembered plan, and how it got there.
#[derive(Debug, Clone, PartialEq)]
pub struct Retrieved {
    /// The answer: the connection, then the remembered plan from the join on.
    pub plan: Plan,
    /// The remembered plan's step joined (its index in that plan).
    pub joined_step: usize,
    /// The row of that step joined (0: its start; more: where a grasp's approach begins).
    pub joined_row: usize,
    /// Steps of the answer taken from the remembered plan (the joined step counted, whole or
    /// from its row).
    pub steps_reused: usize,
    /// `move_arm` steps added to reach the join.
    pub connection_steps: usize,
}

/// A candidate join: (connection length, plan index, step, row).
type Join = (f64, usize, usize, usize);

/// The last plans the planner answered (newest last), bounded.
#[derive(Debug, Clone, Default)]
pub struct PlanMemory {
    plans: VecDeque<StoredPlan>,
    capacity: usize,
}

fn arm(q: &[f64], a: usize) -> &[f64] {
    &q[a * ARM_DOF..(a + 1) * ARM_DOF]
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The settings a retrieval reads (from [`crate::node::NodeSettings`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoinTolerances {
    /// Largest |request - remembered| chair angle of a join (rad).
    pub angle_rad: f64,
    /// Largest joint-space distance (Euclidean, per arm) of a holding arm from the join (rad).
    pub hold_rad: f64,
}

impl PlanMemory {
    /// A memory of at most `capacity` plans (0 remembers nothing).
    pub fn new(capacity: usize) -> PlanMemory {
        PlanMemory {
            plans: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Plans remembered.
    pub fn len(&self) -> usize {
        self.plans.len()
    }

    /// Whether no plan is remembered.
    pub fn is_empty(&self) -> bool {
        self.plans.is_empty()
    }

    /// Forgets every plan (the collision world they were certified against changed).
    pub fn clear(&mut self) {
        self.plans.clear();
    }

    /// Remembers `plan`, found from a start in stance `start` for `goal` in the collision world
    /// of generation `world`; the oldest plan goes when the memory is full. A plan whose steps
    /// do not say which gripper takes or leaves which grasp is not remembered.
    pub fn remember(&mut self, goal: f64, world: u64, start: Stance, plan: Plan) {
        if self.capacity == 0 {
            return;
        }
        let mut stances = Vec::with_capacity(plan.steps.len());
        let mut s = start;
        for step in &plan.steps {
            stances.push(s);
            let next = match (step.kind, step.gripper, step.grasp_id) {
                (StepKind::Grasp, Some(g), Some(id)) => s.with(g, Attachment::Holding(id)),
                (StepKind::Release, Some(g), Some(_)) => s.with(g, Attachment::Free),
                (StepKind::MoveArm | StepKind::MoveObject, _, _) => Ok(s),
                _ => return,
            };
            let Ok(next) = next else { return };
            s = next;
        }
        if self.plans.len() == self.capacity {
            self.plans.pop_front();
        }
        self.plans.push_back(StoredPlan {
            goal,
            world,
            stances,
            plan,
        });
    }

    /// A plan from `start` to `goal` made of a certified connection and the rest of a
    /// remembered plan for the same goal and world, or `None` (search instead). The domain's
    /// goal must be `goal` and its deadline set; `start` must have passed the domain's request
    /// checks.
    pub fn retrieve(
        &self,
        domain: &mut ChairDomain,
        start: &WorldState,
        goal: f64,
        world: u64,
        tol: JoinTolerances,
        counters: &mut Counters,
    ) -> Option<Retrieved> {
        // a start at the goal needs no plan of its own (the search answers it at once)
        if start.robot.len() != ROBOT_DOF || start.object.len() != 1 || domain.is_goal(start) {
            return None;
        }
        let theta = start.object[0];
        let mut joins: Vec<Join> = Vec::new();
        for (pi, sp) in self.plans.iter().enumerate() {
            if sp.world != world || sp.goal != goal {
                continue;
            }
            for (k, step) in sp.plan.steps.iter().enumerate() {
                if sp.stances[k] != start.stance {
                    continue;
                }
                for j in join_rows(step) {
                    let row = &step.path[j];
                    if row.len() != ROBOT_DOF + 1 || (row[ROBOT_DOF] - theta).abs() > tol.angle_rad
                    {
                        continue;
                    }
                    let holding_in_place = start
                        .stance
                        .held()
                        .all(|(a, _)| distance(arm(&start.robot, a), arm(row, a)) <= tol.hold_rad);
                    if holding_in_place {
                        joins.push((distance(&start.robot, &row[..ROBOT_DOF]), pi, k, j));
                    }
                }
            }
        }
        // cheapest connection first; among equals the later join (less left to run)
        joins.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.2.cmp(&a.2)).then(b.1.cmp(&a.1)));
        for &(_, pi, k, j) in joins.iter().take(MAX_JOIN_TRIES) {
            if let Some(r) = connect(domain, start, &self.plans[pi].plan, k, j, counters) {
                return Some(r);
            }
        }
        None
    }
}

/// The rows of a step a request in the step's starting stance may join: the start of every
/// step; in a grasp step also every row up to where its approach begins (the transfer, a
/// free-arm motion in the starting stance; the approach itself may touch the grasp's link and
/// is joined only at its start); in a chair move every row but its last (the chair move goes
/// on from there in the same stance). A release opens the gripper at its first row, so it is
/// joined there only.
fn join_rows(step: &PlanStep) -> std::ops::Range<usize> {
    let n = step.path.len();
    let end = match step.kind {
        StepKind::Grasp => step.approach_row().map_or(1, |j| j + 1),
        StepKind::MoveObject => n.saturating_sub(1).max(1),
        StepKind::Release | StepKind::MoveArm => 1,
    };
    0..end.min(n)
}

/// Rows of arm `a` moving in a straight line from `from` (a whole row, excluded) to `to`'s
/// values for that arm (the last row is exactly `to`'s arm values).
fn segment_rows(from: &[f64], a: usize, to: &[f64], resolution: f64) -> Vec<Vec<f64>> {
    let mut arm_rows = Vec::new();
    densify_into(arm(from, a), arm(to, a), resolution, &mut arm_rows);
    if let Some(last) = arm_rows.last_mut() {
        last.copy_from_slice(arm(to, a));
    }
    arm_rows
        .into_iter()
        .map(|q| {
            let mut r = from.to_vec();
            r[a * ARM_DOF..(a + 1) * ARM_DOF].copy_from_slice(&q);
            r
        })
        .collect()
}

/// The rows (`cur` first, densified at the domain's resolution) of arm `a` moving in a straight
/// joint line from `cur` to `target`'s values for it, the rest of `cur` (chair angle last) held,
/// if the domain's motion check certifies that segment in `stance` (`extra`: one more
/// gripper-link contact allowed, as for a retreat); `None` when it does not.
fn certified_move(
    domain: &mut ChairDomain,
    stance: Stance,
    cur: &[f64],
    a: usize,
    target: &[f64],
    extra: Option<(usize, GraspId)>,
    counters: &mut Counters,
) -> Option<Vec<Vec<f64>>> {
    let base = WorldState {
        stance,
        object: vec![cur[ROBOT_DOF]],
        robot: cur[..ROBOT_DOF].to_vec(),
    };
    if !domain.arm_segment_free(&base, a, arm(cur, a), arm(target, a), extra, counters) {
        return None;
    }
    let resolution = domain.options().free_path.resolution;
    let mut rows = vec![cur.to_vec()];
    rows.extend(segment_rows(cur, a, target, resolution));
    Some(rows)
}

/// Connects `start` to row `j` of step `k` of `plan` (see the module docs), or `None`.
fn connect(
    domain: &mut ChairDomain,
    start: &WorldState,
    plan: &Plan,
    k: usize,
    j: usize,
    counters: &mut Counters,
) -> Option<Retrieved> {
    let step = &plan.steps[k];
    let target = step.path.get(j)?;
    let theta = target[ROBOT_DOF];
    let stance = start.stance;
    // the arm that takes the joined grasp moves inside the grasp step
    let grasping = match step.kind {
        StepKind::Grasp => step.gripper,
        _ => None,
    };
    // the connection starts at the request's joints with the chair at the joined angle
    let mut cur: Vec<f64> = start.robot.clone();
    cur.push(theta);
    if domain
        .collides(&cur[..ROBOT_DOF], theta, &stance, None, counters)
        .is_some()
    {
        return None;
    }
    let mut steps: Vec<PlanStep> = Vec::new();
    for a in (0..ARMS).filter(|&a| Some(a) != grasping) {
        if arm(&cur, a) == arm(target, a) {
            continue;
        }
        let rows = certified_move(domain, stance, &cur, a, target, None, counters)?;
        cur = rows.last()?.clone();
        if domain
            .collides(&cur[..ROBOT_DOF], theta, &stance, None, counters)
            .is_some()
        {
            return None;
        }
        steps.push(domain.make_step(StepKind::MoveArm, Some(a), None, theta, theta, rows));
    }
    let connection_steps = steps.len();
    // the joined step, from the connection on
    let mut joined = step.clone();
    joined.object_from = vec![theta];
    joined.path = match grasping {
        Some(a) if arm(&cur, a) != arm(target, a) => {
            let mut rows = certified_move(domain, stance, &cur, a, target, None, counters)
                .or_else(|| {
                    // a retreat along the approach the arm is on (a grasp that closed on
                    // nothing, a stop while approaching), allowed to touch the grasp's link as
                    // the search's own retreat is
                    let g = step.grasp_id.filter(|&g| {
                        step.approach_row() == Some(j)
                            && domain.approach_at(a, arm(&cur, a), theta) == Some(g)
                    })?;
                    certified_move(domain, stance, &cur, a, target, Some((a, g)), counters)
                })?;
            rows.extend(step.path[j + 1..].iter().cloned());
            rows
        }
        _ => {
            if cur != *target {
                // every arm has been connected, so this cannot differ: refuse rather than jump
                return None;
            }
            step.path[j..].to_vec()
        }
    };
    steps.push(joined);
    steps.extend(plan.steps[k + 1..].iter().cloned());
    Some(Retrieved {
        plan: Plan {
            robot_joints: plan.robot_joints.clone(),
            object_joints: plan.object_joints.clone(),
            grippers: plan.grippers.clone(),
            start_robot: start.robot.clone(),
            start_object: vec![theta],
            steps,
        },
        joined_step: k,
        joined_row: j,
        steps_reused: plan.steps.len() - k,
        connection_steps,
    })
}
