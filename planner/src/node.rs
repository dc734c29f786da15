//! The `planner` process: plan requests in, plans out, over iceoryx2, with the chair domain
//! kept alive between requests.
//!
//! Where it sits: the executor publishes a [`PlanRequest`] (its measured joints, what each
//! gripper holds, the freshest chair estimate, the goal) and the planner answers every request
//! with a wire [`ipc_types::Plan`]: `Ok` with the steps, or a status that says why not
//! (`InvalidRequest`, `Infeasible`, `TimedOut`, `TooLarge`), never silence.
//!
//! * [`request_from_wire`] / [`request_to_wire`]: the boundary between the wire request and
//!   the planner's start state and goal ([`StartRequest`]).
//! * [`Planner`]: the chair domain built once (models, collision world and its allowed-
//!   collision matrix, IK solvers) with its caches (grasp IK, pre-grasps, closed-chain sweeps)
//!   kept from one request to the next, and the last plans it answered ([`crate::reuse`]): a
//!   replan whose start lies on a kept plan (after a failed grasp, for example) is answered
//!   by a certified connection and the rest of that plan without searching, any other with
//!   a search that reuses the caches (warm start); each [`Answer`] says how much. The
//!   pose-dependent caches and the kept plans are dropped only when the chair's estimated base
//!   pose moved beyond [`NodeSettings`]' tolerance.
//! * [`run`]: the process loop, asleep on a `WaitSet` until a request comes.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::capacity::MAX_GRIPPERS;
use ipc_types::{
    drain_notifications, open_event_service, open_service, process_node, topic_listener,
    GripperState, JointState, MessagePublisher, MessageSubscriber, PlanRequest, PlanStatus,
    ServiceNames, Topic, TransportError, NO_GRASP,
};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use thiserror::Error;

use crate::chair::{ChairConfig, ChairDomain, ChairError, ChairSetup, HeldAngle};
use crate::domain::{Counters, Domain};
use crate::plan::{Plan, StepKind};
use crate::reuse::{JoinTolerances, PlanMemory, Retrieved};
use crate::search::{Failure, SearchConfig};
use crate::stance::{Attachment, GraspId, Stance};
use crate::state::WorldState;
use crate::wire::{write_wire, WireError};

/// Threads of the planner process's chair domain by default (`ChairConfig::threads`): a
/// replan's RRT-Connect candidates run side by side on the robot computer's second core (the
/// simulator and the executor run under SCHED_FIFO above them). Plans do not depend on it.
pub const PROCESS_THREADS: usize = 2;

/// Thresholds of the planner process (one place for them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeSettings {
    /// A chair base pose estimate farther than this from the one the domain was built for
    /// (m) moves the domain's chair (its pose-dependent caches are dropped), unless the
    /// start's held grasps confirm the domain's pose (`Planner::take_chair_pose`).
    pub pose_tolerance_m: f64,
    /// The same for the base orientation (rad).
    pub pose_tolerance_rad: f64,
    /// A start chair angle this far outside the joint range (rad), estimation noise at a
    /// limit, is taken as the limit; farther is an invalid request.
    pub angle_clamp_rad: f64,
    /// Plans kept for reuse ([`crate::reuse`]; 0 turns reuse off).
    pub reuse_plans: usize,
    /// Largest difference (rad) between a request's chair angle and the angle of a kept
    /// plan's state for the request to join that plan there (the one place of this
    /// tolerance). The answered plan states the kept angle as its start. At 0.2 deg no point
    /// of the chair is farther than 2.35 mm from where the kept steps were certified
    /// ([`ChairDomain::chair_point_bound`]: 0.672 m/rad on the project's chair), less than
    /// the 3 mm margin those steps keep from every pair they check, so at the request's angle
    /// they still keep 0.65 mm; [`Planner::new`] refuses a tolerance that would use up the
    /// margin. (The executor takes the chair as moved only beyond 0.08 rad.)
    pub reuse_angle_tolerance_rad: f64,
    /// Largest joint-space distance (Euclidean over the arm's joints, rad) of an arm that
    /// holds the chair from where a remembered state has it, for a request to join there (the
    /// arm is then moved onto that state by a certified `move_arm` step). 5 mrad, which was the
    /// executor's `start_tolerance` when it was chosen (now 0.4 mrad); the two no longer need to
    /// agree, since the connection starts at the request's own joints.
    pub reuse_hold_tolerance_rad: f64,
    /// A request whose grippers hold chair links the chair joint moves starts from the angle
    /// those grasps imply through the arms' joints ([`ChairDomain::held_angle`]), searched
    /// within this much of the estimate (rad), clipped to the chair joint's range. A quarter
    /// turn covers the project's chair's whole range (1.5 rad) from any estimate in it: the
    /// estimate can be far off when a stop ends: it is stale wherever the camera sees no tag
    /// on a link the chair joint moves (before the scene's front-tube tags, from about 45 to
    /// 80 degrees of the fold, where a local run's request carried the last accepted frame's
    /// angle, 0.4 rad behind the chair). The held grasps must then also fit (2 mm), or the
    /// request is refused.
    pub held_angle_window_rad: f64,
}

