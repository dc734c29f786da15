//! The `executor` process: the [`Executor`] on a [`FixedRateLoop`] of the monotonic clock,
//! wired to iceoryx2.
//!
//! Where it sits: every cycle it takes the newest [`JointState`] and [`GripperState`] that
//! arrived (never waiting: it polls its subscribers), the newest [`ChairEstimate`] and the
//! newest [`Plan`] that threads beside the loop received ([`EstimateLink`], [`PlanLink`]),
//! runs [`Executor::cycle`], and
//! publishes the [`JointCommand`] and [`GripperCommand`]; a [`PlanRequest`] when the state
//! machine asks for one (handed to the same thread, which publishes it and wakes the planner's
//! WaitSet: the cycle makes no system call), and [`ExecutorStatus`] every
//! [`NodeConfig::status_every`] cycles and on each state change.
//! Telemetry leaves the loop through the lock-free queue and a drain thread logs it.
//!
//! Start-up: it holds the measured joints until the first joint state came, a fresh chair
//! estimate came and a planner is there (subscribed to the requests and publishing plans,
//! [`Ports::planner_present`]); then it asks for a plan to the goal. A planner that leaves (a
//! killed one's ports are removed by the [`DeadNodeSweeper`] beside the loop) is reported lost
//! to the machine at any time: a plan under way is stopped on its path and the machine faults
//! at rest ([`Executor::report_planner_lost`]). A planner that stays but does not answer within
//! [`NodeConfig::plan_timeout`] (hung) is answered for it with `TimedOut`: the machine faults,
//! with the arms already at rest (a request goes out only after a stop). The loop ends with
//! the goal reached ([`Outcome::Done`]), a fault, a signal, or `duration`.
//!
//! The cycle ([`Ports::cycle`]) does not allocate: messages are copied into buffers made at
//! start-up (a plan is received by the link's thread into one of its boxed messages, and the
//! cycle swaps that box with the executor's), samples are loaned from shared memory, and
//! nothing is logged inside it (counts are kept and reported).

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use ipc_types::{
    open_event_service, open_service, process_node, ChairEstimate, ExecutorStatus, GripperCommand,
    GripperState, JointCommand, JointState, Message, MessagePublisher, MessageSubscriber, Plan,
    PlanRequest, PlanStatus, ServiceNames, Topic, TransportError,
};
use model::RobotModel;
use serde::Serialize;
use thiserror::Error;

use crate::clock::MonotonicClock;
use crate::closure::ClosureModel;
use crate::config::{ConfigError, ExecutorConfig};
use crate::machine::{Executor, Inputs, Outputs, State};
use crate::record::{CycleGrid, ExecutorRecorder, LatenessHistogram};
use crate::telemetry::{self, Drain, Record};
use crate::timing::FixedRateLoop;

/// Settings of the `executor` process loop.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Instance prefix of the service names.
    pub instance: String,
    /// The goal chair angle (rad).
    pub goal: f64,
    /// A plan request unanswered this long, with the planner still subscribed, means it hung:
    /// the request is answered `TimedOut` for it and the machine faults.
    pub plan_timeout: Duration,
    /// How often a thread beside the loop removes what dead processes left behind, their
    /// ports included; a killed planner is noticed within this (see [`DeadNodeSweeper`]).
    pub sweep_period: Duration,
    /// Longest wait at start-up for the joint state, a fresh chair estimate and the planner.
    pub startup_timeout: Duration,
    /// Status every this many cycles (and on every state change).
    pub status_every: u64,
    /// Stop after this much wall time; `None` runs until the goal, a fault or a signal.
    pub duration: Option<Duration>,
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The plan reached the goal.
    Done,
    /// The state machine faulted (replanning failed, attempts exhausted, a dead planner, ...).
    Fault,
    /// SIGINT or SIGTERM.
    Signal,
    /// `duration` passed.
    Duration,
    /// Start-up did not complete within its timeout (no joint state, estimate or planner).
    StartupTimeout,
}

/// One state change, for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransitionLine {
    /// Cycle.
    pub cycle: u64,
    /// From state.
    pub from: String,
    /// To state.
    pub to: String,
    /// Why.
    pub reason: String,
    /// The step being executed when it happened (0-based), if one was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<u32>,
    /// The divergence the reason is (its [`ipc_types::DivergenceKind::name`]), if it is one:
    /// the executor stops and replans or gives up. Launchers take the run's stops from these
    /// lines, as a status stream read late can skip a stop that lasted a few cycles.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub divergence: Option<&'static str>,
}

/// What the run did (printed as the process's JSON report line).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeReport {
    /// How it ended.
    pub outcome: Outcome,
    /// The executor's last state.
    pub state: String,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose work ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after overruns.
    pub missed: u64,
    /// Largest wake-up lateness (us).
    pub max_lateness_us: f64,
    /// Mean wake-up lateness (us).
    pub mean_lateness_us: f64,
    /// Mean work of a cycle, from its wake-up to the next wait (us).
    pub mean_work_us: f64,
    /// Longest work of a cycle (us).
    pub max_work_us: f64,
    /// The cycle whose work was the longest (its number, as the transitions count cycles).
    pub max_work_cycle: u64,
    /// Requests of the loop thread served by the block pools ([`crate::rt_alloc`]).
    pub pool_served: u64,
    /// Requests of the loop thread no pool could take (served by the system allocator).
    pub pool_fallbacks: u64,
    /// The largest of those requests (bytes; 0 without one).
    pub pool_largest_fallback: u64,
    /// Plan requests sent.
    pub plans_requested: u64,
    /// Plans received (any status).
    pub plans_received: u64,
    /// Plans the executor answered itself with `TimedOut` (planner dead or gone).
    pub planner_timeouts: u64,
    /// Plan requests that never left: the link's queue was full, or publishing failed (each
    /// logged by the link's thread); the plan timeout answers them.
    pub requests_not_sent: u64,
    /// Received messages dropped because they failed validation (all topics).
    pub rejected_messages: u64,
    /// Received messages lost (gaps in sequence numbers, all topics).
    pub lost_messages: u64,
    /// Telemetry records dropped because the queue was full.
    pub telemetry_dropped: u64,
    /// Cycles plan requests waited for a settled chair estimate
    /// ([`crate::config::MonitorConfig::request_chair_std`]).
    pub chair_settle_waits: u64,
    /// Plan requests sent without one, after the wait ran out.
    pub unsettled_requests: u32,
    /// Times a stopped arm that came to rest short of its command was held where it is
    /// ([`crate::Reason::HoldAtMeasured`]).
    pub holds_at_measured: u32,
    /// The largest closure error of any cycle (m): a holding gripper's commanded tool frame
    /// against its grasp at the commanded chair angle ([`crate::Executor::closure_error_max`]).
    pub closure_error_max_m: f64,
    /// Every state change with its reason.
    pub transitions: Vec<TransitionLine>,
    /// How long without a joint state stops the robot (s): `monitor.joint_state_timeout_cycles`
    /// cycles of the period (a `StaleJointState` divergence).
    pub joint_state_timeout_s: f64,
    /// Real-time set-up applied, and what was skipped.
    pub rt_applied: Vec<String>,
    /// Real-time set-up warnings.
    pub rt_warnings: Vec<String>,
    /// Whether a planner was there when the loop started ([`Ports::connect_before_loop`]; one
    /// that comes later is met by the plan link's thread, not by a cycle).
    pub planner_connected_before_loop: bool,
    /// Why the recording (`--record`) is incomplete, if it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_error: Option<String>,
}

