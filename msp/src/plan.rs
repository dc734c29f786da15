//! `msp plan`: plan a fold or an unfold (or any chair angle to any other) for the PR2 and print
//! the plan, as a table or as JSON (`--json`, with every step's joint path under `--paths`).
//!
//! The plan starts from the scene's rest posture with both grippers free, or from any state
//! given with `--start-joints` and `--start-grasps` (replanning from the middle of a plan).
//!
//! Exit codes: 0 a plan was found; 1 no plan (the reason on stderr, and in the JSON with the
//! search statistics); 2 bad input: an unreadable or out-of-range input file, a start or goal
//! off the joint limits, an unknown joint or grasp, a start grasp the start joints do not hold,
//! a start state in collision (reported by the caller, one `error:` line).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use model::error::Num;
use model::{JointKind, RobotModel};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths, ARMS, ARM_DOF};
use planner::validate::{validate_chair_plan, ValidationConfig, ValidationReport};
use planner::{
    Attachment, Domain, Failure, GraspId, Plan, SearchConfig, SearchKind, SearchOutcome,
    SearchStats, Stance, WorldState,
};
use serde::Serialize;

use crate::output::{no_answer, positive_count};

/// Which canned task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Scenario {
    /// From the chair's lower joint limit (unfolded) to its upper limit (folded).
    Fold,
    /// From folded to unfolded.
    Unfold,
}

/// Which search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SearchArg {
    /// Breadth-first search (the published baseline).
    Bfs,
    /// A* with the admissible step-count heuristic.
    Astar,
}

impl From<SearchArg> for SearchKind {
    fn from(s: SearchArg) -> Self {
        match s {
            SearchArg::Bfs => SearchKind::Bfs,
            SearchArg::Astar => SearchKind::AStar,
        }
    }
}

/// The model files a plan is made for: the scene and, as overrides of the files it names, a
/// robot, a chair and a grasp set of the user's own.
#[derive(Args, Debug, Clone)]
pub struct ModelFiles {
    /// Scene file (robot base, torso, rest postures, chair pose, default model files).
    #[arg(long, default_value = "assets/scene.toml")]
    pub scene: PathBuf,
    /// Robot URDF (default: the scene's).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Chair URDF (default: the scene's).
    #[arg(long)]
    pub object: Option<PathBuf>,
    /// Grasp file (default: the scene's).
    #[arg(long)]
    pub grasps: Option<PathBuf>,
}

impl ModelFiles {
    /// The files as the chair domain's loader takes them, with `densify` extra grasps between
    /// neighbours on each tube.
    pub fn setup_paths(&self, densify: usize) -> SetupPaths {
        SetupPaths {
            scene: self.scene.clone(),
            robot: self.robot.clone(),
            object: self.object.clone(),
            grasps: self.grasps.clone(),
            densify,
        }
    }
}

/// The start state of `msp plan` (default: the scene's rest posture, both grippers free).
#[derive(Args, Debug, Clone, Default)]
pub struct StartArgs {
    /// Start arm joints as `NAME=VALUE,...` (rad); unnamed arm joints are at the scene's rest
    /// posture. The chair joint (`seat_joint=RAD`) may be given here instead of `--from`, so a
    /// row of `msp plan --json --paths` can be pasted with its `joint_names`.
    #[arg(long, default_value = "", allow_hyphen_values = true)]
    pub start_joints: String,
    /// Grasps held at the start as `ARM=GRASP,...`, ARM one of the scene's arms (for the PR2
    /// `left=GRASP,right=GRASP`; either may be left out: free).
    /// Each arm's tool frame must be at its grasp's pose at the start chair angle, within the
    /// validator's held-grasp tolerance (1 mm, 0.01 rad).
    #[arg(long, default_value = "")]
    pub start_grasps: String,
}

