//! `msp run`: the launcher of the closed loop. It starts the four processes (`sim`,
//! `estimator`, `planner`, `executor`) as separate OS processes under one instance prefix,
//! shows live progress from the executor's [`ipc_types::ExecutorStatus`] and the estimator's
//! [`ipc_types::ChairEstimate`] (a progress bar on standard error: step i of N, chair angle,
//! replans), waits for the executor to exit (0 at the goal, 1 on a fault) or the timeout,
//! stops the others with SIGINT, collects the one JSON line of counters each prints at shutdown
//! and reports: success, final chair angle error (the simulator's truth when its report has it,
//! else the last estimate; the report says which), each plan and its time, each replan and
//! its reason, the executed duration, cycle timing, deadline misses, rejected tags and
//! messages.
//!
//! Where it sits: above everything; it talks to the processes only through their command
//! lines, their exit codes, their report lines and the iceoryx2 services any UI could open.
//! [`binaries`] finds (and with Cargo, builds) the process binaries, [`children`] owns the
//! processes (none is ever left behind), [`monitor`] follows the status stream.
//!
//! With `--render DIR` the simulator and the executor record the run (`--record`), the
//! launcher records the estimates it receives ([`record`]), and after the run
//! [`crate::render::run_plots`] draws `joints.png`, `chair.png` and `lateness.png` in DIR.
//!
//! Exit codes: 0 the goal was reached, 1 a well-formed run that failed (fault, timeout,
//! interrupted), 2 bad input (a flag, the scene, a missing binary, a process refusing its
//! flags).

pub mod binaries;
pub mod children;
pub mod demo;
pub mod monitor;
pub mod record;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ipc_types::{ExecutorState, ServiceNames};
use serde::Serialize;
use serde_json::Value;

use crate::plan::Scenario;
use children::{ChildProcess, Finished};
use monitor::{Monitor, SeenDivergence};

/// SCHED_FIFO priority of the simulated robot: below the executor's 80, so that the
/// controller's deadline comes first when both are due.
const SIM_PRIORITY: i32 = 70;

/// How long a process gets to shut down after SIGINT before it is killed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);
/// How often the launcher polls its subscriptions and its children.
const POLL: Duration = Duration::from_millis(10);

/// Arguments of `msp run`.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Fold (unfolded to folded) or unfold (folded to unfolded).
    #[arg(long, value_enum, default_value_t = Scenario::Fold)]
    pub scenario: Scenario,
    /// Goal chair angle (rad) instead of the scenario's end (the scenario still sets the start):
    /// a shorter run, e.g. for tests whose point is not the whole fold.
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Option<f64>,
    /// A fault for the simulator to inject (repeatable): `slip@N` (the N-th gripper closing
    /// closes on nothing), `bump@SECONDS:DEGREES` (the chair is knocked), `block@SECONDS[:ARM]`
    /// (an arm stops following), `stall@SECONDS:MILLISECONDS` (the simulator process stops, as
    /// a descheduled robot driver: no joint state for that long). Times are of simulated time;
    /// written `+SECONDS`, they count from the robot's first motion (the start of the first
    /// plan's execution), so a fault lands at the same point of the plan however long the
    /// start-up took.
    #[arg(long = "fault", value_name = "FAULT")]
    pub faults: Vec<sim::Fault>,
    /// Kill a process mid-run (repeatable, fault injection at the process level):
    /// `NAME@SECONDS` with NAME one of sim, estimator, planner, executor and SECONDS after the
    /// executor first starts executing a plan. The process gets SIGKILL (no clean shutdown).
    #[arg(long = "kill", value_name = "NAME@SECONDS", value_parser = parse_kill)]
    pub kills: Vec<Kill>,
    /// Print the report as JSON on standard output (no progress bar).
    #[arg(long)]
    pub json: bool,
    /// Instance prefix of the service names (default: a unique one per run).
    #[arg(long)]
    pub instance: Option<String>,
    /// Give up (and stop everything) after this many seconds.
    #[arg(long, default_value_t = 180.0)]
    pub timeout: f64,
    /// Scene file, given to every process.
    #[arg(long, default_value = "assets/scene.toml")]
    pub scene: PathBuf,
    /// Run the simulated robot and the executor with ordinary scheduling. By default both get
    /// SCHED_FIFO where the system permits it, as on a robot: the executor's loop at 80 (its
    /// `--rt`), the simulator (the robot's stand-in, whose joint states the executor needs every
    /// period) at 70; where it is not permitted, the run goes on and the report says so.
    #[arg(long)]
    pub no_rt: bool,
    /// Record the run into DIR (created if missing) and plot it there: joints.png (each
    /// arm's joint positions and velocities with their URDF limits), chair.png (the chair
    /// angle planned, estimated and simulated, divergences and replans marked), lateness.png
    /// (the executor's cycle lateness). The recordings stay beside them (sim.jsonl,
    /// executor.jsonl, launcher.jsonl).
    #[arg(long, value_name = "DIR")]
    pub render: Option<PathBuf>,
}