/// Why the executor process stopped with an error.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The instance prefix is not a valid service name prefix.
    #[error("--instance: {0}")]
    Names(#[from] ipc_types::NameError),
    /// The executor's configuration or the models do not fit.
    #[error("config: {0}")]
    Config(#[from] ConfigError),
    /// Opening, publishing or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The telemetry thread could not start.
    #[error("telemetry thread: {0}")]
    Telemetry(std::io::Error),
    /// The dead-node sweeper thread could not start.
    #[error("dead-node sweeper thread: {0}")]
    Sweeper(std::io::Error),
    /// The plan link thread (plan requests out, plans in) could not start (the message says
    /// why).
    #[error("plan link thread: {0}")]
    PlanLink(String),
    /// The chair estimates' thread could not start (the message says why).
    #[error("chair estimate link thread: {0}")]
    EstimateLink(String),
    /// The recording file could not be created (the message names it).
    #[error("{0}")]
    Record(String),
}

/// The models the executor runs with.
#[derive(Debug, Clone)]
pub struct Models {
    /// The robot (joint order, URDF limits).
    pub robot: RobotModel,
    /// Grippers (the scene's arms).
    pub grippers: usize,
    /// The closed-chain closure model.
    pub closure: Option<ClosureModel>,
    /// The opening a free gripper is opened to (m): the scene's `max_opening` of its arms, the
    /// opening the planner and its validator check a free hand's fingers at. The executor
    /// process sets [`crate::GripperConfig::open`] to it; a configured opening of its own left
    /// the simulated fingers 5 mm less open than the planner had certified them, and a
    /// transfer whose commanded path cleared the chair's back with them at 0.09 m touched it at
    /// 0.085 m (`docs/EXECUTOR.md`, "Open is the scene's opening").
    pub open_opening: f64,
    /// Joint state entries the executor does not command: the grippers' driving joints, which
    /// follow `GripperCommand`s and are reported by `GripperState`. The node shows the
    /// executor its own command for them, so that a closing gripper is no tracking error.
    pub gripper_joints: Vec<usize>,
}

/// The one opening every free gripper is opened to: the arms' `max_opening`, which must agree
/// (the executor commands one opening to open any gripper, [`crate::GripperConfig::open`]).
pub fn free_opening<'a>(
    arms: impl IntoIterator<Item = &'a model::arms::ArmSpec>,
) -> Result<f64, String> {
    let mut arms = arms.into_iter();
    let Some(first) = arms.next() else {
        return Err("the scene describes no arms ([[robot.arms]])".into());
    };
    match arms.find(|a| a.max_opening != first.max_opening) {
        Some(other) => Err(format!(
            "arms `{}` and `{}` open to {} m and {} m (max_opening): the executor opens every \
             gripper to one opening",
            first.name, other.name, first.max_opening, other.max_opening
        )),
        None => Ok(first.max_opening),
    }
}

/// Copies `src` into `dst` (both `Pod`, no stack temporary even for a `Plan`).
fn copy_into<T: Message>(dst: &mut T, src: &T) {
    bytemuck::bytes_of_mut(dst).copy_from_slice(bytemuck::bytes_of(src));
}

/// Newest valid sample of `sub` copied into `into`; whether one came. Invalid ones are
/// counted by the subscriber.
fn newest<T: Message>(
    sub: &mut MessageSubscriber<ipc::Service, T>,
    into: &mut T,
) -> Result<bool, TransportError> {
    let mut got = false;
    loop {
        match sub.receive() {
            Ok(Some(sample)) => {
                copy_into(into, sample.payload());
                got = true;
            }
            Ok(None) => return Ok(got),
            Err(TransportError::InvalidIncoming { .. }) => {}
            Err(e) => return Err(e),
        }
    }
}

/// The executor's ports and receive buffers; [`Ports::cycle`] is one control cycle.
pub struct Ports {
    joints: MessageSubscriber<ipc::Service, JointState>,
    grippers: MessageSubscriber<ipc::Service, GripperState>,
    /// Receives the chair estimates from its own thread.
    estimates: EstimateLink,
    plan_service: PortFactory<ipc::Service, Plan, ()>,
    joint_cmd: MessagePublisher<ipc::Service, JointCommand>,
    gripper_cmd: MessagePublisher<ipc::Service, GripperCommand>,
    /// Sends the requests, wakes the planner and receives the plans, from its own thread.
    link: PlanLink,
    request_service: PortFactory<ipc::Service, PlanRequest, ()>,
    status: MessagePublisher<ipc::Service, ExecutorStatus>,
    js: JointState,
    gs: GripperState,
    ce: ChairEstimate,
    plan: Box<Plan>,
    out: Outputs,
    gripper_joints: [usize; ipc_types::capacity::MAX_GRIPPERS],
    n_gripper_joints: usize,
    last_state: Option<State>,
    request_sent: Option<(Instant, u64)>,
    planner_subscribed: bool,
    first_pending: bool,
    timing: ipc_types::CycleStats,
    /// Plan requests sent.
    pub plans_requested: u64,
    /// Plans received.
    pub plans_received: u64,
    /// Plans answered `TimedOut` for a dead planner.
    pub planner_timeouts: u64,
    /// Plan requests not handed to the link (its queue full).
    pub requests_dropped: u64,
}