impl Default for NodeSettings {
    fn default() -> Self {
        NodeSettings {
            pose_tolerance_m: 0.01,
            pose_tolerance_rad: 1f64.to_radians(),
            angle_clamp_rad: 2f64.to_radians(),
            reuse_plans: 4,
            reuse_angle_tolerance_rad: 0.2f64.to_radians(),
            reuse_hold_tolerance_rad: 0.005,
            held_angle_window_rad: std::f64::consts::FRAC_PI_2,
        }
    }
}

/// A plan request as the planner takes it.
#[derive(Debug, Clone, PartialEq)]
pub struct StartRequest {
    /// The executor's request id (echoed in the plan).
    pub request_id: u64,
    /// The start: stance from what each gripper holds, arm joints from the measured joints,
    /// the chair angle from the estimate (the planner then takes the angle held grasps imply,
    /// see [`NodeSettings::held_angle_window_rad`]).
    pub start: WorldState,
    /// Goal chair angle (rad).
    pub goal: f64,
    /// The chair's estimated base pose in the robot frame.
    pub chair_pose: Isometry3<f64>,
}

/// Why a wire request cannot be planned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RequestError {
    /// The message failed validation.
    #[error("invalid message: {0}")]
    Message(String),
    /// The request carries fewer joints than the planned ones need.
    #[error("the joint state has {got} joints, planned joint index {index} needs more")]
    Joints {
        /// Joints in the request.
        got: usize,
        /// The planned joint's index into the joint state.
        index: usize,
    },
    /// The request has a different number of grippers than the planner.
    #[error("the request has {got} grippers, the planner plans for {expected}")]
    Grippers {
        /// In the request.
        got: usize,
        /// The planner's.
        expected: usize,
    },
    /// A gripper holds a grasp the grasp set does not have.
    #[error("gripper {gripper} holds grasp {grasp}, the grasp set has {grasps}")]
    UnknownGrasp {
        /// The gripper.
        gripper: usize,
        /// Its grasp id.
        grasp: u32,
        /// Grasps in the set.
        grasps: usize,
    },
    /// The chair was never estimated.
    #[error("the request carries no chair estimate (never estimated)")]
    NoChairEstimate,
    /// The grippers hold chair links the chair joint moves, but at no chair angle near the
    /// estimate are their tool frames at the grasps: the request's stance and joints disagree.
    #[error(
        "the held grasps are {residual_mm:.1} mm from the tool frames at best, at every chair \
         angle within {window} rad of the estimate {estimate} rad (at most {tolerance_mm} mm)"
    )]
    HeldOffGrasp {
        /// The smallest largest distance of a tool frame from its grasp (mm).
        residual_mm: f64,
        /// The search window (rad).
        window: f64,
        /// The estimate (rad).
        estimate: f64,
        /// The domain's at-grasp tolerance (mm).
        tolerance_mm: f64,
    },
    /// The start chair angle is outside the joint range by more than the clamp tolerance.
    #[error("start chair angle {angle} rad is outside [{lower}, {upper}]")]
    ChairAngle {
        /// The estimate.
        angle: f64,
        /// The joint range.
        lower: f64,
        /// The joint range.
        upper: f64,
    },
}

/// What [`request_from_wire`] needs to know of the planner: which joint state entries are the
/// planned joints, how many grippers and grasps there are, and the chair's range.
#[derive(Debug, Clone, PartialEq)]
pub struct RequestShape {
    /// The planned joints' indices into the joint state (the robot model's order), in the
    /// planner's world-state order.
    pub joint_ids: Vec<usize>,
    /// Grippers the planner plans for.
    pub grippers: usize,
    /// Grasps in the grasp set.
    pub grasps: usize,
    /// The chair joint's range (rad).
    pub chair_limits: (f64, f64),
    /// See [`NodeSettings::angle_clamp_rad`].
    pub angle_clamp_rad: f64,
}

