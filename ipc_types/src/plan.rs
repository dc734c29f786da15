//! Planning messages: [`PlanRequest`] (executor → planner) and [`Plan`] (planner → executor).

use core::fmt;

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::capacity::{
    MAX_GRIPPERS, MAX_JOINTS, MAX_PLANNED_JOINTS, MAX_PLAN_POINTS, MAX_PLAN_STEPS, PLAN_ROW_LEN,
};
use crate::check;
use crate::codes::code_enum;
use crate::error::{Field, MessageError};
use crate::message::{impl_message, used_slices, Header};
use crate::names::Topic;
use crate::robot::{GripperState, JointState};
use crate::sensing::ChairEstimate;

/// `PlanRequest::stance` / `PlanStep::grasp` value meaning "no grasp" (gripper free).
pub const NO_GRASP: u32 = u32::MAX;
/// `PlanStep::arm` value meaning "no gripper" (a chair move uses both).
pub const NO_ARM: u8 = u8::MAX;

/// Ask the planner for a plan from the current world state to a goal chair angle. Published by
/// `executor` (at start and after each divergence); received by `planner`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.PlanRequest.v2")]
pub struct PlanRequest {
    /// Schema version, sequence, time of the request.
    pub header: Header,
    /// Chosen by the executor, echoed in [`Plan::request_id`]; unique per executor run.
    pub request_id: u64,
    /// Goal chair angle (rad).
    pub goal_angle: f64,
    /// Current robot joint state (the plan's start).
    pub robot: JointState,
    /// Current gripper state.
    pub grippers: GripperState,
    /// Fresh chair estimate the plan starts from.
    pub chair: ChairEstimate,
    /// Current stance: grasp id each gripper holds (index into the chair grasp set), or
    /// [`NO_GRASP`]; entries at `grippers.count` and above are ignored.
    pub stance: [u32; MAX_GRIPPERS],
}

impl_message!(PlanRequest, Topic::PlanRequest);

impl Default for PlanRequest {
    /// Empty request: empty states, never-estimated chair, all grippers free.
    fn default() -> Self {
        let mut m: Self = crate::message::empty();
        m.robot = JointState::default();
        m.grippers = GripperState::default();
        m.chair = ChairEstimate::default();
        m.stance = [NO_GRASP; MAX_GRIPPERS];
        m
    }
}

impl PlanRequest {
    /// A request from its parts; `stance` must have one entry per gripper in `grippers`.
    pub fn new(
        stamp: f64,
        request_id: u64,
        goal_angle: f64,
        robot: JointState,
        grippers: GripperState,
        chair: ChairEstimate,
        stance: &[u32],
    ) -> Result<Self, MessageError> {
        if stance.len() != grippers.grippers().len() {
            return Err(MessageError::LengthMismatch {
                field: Field::new("PlanRequest", "stance"),
                found: stance.len() as u64,
                expected: grippers.grippers().len() as u64,
            });
        }
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.request_id = request_id;
        m.goal_angle = goal_angle;
        m.robot = robot;
        m.grippers = grippers;
        m.chair = chair;
        m.stance[..stance.len()].copy_from_slice(stance);
        Ok(m)
    }

    /// The used stance entries (one per gripper), [`NO_GRASP`] for a free gripper.
    pub fn stance(&self) -> &[u32] {
        &self.stance[..self.grippers.grippers().len()]
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        check::finite(Field::new(ctx, "goal_angle"), self.goal_angle)?;
        self.robot.check("PlanRequest.robot")?;
        self.grippers.check("PlanRequest.grippers")?;
        self.chair.check("PlanRequest.chair")?;
        Ok(())
    }
}