impl std::fmt::Debug for Ports {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ports")
            .field("plans_requested", &self.plans_requested)
            .finish_non_exhaustive()
    }
}

impl Ports {
    /// Opens every service of the executor on `node`.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        gripper_joints: &[usize],
    ) -> Result<Ports, NodeError> {
        let mut gj = [0; ipc_types::capacity::MAX_GRIPPERS];
        let n_gripper_joints = gripper_joints.len().min(gj.len());
        gj[..n_gripper_joints].copy_from_slice(&gripper_joints[..n_gripper_joints]);
        let request_service = open_service::<_, PlanRequest>(node, names)?;
        let plan_service = open_service::<_, Plan>(node, names)?;
        Ok(Ports {
            joints: MessageSubscriber::new(&open_service::<_, JointState>(node, names)?)?,
            grippers: MessageSubscriber::new(&open_service::<_, GripperState>(node, names)?)?,
            estimates: EstimateLink::spawn(names, ESTIMATE_LINK_POLL)?,
            plan_service,
            joint_cmd: MessagePublisher::new(&open_service::<_, JointCommand>(node, names)?)?,
            gripper_cmd: MessagePublisher::new(&open_service::<_, GripperCommand>(node, names)?)?,
            link: PlanLink::spawn(names, PLAN_LINK_POLL, PLAN_LINK_IDLE_POLL)?,
            request_service,
            status: MessagePublisher::new(&open_service::<_, ExecutorStatus>(node, names)?)?,
            js: JointState::default(),
            gs: GripperState::default(),
            ce: ChairEstimate::default(),
            plan: Plan::new_boxed(),
            out: Outputs::default(),
            gripper_joints: gj,
            n_gripper_joints,
            last_state: None,
            request_sent: None,
            planner_subscribed: false,
            first_pending: false,
            timing: ipc_types::CycleStats::default(),
            plans_requested: 0,
            plans_received: 0,
            planner_timeouts: 0,
            requests_dropped: 0,
        })
    }

    /// Waits (polling at `period`) for the first joint state; `None` after `timeout`.
    pub fn first_joint_state(
        &mut self,
        timeout: Duration,
        period: Duration,
    ) -> Result<Option<JointState>, NodeError> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if newest(&mut self.joints, &mut self.js)? {
                // the first cycle hands this state to the machine as new
                self.first_pending = true;
                return Ok(Some(self.js));
            }
            std::thread::sleep(period);
        }
        Ok(None)
    }

    /// Before the loop: waits (polling at `period`) up to `timeout` for a planner
    /// ([`Ports::planner_present`]), then connects the cycle's subscribers (joint and gripper
    /// states) to their publishers now ([`MessageSubscriber::update_connections`]), so
    /// that no cycle maps a peer's memory (with `mlockall(MCL_FUTURE)` a segment is populated
    /// and locked as it is mapped, milliseconds). Returns whether the planner was there. The
    /// planner's ports are met by the [`PlanLink`]'s thread whenever the planner comes, before
    /// the loop or after it (restarted, or late), and an estimator's by the
    /// [`EstimateLink`]'s; a publisher of joint or gripper states that appears after the loop
    /// started is still connected in the cycle that first meets it.
    pub fn connect_before_loop(
        &mut self,
        timeout: Duration,
        period: Duration,
    ) -> Result<bool, NodeError> {
        let t0 = Instant::now();
        while !self.planner_present() && t0.elapsed() < timeout {
            std::thread::sleep(period);
        }
        self.joints.update_connections()?;
        self.grippers.update_connections()?;
        Ok(self.planner_present())
    }

    /// The loop's timing, reported in the next status messages (their `timing`).
    pub fn set_timing(&mut self, timing: ipc_types::CycleStats) {
        self.timing = timing;
    }

    /// Whether a planner is there: a process that subscribes to the requests and publishes
    /// plans. A subscriber to the requests alone (a logger, a test's watcher) is not one:
    /// requests have no history, so a request sent while only it listens never reaches a
    /// planner that subscribes later, and the plan timeout ends the run in a fault. The
    /// planner subscribes to the requests before it creates its plan publisher, so a plan
    /// publisher means its subscription is there; when it dies, both go.
    pub fn planner_present(&self) -> bool {
        self.request_service
            .dynamic_config()
            .number_of_subscribers()
            > 0
            && self.plan_service.dynamic_config().number_of_publishers() > 0
    }

    /// Whether the newest chair estimate received is fresh (not flagged stale).
    pub fn chair_fresh(&self) -> bool {
        self.ce.age.is_finite() && !self.ce.is_stale()
    }

    /// One control cycle: newest inputs in, the executor's cycle, commands (and a request, a
    /// status) out. `status_every` as in [`NodeConfig`]; `plan_timeout` decides a dead
    /// planner. Allocation-free.
    pub fn cycle(
        &mut self,
        exec: &mut Executor,
        cycle: u64,
        status_every: u64,
        plan_timeout: Duration,
    ) -> Result<(), TransportError> {
        let js = newest(&mut self.joints, &mut self.js)? || std::mem::take(&mut self.first_pending);
        if js && cycle > 0 {
            // the gripper joints as commanded (see `Models::gripper_joints`)
            for &i in &self.gripper_joints[..self.n_gripper_joints] {
                if i < self.js.len() {
                    self.js.positions[i] = self.out.joints.positions[i];
                    self.js.velocities[i] = 0.0;
                }
            }
        }
        let gs = newest(&mut self.grippers, &mut self.gs)?;
        // the newest estimate the link's thread received: a copy out of a lock-free slot
        let ce = match self.estimates.take() {
            Some(e) => {
                self.ce = e;
                true
            }
            None => false,
        };
        // a plan the link's thread received and validated: only its buffer changes hands
        let mut received = self.link.take_plan();
        let mut plan_in = received.is_some();
        // A planner that subscribed and is now gone died (the sweeper removes a dead process's
        // ports within its period) or left: the machine stops what it does and faults.
        if self.planner_present() {
            self.planner_subscribed = true;
        } else if self.planner_subscribed && !exec.planner_lost() {
            exec.report_planner_lost();
        }
        if plan_in {
            self.plans_received += 1;
            self.request_sent = None;
        }
        if exec.state() == State::Replanning {
            if let Some((sent, id)) = self.request_sent {
                // a planner that is gone is reported lost above; this is one that is there
                // but silent (hung): its silence is answered for it, the machine faults at rest
                if !plan_in
                    && sent.elapsed() > plan_timeout
                    && self.plan.begin(id, PlanStatus::TimedOut, &[]).is_ok()
                {
                    plan_in = true;
                    self.planner_timeouts += 1;
                    self.request_sent = None;
                }
            }
        }
        let plan = match received.as_mut() {
            Some(b) => Some(b),
            // the answer made for a silent planner
            None if plan_in => Some(&mut self.plan),
            None => None,
        };
        let inputs = Inputs {
            joints: js.then_some(&self.js),
            grippers: gs.then_some(&self.gs),
            chair: ce.then_some(&self.ce),
            plan,
        };
        exec.cycle(inputs, &mut self.out);
        if let Some(b) = received {
            // the plan, or the executor's previous one it swapped in
            self.link.give_back(b);
        }
        self.joint_cmd.send_copy(&self.out.joints)?;
        self.gripper_cmd.send_copy(&self.out.grippers)?;
        if self.out.request_ready {
            // publishing and the planner's wake-up are system calls: the link's thread makes
            // them (a full queue drops the request; the plan timeout answers it)
            if !self.link.send_request(&self.out.request) {
                self.requests_dropped += 1;
            }
            self.plans_requested += 1;
            self.request_sent = Some((Instant::now(), self.out.request.request_id));
        }
        let state = exec.state();
        self.link
            .may_request(!matches!(state, State::Executing { .. }));
        if self.last_state != Some(state) || cycle.is_multiple_of(status_every.max(1)) {
            // the work per cycle is measured by the loop, outside the machine
            self.out.status.timing = self.timing;
            self.status.send_copy(&self.out.status)?;
            self.last_state = Some(state);
        }
        Ok(())
    }

    /// Messages dropped as invalid, all topics.
    pub fn rejected(&self) -> u64 {
        self.joints.rejected()
            + self.grippers.rejected()
            + self.estimates.rejected()
            + self.link.rejected()
    }

    /// Messages lost, all topics.
    pub fn lost(&self) -> u64 {
        self.joints.lost() + self.grippers.lost() + self.estimates.lost() + self.link.lost()
    }

    /// The plan link (requests out, plans in, from its thread).
    pub fn link(&self) -> &PlanLink {
        &self.link
    }
}

