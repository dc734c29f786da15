//! The simulated world against the project's assets: joints, grippers, the chair's rules,
//! faults and the camera.

use std::path::PathBuf;

use ipc_types::{GripperCommand, GripperSetpoint, JointCommand};
use model::ik::{IkConfig, IkSolver};
use model::scene::Scene;
use rand::SeedableRng;
use sim::{CameraConfig, Fault, FaultTime, Sim, SimConfig, SimEvent, SimSetup};

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

fn setup() -> SimSetup {
    let scene = Scene::from_file(assets().join("scene.toml")).expect("scene loads");
    SimSetup::from_scene(&scene).expect("sim setup")
}

fn quiet() -> SimConfig {
    SimConfig {
        camera: CameraConfig {
            rot_sigma: 0.0,
            trans_sigma: 0.0,
            dropout: 0.0,
            ..CameraConfig::default()
        },
        ..SimConfig::default()
    }
}

fn command(q: &[f64]) -> JointCommand {
    let zeros = vec![0.0; q.len()];
    JointCommand::from_slices(0.0, q, &zeros, &zeros).expect("fits")
}

fn grippers(openings: &[f64]) -> GripperCommand {
    let s: Vec<GripperSetpoint> = openings
        .iter()
        .map(|&opening| GripperSetpoint {
            opening,
            max_effort: 50.0,
        })
        .collect();
    GripperCommand::from_slice(0.0, &s).expect("fits")
}

/// Runs the world for `seconds` with the same commands, re-sent every 10 ms.
fn run(sim: &mut Sim, q: &[f64], open: &[f64], seconds: f64) {
    let steps = (seconds / 0.001).round() as usize;
    for i in 0..steps {
        if i % 10 == 0 {
            sim.apply_joint_command(&command(q)).unwrap();
            sim.apply_gripper_command(&grippers(open)).unwrap();
        }
        sim.step(0.001);
    }
}

/// The robot joint vector with `arm` at `grasp` (chair at `angle`), by IK seeded from `q`.
fn at_grasp(sim: &Sim, q: &[f64], arm: usize, grasp: &str, angle: f64) -> Vec<f64> {
    let s = sim.setup();
    let (k, _) = s.grasps().find(grasp).expect("grasp exists");
    at_pose(sim, q, arm, &s.grasp_pose(k, angle))
}

/// The robot joint vector with `arm`'s tool frame at `target` (robot frame), by IK seeded
/// from `q`.
fn at_pose(sim: &Sim, q: &[f64], arm: usize, target: &nalgebra::Isometry3<f64>) -> Vec<f64> {
    let s = sim.setup();
    let robot = s.robot();
    let a = &s.arms()[arm];
    let base = robot
        .link_pose(q, robot.link_id(a.chain().base()).unwrap())
        .unwrap();
    let solver = IkSolver::new(a.chain().clone(), IkConfig::default());
    let mut seed = vec![0.0; a.chain().dof()];
    a.chain().extract(q, &mut seed);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let sol = solver
        .solve(&(base.inverse() * *target), &seed, &mut rng)
        .expect("grasp reachable");
    let mut out = q.to_vec();
    a.chain().insert(&sol.q, &mut out);
    out
}

