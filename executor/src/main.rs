//! The `executor` process: the fixed-rate executor over iceoryx2, a thin shell over
//! [`executor::node::run`].
//!
//! ```text
//! executor --instance lab2 --goal fold|unfold|RAD [--scene assets/scene.toml] [--period 0.001]
//!          [--rt] [--plan-timeout 10] [--startup-timeout 60] [--status-hz 50] [--duration S]
//!          [--record FILE]
//! ```
//!
//! `--record FILE` writes state changes, step ends, every 10th cycle record and, at the end,
//! the histogram of wake-up lateness as JSON lines stamped with `CLOCK_MONOTONIC`
//! ([`executor::record`]; `msp run --render` plots it). The loop does no I/O for it.
//!
//! It cleans up what dead nodes left behind, waits for the robot's joint state, a fresh chair
//! estimate and the planner, asks for a plan to the goal and runs it, replanning on divergence.
//! It prints one JSON line on stdout with its report when it ends: exit 0 with the goal
//! reached (or on SIGINT/SIGTERM), 1 on a fault (the arms held still), a start-up that never
//! completed or a failure, 2 on bad input (a flag, the scene), with a message naming it. Logs
//! go to stderr (`RUST_LOG`, default `info`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use executor::node::{run_recording, Models, NodeConfig, NodeError, Outcome};
use executor::rt::RtConfig;
use executor::ExecutorConfig;
use ipc_types::process::seconds;
use model::scene::Scene;

/// The loop thread's small allocations (iceoryx2's, in its publish path) come from a fixed
/// pool: see `executor::rt_alloc`.
#[global_allocator]
static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;

/// The fixed-rate executor over iceoryx2.
#[derive(Parser, Debug)]
#[command(name = "executor", version, about)]
struct Args {
    /// Instance prefix of the service names (every process of one system uses the same).
    #[arg(long)]
    instance: String,
    /// The goal: `fold` (the chair joint's upper limit), `unfold` (its lower limit) or an
    /// angle in radians.
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// Scene file (robot, arms, chair, grasps); a relative path is looked up in the working
    /// directory, then in the repository the binary was built from.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Control period (s).
    #[arg(long, default_value_t = 0.001, allow_hyphen_values = true)]
    period: f64,
    /// Real-time set-up: SCHED_FIFO 80, mlockall, pre-faulted stack, timer slack 1 ns (each
    /// skipped with a warning where not permitted).
    #[arg(long)]
    rt: bool,
    /// A plan request unanswered this long (s) by a planner still subscribed (hung): fault. A
    /// planner that is gone (killed, exited) is noticed within 0.1 s whatever this is.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    plan_timeout: f64,
    /// Longest wait (s) at start-up for joint state, a fresh chair estimate and the planner.
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true)]
    startup_timeout: f64,
    /// Status messages per second (and one on every state change).
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true)]
    status_hz: f64,
    /// Stop after this many seconds.
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Record the run to FILE as JSON lines (state changes, step ends, every 10th cycle, the
    /// lateness histogram; time on CLOCK_MONOTONIC; format in docs/ARCHITECTURE.md, "Run
    /// recordings"). Written by the telemetry thread, never by the control loop.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
}

fn main_inner(args: &Args) -> Result<Outcome, (u8, String)> {
    let period = seconds("--period", args.period, 1.0)?;
    let plan_timeout = seconds("--plan-timeout", args.plan_timeout, 86_400.0)?;
    let startup_timeout = seconds("--startup-timeout", args.startup_timeout, 86_400.0)?;
    let duration = args
        .duration
        .map(|d| seconds("--duration", d, 86_400.0))
        .transpose()?;
    if !(args.status_hz.is_finite() && args.status_hz > 0.0) {
        return Err((
            2,
            format!("--status-hz {}: must be positive", args.status_hz),
        ));
    }
    let status_every = ((1.0 / args.status_hz) / args.period).round().max(1.0) as u64;
    let workspace = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let scene_path = model::scene::resolve_path(&args.scene, workspace);
    let scene = Scene::from_file(&scene_path).map_err(|e| (2, format!("--scene: {e}")))?;
    let models = Models::from_scene(&scene).map_err(|e| (2, format!("--scene: {e}")))?;
    let chair = model::RobotModel::from_urdf_file(&scene.chair.urdf)
        .map_err(|e| (2, format!("--scene: {e}")))?;
    let limits = chair.variables()[0].limits;
    let goal = match args.goal.as_str() {
        "fold" => limits.upper,
        "unfold" => limits.lower,
        text => {
            let g: f64 = text.parse().map_err(|_| {
                (
                    2,
                    format!("--goal `{text}`: expected fold, unfold or an angle (rad)"),
                )
            })?;
            if !limits.contains(g, 1e-9) {
                return Err((
                    2,
                    format!(
                        "--goal {g}: outside the chair joint's range [{}, {}]",
                        limits.lower, limits.upper
                    ),
                ));
            }
            g
        }
    };
    let mut cfg = ExecutorConfig {
        period,
        ..ExecutorConfig::default()
    };
    // a free gripper opens to where the planner checked its fingers (one fact: the scene's)
    cfg.gripper.open = models.open_opening;
    cfg.validate().map_err(|e| (2, format!("--period: {e}")))?;
    let config = NodeConfig {
        instance: args.instance.clone(),
        goal,
        plan_timeout,
        sweep_period: Duration::from_millis(100),
        startup_timeout,
        status_every,
        duration,
    };
    let rt = args.rt.then_some(RtConfig {
        fifo_priority: Some(80),
        lock_memory: true,
        cpu: None,
        prefault_stack_bytes: 256 * 1024,
        timer_slack_ns: Some(1),
        cpu_latency_us: None,
    });
    match run_recording(&models, cfg, &config, rt.as_ref(), args.record.as_deref()) {
        Ok(report) => {
            ipc_types::process::print_report("executor", &report)?;
            Ok(report.outcome)
        }
        Err(NodeError::Names(e)) => Err((2, format!("--instance: {e}"))),
        Err(NodeError::Record(e)) => Err((2, e)),
        Err(e) => Err((1, e.to_string())),
    }
}

fn main() -> ExitCode {
    ipc_types::process::init_logging();
    let args = Args::parse();
    ipc_types::process::exit_with(main_inner(&args).map(|outcome| match outcome {
        Outcome::Done | Outcome::Signal | Outcome::Duration => ExitCode::SUCCESS,
        Outcome::Fault | Outcome::StartupTimeout => ExitCode::from(1),
    }))
}