code_enum! {
    /// What a plan step does (the `kind` code of a [`PlanStep`]).
    pub enum StepKind ("kinds") {
        /// A free arm moves along the step's path to a grasp pose, then its gripper closes.
        Grasp = 0,
        /// A gripper opens and lets its grasp go (the path has one point).
        Release = 1,
        /// A free arm moves along the path; nothing is grasped.
        MoveArm = 2,
        /// Closed-chain step: both grippers hold the chair and its joint moves along the path.
        MoveObject = 3,
    }
}

impl StepKind {
    /// Whether the step is done by one named gripper (`arm` must be set).
    pub fn uses_one_arm(self) -> bool {
        !matches!(self, StepKind::MoveObject)
    }

    /// Whether the step names a grasp (`grasp` must be set).
    pub fn names_grasp(self) -> bool {
        matches!(self, StepKind::Grasp | StepKind::Release)
    }
}

code_enum! {
    /// Outcome of planning (the `status` code of a [`Plan`]).
    pub enum PlanStatus ("statuses") {
        /// The plan reaches the goal.
        Ok = 0,
        /// No plan exists within the planner's limits (the plan has no steps).
        Infeasible = 1,
        /// The request was rejected (invalid or inconsistent input).
        InvalidRequest = 2,
        /// The planner ran out of time.
        TimedOut = 3,
        /// A plan was found but does not fit the message capacities.
        TooLarge = 4,
    }
}

/// One step of a [`Plan`]: what it does and which rows of [`Plan::points`] are its path.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.PlanStep.v2")]
pub struct PlanStep {
    /// [`StepKind`] code.
    pub kind: u8,
    /// Gripper index for grasp / release / move-arm steps, [`NO_ARM`] for a chair move.
    pub arm: u8,
    /// In a grasp step, how many of its last rows are its approach: the straight joint-space
    /// run into the grasp pose, from the row where it begins (the pre-grasp pose) to the last.
    /// The planner certified that run with the gripper open, so an arm whose grasp closed on
    /// nothing can back off along it reversed. 0 when not stated (and in every other step),
    /// which is what a sender that predates the field writes in these bytes.
    pub approach_points: u16,
    /// Grasp id taken or released (index into the chair grasp set), else [`NO_GRASP`].
    pub grasp: u32,
    /// Index of the step's first row in [`Plan::points`].
    pub first_point: u32,
    /// Number of rows of the step's path (>= 1: the first is the state at the step's start,
    /// the last the state at its end).
    pub point_count: u32,
    /// Chair angle at the start of the step (rad).
    pub chair_from: f64,
    /// Chair angle at the end of the step (rad).
    pub chair_to: f64,
}

impl PlanStep {
    /// The decoded kind, if the code is valid.
    pub fn kind(&self) -> Option<StepKind> {
        StepKind::from_code(self.kind)
    }

    /// The gripper index, if set.
    pub fn arm(&self) -> Option<u8> {
        (self.arm != NO_ARM).then_some(self.arm)
    }

    /// The grasp id, if set.
    pub fn grasp(&self) -> Option<u32> {
        (self.grasp != NO_GRASP).then_some(self.grasp)
    }

    /// Where a grasp step's stated approach begins: its row index counted from the step's
    /// first row (see [`PlanStep::approach_points`]); `None` if no approach is stated or the
    /// count does not fit the step.
    pub fn approach_start(&self) -> Option<usize> {
        let points = u32::from(self.approach_points);
        (points >= 2 && points <= self.point_count).then(|| (self.point_count - points) as usize)
    }
}

