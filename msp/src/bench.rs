//! `msp bench`: the project's measured figures. Each prints a human summary or, with `--json`,
//! one JSON object; BENCHMARKS.md records them with the command that produced them.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use model::collision::{AllowReason, Allowances, CollisionWorld, Part};
use model::ik::{IkConfig, IkSolver};
use model::RobotModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::output::print_json;

/// The `bench` subcommands.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Inverse kinematics of both PR2 arms on random reachable targets, beside the `k` crate.
    Ik(IkBenchArgs),
    /// Forward kinematics of both arms' tool frames, and of the whole tree.
    Fk(ModelBenchArgs),
    /// Whole world-state collision queries: PR2 links, chair links and floor.
    Collision(ModelBenchArgs),
    /// Chair estimation from tag detections: time per estimate and accuracy.
    Estimate(crate::bench_estimate::BenchEstimateArgs),
    /// Multi-step planning of the chair fold: A* beside BFS, and scaling with the branching.
    Plan(crate::bench_plan::BenchPlanArgs),
    /// The executor: cycle compute time, allocations, wake-up lateness beside cyclictest,
    /// unloaded and loaded; the fold's execution time against its bound.
    Executor(crate::bench_executor::BenchExecutorArgs),
    /// The executor <-> sim command/state round trip over iceoryx2, beside a Unix socket.
    Ipc(crate::bench_ipc::BenchIpcArgs),
    /// Replanning: plan request to plan message, cold (fresh planner) and warm (kept domain).
    Replan(crate::bench_replan::BenchReplanArgs),
}

