//! `msp bench plan`: planning time of the fold with A* and with BFS (median over runs, one
//! core, a fresh domain for every run so that no cache carries over), BFS with eager path
//! checks, both searches with intersections sampled on 2 threads, and optionally how both
//! searches scale with the size of the grasp set and the chair discretisation.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use planner::chair::{ChairConfig, ChairDomain, ChairGrasp, ChairSetup, SetupPaths};
use planner::{SearchConfig, SearchKind, SearchOutcome};
use serde::Serialize;

/// Arguments of `msp bench plan`.
#[derive(Args, Debug)]
pub struct BenchPlanArgs {
    /// Runs per search.
    #[arg(long, default_value_t = 10, value_parser = crate::output::positive_count)]
    pub runs: usize,
    /// Runs of BFS with eager path checks (the published method's way: with every motion
    /// certified when generated it runs into its 60 s limit, so one run is the default).
    #[arg(long, default_value_t = 1)]
    pub eager_runs: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Also measure scaling with grasp-set size and chair discretisation.
    #[arg(long)]
    pub scaling: bool,
    /// Grasp-set sizes for the scaling table.
    #[arg(long, value_delimiter = ',', default_value = "12,24,48,96")]
    pub grasp_sizes: Vec<usize>,
    /// Chair discretisations for the scaling table.
    #[arg(long, value_delimiter = ',', default_value = "8,16,32,64")]
    pub angle_sizes: Vec<usize>,
    /// Time limit of one scaling run (s).
    #[arg(long, default_value_t = 30)]
    pub scaling_limit_s: u64,
    /// The model files.
    #[command(flatten)]
    pub files: crate::plan::ModelFiles,
}

/// One scaling measurement.
#[derive(Serialize, Debug)]
pub struct ScalingRow {
    /// Grasps in the set.
    pub grasps: usize,
    /// Candidate chair angles (before the goal is added).
    pub angles: usize,
    /// bfs or astar.
    pub search: &'static str,
    /// Whether a plan was found.
    pub found: bool,
    /// Its steps.
    pub steps: usize,
    /// Planning time (ms).
    pub ms: f64,
    /// Nodes expanded.
    pub expanded: u64,
    /// Successors generated.
    pub generated: u64,
    /// Successors checked.
    pub checked: u64,
    /// IK solves.
    pub ik_calls: u64,
    /// Collision queries.
    pub collision_queries: u64,
    /// Why not found.
    pub reason: Option<String>,
}

/// The JSON report of `msp bench plan`.
#[derive(Serialize, Debug)]
pub struct BenchPlanJson {
    /// Median A* planning time of the fold (ms).
    pub astar_median_ms: f64,
    /// Median BFS planning time of the fold (ms).
    pub bfs_median_ms: f64,
    /// BFS time over A* time.
    pub bfs_over_astar: f64,
    /// Median BFS time with every path checked when its step is generated (no lazy path
    /// checks), the published method's way (ms).
    pub bfs_eager_median_ms: f64,
    /// Median BFS time with intersections sampled on 2 threads (ms).
    pub bfs_2_threads_median_ms: f64,
    /// BFS time on one thread over BFS time on 2 threads.
    pub bfs_parallel_speedup: f64,
    /// Median A* time with intersections sampled on 2 threads (ms).
    pub astar_2_threads_median_ms: f64,
    /// Steps of the plan (both searches agree).
    pub steps: usize,
    /// Steps of the BFS plan.
    pub bfs_steps: usize,
    /// A* runs (ms).
    pub astar_runs_ms: Vec<f64>,
    /// BFS runs (ms).
    pub bfs_runs_ms: Vec<f64>,
    /// Nodes expanded by A*.
    pub astar_expanded: u64,
    /// Nodes expanded by BFS.
    pub bfs_expanded: u64,
    /// IK solves of A* / BFS.
    pub ik_calls: [u64; 2],
    /// Collision queries of A* / BFS.
    pub collision_queries: [u64; 2],
    /// Median time to build the domain (models loaded once; ms).
    pub setup_median_ms: f64,
    /// Grasps in the set.
    pub grasps: usize,
    /// Threads of the main figures (the `_2_threads_` ones use 2).
    pub threads: usize,
    /// Collision shape pairs the planner checks in a whole-state query (its allowed-collision
    /// matrix skips only pairs that provably cannot touch, and pairs always in contact).
    pub pairs_checked: usize,
    /// The motion guarantee: no point of any robot or chair link moves further than this
    /// between two checked states of a motion (mm).
    pub motion_bound_mm: f64,
    /// The clearance every state along a certified motion keeps (mm).
    pub motion_margin_mm: f64,
    /// RRT-Connect runs per blocked free-arm transfer of the plan, the fastest to execute kept
    /// (`FreePathConfig::candidates`): the A* figures include them.
    pub rrt_candidates: usize,
    /// The scaling table (with `--scaling`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub scaling: Vec<ScalingRow>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn fold(
    setup: &ChairSetup,
    opts: &ChairConfig,
    kind: SearchKind,
    limit: Duration,
) -> anyhow::Result<(SearchOutcome, f64)> {
    let limits = setup
        .chair
        .variables()
        .first()
        .map(|v| v.limits)
        .context("the chair model has no joint variable")?;
    let t = Instant::now();
    let mut domain = ChairDomain::new(setup.clone(), opts.clone(), limits.upper)?;
    let setup_ms = t.elapsed().as_secs_f64() * 1e3;
    let start = domain.start_at_rest(limits.lower);
    let cfg = SearchConfig {
        kind,
        time_limit: Some(limit),
        ..SearchConfig::default()
    };
    Ok((planner::plan(&mut domain, start, &cfg), setup_ms))
}