/// Reads the monotonic clock once, before the loop: its first reading finds the vDSO (rustix
/// asks the kernel for the auxiliary vector, a `prctl`), which the loop's first wake-up would
/// otherwise do. Every later reading is answered by the vDSO, without a system call where the
/// clock source allows it (`tests/node_syscalls.rs`).
pub fn warm_clock() {
    use crate::clock::Clock as _;
    std::hint::black_box(MonotonicClock.now_ns());
}

/// How often the [`PlanLink`] looks for a request to send and a plan to take in while either
/// may come (the machine not executing: idle, stopping, replanning): a bound on what it adds to
/// the planner's wake-up and to a plan's hand-over (a plan joined to the kept one takes under a
/// millisecond).
pub const PLAN_LINK_POLL: Duration = Duration::from_millis(1);

/// How often it looks while the machine executes a plan: a request comes only after a stop or
/// from idle, and a plan only after a request, so it looks every [`PLAN_LINK_POLL`] again
/// before one can come, unless the stop ends within this (a stop from rest); waking every
/// millisecond all the time cost the thread about 3 % of a core in a closed-loop fold, more
/// than the loop itself.
pub const PLAN_LINK_IDLE_POLL: Duration = Duration::from_millis(20);

/// Plan buffers the [`PlanLink`] thread receives into, beside the one the executor holds and
/// the one the ports answer a silent planner with: one being filled while another waits for
/// the cycle.
const PLAN_LINK_BOXES: usize = 2;

/// Plan requests the cycle can hand to the [`PlanLink`] before the thread sends them (a
/// request goes out at most once per stop).
const PLAN_LINK_REQUESTS: usize = 4;

/// The executor's exchange with the planner, from a thread beside the loop: the plan requests
/// the cycle hands over are published and the planner woken, and the plans that arrive are
/// received (validated and copied) into buffers made at start-up and handed to the cycle. On
/// iceoryx2 all of that is system calls or long copies the cycle must never make: a
/// notification is a datagram on a Unix socket; meeting a planner (the first request's
/// publisher meeting its subscriber, the plan subscriber meeting its publisher, also a planner
/// that comes up after the loop started or is restarted) opens and maps shared memory; a plan
/// is 1.1 MB to validate and copy (`tests/node_syscalls.rs`, `BENCHMARKS.md`). The cycle only
/// pushes a request into a lock-free queue ([`PlanLink::send_request`]), pops a filled plan
/// buffer ([`PlanLink::take_plan`]) and gives the one it swapped out back
/// ([`PlanLink::give_back`]), and says whether a request or a plan may come
/// ([`PlanLink::may_request`]); the thread, on its own iceoryx2 node, looks every `poll` while
/// one may come and every `idle_poll` otherwise. A planner waiting on its `WaitSet` also wakes
/// on its own tick, so a late or lost notification only delays it. Stops when dropped.
pub struct PlanLink {
    shared: Arc<LinkShared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// What the cycle's side and the [`PlanLink`] thread share: lock-free queues and atomics.
#[derive(Debug)]
struct LinkShared {
    /// Requests the cycle handed over, to be sent.
    requests: crossbeam::queue::ArrayQueue<PlanRequest>,
    /// Plans received, for the cycle.
    plans: crossbeam::queue::ArrayQueue<Box<Plan>>,
    /// Buffers to receive into.
    empty: crossbeam::queue::ArrayQueue<Box<Plan>>,
    /// Whether a request or a plan may come (the machine not executing).
    may_request: AtomicBool,
    stop: AtomicBool,
    counts: LinkCounts,
}

/// What the [`PlanLink`] thread counted, read by the cycle's side.
#[derive(Debug, Default)]
struct LinkCounts {
    sent: AtomicU64,
    send_failures: AtomicU64,
    received: AtomicU64,
    receive_failures: AtomicU64,
    rejected: AtomicU64,
    lost: AtomicU64,
}

impl std::fmt::Debug for PlanLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanLink")
            .field("counts", &self.shared.counts)
            .finish_non_exhaustive()
    }
}

