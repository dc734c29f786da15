//! `msp urdf` as a user meets it: JSON output, and clear errors with non-zero exit codes for
//! bad input (never a panic).

mod common;

use common::*;

fn temp_urdf(name: &str, text: &str) -> std::path::PathBuf {
    write_temp(name, text)
}

#[test]
fn check_reports_tree_dof_and_problems() {
    let o = msp(&["urdf", "check", "assets/pr2.urdf", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["ok"], true);
    assert_eq!(v["root"], "base_footprint");
    assert_eq!(v["dof"], 19);
    assert!(v["joints"].as_array().unwrap().len() > 30);
    // The reference description has meshes: each is reported as a problem.
    let o = msp(&[
        "urdf",
        "check",
        "assets/reference/pr2_description.urdf",
        "--json",
    ]);
    assert!(o.status.success());
    let problems = json(&o)["problems"].as_array().unwrap().len();
    assert!(problems >= 37, "{problems} problems");
}

#[test]
fn fk_prints_translation_and_rotation() {
    let o = msp(&[
        "urdf",
        "fk",
        "assets/pr2.urdf",
        "--tip",
        "r_gripper_tool_frame",
        "--joints",
        "torso_lift_joint=0.1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    let t: Vec<f64> = v["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (t[0] - 0.951).abs() < 1e-9
            && (t[1] + 0.188).abs() < 1e-9
            && (t[2] - 0.890675).abs() < 1e-9
    );
    assert_eq!(v["rotation"][0][0], 1.0);
}

#[test]
fn ik_solves_and_fails_with_exit_codes() {
    let o = msp(&[
        "urdf",
        "ik",
        "assets/pr2.urdf",
        "--base",
        "torso_lift_link",
        "--tip",
        "l_gripper_tool_frame",
        "--target",
        "0.6 0.3 -0.1 1 0 0 0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["found"], true);
    assert!(v["position_residual"].as_f64().unwrap() < 1e-5);
    assert_eq!(v["joints"].as_object().unwrap().len(), 7);

    let o = msp(&[
        "urdf",
        "ik",
        "assets/pr2.urdf",
        "--base",
        "torso_lift_link",
        "--tip",
        "l_gripper_tool_frame",
        "--target",
        "3 0 0 1 0 0 0",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(json(&o)["found"], false);
}

#[test]
fn bad_input_gives_clear_errors_and_exit_code_2() {
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["urdf".into(), "check".into(), temp_urdf("bad.urdf", "<robot name='x'><link name='a'>").display().to_string()],
            "malformed URDF",
        ),
        (
            vec!["urdf".into(), "check".into(), temp_urdf("missing.urdf", "<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint></robot>").display().to_string()],
            "joint `j` names link `b`",
        ),
        (
            vec!["urdf".into(), "check".into(), temp_urdf("roots.urdf", "<robot name='x'><link name='a'/><link name='b'/></robot>").display().to_string()],
            "2 root links",
        ),
        (
            vec!["urdf".into(), "check".into(), temp_urdf("type.urdf", "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='hinge'><parent link='a'/><child link='b'/></joint></robot>").display().to_string()],
            "hinge",
        ),
        (
            vec!["urdf".into(), "check".into(), temp_urdf("cycle.urdf", "<robot name='x'><link name='r'/><link name='a'/><link name='b'/><joint name='ab' type='fixed'><parent link='a'/><child link='b'/></joint><joint name='ba' type='fixed'><parent link='b'/><child link='a'/></joint></robot>").display().to_string()],
            "cycle",
        ),
        (
            "urdf fk assets/pr2.urdf --tip r_gripper_tool_frame --joints r_elbow_flex_joint=NaN".split(' ').map(String::from).collect(),
            "r_elbow_flex_joint",
        ),
        (
            "urdf fk assets/pr2.urdf --tip r_gripper_tool_frame --joints r_elbow_flex_joint=1.0".split(' ').map(String::from).collect(),
            "outside its limits",
        ),
        (
            "urdf fk assets/pr2.urdf --tip no_such_link".split(' ').map(String::from).collect(),
            "unknown link `no_such_link`",
        ),
        (
            "urdf fk assets/pr2.urdf --tip r_gripper_tool_frame --joints wheel=1".split(' ').map(String::from).collect(),
            "unknown joint `wheel`",
        ),
        (
            vec!["urdf".into(), "ik".into(), "assets/pr2.urdf".into(), "--tip".into(), "r_gripper_tool_frame".into(), "--target".into(), "0.5 0 1 2 0 0 0".into()],
            "unit quaternion",
        ),
        (
            "urdf check /nonexistent.urdf".split(' ').map(String::from).collect(),
            "/nonexistent.urdf",
        ),
    ];
    for (args, needle) in cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = msp(&refs);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn check_json_reports_a_load_failure_as_a_problem() {
    let p = temp_urdf(
        "bad_json.urdf",
        "<robot name='x'><link name='a'/><link name='b'/></robot>",
    );
    let o = msp(&["urdf", "check", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(2));
    let v = json(&o);
    assert_eq!(v["ok"], false);
    assert!(v["problems"][0]["message"]
        .as_str()
        .unwrap()
        .contains("root links"));
}
