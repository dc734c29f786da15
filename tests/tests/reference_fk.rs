//! The project's PR2 (primitive collision shapes, trimmed sensors) must have exactly the
//! kinematics of the public PR2 description: the gripper tool frames agree at random joint
//! vectors to 1e-6 m and 1e-6 rad.

use model::RobotModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tests::asset;

#[test]
fn tool_frames_match_the_reference_description() {
    let ours = RobotModel::from_urdf_file(asset("pr2.urdf")).expect("assets/pr2.urdf loads");
    let reference = RobotModel::from_urdf_file(asset("reference/pr2_description.urdf"))
        .expect("the reference PR2 description loads");
    let mut rng = ChaCha8Rng::seed_from_u64(200);
    let names: Vec<String> = ours
        .variable_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut arm_joints = 0;
    for _ in 0..200 {
        let mut q_ours = ours.zero_configuration();
        let mut q_ref = reference.zero_configuration();
        for (i, name) in names.iter().enumerate() {
            let v = &ours.variables()[i];
            let value = if v.continuous {
                rng.random_range(-3.2..3.2)
            } else {
                rng.random_range(v.limits.lower..=v.limits.upper)
            };
            q_ours[i] = value;
            let j = reference
                .variable_index(name)
                .unwrap_or_else(|e| panic!("reference lacks variable {name}: {e}"));
            let rl = reference.variables()[j].limits;
            assert_eq!(
                (v.limits.lower, v.limits.upper, v.limits.velocity),
                (rl.lower, rl.upper, rl.velocity),
                "limits of {name}"
            );
            q_ref[j] = value;
        }
        let po = ours.link_poses(&q_ours);
        let pr = reference.link_poses(&q_ref);
        for tip in [
            "r_gripper_tool_frame",
            "l_gripper_tool_frame",
            "head_tilt_link",
        ] {
            let a = po[ours.link_id(tip).unwrap().0];
            let b = pr[reference.link_id(tip).unwrap().0];
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            assert!(dp < 1e-6 && dr < 1e-6, "{tip}: {dp:e} m, {dr:e} rad");
        }
        arm_joints = names.len();
    }
    assert!(arm_joints >= 15, "torso and both 7-DOF arms are variables");
}