#[test]
fn joints_lag_behind_their_commands_inside_their_limits() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let mut q = sim.joints().to_vec();
    let i = sim.setup().arms()[0].joint_variables()[3];
    let lim = sim.setup().robot().variables()[i].limits;
    let start = sim.joints()[i];
    // a command close by: one time constant covers 1 - 1/e of the way
    q[i] = start - 0.02;
    sim.apply_joint_command(&command(&q)).unwrap();
    sim.step(0.01);
    let moved = (sim.joints()[i] - start) / (q[i] - start);
    assert!((moved - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{moved}");
    // one far beyond the limit: the joint goes no faster than the URDF's velocity limit, and
    // stops at the limit
    q[i] = lim.lower - 1.0;
    let mut fastest = 0.0f64;
    for _ in 0..200 {
        sim.apply_joint_command(&command(&q)).unwrap();
        let before = sim.joints()[i];
        sim.step(0.01);
        fastest = fastest.max((sim.joints()[i] - before).abs() / 0.01);
    }
    assert!(fastest <= lim.velocity * (1.0 + 1e-12), "{fastest}");
    assert!(fastest > 0.99 * lim.velocity, "{fastest}");
    assert!((sim.joints()[i] - lim.lower).abs() < 1e-3);
    assert!(sim.joints()[i] >= lim.lower);
    assert!(sim.joint_state().validate().is_ok());
}

#[test]
fn a_gripper_closing_at_a_grasp_attaches_and_two_held_links_move_the_chair() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let rest = sim.joints().to_vec();
    let q = at_grasp(&sim, &rest, 0, "back_top_front_center", 0.0);
    let q = at_grasp(&sim, &q, 1, "seat_front_top_center", 0.0);
    // placed there: a straight joint move from the rest posture would run into the chair
    sim.set_joints(&q).unwrap();
    run(&mut sim, &q, &[0.09, 0.09], 0.3);
    assert!(
        sim.held().all(|h| h.is_none()),
        "open grippers hold nothing"
    );
    run(&mut sim, &q, &[0.0, 0.0], 0.5);
    let held: Vec<_> = sim.held().collect();
    assert!(
        held.iter().all(|h| h.is_some()),
        "{held:?} {:?}",
        sim.events()
    );
    let gs = sim.gripper_state();
    assert!(gs
        .grippers()
        .iter()
        .all(|g| g.is_holding() && g.opening > 0.02));
    assert!(
        sim.chair_angle().abs() < 1e-4,
        "holding still keeps the chair ({})",
        sim.chair_angle()
    );
    // Fold to 0.3 rad along a closed-chain path: the chair follows the hands.
    let mut q = q;
    for k in 1..=30 {
        let angle = 0.01 * k as f64;
        q = at_grasp(&sim, &q, 1, "seat_front_top_center", angle);
        run(&mut sim, &q, &[0.0, 0.0], 0.05);
    }
    run(&mut sim, &q, &[0.0, 0.0], 0.2);
    assert!(
        (sim.chair_angle() - 0.3).abs() < 0.01,
        "{}",
        sim.chair_angle()
    );
    assert!(sim.held().all(|h| h.is_some()));
    // Opening lets go; the chair stays where it is.
    run(&mut sim, &q, &[0.09, 0.0], 0.5);
    assert_eq!(sim.held().collect::<Vec<_>>()[0], None);
    let angle = sim.chair_angle();
    run(&mut sim, &rest, &[0.09, 0.0], 0.5);
    assert_eq!(
        sim.chair_angle(),
        angle,
        "one held link cannot move the chair"
    );
}

/// The grasp file declares its tube grasps half-turn symmetric: a hand turned half a turn
/// about its approach axis at a grasp takes it as well, a hand turned a quarter turn does not
/// (it is outside the attach angle of both forms) and is reported missed.
#[test]
fn a_half_turn_symmetric_grasp_attaches_in_either_form() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let turn = |a: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a),
        )
    };
    let s = setup();
    let (k, g) = s
        .grasps()
        .find("seat_front_top_center")
        .expect("grasp exists");
    assert!(g.half_turn_symmetric, "the project's grasp file says so");
    let pose = s.grasp_pose(k, 0.0);
    for (a, attaches) in [
        (std::f64::consts::PI, true),
        (std::f64::consts::FRAC_PI_2, false),
    ] {
        let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
        let rest = sim.joints().to_vec();
        let q = at_pose(&sim, &rest, 1, &(pose * turn(a)));
        sim.set_joints(&q).unwrap();
        run(&mut sim, &q, &[0.09, 0.09], 0.3);
        run(&mut sim, &q, &[0.09, 0.0], 0.5);
        let held = sim.held().nth(1).unwrap();
        if attaches {
            assert_eq!(held, Some(k), "turned {a} rad: {:?}", sim.events());
        } else {
            assert_eq!(held, None, "turned {a} rad");
            assert!(sim
                .events()
                .iter()
                .any(|e| matches!(e, SimEvent::Missed { arm: 1, .. })));
        }
    }
}

