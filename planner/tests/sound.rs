//! Sound plans: every plan keeps the motion guarantee under the independent validator (its own
//! pair set, a finer motion step), a plan corrupted between two collision-free rows is
//! rejected, chair joints are read as URDFs write them, and the time limit is honoured inside
//! the sampling loops.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use model::collision::Allowances;
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
use planner::validate::{validate_chair_plan, ValidationConfig};
use planner::{plan, Failure, SearchConfig, SearchKind, SearchOutcome};
use rand::{Rng, SeedableRng};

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

fn run(d: &mut ChairDomain, from: f64, cfg: &SearchConfig) -> SearchOutcome {
    let start = d.start_at_rest(from);
    plan(d, start, cfg)
}

/// The fold from the unfolded to the folded limit, and that limit.
fn planned_fold(s: &ChairSetup) -> (planner::Plan, f64) {
    let l = s.chair.variables()[0].limits;
    let mut d = ChairDomain::new(s.clone(), ChairConfig::default(), l.upper).unwrap();
    let p = run(&mut d, l.lower, &SearchConfig::default())
        .result
        .unwrap();
    (p, l.upper)
}

/// The robot's full joint vector at a plan row (its `joints`, the plan's robot joints), fingers `open` (as a free gripper moves) or
/// at the base configuration's finger joints (closed).
fn robot_at(s: &ChairSetup, joints: &[String], row: &[f64], open: bool) -> Vec<f64> {
    let mut q = s.base_configuration();
    for (k, n) in joints.iter().enumerate() {
        q[s.robot.variable_index(n).unwrap()] = row[k];
    }
    if open {
        for arm in &s.arms {
            q[arm.gripper_variable()] = arm.gripper_value(arm.spec().max_opening);
        }
    }
    q
}

/// Fold, unfold and 100 random `--from/--to` pairs in the chair's range: every plan found
/// passes the validator with its full pair set and its finer motion step; fold and unfold must
/// be found, and most random requests too.
#[test]
fn fold_unfold_and_random_requests_keep_the_guarantee_under_the_validator() {
    let s = setup();
    let l = s.chair.variables()[0].limits;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut requests = vec![(l.lower, l.upper), (l.upper, l.lower)];
    while requests.len() < 102 {
        let a = rng.random_range(l.lower..=l.upper);
        let b = rng.random_range(l.lower..=l.upper);
        if (a - b).abs() > 0.05 {
            requests.push((a, b));
        }
    }
    let cfg = SearchConfig::default();
    let vcfg = ValidationConfig::default();
    assert!(vcfg.motion_step < ChairConfig::default().free_path.motion.max_step);
    let mut found = 0;
    let mut domain: Option<ChairDomain> = None;
    for (i, &(from, to)) in requests.iter().enumerate() {
        // one domain, its caches kept across goals (as a replanning executor would)
        let d = match domain.as_mut() {
            Some(d) => {
                d.set_goal(to);
                d
            }
            None => domain.insert(ChairDomain::new(s.clone(), ChairConfig::default(), to).unwrap()),
        };
        let out = run(d, from, &cfg);
        match out.plan() {
            Some(p) => {
                found += 1;
                let rep = validate_chair_plan(p, &s, [None, None], to, &vcfg).unwrap();
                assert!(
                    rep.valid,
                    "request {i} ({from:.3} -> {to:.3}) breaks the guarantee: {:#?}",
                    rep.errors
                );
                assert!(rep.pairs_checked > 500, "{} pairs", rep.pairs_checked);
            }
            None => assert!(
                i >= 2,
                "request {i} ({from} -> {to}) found no plan: {:?}",
                out.failure()
            ),
        }
    }
    assert!(
        found >= 80,
        "only {found} of {} requests planned",
        requests.len()
    );
}