/// A scheduled `--kill`.
#[derive(Debug, Clone, PartialEq)]
pub struct Kill {
    /// Which process.
    pub name: String,
    /// Seconds after the first plan starts executing.
    pub after_s: f64,
}

fn parse_kill(text: &str) -> Result<Kill, String> {
    let (name, at) = text
        .split_once('@')
        .ok_or_else(|| format!("`{text}`: expected NAME@SECONDS"))?;
    if !binaries::PROCESS_BINARIES.contains(&name) {
        return Err(format!(
            "`{name}` is not one of {}",
            binaries::PROCESS_BINARIES.join(", ")
        ));
    }
    let after_s: f64 = at
        .parse()
        .map_err(|e| format!("`{at}`: not a number of seconds ({e})"))?;
    if !(after_s.is_finite() && after_s >= 0.0) {
        return Err(format!("`{at}`: must be a finite number of seconds >= 0"));
    }
    Ok(Kill {
        name: name.to_string(),
        after_s,
    })
}

/// A plan as the report lists it.
#[derive(Serialize, Debug, Clone)]
pub struct PlanJson {
    /// Which plan request (1 = the first).
    pub request: u64,
    /// Planning time (ms): the planner's own figure when its report lists it, else the time
    /// from the executor's request to its first status executing the plan.
    pub plan_ms: f64,
    /// Where `plan_ms` comes from: `planner` or `launcher`.
    pub plan_ms_source: &'static str,
    /// Steps.
    pub steps: u32,
    /// Launcher time (s) the plan started executing.
    pub started_at_s: f64,
}

/// A stop for a divergence as the report lists it (the executor then replans, or gives up).
///
/// The executor's report is the record: it logs every transition, while the launcher reads a
/// status stream whose queue a descheduled launcher can overrun, skipping a stop that lasted a
/// few cycles. What the launcher saw of the stop comes beside it where it saw it.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct ReplanJson {
    /// The divergence (`tracking_error`, `chair_mismatch`, `grasp_failed`, `stale_estimate`,
    /// `invalid_input`, `stale_joint_state`).
    pub reason: String,
    /// The executor's cycle of the stop (from its report; `None` when it left no report).
    pub cycle: Option<u64>,
    /// The step being executed (0-based), if one was.
    pub step_index: Option<u32>,
    /// What the launcher's status stream showed of it (`None`: the stream skipped it).
    pub seen: Option<SeenDivergence>,
}

/// The executor's control-loop timing (from its last status).
#[derive(Serialize, Debug, Clone, Default)]
pub struct CycleJson {
    /// Nominal period (µs).
    pub period_us: f64,
    /// Shortest, mean, longest cycle compute time (µs).
    pub min_us: f64,
    /// Mean cycle compute time (µs).
    pub mean_us: f64,
    /// Longest cycle compute time (µs).
    pub max_us: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose compute time exceeded the period.
    pub overruns: u64,
    /// Largest and mean wake-up lateness (µs), from the executor's report.
    pub max_lateness_us: Option<f64>,
    /// Mean wake-up lateness (µs), from the executor's report.
    pub mean_lateness_us: Option<f64>,
}

/// The report of `msp run`.
#[derive(Serialize, Debug, Clone)]
pub struct RunReport {
    /// The goal was reached: the executor exited 0 in its `Done` state.
    pub success: bool,
    /// `done`, `executor_failed`, `timeout`, `interrupted`, or `<name>_died`.
    pub outcome: String,
    /// `fold` or `unfold`.
    pub scenario: String,
    /// Instance prefix the run used.
    pub instance: String,
    /// Faults injected (as given).
    pub faults: Vec<String>,
    /// Processes killed on purpose (`NAME@SECONDS`).
    pub kills: Vec<String>,
    /// Chair angle at the start and the goal (rad).
    pub start_angle: f64,
    /// Goal chair angle (rad).
    pub goal_angle: f64,
    /// Final chair angle (rad), see `final_angle_source`.
    pub final_angle: Option<f64>,
    /// |final - goal| (degrees).
    pub final_angle_error_deg: Option<f64>,
    /// `sim` (the simulated truth) or `estimate` (the estimator's last estimate).
    pub final_angle_source: Option<&'static str>,
    /// Plans received after the first one.
    pub replans: usize,
    /// Every plan executed, in order.
    pub plans: Vec<PlanJson>,
    /// Every request as the planner answered it (status, planning time, steps, what it
    /// reused, why no plan), from its report line; empty when it left none (killed).
    pub plan_requests: Vec<Value>,
    /// Every divergence that led to a stop (the executor then replans, or gives up).
    pub replan_reasons: Vec<ReplanJson>,
    /// Time from the first plan starting to execute to the executor's end (s).
    pub executed_s: Option<f64>,
    /// Whole run, launcher start to report (s).
    pub wall_s: f64,
    /// Executor cycle timing.
    pub cycle: Option<CycleJson>,
    /// Executor cycles that overran their period (from its report, else its last status).
    pub deadline_misses: u64,
    /// Tag detections the estimator rejected.
    pub rejected_tags: Option<u64>,
    /// Messages each process dropped as invalid.
    pub rejected_messages: BTreeMap<String, u64>,
    /// Process ids.
    pub pids: BTreeMap<String, u32>,
    /// Real-time scheduling per process: what was applied, or why it was skipped (empty with
    /// `--no-rt`).
    pub realtime: BTreeMap<String, String>,
    /// Each process: exit code or signal, and its report line.
    pub processes: Vec<ProcessJson>,
    /// The plots of `--render DIR`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub render: Option<RenderJson>,
}

