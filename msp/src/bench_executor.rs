//! `msp bench executor`: the executor's timing figures.
//!
//! * The fold (planned by A* on the scene, converted through `planner::wire`) executed on the
//!   in-process plant with the virtual clock: cycle compute time of `Executor::cycle` over the
//!   whole fold, allocations per cycle (a counting global allocator), and the execution time
//!   `duration_s` against `lower_bound_s`, every path segment at its joints' URDF velocity
//!   limit (no acceleration phase, which nothing can beat) plus the gripper settle times, and
//!   `rest_bound_s`, tighter and still unbeatable: the arms rest at the plan's ends, after each
//!   grasp and before each release, and between two rests each joint needs at least its
//!   time-optimal rest-to-rest profile over its net displacement; and `path_bound_s`, for an
//!   executor that follows the plan's rows: each joint travels its path's swings (less what
//!   the tube lets it cut), which takes at least a rest-to-rest move over their sum. The same
//!   figures per step (`per_step`) and per stretch between two rests (`stretches`).
//! * The same executor and plant on the monotonic clock at the configured period (1 kHz) for
//!   `--seconds`, with the optional real-time set-up (SCHED_FIFO at `--priority`, mlockall,
//!   pre-faulted stack, timer slack 1 ns, CPU wake-up latency 0 through `/dev/cpu_dma_latency`,
//!   which is cyclictest's own set-up; skipped with a warning where not permitted): compute
//!   time, allocations, wake-up lateness; and `cyclictest` (rt-tests) with the same priority,
//!   period and number of loops, the machine's own floor, the two alternating in rounds so that
//!   both see the same machine. Both again with both cores loaded by `stress-ng`.
//!   `rt-tests` and `stress-ng` are installed from Debian's packages when missing.

use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use executor::plant::{Plant, PlantConfig};
use executor::rt::{setup_realtime, RtConfig};
use executor::telemetry::{self, Drain};
use executor::{
    ClosureModel, Executor, ExecutorConfig, FixedRateLoop, GraspPoint, Inputs, MonotonicClock,
    Outputs, State, VirtualClock,
};
use ipc_types::{Message, Plan as WirePlan, StepKind};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup};
use planner::{SearchConfig, SearchKind};
use serde::Serialize;

use crate::output::print_json;

/// Counts allocations only around `Executor::cycle` in this bench (otherwise one relaxed load
/// per allocation).
#[global_allocator]
static GLOBAL: executor::alloc_count::Counting = executor::alloc_count::Counting;

/// Arguments of `msp bench executor`.
#[derive(Args, Debug)]
pub struct BenchExecutorArgs {
    /// Seconds of each real-time case (unloaded, loaded) and of each cyclictest run.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// SCHED_FIFO priority of the loop and of cyclictest.
    #[arg(long, default_value_t = 80)]
    pub priority: i32,
    /// Leave out the loaded case.
    #[arg(long)]
    pub no_load: bool,
    /// Tool frame link of each gripper, in the scene's arm order, for the plant's grasps and
    /// the closure error (default: the tips of the scene's `[[robot.arms]]`).
    #[arg(long, value_delimiter = ',')]
    pub tips: Option<Vec<String>>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// The model files.
    #[command(flatten)]
    pub files: crate::plan::ModelFiles,
}

/// Percentiles of a sample in microseconds.
#[derive(Serialize, Debug, Clone, Copy, Default)]
struct Quantiles {
    p50_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
}

fn quantiles(ns: &mut [f64]) -> Quantiles {
    if ns.is_empty() {
        return Quantiles::default();
    }
    let (p50, p99) = crate::bench::percentiles(ns);
    let at = |p: f64| ns[(((ns.len() - 1) as f64) * p).round() as usize];
    Quantiles {
        p50_us: p50 / 1e3,
        p99_us: p99 / 1e3,
        p999_us: at(0.999) / 1e3,
        max_us: ns[ns.len() - 1] / 1e3,
    }
}

