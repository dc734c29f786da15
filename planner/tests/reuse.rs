//! Plan reuse across requests (`planner::reuse` through `planner::node::Planner`): a kept
//! plan is joined from a start on it and from the start a slipped grasp leaves, and the
//! answer passes the independent validator; it is not joined when the chair moved beyond the
//! pose tolerance, when the goal differs, or when the connection collides; the counters say
//! what was reused. A start whose grippers hold the chair on links its joint moves is planned
//! from the angle the grasps imply (`ChairDomain::held_angle`), not from an estimate that is
//! off, and a start that no angle near the estimate explains is refused.

use std::path::PathBuf;

use ipc_types::Message;
use nalgebra::{Isometry3, Translation3};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths, ARM_DOF, ROBOT_DOF};
use planner::node::{request_to_wire, Answer, NodeSettings, Planner, StartRequest};
use planner::validate::{validate_chair_plan, ValidationConfig, ValidationReport};
use planner::{Attachment, Plan, PlanStep, SearchConfig, Stance, StepKind, WorldState};

fn setup() -> ChairSetup {
    ChairSetup::load(&SetupPaths {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load")
}

fn planner(s: &ChairSetup) -> Planner {
    planner_with(s, NodeSettings::default())
}

fn folded(s: &ChairSetup) -> f64 {
    s.chair.variables()[0].limits.upper
}

/// Sends `start` (stance, chair angle, arm joints) to `p` for `goal` with the chair at
/// `pose`: the answer and the plan sent, if any.
fn ask(
    p: &mut Planner,
    id: u64,
    start: WorldState,
    goal: f64,
    pose: Isometry3<f64>,
) -> (Answer, Option<Plan>) {
    let r = StartRequest {
        request_id: id,
        start,
        goal,
        chair_pose: pose,
    };
    let joints = p.domain().setup().base_configuration();
    let wire = request_to_wire(&r, p.shape(), &joints, 0.0).unwrap();
    let mut out = ipc_types::Plan::new_boxed();
    let a = p.answer(&wire, &mut out);
    (a, p.last_plan().cloned())
}

/// The fold from the rest posture, answered by a search (and kept).
fn fold(p: &mut Planner, s: &ChairSetup) -> Plan {
    let start = p.domain().start_at_rest(0.0);
    let (a, plan) = ask(p, 1, start, folded(s), s.chair_pose);
    assert_eq!(a.status, "ok", "{a:?}");
    assert!(!a.reused.plan_reused);
    assert_eq!(p.stored_plans(), 1);
    plan.unwrap()
}

/// The stance before each step of `plan`, from all free.
fn stances(plan: &Plan) -> Vec<Stance> {
    let mut s = Stance::free::<2>();
    let mut out = Vec::new();
    for step in &plan.steps {
        out.push(s);
        match step.kind {
            StepKind::Grasp => {
                s = s
                    .with(
                        step.gripper.unwrap(),
                        Attachment::Holding(step.grasp_id.unwrap()),
                    )
                    .unwrap()
            }
            StepKind::Release => s = s.with(step.gripper.unwrap(), Attachment::Free).unwrap(),
            _ => {}
        }
    }
    out
}

fn state_at(step: &PlanStep, row: usize, stance: Stance) -> WorldState {
    let r = &step.path[row];
    WorldState {
        stance,
        object: vec![r[ROBOT_DOF]],
        robot: r[..ROBOT_DOF].to_vec(),
    }
}

fn held_names(s: &ChairSetup, stance: &Stance) -> [Option<String>; 2] {
    [0, 1].map(|g| {
        stance
            .get(g)
            .grasp()
            .map(|id| s.grasps[id as usize].name.clone())
    })
}

fn validate(s: &ChairSetup, plan: &Plan, stance: &Stance) -> ValidationReport {
    validate_chair_plan(
        plan,
        s,
        held_names(s, stance),
        folded(s),
        &ValidationConfig::default(),
    )
    .unwrap()
}

#[test]
fn a_start_on_the_kept_plan_joins_it_and_the_answer_is_valid() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    for (k, step) in fold.steps.iter().enumerate() {
        let start = state_at(step, 0, st[k]);
        let (a, plan) = ask(
            &mut p,
            10 + k as u64,
            start.clone(),
            folded(&s),
            s.chair_pose,
        );
        assert_eq!(a.status, "ok", "{a:?}");
        let r = a.reused;
        assert!(r.plan_reused, "step {k}: {r:?}");
        assert!(r.domain_kept);
        assert_eq!(r.stored_plans, 1, "a reused answer is not kept again");
        assert_eq!(r.joined_step, Some(k as u32));
        assert_eq!(r.joined_row, Some(0));
        assert_eq!(r.connection_steps, 0);
        assert_eq!(r.steps_reused as usize, fold.steps.len() - k);
        assert_eq!(r.ik_calls, 0, "{r:?}");
        let plan = plan.unwrap();
        assert_eq!(plan.steps[..], fold.steps[k..], "the kept steps, unchanged");
        assert_eq!(plan.start_robot, start.robot);
        let v = validate(&s, &plan, &st[k]);
        assert!(v.valid, "step {k}: {:?}", v.errors);
    }
    assert_eq!(p.stored_plans(), 1);
    // at the goal already: answered as a search answers it, not from the kept chair move
    let last = fold.steps.last().unwrap();
    let mut end = stances(&fold).pop().unwrap();
    if let (StepKind::Grasp, Some(g), Some(id)) = (last.kind, last.gripper, last.grasp_id) {
        end = end.with(g, Attachment::Holding(id)).unwrap();
    }
    let at_goal = state_at(last, last.path.len() - 1, end);
    let (a, _) = ask(&mut p, 19, at_goal.clone(), folded(&s), s.chair_pose);
    assert!(!a.reused.plan_reused, "{:?}", a.reused);
    let (c, _) = ask(&mut planner(&s), 19, at_goal, folded(&s), s.chair_pose);
    assert_eq!((a.status, a.steps), (c.status, c.steps));
}

#[test]
fn a_slipped_grasp_joins_the_kept_grasp_step_and_the_answer_is_valid() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    let tol = NodeSettings::default().reuse_angle_tolerance_rad;
    let wire = planner::wire::to_wire(&fold, &s.robot, 1).unwrap();
    let mut slips = 0;
    for (k, step) in fold.steps.iter().enumerate() {
        if step.kind != StepKind::Grasp {
            continue;
        }
        // where the executor asks after a grasp closed on nothing: backed off along the
        // grasp's approach (which the wire plan states) to the pre-grasp pose, the grasping
        // arm off by a tracking error, the chair estimate off by less than the tolerance
        let j = step.approach_row().expect("a grasp step has an approach");
        assert!(j > 0, "step {k}: a transfer before the approach");
        assert_eq!(wire.steps()[k].approach_start(), Some(j), "step {k}");
        let a_ = step.gripper.unwrap();
        let mut start = state_at(step, j, st[k]);
        for (i, q) in start.robot[a_ * ARM_DOF..(a_ + 1) * ARM_DOF]
            .iter_mut()
            .enumerate()
        {
            *q += 2e-3 * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let lower = s.chair.variables()[0].limits.lower;
        start.object[0] = (start.object[0] + 0.6 * tol).max(lower);
        let (a, plan) = ask(
            &mut p,
            20 + k as u64,
            start.clone(),
            folded(&s),
            s.chair_pose,
        );
        assert_eq!(a.status, "ok", "{a:?}");
        assert!(a.reused.plan_reused, "step {k}: {:?}", a.reused);
        assert_eq!(a.reused.joined_step, Some(k as u32));
        assert_eq!(a.reused.joined_row, Some(j as u32), "step {k}");
        // the grasping arm's connection is inside the grasp step: no step added
        assert_eq!(a.reused.connection_steps, 0);
        let plan = plan.unwrap();
        assert_eq!(plan.steps.len(), fold.steps.len() - k);
        assert_eq!(plan.steps[0].kind, StepKind::Grasp);
        assert_eq!(plan.steps[0].path[0][..ROBOT_DOF], start.robot[..]);
        // the approach again, not the transfer
        let again = &plan.steps[0].path;
        assert!(
            again.len() < step.path.len(),
            "step {k}: the transfer is not repeated"
        );
        assert_eq!(again[again.len() - (step.path.len() - j)..], step.path[j..]);
        assert_eq!(plan.steps[1..], fold.steps[k + 1..]);
        // the plan states the kept angle
        assert_eq!(plan.start_object[0], step.path[0][ROBOT_DOF]);
        assert!((plan.start_object[0] - start.object[0]).abs() <= tol);
        let v = validate(&s, &plan, &st[k]);
        assert!(v.valid, "step {k}: {:?}", v.errors);
        slips += 1;
    }
    assert!(slips >= 2, "the fold has at least two grasps");
}

#[test]
fn a_holding_arm_off_its_kept_posture_is_moved_onto_it_by_a_certified_step() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    // the second grasp: the first arm holds the back, the other one grasps the seat
    let k = fold
        .steps
        .iter()
        .enumerate()
        .position(|(i, x)| x.kind == StepKind::Grasp && st[i].holding_count() == 1)
        .unwrap();
    let holder = st[k].held().next().unwrap().0;
    let mut start = state_at(&fold.steps[k], 0, st[k]);
    start.robot[holder * ARM_DOF + 6] += 1e-3; // the wrist roll: the tool turns about its axis
    let (a, plan) = ask(&mut p, 30, start.clone(), folded(&s), s.chair_pose);
    assert!(a.reused.plan_reused, "{:?}", a.reused);
    assert_eq!(a.reused.connection_steps, 1);
    let plan = plan.unwrap();
    assert_eq!(plan.steps[0].kind, StepKind::MoveArm);
    assert_eq!(plan.steps[0].gripper, Some(holder));
    assert_eq!(plan.steps[1..], fold.steps[k..]);
    let v = validate(&s, &plan, &st[k]);
    assert!(v.valid, "{:?}", v.errors);

    // beyond the hold tolerance it is searched for instead
    let mut far = start;
    far.robot[holder * ARM_DOF + 6] += 2.0 * NodeSettings::default().reuse_hold_tolerance_rad;
    let (a, _) = ask(&mut p, 31, far, folded(&s), s.chair_pose);
    assert!(!a.reused.plan_reused, "{:?}", a.reused);
}

