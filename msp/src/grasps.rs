//! `msp grasps`: which grasp candidates the planner can use, per arm and chair angle, and why
//! not the others; as a table, as JSON (`--json`) and as a picture (`--render FILE.png`).
//!
//! The verdicts are the planner's own ([`ChairDomain::grasp_report`]: the IK sampler the
//! search uses, from the rest posture, its collision query with the gripper allowed to touch
//! the link it holds, and the pre-grasp posture the approach starts from; the other arm at
//! rest), and the colliding pairs are the planner's collision world's
//! ([`ChairDomain::grasp_contacts`]). `msp demo` prints the summary of the same check.
//!
//! Exit codes: 0 the check ran (whatever it found); 2 bad input (unreadable model files, an
//! angle outside the chair's range).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, ARMS};
use planner::Domain;
use serde::Serialize;

use crate::output::print_json;
use crate::plan::ModelFiles;
use crate::render::grasp_map::{render_grasps, GraspPanel};
use crate::render::world::robot_configuration;

/// Arguments of `msp grasps`.
#[derive(Args, Debug)]
pub struct GraspsArgs {
    /// Chair angles (rad), comma separated; default: unfolded, half folded and folded (the
    /// joint's lower limit, mid-range and upper limit).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub angles: Option<Vec<f64>>,
    /// Draw the grasps as a PNG picture (a panel per arm and angle).
    #[arg(long, value_name = "FILE.png")]
    pub render: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// The model files.
    #[command(flatten)]
    pub files: ModelFiles,
}

/// The verdict on one grasp, for one arm at one chair angle.
#[derive(Serialize, Debug, Clone)]
pub struct GraspCheck {
    /// The grasp's name.
    pub grasp: String,
    /// The chair link it holds.
    pub link: String,
    /// The arm (`left` or `right`).
    pub arm: String,
    /// The chair angle (rad).
    pub angle: f64,
    /// Whether the planner can take this grasp here from the rest posture.
    pub feasible: bool,
    /// `feasible`, `out_of_reach` (no IK solution), `collides` (every IK solution collides) or
    /// `pregrasp_blocked` (a collision-free solution exists but its pre-grasp posture is
    /// unreachable or collides).
    pub verdict: &'static str,
    /// The reason in words (empty when feasible).
    pub reason: String,
    /// For `collides`: the colliding pairs of parts, over all IK solutions.
    pub collisions: Vec<[String; 2]>,
}

/// What `msp grasps --json` prints.
#[derive(Serialize, Debug)]
pub struct GraspsJson {
    /// The robot model's name.
    pub robot: String,
    /// The chair model's name.
    pub chair: String,
    /// The chair angles checked (rad).
    pub angles: Vec<f64>,
    /// Grasps in the set.
    pub grasps: usize,
    /// Checks that passed.
    pub feasible: usize,
    /// Every grasp, for every arm (left, then right) and angle (in the order given).
    pub checks: Vec<GraspCheck>,
    /// Collision shapes of the planner's world.
    pub collision_shapes: usize,
    /// Pairs its collision query checks.
    pub checked_pairs: usize,
    /// Time to load the models and build the planner's domain (ms).
    pub setup_ms: f64,
    /// Time of the checks (ms).
    pub check_ms: f64,
    /// The picture written, if any.
    pub render: Option<PathBuf>,
}

/// The limits of the chair's joint (its one independent variable).
pub fn chair_limits(setup: &ChairSetup) -> anyhow::Result<model::JointLimits> {
    setup
        .chair
        .variables()
        .first()
        .map(|v| v.limits)
        .context("the chair model has no joint variable")
}

/// The chair angles asked for, or the default three, each checked against the chair's range.
fn angles_or_default(setup: &ChairSetup, angles: Option<&[f64]>) -> anyhow::Result<Vec<f64>> {
    let limits = chair_limits(setup)?;
    let angles = match angles {
        Some([]) => anyhow::bail!("--angles needs at least one angle"),
        Some(a) => a.to_vec(),
        None => vec![
            limits.lower,
            0.5 * (limits.lower + limits.upper),
            limits.upper,
        ],
    };
    for &a in &angles {
        setup
            .chair
            .check_configuration(&[a])
            .with_context(|| format!("chair angle {a} rad"))?;
    }
    Ok(angles)
}