#[test]
fn a_slip_closes_on_nothing() {
    let mut sim = Sim::new(setup(), quiet(), &[Fault::Slip { closing: 1 }], 0.0).unwrap();
    let rest = sim.joints().to_vec();
    let q = at_grasp(&sim, &rest, 0, "back_top_front_center", 0.0);
    sim.set_joints(&q).unwrap();
    run(&mut sim, &q, &[0.09, 0.09], 0.3);
    run(&mut sim, &q, &[0.0, 0.09], 0.6);
    assert_eq!(sim.held().next().unwrap(), None);
    let g = sim.gripper_state().grippers()[0];
    assert!(!g.is_holding() && g.opening < 1e-9, "{g:?}");
    assert!(sim
        .events()
        .iter()
        .any(|e| matches!(e, SimEvent::Slipped { arm: 0, .. })));
    // The second closing is not slipped.
    run(&mut sim, &q, &[0.09, 0.09], 0.6);
    run(&mut sim, &q, &[0.0, 0.09], 0.6);
    assert!(sim.held().next().unwrap().is_some(), "{:?}", sim.events());
}

/// A hand placed where a seat grasp would be on a chair folded 0.15 rad, closing while the
/// chair is open: nothing attaches, and the `Missed` event names the nearest free grasp with its
/// distance and angle (the figures computed here from the grasp poses, not by the sim).
#[test]
fn a_closing_away_from_every_grasp_is_reported_missed_with_the_nearest_grasp() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let rest = sim.joints().to_vec();
    let placed_for = 0.15;
    let q = at_grasp(&sim, &rest, 1, "seat_front_top_center", placed_for);
    let s = sim.setup();
    let (k, _) = s.grasps().find("seat_front_top_center").unwrap();
    let hand = s.grasp_pose(k, placed_for); // the tool frame, to the IK's tolerance
    let (nearest, distance, angle) = (0..s.grasps().len())
        .map(|j| {
            let p = s.grasp_pose(j, 0.0);
            let d = (p.translation.vector - hand.translation.vector).norm();
            (j, d, p.rotation.angle_to(&hand.rotation))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let cfg = SimConfig::default();
    assert!(
        distance > 2.0 * cfg.attach_distance,
        "the set-up must place the hand out of reach: {distance} m"
    );
    sim.set_joints(&q).unwrap();
    run(&mut sim, &q, &[0.09, 0.09], 0.3);
    run(&mut sim, &q, &[0.09, 0.0], 0.6);
    assert!(sim.held().all(|h| h.is_none()));
    let missed: Vec<_> = sim
        .events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Missed {
                arm,
                nearest,
                distance,
                angle,
                ..
            } => Some((arm, nearest, distance, angle)),
            _ => None,
        })
        .collect();
    assert_eq!(missed.len(), 1, "{:?}", sim.events());
    let (arm, n, d, r) = missed[0];
    assert_eq!((arm, n), (1, Some(nearest)));
    assert!((d - distance).abs() < 2e-3, "{d} vs {distance}");
    assert!((r - angle).abs() < 2e-2, "{r} vs {angle}");
    assert!(
        !sim.events()
            .iter()
            .any(|e| matches!(e, SimEvent::Attached { .. })),
        "{:?}",
        sim.events()
    );
}

#[test]
fn a_bump_moves_the_chair_and_a_block_stops_an_arm() {
    let faults = [
        Fault::Bump {
            at: FaultTime::At(0.1),
            delta: 20f64.to_radians(),
        },
        Fault::Block {
            at: FaultTime::At(0.2),
            arm: Some("right".into()),
        },
    ];
    let mut sim = Sim::new(setup(), quiet(), &faults, 0.0).unwrap();
    let rest = sim.joints().to_vec();
    run(&mut sim, &rest, &[0.09, 0.09], 0.15);
    assert!((sim.chair_angle() - 20f64.to_radians()).abs() < 1e-12);
    run(&mut sim, &rest, &[0.09, 0.09], 0.1);
    let mut q = rest.clone();
    let right = sim.setup().arms()[1].joint_variables()[0];
    let left = sim.setup().arms()[0].joint_variables()[0];
    q[right] -= 0.3;
    q[left] += 0.3;
    run(&mut sim, &q, &[0.09, 0.09], 0.3);
    assert_eq!(sim.joints()[right], rest[right], "blocked arm stays");
    assert!(
        (sim.joints()[left] - q[left]).abs() < 1e-3,
        "other arm follows"
    );
}

