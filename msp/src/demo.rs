//! `msp demo`: the main job. Until the closed loop (simulator, estimator, executor processes)
//! exists, it runs the most complete real pipeline there is:
//!
//! 1. load the robot, the chair, the grasps and the scene; build the collision world with its
//!    automatically computed allowed-collision matrix; and, for every grasp, both arms and the
//!    chair unfolded, half folded and folded, solve IK from the rest posture and check the
//!    grasping state for collisions: the grasp reachability map;
//! 2. plan the fold (unfolded to folded) and the unfold with A*, from the rest posture;
//! 3. replay each plan independently through the model (IK residuals, joint limits, collisions
//!    at fine resolution, chair moved only when held by both hands).
//!
//! Exit code 0 only when both plans are found and valid.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use model::collision::Allowances;
use model::ik::{IkConfig, IkSolver};
use planner::chair::ChairSetup;
use rand::SeedableRng;
use serde::Serialize;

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

#[derive(Serialize)]
struct Cell {
    grasp: String,
    link: String,
    arm: String,
    angle: f64,
    /// `ok`, `no_ik`, or `collision: a ~ b`.
    result: String,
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
    robot_dof: usize,
    chair: String,
    grasps: usize,
    collision_shapes: usize,
    checked_pairs: usize,
    acm_ms: f64,
    angles: Vec<f64>,
    reachable: usize,
    cells: Vec<Cell>,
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

/// Solves IK for every grasp, arm and test angle and checks each grasping state for collisions.
fn reachability_map(args: &DemoArgs) -> anyhow::Result<MapJson> {
    let t_start = Instant::now();
    // The planner's own setup and collision world, so that the map shows exactly what the
    // planner searches over.
    let files = crate::plan::ModelFiles {
        scene: args.scene.clone(),
        robot: None,
        object: None,
        grasps: None,
    };
    let setup = ChairSetup::load(&files.setup_paths(0))
        .with_context(|| format!("loading the setup from {}", args.scene.display()))?;
    let (robot, chair) = (&setup.robot, &setup.chair);
    let seat = chair.variable_index("seat_joint")?;
    let seat_limits = chair.variables()[seat].limits;
    let angles: Vec<f64> = match &args.angles {
        Some(text) => text
            .split(',')
            .map(|s| {
                s.trim()
                    .parse::<f64>()
                    .with_context(|| format!("`{s}` is not an angle"))
            })
            .collect::<anyhow::Result<_>>()?,
        None => vec![
            seat_limits.lower,
            0.5 * (seat_limits.lower + seat_limits.upper),
            1.45f64.min(seat_limits.upper),
        ],
    };
    let mut object_q = chair.zero_configuration();
    for &a in &angles {
        object_q[seat] = a;
        chair
            .check_configuration(&object_q)
            .with_context(|| format!("chair angle {a}"))?;
    }

    let t_acm = Instant::now();
    let world = setup.collision_world(2000)?;
    let acm_ms = t_acm.elapsed().as_secs_f64() * 1e3;

    // The rest posture: the torso at its planning height, each arm at its rest.
    let mut rest = setup.base_configuration();
    for (prefix, arm_rest) in ["l", "r"].iter().zip(&setup.rest) {
        robot
            .chain("torso_lift_link", &format!("{prefix}_gripper_tool_frame"))?
            .insert(arm_rest, &mut rest);
    }
    let torso_link = robot.link_id("torso_lift_link")?;
    let torso_pose = robot.link_pose(&rest, torso_link)?;
    let torso_from_chair = torso_pose.inverse() * setup.chair_pose;

    let mut scratch = world.scratch();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut cells = Vec::new();
    for arm in ["r", "l"] {
        let chain = robot.chain("torso_lift_link", &format!("{arm}_gripper_tool_frame"))?;
        let hand = robot.link_id(&format!("{arm}_gripper_palm_link"))?;
        let solver = IkSolver::new(chain.clone(), IkConfig::default());
        let mut seed = vec![0.0; chain.dof()];
        chain.extract(&rest, &mut seed);
        for &angle in &angles {
            object_q[seat] = angle;
            let link_poses = chair.link_poses(&object_q);
            for g in &setup.grasps {
                let held = chair.link_id(&g.link)?;
                let target = torso_from_chair * link_poses[held.0] * g.pose;
                let result = match solver.solve(&target, &seed, &mut rng) {
                    Err(_) => "no_ik".to_string(),
                    Ok(sol) => {
                        let mut q = rest.clone();
                        chain.insert(&sol.q, &mut q);
                        let mut allow = Allowances::none();
                        world.grasp_allowances(hand, held, &mut allow);
                        match world.first_collision(&mut scratch, &q, &object_q, &allow)? {
                            None => "ok".to_string(),
                            Some((a, b)) => {
                                format!(
                                    "collision: {} ~ {}",
                                    world.part_name(a),
                                    world.part_name(b)
                                )
                            }
                        }
                    }
                };
                cells.push(Cell {
                    grasp: g.name.clone(),
                    link: g.link.clone(),
                    arm: arm.to_string(),
                    angle,
                    result,
                });
            }
        }
    }
    Ok(MapJson {
        robot: robot.name().to_string(),
        robot_dof: robot.dof(),
        chair: chair.name().to_string(),
        grasps: setup.grasps.len(),
        collision_shapes: world.body_count(),
        checked_pairs: world.checked_pair_count(),
        acm_ms,
        reachable: cells.iter().filter(|c| c.result == "ok").count(),
        angles: angles.clone(),
        cells,
        ms: t_start.elapsed().as_secs_f64() * 1e3,
    })
}

fn print_map(out: &MapJson) {
    let angles = &out.angles;
    println!(
        "{} ({} DOF) and {} with {} grasps; {} collision shapes, {} pairs checked (ACM in {:.0} ms)",
        out.robot, out.robot_dof, out.chair, out.grasps, out.collision_shapes, out.checked_pairs, out.acm_ms
    );
    println!(
        "grasp reachability (IK from the rest posture + collision check), chair angle in rad:"
    );
    print!("{:<24} {:>3}", "grasp", "arm");
    for a in angles {
        print!(" {:>10.2}", a);
    }
    println!();
    let per_row = angles.len();
    let mut ids: Vec<&str> = Vec::new();
    for c in &out.cells {
        if !ids.contains(&c.grasp.as_str()) {
            ids.push(&c.grasp);
        }
    }
    for arm in ["r", "l"] {
        for id in &ids {
            print!("{:<24} {:>3}", id, arm);
            for c in out
                .cells
                .iter()
                .filter(|c| c.arm == arm && c.grasp == *id)
                .take(per_row)
            {
                let short = if c.result == "ok" {
                    "ok".to_string()
                } else if c.result == "no_ik" {
                    "-".to_string()
                } else {
                    "collides".to_string()
                };
                print!(" {:>10}", short);
            }
            println!();
        }
    }
    println!(
        "{} of {} grasp states reachable; {:.0} ms in all",
        out.reachable,
        out.cells.len(),
        out.ms
    );
}
