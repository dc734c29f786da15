//! `msp`: the launcher and offline tools of the multi-step manipulation planner.
//!
//! Subcommands: `demo` (the most complete job the project can run end to end), `run` (the
//! closed loop across the four processes), `urdf`
//! (inspect a URDF: check, forward and inverse kinematics), `plan` (fold or unfold the chair;
//! `--render` draws it), `grasps` (grasp feasibility per arm and chair angle, drawn),
//! `estimate` (chair state from tag
//! detections), and `bench` (measured figures for
//! BENCHMARKS.md). Exit codes: 0 success, 1 a well-formed request with no answer (IK found no
//! solution, a plan was not found), with the reason on stderr; 2 bad input (a malformed file,
//! an unknown link, a NaN, a value off its limits or its physical range, a zero count), with
//! one `error:` line on stderr that names the problem.

mod bench;
mod bench_estimate;
mod bench_executor;
mod bench_ipc;
mod bench_plan;
mod bench_replan;
mod demo;
mod estimate;
mod grasps;
mod output;
mod plan;
mod render;
mod run;
mod urdf;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Multi-step manipulation planning for a two-armed PR2 and a folding chair.
#[derive(Parser, Debug)]
#[command(name = "msp", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the main job: grasp reachability map, then the fold in closed loop across the four
    /// processes with one injected slip.
    Demo(demo::DemoArgs),
    /// Run a fold or unfold across the four processes (sim, estimator, planner, executor)
    /// and report.
    Run(run::RunArgs),
    /// Inspect a URDF: structure, forward and inverse kinematics.
    #[command(subcommand)]
    Urdf(urdf::UrdfCommand),
    /// Plan a chair fold or unfold: the multi-step search over stances.
    Plan(plan::PlanArgs),
    /// Grasp feasibility per arm and chair angle (the planner's checks), with reasons and a
    /// picture.
    Grasps(grasps::GraspsArgs),
    /// Estimate the chair's pose and angle from recorded tag detections.
    Estimate(estimate::EstimateArgs),
    /// Measure the project's figures (see BENCHMARKS.md).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

fn main() -> ExitCode {
    // Like every Unix tool, end quietly when the reader of our output goes away
    // (`msp ... | head`), instead of panicking on a failed print.
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Run(args) => run::run(args),
        Command::Urdf(cmd) => urdf::run(cmd),
        Command::Plan(args) => plan::run_plan(args),
        Command::Grasps(args) => grasps::run(args),
        Command::Estimate(args) => estimate::run_estimate(args),
        Command::Bench(cmd) => bench::run(cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", output::error_message(&e));
            ExitCode::from(2)
        }
    }
}
