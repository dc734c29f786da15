//! [`ExecutorStatus`] (executor → launcher / UI).

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::capacity::MAX_PLAN_STEPS;
use crate::check;
use crate::codes::code_enum;
use crate::error::{Field, MessageError};
use crate::message::{impl_default, impl_message, Header};
use crate::names::Topic;

code_enum! {
    /// What the executor is doing (the `state` code of an [`ExecutorStatus`]).
    pub enum ExecutorState ("states") {
        /// No goal yet.
        Idle = 0,
        /// A plan request is out; holding position.
        WaitingForPlan = 1,
        /// Streaming a plan step.
        Executing = 2,
        /// Bringing the arms to a jerk-limited stop after a divergence.
        Stopping = 3,
        /// The goal is reached.
        Done = 4,
        /// Gave up (planner failures, repeated divergences, invalid input).
        Failed = 5,
    }
}

code_enum! {
    /// Why execution diverged from the plan (the `divergence` code of an [`ExecutorStatus`]).
    pub enum DivergenceKind ("kinds") {
        /// No divergence.
        None = 0,
        /// Joint tracking error above its threshold (e.g. a blocked arm).
        TrackingError = 1,
        /// The chair estimate differs from the chair state the plan expects (bumped chair, slip).
        ChairMismatch = 2,
        /// A grasp did not close on the chair, or a held grasp was lost.
        GraspFailed = 3,
        /// The chair estimate is stale where the step needs it.
        StaleEstimate = 4,
        /// An input message failed validation or stopped arriving (a joint state that stops
        /// arriving has its own code, [`DivergenceKind::StaleJointState`]).
        InvalidInput = 5,
        /// No joint state arrived for the configured number of cycles: the arms were stopped
        /// at once.
        StaleJointState = 6,
    }
}

impl DivergenceKind {
    /// The kind's snake_case name, as reports and logs print it (`stale_joint_state`).
    pub fn name(self) -> &'static str {
        match self {
            DivergenceKind::None => "none",
            DivergenceKind::TrackingError => "tracking_error",
            DivergenceKind::ChairMismatch => "chair_mismatch",
            DivergenceKind::GraspFailed => "grasp_failed",
            DivergenceKind::StaleEstimate => "stale_estimate",
            DivergenceKind::InvalidInput => "invalid_input",
            DivergenceKind::StaleJointState => "stale_joint_state",
        }
    }
}

/// Control-loop timing statistics (seconds), since the executor started.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.CycleStats.v2")]
pub struct CycleStats {
    /// Nominal cycle period (> 0 once running).
    pub period: f64,
    /// Shortest cycle compute time.
    pub min: f64,
    /// Mean cycle compute time.
    pub mean: f64,
    /// Longest cycle compute time.
    pub max: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose compute time exceeded `period`.
    pub overruns: u64,
}

/// Executor progress report. Published by `executor` at a low rate (e.g. 50 Hz) and on every
/// state change; received by the launcher / UI.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.ExecutorStatus.v2")]
pub struct ExecutorStatus {
    /// Schema version, sequence, time of the report.
    pub header: Header,
    /// Request id of the plan being executed (0 if none).
    pub plan_request_id: u64,
    /// Progress through the current step, in `[0, 1]`.
    pub progress: f64,
    /// Largest joint tracking error in the last cycle (rad or m, >= 0).
    pub tracking_error: f64,
    /// |estimated - expected| chair angle (rad, >= 0).
    pub chair_error: f64,
    /// Loop timing.
    pub timing: CycleStats,
    /// Index of the step being executed (`== step_count` when the plan is finished).
    pub step_index: u32,
    /// Number of steps of the plan being executed.
    pub step_count: u32,
    /// Plans requested so far (1 + number of replans).
    pub plans_requested: u32,
    /// [`ExecutorState`] code.
    pub state: u8,
    /// [`DivergenceKind`] code of the last divergence ([`DivergenceKind::None`] if none).
    pub divergence: u8,
    /// Zero; explicit padding.
    pub reserved: [u8; 2],
}

impl_message!(ExecutorStatus, Topic::ExecutorStatus);
impl_default!(ExecutorStatus);

impl ExecutorStatus {
    /// The decoded state, if the code is valid.
    pub fn state(&self) -> Option<ExecutorState> {
        ExecutorState::from_code(self.state)
    }

    /// The decoded divergence kind, if the code is valid.
    pub fn divergence(&self) -> Option<DivergenceKind> {
        DivergenceKind::from_code(self.divergence)
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        check::code(
            Field::new(ctx, "state"),
            self.state,
            ExecutorState::from_code,
        )?;
        check::code(
            Field::new(ctx, "divergence"),
            self.divergence,
            DivergenceKind::from_code,
        )?;
        let steps = check::count(
            Field::new(ctx, "step_count"),
            self.step_count,
            MAX_PLAN_STEPS,
        )?;
        if self.step_index as usize > steps {
            return Err(MessageError::IndexOutOfRange {
                field: Field::new(ctx, "step_index"),
                index: u64::from(self.step_index),
                limit: steps as u64 + 1,
            });
        }
        check::range(Field::new(ctx, "progress"), self.progress, 0.0, 1.0)?;
        check::range(
            Field::new(ctx, "tracking_error"),
            self.tracking_error,
            0.0,
            f64::MAX,
        )?;
        check::range(
            Field::new(ctx, "chair_error"),
            self.chair_error,
            0.0,
            f64::MAX,
        )?;
        let t = &self.timing;
        check::range(Field::new(ctx, "timing.period"), t.period, 0.0, f64::MAX)?;
        check::range(Field::new(ctx, "timing.min"), t.min, 0.0, f64::MAX)?;
        check::range(Field::new(ctx, "timing.mean"), t.mean, 0.0, f64::MAX)?;
        check::range(Field::new(ctx, "timing.max"), t.max, 0.0, f64::MAX)?;
        if t.cycles > 0 && !(t.min <= t.mean && t.mean <= t.max) {
            return Err(MessageError::OutOfRange {
                field: Field::new(ctx, "timing.mean"),
                value: t.mean,
                min: t.min,
                max: t.max,
            });
        }
        if t.overruns > t.cycles {
            return Err(MessageError::Inconsistent {
                field: Field::new(ctx, "timing.overruns"),
                value: t.overruns,
                reason: "more overruns than cycles",
            });
        }
        Ok(())
    }
}
