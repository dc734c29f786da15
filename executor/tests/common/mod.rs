//! Shared set-up of the executor's scenario tests: the fold planned by the real planner on the
//! project's assets, converted through `planner::wire`, run on the in-process plant with the
//! virtual clock.

#![allow(dead_code)]

pub mod process;
pub mod seccomp;

use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Duration;

use executor::plant::{Harness, Plant, PlantConfig};
use executor::telemetry::{self, Record, TelemetryQueue};
use executor::{
    ClosureModel, Executor, ExecutorConfig, FixedRateLoop, GraspPoint, State, VirtualClock,
};
use ipc_types::{Plan as WirePlan, PlanRequest, NO_GRASP};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
use planner::{Attachment, GraspId, SearchConfig, SearchKind, Stance, WorldState};

/// The PR2's tool frames, left then right (the chair domain's gripper order).
pub const TIPS: [&str; 2] = ["l_gripper_tool_frame", "r_gripper_tool_frame"];

/// Looks every `poll` until `take` gives a value and returns it; fails with `what()` after 5 s
/// (a link thread that never delivers). A condition waits as `|| done().then_some(())`.
pub fn wait_for<T>(
    poll: Duration,
    mut take: impl FnMut() -> Option<T>,
    what: impl Fn() -> String,
) -> T {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(v) = take() {
            return v;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "{}", what());
        std::thread::sleep(poll);
    }
}

pub fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

/// The simulator's process loop (`sim::node::run`) in a thread, on `scene` with `faults`,
/// under `instance`, at `period` (s) for `duration` (s).
pub fn sim_loop(
    scene: &model::scene::Scene,
    faults: &[sim::Fault],
    instance: &str,
    period: f64,
    duration: f64,
) -> std::thread::JoinHandle<Result<(), String>> {
    let world = sim::Sim::new(
        sim::SimSetup::from_scene(scene).unwrap(),
        sim::SimConfig::default(),
        faults,
        0.0,
    )
    .unwrap();
    let cfg = sim::node::NodeConfig {
        instance: instance.to_string(),
        period,
        duration: Some(duration),
    };
    std::thread::spawn(move || {
        sim::node::run(world, &cfg)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
}

pub fn setup() -> &'static ChairSetup {
    static S: OnceLock<ChairSetup> = OnceLock::new();
    S.get_or_init(|| {
        ChairSetup::load(&SetupPaths {
            scene: assets().join("scene.toml"),
            ..SetupPaths::default()
        })
        .expect("the project's assets load")
    })
}

pub fn chair_limits() -> (f64, f64) {
    let l = setup().chair.variables()[0].limits;
    (l.lower, l.upper)
}

/// Plans from `start` to `goal` with A* (the planner's defaults).
pub fn plan_from(start: WorldState, goal: f64) -> planner::Plan {
    let mut d = ChairDomain::new(setup().clone(), ChairConfig::default(), goal).unwrap();
    let out = planner::plan(
        &mut d,
        start,
        &SearchConfig {
            kind: SearchKind::AStar,
            ..SearchConfig::default()
        },
    );
    out.result.expect("the planner finds a plan")
}

/// The fold from the rest posture, unfolded to folded.
pub fn fold_plan() -> &'static planner::Plan {
    static P: OnceLock<planner::Plan> = OnceLock::new();
    P.get_or_init(|| {
        let (open, folded) = chair_limits();
        let d = ChairDomain::new(setup().clone(), ChairConfig::default(), folded).unwrap();
        let start = d.start_at_rest(open);
        plan_from(start, folded)
    })
}

/// The whole-robot joint vector of the plan's start.
pub fn start_q(p: &planner::Plan) -> Vec<f64> {
    let s = setup();
    let mut q = s.base_configuration();
    for (name, v) in p.robot_joints.iter().zip(&p.start_robot) {
        q[s.robot.variable_index(name).unwrap()] = *v;
    }
    q
}

pub fn closure_model() -> ClosureModel {
    let s = setup();
    let grasps: Vec<GraspPoint> = s
        .grasps
        .iter()
        .map(|g| GraspPoint {
            link: g.link.clone(),
            pose: g.pose,
        })
        .collect();
    ClosureModel::new(&s.robot, &TIPS, s.chair.clone(), s.chair_pose, &grasps).unwrap()
}

/// The executor's configuration as its process has it: the defaults, with a free gripper
/// opened to the scene's opening (the one the planner checks free fingers at).
pub fn config() -> ExecutorConfig {
    let mut cfg = ExecutorConfig::default();
    cfg.gripper.open = executor::node::free_opening(setup().arms.iter().map(|a| a.spec())).unwrap();
    cfg
}

pub struct Run {
    pub h: Harness<VirtualClock>,
    pub clock: VirtualClock,
    pub queue: TelemetryQueue,
}

