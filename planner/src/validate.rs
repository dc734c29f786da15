//! Independent replay of a chair [`Plan`] through `model`: it rebuilds its own kinematics and
//! collision world from the setup and checks every step, without the planner's caches or
//! search state.
//!
//! Checked, for every row of every step: row width and finite values; robot joint limits and
//! the chair's joint range; for every gripper holding a grasp, the IK residual (tool frame
//! against the grasp pose at the row's chair angle; for a half-turn-symmetric grasp, against
//! the form the gripper took it in, which it keeps while it holds it); continuity between rows
//! and steps; the chair angle changing only in `move_object` steps, and then only while the
//! two grippers hold two links joined by a moving joint; grasps taken by free grippers and
//! released by holding ones; and the motion guarantee between rows: every segment between two
//! rows is subdivided so that no point of any robot or chair link moves more than
//! `motion_step` between two checked states, and every checked state must keep a clearance of at
//! least `motion_step` (then no state in between can touch: at any instant each point is within
//! half a step of one of the two checked states). A gripper may touch the link it holds, and the
//! link of a grasp it is approaching or leaving while its tool frame is within the approach
//! distance of that grasp; a free gripper that starts within that distance of a grasp is
//! leaving it (a stop on an approach, a gripper just opened). A plan whose start is in contact
//! (a chair knocked into an arm) may leave it by a first `move_arm` step: the pairs the
//! validator itself finds in contact, or closer than the motion step, at the start, and the
//! moving arm's links against the chair links among them, may touch along that step, and must
//! keep the clearance at its last row. Finally the chair must end at the goal.
//!
//! The validator's pair set is its own: every pair of parts that the geometry allows to
//! touch, that is every pair except links joined by a joint or by fixed joints alone (and the
//! chair against the floor, which it stands on). It does not read the planner's
//! allowed-collision matrix, its motion checker or its allowances beyond the grasp contact.

use model::arms::Arm;
use model::collision::{Allowances, CollisionWorld, Part};
use model::LinkId;
use nalgebra::Isometry3;
use serde::Serialize;

use crate::chair::{ChairGrasp, ChairSetup, ARMS};
use crate::plan::{Plan, StepKind};

/// Tolerances of the validator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidationConfig {
    /// Largest motion bound between two checked states, and the clearance each must keep (m).
    /// Finer than the planner's step (`MotionCheck::max_step`), and no more than the margin
    /// the planner keeps, so that a plan that keeps the planner's guarantee passes.
    pub motion_step: f64,
    /// Largest position residual of a held grasp (m).
    pub position_tolerance: f64,
    /// Largest orientation residual of a held grasp (rad).
    pub orientation_tolerance: f64,
    /// Distance from a grasp pose within which the gripper may touch the grasp's link while
    /// approaching or leaving it (m).
    pub approach_zone: f64,
    /// Tolerance on the final chair angle (rad).
    pub goal_tolerance: f64,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        ValidationConfig {
            motion_step: 0.0025,
            position_tolerance: 1e-3,
            orientation_tolerance: 1e-2,
            approach_zone: 0.1,
            goal_tolerance: 1e-6,
        }
    }
}

/// What the validator found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Whether every check passed.
    pub valid: bool,
    /// Every problem found (at most 50 are kept).
    pub errors: Vec<String>,
    /// Rows checked.
    pub rows: usize,
    /// Collision queries made.
    pub collision_checks: usize,
    /// Pairs of collision shapes the validator checks in every state.
    pub pairs_checked: usize,
    /// The motion bound between two checked states (mm).
    pub motion_bound_mm: f64,
    /// Smallest clearance seen between two checked parts (m, capped at `motion_step`).
    pub min_clearance: f64,
    /// Largest held-grasp position residual seen (m).
    pub max_position_residual: f64,
    /// Largest held-grasp orientation residual seen (rad).
    pub max_orientation_residual: f64,
    /// The pairs in contact or closer than the motion step at the plan's start that its first
    /// step, a `move_arm` step, was allowed to touch until its last row (an escape from a start
    /// in contact), named.
    pub escape_pairs: Vec<String>,
}

impl ValidationReport {
    fn error(&mut self, e: String) {
        if self.errors.len() < 50 {
            self.errors.push(e);
        }
    }
}