/// Arguments of `msp plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The task: fold (unfolded to folded) or unfold.
    #[arg(long, value_enum, default_value_t = Scenario::Fold)]
    pub scenario: Scenario,
    /// Start chair angle (rad), instead of the scenario's.
    #[arg(long, allow_hyphen_values = true)]
    pub from: Option<f64>,
    /// Goal chair angle (rad), instead of the scenario's.
    #[arg(long, allow_hyphen_values = true)]
    pub to: Option<f64>,
    /// The search.
    #[arg(long, value_enum, default_value_t = SearchArg::Astar)]
    pub search: SearchArg,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Include every step's joint path in the JSON (joint names once, one row per point).
    #[arg(long)]
    pub paths: bool,
    /// Include the independent validator's report (every plan is validated; a plan the
    /// validator rejects is refused either way).
    #[arg(long)]
    pub validate: bool,
    /// The model files.
    #[command(flatten)]
    pub files: ModelFiles,
    /// Densify the grasp set: this many extra grasps between neighbours on each tube.
    #[arg(long, default_value_t = 0)]
    pub densify: usize,
    /// Candidate chair angles spread over the joint range (the goal is added; at least 2).
    #[arg(long, default_value_t = 16, value_parser = positive_count)]
    pub angles: usize,
    /// Cap on world states sampled per stance intersection (at least 1).
    #[arg(long, default_value_t = 3, value_parser = positive_count)]
    pub samples: usize,
    /// Require both grippers to have released the chair at the goal.
    #[arg(long)]
    pub release_at_goal: bool,
    /// Check every free-arm path when its step is generated, instead of once the step lies on
    /// a plan (the published method's way; slower).
    #[arg(long)]
    pub eager_paths: bool,
    /// Threads for sampling stance intersections and for the RRT-Connect runs of a blocked
    /// transfer in parallel (same plans as one thread; at least 1).
    #[arg(long, default_value_t = 1, value_parser = positive_count)]
    pub threads: usize,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up after this many milliseconds.
    #[arg(long, default_value_t = 60_000)]
    pub time_limit_ms: u64,
    /// Draw the plan as a strip of keyframes (one panel per step) into this PNG file.
    #[arg(long, value_name = "FILE.png")]
    pub render: Option<PathBuf>,
    /// The start state.
    #[command(flatten)]
    pub start: StartArgs,
}

/// One step as `msp plan --json` prints it.
#[derive(Serialize, Debug)]
pub struct StepJson {
    /// grasp, release, move_arm or move_chair.
    pub kind: &'static str,
    /// The arm's name in the scene (none for a chair move).
    pub arm: Option<String>,
    /// The grasp taken or released.
    pub grasp: Option<String>,
    /// Chair angle at the start (rad).
    pub chair_from: f64,
    /// Chair angle at the end (rad).
    pub chair_to: f64,
    /// Points in the joint path.
    pub path_len: usize,
    /// The joint path (with `--paths`): one row per point, values in `joint_names` order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<Vec<Vec<f64>>>,
}

/// The JSON report of `msp plan`.
#[derive(Serialize, Debug)]
pub struct PlanJson {
    /// Whether a plan was found.
    pub found: bool,
    /// bfs or astar.
    pub search: &'static str,
    /// Start chair angle (rad).
    pub from: f64,
    /// Goal chair angle (rad).
    pub to: f64,
    /// Why no plan was found.
    pub reason: Option<String>,
    /// The steps.
    pub steps: Vec<StepJson>,
    /// Grasp changes made while the chair is strictly between its start and goal angle.
    pub regrasps_mid_motion: usize,
    /// Search time (ms).
    pub plan_ms: f64,
    /// Time to load the models and build the domain (ms).
    pub setup_ms: f64,
    /// Nodes expanded.
    pub expanded: u64,
    /// All search statistics.
    pub stats: SearchStats,
    /// Names of the path columns (with `--paths`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_names: Option<Vec<String>>,
    /// Independent validation (with `--validate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation: Option<ValidationReport>,
}

/// Build the report of one search; `plan` is the plan shown (the search's, unless the
/// validator rejected it).
pub fn report(
    outcome: &SearchOutcome,
    plan: Option<&Plan>,
    from: f64,
    to: f64,
    setup_ms: f64,
    paths: bool,
    validation: Option<ValidationReport>,
) -> PlanJson {
    let steps = plan
        .map(|p| {
            p.steps
                .iter()
                .map(|s| StepJson {
                    kind: planner::chair::step_name(s.kind),
                    arm: s.arm.clone(),
                    grasp: s.grasp.clone(),
                    chair_from: s.object_from.first().copied().unwrap_or(f64::NAN),
                    chair_to: s.object_to.first().copied().unwrap_or(f64::NAN),
                    path_len: s.path_len(),
                    path: paths.then(|| s.path.clone()),
                })
                .collect()
        })
        .unwrap_or_default();
    PlanJson {
        found: plan.is_some(),
        search: outcome.kind.name(),
        from,
        to,
        reason: outcome.failure().map(|f| f.to_string()),
        steps,
        regrasps_mid_motion: plan.map_or(0, |p| p.regrasps_mid_motion(from, to)),
        plan_ms: outcome.stats.elapsed_ms,
        setup_ms,
        expanded: outcome.stats.expanded,
        stats: outcome.stats.clone(),
        joint_names: match (paths, plan) {
            (true, Some(p)) => Some(
                p.robot_joints
                    .iter()
                    .chain(&p.object_joints)
                    .cloned()
                    .collect(),
            ),
            _ => None,
        },
        validation,
    }
}