/// A fault timed from the first motion waits while the commands only repeat the held
/// posture, however long, and fires that long after the first command that moves a joint.
#[test]
fn a_fault_after_the_first_motion_counts_from_that_motion() {
    let faults = [Fault::Bump {
        at: FaultTime::AfterMotion(0.1),
        delta: 20f64.to_radians(),
    }];
    let mut sim = Sim::new(setup(), quiet(), &faults, 0.0).unwrap();
    let rest = sim.joints().to_vec();
    run(&mut sim, &rest, &[0.09, 0.09], 0.5);
    assert_eq!(sim.first_motion(), None);
    assert_eq!(sim.chair_angle(), 0.0, "no motion, no knock");
    let mut q = rest.clone();
    q[sim.setup().arms()[0].joint_variables()[0]] += 0.1;
    let moved_at = sim.time();
    run(&mut sim, &q, &[0.09, 0.09], 0.09);
    assert_eq!(sim.first_motion(), Some(moved_at));
    assert_eq!(sim.chair_angle(), 0.0, "0.09 s after the motion");
    run(&mut sim, &q, &[0.09, 0.09], 0.02);
    assert!((sim.chair_angle() - 20f64.to_radians()).abs() < 1e-12);
    let bumped: Vec<f64> = sim
        .events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Bumped { time, .. } => Some(time),
            _ => None,
        })
        .collect();
    assert_eq!(bumped.len(), 1);
    assert!((bumped[0] - (moved_at + 0.1)).abs() < 1.5e-3, "{bumped:?}");
}

#[test]
fn without_commands_the_robot_holds_after_the_timeout() {
    let slow = SimConfig {
        joint_time_constant: 0.5,
        ..quiet()
    };
    let mut sim = Sim::new(setup(), slow, &[], 0.0).unwrap();
    let mut q = sim.joints().to_vec();
    let i = sim.setup().arms()[0].joint_variables()[0];
    q[i] += 0.5;
    sim.apply_joint_command(&command(&q)).unwrap();
    for _ in 0..150 {
        sim.step(0.001);
    }
    let held = sim.joints()[i];
    assert!(sim
        .events()
        .iter()
        .any(|e| matches!(e, SimEvent::CommandTimeout { .. })));
    for _ in 0..500 {
        sim.step(0.001);
    }
    assert_eq!(sim.joints()[i], held, "holds where it was at the timeout");
    assert!(held < q[i] - 1e-3, "it had not reached the command");
}

/// The measured velocity of every joint, the gripper joints included, is its change of
/// position over the step, while the grippers close and open and after the command timeout
/// (where every velocity is zero: the process test of a killed executor reads it).
#[test]
fn reported_velocities_are_the_position_changes_gripper_joints_included() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let mut q = sim.joints().to_vec();
    let i = sim.setup().arms()[0].joint_variables()[0];
    q[i] += 0.3;
    let gripper_vars: Vec<usize> = sim
        .setup()
        .arms()
        .iter()
        .map(|a| a.gripper_variable())
        .collect();
    let mut gripper_moved = false;
    for step in 0..1200 {
        if step < 400 && step % 10 == 0 {
            sim.apply_joint_command(&command(&q)).unwrap();
            let open = if step < 200 { 0.0 } else { 0.08 };
            sim.apply_gripper_command(&grippers(&[open, open])).unwrap();
        }
        let before = sim.joints().to_vec();
        sim.step(0.001);
        let js = sim.joint_state();
        for (j, ((p, p0), v)) in js
            .positions()
            .iter()
            .zip(&before)
            .zip(js.velocities())
            .enumerate()
        {
            let expected = (p - p0) / 0.001;
            assert!(
                (v - expected).abs() < 1e-6,
                "joint {j} at step {step}: velocity {v}, position change gives {expected}"
            );
            if gripper_vars.contains(&j) && expected.abs() > 1e-3 {
                gripper_moved = true;
            }
        }
        if step > 600 {
            assert!(
                js.velocities().iter().all(|v| *v == 0.0),
                "after the timeout every joint holds still (step {step})"
            );
        }
    }
    assert!(gripper_moved, "the gripper joints moved during the test");
}

