//! The `sim` process: the simulated PR2, chair and camera behind iceoryx2 services, a thin
//! shell over [`sim::node::run_recording`].
//!
//! ```text
//! sim --instance lab2 [--scene assets/scene.toml] [--config sim.toml] [--period 0.001]
//!     [--duration S] [--seed N] [--angle RAD] [--fault slip@N|bump@[+]S:DEG|block@[+]S[:ARM]|stall@[+]S:MS]...
//!     [--record FILE]
//! ```
//!
//! `--record FILE` writes the simulated truth (chair angle, joint positions, velocities and
//! the commands they follow) as JSON lines every 10 ms, stamped with `CLOCK_MONOTONIC`
//! ([`sim::record`]; `msp run --render` plots it).
//!
//! It cleans up what dead nodes left behind, runs until SIGINT/SIGTERM (or `--duration`
//! seconds of simulated time), then prints one JSON line on stdout with its counters, the
//! final chair angle and what happened in the world (the launcher builds its report from it).
//! Logs go to stderr (`RUST_LOG`, default `info`). Exit codes: 0 a clean stop, 1 a failure
//! while running, 2 bad input (a flag, the scene, the config), with a message naming it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use model::scene::Scene;
use sim::node::{run_recording, NodeConfig, NodeError, NodeReport};
use sim::record::SimRecorder;
use sim::{Fault, Sim, SimConfig, SimEvent, SimSetup};

/// The simulated PR2, chair and camera behind iceoryx2 services.
#[derive(Parser, Debug)]
#[command(name = "sim", version, about)]
struct Args {
    /// Instance prefix of the service names (every process of one system uses the same).
    #[arg(long)]
    instance: String,
    /// Scene file (robot, chair, grasps, camera, tags); a relative path is looked up in the
    /// working directory, then in the repository the binary was built from.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Simulator settings (TOML, the fields of `sim::SimConfig`; missing fields keep their
    /// defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Loop period (s).
    #[arg(long, default_value_t = 0.001, allow_hyphen_values = true)]
    period: f64,
    /// Stop after this much simulated time (s); without it, run until a signal.
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Seed of the camera's noise and dropouts (overrides the config's).
    #[arg(long)]
    seed: Option<u64>,
    /// Initial chair angle (rad); default the chair joint's lower limit (unfolded).
    #[arg(long, allow_hyphen_values = true)]
    angle: Option<f64>,
    /// A fault to inject (repeatable): `slip@N` (the N-th gripper closing closes on nothing),
    /// `bump@SECONDS:DEGREES` (the chair is knocked), `block@SECONDS[:ARM]` (an arm stops),
    /// `stall@SECONDS:MS` (the process stops for MS milliseconds: no joint state). A time
    /// written `+SECONDS` counts from the robot's first motion instead of the start.
    #[arg(long = "fault", value_name = "FAULT")]
    faults: Vec<Fault>,
    /// Record the simulated truth to FILE: JSON lines every 10 ms of simulated time (time on
    /// CLOCK_MONOTONIC, chair angle, joint positions, velocities and commands; format in
    /// docs/ARCHITECTURE.md, "Run recordings").
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
}

/// A failure and its exit code.
struct Failure {
    code: u8,
    message: String,
}

fn bad_input(message: impl Into<String>) -> Failure {
    Failure {
        code: 2,
        message: message.into(),
    }
}

/// The repository root this binary was built in (the fallback for relative asset paths).
fn workspace() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn load_config(args: &Args) -> Result<SimConfig, Failure> {
    let mut config = match &args.config {
        None => SimConfig::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input(format!("--config {}: {e}", path.display())))?;
            toml::from_str(&text)
                .map_err(|e| bad_input(format!("--config {}: {e}", path.display())))?
        }
    };
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    Ok(config)
}

fn check_flags(args: &Args) -> Result<(), Failure> {
    if !(args.period.is_finite() && args.period > 0.0 && args.period <= 1.0) {
        return Err(bad_input(format!(
            "--period {}: must be within (0, 1] s",
            args.period
        )));
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(bad_input(format!(
                "--duration {d}: must be a positive number of seconds"
            )));
        }
    }
    if let Some(a) = args.angle {
        if !a.is_finite() {
            return Err(bad_input(format!(
                "--angle {a}: must be a finite angle (rad)"
            )));
        }
    }
    Ok(())
}

/// What the world did, counted by kind, for the report line.
fn event_counts(events: &[SimEvent]) -> serde_json::Value {
    let mut c = [0u64; 11];
    for e in events {
        let k = match e {
            SimEvent::Attached { .. } => 0,
            SimEvent::Slipped { .. } => 1,
            SimEvent::Detached { lost: false, .. } => 2,
            SimEvent::Detached { lost: true, .. } => 3,
            SimEvent::Bumped { .. } => 4,
            SimEvent::Blocked { .. } => 5,
            SimEvent::CommandTimeout { .. } => 6,
            SimEvent::Missed { .. } => 7,
            SimEvent::Stalled { .. } => 8,
            SimEvent::Pushed { .. } => 9,
            SimEvent::Jammed { .. } => 10,
        };
        c[k] += 1;
    }
    serde_json::json!({
        "attached": c[0], "slipped": c[1], "released": c[2], "lost": c[3],
        "bumped": c[4], "blocked": c[5], "command_timeouts": c[6], "missed": c[7],
        "stalled": c[8], "pushed": c[9], "jammed": c[10],
    })
}

