//! Checks of the real asset files in `assets/`: both URDFs parse, the project's PR2 has exactly
//! the reference kinematics (joint by joint, and tool-frame FK to 1e-6) with primitive-only
//! geometry, the chair has the documented joints, and the grasp set and scene load and only name
//! links that exist.

use std::collections::{BTreeMap, HashMap};
use std::f64::consts::PI;

use model::grasps::GraspSet;
use model::scene::Scene;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

fn asset(name: &str) -> String {
    format!("{}/../assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn read(name: &str) -> urdf_rs::Robot {
    match urdf_rs::read_file(asset(name)) {
        Ok(r) => r,
        Err(e) => panic!("{name} does not parse: {e}"),
    }
}

fn link_names(robot: &urdf_rs::Robot) -> Vec<&str> {
    robot.links.iter().map(|l| l.name.as_str()).collect()
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// Minimal FK for the tests: the pose of `link` in the root frame for joint values `q`
/// (missing joints at 0, mimic joints follow their leader).
fn fk(robot: &urdf_rs::Robot, q: &HashMap<&str, f64>, link: &str) -> Isometry3<f64> {
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let mut t = Isometry3::identity();
    let mut cur = link;
    while let Some(j) = by_child.get(cur) {
        let value = match &j.mimic {
            Some(m) => {
                q.get(m.joint.as_str()).copied().unwrap_or(0.0) * m.multiplier.unwrap_or(1.0)
                    + m.offset.unwrap_or(0.0)
            }
            None => q.get(j.name.as_str()).copied().unwrap_or(0.0),
        };
        let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        let motion = match j.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), value),
            ),
            urdf_rs::JointType::Prismatic => {
                Isometry3::from_parts(Translation3::from(axis * value), UnitQuaternion::identity())
            }
            _ => Isometry3::identity(),
        };
        t = pose(&j.origin) * motion * t;
        cur = j.parent.link.as_str();
    }
    t
}

/// Deterministic pseudo-random numbers in [0, 1) (no extra dependency needed).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn pr2_joints_equal_the_reference() {
    let mine = read("pr2.urdf");
    let reference = read("reference/pr2_description.urdf");
    let ref_joints: HashMap<&str, &urdf_rs::Joint> = reference
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j))
        .collect();
    assert!(mine.joints.len() >= 34, "{} joints", mine.joints.len());
    for j in &mine.joints {
        let r = ref_joints
            .get(j.name.as_str())
            .unwrap_or_else(|| panic!("joint {} is not in the reference", j.name));
        assert_eq!(j.joint_type, r.joint_type, "{}", j.name);
        assert_eq!(j.parent.link, r.parent.link, "{}", j.name);
        assert_eq!(j.child.link, r.child.link, "{}", j.name);
        assert_eq!(j.origin.xyz.0, r.origin.xyz.0, "{} origin xyz", j.name);
        assert_eq!(j.origin.rpy.0, r.origin.rpy.0, "{} origin rpy", j.name);
        assert_eq!(j.axis.xyz.0, r.axis.xyz.0, "{} axis", j.name);
        assert_eq!(j.limit.lower, r.limit.lower, "{} lower", j.name);
        assert_eq!(j.limit.upper, r.limit.upper, "{} upper", j.name);
        assert_eq!(j.limit.velocity, r.limit.velocity, "{} velocity", j.name);
        assert_eq!(j.limit.effort, r.limit.effort, "{} effort", j.name);
        let mimic = |j: &urdf_rs::Joint| {
            j.mimic
                .as_ref()
                .map(|m| (m.joint.clone(), m.multiplier, m.offset))
        };
        assert_eq!(mimic(j), mimic(r), "{} mimic", j.name);
    }
    let names = link_names(&mine);
    for side in ["r", "l"] {
        for l in [
            "shoulder_pan_link",
            "shoulder_lift_link",
            "upper_arm_roll_link",
            "upper_arm_link",
            "elbow_flex_link",
            "forearm_roll_link",
            "forearm_link",
            "wrist_flex_link",
            "wrist_roll_link",
            "gripper_palm_link",
            "gripper_tool_frame",
            "gripper_l_finger_link",
            "gripper_r_finger_link",
            "gripper_l_finger_tip_link",
            "gripper_r_finger_tip_link",
        ] {
            let name = format!("{side}_{l}");
            assert!(names.contains(&name.as_str()), "missing {name}");
        }
        for mimic in ["r_finger_joint", "l_finger_tip_joint", "r_finger_tip_joint"] {
            let j = mine
                .joints
                .iter()
                .find(|j| j.name == format!("{side}_gripper_{mimic}"))
                .unwrap_or_else(|| panic!("missing {side}_gripper_{mimic}"));
            let m = j.mimic.as_ref().expect("finger joints are mimic joints");
            assert_eq!(m.joint, format!("{side}_gripper_l_finger_joint"));
        }
    }
    for l in [
        "base_footprint",
        "base_link",
        "torso_lift_link",
        "head_pan_link",
        "head_tilt_link",
    ] {
        assert!(names.contains(&l), "missing {l}");
    }
}