/// The plots of `--render DIR` in the report.
#[derive(Serialize, Debug, Clone)]
pub struct RenderJson {
    /// DIR as given.
    pub dir: String,
    /// The pictures drawn (paths under DIR).
    pub files: Vec<String>,
    /// Why the recording or the plots are incomplete, if they are.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<String>,
}

/// One process in the report.
#[derive(Serialize, Debug, Clone)]
pub struct ProcessJson {
    /// Binary name.
    pub name: String,
    /// Process id.
    pub pid: u32,
    /// Exit code, if it exited.
    pub exit_code: Option<i32>,
    /// Signal that ended it, if one did.
    pub signal: Option<i32>,
    /// Its JSON report line (`null` if it printed none, e.g. killed).
    pub report: Option<Value>,
    /// A panic message found on its standard error, if any.
    pub panicked: Option<String>,
    /// Last lines of standard error when it did not exit cleanly.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stderr_tail: Vec<String>,
}

/// Runs `msp run`.
pub fn run(args: &RunArgs) -> anyhow::Result<ExitCode> {
    let report = match launch(args, None)? {
        Launch::Report(r) => *r,
        Launch::BadInput(code) => return Ok(code),
    };
    if args.json {
        crate::output::print_json(&report)?;
    } else {
        print_human(&report);
    }
    Ok(exit_code(&report))
}

/// The exit code of a finished run: 0 on success, 1 otherwise (the reason on stderr).
pub fn exit_code(report: &RunReport) -> ExitCode {
    if report.success {
        ExitCode::SUCCESS
    } else {
        crate::output::no_answer(&format!(
            "the run did not reach its goal ({})",
            report.outcome
        ))
    }
}

/// What [`launch`] gives back.
pub enum Launch {
    /// The run happened (successfully or not).
    Report(Box<RunReport>),
    /// A process refused its input; its message is printed, here is the exit code.
    BadInput(ExitCode),
}

/// The chair's start and goal angles for a scenario (or `--goal`), from the scene's chair
/// model; a goal outside the chair's range is bad input.
fn scenario_angles(args: &RunArgs) -> anyhow::Result<(f64, f64)> {
    let scene = model::scene::Scene::from_file(&args.scene)
        .with_context(|| format!("--scene {}", args.scene.display()))?;
    let chair = model::RobotModel::from_urdf_file(&scene.chair.urdf)
        .with_context(|| format!("chair URDF {}", scene.chair.urdf.display()))?;
    let limits = chair
        .variables()
        .first()
        .map(|v| v.limits)
        .context("the chair model has no joint variable")?;
    let (start, end) = crate::plan::scenario_angles(args.scenario, limits.lower, limits.upper);
    let goal = match args.goal {
        None => end,
        Some(g) if g.is_finite() && g >= limits.lower && g <= limits.upper => g,
        Some(g) => anyhow::bail!(
            "--goal {g}: outside the chair joint's range [{}, {}] rad",
            limits.lower,
            limits.upper
        ),
    };
    Ok((start, goal))
}

/// A unique instance prefix for this run: the launcher's pid and the time.
fn default_instance() -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis())
        .unwrap_or(0);
    format!("msp_run/{}_{t}", std::process::id())
}

fn scenario_name(s: Scenario) -> &'static str {
    match s {
        Scenario::Fold => "fold",
        Scenario::Unfold => "unfold",
    }
}