#[test]
fn a_moved_chair_a_new_goal_or_a_far_angle_is_searched_for() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    let start = state_at(&fold.steps[1], 0, st[1]);
    let settings = NodeSettings::default();

    // a new goal: the kept plan reaches another angle
    let (a, plan) = ask(&mut p, 40, start.clone(), 1.2, s.chair_pose);
    assert_eq!(a.status, "ok", "{a:?}");
    assert!(!a.reused.plan_reused, "{:?}", a.reused);
    assert_eq!(a.reused.joined_step, None);
    assert!((plan.unwrap().steps.last().unwrap().object_to[0] - 1.2).abs() < 1e-6);
    assert_eq!(p.stored_plans(), 2, "the plan searched for is kept too");

    // the chair angle beyond the tolerance
    let mut off = start.clone();
    off.object[0] += 1.5 * settings.reuse_angle_tolerance_rad;
    let (a, _) = ask(&mut p, 41, off, folded(&s), s.chair_pose);
    assert_eq!(a.status, "ok", "{a:?}");
    assert!(!a.reused.plan_reused, "{:?}", a.reused);

    // the chair moved within the pose tolerance: the same world, the plan is joined
    let near = Translation3::new(0.5 * settings.pose_tolerance_m, 0.0, 0.0) * s.chair_pose;
    let (a, _) = ask(&mut p, 42, start.clone(), folded(&s), near);
    assert!(a.reused.plan_reused, "{:?}", a.reused);

    // beyond it, with the chair's back held at its grasp: the hand says the chair is where it
    // was, and the estimate's pose is not taken
    let stored = p.stored_plans();
    assert!(stored >= 2);
    let moved = Translation3::new(2.0 * settings.pose_tolerance_m, 0.0, 0.0) * s.chair_pose;
    let (a, _) = ask(&mut p, 43, start, folded(&s), moved);
    assert_eq!(a.chair_pose_from, "grasps", "{a:?}");
    assert!(
        a.reused.domain_kept && a.reused.plan_reused,
        "{:?}",
        a.reused
    );
    assert!((a.pose_offset_m - 2.0 * settings.pose_tolerance_m).abs() < 1e-9);

    // beyond it with nothing held: the world changed, every kept plan is dropped
    let free = state_at(&fold.steps[0], 0, st[0]);
    assert!(free.stance.held().next().is_none());
    let (a, _) = ask(&mut p, 44, free, folded(&s), moved);
    assert_eq!(a.chair_pose_from, "estimate", "{a:?}");
    assert!(!a.reused.domain_kept);
    assert_eq!(a.reused.stored_plans, 0, "{:?}", a.reused);
    assert!(!a.reused.plan_reused);
}

