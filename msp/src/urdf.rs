//! `msp urdf`: check a URDF's structure, and run forward and inverse kinematics on it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use model::ik::{IkConfig, IkSolver};
use model::{JointKind, RobotModel};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rand::SeedableRng;
use serde::Serialize;

use crate::output::{error_message, no_answer, print_json, Num, PoseJson};

/// The `urdf` subcommands.
#[derive(Subcommand, Debug)]
pub enum UrdfCommand {
    /// The link/joint tree, the number of degrees of freedom, and each problem found.
    Check(CheckArgs),
    /// Forward kinematics: the pose of a link relative to another.
    Fk(FkArgs),
    /// Inverse kinematics: joint values that put a link at a pose.
    Ik(IkArgs),
}

/// Arguments of `msp urdf check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The URDF file.
    file: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `msp urdf fk`.
#[derive(Args, Debug)]
pub struct FkArgs {
    /// The URDF file.
    file: PathBuf,
    /// The link whose pose is wanted.
    #[arg(long)]
    tip: String,
    /// The link the pose is expressed in (default: the root link).
    #[arg(long)]
    base: Option<String>,
    /// Joint values as `NAME=VALUE,...` (radians or metres); unnamed joints are 0.
    #[arg(long, default_value = "")]
    joints: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Arguments of `msp urdf ik`.
#[derive(Args, Debug)]
pub struct IkArgs {
    /// The URDF file.
    file: PathBuf,
    /// The link to place.
    #[arg(long)]
    tip: String,
    /// The chain's base link (default: the root link).
    #[arg(long)]
    base: Option<String>,
    /// Target pose in the base frame: `x y z qw qx qy qz`.
    #[arg(long, allow_hyphen_values = true)]
    target: String,
    /// Seed: chain joint values in chain order (`v1 v2 ...` or `v1,v2,...`) or
    /// `NAME=VALUE,...`; default all zeros (clamped into limits).
    #[arg(long, allow_hyphen_values = true)]
    seed: Option<String>,
    /// Seed of the random restarts.
    #[arg(long, default_value_t = 1)]
    rng_seed: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs a `urdf` subcommand.
pub fn run(cmd: &UrdfCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        UrdfCommand::Check(a) => check(a),
        UrdfCommand::Fk(a) => fk(a),
        UrdfCommand::Ik(a) => ik(a),
    }
}

/// Loads a URDF; the model's errors name the file already (`ModelError::Io`, `InFile`).
fn load(file: &PathBuf) -> anyhow::Result<RobotModel> {
    Ok(RobotModel::from_urdf_file(file)?)
}

/// Parses `NAME=VALUE,NAME=VALUE` pairs.
pub fn parse_named_values(text: &str) -> anyhow::Result<Vec<(String, f64)>> {
    let mut out = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some((name, value)) = item.split_once('=') else {
            bail!("`{item}` is not NAME=VALUE");
        };
        let value: f64 = value.trim().parse().with_context(|| {
            format!(
                "joint `{}`: `{}` is not a number",
                name.trim(),
                value.trim()
            )
        })?;
        out.push((name.trim().to_string(), value));
    }
    Ok(out)
}

/// Refuses a value of a continuous joint outside [`model::ranges::ANGLE`] (the URDF gives such a
/// joint no limits, so the limit check alone would accept 1e300 rad), naming `flag`.
pub fn check_continuous_value(
    m: &RobotModel,
    flag: &str,
    name: &str,
    value: f64,
) -> anyhow::Result<()> {
    let continuous = m
        .joint_by_name(name)
        .is_ok_and(|j| j.kind == JointKind::Continuous);
    if continuous && !model::ranges::ANGLE.contains(value) {
        bail!(
            "{flag}: `{name}` (continuous) value {} is outside {}",
            Num(value),
            model::ranges::ANGLE
        );
    }
    Ok(())
}

fn parse_numbers(text: &str) -> anyhow::Result<Vec<f64>> {
    text.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .with_context(|| format!("`{s}` is not a number"))
        })
        .collect()
}

#[derive(Serialize)]
struct JointJson {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
    parent: String,
    child: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    lower: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    upper: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    velocity: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mimic: Option<String>,
}