#[test]
fn the_camera_reports_the_tags_at_its_rate_from_the_chair_model() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let mut frames = 0;
    let mut seen = 0;
    for _ in 0..1000 {
        sim.step(0.001);
        if let Some(f) = sim.camera_frame() {
            frames += 1;
            seen = seen.max(f.detections().len());
            assert!(f.validate().is_ok());
        }
    }
    assert!(
        (29..=31).contains(&frames),
        "{frames} frames in 1 s at 30 Hz"
    );
    assert!(seen >= 3, "the unfolded chair shows several tags ({seen})");
}

#[test]
fn bad_commands_are_errors() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let mut q = sim.joints().to_vec();
    q[4] = f64::NAN;
    let e = sim
        .apply_joint_command(&command(&q))
        .unwrap_err()
        .to_string();
    assert!(e.contains("entry 4 is not finite"), "{e}");
    let long = vec![0.0; 25];
    let e = sim
        .apply_joint_command(&command(&long))
        .unwrap_err()
        .to_string();
    assert!(e.contains("25 entries"), "{e}");
    let bad_arm = [Fault::Block {
        at: FaultTime::At(1.0),
        arm: Some("third".into()),
    }];
    let e = Sim::new(setup(), quiet(), &bad_arm, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("third"), "{e}");
    let e = Sim::new(setup(), quiet(), &[], 9.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the joint's range"), "{e}");
}

/// A stall is due once its simulated time has come, once only, and is recorded; the world
/// itself does not change (the process loop stops for it).
#[test]
fn a_stall_is_due_once_at_its_time() {
    let faults = [
        Fault::Stall {
            at: FaultTime::At(0.05),
            duration_ms: 30.0,
        },
        Fault::Stall {
            at: FaultTime::At(0.1),
            duration_ms: 12.5,
        },
    ];
    let mut sim = Sim::new(setup(), quiet(), &faults, 0.0).unwrap();
    let mut due = Vec::new();
    for _ in 0..200 {
        if let Some(d) = sim.take_stall() {
            due.push((sim.time(), d));
        }
        sim.step(0.001);
    }
    assert_eq!(due.len(), 2, "{due:?}");
    assert!(
        (due[0].0 - 0.05).abs() < 1.5e-3 && (due[0].1 - 0.03).abs() < 1e-12,
        "{due:?}"
    );
    assert!(
        (due[1].0 - 0.1).abs() < 1.5e-3 && (due[1].1 - 0.0125).abs() < 1e-12,
        "{due:?}"
    );
    let stalls: Vec<_> = sim
        .events()
        .iter()
        .filter(|e| matches!(e, SimEvent::Stalled { .. }))
        .collect();
    assert_eq!(stalls.len(), 2);
}