/// Why the validator could not start.
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
    /// The model could not be queried.
    #[error("model: {0}")]
    Model(#[from] model::ModelError),
    /// The plan names a joint the robot or the chair does not have.
    #[error("plan names joint `{0}`, which the model does not have")]
    UnknownJoint(String),
    /// The plan names a gripper that is not one of the setup's arms.
    #[error("plan names gripper `{gripper}`; the arms are {known}")]
    UnknownGripper {
        /// The name in the plan.
        gripper: String,
        /// The setup's arm names.
        known: String,
    },
}

struct Replay<'a> {
    setup: &'a ChairSetup,
    cfg: ValidationConfig,
    world: CollisionWorld,
    /// The arms as the scene describes them (chains, hands), gripper order.
    arms: &'a [Arm],
    /// Per arm: its chain base's pose in the robot's root frame.
    base_poses: Vec<Isometry3<f64>>,
    /// Per arm and plan robot column: whether the column is one of that arm's joints.
    arm_columns: Vec<Vec<bool>>,
    robot_map: Vec<usize>,
    q_full: Vec<f64>,
    moving_pairs: Vec<(LinkId, LinkId)>,
    /// Per plan column: metres of travel of any point per unit change.
    weights: Vec<f64>,
}

impl Replay<'_> {
    fn grasp(&self, name: &str) -> Option<(LinkId, &ChairGrasp)> {
        let g = self.setup.grasps.iter().find(|g| g.name == name)?;
        Some((self.setup.chair.link_id(&g.link).ok()?, g))
    }

    /// Tool frame (torso frame) against grasp target (torso frame): position and orientation
    /// residuals, and which form of the grasp (`ChairGrasp::poses`) they are against: `form`,
    /// or with `None` the form of the smallest orientation residual.
    fn residual(
        &self,
        arm: usize,
        grasp: &str,
        theta: f64,
        robot_row: &[f64],
        form: Option<usize>,
    ) -> Option<(f64, f64, usize)> {
        let (link, g) = self.grasp(grasp)?;
        let link_pose = self.setup.chair.link_pose(&[theta], link).ok()?;
        let chain = self.arms[arm].chain();
        let mut q = vec![0.0; chain.dof()];
        let full = self.full(robot_row);
        chain.extract(&full, &mut q);
        let tool = chain.fk(&q);
        g.poses()
            .enumerate()
            .filter(|(k, _)| form.is_none_or(|f| f == *k))
            .map(|(k, pose)| {
                let target =
                    self.base_poses[arm].inverse() * self.setup.chair_pose * link_pose * pose;
                (
                    (tool.translation.vector - target.translation.vector).norm(),
                    tool.rotation.angle_to(&target.rotation),
                    k,
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The grasp whose pose arm `arm`'s tool frame is within the approach zone of, at the
    /// orientation nearest its own, if any.
    fn approached_at_start(&self, arm: usize, theta: f64, robot_row: &[f64]) -> Option<String> {
        self.setup
            .grasps
            .iter()
            .filter_map(|g| {
                let (pos, rot, _) = self.residual(arm, &g.name, theta, robot_row, None)?;
                (pos < self.cfg.approach_zone).then_some((g, rot))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(g, _)| g.name.clone())
    }

    /// The robot links whose pose gripper `arm`'s joints change, at the full configuration
    /// `full` (the validator's own reading of the robot model).
    fn links_of_arm(&self, arm: usize, full: &[f64]) -> Vec<LinkId> {
        let robot = &self.setup.robot;
        let n = robot.links().len();
        let Some(a) = self.arms.get(arm) else {
            return Vec::new();
        };
        let mut moved = full.to_vec();
        for &v in a.joint_variables() {
            if let Some(x) = moved.get_mut(v) {
                *x += 0.5;
            }
        }
        let (mut p, mut q) = (
            vec![Isometry3::identity(); n],
            vec![Isometry3::identity(); n],
        );
        robot.link_poses_into(full, &mut p);
        robot.link_poses_into(&moved, &mut q);
        (0..n)
            .filter(|&i| {
                (p[i].translation.vector - q[i].translation.vector).norm() > 1e-9
                    || p[i].rotation.angle_to(&q[i].rotation) > 1e-9
            })
            .map(LinkId)
            .collect()
    }

    fn full(&self, robot_row: &[f64]) -> Vec<f64> {
        let mut q = self.q_full.clone();
        for (k, &i) in self.robot_map.iter().enumerate() {
            q[i] = robot_row[k];
        }
        q
    }

    /// [`Self::full`] with each gripper's fingers where the robot has them while `holding`:
    /// closed on a held grasp (its opening, from the grasp file), open on a free gripper (the
    /// scene's largest opening), for the collision checks. The plan's rows carry no finger
    /// values, so this is read from what the replay holds, not from the planner.
    fn with_fingers(&self, robot_row: &[f64], holding: &[Option<String>; ARMS]) -> Vec<f64> {
        let mut q = self.full(robot_row);
        for (arm, held) in self.arms.iter().zip(holding) {
            let held_opening = held
                .as_deref()
                .and_then(|g| self.grasp(g))
                .and_then(|(_, g)| g.opening);
            let opening = held_opening.unwrap_or(arm.spec().max_opening);
            if let Some(x) = q.get_mut(arm.gripper_variable()) {
                *x = arm.gripper_value(opening);
            }
        }
        q
    }
}

/// Replay `plan` (from `start_holding`, the grasp names held at the start per gripper) and
/// check it reaches chair angle `goal`.
pub fn validate_chair_plan(
    plan: &Plan,
    setup: &ChairSetup,
    start_holding: [Option<String>; ARMS],
    goal: f64,
    cfg: &ValidationConfig,
) -> Result<ValidationReport, ValidationError> {
    let robot = &setup.robot;
    let q_full = setup.base_configuration();
    let arms = &setup.arms[..];
    let base_poses = arms
        .iter()
        .map(|a| robot.link_pose(&q_full, a.base()))
        .collect::<Result<Vec<_>, _>>()?;
    let mut robot_map = Vec::new();
    for n in &plan.robot_joints {
        robot_map.push(
            robot
                .variable_index(n)
                .map_err(|_| ValidationError::UnknownJoint(n.clone()))?,
        );
    }
    if plan.object_joints.len() != 1 || setup.chair.variable_index(&plan.object_joints[0]).is_err()
    {
        return Err(ValidationError::UnknownJoint(plan.object_joints.join(",")));
    }
    for g in &plan.grippers {
        if !arms.iter().any(|a| a.name() == g) {
            return Err(ValidationError::UnknownGripper {
                gripper: g.clone(),
                known: arms.iter().map(|a| a.name()).collect::<Vec<_>>().join(", "),
            });
        }
    }
    let arm_columns = arms
        .iter()
        .map(|a| {
            robot_map
                .iter()
                .map(|v| a.joint_variables().contains(v))
                .collect()
        })
        .collect();
    let world = validator_world(setup)?;
    let chair = &setup.chair;
    let moving_pairs = chair.moving_link_pairs();
    let robot_bound = model::motion::MotionBound::new(robot);
    let chair_bound = model::motion::MotionBound::new(chair);
    let mut weights: Vec<f64> = robot_map
        .iter()
        .map(|&i| robot_bound.per_variable()[i])
        .collect();
    weights.push(chair_bound.per_variable()[0]);
    let r = Replay {
        setup,
        cfg: *cfg,
        world,
        arms,
        base_poses,
        arm_columns,
        robot_map,
        q_full,
        moving_pairs,
        weights,
    };
    Ok(r.run(plan, start_holding, goal))
}

/// The validator's own collision world: the robot, the chair and the floor, with every pair
/// checked except links that cannot move relative to each other (joined by a joint, which
/// `CollisionWorld::new` excludes, or by fixed joints alone) and the chair against the floor.
fn validator_world(setup: &ChairSetup) -> Result<CollisionWorld, model::ModelError> {
    let mut world = CollisionWorld::new(
        setup.robot.clone(),
        setup.robot_base,
        Some((setup.chair.clone(), setup.robot_base * setup.chair_pose)),
        true,
    )?;
    let mut rigid: Vec<(Part, Part)> = Vec::new();
    for (model, part) in [
        (&setup.robot, Part::Robot as fn(LinkId) -> Part),
        (&setup.chair, Part::Object as fn(LinkId) -> Part),
    ] {
        let n = model.links().len();
        for a in 0..n {
            for b in a + 1..n {
                if model.rigid_root(LinkId(a)) == model.rigid_root(LinkId(b)) {
                    rigid.push((part(LinkId(a)), part(LinkId(b))));
                }
            }
        }
    }
    for k in 0..setup.chair.links().len() {
        rigid.push((Part::Object(LinkId(k)), Part::Floor));
    }
    world.allow_all(&rigid, model::collision::AllowReason::User);
    Ok(world)
}

impl Replay<'_> {
    fn run(
        &self,
        plan: &Plan,
        start_holding: [Option<String>; ARMS],
        goal: f64,
    ) -> ValidationReport {
        let mut rep = ValidationReport {
            min_clearance: self.cfg.motion_step,
            ..ValidationReport::default()
        };
        let nr = plan.robot_joints.len();
        let width = nr + plan.object_joints.len();
        let limits = self.setup.chair.variables()[0].limits;
        let mut holding = start_holding;
        // the form of each held grasp, fixed at the first row that holds it
        let mut form: [Option<usize>; ARMS] = [None, None];
        let mut last_released: [Option<String>; ARMS] = [None, None];
        let mut prev_row: Option<Vec<f64>> = {
            let mut r = plan.start_robot.clone();
            r.extend_from_slice(&plan.start_object);
            (r.len() == width).then_some(r)
        };
        // a free gripper that starts on a grasp's approach (stopped there, or just let go) is
        // taken as having just released it: the grasp whose orientation its tool frame is
        // nearest among those within the approach zone
        if let Some(start) = &prev_row {
            for (a, released) in last_released.iter_mut().enumerate() {
                if holding[a].is_none() {
                    *released = self.approached_at_start(a, start[nr], &start[..nr]);
                }
            }
        }
        // a plan whose start is in contact may leave it by a first `move_arm` step: the pairs
        // in contact or within the motion step at the start (other than a held link's) may
        // touch along it, and must keep the clearance at its last row; the approach zone is
        // not applied here, as a hand it lets touch at the start may leave the zone before it
        // leaves the contact
        let escape: Vec<(Part, Part)> = match (&prev_row, plan.steps.first()) {
            (Some(start), Some(first)) if first.kind == StepKind::MoveArm => {
                let allow = self.allowances_at(start, nr, &holding, None, None, &[None, None]);
                let full = self.with_fingers(&start[..nr], &holding);
                let mut pairs: Vec<(Part, Part)> = self
                    .world
                    .pairs_within(&full, &[start[nr]], &allow, self.cfg.motion_step)
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(a, b, _)| (a, b))
                    .collect();
                // the moving arm's links against each chair link it starts near
                if let Some(arm) = first.gripper {
                    let links = self.links_of_arm(arm, &full);
                    let touched: Vec<Part> = pairs
                        .iter()
                        .filter(|(a, b)| {
                            [a, b]
                                .iter()
                                .any(|p| matches!(p, Part::Robot(l) if links.contains(l)))
                        })
                        .flat_map(|&(a, b)| [a, b])
                        .filter(|p| matches!(p, Part::Object(_)))
                        .collect();
                    for c in touched {
                        for &l in &links {
                            if !pairs.contains(&(Part::Robot(l), c)) {
                                pairs.push((Part::Robot(l), c));
                            }
                        }
                    }
                }
                pairs
            }
            _ => Vec::new(),
        };
        rep.escape_pairs = escape
            .iter()
            .map(|&(a, b)| format!("{} / {}", self.world.part_name(a), self.world.part_name(b)))
            .collect();
        let mut scratch = self.world.scratch();
        for (si, step) in plan.steps.iter().enumerate() {
            let arm = step.gripper;
            if step.path.is_empty() {
                rep.error(format!("step {si}: empty path"));
                continue;
            }
            // stance preconditions
            match step.kind {
                StepKind::Grasp => {
                    if let Some(a) = arm {
                        if holding[a].is_some() {
                            rep.error(format!("step {si}: gripper {a} grasps while holding"));
                        }
                    }
                }
                StepKind::Release => {
                    if let Some(a) = arm {
                        if holding[a].as_deref() != step.grasp.as_deref() {
                            rep.error(format!(
                                "step {si}: gripper {a} releases a grasp it does not hold"
                            ));
                        }
                        // the gripper opens at the first row, then its arm backs off
                        last_released[a] = holding[a].take();
                        form[a] = None;
                    }
                }
                StepKind::MoveObject => {
                    let links: Vec<Option<LinkId>> = holding
                        .iter()
                        .map(|h| {
                            h.as_deref()
                                .and_then(|n| self.grasp(n))
                                .map(|(l, _)| self.setup.chair.rigid_root(l))
                        })
                        .collect();
                    let ok = match (links[0], links[1]) {
                        (Some(a), Some(b)) => {
                            a != b && self.moving_pairs.contains(&(a.min(b), a.max(b)))
                        }
                        _ => false,
                    };
                    if !ok {
                        rep.error(format!(
                            "step {si}: the chair moves but the grippers do not hold two links joined by a joint"
                        ));
                    }
                }
                StepKind::MoveArm => {}
            }
            for (ri, row) in step.path.iter().enumerate() {
                rep.rows += 1;
                if row.len() != width || row.iter().any(|v| !v.is_finite()) {
                    rep.error(format!(
                        "step {si} row {ri}: bad row (width {} , expected {width})",
                        row.len()
                    ));
                    continue;
                }
                let theta = row[nr];
                if !limits.contains(theta, 1e-9) {
                    rep.error(format!(
                        "step {si} row {ri}: chair angle {theta} outside its range"
                    ));
                }
                let full = self.full(&row[..nr]);
                if let Err(e) = self.setup.robot.check_configuration(&full) {
                    rep.error(format!("step {si} row {ri}: {e}"));
                }
                // held grasps
                for (a, held) in holding.iter().enumerate() {
                    if let Some(g) = held {
                        match self.residual(a, g, theta, &row[..nr], form[a]) {
                            Some((p, o, f)) => {
                                form[a] = Some(f);
                                rep.max_position_residual = rep.max_position_residual.max(p);
                                rep.max_orientation_residual = rep.max_orientation_residual.max(o);
                                if p > self.cfg.position_tolerance
                                    || o > self.cfg.orientation_tolerance
                                {
                                    rep.error(format!(
                                        "step {si} row {ri}: gripper {a} slips off grasp {g} ({p:.2e} m, {o:.2e} rad)"
                                    ));
                                }
                            }
                            None => rep.error(format!("step {si}: unknown grasp {g}")),
                        }
                    }
                }
                if let Some(prev) = &prev_row {
                    if prev.len() == width {
                        if (prev[nr] - theta).abs() > 1e-9 && step.kind != StepKind::MoveObject {
                            rep.error(format!(
                                "step {si} row {ri}: the chair moves in a {:?} step",
                                step.kind
                            ));
                        }
                        if let Some(a) = arm {
                            let moved = (0..nr).any(|k| {
                                !self.arm_columns[a][k] && (prev[k] - row[k]).abs() > 1e-9
                            });
                            if moved && ri > 0 {
                                rep.error(format!(
                                    "step {si} row {ri}: an arm other than the {:?} step's moves",
                                    step.kind
                                ));
                            }
                        }
                        if ri == 0 {
                            let gap = prev
                                .iter()
                                .zip(row)
                                .map(|(a, b)| (a - b).abs())
                                .fold(0.0, f64::max);
                            if gap > 1e-9 {
                                rep.error(format!("step {si}: starts {gap:.2e} away from where the previous step ended"));
                            }
                        }
                        let allowed: &[(Part, Part)] = if si == 0 { &escape } else { &[] };
                        self.check_segment(
                            &mut rep,
                            &mut scratch,
                            (si, ri, ri + 1 == step.path.len()),
                            prev,
                            row,
                            nr,
                            &holding,
                            step.grasp.as_deref(),
                            arm,
                            &last_released,
                            allowed,
                        );
                    }
                }
                prev_row = Some(row.clone());
            }
            // grasp held at the end of a grasp step
            if step.kind == StepKind::Grasp {
                if let (Some(a), Some(g)) = (arm, &step.grasp) {
                    if let Some(row) = step.path.last() {
                        if row.len() == width {
                            match self.residual(a, g, row[nr], &row[..nr], None) {
                                Some((p, o, f))
                                    if p <= self.cfg.position_tolerance
                                        && o <= self.cfg.orientation_tolerance =>
                                {
                                    form[a] = Some(f);
                                }
                                Some((p, o, _)) => rep.error(format!(
                                    "step {si}: grasp {g} not reached ({p:.2e} m, {o:.2e} rad)"
                                )),
                                None => rep.error(format!("step {si}: unknown grasp {g}")),
                            }
                        }
                    }
                    holding[a] = Some(g.clone());
                }
            }
        }
        match &prev_row {
            Some(r) if r.len() == width => {
                if (r[nr] - goal).abs() > self.cfg.goal_tolerance {
                    rep.error(format!(
                        "the plan ends at chair angle {} instead of {goal}",
                        r[nr]
                    ));
                }
            }
            _ => rep.error("the plan has no final state".into()),
        }
        rep.pairs_checked = self.world.checked_pair_count();
        rep.motion_bound_mm = self.cfg.motion_step * 1e3;
        rep.valid = rep.errors.is_empty();
        rep
    }

    /// What may touch in state `p` (robot values `p[..nr]`, chair angle `p[nr]`): each holding
    /// gripper the link it holds, and a gripper the link of the grasp its step approaches, or
    /// of the grasp it last released, while its tool frame is within the approach zone of it.
    fn allowances_at(
        &self,
        p: &[f64],
        nr: usize,
        holding: &[Option<String>; ARMS],
        step_grasp: Option<&str>,
        step_arm: Option<usize>,
        last_released: &[Option<String>; ARMS],
    ) -> Allowances {
        let theta = p[nr];
        let mut allow = Allowances::none();
        for (arm, held) in holding.iter().enumerate() {
            if let Some((l, _)) = held.as_deref().and_then(|g| self.grasp(g)) {
                self.arms[arm].allow_hand_contact(l, &mut allow);
            }
        }
        for (arm, released) in last_released.iter().enumerate() {
            let approached = if step_arm == Some(arm) {
                step_grasp
            } else {
                None
            };
            for g in [approached, released.as_deref()].into_iter().flatten() {
                if let (Some((l, _)), Some((pos, _, _))) =
                    (self.grasp(g), self.residual(arm, g, theta, &p[..nr], None))
                {
                    if pos < self.cfg.approach_zone {
                        self.arms[arm].allow_hand_contact(l, &mut allow);
                    }
                }
            }
        }
        allow
    }

    /// Checks the segment from row `a` to row `b`, row `ri` of step `si` (`last`: the step's
    /// last row); `escape` pairs may also touch, except at the end of a step's last row.
    #[allow(clippy::too_many_arguments)]
    fn check_segment(
        &self,
        rep: &mut ValidationReport,
        scratch: &mut model::collision::CollisionScratch,
        (si, ri, last): (usize, usize, bool),
        a: &[f64],
        b: &[f64],
        nr: usize,
        holding: &[Option<String>; ARMS],
        step_grasp: Option<&str>,
        step_arm: Option<usize>,
        last_released: &[Option<String>; ARMS],
        escape: &[(Part, Part)],
    ) {
        let d: f64 = self
            .weights
            .iter()
            .zip(a.iter().zip(b))
            .map(|(w, (x, y))| w * (x - y).abs())
            .sum();
        let n = ((d / self.cfg.motion_step).ceil() as usize).max(1);
        let mut p = vec![0.0; a.len()];
        // the first row of the plan is checked too (later rows are each the end of a segment)
        let first = usize::from(!(si == 0 && ri == 0));
        for k in first..=n {
            let t = k as f64 / n as f64;
            for i in 0..a.len() {
                p[i] = a[i] + (b[i] - a[i]) * t;
            }
            let theta = p[nr];
            let mut allow =
                self.allowances_at(&p, nr, holding, step_grasp, step_arm, last_released);
            if !(last && k == n) {
                for &(x, y) in escape {
                    allow.allow(x, y);
                }
            }
            let full = self.with_fingers(&p[..nr], holding);
            rep.collision_checks += 1;
            match self
                .world
                .clearance(scratch, &full, &[theta], &allow, None, self.cfg.motion_step)
            {
                Ok(c) if c.distance >= self.cfg.motion_step => {}
                Ok(c) => {
                    rep.min_clearance = rep.min_clearance.min(c.distance);
                    let (x, y) = c.pair.unwrap_or((Part::Floor, Part::Floor));
                    let what = if c.touching() {
                        "collision".to_string()
                    } else {
                        format!(
                            "clearance {:.1} mm below the motion step {:.1} mm",
                            c.distance * 1e3,
                            self.cfg.motion_step * 1e3
                        )
                    };
                    rep.error(format!(
                        "step {si} before row {ri}: {what}: {} with {} at t={t:.3}",
                        self.world.part_name(x),
                        self.world.part_name(y)
                    ));
                    return;
                }
                Err(e) => {
                    rep.error(format!("step {si}: collision query failed: {e}"));
                    return;
                }
            }
        }
    }
}
