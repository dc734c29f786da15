//! `msp demo`: the main job. Until the closed loop (simulator, estimator, executor processes)
//! exists, it runs the most complete real pipeline there is:
//!
//! 1. load the robot, the chair, the grasps and the scene into the planner's chair domain and,
//!    for every grasp, both arms and the chair unfolded, half folded and folded, run the
//!    planner's grasp check (IK from the rest posture, collisions, pre-grasp posture; the same
//!    check as `msp grasps`, which also draws it) and print its summary: the grasp
//!    reachability map;
//! 2. plan the fold (unfolded to folded) and the unfold with A*, from the rest posture;
//! 3. replay each plan independently through the model (IK residuals, joint limits, collisions
//!    at fine resolution, chair moved only when held by both hands).
//!
//! Exit code 0 only when both plans are found and valid.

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
    /// Leave out the reachability map and only plan.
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
struct DemoJson {
    fold: crate::plan::PlanJson,
    unfold: crate::plan::PlanJson,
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
    }
    let mut plans = Vec::new();
    for scenario in [crate::plan::Scenario::Fold, crate::plan::Scenario::Unfold] {
        let plan_args = crate::plan::PlanArgs {
            scenario,
            from: None,
            to: None,
            search: crate::plan::SearchArg::Astar,
            json: args.json,
            paths: false,
            validate: true,
            files: crate::plan::ModelFiles {
                scene: args.scene.clone(),
                robot: None,
                object: None,
                grasps: None,
            },
            densify: 0,
            angles: 16,
            samples: 3,
            release_at_goal: false,
            eager_paths: false,
            threads: 1,
            seed: 1,
            time_limit_ms: 60_000,
            render: None,
            start: crate::plan::StartArgs::default(),
        };
        let rep = crate::plan::plan_report(&plan_args)?;
        if !args.json {
            println!(
                "{}:",
                match scenario {
                    crate::plan::Scenario::Fold => "fold",
                    crate::plan::Scenario::Unfold => "unfold",
                }
            );
            crate::plan::print_human(&rep);
            println!();
        }
        plans.push(rep);
    }
    let ok = plans.iter().all(crate::plan::succeeded);
    let unfold = plans.pop();
    let fold = plans.pop();
    if let (Some(fold), Some(unfold)) = (fold, unfold) {
        if args.json {
            print_json(&DemoJson { fold, unfold, map })?;
        } else {
            println!(
                "fold: {} steps, {} mid-motion regrasp(s); unfold: {} steps, {} mid-motion regrasp(s); both {}",
                fold.steps.len(),
                fold.regrasps_mid_motion,
                unfold.steps.len(),
                unfold.regrasps_mid_motion,
                if ok { "planned and validated" } else { "NOT all planned and valid" }
            );
        }
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        crate::output::no_answer("the fold and the unfold were not both planned and valid")
    })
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