/// The wire request as the planner's [`StartRequest`].
pub fn request_from_wire(
    req: &PlanRequest,
    shape: &RequestShape,
) -> Result<StartRequest, RequestError> {
    req.validate()
        .map_err(|e| RequestError::Message(e.to_string()))?;
    let q = req.robot.positions();
    let mut robot = Vec::with_capacity(shape.joint_ids.len());
    for &index in &shape.joint_ids {
        robot.push(*q.get(index).ok_or(RequestError::Joints {
            got: q.len(),
            index,
        })?);
    }
    let held = req.stance();
    if held.len() != shape.grippers {
        return Err(RequestError::Grippers {
            got: held.len(),
            expected: shape.grippers,
        });
    }
    let mut attachments = [Attachment::Free; MAX_GRIPPERS];
    for (gripper, &grasp) in held.iter().enumerate() {
        if grasp == NO_GRASP {
            continue;
        }
        if grasp as usize >= shape.grasps {
            return Err(RequestError::UnknownGrasp {
                gripper,
                grasp,
                grasps: shape.grasps,
            });
        }
        attachments[gripper] = Attachment::Holding(grasp as GraspId);
    }
    // at most MAX_GRIPPERS entries (the message's capacity), the stance's own bound too
    let stance = Stance::from_attachments(&attachments[..held.len()]).map_err(|_| {
        RequestError::Grippers {
            got: held.len(),
            expected: shape.grippers,
        }
    })?;
    let c = &req.chair;
    if c.age.is_infinite() {
        return Err(RequestError::NoChairEstimate);
    }
    let (lower, upper) = shape.chair_limits;
    let tol = shape.angle_clamp_rad;
    if c.angle < lower - tol || c.angle > upper + tol {
        return Err(RequestError::ChairAngle {
            angle: c.angle,
            lower,
            upper,
        });
    }
    let [w, x, y, z] = c.base_orientation;
    let chair_pose = Isometry3::from_parts(
        Translation3::from(Vector3::from(c.base_position)),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    );
    Ok(StartRequest {
        request_id: req.request_id,
        start: WorldState {
            stance,
            object: vec![c.angle.clamp(lower, upper)],
            robot,
        },
        goal: req.goal_angle,
        chair_pose,
    })
}

/// A fresh, confident wire estimate of the chair at `pose` (robot root frame) and `angle`,
/// stamped `stamp`: what the estimator publishes when it sees the chair clearly.
pub fn fresh_chair_estimate(
    pose: &Isometry3<f64>,
    angle: f64,
    stamp: f64,
) -> ipc_types::ChairEstimate {
    let mut chair = ipc_types::ChairEstimate::default();
    chair.header.stamp = stamp;
    let t = pose.translation.vector;
    let o = pose.rotation.quaternion();
    chair.base_position = [t.x, t.y, t.z];
    chair.base_orientation = [o.w, o.i, o.j, o.k];
    chair.angle = angle;
    chair.confidence = 1.0;
    chair.age = 0.0;
    chair.stale = 0;
    chair
}

/// The planner's request as a wire request (what an executor sends): the planned joints
/// written into `joints` (every robot joint, the others as given), grippers reported holding
/// where the stance holds, and a fresh chair estimate at the start angle and pose.
pub fn request_to_wire(
    r: &StartRequest,
    shape: &RequestShape,
    joints: &[f64],
    stamp: f64,
) -> Result<PlanRequest, ipc_types::MessageError> {
    let mut q = joints.to_vec();
    // a planned joint beyond `joints` extends the state (zeros between)
    if let Some(&max) = shape.joint_ids.iter().max() {
        if max >= q.len() {
            q.resize(max + 1, 0.0);
        }
    }
    for (&index, &v) in shape.joint_ids.iter().zip(&r.start.robot) {
        q[index] = v;
    }
    let robot = JointState::from_slice(stamp, &q, &vec![0.0; q.len()])?;
    let n = r.start.stance.grippers();
    let mut readings = [ipc_types::GripperReading::default(); MAX_GRIPPERS];
    let mut stance = [NO_GRASP; MAX_GRIPPERS];
    for (g, (slot, reading)) in stance.iter_mut().zip(&mut readings).enumerate().take(n) {
        let grasp = r.start.stance.get(g).grasp();
        reading.holding = u8::from(grasp.is_some());
        *slot = grasp.unwrap_or(NO_GRASP);
    }
    let grippers = GripperState::from_slice(stamp, &readings[..n])?;
    let chair = fresh_chair_estimate(&r.chair_pose, r.start.object[0], stamp);
    PlanRequest::new(
        stamp,
        r.request_id,
        r.goal,
        robot,
        grippers,
        chair,
        &stance[..r.start.stance.grippers()],
    )
}

/// What the planner reused from earlier requests in answering one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Reuse {
    /// IK answers served from the domain's cache (kept across requests).
    pub ik_cache_hits: u64,
    /// IK solves done.
    pub ik_calls: u64,
    /// Stance intersections reused within the search.
    pub intersections_reused: u64,
    /// Whether the domain was kept (false: the chair moved and its caches were dropped, or
    /// this is the first request).
    pub domain_kept: bool,
    /// Plans the planner kept for reuse when the request came ([`crate::reuse`]).
    pub stored_plans: u32,
    /// Whether the answer joined a kept plan (no search ran).
    pub plan_reused: bool,
    /// Steps of the answer taken from the kept plan (the joined step counted).
    pub steps_reused: u32,
    /// The kept plan's step joined, if one was.
    pub joined_step: Option<u32>,
    /// The row of that step joined (0: its start; more: where a grasp's approach begins).
    pub joined_row: Option<u32>,
    /// `move_arm` steps added to reach the join.
    pub connection_steps: u32,
}