/// A chair held half folded keeps the pose its held grasps confirm: in the middle of each
/// chair step, with a base pose estimate 15 mm and 1.5 degrees off (the camera sees few of the
/// chair's tags there; such an estimate, taken, left the held grasps 2.7 mm from the hands and
/// the request was refused), the answer plans from the pose the planner had, and its plan
/// passes the independent validator at the chair's true pose. A chair that did move, with
/// hands holding it where it now is, is taken at the estimate's pose.
#[test]
fn a_held_chair_keeps_the_pose_its_grasps_confirm_against_an_estimate_that_is_off() {
    let s = setup();
    let mut p = planner(&s);
    let kept = fold(&mut p, &s);
    let st = stances(&kept);
    let off = Translation3::new(0.012, -0.009, 0.0)
        * s.chair_pose
        * nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 1.5f64.to_radians());
    let mut checked = 0;
    for (k, step) in kept.steps.iter().enumerate() {
        if step.kind != StepKind::MoveObject {
            continue;
        }
        let start = state_at(step, step.path.len() / 2, st[k]);
        let (a, plan) = ask(&mut p, 60 + k as u64, start, folded(&s), off);
        assert_eq!(a.status, "ok", "step {k}: {a:?}");
        assert_eq!(a.chair_pose_from, "grasps", "{a:?}");
        assert!(a.reused.domain_kept, "{:?}", a.reused);
        assert!((a.pose_offset_m - 0.015).abs() < 1e-9, "{a:?}");
        assert!(
            (a.pose_offset_rad - 1.5f64.to_radians()).abs() < 1e-9,
            "{a:?}"
        );
        assert!(a.held_residual_m.is_some_and(|d| d < 1e-4), "{a:?}");
        let v = validate(&s, &plan.unwrap(), &st[k]);
        assert!(v.valid, "step {k}: {:?}", v.errors);
        checked += 1;
    }
    assert_eq!(checked, 2, "the fold has two chair steps");

    // the chair really is at `off`: a fold planned there, stopped half way through its last
    // chair step, asked of the planner whose chair is at the old pose
    let moved = ChairSetup {
        chair_pose: off,
        ..s.clone()
    };
    let mut q = planner(&moved);
    let there = fold(&mut q, &moved);
    let k = there
        .steps
        .iter()
        .rposition(|st| st.kind == StepKind::MoveObject)
        .unwrap();
    let step = &there.steps[k];
    let start = state_at(step, step.path.len() / 2, stances(&there)[k]);
    let (a, plan) = ask(&mut p, 70, start, folded(&s), off);
    assert_eq!(a.chair_pose_from, "estimate", "{a:?}");
    assert!(!a.reused.domain_kept, "{:?}", a.reused);
    assert_eq!(a.status, "ok", "{a:?}");
    let v = validate(&moved, &plan.unwrap(), &stances(&there)[k]);
    assert!(v.valid, "{:?}", v.errors);
}