/// A multi-step plan. Published by `planner` in answer to a [`PlanRequest`]; received by
/// `executor`. About 1 MiB (see `docs/IPC.md`): build it in place in a loaned sample or with
/// [`crate::Message::new_boxed`], never on the stack. It is `Copy` only because
/// [`bytemuck::Pod`] requires it: copy it with [`crate::Message::boxed_copy`], not by value.
///
/// Path rows are flat: row `r` is `points[r][..joint_count + 1]`, the planned joints (in the
/// order of `joint_ids`) then the chair angle. Step `s` owns rows
/// `steps[s].first_point .. steps[s].first_point + steps[s].point_count`.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.Plan.v2")]
pub struct Plan {
    /// Schema version, sequence, time the plan was made.
    pub header: Header,
    /// The [`PlanRequest::request_id`] this answers.
    pub request_id: u64,
    /// [`PlanStatus`] code.
    pub status: u8,
    /// Zero; explicit padding.
    pub reserved: [u8; 3],
    /// Number of used steps (at most [`MAX_PLAN_STEPS`]).
    pub step_count: u32,
    /// Number of used rows of `points` (at most [`MAX_PLAN_POINTS`]).
    pub point_count: u32,
    /// Number of planned joints per row (at most [`MAX_PLANNED_JOINTS`]).
    pub joint_count: u32,
    /// For each planned joint, its index in [`JointState`] / [`crate::JointCommand`] order
    /// (< [`MAX_JOINTS`], no repeats).
    pub joint_ids: [u16; MAX_PLANNED_JOINTS],
    /// The steps, in execution order.
    pub steps: [PlanStep; MAX_PLAN_STEPS],
    /// Path rows of all steps.
    pub points: [[f64; PLAN_ROW_LEN]; MAX_PLAN_POINTS],
}

impl_message!(Plan, Topic::Plan);
used_slices! {
    Plan, joint_count <= MAX_PLANNED_JOINTS;
    /// Used planned-joint ids.
    joint_ids: u16;
}
used_slices! {
    Plan, step_count <= MAX_PLAN_STEPS;
    /// Used steps.
    steps: PlanStep;
}

impl fmt::Debug for Plan {
    /// Prints the used part only (the full arrays are ~135 000 numbers).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Plan")
            .field("header", &self.header)
            .field("request_id", &self.request_id)
            .field("status", &self.status)
            .field("step_count", &self.step_count)
            .field("point_count", &self.point_count)
            .field("joint_count", &self.joint_count)
            .field("joint_ids", &self.joint_ids())
            .field("steps", &self.steps())
            .finish_non_exhaustive()
    }
}

impl Plan {
    /// Starts a new plan in place (e.g. in a loaned sample): clears steps and points and sets
    /// the request id, status and planned joints. The header's stamp is kept.
    pub fn begin(
        &mut self,
        request_id: u64,
        status: PlanStatus,
        joint_ids: &[u16],
    ) -> Result<(), MessageError> {
        if joint_ids.len() > MAX_PLANNED_JOINTS {
            return Err(MessageError::CountAboveCapacity {
                field: Field::new("Plan", "joint_count"),
                count: joint_ids.len() as u64,
                capacity: MAX_PLANNED_JOINTS as u64,
            });
        }
        check_joint_ids("Plan", joint_ids)?;
        self.request_id = request_id;
        self.status = status.code();
        self.reserved = [0; 3];
        self.step_count = 0;
        self.point_count = 0;
        self.joint_count = joint_ids.len() as u32;
        self.joint_ids = [0; MAX_PLANNED_JOINTS];
        self.joint_ids[..joint_ids.len()].copy_from_slice(joint_ids);
        Ok(())
    }