/// How one request was answered (a line of the process's report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Answer {
    /// The executor's request id.
    pub request_id: u64,
    /// The status sent.
    pub status: &'static str,
    /// Wall time from receipt to the plan written (ms).
    pub plan_ms: f64,
    /// Steps of the plan (0 without one).
    pub steps: usize,
    /// Path rows of the plan.
    pub points: usize,
    /// What was reused.
    pub reused: Reuse,
    /// Why there is no plan, if there is none.
    pub reason: Option<String>,
    /// The request's chair angle estimate (rad).
    pub estimate_rad: f64,
    /// That estimate's standard deviation as the estimator published it (rad).
    pub estimate_std_rad: f64,
    /// Where the start's chair angle came from: `estimate`, or `grasps` when held grasps fix
    /// it ([`NodeSettings::held_angle_window_rad`]).
    pub chair_angle_from: &'static str,
    /// With `grasps`: the held angle minus the estimate (rad).
    pub estimate_offset_rad: Option<f64>,
    /// Where held grasps fix the angle: at the held angle, the largest distance (m) from a
    /// holding tool frame to its grasp (the request is refused above
    /// [`HeldAngle::TOLERANCE_M`]); `None` when nothing held fixes the angle.
    pub held_residual_m: Option<f64>,
    /// Where the chair's base pose came from: `estimate` (the request's, taken when beyond
    /// [`NodeSettings::pose_tolerance_m`] or [`NodeSettings::pose_tolerance_rad`]), or
    /// `grasps` when the held grasps confirmed the pose the planner had and the estimate was
    /// not taken.
    pub chair_pose_from: &'static str,
    /// The request's chair pose estimate against the pose the planner had: distance (m).
    pub pose_offset_m: f64,
    /// The same, rotation angle (rad).
    pub pose_offset_rad: f64,
    /// The contacts, and a free arm's near pairs with the chair, at the start that the plan's
    /// first step, an escape, leaves (a chair knocked into a free arm;
    /// [`ChairDomain::start_contacts`]); empty when the plan needed none.
    pub escaped_contacts: Vec<String>,
}

/// The planner with its domain kept alive between requests.
pub struct Planner {
    domain: ChairDomain,
    search: SearchConfig,
    settings: NodeSettings,
    shape: RequestShape,
    /// The chair base pose the domain's caches are for.
    chair_pose: Isometry3<f64>,
    /// Generation of the domain's collision world (incremented when its chair is moved).
    world: u64,
    /// The plans answered, for reuse.
    memory: PlanMemory,
    /// The plan of the last answer with one (searched or reused).
    last: Option<Plan>,
    requests: u64,
}

impl std::fmt::Debug for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Planner")
            .field("requests", &self.requests)
            .finish_non_exhaustive()
    }
}

fn status_name(s: PlanStatus) -> &'static str {
    match s {
        PlanStatus::Ok => "ok",
        PlanStatus::Infeasible => "infeasible",
        PlanStatus::InvalidRequest => "invalid_request",
        PlanStatus::TimedOut => "timed_out",
        PlanStatus::TooLarge => "too_large",
    }
}

impl Planner {
    /// Builds the chair domain once (the expensive part: collision world, allowed-collision
    /// matrix, IK solvers).
    pub fn new(
        setup: ChairSetup,
        chair: ChairConfig,
        search: SearchConfig,
        settings: NodeSettings,
    ) -> Result<Planner, ChairError> {
        let chair_pose = setup.chair_pose;
        let lower = setup.chair.variables()[0].limits;
        let domain = ChairDomain::new(setup, chair, lower.lower)?;
        let shift = settings.reuse_angle_tolerance_rad * domain.chair_point_bound();
        let margin = domain.options().free_path.motion.margin;
        if !(settings.reuse_angle_tolerance_rad >= 0.0 && shift < margin) {
            return Err(ChairError::BadOption(format!(
                "reuse_angle_tolerance_rad {} moves chair points up to {:.2} mm, not less than \
                 the {:.1} mm margin the kept plans were certified with",
                settings.reuse_angle_tolerance_rad,
                shift * 1e3,
                margin * 1e3
            )));
        }
        let joint_ids = (0..crate::chair::ARMS)
            .filter_map(|a| domain.arm_chain(a))
            .flat_map(|c| c.variable_indices().iter().copied())
            .collect();
        let shape = RequestShape {
            joint_ids,
            grippers: crate::chair::ARMS,
            grasps: domain.setup().grasps.len(),
            chair_limits: (lower.lower, lower.upper),
            angle_clamp_rad: settings.angle_clamp_rad,
        };
        Ok(Planner {
            domain,
            search,
            settings,
            shape,
            chair_pose,
            world: 0,
            memory: PlanMemory::new(settings.reuse_plans),
            last: None,
            requests: 0,
        })
    }