/// The scenario's start and goal angles for a chair with these joint limits.
pub fn scenario_angles(scenario: Scenario, lower: f64, upper: f64) -> (f64, f64) {
    match scenario {
        Scenario::Fold => (lower, upper),
        Scenario::Unfold => (upper, lower),
    }
}

/// A start state as the command line gives it, checked against the setup.
#[derive(Debug)]
pub struct StartState {
    /// The chair angle (rad).
    pub chair: f64,
    /// Both arms' joints, left then right, in chain order.
    pub robot: Vec<f64>,
    /// The grasp each arm holds (by index in the setup's grasp set).
    pub held: [Option<GraspId>; ARMS],
}

/// Parses and checks `--start-joints` / `--start-grasps` (with the `--from` angle, if given):
/// every joint named must be an arm joint of the chains the planner moves (or the chair joint),
/// within its limits (a continuous joint within [`model::ranges::ANGLE`]); every grasp must
/// exist and be held, i.e. the arm's tool frame at the grasp's pose at the start chair angle.
pub fn start_state(
    args: &StartArgs,
    from: Option<f64>,
    default_from: f64,
    domain: &ChairDomain,
) -> anyhow::Result<StartState> {
    let setup = domain.setup();
    let chair_var = setup.chair.variables()[0].name.clone();
    let mut robot = domain.start_at_rest(default_from).robot;
    let mut chair_from_joints = None;
    let chains: Vec<&model::Chain> = (0..ARMS)
        .map(|i| domain.arm_chain(i).context("the chair domain has two arms"))
        .collect::<anyhow::Result<_>>()?;
    for (name, value) in crate::urdf::parse_named_values(&args.start_joints)
        .context("--start-joints must be NAME=VALUE,...")?
    {
        if name == chair_var {
            chair_from_joints = Some(value);
            continue;
        }
        let slot = chains.iter().enumerate().find_map(|(i, c)| {
            c.variable_names()
                .iter()
                .position(|n| *n == name)
                .map(|k| (i, k))
        });
        let Some((arm, k)) = slot else {
            let known = joint_kind(&setup.robot, &name);
            bail!(
                "--start-joints: `{name}` {}; the start state names the arm joints {} and the chair joint `{chair_var}`",
                match known {
                    Some(_) => "is not an arm joint the planner moves (it stays at the scene's value)",
                    None => "is not a joint of the robot",
                },
                chains
                    .iter()
                    .flat_map(|c| c.variable_names().iter().map(|n| format!("`{n}`")))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        };
        crate::urdf::check_continuous_value(&setup.robot, "--start-joints", &name, value)?;
        robot[arm * ARM_DOF + k] = value;
    }
    for (i, c) in chains.iter().enumerate() {
        c.check(&robot[i * ARM_DOF..(i + 1) * ARM_DOF])
            .context("--start-joints")?;
    }
    let chair = match (from, chair_from_joints) {
        (Some(a), Some(b)) if a != b => bail!(
            "--from {} and --start-joints {chair_var}={} disagree on the start chair angle",
            Num(a),
            Num(b)
        ),
        (Some(a), _) | (None, Some(a)) => a,
        (None, None) => default_from,
    };
    check_chair_angle(
        domain,
        if from.is_some() {
            "--from"
        } else {
            "the start chair angle"
        },
        chair,
    )?;
    let held = start_grasps(&args.start_grasps, domain)?;
    let tol = ValidationConfig::default();
    for (arm, g) in held.iter().enumerate() {
        let Some(g) = *g else { continue };
        let name = &setup.grasps[g as usize].name;
        let q_arm = &robot[arm * ARM_DOF..(arm + 1) * ARM_DOF];
        // either form of a half-turn-symmetric grasp holds it
        let target = domain
            .grasp_target_near(g, chair, 0.0, arm, q_arm)
            .with_context(|| format!("grasp `{name}` has no pose"))?;
        let tool = chains[arm].fk(q_arm);
        let dp = (tool.translation.vector - target.translation.vector).norm();
        let da = tool.rotation.angle_to(&target.rotation);
        if dp > tol.position_tolerance || da > tol.orientation_tolerance {
            bail!(
                "--start-grasps: the {} arm does not hold `{name}` at chair angle {:.3} rad: its tool frame is {:.4} m and {:.4} rad from the grasp pose (tolerance {} m, {} rad)",
                domain.gripper_names()[arm],
                Num(chair),
                Num(dp),
                Num(da),
                tol.position_tolerance,
                tol.orientation_tolerance
            );
        }
    }
    Ok(StartState { chair, robot, held })
}

/// The kind of a robot joint, if the robot has one of that name.
fn joint_kind(robot: &RobotModel, name: &str) -> Option<JointKind> {
    robot.joint_by_name(name).ok().map(|j| j.kind)
}

/// Parses `ARM=GRASP,...` (ARM one of the domain's arm names) into grasp indices.
fn start_grasps(text: &str, domain: &ChairDomain) -> anyhow::Result<[Option<GraspId>; ARMS]> {
    let grasps = &domain.setup().grasps;
    let arm_names = domain.gripper_names();
    let mut held = [None; ARMS];
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some((arm, grasp)) = item.split_once('=') else {
            bail!(
                "--start-grasps: `{item}` is not ARM=GRASP (ARM is {})",
                arm_names.join(" or ")
            );
        };
        let (arm, grasp) = (arm.trim(), grasp.trim());
        let Some(i) = arm_names.iter().position(|a| a == arm) else {
            bail!(
                "--start-grasps: unknown arm `{arm}` ({})",
                arm_names.join(" or ")
            );
        };
        if held[i].is_some() {
            bail!("--start-grasps: the {arm} arm is given twice");
        }
        let Some(g) = grasps.iter().position(|g| g.name == grasp) else {
            bail!(
                "--start-grasps: unknown grasp `{grasp}` for the {arm} arm ({} grasps in the set, e.g. `{}`)",
                grasps.len(),
                grasps.first().map_or("", |g| g.name.as_str())
            );
        };
        held[i] = Some(g as GraspId);
    }
    if let [Some(a), Some(b)] = held {
        if a == b {
            bail!(
                "--start-grasps: both arms hold `{}`; a grasp holds one gripper",
                grasps[a as usize].name
            );
        }
    }
    Ok(held)
}