/// A start in collision is not joined to a kept plan: the palm pushed into the tube past the
/// grasp pose is no approach contact (the open fingers on the approach itself may touch the
/// tube), and the answer, warm or cold, first leaves the contact by an escape step
/// (`ChairDomain`'s escape; before it, both refused the start) and passes the validator.
#[test]
fn a_palm_pushed_into_the_tube_is_no_approach_and_leaves_by_an_escape() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    // the arm pushed on past the grasp pose along its approach, the palm into the tube: no
    // start may be there (the open fingers on the approach itself may touch the tube)
    let k = fold
        .steps
        .iter()
        .position(|x| x.kind == StepKind::Grasp)
        .unwrap();
    let step = &fold.steps[k];
    let n = step.path.len();
    let mut start = state_at(step, n - 1, st[k]);
    let before = &step.path[n - 2];
    for (q, b) in start.robot.iter_mut().zip(before) {
        *q += 6.0 * (*q - b);
    }
    let (a, plan) = ask(&mut p, 50, start.clone(), folded(&s), s.chair_pose);
    assert_eq!(a.status, "ok", "{a:?}");
    assert!(!a.reused.plan_reused, "{:?}", a.reused);
    assert!(
        a.escaped_contacts
            .iter()
            .any(|c| c.contains("object/chair_back")),
        "{a:?}"
    );
    let plan = plan.unwrap();
    assert_eq!(plan.steps[0].kind, StepKind::MoveArm);
    assert_eq!(plan.steps[0].gripper, step.gripper);
    let v = validate(&s, &plan, &st[k]);
    assert!(v.valid, "{:?}", v.errors);
    assert!(
        !v.escape_pairs.is_empty(),
        "the validator sees the start's contact"
    );
    let mut cold = planner(&s);
    let (c, _) = ask(&mut cold, 50, start, folded(&s), s.chair_pose);
    assert_eq!(
        (c.status, &c.escaped_contacts),
        (a.status, &a.escaped_contacts)
    );
}

