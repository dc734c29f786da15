//! `msp demo`: the main job, end to end.
//!
//! 1. load the robot, the chair, the grasps and the scene into the planner's chair domain and,
//!    for every grasp, both arms and the chair unfolded, half folded and folded, run the
//!    planner's grasp check (IK from the rest posture, collisions, pre-grasp posture; the same
//!    check as `msp grasps`, which also draws it) and print its summary: the grasp
//!    reachability map (offline, in this process);
//! 2. run the fold in closed loop across the four processes (`sim`, `estimator`, `planner`,
//!    `executor`, as `msp run` starts them) with one injected slip, so that the failed grasp,
//!    the stop, the replan from the fresh chair estimate and the finished fold show
//!    (`crate::run::demo`), and print `msp run`'s report.
//!
//! Exit code 0 only when the closed-loop fold reaches its goal.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::grasps::{chair_limits, grasps_report, GraspsArgs, GraspsJson};
use crate::output::print_json;

/// Arguments of `msp demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Scene file (names the robot, chair and grasp files).
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Chair angles to test (rad), comma separated; default unfolded, half and folded.
    #[arg(long)]
    angles: Option<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Leave out the reachability map and only run the closed loop.
    #[arg(long)]
    no_map: bool,
}

/// One grasp, arm and angle of the map.
#[derive(Serialize)]
struct Cell {
    grasp: String,
    link: String,
    arm: String,
    angle: f64,
    /// `ok`, or the verdict of `msp grasps` (`out_of_reach`, `collides`, `pregrasp_blocked`).
    result: String,
    /// Why not, in words (empty when `ok`).
    reason: String,
}

#[derive(Serialize)]
struct DemoJson<'a> {
    /// The closed-loop fold with its injected slip (`msp run`'s report).
    run: &'a crate::run::RunReport,
    map: Option<MapJson>,
}

#[derive(Serialize)]
struct MapJson {
    robot: String,
    chair: String,
    grasps: usize,
    collision_shapes: usize,
    checked_pairs: usize,
    /// Time to load the models and build the planner's domain (ms).
    setup_ms: f64,
    angles: Vec<f64>,
    reachable: usize,
    cells: Vec<Cell>,
    /// Time of the grasp checks (ms).
    ms: f64,
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    let map = if args.no_map {
        None
    } else {
        Some(reachability_map(args)?)
    };
    if let (Some(m), false) = (&map, args.json) {
        print_map(m);
        println!();
        println!(
            "closed loop: fold across the sim, estimator, planner and executor processes, \
             fault {}",
            crate::run::demo::DEMO_FAULT
        );
    }
    let Some(run) = crate::run::demo::closed_loop(&args.scene, args.json)? else {
        return Ok(ExitCode::from(2));
    };
    if args.json {
        print_json(&DemoJson { run: &run, map })?;
    } else {
        crate::run::print_human(&run);
    }
    Ok(crate::run::exit_code(&run))
}

/// The planner's grasp check for every grasp, arm and test angle (`msp grasps`).
fn reachability_map(args: &DemoArgs) -> anyhow::Result<MapJson> {
    let angles = match &args.angles {
        Some(text) => Some(
            text.split(',')
                .map(|s| {
                    s.trim()
                        .parse::<f64>()
                        .with_context(|| format!("`{s}` is not an angle"))
                })
                .collect::<anyhow::Result<Vec<f64>>>()?,
        ),
        None => None,
    };
    let files = crate::plan::ModelFiles {
        scene: args.scene.clone(),
        robot: None,
        object: None,
        grasps: None,
    };
    // By default: unfolded, half folded, and nearly folded (1.45 rad, where the from-below
    // seat grasps work and the from-above ones no longer do).
    let angles = match angles {
        Some(a) => a,
        None => {
            let setup = planner::chair::ChairSetup::load(&files.setup_paths(0))
                .with_context(|| format!("loading the setup from {}", args.scene.display()))?;
            let limits = chair_limits(&setup)?;
            vec![
                limits.lower,
                0.5 * (limits.lower + limits.upper),
                1.45f64.min(limits.upper),
            ]
        }
    };
    let rep: GraspsJson = grasps_report(&GraspsArgs {
        angles: Some(angles),
        render: None,
        json: args.json,
        files,
    })?;
    Ok(MapJson {
        robot: rep.robot,
        chair: rep.chair,
        grasps: rep.grasps,
        collision_shapes: rep.collision_shapes,
        checked_pairs: rep.checked_pairs,
        setup_ms: rep.setup_ms,
        angles: rep.angles,
        reachable: rep.feasible,
        cells: rep
            .checks
            .into_iter()
            .map(|c| Cell {
                grasp: c.grasp,
                link: c.link,
                arm: c.arm,
                angle: c.angle,
                result: if c.feasible {
                    "ok".to_string()
                } else {
                    c.verdict.to_string()
                },
                reason: c.reason,
            })
            .collect(),
        ms: rep.check_ms,
    })
}

/// The map's summary: how many grasp states are reachable, per arm and angle.
fn print_map(out: &MapJson) {
    println!(
        "{} and {} with {} grasps; {} collision shapes, {} pairs checked",
        out.robot, out.chair, out.grasps, out.collision_shapes, out.checked_pairs
    );
    let per_panel = out.grasps.max(1);
    let mut line = String::from("grasps reachable (planner's check, other arm at rest):");
    for c in out.cells.chunks(per_panel) {
        let ok = c.iter().filter(|x| x.result == "ok").count();
        line.push_str(&format!(" {} {:.2} rad {ok};", c[0].arm, c[0].angle));
    }
    println!("{}", line.trim_end_matches(';'));
    println!(
        "{} of {} grasp states reachable; {:.0} ms (setup {:.0} ms); `msp grasps --render FILE.png --json` draws and explains them",
        out.reachable,
        out.cells.len(),
        out.ms,
        out.setup_ms
    );
}