#[test]
fn pr2_tool_frame_fk_matches_the_reference() {
    let mine = read("pr2.urdf");
    let reference = read("reference/pr2_description.urdf");
    let zero = HashMap::new();
    let r0 = fk(&mine, &zero, "r_gripper_tool_frame");
    assert!((r0.translation.vector - Vector3::new(0.951, -0.188, 0.790675)).norm() < 1e-9);
    let mut rng = Lcg(7);
    for _ in 0..200 {
        let mut q = HashMap::new();
        for j in &mine.joints {
            let v = match j.joint_type {
                urdf_rs::JointType::Continuous => (rng.next() * 2.0 - 1.0) * PI,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic => {
                    j.limit.lower + rng.next() * (j.limit.upper - j.limit.lower)
                }
                _ => continue,
            };
            q.insert(j.name.as_str(), v);
        }
        for link in [
            "r_gripper_tool_frame",
            "l_gripper_tool_frame",
            "r_gripper_l_finger_tip_link",
            "l_gripper_r_finger_tip_link",
            "head_tilt_link",
        ] {
            let a = fk(&mine, &q, link);
            let b = fk(&reference, &q, link);
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            assert!(dp < 1e-6 && dr < 1e-6, "{link}: {dp} m, {dr} rad");
        }
    }
}

fn is_primitive(g: &urdf_rs::Geometry) -> bool {
    matches!(
        g,
        urdf_rs::Geometry::Box { .. }
            | urdf_rs::Geometry::Cylinder { .. }
            | urdf_rs::Geometry::Sphere { .. }
    )
}

fn check_primitive_geometry(robot: &urdf_rs::Robot) {
    for l in &robot.links {
        assert_eq!(
            l.visual.len(),
            l.collision.len(),
            "{}: one visual per collision",
            l.name
        );
        for (v, c) in l.visual.iter().zip(&l.collision) {
            assert!(is_primitive(&c.geometry), "{}: {:?}", l.name, c.geometry);
            assert_eq!(
                format!("{:?}", v.geometry),
                format!("{:?}", c.geometry),
                "{}: visual = collision",
                l.name
            );
            assert_eq!(
                format!("{:?}", v.origin),
                format!("{:?}", c.origin),
                "{}: visual = collision",
                l.name
            );
        }
    }
}

#[test]
fn pr2_collision_geometry_is_primitive_and_complete() {
    let mine = read("pr2.urdf");
    check_primitive_geometry(&mine);
    let with_geometry: Vec<&str> = mine
        .links
        .iter()
        .filter(|l| !l.collision.is_empty())
        .map(|l| l.name.as_str())
        .collect();
    for l in [
        "base_link",
        "torso_lift_link",
        "head_pan_link",
        "head_tilt_link",
    ] {
        assert!(with_geometry.contains(&l), "{l} has no collision geometry");
    }
    for side in ["r", "l"] {
        for l in [
            "shoulder_pan_link",
            "shoulder_lift_link",
            "upper_arm_link",
            "elbow_flex_link",
            "forearm_link",
            "wrist_flex_link",
            "wrist_roll_link",
            "gripper_palm_link",
            "gripper_l_finger_link",
            "gripper_r_finger_link",
            "gripper_l_finger_tip_link",
            "gripper_r_finger_tip_link",
        ] {
            let name = format!("{side}_{l}");
            assert!(
                with_geometry.contains(&name.as_str()),
                "{name} has no collision geometry"
            );
        }
    }
}