#[test]
fn a_connection_that_collides_is_not_made_and_the_start_is_searched_for() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    // the second grasp's stance (one arm holds the back), its free arm where every straight
    // line to the kept grasp step's rows collides (found by sampling postures around the
    // step's start and checking each line with the validator, as below)
    let k = 1;
    let step = &fold.steps[k];
    assert_eq!(step.kind, StepKind::Grasp);
    let arm = step.gripper.unwrap();
    let mut start = state_at(step, 0, st[k]);
    start.robot[arm * ARM_DOF..(arm + 1) * ARM_DOF].copy_from_slice(&[
        0.6850860226432838,
        -0.2518851145039882,
        -1.142250514570392,
        -1.2990700498058638,
        -0.626598652883728,
        -0.44344931766240014,
        -0.9927053244842435,
    ]);
    // the independent validator: a straight move from the start to any row of the kept
    // grasp step (where a connection would end) collides
    let theta = start.object[0];
    for j in 0..step.path.len() - 1 {
        let mut rows = vec![[start.robot.clone(), vec![theta]].concat()];
        let to = &step.path[j];
        for t in 1..=40 {
            let f = t as f64 / 40.0;
            let mut r = rows[0].clone();
            for c in arm * ARM_DOF..(arm + 1) * ARM_DOF {
                r[c] += f * (to[c] - r[c]);
            }
            rows.push(r);
        }
        let one = Plan {
            start_robot: start.robot.clone(),
            start_object: vec![theta],
            steps: vec![PlanStep::new(
                StepKind::MoveArm,
                Some((arm, fold.grippers[arm].clone())),
                None,
                vec![theta],
                vec![theta],
                rows,
            )],
            ..fold.clone()
        };
        let v = validate_chair_plan(
            &one,
            &s,
            held_names(&s, &st[k]),
            theta,
            &ValidationConfig::default(),
        )
        .unwrap();
        assert!(!v.valid, "row {j}: the straight move is clear");
        assert!(
            v.errors.iter().any(|e| e.contains("collision")),
            "row {j}: {:?}",
            v.errors
        );
    }
    let (a, plan) = ask(&mut p, 60, start.clone(), folded(&s), s.chair_pose);
    assert_eq!(a.status, "ok", "{a:?}");
    assert!(!a.reused.plan_reused, "{:?}", a.reused);
    assert_eq!((a.reused.joined_step, a.reused.steps_reused), (None, 0));
    assert!(a.reused.ik_calls > 0, "a search ran: {:?}", a.reused);
    assert_eq!(p.stored_plans(), 2);
    let v = validate(&s, &plan.unwrap(), &st[k]);
    assert!(v.valid, "{:?}", v.errors);
}

/// A planner of the fold's set-up with these node settings ([`planner`]: the defaults).
fn planner_with(s: &ChairSetup, settings: NodeSettings) -> Planner {
    Planner::new(
        s.clone(),
        ChairConfig::default(),
        SearchConfig::default(),
        settings,
    )
    .unwrap()
}