/// One real-time case.
#[derive(Serialize, Debug, Default)]
struct Case {
    cycles: u64,
    compute_p50_us: f64,
    compute_p99_us: f64,
    compute_max_us: f64,
    allocations_per_cycle: f64,
    lateness_p50_us: f64,
    lateness_p99_us: f64,
    lateness_p999_us: f64,
    lateness_max_us: f64,
    overruns: u64,
    missed: u64,
    telemetry_records: u64,
    telemetry_dropped: u64,
    rt_applied: Vec<&'static str>,
    rt_warnings: Vec<String>,
    cyclictest_priority: Option<i32>,
    cyclictest_p50_us: f64,
    cyclictest_p99_us: f64,
    cyclictest_p999_us: f64,
    cyclictest_max_us: f64,
    /// lateness p99 / cyclictest p99 (goal <= 1.5).
    lateness_over_cyclictest_p99: f64,
}

/// One step of the fold: its parameterised duration against its bound.
#[derive(Serialize, Debug)]
struct StepFigures {
    kind: &'static str,
    executed_s: f64,
    lower_bound_s: f64,
    /// The step's longest cycle on this machine (its first cycle prepares a free-arm path; a
    /// chair step prepares its spline in the cycle a fresh estimate lets it start).
    compute_max_us: f64,
    /// Which of the step's cycles that was (0: the cycle that started it).
    compute_max_cycle: u64,
}

/// One stretch of the fold between two rests of the arms (the plan's ends, after a grasp,
/// before a release): where the time against the bounds goes.
#[derive(Serialize, Debug)]
struct StretchFigures {
    /// Its first and last step (indices into `per_step`).
    steps: [usize; 2],
    /// Its steps' parameterised durations, settle times included (s).
    executed_s: f64,
    /// Its share of `lower_bound_s` (s).
    lower_bound_s: f64,
    /// Its share of `rest_bound_s` (s).
    rest_bound_s: f64,
    /// Its share of `path_bound_s` (s).
    path_bound_s: f64,
}

/// The fold run on the virtual clock.
#[derive(Serialize, Debug)]
struct Fold {
    steps: usize,
    planned_joints: usize,
    cycles: u64,
    /// Execution time from the plan's hand-over to `Done` (s).
    duration_s: f64,
    /// Every segment at its velocity limit, plus the gripper settle times (s).
    lower_bound_s: f64,
    /// duration_s / lower_bound_s (goal <= 2).
    ratio: f64,
    /// Of which gripper settle (s), in both.
    settle_s: f64,
    /// Motion only: (duration - settle) / (bound - settle).
    motion_ratio: f64,
    /// A tighter bound nothing can beat either: the arms are at rest at the plan's start and
    /// end, after each grasp (the gripper closes) and before each release (it opens), and
    /// between two such rests each joint needs at least its time-optimal rest-to-rest time
    /// for its net displacement; per stretch between rests the larger of that and the
    /// velocity bound, plus the settle times (s).
    rest_bound_s: f64,
    /// duration_s / rest_bound_s.
    rest_ratio: f64,
    /// The tightest bound here, for an executor that follows the plan's rows: between the
    /// same rests, each joint must travel its path's total variation (each swing between two
    /// turns of the joint, less twice `path_tolerance`, which the tube lets it cut), which
    /// takes at least the time-optimal rest-to-rest move over that distance at its velocity
    /// and acceleration limits (a swing may begin and end at any acceleration, so the jerk
    /// limit is left out); per stretch the larger of that and the velocity bound, plus the
    /// settle times (s); never below `rest_bound_s` (each stretch takes the larger of the two).
    path_bound_s: f64,
    /// duration_s / path_bound_s.
    path_ratio: f64,
    chair_fallbacks: u32,
    compute_p50_us: f64,
    compute_p99_us: f64,
    compute_max_us: f64,
    allocations_per_cycle: f64,
    per_step: Vec<StepFigures>,
    /// The same figures per stretch between two rests.
    stretches: Vec<StretchFigures>,
}

#[derive(Serialize, Debug)]
struct Report {
    period_us: f64,
    seconds_per_case: f64,
    robot_joints: usize,
    planned_joints: usize,
    #[serde(flatten)]
    unloaded: Case,
    #[serde(skip_serializing_if = "Option::is_none")]
    loaded: Option<Case>,
    fold: Fold,
}

