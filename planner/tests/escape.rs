//! A start in contact after the chair was knocked into a free arm (`ChairDomain`'s escape step,
//! `Domain::escape`): the plan begins with a `move_arm` step of that arm out of the contact and
//! passes the independent validator, whose own rule lets the start's contact pairs touch along
//! that first step only; a plan that does not leave the contact, or that lacks the escape, is
//! refused by the validator. Along each escape, checked on its own in a world built here, no
//! pair that starts farther than the escape's 2.5 mm floor comes nearer than it, but the hand
//! against the chair.

use std::path::PathBuf;

use model::collision::{Allowances, Part, DISTANCE_SLACK};
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths, ARM_DOF, ROBOT_DOF};
use planner::validate::{validate_chair_plan, ValidationConfig, ValidationReport};
use planner::{
    plan, Attachment, Counters, Domain, Plan, PlanStep, SearchConfig, Stance, StepKind, WorldState,
};

fn setup() -> ChairSetup {
    ChairSetup::load(&SetupPaths {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load")
}

fn validate(s: &ChairSetup, p: &Plan, goal: f64) -> ValidationReport {
    validate_chair_plan(p, s, [None, None], goal, &ValidationConfig::default()).unwrap()
}

/// The starts of the fold's first step (both grippers free, the first transfer under way)
/// with the chair knocked to `angles`, that the domain refuses for a contact between a robot
/// link and the chair.
fn knocked_starts(d: &mut ChairDomain, fold: &Plan, angles: &[f64]) -> Vec<WorldState> {
    refused_starts(d, fold, angles, "in collision: robot/")
}

/// The same starts refused with a reason containing `why`.
fn refused_starts(d: &mut ChairDomain, fold: &Plan, angles: &[f64], why: &str) -> Vec<WorldState> {
    let step = &fold.steps[0];
    let mut out = Vec::new();
    for row in step.path.iter().step_by(3) {
        for &theta in angles {
            let start = WorldState {
                stance: planner::Stance::free::<2>(),
                object: vec![theta],
                robot: row[..ROBOT_DOF].to_vec(),
            };
            match d.check_request(&start, &mut Counters::default()) {
                Err(e) if e.to_string().contains(why) => out.push(start),
                _ => {}
            }
        }
    }
    out
}

/// Asserts that `step` is an escape of arm `arm` from `start`: a `move_arm` step of that arm
/// that begins at the start itself and leaves the other arm's joints where they are. Returns
/// its last row.
fn assert_moves_only<'a>(step: &'a PlanStep, arm: usize, start: &WorldState) -> &'a [f64] {
    assert_eq!((step.kind, step.gripper), (StepKind::MoveArm, Some(arm)));
    assert_eq!(step.path[0][..ROBOT_DOF], start.robot[..]);
    let last = step.path.last().unwrap();
    for (k, (a, b)) in start.robot.iter().zip(&last[..ROBOT_DOF]).enumerate() {
        if k / ARM_DOF != arm {
            assert_eq!(a, b, "joint {k} of the other arm moved");
        }
    }
    last
}

/// The escape's rule, checked on its own along the escape `p.steps[0]` of arm `arm` from
/// `start` (both grippers free, fingers open), in a world built here, at 20 states per row
/// segment (sampling: this can only show a violation): every pair of parts closer than the
/// floor (the margin less the least step, 2.5 mm) at some state is either a pair already that
/// close at the start, or a hand link of the escaping arm against a chair link. Returns the
/// number of states looked at.
fn assert_escape_keeps_its_floor(
    s: &ChairSetup,
    p: &Plan,
    start: &WorldState,
    arm: usize,
) -> usize {
    let motion = ChairConfig::default().free_path.motion;
    let floor = motion.margin - motion.min_step;
    let world = s.collision_world(0).unwrap();
    let none = Allowances::none();
    let full = |row: &[f64]| {
        let mut q = s.base_configuration();
        for (k, n) in p.robot_joints.iter().enumerate() {
            q[s.robot.variable_index(n).unwrap()] = row[k];
        }
        for a in &s.arms {
            q[a.gripper_variable()] = a.gripper_value(a.spec().max_opening);
        }
        q
    };
    let theta = start.object[0];
    let at_start = world
        .pairs_within(&full(&start.robot), &[theta], &none, floor)
        .unwrap();
    let hand = |x: Part| matches!(x, Part::Robot(l) if s.arms[arm].is_hand_link(l));
    let mut states = 0;
    for w in p.steps[0].path.windows(2) {
        for k in 0..20 {
            let t = f64::from(k) / 20.0;
            let row: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| a + t * (b - a))
                .collect();
            for (x, y, d) in world
                .pairs_within(&full(&row), &[theta], &none, floor)
                .unwrap()
            {
                let was = at_start.iter().any(|&(a, b, _)| (a, b) == (x, y));
                let hand_on_chair = (hand(x) && matches!(y, Part::Object(_)))
                    || (hand(y) && matches!(x, Part::Object(_)));
                assert!(
                    was || hand_on_chair || d >= floor - 2.0 * DISTANCE_SLACK,
                    "{} / {} at {:.2} mm along the escape, below the {:.1} mm floor",
                    world.part_name(x),
                    world.part_name(y),
                    d * 1e3,
                    floor * 1e3
                );
            }
            states += 1;
        }
    }
    states
}