#[test]
fn the_held_grasps_give_the_angle_of_every_closed_chain_row() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    let mut rows = 0;
    for (k, step) in fold.steps.iter().enumerate() {
        let moving = step.kind == StepKind::MoveObject;
        for r in 0..step.path.len() {
            let at = state_at(step, r, st[k]);
            for delta in [-0.07, -0.02, 0.0, 0.03, 0.07] {
                let mut start = at.clone();
                start.object[0] += delta;
                let held = p.domain().held_angle(&start, 0.1);
                if !moving {
                    // before the closed chain only the chair's base (the back) is held, which
                    // says nothing of the angle; the release steps' first row is the chair
                    // step's last
                    if k + 1 < fold.steps.len() && fold.steps[k].kind == StepKind::Release {
                        continue;
                    }
                    assert_eq!(held, None, "step {k} row {r}");
                    continue;
                }
                let held = held.unwrap_or_else(|| panic!("step {k} row {r}: no held angle"));
                assert_eq!(held.grasps, 1, "only the seat grasp moves with the angle");
                assert!(held.hands_at_grasps(), "step {k} row {r}: {held:?}");
                let (lo, hi) = p.domain().chair_limits();
                if at.object[0] + delta < lo - 0.1 || at.object[0] + delta > hi + 0.1 {
                    continue;
                }
                // the rows are on the closed chain to the IK tolerance (4.6e-6 m at most over
                // the fold), which is 1e-5 rad of the chair's seat
                assert!(
                    (held.angle - at.object[0]).abs() < 1e-5,
                    "step {k} row {r} estimate {delta:+}: {held:?} against {}",
                    at.object[0]
                );
                rows += 1;
            }
        }
    }
    assert!(rows > 100, "{rows}");
}

#[test]
fn a_held_chair_starts_from_the_angle_its_grasps_imply_not_from_the_estimate() {
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    // the old rule, the search from the estimate itself
    let mut domain = ChairDomain::new(s.clone(), ChairConfig::default(), folded(&s)).unwrap();
    // a window too narrow to reach the grasps' angle
    let mut narrow = planner_with(
        &s,
        NodeSettings {
            held_angle_window_rad: 0.01,
            ..NodeSettings::default()
        },
    );
    let mut checked = 0;
    for (k, step) in fold.steps.iter().enumerate() {
        if step.kind != StepKind::MoveObject {
            continue;
        }
        // a stop half way through the chair step, and an estimate 0.05 rad behind (the chair is
        // moving toward the goal, the camera lags), less than the executor's 0.08 rad
        let at = state_at(step, step.path.len() / 2, st[k]);
        let mut start = at.clone();
        let dir = (folded(&s) - at.object[0]).signum();
        start.object[0] -= 0.05 * dir;
        let (a, plan) = ask(
            &mut p,
            40 + k as u64,
            start.clone(),
            folded(&s),
            s.chair_pose,
        );
        assert_eq!(a.status, "ok", "step {k}: {a:?}");
        assert_eq!(a.chair_angle_from, "grasps", "{a:?}");
        assert_eq!(
            a.estimate_rad, start.object[0],
            "the request's estimate, reported"
        );
        let offset = a.estimate_offset_rad.unwrap();
        assert!((offset - 0.05 * dir).abs() < 1e-5, "{offset}");
        let plan = plan.unwrap();
        assert!((plan.start_object[0] - at.object[0]).abs() < 1e-5);
        let v = validate(&s, &plan, &st[k]);
        assert!(v.valid, "step {k}: {:?}", v.errors);

        // from the estimate the hands are 3 cm off their grasps: the search plans from there,
        // and the validator refuses its plan
        let out = planner::plan(&mut domain, start.clone(), &SearchConfig::default());
        let plan = out.plan().expect("the search plans from the estimate");
        assert_eq!(plan.start_object[0], start.object[0]);
        let v = validate(&s, plan, &st[k]);
        assert!(
            !v.valid,
            "step {k}: a plan from the estimate passed the validator"
        );
        // the node refuses what no angle within its window explains
        let (b, _) = ask(&mut narrow, 40 + k as u64, start, folded(&s), s.chair_pose);
        assert_eq!(b.status, "invalid_request", "{b:?}");
        let why = b.reason.unwrap();
        assert!(why.contains("mm from the tool frames at best"), "{why}");
        checked += 1;
    }
    assert_eq!(checked, 2, "the fold has two chair steps");
    // nothing held that fixes the angle: the estimate stays
    let start = state_at(&fold.steps[1], 0, st[1]);
    let (a, _) = ask(&mut p, 50, start, folded(&s), s.chair_pose);
    assert_eq!(
        (a.chair_angle_from, a.estimate_offset_rad),
        ("estimate", None)
    );
}