struct World {
    setup: ChairSetup,
    plan: Box<WirePlan>,
    q0: Vec<f64>,
    chair0: f64,
    tips: Vec<String>,
    config: ExecutorConfig,
}

impl World {
    fn closure(&self) -> anyhow::Result<ClosureModel> {
        let grasps: Vec<GraspPoint> = self
            .setup
            .grasps
            .iter()
            .map(|g| GraspPoint {
                link: g.link.clone(),
                pose: g.pose,
            })
            .collect();
        let tips: Vec<&str> = self.tips.iter().map(String::as_str).collect();
        Ok(ClosureModel::new(
            &self.setup.robot,
            &tips,
            self.setup.chair.clone(),
            self.setup.chair_pose,
            &grasps,
        )?)
    }

    fn executor_and_plant(&self) -> anyhow::Result<(Executor, Plant, telemetry::TelemetryQueue)> {
        let queue = telemetry::queue(self.config.telemetry_capacity);
        let exec = Executor::new(
            self.config.clone(),
            &self.setup.robot,
            self.tips.len(),
            &self.q0,
            Some(self.closure()?),
            queue.clone(),
        )?;
        let l = self.setup.chair.variables()[0].limits;
        let mut plant = Plant::new(
            PlantConfig::default(),
            &self.q0,
            self.closure()?,
            self.setup.grasps.len() as u32,
            self.chair0,
            (l.lower, l.upper),
            self.config.gripper.open,
        );
        plant.start();
        Ok((exec, plant, queue))
    }
}

fn load_world(a: &BenchExecutorArgs) -> anyhow::Result<World> {
    let setup = ChairSetup::load(&a.files.setup_paths(0)).context("loading the scene")?;
    let l = setup.chair.variables()[0].limits;
    let (open, folded) = (l.lower, l.upper);
    let mut d = ChairDomain::new(setup.clone(), ChairConfig::default(), folded)?;
    let start = d.start_at_rest(open);
    let out = planner::plan(
        &mut d,
        start,
        &SearchConfig {
            kind: SearchKind::AStar,
            ..SearchConfig::default()
        },
    );
    let p = match out.result {
        Ok(p) => p,
        Err(failure) => bail!("the planner found no fold: {failure:?}"),
    };
    let plan = planner::wire::to_wire(&p, &setup.robot, 0)?;
    let mut q0 = setup.base_configuration();
    for (name, v) in p.robot_joints.iter().zip(&p.start_robot) {
        q0[setup.robot.variable_index(name)?] = *v;
    }
    let tips = a.tips.clone().unwrap_or_else(|| {
        setup
            .arms
            .iter()
            .map(|arm| arm.spec().tip.clone())
            .collect()
    });
    let mut config = ExecutorConfig::default();
    // a free gripper opens to where the planner checked its fingers, as in the executor process
    config.gripper.open = executor::node::free_opening(setup.arms.iter().map(|arm| arm.spec()))
        .map_err(anyhow::Error::msg)?;
    Ok(World {
        setup,
        plan,
        q0,
        chair0: open,
        tips,
        config,
    })
}

/// Runs `Executor::cycle` with allocation counting and timing; returns its duration (ns).
fn timed_cycle(exec: &mut Executor, inputs: Inputs<'_>, out: &mut Outputs) -> f64 {
    executor::alloc_count::set_counting(true);
    let t = Instant::now();
    exec.cycle(inputs, out);
    let ns = t.elapsed().as_nanos() as f64;
    executor::alloc_count::set_counting(false);
    ns
}

