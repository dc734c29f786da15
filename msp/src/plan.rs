//! `msp plan`: plan a fold or an unfold (or any chair angle to any other) for the PR2 and print
//! the plan, as a table or as JSON (`--json`, with every step's joint path under `--paths`).
//!
//! Exit codes: 0 a plan was found; 1 no plan (the JSON says why, with the search statistics);
//! errors in the input files are reported by the caller (exit 2).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, ValueEnum};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
use planner::validate::{validate_chair_plan, ValidationConfig, ValidationReport};
use planner::{Plan, SearchConfig, SearchKind, SearchOutcome, SearchStats};
use serde::Serialize;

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
    /// Candidate chair angles spread over the joint range (the goal is added).
    #[arg(long, default_value_t = 16)]
    pub angles: usize,
    /// Cap on world states sampled per stance intersection.
    #[arg(long, default_value_t = 3)]
    pub samples: usize,
    /// Require both grippers to have released the chair at the goal.
    #[arg(long)]
    pub release_at_goal: bool,
    /// Check every free-arm path when its step is generated, instead of once the step lies on
    /// a plan (the published method's way; slower).
    #[arg(long)]
    pub eager_paths: bool,
    /// Threads for sampling stance intersections in parallel (same plans as one thread).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up after this many milliseconds.
    #[arg(long, default_value_t = 60_000)]
    pub time_limit_ms: u64,
}

/// One step as `msp plan --json` prints it.
#[derive(Serialize, Debug)]
pub struct StepJson {
    /// grasp, release, move_arm or move_chair.
    pub kind: &'static str,
    /// left or right (none for a chair move).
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

/// Build the report of one search.
pub fn report(
    outcome: &SearchOutcome,
    from: f64,
    to: f64,
    setup_ms: f64,
    paths: bool,
    validation: Option<ValidationReport>,
) -> PlanJson {
    let plan: Option<&Plan> = outcome.plan.as_ref();
    let steps = plan
        .map(|p| {
            p.steps
                .iter()
                .map(|s| StepJson {
                    kind: s.kind.chair_name(),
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
        found: outcome.found(),
        search: outcome.kind.name(),
        from,
        to,
        reason: outcome.failure.as_ref().map(|f| f.to_string()),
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

/// Plans as `args` asks (and validates when asked), returning the report.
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
    let from = args.from.unwrap_or(s_from);
    let to = args.to.unwrap_or(s_to);
    if !from.is_finite() || !to.is_finite() {
        anyhow::bail!("--from and --to must be finite angles in radians");
    }
    let opts = ChairConfig {
        angles: args.angles,
        release_at_goal: args.release_at_goal,
        lazy_paths: !args.eager_paths,
        ..ChairConfig::default()
    };
    let mut domain =
        ChairDomain::new(setup.clone(), opts, to).context("building the chair domain")?;
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let start = domain.start_at_rest(from);
    let cfg = SearchConfig {
        kind: args.search.into(),
        seed: args.seed,
        samples_per_intersection: args.samples,
        time_limit: Some(Duration::from_millis(args.time_limit_ms)),
        ..SearchConfig::default()
    };
    let mut outcome = planner::plan(&mut domain, start, &cfg);
    // Every plan is replayed by the independent validator; one it rejects is not printed.
    let validation = match &outcome.plan {
        Some(p) => Some(
            validate_chair_plan(p, &setup, [None, None], to, &ValidationConfig::default())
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
        outcome.plan = None;
        rejected = Some(reason);
    }
    let mut rep = report(
        &outcome,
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
        ExitCode::from(1)
    })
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
