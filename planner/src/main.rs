//! The `planner` process: plan requests answered over iceoryx2, a thin shell over
//! [`planner::node::run`] with the chair domain kept alive between requests.
//!
//! ```text
//! planner --instance lab2 [--scene assets/scene.toml] [--search astar|bfs] [--time-limit S]
//!         [--threads N] [--duration S]
//! ```
//!
//! It cleans up what dead nodes left behind, builds the chair domain once, sleeps on a
//! `WaitSet` until requests come and answers each with a plan or a status. On SIGINT/SIGTERM
//! (or after `--duration` seconds) it prints one JSON line on stdout: its counters and every
//! request with its status, planning time and what was reused. Logs go to stderr
//! (`RUST_LOG`, default `info`). Exit codes: 0 a clean stop, 1 a failure while running, 2 bad
//! input (a flag, the scene), with a message naming it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use ipc_types::process::seconds;
use planner::chair::{ChairConfig, ChairSetup, SetupPaths};
use planner::node::{run, NodeConfig, NodeError, NodeSettings, Planner};
use planner::{SearchConfig, SearchKind};

/// Plan requests answered over iceoryx2.
#[derive(Parser, Debug)]
#[command(name = "planner", version, about)]
struct Args {
    /// Instance prefix of the service names (every process of one system uses the same).
    #[arg(long)]
    instance: String,
    /// Scene file (robot, chair, grasps); a relative path is looked up in the working
    /// directory, then in the repository the binary was built from.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// The search: `astar` or `bfs`.
    #[arg(long, default_value = "astar")]
    search: SearchKind,
    /// Give up a request after this many seconds (answered `TimedOut`).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    time_limit: f64,
    /// Threads for sampling grasp intersections and for the RRT-Connect runs of a blocked
    /// transfer (1: none; plans do not change; default `planner::node::PROCESS_THREADS`).
    #[arg(long, default_value_t = planner::node::PROCESS_THREADS)]
    threads: usize,
    /// Stop after this many seconds; without it, run until a signal.
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
}

fn main_inner(args: &Args) -> Result<(), (u8, String)> {
    let time_limit = seconds("--time-limit", args.time_limit, 86_400.0)?;
    let duration = args
        .duration
        .map(|d| seconds("--duration", d, 86_400.0))
        .transpose()?;
    if args.threads == 0 || args.threads > 64 {
        return Err((
            2,
            format!("--threads {}: must be within 1..=64", args.threads),
        ));
    }
    let workspace = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let scene = model::scene::resolve_path(&args.scene, workspace);
    let setup = ChairSetup::load(&SetupPaths {
        scene,
        ..SetupPaths::default()
    })
    .map_err(|e| (2, format!("--scene: {e}")))?;
    let search = SearchConfig {
        kind: args.search,
        time_limit: Some(time_limit),
        ..SearchConfig::default()
    };
    let chair = ChairConfig {
        threads: args.threads,
        ..ChairConfig::default()
    };
    let mut planner = Planner::new(setup, chair, search, NodeSettings::default())
        .map_err(|e| (2, format!("--scene: {e}")))?;
    let config = NodeConfig {
        instance: args.instance.clone(),
        tick: Duration::from_millis(100),
        duration,
    };
    match run(&mut planner, &config) {
        Ok(report) => ipc_types::process::print_report("planner", &report),
        Err(NodeError::Names(e)) => Err((2, format!("--instance: {e}"))),
        Err(e) => Err((1, e.to_string())),
    }
}

fn main() -> ExitCode {
    ipc_types::process::init_logging();
    let args = Args::parse();
    ipc_types::process::exit_with(main_inner(&args).map(|()| ExitCode::SUCCESS))
}
