//! `msp bench replan`: how long a replan takes, from the plan request to the plan message,
//! cold (a planner just built, its caches empty) and warm (the planner process's domain,
//! caches and kept plans from earlier requests, as in a run: per round, a planner that
//! answered the fold from the rest posture, then every request of the round in turn).
//!
//! The requests are the replans a run makes, in four sets, each to the folded chair:
//!
//! * `exact`: one from the exact start of every step of the fold (the stance, the arm joints
//!   and the chair angle where that step begins);
//! * `slip`: one per grasp step, from where a grasp that closed on nothing leaves the arm when
//!   the executor asks for the replan: it reopens the gripper and backs the arm off along the
//!   grasp's approach to the pre-grasp pose (`docs/EXECUTOR.md`, `GraspEmpty`), so the
//!   request is the approach's first row with the gripper holding nothing, every joint off by a
//!   deterministic tracking error of up to 2 mrad and the chair angle by an estimate error of
//!   up to 0.3 deg;
//! * `perturbed`: the start of every step with the same errors (where other divergences stop
//!   the executor);
//! * `at_grasp`: one per grasp step from the end of its approach (the arm still at the grasp
//!   pose, holding nothing) with the same errors, where a stop while the gripper opens again
//!   leaves the arm. The open fingers there touch the link they approached, which a free arm
//!   on that approach may (`ChairDomain::approach_at`), and the answer retreats along the
//!   approach first.
//!
//! Each goes through the planner process's own code, on its threads
//! (`planner::node::PROCESS_THREADS`):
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
use planner::node::{
    request_to_wire, Answer, NodeSettings, Planner, StartRequest, PROCESS_THREADS,
};
use planner::validate::{validate_chair_plan, ValidationConfig};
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

/// Figures of one set of requests, cold and warm side by side.
#[derive(Serialize)]
struct SetFigures {
    /// Requests per round.
    requests: usize,
    /// Warm answers that joined a kept plan (over all rounds).
    warm_reused: usize,
    /// Warm answers that searched (over all rounds).
    warm_searched: usize,
    /// Answers with a plan, cold and warm (over all rounds).
    cold_ok: usize,
    warm_ok: usize,
    /// Medians and largest (ms), over the answers with a plan.
    cold_p50_ms: f64,
    warm_p50_ms: f64,
    warm_max_ms: f64,
    /// warm_p50 / cold_p50 (goal <= 0.2).
    warm_over_cold: f64,
    /// Medians of the warm answers that joined a kept plan and of those that searched (ms).
    warm_reused_p50_ms: f64,
    warm_searched_p50_ms: f64,
    /// Plans of the first round that the independent validator (`planner::validate`) passed,
    /// cold and warm, and its first complaint about a warm plan it rejected (if one was).
    cold_valid: usize,
    warm_valid: usize,
    warm_invalid_first: Option<String>,
}

#[derive(Serialize)]
struct ReplanFigures {
    /// The set the top-level figures are for (`slip`: the replan the issue names).
    set: &'static str,
    /// Warm replans of that set: median and largest (ms).
    replan_p50_ms: f64,
    replan_max_ms: f64,
    /// That set's requests answered by a planner just built (caches empty), median (ms).
    cold_p50_ms: f64,
    /// That set's requests answered by the planner that answered the fold and every request
    /// before, median (ms).
    warm_p50_ms: f64,
    /// warm_p50 / cold_p50 (goal <= 0.2).
    warm_over_cold: f64,
    /// Every set.
    exact: SetFigures,
    slip: SetFigures,
    perturbed: SetFigures,
    at_grasp: SetFigures,
    /// Building the planner (models, collision world, allowed-collision matrix), median (ms):
    /// not part of the cold figure.
    build_p50_ms: f64,
    /// The largest tracking error put on a joint (rad) and estimate error on the chair angle
    /// (rad) of the slip and perturbed sets.
    joint_error_rad: f64,
    chair_error_rad: f64,
    /// The reuse's chair angle tolerance (rad) and how far it can move any chair point (its
    /// times the chair joint's motion bound, mm).
    reuse_angle_tolerance_rad: f64,
    reuse_angle_displacement_mm: f64,
    rounds: usize,
    /// What is timed.
    measured: &'static str,
}

/// Largest tracking error of a joint in the slip and perturbed sets (rad).
const JOINT_ERROR: f64 = 2e-3;
/// Largest estimate error of the chair angle in those sets (rad): 0.3 deg.
const CHAIR_ERROR: f64 = 0.3 * std::f64::consts::PI / 180.0;