/// Refuses a chair angle off the chair joint's limits (bad input, exit 2), naming `what`.
fn check_chair_angle(domain: &ChairDomain, what: &str, angle: f64) -> anyhow::Result<()> {
    let (lo, hi) = domain.chair_limits();
    if !angle.is_finite() {
        bail!("{what} must be a finite angle in radians");
    }
    if angle < lo - planner::chair::ANGLE_EPS || angle > hi + planner::chair::ANGLE_EPS {
        bail!(
            "{what} {} rad is outside the {} range [{}, {}] rad",
            Num(angle),
            domain.setup().chair.variables()[0].name,
            Num(lo),
            Num(hi)
        );
    }
    Ok(())
}

/// Plans as `args` asks (and validates when asked), returning the report. Bad input (the
/// start or goal off the limits, an inconsistent start state, a request the planner refuses as
/// invalid) is an error.
pub fn plan_report(args: &PlanArgs) -> anyhow::Result<PlanJson> {
    let t0 = Instant::now();
    let setup = ChairSetup::load(&args.files.setup_paths(args.densify))
        .with_context(|| format!("loading the setup from {}", args.files.scene.display()))?;
    let limits = setup
        .chair
        .variables()
        .first()
        .map(|v| v.limits)
        .context("the chair model has no joint variable")?;
    let (s_from, s_to) = scenario_angles(args.scenario, limits.lower, limits.upper);
    let to = args.to.unwrap_or(s_to);
    let opts = ChairConfig {
        angles: args.angles,
        release_at_goal: args.release_at_goal,
        lazy_paths: !args.eager_paths,
        threads: args.threads,
        ..ChairConfig::default()
    };
    let mut domain =
        ChairDomain::new(setup.clone(), opts, to).context("building the chair domain")?;
    check_chair_angle(
        &domain,
        if args.to.is_some() {
            "--to"
        } else {
            "the goal"
        },
        to,
    )?;
    let start_state = start_state(&args.start, args.from, s_from, &domain)?;
    let from = start_state.chair;
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut stance = Stance::free::<ARMS>();
    for (i, g) in start_state.held.iter().enumerate() {
        if let Some(g) = g {
            stance = stance.with(i, Attachment::Holding(*g))?;
        }
    }
    let start = WorldState {
        stance,
        object: vec![from],
        robot: start_state.robot,
    };
    let cfg = SearchConfig {
        kind: args.search.into(),
        seed: args.seed,
        samples_per_intersection: args.samples,
        time_limit: Some(Duration::from_millis(args.time_limit_ms)),
        ..SearchConfig::default()
    };
    let outcome = planner::plan(&mut domain, start, &cfg);
    if let Some(Failure::InvalidRequest(reason)) = outcome.failure() {
        bail!("the planner refused the request: {reason}");
    }
    let start_holding = start_state
        .held
        .map(|g| g.map(|g| setup.grasps[g as usize].name.clone()));
    // Every plan is replayed by the independent validator; one it rejects is not printed.
    let validation = match outcome.plan() {
        Some(p) => Some(
            validate_chair_plan(p, &setup, start_holding, to, &ValidationConfig::default())
                .context("validating the plan")?,
        ),
        None => None,
    };
    let mut rejected = None;
    if let Some(v) = validation.as_ref().filter(|v| !v.valid) {
        let reason = format!(
            "the independent validator rejected the plan: {}",
            v.errors.first().map_or("no reason given", |e| e.as_str())
        );
        rejected = Some(reason);
    }
    let shown = outcome.plan().filter(|_| rejected.is_none());
    match (&args.render, shown) {
        (Some(file), Some(p)) => crate::render::plan_strip::render_plan(&setup, p, file)?,
        (Some(file), None) => eprintln!("no plan, so {} was not drawn", file.display()),
        _ => {}
    }
    let mut rep = report(
        &outcome,
        shown,
        from,
        to,
        setup_ms,
        args.paths,
        validation.filter(|_| args.validate),
    );
    if let Some(reason) = rejected {
        rep.found = false;
        rep.reason = Some(reason);
    }
    Ok(rep)
}