/// A chair knocked onto an arm stops where the arm meets it, as a real chair would, instead
/// of turning through it: with the right hand where the seat's front will be at 0.5 rad (its
/// bottom grasp, fingers open), a knock from 0 to 0.9 rad stops short of 0.5 rad (the right
/// wrist is in the seat's way, at about 0.045 rad), the event names a right-arm link, and a
/// second knock from there stops at once. With the arm at rest, the same knock turns the
/// chair all the way.
#[test]
fn a_knocked_chair_stops_where_an_arm_is_in_its_way() {
    let knock = |at: f64| Fault::Bump {
        at: FaultTime::At(at),
        delta: 0.9,
    };
    // from, to, knocked to, stopped by
    type Knock = (f64, f64, f64, Option<(model::LinkId, model::LinkId)>);
    let bumps = |sim: &Sim| -> Vec<Knock> {
        sim.events()
            .iter()
            .filter_map(|e| match *e {
                SimEvent::Bumped {
                    from,
                    to,
                    knocked_to,
                    stopped_by,
                    ..
                } => Some((from, to, knocked_to, stopped_by)),
                _ => None,
            })
            .collect()
    };
    let mut sim = Sim::new(setup(), quiet(), &[knock(0.01), knock(0.03)], 0.0).unwrap();
    let rest = sim.joints().to_vec();
    let q = at_grasp(&sim, &rest, 1, "seat_front_bottom_center", 0.5);
    sim.set_joints(&q).unwrap();
    run(&mut sim, &q, &[0.09, 0.09], 0.05);
    let b = bumps(&sim);
    assert_eq!(b.len(), 2, "{b:?}");
    let (from, to, knocked_to, by) = b[0];
    assert_eq!((from, knocked_to), (0.0, 0.9));
    assert!(to > 0.0 && to < 0.5, "stopped at {to} rad");
    let (robot_link, _chair_link) = by.expect("a link stopped it");
    let name = &sim.setup().robot().links()[robot_link.0].name;
    assert!(name.starts_with("r_"), "stopped by {name}");
    let (from2, to2, _, by2) = b[1];
    assert_eq!(from2, to);
    assert!(to2 - from2 < 1e-3 && by2.is_some(), "{b:?}");
    assert_eq!(sim.chair_angle(), to2);

    let mut free = Sim::new(setup(), quiet(), &[knock(0.01)], 0.0).unwrap();
    run(&mut free, &rest, &[0.09, 0.09], 0.02);
    assert_eq!(bumps(&free), vec![(0.0, 0.9, 0.9, None)]);
}

/// The largest gap between the commanded and the measured joints.
fn lag(sim: &Sim, q: &[f64]) -> f64 {
    q.iter()
        .zip(sim.joints())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Raises `arm`'s joint `joint` (its index in the arm's chain) by `by` (rad) in 30 steps of
/// 30 ms, the grippers commanded to `openings`; the last command.
fn raise(sim: &mut Sim, arm: usize, joint: usize, by: f64, openings: &[f64]) -> Vec<f64> {
    let i = sim.setup().arms()[arm].joint_variables()[joint];
    let mut q = sim.joints().to_vec();
    let start = q[i];
    for k in 1..=30 {
        q[i] = start + by * k as f64 / 30.0;
        run(sim, &q, openings, 0.03);
    }
    q
}

/// The names of the robot link and the chair link of a pair.
fn names(sim: &Sim, (r, c): (model::LinkId, model::LinkId)) -> (String, String) {
    let s = sim.setup();
    (
        s.robot().links()[r.0].name.clone(),
        s.chair().links()[c.0].name.clone(),
    )
}

/// An arm moving into a chair nobody holds pushes its seat ahead of it instead of passing
/// through: with the chair at 0.6 rad, the left shoulder lifts the arm 1.5 rad (to its limit)
/// and the left elbow meets the seat from below and turns it up, in one push, and the arm is
/// not held back. Lowering the arm again leaves the chair where it was pushed: an arm pushes,
/// it does not pull.
#[test]
fn an_arm_moving_into_a_chair_nobody_holds_pushes_its_seat_ahead_of_it() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.6).unwrap();
    let rest = sim.joints().to_vec();
    let q = raise(&mut sim, 0, 1, -1.5, &[0.09, 0.09]);
    run(&mut sim, &q, &[0.09, 0.09], 0.1);
    let angle = sim.chair_angle();
    assert!(angle > 0.65, "pushed to {angle} rad");
    assert!(lag(&sim, &q) < 1e-4, "the arm went where it was sent");
    let pushes: Vec<_> = sim
        .events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Pushed {
                time,
                until,
                from,
                to,
                by,
            } => Some((time, until, from, to, by)),
            _ => None,
        })
        .collect();
    assert_eq!(sim.events().len(), 1, "{:?}", sim.events());
    let (time, until, from, to, by) = pushes[0];
    assert!(until > time, "one push over many steps");
    assert_eq!((from, to), (0.6, angle));
    assert_eq!(
        names(&sim, by),
        ("l_elbow_flex_link".to_string(), "chair_seat".to_string())
    );
    run(&mut sim, &rest, &[0.09, 0.09], 0.5);
    assert_eq!(sim.chair_angle(), angle, "{:?}", sim.events());
}