    /// What the wire conversion of requests needs (joint ids, grippers, grasps, chair range).
    pub fn shape(&self) -> &RequestShape {
        &self.shape
    }

    /// The domain (for tools and tests).
    pub fn domain(&self) -> &ChairDomain {
        &self.domain
    }

    /// The plan of the last answer that carried one, searched or reused (for tools and tests,
    /// e.g. to validate what was sent).
    pub fn last_plan(&self) -> Option<&Plan> {
        self.last.as_ref()
    }

    /// Plans kept for reuse.
    pub fn stored_plans(&self) -> usize {
        self.memory.len()
    }

    /// Answers `req` into `out` (a loaned sample or a boxed plan): the plan, or a status.
    pub fn answer(&mut self, req: &PlanRequest, out: &mut ipc_types::Plan) -> Answer {
        let t0 = Instant::now();
        let first = self.requests == 0;
        self.requests += 1;
        out.header.stamp = req.header.stamp;
        let mut answer = Answer {
            request_id: req.request_id,
            status: status_name(PlanStatus::InvalidRequest),
            plan_ms: 0.0,
            steps: 0,
            points: 0,
            reused: Reuse::default(),
            reason: None,
            estimate_rad: req.chair.angle,
            estimate_std_rad: req.chair.angle_std,
            chair_angle_from: "estimate",
            estimate_offset_rad: None,
            held_residual_m: None,
            chair_pose_from: "estimate",
            pose_offset_m: 0.0,
            pose_offset_rad: 0.0,
            escaped_contacts: Vec::new(),
        };
        self.last = None;
        let status = match request_from_wire(req, &self.shape) {
            Err(e) => {
                answer.reason = Some(e.to_string());
                PlanStatus::InvalidRequest
            }
            Ok(mut r) => {
                answer.reused.domain_kept = !self.take_chair_pose(&r, &mut answer) && !first;
                self.domain.set_goal(r.goal);
                answer.reused.stored_plans = self.memory.len() as u32;
                match self.take_held_angle(&mut r.start, &mut answer) {
                    Err(e) => {
                        answer.reason = Some(e.to_string());
                        PlanStatus::InvalidRequest
                    }
                    Ok(()) => match self.retrieve(&r.start) {
                        Some((found, c)) => {
                            let reused = &mut answer.reused;
                            reused.ik_cache_hits = c.ik_cache_hits;
                            reused.ik_calls = c.ik_calls;
                            reused.plan_reused = true;
                            reused.steps_reused = found.steps_reused as u32;
                            reused.joined_step = Some(found.joined_step as u32);
                            reused.joined_row = Some(found.joined_row as u32);
                            reused.connection_steps = found.connection_steps as u32;
                            let status = self.write(&found.plan, req.request_id, out, &mut answer);
                            if status == PlanStatus::Ok {
                                self.last = Some(found.plan);
                            }
                            status
                        }
                        None => self.search(r.start, req.request_id, out, &mut answer),
                    },
                }
            }
        };
        if status != PlanStatus::Ok {
            // an empty plan with the status (joint ids none, so `begin` cannot fail)
            if let Err(e) = out.begin(req.request_id, status, &[]) {
                unreachable!("an empty plan always begins: {e}");
            }
        }
        answer.status = status_name(status);
        answer.plan_ms = t0.elapsed().as_secs_f64() * 1e3;
        answer
    }

    /// A kept plan joined from `start` (see [`crate::reuse`]), with the work it took; `None`
    /// when reuse is off, no plan is kept, the start fails the domain's request checks (the
    /// search then says why) or no join connects.
    fn retrieve(&mut self, start: &WorldState) -> Option<(Retrieved, Counters)> {
        if self.memory.is_empty() {
            return None;
        }
        let mut counters = Counters::default();
        let deadline = self
            .search
            .time_limit
            .and_then(|t| Instant::now().checked_add(t));
        self.domain.set_deadline(deadline);
        // the checks a searched request passes first (limits, shape, start collision, goal)
        self.domain.check_request(start, &mut counters).ok()?;
        let tol = JoinTolerances {
            angle_rad: self.settings.reuse_angle_tolerance_rad,
            hold_rad: self.settings.reuse_hold_tolerance_rad,
        };
        let goal = self.domain.goal();
        let found = self.memory.retrieve(
            &mut self.domain,
            start,
            goal,
            self.world,
            tol,
            &mut counters,
        )?;
        Some((found, counters))
    }

