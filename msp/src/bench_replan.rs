//! `msp bench replan`: how long a replan takes, from the plan request to the plan message,
//! cold (a planner just built, its caches empty) and warm (the planner process's domain and
//! caches kept from earlier requests, as in a run).
//!
//! The requests are the replans a run makes: one from the start of every step of the fold
//! (the stance, the arm joints and the chair angle where that step begins, e.g. after a grasp
//! that slipped), each to the folded chair. Each goes through the planner process's own code:
//! the wire `PlanRequest` is converted by `planner::node`, answered by
//! `planner::node::Planner::answer` into a wire `Plan`. The time measured is from the request
//! to the written plan message, in process: the iceoryx2 transport adds microseconds
//! (`msp bench ipc`), and the executor's first command follows in its next cycle (1 ms).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::Args;
use ipc_types::{Message, Plan as WirePlan, PlanRequest, PlanStatus, StepKind};
use planner::chair::{ChairConfig, ChairSetup, SetupPaths};
use planner::node::{request_to_wire, NodeSettings, Planner, StartRequest};
use planner::{Attachment, SearchConfig, SearchKind, Stance, WorldState};
use serde::Serialize;

use crate::bench::percentiles;
use crate::output::print_json;

/// Arguments of `msp bench replan`.
#[derive(Args, Debug)]
pub struct BenchReplanArgs {
    /// Scene file.
    #[arg(long, default_value = "assets/scene.toml")]
    scene: PathBuf,
    /// Rounds over the replan requests (warm figures pool every round).
    #[arg(long, default_value_t = 3, value_parser = crate::output::positive_count)]
    rounds: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct ReplanFigures {
    /// Warm replans (a run's replans are answered warm): median and largest (ms).
    replan_p50_ms: f64,
    replan_max_ms: f64,
    /// Each request answered by a planner just built (caches empty), median (ms).
    cold_p50_ms: f64,
    /// Each request answered by a planner that answered the fold and the others before, median
    /// (ms).
    warm_p50_ms: f64,
    /// warm_p50 / cold_p50 (goal <= 0.2).
    warm_over_cold: f64,
    /// Building the planner (models, collision world, allowed-collision matrix), median (ms):
    /// not part of the cold figure.
    build_p50_ms: f64,
    /// Requests per round (one per step of the fold).
    requests: usize,
    rounds: usize,
    /// What is timed.
    measured: &'static str,
}

fn planner(setup: &ChairSetup) -> anyhow::Result<Planner> {
    let search = SearchConfig {
        kind: SearchKind::AStar,
        time_limit: Some(Duration::from_secs(30)),
        ..SearchConfig::default()
    };
    Planner::new(
        setup.clone(),
        ChairConfig::default(),
        search,
        NodeSettings::default(),
    )
    .context("building the planner")
}

/// Answers `req`, checks it is a plan, returns the time (ms).
fn timed(p: &mut Planner, req: &PlanRequest, out: &mut WirePlan) -> anyhow::Result<f64> {
    let t = Instant::now();
    let a = p.answer(req, out);
    let ms = t.elapsed().as_secs_f64() * 1e3;
    if out.status() != Some(PlanStatus::Ok) {
        bail!(
            "request {} answered {} ({})",
            req.request_id,
            a.status,
            a.reason.unwrap_or_default()
        );
    }
    Ok(ms)
}

/// The replan requests: one from the start of every step of `plan`.
fn step_requests(
    plan: &WirePlan,
    p: &Planner,
    joints: &[f64],
    goal: f64,
) -> anyhow::Result<Vec<PlanRequest>> {
    let shape = p.shape();
    let n = plan.joint_ids().len();
    let mut stance = Stance::all_free(shape.grippers)?;
    let mut out = Vec::new();
    for (k, step) in plan.steps().iter().enumerate() {
        let first = plan
            .step_rows(k)
            .and_then(|mut rows| rows.next())
            .context("a step without rows")?;
        let r = StartRequest {
            request_id: 100 + k as u64,
            start: WorldState {
                stance,
                object: vec![first[n]],
                robot: first[..n].to_vec(),
            },
            goal,
            chair_pose: p.domain().setup().chair_pose,
        };
        out.push(request_to_wire(&r, shape, joints, 0.0)?);
        match step.kind() {
            Some(StepKind::Grasp) => {
                stance = stance.with(step.arm as usize, Attachment::Holding(step.grasp))?;
            }
            Some(StepKind::Release) => {
                stance = stance.with(step.arm as usize, Attachment::Free)?;
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Runs `msp bench replan`.
pub fn run_bench_replan(args: &BenchReplanArgs) -> anyhow::Result<ExitCode> {
    let setup = ChairSetup::load(&SetupPaths {
        scene: args.scene.clone(),
        ..SetupPaths::default()
    })?;
    let (open, folded) = {
        let l = setup.chair.variables()[0].limits;
        (l.lower, l.upper)
    };
    let mut out = WirePlan::new_boxed();
    let mut warm = planner(&setup)?;
    // the run's first request: the fold from the rest posture
    let mut rest = setup.base_configuration();
    for (a, &v) in warm
        .shape()
        .joint_ids
        .clone()
        .iter()
        .zip(setup.rest.iter().flatten())
    {
        rest[*a] = v;
    }
    let start = StartRequest {
        request_id: 1,
        start: WorldState {
            stance: Stance::all_free(warm.shape().grippers)?,
            object: vec![open],
            robot: setup.rest.iter().flatten().copied().collect(),
        },
        goal: folded,
        chair_pose: setup.chair_pose,
    };
    let first = request_to_wire(&start, warm.shape(), &rest, 0.0)?;
    timed(&mut warm, &first, &mut out)?;
    let requests = step_requests(&out, &warm, &rest, folded)?;

    let (mut cold, mut hot, mut build) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..args.rounds {
        for req in &requests {
            let t = Instant::now();
            let mut fresh = planner(&setup)?;
            build.push(t.elapsed().as_secs_f64() * 1e3);
            cold.push(timed(&mut fresh, req, &mut out)?);
            hot.push(timed(&mut warm, req, &mut out)?);
        }
    }
    let replan_max_ms = hot.iter().copied().fold(0.0, f64::max);
    let (cold_p50, _) = percentiles(&mut cold);
    let (warm_p50, _) = percentiles(&mut hot);
    let (build_p50, _) = percentiles(&mut build);
    let fig = ReplanFigures {
        replan_p50_ms: warm_p50,
        replan_max_ms,
        cold_p50_ms: cold_p50,
        warm_p50_ms: warm_p50,
        warm_over_cold: warm_p50 / cold_p50,
        build_p50_ms: build_p50,
        requests: requests.len(),
        rounds: args.rounds,
        measured: "PlanRequest to the written Plan message, in process (planner::node)",
    };
    if args.json {
        print_json(&fig)?;
    } else {
        println!(
            "replan (warm) p50 {:.1} ms, max {:.1} ms; cold p50 {:.1} ms (build {:.0} ms apart); warm/cold {:.2}; {} requests x {} rounds",
            fig.replan_p50_ms,
            fig.replan_max_ms,
            fig.cold_p50_ms,
            fig.build_p50_ms,
            fig.warm_over_cold,
            fig.requests,
            fig.rounds
        );
    }
    Ok(ExitCode::SUCCESS)
}