/// Whether the report is a success: a plan that the validator accepted (a rejected plan is
/// reported as not found).
pub fn succeeded(rep: &PlanJson) -> bool {
    rep.found && rep.validation.as_ref().is_none_or(|v| v.valid)
}

/// Run `msp plan`.
pub fn run_plan(args: &PlanArgs) -> anyhow::Result<ExitCode> {
    let rep = plan_report(args)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
    } else {
        print_human(&rep);
    }
    if !succeeded(&rep) {
        eprintln!(
            "no plan: {}",
            rep.reason.as_deref().unwrap_or("the validator rejected it")
        );
    }
    Ok(if succeeded(&rep) {
        ExitCode::SUCCESS
    } else {
        no_answer(&failure_reason(&rep))
    })
}

/// Why a report is not a success, in one line.
pub fn failure_reason(rep: &PlanJson) -> String {
    match (&rep.reason, &rep.validation) {
        (Some(r), _) => r.clone(),
        (None, Some(v)) if !v.valid => format!(
            "the plan failed validation: {}",
            v.errors.first().map_or("no reason given", String::as_str)
        ),
        _ => "no plan".into(),
    }
}

/// Prints a plan report as a table.
pub fn print_human(rep: &PlanJson) {
    println!(
        "{} from {:.3} to {:.3} rad: {}",
        rep.search,
        rep.from,
        rep.to,
        if rep.found { "plan found" } else { "no plan" }
    );
    if let Some(r) = &rep.reason {
        println!("  reason: {r}");
    }
    for (i, s) in rep.steps.iter().enumerate() {
        println!(
            "  {:>2}. {:<10} {:<6} {:<28} chair {:.3} -> {:.3}  ({} points)",
            i + 1,
            s.kind,
            s.arm.as_deref().unwrap_or("both"),
            s.grasp.as_deref().unwrap_or("-"),
            s.chair_from,
            s.chair_to,
            s.path_len
        );
    }
    println!(
        "  regrasps mid-motion: {}; plan {:.1} ms (setup {:.1} ms); expanded {}, intersections sampled {}, IK calls {}, collision queries {}",
        rep.regrasps_mid_motion,
        rep.plan_ms,
        rep.setup_ms,
        rep.expanded,
        rep.stats.intersections_sampled,
        rep.stats.counters.ik_calls,
        rep.stats.counters.collision_queries
    );
    if let Some(v) = &rep.validation {
        println!(
            "  validation: {} ({} rows, {} collision checks, max residual {:.1e} m){}",
            if v.valid { "valid" } else { "INVALID" },
            v.rows,
            v.collision_checks,
            v.max_position_residual,
            v.errors
                .first()
                .map(|e| format!(": {e}"))
                .unwrap_or_default()
        );
    }
}