/// The setup, the folded angle, a domain for the fold and the fold it plans from rest.
fn folded_domain() -> (ChairSetup, f64, ChairDomain, Plan) {
    folded_domain_with(ChairConfig::default())
}

/// [`folded_domain`] with the domain configured by `cfg`.
fn folded_domain_with(cfg: ChairConfig) -> (ChairSetup, f64, ChairDomain, Plan) {
    let s = setup();
    let folded = s.chair.variables()[0].limits.upper;
    let mut d = ChairDomain::new(s.clone(), cfg, folded).unwrap();
    let rest = d.start_at_rest(0.0);
    let fold = plan(&mut d, rest, &SearchConfig::default())
        .result
        .expect("the fold plans");
    (s, folded, d, fold)
}

#[test]
fn a_free_arm_the_chair_was_knocked_into_escapes_and_the_plan_is_valid() {
    let (s, folded, mut d, fold) = folded_domain();
    let starts = knocked_starts(&mut d, &fold, &[0.25, 0.35, 0.45, 0.6]);
    assert!(starts.len() >= 3, "{} knocked starts", starts.len());
    let (mut escaped, mut sharp) = (0, 0);
    for start in &starts {
        let out = plan(&mut d, start.clone(), &SearchConfig::default());
        let p = match out.result {
            Ok(p) => p,
            Err(e) => {
                eprintln!("not escaped: {e}");
                continue;
            }
        };
        let first = &p.steps[0];
        let arm = first.gripper.unwrap();
        let last = assert_moves_only(first, arm, start);
        assert_eq!(p.start_robot, start.robot);
        assert_eq!(p.start_object, start.object);
        let v = validate(&s, &p, folded);
        assert!(v.valid, "{:?}", v.errors);
        assert!(assert_escape_keeps_its_floor(&s, &p, start, arm) > 0);
        // the escape's end passes the domain's checks: the search planned on from there
        let end = WorldState {
            stance: start.stance,
            object: start.object.clone(),
            robot: last[..ROBOT_DOF].to_vec(),
        };
        assert!(d.check_request(&end, &mut Counters::default()).is_ok());

        escaped += 1;
        if v.escape_pairs.is_empty() {
            // only the open hand touches the chair, within the validator's approach zone of a
            // grasp on it (10 cm of a grasp pose), which lets a hand that starts there touch;
            // the planner's narrower test (the grasp's approach line) refused the start
            continue;
        }
        // the validator's rule is its own and sharp: without the escape the start's contact is
        // a collision, and an escape that stops short of clearing it ends in contact
        let mut no_escape = p.clone();
        no_escape.steps.remove(0);
        let v = validate(&s, &no_escape, folded);
        // the contact at the start itself (t = 0 of the jump to the next step's first row;
        // a collision further along that jump says nothing of the start)
        if !v
            .errors
            .iter()
            .any(|e| e.starts_with("step 0 before row 0: collision") && e.ends_with("at t=0.000"))
        {
            // only the open hand touches the seat, near a grasp on it: the validator's approach
            // zone (10 cm of a grasp pose) lets a hand that starts there touch, where the
            // planner's narrower test (on the grasp's approach line) does not
            continue;
        }
        sharp += 1;
        let mut short = p.clone();
        let row0 = short.steps[0].path[0].clone();
        short.steps[0].path = vec![row0.clone(), row0];
        let v = validate(&s, &short, folded);
        assert!(
            v.errors
                .iter()
                .any(|e| e.contains("step 0") && e.contains("collision")),
            "an escape that does not move passed: {:?}",
            v.errors
        );
    }
    eprintln!(
        "{escaped} of {} knocked starts escaped; {sharp} in contact under the validator's rule",
        starts.len()
    );
    assert!(sharp >= 1, "no escape from a contact the validator sees");
    assert_eq!(
        escaped,
        starts.len(),
        "{escaped} of {} knocked starts escaped",
        starts.len()
    );
}

/// A knock that leaves a free arm's link within the 3 mm motion margin of the chair, short of
/// touching it, is refused by the start check (no motion from there can be certified) and
/// left by an escape too: the plan's first step moves that arm, and the plan is valid.
#[test]
fn a_free_arm_left_within_the_margin_of_the_knocked_chair_escapes_too() {
    within_the_margin_escapes(folded_domain());
}

