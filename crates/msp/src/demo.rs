//! `msp demo`: the main job. Until the closed loop (simulator, estimator, executor processes)
//! exists, it runs the most complete real pipeline there is: load the robot, the chair, the
//! grasps and the scene; build the collision world with its automatically computed
//! allowed-collision matrix; and, for every grasp, both arms and the chair unfolded, half folded
//! and folded, solve IK from the rest posture and check the grasping state for collisions. The
//! result is the grasp reachability map that the multi-step planner searches over.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use model::collision::{Allowances, CollisionWorld};
use model::grasps::GraspSet;
use model::ik::{IkConfig, IkSolver};
use model::scene::Scene;
use model::RobotModel;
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
    let t_start = Instant::now();
    let scene = Scene::from_file(&args.scene)
        .with_context(|| format!("loading scene {}", args.scene.display()))?;
    let robot = RobotModel::from_urdf_file(&scene.robot.urdf)
        .with_context(|| format!("loading {}", scene.robot.urdf.display()))?;
    let chair = RobotModel::from_urdf_file(&scene.chair.urdf)
        .with_context(|| format!("loading {}", scene.chair.urdf.display()))?;
    let grasps = GraspSet::from_file(&scene.chair.grasps)
        .with_context(|| format!("loading {}", scene.chair.grasps.display()))?;
    let link_names: Vec<&str> = chair.links().iter().map(|l| l.name.as_str()).collect();
    grasps.validate_links(&link_names)?;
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
    let mut world = CollisionWorld::new(
        robot.clone(),
        scene.robot.base_pose,
        Some((chair.clone(), scene.chair.pose)),
        true,
    )?;
    world.compute_allowed_collisions(2000, 1);
    let acm_ms = t_acm.elapsed().as_secs_f64() * 1e3;

    let mut rest = robot
        .configuration_from_named(scene.robot.rest.iter().map(|(k, v)| (k.as_str(), *v)))
        .context("scene rest posture")?;
    rest[robot.variable_index("torso_lift_joint")?] = scene.robot.torso_lift;
    robot
        .check_configuration(&rest)
        .context("scene rest posture")?;
    let torso_link = robot.link_id("torso_lift_link")?;
    let torso_pose = scene.robot.base_pose * robot.link_pose(&rest, torso_link)?;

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
            for g in grasps.iter() {
                let held = chair.link_id(&g.link)?;
                let target = torso_pose.inverse() * scene.chair.pose * link_poses[held.0] * g.pose;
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
                    grasp: g.id.clone(),
                    link: g.link.clone(),
                    arm: arm.to_string(),
                    angle,
                    result,
                });
            }
        }
    }
    let out = DemoJson {
        robot: robot.name().to_string(),
        robot_dof: robot.dof(),
        chair: chair.name().to_string(),
        grasps: grasps.len(),
        collision_shapes: world.body_count(),
        checked_pairs: world.checked_pair_count(),
        acm_ms,
        reachable: cells.iter().filter(|c| c.result == "ok").count(),
        angles: angles.clone(),
        cells,
        ms: t_start.elapsed().as_secs_f64() * 1e3,
    };
    if args.json {
        print_json(&out)?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} ({} DOF) and {} with {} grasps; {} collision shapes, {} pairs checked (ACM in {:.0} ms)",
        out.robot, out.robot_dof, out.chair, out.grasps, out.collision_shapes, out.checked_pairs, out.acm_ms
    );
    println!(
        "grasp reachability (IK from the rest posture + collision check), chair angle in rad:"
    );
    print!("{:<24} {:>3}", "grasp", "arm");
    for a in &angles {
        print!(" {:>10.2}", a);
    }
    println!();
    let per_row = angles.len();
    for arm in ["r", "l"] {
        for g in grasps.iter() {
            print!("{:<24} {:>3}", g.id, arm);
            for c in out
                .cells
                .iter()
                .filter(|c| c.arm == arm && c.grasp == g.id)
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
    Ok(ExitCode::SUCCESS)
}