/// A harness at the start of `p`, with the wire plan loaded to be handed over in cycle 0.
pub fn harness(p: &planner::Plan, cfg: ExecutorConfig) -> Run {
    harness_with(p, cfg, PlantConfig::default())
}

/// [`harness`] with a plant configured by the test (a slow or stuck gripper).
pub fn harness_with(p: &planner::Plan, cfg: ExecutorConfig, plant: PlantConfig) -> Run {
    let s = setup();
    let q0 = start_q(p);
    let queue = telemetry::queue(1 << 17);
    let exec = Executor::new(
        cfg.clone(),
        &s.robot,
        2,
        &q0,
        Some(closure_model()),
        queue.clone(),
    )
    .unwrap();
    let plant = Plant::new(
        plant,
        &q0,
        closure_model(),
        s.grasps.len() as u32,
        p.start_object[0],
        chair_limits(),
        cfg.gripper.open,
    );
    let clock = VirtualClock::new(0);
    let lp = FixedRateLoop::new(clock.clone(), cfg.period);
    let mut h = Harness::new(exec, plant, lp);
    planner::wire::write_wire(p, &s.robot, 0, &mut h.plan).unwrap();
    h.plan_ready = true;
    Run { h, clock, queue }
}

/// One cycle's command as recorded by a test.
#[derive(Clone, Debug)]
pub struct Cmd {
    pub cycle: u64,
    pub state: ipc_types::ExecutorState,
    pub step: u32,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pub grip: Vec<f64>,
}

pub fn record(h: &Harness<VirtualClock>, cycle: u64) -> Cmd {
    let j = &h.out.joints;
    Cmd {
        cycle,
        state: h.out.status.state().unwrap(),
        step: h.out.status.step_index,
        q: j.positions().to_vec(),
        v: j.velocities().to_vec(),
        a: j.accelerations().to_vec(),
        grip: h
            .out
            .grippers
            .grippers()
            .iter()
            .map(|g| g.opening)
            .collect(),
    }
}

pub fn drain(queue: &TelemetryQueue, into: &mut Vec<Record>) {
    while let Some(r) = queue.pop() {
        into.push(r);
    }
}

pub fn transitions(records: &[Record]) -> Vec<executor::telemetry::Transition> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::Transition(t) => Some(*t),
            _ => None,
        })
        .collect()
}

/// Runs until `stop(h)` or `max` cycles; records commands and telemetry.
pub fn run_until(
    run: &mut Run,
    max: u64,
    cmds: &mut Vec<Cmd>,
    records: &mut Vec<Record>,
    mut stop: impl FnMut(&Harness<VirtualClock>) -> bool,
) -> bool {
    for _ in 0..max {
        let w = run.h.step();
        cmds.push(record(&run.h, w.cycle));
        drain(&run.queue, records);
        if stop(&run.h) {
            return true;
        }
    }
    false
}

/// The planner's start state from a plan request (stance from `stance`, arm joints by name).
pub fn start_from_request(r: &PlanRequest, p: &planner::Plan) -> WorldState {
    let s = setup();
    let robot: Vec<f64> = p
        .robot_joints
        .iter()
        .map(|n| r.robot.positions()[s.robot.variable_index(n).unwrap()])
        .collect();
    let mut stance = Stance::free::<2>();
    for (g, &id) in r.stance().iter().enumerate() {
        if id != NO_GRASP {
            stance = stance.with(g, Attachment::Holding(id as GraspId)).unwrap();
        }
    }
    WorldState {
        stance,
        object: vec![r.chair.angle],
        robot,
    }
}

/// Plans from a request; loads the plan, or a plan with the failure's status, into the harness
/// for the next cycle.
pub fn try_answer(
    run: &mut Run,
    r: &PlanRequest,
    template: &planner::Plan,
) -> Result<planner::Plan, planner::Failure> {
    let start = start_from_request(r, template);
    let mut d = ChairDomain::new(setup().clone(), ChairConfig::default(), r.goal_angle).unwrap();
    let out = planner::plan(
        &mut d,
        start,
        &SearchConfig {
            kind: SearchKind::AStar,
            ..SearchConfig::default()
        },
    );
    run.h.plan_ready = true;
    match out.result {
        Ok(p) => {
            planner::wire::write_wire(&p, &setup().robot, r.request_id, &mut run.h.plan).unwrap();
            Ok(p)
        }
        Err(failure) => {
            run.h
                .plan
                .begin(r.request_id, ipc_types::PlanStatus::Infeasible, &[])
                .unwrap();
            Err(failure)
        }
    }
}

/// Plans from a request and loads the answer into the harness for the next cycle.
pub fn answer(run: &mut Run, r: &PlanRequest, template: &planner::Plan) -> planner::Plan {
    let start = start_from_request(r, template);
    let p = plan_from(start, r.goal_angle);
    planner::wire::write_wire(&p, &setup().robot, r.request_id, &mut run.h.plan).unwrap();
    run.h.plan_ready = true;
    p
}