/// A detour through the other arm between two collision-free rows: the rows alone are free,
/// the straight motion between them is not, and the validator rejects the plan.
#[test]
fn a_plan_corrupted_between_two_collision_free_rows_is_rejected() {
    let s = setup();
    let (mut p, folded) = planned_fold(&s);
    let vcfg = ValidationConfig::default();
    assert!(
        validate_chair_plan(&p, &s, [None, None], folded, &vcfg)
            .unwrap()
            .valid
    );
    // The left palm inside the right elbow (the old fold's deepest state), left arm only.
    let deep = [
        0.23053944957485178,
        1.1349304468700925,
        1.8701309359203198,
        -1.542972605672685,
        -1.837173334136297,
        -0.25008671098452817,
        0.19798233785772404,
    ];
    let world = s.collision_world(0).unwrap();
    let mut scratch = world.scratch();
    let step = &p.steps[0];
    let first = step.path[0].clone();
    let row_at = |left: &[f64]| {
        let mut r = first.clone();
        r[..7].copy_from_slice(left);
        r
    };
    // the fingers open, as the free arms move them
    let joints = p.robot_joints.clone();
    let free = |row: &[f64], scratch: &mut model::collision::CollisionScratch| {
        let q = robot_at(&s, &joints, row, true);
        !world
            .in_collision(scratch, &q, &[row[14]], &Allowances::none())
            .unwrap()
    };
    assert!(
        !free(&row_at(&deep), &mut scratch),
        "the detour's middle must collide"
    );
    // Two free states either side of it along the left shoulder pan.
    let mut pair = None;
    for k in 1..60 {
        let dq = 0.01 * k as f64;
        let (mut a, mut b) = (deep, deep);
        a[0] += dq;
        b[0] -= dq;
        if free(&row_at(&a), &mut scratch) && free(&row_at(&b), &mut scratch) {
            pair = Some((row_at(&a), row_at(&b)));
            break;
        }
    }
    let (a, b) = pair.expect("free states either side of the detour");
    // Go out to the first, across to the second, and back: the rows around the detour (the
    // plan's start and the detour's two ends) are free.
    let path = &mut p.steps[0].path;
    path.splice(1..1, [a.clone(), b.clone(), first.clone()]);
    for row in &path[..4] {
        assert!(free(row, &mut scratch), "a row of the detour collides");
    }
    let rep = validate_chair_plan(&p, &s, [None, None], folded, &vcfg).unwrap();
    assert!(!rep.valid);
    // the segment between the detour's two free rows (rows 1 and 2) is what fails: the left
    // hand in the right elbow (its open fingers, ahead of the palm, first)
    assert!(
        rep.errors.iter().any(|e| e.contains("step 0 before row 2")
            && e.contains("r_elbow_flex_link")
            && e.contains("robot/l_gripper_")),
        "{:#?}",
        rep.errors
    );
}

/// A free gripper moves with its fingers open, and the validator checks it so: a left-arm
/// motion of the former fold's first grasp step (two of its rows, before 2026-12-25, when the
/// fingers were checked closed) is free with the fingers closed and runs the open left finger
/// into the seat, and the validator rejects it naming the two. (The simulator's contacts found
/// it: its arm stalled there.) The right arm rests, the chair stays at 0.
#[test]
fn a_free_gripper_is_checked_with_its_fingers_open() {
    let s = setup();
    let (mut p, _) = planned_fold(&s);
    let unfolded = s.chair.variables()[0].limits.lower;
    let left = |v: [f64; 7]| {
        let mut r = p.steps[0].path[0].clone();
        r[..7].copy_from_slice(&v);
        r
    };
    let a = left([
        -0.019703486522043713,
        0.866391968907469,
        1.8223750234007454,
        -1.328233176721267,
        -3.1775395995471873,
        -0.5702164434840096,
        0.17967882287352202,
    ]);
    let b = left([
        -0.016860854881207633,
        0.8466811990622418,
        1.808544778173398,
        -1.3231923890977628,
        -3.1940350365345873,
        -0.5891135105021146,
        0.19066847914515045,
    ]);
    let world = s.collision_world(0).unwrap();
    let mut scratch = world.scratch();
    let contacts = |row: &[f64], open: bool, scratch: &mut model::collision::CollisionScratch| {
        let q = robot_at(&s, &p.robot_joints, row, open);
        world
            .first_collision(scratch, &q, &[row[14]], &Allowances::none())
            .unwrap()
            .map(|(x, y)| format!("{} {}", world.part_name(x), world.part_name(y)))
    };
    for row in [&a, &b] {
        assert_eq!(
            contacts(row, false, &mut scratch),
            None,
            "free with the fingers closed"
        );
    }
    let hit = contacts(&b, true, &mut scratch).expect("the open fingers collide");
    assert!(
        hit.contains("l_gripper_l_finger_link") && hit.contains("chair_seat"),
        "{hit}"
    );
    p.steps.truncate(1);
    p.steps[0].kind = planner::StepKind::MoveArm;
    p.steps[0].grasp = None;
    p.steps[0].grasp_id = None;
    p.start_robot = a[..14].to_vec();
    p.steps[0].path = vec![a, b];
    let rep =
        validate_chair_plan(&p, &s, [None, None], unfolded, &ValidationConfig::default()).unwrap();
    assert!(!rep.valid);
    // the clearance falls below the validator's motion step on the way into the contact
    assert!(
        rep.errors.len() == 1
            && rep.errors[0].contains("step 0 before row 1")
            && rep.errors[0].contains("l_gripper_l_finger_link")
            && rep.errors[0].contains("chair_seat"),
        "{:#?}",
        rep.errors
    );
}

fn chair_text() -> String {
    std::fs::read_to_string(assets().join("folding_chair.urdf")).unwrap()
}

fn setup_with_chair(text: &str) -> Result<ChairSetup, String> {
    let dir = std::env::temp_dir().join(format!("msp-sound-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!(
        "chair-{:x}.urdf",
        text.len() * 31 + text.bytes().map(|b| b as usize).sum::<usize>()
    ));
    std::fs::write(&path, text).unwrap();
    ChairSetup::load(&SetupPaths {
        scene: assets().join("scene.toml"),
        object: Some(path),
        ..SetupPaths::default()
    })
    .map_err(|e| e.to_string())
}