/// Starts the processes, follows the run and collects the report. `progress_title` overrides
/// the progress bar's prefix (the demo's).
pub fn launch(args: &RunArgs, progress_title: Option<&str>) -> anyhow::Result<Launch> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        anyhow::bail!(
            "--timeout {}: must be a positive number of seconds",
            args.timeout
        );
    }
    let instance = args.instance.clone().unwrap_or_else(default_instance);
    let names = ServiceNames::new(&instance).with_context(|| format!("--instance `{instance}`"))?;
    let (start_angle, goal_angle) = scenario_angles(args)?;
    // a DIR that cannot be made or written is bad input, found before any process starts
    let t0 = ipc_types::monotonic_s();
    let launcher_record = match &args.render {
        None => None,
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| {
                format!("--render {}: cannot create the directory", dir.display())
            })?;
            let path = dir.join(record::LAUNCHER_FILE);
            Some(
                record::LauncherRecorder::create(&path, t0).with_context(|| {
                    format!(
                        "--render {}: cannot write {}",
                        dir.display(),
                        path.display()
                    )
                })?,
            )
        }
    };
    let paths = binaries::locate(&binaries::PROCESS_BINARIES, binaries::Build::Bins)?;

    children::install_signal_flag();
    let start = Instant::now();
    let mut monitor = Monitor::new(&names, start)?;
    if let Some(r) = launcher_record {
        monitor.record_to(r);
    }

    let scene = args.scene.display().to_string();
    let common = [
        "--instance".to_string(),
        instance.clone(),
        "--scene".into(),
        scene,
    ];
    let mut sim_args: Vec<String> = common.to_vec();
    sim_args.extend(["--angle".to_string(), format!("{start_angle}")]);
    for f in &args.faults {
        sim_args.extend(["--fault".to_string(), f.to_string()]);
    }
    let mut exec_args: Vec<String> = common.to_vec();
    if let Some(dir) = &args.render {
        let file = |name: &str| dir.join(name).display().to_string();
        sim_args.extend(["--record".to_string(), file(record::SIM_FILE)]);
        exec_args.extend(["--record".to_string(), file(record::EXECUTOR_FILE)]);
    }
    let goal = match args.goal {
        Some(g) => format!("{g}"),
        None => scenario_name(args.scenario).to_string(),
    };
    exec_args.extend(["--goal".to_string(), goal]);
    if !args.no_rt {
        exec_args.push("--rt".to_string());
    }
    let arg_lists = [sim_args, common.to_vec(), common.to_vec(), exec_args];

    let mut procs: Vec<ChildProcess> = Vec::new();
    let mut realtime: BTreeMap<String, String> = BTreeMap::new();
    for ((name, path), a) in binaries::PROCESS_BINARIES
        .iter()
        .zip(&paths)
        .zip(&arg_lists)
    {
        let child = children::spawn(name, path, a)
            .with_context(|| format!("starting {}", path.display()))?;
        if *name == "sim" && !args.no_rt {
            let said = match children::set_fifo(child.pid(), SIM_PRIORITY) {
                Ok(()) => format!("SCHED_FIFO {SIM_PRIORITY}"),
                Err(e) => format!("SCHED_FIFO {SIM_PRIORITY} skipped: {e}"),
            };
            realtime.insert("sim".to_string(), said);
        }
        procs.push(child);
    }
    let pids: BTreeMap<String, u32> = procs.iter().map(|p| (p.name.clone(), p.pid())).collect();

    let bar = progress_bar(
        args.json,
        progress_title.unwrap_or(scenario_name(args.scenario)),
    );
    let deadline = start + Duration::from_secs_f64(args.timeout);
    let mut pending_kills: Vec<Kill> = args.kills.clone();
    let mut killed: Vec<String> = Vec::new();
    let outcome: String = loop {
        monitor.poll()?;
        update_bar(&bar, &monitor, goal_angle);
        if children::interrupted() {
            break "interrupted".into();
        }
        if Instant::now() >= deadline {
            break "timeout".into();
        }
        if let Some(t0) = monitor.first_executing_s {
            let since = start.elapsed().as_secs_f64() - t0;
            pending_kills.retain(|k| {
                if since < k.after_s {
                    return true;
                }
                if let Some(p) = procs.iter_mut().find(|p| p.name == k.name) {
                    p.signal(libc::SIGKILL);
                    killed.push(k.name.clone());
                }
                false
            });
        }
        // The executor ends the run; any other process ending early is a failure, unless
        // it was killed on purpose (then the executor must cope, which is what is tested).
        let mut ended = None;
        for p in procs.iter_mut() {
            if let Some(status) = p.try_status()? {
                if p.name == "executor" {
                    ended = Some(if status.success() {
                        "done".to_string()
                    } else if status.code() == Some(2) {
                        "bad_input".to_string()
                    } else {
                        "executor_failed".to_string()
                    });
                    break;
                } else if !killed.contains(&p.name) {
                    ended = Some(if status.code() == Some(2) {
                        "bad_input".to_string()
                    } else {
                        format!("{}_died", p.name)
                    });
                    break;
                }
            }
        }
        if let Some(o) = ended {
            break o;
        }
        std::thread::sleep(POLL);
    };
    bar.finish_and_clear();
    // The executor's last statuses (Done / Failed) may still be queued.
    monitor.poll()?;
    let end_s = start.elapsed().as_secs_f64();

    // Stop in the reverse of the start order: the executor first (it stops the arms), the
    // simulator last.
    let mut finished: Vec<Finished> = Vec::new();
    while let Some(p) = procs.pop() {
        finished.push(p.finish(SHUTDOWN_GRACE));
    }
    finished.reverse();

    if outcome == "bad_input" {
        for f in &finished {
            if f.code == Some(2) {
                let msg = f
                    .stderr_tail
                    .iter()
                    .rev()
                    .find(|l| l.starts_with("error:"))
                    .cloned()
                    .unwrap_or_else(|| format!("error: {} refused its input", f.name));
                eprintln!("{msg}");
            }
        }
        return Ok(Launch::BadInput(ExitCode::from(2)));
    }

    let recorded = monitor.finish_recording();
    let mut report = build_report(
        args,
        &instance,
        outcome,
        (start_angle, goal_angle),
        &monitor,
        &finished,
        pids,
        realtime,
        &killed,
        end_s,
    );
    if let Some(dir) = &args.render {
        report.render = Some(render(args, dir, recorded, &finished));
    }
    Ok(Launch::Report(Box::new(report)))
}

