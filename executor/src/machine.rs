//! The executor's cycle and state machine:
//! `Idle -> Executing(step i) -> Stopping -> Replanning -> Executing(new plan) | Fault`, with
//! `Done` after the last step.
//!
//! Each [`Executor::cycle`] reads the latest inputs (whatever arrived, never waiting), runs the
//! divergence monitor, advances the state machine, writes the joint and gripper commands, the
//! status and (on entering `Replanning`) a plan request, and pushes telemetry into the
//! lock-free queue. Every transition is logged with its [`Reason`] and cycle number. After
//! [`Executor::new`] a cycle allocates nothing: plans are handed over by swapping boxes, and
//! every buffer a path needs is sized from the `ipc_types` capacities at construction.

use ipc_types::capacity::{
    MAX_GRIPPERS, MAX_JOINTS, MAX_PLANNED_JOINTS, MAX_PLAN_POINTS, PLAN_ROW_LEN,
};
use ipc_types::{
    ChairEstimate, DivergenceKind, ExecutorState, ExecutorStatus, GripperCommand, GripperSetpoint,
    GripperState, JointCommand, JointState, Message, Plan, PlanRequest, PlanStatus, StepKind,
    NO_GRASP,
};
use model::RobotModel;

use crate::closure::ClosureModel;
use crate::config::{ConfigError, ExecutorConfig};
use crate::limits::Limits;
use crate::path::{Bounds, ChairPath, FreePath, PathError, Row};
use crate::profile::Generator;
use crate::telemetry::{CycleRecord, Record, StepEnd, TelemetryQueue, Transition};

/// The executor's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    /// No plan: hold still.
    Idle,
    /// Running step `step` of the plan.
    Executing {
        /// Step index.
        step: u32,
    },
    /// Jerk-limited stop to zero velocity after a divergence.
    Stopping,
    /// Stopped, a plan request sent, waiting for the plan.
    Replanning,
    /// The plan is done: hold still.
    Done,
    /// Replanning failed or attempts are exhausted (or the joints are not measured): hold still.
    Fault,
}

impl State {
    /// The wire code of the status message.
    pub fn wire(self) -> ExecutorState {
        match self {
            State::Idle => ExecutorState::Idle,
            State::Executing { .. } => ExecutorState::Executing,
            State::Stopping => ExecutorState::Stopping,
            State::Replanning => ExecutorState::WaitingForPlan,
            State::Done => ExecutorState::Done,
            State::Fault => ExecutorState::Failed,
        }
    }
}

/// Why a plan was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// It failed validation.
    Invalid,
    /// It answers another request.
    WrongRequest,
    /// A planned joint is not a joint of the robot.
    UnknownJoint,
    /// Its first row is farther than `start_tolerance` from the current joints.
    StartMismatch,
    /// It has no steps.
    Empty,
}

/// Why a transition happened (divergences are the ones [`Reason::divergence`] maps).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reason {
    /// A plan was accepted.
    PlanAccepted,
    /// A step finished; the next begins.
    StepDone,
    /// The last step finished.
    PlanDone,
    /// A joint stayed farther than the threshold from its command for N cycles.
    TrackingError,
    /// The chair estimate left the expected angle while nobody moved it.
    ChairMoved,
    /// During a chair step the estimate did not follow the commanded angle (a grasp that
    /// holds nothing).
    ChairNotFollowing,
    /// A gripper closed on nothing (fully closed, or not holding).
    GraspEmpty,
    /// No joint state for K cycles: stopped at once.
    StaleJointState,
    /// A chair step waited too long for a fresh chair estimate.
    StaleChairEstimate,
    /// The stop is complete: the plan request is sent.
    StopComplete,
    /// A start was asked for ([`Executor::request_plan`]).
    Start,
    /// The planner answered with a status other than `Ok`.
    PlanFailed(u8),
    /// A plan was refused.
    PlanRejected(Rejection),
    /// Divergences used up the replans allowed (`max_replans` in a row without a step
    /// completed, or `max_replans_per_goal`).
    AttemptsExhausted,
    /// A step's path could not be parameterised.
    BadPath,
    /// After a stop the joints did not come to their command within `settle_cycles`, and
    /// either were still moving or had been held where they were once already.
    NotSettled,
    /// After a stop the joints did not come to their command within `settle_cycles` but came
    /// to rest short of it (a blocked arm): the command moves to where they are, and the
    /// request waits for them to settle there (a transition from `Replanning` to itself).
    HoldAtMeasured,
    /// A gripper reached no result (holding, closed on nothing, open) within
    /// `gripper.timeout_s` of its command.
    GripperStuck,
    /// The planner is gone ([`Executor::report_planner_lost`]): a plan under way is stopped, as no
    /// divergence could be recovered from, and the executor faults at rest.
    PlannerLost,
}

impl Reason {
    /// The divergence kind of the status message (None for reasons that are not divergences).
    pub fn divergence(self) -> DivergenceKind {
        match self {
            Reason::TrackingError => DivergenceKind::TrackingError,
            Reason::ChairMoved => DivergenceKind::ChairMismatch,
            Reason::ChairNotFollowing | Reason::GraspEmpty => DivergenceKind::GraspFailed,
            Reason::StaleChairEstimate => DivergenceKind::StaleEstimate,
            Reason::StaleJointState => DivergenceKind::StaleJointState,
            _ => DivergenceKind::None,
        }
    }
}

/// What arrived since the last cycle (each `None` when nothing new came).
#[derive(Default)]
pub struct Inputs<'a> {
    /// The latest joint state.
    pub joints: Option<&'a JointState>,
    /// The latest gripper state.
    pub grippers: Option<&'a GripperState>,
    /// The latest chair estimate.
    pub chair: Option<&'a ChairEstimate>,
    /// A new plan. If the executor takes it, it swaps its previous plan box into this one
    /// (no copy, no allocation).
    pub plan: Option<&'a mut Box<Plan>>,
}

/// What a cycle produces.
#[derive(Default)]
pub struct Outputs {
    /// The joint command (every robot joint).
    pub joints: JointCommand,
    /// The gripper command.
    pub grippers: GripperCommand,
    /// The status.
    pub status: ExecutorStatus,
    /// The plan request, valid when [`Outputs::request_ready`] is set this cycle.
    pub request: PlanRequest,
    /// Set in the cycle a new plan request is made.
    pub request_ready: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Gripper command given at `t0` (step time); the state is judged each cycle from
    /// `t0 + settle` until it has a result or `t0 + timeout`.
    Gripper { t0: f64, close: bool },
    /// Following the step's free path, started at step time `t0`.
    Free { t0: f64 },
    /// Before a chair step: preparing its path a few units per cycle (`ready` once done) and
    /// waiting for a fresh chair estimate, since cycle `since`.
    WaitChair {
        since: u64,
        ready: Option<ChairReady>,
    },
    /// Following the chair path, started at step time `t0`.
    Chair { t0: f64 },
    /// A grasp closed on nothing: the gripper was told to open again at step time `t0`; once
    /// it has settled, the arm backs off along the grasp's approach (or, where the plan does
    /// not state it, the grasp step's whole path), reversed.
    Reopen { t0: f64 },
}

