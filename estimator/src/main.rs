//! The `estimator` process: chair estimates from the camera's tag detections over iceoryx2, a
//! thin shell over [`estimator::node::run`].
//!
//! ```text
//! estimator --instance lab2 [--scene assets/scene.toml] [--tick 0.1] [--duration S]
//! ```
//!
//! It cleans up what dead nodes left behind, sleeps on a `WaitSet` until frames come, and on
//! SIGINT/SIGTERM (or after `--duration` seconds) prints one JSON line on stdout with its
//! counters. Logs go to stderr (`RUST_LOG`, default `info`). Exit codes: 0 a clean stop,
//! 1 a failure while running, 2 bad input (a flag, the scene), with a message naming it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use estimator::node::{from_scene, run, NodeConfig, NodeError};
use estimator::AngleFilter;
use ipc_types::process::seconds;
use model::scene::Scene;

/// Chair estimates from tag detections, over iceoryx2.
#[derive(Parser, Debug)]
#[command(name = "estimator", version, about)]
struct Args {
    /// Instance prefix of the service names (every process of one system uses the same).
    #[arg(long)]
    instance: String,
    /// Scene file (chair URDF, tags, camera); a relative path is looked up in the working
    /// directory, then in the repository the binary was built from.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Without a frame for this long (s), publish the filter's prediction (its age shows).
    #[arg(long, default_value_t = 0.1, allow_hyphen_values = true)]
    tick: f64,
    /// Stop after this many seconds; without it, run until a signal.
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
}

fn main_inner(args: &Args) -> Result<(), (u8, String)> {
    let tick = seconds("--tick", args.tick, 86_400.0)?;
    let duration = args
        .duration
        .map(|d| seconds("--duration", d, 86_400.0))
        .transpose()?;
    let workspace = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let scene_path = model::scene::resolve_path(&args.scene, workspace);
    let scene = Scene::from_file(&scene_path).map_err(|e| (2, format!("--scene: {e}")))?;
    let (est, camera_pose) = from_scene(&scene).map_err(|e| (2, format!("--scene: {e}")))?;
    let config = NodeConfig {
        instance: args.instance.clone(),
        camera_pose,
        tick,
        duration,
    };
    match run(&est, AngleFilter::default(), &config) {
        Ok(report) => ipc_types::process::print_report("estimator", &report),
        Err(NodeError::Names(e)) => Err((2, format!("--instance: {e}"))),
        Err(e) => Err((1, e.to_string())),
    }
}

fn main() -> ExitCode {
    ipc_types::process::init_logging();
    let args = Args::parse();
    ipc_types::process::exit_with(main_inner(&args).map(|()| ExitCode::SUCCESS))
}