/// An arm that pushes the seat against its joint limit stops there, as an arm stalls against
/// an obstacle that cannot give way: with the chair unfolded (its lower limit), the right
/// elbow bends 1.5 rad and the wrist comes down on the seat; the arm stays well short of its
/// command, the chair does not move, and one jam names the two links. Sent back, the arm
/// follows again.
#[test]
fn an_arm_pushing_the_seat_against_its_limit_is_stopped_there() {
    let mut sim = Sim::new(setup(), quiet(), &[], 0.0).unwrap();
    let rest = sim.joints().to_vec();
    let q = raise(&mut sim, 1, 3, 1.5, &[0.09, 0.09]);
    assert!(
        lag(&sim, &q) > 0.1,
        "the arm was stopped: {}",
        lag(&sim, &q)
    );
    assert_eq!(sim.chair_angle(), 0.0);
    let jams: Vec<_> = sim
        .events()
        .iter()
        .filter_map(|e| match *e {
            SimEvent::Jammed { time, until, by } => Some((time, until, by)),
            _ => None,
        })
        .collect();
    assert_eq!(sim.events().len(), 1, "{:?}", sim.events());
    let (time, until, by) = jams[0];
    assert!(until > time, "one jam over many steps");
    assert_eq!(
        names(&sim, by),
        ("r_wrist_flex_link".to_string(), "chair_seat".to_string())
    );
    // back at no more than the wrist's velocity limit
    run(&mut sim, &rest, &[0.09, 0.09], 1.0);
    assert!(lag(&sim, &rest) < 1e-4, "{}", lag(&sim, &rest));
}

/// A hand near a free grasp brushes that grasp's link without pushing it, as the planner lets
/// it touch there while approaching or leaving: the right hand, open around the seat's front
/// tube at 0.3 rad, follows that grasp's poses up to 0.38 rad (its tool frame stays within the
/// hand contact zone of the grasp); its fingers meet the tube and the chair stays where it
/// is. The same motion with the zone shrunk to nothing pushes the seat.
#[test]
fn a_hand_at_a_free_grasp_brushes_its_link_without_pushing_it() {
    let grasp = "seat_front_bottom_center";
    for (zone, pushed) in [
        (SimConfig::default().hand_contact_zone, false),
        (1e-6, true),
    ] {
        let config = SimConfig {
            hand_contact_zone: zone,
            ..quiet()
        };
        let mut sim = Sim::new(setup(), config, &[], 0.3).unwrap();
        let rest = sim.joints().to_vec();
        let mut q = at_grasp(&sim, &rest, 1, grasp, 0.3);
        sim.set_joints(&q).unwrap();
        for k in 1..=8 {
            q = at_grasp(&sim, &q, 1, grasp, 0.3 + 0.01 * k as f64);
            run(&mut sim, &q, &[0.09, 0.09], 0.05);
        }
        let moved = sim.chair_angle() != 0.3;
        assert_eq!(moved, pushed, "zone {zone} m: {:?}", sim.events());
        let by = sim.events().iter().find_map(|e| match *e {
            SimEvent::Pushed { by, .. } => Some(names(&sim, by)),
            _ => None,
        });
        if pushed {
            let (robot_link, chair_link) = by.expect("a push");
            assert!(robot_link.starts_with("r_gripper"), "{robot_link}");
            assert_eq!(chair_link, "chair_seat");
        } else {
            assert!(sim.events().is_empty(), "{:?}", sim.events());
        }
    }
}

/// A simulator with the chair at `angle` and the left hand holding `grasp` (placed at it by
/// IK, its gripper closed, the grasp attached): the simulator, the joints and the grasp's
/// index.
fn holding_left(grasp: &str, angle: f64) -> (Sim, Vec<f64>, usize) {
    let mut sim = Sim::new(setup(), quiet(), &[], angle).unwrap();
    let rest = sim.joints().to_vec();
    let q = at_grasp(&sim, &rest, 0, grasp, angle);
    sim.set_joints(&q).unwrap();
    run(&mut sim, &q, &[0.09, 0.09], 0.3);
    run(&mut sim, &q, &[0.0, 0.09], 0.5);
    let (k, _) = sim.setup().grasps().find(grasp).unwrap();
    assert_eq!(
        sim.held().next().unwrap(),
        Some(k),
        "{grasp}: {:?}",
        sim.events()
    );
    (sim, q, k)
}