/// Draws the plots of a recorded run into `dir`; what could not be recorded or drawn goes
/// into the report's `render.errors`, not into the run's outcome.
fn render(
    args: &RunArgs,
    dir: &std::path::Path,
    launcher: Option<Result<(), String>>,
    finished: &[Finished],
) -> RenderJson {
    let mut errors: Vec<String> = launcher.and_then(Result::err).into_iter().collect();
    for f in finished {
        let e = f.report.as_ref().and_then(|r| r.get("record_error"));
        if let Some(e) = e.and_then(Value::as_str) {
            errors.push(format!("{}: {e}", f.name));
        }
    }
    let drawn = model::scene::Scene::from_file(&args.scene)
        .with_context(|| format!("--scene {}", args.scene.display()))
        .and_then(|scene| crate::render::run_plots::render_run(dir, &scene));
    let files = match drawn {
        Ok(files) => files.iter().map(|f| f.display().to_string()).collect(),
        Err(e) => {
            errors.push(format!("plots: {}", crate::output::error_message(&e)));
            Vec::new()
        }
    };
    RenderJson {
        dir: dir.display().to_string(),
        files,
        errors,
    }
}

fn progress_bar(json: bool, title: &str) -> ProgressBar {
    let target = if json {
        ProgressDrawTarget::hidden()
    } else {
        // Draws only when standard error is a terminal.
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(1), target);
    let style = ProgressStyle::with_template(
        "{prefix:>8} [{elapsed_precise}] {bar:30.cyan/blue} step {pos}/{len} {msg}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(title.to_string());
    bar.set_message("starting processes");
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

fn update_bar(bar: &ProgressBar, m: &Monitor, goal: f64) {
    let Some(s) = m.last_status else {
        return;
    };
    bar.set_length(u64::from(s.step_count.max(1)));
    bar.set_position(u64::from(s.step_index));
    let state = s.state().map(monitor::state_name).unwrap_or("?");
    let angle = m
        .last_estimate
        .map(|e| {
            format!(
                "chair {:.1}° (goal {:.1}°)",
                e.angle.to_degrees(),
                goal.to_degrees()
            )
        })
        .unwrap_or_else(|| "chair ?".into());
    bar.set_message(format!(
        "{state} {:.0}% | {angle} | replans {}",
        100.0 * s.progress,
        s.plans_requested.saturating_sub(1)
    ));
}

/// A number in a process's report line.
fn num(report: Option<&Value>, key: &str) -> Option<f64> {
    report?.get(key)?.as_f64()
}

/// A counter in a process's report line.
fn count(report: Option<&Value>, key: &str) -> Option<u64> {
    report?.get(key)?.as_u64()
}

/// The run's stops for a divergence: one per divergence transition of the executor's report
/// (`transitions[].divergence`), each with what the launcher saw of it (`seen`, matched in
/// order by reason). Without a report (the executor was killed), what the launcher saw.
fn stops(executor: Option<&Value>, seen: &[SeenDivergence]) -> Vec<ReplanJson> {
    let Some(lines) = executor
        .and_then(|e| e.get("transitions"))
        .and_then(Value::as_array)
    else {
        return seen
            .iter()
            .map(|s| ReplanJson {
                reason: s.reason.clone(),
                cycle: None,
                step_index: Some(s.step_index),
                seen: Some(s.clone()),
            })
            .collect();
    };
    // The launcher saw a subsequence of the executor's stops, in order: each view is the first
    // one after the last matched that has the stop's reason and step.
    let mut rest = seen;
    lines
        .iter()
        .filter_map(|t| {
            let reason = t.get("divergence")?.as_str()?;
            let step_index = t
                .get("step")
                .and_then(Value::as_u64)
                .and_then(|i| u32::try_from(i).ok());
            let at = rest
                .iter()
                .position(|s| s.reason == reason && step_index.is_none_or(|i| s.step_index == i));
            let view = at.map(|k| {
                let v = rest[k].clone();
                rest = &rest[k + 1..];
                v
            });
            Some(ReplanJson {
                reason: reason.to_string(),
                cycle: t.get("cycle").and_then(Value::as_u64),
                step_index,
                seen: view,
            })
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn build_report(
    args: &RunArgs,
    instance: &str,
    outcome: String,
    (start_angle, goal_angle): (f64, f64),
    m: &Monitor,
    finished: &[Finished],
    pids: BTreeMap<String, u32>,
    mut realtime: BTreeMap<String, String>,
    killed: &[String],
    end_s: f64,
) -> RunReport {
    let by_name = |n: &str| finished.iter().find(|f| f.name == n);
    let report_of = |n: &str| by_name(n).and_then(|f| f.report.as_ref());
    let sim = report_of("sim");
    let planner = report_of("planner");
    let executor = report_of("executor");
    let estimator = report_of("estimator");

    let executor_done = m.last_status.and_then(|s| s.state()) == Some(ExecutorState::Done);
    let success = outcome == "done" && executor_done;

    let (final_angle, source) = match num(sim, "chair_angle") {
        Some(a) => (Some(a), Some("sim")),
        None => match m.last_estimate {
            Some(e) => (Some(e.angle), Some("estimate")),
            None => (None, None),
        },
    };

    // The planner's own planning times, by request, when its report lists them.
    // (`requests: [{request_id, status, plan_ms, steps, reused, reason}, ...]`).
    let planner_requests: Vec<Value> = planner
        .and_then(|p| p.get("requests"))
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let planner_ms: BTreeMap<u64, f64> = planner_requests
        .iter()
        .filter_map(|p| Some((p.get("request_id")?.as_u64()?, p.get("plan_ms")?.as_f64()?)))
        .collect();
    let plans: Vec<PlanJson> = m
        .plans
        .iter()
        .map(|p| {
            let (plan_ms, plan_ms_source) = match planner_ms.get(&p.request) {
                Some(&ms) => (ms, "planner"),
                None => (
                    p.requested_at_s
                        .map(|r| 1e3 * (p.started_at_s - r))
                        .unwrap_or(f64::NAN),
                    "launcher",
                ),
            };
            PlanJson {
                request: p.request,
                plan_ms,
                plan_ms_source,
                steps: p.steps,
                started_at_s: p.started_at_s,
            }
        })
        .collect();

    let cycle = m.last_status.map(|s| {
        let t = s.timing;
        CycleJson {
            period_us: 1e6 * t.period,
            min_us: 1e6 * t.min,
            mean_us: 1e6 * t.mean,
            max_us: 1e6 * t.max,
            // The executor's own count when its report has it (the status may lag).
            cycles: count(executor, "cycles").unwrap_or(t.cycles),
            overruns: count(executor, "overruns").unwrap_or(t.overruns),
            max_lateness_us: num(executor, "max_lateness_us"),
            mean_lateness_us: num(executor, "mean_lateness_us"),
        }
    });
    let deadline_misses = count(executor, "deadline_misses")
        .or_else(|| count(executor, "overruns"))
        .or(cycle.as_ref().map(|c| c.overruns))
        .unwrap_or(0);

    let mut rejected_messages = BTreeMap::new();
    for f in finished {
        let r = f.report.as_ref();
        if let Some(n) = count(r, "rejected_messages").or_else(|| count(r, "rejected")) {
            rejected_messages.insert(f.name.clone(), n);
        }
    }
    rejected_messages.insert("launcher".to_string(), m.rejected);

    let processes = finished
        .iter()
        .map(|f| {
            let panicked = f
                .stderr_tail
                .iter()
                .find(|l| l.contains("panicked"))
                .cloned();
            let clean = f.code == Some(0);
            ProcessJson {
                name: f.name.clone(),
                pid: f.pid,
                exit_code: f.code,
                signal: f.signal,
                report: f.report.clone(),
                panicked,
                stderr_tail: if clean {
                    Vec::new()
                } else {
                    f.stderr_tail.clone()
                },
            }
        })
        .collect();

    RunReport {
        success,
        outcome,
        scenario: scenario_name(args.scenario).to_string(),
        instance: instance.to_string(),
        faults: args.faults.iter().map(ToString::to_string).collect(),
        kills: args
            .kills
            .iter()
            .filter(|k| killed.contains(&k.name))
            .map(|k| format!("{}@{}", k.name, k.after_s))
            .collect(),
        start_angle,
        goal_angle,
        final_angle,
        final_angle_error_deg: final_angle.map(|a| (a - goal_angle).abs().to_degrees()),
        final_angle_source: source,
        replans: plans.len().saturating_sub(1),
        plans,
        plan_requests: planner_requests,
        replan_reasons: stops(executor, &m.divergences),
        executed_s: m
            .first_executing_s
            .map(|t0| m.finished_s.unwrap_or(end_s) - t0),
        wall_s: end_s,
        cycle,
        deadline_misses,
        rejected_tags: count(estimator, "tags_rejected"),
        rejected_messages,
        pids,
        realtime: {
            if let Some(e) = executor {
                let list = |k: &str| {
                    e.get(k)
                        .and_then(|v| v.as_array())
                        .map(|a| {
                            a.iter()
                                .filter_map(|x| x.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        })
                        .unwrap_or_default()
                };
                let (applied, warned) = (list("rt_applied"), list("rt_warnings"));
                if !applied.is_empty() || !warned.is_empty() {
                    realtime.insert(
                        "executor".to_string(),
                        [applied, warned]
                            .into_iter()
                            .filter(|x| !x.is_empty())
                            .collect::<Vec<_>>()
                            .join("; "),
                    );
                }
            }
            realtime
        },
        processes,
        render: None,
    }
}

/// Prints the report for a person.
pub fn print_human(r: &RunReport) {
    println!(
        "{}: {} ({}), instance {}",
        r.scenario,
        if r.success { "SUCCESS" } else { "FAILED" },
        r.outcome,
        r.instance
    );
    if !r.faults.is_empty() || !r.kills.is_empty() {
        let mut f = r.faults.clone();
        f.extend(r.kills.iter().map(|k| format!("kill {k}")));
        println!("  injected: {}", f.join(", "));
    }
    match (r.final_angle, r.final_angle_error_deg, r.final_angle_source) {
        (Some(a), Some(e), Some(src)) => println!(
            "  chair: {:.2}° -> {:.2}° (goal {:.2}°), final error {e:.2}° ({})",
            r.start_angle.to_degrees(),
            a.to_degrees(),
            r.goal_angle.to_degrees(),
            if src == "sim" {
                "simulated truth"
            } else {
                "estimate"
            }
        ),
        _ => println!("  chair: final angle unknown"),
    }
    for (i, p) in r.plans.iter().enumerate() {
        println!(
            "  plan {}: {} steps, planned in {:.1} ms ({}), started at {:.2} s{}",
            i + 1,
            p.steps,
            p.plan_ms,
            if p.plan_ms_source == "planner" {
                "planner's time"
            } else {
                "request to first command"
            },
            p.started_at_s,
            request_chair(&r.plan_requests, p.request)
        );
    }
    for q in &r.plan_requests {
        let status = q.get("status").and_then(Value::as_str).unwrap_or("?");
        if !status.eq_ignore_ascii_case("ok") {
            println!(
                "  plan request {}: {status} after {:.1} ms{}",
                q.get("request_id").and_then(Value::as_u64).unwrap_or(0),
                q.get("plan_ms").and_then(Value::as_f64).unwrap_or(f64::NAN),
                q.get("reason")
                    .and_then(Value::as_str)
                    .map(|m| format!(" ({m})"))
                    .unwrap_or_default()
            );
        }
    }
    for d in &r.replan_reasons {
        let step = d
            .step_index
            .map(|i| format!(" in step {}", i + 1))
            .unwrap_or_default();
        let cycle = d
            .cycle
            .map(|c| format!(" at cycle {c}"))
            .unwrap_or_default();
        match &d.seen {
            Some(s) => println!(
                "  divergence at {:.2} s{cycle}: {}{step} of {} (tracking error {:.4}, chair error {:.2}°)",
                s.at_s,
                d.reason,
                s.step_count,
                s.tracking_error,
                s.chair_error.to_degrees()
            ),
            None => println!(
                "  divergence{cycle}: {}{step} (between two statuses the launcher read)",
                d.reason
            ),
        }
    }
    println!("  replans: {}", r.replans);
    if let Some(t) = r.executed_s {
        println!("  executed for {t:.2} s (whole run {:.2} s)", r.wall_s);
    }
    if let Some(c) = &r.cycle {
        println!(
            "  executor cycles: {} at {:.0} µs, compute min/mean/max {:.1}/{:.1}/{:.1} µs, deadline misses {}",
            c.cycles, c.period_us, c.min_us, c.mean_us, c.max_us, r.deadline_misses
        );
        if let (Some(mean), Some(max)) = (c.mean_lateness_us, c.max_lateness_us) {
            println!("  executor wake-up lateness: mean {mean:.1} µs, max {max:.1} µs");
        }
    }
    let rejected: Vec<String> = r
        .rejected_messages
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    println!(
        "  rejected: tags {}, messages: {}",
        r.rejected_tags
            .map(|t| t.to_string())
            .unwrap_or_else(|| "?".into()),
        rejected.join(", ")
    );
    let pids: Vec<String> = r.pids.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("  processes: {}", pids.join(", "));
    if let Some(p) = &r.render {
        println!("  plots in {}: {}", p.dir, p.files.join(", "));
        for e in &p.errors {
            println!("  plots: {e}");
        }
    }
    for p in &r.processes {
        if p.exit_code != Some(0) || p.panicked.is_some() {
            println!(
                "  {} ended with {}{}",
                p.name,
                match (p.exit_code, p.signal) {
                    (Some(c), _) => format!("exit code {c}"),
                    (None, Some(s)) => format!("signal {s}"),
                    _ => "unknown status".into(),
                },
                p.panicked
                    .as_ref()
                    .map(|m| format!(" ({m})"))
                    .unwrap_or_default()
            );
            for l in p.stderr_tail.iter().rev().take(5).rev() {
                println!("    | {l}");
            }
        }
    }
}

/// What the planner's line for request `id` says of the chair angle the request carried:
/// `", chair estimate 0.00° ± 0.08°"`, or nothing when the planner's report does not list it.
fn request_chair(requests: &[Value], id: u64) -> String {
    let Some(q) = requests
        .iter()
        .find(|q| q.get("request_id").and_then(Value::as_u64) == Some(id))
    else {
        return String::new();
    };
    let angle = q.get("estimate_rad").and_then(Value::as_f64);
    let std = q.get("estimate_std_rad").and_then(Value::as_f64);
    let mut line = match (angle, std) {
        (Some(a), Some(s)) => format!(
            ", chair estimate {:.2}° ± {:.2}°",
            a.to_degrees(),
            s.to_degrees()
        ),
        _ => String::new(),
    };
    // a plan that first moves an arm out of a contact (a chair knocked onto it) says so
    let escaped = q.get("escaped_contacts").and_then(Value::as_array);
    if let Some(first) = escaped.and_then(|e| e.first()).and_then(Value::as_str) {
        let more = escaped.map_or(0, Vec::len) - 1;
        line.push_str(&format!(", first escaping {first}"));
        if more > 0 {
            line.push_str(&format!(" and {more} more"));
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plan line names the chair estimate its request carried, from the planner's line
    /// for that request; without one it says nothing.
    #[test]
    fn a_plan_line_names_its_requests_chair_estimate() {
        let requests = vec![
            serde_json::json!({"request_id": 1, "estimate_rad": 0.0, "estimate_std_rad": 0.0015}),
            serde_json::json!({"request_id": 2, "estimate_rad": 0.5}),
        ];
        assert_eq!(
            request_chair(&requests, 1),
            ", chair estimate 0.00° ± 0.09°"
        );
        assert_eq!(request_chair(&requests, 2), "");
        assert_eq!(request_chair(&requests, 3), "");
        // an escape first: what it leaves
        let requests = vec![serde_json::json!({
            "request_id": 4,
            "estimate_rad": 0.35,
            "estimate_std_rad": 0.0015,
            "escaped_contacts": ["robot/l_forearm_link / object/chair_seat", "robot/l_wrist_flex_link / object/chair_seat"],
        })];
        assert_eq!(
            request_chair(&requests, 4),
            ", chair estimate 20.05° ± 0.09°, first escaping robot/l_forearm_link / object/chair_seat and 1 more"
        );
    }
    use serde_json::json;

    fn seen(reason: &str, step_index: u32, at_s: f64) -> SeenDivergence {
        SeenDivergence {
            at_s,
            reason: reason.to_string(),
            step_index,
            step_count: 6,
            tracking_error: 0.01,
            chair_error: 0.0,
        }
    }

    fn line(cycle: u64, to: &str, reason: &str, step: Option<u32>, div: Option<&str>) -> Value {
        let mut v = json!({"cycle": cycle, "from": "Executing", "to": to, "reason": reason});
        if let Some(s) = step {
            v["step"] = json!(s);
        }
        if let Some(d) = div {
            v["divergence"] = json!(d);
        }
        v
    }

    /// A stop the launcher's status stream skipped (a stale joint state that lasted a few
    /// cycles while the launcher was descheduled) is still listed, from the executor's report,
    /// and the stops it did see keep their launcher-side view.
    #[test]
    fn every_stop_in_the_executors_report_is_listed_and_the_seen_ones_keep_their_view() {
        let report = json!({"transitions": [
            line(2, "Executing { step: 0 }", "PlanAccepted", None, None),
            line(4100, "Stopping", "StaleJointState", Some(3), Some("stale_joint_state")),
            line(4101, "Replanning", "StopComplete", None, None),
            line(4900, "Stopping", "StaleJointState", Some(4), Some("stale_joint_state")),
            line(6173, "Stopping", "GraspEmpty", Some(5), Some("grasp_failed")),
        ]});
        let views = [
            seen("stale_joint_state", 4, 4.9),
            seen("grasp_failed", 5, 6.2),
        ];
        let s = stops(Some(&report), &views);
        type Listed<'a> = (&'a str, Option<u64>, Option<u32>, Option<f64>);
        let got: Vec<Listed> = s
            .iter()
            .map(|r| {
                (
                    r.reason.as_str(),
                    r.cycle,
                    r.step_index,
                    r.seen.as_ref().map(|v| v.at_s),
                )
            })
            .collect();
        assert_eq!(
            got,
            vec![
                ("stale_joint_state", Some(4100), Some(3), None),
                ("stale_joint_state", Some(4900), Some(4), Some(4.9)),
                ("grasp_failed", Some(6173), Some(5), Some(6.2)),
            ]
        );
    }

    /// Without the executor's report (it was killed), the stops are what the launcher saw.
    #[test]
    fn without_the_executors_report_the_stops_are_what_the_launcher_saw() {
        let views = [seen("tracking_error", 2, 1.5)];
        let s = stops(None, &views);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].reason, "tracking_error");
        assert_eq!(s[0].cycle, None);
        assert_eq!(s[0].step_index, Some(2));
        assert_eq!(s[0].seen.as_ref(), Some(&views[0]));
        // a report without divergences lists none, whatever the stream suggested
        let quiet = json!({"transitions": [line(2, "Done", "PlanDone", None, None)]});
        assert!(stops(Some(&quiet), &views).is_empty());
    }
}