/// A chair step's path, prepared, with its duration (s).
#[derive(Clone, Copy, Debug, PartialEq)]
enum ChairReady {
    /// The spline through the rows ([`ChairPath`]).
    Spline(f64),
    /// Straight segments between the rows, at rest at each corner, the chair angle carried
    /// along (the spline would leave a joint's limits or the tube).
    Chords(f64),
}

/// A gripper's reading judged against its command.
#[derive(Clone, Copy, Debug, PartialEq)]
enum GripperResult {
    /// Closed and holding, at an opening of at least `empty_below`.
    Holding,
    /// Closed on nothing: the opening fell below `empty_below`.
    Empty,
    /// Opened: lets go, within `open_within` of the open command.
    Open,
    /// No result yet (or no reading for this gripper).
    Pending,
}

/// A chair step whose spline preparation began in the gripper wait of the grasp step before
/// it, while the arms hold at the grasp pose: the cycles of that wait do the work the chair
/// step's own first cycles would, one `chair_prep_units` budget each, from the same command.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ChairAhead {
    /// The plan it belongs to ([`Executor`]'s `plan_epoch`).
    epoch: u64,
    /// The chair step.
    step: usize,
    /// The command the preparation began from (the chair step starts from it, or begins again).
    start: Row,
    /// The spline's duration once it is ready.
    ready: Option<f64>,
    /// The preparation failed: the chair step begins again and meets the failure itself.
    failed: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Active {
    None,
    Free,
    Chair,
}

/// The executor. Build it at start-up; then call [`Executor::cycle`] once per period.
pub struct Executor {
    cfg: ExecutorConfig,
    dt: f64,
    limits: Limits,
    n_robot: usize,
    n_grippers: usize,
    gen: Generator,
    plan: Box<Plan>,
    joint_ids: [usize; MAX_PLANNED_JOINTS],
    bounds: Bounds,
    free: FreePath,
    /// The grasp's approach rows (or the grasp step's rows) in reverse order (preallocated to
    /// the plan's capacity): the back-off after a grasp that closed on nothing.
    back_off: Vec<[f64; PLAN_ROW_LEN]>,
    /// While the command moves to the measured joints ([`Reason::HoldAtMeasured`]): the
    /// cycle that move began.
    hold_move: Option<u64>,
    /// Whether the arm was held where it is since the last request was due (once each).
    held_at_measured: bool,
    /// Times an arm was held where it is ([`Reason::HoldAtMeasured`]).
    holds_at_measured: u32,
    chair: ChairPath,
    closure: Option<ClosureModel>,
    /// Per grasp id, whether its point moves with the chair joint (from the closure model;
    /// empty without one).
    moves_with_chair: Vec<bool>,
    state: State,
    step: usize,
    step_cycle: u64,
    phase: Phase,
    active: Active,
    /// Step time at which the current motion's stop began.
    stop_t0: f64,
    planned_s: f64,
    cmd_q: [f64; MAX_JOINTS],
    cmd_v: [f64; MAX_JOINTS],
    cmd_a: [f64; MAX_JOINTS],
    prev_q: [f64; MAX_JOINTS],
    chair_cmd: f64,
    prev_chair_cmd: f64,
    /// The chair angles commanded over the last `monitor.chair_lag_s` plus
    /// `monitor.chair_max_age_s` (a ring, one per cycle, allocated at start-up; `chair_hist_len`
    /// of them filled, the next written at `chair_hist_at`): a fresh estimate is compared with
    /// those of the lag before its frame ([`Executor::commanded_chair_range`]).
    chair_hist: Vec<f64>,
    chair_hist_at: usize,
    chair_hist_len: usize,
    grip: [GripperSetpoint; MAX_GRIPPERS],
    held: [Option<u32>; MAX_GRIPPERS],
    joints: JointState,
    have_joints: bool,
    joints_age: u32,
    gripper_state: GripperState,
    chair_est: ChairEstimate,
    chair_rx_cycle: Option<u64>,
    tracking_count: u32,
    chair_count: u32,
    goal: f64,
    request_id: u64,
    /// Replans since a step was last completed (bounded by `max_replans`).
    replans: u32,
    /// Replans toward the current goal (bounded by `max_replans_per_goal`).
    replans_per_goal: u32,
    planner_lost: bool,
    requested: u32,
    last_divergence: DivergenceKind,
    pending_request: bool,
    replan_since: u64,
    chair_settle_waits: u64,
    unsettled_requests: u32,
    path_error: Option<PathError>,
    chair_fallbacks: u32,
    chair_ahead: Option<ChairAhead>,
    plan_epoch: u64,
    chair_prep_cycles: u64,
    telemetry: TelemetryQueue,
    dropped: u64,
    tracking_error: f64,
    chair_error: f64,
    closure_error: [f64; MAX_GRIPPERS],
    closure_error_max: f64,
    cycle: u64,
}

impl std::fmt::Debug for Executor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Executor")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .finish_non_exhaustive()
    }
}

fn row() -> Row {
    [0.0; MAX_PLANNED_JOINTS]
}