/// What a hand holds decides whether the other arm can push the seat: with the chair at 0.6 rad
/// and the left hand holding the back (its top bar), the right elbow, lifted into the seat,
/// turns it up (the back stands on the ground, the seat is free); with the left hand holding
/// the seat (its left side bar), the same motion jams, the chair stays, and the left hand
/// keeps its grasp either way; the jammed arm stays stopped while its command runs on.
#[test]
fn a_hand_on_the_back_leaves_the_seat_free_and_a_hand_on_the_seat_holds_it() {
    for (grasp, pushed) in [
        ("back_top_front_center", true),
        ("seat_side_top_left", false),
    ] {
        let (mut sim, _, k) = holding_left(grasp, 0.6);
        let before = sim.events().len();
        let cmd = raise(&mut sim, 1, 1, -1.5, &[0.0, 0.09]);
        run(&mut sim, &cmd, &[0.0, 0.09], 0.1);
        let events = &sim.events()[before..];
        assert_eq!(events.len(), 1, "{grasp}: {events:?}");
        let by = match events[0] {
            SimEvent::Pushed { by, .. } if pushed => by,
            // stalled to the end: the arm does not jump through the seat however far its
            // command runs ahead
            SimEvent::Jammed { by, until, .. } if !pushed && until > sim.time() - 0.002 => by,
            ref e => panic!("{grasp}: {e:?}"),
        };
        assert_eq!(
            names(&sim, by),
            ("r_elbow_flex_link".to_string(), "chair_seat".to_string())
        );
        if pushed {
            assert!(sim.chair_angle() > 0.65, "{}", sim.chair_angle());
            assert!(lag(&sim, &cmd) < 1e-4);
        } else {
            assert_eq!(sim.chair_angle(), 0.6);
            assert!(lag(&sim, &cmd) > 0.05, "{}", lag(&sim, &cmd));
        }
        assert_eq!(
            sim.held().next().unwrap(),
            Some(k),
            "{grasp}: the grasp held"
        );
    }
}

/// A holding hand may touch the link it holds: the left hand on the seat's side bar (the
/// chair at 0.6 rad, the seat held still), pressed 10 mm further along its approach, brings
/// another of its links (its right finger) onto the tube it holds; the arm goes where it is
/// sent, nothing is pushed or jammed, and the grasp holds.
#[test]
fn a_holding_hand_pressed_onto_its_tube_is_not_stopped_by_it() {
    let grasp = "seat_side_top_left";
    let (mut sim, q, k) = holding_left(grasp, 0.6);
    let target = sim.setup().grasp_pose(k, 0.6) * nalgebra::Translation3::new(0.01, 0.0, 0.0);
    let pressed = at_pose(&sim, &q, 0, &target);
    let before = sim.events().len();
    for i in 1..=20 {
        let c: Vec<f64> = q
            .iter()
            .zip(&pressed)
            .map(|(a, b)| a + (b - a) * i as f64 / 20.0)
            .collect();
        run(&mut sim, &c, &[0.0, 0.09], 0.02);
    }
    run(&mut sim, &pressed, &[0.0, 0.09], 0.1);
    assert!(
        sim.events()[before..].is_empty(),
        "{:?}",
        &sim.events()[before..]
    );
    let arm = sim.setup().arms()[0].joint_variables().to_vec();
    let behind = arm
        .iter()
        .map(|&i| (sim.joints()[i] - pressed[i]).abs())
        .fold(0.0, f64::max);
    assert!(behind < 1e-4, "the arm is {behind} rad behind");
    assert_eq!(sim.held().next().unwrap(), Some(k), "the grasp held");
    assert_eq!(sim.chair_angle(), 0.6);
}
