//! Kinematics of the model crate against independent computations: the reference PR2 loads,
//! the Jacobian matches finite differences, IK round-trips, mimic joints follow their leader.

use model::ik::{IkConfig, IkError, IkSolver};
use model::{JointKind, RobotModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn reference() -> RobotModel {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/reference/pr2_description.urdf"
    );
    RobotModel::from_urdf_file(path).expect("the reference PR2 description loads")
}

fn random_chain_q(chain: &model::Chain, rng: &mut ChaCha8Rng) -> Vec<f64> {
    chain.random_configuration(rng)
}

#[test]
fn reference_pr2_loads_with_gazebo_and_transmissions() {
    let m = reference();
    assert_eq!(m.links().len(), 88);
    assert_eq!(m.joints().len(), 87);
    let tool = m.link_id("r_gripper_tool_frame").unwrap();
    let q = m.zero_configuration();
    let pose = m.link_pose(&q, tool).unwrap();
    // PR2_KINEMATICS.md: at zero, r_gripper_tool_frame is at (0.951, -0.188, 0.790675).
    let t = pose.translation.vector;
    assert!(
        (t - Vector3::new(0.951, -0.188, 0.790675)).norm() < 1e-9,
        "{t}"
    );
    let torso = m.joint_by_name("torso_lift_joint").unwrap();
    assert_eq!(torso.kind, JointKind::Prismatic);
    let l = torso.limits.unwrap();
    assert_eq!((l.lower, l.upper, l.velocity), (0.0, 0.33, 0.013));
}