fn run_fold(w: &World) -> anyhow::Result<Fold> {
    let (mut exec, mut plant, queue) = w.executor_and_plant()?;
    let mut lp = FixedRateLoop::new(VirtualClock::new(0), w.config.period);
    let mut out = Outputs::default();
    let mut slot = w.plan.boxed_copy();
    let mut first = true;
    let mut times = Vec::with_capacity(64_000);
    let a0 = executor::alloc_count::allocations();
    let dt = w.config.dt();
    let mut cycles = 0u64;
    let mut executed = Vec::new();
    // per step: its first cycle, its longest cycle (ns) and when that was
    let mut longest: Vec<(u64, f64, u64)> = Vec::new();
    while cycles < 1_000_000 {
        let _ = lp.wait();
        let mut inputs = plant.inputs();
        if first {
            inputs.plan = Some(&mut slot);
            first = false;
        }
        let ns = timed_cycle(&mut exec, inputs, &mut out);
        times.push(ns);
        if let State::Executing { step } = exec.state() {
            let step = step as usize;
            if longest.len() <= step {
                longest.resize(step + 1, (cycles, 0.0, 0));
            }
            let (first, max, at) = &mut longest[step];
            if ns > *max {
                *max = ns;
                *at = cycles - *first;
            }
        }
        plant.apply(&out.joints, &out.grippers, dt);
        while let Some(r) = queue.pop() {
            if let executor::Record::StepEnd(e) = r {
                executed.push(e.executed_s);
            }
        }
        cycles += 1;
        if matches!(exec.state(), State::Done | State::Fault) {
            break;
        }
    }
    if exec.state() != State::Done {
        bail!("the fold did not execute to the end: {:?}", exec.state());
    }
    let allocs = executor::alloc_count::allocations() - a0;
    // the bound: each segment of each step at its velocity limit, plus the settle times
    let limits = exec.limits();
    let ids = w.plan.joint_ids();
    let mut motion = 0.0;
    let mut settle = 0.0;
    let mut per_step = Vec::new();
    let mut rest_bound = 0.0;
    let mut path_bound = 0.0;
    // each joint's path over the current stretch between two rests
    let mut stretch_path: Vec<Vec<f64>> = vec![Vec::new(); ids.len()];
    let tube = w.config.path_tolerance;
    // the first row of the current stretch between two rests, and its velocity bound
    let mut stretch_start: Option<&[f64]> = None;
    let mut stretch_motion = 0.0;
    // the current stretch's first step and its settle times and velocity bound, and the
    // stretches done
    let mut stretch_first = 0;
    let mut stretch_settle = 0.0;
    let mut stretch_lower = 0.0;
    let mut stretches = Vec::new();
    let mut gen = executor::profile::Generator::new();
    let mut scratch = executor::profile::Profile::default();
    for (s, st) in w.plan.steps().iter().enumerate() {
        let rows: Vec<&[f64]> = w.plan.step_rows(s).into_iter().flatten().collect();
        if rows.is_empty() {
            bail!("step {s} of the fold has no rows");
        }
        let mut step_bound = 0.0;
        for r in rows.windows(2) {
            step_bound += ids
                .iter()
                .enumerate()
                .map(|(k, &i)| (r[1][k] - r[0][k]).abs() / limits.velocity[i as usize])
                .fold(0.0, f64::max);
        }
        stretch_motion += step_bound;
        for (k, path) in stretch_path.iter_mut().enumerate() {
            path.extend(rows.iter().map(|r| r[k]));
        }
        if matches!(st.kind(), Some(StepKind::Grasp | StepKind::Release)) {
            settle += w.config.gripper.settle_s;
            step_bound += w.config.gripper.settle_s;
            rest_bound += w.config.gripper.settle_s;
            path_bound += w.config.gripper.settle_s;
            stretch_settle += w.config.gripper.settle_s;
        }
        stretch_lower += step_bound;
        motion += step_bound;
        // the arms rest after a grasp, before a release and at the end of the plan
        let next = w.plan.steps().get(s + 1).and_then(|n| n.kind());
        if st.kind() == Some(StepKind::Grasp) || next == Some(StepKind::Release) || next.is_none() {
            let first = stretch_start.take().unwrap_or(rows[0]);
            let last = rows[rows.len() - 1];
            let mut joint_bound: f64 = 0.0;
            for (k, &i) in ids.iter().enumerate() {
                let i = i as usize;
                let travel = (last[k] - first[k]).abs();
                if travel > 0.0 {
                    let t = gen.rest_to_rest(
                        travel,
                        limits.velocity[i],
                        limits.acceleration[i],
                        limits.jerk[i],
                        &mut scratch,
                    )?;
                    joint_bound = joint_bound.max(t);
                }
            }
            let stretch_rest = joint_bound.max(stretch_motion);
            rest_bound += stretch_rest;
            let mut swing_bound: f64 = 0.0;
            for (k, &i) in ids.iter().enumerate() {
                let i = i as usize;
                let travel = swings(&stretch_path[k])
                    .map(|d| (d - 2.0 * tube).max(0.0))
                    .sum::<f64>();
                let t = rest_to_rest_va(travel, limits.velocity[i], limits.acceleration[i]);
                swing_bound = swing_bound.max(t);
                stretch_path[k].clear();
            }
            let stretch_path = swing_bound.max(joint_bound).max(stretch_motion);
            path_bound += stretch_path;
            stretches.push(StretchFigures {
                steps: [stretch_first, s],
                executed_s: executed
                    .iter()
                    .skip(stretch_first)
                    .take(s + 1 - stretch_first)
                    .sum(),
                lower_bound_s: stretch_lower,
                rest_bound_s: stretch_rest + stretch_settle,
                path_bound_s: stretch_path + stretch_settle,
            });
            stretch_first = s + 1;
            stretch_settle = 0.0;
            stretch_lower = 0.0;
            stretch_motion = 0.0;
        } else if stretch_start.is_none() {
            stretch_start = Some(rows[0]);
        }
        per_step.push(StepFigures {
            kind: match st.kind() {
                Some(StepKind::Grasp) => "grasp",
                Some(StepKind::Release) => "release",
                Some(StepKind::MoveArm) => "move_arm",
                Some(StepKind::MoveObject) => "move_chair",
                None => "invalid",
            },
            executed_s: executed.get(s).copied().unwrap_or(f64::NAN),
            lower_bound_s: step_bound,
            compute_max_us: longest.get(s).map_or(f64::NAN, |l| l.1 / 1e3),
            compute_max_cycle: longest.get(s).map_or(0, |l| l.2),
        });
    }
    motion -= settle;
    // the plan is handed over in cycle 0 and reported done in the last cycle
    let duration = (cycles - 1) as f64 * dt;
    let bound = motion + settle;
    let q = quantiles(&mut times);
    Ok(Fold {
        steps: w.plan.steps().len(),
        planned_joints: ids.len(),
        cycles,
        duration_s: duration,
        lower_bound_s: bound,
        ratio: duration / bound,
        settle_s: settle,
        motion_ratio: (duration - settle) / motion,
        rest_bound_s: rest_bound,
        rest_ratio: duration / rest_bound,
        path_bound_s: path_bound,
        path_ratio: duration / path_bound,
        chair_fallbacks: exec.chair_fallbacks(),
        compute_p50_us: q.p50_us,
        compute_p99_us: q.p99_us,
        compute_max_us: q.max_us,
        allocations_per_cycle: allocs as f64 / cycles as f64,
        per_step,
        stretches,
    })
}