#[derive(Serialize)]
struct ProblemJson {
    severity: &'static str,
    subject: String,
    message: String,
}

#[derive(Serialize)]
struct CheckJson {
    ok: bool,
    name: String,
    root: String,
    links: usize,
    joints: Vec<JointJson>,
    dof: usize,
    variables: Vec<String>,
    problems: Vec<ProblemJson>,
    /// Link pairs (and link-floor pairs, the root standing at the origin of a floor `z = 0`)
    /// that the allowed-collision matrix skips because they touched in every random sample:
    /// sampling cannot prove that, so they are listed for a user to judge.
    always_in_contact: Vec<String>,
    /// Link pairs per allowed-collision category.
    collision_pairs: serde_json::Value,
}

fn check(a: &CheckArgs) -> anyhow::Result<ExitCode> {
    let m = match load(&a.file) {
        Ok(m) => m,
        Err(e) => {
            if a.json {
                print_json(&serde_json::json!({
                    "ok": false,
                    "problems": [{"severity": "error", "subject": a.file.display().to_string(),
                                  "message": error_message(&e)}],
                }))?;
                return Ok(ExitCode::from(2));
            }
            return Err(e);
        }
    };
    let joints: Vec<JointJson> = m
        .joint_order()
        .iter()
        .map(|&jid| {
            let j = &m.joints()[jid.0];
            let lim = j.limits.filter(|_| j.kind != JointKind::Fixed);
            JointJson {
                name: j.name.clone(),
                kind: j.kind.as_str(),
                parent: m.link_name(j.parent).to_string(),
                child: m.link_name(j.child).to_string(),
                lower: lim.map(|l| l.lower).filter(|v| v.is_finite()),
                upper: lim.map(|l| l.upper).filter(|v| v.is_finite()),
                velocity: lim.map(|l| l.velocity),
                mimic: j.mimic.map(|mm| {
                    format!(
                        "{} x{} {}{}",
                        m.joints()[mm.leader.0].name,
                        Num(mm.multiplier),
                        if mm.offset < 0.0 { "-" } else { "+" },
                        Num(mm.offset.abs())
                    )
                }),
            }
        })
        .collect();
    let problems: Vec<ProblemJson> = model::lint::lint(&m)
        .into_iter()
        .map(|p| ProblemJson {
            severity: p.severity.as_str(),
            subject: p.subject,
            message: p.message,
        })
        .collect();
    let mut world = model::collision::CollisionWorld::new(
        m.clone(),
        nalgebra::Isometry3::identity(),
        None,
        true,
    )?;
    let acm = world.compute_allowed_collisions(2000, 7);
    let always_in_contact: Vec<String> = world
        .allowed_pairs()
        .into_iter()
        .filter(|(_, _, r)| *r == model::collision::AllowReason::Always)
        .map(|(x, y, _)| format!("{} ~ {}", world.part_name(x), world.part_name(y)))
        .collect();
    let collision_pairs = serde_json::json!({
        "adjacent": acm.adjacent, "rigid": acm.rigid, "apart": acm.apart,
        "always": acm.always, "checked": acm.checked_parts,
    });
    let out = CheckJson {
        ok: true,
        always_in_contact,
        collision_pairs,
        name: m.name().to_string(),
        root: m.link_name(m.root_link()).to_string(),
        links: m.links().len(),
        dof: m.dof(),
        variables: m.variable_names().iter().map(|s| s.to_string()).collect(),
        joints,
        problems,
    };
    if a.json {
        print_json(&out)?;
    } else {
        println!(
            "robot `{}`: {} links, {} joints, {} DOF",
            out.name,
            out.links,
            out.joints.len(),
            out.dof
        );
        print_tree(&m, m.root_link());
        if out.problems.is_empty() {
            println!("no problems found");
        }
        for p in &out.problems {
            println!("{}: {}: {}", p.severity, p.subject, p.message);
        }
        println!(
            "collision pairs: {} adjacent, {} rigid, {} provably apart, {} always in contact (skipped); {} checked",
            acm.adjacent, acm.rigid, acm.apart, acm.always, acm.checked_parts
        );
        for pair in &out.always_in_contact {
            println!("always in contact (allowed, not proven): {pair}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Deepest indentation of `msp urdf check`'s tree, in levels.
const MAX_INDENT: usize = 32;

/// Prints the link tree below `root`, depth first. Iterative (an explicit stack), so that a
/// kinematic chain thousands of links long prints instead of overflowing the stack.
fn print_tree(m: &RobotModel, root: model::LinkId) {
    println!("{}", m.link_name(root));
    let mut by_parent: Vec<Vec<&model::Joint>> = vec![Vec::new(); m.links().len()];
    for j in m.joints() {
        by_parent[j.parent.0].push(j);
    }
    let children = |link: model::LinkId| by_parent[link.0].iter().copied();
    let mut stack: Vec<(&model::Joint, usize)> = children(root).map(|j| (j, 0)).collect();
    stack.reverse();
    while let Some((j, depth)) = stack.pop() {
        let extra = match (j.kind, j.limits, j.mimic) {
            (_, _, Some(mm)) => format!(", mimic {}", m.joints()[mm.leader.0].name),
            (JointKind::Revolute | JointKind::Prismatic, Some(l), None) => {
                format!(" [{}, {}]", Num(l.lower), Num(l.upper))
            }
            _ => String::new(),
        };
        // Deep chains are indented up to a cap (a 20,000-link chain would otherwise print
        // 800 MB of spaces); past it the depth is written out.
        let indent = if depth <= MAX_INDENT {
            "  ".repeat(depth)
        } else {
            format!("{}[depth {depth}] ", "  ".repeat(MAX_INDENT))
        };
        println!(
            "{indent}`- {} ({}{}) -> {}",
            j.name,
            j.kind.as_str(),
            extra,
            m.link_name(j.child)
        );
        let start = stack.len();
        stack.extend(children(j.child).map(|c| (c, depth + 1)));
        stack[start..].reverse();
    }
}

fn fk(a: &FkArgs) -> anyhow::Result<ExitCode> {
    let m = load(&a.file)?;
    let named = parse_named_values(&a.joints)?;
    for (n, v) in &named {
        check_continuous_value(&m, "--joints", n, *v)?;
    }
    let q = m
        .configuration_from_named(named.iter().map(|(n, v)| (n.as_str(), *v)))
        .context("--joints")?;
    m.check_configuration(&q).context("--joints")?;
    let tip = m.link_id(&a.tip)?;
    let base = match &a.base {
        Some(b) => m.link_id(b)?,
        None => m.root_link(),
    };
    let poses = m.link_poses(&q);
    let pose = poses[base.0].inverse() * poses[tip.0];
    let out = PoseJson::from(&pose);
    if a.json {
        print_json(&out)?;
    } else {
        let t = out.translation;
        println!(
            "translation: {:.6} {:.6} {:.6}",
            Num(t[0]),
            Num(t[1]),
            Num(t[2])
        );
        println!("rotation:");
        for row in out.rotation {
            println!("  {:+.6} {:+.6} {:+.6}", row[0], row[1], row[2]);
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Parses `x y z qw qx qy qz` into a pose; the quaternion must be unit to within 1e-3.
pub fn parse_target(text: &str) -> anyhow::Result<Isometry3<f64>> {
    let v = parse_numbers(text)?;
    if v.len() != 7 {
        bail!(
            "target needs 7 numbers `x y z qw qx qy qz`, got {}",
            v.len()
        );
    }
    if v.iter().any(|x| !x.is_finite()) {
        bail!("target contains a value that is not finite: {text}");
    }
    if let Some(x) = v[..3]
        .iter()
        .find(|x| !model::ranges::POSITION.contains(**x))
    {
        bail!(
            "target position {} is outside the physical range {}",
            Num(*x),
            model::ranges::POSITION
        );
    }
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    let norm = q.norm();
    if (norm - 1.0).abs() > 1e-3 {
        bail!(
            "target quaternion has norm {:.6}; it must be a unit quaternion (qw qx qy qz)",
            Num(norm)
        );
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

#[derive(Serialize)]
struct IkJson {
    found: bool,
    joints: serde_json::Map<String, serde_json::Value>,
    position_residual: f64,
    orientation_residual: f64,
    iterations: usize,
    restarts: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
}

fn ik(a: &IkArgs) -> anyhow::Result<ExitCode> {
    let m = load(&a.file)?;
    let base = a
        .base
        .clone()
        .unwrap_or_else(|| m.link_name(m.root_link()).to_string());
    let chain = m.chain(&base, &a.tip)?;
    let target = parse_target(&a.target)?;
    let mut seed = vec![0.0; chain.dof()];
    if let Some(text) = &a.seed {
        if text.contains('=') {
            for (name, value) in parse_named_values(text)? {
                let Some(i) = chain.variable_names().iter().position(|n| *n == name) else {
                    bail!("seed names joint `{name}`, which is not a variable of the chain {base} -> {}", a.tip);
                };
                seed[i] = value;
            }
        } else {
            seed = parse_numbers(text)?;
            if seed.len() != chain.dof() {
                bail!(
                    "seed has {} values, the chain {base} -> {} has {} variables ({})",
                    seed.len(),
                    a.tip,
                    chain.dof(),
                    chain.variable_names().join(", ")
                );
            }
        }
        if let Some(i) = seed.iter().position(|v| !v.is_finite()) {
            bail!(
                "seed value for `{}` is not finite",
                chain.variable_names()[i]
            );
        }
        for (n, v) in chain.variable_names().iter().zip(&seed) {
            check_continuous_value(&m, "--seed", n, *v)?;
        }
        chain.check(&seed).context("--seed")?;
    } else {
        for (s, l) in seed.iter_mut().zip(chain.limits()) {
            *s = s.clamp(l.lower, l.upper);
        }
    }
    let names = chain.variable_names().to_vec();
    let solver = IkSolver::new(chain, IkConfig::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.rng_seed);
    let (out, code) = match solver.solve(&target, &seed, &mut rng) {
        Ok(sol) => (
            IkJson {
                found: true,
                joints: names
                    .iter()
                    .zip(&sol.q)
                    .map(|(n, v)| (n.clone(), serde_json::json!(v)))
                    .collect(),
                position_residual: sol.position_error,
                orientation_residual: sol.orientation_error,
                iterations: sol.iterations,
                restarts: sol.restarts,
                reason: None,
            },
            ExitCode::SUCCESS,
        ),
        Err(model::ik::IkError::NoSolution {
            best_position_error,
            best_orientation_error,
            iterations,
            restarts,
        }) => (
            IkJson {
                found: false,
                joints: serde_json::Map::new(),
                position_residual: best_position_error,
                orientation_residual: best_orientation_error,
                iterations,
                restarts,
                reason: Some(
                    "no solution within tolerance: the target is probably out of reach".into(),
                ),
            },
            ExitCode::FAILURE,
        ),
        // proven before any iteration; the residual reported is how far the target's wrist
        // point lies beyond the reach (no pose of the arm comes nearer)
        Err(e @ model::ik::IkError::OutOfReach { distance, reach }) => (
            IkJson {
                found: false,
                joints: serde_json::Map::new(),
                position_residual: distance - reach,
                orientation_residual: 0.0,
                iterations: 0,
                restarts: 0,
                reason: Some(e.to_string()),
            },
            ExitCode::FAILURE,
        ),
        Err(e) => return Err(e.into()),
    };
    if a.json {
        print_json(&out)?;
    } else if out.found {
        for (n, v) in &out.joints {
            println!("{n} = {v}");
        }
        println!(
            "residual: {:.3e} m, {:.3e} rad; {} iterations, {} restarts",
            out.position_residual, out.orientation_residual, out.iterations, out.restarts
        );
    } else {
        println!(
            "no solution (best residual {:.3e} m, {:.3e} rad after {} iterations, {} restarts)",
            out.position_residual, out.orientation_residual, out.iterations, out.restarts
        );
    }
    Ok(match (&out.reason, out.found) {
        (Some(reason), false) => no_answer(reason),
        _ => code,
    })
}