impl PlanLink {
    /// Starts the thread, with its node, the plan requests' publisher and notifier and the
    /// plans' subscriber; returns once they exist (or with the reason they could not be made).
    /// The plan buffers are made here.
    pub fn spawn(
        names: &ServiceNames,
        poll: Duration,
        idle_poll: Duration,
    ) -> Result<PlanLink, NodeError> {
        let shared = Arc::new(LinkShared {
            requests: crossbeam::queue::ArrayQueue::new(PLAN_LINK_REQUESTS),
            plans: crossbeam::queue::ArrayQueue::new(PLAN_LINK_BOXES),
            // room for more than the buffers made here: a buffer given back is never dropped
            // (freed) in the cycle, whichever box it is
            empty: crossbeam::queue::ArrayQueue::new(PLAN_LINK_BOXES + 2),
            may_request: AtomicBool::new(true),
            stop: AtomicBool::new(false),
            counts: LinkCounts::default(),
        });
        for _ in 0..PLAN_LINK_BOXES {
            // (the queue has room for every buffer)
            let _ = shared.empty.push(Plan::new_boxed());
        }
        let link = LinkThread {
            shared: shared.clone(),
            poll,
            idle_poll,
        };
        let names = names.clone();
        let thread = spawn_ready("plan-link", move |ready| link.run(&names, ready))
            .map_err(NodeError::PlanLink)?;
        Ok(PlanLink {
            shared,
            thread: Some(thread),
        })
    }

    /// Hands a request to the thread (the cycle's part: a copy into a lock-free queue, no
    /// system call); false when the queue is full (the thread has not sent the requests before
    /// it), in which case the request is not sent and the plan timeout answers it.
    pub fn send_request(&self, r: &PlanRequest) -> bool {
        self.shared.requests.push(*r).is_ok()
    }

    /// The newest plan the thread received since the last call, if any (older ones are given
    /// back unread: only the newest is an answer the machine can still take). Lock-free.
    pub fn take_plan(&self) -> Option<Box<Plan>> {
        let mut newest = self.shared.plans.pop()?;
        while let Some(newer) = self.shared.plans.pop() {
            self.give_back(std::mem::replace(&mut newest, newer));
        }
        Some(newest)
    }

    /// Gives a plan buffer back to the thread (the one [`PlanLink::take_plan`] returned, or the
    /// one the executor swapped into it). Lock-free.
    pub fn give_back(&self, b: Box<Plan>) {
        // (the queue has room for every buffer and two more)
        let _ = self.shared.empty.push(b);
    }

    /// Says whether a request or a plan may come soon (the machine not executing; one atomic
    /// store).
    pub fn may_request(&self, may: bool) {
        self.shared.may_request.store(may, Ordering::Relaxed);
    }

    /// Requests published.
    pub fn sent(&self) -> u64 {
        self.shared.counts.sent.load(Ordering::Relaxed)
    }

    /// Requests whose publishing failed (each logged by the thread).
    pub fn send_failures(&self) -> u64 {
        self.shared.counts.send_failures.load(Ordering::Relaxed)
    }

    /// Plans received and handed over.
    pub fn received(&self) -> u64 {
        self.shared.counts.received.load(Ordering::Relaxed)
    }

    /// Plans dropped as invalid.
    pub fn rejected(&self) -> u64 {
        self.shared.counts.rejected.load(Ordering::Relaxed)
    }

    /// Plans lost (gaps in the planner's sequence numbers).
    pub fn lost(&self) -> u64 {
        self.shared.counts.lost.load(Ordering::Relaxed)
    }
}

impl Drop for PlanLink {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The [`PlanLink`] thread's side.
struct LinkThread {
    shared: Arc<LinkShared>,
    poll: Duration,
    idle_poll: Duration,
}

impl LinkThread {
    fn run(self, names: &ServiceNames, ready: std::sync::mpsc::Sender<Result<(), String>>) {
        let made = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| format!("create node: {e:?}"))
            .and_then(|node| {
                let notifier = open_event_service(&node, names, Topic::PlanRequest)
                    .map_err(|e| e.to_string())?
                    .notifier_builder()
                    .default_event_id(iceoryx2::port::event_id::EventId::new(
                        ipc_types::SAMPLE_SENT_EVENT_ID,
                    ))
                    .create()
                    .map_err(|e| format!("create notifier: {e:?}"))?;
                let publisher = open_service::<_, PlanRequest>(&node, names)
                    .and_then(|s| MessagePublisher::new(&s))
                    .map_err(|e| format!("plan request publisher: {e}"))?;
                let subscriber = open_service::<_, Plan>(&node, names)
                    .and_then(|s| MessageSubscriber::new(&s))
                    .map_err(|e| format!("plan subscriber: {e}"))?;
                Ok((node, notifier, publisher, subscriber))
            });
        let (_node, notifier, mut publisher, mut subscriber) = match made {
            Ok(m) => {
                let _ = ready.send(Ok(()));
                m
            }
            Err(e) => {
                let _ = ready.send(Err(e));
                return;
            }
        };
        let mut spare: Option<Box<Plan>> = None;
        while !self.shared.stop.load(Ordering::Relaxed) {
            std::thread::sleep(if self.shared.may_request.load(Ordering::Relaxed) {
                self.poll
            } else {
                self.idle_poll
            });
            let mut sent = false;
            while let Some(r) = self.shared.requests.pop() {
                match publisher.send_copy(&r) {
                    Ok(_) => {
                        self.shared.counts.sent.fetch_add(1, Ordering::Relaxed);
                        sent = true;
                    }
                    Err(e) => {
                        self.shared
                            .counts
                            .send_failures
                            .fetch_add(1, Ordering::Relaxed);
                        tracing::warn!("sending plan request {}: {e}", r.request_id);
                    }
                }
            }
            if sent {
                if let Err(e) = notifier.notify() {
                    tracing::warn!("notifying the planner of a plan request: {e:?}");
                }
            }
            if spare.is_none() {
                spare = self.shared.empty.pop();
            }
            // without a free buffer the plans wait in the subscriber's queue
            if let Some(mut b) = spare.take() {
                match newest(&mut subscriber, &mut *b) {
                    Ok(true) => match self.shared.plans.push(b) {
                        Ok(()) => {
                            self.shared.counts.received.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(b) => spare = Some(b),
                    },
                    Ok(false) => spare = Some(b),
                    Err(e) => {
                        // (logged at the 1st, 2nd, 4th, ... failure: it may repeat every poll)
                        let n = self
                            .shared
                            .counts
                            .receive_failures
                            .fetch_add(1, Ordering::Relaxed)
                            + 1;
                        if n.is_power_of_two() {
                            tracing::warn!("receiving plans (failure {n}): {e}");
                        }
                        spare = Some(b);
                    }
                }
            }
            self.shared
                .counts
                .rejected
                .store(subscriber.rejected(), Ordering::Relaxed);
            self.shared
                .counts
                .lost
                .store(subscriber.lost(), Ordering::Relaxed);
        }
    }
}

/// Starts `body` on a thread named `name`; `body` says through its sender once its ports
/// exist, or why they could not be made. Returns the thread once it is ready, or the reason
/// (the thread joined).
fn spawn_ready(
    name: &str,
    body: impl FnOnce(std::sync::mpsc::Sender<Result<(), String>>) + Send + 'static,
) -> Result<std::thread::JoinHandle<()>, String> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let thread = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || body(ready_tx))
        .map_err(|e| e.to_string())?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(thread),
        Ok(Err(e)) => {
            let _ = thread.join();
            Err(e)
        }
        Err(_) => {
            let _ = thread.join();
            Err("the thread ended before it was ready".into())
        }
    }
}