    /// Searches from `start`, writes the plan or the failure's status, and keeps a plan found.
    fn search(
        &mut self,
        start: WorldState,
        request_id: u64,
        out: &mut ipc_types::Plan,
        answer: &mut Answer,
    ) -> PlanStatus {
        let stance = start.stance;
        let from = start.clone();
        let outcome = crate::search::plan(&mut self.domain, start, &self.search);
        let c = outcome.stats.counters;
        answer.reused.ik_cache_hits = c.ik_cache_hits;
        answer.reused.ik_calls = c.ik_calls;
        answer.reused.intersections_reused = outcome.stats.intersections_reused;
        match outcome.result {
            Ok(plan) => {
                if plan
                    .steps
                    .first()
                    .is_some_and(|s| s.kind == StepKind::MoveArm)
                {
                    // an escape from a start in contact ([`crate::Domain::escape`]) says what
                    // it left; a start free of contacts lists none
                    answer.escaped_contacts = self.domain.start_contacts(&from);
                }
                let status = self.write(&plan, request_id, out, answer);
                if status == PlanStatus::Ok {
                    let goal = self.domain.goal();
                    self.memory.remember(goal, self.world, stance, plan.clone());
                    self.last = Some(plan);
                }
                status
            }
            Err(f) => {
                answer.reason = Some(f.to_string());
                match f {
                    Failure::InvalidRequest(_) => PlanStatus::InvalidRequest,
                    Failure::TimeLimit(_) => PlanStatus::TimedOut,
                    Failure::Unreachable(_)
                    | Failure::Exhausted(_)
                    | Failure::ExpansionLimit(_) => PlanStatus::Infeasible,
                }
            }
        }
    }

    /// Writes `plan` as the wire answer to `request_id`; the status to send.
    fn write(
        &self,
        plan: &Plan,
        request_id: u64,
        out: &mut ipc_types::Plan,
        answer: &mut Answer,
    ) -> PlanStatus {
        match write_wire(plan, &self.domain.setup().robot, request_id, out) {
            Ok(()) => {
                answer.steps = plan.steps.len();
                answer.points = plan.steps.iter().map(|s| s.path.len()).sum();
                PlanStatus::Ok
            }
            Err(e @ WireError::TooLarge { .. }) => {
                answer.reason = Some(e.to_string());
                PlanStatus::TooLarge
            }
            Err(e) => {
                tracing::error!("plan {request_id} has no wire form: {e}");
                answer.reason = Some(e.to_string());
                PlanStatus::Infeasible
            }
        }
    }

    /// Starts `start` from the chair angle its held grasps imply, when they fix one: the
    /// estimate stays when nothing held moves with the chair joint, and the request is refused
    /// when no angle near the estimate puts every holding tool frame at its grasp (a closed
    /// chain from there would not hold the chair).
    fn take_held_angle(
        &self,
        start: &mut WorldState,
        answer: &mut Answer,
    ) -> Result<(), RequestError> {
        let Some(estimate) = start.object.first().copied() else {
            return Ok(());
        };
        let window = self.settings.held_angle_window_rad;
        let Some(held) = self.domain.held_angle(start, window) else {
            return Ok(());
        };
        answer.held_residual_m = Some(held.residual_m);
        if !held.hands_at_grasps() {
            return Err(RequestError::HeldOffGrasp {
                residual_mm: held.residual_m * 1e3,
                window,
                estimate,
                tolerance_mm: HeldAngle::TOLERANCE_M * 1e3,
            });
        }
        start.object[0] = held.angle;
        answer.chair_angle_from = "grasps";
        answer.estimate_offset_rad = Some(held.angle - estimate);
        Ok(())
    }

    /// Takes the request's chair pose estimate, unless the start's held grasps say the chair
    /// is where the domain has it: every holding tool frame within [`HeldAngle::TOLERANCE_M`]
    /// of its grasp at the domain's pose ([`ChairDomain::held_grasps_residual`]). A hand
    /// holding the chair fixes its pose through the arm's encoders; the camera, which sees few
    /// of the chair's tags while the arms hold it half folded, gave base poses more than the
    /// tolerance off there, and the chair moved to such a pose leaves the held grasps
    /// millimetres from the hands that hold them (a request the node then refuses). Returns
    /// whether the chair was moved ([`Planner::move_chair`]).
    fn take_chair_pose(&mut self, r: &StartRequest, answer: &mut Answer) -> bool {
        let pose = &r.chair_pose;
        (answer.pose_offset_m, answer.pose_offset_rad) = self.pose_offset(pose);
        let window = self.settings.held_angle_window_rad;
        let held = self.domain.held_grasps_residual(&r.start, window);
        if held.is_some_and(|d| d < HeldAngle::TOLERANCE_M) {
            answer.chair_pose_from = "grasps";
            if self.beyond_pose_tolerance(answer.pose_offset_m, answer.pose_offset_rad) {
                tracing::info!(
                    "the chair estimate is {:.1} mm, {:.2} deg from the pose the held grasps \
                     confirm: the pose is kept",
                    answer.pose_offset_m * 1e3,
                    answer.pose_offset_rad.to_degrees()
                );
            }
            return false;
        }
        self.move_chair(pose)
    }

