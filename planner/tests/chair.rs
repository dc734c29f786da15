//! The chair domain on the project's assets: fold and unfold with BFS and A*, independent
//! validation of the plans, and unreachable goals.

use std::path::PathBuf;

use planner::chair::{ChairConfig, ChairDomain, ChairRequestError, ChairSetup, SetupPaths};
use planner::validate::{validate_chair_plan, ValidationConfig};
use planner::{plan, Counters, Failure, Plan, SearchConfig, SearchKind, SearchOutcome, StepKind};

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

fn setup() -> ChairSetup {
    ChairSetup::load(&SetupPaths {
        scene: assets().join("scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load")
}

fn run(setup: &ChairSetup, from: f64, to: f64, kind: SearchKind) -> SearchOutcome {
    run_with(
        setup,
        ChairConfig::default(),
        from,
        to,
        kind,
        SearchConfig::default().seed,
    )
}

/// A fresh domain with `opts`, planned from the rest posture at `from` to `to`.
fn run_with(
    setup: &ChairSetup,
    opts: ChairConfig,
    from: f64,
    to: f64,
    kind: SearchKind,
    seed: u64,
) -> SearchOutcome {
    let mut d = ChairDomain::new(setup.clone(), opts, to).unwrap();
    let start = d.start_at_rest(from);
    plan(
        &mut d,
        start,
        &SearchConfig {
            kind,
            seed,
            ..SearchConfig::default()
        },
    )
}

fn check_valid(setup: &ChairSetup, p: &Plan, goal: f64) {
    let rep =
        validate_chair_plan(p, setup, [None, None], goal, &ValidationConfig::default()).unwrap();
    assert!(rep.valid, "plan fails validation: {:#?}", rep.errors);
    assert!(rep.collision_checks > 100);
    assert!(rep.max_position_residual < 1e-3);
}

fn limits(s: &ChairSetup) -> (f64, f64) {
    let l = s.chair.variables()[0].limits;
    (l.lower, l.upper)
}

#[test]
fn fold_needs_a_mid_motion_regrasp_and_both_searches_agree() {
    let s = setup();
    let (open, folded) = limits(&s);
    let a = run(&s, open, folded, SearchKind::AStar);
    let b = run(&s, open, folded, SearchKind::Bfs);
    let (pa, pb) = (a.plan().unwrap(), b.plan().unwrap());
    assert_eq!(
        pa.steps.len(),
        pb.steps.len(),
        "BFS and A* disagree on the step count"
    );
    for p in [pa, pb] {
        assert!(
            p.regrasps_mid_motion(open, folded) >= 1,
            "fold without a mid-motion regrasp: {:?}",
            p.steps.iter().map(|s| s.kind).collect::<Vec<_>>()
        );
        // two chair moves with a regrasp between them
        assert_eq!(
            p.steps
                .iter()
                .filter(|s| s.kind == StepKind::MoveObject)
                .count(),
            2
        );
        check_valid(&s, p, folded);
    }
    assert!(a.stats.expanded <= b.stats.expanded);
    assert!(a.stats.counters.ik_calls > 0 && a.stats.counters.collision_queries > 0);
}

#[test]
fn unfold_plans_with_both_searches() {
    let s = setup();
    let (open, folded) = limits(&s);
    let a = run(&s, folded, open, SearchKind::AStar);
    let b = run(&s, folded, open, SearchKind::Bfs);
    let (pa, pb) = (
        a.plan().expect("A* unfolds"),
        b.plan().expect("BFS unfolds"),
    );
    assert_eq!(pa.steps.len(), pb.steps.len());
    check_valid(&s, pa, open);
    check_valid(&s, pb, open);
}

#[test]
fn plans_are_self_contained_and_serialisable() {
    let s = setup();
    let (open, folded) = limits(&s);
    let o = run(&s, open, folded, SearchKind::AStar);
    let p = o.result.unwrap();
    assert_eq!(p.robot_joints.len(), 14);
    assert_eq!(p.object_joints, vec!["seat_joint".to_string()]);
    for st in &p.steps {
        assert!(st.path.iter().all(|r| r.len() == p.row_width()));
    }
    let json = serde_json::to_string(&p).unwrap();
    let back: Plan = serde_json::from_str(&json).unwrap();
    assert_eq!(back.steps.len(), p.steps.len());
    assert_eq!(back.robot_joints, p.robot_joints);
    let mut worst = 0.0f64;
    for (a, b) in back.steps.iter().zip(&p.steps) {
        assert_eq!(
            (a.kind, &a.grasp, a.path.len()),
            (b.kind, &b.grasp, b.path.len())
        );
        for (ra, rb) in a.path.iter().zip(&b.path) {
            for (x, y) in ra.iter().zip(rb) {
                worst = worst.max((x - y).abs());
            }
        }
    }
    assert!(
        worst < 1e-12,
        "JSON round trip changed a path value by {worst}"
    );
}

#[test]
fn validator_rejects_a_tampered_plan() {
    let s = setup();
    let (open, folded) = limits(&s);
    let p = run(&s, open, folded, SearchKind::AStar).result.unwrap();
    // the chair moved during a grasp step
    let mut bad = p.clone();
    let gi = bad
        .steps
        .iter()
        .position(|st| st.kind == StepKind::Grasp)
        .unwrap();
    let w = bad.robot_joints.len();
    if let Some(r) = bad.steps[gi].path.last_mut() {
        r[w] += 0.2;
    }
    let rep =
        validate_chair_plan(&bad, &s, [None, None], folded, &ValidationConfig::default()).unwrap();
    assert!(!rep.valid);
    // an arm holding the chair drifts off its grasp
    let mut bad = p.clone();
    let mi = bad
        .steps
        .iter()
        .position(|st| st.kind == StepKind::MoveObject)
        .unwrap();
    let n = bad.steps[mi].path.len();
    bad.steps[mi].path[n / 2][1] += 0.3;
    let rep =
        validate_chair_plan(&bad, &s, [None, None], folded, &ValidationConfig::default()).unwrap();
    assert!(!rep.valid);
    assert!(
        rep.errors.iter().any(|e| e.contains("slips")),
        "{:?}",
        rep.errors
    );
    // wrong goal
    let rep =
        validate_chair_plan(&p, &s, [None, None], open, &ValidationConfig::default()).unwrap();
    assert!(!rep.valid);
}

#[test]
fn goal_outside_the_joint_range_is_refused_with_reason() {
    let s = setup();
    let (open, folded) = limits(&s);
    for kind in [SearchKind::AStar, SearchKind::Bfs] {
        let o = run(&s, open, folded + 0.5, kind);
        assert!(!o.found());
        match o.failure() {
            Some(Failure::InvalidRequest(r)) => {
                assert!(r.to_string().contains("outside"), "{r}");
                assert!(r.downcast_ref::<ChairRequestError>().is_some(), "{r}");
            }
            f => panic!("unexpected {f:?}"),
        }
    }
}

#[test]
fn grasp_set_without_a_finishing_grasp_cannot_fold() {
    // Without the grasps from below, no grip on the seat is reachable at the folded angle: the
    // request is refused before searching, with the reason.
    let mut s = setup();
    let (open, folded) = limits(&s);
    s.grasps.retain(|g| !g.name.contains("bottom"));
    for kind in [SearchKind::AStar, SearchKind::Bfs] {
        let o = run(&s, open, folded, kind);
        assert!(!o.found());
        match o.failure() {
            Some(Failure::Unreachable(r)) => assert!(
                matches!(
                    r.downcast_ref::<ChairRequestError>(),
                    Some(ChairRequestError::NoGoalGrasps { .. })
                ),
                "{r}"
            ),
            f => panic!("unexpected {f:?}"),
        }
        assert!(o.stats.counters.ik_calls > 0);
    }
}

#[test]
fn grasp_set_without_a_starting_grasp_exhausts_the_search() {
    // Without the grasps from above, nothing can hold the unfolded seat (the grasps from below
    // are blocked by the leg frame): the search exhausts its graph and says where it got stuck.
    let mut s = setup();
    let (open, folded) = limits(&s);
    s.grasps
        .retain(|g| !g.name.contains("top") || g.name.starts_with("back"));
    for kind in [SearchKind::AStar, SearchKind::Bfs] {
        let o = run(&s, open, folded, kind);
        assert!(!o.found());
        match o.failure() {
            Some(Failure::Exhausted(r)) => assert!(!r.is_empty()),
            f => panic!("unexpected {f:?}"),
        }
        assert!(o.stats.expanded > 10, "{:?}", o.stats);
        assert!(o.stats.counters.collision_queries > 0);
    }
}

#[test]
fn replanning_from_a_held_mid_fold_state() {
    // start with the chair half folded and nothing held: the planner plans from any state
    let s = setup();
    let (open, folded) = limits(&s);
    let mid = 0.5 * (open + folded);
    let o = run(&s, mid, folded, SearchKind::AStar);
    let p = o.result.expect("plans from mid fold");
    check_valid(&s, &p, folded);
}

#[test]
fn search_is_deterministic_for_a_seed_and_follows_a_moved_chair() {
    let s = setup();
    let (open, folded) = limits(&s);
    let a = run(&s, open, folded, SearchKind::AStar);
    let b = run(&s, open, folded, SearchKind::AStar);
    assert_eq!(a.plan(), b.plan());
    assert_eq!(a.stats.expanded, b.stats.expanded);
    // the chair estimate moved 3 cm: a domain told so plans like one built there
    let mut moved = s.clone();
    moved.chair_pose = nalgebra::Isometry3::translation(0.03, 0.0, 0.0) * s.chair_pose;
    let mut d = ChairDomain::new(s.clone(), ChairConfig::default(), folded).unwrap();
    d.set_chair_pose(moved.chair_pose);
    let start = d.start_at_rest(open);
    let via_set = plan(&mut d, start, &SearchConfig::default());
    let fresh = run(&moved, open, folded, SearchKind::AStar);
    assert_eq!(via_set.plan(), fresh.plan());
    check_valid(&moved, via_set.plan().unwrap(), folded);
}

#[test]
fn bfs_and_astar_agree_across_discretisations_and_seeds() {
    let s = setup();
    let (open, folded) = limits(&s);
    for (angles, seed) in [(8, 2), (32, 3)] {
        let mut counts = Vec::new();
        for kind in [SearchKind::AStar, SearchKind::Bfs] {
            let opts = ChairConfig {
                angles,
                ..ChairConfig::default()
            };
            let o = run_with(&s, opts, open, folded, kind, seed);
            let p = o.result.expect("fold plans");
            check_valid(&s, &p, folded);
            counts.push(p.steps.len());
        }
        assert_eq!(counts[0], counts[1], "angles {angles}, seed {seed}");
    }
}

/// Threads sample the grasp intersections ahead (BFS) and run the RRT-Connect candidates of a
/// blocked transfer side by side (both searches): the same plans, and the same work counted
/// (IK calls, collision queries, RRT calls; not the IK cache hits), as on one thread.
#[test]
fn parallel_intersection_sampling_and_rrt_candidates_give_the_same_plans() {
    let s = setup();
    let (open, folded) = limits(&s);
    for kind in [SearchKind::Bfs, SearchKind::AStar] {
        let mut plans = Vec::new();
        for threads in [1, 2, 3] {
            let opts = ChairConfig {
                threads,
                ..ChairConfig::default()
            };
            let o = run_with(&s, opts, open, folded, kind, SearchConfig::default().seed);
            // cache hits aside: an intersection sampled ahead on a thread reads the IK cache
            // without counting it
            let counters = Counters {
                ik_cache_hits: 0,
                ..o.stats.counters
            };
            plans.push((o.result.expect("fold plans"), o.stats.expanded, counters));
        }
        // the fold's first transfer is blocked: its candidates ran on the threads
        assert!(plans[0].2.rrt_calls > 0, "{kind:?}: no RRT-Connect call");
        assert_eq!(plans[0], plans[1], "{kind:?}, 2 threads");
        assert_eq!(plans[0], plans[2], "{kind:?}, 3 threads");
    }
}

#[test]
fn release_at_goal_backs_both_grippers_off_and_validates() {
    let s = setup();
    let (open, folded) = limits(&s);
    let mut counts = Vec::new();
    for kind in [SearchKind::AStar, SearchKind::Bfs] {
        let opts = ChairConfig {
            release_at_goal: true,
            ..ChairConfig::default()
        };
        let o = run_with(&s, opts, open, folded, kind, SearchConfig::default().seed);
        let p = o.result.expect("plans");
        let last_two: Vec<StepKind> = p.steps.iter().rev().take(2).map(|s| s.kind).collect();
        assert_eq!(last_two, vec![StepKind::Release, StepKind::Release]);
        // a release backs the arm off: its path moves
        assert!(p
            .steps
            .iter()
            .filter(|s| s.kind == StepKind::Release)
            .all(|s| s.path.len() > 1));
        check_valid(&s, &p, folded);
        counts.push(p.steps.len());
    }
    assert_eq!(counts[0], counts[1]);
}

/// The closed-chain steps of a found plan carry the denser executed rows: no two consecutive
/// rows more than `row_step` apart in the chair angle, the search's grid points among them
/// (every `chain_step`), the step ends where the next step starts, and the rows' joint path is
/// smooth enough that its second differences stay small (the inserted rows follow the grid's
/// self-motion; seeded by the row before, they drifted and kinked at the grid points). The
/// plan, inserted rows included, passes the independent validator.
#[test]
fn chair_steps_carry_dense_rows_between_the_grid_points() {
    let s = setup();
    let (open, folded) = limits(&s);
    let opts = ChairConfig::default();
    let out = run_with(
        &s,
        opts.clone(),
        open,
        folded,
        SearchKind::AStar,
        SearchConfig::default().seed,
    );
    let p = out.plan().unwrap();
    check_valid(&s, p, folded);
    let angle = |r: &Vec<f64>| r[r.len() - 1];
    let mut chair_steps = 0;
    for (k, st) in p.steps.iter().enumerate() {
        if st.kind != StepKind::MoveObject {
            continue;
        }
        chair_steps += 1;
        let rows = &st.path;
        let span = (angle(&rows[rows.len() - 1]) - angle(&rows[0])).abs();
        // at least as many rows as row_step asks for, and none farther apart than it
        assert!(
            rows.len() as f64 >= span / opts.row_step,
            "{} rows",
            rows.len()
        );
        for w in rows.windows(2) {
            assert!((angle(&w[1]) - angle(&w[0])).abs() <= opts.row_step + 1e-9);
        }
        // the grid points (multiples of chain_step from the start) are rows
        let t0 = angle(&rows[0]);
        let on_grid = rows
            .iter()
            .filter(|r| {
                let f = (angle(r) - t0).abs() / opts.chain_step;
                (f - f.round()).abs() < 1e-6
            })
            .count();
        assert!(on_grid as f64 >= (span / opts.chain_step).floor());
        // smooth: the largest second difference per joint, against the largest first one
        let joints = rows[0].len() - 1;
        let (mut d1, mut d2) = (0.0f64, 0.0f64);
        for w in rows.windows(3) {
            let (a, b, c) = (&w[0][..joints], &w[1][..joints], &w[2][..joints]);
            for ((x, y), z) in a.iter().zip(b).zip(c) {
                d1 = d1.max((y - x).abs());
                d2 = d2.max((z - 2.0 * y + x).abs());
            }
        }
        // 0.03-0.04 in the fold; 0.15-0.19 with every inserted row seeded by the row before
        assert!(d2 < 0.1 * d1, "second differences {d2} against first {d1}");
        // continuity with the neighbouring steps
        if let Some(next) = p.steps.get(k + 1) {
            assert_eq!(
                next.path[0][..joints],
                rows[rows.len() - 1][..joints],
                "step {k} ends where the next starts"
            );
        }
    }
    assert_eq!(chair_steps, 2);
}

/// Options the domain cannot plan with are refused by name, not planned with.
#[test]
fn bad_options_are_refused_with_a_reason() {
    use planner::chair::ChairError;
    use planner::motion::FreePathConfig;
    let s = setup();
    let bad = [
        ChairConfig {
            ik_limit_margin: -0.001,
            ..ChairConfig::default()
        },
        ChairConfig {
            row_step: f64::NAN,
            ..ChairConfig::default()
        },
        ChairConfig {
            free_path: FreePathConfig {
                candidates: 0,
                ..FreePathConfig::default()
            },
            ..ChairConfig::default()
        },
    ];
    for opts in bad {
        match ChairDomain::new(s.clone(), opts, 1.5) {
            Err(ChairError::BadOption(why)) => {
                assert!(
                    why.contains("IK limit margin") && why.contains("RRT candidate"),
                    "{why}"
                )
            }
            Err(e) => panic!("refused for another reason: {e}"),
            Ok(_) => panic!("accepted bad options"),
        }
    }
    assert!(ChairDomain::new(s, ChairConfig::default(), 1.5).is_ok());
}

/// The largest third difference of any arm joint over the rows of a plan's closed-chain steps
/// (rad per row³), with the number of chair steps.
fn chair_third_differences(p: &Plan) -> (f64, usize) {
    let mut d3 = 0.0f64;
    let mut steps = 0;
    for st in p.steps.iter().filter(|s| s.kind == StepKind::MoveObject) {
        steps += 1;
        let joints = st.path[0].len() - 1;
        for w in st.path.windows(4) {
            let (a, b, c, d) = (
                &w[0][..joints],
                &w[1][..joints],
                &w[2][..joints],
                &w[3][..joints],
            );
            for (((a, b), c), d) in a.iter().zip(b).zip(c).zip(d) {
                d3 = d3.max((d - 3.0 * c + 3.0 * b - a).abs());
            }
        }
    }
    (d3, steps)
}

/// Smoothing the closed-chain rows (each re-solved from the mean of its neighbours) takes out
/// the arms' self-motion kinks where grid rows and inserted rows meet, which the executor's
/// spline would follow with large third derivatives (and so slowly): the largest third
/// difference of the rows falls against the same plan without smoothing, and the smoothed plan
/// passes the independent validator.
#[test]
fn smoothing_takes_the_kinks_out_of_the_chair_rows() {
    let s = setup();
    let (open, folded) = limits(&s);
    let plan = |row_smoothing: usize| {
        run_with(
            &s,
            ChairConfig {
                row_smoothing,
                ..ChairConfig::default()
            },
            open,
            folded,
            SearchKind::AStar,
            SearchConfig::default().seed,
        )
        .plan()
        .cloned()
        .unwrap()
    };
    let (rough, smooth) = (plan(0), plan(ChairConfig::default().row_smoothing));
    check_valid(&s, &smooth, folded);
    let ((d_rough, n_rough), (d_smooth, n_smooth)) = (
        chair_third_differences(&rough),
        chair_third_differences(&smooth),
    );
    assert_eq!((n_rough, n_smooth), (2, 2));
    eprintln!("third differences: {d_rough:e} unsmoothed, {d_smooth:e} smoothed");
    assert!(
        d_smooth < 0.5 * d_rough,
        "third differences {d_smooth} smoothed against {d_rough}"
    );
}

/// A grasp step turns each continuous joint (the forearm and wrist rolls) the short way: the
/// grasp's IK solutions come from the rest posture's seed, and a solution a whole turn from
/// where the arm is would send the wrist round up to one and a half turns (4.3 rad in the
/// fold's second right-arm grasp before the solutions were put on the arm's nearest turn). Fold
/// and unfold, every grasp step: each continuous joint ends within half a turn of where it
/// started, and the plans pass the independent validator.
#[test]
fn grasp_steps_turn_continuous_joints_the_short_way() {
    let s = setup();
    let (open, folded) = limits(&s);
    for (from, to) in [(open, folded), (folded, open)] {
        let out = run(&s, from, to, SearchKind::AStar);
        let p = out.plan().expect("the scenario plans");
        check_valid(&s, p, to);
        let continuous: Vec<usize> = p
            .robot_joints
            .iter()
            .enumerate()
            .filter(|(_, name)| {
                s.robot
                    .joint_by_name(name)
                    .is_ok_and(|j| j.kind == model::JointKind::Continuous)
            })
            .map(|(i, _)| i)
            .collect();
        assert!(continuous.len() >= 4, "the PR2's arms have 4 roll joints");
        let mut grasps = 0;
        for (k, st) in p.steps.iter().enumerate() {
            if st.kind != StepKind::Grasp {
                continue;
            }
            grasps += 1;
            let (first, last) = (&st.path[0], &st.path[st.path.len() - 1]);
            for &j in &continuous {
                let turn = (last[j] - first[j]).abs();
                assert!(
                    turn <= std::f64::consts::PI + 1e-9,
                    "{from} -> {to}, step {k}: {} turns {turn} rad",
                    p.robot_joints[j]
                );
            }
        }
        assert!(grasps >= 2, "{from} -> {to}: {grasps} grasp steps");
    }
}

/// The largest wrist roll turn of any grasp step of `p` (rad).
fn largest_grasp_wrist_turn(p: &Plan) -> f64 {
    let rolls: Vec<usize> = p
        .robot_joints
        .iter()
        .enumerate()
        .filter(|(_, n)| n.ends_with("_wrist_roll_joint"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(rolls.len(), 2, "both PR2 wrist rolls are planned");
    p.steps
        .iter()
        .filter(|st| st.kind == StepKind::Grasp)
        .flat_map(|st| {
            let (first, last) = (&st.path[0], &st.path[st.path.len() - 1]);
            rolls.iter().map(move |&j| (last[j] - first[j]).abs())
        })
        .fold(0.0, f64::max)
}

/// The grasp file declares its tube grasps half-turn symmetric (the PR2 gripper turned half a
/// turn about its approach axis holds a round tube the same way), so each grasp step takes the
/// form its wrist roll turns less to: at most a quarter turn, fold and unfold, and the plans
/// pass the independent validator, which holds each grasp to the form it was taken in. With
/// the symmetry taken out of the setup, the fold's second grasp turns the right wrist roll
/// 2.9 rad, as before the grasp file said so.
#[test]
fn symmetric_grasps_take_the_form_the_wrist_turns_less_to() {
    let s = setup();
    assert!(s.grasps.iter().all(|g| g.turned.is_some()));
    let (open, folded) = limits(&s);
    for (from, to) in [(open, folded), (folded, open)] {
        let out = run(&s, from, to, SearchKind::AStar);
        let p = out.plan().expect("the scenario plans");
        check_valid(&s, p, to);
        let turn = largest_grasp_wrist_turn(p);
        assert!(
            turn <= std::f64::consts::FRAC_PI_2 + 1e-9,
            "{from} -> {to}: a wrist roll turns {turn} rad"
        );
    }
    let mut plain = s.clone();
    for g in &mut plain.grasps {
        g.turned = None;
    }
    let out = run(&plain, open, folded, SearchKind::AStar);
    let p = out.plan().expect("the fold plans with one form per grasp");
    check_valid(&plain, p, folded);
    let turn = largest_grasp_wrist_turn(p);
    assert!(
        turn > 2.5,
        "one form per grasp: the largest wrist turn is {turn} rad"
    );
}

/// A held grasp keeps its form: rows of the fold's first chair step that turn the right wrist
/// roll half a turn part way (the other form of the same grasp, which a hand holding the tube
/// cannot reach without letting go) are refused as a slip, though each such row, alone, holds
/// the grasp in its other form.
#[test]
fn the_validator_refuses_a_grasp_that_changes_form_while_held() {
    let s = setup();
    let (open, folded) = limits(&s);
    let out = run(&s, open, folded, SearchKind::AStar);
    let mut p = out.plan().expect("the fold plans").clone();
    check_valid(&s, &p, folded);
    let roll = p
        .robot_joints
        .iter()
        .position(|n| n == "r_wrist_roll_joint")
        .expect("the right wrist roll is planned");
    let chair_step = p
        .steps
        .iter()
        .position(|st| st.kind == StepKind::MoveObject)
        .expect("the fold moves the chair");
    // from the middle row of the chair step to the end of the plan
    let rows = p.steps[chair_step].path.len();
    for (si, st) in p.steps.iter_mut().enumerate().skip(chair_step) {
        let from = if si == chair_step { rows / 2 } else { 0 };
        for row in st.path.iter_mut().skip(from) {
            row[roll] += std::f64::consts::PI;
        }
    }
    let rep =
        validate_chair_plan(&p, &s, [None, None], folded, &ValidationConfig::default()).unwrap();
    assert!(!rep.valid);
    assert!(
        rep.errors.iter().any(
            |e| e.contains(&format!("step {chair_step} row {}", rows / 2))
                && e.contains("slips off")
        ),
        "{:#?}",
        rep.errors
    );
}
