//! Collision queries on the project's PR2 and chair: known-colliding and known-free world
//! states of the arms, the chair and the floor, the automatic allowed-collision matrix, and
//! per-grasp allowances.

use model::collision::{AllowReason, Allowances, CollisionWorld, Part};
use model::scene::Scene;
use model::RobotModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use tests::asset;

struct Fixture {
    world: CollisionWorld,
    robot: RobotModel,
    chair: RobotModel,
    rest: Vec<f64>,
}

fn fixture(chair_pose: Option<Isometry3<f64>>) -> Fixture {
    let scene = Scene::from_file(asset("scene.toml")).expect("scene loads");
    let robot = RobotModel::from_urdf_file(&scene.robot.urdf).expect("robot loads");
    let chair = RobotModel::from_urdf_file(&scene.chair.urdf).expect("chair loads");
    let pose = chair_pose.unwrap_or(scene.chair.pose);
    let mut world = CollisionWorld::new(
        robot.clone(),
        scene.robot.base_pose,
        Some((chair.clone(), pose)),
        true,
    )
    .expect("world builds");
    world.compute_allowed_collisions(1000, 11);
    let rest = scene
        .rest_configuration(&robot)
        .expect("rest posture names real joints");
    Fixture {
        world,
        robot,
        chair,
        rest,
    }
}

fn set(f: &Fixture, q: &mut [f64], name: &str, v: f64) {
    q[f.robot.variable_index(name).unwrap()] = v;
}

fn names(f: &Fixture, contacts: &[(Part, Part)]) -> Vec<String> {
    contacts
        .iter()
        .map(|&(a, b)| format!("{} ~ {}", f.world.part_name(a), f.world.part_name(b)))
        .collect()
}

#[test]
fn the_rest_posture_is_free_with_the_chair_unfolded_and_folded() {
    let f = fixture(None);
    for angle in [0.0, 0.75, 1.45] {
        let c = f
            .world
            .contacts(&f.rest, &[angle], &Allowances::none())
            .unwrap();
        assert!(c.is_empty(), "angle {angle}: {:?}", names(&f, &c));
    }
}

#[test]
fn arms_crossed_collide_with_each_other() {
    let f = fixture(None);
    let mut q = f.robot.zero_configuration();
    set(&f, &mut q, "torso_lift_joint", 0.2);
    set(&f, &mut q, "r_shoulder_pan_joint", 0.7);
    set(&f, &mut q, "l_shoulder_pan_joint", -0.7);
    let c = f.world.contacts(&q, &[0.0], &Allowances::none()).unwrap();
    let n = names(&f, &c);
    assert!(
        n.iter()
            .any(|s| s.contains("robot/r_") && s.contains("robot/l_")),
        "expected a right-left arm contact, got {n:?}"
    );
}

#[test]
fn an_arm_reaching_down_to_the_side_hits_the_floor() {
    let f = fixture(None);
    let mut q = f.rest.clone();
    set(&f, &mut q, "torso_lift_joint", 0.0);
    set(&f, &mut q, "r_shoulder_pan_joint", -1.5);
    set(&f, &mut q, "r_shoulder_lift_joint", 1.3963);
    set(&f, &mut q, "r_upper_arm_roll_joint", 0.0);
    set(&f, &mut q, "r_elbow_flex_joint", 0.0);
    set(&f, &mut q, "r_wrist_flex_joint", -0.1);
    let c = f.world.contacts(&q, &[0.0], &Allowances::none()).unwrap();
    assert!(
        c.iter()
            .any(|&(a, b)| matches!((a, b), (Part::Robot(_), Part::Floor))),
        "expected a floor contact, got {:?}",
        names(&f, &c)
    );
    // The same arm level to the side is free.
    set(&f, &mut q, "r_shoulder_lift_joint", 0.0);
    let c = f.world.contacts(&q, &[0.0], &Allowances::none()).unwrap();
    assert!(c.is_empty(), "{:?}", names(&f, &c));
}