    /// How far `pose` is from the chair pose the domain has: distance (m) and rotation (rad).
    fn pose_offset(&self, pose: &Isometry3<f64>) -> (f64, f64) {
        (
            (pose.translation.vector - self.chair_pose.translation.vector).norm(),
            pose.rotation.angle_to(&self.chair_pose.rotation),
        )
    }

    /// Whether an offset of `d` m and `a` rad is beyond the pose tolerance
    /// ([`NodeSettings::pose_tolerance_m`], [`NodeSettings::pose_tolerance_rad`]).
    fn beyond_pose_tolerance(&self, d: f64, a: f64) -> bool {
        d > self.settings.pose_tolerance_m || a > self.settings.pose_tolerance_rad
    }

    /// Moves the domain's chair when the estimate is beyond the tolerance; returns whether it
    /// did (its pose-dependent caches are then gone, and so are the plans kept for reuse,
    /// certified against the old pose).
    fn move_chair(&mut self, pose: &Isometry3<f64>) -> bool {
        let (d, a) = self.pose_offset(pose);
        if !self.beyond_pose_tolerance(d, a) {
            return false;
        }
        tracing::info!(
            "the chair moved {:.1} mm, {:.2} deg from the pose the caches are for: moving it",
            d * 1e3,
            a.to_degrees()
        );
        self.domain.set_chair_pose(*pose);
        self.chair_pose = *pose;
        self.world += 1;
        self.memory.clear();
        true
    }
}

/// Settings of the `planner` process loop.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Instance prefix of the service names.
    pub instance: String,
    /// Timer of the WaitSet: requests from a publisher that does not notify are picked up at
    /// the latest then, and `duration` is checked.
    pub tick: Duration,
    /// Stop after this much wall time; `None` runs until a signal.
    pub duration: Option<Duration>,
}

/// Counters of a finished run (printed as the process's JSON report line).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct NodeReport {
    /// Requests answered.
    pub answered: u64,
    /// Answers with a plan.
    pub plans_found: u64,
    /// Answers that joined a kept plan instead of searching ([`Reuse::plan_reused`]).
    pub plans_reused: u64,
    /// Messages dropped because they failed validation.
    pub rejected_messages: u64,
    /// Messages lost (gaps in the sequence numbers).
    pub lost_messages: u64,
    /// Each request and how it was answered, in order.
    pub requests: Vec<Answer>,
}

/// Why the planner process stopped with an error.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The instance prefix is not a valid service name prefix.
    #[error("--instance: {0}")]
    Names(#[from] ipc_types::NameError),
    /// Opening, publishing or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The WaitSet could not be made or failed while waiting.
    #[error("waitset: {0}")]
    WaitSet(String),
}