/// Raw samples of one real-time run (ns) and its counters.
#[derive(Default)]
struct RunSamples {
    late: Vec<f64>,
    compute: Vec<f64>,
    allocs: u64,
    overruns: u64,
    missed: u64,
    records: u64,
    dropped: u64,
    rt_applied: Vec<&'static str>,
    rt_warnings: Vec<String>,
}

/// The executor and plant on the monotonic clock for `cycles` cycles, in a thread of its own
/// with the real-time set-up: the same as cyclictest's (SCHED_FIFO at its priority, mlockall,
/// timer slack 1 ns, CPU wake-up latency 0 held while the loop runs).
fn run_realtime(w: Arc<World>, cycles: usize, priority: i32) -> anyhow::Result<RunSamples> {
    let handle = std::thread::Builder::new()
        .name("executor-bench".into())
        .spawn(move || -> anyhow::Result<RunSamples> {
            let (mut exec, mut plant, queue) = w.executor_and_plant()?;
            let records = Arc::new(AtomicU64::new(0));
            let counter = records.clone();
            let drain = Drain::spawn(queue, Duration::from_millis(10), move |_| {
                counter.fetch_add(1, Ordering::Relaxed);
            })?;
            let rt = setup_realtime(&RtConfig {
                fifo_priority: Some(priority),
                lock_memory: true,
                cpu: None,
                prefault_stack_bytes: 256 * 1024,
                timer_slack_ns: Some(1),
                cpu_latency_us: Some(0),
            });
            let n = cycles.max(1);
            let mut late = Vec::with_capacity(n);
            let mut compute = Vec::with_capacity(n);
            let mut out = Outputs::default();
            let mut slot = w.plan.boxed_copy();
            let mut lp = FixedRateLoop::new(MonotonicClock, w.config.period);
            let dt = w.config.dt();
            let a0 = executor::alloc_count::allocations();
            for k in 0..n {
                let wake = lp.wait();
                late.push(wake.lateness_ns() as f64);
                let mut inputs = plant.inputs();
                if k == 0 {
                    inputs.plan = Some(&mut slot);
                }
                compute.push(timed_cycle(&mut exec, inputs, &mut out));
                plant.apply(&out.joints, &out.grippers, dt);
            }
            let allocs = executor::alloc_count::allocations() - a0;
            let stats = lp.stats();
            drop(rt.cpu_latency);
            drain.stop();
            Ok(RunSamples {
                late,
                compute,
                allocs,
                overruns: stats.overruns,
                missed: stats.missed,
                records: records.load(Ordering::Relaxed),
                dropped: exec.dropped_records(),
                rt_applied: rt.applied,
                rt_warnings: rt.warnings,
            })
        })?;
    handle
        .join()
        .map_err(|_| anyhow::anyhow!("the benchmark thread panicked"))?
}

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Installs rt-tests and stress-ng from Debian's packages if either is missing.
fn ensure_tools() -> anyhow::Result<()> {
    if have("cyclictest") && have("stress-ng") {
        return Ok(());
    }
    eprintln!("installing rt-tests and stress-ng (apt-get)");
    let ok = Command::new("apt-get")
        .args(["install", "-y", "rt-tests", "stress-ng"])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .stdout(Stdio::null())
        .status()
        .context("running apt-get")?
        .success();
    if !ok || !have("cyclictest") || !have("stress-ng") {
        bail!("could not install rt-tests and stress-ng (apt-get install -y rt-tests stress-ng)");
    }
    Ok(())
}