    /// Appends a step with its path rows (each `joint_count + 1` long: joints then chair
    /// angle). On error the plan is left as it was. Returns the step's index.
    pub fn push_step<R: AsRef<[f64]>>(
        &mut self,
        kind: StepKind,
        arm: Option<u8>,
        grasp: Option<u32>,
        chair_from: f64,
        chair_to: f64,
        rows: impl IntoIterator<Item = R>,
    ) -> Result<usize, MessageError> {
        let s = self.steps().len();
        if s >= MAX_PLAN_STEPS {
            return Err(MessageError::CountAboveCapacity {
                field: Field::new("Plan", "step_count"),
                count: s as u64 + 1,
                capacity: MAX_PLAN_STEPS as u64,
            });
        }
        let width = self.joint_ids().len() + 1;
        let first = self.used_points();
        let mut next = first;
        for row in rows {
            let row = row.as_ref();
            if row.len() != width {
                return Err(MessageError::LengthMismatch {
                    field: Field::new("Plan", "points[]").at(next),
                    found: row.len() as u64,
                    expected: width as u64,
                });
            }
            if next >= MAX_PLAN_POINTS {
                return Err(MessageError::CountAboveCapacity {
                    field: Field::new("Plan", "point_count"),
                    count: next as u64 + 1,
                    capacity: MAX_PLAN_POINTS as u64,
                });
            }
            self.points[next][..width].copy_from_slice(row);
            self.points[next][width..].fill(0.0);
            next += 1;
        }
        let step = PlanStep {
            kind: kind.code(),
            arm: arm.unwrap_or(NO_ARM),
            approach_points: 0,
            grasp: grasp.unwrap_or(NO_GRASP),
            first_point: first as u32,
            point_count: (next - first) as u32,
            chair_from,
            chair_to,
        };
        // validate the step before committing it (rows written above are beyond point_count
        // until the commit, so a failure leaves the plan unchanged)
        let saved = (self.step_count, self.point_count);
        self.steps[s] = step;
        self.step_count = s as u32 + 1;
        self.point_count = next as u32;
        if let Err(e) = self
            .check_step("Plan", s)
            .and_then(|()| self.check_rows("Plan", first, next))
        {
            (self.step_count, self.point_count) = saved;
            return Err(e);
        }
        Ok(s)
    }

    /// The decoded status, if the code is valid.
    pub fn status(&self) -> Option<PlanStatus> {
        PlanStatus::from_code(self.status)
    }

    /// Row `r` (joints then chair angle), if `r` is below `point_count`.
    pub fn row(&self, r: usize) -> Option<&[f64]> {
        let width = self.joint_ids().len() + 1;
        if r < self.used_points() {
            Some(&self.points[r][..width])
        } else {
            None
        }
    }

    /// States that the last `points` rows of grasp step `s` are its approach (see
    /// [`PlanStep::approach_points`]). An error, leaving the plan unchanged, if step `s` is not
    /// a used grasp step or `points` is not between 2 and its row count.
    pub fn set_approach(&mut self, s: usize, points: u16) -> Result<(), MessageError> {
        if s >= (self.step_count as usize).min(MAX_PLAN_STEPS) {
            return Err(MessageError::IndexOutOfRange {
                field: Field::new("Plan", "steps[]"),
                index: s as u64,
                limit: u64::from(self.step_count),
            });
        }
        let saved = self.steps[s].approach_points;
        self.steps[s].approach_points = points;
        self.check_step("Plan", s).inspect_err(|_| {
            self.steps[s].approach_points = saved;
        })
    }