/// Runs the planner behind its services until a signal (or `duration`): every request is
/// answered in order.
pub fn run(planner: &mut Planner, config: &NodeConfig) -> Result<NodeReport, NodeError> {
    let names = ServiceNames::new(&config.instance)?;
    let (node, cleaned) = process_node::<ipc::Service>("planner")?;
    if cleaned.cleaned > 0 {
        tracing::info!("removed what {} dead node(s) left behind", cleaned.cleaned);
    }
    // the subscription to the requests first, then the plan publisher: an executor counts a
    // planner present when both are there (`executor::node::Ports::planner_present`), so it
    // sends no request before this planner can receive it (requests have no history), and it
    // connects to the plans before its loop starts
    let mut requests = MessageSubscriber::new(&open_service::<_, PlanRequest>(&node, &names)?)?;
    let listener = topic_listener(&node, &names, Topic::PlanRequest)?;
    let mut plans = MessagePublisher::with_notifier(
        &open_service::<_, ipc_types::Plan>(&node, &names)?,
        &open_event_service(&node, &names, Topic::Plan)?,
    )?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let request_guard = waitset
        .attach_notification(&listener)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let tick_guard = waitset
        .attach_interval(config.tick)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    tracing::info!("planner `{}` waiting for requests", config.instance);

    let mut report = NodeReport::default();
    let started = Instant::now();
    let mut pump = |report: &mut NodeReport| -> Result<(), NodeError> {
        loop {
            match requests.receive() {
                Ok(Some(sample)) => {
                    let req = sample.payload();
                    let mut answer = None;
                    plans.send_with(|plan| {
                        answer = Some(planner.answer(req, plan));
                        Ok(())
                    })?;
                    if let Some(a) = answer {
                        let how = match a.reused.joined_step {
                            Some(k) => format!(
                                "kept plan joined at step {k} row {}: {} steps reused, {} connecting",
                                a.reused.joined_row.unwrap_or(0),
                                a.reused.steps_reused,
                                a.reused.connection_steps
                            ),
                            None => format!("searched; {} IK cache hits", a.reused.ik_cache_hits),
                        };
                        tracing::info!(
                            "request {}: {} in {:.1} ms ({} steps; {how})",
                            a.request_id,
                            a.status,
                            a.plan_ms,
                            a.steps,
                        );
                        report.answered += 1;
                        report.plans_found += u64::from(a.status == "ok");
                        report.plans_reused += u64::from(a.reused.plan_reused);
                        report.requests.push(a);
                    }
                }
                Ok(None) => break,
                Err(TransportError::InvalidIncoming { sequence, error }) => {
                    tracing::warn!("dropped PlanRequest #{sequence}: {error}");
                }
                Err(e) => return Err(e.into()),
            }
        }
        report.rejected_messages = requests.rejected();
        report.lost_messages = requests.lost();
        Ok(())
    };
    let on_event = |id: WaitSetAttachmentId<ipc::Service>| -> Result<bool, NodeError> {
        if id.has_event_from(&request_guard) {
            drain_notifications(&listener)?;
            pump(&mut report)?;
        } else if id.has_event_from(&tick_guard) {
            if config.duration.is_some_and(|d| started.elapsed() >= d) {
                return Ok(false);
            }
            pump(&mut report)?;
        }
        Ok(true)
    };
    let r = ipc_types::process::wait_until_done(&waitset, on_event, NodeError::WaitSet)?;
    tracing::info!("planner stops: {r:?}");
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> RequestShape {
        RequestShape {
            joint_ids: vec![3, 4, 5, 10, 11],
            grippers: 2,
            grasps: 6,
            chair_limits: (0.0, 1.5),
            angle_clamp_rad: 0.03,
        }
    }

    fn request() -> StartRequest {
        StartRequest {
            request_id: 42,
            start: WorldState {
                stance: Stance::from_attachments(&[Attachment::Free, Attachment::Holding(4)])
                    .unwrap(),
                object: vec![0.7],
                robot: vec![0.1, -0.2, 0.3, -0.4, 0.5],
            },
            goal: 1.5,
            chair_pose: Isometry3::from_parts(
                Translation3::new(0.8, 0.01, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 3.1),
            ),
        }
    }

    #[test]
    fn a_request_round_trips_through_the_wire() {
        let r = request();
        let wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        let back = request_from_wire(&wire, &shape()).unwrap();
        assert_eq!(back.request_id, r.request_id);
        assert_eq!(back.start.stance, r.start.stance);
        assert_eq!(back.start.object, r.start.object);
        assert_eq!(back.start.robot, r.start.robot);
        assert_eq!(back.goal, r.goal);
        assert!(
            (back.chair_pose.translation.vector - r.chair_pose.translation.vector).norm() < 1e-15
        );
        assert!(back.chair_pose.rotation.angle_to(&r.chair_pose.rotation) < 1e-12);
    }

    #[test]
    fn bad_requests_say_what_is_wrong() {
        let r = request();
        let mut wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        wire.stance[1] = 6;
        assert!(matches!(
            request_from_wire(&wire, &shape()),
            Err(RequestError::UnknownGrasp {
                gripper: 1,
                grasp: 6,
                ..
            })
        ));
        let mut wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        wire.chair = ipc_types::ChairEstimate::default();
        assert_eq!(
            request_from_wire(&wire, &shape()),
            Err(RequestError::NoChairEstimate)
        );
        let mut wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        wire.chair.angle = -0.1;
        assert!(matches!(
            request_from_wire(&wire, &shape()),
            Err(RequestError::ChairAngle { .. })
        ));
        // noise at a limit is taken as the limit
        wire.chair.angle = -0.01;
        assert_eq!(
            request_from_wire(&wire, &shape()).unwrap().start.object,
            vec![0.0]
        );
        let mut wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        wire.robot.count = 11;
        assert!(matches!(
            request_from_wire(&wire, &shape()),
            Err(RequestError::Joints { got: 11, index: 11 })
        ));
        let mut wire = request_to_wire(&r, &shape(), &[0.0; 19], 2.0).unwrap();
        wire.goal_angle = f64::NAN;
        assert!(matches!(
            request_from_wire(&wire, &shape()),
            Err(RequestError::Message(_))
        ));
    }
}