/// cyclictest with the loop's period and number of loops, at `priority` if permitted (else at
/// the default policy, reported as `None`). Returns the latencies (ns) and the priority used.
fn cyclictest(
    loops: usize,
    period_us: u64,
    priority: i32,
) -> anyhow::Result<(Vec<f64>, Option<i32>)> {
    let run = |prio: Option<i32>| -> anyhow::Result<Option<Vec<f64>>> {
        let mut c = Command::new("cyclictest");
        c.args([
            "-m",
            "-q",
            "-v",
            "-i",
            &period_us.to_string(),
            "-l",
            &loops.to_string(),
        ]);
        if let Some(p) = prio {
            c.arg(format!("-p{p}"));
        }
        let out = c.output().context("running cyclictest")?;
        if !out.status.success() {
            return Ok(None);
        }
        // -v prints one line per loop: "thread: loop: latency_us"
        let text = String::from_utf8_lossy(&out.stdout);
        let v: Vec<f64> = text
            .lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split(':').map(str::trim).collect();
                (f.len() == 3)
                    .then(|| f[2].parse::<f64>().ok())
                    .flatten()
                    .map(|us| us * 1e3)
            })
            .collect();
        Ok((!v.is_empty()).then_some(v))
    };
    if let Some(v) = run(Some(priority))? {
        return Ok((v, Some(priority)));
    }
    match run(None)? {
        Some(v) => Ok((v, None)),
        None => bail!("cyclictest gave no samples"),
    }
}