/// Runs the planner's grasp check for every arm, angle and grasp (left arm first, then the
/// right; angles in order; grasps in the set's order).
pub fn check_grasps(domain: &mut ChairDomain, angles: &[f64]) -> anyhow::Result<Vec<GraspCheck>> {
    let arm_names = domain.gripper_names();
    let approach_cm = domain.options().approach * 100.0;
    let grasps: Vec<(String, String)> = domain
        .setup()
        .grasps
        .iter()
        .map(|g| (g.name.clone(), g.link.clone()))
        .collect();
    let mut out = Vec::new();
    for (arm, arm_name) in arm_names.iter().enumerate().take(ARMS) {
        for &angle in angles {
            for (g, (name, link)) in grasps.iter().enumerate() {
                let id = g as planner::GraspId;
                let mut collisions: Vec<[String; 2]> = Vec::new();
                let (verdict, reason) = match domain.grasp_report(arm, id, angle) {
                    '.' => ("feasible", String::new()),
                    'I' => (
                        "out_of_reach",
                        format!("out of reach: the {arm_name} arm's IK finds no solution"),
                    ),
                    'C' => {
                        for pairs in domain.grasp_contacts(arm, id, angle) {
                            for pair in pairs {
                                let (a, b) = pair.split_once(" / ").unwrap_or((&pair, ""));
                                let p = [a.to_string(), b.to_string()];
                                if !collisions.contains(&p) {
                                    collisions.push(p);
                                }
                            }
                        }
                        let named: Vec<String> =
                            collisions.iter().map(|[a, b]| format!("{a} with {b}")).collect();
                        (
                            "collides",
                            format!("every IK solution collides: {}", named.join("; ")),
                        )
                    }
                    'P' => (
                        "pregrasp_blocked",
                        format!(
                            "the grasp posture is free, but no pre-grasp posture {approach_cm:.0} cm back is reachable and free"
                        ),
                    ),
                    other => anyhow::bail!("the planner gave an unknown grasp verdict `{other}`"),
                };
                out.push(GraspCheck {
                    grasp: name.clone(),
                    link: link.clone(),
                    arm: arm_name.clone(),
                    angle,
                    feasible: verdict == "feasible",
                    verdict,
                    reason,
                    collisions,
                });
            }
        }
    }
    Ok(out)
}

/// Loads the setup, checks the angles and runs the grasp check; draws it when asked.
pub fn grasps_report(args: &GraspsArgs) -> anyhow::Result<GraspsJson> {
    let t0 = Instant::now();
    let setup = ChairSetup::load(&args.files.setup_paths(0))
        .with_context(|| format!("loading the setup from {}", args.files.scene.display()))?;
    let angles = angles_or_default(&setup, args.angles.as_deref())?;
    let mut domain = ChairDomain::new(setup, ChairConfig::default(), angles[0])
        .context("building the chair domain")?;
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    let checks = check_grasps(&mut domain, &angles)?;
    let check_ms = t1.elapsed().as_secs_f64() * 1e3;
    if let Some(file) = &args.render {
        let n = domain.setup().grasps.len();
        let panels: Vec<GraspPanel> = checks
            .chunks(n)
            .map(|c| GraspPanel {
                arm: c[0].arm.clone(),
                angle: c[0].angle,
                feasible: c.iter().map(|x| x.feasible).collect(),
            })
            .collect();
        let rest = domain.start_at_rest(angles[0]);
        let rest_q = robot_configuration(domain.setup(), &domain.robot_joint_names(), &rest.robot)?;
        render_grasps(domain.setup(), &rest_q, &panels, angles.len(), file)?;
    }
    let world = domain.collision_world();
    Ok(GraspsJson {
        robot: domain.setup().robot.name().to_string(),
        chair: domain.setup().chair.name().to_string(),
        grasps: domain.setup().grasps.len(),
        feasible: checks.iter().filter(|c| c.feasible).count(),
        collision_shapes: world.body_count(),
        checked_pairs: world.checked_pair_count(),
        angles,
        checks,
        setup_ms,
        check_ms,
        render: args.render.clone(),
    })
}

/// Run `msp grasps`.
pub fn run(args: &GraspsArgs) -> anyhow::Result<ExitCode> {
    let rep = grasps_report(args)?;
    if args.json {
        print_json(&rep)?;
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} and {} with {} grasps: the planner's grasp check (IK from the rest posture, collisions, pre-grasp), other arm at rest",
        rep.robot, rep.chair, rep.grasps
    );
    for c in rep.checks.chunks(rep.grasps.max(1)) {
        let ok: Vec<&str> = c
            .iter()
            .filter(|x| x.feasible)
            .map(|x| x.grasp.as_str())
            .collect();
        println!(
            "  {:<5} arm, chair {:.2} rad: {:>2} of {} feasible{}{}",
            c[0].arm,
            c[0].angle,
            ok.len(),
            c.len(),
            if ok.is_empty() { "" } else { ": " },
            ok.join(", ")
        );
    }
    println!(
        "{} of {} checks feasible ({:.0} ms; setup {:.0} ms); reasons with --json",
        rep.feasible,
        rep.checks.len(),
        rep.check_ms,
        rep.setup_ms
    );
    if let Some(f) = &rep.render {
        println!("picture written to {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