/// The leg frame's own limits bound the seat: legs limited to 0.5 rad (mimic multiplier 0.6)
/// keep the seat within 0.5 / 0.6 rad, and a goal past that is refused.
#[test]
fn mimic_follower_limits_bound_the_leader() {
    let text = chair_text().replace(
        r#"<limit lower="-0.1" upper="1.0" velocity="1.0" effort="50"/>"#,
        r#"<limit lower="-0.1" upper="0.5" velocity="1.0" effort="50"/>"#,
    );
    let s = setup_with_chair(&text).unwrap();
    let l = s.chair.variables()[0].limits;
    assert!((l.upper - 0.5 / 0.6).abs() < 1e-12, "{l:?}");
    assert_eq!(l.lower, 0.0);
    let mut d = ChairDomain::new(s, ChairConfig::default(), 1.5).unwrap();
    let out = run(&mut d, 0.0, &SearchConfig::default());
    assert!(
        matches!(out.failure(), Some(Failure::InvalidRequest(_))),
        "{:?}",
        out.failure()
    );
}

/// A continuous seat joint plans like a revolute one over the requested angles (the leg frame,
/// its mimic, made continuous too so that its limits do not bound the seat).
#[test]
fn a_continuous_seat_joint_plans_over_the_requested_angles() {
    let text = chair_text()
        .replace(
            "<joint name=\"seat_joint\" type=\"revolute\">",
            "<joint name=\"seat_joint\" type=\"continuous\">",
        )
        .replace(
            "<joint name=\"legs_joint\" type=\"revolute\">",
            "<joint name=\"legs_joint\" type=\"continuous\">",
        );
    let s = setup_with_chair(&text).unwrap();
    assert!(s.chair.variables()[0].continuous);
    let mut d = ChairDomain::new(s.clone(), ChairConfig::default(), 0.5).unwrap();
    let out = run(&mut d, 0.0, &SearchConfig::default());
    let p = out.result.unwrap_or_else(|f| panic!("{f:?}"));
    let rep = validate_chair_plan(&p, &s, [None, None], 0.5, &ValidationConfig::default()).unwrap();
    assert!(rep.valid, "{:#?}", rep.errors);
    assert!(
        d.angles().iter().all(|a| (0.0..=0.5).contains(a)),
        "{:?}",
        d.angles()
    );
}

/// A revolute joint without `<limit>` is an error that says so.
#[test]
fn a_revolute_joint_without_limits_is_an_error_that_says_so() {
    let text = chair_text().replace(
        r#"<limit lower="0.0" upper="1.5" velocity="1.0" effort="50"/>"#,
        "",
    );
    let e = setup_with_chair(&text).unwrap_err();
    assert!(e.contains("seat_joint") && e.contains("no <limit>"), "{e}");
}

/// An angle within 1e-6 of a limit is the limit, for the start and for the goal.
#[test]
fn angles_within_a_micro_radian_of_a_limit_are_the_limit() {
    let s = setup();
    let l = s.chair.variables()[0].limits;
    let goal = l.upper + 5e-7;
    let mut d = ChairDomain::new(s.clone(), ChairConfig::default(), goal).unwrap();
    assert_eq!(d.goal(), l.upper);
    let start = d.start_at_rest(l.lower - 5e-7);
    assert_eq!(start.object[0], l.lower);
    let p = plan(&mut d, start, &SearchConfig::default())
        .result
        .unwrap();
    let rep =
        validate_chair_plan(&p, &s, [None, None], l.upper, &ValidationConfig::default()).unwrap();
    assert!(rep.valid, "{:#?}", rep.errors);
}

/// Dense grasp sets stop at the time limit (within 10 %) with the reason `time limit`.
#[test]
fn dense_grasp_sets_stop_at_the_time_limit() {
    for densify in [2000usize, 20_000] {
        let s = ChairSetup::load(&SetupPaths {
            scene: assets().join("scene.toml"),
            densify,
            ..SetupPaths::default()
        })
        .unwrap();
        let l = s.chair.variables()[0].limits;
        let mut d = ChairDomain::new(s, ChairConfig::default(), l.upper).unwrap();
        let limit = Duration::from_millis(1000);
        let t = Instant::now();
        let out = run(
            &mut d,
            l.lower,
            &SearchConfig {
                kind: SearchKind::AStar,
                time_limit: Some(limit),
                ..SearchConfig::default()
            },
        );
        let took = t.elapsed();
        if !out.found() {
            assert!(
                matches!(out.failure(), Some(Failure::TimeLimit(_))),
                "{densify}: {:?}",
                out.failure()
            );
            assert!(out.failure().unwrap().to_string().contains("time limit"));
        }
        assert!(
            took <= limit + limit / 10,
            "{densify} grasps: {took:?} for a {limit:?} limit"
        );
    }
}