fn planner(setup: &ChairSetup) -> anyhow::Result<Planner> {
    let search = SearchConfig {
        kind: SearchKind::AStar,
        time_limit: Some(Duration::from_secs(30)),
        ..SearchConfig::default()
    };
    // the planner process's own threads (its default)
    let chair = ChairConfig {
        threads: PROCESS_THREADS,
        ..ChairConfig::default()
    };
    Planner::new(setup.clone(), chair, search, NodeSettings::default())
        .context("building the planner")
}

/// Answers `req`: the answer and the time (ms).
fn timed(p: &mut Planner, req: &PlanRequest, out: &mut WirePlan) -> (Answer, f64) {
    let t = Instant::now();
    let a = p.answer(req, out);
    (a, t.elapsed().as_secs_f64() * 1e3)
}

/// A deterministic error in [-1, 1] for request `k`, variable `i` (a fixed irrational
/// pattern, so that every run and every round sees the same requests).
fn error(k: usize, i: usize) -> f64 {
    ((k as f64 + 1.0) * 12.9898 + (i as f64 + 1.0) * 78.233).sin()
}

/// Which rows a request of a set starts from.
#[derive(Clone, Copy, PartialEq)]
enum Set {
    Exact,
    Slip,
    Perturbed,
    AtGrasp,
}