pub fn is_state(h: &Harness<VirtualClock>, s: State) -> bool {
    h.exec.state() == s
}

pub fn period() -> Duration {
    config().period
}

pub fn wire_plan(p: &planner::Plan) -> Box<WirePlan> {
    planner::wire::to_wire(p, &setup().robot, 0).unwrap()
}

/// Every command within position, velocity, acceleration and jerk limits (1e-9 relative), with
/// the finite differences of consecutive commands (position -> velocity -> acceleration ->
/// jerk) inside the limits too, so the stream is consistent and not only its fields.
pub fn check_limits(cmds: &[Cmd], limits: &executor::Limits, dt: f64) -> Result<(), String> {
    let rel = 1e-9;
    let over = |x: f64, lim: f64| x.abs() > lim * (1.0 + rel) + 1e-12;
    for (k, c) in cmds.iter().enumerate() {
        for i in 0..limits.len() {
            let (lo, hi) = (limits.lower[i], limits.upper[i]);
            if c.q[i] < lo - rel * lo.abs().max(1.0) || c.q[i] > hi + rel * hi.abs().max(1.0) {
                return Err(format!(
                    "cycle {}: joint {i} at {} outside [{lo}, {hi}]",
                    c.cycle, c.q[i]
                ));
            }
            if over(c.v[i], limits.velocity[i]) {
                return Err(format!("cycle {}: joint {i} velocity {}", c.cycle, c.v[i]));
            }
            if over(c.a[i], limits.acceleration[i]) {
                return Err(format!(
                    "cycle {}: joint {i} acceleration {}",
                    c.cycle, c.a[i]
                ));
            }
            if k > 0 {
                let p = &cmds[k - 1];
                let fd_v = (c.q[i] - p.q[i]) / dt;
                let fd_a = (c.v[i] - p.v[i]) / dt;
                let fd_j = (c.a[i] - p.a[i]) / dt;
                if over(fd_v, limits.velocity[i]) {
                    return Err(format!(
                        "cycle {}: joint {i} moved {} in one cycle",
                        c.cycle,
                        c.q[i] - p.q[i]
                    ));
                }
                if over(fd_a, limits.acceleration[i]) {
                    return Err(format!(
                        "cycle {}: joint {i} velocity jumped by {}",
                        c.cycle,
                        c.v[i] - p.v[i]
                    ));
                }
                if over(fd_j, limits.jerk[i]) {
                    return Err(format!(
                        "cycle {}: joint {i} jerk {fd_j} (limit {})",
                        c.cycle, limits.jerk[i]
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Distance from the planned joints of `q` (robot order) to the polyline of step `s`.
pub fn tube_distance(plan: &WirePlan, s: usize, q: &[f64]) -> f64 {
    let ids = plan.joint_ids();
    let p: Vec<f64> = ids.iter().map(|&i| q[i as usize]).collect();
    let rows: Vec<&[f64]> = plan.step_rows(s).unwrap().collect();
    let n = ids.len();
    let seg = |a: &[f64], b: &[f64]| {
        let ab: Vec<f64> = (0..n).map(|j| b[j] - a[j]).collect();
        let ab2: f64 = ab.iter().map(|x| x * x).sum();
        let t = if ab2 > 0.0 {
            ((0..n).map(|j| (p[j] - a[j]) * ab[j]).sum::<f64>() / ab2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (0..n)
            .map(|j| (p[j] - a[j] - t * ab[j]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    if rows.len() == 1 {
        return seg(rows[0], rows[0]);
    }
    rows.windows(2)
        .map(|w| seg(w[0], w[1]))
        .fold(f64::INFINITY, f64::min)
}

pub fn step_ends(records: &[Record]) -> Vec<executor::telemetry::StepEnd> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::StepEnd(e) => Some(*e),
            _ => None,
        })
        .collect()
}

/// A fresh estimate of the chair where `scene` puts it, open, confident, as the estimator
/// publishes one of a chair at rest (0.7-1.1 mrad in closed-loop runs; for the process tests,
/// which stop before the chair moves).
pub fn fresh_estimate(scene: &model::scene::Scene) -> ipc_types::ChairEstimate {
    let mut fresh = planner::node::fresh_chair_estimate(&scene.chair.pose, 0.0, 0.0);
    fresh.angle_std = 0.0008;
    fresh
}

/// The planned joint (robot index) that moves most in step 0.
pub fn busiest_joint() -> usize {
    let w = wire_plan(fold_plan());
    let rows: Vec<&[f64]> = w.step_rows(0).unwrap().collect();
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    let k = (0..w.joint_ids().len())
        .max_by(|&a, &b| {
            (last[a] - first[a])
                .abs()
                .total_cmp(&(last[b] - first[b]).abs())
        })
        .unwrap();
    w.joint_ids()[k] as usize
}