/// How often the [`EstimateLink`] thread looks for a chair estimate: the estimator publishes at
/// the camera's rate (tens of hertz), so an estimate reaches the cycle at most a millisecond
/// after it was published, as when the cycle polled the subscriber itself.
pub const ESTIMATE_LINK_POLL: Duration = Duration::from_millis(1);

/// The chair estimates, received beside the loop: a thread with its own iceoryx2 node owns the
/// estimates' subscriber, looks every `poll`, and leaves the newest valid estimate in a
/// one-place lock-free slot that the cycle empties ([`EstimateLink::take`]: a copy, no system
/// call). Meeting an estimator maps its shared memory, which the cycle must never do: the
/// estimator (a perception process, the one most likely to be restarted) may come up after
/// the loop started or be restarted during a run, and it is this thread that meets it. Invalid
/// estimates are counted by the subscriber and not handed over. Stops when dropped.
pub struct EstimateLink {
    shared: Arc<EstimateShared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// What the cycle's side and the [`EstimateLink`] thread share.
#[derive(Debug)]
struct EstimateShared {
    /// The newest estimate not yet taken (one place: a newer one replaces it).
    newest: crossbeam::queue::ArrayQueue<ChairEstimate>,
    stop: AtomicBool,
    received: AtomicU64,
    receive_failures: AtomicU64,
    rejected: AtomicU64,
    lost: AtomicU64,
}

impl std::fmt::Debug for EstimateLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EstimateLink")
            .field("shared", &self.shared)
            .finish_non_exhaustive()
    }
}

impl EstimateLink {
    /// Starts the thread, with its node and the chair estimates' subscriber; returns once they
    /// exist (or with the reason they could not be made).
    pub fn spawn(names: &ServiceNames, poll: Duration) -> Result<EstimateLink, NodeError> {
        let shared = Arc::new(EstimateShared {
            newest: crossbeam::queue::ArrayQueue::new(1),
            stop: AtomicBool::new(false),
            received: AtomicU64::new(0),
            receive_failures: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            lost: AtomicU64::new(0),
        });
        let names = names.clone();
        let theirs = shared.clone();
        let thread = spawn_ready("estimate-link", move |ready| {
            estimate_link_run(&theirs, &names, poll, ready)
        })
        .map_err(NodeError::EstimateLink)?;
        Ok(EstimateLink {
            shared,
            thread: Some(thread),
        })
    }

    /// The newest estimate received since the last call, if any (lock-free, a copy).
    pub fn take(&self) -> Option<ChairEstimate> {
        self.shared.newest.pop()
    }

    /// Valid estimates received (each handed over or replaced by a newer one).
    pub fn received(&self) -> u64 {
        self.shared.received.load(Ordering::Relaxed)
    }

    /// Estimates dropped as invalid.
    pub fn rejected(&self) -> u64 {
        self.shared.rejected.load(Ordering::Relaxed)
    }

    /// Estimates lost (gaps in the estimator's sequence numbers).
    pub fn lost(&self) -> u64 {
        self.shared.lost.load(Ordering::Relaxed)
    }
}