/// The requests of `set`, from the steps of `plan` (see the module docs).
fn requests(
    set: Set,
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
        let mut rows = plan.step_rows(k).context("a step without rows")?;
        let row = match set {
            Set::Exact | Set::Perturbed => rows.next(),
            // where the executor's back-off after an empty grasp ends
            Set::Slip => rows.nth(step.approach_start().unwrap_or(0)),
            Set::AtGrasp => rows.last(),
        }
        .context("a step without rows")?;
        let kind = step.kind();
        let grasp_only = matches!(set, Set::Slip | Set::AtGrasp);
        if !grasp_only || kind == Some(StepKind::Grasp) {
            let mut robot = row[..n].to_vec();
            let mut angle = row[n];
            if set != Set::Exact {
                for (i, q) in robot.iter_mut().enumerate() {
                    *q += JOINT_ERROR * error(k, i);
                }
                angle += CHAIR_ERROR * error(k, n);
            }
            let r = StartRequest {
                request_id: 100 + k as u64,
                start: WorldState {
                    stance,
                    object: vec![angle],
                    robot,
                },
                goal,
                chair_pose: p.domain().setup().chair_pose,
            };
            out.push(request_to_wire(&r, shape, joints, 0.0)?);
        }
        match kind {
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

/// Timings of one set.
#[derive(Default)]
struct Times {
    cold: Vec<f64>,
    warm: Vec<f64>,
    reused: Vec<f64>,
    searched: Vec<f64>,
    cold_ok: usize,
    warm_ok: usize,
    cold_valid: usize,
    warm_valid: usize,
    warm_invalid_first: Option<String>,
    build: Vec<f64>,
}

impl Times {
    fn figures(mut self, requests: usize) -> SetFigures {
        let warm_max_ms = self.warm.iter().copied().fold(0.0, f64::max);
        let (cold_p50, _) = percentiles(&mut self.cold);
        let (warm_p50, _) = percentiles(&mut self.warm);
        let (reused_p50, _) = percentiles(&mut self.reused);
        let (searched_p50, _) = percentiles(&mut self.searched);
        SetFigures {
            requests,
            warm_reused: self.reused.len(),
            warm_searched: self.searched.len(),
            cold_ok: self.cold_ok,
            warm_ok: self.warm_ok,
            cold_p50_ms: cold_p50,
            warm_p50_ms: warm_p50,
            warm_max_ms,
            warm_over_cold: warm_p50 / cold_p50,
            warm_reused_p50_ms: reused_p50,
            warm_searched_p50_ms: searched_p50,
            cold_valid: self.cold_valid,
            warm_valid: self.warm_valid,
            warm_invalid_first: self.warm_invalid_first,
        }
    }
}

/// Replays the plan `p` answered last to `req` through the independent validator: `None`
/// when it passes, else its first complaint.
fn validate(p: &Planner, req: &PlanRequest, goal: f64) -> anyhow::Result<Option<String>> {
    let plan = p.last_plan().context("an answer with a plan keeps it")?;
    let setup = p.domain().setup();
    let mut holding: [Option<String>; planner::chair::ARMS] = Default::default();
    for (slot, &g) in holding.iter_mut().zip(req.stance()) {
        if g != ipc_types::NO_GRASP {
            *slot = setup.grasps.get(g as usize).map(|x| x.name.clone());
        }
    }
    let report = validate_chair_plan(plan, setup, holding, goal, &ValidationConfig::default())?;
    Ok((!report.valid).then(|| report.errors.first().cloned().unwrap_or_default()))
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
    let (a, _) = timed(&mut warm, &first, &mut out);
    if out.status() != Some(PlanStatus::Ok) {
        bail!(
            "the fold was answered {} ({})",
            a.status,
            a.reason.unwrap_or_default()
        );
    }
    let sets = [Set::Exact, Set::Slip, Set::Perturbed, Set::AtGrasp]
        .map(|set| requests(set, &out, &warm, &rest, folded));
    let [exact, slip, perturbed, at_grasp] = sets;
    let sets = [exact?, slip?, perturbed?, at_grasp?];
    let mut times: [Times; 4] = Default::default();
    for round in 0..args.rounds {
        // every round is a run of its own: a planner that answered the fold first (so that a
        // plan searched for one round's request is not reused by the next round's same one)
        if round > 0 {
            warm = planner(&setup)?;
            timed(&mut warm, &first, &mut out);
        }
        for (reqs, t) in sets.iter().zip(&mut times) {
            for req in reqs {
                let b = Instant::now();
                let mut fresh = planner(&setup)?;
                t.build.push(b.elapsed().as_secs_f64() * 1e3);
                let (_, ms) = timed(&mut fresh, req, &mut out);
                if out.status() == Some(PlanStatus::Ok) {
                    t.cold_ok += 1;
                    t.cold.push(ms);
                    if round == 0 {
                        t.cold_valid += usize::from(validate(&fresh, req, folded)?.is_none());
                    }
                }
                let (a, ms) = timed(&mut warm, req, &mut out);
                if out.status() == Some(PlanStatus::Ok) {
                    t.warm_ok += 1;
                    t.warm.push(ms);
                    if round == 0 {
                        match validate(&warm, req, folded)? {
                            None => t.warm_valid += 1,
                            Some(e) => {
                                t.warm_invalid_first.get_or_insert(e);
                            }
                        }
                    }
                    if a.reused.plan_reused {
                        t.reused.push(ms);
                    } else {
                        t.searched.push(ms);
                    }
                } else if !args.json {
                    eprintln!(
                        "request {} answered {}: {}",
                        req.request_id,
                        a.status,
                        a.reason.unwrap_or_default()
                    );
                }
            }
        }
    }
    let mut build: Vec<f64> = times.iter().flat_map(|t| t.build.iter().copied()).collect();
    let (build_p50, _) = percentiles(&mut build);
    let [te, ts, tp, ta] = times;
    let (exact, slip, perturbed, at_grasp) = (
        te.figures(sets[0].len()),
        ts.figures(sets[1].len()),
        tp.figures(sets[2].len()),
        ta.figures(sets[3].len()),
    );
    let tol = NodeSettings::default().reuse_angle_tolerance_rad;
    let chair_bound = warm.domain().chair_point_bound();
    let fig = ReplanFigures {
        set: "slip",
        replan_p50_ms: slip.warm_p50_ms,
        replan_max_ms: slip.warm_max_ms,
        cold_p50_ms: slip.cold_p50_ms,
        warm_p50_ms: slip.warm_p50_ms,
        warm_over_cold: slip.warm_over_cold,
        exact,
        slip,
        perturbed,
        at_grasp,
        build_p50_ms: build_p50,
        joint_error_rad: JOINT_ERROR,
        chair_error_rad: CHAIR_ERROR,
        reuse_angle_tolerance_rad: tol,
        reuse_angle_displacement_mm: tol * chair_bound * 1e3,
        rounds: args.rounds,
        measured: "PlanRequest to the written Plan message, in process (planner::node)",
    };
    if args.json {
        print_json(&fig)?;
    } else {
        for (name, f) in [
            ("exact", &fig.exact),
            ("slip", &fig.slip),
            ("perturbed", &fig.perturbed),
            ("at_grasp", &fig.at_grasp),
        ] {
            println!(
                "{name:>9}: warm p50 {:.1} ms (max {:.1}), cold p50 {:.1} ms, warm/cold {:.2}; {} reused, {} searched; ok cold {} warm {} of {} requests x {} rounds",
                f.warm_p50_ms,
                f.warm_max_ms,
                f.cold_p50_ms,
                f.warm_over_cold,
                f.warm_reused,
                f.warm_searched,
                f.cold_ok,
                f.warm_ok,
                f.requests,
                fig.rounds
            );
        }
        println!("build p50 {:.0} ms (not counted)", fig.build_p50_ms);
    }
    Ok(ExitCode::SUCCESS)
}
