//! Broken URDFs and bad joint values give errors that name the problem, never a panic.

use model::{ModelError, RobotModel};

fn urdf(body: &str) -> String {
    format!(r#"<?xml version="1.0"?><robot name="test">{body}</robot>"#)
}

const TWO_LINKS: &str = r#"
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>"#;

#[test]
fn a_good_file_loads() {
    let m = RobotModel::from_urdf_str(&urdf(TWO_LINKS)).unwrap();
    assert_eq!(m.dof(), 1);
    assert_eq!(m.link_name(m.root_link()), "a");
}

#[test]
fn malformed_xml_is_a_parse_error() {
    let err = RobotModel::from_urdf_str("<robot name='x'><link name='a'></robot>").unwrap_err();
    assert!(matches!(err, ModelError::Parse(_)), "{err}");
    assert!(err.to_string().starts_with("malformed URDF"));
}

#[test]
fn a_joint_naming_a_missing_link_is_named() {
    let err = RobotModel::from_urdf_str(&urdf(
        r#"<link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint>"#,
    ))
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "joint `j` names link `ghost`, which does not exist"
    );
}

#[test]
fn a_cycle_is_detected() {
    let err = RobotModel::from_urdf_str(&urdf(
        r#"<link name="root"/><link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(err, ModelError::Cycle(_)), "{err}");
    assert!(err.to_string().contains('a') && err.to_string().contains("cycle"));
}

#[test]
fn a_pure_cycle_without_root_is_detected() {
    let err = RobotModel::from_urdf_str(&urdf(
        r#"<link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(err, ModelError::Cycle(_)), "{err}");
}

#[test]
fn two_roots_are_named() {
    let err = RobotModel::from_urdf_str(&urdf(r#"<link name="a"/><link name="b"/>"#)).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the URDF has 2 root links (a, b); a kinematic tree has exactly one"
    );
}

#[test]
fn an_unknown_joint_type_is_named() {
    let err = RobotModel::from_urdf_str(&urdf(
        r#"<link name="a"/><link name="b"/>
        <joint name="j" type="hinge"><parent link="a"/><child link="b"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(err, ModelError::Parse(_)), "{err}");
    assert!(err.to_string().contains("hinge"), "{err}");
}

#[test]
fn unsupported_joint_types_are_named() {
    let err = RobotModel::from_urdf_str(&urdf(
        r#"<link name="a"/><link name="b"/>
        <joint name="float" type="floating"><parent link="a"/><child link="b"/></joint>"#,
    ))
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "joint `float` has type floating, which the model does not support"
    );
}

#[test]
fn inverted_limits_zero_axes_and_bad_mimics_are_named() {
    let inverted = TWO_LINKS.replace(r#"lower="-1" upper="1""#, r#"lower="1" upper="-1""#);
    assert!(matches!(
        RobotModel::from_urdf_str(&urdf(&inverted)).unwrap_err(),
        ModelError::InvertedLimits { .. }
    ));
    let zero = TWO_LINKS.replace(r#"xyz="0 0 1""#, r#"xyz="0 0 0""#);
    assert_eq!(
        RobotModel::from_urdf_str(&urdf(&zero))
            .unwrap_err()
            .to_string(),
        "joint `j` has a zero-length axis"
    );
    let mimic = format!(
        "{TWO_LINKS}<link name='c'/><joint name='m' type='revolute'><parent link='b'/><child link='c'/>\
         <limit lower='-1' upper='1' velocity='1' effort='1'/><mimic joint='nope'/></joint>"
    );
    let err = RobotModel::from_urdf_str(&urdf(&mimic)).unwrap_err();
    assert!(err.to_string().contains("`nope` does not exist"), "{err}");
}

#[test]
fn nan_values_in_the_file_are_rejected() {
    let nan = TWO_LINKS.replace(
        r#"<axis xyz="0 0 1"/>"#,
        r#"<origin xyz="NaN 0 0"/><axis xyz="0 0 1"/>"#,
    );
    let err = RobotModel::from_urdf_str(&urdf(&nan)).unwrap_err();
    assert_eq!(err.to_string(), "joint `j`: origin is not finite");
}

#[test]
fn bad_joint_values_are_named() {
    let m = RobotModel::from_urdf_str(&urdf(TWO_LINKS)).unwrap();
    assert_eq!(
        m.check_configuration(&[f64::NAN]).unwrap_err().to_string(),
        "joint `j` value NaN is not finite"
    );
    assert_eq!(
        m.check_configuration(&[2.0]).unwrap_err().to_string(),
        "joint `j` value 2 is outside its limits [-1, 1]"
    );
    assert_eq!(
        m.check_configuration(&[0.0, 0.0]).unwrap_err().to_string(),
        "expected 1 joint values, got 2"
    );
    assert!(matches!(
        m.configuration_from_named([("nope", 0.0)]),
        Err(ModelError::UnknownJoint(_))
    ));
    assert!(m.link_pose(&[1.5], m.root_link()).is_err());
}

#[test]
fn unknown_link_names_are_named() {
    let m = RobotModel::from_urdf_str(&urdf(TWO_LINKS)).unwrap();
    assert_eq!(
        m.link_id("hand").unwrap_err().to_string(),
        "unknown link `hand`"
    );
    assert!(matches!(
        m.chain("a", "hand"),
        Err(ModelError::UnknownLink(_))
    ));
    assert_eq!(
        m.chain("b", "a").unwrap_err().to_string(),
        "link `b` is not an ancestor of `a`: no serial chain between them"
    );
}

#[test]
fn a_missing_file_names_the_path() {
    let err = RobotModel::from_urdf_file("/nonexistent/robot.urdf").unwrap_err();
    assert!(err.to_string().contains("/nonexistent/robot.urdf"), "{err}");
}

#[test]
fn duplicate_names_and_two_parents_are_named() {
    let dup = urdf(r#"<link name="a"/><link name="a"/>"#);
    assert_eq!(
        RobotModel::from_urdf_str(&dup).unwrap_err().to_string(),
        "duplicate link name `a`"
    );
    let two_parents = urdf(
        r#"<link name="a"/><link name="b"/><link name="c"/>
        <joint name="ac" type="fixed"><parent link="a"/><child link="c"/></joint>
        <joint name="bc" type="fixed"><parent link="b"/><child link="c"/></joint>"#,
    );
    let err = RobotModel::from_urdf_str(&two_parents).unwrap_err();
    assert!(matches!(err, ModelError::TwoParents { .. }), "{err}");
}