    /// The rows of step `s`'s path; `None` if `s` is not a used step or its range is invalid.
    pub fn step_rows(&self, s: usize) -> Option<impl ExactSizeIterator<Item = &[f64]> + '_> {
        let step = self.steps().get(s)?;
        let first = step.first_point as usize;
        let end = first.checked_add(step.point_count as usize)?;
        if end > self.used_points() {
            return None;
        }
        let width = self.joint_ids().len() + 1;
        Some(self.points[first..end].iter().map(move |r| &r[..width]))
    }

    /// `point_count`, clamped to [`MAX_PLAN_POINTS`].
    fn used_points(&self) -> usize {
        (self.point_count as usize).min(MAX_PLAN_POINTS)
    }

    fn check_step(&self, ctx: &'static str, s: usize) -> Result<(), MessageError> {
        let step = &self.steps[s];
        let kind = check::code(
            Field::new(ctx, "steps[].kind").at(s),
            step.kind,
            StepKind::from_code,
        )?;
        let arm_field = Field::new(ctx, "steps[].arm").at(s);
        if kind.uses_one_arm() {
            if step.arm as usize >= MAX_GRIPPERS {
                return Err(MessageError::IndexOutOfRange {
                    field: arm_field,
                    index: u64::from(step.arm),
                    limit: MAX_GRIPPERS as u64,
                });
            }
        } else if step.arm != NO_ARM {
            return Err(MessageError::Inconsistent {
                field: arm_field,
                value: u64::from(step.arm),
                reason: "a chair move uses both grippers, arm must be NO_ARM",
            });
        }
        if kind.names_grasp() && step.grasp == NO_GRASP {
            return Err(MessageError::Inconsistent {
                field: Field::new(ctx, "steps[].grasp").at(s),
                value: u64::from(step.grasp),
                reason: "grasp and release steps must name a grasp",
            });
        }
        check::finite(Field::new(ctx, "steps[].chair_from").at(s), step.chair_from)?;
        check::finite(Field::new(ctx, "steps[].chair_to").at(s), step.chair_to)?;
        if step.point_count == 0 {
            return Err(MessageError::Inconsistent {
                field: Field::new(ctx, "steps[].point_count").at(s),
                value: 0,
                reason: "a step's path has at least one point",
            });
        }
        if step.approach_points > 0 {
            let field = Field::new(ctx, "steps[].approach_points").at(s);
            let value = u64::from(step.approach_points);
            if kind != StepKind::Grasp {
                return Err(MessageError::Inconsistent {
                    field,
                    value,
                    reason: "only a grasp step has an approach",
                });
            }
            if step.approach_points < 2 || u32::from(step.approach_points) > step.point_count {
                return Err(MessageError::Inconsistent {
                    field,
                    value,
                    reason: "an approach is at least 2 of the step's rows, and at most all of them",
                });
            }
        }
        let end = u64::from(step.first_point) + u64::from(step.point_count);
        if end > u64::from(self.point_count) {
            return Err(MessageError::IndexOutOfRange {
                field: Field::new(ctx, "steps[].first_point + point_count").at(s),
                index: end,
                limit: u64::from(self.point_count) + 1,
            });
        }
        Ok(())
    }

    fn check_rows(&self, ctx: &'static str, from: usize, to: usize) -> Result<(), MessageError> {
        let width = (self.joint_count as usize).min(MAX_PLANNED_JOINTS) + 1;
        for r in from..to.min(MAX_PLAN_POINTS) {
            check::finite_all(
                Field::new(ctx, "points[][]").at(r),
                &self.points[r][..width],
            )?;
        }
        Ok(())
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        check::code(
            Field::new(ctx, "status"),
            self.status,
            PlanStatus::from_code,
        )?;
        let steps = check::count(
            Field::new(ctx, "step_count"),
            self.step_count,
            MAX_PLAN_STEPS,
        )?;
        let points = check::count(
            Field::new(ctx, "point_count"),
            self.point_count,
            MAX_PLAN_POINTS,
        )?;
        let joints = check::count(
            Field::new(ctx, "joint_count"),
            self.joint_count,
            MAX_PLANNED_JOINTS,
        )?;
        check_joint_ids(ctx, &self.joint_ids[..joints])?;
        for s in 0..steps {
            self.check_step(ctx, s)?;
        }
        self.check_rows(ctx, 0, points)
    }
}

fn check_joint_ids(ctx: &'static str, ids: &[u16]) -> Result<(), MessageError> {
    for (i, &id) in ids.iter().enumerate() {
        if id as usize >= MAX_JOINTS {
            return Err(MessageError::IndexOutOfRange {
                field: Field::new(ctx, "joint_ids[]").at(i),
                index: u64::from(id),
                limit: MAX_JOINTS as u64,
            });
        }
        if ids[..i].contains(&id) {
            return Err(MessageError::Duplicate {
                field: Field::new(ctx, "joint_ids[]").at(i),
                value: u64::from(id),
            });
        }
    }
    Ok(())
}