/// Rounds each case is split into: the loop and cyclictest alternate round by round, so a
/// change of the machine's state during the case (another process, a frequency change) falls
/// on both alike instead of on whichever ran second.
const ROUNDS: usize = 5;

fn measure_case(w: &Arc<World>, a: &BenchExecutorArgs) -> anyhow::Result<Case> {
    let total = (a.seconds / w.config.dt()).round().max(1.0) as usize;
    let per_round = total.div_ceil(ROUNDS);
    let period_us = w.config.period.as_micros() as u64;
    let mut all = RunSamples::default();
    let mut ct = Vec::with_capacity(total);
    let mut prio = Some(a.priority);
    for _ in 0..ROUNDS {
        let r = run_realtime(w.clone(), per_round, a.priority)?;
        all.late.extend(r.late);
        all.compute.extend(r.compute);
        all.allocs += r.allocs;
        all.overruns += r.overruns;
        all.missed += r.missed;
        all.records += r.records;
        all.dropped += r.dropped;
        all.rt_applied = r.rt_applied;
        all.rt_warnings = r.rt_warnings;
        let (v, p) = cyclictest(per_round, period_us, a.priority)?;
        ct.extend(v);
        prio = prio.and(p);
    }
    let n = all.late.len();
    let (c, l) = (quantiles(&mut all.compute), quantiles(&mut all.late));
    let q = quantiles(&mut ct);
    Ok(Case {
        cycles: n as u64,
        compute_p50_us: c.p50_us,
        compute_p99_us: c.p99_us,
        compute_max_us: c.max_us,
        allocations_per_cycle: all.allocs as f64 / n as f64,
        lateness_p50_us: l.p50_us,
        lateness_p99_us: l.p99_us,
        lateness_p999_us: l.p999_us,
        lateness_max_us: l.max_us,
        overruns: all.overruns,
        missed: all.missed,
        telemetry_records: all.records,
        telemetry_dropped: all.dropped,
        rt_applied: all.rt_applied,
        rt_warnings: all.rt_warnings,
        cyclictest_priority: prio,
        cyclictest_p50_us: q.p50_us,
        cyclictest_p99_us: q.p99_us,
        cyclictest_p999_us: q.p999_us,
        cyclictest_max_us: q.max_us,
        lateness_over_cyclictest_p99: l.p99_us / q.p99_us.max(1e-3),
    })
}