#[test]
fn chair_urdf_has_the_documented_joints() {
    let chair = read("folding_chair.urdf");
    check_primitive_geometry(&chair);
    assert_eq!(
        link_names(&chair),
        ["chair_back", "chair_seat", "chair_legs"]
    );
    for l in &chair.links {
        assert!(!l.collision.is_empty(), "{} has no geometry", l.name);
        assert!(l.inertial.mass.value > 0.0, "{} has no mass", l.name);
    }
    let seat = chair
        .joints
        .iter()
        .find(|j| j.name == "seat_joint")
        .unwrap();
    assert_eq!(seat.joint_type, urdf_rs::JointType::Revolute);
    assert_eq!(
        (seat.parent.link.as_str(), seat.child.link.as_str()),
        ("chair_back", "chair_seat")
    );
    assert_eq!(seat.axis.xyz.0, [0.0, -1.0, 0.0]);
    assert_eq!((seat.limit.lower, seat.limit.upper), (0.0, 1.5));
    assert!(seat.mimic.is_none());
    let legs = chair
        .joints
        .iter()
        .find(|j| j.name == "legs_joint")
        .unwrap();
    assert_eq!(legs.joint_type, urdf_rs::JointType::Revolute);
    assert_eq!(legs.parent.link, "chair_back");
    assert_eq!(legs.child.link, "chair_legs");
    let m = legs.mimic.as_ref().expect("legs_joint mimics seat_joint");
    assert_eq!(m.joint, "seat_joint");
    let mult = m.multiplier.unwrap_or(1.0);
    let off = m.offset.unwrap_or(0.0);
    for s in [seat.limit.lower, seat.limit.upper] {
        let v = mult * s + off;
        assert!(v >= legs.limit.lower && v <= legs.limit.upper, "legs {v}");
    }
    // Folding lifts the seat's front edge.
    let front = |angle: f64| {
        let q = HashMap::from([("seat_joint", angle)]);
        (fk(&chair, &q, "chair_seat") * nalgebra::Point3::new(0.44, 0.0, 0.0)).z
    };
    assert!(front(0.5) > front(0.0) + 0.15);
}

#[test]
fn chair_grasps_load_and_name_chair_links() {
    let chair = read("folding_chair.urdf");
    let set = GraspSet::from_file(asset("chair_grasps.toml")).unwrap();
    assert!(set.len() >= 14, "{} grasps", set.len());
    set.validate_links(&link_names(&chair)).unwrap();
    for link in ["chair_back", "chair_seat", "chair_legs"] {
        assert!(set.on_link(link).count() >= 2, "few grasps on {link}");
    }
    // Approach directions of the named families, in their link frames.
    let approach = |id: &str| set.find(id).unwrap().1.approach();
    assert!((approach("back_top_center") + Vector3::z()).norm() < 1e-9);
    assert!((approach("seat_front_top_left") + Vector3::z()).norm() < 1e-9);
    assert!((approach("seat_front_bottom_center") - Vector3::z()).norm() < 1e-9);
    for g in set.iter() {
        // Tool frames are proper rotations; the fingers close across the approach.
        assert!(g.approach().dot(&g.closing()).abs() < 1e-9, "{}", g.id);
    }
    let dense = set.densified(4);
    assert!(dense.len() > set.len());
    dense.validate_links(&link_names(&chair)).unwrap();
}

#[test]
fn scene_loads_and_matches_the_models() {
    let scene = Scene::from_file(asset("scene.toml")).unwrap();
    let pr2 = urdf_rs::read_file(&scene.robot.urdf).unwrap();
    let chair = urdf_rs::read_file(&scene.chair.urdf).unwrap();
    GraspSet::from_file(&scene.chair.grasps)
        .unwrap()
        .validate_links(&link_names(&chair))
        .unwrap();

    let joints: BTreeMap<&str, &urdf_rs::Joint> =
        pr2.joints.iter().map(|j| (j.name.as_str(), j)).collect();
    let within = |name: &str, v: f64| {
        let j = joints
            .get(name)
            .unwrap_or_else(|| panic!("rest joint {name} is not a PR2 joint"));
        match j.joint_type {
            urdf_rs::JointType::Continuous => {}
            _ => assert!(
                v >= j.limit.lower && v <= j.limit.upper,
                "{name} = {v} outside [{}, {}]",
                j.limit.lower,
                j.limit.upper
            ),
        }
    };
    within("torso_lift_joint", scene.robot.torso_lift);
    assert!(scene.robot.rest.len() >= 14, "rest posture for both arms");
    for (name, v) in &scene.robot.rest {
        within(name, *v);
    }

    if let Some(link) = &scene.camera.link {
        assert!(
            link_names(&pr2).contains(&link.as_str()),
            "camera link {link}"
        );
    }
    assert!(scene.camera.intrinsics.is_some());

    let chair_links = link_names(&chair);
    assert!(scene.tags.len() >= 8);
    for t in &scene.tags {
        assert!(
            chair_links.contains(&t.link.as_str()),
            "tag {} on {}",
            t.id,
            t.link
        );
        assert!(scene.tag(t.id).is_some());
    }
    for (link, min) in [("chair_back", 3), ("chair_seat", 3), ("chair_legs", 2)] {
        assert!(scene.tags_on(link).count() >= min, "tags on {link}");
    }

    // The chair faces the robot: its forward axis points back at the robot (-x).
    let fwd = scene.chair.pose.rotation * Vector3::x();
    assert!(fwd.x < -0.99, "chair faces the robot");
}