/// The same from the fold planned with 4 RRT-Connect candidates, whose first transfer passes
/// the seat elsewhere: a knock there leaves the left elbow 2.5-3 mm from the seat, which the
/// escape let come to 1.8 mm while it let every pair within the margin touch, and the
/// validator (which lets only the pairs within its 2.5 mm motion step touch) refused the plan.
/// Each pair within the margin now keeps the margin less the least step (2.5 mm).
#[test]
fn a_pair_within_the_margin_keeps_its_floor_along_the_escape() {
    let mut cfg = ChairConfig::default();
    cfg.free_path.candidates = 4;
    within_the_margin_escapes(folded_domain_with(cfg));
}

fn within_the_margin_escapes((s, folded, mut d, fold): (ChairSetup, f64, ChairDomain, Plan)) {
    let angles: Vec<f64> = (0..=40).map(|k| 0.2 + 0.01 * f64::from(k)).collect();
    let starts = refused_starts(&mut d, &fold, &angles, "mm every certified motion keeps");
    assert!(!starts.is_empty(), "no knocked start within the margin");
    for start in &starts {
        assert!(
            d.start_contacts(start).iter().all(|c| c.ends_with(" mm)")),
            "near pairs only: {:?}",
            d.start_contacts(start)
        );
        let p = plan(&mut d, start.clone(), &SearchConfig::default())
            .result
            .unwrap_or_else(|e| panic!("a start within the margin was not escaped: {e}"));
        assert_eq!(p.steps[0].kind, StepKind::MoveArm);
        let arm = p.steps[0].gripper.unwrap();
        assert!(assert_escape_keeps_its_floor(&s, &p, start, arm) > 0);
        let v = validate(&s, &p, folded);
        assert!(v.valid, "{:?}", v.errors);
    }
    eprintln!("{} starts within the margin escaped", starts.len());
}

/// The right arm too, with the left holding: after the fold's first grasp (the left gripper on
/// the chair's back, a link the chair joint does not move), the chair knocked onto the free
/// right arm during its transfer to the seat is left by a move of the right arm alone, and the
/// plan, validated with the left gripper holding, is valid.
#[test]
fn a_free_right_arm_the_chair_was_knocked_into_escapes_while_the_left_holds() {
    let (s, folded, mut d, fold) = folded_domain();
    let first = &fold.steps[0];
    assert_eq!(first.kind, StepKind::Grasp);
    let held = first.gripper.unwrap();
    let stance = Stance::free::<2>()
        .with(held, Attachment::Holding(first.grasp_id.unwrap()))
        .unwrap();
    let mut holding = [None, None];
    holding[held] = first.grasp.clone();
    let transfer = &fold.steps[1];
    assert_eq!(transfer.kind, StepKind::Grasp);
    let arm = transfer.gripper.unwrap();
    assert_ne!(arm, held);
    let prefix = format!("in collision: robot/{}_", &s.arm_name(arm)[..1]);
    let mut starts = Vec::new();
    for row in transfer.path.iter().step_by(3) {
        for k in 0..=12 {
            let start = WorldState {
                stance,
                object: vec![0.1 + 0.05 * f64::from(k)],
                robot: row[..ROBOT_DOF].to_vec(),
            };
            match d.check_request(&start, &mut Counters::default()) {
                Err(e) if e.to_string().contains(&prefix) => starts.push(start),
                _ => {}
            }
        }
    }
    assert!(!starts.is_empty(), "no knocked start against the {prefix}");
    let (mut escaped, mut in_contact, mut travel) = (0, 0, Vec::new());
    for start in &starts {
        let p = match plan(&mut d, start.clone(), &SearchConfig::default()).result {
            Ok(p) => p,
            Err(e) => {
                eprintln!("not escaped: {e}");
                continue;
            }
        };
        let last = assert_moves_only(&p.steps[0], arm, start);
        let v = validate_chair_plan(
            &p,
            &s,
            holding.clone(),
            folded,
            &ValidationConfig::default(),
        )
        .unwrap();
        assert!(v.valid, "{:?}", v.errors);
        // (the validator's approach zone lets a hand that starts within 10 cm of the grasp it
        // approaches touch its link; the planner's narrower test does not)
        in_contact += usize::from(!v.escape_pairs.is_empty());
        escaped += 1;
        travel.push(
            start
                .robot
                .iter()
                .zip(&last[..ROBOT_DOF])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt(),
        );
    }
    travel.sort_by(f64::total_cmp);
    eprintln!(
        "{escaped} of {} knocked starts of the right arm escaped; {in_contact} in contact under \
         the validator's rule; escape length median {:.3} rad, longest {:.3} rad",
        starts.len(),
        travel.get(travel.len() / 2).copied().unwrap_or(0.0),
        travel.last().copied().unwrap_or(0.0)
    );
    assert_eq!(escaped, starts.len());
}
