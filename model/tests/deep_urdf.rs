//! Hostile URDF nesting: a document nested far deeper than any URDF is refused with
//! `ModelError::TooDeep` before urdf-rs parses it (its recursive parser would overflow the
//! stack), while comments, CDATA and quoted `>` do not count as nesting.

use model::tree::MAX_URDF_DEPTH;
use model::{ModelError, RobotModel};

const ONE_LINK: &str = r#"<robot name="r"><link name="a"/></robot>"#;

fn nested(depth: usize) -> String {
    let mut s = String::from("<robot name=\"deep\">\n<link name=\"a\"/>\n");
    s.push_str(&"<x>".repeat(depth));
    s.push_str(&"</x>".repeat(depth));
    s.push_str("\n</robot>\n");
    s
}

#[test]
fn a_document_20000_levels_deep_is_refused_before_parsing() {
    match RobotModel::from_urdf_str(&nested(20_000)) {
        Err(ModelError::TooDeep { limit, line }) => {
            assert_eq!(limit, MAX_URDF_DEPTH);
            assert_eq!(line, 3, "the line where the limit is passed");
        }
        other => panic!("expected TooDeep, got {other:?}"),
    }
    let msg = RobotModel::from_urdf_str(&nested(20_000))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("levels deep"), "{msg}");
}

#[test]
fn nesting_at_the_limit_is_left_to_the_parser() {
    // robot + MAX - 1 levels of <x>: exactly at the limit, so the parser sees it (and
    // ignores the unknown elements).
    let m = RobotModel::from_urdf_str(&nested(MAX_URDF_DEPTH - 1)).expect("parses");
    assert_eq!(m.links().len(), 1);
    assert!(matches!(
        RobotModel::from_urdf_str(&nested(MAX_URDF_DEPTH)),
        Err(ModelError::TooDeep { .. })
    ));
}

#[test]
fn comments_cdata_declarations_and_quoted_brackets_do_not_nest() {
    let many_opens = "<a><b><c>".repeat(MAX_URDF_DEPTH);
    let text = format!(
        "<?xml version=\"1.0\"?>\n<!-- {many_opens} -->\n<robot name=\"r\">\
         <link name=\"a > b\"/><gazebo reference='a > b'><![CDATA[{many_opens}]]></gazebo></robot>"
    );
    let m = RobotModel::from_urdf_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.links().len(), 1);
    RobotModel::from_urdf_str(ONE_LINK).unwrap();
}

#[test]
fn a_file_too_deep_is_refused_the_same_way() {
    let dir = std::env::temp_dir().join(format!("deep_urdf_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("deep.urdf");
    std::fs::write(&p, nested(20_000)).unwrap();
    match RobotModel::from_urdf_file(&p) {
        Err(ModelError::InFile { path, error }) => {
            assert!(path.ends_with("deep.urdf"), "{path}");
            assert!(matches!(*error, ModelError::TooDeep { .. }), "{error}");
        }
        other => panic!("expected InFile(TooDeep), got {other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