#[test]
fn an_arm_stretched_through_the_chair_back_hits_it() {
    // The chair 0.7 m ahead, facing the robot: the straight right arm at shoulder height goes
    // through the backrest.
    let pose = Isometry3::from_parts(
        Translation3::new(0.7, 0.0, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI),
    );
    let f = fixture(Some(pose));
    let back = Part::Object(f.chair.link_id("chair_back").unwrap());
    let mut q = f.rest.clone();
    set(&f, &mut q, "torso_lift_joint", 0.0);
    for j in [
        "r_shoulder_pan_joint",
        "r_shoulder_lift_joint",
        "r_upper_arm_roll_joint",
        "r_elbow_flex_joint",
        "r_forearm_roll_joint",
        "r_wrist_roll_joint",
    ] {
        set(&f, &mut q, j, 0.0);
    }
    set(&f, &mut q, "r_wrist_flex_joint", -0.1);
    let mut scratch = f.world.scratch();
    let first = f
        .world
        .first_collision(&mut scratch, &q, &[0.0], &Allowances::none())
        .unwrap();
    assert!(first.is_some());
    let c = f.world.contacts(&q, &[0.0], &Allowances::none()).unwrap();
    assert!(
        c.iter()
            .any(|&(a, b)| matches!(a, Part::Robot(_)) && b == back),
        "{:?}",
        names(&f, &c)
    );
    // Allowing exactly those pairs (what a grasp allowance does) clears the state.
    let mut allow = Allowances::none();
    for &(a, b) in &c {
        allow.allow(a, b);
    }
    assert!(!f
        .world
        .in_collision(&mut scratch, &q, &[0.0], &allow)
        .unwrap());
}

#[test]
fn the_allowed_collision_matrix_is_computed_not_listed() {
    let f = fixture(None);
    let id = |n: &str| Part::Robot(f.robot.link_id(n).unwrap());
    assert_eq!(
        f.world
            .allowed(id("r_upper_arm_link"), id("r_elbow_flex_link")),
        Some(AllowReason::Adjacent)
    );
    // Fingers of one gripper sit on the palm: adjacent.
    assert_eq!(
        f.world
            .allowed(id("r_gripper_l_finger_link"), id("r_gripper_palm_link")),
        Some(AllowReason::Adjacent)
    );
    // The head can never reach the floor: provably apart (swept about its joints and the
    // torso's lift, its shapes stay above z = 0).
    assert_eq!(
        f.world.allowed(id("head_tilt_link"), Part::Floor),
        Some(AllowReason::Apart)
    );
    // The left palm and the right elbow can meet (they did, in the fold the unsound matrix
    // planned): that pair is checked, whatever random samples say.
    assert_eq!(
        f.world
            .allowed(id("l_gripper_palm_link"), id("r_elbow_flex_link")),
        None
    );
    // The base always stands on the floor... unless its box ends above it; either way the pair is
    // not what planning checks.
    assert!(f.world.allowed(id("base_link"), Part::Floor).is_some());
    // Two forearms can meet: that pair stays checked.
    assert_eq!(
        f.world.allowed(id("r_forearm_link"), id("l_forearm_link")),
        None
    );
    // Robot against chair is never disabled by sampling.
    let seat = Part::Object(f.chair.link_id("chair_seat").unwrap());
    for l in 0..f.robot.links().len() {
        assert_eq!(f.world.allowed(Part::Robot(model::LinkId(l)), seat), None);
    }
}

#[test]
fn bad_lengths_are_errors_not_panics() {
    let f = fixture(None);
    let mut s = f.world.scratch();
    assert!(f
        .world
        .in_collision(&mut s, &f.rest[..3], &[0.0], &Allowances::none())
        .is_err());
    assert!(f
        .world
        .in_collision(&mut s, &f.rest, &[], &Allowances::none())
        .is_err());
}

#[test]
fn a_query_of_the_moving_arm_agrees_with_the_full_query() {
    use rand::SeedableRng;
    let mut f = fixture(None);
    let shoulder = f.robot.link_id("r_shoulder_pan_link").unwrap();
    let arm: Vec<Part> = f
        .robot
        .subtree(shoulder)
        .into_iter()
        .map(Part::Robot)
        .collect();
    let moving = f.world.moving_parts(&arm);
    let chain = f
        .robot
        .chain("torso_lift_link", "r_gripper_tool_frame")
        .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut s = f.world.scratch();
    let none = Allowances::none();
    let (mut hits, mut free) = (0, 0);
    for angle in [0.0, 0.75, 1.45] {
        for _ in 0..300 {
            let mut q = f.rest.clone();
            chain.insert(&chain.random_configuration(&mut rng), &mut q);
            let full = f
                .world
                .first_collision(&mut s, &q, &[angle], &none)
                .unwrap();
            let part = f
                .world
                .first_collision_moving(&mut s, &q, &[angle], &none, &moving)
                .unwrap();
            assert_eq!(full.is_some(), part.is_some(), "{full:?} vs {part:?}");
            if full.is_some() {
                hits += 1;
            } else {
                free += 1;
            }
        }
    }
    assert!(hits > 0 && free > 0, "{hits} hits, {free} free");
    // The subset checks only what the right arm touches: with the left arm reaching down into
    // the base it says free (the caller's contract: the still parts were checked before) ...
    let mut q = f.rest.clone();
    for (j, v) in [
        ("torso_lift_joint", 0.0),
        ("l_shoulder_pan_joint", 1.5),
        ("l_shoulder_lift_joint", 1.3963),
        ("l_upper_arm_roll_joint", 0.0),
        ("l_elbow_flex_joint", 0.0),
        ("l_wrist_flex_joint", -0.1),
    ] {
        q[f.robot.variable_index(j).unwrap()] = v;
    }
    let full = f.world.first_collision(&mut s, &q, &[0.0], &none).unwrap();
    assert!(full.is_some());
    let part = f
        .world
        .first_collision_moving(&mut s, &q, &[0.0], &none, &moving)
        .unwrap();
    assert_eq!(part, None);
    // ... and after the allowed pairs change, the old subset is not trusted: the full query runs.
    let head = Part::Robot(f.robot.link_id("head_tilt_link").unwrap());
    f.world.allow(head, Part::Floor, AllowReason::User);
    let stale = f
        .world
        .first_collision_moving(&mut s, &q, &[0.0], &none, &moving)
        .unwrap();
    assert!(stale.is_some());
}