impl Executor {
    /// Builds the executor for `robot` (joint order and URDF limits) with `grippers` grippers
    /// and the current joint positions `initial` (held until a plan arrives). Everything the
    /// loop needs is allocated here.
    pub fn new(
        cfg: ExecutorConfig,
        robot: &RobotModel,
        grippers: usize,
        initial: &[f64],
        mut closure: Option<ClosureModel>,
        telemetry: TelemetryQueue,
    ) -> Result<Executor, ConfigError> {
        cfg.validate()?;
        let moves_with_chair = closure.as_mut().map_or_else(Vec::new, |c| {
            (0..c.grasp_count() as u32)
                .map(|g| c.grasp_moves_with_chair(g))
                .collect()
        });
        let limits = Limits::new(robot, &cfg)?;
        if grippers > MAX_GRIPPERS {
            return Err(ConfigError::Closure(format!(
                "{grippers} grippers, messages carry at most {MAX_GRIPPERS}"
            )));
        }
        if initial.len() != limits.len() {
            return Err(ConfigError::TooManyJoints(initial.len()));
        }
        // one entry per cycle of the lag window and the oldest fresh estimate's age, and one
        // more: the newest entry is the last command
        let chair_window = (cfg.monitor.chair_lag_s + cfg.monitor.chair_max_age_s) / cfg.dt();
        let chair_hist = vec![0.0; chair_window.ceil() as usize + 1];
        let mut cmd_q = [0.0; MAX_JOINTS];
        cmd_q[..initial.len()].copy_from_slice(initial);
        let open = GripperSetpoint {
            opening: cfg.gripper.open,
            max_effort: cfg.gripper.effort,
        };
        Ok(Executor {
            dt: cfg.dt(),
            n_robot: limits.len(),
            limits,
            n_grippers: grippers,
            gen: Generator::new(),
            plan: Plan::new_boxed(),
            joint_ids: [0; MAX_PLANNED_JOINTS],
            bounds: Bounds {
                n: 0,
                lower: row(),
                upper: row(),
                velocity: row(),
                acceleration: row(),
                jerk: row(),
            },
            free: FreePath::new(),
            back_off: Vec::with_capacity(MAX_PLAN_POINTS),
            hold_move: None,
            held_at_measured: false,
            holds_at_measured: 0,
            chair: ChairPath::new(),
            closure,
            moves_with_chair,
            state: State::Idle,
            step: 0,
            step_cycle: 0,
            phase: Phase::Free { t0: 0.0 },
            active: Active::None,
            stop_t0: 0.0,
            planned_s: 0.0,
            cmd_q,
            cmd_v: [0.0; MAX_JOINTS],
            cmd_a: [0.0; MAX_JOINTS],
            prev_q: cmd_q,
            chair_cmd: 0.0,
            prev_chair_cmd: 0.0,
            chair_hist,
            chair_hist_at: 0,
            chair_hist_len: 0,
            grip: [open; MAX_GRIPPERS],
            held: [None; MAX_GRIPPERS],
            joints: JointState::default(),
            have_joints: false,
            joints_age: 0,
            gripper_state: GripperState::default(),
            chair_est: ChairEstimate::default(),
            chair_rx_cycle: None,
            tracking_count: 0,
            chair_count: 0,
            goal: 0.0,
            request_id: 0,
            replans: 0,
            replans_per_goal: 0,
            planner_lost: false,
            requested: 0,
            last_divergence: DivergenceKind::None,
            pending_request: false,
            replan_since: 0,
            chair_settle_waits: 0,
            unsettled_requests: 0,
            path_error: None,
            chair_fallbacks: 0,
            chair_ahead: None,
            plan_epoch: 0,
            chair_prep_cycles: 0,
            telemetry,
            dropped: 0,
            tracking_error: 0.0,
            chair_error: 0.0,
            closure_error: [0.0; MAX_GRIPPERS],
            closure_error_max: 0.0,
            cycle: 0,
            cfg,
        })
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The configuration.
    pub fn config(&self) -> &ExecutorConfig {
        &self.cfg
    }

    /// The limits in use (robot joint order).
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// What the executor believes each gripper holds.
    pub fn held(&self) -> &[Option<u32>] {
        &self.held[..self.n_grippers]
    }

    /// The active plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Why the last [`Reason::BadPath`] happened.
    pub fn path_error(&self) -> Option<PathError> {
        self.path_error
    }

    /// Chair steps run on straight segments because the spline would have left a joint's
    /// limits or the tube.
    pub fn chair_fallbacks(&self) -> u32 {
        self.chair_fallbacks
    }

    /// Times a stopped arm that came to rest short of its command was held where it is
    /// ([`Reason::HoldAtMeasured`]).
    pub fn holds_at_measured(&self) -> u32 {
        self.holds_at_measured
    }

    /// Cycles that did part of a chair step's spline preparation, in the step's own wait or
    /// ahead of it, in the gripper wait of the grasp before it.
    pub fn chair_prep_cycles(&self) -> u64 {
        self.chair_prep_cycles
    }

    /// Telemetry records dropped because the queue was full.
    pub fn dropped_records(&self) -> u64 {
        self.dropped
    }

    /// Tells the executor that its planner is gone (its process died; the node finds out
    /// outside the cycle). From the next cycle a plan under way is stopped on its path and
    /// the executor faults at rest with [`Reason::PlannerLost`]: without a planner no
    /// divergence can be recovered from, and a robot that cannot recover must not go on
    /// moving. A finished plan stays finished. Allocation-free; the loss is not undone.
    pub fn report_planner_lost(&mut self) {
        self.planner_lost = true;
    }

    /// Whether [`Executor::report_planner_lost`] was called.
    pub fn planner_lost(&self) -> bool {
        self.planner_lost
    }

    /// Asks for a first plan to `goal` (the request goes out on the next cycle).
    pub fn request_plan(&mut self, goal: f64) {
        self.goal = goal;
        self.replans = 0;
        self.replans_per_goal = 0;
        self.pending_request = true;
        self.replan_since = self.cycle;
        self.held_at_measured = false;
    }

    /// Cycles plan requests spent waiting for a settled chair estimate
    /// (`monitor.request_chair_std`).
    pub fn chair_settle_waits(&self) -> u64 {
        self.chair_settle_waits
    }

    /// Plan requests sent with nothing held and no settled chair estimate, after waiting
    /// `monitor.request_chair_wait_cycles` for one.
    pub fn unsettled_requests(&self) -> u32 {
        self.unsettled_requests
    }

    /// The largest closure error (m) of any cycle so far: a holding gripper's commanded tool
    /// frame against its grasp at the commanded chair angle (the largest `closure_error` of
    /// the cycle records).
    pub fn closure_error_max(&self) -> f64 {
        self.closure_error_max
    }

    fn push(&mut self, r: Record) {
        if self.telemetry.push(r).is_err() {
            self.dropped += 1;
        }
    }

    fn transition(&mut self, to: State, reason: Reason) {
        let from = self.state;
        self.state = to;
        let d = reason.divergence();
        if d != DivergenceKind::None {
            self.last_divergence = d;
        }
        self.push(Record::Transition(Transition {
            cycle: self.cycle,
            from,
            to,
            reason,
        }));
    }

    /// Keeps the last cycle's chair command in the lag window (the oldest falls out).
    fn remember_chair_cmd(&mut self) {
        let cap = self.chair_hist.len();
        if cap == 0 {
            return;
        }
        self.chair_hist[self.chair_hist_at] = self.prev_chair_cmd;
        self.chair_hist_at = (self.chair_hist_at + 1) % cap;
        self.chair_hist_len = (self.chair_hist_len + 1).min(cap);
    }

    fn chair_fresh(&self) -> bool {
        self.chair_age().is_some_and(|age| {
            !self.chair_est.is_stale() && age <= self.cfg.monitor.chair_max_age_s
        })
    }

    /// The range of the chair angles commanded from `age + monitor.chair_lag_s` to `age` before
    /// the last command (s; the last command is the newest entry of the ring, written this
    /// cycle before the monitor runs): where a chair that follows the command can have been
    /// when a frame `age` old was taken. Where the ring does not reach that far back (a new
    /// plan empties it), its oldest entry stands in; with an empty ring, the last command.
    fn commanded_chair_range(&self, age: f64) -> (f64, f64) {
        let len = self.chair_hist_len;
        if len == 0 {
            return (self.prev_chair_cmd, self.prev_chair_cmd);
        }
        let cap = self.chair_hist.len();
        // entry k back (1: the newest) was commanded k - 1 cycles before the last command
        let newest = ((age / self.dt).floor() as usize + 1).min(len);
        let oldest =
            (((age + self.cfg.monitor.chair_lag_s) / self.dt).ceil() as usize + 1).min(len);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in newest..=oldest {
            let c = self.chair_hist[(self.chair_hist_at + cap - k) % cap];
            lo = lo.min(c);
            hi = hi.max(c);
        }
        (lo, hi)
    }

    /// The chair estimate's age: its own (what the estimator says of its frame) plus the time
    /// since it arrived (s); `None` before the first.
    fn chair_age(&self) -> Option<f64> {
        let rx = self.chair_rx_cycle?;
        Some(self.chair_est.age + (self.cycle - rx) as f64 * self.dt)
    }

    /// Whether a plan request would carry a chair angle less settled than
    /// `monitor.request_chair_std`: no gripper holds a link the chair joint moves (the planner
    /// then takes the start's angle from the estimate alone) and the estimate is not fresh or
    /// not that precise.
    fn chair_unsettled(&self) -> bool {
        // the held grasps fix the start's angle only where the chair joint moves a held link
        // (a grasp of unknown kind, without a closure model, is taken as fixing it)
        let angle_held = (0..self.n_grippers).any(|g| {
            self.reports_holding(g)
                && self.request_grasp(g).is_none_or(|id| {
                    self.moves_with_chair
                        .get(id as usize)
                        .copied()
                        .unwrap_or(true)
                })
        });
        // a validated estimate's deviation is finite and at least 0
        let imprecise = self.chair_est.angle_std > self.cfg.monitor.request_chair_std;
        !angle_held && (!self.chair_fresh() || imprecise)
    }

    /// Whether gripper `g`'s latest reading says it holds something.
    fn reports_holding(&self, g: usize) -> bool {
        self.gripper_state
            .grippers()
            .get(g)
            .is_some_and(|r| r.is_holding())
    }

    /// The grasp a plan request says gripper `g` holds if it reports holding: the one the
    /// executed steps took, or the current grasp step's when it was stopped while its gripper
    /// closed ([`Self::make_request`]).
    fn request_grasp(&self, g: usize) -> Option<u32> {
        self.held.get(g).copied().flatten().or_else(|| {
            let st = self.plan.steps().get(self.step)?;
            (st.kind() == Some(StepKind::Grasp) && st.arm().map(usize::from) == Some(g))
                .then(|| st.grasp())
                .flatten()
        })
    }

    fn read_inputs(&mut self, inputs: &Inputs<'_>) {
        match inputs.joints {
            Some(js) if js.len() == self.n_robot && js.validate().is_ok() => {
                self.joints = *js;
                self.have_joints = true;
                self.joints_age = 0;
            }
            _ => self.joints_age = self.joints_age.saturating_add(1),
        }
        if let Some(g) = inputs.grippers {
            if g.validate().is_ok() {
                self.gripper_state = *g;
            }
        }
        if let Some(c) = inputs.chair {
            if c.validate().is_ok() {
                self.chair_est = *c;
                self.chair_rx_cycle = Some(self.cycle);
            }
        }
    }

    /// Copies the plan's joint ids and limits; checks it against the robot and the current
    /// command.
    fn check_plan(&mut self, plan: &Plan) -> Result<(), Rejection> {
        if plan.validate().is_err() {
            return Err(Rejection::Invalid);
        }
        if plan.steps().is_empty() {
            return Err(Rejection::Empty);
        }
        let ids = plan.joint_ids();
        if ids.iter().any(|&i| i as usize >= self.n_robot) {
            return Err(Rejection::UnknownJoint);
        }
        let first = plan.steps()[0].first_point as usize;
        let row0 = &plan.points[first];
        let mut d2 = 0.0;
        for (k, &id) in ids.iter().enumerate() {
            d2 += (row0[k] - self.cmd_q[id as usize]).powi(2);
        }
        if d2.sqrt() > self.cfg.start_tolerance {
            return Err(Rejection::StartMismatch);
        }
        Ok(())
    }

    fn take_plan(&mut self, slot: &mut Box<Plan>) {
        std::mem::swap(&mut self.plan, slot);
        // a chair step prepared ahead belongs to the plan it was prepared for
        self.plan_epoch += 1;
        self.chair_ahead = None;
        let ids = self.plan.joint_ids();
        let n = ids.len();
        self.bounds.n = n;
        for (k, &id) in ids.iter().enumerate() {
            let i = id as usize;
            self.joint_ids[k] = i;
            self.bounds.lower[k] = self.limits.lower[i];
            self.bounds.upper[k] = self.limits.upper[i];
            self.bounds.velocity[k] = self.limits.velocity[i];
            self.bounds.acceleration[k] = self.limits.acceleration[i];
            self.bounds.jerk[k] = self.limits.jerk[i];
        }
        if let Some(last) = self.plan.steps().last() {
            if self.state == State::Idle || self.state == State::Done {
                self.goal = last.chair_to;
            }
        }
        self.chair_cmd = self.plan.steps()[0].chair_from;
        // a new plan starts from the chair as estimated: the angles commanded before it are
        // not what the chair is expected to lag behind
        self.chair_hist_len = 0;
    }

    fn handle_plan(&mut self, slot: &mut Box<Plan>) {
        let accepting = matches!(self.state, State::Idle | State::Done | State::Replanning);
        if !accepting {
            return;
        }
        if self.state == State::Replanning && slot.request_id != self.request_id {
            let r = Reason::PlanRejected(Rejection::WrongRequest);
            self.push(Record::Transition(Transition {
                cycle: self.cycle,
                from: self.state,
                to: self.state,
                reason: r,
            }));
            return;
        }
        if slot.status() != Some(PlanStatus::Ok) {
            if self.state == State::Replanning {
                self.transition(State::Fault, Reason::PlanFailed(slot.status));
            }
            return;
        }
        match self.check_plan(slot) {
            Ok(()) => {
                self.take_plan(slot);
                self.held_at_measured = false;
                self.start_step(0, Reason::PlanAccepted);
            }
            Err(r) => {
                let to = if self.state == State::Replanning {
                    State::Fault
                } else {
                    self.state
                };
                self.transition(to, Reason::PlanRejected(r));
            }
        }
    }

    fn current_planned(&self) -> Row {
        let mut r = row();
        for (v, &i) in r.iter_mut().zip(&self.joint_ids[..self.bounds.n]) {
            *v = self.cmd_q[i];
        }
        r
    }

    fn step_rows(&self, s: usize) -> (usize, usize) {
        let st = &self.plan.steps()[s];
        (st.first_point as usize, st.point_count as usize)
    }

    fn prepare_free(&mut self, s: usize, carry: bool) -> Result<f64, PathError> {
        let (first, count) = self.step_rows(s);
        let mut start = self.current_planned();
        if carry && self.bounds.n < MAX_PLANNED_JOINTS {
            start[self.bounds.n] = self.chair_cmd;
        }
        let rows = &self.plan.points[first..first + count];
        // the path measures its start's own offset from the first row and keeps the rest of
        // the tube for its chords and corner blends
        self.free.prepare(
            &start,
            rows,
            &self.bounds,
            self.cfg.path_tolerance,
            &mut self.gen,
            carry,
        )
    }

    /// Whether the chair is being moved (a chair step's motion or its stop).
    fn moving_chair(&self) -> bool {
        self.active != Active::None
            && self.plan.steps()[self.step].kind() == Some(StepKind::MoveObject)
    }

    /// Starts preparing chair step `s`'s spline from the command (the rest follows over the
    /// cycles of the wait, [`Self::prepare_chair_some`]).
    fn begin_chair(&mut self, s: usize) -> Result<(), PathError> {
        let (first, count) = self.step_rows(s);
        let start = self.current_planned();
        let rows = &self.plan.points[first..first + count];
        // the spline starts at the command: the polyline from there is within the start's
        // own offset from the rows' (0 between the steps of a plan), and the spline gets what
        // that leaves of the tube, less a rounding margin
        let n = self.bounds.n;
        let offset = rows.first().map_or(0.0, |r| {
            r[..n]
                .iter()
                .zip(&start[..n])
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        });
        let tube = self.cfg.path_tolerance * (1.0 - 1e-6) - offset;
        self.chair.begin(&start, rows, &self.bounds, tube)
    }

    /// In the gripper wait of a grasp step whose next step moves the chair: begins that chair
    /// step's preparation (the first cycle) or does `chair_prep_units` more of it. The arms hold
    /// still at the grasp pose, so the chair step would begin from the same command; it takes
    /// over what was done ([`Self::take_chair_ahead`]).
    fn prepare_chair_ahead(&mut self) {
        let next = self.step + 1;
        let chair_next = self
            .plan
            .steps()
            .get(next)
            .is_some_and(|st| st.kind() == Some(StepKind::MoveObject));
        if !chair_next {
            return;
        }
        match self.chair_ahead {
            Some(a) if a.epoch == self.plan_epoch && a.step == next => {
                if a.failed || a.ready.is_some() {
                    return;
                }
                self.chair_prep_cycles += 1;
                let units = self.cfg.chair_prep_units;
                let r = self.chair.prepare_some(&self.bounds, &mut self.gen, units);
                if let Some(a) = self.chair_ahead.as_mut() {
                    match r {
                        Ok(ready) => a.ready = ready,
                        Err(_) => a.failed = true,
                    }
                }
            }
            _ => {
                let start = self.current_planned();
                let failed = self.begin_chair(next).is_err();
                self.chair_ahead = Some(ChairAhead {
                    epoch: self.plan_epoch,
                    step: next,
                    start,
                    ready: None,
                    failed,
                });
            }
        }
    }

    /// Chair step `s`'s preparation begun ahead, if it is this plan's, began from the command
    /// the step starts from and did not fail: `Some(ready)`, the spline's duration once it is
    /// ready (`None` while under way); `None` when the step begins its own preparation.
    fn take_chair_ahead(&mut self, s: usize) -> Option<Option<f64>> {
        let a = self.chair_ahead.take()?;
        let same = a.epoch == self.plan_epoch
            && a.step == s
            && !a.failed
            && a.start == self.current_planned();
        same.then_some(a.ready)
    }

    /// `chair_prep_units` more of the chair step's preparation: the path once it is ready.
    /// Where the spline would leave a joint's limits or the tube (rows at a joint limit), the
    /// step is straight segments between the rows instead, at rest at each corner, with the
    /// chair angle carried along (prepared at once).
    fn prepare_chair_some(&mut self) -> Result<Option<ChairReady>, PathError> {
        self.chair_prep_cycles += 1;
        let units = self.cfg.chair_prep_units;
        match self.chair.prepare_some(&self.bounds, &mut self.gen, units) {
            Ok(done) => Ok(done.map(ChairReady::Spline)),
            Err(PathError::LeavesLimits { .. } | PathError::LeavesTube { .. }) => self
                .prepare_free(self.step, true)
                .map(|d| Some(ChairReady::Chords(d))),
            Err(e) => Err(e),
        }
    }

    /// A chair step that cannot start yet: once it has waited `chair_wait_cycles` without a
    /// fresh estimate, it gives up and replans.
    fn wait_for_chair(&mut self, since: u64, tau: f64) {
        if !self.chair_fresh()
            && self.cycle - since >= u64::from(self.cfg.monitor.chair_wait_cycles)
        {
            self.diverge(Reason::StaleChairEstimate, tau);
        }
    }

    /// Enters step `s` (or `Done` after the last one) in this cycle.
    fn start_step(&mut self, s: usize, reason: Reason) {
        if s >= self.plan.steps().len() {
            self.active = Active::None;
            self.transition(State::Done, Reason::PlanDone);
            return;
        }
        self.step = s;
        self.step_cycle = self.cycle;
        self.tracking_count = 0;
        self.chair_count = 0;
        let st = self.plan.steps()[s];
        self.chair_cmd = st.chair_from;
        let kind = st.kind().unwrap_or(StepKind::MoveArm);
        let result = match kind {
            StepKind::Grasp | StepKind::MoveArm => self.prepare_free(s, false).map(|d| {
                self.phase = Phase::Free { t0: 0.0 };
                self.active = Active::Free;
                d + if kind == StepKind::Grasp {
                    self.cfg.gripper.settle_s
                } else {
                    0.0
                }
            }),
            StepKind::Release => {
                // open first; the back-off path is prepared when the gripper has settled
                self.phase = Phase::Gripper {
                    t0: 0.0,
                    close: false,
                };
                self.active = Active::None;
                if let Some(a) = st.arm() {
                    self.set_gripper(a as usize, false);
                }
                // the duration is completed once the path is prepared
                Ok(self.cfg.gripper.settle_s)
            }
            StepKind::MoveObject => {
                let ahead = self.take_chair_ahead(s);
                self.phase = Phase::WaitChair {
                    since: self.cycle,
                    ready: ahead.flatten().map(ChairReady::Spline),
                };
                self.active = Active::None;
                match ahead {
                    Some(_) => Ok(0.0),
                    None => self.begin_chair(s).map(|()| 0.0),
                }
            }
        };
        self.transition(State::Executing { step: s as u32 }, reason);
        match result {
            Ok(d) => self.planned_s = d,
            Err(e) => {
                self.path_error = Some(e);
                self.transition(State::Fault, Reason::BadPath);
            }
        }
    }

    fn set_gripper(&mut self, g: usize, close: bool) {
        if g < self.n_grippers {
            self.grip[g].opening = if close {
                self.cfg.gripper.closed
            } else {
                self.cfg.gripper.open
            };
        }
    }

    fn finish_step(&mut self) {
        let executed = (self.cycle - self.step_cycle) as f64 * self.dt;
        self.push(Record::StepEnd(StepEnd {
            cycle: self.cycle,
            step: self.step as u32,
            planned_s: self.planned_s,
            executed_s: executed,
        }));
        // progress, a grasp taken or let go or the chair moved: the replans in a row start
        // again. A `move_arm` step changes neither (a replan's connection steps, often a few
        // cycles long, would otherwise renew the count of a plan that stops at the same
        // chair step again and again)
        let kind = self.plan.steps().get(self.step).and_then(|s| s.kind());
        if kind != Some(StepKind::MoveArm) {
            self.replans = 0;
        }
        self.start_step(self.step + 1, Reason::StepDone);
    }

    /// Writes the planned joints of a setpoint into the robot command.
    fn command(&mut self, q: &Row, v: &Row, a: &Row) {
        for k in 0..self.bounds.n {
            let i = self.joint_ids[k];
            self.cmd_q[i] = q[k];
            self.cmd_v[i] = v[k];
            self.cmd_a[i] = a[k];
        }
    }

    fn hold(&mut self) {
        self.cmd_v[..self.n_robot].fill(0.0);
        self.cmd_a[..self.n_robot].fill(0.0);
    }

    /// Advances the current step by one cycle (at step time `tau`).
    fn advance(&mut self, tau: f64) {
        let st = self.plan.steps()[self.step];
        let kind = st.kind().unwrap_or(StepKind::MoveArm);
        let (mut q, mut v, mut a) = (row(), row(), row());
        match self.phase {
            Phase::Free { t0 } => {
                let done = self.free.eval(tau - t0, &mut q, &mut v, &mut a);
                self.command(&q, &v, &a);
                if kind == StepKind::MoveObject {
                    self.chair_cmd = self.free.carried();
                }
                if done {
                    let t_end = t0 + self.free.duration();
                    match kind {
                        StepKind::Grasp => {
                            self.active = Active::None;
                            if let Some(g) = st.arm() {
                                self.set_gripper(g as usize, true);
                            }
                            self.phase = Phase::Gripper {
                                t0: t_end,
                                close: true,
                            };
                            self.advance_gripper(tau, st);
                        }
                        _ => {
                            self.active = Active::None;
                            self.finish_step();
                        }
                    }
                }
            }
            Phase::Gripper { close, .. } => {
                self.hold();
                self.advance_gripper(tau, st);
                // still waiting for the fingers: the next chair step's preparation can begin
                let waiting = matches!(self.state, State::Executing { .. })
                    && matches!(self.phase, Phase::Gripper { .. });
                if close && waiting {
                    self.prepare_chair_ahead();
                }
            }
            // only a stop reopens a gripper; it never runs as a step
            Phase::Reopen { .. } => self.hold(),
            Phase::WaitChair { since, ready } => {
                self.hold();
                let ready = match ready {
                    Some(r) => r,
                    None => match self.prepare_chair_some() {
                        Ok(Some(r)) => {
                            self.phase = Phase::WaitChair {
                                since,
                                ready: Some(r),
                            };
                            r
                        }
                        Ok(None) => {
                            self.wait_for_chair(since, tau);
                            return;
                        }
                        Err(e) => {
                            self.path_error = Some(e);
                            self.transition(State::Fault, Reason::BadPath);
                            return;
                        }
                    },
                };
                if !self.chair_fresh() {
                    self.wait_for_chair(since, tau);
                    return;
                }
                match ready {
                    ChairReady::Spline(d) => {
                        self.planned_s = tau + d;
                        self.phase = Phase::Chair { t0: tau };
                        self.active = Active::Chair;
                    }
                    ChairReady::Chords(d) => {
                        self.chair_fallbacks += 1;
                        self.planned_s = tau + d;
                        self.phase = Phase::Free { t0: tau };
                        self.active = Active::Free;
                    }
                }
                self.advance(tau);
            }
            Phase::Chair { t0 } => {
                let mut theta = self.chair_cmd;
                let done = self
                    .chair
                    .eval(tau - t0, &mut q, &mut v, &mut a, &mut theta);
                self.command(&q, &v, &a);
                self.chair_cmd = theta;
                if done {
                    self.active = Active::None;
                    self.finish_step();
                }
            }
        }
    }

    fn advance_gripper(&mut self, tau: f64, st: ipc_types::PlanStep) {
        let Phase::Gripper { t0, close } = self.phase else {
            return;
        };
        if tau < t0 + self.cfg.gripper.settle_s {
            return;
        }
        let g = st.arm().map_or(usize::MAX, usize::from);
        let result = self.gripper_result(g, close);
        if result == GripperResult::Pending {
            // a gripper takes as long as its fingers need, which a fixed wait cannot know
            if tau >= t0 + self.cfg.gripper.timeout_s {
                self.hold();
                self.transition(State::Fault, Reason::GripperStuck);
            }
            return;
        }
        if close {
            if result == GripperResult::Empty {
                // open again and back off along the approach before asking for a new plan:
                // the planner certified that path with this gripper open, and its start (the
                // pre-grasp pose) is a state of this plan, which the planner joins without a
                // search
                if g < MAX_GRIPPERS {
                    self.set_gripper(g, false);
                }
                self.diverge(Reason::GraspEmpty, tau);
                self.phase = Phase::Reopen { t0: tau };
                return;
            }
            if g < MAX_GRIPPERS {
                self.held[g] = st.grasp();
            }
            self.finish_step();
        } else {
            if g < MAX_GRIPPERS {
                self.held[g] = None;
            }
            // the gripper is open: back off along the step's path, from now
            match self.prepare_free(self.step, false) {
                Ok(d) => {
                    self.planned_s = tau + d;
                    self.phase = Phase::Free { t0: tau };
                    self.active = Active::Free;
                    self.advance(tau);
                }
                Err(e) => {
                    self.path_error = Some(e);
                    self.transition(State::Fault, Reason::BadPath);
                }
            }
        }
    }

    /// A divergence: stop (or fault when the replans are used up).
    fn diverge(&mut self, reason: Reason, tau: f64) {
        self.stop_t0 = tau;
        let r = match self.active {
            Active::Free => {
                let t0 = match self.phase {
                    Phase::Free { t0 } => t0,
                    _ => 0.0,
                };
                self.free.begin_stop(tau - t0, &mut self.gen)
            }
            Active::Chair => {
                let t0 = match self.phase {
                    Phase::Chair { t0 } => t0,
                    _ => 0.0,
                };
                self.chair.begin_stop(tau - t0, &mut self.gen)
            }
            Active::None => Ok(()),
        };
        self.transition(State::Stopping, reason);
        if r.is_err() {
            self.hold();
            self.transition(State::Fault, Reason::BadPath);
        }
    }

    /// Whether a gripper has not yet reached what it was commanded: closed on something or on
    /// nothing, or open.
    fn gripper_moving(&self) -> bool {
        (0..self.n_grippers).any(|g| {
            let close = self.grip[g].opening == self.cfg.gripper.closed;
            self.gripper_result(g, close) == GripperResult::Pending
        })
    }

    /// What gripper `g`'s latest reading says about its command (`close` or open).
    fn gripper_result(&self, g: usize, close: bool) -> GripperResult {
        let Some(r) = self.gripper_state.grippers().get(g).copied() else {
            return GripperResult::Pending;
        };
        let c = &self.cfg.gripper;
        if close {
            if r.opening < c.empty_below {
                GripperResult::Empty
            } else if r.is_holding() {
                GripperResult::Holding
            } else {
                GripperResult::Pending
            }
        } else if !r.is_holding() && r.opening >= c.open - c.open_within {
            GripperResult::Open
        } else {
            GripperResult::Pending
        }
    }

    /// Starts the back-off of a grasp that closed on nothing: the rows of the grasp's approach
    /// reversed, from the grasp pose back to the pre-grasp pose, where the planner can join
    /// the plan it made again without a search. Where the plan does not state the approach
    /// (`PlanStep::approach_points` 0), the step's whole path reversed, back to where the step
    /// began. Either way a certified path, and its end a state of the plan.
    fn begin_back_off(&mut self, tau: f64) {
        let (first, count) = self.step_rows(self.step);
        let from = first + self.plan.steps()[self.step].approach_start().unwrap_or(0);
        self.back_off.clear();
        self.back_off
            .extend(self.plan.points[from..first + count].iter().rev());
        match self.prepare_back_off() {
            Ok(_) => {
                self.phase = Phase::Free { t0: tau };
                self.active = Active::Free;
            }
            Err(e) => {
                self.path_error = Some(e);
                self.hold();
                self.transition(State::Fault, Reason::BadPath);
            }
        }
    }

    /// Prepares the free path from the current command through the rows in `back_off`
    /// (allocation-free).
    fn prepare_back_off(&mut self) -> Result<f64, PathError> {
        let start = self.current_planned();
        self.free.prepare(
            &start,
            &self.back_off,
            &self.bounds,
            self.cfg.path_tolerance,
            &mut self.gen,
            false,
        )
    }

    fn advance_stop(&mut self, tau: f64) {
        let (mut q, mut v, mut a) = (row(), row(), row());
        let done = match (self.active, self.phase) {
            (Active::Free, Phase::Free { t0 }) => {
                let d = self.free.eval(tau - t0, &mut q, &mut v, &mut a);
                self.command(&q, &v, &a);
                if self.moving_chair() {
                    self.chair_cmd = self.free.carried();
                }
                d
            }
            (Active::Chair, Phase::Chair { t0 }) => {
                let mut theta = self.chair_cmd;
                let d = self
                    .chair
                    .eval(tau - t0, &mut q, &mut v, &mut a, &mut theta);
                self.command(&q, &v, &a);
                self.chair_cmd = theta;
                d
            }
            (Active::None, Phase::Reopen { t0 }) => {
                self.hold();
                if tau >= t0 + self.cfg.gripper.settle_s {
                    let g = self.plan.steps()[self.step]
                        .arm()
                        .map_or(usize::MAX, usize::from);
                    if self.gripper_result(g, false) == GripperResult::Open {
                        self.begin_back_off(tau);
                    } else if tau >= t0 + self.cfg.gripper.timeout_s {
                        self.transition(State::Fault, Reason::GripperStuck);
                        return;
                    }
                }
                false
            }
            _ => {
                self.hold();
                true
            }
        };
        if !done {
            return;
        }
        self.active = Active::None;
        self.hold();
        // a stop that ends while the joint state is still silent replans like any other: the
        // request waits for the stream to come back (`joint_state_recovery_cycles`), since it
        // carries the measured joints
        if !self.have_joints {
            self.transition(State::Fault, Reason::StaleJointState);
        } else if self.planner_lost {
            self.transition(State::Fault, Reason::PlannerLost);
        } else if self.replans >= self.cfg.max_replans
            || self.replans_per_goal >= self.cfg.max_replans_per_goal
        {
            self.transition(State::Fault, Reason::AttemptsExhausted);
        } else {
            self.replans += 1;
            self.replans_per_goal += 1;
            self.pending_request = true;
            self.replan_since = self.cycle;
            self.transition(State::Replanning, Reason::StopComplete);
        }
    }

    /// Whether the measured joints (fresh this cycle) are at the held command: within half the
    /// start tolerance (joint space, Euclidean), so that the new plan, which starts from the
    /// measured joints the request carries, starts within `start_tolerance` of the command it
    /// is handed over at (and the tube its first step keeps is the one the planner certified).
    fn settled(&self) -> bool {
        let d2: f64 = (0..self.n_robot)
            .map(|i| (self.joints.positions[i] - self.cmd_q[i]).powi(2))
            .sum();
        self.joints_age == 0 && d2.sqrt() <= 0.5 * self.cfg.start_tolerance
    }

    /// Whether every measured planned joint (fresh this cycle) is slower than
    /// `monitor.rest_velocity`.
    fn measured_at_rest(&self) -> bool {
        self.joints_age == 0
            && self.joint_ids[..self.bounds.n]
                .iter()
                .all(|&i| self.joints.velocities[i].abs() < self.cfg.monitor.rest_velocity)
    }

    /// Begins moving the command from where it is held to the measured planned joints, on a
    /// straight line with a jerk-limited profile within the joints' limits ([`FreePath`], one
    /// chord): the arm is there already, so the command comes to the arm, not the arm to a
    /// new place. Measured joints outside the joint limits are taken at the nearest limit.
    fn begin_hold_move(&mut self) {
        let mut to = [0.0; PLAN_ROW_LEN];
        for (k, &i) in self.joint_ids[..self.bounds.n].iter().enumerate() {
            to[k] = self.joints.positions[i].clamp(self.bounds.lower[k], self.bounds.upper[k]);
        }
        self.back_off.clear();
        self.back_off.push(to);
        match self.prepare_back_off() {
            Ok(_) => {
                self.held_at_measured = true;
                self.holds_at_measured += 1;
                self.hold_move = Some(self.cycle);
                self.transition(State::Replanning, Reason::HoldAtMeasured);
                self.advance_hold_move();
            }
            Err(e) => {
                self.path_error = Some(e);
                self.pending_request = false;
                self.hold();
                self.transition(State::Fault, Reason::BadPath);
            }
        }
    }

    /// One cycle of the move to the measured joints; at its end the arms hold there and the
    /// request waits `settle_cycles` again for the joints to settle.
    fn advance_hold_move(&mut self) {
        let Some(c0) = self.hold_move else {
            return;
        };
        let (mut q, mut v, mut a) = (row(), row(), row());
        let done = self
            .free
            .eval((self.cycle - c0) as f64 * self.dt, &mut q, &mut v, &mut a);
        self.command(&q, &v, &a);
        if done {
            self.hold_move = None;
            self.hold();
            self.replan_since = self.cycle;
            if self.planner_lost {
                self.pending_request = false;
                self.transition(State::Fault, Reason::PlannerLost);
            }
        }
    }

    fn make_request(&mut self, out: &mut Outputs) {
        self.request_id += 1;
        self.requested += 1;
        let mut stance = [NO_GRASP; MAX_GRIPPERS];
        for (g, s) in stance.iter_mut().enumerate().take(self.n_grippers) {
            // a grasp counts as held only if the gripper still reports holding
            if !self.reports_holding(g) {
                continue;
            }
            // a grasp step stopped while its gripper closed: the fingers went on closing (the
            // stop holds the arms, not a gripper command; the request waited for them to
            // stop), and a gripper that now reports holding holds that step's grasp, at the
            // grasp pose the approach reached
            if self.held[g].is_none() {
                self.held[g] = self.request_grasp(g);
            }
            if let Some(id) = self.held[g] {
                *s = id;
            }
        }
        let r = &mut out.request;
        r.header.stamp = self.cycle as f64 * self.dt;
        r.request_id = self.request_id;
        r.goal_angle = self.goal;
        r.robot = self.joints;
        r.grippers = self.gripper_state;
        r.chair = self.chair_est;
        r.stance = stance;
        out.request_ready = true;
    }

    fn monitor(&mut self, tau: f64) {
        let m = self.cfg.monitor;
        if self.joints_age >= m.joint_state_timeout_cycles {
            self.diverge(Reason::StaleJointState, tau);
            return;
        }
        // tracking: the measured joints against the command the plant was given last cycle
        let mut err = 0.0f64;
        if self.joints_age == 0 {
            for i in 0..self.n_robot {
                err = err.max((self.joints.positions[i] - self.prev_q[i]).abs());
            }
            self.tracking_count = if err > m.tracking_error {
                self.tracking_count + 1
            } else {
                0
            };
        }
        self.tracking_error = err;
        if self.tracking_count >= m.tracking_cycles {
            self.diverge(Reason::TrackingError, tau);
            return;
        }
        // chair: the estimate against the angles the plan commanded over the lag window
        // before its frame (a chair that follows the command is seen late by the camera, the
        // estimator and the plant, and the estimate says how old its frame is: the angles
        // commanded since then say nothing of where the chair was; at rest the window is one
        // angle)
        self.chair_error = 0.0;
        if self.chair_fresh() {
            let (lo, hi) = self.commanded_chair_range(self.chair_age().unwrap_or(0.0));
            let a = self.chair_est.angle;
            let e = (lo - a).max(a - hi).max(0.0);
            self.chair_error = e;
            self.chair_count = if e > m.chair_error {
                self.chair_count + 1
            } else {
                0
            };
            if self.chair_count >= m.chair_cycles {
                let in_chair_step = self.moving_chair();
                self.diverge(
                    if in_chair_step {
                        Reason::ChairNotFollowing
                    } else {
                        Reason::ChairMoved
                    },
                    tau,
                );
            }
        }
    }

    /// One control cycle. Allocation-free.
    pub fn cycle(&mut self, inputs: Inputs<'_>, out: &mut Outputs) {
        out.request_ready = false;
        let Inputs {
            joints,
            grippers,
            chair,
            plan,
        } = inputs;
        self.read_inputs(&Inputs {
            joints,
            grippers,
            chair,
            plan: None,
        });
        self.prev_q = self.cmd_q;
        self.prev_chair_cmd = self.chair_cmd;
        self.remember_chair_cmd();
        if let Some(slot) = plan {
            self.handle_plan(slot);
        }
        let tau = (self.cycle - self.step_cycle) as f64 * self.dt;
        if self.planner_lost {
            match self.state {
                State::Executing { .. } => self.diverge(Reason::PlannerLost, tau),
                // a move to the measured joints ends first, like a stop
                State::Replanning if self.hold_move.is_some() => {}
                State::Idle | State::Replanning => {
                    self.pending_request = false;
                    self.transition(State::Fault, Reason::PlannerLost);
                }
                // a stop under way ends in the fault; a finished plan stays finished
                State::Stopping | State::Done | State::Fault => {}
            }
        }
        match self.state {
            State::Executing { .. } => {
                self.monitor(tau);
                if matches!(self.state, State::Executing { .. }) {
                    self.advance(tau);
                }
                // a stop begun this cycle gives this cycle's command already
                if self.state == State::Stopping {
                    self.advance_stop(tau);
                }
            }
            // a stale joint state does not interrupt a stop; the fault is decided at its end
            State::Stopping => self.advance_stop(tau),
            State::Replanning if self.hold_move.is_some() => self.advance_hold_move(),
            State::Idle | State::Done | State::Replanning | State::Fault => self.hold(),
        }
        if self.pending_request && self.state != State::Fault {
            if self.hold_move.is_some() {
                // the move to the measured joints ends first, as a stop does (a joint state
                // that goes silent meanwhile is judged after it)
            } else if !self.have_joints {
                // a request carries the measured state: none has come yet (at start-up)
                if self.joints_age >= self.cfg.monitor.joint_state_timeout_cycles {
                    self.pending_request = false;
                    self.transition(State::Fault, Reason::StaleJointState);
                }
            } else if self.joints_age >= self.cfg.monitor.joint_state_timeout_cycles {
                // the joint state went silent (the stop that led here held the arms at its
                // end): wait for it, the arms held, up to the recovery time
                let waited = self.cycle - self.replan_since;
                if waited >= u64::from(self.cfg.monitor.joint_state_recovery_cycles) {
                    self.pending_request = false;
                    self.transition(State::Fault, Reason::StaleJointState);
                }
            } else if self.state == State::Replanning && !self.settled() {
                // plan from a state at rest: wait for the joints to reach the held command;
                // an arm at rest short of it is held where it is, once. Judged on a joint
                // state of this cycle: one a cycle or two late (a busy simulator or driver)
                // says nothing new, and the wait goes on until a fresh one comes (a state
                // silent for longer is the branch above)
                if self.cycle - self.replan_since >= u64::from(self.cfg.monitor.settle_cycles)
                    && self.joints_age == 0
                {
                    if self.held_at_measured || !self.measured_at_rest() {
                        self.pending_request = false;
                        self.transition(State::Fault, Reason::NotSettled);
                    } else {
                        self.begin_hold_move();
                    }
                }
            } else if self.state == State::Replanning && self.gripper_moving() {
                // nor from fingers still on their way: a grasp stopped while its gripper closed
                // is held or empty only when the fingers stop (the stop holds the arms, not the
                // fingers), and the request says which
                let waited = (self.cycle - self.replan_since) as f64 * self.dt;
                if waited >= self.cfg.gripper.timeout_s {
                    self.pending_request = false;
                    self.transition(State::Fault, Reason::GripperStuck);
                }
            } else if self.chair_unsettled()
                && self.cycle - self.replan_since
                    < u64::from(self.cfg.monitor.request_chair_wait_cycles)
            {
                // nor from a chair angle of a few frames (the first request, a knocked chair):
                // the plan is certified at the angle the request carries
                self.chair_settle_waits += 1;
            } else {
                if self.chair_unsettled() {
                    self.unsettled_requests += 1;
                }
                self.pending_request = false;
                if self.state != State::Replanning {
                    self.transition(State::Replanning, Reason::Start);
                }
                self.make_request(out);
            }
        }
        self.closure();
        self.write_outputs(out);
        let rec = CycleRecord {
            cycle: self.cycle,
            state: self.state,
            tracking_error: self.tracking_error,
            chair_error: self.chair_error,
            chair_angle: self.chair_cmd,
            closure_error: self.closure_error,
        };
        self.push(Record::Cycle(rec));
        self.cycle += 1;
    }

    fn closure(&mut self) {
        self.closure_error = [0.0; MAX_GRIPPERS];
        if let Some(c) = self.closure.as_mut() {
            if self.held.iter().any(Option::is_some) {
                c.errors(
                    &self.cmd_q[..self.n_robot],
                    self.chair_cmd,
                    &self.held[..self.n_grippers],
                    &mut self.closure_error[..self.n_grippers],
                );
            }
        }
        for &e in &self.closure_error[..self.n_grippers] {
            self.closure_error_max = self.closure_error_max.max(e);
        }
    }

    fn write_outputs(&mut self, out: &mut Outputs) {
        let stamp = self.cycle as f64 * self.dt;
        let n = self.n_robot;
        let j = &mut out.joints;
        j.header.stamp = stamp;
        j.count = n as u32;
        j.positions[..n].copy_from_slice(&self.cmd_q[..n]);
        j.velocities[..n].copy_from_slice(&self.cmd_v[..n]);
        j.accelerations[..n].copy_from_slice(&self.cmd_a[..n]);
        let g = &mut out.grippers;
        g.header.stamp = stamp;
        g.count = self.n_grippers as u32;
        g.grippers[..self.n_grippers].copy_from_slice(&self.grip[..self.n_grippers]);
        let s = &mut out.status;
        s.header.stamp = stamp;
        s.plan_request_id = self.request_id;
        s.state = self.state.wire() as u8;
        s.divergence = self.last_divergence as u8;
        let steps = self.plan.steps().len();
        s.step_count = steps as u32;
        s.step_index = match self.state {
            State::Executing { step } => step,
            State::Done => steps as u32,
            _ => (self.step as u32).min(steps as u32),
        };
        s.progress = if steps == 0 {
            0.0
        } else {
            (f64::from(s.step_index) / steps as f64).clamp(0.0, 1.0)
        };
        s.tracking_error = self.tracking_error;
        s.chair_error = self.chair_error;
        s.plans_requested = self.requested;
        s.timing.period = self.dt;
    }

    /// The chair angle the command holds (the plan's expected angle now).
    pub fn chair_command(&self) -> f64 {
        self.chair_cmd
    }
}