/// Each closing that found no grasp, with the nearest free grasp: what a user needs to tell a
/// badly placed hand from a badly estimated chair.
fn misses(sim: &Sim) -> serde_json::Value {
    let grasps = sim.setup().grasps().as_slice();
    sim.events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Missed {
                time,
                arm,
                nearest,
                distance,
                angle,
            } => Some(serde_json::json!({
                "time": time,
                "arm": sim.setup().arms()[arm].name(),
                "nearest": nearest.and_then(|k| grasps.get(k)).map(|g| g.id.as_str()),
                "distance_mm": if distance.is_finite() { Some(distance * 1e3) } else { None },
                "angle_deg": if angle.is_finite() { Some(angle.to_degrees()) } else { None },
            })),
            _ => None,
        })
        .collect()
}

/// A robot-chair link pair as the report names it: `robot link / chair link`.
fn pair_names(sim: &Sim, (r, c): (model::LinkId, model::LinkId)) -> String {
    let (robot, chair) = (sim.setup().robot(), sim.setup().chair());
    format!("{} / {}", robot.links()[r.0].name, chair.links()[c.0].name)
}

/// Each knock: where it would have turned the chair, where the chair came to rest, and the
/// robot link that stopped it short.
fn knocks(sim: &Sim) -> serde_json::Value {
    sim.events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Bumped {
                time,
                from,
                to,
                knocked_to,
                stopped_by,
            } => Some(serde_json::json!({
                "time": time,
                "from_deg": from.to_degrees(),
                "to_deg": to.to_degrees(),
                "knocked_to_deg": knocked_to.to_degrees(),
                "stopped_by": stopped_by.map(|by| pair_names(sim, by)),
            })),
            _ => None,
        })
        .collect()
}

/// Each push (an arm turning a chair nobody holds) and each jam (an arm stopped by a chair
/// that could not give way): when, how far the chair turned, and the two links.
fn contacts(sim: &Sim) -> (serde_json::Value, serde_json::Value) {
    let names = |by| pair_names(sim, by);
    let mut pushes = Vec::new();
    let mut jams = Vec::new();
    for e in sim.events() {
        match *e {
            SimEvent::Pushed {
                time,
                until,
                from,
                to,
                by,
            } => pushes.push(serde_json::json!({
                "time": time,
                "until": until,
                "from_deg": from.to_degrees(),
                "to_deg": to.to_degrees(),
                "by": names(by),
            })),
            SimEvent::Jammed { time, until, by } => jams.push(serde_json::json!({
                "time": time,
                "until": until,
                "by": names(by),
            })),
            _ => {}
        }
    }
    (pushes.into(), jams.into())
}

fn report_line(report: &NodeReport, sim: &Sim) -> serde_json::Value {
    let (pushes, jams) = contacts(sim);
    let held: Vec<Option<usize>> = sim.held().collect();
    serde_json::json!({
        "cycles": report.cycles,
        "overruns": report.overruns,
        "rejected": report.rejected,
        "skipped": report.skipped,
        "max_publish_gap_us": report.max_publish_gap_us,
        "sim_time_s": sim.time(),
        "first_motion_s": sim.first_motion(),
        "chair_angle": sim.chair_angle(),
        "held": held,
        "tags_occluded": sim.tags_occluded(),
        "tags_occluded_by_chair": sim.tags_occluded_by_chair(),
        "events": event_counts(sim.events()),
        "misses": misses(sim),
        "knocks": knocks(sim),
        "pushes": pushes,
        "jams": jams,
    })
}

fn run(args: &Args) -> Result<(), Failure> {
    check_flags(args)?;
    let config = load_config(args)?;
    let scene_path = model::scene::resolve_path(&args.scene, workspace());
    let scene = Scene::from_file(&scene_path).map_err(|e| bad_input(format!("--scene: {e}")))?;
    let setup = SimSetup::from_scene(&scene).map_err(|e| bad_input(format!("--scene: {e}")))?;
    let angle = args.angle.unwrap_or(setup.chair_limits().lower);
    let mut sim = Sim::new(setup, config, &args.faults, angle).map_err(|e| {
        let flag = match e {
            sim::SimError::UnknownArm { .. } => "--fault",
            sim::SimError::Config(ref m) if m.starts_with("chair angle") => "--angle",
            _ => "--config",
        };
        bad_input(format!("{flag}: {e}"))
    })?;
    let node = NodeConfig {
        instance: args.instance.clone(),
        period: args.period,
        duration: args.duration,
    };
    tracing::info!(
        "sim `{}`: period {} s, {} fault(s)",
        args.instance,
        args.period,
        args.faults.len()
    );
    let mut recorder = match &args.record {
        None => None,
        Some(path) => Some(
            SimRecorder::create(path, &sim, args.period)
                .map_err(|e| bad_input(format!("--record {}: {e}", path.display())))?,
        ),
    };
    let result = run_recording(&mut sim, &node, recorder.as_mut());
    match result {
        Ok(report) => ipc_types::process::print_report("sim", &report_line(&report, &sim))
            .map_err(|(code, message)| Failure { code, message }),
        Err(NodeError::Names(e)) => Err(bad_input(format!("--instance: {e}"))),
        Err(e) => Err(Failure {
            code: 1,
            message: e.to_string(),
        }),
    }
}

fn main() -> ExitCode {
    ipc_types::process::init_logging();
    let args = Args::parse();
    ipc_types::process::exit_with(
        run(&args)
            .map(|()| ExitCode::SUCCESS)
            .map_err(|f| (f.code, f.message)),
    )
}