/// The state of the fold planned before the allowed-collision matrix was made sound: both
/// arms' joints at the deepest row of its first step (row 17 of `msp plan --scenario fold
/// --json --paths` on the earlier code, left arm reaching across for `back_top_front_center`
/// while the right arm rests), where the left palm was 31 mm inside the right elbow.
#[test]
fn the_left_palm_inside_the_right_elbow_from_the_old_fold_is_a_collision() {
    let f = fixture(None);
    let mut q = f.rest.clone();
    let joints = [
        ("l_shoulder_pan_joint", 0.23053944957485178),
        ("l_shoulder_lift_joint", 1.1349304468700925),
        ("l_upper_arm_roll_joint", 1.8701309359203198),
        ("l_elbow_flex_joint", -1.542972605672685),
        ("l_forearm_roll_joint", -1.837173334136297),
        ("l_wrist_flex_joint", -0.25008671098452817),
        ("l_wrist_roll_joint", 0.19798233785772404),
        ("r_shoulder_pan_joint", -0.023593),
        ("r_shoulder_lift_joint", 1.10728),
        ("r_upper_arm_roll_joint", -1.5566882),
        ("r_elbow_flex_joint", -2.124408),
        ("r_forearm_roll_joint", -1.4175),
        ("r_wrist_flex_joint", -1.8417),
        ("r_wrist_roll_joint", 0.21436),
    ];
    for (n, v) in joints {
        set(&f, &mut q, n, v);
    }
    let palm = Part::Robot(f.robot.link_id("l_gripper_palm_link").unwrap());
    let elbow = Part::Robot(f.robot.link_id("r_elbow_flex_link").unwrap());
    let c = f.world.contacts(&q, &[0.0], &Allowances::none()).unwrap();
    assert!(
        c.contains(&(palm, elbow)) || c.contains(&(elbow, palm)),
        "expected the left palm in the right elbow, got {:?}",
        names(&f, &c)
    );
    let mut s = f.world.scratch();
    let clearance = f
        .world
        .clearance(&mut s, &q, &[0.0], &Allowances::none(), None, 0.05)
        .unwrap();
    assert!(clearance.touching());
}

/// Sampling cannot prove that a pair never touches, but it can refute a wrong proof: no pair
/// the matrix calls apart (or rigid) touches in any of many random states.
#[test]
fn no_pair_the_matrix_skips_as_apart_touches_in_random_states() {
    use rand::SeedableRng;
    let f = fixture(None);
    let skipped: Vec<(Part, Part)> = f
        .world
        .allowed_pairs()
        .into_iter()
        .filter(|(_, _, r)| *r == AllowReason::Apart)
        .map(|(a, b, _)| (a, b))
        .collect();
    assert!(!skipped.is_empty());
    // A world that checks every non-adjacent pair, to look at the skipped ones.
    let scene = Scene::from_file(asset("scene.toml")).unwrap();
    let all = CollisionWorld::new(
        f.robot.clone(),
        scene.robot.base_pose,
        Some((f.chair.clone(), scene.chair.pose)),
        true,
    )
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..300 {
        let q = f.robot.random_configuration(&mut rng);
        let o = f.chair.random_configuration(&mut rng);
        for (a, b) in all.contacts(&q, &o, &Allowances::none()).unwrap() {
            assert!(
                !skipped.contains(&(a, b)) && !skipped.contains(&(b, a)),
                "{} and {} were proven apart but touch",
                all.part_name(a),
                all.part_name(b)
            );
        }
    }
}