/// Arguments of `msp bench ik`.
#[derive(Args, Debug)]
pub struct IkBenchArgs {
    /// Robot URDF.
    #[arg(long, default_value = "assets/pr2.urdf")]
    robot: PathBuf,
    /// Scene file whose arms (`[[robot.arms]]`) are the chains measured.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Targets per arm.
    #[arg(long, default_value_t = 1000, value_parser = crate::output::positive_count)]
    targets: usize,
    /// Random seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Leave out the `k` crate comparison.
    #[arg(long)]
    no_k: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `msp bench fk` and `msp bench collision`.
#[derive(Args, Debug)]
pub struct ModelBenchArgs {
    /// Scene file (robot and chair URDFs, chair pose).
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Number of random states.
    #[arg(long, default_value_t = 2000, value_parser = crate::output::positive_count)]
    states: usize,
    /// Random seed.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs a `bench` subcommand.
pub fn run(cmd: &BenchCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        BenchCommand::Ik(a) => bench_ik(a),
        BenchCommand::Fk(a) => bench_fk(a),
        BenchCommand::Collision(a) => bench_collision(a),
        BenchCommand::Estimate(a) => crate::bench_estimate::run_bench_estimate(a),
        BenchCommand::Plan(a) => crate::bench_plan::run_bench_plan(a),
        BenchCommand::Executor(a) => crate::bench_executor::run_bench_executor(a),
        BenchCommand::Ipc(a) => crate::bench_ipc::run_bench_ipc(a),
        BenchCommand::Replan(a) => crate::bench_replan::run_bench_replan(a),
    }
}

/// Median and 99th percentile of a sample (sorted in place).
pub fn percentiles(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[(((v.len() - 1) as f64) * p).round() as usize];
    (at(0.5), at(0.99))
}

#[derive(Serialize, Default)]
struct SolverFigures {
    success_rate: f64,
    median_us: f64,
    p99_us: f64,
    /// Median over the solves that succeeded.
    median_us_successful: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean_iterations: Option<f64>,
}

#[derive(Serialize)]
struct ArmFigures {
    arm: String,
    chain: String,
    dof: usize,
    msp: SolverFigures,
    #[serde(skip_serializing_if = "Option::is_none")]
    k: Option<SolverFigures>,
    /// The `k` solver at its own defaults (1 mm, 0.005 rad, 10 iterations).
    #[serde(skip_serializing_if = "Option::is_none")]
    k_defaults: Option<SolverFigures>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k_over_msp_median: Option<f64>,
}

#[derive(Serialize)]
struct IkBenchJson {
    targets_per_arm: usize,
    success_rate: f64,
    median_us: f64,
    p99_us: f64,
    position_tolerance_m: f64,
    orientation_tolerance_rad: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    k_success_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k_median_us: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k_over_msp_median: Option<f64>,
    arms: Vec<ArmFigures>,
}

fn bench_ik(a: &IkBenchArgs) -> anyhow::Result<ExitCode> {
    let robot = RobotModel::from_urdf_file(&a.robot)
        .with_context(|| format!("loading {}", a.robot.display()))?;
    let config = IkConfig::default();
    let k_robot = if a.no_k {
        None
    } else {
        Some(
            k::Chain::<f64>::from_urdf_file(&a.robot)
                .map_err(|e| anyhow::anyhow!("k crate cannot load {}: {e}", a.robot.display()))?,
        )
    };
    let scene = model::scene::Scene::from_file(&a.scene)
        .with_context(|| format!("loading scene {}", a.scene.display()))?;
    let scene_arms = model::arms::resolve_arms(&scene.robot.arms, &robot)
        .with_context(|| format!("the arms of {}", a.scene.display()))?;
    let mut arms = Vec::new();
    let mut all_times = Vec::new();
    let mut all_ok = 0usize;
    let mut k_times_all = Vec::new();
    let mut k_ok_all = 0usize;
    for scene_arm in &scene_arms {
        let arm = scene_arm.name();
        let chain = scene_arm.chain().clone();
        let tip = chain.tip().to_string();
        let solver = IkSolver::new(chain.clone(), config);
        // seeded by the name's first byte (for the PR2's arms the same seeds as `r` and `l`)
        let first_byte = arm.as_bytes().first().copied().unwrap_or(0);
        let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ first_byte as u64);
        let cases: Vec<_> = (0..a.targets)
            .map(|_| {
                let q = chain.random_configuration(&mut rng);
                (chain.fk(&q), chain.random_configuration(&mut rng))
            })
            .collect();
        let mut times = Vec::with_capacity(cases.len());
        let mut ok_times = Vec::with_capacity(cases.len());
        let mut iters = 0usize;
        for (target, seed) in &cases {
            let t0 = Instant::now();
            let r = solver.solve(target, seed, &mut rng);
            let us = t0.elapsed().as_secs_f64() * 1e6;
            times.push(us);
            if let Ok(sol) = r {
                ok_times.push(us);
                iters += sol.iterations;
            }
        }
        let ok = ok_times.len();
        all_times.extend_from_slice(&times);
        all_ok += ok;
        let (median_us, p99_us) = percentiles(&mut times);
        let msp = SolverFigures {
            success_rate: ok as f64 / cases.len() as f64,
            median_us,
            p99_us,
            median_us_successful: percentiles(&mut ok_times).0,
            mean_iterations: Some(iters as f64 / ok.max(1) as f64),
        };

        let same_tolerance = k::JacobianIkSolver::new(
            config.position_tolerance,
            config.orientation_tolerance,
            0.5,
            config.max_iterations * (config.max_restarts + 1),
        );
        let (k_fig, k_default) = match &k_robot {
            Some(kr) => {
                let mut kt = Vec::new();
                let mut kok = 0usize;
                let figs = bench_k(
                    kr,
                    &robot,
                    &chain,
                    &cases,
                    &same_tolerance,
                    &mut kt,
                    &mut kok,
                )?;
                k_times_all.extend_from_slice(&kt);
                k_ok_all += kok;
                let defaults = k::JacobianIkSolver::default();
                let (mut dt, mut dok) = (Vec::new(), 0usize);
                let dfigs = bench_k(kr, &robot, &chain, &cases, &defaults, &mut dt, &mut dok)?;
                (Some(figs), Some(dfigs))
            }
            None => (None, None),
        };
        let ratio = k_fig.as_ref().map(|k| k.median_us / msp.median_us);
        arms.push(ArmFigures {
            arm: arm.into(),
            chain: format!("{} -> {tip}", chain.base()),
            dof: chain.dof(),
            msp,
            k: k_fig,
            k_defaults: k_default,
            k_over_msp_median: ratio,
        });
    }
    let n = all_times.len();
    let (median_us, p99_us) = percentiles(&mut all_times);
    let (k_median, k_rate) = if k_robot.is_some() {
        let kn = k_times_all.len();
        (
            Some(percentiles(&mut k_times_all).0),
            Some(k_ok_all as f64 / kn.max(1) as f64),
        )
    } else {
        (None, None)
    };
    let out = IkBenchJson {
        targets_per_arm: a.targets,
        success_rate: all_ok as f64 / n.max(1) as f64,
        median_us,
        p99_us,
        position_tolerance_m: config.position_tolerance,
        orientation_tolerance_rad: config.orientation_tolerance,
        k_success_rate: k_rate,
        k_median_us: k_median,
        k_over_msp_median: k_median.map(|k| k / median_us),
        arms,
    };
    if a.json {
        print_json(&out)?;
    } else {
        println!(
            "msp IK: success {:.4}, median {:.2} us, p99 {:.2} us over {} targets",
            out.success_rate, out.median_us, out.p99_us, n
        );
        if let (Some(r), Some(m)) = (out.k_success_rate, out.k_median_us) {
            println!(
                "k IK:   success {r:.4}, median {m:.2} us (k/msp median {:.1}x)",
                m / out.median_us
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The same targets through the `k` crate's Jacobian IK (which has no restarts). The main
/// comparison gives it our tolerances and an iteration cap equal to our whole budget.
#[allow(clippy::too_many_arguments)]
fn bench_k(
    kr: &k::Chain<f64>,
    robot: &RobotModel,
    chain: &model::Chain,
    cases: &[(nalgebra::Isometry3<f64>, Vec<f64>)],
    solver: &k::JacobianIkSolver<f64>,
    times: &mut Vec<f64>,
    ok: &mut usize,
) -> anyhow::Result<SolverFigures> {
    use k::InverseKinematicsSolver;
    let tip = chain.tip();
    let end = kr
        .find_link(tip)
        .ok_or_else(|| anyhow::anyhow!("k: no link {tip}"))?;
    let first_joint = chain
        .variable_names()
        .first()
        .context("the arm's chain has no joint")?;
    let first = kr
        .find(first_joint)
        .ok_or_else(|| anyhow::anyhow!("k: no joint {first_joint}"))?;
    // The arm's first joint hangs from the torso, outside the serial chain: k needs the whole
    // tree's transforms cached once before it can update the arm alone.
    kr.update_transforms();
    let serial = k::SerialChain::from_end_to_root(end, first);
    // k works in its root frame; our targets are in the chain's base at the zero torso.
    let torso = robot.link_pose(&robot.zero_configuration(), robot.link_id(chain.base())?)?;
    let mut ok_times = Vec::new();
    for (target, seed) in cases {
        let world = torso * target;
        let kt = to_k_isometry(&world);
        serial.set_joint_positions_clamped(seed);
        let t0 = Instant::now();
        let r = solver.solve(&serial, &kt);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        times.push(us);
        if r.is_ok() {
            *ok += 1;
            ok_times.push(us);
        }
    }
    let (median_us, p99_us) = percentiles(&mut times.clone());
    Ok(SolverFigures {
        success_rate: *ok as f64 / cases.len().max(1) as f64,
        median_us,
        p99_us,
        median_us_successful: percentiles(&mut ok_times).0,
        mean_iterations: None,
    })
}

/// nalgebra 0.35 to the `k` crate's nalgebra, through plain numbers.
fn to_k_isometry(p: &nalgebra::Isometry3<f64>) -> k::Isometry3<f64> {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    k::Isometry3::from_parts(
        k::Translation3::new(t.x, t.y, t.z),
        k::UnitQuaternion::from_quaternion(k::nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

struct SceneModels {
    robot: RobotModel,
    chair: RobotModel,
    robot_base: nalgebra::Isometry3<f64>,
    chair_pose: nalgebra::Isometry3<f64>,
    torso_joint: String,
    torso_lift: f64,
    arms: Vec<model::arms::Arm>,
}

fn load_scene(path: &PathBuf) -> anyhow::Result<SceneModels> {
    let scene = model::scene::Scene::from_file(path)
        .with_context(|| format!("loading scene {}", path.display()))?;
    let robot = RobotModel::from_urdf_file(&scene.robot.urdf)
        .with_context(|| format!("loading {}", scene.robot.urdf.display()))?;
    let chair = RobotModel::from_urdf_file(&scene.chair.urdf)
        .with_context(|| format!("loading {}", scene.chair.urdf.display()))?;
    let arms = model::arms::resolve_arms(&scene.robot.arms, &robot)
        .with_context(|| format!("the arms of {}", path.display()))?;
    Ok(SceneModels {
        robot,
        chair,
        robot_base: scene.robot.base_pose,
        chair_pose: scene.chair.pose,
        torso_joint: scene.robot.torso_joint,
        torso_lift: scene.robot.torso_lift,
        arms,
    })
}

/// Median time per call in ns, timing batches of `batch` calls.
fn time_batches(batches: usize, batch: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut per_call = Vec::with_capacity(batches);
    for b in 0..batches {
        let t0 = Instant::now();
        for i in 0..batch {
            f(b * batch + i);
        }
        per_call.push(t0.elapsed().as_secs_f64() * 1e9 / batch as f64);
    }
    percentiles(&mut per_call).0
}

fn bench_fk(a: &ModelBenchArgs) -> anyhow::Result<ExitCode> {
    let s = load_scene(&a.scene)?;
    let [l, r] = match &s.arms[..] {
        [l, r] => [l.chain(), r.chain()],
        other => anyhow::bail!(
            "the FK benchmark needs two arms, the scene has {}",
            other.len()
        ),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let n = a.states.max(1);
    let qs: Vec<(Vec<f64>, Vec<f64>)> = (0..n)
        .map(|_| {
            (
                r.random_configuration(&mut rng),
                l.random_configuration(&mut rng),
            )
        })
        .collect();
    let mut sink = 0.0;
    let both_arms_ns = time_batches(200, 500, |i| {
        let (qr, ql) = &qs[i % n];
        let a = r.fk(qr);
        let b = l.fk(ql);
        sink += a.translation.vector.x + b.translation.vector.x;
    });
    let full: Vec<Vec<f64>> = (0..n)
        .map(|_| s.robot.random_configuration(&mut rng))
        .collect();
    let mut poses = vec![nalgebra::Isometry3::identity(); s.robot.links().len()];
    let tree_ns = time_batches(200, 200, |i| {
        s.robot.link_poses_into(&full[i % n], &mut poses);
        sink += poses[1].translation.vector.x;
    });
    let mut cols = [nalgebra::Vector6::zeros(); model::MAX_CHAIN_DOF];
    let jac_ns = time_batches(200, 500, |i| {
        let p = r.fk_jacobian_into(&qs[i % n].0, &mut cols);
        sink += p.translation.vector.x + cols[0][0];
    });
    std::hint::black_box(sink);
    let out = serde_json::json!({
        "both_arms_fk_ns": both_arms_ns,
        "whole_tree_fk_ns": tree_ns,
        "links": s.robot.links().len(),
        "arm_fk_and_jacobian_ns": jac_ns,
    });
    if a.json {
        print_json(&out)?;
    } else {
        println!("FK both arms: {both_arms_ns:.0} ns; whole tree ({} links): {tree_ns:.0} ns; one arm FK+Jacobian: {jac_ns:.0} ns", s.robot.links().len());
    }
    Ok(ExitCode::SUCCESS)
}

fn bench_collision(a: &ModelBenchArgs) -> anyhow::Result<ExitCode> {
    let s = load_scene(&a.scene)?;
    let torso = s.robot.variable_index(&s.torso_joint)?;
    let make = || {
        CollisionWorld::new(
            s.robot.clone(),
            s.robot_base,
            Some((s.chair.clone(), s.chair_pose)),
            true,
        )
    };
    let t0 = Instant::now();
    let mut world = make()?;
    let acm = world.compute_allowed_collisions(2000, a.seed);
    let acm_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let n = a.states.max(1);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..n)
        .map(|_| {
            let mut q = s.robot.random_configuration(&mut rng);
            q[torso] = s.torso_lift;
            (q, s.chair.random_configuration(&mut rng))
        })
        .collect();
    let allow = Allowances::none();
    // The cost of each category: the world with the pairs skipped up to that category.
    let allowed = world.allowed_pairs();
    let mut categories = Vec::new();
    for (name, reasons) in [
        ("adjacent", &[AllowReason::Adjacent][..]),
        (
            "adjacent+rigid",
            &[AllowReason::Adjacent, AllowReason::Rigid][..],
        ),
        (
            "adjacent+rigid+apart (sound)",
            &[
                AllowReason::Adjacent,
                AllowReason::Rigid,
                AllowReason::Apart,
            ][..],
        ),
        (
            "sound+always (the planner's)",
            &[
                AllowReason::Adjacent,
                AllowReason::Rigid,
                AllowReason::Apart,
                AllowReason::Always,
            ][..],
        ),
    ] {
        let mut w = make()?;
        let pairs: Vec<(Part, Part)> = allowed
            .iter()
            .filter(|(_, _, r)| reasons.contains(r))
            .map(|&(x, y, _)| (x, y))
            .collect();
        for r in reasons {
            let these: Vec<(Part, Part)> = allowed
                .iter()
                .filter(|(_, _, q)| q == r)
                .map(|&(x, y, _)| (x, y))
                .filter(|p| pairs.contains(p))
                .collect();
            w.allow_all(&these, *r);
        }
        let mut scratch = w.scratch();
        let free: Vec<usize> = (0..n)
            .filter(|&i| {
                !w.in_collision(&mut scratch, &states[i].0, &states[i].1, &allow)
                    .unwrap_or(true)
            })
            .collect();
        let mut hits = 0usize;
        let all_ns = time_batches(100, n.min(200), |i| {
            let (rq, oq) = &states[i % n];
            if let Ok(true) = w.in_collision(&mut scratch, rq, oq, &allow) {
                hits += 1;
            }
        });
        let nf = free.len().max(1);
        let free_ns = if free.is_empty() {
            f64::NAN
        } else {
            time_batches(100, nf.min(200), |i| {
                let (rq, oq) = &states[free[i % nf]];
                if let Ok(true) = w.in_collision(&mut scratch, rq, oq, &allow) {
                    hits += 1;
                }
            })
        };
        let clearance_ns = if free.is_empty() {
            f64::NAN
        } else {
            time_batches(100, nf.min(200), |i| {
                let (rq, oq) = &states[free[i % nf]];
                if let Ok(c) = w.clearance(&mut scratch, rq, oq, &allow, None, 0.043) {
                    hits += c.pair.is_some() as usize;
                }
            })
        };
        std::hint::black_box(hits);
        categories.push(serde_json::json!({
            "skipped": name,
            "checked_pairs": w.checked_pair_count(),
            "median_us_random_states": all_ns / 1e3,
            "median_us_collision_free_states": free_ns / 1e3,
            "median_us_clearance_free_states": clearance_ns / 1e3,
            "collision_free_fraction": free.len() as f64 / n as f64,
        }));
    }
    let always: Vec<String> = allowed
        .iter()
        .filter(|(_, _, r)| *r == AllowReason::Always)
        .map(|&(x, y, _)| format!("{} ~ {}", world.part_name(x), world.part_name(y)))
        .collect();
    // the headline figures are those of the planner's matrix (the last category)
    let planner_row = categories.last().cloned().unwrap_or_default();
    let out = serde_json::json!({
        "median_us_random_states": planner_row["median_us_random_states"],
        "median_us_collision_free_states": planner_row["median_us_collision_free_states"],
        "median_us_clearance_free_states": planner_row["median_us_clearance_free_states"],
        "collision_free_fraction": planner_row["collision_free_fraction"],
        "shapes": world.body_count(),
        "checked_pairs": world.checked_pair_count(),
        "acm": {"adjacent": acm.adjacent, "rigid": acm.rigid, "apart": acm.apart, "always": acm.always, "checked_link_pairs": acm.checked_parts, "samples": acm.samples, "ms": acm_ms},
        "always_in_contact": always,
        "categories": categories,
    });
    if a.json {
        print_json(&out)?;
    } else {
        println!(
            "{} shapes; link pairs skipped: {} adjacent, {} rigid, {} apart, {} always in contact; {} link pairs ({} shape pairs) checked",
            world.body_count(), acm.adjacent, acm.rigid, acm.apart, acm.always, acm.checked_parts, world.checked_pair_count()
        );
        for c in &categories {
            println!("  skipping {}: {} shape pairs, median {:.2} us (random states), {:.2} us (free states), clearance {:.2} us", c["skipped"].as_str().unwrap_or(""), c["checked_pairs"], c["median_us_random_states"].as_f64().unwrap_or(f64::NAN), c["median_us_collision_free_states"].as_f64().unwrap_or(f64::NAN), c["median_us_clearance_free_states"].as_f64().unwrap_or(f64::NAN));
        }
    }
    Ok(ExitCode::SUCCESS)
}