/// The rows of grasp step `step` (arm `arm`, grasp `g`) from its pre-grasp pose on (its
/// approach), with the tool frame's largest distance from the approach line and from the
/// grasp's orientation over them.
fn approach_rows(p: &Planner, step: &PlanStep) -> (std::ops::Range<usize>, f64, f64) {
    let (a, g) = (step.gripper.unwrap(), step.grasp_id.unwrap());
    let d = p.domain();
    let approach = d.options().approach;
    let tool = |r: &Vec<f64>| {
        d.arm_chain(a)
            .unwrap()
            .fk(&r[a * ARM_DOF..(a + 1) * ARM_DOF])
    };
    let target = |r: &Vec<f64>, back| {
        d.grasp_target_near(g, r[ROBOT_DOF], back, a, &r[a * ARM_DOF..(a + 1) * ARM_DOF])
            .unwrap()
    };
    let pre = step
        .path
        .iter()
        .rposition(|r| {
            (tool(r).translation.vector - target(r, approach).translation.vector).norm() < 1e-4
        })
        .expect("the grasp step passes its pre-grasp pose");
    let (mut lateral, mut rotation) = (0.0f64, 0.0f64);
    for r in &step.path[pre..] {
        let (t, x) = (target(r, 0.0), tool(r));
        let axis = t.rotation * nalgebra::Vector3::x();
        let off = x.translation.vector - t.translation.vector;
        lateral = lateral.max((off - off.dot(&axis) * axis).norm());
        rotation = rotation.max(t.rotation.angle_to(&x.rotation));
    }
    (pre..step.path.len(), lateral, rotation)
}

/// A stop on a grasp's approach (or on a release's back-off) leaves the open fingers at the
/// tube, where the approach let them touch it: the planner takes that start, its plan's first
/// step is that arm's grasp (it retreats along the approach first), and the validator passes it. Before, every such start was refused
/// as a start in collision and the executor faulted.
#[test]
fn a_start_stopped_on_a_grasp_approach_is_planned_and_valid() {
    use planner::{Counters, Domain};
    let s = setup();
    let mut p = planner(&s);
    let fold = fold(&mut p, &s);
    let st = stances(&fold);
    let mut d = ChairDomain::new(s.clone(), ChairConfig::default(), folded(&s)).unwrap();
    let mut checked = 0;
    for (k, step) in fold.steps.iter().enumerate() {
        let stance = match step.kind {
            StepKind::Grasp => st[k],
            // the gripper opened at the release's first row
            StepKind::Release => st[k].with(step.gripper.unwrap(), Attachment::Free).unwrap(),
            _ => continue,
        };
        // every row of the step is a start the planner takes
        for r in 0..step.path.len() {
            let start = state_at(step, r, stance);
            let ok = d.check_request(&start, &mut Counters::default());
            assert!(
                ok.is_ok(),
                "step {k} row {r} of {}: {ok:?}",
                step.path.len()
            );
            checked += 1;
        }
        if step.kind != StepKind::Grasp {
            continue;
        }
        let (rows, lateral, rotation) = approach_rows(&p, step);
        assert!(
            lateral < 5e-3 && rotation < 2e-2,
            "step {k}: bow {lateral} m, {rotation} rad"
        );
        eprintln!(
            "step {k}: approach rows {rows:?}, bow {:.2} mm {:.2} mrad",
            lateral * 1e3,
            rotation * 1e3
        );
        // from half way along the approach: a plan, valid, whose first step retreats
        let start = state_at(step, (rows.start + rows.end) / 2, stance);
        let out = planner::plan(&mut d, start, &SearchConfig::default());
        let plan = out
            .plan()
            .unwrap_or_else(|| panic!("step {k}: {:?}", out.failure()));
        let first = &plan.steps[0];
        assert_eq!((first.kind, first.gripper), (StepKind::Grasp, step.gripper));
        let v = validate(&s, plan, &stance);
        assert!(v.valid, "step {k}: {:?}", v.errors);
    }
    assert!(checked > 300, "{checked}");
}