#[test]
fn chain_fk_equals_tree_fk() {
    let m = reference();
    let chain = m.chain("base_footprint", "l_gripper_tool_frame").unwrap();
    assert_eq!(chain.dof(), 8);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let tool = m.link_id("l_gripper_tool_frame").unwrap();
    for _ in 0..100 {
        let qc = random_chain_q(&chain, &mut rng);
        let mut q = m.zero_configuration();
        chain.insert(&qc, &mut q);
        let a = chain.fk(&qc);
        let b = m.link_poses(&q)[tool.0];
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = reference();
    let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let h = 1e-7;
    for _ in 0..50 {
        let q = random_chain_q(&chain, &mut rng);
        let j = chain.jacobian(&q);
        let p0 = chain.fk(&q);
        for i in 0..chain.dof() {
            let mut qp = q.clone();
            qp[i] += h;
            let p1 = chain.fk(&qp);
            let dv = (p1.translation.vector - p0.translation.vector) / h;
            let dw = (p1.rotation * p0.rotation.inverse()).scaled_axis() / h;
            let fd = Vector6::new(dv.x, dv.y, dv.z, dw.x, dw.y, dw.z);
            let col = j.column(i);
            assert!((col - fd).norm() < 1e-5, "column {i}: {col} vs {fd}");
        }
    }
}

#[test]
fn ik_round_trips_for_both_arms() {
    let m = reference();
    for tip in ["r_gripper_tool_frame", "l_gripper_tool_frame"] {
        let chain = m.chain("torso_lift_link", tip).unwrap();
        let solver = IkSolver::new(chain.clone(), IkConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut ok = 0;
        for _ in 0..200 {
            let q = random_chain_q(&chain, &mut rng);
            let target = chain.fk(&q);
            let seed = random_chain_q(&chain, &mut rng);
            if let Ok(sol) = solver.solve(&target, &seed, &mut rng) {
                let reached = chain.fk(&sol.q);
                let (ep, er) = model::ik::pose_error(&target, &reached);
                assert!(ep.norm() <= 1e-5 && er.norm() <= 1e-4);
                chain.check(&sol.q).expect("solution within limits");
                ok += 1;
            }
        }
        assert!(ok >= 198, "{tip}: {ok}/200 solved");
    }
}

#[test]
fn ik_from_the_answer_returns_it() {
    let m = reference();
    let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
    let solver = IkSolver::new(chain.clone(), IkConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let q = random_chain_q(&chain, &mut rng);
    let sol = solver.solve(&chain.fk(&q), &q, &mut rng).unwrap();
    assert_eq!(sol.restarts, 0);
    assert!(solver.distance(&sol.q, &q) < 1e-9);
}

#[test]
fn ik_rejects_unreachable_and_bad_input() {
    let m = reference();
    let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
    let cfg = IkConfig {
        max_restarts: 5,
        ..IkConfig::default()
    };
    let solver = IkSolver::new(chain.clone(), cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let far = Isometry3::from_parts(Translation3::new(3.0, 0.0, 0.0), UnitQuaternion::identity());
    let seed = vec![0.0; chain.dof()];
    assert!(matches!(
        solver.solve(&far, &seed, &mut rng),
        Err(IkError::OutOfReach { .. })
    ));
    // Within the reach bound but not within the joint limits (the tool frame at the shoulder
    // would need the elbow folded further than it goes): the restarts run out.
    let shoulder = Isometry3::from_parts(
        Translation3::new(0.1, -0.188, 0.0),
        UnitQuaternion::identity(),
    );
    assert!(matches!(
        solver.solve(&shoulder, &seed, &mut rng),
        Err(IkError::NoSolution { .. })
    ));
    let nan = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    assert_eq!(
        solver.solve(&nan, &seed, &mut rng),
        Err(IkError::NonFiniteTarget)
    );
    assert_eq!(
        solver.solve(&far, &seed[..3], &mut rng),
        Err(IkError::SeedLength {
            expected: 7,
            got: 3
        })
    );
    let mut bad = seed.clone();
    bad[2] = f64::INFINITY;
    assert_eq!(
        solver.solve(&far, &bad, &mut rng),
        Err(IkError::NonFiniteSeed { index: 2 })
    );
}

#[test]
fn mimic_joints_follow_their_leader() {
    let m = reference();
    let leader = m.variable_index("r_gripper_l_finger_joint").unwrap();
    let follower = m.joint_by_name("r_gripper_r_finger_joint").unwrap();
    assert!(follower.variable.is_none());
    assert!(m.variable_index("r_gripper_r_finger_joint").is_err());
    let mut q = m.zero_configuration();
    for v in [0.0, 0.2, 0.548] {
        q[leader] = v;
        assert!((m.joint_value(follower, &q) - v).abs() < 1e-15);
        // The two fingers open symmetrically about the palm's x axis.
        let poses = m.link_poses(&q);
        let palm = poses[m.link_id("r_gripper_palm_link").unwrap().0];
        let lt = palm.inverse() * poses[m.link_id("r_gripper_l_finger_tip_link").unwrap().0];
        let rt = palm.inverse() * poses[m.link_id("r_gripper_r_finger_tip_link").unwrap().0];
        let (a, b) = (lt.translation.vector, rt.translation.vector);
        assert!(
            (a.x - b.x).abs() < 1e-12 && (a.y + b.y).abs() < 1e-12,
            "{a} {b}"
        );
    }
}

#[test]
fn ik_keeps_the_solution_nearest_the_seed_and_wraps_continuous_joints() {
    let m = reference();
    let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
    let first = IkSolver::new(
        chain.clone(),
        IkConfig {
            extra_solutions: 0,
            ..IkConfig::default()
        },
    );
    let nearest = IkSolver::new(
        chain.clone(),
        IkConfig {
            extra_solutions: 3,
            ..IkConfig::default()
        },
    );
    let mut cases = ChaCha8Rng::seed_from_u64(9);
    let (mut restarted, mut nearer) = (0, 0);
    for k in 0..200 {
        let target = chain.fk(&random_chain_q(&chain, &mut cases));
        let seed = random_chain_q(&chain, &mut cases);
        // The same random stream for both: the attempts agree up to the first solution, after
        // which `nearest` looks for three more and keeps the closest.
        let a = first.solve(&target, &seed, &mut ChaCha8Rng::seed_from_u64(k));
        let b = nearest.solve(&target, &seed, &mut ChaCha8Rng::seed_from_u64(k));
        let (Ok(a), Ok(b)) = (a, b) else { continue };
        let (da, db) = (first.distance(&a.q, &seed), nearest.distance(&b.q, &seed));
        assert!(db <= da + 1e-12, "case {k}: {db} > {da}");
        if a.restarts > 0 {
            restarted += 1;
            nearer += (db < da - 1e-6) as usize;
        }
        for (i, &c) in chain.continuous().iter().enumerate() {
            if c {
                assert!((b.q[i] - seed[i]).abs() <= std::f64::consts::PI + 1e-9);
            }
        }
    }
    assert!(
        restarted > 0 && nearer > 0,
        "{restarted} restarted, {nearer} nearer"
    );
}

#[test]
fn rigid_bodies_and_the_joints_between_them() {
    let chair = RobotModel::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/folding_chair.urdf"
    ))
    .unwrap();
    let id = |n: &str| chair.link_id(n).unwrap();
    let mut pairs = chair.moving_link_pairs();
    pairs.sort();
    let mut want = vec![
        (id("chair_back"), id("chair_seat")),
        (id("chair_back"), id("chair_legs")),
    ];
    for p in want.iter_mut() {
        *p = (p.0.min(p.1), p.0.max(p.1));
    }
    want.sort();
    assert_eq!(pairs, want);
    // On the PR2, the tool frame hangs from the palm by fixed joints down to the wrist roll link.
    let m = reference();
    assert_eq!(
        m.rigid_root(m.link_id("r_gripper_tool_frame").unwrap()),
        m.link_id("r_wrist_roll_link").unwrap()
    );
}

/// With a limit margin every solution keeps it, also for targets whose own configuration
/// (the one they were made from) has a joint on a limit: the solver finds another posture
/// inside, and without the margin the same targets give solutions on the limit.
#[test]
fn ik_keeps_its_limit_margin() {
    let m = reference();
    let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
    let margin = 0.02;
    let solver = IkSolver::new(
        chain.clone(),
        IkConfig {
            limit_margin: margin,
            ..IkConfig::default()
        },
    );
    let plain = IkSolver::new(chain.clone(), IkConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut solved, mut plain_on_limit) = (0, 0);
    for k in 0..100 {
        let mut q = random_chain_q(&chain, &mut rng);
        // put one limited joint on a limit
        let limited: Vec<usize> = (0..chain.dof())
            .filter(|&i| !chain.continuous()[i])
            .collect();
        let i = limited[k % limited.len()];
        let l = chain.limits()[i];
        q[i] = if k % 2 == 0 { l.lower } else { l.upper };
        let target = chain.fk(&q);
        if let Ok(sol) = solver.solve(&target, &q, &mut rng) {
            solved += 1;
            for &j in &limited {
                let l = chain.limits()[j];
                assert!(
                    sol.q[j] >= l.lower + margin - 1e-12 && sol.q[j] <= l.upper - margin + 1e-12,
                    "joint {j} at {} within {margin} of [{}, {}]",
                    sol.q[j],
                    l.lower,
                    l.upper
                );
            }
        }
        let p = plain.solve(&target, &q, &mut rng).unwrap();
        let on = limited.iter().any(|&j| {
            let l = chain.limits()[j];
            p.q[j] - l.lower < margin || l.upper - p.q[j] < margin
        });
        plain_on_limit += usize::from(on);
    }
    assert!(solved >= 80, "{solved}/100 solved with the margin");
    assert!(
        plain_on_limit >= 50,
        "{plain_on_limit}/100 plain solutions near a limit"
    );
}