/// A grasp set of exactly `n` grasps: the file's set densified along its tubes until it has at
/// least `n`, then `n` of them picked at evenly spaced indices (deterministic).
pub fn grasp_set_of(paths: &SetupPaths, n: usize) -> anyhow::Result<Vec<ChairGrasp>> {
    let mut k = 0;
    loop {
        let s = ChairSetup::load(&SetupPaths {
            densify: k,
            ..paths.clone()
        })?;
        if s.grasps.len() >= n || k > 64 {
            let len = s.grasps.len();
            return Ok((0..n.min(len))
                .map(|i| s.grasps[i * len / n.min(len)].clone())
                .collect());
        }
        k += 1;
    }
}

/// Run `msp bench plan`.
pub fn run_bench_plan(args: &BenchPlanArgs) -> anyhow::Result<ExitCode> {
    let paths = args.files.setup_paths(0);
    let setup = ChairSetup::load(&paths).context("loading the setup")?;
    let opts = ChairConfig::default();
    let limit = Duration::from_secs(60);
    let runs = args.runs.max(1);
    let probe = ChairDomain::new(setup.clone(), opts.clone(), 0.0)?;
    let mut a_ms = Vec::new();
    let mut b_ms = Vec::new();
    let mut setup_ms = Vec::new();
    let mut last_a = None;
    let mut last_b = None;
    for _ in 0..runs {
        let (a, s) = fold(&setup, &opts, SearchKind::AStar, limit)?;
        setup_ms.push(s);
        a_ms.push(a.stats.elapsed_ms);
        last_a = Some(a);
        let (b, _) = fold(&setup, &opts, SearchKind::Bfs, limit)?;
        b_ms.push(b.stats.elapsed_ms);
        last_b = Some(b);
    }
    let (a, b) = (last_a.context("no run")?, last_b.context("no run")?);
    let eager = ChairConfig {
        lazy_paths: false,
        ..opts.clone()
    };
    let mut e_ms = Vec::new();
    for _ in 0..args.eager_runs.max(1) {
        let (e, _) = fold(&setup, &eager, SearchKind::Bfs, limit)?;
        e_ms.push(e.stats.elapsed_ms);
    }
    let two = ChairConfig {
        threads: 2,
        ..opts.clone()
    };
    let (mut b2_ms, mut a2_ms) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        let (b2, _) = fold(&setup, &two, SearchKind::Bfs, limit)?;
        b2_ms.push(b2.stats.elapsed_ms);
        let (a2, _) = fold(&setup, &two, SearchKind::AStar, limit)?;
        a2_ms.push(a2.stats.elapsed_ms);
    }
    let b2m = median(&mut b2_ms);
    let steps = |o: &SearchOutcome| o.plan().map_or(0, |p| p.steps.len());
    let (am, bm) = (median(&mut a_ms.clone()), median(&mut b_ms.clone()));
    let mut scaling = Vec::new();
    if args.scaling {
        let lim = Duration::from_secs(args.scaling_limit_s);
        let mut push = |grasps: Vec<ChairGrasp>, angles: usize| -> anyhow::Result<()> {
            let mut s = setup.clone();
            s.grasps = grasps;
            let tuning = ChairConfig {
                angles,
                ..ChairConfig::default()
            };
            for kind in [SearchKind::AStar, SearchKind::Bfs] {
                let (r, _) = fold(&s, &tuning, kind, lim)?;
                let row = ScalingRow {
                    grasps: s.grasps.len(),
                    angles,
                    search: kind.name(),
                    found: r.found(),
                    steps: steps(&r),
                    ms: r.stats.elapsed_ms,
                    expanded: r.stats.expanded,
                    generated: r.stats.generated,
                    checked: r.stats.checked,
                    ik_calls: r.stats.counters.ik_calls,
                    collision_queries: r.stats.counters.collision_queries,
                    reason: r.failure().map(|f| f.to_string()),
                };
                if !args.json {
                    eprintln!(
                        "grasps {:>3} angles {:>3} {:<5} found {} steps {} {:>9.1} ms expanded {:>6} checked {:>6}",
                        row.grasps, row.angles, row.search, row.found, row.steps, row.ms, row.expanded, row.checked
                    );
                }
                scaling.push(row);
            }
            Ok(())
        };
        for &n in &args.grasp_sizes {
            push(grasp_set_of(&paths, n)?, opts.angles)?;
        }
        for &m in &args.angle_sizes {
            push(setup.grasps.clone(), m)?;
        }
    }
    let rep = BenchPlanJson {
        astar_median_ms: am,
        bfs_median_ms: bm,
        bfs_over_astar: bm / am,
        bfs_eager_median_ms: median(&mut e_ms),
        bfs_2_threads_median_ms: b2m,
        bfs_parallel_speedup: bm / b2m,
        astar_2_threads_median_ms: median(&mut a2_ms),
        steps: steps(&a),
        bfs_steps: steps(&b),
        astar_runs_ms: a_ms,
        bfs_runs_ms: b_ms,
        astar_expanded: a.stats.expanded,
        bfs_expanded: b.stats.expanded,
        ik_calls: [a.stats.counters.ik_calls, b.stats.counters.ik_calls],
        collision_queries: [
            a.stats.counters.collision_queries,
            b.stats.counters.collision_queries,
        ],
        setup_median_ms: median(&mut setup_ms),
        grasps: setup.grasps.len(),
        threads: opts.threads,
        pairs_checked: probe.collision_world().checked_pair_count(),
        motion_bound_mm: probe.motion_bound() * 1e3,
        motion_margin_mm: opts.free_path.motion.margin * 1e3,
        rrt_candidates: opts.free_path.candidates,
        scaling,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
    } else {
        println!(
            "fold, {} runs: A* median {:.1} ms ({} steps, {} expanded); BFS median {:.1} ms ({} steps, {} expanded); BFS/A* = {:.2}; BFS with eager path checks {:.1} ms; on 2 threads BFS {:.1} ms (speed-up {:.2}), A* {:.1} ms",
            runs, rep.astar_median_ms, rep.steps, rep.astar_expanded, rep.bfs_median_ms, rep.bfs_steps, rep.bfs_expanded, rep.bfs_over_astar, rep.bfs_eager_median_ms, rep.bfs_2_threads_median_ms, rep.bfs_parallel_speedup, rep.astar_2_threads_median_ms
        );
    }
    Ok(if a.found() && b.found() {
        ExitCode::SUCCESS
    } else {
        crate::output::no_answer("A* and BFS did not both find the fold")
    })
}