/// Runs `msp bench executor`.
pub fn run_bench_executor(a: &BenchExecutorArgs) -> anyhow::Result<ExitCode> {
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        eprintln!("--seconds must be positive, got {}", a.seconds);
        return Ok(ExitCode::from(2));
    }
    if !(1..=99).contains(&a.priority) {
        eprintln!("--priority must be in 1..=99, got {}", a.priority);
        return Ok(ExitCode::from(2));
    }
    ensure_tools()?;
    let w = Arc::new(load_world(a)?);
    let fold = run_fold(&w)?;
    let unloaded = measure_case(&w, a)?;
    let loaded = if a.no_load {
        None
    } else {
        let secs = (3.0 * a.seconds).ceil() as u64 + 10;
        let mut stress = Command::new("stress-ng")
            .args(["--cpu", "2", "--timeout", &format!("{secs}s"), "--quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("starting stress-ng")?;
        std::thread::sleep(Duration::from_millis(500));
        let case = measure_case(&w, a);
        // our own child, by its pid
        let _ = stress.kill();
        let _ = stress.wait();
        Some(case?)
    };
    let report = Report {
        period_us: w.config.period.as_secs_f64() * 1e6,
        seconds_per_case: a.seconds,
        robot_joints: w.setup.robot.dof(),
        planned_joints: w.plan.joint_ids().len(),
        unloaded,
        loaded,
        fold,
    };
    if a.json {
        print_json(&report)?;
    } else {
        let f = &report.fold;
        println!(
            "fold: {:.2} s executed vs {:.2} s bound (ratio {:.2}, motion only {:.2}; against the rest-to-rest bound {:.2} s: {:.2}; against the path's swings {:.2} s: {:.2}); compute p50 {:.1} us p99 {:.1} us max {:.1} us; {} allocations per cycle",
            f.duration_s, f.lower_bound_s, f.ratio, f.motion_ratio, f.rest_bound_s, f.rest_ratio, f.path_bound_s, f.path_ratio, f.compute_p50_us, f.compute_p99_us, f.compute_max_us, f.allocations_per_cycle
        );
        for (name, c) in [
            ("unloaded", Some(&report.unloaded)),
            ("loaded", report.loaded.as_ref()),
        ] {
            if let Some(c) = c {
                println!(
                    "{name}: compute p99 {:.1} us; lateness p50 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} us; cyclictest p99 {:.1} us (ratio {:.2}); overruns {}; rt {:?} {:?}",
                    c.compute_p99_us, c.lateness_p50_us, c.lateness_p99_us, c.lateness_p999_us, c.lateness_max_us, c.cyclictest_p99_us, c.lateness_over_cyclictest_p99, c.overruns, c.rt_applied, c.rt_warnings
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The lengths of a joint's swings along its path: from each turn of direction to the next
/// (the path's ends count as turns), flat stretches skipped.
fn swings(path: &[f64]) -> impl Iterator<Item = f64> + '_ {
    let mut turns = Vec::new();
    let mut dir = 0.0f64;
    for (k, &x) in path.iter().enumerate() {
        if k == 0 {
            turns.push(x);
            continue;
        }
        let d = x - path[k - 1];
        if d == 0.0 {
            continue;
        }
        if dir != 0.0 && d.signum() != dir {
            turns.push(path[k - 1]);
        }
        dir = d.signum();
    }
    if let Some(&last) = path.last() {
        turns.push(last);
    }
    (1..turns.len()).map(move |k| (turns[k] - turns[k - 1]).abs())
}

/// The time-optimal rest-to-rest move over `length` at velocity limit `v` and acceleration
/// limit `a` (closed form: accelerate, cruise if there is room, brake).
fn rest_to_rest_va(length: f64, v: f64, a: f64) -> f64 {
    if length <= 0.0 {
        0.0
    } else if length >= v * v / a {
        length / v + v / a
    } else {
        2.0 * (length / a).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Swings run from turn to turn; a flat stretch is no turn.
    #[test]
    fn a_path_is_cut_into_its_swings_at_each_turn() {
        let s: Vec<f64> = swings(&[0.0, 1.0, 0.5, 2.0]).collect();
        assert_eq!(s, vec![1.0, 0.5, 1.5]);
        let s: Vec<f64> = swings(&[0.0, 0.0, 1.0, 1.0, 0.0]).collect();
        assert_eq!(s, vec![1.0, 1.0]);
        let s: Vec<f64> = swings(&[0.0, 0.2, 0.4, 0.6]).collect();
        assert_eq!(s, vec![0.6]);
        assert_eq!(swings(&[]).count(), 0);
    }

    /// The closed form agrees with ruckig's time-optimal rest-to-rest move when the jerk limit
    /// is too high to matter, with and without a cruise phase.
    #[test]
    fn the_velocity_and_acceleration_bound_is_ruckigs_without_jerk() {
        let mut gen = executor::profile::Generator::new();
        let mut out = executor::profile::Profile::default();
        for (length, v, a) in [
            (1.0, 1.0, 1.0),
            (0.25, 1.0, 1.0),
            (3.0, 2.0, 6.0),
            (0.05, 3.0, 6.0),
        ] {
            let ours = rest_to_rest_va(length, v, a);
            let ruckig = gen.rest_to_rest(length, v, a, 1e7, &mut out).unwrap();
            assert!(
                (ours - ruckig).abs() <= 1e-3 * ruckig,
                "{length}: {ours} against {ruckig}"
            );
            // a jerk limit only makes it longer
            let jerk = gen.rest_to_rest(length, v, a, 60.0, &mut out).unwrap();
            assert!(jerk >= ours, "{length}: {jerk} below {ours}");
        }
        assert_eq!(rest_to_rest_va(0.0, 1.0, 1.0), 0.0);
    }
}