impl Drop for EstimateLink {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The [`EstimateLink`] thread.
fn estimate_link_run(
    shared: &EstimateShared,
    names: &ServiceNames,
    poll: Duration,
    ready: std::sync::mpsc::Sender<Result<(), String>>,
) {
    let made = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| format!("create node: {e:?}"))
        .and_then(|node| {
            let sub = open_service::<_, ChairEstimate>(&node, names)
                .and_then(|s| MessageSubscriber::new(&s))
                .map_err(|e| format!("chair estimate subscriber: {e}"))?;
            Ok((node, sub))
        });
    let (_node, mut sub) = match made {
        Ok(m) => {
            let _ = ready.send(Ok(()));
            m
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let mut buf = ChairEstimate::default();
    while !shared.stop.load(Ordering::Relaxed) {
        std::thread::sleep(poll);
        match newest(&mut sub, &mut buf) {
            Ok(true) => {
                // a newer estimate replaces one the cycle has not taken yet
                let _ = shared.newest.force_push(buf);
                shared.received.fetch_add(1, Ordering::Relaxed);
            }
            Ok(false) => {}
            Err(e) => {
                // (logged at the 1st, 2nd, 4th, ... failure: it may repeat every poll)
                let n = shared.receive_failures.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_power_of_two() {
                    tracing::warn!("receiving chair estimates (failure {n}): {e}");
                }
            }
        }
        shared.rejected.store(sub.rejected(), Ordering::Relaxed);
        shared.lost.store(sub.lost(), Ordering::Relaxed);
    }
}

/// A thread beside the control loop that removes, every period, what dead iceoryx2 nodes left
/// behind (`ipc_types::cleanup_dead_nodes`: their ports leave the services). A planner
/// killed with SIGKILL keeps its subscription to the plan requests until then; once it is
/// gone, the cycle sees no subscriber and reports the planner lost. Listing nodes reads the
/// file system, which the cycle must never do: hence the thread. Stops when dropped.
#[derive(Debug)]
pub struct DeadNodeSweeper {
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl DeadNodeSweeper {
    /// Starts the thread.
    pub fn spawn(period: Duration) -> std::io::Result<DeadNodeSweeper> {
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("dead-node-sweeper".into())
            .spawn(move || {
                while !flag.load(std::sync::atomic::Ordering::Relaxed) {
                    match ipc_types::cleanup_dead_nodes::<ipc::Service>(
                        iceoryx2::config::Config::global_config(),
                    ) {
                        Ok(r) if r.cleaned > 0 => {
                            tracing::info!("removed what {} dead node(s) left behind", r.cleaned)
                        }
                        Ok(_) => {}
                        Err(e) => tracing::warn!("listing nodes: {e:?}"),
                    }
                    std::thread::sleep(period);
                }
            })?;
        Ok(DeadNodeSweeper {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for DeadNodeSweeper {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Runs the executor behind its services until the goal, a fault, a signal or `duration`.
pub fn run(
    models: &Models,
    cfg: ExecutorConfig,
    config: &NodeConfig,
    rt: Option<&crate::rt::RtConfig>,
) -> Result<NodeReport, NodeError> {
    run_recording(models, cfg, config, rt, None)
}

/// [`run`], recording the run to `record` (`executor --record`, see [`crate::record`]): the
/// drain thread writes the telemetry, the loop only fills the lateness histogram and notes
/// its deadline grid.
pub fn run_recording(
    models: &Models,
    cfg: ExecutorConfig,
    config: &NodeConfig,
    rt: Option<&crate::rt::RtConfig>,
    record: Option<&Path>,
) -> Result<NodeReport, NodeError> {
    let names = ServiceNames::new(&config.instance)?;
    // a recording that cannot be created is refused before any service is opened
    let mut grid = CycleGrid::new(cfg.period);
    let recorder = match record {
        None => None,
        Some(path) => Some(Arc::new(Mutex::new(
            ExecutorRecorder::create(path, cfg.period, &grid)
                .map_err(|e| NodeError::Record(format!("--record {}: {e}", path.display())))?,
        ))),
    };
    let (node, cleaned) = process_node::<ipc::Service>("executor")?;
    if cleaned.cleaned > 0 {
        tracing::info!("removed what {} dead node(s) left behind", cleaned.cleaned);
    }
    let mut ports = Ports::open(&node, &names, &models.gripper_joints)?;
    let period = cfg.period;
    let mut report = NodeReport {
        outcome: Outcome::StartupTimeout,
        state: format!("{:?}", State::Idle),
        cycles: 0,
        overruns: 0,
        missed: 0,
        max_lateness_us: 0.0,
        mean_lateness_us: 0.0,
        mean_work_us: 0.0,
        max_work_us: 0.0,
        max_work_cycle: 0,
        pool_served: 0,
        pool_fallbacks: 0,
        pool_largest_fallback: 0,
        plans_requested: 0,
        plans_received: 0,
        planner_timeouts: 0,
        requests_not_sent: 0,
        rejected_messages: 0,
        lost_messages: 0,
        telemetry_dropped: 0,
        chair_settle_waits: 0,
        unsettled_requests: 0,
        holds_at_measured: 0,
        closure_error_max_m: 0.0,
        transitions: Vec::new(),
        joint_state_timeout_s: f64::from(cfg.monitor.joint_state_timeout_cycles)
            * period.as_secs_f64(),
        rt_applied: Vec::new(),
        rt_warnings: Vec::new(),
        planner_connected_before_loop: false,
        record_error: None,
    };
    let started = Instant::now();
    let Some(first) = ports.first_joint_state(config.startup_timeout, period)? else {
        tracing::error!("no joint state within {:?}", config.startup_timeout);
        return Ok(report);
    };
    let queue = telemetry::queue(cfg.telemetry_capacity);
    let mut exec = Executor::new(
        cfg,
        &models.robot,
        models.grippers,
        first.positions(),
        models.closure.clone(),
        queue.clone(),
    )?;
    let transitions = Arc::new(Mutex::new(Vec::new()));
    let sink = transitions.clone();
    let record_sink = recorder.clone();
    let drain = Drain::spawn(queue, Duration::from_millis(20), move |r| {
        if let Some(rec) = &record_sink {
            if let Ok(mut rec) = rec.lock() {
                rec.record(&r);
            }
        }
        if let Record::Transition(t) = r {
            tracing::info!(
                "cycle {}: {:?} -> {:?} ({:?})",
                t.cycle,
                t.from,
                t.to,
                t.reason
            );
            if let Ok(mut v) = sink.lock() {
                v.push(TransitionLine {
                    cycle: t.cycle,
                    from: format!("{:?}", t.from),
                    to: format!("{:?}", t.to),
                    reason: format!("{:?}", t.reason),
                    step: crate::record::state_name(t.from).1,
                    divergence: match t.reason.divergence() {
                        ipc_types::DivergenceKind::None => None,
                        d => Some(d.name()),
                    },
                });
            }
        }
    })
    .map_err(NodeError::Telemetry)?;
    if let Some(rt) = rt {
        let r = crate::rt::setup_realtime(rt);
        for w in &r.warnings {
            tracing::warn!("real-time set-up: {w}");
        }
        report.rt_applied = r.applied.iter().map(|s| s.to_string()).collect();
        report.rt_warnings = r.warnings.clone();
    }

    // a killed planner's ports stay until someone removes them: do it beside the loop
    let _sweeper = DeadNodeSweeper::spawn(config.sweep_period).map_err(NodeError::Sweeper)?;
    // iceoryx2's per-sample allocations come from the pool (when `rt_alloc::RtPool` is the
    // global allocator, as in the `executor` binary)
    crate::rt_alloc::init();
    // connected after `mlockall`, so the peers' segments are locked here, not in a cycle
    let remaining = config.startup_timeout.saturating_sub(started.elapsed());
    report.planner_connected_before_loop = ports.connect_before_loop(remaining, period)?;
    if !report.planner_connected_before_loop {
        tracing::warn!("start-up: no planner there yet; the loop starts anyway");
    }
    crate::rt_alloc::enter_loop_thread();
    warm_clock();
    let mut lp = FixedRateLoop::new(MonotonicClock, period);
    let mut started_plan = false;
    let mut lateness_sum = 0u64;
    let mut lateness = LatenessHistogram::default();
    let outcome = loop {
        if node.wait(Duration::ZERO).is_err() {
            break Outcome::Signal;
        }
        if config.duration.is_some_and(|d| started.elapsed() >= d) {
            break Outcome::Duration;
        }
        if !started_plan {
            if ports.chair_fresh() && ports.planner_present() {
                exec.request_plan(config.goal);
                started_plan = true;
            } else if started.elapsed() > config.startup_timeout {
                tracing::error!(
                    "start-up: {} within {:?}",
                    if ports.planner_present() {
                        "no fresh chair estimate"
                    } else {
                        "no planner (subscribed to the requests, publishing plans)"
                    },
                    config.startup_timeout
                );
                break Outcome::StartupTimeout;
            }
        }
        let wake = lp.wait();
        lateness_sum += wake.lateness_ns();
        ports.set_timing(lp.stats().cycle_stats(period.as_secs_f64()));
        lateness.record(wake.lateness_ns());
        if recorder.is_some() {
            grid.on_wake(&wake);
        }
        ports.cycle(
            &mut exec,
            wake.cycle,
            config.status_every,
            config.plan_timeout,
        )?;
        match exec.state() {
            State::Done => break Outcome::Done,
            State::Fault => break Outcome::Fault,
            _ => {}
        }
    };
    crate::rt_alloc::leave_loop_thread();
    drain.stop();
    if let Some(rec) = &recorder {
        let finished = rec
            .lock()
            .map_err(|_| "the recorder's lock was poisoned".to_string())
            .and_then(|mut r| r.finish(&lateness));
        if let Err(e) = finished {
            tracing::error!("recording: {e}");
            report.record_error = Some(e);
        }
    }
    let stats = lp.stats();
    report.outcome = outcome;
    report.state = format!("{:?}", exec.state());
    report.cycles = stats.cycles;
    report.overruns = stats.overruns;
    report.missed = stats.missed;
    report.max_lateness_us = stats.max_lateness_ns as f64 / 1e3;
    report.mean_lateness_us = lateness_sum as f64 / stats.cycles.max(1) as f64 / 1e3;
    report.mean_work_us = stats.total_work_ns as f64 / stats.worked.max(1) as f64 / 1e3;
    report.max_work_us = stats.max_work_ns as f64 / 1e3;
    report.max_work_cycle = stats.max_work_cycle;
    let pool = crate::rt_alloc::pool_stats();
    report.pool_served = pool.served;
    report.pool_fallbacks = pool.fallbacks;
    report.pool_largest_fallback = pool.largest_fallback;
    report.plans_requested = ports.plans_requested;
    report.plans_received = ports.plans_received;
    report.planner_timeouts = ports.planner_timeouts;
    report.requests_not_sent = ports.requests_dropped + ports.link().send_failures();
    report.rejected_messages = ports.rejected();
    report.lost_messages = ports.lost();
    report.telemetry_dropped = exec.dropped_records();
    report.chair_settle_waits = exec.chair_settle_waits();
    report.unsettled_requests = exec.unsettled_requests();
    report.holds_at_measured = exec.holds_at_measured();
    report.closure_error_max_m = exec.closure_error_max();
    report.transitions = transitions.lock().map(|v| v.clone()).unwrap_or_default();
    Ok(report)
}

impl Models {
    /// The robot, its arms' tool frames and the chair with its grasps, as the scene names
    /// them.
    pub fn from_scene(scene: &model::scene::Scene) -> Result<Models, String> {
        let robot = RobotModel::from_urdf_file(&scene.robot.urdf)
            .map_err(|e| format!("robot {}: {e}", scene.robot.urdf.display()))?;
        let chair = RobotModel::from_urdf_file(&scene.chair.urdf)
            .map_err(|e| format!("chair {}: {e}", scene.chair.urdf.display()))?;
        let grasps = model::grasps::GraspSet::from_file(&scene.chair.grasps)
            .map_err(|e| format!("grasps {}: {e}", scene.chair.grasps.display()))?;
        let points: Vec<crate::closure::GraspPoint> = grasps
            .iter()
            .map(|g| crate::closure::GraspPoint {
                link: g.link.clone(),
                pose: g.pose,
            })
            .collect();
        let tips: Vec<&str> = scene.robot.arms.iter().map(|a| a.tip.as_str()).collect();
        if tips.is_empty() {
            return Err("the scene describes no arms ([[robot.arms]])".into());
        }
        let closure = ClosureModel::new(&robot, &tips, chair, scene.chair.pose, &points)
            .map_err(|e| e.to_string())?;
        let arms = model::arms::resolve_arms(&scene.robot.arms, &robot)
            .map_err(|e| format!("arms: {e}"))?;
        let open_opening = free_opening(&scene.robot.arms)?;
        Ok(Models {
            open_opening,
            gripper_joints: arms.iter().map(|a| a.gripper_variable()).collect(),
            grippers: tips.len(),
            robot,
            closure: Some(closure),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::free_opening;
    use model::arms::ArmSpec;

    fn arm(name: &str, max_opening: f64) -> ArmSpec {
        ArmSpec {
            name: name.into(),
            base: "torso_lift_link".into(),
            tip: format!("{name}_tool_frame"),
            hand: format!("{name}_hand"),
            gripper_joint: format!("{name}_gripper_joint"),
            gripper_open: 0.548,
            gripper_closed: 0.0,
            max_opening,
        }
    }

    #[test]
    fn a_free_gripper_opens_to_the_arms_largest_opening() {
        let arms = [arm("left", 0.09), arm("right", 0.09)];
        assert_eq!(free_opening(&arms), Ok(0.09));
        let arms = [arm("left", 0.09), arm("right", 0.08)];
        let e = free_opening(&arms).unwrap_err();
        assert!(
            e.contains("`left`") && e.contains("`right`") && e.contains("0.08"),
            "{e}"
        );
        assert!(free_opening(&[]).unwrap_err().contains("no arms"));
    }
}
